//! The four-post rig: a displacement post under each tyre, driven by a stepped sine with
//! a phase per post (the hydropuls test is its two-post, out-of-phase case), an ISO 8608
//! random road at a speed, or a measured displacement table.
use crate::driven::{AdaptiveSine, MultisinePlan, SteadyWatch};
use crate::rig::split_blocks;
use crate::view::ViewKind;
use crate::{Block, Error, NoLinearInput, Result, Rig, RigDeclaration, RigOptions};
use crate::{BlockDriver, BlockRun};
use carvib_analysis::Method;
use carvib_mech::frf::FrfInput;
use carvib_model::{AdaptiveSettle, FourPost, Model, PostDrive, Scenario, Tracks};
use carvib_record::ScalarChannel;
use carvib_signal::road::{
    generate_road, RoadClass, RoadOptions, RoadProfile, Track, TrackCoupling,
};
use carvib_signal::SineStep;
use carvib_sim::Inputs;
use std::f64::consts::PI;

/// Spatial sample spacing of generated road profiles [m] (≥ 17 samples per wavelength at
/// ISO 8608's shortest, 0.35 m, so linear interpolation loses < 2 % amplitude there).
const ROAD_DX_M: f64 = 0.02;

pub struct FourPostRig {
    drive: Drive,
    /// Driven tyres, in channel order.
    posts: Vec<usize>,
    /// Tyre names of the model (channel topics).
    names: Vec<String>,
    n_tyres: usize,
    dt: f64,
    duration_s: f64,
    blocks: Vec<Block>,
    /// Settling at the start of each block: the road/table input is faded in over it.
    settle_s: f64,
    level: f64,
    description: String,
    n_sensors: usize,
}

/// The ISO 8608 profile of a road test (the four-post rig's and the drive's: the same
/// options give both the same road): spacing [`ROAD_DX_M`], `length_m` long; identical
/// tracks are generated independent and read from one track by the rig.
pub(crate) fn iso8608_profile(
    class: RoadClass,
    tracks: Tracks,
    band_cycles_per_m: [f64; 2],
    track_width_m: f64,
    length_m: f64,
    seed: u64,
) -> Result<RoadProfile> {
    let coupling = match tracks {
        Tracks::Independent | Tracks::Identical => TrackCoupling::Independent,
        Tracks::Coherent => TrackCoupling::Isotropic { track_width_m },
    };
    Ok(generate_road(&RoadOptions {
        class,
        length_m,
        dx_m: ROAD_DX_M,
        n_lo: band_cycles_per_m[0],
        n_hi: band_cycles_per_m[1],
        coupling,
        seed,
    })?)
}

/// The first step of the second block on two cores: half the steps for the fixed
/// schedule (as always); for the adaptive one the step that halves the sum of the steps'
/// shortest adaptive durations (two blocks of half the measure window), so that the two
/// blocks take about the same time (the adaptive steps are shortest at high frequencies).
fn split_step(steps: &[SineStep], adaptive: bool) -> usize {
    if !adaptive {
        return steps.len() / 2;
    }
    let d: Vec<f64> = steps
        .iter()
        .map(|s| (2 * s.measure_cycles.div_ceil(2)) as f64 / s.frequency_hz)
        .collect();
    let total: f64 = d.iter().sum();
    let mut acc = 0.0;
    for (i, x) in d.iter().enumerate() {
        acc += x;
        if acc >= 0.5 * total {
            return (i + 1).clamp(2, steps.len() - 1);
        }
    }
    steps.len() / 2
}

/// Blocks of an adaptive stepped sine: split where the fixed schedule splits, each long
/// enough for every step at its longest (the driver ends it when its last step is
/// measured).
fn adaptive_blocks(
    steps: &[SineStep],
    a: &AdaptiveSettle,
    dt: f64,
    split: Option<(usize, usize)>,
) -> Vec<Block> {
    let longest = |r: std::ops::Range<usize>| -> f64 {
        steps[r]
            .iter()
            .map(|s| {
                a.max_settle_s
                    + (a.block_periods as f64 + 2.0 * s.measure_cycles as f64 + 2.0)
                        / s.frequency_hz
            })
            .sum()
    };
    let steps_of = |t: f64| (t / dt).ceil() as usize + 1;
    match split {
        Some((k_warm, _)) => {
            let mid = split_step(steps, true);
            let e0 = steps_of(longest(0..mid));
            vec![
                Block {
                    warm_start: 0,
                    record_start: 0,
                    end: e0,
                },
                Block {
                    warm_start: k_warm,
                    record_start: k_warm,
                    end: k_warm + steps_of(longest(mid - 1..steps.len())),
                },
            ]
        }
        None => vec![Block {
            warm_start: 0,
            record_start: 0,
            end: steps_of(longest(0..steps.len())),
        }],
    }
}

