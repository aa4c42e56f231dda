//! Contact at standstill and low speed: finite carcass stiffness, no drift, no NaN.
use carvib_tyre::*;
use nalgebra::Vector3;

fn tyre() -> TyreModel {
    let p = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../scenes/tyres/205_55R16.tir"
    );
    TyreModel::from_tir_file(p).unwrap().0
}

/// Wheel of the carvib world (forward = −x, spin axis to the left = −y), at rest, centre
/// height such that the static load is `fz`.
fn at_rest(t: &TyreModel, fz: f64) -> WheelKinematics {
    WheelKinematics {
        centre: Vector3::new(0.0, 0.737, t.unloaded_radius() - t.static_deflection(fz)),
        velocity: Vector3::zeros(),
        spin_axis: Vector3::new(0.0, -1.0, 0.0),
        angular_velocity: Vector3::zeros(),
        road_height: 0.0,
        road_height_rate: 0.0,
        road_slope: 0.0,
    }
}

fn finite(o: &ContactOutput) -> bool {
    o.force.iter().chain(o.moment.iter()).all(|x| x.is_finite())
        && o.kappa.is_finite()
        && o.alpha.is_finite()
}

#[test]
fn zero_slip_at_standstill_stays_zero() {
    let t = tyre();
    let kin = at_rest(&t, 3500.0);
    let mut st = ContactState::default();
    for _ in 0..10_000 {
        t.advance(&mut st, &kin, 1e-3);
        let o = t.contact(&st, &kin);
        assert!(finite(&o));
        assert!(o.in_contact);
        assert!((o.fz - 3500.0).abs() < 1e-6, "{}", o.fz);
        assert_eq!(o.force.x, 0.0);
        assert_eq!(o.force.y, 0.0);
    }
    assert_eq!(st, ContactState::default());
}

#[test]
fn cambered_wheel_at_standstill_has_no_side_force() {
    // Camber thrust needs rolling: at rest with 2 deg camber and no deflection, Fy = 0.
    let t = tyre();
    let g: f64 = 2f64.to_radians();
    let mut kin = at_rest(&t, 3500.0);
    kin.spin_axis = Vector3::new(0.0, -g.cos(), g.sin());
    let mut st = ContactState::default();
    for _ in 0..1000 {
        t.advance(&mut st, &kin, 1e-3);
    }
    let o = t.contact(&st, &kin);
    assert!(finite(&o));
    assert!((o.gamma - g).abs() < 1e-12);
    assert!(o.fx.abs() < 1e-9 && o.fy.abs() < 1e-9, "{} {}", o.fx, o.fy);
    // while rolling the camber thrust is there (towards the leaning side)
    let r = t.steady(o.fz, 0.0, 0.0, g, 20.0);
    assert!(r.fy < -100.0, "{}", r.fy);
}

#[test]
fn lateral_step_gives_carcass_stiffness_and_no_drift() {
    let t = tyre();
    let fz = 3500.0;
    let mut kin = at_rest(&t, fz);
    let y0 = kin.centre.y;
    let mut st = ContactState::default();
    let dt = 1e-3;
    // move the wheel 2 mm to the right (world +y) in 10 ms, then hold for 10 s
    let dy = 0.002;
    for i in 0..10_010 {
        let moving = i < 10;
        kin.velocity = if moving {
            Vector3::new(0.0, dy / 0.01, 0.0)
        } else {
            Vector3::zeros()
        };
        let o = t.contact(&st, &kin);
        assert!(finite(&o));
        t.advance(&mut st, &kin, dt);
        kin.centre.y += kin.velocity.y * dt;
        if i > 20 {
            let o = t.contact(&st, &kin);
            let ky = t.standstill_stiffness(fz).ky;
            // force on the wheel: back to the left (world −y) = −ky·Δy, within 0.5 %
            assert!(
                (o.force.y + ky * dy).abs() < 0.005 * ky * dy,
                "{} vs {}",
                o.force.y,
                -ky * dy
            );
            assert!(o.force.x.abs() < 1e-9);
        }
    }
    assert!((kin.centre.y - y0 - dy).abs() < 1e-12);
    // the state did not drift while holding
    let v_end = st.v;
    for _ in 0..10_000 {
        t.advance(&mut st, &kin, dt);
    }
    assert_eq!(st.v, v_end);
}

