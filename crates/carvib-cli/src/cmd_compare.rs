//! `carvib compare <measured> <simulated>`: test–model correlation (docs/validation.md).
//! Measured: UFF 58/58b (+151/164) or CSV; simulated: frf.json, recording (.mcap) or
//! scenario (.toml, linear FRFs on the measured lines). Writes compare.json/.md, mac.svg/.png and
//! overlay plots per channel. `carvib export uff` writes carvib's FRFs as UFF 58.
use anyhow::Result;
use carvib_analysis::{
    correlate, read_measured, write_correlation, ChannelMap, CorrelationOptions,
};
use carvib_record::output::{self, OutputSet};
use clap::Args;
use std::path::{Path, PathBuf};

#[derive(Args)]
pub struct CompareArgs {
    /// Measured FRFs: UFF (dataset 58/58b) or CSV (frequency_hz,<name>_re,<name>_im,...).
    pub measured: PathBuf,
    /// Model FRFs: frf.json, a recording (.mcap) or a scenario (.toml, linear FRFs).
    pub simulated: PathBuf,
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
    #[arg(long, default_value_t = 0.5, value_parser = crate::ranges::mac)]
    pub min_mac: f64,
    /// Largest |Δf|/f for a mode pair.
    #[arg(long, default_value_t = 0.25, value_parser = crate::ranges::relative_df)]
    pub max_df: f64,
    /// The reference (excitation) to compare, `NODE+DIR` e.g. `1+Z` or `1:3`: for files with
    /// several references, and for roving-reference files the fixed response point
    /// (overrides the map's `[reference]`).
    #[arg(long, value_parser = parse_reference)]
    pub reference: Option<(i64, String)>,
    /// Plots on a linear frequency axis (default: logarithmic).
    #[arg(long)]
    pub linear_frequency: bool,
    /// Replace existing output files.
    #[arg(long)]
    pub overwrite: bool,
}

fn parse_reference(s: &str) -> Result<(i64, String), String> {
    let t = s.trim();
    let k = t
        .find(|c: char| !c.is_ascii_digit())
        .ok_or_else(|| format!("expected NODE+DIR like `1+Z`, found `{s}`"))?;
    let (n, d) = t.split_at(k);
    let d = d.trim_start_matches(':');
    let node: i64 = n
        .parse()
        .map_err(|_| format!("expected NODE+DIR like `1+Z`, found `{s}`"))?;
    if carvib_analysis::uff::parse_dir(d).is_none() {
        return Err(format!(
            "direction `{d}` of `{s}` (expected +X, -Z, RX, 3, ...)"
        ));
    }
    Ok((node, d.to_string()))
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

pub fn run(a: CompareArgs) -> Result<()> {
    let sim = &a.simulated;
    let out = a.out.clone().unwrap_or_else(|| {
        PathBuf::from("recordings").join(format!("compare_{}", stem(&a.measured)))
    });
    // One unit of outputs (carvib_record::output): refused before reading and fitting,
    // staged, renamed into place together.
    let set = OutputSet::open(&out, a.overwrite)?;
    let earlier = carvib_analysis::earlier_compare_outputs(&set);
    set.refuse_existing(&earlier.iter().map(String::as_str).collect::<Vec<_>>())?;
    let mut map = match &a.map {
        Some(p) => Some(ChannelMap::load(p)?),
        None => None,
    };
    if let Some((node, dir)) = &a.reference {
        map.get_or_insert_with(ChannelMap::default)
            .set_reference(*node, dir);
    }
    let measured = read_measured(&a.measured, map.as_ref())?;
    let lines = measured
        .frf
        .channels
        .first()
        .map(|c| c.frequency_hz.clone())
        .unwrap_or_default();
    let model = carvib_rig::model_side(sim, &lines)?;
    let o = CorrelationOptions {
        band_hz: a.band,
        min_mac: a.min_mac,
        max_df: a.max_df,
        log_frequency: !a.linear_frequency,
    };
    output::fault_point("analysis");
    let c = correlate(&measured, &model, &o)?;
    let title = carvib_analysis::tables::compare_title(&a.measured, sim);
    write_correlation(&c, set.stage(), &title, true)
        .map_err(|e| crate::cmd_frf::no_space(e.into(), &set))?;
    // An earlier comparison's files this one did not write (other channels) go with it.
    let stale = carvib_analysis::earlier_compare_outputs(&set);
    let files = set.commit(Some(&stale.iter().map(String::as_str).collect::<Vec<_>>()))?;
    let n = measured.frf.channels.len();
    let summary = carvib_analysis::tables::correlation_summary(&c, &a.measured, n, &model.what);
    print!("{summary}");
    println!("wrote {} files to {}", files.len(), out.display());
    Ok(())
}
