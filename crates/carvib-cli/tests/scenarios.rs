//! End-to-end scenario tests through the `carvib` binary: stick-slip from the friction
//! model alone, reproducibility, and bad input stopped before simulating.

use std::path::{Path, PathBuf};
use std::process::Command;

fn carvib() -> Command {
    Command::new(env!("CARGO_BIN_EXE_carvib"))
}

fn scenes() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../scenes")
        .canonicalize()
        .unwrap()
}

fn tmpdir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("carvib-test-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn run_ok(args: &[&str]) -> String {
    let out = carvib().args(args).output().unwrap();
    assert!(
        out.status.success(),
        "carvib {args:?} failed:\n{}\n{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout).into_owned()
}

fn run_err(args: &[&str]) -> String {
    let out = carvib().args(args).output().unwrap();
    assert!(!out.status.success(), "carvib {args:?} should have failed");
    String::from_utf8_lossy(&out.stderr).into_owned()
}

/// Mean of a 0/1 channel.
fn stuck_fraction(rec: &carvib_record::Recording, topic: &str) -> f64 {
    let c = rec
        .channel(topic)
        .unwrap_or_else(|| panic!("no channel {topic}"));
    c.values.iter().sum::<f64>() / c.values.len() as f64
}

/// A short hydropuls scenario (nine frequencies: enough to run on two threads) on the
/// real vehicle model.
fn short_hydropuls(dir: &Path) -> PathBuf {
    let p = dir.join("hydropuls_short.toml");
    std::fs::write(
        &p,
        format!(
            r#"model = "{}"
[hydropuls]
left = "fl"
right = "fr"
amplitude = 1.0e-3
start = 8.0
stop = 12.0
step = 0.5
settle_time = 0.2
settle_cycles = 2.0
measure_cycles = 3.0
measure_time = 0.1
[analysis]
friction = "sliding"
"#,
            scenes().join("vehicle.toml").display()
        ),
    )
    .unwrap();
    p
}

#[test]
fn shaker_sticks_and_hydropuls_slides_from_the_friction_model_alone() {
    let d = tmpdir("stick");
    let out = d.join("shaker");
    run_ok(&[
        "run",
        scenes().join("shaker.toml").to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--duration",
        "3",
        "-q",
    ]);
    let rec = carvib_record::read_recording(&out.join("recording.mcap"), None).unwrap();
    for s in ["fr", "fl", "rr", "rl"] {
        let f = stuck_fraction(&rec, &format!("/friction/suspension_{s}/stuck"));
        assert!(
            f > 0.999,
            "shaker: strut {s} should stay stuck, stuck {:.1} %",
            100.0 * f
        );
    }
    let sc = short_hydropuls(&d);
    let out = d.join("hydro");
    run_ok(&[
        "run",
        sc.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "-q",
    ]);
    let rec = carvib_record::read_recording(&out.join("recording.mcap"), None).unwrap();
    for s in ["fr", "fl"] {
        let f = stuck_fraction(&rec, &format!("/friction/suspension_{s}/stuck"));
        assert!(
            f < 0.7,
            "hydropuls: excited strut {s} should slide most of the time, stuck {:.1} %",
            100.0 * f
        );
    }
    let report = std::fs::read_to_string(out.join("report.md")).unwrap();
    assert!(
        report.contains("time stuck"),
        "the report shows the stuck fractions"
    );
    // The recorded friction force (from the strut's impulse balance, independent of the
    // friction bound Rapier was given) must be the Coulomb law: opposing the sliding
    // velocity at the 90 N sliding level (120 N on the first step of a slide, when the
    // breakaway bound still holds), never above the 120 N breakaway level while stuck.
    let ch = |k: &str| {
        rec.channel(&format!("/friction/suspension_fl/{k}"))
            .unwrap()
            .values
            .clone()
    };
    let (stuck, vel, force) = (ch("stuck"), ch("velocity"), ch("force"));
    let mut sliding = 0;
    for i in 0..stuck.len() {
        if stuck[i] < 0.5 && vel[i].abs() > 1e-3 {
            sliding += 1;
            assert!(
                force[i] * vel[i] < 0.0,
                "friction force {} N does not oppose the sliding velocity {} m/s",
                force[i],
                vel[i]
            );
            assert!(
                force[i].abs() > 89.0 && force[i].abs() < 121.0,
                "sliding friction {} N, expected 90 N (120 N at breakaway)",
                force[i]
            );
        } else if stuck[i] > 0.5 {
            assert!(
                force[i].abs() < 121.0,
                "stuck friction {} N above the 120 N breakaway level",
                force[i]
            );
        }
    }
    assert!(
        sliding > 100,
        "the excited strut slides ({sliding} samples)"
    );
}

#[test]
fn same_scenario_and_seed_give_the_same_recording() {
    let d = tmpdir("repro");
    let sc = scenes().join("biw_shaker.toml");
    let (a, b) = (d.join("a"), d.join("b"));
    for o in [&a, &b] {
        run_ok(&[
            "run",
            sc.to_str().unwrap(),
            "--out",
            o.to_str().unwrap(),
            "--duration",
            "3",
            "--start-time",
            "2026-12-17T09:30:00Z",
            "-q",
        ]);
    }
    let ra = carvib_record::read_recording(&a.join("recording.mcap"), None).unwrap();
    let rb = carvib_record::read_recording(&b.join("recording.mcap"), None).unwrap();
    assert_eq!(ra.channels.len(), rb.channels.len());
    for (x, y) in ra.channels.iter().zip(&rb.channels) {
        assert_eq!(x.topic, y.topic);
        assert_eq!(x.values, y.values, "{} differs between runs", x.topic);
    }
    // ... and the files are byte-identical (summary records in ID order).
    assert_eq!(
        std::fs::read(a.join("recording.mcap")).unwrap(),
        std::fs::read(b.join("recording.mcap")).unwrap()
    );
    // A duration that leaves no data after the settling time is an error, not a silently
    // shortened settle.
    let e = run_err(&[
        "run",
        sc.to_str().unwrap(),
        "--out",
        d.join("short").to_str().unwrap(),
        "--duration",
        "1.5",
        "-q",
    ]);
    assert!(
        e.contains("settling") && e.contains("scenario.settle"),
        "{e}"
    );
    // A different seed gives a different excitation.
    let c = d.join("c");
    run_ok(&[
        "run",
        sc.to_str().unwrap(),
        "--out",
        c.to_str().unwrap(),
        "--duration",
        "3",
        "--seed",
        "7",
        "-q",
    ]);
    let rc = carvib_record::read_recording(&c.join("recording.mcap"), None).unwrap();
    assert_ne!(
        rc.channel("/excitation/shaker_force").unwrap().values,
        ra.channel("/excitation/shaker_force").unwrap().values
    );
    // An existing run is not overwritten without --overwrite.
    let e = run_err(&[
        "run",
        sc.to_str().unwrap(),
        "--out",
        a.to_str().unwrap(),
        "--duration",
        "3",
        "-q",
    ]);
    assert!(e.contains("--overwrite"), "{e}");
}

#[test]
fn bad_scenarios_stop_before_simulating() {
    let d = tmpdir("bad");
    let vehicle = scenes().join("vehicle.toml");
    let case = |name: &str, text: String, expect: &[&str]| {
        let p = d.join(name);
        std::fs::write(&p, text).unwrap();
        let e = run_err(&[
            "run",
            p.to_str().unwrap(),
            "--out",
            d.join("out").to_str().unwrap(),
            "-q",
        ]);
        for x in expect {
            assert!(e.contains(x), "{name}: error should mention `{x}`:\n{e}");
        }
        assert!(
            !d.join("out").join("recording.mcap").exists(),
            "{name}: nothing may be recorded"
        );
    };
    case("missing_model.toml", "model = \"no_such_model.toml\"\n[shaker]\nbody = \"front_body\"\nat = [0,0,0.5]\naxis = \"z\"\nrms = 1.0\nband = [0, 100]\n".into(), &["missing_model.toml", "no_such_model.toml", "does not exist"]);
    let base = format!("model = \"{}\"\n", vehicle.display());
    case("above_nyquist.toml", format!("{base}[shaker]\nbody = \"front_body\"\nat = [-0.823, 0.8905, 0.52]\naxis = \"z\"\nrms = 49.0\nband = [0, 800]\n"), &["shaker.band", "Nyquist"]);
    case("missing_sensor_body.toml", format!("{base}[shaker]\nbody = \"front_body\"\nat = [-0.823, 0.8905, 0.52]\naxis = \"z\"\nrms = 49.0\nband = [0, 100]\n[sensors.x]\nbody = \"roof\"\nat = [0,0,1]\naxis = \"z\"\n"), &["sensors.x.body", "unknown body `roof`"]);
    case("typo.toml", format!("{base}[shaker]\nbody = \"front_body\"\nat = [-0.823, 0.8905, 0.52]\naxis = \"z\"\nrmss = 49.0\nband = [0, 100]\n"), &["typo.toml", "rmss"]);
    case("unit_typo.toml", format!("{base}[shaker]\nbody = \"front_body\"\nat = [-0.823, 0.8905, 0.52]\naxis = \"z\"\nrms = \"49 N\"\nband = [0, 100]\n"), &["unit_typo.toml", "line"]);
    // A model with a missing tyre file.
    let text = std::fs::read_to_string(&vehicle)
        .unwrap()
        .replace("tyres/205_55R16.tir", "tyres/missing.tir");
    let m = d.join("vehicle_bad_tyre.toml");
    std::fs::write(&m, text).unwrap();
    case("bad_tyre.toml", format!("model = \"{}\"\n[shaker]\nbody = \"front_body\"\nat = [-0.823, 0.8905, 0.52]\naxis = \"z\"\nrms = 49.0\nband = [0, 100]\n", m.display()), &["property_file", "missing.tir", "does not exist"]);
}

#[test]
fn modes_json_lists_sorted_modes_for_both_models() {
    for scene in ["biw.toml", "vehicle.toml"] {
        let out = run_ok(&["modes", scenes().join(scene).to_str().unwrap(), "--json"]);
        let v: serde_json::Value = serde_json::from_str(&out).unwrap();
        let modes = v["modes"].as_array().unwrap();
        assert!(modes.len() >= 7);
        let f: Vec<f64> = modes
            .iter()
            .map(|m| m["frequency_hz"].as_f64().unwrap())
            .collect();
        assert!(
            f.windows(2).all(|w| w[0] <= w[1]),
            "{scene}: modes sorted by frequency"
        );
        assert!(modes.iter().all(|m| m["damping_ratio"].is_number()));
    }
}

#[test]
fn frf_export_and_linear_commands_work_on_a_run() {
    let d = tmpdir("frf");
    let out = d.join("run");
    run_ok(&[
        "run",
        scenes().join("biw_shaker.toml").to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--duration",
        "6",
        "-q",
    ]);
    // The run wrote the FRF files itself.
    for f in [
        "frf.json",
        "frf.csv",
        "resonances.json",
        "resonances.md",
        "bode.svg",
        "imag.svg",
        "coherence.svg",
        "report.md",
    ] {
        assert!(out.join(f).is_file(), "run output {f} missing");
    }
    // `carvib frf` on the recording, with an override.
    let frf_dir = d.join("frf");
    run_ok(&[
        "frf",
        out.join("recording.mcap").to_str().unwrap(),
        "--out",
        frf_dir.to_str().unwrap(),
        "--window",
        "hamming",
    ]);
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(frf_dir.join("frf.json")).unwrap()).unwrap();
    let ch = v["channels"].as_array().unwrap();
    assert_eq!(ch.len(), 4, "four BiW accelerometers");
    for c in ch {
        let n = c["frequency_hz"].as_array().unwrap().len();
        assert!(n > 10);
        assert_eq!(c["re"].as_array().unwrap().len(), n);
        assert_eq!(c["im"].as_array().unwrap().len(), n);
        assert_eq!(c["coherence"].as_array().unwrap().len(), n);
        assert!(c["name"].is_string());
    }
    // Existing outputs are not overwritten silently.
    let e = run_err(&[
        "frf",
        out.join("recording.mcap").to_str().unwrap(),
        "--out",
        frf_dir.to_str().unwrap(),
    ]);
    assert!(e.contains("--overwrite"), "{e}");
    // WAV export with its sidecar.
    let wav = d.join("accel.wav");
    run_ok(&[
        "export",
        "wav",
        out.join("recording.mcap").to_str().unwrap(),
        "--out",
        wav.to_str().unwrap(),
    ]);
    assert!(wav.is_file());
    let side: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(carvib_record::sidecar_path(&wav)).unwrap())
            .unwrap();
    assert!(
        side.to_string().contains("front_right"),
        "sidecar names the channels: {side}"
    );
    // Linear FRFs of the shaker and a hydropuls scenario.
    for sc in ["shaker.toml", "hydropuls_front.toml"] {
        let lin = d.join(format!("lin_{sc}"));
        run_ok(&[
            "frf",
            "--linear",
            scenes().join(sc).to_str().unwrap(),
            "--out",
            lin.to_str().unwrap(),
        ]);
        let v: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(lin.join("frf.json")).unwrap()).unwrap();
        assert!(!v["channels"].as_array().unwrap().is_empty(), "{sc}");
        assert!(
            lin.join("bode.svg").is_file() && lin.join("imag.svg").is_file(),
            "{sc}: plots"
        );
    }
}

