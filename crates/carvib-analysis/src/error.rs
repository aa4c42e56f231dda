//! Errors of the analysis of recorded and measured data.
use carvib_input::{Located, Location};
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
    #[error("plot {}: {cause}", path.display())]
    Plot {
        path: PathBuf,
        cause: carvib_plot::PlotError,
    },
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
    /// A unit that is not an FRF unit carvib knows (`target` of a conversion).
    #[error("model FRF unit `{unit}` is not an FRF unit carvib can convert")]
    UnknownFrfUnit { unit: String },
    #[error(
        "cannot convert the measured unit `{unit}` (channel {channel}) to the model's `{target}`"
    )]
    Unconvertible {
        channel: String,
        unit: String,
        target: String,
    },
    #[error("channel {channel}: unit `{unit}` has no UFF form")]
    NoUffUnit { channel: String, unit: String },
    /// A `dir` of the channel map (`what`: the sensor or `reference`).
    #[error("map: {what} dir {found} (expected {expected})")]
    MapDir {
        what: String,
        found: String,
        expected: &'static str,
    },
    #[error("{at}: {cause}")]
    MapToml {
        at: Location,
        cause: toml::de::Error,
    },
    #[error("{at}: channel {index} (sensor {sensor}) needs `node` (+ `dir`) or `name`")]
    MapChannelUnplaced {
        at: Location,
        index: usize,
        sensor: String,
    },
    #[error("{at}: channel {sensor} sign {sign} (expected 1 or -1)")]
    MapSign {
        at: Location,
        sensor: String,
        sign: f64,
    },
    /// A problem in a measured CSV table; `at.file` is empty when the text came without one.
    #[error("{}: {problem}", place(at, "CSV"))]
    Csv { at: Location, problem: CsvProblem },
    /// A dataset-58 record that cannot be used as an FRF (`at.line`: the record's first line).
    #[error("{}: {problem}", place(at, "UFF"))]
    UffRecord { at: Location, problem: UffProblem },
    /// UFF bytes that do not read as a UFF file (`at.line`: where; `at.file` empty for
    /// bytes read without one).
    #[error("{}{}{problem}", file_prefix(at), at.line.map_or(String::new(), |l| format!("UFF line {l}: ")))]
    UffSyntax {
        at: Location,
        problem: crate::uff::UffSyntax,
    },
    /// A frf.json the model side names, refused by its reader.
    #[error("{}: {cause}", path.display())]
    FrfFile {
        path: PathBuf,
        cause: carvib_signal::Error,
    },
    #[error("{}the file is empty ({bytes} bytes{}): expected UFF datasets 58 or CSV FRFs", file_prefix(at), if *bytes == 0 { "" } else { ", blank lines only" })]
    EmptyFile { at: Location, bytes: usize },
    /// No measured FRF could be assigned to a model sensor (`why` says which rule failed).
    #[error("{}{why}", file_prefix(at))]
    Unassigned { at: Location, why: Unassigned },
    #[error("{}: the model side must be a frf.json, a recording (.mcap) or a scenario (.toml)", path.display())]
    UnknownModelSide { path: PathBuf },
    #[error("fewer than {needed} measured lines above 0 Hz")]
    TooFewMeasuredLines { found: usize, needed: usize },
    /// Input of a modal fit (`side`: measured or model) refused by the fit.
    #[error("{side} FRFs: {cause}")]
    BadFitInput {
        side: String,
        cause: carvib_signal::Error,
    },
    #[error("the model FRF has no channels")]
    NoModelChannels,
    #[error("no measured channel matches a model sensor (measured: {}; model: {}); {}", measured.join(", "), model.join(", "), if *mapped { "the map's `sensor` names must be the model's sensors" } else { "give --map" })]
    NoPairedChannel {
        measured: Vec<String>,
        model: Vec<String>,
        mapped: bool,
    },
    #[error("measured ({}..{} Hz) and model ({}..{} Hz) share {found} lines in {}..{} Hz (need ≥ {needed})", measured_hz.0, measured_hz.1, model_hz.0, model_hz.1, band_hz.0, band_hz.1)]
    TooFewSharedLines {
        measured_hz: (f64, f64),
        model_hz: (f64, f64),
        band_hz: (f64, f64),
        found: usize,
        needed: usize,
    },
    #[error("channel {channel}: non-finite FRF values on the compared lines")]
    NonFiniteFrf { channel: String },
    #[error("the compared lines do not increase: nothing to plot, nothing written")]
    LinesNotIncreasing,
    /// Serialising an output (`what`: its file name) failed.
    #[error("{what}: {cause}")]
    Serialize {
        what: String,
        cause: serde_json::Error,
    },
    /// Records that cannot be written as UFF (`what`: the output's file name).
    #[error("{what}: {cause}")]
    Write {
        what: String,
        cause: crate::uff::UffUnwritable,
    },
}

/// What is wrong in a measured CSV table.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CsvProblem {
    #[error("no header line (only comments)")]
    NoHeader,
    #[error(
        "the first column `{column}` is not a frequency column (expected `frequency_hz`, in Hz)"
    )]
    NotFrequency { column: String },
    #[error("column `{column}` appears twice (columns {first} and {second})")]
    DuplicateColumn {
        column: String,
        first: usize,
        second: usize,
    },
    #[error("header needs `<name>_re,<name>_im` or `<name>_mag,<name>_phase_deg` columns")]
    NoChannelColumns,
    #[error("channel {channel} needs _re/_im or _mag/_phase_deg")]
    ChannelColumns { channel: String },
    /// `column` is 1-based.
    #[error("column {column} `{text}` is not a number")]
    NotANumber { column: usize, text: String },
    #[error("column {column} is not finite")]
    NotFinite { column: usize },
    #[error("frequency {frequency_hz} Hz {} the previous line's ({previous_hz} Hz, line {previous_line}): frequencies must increase", if frequency_hz == previous_hz { "repeats" } else { "is below" })]
    NotIncreasing {
        frequency_hz: f64,
        previous_hz: f64,
        previous_line: usize,
    },
}

