//! Normalised sensitivities of every mode's frequency and damping ratio to parameters.
//!
//! * [`Method::Differences`]: the whole modal analysis (statics, linearisation, eigen
//!   solution) at `p·e^{±h}`; each mode of the changed models is the nominal mode's match
//!   by MAC of the generalised-coordinate shapes ([`carvib_mech::tracking::track_modes`]),
//!   so crossing modes keep their identity. `∂ln f/∂ln p = (ln f₊ − ln f₋)/2h`,
//!   `∂ζ/∂ln p = (ζ₊ − ζ₋)/2h`.
//! * [`Method::Analytic`]: eigenvalue derivatives of the state matrix `A = [0 I; −M⁻¹K
//!   −M⁻¹C]`: `λ' = yᵀA'x / yᵀx` with the right and left eigenvectors `x`, `y` of the
//!   nominal `A`, and `A'` the central difference of the linearisation alone (no eigen
//!   solution of the changed models, no tracking).
//!
//! The step: K is itself a central difference of the generalised forces in carvib-mech
//! (relative step ~1e-6 in the coordinates), whose round-off in K is ~1e-9 relative; a
//! log step h = 1e-3 keeps the truncation error of the parameter difference at h²/6 ≈ 2e-7
//! and the round-off at ~1e-9/h = 1e-6 of the derivative — both far below what a
//! sensitivity table shows (the two methods agree to 4e-5 at the BiW's two close 2 Hz modes and
//! to 1e-6 elsewhere, `tests/sensitivity.rs`).

use crate::{Evaluator, Result};
use carvib_mech::linear::{state_matrix, try_inverse_iteration, Mode};
use carvib_mech::tracking::track_modes;
use carvib_model::{FrictionMode, Param, SceneParams};
use nalgebra::{Complex, DMatrix};
use serde::Serialize;

type C64 = Complex<f64>;

/// Modes below this frequency are rigid-body modes: no sensitivities (`None`).
pub const RIGID_HZ: f64 = 0.1;

/// How the derivatives are obtained.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Method {
    /// Central differences of the modal analysis, modes tracked by MAC.
    Differences,
    /// Eigenvalue derivatives of the state matrix (its derivative by differences).
    Analytic,
}

#[derive(Debug, Clone)]
pub struct SensitivityOptions {
    pub friction: FrictionMode,
    pub method: Method,
    /// Log step h of the parameter differences.
    pub step: f64,
    /// Smallest MAC that tracks a mode across the step ([`Method::Differences`]).
    pub min_mac: f64,
}

impl Default for SensitivityOptions {
    fn default() -> Self {
        SensitivityOptions {
            friction: FrictionMode::Stuck,
            method: Method::Differences,
            step: 1e-3,
            min_mac: 0.9,
        }
    }
}

/// A parameter as reported.
#[derive(Debug, Clone, Serialize)]
pub struct ParamInfo {
    pub selector: String,
    pub keys: Vec<String>,
    pub nominal: f64,
    pub quantity: String,
}

impl From<&Param> for ParamInfo {
    fn from(p: &Param) -> Self {
        ParamInfo {
            selector: p.selector.clone(),
            keys: p.keys.clone(),
            nominal: p.nominal,
            quantity: p.quantity().to_string(),
        }
    }
}

/// One mode's sensitivities, one entry per parameter (`None`: the mode could not be
/// tracked across the step).
#[derive(Debug, Clone, Serialize)]
pub struct ModeSensitivity {
    /// 1-based, as `carvib modes` numbers the modes.
    pub number: usize,
    pub label: String,
    pub frequency_hz: f64,
    pub damping_ratio: f64,
    /// `(p/f)·∂f/∂p`.
    pub frequency: Vec<Option<f64>>,
    /// `∂ζ/∂ln p` (ζ as a ratio, not in %).
    pub damping: Vec<Option<f64>>,
}

impl ModeSensitivity {
    /// Parameter indices by decreasing |frequency sensitivity| (untracked last).
    pub fn ranked(&self) -> Vec<usize> {
        let mut idx: Vec<usize> = (0..self.frequency.len()).collect();
        let key = |i: usize| self.frequency[i].map_or(-1.0, f64::abs);
        idx.sort_by(|&a, &b| key(b).total_cmp(&key(a)));
        idx
    }
}

#[derive(Debug, Clone, Serialize)]
pub struct Sensitivity {
    pub scene: String,
    pub model: String,
    pub friction: FrictionMode,
    pub method: Method,
    pub step: f64,
    pub params: Vec<ParamInfo>,
    pub modes: Vec<ModeSensitivity>,
}

