//! Errors of the analysis of recorded and measured data.
use std::path::PathBuf;

#[derive(Debug, thiserror::Error)]
pub enum Error {
    #[error(transparent)]
    Model(#[from] carvib_model::ModelError),
    // The inner error is the source: printed once by a `{:#}` chain.
    #[error("cannot assemble the model")]
    Mechanism(#[from] carvib_mech::MechError),
    #[error(transparent)]
    Record(#[from] carvib_record::RecordError),
    #[error(transparent)]
    Signal(#[from] carvib_signal::Error),
    #[error("plot {}: {message}", path.display())]
    Plot { path: PathBuf, message: String },
    // The OS cause in the message and not as a source: a `{:#}` chain prints it once.
    #[error("{}: {cause}", path.display())]
    Io {
        path: PathBuf,
        cause: std::io::Error,
    },
    #[error(
        "the recording has no `{}` metadata record (not written by `carvib run`?)",
        crate::ANALYSIS_METADATA
    )]
    NoAnalysisMetadata,
    #[error(
        "metadata `{}` has no `settings` (a recording of an older carvib: run the scenario again)",
        crate::ANALYSIS_METADATA
    )]
    NoAnalysisSettings,
    #[error("metadata `{}.settings`: {cause}", crate::ANALYSIS_METADATA)]
    BadAnalysisSettings { cause: serde_json::Error },
    /// A channel the analysis settings name (`role`: analysis input, output, ...) is not recorded.
    #[error("the recording has no channel `{channel}` ({role})")]
    MissingChannel { channel: String, role: String },
    #[error("channel `{channel}` has the sample {value} at t = {time_s:.6} s (non-finite or beyond ±{max:e}): the recording is damaged and cannot be analysed", max = crate::analysis::MAX_SAMPLE)]
    DamagedSample {
        channel: String,
        value: f64,
        time_s: f64,
    },
    #[error("channel `{channel}` is out of step with `{first}`: its sample at t = {time_s:.6} s comes where `{first}` has t = {first_time_s:.6} s (a gap or missing samples in one of them): the analysis needs continuous samples at the same times; analyse the parts separately")]
    OutOfStep {
        channel: String,
        first: String,
        time_s: f64,
        first_time_s: f64,
    },
    #[error("channel `{channel}` has a gap of {:.6} s between t = {from_s:.6} s and t = {to_s:.6} s (samples every {period_s:.6} s elsewhere): the analysis needs continuous samples; analyse the parts separately", to_s - from_s)]
    Gap {
        channel: String,
        from_s: f64,
        to_s: f64,
        period_s: f64,
    },
    #[error("the analysis settings list no outputs")]
    NoOutputs,
    #[error("channel `{channel}` has fewer than 2 samples")]
    TooFewSamples { channel: String },
    /// Welch segments (1/resolution) longer than the records after settling.
    #[error("{asked} {} Hz needs segments of {} s, longer than the {recorded_s:.3} s recorded after the {settle_s} s settling; the finest resolution of this recording is {finest_hz:.4} Hz", carvib_model::num(*resolution_hz), carvib_model::num(1.0 / resolution_hz))]
    ResolutionTooFine {
        asked: &'static str,
        resolution_hz: f64,
        recorded_s: f64,
        settle_s: f64,
        finest_hz: f64,
    },
    #[error("a response-only recording (a drive over a level road or an obstacle) has no FRF: its results are the PSDs and ride comfort (`carvib frf` writes those)")]
    ResponseOnly,
    #[error(
        "multisine realisation {realisation}: {recorded} whole periods recorded, {needed} needed"
    )]
    TooFewPeriods {
        realisation: usize,
        recorded: usize,
        needed: usize,
    },
    #[error("no steps")]
    NoSteps,
    #[error(
        "no FRF line inside the analysis band {lo_hz}..{hi_hz} Hz (resolution {resolution_hz} Hz)"
    )]
    NoLineInBand {
        lo_hz: f64,
        hi_hz: f64,
        resolution_hz: f64,
    },
    #[error("{} exists; pass --overwrite to replace it", path.display())]
    Exists { path: PathBuf },
    #[error("the FRF has no lines: nothing to write")]
    NoLines,
    #[error("the time-domain and linear FRFs share no channel names")]
    NoSharedChannels,
    #[error("sample rate must be finite and > 0, got {fs_hz} Hz")]
    BadSampleRate { fs_hz: f64 },
    #[error("sample {index} is not finite")]
    NonFiniteSample { index: usize },
    #[error("{}: {cause}", path.display())]
    Json {
        path: PathBuf,
        cause: serde_json::Error,
    },
    #[error("{}: no FRF channel", path.display())]
    NoChannel { path: PathBuf },
    #[error("{0}")]
    Invalid(String),
}

pub type Result<T> = std::result::Result<T, Error>;

pub(crate) fn json_err(path: &std::path::Path) -> impl FnOnce(serde_json::Error) -> Error + '_ {
    move |cause| Error::Json {
        path: path.to_path_buf(),
        cause,
    }
}

pub(crate) fn io(path: &std::path::Path) -> impl FnOnce(std::io::Error) -> Error + '_ {
    move |cause| Error::Io {
        path: path.to_path_buf(),
        cause,
    }
}
