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
    assert!(has(&w, WarningKind::NotEvaluated, "LGAX"));
    assert!(!has(&w, WarningKind::UnknownKey, "LGAX"));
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
    // Only lateral data: before, Fx was silently zero (mu_x = 0). Now the missing required
    // coefficients and sections are listed by name.
    let text = "[MODEL]\nFITTYP = 61\n[DIMENSION]\nUNLOADED_RADIUS = 0.3\n[VERTICAL]\nFNOMIN = 4000\nVERTICAL_STIFFNESS = 2e5\n[LATERAL_COEFFICIENTS]\nPCY1 = 1.3\nPDY1 = 1\nPKY1 = -15\nPKY2 = 1.5\n";
    let e = TyreModel::from_tir_str(text, "min.tir").unwrap_err();
    let TyreError::Missing(m) = &e else {
        panic!("{e}")
    };
    assert_eq!(
        m.key_names(),
        [
            "[LONGITUDINAL_COEFFICIENTS] PCX1",
            "[LONGITUDINAL_COEFFICIENTS] PDX1",
            "[LONGITUDINAL_COEFFICIENTS] PKX1",
            "[ALIGNING_COEFFICIENTS] QBZ1",
            "[ALIGNING_COEFFICIENTS] QCZ1",
            "[ALIGNING_COEFFICIENTS] QDZ1"
        ]
    );
    assert_eq!(
        m.sections,
        ["LONGITUDINAL_COEFFICIENTS", "ALIGNING_COEFFICIENTS"]
    );
    let msg = e.to_string();
    assert!(
        msg.starts_with("min.tir: incomplete MF 6.1 property file (FITTYP = 61): expected [LONGITUDINAL_COEFFICIENTS] PCX1, PDX1, PKX1; [ALIGNING_COEFFICIENTS] QBZ1, QCZ1, QDZ1, not found"),
        "{msg}"
    );
    assert!(msg.contains("ends at line 12"), "{msg}");

    // The required coefficients only: loads, the rest is defaulted and listed.
    let text = format!(
        "{text}[LONGITUDINAL_COEFFICIENTS]\nPCX1 = 1.6\nPDX1 = 1.1\nPKX1 = 20\n[ALIGNING_COEFFICIENTS]\nQBZ1 = 10\nQCZ1 = 1.1\nQDZ1 = 0.1\n"
    );
    let (t, w) = TyreModel::from_tir_str(&text, "min.tir").unwrap();
    assert!(has(&w, WarningKind::Derived, "relaxation length assumed"));
    assert_eq!(t.structural_source().1, StructuralSource::Assumed);
    let o = t.steady(4000.0, 0.1, 0.05, 0.02, 10.0);
    for x in [o.fx, o.fy, o.mz, o.mx, o.my] {
        assert!(x.is_finite());
    }
    assert!(o.fx > 0.0 && o.mux > 1.0);
    assert!(t
        .defaulted_keys()
        .iter()
        .any(|k| k == "[SCALING_COEFFICIENTS] LFZO = 1"));
    assert!(t
        .defaulted_keys()
        .iter()
        .any(|k| k == "[LATERAL_COEFFICIENTS] PKY4 = 2"));
    // every defaulted key is also a warning naming the file
    for d in t.defaulted_keys() {
        assert!(
            has(&w, WarningKind::Defaulted, &format!("min.tir: {d}")),
            "{d}"
        );
    }
    assert!(has(&w, WarningKind::Note, "no [UNITS] section"));
    let lin = t.standstill_stiffness(4000.0);
    assert!(lin.kx > 0.0 && lin.ky > 0.0 && lin.kz > 0.0);
}