#[test]
fn two_core_shaker_run_is_reproducible_and_records_two_blocks() {
    let d = tmpdir("two_core");
    let sc = d.join("shaker_short.toml");
    std::fs::write(
        &sc,
        format!(
            "model = \"{}\"\n[scenario]\nsettle = 0.5\n[shaker]\nbody = \"front_body\"\nat = [-0.823, 0.8905, 0.52]\naxis = \"z\"\nrms = 49.0\nband = [0.0, 100.0]\n[analysis]\nresolution = 1.0\naverages = 4\n",
            scenes().join("vehicle.toml").display()
        ),
    )
    .unwrap();
    let (a, b) = (d.join("a"), d.join("b"));
    for o in [&a, &b] {
        run_ok(&[
            "run",
            sc.to_str().unwrap(),
            "--out",
            o.to_str().unwrap(),
            "-q",
        ]);
    }
    let ra = carvib_record::read_recording(&a.join("recording.mcap"), None).unwrap();
    let rb = carvib_record::read_recording(&b.join("recording.mcap"), None).unwrap();
    for (x, y) in ra.channels.iter().zip(&rb.channels) {
        assert_eq!(x.values, y.values, "{} differs between runs", x.topic);
    }
    assert_eq!(
        std::fs::read(a.join("frf.json")).unwrap(),
        std::fs::read(b.join("frf.json")).unwrap()
    );
    if std::thread::available_parallelism()
        .map(|n| n.get())
        .unwrap_or(1)
        > 1
    {
        let settings: serde_json::Value =
            serde_json::from_str(&ra.metadata["carvib.analysis"]["settings"]).unwrap();
        let v: Vec<[f64; 2]> =
            serde_json::from_value(settings["method"]["records"].clone()).unwrap();
        assert_eq!(v.len(), 2, "two independent records");
        let frf: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(a.join("frf.json")).unwrap()).unwrap();
        assert_eq!(
            frf["averages"].as_u64(),
            Some(4),
            "averages of both records together"
        );
    }
}

