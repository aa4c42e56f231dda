//! `carvib run`: simulate a scenario on its rig, record the MCAP, compute FRFs, report.
//!
//! Rigs drive the vehicle from outside (the car does not know which rig it stands on):
//! the shaker is a point force, the hydropuls posts move the road under the tyres.

use anyhow::{bail, Context};
use carvib_mech::linear::FrictionMode;
use carvib_mech::Mechanism;
use carvib_model::{Rig, Scenario, Shape};
use carvib_record::{
    Attachment, FrameDef, FramePose, RecordingSetup, RecordingWriter, ScalarChannel, ShapeKind,
};
use carvib_sim::{Inputs, Simulation};
use clap::Args;
use std::collections::BTreeMap;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::Instant;

#[derive(Args)]
pub struct RunArgs {
    /// Scenario file (TOML), e.g. scenes/shaker.toml.
    pub scenario: PathBuf,
    /// Output directory (default: recordings/<scenario name>).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Replace the outputs of an earlier run in the output directory.
    #[arg(long)]
    pub overwrite: bool,
    /// Override the simulated duration [s] (broadband rigs).
    #[arg(long)]
    pub duration: Option<f64>,
    /// Override the seed of the random excitation.
    #[arg(long)]
    pub seed: Option<u64>,
    /// Magnification of displacements in the 3D view (default from the scenario).
    #[arg(long)]
    pub magnification: Option<f64>,
    /// No progress output.
    #[arg(long, short)]
    pub quiet: bool,
}

/// Rate of the 3D poses in the recording [Hz]: ~7 poses per cycle at 30 Hz.
const POSE_RATE_HZ: f64 = 200.0;

/// One measured step of a stepped sine.
#[derive(serde::Serialize, Clone, Copy)]
struct Step {
    frequency_hz: f64,
    start_s: f64,
    measure_start_s: f64,
    measure_end_s: f64,
}

fn stepped_schedule(h: &carvib_model::Hydropuls, t0: f64) -> Vec<Step> {
    let mut steps = Vec::new();
    let n = ((h.stop_hz - h.start_hz) / h.step_hz + 1e-9).floor() as usize + 1;
    let mut t = t0;
    for i in 0..n {
        let f = h.start_hz + i as f64 * h.step_hz;
        let settle = h.settle_s.max(h.settle_cycles / f);
        // Whole cycles: at least measure_cycles and at least measure_s long.
        let cycles = h.measure_cycles.max((h.measure_s * f).ceil()).ceil();
        let measure = cycles / f;
        steps.push(Step {
            frequency_hz: f,
            start_s: t,
            measure_start_s: t + settle,
            measure_end_s: t + settle + measure,
        });
        t += settle + measure;
    }
    steps
}

/// Duration of a broadband run: settling plus enough data for the requested averages of
/// segments 1/resolution long at the given overlap.
pub fn broadband_duration(sc: &Scenario) -> f64 {
    let seg = 1.0 / sc.analysis.resolution_hz;
    let n = sc.analysis.averages as f64;
    sc.settle_s + seg * (1.0 + (n - 1.0) * (1.0 - sc.analysis.overlap)) + 0.01
}

