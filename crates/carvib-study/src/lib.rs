//! Parameter studies over a carvib model (`carvib study`): a design of experiments or a
//! Monte Carlo sample over the scene's own dotted keys, evaluated per sample (linear modes
//! tracked by MAC, linear FRFs, or a time-domain run), on all cores, in shards (Slurm or
//! Kubernetes job arrays), resumable, merged by [`collect`] into one results table with
//! summary statistics, sensitivities and plots. See docs/studies.md.
//!
//! ```no_run
//! let study = carvib_study::Study::open("scenes/study_modes.toml".as_ref())?;
//! let p = carvib_study::Prepared::new(study)?;
//! let out = std::path::Path::new("studies/modes");
//! carvib_study::run_shard(&p, &carvib_study::ShardOptions::local(out), &|_| {})?;
//! let c = carvib_study::collect(&p, out)?;
//! println!("{}", c.summary_md);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```
//!
//! Reproducibility: sample i's design point depends only on (seed, i) (see [`design`]),
//! its evaluation only on its parameter values, and the files are written with the rows
//! sorted and the numbers in shortest round-trip form, so `--jobs`, shards and resumes
//! give byte-identical results.

pub mod design;
pub mod eval;
pub mod messages;
pub mod plots;
pub mod shard;
pub mod spec;
pub mod stats;
pub mod store;

pub use design::{Design, DesignKind, Dist};
pub use eval::{Prepared, Reference, SampleResult};
pub use spec::{AnalysisKind, Study, StudyError};

use carvib_input::Located;
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::io::Write as _;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::Arc;
use std::time::Instant;
use store::{Row, ShardHeader};

/// What can go wrong in a study beyond its file: the output folder, its shard files, the
/// run itself.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    #[error("{0}")]
    Study(#[from] StudyError),
    /// A file or folder of the output could not be read or written.
    #[error("{}: {why}", path.display())]
    Io { path: PathBuf, why: String },
    /// A line of a shard, results or envelope file that is not what this program writes
    /// (`at.line` where known).
    #[error("{at}: {why}")]
    Corrupt {
        at: carvib_input::Location,
        why: String,
    },
    /// A shard in the output folder was written for another study: its hash (of what
    /// defines the samples) or its sample count differs.
    #[error("{}: {}", path.display(), foreign_text(found_hash, *found_samples, hash, *samples, *extensible))]
    ForeignShard {
        path: PathBuf,
        found_hash: String,
        found_samples: usize,
        hash: String,
        samples: usize,
        /// The design may grow (then only fewer samples than before is refused).
        extensible: bool,
    },
    /// A row of a shard file with a sample index the study does not have.
    #[error("{}: sample {sample} is beyond the study's {samples} samples", path.display())]
    SampleBeyond {
        path: PathBuf,
        sample: usize,
        samples: usize,
    },
    /// A sample found in two shard files with different rows.
    #[error("{}: sample {sample} differs from the same sample in another shard (not the same program or machine?)", path.display())]
    SampleDiffers { path: PathBuf, sample: usize },
    /// `collect` on a folder without shard files.
    #[error("{}: no shards (shard-K-of-N.json / .csv) of a study", dir.display())]
    NoShards { dir: PathBuf },
    /// `collect` before every sample is done.
    #[error("{}: {} of {total} samples missing (first: {}{}); shards present: {} — run the missing shards (or the study without --shard, which resumes) and collect again",
        dir.display(), missing.len(), first_of(missing), if missing.len() > 10 { ", …" } else { "" }, shards.join(", "))]
    SamplesMissing {
        dir: PathBuf,
        /// The missing sample indices.
        missing: Vec<usize>,
        total: usize,
        /// The shards present, as `K/N`.
        shards: Vec<String>,
    },
    /// A shard `K/N` with K >= N or N = 0.
    #[error("shard {shard}/{shards}: expected K/N with 0 <= K < N")]
    BadShard { shard: usize, shards: usize },
    /// The run was cancelled; `kept` samples are in `file` and a rerun resumes.
    #[error("interrupted after {done} of this shard's {of} samples ({kept} kept in {}): run the same command again to resume", file.display())]
    Interrupted {
        done: usize,
        of: usize,
        kept: usize,
        file: PathBuf,
    },
    /// A plot could not be drawn.
    #[error("plot: {why}")]
    Plot { why: String },
    /// The output folder's lock (another run writes this shard).
    #[error(transparent)]
    Record(#[from] carvib_record::RecordError),
}