#[test]
fn time_domain_frf_agrees_with_the_linear_frf_on_the_biw() {
    // A short BiW shaker test (0.25 Hz, 4 averages) against `carvib frf --linear`.
    let d = tmpdir("tvl");
    let sc = d.join("biw_short.toml");
    std::fs::write(
        &sc,
        format!(
            "model = \"{}\"\n[scenario]\nsettle = 1.0\n[shaker]\nbody = \"front\"\nat = [0.033, 0.6, 0.146]\naxis = \"z\"\nrms = 49.0\nband = [0.0, 100.0]\n[analysis]\nresolution = 0.25\naverages = 4\nband = [5.0, 100.0]\n",
            scenes().join("biw.toml").display()
        ),
    )
    .unwrap();
    let run = d.join("run");
    run_ok(&[
        "run",
        sc.to_str().unwrap(),
        "--out",
        run.to_str().unwrap(),
        "-q",
    ]);
    let lin = d.join("lin");
    run_ok(&[
        "frf",
        "--linear",
        sc.to_str().unwrap(),
        "--out",
        lin.to_str().unwrap(),
        "--compare",
        run.join("frf.json").to_str().unwrap(),
    ]);
    let rows: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(lin.join("compare.json")).unwrap()).unwrap();
    let near = |f: f64| -> Vec<&serde_json::Value> {
        rows.as_array()
            .unwrap()
            .iter()
            .filter(|r| (r["f_linear_hz"].as_f64().unwrap_or(0.0) - f).abs() < 0.6)
            .collect()
    };
    // First torsion, ζ 0.32 %: its half-power band (0.2 Hz) is below one 0.25 Hz bin, so
    // only its frequency is comparable here.
    let torsion = near(30.5);
    assert!(
        !torsion.is_empty(),
        "the 30.5 Hz torsion peak is in both FRFs: {rows}"
    );
    for r in torsion {
        let df = r["df_hz"].as_f64().unwrap();
        assert!(
            df.abs() <= 0.3,
            "{}: torsion peak {df:+.3} Hz from the linear FRF",
            r["channel"]
        );
    }
    // Second torsion, ζ 1 % (half-power band ~4 bins): frequency and height.
    let second = near(46.2);
    assert!(!second.is_empty(), "the 46 Hz peak is in both FRFs: {rows}");
    for r in second {
        let df = r["df_hz"].as_f64().unwrap();
        let dm = r["dmag_percent"].as_f64().unwrap();
        assert!(
            df.abs() <= 0.3,
            "{}: 46 Hz peak {df:+.3} Hz from the linear FRF",
            r["channel"]
        );
        assert!(
            dm.abs() < 15.0,
            "{}: 46 Hz peak magnitude {dm:+.1} % off",
            r["channel"]
        );
    }
    // Sign and frame of the accelerometers: the complex FRFs, not only their magnitudes,
    // agree at the 46 Hz peak (phase within 20° on every channel).
    let load = |p: &Path| -> serde_json::Value {
        serde_json::from_str(&std::fs::read_to_string(p).unwrap()).unwrap()
    };
    let (t, l) = (load(&run.join("frf.json")), load(&lin.join("frf.json")));
    for (ct, cl) in t["channels"]
        .as_array()
        .unwrap()
        .iter()
        .zip(l["channels"].as_array().unwrap())
    {
        assert_eq!(ct["name"], cl["name"]);
        let at = |c: &serde_json::Value, f: f64| {
            let fr = c["frequency_hz"].as_array().unwrap();
            let i = (0..fr.len())
                .min_by(|&a, &b| {
                    (fr[a].as_f64().unwrap() - f)
                        .abs()
                        .total_cmp(&(fr[b].as_f64().unwrap() - f).abs())
                })
                .unwrap();
            (c["re"][i].as_f64().unwrap(), c["im"][i].as_f64().unwrap())
        };
        let ((tr, ti), (lr, li)) = (at(ct, 46.2), at(cl, 46.2));
        let dphi = (ti.atan2(tr) - li.atan2(lr) + std::f64::consts::PI)
            .rem_euclid(2.0 * std::f64::consts::PI)
            - std::f64::consts::PI;
        assert!(
            dphi.abs().to_degrees() < 20.0,
            "{}: phase at 46 Hz differs by {:.1} deg",
            ct["name"],
            dphi.to_degrees()
        );
    }
}

