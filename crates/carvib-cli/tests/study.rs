//! `carvib study`: errors of a bad study file, shards from the job-array environment,
//! collect refusing another study's shards, and a real Slurm job array (4 tasks + the
//! dependent collect job) giving the local run's results byte for byte.

use std::path::{Path, PathBuf};
use std::process::Command;

fn bin() -> &'static str {
    env!("CARGO_BIN_EXE_carvib")
}

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("carvib-cli-study-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// A small study of the vehicle's modes (Latin hypercube, 12 samples, 2 parameters).
fn small_study(dir: &Path, seed: u64) -> PathBuf {
    let scene = root().join("scenes/vehicle.toml").canonicalize().unwrap();
    let f = dir.join("small.toml");
    std::fs::write(
        &f,
        format!(
            r#"[study]
name = "small"
scene = "{}"
analysis = "modes"
seed = {seed}

[design]
kind = "latin-hypercube"
samples = 12

[[parameter]]
name = "top_mount_k"
key = "joints.top_mount_*.dofs[0].stiffness"
distribution = "uniform"
min = 0.8
max = 1.2

[[parameter]]
name = "tyre_kz"
key = "tyres.*.tir.VERTICAL_STIFFNESS"
distribution = "normal"
std = 0.05

[analysis]
modes = [8, 9, "middle_body roll"]
"#,
            scene.display()
        ),
    )
    .unwrap();
    f
}

fn carvib(args: &[&str], env: &[(&str, &str)]) -> std::process::Output {
    let mut c = Command::new(bin());
    c.args(args);
    for v in [
        "SLURM_ARRAY_TASK_ID",
        "SLURM_ARRAY_TASK_COUNT",
        "SLURM_ARRAY_TASK_MIN",
        "JOB_COMPLETION_INDEX",
        "CARVIB_SHARDS",
    ] {
        c.env_remove(v);
    }
    for (k, v) in env {
        c.env(k, v);
    }
    c.output().unwrap()
}

fn stderr(o: &std::process::Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

#[test]
fn bad_study_files_name_file_line_and_key() {
    let d = tmp("bad");
    let good = std::fs::read_to_string(small_study(&d, 1)).unwrap();
    for (edit, want) in [
        (
            good.replace("std = 0.05", "std = 0.05\nspread = 2"),
            vec!["small.toml:", "unknown field `spread`"],
        ),
        (
            good.replace(
                "tyres.*.tir.VERTICAL_STIFFNESS",
                "tyres.*.tir.VERTICAL_STIFNESS",
            ),
            vec![
                "small.toml:20: `parameter[1].key`",
                "no numeric value",
                "nearest keys",
            ],
        ),
        (
            good.replace("distribution = \"normal\"", "distribution = \"gauss\""),
            vec!["small.toml:21: `parameter[1].distribution`", "\"gauss\""],
        ),
        (
            good.replace("min = 0.8", "min = 1.3"),
            vec!["`parameter[0].max`", "min < max"],
        ),
        (
            good.replace("kind = \"latin-hypercube\"", "kind = \"latin\""),
            vec!["small.toml:7: `design.kind`", "\"latin-hypercube\""],
        ),
        (
            good.replace("\"middle_body roll\"", "\"middle body roll\""),
            vec!["`analysis.modes[2]`", "no nominal mode is labelled"],
        ),
    ] {
        let f = d.join("small.toml");
        std::fs::write(&f, edit).unwrap();
        let o = carvib(&["study", f.to_str().unwrap(), "-q"], &[]);
        assert!(!o.status.success());
        let e = stderr(&o);
        for w in want {
            assert!(e.contains(w), "expected `{w}` in: {e}");
        }
    }
    let _ = std::fs::remove_dir_all(d);
}

#[test]
fn shards_from_the_environment_collect_to_the_local_results() {
    let d = tmp("env");
    let f = small_study(&d, 3);
    let f = f.to_str().unwrap();
    let local = d.join("local");
    let o = carvib(
        &["study", f, "--out", local.to_str().unwrap(), "--jobs", "2"],
        &[],
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(stdout.contains("## Sensitivity"), "{stdout}");
    let sharded = d.join("sharded");
    let s = sharded.to_str().unwrap();
    // Slurm array 1-3 (TASK_MIN 1) and a Kubernetes Indexed Job: three shards.
    for (k, env) in [
        (
            0,
            vec![
                ("SLURM_ARRAY_TASK_ID", "1"),
                ("SLURM_ARRAY_TASK_MIN", "1"),
                ("SLURM_ARRAY_TASK_COUNT", "3"),
            ],
        ),
        (
            1,
            vec![("JOB_COMPLETION_INDEX", "1"), ("CARVIB_SHARDS", "3")],
        ),
    ] {
        let o = carvib(&["study", f, "--out", s, "--jobs", "1"], &env);
        assert!(o.status.success(), "{}", stderr(&o));
        assert!(sharded.join(format!("shard-{k}-of-3.csv")).exists());
        assert!(
            stderr(&o).contains("carvib study collect"),
            "{}",
            stderr(&o)
        );
    }
    let o = carvib(&["study", "collect", s], &[]);
    assert!(!o.status.success());
    assert!(
        stderr(&o).contains("4 of 12 samples missing"),
        "{}",
        stderr(&o)
    );
    let o = carvib(&["study", f, "--out", s, "--shard", "2/3", "-q"], &[]);
    assert!(o.status.success(), "{}", stderr(&o));
    let o = carvib(&["study", "collect", s], &[]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(
        std::fs::read(sharded.join("results.csv")).unwrap(),
        std::fs::read(local.join("results.csv")).unwrap()
    );
    // JOB_COMPLETION_INDEX without the shard count is an error, not a silent full run.
    let o = carvib(&["study", f, "--out", s], &[("JOB_COMPLETION_INDEX", "0")]);
    assert!(!o.status.success());
    assert!(stderr(&o).contains("CARVIB_SHARDS"), "{}", stderr(&o));
    // Another seed is another study: refused in the same folder.
    std::fs::write(
        d.join("small.toml"),
        std::fs::read_to_string(f)
            .unwrap()
            .replace("seed = 3", "seed = 4"),
    )
    .unwrap();
    let o = carvib(&["study", "collect", s], &[]);
    assert!(!o.status.success());
    assert!(
        stderr(&o).contains("a shard of another study"),
        "{}",
        stderr(&o)
    );
    let _ = std::fs::remove_dir_all(d);
}

fn have(cmd: &str) -> bool {
    Command::new("sh")
        .args(["-c", &format!("command -v {cmd}")])
        .output()
        .map(|o| o.status.success())
        .unwrap_or(false)
}

/// A 4-task Slurm array of the small study (`sbatch --wait`), then the dependent collect
/// job; its results.csv must be the local run's byte for byte. Skips (with the reason)
/// without Slurm unless CARVIB_REQUIRE_SLURM=1 (CI, which starts a one-node cluster with
/// deploy/slurm/local-cluster.sh).
#[test]
fn slurm_job_array_matches_the_local_run() {
    let require = std::env::var("CARVIB_REQUIRE_SLURM").as_deref() == Ok("1");
    let reason = if !have("sbatch") {
        Some("`sbatch` is not on PATH".to_string())
    } else {
        let o = Command::new("sinfo").args(["-h", "-o", "%T"]).output();
        match o {
            Ok(o)
                if o.status.success() && !String::from_utf8_lossy(&o.stdout).trim().is_empty() =>
            {
                None
            }
            Ok(o) => Some(format!(
                "no Slurm cluster answers (sinfo: {})",
                String::from_utf8_lossy(&o.stderr).trim()
            )),
            Err(e) => Some(format!("sinfo: {e}")),
        }
    };
    if let Some(r) = reason {
        if require {
            panic!(
                "CARVIB_REQUIRE_SLURM=1 but {r}: start one with `deploy/slurm/local-cluster.sh up`"
            );
        }
        eprintln!("SKIPPED slurm_job_array_matches_the_local_run: {r} (deploy/slurm/local-cluster.sh up starts a one-node cluster; CARVIB_REQUIRE_SLURM=1 makes this a failure)");
        return;
    }
    let d = tmp("slurm");
    let f = small_study(&d, 5);
    let local = d.join("local");
    let o = carvib(
        &[
            "study",
            f.to_str().unwrap(),
            "--out",
            local.to_str().unwrap(),
            "-q",
        ],
        &[],
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let out = d.join("slurm");
    std::fs::create_dir_all(&out).unwrap();
    let script = root()
        .join("deploy/slurm/study.sbatch")
        .canonicalize()
        .unwrap();
    let sbatch = |args: &[&str]| {
        let o = Command::new("timeout")
            .arg("600")
            .arg("sbatch")
            .args(args)
            .env("CARVIB", bin())
            .current_dir(&d)
            .output()
            .unwrap();
        let logs: Vec<String> = std::fs::read_dir(&out)
            .unwrap()
            .filter_map(|e| e.ok())
            .filter(|e| e.file_name().to_string_lossy().starts_with("slurm-"))
            .map(|e| std::fs::read_to_string(e.path()).unwrap_or_default())
            .collect();
        assert!(
            o.status.success(),
            "sbatch {args:?}: {}{}\nlogs:\n{}",
            String::from_utf8_lossy(&o.stdout),
            stderr(&o),
            logs.join("\n")
        );
        let id = String::from_utf8_lossy(&o.stdout).trim().to_string();
        id.split(';').next().unwrap().to_string()
    };
    let log = format!("--output={}/slurm-%A_%a.out", out.display());
    let id = sbatch(&[
        "--parsable",
        "--wait",
        "--array=0-3",
        &log,
        script.to_str().unwrap(),
        "run",
        f.to_str().unwrap(),
        out.to_str().unwrap(),
    ]);
    for k in 0..4 {
        assert!(
            out.join(format!("shard-{k}-of-4.csv")).exists(),
            "shard {k}"
        );
    }
    let dep = format!("--dependency=afterok:{id}");
    let clog = format!("--output={}/slurm-collect-%j.out", out.display());
    sbatch(&[
        "--parsable",
        "--wait",
        &dep,
        "--kill-on-invalid-dep=yes",
        &clog,
        script.to_str().unwrap(),
        "collect",
        out.to_str().unwrap(),
    ]);
    assert_eq!(
        std::fs::read(out.join("results.csv")).unwrap(),
        std::fs::read(local.join("results.csv")).unwrap(),
        "Slurm shards collected = the local run"
    );
    let _ = std::fs::remove_dir_all(d);
}

/// Every number of the shipped study files, replaced by NaN, ±inf, 0, −1, a huge value and
/// a non-integer: `carvib study` either runs or stops with a one-line error — no panic,
/// no hang.
#[test]
fn every_numeric_input_of_the_study_files_is_validated() {
    use toml::{Table, Value};
    fn leaves(v: &Value, path: &mut Vec<String>, out: &mut Vec<Vec<String>>) {
        match v {
            Value::Integer(_) | Value::Float(_) => out.push(path.clone()),
            Value::Table(t) => {
                for (k, x) in t {
                    path.push(k.clone());
                    leaves(x, path, out);
                    path.pop();
                }
            }
            Value::Array(a) => {
                for (i, x) in a.iter().enumerate() {
                    path.push(format!("#{i}"));
                    leaves(x, path, out);
                    path.pop();
                }
            }
            _ => {}
        }
    }
    fn leaf_mut<'a>(v: &'a mut Value, path: &[String]) -> &'a mut Value {
        path.iter().fold(v, |v, k| match k.strip_prefix('#') {
            Some(i) => &mut v.as_array_mut().unwrap()[i.parse::<usize>().unwrap()],
            None => v.as_table_mut().unwrap().get_mut(k).unwrap(),
        })
    }
    let d = tmp("numeric");
    let mut runs = 0;
    for (file, fast) in [
        ("study_modes.toml", "samples = 4"),
        ("study_ride.toml", "samples = 1"),
    ] {
        let text = std::fs::read_to_string(root().join("scenes").join(file)).unwrap();
        let mut t: Table = text.parse().unwrap();
        let scene = t["study"]["scene"].as_str().unwrap().to_string();
        let scene = root().join("scenes").join(scene).canonicalize().unwrap();
        t["study"]
            .as_table_mut()
            .unwrap()
            .insert("scene".into(), Value::String(scene.display().to_string()));
        let samples: Table = fast.parse().unwrap();
        t["design"]
            .as_table_mut()
            .unwrap()
            .insert("samples".into(), samples["samples"].clone());
        let ride = file.contains("ride");
        if ride {
            // Short runs: the number replacements below check the study's validation, not
            // the simulation.
            t["analysis"]
                .as_table_mut()
                .unwrap()
                .insert("duration".into(), Value::Float(6.5));
        }
        let mut ls = Vec::new();
        leaves(&Value::Table(t.clone()), &mut Vec::new(), &mut ls);
        for path in ls {
            // A time-domain sample per case is slow in a debug build: only the values that
            // must be refused before any sample runs.
            let values: &[f64] = if ride {
                &[f64::NAN, f64::INFINITY, -1.0]
            } else {
                &[
                    f64::NAN,
                    f64::INFINITY,
                    f64::NEG_INFINITY,
                    -1.0,
                    0.0,
                    1e300,
                    0.5,
                ]
            };
            for &x in values {
                let mut v = Value::Table(t.clone());
                let old = leaf_mut(&mut v, &path).clone();
                let new = match old {
                    Value::Integer(_) if x.is_finite() && x == x.trunc() && x.abs() < 1e18 => {
                        Value::Integer(x as i64)
                    }
                    _ => Value::Float(x),
                };
                *leaf_mut(&mut v, &path) = new;
                let f = d.join(file);
                std::fs::write(&f, toml::to_string(&v).unwrap()).unwrap();
                let out = d.join(format!("out-{runs}"));
                let o = Command::new("timeout")
                    .args(["120", bin(), "study", f.to_str().unwrap(), "--out"])
                    .arg(&out)
                    .args(["-q", "--jobs", "2"])
                    .output()
                    .unwrap();
                let e = stderr(&o);
                let code = o.status.code();
                assert!(
                    code == Some(0)
                        || (code == Some(1) && e.starts_with("error: ") && !e.contains("panicked")),
                    "{file}: {} = {x}: exit {code:?}: {e}",
                    path.join(".")
                );
                let _ = std::fs::remove_dir_all(&out);
                runs += 1;
            }
        }
    }
    assert!(runs > 100, "{runs}");
    let _ = std::fs::remove_dir_all(d);
}
