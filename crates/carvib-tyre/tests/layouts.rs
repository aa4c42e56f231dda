//! The layouts property files come in: each fixture in tests/data/layout_*.tir is the
//! shipped scenes/tyres/205_55R16.tir rewritten in one layout (see tests/data/README.md);
//! the parsed data must equal the reference file's.
use carvib_tyre::*;

fn data(n: &str) -> String {
    format!("{}/tests/data/{n}", env!("CARGO_MANIFEST_DIR"))
}

fn reference() -> (TyreModel, Vec<Warning>) {
    TyreModel::from_tir_file(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../scenes/tyres/205_55R16.tir"
    ))
    .unwrap()
}

/// Range values without the line numbers (which differ between layouts).
fn range_values(r: &ValidityRanges) -> Vec<Option<f64>> {
    Quantity::ALL
        .iter()
        .flat_map(|q| {
            let x = r.get(*q);
            [x.min.map(|l| l.value), x.max.map(|l| l.value)]
        })
        .collect()
}

/// Parse `name` and check that it holds exactly the reference file's data.
fn same_as_reference(name: &str) -> (TyreModel, Vec<Warning>) {
    let (r, rw) = reference();
    let (t, w) = TyreModel::from_tir_file(data(name)).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(t.version(), r.version(), "{name}");
    assert_eq!(t.coeffs(), r.coeffs(), "{name}: coefficients");
    // every entry, by (section, key), with the same value
    let entries = |m: &TyreModel| -> Vec<((String, String), TirValue)> {
        m.tir()
            .entries
            .iter()
            .map(|(k, e)| (k.clone(), e.value.clone()))
            .collect()
    };
    assert_eq!(entries(&t), entries(&r), "{name}: entries");
    assert_eq!(t.tir().sections, r.tir().sections, "{name}: sections");
    let (ts, rs) = (&t.tir().tables["SHAPE"], &r.tir().tables["SHAPE"]);
    assert_eq!(ts.columns, rs.columns, "{name}: [SHAPE] columns");
    assert_eq!(ts.rows, rs.rows, "{name}: [SHAPE] rows");
    assert_eq!(
        range_values(t.validity_ranges()),
        range_values(r.validity_ranges()),
        "{name}: validity ranges"
    );
    assert_eq!(t.defaulted_keys(), r.defaulted_keys(), "{name}");
    assert_eq!(t.pressure(), r.pressure());
    assert_eq!(
        t.tir().text("MODEL", "TYRESIDE").as_deref(),
        Some("LEFT"),
        "{name}"
    );
    // the same findings (the reference file has none but the defaults of nothing)
    let kinds = |w: &[Warning]| -> Vec<WarningKind> { w.iter().map(|x| x.kind).collect() };
    assert_eq!(kinds(&w), kinds(&rw), "{name}: {w:?}");
    // and the same forces
    assert_eq!(
        t.steady(3500.0, 0.05, -0.03, 0.01, 10.0),
        r.steady(3500.0, 0.05, -0.03, 0.01, 10.0)
    );
    (t, w)
}

#[test]
fn shape_table_without_header_line() {
    let text = std::fs::read_to_string(data("layout_shape_noheader.tir")).unwrap();
    assert!(!text.lines().any(|l| l.trim_start().starts_with('{')));
    let (t, _) = same_as_reference("layout_shape_noheader.tir");
    assert!(!t.tir().tables["SHAPE"].has_header);
}

#[test]
fn comments_anywhere() {
    let text = std::fs::read_to_string(data("layout_comments.tir")).unwrap();
    assert!(text.contains("! trailing") && text.contains("$ x = 'q'"));
    same_as_reference("layout_comments.tir");
}

#[test]
fn quoted_and_unquoted_strings() {
    let text = std::fs::read_to_string(data("layout_quotes.tir")).unwrap();
    assert!(text.contains("= \"LEFT\"") && text.contains("= kg"));
    same_as_reference("layout_quotes.tir");
}

#[test]
fn fortran_d_exponents() {
    let text = std::fs::read_to_string(data("layout_fortran.tir")).unwrap();
    assert!(text.contains("D+0") && text.contains("d-0"));
    same_as_reference("layout_fortran.tir");
}

#[test]
fn windows_line_ends_and_trailing_blanks() {
    let text = std::fs::read_to_string(data("layout_crlf.tir")).unwrap();
    assert_eq!(text.matches("\r\n").count(), text.matches('\n').count());
    assert!(text.contains(" \t\r\n"));
    same_as_reference("layout_crlf.tir");
}

#[test]
fn any_case_tabs_and_blank_lines() {
    let text = std::fs::read_to_string(data("layout_case_tabs.tir")).unwrap();
    assert!(text.contains("[vertical]") && text.contains("\nFnomin\t=\t4000"));
    assert!(text.contains("\n\tFittyp\t=\t61") && text.contains("\n   \t \n"));
    same_as_reference("layout_case_tabs.tir");
}

#[test]
fn fitting_tool_style_all_at_once() {
    let text = std::fs::read_to_string(data("layout_mixed.tir")).unwrap();
    assert!(text.contains("\r\n") && text.contains("fittyp=0.61D+02"));
    assert!(!text.lines().any(|l| l.trim_start().starts_with('{')));
    same_as_reference("layout_mixed.tir");
}

#[test]
fn old_mac_line_ends() {
    let text = std::fs::read_to_string(data("layout_crlf.tir"))
        .unwrap()
        .replace("\r\n", "\r");
    let (t, _) = TyreModel::from_tir_str(&text, "cr.tir").unwrap();
    assert_eq!(t.coeffs(), reference().0.coeffs());
}
