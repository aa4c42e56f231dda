//! ISO 2631-1:1997 whole-body vibration: frequency weightings Wk (vertical, z) and Wd
//! (horizontal, x/y) from Annex A, a causal digital weighting filter, and the comfort
//! metrics of the weighted acceleration (r.m.s., peak, crest factor, VDV).
//!
//! Annex A builds each weighting from four factors, p = j2πf, ωᵢ = 2πfᵢ:
//! * band limiting: high pass Hh = 1/(1 + √2·ω1/p + (ω1/p)²), low pass
//!   Hl = 1/(1 + √2·p/ω2 + (p/ω2)²) (2nd-order Butterworth, f1 = 0.4 Hz, f2 = 100 Hz);
//! * acceleration–velocity transition Ht = (1 + p/ω3)/(1 + p/(Q4ω4) + (p/ω4)²);
//! * upward step Hs = (1 + p/(Q5ω5) + (p/ω5)²)/(1 + p/(Q6ω6) + (p/ω6)²)·(ω5/ω6)².
//!
//! W = Hh·Hl·Ht·Hs (Wd has no upward step). See `docs/road-and-comfort.md`.

use crate::{Complex64, Error, Result};
use std::f64::consts::{PI, SQRT_2};

/// Frequency weighting of ISO 2631-1 (Table 3 principal weightings).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
pub enum Weighting {
    /// Vertical (z) acceleration, seated/standing/recumbent (health, comfort, perception).
    Wk,
    /// Horizontal (x, y) acceleration.
    Wd,
}

/// Upward-step factor parameters (f5, Q5, f6, Q6).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct UpwardStep {
    pub f5_hz: f64,
    pub q5: f64,
    pub f6_hz: f64,
    pub q6: f64,
}

/// Annex A parameters of a weighting (Q of the band limits is 1/√2, Butterworth).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct WeightingParameters {
    /// High-pass corner f1 (Hz).
    pub f1_hz: f64,
    /// Low-pass corner f2 (Hz).
    pub f2_hz: f64,
    /// a–v transition numerator corner f3 (Hz).
    pub f3_hz: f64,
    /// a–v transition denominator corner f4 (Hz) and its Q4.
    pub f4_hz: f64,
    pub q4: f64,
    /// Upward step (Wk only).
    pub upward_step: Option<UpwardStep>,
}

impl Weighting {
    /// ISO 2631-1 Annex A (Table A.1) parameters; the same values appear in ISO 8041.
    pub fn parameters(self) -> WeightingParameters {
        match self {
            Weighting::Wk => WeightingParameters {
                f1_hz: 0.4,
                f2_hz: 100.0,
                f3_hz: 12.5,
                f4_hz: 12.5,
                q4: 0.63,
                upward_step: Some(UpwardStep {
                    f5_hz: 2.37,
                    q5: 0.91,
                    f6_hz: 3.35,
                    q6: 0.91,
                }),
            },
            Weighting::Wd => WeightingParameters {
                f1_hz: 0.4,
                f2_hz: 100.0,
                f3_hz: 2.0,
                f4_hz: 2.0,
                q4: 0.63,
                upward_step: None,
            },
        }
    }

    pub fn name(self) -> &'static str {
        match self {
            Weighting::Wk => "Wk",
            Weighting::Wd => "Wd",
        }
    }

    /// The factors of W as s-domain rational sections (numerator, denominator), each
    /// `[c0, c1, c2]` meaning c0 + c1·s + c2·s².
    fn analog_sections(self) -> Vec<([f64; 3], [f64; 3])> {
        let p = self.parameters();
        let w = |f: f64| 2.0 * PI * f;
        let (w1, w2, w3, w4) = (w(p.f1_hz), w(p.f2_hz), w(p.f3_hz), w(p.f4_hz));
        let mut s = vec![
            ([0.0, 0.0, 1.0], [w1 * w1, SQRT_2 * w1, 1.0]),
            ([w2 * w2, 0.0, 0.0], [w2 * w2, SQRT_2 * w2, 1.0]),
            (
                [1.0, 1.0 / w3, 0.0],
                [1.0, 1.0 / (p.q4 * w4), 1.0 / (w4 * w4)],
            ),
        ];
        if let Some(u) = p.upward_step {
            let (w5, w6) = (w(u.f5_hz), w(u.f6_hz));
            let g = (w5 / w6).powi(2);
            s.push((
                [g, g / (u.q5 * w5), g / (w5 * w5)],
                [1.0, 1.0 / (u.q6 * w6), 1.0 / (w6 * w6)],
            ));
        }
        s
    }
}