/// Sensitivities of every mode of `scene` (at its file values) to `params`.
pub fn sensitivity(
    scene: &SceneParams,
    params: &[Param],
    opts: &SensitivityOptions,
) -> Result<Sensitivity> {
    let ev = Evaluator::new(scene.clone(), params.to_vec(), opts.friction);
    let n = params.len();
    let x0 = vec![0.0; n];
    let nominal = ev.evaluate(&x0)?;
    let h = opts.step;
    let nm = nominal.modes.len();
    let mut df = vec![vec![None; n]; nm];
    let mut dz = vec![vec![None; n]; nm];
    match opts.method {
        Method::Differences => {
            for j in 0..n {
                let mut side = Vec::new();
                for s in [h, -h] {
                    let mut x = x0.clone();
                    x[j] = s;
                    let e = ev.evaluate(&x)?;
                    let t = track_modes(&nominal.modes, &e.modes, opts.min_mac);
                    side.push((e.modes, t));
                }
                for i in 0..nm {
                    if let (Some(a), Some(b)) = (side[0].1[i], side[1].1[i]) {
                        let (ma, mb) = (&side[0].0[a.index], &side[1].0[b.index]);
                        df[i][j] = Some((ma.frequency_hz.ln() - mb.frequency_hz.ln()) / (2.0 * h));
                        dz[i][j] = Some((ma.damping_ratio - mb.damping_ratio) / (2.0 * h));
                    }
                }
            }
        }
        Method::Analytic => {
            let a0 = state_matrix(&nominal.lin);
            let ac: DMatrix<C64> = a0.map(|v| C64::new(v, 0.0));
            let act = ac.transpose();
            let vecs: Vec<Option<(nalgebra::DVector<C64>, nalgebra::DVector<C64>)>> = nominal
                .modes
                .iter()
                .map(|m| {
                    let x = try_inverse_iteration(&ac, m.eigenvalue)?;
                    let y = try_inverse_iteration(&act, m.eigenvalue)?;
                    Some((x, y))
                })
                .collect();
            for j in 0..n {
                let mut x = x0.clone();
                x[j] = h;
                let ap = state_matrix(&ev.linearize(&x)?.1);
                x[j] = -h;
                let am = state_matrix(&ev.linearize(&x)?.1);
                let da: DMatrix<C64> = ((ap - am) / (2.0 * h)).map(|v| C64::new(v, 0.0));
                for (i, m) in nominal.modes.iter().enumerate() {
                    let Some((xv, yv)) = &vecs[i] else { continue };
                    let num = (yv.transpose() * &da * xv)[(0, 0)];
                    let den = (yv.transpose() * xv)[(0, 0)];
                    if den.norm() == 0.0 {
                        continue;
                    }
                    let dl = num / den;
                    let (df_, dz_) = eigen_to_fz(m.eigenvalue, dl);
                    df[i][j] = Some(df_);
                    dz[i][j] = Some(dz_);
                }
            }
        }
    }
    // Rigid-body modes (f ≈ 0): a normalised frequency sensitivity has no meaning.
    for (i, m) in nominal.modes.iter().enumerate() {
        if m.frequency_hz < RIGID_HZ {
            df[i].iter_mut().for_each(|v| *v = None);
            dz[i].iter_mut().for_each(|v| *v = None);
        }
    }
    let modes = nominal
        .modes
        .iter()
        .enumerate()
        .map(|(i, m)| ModeSensitivity {
            number: i + 1,
            label: m.label.clone(),
            frequency_hz: m.frequency_hz,
            damping_ratio: m.damping_ratio,
            frequency: df[i].clone(),
            damping: dz[i].clone(),
        })
        .collect();
    Ok(Sensitivity {
        scene: scene.file.display().to_string(),
        model: nominal.mech.model.name.clone(),
        friction: opts.friction,
        method: opts.method,
        step: h,
        params: params.iter().map(ParamInfo::from).collect(),
        modes,
    })
}

/// `(∂ln f, ∂ζ)` of f = |λ|/2π, ζ = −Re λ/|λ| for an eigenvalue change `dλ`.
fn eigen_to_fz(l: C64, dl: C64) -> (f64, f64) {
    let r = l.norm();
    let dr = (l.conj() * dl).re / r;
    (dr / r, -dl.re / r + l.re * dr / (r * r))
}

/// The modes of a model, for callers that tabulate sensitivities with the mode list.
pub fn nominal_modes(scene: &SceneParams, friction: FrictionMode) -> Result<Vec<Mode>> {
    Ok(Evaluator::new(scene.clone(), vec![], friction)
        .evaluate(&[])?
        .modes)
}

impl Sensitivity {
    /// A text table: per mode, the parameters by decreasing |(p/f)·∂f/∂p| down to
    /// `min_abs` (at most `top` of them).
    pub fn table(&self, top: usize, min_abs: f64) -> String {
        use std::fmt::Write;
        let mut s = String::new();
        let _ = writeln!(
            s,
            "{}: normalised sensitivities ({} friction, {}), (p/f)·∂f/∂p and ∂ζ/∂ln p [% points]",
            self.model,
            match self.friction {
                FrictionMode::Stuck => "stuck",
                FrictionMode::Sliding => "sliding",
            },
            match self.method {
                Method::Differences => "central differences of the modal analysis",
                Method::Analytic => "eigenvalue derivatives",
            }
        );
        for m in &self.modes {
            let _ = writeln!(
                s,
                "\nmode {} {:.3} Hz  zeta {:.2} %  {}",
                m.number,
                m.frequency_hz,
                100.0 * m.damping_ratio,
                m.label
            );
            if m.frequency_hz < RIGID_HZ {
                let _ = writeln!(
                    s,
                    "  rigid-body mode (below {RIGID_HZ} Hz): no normalised sensitivities"
                );
                continue;
            }
            let mut shown = 0;
            for j in m.ranked() {
                if shown >= top {
                    break;
                }
                match (m.frequency[j], m.damping[j]) {
                    (Some(f), Some(z)) if f.abs() >= min_abs || shown == 0 => {
                        let _ = writeln!(
                            s,
                            "  {:>+8.4}  {:>+8.3}  {}",
                            f,
                            100.0 * z,
                            self.params[j].selector
                        );
                        shown += 1;
                    }
                    (None, _) => {
                        let _ = writeln!(
                            s,
                            "  {:>8}  {:>8}  {} (mode not tracked across the step)",
                            "-", "-", self.params[j].selector
                        );
                        shown += 1;
                    }
                    _ => {}
                }
            }
        }
        s
    }
}