/// The study file's place, or the output file or folder the error names.
impl Located for Error {
    fn location(&self) -> Option<&carvib_input::Location> {
        match self {
            Error::Study(s) => s.location(),
            Error::Corrupt { at, .. } => Some(at),
            _ => None,
        }
    }

    fn file(&self) -> Option<&Path> {
        match self {
            Error::Io { path, .. }
            | Error::ForeignShard { path, .. }
            | Error::SampleBeyond { path, .. }
            | Error::SampleDiffers { path, .. } => Some(path),
            Error::NoShards { dir } | Error::SamplesMissing { dir, .. } => Some(dir),
            Error::Interrupted { file, .. } => Some(file),
            Error::Record(r) => carvib_analysis::error::record_file(r),
            other => other.location().map(|at| at.file.as_path()),
        }
    }
}

/// The message of [`Error::ForeignShard`].
fn foreign_text(
    found_hash: &str,
    found_samples: usize,
    hash: &str,
    samples: usize,
    extensible: bool,
) -> String {
    format!(
        "a shard of another study (hash {found_hash}, {found_samples} samples; this study: hash {hash}, {samples} samples): what defines the samples changed (parameters, design, seed, analysis, the scene or a tyre file{}) — use another output folder, or remove the old shards",
        if extensible {
            "; or fewer samples than before: only more are kept"
        } else {
            "; or the sample count, which a Latin hypercube's strata and a full factorial depend on"
        }
    )
}

/// The first ten of `v`, comma-separated.
fn first_of(v: &[usize]) -> String {
    let list: Vec<String> = v.iter().take(10).map(|i| i.to_string()).collect();
    list.join(", ")
}

pub type Result<T> = std::result::Result<T, Error>;

fn io(path: &Path, e: std::io::Error) -> Error {
    Error::Io {
        path: path.to_path_buf(),
        why: e.to_string(),
    }
}

/// Where and how a shard runs.
#[derive(Debug, Clone)]
pub struct ShardOptions {
    pub out: PathBuf,
    /// Samples evaluated at once (threads).
    pub jobs: usize,
    /// This shard (0-based) of `shards`: samples i with i mod shards == shard.
    pub shard: usize,
    pub shards: usize,
    pub cancel: Option<Arc<AtomicBool>>,
}

impl ShardOptions {
    /// The whole study on all cores.
    pub fn local(out: &Path) -> ShardOptions {
        ShardOptions {
            out: out.to_path_buf(),
            jobs: std::thread::available_parallelism()
                .map(|n| n.get())
                .unwrap_or(1),
            shard: 0,
            shards: 1,
            cancel: None,
        }
    }
}

/// Progress of the whole study.
#[derive(Debug, Clone, Copy)]
pub struct StudyProgress {
    /// Samples done in the output folder (this run's and earlier ones') and in all.
    pub done: usize,
    pub total: usize,
    /// This shard's samples done and in all.
    pub shard_done: usize,
    pub shard_total: usize,
    pub failed: usize,
    pub elapsed_s: f64,
    /// Until this shard is done, from this run's rate.
    pub eta_s: Option<f64>,
}

#[derive(Debug, Clone)]
pub struct ShardOutcome {
    pub file: PathBuf,
    pub evaluated: usize,
    /// Samples of this shard found done in the folder.
    pub skipped: usize,
    pub failed: usize,
    pub wall_s: f64,
}

fn header(p: &Prepared, shard: usize, shards: usize) -> ShardHeader {
    let file = std::path::absolute(&p.study.file).unwrap_or_else(|_| p.study.file.clone());
    ShardHeader {
        study_hash: p.hash.clone(),
        study_name: p.study.name.clone(),
        study_file: file.display().to_string(),
        samples: p.study.total_samples(),
        shard,
        shards,
        columns: columns(p),
        carvib_version: env!("CARGO_PKG_VERSION").to_string(),
    }
}

/// Every value column: the parameters, then the results.
pub fn columns(p: &Prepared) -> Vec<String> {
    p.param_columns
        .iter()
        .chain(&p.result_columns)
        .cloned()
        .collect()
}

