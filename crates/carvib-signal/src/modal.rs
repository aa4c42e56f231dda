//! Resonance identification (peak picking, half-power damping) and modal-parameter
//! estimation (LSCF poles with an automatic stabilisation check, LSFD residues), MAC.

use crate::{Complex64, Error, Result};
use nalgebra::{DMatrix, DVector};
use std::f64::consts::PI;

/// Which curve a peak was picked on.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum PeakKind {
    /// Local maximum of |H|.
    Magnitude,
    /// Local extremum of Im(H) (max of |Im H|); the sign tells in-/out-of-phase motion.
    Imaginary,
}

/// Options of [`find_peaks`]. `Default`: whole range, `min_relative` 0.02,
/// `neighbourhood_hz` 0.5.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct PeakOptions {
    /// Only consider lines with f in [lo, hi] (default: all).
    pub band_hz: Option<(f64, f64)>,
    /// Ignore peaks lower than this fraction of the largest value in the band (default 0.02).
    pub min_relative: f64,
    /// A peak must be the largest value within ± this many Hz (default 0.5).
    pub neighbourhood_hz: f64,
}

impl Default for PeakOptions {
    fn default() -> Self {
        PeakOptions {
            band_hz: None,
            min_relative: 0.02,
            neighbourhood_hz: 0.5,
        }
    }
}

/// A picked resonance peak.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Peak {
    pub kind: PeakKind,
    /// Peak frequency, refined by parabolic interpolation through the 3 lines around the maximum.
    pub frequency_hz: f64,
    /// |H| at the peak line.
    pub magnitude: f64,
    /// Phase at the peak line, degrees.
    pub phase_deg: f64,
    /// Im(H) at the peak line.
    pub im: f64,
    /// Sign of Im(H) at the peak line: +1, −1 (0 if exactly 0).
    pub im_sign: i8,
    /// Half-power (−3 dB) damping ratio ζ = (f₂ − f₁)/(2·f_peak), f₁,₂ linearly
    /// interpolated where |H| crosses |H|max/√2 (magnitude peaks only; `None` when a crossing
    /// is not found before the band edge or a higher value).
    pub zeta_half_power: Option<f64>,
}

fn parabolic(f: &[f64], v: &[f64], k: usize) -> (f64, f64) {
    if k == 0 || k + 1 >= v.len() {
        return (f[k], v[k]);
    }
    let (a, b, c) = (v[k - 1], v[k], v[k + 1]);
    let den = a - 2.0 * b + c;
    if den >= 0.0 {
        return (f[k], b);
    }
    let d = (0.5 * (a - c) / den).clamp(-0.5, 0.5);
    let df = if d >= 0.0 {
        f[k + 1] - f[k]
    } else {
        f[k] - f[k - 1]
    };
    (f[k] + d * df, b - 0.25 * (a - c) * d)
}

/// Half-power damping around line `k` of magnitude `m`, peak value `peak`, frequency `fp`.
pub fn half_power_damping(f: &[f64], m: &[f64], k: usize, peak: f64, fp: f64) -> Option<f64> {
    let level = peak / 2f64.sqrt();
    let mut i = k;
    let f1 = loop {
        if i == 0 {
            return None;
        }
        if m[i - 1] > m[k] {
            return None;
        }
        if m[i - 1] < level {
            let t = (m[i] - level) / (m[i] - m[i - 1]);
            break f[i] - t * (f[i] - f[i - 1]);
        }
        i -= 1;
    };
    let mut j = k;
    let f2 = loop {
        if j + 1 >= m.len() {
            return None;
        }
        if m[j + 1] > m[k] {
            return None;
        }
        if m[j + 1] < level {
            let t = (m[j] - level) / (m[j] - m[j + 1]);
            break f[j] + t * (f[j + 1] - f[j]);
        }
        j += 1;
    };
    Some((f2 - f1) / (2.0 * fp))
}

