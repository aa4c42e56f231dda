//! The file's own validity ranges and `TyreModel::check_operating_point`.
use carvib_tyre::*;

const SHIPPED: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/../../scenes/tyres/205_55R16.tir"
);

fn ours() -> TyreModel {
    TyreModel::from_tir_file(SHIPPED).unwrap().0
}

fn line_of(text: &str, key: &str) -> usize {
    text.lines().position(|l| l.starts_with(key)).unwrap() + 1
}

fn op(fz: f64, kappa: f64, alpha: f64, gamma: f64) -> OperatingPoint {
    OperatingPoint {
        fz,
        kappa,
        alpha,
        gamma,
        pressure: None,
    }
}

#[test]
fn ranges_are_read_with_their_lines() {
    let text = std::fs::read_to_string(SHIPPED).unwrap();
    let t = ours();
    let r = t.validity_ranges();
    let l = |k| line_of(&text, k);
    assert_eq!(
        r.fz.min,
        Some(Limit {
            value: 100.0,
            key: "FZMIN",
            line: l("FZMIN")
        })
    );
    assert_eq!(r.fz.max.unwrap().value, 10000.0);
    assert_eq!(r.fz.max.unwrap().line, l("FZMAX"));
    assert_eq!(
        (r.kappa.min.unwrap().value, r.kappa.max.unwrap().value),
        (-1.0, 1.0)
    );
    assert_eq!(
        (r.alpha.min.unwrap().value, r.alpha.max.unwrap().value),
        (-0.5, 0.5)
    );
    assert_eq!(
        (r.gamma.min.unwrap().value, r.gamma.max.unwrap().value),
        (-0.1, 0.1)
    );
    assert_eq!(r.pressure, ValidityRange::default());
}

#[test]
fn inside_the_ranges_nothing_is_reported() {
    let t = ours();
    assert!(t
        .check_operating_point(&op(4000.0, 0.1, -0.2, 0.05))
        .is_empty());
    assert!(t
        .check_operating_point(&op(100.0, -1.0, 0.5, -0.1))
        .is_empty()); // bounds
}

#[test]
fn outside_the_ranges_each_input_is_reported() {
    let text = std::fs::read_to_string(SHIPPED).unwrap();
    let t = ours();
    let v = t.check_operating_point(&op(1e6, -2.0, 0.6, 0.0));
    assert_eq!(v.len(), 3, "{v:?}");
    assert_eq!(v[0].quantity, Quantity::Fz);
    assert!(
        matches!(v[0].kind, ViolationKind::AboveMax(l) if l.key == "FZMAX" && l.value == 10000.0)
    );
    assert_eq!(
        v[0].to_string(),
        format!(
            "Fz = 1000000 N is above FZMAX = 10000 N ([VERTICAL_FORCE_RANGE], {SHIPPED}:{}): outside the range of the file's data",
            line_of(&text, "FZMAX")
        )
    );
    assert_eq!(v[1].quantity, Quantity::Kappa);
    assert!(matches!(v[1].kind, ViolationKind::BelowMin(l) if l.key == "KPUMIN"));
    assert!(v[1]
        .to_string()
        .starts_with("kappa = -2 is below KPUMIN = -1 ([LONG_SLIP_RANGE], "));
    assert_eq!(v[2].quantity, Quantity::Alpha);
    assert!(v[2].to_string().contains("above ALPMAX = 0.5 rad"));
    let v = t.check_operating_point(&op(50.0, 0.0, 0.0, -0.2));
    assert_eq!(v.len(), 2);
    assert!(matches!(v[0].kind, ViolationKind::BelowMin(l) if l.key == "FZMIN"));
    assert!(matches!(v[1].kind, ViolationKind::BelowMin(l) if l.key == "CAMMIN"));
}