pub fn run(a: RunArgs) -> anyhow::Result<()> {
    let mut sc = carvib_model::load_scenario(&a.scenario)?;
    if let Some(s) = a.seed {
        sc.seed = s;
    }
    if let Some(m) = a.magnification {
        sc.magnification = m;
    }
    if let (Some(d), Rig::Shaker(_)) = (a.duration, &sc.rig) {
        // A shorter run than the analysis asks for: keep the averages, coarsen the resolution.
        if d <= sc.settle_s {
            sc.settle_s = 0.25 * d;
        }
        let n = sc.analysis.averages as f64;
        let need = (1.0 + (n - 1.0) * (1.0 - sc.analysis.overlap)) / (d - sc.settle_s);
        if need > sc.analysis.resolution_hz {
            eprintln!("note: --duration {d} s: FRF resolution coarsened from {} Hz to {need:.3} Hz to keep {} averages", sc.analysis.resolution_hz, sc.analysis.averages);
            sc.analysis.resolution_hz = need * 1.0001;
        }
    }
    if a.duration.is_some() && matches!(sc.rig, Rig::Hydropuls(_)) {
        bail!("--duration applies to broadband (shaker) runs; a stepped sine's length follows its [hydropuls] schedule (start, stop, step, settle/measure times)");
    }
    if matches!(sc.rig, Rig::None) {
        bail!(
            "{}: no rig: a scenario needs a [shaker] or a [hydropuls] section",
            a.scenario.display()
        );
    }
    let stem = a
        .scenario
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "run".into());
    let out = a
        .out
        .clone()
        .unwrap_or_else(|| PathBuf::from("recordings").join(&stem));
    std::fs::create_dir_all(&out).with_context(|| format!("cannot create {}", out.display()))?;
    let mcap = out.join("recording.mcap");
    if mcap.exists() && !a.overwrite {
        bail!(
            "{}: exists (an earlier run); pass --overwrite or choose another --out",
            mcap.display()
        );
    }
    let wall = Instant::now();
    let mech = Arc::new(
        Mechanism::new(&sc.model)
            .with_context(|| format!("{}: cannot assemble the model", a.scenario.display()))?,
    );
    let stats = simulate(&sc, mech.clone(), &mcap, a.duration, a.overwrite, a.quiet)?;
    let t_sim = wall.elapsed().as_secs_f64();
    let rec = carvib_record::read_recording(&mcap, None)?;
    let t0 = Instant::now();
    let analysis = crate::analysis::analyse_recording(&rec, &out, a.overwrite)?;
    let t_frf = t0.elapsed().as_secs_f64();
    // Linear reference with the friction state the rig produces.
    let friction: FrictionMode = sc.analysis.friction.parse().map_err(anyhow::Error::msg)?;
    let lin = mech.linearize(friction);
    let modes = mech.modes(&lin);
    let report = report_markdown(
        &sc,
        &a.scenario,
        &stats,
        &analysis,
        &modes,
        friction,
        t_sim,
        t_frf,
    );
    let report_path = out.join("report.md");
    write_new(&report_path, report.as_bytes(), a.overwrite)?;
    println!(
        "{}: simulated {:.1} s in {:.1} s wall ({:.3} s/s), FRFs in {:.2} s",
        sc.name,
        stats.duration,
        t_sim,
        t_sim / stats.duration,
        t_frf
    );
    for (name, frac) in &stats.stuck_fraction {
        println!("  friction {name}: stuck {:.1} % of the time", 100.0 * frac);
    }
    println!("  recording {}", mcap.display());
    println!("  report    {}", report_path.display());
    Ok(())
}

fn write_new(path: &Path, data: &[u8], overwrite: bool) -> anyhow::Result<()> {
    if path.exists() && !overwrite {
        bail!("{}: exists; pass --overwrite to replace it", path.display());
    }
    std::fs::write(path, data).with_context(|| format!("cannot write {}", path.display()))
}

pub struct RunStats {
    pub duration: f64,
    /// Solver steps taken.
    pub steps: usize,
    /// Per friction DOF: name and fraction of samples stuck.
    pub stuck_fraction: Vec<(String, f64)>,
    pub max_rotation_deg: f64,
}

fn shape_kind(s: &Shape) -> ShapeKind {
    match s {
        Shape::Box(v) | Shape::Plate(v) => ShapeKind::Cuboid { size: *v },
        Shape::Cylinder { diameter, width } => ShapeKind::Cylinder {
            diameter: *diameter,
            width: *width,
        },
    }
}

