//! FRFs of a recording, from the analysis settings the run wrote into it.
//!
//! The broadband analysis and the ride-comfort values stream the samples (from a file
//! with [`carvib_record::ScalarStream`], or from a [`Recording`] in memory — the same
//! code and numbers either way), so their memory does not grow with the recording; the
//! stepped-sine analysis holds one step's measure window at a time.
use crate::{Error, Result};
use carvib_model::{Estimator, FrictionMode, Window};
use carvib_record::Recording;
use carvib_signal::spectral::WelchAccumulator;
use carvib_signal::stepped::{sine_fit_part, sine_window};
use carvib_signal::{
    fit_modes, Complex64, FrfKind, FrfSet, ModalFitOptions, PeakOptions, ResonanceTable, SineStep,
    StepQuality, SteppedSineOptions, SteppedSineResult, WelchOptions,
};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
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
    SteppedSine {
        steps: Vec<SineStep>,
        /// Per step, what an adaptive schedule used (empty for the fixed schedule).
        #[serde(default, skip_serializing_if = "Vec::is_empty")]
        adaptive: Vec<AdaptiveStep>,
    },
    /// Responses only, no FRF: a drive over a level road or an obstacle has no input to
    /// refer FRFs to. Welch PSDs of the responses (`psd.csv`) and the ISO 2631-1 ride
    /// comfort over the records (each from its start plus `settle_s`).
    Response {
        resolution_hz: f64,
        overlap: f64,
        window: Window,
        settle_s: f64,
        records: Vec<[f64; 2]>,
    },
    /// Periodic multisine, robust BLA (carvib_signal::multisine::robust_bla): each record
    /// is one realisation from rest; its transient periods are found by the measured
    /// criterion (`first_steady_period` on the responses) and all whole periods from the
    /// first steady one on are used (at least `periods`).
    Multisine {
        /// Period 1/resolution [s].
        period_s: f64,
        /// Excited band [Hz].
        band_hz: [f64; 2],
        periods: usize,
        transient_tolerance: f64,
        /// Realisations `[start, end)` [s] in the recording.
        records: Vec<[f64; 2]>,
        /// Crest factor of each realisation's excitation.
        crest_factors: Vec<f64>,
    },
}

impl Method {
    /// Welch analysis of `records` [s] at `resolution_hz` with the scenario's averages,
    /// overlap, window, estimator and settling time.
    pub fn broadband(
        sc: &carvib_model::Scenario,
        resolution_hz: f64,
        records: Vec<[f64; 2]>,
    ) -> Method {
        let a = &sc.analysis;
        Method::Broadband {
            resolution_hz,
            averages: a.averages,
            overlap: a.overlap,
            window: a.window,
            estimator: a.estimator,
            settle_s: sc.settle_s,
            records,
        }
    }
}

/// What one step of an adaptive stepped sine used.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct AdaptiveStep {
    /// Settling time (from the step's start to its measure window) [s].
    pub settle_s: f64,
    /// Measure window [s] (whole periods).
    pub measure_s: f64,
    /// Settling blocks fitted.
    pub blocks: usize,
    /// The amplitudes changed by less than the tolerance (else the maximum settling time
    /// ended the settling).
    pub converged: bool,
    /// Last relative change between consecutive blocks (largest over responding sensors).
    pub change: f64,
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
        Self::from_metadata(&rec.metadata)
    }

    /// From a recording's metadata records (e.g. [`carvib_record::ScalarStream::metadata`]).
    pub fn from_metadata(
        metadata: &BTreeMap<String, BTreeMap<String, String>>,
    ) -> Result<AnalysisSettings> {
        let m = metadata
            .get(ANALYSIS_METADATA)
            .ok_or_else(|| Error::NoAnalysisMetadata)?;
        let text = m.get("settings").ok_or_else(|| Error::NoAnalysisSettings)?;
        serde_json::from_str(text).map_err(|cause| Error::BadAnalysisSettings { cause })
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
    analyse(Source::Memory(rec), out_dir, overwrite, ov)
}

/// [`analyse_recording`] of the recording at `path`, read as it is analysed: the broadband
/// FRFs and ride-comfort values stream the samples (constant memory), the stepped-sine
/// analysis reads only its channels. The same numbers as [`analyse_recording`].
pub fn analyse_recording_file(
    path: &Path,
    out_dir: &Path,
    overwrite: bool,
    ov: &Overrides,
) -> Result<AnalysisOutput> {
    analyse(Source::File(path), out_dir, overwrite, ov)
}

/// Where the samples come from.
#[derive(Clone, Copy)]
pub(crate) enum Source<'a> {
    Memory(&'a Recording),
    File(&'a Path),
}

impl Source<'_> {
    fn settings(self) -> Result<AnalysisSettings> {
        match self {
            Source::Memory(rec) => AnalysisSettings::from_recording(rec),
            Source::File(path) => AnalysisSettings::from_metadata(
                carvib_record::stream_recording(path, Some(&[]))?.metadata(),
            ),
        }
    }
}