/// The headers in `dir` must all be of this study.
fn check_folder(p: &Prepared, dir: &Path) -> Result<Vec<(PathBuf, ShardHeader)>> {
    let hs = store::shard_headers(dir)?;
    let total = p.study.total_samples();
    for (path, h) in &hs {
        // An extensible design may grow: the samples of the smaller study are the first
        // ones of this one.
        let samples_ok = if p.study.extensible() {
            h.samples <= total
        } else {
            h.samples == total
        };
        if h.study_hash != p.hash || !samples_ok {
            return Err(Error::ForeignShard {
                path: path.clone(),
                found_hash: h.study_hash.clone(),
                found_samples: h.samples,
                hash: p.hash.clone(),
                samples: total,
                extensible: p.study.extensible(),
            });
        }
    }
    Ok(hs)
}

/// Every row in `dir` (all shard files), by sample index; a sample in two files must have
/// the same row in both.
fn rows_in(p: &Prepared, dir: &Path) -> Result<BTreeMap<usize, Row>> {
    let cols = columns(p);
    let mut out: BTreeMap<usize, Row> = BTreeMap::new();
    for (path, _) in check_folder(p, dir)? {
        let csv = path.with_extension("csv");
        for r in store::read_rows(&csv, &cols)? {
            if r.index >= p.study.total_samples() {
                return Err(Error::SampleBeyond {
                    path: csv.clone(),
                    sample: r.index,
                    samples: p.study.total_samples(),
                });
            }
            if let Some(old) = out.get(&r.index) {
                if store::row_line(old) != store::row_line(&r) {
                    return Err(Error::SampleDiffers {
                        path: csv.clone(),
                        sample: r.index,
                    });
                }
            }
            out.insert(r.index, r);
        }
    }
    Ok(out)
}

fn envelopes_in(dir: &Path) -> Result<BTreeMap<usize, Vec<f64>>> {
    let mut out = BTreeMap::new();
    for (path, _) in store::shard_headers(dir)? {
        let name = path
            .file_name()
            .unwrap()
            .to_string_lossy()
            .replace("shard-", "envelope-");
        let env = path.with_file_name(name).with_extension("csv");
        out.extend(store::read_envelope(&env)?);
    }
    Ok(out)
}

