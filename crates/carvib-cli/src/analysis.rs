//! FRF analysis of recordings (broadband Welch or stepped sine) and the files written for
//! any FRF set (JSON, CSV, resonance table, Bode / Im / coherence plots), plus the
//! comparison of a time-domain FRF with the linear reference (issue 7 item 3).
use anyhow::{anyhow, bail, Context, Result};
use carvib_plot::{plot_bode, plot_coherence, plot_imag, series_from_set, PlotOptions};
use carvib_record::Recording;
use carvib_signal::{
    find_peaks, fit_modes, stepped_sine_frf, welch_frf, write_frf_csv, write_frf_json, Estimator,
    FrfKind, FrfSet, ModalFitOptions, PeakKind, PeakOptions, ResonanceTable, SineStep,
    SteppedSineOptions, WelchOptions, Window,
};
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// Name of the MCAP metadata record with the analysis settings.
pub const ANALYSIS_METADATA: &str = "carvib.analysis";

pub struct AnalysisOutput {
    pub frf: FrfSet,
    pub files: Vec<PathBuf>,
    pub resonances: ResonanceTable,
    /// `resonances.to_markdown()` (peak and fitted-mode tables).
    pub resonances_markdown: String,
}

/// Command-line overrides of the recording's analysis metadata.
#[derive(Debug, Clone, Default)]
pub struct Overrides {
    pub resolution_hz: Option<f64>,
    pub window: Option<String>,
    pub estimator: Option<String>,
}

fn get<'a>(m: &'a BTreeMap<String, String>, key: &str) -> Result<&'a str> {
    m.get(key)
        .map(|s| s.as_str())
        .ok_or_else(|| anyhow!("recording metadata `{ANALYSIS_METADATA}` has no key `{key}`"))
}

fn num(m: &BTreeMap<String, String>, key: &str) -> Result<f64> {
    let s = get(m, key)?;
    s.trim().parse::<f64>().map_err(|_| {
        anyhow!("metadata `{ANALYSIS_METADATA}.{key}`: expected a number, found `{s}`")
    })
}

pub fn parse_window(s: &str) -> Result<Window> {
    match s {
        "hann" => Ok(Window::Hann),
        "hamming" => Ok(Window::Hamming),
        "rectangular" => Ok(Window::Rectangular),
        _ => bail!("window: expected hann, hamming or rectangular, found `{s}`"),
    }
}

pub fn parse_estimator(s: &str) -> Result<Estimator> {
    match s {
        "H1" => Ok(Estimator::H1),
        "H2" => Ok(Estimator::H2),
        "Hv" => Ok(Estimator::Hv),
        _ => bail!("estimator: expected H1, H2 or Hv, found `{s}`"),
    }
}

/// Keeps only the lines with lo ≤ f ≤ hi in every channel (and gxx).
pub fn restrict_band(mut set: FrfSet, lo: f64, hi: f64) -> FrfSet {
    let keep: Vec<bool> = set
        .channels
        .first()
        .map(|c| {
            c.frequency_hz
                .iter()
                .map(|&f| f >= lo - 1e-9 && f <= hi + 1e-9)
                .collect()
        })
        .unwrap_or_default();
    let pick = |v: &mut Vec<f64>| {
        let mut i = 0;
        v.retain(|_| {
            let k = keep.get(i).copied().unwrap_or(false);
            i += 1;
            k
        })
    };
    for c in &mut set.channels {
        pick(&mut c.frequency_hz);
        pick(&mut c.re);
        pick(&mut c.im);
        if let Some(v) = c.coherence.as_mut() {
            pick(v);
        }
        if let Some(v) = c.gyy.as_mut() {
            pick(v);
        }
    }
    if let Some(v) = set.gxx.as_mut() {
        pick(v);
    }
    set
}

/// Computes the FRFs described by the recording's `carvib.analysis` metadata and writes
/// the files into `out_dir`.
pub fn analyse_recording(
    rec: &Recording,
    out_dir: &Path,
    overwrite: bool,
) -> Result<AnalysisOutput> {
    analyse_recording_with(rec, out_dir, overwrite, &Overrides::default())
}

