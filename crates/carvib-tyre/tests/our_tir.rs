//! The project's own property file scenes/tyres/205_55R16.tir.
use carvib_tyre::*;

fn tyre() -> TyreModel {
    let p = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../scenes/tyres/205_55R16.tir"
    );
    let (t, w) = TyreModel::from_tir_file(p).expect("our .tir loads");
    for x in &w {
        eprintln!("{x}");
    }
    assert!(
        !w.iter()
            .any(|x| matches!(x.kind, WarningKind::UnknownKey | WarningKind::Defaulted)),
        "our file sets every key it uses and no unknown ones"
    );
    t
}

#[test]
fn key_data() {
    let t = tyre();
    assert_eq!(t.version(), MfVersion::Mf61);
    assert!((t.unloaded_radius() - 0.3165).abs() < 1e-12);
    let o = t.steady(4000.0, 0.0, 0.0, 0.0, 0.0);
    eprintln!("{o:#?}");
    // cornering stiffness 15-20 Fz/rad, mu ~ 1.0-1.1
    assert!((15.0..20.0).contains(&(o.kya.abs() / 4000.0)), "{}", o.kya);
    assert!((1.0..=1.1).contains(&o.mux) && (1.0..=1.1).contains(&o.muy));
    let rho = t.static_deflection(4000.0);
    let k = t.vertical_stiffness_at(rho);
    eprintln!(
        "rho {rho} k {k} Re {}",
        t.effective_rolling_radius(rho, 0.0)
    );
    assert!((k - 2.2e5).abs() < 1.0, "{k}");
    let lin = t.standstill_stiffness(4000.0);
    eprintln!(
        "{lin:?} sigma_k {} sigma_a {}",
        t.sigma_kappa(4000.0),
        t.sigma_alpha(4000.0, 0.0)
    );
    assert!((lin.kx - 3.5e5).abs() < 1e-6 && (lin.ky - 1.7e5).abs() < 1e-6);
    // Peak lateral force and its slip angle
    let mut best = (0.0, 0.0);
    for i in 0..400 {
        let a = i as f64 * 0.001;
        let f = t.steady(4000.0, 0.0, a, 0.0, 20.0).fy.abs();
        if f > best.1 {
            best = (a, f);
        }
    }
    eprintln!("Fy peak {:.1} at {:.2} deg", best.1, best.0.to_degrees());
    let mut bestx = (0.0, 0.0);
    for i in 0..500 {
        let kk = i as f64 * 0.001;
        let f = t.steady(4000.0, kk, 0.0, 0.0, 20.0).fx;
        if f > bestx.1 {
            bestx = (kk, f);
        }
    }
    eprintln!("Fx peak {:.1} at kappa {:.3}", bestx.1, bestx.0);
    for a in [1.0f64, 2.0, 4.0, 6.0, 8.0, 10.0, 12.0] {
        let o = t.steady(4000.0, 0.0, a.to_radians(), 0.0, 20.0);
        eprintln!(
            "alpha {a}: Fy {:.1} Mz {:.2} trail {:.4}",
            o.fy, o.mz, o.trail
        );
    }
}