enum Drive {
    Sine {
        amplitude: f64,
        /// Per post: (cos φ, sin φ), exact for multiples of 90° so that 180° is exactly a
        /// sign change (the two-post hydropuls results stay bit-identical).
        phases: Vec<(f64, f64)>,
        steps: Vec<SineStep>,
        /// Data-driven settling (the fixed `steps` give the frequencies, measure cycles
        /// and the split of the blocks).
        adaptive: Option<AdaptiveSettle>,
    },
    /// The posts move one multisine (per realisation), each with its sign (0° or 180°):
    /// per realisation the displacement, velocity and acceleration at mid-step.
    Multisine {
        plan: MultisinePlan,
        signs: Vec<f64>,
        zs: Vec<[Vec<f64>; 3]>,
    },
    /// Height of each post as a function of time.
    Signal(Box<dyn Fn(usize, f64) -> f64 + Send + Sync>),
}

fn exact_sin_cos(deg: f64) -> (f64, f64) {
    let q = deg / 90.0;
    if q == q.round() {
        match (q as i64).rem_euclid(4) {
            0 => (0.0, 1.0),
            1 => (1.0, 0.0),
            2 => (0.0, -1.0),
            _ => (-1.0, 0.0),
        }
    } else {
        deg.to_radians().sin_cos()
    }
}

/// A post drive prepared for one run: the drive, the tyres on moving posts, the run's
/// length [s], its split into two blocks (warm-up start, record start) and the rig's
/// description.
type PreparedDrive = (Drive, Vec<usize>, f64, Option<(usize, usize)>, String);

/// `PostDrive::Multisine`: posts in or out of phase, one periodic multisine.
fn multisine_drive(
    sc: &Scenario,
    opts: &RigOptions,
    names: &[String],
    posts: &[carvib_model::SinePost],
    spec: &carvib_model::MultisineSpec,
) -> Result<PreparedDrive> {
    let model = &sc.model;
    let dt = sc.model.simulation.dt;
    let mut signs = Vec::new();
    for p in posts {
        let (s, c) = exact_sin_cos(p.phase_deg);
        if s != 0.0 {
            return Err(Error::RigSetting { key: "four_post.multisine", message: format!(
                "four_post.multisine: the post under {} has phase {}°; a multisine drive takes 0° or 180° (in or out of phase)",
                names[p.tyre], p.phase_deg
            ) });
        }
        signs.push(c);
    }
    let plan = MultisinePlan::new(spec, dt, model.simulation.sample_rate, sc.seed, opts.level)?;
    let zs = plan
        .signals
        .iter()
        .map(|x| carvib_signal::multisine::periodic_derivatives(x, 1.0 / dt, 0.5 * dt))
        .collect::<std::result::Result<Vec<_>, _>>()?;
    let desc = format!(
        "{} posts ({}), multisine {:.3} mm RMS, {}–{} Hz at {} Hz, {:?} phases, {} realisations × {} periods (+ transient, tolerance {}), crest factor {:.2}",
        posts.len(),
        posts
            .iter()
            .map(|p| format!("{} {}°", names[p.tyre], p.phase_deg))
            .collect::<Vec<_>>()
            .join(", "),
        1e3 * spec.rms * opts.level,
        spec.band[0],
        spec.band[1],
        spec.resolution_hz,
        spec.phases,
        spec.realisations,
        spec.periods,
        spec.transient_tolerance,
        plan.crest.iter().cloned().fold(0.0, f64::max)
    );
    let duration = plan.duration_s();
    Ok((
        Drive::Multisine { plan, signs, zs },
        posts.iter().map(|p| p.tyre).collect::<Vec<_>>(),
        duration,
        None,
        desc,
    ))
}