#[test]
fn non_finite_inputs_are_always_reported() {
    let t = ours();
    let v = t.check_operating_point(&op(f64::NAN, f64::INFINITY, 0.0, f64::NEG_INFINITY));
    assert_eq!(v.len(), 3);
    assert!(v.iter().all(|x| x.is_not_finite()));
    assert_eq!(v[0].to_string(), "Fz = NaN N is not a finite number");
    // also without any range in the file
    let (t, _) = TyreModel::from_tir_file(format!(
        "{}/tests/data/mf61_full.tir",
        env!("CARGO_MANIFEST_DIR")
    ))
    .unwrap();
    let v = t.check_operating_point(&OperatingPoint {
        alpha: f64::NAN,
        pressure: Some(f64::INFINITY),
        ..op(4000.0, 0.0, 0.0, 0.0)
    });
    assert_eq!(
        v.iter().map(|x| x.quantity).collect::<Vec<_>>(),
        [Quantity::Alpha, Quantity::Pressure]
    );
}

#[test]
fn pressure_range_mf6() {
    let base = std::fs::read_to_string(format!(
        "{}/tests/data/mf61_full.tir",
        env!("CARGO_MANIFEST_DIR")
    ))
    .unwrap();
    let text = base.replace(
        "[INERTIA]\n",
        "[INFLATION_PRESSURE_RANGE]\nPRESMIN = 2.5e5\nPRESMAX = 3.0e5\n[INERTIA]\n",
    );
    let (t, _) = TyreModel::from_tir_str(&text, "p.tir").unwrap();
    // the file's own INFLPRES (2.4e5) is below its PRESMIN
    let v = t.check_operating_point(&op(4000.0, 0.0, 0.0, 0.0));
    assert_eq!(v.len(), 1);
    assert!(v[0].to_string().starts_with(&format!(
        "pressure = 240000 Pa is below PRESMIN = 250000 Pa ([INFLATION_PRESSURE_RANGE], p.tir:{})",
        line_of(&text, "PRESMIN")
    )));
    let inside = OperatingPoint {
        pressure: Some(2.6e5),
        ..op(4000.0, 0.0, 0.0, 0.0)
    };
    assert!(t.check_operating_point(&inside).is_empty());
    assert!(t
        .clone()
        .with_pressure(2.6e5)
        .check_operating_point(&op(4000.0, 0.0, 0.0, 0.0))
        .is_empty());
    // a range upside down: noted and not checked
    let text = base.replace(
        "[INERTIA]\n",
        "[INFLATION_PRESSURE_RANGE]\nPRESMIN = 3e5\nPRESMAX = 2e5\n[INERTIA]\n",
    );
    let (t, w) = TyreModel::from_tir_str(&text, "p.tir").unwrap();
    assert!(w.iter().any(|x| x.kind == WarningKind::Note
        && x.message
            .contains("PRESMIN = 300000 is above PRESMAX = 200000")));
    assert!(t
        .check_operating_point(&op(4000.0, 0.0, 0.0, 0.0))
        .is_empty());
    // a range bound that is not a number: error at its line
    let text = base.replace(
        "[INERTIA]\n",
        "[VERTICAL_FORCE_RANGE]\nFZMAX = lots\n[INERTIA]\n",
    );
    let e = TyreModel::from_tir_str(&text, "p.tir")
        .unwrap_err()
        .to_string();
    assert_eq!(
        e,
        format!(
            "p.tir:{}: expected a number for FZMAX, found `lots`",
            line_of(&text, "FZMAX")
        )
    );
}

#[test]
fn loads_beyond_the_tyre_keep_a_non_negative_loaded_radius() {
    let t = ours();
    for fz in [1e5, 1e6, 1e9] {
        let rho = t.static_deflection(fz);
        assert!(rho <= t.unloaded_radius() && rho > 0.0, "{fz}: {rho}");
        assert!(t.loaded_radius(rho) >= 0.0);
    }
    // within the tyre's capacity the inverse is exact as before
    let rho = t.static_deflection(4000.0);
    assert!((t.vertical_spring_force(rho, 0.0, 0.0) - 4000.0).abs() < 1e-6);
}
