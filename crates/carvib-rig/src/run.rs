//! The run loop: simulate a rig's blocks (in parallel where it has several), stream the
//! samples to the recording, then analyse and report.
use crate::setup::{layout, Layout};
use crate::{build_rig, Block, BlockRun, Error, Result, Rig, RigDeclaration, RigOptions};
use carvib_analysis::{analyse_recording_file, AnalysisOutput, AnalysisSettings, Overrides};
use carvib_mech::Mechanism;
use carvib_model::Scenario;
use carvib_record::output::{self, OutputSet};
use carvib_record::{BlockMarker, FramePose, RecordingWriter};
use carvib_sim::Simulation;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

/// Rate of the 3D poses in the recording [Hz]: a replay rate (Foxglove draws at screen
/// rate; the plots carry every sample). 200 Hz before issue 28 made `/tf` half the file.
const POSE_RATE_HZ: f64 = 100.0;

/// Options of one run.
#[derive(Debug, Clone)]
pub struct RunOptions {
    pub rig: RigOptions,
    /// Replace the outputs of an earlier run.
    pub overwrite: bool,
    /// Set to stop the run early (Ctrl-C): the recording is then not finished.
    pub cancel: Option<Arc<AtomicBool>>,
    /// Wall-clock start of the run [ns since the Unix epoch], the recording's log time at
    /// simulation time 0; `None` = now. Fix it for byte-identical recordings.
    pub start_time_ns: Option<u64>,
    /// Magnification of the 3D view; `None` = chosen from the linear model (crate::view).
    pub magnification: Option<f64>,
}

impl Default for RunOptions {
    fn default() -> Self {
        RunOptions {
            rig: RigOptions::default(),
            overwrite: false,
            cancel: None,
            start_time_ns: None,
            magnification: None,
        }
    }
}

/// Progress of a run, reported about twice a second.
#[derive(Debug, Clone, Copy)]
pub struct Progress {
    /// Steps done over all blocks (warm-up steps included) and in all.
    pub steps_done: usize,
    pub steps_total: usize,
    /// Wall time since the simulation started [s].
    pub elapsed_s: f64,
    /// Simulated time of the whole run [s].
    pub duration_s: f64,
}

impl Progress {
    pub fn fraction(&self) -> f64 {
        self.steps_done as f64 / self.steps_total.max(1) as f64
    }
}

#[derive(Debug, Clone)]
pub struct SimulationStats {
    pub duration_s: f64,
    /// Solver steps taken (warm-up steps of later blocks included).
    pub steps: usize,
    /// Independent blocks simulated in parallel.
    pub blocks: usize,
    /// Per friction DOF: name and fraction of recorded samples stuck.
    pub stuck_fraction: Vec<(String, f64)>,
    pub max_rotation_deg: f64,
    pub wall_s: f64,
    /// Per block, what its driver did (data-driven excitations; empty otherwise).
    pub block_reports: Vec<serde_json::Value>,
    /// The recorded scalar channels, in the order of a sample's values.
    pub channels: Vec<carvib_record::ScalarChannel>,
}

/// A finished test.
pub struct RunOutcome {
    pub rig: String,
    pub stats: SimulationStats,
    pub analysis: AnalysisOutput,
    pub recording: PathBuf,
    pub report_path: PathBuf,
    /// Time of the FRF analysis [s].
    pub analysis_s: f64,
}

/// Names a run writes whatever its rig (an output folder holding one of them holds an
/// earlier run; folders of newer runs also have the write policy's manifest).
pub const RUN_OUTPUTS: [&str; 6] = [
    "recording.mcap",
    "report.md",
    "frf.json",
    "frf.csv",
    "comfort.md",
    crate::view::LAYOUT_FILE,
];

