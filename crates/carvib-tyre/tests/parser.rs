//! Property files in the styles of several tools, and the error messages.
use carvib_tyre::*;

fn data(n: &str) -> String {
    format!("{}/tests/data/{n}", env!("CARGO_MANIFEST_DIR"))
}

fn has(w: &[Warning], kind: WarningKind, needle: &str) -> bool {
    w.iter()
        .any(|x| x.kind == kind && x.message.contains(needle))
}

#[test]
fn mf61_tabs_table_aliases() {
    let (t, w) = TyreModel::from_tir_file(data("mf61_full.tir")).unwrap();
    assert_eq!(t.version(), MfVersion::Mf61);
    let c = t.coeffs();
    assert_eq!(c.QFZ2, 10.0); // written Q_FZ2
    assert_eq!(c.QRE0, 0.999); // written Q_RE0
    assert_eq!(c.INFLPRES, 2.4e5); // 2.4e+05
    assert_eq!(c.NOMPRES, 2.2e5); // 2.2E5
    assert_eq!(t.pressure(), 2.4e5);
    let shape = &t.tir().tables["SHAPE"];
    assert_eq!(shape.columns, ["radial", "width"]);
    assert_eq!(
        shape.rows,
        vec![vec![1.0, 0.0], vec![1.0, 0.4], vec![0.95, 0.5]]
    );
    assert_eq!(
        t.structural_source(),
        (StructuralSource::Stiffness, StructuralSource::Stiffness)
    );
    // every MF 6.1 coefficient is in the file, only the relaxation-length keys are not needed
    assert!(
        t.defaulted_keys().iter().all(|k| !k.contains("PCX1")),
        "{:?}",
        t.defaulted_keys()
    );
    assert!(!has(&w, WarningKind::UnknownKey, "USE_MODE"));
}

#[test]
fn pac2002_adams_style() {
    let (t, w) = TyreModel::from_tir_file(data("pac2002.tir")).unwrap();
    assert_eq!(t.version(), MfVersion::Pac2002);
    assert_eq!(t.coeffs().PHY3, 0.02863);
    assert_eq!(t.coeffs().PEX4, -3.229e-05);
    assert_eq!(t.tir().text("MDI_HEADER", "FILE_TYPE").unwrap(), "tir"); // ="tir"
                                                                         // no [STRUCTURAL]: stiffness derived from the relaxation lengths, and said so
    assert_eq!(
        t.structural_source(),
        (
            StructuralSource::RelaxationLength,
            StructuralSource::RelaxationLength
        )
    );
    assert!(has(
        &w,
        WarningKind::Derived,
        "longitudinal carcass stiffness"
    ));
    assert!(has(&w, WarningKind::Derived, "lateral carcass stiffness"));
    // kx = Kxk/sigma_kappa with sigma_kappa = Fz(PTX1 + PTX2 dfz)exp(-PTX3 dfz) R0/Fz0
    let s = t.sigma_kappa(4000.0);
    assert!((s - 0.3135 * t.coeffs().PTX1).abs() < 1e-12);
    let kxk = t.steady(4000.0, 0.0, 0.0, 0.0, 0.0).kxk;
    assert!((t.carcass_kx(4000.0) - kxk / s).abs() < 1e-6);
    // sigma_alpha = PTY1 sin(2 atan(Fz/(PTY2 Fz0))) R0
    let sa = t.coeffs().PTY1 * (2.0 * (1.0 / t.coeffs().PTY2).atan()).sin() * 0.3135;
    assert!((t.sigma_alpha(4000.0, 0.0) - sa).abs() < 1e-12);
    // ADAMS scaling factors this model does not use are kept and reported, not fatal
    assert!(has(&w, WarningKind::UnknownKey, "LGAX"));
    assert!(t.tir().get("SCALING_COEFFICIENTS", "LGAX").is_some());
    // no VERTICAL_DAMPING problem, no INERTIA: MASS not taken from [UNITS]
    assert_eq!(t.inertia().0, 0.0);
}

