//! The drive rig end to end (carvib_rig::run_scenario): steady rolling on a level road
//! against the tyre's own Magic Formula and without heading drift, the cross-check with
//! the four-post rig on the same ISO 8608 road, the cleat test, reproducibility, and the
//! errors of a drive that cannot be run. Numbers and their reasons: docs/driving.md.
mod common;

use carvib_rig::{run_scenario, RunOptions};
use std::path::{Path, PathBuf};

fn scenes() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../scenes")
        .canonicalize()
        .unwrap()
}

/// A scratch folder, removed when the test ends (tests/common).
fn tmp(name: &str) -> common::TempDir {
    common::TempDir::new("carvib-drive", name)
}

/// A shipped scenario with its text edited (`(from, to)` replacements, each must apply),
/// written next to a copy of nothing: the model path is made absolute.
fn scenario(file: &str, edits: &[(&str, &str)], dir: &Path) -> carvib_model::Scenario {
    let mut text = std::fs::read_to_string(scenes().join(file)).unwrap();
    text = text.replace(
        "model = \"vehicle.toml\"",
        &format!("model = \"{}\"", scenes().join("vehicle.toml").display()),
    );
    for (a, b) in edits {
        assert!(text.contains(a), "{file}: `{a}` not found");
        text = text.replacen(a, b, 1);
    }
    let p = dir.join(file);
    std::fs::write(&p, text).unwrap();
    carvib_model::load_scenario(&p).unwrap()
}

fn run(sc: &carvib_model::Scenario, out: &Path) -> serde_json::Value {
    let opts = RunOptions {
        start_time_ns: Some(1_700_000_000_000_000_000),
        ..Default::default()
    };
    run_scenario(sc, out, &opts, &|_| {}).unwrap();
    let p = out.join("drive.json");
    if p.exists() {
        serde_json::from_str(&std::fs::read_to_string(p).unwrap()).unwrap()
    } else {
        serde_json::Value::Null
    }
}

/// Band sums of one PSD column of `psd.csv` over [lo, hi) Hz.
fn psd_band(dir: &Path, column: &str, lo: f64, hi: f64) -> f64 {
    let text = std::fs::read_to_string(dir.join("psd.csv")).unwrap();
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let c = header
        .iter()
        .position(|h| h.starts_with(column))
        .unwrap_or_else(|| panic!("no column {column} in {header:?}"));
    lines
        .map(|l| {
            l.split(',')
                .map(|x| x.parse::<f64>().unwrap())
                .collect::<Vec<_>>()
        })
        .filter(|r| r[0] >= lo && r[0] < hi)
        .map(|r| r[c])
        .sum()
}

/// The floor driver z PSDs of both runs on one log axis, 0.5–25 Hz.
fn psd_plot(drive: &Path, posts: &Path, to: &Path) {
    let read = |d: &Path| -> (Vec<f64>, Vec<carvib_signal::Complex64>) {
        let text = std::fs::read_to_string(d.join("psd.csv")).unwrap();
        let mut lines = text.lines();
        let h: Vec<&str> = lines.next().unwrap().split(',').collect();
        let c = h
            .iter()
            .position(|x| x.starts_with("floor_driver_z"))
            .unwrap();
        lines
            .map(|l| {
                l.split(',')
                    .map(|x| x.parse::<f64>().unwrap())
                    .collect::<Vec<_>>()
            })
            .filter(|r| r[0] >= 0.5 && r[0] <= 25.0)
            .map(|r| (r[0], carvib_signal::Complex64::new(r[c], 0.0)))
            .unzip()
    };
    let (f1, v1) = read(drive);
    let (f2, v2) = read(posts);
    let series = [
        carvib_plot::Series::new("drive, 80 km/h", f1, v1),
        carvib_plot::Series::new("four-post rig, same road", f2, v2),
    ];
    let opts = carvib_plot::PlotOptions {
        title: "Floor (driver) vertical acceleration PSD, ISO 8608 class B, identical tracks"
            .into(),
        unit: "(m/s²)²/Hz".into(),
        mag_decades: 3.0,
        ..Default::default()
    };
    carvib_plot::plot_magnitude(to, &series, &opts).unwrap();
}