fn analyse(src: Source, out_dir: &Path, overwrite: bool, ov: &Overrides) -> Result<AnalysisOutput> {
    let settings = src.settings()?;
    let mut warnings = Vec::new();
    if let Some(spectra) = response_settings(&settings) {
        // The response PSDs through the broadband path (the first response as its
        // reference, whose FRFs are not kept), then ride comfort.
        let psd = frf_of(src, &spectra, ov, &mut warnings)?;
        let comfort = crate::outputs::ride_comfort(src, &settings)?;
        std::fs::create_dir_all(out_dir).map_err(crate::error::io(out_dir))?;
        let files = crate::outputs::write_comfort(&comfort, &psd, out_dir, overwrite)?;
        let frf = FrfSet {
            channels: Vec::new(),
            ..psd
        };
        let resonances = resonance_table(&frf);
        return Ok(AnalysisOutput {
            frf,
            files,
            resonances,
            warnings,
            comfort,
        });
    }
    let frf = frf_of(src, &settings, ov, &mut warnings)?;
    let comfort = if settings.ride_comfort {
        crate::outputs::ride_comfort(src, &settings)?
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

/// The broadband settings that give a response-only analysis its PSDs.
fn response_settings(s: &AnalysisSettings) -> Option<AnalysisSettings> {
    let Method::Response {
        resolution_hz,
        overlap,
        window,
        settle_s,
        records,
    } = &s.method
    else {
        return None;
    };
    Some(AnalysisSettings {
        method: Method::Broadband {
            resolution_hz: *resolution_hz,
            averages: 1,
            overlap: *overlap,
            window: *window,
            estimator: Estimator::H1,
            settle_s: *settle_s,
            records: records.clone(),
        },
        input: s.outputs.first()?.clone(),
        input_unit: "m/s^2".into(),
        ..s.clone()
    })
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
    frf_of(Source::Memory(rec), s, ov, warnings)
}

/// [`recording_frf`] of the recording at `path`: a broadband analysis streams the samples
/// (constant memory), a stepped-sine one reads its channels whole.
pub fn recording_frf_file(
    path: &Path,
    s: &AnalysisSettings,
    ov: &Overrides,
    warnings: &mut Vec<String>,
) -> Result<FrfSet> {
    frf_of(Source::File(path), s, ov, warnings)
}

/// The channels of the FRF: each topic once (input first), with what is known of them
/// before their samples are read.
struct FrfChannels {
    topics: Vec<String>,
    /// Index in `topics` of the input and of each output.
    input: usize,
    outputs: Vec<usize>,
    /// Per topic: samples, first and last time [s].
    samples: Vec<usize>,
    first: Vec<Option<f64>>,
    last: Vec<Option<f64>>,
}

impl FrfChannels {
    fn new(src: Source, s: &AnalysisSettings) -> Result<FrfChannels> {
        let available: Vec<String> = match src {
            Source::Memory(rec) => rec.channels.iter().map(|c| c.topic.clone()).collect(),
            Source::File(p) => carvib_record::stream_recording(p, Some(&[]))?
                .topics()
                .to_vec(),
        };
        let check = |t: &str, role: &str| {
            if available.iter().any(|a| a == t) {
                Ok(())
            } else {
                Err(Error::MissingChannel {
                    channel: t.to_string(),
                    role: role.to_string(),
                })
            }
        };
        check(&s.input, "analysis input")?;
        let mut topics = vec![s.input.clone()];
        let mut outputs = Vec::with_capacity(s.outputs.len());
        for t in &s.outputs {
            check(t, "analysis output")?;
            outputs.push(match topics.iter().position(|u| u == t) {
                Some(i) => i,
                None => {
                    topics.push(t.clone());
                    topics.len() - 1
                }
            });
        }
        let (samples, first, last) = match src {
            Source::Memory(rec) => {
                let cs: Vec<&carvib_record::Channel> = topics
                    .iter()
                    .map(|t| rec.channel(t).expect("checked"))
                    .collect();
                (
                    cs.iter().map(|c| c.values.len()).collect(),
                    cs.iter().map(|c| c.times.first().copied()).collect(),
                    cs.iter().map(|c| c.times.last().copied()).collect(),
                )
            }
            Source::File(p) => {
                let refs: Vec<&str> = topics.iter().map(|t| t.as_str()).collect();
                let st = carvib_record::stream_recording(p, Some(&refs))?;
                let cs = st.channels();
                (
                    cs.iter().map(|c| c.samples).collect(),
                    cs.iter().map(|c| c.first_time_s).collect(),
                    cs.iter().map(|c| c.last_time_s).collect(),
                )
            }
        };
        Ok(FrfChannels {
            topics,
            input: 0,
            outputs,
            samples,
            first,
            last,
        })
    }

    /// Rows of samples: the i-th sample of every topic, up to the shortest; a non-finite
    /// or overflowing sample, or a gap in the input's times, is refused naming the
    /// channel and the time (the analysis assumes continuous, finite data).
    fn rows<'a>(&self, src: Source<'a>) -> Result<Rows<'a>> {
        let inner = match src {
            Source::Memory(rec) => RowSource::Memory {
                channels: self
                    .topics
                    .iter()
                    .map(|t| rec.channel(t).expect("checked"))
                    .collect(),
                next: 0,
                n: self.samples.iter().copied().min().unwrap_or(0),
            },
            Source::File(p) => {
                let refs: Vec<&str> = self.topics.iter().map(|t| t.as_str()).collect();
                RowSource::File(Box::new(
                    carvib_record::stream_recording(p, Some(&refs))?.rows(),
                ))
            }
        };
        let n = self.samples[self.input];
        let step = match (self.first[self.input], self.last[self.input]) {
            (Some(a), Some(b)) if n >= 2 => (b - a) / (n - 1) as f64,
            _ => f64::INFINITY,
        };
        Ok(Rows {
            inner,
            topics: self.topics.clone(),
            max_step: 1.5 * step + 1e-9,
            prev: None,
        })
    }
}