impl std::fmt::Display for Weighting {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

fn poly(c: &[f64; 3], s: Complex64) -> Complex64 {
    c[0] + s * (c[1] + s * c[2])
}

/// The analytic transfer function W(j2πf) of ISO 2631-1 Annex A (|W| is the weighting
/// factor of Table 3; W(0) = 0).
pub fn response(w: Weighting, f_hz: f64) -> Complex64 {
    let s = Complex64::new(0.0, 2.0 * PI * f_hz);
    w.analog_sections()
        .iter()
        .map(|(n, d)| poly(n, s) / poly(d, s))
        .product()
}

/// |W(f)|, the weighting factor.
pub fn weighting_factor(w: Weighting, f_hz: f64) -> f64 {
    response(w, f_hz).norm()
}

/// Smallest sample rate accepted by [`WeightingFilter`] (Hz). Accuracy is verified (tests)
/// at 500 Hz and 1 kHz; see the filter's documentation.
pub const MIN_SAMPLE_RATE_HZ: f64 = 200.0;

/// One second-order section y = (b0 + b1 z⁻¹ + b2 z⁻²)/(1 + a1 z⁻¹ + a2 z⁻²) x, in
/// transposed direct form II.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Biquad {
    pub b: [f64; 3],
    /// [a1, a2] (a0 = 1).
    pub a: [f64; 2],
    s1: f64,
    s2: f64,
}

impl Biquad {
    fn new(b: [f64; 3], a: [f64; 2]) -> Self {
        Biquad {
            b,
            a,
            s1: 0.0,
            s2: 0.0,
        }
    }
    #[inline]
    fn step(&mut self, x: f64) -> f64 {
        let y = self.b[0] * x + self.s1;
        self.s1 = self.b[1] * x - self.a[0] * y + self.s2;
        self.s2 = self.b[2] * x - self.a[1] * y;
        y
    }
    /// Frequency response at ω = 2πf/fs.
    pub fn response(&self, omega: f64) -> Complex64 {
        let z1 = Complex64::from_polar(1.0, -omega);
        let z2 = z1 * z1;
        (self.b[0] + self.b[1] * z1 + self.b[2] * z2) / (1.0 + self.a[0] * z1 + self.a[1] * z2)
    }
}

/// Upper end of the numerator fit (Hz): twice the top of the 0.5–80 Hz evaluation range.
const FIT_MAX_HZ: f64 = 160.0;

