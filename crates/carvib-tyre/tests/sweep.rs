//! The characteristic curves (`carvib tyre --plot`): their slopes at zero slip against
//! the Magic Formula's own slip stiffnesses (Kxκ = BxCxDx, Kyα = ByCyDy, computed from the
//! coefficients, not from the curve).
use carvib_tyre::*;

fn data(n: &str) -> String {
    format!("{}/tests/data/{n}", env!("CARGO_MANIFEST_DIR"))
}

#[test]
fn slopes_at_zero_slip_are_the_slip_stiffnesses() {
    let (t, _) = TyreModel::from_tir_file(data("mf61_full.tir")).unwrap();
    let [fx, fy, mz] = t.characteristic_curves();
    assert_eq!(
        [fx.stem, fy.stem, mz.stem],
        CURVE_STEMS,
        "stems in the documented order"
    );
    let f0 = t.nominal_load();
    let v = t.coeffs().LONGVL;
    for (k, fam) in [&fx, &fy, &mz].into_iter().enumerate() {
        assert_eq!(fam.curves.len(), 4);
        for (c, mult) in fam.curves.iter().zip([0.5, 1.0, 1.5, 2.0]) {
            assert_eq!(c.0, format!("Fz = {:.0} N", mult * f0));
            assert_eq!(c.1.len(), 201);
        }
        let xs = (fam.curves[0].1[0].0, fam.curves[0].1[200].0);
        let expect = if k == 0 { (-0.5, 0.5) } else { (-15.0, 15.0) };
        assert!((xs.0 - expect.0).abs() < 1e-12 && (xs.1 - expect.1).abs() < 1e-12);
    }
    for (i, mult) in [0.5, 1.0, 1.5, 2.0].into_iter().enumerate() {
        let fz = mult * f0;
        let at0 = t.steady(fz, 0.0, 0.0, 0.0, v);
        // central differences over the points either side of zero slip (index 100)
        let slope =
            |c: &[(f64, f64)], per_x: f64| (c[101].1 - c[99].1) / ((c[101].0 - c[99].0) * per_x);
        let kxk = slope(&fx.curves[i].1, 1.0);
        let kya = slope(&fy.curves[i].1, 1f64.to_radians());
        assert!(
            (kxk / at0.kxk - 1.0).abs() < 0.02,
            "Fz {fz}: dFx/dκ {kxk} against Kxκ {}",
            at0.kxk
        );
        // Kya's sign convention: Fy = -Kya·α or +Kya·α depending on the file; compare sizes
        assert!(
            (kya.abs() / at0.kya.abs() - 1.0).abs() < 0.02,
            "Fz {fz}: dFy/dα {kya} against Kyα {}",
            at0.kya
        );
    }
}
