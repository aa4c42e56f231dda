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

/// κ with tyre.steady(fz, κ).fx = fx within ±2 % slip.
fn kappa_for(tyre: &TyreModel, fz: f64, fx: f64, vx: f64) -> f64 {
    tyre.slip_for_fx(fz, fx, vx, 0.02)
        .expect("within ±2 % slip")
}

/// The vehicle rolling at `v` [m/s] (forward is −x) with its wheels spinning at v/Re.
fn rolling(v: f64) -> (Arc<Mechanism>, Simulation) {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let model = carvib_model::load_model(&root.join("scenes/vehicle.toml")).unwrap();
    let mech = Arc::new(Mechanism::new(&model).unwrap());
    let mut sim = Simulation::new(mech.clone()).unwrap();
    let qd = mech.rolling_velocity(v).unwrap();
    sim.set_generalized_velocity(&qd);
    (mech, sim)
}

/// A PI speed controller driving the rear wheels (reaction on the rear body).
struct RearDrive {
    v: f64,
    integral: f64,
    torque: f64,
}

impl RearDrive {
    const KP: f64 = 2000.0; // [Nm/(m/s)]
    const KI: f64 = 4000.0; // [Nm/m]
    fn set(&mut self, mech: &Mechanism, sim: &Simulation, inputs: &mut Inputs) {
        let model = &mech.model;
        let st = sim.body_states();
        let e = self.v + st[model.root()].linvel.x;
        self.integral += e * sim.dt();
        self.torque = Self::KP * e + Self::KI * self.integral;
        let rear = model.body_index("rear_body").unwrap();
        inputs.body_torques.clear();
        for t in mech.tyres.iter().filter(|t| t.name.starts_with('r')) {
            let axis = st[t.wheel].rotation * Vector3::new(0.0, -1.0, 0.0);
            inputs
                .body_torques
                .push((t.wheel, 0.5 * self.torque * axis));
            inputs.body_torques.push((rear, -0.5 * self.torque * axis));
        }
    }
}

