//! The `[drive]` scenario section: each road kind, its defaults, and every error naming
//! the file, the key and its line (or, inside a profile CSV, the CSV and its line).

use carvib_model::{
    load_scenario, Axle, DriveRoad, DriveTest, FrictionMode, Located, ModelError, Rig, Tracks,
};
use carvib_signal::road::{Obstacle, Track};
use std::path::PathBuf;

fn dir() -> PathBuf {
    static CLEANUP: std::sync::Once = std::sync::Once::new();
    let d = std::env::temp_dir().join(format!("carvib-drive-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    // One folder for the whole test process (the tests share it): removed at exit.
    CLEANUP.call_once(|| unsafe {
        atexit(remove_dir);
    });
    d
}

extern "C" {
    fn atexit(f: extern "C" fn()) -> std::ffi::c_int;
}

extern "C" fn remove_dir() {
    let d = std::env::temp_dir().join(format!("carvib-drive-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(d);
}

fn write(name: &str, text: &str) -> PathBuf {
    let p = dir().join(name);
    std::fs::write(&p, text).unwrap();
    p
}

fn model_line() -> String {
    let m = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../scenes/vehicle.toml");
    format!("model = \"{}\"\n", m.canonicalize().unwrap().display())
}

/// A drive scenario: `[scenario]` with `duration`, `[analysis]`, then `drive` (the
/// `[drive]` and `[drive.road]` tables).
fn scenario(duration: &str, drive: &str) -> String {
    format!(
        "{}\n[scenario]\nsettle = 2\n{duration}\n\n[analysis]\nresolution = 1.0\n\n{drive}",
        model_line()
    )
}

fn drive_of(name: &str, text: &str) -> DriveTest {
    let sc = load_scenario(&write(name, text)).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(sc.analysis.friction, FrictionMode::Sliding);
    match sc.rig {
        Rig::Drive(d) => d,
        r => panic!("expected a drive, found {r:?}"),
    }
}

fn err_of(name: &str, text: &str) -> ModelError {
    let p = write(name, text);
    let e = load_scenario(&p).expect_err("must fail");
    assert_eq!(
        e.file(),
        Some(p.as_path()),
        "error must name the scenario file: {e}"
    );
    e
}

/// 1-based line of the first line of `text` that starts with `start`.
fn line(text: &str, start: &str) -> usize {
    text.lines()
        .position(|l| l.trim_start().starts_with(start))
        .unwrap_or_else(|| panic!("no line `{start}`"))
        + 1
}

/// The error names `key` at the line starting with `at`, and says `says`.
fn check(e: &ModelError, text: &str, key: &str, at: &str, says: &str) {
    assert_eq!(e.key(), key, "{e}");
    assert_eq!(e.line(), Some(line(text, at)), "{e}");
    assert!(e.message().contains(says), "`{says}` not in: {e}");
    let s = e.to_string();
    assert!(s.contains(&format!(":{}: `{key}`", line(text, at))), "{s}");
}

/// x distance between the front and rear wheels of scenes/vehicle.toml [m].
const WHEELBASE_M: f64 = 2.495;

/// The number that follows `prefix` in `msg`.
fn number_after(msg: &str, prefix: &str) -> f64 {
    let rest = &msg[msg
        .find(prefix)
        .unwrap_or_else(|| panic!("no `{prefix}` in {msg}"))
        + prefix.len()..];
    let end = rest
        .find(|c: char| !(c.is_ascii_digit() || c == '.' || c == 'e' || c == '-'))
        .unwrap_or(rest.len());
    rest[..end]
        .parse()
        .unwrap_or_else(|_| panic!("no number after `{prefix}` in {msg}"))
}

#[test]
fn a_flat_drive_gets_the_defaults() {
    let d = drive_of(
        "flat.toml",
        &scenario("duration = 30", "[drive]\nspeed = 80\n"),
    );
    assert!(
        (d.speed_mps - 22.222_222_222).abs() < 1e-8,
        "{}",
        d.speed_mps
    );
    assert_eq!(d.driven_axle, Axle::Rear);
    assert_eq!((d.kp, d.ki), (2000.0, 4000.0));
    assert_eq!(d.duration_s, 30.0);
    assert_eq!(d.road, DriveRoad::Flat);
    let d = drive_of(
        "flat2.toml",
        &scenario(
            "duration = 30",
            "[drive]\nspeed = 36\ndriven_axle = \"front\"\ncontroller = { kp = 500.0, ki = 0.0 }\n\n[drive.road]\nkind = \"flat\"\n",
        ),
    );
    assert_eq!(d.speed_mps, 10.0);
    assert_eq!(d.driven_axle, Axle::Front);
    assert_eq!((d.kp, d.ki), (500.0, 0.0));
    assert_eq!(d.road, DriveRoad::Flat);
}

#[test]
fn an_iso8608_road_parses_like_the_four_post_one() {
    let d = drive_of(
        "iso.toml",
        &scenario(
            "duration = 30",
            "[drive]\nspeed = 80\n\n[drive.road]\nkind = \"iso8608\"\nclass = \"c\"\ntracks = \"coherent\"\n",
        ),
    );
    let DriveRoad::Random(r) = d.road else {
        panic!("{:?}", d.road)
    };
    assert_eq!(r.class, 'C');
    assert_eq!(r.tracks, Tracks::Coherent);
    assert_eq!(r.band_cycles_per_m, [0.011, 2.83]);
    assert!(
        r.track_width_m > 1.0 && r.track_width_m < 2.0,
        "{}",
        r.track_width_m
    );
    let d = drive_of(
        "iso2.toml",
        &scenario(
            "duration = 30",
            "[drive]\nspeed = 80\n\n[drive.road]\nkind = \"iso8608\"\nclass = \"A\"\nband = [0.05, 2.0]\n",
        ),
    );
    let DriveRoad::Random(r) = d.road else {
        panic!("{:?}", d.road)
    };
    assert_eq!(r.tracks, Tracks::Independent);
    assert_eq!(r.band_cycles_per_m, [0.05, 2.0]);
}

#[test]
fn obstacles_parse_with_their_track() {
    let road = |kind: &str, extra: &str| {
        drive_of(
            &format!("{kind}.toml"),
            &scenario(
                "duration = 10",
                &format!("[drive]\nspeed = 36\n\n[drive.road]\nkind = \"{kind}\"\n{extra}"),
            ),
        )
        .road
    };
    assert_eq!(
        road("cleat", "height = 0.01\nlength = 0.05\nat = 20\n"),
        DriveRoad::Obstacle {
            obstacle: Obstacle::Cleat {
                height_m: 0.01,
                length_m: 0.05
            },
            at_m: 20.0,
            track: None
        }
    );
    assert_eq!(
        road(
            "bump",
            "height = 0.05\nlength = 1.0\nat = 5\ntrack = \"left\"\n"
        ),
        DriveRoad::Obstacle {
            obstacle: Obstacle::Bump {
                height_m: 0.05,
                length_m: 1.0
            },
            at_m: 5.0,
            track: Some(Track::Left)
        }
    );
    assert_eq!(
        road(
            "pothole",
            "depth = 0.03\nlength = 0.4\nat = 0\ntrack = \"right\"\n"
        ),
        DriveRoad::Obstacle {
            obstacle: Obstacle::Pothole {
                depth_m: 0.03,
                length_m: 0.4
            },
            at_m: 0.0,
            track: Some(Track::Right)
        }
    );
}

#[test]
fn drive_errors_name_key_and_line() {
    let cases: [(&str, &str, &str, &str, &str, &str); 14] = [
        (
            "bad_kind",
            "duration = 30",
            "[drive]\nspeed = 80\n\n[drive.road]\nkind = \"gravel\"\n",
            "drive.road.kind",
            "kind",
            "found \"gravel\"",
        ),
        (
            "other_kind",
            "duration = 30",
            "[drive]\nspeed = 80\n\n[drive.road]\nkind = \"cleat\"\nheight = 0.01\nlength = 0.05\nat = 10\nclass = \"B\"\n",
            "drive.road.class",
            "class",
            "belongs to kind = \"iso8608\", not \"cleat\"",
        ),
        (
            "height_of_pothole",
            "duration = 30",
            "[drive]\nspeed = 80\n\n[drive.road]\nkind = \"pothole\"\nheight = 0.01\nlength = 0.05\nat = 10\n",
            "drive.road.height",
            "height",
            "belongs to kind = \"cleat\" or \"bump\", not \"pothole\"",
        ),
        (
            "speed_high",
            "duration = 30",
            "[drive]\nspeed = 500\n",
            "drive.speed",
            "speed",
            "the limit is 400",
        ),
        (
            "speed_low",
            "duration = 30",
            "[drive]\nspeed = 0.5\n",
            "drive.speed",
            "speed",
            "vehicle speed [km/h]",
        ),
        (
            "kp_zero",
            "duration = 30",
            "[drive]\nspeed = 80\ncontroller = { kp = 0.0 }\n",
            "drive.controller.kp",
            "controller",
            "> 0",
        ),
        (
            "ki_negative",
            "duration = 30",
            "[drive]\nspeed = 80\ncontroller = { ki = -1.0 }\n",
            "drive.controller.ki",
            "controller",
            ">= 0",
        ),
        (
            "axle",
            "duration = 30",
            "[drive]\nspeed = 80\ndriven_axle = \"all\"\n",
            "drive.driven_axle",
            "driven_axle",
            "expected \"front\" or \"rear\", found \"all\"",
        ),
        (
            "negative_at",
            "duration = 30",
            "[drive]\nspeed = 80\n\n[drive.road]\nkind = \"bump\"\nheight = 0.02\nlength = 0.5\nat = -1\n",
            "drive.road.at",
            "at",
            ">= 0",
        ),
        (
            "cleat_too_high",
            "duration = 30",
            "[drive]\nspeed = 80\n\n[drive.road]\nkind = \"cleat\"\nheight = 10\nlength = 0.05\nat = 10\n",
            "drive.road.height",
            "height",
            "expected metres",
        ),
        (
            "cleat_too_long",
            "duration = 30",
            "[drive]\nspeed = 80\n\n[drive.road]\nkind = \"cleat\"\nheight = 0.01\nlength = 50\nat = 10\n",
            "drive.road.length",
            "length",
            "the limit is 20",
        ),
        (
            "missing_length",
            "duration = 30",
            "[drive]\nspeed = 80\n\n[drive.road]\nkind = \"cleat\"\nheight = 0.01\nat = 10\n",
            "drive.road.length",
            "[drive.road]",
            "needs its length",
        ),
        (
            "nan_speed",
            "duration = 30",
            "[drive]\nspeed = nan\n",
            "drive.speed",
            "speed",
            "finite",
        ),
        (
            "nan_height",
            "duration = 30",
            "[drive]\nspeed = 80\n\n[drive.road]\nkind = \"bump\"\nheight = nan\nlength = 0.5\nat = 1\n",
            "drive.road.height",
            "height",
            "finite",
        ),
    ];
    for (name, duration, drive, key, at, says) in cases {
        let text = scenario(duration, drive);
        let e = err_of(&format!("{name}.toml"), &text);
        check(&e, &text, key, at, says);
    }
}

#[test]
fn a_drive_needs_a_duration_long_enough_for_its_obstacle() {
    let text = scenario("", "[drive]\nspeed = 80\n");
    let e = err_of("no_duration.toml", &text);
    check(
        &e,
        &text,
        "scenario.duration",
        "[scenario]",
        "a drive needs its length: [scenario] duration = ... [s]",
    );
    // 36 km/h = 10 m/s: at 30 + 0.05 + the wheelbase the rear axle is past the cleat.
    let road = "[drive]\nspeed = 36\n\n[drive.road]\nkind = \"cleat\"\nheight = 0.01\nlength = 0.05\nat = 30\n";
    let need = (30.0 + 0.05 + WHEELBASE_M) / 10.0;
    let text = scenario("duration = 3.2", road);
    let e = err_of("short.toml", &text);
    check(
        &e,
        &text,
        "scenario.duration",
        "duration",
        "expected a duration of at least",
    );
    let found = number_after(&e.message(), "at least ");
    // Rounded up to 0.01 s in the message: enough, and at most 0.01 s more.
    assert!(
        found >= need - 1e-9 && found < need + 0.01 + 1e-9,
        "{found} vs {need}: {e}"
    );
    // Just long enough: accepted.
    drive_of(
        "long_enough.toml",
        &scenario(&format!("duration = {}", need + 1e-9), road),
    );
    // The ISO 8608 band checks of the four-post road, named by the drive's keys.
    let text = scenario(
        "duration = 3",
        "[drive]\nspeed = 10\n\n[drive.road]\nkind = \"iso8608\"\nclass = \"B\"\nband = [0.1, 0.2]\n",
    );
    let e = err_of("two_lines.toml", &text);
    check(
        &e,
        &text,
        "drive.road.band",
        "band",
        "`drive.speed` × `scenario.duration`",
    );
    let text = scenario(
        "duration = 30",
        "[drive]\nspeed = 80\n\n[drive.road]\nkind = \"iso8608\"\nclass = \"Z\"\n",
    );
    let e = err_of("class.toml", &text);
    check(&e, &text, "drive.road.class", "class", "found \"Z\"");
    // One rig only.
    let text = scenario(
        "duration = 30",
        "[four_post.road]\nclass = \"B\"\nspeed = 80\n\n[drive]\nspeed = 80\n",
    );
    let e = err_of("two_rigs.toml", &text);
    assert!(e.message().contains("[drive], not several"), "{e}");
}

#[test]
fn four_post_road_errors_keep_their_keys() {
    let text = scenario(
        "duration = 3",
        "[four_post.road]\nclass = \"B\"\nspeed = 10\nband = [0.1, 0.2]\n",
    );
    let e = err_of("fp_two_lines.toml", &text);
    check(
        &e,
        &text,
        "four_post.road.band",
        "band",
        "cycles/m apart over `four_post.road.speed` × `scenario.duration` = 8.33",
    );
    let text = scenario(
        "duration = 30",
        "[four_post.road]\nclass = \"Q\"\nspeed = 80\n",
    );
    let e = err_of("fp_class.toml", &text);
    check(
        &e,
        &text,
        "four_post.road.class",
        "class",
        "expected an ISO 8608 road class \"A\" to \"H\", found \"Q\"",
    );
    let text = scenario("", "[four_post.road]\nclass = \"B\"\nspeed = 80\n");
    let e = err_of("fp_no_duration.toml", &text);
    assert_eq!(e.key(), "scenario.duration");
    assert!(
        e.message().contains("a road-profile run needs its length"),
        "{e}"
    );
}

/// A drive over the profile `csv` (written next to the scenario) at 36 km/h for 3 s.
fn table_scenario(name: &str, csv: &str) -> (PathBuf, String) {
    let file = format!("{name}.csv");
    let csv_path = write(&file, csv);
    let text = scenario(
        "duration = 3",
        &format!("[drive]\nspeed = 36\n\n[drive.road]\nkind = \"table\"\nfile = \"{file}\"\n"),
    );
    (csv_path, text)
}

#[test]
fn a_measured_profile_is_resampled_linearly() {
    // Non-uniform spacing (smallest 0.02 m), a linear profile on each track: z = a + b·x.
    let xs = [0.0, 0.02, 0.5, 0.53, 7.0, 20.0, 33.0];
    let mut csv = String::from("# measured profile\n\nDistance, LEFT, right\n");
    for x in xs {
        csv += &format!("{x}, {}, {}\n", 0.01 + 0.002 * x, -0.003 * x);
    }
    let (csv_path, text) = table_scenario("linear", &csv);
    let d = drive_of("table.toml", &text);
    let DriveRoad::Table(t) = d.road else {
        panic!("{:?}", d.road)
    };
    assert_eq!(t.file, csv_path);
    assert_eq!(t.dx_m, 0.02);
    assert_eq!(t.left.len(), (33.0f64 / 0.02).round() as usize + 1);
    assert_eq!(t.right.len(), t.left.len());
    for (i, (l, r)) in t.left.iter().zip(&t.right).enumerate() {
        let x = i as f64 * t.dx_m;
        assert!((l - (0.01 + 0.002 * x)).abs() < 1e-12, "left at {x}: {l}");
        assert!((r + 0.003 * x).abs() < 1e-12, "right at {x}: {r}");
    }
    // The spacing is clamped to 1 mm .. 50 mm.
    let (_, text) = table_scenario("coarse", "distance,left,right\n0,0,0\n40,0.1,0.1\n");
    let DriveRoad::Table(t) = drive_of("coarse.toml", &text).road else {
        panic!()
    };
    assert_eq!(t.dx_m, 0.05);
    assert_eq!(t.left.len(), 801);
    assert!((t.left[400] - 0.05).abs() < 1e-12);
}

#[test]
fn profile_errors_name_the_csv_and_its_line() {
    let cases = [
        (
            "not_increasing",
            "distance, left, right\n0, 0, 0\n1, 0, 0\n# note\n1, 0, 0\n40, 0, 0\n",
            Some(5),
            "distance 1 m does not increase",
        ),
        (
            "not_a_number",
            "distance, left, right\n0, 0, 0\n1, x, 0\n40, 0, 0\n",
            Some(3),
            "expected a finite number, found `x`",
        ),
        (
            "wrong_header",
            "# profile\ndistance, right, left\n0, 0, 0\n40, 0, 0\n",
            Some(2),
            "expected a header `distance, left, right`",
        ),
        (
            "not_at_zero",
            "distance, left, right\n0.5, 0, 0\n40, 0, 0\n",
            Some(2),
            "the first distance must be 0",
        ),
        (
            "too_high",
            "distance, left, right\n0, 0, 0\n40, 0, 0.7\n",
            Some(3),
            "expected metres",
        ),
        (
            "one_row",
            "distance, left, right\n0, 0, 0\n",
            None,
            "at least two rows",
        ),
    ];
    for (name, csv, line, says) in cases {
        let (csv_path, text) = table_scenario(name, csv);
        let p = write(&format!("{name}.toml"), &text);
        let e = load_scenario(&p).expect_err("must fail");
        assert_eq!(e.file(), Some(csv_path.as_path()), "{e}");
        assert_eq!(e.line(), line, "{e}");
        assert!(e.message().contains(says), "`{says}` not in: {e}");
        if let Some(l) = line {
            assert!(e.to_string().contains(&format!("{name}.csv:{l}:")), "{e}");
        }
    }
    // Too short for the drive: 36 km/h × 3 s + the wheelbase.
    let (_, text) = table_scenario("short", "distance, left, right\n0, 0, 0\n30, 0, 0\n");
    let e = err_of("short_profile.toml", &text);
    check(&e, &text, "drive.road.file", "file", "is 30 m long");
    let needed = number_after(&e.message(), "needs ");
    assert!((needed - (30.0 + WHEELBASE_M)).abs() < 1e-9, "{e}");
    // A missing file names the key.
    let text = scenario(
        "duration = 3",
        "[drive]\nspeed = 36\n\n[drive.road]\nkind = \"table\"\nfile = \"missing.csv\"\n",
    );
    let e = err_of("missing_profile.toml", &text);
    check(&e, &text, "drive.road.file", "file", "cannot read");
}

/// `drive.enveloping`: "basic" by default, "cam" for the tandem elliptical cams; anything
/// else is an error naming the key, its line and both choices.
#[test]
fn enveloping_key() {
    use carvib_model::Enveloping;
    let base = scenario("duration = 10", "[drive]\nspeed = 20\n");
    assert_eq!(
        drive_of("env_default.toml", &base).enveloping,
        Enveloping::Basic
    );
    let cam = scenario(
        "duration = 10",
        "[drive]\nspeed = 20\nenveloping = \"cam\"\n",
    );
    assert_eq!(drive_of("env_cam.toml", &cam).enveloping, Enveloping::Cam);
    let basic = scenario(
        "duration = 10",
        "[drive]\nspeed = 20\nenveloping = \"basic\"\n",
    );
    assert_eq!(
        drive_of("env_basic.toml", &basic).enveloping,
        Enveloping::Basic
    );
    let bad = scenario(
        "duration = 10",
        "[drive]\nspeed = 20\nenveloping = \"swift\"\n",
    );
    let e = err_of("env_bad.toml", &bad);
    check(
        &e,
        &bad,
        "drive.enveloping",
        "enveloping",
        "expected \"basic\"",
    );
    assert_eq!(
        e.message(),
        "expected \"basic\" (moving average over the footprint) or \"cam\" (tandem elliptical cams), found \"swift\""
    );
}

/// `drive.tyre_model`: "point" by default, "rigid_ring" for MF-Swift's belt; anything else
/// is an error naming the key, its line and both choices.
#[test]
fn tyre_model_key() {
    use carvib_model::TyreStructure;
    let base = scenario("duration = 10", "[drive]\nspeed = 20\n");
    assert_eq!(
        drive_of("tm_default.toml", &base).tyre_model,
        TyreStructure::Point
    );
    let ring = scenario(
        "duration = 10",
        "[drive]\nspeed = 20\ntyre_model = \"rigid_ring\"\n",
    );
    assert_eq!(
        drive_of("tm_ring.toml", &ring).tyre_model,
        TyreStructure::RigidRing
    );
    let bad = scenario(
        "duration = 10",
        "[drive]\nspeed = 20\ntyre_model = \"swift\"\n",
    );
    let e = err_of("tm_bad.toml", &bad);
    check(
        &e,
        &bad,
        "drive.tyre_model",
        "tyre_model",
        "expected \"point\"",
    );
    assert!(
        e.message().contains("\"rigid_ring\"") && e.message().contains("found \"swift\""),
        "{e}"
    );
}