/// Magnitude-matched digital biquad of the analog section N(s)/D(s) at sample rate fs,
/// after Vicanek ("Matched Second Order Digital Filters", 2016) with the numerator fitted
/// by least squares instead of at three points:
/// * poles by impulse invariance z = e^{sT}: exact digital poles, no frequency warping;
/// * |B(e^{jω})|² = B0·(1 − φ) + B1·φ + B2·4φ(1 − φ), φ = sin²(ω/2), is linear in
///   (B0, B1, B2) = ((b0+b1+b2)², (b0−b1+b2)², −4·b0·b2). B0 makes |H_d(0)| = |H_a(0)|
///   exactly; B1, B2 minimise the relative error of |H|² on a log grid 0.1 Hz …
///   min(0.45·fs, 160 Hz); the b's follow by factorising (real, minimum-phase zeros);
/// * a numerator ∝ s² (the high pass) keeps its double zero at z = 1, gain matched at the
///   pole frequency.
fn matched_biquad(num: &[f64; 3], den: &[f64; 3], fs: f64) -> Result<Biquad> {
    let t = 1.0 / fs;
    // poles of d2 s² + d1 s + d0 (d2 ≠ 0 for all sections here)
    let (d0, d1, d2) = (den[0] / den[2], den[1] / den[2], 1.0);
    let disc = d1 * d1 - 4.0 * d2 * d0;
    let (a1, a2) = if disc < 0.0 {
        let (re, im) = (-d1 / 2.0, (-disc).sqrt() / 2.0);
        (-2.0 * (re * t).exp() * (im * t).cos(), (2.0 * re * t).exp())
    } else {
        let (p1, p2) = ((-d1 + disc.sqrt()) / 2.0, (-d1 - disc.sqrt()) / 2.0);
        (-((p1 * t).exp() + (p2 * t).exp()), ((p1 + p2) * t).exp())
    };
    let target = |omega: f64| -> f64 {
        let s = Complex64::new(0.0, omega * fs);
        (poly(num, s) / poly(den, s)).norm_sqr()
    };
    let phi = |omega: f64| (omega / 2.0).sin().powi(2);
    let den_sq = |omega: f64| {
        let f = phi(omega);
        (1.0 + a1 + a2).powi(2) * (1.0 - f) + (1.0 - a1 + a2).powi(2) * f
            - 4.0 * a2 * 4.0 * f * (1.0 - f)
    };
    if num[0] == 0.0 && num[1] == 0.0 {
        // High pass (numerator ∝ s²): keep the double zero at DC, z = 1, as the analog
        // section has; only the gain is free: |g·(1 − z⁻¹)²|² = 16·g²·φ², matched at the
        // pole frequency √d0 (at most fs/4).
        let wm = 2.0 * PI * (d0.sqrt() / (2.0 * PI)).min(fs / 4.0) / fs;
        let g = (target(wm) * den_sq(wm)).sqrt() / (4.0 * phi(wm));
        return Ok(Biquad::new([g, -2.0 * g, g], [a1, a2]));
    }
    // DC exact; B1, B2 by linear least squares (normal equations, 2×2) on the relative
    // error of |H|²: rows (φ, 4φ(1 − φ))/t, right-hand side (t − B0(1 − φ))/t.
    let big_b0 = target(0.0) * den_sq(0.0);
    let (mut m11, mut m12, mut m22, mut r1s, mut r2s) = (0.0, 0.0, 0.0, 0.0, 0.0);
    let (g_lo, g_hi, g_n) = (0.1f64, (0.45 * fs).min(FIT_MAX_HZ), 400);
    for i in 0..=g_n {
        let f = g_lo * (g_hi / g_lo).powf(i as f64 / g_n as f64);
        let om = 2.0 * PI * f / fs;
        let t = target(om) * den_sq(om);
        let ph = phi(om);
        let (u, v) = (ph / t, 4.0 * ph * (1.0 - ph) / t);
        let rhs = (t - big_b0 * (1.0 - ph)) / t;
        m11 += u * u;
        m12 += u * v;
        m22 += v * v;
        r1s += u * rhs;
        r2s += v * rhs;
    }
    let det = m11 * m22 - m12 * m12;
    let big_b1 = (m22 * r1s - m12 * r2s) / det;
    let big_b2 = (m11 * r2s - m12 * r1s) / det;
    let (r0, r1) = (big_b0.sqrt(), big_b1.sqrt());
    let w = (r0 + r1) / 2.0;
    let q = w * w + big_b2;
    if !(q >= 0.0 && w > 0.0 && big_b1 >= 0.0) {
        return Err(Error::Numerical(format!(
            "matched biquad has no real numerator at fs = {fs} Hz (W² + B2 = {q})"
        )));
    }
    let b0 = (w + q.sqrt()) / 2.0;
    let b1 = (r0 - r1) / 2.0;
    let b2 = -big_b2 / (4.0 * b0);
    Ok(Biquad::new([b0, b1, b2], [a1, a2]))
}

/// Causal digital ISO 2631-1 weighting filter: a cascade of four (Wk) or three (Wd)
/// biquads, one per Annex A factor, state kept between calls (usable sample by sample
/// inside a simulation).
///
/// Design: each factor is discretised by **magnitude matching** (poles by impulse
/// invariance, numerator fitted to the analog magnitude; see `matched_biquad`), not by the
/// bilinear transform: at fs = 500 Hz the bilinear frequency warping, even pre-warped at
/// each factor's corner, leaves Wk −0.51 dB low at 80 Hz (the a–v transition's 1/f slope
/// alone −0.77 dB), outside the ±0.5 dB wanted over 0.5–80 Hz.
/// Measured against the analytic |W| over 0.5–80 Hz (tests/road_iso.rs): within 0.03 dB at
/// 500 Hz, 0.002 dB at 1 kHz, 0.25 dB at 200–250 Hz. Above 160 Hz, where |W| < −30 dB, the
/// digital response drifts up to ≈ +5 dB near Nyquist. The phase is close to, not exactly,
/// the analog phase (minimum-phase numerators). Starts at rest: the 0.4 Hz high pass needs
/// ≈ 5 s to settle.
#[derive(Debug, Clone, PartialEq)]
pub struct WeightingFilter {
    weighting: Weighting,
    fs: f64,
    sections: Vec<Biquad>,
}

