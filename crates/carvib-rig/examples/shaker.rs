//! Runs the shaker test from the library: `cargo run --release -p carvib-rig --example shaker`.
use carvib_rig::{run_scenario, RunOptions};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let scenes = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenes");
    let sc = carvib_model::load_scenario(&scenes.join("shaker.toml"))?;
    let out = std::env::temp_dir().join("carvib-example-shaker");
    let opts = RunOptions {
        overwrite: true,
        ..Default::default()
    };
    let run = run_scenario(&sc, &out, &opts, &|p| {
        eprint!("\r{:5.1} %", 100.0 * p.fraction())
    })?;
    println!(
        "\n{}: {:.1} s simulated in {:.1} s",
        run.rig, run.stats.duration_s, run.stats.wall_s
    );
    for (strut, stuck) in &run.stats.stuck_fraction {
        println!("  {strut}: stuck {:.0} %", 100.0 * stuck);
    }
    println!("report: {}", run.report_path.display());
    Ok(())
}
