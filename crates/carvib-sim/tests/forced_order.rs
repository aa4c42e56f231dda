//! Order of accuracy in dt of the *forced* response (docs/accuracy.md, "Forced response").
//!
//! Small models, each forced by a sine held over the step (mid-step value, as the rigs do),
//! integrated at dt = 1 / 0.5 ms; after settling, the steady-state phasor of the
//! acceleration over the phasor of the excitation is compared with the exact FRF:
//! * `joint_damper`: m on a z joint with k and c (Rapier's spring, the trapezoidal damper);
//! * `loop_damper`: the same with the damper as a loop-closing spring to the ground (a
//!   body force, like the engine's left mount);
//! * `tyre_post`: a wheel on a z joint standing on its tyre on a moving post (the
//!   hydropuls path), against the linearised model of carvib-mech.

use carvib_mech::frf::{linear_frf_values, FrfInput};
use carvib_mech::linear::FrictionMode;
use carvib_mech::Mechanism;
use carvib_sim::{Inputs, SimOptions, Simulation};
use nalgebra::{Complex, Vector3};
use std::f64::consts::PI;
use std::path::PathBuf;
use std::sync::Arc;

type C64 = Complex<f64>;

const MASS: f64 = 10.0;
const F0_HZ: f64 = 21.5;
const ZETA: f64 = 0.023;
/// Forcing frequency: just above the resonance, where |H| is most sensitive to the scheme.
const F_HZ: f64 = 21.8;

fn stiffness() -> f64 {
    MASS * (2.0 * PI * F0_HZ).powi(2)
}
fn damping() -> f64 {
    2.0 * ZETA * MASS * 2.0 * PI * F0_HZ
}