fn simulate(
    sc: &Scenario,
    mech: Arc<Mechanism>,
    path: &Path,
    duration: Option<f64>,
    overwrite: bool,
    quiet: bool,
) -> anyhow::Result<RunStats> {
    let model = &mech.model;
    let dt = model.simulation.dt;
    let fs_sim = 1.0 / dt;
    let decim = (1.0 / (dt * model.simulation.sample_rate)).round() as usize;
    let pose_every = ((fs_sim / POSE_RATE_HZ).round() as usize).max(1);
    // Excitation.
    let two_cores = std::thread::available_parallelism()
        .map(|n| n.get())
        .unwrap_or(1)
        > 1;
    // A broadband run on two cores: two independent records (each from rest, each with
    // its own settling), half of the Welch averages each; the analysis averages their
    // spectra. `shaker_blocks` holds the sample index where the second record starts.
    let mut shaker_split: Option<usize> = None;
    let (duration, steps) = match &sc.rig {
        Rig::Shaker(_) => match duration.or(sc.duration_s) {
            Some(d) => (d, Vec::new()),
            None if two_cores && sc.analysis.averages >= 2 => {
                let n = sc.analysis.averages;
                let seg = 1.0 / sc.analysis.resolution_hz;
                let len = |na: usize| {
                    sc.settle_s
                        + seg * (1.0 + (na as f64 - 1.0) * (1.0 - sc.analysis.overlap))
                        + 0.01
                };
                let (da, db) = (len(n.div_ceil(2)), len(n / 2));
                shaker_split = Some((da / dt).round() as usize);
                (da + db, Vec::new())
            }
            None => (broadband_duration(sc), Vec::new()),
        },
        Rig::Hydropuls(h) => {
            let steps = stepped_schedule(h, 0.0);
            (steps.last().map(|s| s.measure_end_s).unwrap_or(0.0), steps)
        }
        Rig::None => unreachable!(),
    };
    let nsteps = (duration / dt).round() as usize;
    let noise = match &sc.rig {
        Rig::Shaker(s) => carvib_signal::band_limited_noise(
            nsteps.max(2),
            fs_sim,
            &carvib_signal::NoiseOptions {
                f_lo_hz: s.band[0],
                f_hi_hz: s.band[1],
                rms: s.rms,
                seed: sc.seed,
            },
        )?,
        _ => Vec::new(),
    };
    // Channels.
    let mut scalars: Vec<ScalarChannel> = model
        .sensors
        .iter()
        .map(|s| ScalarChannel {
            topic: format!("/accel/{}", s.name),
            unit: "m/s^2".into(),
            description: format!(
                "accelerometer on {} at ({}, {}, {}) along body-fixed ({:.3}, {:.3}, {:.3})",
                model.bodies[s.body].name,
                s.point.x,
                s.point.y,
                s.point.z,
                s.axis.x,
                s.axis.y,
                s.axis.z
            ),
        })
        .collect();
    let n_sensors = scalars.len();
    let (input_topic, input_unit) = match &sc.rig {
        Rig::Shaker(s) => {
            scalars.push(ScalarChannel {
                topic: "/excitation/shaker_force".into(),
                unit: "N".into(),
                description: format!(
                    "shaker force on {} along its axis",
                    model.bodies[s.body].name
                ),
            });
            ("/excitation/shaker_force", "N")
        }
        Rig::Hydropuls(h) => {
            for (ti, side) in [(h.left, "left"), (h.right, "right")] {
                let t = &model.tyres[ti].name;
                scalars.push(ScalarChannel {
                    topic: format!("/excitation/post_{t}_displacement"),
                    unit: "m".into(),
                    description: format!("{side} post under tyre {t}"),
                });
                scalars.push(ScalarChannel {
                    topic: format!("/excitation/post_{t}_acceleration"),
                    unit: "m/s^2".into(),
                    description: format!("{side} post under tyre {t}"),
                });
            }
            scalars.push(ScalarChannel {
                topic: "/excitation/post_acceleration".into(),
                unit: "m/s^2".into(),
                description: "left post acceleration (FRF reference)".into(),
            });
            ("/excitation/post_acceleration", "m/s^2")
        }
        Rig::None => unreachable!(),
    };
    let friction_names: Vec<String> = {
        let sim_dofs: Vec<usize> = (0..mech.dofs.len())
            .filter(|&d| mech.dofs[d].friction.is_some())
            .collect();
        sim_dofs
            .iter()
            .map(|&d| model.joints[mech.dofs[d].joint.unwrap()].name.clone())
            .collect()
    };
    for n in &friction_names {
        scalars.push(ScalarChannel {
            topic: format!("/friction/{n}/stuck"),
            unit: "1".into(),
            description: "1 = stuck, 0 = sliding".into(),
        });
        scalars.push(ScalarChannel {
            topic: format!("/friction/{n}/velocity"),
            unit: "m/s".into(),
            description: "slider relative velocity".into(),
        });
        scalars.push(ScalarChannel {
            topic: format!("/friction/{n}/force"),
            unit: "N".into(),
            description: "friction force on the hub (estimated)".into(),
        });
    }
    let frames: Vec<FrameDef> = model
        .bodies
        .iter()
        .filter(|b| !b.massless)
        .map(|b| FrameDef { id: b.name.clone() })
        .collect();
    let frame_bodies: Vec<usize> = (0..model.bodies.len())
        .filter(|&b| !model.bodies[b].massless)
        .collect();
    let colors = [
        [0.55, 0.6, 0.7, 0.8],
        [0.8, 0.3, 0.2, 0.9],
        [0.3, 0.6, 0.9, 0.5],
        [0.15, 0.15, 0.15, 1.0],
    ];
    let shapes = model
        .bodies
        .iter()
        .filter_map(|b| {
            b.shape.as_ref().map(|s| carvib_record::Shape {
                frame: b.name.clone(),
                kind: shape_kind(s),
                offset: [0.0; 3],
                rotation: {
                    let q = nalgebra::UnitQuaternion::from_scaled_axis(b.shape_rotation);
                    [q.i, q.j, q.k, q.w]
                },
                color: match s {
                    Shape::Box(_) if b.name.contains("engine") => colors[1],
                    Shape::Box(_) => colors[0],
                    Shape::Plate(_) => colors[2],
                    Shape::Cylinder { .. } => colors[3],
                },
            })
        })
        .collect();
    let mut metadata = BTreeMap::new();
    let s = &model.simulation;
    metadata.insert(
        "carvib".to_string(),
        BTreeMap::from([
            ("version".to_string(), env!("CARGO_PKG_VERSION").to_string()),
            ("scenario".to_string(), sc.name.clone()),
            ("model".to_string(), model.name.clone()),
            ("seed".to_string(), sc.seed.to_string()),
            ("dt_s".to_string(), s.dt.to_string()),
            ("substeps".to_string(), s.substeps.to_string()),
            ("sample_rate_hz".to_string(), s.sample_rate.to_string()),
            ("magnification".to_string(), sc.magnification.to_string()),
            (
                "integrator".to_string(),
                "rapier3d-f64 multibody, symplectic Euler (implicit spring damping compensated)"
                    .to_string(),
            ),
        ]),
    );
    metadata.insert(
        "carvib.sensors".to_string(),
        model
            .sensors
            .iter()
            .map(|s| {
                (
                    s.name.clone(),
                    format!(
                        "body={} point=[{}, {}, {}] axis=[{:.4}, {:.4}, {:.4}] unit=m/s^2",
                        model.bodies[s.body].name,
                        s.point.x,
                        s.point.y,
                        s.point.z,
                        s.axis.x,
                        s.axis.y,
                        s.axis.z
                    ),
                )
            })
            .collect(),
    );
    let mut files = BTreeMap::new();
    for (p, text) in &model.source_texts {
        files.insert(p.display().to_string(), text.clone());
    }
    metadata.insert("carvib.scene".to_string(), files);
    let (band_lo, band_hi) = (sc.analysis.band[0], sc.analysis.band[1]);
    let mut an = BTreeMap::from([
        (
            "kind".to_string(),
            if steps.is_empty() {
                "broadband"
            } else {
                "stepped_sine"
            }
            .to_string(),
        ),
        ("input".to_string(), input_topic.to_string()),
        ("input_unit".to_string(), input_unit.to_string()),
        (
            "outputs".to_string(),
            scalars[..n_sensors]
                .iter()
                .map(|c| c.topic.clone())
                .collect::<Vec<_>>()
                .join(","),
        ),
        (
            "resolution_hz".to_string(),
            sc.analysis.resolution_hz.to_string(),
        ),
        ("averages".to_string(), sc.analysis.averages.to_string()),
        ("overlap".to_string(), sc.analysis.overlap.to_string()),
        ("window".to_string(), sc.analysis.window.clone()),
        ("estimator".to_string(), sc.analysis.estimator.clone()),
        ("band_hz".to_string(), format!("{band_lo},{band_hi}")),
        ("settle_s".to_string(), sc.settle_s.to_string()),
        ("friction".to_string(), sc.analysis.friction.clone()),
        (
            "scenario".to_string(),
            sc.model.source_texts[0].0.display().to_string(),
        ),
    ]);
    if !steps.is_empty() {
        an.insert("steps".to_string(), serde_json::to_string(&steps)?);
    }
    if let Some(k) = shaker_split {
        // Independent records [start, end) in seconds from the first sample's time base.
        let t_split = k as f64 * dt;
        an.insert(
            "blocks".to_string(),
            serde_json::to_string(&[[0.0, t_split], [t_split, duration]])?,
        );
    }
    metadata.insert("carvib.analysis".to_string(), an);
    let mut attachments: Vec<Attachment> = model
        .source_texts
        .iter()
        .map(|(p, t)| Attachment {
            name: p.display().to_string(),
            media_type: "application/toml".into(),
            data: t.as_bytes().to_vec(),
        })
        .collect();
    let mut seen = std::collections::BTreeSet::new();
    for t in &model.tyres {
        if seen.insert(t.property_file.clone()) {
            if let Ok(d) = std::fs::read(&t.property_file) {
                attachments.push(Attachment {
                    name: t.property_file.display().to_string(),
                    media_type: "text/plain".into(),
                    data: d,
                });
            }
        }
    }
    let setup = RecordingSetup {
        scalars,
        frames,
        shapes,
        metadata,
        attachments,
    };
    let mut writer = RecordingWriter::create(path, &setup, overwrite)?;

    // Phase-continuous stepped sine: each step continues the phase of the previous one,
    // so the posts' displacement and velocity stay continuous and a new step does not
    // kick the lightly damped rigid-body modes.
    let mut phases = Vec::with_capacity(steps.len());
    let mut phi = 0.0;
    for st in &steps {
        phases.push(phi);
        phi = (phi
            + 2.0 * std::f64::consts::PI * st.frequency_hz * (st.measure_end_s - st.start_s))
            % (2.0 * std::f64::consts::PI);
    }
    let ctx = BlockContext {
        sc,
        mech: &mech,
        noise: &noise,
        steps: &steps,
        phases: &phases,
        n_sensors,
        n_values: setup.scalars.len(),
        decim,
        pose_every,
        frame_bodies: &frame_bodies,
    };
    // Independent blocks on both cores: the stepped sine splits into two halves of its
    // steps; the second starts from the design position at rest and settles within its
    // first step like any step. The first block streams to the file; the second is held
    // in memory (one half of the run) and appended when the first is done.
    let split = if let Some(k) = shaker_split {
        Some((k, k))
    } else if steps.len() >= 8 && two_cores {
        // The second block starts one step early (a warm-up step whose output is
        // discarded) so its start from rest has died out before its first recorded step.
        let mid = steps.len() / 2;
        Some((
            (steps[mid - 1].start_s / dt).round() as usize,
            (steps[mid].start_s / dt).round() as usize,
        ))
    } else {
        None
    };
    let started = Instant::now();
    let (first, second) = std::thread::scope(
        |scope| -> anyhow::Result<(BlockStats, Option<BlockStats>)> {
            let handle = split.map(|(k_warm, k0)| {
                let ctx = &ctx;
                scope.spawn(move || {
                    let mut buf: Vec<Sample> = Vec::new();
                    let st = run_block(
                        ctx,
                        k_warm,
                        k0,
                        nsteps,
                        &mut |smp| {
                            buf.push(smp);
                            Ok(())
                        },
                        None,
                    )?;
                    Ok::<_, anyhow::Error>((st, buf))
                })
            });
            let k_end = split.map(|s| s.1).unwrap_or(nsteps);
            let progress = if quiet {
                None
            } else {
                Some((started, nsteps, duration))
            };
            let st1 = run_block(
                &ctx,
                0,
                0,
                k_end,
                &mut |smp| write_sample(&mut writer, smp),
                progress,
            )?;
            let st2 = match handle {
                Some(h) => {
                    let (st2, buf) = h
                        .join()
                        .map_err(|_| anyhow::anyhow!("simulation thread panicked"))??;
                    for smp in buf {
                        write_sample(&mut writer, smp)?;
                    }
                    Some(st2)
                }
                None => None,
            };
            Ok((st1, st2))
        },
    )?;
    if !quiet {
        eprintln!(
            "\r  simulated {duration:.1} s in {:.1} s ({} thread{}){:30}",
            started.elapsed().as_secs_f64(),
            if split.is_some() { 2 } else { 1 },
            if split.is_some() { "s" } else { "" },
            ""
        );
    }
    let mut total = first;
    if let Some(s2) = second {
        total.samples += s2.samples;
        total.max_rot = total.max_rot.max(s2.max_rot);
        for (a, b) in total.stuck.iter_mut().zip(&s2.stuck) {
            *a += b;
        }
    }
    let (stuck_count, samples, max_rot) = (total.stuck, total.samples, total.max_rot);
    writer.finish()?;
    Ok(RunStats {
        duration,
        steps: nsteps,
        stuck_fraction: friction_names
            .iter()
            .zip(&stuck_count)
            .map(|(n, &c)| (n.clone(), c as f64 / samples.max(1) as f64))
            .collect(),
        max_rotation_deg: max_rot,
    })
}

