//! Known properties of the Magic Formula and the vertical model.
use carvib_tyre::*;

fn ours() -> TyreModel {
    let p = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../scenes/tyres/205_55R16.tir"
    );
    TyreModel::from_tir_file(p).unwrap().0
}
fn fixture(n: &str) -> TyreModel {
    TyreModel::from_tir_file(format!("{}/tests/data/{n}.tir", env!("CARGO_MANIFEST_DIR")))
        .unwrap()
        .0
}

#[test]
fn fy_and_mz_odd_in_alpha_without_camber_and_offsets() {
    let t = ours();
    for fz in [1500.0, 4000.0, 7000.0] {
        for i in 1..60 {
            let a = i as f64 * 0.01;
            let p = t.steady(fz, 0.0, a, 0.0, 20.0);
            let m = t.steady(fz, 0.0, -a, 0.0, 20.0);
            assert!((p.fy + m.fy).abs() < 1e-9 * p.fy.abs().max(1.0));
            assert!((p.mz + m.mz).abs() < 1e-9 * p.mz.abs().max(1.0));
            assert_eq!(p.fx, m.fx);
        }
    }
}

#[test]
fn peaks_equal_mu_times_load() {
    let t = ours();
    let c = t.coeffs().clone();
    for fz in [2000.0, 4000.0, 6000.0] {
        let dfz = (fz - c.FNOMIN) / c.FNOMIN;
        let (mut fx, mut fy) = (0.0f64, 0.0f64);
        for i in 0..20000 {
            let s = i as f64 * 2.5e-5;
            fx = fx.max(t.steady(fz, s, 0.0, 0.0, 0.0).fx);
            fy = fy.max(t.steady(fz, 0.0, -s, 0.0, 0.0).fy);
        }
        let mux = c.PDX1 + c.PDX2 * dfz;
        let muy = c.PDY1 + c.PDY2 * dfz;
        assert!((fx - mux * fz).abs() < 1e-4 * fz, "{fx} {}", mux * fz);
        assert!((fy - muy * fz).abs() < 1e-4 * fz, "{fy} {}", muy * fz);
    }
    // at FNOMIN: Fx peak = PDX1·Fz
    let mut fx = 0.0f64;
    for i in 0..20000 {
        fx = fx.max(t.steady(4000.0, i as f64 * 2.5e-5, 0.0, 0.0, 0.0).fx);
    }
    assert!((fx - 1.10 * 4000.0).abs() < 0.5);
}

#[test]
fn slip_stiffnesses_from_pkx_pky() {
    let t = ours();
    let h = 1e-6;
    for fz in [2000.0, 4000.0, 6400.0] {
        let f0: f64 = 4000.0;
        let fz: f64 = fz;
        // Kya = PKY1·Fz0·sin(2·atan(Fz/(PKY2·Fz0))), PKY1 = −19, PKY2 = 1.6 (PKY4 = 2)
        let kya = -19.0 * f0 * (2.0 * (fz / (1.6 * f0)).atan()).sin();
        let num =
            (t.steady(fz, 0.0, h, 0.0, 0.0).fy - t.steady(fz, 0.0, -h, 0.0, 0.0).fy) / (2.0 * h);
        assert!((num - kya).abs() < 1e-4 * kya.abs(), "{num} {kya}");
        // Kxk = Fz·PKX1·exp(PKX3·dfz), PKX1 = 21, PKX3 = −0.25
        let kxk = fz * 21.0 * (-0.25 * (fz - f0) / f0).exp();
        let num =
            (t.steady(fz, h, 0.0, 0.0, 0.0).fx - t.steady(fz, -h, 0.0, 0.0, 0.0).fx) / (2.0 * h);
        assert!((num - kxk).abs() < 1e-4 * kxk, "{num} {kxk}");
    }
    // cornering stiffness at FNOMIN: 15-20 Fz per rad
    let k = t.steady(4000.0, 0.0, 0.0, 0.0, 0.0).kya.abs() / 4000.0;
    assert!((15.0..=20.0).contains(&k), "{k}");
    // peak maximum of Kya at Fz = PKY2·Fz0
    let k1 = t.steady(6400.0, 0.0, 0.0, 0.0, 0.0).kya.abs();
    assert!(k1 > t.steady(6000.0, 0.0, 0.0, 0.0, 0.0).kya.abs());
    assert!(k1 > t.steady(6800.0, 0.0, 0.0, 0.0, 0.0).kya.abs());
}

#[test]
fn combined_slip_reduces_forces() {
    let t = ours();
    let fz = 4000.0;
    let fx_pure = t.steady(fz, 0.08, 0.0, 0.0, 0.0).fx;
    let fy_pure = t.steady(fz, 0.0, 0.08, 0.0, 0.0).fy;
    let c = t.steady(fz, 0.08, 0.08, 0.0, 0.0);
    assert!(c.fx < fx_pure && c.fx > 0.0);
    assert!(c.fy.abs() < fy_pure.abs());
    for i in 0..30 {
        for j in 0..30 {
            let o = t.steady(
                fz,
                -0.5 + i as f64 / 29.0,
                -0.4 + 0.8 * j as f64 / 29.0,
                0.0,
                0.0,
            );
            assert!(o.fx.hypot(o.fy) < 1.15 * 1.1 * fz);
        }
    }
}