/// Runs a scenario end to end into `out_dir`: `recording.mcap`, the FRF files, `report.md`.
///
/// The outputs are written as a unit (carvib_record::output): an output folder with an
/// earlier run is refused before simulating unless `opts.overwrite`; everything is
/// staged and renamed into place only when all is written, so an error, a full disk or
/// Ctrl-C leaves the folder as it was.
pub fn run_scenario(
    sc: &Scenario,
    out_dir: &Path,
    opts: &RunOptions,
    progress: &(dyn Fn(Progress) + Sync),
) -> Result<RunOutcome> {
    let rig = build_rig(sc, &opts.rig)?;
    let set = OutputSet::open(out_dir, opts.overwrite)?;
    set.refuse_earlier_run(&RUN_OUTPUTS)?;
    let outcome = run_into(sc, rig.as_ref(), set.stage(), opts, progress)
        .map_err(|e| restate_no_space(e, set.stage(), out_dir))?;
    check_cancel(opts)?;
    let moved = set.mover();
    set.commit(None)?;
    Ok(outcome.moved(&moved))
}

/// Stops a run that was interrupted between its phases: nothing was written yet.
pub(crate) fn check_cancel(opts: &RunOptions) -> Result<()> {
    if opts
        .cancel
        .as_ref()
        .is_some_and(|f| f.load(Ordering::SeqCst))
    {
        return Err(Error::Interrupted);
    }
    Ok(())
}

/// A full disk anywhere in `e` said as `no space left on <out_dir> (needed ~N MB, …)`:
/// what the staging folder holds now plus a margin for the plots and tables still to come.
pub(crate) fn restate_no_space(e: Error, stage: &Path, out_dir: &Path) -> Error {
    if let Error::Record(carvib_record::RecordError::NoSpace {
        needed_mb: Some(n), ..
    }) = &e
    {
        // Said for the output folder, not for the staging folder inside it.
        return output::no_space(out_dir, Some((n * 1e6) as u64)).into();
    }
    match output::restate_no_space(&e, out_dir, folder_bytes(stage) + OUTPUTS_MARGIN) {
        Some(r) => r.into(),
        None => e,
    }
}

/// Room for the plots, tables and report of a run beside its recording [bytes].
pub(crate) const OUTPUTS_MARGIN: u64 = 4_000_000;

fn folder_bytes(dir: &Path) -> u64 {
    let Ok(rd) = std::fs::read_dir(dir) else {
        return 0;
    };
    rd.flatten()
        .map(|e| match e.metadata() {
            Ok(m) if m.is_dir() => folder_bytes(&e.path()),
            Ok(m) => m.len(),
            Err(_) => 0,
        })
        .sum()
}

impl RunOutcome {
    /// The outcome with its paths where the commit put them.
    pub(crate) fn moved(mut self, to: &dyn Fn(&Path) -> PathBuf) -> RunOutcome {
        self.recording = to(&self.recording);
        self.report_path = to(&self.report_path);
        for f in &mut self.analysis.files {
            *f = to(f);
        }
        self
    }
}

/// [`run_scenario`] into a fresh folder (a staging folder: nothing there to refuse).
pub(crate) fn run_into(
    sc: &Scenario,
    rig: &dyn Rig,
    out_dir: &Path,
    opts: &RunOptions,
    progress: &(dyn Fn(Progress) + Sync),
) -> Result<RunOutcome> {
    std::fs::create_dir_all(out_dir).map_err(crate::error::io(out_dir))?;
    let mcap = out_dir.join("recording.mcap");
    let mech = match rig.simulated_mechanism() {
        Some(m) => m,
        None => Arc::new(Mechanism::new(&sc.model)?),
    };
    let road_warnings = crate::geometry::check_road_geometry(sc, &mech)?;
    let stats = simulate(sc, mech.clone(), rig, &mcap, opts, progress)?;
    output::fault_point("analysis");
    check_cancel(opts)?;
    let decl = rig.declaration(sc);
    // The view layout needs the recorded channels' topics and units only.
    let topics: Vec<(String, String)> = stats
        .channels
        .iter()
        .map(|c| (c.topic.clone(), c.unit.clone()))
        .collect();
    crate::view::write_layout(decl.view, sc, &topics, out_dir, true, &decl.posts)?;
    let t0 = Instant::now();
    // Streams the recording: the memory does not grow with its length.
    let mut analysis = analyse_recording_file(&mcap, out_dir, true, &Overrides::default())?;
    analysis.warnings.splice(0..0, road_warnings);
    let analysis_s = t0.elapsed().as_secs_f64();
    output::fault_point("outputs");
    check_cancel(opts)?;
    let lin = mech.linearize(sc.analysis.friction);
    let modes = mech.try_modes(&lin)?;
    let report = crate::report::markdown(sc, rig, &stats, &analysis, &modes, analysis_s);
    if stats.block_reports.iter().any(|r| !r.is_null()) {
        // What the data-driven excitation did, per block (adaptive steps, multisine periods).
        let p = out_dir.join("schedule.json");
        let json =
            serde_json::to_string_pretty(&stats.block_reports).map_err(|cause| Error::Json {
                what: "the block reports",
                cause,
            })?;
        std::fs::write(&p, json).map_err(crate::error::io(&p))?;
    }
    let (_, rig_section) = rig.write_outputs(&mcap, out_dir, true)?;
    let report = report + &rig_section;
    let report_path = out_dir.join("report.md");
    std::fs::write(&report_path, report).map_err(crate::error::io(&report_path))?;
    Ok(RunOutcome {
        rig: decl.description,
        stats,
        analysis,
        recording: mcap,
        report_path,
        analysis_s,
    })
}

