//! `carvib compare` on what labs write and on what is wrong with it: a Latin-1 file, a
//! roving-reference file, two references (`--reference`), the plausibility warnings (g
//! labelled m/s², accelerance labelled m/s, rad/s abscissa) firing on their case and on no
//! correct file, and precise refusals (empty file, unknown abscissa unit, zero increment —
//! nothing written —, CSV with repeated / falling frequencies, repeated columns, no
//! frequency column; the map message when --map was given).
use carvib_analysis::uff::{uff58_bytes, Uff58};
use carvib_signal::{read_frf_json, FrfSet};
use serde_json::Value;
use std::path::{Path, PathBuf};
use std::process::Command;

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn carvib(args: &[&str]) -> (bool, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_carvib"))
        .args(args)
        .current_dir(root())
        .output()
        .unwrap();
    let s = format!(
        "{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    (out.status.success(), s)
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("carvib_cmpin_{}_{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// The nominal model's linear FRFs (frf.json) in `d/lin`.
fn model(d: &Path) -> (PathBuf, FrfSet) {
    let lin = d.join("lin");
    let (ok, s) = carvib(&[
        "frf",
        "--linear",
        "scenes/shaker.toml",
        // a 0.25 Hz grid keeps the fits (and the test) short
        "--resolution",
        "0.25",
        "--out",
        lin.to_str().unwrap(),
    ]);
    assert!(ok, "{s}");
    let json = lin.join("frf.json");
    let set = read_frf_json(&json).unwrap();
    (json, set)
}

/// One UFF record per channel, named by the sensor, as `edit` leaves it.
fn records(set: &FrfSet, edit: impl Fn(usize, &mut Uff58)) -> Vec<Uff58> {
    set.channels
        .iter()
        .enumerate()
        .map(|(i, c)| {
            let mut r = Uff58::frf(&c.name, c.frequency_hz.clone(), c.values());
            edit(i, &mut r);
            r
        })
        .collect()
}

fn compare(
    d: &Path,
    file: &Path,
    model: &Path,
    extra: &[&str],
    out: &str,
) -> (bool, String, PathBuf) {
    let out = d.join(out);
    let mut a = vec![
        "compare",
        file.to_str().unwrap(),
        model.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ];
    a.extend_from_slice(extra);
    let (ok, s) = carvib(&a);
    (ok, s, out)
}

fn json(out: &Path) -> Value {
    serde_json::from_str(&std::fs::read_to_string(out.join("compare.json")).unwrap()).unwrap()
}

fn notes(c: &Value) -> Vec<String> {
    c["notes"]
        .as_array()
        .unwrap()
        .iter()
        .map(|n| n.as_str().unwrap().to_string())
        .collect()
}

fn frac_all_one(c: &Value) -> bool {
    c["frac"]
        .as_array()
        .unwrap()
        .iter()
        .all(|r| r["frac"].as_f64().unwrap() > 0.999_999)
}

#[test]
fn latin1_roving_and_two_references() {
    let d = tmp("lab");
    let (mj, set) = model(&d);
    // Latin-1: "m/s²" (0xB2) as the ordinate unit, "Türschweller" (0xFC) on ID line 2
    let recs = records(&set, |_, r| {
        r.ordinate_axis.unit_label = "m/s²".into();
        r.id[1] = "Türschweller".into();
    });
    let text = String::from_utf8(uff58_bytes(&recs).unwrap()).unwrap();
    let latin1: Vec<u8> = text.chars().map(|c| c as u32 as u8).collect();
    let p = d.join("latin1.uff");
    std::fs::write(&p, &latin1).unwrap();
    let (ok, s, out) = compare(&d, &p, &mj, &[], "cmp_latin1");
    assert!(ok, "{s}");
    let c = json(&out);
    assert_eq!(c["encoding"], "Windows-1252");
    assert_eq!(c["measured_unit"], "m/s²/N");
    assert!(frac_all_one(&c), "the same FRFs: FRAC 1");
    assert!(notes(&c)
        .iter()
        .any(|n| n.contains("decoded as Windows-1252")));
    // Roving reference: the accelerometer fixed at node 1 +Z, the hammer at nodes 101..
    let recs = records(&set, |i, r| {
        r.id[0] = format!("Point {}", 101 + i);
        r.rsp_node = 1;
        r.rsp_dir = 3;
        r.ref_node = 101 + i as i64;
        r.ref_dir = 3;
    });
    let p = d.join("roving.uff");
    std::fs::write(&p, uff58_bytes(&recs).unwrap()).unwrap();
    let mut map = String::new();
    for (i, c) in set.channels.iter().enumerate() {
        map.push_str(&format!(
            "[[channel]]\nnode = {}\ndir = \"Z\"\nsensor = \"{}\"\n\n",
            101 + i,
            c.name
        ));
    }
    let mp = d.join("map.toml");
    std::fs::write(&mp, &map).unwrap();
    let (ok, s, out) = compare(&d, &p, &mj, &["--map", mp.to_str().unwrap()], "cmp_roving");
    assert!(ok, "{s}");
    let c = json(&out);
    assert_eq!(c["channels"].as_array().unwrap().len(), set.channels.len());
    assert!(frac_all_one(&c));
    assert!(
        notes(&c).iter().any(|n| n.contains("roving-reference")),
        "{s}"
    );
    // Two references (node 1 and node 2) for every response: refused with the remedy,
    // compared with --reference
    let mut two = records(&set, |i, r| {
        r.rsp_node = 101 + i as i64;
        r.ref_node = 1;
    });
    two.extend(records(&set, |i, r| {
        r.rsp_node = 101 + i as i64;
        r.ref_node = 2;
        r.data.iter_mut().for_each(|x| *x *= 0.5);
    }));
    let p = d.join("two_refs.uff");
    std::fs::write(&p, uff58_bytes(&two).unwrap()).unwrap();
    let (ok, s, _) = compare(&d, &p, &mj, &["--map", mp.to_str().unwrap()], "cmp_two");
    assert!(
        !ok && s.contains("--reference") && s.contains("1+Z") && s.contains("2+Z"),
        "{s}"
    );
    let (ok, s, out) = compare(
        &d,
        &p,
        &mj,
        &["--map", mp.to_str().unwrap(), "--reference", "1+Z"],
        "cmp_ref1",
    );
    assert!(ok, "{s}");
    let c = json(&out);
    assert!(frac_all_one(&c));
    // the amplitudes are those of reference 1 (reference 2 was scaled by 0.5)
    assert!(c["amplitudes"].as_array().unwrap().iter().all(|a| {
        let r = a["model_percent_of_test"].as_f64().unwrap();
        !r.is_finite() || (r - 100.0).abs() < 1e-6 || a["test_abs_imag"].as_f64().unwrap() < 1e-12
    }));
    assert!(notes(&c)
        .iter()
        .any(|n| n.contains("other references skipped") && n.contains("2+Z")));
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn plausibility_warnings_fire_on_their_case_only() {
    let d = tmp("plaus");
    let (mj, set) = model(&d);
    let write = |name: &str, recs: &[Uff58]| {
        let p = d.join(name);
        std::fs::write(&p, uff58_bytes(recs).unwrap()).unwrap();
        p
    };
    let warnings = |c: &Value| -> Vec<String> {
        notes(c)
            .into_iter()
            .filter(|n| n.starts_with("WARNING"))
            .collect()
    };
    // a correct file: no warning
    let p = write("good.uff", &records(&set, |_, _| {}));
    let (ok, s, out) = compare(&d, &p, &mj, &[], "cmp_good");
    assert!(ok, "{s}");
    assert!(warnings(&json(&out)).is_empty(), "{s}");
    // data in g labelled m/s²: every amplitude off by 9.81
    let p = write(
        "g_as_ms2.uff",
        &records(&set, |_, r| r.data.iter_mut().for_each(|x| *x /= 9.80665)),
    );
    let (ok, s, out) = compare(&d, &p, &mj, &[], "cmp_g");
    assert!(ok, "{s}");
    let w = warnings(&json(&out));
    assert!(
        w.len() == 1 && w[0].contains("in g but labelled m/s²"),
        "{w:?}"
    );
    // data in m/s² labelled g
    let p = write(
        "ms2_as_g.uff",
        &records(&set, |_, r| r.ordinate_axis.unit_label = "g".into()),
    );
    let (ok, s, out) = compare(&d, &p, &mj, &[], "cmp_ms2");
    assert!(ok, "{s}");
    let w = warnings(&json(&out));
    assert!(
        w.len() == 1 && w[0].contains("in m/s² but labelled g"),
        "{w:?}"
    );
    // accelerance (specific data type 12) labelled m/s
    let p = write(
        "acc_as_mob.uff",
        &records(&set, |_, r| r.ordinate_axis.unit_label = "m/s".into()),
    );
    let (ok, s, out) = compare(&d, &p, &mj, &[], "cmp_mob");
    assert!(ok, "{s}");
    let w = warnings(&json(&out));
    assert!(
        w.iter().any(|n| n.contains("contradicts its unit `m/s/N`")),
        "{w:?}"
    );
    // abscissa in rad/s: converted, the same FRFs
    let p = write(
        "rad.uff",
        &records(&set, |_, r| {
            r.x.iter_mut()
                .for_each(|x| *x *= 2.0 * std::f64::consts::PI);
            r.abscissa_axis.unit_label = "rad/s".into();
        }),
    );
    let (ok, s, out) = compare(&d, &p, &mj, &[], "cmp_rad");
    assert!(ok, "{s}");
    let c = json(&out);
    assert!(frac_all_one(&c) && warnings(&c).is_empty());
    assert!(notes(&c)
        .iter()
        .any(|n| n.contains("rad/s: converted to Hz")));
    // abscissa in s: refused naming the line
    let p = write(
        "time.uff",
        &records(&set, |_, r| r.abscissa_axis.unit_label = "s".into()),
    );
    let (ok, s, out) = compare(&d, &p, &mj, &[], "cmp_time");
    assert!(
        !ok && s.contains("UFF line 2") && s.contains("abscissa unit `s`"),
        "{s}"
    );
    assert!(!out.exists());
    // zero abscissa increment: refused, nothing written
    let p = write(
        "zero_dx.uff",
        &records(&set, |_, r| {
            let x0 = r.x[0];
            r.x.iter_mut().for_each(|x| *x = x0);
        }),
    );
    let (ok, s, out) = compare(&d, &p, &mj, &[], "cmp_zero");
    assert!(!ok && s.contains("must increase"), "{s}");
    assert!(!out.join("compare.json").exists());
    // empty file
    let p = d.join("empty.uff");
    std::fs::write(&p, "").unwrap();
    let (ok, s, _) = compare(&d, &p, &mj, &[], "cmp_empty");
    assert!(
        !ok && s.contains("empty.uff: the file is empty (0 bytes"),
        "{s}"
    );
    // --map given, nothing matches: the message says so and does not ask for --map
    let mp = d.join("map.toml");
    std::fs::write(
        &mp,
        "[[channel]]\nnode = 999\ndir = \"Z\"\nsensor = \"hub_fr\"\n",
    )
    .unwrap();
    let p = write("nomatch.uff", &records(&set, |_, _| {}));
    let (ok, s, _) = compare(&d, &p, &mj, &["--map", mp.to_str().unwrap()], "cmp_nomatch");
    assert!(
        !ok && s.contains("matches an entry of the map") && !s.contains("give --map"),
        "{s}"
    );
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn csv_refusals_name_the_line() {
    let d = tmp("csv");
    let (mj, _) = model(&d);
    let cases = [
        (
            "frequency_hz,hub_fr_re,hub_fr_im\n1.0,1,0\n1.0,1,0\n2.0,1,0\n",
            "CSV line 3: frequency 1 Hz repeats",
        ),
        (
            "frequency_hz,hub_fr_re,hub_fr_im\n1.0,1,0\n2.0,1,0\n1.5,1,0\n",
            "CSV line 4: frequency 1.5 Hz is below",
        ),
        (
            "# unit: g/N\nfrequency_hz,hub_fr_re,hub_fr_im,hub_fr_re\n1.0,1,0,1\n",
            "CSV line 2: column `hub_fr_re` appears twice",
        ),
        (
            "hub_fr_re,hub_fr_im\n1,0\n",
            "CSV line 1: the first column `hub_fr_re` is not a frequency column",
        ),
    ];
    for (k, (text, want)) in cases.iter().enumerate() {
        let p = d.join(format!("c{k}.csv"));
        std::fs::write(&p, text).unwrap();
        let (ok, s, out) = compare(&d, &p, &mj, &[], &format!("cmp{k}"));
        assert!(
            !ok && s.contains(&format!("c{k}.csv")) && s.contains(want),
            "{want}: {s}"
        );
        assert!(!out.exists());
    }
    let _ = std::fs::remove_dir_all(&d);
}
