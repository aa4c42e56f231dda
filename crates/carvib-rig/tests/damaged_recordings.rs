//! Damaged recordings are refused with the channel and the time, never analysed into
//! garbage or a hang: NaN, ±inf and overflowing (1e300) samples, a hole in the samples,
//! and an FRF resolution finer than the recording can give (refused before the window is
//! allocated: `--resolution 1e-9` asked for 8 TB).
mod common;

use carvib_analysis::{
    analyse_recording_file, AnalysisSettings, Method, Overrides, ANALYSIS_METADATA,
};
use carvib_record::{RecordingSetup, RecordingWriter, ScalarChannel};
use std::collections::BTreeMap;
use std::path::PathBuf;

/// A recording in its scratch folder (removed when dropped).
struct Rec {
    _dir: common::TempDir,
    path: PathBuf,
}

impl std::ops::Deref for Rec {
    type Target = PathBuf;
    fn deref(&self) -> &PathBuf {
        &self.path
    }
}

/// A broadband recording (a force and two accelerations at 1 kHz, 8 s, settling 2 s);
/// `bad(k, values)` may spoil sample k; `skip(k)` leaves sample k out (a hole).
fn write(name: &str, bad: impl Fn(usize, &mut [f64; 3]), skip: impl Fn(usize) -> bool) -> Rec {
    let settings = serde_json::json!({
        "method": {"kind": "broadband", "resolution_hz": 1.0, "averages": 4, "overlap": 0.5,
            "window": "hann", "estimator": "H1", "settle_s": 2.0, "records": [[0.0, 8.0]]},
        "input": "/excitation/force", "input_unit": "N",
        "outputs": ["/accel/a", "/accel/b"], "band_hz": [1.0, 100.0],
        "friction": "stuck", "ride_comfort": false, "scenario": "test.toml"
    });
    write_with(name, settings, bad, skip)
}

/// A response-only recording (a drive over a level road or an obstacle: no input, PSDs
/// and ride comfort) of the same samples.
fn write_response(
    name: &str,
    bad: impl Fn(usize, &mut [f64; 3]),
    skip: impl Fn(usize) -> bool,
) -> Rec {
    let settings = serde_json::json!({
        "method": {"kind": "response", "resolution_hz": 1.0, "overlap": 0.5,
            "window": "hann", "settle_s": 2.0, "records": [[0.0, 8.0]]},
        "input": "", "input_unit": "",
        "outputs": ["/accel/a", "/accel/b"], "band_hz": [1.0, 100.0],
        "friction": "stuck", "ride_comfort": true, "scenario": "test.toml"
    });
    write_with(name, settings, bad, skip)
}

fn write_with(
    name: &str,
    settings: serde_json::Value,
    bad: impl Fn(usize, &mut [f64; 3]),
    skip: impl Fn(usize) -> bool,
) -> Rec {
    let dir = common::TempDir::new("carvib-damaged", name);
    // The settings parse as the analysis reads them (a test of this test).
    let _: AnalysisSettings = serde_json::from_value(settings.clone()).unwrap();
    let ch = |t: &str| ScalarChannel {
        topic: t.into(),
        unit: "m/s^2".into(),
        description: String::new(),
    };
    let setup = RecordingSetup {
        scalars: vec![ch("/excitation/force"), ch("/accel/a"), ch("/accel/b")],
        metadata: BTreeMap::from([(
            ANALYSIS_METADATA.to_string(),
            BTreeMap::from([("settings".to_string(), settings.to_string())]),
        )]),
        ..Default::default()
    };
    let path = dir.join("recording.mcap");
    let mut w = RecordingWriter::create(&path, &setup, false).unwrap();
    let mut a = 0.0;
    for k in 0..8000usize {
        let x = ((k * 7919) % 1000) as f64 / 1000.0 - 0.5;
        a = 0.9 * a + x;
        let mut v = [x, a, -0.5 * a];
        bad(k, &mut v);
        if !skip(k) {
            w.write_scalars(k as u64 * 1_000_000, &v).unwrap();
        }
    }
    let path = w.finish().unwrap();
    Rec { _dir: dir, path }
}

fn analyse(path: &PathBuf, ov: &Overrides) -> Result<(), String> {
    let out = path.with_file_name("out");
    analyse_recording_file(path, &out, true, ov)
        .map(|_| ())
        .map_err(|e| e.to_string())
}

