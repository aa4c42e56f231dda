//! Stepped-sine FRF: complex amplitude of each channel at the excitation frequency.

use crate::excitation::SineStep;
use crate::{Complex64, Error, FrfChannel, FrfSet, Result};
use std::f64::consts::PI;

/// Least-squares fit of `y ≈ a·cos(ωt) + b·sin(ωt) + c` (3-parameter sine fit, IEEE 1057)
/// over the samples with `t_start ≤ t < t_end`, t = i/fs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SineFit {
    /// Complex amplitude A = a − i·b, y = Re(A·e^{iωt}) (phase referred to t = 0).
    pub amplitude: Complex64,
    /// Fitted offset c.
    pub offset: f64,
    /// RMS of the residual (noise, harmonics, transients).
    pub residual_rms: f64,
    /// Number of samples used.
    pub samples: usize,
}

/// Sine fit at frequency `f_hz` over `[t_start, t_end)` of `y` sampled at `fs` (sample i at i/fs).
pub fn sine_fit(y: &[f64], fs: f64, f_hz: f64, t_start: f64, t_end: f64) -> Result<SineFit> {
    sine_fit_part(y, 0, y.len(), fs, f_hz, t_start, t_end)
}

/// Sample index range `[i0, i1)` of the time window `[t0, t1)` [s] in a signal of `n`
/// samples at `fs`: the samples [`sine_fit`] uses.
pub fn sine_window(fs: f64, n: usize, t0: f64, t1: f64) -> (usize, usize) {
    let i0 = ((t0 * fs) - 1e-9).ceil().max(0.0) as usize;
    let i1 = (((t1 * fs) - 1e-9).ceil().max(0.0) as usize).min(n);
    (i0, i1)
}

/// [`sine_fit`] of a signal of `n` samples of which `part` holds those from index `first`
/// on (covering the window [`sine_window`] gives): the same samples, times and arithmetic,
/// so a streaming analysis that keeps one window gets the whole-signal numbers.
pub fn sine_fit_part(
    part: &[f64],
    first: usize,
    n: usize,
    fs: f64,
    f_hz: f64,
    t_start: f64,
    t_end: f64,
) -> Result<SineFit> {
    let (i0, i1) = sine_window(fs, n, t_start, t_end);
    if i1 < i0 + 3 {
        return Err(Error::TooShort(format!(
            "window [{t_start}, {t_end}) s holds fewer than 3 samples of the {n}-sample signal"
        )));
    }
    let w = 2.0 * PI * f_hz;
    // normal equations of [cos sin 1]
    let mut m = [[0.0f64; 3]; 3];
    let mut r = [0.0f64; 3];
    for i in i0..i1 {
        let v = part[i - first];
        let t = i as f64 / fs;
        let (s, c) = (w * t).sin_cos();
        let basis = [c, s, 1.0];
        for p in 0..3 {
            r[p] += basis[p] * v;
            for q in 0..3 {
                m[p][q] += basis[p] * basis[q];
            }
        }
    }
    let mm = nalgebra::Matrix3::from_fn(|p, q| m[p][q]);
    let sol = mm
        .lu()
        .solve(&nalgebra::Vector3::new(r[0], r[1], r[2]))
        .ok_or_else(|| Error::Numerical("singular sine-fit matrix".into()))?;
    let (a, b, c0) = (sol[0], sol[1], sol[2]);
    let mut ss = 0.0;
    for i in i0..i1 {
        let t = i as f64 / fs;
        let e = part[i - first] - (a * (w * t).cos() + b * (w * t).sin() + c0);
        ss += e * e;
    }
    let k = i1 - i0;
    Ok(SineFit {
        amplitude: Complex64::new(a, -b),
        offset: c0,
        residual_rms: (ss / k as f64).sqrt(),
        samples: k,
    })
}

/// Options of [`stepped_sine_frf`]. `Default`: `steady_tolerance` 0.01.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct SteppedSineOptions {
    /// A step is flagged steady when, for the input and every output,
    /// |A_second_half − A_first_half| / |A_window| ≤ this (default 0.01, i.e. 1 %
    /// amplitude or about 0.57° phase drift between the two halves of the measure window).
    pub steady_tolerance: f64,
}

impl Default for SteppedSineOptions {
    fn default() -> Self {
        SteppedSineOptions {
            steady_tolerance: 0.01,
        }
    }
}

/// Quality metrics of one step.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct StepQuality {
    pub frequency_hz: f64,
    /// Complex amplitude of the input over the measure window.
    pub input_re: f64,
    pub input_im: f64,
    /// Steady-state metric |A₂ − A₁|/|A| of the input.
    pub input_drift: f64,
    /// Steady-state metric per output channel.
    pub drift: Vec<f64>,
    /// residual RMS / (|A|/√2) per output (noise + harmonic distortion + transient, relative).
    pub distortion: Vec<f64>,
    /// All drifts ≤ `steady_tolerance`.
    pub steady: bool,
}

/// Result of [`stepped_sine_frf`].
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct SteppedSineResult {
    /// FRF = A_output / A_input per channel at the step frequencies (estimator "stepped_sine",
    /// coherence `None`, resolution = step spacing, averages = 1).
    pub frf: FrfSet,
    pub steps: Vec<StepQuality>,
}

