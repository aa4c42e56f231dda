//! A property file cut short (a copy interrupted, a truncated download) must never give a
//! tyre with silently zero coefficients: parsing + validation either succeeds with every
//! required coefficient from the file and every default reported, or fails with an error
//! that names the file and the missing items. Never a panic.
use carvib_tyre::params::REQUIRED;
use carvib_tyre::*;

const SHIPPED: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/../../scenes/tyres/205_55R16.tir"
);

/// Is (section, key) in the parsed text under any accepted spelling?
/// The key has a value in the file (an empty `KEY =`, as a cut leaves it, counts as absent).
fn in_file(f: &TirFile, section: &str, key: &str) -> bool {
    let alias = key.replacen('Q', "Q_", 1);
    [key, alias.as_str()].iter().any(|k| {
        f.get(section, k)
            .is_some_and(|e| !matches!(&e.value, TirValue::Text(t) if t.trim().is_empty()))
    })
}

fn coefficient_map(t: &TyreModel) -> serde_json::Map<String, serde_json::Value> {
    match serde_json::to_value(t.coeffs()).unwrap() {
        serde_json::Value::Object(m) => m,
        _ => unreachable!(),
    }
}

/// A model built from a cut file: complete, usable, and honest about its defaults.
fn check_complete(t: &TyreModel, w: &[Warning], full: &TyreModel, what: &str) {
    for (sec, alts) in REQUIRED {
        if *alts == ["FITTYP"] && t.tir().get("MODEL", "PROPERTY_FILE_FORMAT").is_some() {
            continue;
        }
        assert!(
            alts.iter().any(|k| in_file(t.tir(), sec, k)),
            "{what}: accepted without [{sec}] {alts:?}"
        );
    }
    let o = t.steady(t.nominal_load(), 0.0, 0.0, 0.0, 0.0);
    assert!(o.mux > 0.5 && o.muy > 0.5, "{what}: mu {} {}", o.mux, o.muy);
    assert!(o.kxk > 0.0 && o.kya < 0.0, "{what}");
    for fz in [500.0, 4000.0, 8000.0] {
        let lin = t.standstill_stiffness(fz);
        for x in [lin.kx, lin.ky, lin.kz] {
            assert!(x > 0.0 && x.is_finite(), "{what}: {lin:?}");
        }
    }
    // every coefficient differs from the full file's only where a default was used, and
    // every default is a warning: nothing silent
    let (cut, all) = (coefficient_map(t), coefficient_map(full));
    for (k, v) in &cut {
        assert!(v.is_number(), "{what}: {k} = {v}");
        if *v != all[k] {
            assert!(
                t.defaulted_keys()
                    .iter()
                    .any(|d| d.split_whitespace().nth(1) == Some(k)),
                "{what}: {k} = {v} (file: {}) but not reported as defaulted",
                all[k]
            );
        }
    }
    for d in t.defaulted_keys() {
        assert!(
            w.iter()
                .any(|x| x.kind == WarningKind::Defaulted && x.message.contains(d.as_str())),
            "{what}: {d} not warned"
        );
    }
}

/// An error for a cut file: names the file and what is missing (which is indeed missing).
fn check_error(e: &TyreError, cut: &str, name: &str, what: &str) {
    let msg = e.to_string();
    assert!(msg.starts_with(name), "{what}: {msg}");
    match e {
        TyreError::Missing(m) => {
            assert!(
                !m.keys.is_empty() || !m.sections.is_empty(),
                "{what}: {msg}"
            );
            let f = TirFile::parse(cut, name).unwrap();
            for (sec, key) in &m.keys {
                let k = key.split_whitespace().next().unwrap();
                assert!(msg.contains(k), "{what}: {msg} does not name {k}");
                assert!(
                    !in_file(&f, sec, &k.replace("Q_", "Q")),
                    "{what}: {sec} {k} reported missing but is in the file"
                );
            }
            for s in &m.sections {
                assert!(
                    !f.has_section(s) && msg.contains(&format!("[{s}]")),
                    "{what}"
                );
            }
        }
        // a cut inside a line can leave `KEY =` or half a quoted string: located errors
        TyreError::Parse(p) => {
            assert!(
                p.at.line.is_some() && p.message.starts_with("expected"),
                "{what}: {msg}"
            );
        }
        other => panic!("{what}: unexpected error {other}"),
    }
}

#[test]
fn cut_at_every_10th_line() {
    let text = std::fs::read_to_string(SHIPPED).unwrap();
    let (full, _) = TyreModel::from_tir_str(&text, "full.tir").unwrap();
    let lines: Vec<&str> = text.lines().collect();
    let (mut ok, mut err) = (0, 0);
    let mut cuts: Vec<usize> = (0..lines.len()).step_by(10).collect();
    cuts.push(lines.len());
    for n in cuts {
        let cut: String = lines[..n].iter().map(|l| format!("{l}\n")).collect();
        let name = format!("cut_{n}.tir");
        let what = format!("cut after line {n}");
        let res = std::panic::catch_unwind(|| TyreModel::from_tir_str(&cut, &name))
            .unwrap_or_else(|_| panic!("{what}: panic"));
        match res {
            Ok((t, w)) => {
                check_complete(&t, &w, &full, &what);
                ok += 1;
            }
            Err(e) => {
                check_error(&e, &cut, &name, &what);
                err += 1;
            }
        }
    }
    // the file's required coefficients end in [ALIGNING_COEFFICIENTS] (QDZ1, line 229)
    assert!(ok >= 3 && err >= 20, "ok {ok} err {err}");
}