/// Runs this shard's samples that are not yet in `o.out` (resume), `o.jobs` at a time,
/// appending each row to `shard-K-of-N.csv` as it finishes; the file is sorted at the end.
pub fn run_shard(
    p: &Prepared,
    o: &ShardOptions,
    progress: &(dyn Fn(&StudyProgress) + Sync),
) -> Result<ShardOutcome> {
    if o.shards == 0 || o.shard >= o.shards {
        return Err(Error::BadShard {
            shard: o.shard,
            shards: o.shards,
        });
    }
    let started = Instant::now();
    std::fs::create_dir_all(&o.out).map_err(|e| io(&o.out, e))?;
    let cols = columns(p);
    let stem = store::shard_stem(o.shard, o.shards);
    // A shard is its own unit (resumable row by row, beside the other shards): one writer
    // at a time, the lock held until the shard returns; other shards run beside it.
    let _lock = carvib_record::output::lock_in(
        &o.out,
        &format!(".{stem}.carvib.lock"),
        &format!("shard {}/{} of this study", o.shard, o.shards),
    )?;
    let csv = o.out.join(format!("{stem}.csv"));
    let json = o.out.join(format!("{stem}.json"));
    let env_path = o
        .out
        .join(format!("{}.csv", stem.replace("shard-", "envelope-")));
    let done_all = rows_in(p, &o.out)?;
    // This shard's own earlier rows: rewritten clean (a line cut by a kill is dropped).
    let mut mine: Vec<Row> = store::read_rows(&csv, &cols)?
        .into_iter()
        .filter(|r| r.index % o.shards == o.shard)
        .collect();
    mine.sort_by_key(|r| r.index);
    mine.dedup_by_key(|r| r.index);
    let h = serde_json::to_string_pretty(&header(p, o.shard, o.shards)).unwrap() + "\n";
    store::write_atomic(&json, h.as_bytes())?;
    store::write_rows(&csv, &cols, &mine)?;
    let with_envelope = matches!(p.reference, Reference::Frf { .. });
    let rewrite_envelope = || -> Result<()> {
        if with_envelope {
            rewrite_envelope(&env_path)?;
        }
        Ok(())
    };
    rewrite_envelope()?;
    let total = p.study.total_samples();
    let share: Vec<usize> = (o.shard..total).step_by(o.shards).collect();
    let todo: Vec<usize> = share
        .iter()
        .copied()
        .filter(|i| !done_all.contains_key(i))
        .collect();
    let skipped = share.len() - todo.len();
    let done_before = done_all.len();
    let mut file = open_append(&csv)?;
    let mut env_file = if with_envelope {
        Some(open_append(&env_path)?)
    } else {
        None
    };
    let next = AtomicUsize::new(0);
    let jobs = o.jobs.max(1).min(todo.len().max(1));
    let cancelled = || o.cancel.as_ref().is_some_and(|c| c.load(Ordering::Relaxed));
    let mut evaluated = 0;
    let mut failed = 0;
    let mut new_rows: Vec<Row> = Vec::new();
    let t_run = Instant::now();
    let mut write_err: Option<Error> = None;
    std::thread::scope(|s| {
        let (tx, rx) = std::sync::mpsc::channel::<SampleResult>();
        for _ in 0..jobs {
            let tx = tx.clone();
            let (todo, next) = (&todo, &next);
            let cancelled = &cancelled;
            s.spawn(move || loop {
                if cancelled() {
                    break;
                }
                let k = next.fetch_add(1, Ordering::Relaxed);
                let Some(&i) = todo.get(k) else { break };
                let r = evaluate_caught(p, &o.out, i);
                // A sample stopped by the cancel flag is not a result: it is not written,
                // so a resumed run evaluates it again.
                if cancelled() && r.status != "ok" {
                    break;
                }
                if tx.send(r).is_err() {
                    break;
                }
            });
        }
        drop(tx);
        for r in rx {
            if r.status != "ok" {
                failed += 1;
            }
            let row = Row {
                index: r.index,
                status: r.status,
                values: r.params.iter().chain(&r.results).copied().collect(),
            };
            let mut res = file.write_all(store::row_line(&row).as_bytes());
            if let (Some(m), Some(f)) = (&r.envelope, env_file.as_mut()) {
                res = res.and_then(|_| f.write_all(store::envelope_line(r.index, m).as_bytes()));
            }
            if let Err(e) = res {
                write_err.get_or_insert(io(&csv, e));
                if let Some(c) = &o.cancel {
                    c.store(true, Ordering::Relaxed);
                }
            }
            new_rows.push(row);
            evaluated += 1;
            let el = t_run.elapsed().as_secs_f64();
            let left = todo.len() - evaluated;
            progress(&StudyProgress {
                done: done_before + evaluated,
                total,
                shard_done: skipped + evaluated,
                shard_total: share.len(),
                failed,
                elapsed_s: started.elapsed().as_secs_f64(),
                eta_s: (evaluated > 0).then(|| el / evaluated as f64 * left as f64),
            });
        }
    });
    if let Some(e) = write_err {
        return Err(e);
    }
    mine.extend(new_rows);
    store::write_rows(&csv, &cols, &mine)?;
    rewrite_envelope()?;
    if cancelled() && evaluated < todo.len() {
        return Err(Error::Interrupted {
            done: skipped + evaluated,
            of: share.len(),
            kept: mine.len(),
            file: csv,
        });
    }
    Ok(ShardOutcome {
        file: csv,
        evaluated,
        skipped,
        failed,
        wall_s: started.elapsed().as_secs_f64(),
    })
}

/// The merged study.
pub struct Collected {
    pub rows: Vec<Row>,
    pub stats: Vec<stats::ColumnStats>,
    /// Spearman rank correlation of each result (rows) with each parameter (columns).
    pub rank_correlation: Vec<Vec<f64>>,
    /// Per result: Sobol indices (Saltelli designs only).
    pub sobol: Option<Vec<stats::SobolIndices>>,
    /// Per result: Morris elementary-effect statistics (Morris designs only).
    pub morris: Option<Vec<stats::MorrisEffects>>,
    pub nominal: Option<Vec<f64>>,
    pub failed: usize,
    pub files: Vec<PathBuf>,
    pub summary_md: String,
}