/// The analysis settings a rig implies for a scenario.
fn settings(sc: &Scenario, decl: &RigDeclaration, lay_outputs: Vec<String>) -> AnalysisSettings {
    let (input, input_unit) = decl.reference.clone();
    AnalysisSettings {
        method: decl.method.clone(),
        input,
        input_unit,
        outputs: lay_outputs,
        band_hz: sc.analysis.band,
        friction: sc.analysis.friction,
        ride_comfort: decl.ride_comfort,
        scenario: sc.model.source_texts[0].0.display().to_string(),
    }
}

/// Simulates the rig's blocks and writes `path` (finished only when every block is).
/// Refused before simulating when the disk cannot hold the recording; a disk that fills
/// meanwhile is said as `no space left on <folder> (needed ~N MB, …)`.
pub fn simulate(
    sc: &Scenario,
    mech: Arc<Mechanism>,
    rig: &dyn Rig,
    path: &Path,
    opts: &RunOptions,
    progress: &(dyn Fn(Progress) + Sync),
) -> Result<SimulationStats> {
    let mut needed = 0;
    let dir = path.parent().unwrap_or(Path::new("."));
    simulate_blocks(sc, mech, rig, path, opts, progress, &mut needed).map_err(|e| {
        match output::restate_no_space(&e, dir, needed) {
            Some(r) if needed > 0 => r.into(),
            _ => e,
        }
    })
}

/// The estimated size of a run's recording [bytes]: ~30 bytes per scalar sample and ~100
/// per frame pose (zstd-compressed MCAP; the shaker run of 3 s, 27 scalars at 1 kHz and 17
/// frames at 200 Hz, is 2.9 MB against 3.5 MB estimated; docs/reliability.md).
fn recording_bytes(sc: &Scenario, decl: &RigDeclaration, lay: &Layout) -> u64 {
    let t = decl.duration_s.max(0.0);
    let scalars = t * sc.model.simulation.sample_rate * lay.setup.scalars.len() as f64;
    let poses = t * POSE_RATE_HZ * lay.setup.frames.len() as f64;
    (30.0 * scalars + 100.0 * poses).min(u64::MAX as f64 / 2.0) as u64
}

