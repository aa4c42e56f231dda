//! `carvib frf`: FRFs of a recording (from its `carvib.analysis` metadata), or with
//! `--linear` the FRFs of the linearised model of a scenario; `--compare` overlays a
//! time-domain `frf.json` on the linear FRF.
use anyhow::{bail, Context, Result};

use carvib_mech::linear::FrictionMode;

use carvib_analysis::tables::resonance_summary;
use carvib_analysis::Overrides;
use carvib_record::output::{self, OutputSet};
use clap::Args;
use std::path::{Path, PathBuf};

#[derive(Args)]
pub struct FrfArgs {
    /// Recording (.mcap), or with --linear a scenario (.toml).
    pub input: PathBuf,
    /// Linear FRF of the scenario's linearised model instead of a recording's FRF.
    #[arg(long)]
    pub linear: bool,
    /// Output directory (default: `<stem>_frf/` next to the recording; with --linear
    /// `recordings/<scenario stem>_linear/`).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Frequency resolution [Hz] (overrides the recording's / scenario's).
    #[arg(long)]
    pub resolution: Option<f64>,
    /// hann | hamming | rectangular (overrides the recording's).
    #[arg(long, value_parser = parse_window)]
    pub window: Option<carvib_model::Window>,
    /// H1 | H2 | Hv (overrides the recording's).
    #[arg(long, value_parser = parse_estimator)]
    pub estimator: Option<carvib_model::Estimator>,
    /// Linear: friction DOFs sliding (free).
    #[arg(long, conflicts_with = "stuck")]
    pub sliding: bool,
    /// Linear: friction DOFs stuck (locked).
    #[arg(long)]
    pub stuck: bool,
    /// Linear: sensor whose modal contributions are written (default: largest peak).
    #[arg(long)]
    pub output: Option<String>,
    /// A time-domain frf.json to compare with the linear FRF (overlay plots + difference table).
    #[arg(long)]
    pub compare: Option<PathBuf>,
    /// Nonlinear FRF of a scenario's sine test by harmonic balance (docs/harmonic-balance.md).
    #[arg(long, conflicts_with = "linear")]
    pub harmonic_balance: bool,
    /// Harmonic balance: excitation levels, factors on the scenario's amplitude (`0.5,1,2`).
    #[arg(long, value_delimiter = ',', requires = "harmonic_balance")]
    pub levels: Option<Vec<f64>>,
    /// Harmonic balance: harmonics H (default 15).
    #[arg(long, requires = "harmonic_balance")]
    pub harmonics: Option<usize>,
    /// Harmonic balance: Floquet stability and 2H convergence on `local` lines (folds,
    /// stick/slip and lift-off onsets, the peak; the default), `all` lines, or `off`.
    #[arg(long, requires = "harmonic_balance", default_value = "local")]
    pub checks: carvib_hbm::Checks,
    /// Harmonic balance: strut friction law, `hybrid` (the default: regularised, with the
    /// lines next to a whole-period stick re-solved exactly), `smooth` (regularised) or
    /// `exact` (DLFT stick–slip on every line, ~15× slower; docs/harmonic-balance.md).
    #[arg(long, requires = "harmonic_balance", default_value = "hybrid")]
    pub friction: carvib_hbm::vehicle::FrictionTreatment,
    /// Replace existing output files.
    #[arg(long)]
    pub overwrite: bool,
}

fn parse_window(s: &str) -> Result<carvib_model::Window, String> {
    serde_json::from_value(serde_json::Value::String(s.into()))
        .map_err(|_| format!("expected hann, hamming or rectangular, found `{s}`"))
}

fn parse_estimator(s: &str) -> Result<carvib_model::Estimator, String> {
    serde_json::from_value(serde_json::Value::String(s.into()))
        .map_err(|_| format!("expected H1, H2 or Hv, found `{s}`"))
}

fn stem(p: &Path) -> String {
    p.file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "out".into())
}

