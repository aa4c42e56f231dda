//! Time-domain (`run`) and linear-FRF studies: results per sample, identical for one job
//! and for shards, and the FRF study's peaks against the nominal linear FRF.

use carvib_study::{collect, run_shard, Prepared, ShardOptions, Study};
use std::path::{Path, PathBuf};

fn scenes() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../scenes")
        .canonicalize()
        .unwrap()
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("carvib-study-rf-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

#[test]
fn time_domain_samples_are_the_same_in_shards() {
    let d = tmp("run");
    // The BiW shaker with 1 Hz lines, 4 s per sample.
    let sc = std::fs::read_to_string(scenes().join("biw_shaker.toml"))
        .unwrap()
        .replace(
            "model = \"biw.toml\"",
            &format!("model = \"{}\"", scenes().join("biw.toml").display()),
        )
        .replace("resolution = 0.05", "resolution = 1.0")
        .replace("averages = 8", "averages = 2");
    std::fs::write(d.join("shaker.toml"), sc).unwrap();
    let study = r#"
[study]
scene = "shaker.toml"
analysis = "run"
seed = 3
[design]
kind = "monte-carlo"
samples = 3
[[parameter]]
name = "torsion_A"
key = "joints.A.dofs[0].stiffness"
distribution = "uniform"
min = 0.7
max = 1.3
[analysis]
duration = 4.0
channels = ["front_left", "rear_right"]
"#;
    let file = d.join("study.toml");
    std::fs::write(&file, study).unwrap();
    let p = Prepared::new(Study::open(&file).unwrap()).unwrap();
    assert_eq!(
        p.result_columns,
        [
            "front_left.peak",
            "front_left.peak_hz",
            "rear_right.peak",
            "rear_right.peak_hz"
        ]
    );
    let a = d.join("a");
    let o = run_shard(
        &p,
        &ShardOptions {
            jobs: 2,
            ..ShardOptions::local(&a)
        },
        &|_| {},
    )
    .unwrap();
    assert_eq!((o.evaluated, o.failed), (3, 0));
    let c = collect(&p, &a).unwrap();
    for r in &c.rows {
        assert!(r.values.iter().all(|v| v.is_finite()), "{r:?}");
    }
    // The run folders are removed unless `keep_runs`.
    assert!(!a.join("runs").join("sample-000000").exists());
    let b = d.join("b");
    for k in 0..2 {
        run_shard(
            &p,
            &ShardOptions {
                jobs: 1,
                shard: k,
                shards: 2,
                ..ShardOptions::local(&b)
            },
            &|_| {},
        )
        .unwrap();
    }
    collect(&p, &b).unwrap();
    assert_eq!(
        std::fs::read(a.join("results.csv")).unwrap(),
        std::fs::read(b.join("results.csv")).unwrap()
    );
    // Another noise realisation (a sample's derived seed, `vary_seed`) moves the FRF
    // estimate a little, not the linear system's peak by much.
    let v = p.values(0);
    let own = p.evaluate_values(&v, &d.join("s0")).unwrap().0;
    let other = p.evaluate_seeded(&v, &d.join("s1"), Some(12345)).unwrap().0;
    assert_eq!(own, c.rows[0].values[1..].to_vec());
    assert_ne!(own, other);
    assert!(
        (own[0] - other[0]).abs() < 0.5 * own[0],
        "{own:?} {other:?}"
    );
    let _ = std::fs::remove_dir_all(d);
}

#[test]
fn linear_frf_study_peaks_and_envelope() {
    let d = tmp("frf");
    let study = format!(
        r#"
[study]
scene = "{}"
analysis = "frf"
seed = 9
[design]
kind = "sobol"
samples = 16
[[parameter]]
name = "torsion_A"
key = "joints.A.dofs[0].stiffness"
distribution = "normal"
std = 0.1
[analysis]
resolution = 0.25
"#,
        scenes().join("biw_shaker.toml").display()
    );
    let file = d.join("study.toml");
    std::fs::write(&file, study).unwrap();
    let p = Prepared::new(Study::open(&file).unwrap()).unwrap();
    let out = d.join("out");
    run_shard(&p, &ShardOptions::local(&out), &|_| {}).unwrap();
    let c = collect(&p, &out).unwrap();
    assert_eq!(c.failed, 0);
    // The nominal peak frequency lies inside the sampled range; the envelope file has one
    // row per sample, whose maximum is that sample's peak of the envelope channel.
    let nominal = c.nominal.as_ref().unwrap();
    let np = p.param_columns.len();
    let s = &c.stats[np + 1];
    assert!(
        s.min <= nominal[1] && nominal[1] <= s.max,
        "{s:?} {}",
        nominal[1]
    );
    assert!(s.std > 0.0, "the peak moves with the torsion stiffness");
    for f in [
        "plots/frf_envelope.svg",
        "plots/scatter_matrix.svg",
        "plots/tornado_front_right.peak.svg",
        "plots/hist_front_right.peak_hz.svg",
    ] {
        let t = std::fs::read_to_string(out.join(f)).unwrap();
        assert!(t.starts_with("<svg") && t.len() > 1000, "{f}");
    }
    let env = std::fs::read_to_string(out.join("envelope-0-of-1.csv")).unwrap();
    assert_eq!(env.lines().count(), 16);
    for (line, r) in env.lines().zip(&c.rows) {
        let v: Vec<f64> = line.split(',').map(|x| x.parse().unwrap()).collect();
        assert_eq!(v[0] as usize, r.index);
        let max = v[1..].iter().copied().fold(0.0, f64::max);
        assert_eq!(max, r.values[np]);
    }
    let _ = std::fs::remove_dir_all(d);
}
