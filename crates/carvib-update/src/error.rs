//! Errors of carvib-update. Problems with the update file or its mode table carry the
//! [`Location`] (file, line, dotted key); problems found while fitting name the target
//! (`origin`: the `file:line` of a mode target, or an FRF target's file) or parameter.
use carvib_input::{Located, Location};
use carvib_mech::MechError;
use carvib_model::ModelError;
use std::path::PathBuf;

/// Errors of this crate.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    // Transparent: the inner error's message once (a `{:#}` chain printed "{0}" variants
    // twice, as the message and again as the source).
    #[error(transparent)]
    Model(#[from] ModelError),
    #[error(transparent)]
    Mech(#[from] MechError),
    // The OS cause in the message, not as a source: a `{:#}` chain prints it once.
    #[error("{path}: {cause}")]
    Io {
        path: PathBuf,
        cause: std::io::Error,
    },

    /// An `[[frf]]` target's measured file could not be read (the cause is the source).
    #[error("{at}")]
    FrfTarget {
        at: Location,
        source: carvib_analysis::Error,
    },

    // --- the update file (update.toml) and its mode table (CSV) ---
    /// The file is not TOML of the expected tables (the parser's message).
    #[error("{at}: {message}")]
    Toml { at: Location, message: String },
    /// A value outside what it may be: `found` as written, `expected` the rule.
    #[error("{at}: {found}: expected {expected}")]
    Expected {
        at: Location,
        found: String,
        expected: String,
    },
    /// A list with another number of values than the key takes.
    #[error("{at}: {found}: {count} values, expected {expected}")]
    Count {
        at: Location,
        found: String,
        count: usize,
        expected: &'static str,
    },
    /// A table, column or value the file must give and does not.
    #[error("{at}: {what}")]
    Missing { at: Location, what: &'static str },
    /// A cell or value that is not a number.
    #[error("{at}: `{found}` is not a number")]
    NotANumber { at: Location, found: String },
    /// A row of the mode table with another number of cells than the header.
    #[error("{at}: {cells} cells, the header has {header}")]
    RowLength {
        at: Location,
        cells: usize,
        header: usize,
    },
    /// A target's shape that cannot be correlated (`why`: "values must be finite", ...).
    #[error("{at}: {why}")]
    UnusableShape { at: Location, why: &'static str },
    /// A parameter's value (start or prior) outside its bounds.
    #[error("{at}: {value} is outside the {whose}bounds [{lo}, {hi}]{note}")]
    OutsideBounds {
        at: Location,
        value: f64,
        lo: f64,
        hi: f64,
        /// "" or "parameter's ".
        whose: &'static str,
        /// Why the bounds are what they are, where defaulted ("" if given).
        note: String,
    },
    /// A parameter's bounds that do not contain its start value (the scene's).
    #[error("{at}: [{lo}, {hi}] does not contain the start value {start} (the file's) strictly")]
    StartOutsideBounds {
        at: Location,
        start: f64,
        lo: f64,
        hi: f64,
    },
    /// An error about a part of the file, at that part (a selector that selects nothing).
    #[error("{at}: {cause}")]
    At { at: Location, cause: Box<Error> },

    // --- parameters (selectors of the scene) ---
    #[error("a parameter needs at least one selector")]
    NoSelector,
    #[error("`{first}` = {first_value} and `{other}` = {other_value} are tied to one value but differ in the file")]
    TiedDiffer {
        first: String,
        first_value: f64,
        other: String,
        other_value: f64,
    },
    #[error("`{key}` is selected twice in one parameter")]
    SelectedTwice { key: String },
    #[error("`{key}` is already adjusted by `{by}`")]
    AdjustedTwice { key: String, by: String },
    #[error("`{selector}` is {value} in the file: only positive parameters can be varied (they are scaled in log space)")]
    NotPositive { selector: String, value: f64 },

    // --- targets against the model ---
    #[error("{origin}: shape at `{sensor}`: the model has no such sensor (sensors: {})", sensors.join(", "))]
    NoSuchSensor {
        origin: String,
        sensor: String,
        sensors: Vec<String>,
    },
    #[error("{origin}: `amplitude` at `{sensor}` needs the linear input of the scenario's rig (a shaker or a sine four-post; `carvib update` takes it from the scenario `{}`)", scene.display())]
    NeedsLinearInput {
        origin: String,
        sensor: String,
        scene: PathBuf,
    },
    /// A target mode that cannot be paired as the file asks (`why` from the pairing).
    #[error("{origin}: {why}")]
    Pairing { origin: String, why: String },
    #[error("{target}: channel `{channel}` is not a sensor of the model (give a map)")]
    ChannelNotASensor { target: String, channel: String },
    #[error("{target}: no measured line in the band {lo}–{hi} Hz")]
    EmptyBand { target: String, lo: f64, hi: f64 },
    #[error("{}: no target could be used ({})", file.display(), why.join("; "))]
    NoUsableTarget { file: PathBuf, why: Vec<String> },
    #[error("all weights are zero: nothing to fit")]
    AllWeightsZero,

    // --- the fit ---
    #[error(
        "the Jacobian at {values:?}: neither neighbour of `{selector}` can be evaluated: {cause}"
    )]
    Jacobian {
        values: Vec<f64>,
        selector: String,
        cause: Box<Error>,
    },
    /// A history entry whose reference is not an accepted point (a hand-made history).
    #[error("evaluation {evaluation}: its reference {reference} is not an accepted point")]
    NotAccepted { evaluation: usize, reference: usize },
    #[error("{what}: {got} values for {expected} parameters")]
    WrongLength {
        what: &'static str,
        got: usize,
        expected: usize,
    },

    // --- outputs ---
    #[error("{path}: no file name")]
    NoFileName { path: String },
    #[error("{what}: {cause}")]
    Json {
        what: &'static str,
        cause: serde_json::Error,
    },
    #[error("{}: use .svg or .png", path.display())]
    PlotFormat { path: PathBuf },
    #[error("plot: {why}")]
    Plot { why: String },
    /// A plot of an empty history (`what`: "no history", "no accepted point", ...).
    #[error("{what}")]
    NothingToPlot { what: &'static str },
}

/// Where in the user's file the problem is, if the error says; the file of the errors that
/// only name one.
impl Located for Error {
    fn location(&self) -> Option<&Location> {
        match self {
            Error::Model(m) => m.location(),
            Error::Toml { at, .. }
            | Error::Expected { at, .. }
            | Error::Count { at, .. }
            | Error::Missing { at, .. }
            | Error::NotANumber { at, .. }
            | Error::RowLength { at, .. }
            | Error::UnusableShape { at, .. }
            | Error::OutsideBounds { at, .. }
            | Error::StartOutsideBounds { at, .. }
            | Error::At { at, .. }
            | Error::FrfTarget { at, .. } => Some(at),
            _ => None,
        }
    }

    fn file(&self) -> Option<&std::path::Path> {
        match self {
            Error::Io { path, .. } | Error::PlotFormat { path } => Some(path),
            Error::NoUsableTarget { file, .. } => Some(file),
            other => other.location().map(|at| at.file.as_path()),
        }
    }
}

pub type Result<T> = std::result::Result<T, Error>;