/// The samples present in `dir` (every shard) and the study's total.
pub fn status(p: &Prepared, dir: &Path) -> Result<(usize, usize)> {
    Ok((rows_in(p, dir)?.len(), p.study.total_samples()))
}

/// The names [`collect`] writes into the study folder (`plots` is a folder).
pub const COLLECT_OUTPUTS: [&str; 5] = [
    "results.csv",
    "sensitivity.csv",
    "summary.md",
    "summary.json",
    "plots",
];

/// Merges every shard in `dir` into `results.csv` (rows sorted by sample), `summary.md` /
/// `summary.json`, `sensitivity.csv` and the plots. Refuses shards of another study and an
/// incomplete study (naming what is missing).
pub fn collect(p: &Prepared, dir: &Path) -> Result<Collected> {
    collect_into(p, dir, dir)
}

/// [`collect`] through the write policy (carvib_record::output), as `carvib study collect`
/// does it: the merged files are staged and renamed into `dir` together, replacing those of
/// an earlier collect (they derive from the shards, which are never touched); the folder is
/// locked against a second collect; a full disk is said for `dir`.
pub fn collect_unit(p: &Prepared, dir: &Path) -> Result<Collected> {
    use carvib_record::output::{fault_point, OutputSet};
    let set = OutputSet::open(dir, true)?;
    fault_point("analysis");
    let mut c = collect_into(p, dir, set.stage()).map_err(|e| match set.restate_no_space(&e) {
        Some(r) => r.into(),
        None => e,
    })?;
    let moved = set.mover();
    set.commit(Some(&COLLECT_OUTPUTS))?;
    for f in &mut c.files {
        *f = moved(f);
    }
    Ok(c)
}

/// [`collect`] reading the shards in `dir` and writing the merged files ([`COLLECT_OUTPUTS`])
/// into `out` (`carvib study collect`: a staging folder renamed into `dir` as one unit).
pub fn collect_into(p: &Prepared, dir: &Path, out: &Path) -> Result<Collected> {
    let rows = complete_rows(p, dir)?;
    let cols = columns(p);
    let mut files = Vec::new();
    let results = out.join("results.csv");
    store::write_rows(&results, &cols, &rows)?;
    files.push(results);
    let np = p.param_columns.len();
    let ok: Vec<&Row> = rows.iter().filter(|r| r.status == "ok").collect();
    let failed = rows.len() - ok.len();
    let col = |j: usize| -> Vec<f64> { ok.iter().map(|r| r.values[j]).collect() };
    let st: Vec<stats::ColumnStats> = cols
        .iter()
        .enumerate()
        .map(|(j, c)| stats::column_stats(c, &col(j)))
        .collect();
    let rank: Vec<Vec<f64>> = (np..cols.len())
        .map(|j| {
            let y = col(j);
            (0..np).map(|k| stats::spearman(&col(k), &y)).collect()
        })
        .collect();
    // Per result: every row's value in order (failed samples are NaN and drop their block).
    let sobol_y: Vec<Vec<f64>> = if p.study.design == DesignKind::Saltelli {
        (np..cols.len()).map(|j| ok_or_nan(&rows, j)).collect()
    } else {
        Vec::new()
    };
    let sobol = (p.study.design == DesignKind::Saltelli).then(|| {
        sobol_y
            .iter()
            .map(|y| stats::sobol_indices(y, np, p.study.seed))
            .collect::<Vec<_>>()
    });
    let morris = (p.study.design == DesignKind::Morris).then(|| {
        // Every row in order (a failed sample is NaN and drops its trajectory).
        let x: Vec<Vec<f64>> = rows.iter().map(|r| r.values[..np].to_vec()).collect();
        (np..cols.len())
            .map(|j| {
                let y = ok_or_nan(&rows, j);
                stats::morris_effects(&x, &y, np)
            })
            .collect::<Vec<_>>()
    });
    let nominal = match p.study.analysis {
        AnalysisKind::Run => None,
        _ => p.nominal_results(&dir.join("runs").join("nominal")).ok(),
    };
    let sens = sensitivity_csv(p, &rank, sobol.as_deref(), morris.as_deref());
    let sens_path = out.join("sensitivity.csv");
    store::write_atomic(&sens_path, sens.as_bytes())?;
    files.push(sens_path);
    let summary_md = summary_markdown(
        p,
        &st,
        &rank,
        sobol.as_deref(),
        morris.as_deref(),
        nominal.as_deref(),
        failed,
        &rows,
    );
    let md_path = out.join("summary.md");
    store::write_atomic(&md_path, summary_md.as_bytes())?;
    files.push(md_path);
    let json = summary_json(
        p,
        failed,
        &st,
        nominal.as_deref(),
        &rank,
        sobol.as_deref(),
        morris.as_deref(),
    );
    let jp = out.join("summary.json");
    store::write_atomic(
        &jp,
        (serde_json::to_string_pretty(&json).unwrap() + "\n").as_bytes(),
    )?;
    files.push(jp);
    let envelopes = envelopes_in(dir)?;
    if p.study.plots {
        files.extend(plots::write_plots(
            p,
            out,
            &rows,
            &rank,
            nominal.as_deref(),
            &envelopes,
        )?);
        if let Some(sob) = &sobol {
            let conv: Vec<plots::SobolConvergence> = sobol_y
                .iter()
                .map(|y| stats::sobol_convergence(y, np))
                .collect();
            files.extend(plots::write_sobol_plots(p, out, &rows, sob, &conv)?);
        }
    }
    Ok(Collected {
        rows,
        stats: st,
        rank_correlation: rank,
        sobol,
        morris,
        nominal,
        failed,
        files,
        summary_md,
    })
}

