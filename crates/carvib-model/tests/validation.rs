//! Scene validation: every error names the file, the key (and line) and what was expected.

use carvib_model::{load_model, load_scenario, DofKind};
use std::path::PathBuf;

fn write(name: &str, text: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("carvib-model-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    let p = d.join(name);
    std::fs::write(&p, text).unwrap();
    p
}

const BASE: &str = r#"
[bodies.a]
mass = 10.0
inertia = [1.0, 1.0, 1.0]
cog = [0.0, 0.0, 0.5]

[bodies.b]
mass = 5.0
inertia = [0.5, 0.5, 0.5]
cog = [0.0, 0.0, 1.0]

[joints.j1]
parent = "ground"
child = "a"
at = [0.0, 0.0, 0.5]
dofs = [{ trans = "z", stiffness = 1.0e4, damping = 10.0 }]

[joints.j2]
parent = "a"
child = "b"
at = [0.0, 0.0, 0.8]
dofs = [{ rot = "x", stiffness = 1.0e3 }, { rot = [0.0, 1.0, 0.0], stiffness = 1.0e3 }]

[sensors.s]
body = "b"
at = [0.0, 0.1, 1.0]
axis = "z"
"#;

fn err(name: &str, text: &str) -> String {
    let p = write(name, text);
    let e = load_model(&p).expect_err("must fail");
    let s = e.to_string();
    assert!(s.contains(name), "error must name the file: {s}");
    s
}

#[test]
fn a_valid_model_loads_with_defaults() {
    let m = load_model(&write("ok.toml", BASE)).unwrap();
    assert_eq!(m.bodies.len(), 2);
    assert_eq!(m.joints[1].dofs.len(), 2);
    assert_eq!(m.joints[1].dofs[1].kind, DofKind::Rotation);
    assert_eq!(m.root(), 0);
    assert_eq!(m.simulation.dt, 5e-4);
    assert_eq!(m.sensors[0].name, "s");
}

#[test]
fn semantic_errors_name_key_line_and_expectation() {
    let e = err(
        "unknown_body.toml",
        &BASE.replace("child = \"b\"", "child = \"bb\""),
    );
    assert!(
        e.contains("joints.j2.child") && e.contains("unknown body `bb`") && e.contains(":20:"),
        "{e}"
    );
    let e = err("neg_mass.toml", &BASE.replace("mass = 5.0", "mass = -5.0"));
    assert!(e.contains("bodies.b.mass") && e.contains("> 0"), "{e}");
    let e = err(
        "triangle.toml",
        &BASE.replace("inertia = [0.5, 0.5, 0.5]", "inertia = [0.1, 0.1, 5.0]"),
    );
    assert!(e.contains("triangle inequality"), "{e}");
    let e = err(
        "far_joint.toml",
        &BASE.replace("at = [0.0, 0.0, 0.8]", "at = [8.0, 0.0, 0.8]"),
    );
    assert!(
        e.contains("joints.j2.at") && e.contains("not plausible"),
        "{e}"
    );
    let e = err(
        "sensor_body.toml",
        &BASE.replace("body = \"b\"", "body = \"c\""),
    );
    assert!(
        e.contains("sensors.s.body") && e.contains("unknown body `c`"),
        "{e}"
    );
    let e = err(
        "bad_axis.toml",
        &BASE.replace("axis = \"z\"", "axis = \"up\""),
    );
    assert!(
        e.contains("sensors.s.axis") && e.contains("\"x\", \"y\", \"z\""),
        "{e}"
    );
    let e = err(
        "sample_rate.toml",
        &format!("{BASE}\n[simulation]\ndt = 1.0e-3\nsample_rate = 300.0\n"),
    );
    assert!(
        e.contains("simulation.sample_rate") && e.contains("whole number"),
        "{e}"
    );
    let e = err("dt_ms.toml", &format!("{BASE}\n[simulation]\ndt = 1.0\n"));
    assert!(e.contains("simulation.dt") && e.contains("seconds"), "{e}");
    let e = err(
        "friction.toml",
        &BASE.replace(
            "damping = 10.0 }",
            "damping = 10.0, friction = { static = 50.0, kinetic = 90.0 } }",
        ),
    );
    assert!(e.contains("kinetic level 90 exceeds the static"), "{e}");
}

#[test]
fn tree_errors() {
    let e = err(
        "two_roots.toml",
        &BASE.replace("parent = \"a\"", "parent = \"ground\""),
    );
    assert!(e.contains("root"), "{e}");
    let e = err(
        "massless_leaf.toml",
        &BASE.replace("mass = 5.0\ninertia = [0.5, 0.5, 0.5]", "massless = true"),
    );
    assert!(e.contains("massless body must be the parent"), "{e}");
    let e = err("loop.toml", &format!("{BASE}\n[joints.j3]\nparent = \"b\"\nchild = \"a\"\nat = [0.0, 0.0, 0.8]\ndofs = [{{ rot = \"z\" }}]\n"));
    assert!(
        e.contains("more than one joint") || e.contains("cycle"),
        "{e}"
    );
}

#[test]
fn syntax_and_type_errors_come_with_line_numbers() {
    let e = err(
        "typo.toml",
        &BASE.replace("stiffness = 1.0e4", "stifness = 1.0e4"),
    );
    assert!(e.contains("stifness") && e.contains("line"), "{e}");
    let e = err(
        "units.toml",
        &BASE.replace("mass = 10.0", "mass = \"10 kg\""),
    );
    assert!(e.contains("line") && e.contains("mass"), "{e}");
}

#[test]
fn scenarios_reuse_a_model_and_check_their_rig() {
    let m = write("model.toml", BASE);
    let sc = write("sc.toml", &format!("model = \"{}\"\n[shaker]\nbody = \"b\"\nat = [0.0, 0.0, 1.0]\naxis = \"z\"\nrms = 10.0\nband = [0.0, 100.0]\n[simulation]\ndt = 1.0e-3\n", m.display()));
    let s = load_scenario(&sc).unwrap();
    assert_eq!(
        s.model.simulation.dt, 1e-3,
        "the scenario overrides the model's solver settings"
    );
    assert_eq!(s.model.bodies.len(), 2);
    let bad = write("sc_bad.toml", &format!("model = \"{}\"\n[shaker]\nbody = \"b\"\nat = [0.0, 0.0, 1.0]\naxis = \"z\"\nrms = 10.0\nband = [0.0, 900.0]\n", m.display()));
    let e = load_scenario(&bad).unwrap_err().to_string();
    assert!(
        e.contains("sc_bad.toml") && e.contains("shaker.band") && e.contains("Nyquist"),
        "{e}"
    );
    let own = write("sc_own.toml", &format!("model = \"{}\"\n[bodies.x]\nmass = 1.0\ninertia = [1.0, 1.0, 1.0]\ncog = [0.0, 0.0, 0.0]\n", m.display()));
    let e = load_scenario(&own).unwrap_err().to_string();
    assert!(e.contains("must not define bodies"), "{e}");
}
