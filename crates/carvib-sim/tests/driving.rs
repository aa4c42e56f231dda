//! The car rolling at 80 km/h on a flat road, rear-wheel drive held at speed by a PI
//! controller (drive torque on the rear wheels, reaction on the rear body): the steady
//! slips agree with the tyre's own steady Magic Formula and the wheels' moment balance
//! (independent of the simulation: statics of a rolling wheel), and the car runs straight.
//! Groundwork of the driving scenario (issue 16).

use carvib_mech::Mechanism;
use carvib_sim::{Inputs, Simulation};
use carvib_tyre::TyreModel;
use nalgebra::Vector3;
use std::sync::Arc;

/// κ with tyre.steady(fz, κ).fx = fx, by bisection on ±2 % slip (Fx(κ) is monotonic there).
fn kappa_for(tyre: &TyreModel, fz: f64, fx: f64, vx: f64) -> f64 {
    let (mut lo, mut hi) = (-0.02, 0.02);
    for _ in 0..100 {
        let mid = 0.5 * (lo + hi);
        if tyre.steady(fz, mid, 0.0, 0.0, vx).fx < fx {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    0.5 * (lo + hi)
}

#[test]
fn steady_driving_slips_match_the_tyre_and_the_car_runs_straight() {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let model = carvib_model::load_model(&root.join("scenes/vehicle.toml")).unwrap();
    let mech = Arc::new(Mechanism::new(&model).unwrap());
    let mut sim = Simulation::new(mech.clone()).unwrap();
    let v = 80.0 / 3.6;
    // Start rolling: the body at -v along x (forward is -x), the wheels spinning at v/Re.
    let mut qd = vec![0.0; mech.ndofs()];
    for (d, q) in qd.iter_mut().enumerate() {
        let key = mech.dof_key(d);
        if key.ends_with(".tx") {
            *q = -v;
        } else if let Some(t) = mech
            .tyres
            .iter()
            .find(|t| key == format!("joints.bearing_{}.dofs[0]", t.name))
        {
            let rho = t.model.static_deflection(t.static_load.0);
            // +y joint axis, forward rolling spins about -y.
            *q = -v
                / t.model
                    .effective_rolling_radius(rho, v / t.model.unloaded_radius());
        }
    }
    sim.set_generalized_velocity(&qd);
    let body = model.root();
    let rear = model.body_index("rear_body").unwrap();
    let driven = ["rr", "rl"];
    let (kp, ki) = (2000.0, 4000.0); // [Nm/(m/s)], [Nm/m]
    let (dt, settle, measure) = (sim.dt(), 6.0, 4.0);
    let (mut integral, mut n) = (0.0, 0.0);
    let mut inputs = Inputs {
        road: vec![(0.0, 0.0); 4],
        ..Default::default()
    };
    // Means over the measure window per tyre: κ, Fx, Fz, My, loaded radius; drive torque.
    let mut mean = vec![[0.0; 5]; 4];
    let mut torque_mean = 0.0;
    let (mut max_y, mut max_yaw) = (0.0f64, 0.0f64);
    let steps = ((settle + measure) / dt).round() as usize;
    for k in 0..steps {
        let st = sim.body_states();
        let e = v + st[body].linvel.x;
        integral += e * dt;
        let torque = kp * e + ki * integral;
        inputs.body_torques.clear();
        for t in mech
            .tyres
            .iter()
            .filter(|t| driven.contains(&t.name.as_str()))
        {
            let axis = st[t.wheel].rotation * Vector3::new(0.0, -1.0, 0.0);
            inputs.body_torques.push((t.wheel, 0.5 * torque * axis));
            inputs.body_torques.push((rear, -0.5 * torque * axis));
        }
        sim.step(&inputs);
        let st = sim.body_states();
        max_y = max_y.max(st[body].position.y.abs());
        max_yaw = max_yaw.max(st[body].rotation.scaled_axis().z.abs());
        if k as f64 * dt >= settle {
            n += 1.0;
            torque_mean += torque;
            for (ti, t) in mech.tyres.iter().enumerate() {
                let kin = t.kinematics(&st[t.wheel], (t.road_height, 0.0));
                let o = t.model.contact(&sim.tyre_states()[ti], &kin);
                let r_loaded = kin.centre.z - kin.road_height;
                for (m, x) in mean[ti]
                    .iter_mut()
                    .zip([o.kappa, o.fx, o.fz, o.my, r_loaded])
                {
                    *m += x;
                }
            }
        }
    }
    for m in &mut mean {
        m.iter_mut().for_each(|x| *x /= n);
    }
    torque_mean /= n;
    let speed = -sim.body_states()[body].linvel.x;
    assert!((speed - v).abs() < 0.01 * v, "speed {speed} m/s");
    let mut undriven_fx = 0.0;
    for (ti, t) in mech.tyres.iter().enumerate() {
        let [kappa, fx, fz, my, rl] = mean[ti];
        eprintln!(
            "{}: κ {kappa:+.6}, Fx {fx:+.2} N, Fz {fz:.1} N, My {my:+.3} Nm, R_l {rl:.4} m",
            t.name
        );
        if !driven.contains(&t.name.as_str()) {
            // Free-rolling wheel (no bearing torque, no spin acceleration): about the ISO y
            // axis (left, the forward spin direction) the road's Fx at the contact point,
            // R_l below the centre, gives −R_l·Fx; with the rolling-resistance moment My:
            // −R_l·Fx + My = 0.
            let fx_want = my / rl;
            let k_want = kappa_for(&t.model, fz, fx_want, v);
            eprintln!("  undriven: Fx for the moment balance {fx_want:+.2} N, κ* {k_want:+.6}");
            assert!(k_want < 0.0, "a free-rolling wheel brakes slightly");
            assert!(
                (kappa - k_want).abs() <= 0.02 * k_want.abs(),
                "κ {kappa} vs {k_want}"
            );
            undriven_fx += fx_want;
        }
    }
    // No aerodynamic drag: the driven wheels' Fx balances the undriven wheels' resistance.
    for (ti, t) in mech.tyres.iter().enumerate() {
        if driven.contains(&t.name.as_str()) {
            let [kappa, _fx, fz, my, rl] = mean[ti];
            let fx_want = -undriven_fx / driven.len() as f64;
            let k_want = kappa_for(&t.model, fz, fx_want, v);
            eprintln!(
                "  driven {}: Fx for Σ Fx = 0: {fx_want:+.2} N, κ* {k_want:+.6}",
                t.name
            );
            assert!(
                (kappa - k_want).abs() <= 0.02 * k_want.abs(),
                "κ {kappa} vs {k_want}"
            );
            // The drive torque T (about +y) carries the wheel's own rolling resistance too:
            // T − R_l·Fx + My = 0.
            let t_want = fx_want * rl - my;
            let t_got = 0.5 * torque_mean;
            assert!(
                (t_got - t_want).abs() <= 0.02 * t_want,
                "drive torque {t_got} vs {t_want} Nm"
            );
        }
    }
    // A symmetric car on a flat road, no steering: it must run straight.
    eprintln!(
        "max |y| {max_y:.2e} m, max |yaw| {max_yaw:.2e} rad over {} s",
        settle + measure
    );
    assert!(
        max_y < 1e-3 && max_yaw < 1e-4,
        "drift {max_y} m, yaw {max_yaw} rad"
    );
}
