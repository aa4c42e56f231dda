//! A new rig as one file: a hammer blow (a half-sine force pulse on a body), written only
//! against carvib-rig's public seam — the per-step [`Rig`] trait and one
//! [`RigDeclaration`] — and run by the same run loop as the shipped rigs. This is the file
//! docs/architecture.md ("How to add a rig") points to; the other half of adding a rig, a
//! `carvib_model::Rig` variant with its scenario section and one arm in `build_rig`, cannot
//! be added from a test.
//!
//! Oracle: the recorded force is the analytic pulse F0·sin(π t/T) at every step's middle
//! (the value the rig holds over the step), its integral the analytic impulse 2·F0·T/π,
//! and the recording holds exactly the accelerometers and then the declared channels.
use carvib_analysis::Method;
use carvib_mech::frf::FrfInput;
use carvib_mech::Mechanism;
use carvib_model::{Model, Scenario};
use carvib_record::ScalarChannel;
use carvib_rig::{simulate, Block, Rig, RigDeclaration, RigOptions, RunOptions, ViewKind};
use carvib_sim::Inputs;
use nalgebra::Vector3;
use std::f64::consts::PI;
use std::path::Path;
use std::sync::Arc;

/// A hammer blow on `body` at `point` along +z: F0·sin(π (t − t0)/T) for t0 ≤ t < t0 + T.
struct HammerRig {
    body: usize,
    point: Vector3<f64>,
    peak_n: f64,
    start_s: f64,
    pulse_s: f64,
    dt: f64,
    blocks: Vec<Block>,
}

impl HammerRig {
    fn new(sc: &Scenario, duration_s: f64) -> HammerRig {
        let dt = sc.model.simulation.dt;
        let body = sc.model.bodies.iter().position(|b| b.name == "front_body");
        let body = body.expect("scenes/shaker.toml has a front_body");
        HammerRig {
            body,
            point: sc.model.bodies[body].cog,
            peak_n: 500.0,
            start_s: 0.05,
            pulse_s: 0.01,
            dt,
            blocks: vec![Block {
                warm_start: 0,
                record_start: 0,
                end: (duration_s / dt).round() as usize,
            }],
        }
    }

    /// The force at time `t` [N].
    fn force(&self, t: f64) -> f64 {
        let u = (t - self.start_s) / self.pulse_s;
        if (0.0..1.0).contains(&u) {
            self.peak_n * (PI * u).sin()
        } else {
            0.0
        }
    }
}

impl Rig for HammerRig {
    fn declaration(&self, sc: &Scenario) -> RigDeclaration {
        let end_s = self.blocks[0].end as f64 * self.dt;
        RigDeclaration {
            description: format!(
                "hammer blow on {}, {} N peak over {} ms",
                sc.model.bodies[self.body].name,
                self.peak_n,
                1e3 * self.pulse_s
            ),
            duration_s: end_s,
            channels: vec![ScalarChannel {
                topic: "/excitation/hammer_force".into(),
                unit: "N".into(),
                description: "hammer force along world z".into(),
            }],
            reference: ("/excitation/hammer_force".into(), "N".into()),
            method: Method::Response {
                resolution_hz: sc.analysis.resolution_hz,
                overlap: sc.analysis.overlap,
                window: sc.analysis.window,
                settle_s: 0.0,
                records: vec![[0.0, end_s]],
            },
            view: ViewKind::Shaker,
            linear_input: Ok(FrfInput::Force {
                body: self.body,
                point: self.point,
                axis: Vector3::z(),
            }),
            ride_comfort: false,
            posts: Vec::new(),
            travel_speed_mps: 0.0,
        }
    }
    fn blocks(&self) -> &[Block] {
        &self.blocks
    }
    fn initial_inputs(&self, _model: &Model) -> Inputs {
        Inputs::default()
    }
    fn inputs(&self, k: usize, _block: &Block, inputs: &mut Inputs, excitation: &mut Vec<f64>) {
        // The value held over the step [k·dt, (k+1)·dt): its middle.
        let f = self.force((k as f64 + 0.5) * self.dt);
        inputs.point_forces = vec![(self.body, self.point, Vector3::z() * f)];
        excitation.push(f);
    }
}