/// Sample `i` evaluated; a panic inside is the sample's error, not the shard's.
fn evaluate_caught(p: &Prepared, out: &Path, i: usize) -> SampleResult {
    let dir = p.run_dir(out, i);
    std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| p.evaluate(i, &dir))).unwrap_or_else(
        |e| {
            let msg = e
                .downcast_ref::<String>()
                .cloned()
                .or_else(|| e.downcast_ref::<&str>().map(|s| s.to_string()))
                .unwrap_or_default();
            SampleResult {
                index: i,
                params: p.values(i),
                results: vec![f64::NAN; p.result_columns.len()],
                status: format!("error: panic: {msg}"),
                envelope: None,
            }
        },
    )
}

/// The envelope file rewritten clean (a line cut by a kill is dropped).
fn rewrite_envelope(path: &Path) -> Result<()> {
    let envs = store::read_envelope(path)?;
    let mut s = String::new();
    for (i, m) in &envs {
        s.push_str(&store::envelope_line(*i, m));
    }
    store::write_atomic(path, s.as_bytes())
}

fn open_append(path: &Path) -> Result<std::fs::File> {
    std::fs::OpenOptions::new()
        .append(true)
        .open(path)
        .map_err(|e| io(path, e))
}

/// Every sample's row from the shards in `dir`, by index; an error if any is missing.
fn complete_rows(p: &Prepared, dir: &Path) -> Result<Vec<Row>> {
    let hs = check_folder(p, dir)?;
    if hs.is_empty() {
        return Err(Error::NoShards {
            dir: dir.to_path_buf(),
        });
    }
    let rows = rows_in(p, dir)?;
    let total = p.study.total_samples();
    if rows.len() < total {
        let missing: Vec<usize> = (0..total).filter(|i| !rows.contains_key(i)).collect();
        let shards: Vec<String> = hs
            .iter()
            .map(|(_, h)| format!("{}/{}", h.shard, h.shards))
            .collect();
        return Err(Error::SamplesMissing {
            dir: dir.to_path_buf(),
            missing,
            total,
            shards,
        });
    }
    Ok(rows.into_values().collect())
}

/// Column `j` of every row in order, NaN for a failed sample (Saltelli and Morris need
/// the positions).
fn ok_or_nan(rows: &[Row], j: usize) -> Vec<f64> {
    rows.iter()
        .map(|r| {
            if r.status == "ok" {
                r.values[j]
            } else {
                f64::NAN
            }
        })
        .collect()
}

