//! Level sweeps: the same test at several excitation levels, overlaid — the friction
//! nonlinearity (stick-slip of the struts) made visible in one command.
use crate::{Error, Progress, Result, RunOptions, RunOutcome};
use carvib_model::Scenario;
use carvib_record::output::OutputSet;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// One level of a sweep.
pub struct LevelRun {
    /// Factor on the scenario's excitation.
    pub level: f64,
    pub out_dir: PathBuf,
    pub outcome: RunOutcome,
}

pub struct LevelsOutcome {
    pub runs: Vec<LevelRun>,
    /// levels.md, levels.json, levels_bode.svg/.png
    pub files: Vec<PathBuf>,
}

/// Runs `sc` at each factor of `levels` into `out_dir/level_<factor>/`, the levels in
/// parallel over the available cores (each level single-threaded), then writes the
/// overlay of the FRFs and the stick fractions per level.
pub fn run_levels(
    sc: &Scenario,
    levels: &[f64],
    out_dir: &Path,
    opts: &RunOptions,
    progress: &(dyn Fn(usize, Progress) + Sync),
) -> Result<LevelsOutcome> {
    check_levels(levels)?;
    let names = level_names(levels);
    // The whole sweep is one unit: refused before simulating, renamed into place at the end.
    let set = OutputSet::open(out_dir, opts.overwrite)?;
    let mut known: Vec<&str> = OVERLAY.to_vec();
    known.extend(names.iter().map(|s| s.as_str()));
    set.refuse_earlier_run(&known)?;
    let stage = set.stage().to_owned();
    let r = sweep(sc, levels, &stage, opts, progress)
        .map_err(|e| crate::run::restate_no_space(e, &stage, out_dir));
    let mut r = r?;
    crate::run::check_cancel(opts)?;
    let to = set.mover();
    set.commit(None)?;
    r.runs = r
        .runs
        .into_iter()
        .map(|l| LevelRun {
            level: l.level,
            out_dir: to(&l.out_dir),
            outcome: l.outcome.moved(&to),
        })
        .collect();
    r.files = r.files.iter().map(|f| to(f)).collect();
    Ok(r)
}

/// The output folder of each level, `level_<factor>`.
fn level_names(levels: &[f64]) -> Vec<String> {
    levels.iter().map(|l| format!("level_{l}")).collect()
}

/// A level sweep's factors as given (`--levels`): 1 to [`MAX_LEVELS`] factors, each in
/// [[`MIN_LEVEL`], [`MAX_LEVEL`]], none twice — checked before any work (also by the
/// harmonic-balance sweep).
pub fn check_levels(levels: &[f64]) -> Result<()> {
    if levels.is_empty() {
        return Err(Error::Levels {
            message: "expected at least one level".into(),
        });
    }
    if levels.len() > MAX_LEVELS {
        return Err(Error::Levels {
            message: format!(
                "{} levels given, at most {MAX_LEVELS} (each level is a whole run)",
                levels.len()
            ),
        });
    }
    if let Some(l) = levels
        .iter()
        .find(|l| !(**l >= MIN_LEVEL && **l <= MAX_LEVEL))
    {
        return Err(Error::Levels {
            message: format!(
                "expected factors in [{}, {}] on the scenario's excitation, found {}",
                carvib_model::num(MIN_LEVEL),
                carvib_model::num(MAX_LEVEL),
                carvib_model::num(*l)
            ),
        });
    }
    let names = level_names(levels);
    if let Some(i) = (1..names.len()).find(|&i| names[..i].contains(&names[i])) {
        return Err(Error::Levels {
            message: format!("{} is given twice", levels[i]),
        });
    }
    Ok(())
}

/// The largest number of levels of one sweep, and the range of a level factor.
pub const MAX_LEVELS: usize = 16;
pub const MIN_LEVEL: f64 = 1e-3;
pub const MAX_LEVEL: f64 = 1e3;

const OVERLAY: [&str; 4] = [
    "levels.md",
    "levels.json",
    "levels_bode.svg",
    "levels_bode.png",
];