/// `PostDrive::SteppedSine`: the stepped sine, split at a middle step on two cores.
fn sine_drive(
    opts: &RigOptions,
    names: &[String],
    dt: f64,
    amplitude: &f64,
    posts: &[carvib_model::SinePost],
    schedule: &carvib_model::SteppedSineSchedule,
    adaptive: &Option<AdaptiveSettle>,
) -> Result<PreparedDrive> {
    let two = opts.threads > 1;
    let steps = schedule.steps();
    let duration = steps.last().map(|s| s.measure_end_s).unwrap_or(0.0);
    // The second block starts one step early (a warm-up step whose output is
    // discarded) so its start from rest has died out before its first
    // recorded step.
    let split = (steps.len() >= 8 && two).then(|| {
        let mid = split_step(&steps, adaptive.is_some());
        (
            (steps[mid - 1].start_s / dt).round() as usize,
            (steps[mid].start_s / dt).round() as usize,
        )
    });
    let desc = format!(
        "{} posts ({}), stepped sine ±{:.2} mm, {}–{} Hz in {} Hz steps",
        posts.len(),
        posts
            .iter()
            .map(|p| format!("{} {}°", names[p.tyre], p.phase_deg))
            .collect::<Vec<_>>()
            .join(", "),
        1e3 * amplitude * opts.level,
        schedule.start_hz,
        schedule.stop_hz,
        schedule.step_hz
    );
    Ok((
        Drive::Sine {
            amplitude: *amplitude,
            phases: posts.iter().map(|p| exact_sin_cos(p.phase_deg)).collect(),
            steps,
            adaptive: *adaptive,
        },
        posts.iter().map(|p| p.tyre).collect::<Vec<_>>(),
        duration,
        split,
        desc,
    ))
}

/// `PostDrive::Road`: an ISO 8608 road, the rear posts reading it a wheelbase later.
fn road_drive(
    sc: &Scenario,
    opts: &RigOptions,
    r: &carvib_model::RoadDrive,
) -> Result<PreparedDrive> {
    let model = &sc.model;
    let dt = sc.model.simulation.dt;
    let two = opts.threads > 1;
    let class: RoadClass = r.class.to_string().parse()?;
    let (all, front, _) = carvib_model::axles(model);
    let x = |t: usize| model.bodies[model.tyres[t].wheel].cog.x;
    let x_rear = all.iter().map(|&t| x(t)).fold(f64::NEG_INFINITY, f64::max);
    let x_front = all.iter().map(|&t| x(t)).fold(f64::INFINITY, f64::min);
    let profile = iso8608_profile(
        class,
        r.tracks,
        r.band_cycles_per_m,
        r.track_width_m,
        r.speed_mps * r.duration_s + (x_rear - x_front) + 1.0,
        sc.seed,
    )?;
    // Road distance under tyre t at time τ: the car drives towards −x, so a
    // tyre further back reads the profile (x_t − x_front)/v later.
    let front_y: Vec<f64> = front
        .iter()
        .map(|&t| model.bodies[model.tyres[t].wheel].cog.y)
        .collect();
    let mid_y = front_y.iter().sum::<f64>() / front_y.len().max(1) as f64;
    let per_tyre: Vec<(Track, f64)> = (0..model.tyres.len())
        .map(|t| {
            let left = model.bodies[model.tyres[t].wheel].cog.y < mid_y;
            let track = if left || r.tracks == Tracks::Identical {
                Track::Left
            } else {
                Track::Right
            };
            (track, x_rear - x(t))
        })
        .collect();
    let v = r.speed_mps;
    let desc = format!(
        "four posts, ISO 8608 class {} road at {:.0} km/h ({:?} tracks, {}–{} cycles/m, wheelbase delay {:.4} s), {:.0} s",
        r.class,
        3.6 * v,
        r.tracks,
        r.band_cycles_per_m[0],
        r.band_cycles_per_m[1],
        (x_rear - x_front) / v,
        r.duration_s
    );
    let profile: RoadProfile = profile;
    let f = move |t: usize, tau: f64| {
        let (track, lead) = per_tyre[t];
        profile.height(track, v * tau + lead)
    };
    Ok((
        Drive::Signal(Box::new(f)),
        all,
        r.duration_s,
        halves(r.duration_s, sc.settle_s, dt, two),
        desc,
    ))
}