impl WeightingFilter {
    /// Filter for `weighting` at sample rate `fs_hz` (finite, ≥ [`MIN_SAMPLE_RATE_HZ`]).
    pub fn new(weighting: Weighting, fs_hz: f64) -> Result<Self> {
        if !(fs_hz >= MIN_SAMPLE_RATE_HZ && fs_hz.is_finite()) {
            return Err(Error::parameter(
                "fs_hz",
                fs_hz,
                format!("finite and ≥ {MIN_SAMPLE_RATE_HZ} Hz (2 × the 100 Hz band limit)"),
            ));
        }
        let sections = weighting
            .analog_sections()
            .iter()
            .map(|(n, d)| matched_biquad(n, d, fs_hz))
            .collect::<Result<Vec<_>>>()?;
        Ok(WeightingFilter {
            weighting,
            fs: fs_hz,
            sections,
        })
    }
    pub fn weighting(&self) -> Weighting {
        self.weighting
    }
    pub fn sample_rate_hz(&self) -> f64 {
        self.fs
    }
    /// The second-order sections (coefficients; state not exposed).
    pub fn sections(&self) -> &[Biquad] {
        &self.sections
    }
    /// Back to rest (zero state).
    pub fn reset(&mut self) {
        for s in &mut self.sections {
            s.s1 = 0.0;
            s.s2 = 0.0;
        }
    }
    /// Filters one sample.
    #[inline]
    pub fn process_sample(&mut self, x: f64) -> f64 {
        self.sections.iter_mut().fold(x, |v, s| s.step(v))
    }
    /// Filters a block (state carried over to the next call).
    pub fn process(&mut self, x: &[f64]) -> Vec<f64> {
        x.iter().map(|&v| self.process_sample(v)).collect()
    }
    /// Frequency response of the digital filter at `f_hz` (0 ≤ f ≤ fs/2).
    pub fn response(&self, f_hz: f64) -> Complex64 {
        let omega = 2.0 * PI * f_hz / self.fs;
        self.sections.iter().map(|s| s.response(omega)).product()
    }
}

/// Frequency-weighted acceleration a_w of `signal` (m/s²) sampled at `fs_hz`, filtered from
/// rest by [`WeightingFilter`].
pub fn weight_signal(signal: &[f64], fs_hz: f64, weighting: Weighting) -> Result<Vec<f64>> {
    Ok(WeightingFilter::new(weighting, fs_hz)?.process(signal))
}

/// Comfort metrics of a frequency-weighted acceleration (serialises with serde).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ComfortResult {
    pub weighting: Weighting,
    /// a_w,rms = (1/T ∫ a_w² dt)^½, m/s² (ISO 2631-1 §6.1, eq. 1).
    pub rms: f64,
    /// max |a_w|, m/s².
    pub peak: f64,
    /// peak / rms (ISO 2631-1 §6.2.1); 0 for an all-zero signal.
    pub crest_factor: f64,
    /// Vibration dose value (∫ a_w⁴ dt)^¼, m/s^1.75 (ISO 2631-1 §6.3, fourth-power method),
    /// integral by the rectangle rule Σ a_w⁴ / fs.
    pub vdv: f64,
    /// Duration T = samples / fs, s.
    pub duration_s: f64,
}

/// Metrics of an already weighted signal `aw` (e.g. after discarding a settling time).
pub fn comfort_metrics(aw: &[f64], fs_hz: f64, weighting: Weighting) -> Result<ComfortResult> {
    if !(fs_hz > 0.0 && fs_hz.is_finite()) {
        return Err(Error::parameter("fs_hz", fs_hz, "finite and > 0"));
    }
    if aw.is_empty() {
        return Err(Error::TooShort("no samples to evaluate".into()));
    }
    if let Some(i) = aw.iter().position(|v| !v.is_finite()) {
        return Err(Error::NotFinite {
            what: format!("sample {i}"),
        });
    }
    let n = aw.len() as f64;
    let rms = (aw.iter().map(|v| v * v).sum::<f64>() / n).sqrt();
    let peak = aw.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    let vdv = (aw.iter().map(|v| v.powi(4)).sum::<f64>() / fs_hz).powf(0.25);
    Ok(ComfortResult {
        weighting,
        rms,
        peak,
        crest_factor: if rms > 0.0 { peak / rms } else { 0.0 },
        vdv,
        duration_s: n / fs_hz,
    })
}

/// Weights `signal` (m/s², sampled at `fs_hz`) with `weighting` from rest and evaluates the
/// whole record. The first seconds include the filter's start transient; to exclude it, use
/// [`weight_signal`] and [`comfort_metrics`] on the settled part.
pub fn weighted_rms(signal: &[f64], fs_hz: f64, weighting: Weighting) -> Result<ComfortResult> {
    let aw = weight_signal(signal, fs_hz, weighting)?;
    comfort_metrics(&aw, fs_hz, weighting)
}