/// The steady-rolling checks of a level-road drive at 80 km/h with `axle` driven for
/// `seconds`: the driven wheels' slip is the one at which the tyre's own steady Fx(κ)
/// balances the free-rolling wheels' rolling resistance (their moment balance My/R_l),
/// within 2 %; the free-rolling wheels run at that resistance only; the speed is held.
fn level_drive(axle: &str, seconds: f64, dir: &Path) -> serde_json::Value {
    let duration = format!("duration = {seconds}");
    let driven = format!("driven_axle = \"{axle}\"");
    let sc = scenario(
        "drive_cleat.toml",
        &[
            ("speed = 20.0", "speed = 80.0"),
            ("driven_axle = \"rear\"", &driven),
            ("duration = 6.0", &duration),
            ("kind = \"cleat\"", "kind = \"flat\""),
            ("height = 0.02 ", "# "),
            ("length = 0.02 ", "# "),
            ("at = 16.0 ", "# "),
            ("track = \"both\"", "# both"),
        ],
        dir,
    );
    let j = run(&sc, &dir.join(axle));
    let v = 80.0 / 3.6;
    assert!((j["speed_mean_mps"].as_f64().unwrap() - v).abs() < 0.002 * v);
    let prefix = if axle == "rear" { 'r' } else { 'f' };
    for t in j["tyres"].as_array().unwrap() {
        let (k, kmf) = (
            t["kappa"].as_f64().unwrap(),
            t["kappa_mf"].as_f64().unwrap(),
        );
        eprintln!(
            "{axle} drive, {}: driven {} κ {k:+.4e}, κ MF {kmf:+.4e}, Fx {} N (required {})",
            t["tyre"], t["driven"], t["fx_n"], t["fx_required_n"]
        );
        assert!(
            (k - kmf).abs() <= 0.02 * kmf.abs(),
            "{axle} drive, {}: κ {k} vs {kmf}",
            t["tyre"]
        );
        let driven = t["driven"].as_bool().unwrap();
        assert_eq!(driven, t["tyre"].as_str().unwrap().starts_with(prefix));
        // Free-rolling wheels brake (rolling resistance), driven ones push.
        assert_eq!(k > 0.0, driven);
    }
    j
}

/// Rear drive for 60 s on a level road: the steady slips as [`level_drive`] says, and the
/// car runs straight (|y| < 1 mm, |yaw| < 1e-4 rad); front drive the same for 20 s.
#[test]
fn steady_driving_on_a_level_road_matches_the_tyre_and_runs_straight() {
    let dir = tmp("flat");
    let j = level_drive("rear", 60.0, &dir);
    let (y, yaw) = (
        j["max_lateral_m"].as_f64().unwrap(),
        j["max_yaw_rad"].as_f64().unwrap(),
    );
    eprintln!("drift over 60 s: |y| {y:.2e} m, |yaw| {yaw:.2e} rad");
    assert!(y < 1e-3 && yaw < 1e-4, "drift {y} m, {yaw} rad");
    // A level road has no FRF reference: the report says so and no FRF files exist.
    assert!(!dir.join("rear/frf.json").exists());
    assert!(dir.join("rear/psd.csv").exists() && dir.join("rear/comfort.json").exists());
    level_drive("front", 20.0, &dir);
    let _ = std::fs::remove_dir_all(&dir);
}