#[test]
fn degenerate_coefficients_are_errors() {
    let base = std::fs::read_to_string(data("mf61_full.tir")).unwrap();
    // zero friction, zero slip stiffness, zero shape factor: named with their line
    for (from, to, needle) in [
        ("PDX1 = 1.15", "PDX1 = 0", "peak friction mu_x"),
        ("PKX1 = 22.0", "PKX1 = 0", "slip stiffness"),
        ("PKY2 = 1.7", "PKY2 = 0", "cornering stiffness"),
        ("PCY1 = 1.35", "PCY1 = 0", "shape factor Cy"),
    ] {
        assert!(base.contains(from), "{from}");
        let bad = base.replace(from, to);
        let e = TyreModel::from_tir_str(&bad, "deg.tir")
            .unwrap_err()
            .to_string();
        let key = to.split_whitespace().next().unwrap();
        let line = bad.lines().position(|l| l.starts_with(to)).unwrap() + 1;
        assert!(
            e.starts_with(&format!("deg.tir:{line}: expected a non-zero ["))
                && e.contains(&format!("] {key} ("))
                && e.contains(needle)
                && e.ends_with("found 0"),
            "{e}"
        );
    }
    // a scaling factor that cancels the friction: the computed values are checked too
    let bad = base.replace("LMUX = 0.95", "LMUX = 0");
    let e = TyreModel::from_tir_str(&bad, "deg.tir")
        .unwrap_err()
        .to_string();
    assert!(
        e.starts_with("deg.tir: expected a non-zero peak friction mu_x at FNOMIN, found 0")
            && e.contains("LMUX = 0"),
        "{e}"
    );
    // no structural data and a slip stiffness scaled to zero: the carcass stiffness would
    // be 0 (0/0 in the statics): refused
    let bad = base
        .replace("LONGITUDINAL_STIFFNESS = 3.2e5", "")
        .replace("LKX = 1.03", "LKX = 0");
    let e = TyreModel::from_tir_str(&bad, "deg.tir")
        .unwrap_err()
        .to_string();
    assert!(e.contains("longitudinal slip stiffness"), "{e}");
    // a non-positive value with its line
    let bad = base.replace("FNOMIN = 4500", "FNOMIN = -4500");
    let line = bad.lines().position(|l| l.starts_with("FNOMIN")).unwrap() + 1;
    let e = TyreModel::from_tir_str(&bad, "neg.tir")
        .unwrap_err()
        .to_string();
    assert!(
        e.starts_with(&format!("neg.tir:{line}: expected [VERTICAL] FNOMIN > 0")),
        "{e}"
    );
}

#[test]
fn fittyp_follows_the_mf_tyre_convention() {
    let mf61 = std::fs::read_to_string(data("mf61_full.tir")).unwrap();
    let with = |x: &str| mf61.replace("FITTYP = 61", &format!("FITTYP = {x}"));
    for (x, v) in [
        ("61", MfVersion::Mf61),
        ("62", MfVersion::Mf62),
        ("6", MfVersion::Mf52),
        ("21", MfVersion::Mf52),
        ("5", MfVersion::Mf52),
    ] {
        let (t, w) = TyreModel::from_tir_str(&with(x), "a.tir").unwrap();
        assert_eq!(t.version(), v, "FITTYP {x}");
        // the MF 6.x coefficients of this file are not silently dropped under FITTYP 6
        assert_eq!(
            has(&w, WarningKind::Note, "not used by the MF 5.2 equations"),
            v == MfVersion::Mf52,
            "FITTYP {x}"
        );
    }
    let (_, w) = TyreModel::from_tir_str(&with("6"), "a.tir").unwrap();
    assert!(has(&w, WarningKind::Note, "PKY6 (line "), "{w:?}");
    // MF 6.2 is evaluated with the MF 6.1 equations: identical forces
    let (t61, _) = TyreModel::from_tir_str(&with("61"), "a.tir").unwrap();
    let (t62, _) = TyreModel::from_tir_str(&with("62"), "a.tir").unwrap();
    assert_eq!(
        t61.steady(4000.0, 0.05, 0.05, 0.02, 10.0),
        t62.steady(4000.0, 0.05, 0.05, 0.02, 10.0)
    );
    // unknown values are errors at the FITTYP line
    let line = mf61.lines().position(|l| l.starts_with("FITTYP")).unwrap() + 1;
    for x in ["60", "3", "7"] {
        let e = TyreModel::from_tir_str(&with(x), "a.tir")
            .unwrap_err()
            .to_string();
        assert!(
            e.starts_with(&format!("a.tir:{line}: expected [MODEL] FITTYP = 6 or 21 (MF 5.2), 61 (MF 6.1) or 62 (MF 6.2), found {x}")),
            "{e}"
        );
    }
    // no FITTYP: the equations are unknown
    let e = TyreModel::from_tir_str(&mf61.replace("FITTYP = 61", ""), "a.tir")
        .unwrap_err()
        .to_string();
    assert!(e.contains("expected [MODEL] FITTYP, not found"), "{e}");
    // MF 5.2 file (FITTYP 5) with FITTYP 6: MF 5.2 as well
    let mf52 = std::fs::read_to_string(data("mf52_crlf.tir"))
        .unwrap()
        .replace("fittyp = 5 ", "fittyp = 6 ");
    let (t, _) = TyreModel::from_tir_str(&mf52, "b.tir").unwrap();
    assert_eq!(t.version(), MfVersion::Mf52);
}
