//! Local modal estimator: a few modes refined over their own band, for damped or overlapping
//! modes whose residues the global LSCF + LSFD fit gets wrong.
//!
//! Model over the band (all channels share the poles, each has its own residues):
//! `H_c(ω) = (iω)^p · Σ_r [R_cr/(iω − λ_r) + R_cr*/(iω − λ_r*)] + Σ_k b_ck x^k`,
//! x = (ω − ω_mid)/(ω_hi − ω_lo), with the refined poles λ_r free, the neighbouring poles
//! (`fixed`) held (their residues still fitted: their skirts cross the band) and a complex
//! polynomial background (the heavily damped and far modes). The band is
//! `[min f_r(1 − h ζ_r), max f_r(1 + h ζ_r)]` (h = `half_widths`, the half-power band is h = 1).
//! Residues and background are linear: they are projected out (variable projection) and the
//! poles alone are found by Levenberg–Marquardt on the residual weighted by 1/|H| per line
//! (lab noise is relative to |H|: each line counts by its own signal-to-noise ratio).

use crate::modal::{FrfKind, Mode};
use crate::{Complex64, Error, Result};
use nalgebra::{DMatrix, DVector};
use std::f64::consts::PI;

/// Options of [`fit_local`]. `Default`: band ±2.5 half-power half-widths, background of 2
/// complex terms (constant + slope), accelerance, 50 iterations.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct LocalFitOptions {
    /// Band half-width per mode in units of ζ·f (1 = the half-power band).
    pub half_widths: f64,
    /// Complex polynomial background terms per channel (1 = constant, 2 = + slope, ...).
    pub background_terms: usize,
    pub frf_kind: FrfKind,
    /// Levenberg–Marquardt iteration bound.
    pub max_iterations: usize,
}

impl Default for LocalFitOptions {
    fn default() -> Self {
        LocalFitOptions {
            half_widths: 2.5,
            background_terms: 2,
            frf_kind: FrfKind::Accelerance,
            max_iterations: 50,
        }
    }
}

/// Result of [`fit_local`].
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct LocalFit {
    /// The refined modes, in the order of the start poles (`stable_orders` 0).
    pub modes: Vec<Mode>,
    /// The band fitted, Hz, and its number of lines.
    pub band_hz: (f64, f64),
    pub lines: usize,
    /// RMS of the weighted residual (≈ the relative noise per line part when the model fits).
    pub relative_rms: f64,
    /// Sum of the squared weighted residuals.
    pub cost: f64,
    pub iterations: usize,
    /// A pole the fit added to the start poles ([`fit_local_searching`]), with its test.
    pub added: Option<AddedPole>,
}

/// A pole [`fit_local_searching`] added: a mode the global fit missed in the band.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct AddedPole {
    /// Index of the added mode in [`LocalFit::modes`].
    pub mode: usize,
    /// F statistic of the cost drop per added unknown over the residual per degree of freedom
    /// left (accepted at ≥ [`ADD_POLE_F`]), and the relative cost drop (≥ [`ADD_POLE_DROP`]).
    pub f_statistic: f64,
    pub cost_drop: f64,
}

/// The F statistic an added pole must reach (far beyond any F table's 0.1 % point for these
/// degrees of freedom, ≈ 2–3: a pole that only fits noise does not).
pub const ADD_POLE_F: f64 = 20.0;
/// The relative cost drop an added pole must give (a real mode missing from the model leaves
/// a residual well above the noise; 30 %).
pub const ADD_POLE_DROP: f64 = 0.3;
/// Damping limit of an added pole (beyond it a pole fits the background, not a mode).
pub const ADD_POLE_MAX_DAMPING: f64 = 0.2;

impl LocalFitOptions {
    /// Fewest lines a fit of `n` free and `n_fixed` held poles can use: more real equations
    /// (2 per line) than unknowns per channel (2 per pole, 2 per background term) plus the
    /// 2 per free pole, and 4 to spare.
    pub fn lines_needed(&self, n: usize, n_fixed: usize) -> usize {
        (2 * (n + n_fixed) + 2 * self.background_terms + 2 * n + 4).div_ceil(2)
    }
    /// The band of start poles `poles` (λ, rad/s).
    pub fn band_of(&self, poles: &[Complex64]) -> (f64, f64) {
        let mut lo = f64::INFINITY;
        let mut hi = 0f64;
        for l in poles {
            let (f, z) = (l.norm() / (2.0 * PI), -l.re / l.norm());
            lo = lo.min(f * (1.0 - self.half_widths * z));
            hi = hi.max(f * (1.0 + self.half_widths * z));
        }
        (lo.max(0.0), hi)
    }
}