#[allow(clippy::too_many_arguments)]
fn simulate_blocks(
    sc: &Scenario,
    mech: Arc<Mechanism>,
    rig: &dyn Rig,
    path: &Path,
    opts: &RunOptions,
    progress: &(dyn Fn(Progress) + Sync),
    needed: &mut u64,
) -> Result<SimulationStats> {
    let outputs = mech
        .model
        .sensors
        .iter()
        .map(|s| format!("/accel/{}", s.name))
        .collect();
    let decl = rig.declaration(sc);
    let settings = settings(sc, &decl, outputs);
    let mut lay = layout(sc, &mech, rig, &decl, &settings, opts)?;
    let blocks = rig.blocks();
    let driven_run = (0..blocks.len()).any(|i| rig.driver(i).is_some());
    if driven_run {
        // What the drivers did is known only at the end: the analysis settings are
        // written once, then (a reader taking the first record must not find a plan).
        lay.setup
            .metadata
            .remove(carvib_analysis::ANALYSIS_METADATA);
    }
    // Refused before simulating when the disk cannot hold the recording.
    *needed = recording_bytes(sc, &decl, &lay) + OUTPUTS_MARGIN;
    output::check_space(path.parent().unwrap_or(Path::new(".")), *needed)?;
    let mut writer = RecordingWriter::create(path, &lay.setup, true)?;
    output::fault_point("simulate");
    let steps_total: usize = blocks.iter().map(|b| b.end - b.warm_start).sum();
    let done = AtomicUsize::new(0);
    let started = Instant::now();
    let ctx = BlockContext {
        mech: &mech,
        rig,
        lay: &lay,
        travel_speed_mps: decl.travel_speed_mps,
        done: &done,
        cancel: opts.cancel.as_deref(),
    };
    let report = || {
        progress(Progress {
            steps_done: done.load(Ordering::Relaxed),
            steps_total,
            elapsed_s: started.elapsed().as_secs_f64(),
            duration_s: decl.duration_s,
        })
    };
    // The first block streams to the file; later blocks spill to a temporary file next to
    // the recording (removed when done, also on an error) and are appended in order when
    // the blocks before them are written: the memory does not grow with the run.
    let spills = blocks[1..]
        .iter()
        .enumerate()
        .map(|(i, _)| Spill::create(path, i + 1, lay.setup.scalars.len(), lay.setup.frames.len()))
        .collect::<Result<Vec<_>>>()?;
    let stats = std::thread::scope(|scope| -> Result<Vec<BlockStats>> {
        let handles: Vec<_> = blocks[1..]
            .iter()
            .zip(&spills)
            .enumerate()
            .map(|(i, (b, spill))| {
                let ctx = &ctx;
                scope.spawn(move || {
                    let mut w = spill.writer()?;
                    let st = run_block(ctx, i + 1, b, &mut |s| w.write(s))?;
                    w.finish()?;
                    Ok::<_, Error>(st)
                })
            })
            .collect();
        let mut last = Instant::now();
        // Every block is marked in the recording at its first and last sample
        // (`/run/block`, and a `/run/log` line saying whether it jumps there).
        let dt = dt_of(sc);
        let marker = |i: usize, first: usize, end: Option<usize>, shift: i64| BlockMarker {
            block: i,
            blocks: blocks.len(),
            warmed_up: rig.block_warmed_up(i),
            start_s: (first as i64 + shift) as f64 * dt,
            end_s: end.map_or(f64::NAN, |e| (e as i64 + shift) as f64 * dt),
            note: rig.block_note(i),
        };
        let mut edges = Edges::default();
        let planned_end = (!driven_run).then_some(blocks[0].end);
        let m0 = marker(0, blocks[0].record_start, planned_end, 0);
        let mut all = vec![run_block(&ctx, 0, &blocks[0], &mut |s| {
            if last.elapsed() > Duration::from_millis(500) {
                last = Instant::now();
                report();
            }
            edges.sample(&mut writer, &s, &m0)?;
            write_sample(&mut writer, s)
        })?];
        if let Some(t) = edges.last {
            let m = marker(0, all[0].first_recorded, Some(all[0].end), 0);
            writer.write_block_end(t, &m)?;
        }
        // With drivers, a block may end early (or start recording late): each later block
        // is moved in time to follow the one before without a gap, by whole steps.
        let mut next_start = all[0].end as i64;
        for (h, spill) in handles.into_iter().zip(&spills) {
            while !h.is_finished() {
                std::thread::sleep(Duration::from_millis(200));
                report();
            }
            let mut st = h.join().map_err(|_| Error::Panicked)??;
            if st.driven {
                st.shift = next_start - st.first_recorded as i64;
            }
            let shift_ns = st.shift * (dt_of(sc) * 1e9).round() as i64;
            let m = marker(all.len(), st.first_recorded, Some(st.end), st.shift);
            let mut edges = Edges::default();
            spill.replay(&mut |s| {
                let s = match s {
                    Sample::Scalars(t, v) => Sample::Scalars(t.saturating_add_signed(shift_ns), v),
                    Sample::Frames(t, p) => Sample::Frames(t.saturating_add_signed(shift_ns), p),
                };
                edges.sample(&mut writer, &s, &m)?;
                write_sample(&mut writer, s)
            })?;
            if let Some(t) = edges.last {
                writer.write_block_end(t, &m)?;
            }
            next_start = st.end as i64 + st.shift;
            all.push(st);
        }
        Ok(all)
    })?;
    drop(spills);
    report();
    let driven = stats.iter().any(|s| s.driven);
    if driven {
        write_settings_after(&mut writer, sc, rig, &settings, &stats)?;
    }
    writer.finish()?;
    Ok(run_stats(sc, &decl, &lay, &stats, steps_total, started))
}