impl SteppedSineResult {
    /// True if every step was steady.
    pub fn all_steady(&self) -> bool {
        self.steps.iter().all(|s| s.steady)
    }
}

/// Stepped-sine FRF. For each step, the complex amplitudes of input and outputs at the step
/// frequency are fitted (see [`sine_fit`]) over the measure window `[measure_start_s,
/// measure_end_s)` — a whole number of periods after the settle time — and H = A_y/A_x.
/// The steady-state check fits the first and second half of the window separately.
/// Signals start at t = 0 (sample i at i/fs) on the same clock as the steps.
pub fn stepped_sine_frf(
    input: &[f64],
    outputs: &[&[f64]],
    fs: f64,
    steps: &[SineStep],
    opts: &SteppedSineOptions,
) -> Result<SteppedSineResult> {
    for (i, o) in outputs.iter().enumerate() {
        if o.len() != input.len() {
            return Err(Error::Length {
                what: format!("output {i}: samples (as many as the input)"),
                found: o.len(),
                expected: input.len(),
            });
        }
    }
    if steps.is_empty() {
        return Err(Error::Nothing("steps"));
    }
    let fits = steps
        .iter()
        .map(|s| {
            fit_step(
                s,
                input,
                outputs,
                |y: &&[f64], a, b| sine_fit(y, fs, s.frequency_hz, a, b),
                opts.steady_tolerance,
            )
        })
        .collect::<Result<Vec<_>>>()?;
    Ok(stepped_sine_result(steps, fs, fits))
}

/// One step's sine fits: H = A_y/A_x of every output over the measure window, and the
/// step's quality (drift between the window's halves, distortion, steadiness). `fit(y, a, b)`
/// fits the step's frequency to signal `y` over `[a, b)` [s] — the whole-signal
/// [`sine_fit`], or a fit over a collected window that gives the same numbers.
pub fn fit_step<S>(
    s: &SineStep,
    input: S,
    outputs: &[S],
    fit: impl Fn(&S, f64, f64) -> Result<SineFit>,
    steady_tolerance: f64,
) -> Result<(Vec<Complex64>, StepQuality)> {
    let drift_of = |y: &S, a: Complex64| -> Result<f64> {
        let mid = 0.5 * (s.measure_start_s + s.measure_end_s);
        let a1 = fit(y, s.measure_start_s, mid)?.amplitude;
        let a2 = fit(y, mid, s.measure_end_s)?.amplitude;
        Ok(if a.norm() > 0.0 {
            (a2 - a1).norm() / a.norm()
        } else {
            0.0
        })
    };
    let fx = fit(&input, s.measure_start_s, s.measure_end_s)?;
    if fx.amplitude.norm() == 0.0 {
        return Err(Error::Numerical(format!(
            "zero input amplitude at {} Hz",
            s.frequency_hz
        )));
    }
    let input_drift = drift_of(&input, fx.amplitude)?;
    let mut h = Vec::with_capacity(outputs.len());
    let mut drift = Vec::new();
    let mut distortion = Vec::new();
    let mut steady = input_drift <= steady_tolerance;
    for y in outputs {
        let fy = fit(y, s.measure_start_s, s.measure_end_s)?;
        h.push(fy.amplitude / fx.amplitude);
        let d = drift_of(y, fy.amplitude)?;
        steady &= d <= steady_tolerance;
        drift.push(d);
        let amp = fy.amplitude.norm() / 2f64.sqrt();
        distortion.push(if amp > 0.0 {
            fy.residual_rms / amp
        } else {
            f64::INFINITY
        });
    }
    Ok((
        h,
        StepQuality {
            frequency_hz: s.frequency_hz,
            input_re: fx.amplitude.re,
            input_im: fx.amplitude.im,
            input_drift,
            drift,
            distortion,
            steady,
        },
    ))
}

/// The FRF set and step qualities of fitted steps (in step order).
pub fn stepped_sine_result(
    steps: &[SineStep],
    fs: f64,
    fits: Vec<(Vec<Complex64>, StepQuality)>,
) -> SteppedSineResult {
    let n_out = fits.first().map_or(0, |f| f.0.len());
    let mut h = vec![Vec::with_capacity(steps.len()); n_out];
    let mut quality = Vec::with_capacity(steps.len());
    for (hk, q) in fits {
        for (o, x) in hk.into_iter().enumerate() {
            h[o].push(x);
        }
        quality.push(q);
    }
    let freqs: Vec<f64> = steps.iter().map(|s| s.frequency_hz).collect();
    let resolution_hz = if freqs.len() > 1 {
        (freqs[freqs.len() - 1] - freqs[0]) / (freqs.len() - 1) as f64
    } else {
        0.0
    };
    let channels = h
        .iter()
        .enumerate()
        .map(|(o, v)| FrfChannel::from_complex(&format!("ch{o}"), "", freqs.clone(), v))
        .collect();
    SteppedSineResult {
        frf: FrfSet {
            sample_rate_hz: Some(fs),
            ..FrfSet::new(channels, "stepped_sine", resolution_hz, 1)
        },
        steps: quality,
    }
}