/// Peaks of |H| and of |Im H| of one FRF, sorted by kind then frequency.
pub fn find_peaks(frequency_hz: &[f64], h: &[Complex64], opts: &PeakOptions) -> Vec<Peak> {
    let n = frequency_hz.len().min(h.len());
    let (lo, hi) = opts.band_hz.unwrap_or((f64::NEG_INFINITY, f64::INFINITY));
    let idx: Vec<usize> = (0..n)
        .filter(|&i| frequency_hz[i] >= lo && frequency_hz[i] <= hi)
        .collect();
    if idx.len() < 3 {
        return Vec::new();
    }
    let (a, b) = (idx[0], idx[idx.len() - 1] + 1);
    let f = &frequency_hz[a..b];
    let hh = &h[a..b];
    let mag: Vec<f64> = hh.iter().map(|c| c.norm()).collect();
    let aim: Vec<f64> = hh.iter().map(|c| c.im.abs()).collect();
    let mut out = Vec::new();
    for (kind, v) in [(PeakKind::Magnitude, &mag), (PeakKind::Imaginary, &aim)] {
        let vmax = v.iter().cloned().fold(0.0, f64::max);
        for k in 1..v.len() - 1 {
            if !(v[k] >= v[k - 1] && v[k] > v[k + 1])
                || v[k] < opts.min_relative * vmax
                || v[k] <= 0.0
            {
                continue;
            }
            let fk = f[k];
            let left = (0..k)
                .rev()
                .take_while(|&j| fk - f[j] <= opts.neighbourhood_hz)
                .any(|j| v[j] > v[k]);
            let right = (k + 1..v.len())
                .take_while(|&j| f[j] - fk <= opts.neighbourhood_hz)
                .any(|j| v[j] > v[k]);
            let dominated = left || right;
            if dominated {
                continue;
            }
            let (fp, vp) = parabolic(f, v, k);
            let c = hh[k];
            let zeta = if kind == PeakKind::Magnitude {
                half_power_damping(f, v, k, vp, fp)
            } else {
                None
            };
            out.push(Peak {
                kind,
                frequency_hz: fp,
                magnitude: c.norm(),
                phase_deg: c.im.atan2(c.re).to_degrees(),
                im: c.im,
                im_sign: if c.im > 0.0 {
                    1
                } else if c.im < 0.0 {
                    -1
                } else {
                    0
                },
                zeta_half_power: zeta,
            });
        }
    }
    out
}

/// Type of the FRFs being fitted (response quantity per input): the modal model is
/// `H(ω) = (iω)^p · [Σ_r R_r/(iω − λ_r) + R_r*/(iω − λ_r*) + U + L/(iω)²]`, p = 0, 1, 2.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub enum FrfKind {
    /// displacement / force, p = 0
    Receptance,
    /// velocity / force, p = 1
    Mobility,
    /// acceleration / force (or acceleration / acceleration), p = 2
    Accelerance,
}

impl FrfKind {
    fn power(self) -> i32 {
        match self {
            FrfKind::Receptance => 0,
            FrfKind::Mobility => 1,
            FrfKind::Accelerance => 2,
        }
    }
}

/// Options of [`fit_modes`]. `Default`: band must be set by the caller (default 0–100 Hz),
/// `n_modes` None (automatic), orders 4..=32, accelerance, max damping 0.2, stability
/// tolerances 0.5 % in frequency and 10 % in damping.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ModalFitOptions {
    pub f_lo_hz: f64,
    pub f_hi_hz: f64,
    /// Number of modes to return (the most stable ones); `None` = every pole that is stable in
    /// at least `min_stable` orders.
    pub n_modes: Option<usize>,
    /// Lowest and highest denominator order (number of poles incl. conjugates) scanned.
    pub min_order: usize,
    pub max_order: usize,
    pub frf_kind: FrfKind,
    /// Poles with ζ above this (or ≤ 0) are discarded as non-physical (default 0.2).
    pub max_damping: f64,
    /// Relative frequency change allowed between consecutive orders for a stable pole (0.005).
    pub freq_tolerance: f64,
    /// Relative damping change allowed between consecutive orders for a stable pole (0.10).
    pub damping_tolerance: f64,
    /// Minimum number of orders a pole must be stable in when `n_modes` is `None` (default 5).
    pub min_stable: usize,
    /// Lower `max_order` to what the lines in the band support (lines − 2) instead of refusing
    /// a band with fewer than `max_order + 2` lines (default false: the refusal). A band is
    /// still refused below [`ModalFitOptions::lines_needed`].
    #[serde(default)]
    pub order_from_lines: bool,
    /// Widens the frequency tolerance for damped poles to max(`freq_tolerance`, this · ζ): a
    /// pole with ζ = 8 % wanders more between orders than one with 1 % (default 0: off).
    #[serde(default)]
    pub freq_tolerance_per_damping: f64,
}

