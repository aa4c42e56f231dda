//! The rig abstraction: what a test rig does to the vehicle step by step (the [`Rig`]
//! trait) and what it declares about its run (one [`RigDeclaration`] value). The rigs
//! themselves and the factory that picks one for a scenario live in their own files
//! (shaker.rs, four_post.rs, drive.rs; rigs.rs).
use crate::view::ViewKind;
use crate::Result;
use carvib_analysis::Method;
use carvib_mech::frf::FrfInput;
use carvib_model::{Model, Scenario};
use carvib_record::{ScalarChannel, Shape};
use carvib_sim::{Inputs, Simulation};
use std::path::{Path, PathBuf};

/// A stretch of simulation from rest at the design position: steps
/// `[warm_start, end)`, recorded from `record_start` (earlier steps are a warm-up whose
/// output is discarded). Blocks are independent, so they run on separate cores.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Block {
    pub warm_start: usize,
    pub record_start: usize,
    pub end: usize,
}

/// How a rig is built for one run.
#[derive(Debug, Clone, PartialEq)]
pub struct RigOptions {
    /// Cores the run may use (independent blocks).
    pub threads: usize,
    /// Override of a broadband run's duration [s].
    pub duration_s: Option<f64>,
    /// Factor on the excitation amplitude (force RMS, post stroke); 1 = the scenario's.
    pub level: f64,
}

impl Default for RigOptions {
    fn default() -> Self {
        RigOptions {
            threads: std::thread::available_parallelism()
                .map(|n| n.get())
                .unwrap_or(1),
            duration_s: None,
            level: 1.0,
        }
    }
}

/// What a rig declares about its run, the same for every block: computed in one place
/// (the rig's [`Rig::declaration`]) and read by the run loop, the analysis, the 3D view,
/// the report, `carvib check`, the linear FRF and carvib-update.
#[derive(Debug, Clone)]
pub struct RigDeclaration {
    /// One line for reports, e.g. "shaker on front_body, 49 N RMS, 0–100 Hz".
    pub description: String,
    /// Simulated time of the whole run [s].
    pub duration_s: f64,
    /// Excitation channels recorded after the accelerometers, in the order
    /// [`Rig::inputs`] (or the block driver) pushes their values.
    pub channels: Vec<ScalarChannel>,
    /// Topic and unit of the FRF reference (one of `channels`).
    pub reference: (String, String),
    /// The analysis the recorded data imply, as planned (a rig with block drivers says
    /// what the blocks actually did in [`Rig::method_after`]).
    pub method: Method,
    /// The layout of the recording's plots and 3D view.
    pub view: ViewKind,
    /// The input of the linear FRF that matches this rig, or why there is none.
    pub linear_input: std::result::Result<FrfInput, NoLinearInput>,
    /// True when the run is a ride test: ISO 2631-1 weighted accelerations are reported.
    pub ride_comfort: bool,
    /// Tyres standing on posts that move (drawn in the 3D view under them, at the height
    /// of the road input under that tyre, magnified like the car).
    pub posts: Vec<usize>,
    /// Speed of the travelling frame the 3D view follows [m/s] (forward, −x); 0 for a car
    /// standing on a rig. The magnification applies to the motion relative to it.
    pub travel_speed_mps: f64,
}

/// Why a rig has no linear FRF input (its inputs are not one input vector).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{why}")]
pub struct NoLinearInput {
    pub why: String,
}

