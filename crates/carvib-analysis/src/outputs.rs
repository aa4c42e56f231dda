//! Files written for any FRF set (JSON, CSV, resonance table, Bode / Im / coherence
//! plots), the time-domain vs linear comparison, and ride-comfort results.
use crate::analysis::{resonance_table, AnalysisSettings, ComfortRow, Method, Source};
use crate::error::json_err;
use crate::{Error, Result};
use carvib_plot::{plot_bode, plot_coherence, plot_imag, series_from_set, PlotOptions};
use carvib_signal::{
    find_peaks, write_frf_csv, write_frf_json, FrfSet, PeakKind, PeakOptions, Weighting,
    WeightingFilter,
};
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// Every name the analysis of a recording can write ([`write_frf_outputs`], the comfort
/// tables): `carvib frf` refuses a folder holding one (unless --overwrite) and, replacing,
/// removes those of them it did not write again.
pub const ANALYSIS_OUTPUTS: [&str; 15] = [
    "frf.json",
    "frf.csv",
    "resonances.json",
    "resonances.md",
    "bode.svg",
    "bode.png",
    "imag.svg",
    "imag.png",
    "coherence.svg",
    "coherence.png",
    "bla.svg",
    "bla.png",
    "comfort.md",
    "comfort.json",
    "psd.csv",
];

/// The groups of [`ANALYSIS_OUTPUTS`] that [`write_frf_outputs`] writes: always the FRF
/// tables and plots, the coherence plots with coherence, the BLA plots with variances.
const FRF_FILES: std::ops::Range<usize> = 0..8;
const COHERENCE_FILES: std::ops::Range<usize> = 8..10;
const BLA_FILES: std::ops::Range<usize> = 10..12;

/// Names `carvib frf --linear --compare` adds.
pub const COMPARE_OUTPUTS: [&str; 6] = [
    "compare_bode.svg",
    "compare_bode.png",
    "compare_imag.svg",
    "compare_imag.png",
    "compare.md",
    "compare.json",
];

/// Fails if any of `paths` exists and `overwrite` is false.
pub fn check_writable(paths: &[PathBuf], overwrite: bool) -> Result<()> {
    if !overwrite {
        if let Some(p) = paths.iter().find(|p| p.exists()) {
            return Err(Error::Exists { path: p.clone() });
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
        return Err(Error::NoLines);
    }
    let has_coh = frf.channels.iter().any(|c| c.coherence.is_some());
    let mut names = ANALYSIS_OUTPUTS[FRF_FILES].to_vec();
    let has_var = frf
        .channels
        .iter()
        .any(|c| c.total_variance.is_some() || c.noise_variance.is_some());
    let mut stale: Vec<&str> = Vec::new();
    for (wanted, group) in [(has_coh, COHERENCE_FILES), (has_var, BLA_FILES)] {
        if wanted {
            names.extend(&ANALYSIS_OUTPUTS[group]);
        } else {
            stale.extend(&ANALYSIS_OUTPUTS[group]);
        }
    }
    let paths: Vec<PathBuf> = names.iter().map(|n| out_dir.join(n)).collect();
    check_writable(&paths, overwrite)?;
    std::fs::create_dir_all(out_dir).map_err(crate::error::io(out_dir))?;
    for s in &stale {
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
        } else if name.starts_with("bla") {
            plot_bla(p, frf, title)
        } else {
            plot_coherence(p, &series, &o)
        };
        r.map_err(crate::error::plot(p))?;
    }
    Ok(paths)
}