fn sweep(
    sc: &Scenario,
    levels: &[f64],
    out_dir: &Path,
    opts: &RunOptions,
    progress: &(dyn Fn(usize, Progress) + Sync),
) -> Result<LevelsOutcome> {
    let cores = opts.rig.threads.max(1);
    let dirs: Vec<PathBuf> = levels
        .iter()
        .map(|l| out_dir.join(format!("level_{l}")))
        .collect();
    let next = std::sync::atomic::AtomicUsize::new(0);
    let results: Vec<std::sync::Mutex<Option<Result<RunOutcome>>>> =
        levels.iter().map(|_| std::sync::Mutex::new(None)).collect();
    std::thread::scope(|scope| {
        for _ in 0..cores.min(levels.len()) {
            scope.spawn(|| loop {
                let i = next.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                if i >= levels.len() {
                    break;
                }
                let mut o = opts.clone();
                o.rig.level = levels[i];
                // One core per level when several levels share the cores.
                o.rig.threads = if levels.len() >= cores { 1 } else { cores };
                let r = crate::build_rig(sc, &o.rig).and_then(|rig| {
                    crate::run::run_into(sc, rig.as_ref(), &dirs[i], &o, &|p| progress(i, p))
                });
                *results[i].lock().unwrap() = Some(r);
            });
        }
    });
    let mut runs = Vec::new();
    for (i, r) in results.into_iter().enumerate() {
        let outcome = r.into_inner().unwrap().unwrap()?;
        runs.push(LevelRun {
            level: levels[i],
            out_dir: dirs[i].clone(),
            outcome,
        });
    }
    let files = write_overlay(sc, &runs, out_dir, true)?;
    Ok(LevelsOutcome { runs, files })
}

fn write_overlay(
    sc: &Scenario,
    runs: &[LevelRun],
    out: &Path,
    overwrite: bool,
) -> Result<Vec<PathBuf>> {
    let paths: Vec<PathBuf> = OVERLAY.iter().map(|n| out.join(n)).collect();
    carvib_analysis::check_writable(&paths, overwrite)?;
    let mut md = format!("# {} — level sweep\n\n", sc.name);
    let names: Vec<String> = runs[0]
        .outcome
        .stats
        .stuck_fraction
        .iter()
        .map(|(n, _)| n.clone())
        .collect();
    let _ = writeln!(
        md,
        "| level | rig | {} |",
        names
            .iter()
            .map(|n| format!("{n} stuck"))
            .collect::<Vec<_>>()
            .join(" | ")
    );
    let _ = writeln!(md, "|---|---|{}", "---|".repeat(names.len()));
    let mut json = Vec::new();
    for r in runs {
        let st = &r.outcome.stats;
        let _ = writeln!(
            md,
            "| ×{} | {} | {} |",
            r.level,
            r.outcome.rig,
            st.stuck_fraction
                .iter()
                .map(|(_, f)| format!("{:.1} %", 100.0 * f))
                .collect::<Vec<_>>()
                .join(" | ")
        );
        json.push(serde_json::json!({
            "level": r.level,
            "rig": r.outcome.rig,
            "out_dir": r.out_dir,
            "stuck_fraction": st.stuck_fraction.iter().map(|(n, f)| (n.clone(), *f)).collect::<std::collections::BTreeMap<_, _>>(),
            "peaks": r.outcome.analysis.resonances.peaks.iter().filter(|p| p.peak.kind == carvib_signal::PeakKind::Magnitude).map(|p| serde_json::json!({"channel": p.channel, "frequency_hz": p.peak.frequency_hz, "magnitude": p.peak.magnitude})).collect::<Vec<_>>(),
        }));
    }
    md += "\nFRFs of every level overlaid: `levels_bode.svg` (the most responsive channel, per level).\n";
    std::fs::write(&paths[0], md).map_err(crate::error::io(&paths[0]))?;
    let text = serde_json::to_string_pretty(&json).map_err(|cause| Error::Json {
        what: "the levels' summary",
        cause,
    })?;
    std::fs::write(&paths[1], text).map_err(crate::error::io(&paths[1]))?;
    // The channel that responds most (largest |H| at the first level).
    let first = &runs[0].outcome.analysis.frf;
    let ci = (0..first.channels.len())
        .max_by(|&a, &b| {
            let m = |i: usize| {
                first.channels[i]
                    .magnitude()
                    .into_iter()
                    .fold(0.0, f64::max)
            };
            m(a).total_cmp(&m(b))
        })
        .unwrap_or(0);
    let series: Vec<carvib_plot::Series> = runs
        .iter()
        .filter_map(|r| {
            r.outcome.analysis.frf.channels.get(ci).map(|c| {
                carvib_plot::Series::from_channel(c).with_label(&format!("×{} {}", r.level, c.name))
            })
        })
        .collect();
    let o = carvib_plot::PlotOptions {
        title: format!("{} — level sweep", sc.name),
        unit: runs[0].outcome.analysis.frf.channels[0].unit.clone(),
        ..Default::default()
    };
    for p in &paths[2..] {
        carvib_plot::plot_bode(p, &series, &o).map_err(crate::error::plot(p))?;
    }
    Ok(paths)
}
