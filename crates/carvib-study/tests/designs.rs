//! Saltelli (Sobol indices) and full-factorial studies of the vehicle's modes, end to end.

use carvib_study::{collect, run_shard, Prepared, ShardOptions, Study};
use std::path::{Path, PathBuf};

fn vehicle() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../scenes/vehicle.toml")
        .canonicalize()
        .unwrap()
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("carvib-study-d-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

#[test]
fn saltelli_study_gives_sobol_indices_of_the_engine_modes() {
    let d = tmp("saltelli");
    let f = d.join("s.toml");
    std::fs::write(
        &f,
        format!(
            r#"[study]
scene = "{}"
analysis = "modes"
seed = 1
[design]
kind = "saltelli"
samples = 64
[[parameter]]
name = "engine_mount_k"
keys = ["joints.engine_mount_right.dofs[0].stiffness", "springs.engine_mount_left_z.stiffness"]
distribution = "uniform"
min = 0.8
max = 1.2
[[parameter]]
name = "arb_k"
key = "springs.anti_roll_bar_*.stiffness"
distribution = "uniform"
min = 0.8
max = 1.2
[analysis]
modes = ["engine bounce", "engine roll"]
[results]
key = ["m8_engine_bounce.f_hz"]
"#,
            vehicle().display()
        ),
    )
    .unwrap();
    let p = Prepared::new(Study::open(&f).unwrap()).unwrap();
    assert_eq!(p.study.total_samples(), 64 * 4);
    let out = d.join("out");
    run_shard(&p, &ShardOptions::local(&out), &|_| {}).unwrap();
    let c = collect(&p, &out).unwrap();
    let sobol = c.sobol.as_ref().unwrap();
    let r = p
        .result_columns
        .iter()
        .position(|c| c == "m8_engine_bounce.f_hz")
        .unwrap();
    let s = &sobol[r];
    // The engine bounce frequency is the engine mounts' (nearly additive): S1 ≈ ST ≈ 1
    // for them, ≈ 0 for the anti-roll bars.
    assert!(s.first[0] > 0.9 && s.total[0] > 0.9, "{s:?}");
    assert!(s.first[1].abs() < 0.05 && s.total[1] < 0.05, "{s:?}");
    assert_eq!(s.n, 64);
    let md = std::fs::read_to_string(out.join("summary.md")).unwrap();
    assert!(md.contains("## Sobol indices"), "{md}");
    assert!(!md.contains(" **S1 > ST** |"), "{md}");
    assert!(
        s.first_ci[0][0] < s.first[0] && s.first[0] < s.first_ci[0][1],
        "{s:?}"
    );
    for f in [
        "sobol_m8_engine_bounce.f_hz.svg",
        "sobol_convergence_m8_engine_bounce.f_hz.svg",
    ] {
        let svg = std::fs::read_to_string(out.join("plots").join(f)).unwrap();
        assert!(svg.contains("engine_mount_k"), "{f}");
    }
    let sens = std::fs::read_to_string(out.join("sensitivity.csv")).unwrap();
    assert!(sens.starts_with(
        "result,parameter,spearman,sobol_first,sobol_first_lo,sobol_first_hi,sobol_total,sobol_total_lo,sobol_total_hi,first_above_total\n"
    ));
    let _ = std::fs::remove_dir_all(d);
}

#[test]
fn full_factorial_study_visits_every_level_combination() {
    let d = tmp("ff");
    let f = d.join("s.toml");
    std::fs::write(
        &f,
        format!(
            r#"[study]
scene = "{}"
analysis = "modes"
[design]
kind = "full-factorial"
[[parameter]]
name = "top_mount_k"
key = "joints.top_mount_*.dofs[0].stiffness"
levels = [0.8, 1.0, 1.2]
[[parameter]]
name = "tyre_kz"
key = "tyres.*.tir.VERTICAL_STIFFNESS"
levels = [200000.0, 240000.0]
absolute = true
[analysis]
modes = [20]
"#,
            vehicle().display()
        ),
    )
    .unwrap();
    let p = Prepared::new(Study::open(&f).unwrap()).unwrap();
    assert_eq!(p.study.total_samples(), 6);
    let v: Vec<Vec<f64>> = (0..6).map(|i| p.values(i)).collect();
    assert_eq!(
        v,
        vec![
            vec![480000.0, 200000.0],
            vec![480000.0, 240000.0],
            vec![600000.0, 200000.0],
            vec![600000.0, 240000.0],
            vec![720000.0, 200000.0],
            vec![720000.0, 240000.0],
        ]
    );
    let out = d.join("out");
    run_shard(&p, &ShardOptions::local(&out), &|_| {}).unwrap();
    let c = collect(&p, &out).unwrap();
    assert_eq!(c.failed, 0);
    // The middle-body roll frequency falls as the top mounts stiffen (as the Monte Carlo
    // study's rank correlation of −0.94 says), and rises with the tyre stiffness.
    let f = |i: usize| c.rows[i].values[2];
    assert!(f(0) > f(2) && f(2) > f(4), "{:?}", c.rows);
    assert!(f(1) > f(0) && f(3) > f(2) && f(5) > f(4), "{:?}", c.rows);
    let _ = std::fs::remove_dir_all(d);
}

fn shipped_study() -> (PathBuf, String) {
    let f = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenes/study_modes.toml");
    let text = std::fs::read_to_string(&f).unwrap();
    // Parsed from text under another name next to the shipped study (its scene path).
    (f.with_file_name("study_modes_extend_test.toml"), text)
}

/// A finished 200-sample Monte Carlo study extended to 400 in the same folder, with a
/// comment, the name and the plot settings edited too: the hash is the same, the 200
/// finished samples are kept (not evaluated again) and are the first 200 rows of the
/// 400-sample results byte for byte.
#[test]
fn extending_a_monte_carlo_study_keeps_the_finished_samples() {
    let (f, text) = shipped_study();
    let text = text.replace("[results]\n", "[results]\nplots = false\n");
    let a = Prepared::new(Study::parse(&f, &text).unwrap()).unwrap();
    let dir = tmp("extend");
    let o = run_shard(&a, &ShardOptions::local(&dir), &|_| {}).unwrap();
    assert_eq!((o.evaluated, o.skipped), (200, 0));
    collect(&a, &dir).unwrap();
    let first = std::fs::read_to_string(dir.join("results.csv")).unwrap();
    let text400 = text
        .replace("samples = 200", "samples = 400   # extended")
        .replace("name = \"Vehicle modes", "name = \"Extended vehicle modes")
        .replace("plots = false", "plots = false\nplot_format = \"png\"")
        + "\n# a new comment\n";
    let b = Prepared::new(Study::parse(&f, &text400).unwrap()).unwrap();
    assert_eq!(
        a.hash, b.hash,
        "comments, name, plots and the sample count are not hashed"
    );
    let o = run_shard(&b, &ShardOptions::local(&dir), &|_| {}).unwrap();
    assert_eq!((o.evaluated, o.skipped), (200, 200));
    let c = collect(&b, &dir).unwrap();
    assert_eq!(c.rows.len(), 400);
    let all = std::fs::read_to_string(dir.join("results.csv")).unwrap();
    let head: Vec<&str> = all.lines().take(201).collect();
    assert_eq!(head, first.lines().collect::<Vec<_>>());
    // Back to 200 samples in the folder of 400: refused (only more are kept).
    let e = collect(&a, &dir).err().unwrap().to_string();
    assert!(e.contains("a shard of another study"), "{e}");
    let _ = std::fs::remove_dir_all(dir);
}

/// A Latin hypercube's strata depend on the sample count: a larger one is another study.
#[test]
fn a_latin_hypercube_is_not_extended() {
    let (f, text) = shipped_study();
    let text = text
        .replace("kind = \"monte-carlo\"", "kind = \"latin-hypercube\"")
        .replace("samples = 200", "samples = 3");
    let a = Prepared::new(Study::parse(&f, &text).unwrap()).unwrap();
    let b = Prepared::new(Study::parse(&f, &text.replace("samples = 3", "samples = 6")).unwrap())
        .unwrap();
    assert_ne!(a.hash, b.hash);
    let dir = tmp("lhs-extend");
    run_shard(&a, &ShardOptions::local(&dir), &|_| {}).unwrap();
    let err = run_shard(&b, &ShardOptions::local(&dir), &|_| {})
        .err()
        .unwrap();
    // The error carries both studies' hash and sample count.
    match &err {
        carvib_study::Error::ForeignShard {
            found_hash,
            found_samples,
            hash,
            samples,
            extensible,
            ..
        } => {
            assert_eq!((found_hash, hash), (&a.hash, &b.hash));
            assert_eq!((*found_samples, *samples, *extensible), (3, 6, false));
        }
        other => panic!("expected ForeignShard, found {other:?}"),
    }
    let e = err.to_string();
    assert!(
        e.contains("a shard of another study") && e.contains("Latin hypercube"),
        "{e}"
    );
    // A shard K/N with K >= N is refused before the folder is touched.
    let mut bad = ShardOptions::local(&dir);
    (bad.shard, bad.shards) = (2, 2);
    assert!(matches!(
        run_shard(&a, &bad, &|_| {}),
        Err(carvib_study::Error::BadShard {
            shard: 2,
            shards: 2
        })
    ));
    let _ = std::fs::remove_dir_all(dir);
}

/// Correlated tolerances through the study file: `[correlation]` with a Spearman matrix
/// gives parameter columns with that rank correlation (within 3 standard errors), and
/// triangular / beta / empirical distributions keep their support.
#[test]
fn correlated_and_new_distributions_in_a_study_file() {
    let d = tmp("copula");
    let values = d.join("mount_k.csv");
    std::fs::write(
        &values,
        "# measured factors\nfactor\n0.9\n0.95\n1.0\n1.02\n1.1\n",
    )
    .unwrap();
    let f = d.join("c.toml");
    let text = format!(
        r#"[study]
scene = "{}"
analysis = "modes"
seed = 3
[design]
kind = "monte-carlo"
samples = 2
[[parameter]]
name = "a"
key = "joints.top_mount_*.dofs[0].stiffness"
distribution = "triangular"
min = 0.8
mode = 0.9
max = 1.3
[[parameter]]
name = "b"
key = "springs.anti_roll_bar_*.stiffness"
distribution = "beta"
alpha = 2.0
beta = 5.0
min = 0.5
max = 1.5
[[parameter]]
name = "c"
key = "tyres.*.tir.VERTICAL_STIFFNESS"
distribution = "empirical"
file = "mount_k.csv"
column = "factor"
[correlation]
parameters = ["a", "b"]
spearman = [[1.0, 0.7], [0.7, 1.0]]
"#,
        vehicle().display()
    );
    std::fs::write(&f, &text).unwrap();
    let p = Prepared::new(Study::open(&f).unwrap()).unwrap();
    // The design's values without evaluating samples: 3000 of them.
    let n = 3000;
    let s3 = Study::parse(&f, &text.replace("samples = 2", "samples = 3000")).unwrap();
    let p3 = Prepared::new(s3).unwrap();
    let v: Vec<Vec<f64>> = (0..n).map(|i| p3.values(i)).collect();
    let nom = &p3.nominal;
    let col = |j: usize| -> Vec<f64> { v.iter().map(|r| r[j] / nom[j]).collect() };
    let rho = carvib_study::stats::spearman(&col(0), &col(1));
    let se = (1.0 - 0.49) / ((n - 1) as f64).sqrt();
    assert!((rho - 0.7).abs() < 3.0 * se, "ρs = {rho}");
    assert!(col(0).iter().all(|x| (0.8..=1.3).contains(x)));
    assert!(col(1).iter().all(|x| (0.5..=1.5).contains(x)));
    let allowed = [0.9, 0.95, 1.0, 1.02, 1.1];
    assert!(col(2)
        .iter()
        .all(|x| allowed.iter().any(|a| (a - x).abs() < 1e-12)));
    // c is not correlated with a.
    let r02 = carvib_study::stats::spearman(&col(0), &col(2));
    assert!(r02.abs() < 0.06, "{r02}");
    // The values file is part of the hash.
    std::fs::write(&values, "factor\n0.9\n0.95\n1.0\n1.02\n1.2\n").unwrap();
    let q = Prepared::new(Study::open(&f).unwrap()).unwrap();
    assert_ne!(p.hash, q.hash);
    // Errors name the key.
    for (edit, want) in [
        (text.replace("0.7], [0.7", "0.7], [0.6"), "not symmetric"),
        (
            text.replace("mode = 0.9", "mode = 1.4"),
            "`parameter[0].mode`",
        ),
        (
            text.replace("column = \"factor\"", "column = \"k\""),
            "no column `k`",
        ),
        (
            text.replace("kind = \"monte-carlo\"", "kind = \"saltelli\""),
            "`correlation`",
        ),
        (
            text.replace("alpha = 2.0", "alpha = -1.0"),
            "`parameter[1].alpha`",
        ),
    ] {
        std::fs::write(&f, &edit).unwrap();
        let e = Study::open(&f).err().unwrap().to_string();
        assert!(e.contains(want), "{want}: {e}");
    }
    let _ = std::fs::remove_dir_all(d);
}

/// Morris screening of the engine modes: 6 trajectories of 2 parameters (18 samples). The
/// engine bounce frequency moves with the engine mounts, hardly with the anti-roll bars;
/// the effects are in summary.md and sensitivity.csv.
#[test]
fn morris_screening_ranks_the_engine_mounts_first() {
    let d = tmp("morris");
    let f = d.join("m.toml");
    std::fs::write(
        &f,
        format!(
            r#"[study]
scene = "{}"
analysis = "modes"
seed = 2
[design]
kind = "morris"
samples = 6
levels = 4
[[parameter]]
name = "engine_mount_k"
keys = ["joints.engine_mount_right.dofs[0].stiffness", "springs.engine_mount_left_z.stiffness"]
distribution = "uniform"
min = 0.8
max = 1.2
[[parameter]]
name = "arb_k"
key = "springs.anti_roll_bar_*.stiffness"
distribution = "uniform"
min = 0.8
max = 1.2
[analysis]
modes = ["engine bounce"]
[results]
plots = false
"#,
            vehicle().display()
        ),
    )
    .unwrap();
    let p = Prepared::new(Study::open(&f).unwrap()).unwrap();
    assert_eq!(p.study.total_samples(), 18);
    let out = d.join("out");
    run_shard(&p, &ShardOptions::local(&out), &|_| {}).unwrap();
    let c = collect(&p, &out).unwrap();
    let r = p
        .result_columns
        .iter()
        .position(|c| c == "m8_engine_bounce.f_hz")
        .unwrap();
    let m = &c.morris.as_ref().unwrap()[r];
    assert_eq!(m.effects, vec![6, 6]);
    assert!(m.mu[0] > 0.0, "stiffer mounts, higher frequency: {m:?}");
    assert!(m.mu_star_scaled[0] > 20.0 * m.mu_star_scaled[1], "{m:?}");
    let md = std::fs::read_to_string(out.join("summary.md")).unwrap();
    assert!(md.contains("## Morris elementary effects"), "{md}");
    let sens = std::fs::read_to_string(out.join("sensitivity.csv")).unwrap();
    assert!(sens
        .lines()
        .next()
        .unwrap()
        .ends_with(",morris_mu,morris_mu_star,morris_sigma,morris_mu_star_scaled"));
    let _ = std::fs::remove_dir_all(d);
}
