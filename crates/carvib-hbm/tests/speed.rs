//! The speed-ups of issue 26 change no answer: faer's LU solves the Newton systems to
//! round-off (and reports a singular matrix as nalgebra's did), and the task-parallel
//! `report::run_on` writes the same files on 1 and on 3 threads (more than the levels).
use carvib_hbm::checks::Checks;
use carvib_hbm::report::{run_on, RunOptions};
use carvib_hbm::solve::Lu;
use carvib_hbm::vehicle::HbmOptions;
use nalgebra::{DMatrix, DVector};
use std::path::{Path, PathBuf};

#[test]
fn lu_solves_to_round_off_and_refuses_a_singular_matrix() {
    // A diagonally dominant, unsymmetric matrix with a known solution (the size of the
    // vehicle's struts' block), so the oracle is x itself, not another solver.
    let n = 124;
    let a = DMatrix::from_fn(n, n, |i, j| {
        let v = ((i * 31 + j * 17) % 23) as f64 / 23.0 - 0.5;
        if i == j {
            v + n as f64
        } else {
            v
        }
    });
    let x = DVector::from_fn(n, |i, _| (i as f64 * 0.37).sin() + 0.1 * i as f64);
    let b = &a * &x;
    let got = Lu::new(&a).solve(&b).expect("regular");
    let err = (&got - &x).amax() / x.amax();
    assert!(err < 1e-13, "{err:e}");
    // Row pivoting is needed: a zero leading entry.
    let mut p = a.clone();
    p[(0, 0)] = 0.0;
    let xp = Lu::new(&p)
        .solve(&(&p * &x))
        .expect("regular with pivoting");
    assert!((&xp - &x).amax() / x.amax() < 1e-12);
    // A zero column: singular, as nalgebra's `lu().solve` says (the Newton solve stops).
    let mut s = a.clone();
    s.column_mut(5).fill(0.0);
    assert!(Lu::new(&s).solve(&b).is_none());
    assert!(s.lu().solve(&b).is_none());
}

fn files(dir: &Path) -> Vec<PathBuf> {
    let mut out = Vec::new();
    for e in std::fs::read_dir(dir).unwrap() {
        let p = e.unwrap().path();
        if p.is_dir() {
            out.extend(files(&p));
        } else {
            out.push(p);
        }
    }
    out.sort();
    out
}

/// hbm.json without its timings (wall times differ from run to run).
fn without_timings(mut v: serde_json::Value) -> serde_json::Value {
    let level = v["level"].as_object_mut().unwrap();
    level.remove("wall_s");
    level.remove("checks_wall_s");
    v
}

#[test]
fn levels_checks_and_files_on_several_threads_equal_the_sequential_run() {
    let p = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenes/hydropuls_front.toml");
    let sc = carvib_model::load_scenario(&p).unwrap();
    let o = RunOptions {
        hbm: HbmOptions {
            resolution_hz: Some(2.5),
            ..Default::default()
        },
        levels: vec![0.5, 1.0],
        checks: Checks::Local,
        overwrite: true,
    };
    let root = std::env::temp_dir().join(format!("carvib-hbm-threads-{}", std::process::id()));
    let mut runs = Vec::new();
    for threads in [1, 3] {
        let dir = root.join(format!("t{threads}"));
        std::fs::create_dir_all(&dir).unwrap();
        let r = run_on(&sc, &dir, &o, threads).unwrap();
        assert_eq!(r.levels.len(), 2);
        assert!(r.levels.iter().all(|l| l.stability_checked_lines > 0));
        runs.push((dir, r));
    }
    let (base, first) = &runs[0];
    let names: Vec<PathBuf> = files(base)
        .iter()
        .map(|f| f.strip_prefix(base).unwrap().to_path_buf())
        .collect();
    assert!(names.len() > 20, "{names:?}");
    for (dir, r) in &runs[1..] {
        let other: Vec<PathBuf> = files(dir)
            .iter()
            .map(|f| f.strip_prefix(dir).unwrap().to_path_buf())
            .collect();
        assert_eq!(names, other);
        // The same files, in the same order, as the sequential run reports.
        let rel = |o: &carvib_hbm::report::Outcome, d: &Path| -> Vec<PathBuf> {
            o.files
                .iter()
                .map(|f| f.strip_prefix(d).unwrap().to_path_buf())
                .collect()
        };
        assert_eq!(rel(first, base), rel(r, dir));
        for n in &names {
            let (a, b) = (base.join(n), dir.join(n));
            let name = n.file_name().unwrap().to_string_lossy();
            if name == "hbm.md" || name == "levels.md" {
                continue; // they print the wall times
            }
            if name == "hbm.json" {
                let read = |p: &Path| {
                    without_timings(serde_json::from_slice(&std::fs::read(p).unwrap()).unwrap())
                };
                assert_eq!(read(&a), read(&b), "{}", n.display());
            } else {
                assert!(
                    std::fs::read(&a).unwrap() == std::fs::read(&b).unwrap(),
                    "{} differs",
                    n.display()
                );
            }
        }
    }
    std::fs::remove_dir_all(&root).unwrap();
}