pub fn analyse_recording_with(
    rec: &Recording,
    out_dir: &Path,
    overwrite: bool,
    ov: &Overrides,
) -> Result<AnalysisOutput> {
    let frf = compute_recording_frf(rec, ov)?;
    let title = rec
        .metadata
        .get(ANALYSIS_METADATA)
        .and_then(|m| m.get("scenario"))
        .map(|s| s.as_str())
        .unwrap_or("recording");
    let files = write_frf_outputs(&frf, out_dir, title, overwrite)?;
    let resonances = resonance_table(&frf);
    let resonances_markdown = resonances.to_markdown();
    Ok(AnalysisOutput {
        frf,
        files,
        resonances,
        resonances_markdown,
    })
}

/// The FRF of a recording (no files written).
pub fn compute_recording_frf(rec: &Recording, ov: &Overrides) -> Result<FrfSet> {
    let m = rec.metadata.get(ANALYSIS_METADATA).ok_or_else(|| anyhow!("the recording has no `{ANALYSIS_METADATA}` metadata record (not written by `carvib run`?)"))?;
    let kind = get(m, "kind")?;
    let input_topic = get(m, "input")?;
    let outputs: Vec<&str> = get(m, "outputs")?
        .split(',')
        .map(|s| s.trim())
        .filter(|s| !s.is_empty())
        .collect();
    if outputs.is_empty() {
        bail!("metadata `{ANALYSIS_METADATA}.outputs` lists no topics");
    }
    let input = rec
        .channel(input_topic)
        .ok_or_else(|| anyhow!("the recording has no channel `{input_topic}` (analysis input)"))?;
    let outs: Vec<&carvib_record::Channel> = outputs
        .iter()
        .map(|t| {
            rec.channel(t)
                .ok_or_else(|| anyhow!("the recording has no channel `{t}` (analysis output)"))
        })
        .collect::<Result<_>>()?;
    if input.times.len() < 2 {
        bail!("channel `{input_topic}` has fewer than 2 samples");
    }
    let n_all = outs
        .iter()
        .map(|c| c.values.len())
        .fold(input.values.len(), usize::min);
    let t0 = input.times[0];
    let fs = (input.times.len() - 1) as f64 / (input.times[input.times.len() - 1] - t0);
    let fs = (fs * 1e6).round() / 1e6;
    let names: Vec<String> = outputs
        .iter()
        .map(|t| t.rsplit('/').next().unwrap_or(t).to_string())
        .collect();
    let name_refs: Vec<&str> = names.iter().map(|s| s.as_str()).collect();
    let in_unit = match m.get("input_unit") {
        Some(u) => u.clone(),
        None if input.unit.is_empty() => {
            if input_topic.contains("force") {
                "N".to_string()
            } else {
                "m/s^2".to_string()
            }
        }
        None => input.unit.clone(),
    };
    let unit = if in_unit == "N" { "m/s^2/N" } else { "1" };
    let units = vec![unit; names.len()];
    let in_name = input_topic.rsplit('/').next().unwrap_or(input_topic);
    match kind {
        "broadband" => {
            let settle = m.get("settle_s").and_then(|s| s.parse::<f64>().ok()).unwrap_or(0.0);
            let start = input.times.iter().position(|&t| t - t0 >= settle - 1e-12).unwrap_or(n_all).min(n_all);
            let x = &input.values[start..n_all];
            let ys: Vec<&[f64]> = outs.iter().map(|c| &c.values[start..n_all]).collect();
            let res = ov.resolution_hz.map(Ok).unwrap_or_else(|| num(m, "resolution_hz"))?;
            let window = parse_window(ov.window.as_deref().unwrap_or(m.get("window").map(|s| s.as_str()).unwrap_or("hann")))?;
            let estimator = parse_estimator(ov.estimator.as_deref().unwrap_or(m.get("estimator").map(|s| s.as_str()).unwrap_or("H1")))?;
            let overlap = m.get("overlap").and_then(|s| s.parse::<f64>().ok()).unwrap_or(0.5);
            let opts = WelchOptions { resolution_hz: res, overlap, window, estimator, ..Default::default() };
            let set = match m.get("blocks") {
                None => welch_frf(x, &ys, fs, &opts).context("Welch FRF")?,
                // Independent records (simulated in parallel): Welch per record, spectra
                // averaged over all segments of all records.
                Some(b) => {
                    let blocks: Vec<[f64; 2]> = serde_json::from_str(b).context("metadata `blocks`: expected [[start, end], ...]")?;
                    let mut total: Option<carvib_signal::CrossSpectra> = None;
                    for [a, b] in blocks {
                        let i0 = input.times.iter().position(|&t| t - t0 >= a + settle - 1e-9).unwrap_or(n_all).min(n_all);
                        let i1 = input.times.iter().position(|&t| t - t0 >= b - 1e-9).unwrap_or(n_all).min(n_all);
                        let ys: Vec<&[f64]> = outs.iter().map(|c| &c.values[i0..i1]).collect();
                        let cs = carvib_signal::cross_spectra(&input.values[i0..i1], &ys, fs, &opts).with_context(|| format!("Welch FRF of the record {a}..{b} s"))?;
                        total = Some(match total {
                            None => cs,
                            Some(t) => merge_spectra(t, cs),
                        });
                    }
                    total.ok_or_else(|| anyhow!("metadata `blocks` is empty"))?.to_frf_set(opts.estimator)
                }
            };
            let set = set.with_labels(&name_refs, &units).with_input(in_name, &in_unit);
            if let Some(want) = m.get("averages").and_then(|s| s.parse::<usize>().ok()) {
                if set.averages < want {
                    eprintln!("warning: only {} Welch averages (scenario asks for ≥ {want}); the recording is too short for {res} Hz", set.averages);
                }
            }
            let band = m.get("band_hz").map(|s| s.as_str()).unwrap_or("");
            let b: Vec<f64> = band.split(',').filter_map(|s| s.trim().parse().ok()).collect();
            Ok(if b.len() == 2 { restrict_band(set, b[0], b[1]) } else { set })
        }
        "stepped_sine" => {
            let raw: Vec<serde_json::Value> = serde_json::from_str(get(m, "steps")?).context("metadata `steps`: expected a JSON array")?;
            let mut steps = Vec::new();
            for (i, s) in raw.iter().enumerate() {
                let g = |k: &str| s.get(k).and_then(|v| v.as_f64()).ok_or_else(|| anyhow!("metadata `steps[{i}]` has no number `{k}`"));
                let f = g("frequency_hz")?;
                let (a, b) = (g("measure_start_s")? - t0, g("measure_end_s")? - t0);
                steps.push(SineStep { index: i, frequency_hz: f, start_s: a, measure_start_s: a, measure_end_s: b, measure_cycles: ((b - a) * f).round() as u32 });
            }
            let x = &input.values[..n_all];
            let ys: Vec<&[f64]> = outs.iter().map(|c| &c.values[..n_all]).collect();
            let r = stepped_sine_frf(x, &ys, fs, &steps, &SteppedSineOptions::default()).context("stepped-sine FRF")?;
            // Steadiness is judged on the channels that respond at that step: a point on a
            // node line (the windscreen top centre under out-of-phase input) has almost
            // no response, and its relative drift is noise: channels below 5 % of the
            // strongest response at that step are not judged.
            let tol = SteppedSineOptions::default().steady_tolerance;
            let mut unsteady = 0;
            let mut worst: Option<(f64, f64, String)> = None;
            for (k, q) in r.steps.iter().enumerate() {
                let mags: Vec<f64> = r.frf.channels.iter().map(|c| c.re[k].hypot(c.im[k])).collect();
                let top = mags.iter().cloned().fold(0.0, f64::max);
                let mut bad = q.input_drift > tol;
                for (ci, d) in q.drift.iter().enumerate() {
                    if mags[ci] >= 0.05 * top && *d > tol {
                        bad = true;
                        if worst.as_ref().is_none_or(|w| *d > w.1) {
                            worst = Some((q.frequency_hz, *d, outs[ci].topic.clone()));
                        }
                    }
                }
                unsteady += bad as usize;
            }
            if unsteady > 0 {
                let w = worst.map(|(f, d, n)| format!("; worst {n} at {f:.1} Hz: {:.1} %", 100.0 * d)).unwrap_or_default();
                eprintln!("warning: {unsteady} of {} steps not steady (amplitude drift > {:.0} % within the measure window on a responding channel){w}", r.steps.len(), 100.0 * tol);
            }
            Ok(r.frf.with_labels(&name_refs, &units).with_input(in_name, &in_unit))
        }
        _ => bail!("metadata `{ANALYSIS_METADATA}.kind`: expected broadband or stepped_sine, found `{kind}`"),
    }
}

