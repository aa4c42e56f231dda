//! Model updating to FRF targets: the "measurement" is the linear FRF of a perturbed copy of
//! the vehicle (six parameters, ±15–20 %) on the shaker scenario's 14 sensors, 2–60 Hz, with
//! 2 % complex noise per line, written as UFF 58 and read back as `carvib compare` reads it.
use carvib_model::{FrictionMode, SceneParams};
use carvib_update::{select_tied, update, Evaluator, FrfTarget, UpdateSpec};
use rand::SeedableRng;
use rand_distr::{Distribution, Normal};
use std::path::Path;

mod common;
use common as modes;

/// Relative complex noise per line.
const NOISE: f64 = 0.02;

#[test]
fn vehicle_six_parameters_recovered_from_noisy_frfs() {
    let scenes = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenes");
    let scenario = scenes.join("shaker.toml");
    let params = modes::vehicle_params();
    // The mode-target truth, but the windscreen torsion −15 % instead of +20 %: +20 % moves
    // the windscreen roll mode (51.3 Hz) across the mode at 53.8 Hz, and the log-magnitude
    // fit from the nominal start stops in a local minimum there (docs/updating.md).
    let mut truth = modes::VEHICLE_TRUTH;
    truth[4] = 0.85;
    let sp = SceneParams::open(&scenario).unwrap();
    let ps: Vec<_> = params
        .iter()
        .map(|s| select_tied(&sp, s).unwrap())
        .collect();
    let ev = Evaluator::new(sp, ps, FrictionMode::Stuck);
    let sc = carvib_model::load_scenario(&scenario).unwrap();
    let input = carvib_rig::linear_input(&sc).unwrap();
    let lines: Vec<f64> = (0..=290).map(|k| 2.0 + 0.2 * k as f64).collect();
    let x: Vec<f64> = truth.iter().map(|f| f.ln()).collect();
    let (mech, lin) = ev.linearize(&x).unwrap();
    let mut set = carvib_mech::frf::linear_frf(&mech, &lin, &input, &lines);
    let mut rng = rand::rngs::StdRng::seed_from_u64(13);
    let noise = Normal::new(0.0, NOISE).unwrap();
    for c in &mut set.channels {
        for k in 0..c.re.len() {
            let h = nalgebra::Complex::new(c.re[k], c.im[k])
                * nalgebra::Complex::new(1.0 + noise.sample(&mut rng), noise.sample(&mut rng));
            c.re[k] = h.re;
            c.im[k] = h.im;
        }
    }
    assert_eq!(set.channels.len(), 14);
    let dir = std::env::temp_dir().join(format!("carvib-update-frf-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let uff = dir.join("measured.uff");
    carvib_analysis::uff::write_uff58(&uff, &carvib_analysis::frf_to_uff(&set, false).unwrap())
        .unwrap();
    let measured = carvib_analysis::read_measured(&uff, None).unwrap();
    let p: String = params
        .iter()
        .map(|p| {
            let sel: Vec<String> = p.iter().map(|s| format!("\"{s}\"")).collect();
            format!("[[parameter]]\nselect = [{}]\n", sel.join(", "))
        })
        .collect();
    let f = dir.join("update.toml");
    std::fs::write(
        &f,
        format!(
            "scene = \"{}\"\n{p}[[frf]]\nfile = \"measured.uff\"\nband = [2.0, 60.0]\n",
            scenario.display()
        ),
    )
    .unwrap();
    let spec = UpdateSpec::load(&f).unwrap();
    let r = update(
        &spec,
        vec![FrfTarget {
            name: "measured.uff".into(),
            measured: measured.frf,
            input,
            band: spec.frfs[0].band,
            weight: 1.0,
        }],
    )
    .unwrap();
    eprintln!(
        "{} iterations, {} evaluations, {:.2} s, {}; cost {:.3e} -> {:.3e}",
        r.iterations, r.evaluations, r.wall_s, r.termination, r.cost_before, r.cost_after
    );
    for w in &r.warnings {
        eprintln!("warning: {w}");
    }
    for c in &r.frf_channels {
        eprintln!(
            "{} {:.3} -> {:.3} dB",
            c.channel, c.rms_db_before, c.rms_db_after
        );
    }
    for h in r.history.iter().step_by(10) {
        eprintln!("{} {:.4e} {:?}", h.evaluation, h.cost, h.values);
    }
    for (p, t) in r.parameters.iter().zip(truth) {
        let err = p.updated / (p.start * t) - 1.0;
        eprintln!(
            "{} {:+.2} % (truth {:+.1} %), error {:.2e}, σ {:?}",
            p.name,
            p.change_percent,
            100.0 * (t - 1.0),
            err,
            p.std_percent
        );
        assert!(err.abs() < 0.03, "{}: {err}", p.name);
    }
    assert_eq!(r.frf_channels.len(), 14);
    for c in &r.frf_channels {
        // 2 % noise is 0.17 dB RMS on the log magnitude
        assert!(c.rms_db_after < 0.3, "{}: {}", c.channel, c.rms_db_after);
    }
}