#[allow(clippy::too_many_arguments)]
fn report_markdown(
    sc: &Scenario,
    path: &Path,
    stats: &RunStats,
    an: &crate::analysis::AnalysisOutput,
    modes: &[carvib_mech::linear::Mode],
    friction: FrictionMode,
    t_sim: f64,
    t_frf: f64,
) -> String {
    let mut s = String::new();
    s += &format!("# {} — carvib test report\n\n", sc.name);
    s += &format!(
        "Scenario `{}`, model *{}*, seed {}.\n\n",
        path.display(),
        sc.model.name,
        sc.seed
    );
    let m = &sc.model.simulation;
    s += &format!("Simulated {:.1} s ({} steps) at dt = {} s ({} substep), {} Hz output: {:.1} s wall ({:.3} s per simulated s); FRFs in {:.2} s.\n\n", stats.duration, stats.steps, m.dt, m.substeps, m.sample_rate, t_sim, t_sim / stats.duration, t_frf);
    s += &format!(
        "Largest body rotation from the design position: {:.4} deg.\n\n",
        stats.max_rotation_deg
    );
    if !stats.stuck_fraction.is_empty() {
        s += "## Suspension friction\n\n| strut | time stuck |\n|---|---|\n";
        for (n, f) in &stats.stuck_fraction {
            s += &format!("| {n} | {:.1} % |\n", 100.0 * f);
        }
        s += "\n";
    }
    s += &format!("## Resonances\n\nPlots: `bode.svg`, `imag.svg`{}; data: `frf.json`, `frf.csv`, `resonances.json`.\n\n", if matches!(sc.rig, Rig::Shaker(_)) { ", `coherence.svg`" } else { "" });
    s += &an.resonances_markdown;
    s += &format!("\n## Linear modes ({:?} friction), `carvib modes`\n\n| mode | f [Hz] | ζ [%] | label |\n|---|---|---|---|\n", friction);
    for (i, md) in modes.iter().enumerate().filter(|(_, m)| {
        m.frequency_hz >= sc.analysis.band[0] && m.frequency_hz <= sc.analysis.band[1]
    }) {
        s += &format!(
            "| {} | {:.3} | {:.2} | {} |\n",
            i + 1,
            md.frequency_hz,
            100.0 * md.damping_ratio,
            md.label
        );
    }
    s
}