#[test]
fn mf52_crlf_lowercase_bang_comments() {
    let text = std::fs::read_to_string(data("mf52_crlf.tir")).unwrap();
    assert!(text.contains("\r\n"));
    let (t, w) = TyreModel::from_tir_str(&text, "mf52_crlf.tir").unwrap();
    assert_eq!(t.version(), MfVersion::Mf52);
    assert_eq!(t.unloaded_radius(), 0.31);
    assert_eq!(t.nominal_load(), 4000.0);
    assert_eq!(t.nominal_vertical_stiffness(), 1.9e5);
    assert!(has(&w, WarningKind::UnknownKey, "CUSTOM_THING"));
    assert_eq!(
        t.tir().get("MY_OWN_SECTION", "custom_thing").unwrap().value,
        TirValue::Number(42.0)
    );
    // the missing coefficients are listed with their defaults
    let d = t.defaulted_keys();
    assert!(
        d.iter().any(|k| k == "[SCALING_COEFFICIENTS] LMUX = 1"),
        "{d:?}"
    );
    assert!(d
        .iter()
        .any(|k| k == "[LONGITUDINAL_COEFFICIENTS] PDX2 = 0"));
    // MF 6-only keys are not reported as missing from an MF 5.2 file
    assert!(!d
        .iter()
        .any(|k| k.contains("PKY4") || k.contains("NOMPRES")));
    assert!(has(&w, WarningKind::Note, "VERTICAL_DAMPING"));
    // MF 5.2: camber shifts Fy through PHY3 (sign: Kya<0, so Fy(γ) ≈ Kya·PHY3·γ)
    let f = t.steady(4000.0, 0.0, 0.0, 0.05, 0.0).fy;
    let kya = t.steady(4000.0, 0.0, 0.0, 0.0, 0.0).kya;
    assert!(
        (f - kya * 0.02 * 0.05).abs() < 0.02 * f.abs(),
        "{f} {}",
        kya * 0.001
    );
}

#[test]
fn errors_name_file_line_and_expectation() {
    let base = std::fs::read_to_string(data("mf61_full.tir")).unwrap();
    // a non-number for a numeric key
    let bad = base.replace("PCX1 = 1.6", "PCX1 = one.six");
    let line = bad.lines().position(|l| l.starts_with("PCX1")).unwrap() + 1;
    let e = TyreModel::from_tir_str(&bad, "bad.tir")
        .unwrap_err()
        .to_string();
    assert!(e.starts_with(&format!("bad.tir:{line}:")), "{e}");
    assert!(
        e.contains("expected a number for [LONGITUDINAL_COEFFICIENTS] PCX1"),
        "{e}"
    );
    // a syntax error
    let bad = base.replace("PDX2 = -0.09", "PDX2 -0.09");
    let line = bad.lines().position(|l| l.starts_with("PDX2")).unwrap() + 1;
    let e = TyreModel::from_tir_str(&bad, "bad.tir")
        .unwrap_err()
        .to_string();
    assert!(
        e.starts_with(&format!("bad.tir:{line}:")) && e.contains("expected `KEY = value`"),
        "{e}"
    );
    // two values
    let bad = base.replace("PDX2 = -0.09", "PDX2 = -0.09 0.1");
    let e = TyreModel::from_tir_str(&bad, "bad.tir")
        .unwrap_err()
        .to_string();
    assert!(e.contains("expected one value"), "{e}");
    // unterminated string
    let bad = base.replace("TYRESIDE = 'LEFT'", "TYRESIDE = 'LEFT");
    let e = TyreModel::from_tir_str(&bad, "bad.tir")
        .unwrap_err()
        .to_string();
    assert!(e.contains("closing '"), "{e}");
    // required keys
    let bad = base.replace("UNLOADED_RADIUS = 0.313", "");
    let e = TyreModel::from_tir_str(&bad, "bad.tir")
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("bad.tir") && e.contains("UNLOADED_RADIUS"),
        "{e}"
    );
    let bad = base.replace("FNOMIN = 4500", "");
    let e = TyreModel::from_tir_str(&bad, "bad.tir")
        .unwrap_err()
        .to_string();
    assert!(e.contains("FNOMIN"), "{e}");
    // unsupported FITTYP
    let bad = base.replace("FITTYP = 61", "FITTYP = 3");
    let e = TyreModel::from_tir_str(&bad, "bad.tir")
        .unwrap_err()
        .to_string();
    assert!(e.contains("FITTYP") && e.starts_with("bad.tir:"), "{e}");
    // non-SI units
    let bad = base.replace("LENGTH\t= 'meter'", "LENGTH\t= 'mm'");
    let e = TyreModel::from_tir_str(&bad, "bad.tir")
        .unwrap_err()
        .to_string();
    assert!(e.contains("LENGTH"), "{e}");
    // a file that does not exist
    let e = TyreModel::from_tir_file("/nonexistent/x.tir")
        .unwrap_err()
        .to_string();
    assert!(e.contains("/nonexistent/x.tir"), "{e}");
}