#[test]
fn longitudinal_step_gives_carcass_stiffness() {
    let t = tyre();
    let fz = 3500.0;
    let mut kin = at_rest(&t, fz);
    let mut st = ContactState::default();
    // wheel pushed 1 mm backwards (world +x, i.e. opposite to forward) without rotating
    kin.velocity = Vector3::new(0.1, 0.0, 0.0);
    for _ in 0..10 {
        t.advance(&mut st, &kin, 1e-3);
        kin.centre.x += 0.1 * 1e-3;
    }
    kin.velocity = Vector3::zeros();
    let o = t.contact(&st, &kin);
    let kx = t.standstill_stiffness(fz).kx;
    assert!(
        (o.force.x + kx * 1e-3).abs() < 0.005 * kx * 1e-3,
        "{} {}",
        o.force.x,
        -kx * 1e-3
    );
}

#[test]
fn wheel_mass_on_tyre_settles_without_drift() {
    // 20.5 kg wheel free laterally on the tyre, explicit (symplectic Euler) at dt = 1e-3:
    // rings at sqrt(ky/m) and decays with the low-speed carcass damping.
    let t = tyre();
    let fz = 3500.0;
    let m = 20.56;
    for dt in [1e-3, 1e-4] {
        let mut kin = at_rest(&t, fz);
        let y0 = kin.centre.y;
        kin.velocity.y = 0.05;
        let mut st = ContactState::default();
        let n = (3.0 / dt) as usize;
        let mut peak_late = 0.0f64;
        for i in 0..n {
            let o = t.contact(&st, &kin);
            assert!(finite(&o));
            kin.velocity.y += o.force.y / m * dt;
            // advance the tread state with the same velocity that moves the wheel, so
            // the tread deflection and the wheel position stay consistent
            t.advance(&mut st, &kin, dt);
            kin.centre.y += kin.velocity.y * dt;
            if i > n - (0.5 / dt) as usize {
                peak_late = peak_late.max((kin.centre.y - y0).abs());
            }
        }
        let lin = t.standstill_stiffness(fz);
        let amp0 = 0.05 / (lin.ky / m).sqrt();
        // decayed to below 1 % of the initial amplitude and sits where it stopped (no drift
        // away from a fixed equilibrium: the tread stays where it touched the road)
        assert!(peak_late < 0.01 * amp0, "dt {dt}: {peak_late} vs {amp0}");
        let o = t.contact(&st, &kin);
        assert!(o.force.y.abs() < 0.01 * lin.ky * amp0, "{}", o.force.y);
    }
}

#[test]
fn sliding_at_standstill_saturates_and_does_not_wind_up() {
    let t = tyre();
    let fz = 3500.0;
    let mut kin = at_rest(&t, fz);
    let mut st = ContactState::default();
    kin.velocity = Vector3::new(0.0, 0.5, 0.0);
    let mut fmax = 0.0f64;
    for _ in 0..1000 {
        // 0.5 m of sideways motion at 0.5 m/s
        t.advance(&mut st, &kin, 1e-3);
        kin.centre.y += 0.5e-3;
        let o = t.contact(&st, &kin);
        assert!(finite(&o));
        fmax = fmax.max(o.force.y.abs());
    }
    let mu_fz = t.steady(fz, 0.0, 0.0, 0.0, 0.0).muy * fz;
    assert!(
        fmax <= mu_fz * 1.0001 && fmax > 0.9 * mu_fz,
        "{fmax} {mu_fz}"
    );
    assert!(
        st.v.abs() < 0.5 * t.sigma_alpha(fz, 0.0),
        "state bounded: {}",
        st.v
    );
    // reverse: the force changes sign after a few mm, not after 0.5 m
    kin.velocity = Vector3::new(0.0, -0.5, 0.0);
    let mut travelled = 0.0;
    loop {
        t.advance(&mut st, &kin, 1e-3);
        kin.centre.y -= 0.5e-3;
        travelled += 0.5e-3;
        kin.velocity = Vector3::zeros();
        let o = t.contact(&st, &kin);
        kin.velocity = Vector3::new(0.0, -0.5, 0.0);
        if o.force.y > 0.0 {
            break;
        }
        assert!(travelled < 0.1, "wound up");
    }
}