/// |BLA| of the most responsive channel with its standard deviations: noise (from the
/// spread over periods) and total = noise + nonlinear distortion (over realisations).
fn plot_bla(path: &Path, frf: &FrfSet, title: &str) -> carvib_plot::Result<()> {
    use carvib_plot::Series;
    use carvib_signal::Complex64;
    let peak = |c: &carvib_signal::FrfChannel| c.magnitude().into_iter().fold(0.0, f64::max);
    let c = frf
        .channels
        .iter()
        .max_by(|a, b| peak(a).total_cmp(&peak(b)))
        .expect("channels");
    let sd = |v: &Option<Vec<f64>>| -> Vec<Complex64> {
        v.as_deref()
            .unwrap_or(&[])
            .iter()
            .map(|x| {
                Complex64::new(
                    if x.is_finite() {
                        x.max(0.0).sqrt()
                    } else {
                        0.0
                    },
                    0.0,
                )
            })
            .collect()
    };
    let f = c.frequency_hz.clone();
    let mut series = vec![Series::new(
        &format!("BLA {}", c.name),
        f.clone(),
        c.values(),
    )];
    if c.noise_variance.is_some() {
        series.push(Series::new("σ noise", f.clone(), sd(&c.noise_variance)));
    }
    if c.total_variance.is_some() {
        series.push(Series::new(
            "σ total (noise + nonlinear distortion)",
            f,
            sd(&c.total_variance),
        ));
    }
    let o = plot_opts(
        &format!("{title} — best linear approximation and its standard deviations"),
        &c.unit,
        None,
    );
    carvib_plot::plot_magnitude(path, &series, &o)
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
    let names = COMPARE_OUTPUTS;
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
        return Err(Error::NoSharedChannels);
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
        plot_bode(p, &series, &o).map_err(crate::error::plot(p))?;
    }
    for p in &paths[2..4] {
        plot_imag(p, &series, &o).map_err(crate::error::plot(p))?;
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
    let json = serde_json::to_string_pretty(&rows).map_err(json_err(&paths[5]))?;
    std::fs::write(&paths[5], json).map_err(crate::error::io(&paths[5]))?;
    Ok((paths, rows))
}

/// ISO 2631-1 weighted accelerations at every response channel: Wk for sensors measuring
/// mostly vertically, Wd for horizontal ones; the settling time of each record is skipped.
/// The samples are streamed (from the file, or from memory): each record is filtered from
/// its start (the filter settles with the car) and evaluated after the settling time,
/// sample by sample — the numbers of `weight_signal` and `comfort_metrics` on the
/// concatenated records, without holding them.
pub(crate) fn ride_comfort(src: Source, s: &AnalysisSettings) -> Result<Vec<ComfortRow>> {
    let (settle, records) = match &s.method {
        Method::Broadband {
            settle_s, records, ..
        }
        | Method::Response {
            settle_s, records, ..
        } => (*settle_s, records.clone()),
        Method::SteppedSine { .. } | Method::Multisine { .. } => return Ok(Vec::new()),
    };
    // Channels with at least 2 samples, in the order of the outputs (each once):
    // topic, samples, first and last time.
    let mut chans: Vec<(String, usize, f64, f64)> = Vec::new();
    let metadata;
    let mut stream = None;
    match src {
        Source::Memory(rec) => {
            metadata = rec.metadata.clone();
            for topic in &s.outputs {
                if let Some(c) = rec.channel(topic) {
                    if c.times.len() >= 2 && !chans.iter().any(|x| &x.0 == topic) {
                        chans.push((
                            topic.clone(),
                            c.times.len(),
                            c.times[0],
                            *c.times.last().unwrap(),
                        ));
                    }
                }
            }
        }
        Source::File(path) => {
            let all = carvib_record::stream_recording(path, Some(&[]))?;
            metadata = all.metadata().clone();
            let mut want: Vec<&str> = Vec::new();
            for topic in &s.outputs {
                if all.topics().contains(topic) && !want.contains(&topic.as_str()) {
                    want.push(topic);
                }
            }
            let st = carvib_record::stream_recording(path, Some(&want))?;
            for c in st.channels() {
                if let (true, Some(a), Some(b)) = (c.samples >= 2, c.first_time_s, c.last_time_s) {
                    chans.push((c.topic.clone(), c.samples, a, b));
                }
            }
            stream = Some(st);
        }
    }
    let axes = sensor_axes(&metadata);
    let mut accs = chans
        .iter()
        .map(|(topic, n, t0, t1)| {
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
            let fs = ((n - 1) as f64 / (t1 - t0) * 1e6).round() / 1e6;
            ComfortAcc::new(w, fs, *t0, &records, settle)
        })
        .collect::<Result<Vec<_>>>()?;
    match (src, stream) {
        (Source::Memory(rec), _) => {
            for ((topic, ..), acc) in chans.iter().zip(&mut accs) {
                let c = rec.channel(topic).expect("listed");
                for (&t, &v) in c.times.iter().zip(&c.values) {
                    acc.push(t, v);
                }
            }
        }
        (Source::File(_), Some(st)) => {
            // The stream's channels are `want`; those with fewer than 2 samples have no
            // accumulator.
            let index: Vec<Option<usize>> = st
                .channels()
                .iter()
                .map(|c| chans.iter().position(|x| x.0 == c.topic))
                .collect();
            for x in st {
                let x = x?;
                if let Some(i) = index[x.channel] {
                    accs[i].push(x.time_s, x.value);
                }
            }
        }
        (Source::File(_), None) => unreachable!("a file source opens a stream"),
    }
    chans
        .iter()
        .zip(accs)
        .map(|((topic, ..), acc)| {
            let vertical = acc.weighting == Weighting::Wk;
            let m = acc.finish()?;
            Ok(ComfortRow {
                channel: topic.rsplit('/').next().unwrap_or(topic).to_string(),
                weighting: if vertical { "Wk" } else { "Wd" }.into(),
                rms: m.rms,
                crest_factor: m.crest_factor,
                vdv: m.vdv,
            })
        })
        .collect()
}

