//! Round trip, safe-writing, WAV and independent-reader (Python) tests of carvib-record.
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Command;

use carvib_record::*;

fn tmpdir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("carvib-record-test-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

fn setup() -> RecordingSetup {
    let sc = |t: &str, u: &str| ScalarChannel {
        topic: t.into(),
        unit: u.into(),
        description: format!("{t} test"),
    };
    RecordingSetup {
        scalars: vec![
            sc("/accel/body_front_right", "m/s^2"),
            sc("/accel/body_rear_left", "m/s^2"),
            sc("/excitation/shaker_force", "N"),
            sc("/friction/strut_fr/stuck", "1"),
        ],
        frames: vec![
            FrameDef::in_world("middle_body"),
            FrameDef::in_world("wheel_fr"),
        ],
        shapes: vec![
            Shape {
                frame: "middle_body".into(),
                kind: ShapeKind::Cuboid {
                    size: [1.364, 1.781, 0.69],
                },
                offset: [0.0, 0.0, 0.1],
                rotation: [0.0, 0.0, 0.0, 1.0],
                color: [0.5, 0.5, 0.5, 1.0],
            },
            Shape {
                frame: "wheel_fr".into(),
                kind: ShapeKind::Cylinder {
                    diameter: 0.632,
                    width: 0.205,
                },
                offset: [0.0; 3],
                rotation: [0.0, 0.0, 0.0, 1.0],
                color: [0.1, 0.1, 0.1, 1.0],
            },
        ],
        metadata: BTreeMap::from([
            (
                "carvib".into(),
                BTreeMap::from([
                    ("version".into(), "0.1.0".into()),
                    ("scene".into(), "test.toml".into()),
                ]),
            ),
            (
                "solver".into(),
                BTreeMap::from([
                    ("dt_s".into(), "0.0005".into()),
                    ("seed".into(), "42".into()),
                ]),
            ),
        ]),
        attachments: vec![Attachment {
            name: "scene.toml".into(),
            media_type: "application/toml".into(),
            data: b"a = 1\n".to_vec(),
        }],
        ..Default::default()
    }
}

/// Sample `k` of channel `c` (arbitrary but exactly reproducible doubles).
fn value(c: usize, k: u64) -> f64 {
    match c {
        3 => (k / 7 % 2) as f64,
        _ => {
            ((k as f64) * 0.013 * (c + 1) as f64).sin() * 10f64.powi(c as i32 - 1)
                + 1e-17 * k as f64
        }
    }
}

fn pose(i: usize, k: u64) -> FramePose {
    let a = 0.001 * k as f64 + i as f64;
    let (s, c) = (a * 0.01).sin_cos();
    FramePose {
        translation: [1.2 * i as f64, 0.5, 0.5 + 0.01 * a.sin()],
        rotation: [0.0, s, 0.0, c],
    }
}

const RATE_HZ: u64 = 1000;
const START_NS: u64 = 5_000_000_000; // log times need not start at 0
/// A wall-clock start, 2026-12-17T09:33:20.123456789Z: not a multiple of 256 ns, so an f64
/// of the log time could not hold it.
const OFFSET_NS: u64 = 1_797_500_000_123_456_789;

/// Writes `n` samples at 1 kHz and poses every 10th sample. Returns the final path.
fn write(path: &Path, n: u64) -> PathBuf {
    write_setup(path, n, &setup())
}

fn write_setup(path: &Path, n: u64, setup: &RecordingSetup) -> PathBuf {
    let mut w = RecordingWriter::create(path, setup, false).unwrap();
    for k in 0..n {
        let t = START_NS + k * 1_000_000_000 / RATE_HZ;
        let v: Vec<f64> = (0..4).map(|c| value(c, k)).collect();
        w.write_scalars(t, &v).unwrap();
        if k % 10 == 0 {
            w.write_frames(t, &[pose(0, k), pose(1, k)]).unwrap();
        }
    }
    w.finish().unwrap()
}

#[test]
fn round_trip() {
    let dir = tmpdir("roundtrip");
    let path = dir.join("sub/rec.mcap"); // parent created
    let n = 25_000; // 25 s: the scene is re-published every second
    assert_eq!(write(&path, n), path);
    assert!(!partial_path(&path).exists());

    let rec = read_recording(&path, None).unwrap();
    let setup = setup();
    assert_eq!(rec.channels.len(), 4);
    assert_eq!(rec.metadata, setup.metadata);
    for (c, (ch, sc)) in rec.channels.iter().zip(&setup.scalars).enumerate() {
        assert_eq!(ch.topic, sc.topic);
        assert_eq!(ch.unit, sc.unit);
        assert_eq!(ch.values.len(), n as usize);
        for k in 0..n as usize {
            assert_eq!(ch.values[k], value(c, k as u64), "{} [{k}]", ch.topic);
            assert!((ch.times[k] - k as f64 * 1e-3).abs() < 1e-12);
        }
    }
    // subset, in the requested order
    let sub = read_recording(
        &path,
        Some(&["/excitation/shaker_force", "/accel/body_front_right"]),
    )
    .unwrap();
    assert_eq!(sub.channels.len(), 2);
    assert_eq!(sub.channels[0].topic, "/excitation/shaker_force");
    assert_eq!(
        sub.channel("/accel/body_front_right").unwrap().values[123],
        value(0, 123)
    );
    // unknown topic: names the file and what is there
    let e = read_recording(&path, Some(&["/accel/nope"]))
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("rec.mcap") && e.contains("/accel/nope") && e.contains("/accel/body_rear_left"),
        "{e}"
    );

    // existing file is not overwritten without the flag, and the error says so
    let e = RecordingWriter::create(&path, &setup, false)
        .err()
        .expect("must refuse");
    assert!(matches!(e, RecordError::Exists { .. }));
    let msg = e.to_string();
    assert!(
        msg.contains("rec.mcap") && msg.contains("--overwrite"),
        "{msg}"
    );
    // with the flag: replaced
    let mut w = RecordingWriter::create(&path, &setup, true).unwrap();
    w.write_scalars(0, &[1.0, 2.0, 3.0, 4.0]).unwrap();
    w.finish().unwrap();
    assert_eq!(
        read_recording(&path, None).unwrap().channels[0].values,
        vec![1.0]
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn usage_errors() {
    let dir = tmpdir("usage");
    let path = dir.join("rec.mcap");
    let mut w = RecordingWriter::create(&path, &setup(), false).unwrap();
    w.write_scalars(1000, &[0.0; 4]).unwrap();
    let e = w.write_scalars(999, &[0.0; 4]).unwrap_err().to_string();
    assert!(e.contains("999") && e.contains("before"), "{e}");
    assert!(w.write_scalars(1000, &[0.0; 4]).is_err(), "same time twice");
    assert!(
        w.write_frames(500, &[pose(0, 0), pose(1, 0)]).is_err(),
        "frames before scalars' time"
    );
    w.write_frames(1000, &[pose(0, 0), pose(1, 0)]).unwrap(); // same time as scalars is fine
    assert!(w.write_scalars(2000, &[0.0; 3]).is_err(), "wrong count");
    assert!(w.write_frames(2000, &[pose(0, 0)]).is_err(), "wrong count");
    let mut bad = pose(0, 0);
    bad.translation[1] = f64::NAN;
    assert!(
        w.write_frames(2000, &[bad, pose(1, 0)]).is_err(),
        "NaN pose"
    );
    w.finish().unwrap();

    let mut s = setup();
    s.scalars.push(s.scalars[0].clone());
    assert!(matches!(
        RecordingWriter::create(&dir.join("x.mcap"), &s, false),
        Err(RecordError::Usage(_))
    ));
    let mut s = setup();
    s.shapes[0].frame = "nowhere".into();
    assert!(matches!(
        RecordingWriter::create(&dir.join("x.mcap"), &s, false),
        Err(RecordError::Usage(_))
    ));
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn dropped_writer_leaves_only_partial() {
    let dir = tmpdir("dropped");
    let path = dir.join("rec.mcap");
    {
        let mut w = RecordingWriter::create(&path, &setup(), false).unwrap();
        for k in 0..5000u64 {
            w.write_scalars(k * 1_000_000, &[1.0, 2.0, 3.0, 4.0])
                .unwrap();
        }
        // dropped without finish (e.g. the run errored out)
    }
    assert!(
        !path.exists(),
        "an unfinished run must not produce the final file"
    );
    let partial = partial_path(&path);
    assert!(partial.exists());
    let e = read_recording(&partial, None).unwrap_err().to_string();
    assert!(
        e.contains("rec.mcap.partial") && e.contains("unfinished"),
        "{e}"
    );
    let e = read_recording(&path, None).unwrap_err().to_string();
    assert!(e.contains("rec.mcap.partial"), "{e}");
    // the .partial, renamed by hand, is still not taken for a recording
    let renamed = dir.join("renamed.mcap");
    std::fs::copy(&partial, &renamed).unwrap();
    assert!(matches!(
        read_recording(&renamed, None),
        Err(RecordError::Format { .. })
    ));
    // a new run replaces the stale .partial
    assert_eq!(write(&path, 100), path);
    assert!(!partial.exists());
    let _ = std::fs::remove_dir_all(&dir);
}

/// Child half of `killed_run_leaves_no_recording`: writes until killed.
#[test]
fn child_writer_until_killed() {
    let Ok(out) = std::env::var("CARVIB_RECORD_TEST_CHILD_OUT") else {
        return;
    };
    let mut w = RecordingWriter::create(Path::new(&out), &setup(), false).unwrap();
    for k in 0u64.. {
        w.write_scalars(
            k * 1_000_000,
            &[value(0, k), value(1, k), value(2, k), value(3, k)],
        )
        .unwrap();
        if k % 2000 == 0 {
            std::thread::sleep(std::time::Duration::from_millis(5));
        }
    }
}

#[test]
fn killed_run_leaves_no_recording() {
    let dir = tmpdir("killed");
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("rec.mcap");
    let mut child = Command::new(std::env::current_exe().unwrap())
        .args([
            "child_writer_until_killed",
            "--exact",
            "--nocapture",
            "--test-threads=1",
        ])
        .env("CARVIB_RECORD_TEST_CHILD_OUT", &path)
        .spawn()
        .unwrap();
    let partial = partial_path(&path);
    let t0 = std::time::Instant::now();
    // wait until a few chunks are on disk
    while std::fs::metadata(&partial).map(|m| m.len()).unwrap_or(0) < 200_000 {
        assert!(t0.elapsed().as_secs() < 120, "child wrote nothing");
        assert!(child.try_wait().unwrap().is_none(), "child exited early");
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    child.kill().unwrap(); // SIGKILL: no destructor runs
    child.wait().unwrap();
    assert!(
        !path.exists(),
        "a killed run must not leave a finished-looking file"
    );
    assert!(partial.exists());
    for p in [&path, &partial] {
        let e = read_recording(p, None).unwrap_err().to_string();
        assert!(e.contains("rec.mcap.partial"), "{e}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn bad_files_are_named() {
    let dir = tmpdir("bad");
    std::fs::create_dir_all(&dir).unwrap();
    let junk = dir.join("junk.mcap");
    std::fs::write(&junk, b"this is not an mcap file at all").unwrap();
    let e = read_recording(&junk, None).unwrap_err();
    assert!(matches!(e, RecordError::Format { .. }));
    assert!(
        e.to_string().contains("junk.mcap") && e.to_string().contains("not an MCAP"),
        "{e}"
    );

    let good = write(&dir.join("good.mcap"), 3000);
    let bytes = std::fs::read(&good).unwrap();
    for cut in [bytes.len() / 2, bytes.len() - 3, 20] {
        let t = dir.join("truncated.mcap");
        std::fs::write(&t, &bytes[..cut]).unwrap();
        let e = read_recording(&t, None).unwrap_err();
        assert!(matches!(e, RecordError::Format { .. }), "{e}");
        assert!(e.to_string().contains("truncated.mcap"), "{e}");
    }
    let e = read_recording(&dir.join("missing.mcap"), None).unwrap_err();
    assert!(e.to_string().contains("missing.mcap"), "{e}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn wav_export() {
    let dir = tmpdir("wav");
    let rec = write(&dir.join("rec.mcap"), 2500);
    let out = dir.join("out/accel.wav");
    let x = export_wav(&rec, &out, false, "/accel/").unwrap();
    assert_eq!(
        x.topics,
        vec!["/accel/body_front_right", "/accel/body_rear_left"]
    );
    assert_eq!((x.sample_rate, x.frames), (1000, 2500));
    let r = read_recording(&rec, None).unwrap();
    // Each channel is scaled by its own peak |value|.
    let peaks: Vec<f64> = r.channels[..2]
        .iter()
        .map(|c| c.values.iter().fold(0.0f64, |m, v| m.max(v.abs())))
        .collect();
    assert_eq!(x.scales, peaks);

    let mut wr = hound::WavReader::open(&out).unwrap();
    let spec = wr.spec();
    assert_eq!(
        (spec.channels, spec.sample_rate, spec.bits_per_sample),
        (2, 1000, 32)
    );
    assert_eq!(spec.sample_format, hound::SampleFormat::Float);
    let s: Vec<f32> = wr.samples::<f32>().map(|s| s.unwrap()).collect();
    assert_eq!(s.len(), 5000);
    assert!(s.iter().all(|v| v.abs() <= 1.0));
    for k in 0..2500 {
        for c in 0..2 {
            let back = s[2 * k + c] as f64 * x.scales[c];
            assert!(
                (back - r.channels[c].values[k]).abs() < 1e-6 * peaks[c],
                "{k} {c}"
            );
        }
    }
    let side: serde_json::Value =
        serde_json::from_slice(&std::fs::read(sidecar_path(&out)).unwrap()).unwrap();
    assert_eq!(side["sample_rate_hz"], 1000);
    assert_eq!(side["channels"][1]["topic"], "/accel/body_rear_left");
    assert_eq!(side["channels"][1]["unit"], "m/s^2");
    assert_eq!(side["channels"][1]["scale"].as_f64().unwrap(), x.scales[1]);

    // refuses to overwrite, names the file and the remedy
    let e = export_wav(&rec, &out, false, "/accel/")
        .unwrap_err()
        .to_string();
    assert!(e.contains("accel.wav") && e.contains("--overwrite"), "{e}");
    export_wav(&rec, &out, true, "/accel/").unwrap();
    assert!(export_wav(&rec, &dir.join("y.wav"), false, "/nothing/").is_err());

    // independent reader: hand-written RIFF parser in Python
    let expected = serde_json::json!({
        "channels": 2, "sample_rate": 1000, "topics": x.topics,
        "values": [r.channels[0].values, r.channels[1].values],
    });
    let exp_path = dir.join("wav_expected.json");
    std::fs::write(&exp_path, expected.to_string()).unwrap();
    run_python("check_wav.py", &out, &exp_path, &[]);
    let _ = std::fs::remove_dir_all(&dir);
}

fn python_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../tests/python")
}

/// Runs `python3 tests/python/<script> <file> <expected>`; skips loudly when python3 or the
/// modules are missing (set CARVIB_REQUIRE_PYTHON=1 to make that a failure, as CI should).
fn run_python(script: &str, file: &Path, expected: &Path, modules: &[&str]) {
    let import = if modules.is_empty() {
        "pass".to_string()
    } else {
        format!("import {}", modules.join(", "))
    };
    let ok = Command::new("python3")
        .args(["-c", &import])
        .status()
        .map(|s| s.success())
        .unwrap_or(false);
    if !ok {
        let msg = format!(
            "python3 with {modules:?} not available: {script} NOT RUN \
             (pip install -r tests/python/requirements.txt)"
        );
        if std::env::var_os("CARVIB_REQUIRE_PYTHON").is_some_and(|v| v != "0") {
            panic!("{msg}");
        }
        eprintln!("\n!!!!!!!! SKIPPED: {msg} !!!!!!!!\n");
        return;
    }
    let out = Command::new("python3")
        .arg(python_dir().join(script))
        .arg(file)
        .arg(expected)
        .output()
        .unwrap();
    eprintln!(
        "{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(
        out.status.success(),
        "{script} failed on {}",
        file.display()
    );
}

#[test]
fn python_mcap_reader_agrees() {
    let dir = tmpdir("python");
    let n = 21_000u64; // scene at +0, +1 s, ..., +20 s
    let mut setup = setup();
    setup.log_time_offset_ns = OFFSET_NS; // log times at a wall-clock start
    setup.frames[1].parent = "middle_body".into(); // a frame tree
    let path = write_setup(&dir.join("rec.mcap"), n, &setup);
    let times: Vec<u64> = (0..n)
        .map(|k| OFFSET_NS + START_NS + k * 1_000_000_000 / RATE_HZ)
        .collect();
    let mut metadata = setup.metadata.clone();
    metadata.insert(
        TIME_METADATA.to_string(),
        BTreeMap::from([
            ("log_time_offset_ns".into(), OFFSET_NS.to_string()),
            ("start_time".into(), "2026-12-17T09:33:20.123456789Z".into()),
            (
                "note".into(),
                "simulation time = log time - log_time_offset_ns".into(),
            ),
        ]),
    );
    let scalars: Vec<serde_json::Value> = setup
        .scalars
        .iter()
        .enumerate()
        .map(|(c, s)| {
            serde_json::json!({"topic": s.topic, "unit": s.unit, "description": s.description,
                "times_ns": times, "values": (0..n).map(|k| value(c, k)).collect::<Vec<_>>()})
        })
        .collect();
    let p0: Vec<Vec<f64>> = (0..2)
        .map(|i| {
            let p = pose(i, 0);
            p.translation.iter().chain(&p.rotation).copied().collect()
        })
        .collect();
    let expected = serde_json::json!({
        "scalars": scalars,
        "frames": ["middle_body", "wheel_fr"],
        "parents": ["world", "middle_body"],
        "frame_times_ns": times.iter().step_by(10).collect::<Vec<_>>(),
        "first_poses": p0,
        "shapes": [{"frame": "middle_body", "kind": "cube", "size": [1.364, 1.781, 0.69]},
                   {"frame": "wheel_fr", "kind": "cylinder", "size": [0.632, 0.632, 0.205]}],
        "scene_times_ns": (0..=20).map(|i| OFFSET_NS + START_NS + i * SCENE_REPUBLISH_NS).collect::<Vec<_>>(),
        "metadata": metadata,
        "attachments": {"scene.toml": "application/toml"},
    });
    let exp_path = dir.join("expected.json");
    std::fs::write(&exp_path, expected.to_string()).unwrap();
    run_python(
        "check_mcap.py",
        &path,
        &exp_path,
        &["mcap", "mcap_protobuf", "foxglove_schemas_protobuf"],
    );
    let _ = std::fs::remove_dir_all(&dir);
}

/// 14 channels x 200 s x 2 kHz; run with `cargo test -p carvib-record --release -- --ignored read_speed`.
#[test]
#[ignore]
fn read_speed() {
    let dir = tmpdir("speed");
    let path = dir.join("big.mcap");
    let scalars: Vec<ScalarChannel> = (0..14)
        .map(|i| ScalarChannel {
            topic: format!("/accel/a{i}"),
            unit: "m/s^2".into(),
            description: String::new(),
        })
        .collect();
    let setup = RecordingSetup {
        scalars,
        ..Default::default()
    };
    let t = std::time::Instant::now();
    let mut w = RecordingWriter::create(&path, &setup, false).unwrap();
    let n = 200 * 2000u64;
    let mut v = vec![0.0; 14];
    for k in 0..n {
        for (i, x) in v.iter_mut().enumerate() {
            *x = (k as f64 * 0.001 * (i + 1) as f64).sin()
                + 1e-3 * ((k * 7919 + i as u64) % 1000) as f64;
        }
        w.write_scalars(k * 500_000, &v).unwrap();
    }
    w.finish().unwrap();
    let size = std::fs::metadata(&path).unwrap().len();
    eprintln!(
        "write: {:.2} s, {:.1} MB",
        t.elapsed().as_secs_f64(),
        size as f64 / 1e6
    );
    let t = std::time::Instant::now();
    let r = read_recording(&path, None).unwrap();
    let dt = t.elapsed().as_secs_f64();
    eprintln!(
        "read 14 x {} samples: {dt:.3} s",
        r.channels[0].values.len()
    );
    assert_eq!(r.channels[13].values.len(), n as usize);
    if !cfg!(debug_assertions) {
        assert!(dt < 2.0, "read took {dt} s"); // ~0.3-0.7 s on the 2-core box; lenient against load
    }
    if std::env::var_os("CARVIB_KEEP_BIG").is_some() {
        eprintln!("kept {}", path.display());
        return;
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// Files recompressed/rewritten by other tools: lz4 or uncompressed chunks, foreign topics.
#[test]
fn reads_other_writers_files() {
    let dir = tmpdir("foreign");
    std::fs::create_dir_all(&dir).unwrap();
    for (name, compression) in [("lz4", Some(mcap::Compression::Lz4)), ("none", None)] {
        let path = dir.join(format!("{name}.mcap"));
        let f = std::io::BufWriter::new(std::fs::File::create(&path).unwrap());
        let mut w = mcap::WriteOptions::new()
            .compression(compression)
            .chunk_size(Some(4096))
            .create(f)
            .unwrap();
        let sid = w
            .add_schema("carvib.Scalar", "protobuf", &proto::scalar_descriptor_set())
            .unwrap();
        let meta = BTreeMap::from([("unit".to_string(), "N".to_string())]);
        let a = w
            .add_channel(sid, "/excitation/force", "protobuf", &meta)
            .unwrap();
        let other = w.add_schema("other.Thing", "jsonschema", b"{}").unwrap();
        let b = w
            .add_channel(other, "/other", "json", &BTreeMap::new())
            .unwrap();
        for k in 0..2000u64 {
            let h = mcap::records::MessageHeader {
                channel_id: a,
                sequence: 0,
                log_time: 100 + k * 1000,
                publish_time: 0,
            };
            w.write_to_known_channel(&h, &proto::encode_scalar(k as f64))
                .unwrap();
            let h = mcap::records::MessageHeader {
                channel_id: b,
                sequence: 0,
                log_time: 50 + k * 1000,
                publish_time: 0,
            };
            w.write_to_known_channel(&h, b"{}").unwrap();
        }
        w.finish().unwrap();
        drop(w);
        let r = read_recording(&path, None).unwrap();
        assert_eq!(r.channels.len(), 1, "{name}: only carvib.Scalar channels");
        let c = &r.channels[0];
        assert_eq!(
            (c.topic.as_str(), c.unit.as_str(), c.values.len()),
            ("/excitation/force", "N", 2000)
        );
        assert_eq!(c.values[1999], 1999.0);
        // time zero is the first message of the file (the foreign one at 50 ns)
        assert!(
            (c.times[0] - 50e-9).abs() < 1e-15 && (c.times[1] - 1050e-9).abs() < 1e-15,
            "{name}"
        );
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// 16 scalar channels (as many as a real run has), `/tf` and the scene: with this many
/// channel records a random order in the summary cannot pass by chance.
fn write_many(path: &Path) -> PathBuf {
    let mut setup = setup();
    setup.scalars = (0..16)
        .map(|i| ScalarChannel {
            // 8 groups: 16 schemas and 16 channels (with the envelopes) besides /tf and the
            // scene, for the summary's random order to show.
            topic: format!("/group_{}/sensor_{i:02}", i % 8),
            unit: "m/s^2".into(),
            description: format!("sensor {i}"),
        })
        .collect();
    let mut w = RecordingWriter::create(path, &setup, false).unwrap();
    for k in 0..3000u64 {
        let t = START_NS + k * 1_000_000_000 / RATE_HZ;
        let v: Vec<f64> = (0..16).map(|c| value(c % 3, k) * (c + 1) as f64).collect();
        w.write_scalars(t, &v).unwrap();
        if k % 10 == 0 {
            w.write_frames(t, &[pose(0, k), pose(1, k)]).unwrap();
        }
    }
    w.finish().unwrap()
}

/// Child half of `identical_input_gives_identical_bytes`: writes `write_many` to the path given.
#[test]
fn child_writes_recording() {
    let Ok(out) = std::env::var("CARVIB_RECORD_TEST_DETERMINISM_OUT") else {
        return;
    };
    write_many(Path::new(&out));
}

fn first_difference(a: &[u8], b: &[u8]) -> Option<usize> {
    a.iter()
        .zip(b)
        .position(|(x, y)| x != y)
        .or((a.len() != b.len()).then_some(a.len().min(b.len())))
}

/// Records of the summary section (after DataEnd): (opcode, first u16 of the body = id).
fn summary_records(data: &[u8]) -> Vec<(u8, u16)> {
    let mut pos = 8; // magic
    let mut out = Vec::new();
    let mut in_summary = false;
    while pos + 9 <= data.len() - 8 {
        let op = data[pos];
        let len = u64::from_le_bytes(data[pos + 1..pos + 9].try_into().unwrap()) as usize;
        let body = &data[pos + 9..pos + 9 + len];
        if in_summary && len >= 2 {
            out.push((op, u16::from_le_bytes([body[0], body[1]])));
        }
        in_summary |= op == 0x0f; // DataEnd
        pos += 9 + len;
    }
    out
}

/// Identical input gives a bit-identical file, in one process (every `HashMap` gets its own
/// random seed) and across processes; the summary lists schemas and channels by id and its CRC
/// is right.
#[test]
fn identical_input_gives_identical_bytes() {
    let dir = tmpdir("determinism");
    std::fs::create_dir_all(&dir).unwrap();
    let (a, b, c) = (dir.join("a.mcap"), dir.join("b.mcap"), dir.join("c.mcap"));
    write_many(&a);
    write_many(&b);
    let st = Command::new(std::env::current_exe().unwrap())
        .args([
            "child_writes_recording",
            "--exact",
            "--nocapture",
            "--test-threads=1",
        ])
        .env("CARVIB_RECORD_TEST_DETERMINISM_OUT", &c)
        .status()
        .unwrap();
    assert!(st.success());
    let [a, b, c] = [&a, &b, &c].map(|p| std::fs::read(p).unwrap());
    assert!(a.len() > 100_000);
    assert_eq!(
        first_difference(&a, &b),
        None,
        "two writes in one process differ"
    );
    assert_eq!(
        first_difference(&a, &c),
        None,
        "a write in another process differs"
    );

    let recs = summary_records(&a);
    let ids = |op: u8| -> Vec<u16> { recs.iter().filter(|r| r.0 == op).map(|r| r.1).collect() };
    assert_eq!(
        ids(0x03),
        (1..=18).collect::<Vec<u16>>(),
        "schema records in the summary"
    );
    assert_eq!(
        ids(0x04),
        (1..=18).collect::<Vec<u16>>(),
        "channel records in the summary"
    );
    // Footer: summary_start, summary_offset_start, summary_crc over summary + footer fields.
    let f = a.len() - 8 - 29;
    assert_eq!((a[f], &a[a.len() - 8..]), (0x02, &b"\x89MCAP0\r\n"[..]));
    let start = u64::from_le_bytes(a[f + 9..f + 17].try_into().unwrap()) as usize;
    let crc = u32::from_le_bytes(a[f + 25..f + 29].try_into().unwrap());
    assert_eq!(crc32fast::hash(&a[start..f + 25]), crc, "summary CRC");
    let r = read_recording(&dir.join("a.mcap"), None).unwrap();
    assert_eq!(r.channels.len(), 16);
    assert!(r.channels.iter().all(|c| c.values.len() == 3000));
    let _ = std::fs::remove_dir_all(&dir);
}

/// Log times at a wall-clock start (~1.8e18 ns): the log times are offset exactly, the
/// offset is in the metadata, and the times read back are bit-identical to those of the
/// same samples written with log time = simulation time (integer subtraction first).
#[test]
fn wall_clock_offset_keeps_times_exact() {
    let dir = tmpdir("offset");
    let n = 3_000;
    let plain = write(&dir.join("plain.mcap"), n);
    let mut s = setup();
    s.log_time_offset_ns = OFFSET_NS;
    let offset = write_setup(&dir.join("offset.mcap"), n, &s);
    let (a, b) = (
        read_recording(&plain, None).unwrap(),
        read_recording(&offset, None).unwrap(),
    );
    assert_eq!(a.log_time_offset_ns(), 0);
    assert_eq!(b.log_time_offset_ns(), OFFSET_NS);
    let tm = &b.metadata[TIME_METADATA];
    assert_eq!(tm["start_time"], "2026-12-17T09:33:20.123456789Z");
    assert_eq!(parse_time(&tm["start_time"]).unwrap(), OFFSET_NS);
    for (ca, cb) in a.channels.iter().zip(&b.channels) {
        assert_eq!(ca.values, cb.values);
        let same = ca
            .times
            .iter()
            .zip(&cb.times)
            .all(|(x, y)| x.to_bits() == y.to_bits());
        assert!(same, "{}: times differ", ca.topic);
        assert_eq!(ca.times[1], 0.001);
    }
    // The streaming reader agrees.
    let st = stream_recording(&offset, None).unwrap();
    let mut k = 0usize;
    for smp in st {
        let smp = smp.unwrap();
        let ch = &a.channels[smp.channel];
        let i = k / a.channels.len();
        assert_eq!(smp.time_s.to_bits(), ch.times[i].to_bits());
        k += 1;
    }
    assert_eq!(k, n as usize * a.channels.len());
    // Raw records: log time = offset + simulation time, /tf and scene stamps the same.
    let data = std::fs::read(&offset).unwrap();
    let mut first_tf = None;
    let mut scenes = Vec::new();
    for m in mcap::MessageStream::new(&data).unwrap() {
        let m = m.unwrap();
        assert!(m.log_time >= OFFSET_NS + START_NS);
        assert_eq!(m.publish_time, m.log_time);
        match m.channel.topic.as_str() {
            TF_TOPIC if first_tf.is_none() => first_tf = Some(m),
            SCENE_TOPIC => scenes.push(m),
            _ => {}
        }
    }
    let tf = first_tf.unwrap();
    assert_eq!(tf.log_time, OFFSET_NS + START_NS);
    let v = carvib_record::proto::decode_frame_transforms(&tf.data).unwrap();
    assert_eq!(v[0].timestamp_ns, tf.log_time);
    // 3 s of samples: a scene at +0, +1 s, +2 s.
    let st: Vec<u64> = scenes.iter().map(|m| m.log_time).collect();
    assert_eq!(
        st,
        (0..3)
            .map(|i| OFFSET_NS + START_NS + i * SCENE_REPUBLISH_NS)
            .collect::<Vec<_>>()
    );
    let v: serde_json::Value = serde_json::from_slice(&scenes[1].data).unwrap();
    let ts = &v["entities"][0]["timestamp"];
    assert_eq!(
        ts["sec"].as_u64().unwrap() * 1_000_000_000 + ts["nsec"].as_u64().unwrap(),
        scenes[1].log_time
    );
    // The time base cannot be set through the metadata, nor overflow.
    let mut bad = setup();
    bad.metadata.insert(TIME_METADATA.into(), BTreeMap::new());
    assert!(RecordingWriter::create(&dir.join("bad.mcap"), &bad, false).is_err());
    let mut big = setup();
    big.log_time_offset_ns = u64::MAX - 10;
    let mut w = RecordingWriter::create(&dir.join("big.mcap"), &big, false).unwrap();
    assert!(w.write_scalars(100, &[0.0; 4]).is_err());
    let _ = std::fs::remove_dir_all(&dir);
}

/// Scene metadata and text labels are written into every entity.
#[test]
fn scene_metadata_and_text() {
    let dir = tmpdir("scene_meta");
    let mut s = setup();
    s.scene_metadata = vec![("magnification".into(), "200".into())];
    s.shapes.push(Shape {
        frame: "middle_body".into(),
        kind: ShapeKind::Text {
            text: "motion ×200".into(),
            font_size: 14.0,
        },
        offset: [0.0, 0.0, 1.5],
        rotation: [0.0, 0.0, 0.0, 1.0],
        color: [0.5, 0.1, 0.6, 1.0],
    });
    let path = write_setup(&dir.join("rec.mcap"), 10, &s);
    let data = std::fs::read(&path).unwrap();
    let scene = mcap::MessageStream::new(&data)
        .unwrap()
        .map(|m| m.unwrap())
        .find(|m| m.channel.topic == SCENE_TOPIC)
        .unwrap();
    let v: serde_json::Value = serde_json::from_slice(&scene.data).unwrap();
    for e in v["entities"].as_array().unwrap() {
        assert_eq!(
            e["metadata"],
            serde_json::json!([{"key": "magnification", "value": "200"}])
        );
    }
    let texts = &v["entities"][0]["texts"];
    assert_eq!(texts[0]["text"], "motion ×200");
    assert_eq!(texts[0]["billboard"], true);
    let _ = std::fs::remove_dir_all(&dir);
}

/// Channels of different groups interleaved in the setup come back in the setup's order,
/// with their own values, from both readers.
#[test]
fn grouped_channels_read_back_in_setup_order() {
    let dir = tmpdir("groups_order");
    let ch = |t: &str| ScalarChannel {
        topic: t.into(),
        unit: "1".into(),
        description: String::new(),
    };
    let setup = RecordingSetup {
        scalars: vec![
            ch("/accel/a"),
            ch("/excitation/x"),
            ch("/accel/b"),
            ch("/y"),
        ],
        ..Default::default()
    };
    let path = dir.join("g.mcap");
    let mut w = RecordingWriter::create(&path, &setup, false).unwrap();
    for k in 0..250u64 {
        let v = [k as f64, -(k as f64), 0.5 * k as f64, 7.0];
        w.write_scalars(k * 1_000_000, &v).unwrap();
    }
    w.finish().unwrap();
    let r = read_recording(&path, None).unwrap();
    let topics: Vec<&str> = r.channels.iter().map(|c| c.topic.as_str()).collect();
    assert_eq!(topics, ["/accel/a", "/excitation/x", "/accel/b", "/y"]);
    assert_eq!(r.channels[1].values[3], -3.0);
    assert_eq!(r.channels[2].values[249], 124.5);
    assert_eq!(r.channels[3].values[0], 7.0);
    assert_eq!(r.channels[0].times[249], 249_000_000.0 * 1e-9);
    let s = carvib_record::stream_recording(&path, None).unwrap();
    let st: Vec<String> = s.channels().iter().map(|c| c.topic.clone()).collect();
    assert_eq!(st, topics);
    let mut rows = s.rows();
    let (mut t, mut v) = (vec![0.0; 4], vec![0.0; 4]);
    let mut n = 0;
    while rows.next_row(&mut t, &mut v).unwrap() {
        assert_eq!(v, [n as f64, -(n as f64), 0.5 * n as f64, 7.0]);
        n += 1;
    }
    assert_eq!(n, 250);
    let _ = std::fs::remove_dir_all(&dir);
}

/// A frame tree (child after its parent, parent written on `/tf`), a second scene and an
/// arrow showing a scalar channel: what the writer refuses and what it writes.
#[test]
fn frame_tree_extra_scene_and_channel_arrow() {
    let dir = tmpdir("tree");
    let mut s = setup();
    s.frames = vec![
        FrameDef::in_world("middle_body"),
        FrameDef {
            id: "wheel_fr".into(),
            parent: "middle_body".into(),
            slow: false,
        },
    ];
    s.extra_scenes = vec![ExtraScene {
        topic: "/vehicle/scene_strong".into(),
        shapes: s.shapes.clone(),
        metadata: vec![("Shown".into(), "x5".into())],
    }];
    s.arrows = vec![ChannelArrow {
        topic: "/rig/force_arrow".into(),
        frame: "middle_body".into(),
        offset: [0.1, 0.2, 0.3],
        direction: [0.0, 0.0, 1.0],
        channel: 2,
        metres_per_unit: 0.5,
        color: [1.0, 0.0, 0.0, 1.0],
    }];
    // A parent listed after its child, or unknown, is refused.
    let mut bad = s.clone();
    bad.frames.reverse();
    assert!(RecordingWriter::create(&dir.join("bad.mcap"), &bad, false).is_err());
    let mut bad = s.clone();
    bad.arrows[0].channel = 99;
    assert!(RecordingWriter::create(&dir.join("bad.mcap"), &bad, false).is_err());
    // A scene topic on a scalar group's topic or its envelope topic is refused.
    for t in ["/accel", "/excitation/envelope"] {
        let mut bad = s.clone();
        bad.extra_scenes[0].topic = t.into();
        assert!(
            RecordingWriter::create(&dir.join("bad.mcap"), &bad, false).is_err(),
            "{t}"
        );
    }
    let path = write_setup(&dir.join("rec.mcap"), 50, &s);
    let data = std::fs::read(&path).unwrap();
    let (mut tf, mut strong, mut arrows) = (0, 0, 0);
    for m in mcap::MessageStream::new(&data).unwrap() {
        let m = m.unwrap();
        if m.channel.topic == "/tf" {
            // Protobuf foxglove.FrameTransforms, each frame in its parent.
            assert_eq!(m.channel.message_encoding, "protobuf");
            let t = proto::decode_frame_transforms(&m.data).unwrap();
            let parents: Vec<(&str, &str)> = t
                .iter()
                .map(|t| (t.child_frame_id.as_str(), t.parent_frame_id.as_str()))
                .collect();
            assert_eq!(
                parents,
                [("middle_body", "world"), ("wheel_fr", "middle_body")]
            );
            assert!(t.iter().all(|t| t.timestamp_ns == m.log_time));
            tf += 1;
            continue;
        }
        let v: serde_json::Value = match m.channel.message_encoding.as_str() {
            "json" => serde_json::from_slice(&m.data).unwrap(),
            _ => continue,
        };
        match m.channel.topic.as_str() {
            "/vehicle/scene_strong" => {
                assert_eq!(v["entities"][0]["metadata"][0]["key"], "Shown");
                strong += 1;
            }
            "/rig/force_arrow" => {
                // The last value written of channel 2 (samples come before poses).
                let k = (m.log_time - s.log_time_offset_ns - START_NS) * RATE_HZ / 1_000_000_000;
                let f = value(2, k);
                arrows += 1;
                if f == 0.0 {
                    assert_eq!(v["entities"][0]["arrows"].as_array().unwrap().len(), 0);
                    continue;
                }
                let a = &v["entities"][0]["arrows"][0];
                let len = a["shaft_length"].as_f64().unwrap() + a["head_length"].as_f64().unwrap();
                assert!((len - 0.5 * f.abs()).abs() < 1e-12, "{len} for {f}");
                // Pointing up (+x turned onto +z: w = √½, y = −√½) or down by the sign.
                let y = a["pose"]["orientation"]["y"].as_f64().unwrap();
                assert!((y + f.signum() * std::f64::consts::FRAC_1_SQRT_2).abs() < 1e-12);
                // Below the point: the head at it when positive, the tail when negative.
                let z = a["pose"]["position"]["z"].as_f64().unwrap();
                let want = 0.3 - if f > 0.0 { len } else { 0.0 };
                assert!((z - want).abs() < 1e-12, "tail at z = {z}");
            }
            _ => {}
        }
    }
    assert_eq!((tf, arrows, strong), (5, 5, 1));
    let _ = std::fs::remove_dir_all(&dir);
}

/// Slow frames go on `/tf_slow` with the first and every 4th `write_frames` call, with the
/// arrows on them; `read_frames` joins them to the `/tf` message of their time; every pose
/// is on the 2^-30 grid, within half a step of what was passed (checked here without
/// `tf_round`: the value times 2^30 is a whole number).
#[test]
fn slow_frames_and_the_pose_grid() {
    let dir = tmpdir("slow");
    let mut s = setup();
    s.frames = vec![
        FrameDef::in_world("middle_body"),
        FrameDef {
            id: "wheel_fr".into(),
            parent: "middle_body".into(),
            slow: false,
        }
        .at_low_rate(),
    ];
    s.arrows = vec![ChannelArrow {
        topic: "/rig/force_arrow_strong".into(),
        frame: "wheel_fr".into(),
        offset: [0.0, 0.0, 0.3],
        direction: [0.0, 0.0, 1.0],
        channel: 2,
        metres_per_unit: 0.5,
        color: [1.0, 0.0, 0.0, 1.0],
    }];
    let path = write_setup(&dir.join("rec.mcap"), 95, &s);
    let data = std::fs::read(&path).unwrap();
    let (mut tf, mut slow, mut arrows) = (Vec::new(), Vec::new(), Vec::new());
    for m in mcap::MessageStream::new(&data).unwrap() {
        let m = m.unwrap();
        let t = (m.log_time - START_NS) / 10_000_000; // pose calls are 10 ms apart
        match m.channel.topic.as_str() {
            "/tf" => tf.push(t),
            "/tf_slow" => slow.push(t),
            "/rig/force_arrow_strong" => arrows.push(t),
            _ => continue,
        }
        if m.channel.topic.starts_with("/tf") {
            let tr = proto::decode_frame_transforms(&m.data).unwrap();
            assert_eq!(tr.len(), 1, "one frame on each topic");
            let want = if m.channel.topic == "/tf" {
                "middle_body"
            } else {
                "wheel_fr"
            };
            assert_eq!(tr[0].child_frame_id, want);
        }
    }
    assert_eq!(tf, (0..10).collect::<Vec<_>>());
    assert_eq!(slow, [0, 4, 8]);
    assert_eq!(
        arrows,
        [0, 4, 8],
        "an arrow on a slow frame at the slow rate"
    );
    let frames = carvib_record::read_frames(&path).unwrap();
    assert_eq!(frames.len(), 10);
    for (k, f) in frames.iter().enumerate() {
        assert_eq!(
            f.poses.len(),
            if k % 4 == 0 { 2 } else { 1 },
            "pose call {k}"
        );
        for (i, (_, p)) in f.poses.iter().enumerate() {
            let given = pose(i, 10 * k as u64);
            let got = p.translation.iter().chain(&p.rotation);
            let want = given.translation.iter().chain(&given.rotation);
            for (g, w) in got.zip(want) {
                let steps = g * (1u64 << 30) as f64;
                assert_eq!(steps, steps.round(), "{g} on the 2^-30 grid");
                assert!((g - w).abs() <= 0.5 / (1u64 << 30) as f64, "{g} vs {w}");
            }
        }
    }
    let _ = std::fs::remove_dir_all(&dir);
}
