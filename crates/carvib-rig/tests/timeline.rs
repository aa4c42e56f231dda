//! The recording's timeline across simulation blocks (docs/recording.md, "Blocks"): every
//! block is marked (`/run/block` at its first and last sample, a `/run/log` line at its
//! start), a block that continues the one before shows no jump against the same run on one
//! core, a block from rest is marked as a jump, the analysis settings are written once,
//! and the stepped sine records its step frequency.
use carvib_rig::{run_scenario, RigOptions, RunOptions};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

const START_NS: u64 = 1_797_500_000_000_000_000;

fn data(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join(format!("tests/data/{name}.toml"))
}

fn run(name: &str, threads: usize) -> PathBuf {
    let sc = carvib_model::load_scenario(&data(name)).unwrap();
    let out = std::env::temp_dir().join(format!(
        "carvib-timeline-{}-{name}-{threads}",
        std::process::id()
    ));
    let _ = std::fs::remove_dir_all(&out);
    let opts = RunOptions {
        rig: RigOptions {
            threads,
            ..Default::default()
        },
        start_time_ns: Some(START_NS),
        ..Default::default()
    };
    run_scenario(&sc, &out, &opts, &|_| {}).unwrap();
    out
}

/// What the MCAP crate finds in a recording: JSON messages of `topics` (log time minus
/// the start, value) and the names of the metadata records, in file order.
struct Raw {
    json: BTreeMap<String, Vec<(u64, serde_json::Value)>>,
    metadata: Vec<String>,
}

fn raw(path: &Path) -> Raw {
    let data = std::fs::read(path).unwrap();
    let mut json: BTreeMap<String, Vec<(u64, serde_json::Value)>> = BTreeMap::new();
    for m in mcap::MessageStream::new(&data).unwrap() {
        let m = m.unwrap();
        if m.channel.message_encoding == "json" && m.channel.topic.starts_with("/run/") {
            let v: serde_json::Value = serde_json::from_slice(&m.data).unwrap();
            json.entry(m.channel.topic.clone())
                .or_default()
                .push((m.log_time - START_NS, v));
        }
    }
    let mut metadata = Vec::new();
    for r in mcap::read::LinearReader::new(&data).unwrap() {
        if let mcap::records::Record::Metadata(m) = r.unwrap() {
            metadata.push(m.name);
        }
    }
    Raw { json, metadata }
}

fn once(r: &Raw, name: &str) {
    let n = r.metadata.iter().filter(|m| *m == name).count();
    assert_eq!(
        n, 1,
        "metadata `{name}` written {n} times: {:?}",
        r.metadata
    );
}

/// Largest |jump| of `topic` between consecutive samples over the recording, and the jump
/// at the sample at time `t` (from the one before), both relative to the channel's peak.
fn jumps(rec: &carvib_record::Recording, topic: &str, t: f64) -> (f64, f64) {
    let c = rec.channel(topic).unwrap();
    let peak = c.values.iter().fold(0.0f64, |a, v| a.max(v.abs()));
    let i = c.times.iter().position(|&x| (x - t).abs() < 1e-9).unwrap();
    let d = |j: usize| (c.values[j] - c.values[j - 1]).abs() / peak;
    let largest = (1..c.values.len()).map(d).fold(0.0, f64::max);
    (largest, d(i))
}

/// The same channel of two runs at the same times: largest difference relative to the
/// channel's peak, over the samples from `t` on.
fn difference_from(
    a: &carvib_record::Recording,
    b: &carvib_record::Recording,
    topic: &str,
    t: f64,
) -> f64 {
    let (ca, cb) = (a.channel(topic).unwrap(), b.channel(topic).unwrap());
    assert_eq!(
        ca.times, cb.times,
        "{topic}: the two runs have other sample times"
    );
    let peak = ca.values.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    ca.times
        .iter()
        .zip(ca.values.iter().zip(&cb.values))
        .filter(|(x, _)| **x >= t - 1e-9)
        .map(|(_, (p, q))| (p - q).abs() / peak)
        .fold(0.0, f64::max)
}

/// Block markers: (time [s] from the first message, block, edge, start kind) per message,
/// and the log lines.
/// A `/run/block` message: time [s], block, edge, start kind.
type Marker = (f64, u64, String, String);

