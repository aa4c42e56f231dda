//! `carvib study`: parameter studies (DOE, Monte Carlo) over a scene's keys, on all
//! cores or as one shard of a Slurm / Kubernetes job array; `carvib study collect` merges
//! the shards. docs/studies.md.
use anyhow::bail;
use carvib_record::output;
use carvib_study::messages::ProgressThrottle;
use carvib_study::shard::{parse_shard, shard_from_env};
use carvib_study::{run_shard, Prepared, ShardOptions, Study, StudyProgress};
use clap::{Args, Subcommand};
use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;
use std::sync::Arc;

#[derive(Args)]
#[command(args_conflicts_with_subcommands = true)]
pub struct StudyArgs {
    #[command(subcommand)]
    pub cmd: Option<StudyCmd>,
    #[command(flatten)]
    pub run: RunStudyArgs,
}

#[derive(Subcommand)]
pub enum StudyCmd {
    /// Merge the shards in DIR into results.csv, summary, sensitivities and plots.
    Collect {
        dir: PathBuf,
        /// The study file (default: the one named in the shards' headers).
        #[arg(long)]
        study: Option<PathBuf>,
    },
}

#[derive(Args)]
pub struct RunStudyArgs {
    /// The study file (TOML): scene, parameters, design, analysis.
    pub study: Option<PathBuf>,
    /// Output folder (default: studies/<study file name>). Samples already in it are
    /// skipped (resume).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Samples evaluated at once (default: all cores).
    #[arg(long, value_parser = crate::ranges::count)]
    pub jobs: Option<usize>,
    /// Run only shard K of N (0-based), e.g. 2/4. Default: K from SLURM_ARRAY_TASK_ID or
    /// Kubernetes' JOB_COMPLETION_INDEX, N from CARVIB_SHARDS; else the whole study,
    /// collected at the end.
    #[arg(long)]
    pub shard: Option<String>,
    /// No progress line.
    #[arg(long, short)]
    pub quiet: bool,
}

pub fn run(a: StudyArgs, cancel: Arc<AtomicBool>) -> anyhow::Result<()> {
    if let Some(StudyCmd::Collect { dir, study }) = a.cmd {
        return run_collect(&dir, study.as_deref());
    }
    let r = a.run;
    let Some(file) = r.study else {
        bail!("expected a study file: carvib study <study.toml> [--out DIR] [--jobs N] [--shard K/N], or carvib study collect DIR");
    };
    let study = Study::open(&file)?;
    let out = r
        .out
        .unwrap_or_else(|| PathBuf::from("studies").join(file.file_stem().unwrap_or_default()));
    let mut p = Prepared::new(study)?;
    p.cancel = Some(cancel.clone());
    let (shard, sharded) = match &r.shard {
        Some(s) => (parse_shard(s)?, true),
        None => match shard_from_env()? {
            Some(s) => (s, true),
            None => ((0, 1), false),
        },
    };
    let jobs = r.jobs.unwrap_or_else(|| {
        std::thread::available_parallelism()
            .map(|n| n.get())
            .unwrap_or(1)
            .div_ceil(p.study.threads_per_sample)
            .max(1)
    });
    if jobs == 0 {
        bail!("--jobs 0: expected at least 1");
    }
    if !r.quiet {
        eprintln!("{}", p.banner(shard, jobs, &out));
    }
    // stderr a terminal: the progress line is redrawn in place.
    let tty = std::io::stderr().is_terminal();
    let quiet = r.quiet;
    let throttle = ProgressThrottle::new(tty);
    let show = |pr: &StudyProgress| {
        if let Some(msg) = throttle.due(pr).filter(|_| !quiet) {
            eprint!("{msg}");
        }
    };
    let o = run_shard(
        &p,
        &ShardOptions {
            out: out.clone(),
            jobs,
            shard: shard.0,
            shards: shard.1,
            cancel: Some(cancel),
        },
        &show,
    );
    if tty && !quiet {
        eprintln!();
    }
    let o = o.map_err(|e| said(e.into(), &out))?;
    if !quiet {
        eprintln!("{}", o.summary(shard));
    }
    if sharded && shard.1 > 1 {
        if !quiet {
            eprintln!(
                "when every shard is done: carvib study collect {}",
                out.display()
            );
        }
        return Ok(());
    }
    let c = carvib_study::collect_unit(&p, &out)?;
    print!("{}", c.text(&out));
    Ok(())
}

/// A full disk in a study's error, said for the study folder.
fn said(e: anyhow::Error, dir: &Path) -> anyhow::Error {
    if output::is_no_space(e.as_ref()) {
        output::no_space(dir, None).into()
    } else {
        e
    }
}

fn run_collect(dir: &Path, study: Option<&Path>) -> anyhow::Result<()> {
    let file = match study {
        Some(f) => f.to_path_buf(),
        None => {
            let hs = carvib_study::store::shard_headers(dir).map_err(anyhow::Error::msg)?;
            let Some((_, h)) = hs.first() else {
                bail!(
                    "{}: no shards (shard-K-of-N.json) of a study",
                    dir.display()
                );
            };
            PathBuf::from(&h.study_file)
        }
    };
    let p = Prepared::new(Study::open(&file)?)?;
    let c = carvib_study::collect_unit(&p, dir)?;
    print!("{}", c.text(dir));
    Ok(())
}