#[test]
fn steady_driving_slips_match_the_tyre_and_the_car_runs_straight() {
    let v = 80.0 / 3.6;
    let (mech, mut sim) = rolling(v);
    let model = &mech.model;
    let body = model.root();
    let driven = ["rr", "rl"];
    let mut drive = RearDrive {
        v,
        integral: 0.0,
        torque: 0.0,
    };
    let (dt, settle, measure) = (sim.dt(), 6.0, 4.0);
    let mut n = 0.0;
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
        drive.set(&mech, &sim, &mut inputs);
        sim.step(&inputs);
        let st = sim.body_states();
        max_y = max_y.max(st[body].position.y.abs());
        max_yaw = max_yaw.max(st[body].rotation.scaled_axis().z.abs());
        if k as f64 * dt >= settle {
            n += 1.0;
            torque_mean += drive.torque;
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

/// 20 km/h over a 20 mm × 20 mm cleat across both tracks, on the effective (enveloped) road
/// under each tyre: the wheel-centre forces rise and ring down, nothing blows up, and the
/// car is back at steady rolling afterwards.
#[test]
fn cleat_at_20_kmh_gives_a_bounded_decaying_response() {
    use carvib_signal::road::{Obstacle, RoadProfile, Track};
    let v = 20.0 / 3.6;
    let (mech, mut sim) = rolling(v);
    let model = &mech.model;
    let at = 6.0; // cleat 6 m ahead of the front axle (x = 0 at the front contact points)
    let road = RoadProfile::with_obstacle(
        Obstacle::Cleat {
            height_m: 0.02,
            length_m: 0.02,
        },
        at,
        None,
        30.0,
        0.002,
    )
    .unwrap();
    // Footprint length 2a ≈ 2√(R0·ρ) at the static deflection.
    let t0 = &mech.tyres[0];
    let foot =
        2.0 * (t0.model.unloaded_radius() * t0.model.static_deflection(t0.static_load.0)).sqrt();
    let road = road.enveloped(foot);
    let mut drive = RearDrive {
        v,
        integral: 0.0,
        torque: 0.0,
    };
    let mut inputs = Inputs {
        road: vec![(0.0, 0.0); 4],
        road_slope: vec![0.0; 4],
        ..Default::default()
    };
    let dt = sim.dt();
    let steps = (5.0 / dt) as usize; // front at the cleat after ~1.1 s, rear ~1.6 s later
    let (mut fz, mut fx) = (vec![Vec::new(); 4], vec![Vec::new(); 4]);
    for _ in 0..steps {
        drive.set(&mech, &sim, &mut inputs);
        let st = sim.body_states();
        for (ti, t) in mech.tyres.iter().enumerate() {
            // Distance travelled by this wheel's contact point from the road's start.
            let s = -st[t.wheel].position.x;
            let track = if t.name.ends_with('l') {
                Track::Left
            } else {
                Track::Right
            };
            let vx = -st[t.wheel].linvel.x;
            let slope = road.slope(track, s);
            inputs.road[ti] = (road.height(track, s), slope * vx);
            inputs.road_slope[ti] = slope;
        }
        sim.step(&inputs);
        for (ti, o) in sim.tyre_outputs().iter().enumerate() {
            fz[ti].push(o.fz);
            // World x force on the wheel (rearward +): the tilted normal's share included.
            fx[ti].push(o.force.x);
        }
    }
    let k_at = |t: f64| (t / dt) as usize;
    for (ti, t) in mech.tyres.iter().enumerate() {
        let f0 = t.static_load.0;
        let z = &fz[ti];
        assert!(
            z.iter().chain(&fx[ti]).all(|x| x.is_finite()),
            "{}: not finite",
            t.name
        );
        let peak = z.iter().cloned().fold(0.0, f64::max);
        let low = z[k_at(0.5)..].iter().cloned().fold(f64::INFINITY, f64::min);
        let xpk = fx[ti].iter().map(|x| x.abs()).fold(0.0, f64::max);
        let rpk = fx[ti].iter().cloned().fold(0.0, f64::max);
        // before the cleat: steady; the hit: a clear rise; bounded (< 3 × static)
        let before = z[k_at(0.5)..k_at(0.9)]
            .iter()
            .map(|x| (x - f0).abs())
            .fold(0.0, f64::max);
        eprintln!("{}: Fz static {f0:.0} N, peak {peak:.0} N, min {low:.0} N, |Fx| peak {xpk:.0} N (rearward {rpk:.0} N, footprint {foot:.3} m); before the cleat ±{before:.0} N", t.name);
        assert!(
            peak > f0 + 300.0,
            "{}: the cleat is felt (peak {peak} N)",
            t.name
        );
        assert!(peak < 3.0 * f0, "{}: bounded (peak {peak} N)", t.name);
        // The cleat's rising edge pushes the wheel back: at least the static load times the
        // enveloped edge's mean slope over the footprint, h/(2a), as a lower bound of the
        // rearward force (the load rises over the edge too).
        let rear_peak = fx[ti].iter().cloned().fold(0.0, f64::max);
        assert!(
            rear_peak > 0.8 * f0 * 0.02 / foot,
            "{}: rearward force at the cleat {rear_peak} N",
            t.name
        );
        // ringing has died out 1.5 s after the rear wheels' hit
        let tail = z[k_at(4.5)..]
            .iter()
            .map(|x| (x - f0).abs())
            .fold(0.0, f64::max);
        assert!(
            tail < 0.05 * f0,
            "{}: still ringing ±{tail} N at the end",
            t.name
        );
    }
    let speed = -sim.body_states()[model.root()].linvel.x;
    assert!(
        (speed - v).abs() < 0.02 * v,
        "speed after the cleat {speed}"
    );
}