/// Peaks of |H| and Im H per channel and fitted modes (LSCF; accelerance model for a force
/// input, receptance-like for acceleration transmissibility). A failing fit leaves no modes.
pub fn resonance_table(frf: &FrfSet) -> ResonanceTable {
    let Some(c0) = frf.channels.first() else {
        return ResonanceTable::default();
    };
    let f = &c0.frequency_hz;
    let (lo, hi) = (
        f.first().copied().unwrap_or(0.0),
        f.last().copied().unwrap_or(0.0),
    );
    let vals: Vec<Vec<carvib_signal::Complex64>> =
        frf.channels.iter().map(|c| c.values()).collect();
    let refs: Vec<&[carvib_signal::Complex64]> = vals.iter().map(|v| v.as_slice()).collect();
    let kind = if frf.input_unit.as_deref() == Some("N") {
        FrfKind::Accelerance
    } else {
        FrfKind::Receptance
    };
    // Skip DC (an accelerance is 0 there) for the fit.
    let opts = ModalFitOptions {
        f_lo_hz: lo.max(f.get(1).copied().unwrap_or(lo) * 0.5).max(0.1),
        f_hi_hz: hi,
        frf_kind: kind,
        ..Default::default()
    };
    let modes = if f.len() > 8 {
        fit_modes(f, &refs, &opts).unwrap_or_default()
    } else {
        Vec::new()
    };
    ResonanceTable::from_frf(frf, &PeakOptions::default(), &modes)
}