#[test]
fn lift_off_and_no_pull_on_the_road() {
    let t = tyre();
    let mut kin = at_rest(&t, 3500.0);
    let mut st = ContactState { u: 0.001, v: 0.001 };
    // pulled up fast: the damping force must not make Fz negative
    kin.velocity.z = 5.0;
    let o = t.contact(&st, &kin);
    assert!(o.fz >= 0.0 && o.force.z >= 0.0);
    // off the road: nothing, and the deflection states spring back
    kin.centre.z = t.unloaded_radius() + 0.01;
    let o = t.contact(&st, &kin);
    assert!(!o.in_contact && o.force == Vector3::zeros() && o.moment == Vector3::zeros());
    t.advance(&mut st, &kin, 1e-3);
    assert_eq!(st, ContactState::default());
    // Fz is never negative anywhere
    for i in 0..200 {
        let rho = -0.01 + i as f64 * 1e-3;
        for rate in [-10.0, -1.0, 0.0, 1.0] {
            assert!(t.vertical_force(rho, rate, 0.0, 0.0) >= 0.0);
        }
    }
}

#[test]
fn rolling_converges_to_steady_magic_formula() {
    // 20 m/s forward with 2 deg slip angle and 3 % drive slip: after many relaxation
    // lengths, Fx and Fy equal the steady-state Magic Formula at the same slips.
    let t = tyre();
    let fz = 3500.0;
    let mut kin = at_rest(&t, fz);
    let v = 20.0;
    let a: f64 = 2f64.to_radians();
    let kappa = 0.03;
    let rho = t.static_deflection(fz);
    let re = t.effective_rolling_radius(rho, 0.0);
    // forward = −x; ISO α = atan(Vcy/|Vcx|): velocity component to the left (world −y)
    kin.velocity = Vector3::new(-v, -v * a.tan(), 0.0);
    let omega = v * (1.0 + kappa) / re; // κ = −Vsx/|Vx| = (ΩRe − V)/V
                                        // Ω·spin_axis > 0 for forward rolling; Re changes with the spin speed (QV1 = 0 here)
    kin.angular_velocity = Vector3::new(0.0, -1.0, 0.0) * omega;
    let mut st = ContactState::default();
    for _ in 0..2000 {
        t.advance(&mut st, &kin, 1e-3);
    }
    let o = t.contact(&st, &kin);
    assert!((o.kappa - kappa).abs() < 1e-6, "{}", o.kappa);
    assert!((o.alpha - a).abs() < 1e-6, "{}", o.alpha);
    let s = t.steady(o.fz, kappa, a, 0.0, v);
    assert!((o.fx - s.fx).abs() < 1e-3 * s.fx.abs(), "{} {}", o.fx, s.fx);
    assert!((o.fy - s.fy).abs() < 1e-3 * s.fy.abs(), "{} {}", o.fy, s.fy);
    assert!(o.fx > 0.0 && o.fy < 0.0); // driving force forward; side force opposes sliding
                                       // world: forward force along −x; side force to the right (+y world) opposes the drift
    assert!(o.force.x < 0.0 && o.force.y > 0.0);
}

#[test]
fn vertical_shaking_at_standstill_keeps_lateral_preload() {
    // Under vertical vibration with a lateral preload the lateral state must not creep.
    let t = tyre();
    let fz = 3500.0;
    let mut kin = at_rest(&t, fz);
    let z0 = kin.centre.z;
    let mut st = ContactState { u: 0.0, v: -0.001 };
    let dt = 1e-3;
    for i in 0..20_000 {
        let tt = i as f64 * dt;
        let w = 2.0 * std::f64::consts::PI * 12.0;
        kin.centre.z = z0 + 0.003 * (w * tt).sin();
        kin.velocity.z = 0.003 * w * (w * tt).cos();
        let o = t.contact(&st, &kin);
        assert!(finite(&o) && o.fz >= 0.0);
        t.advance(&mut st, &kin, dt);
    }
    assert!((st.v + 0.001).abs() < 1e-12, "{}", st.v);
}

#[test]
fn cambered_design_position_is_in_equilibrium() {
    // The simulator places a cambered wheel with static_centre_height: the contact then
    // carries exactly the load, and at rest there is no aligning moment.
    let t = tyre();
    for g in [-0.03f64, 0.0, 0.02] {
        let mut kin = at_rest(&t, 3500.0);
        kin.spin_axis = Vector3::new(0.0, -g.cos(), g.sin());
        kin.centre.z = t.static_centre_height(3500.0, g);
        let o = t.contact(&ContactState { u: 0.0, v: -0.002 }, &kin);
        assert!((o.fz - 3500.0).abs() < 1e-6, "{g}: {}", o.fz);
        assert!(o.mz.abs() < 1e-9, "no trail at standstill: {}", o.mz);
    }
}

