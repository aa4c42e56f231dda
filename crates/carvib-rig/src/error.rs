//! Errors of the experiment layer; sources are kept so the CLI can print the chain.
use carvib_model::Located;
use std::path::PathBuf;

#[derive(Debug, thiserror::Error)]
pub enum Error {
    #[error(transparent)]
    Model(#[from] carvib_model::ModelError),
    // The inner error is the source: printed once by a `{:#}` chain.
    #[error("cannot assemble the model")]
    Mechanism(#[from] carvib_mech::MechError),
    #[error("cannot start the simulation")]
    Simulation(#[from] carvib_sim::SimError),
    #[error(transparent)]
    Record(#[from] carvib_record::RecordError),
    /// Also the rig's own I/O and plot failures (`carvib_analysis::Error::Io`, `Plot`).
    #[error(transparent)]
    Analysis(#[from] carvib_analysis::Error),
    #[error(transparent)]
    Signal(#[from] carvib_signal::Error),
    #[error("the simulation diverged at t = {time_s:.4} s (non-finite sensor values); the recording was not finished")]
    Diverged { time_s: f64 },
    // Building a rig and its run.
    #[error("excitation level: expected a factor > 0, found {level}")]
    Level { level: f64 },
    #[error("{}: no rig: a scenario needs a [shaker], [hydropuls], [four_post] or [drive] section", file.display())]
    NoRig { file: PathBuf },
    #[error(
        "a duration override ({duration_s} s) applies to broadband shaker runs only: {length}"
    )]
    DurationOverride {
        duration_s: f64,
        /// Where the run's length comes from instead (`carvib_model::Rig::fixed_length`).
        length: &'static str,
    },
    /// A run length or rig setting that the scenario checks could not see (it follows from
    /// the rig's own construction): `key` is the setting to change.
    #[error("{message}")]
    RigSetting { key: &'static str, message: String },
    #[error(transparent)]
    NoLinearInput(#[from] crate::rig::NoLinearInput),
    // The experiment's own options (the CLI's flags of the same names).
    #[error("--levels: {message}")]
    Levels { message: String },
    #[error("resolution: expected a resolution > 0 Hz, found {resolution_hz}")]
    Resolution { resolution_hz: f64 },
    #[error(
        "resolution {resolution_hz} Hz over {low_hz}..{high_hz} Hz gives more than {max} lines"
    )]
    TooManyLines {
        resolution_hz: f64,
        low_hz: f64,
        high_hz: f64,
        max: usize,
    },
    #[error("--output: no sensor `{name}`; the sensors are {}", known.join(", "))]
    NoSensor { name: String, known: Vec<String> },
    #[error("magnification: expected a factor > 0, found {factor}")]
    Magnification { factor: f64 },
    #[error("the {what} of {height_m} m is more than tyre `{tyre}` can take: with its static deflection of {:.1} mm the rim would reach the road (sidewall R0 − RIM_RADIUS = {:.1} mm, {} m at most); the model has no rim contact", 1e3 * deflection_m, 1e3 * sidewall_m, ((sidewall_m - deflection_m) * 1e3).floor() / 1e3)]
    RimContact {
        what: String,
        height_m: f64,
        tyre: String,
        deflection_m: f64,
        sidewall_m: f64,
    },
    // Running.
    #[error("interrupted: the run was not finished; nothing was written to the output folder (earlier outputs there are unchanged)")]
    Interrupted,
    #[error("interrupted at t = {time_s:.3} s: the recording was not finished; nothing was written to the output folder (earlier outputs there are unchanged)")]
    InterruptedAt { time_s: f64 },
    #[error("a simulation thread panicked")]
    Panicked,
    #[error("{}: damaged block spill file (tag {tag})", path.display())]
    DamagedSpill { path: PathBuf, tag: u64 },
    #[error("cannot write {what} as JSON: {cause}")]
    Json {
        what: &'static str,
        cause: serde_json::Error,
    },
    /// A drive whose recording has no sample in the steady window (after the settling time,
    /// and before the obstacle when there is one).
    #[error("{}: no steady samples after the {settle_s} s settling time{}", recording.display(), if *obstacle { " and before the obstacle" } else { "" })]
    NoSteadySamples {
        recording: PathBuf,
        settle_s: f64,
        obstacle: bool,
    },
    #[error(transparent)]
    RigidRing(#[from] carvib_tyre::RingError),
}

/// A scene's place, or the file of a recording, an output or a spill the error names.
impl Located for Error {
    fn location(&self) -> Option<&carvib_model::Location> {
        match self {
            Error::Model(m) => m.location(),
            Error::Analysis(a) => a.location(),
            _ => None,
        }
    }

    fn file(&self) -> Option<&std::path::Path> {
        match self {
            Error::Analysis(a) => a.file(),
            Error::Record(r) => carvib_analysis::error::record_file(r),
            Error::NoRig { file } => Some(file),
            Error::DamagedSpill { path, .. } => Some(path),
            other => other.location().map(|at| at.file.as_path()),
        }
    }
}

pub type Result<T> = std::result::Result<T, Error>;

/// An I/O failure on `path`, as the analysis crate words it.
pub(crate) fn io(path: &std::path::Path) -> impl FnOnce(std::io::Error) -> Error + '_ {
    move |cause| carvib_analysis::error::io(path)(cause).into()
}

/// A plot of `path` that could not be drawn.
pub(crate) fn plot(path: &std::path::Path) -> impl FnOnce(carvib_plot::PlotError) -> Error + '_ {
    move |cause| carvib_analysis::error::plot(path)(cause).into()
}