/// `PostDrive::Table`: post displacements interpolated in a table.
fn table_drive(
    sc: &Scenario,
    opts: &RigOptions,
    tab: &carvib_model::PostTable,
) -> Result<PreparedDrive> {
    let model = &sc.model;
    let dt = sc.model.simulation.dt;
    let two = opts.threads > 1;
    let times = tab.times.clone();
    let cols = tab.columns.clone();
    let duration = *times.last().unwrap();
    let mut col_of = vec![None; model.tyres.len()];
    for (i, (t, _)) in cols.iter().enumerate() {
        col_of[*t] = Some(i);
    }
    let desc = format!(
        "{} posts from {} ({} samples, {:.1} s)",
        cols.len(),
        tab.file.display(),
        times.len(),
        duration
    );
    let posts = cols.iter().map(|c| c.0).collect();
    let f = move |t: usize, tau: f64| match col_of[t] {
        Some(c) => interpolate(&times, &cols[c].1, tau),
        None => 0.0,
    };
    Ok((
        Drive::Signal(Box::new(f)),
        posts,
        duration,
        halves(duration, sc.settle_s, dt, two),
        desc,
    ))
}

impl FourPostRig {
    pub fn new(sc: &Scenario, fp: &FourPost, opts: &RigOptions) -> Result<FourPostRig> {
        let model = &sc.model;
        let dt = model.simulation.dt;
        let names: Vec<String> = model.tyres.iter().map(|t| t.name.clone()).collect();
        let (drive, posts, duration_s, split, description) = match &fp.drive {
            PostDrive::Multisine { posts, spec } => multisine_drive(sc, opts, &names, posts, spec)?,
            PostDrive::SteppedSine {
                amplitude,
                posts,
                schedule,
                adaptive,
            } => sine_drive(opts, &names, dt, amplitude, posts, schedule, adaptive)?,
            PostDrive::Road(r) => road_drive(sc, opts, r)?,
            PostDrive::Table(tab) => table_drive(sc, opts, tab)?,
        };
        if duration_s <= sc.settle_s && matches!(drive, Drive::Signal(_)) {
            return Err(Error::RigSetting { key: "scenario.duration", message: format!(
                "the run lasts {duration_s} s, not longer than the {} s settling time (scenario.settle)",
                sc.settle_s
            ) });
        }
        let n = (duration_s / dt).round() as usize;
        let blocks = match &drive {
            Drive::Multisine { plan, .. } => plan.blocks(),
            Drive::Sine {
                steps,
                adaptive: Some(a),
                ..
            } => adaptive_blocks(steps, a, dt, split),
            _ => split_blocks(n, split),
        };
        Ok(FourPostRig {
            drive,
            posts,
            names,
            n_tyres: model.tyres.len(),
            dt,
            duration_s,
            blocks,
            n_sensors: model.sensors.len(),
            settle_s: sc.settle_s,
            level: opts.level,
            description,
        })
    }

    /// Displacement of the post under `tyre` at time `t` [m] for a run of one block
    /// starting at 0 (the road and table inputs are faded in over the settling time).
    pub fn post_displacement(&self, tyre: usize, t: f64) -> f64 {
        self.height(tyre, t, 0.0)
    }

    fn height(&self, tyre: usize, t: f64, t_block: f64) -> f64 {
        match &self.drive {
            Drive::Sine { .. } | Drive::Multisine { .. } => f64::NAN,
            Drive::Signal(f) => {
                // Raised-cosine fade-in: the car starts at rest on level posts.
                let u = ((t - t_block) / self.settle_s).clamp(0.0, 1.0);
                let w = if self.settle_s > 0.0 {
                    0.5 - 0.5 * (PI * u).cos()
                } else {
                    1.0
                };
                self.level * w * f(tyre, t)
            }
        }
    }
}

impl FourPostRig {
    /// The posts' sine inputs at phase `phase` of a sine of `f_hz`.
    fn sine_inputs(&self, phase: f64, f_hz: f64, inputs: &mut Inputs, excitation: &mut Vec<f64>) {
        let Drive::Sine {
            amplitude, phases, ..
        } = &self.drive
        else {
            return;
        };
        let w = 2.0 * PI * f_hz;
        let a = amplitude * self.level;
        let (s, c) = phase.sin_cos();
        let mut reference = 0.0;
        for (j, (&tyre, &(sp, cp))) in self.posts.iter().zip(phases).enumerate() {
            let (u, v) = (s * cp + c * sp, c * cp - s * sp);
            let (z, zd, zdd) = (a * u, a * w * v, -a * w * w * u);
            inputs.road[tyre] = (z, zd);
            excitation.extend_from_slice(&[z, zdd]);
            if j == 0 {
                reference = zdd;
            }
        }
        excitation.push(reference);
        // The step's frequency: the timeline says which step a stretch belongs to.
        excitation.push(f_hz);
    }