/// The largest |sample| the analysis takes: its squares and products stay finite.
pub const MAX_SAMPLE: f64 = 1e100;

/// Samples of the FRF channels row by row (see [`FrfChannels::rows`]).
struct Rows<'a> {
    inner: RowSource<'a>,
    topics: Vec<String>,
    /// The longest step between two input samples that is not a gap [s].
    max_step: f64,
    prev: Option<f64>,
}

enum RowSource<'a> {
    Memory {
        channels: Vec<&'a carvib_record::Channel>,
        next: usize,
        n: usize,
    },
    File(Box<carvib_record::ScalarRows>),
}

impl Rows<'_> {
    fn next_row(&mut self, t: &mut [f64], v: &mut [f64]) -> Result<bool> {
        let more = match &mut self.inner {
            RowSource::Memory { channels, next, n } => {
                if *next >= *n {
                    return Ok(false);
                }
                for (i, c) in channels.iter().enumerate() {
                    t[i] = c.times[*next];
                    v[i] = c.values[*next];
                }
                *next += 1;
                true
            }
            RowSource::File(r) => r.next_row(t, v)?,
        };
        if !more {
            return Ok(false);
        }
        if let Some(i) = v.iter().position(|x| !(x.abs() <= MAX_SAMPLE)) {
            return Err(Error::DamagedSample {
                channel: self.topics[i].clone(),
                value: v[i],
                time_s: t[i],
            });
        }
        // Every channel's i-th sample is at the input's time: a hole in one channel only
        // (the others whole) would pair its samples out of step from there on.
        let half = 0.5 * (self.max_step - 1e-9) / 1.5;
        if let Some(i) = (1..t.len()).find(|&i| !((t[i] - t[0]).abs() <= half)) {
            return Err(Error::OutOfStep {
                channel: self.topics[i].clone(),
                first: self.topics[0].clone(),
                time_s: t[i],
                first_time_s: t[0],
            });
        }
        if let Some(p) = self.prev {
            if t[0] - p > self.max_step {
                return Err(Error::Gap {
                    channel: self.topics[0].clone(),
                    from_s: p,
                    to_s: t[0],
                    period_s: (self.max_step - 1e-9) / 1.5,
                });
            }
        }
        self.prev = Some(t[0]);
        Ok(true)
    }
}

/// One record of a broadband analysis: the rows whose input time t (from the first input
/// sample) has `t ≥ from` and not `t ≥ to`. The times never decrease, so this is the
/// index range `[index_at(a), index_at(b))` of the whole-signal analysis it replaces,
/// where index_at(a) is the first index with t ≥ a − 1e-9.
struct RecordAcc {
    from: f64,
    to: Option<f64>,
    acc: WelchAccumulator,
}