fn load(tag: &str, toml: &str) -> Arc<Mechanism> {
    let dir =
        std::env::temp_dir().join(format!("carvib-forced-order-{}-{tag}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("scene.toml");
    std::fs::write(&path, toml).unwrap();
    let model = carvib_model::load_model(&path).unwrap();
    std::fs::remove_dir_all(&dir).ok();
    Arc::new(Mechanism::new(&model).unwrap())
}

/// One mass on a z joint; the damper in the joint or as a loop spring to the ground.
fn oscillator(damper_in_joint: bool) -> Arc<Mechanism> {
    let (k, c) = (stiffness(), damping());
    let (jc, lc) = if damper_in_joint { (c, 0.0) } else { (0.0, c) };
    load(
        if damper_in_joint { "joint" } else { "loop" },
        &format!(
            r#"
name = "forced oscillator"
gravity = [0.0, 0.0, 0.0]
[bodies.m]
mass = {MASS}
inertia = [1.0, 1.0, 1.0]
cog = [0.0, 0.0, 0.5]
[joints.j]
parent = "ground"
child = "m"
at = [0.0, 0.0, 0.5]
dofs = [{{ trans = "z", stiffness = {k}, damping = {jc} }}]
[springs.damper]
kind = "translation"
body_a = "ground"
body_b = "m"
at = [0.0, 0.0, 0.5]
axis = "z"
stiffness = 0.0
damping = {lc}
[simulation]
dt = 1.0e-3
substeps = 1
sample_rate = 1000.0
"#
        ),
    )
}

/// A 20 kg wheel on a vertical joint (no spring: the tyre carries it) on a moving post.
fn wheel_on_post() -> Arc<Mechanism> {
    let tir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../scenes/tyres/205_55R16.tir");
    load(
        "tyre",
        &format!(
            r#"
name = "wheel on a post"
gravity = [0.0, 0.0, -9.81]
[bodies.wheel]
mass = 20.0
inertia = [0.6, 1.0, 0.6]
cog = [0.0, 0.0, 0.3]
[joints.j]
parent = "ground"
child = "wheel"
at = [0.0, 0.0, 0.3]
dofs = [{{ trans = "z" }}]
[tyres.t]
wheel = "wheel"
property_file = "{}"
[sensors.hub]
body = "wheel"
at = [0.0, 0.0, 0.3]
axis = "z"
[simulation]
dt = 1.0e-3
substeps = 1
sample_rate = 1000.0
"#,
            tir.display()
        ),
    )
}

/// Least-squares phasor (cos, sin and a constant) of `y` sampled at `t` at ω.
fn phasor(t: &[f64], y: &[f64], w: f64) -> C64 {
    let mut a = nalgebra::Matrix3::<f64>::zeros();
    let mut b = nalgebra::Vector3::<f64>::zeros();
    for (&ti, &yi) in t.iter().zip(y) {
        let r = nalgebra::Vector3::new((w * ti).cos(), (w * ti).sin(), 1.0);
        a += r * r.transpose();
        b += r * yi;
    }
    let x = a.lu().solve(&b).unwrap();
    // y = Re(X e^{iωt}) = xc cos − xs' sin  →  X = xc − i·xs.
    C64::new(x[0], -x[1])
}

/// What drives the model.
#[derive(Clone, Copy)]
enum Drive {
    /// A force on body 0 at its CoG along z [N].
    Force(f64),
    /// The road under tyre 0 [m].
    Post(f64),
}

/// Steady-state acceleration of body 0 at its CoG along z over the excitation (force, or
/// post acceleration), measured at step `dt`.
fn measured_frf(mech: &Arc<Mechanism>, drive: Drive, dt: f64) -> C64 {
    let mut sim = Simulation::with_options(
        mech.clone(),
        SimOptions {
            dt: Some(dt),
            ..Default::default()
        },
    )
    .unwrap();
    let w = 2.0 * PI * F_HZ;
    let (settle, measure) = (5.0, 2.0);
    let n = ((settle + measure) / dt).round() as usize;
    let n0 = (settle / dt).round() as usize;
    let cog = mech.model.bodies[0].cog;
    let (mut t, mut acc, mut exc) = (Vec::new(), Vec::new(), Vec::new());
    let mut inputs = Inputs::default();
    for k in 0..n {
        // The value held over [t, t + dt): the middle of the step (the rigs' convention).
        let tm = (k as f64 + 0.5) * dt;
        let e = match drive {
            Drive::Force(f) => {
                inputs.point_forces = vec![(0, cog, Vector3::z() * f * (w * tm).sin())];
                f * (w * tm).sin()
            }
            Drive::Post(a) => {
                inputs.road = vec![(a * (w * tm).sin(), a * w * (w * tm).cos())];
                -a * w * w * (w * tm).sin()
            }
        };
        sim.step(&inputs);
        if k >= n0 {
            t.push((k + 1) as f64 * dt);
            acc.push(sim.point_acceleration(sim.body_states(), 0, &cog, &Vector3::z()));
            exc.push(e);
        }
    }
    phasor(&t, &acc, w) / phasor(&t, &exc, w)
}

/// Errors |H_h − H|/|H| at dt = 1, 0.5, 0.25 ms and the orders between them.
fn errors(mech: &Arc<Mechanism>, drive: Drive, exact: C64, label: &str) -> Vec<f64> {
    let e: Vec<f64> = [1e-3, 5e-4, 2.5e-4]
        .iter()
        .map(|&dt| (measured_frf(mech, drive, dt) - exact).norm() / exact.norm())
        .collect();
    println!(
        "{label}: complex error {:.4} / {:.4} / {:.4} % at dt 1 / 0.5 / 0.25 ms, order {:.2}, {:.2}",
        100.0 * e[0],
        100.0 * e[1],
        100.0 * e[2],
        (e[0] / e[1]).log2(),
        (e[1] / e[2]).log2()
    );
    e
}

fn oscillator_exact() -> C64 {
    let w = 2.0 * PI * F_HZ;
    let (k, c) = (stiffness(), damping());
    C64::new(-w * w, 0.0) / C64::new(k - MASS * w * w, w * c)
}

#[test]
fn joint_damper_forced_response_is_second_order() {
    let e = errors(
        &oscillator(true),
        Drive::Force(100.0),
        oscillator_exact(),
        "joint damper",
    );
    assert!((e[0] / e[1]).log2() >= 1.8, "{e:?}");
}

/// The scheme's own steady state for the oscillator, from its discrete map (an oracle
/// independent of Rapier): symplectic Euler, xₙ = X zⁿ, z = e^{iωh}, qdₙ = (xₙ − xₙ₋₁)/h,
/// the damper fed with `damper_velocity(qdₙ₋₁, qdₙ)`, the excitation sample the force
/// held over the step. Error against the exact FRF.
fn discrete_map_error(h: f64, damper_velocity: impl Fn(C64, C64) -> C64) -> f64 {
    let w = 2.0 * PI * F_HZ;
    let z = C64::new(0.0, w * h).exp();
    let one = C64::new(1.0, 0.0);
    let vn = (one - one / z) / h;
    let (vp, v1) = (vn / z, (z - one) / h);
    let x = one / (MASS * (v1 - vn) / h + stiffness() + damping() * damper_velocity(vp, vn));
    let h_map = (v1 - vn) / h * x;
    (h_map - oscillator_exact()).norm() / oscillator_exact().norm()
}

#[test]
fn loop_damper_forced_response_is_second_order() {
    let e = errors(
        &oscillator(false),
        Drive::Force(100.0),
        oscillator_exact(),
        "loop damper",
    );
    assert!((e[0] / e[1]).log2() >= 1.8, "{e:?}");
    // The measured error is the scheme's: the damper sees qdₙ + (qdₙ − qdₙ₋₁)/2 (qd at
    // the start of the step); fed with qdₙ (qd half a step earlier) it is 9.1 % at 1 ms
    // and first order.
    for (&ei, h) in e.iter().zip([1e-3, 5e-4]) {
        let map = discrete_map_error(h, |vp, vn| 1.5 * vn - 0.5 * vp);
        assert!(
            (ei - map).abs() < 0.02 * map,
            "{ei} against the discrete map's {map}"
        );
    }
    let lagging = discrete_map_error(1e-3, |_, vn| vn);
    assert!(lagging > 2.5 * e[0], "{lagging}");
}

#[test]
fn tyre_post_forced_response_is_second_order() {
    let mech = wheel_on_post();
    let lin = mech.linearize(FrictionMode::Stuck);
    let input = FrfInput::Road {
        tyres: vec![(0, 1.0)],
    };
    let rows = mech.sensor_rows(&lin);
    let exact = linear_frf_values(&mech, &lin, &input, &rows, &[F_HZ])[0][0];
    let e = errors(&mech, Drive::Post(1e-5), exact, "tyre on post");
    assert!((e[0] / e[1]).log2() >= 1.8, "{e:?}");
}