impl Default for ModalFitOptions {
    fn default() -> Self {
        ModalFitOptions {
            f_lo_hz: 0.0,
            f_hi_hz: 100.0,
            n_modes: None,
            min_order: 4,
            max_order: 32,
            frf_kind: FrfKind::Accelerance,
            max_damping: 0.2,
            freq_tolerance: 0.005,
            damping_tolerance: 0.10,
            min_stable: 5,
            order_from_lines: false,
            freq_tolerance_per_damping: 0.0,
        }
    }
}

/// Iteration bound of the SVDs and the Schur decomposition: far above what converging
/// problems take (tens per eigenvalue), so that non-convergent data end in an error.
const MAX_ITERATIONS: usize = 100_000;

impl ModalFitOptions {
    /// Fewest lines in the band a fit can use: the lowest order plus the `min_stable` further
    /// even orders a pole must recur in, plus 2 (each order of the LSCF needs more lines than
    /// denominator coefficients). With `order_from_lines` false, `max_order + 2`.
    pub fn lines_needed(&self) -> usize {
        if self.order_from_lines {
            let lo = self.min_order.max(2);
            let lo = lo + lo % 2;
            (lo + 2 * self.min_stable).min(self.max_order.max(lo)) + 2
        } else {
            self.max_order + 2
        }
    }
    /// The highest order scanned with `lines` lines in the band.
    pub fn highest_order(&self, lines: usize) -> usize {
        if self.order_from_lines {
            let o = self.max_order.min(lines.saturating_sub(2));
            o - o % 2
        } else {
            self.max_order
        }
    }
}

/// A fitted mode.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Mode {
    /// Undamped natural frequency |λ|/2π, Hz.
    pub frequency_hz: f64,
    /// Damping ratio −Re λ / |λ|.
    pub damping_ratio: f64,
    /// Pole λ = −ζω_n + iω_d, rad/s.
    pub pole_re: f64,
    pub pole_im: f64,
    /// Residues R_r per channel (mode shape scaled by the reference participation), in the
    /// receptance form of the model above.
    pub residue_re: Vec<f64>,
    pub residue_im: Vec<f64>,
    /// Number of model orders in which the pole was stable.
    pub stable_orders: usize,
}

impl Mode {
    /// Complex residues per channel.
    pub fn residues(&self) -> Vec<Complex64> {
        self.residue_re
            .iter()
            .zip(&self.residue_im)
            .map(|(&r, &i)| Complex64::new(r, i))
            .collect()
    }
    /// Mode shape: residues rotated and scaled so that the largest component is real, +1.
    pub fn shape(&self) -> Vec<Complex64> {
        let r = self.residues();
        let big = r.iter().cloned().fold(Complex64::new(0.0, 0.0), |a, b| {
            if b.norm() > a.norm() {
                b
            } else {
                a
            }
        });
        if big.norm() == 0.0 {
            return r;
        }
        r.iter().map(|c| c / big).collect()
    }
}