#[test]
fn a_rig_written_against_the_seam_runs_through_the_run_loop() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let sc = carvib_model::load_scenario(&root.join("scenes/shaker.toml")).unwrap();
    let rig = HammerRig::new(&sc, 0.2);
    let decl = rig.declaration(&sc);
    let mech = Arc::new(Mechanism::new(&sc.model).unwrap());
    let dir = std::env::temp_dir().join(format!("carvib-example-rig-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("recording.mcap");
    let opts = RunOptions {
        rig: RigOptions {
            threads: 1,
            ..Default::default()
        },
        // Fixed: the automatic choice runs the linear model over the rig's inputs.
        magnification: Some(1000.0),
        start_time_ns: Some(0),
        ..Default::default()
    };
    let stats = simulate(&sc, mech, &rig, &path, &opts, &|_| {}).unwrap();
    let rec = carvib_record::read_recording(&path, None).unwrap();
    std::fs::remove_dir_all(&dir).unwrap();

    // The run loop used the declaration: its length, its channels after the sensors.
    assert_eq!(stats.duration_s, decl.duration_s);
    let n_sensors = sc.model.sensors.len();
    let c = &stats.channels[n_sensors];
    assert_eq!(
        (c.topic.as_str(), c.unit.as_str()),
        ("/excitation/hammer_force", "N")
    );
    assert!(stats.channels[..n_sensors]
        .iter()
        .all(|c| c.topic.starts_with("/accel/")));
    let force = rec
        .channels
        .iter()
        .find(|c| c.topic == "/excitation/hammer_force")
        .expect("the declared channel is recorded");
    assert_eq!(force.unit, "N");

    // One sample per step here (sample rate 1/dt): sample k holds the force over step k.
    let dt = sc.model.simulation.dt;
    assert_eq!((1.0 / (dt * sc.model.simulation.sample_rate)).round(), 1.0);
    assert_eq!(force.values.len(), rig.blocks[0].end);
    for (k, &f) in force.values.iter().enumerate() {
        let t = (k as f64 + 0.5) * dt;
        let u = (t - 0.05) / 0.01;
        let expected = if (0.0..1.0).contains(&u) {
            500.0 * (PI * u).sin()
        } else {
            0.0
        };
        assert!(
            (f - expected).abs() < 1e-9,
            "step {k}: {f} N, expected {expected} N"
        );
    }
    // Midpoint rule over the pulse against the analytic impulse 2·F0·T/π = 3.183 N s:
    // second order, 10 steps per pulse: relative error π²/(24·10²) ≈ 0.4 %.
    let impulse: f64 = force.values.iter().sum::<f64>() * dt;
    let exact = 2.0 * 500.0 * 0.01 / PI;
    assert!(
        (impulse / exact - 1.0).abs() < 0.005,
        "impulse {impulse} N s, expected {exact} N s"
    );

    // The car answers the blow: still before it, moving after it.
    let accel = rec
        .channels
        .iter()
        .find(|c| c.topic.starts_with("/accel/"))
        .unwrap();
    let before = (0..40).map(|k| accel.values[k].abs()).fold(0.0, f64::max);
    let after = (50..200).map(|k| accel.values[k].abs()).fold(0.0, f64::max);
    assert!(
        after > 100.0 * before.max(1e-9),
        "before {before}, after {after} m/s²"
    );
}

/// The model's rule for a rig kind's run length (`carvib_model::Rig::run_length_s`, the
/// bound the scenario checks use before anything is allocated) covers the duration every
/// shipped rig declares, on one core and on two; and a duration override is refused
/// exactly where `carvib_model::Rig::fixed_length` says so.
#[test]
fn the_model_rules_of_a_rig_kind_agree_with_the_built_rigs() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let mut checked = 0;
    for e in std::fs::read_dir(root.join("scenes")).unwrap() {
        let p = e.unwrap().path();
        if p.extension().is_none_or(|x| x != "toml") {
            continue;
        }
        let Ok(sc) = carvib_model::load_scenario(&p) else {
            continue; // a study or update file
        };
        let Some(bound) = sc
            .rig
            .run_length_s(sc.duration_s, sc.settle_s, &sc.analysis)
        else {
            continue; // a model file
        };
        for threads in [1, 2] {
            let o = RigOptions {
                threads,
                ..Default::default()
            };
            let rig = carvib_rig::build_rig(&sc, &o).unwrap();
            let d = rig.declaration(&sc).duration_s;
            assert!(
                d <= bound * (1.0 + 1e-12),
                "{}: the rig runs {d} s, the model's bound is {bound} s",
                p.display()
            );
        }
        // Long enough for any broadband shaker's analysis band.
        let o = RigOptions {
            duration_s: Some(200.0),
            ..Default::default()
        };
        let refused = carvib_rig::build_rig(&sc, &o).is_err();
        assert_eq!(refused, sc.rig.fixed_length().is_some(), "{}", p.display());
        checked += 1;
    }
    assert!(checked >= 10, "{checked} scenarios checked");
}