#[test]
fn a_good_recording_is_analysed() {
    let p = write("good", |_, _| {}, |_| false);
    analyse(&p, &Overrides::default()).unwrap();
    // The method is broadband (the recording is what the other cases spoil).
    let rec = carvib_record::read_recording(&p, None).unwrap();
    assert!(matches!(
        AnalysisSettings::from_recording(&rec).unwrap().method,
        Method::Broadband { .. }
    ));
}

#[test]
fn non_finite_and_overflowing_samples_are_refused_with_channel_and_time() {
    for (name, v) in [
        ("nan", f64::NAN),
        ("inf", f64::NEG_INFINITY),
        ("huge", 1e300),
    ] {
        let p = write(
            name,
            |k, s| {
                if k == 5123 {
                    s[1] = v
                }
            },
            |_| false,
        );
        let e = analyse(&p, &Overrides::default()).unwrap_err();
        assert!(
            e.contains("/accel/a") && e.contains("t = 5.123") && e.contains("damaged"),
            "{name}: {e}"
        );
    }
}

#[test]
fn a_hole_in_the_samples_is_refused_not_analysed_as_continuous() {
    // 0.8 s missing from t = 4.2 s on.
    let p = write("gap", |_, _| {}, |k| (4201..5000).contains(&k));
    let e = analyse(&p, &Overrides::default()).unwrap_err();
    assert!(e.contains("gap of 0.8") && e.contains("t = 4.2"), "{e}");
}

#[test]
fn a_resolution_finer_than_the_recording_is_refused_before_allocating() {
    let p = write("res", |_, _| {}, |_| false);
    for r in [1e-9, 1e-6, 0.1] {
        let e = analyse(
            &p,
            &Overrides {
                resolution_hz: Some(r),
                ..Default::default()
            },
        )
        .unwrap_err();
        assert!(
            e.contains("--resolution")
                && e.contains("finest resolution of this recording is 0.1667 Hz"),
            "{r}: {e}"
        );
    }
    // One segment of the 6 s after the settling: allowed.
    analyse(
        &p,
        &Overrides {
            resolution_hz: Some(0.17),
            ..Default::default()
        },
    )
    .unwrap();
}

#[test]
fn a_response_only_recording_is_checked_like_an_frf_recording() {
    // The good one is analysed (PSDs and ride comfort) ...
    let p = write_response("response-good", |_, _| {}, |_| false);
    analyse(&p, &Overrides::default()).unwrap();
    // ... a hole in any channel's samples and a NaN in the second response are refused
    // with the channel and the time, not averaged into the PSDs and the comfort values.
    let p = write_response("response-gap", |_, _| {}, |k| (4201..5000).contains(&k));
    let e = analyse(&p, &Overrides::default()).unwrap_err();
    assert!(e.contains("gap of 0.8") && e.contains("t = 4.2"), "{e}");
    let p = write_response(
        "response-nan",
        |k, s| {
            if k == 6001 {
                s[2] = f64::NAN
            }
        },
        |_| false,
    );
    let e = analyse(&p, &Overrides::default()).unwrap_err();
    assert!(
        e.contains("/accel/b") && e.contains("t = 6.001") && e.contains("damaged"),
        "{e}"
    );
}

#[test]
fn a_hole_in_one_channel_only_is_refused_not_paired_out_of_step() {
    // 0.5 s missing from t = 5.0 s in the second response only (the others are whole):
    // pairing sample i of every channel would put it out of step from there on.
    for (name, rec) in [
        ("broadband", write("one-hole", |_, _| {}, |_| false)),
        (
            "response",
            write_response("one-hole-response", |_, _| {}, |_| false),
        ),
    ] {
        let mut r = carvib_record::read_recording(&rec, None).unwrap();
        let c = r
            .channels
            .iter_mut()
            .find(|c| c.topic == "/accel/b")
            .unwrap();
        let keep: Vec<usize> = (0..c.times.len())
            .filter(|&k| !(5000..5500).contains(&k))
            .collect();
        c.times = keep.iter().map(|&k| c.times[k]).collect();
        c.values = keep.iter().map(|&k| c.values[k]).collect();
        let out = rec.with_file_name("out-mem");
        let e = carvib_analysis::analyse_recording(&r, &out, true, &Overrides::default())
            .map(|_| ())
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("/accel/b") && e.contains("t = 5.5") && e.contains("t = 5.0"),
            "{name}: {e}"
        );
    }
}
