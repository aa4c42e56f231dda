//! `carvib compare` on laboratory-like files written by an independent writer (pyuff):
//! tests/python/lab_compare.py builds a perturbed vehicle (windscreen joint ×0.85, engine
//! mounts ×1.2, body bending ×0.9), writes its FRFs as a lab exports them (151/164 headers,
//! g/N, −Z channels, 2 % noise, two channels missing, coherence records) on a 0.125 Hz and
//! a 0.25 Hz grid, runs `carvib compare` and checks every observable mode with ζ < 10 %
//! against the two models' modal analyses (MAC ≥ 0.9, Δf within 0.05 Hz).
//! Skips loudly without python3 + pyuff unless CARVIB_REQUIRE_PYTHON=1 (then fails).
use std::path::{Path, PathBuf};
use std::process::Command;

#[path = "../../carvib-analysis/tests/common/python.rs"]
mod python;
use python::have_pyuff;

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn lab(grid: &str) {
    if !have_pyuff("lab-like compare") {
        return;
    }
    let d = std::env::temp_dir().join(format!("carvib_lab_{}_{grid}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    let out = Command::new("python3")
        .arg(root().join("tests/python/lab_compare.py"))
        .arg(env!("CARGO_BIN_EXE_carvib"))
        .arg(root())
        .arg(&d)
        .arg(grid)
        .output()
        .unwrap();
    let s = format!(
        "{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    eprintln!("{s}");
    assert!(
        out.status.success(),
        "lab_compare.py {grid} Hz failed:\n{s}"
    );
    if std::env::var_os("CARVIB_KEEP_TMP").is_none() {
        let _ = std::fs::remove_dir_all(&d);
    }
}

#[test]
fn lab_file_on_a_0125_hz_grid() {
    lab("0.125");
}

#[test]
fn lab_file_on_a_025_hz_grid() {
    lab("0.25");
}
