//! `carvib frf --harmonic-balance <scenario>`: nonlinear FRFs by harmonic balance.
use crate::cmd_frf::FrfArgs;
use anyhow::{Context, Result};
use carvib_hbm::report::{compare_magnitudes, RunOptions};
use carvib_hbm::vehicle::HbmOptions;
use carvib_record::output::{self, OutputSet};
use std::path::PathBuf;

/// The outputs of an earlier harmonic balance in `set`'s folder: the analysis files, the
/// reports, and a level sweep's `level_<factor>/` folders and overlay.
fn earlier_outputs(set: &OutputSet) -> Vec<String> {
    let fixed: Vec<&str> = carvib_analysis::ANALYSIS_OUTPUTS
        .iter()
        .copied()
        .chain([
            "hbm.md",
            "hbm.json",
            "levels.md",
            "levels_bode.svg",
            "levels_bode.png",
        ])
        .collect();
    set.existing_entries()
        .into_iter()
        .filter(|n| fixed.contains(&n.as_str()) || n.starts_with("level_"))
        .collect()
}

pub fn run(a: &FrfArgs) -> Result<()> {
    let sc = carvib_model::load_scenario(&a.input)?;
    let stem = a
        .input
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "out".into());
    let out = a
        .out
        .clone()
        .unwrap_or_else(|| PathBuf::from("recordings").join(format!("{stem}_hbm")));
    let mut hbm = HbmOptions {
        resolution_hz: a.resolution,
        friction: a.friction,
        ..Default::default()
    };
    if let Some(h) = a.harmonics {
        if h == 0 || h > 200 {
            anyhow::bail!("--harmonics: expected 1..=200, found {h}");
        }
        hbm.harmonics = h;
        hbm.samples = hbm.samples.max((16 * h).next_power_of_two());
    }
    if let Some(l) = &a.levels {
        carvib_rig::check_levels(l)?;
    }
    // One unit of outputs (carvib_record::output): refused before the sweep, staged,
    // renamed into place together; an earlier sweep's other levels go with it.
    let set = OutputSet::open(&out, a.overwrite)?;
    let earlier = earlier_outputs(&set);
    set.refuse_existing(&earlier.iter().map(String::as_str).collect::<Vec<_>>())?;
    let o = RunOptions {
        hbm,
        levels: a.levels.clone().unwrap_or_default(),
        checks: a.checks,
        overwrite: true,
    };
    output::fault_point("analysis");
    let mut r = carvib_hbm::report::run(&sc, set.stage(), &o)
        .map_err(|e| crate::cmd_frf::no_space(e.into(), &set))?;
    let moved = set.mover();
    let stale = earlier_outputs(&set);
    set.commit(Some(&stale.iter().map(String::as_str).collect::<Vec<_>>()))?;
    for f in &mut r.files {
        *f = moved(f);
    }
    println!(
        "{}: harmonic balance, {} DOF condensed onto {} friction coordinates, H = {}, N = {}",
        a.input.display(),
        r.dofs,
        r.friction.len(),
        r.harmonics,
        r.samples
    );
    for l in &r.levels {
        let nf = r.friction.len();
        let stuck: Vec<String> = (0..nf)
            .map(|k| {
                let m = l.lines.iter().map(|x| x.stuck_fraction[k]).sum::<f64>()
                    / l.lines.len().max(1) as f64;
                format!("{} {:.2}", r.friction[k], m)
            })
            .collect();
        println!(
            "  level ×{}: {} lines in {:.3} s, checks ({}) {:.3} s; stuck (mean over lines) {}; H-doubling change {:.2e}",
            l.level,
            l.lines.len(),
            l.wall_s,
            l.checks,
            l.checks_wall_s,
            stuck.join(", "),
            l.harmonics_check
        );
        for w in &l.warnings {
            println!("  warning: {w}");
        }
        if let Some(c) = &a.compare {
            let time = carvib_signal::read_frf_json(c)
                .with_context(|| format!("reading {}", c.display()))?;
            for row in compare_magnitudes(&l.frf, &time, &[]) {
                println!(
                    "  vs {}: {:<22} max |H| diff {:.2} % at {:.2} Hz, rms {:.2} %, {} of {} lines > 3 %",
                    c.display(),
                    row.channel,
                    100.0 * row.max_rel,
                    row.at_hz,
                    100.0 * row.rms_rel,
                    row.over_3_percent,
                    row.lines
                );
            }
        }
    }
    println!("wrote {} files to {}", r.files.len(), out.display());
    Ok(())
}