/// LSCF poles of one model order (common denominator over all channels), as λ (rad/s).
fn lscf_poles(w: &[f64], h: &[Vec<Complex64>], order: usize, ts: f64) -> Result<Vec<Complex64>> {
    let nf = w.len();
    let m = order;
    let nb = m + 1;
    // basis Ω_k^j = exp(i ω_k Ts j)
    let mut x = DMatrix::<Complex64>::zeros(nf, nb);
    for k in 0..nf {
        for j in 0..nb {
            x[(k, j)] = Complex64::from_polar(1.0, w[k] * ts * j as f64);
        }
    }
    // For each output the real stacked [X, −diag(H)X] is QR-factorised; the lower-right
    // block R22 of R satisfies R22ᵀR22 = T − SᵀR⁻¹S (the reduced normal matrix) without
    // squaring the condition number. The R22 blocks of all outputs are stacked and the
    // constrained problem min ‖R22·α‖, α_m = 1 is solved by least squares (SVD).
    let mut stack = DMatrix::<f64>::zeros(h.len() * nb, nb);
    for (oi, ho) in h.iter().enumerate() {
        let mut k = DMatrix::<f64>::zeros(2 * nf, 2 * nb);
        for i in 0..nf {
            let s = -ho[i];
            for j in 0..nb {
                let xv = x[(i, j)];
                let yv = xv * s;
                k[(2 * i, j)] = xv.re;
                k[(2 * i + 1, j)] = xv.im;
                k[(2 * i, nb + j)] = yv.re;
                k[(2 * i + 1, nb + j)] = yv.im;
            }
        }
        let r = k.qr().r();
        stack
            .view_mut((oi * nb, 0), (nb, nb))
            .copy_from(&r.view((nb, nb), (nb, nb)));
    }
    let a = stack.columns(0, m).into_owned();
    let b = -stack.column(m).into_owned();
    if a.iter().chain(b.iter()).any(|v| !v.is_finite()) {
        return Err(Error::Numerical(format!(
            "LSCF order {order}: non-finite normal equations (overflow)"
        )));
    }
    let alpha = nalgebra::SVD::try_new(a, true, true, f64::EPSILON, MAX_ITERATIONS)
        .ok_or_else(|| Error::Numerical(format!("LSCF order {order}: the SVD does not converge")))?
        .solve(&b, 1e-14)
        .map_err(|e| Error::Numerical(format!("LSCF solve: {e}")))?;
    if alpha.iter().any(|v| !v.is_finite()) {
        return Err(Error::Numerical(format!(
            "LSCF order {order}: non-finite denominator coefficients"
        )));
    }
    // companion matrix of z^m + α_{m-1} z^{m-1} + ... + α_0
    let mut c = DMatrix::<f64>::zeros(m, m);
    for i in 0..m {
        c[(0, i)] = -alpha[m - 1 - i];
    }
    for i in 1..m {
        c[(i, i - 1)] = 1.0;
    }
    let roots = nalgebra::Schur::try_new(c, f64::EPSILON, MAX_ITERATIONS)
        .ok_or_else(|| {
            Error::Numerical(format!(
                "LSCF order {order}: the companion matrix's eigenvalues do not converge"
            ))
        })?
        .complex_eigenvalues();
    Ok(roots
        .iter()
        .filter(|z| z.norm() > 0.0)
        .map(|z| z.ln() / ts)
        .collect())
}

/// Least-squares frequency-domain residues for fixed poles (LSFD), per channel.
fn lsfd(w: &[f64], h: &[Complex64], poles: &[Complex64], p: i32) -> Result<Vec<Complex64>> {
    let nf = w.len();
    let nm = poles.len();
    let nu = 2 * nm + 2;
    let mut a = DMatrix::<f64>::zeros(2 * nf, nu);
    let mut b = DVector::<f64>::zeros(2 * nf);
    for k in 0..nf {
        let s = Complex64::new(0.0, w[k]);
        let g = s.powi(p);
        let mut cols = Vec::with_capacity(nu);
        for l in poles {
            let t1 = 1.0 / (s - l);
            let t2 = 1.0 / (s - l.conj());
            cols.push(g * (t1 + t2)); // Re R
            cols.push(g * Complex64::new(0.0, 1.0) * (t1 - t2)); // Im R
        }
        cols.push(g); // U
        cols.push(g / (s * s)); // L
        for (j, c) in cols.iter().enumerate() {
            a[(2 * k, j)] = c.re;
            a[(2 * k + 1, j)] = c.im;
        }
        b[2 * k] = h[k].re;
        b[2 * k + 1] = h[k].im;
    }
    // column scaling for conditioning
    let scales: Vec<f64> = (0..nu).map(|j| a.column(j).norm().max(1e-300)).collect();
    for j in 0..nu {
        let sj = scales[j];
        a.column_mut(j).iter_mut().for_each(|v| *v /= sj);
    }
    if a.iter().chain(b.iter()).any(|v| !v.is_finite()) {
        return Err(Error::Numerical(
            "LSFD: non-finite least-squares matrix (overflow)".into(),
        ));
    }
    let svd = nalgebra::SVD::try_new(a, true, true, f64::EPSILON, MAX_ITERATIONS)
        .ok_or_else(|| Error::Numerical("LSFD: the SVD does not converge".into()))?;
    let sol = svd
        .solve(&b, 1e-12)
        .map_err(|e| Error::Numerical(e.to_string()))?;
    Ok((0..nm)
        .map(|r| {
            Complex64::new(
                sol[2 * r] / scales[2 * r],
                sol[2 * r + 1] / scales[2 * r + 1],
            )
        })
        .collect())
}