#[test]
fn level_sweep_on_the_hydropuls_breaks_the_friction_loose_with_level() {
    let d = tmpdir("levels");
    let sc = short_hydropuls(&d);
    let out = d.join("lv");
    run_ok(&[
        "run",
        sc.to_str().unwrap(),
        "--levels",
        "0.3,1,3",
        "--out",
        out.to_str().unwrap(),
        "-q",
    ]);
    let md = std::fs::read_to_string(out.join("levels.md")).unwrap();
    assert!(md.contains("×0.3") && md.contains("×3"), "{md}");
    // Sliding fraction of the excited (front) struts from each level's recording.
    let sliding: Vec<f64> = ["0.3", "1", "3"]
        .iter()
        .map(|l| {
            let rec = carvib_record::read_recording(
                &out.join(format!("level_{l}")).join("recording.mcap"),
                None,
            )
            .unwrap();
            1.0 - stuck_fraction(&rec, "/friction/suspension_fl/stuck")
        })
        .collect();
    assert!(
        sliding[0] < sliding[1] && sliding[1] < sliding[2],
        "sliding fractions {sliding:?} should rise with the level"
    );
    assert!(sliding[2] > 0.3, "{sliding:?}");
    assert!(out.join("levels_bode.svg").exists());
}

#[test]
fn four_post_road_run_is_reproducible() {
    let d = tmpdir("road");
    let p = d.join("road.toml");
    std::fs::write(
        &p,
        format!(
            "model = \"{}\"\n[scenario]\nseed = 5\nsettle = 0.5\nduration = 6.0\n[four_post.road]\nclass = \"B\"\nspeed = 80.0\n[analysis]\nresolution = 1.0\naverages = 2\nband = [1.0, 30.0]\n",
            scenes().join("vehicle.toml").display()
        ),
    )
    .unwrap();
    let (a, b) = (d.join("a"), d.join("b"));
    for o in [&a, &b] {
        run_ok(&[
            "run",
            p.to_str().unwrap(),
            "--out",
            o.to_str().unwrap(),
            "--start-time",
            "1797500000",
            "-q",
        ]);
    }
    for f in ["frf.json", "comfort.json", "recording.mcap"] {
        assert_eq!(
            std::fs::read(a.join(f)).unwrap(),
            std::fs::read(b.join(f)).unwrap(),
            "{f} differs"
        );
    }
    let comfort: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(a.join("comfort.json")).unwrap()).unwrap();
    assert!(comfort
        .as_array()
        .unwrap()
        .iter()
        .all(|r| r["rms"].as_f64().unwrap() > 0.0));
}