/// What the drivers did, as the analysis settings: written only at the end (not in the
/// setup), so the file has one `carvib.analysis` record.
fn write_settings_after(
    writer: &mut RecordingWriter,
    sc: &Scenario,
    rig: &dyn Rig,
    settings: &AnalysisSettings,
    stats: &[BlockStats],
) -> Result<()> {
    let runs: Vec<BlockRun> = stats
        .iter()
        .map(|s| BlockRun {
            first_recorded: s.first_recorded,
            end: s.end,
            shift: s.shift,
            report: s.report.clone(),
        })
        .collect();
    let mut done = settings.clone();
    done.method = rig.method_after(sc, &runs);
    let json = serde_json::to_string(&done).map_err(|cause| Error::Json {
        what: "the analysis settings",
        cause,
    })?;
    writer.write_metadata(
        carvib_analysis::ANALYSIS_METADATA,
        &std::collections::BTreeMap::from([("settings".to_string(), json)]),
    )?;
    Ok(())
}

/// The run's statistics from its blocks (with drivers: what the blocks simulated).
fn run_stats(
    sc: &Scenario,
    decl: &RigDeclaration,
    lay: &Layout,
    stats: &[BlockStats],
    steps_total: usize,
    started: Instant,
) -> SimulationStats {
    let driven = stats.iter().any(|s| s.driven);
    let simulated_steps: usize = stats.iter().map(|s| s.end - s.warm_start).sum();
    let samples: usize = stats.iter().map(|s| s.samples).sum();
    SimulationStats {
        duration_s: if driven {
            simulated_steps as f64 * dt_of(sc)
        } else {
            decl.duration_s
        },
        steps: if driven { simulated_steps } else { steps_total },
        blocks: stats.len(),
        stuck_fraction: lay
            .friction_names
            .iter()
            .enumerate()
            .map(|(i, n)| {
                let c: usize = stats.iter().map(|s| s.stuck[i]).sum();
                (n.clone(), c as f64 / samples.max(1) as f64)
            })
            .collect(),
        max_rotation_deg: stats.iter().map(|s| s.max_rot).fold(0.0, f64::max),
        block_reports: if driven {
            stats.iter().map(|s| s.report.clone()).collect()
        } else {
            Vec::new()
        },
        wall_s: started.elapsed().as_secs_f64(),
        channels: lay.setup.scalars.clone(),
    }
}

/// Read-only inputs of a simulation block.
struct BlockContext<'a> {
    mech: &'a Arc<Mechanism>,
    rig: &'a dyn Rig,
    lay: &'a Layout,
    /// The rig's [`RigDeclaration::travel_speed_mps`].
    travel_speed_mps: f64,
    done: &'a AtomicUsize,
    cancel: Option<&'a AtomicBool>,
}

