//! Same seed → bit-identical `frf.json` as before the experiment layer was moved out of
//! the command line (hashes recorded with the CLI of commit 8fffe20 on two cores; the
//! full shipped scenarios were compared the same way, docs/architecture.md). Re-pinned
//! once since, on purpose: the body-force dampers made second order (docs/accuracy.md,
//! "Forced response"; shaker 0xd7da53b2c39623eb, hydropuls 0x7931f723bf436434 before).
use carvib_rig::{run_scenario, RigOptions, RunOptions};
use std::path::Path;

fn fnv1a(bytes: &[u8]) -> u64 {
    bytes.iter().fold(0xcbf2_9ce4_8422_2325, |h, &b| {
        (h ^ b as u64).wrapping_mul(0x0000_0100_0000_01b3)
    })
}

/// The bytes of the run's frf.json (its output folder is removed afterwards).
fn run(name: &str) -> Vec<u8> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data");
    let sc = carvib_model::load_scenario(&dir.join(format!("{name}.toml"))).unwrap();
    let out = std::env::temp_dir().join(format!("carvib-identity-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&out);
    let opts = RunOptions {
        // The recorded hashes come from the two-block (two-core) path.
        rig: RigOptions {
            threads: 2,
            ..Default::default()
        },
        ..Default::default()
    };
    run_scenario(&sc, &out, &opts, &|_| {}).unwrap();
    let bytes = std::fs::read(out.join("frf.json")).unwrap();
    let _ = std::fs::remove_dir_all(&out);
    bytes
}

#[test]
fn shaker_frf_is_bit_identical_to_the_recorded_one() {
    let p = run("shaker_short");
    assert_eq!(fnv1a(&p), 0x6e9a_0527_df38_6007);
}

#[test]
fn hydropuls_frf_is_bit_identical_to_the_recorded_one() {
    let p = run("hydropuls_short");
    assert_eq!(fnv1a(&p), 0x2bd4_0eae_4f76_09af);
}
