//! UFF dataset 58/58b: files written by an independent writer (pyuff; fixtures in tests/data,
//! regenerated when python3 + pyuff are present) are read exactly; files carvib writes are
//! read back by pyuff; malformed files give an error naming the line.
use carvib_analysis::uff::{parse_uff, read_uff, uff58_bytes, write_uff58, Uff58};
use carvib_signal::Complex64;
use std::path::{Path, PathBuf};
use std::process::Command;

#[path = "common/python.rs"]
mod python;
use python::have_pyuff;

const CASES: &[&str] = &[
    "complex_double_even",
    "complex_single_even",
    "real_double_uneven",
    "complex_double_uneven",
    "real_single_uneven",
    "binary_complex_double",
    "binary_real_double_uneven",
];

fn data_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data")
}

fn python_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../tests/python")
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("carvib_uff_{}_{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn close(a: f64, b: f64, rtol: f64, scale: f64) -> bool {
    (a - b).abs() <= rtol * b.abs().max(scale) || a == b
}

/// Compares what carvib read from `dir/case.uff` with what pyuff was given (`case.json`).
fn check_case(dir: &Path, case: &str) {
    let f = read_uff(dir.join(format!("{case}.uff"))).unwrap();
    let exp: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join(format!("{case}.json"))).unwrap())
            .unwrap();
    let exp = exp.as_array().unwrap();
    assert_eq!(f.functions.len(), exp.len(), "{case}");
    for (r, e) in f.functions.iter().zip(exp) {
        let fl = |k: &str| -> Vec<f64> {
            e[k].as_array()
                .unwrap()
                .iter()
                .map(|v| v.as_f64().unwrap())
                .collect()
        };
        let (x, re, im) = (fl("x"), fl("re"), fl("im"));
        let binary = e["binary"].as_bool().unwrap();
        let double = e["double"].as_bool().unwrap();
        let even = e["even"].as_bool().unwrap();
        assert_eq!(r.binary, binary, "{case}");
        assert_eq!(r.even, even, "{case}");
        assert_eq!(r.is_complex(), e["complex"].as_bool().unwrap(), "{case}");
        assert_eq!(r.is_double(), double, "{case}");
        assert_eq!(r.name(), e["name"].as_str(), "{case}");
        assert_eq!(r.func_type, 4);
        assert_eq!(r.rsp_node, e["rsp_node"].as_i64().unwrap());
        assert_eq!(r.rsp_dir as i64, e["rsp_dir"].as_i64().unwrap());
        assert_eq!(r.ref_node, e["ref_node"].as_i64().unwrap());
        assert_eq!(r.ref_dir as i64, e["ref_dir"].as_i64().unwrap());
        assert_eq!(r.ordinate_axis.unit_label, e["unit"].as_str().unwrap());
        assert_eq!(
            r.denominator_axis.unit_label,
            e["denom_unit"].as_str().unwrap()
        );
        assert_eq!(r.x.len(), x.len(), "{case}");
        // binary double: bit for bit; ASCII double: %20.11e; single: %13.5e / f32
        let rtol = match (binary, double) {
            (true, true) => 0.0,
            (false, true) => 1e-11,
            _ => 1e-5,
        };
        let xt = if even { 1e-6 } else { rtol }; // even: min + k·inc with inc written as E13.5
        let hmax = re.iter().chain(&im).fold(0.0f64, |a, b| a.max(b.abs()));
        for k in 0..x.len() {
            assert!(
                close(r.x[k], x[k], xt, 1.0),
                "{case} x[{k}] {} vs {}",
                r.x[k],
                x[k]
            );
            assert!(
                close(r.data[k].re, re[k], rtol, rtol.max(1e-12) * hmax),
                "{case} re[{k}] {} vs {}",
                r.data[k].re,
                re[k]
            );
            if r.is_complex() {
                assert!(
                    close(r.data[k].im, im[k], rtol, rtol.max(1e-12) * hmax),
                    "{case} im[{k}] {} vs {}",
                    r.data[k].im,
                    im[k]
                );
            } else {
                assert_eq!(r.data[k].im, 0.0);
            }
        }
    }
}

