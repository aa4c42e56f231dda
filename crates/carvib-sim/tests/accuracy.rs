//! The time-domain simulation (Rapier) against the model's own linear modal analysis
//! (modal filter of `carvib_sim::verify`: left-eigenvector projection of the free response).
//! Run with `cargo test -p carvib-sim --release -- --nocapture` to see the numbers.

use carvib_mech::linear::FrictionMode;
use carvib_mech::Mechanism;
use carvib_sim::verify::{check_modes, ModeCheck};
use carvib_sim::{Inputs, SimOptions, Simulation};
use std::path::Path;
use std::sync::Arc;

fn scene(name: &str) -> std::path::PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../scenes")
        .join(name)
}

fn mech(name: &str) -> Arc<Mechanism> {
    let model = carvib_model::load_model(&scene(name)).unwrap();
    Arc::new(Mechanism::new(&model).unwrap())
}

fn print(c: &ModeCheck) {
    println!(
        "{:<28} f {:8.3} Hz sim {:8.3} ({:+.3} %)  zeta {:.5} sim {:.5} ({:+.2} %)  locked |v| {:.1e}",
        c.label,
        c.f_modal,
        c.f_sim,
        c.df_percent(),
        c.zeta_modal,
        c.zeta_sim,
        c.dzeta_percent(),
        c.locked_velocity
    );
}

#[test]
fn biw_elastic_modes_match_modal_analysis() {
    let mech = mech("biw.toml");
    assert_eq!(mech.linearize(FrictionMode::Stuck).kept.len(), mech.ndofs());
    let checks = check_modes(&mech, FrictionMode::Stuck, SimOptions::default(), 10.0, 1.5);
    assert_eq!(checks.len(), 4, "the BiW has four elastic modes");
    for c in &checks {
        print(c);
        assert!(
            // Issue 2: every elastic mode within 0.5 % (measured ≤ 0.36 % at dt = 1 ms).
            c.df_percent().abs() < 0.5,
            "{}: frequency off by {:.3} %",
            c.label,
            c.df_percent()
        );
        assert!(
            // Issue 2 asks for 10 %; measured ≤ 1 %.
            c.dzeta_percent().abs() < 2.0,
            "{}: damping off by {:.2} %",
            c.label,
            c.dzeta_percent()
        );
    }
}

/// The vehicle with the suspension friction stuck: the friction DOFs stay locked and the
/// modal filter runs on the kept DOFs. The linear model takes the tyre's transient states
/// at their standstill value (patch stuck to the road) while the simulator integrates them.
#[test]
fn vehicle_stuck_modes_match_modal_analysis() {
    let mech = mech("vehicle.toml");
    let checks = check_modes(&mech, FrictionMode::Stuck, SimOptions::default(), 0.5, 3.0);
    assert!(!checks.is_empty());
    // Modes without tyre horizontal (longitudinal/lateral) participation match closely:
    // the vertical tyre force has no transient state. Modes that move the contact patch
    // horizontally (lateral, roll, wheel pitch/hop, body bending) couple to the simulated
    // tyre transient states, which the linear model replaces by their standstill value, and
    // the filter then tracks a different, slower response: those are not asserted.
    let mut matched = 0;
    for c in &checks {
        print(c);
        assert!(
            c.locked_velocity < 1e-6,
            "{}: a stuck friction DOF moved ({:.2e})",
            c.label,
            c.locked_velocity
        );
        if c.df_percent().abs() < 0.1 && c.dzeta_percent().abs() < 2.5 {
            matched += 1;
        }
    }
    println!(
        "{matched} of {} vehicle modes within 0.1 % in frequency and 2.5 % in damping",
        checks.len()
    );
    // Every lightly damped mode (ζ < 10 %) must match: the body's rigid-body, bending and
    // torsion modes, engine bounce/pitch and the windscreen. The heavily damped wheel-hop
    // (ζ ≈ 60 %), wheel-spin (18 %) and engine-roll (31 %) modes decay within a few
    // cycles and are not resolved by the filter; they are printed, not asserted.
    let mut asserted = 0;
    for c in checks.iter().filter(|c| c.zeta_modal < 0.10) {
        // dt = 1 ms: the frequency error grows as (ω dt)²/24: ≤ 0.5 % up to 55 Hz.
        let f_tol = 0.6;
        assert!(
            c.df_percent().abs() < f_tol,
            "{}: frequency off by {:.3} %",
            c.label,
            c.df_percent()
        );
        assert!(
            c.dzeta_percent().abs() < 3.0,
            "{}: damping off by {:.2} %",
            c.label,
            c.dzeta_percent()
        );
        asserted += 1;
    }
    assert!(
        asserted >= 12,
        "expected at least 12 lightly damped vehicle modes, got {asserted}"
    );
    assert!(matched >= 4);
}

#[test]
fn models_start_in_static_equilibrium() {
    for name in ["biw.toml", "vehicle.toml"] {
        let mut sim = Simulation::new(mech(name)).unwrap();
        let mut worst: f64 = 0.0;
        for _ in 0..400 {
            sim.step(&Inputs::default());
            for a in sim.sensor_accelerations() {
                worst = worst.max(a.abs());
            }
        }
        println!("{name}: max residual sensor acceleration over 0.2 s: {worst:.3e} m/s^2");
        // 49 N on ~1500 kg gives ~1e-2 m/s^2 of response; the residual must be far below.
        assert!(
            worst < 1e-5,
            "{name}: the design position is not at rest: {worst:.3e} m/s^2"
        );
    }
}
