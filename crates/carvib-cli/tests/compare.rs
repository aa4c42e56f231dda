//! `carvib compare` end to end: a synthetic "measurement" (linear FRFs of a perturbed copy of
//! the vehicle: body torsion +15 %, top mounts −20 %) exported as UFF 58 in g, with −Z on two
//! channels and 1 % noise, compared with the nominal scenario: every lightly damped mode is
//! paired with itself (MAC ≥ 0.9) and Δf agrees with the two models' own modal analyses.
//! Also: the nominal model against itself in g / −Z (units and signs through the map file),
//! the exported UFF read back, and errors that name the problem.
use carvib_analysis::uff::{read_uff, write_uff58, Uff58};
use carvib_signal::{read_frf_json, Complex64};
use serde_json::Value;
use std::path::{Path, PathBuf};
use std::process::Command;

/// Relative noise of the synthetic measurement (per line, uniform in a square of ±NOISE·|H|).
const NOISE: f64 = 0.01;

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
    let d = std::env::temp_dir().join(format!("carvib_compare_{}_{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// A copy of scenes/shaker.toml + vehicle.toml with body torsion ×1.15 and top mounts ×0.8.
fn perturbed_scene(d: &Path) -> PathBuf {
    let v = std::fs::read_to_string(root().join("scenes/vehicle.toml")).unwrap();
    let tors = "{ rot = \"x\", stiffness = 1.7647e6,";
    assert_eq!(v.matches(tors).count(), 2, "body torsion joints D and E");
    let top = "{ trans = \"z\", stiffness = 600000.0,";
    assert_eq!(v.matches(top).count(), 4, "four top mounts");
    let tir = root().join("scenes/tyres/205_55R16.tir");
    let v = v
        .replace(
            tors,
            &format!("{{ rot = \"x\", stiffness = {:.1},", 1.7647e6 * 1.15),
        )
        .replace(
            top,
            &format!("{{ trans = \"z\", stiffness = {:.1},", 600000.0 * 0.8),
        )
        .replace(
            "\"tyres/205_55R16.tir\"",
            &format!("{:?}", tir.display().to_string()),
        );
    std::fs::write(d.join("vehicle.toml"), v).unwrap();
    let s = std::fs::read_to_string(root().join("scenes/shaker.toml")).unwrap();
    std::fs::write(d.join("shaker.toml"), s).unwrap();
    d.join("shaker.toml")
}

/// Linear FRFs of `scene` as UFF 58 "as a lab would write them": nodes 101.., g, −Z on the
/// channels in `minus_z`, relative noise `noise` (deterministic).
fn lab_uff(
    scene: &Path,
    d: &Path,
    minus_z: &[usize],
    noise: f64,
) -> (PathBuf, PathBuf, Vec<String>) {
    let out = d.join("lin");
    let (ok, s) = carvib(&[
        "frf",
        "--linear",
        scene.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--overwrite",
    ]);
    assert!(ok, "{s}");
    let set = read_frf_json(out.join("frf.json")).unwrap();
    let mut seed: u64 = 12345;
    let mut rnd = move || {
        seed = seed
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((seed >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
    };
    let mut recs = Vec::new();
    let mut map = String::from("# lab node/direction -> carvib sensor\n[reference]\nnode = 1\ndir = \"+Z\"\n\n[units]\nresponse = \"g\"\nexcitation = \"N\"\n");
    let mut names = Vec::new();
    for (i, c) in set.channels.iter().enumerate() {
        let minus = minus_z.contains(&i);
        let v: Vec<Complex64> = c
            .values()
            .iter()
            .map(|h| {
                let n = Complex64::new(rnd(), rnd()) * noise * h.norm();
                (h + n) / 9.80665 * if minus { -1.0 } else { 1.0 }
            })
            .collect();
        let mut r = Uff58::frf(&format!("Point {}", 101 + i), c.frequency_hz.clone(), v);
        r.rsp_node = 101 + i as i64;
        r.rsp_dir = if minus { -3 } else { 3 };
        r.ref_node = 1;
        r.ref_dir = 3;
        r.ordinate_axis.unit_label = "g".into();
        recs.push(r);
        map.push_str(&format!(
            "\n[[channel]]\nnode = {}\ndir = \"Z\"\nsensor = \"{}\"\n",
            101 + i,
            c.name
        ));
        names.push(c.name.clone());
    }
    let uff = d.join("measured.uff");
    write_uff58(&uff, &recs).unwrap();
    let mp = d.join("map.toml");
    std::fs::write(&mp, map).unwrap();
    (uff, mp, names)
}

fn modes(scene: &Path) -> Vec<Value> {
    let out = Command::new(env!("CARGO_BIN_EXE_carvib"))
        .args(["modes", scene.to_str().unwrap(), "--json"])
        .current_dir(root())
        .output()
        .unwrap();
    assert!(out.status.success());
    let v: Value = serde_json::from_slice(&out.stdout).unwrap();
    v["modes"].as_array().unwrap().clone()
}

fn shape(m: &Value) -> Vec<Complex64> {
    m["sensors"]
        .as_array()
        .unwrap()
        .iter()
        .map(|s| Complex64::new(s["re"].as_f64().unwrap(), s["im"].as_f64().unwrap()))
        .collect()
}

fn f(v: &Value, k: &str) -> f64 {
    v[k].as_f64().unwrap()
}

fn compare_json(dir: &Path) -> Value {
    serde_json::from_str(&std::fs::read_to_string(dir.join("compare.json")).unwrap()).unwrap()
}

#[test]
fn perturbed_model_pairs_every_lightly_damped_mode() {
    let d = tmp("perturbed");
    let scene = perturbed_scene(&d);
    let (uff, map, _) = lab_uff(&scene, &d, &[1, 9], NOISE);
    let out = d.join("cmp");
    let (ok, s) = carvib(&[
        "compare",
        uff.to_str().unwrap(),
        "scenes/shaker.toml",
        "--map",
        map.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(ok, "{s}");
    eprintln!("{s}");
    let c = compare_json(&out);
    let pairs = c["pairs"].as_array().unwrap();
    let nominal = modes(&root().join("scenes/shaker.toml"));
    let pert = modes(&scene);
    // lightly damped: ζ ≤ 5 %
    let light = |m: &&Value| {
        !m["overdamped"].as_bool().unwrap()
            && f(m, "damping_ratio") <= 0.05
            && f(m, "frequency_hz") > 0.6
            && f(m, "frequency_hz") < 99.0
    };
    let analysis = c["analysis_modes"].as_array().unwrap();
    let mut n = 0;
    let mut unobservable = 0;
    for m in nominal.iter().filter(light) {
        // the same mode of the perturbed model: the best MAC of the modal-analysis shapes
        let p = pert
            .iter()
            .filter(light)
            .max_by(|a, b| {
                carvib_signal::mac(&shape(m), &shape(a))
                    .total_cmp(&carvib_signal::mac(&shape(m), &shape(b)))
            })
            .unwrap();
        let (fm, fp) = (f(m, "frequency_hz"), f(p, "frequency_hz"));
        let Some(pair) = pairs
            .iter()
            .find(|q| (f(q, "f_model_hz") - fm).abs() <= 0.005 * fm)
        else {
            // Allowed only for a mode the report itself declares unobservable by this test
            // set-up (its term of the modal superposition is < 10 % of |H| at its frequency
            // on every channel): in this set-up the second rear-body lateral mode at 3.24 Hz,
            // 2 % at best, between two bounce modes of 3.6 % damping. No fit of noisy data
            // can find it; the report must say so rather than pair it with a neighbour.
            let a = analysis
                .iter()
                .find(|a| (f(a, "frequency_hz") - fm).abs() < 1e-6 * fm)
                .expect("every lightly damped mode is in the analysis table");
            assert!(
                a["pair"].is_null() && f(a, "observability") < 0.10,
                "nominal mode {fm:.3} Hz ({}) not paired although observable: {a}",
                m["label"]
            );
            assert!(
                c["notes"].as_array().unwrap().iter().any(|n| n
                    .as_str()
                    .unwrap()
                    .contains(&format!("{fm:.3} Hz"))
                    && n.as_str().unwrap().contains("not observable")),
                "the report names the unobservable mode {fm:.3} Hz"
            );
            unobservable += 1;
            eprintln!(
                "{fm:8.3} Hz {:>22}: not paired, reported not observable ({:.1} %)",
                m["label"].as_str().unwrap(),
                100.0 * f(a, "observability")
            );
            continue;
        };
        let ft = f(pair, "f_test_hz");
        assert!(
            (ft - fp).abs() <= 0.005 * fp,
            "{fm:.3} Hz ({}) paired with test {ft:.3} Hz, the perturbed model has it at {fp:.3} Hz",
            m["label"]
        );
        assert!(
            f(pair, "mac") >= 0.9,
            "MAC {} at {fm:.3} Hz",
            f(pair, "mac")
        );
        // Δf [%] as reported vs as the two modal analyses give it (model − test)
        let want = 100.0 * (fm - fp) / fp;
        let got = f(pair, "df_percent");
        eprintln!("{fm:8.3} Hz {:>22}: test {ft:8.3} (modal {fp:8.3}), Δf {got:+6.2} % (modal {want:+6.2} %), MAC {:.3}", m["label"].as_str().unwrap(), f(pair, "mac"));
        assert!((got - want).abs() <= 0.5, "Δf {got:.3} % vs {want:.3} %");
        n += 1;
    }
    assert!(n >= 9, "{n} lightly damped modes checked");
    assert!(
        unobservable <= 1,
        "{unobservable} lightly damped modes unobservable"
    );
    for name in [
        "compare.md",
        "mac.svg",
        "mac.png",
        "overlay_hub_fr_bode.svg",
        "overlay_hub_fr_bode.png",
        "overlay_hub_fr_imag.svg",
        "overlay_hub_fr_imag.png",
    ] {
        assert!(out.join(name).exists(), "{name}");
    }
    let md = std::fs::read_to_string(out.join("compare.md")).unwrap();
    assert!(md.contains("## Validation table") && md.contains("## Relative amplitude"));
    // a second run refuses to overwrite
    let (ok, s) = carvib(&[
        "compare",
        uff.to_str().unwrap(),
        "scenes/shaker.toml",
        "--map",
        map.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(!ok && s.contains("overwrite"), "{s}");
    if std::env::var_os("CARVIB_KEEP_TMP").is_none() {
        let _ = std::fs::remove_dir_all(&d);
    }
}

#[test]
fn units_and_minus_z_through_the_map() {
    let d = tmp("self");
    let scene = root().join("scenes/shaker.toml");
    let (uff, map, names) = lab_uff(&scene, &d, &[0, 4], 0.0);
    let out = d.join("cmp");
    let (ok, s) = carvib(&[
        "compare",
        uff.to_str().unwrap(),
        "scenes/shaker.toml",
        "--map",
        map.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(ok, "{s}");
    let c = compare_json(&out);
    let pairs = c["pairs"].as_array().unwrap();
    assert!(pairs.len() >= 10, "{s}");
    for p in pairs {
        assert!(f(p, "df_percent").abs() < 1e-3, "{p}");
        assert!(f(p, "mac") > 0.999, "{p}");
    }
    for a in c["amplitudes"].as_array().unwrap() {
        let r = f(a, "model_percent_of_test");
        assert!(
            (r - 100.0).abs() < 0.01 || f(a, "test_abs_imag") < 1e-9,
            "{a}"
        );
    }
    for r in c["frac"].as_array().unwrap() {
        assert!(f(r, "frac") > 0.9999, "{r}");
    }
    assert!(
        c["channel_origin"][0].as_str().unwrap().contains("101-Z"),
        "{}",
        c["channel_origin"][0]
    );
    assert!(c["channel_origin"][0].as_str().unwrap().contains("sign −1"));
    assert_eq!(c["channels"].as_array().unwrap().len(), names.len());

    // without the g → m/s² conversion the amplitudes are 1/9.81 off …
    let m2 = std::fs::read_to_string(&map)
        .unwrap()
        .replace("response = \"g\"", "response = \"m/s^2\"");
    let map2 = d.join("map_si.toml");
    std::fs::write(&map2, m2).unwrap();
    let out2 = d.join("cmp_si");
    let (ok, s) = carvib(&[
        "compare",
        uff.to_str().unwrap(),
        "scenes/shaker.toml",
        "--map",
        map2.to_str().unwrap(),
        "--out",
        out2.to_str().unwrap(),
    ]);
    assert!(ok, "{s}");
    let a = &compare_json(&out2)["amplitudes"][0];
    assert!((f(a, "model_percent_of_test") - 980.665).abs() < 0.5, "{a}");
    // … and with the −Z sign undone (sign = −1 in the map on channel 0) the shapes differ
    let m3 = std::fs::read_to_string(&map).unwrap().replacen(
        &format!("sensor = \"{}\"\n", names[0]),
        &format!("sensor = \"{}\"\nsign = -1\n", names[0]),
        1,
    );
    let map3 = d.join("map_sign.toml");
    std::fs::write(&map3, m3).unwrap();
    let out3 = d.join("cmp_sign");
    let (ok, s) = carvib(&[
        "compare",
        uff.to_str().unwrap(),
        "scenes/shaker.toml",
        "--map",
        map3.to_str().unwrap(),
        "--out",
        out3.to_str().unwrap(),
    ]);
    assert!(ok, "{s}");
    let c3 = compare_json(&out3);
    let worst = c3["pairs"]
        .as_array()
        .unwrap()
        .iter()
        .map(|p| f(p, "mac"))
        .fold(1.0, f64::min);
    assert!(
        worst < 0.99,
        "a flipped sign must show in the MAC (worst {worst})"
    );

    // a unit that cannot be converted is refused, naming both units
    let m4 = std::fs::read_to_string(&map)
        .unwrap()
        .replace("response = \"g\"", "response = \"Pa\"");
    let map4 = d.join("map_pa.toml");
    std::fs::write(&map4, m4).unwrap();
    let (ok, s) = carvib(&[
        "compare",
        uff.to_str().unwrap(),
        "scenes/shaker.toml",
        "--map",
        map4.to_str().unwrap(),
        "--out",
        d.join("x").to_str().unwrap(),
    ]);
    assert!(!ok && s.contains("Pa") && s.contains("m/s^2/N"), "{s}");
    assert!(!d.join("x").exists());
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn export_uff_round_trips_through_compare() {
    let d = tmp("export");
    let lin = d.join("lin");
    let (ok, s) = carvib(&[
        "frf",
        "--linear",
        "scenes/shaker.toml",
        "--out",
        lin.to_str().unwrap(),
    ]);
    assert!(ok, "{s}");
    let json = lin.join("frf.json");
    for binary in [false, true] {
        let uff = d.join(if binary { "b.uff" } else { "a.uff" });
        let mut args = vec![
            "export",
            "uff",
            json.to_str().unwrap(),
            "--out",
            uff.to_str().unwrap(),
        ];
        if binary {
            args.push("--binary");
        }
        let (ok, s) = carvib(&args);
        assert!(ok, "{s}");
        let file = read_uff(&uff).unwrap();
        let set = read_frf_json(&json).unwrap();
        assert_eq!(file.functions.len(), set.channels.len());
        for (r, c) in file.functions.iter().zip(&set.channels) {
            assert_eq!(r.name(), Some(c.name.as_str()));
            assert_eq!(r.binary, binary);
            let tol = if binary { 0.0 } else { 1e-11 };
            for (a, b) in r.data.iter().zip(c.values()) {
                assert!(
                    (a - b).norm() <= tol * b.norm().max(1e-30),
                    "{} {a} {b}",
                    c.name
                );
            }
        }
        // by name, no map
        let out = d.join(if binary { "cmp_b" } else { "cmp_a" });
        let (ok, s) = carvib(&[
            "compare",
            uff.to_str().unwrap(),
            json.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ]);
        assert!(ok, "{s}");
        let c = compare_json(&out);
        assert!(c["pairs"].as_array().unwrap().len() >= 10);
        assert!(c["pairs"]
            .as_array()
            .unwrap()
            .iter()
            .all(|p| f(p, "mac") > 0.999 && f(p, "df_hz").abs() < 1e-6));
    }
    // a malformed measurement: error names the line, nothing written
    let bad = d.join("bad.uff");
    let t = std::fs::read_to_string(d.join("a.uff")).unwrap();
    let lines: Vec<&str> = t.lines().collect();
    let mut l2 = lines.clone();
    l2[20] = "  not-a-number";
    std::fs::write(&bad, l2.join("\n") + "\n").unwrap();
    let out = d.join("cmp_bad");
    let (ok, s) = carvib(&[
        "compare",
        bad.to_str().unwrap(),
        json.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(!ok && s.contains("UFF line 21"), "{s}");
    assert!(!out.exists());
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn csv_measurement_by_name() {
    let d = tmp("csv");
    let lin = d.join("lin");
    let (ok, s) = carvib(&[
        "frf",
        "--linear",
        "scenes/shaker.toml",
        "--out",
        lin.to_str().unwrap(),
    ]);
    assert!(ok, "{s}");
    // carvib's own frf.csv layout, in g: keep only _mag/_phase_deg columns of two channels
    let set = read_frf_json(lin.join("frf.json")).unwrap();
    let mut csv = String::from("# unit: g/N\nfrequency_hz");
    let chans: Vec<_> = set.channels.iter().collect();
    for c in &chans {
        csv.push_str(&format!(",{0}_mag,{0}_phase_deg", c.name));
    }
    csv.push('\n');
    for k in 0..chans[0].frequency_hz.len() {
        csv.push_str(&format!("{}", chans[0].frequency_hz[k]));
        for c in &chans {
            let h = Complex64::new(c.re[k], c.im[k]) / 9.80665;
            csv.push_str(&format!(",{:e},{}", h.norm(), h.arg().to_degrees()));
        }
        csv.push('\n');
    }
    let p = d.join("measured.csv");
    std::fs::write(&p, csv).unwrap();
    let out = d.join("cmp");
    let (ok, s) = carvib(&[
        "compare",
        p.to_str().unwrap(),
        "scenes/shaker.toml",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(ok, "{s}");
    let c = compare_json(&out);
    assert!(c["pairs"].as_array().unwrap().len() >= 10, "{s}");
    for p in c["pairs"].as_array().unwrap() {
        assert!(
            f(p, "mac") > 0.999 && f(p, "df_percent").abs() < 1e-3,
            "{p}"
        );
    }
    for a in c["amplitudes"].as_array().unwrap() {
        assert!(
            (f(a, "model_percent_of_test") - 100.0).abs() < 0.01 || f(a, "test_abs_imag") < 1e-9,
            "{a}"
        );
    }
    let _ = std::fs::remove_dir_all(&d);
}
