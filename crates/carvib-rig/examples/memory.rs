//! Peak memory of a run against its simulated duration.
//!
//!     cargo run --release -p carvib-rig --example memory [-- <scenario> <duration_s>...]
//!
//! Defaults: `scenes/biw_shaker.toml` for 60 s and 3600 s simulated. Every run is a
//! child process (this example re-executed with `--child`) running `run_scenario`
//! (simulation, recording, FRFs, report) into a temporary directory; the child reports
//! its peak resident set (`VmHWM` of `/proc/self/status`, Linux) and wall time. A duration
//! of `default` runs the scenario as shipped (two blocks on two cores). The parent
//! prints a table and the ratio of the last run's peak to the first one's.
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Instant;

fn vm_hwm_kb() -> Option<u64> {
    let s = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = s.lines().find(|l| l.starts_with("VmHWM:"))?;
    line.split_whitespace().nth(1)?.parse().ok()
}

fn child(scenario: &Path, duration: &str) -> Result<(), Box<dyn std::error::Error>> {
    let sc = carvib_model::load_scenario(scenario)?;
    let out = std::env::temp_dir().join(format!("carvib-memory-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&out);
    let opts = carvib_rig::RunOptions {
        rig: carvib_rig::RigOptions {
            threads: 2,
            duration_s: match duration {
                "default" => None,
                d => Some(d.parse()?),
            },
            ..Default::default()
        },
        overwrite: true,
        ..Default::default()
    };
    let t0 = Instant::now();
    // The peak while simulating: VmHWM when the progress reaches the end (reported once
    // every block is in the recording, before the analysis).
    let sim_hwm = std::sync::atomic::AtomicU64::new(0);
    let run = carvib_rig::run_scenario(&sc, &out, &opts, &|p| {
        if p.steps_done >= p.steps_total {
            sim_hwm.store(
                vm_hwm_kb().unwrap_or(0),
                std::sync::atomic::Ordering::Relaxed,
            );
        }
    })?;
    let wall = t0.elapsed().as_secs_f64();
    let mcap_mb = std::fs::metadata(&run.recording)?.len() as f64 / 1e6;
    let hwm = vm_hwm_kb().ok_or("no VmHWM in /proc/self/status (Linux only)")?;
    // One line for the parent: simulated s, blocks, peak kB, wall s, analysis s, MCAP MB.
    println!(
        "RESULT {} {} {} {} {:.2} {:.2} {:.1}",
        run.stats.duration_s,
        run.stats.blocks,
        hwm,
        sim_hwm.into_inner(),
        wall,
        run.analysis_s,
        mcap_mb
    );
    std::fs::remove_dir_all(&out)?;
    Ok(())
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    if args.first().map(String::as_str) == Some("--child") {
        return child(Path::new(&args[1]), &args[2]);
    }
    let scenes = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenes");
    let scenario = args
        .first()
        .map(PathBuf::from)
        .unwrap_or_else(|| scenes.join("biw_shaker.toml"));
    let durations: Vec<String> = if args.len() > 1 {
        args[1..].to_vec()
    } else {
        vec!["60".into(), "3600".into()]
    };
    let exe = std::env::current_exe()?;
    println!("{}", scenario.display());
    println!(
        "| simulated [s] | blocks | max RSS [MiB] | max RSS at the end of the simulation [MiB] | wall [s] | of which analysis [s] | recording [MB] |"
    );
    println!("|---|---|---|---|---|---|---|");
    let mut peaks = Vec::new();
    for d in &durations {
        let out = Command::new(&exe)
            .arg("--child")
            .arg(&scenario)
            .arg(d)
            .output()?;
        let text = String::from_utf8_lossy(&out.stdout);
        let Some(line) = text.lines().find(|l| l.starts_with("RESULT ")) else {
            return Err(format!(
                "run of {d} s failed ({}):\n{}",
                out.status,
                String::from_utf8_lossy(&out.stderr)
            )
            .into());
        };
        let f: Vec<f64> = line
            .split_whitespace()
            .skip(1)
            .map(|x| x.parse())
            .collect::<Result<_, _>>()?;
        peaks.push(f[2]);
        println!(
            "| {:.1} | {} | {:.1} | {:.1} | {:.1} | {:.2} | {:.0} |",
            f[0],
            f[1],
            f[2] / 1024.0,
            f[3] / 1024.0,
            f[4],
            f[5],
            f[6]
        );
    }
    if peaks.len() > 1 {
        let r = peaks[peaks.len() - 1] / peaks[0];
        println!(
            "max RSS of the last run / the first: {r:.3} ({:+.1} %)",
            100.0 * (r - 1.0)
        );
    }
    Ok(())
}