#[test]
fn pyuff_fixtures_are_read_exactly() {
    for c in CASES {
        check_case(&data_dir(), c);
    }
    let f = read_uff(data_dir().join("complex_double_even.uff")).unwrap();
    let h = f.header.expect("dataset 151");
    assert_eq!(h.records[0], "carvib oracle");
    let u = f.units.expect("dataset 164");
    assert_eq!((u.code, u.length, u.force), (1, 1.0, 1.0));
    assert_eq!(u.description, "SI units");
    assert!((u.temperature_offset - 273.15).abs() < 1e-12);
    assert_eq!(f.functions[0].rsp_label(), "101-Z");
}

#[test]
fn freshly_written_pyuff_files_are_read_exactly() {
    if !have_pyuff("pyuff writer oracle") {
        return;
    }
    let d = tmp("fresh");
    let st = Command::new("python3")
        .arg(python_dir().join("uff_oracle.py"))
        .arg("write")
        .arg(&d)
        .status()
        .unwrap();
    assert!(st.success());
    for c in CASES {
        check_case(&d, c);
    }
    let _ = std::fs::remove_dir_all(&d);
}

fn test_records() -> Vec<(String, Vec<Uff58>)> {
    let f: Vec<f64> = (0..157).map(|k| 0.5 + 0.25 * k as f64).collect();
    let h: Vec<Complex64> = f
        .iter()
        .map(|&f| {
            let w = 2.0 * std::f64::consts::PI * f;
            let s = Complex64::new(0.0, w);
            s * s / (s * s + 2.0 * 0.03 * 40.0 * s + 1600.0) * 1e-2
        })
        .collect();
    let fu: Vec<f64> = vec![1.0, 1.25, 2.0, 3.5, 8.0, 13.0, 40.0];
    let hu: Vec<Complex64> = fu
        .iter()
        .map(|&f| Complex64::new(f.sin(), -f.cos() * 3.0))
        .collect();
    let mut out = Vec::new();
    for binary in [false, true] {
        for ord in [2, 4, 5, 6] {
            for even in [true, false] {
                let (x, y) = if even {
                    (f.clone(), h.clone())
                } else {
                    (fu.clone(), hu.clone())
                };
                let mut r = Uff58::frf(&format!("ch_{ord}_{even}_{binary}"), x, y);
                r.ord_data_type = ord;
                r.binary = binary;
                r.even = even;
                r.rsp_node = 100 + ord as i64;
                r.rsp_dir = -3;
                r.ordinate_axis.unit_label = "g".into();
                let mut r2 = r.clone();
                r2.id[0] = format!("second_{ord}");
                r2.rsp_dir = 2;
                r2.data.iter_mut().for_each(|c| *c *= -2.0);
                out.push((format!("w_{ord}_{even}_{binary}"), vec![r, r2]));
            }
        }
    }
    out
}

/// Expected JSON for uff_oracle.py check (what carvib meant to write, single precision rounded).
fn expected_json(recs: &[Uff58]) -> String {
    let v: Vec<serde_json::Value> = recs
        .iter()
        .map(|r| {
            serde_json::json!({
                "name": r.id[0], "rsp_node": r.rsp_node, "rsp_dir": r.rsp_dir,
                "ref_node": r.ref_node, "ref_dir": r.ref_dir, "x": r.x,
                "re": r.data.iter().map(|c| c.re).collect::<Vec<_>>(),
                "im": r.data.iter().map(|c| c.im).collect::<Vec<_>>(),
                "complex": r.is_complex(), "double": r.is_double(), "binary": r.binary,
                "even": r.even, "unit": r.ordinate_axis.unit_label,
                "denom_unit": r.denominator_axis.unit_label,
            })
        })
        .collect();
    serde_json::to_string(&v).unwrap()
}

