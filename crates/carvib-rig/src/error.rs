//! Errors of the experiment layer; sources are kept so the CLI can print the chain.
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
    #[error(transparent)]
    Analysis(#[from] carvib_analysis::Error),
    #[error(transparent)]
    Signal(#[from] carvib_signal::Error),
    #[error("plot {path}: {message}")]
    Plot { path: PathBuf, message: String },
    // The OS cause in the message and not as a source: a `{:#}` chain prints it once.
    #[error("{path}: {cause}")]
    Io {
        path: PathBuf,
        cause: std::io::Error,
    },
    #[error("the simulation diverged at t = {time_s:.4} s (non-finite sensor values); the recording was not finished")]
    Diverged { time_s: f64 },
    #[error("{0}")]
    Invalid(String),
}

pub type Result<T> = std::result::Result<T, Error>;

pub(crate) fn io(path: &std::path::Path) -> impl FnOnce(std::io::Error) -> Error + '_ {
    move |cause| Error::Io {
        path: path.to_path_buf(),
        cause,
    }
}
