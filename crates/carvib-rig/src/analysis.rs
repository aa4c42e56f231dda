//! FRFs of a recording, from the analysis settings the run wrote into it.
use crate::{Error, Result};
use carvib_model::{Estimator, FrictionMode, Window};
use carvib_record::Recording;
use carvib_signal::{
    fit_modes, stepped_sine_frf, welch_frf, FrfKind, FrfSet, ModalFitOptions, PeakOptions,
    ResonanceTable, SineStep, SteppedSineOptions, WelchOptions,
};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// Name of the MCAP metadata record with the analysis settings (key `settings`: JSON).
pub const ANALYSIS_METADATA: &str = "carvib.analysis";

/// How the recorded data become FRFs.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum Method {
    /// Welch-averaged cross spectra of random excitation.
    Broadband {
        resolution_hz: f64,
        averages: usize,
        overlap: f64,
        window: Window,
        estimator: Estimator,
        /// Discarded at the start of every record [s].
        settle_s: f64,
        /// Independent records `[start, end)` [s] (simulated in parallel); spectra are
        /// averaged over all segments of all records.
        records: Vec<[f64; 2]>,
    },
    /// Sine fits over each step's measure window.
    SteppedSine { steps: Vec<SineStep> },
}

/// Everything the offline analysis needs, written by the run, read back by `carvib frf`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct AnalysisSettings {
    pub method: Method,
    /// FRF reference channel (topic) and its unit.
    pub input: String,
    pub input_unit: String,
    /// Response channels (topics).
    pub outputs: Vec<String>,
    /// Band of the FRF and resonance table [Hz].
    pub band_hz: [f64; 2],
    /// Friction state of the matching linear model.
    pub friction: FrictionMode,
    /// ISO 2631-1 weighted accelerations are part of this test's results.
    #[serde(default)]
    pub ride_comfort: bool,
    /// Scenario file the run came from.
    pub scenario: String,
}

impl AnalysisSettings {
    pub fn from_recording(rec: &Recording) -> Result<AnalysisSettings> {
        let m = rec.metadata.get(ANALYSIS_METADATA).ok_or_else(|| {
            Error::Invalid(format!(
                "the recording has no `{ANALYSIS_METADATA}` metadata record (not written by `carvib run`?)"
            ))
        })?;
        let text = m.get("settings").ok_or_else(|| {
            Error::Invalid(format!(
                "metadata `{ANALYSIS_METADATA}` has no `settings` (a recording of an older carvib: run the scenario again)"
            ))
        })?;
        serde_json::from_str(text)
            .map_err(|e| Error::Invalid(format!("metadata `{ANALYSIS_METADATA}.settings`: {e}")))
    }
}

/// Command-line overrides of the recording's settings.
#[derive(Debug, Clone, Default)]
pub struct Overrides {
    pub resolution_hz: Option<f64>,
    pub window: Option<Window>,
    pub estimator: Option<Estimator>,
}

/// ISO 2631-1 frequency-weighted acceleration at one sensor.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ComfortRow {
    pub channel: String,
    /// "Wk" (vertical) or "Wd" (horizontal).
    pub weighting: String,
    /// Weighted RMS a_w [m/s²].
    pub rms: f64,
    pub crest_factor: f64,
    /// Vibration dose value [m/s^1.75].
    pub vdv: f64,
}

pub struct AnalysisOutput {
    pub frf: FrfSet,
    pub files: Vec<PathBuf>,
    pub resonances: ResonanceTable,
    /// Notes on the data quality (too few averages, unsteady steps).
    pub warnings: Vec<String>,
    pub comfort: Vec<ComfortRow>,
}