#[test]
fn scaling_and_pressure_act() {
    let t = fixture("mf61_full");
    let p0 = t.clone().with_pressure(2.2e5);
    let p1 = t.clone().with_pressure(2.6e5);
    let a = p0.steady(4500.0, 0.0, 0.05, 0.0, 0.0);
    let b = p1.steady(4500.0, 0.0, 0.05, 0.0, 0.0);
    assert!((a.kya - b.kya).abs() > 1.0);
    // vertical stiffness with PFZ1 = 0.6: +0.6·dpi
    let r = 0.02;
    let k0 = p0.vertical_stiffness_at(r);
    let k1 = p1.vertical_stiffness_at(r);
    assert!((k1 / k0 - (1.0 + 0.6 * (2.6e5 - 2.2e5) / 2.2e5)).abs() < 1e-12);
}

#[test]
fn vertical_model() {
    let t = ours();
    // stiffness at FNOMIN is VERTICAL_STIFFNESS
    let rho = t.static_deflection(4000.0);
    assert!((t.vertical_stiffness_at(rho) - 2.2e5).abs() < 1e-6);
    // inverse of the forward model, monotone
    let mut last = 0.0;
    for i in 1..100 {
        let fz = i as f64 * 100.0;
        let r = t.static_deflection(fz);
        assert!(r > last);
        last = r;
        assert!((t.vertical_spring_force(r, 0.0, 0.0) - fz).abs() < 1e-6);
        // numerical derivative = analytic stiffness
        let h = 1e-7;
        let num = (t.vertical_spring_force(r + h, 0.0, 0.0)
            - t.vertical_spring_force(r - h, 0.0, 0.0))
            / (2.0 * h);
        assert!((num - t.vertical_stiffness_at(r)).abs() < 1e-3 * num);
    }
    // bottoming: below RIM_RADIUS + BOTTOM_OFFST the stiffness jumps by BOTTOM_STIFF
    let rb = t.unloaded_radius() - (t.rim_radius() + 0.01);
    let k_before = t.vertical_stiffness_at(rb - 1e-4);
    let k_after = t.vertical_stiffness_at(rb + 1e-4);
    assert!((k_after - k_before - 2.0e6).abs() < 500.0); // + the Q_FZ2 slope over 0.2 mm
                                                         // effective rolling radius between loaded and unloaded radius
    let re = t.effective_rolling_radius(rho, 0.0);
    assert!(re < t.unloaded_radius() && re > t.loaded_radius(rho));
    // damping adds, but never pulls
    assert!(t.vertical_force(rho, 0.1, 0.0, 0.0) > t.vertical_force(rho, 0.0, 0.0, 0.0));
    assert_eq!(t.vertical_force(rho, -1e3, 0.0, 0.0), 0.0);
}

#[test]
fn deflection_with_camber_uses_the_wheel_plane() {
    use nalgebra::Vector3;
    let t = ours();
    let g: f64 = 0.05;
    let h = 0.30;
    let kin = WheelKinematics {
        centre: Vector3::new(0.0, 0.0, h),
        velocity: Vector3::zeros(),
        spin_axis: Vector3::new(0.0, -g.cos(), g.sin()),
        angular_velocity: Vector3::zeros(),
        road_height: 0.0,
        road_height_rate: 0.0,
        road_slope: 0.0,
    };
    let o = t.contact(&ContactState::default(), &kin);
    assert!((o.deflection - (t.unloaded_radius() - h / g.cos())).abs() < 1e-12);
    // contact point on the road
    assert!(o.contact_point.z.abs() < 1e-12);
}

#[test]
fn model_is_send_sync_clone_and_road_closures_work() {
    fn check<T: Send + Sync + Clone + 'static>() {}
    check::<TyreModel>();
    check::<ContactState>();
    use nalgebra::Vector3;
    let t = ours();
    // a road bump given as a closure: 5 mm at the wheel, rising at 0.1 m/s
    let bump = |_x: f64, _y: f64, _t: f64| (0.005, 0.1);
    let c = Vector3::new(0.0, 0.0, t.unloaded_radius() - t.static_deflection(3000.0));
    let kin = WheelKinematics::on_road(
        c,
        Vector3::zeros(),
        -Vector3::y(),
        Vector3::zeros(),
        &bump,
        0.0,
    );
    let o = t.contact(&ContactState::default(), &kin);
    let rho = t.static_deflection(3000.0) + 0.005;
    assert!((o.deflection - rho).abs() < 1e-12);
    assert!(
        (o.fz - (t.vertical_spring_force(rho, 0.0, 0.0) + 0.1 * t.vertical_damping())).abs() < 1e-9
    );
    let flat = WheelKinematics::on_road(
        c,
        Vector3::zeros(),
        -Vector3::y(),
        Vector3::zeros(),
        &FlatRoad,
        0.0,
    );
    assert!((t.contact(&ContactState::default(), &flat).fz - 3000.0).abs() < 1e-6);
}