/// Weighted comfort metrics of one channel, fed sample by sample in time order.
struct ComfortAcc {
    weighting: Weighting,
    fs: f64,
    t0: f64,
    /// Per record: filtered from t ≥ `from`, evaluated from t ≥ `eval`, up to (not) t ≥ `to`
    /// (t from the channel's first sample; thresholds as `index of the first t ≥ x − 1e-9`).
    records: Vec<(f64, f64, f64, WeightingFilter)>,
    /// Evaluated samples, Σa_w², Σa_w⁴, max |a_w|, the first non-finite one.
    n: usize,
    sum2: f64,
    sum4: f64,
    peak: f64,
    non_finite: Option<usize>,
}

impl ComfortAcc {
    fn new(w: Weighting, fs: f64, t0: f64, records: &[[f64; 2]], settle: f64) -> Result<Self> {
        Ok(ComfortAcc {
            weighting: w,
            fs,
            t0,
            records: records
                .iter()
                .map(|&[a, b]| {
                    Ok((
                        a - 1e-9,
                        (a + settle) - 1e-9,
                        b - 1e-9,
                        WeightingFilter::new(w, fs)?,
                    ))
                })
                .collect::<Result<_>>()?,
            n: 0,
            sum2: 0.0,
            sum4: 0.0,
            peak: 0.0,
            non_finite: None,
        })
    }

    fn push(&mut self, t: f64, v: f64) {
        let rel = t - self.t0;
        for (from, eval, to, f) in &mut self.records {
            if rel >= *from && rel < *to {
                let y = f.process_sample(v);
                if rel >= *eval {
                    if !y.is_finite() && self.non_finite.is_none() {
                        self.non_finite = Some(self.n);
                    }
                    self.n += 1;
                    self.sum2 += y * y;
                    self.sum4 += y.powi(4);
                    self.peak = self.peak.max(y.abs());
                }
            }
        }
    }

    /// `comfort_metrics` of the evaluated samples (same checks, same numbers).
    fn finish(self) -> Result<carvib_signal::ComfortResult> {
        if !(self.fs > 0.0 && self.fs.is_finite()) {
            return Err(Error::BadSampleRate { fs_hz: self.fs });
        }
        if self.n == 0 {
            return Err(carvib_signal::Error::TooShort("no samples to evaluate".into()).into());
        }
        if let Some(i) = self.non_finite {
            return Err(Error::NonFiniteSample { index: i });
        }
        let n = self.n as f64;
        let rms = (self.sum2 / n).sqrt();
        Ok(carvib_signal::ComfortResult {
            weighting: self.weighting,
            rms,
            peak: self.peak,
            crest_factor: if rms > 0.0 { self.peak / rms } else { 0.0 },
            vdv: (self.sum4 / self.fs).powf(0.25),
            duration_s: n / self.fs,
        })
    }
}

/// Per sensor name: whether its axis is mostly vertical (from the recording's sensor
/// metadata `axis=[x, y, z]`).
fn sensor_axes(metadata: &BTreeMap<String, BTreeMap<String, String>>) -> Vec<(String, bool)> {
    let Some(m) = metadata.get("carvib.sensors") else {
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
    let json = serde_json::to_string_pretty(rows).map_err(json_err(&paths[1]))?;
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

pub fn comfort_markdown(rows: &[ComfortRow]) -> String {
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