/// One output of a block: the scalar channels or the frame poses at a time [ns].
enum Sample<'a> {
    Scalars(u64, &'a [f64]),
    Frames(u64, &'a [FramePose]),
}

#[derive(Default)]
struct BlockStats {
    stuck: Vec<usize>,
    samples: usize,
    max_rot: f64,
    /// Steps simulated: `[warm_start, end)`; the first recorded one.
    warm_start: usize,
    end: usize,
    first_recorded: usize,
    /// The block had a driver (its end and recording were data-driven).
    driven: bool,
    shift: i64,
    report: serde_json::Value,
}

fn dt_of(sc: &Scenario) -> f64 {
    sc.model.simulation.dt
}

/// The first and last sample time of a block as it is written: the start marker goes
/// in before its first sample.
#[derive(Default)]
struct Edges {
    last: Option<u64>,
}

impl Edges {
    fn sample(&mut self, w: &mut RecordingWriter, s: &Sample, m: &BlockMarker) -> Result<()> {
        let t = match s {
            Sample::Scalars(t, _) | Sample::Frames(t, _) => *t,
        };
        if self.last.is_none() {
            w.write_block_start(t, m)?;
        }
        self.last = Some(t);
        Ok(())
    }
}

fn write_sample(w: &mut RecordingWriter, s: Sample) -> Result<()> {
    match s {
        Sample::Scalars(t, v) => w.write_scalars(t, v)?,
        Sample::Frames(t, p) => w.write_frames(t, p)?,
    }
    Ok(())
}

/// The samples of one block on disk until the blocks before it are in the recording:
/// `<recording>.block<i>.spill` next to the recording, raw little-endian — per sample a
/// u64 tag (0: scalars, 1: frames), the u64 time [ns], then the scalar values or per frame
/// translation and rotation (7 f64). Written once, read back once in order, and removed
/// when dropped (after the run, on an error, on Ctrl-C, on a panic).
struct Spill {
    path: PathBuf,
    file: std::fs::File,
    n_scalars: usize,
    n_frames: usize,
}

const SPILL_SCALARS: u64 = 0;
const SPILL_FRAMES: u64 = 1;

impl Spill {
    fn create(recording: &Path, block: usize, n_scalars: usize, n_frames: usize) -> Result<Spill> {
        let mut name = recording.file_name().unwrap_or_default().to_owned();
        name.push(format!(".block{block}.spill"));
        let path = recording.with_file_name(name);
        let file = std::fs::OpenOptions::new()
            .read(true)
            .write(true)
            .create(true)
            .truncate(true)
            .open(&path)
            .map_err(crate::error::io(&path))?;
        Ok(Spill {
            path,
            file,
            n_scalars,
            n_frames,
        })
    }

    fn writer(&self) -> Result<SpillWriter<'_>> {
        let f = self
            .file
            .try_clone()
            .map_err(crate::error::io(&self.path))?;
        Ok(SpillWriter {
            spill: self,
            out: std::io::BufWriter::with_capacity(1 << 16, f),
        })
    }

    /// Hands the samples back in the order they were written.
    fn replay(&self, sink: &mut dyn FnMut(Sample) -> Result<()>) -> Result<()> {
        use std::io::{Read, Seek};
        let err = crate::error::io(&self.path);
        let mut f = &self.file;
        if let Err(e) = f.seek(std::io::SeekFrom::Start(0)) {
            return Err(err(e));
        }
        let mut r = std::io::BufReader::with_capacity(1 << 16, f);
        let mut head = [0u8; 16];
        let mut bytes = vec![0u8; 8 * self.n_scalars.max(7 * self.n_frames)];
        let mut values = vec![0.0; self.n_scalars];
        let mut poses = vec![
            FramePose {
                translation: [0.0; 3],
                rotation: [0.0; 4]
            };
            self.n_frames
        ];
        let f64_at =
            |b: &[u8], i: usize| f64::from_le_bytes(b[8 * i..8 * i + 8].try_into().unwrap());
        loop {
            // End of the file at a sample boundary: done.
            match r.read(&mut head[..1]) {
                Ok(0) => return Ok(()),
                Ok(_) => {}
                Err(e) => return Err(crate::error::io(&self.path)(e)),
            }
            r.read_exact(&mut head[1..])
                .map_err(crate::error::io(&self.path))?;
            let tag = u64::from_le_bytes(head[..8].try_into().unwrap());
            let t = u64::from_le_bytes(head[8..].try_into().unwrap());
            match tag {
                SPILL_SCALARS => {
                    let b = &mut bytes[..8 * self.n_scalars];
                    r.read_exact(b).map_err(crate::error::io(&self.path))?;
                    for (i, v) in values.iter_mut().enumerate() {
                        *v = f64_at(b, i);
                    }
                    sink(Sample::Scalars(t, &values))?;
                }
                SPILL_FRAMES => {
                    let b = &mut bytes[..56 * self.n_frames];
                    r.read_exact(b).map_err(crate::error::io(&self.path))?;
                    for (i, p) in poses.iter_mut().enumerate() {
                        p.translation = std::array::from_fn(|j| f64_at(b, 7 * i + j));
                        p.rotation = std::array::from_fn(|j| f64_at(b, 7 * i + 3 + j));
                    }
                    sink(Sample::Frames(t, &poses))?;
                }
                _ => {
                    return Err(Error::DamagedSpill {
                        path: self.path.clone(),
                        tag,
                    })
                }
            }
        }
    }
}

