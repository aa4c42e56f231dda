//! Sensitivities of the modes to the scene's parameters, and model updating: fitting chosen
//! parameters to measured modes (frequency, damping, shape at sensors) or measured FRFs
//! (issue 13, docs/updating.md).
//!
//! Parameters are the scene's own dotted keys ([`carvib_model::params`]); inside this crate
//! a parameter is used in log space, `x = ln(p/p0)`, so sensitivities are normalised
//! (`∂ln f/∂ln p = (p/f)·∂f/∂p`, `∂ζ/∂ln p`) and the optimiser's variables have one scale.
//!
//! * [`sensitivity()`]: every mode's sensitivities to a list of parameters, by central
//!   differences of the whole modal analysis (modes tracked by MAC) or by eigenvalue
//!   derivatives of the state matrix ([`Method::Analytic`]).
//! * [`UpdateSpec`] (`update.toml`) and [`update()`]: a bounded Levenberg–Marquardt fit
//!   with mode tracking, and the identifiability of the parameters from the Jacobian.

use carvib_mech::linear::{Linearization, Mode};
use carvib_mech::Mechanism;
use carvib_model::{FrictionMode, Param, SceneParams};

pub mod analytic;
pub mod error;
mod frf_targets;
pub mod messages;
pub mod pairing;
pub mod plots;
pub mod report;
pub mod sensitivity;
pub mod spec;
pub mod update;
pub mod verify;

pub use frf_targets::read_frf_targets;
pub use sensitivity::{sensitivity, Method, Sensitivity, SensitivityOptions};
pub use spec::{FrfTargetSpec, JacobianMethod, ModeTarget, ParamSpec, UpdateSpec};
pub use update::{
    check_jacobian, reevaluate_accepted, update, update_with_progress, AmplitudeResult, FrfTarget,
    JacobianCheck, Progress, UpdateResult, Warning, WarningKind,
};

pub use error::{Error, Result};

/// A scene and the parameters that vary, evaluated at log-space points `x = ln(p/p0)`.
#[derive(Debug, Clone)]
pub struct Evaluator {
    pub scene: SceneParams,
    pub params: Vec<Param>,
    pub friction: FrictionMode,
}

/// One evaluated model.
pub struct Evaluation {
    pub mech: Mechanism,
    pub lin: Linearization,
    pub modes: Vec<Mode>,
}

impl Evaluator {
    pub fn new(scene: SceneParams, params: Vec<Param>, friction: FrictionMode) -> Evaluator {
        Evaluator {
            scene,
            params,
            friction,
        }
    }

    /// Parameter values at `x`.
    pub fn values(&self, x: &[f64]) -> Vec<f64> {
        self.params
            .iter()
            .zip(x)
            .map(|(p, x)| p.nominal * x.exp())
            .collect()
    }

    /// The mechanism and its linearisation at `x` (no eigenvalues).
    pub fn linearize(&self, x: &[f64]) -> Result<(Mechanism, Linearization)> {
        let v = self.values(x);
        let pairs: Vec<(&Param, f64)> = self.params.iter().zip(v).collect();
        let model = self.scene.model_with(&pairs)?;
        let mech = Mechanism::new(&model)?;
        let lin = mech.linearize(self.friction);
        Ok((mech, lin))
    }

    /// The modes at `x`.
    pub fn evaluate(&self, x: &[f64]) -> Result<Evaluation> {
        let (mech, lin) = self.linearize(x)?;
        let modes = mech.try_modes(&lin)?;
        Ok(Evaluation { mech, lin, modes })
    }
}

/// Selects a parameter by one selector, or ties the keys of several selectors to one value
/// (they must agree in the file).
pub fn select_tied(scene: &SceneParams, selectors: &[String]) -> Result<Param> {
    let mut it = selectors.iter();
    let first = it.next().ok_or(Error::NoSelector)?;
    let mut p = scene.select(first)?;
    for s in it {
        let q = scene.select(s)?;
        let tol = 1e-12 * p.nominal.abs().max(1e-300);
        if (q.nominal - p.nominal).abs() > tol {
            return Err(Error::TiedDiffer {
                first: first.clone(),
                first_value: p.nominal,
                other: s.clone(),
                other_value: q.nominal,
            });
        }
        for k in q.keys {
            if p.keys.contains(&k) {
                return Err(Error::SelectedTwice { key: k });
            }
            p.keys.push(k);
        }
        p.selector = format!("{} + {}", p.selector, s);
    }
    if p.nominal <= 0.0 {
        return Err(Error::NotPositive {
            selector: p.selector,
            value: p.nominal,
        });
    }
    Ok(p)
}

/// MAC of two real or complex shapes.
pub fn mac(a: &[num_c64::C64], b: &[num_c64::C64]) -> f64 {
    carvib_signal::modal::mac(a, b)
}

/// The complex type of the shapes.
pub mod num_c64 {
    pub type C64 = nalgebra::Complex<f64>;
}

/// A mode as `carvib modes` names it: `7 (12.34 Hz, engine bounce)`.
pub fn mode_name(number: usize, m: &Mode) -> String {
    format!("{number} ({:.2} Hz, {})", m.frequency_hz, m.label)
}