#[test]
fn written_files_read_back_by_carvib_and_pyuff() {
    let d = tmp("written");
    let py = have_pyuff("pyuff reads carvib's UFF");
    for (name, recs) in test_records() {
        let p = d.join(format!("{name}.uff"));
        write_uff58(&p, &recs).unwrap();
        let f = read_uff(&p).unwrap();
        assert_eq!(f.functions.len(), 2);
        for (a, b) in f.functions.iter().zip(&recs) {
            let rtol: f64 = match (b.binary, b.is_double()) {
                (true, true) => 0.0,
                (false, true) => 1e-11,
                _ => 1e-5,
            };
            assert_eq!(
                (a.rsp_node, a.rsp_dir, a.ord_data_type, a.even, a.binary),
                (b.rsp_node, b.rsp_dir, b.ord_data_type, b.even, b.binary)
            );
            assert_eq!(a.id[0].trim(), b.id[0]);
            assert_eq!(a.ordinate_axis, b.ordinate_axis);
            let scale = b.data.iter().fold(0.0f64, |m, c| m.max(c.norm()));
            for k in 0..b.x.len() {
                assert!(
                    close(
                        a.x[k],
                        b.x[k],
                        rtol.max(if b.even { 1e-6 } else { 0.0 }),
                        1.0
                    ),
                    "{name} x"
                );
                assert!(
                    close(a.data[k].re, b.data[k].re, rtol, rtol * scale),
                    "{name} re {k}"
                );
                if b.is_complex() {
                    assert!(
                        close(a.data[k].im, b.data[k].im, rtol, rtol * scale),
                        "{name} im {k}"
                    );
                }
            }
        }
        if py {
            let e = d.join(format!("{name}.json"));
            std::fs::write(&e, expected_json(&recs)).unwrap();
            let out = Command::new("python3")
                .arg(python_dir().join("uff_oracle.py"))
                .arg("check")
                .arg(&p)
                .arg(&e)
                .output()
                .unwrap();
            assert!(
                out.status.success(),
                "pyuff check of {name}: {}{}",
                String::from_utf8_lossy(&out.stdout),
                String::from_utf8_lossy(&out.stderr)
            );
        }
    }
    let _ = std::fs::remove_dir_all(&d);
}

fn ascii_file() -> String {
    String::from_utf8(uff58_bytes(&test_records()[0].1).unwrap()).unwrap()
}

fn err_of(s: &str) -> String {
    parse_uff(s.as_bytes()).unwrap_err().to_string()
}