/// FRFs of a recording (its settings, with overrides) and the files in `out_dir`.
pub fn analyse_recording(
    rec: &Recording,
    out_dir: &Path,
    overwrite: bool,
    ov: &Overrides,
) -> Result<AnalysisOutput> {
    let settings = AnalysisSettings::from_recording(rec)?;
    let mut warnings = Vec::new();
    let frf = recording_frf(rec, &settings, ov, &mut warnings)?;
    let comfort = if settings.ride_comfort {
        crate::outputs::ride_comfort(rec, &settings)?
    } else {
        Vec::new()
    };
    let title = Path::new(&settings.scenario)
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "recording".into());
    let mut files = crate::outputs::write_frf_outputs(&frf, out_dir, &title, overwrite)?;
    if !comfort.is_empty() {
        files.extend(crate::outputs::write_comfort(
            &comfort, &frf, out_dir, overwrite,
        )?);
    }
    let resonances = resonance_table(&frf);
    Ok(AnalysisOutput {
        frf,
        files,
        resonances,
        warnings,
        comfort,
    })
}

fn channel<'a>(rec: &'a Recording, topic: &str, role: &str) -> Result<&'a carvib_record::Channel> {
    rec.channel(topic)
        .ok_or_else(|| Error::Invalid(format!("the recording has no channel `{topic}` ({role})")))
}

/// FRF unit for a response in m/s² against an input in `in_unit`.
fn frf_unit(in_unit: &str) -> String {
    match in_unit {
        "m/s^2" => "1".into(),
        u => format!("m/s^2/{u}"),
    }
}

/// The FRF set of a recording (no files written).
pub fn recording_frf(
    rec: &Recording,
    s: &AnalysisSettings,
    ov: &Overrides,
    warnings: &mut Vec<String>,
) -> Result<FrfSet> {
    if s.outputs.is_empty() {
        return Err(Error::Invalid(
            "the analysis settings list no outputs".into(),
        ));
    }
    let input = channel(rec, &s.input, "analysis input")?;
    let outs: Vec<&carvib_record::Channel> = s
        .outputs
        .iter()
        .map(|t| channel(rec, t, "analysis output"))
        .collect::<Result<_>>()?;
    if input.times.len() < 2 {
        return Err(Error::Invalid(format!(
            "channel `{}` has fewer than 2 samples",
            s.input
        )));
    }
    let n_all = outs
        .iter()
        .map(|c| c.values.len())
        .fold(input.values.len(), usize::min);
    let t0 = input.times[0];
    let fs = (input.times.len() - 1) as f64 / (input.times[input.times.len() - 1] - t0);
    let fs = (fs * 1e6).round() / 1e6;
    let names: Vec<String> = s
        .outputs
        .iter()
        .map(|t| t.rsplit('/').next().unwrap_or(t).to_string())
        .collect();
    let name_refs: Vec<&str> = names.iter().map(|s| s.as_str()).collect();
    let unit = frf_unit(&s.input_unit);
    let units = vec![unit.as_str(); names.len()];
    let in_name = s.input.rsplit('/').next().unwrap_or(&s.input);
    let index_at = |t: f64| {
        input
            .times
            .iter()
            .position(|&ti| ti - t0 >= t - 1e-9)
            .unwrap_or(n_all)
            .min(n_all)
    };
    let set = match &s.method {
        Method::Broadband {
            resolution_hz,
            averages,
            overlap,
            window,
            estimator,
            settle_s,
            records,
        } => {
            let res = ov.resolution_hz.unwrap_or(*resolution_hz);
            let opts = WelchOptions {
                resolution_hz: res,
                overlap: *overlap,
                window: ov.window.unwrap_or(*window),
                estimator: ov.estimator.unwrap_or(*estimator),
                ..Default::default()
            };
            let set = if records.len() <= 1 {
                let i0 = index_at(*settle_s - 1e-12 + 1e-9);
                let ys: Vec<&[f64]> = outs.iter().map(|c| &c.values[i0..n_all]).collect();
                welch_frf(&input.values[i0..n_all], &ys, fs, &opts)?
            } else {
                let mut total: Option<carvib_signal::CrossSpectra> = None;
                for &[a, b] in records {
                    let (i0, i1) = (index_at(a + settle_s), index_at(b));
                    let ys: Vec<&[f64]> = outs.iter().map(|c| &c.values[i0..i1]).collect();
                    let cs = carvib_signal::cross_spectra(&input.values[i0..i1], &ys, fs, &opts)?;
                    total = Some(match total {
                        None => cs,
                        Some(t) => merge_spectra(t, cs),
                    });
                }
                total.unwrap().to_frf_set(opts.estimator)
            };
            if set.averages < *averages {
                warnings.push(format!(
                    "only {} Welch averages (the scenario asks for ≥ {averages}); the recording is too short for {res} Hz",
                    set.averages
                ));
            }
            restrict_band(set, s.band_hz[0], s.band_hz[1])?
        }
        Method::SteppedSine { steps } => {
            let steps: Vec<SineStep> = steps
                .iter()
                .map(|st| SineStep {
                    start_s: st.measure_start_s - t0,
                    measure_start_s: st.measure_start_s - t0,
                    measure_end_s: st.measure_end_s - t0,
                    measure_cycles: ((st.measure_end_s - st.measure_start_s) * st.frequency_hz)
                        .round() as u32,
                    ..*st
                })
                .collect();
            let x = &input.values[..n_all];
            let ys: Vec<&[f64]> = outs.iter().map(|c| &c.values[..n_all]).collect();
            let opts = SteppedSineOptions::default();
            let r = stepped_sine_frf(x, &ys, fs, &steps, &opts)?;
            if let Some(w) = unsteady_steps(&r, &s.outputs, opts.steady_tolerance) {
                warnings.push(w);
            }
            r.frf
        }
    };
    Ok(set
        .with_labels(&name_refs, &units)
        .with_input(in_name, &s.input_unit))
}