/// sensitivity.csv: one row per (result, parameter): Spearman, and Sobol and Morris
/// indices where the design gives them.
fn sensitivity_csv(
    p: &Prepared,
    rank: &[Vec<f64>],
    sobol: Option<&[stats::SobolIndices]>,
    morris: Option<&[stats::MorrisEffects]>,
) -> String {
    let mut sens = String::from("result,parameter,spearman");
    if sobol.is_some() {
        sens.push_str(",sobol_first,sobol_first_lo,sobol_first_hi,sobol_total,sobol_total_lo,sobol_total_hi,first_above_total");
    }
    if morris.is_some() {
        sens.push_str(",morris_mu,morris_mu_star,morris_sigma,morris_mu_star_scaled");
    }
    sens.push('\n');
    for (ri, rc) in p.result_columns.iter().enumerate() {
        for (k, pc) in p.param_columns.iter().enumerate() {
            let _ = write!(sens, "{rc},{pc},{}", store::num(rank[ri][k]));
            if let Some(s) = sobol {
                let x = &s[ri];
                let _ = write!(
                    sens,
                    ",{},{},{},{},{},{},{}",
                    store::num(x.first[k]),
                    store::num(x.first_ci[k][0]),
                    store::num(x.first_ci[k][1]),
                    store::num(x.total[k]),
                    store::num(x.total_ci[k][0]),
                    store::num(x.total_ci[k][1]),
                    x.first_above_total[k]
                );
            }
            if let Some(m) = morris {
                let m = &m[ri];
                let _ = write!(
                    sens,
                    ",{},{},{},{}",
                    store::num(m.mu[k]),
                    store::num(m.mu_star[k]),
                    store::num(m.sigma[k]),
                    store::num(m.mu_star_scaled[k])
                );
            }
            sens.push('\n');
        }
    }
    sens
}

/// summary.json: the study, its parameters and every statistic and index by name.
fn summary_json(
    p: &Prepared,
    failed: usize,
    st: &[stats::ColumnStats],
    nominal: Option<&[f64]>,
    rank: &[Vec<f64>],
    sobol: Option<&[stats::SobolIndices]>,
    morris: Option<&[stats::MorrisEffects]>,
) -> serde_json::Value {
    serde_json::json!({
        "study": p.study.name,
        "study_hash": p.hash,
        "samples": p.study.total_samples(),
        "failed": failed,
        "design": format!("{:?}", p.study.design),
        "parameters": p.study.params.iter().zip(&p.nominal).map(|(q, n)| serde_json::json!({
            "name": q.name, "keys": q.keys, "nominal": n, "distribution": q.dist.describe(), "absolute": q.absolute,
        })).collect::<Vec<_>>(),
        "statistics": st,
        "nominal": nominal.map(|v| p.result_columns.iter().zip(v).map(|(c, x)| (c.clone(), *x)).collect::<BTreeMap<_, _>>()),
        "rank_correlation": p.result_columns.iter().zip(rank).map(|(c, r)| (c.clone(), p.param_columns.iter().cloned().zip(r.iter().copied()).collect::<BTreeMap<_, _>>())).collect::<BTreeMap<_, _>>(),
        "sobol": sobol.map(|s| p.result_columns.iter().cloned().zip(s.iter().cloned()).collect::<BTreeMap<_, _>>()),
        "morris": morris.map(|s| p.result_columns.iter().cloned().zip(s.iter().cloned()).collect::<BTreeMap<_, _>>()),
    })
}