/// Fails if any of `paths` exists and `overwrite` is false.
pub fn check_writable(paths: &[PathBuf], overwrite: bool) -> Result<()> {
    if !overwrite {
        if let Some(p) = paths.iter().find(|p| p.exists()) {
            bail!("{} exists; pass --overwrite to replace it", p.display());
        }
    }
    Ok(())
}

fn plot_opts(title: &str, unit: &str, f: Option<(f64, f64)>) -> PlotOptions {
    PlotOptions {
        title: title.to_string(),
        unit: unit.to_string(),
        f_range_hz: f,
        ..Default::default()
    }
}

/// Writes frf.json, frf.csv, resonances.json/.md and bode/imag(/coherence) .svg/.png
/// (channels overlaid) into `out_dir`; returns the paths.
pub fn write_frf_outputs(
    frf: &FrfSet,
    out_dir: &Path,
    title: &str,
    overwrite: bool,
) -> Result<Vec<PathBuf>> {
    let has_coh = frf.channels.iter().any(|c| c.coherence.is_some());
    let mut names = vec![
        "frf.json",
        "frf.csv",
        "resonances.json",
        "resonances.md",
        "bode.svg",
        "bode.png",
        "imag.svg",
        "imag.png",
    ];
    if has_coh {
        names.extend(["coherence.svg", "coherence.png"]);
    }
    let paths: Vec<PathBuf> = names.iter().map(|n| out_dir.join(n)).collect();
    check_writable(&paths, overwrite)?;
    std::fs::create_dir_all(out_dir)
        .with_context(|| format!("cannot create {}", out_dir.display()))?;
    write_frf_json(&paths[0], frf).with_context(|| format!("writing {}", paths[0].display()))?;
    write_frf_csv(&paths[1], frf).with_context(|| format!("writing {}", paths[1].display()))?;
    let table = resonance_table(frf);
    table
        .write_json(&paths[2])
        .with_context(|| format!("writing {}", paths[2].display()))?;
    let mut md = format!(
        "# {title}\n\nFRF: {} ({}), input {} [{}]\n\n",
        frf.estimator,
        frf.channels.first().map(|c| c.unit.as_str()).unwrap_or(""),
        frf.input_name.as_deref().unwrap_or("?"),
        frf.input_unit.as_deref().unwrap_or("?")
    );
    md.push_str(&table.to_markdown());
    std::fs::write(&paths[3], md).with_context(|| format!("writing {}", paths[3].display()))?;
    let unit = frf
        .channels
        .first()
        .map(|c| c.unit.clone())
        .unwrap_or_default();
    let series = series_from_set(frf, "");
    let o = plot_opts(title, &unit, None);
    for (i, p) in paths.iter().enumerate().skip(4) {
        let name = names[i];
        let r = if name.starts_with("bode") {
            plot_bode(p, &series, &o)
        } else if name.starts_with("imag") {
            plot_imag(p, &series, &o)
        } else {
            plot_coherence(p, &series, &o)
        };
        r.map_err(|e| anyhow!("plot {}: {e}", p.display()))?;
    }
    Ok(paths)
}