    fn signs(&self) -> Vec<f64> {
        match &self.drive {
            Drive::Multisine { signs, .. } => signs.clone(),
            _ => Vec::new(),
        }
    }

    /// Realisation `m`'s post inputs at step `k` of its block starting at `k0`.
    fn multisine_inputs(
        &self,
        m: usize,
        k0: usize,
        k: usize,
        inputs: &mut Inputs,
        excitation: &mut Vec<f64>,
    ) {
        let Drive::Multisine { plan, signs, zs } = &self.drive else {
            return;
        };
        let i = (k - k0) % plan.n_steps;
        let [z, zd, zdd] = &zs[m];
        let mut reference = 0.0;
        for (j, (&tyre, &sg)) in self.posts.iter().zip(signs).enumerate() {
            inputs.road[tyre] = (sg * z[i], sg * zd[i]);
            excitation.extend_from_slice(&[sg * z[i], sg * zdd[i]]);
            if j == 0 {
                reference = sg * zdd[i];
            }
        }
        excitation.push(reference);
    }
}

struct PostMultisineDriver<'a> {
    rig: &'a FourPostRig,
    m: usize,
    k0: usize,
    watch: SteadyWatch,
}

impl BlockDriver for PostMultisineDriver<'_> {
    fn inputs(
        &mut self,
        k: usize,
        _sim: &carvib_sim::Simulation,
        inputs: &mut Inputs,
        excitation: &mut Vec<f64>,
    ) {
        self.rig
            .multisine_inputs(self.m, self.k0, k, inputs, excitation);
    }
    fn recording(&self, _k: usize) -> bool {
        true
    }
    fn observe(&mut self, _k: usize, sensors: &[f64]) -> bool {
        self.watch.push(sensors)
    }
    fn report(&self) -> serde_json::Value {
        self.watch.report()
    }
}

struct AdaptiveDriver<'a> {
    rig: &'a FourPostRig,
    sine: AdaptiveSine,
}

impl BlockDriver for AdaptiveDriver<'_> {
    fn inputs(
        &mut self,
        k: usize,
        _sim: &carvib_sim::Simulation,
        inputs: &mut Inputs,
        excitation: &mut Vec<f64>,
    ) {
        let (phase, f) = self.sine.phase(k);
        self.rig.sine_inputs(phase, f, inputs, excitation);
    }
    fn recording(&self, _k: usize) -> bool {
        self.sine.recording()
    }
    fn observe(&mut self, k: usize, sensors: &[f64]) -> bool {
        self.sine.observe(k, sensors)
    }
    fn report(&self) -> serde_json::Value {
        self.sine.report()
    }
}

/// Two halves of a broadband run on two cores, the second warmed up over the same road
/// (crate::rig::warmed_halves), when each half holds more than four settling times.
fn halves(duration: f64, settle: f64, dt: f64, two: bool) -> Option<(usize, usize)> {
    crate::rig::warmed_halves(duration, settle, dt, two)
}

/// Linear interpolation in a table (held at the ends).
fn interpolate(t: &[f64], y: &[f64], x: f64) -> f64 {
    let i = t.partition_point(|&ti| ti <= x);
    if i == 0 {
        return y[0];
    }
    if i >= t.len() {
        return y[y.len() - 1];
    }
    let a = (x - t[i - 1]) / (t[i] - t[i - 1]);
    y[i - 1] + a * (y[i] - y[i - 1])
}

