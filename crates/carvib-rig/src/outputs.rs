//! Files written for any FRF set (JSON, CSV, resonance table, Bode / Im / coherence
//! plots), the time-domain vs linear comparison, and ride-comfort results.
use crate::analysis::{resonance_table, AnalysisSettings, ComfortRow, Method};
use crate::{Error, Result};
use carvib_plot::{plot_bode, plot_coherence, plot_imag, series_from_set, PlotOptions};
use carvib_record::Recording;
use carvib_signal::{
    find_peaks, write_frf_csv, write_frf_json, FrfSet, PeakKind, PeakOptions, Weighting,
};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// Fails if any of `paths` exists and `overwrite` is false.
pub fn check_writable(paths: &[PathBuf], overwrite: bool) -> Result<()> {
    if !overwrite {
        if let Some(p) = paths.iter().find(|p| p.exists()) {
            return Err(Error::Invalid(format!(
                "{} exists; pass --overwrite to replace it",
                p.display()
            )));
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

fn plot_err(path: &Path) -> impl FnOnce(carvib_plot::PlotError) -> Error + '_ {
    move |e| Error::Plot {
        path: path.to_path_buf(),
        message: e.to_string(),
    }
}

/// Writes frf.json, frf.csv, resonances.json/.md and bode/imag(/coherence) .svg/.png
/// (channels overlaid) into `out_dir`; returns the paths. Files of an earlier run that
/// this one does not write (e.g. `coherence.*` of a broadband run replaced by a
/// stepped-sine run) are removed when overwriting, so the directory holds one run.
pub fn write_frf_outputs(
    frf: &FrfSet,
    out_dir: &Path,
    title: &str,
    overwrite: bool,
) -> Result<Vec<PathBuf>> {
    if frf.channels.is_empty() || frf.channels[0].frequency_hz.is_empty() {
        return Err(Error::Invalid(
            "the FRF has no lines: nothing to write".into(),
        ));
    }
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
    let stale: &[&str] = if has_coh {
        names.extend(["coherence.svg", "coherence.png"]);
        &[]
    } else {
        &["coherence.svg", "coherence.png"]
    };
    let paths: Vec<PathBuf> = names.iter().map(|n| out_dir.join(n)).collect();
    check_writable(&paths, overwrite)?;
    std::fs::create_dir_all(out_dir).map_err(crate::error::io(out_dir))?;
    for s in stale {
        let p = out_dir.join(s);
        if p.exists() {
            std::fs::remove_file(&p).map_err(crate::error::io(&p))?;
        }
    }
    write_frf_json(&paths[0], frf)?;
    write_frf_csv(&paths[1], frf)?;
    let table = resonance_table(frf);
    table.write_json(&paths[2])?;
    let mut md = format!(
        "# {title}\n\nFRF: {} ({}), input {} [{}]\n\n",
        frf.estimator,
        frf.channels.first().map(|c| c.unit.as_str()).unwrap_or(""),
        frf.input_name.as_deref().unwrap_or("?"),
        frf.input_unit.as_deref().unwrap_or("?")
    );
    md.push_str(&table.to_markdown());
    std::fs::write(&paths[3], md).map_err(crate::error::io(&paths[3]))?;
    let unit = frf.channels[0].unit.clone();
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
        r.map_err(plot_err(p))?;
    }
    Ok(paths)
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
pub fn compare_with_linear(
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
    std::fs::create_dir_all(out_dir).map_err(crate::error::io(out_dir))?;
    let common: Vec<&str> = time
        .channels
        .iter()
        .map(|c| c.name.as_str())
        .filter(|n| linear.channel(n).is_some())
        .collect();
    if common.is_empty() {
        return Err(Error::Invalid(
            "the time-domain and linear FRFs share no channel names".into(),
        ));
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
    for p in &paths[..2] {
        plot_bode(p, &series, &o).map_err(plot_err(p))?;
    }
    for p in &paths[2..4] {
        plot_imag(p, &series, &o).map_err(plot_err(p))?;
    }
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
                        .total_cmp(&(b.frequency_hz - p.frequency_hz).abs())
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
    std::fs::write(&paths[4], md).map_err(crate::error::io(&paths[4]))?;
    let json = serde_json::to_string_pretty(&rows).map_err(|e| Error::Invalid(e.to_string()))?;
    std::fs::write(&paths[5], json).map_err(crate::error::io(&paths[5]))?;
    Ok((paths, rows))
}

/// ISO 2631-1 weighted accelerations at every response channel: Wk for sensors measuring
/// mostly vertically, Wd for horizontal ones; the settling time of each record is skipped.
pub(crate) fn ride_comfort(rec: &Recording, s: &AnalysisSettings) -> Result<Vec<ComfortRow>> {
    let (settle, records) = match &s.method {
        Method::Broadband {
            settle_s, records, ..
        } => (*settle_s, records.clone()),
        Method::SteppedSine { .. } => return Ok(Vec::new()),
    };
    let axes = sensor_axes(rec);
    let mut rows = Vec::new();
    for topic in &s.outputs {
        let Some(c) = rec.channel(topic) else {
            continue;
        };
        if c.times.len() < 2 {
            continue;
        }
        let name = topic.rsplit('/').next().unwrap_or(topic);
        let vertical = axes
            .iter()
            .find(|(n, _)| n == name)
            .map(|(_, z)| *z)
            .unwrap_or(true);
        let w = if vertical {
            Weighting::Wk
        } else {
            Weighting::Wd
        };
        let t0 = c.times[0];
        let fs =
            ((c.times.len() - 1) as f64 / (c.times[c.times.len() - 1] - t0) * 1e6).round() / 1e6;
        // Filter each record from its start (the filter settles with the car), then
        // evaluate after the settling time.
        let mut aw = Vec::new();
        for [a, b] in &records {
            let i = |t: f64| {
                c.times
                    .iter()
                    .position(|&ti| ti - t0 >= t - 1e-9)
                    .unwrap_or(c.times.len())
            };
            let (i0, i1, is) = (i(*a), i(*b), i(a + settle));
            let y = carvib_signal::weight_signal(&c.values[i0..i1], fs, w)?;
            aw.extend_from_slice(&y[(is - i0).min(y.len())..]);
        }
        let m = carvib_signal::comfort_metrics(&aw, fs, w)?;
        rows.push(ComfortRow {
            channel: name.to_string(),
            weighting: if vertical { "Wk" } else { "Wd" }.into(),
            rms: m.rms,
            crest_factor: m.crest_factor,
            vdv: m.vdv,
        });
    }
    Ok(rows)
}

/// Per sensor name: whether its axis is mostly vertical (from the recording's sensor
/// metadata `axis=[x, y, z]`).
fn sensor_axes(rec: &Recording) -> Vec<(String, bool)> {
    let Some(m) = rec.metadata.get("carvib.sensors") else {
        return Vec::new();
    };
    m.iter()
        .filter_map(|(name, desc)| {
            let a = desc.split("axis=[").nth(1)?.split(']').next()?;
            let v: Vec<f64> = a.split(',').filter_map(|x| x.trim().parse().ok()).collect();
            (v.len() == 3).then(|| (name.clone(), v[2].abs() >= v[0].abs().max(v[1].abs())))
        })
        .collect()
}

/// comfort.md / comfort.json, and the acceleration PSDs (psd.csv) of a ride test.
pub(crate) fn write_comfort(
    rows: &[ComfortRow],
    frf: &FrfSet,
    out_dir: &Path,
    overwrite: bool,
) -> Result<Vec<PathBuf>> {
    let paths: Vec<PathBuf> = ["comfort.md", "comfort.json", "psd.csv"]
        .iter()
        .map(|n| out_dir.join(n))
        .collect();
    check_writable(&paths, overwrite)?;
    std::fs::write(&paths[0], comfort_markdown(rows)).map_err(crate::error::io(&paths[0]))?;
    let json = serde_json::to_string_pretty(rows).map_err(|e| Error::Invalid(e.to_string()))?;
    std::fs::write(&paths[1], json).map_err(crate::error::io(&paths[1]))?;
    let mut csv = String::from("frequency_hz");
    for c in &frf.channels {
        write!(csv, ",{}_psd_m2s4_per_hz", c.name).unwrap();
    }
    csv.push('\n');
    for (i, f) in frf.channels[0].frequency_hz.iter().enumerate() {
        write!(csv, "{f}").unwrap();
        for c in &frf.channels {
            let g = c
                .gyy
                .as_ref()
                .and_then(|g| g.get(i))
                .copied()
                .unwrap_or(f64::NAN);
            write!(csv, ",{g:e}").unwrap();
        }
        csv.push('\n');
    }
    std::fs::write(&paths[2], csv).map_err(crate::error::io(&paths[2]))?;
    Ok(paths)
}

pub(crate) fn comfort_markdown(rows: &[ComfortRow]) -> String {
    let mut s = String::from(
        "| sensor | weighting | a_w RMS [m/s²] | crest factor | VDV [m/s^1.75] |\n|---|---|---|---|---|\n",
    );
    for r in rows {
        writeln!(
            s,
            "| {} | {} | {:.4} | {:.2} | {:.4} |",
            r.channel, r.weighting, r.rms, r.crest_factor, r.vdv
        )
        .unwrap();
    }
    s
}