/// The parser's errors are variants a caller can match: the line in the `Location`, the
/// field and what was expected in the problem; `read_uff` adds the file.
#[test]
fn malformed_files_are_typed_errors() {
    use carvib_analysis::uff::UffSyntax;
    use carvib_analysis::{Error, Located};
    let good = ascii_file();
    let mut lines: Vec<&str> = good.lines().collect();
    // record 7 (line 9): ordinate data type 3
    let rec7 = format!("{:10}{}", 3, &lines[8][10..]);
    lines[8] = &rec7;
    let text = lines.join("\n") + "\n";
    match parse_uff(text.as_bytes()).unwrap_err() {
        Error::UffSyntax { at, problem } => {
            assert_eq!((at.line, at.file.as_os_str().is_empty()), (Some(9), true));
            assert_eq!(
                problem,
                UffSyntax::HeaderValue {
                    what: "ordinate data type",
                    found: 3,
                    expected: "2, 4, 5 or 6"
                }
            );
        }
        e => panic!("expected a UFF syntax error, found {e:?}"),
    }
    let d = tmp("typed");
    let p = d.join("bad.uff");
    std::fs::write(&p, &text).unwrap();
    let e = read_uff(&p).unwrap_err();
    assert_eq!((e.file(), e.line()), (Some(p.as_path()), Some(9)));
    assert_eq!(
        e.to_string(),
        format!(
            "{}: UFF line 9: ordinate data type 3 (expected 2, 4, 5 or 6)",
            p.display()
        )
    );
    // an empty file has no line
    std::fs::write(&p, "").unwrap();
    let e = read_uff(&p).unwrap_err();
    assert_eq!((e.file(), e.line()), (Some(p.as_path()), None));
    assert_eq!(
        e.to_string(),
        format!("{}: the file is empty (0 bytes)", p.display())
    );
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn malformed_files_name_the_line() {
    let good = ascii_file();
    assert!(parse_uff(good.as_bytes()).is_ok());
    let lines: Vec<&str> = good.lines().collect();
    // truncated record: drop two data lines of the first dataset (lines 14, 15)
    let mut t = lines.clone();
    t.drain(13..15);
    let e = err_of(&(t.join("\n") + "\n"));
    assert!(e.contains("truncated") && e.contains("line "), "{e}");
    // file cut in the middle
    let e = err_of(&lines[..20].join("\n"));
    assert!(e.contains("truncated"), "{e}");
    // wrong field width: the data written as E15.7
    let mut w = lines.clone();
    let wide = format!("{:>15}{:>15}", "1.2345670E+00", "-2.3456780E-01");
    w[13] = &wide;
    let e = err_of(&(w.join("\n") + "\n"));
    assert!(e.contains("UFF line 14"), "{e}");
    // unknown dataset type
    let mut u = lines.clone();
    u[1] = "   5X8";
    let e = err_of(&(u.join("\n") + "\n"));
    assert!(
        e.contains("UFF line 2") && e.contains("dataset type"),
        "{e}"
    );
    // NaN line
    let mut n = lines.clone();
    let nan = format!("{:>13}{:>13}", "NaN", "nan");
    n[14] = &nan;
    let e = err_of(&(n.join("\n") + "\n"));
    assert!(e.contains("UFF line 15") && e.contains("not finite"), "{e}");
    // unknown ordinate data type
    let mut o = lines.clone();
    let rec7 = format!("{:10}{}", 3, &lines[8][10..]);
    o[8] = &rec7;
    let e = err_of(&(o.join("\n") + "\n"));
    assert!(
        e.contains("UFF line 9") && e.contains("ordinate data type"),
        "{e}"
    );
    // a binary record cut short
    let (_, recs) = test_records()
        .into_iter()
        .find(|(_, r)| r[0].binary)
        .unwrap();
    let b = uff58_bytes(&recs[..1]).unwrap();
    let e = parse_uff(&b[..b.len() - 40]).unwrap_err().to_string();
    assert!(
        e.contains("truncated dataset 58b") && e.contains("UFF line 2"),
        "{e}"
    );
    // a dataset we do not read is skipped with a note
    let other = format!(
        "    -1\n    15\n         1         0         0         0  0.0 0.0 0.0\n    -1\n{good}"
    );
    let f = parse_uff(other.as_bytes()).unwrap();
    assert_eq!(f.functions.len(), 2);
    assert_eq!(
        f.notes,
        vec!["line 2: dataset 15 skipped (not read)".to_string()]
    );
    // the writer refuses NaN and writes nothing
    let d = tmp("nan");
    let mut r = test_records()[0].1.clone();
    r[0].data[3] = Complex64::new(f64::NAN, 0.0);
    assert!(write_uff58(d.join("x.uff"), &r).is_err());
    assert!(!d.join("x.uff").exists());
    let _ = std::fs::remove_dir_all(&d);
}

/// A record declaring 9 999 999 999 points is refused from the bytes present, before any
/// allocation (a `Vec::with_capacity` of 3·10¹⁰ values would abort the process).
#[test]
fn absurd_point_count_is_refused_without_allocating() {
    let good = ascii_file();
    let mut l: Vec<String> = good.lines().map(|s| s.to_string()).collect();
    // record 7 (line 9): ordinate type, number of points (I10), spacing, ...
    l[8] = format!("{}{:>10}{}", &l[8][..10], 9_999_999_999u64, &l[8][20..]);
    let e = err_of(&(l.join("\n") + "\n"));
    assert!(
        e.contains("UFF line 9") && e.contains("9999999999 points") && e.contains("bytes left"),
        "{e}"
    );
    // the same in a binary record
    let (_, recs) = test_records()
        .into_iter()
        .find(|(_, r)| r[0].binary)
        .unwrap();
    let mut b = uff58_bytes(&recs[..1]).unwrap();
    let text = String::from_utf8_lossy(&b).to_string();
    let line9 = text.lines().nth(8).unwrap().to_string();
    let patched = format!("{}{:>10}{}", &line9[..10], 9_999_999_999u64, &line9[20..]);
    let at = text.find(&line9).unwrap();
    b.splice(at..at + line9.len(), patched.bytes());
    let e = parse_uff(&b).unwrap_err().to_string();
    assert!(
        e.contains("truncated dataset 58b") && e.contains("bytes left"),
        "{e}"
    );
}

/// Windows lab exports: a Latin-1 / Windows-1252 unit line ("m/s²" as the byte 0xB2, "ü" as
/// 0xFC) is decoded, the fields keep their columns, and the encoding is noted.
#[test]
fn latin1_headers_are_decoded() {
    let good = ascii_file();
    let mut b: Vec<u8> = Vec::new();
    for (k, l) in good.lines().enumerate() {
        let l = match k {
            // ID line 1: a name with ü
            2 => "Beschleunigung Fahrerkabine Tür vorne".to_string(),
            // record 9 (ordinate axis): unit label m/s² in columns 48..67
            10 => format!(
                "{:10}{:5}{:5}{:5} {:<20} {:<20}",
                12, 1, 0, 0, "Beschleunigung", "m/s\u{B2}"
            ),
            _ => l.to_string(),
        };
        // written as Windows-1252: every char below U+0100 one byte
        b.extend(l.chars().map(|c| c as u32 as u8));
        b.push(b'\n');
    }
    assert!(std::str::from_utf8(&b).is_err(), "the file is not UTF-8");
    let f = parse_uff(&b).unwrap();
    assert_eq!(f.functions[0].ordinate_axis.unit_label, "m/s²");
    assert_eq!(f.functions[0].ordinate_axis.spec_data_type, 12);
    assert_eq!(
        f.functions[0].id[0].trim(),
        "Beschleunigung Fahrerkabine Tür vorne"
    );
    assert_eq!(f.encoding, "Windows-1252");
    assert!(
        f.notes.iter().any(|n| n.contains("Windows-1252")),
        "{:?}",
        f.notes
    );
    // a UTF-8 file says so and has no such note
    let g = parse_uff(good.as_bytes()).unwrap();
    assert_eq!(g.encoding, "UTF-8");
    assert!(g.notes.iter().all(|n| !n.contains("Windows-1252")));
}

/// Free text between datasets (some tools write a comment line) is skipped with a note
/// naming the lines; a file of text only, and an empty file, are refused precisely.
#[test]
fn text_between_datasets_is_skipped_with_a_note() {
    let good = ascii_file();
    let t = format!("exported by LabTool 7.2\nproject: body\n{good}Ende der Datei\n");
    let f = parse_uff(t.as_bytes()).unwrap();
    assert_eq!(f.functions.len(), 2);
    assert!(
        f.notes
            .iter()
            .any(|n| n.starts_with("lines 1–2:") && n.contains("LabTool")),
        "{:?}",
        f.notes
    );
    assert!(
        f.notes.iter().any(|n| n.contains("Ende der Datei")),
        "{:?}",
        f.notes
    );
    let e = err_of("just some text\nno dataset\n");
    assert!(
        e.contains("no dataset found") && e.contains("UFF line 1"),
        "{e}"
    );
    assert!(err_of("").contains("empty (0 bytes)"));
    assert!(err_of("\n  \n").contains("only blank lines"));
}