#[test]
fn keys_are_looked_up_by_section() {
    let base = std::fs::read_to_string(data("mf61_full.tir")).unwrap();
    // FNOMIN moved to [MODEL]: used, with a note naming both sections
    let moved = base
        .replace("FNOMIN = 4500\n", "")
        .replace("[MODEL]\n", "[MODEL]\nFNOMIN = 4500\n");
    let (t, w) = TyreModel::from_tir_str(&moved, "moved.tir").unwrap();
    assert_eq!(t.nominal_load(), 4500.0);
    assert!(has(
        &w,
        WarningKind::Note,
        "FNOMIN expected in [VERTICAL], found in [MODEL]"
    ));
    // same key in two sections: the right section wins
    let two = base.replace("[MODEL]\n", "[MODEL]\nMASS = 99\n");
    let (t, _) = TyreModel::from_tir_str(&two, "two.tir").unwrap();
    assert_eq!(t.inertia().0, 9.3);
    // duplicate key: later wins, noted
    let dup = base.replace("PCX1 = 1.6\n", "PCX1 = 1.6\nPCX1 = 1.7\n");
    let (t, w) = TyreModel::from_tir_str(&dup, "dup.tir").unwrap();
    assert_eq!(t.coeffs().PCX1, 1.7);
    assert!(has(&w, WarningKind::Note, "PCX1 given again"));
}

#[test]
fn minimal_file_defaults_and_derived_structure() {
    let text = "[MODEL]\nFITTYP = 61\n[DIMENSION]\nUNLOADED_RADIUS = 0.3\n[VERTICAL]\nFNOMIN = 4000\nVERTICAL_STIFFNESS = 2e5\n[LATERAL_COEFFICIENTS]\nPCY1 = 1.3\nPDY1 = 1\nPKY1 = -15\nPKY2 = 1.5\n";
    let (t, w) = TyreModel::from_tir_str(text, "min.tir").unwrap();
    assert!(has(&w, WarningKind::Derived, "relaxation length assumed"));
    assert_eq!(t.structural_source().1, StructuralSource::Assumed);
    // no longitudinal data at all: Fx is zero, no NaN anywhere
    let o = t.steady(4000.0, 0.1, 0.05, 0.02, 10.0);
    for x in [o.fx, o.fy, o.mz, o.mx, o.my] {
        assert!(x.is_finite());
    }
    assert_eq!(o.fx, 0.0);
    assert!(t
        .defaulted_keys()
        .iter()
        .any(|k| k == "[SCALING_COEFFICIENTS] LFZO = 1"));
    assert!(t
        .defaulted_keys()
        .iter()
        .any(|k| k == "[LATERAL_COEFFICIENTS] PKY4 = 2"));
    let lin = t.standstill_stiffness(4000.0);
    assert!(lin.kx.is_finite() && lin.ky > 0.0);
}

#[test]
fn fittyp_6_is_decided_by_the_coefficients() {
    let mf61 = std::fs::read_to_string(data("mf61_full.tir"))
        .unwrap()
        .replace("FITTYP = 61", "FITTYP = 6");
    let (t, _) = TyreModel::from_tir_str(&mf61, "a.tir").unwrap();
    assert_eq!(t.version(), MfVersion::Mf61);
    let mf52 = std::fs::read_to_string(data("mf52_crlf.tir"))
        .unwrap()
        .replace("fittyp = 5 ", "fittyp = 6 ");
    let (t, w) = TyreModel::from_tir_str(&mf52, "b.tir").unwrap();
    assert_eq!(t.version(), MfVersion::Mf52);
    assert!(has(&w, WarningKind::Note, "MF 5.2 equations used"));
}