/// The shipped cleat drive through the binary: it runs, says it is response-only, writes
/// the drive's own results and the recording opens with the tyre channels; `carvib frf`
/// on that recording writes the PSDs again and says there is no FRF; a second run into
/// the same folder is refused without `--overwrite`.
#[test]
fn the_cleat_drive_runs_end_to_end() {
    let dir = tmpdir("drive-cleat");
    let out = dir.join("cleat");
    let scene = scenes().join("drive_cleat.toml");
    let o = out.to_str().unwrap();
    let s = run_ok(&["run", scene.to_str().unwrap(), "--out", o]);
    assert!(s.contains("response only, no FRF"), "{s}");
    for f in [
        "recording.mcap",
        "report.md",
        "drive.json",
        "obstacle.svg",
        "psd.csv",
        "comfort.md",
    ] {
        assert!(out.join(f).exists(), "{f} missing");
    }
    assert!(!out.join("frf.json").exists());
    let rec = carvib_record::read_recording(
        &out.join("recording.mcap"),
        Some(&["/tyre/fl/fz", "/drive/speed"]),
    )
    .unwrap();
    let v = &rec.channel("/drive/speed").unwrap().values;
    assert!(v.iter().all(|x| (x - 20.0 / 3.6).abs() < 0.1), "speed held");
    let report = std::fs::read_to_string(out.join("report.md")).unwrap();
    assert!(
        report.contains("## Driving") && report.contains("No FRFs"),
        "{report}"
    );
    let f = run_ok(&[
        "frf",
        out.join("recording.mcap").to_str().unwrap(),
        "--out",
        dir.join("frf").to_str().unwrap(),
    ]);
    assert!(f.contains("response-only recording (no FRF)"), "{f}");
    assert!(dir.join("frf/psd.csv").exists());
    let e = run_err(&["run", scene.to_str().unwrap(), "--out", o]);
    assert!(e.contains("--overwrite"), "{e}");
    let _ = std::fs::remove_dir_all(&dir);
}
