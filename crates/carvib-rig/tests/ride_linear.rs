//! Independent check of the four-post road run: the ISO 2631-1 weighted RMS from the
//! time-domain simulation equals the one predicted from the linear model's FRFs and the
//! ISO 8608 road PSD, a_w² = ∫ |W(f)|² ω⁴ G(f) Σ_tracks |H_front + H_rear e^{−iωτ}|² df
//! with G(f) = Gd(f/v)/v and τ = wheelbase/v. The strut friction is removed from the
//! model for this check (with it, the system is not linear).
use carvib_mech::frf::{frequency_grid, linear_frf_values, FrfInput};
use carvib_mech::linear::FrictionMode;
use carvib_mech::Mechanism;
use carvib_rig::{run_scenario, RigOptions, RunOptions};
use carvib_signal::{displacement_psd, weighting_factor, RoadClass, Weighting};
use std::path::Path;

#[test]
fn weighted_rms_of_a_road_run_matches_the_linear_prediction() {
    let scenes = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenes");
    let dir = std::env::temp_dir().join(format!("carvib-ride-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(dir.join("tyres")).unwrap();
    std::fs::copy(
        scenes.join("tyres/205_55R16.tir"),
        dir.join("tyres/205_55R16.tir"),
    )
    .unwrap();
    let vehicle = std::fs::read_to_string(scenes.join("vehicle.toml")).unwrap();
    let linear = vehicle.replace(", friction = { static = 120.0, kinetic = 90.0 }", "");
    assert_ne!(linear, vehicle, "friction found and removed");
    std::fs::write(dir.join("vehicle.toml"), linear).unwrap();
    let speed_kmh = 60.0;
    std::fs::write(
        dir.join("road.toml"),
        format!(
            r#"model = "vehicle.toml"
[scenario]
seed = 3
settle = 2.0
duration = 82.0
[four_post.road]
class = "C"
speed = {speed_kmh}
[analysis]
resolution = 0.5
averages = 4
band = [0.5, 60.0]
[sensors.floor_z]
body = "middle_body"
at = [1.0, -0.4, 0.52]
axis = "z"
[sensors.body_rear_left]
body = "rear_body"
at = [3.268, -0.8905, 0.52]
axis = "z"
"#
        ),
    )
    .unwrap();
    let sc = carvib_model::load_scenario(&dir.join("road.toml")).unwrap();
    let opts = RunOptions {
        rig: RigOptions {
            threads: 2,
            ..Default::default()
        },
        ..Default::default()
    };
    let run = run_scenario(&sc, &dir.join("out"), &opts, &|_| {}).unwrap();

    // Linear prediction.
    let mech = Mechanism::new(&sc.model).unwrap();
    let lin = mech.linearize(FrictionMode::Sliding);
    let rows = mech.sensor_rows(&lin);
    let tyre = |n: &str| sc.model.tyres.iter().position(|t| t.name == n).unwrap();
    let v = speed_kmh / 3.6;
    let x = |n: &str| sc.model.bodies[sc.model.tyres[tyre(n)].wheel].cog.x;
    let tau = (x("rl") - x("fl")) / v;
    let df = 0.02;
    let f = frequency_grid(0.011 * v, 2.83 * v, df);
    let h = |n: &str| {
        linear_frf_values(
            &mech,
            &lin,
            &FrfInput::Road {
                tyres: vec![(tyre(n), 1.0)],
            },
            &rows,
            &f,
        )
    };
    let (hfl, hrl, hfr, hrr) = (h("fl"), h("rl"), h("fr"), h("rr"));
    for (o, row) in rows.iter().enumerate() {
        let mut var = 0.0;
        for (i, &fi) in f.iter().enumerate() {
            let w = 2.0 * std::f64::consts::PI * fi;
            let delay = carvib_signal::Complex64::from_polar(1.0, -w * tau);
            let s = (hfl[o][i] + hrl[o][i] * delay).norm_sqr()
                + (hfr[o][i] + hrr[o][i] * delay).norm_sqr();
            let g = displacement_psd(RoadClass::C, fi / v) / v;
            var += weighting_factor(Weighting::Wk, fi).powi(2) * w.powi(4) * g * s * df;
        }
        let predicted = var.sqrt();
        let simulated = run
            .analysis
            .comfort
            .iter()
            .find(|c| c.channel == row.name)
            .unwrap()
            .rms;
        let err = simulated / predicted - 1.0;
        eprintln!(
            "{}: a_w simulated {simulated:.4}, linear {predicted:.4} m/s² ({:+.1} %)",
            row.name,
            100.0 * err
        );
        // 80 s of a random road: the estimate of an RMS scatters by a few percent.
        assert!(err.abs() < 0.08, "{}: {simulated} vs {predicted}", row.name);
    }
    let _ = std::fs::remove_dir_all(&dir);
}