/// Read-only inputs of a simulation block.
struct BlockContext<'a> {
    sc: &'a Scenario,
    mech: &'a Arc<Mechanism>,
    noise: &'a [f64],
    steps: &'a [Step],
    phases: &'a [f64],
    n_sensors: usize,
    n_values: usize,
    decim: usize,
    pose_every: usize,
    frame_bodies: &'a [usize],
}

enum Sample {
    Scalars(u64, Vec<f64>),
    Frames(u64, Vec<FramePose>),
}

#[derive(Default)]
struct BlockStats {
    stuck: Vec<usize>,
    samples: usize,
    max_rot: f64,
}

fn write_sample(w: &mut RecordingWriter, s: Sample) -> anyhow::Result<()> {
    match s {
        Sample::Scalars(t, v) => w.write_scalars(t, &v)?,
        Sample::Frames(t, p) => w.write_frames(t, &p)?,
    }
    Ok(())
}

/// Simulates steps [k_start, k1) from the design position at rest, handing every output
/// sample from step k0 on to `sink` in time order (steps before k0 are a warm-up).
fn run_block(
    c: &BlockContext,
    k_start: usize,
    k0: usize,
    k1: usize,
    sink: &mut dyn FnMut(Sample) -> anyhow::Result<()>,
    progress: Option<(Instant, usize, f64)>,
) -> anyhow::Result<BlockStats> {
    let sc = c.sc;
    let model = &c.mech.model;
    let dt = model.simulation.dt;
    let mut sim = Simulation::new(c.mech.clone()).map_err(|e| anyhow::anyhow!("{e}"))?;
    let mut inputs = Inputs::default();
    if matches!(sc.rig, Rig::Hydropuls(_)) {
        inputs.road = vec![(0.0, 0.0); model.tyres.len()];
    }
    let nf = sim.friction_states().len();
    let mut stats = BlockStats {
        stuck: vec![0; nf],
        ..Default::default()
    };
    let mut values = vec![0.0; c.n_values];
    let mut last_print = Instant::now();
    let mut step_idx = 0usize;
    let mut excitation = Vec::new();
    for k in k_start..k1 {
        let t = k as f64 * dt;
        let emit = k >= k0;
        // Inputs held over [t, t + dt).
        excitation.clear();
        match &sc.rig {
            Rig::Shaker(s) => {
                let f = c.noise[k];
                inputs.point_forces = vec![(s.body, s.point, s.axis.into_inner() * f)];
                excitation.push(f);
            }
            Rig::Hydropuls(h) => {
                while step_idx + 1 < c.steps.len() && t >= c.steps[step_idx + 1].start_s - 1e-12 {
                    step_idx += 1;
                }
                let st = c.steps[step_idx];
                let w = 2.0 * std::f64::consts::PI * st.frequency_hz;
                // Mid-step value: the held road input is then second-order accurate.
                let arg = w * (t + 0.5 * dt - st.start_s) + c.phases[step_idx];
                let (z, zd, zdd) = (
                    h.amplitude * arg.sin(),
                    h.amplitude * w * arg.cos(),
                    -h.amplitude * w * w * arg.sin(),
                );
                inputs.road[h.left] = (z, zd);
                inputs.road[h.right] = (-z, -zd);
                excitation.extend_from_slice(&[z, zdd, -z, -zdd, zdd]);
            }
            Rig::None => unreachable!(),
        }
        sim.step(&inputs);
        if emit && (k + 1) % c.decim == 0 {
            let acc = sim.sensor_accelerations();
            values[..c.n_sensors].copy_from_slice(&acc);
            let mut i = c.n_sensors;
            for e in &excitation {
                values[i] = *e;
                i += 1;
            }
            for (fi, f) in sim.friction_states().iter().enumerate() {
                values[i] = if f.stuck { 1.0 } else { 0.0 };
                values[i + 1] = f.velocity;
                values[i + 2] = f.force;
                i += 3;
                if f.stuck {
                    stats.stuck[fi] += 1;
                }
            }
            stats.samples += 1;
            if !values.iter().all(|v| v.is_finite()) {
                bail!("the simulation diverged at t = {:.4} s (non-finite sensor values); the recording was not finished", (k + 1) as f64 * dt);
            }
            // Sample time: the end of the step; the excitation is the value held over it.
            sink(Sample::Scalars(
                ((k + 1) as f64 * dt * 1e9).round() as u64,
                values.clone(),
            ))?;
        }
        // Poses from the first recorded sample on (the 3D view shows the car at once).
        if emit && ((k + 1) % c.pose_every == 0 || k == k0) {
            let states = sim.body_states();
            let poses: Vec<FramePose> = c
                .frame_bodies
                .iter()
                .map(|&b| {
                    let st = &states[b];
                    let cog = model.bodies[b].cog;
                    let p = cog + sc.magnification * (st.position - cog);
                    let rv = st.rotation.scaled_axis();
                    stats.max_rot = stats.max_rot.max(rv.norm().to_degrees());
                    let r = nalgebra::UnitQuaternion::from_scaled_axis(rv * sc.magnification);
                    FramePose {
                        translation: [p.x, p.y, p.z],
                        rotation: [r.i, r.j, r.k, r.w],
                    }
                })
                .collect();
            sink(Sample::Frames(
                (((k + 1) as f64) * dt * 1e9).round() as u64,
                poses,
            ))?;
        }
        if let Some((started, nsteps, duration)) = progress {
            if last_print.elapsed().as_secs_f64() > 0.5 {
                last_print = Instant::now();
                let frac = (k + 1) as f64 / nsteps as f64;
                let el = started.elapsed().as_secs_f64();
                eprint!(
                    "\r  simulating {:5.1} % ({:.1}/{:.1} s simulated, {:.0} s left)   ",
                    100.0 * frac,
                    (k + 1) as f64 * dt,
                    duration,
                    (el / frac - el).max(0.0)
                );
                let _ = std::io::stderr().flush();
            }
        }
    }
    Ok(stats)
}
