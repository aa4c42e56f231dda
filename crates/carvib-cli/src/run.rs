//! `carvib run`: run a scenario on its rig through carvib-rig and print the outcome.
use anyhow::{bail, Context};
use carvib_rig::{run_levels, run_scenario, Progress, RigOptions, RunOptions};
use clap::Args;
use std::io::Write;
use std::path::PathBuf;
use std::sync::atomic::AtomicBool;
use std::sync::Arc;

#[derive(Args)]
pub struct RunArgs {
    /// Scenario file (TOML), e.g. scenes/shaker.toml.
    pub scenario: PathBuf,
    /// Output directory (default: recordings/<scenario name>).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Replace the outputs of an earlier run in the output directory.
    #[arg(long)]
    pub overwrite: bool,
    /// Override the simulated duration [s] (broadband rigs).
    #[arg(long)]
    pub duration: Option<f64>,
    /// Override the seed of the random excitation.
    #[arg(long)]
    pub seed: Option<u64>,
    /// Magnification of displacements in the 3D view (default: chosen from the linear
    /// model so that the largest rotation is a few degrees).
    #[arg(long)]
    pub magnification: Option<f64>,
    /// Start time of the recording's clock, RFC 3339 (2026-12-17T09:30:00Z) or Unix
    /// seconds (default: now). Fix it for byte-identical recordings of identical runs.
    #[arg(long, value_name = "TIME")]
    pub start_time: Option<String>,
    /// Run the test at several excitation levels (factors on the scenario's force RMS or
    /// post stroke, e.g. `0.5,1,3`) and overlay the FRFs and stick fractions.
    #[arg(long, value_delimiter = ',')]
    pub levels: Option<Vec<f64>>,
    /// No progress output.
    #[arg(long, short)]
    pub quiet: bool,
}

/// The progress line on stderr, redrawn in place.
fn print_progress(p: &Progress, prefix: &str) {
    eprint!("{}", p.line(prefix));
    let _ = std::io::stderr().flush();
}

pub fn run(a: RunArgs, cancel: Arc<AtomicBool>) -> anyhow::Result<()> {
    let mut sc = carvib_model::load_scenario(&a.scenario)?;
    if matches!(sc.rig, carvib_model::Rig::None) {
        bail!(
            "{}: has no rig section (a model file?): `run` needs a scenario with [shaker], [four_post] or [drive]",
            a.scenario.display()
        );
    }
    if let Some(s) = a.seed {
        sc.seed = s;
    }
    use carvib_model::limits::{MAX_MAGNIFICATION, MIN_MAGNIFICATION};
    use carvib_model::num;
    if let Some(m) = a.magnification {
        // The range of `scenario.magnification`, checked before anything runs.
        if !(MIN_MAGNIFICATION..=MAX_MAGNIFICATION).contains(&m) {
            bail!(
                "--magnification: expected a factor in [{}, {}] (as scenario.magnification), found {}",
                num(MIN_MAGNIFICATION),
                num(MAX_MAGNIFICATION),
                num(m)
            );
        }
    }
    if let Some(d) = a.duration {
        if !(d.is_finite() && d > 0.0 && d <= carvib_model::MAX_DURATION_S) {
            bail!(
                "--duration: expected a duration in (0, {}] s, found {}",
                carvib_model::MAX_DURATION_S,
                num(d)
            );
        }
    }
    let start_time_ns = match &a.start_time {
        Some(t) => Some(carvib_record::parse_time(t).context("--start-time")?),
        None => None,
    };
    if let (Some(_), Some(length)) = (a.duration, sc.rig.fixed_length()) {
        bail!("--duration applies to broadband shaker runs only: {length}");
    }
    let stem = a
        .scenario
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "run".into());
    let out = a
        .out
        .clone()
        .unwrap_or_else(|| PathBuf::from("recordings").join(&stem));
    let opts = RunOptions {
        rig: RigOptions {
            duration_s: a.duration,
            ..Default::default()
        },
        overwrite: a.overwrite,
        cancel: Some(cancel),
        start_time_ns,
        magnification: a.magnification,
    };
    if let Some(levels) = &a.levels {
        let quiet = a.quiet;
        let r = run_levels(&sc, levels, &out, &opts, &|i, p| {
            if !quiet {
                print_progress(&p, &format!("level {} ", levels[i]));
            }
        })?;
        if !a.quiet {
            eprintln!();
        }
        print!("{}", r.summary(&sc.name));
        return Ok(());
    }
    let quiet = a.quiet;
    let r = run_scenario(&sc, &out, &opts, &|p| {
        if !quiet {
            print_progress(&p, "");
        }
    })
    .with_context(|| format!("running {}", a.scenario.display()))?;
    if !a.quiet {
        eprintln!("{}", r.stats.done_line());
    }
    for w in &r.analysis.warnings {
        eprintln!("warning: {w}");
    }
    print!("{}", r.summary(&sc.name, &out));
    Ok(())
}
