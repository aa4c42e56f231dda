//! `carvib compare <measured> <simulated>`: test–model correlation (docs/correlation.md).
//! Measured: UFF 58/58b (+151/164) or CSV; simulated: frf.json, recording (.mcap) or
//! scenario (.toml, linear FRFs on the measured lines). Writes compare.json/.md, mac.svg and
//! overlay plots per channel. `carvib compare --export-uff F <frf.json|recording.mcap|scenario>`
//! writes carvib's FRFs as UFF 58 instead.
use anyhow::{bail, Context, Result};
use carvib_rig::{correlate, read_measured, write_correlation, ChannelMap, CorrelationOptions};
use clap::Args;
use std::path::{Path, PathBuf};

#[derive(Args)]
pub struct CompareArgs {
    /// Measured FRFs: UFF (dataset 58/58b) or CSV (frequency_hz,<name>_re,<name>_im,...).
    /// With --export-uff: the carvib FRFs to export (frf.json, .mcap or scenario .toml).
    pub measured: PathBuf,
    /// Model FRFs: frf.json, a recording (.mcap) or a scenario (.toml, linear FRFs).
    pub simulated: Option<PathBuf>,
    /// TOML map: file node + direction (or name) → carvib sensor, sign, units.
    #[arg(long)]
    pub map: Option<PathBuf>,
    /// Output directory (default: recordings/compare_<measured stem>/).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Compared band, `lo,hi` in Hz (default: the overlap of both sides).
    #[arg(long, value_parser = parse_band)]
    pub band: Option<(f64, f64)>,
    /// Lowest MAC for a mode pair.
    #[arg(long, default_value_t = 0.5)]
    pub min_mac: f64,
    /// Largest |Δf|/f for a mode pair.
    #[arg(long, default_value_t = 0.25)]
    pub max_df: f64,
    /// Write the FRFs of <measured> (a carvib frf.json / recording / scenario) as UFF 58 to
    /// this file instead of comparing.
    #[arg(long)]
    pub export_uff: Option<PathBuf>,
    /// With --export-uff: binary 58b instead of ASCII.
    #[arg(long)]
    pub binary: bool,
    /// Replace existing output files.
    #[arg(long)]
    pub overwrite: bool,
}

fn parse_band(s: &str) -> Result<(f64, f64), String> {
    let v: Vec<f64> = s
        .split(',')
        .map(|t| t.trim().parse::<f64>())
        .collect::<std::result::Result<_, _>>()
        .map_err(|_| format!("expected lo,hi in Hz, found `{s}`"))?;
    match v[..] {
        [a, b] if a.is_finite() && b.is_finite() && 0.0 <= a && a < b => Ok((a, b)),
        _ => Err(format!("expected lo,hi with 0 <= lo < hi, found `{s}`")),
    }
}

fn stem(p: &Path) -> String {
    p.file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "measured".into())
}

fn export(a: &CompareArgs, out: &Path) -> Result<()> {
    if a.simulated.is_some() {
        bail!("--export-uff takes one input (the carvib FRFs), not two");
    }
    if out.exists() && !a.overwrite {
        bail!("{} exists (use --overwrite)", out.display());
    }
    // a scenario: its linear FRFs on the analysis lines
    let lines: Vec<f64> = match carvib_model::load_scenario(&a.measured) {
        Ok(sc) if a.measured.extension().is_some_and(|e| e == "toml") => {
            carvib_signal::frequency_grid(
                sc.analysis.band[0],
                sc.analysis.band[1],
                sc.analysis.resolution_hz,
            )
        }
        _ => Vec::new(),
    };
    let (set, what) = carvib_rig::model_frf(&a.measured, &lines)?;
    let recs = carvib_rig::frf_to_uff(&set, a.binary)?;
    carvib_signal::uff::write_uff58(out, &recs)
        .with_context(|| format!("writing {}", out.display()))?;
    println!(
        "wrote {} ({} FRFs of {what} as UFF 58{}; node = channel number, +Z, reference node 0)",
        out.display(),
        recs.len(),
        if a.binary { "b" } else { "" }
    );
    for r in &recs {
        println!("  node {:3} {}  {}", r.rsp_node, r.rsp_label(), r.id[0]);
    }
    Ok(())
}

pub fn run(a: CompareArgs) -> Result<()> {
    if let Some(out) = &a.export_uff {
        return export(&a, out);
    }
    let Some(sim) = &a.simulated else {
        bail!("give the model side: a frf.json, a recording (.mcap) or a scenario (.toml)");
    };
    let map = match &a.map {
        Some(p) => Some(ChannelMap::load(p)?),
        None => None,
    };
    let measured = read_measured(&a.measured, map.as_ref())?;
    let lines = measured
        .frf
        .channels
        .first()
        .map(|c| c.frequency_hz.clone())
        .unwrap_or_default();
    let (model, what) = carvib_rig::model_frf(sim, &lines)?;
    let o = CorrelationOptions {
        band_hz: a.band,
        min_mac: a.min_mac,
        max_df: a.max_df,
    };
    let c = correlate(&measured, &model, &o)?;
    let out = a.out.clone().unwrap_or_else(|| {
        PathBuf::from("recordings").join(format!("compare_{}", stem(&a.measured)))
    });
    let title = format!("{} vs {}", a.measured.display(), sim.display());
    let files = write_correlation(&c, &out, &title, a.overwrite)?;
    println!(
        "measured: {} ({} channels)",
        a.measured.display(),
        measured.frf.channels.len()
    );
    for o in &c.channel_origin {
        println!("  {o}");
    }
    println!("model: {what}");
    println!(
        "{} shared channels, {:.2}-{:.2} Hz, unit {}; {} test modes, {} model modes fitted",
        c.channels.len(),
        c.band_hz.0,
        c.band_hz.1,
        c.unit,
        c.test_modes.len(),
        c.model_modes.len()
    );
    println!("  mode   f test    f model    Δf [Hz]  Δf [%]  ζ test  ζ model   MAC");
    for (k, p) in c.pairs.iter().enumerate() {
        println!(
            "  {:4} {:8.3} {:10.3} {:+10.3} {:+7.2} {:6.2} % {:6.2} % {:6.3}",
            k + 1,
            p.f_test_hz,
            p.f_model_hz,
            p.df_hz,
            p.df_percent,
            100.0 * p.zeta_test,
            100.0 * p.zeta_model,
            p.mac
        );
    }
    for n in &c.notes {
        println!("note: {n}");
    }
    println!("wrote {} files to {}", files.len(), out.display());
    Ok(())
}
