//! Whether the Python oracle of a test can run: one helper for the tests that call pyuff
//! (this crate's `uff.rs`, the CLI's `compare_lab.rs` through `#[path]`).
use std::process::Command;

/// Whether python3 with pyuff and numpy runs; a loud skip otherwise (a failure with
/// CARVIB_REQUIRE_PYTHON=1).
pub fn have_pyuff(what: &str) -> bool {
    let ok = Command::new("python3")
        .args(["-c", "import pyuff, numpy"])
        .status()
        .map(|s| s.success())
        .unwrap_or(false);
    if !ok {
        let msg = format!(
            "python3 with pyuff not available: {what} NOT RUN (pip install -r tests/python/requirements.txt)"
        );
        if std::env::var_os("CARVIB_REQUIRE_PYTHON").is_some_and(|v| v != "0") {
            panic!("{msg}");
        }
        eprintln!("\n!!!!!!!! SKIPPED: {msg} !!!!!!!!\n");
    }
    ok
}