/// Steadiness is judged on the channels that respond at that step: a point on a node line
/// has almost no response, and its relative drift is noise, so channels below 5 % of the
/// strongest response at that step are not judged.
fn unsteady_steps(
    r: &carvib_signal::SteppedSineResult,
    topics: &[String],
    tol: f64,
) -> Option<String> {
    let mut unsteady = 0;
    let mut worst: Option<(f64, f64, &str)> = None;
    for (k, q) in r.steps.iter().enumerate() {
        let mags: Vec<f64> = r
            .frf
            .channels
            .iter()
            .map(|c| c.re[k].hypot(c.im[k]))
            .collect();
        let top = mags.iter().cloned().fold(0.0, f64::max);
        let mut bad = q.input_drift > tol;
        for (ci, d) in q.drift.iter().enumerate() {
            if mags[ci] >= 0.05 * top && *d > tol {
                bad = true;
                if worst.is_none_or(|w| *d > w.1) {
                    worst = Some((q.frequency_hz, *d, &topics[ci]));
                }
            }
        }
        unsteady += bad as usize;
    }
    (unsteady > 0).then(|| {
        let w = worst
            .map(|(f, d, n)| format!("; worst {n} at {f:.1} Hz: {:.1} %", 100.0 * d))
            .unwrap_or_default();
        format!(
            "{unsteady} of {} steps not steady (amplitude drift > {:.0} % within the measure window on a responding channel){w}",
            r.steps.len(),
            100.0 * tol
        )
    })
}

/// Keeps only the lines with lo ≤ f ≤ hi; an empty band is an error, not empty arrays.
pub fn restrict_band(mut set: FrfSet, lo: f64, hi: f64) -> Result<FrfSet> {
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
    if !keep.iter().any(|&k| k) {
        return Err(Error::Invalid(format!(
            "no FRF line inside the analysis band {lo}..{hi} Hz (resolution {} Hz)",
            set.resolution_hz
        )));
    }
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
    Ok(set)
}

/// Peaks of |H| and Im H per channel and fitted modes (LSCF; accelerance model for a force
/// input, receptance-like otherwise). A failing fit leaves no modes.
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