struct Problem<'a> {
    s: Vec<Complex64>,
    x: Vec<f64>,
    /// Weighted FRFs per channel, on the band's lines.
    h: Vec<Vec<Complex64>>,
    wt: Vec<Vec<f64>>,
    fixed: &'a [Complex64],
    p: i32,
    nb: usize,
}

impl Problem<'_> {
    /// Columns of the linear model for poles `free` (+ the fixed ones), per line.
    fn basis(&self, free: &[Complex64]) -> Vec<Vec<Complex64>> {
        let mut cols = Vec::new();
        for l in free.iter().chain(self.fixed) {
            let (a, b): (Vec<_>, Vec<_>) = self
                .s
                .iter()
                .map(|&s| {
                    let g = s.powi(self.p);
                    let t1 = 1.0 / (s - l);
                    let t2 = 1.0 / (s - l.conj());
                    (g * (t1 + t2), g * Complex64::new(0.0, 1.0) * (t1 - t2))
                })
                .unzip();
            cols.push(a);
            cols.push(b);
        }
        for k in 0..self.nb {
            let c: Vec<Complex64> = self
                .x
                .iter()
                .map(|&x| Complex64::new(x.powi(k as i32), 0.0))
                .collect();
            cols.push(c.iter().map(|v| v * Complex64::new(0.0, 1.0)).collect());
            cols.push(c);
        }
        cols
    }

    /// Weighted residual of every channel (re, im stacked) and the linear coefficients.
    fn solve(&self, free: &[Complex64]) -> Result<(Vec<f64>, Vec<DVector<f64>>)> {
        let cols = self.basis(free);
        let nl = self.s.len();
        let mut res = Vec::with_capacity(2 * nl * self.h.len());
        let mut coefs = Vec::new();
        for (h, w) in self.h.iter().zip(&self.wt) {
            let mut a = DMatrix::<f64>::zeros(2 * nl, cols.len());
            let mut b = DVector::<f64>::zeros(2 * nl);
            for k in 0..nl {
                for (j, c) in cols.iter().enumerate() {
                    a[(2 * k, j)] = c[k].re * w[k];
                    a[(2 * k + 1, j)] = c[k].im * w[k];
                }
                b[2 * k] = h[k].re * w[k];
                b[2 * k + 1] = h[k].im * w[k];
            }
            let scales: Vec<f64> = (0..cols.len())
                .map(|j| a.column(j).norm().max(1e-300))
                .collect();
            for (j, sj) in scales.iter().enumerate() {
                a.column_mut(j).iter_mut().for_each(|v| *v /= sj);
            }
            if a.iter().any(|v| !v.is_finite()) {
                return Err(Error::Numerical(
                    "local fit: non-finite model columns".into(),
                ));
            }
            let svd = nalgebra::SVD::try_new(a.clone(), true, true, f64::EPSILON, 100_000)
                .ok_or_else(|| Error::Numerical("local fit: the SVD does not converge".into()))?;
            let mut sol = svd
                .solve(&b, 1e-12)
                .map_err(|e| Error::Numerical(e.to_string()))?;
            let r = &a * &sol - &b;
            res.extend(r.iter());
            for (j, sj) in scales.iter().enumerate() {
                sol[j] /= sj;
            }
            coefs.push(sol);
        }
        Ok((res, coefs))
    }
}

fn to_poles(th: &[f64]) -> Vec<Complex64> {
    th.chunks(2).map(|c| Complex64::new(c[0], c[1])).collect()
}

fn norm2(v: &[f64]) -> f64 {
    v.iter().map(|x| x * x).sum()
}

/// Refines the modes with start poles `start` (λ rad/s, upper half plane) over their own
/// band of `frequency_hz`/`frfs`, with the neighbouring poles `fixed` held. The refined poles
/// must stay in the band with 0 < ζ < 1, else the fit is refused (the caller keeps its start).
pub fn fit_local(
    frequency_hz: &[f64],
    frfs: &[&[Complex64]],
    start: &[Complex64],
    fixed: &[Complex64],
    opts: &LocalFitOptions,
) -> Result<LocalFit> {
    if start.is_empty() || frfs.is_empty() {
        return Err(Error::Nothing(if start.is_empty() {
            "start pole for the local fit"
        } else {
            "FRF for the local fit"
        }));
    }
    if let Some(l) = start
        .iter()
        .chain(fixed)
        .find(|l| !(l.re < 0.0 && l.im > 0.0 && l.re.is_finite() && l.im.is_finite()))
    {
        return Err(Error::Malformed {
            what: format!("local fit: pole {l}"),
            expected: "a stable pole of the upper half plane (re < 0 < im)",
        });
    }
    fit_in_band(frequency_hz, frfs, start, fixed, opts, opts.band_of(start))
}

