//! carvib-analysis: analysis of recorded and measured data, below the rigs.
//!
//! What a recording or a measurement means, independent of the rig that produced it:
//! FRFs and PSDs of a recording as its analysis settings say ([`analyse_recording`]),
//! the files they are written to ([`write_frf_outputs`]), the comparison with the linear
//! model ([`compare_with_linear`]), test–model correlation ([`correlate`], [`read_measured`],
//! [`write_correlation`]) and the Universal File Format ([`uff`]).
//!
//! It depends on the model, mechanism, signal, record and plot crates and on nothing that
//! runs a simulation: carvib-rig calls it after a run; carvib-update, carvib-study, the
//! Python package and the command line call it on files.

mod analysis;
mod correlation;
pub mod error;
mod outputs;
mod shapes_recording;
pub mod tables;
pub mod uff;

pub use analysis::{
    analyse_recording, analyse_recording_file, recording_frf, recording_frf_file, resonance_table,
    AdaptiveStep, AnalysisOutput, AnalysisSettings, ComfortRow, Method, Overrides,
    ANALYSIS_METADATA,
};
pub use carvib_input::{Located, Location};
pub use correlation::{
    convert_units, correlate, earlier_compare_outputs, frf_to_uff, linear_model_side,
    model_side_of_file, read_measured, read_measured_frf, write_correlation, AnalysisMode,
    ChannelMap, Correlation, CorrelationOptions, FitBand, MapEntry, MapReference, Measured,
    ModelSide, SensorGeometry, COMPARE_FILES, OBSERVABLE_SHARE,
};
pub use error::{CsvProblem, Error, Result, UffProblem, Unassigned};
pub use outputs::{
    check_writable, comfort_markdown, compare_with_linear, write_frf_outputs, CompareRow,
    ANALYSIS_OUTPUTS, COMPARE_OUTPUTS,
};