impl Drop for Spill {
    fn drop(&mut self) {
        let _ = std::fs::remove_file(&self.path);
    }
}

struct SpillWriter<'a> {
    spill: &'a Spill,
    out: std::io::BufWriter<std::fs::File>,
}

impl SpillWriter<'_> {
    fn write(&mut self, s: Sample) -> Result<()> {
        use std::io::Write;
        let mut put = |b: &[u8]| self.out.write_all(b);
        let r = match s {
            Sample::Scalars(t, v) => (|| {
                put(&SPILL_SCALARS.to_le_bytes())?;
                put(&t.to_le_bytes())?;
                v.iter().try_for_each(|x| put(&x.to_le_bytes()))
            })(),
            Sample::Frames(t, p) => (|| {
                put(&SPILL_FRAMES.to_le_bytes())?;
                put(&t.to_le_bytes())?;
                p.iter().try_for_each(|f| {
                    f.translation
                        .iter()
                        .chain(&f.rotation)
                        .try_for_each(|x| put(&x.to_le_bytes()))
                })
            })(),
        };
        r.map_err(crate::error::io(&self.spill.path))
    }

    fn finish(mut self) -> Result<()> {
        use std::io::Write;
        self.out.flush().map_err(crate::error::io(&self.spill.path))
    }
}