/// Fit modes (frequency, damping, residues/mode shape) to a set of FRFs sharing one reference,
/// over the band `[f_lo_hz, f_hi_hz]` of `opts`.
///
/// Method: LSCF (least-squares complex-frequency, common-denominator, z-domain basis
/// exp(iωTs·j), Ts = 1/(2 f_hi)) at every order `min_order..=max_order` (even orders), each
/// channel normalised to unit peak so all channels weigh equally; physical poles (ζ in
/// (0, max_damping], f in band) that recur in consecutive orders within the tolerances are
/// "stable"; stable poles are clustered in frequency and each cluster's pole from the highest
/// order is kept (the `n_modes` clusters stable in most orders, or all clusters stable in
/// ≥ `min_stable` orders). Residues then come from an LSFD least-squares fit with the model of
/// [`FrfKind`] including real upper/lower residual terms.
pub fn fit_modes(
    frequency_hz: &[f64],
    frfs: &[&[Complex64]],
    opts: &ModalFitOptions,
) -> Result<Vec<Mode>> {
    Ok(fit_modes_with_diagram(frequency_hz, frfs, opts)?.0)
}

/// [`fit_modes`] and the stabilisation diagram it selected the poles from.
pub fn fit_modes_with_diagram(
    frequency_hz: &[f64],
    frfs: &[&[Complex64]],
    opts: &ModalFitOptions,
) -> Result<(Vec<Mode>, StabilisationDiagram)> {
    let (idx, w, diagram) = stabilisation(frequency_hz, frfs, opts)?;
    let mut prev: &[(f64, f64, Complex64)] = &[];
    // stable poles: (f, zeta, pole, order)
    let mut stable: Vec<(f64, f64, Complex64, usize)> = Vec::new();
    for (o, cur) in &diagram {
        for &(f, z, l) in cur {
            let ftol = opts.freq_tolerance.max(opts.freq_tolerance_per_damping * z);
            let ok = prev.iter().any(|&(fp, zp, _)| {
                (f - fp).abs() <= ftol * f && (z - zp).abs() <= opts.damping_tolerance * z
            });
            if ok {
                stable.push((f, z, l, *o));
            }
        }
        prev = cur;
    }
    let modes = fit_from_stable(frfs, opts, idx, w, stable)?;
    Ok((modes, diagram))
}

/// Stabilisation diagram: for each LSCF order scanned by [`fit_modes`], the physical poles as
/// (frequency Hz, damping ratio, λ).
pub fn stabilisation_diagram(
    frequency_hz: &[f64],
    frfs: &[&[Complex64]],
    opts: &ModalFitOptions,
) -> Result<StabilisationDiagram> {
    Ok(stabilisation(frequency_hz, frfs, opts)?.2)
}

/// Per model order: the physical poles (frequency Hz, damping ratio, λ rad/s).
pub type StabilisationDiagram = Vec<(usize, Vec<(f64, f64, Complex64)>)>;

