//! Model updating: recovery of perturbed parameters from mode targets, identifiability,
//! tracking, bounds and file errors.
use carvib_model::{FrictionMode, SceneParams};
use carvib_update::{select_tied, update, Evaluator, UpdateSpec};
use std::path::{Path, PathBuf};

fn scenes() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenes")
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("carvib-update-{}-{name}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// `[[modes.target]]` entries: the modes of `scene` with the parameters scaled by
/// `factors`, between `band` Hz, with their shape at every sensor (and damping if asked).
fn mode_targets(
    scene: &Path,
    params: &[Vec<String>],
    factors: &[f64],
    band: (f64, f64),
    shapes: bool,
    only_distinct: bool,
) -> String {
    let sp = SceneParams::open(scene).unwrap();
    let ps: Vec<_> = params
        .iter()
        .map(|s| select_tied(&sp, s).unwrap())
        .collect();
    let ev = Evaluator::new(sp, ps, FrictionMode::Stuck);
    let x: Vec<f64> = factors.iter().map(|f| f.ln()).collect();
    let e = ev.evaluate(&x).unwrap();
    let nominal = ev.evaluate(&vec![0.0; x.len()]).unwrap().modes;
    let at_sensors = |m: &carvib_mech::linear::Mode| -> Vec<nalgebra::Complex<f64>> {
        m.sensors
            .iter()
            .map(|s| nalgebra::Complex::new(s.re, s.im))
            .collect()
    };
    // A test measures the modes its sensors tell apart: keep a mode when one start-model
    // mode within ±30 % matches its sensor shape (MAC > 0.9) and no other comes close
    // (< 0.6); closely spaced modes that look alike at the sensors are left out, as a
    // modal test would leave them (or report them as one).
    let distinct = |m: &carvib_mech::linear::Mode| {
        let mut macs: Vec<f64> = nominal
            .iter()
            .filter(|n| (n.frequency_hz / m.frequency_hz).ln().abs() < 1.3f64.ln())
            .map(|n| carvib_signal::modal::mac(&at_sensors(m), &at_sensors(n)))
            .collect();
        macs.sort_by(|a, b| b.total_cmp(a));
        !only_distinct
            || (macs.first().is_some_and(|&b| b > 0.9) && macs.get(1).is_none_or(|&b| b < 0.6))
    };
    let mut s = String::new();
    for m in e
        .modes
        .iter()
        .filter(|m| m.frequency_hz >= band.0 && m.frequency_hz <= band.1 && distinct(m))
    {
        s.push_str(&format!(
            "[[modes.target]]\nfrequency = {}\n",
            m.frequency_hz
        ));
        if shapes {
            let sh: Vec<String> = m
                .sensors
                .iter()
                .map(|v| format!("{} = {}", v.name, v.re))
                .collect();
            s.push_str(&format!("shape = {{ {} }}\n", sh.join(", ")));
        }
    }
    s
}

fn params_toml(params: &[Vec<String>]) -> String {
    params
        .iter()
        .map(|p| {
            let sel: Vec<String> = p.iter().map(|s| format!("\"{s}\"")).collect();
            format!("[[parameter]]\nselect = [{}]\n", sel.join(", "))
        })
        .collect()
}

fn sel(s: &[&str]) -> Vec<String> {
    s.iter().map(|s| s.to_string()).collect()
}

fn run(dir: &Path, text: &str) -> carvib_update::UpdateResult {
    let f = dir.join("update.toml");
    std::fs::write(&f, text).unwrap();
    let spec = UpdateSpec::load(&f).unwrap();
    let r = update(&spec, vec![]).unwrap();
    for t in &r.mode_targets {
        eprintln!(
            "target {:.3} {}: before {:?} after {:?}",
            t.frequency_hz,
            t.pairing,
            t.before.as_ref().map(|b| (b.number, b.frequency_hz, b.mac)),
            t.after.as_ref().map(|b| (b.number, b.frequency_hz, b.mac))
        );
    }
    for w in &r.warnings {
        eprintln!("warning: {w}");
    }
    eprintln!("cost {} -> {}", r.cost_before, r.cost_after);
    r
}

#[test]
fn biw_body_joints_recovered_from_modes() {
    let scene = scenes().join("biw.toml");
    let params = vec![
        sel(&["joints.A.dofs[0].stiffness"]),
        sel(&["joints.A.dofs[1].stiffness"]),
        sel(&["joints.B.dofs[0].stiffness"]),
        sel(&["joints.B.dofs[1].stiffness"]),
    ];
    let truth = [1.2, 0.8, 0.85, 1.15];
    let text = format!(
        "scene = \"{}\"\nmin_mac = 0.6\n{}[modes]\nweight_shape = 1.0\n{}",
        scene.display(),
        params_toml(&params),
        mode_targets(&scene, &params, &truth, (5.0, 200.0), true, false)
    );
    let r = run(&tmp("biw"), &text);
    eprintln!(
        "{} iterations, {} evaluations, {:.2} s, {}",
        r.iterations, r.evaluations, r.wall_s, r.termination
    );
    for (p, t) in r.parameters.iter().zip(truth) {
        let err = p.updated / (p.start * t) - 1.0;
        eprintln!(
            "{} {:+.1} % (truth {:+.1} %), error {:.2e}",
            p.name,
            p.change_percent,
            100.0 * (t - 1.0),
            err
        );
        assert!(err.abs() < 0.01, "{}: {err}", p.name);
    }
    assert!(r.unidentifiable.is_empty(), "{:?}", r.unidentifiable);
    assert!(r.cost_after < 1e-6 * r.cost_before);
    // The updated scene changes exactly those four numbers and says what they were.
    assert!(
        r.updated_text.contains("# stiffness was 1764700"),
        "{}",
        r.updated_text
    );
    let sp = SceneParams::open(&scene).unwrap();
    let changed = sp
        .text()
        .lines()
        .zip(r.updated_text.lines())
        .filter(|(a, b)| a != b)
        .count();
    assert_eq!(changed, 4);
}

pub fn vehicle_params() -> Vec<Vec<String>> {
    vec![
        sel(&["joints.top_mount_*.dofs[0].stiffness"]),
        sel(&[
            "joints.engine_mount_right.dofs[0].stiffness",
            "springs.engine_mount_left_z.stiffness",
        ]),
        sel(&[
            "joints.engine_mount_right.dofs[2].stiffness",
            "springs.engine_mount_left_rot_y.stiffness",
        ]),
        sel(&["joints.D.dofs[0].stiffness", "joints.E.dofs[0].stiffness"]),
        sel(&["joints.F.dofs[1].stiffness"]),
        sel(&["springs.anti_roll_bar_*.stiffness"]),
    ]
}

pub const VEHICLE_TRUTH: [f64; 6] = [1.2, 0.85, 1.15, 0.8, 1.2, 0.8];

#[test]
fn vehicle_six_parameters_recovered_from_modes() {
    let scene = scenes().join("vehicle.toml");
    let params = vehicle_params();
    let text = format!(
        "scene = \"{}\"\n{}[modes]\n{}",
        scene.display(),
        params_toml(&params),
        mode_targets(&scene, &params, &VEHICLE_TRUTH, (2.0, 60.0), true, true)
    );
    let r = run(&tmp("vehicle"), &text);
    eprintln!(
        "{} iterations, {} evaluations, {:.2} s, {}",
        r.iterations, r.evaluations, r.wall_s, r.termination
    );
    for (p, t) in r.parameters.iter().zip(VEHICLE_TRUTH) {
        let err = p.updated / (p.start * t) - 1.0;
        eprintln!(
            "{} {:+.1} % (truth {:+.1} %), error {:.2e}",
            p.name,
            p.change_percent,
            100.0 * (t - 1.0),
            err
        );
        assert!(err.abs() < 0.01, "{}: {err}", p.name);
    }
    assert!(r.unidentifiable.is_empty(), "{:?}", r.unidentifiable);
    assert!(
        r.mode_targets.iter().all(|t| t.used),
        "{:?}",
        r.mode_targets
    );
}