/// [`fit_local`], then one more pole tried: started at 5 frequencies across the band (the
/// mean damping of the fitted modes), the best kept when it passes the F test
/// ([`ADD_POLE_F`], [`ADD_POLE_DROP`], ζ ≤ [`ADD_POLE_MAX_DAMPING`], in the band, not within
/// 0.5 % of another pole); the result is then refitted over the band of all its poles. For
/// two overlapping modes of which the global fit found one.
pub fn fit_local_searching(
    frequency_hz: &[f64],
    frfs: &[&[Complex64]],
    start: &[Complex64],
    fixed: &[Complex64],
    opts: &LocalFitOptions,
) -> Result<LocalFit> {
    let first = fit_local(frequency_hz, frfs, start, fixed, opts)?;
    let band = first.band_hz;
    let poles: Vec<Complex64> = first
        .modes
        .iter()
        .map(|m| Complex64::new(m.pole_re, m.pole_im))
        .collect();
    let zeta = first.modes.iter().map(|m| m.damping_ratio).sum::<f64>() / poles.len() as f64;
    let n = poles.len();
    let nch = frfs.len();
    let unknowns = 2 * (n + 1) + nch * (2 * (n + 1 + fixed.len()) + 2 * opts.background_terms);
    let equations = 2 * first.lines * nch;
    if equations <= unknowns {
        return Ok(first);
    }
    let mut best: Option<LocalFit> = None;
    for k in 1..=5 {
        let f = band.0 + (band.1 - band.0) * k as f64 / 6.0;
        let wn = 2.0 * PI * f;
        let seed = Complex64::new(-zeta * wn, wn * (1.0 - zeta * zeta).sqrt());
        let mut s = poles.clone();
        s.push(seed);
        let Ok(fit) = fit_in_band(frequency_hz, frfs, &s, fixed, opts, band) else {
            continue;
        };
        let new = &fit.modes[n];
        let distinct = fit.modes[..n]
            .iter()
            .all(|m| (m.frequency_hz - new.frequency_hz).abs() > 0.005 * new.frequency_hz);
        if distinct
            && new.damping_ratio <= ADD_POLE_MAX_DAMPING
            && best.as_ref().is_none_or(|b| fit.cost < b.cost)
        {
            best = Some(fit);
        }
    }
    let Some(two) = best else {
        return Ok(first);
    };
    let added = 2 + 2 * nch;
    let drop = 1.0 - two.cost / first.cost;
    let f_stat = ((first.cost - two.cost) / added as f64)
        / (two.cost / (equations - unknowns) as f64).max(1e-300);
    if !(f_stat >= ADD_POLE_F && drop >= ADD_POLE_DROP) {
        return Ok(first);
    }
    let all: Vec<Complex64> = two
        .modes
        .iter()
        .map(|m| Complex64::new(m.pole_re, m.pole_im))
        .collect();
    let mut out = fit_local(frequency_hz, frfs, &all, fixed, opts).unwrap_or(two);
    out.added = Some(AddedPole {
        mode: n,
        f_statistic: f_stat,
        cost_drop: drop,
    });
    Ok(out)
}