fn stabilisation(
    frequency_hz: &[f64],
    frfs: &[&[Complex64]],
    opts: &ModalFitOptions,
) -> Result<(Vec<usize>, Vec<f64>, StabilisationDiagram)> {
    if frfs.is_empty() {
        return Err(Error::Nothing("FRFs"));
    }
    if !(opts.f_lo_hz.is_finite() && opts.f_hi_hz.is_finite() && opts.f_lo_hz < opts.f_hi_hz) {
        return Err(Error::Malformed {
            what: format!("modal fit band {}..{} Hz", opts.f_lo_hz, opts.f_hi_hz),
            expected: "finite lo < hi",
        });
    }
    if let Some(k) = frequency_hz.iter().position(|f| !f.is_finite()) {
        return Err(Error::NotFinite {
            what: format!("modal fit: frequency line {} ({})", k + 1, frequency_hz[k]),
        });
    }
    for (c, f) in frfs.iter().enumerate() {
        if f.len() < frequency_hz.len() {
            return Err(Error::Length {
                what: format!("modal fit: FRF {} (one value per frequency line)", c + 1),
                found: f.len(),
                expected: frequency_hz.len(),
            });
        }
        if let Some(k) = f
            .iter()
            .position(|v| !v.re.is_finite() || !v.im.is_finite())
        {
            return Err(Error::NotFinite {
                what: format!(
                    "modal fit: FRF {} at line {} ({} Hz, value {})",
                    c + 1,
                    k + 1,
                    frequency_hz.get(k).copied().unwrap_or(f64::NAN),
                    f[k]
                ),
            });
        }
    }
    let idx: Vec<usize> = (0..frequency_hz.len())
        .filter(|&i| {
            frequency_hz[i] >= opts.f_lo_hz
                && frequency_hz[i] <= opts.f_hi_hz
                && frequency_hz[i] > 0.0
        })
        .collect();
    let w: Vec<f64> = idx.iter().map(|&i| 2.0 * PI * frequency_hz[i]).collect();
    if w.len() < opts.lines_needed() {
        return Err(Error::TooShort(format!(
            "{} lines in {}–{} Hz, need ≥ {}",
            w.len(),
            opts.f_lo_hz,
            opts.f_hi_hz,
            opts.lines_needed()
        )));
    }
    let max_order = opts.highest_order(w.len());
    let h: Vec<Vec<Complex64>> = frfs
        .iter()
        .map(|f| {
            let v: Vec<Complex64> = idx.iter().map(|&i| f[i]).collect();
            let mx = v.iter().map(|c| c.norm()).fold(0.0, f64::max);
            // (a peak above ~1e308 overflows |H|: scaled by its parts instead)
            let mx = if mx.is_finite() {
                mx
            } else {
                v.iter()
                    .map(|c| c.re.abs().max(c.im.abs()))
                    .fold(0.0, f64::max)
            };
            let s = if mx > 0.0 { 1.0 / mx } else { 1.0 };
            v.iter().map(|c| c * s).collect()
        })
        .collect();
    let ts = 1.0 / (2.0 * opts.f_hi_hz);
    let phys = |poles: Vec<Complex64>| -> Vec<(f64, f64, Complex64)> {
        let mut v: Vec<_> = poles
            .into_iter()
            .filter(|l| l.im > 0.0)
            .map(|l| {
                let wn = l.norm();
                (wn / (2.0 * PI), -l.re / wn, l)
            })
            .filter(|&(f, z, _)| {
                z > 0.0 && z <= opts.max_damping && f >= opts.f_lo_hz && f <= opts.f_hi_hz
            })
            .collect();
        v.sort_by(|a, b| a.0.total_cmp(&b.0));
        v
    };
    let mut orders: Vec<usize> = (opts.min_order.max(2)..=max_order)
        .filter(|o| o % 2 == 0)
        .collect();
    if orders.is_empty() {
        orders.push(max_order.max(2));
    }
    let mut diagram = Vec::new();
    for &o in &orders {
        if let Ok(p) = lscf_poles(&w, &h, o, ts) {
            diagram.push((o, phys(p)));
        }
    }
    Ok((idx, w, diagram))
}