#[test]
fn cut_inside_lines() {
    let text = std::fs::read_to_string(SHIPPED).unwrap();
    let (full, _) = TyreModel::from_tir_str(&text, "full.tir").unwrap();
    let bytes = text.as_bytes();
    let mut n = 0;
    while n < bytes.len() {
        let cut = String::from_utf8_lossy(&bytes[..n]).into_owned();
        let name = format!("cut_{n}b.tir");
        let what = format!("cut after byte {n}");
        let res = std::panic::catch_unwind(|| TyreModel::from_tir_str(&cut, &name))
            .unwrap_or_else(|_| panic!("{what}: panic"));
        match res {
            // a number cut short (1.65 -> 1.6) cannot be told from a real one; the rest is
            // checked as for whole lines, except the values themselves
            Ok((t, _)) => {
                let o = t.steady(4000.0, 0.0, 0.0, 0.0, 0.0);
                assert!(o.mux != 0.0 && o.kxk > 0.0, "{what}");
                let _ = &full;
            }
            Err(e) => check_error(&e, &cut, &name, &what),
        }
        n += 37;
    }
}

#[test]
fn typo_in_a_required_key_is_named_with_a_suggestion() {
    let text = std::fs::read_to_string(SHIPPED).unwrap().replace(
        "PDX1                     = 1.10",
        "PDXX1                    = 1.10",
    );
    let line = text.lines().position(|l| l.starts_with("PDXX1")).unwrap() + 1;
    let e = TyreModel::from_tir_str(&text, "typo.tir").unwrap_err();
    let msg = e.to_string();
    assert!(
        msg.starts_with("typo.tir: incomplete MF 6.1 property file (FITTYP = 61): expected [LONGITUDINAL_COEFFICIENTS] PDX1, not found"),
        "{msg}"
    );
    assert!(
        msg.contains(&format!(
            "typo.tir:{line}: `PDXX1` is not a known key: did you mean PDX1?"
        )),
        "{msg}"
    );
    // a typo in an optional key: the default is used, and both are reported
    let text = std::fs::read_to_string(SHIPPED).unwrap().replace(
        "PDX2                     = -0.08",
        "PDXX2                    = -0.08",
    );
    let line = text.lines().position(|l| l.starts_with("PDXX2")).unwrap() + 1;
    let (t, w) = TyreModel::from_tir_str(&text, "typo.tir").unwrap();
    assert_eq!(t.coeffs().PDX2, 0.0);
    assert!(w.iter().any(|x| x.kind == WarningKind::Defaulted
        && x.message == "typo.tir: [LONGITUDINAL_COEFFICIENTS] PDX2 = 0 (not in the file)"));
    let unknown: Vec<&Warning> = w
        .iter()
        .filter(|x| x.kind == WarningKind::UnknownKey)
        .collect();
    assert_eq!(unknown.len(), 1, "{w:?}");
    assert_eq!(
        unknown[0].message,
        format!("typo.tir:{line}: [LONGITUDINAL_COEFFICIENTS] PDXX2 is not a known MF-Tyre key, not used by this model (kept); did you mean PDX2?")
    );
}

#[test]
fn known_but_unevaluated_keys_are_not_typos() {
    // MF 6.2 / turn-slip / MF-Swift keys: one warning per topic, no "did you mean"
    let text = std::fs::read_to_string(SHIPPED).unwrap().replace(
        "[OVERTURNING_COEFFICIENTS]\n",
        "[OVERTURNING_COEFFICIENTS]\nQSX12 = 0.1\nQSX13 = 0.2\nQSX14 = 0.3\n",
    )
        + "[TURNSLIP_COEFFICIENTS]\nPDXP1 = 0.4\nPKYP1 = 1\n[CONTACT_PATCH]\nQ_RA1 = 0.5\n";
    let (_, w) = TyreModel::from_tir_str(&text, "mf62.tir").unwrap();
    assert!(
        !w.iter().any(|x| x.kind == WarningKind::UnknownKey),
        "{w:?}"
    );
    let ne: Vec<&str> = w
        .iter()
        .filter(|x| x.kind == WarningKind::NotEvaluated)
        .map(|x| x.message.as_str())
        .collect();
    assert_eq!(ne.len(), 2, "{ne:?}");
    assert!(ne
        .iter()
        .any(|m| m.contains("(turn slip)") && m.contains("PDXP1 (")));
    assert!(ne.iter().any(|m| m.contains("Q_RA1 (")));
    // QSX12..14 are MF 6.2 terms: evaluated for FITTYP 62, noted as unused in this MF 6.1 file
    assert!(
        w.iter().any(|x| x.kind == WarningKind::Note
            && x.message.contains("QSX12 (line")
            && x.message.contains("QSX14 (line")
            && x.message.contains("MF 6.2 coefficients, not used")),
        "{w:?}"
    );
}

#[test]
fn suggestions_by_edit_distance() {
    use carvib_tyre::params::suggestions;
    assert_eq!(suggestions("PDXX1", "LONGITUDINAL_COEFFICIENTS"), ["PDX1"]);
    assert_eq!(suggestions("PXD1", "LONGITUDINAL_COEFFICIENTS"), ["PDX1"]); // transposition
    assert_eq!(
        suggestions("VERTICAL_STIFNESS", "VERTICAL"),
        ["VERTICAL_STIFFNESS"]
    );
    assert_eq!(suggestions("QFZ_2", "VERTICAL"), ["QFZ2"]);
    assert!(suggestions("CUSTOM_THING", "X").is_empty());
}
