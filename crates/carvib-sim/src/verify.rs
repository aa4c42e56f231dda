//! Verification of the time-domain simulation against the linear modal analysis.
//!
//! A run starts the model in one mode (velocity along the mode shape) and follows that
//! mode's complex modal coordinate η = ψᵀ x (ψ: left eigenvector of the linearised state
//! matrix on the kept DOFs). For a linear system η(t) = η(0)·e^{λt} exactly, so the slopes
//! of ln|η| and of arg η over time are the simulated decay rate and damped frequency. With
//! the friction stuck, the friction DOFs are given no velocity and must stay locked (their
//! largest velocity is reported).

use crate::{Inputs, SimOptions, Simulation};
use carvib_mech::linear::{inverse_iteration, state_matrix, FrictionMode};
use carvib_mech::Mechanism;
use nalgebra::Complex;
use std::sync::Arc;

type C64 = Complex<f64>;

/// Simulated against modal frequency and damping of one mode.
#[derive(Debug, Clone)]
pub struct ModeCheck {
    pub label: String,
    pub f_modal: f64,
    pub zeta_modal: f64,
    pub f_sim: f64,
    pub zeta_sim: f64,
    /// Largest |velocity| of a DOF outside the kept set (friction DOFs when stuck).
    pub locked_velocity: f64,
    /// Samples used in the fit.
    pub samples: usize,
}

impl ModeCheck {
    /// Frequency error [%].
    pub fn df_percent(&self) -> f64 {
        (self.f_sim / self.f_modal - 1.0) * 100.0
    }
    /// Damping-ratio error [%].
    pub fn dzeta_percent(&self) -> f64 {
        (self.zeta_sim / self.zeta_modal - 1.0) * 100.0
    }
}

/// Least-squares slope of y over t.
fn slope(t: &[f64], y: &[f64]) -> f64 {
    let n = t.len() as f64;
    let mt = t.iter().sum::<f64>() / n;
    let my = y.iter().sum::<f64>() / n;
    let num: f64 = t.iter().zip(y).map(|(a, b)| (a - mt) * (b - my)).sum();
    let den: f64 = t.iter().map(|a| (a - mt) * (a - mt)).sum();
    num / den
}

/// Simulates every oscillating mode above `f_min` for up to `duration` s (stopping after
/// four decades of decay) and returns the fitted frequency and damping next to the modal ones.
pub fn check_modes(
    mech: &Arc<Mechanism>,
    friction: FrictionMode,
    opts: SimOptions,
    f_min: f64,
    duration: f64,
) -> Vec<ModeCheck> {
    let lin = mech.linearize(friction);
    let modes = mech.modes(&lin);
    let a = state_matrix(&lin);
    let n = lin.kept.len();
    let nd = mech.ndofs();
    let ac = a.map(|x| C64::new(x, 0.0));
    let act = a.transpose().map(|x| C64::new(x, 0.0));
    let locked: Vec<usize> = (0..nd).filter(|d| !lin.kept.contains(d)).collect();
    let mut out = Vec::new();
    for m in modes
        .iter()
        .filter(|m| !m.overdamped && m.frequency_hz > f_min)
    {
        let lam = m.eigenvalue;
        let right = inverse_iteration(&ac, lam);
        let left = inverse_iteration(&act, lam);
        // Start at the design position with the velocity part of the mode (x = [φ; λφ]):
        // that excites the pair (λ, λ̄) and, for a slightly complex mode, a little of the
        // others, which the left-eigenvector filter rejects.
        let mut sim = Simulation::with_options(mech.clone(), opts).unwrap();
        let vel: Vec<f64> = (0..n).map(|i| right[n + i].re).collect();
        let vscale = vel.iter().fold(0.0f64, |m, x| m.max(x.abs())).max(1e-30);
        let mut v0 = vec![0.0; nd];
        for i in 0..n {
            v0[lin.kept[i]] = vel[i] / vscale * 1e-3;
        }
        sim.set_generalized_velocity(&v0);
        let steps = (duration / sim.dt()).round() as usize;
        let inputs = Inputs::default();
        let (mut ts, mut lmag, mut phase) = (Vec::new(), Vec::new(), Vec::new());
        let mut prev_arg: Option<f64> = None;
        let mut unwrap = 0.0;
        let mut locked_velocity: f64 = 0.0;
        for k in 0..steps {
            sim.step(&inputs);
            let qd = sim.generalized_velocity();
            for &d in &locked {
                locked_velocity = locked_velocity.max(qd[d].abs());
            }
            if k < 10 {
                continue;
            }
            let q = sim.generalized_position();
            let mut eta = C64::new(0.0, 0.0);
            for i in 0..n {
                eta += left[i] * q[lin.kept[i]] + left[n + i] * qd[lin.kept[i]];
            }
            let arg = eta.arg();
            if let Some(p) = prev_arg {
                let mut d = arg - p;
                while d > std::f64::consts::PI {
                    d -= 2.0 * std::f64::consts::PI;
                }
                while d < -std::f64::consts::PI {
                    d += 2.0 * std::f64::consts::PI;
                }
                unwrap += d;
            } else {
                unwrap = arg;
            }
            prev_arg = Some(arg);
            // Fit only while the mode stands well above round-off (4 decades of decay).
            if let Some(&l0) = lmag.first() {
                if eta.norm().ln() < l0 - 4.0 * std::f64::consts::LN_10 {
                    break;
                }
            }
            ts.push(sim.time());
            lmag.push(eta.norm().ln());
            phase.push(unwrap);
        }
        let sigma = -slope(&ts, &lmag);
        let wd = slope(&ts, &phase).abs();
        let wn = (sigma * sigma + wd * wd).sqrt();
        out.push(ModeCheck {
            label: m.label.clone(),
            f_modal: m.frequency_hz,
            zeta_modal: m.damping_ratio,
            f_sim: wn / (2.0 * std::f64::consts::PI),
            zeta_sim: sigma / wn,
            locked_velocity,
            samples: ts.len(),
        });
    }
    out
}
