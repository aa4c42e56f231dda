//! The rig abstraction: what a test rig does to the vehicle and what it records.
use crate::{DriveRig, Error, FourPostRig, Result, ShakerRig};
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

/// A test rig: excitation, schedule, recorded excitation channels and implied analysis.
pub trait Rig: Send + Sync {
    /// One line for reports, e.g. "shaker on front_body, 49 N RMS, 0–100 Hz".
    fn describe(&self, model: &Model) -> String;
    /// Simulated time of the whole run [s].
    fn duration_s(&self) -> f64;
    /// The independent blocks of the run, in recording order.
    fn blocks(&self) -> &[Block];
    /// Excitation channels recorded after the accelerometers, in the order
    /// [`Rig::inputs`] pushes their values.
    fn excitation_channels(&self, model: &Model) -> Vec<ScalarChannel>;
    /// Topic and unit of the FRF reference (one of the excitation channels).
    fn reference(&self) -> (String, String);
    /// The analysis the recorded data implies.
    fn method(&self, sc: &Scenario) -> Method;
    /// Inputs at rest (before the first step).
    fn initial_inputs(&self, model: &Model) -> Inputs;
    /// Sets the inputs held over step `k` (`[k·dt, (k+1)·dt)`) of `block` and pushes the
    /// excitation values recorded with that step.
    fn inputs(&self, k: usize, block: &Block, inputs: &mut Inputs, excitation: &mut Vec<f64>);
    /// The input of the linear FRF that matches this rig.
    fn linear_input(&self) -> Result<FrfInput>;
    /// True when the run is a ride test: ISO 2631-1 weighted accelerations are reported.
    fn ride_comfort(&self) -> bool {
        false
    }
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
        self.method(sc)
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
    /// Tyres standing on posts that move (drawn in the 3D view under them, at the
    /// height of the road input under that tyre, magnified like the car).
    fn posts(&self) -> Vec<usize> {
        Vec::new()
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
    /// Speed of the travelling frame the 3D view follows [m/s] (forward, −x); 0 for a
    /// car standing on a rig. The magnification applies to the motion relative to it.
    fn travel_speed(&self) -> f64 {
        0.0
    }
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

/// The rig a scenario describes.
pub fn build_rig(sc: &Scenario, opts: &RigOptions) -> Result<Box<dyn Rig>> {
    if !(opts.level.is_finite() && opts.level > 0.0) {
        return Err(Error::Invalid(format!(
            "excitation level: expected a factor > 0, found {}",
            opts.level
        )));
    }
    match &sc.rig {
        carvib_model::Rig::None => Err(Error::Invalid(format!(
            "{}: no rig: a scenario needs a [shaker], [hydropuls], [four_post] or [drive] section",
            sc.model.source_texts[0].0.display()
        ))),
        carvib_model::Rig::Shaker(s) => Ok(Box::new(ShakerRig::new(sc, s, opts)?)),
        carvib_model::Rig::FourPost(f) => Ok(Box::new(FourPostRig::new(sc, f, opts)?)),
        carvib_model::Rig::Drive(d) => Ok(Box::new(DriveRig::new(sc, d, opts)?)),
    }
}

/// The recorded spans `[record_start, end)` of `blocks` [s].
pub(crate) fn records_of(blocks: &[Block], dt: f64) -> Vec<[f64; 2]> {
    blocks
        .iter()
        .map(|b| [b.record_start as f64 * dt, b.end as f64 * dt])
        .collect()
}

/// Refuses a duration override for a rig whose run length follows from its own settings
/// (`length`: where it comes from) — said, not ignored.
pub(crate) fn no_duration_override(opts: &RigOptions, length: &str) -> Result<()> {
    match opts.duration_s {
        Some(d) => Err(Error::Invalid(format!(
            "a duration override ({d} s) applies to broadband shaker runs only: {length}"
        ))),
        None => Ok(()),
    }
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