fn fit_in_band(
    frequency_hz: &[f64],
    frfs: &[&[Complex64]],
    start: &[Complex64],
    fixed: &[Complex64],
    opts: &LocalFitOptions,
    (lo, hi): (f64, f64),
) -> Result<LocalFit> {
    let idx: Vec<usize> = (0..frequency_hz.len())
        .filter(|&i| frequency_hz[i] >= lo && frequency_hz[i] <= hi && frequency_hz[i] > 0.0)
        .collect();
    let need = opts.lines_needed(start.len(), fixed.len());
    if idx.len() < need {
        return Err(Error::TooShort(format!(
            "{} lines in {lo:.2}–{hi:.2} Hz, need ≥ {need}",
            idx.len()
        )));
    }
    let w: Vec<f64> = idx.iter().map(|&i| 2.0 * PI * frequency_hz[i]).collect();
    let (w0, w1) = (w[0], w[w.len() - 1]);
    let mut h = Vec::new();
    let mut wt = Vec::new();
    for (c, f) in frfs.iter().enumerate() {
        let v: Vec<Complex64> = idx.iter().map(|&i| f[i]).collect();
        if v.iter().any(|z| !z.re.is_finite() || !z.im.is_finite()) {
            return Err(Error::NotFinite {
                what: format!("local fit: FRF {} in {lo:.2}–{hi:.2} Hz", c + 1),
            });
        }
        let peak = v.iter().map(|z| z.norm()).fold(0.0, f64::max);
        // 1/|H|, bounded at 1e6/peak so that a zero line does not take all the weight
        wt.push(
            v.iter()
                .map(|z| 1.0 / z.norm().max(1e-6 * peak).max(1e-300))
                .collect(),
        );
        h.push(v);
    }
    let prob = Problem {
        s: w.iter().map(|&x| Complex64::new(0.0, x)).collect(),
        x: w.iter()
            .map(|&x| (x - 0.5 * (w0 + w1)) / (w1 - w0).max(1e-300))
            .collect(),
        h,
        wt,
        fixed,
        p: match opts.frf_kind {
            FrfKind::Receptance => 0,
            FrfKind::Mobility => 1,
            FrfKind::Accelerance => 2,
        },
        nb: opts.background_terms,
    };
    // Levenberg–Marquardt on the pole parameters (Re λ, Im λ), forward-difference Jacobian.
    let mut th: Vec<f64> = start.iter().flat_map(|l| [l.re, l.im]).collect();
    let scale: Vec<f64> = th.iter().map(|v| v.abs().max(1e-6)).collect();
    let (mut r, _) = prob.solve(&to_poles(&th))?;
    let mut cost = norm2(&r);
    let mut mu = 1e-3;
    let mut iterations = 0;
    for _ in 0..opts.max_iterations {
        iterations += 1;
        let n = th.len();
        let mut jac = DMatrix::<f64>::zeros(r.len(), n);
        for j in 0..n {
            let mut t = th.clone();
            let d = 1e-7 * scale[j];
            t[j] += d;
            let (rj, _) = prob.solve(&to_poles(&t))?;
            for (i, v) in rj.iter().enumerate() {
                jac[(i, j)] = (v - r[i]) / d * scale[j];
            }
        }
        let g = jac.transpose() * DVector::from_column_slice(&r);
        let jtj = jac.transpose() * &jac;
        let mut improved = false;
        let mut converged = false;
        for _ in 0..20 {
            let mut a = jtj.clone();
            for j in 0..n {
                a[(j, j)] += mu * jtj[(j, j)].max(1e-12);
            }
            let Some(step) = a.lu().solve(&(-&g)) else {
                mu *= 10.0;
                continue;
            };
            let t: Vec<f64> = th
                .iter()
                .zip(step.iter())
                .zip(&scale)
                .map(|((x, d), s)| x + d * s)
                .collect();
            let poles = to_poles(&t);
            if poles.iter().any(|l| l.re >= 0.0 || l.im <= 0.0) {
                mu *= 10.0;
                continue;
            }
            let (rt, _) = prob.solve(&poles)?;
            let ct = norm2(&rt);
            if ct < cost {
                converged = (cost - ct) <= 1e-12 * cost;
                th = t;
                r = rt;
                cost = ct;
                mu = (mu / 3.0).max(1e-12);
                improved = true;
                break;
            }
            mu *= 10.0;
        }
        if !improved || converged {
            break;
        }
    }
    let poles = to_poles(&th);
    let (_, coefs) = prob.solve(&poles)?;
    let mut modes = Vec::new();
    for (k, l) in poles.iter().enumerate() {
        let (f, z) = (l.norm() / (2.0 * PI), -l.re / l.norm());
        if !(f >= lo && f <= hi && z > 0.0 && z < 1.0) {
            return Err(Error::Numerical(format!(
                "local fit over {lo:.2}–{hi:.2} Hz: pole {} left the band ({f:.3} Hz, ζ {z:.3})",
                k + 1
            )));
        }
        modes.push(Mode {
            frequency_hz: f,
            damping_ratio: z,
            pole_re: l.re,
            pole_im: l.im,
            residue_re: coefs.iter().map(|c| c[2 * k]).collect(),
            residue_im: coefs.iter().map(|c| c[2 * k + 1]).collect(),
            stable_orders: 0,
        });
    }
    let n_res = (r.len() as f64).max(1.0);
    Ok(LocalFit {
        modes,
        band_hz: (lo, hi),
        lines: idx.len(),
        relative_rms: (cost / n_res).sqrt(),
        cost,
        iterations,
        added: None,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Accelerance of a 3-DOF chain with proportional (Rayleigh) damping: analytic poles
    /// and residues (mass-normalised modes φ: R_cr = φ_c φ_ref / (2 i ω_d)).
    fn three_dof(f: &[f64]) -> (Vec<Vec<Complex64>>, Vec<Complex64>, Vec<Vec<Complex64>>) {
        // modal data chosen directly: ω_n, ζ, and mass-normalised shapes (orthonormal)
        let fnat = [40.0, 43.0, 47.0];
        let zeta = [0.03, 0.08, 0.06];
        let s3 = 3f64.sqrt();
        let s2 = 2f64.sqrt();
        let s6 = 6f64.sqrt();
        let phi = [
            [1.0 / s3, 1.0 / s3, 1.0 / s3],
            [1.0 / s2, 0.0, -1.0 / s2],
            [1.0 / s6, -2.0 / s6, 1.0 / s6],
        ];
        let poles: Vec<Complex64> = (0..3)
            .map(|r| {
                let wn = 2.0 * PI * fnat[r];
                Complex64::new(-zeta[r] * wn, wn * (1.0 - zeta[r] * zeta[r]).sqrt())
            })
            .collect();
        let reference = 0;
        let res: Vec<Vec<Complex64>> = (0..3)
            .map(|r| {
                (0..3)
                    .map(|c| {
                        Complex64::new(phi[r][c] * phi[r][reference], 0.0)
                            / Complex64::new(0.0, 2.0 * poles[r].im)
                    })
                    .collect()
            })
            .collect();
        let h = (0..3)
            .map(|c| {
                f.iter()
                    .map(|&fi| {
                        let s = Complex64::new(0.0, 2.0 * PI * fi);
                        (0..3)
                            .map(|r| {
                                let a = res[r][c];
                                s * s * (a / (s - poles[r]) + a.conj() / (s - poles[r].conj()))
                            })
                            .sum()
                    })
                    .collect()
            })
            .collect();
        (h, poles, res)
    }

    #[test]
    fn noise_free_three_dof_gives_the_analytic_poles_and_residues() {
        let f: Vec<f64> = (0..800).map(|k| k as f64 * 0.125).collect();
        let (h, poles, res) = three_dof(&f);
        let refs: Vec<&[Complex64]> = h.iter().map(|v| v.as_slice()).collect();
        // start 1.5 % off in frequency and 20 % in damping, the 40 Hz mode held at 1 % off
        let start: Vec<Complex64> = poles[1..]
            .iter()
            .map(|l| Complex64::new(l.re * 1.2, l.im * 1.015))
            .collect();
        let fixed = [poles[0] * 1.0];
        let fit = fit_local(&f, &refs, &start, &fixed, &LocalFitOptions::default()).unwrap();
        for (m, r) in fit.modes.iter().zip(1..) {
            let l = Complex64::new(m.pole_re, m.pole_im);
            assert!(
                (l - poles[r]).norm() < 1e-7 * poles[r].norm(),
                "{l} vs {}",
                poles[r]
            );
            for (c, want) in res[r].iter().enumerate() {
                let got = m.residues()[c];
                assert!(
                    (got - want).norm() < 1e-6 * want.norm().max(1e-3),
                    "{got} vs {want}"
                );
            }
        }
    }

    #[test]
    fn refuses_too_few_lines_and_bad_poles() {
        let f: Vec<f64> = (0..100).map(|k| k as f64 * 5.0).collect();
        let (h, poles, _) = three_dof(&f);
        let refs: Vec<&[Complex64]> = h.iter().map(|v| v.as_slice()).collect();
        let e = fit_local(&f, &refs, &poles[1..], &[], &LocalFitOptions::default()).unwrap_err();
        assert!(e.to_string().contains("need ≥"), "{e}");
        let e = fit_local(&f, &refs, &[poles[0].conj()], &[], &Default::default()).unwrap_err();
        assert!(e.to_string().contains("upper half plane"), "{e}");
    }
}