/// What is wrong in a dataset-58 record read as a measured FRF.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum UffProblem {
    #[error("abscissa unit `{unit}` ({label}): expected Hz (or rad/s, converted)")]
    AbscissaUnit { unit: String, label: String },
    /// `index` is 1-based; the values as written in the file.
    #[error("abscissa value {index} ({value}) {} value {} ({previous}): the frequencies must increase{}", if *repeats { "repeats" } else { "is below" }, index - 1, if *even { " (the record's abscissa increment is 0 or negative)" } else { "" })]
    NotIncreasing {
        index: usize,
        value: f64,
        previous: f64,
        repeats: bool,
        even: bool,
    },
}

/// Why no measured FRF became a channel.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum Unassigned {
    #[error("the UFF file holds no dataset 58 (no function at all)")]
    NoFunctions,
    #[error("the UFF file holds no FRF: its {functions} dataset-58 functions have function types {} (an FRF is 4)", types.join(", "))]
    NoFrf {
        functions: usize,
        types: Vec<String>,
    },
    #[error("two measured FRFs map to sensor `{sensor}` (the second at line {line}, {response} ref {reference}){}", if references.len() > 1 { format!("; the file has {} references ({}): choose one with --reference (or `[reference]` in the map)", references.len(), references.join(", ")) } else { "; give each FRF its own map entry".to_string() })]
    TwoForOneSensor {
        sensor: String,
        line: usize,
        response: String,
        reference: String,
        references: Vec<String>,
    },
    #[error("no measured FRF could be assigned to a carvib sensor: the records have no names matching sensors (give --map)")]
    NoMatchingNames,
    #[error("no FRF has the chosen reference; the file's references: {}", references.join(", "))]
    NoChosenReference { references: Vec<String> },
    #[error("no measured FRF matches an entry of the map (records: {}; map: {})", records.join(", "), map.join(", "))]
    NoMapMatch {
        records: Vec<String>,
        map: Vec<String>,
    },
}

/// `file: KIND line N` (or without the file when the text came without one, without the
/// line when the problem is the whole table): the form the messages had before they were typed.
fn place(at: &Location, kind: &str) -> String {
    let mut s = file_prefix(at);
    s.push_str(kind);
    if let Some(l) = at.line {
        s.push_str(&format!(" line {l}"));
    }
    s
}

fn file_prefix(at: &Location) -> String {
    if at.file.as_os_str().is_empty() {
        String::new()
    } else {
        format!("{}: ", at.file.display())
    }
}

/// The variants that know the place in a user's file, a model error's place, and the file
/// of the variants that only name one.
impl Located for Error {
    fn location(&self) -> Option<&Location> {
        match self {
            Error::Model(m) => m.location(),
            Error::MapToml { at, .. }
            | Error::MapChannelUnplaced { at, .. }
            | Error::MapSign { at, .. }
            | Error::Csv { at, .. }
            | Error::UffRecord { at, .. }
            | Error::UffSyntax { at, .. }
            | Error::EmptyFile { at, .. }
            | Error::Unassigned { at, .. } => Some(at),
            _ => None,
        }
    }

    fn file(&self) -> Option<&std::path::Path> {
        match self {
            Error::Record(r) => record_file(r),
            Error::Plot { path, .. }
            | Error::Io { path, .. }
            | Error::Exists { path }
            | Error::Json { path, .. }
            | Error::NoChannel { path }
            | Error::FrfFile { path, .. }
            | Error::UnknownModelSide { path } => Some(path),
            // A table read from text (no file) has an empty path: no file.
            other => other
                .location()
                .map(|at| at.file.as_path())
                .filter(|f| !f.as_os_str().is_empty()),
        }
    }
}

/// The file a recording error names (all but a usage error name one).
pub fn record_file(r: &carvib_record::RecordError) -> Option<&std::path::Path> {
    use carvib_record::RecordError as R;
    match r {
        R::Exists { path }
        | R::Io { path, .. }
        | R::Format { path, .. }
        | R::Wav { path, .. }
        | R::NoSpace { path, .. } => Some(path),
        R::Usage(_) => None,
    }
}

impl Error {
    /// The error with `file` as the file of a table or record problem that had none.
    pub(crate) fn in_file(mut self, file: &std::path::Path) -> Self {
        if let Error::Csv { at, .. }
        | Error::UffRecord { at, .. }
        | Error::UffSyntax { at, .. }
        | Error::Unassigned { at, .. } = &mut self
        {
            if at.file.as_os_str().is_empty() {
                at.file = file.to_path_buf();
            }
        }
        self
    }
}

pub type Result<T> = std::result::Result<T, Error>;

pub(crate) fn json_err(path: &std::path::Path) -> impl FnOnce(serde_json::Error) -> Error + '_ {
    move |cause| Error::Json {
        path: path.to_path_buf(),
        cause,
    }
}

/// `.map_err(io(path))`: an I/O failure on `path` (also used by the crates above).
pub fn io(path: &std::path::Path) -> impl FnOnce(std::io::Error) -> Error + '_ {
    move |cause| Error::Io {
        path: path.to_path_buf(),
        cause,
    }
}

/// `.map_err(plot(path))`: a plot of `path` that could not be drawn.
pub fn plot(path: &std::path::Path) -> impl FnOnce(carvib_plot::PlotError) -> Error + '_ {
    move |cause| Error::Plot {
        path: path.to_path_buf(),
        cause,
    }
}
