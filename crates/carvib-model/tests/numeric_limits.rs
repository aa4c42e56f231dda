//! Numeric inputs: finite and in a physically sensible range, sizes derived from them
//! bounded, and every error naming the right file, line and key (docs/model.md, "What is
//! validated").

use carvib_model::{load_model, load_scenario};
use std::path::{Path, PathBuf};

fn scenes() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenes")
}

fn dir() -> PathBuf {
    let d = std::env::temp_dir().join(format!("carvib-limits-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn write(name: &str, text: &str) -> PathBuf {
    let p = dir().join(name);
    std::fs::write(&p, text).unwrap();
    p
}

/// The shipped vehicle with its tyre file referenced absolutely, written as `name`.
fn vehicle(name: &str, edit: impl Fn(String) -> String) -> PathBuf {
    let tir = scenes().join("tyres/205_55R16.tir");
    let text = std::fs::read_to_string(scenes().join("vehicle.toml"))
        .unwrap()
        .replace("tyres/205_55R16.tir", &tir.display().to_string());
    write(name, &edit(text))
}

/// A scenario on the shipped vehicle, with `extra` appended.
fn scenario(name: &str, model: &Path, body: &str) -> PathBuf {
    write(name, &format!("model = \"{}\"\n{body}", model.display()))
}

const SHAKER: &str = "[shaker]\nbody = \"front_body\"\nat = [-0.823, 0.8905, 0.52]\naxis = \"z\"\nrms = 49.0\nband = [0.0, 100.0]\n";

fn model_err(p: &Path) -> String {
    load_model(p).expect_err("must fail").to_string()
}

fn scenario_err(p: &Path) -> String {
    load_scenario(p).expect_err("must fail").to_string()
}

/// `file:line: `key`` at the start of the message.
fn located(e: &str, file: &str, key: &str) -> bool {
    e.contains(file) && e.contains(&format!("`{key}`")) && {
        let after = &e[e.find(file).unwrap() + file.len()..];
        after.starts_with(':')
            && after[1..]
                .chars()
                .next()
                .is_some_and(|c| c.is_ascii_digit())
    }
}

#[test]
fn implausible_values_name_their_key_instead_of_failing_later() {
    // Both used to reach the statics, which said "gravity acts along a direction without
    // stiffness".
    let p = vehicle("stiff.toml", |t| {
        t.replacen("stiffness = 1.7647e6", "stiffness = 1e15", 1)
    });
    let e = model_err(&p);
    assert!(
        located(&e, "stiff.toml", "joints.D.dofs[0].stiffness") && e.contains("limit is 1e10"),
        "{e}"
    );
    let p = vehicle("heavy.toml", |t| t.replace("mass = 330.0", "mass = 2e6"));
    let e = model_err(&p);
    assert!(located(&e, "heavy.toml", "bodies.engine.mass"), "{e}");
    // Non-finite gravity made `carvib modes` and `run` spin forever.
    for g in ["nan", "inf", "-inf"] {
        let p = vehicle("gravity.toml", |t| {
            t.replace(
                "gravity = [0.0, 0.0, -9.81]",
                &format!("gravity = [0.0, 0.0, {g}]"),
            )
        });
        let e = model_err(&p);
        assert!(located(&e, "gravity.toml", "gravity[2]"), "{g}: {e}");
    }
    let p = vehicle("g0.toml", |t| {
        t.replace("[0.0, 0.0, -9.81]", "[0.0, 0.0, 0.0]")
    });
    let e = model_err(&p);
    assert!(e.contains("`gravity`") && e.contains("tyres"), "{e}");
    let p = vehicle("tiny_inertia.toml", |t| {
        t.replace(
            "inertia = [11.1, 17.2, 17.2]",
            "inertia = [1e-300, 17.2, 17.2]",
        )
    });
    let e = model_err(&p);
    assert!(e.contains("bodies.engine.inertia[0]"), "{e}");
    let p = vehicle("shape.toml", |t| {
        t.replace("box = [0.650, 0.450, 0.450]", "box = [0.650, nan, 0.450]")
    });
    let e = model_err(&p);
    assert!(e.contains("bodies.engine.shape.box[1]"), "{e}");
}

#[test]
fn two_tyres_on_one_wheel_are_named() {
    let p = vehicle("same_wheel.toml", |t| {
        t.replace("wheel = \"wheel_fl\"", "wheel = \"wheel_fr\"")
    });
    let e = model_err(&p);
    assert!(
        located(&e, "same_wheel.toml", "tyres.fl.wheel")
            && e.contains("tyres `fr` and `fl` are on the same wheel `wheel_fr`"),
        "{e}"
    );
}

#[test]
fn simulation_errors_carry_a_line_and_name_the_file_they_come_from() {
    // In the model file: the line of `dt = ...` (there was none).
    let p = vehicle("dt0.toml", |t| t.replace("dt = 1.0e-3", "dt = 0.0"));
    let e = model_err(&p);
    let line = std::fs::read_to_string(&p)
        .unwrap()
        .lines()
        .position(|l| l.starts_with("dt = 0.0"))
        .unwrap()
        + 1;
    assert!(
        e.contains(&format!("dt0.toml:{line}: `simulation.dt`")),
        "{e}"
    );
    // Overridden by a scenario: the scenario file and its line, not the model's.
    let m = vehicle("vehicle_ok.toml", |t| t);
    let sc = scenario(
        "sc_dt.toml",
        &m,
        &format!("{SHAKER}\n[simulation]\ndt = 0.5\n"),
    );
    let e = scenario_err(&sc);
    assert!(e.contains("sc_dt.toml:10: `simulation.dt`"), "{e}");
    let sc = scenario(
        "sc_rate.toml",
        &m,
        &format!("{SHAKER}\n[simulation]\nsample_rate = 300.0\n"),
    );
    let e = scenario_err(&sc);
    assert!(
        located(&e, "sc_rate.toml", "simulation.sample_rate") && e.contains("whole number"),
        "{e}"
    );
    // The scenario's own [sensors]: unknown body and implausible point name the scenario.
    let sc = scenario(
        "sc_sensor.toml",
        &m,
        &format!("{SHAKER}\n[sensors.roof]\nbody = \"roof\"\nat = [0.0, 0.0, 1.0]\naxis = \"z\"\n"),
    );
    let e = scenario_err(&sc);
    assert!(located(&e, "sc_sensor.toml", "sensors.roof.body"), "{e}");
    let sc = scenario(
        "sc_sensor_at.toml",
        &m,
        &format!(
            "{SHAKER}\n[sensors.far]\nbody = \"engine\"\nat = [1e300, 0.0, 1.0]\naxis = \"z\"\n"
        ),
    );
    let e = scenario_err(&sc);
    assert!(
        located(&e, "sc_sensor_at.toml", "sensors.far.at") && e.contains("bodies.engine.cog"),
        "{e}"
    );
    // Model keys in a scenario are refused, not ignored.
    let sc = scenario(
        "sc_gravity.toml",
        &m,
        &format!("gravity = [0.0, 0.0, -1.0]\n{SHAKER}"),
    );
    let e = scenario_err(&sc);
    assert!(
        located(&e, "sc_gravity.toml", "gravity") && e.contains("model file"),
        "{e}"
    );
}

#[test]
fn a_missing_file_reports_the_os_error_once() {
    let e = model_err(&dir().join("no_such_scene.toml"));
    assert_eq!(e.matches("os error").count(), 1, "{e}");
}

#[test]
fn sizes_derived_from_the_inputs_are_bounded_before_anything_is_allocated() {
    let m = vehicle("vehicle_sizes.toml", |t| t);
    // dt 1e-300 would have asked for 1e302 steps.
    let p = vehicle("dt_tiny.toml", |t| t.replace("dt = 1.0e-3", "dt = 1e-300"));
    let e = model_err(&p);
    assert!(located(&e, "dt_tiny.toml", "simulation.dt"), "{e}");
    // The smallest dt allowed, over a shaker run of ~100 s: too many steps.
    let sc = scenario(
        "sc_steps.toml",
        &m,
        &format!("{SHAKER}\n[simulation]\ndt = 1e-6\nsample_rate = 1000.0\n"),
    );
    let e = scenario_err(&sc);
    assert!(
        located(&e, "sc_steps.toml", "simulation.dt") && e.contains("limit of 1e7"),
        "{e}"
    );
    // resolution 1e-7 Hz: 1e9 lines, a 10^7 s shaker run.
    let sc = scenario(
        "sc_res.toml",
        &m,
        &format!("{SHAKER}\n[analysis]\nresolution = 1e-7\n"),
    );
    let e = scenario_err(&sc);
    assert!(located(&e, "sc_res.toml", "analysis.resolution"), "{e}");
    // 0.001 Hz with 8 averages: the shaker run would take 5000 s.
    let sc = scenario(
        "sc_long.toml",
        &m,
        &format!("{SHAKER}\n[analysis]\nresolution = 0.001\n"),
    );
    let e = scenario_err(&sc);
    assert!(
        located(&e, "sc_long.toml", "analysis.resolution")
            && e.contains("analysis.averages")
            && e.contains("3600"),
        "{e}"
    );
    // A stepped sine with a tiny step overflowed the step count (a panic).
    let sine = "[hydropuls]\nleft = \"fl\"\nright = \"fr\"\namplitude = 1.0e-3\nstart = 5.0\nstop = 30.0\nstep = 1e-300\n";
    let sc = scenario("sc_step.toml", &m, sine);
    let e = scenario_err(&sc);
    assert!(located(&e, "sc_step.toml", "hydropuls.step"), "{e}");
    // A very low start frequency makes a schedule of hours: the keys are named.
    let sc = scenario(
        "sc_start.toml",
        &m,
        &sine
            .replace("start = 5.0", "start = 1e-300")
            .replace("step = 1e-300", "step = 0.2"),
    );
    let e = scenario_err(&sc);
    assert!(located(&e, "sc_start.toml", "hydropuls.start"), "{e}");
    // One step is no FRF: said in the stepped sine's own keys, not as a band error.
    let sc = scenario(
        "sc_one.toml",
        &m,
        &sine
            .replace("stop = 30.0", "stop = 5.0")
            .replace("step = 1e-300", "step = 0.2"),
    );
    let e = scenario_err(&sc);
    assert!(
        located(&e, "sc_one.toml", "hydropuls.stop") && e.contains("at least two steps"),
        "{e}"
    );
}

#[test]
fn axis_vectors_are_normalised_without_overflow() {
    let p = vehicle("axis.toml", |t| {
        t.replace("rot = [0.225, 0.0, 0.170]", "rot = [1e300, 0.0, 1e300]")
    });
    let m = load_model(&p).unwrap();
    let f = m.joints.iter().find(|j| j.name == "F").unwrap();
    let a = f.dofs[1].axis;
    assert!(
        (a.x - a.z).abs() < 1e-12 && (a.norm() - 1.0).abs() < 1e-12,
        "{a:?}"
    );
}