impl FourPostRig {
    fn excitation_channels(&self) -> Vec<ScalarChannel> {
        let mut c = Vec::new();
        for &t in &self.posts {
            let n = &self.names[t];
            c.push(ScalarChannel {
                topic: format!("/excitation/post_{n}_displacement"),
                unit: "m".into(),
                description: format!("post under tyre {n}"),
            });
            c.push(ScalarChannel {
                topic: format!("/excitation/post_{n}_acceleration"),
                unit: "m/s^2".into(),
                description: format!("post under tyre {n}"),
            });
        }
        if !matches!(self.drive, Drive::Signal(_)) {
            c.push(ScalarChannel {
                topic: "/excitation/post_acceleration".into(),
                unit: "m/s^2".into(),
                description: format!(
                    "acceleration of the post under {} (FRF reference)",
                    self.names[self.posts[0]]
                ),
            });
        }
        if matches!(self.drive, Drive::Sine { .. }) {
            c.push(ScalarChannel {
                topic: "/excitation/frequency".into(),
                unit: "Hz".into(),
                description: "frequency of the stepped sine's current step".into(),
            });
        }
        c
    }
    fn reference(&self) -> (String, String) {
        match self.drive {
            Drive::Sine { .. } | Drive::Multisine { .. } => {
                ("/excitation/post_acceleration".into(), "m/s^2".into())
            }
            Drive::Signal(_) => (
                format!(
                    "/excitation/post_{}_displacement",
                    self.names[self.posts[0]]
                ),
                "m".into(),
            ),
        }
    }
    fn method(&self, sc: &Scenario) -> Method {
        match &self.drive {
            Drive::Sine { steps, .. } => Method::SteppedSine {
                steps: steps.clone(),
                adaptive: Vec::new(),
            },
            Drive::Multisine { plan, .. } => plan.planned_method(),
            Drive::Signal(_) => Method::broadband(
                sc,
                sc.analysis.resolution_hz,
                crate::rig::records_of(&self.blocks, self.dt),
            ),
        }
    }
    fn linear_input(&self) -> std::result::Result<FrfInput, NoLinearInput> {
        match &self.drive {
            Drive::Multisine { .. } => Ok(FrfInput::Road {
                tyres: self.posts.iter().copied().zip(self.signs()).collect(),
            }),
            Drive::Sine { phases, .. } => {
                let mut tyres = Vec::new();
                for (&t, &(s, c)) in self.posts.iter().zip(phases) {
                    if s != 0.0 {
                        return Err(NoLinearInput {
                            why: format!(
                                "linear FRF: the post under {} moves at a phase that is not 0° or 180° to the reference; only in-phase and out-of-phase posts have a real input vector",
                                self.names[t]
                            ),
                        });
                    }
                    tyres.push((t, c));
                }
                Ok(FrfInput::Road { tyres })
            }
            Drive::Signal(_) => Err(NoLinearInput {
                why: "linear FRF of a road or table drive: its post inputs are delayed copies of each other, not one input; use the modes, or a sine drive".into(),
            }),
        }
    }
}