/// A test rig, the per-step part: its blocks, the inputs of every step (or a driver that
/// reacts to the responses) and the state every block starts from; and the one
/// [`RigDeclaration`] of what the run is.
pub trait Rig: Send + Sync {
    /// What the rig declares about its run (computed from its settings, not stored
    /// elsewhere).
    fn declaration(&self, sc: &Scenario) -> RigDeclaration;
    /// The independent blocks of the run, in recording order.
    fn blocks(&self) -> &[Block];
    /// Inputs at rest (before the first step).
    fn initial_inputs(&self, model: &Model) -> Inputs;
    /// Sets the inputs held over step `k` (`[k·dt, (k+1)·dt)`) of `block` and pushes the
    /// excitation values recorded with that step.
    fn inputs(&self, k: usize, block: &Block, inputs: &mut Inputs, excitation: &mut Vec<f64>);
    /// A per-block driver when the excitation reacts to the simulated responses (adaptive
    /// stepped sine, multisine stopped once steady): it then sets the inputs instead of
    /// [`Rig::inputs`], decides which steps are recorded and when the block ends.
    fn driver(&self, _block_index: usize) -> Option<Box<dyn BlockDriver + '_>> {
        None
    }
    /// The analysis method after a run with drivers: what the blocks actually did
    /// (`runs` in block order, their recorded steps already moved so that the blocks follow
    /// each other without gaps in the recording).
    fn method_after(&self, sc: &Scenario, _runs: &[BlockRun]) -> Method {
        self.declaration(sc).method
    }
    /// Whether block `block` (> 0) continues the one before in the recording: warmed up
    /// from rest over the same excitation before its first recorded step, so that the
    /// excitation continues exactly and the response nearly (what is left of its start
    /// dies out). False (the default) for a block that starts from rest at the design
    /// position at its first recorded step (an independent record, a new realisation):
    /// the recording marks that boundary as a jump (`/run/block`, `/run/log`).
    fn block_warmed_up(&self, block: usize) -> bool {
        let b = &self.blocks()[block];
        block > 0 && b.warm_start < b.record_start
    }
    /// What block `block` is, one line for the recording's block marker (e.g.
    /// "realisation 2 of 4"); empty by default.
    fn block_note(&self, _block: usize) -> String {
        String::new()
    }
    /// Generalised velocity every block starts with (`None`: at rest). A drive starts
    /// rolling at its speed.
    fn initial_velocity(&self) -> Option<Vec<f64>> {
        None
    }
    /// The mechanism to simulate when it is not the scene model's own (a drive with
    /// rigid-ring tyres moves the belts' mass from the wheels onto the rings).
    fn simulated_mechanism(&self) -> Option<std::sync::Arc<carvib_mech::Mechanism>> {
        None
    }
    /// Sets up a new block's simulation beyond the mechanism (rigid-ring belts).
    fn prepare(&self, _sim: &mut Simulation) {}
    /// Extra shapes of the 3D view fixed in the world (a road), drawn at `magnification`
    /// on the ground at height `ground_z`.
    fn scene_shapes(&self, _magnification: f64, _ground_z: f64) -> Vec<Shape> {
        Vec::new()
    }
    /// Rig-specific results from the finished recording, written into `out_dir`: the
    /// files and a markdown section for the report.
    fn write_outputs(
        &self,
        _recording: &Path,
        _out_dir: &Path,
        _overwrite: bool,
    ) -> Result<(Vec<PathBuf>, String)> {
        Ok((Vec::new(), String::new()))
    }
}

/// What a block with a [`BlockDriver`] did.
#[derive(Debug, Clone, PartialEq)]
pub struct BlockRun {
    /// First recorded step (before the shift) and one past the last simulated step.
    pub first_recorded: usize,
    pub end: usize,
    /// Steps added to this block's step indices (and times) in the recording.
    pub shift: i64,
    /// The driver's account of the block (rig-specific JSON).
    pub report: serde_json::Value,
}

/// The per-block state of an excitation that depends on the responses.
pub trait BlockDriver: Send {
    /// Sets the inputs held over step `k` (the simulation `sim` at its start) and pushes
    /// the excitation values of that step.
    fn inputs(
        &mut self,
        k: usize,
        sim: &Simulation,
        inputs: &mut Inputs,
        excitation: &mut Vec<f64>,
    );
    /// Pushes the excitation values known only after the step (what the simulation
    /// applied over it, e.g. the tyre forces), after those of [`BlockDriver::inputs`].
    fn after_step(&mut self, _sim: &Simulation, _excitation: &mut Vec<f64>) {}
    /// Whether step `k` is recorded (false during a warm-up).
    fn recording(&self, k: usize) -> bool;
    /// Called at every sample (decimated step) after step `k` with the sensor
    /// accelerations; returns false to end the block after this step.
    fn observe(&mut self, k: usize, sensors: &[f64]) -> bool;
    /// The driver's account of the block, at its end.
    fn report(&self) -> serde_json::Value;
}

/// The recorded spans `[record_start, end)` of `blocks` [s].
pub(crate) fn records_of(blocks: &[Block], dt: f64) -> Vec<[f64; 2]> {
    blocks
        .iter()
        .map(|b| [b.record_start as f64 * dt, b.end as f64 * dt])
        .collect()
}

/// The split of a run of `duration` [s] into two halves on two cores, when `two` and
/// each half is longer than four settling times: the second half recorded from step `k`
/// and warmed up from `k_warm`, twice the settling time earlier, over the same excitation
/// (the fade-in over `settle`, then as long again for its transient to die out), so that
/// the recording continues across the seam (docs/recording.md, "Blocks").
pub(crate) fn warmed_halves(
    duration: f64,
    settle: f64,
    dt: f64,
    two: bool,
) -> Option<(usize, usize)> {
    (two && duration / 2.0 > 4.0 * settle.max(0.5)).then(|| {
        let k = (0.5 * duration / dt).round() as usize;
        let w = ((2.0 * settle / dt).round() as usize).min(k);
        (k - w, k)
    })
}

/// Two independent blocks of a run of `n` steps split at step `k` (the second from rest,
/// recorded from `k`, warmed up from `k_warm`), or one block.
pub(crate) fn split_blocks(n: usize, split: Option<(usize, usize)>) -> Vec<Block> {
    match split {
        Some((k_warm, k)) => vec![
            Block {
                warm_start: 0,
                record_start: 0,
                end: k,
            },
            Block {
                warm_start: k_warm,
                record_start: k,
                end: n,
            },
        ],
        None => vec![Block {
            warm_start: 0,
            record_start: 0,
            end: n,
        }],
    }
}