/// The same ISO 8608 profile (identical tracks: heave and pitch) driven at 80 km/h and
/// played into the four-post rig, rear delayed by wheelbase/speed: the vertical body PSDs
/// agree within 15 % band by band from 1 to 14 Hz and 16 to 20 Hz (at this speed only:
/// the sweep in docs/driving.md). Between 14 and 16 Hz the lightly damped engine pitch
/// mode (15.3 Hz, ζ 0.65 % on the standing car) responds differently: rolling adds slip
/// damping, and the road slope's fore–aft force (the tilted contact normal, absent on
/// posts) adds an input whose phase between the axles is ωL/V — so the ratio depends on
/// speed: 0.63–0.72 at 80 km/h, above 1 at 100 km/h
/// (`the_15_hz_band_ratio_changes_side_with_speed`).
#[test]
fn the_drive_and_the_four_post_rig_agree_on_the_same_road() {
    let dir = tmp("cross");
    let drive = scenario(
        "drive_iso8608.toml",
        &[
            ("tracks = \"independent\"", "tracks = \"identical\""),
            ("duration = 60.0", "duration = 40.0"),
        ],
        &dir,
    );
    let posts = scenario(
        "four_post_iso8608.toml",
        &[
            ("tracks = \"independent\"", "tracks = \"identical\""),
            ("duration = 60.0", "duration = 40.0"),
        ],
        &dir,
    );
    let (dd, dp) = (dir.join("drive"), dir.join("posts"));
    run(&drive, &dd);
    run(&posts, &dp);
    if let Ok(to) = std::env::var("CARVIB_WRITE_DOC_PLOTS") {
        // docs/img/drive_vs_four_post_psd.png: CARVIB_WRITE_DOC_PLOTS=docs/img
        psd_plot(&dd, &dp, &Path::new(&to).join("drive_vs_four_post_psd.png"));
    }
    for ch in [
        "floor_driver_z",
        "floor_rear_seat_z",
        "body_front_left",
        "body_rear_left",
    ] {
        for (lo, hi) in [
            (1.0, 2.0),
            (2.0, 4.0),
            (4.0, 8.0),
            (8.0, 14.0),
            (16.0, 20.0),
        ] {
            let r = psd_band(&dd, ch, lo, hi) / psd_band(&dp, ch, lo, hi);
            eprintln!("{ch} {lo}-{hi} Hz: drive/four-post {r:.3}");
            assert!((r - 1.0).abs() < 0.15, "{ch} {lo}-{hi} Hz: ratio {r}");
        }
        let r = psd_band(&dd, ch, 14.0, 16.0) / psd_band(&dp, ch, 14.0, 16.0);
        eprintln!("{ch} 14-16 Hz (engine pitch): {r:.3}");
        assert!(
            r < 1.0,
            "{ch}: at 80 km/h the drive has less at 15 Hz ({r})"
        );
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// The same cross-check at 100 km/h: between 14 and 16 Hz the drive now has *more* than
/// the four-post rig on every body sensor (measured 1.06–1.11, against 0.63–0.72 at
/// 80 km/h) — the band ratio is not a fixed damping effect of rolling but changes with
/// speed (the sweep over 40–150 km/h is in docs/driving.md).
#[test]
fn the_15_hz_band_ratio_changes_side_with_speed() {
    let dir = tmp("cross100");
    let edits = [
        ("tracks = \"independent\"", "tracks = \"identical\""),
        ("duration = 60.0", "duration = 40.0"),
        ("speed = 80.0", "speed = 100.0"),
    ];
    let drive = scenario("drive_iso8608.toml", &edits, &dir);
    let posts = scenario("four_post_iso8608.toml", &edits, &dir);
    let (dd, dp) = (dir.join("drive"), dir.join("posts"));
    run(&drive, &dd);
    run(&posts, &dp);
    for ch in [
        "floor_driver_z",
        "floor_rear_seat_z",
        "body_front_left",
        "body_rear_left",
    ] {
        let r = psd_band(&dd, ch, 14.0, 16.0) / psd_band(&dp, ch, 14.0, 16.0);
        eprintln!("{ch} 14-16 Hz at 100 km/h: drive/four-post {r:.3}");
        assert!(
            r > 1.0,
            "{ch}: at 100 km/h the drive has more at 15 Hz ({r})"
        );
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// 20 km/h over a 20 mm cleat: the wheel centre is hit (vertical force up by more than
/// 25 % of the static load, and pushed back by at least the static load times the
/// enveloped edge slope h/footprint), the response is bounded (< 3 × static) and has
/// rung down at the end; the run is reproducible to the byte.
#[test]
fn the_cleat_test_is_bounded_and_reproducible() {
    let dir = tmp("cleat");
    let sc = scenario("drive_cleat.toml", &[], &dir);
    let j = run(&sc, &dir.join("a"));
    for o in j["obstacle"].as_array().unwrap() {
        let f0 = o["fz_before_n"].as_f64().unwrap();
        let fmax = o["fz_max_n"].as_f64().unwrap();
        let back = -o["fx_min_n"].as_f64().unwrap();
        eprintln!(
            "{}: Fz {f0:.0} → {fmax:.0} N, pushed back {back:.0} N",
            o["tyre"]
        );
        assert!(
            fmax > 1.25 * f0 && fmax < 3.0 * f0,
            "{}: Fz max {fmax}",
            o["tyre"]
        );
        assert!(
            back > f0 * 0.02 / 0.155,
            "{}: pushed back {back} N",
            o["tyre"]
        );
        assert!(o["fz_tail_n"].as_f64().unwrap() < 0.05 * f0);
    }
    assert!(dir.join("a/obstacle.svg").exists());
    // The sign of the slope's push, independent of the extremes above (both edges give
    // one of each): the first clear change of the front wheel's longitudinal force when it
    // reaches the cleat's rising edge is rearward.
    let rec = carvib_record::read_recording(
        &dir.join("a/recording.mcap"),
        Some(&["/tyre/fl/wheel_force_longitudinal"]),
    )
    .unwrap();
    let x = &rec.channels[0].values;
    let before = x[2000];
    let first = x[2000..]
        .iter()
        .find(|f| (*f - before).abs() > 100.0)
        .expect("the cleat is felt");
    eprintln!(
        "front wheel: first change at the cleat {:+.0} N",
        first - before
    );
    assert!(first < &before, "the rising edge pushes the wheel back");
    run(&sc, &dir.join("b"));
    let bytes = |p: &str| std::fs::read(dir.join(p).join("recording.mcap")).unwrap();
    assert!(bytes("a") == bytes("b"), "same scenario, same recording");
    let _ = std::fs::remove_dir_all(&dir);
}

/// An obstacle the car reaches during the settling time is refused, naming the key.
#[test]
fn an_obstacle_inside_the_settling_time_is_refused() {
    let dir = tmp("early");
    let sc = scenario("drive_cleat.toml", &[("at = 16.0 ", "at = 2.0 ")], &dir);
    let e = match run_scenario(&sc, &dir.join("o"), &RunOptions::default(), &|_| {}) {
        Err(e) => e.to_string(),
        Ok(_) => panic!("accepted"),
    };
    assert!(e.contains("drive.road.at") && e.contains("settling"), "{e}");
    let _ = std::fs::remove_dir_all(&dir);
}

/// A measured profile (CSV: distance from the front axle's start, left, right) holding
/// the random road's own samples gives the tyres the same road as the random road at the
/// same times — the distance bookkeeping of both road kinds (the random road starts under
/// the rear axle, the table under the front one) and the table's resampling agree.
#[test]
fn a_measured_profile_of_the_random_road_is_the_same_road() {
    use carvib_signal::road::{generate_road, RoadOptions, Track, TrackCoupling};
    let dir = tmp("table");
    let random = scenario(
        "drive_iso8608.toml",
        &[("duration = 60.0", "duration = 10.0")],
        &dir,
    );
    // The rig's profile: the same options (crates/carvib-rig/src/drive.rs).
    let (v, wheelbase) = (80.0 / 3.6, 2.495);
    let p = generate_road(&RoadOptions {
        class: "B".parse().unwrap(),
        length_m: v * 10.0 + wheelbase + 1.0,
        dx_m: 0.02,
        n_lo: 0.011,
        n_hi: 2.83,
        coupling: TrackCoupling::Independent,
        seed: 1,
    })
    .unwrap();
    // Sampled finer than the profile (its knots are 0.02 m apart, the wheelbase is not a
    // multiple of that): the table's linear interpolation then differs from the profile's
    // by the curvature over 2.5 mm only.
    let dx = 0.0025;
    let mut csv =
        String::from("# the random road from under the front axle on\ndistance, left, right\n");
    let n = ((p.end_m() - wheelbase) / dx) as usize;
    for i in 0..n {
        let d = i as f64 * dx;
        let (l, r) = (
            p.height(Track::Left, d + wheelbase),
            p.height(Track::Right, d + wheelbase),
        );
        csv += &format!("{d}, {l:e}, {r:e}\n");
    }
    std::fs::write(dir.join("profile.csv"), csv).unwrap();
    let table = scenario(
        "drive_iso8608.toml",
        &[
            ("duration = 60.0", "duration = 9.0"),
            (
                "kind = \"iso8608\"",
                "kind = \"table\"\nfile = \"profile.csv\"",
            ),
            ("class = \"B\"", "# B"),
            ("tracks = \"independent\"", "# independent"),
            ("band = [0.011, 2.83]", "# band"),
        ],
        &dir,
    );
    let one = |sc: &carvib_model::Scenario, out: &str| {
        let o = RunOptions {
            rig: carvib_rig::RigOptions {
                threads: 1,
                ..Default::default()
            },
            ..Default::default()
        };
        run_scenario(sc, &dir.join(out), &o, &|_| {}).unwrap();
        carvib_record::read_recording(
            &dir.join(out).join("recording.mcap"),
            Some(&["/tyre/fl/road_height", "/tyre/rr/road_height"]),
        )
        .unwrap()
    };
    let (a, b) = (one(&random, "random"), one(&table, "table"));
    for c in 0..2 {
        let (x, y) = (&a.channels[c].values, &b.channels[c].values);
        let n = y.len().min(x.len());
        let (mut worst, mut size) = (0.0f64, 0.0f64);
        for k in 2000..n {
            worst = worst.max((x[k] - y[k]).abs());
            size = size.max(x[k].abs());
        }
        eprintln!(
            "{}: largest difference {worst:.2e} m of {size:.2e} m",
            a.channels[c].topic
        );
        assert!(
            size > 1e-3 && worst < 5e-3 * size,
            "{}: {worst} m",
            a.channels[c].topic
        );
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// The 3D view travels with the car: on a drive split into two blocks (two cores), the
/// second starting from the design position further along the road, every body frame and
/// the camera frame move on at the speed across the block boundary (no jump back to the
/// road's start), and the car stays over its wheels' road (frame x ≈ design x − v·t).
#[test]
fn the_3d_view_travels_with_the_car_across_blocks() {
    let dir = tmp("view");
    let sc = scenario(
        "drive_iso8608.toml",
        &[("duration = 60.0", "duration = 20.0")],
        &dir,
    );
    let o = RunOptions {
        rig: carvib_rig::RigOptions {
            threads: 2,
            ..Default::default()
        },
        ..Default::default()
    };
    let out = run_scenario(&sc, &dir.join("o"), &o, &|_| {}).unwrap();
    assert_eq!(out.stats.blocks, 2, "two blocks");
    let frames = carvib_record::read_frames(&out.recording).unwrap();
    let v = 80.0 / 3.6;
    let m = &sc.model;
    let t0 = frames[0].log_time_ns;
    let mut worst = 0.0f64;
    for f in &frames {
        let t = (f.log_time_ns - t0) as f64 * 1e-9 + 1e-3; // first pose after step 0
        for (name, p) in &f.poses {
            // The drawn (magnified) frames in `world`; the true ones hang in the tree.
            let Some(b) = name
                .strip_prefix(carvib_rig::MAGNIFIED)
                .and_then(|n| m.body_index(n))
            else {
                continue;
            };
            let want = m.bodies[b].cog.x - v * t;
            worst = worst.max((p.translation[0] - want).abs());
        }
    }
    eprintln!("largest |x − (x0 − v·t)| of a body frame: {worst:.3} m");
    assert!(worst < 0.5, "frames off the travelling car by {worst} m");
    let _ = std::fs::remove_dir_all(&dir);
}

/// `drive.enveloping = "cam"` (tandem elliptical cams) against the basic moving average
/// on the 20 mm × 20 mm cleat: the cams follow a cleat shorter than the footprint much
/// more (the moving average spreads 20 mm over 151 mm: 2.6 mm; one cam rides up to the
/// full 20 mm), so the vertical peak and the longitudinal dip and rise are larger; the
/// front wheel is first pushed back, then forward; bounded and rung down (energy
/// bounded: no growth after the hit).
#[test]
fn cam_enveloping_over_the_cleat_differs_from_basic_and_stays_bounded() {
    let dir = tmp("cleat_cam");
    std::fs::create_dir_all(dir.join("c")).unwrap();
    let basic = run(&scenario("drive_cleat.toml", &[], &dir), &dir.join("basic"));
    // the shipped cleat scene with the cams (no second scene file to keep in step)
    let sc = scenario(
        "drive_cleat.toml",
        &[(
            "driven_axle = \"rear\"",
            "driven_axle = \"rear\"\nenveloping = \"cam\"",
        )],
        &dir.join("c"),
    );
    assert_eq!(
        match &sc.rig {
            carvib_model::Rig::Drive(d) => d.enveloping,
            _ => panic!("a drive"),
        },
        carvib_model::Enveloping::Cam
    );
    let cam = run(&sc, &dir.join("cam"));
    for (b, c) in basic["obstacle"]
        .as_array()
        .unwrap()
        .iter()
        .zip(cam["obstacle"].as_array().unwrap())
    {
        let g = |o: &serde_json::Value, k: &str| o[k].as_f64().unwrap();
        let f0 = g(c, "fz_before_n");
        eprintln!(
            "{}: basic Fz max {:.0} N, Fx {:.0}..{:.0} N; cam Fz max {:.0} N, Fx {:.0}..{:.0} N",
            c["tyre"],
            g(b, "fz_max_n"),
            g(b, "fx_min_n"),
            g(b, "fx_max_n"),
            g(c, "fz_max_n"),
            g(c, "fx_min_n"),
            g(c, "fx_max_n")
        );
        assert_eq!(g(b, "fz_before_n"), f0, "same car before the cleat");
        assert!(g(c, "fz_max_n") > g(b, "fz_max_n") + 500.0, "{}", c["tyre"]);
        assert!(g(c, "fx_min_n") < g(b, "fx_min_n") - 200.0, "{}", c["tyre"]);
        assert!(g(c, "fx_max_n") > 0.5 * f0 * 0.02 / 0.155, "{}", c["tyre"]);
        assert!(g(c, "fz_max_n") < 3.0 * f0 && g(c, "fz_min_n") > 0.0);
        assert!(
            g(c, "fz_tail_n") < 0.05 * f0,
            "{}: still ringing",
            c["tyre"]
        );
    }
    let rec = carvib_record::read_recording(
        &dir.join("cam/recording.mcap"),
        Some(&["/tyre/fl/wheel_force_longitudinal"]),
    )
    .unwrap();
    let x = &rec.channels[0].values;
    let before = x[2000];
    let first = x[2000..]
        .iter()
        .find(|f| (*f - before).abs() > 100.0)
        .expect("the cleat is felt");
    assert!(
        first < &before,
        "the cams' rising slope pushes the wheel back first"
    );
    assert!(std::fs::read_to_string(dir.join("cam/report.md"))
        .unwrap()
        .contains("tandem elliptical-cam enveloping"));
    let _ = std::fs::remove_dir_all(&dir);
}
