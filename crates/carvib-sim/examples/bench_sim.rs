//! Wall time per simulated second of the Rapier simulation, against the cheapest
//! integrator of the same DOFs: plain symplectic Euler on the linearised state space
//! (dense M⁻¹K and M⁻¹C matvecs, same dt), measured in the same run; plus a profile of
//! where a step's time goes.
//!
//!     cargo run -p carvib-sim --release --example bench_sim [-- <simulated seconds>]

use carvib_mech::linear::FrictionMode;
use carvib_mech::Mechanism;
use carvib_sim::{Inputs, SimOptions, Simulation};
use nalgebra::{DMatrix, DVector, Vector3};
use std::path::Path;
use std::sync::Arc;
use std::time::Instant;

fn scene(name: &str) -> std::path::PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../scenes")
        .join(name)
}

/// Symplectic Euler on M q̈ + C q̇ + K q = f: returns wall seconds for `steps` steps.
fn baseline(mech: &Mechanism, dt: f64, steps: usize) -> (f64, usize) {
    let lin = mech.linearize(FrictionMode::Stuck);
    let n = lin.kept.len();
    let minv = lin.m.clone().try_inverse().unwrap();
    let mk = -&minv * &lin.k;
    let mc = -&minv * &lin.c;
    let b = minv.column(0).into_owned();
    let mut q = DVector::<f64>::zeros(n);
    let mut v = DVector::<f64>::zeros(n);
    let mut acc = DVector::<f64>::zeros(n);
    let t0 = Instant::now();
    for k in 0..steps {
        let u = 200.0 * (2.0 * std::f64::consts::PI * 10.0 * k as f64 * dt).sin();
        acc.gemv(1.0, &mk, &q, 0.0);
        acc.gemv(1.0, &mc, &v, 1.0);
        acc.axpy(u, &b, 1.0);
        v.axpy(dt, &acc, 1.0);
        q.axpy(dt, &v, 1.0);
    }
    let wall = t0.elapsed().as_secs_f64();
    std::hint::black_box(&q);
    let _ = DMatrix::<f64>::zeros(0, 0);
    (wall, n)
}

fn run(name: &str, seconds: f64) {
    let model = carvib_model::load_model(&scene(name)).unwrap();
    let mech = Arc::new(Mechanism::new(&model).unwrap());
    let mut sim = Simulation::with_options(mech.clone(), SimOptions::default()).unwrap();
    let dt = sim.dt();
    let steps = (seconds / dt).round() as usize;
    let cog = model.bodies[0].cog;
    let mut inputs = Inputs::default();
    let mut sink = 0.0;
    let (mut t_sensor, mut t_input) = (0.0, 0.0);
    let t0 = Instant::now();
    for k in 0..steps {
        let ta = Instant::now();
        let u = 200.0 * (2.0 * std::f64::consts::PI * 10.0 * k as f64 * dt).sin();
        inputs.point_forces.clear();
        inputs
            .point_forces
            .push((0, cog, Vector3::new(0.0, 0.0, u)));
        let tb = Instant::now();
        sim.step(&inputs);
        let tc = Instant::now();
        sink += sim.sensor_accelerations().iter().sum::<f64>();
        let td = Instant::now();
        t_input += (tb - ta).as_secs_f64();
        t_sensor += (td - tc).as_secs_f64();
    }
    let wall = t0.elapsed().as_secs_f64();
    std::hint::black_box(sink);
    let tm = sim.timing();
    let (wb, nk) = baseline(&mech, dt, steps);
    let per = |x: f64| x / seconds;
    println!(
        "{name}: {} DOF ({} kept stuck), {} bodies, {} tyres, {} springs, dt {} ms, {} substep(s), {} steps",
        mech.ndofs(),
        nk,
        model.bodies.len(),
        mech.tyres.len(),
        mech.springs.len(),
        dt * 1e3,
        sim.substeps(),
        steps
    );
    println!(
        "  Rapier simulation        {:9.5} s wall / simulated s  ({:6.1} us/step)",
        per(wall),
        wall / steps as f64 * 1e6
    );
    println!(
        "    forces (states, springs, tyres)  {:9.5} s/s",
        per(tm.forces.as_secs_f64())
    );
    println!(
        "    Rapier world.step()              {:9.5} s/s",
        per(tm.rapier.as_secs_f64())
    );
    println!(
        "    post (accelerations, friction)   {:9.5} s/s",
        per(tm.post.as_secs_f64())
    );
    println!(
        "    sensor accelerations             {:9.5} s/s",
        per(t_sensor)
    );
    println!(
        "    inputs                           {:9.5} s/s",
        per(t_input)
    );
    println!(
        "  linear symplectic Euler  {:9.5} s wall / simulated s  ({:6.2} us/step)",
        per(wb),
        wb / steps as f64 * 1e6
    );
    println!("  ratio Rapier / baseline  {:9.1}", wall / wb);
}

fn main() {
    let seconds: f64 = std::env::args()
        .nth(1)
        .and_then(|s| s.parse().ok())
        .unwrap_or(5.0);
    run("biw.toml", seconds);
    run("vehicle.toml", seconds);
}