fn fit_from_stable(
    frfs: &[&[Complex64]],
    opts: &ModalFitOptions,
    idx: Vec<usize>,
    w: Vec<f64>,
    mut stable: Vec<(f64, f64, Complex64, usize)>,
) -> Result<Vec<Mode>> {
    stable.sort_by(|a, b| a.0.total_cmp(&b.0));
    // cluster
    let mut clusters: Vec<Vec<(f64, f64, Complex64, usize)>> = Vec::new();
    for s in stable {
        match clusters.last_mut() {
            Some(c)
                if (s.0 - c.last().unwrap().0).abs()
                    <= opts
                        .freq_tolerance
                        .max(opts.freq_tolerance_per_damping * s.1)
                        * s.0 =>
            {
                c.push(s)
            }
            _ => clusters.push(vec![s]),
        }
    }
    let mut picked: Vec<(usize, Complex64)> = clusters
        .iter()
        .map(|c| {
            // representative: the pole closest to the cluster's median frequency and damping
            let med = |mut v: Vec<f64>| {
                v.sort_by(|a, b| a.total_cmp(b));
                v[v.len() / 2]
            };
            let fm = med(c.iter().map(|s| s.0).collect());
            let zm = med(c.iter().map(|s| s.1).collect());
            let best = c
                .iter()
                .min_by(|a, b| {
                    let da = ((a.0 - fm) / fm).powi(2) + ((a.1 - zm) / zm * 0.05).powi(2);
                    let db = ((b.0 - fm) / fm).powi(2) + ((b.1 - zm) / zm * 0.05).powi(2);
                    da.total_cmp(&db)
                })
                .unwrap();
            let distinct_orders = {
                let mut o: Vec<usize> = c.iter().map(|s| s.3).collect();
                o.dedup();
                o.len()
            };
            (distinct_orders, best.2)
        })
        .collect();
    match opts.n_modes {
        Some(n) => {
            picked.sort_by(|a, b| b.0.cmp(&a.0));
            picked.truncate(n);
        }
        None => picked.retain(|p| p.0 >= opts.min_stable),
    }
    picked.sort_by(|a, b| a.1.norm().total_cmp(&b.1.norm()));
    if picked.is_empty() {
        return Ok(Vec::new());
    }
    let poles: Vec<Complex64> = picked.iter().map(|p| p.1).collect();
    // residues on the original (unnormalised) FRFs
    let p = opts.frf_kind.power();
    let mut res = vec![Vec::new(); poles.len()];
    for f in frfs {
        let v: Vec<Complex64> = idx.iter().map(|&i| f[i]).collect();
        let r = lsfd(&w, &v, &poles, p)?;
        for (m, c) in r.into_iter().enumerate() {
            res[m].push(c);
        }
    }
    Ok(picked
        .iter()
        .zip(res)
        .map(|(&(count, l), r)| {
            let wn = l.norm();
            Mode {
                frequency_hz: wn / (2.0 * PI),
                damping_ratio: -l.re / wn,
                pole_re: l.re,
                pole_im: l.im,
                residue_re: r.iter().map(|c| c.re).collect(),
                residue_im: r.iter().map(|c| c.im).collect(),
                stable_orders: count,
            }
        })
        .collect())
}

/// Modal assurance criterion |aᴴb|² / ((aᴴa)(bᴴb)) of two complex shape vectors.
pub fn mac(a: &[Complex64], b: &[Complex64]) -> f64 {
    let ab: Complex64 = a.iter().zip(b).map(|(x, y)| x.conj() * y).sum();
    let aa: f64 = a.iter().map(|x| x.norm_sqr()).sum();
    let bb: f64 = b.iter().map(|x| x.norm_sqr()).sum();
    if aa == 0.0 || bb == 0.0 {
        return 0.0;
    }
    ab.norm_sqr() / (aa * bb)
}

/// MAC matrix: entry [i][j] = mac(a[i], b[j]).
pub fn mac_matrix(a: &[Vec<Complex64>], b: &[Vec<Complex64>]) -> Vec<Vec<f64>> {
    a.iter()
        .map(|x| b.iter().map(|y| mac(x, y)).collect())
        .collect()
}