/// Simulates one block from the design position at rest, handing every output sample
/// from `record_start` on to `sink` in time order.
fn run_block(
    c: &BlockContext,
    index: usize,
    b: &Block,
    sink: &mut dyn FnMut(Sample) -> Result<()>,
) -> Result<BlockStats> {
    let mut driver = c.rig.driver(index);
    let model = &c.mech.model;
    let dt = model.simulation.dt;
    let decim = (1.0 / (dt * model.simulation.sample_rate)).round() as usize;
    let pose_every = ((1.0 / dt / POSE_RATE_HZ).round() as usize).max(1);
    let mut sim = Simulation::new(c.mech.clone())?;
    c.rig.prepare(&mut sim);
    if let Some(qd) = c.rig.initial_velocity() {
        sim.set_generalized_velocity(&qd);
    }
    let mut inputs = c.rig.initial_inputs(model);
    let nf = sim.friction_states().len();
    let mut stats = BlockStats {
        stuck: vec![0; nf],
        warm_start: b.warm_start,
        end: b.end,
        first_recorded: b.record_start,
        driven: driver.is_some(),
        ..Default::default()
    };
    let mut first_recorded = None;
    let mut values = vec![0.0; c.lay.setup.scalars.len()];
    let mut excitation = Vec::new();
    let mut post_z = Vec::new();
    let n_sensors = c.lay.n_sensors;
    let t_ns = |k: usize| ((k + 1) as f64 * dt * 1e9).round() as u64;
    for k in b.warm_start..b.end {
        if k % 1024 == 0 && c.cancel.is_some_and(|f| f.load(Ordering::Relaxed)) {
            return Err(Error::InterruptedAt {
                time_s: k as f64 * dt,
            });
        }
        // Inputs held over [t, t + dt).
        excitation.clear();
        let emit = match driver.as_mut() {
            Some(d) => {
                d.inputs(k, &sim, &mut inputs, &mut excitation);
                d.recording(k)
            }
            None => {
                c.rig.inputs(k, b, &mut inputs, &mut excitation);
                k >= b.record_start
            }
        };
        if emit && first_recorded.is_none() {
            first_recorded = Some(k);
        }
        sim.step(&inputs);
        if let Some(d) = driver.as_mut() {
            d.after_step(&sim, &mut excitation);
        }
        c.done.fetch_add(1, Ordering::Relaxed);
        let mut go_on = true;
        let sample = (k + 1) % decim == 0;
        let acc = if sample && (emit || driver.is_some()) {
            sim.sensor_accelerations()
        } else {
            Vec::new()
        };
        if let Some(d) = driver.as_mut() {
            if sample {
                go_on = d.observe(k, &acc);
            }
        }
        if emit && sample {
            values[..n_sensors].copy_from_slice(&acc);
            values[n_sensors..n_sensors + excitation.len()].copy_from_slice(&excitation);
            let mut i = n_sensors + excitation.len();
            for (fi, f) in sim.friction_states().iter().enumerate() {
                values[i] = if f.stuck { 1.0 } else { 0.0 };
                values[i + 1] = f.velocity;
                values[i + 2] = f.force;
                i += 3;
                stats.stuck[fi] += f.stuck as usize;
            }
            stats.samples += 1;
            if !values.iter().all(|v| v.is_finite()) {
                return Err(Error::Diverged {
                    time_s: (k + 1) as f64 * dt,
                });
            }
            // Sample time: the end of the step; the excitation is the value held over it.
            sink(Sample::Scalars(t_ns(k), &values))?;
        }
        // Poses from the first recorded sample on (the 3D view shows the car at once).
        if emit && ((k + 1) % pose_every == 0 || first_recorded == Some(k)) {
            let states = sim.body_states();
            // The travelling frame at the sample time (the view magnifies the motion
            // relative to it) and where this block's run started along the road.
            let v = c.travel_speed_mps;
            let travel = (-v * (k + 1) as f64 * dt, -v * b.warm_start as f64 * dt);
            // The posts at the road input held over this step (the recorded displacement).
            post_z.clear();
            post_z.extend(c.lay.post_tyres.iter().map(|&t| inputs.road[t].0));
            let poses = crate::scene::frame_poses(
                c.lay,
                model,
                states,
                travel,
                &post_z,
                &mut stats.max_rot,
            );
            sink(Sample::Frames(t_ns(k), &poses))?;
        }
        if !go_on {
            stats.end = k + 1;
            // The steps planned but not needed count as done: progress ends at 100 %.
            c.done.fetch_add(b.end - stats.end, Ordering::Relaxed);
            break;
        }
    }
    if let Some(d) = driver {
        stats.report = d.report();
        stats.first_recorded = first_recorded.unwrap_or(stats.end);
    }
    Ok(stats)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn spill_gives_back_what_was_written_and_is_removed() {
        let dir = std::env::temp_dir().join(format!("carvib-rig-spill-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let rec = dir.join("recording.mcap");
        let spill = Spill::create(&rec, 1, 3, 2).unwrap();
        let path = dir.join("recording.mcap.block1.spill");
        assert!(path.exists());
        let pose = |a: f64| FramePose {
            translation: [a, -a, 1e-300 * a],
            rotation: [0.0, a.sin(), 0.0, a.cos()],
        };
        let mut want = Vec::new();
        let mut w = spill.writer().unwrap();
        for k in 0..1000u64 {
            let v = [k as f64 * 0.1, f64::MIN_POSITIVE, -(k as f64).sqrt()];
            w.write(Sample::Scalars(k * 1000, &v)).unwrap();
            want.push(format!("s{k}{v:?}"));
            if k % 7 == 0 {
                let p = [pose(k as f64), pose(-(k as f64))];
                w.write(Sample::Frames(k * 1000, &p)).unwrap();
                want.push(format!("f{k}{:?}", p.map(|p| (p.translation, p.rotation))));
            }
        }
        w.finish().unwrap();
        let mut got = Vec::new();
        spill
            .replay(&mut |s| {
                got.push(match s {
                    Sample::Scalars(t, v) => format!("s{}{v:?}", t / 1000),
                    Sample::Frames(t, p) => format!(
                        "f{}{:?}",
                        t / 1000,
                        [
                            (p[0].translation, p[0].rotation),
                            (p[1].translation, p[1].rotation)
                        ]
                    ),
                });
                Ok(())
            })
            .unwrap();
        assert_eq!(got, want);
        drop(spill);
        assert!(!path.exists(), "removed when dropped");
        // Also when the block fails before it is replayed.
        let spill = Spill::create(&rec, 2, 1, 0).unwrap();
        let mut w = spill.writer().unwrap();
        w.write(Sample::Scalars(1, &[1.0])).unwrap();
        drop(w);
        drop(spill);
        assert!(!dir.join("recording.mcap.block2.spill").exists());
        let _ = std::fs::remove_dir_all(&dir);
    }
}