#[test]
fn aligning_moment_builds_up_smoothly_with_speed() {
    let t = tyre();
    let fz = 3500.0;
    let mut last = 0.0f64;
    for i in 0..=40 {
        let v = i as f64 * 0.05; // 0 .. 2 m/s
        let mut kin = at_rest(&t, fz);
        kin.velocity = Vector3::new(-v, 0.0, 0.0);
        kin.angular_velocity = Vector3::new(
            0.0,
            -v / t.effective_rolling_radius(t.static_deflection(fz), 0.0),
            0.0,
        );
        let o = t.contact(&ContactState { u: 0.0, v: -0.004 }, &kin);
        assert!(finite(&o));
        assert!(o.mz.abs() >= last - 1e-9, "monotone build-up");
        last = o.mz.abs();
    }
    assert!(last > 5.0, "{last}");
}

#[test]
fn rolling_beyond_the_peak_keeps_the_sliding_branch() {
    // 20 m/s at 14 deg slip angle: the state is not clamped, Fy is on the falling branch.
    let t = tyre();
    let fz = 3500.0;
    let mut kin = at_rest(&t, fz);
    let v = 20.0;
    let a: f64 = 14f64.to_radians();
    let re = t.effective_rolling_radius(t.static_deflection(fz), 0.0);
    kin.velocity = Vector3::new(-v, -v * a.tan(), 0.0);
    kin.angular_velocity = Vector3::new(0.0, -v / re, 0.0);
    let mut st = ContactState::default();
    for _ in 0..2000 {
        t.advance(&mut st, &kin, 1e-3);
    }
    let o = t.contact(&st, &kin);
    assert!((o.alpha - a).abs() < 1e-6, "{}", o.alpha.to_degrees());
    let s = t.steady(o.fz, 0.0, a, 0.0, v);
    assert!((o.fy - s.fy).abs() < 1e-6 * s.fy.abs());
    assert!(s.fy.abs() < 0.99 * s.muy * o.fz);
}

/// On the effective road plane of a slope (an obstacle's edge under the tyre), the wheel
/// whose centre is R0 − ρ from the plane (measured along the plane's normal) carries the
/// level-ground load for ρ, along the plane's normal: tilted back by atan(slope), so a
/// rising edge pushes the wheel rearward with Fz·sin β. Geometry only: checked against
/// the plane through the road point below the centre, not against the code's formulas.
#[test]
fn a_sloped_road_plane_tilts_the_load_back_by_the_slope_angle() {
    let t = tyre();
    let fz = 3500.0;
    let rho = t.static_deflection(fz);
    for slope in [0.05f64, 0.13, -0.1] {
        let beta = slope.atan();
        let mut kin = at_rest(&t, fz);
        // The plane rises towards −x (forward) and passes through (x_c, ·, h) below the
        // centre: the centre is h_c·cos β from it, h_c the vertical height above that point.
        kin.road_slope = slope;
        kin.centre.z = (t.unloaded_radius() - rho) / beta.cos();
        let o = t.contact(&ContactState::default(), &kin);
        assert!(o.in_contact, "slope {slope}");
        let level = t.contact(&ContactState::default(), &at_rest(&t, fz));
        assert!(
            (o.fz - level.fz).abs() < 1e-6 * fz,
            "{} vs {}",
            o.fz,
            level.fz
        );
        // Forward is −x: a rising road (slope > 0) pushes the wheel rearward (+x).
        let f = o.force;
        assert!(
            (f.x - fz * beta.sin()).abs() < 1e-6 * fz,
            "slope {slope}: Fx_world {} vs {}",
            f.x,
            fz * beta.sin()
        );
        assert!((f.z - fz * beta.cos()).abs() < 1e-6 * fz);
        // No slip state, no spin: no tangential force in the plane.
        assert!(o.fx.abs() < 1e-9 && o.fy.abs() < 1e-9);
        // The contact point lies on the plane, below the centre along the wheel plane.
        let p = o.contact_point;
        let on_plane = (p.z - kin.road_height) + slope * (p.x - kin.centre.x);
        assert!(
            on_plane.abs() < 1e-9,
            "contact point off the plane by {on_plane}"
        );
    }
}
