//! carvib-rig: the experiment layer between the simulation and the command line.
//!
//! A [`Rig`] drives the vehicle from outside (the car does not know which rig it stands
//! on): it owns the excitation, its schedule, the channels it records and the analysis
//! its data implies. [`run_scenario`] is a whole test: simulate (split over cores where
//! the rig allows independent blocks), stream the recording, compute FRFs and the
//! resonance table, compare with the linear modes, write the report. The command line
//! only parses arguments, calls this crate and prints.
//!
//! A new rig is one file here (a type implementing [`Rig`]) and one variant of
//! `carvib_model::Rig` with its scenario section; see docs/architecture.md.
//!
//! ```no_run
//! use carvib_rig::{run_scenario, RunOptions};
//! let sc = carvib_model::load_scenario("scenes/shaker.toml".as_ref()).unwrap();
//! let out = run_scenario(&sc, "recordings/shaker".as_ref(), &RunOptions::default(), &|_| {}).unwrap();
//! println!("{}", out.report_path.display());
//! ```

mod check;
mod drive;
mod drive_outputs;
mod driven;
mod error;
mod export;
mod four_post;
mod geometry;
mod layout;
mod levels;
mod linear;
mod model_side;
mod report;
mod rig;
mod rigs;
mod road_view;
mod run;
mod scene;
mod setup;
mod shaker;
mod summaries;
mod view;

pub use check::CheckSummary;
pub use drive::DriveRig;
pub use error::{Error, Result};
pub use export::{export_uff, uff_records, ExportError, UffExport};
pub use four_post::FourPostRig;
pub use geometry::check_road_geometry;
pub use levels::{
    check_levels, run_levels, LevelRun, LevelsOutcome, MAX_LEVEL, MAX_LEVELS, MIN_LEVEL,
};
pub use linear::{
    linear_lines, linear_output_names, linear_test, LinearOptions, LinearOutcome, LINEAR_OUTPUTS,
    MAX_LINES,
};
pub use model_side::{model_frf, model_side};
pub use rig::{Block, BlockDriver, BlockRun, NoLinearInput, Rig, RigDeclaration, RigOptions};
pub use rigs::{build_rig, linear_input};
pub use run::{
    run_scenario, simulate, Progress, RunOptions, RunOutcome, SimulationStats, RUN_OUTPUTS,
};
pub use scene::{
    arrow_scale, frame_parent, FORCE_ARROW_TOPIC, MAGNIFIED, STRONG, STRONG_FACTOR,
    STRONG_SCENE_TOPIC,
};
pub use shaker::ShakerRig;
pub use view::{
    choose_magnification, foxglove_layout, linear_peak_motion, nice_factor, recording_frames,
    view_pose, write_layout, Grid, Magnification, MagnificationSource, ViewKind, LAYOUT_FILE,
    TARGET_DISPLACEMENT_M, TARGET_ROTATION_DEG, VIEW_FRAME,
};