fn summary_markdown(
    p: &Prepared,
    st: &[stats::ColumnStats],
    rank: &[Vec<f64>],
    sobol: Option<&[stats::SobolIndices]>,
    morris: Option<&[stats::MorrisEffects]>,
    nominal: Option<&[f64]>,
    failed: usize,
    rows: &[Row],
) -> String {
    let np = p.param_columns.len();
    let mut s = format!(
        "# Study: {}\n\nDesign {:?}, {} samples, seed {}, analysis {:?}; study hash {}.\n\n",
        p.study.name,
        p.study.design,
        p.study.total_samples(),
        p.study.seed,
        p.study.analysis,
        p.hash
    );
    if failed > 0 {
        let first = rows.iter().find(|r| r.status != "ok").unwrap();
        let _ = writeln!(
            s,
            "**{failed} samples failed** (their results are NaN; first: sample {}: {}).\n",
            first.index, first.status
        );
    }
    s.push_str(
        "## Parameters\n\n| parameter | keys | nominal | distribution |\n|---|---|---|---|\n",
    );
    for (q, n) in p.study.params.iter().zip(&p.nominal) {
        let _ = writeln!(
            s,
            "| {} | `{}` | {} | {}{} |",
            q.name,
            q.keys.join("`, `"),
            n,
            q.dist.describe(),
            if q.absolute { "" } else { " × nominal" }
        );
    }
    s.push_str("\n## Results\n\n| column | nominal | mean | std | p5 | p50 | p95 | min | max | n |\n|---|---|---|---|---|---|---|---|---|---|\n");
    for (j, c) in st.iter().enumerate() {
        let nom = if j < np {
            p.nominal[j]
        } else {
            nominal.map_or(f64::NAN, |v| v[j - np])
        };
        let _ = writeln!(
            s,
            "| {} | {:.6} | {:.6} | {:.6} | {:.6} | {:.6} | {:.6} | {:.6} | {:.6} | {} |",
            c.column, nom, c.mean, c.std, c.p5, c.p50, c.p95, c.min, c.max, c.n
        );
    }
    s.push_str("\n## Sensitivity: Spearman rank correlation\n\n| result |");
    for c in &p.param_columns {
        let _ = write!(s, " {c} |");
    }
    s.push_str("\n|---|");
    s.push_str(&"---|".repeat(np));
    s.push('\n');
    for (r, c) in rank.iter().zip(&p.result_columns) {
        let _ = write!(s, "| {c} |");
        for v in r {
            let _ = write!(s, " {v:+.3} |");
        }
        s.push('\n');
    }
    if let Some(mor) = morris {
        let _ = write!(
            s,
            "\n## Morris elementary effects\n\n{} trajectories of {} steps on a {}-level grid. Per parameter: μ* (mean |Δy/Δx|, the importance), σ (spread: non-linearity or interactions), μ*·std(x) (the output change per one std of the parameter, comparable across parameters).\n\n| result |",
            p.study.samples,
            np,
            p.study.morris_levels
        );
        for c in &p.param_columns {
            let _ = write!(s, " {c} μ* / σ / μ*·std |");
        }
        s.push_str("\n|---|");
        s.push_str(&"---|".repeat(np));
        s.push('\n');
        for (m, c) in mor.iter().zip(&p.result_columns) {
            let _ = write!(s, "| {c} |");
            for k in 0..np {
                let _ = write!(
                    s,
                    " {:.4e} / {:.4e} / {:.4e} |",
                    m.mu_star[k], m.sigma[k], m.mu_star_scaled[k]
                );
            }
            s.push('\n');
        }
    }
    if let Some(sob) = sobol {
        let n = sob.iter().map(|x| x.n).max().unwrap_or(0);
        let _ = write!(
            s,
            "\n## Sobol indices\n\nFirst order S1 / total ST (outputs centred; Saltelli 2010, Jansen) over {n} base samples, with 95 % bootstrap intervals ({} resamples of the blocks). ",
            stats::SOBOL_RESAMPLES
        );
        s.push_str("S1 ≤ ST holds for every model: **S1 > ST** marks an interval of S1 above that of ST (too few samples or a noisy output — add samples). `plots/sobol_convergence_*` shows the indices against the number of base samples.\n\n| result |");
        for c in &p.param_columns {
            let _ = write!(s, " {c} |");
        }
        s.push_str("\n|---|");
        s.push_str(&"---|".repeat(np));
        s.push('\n');
        let mut violations = Vec::new();
        for (x, c) in sob.iter().zip(&p.result_columns) {
            let _ = write!(s, "| {c} |");
            for k in 0..np {
                let _ = write!(
                    s,
                    " {:.3} [{:.3}, {:.3}] / {:.3} [{:.3}, {:.3}]{} |",
                    x.first[k],
                    x.first_ci[k][0],
                    x.first_ci[k][1],
                    x.total[k],
                    x.total_ci[k][0],
                    x.total_ci[k][1],
                    if x.first_above_total[k] {
                        " **S1 > ST**"
                    } else {
                        ""
                    }
                );
                if x.first_above_total[k] {
                    violations.push(format!("{c} / {}", p.param_columns[k]));
                }
            }
            s.push('\n');
        }
        if !violations.is_empty() {
            let _ = writeln!(
                s,
                "\n**S1 > ST beyond the intervals** for {} pair(s): {} — these indices are not converged.",
                violations.len(),
                violations.join(", ")
            );
        }
    }
    s
}