/// Short resonance summary: the magnitude peaks, one line each.
pub fn summary(table: &ResonanceTable) -> String {
    let mut s = String::new();
    for r in table
        .peaks
        .iter()
        .filter(|r| r.peak.kind == PeakKind::Magnitude)
    {
        let z = r
            .peak
            .zeta_half_power
            .map(|z| format!("ζ {:.2} %", 100.0 * z))
            .unwrap_or_default();
        writeln!(
            s,
            "  {:<24} {:>8.3} Hz  |H| {:.4e}  {}",
            r.channel, r.peak.frequency_hz, r.peak.magnitude, z
        )
        .unwrap();
    }
    if !table.modes.is_empty() {
        let fs: Vec<String> = table
            .modes
            .iter()
            .map(|m| {
                format!(
                    "{:.2} Hz ({:.2} %)",
                    m.frequency_hz,
                    100.0 * m.damping_ratio
                )
            })
            .collect();
        writeln!(s, "  fitted modes: {}", fs.join(", ")).unwrap();
    }
    s
}

/// One row of the time-domain vs linear comparison.
#[derive(Debug, Clone, serde::Serialize)]
pub struct CompareRow {
    pub channel: String,
    pub f_time_hz: f64,
    pub f_linear_hz: Option<f64>,
    pub df_hz: Option<f64>,
    pub mag_time: f64,
    pub mag_linear: Option<f64>,
    /// (|H|time − |H|linear)/|H|linear [%].
    pub dmag_percent: Option<f64>,
}