fn markers(r: &Raw) -> (Vec<Marker>, Vec<(u64, String)>) {
    let b = r.json["/run/block"]
        .iter()
        .map(|(t, v)| {
            (
                *t as f64 * 1e-9,
                v["block"].as_u64().unwrap(),
                v["edge"].as_str().unwrap().to_string(),
                v["start"].as_str().unwrap().to_string(),
            )
        })
        .collect();
    let l = r.json["/run/log"]
        .iter()
        .map(|(_, v)| {
            (
                v["level"].as_u64().unwrap(),
                v["message"].as_str().unwrap().to_string(),
            )
        })
        .collect();
    (b, l)
}

#[test]
fn road_halves_join_without_a_jump() {
    let two = run("four_post_road_short", 2);
    let one = run("four_post_road_short", 1);
    let r = raw(&two.join("recording.mcap"));
    once(&r, "carvib.analysis");
    let (b, logs) = markers(&r);
    assert_eq!(b.len(), 4, "{b:?}");
    assert_eq!(
        (b[2].1, b[2].2.as_str(), b[2].3.as_str()),
        (1, "start", "warmed up")
    );
    assert_eq!(logs.len(), 2);
    assert_eq!(
        logs[1].0, 2,
        "a continuing block is info, not a warning: {logs:?}"
    );
    // The seam: the first sample of block 2, one step after its marker.
    let rec2 = carvib_record::read_recording(&two.join("recording.mcap"), None).unwrap();
    let rec1 = carvib_record::read_recording(&one.join("recording.mcap"), None).unwrap();
    let dt = 1.0 / 1000.0;
    // Recording times count from the first message, block 1's first sample.
    let seam = ((b[2].0 - b[0].0) / dt).round() * dt;
    for topic in [
        "/excitation/post_fl_displacement",
        "/accel/body_front_left",
        "/accel/floor_driver_z",
    ] {
        if rec2.channel(topic).is_none() {
            continue;
        }
        let (largest, at_seam) = jumps(&rec2, topic, seam);
        // Against the one-core run from the seam on: the warm-up has taken the second
        // half to the same motion.
        let diff = difference_from(&rec2, &rec1, topic, seam);
        let later = difference_from(&rec2, &rec1, topic, seam + 2.0);
        eprintln!("{topic}: step at the seam {at_seam:.3e} of peak (largest step anywhere {largest:.3e}); two cores against one from the seam {diff:.3e} of peak, 2 s later {later:.3e}");
        assert!(at_seam < 0.5 * largest, "{topic}: the seam is a jump");
        if topic.starts_with("/excitation/") {
            // The road is a function of time: the same on both runs.
            assert_eq!(diff, 0.0, "{topic}");
        } else {
            // What is left of the second half's start from rest (the body's slow modes
            // and the struts' friction), dying out.
            assert!(
                diff < 0.1,
                "{topic}: differs from the one-core run by {diff:.3} of peak"
            );
            assert!(later < 0.5 * diff, "{topic}: {diff:.3} -> {later:.3}");
        }
    }
    for d in [two, one] {
        let _ = std::fs::remove_dir_all(d);
    }
}

#[test]
fn independent_blocks_are_marked_as_jumps() {
    // Broadband shaker noise: two independent records from rest.
    let out = run("shaker_short", 2);
    let r = raw(&out.join("recording.mcap"));
    once(&r, "carvib.analysis");
    let (b, logs) = markers(&r);
    let edges: Vec<(u64, &str, &str)> = b
        .iter()
        .map(|m| (m.1, m.2.as_str(), m.3.as_str()))
        .collect();
    assert_eq!(
        edges,
        [
            (0, "start", "from rest"),
            (0, "end", "from rest"),
            (1, "start", "from rest"),
            (1, "end", "from rest")
        ]
    );
    assert_eq!(logs[1].0, 3, "a jump is a warning: {logs:?}");
    assert!(logs[1].1.contains("jump"), "{logs:?}");
    // Marked where the jump is: block 2's marker at its first sample, right after
    // block 1's last one.
    let dt = 1e-3;
    assert!((b[2].0 - b[1].0 - dt).abs() < 1e-9, "{b:?}");
    decode_with_python(
        &out,
        serde_json::json!({"topics": ["/accel/body_front_right", "/excitation/shaker_force",
                                      "/tf", "/tf_slow", "/vehicle/scene", "/vehicle/scene_strong", "/rig/force_arrow",
                                      "/rig/force_arrow_strong", "/run/block", "/run/log"],
                           "blocks": 2, "jumps": [1], "once": ["carvib.analysis", "carvib"]}),
    );
    let _ = std::fs::remove_dir_all(out);
}