pub fn run(a: FrfArgs) -> Result<()> {
    if let Some(r) = a.resolution {
        if !(r.is_finite() && r > 0.0) {
            bail!("--resolution: expected a resolution > 0 Hz, found {r}");
        }
    }
    if a.linear {
        return run_linear(&a);
    }
    if a.harmonic_balance {
        return crate::cmd_hbm::run(&a);
    }
    // Flags of the linear FRF are refused, not ignored, on a recording.
    for (given, flag) in [
        (a.compare.is_some(), "--compare"),
        (a.output.is_some(), "--output"),
        (a.sliding, "--sliding"),
        (a.stuck, "--stuck"),
    ] {
        if given {
            bail!("{flag} applies to the linear FRF: add --linear (and give a scenario), or leave it out for a recording");
        }
    }
    let out = a
        .out
        .clone()
        .unwrap_or_else(|| a.input.with_file_name(format!("{}_frf", stem(&a.input))));
    // One unit of outputs: refused before reading, renamed into place at the end.
    let set = OutputSet::open(&out, a.overwrite)?;
    set.refuse_existing(&carvib_analysis::ANALYSIS_OUTPUTS)?;
    // The reader's errors name the file.
    let rec = carvib_record::read_recording(&a.input, None)?;
    let ov = Overrides {
        resolution_hz: a.resolution,
        window: a.window,
        estimator: a.estimator,
    };
    let t = std::time::Instant::now();
    output::fault_point("analysis");
    let r = carvib_analysis::analyse_recording(&rec, set.stage(), true, &ov)
        .map_err(|e| no_space(e.into(), &set))?;
    let files = set
        .commit(Some(&carvib_analysis::ANALYSIS_OUTPUTS))
        .map_err(anyhow::Error::from)?;
    for w in &r.warnings {
        eprintln!("warning: {w}");
    }
    let said = carvib_analysis::tables::recording_frf_text(&a.input, &r, t.elapsed().as_secs_f64());
    print!("{said}");
    println!("wrote {} files to {}", files.len(), out.display());
    Ok(())
}

/// A full disk while writing the staged outputs, said for the output folder.
pub(crate) fn no_space(e: anyhow::Error, set: &OutputSet) -> anyhow::Error {
    match set.restate_no_space(e.as_ref()) {
        Some(r) => r.into(),
        None => e,
    }
}

fn run_linear(a: &FrfArgs) -> Result<()> {
    let sc = carvib_model::load_scenario(&a.input)?;
    let out = a
        .out
        .clone()
        .unwrap_or_else(|| PathBuf::from("recordings").join(format!("{}_linear", stem(&a.input))));
    let friction = if a.sliding {
        Some(FrictionMode::Sliding)
    } else if a.stuck {
        Some(FrictionMode::Stuck)
    } else {
        None
    };
    let set = OutputSet::open(&out, a.overwrite)?;
    let names = carvib_rig::linear_output_names(a.compare.is_some());
    set.refuse_existing(&names)?;
    let time = match &a.compare {
        Some(c) => Some(
            carvib_signal::read_frf_json(c).with_context(|| format!("reading {}", c.display()))?,
        ),
        None => None,
    };
    let r = carvib_rig::linear_test(
        &sc,
        set.stage(),
        &carvib_rig::LinearOptions {
            friction,
            resolution_hz: a.resolution,
            output: a.output.clone(),
            overwrite: true,
        },
    )
    .map_err(|e| no_space(e.into(), &set))?;
    let rows = match &time {
        Some(time) => Some(
            carvib_analysis::compare_with_linear(time, &r.frf, set.stage(), true)
                .map_err(|e| no_space(e.into(), &set))?
                .1,
        ),
        None => None,
    };
    let files = set.commit(Some(&names))?;
    println!("{}", r.header(&a.input));
    print!("{}", resonance_summary(&r.resonances));
    println!("modal contributions at {}", r.contributions_at);
    if let (Some(c), Some(rows)) = (&a.compare, &rows) {
        print!("{}", carvib_analysis::tables::compare_rows_text(c, rows));
    }
    println!("wrote {} files to {}", files.len(), out.display());
    Ok(())
}