impl Rig for FourPostRig {
    fn declaration(&self, sc: &Scenario) -> RigDeclaration {
        RigDeclaration {
            description: self.description.clone(),
            duration_s: self.duration_s,
            channels: self.excitation_channels(),
            reference: self.reference(),
            method: self.method(sc),
            view: match self.drive {
                Drive::Sine { .. } => ViewKind::SteppedSine,
                Drive::Multisine { .. } | Drive::Signal(_) => ViewKind::Road,
            },
            linear_input: self.linear_input(),
            ride_comfort: matches!(self.drive, Drive::Signal(_)),
            posts: self.posts.clone(),
            travel_speed_mps: 0.0,
        }
    }
    fn blocks(&self) -> &[Block] {
        &self.blocks
    }
    fn initial_inputs(&self, _model: &Model) -> Inputs {
        Inputs {
            road: vec![(0.0, 0.0); self.n_tyres],
            ..Default::default()
        }
    }
    fn inputs(&self, k: usize, block: &Block, inputs: &mut Inputs, excitation: &mut Vec<f64>) {
        let dt = self.dt;
        let t = k as f64 * dt;
        match &self.drive {
            Drive::Sine { steps, .. } => {
                let i = steps
                    .partition_point(|s| s.start_s - 1e-12 <= t)
                    .saturating_sub(1);
                let st = &steps[i];
                // Mid-step value: the held road input is then second-order accurate.
                self.sine_inputs(
                    st.phase_at(t + 0.5 * dt),
                    st.frequency_hz,
                    inputs,
                    excitation,
                );
            }
            Drive::Multisine { .. } => {
                let m = self.blocks.iter().position(|b| b == block).unwrap_or(0);
                self.multisine_inputs(m, block.warm_start, k, inputs, excitation);
            }
            Drive::Signal(_) => {
                let t0 = block.warm_start as f64 * dt;
                let tm = t + 0.5 * dt;
                for &tyre in &self.posts {
                    let h = |x: f64| self.height(tyre, x, t0);
                    let (z, zd) = (h(tm), (h(t + dt) - h(t)) / dt);
                    let zdd = (h(tm + dt) - 2.0 * z + h(tm - dt)) / (dt * dt);
                    inputs.road[tyre] = (z, zd);
                    excitation.extend_from_slice(&[z, zdd]);
                }
            }
        }
    }
    fn driver(&self, b: usize) -> Option<Box<dyn BlockDriver + '_>> {
        match &self.drive {
            Drive::Multisine { plan, .. } => Some(Box::new(PostMultisineDriver {
                rig: self,
                m: b,
                k0: self.blocks[b].warm_start,
                watch: plan.watch(self.n_sensors),
            })),
            Drive::Sine {
                steps,
                adaptive: Some(a),
                ..
            } => {
                let freqs = steps.iter().map(|s| s.frequency_hz).collect();
                let cycles = steps.iter().map(|s| s.measure_cycles).collect();
                let (first, end, record_from) = match (self.blocks.len(), b) {
                    (1, _) => (0, steps.len(), 0),
                    (_, 0) => (0, split_step(steps, true), 0),
                    _ => {
                        let mid = split_step(steps, true);
                        (mid - 1, steps.len(), mid)
                    }
                };
                let start_s = self.blocks[b].warm_start as f64 * self.dt;
                Some(Box::new(AdaptiveDriver {
                    rig: self,
                    sine: AdaptiveSine::new(
                        freqs,
                        cycles,
                        *a,
                        self.dt,
                        first,
                        end,
                        record_from,
                        start_s,
                        steps[first].phase_rad,
                        self.n_sensors,
                    ),
                }))
            }
            _ => None,
        }
    }
    fn method_after(&self, sc: &Scenario, runs: &[BlockRun]) -> Method {
        match &self.drive {
            Drive::Multisine { plan, .. } => plan.method_after(runs),
            Drive::Sine {
                adaptive: Some(_), ..
            } => {
                let mut steps = Vec::new();
                let mut adaptive = Vec::new();
                let mut next = 0;
                for r in runs {
                    let done: Vec<(SineStep, carvib_analysis::AdaptiveStep)> =
                        serde_json::from_value(r.report.clone()).unwrap_or_default();
                    let sh = r.shift as f64 * self.dt;
                    for (st, q) in done {
                        if st.index < next {
                            continue; // the warm-up step of a later block
                        }
                        next = st.index + 1;
                        steps.push(SineStep {
                            start_s: st.start_s + sh,
                            measure_start_s: st.measure_start_s + sh,
                            measure_end_s: st.measure_end_s + sh,
                            ..st
                        });
                        adaptive.push(q);
                    }
                }
                Method::SteppedSine { steps, adaptive }
            }
            _ => self.method(sc),
        }
    }
    fn block_warmed_up(&self, block: usize) -> bool {
        let b = &self.blocks[block];
        match &self.drive {
            // Warmed up over the step before, on the schedule's own phase.
            Drive::Sine { adaptive: None, .. } => block > 0 && b.warm_start < b.record_start,
            // The adaptive steps end where the data say: the sine's phase restarts.
            Drive::Sine { .. } | Drive::Multisine { .. } => false,
            Drive::Signal(_) => block > 0 && b.warm_start < b.record_start,
        }
    }
    fn block_note(&self, block: usize) -> String {
        let n = self.blocks.len();
        match &self.drive {
            Drive::Multisine { .. } => format!("multisine realisation {} of {n}", block + 1),
            Drive::Sine { steps, adaptive, .. } if n > 1 => {
                let mid = split_step(steps, adaptive.is_some());
                let (a, b) = if block == 0 { (0, mid) } else { (mid, steps.len()) };
                format!(
                    "stepped sine steps {}–{} ({}–{} Hz){}",
                    a + 1,
                    b,
                    steps[a].frequency_hz,
                    steps[b - 1].frequency_hz,
                    if block > 0 { ", warmed up over the step before from rest" } else { "" }
                )
            }
            Drive::Signal(_) if block > 0 => format!(
                "second half, warmed up over the same road from {:.3} s (the fade-in and as long again)",
                self.blocks[block].warm_start as f64 * self.dt
            ),
            _ => String::new(),
        }
    }
}