#[test]
fn stepped_sine_records_its_frequency_and_joins_its_blocks() {
    let two = run("hydropuls_short", 2);
    let one = run("hydropuls_short", 1);
    let r = raw(&two.join("recording.mcap"));
    once(&r, "carvib.analysis");
    let (b, _) = markers(&r);
    assert_eq!(b[2].3, "warmed up");
    let rec2 = carvib_record::read_recording(&two.join("recording.mcap"), None).unwrap();
    let rec1 = carvib_record::read_recording(&one.join("recording.mcap"), None).unwrap();
    // The step frequency: the schedule's 8, 8.5, …, 12 Hz, each held over its step.
    let f = rec2
        .channel("/excitation/frequency")
        .expect("frequency channel");
    let mut steps: Vec<f64> = f.values.clone();
    steps.dedup();
    let want: Vec<f64> = (0..9).map(|i| 8.0 + 0.5 * i as f64).collect();
    assert_eq!(steps, want);
    assert_eq!(
        rec1.channel("/excitation/frequency").unwrap().values,
        f.values
    );
    decode_with_python(
        &two,
        serde_json::json!({"topics": ["/excitation/frequency", "/excitation/post_rl_displacement",
                                      "/tf", "/tf_slow", "/vehicle/scene", "/vehicle/scene_strong", "/run/block", "/run/log"],
                           "blocks": 2, "jumps": [], "once": ["carvib.analysis"]}),
    );
    let seam = ((b[2].0 - b[0].0) / 1e-3).round() * 1e-3;
    for topic in ["/excitation/post_rl_displacement", "/accel/body_rear_left"] {
        let (largest, at_seam) = jumps(&rec2, topic, seam);
        let diff = difference_from(&rec2, &rec1, topic, seam);
        eprintln!("{topic}: step at the seam {at_seam:.3e} of peak (largest {largest:.3e}); two cores against one from the seam {diff:.3e} of peak");
        // The one-core run is the oracle (a sine's step between samples is large anyway).
        if topic.starts_with("/excitation/") {
            assert_eq!(diff, 0.0, "{topic}");
        } else {
            // What is left of the second block's start from rest, dying out.
            let later = difference_from(&rec2, &rec1, topic, seam + 0.5);
            assert!(
                diff < 0.2,
                "{topic}: differs from the one-core run by {diff:.3} of peak"
            );
            assert!(later < 0.5 * diff, "{topic}: {diff:.3} -> {later:.3}");
        }
    }
    for d in [two, one] {
        let _ = std::fs::remove_dir_all(d);
    }
}

/// `tests/python/decode_topics.py` on `out/recording.mcap`: every message of every topic
/// decoded by the Python `mcap` reader, the block markers checked against `expected`.
/// Skipped with a loud message without python3 and its modules, unless
/// CARVIB_REQUIRE_PYTHON=1 (then a failure).
fn decode_with_python(out: &Path, expected: serde_json::Value) {
    let ok = std::process::Command::new("python3")
        .args(["-c", "import mcap, mcap_protobuf"])
        .status()
        .map(|s| s.success())
        .unwrap_or(false);
    if !ok {
        let msg = "python3 with mcap and mcap_protobuf not available: decode_topics.py NOT RUN (pip install -r tests/python/requirements.txt)";
        if std::env::var_os("CARVIB_REQUIRE_PYTHON").is_some_and(|v| v != "0") {
            panic!("{msg}");
        }
        eprintln!("\n!!!!!!!! SKIPPED: {msg} !!!!!!!!\n");
        return;
    }
    let exp = out.join("decode_expected.json");
    std::fs::write(&exp, expected.to_string()).unwrap();
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../tests/python/decode_topics.py");
    let o = std::process::Command::new("python3")
        .arg(script)
        .arg(out.join("recording.mcap"))
        .arg(&exp)
        .output()
        .unwrap();
    eprintln!(
        "{}{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    );
    assert!(
        o.status.success(),
        "decode_topics.py failed on {}",
        out.display()
    );
}