/// Overlay plots (compare_bode/compare_imag .svg/.png) and a difference table
/// (compare.md, compare.json) of a time-domain FRF against the linear FRF: per magnitude
/// peak of the time-domain channel, the nearest linear peak (within max(1 Hz, 10 %)).
pub fn compare(
    time: &FrfSet,
    linear: &FrfSet,
    out_dir: &Path,
    overwrite: bool,
) -> Result<(Vec<PathBuf>, Vec<CompareRow>)> {
    let names = [
        "compare_bode.svg",
        "compare_bode.png",
        "compare_imag.svg",
        "compare_imag.png",
        "compare.md",
        "compare.json",
    ];
    let paths: Vec<PathBuf> = names.iter().map(|n| out_dir.join(n)).collect();
    check_writable(&paths, overwrite)?;
    std::fs::create_dir_all(out_dir)?;
    let common: Vec<&str> = time
        .channels
        .iter()
        .map(|c| c.name.as_str())
        .filter(|n| linear.channel(n).is_some())
        .collect();
    if common.is_empty() {
        bail!("the time-domain and linear FRFs share no channel names");
    }
    let mut series = Vec::new();
    for n in &common {
        series.push(
            carvib_plot::Series::from_channel(time.channel(n).unwrap())
                .with_label(&format!("time {n}")),
        );
        series.push(
            carvib_plot::Series::from_channel(linear.channel(n).unwrap())
                .with_label(&format!("linear {n}")),
        );
    }
    let tf = &time.channels[0].frequency_hz;
    let range = Some((
        tf.first().copied().unwrap_or(0.0),
        tf.last().copied().unwrap_or(100.0),
    ));
    let o = plot_opts("time domain vs linear", &time.channels[0].unit, range);
    plot_bode(&paths[0], &series, &o).map_err(|e| anyhow!("{e}"))?;
    plot_bode(&paths[1], &series, &o).map_err(|e| anyhow!("{e}"))?;
    plot_imag(&paths[2], &series, &o).map_err(|e| anyhow!("{e}"))?;
    plot_imag(&paths[3], &series, &o).map_err(|e| anyhow!("{e}"))?;
    let mut rows = Vec::new();
    let popts = PeakOptions {
        band_hz: range,
        ..Default::default()
    };
    for n in &common {
        let (t, l) = (time.channel(n).unwrap(), linear.channel(n).unwrap());
        let lp: Vec<_> = find_peaks(&l.frequency_hz, &l.values(), &popts)
            .into_iter()
            .filter(|p| p.kind == PeakKind::Magnitude)
            .collect();
        for p in find_peaks(&t.frequency_hz, &t.values(), &popts)
            .into_iter()
            .filter(|p| p.kind == PeakKind::Magnitude)
        {
            let near = lp
                .iter()
                .filter(|q| {
                    (q.frequency_hz - p.frequency_hz).abs() <= (0.1 * p.frequency_hz).max(1.0)
                })
                .min_by(|a, b| {
                    (a.frequency_hz - p.frequency_hz)
                        .abs()
                        .partial_cmp(&(b.frequency_hz - p.frequency_hz).abs())
                        .unwrap()
                });
            rows.push(CompareRow {
                channel: n.to_string(),
                f_time_hz: p.frequency_hz,
                f_linear_hz: near.map(|q| q.frequency_hz),
                df_hz: near.map(|q| p.frequency_hz - q.frequency_hz),
                mag_time: p.magnitude,
                mag_linear: near.map(|q| q.magnitude),
                dmag_percent: near.map(|q| 100.0 * (p.magnitude - q.magnitude) / q.magnitude),
            });
        }
    }
    let mut md = String::from("# Time domain vs linear FRF\n\n| channel | f time [Hz] | f linear [Hz] | Δf [Hz] | abs(H) time | abs(H) linear | Δ abs(H) [%] |\n|---|---|---|---|---|---|---|\n");
    let o = |v: Option<f64>, p: usize| v.map(|x| format!("{x:.p$}")).unwrap_or_else(|| "–".into());
    for r in &rows {
        writeln!(
            md,
            "| {} | {:.3} | {} | {} | {:.4e} | {} | {} |",
            r.channel,
            r.f_time_hz,
            o(r.f_linear_hz, 3),
            o(r.df_hz, 3),
            r.mag_time,
            r.mag_linear
                .map(|x| format!("{x:.4e}"))
                .unwrap_or_else(|| "–".into()),
            o(r.dmag_percent, 1)
        )
        .unwrap();
    }
    std::fs::write(&paths[4], md)?;
    std::fs::write(&paths[5], serde_json::to_string_pretty(&rows)?)?;
    Ok((paths, rows))
}

/// Averages the spectra of two independent records, weighted by their segment counts.
fn merge_spectra(
    a: carvib_signal::CrossSpectra,
    b: carvib_signal::CrossSpectra,
) -> carvib_signal::CrossSpectra {
    let (na, nb) = (a.averages as f64, b.averages as f64);
    let w = |x: f64, y: f64| (na * x + nb * y) / (na + nb);
    let mut out = a.clone();
    out.gxx = a.gxx.iter().zip(&b.gxx).map(|(x, y)| w(*x, *y)).collect();
    for o in 0..out.gyy.len() {
        out.gyy[o] = a.gyy[o]
            .iter()
            .zip(&b.gyy[o])
            .map(|(x, y)| w(*x, *y))
            .collect();
        out.gxy[o] = a.gxy[o]
            .iter()
            .zip(&b.gxy[o])
            .map(|(x, y)| (x * na + y * nb) / (na + nb))
            .collect();
    }
    out.averages = a.averages + b.averages;
    out
}
