//! The time-domain simulation (Rapier) against the model's own linear modal analysis.
//!
//! Each test starts the model in one mode (velocity along the mode shape), simulates,
//! and follows that mode's complex modal coordinate η = ψᵀ x (ψ: left eigenvector of the
//! linearised state matrix): for a linear system η(t) = η(0)·e^{λt} exactly, so the slope
//! of ln|η| and of arg η over time are the simulated damping and damped frequency. They
//! are compared with the eigenvalue λ of `carvib modes`.

use carvib_mech::linear::{inverse_iteration, state_matrix, FrictionMode};
use carvib_mech::Mechanism;
use carvib_sim::{Inputs, Simulation};
use nalgebra::{Complex, DMatrix};
use std::path::Path;
use std::sync::Arc;

type C64 = Complex<f64>;

fn scene(name: &str) -> std::path::PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenes").join(name)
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

pub struct ModeCheck {
    pub f_modal: f64,
    pub zeta_modal: f64,
    pub f_sim: f64,
    pub zeta_sim: f64,
    pub label: String,
}

/// Simulated frequency and damping of every oscillating mode above `f_min`.
pub fn check_modes(path: &Path, f_min: f64, duration: f64) -> Vec<ModeCheck> {
    let model = carvib_model::load_model(path).unwrap();
    let mech = Arc::new(Mechanism::new(&model).unwrap());
    let lin = mech.linearize(FrictionMode::Stuck);
    assert_eq!(lin.kept.len(), mech.ndofs(), "these checks need a model without friction DOFs");
    let modes = mech.modes(&lin);
    let a = state_matrix(&lin);
    let n = lin.kept.len();
    let ac = a.map(|x| C64::new(x, 0.0));
    let act = a.transpose().map(|x| C64::new(x, 0.0));
    let mut out = Vec::new();
    for m in modes.iter().filter(|m| !m.overdamped && m.frequency_hz > f_min) {
        let lam = m.eigenvalue;
        let right = inverse_iteration(&ac, lam);
        let left = inverse_iteration(&act, lam);
        // Start at the design position with the velocity part of the mode (x = [φ; λφ]):
        // that excites the pair (λ, λ̄) and, for a slightly complex mode, a little of the
        // others, which the left-eigenvector filter rejects.
        let mut sim = Simulation::new(mech.clone()).unwrap();
        let vel: Vec<f64> = (0..n).map(|i| right[n + i].re).collect();
        let vscale = vel.iter().fold(0.0f64, |m, x| m.max(x.abs())).max(1e-30);
        let v0: Vec<f64> = vel.iter().map(|x| x / vscale * 1e-3).collect();
        sim.set_generalized_velocity(&v0);
        let steps = (duration / sim.dt()).round() as usize;
        let inputs = Inputs::default();
        let (mut ts, mut lmag, mut phase) = (Vec::new(), Vec::new(), Vec::new());
        let mut prev_arg: Option<f64> = None;
        let mut unwrap = 0.0;
        for k in 0..steps {
            sim.step(&inputs);
            if k < 10 {
                continue;
            }
            let q = sim.generalized_position();
            let qd = sim.generalized_velocity();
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
            f_modal: m.frequency_hz,
            zeta_modal: m.damping_ratio,
            f_sim: wn / (2.0 * std::f64::consts::PI),
            zeta_sim: sigma / wn,
            label: m.label.clone(),
        });
    }
    let _ = DMatrix::<f64>::zeros(1, 1);
    out
}

#[test]
fn biw_elastic_modes_match_modal_analysis() {
    let checks = check_modes(&scene("biw.toml"), 10.0, 1.5);
    assert_eq!(checks.len(), 4, "the BiW has four elastic modes");
    for c in &checks {
        let df = (c.f_sim / c.f_modal - 1.0) * 100.0;
        let dz = (c.zeta_sim / c.zeta_modal - 1.0) * 100.0;
        println!("{:<24} f {:8.3} Hz sim {:8.3} ({:+.3} %)  zeta {:.5} sim {:.5} ({:+.1} %)", c.label, c.f_modal, c.f_sim, df, c.zeta_modal, c.zeta_sim, dz);
        assert!(df.abs() < 0.5, "{}: frequency off by {df:.3} %", c.label);
        assert!(dz.abs() < 10.0, "{}: damping off by {dz:.1} %", c.label);
    }
}

#[test]
fn models_start_in_static_equilibrium() {
    for name in ["biw.toml", "vehicle.toml"] {
        let model = carvib_model::load_model(&scene(name)).unwrap();
        let mech = Arc::new(Mechanism::new(&model).unwrap());
        let mut sim = Simulation::new(mech).unwrap();
        let mut worst: f64 = 0.0;
        for _ in 0..400 {
            sim.step(&Inputs::default());
            for a in sim.sensor_accelerations() {
                worst = worst.max(a.abs());
            }
        }
        println!("{name}: max residual sensor acceleration over 0.2 s: {worst:.3e} m/s^2");
        // 49 N on ~1500 kg gives ~1e-2 m/s^2 of response; the residual must be far below.
        assert!(worst < 1e-5, "{name}: the design position is not at rest: {worst:.3e} m/s^2");
    }
}
