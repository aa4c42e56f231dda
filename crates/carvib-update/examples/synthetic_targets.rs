//! Writes the synthetic targets of the shipped update example (docs/updating.md):
//! `scenes/update/vehicle_modes.csv` (modes of a perturbed vehicle that its 14 sensors tell
//! apart: frequency, damping, real shape) and `scenes/update/vehicle_frf.uff` (its linear
//! shaker FRFs, 14 channels, 2–60 Hz every 0.2 Hz, 2 % complex noise, seed 13).
//!
//! cargo run -p carvib-update --example synthetic_targets
use carvib_model::{FrictionMode, SceneParams};
use carvib_update::{select_tied, Evaluator};
use rand::SeedableRng;
use rand_distr::{Distribution, Normal};
use std::fmt::Write;
use std::path::Path;

/// The "truth": parameter selectors and factors on the file values.
const TRUTH: [(&[&str], f64); 6] = [
    (&["joints.top_mount_*.dofs[0].stiffness"], 1.2),
    (
        &[
            "joints.engine_mount_right.dofs[0].stiffness",
            "springs.engine_mount_left_z.stiffness",
        ],
        0.85,
    ),
    (
        &[
            "joints.engine_mount_right.dofs[2].stiffness",
            "springs.engine_mount_left_rot_y.stiffness",
        ],
        1.15,
    ),
    (
        &["joints.D.dofs[0].stiffness", "joints.E.dofs[0].stiffness"],
        0.8,
    ),
    (&["joints.F.dofs[1].stiffness"], 0.85),
    (&["springs.anti_roll_bar_*.stiffness"], 0.8),
];

fn main() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenes");
    let scenario = root.join("shaker.toml");
    let sp = SceneParams::open(&scenario).unwrap();
    let params: Vec<_> = TRUTH
        .iter()
        .map(|(s, _)| {
            let v: Vec<String> = s.iter().map(|s| s.to_string()).collect();
            select_tied(&sp, &v).unwrap()
        })
        .collect();
    let x: Vec<f64> = TRUTH.iter().map(|t| t.1.ln()).collect();
    let ev = Evaluator::new(sp, params, FrictionMode::Stuck);
    let truth = ev.evaluate(&x).unwrap();
    let nominal = ev.evaluate(&[0.0; 6]).unwrap().modes;
    let shape = |m: &carvib_mech::linear::Mode| -> Vec<nalgebra::Complex<f64>> {
        m.sensors
            .iter()
            .map(|s| nalgebra::Complex::new(s.re, 0.0))
            .collect()
    };
    // Modes the sensors tell apart (one nominal mode within ±30 % matches with MAC > 0.9,
    // no other above 0.6), 2–60 Hz.
    let mut csv = String::from(
        "# Synthetic modal test of the vehicle (crates/carvib-update/examples/synthetic_targets.rs):\n# the modes of scenes/vehicle.toml with top mounts +20 %, engine mounts z -15 % and rot y +15 %,\n# body torsion -20 %, windscreen torsion -15 %, anti-roll bars -20 %.\n",
    );
    let names: Vec<&str> = truth.modes[0]
        .sensors
        .iter()
        .map(|s| s.name.as_str())
        .collect();
    let _ = writeln!(csv, "frequency_hz,damping_ratio,{}", names.join(","));
    for m in &truth.modes {
        if m.frequency_hz < 2.0 || m.frequency_hz > 60.0 {
            continue;
        }
        let mut macs: Vec<f64> = nominal
            .iter()
            .filter(|n| (n.frequency_hz / m.frequency_hz).ln().abs() < 1.3f64.ln())
            .map(|n| carvib_signal::modal::mac(&shape(m), &shape(n)))
            .collect();
        macs.sort_by(|a, b| b.total_cmp(a));
        if !(macs.first().is_some_and(|&b| b > 0.9) && macs.get(1).is_none_or(|&b| b < 0.6)) {
            continue;
        }
        let v: Vec<String> = m.sensors.iter().map(|s| format!("{:.6}", s.re)).collect();
        let _ = writeln!(
            csv,
            "{:.6},{:.6},{}",
            m.frequency_hz,
            m.damping_ratio,
            v.join(",")
        );
    }
    let out = root.join("update");
    std::fs::create_dir_all(&out).unwrap();
    std::fs::write(out.join("vehicle_modes.csv"), csv).unwrap();

    let sc = carvib_model::load_scenario(&scenario).unwrap();
    let input = carvib_rig::linear_input(&sc).unwrap();
    let lines: Vec<f64> = (0..=290).map(|k| 2.0 + 0.2 * k as f64).collect();
    let mut set = carvib_mech::frf::linear_frf(&truth.mech, &truth.lin, &input, &lines);
    let mut rng = rand::rngs::StdRng::seed_from_u64(13);
    let noise = Normal::new(0.0, 0.02).unwrap();
    for c in &mut set.channels {
        for k in 0..c.re.len() {
            let h = nalgebra::Complex::new(c.re[k], c.im[k])
                * nalgebra::Complex::new(1.0 + noise.sample(&mut rng), noise.sample(&mut rng));
            c.re[k] = h.re;
            c.im[k] = h.im;
        }
    }
    carvib_analysis::uff::write_uff58(
        out.join("vehicle_frf.uff"),
        &carvib_analysis::frf_to_uff(&set, false).unwrap(),
    )
    .unwrap();
    println!("wrote {}/vehicle_modes.csv, vehicle_frf.uff", out.display());
}