fn frf_of(
    src: Source,
    s: &AnalysisSettings,
    ov: &Overrides,
    warnings: &mut Vec<String>,
) -> Result<FrfSet> {
    if s.outputs.is_empty() {
        return Err(Error::NoOutputs);
    }
    let ch = FrfChannels::new(src, s)?;
    let n_in = ch.samples[ch.input];
    if n_in < 2 {
        return Err(Error::TooFewSamples {
            channel: s.input.clone(),
        });
    }
    let t0 = ch.first[ch.input].expect("samples");
    let t_last = ch.last[ch.input].expect("samples");
    let fs = (n_in - 1) as f64 / (t_last - t0);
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
            // The segment must fit in the longest record: checked before the window and
            // spectra (one segment long) are allocated.
            let longest = if records.len() <= 1 {
                t_last - t0 - settle_s
            } else {
                records
                    .iter()
                    .map(|&[a, b]| b - a - settle_s)
                    .fold(f64::NEG_INFINITY, f64::max)
            };
            let seg_s = 1.0 / res;
            if !(seg_s <= longest + 1.5 / fs) {
                return Err(Error::ResolutionTooFine {
                    asked: if ov.resolution_hz.is_some() {
                        "--resolution"
                    } else {
                        "the recording's resolution"
                    },
                    resolution_hz: res,
                    recorded_s: longest.max(0.0),
                    settle_s: *settle_s,
                    finest_hz: 1.0 / longest.max(1.0 / fs),
                });
            }
            let spectra = welch_spectra(src, &ch, t0, fs, *settle_s, records, &opts)?;
            let set = spectra.to_frf_set(opts.estimator);
            if set.averages < *averages {
                warnings.push(format!(
                    "only {} Welch averages (the scenario asks for ≥ {averages}); the recording is too short for {res} Hz",
                    set.averages
                ));
            }
            restrict_band(set, s.band_hz[0], s.band_hz[1])?
        }
        Method::Response { .. } => return Err(Error::ResponseOnly),
        Method::Multisine {
            period_s,
            band_hz,
            periods,
            transient_tolerance,
            records,
            ..
        } => {
            let set = multisine_frf(
                src,
                &ch,
                t0,
                fs,
                *period_s,
                *band_hz,
                *periods,
                *transient_tolerance,
                records,
                warnings,
            )?;
            restrict_band(set, s.band_hz[0], s.band_hz[1])?
        }
        Method::SteppedSine { steps, .. } => {
            let n_all = ch.samples.iter().copied().min().unwrap_or(0);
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
            let opts = SteppedSineOptions::default();
            let mut rows = ch.rows(src)?;
            let r = stepped_sine_rows(&mut rows, &ch, n_all, fs, &steps, &opts)?;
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

/// Welch cross-spectra of the recording's input and outputs: one record from the settling
/// time to the end, or several (independent blocks) each from its start plus the settling
/// time to its end, averaged weighted by their segments.
fn welch_spectra(
    src: Source,
    ch: &FrfChannels,
    t0: f64,
    fs: f64,
    settle_s: f64,
    records: &[[f64; 2]],
    opts: &WelchOptions,
) -> Result<carvib_signal::CrossSpectra> {
    let n_out = ch.outputs.len();
    // One record: from the settling time to the end; several (independent
    // blocks): each from its start plus the settling time to its end.
    let mut recs: Vec<RecordAcc> = if records.len() <= 1 {
        vec![RecordAcc {
            from: (settle_s - 1e-12 + 1e-9) - 1e-9,
            to: None,
            acc: WelchAccumulator::new(n_out, fs, opts)?,
        }]
    } else {
        records
            .iter()
            .map(|&[a, b]| {
                Ok(RecordAcc {
                    from: (a + settle_s) - 1e-9,
                    to: Some(b - 1e-9),
                    acc: WelchAccumulator::new(n_out, fs, opts)?,
                })
            })
            .collect::<Result<_>>()?
    };
    let mut rows = ch.rows(src)?;
    let (mut t, mut v) = (vec![0.0; ch.topics.len()], vec![0.0; ch.topics.len()]);
    let mut ys = vec![0.0; n_out];
    while rows.next_row(&mut t, &mut v)? {
        let rel = t[ch.input] - t0;
        for (y, &k) in ys.iter_mut().zip(&ch.outputs) {
            *y = v[k];
        }
        for r in &mut recs {
            if rel >= r.from && !r.to.is_some_and(|to| rel >= to) {
                r.acc.push(v[ch.input], &ys)?;
            }
        }
    }
    // Spectra of independent records: averaged, weighted by their segments.
    let mut total: Option<carvib_signal::CrossSpectra> = None;
    for r in recs {
        let cs = r.acc.finish()?;
        total = Some(match total {
            None => cs,
            Some(t) => merge_spectra(t, cs),
        });
    }
    Ok(total.expect("one record"))
}

/// The robust BLA of a multisine recording (channels read whole: one realisation is a few
/// periods).
#[allow(clippy::too_many_arguments)]
fn multisine_frf(
    src: Source,
    ch: &FrfChannels,
    t0: f64,
    fs: f64,
    period_s: f64,
    band: [f64; 2],
    periods: usize,
    tol: f64,
    records: &[[f64; 2]],
    warnings: &mut Vec<String>,
) -> Result<FrfSet> {
    use carvib_signal::multisine as ms;
    let n = ms::period_samples(fs, 1.0 / period_s)?;
    let mut rows = ch.rows(src)?;
    let nt = ch.topics.len();
    let (mut t, mut v) = (vec![0.0; nt], vec![0.0; nt]);
    // Per record: the samples of every topic.
    let mut data: Vec<Vec<Vec<f64>>> = vec![vec![Vec::new(); nt]; records.len()];
    while rows.next_row(&mut t, &mut v)? {
        let rel = t[ch.input] - t0;
        if let Some(r) = records
            .iter()
            .position(|&[a, b]| rel >= a - 1e-9 && rel < b - 1e-9)
        {
            for (d, &x) in data[r].iter_mut().zip(&v) {
                d.push(x);
            }
        }
    }
    let mut used: Vec<(usize, usize)> = Vec::new();
    for (r, d) in data.iter().enumerate() {
        let avail = d[ch.input].len() / n;
        let outs: Vec<&[f64]> = ch.outputs.iter().map(|&o| d[o].as_slice()).collect();
        let steady = ms::first_steady_period(&outs, n, tol);
        let p0 = match steady {
            Some(p) if p + periods <= avail => p,
            _ => {
                if avail < periods.max(1) {
                    return Err(Error::TooFewPeriods {
                        realisation: r,
                        recorded: avail,
                        needed: periods,
                    });
                }
                warnings.push(format!(
                    "multisine realisation {r}: no steady period within the {avail} recorded (period-to-period difference ≥ {tol}); the last {} used", periods.max(2).min(avail)
                ));
                avail - periods.max(2).min(avail)
            }
        };
        // Every whole steady period recorded (at least `periods`; a realisation stopped
        // by its driver has max(periods, 2)).
        used.push((p0, avail));
    }
    let inputs: Vec<&[f64]> = data
        .iter()
        .zip(&used)
        .map(|(d, &(a, b))| &d[ch.input][a * n..b * n])
        .collect();
    let outputs: Vec<Vec<&[f64]>> = data
        .iter()
        .zip(&used)
        .map(|(d, &(a, b))| ch.outputs.iter().map(|&o| &d[o][a * n..b * n]).collect())
        .collect();
    let o = ms::MultisineOptions {
        f_lo_hz: band[0],
        f_hi_hz: band[1],
        resolution_hz: 1.0 / period_s,
        rms: 1.0,
        phases: ms::Phases::Random,
        realisations: records.len(),
        periods,
        seed: 0,
    };
    let lines = ms::excited_lines(&o, fs, n);
    let bla = ms::robust_bla(&inputs, &outputs, n, &lines)?;
    let names: Vec<String> = (0..ch.outputs.len()).map(|i| format!("ch{i}")).collect();
    let refs: Vec<&str> = names.iter().map(|s| s.as_str()).collect();
    let mut set = ms::bla_frf_set(&bla, &refs, "", &lines, fs, n, records.len());
    if records.len() < 2 {
        // One realisation (e.g. Schroeder phases): no spread over realisations.
        set.channels
            .iter_mut()
            .for_each(|c| c.total_variance = None);
    }
    for c in &mut set.channels {
        // One steady period in a realisation: no spread over periods (NaN is not JSON).
        if c.noise_variance
            .as_ref()
            .is_some_and(|v| v.iter().any(|x| x.is_nan()))
        {
            c.noise_variance = None;
        }
    }
    Ok(set)
}

/// A fitted step: H of every output and the step's quality.
type StepFit = (Vec<Complex64>, StepQuality);

/// One step's measure window being collected: samples of every topic from index `first`.
struct StepWindow {
    step: usize,
    first: usize,
    end: usize,
    samples: Vec<Vec<f64>>,
}

/// `carvib_signal::stepped_sine_frf` on rows read once: each step's measure window is
/// collected (only it, so the memory is one window, not the recording) and fitted when
/// complete, with the fits of `stepped_sine_frf` (`carvib_signal::stepped::sine_fit_part`); the result,
/// and the first error in step order, are those of the whole-signal function.
fn stepped_sine_rows(
    rows: &mut Rows,
    ch: &FrfChannels,
    n: usize,
    fs: f64,
    steps: &[SineStep],
    opts: &SteppedSineOptions,
) -> Result<SteppedSineResult> {
    if steps.is_empty() {
        return Err(Error::NoSteps);
    }
    let windows: Vec<(usize, usize)> = steps
        .iter()
        .map(|s| sine_window(fs, n, s.measure_start_s, s.measure_end_s))
        .collect();
    let mut order: Vec<usize> = (0..steps.len()).collect();
    order.sort_by_key(|&k| windows[k].0);
    let mut done: Vec<Option<Result<StepFit>>> = (0..steps.len()).map(|_| None).collect();
    let fit_step = |w: &StepWindow| -> Result<StepFit> {
        let s = &steps[w.step];
        let outputs: Vec<&[f64]> = ch
            .outputs
            .iter()
            .map(|&o| w.samples[o].as_slice())
            .collect();
        Ok(carvib_signal::stepped::fit_step(
            s,
            w.samples[ch.input].as_slice(),
            &outputs,
            |y: &&[f64], a, b| sine_fit_part(y, w.first, n, fs, s.frequency_hz, a, b),
            opts.steady_tolerance,
        )?)
    };
    let nt = ch.topics.len();
    let (mut t, mut v) = (vec![0.0; nt], vec![0.0; nt]);
    let mut active: Vec<StepWindow> = Vec::new();
    let mut next = 0;
    let mut i = 0;
    loop {
        // Windows starting here (or before: empty ones) open; complete ones are fitted.
        while next < order.len() && windows[order[next]].0 <= i {
            let k = order[next];
            active.push(StepWindow {
                step: k,
                first: windows[k].0,
                end: windows[k].1,
                samples: vec![Vec::with_capacity(windows[k].1.saturating_sub(windows[k].0)); nt],
            });
            next += 1;
        }
        let more = i < n && rows.next_row(&mut t, &mut v)?;
        if more {
            for w in &mut active {
                if i < w.end {
                    for (b, &x) in w.samples.iter_mut().zip(&v) {
                        b.push(x);
                    }
                }
            }
            i += 1;
        }
        let mut k = 0;
        while k < active.len() {
            if active[k].end <= i || !more {
                let w = active.swap_remove(k);
                done[w.step] = Some(fit_step(&w));
            } else {
                k += 1;
            }
        }
        if !more && next >= order.len() {
            break;
        }
        if !more {
            // Windows that start after the last sample: fitted empty (too short).
            i = usize::MAX;
        }
    }
    let fits = done
        .into_iter()
        .map(|d| d.expect("every step fitted"))
        .collect::<Result<Vec<_>>>()?;
    Ok(carvib_signal::stepped::stepped_sine_result(steps, fs, fits))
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
        return Err(Error::NoLineInBand {
            lo_hz: lo,
            hi_hz: hi,
            resolution_hz: set.resolution_hz,
        });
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
        if let Some(v) = c.noise_variance.as_mut() {
            pick(v);
        }
        if let Some(v) = c.total_variance.as_mut() {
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

#[cfg(test)]
mod tests {
    use super::*;
    use carvib_record::{RecordingSetup, RecordingWriter, ScalarChannel};

    /// A recording with the layout of a broadband run: a force and three accelerations at
    /// 1 kHz from 5 s log time (sample times need not start at 0), settings and sensors.
    fn write(name: &str, records: Vec<[f64; 2]>, n: usize) -> (PathBuf, AnalysisSettings) {
        let dir =
            std::env::temp_dir().join(format!("carvib-rig-stream-{}-{name}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        let settings = AnalysisSettings {
            method: Method::Broadband {
                resolution_hz: 1.0,
                averages: 4,
                overlap: 0.5,
                window: Window::Hann,
                estimator: Estimator::H1,
                settle_s: 2.0,
                records,
            },
            input: "/excitation/force".into(),
            input_unit: "N".into(),
            outputs: vec!["/accel/a".into(), "/accel/b".into(), "/accel/c".into()],
            band_hz: [1.0, 200.0],
            friction: FrictionMode::Stuck,
            ride_comfort: true,
            scenario: "test.toml".into(),
        };
        let ch = |t: &str| ScalarChannel {
            topic: t.into(),
            unit: "m/s^2".into(),
            description: String::new(),
        };
        let setup = RecordingSetup {
            scalars: vec![
                ch("/excitation/force"),
                ch("/accel/a"),
                ch("/accel/b"),
                ch("/accel/c"),
            ],
            metadata: BTreeMap::from([
                (
                    ANALYSIS_METADATA.to_string(),
                    BTreeMap::from([(
                        "settings".to_string(),
                        serde_json::to_string(&settings).unwrap(),
                    )]),
                ),
                (
                    "carvib.sensors".to_string(),
                    BTreeMap::from([
                        ("a".to_string(), "body=x axis=[0, 0, 1]".to_string()),
                        ("b".to_string(), "body=x axis=[1, 0, 0.2]".to_string()),
                    ]),
                ),
            ]),
            ..Default::default()
        };
        let path = dir.join("recording.mcap");
        let mut w = RecordingWriter::create(&path, &setup, false).unwrap();
        let mut state = 0x2545_f491_4f6c_dd1du64;
        let (mut a, mut b) = (0.0, 0.0);
        for k in 0..n {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            let x = (state >> 11) as f64 / (1u64 << 53) as f64 - 0.5;
            a = 0.95 * a + x;
            b = 0.5 * b - 0.3 * x;
            let v = [x, a, b, a - 2.0 * b + 0.01 * x * x];
            w.write_scalars(5_000_000_000 + k as u64 * 1_000_000, &v)
                .unwrap();
        }
        (w.finish().unwrap(), settings)
    }

    /// The whole-signal analysis this module had before it streamed (index ranges of
    /// the input times, Welch over slices, weighting over slices): the reference.
    fn reference(rec: &Recording, s: &AnalysisSettings) -> (FrfSet, Vec<(f64, f64, f64)>) {
        let Method::Broadband {
            settle_s, records, ..
        } = &s.method
        else {
            unreachable!()
        };
        let input = rec.channel(&s.input).unwrap();
        let outs: Vec<&carvib_record::Channel> =
            s.outputs.iter().map(|t| rec.channel(t).unwrap()).collect();
        let n_all = outs
            .iter()
            .map(|c| c.values.len())
            .fold(input.values.len(), usize::min);
        let t0 = input.times[0];
        let fs = (input.times.len() - 1) as f64 / (input.times[input.times.len() - 1] - t0);
        let fs = (fs * 1e6).round() / 1e6;
        let index_at = |t: f64| {
            input
                .times
                .iter()
                .position(|&ti| ti - t0 >= t - 1e-9)
                .unwrap_or(n_all)
                .min(n_all)
        };
        let opts = WelchOptions {
            resolution_hz: 1.0,
            ..Default::default()
        };
        let set = if records.len() <= 1 {
            let i0 = index_at(*settle_s - 1e-12 + 1e-9);
            let ys: Vec<&[f64]> = outs.iter().map(|c| &c.values[i0..n_all]).collect();
            carvib_signal::welch_frf(&input.values[i0..n_all], &ys, fs, &opts).unwrap()
        } else {
            let mut total: Option<carvib_signal::CrossSpectra> = None;
            for &[a, b] in records {
                let (i0, i1) = (index_at(a + settle_s), index_at(b));
                let ys: Vec<&[f64]> = outs.iter().map(|c| &c.values[i0..i1]).collect();
                let cs =
                    carvib_signal::cross_spectra(&input.values[i0..i1], &ys, fs, &opts).unwrap();
                total = Some(match total {
                    None => cs,
                    Some(t) => merge_spectra(t, cs),
                });
            }
            total.unwrap().to_frf_set(opts.estimator)
        };
        let set = restrict_band(set, s.band_hz[0], s.band_hz[1]).unwrap();
        let comfort = outs
            .iter()
            .map(|c| {
                let w = if c.topic == "/accel/b" {
                    carvib_signal::Weighting::Wd
                } else {
                    carvib_signal::Weighting::Wk
                };
                let t0 = c.times[0];
                let i = |t: f64| {
                    c.times
                        .iter()
                        .position(|&ti| ti - t0 >= t - 1e-9)
                        .unwrap_or(c.times.len())
                };
                let mut aw = Vec::new();
                for [a, b] in records {
                    let (i0, i1, is) = (i(*a), i(*b), i(a + settle_s));
                    let y = carvib_signal::weight_signal(&c.values[i0..i1], fs, w).unwrap();
                    aw.extend_from_slice(&y[(is - i0).min(y.len())..]);
                }
                let m = carvib_signal::comfort_metrics(&aw, fs, w).unwrap();
                (m.rms, m.crest_factor, m.vdv)
            })
            .collect();
        (set, comfort)
    }

    #[test]
    fn streamed_stepped_sine_is_stepped_sine_frf_on_the_whole_signals() {
        let dir =
            std::env::temp_dir().join(format!("carvib-rig-stream-{}-stepped", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        let mut sched = carvib_signal::SteppedSineSchedule::new(5.0, 9.0, 0.5);
        sched.settle_s = 0.3;
        sched.measure_s = 0.2;
        let steps = sched.steps();
        let fs = 1000.0;
        let settings = AnalysisSettings {
            method: Method::SteppedSine {
                steps: steps.clone(),
                adaptive: Vec::new(),
            },
            input: "/excitation/post".into(),
            input_unit: "m/s^2".into(),
            outputs: vec!["/accel/a".into(), "/accel/b".into()],
            band_hz: [1.0, 100.0],
            friction: FrictionMode::Stuck,
            ride_comfort: false,
            scenario: "stepped.toml".into(),
        };
        let ch = |t: &str| ScalarChannel {
            topic: t.into(),
            unit: "m/s^2".into(),
            description: String::new(),
        };
        let setup = RecordingSetup {
            scalars: vec![ch("/excitation/post"), ch("/accel/a"), ch("/accel/b")],
            metadata: BTreeMap::from([(
                ANALYSIS_METADATA.to_string(),
                BTreeMap::from([(
                    "settings".to_string(),
                    serde_json::to_string(&settings).unwrap(),
                )]),
            )]),
            ..Default::default()
        };
        let path = dir.join("recording.mcap");
        let mut w = RecordingWriter::create(&path, &setup, false).unwrap();
        let n = (sched.duration_s() * fs) as usize + 50;
        let (mut a, mut b) = (0.0, 0.0);
        for k in 0..n {
            let t = k as f64 / fs;
            let x = carvib_signal::SteppedSineSchedule::value_at(&steps, 2.0, t);
            a = 0.9 * a + 0.1 * x + 1e-4 * (k as f64 * 1.7).sin();
            b = 0.7 * b - 0.3 * x + 0.02 * a * a;
            w.write_scalars(k as u64 * 1_000_000 + 1_000_000, &[x, a, b])
                .unwrap();
        }
        let path = w.finish().unwrap();
        let rec = carvib_record::read_recording(&path, None).unwrap();
        // The whole-signal analysis (the code this module had): the reference.
        let input = rec.channel("/excitation/post").unwrap();
        let t0 = input.times[0];
        let rel: Vec<SineStep> = steps
            .iter()
            .map(|st| SineStep {
                start_s: st.measure_start_s - t0,
                measure_start_s: st.measure_start_s - t0,
                measure_end_s: st.measure_end_s - t0,
                measure_cycles: ((st.measure_end_s - st.measure_start_s) * st.frequency_hz).round()
                    as u32,
                ..*st
            })
            .collect();
        let ys: Vec<&[f64]> = ["/accel/a", "/accel/b"]
            .iter()
            .map(|t| rec.channel(t).unwrap().values.as_slice())
            .collect();
        let opts = SteppedSineOptions::default();
        let fs_rec = (((input.times.len() - 1) as f64 / (input.times.last().unwrap() - t0)) * 1e6)
            .round()
            / 1e6;
        let want =
            carvib_signal::stepped_sine_frf(&input.values, &ys, fs_rec, &rel, &opts).unwrap();
        let mut want_w = Vec::new();
        if let Some(w) = unsteady_steps(&want, &settings.outputs, opts.steady_tolerance) {
            want_w.push(w);
        }
        let want = want
            .frf
            .with_labels(&["a", "b"], &["1"; 2])
            .with_input("post", "m/s^2");
        let ov = Overrides::default();
        for src in [Source::File(&path), Source::Memory(&rec)] {
            let mut warnings = Vec::new();
            let got = frf_of(src, &settings, &ov, &mut warnings).unwrap();
            assert_eq!(got, want);
            assert_eq!(warnings, want_w);
        }
        // A step whose window lies beyond the data: the error of the whole-signal fit.
        let mut late = settings.clone();
        let mut st = steps.clone();
        st.push(SineStep {
            measure_start_s: 1e3,
            measure_end_s: 1e3 + 1.0,
            ..steps[0]
        });
        late.method = Method::SteppedSine {
            steps: st,
            adaptive: Vec::new(),
        };
        let e = frf_of(Source::File(&path), &late, &ov, &mut Vec::new())
            .unwrap_err()
            .to_string();
        assert!(e.contains("fewer than 3 samples"), "{e}");
    }

    #[test]
    fn streamed_analysis_gives_the_numbers_of_the_whole_signal_analysis() {
        for (name, records) in [
            ("two", vec![[0.0, 15.0], [15.0, 30.0]]),
            ("one", vec![[0.0, 30.0]]),
        ] {
            let (path, s) = write(name, records, 30_000);
            let rec = carvib_record::read_recording(&path, None).unwrap();
            let (want, want_comfort) = reference(&rec, &s);
            let ov = Overrides::default();
            let from_file = recording_frf_file(&path, &s, &ov, &mut Vec::new()).unwrap();
            let from_memory = recording_frf(&rec, &s, &ov, &mut Vec::new()).unwrap();
            let want = want
                .with_labels(&["a", "b", "c"], &["m/s^2/N"; 3])
                .with_input("force", "N");
            assert_eq!(from_file, want, "{name}: file");
            assert_eq!(from_memory, want, "{name}: memory");
            for src in [Source::File(&path), Source::Memory(&rec)] {
                let rows = crate::outputs::ride_comfort(src, &s).unwrap();
                let got: Vec<(f64, f64, f64)> = rows
                    .iter()
                    .map(|r| (r.rms, r.crest_factor, r.vdv))
                    .collect();
                assert_eq!(got, want_comfort, "{name}: comfort");
                let w: Vec<&str> = rows.iter().map(|r| r.weighting.as_str()).collect();
                assert_eq!(w, ["Wk", "Wd", "Wk"]);
            }
            // The whole analysis (files too) from the file: settings read from it.
            let out = path.parent().unwrap().join("out");
            let a = analyse_recording_file(&path, &out, false, &ov).unwrap();
            assert_eq!(a.frf, want);
            assert_eq!(a.comfort.len(), 3);
        }
    }
}
