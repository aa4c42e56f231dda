//! The rig sections of a scenario file: `[shaker]`, `[hydropuls]`, `[four_post]` and
//! `[drive]`.
//!
//! `[hydropuls]` is the classic two-post test and is read as a four-post rig whose
//! stepped sine moves two posts out of phase (one rig, one schedule for both).

use crate::scene::{approx, axis, finite, num, positive, ranged, resolve, vec3, Ctx, RawAxis};
use crate::*;
use indexmap::IndexMap;
use serde::Deserialize;
use std::path::Path;

/// Anchors farther than this from their body's CoG are rejected as implausible.
const MAX_REACH_M: f64 = 3.0;
/// A post stroke above this is a unit mistake (expected metres).
const MAX_POST_STROKE_M: f64 = 0.05;
/// Longest rig run a scenario may ask for [s] (one simulated hour).
pub const MAX_DURATION_S: f64 = 3600.0;
/// Most steps in a stepped sine.
const MAX_STEPS: usize = 10_000;
/// Post stroke below this is lost in the rounding of positions of order 1 m [m].
const MIN_POST_STROKE_M: f64 = 1e-6;
/// Shaker force RMS [N]: from what still stands out of the rounding to a large shaker.
const MIN_SHAKER_RMS_N: f64 = 1e-2;
const MAX_SHAKER_RMS_N: f64 = 1e5;
/// Lowest stepped-sine frequency [Hz] (below, settling cycles take minutes per step).
const MIN_SINE_HZ: f64 = 0.1;
/// Settling / measuring cycles per step.
const MAX_CYCLES: f64 = 1e5;
/// Vehicle speed on a road [km/h].
const MIN_SPEED_KMH: f64 = 1.0;
const MAX_SPEED_KMH: f64 = 400.0;
/// Spatial band of a road profile [cycles/m]: wavelengths from 1 km to 0.1 m (ISO 8608
/// classifies 0.011–2.83 cycles/m).
const MIN_ROAD_CYCLES_PER_M: f64 = 1e-3;
const MAX_ROAD_CYCLES_PER_M: f64 = 10.0;
/// Largest PI gain of the drive's speed controller [Nm/(m/s)] or [Nm/m].
const MAX_DRIVE_GAIN: f64 = 1e6;
/// Obstacle height or depth [m]: (0.5 mm, 0.2 m]; above is a unit mistake (metres).
const MIN_OBSTACLE_HEIGHT_M: f64 = 5e-4;
const MAX_OBSTACLE_HEIGHT_M: f64 = 0.2;
/// Obstacle length along the road [m]: (1 mm, 20 m].
const MIN_OBSTACLE_LENGTH_M: f64 = 1e-3;
const MAX_OBSTACLE_LENGTH_M: f64 = 20.0;
/// Height of a measured road profile [m].
const MAX_ROAD_HEIGHT_M: f64 = 0.5;
/// Spacing of a resampled road profile [m] and its most samples per track.
const MIN_ROAD_DX_M: f64 = 1e-3;
const MAX_ROAD_DX_M: f64 = 0.05;
const MAX_ROAD_TABLE_SAMPLES: usize = 2_000_000;
/// The kinds of `[drive.road]`.
const ROAD_KINDS: [&str; 6] = ["flat", "iso8608", "cleat", "bump", "pothole", "table"];

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawShaker {
    body: String,
    #[serde(deserialize_with = "crate::exact::arr")]
    at: [f64; 3],
    axis: RawAxis,
    rms: f64,
    #[serde(deserialize_with = "crate::exact::arr")]
    band: [f64; 2],
    /// "noise" (default) or "multisine" (then `[shaker.multisine]`).
    excitation: Option<String>,
    multisine: Option<RawMultisine>,
}

/// `[shaker.multisine]` / `[four_post.multisine]`.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawMultisine {
    #[serde(default, deserialize_with = "crate::exact::opt")]
    band: Option<[f64; 2]>,
    resolution: f64,
    rms: Option<f64>,
    /// Shaped amplitude spectrum: `[[f, a], ...]` relative amplitudes (default flat).
    #[serde(default, deserialize_with = "crate::exact::opt_rows")]
    amplitude: Option<Vec<[f64; 2]>>,
    phases: Option<String>,
    realisations: Option<usize>,
    periods: Option<usize>,
    transient_tolerance: Option<f64>,
    max_transient_periods: Option<usize>,
    /// Four-post only: phase per post [deg] by tyre name.
    phase: Option<IndexMap<String, f64>>,
}

/// `adaptive = { tolerance, min_settle, max_settle, block_periods }` of a stepped sine.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawAdaptive {
    tolerance: Option<f64>,
    min_settle: Option<f64>,
    max_settle: Option<f64>,
    block_periods: Option<u32>,
    measure_after: Option<bool>,
}

/// A periodic multisine excitation: flat amplitude spectrum on the DFT lines of the period
/// 1/`resolution_hz` inside `band`, `rms` (force [N] or post displacement [m]), random or
/// Schroeder phases, `realisations` × (`periods` steady + the measured transient).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct MultisineSpec {
    pub band: [f64; 2],
    pub resolution_hz: f64,
    pub rms: f64,
    /// Relative amplitude per line: breakpoints `[f, a]`, linear between (empty: flat).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub amplitude: Vec<[f64; 2]>,
    pub phases: carvib_signal::multisine::Phases,
    pub realisations: usize,
    pub periods: usize,
    /// A period is steady when its difference to the next one, relative to the next one's
    /// norm, is below this at every sensor.
    pub transient_tolerance: f64,
    /// At most this many periods are simulated (and discarded) as transient.
    pub max_transient_periods: usize,
}

/// Data-driven settling of a stepped sine: after `min_settle_s`, consecutive blocks of
/// `block_periods` whole periods (0: half the schedule's measure cycles) are fitted; the
/// step is settled when the harmonic amplitudes of the responding sensors change by less
/// than `tolerance` (relative) from one block to the next, at the latest after
/// `max_settle_s`. The two agreeing blocks are then the measurement (whole periods), or,
/// with `measure_after`, the schedule's measure window that follows.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct AdaptiveSettle {
    pub tolerance: f64,
    pub min_settle_s: f64,
    pub max_settle_s: f64,
    pub block_periods: u32,
    pub measure_after: bool,
}

/// The stepped-sine keys of `[hydropuls]` and `[four_post.sine]` (serde cannot flatten a
/// struct into one that denies unknown keys, so both list them and convert).
macro_rules! schedule_of {
    ($r:expr) => {
        RawSchedule {
            start: $r.start,
            stop: $r.stop,
            step: $r.step,
            settle_time: $r.settle_time,
            settle_cycles: $r.settle_cycles,
            measure_cycles: $r.measure_cycles,
            measure_time: $r.measure_time,
        }
    };
}

/// Settling and measuring of a stepped sine; defaults as documented in docs/scenarios.md.
struct RawSchedule {
    start: f64,
    stop: f64,
    step: f64,
    settle_time: f64,
    settle_cycles: f64,
    measure_cycles: f64,
    measure_time: f64,
}
fn d_settle_time() -> f64 {
    1.0
}
fn d_settle_cycles() -> f64 {
    10.0
}
fn d_measure_cycles() -> f64 {
    10.0
}
fn d_measure_time() -> f64 {
    0.5
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawHydropuls {
    left: String,
    right: String,
    amplitude: f64,
    start: f64,
    stop: f64,
    step: f64,
    #[serde(default = "d_settle_time")]
    settle_time: f64,
    #[serde(default = "d_settle_cycles")]
    settle_cycles: f64,
    #[serde(default = "d_measure_cycles")]
    measure_cycles: f64,
    #[serde(default = "d_measure_time")]
    measure_time: f64,
    adaptive: Option<RawAdaptive>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawFourPost {
    multisine: Option<RawMultisine>,
    sine: Option<RawSine>,
    road: Option<RawRoad>,
    table: Option<RawTable>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawSine {
    amplitude: f64,
    /// Phase per post [deg] by tyre name; tyres not listed stand on fixed ground.
    phase: IndexMap<String, f64>,
    start: f64,
    stop: f64,
    step: f64,
    #[serde(default = "d_settle_time")]
    settle_time: f64,
    #[serde(default = "d_settle_cycles")]
    settle_cycles: f64,
    #[serde(default = "d_measure_cycles")]
    measure_cycles: f64,
    #[serde(default = "d_measure_time")]
    measure_time: f64,
    adaptive: Option<RawAdaptive>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawRoad {
    class: String,
    /// km/h
    speed: f64,
    #[serde(default = "d_tracks")]
    tracks: Tracks,
    /// [cycles/m]
    #[serde(default, deserialize_with = "crate::exact::opt")]
    band: Option<[f64; 2]>,
}
fn d_tracks() -> Tracks {
    Tracks::Independent
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawTable {
    file: String,
}

/// `[drive]`: the car driven at a constant speed over a road.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawDrive {
    /// km/h
    speed: f64,
    driven_axle: Option<String>,
    controller: Option<RawController>,
    road: Option<RawDriveRoad>,
    aero: Option<RawAero>,
    /// "basic" (default) or "cam".
    enveloping: Option<String>,
    /// "point" (default) or "rigid_ring".
    tyre_model: Option<String>,
}

/// `[drive.aero]`: drag and lift areas, air density, centre of pressure height.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawAero {
    cd_a: f64,
    cl_a_front: Option<f64>,
    cl_a_rear: Option<f64>,
    air_density: Option<f64>,
    height: Option<f64>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawController {
    kp: Option<f64>,
    ki: Option<f64>,
}

/// `[drive.road]`: the keys of every kind, each checked against `kind`.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawDriveRoad {
    kind: Option<String>,
    class: Option<String>,
    tracks: Option<Tracks>,
    #[serde(default, deserialize_with = "crate::exact::opt")]
    band: Option<[f64; 2]>,
    height: Option<f64>,
    depth: Option<f64>,
    length: Option<f64>,
    at: Option<f64>,
    track: Option<String>,
    file: Option<String>,
}

pub(crate) fn read_rig(
    shaker: Option<&RawShaker>,
    hydropuls: Option<&RawHydropuls>,
    four_post: Option<&RawFourPost>,
    drive: Option<&RawDrive>,
    model: &Model,
    ctx: &Ctx,
    duration_s: Option<f64>,
) -> Result<Rig, ModelError> {
    let n = shaker.is_some() as usize
        + hydropuls.is_some() as usize
        + four_post.is_some() as usize
        + drive.is_some() as usize;
    if n > 1 {
        let key = if shaker.is_some() {
            "shaker"
        } else if hydropuls.is_some() {
            "hydropuls"
        } else {
            "four_post"
        };
        return Err(ctx.err(
            key,
            "a scenario has one rig: [shaker], [hydropuls], [four_post] or [drive], not several",
        ));
    }
    if let Some(d) = duration_s {
        if d > MAX_DURATION_S {
            return Err(ctx.err(
                "scenario.duration",
                &format!("{d} s is longer than the limit of {MAX_DURATION_S} s per run"),
            ));
        }
    }
    let nyquist = model.simulation.sample_rate / 2.0;
    if let Some(s) = shaker {
        return Ok(Rig::Shaker(shaker_section(s, model, ctx, nyquist)?));
    }
    if let Some(h) = hydropuls {
        return hydropuls_section(h, model, ctx, nyquist);
    }
    if let Some(d) = drive {
        return Ok(Rig::Drive(drive_test(d, model, ctx, duration_s, nyquist)?));
    }
    let Some(fp) = four_post else {
        return Ok(Rig::None);
    };
    let kinds = fp.sine.is_some() as usize
        + fp.road.is_some() as usize
        + fp.table.is_some() as usize
        + fp.multisine.is_some() as usize;
    if kinds != 1 {
        return Err(ctx.err(
            "four_post",
            "expected exactly one drive: [four_post.sine], [four_post.multisine], [four_post.road] or [four_post.table]",
        ));
    }
    let drive = if let Some(m) = &fp.multisine {
        post_multisine(m, model, ctx)?
    } else if let Some(s) = &fp.sine {
        post_sine(s, model, ctx, nyquist)?
    } else if let Some(r) = &fp.road {
        post_road(r, model, ctx, duration_s, nyquist)?
    } else {
        let t = fp.table.as_ref().unwrap();
        post_table(t, model, ctx, duration_s)?
    };
    Ok(Rig::FourPost(FourPost { drive }))
}

/// `[shaker]`: where and how the shaker pushes, noise or a multisine.
fn shaker_section(
    s: &RawShaker,
    model: &Model,
    ctx: &Ctx,
    nyquist: f64,
) -> Result<Shaker, ModelError> {
    let mut sh = shaker_rig(s, model, ctx, nyquist)?;
    match s.excitation.as_deref() {
        None | Some("noise") => {
            if s.multisine.is_some() {
                return Err(ctx.err(
                    "shaker.multisine",
                    "a [shaker.multisine] table needs `shaker.excitation = \"multisine\"`",
                ));
            }
        }
        Some("multisine") => {
            let m = s.multisine.as_ref().ok_or_else(|| {
                ctx.err(
                    "shaker.excitation",
                    "\"multisine\" needs a [shaker.multisine] table (band, resolution, rms, ...)",
                )
            })?;
            if m.phase.is_some() {
                return Err(ctx.err(
                    "shaker.multisine.phase",
                    "per-post phases belong to [four_post.multisine]",
                ));
            }
            let spec = multisine_spec(m, model, ctx, "shaker.multisine", sh.band, sh.rms)?;
            ranged(
                ctx,
                "shaker.multisine.rms",
                spec.rms,
                "force RMS [N] (a laboratory shaker)",
                MIN_SHAKER_RMS_N,
                false,
                MAX_SHAKER_RMS_N,
            )?;
            sh.excitation = ShakerExcitation::Multisine(spec);
        }
        Some(e) => {
            return Err(ctx.err(
                "shaker.excitation",
                &format!("expected \"noise\" or \"multisine\", found \"{e}\""),
            ))
        }
    }
    Ok(sh)
}

/// `[hydropuls]`: the two-post stepped sine, read as a four-post one at 0° and 180°.
fn hydropuls_section(
    h: &RawHydropuls,
    model: &Model,
    ctx: &Ctx,
    nyquist: f64,
) -> Result<Rig, ModelError> {
    let left = tyre_index(model, ctx, "hydropuls.left", &h.left)?;
    let right = tyre_index(model, ctx, "hydropuls.right", &h.right)?;
    if left == right {
        return Err(ctx.err(
            "hydropuls.right",
            "left and right posts are under the same tyre (`hydropuls.left`)",
        ));
    }
    let amplitude = post_amplitude(ctx, "hydropuls.amplitude", h.amplitude)?;
    let schedule = schedule(&schedule_of!(h), ctx, "hydropuls", nyquist)?;
    let adaptive = adaptive(h.adaptive.as_ref(), ctx, "hydropuls.adaptive")?;
    Ok(Rig::FourPost(FourPost {
        drive: PostDrive::SteppedSine {
            amplitude,
            posts: vec![
                SinePost {
                    tyre: left,
                    phase_deg: 0.0,
                },
                SinePost {
                    tyre: right,
                    phase_deg: 180.0,
                },
            ],
            schedule,
            adaptive,
        },
    }))
}

/// `[four_post.multisine]`: posts at given phases, one periodic multisine.
fn post_multisine(m: &RawMultisine, model: &Model, ctx: &Ctx) -> Result<PostDrive, ModelError> {
    let phase = m.phase.as_ref().filter(|p| !p.is_empty()).ok_or_else(|| {
        ctx.err(
            "four_post.multisine.phase",
            "expected the phase [deg] of at least one post, e.g. { fl = 0, fr = 180 }",
        )
    })?;
    let mut posts = Vec::new();
    for (name, &ph) in phase {
        let key = format!("four_post.multisine.phase.{name}");
        let tyre = tyre_index(model, ctx, &key, name)?;
        ranged(ctx, &key, ph, "phase [deg]", -360.0, false, 360.0)?;
        posts.push(SinePost {
            tyre,
            phase_deg: ph,
        });
    }
    let rms = m.rms.ok_or_else(|| {
        ctx.err(
            "four_post.multisine.rms",
            "expected the RMS post displacement [m], e.g. rms = 0.7e-3",
        )
    })?;
    let band = m.band.ok_or_else(|| {
        ctx.err(
            "four_post.multisine.band",
            "expected the excited band [lo, hi] [Hz]",
        )
    })?;
    let spec = multisine_spec(m, model, ctx, "four_post.multisine", band, rms)?;
    post_amplitude(ctx, "four_post.multisine.rms", spec.rms)?;
    Ok(PostDrive::Multisine { posts, spec })
}

/// `[four_post.sine]`: posts at given phases, a stepped sine.
fn post_sine(s: &RawSine, model: &Model, ctx: &Ctx, nyquist: f64) -> Result<PostDrive, ModelError> {
    let amplitude = post_amplitude(ctx, "four_post.sine.amplitude", s.amplitude)?;
    if s.phase.is_empty() {
        return Err(ctx.err(
            "four_post.sine.phase",
            "expected the phase [deg] of at least one post, e.g. { fl = 0, fr = 180 }",
        ));
    }
    let mut posts = Vec::new();
    for (name, &ph) in &s.phase {
        let key = format!("four_post.sine.phase.{name}");
        let tyre = tyre_index(model, ctx, &key, name)?;
        ranged(ctx, &key, ph, "phase [deg]", -360.0, false, 360.0)?;
        posts.push(SinePost {
            tyre,
            phase_deg: ph,
        });
    }
    Ok(PostDrive::SteppedSine {
        amplitude,
        posts,
        schedule: schedule(&schedule_of!(s), ctx, "four_post.sine", nyquist)?,
        adaptive: adaptive(s.adaptive.as_ref(), ctx, "four_post.sine.adaptive")?,
    })
}

/// `[four_post.road]`: an ISO 8608 road under the posts.
fn post_road(
    r: &RawRoad,
    model: &Model,
    ctx: &Ctx,
    duration_s: Option<f64>,
    nyquist: f64,
) -> Result<PostDrive, ModelError> {
    let road = iso8608_road(
        &RoadKeys {
            section: "four_post.road",
            class: &r.class,
            speed_key: "four_post.road.speed",
            speed_kmh: r.speed,
            band: r.band,
            duration_s,
            no_duration: "a road-profile run needs its length: [scenario] duration = ... [s]",
        },
        model,
        ctx,
        nyquist,
    )?;
    Ok(PostDrive::Road(RoadDrive {
        class: road.class,
        speed_mps: road.speed_mps,
        tracks: r.tracks,
        band_cycles_per_m: road.band,
        duration_s: road.duration_s,
        track_width_m: road.track_width_m,
    }))
}

/// `[four_post.table]`: post displacements read from a file.
fn post_table(
    t: &RawTable,
    model: &Model,
    ctx: &Ctx,
    duration_s: Option<f64>,
) -> Result<PostDrive, ModelError> {
    let table = read_post_table(&resolve(&ctx.file, &t.file), model, ctx)?;
    // A table run lasts as long as its table: a different duration is not silently
    // ignored (a 60 s duration over an 8 s table ran 8 s).
    let end = *table.times.last().expect("two samples");
    if let Some(d) = duration_s {
        if (d - end).abs() > model.simulation.dt {
            return Err(ctx.err(
                "scenario.duration",
                &format!(
                    "{} s, but the four-post table `{}` ends at {} s: a table run lasts as long as its table (remove `scenario.duration` or change the table)",
                    num(d),
                    table.file.display(),
                    num(end)
                ),
            ));
        }
    }
    Ok(PostDrive::Table(table))
}

/// The ISO 8608 keys of a road section (`[four_post.road]`, `[drive.road]`), each error
/// naming its own key.
struct RoadKeys<'a> {
    /// Table of `class` and `band`, e.g. "four_post.road".
    section: &'a str,
    class: &'a str,
    speed_key: &'a str,
    /// [km/h]
    speed_kmh: f64,
    /// [cycles/m]; `None`: ISO 8608's usual band.
    band: Option<[f64; 2]>,
    duration_s: Option<f64>,
    /// The message on `scenario.duration` when it is missing.
    no_duration: &'a str,
}

/// A validated ISO 8608 road.
struct Iso8608 {
    class: char,
    speed_mps: f64,
    band: [f64; 2],
    duration_s: f64,
    track_width_m: f64,
}

/// A vehicle speed on a road [km/h], in range.
fn road_speed_kmh(ctx: &Ctx, key: &str, v: f64) -> Result<f64, ModelError> {
    ranged(
        ctx,
        key,
        v,
        "vehicle speed [km/h]",
        MIN_SPEED_KMH,
        false,
        MAX_SPEED_KMH,
    )
}

/// Class letter, speed, band (range, order, Nyquist at the speed, at least two lines of
/// the profile over speed × duration) and the track width of an ISO 8608 road.
fn iso8608_road(
    r: &RoadKeys,
    model: &Model,
    ctx: &Ctx,
    nyquist: f64,
) -> Result<Iso8608, ModelError> {
    let key = |k: &str| format!("{}.{k}", r.section);
    let class = match r.class.trim().to_ascii_uppercase().as_str() {
        c @ ("A" | "B" | "C" | "D" | "E" | "F" | "G" | "H") => c.chars().next().unwrap(),
        _ => {
            return Err(ctx.err(
                &key("class"),
                &format!(
                    "expected an ISO 8608 road class \"A\" to \"H\", found \"{}\"",
                    r.class
                ),
            ))
        }
    };
    let speed_kmh = road_speed_kmh(ctx, r.speed_key, r.speed_kmh)?;
    // ISO 8608's usual band of spatial frequencies.
    let band = r.band.unwrap_or([0.011, 2.83]);
    for (k, x) in band.iter().enumerate() {
        ranged(
            ctx,
            &key(&format!("band[{k}]")),
            *x,
            "spatial frequency [cycles/m]",
            MIN_ROAD_CYCLES_PER_M,
            false,
            MAX_ROAD_CYCLES_PER_M,
        )?;
    }
    if !(band[1] > band[0]) {
        return Err(ctx.err(
            &key("band"),
            &format!(
                "expected [low, high] with low < high [cycles/m], found [{}, {}]",
                num(band[0]),
                num(band[1])
            ),
        ));
    }
    let speed_mps = speed_kmh / 3.6;
    if band[1] * speed_mps > nyquist {
        return Err(ctx.err(
            &key("band"),
            &format!(
                "{} cycles/m at {speed_kmh} km/h is {:.1} Hz, above the Nyquist frequency {nyquist} Hz",
                band[1],
                band[1] * speed_mps
            ),
        ));
    }
    let duration_s = r
        .duration_s
        .ok_or_else(|| ctx.err("scenario.duration", r.no_duration))?;
    // The profile's lines are 1/length apart: the band must hold some of them.
    let spacing = 1.0 / (speed_mps * duration_s);
    if band[1] - band[0] < 2.0 * spacing {
        return Err(ctx.err(
            &key("band"),
            &format!(
                "{}..{} cycles/m is narrower than two lines of the profile ({} cycles/m apart over `{}` × `scenario.duration` = {} m)",
                num(band[0]),
                num(band[1]),
                num(spacing),
                r.speed_key,
                approx(speed_mps * duration_s)
            ),
        ));
    }
    let (_, front, rear) = axles(model);
    let track_width_m = match front.as_slice() {
        [a, b, ..] => (model.bodies[model.tyres[*a].wheel].cog.y
            - model.bodies[model.tyres[*b].wheel].cog.y)
            .abs(),
        _ => 0.0,
    };
    if rear.is_empty() || front.is_empty() {
        return Err(ctx.err(r.section, "a road needs tyres on a front and a rear axle"));
    }
    Ok(Iso8608 {
        class,
        speed_mps,
        band,
        duration_s,
        track_width_m,
    })
}

/// `[drive]` and `[drive.road]`.
fn drive_test(
    d: &RawDrive,
    model: &Model,
    ctx: &Ctx,
    duration_s: Option<f64>,
    nyquist: f64,
) -> Result<DriveTest, ModelError> {
    let speed_kmh = road_speed_kmh(ctx, "drive.speed", d.speed)?;
    let speed_mps = speed_kmh / 3.6;
    let driven_axle = one_of(
        ctx,
        "drive.driven_axle",
        d.driven_axle.as_deref(),
        Axle::Rear,
        &[("front", "", Axle::Front), ("rear", "", Axle::Rear)],
    )?;
    let enveloping = one_of(
        ctx,
        "drive.enveloping",
        d.enveloping.as_deref(),
        Enveloping::Basic,
        &[
            (
                "basic",
                "moving average over the footprint",
                Enveloping::Basic,
            ),
            ("cam", "tandem elliptical cams", Enveloping::Cam),
        ],
    )?;
    let tyre_model = one_of(
        ctx,
        "drive.tyre_model",
        d.tyre_model.as_deref(),
        TyreStructure::Point,
        &[
            ("point", "MF contact on the wheel", TyreStructure::Point),
            (
                "rigid_ring",
                "MF-Swift belt on sidewall springs",
                TyreStructure::RigidRing,
            ),
        ],
    )?;
    let c = d.controller.as_ref();
    let kp = ranged(
        ctx,
        "drive.controller.kp",
        c.and_then(|c| c.kp).unwrap_or(2000.0),
        "proportional gain [Nm/(m/s)]",
        0.0,
        false,
        MAX_DRIVE_GAIN,
    )?;
    let ki = ranged(
        ctx,
        "drive.controller.ki",
        c.and_then(|c| c.ki).unwrap_or(4000.0),
        "integral gain [Nm/m]",
        0.0,
        false,
        MAX_DRIVE_GAIN,
    )?;
    if kp == 0.0 && ki > 0.0 {
        return Err(ctx.err(
            "drive.controller.kp",
            "expected a proportional gain > 0 beside an integral gain (kp = 0 only with ki = 0: a coast-down without drive torque)",
        ));
    }
    let duration_s = duration_s.ok_or_else(|| {
        ctx.err(
            "scenario.duration",
            "a drive needs its length: [scenario] duration = ... [s]",
        )
    })?;
    let (all, front, rear) = axles(model);
    if front.is_empty() || rear.is_empty() {
        return Err(ctx.err("drive", "a drive needs tyres on a front and a rear axle"));
    }
    let x = |t: usize| model.bodies[model.tyres[t].wheel].cog.x;
    let wheelbase_m = all.iter().map(|&t| x(t)).fold(f64::NEG_INFINITY, f64::max)
        - all.iter().map(|&t| x(t)).fold(f64::INFINITY, f64::min);
    let drive = Drive {
        speed_kmh,
        speed_mps,
        duration_s,
        wheelbase_m,
    };
    let road = match &d.road {
        None => DriveRoad::Flat,
        Some(r) => drive_road(r, &drive, model, ctx, nyquist)?,
    };
    let aero = d.aero.as_ref().map(|a| aero(a, ctx)).transpose()?;
    Ok(DriveTest {
        speed_mps,
        driven_axle,
        kp,
        ki,
        duration_s,
        road,
        enveloping,
        tyre_model,
        aero,
    })
}

/// Largest drag or lift area [m²] (a truck is ~10 m²).
const MAX_AERO_AREA_M2: f64 = 20.0;

/// `[drive.aero]`, each value in a plausible range.
fn aero(a: &RawAero, ctx: &Ctx) -> Result<Aero, ModelError> {
    let area = |key: &str, v: f64, what: &str, min: f64| {
        ranged(ctx, key, v, what, min, false, MAX_AERO_AREA_M2)
    };
    Ok(Aero {
        cd_a_m2: area("drive.aero.cd_a", a.cd_a, "drag area Cd·A [m²]", 0.0)?,
        cl_a_front_m2: area(
            "drive.aero.cl_a_front",
            a.cl_a_front.unwrap_or(0.0),
            "front lift area Cl·A [m²] (negative: downforce)",
            -MAX_AERO_AREA_M2,
        )?,
        cl_a_rear_m2: area(
            "drive.aero.cl_a_rear",
            a.cl_a_rear.unwrap_or(0.0),
            "rear lift area Cl·A [m²] (negative: downforce)",
            -MAX_AERO_AREA_M2,
        )?,
        air_density: ranged(
            ctx,
            "drive.aero.air_density",
            a.air_density.unwrap_or(1.204),
            "air density [kg/m³]",
            0.5,
            false,
            1.5,
        )?,
        height_m: ranged(
            ctx,
            "drive.aero.height",
            a.height.unwrap_or(0.5),
            "height of the centre of pressure above the ground [m]",
            0.0,
            false,
            3.0,
        )?,
    })
}

/// What a drive's road is checked against.
struct Drive {
    speed_kmh: f64,
    speed_mps: f64,
    duration_s: f64,
    /// x distance between the front and the rear axle [m].
    wheelbase_m: f64,
}

/// `"a"`, `"a" or "b"`, `"a", "b" or "c"`.
fn or_list(kinds: &[&str]) -> String {
    let q: Vec<String> = kinds.iter().map(|k| format!("\"{k}\"")).collect();
    match q.split_last() {
        Some((last, [])) => last.clone(),
        Some((last, rest)) => format!("{} or {last}", rest.join(", ")),
        None => String::new(),
    }
}

fn drive_road(
    r: &RawDriveRoad,
    d: &Drive,
    model: &Model,
    ctx: &Ctx,
    nyquist: f64,
) -> Result<DriveRoad, ModelError> {
    let kinds = or_list(&ROAD_KINDS);
    let kind = r.kind.as_deref().ok_or_else(|| {
        ctx.err(
            "drive.road.kind",
            &format!("expected the kind of road: kind = {kinds}"),
        )
    })?;
    if !ROAD_KINDS.contains(&kind) {
        return Err(ctx.err(
            "drive.road.kind",
            &format!("expected {kinds}, found \"{kind}\""),
        ));
    }
    const OBSTACLES: &[&str] = &["cleat", "bump", "pothole"];
    let keys: [(&str, bool, &[&str]); 9] = [
        ("class", r.class.is_some(), &["iso8608"]),
        ("tracks", r.tracks.is_some(), &["iso8608"]),
        ("band", r.band.is_some(), &["iso8608"]),
        ("height", r.height.is_some(), &["cleat", "bump"]),
        ("depth", r.depth.is_some(), &["pothole"]),
        ("length", r.length.is_some(), OBSTACLES),
        ("at", r.at.is_some(), OBSTACLES),
        ("track", r.track.is_some(), OBSTACLES),
        ("file", r.file.is_some(), &["table"]),
    ];
    for (key, given, of) in keys {
        if given && !of.contains(&kind) {
            return Err(ctx.err(
                &format!("drive.road.{key}"),
                &format!("belongs to kind = {}, not \"{kind}\"", or_list(of)),
            ));
        }
    }
    Ok(match kind {
        "flat" => DriveRoad::Flat,
        "iso8608" => {
            let class = r.class.as_deref().ok_or_else(|| {
                ctx.err(
                    "drive.road.class",
                    "expected an ISO 8608 road class \"A\" to \"H\", e.g. class = \"B\"",
                )
            })?;
            let road = iso8608_road(
                &RoadKeys {
                    section: "drive.road",
                    class,
                    speed_key: "drive.speed",
                    speed_kmh: d.speed_kmh,
                    band: r.band,
                    duration_s: Some(d.duration_s),
                    no_duration: "",
                },
                model,
                ctx,
                nyquist,
            )?;
            DriveRoad::Random(RandomRoad {
                class: road.class,
                tracks: r.tracks.unwrap_or(Tracks::Independent),
                band_cycles_per_m: road.band,
                track_width_m: road.track_width_m,
            })
        }
        "table" => {
            let file = r.file.as_deref().ok_or_else(|| {
                ctx.err(
                    "drive.road.file",
                    "a table road needs its profile: file = \"profile.csv\"",
                )
            })?;
            DriveRoad::Table(read_road_table(&resolve(&ctx.file, file), d, ctx)?)
        }
        _ => obstacle_road(r, d, kind, ctx)?,
    })
}

/// A cleat, bump or pothole (`drive.road.kind`): its size, where it is and on which
/// track; the run must last until the rear axle has passed it.
fn obstacle_road(
    r: &RawDriveRoad,
    d: &Drive,
    kind: &str,
    ctx: &Ctx,
) -> Result<DriveRoad, ModelError> {
    let needed = |key: &str, v: Option<f64>, what: &str| {
        v.ok_or_else(|| {
            ctx.err(
                &format!("drive.road.{key}"),
                &format!("a {kind} needs its {what}: {key} = ... [m]"),
            )
        })
    };
    let (hkey, hv, hwhat) = if kind == "pothole" {
        ("depth", r.depth, "depth")
    } else {
        ("height", r.height, "height")
    };
    let height_key = format!("drive.road.{hkey}");
    let h = ranged(
        ctx,
        &height_key,
        needed(hkey, hv, hwhat)?,
        &format!("{kind} {hwhat} [m] (expected metres, 1 mm = 0.001)"),
        MIN_OBSTACLE_HEIGHT_M,
        true,
        MAX_OBSTACLE_HEIGHT_M,
    )?;
    let length_m = ranged(
        ctx,
        "drive.road.length",
        needed("length", r.length, "length along the road")?,
        &format!("{kind} length [m]"),
        MIN_OBSTACLE_LENGTH_M,
        true,
        MAX_OBSTACLE_LENGTH_M,
    )?;
    let at_m = ranged(
        ctx,
        "drive.road.at",
        needed("at", r.at, "start ahead of the front axle")?,
        "distance ahead of the front axle [m]",
        0.0,
        false,
        f64::MAX,
    )?;
    use carvib_signal::road::Track;
    let track = one_of(
        ctx,
        "drive.road.track",
        r.track.as_deref(),
        None,
        &[
            ("both", "", None),
            ("left", "", Some(Track::Left)),
            ("right", "", Some(Track::Right)),
        ],
    )?;
    let passed = at_m + length_m + d.wheelbase_m;
    if !(passed <= d.speed_mps * d.duration_s) {
        return Err(ctx.err(
            "scenario.duration",
            &format!(
                "{} s at {} km/h drives {} m, but the rear axle passes the end of the {kind} only after `drive.road.at` + `drive.road.length` + wheelbase = {} + {} + {} = {} m: expected a duration of at least {} s",
                num(d.duration_s),
                num(d.speed_kmh),
                approx(d.speed_mps * d.duration_s),
                num(at_m),
                num(length_m),
                approx(d.wheelbase_m),
                approx(passed),
                approx((passed / d.speed_mps * 100.0).ceil() / 100.0)
            ),
        ));
    }
    use carvib_signal::road::Obstacle;
    let obstacle = match kind {
        "cleat" => Obstacle::Cleat {
            height_m: h,
            length_m,
        },
        "bump" => Obstacle::Bump {
            height_m: h,
            length_m,
        },
        _ => Obstacle::Pothole {
            depth_m: h,
            length_m,
        },
    };
    Ok(DriveRoad::Obstacle {
        obstacle,
        at_m,
        track,
    })
}

/// Reads a measured road profile: a header `distance, left, right` (case-insensitive),
/// then rows of distance and left and right heights [m], distances strictly increasing
/// from 0, |height| <= 0.5 m, at least two rows; resampled linearly onto a uniform grid
/// whose spacing is the file's smallest spacing clamped to [1 mm, 50 mm]. The profile
/// must cover the drive: speed × duration + wheelbase.
fn read_road_table(path: &Path, d: &Drive, ctx: &Ctx) -> Result<RoadTable, ModelError> {
    let ((left, right), x) = read_table(
        path,
        ctx,
        "drive.road.file",
        ("distance", "m"),
        "`distance, left, right`",
        |hl, header, names| {
            let lower: Vec<String> = names.iter().map(|n| n.to_ascii_lowercase()).collect();
            if lower != ["distance", "left", "right"] {
                return Err(file_err(
                    path,
                    Some(hl),
                    format!("expected a header `distance, left, right`, found `{header}`"),
                ));
            }
            Ok((Vec::new(), Vec::new()))
        },
        |(left, right): &mut (Vec<f64>, Vec<f64>), line, nums| {
            for &z in &nums[1..] {
                if z.abs() > MAX_ROAD_HEIGHT_M {
                    return Err(file_err(
                        path,
                        Some(line),
                        format!("height {z} m: more than {MAX_ROAD_HEIGHT_M} m (expected metres)"),
                    ));
                }
            }
            left.push(nums[1]);
            right.push(nums[2]);
            Ok(())
        },
    )?;
    if x.len() < 2 {
        return Err(file_err(
            path,
            None,
            format!("expected at least two rows, found {}", x.len()),
        ));
    }
    let length_m = x[x.len() - 1];
    let needed_m = d.speed_mps * d.duration_s + d.wheelbase_m;
    if length_m < needed_m {
        return Err(ctx.err(
            "drive.road.file",
            &format!(
                "the profile `{}` is {} m long; the drive needs {} m (`drive.speed` × `scenario.duration` + wheelbase = {} m/s × {} s + {} m)",
                path.display(),
                num(length_m),
                approx(needed_m),
                approx(d.speed_mps),
                num(d.duration_s),
                approx(d.wheelbase_m)
            ),
        ));
    }
    let dx_m = x
        .windows(2)
        .map(|w| w[1] - w[0])
        .fold(f64::INFINITY, f64::min)
        .clamp(MIN_ROAD_DX_M, MAX_ROAD_DX_M);
    let count = (length_m / dx_m + 1e-9).floor() + 1.0;
    if !(count <= MAX_ROAD_TABLE_SAMPLES as f64) {
        return Err(ctx.err(
            "drive.road.file",
            &format!(
                "the profile `{}` of {} m at {} m spacing (its smallest) gives {} samples, more than the limit of {MAX_ROAD_TABLE_SAMPLES}",
                path.display(),
                num(length_m),
                num(dx_m),
                num(count)
            ),
        ));
    }
    let n = count as usize;
    let (mut l, mut r) = (Vec::with_capacity(n), Vec::with_capacity(n));
    let mut k = 0;
    for i in 0..n {
        let xi = (i as f64 * dx_m).min(length_m);
        while k + 2 < x.len() && x[k + 1] < xi {
            k += 1;
        }
        let w = ((xi - x[k]) / (x[k + 1] - x[k])).clamp(0.0, 1.0);
        l.push(left[k] + w * (left[k + 1] - left[k]));
        r.push(right[k] + w * (right[k + 1] - right[k]));
    }
    Ok(RoadTable {
        file: path.to_path_buf(),
        dx_m,
        left: l,
        right: r,
    })
}

/// Tyres by axle: (all, front axle, rear axle), sorted left to right (y ascending).
/// The front axle is the one with the smallest wheel x (x points rearward).
pub fn axles(model: &Model) -> (Vec<usize>, Vec<usize>, Vec<usize>) {
    let x = |t: usize| model.bodies[model.tyres[t].wheel].cog.x;
    let y = |t: usize| model.bodies[model.tyres[t].wheel].cog.y;
    let all: Vec<usize> = (0..model.tyres.len()).collect();
    let (xmin, xmax) = all
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &t| {
            (a.min(x(t)), b.max(x(t)))
        });
    let mid = 0.5 * (xmin + xmax);
    let mut front: Vec<usize> = all.iter().copied().filter(|&t| x(t) <= mid).collect();
    let mut rear: Vec<usize> = all.iter().copied().filter(|&t| x(t) > mid).collect();
    front.sort_by(|a, b| y(*a).total_cmp(&y(*b)));
    rear.sort_by(|a, b| y(*a).total_cmp(&y(*b)));
    (all, front, rear)
}

fn shaker_rig(s: &RawShaker, model: &Model, ctx: &Ctx, nyquist: f64) -> Result<Shaker, ModelError> {
    let body = model
        .body_index(&s.body)
        .ok_or_else(|| ctx.err("shaker.body", &format!("unknown body `{}`", s.body)))?;
    finite(ctx, "shaker.at", &s.at)?;
    let point = vec3(s.at);
    let cog = model.bodies[body].cog;
    if !((point - cog).norm() <= MAX_REACH_M) {
        return Err(ctx.err(
            "shaker.at",
            &format!(
                "shaker point is not plausible for `{}`: more than {MAX_REACH_M} m from its CoG (`bodies.{}.cog` = [{}, {}, {}])",
                s.body, s.body, cog.x, cog.y, cog.z
            ),
        ));
    }
    let axis = axis(ctx, "shaker.axis", &s.axis)?;
    let rms = ranged(
        ctx,
        "shaker.rms",
        s.rms,
        "force RMS [N] (a laboratory shaker)",
        MIN_SHAKER_RMS_N,
        false,
        MAX_SHAKER_RMS_N,
    )?;
    let band = s.band;
    if !(band[0] >= 0.0 && band[1] > band[0] && band[1].is_finite()) {
        return Err(ctx.err(
            "shaker.band",
            &format!(
                "expected [low, high] with 0 <= low < high [Hz], found [{}, {}]",
                num(band[0]),
                num(band[1])
            ),
        ));
    }
    if band[1] > nyquist {
        return Err(ctx.err(
            "shaker.band",
            &format!(
                "upper band edge {} Hz is above the Nyquist frequency {} Hz (half of `simulation.sample_rate`)",
                num(band[1]),
                num(nyquist)
            ),
        ));
    }
    Ok(Shaker {
        body,
        point,
        axis,
        rms,
        band,
        excitation: ShakerExcitation::Noise,
    })
}

/// Most realisations × periods of a multisine (each realisation is a run from rest).
const MAX_MULTISINE_PERIODS: usize = 10_000;

fn multisine_spec(
    m: &RawMultisine,
    model: &Model,
    ctx: &Ctx,
    section: &str,
    band_default: [f64; 2],
    rms_default: f64,
) -> Result<MultisineSpec, ModelError> {
    let key = |k: &str| format!("{section}.{k}");
    let nyquist = model.simulation.sample_rate / 2.0;
    let band = m.band.unwrap_or(band_default);
    if !(band[0] >= 0.0 && band[1] > band[0] && band[1] <= nyquist) {
        return Err(ctx.err(
            &key("band"),
            &format!(
                "expected [low, high] with 0 <= low < high <= {} Hz (Nyquist), found [{}, {}]",
                num(nyquist),
                num(band[0]),
                num(band[1])
            ),
        ));
    }
    let resolution_hz = positive(ctx, &key("resolution"), m.resolution, "line spacing [Hz]")?;
    for (what, rate) in [
        ("1/`simulation.dt`", 1.0 / model.simulation.dt),
        ("`simulation.sample_rate`", model.simulation.sample_rate),
    ] {
        if carvib_signal::multisine::period_samples(rate, resolution_hz).is_err() {
            return Err(ctx.err(
                &key("resolution"),
                &format!(
                    "the period 1/{} s must be a whole number of samples at {what} = {} Hz",
                    num(resolution_hz),
                    num(rate)
                ),
            ));
        }
    }
    if band[1] - band[0] < resolution_hz {
        return Err(ctx.err(
            &key("band"),
            "narrower than one line spacing (`resolution`): no excited line",
        ));
    }
    let rms = positive(ctx, &key("rms"), m.rms.unwrap_or(rms_default), "RMS")?;
    use carvib_signal::multisine::Phases;
    let phases = one_of(
        ctx,
        &key("phases"),
        m.phases.as_deref(),
        Phases::Random,
        &[
            ("random", "", Phases::Random),
            ("schroeder", "", Phases::Schroeder),
        ],
    )?;
    let amplitude = m.amplitude.clone().unwrap_or_default();
    for (i, p) in amplitude.iter().enumerate() {
        if !(p[0].is_finite() && p[1] > 0.0 && p[1].is_finite())
            || (i > 0 && !(p[0] > amplitude[i - 1][0]))
        {
            return Err(ctx.err(
                &key("amplitude"),
                &format!(
                    "expected [frequency Hz, relative amplitude > 0] pairs with increasing frequencies, found [{}, {}] at {i}",
                    num(p[0]),
                    num(p[1])
                ),
            ));
        }
    }
    let realisations = m.realisations.unwrap_or(2);
    let periods = m.periods.unwrap_or(2);
    let max_transient_periods = m.max_transient_periods.unwrap_or(10);
    if periods == 0 {
        return Err(ctx.err(&key("periods"), "expected at least one period"));
    }
    if realisations == 0 {
        return Err(ctx.err(&key("realisations"), "expected at least one realisation"));
    }
    if phases == carvib_signal::multisine::Phases::Schroeder && realisations > 1 {
        return Err(ctx.err(
            &key("realisations"),
            "Schroeder phases give one deterministic signal: realisations = 1",
        ));
    }
    let total = realisations * (periods + max_transient_periods + 1);
    if total > MAX_MULTISINE_PERIODS || total as f64 / resolution_hz > MAX_DURATION_S {
        return Err(ctx.err(
            section,
            &format!(
                "{realisations} realisations × ({periods} + {max_transient_periods} transient + 1) periods of {} s: longer than the limit of {MAX_DURATION_S} s per run",
                num(1.0 / resolution_hz)
            ),
        ));
    }
    let transient_tolerance = ranged(
        ctx,
        &key("transient_tolerance"),
        m.transient_tolerance.unwrap_or(0.01),
        "relative period-to-period difference",
        0.0,
        true,
        1.0,
    )?;
    Ok(MultisineSpec {
        band,
        resolution_hz,
        rms,
        amplitude,
        phases,
        realisations,
        periods,
        transient_tolerance,
        max_transient_periods,
    })
}

fn adaptive(
    a: Option<&RawAdaptive>,
    ctx: &Ctx,
    section: &str,
) -> Result<Option<AdaptiveSettle>, ModelError> {
    let Some(a) = a else { return Ok(None) };
    let key = |k: &str| format!("{section}.{k}");
    let tolerance = ranged(
        ctx,
        &key("tolerance"),
        a.tolerance.unwrap_or(0.01),
        "relative amplitude change",
        0.0,
        true,
        0.5,
    )?;
    let min_settle_s = ranged(
        ctx,
        &key("min_settle"),
        a.min_settle.unwrap_or(0.0),
        "time [s]",
        0.0,
        false,
        MAX_DURATION_S,
    )?;
    let max_settle_s = ranged(
        ctx,
        &key("max_settle"),
        a.max_settle.unwrap_or(5.0),
        "time [s]",
        min_settle_s,
        false,
        MAX_DURATION_S,
    )?;
    let block_periods = a.block_periods.unwrap_or(0);
    if block_periods > 10_000 {
        return Err(ctx.err(
            &key("block_periods"),
            "expected 0 (half the measure window) to 10000 whole periods",
        ));
    }
    Ok(Some(AdaptiveSettle {
        tolerance,
        min_settle_s,
        max_settle_s,
        block_periods,
        measure_after: a.measure_after.unwrap_or(false),
    }))
}

fn tyre_index(model: &Model, ctx: &Ctx, key: &str, name: &str) -> Result<usize, ModelError> {
    model
        .tyres
        .iter()
        .position(|t| t.name == name)
        .ok_or_else(|| {
            let names: Vec<&str> = model.tyres.iter().map(|t| t.name.as_str()).collect();
            ctx.err(
                key,
                &format!("unknown tyre `{name}`; the tyres are: {}", names.join(", ")),
            )
        })
}

fn post_amplitude(ctx: &Ctx, key: &str, a: f64) -> Result<f64, ModelError> {
    positive(ctx, key, a, "post amplitude [m]")?;
    if a > MAX_POST_STROKE_M {
        return Err(ctx.err(key, "more than 50 mm: expected metres (1 mm = 0.001)"));
    }
    ranged(
        ctx,
        key,
        a,
        "post amplitude [m]",
        MIN_POST_STROKE_M,
        false,
        MAX_POST_STROKE_M,
    )
}

fn schedule(
    r: &RawSchedule,
    ctx: &Ctx,
    section: &str,
    nyquist: f64,
) -> Result<SteppedSineSchedule, ModelError> {
    let key = |k: &str| format!("{section}.{k}");
    ranged(
        ctx,
        &key("start"),
        r.start,
        "start frequency [Hz]",
        MIN_SINE_HZ,
        false,
        nyquist,
    )?;
    positive(ctx, &key("step"), r.step, "frequency step [Hz]")?;
    if !r.stop.is_finite() {
        return Err(ctx.err(
            &key("stop"),
            &format!("expected a finite stop frequency [Hz], found {}", r.stop),
        ));
    }
    if !(r.stop >= r.start) {
        return Err(ctx.err(
            &key("stop"),
            &format!(
                "stop frequency {} Hz below the start `{}` = {} Hz",
                num(r.stop),
                key("start"),
                num(r.start)
            ),
        ));
    }
    if r.stop > nyquist {
        return Err(ctx.err(
            &key("stop"),
            &format!(
                "{} Hz is above the Nyquist frequency {} Hz (half of `simulation.sample_rate`)",
                num(r.stop),
                num(nyquist)
            ),
        ));
    }
    let s = SteppedSineSchedule {
        start_hz: r.start,
        stop_hz: r.stop,
        step_hz: r.step,
        settle_s: ranged(
            ctx,
            &key("settle_time"),
            r.settle_time,
            "time [s]",
            0.0,
            false,
            MAX_DURATION_S,
        )?,
        settle_cycles: ranged(
            ctx,
            &key("settle_cycles"),
            r.settle_cycles,
            "number of cycles",
            0.0,
            false,
            MAX_CYCLES,
        )?,
        measure_cycles: ranged(
            ctx,
            &key("measure_cycles"),
            r.measure_cycles,
            "number of cycles",
            1.0,
            false,
            MAX_CYCLES,
        )?,
        measure_s: ranged(
            ctx,
            &key("measure_time"),
            r.measure_time,
            "time [s]",
            0.0,
            false,
            MAX_DURATION_S,
        )?,
    };
    // Counted in f64 first: a tiny step must not overflow the count (`len` would).
    let count = (r.stop - r.start) / r.step;
    match (count < MAX_STEPS as f64).then(|| s.len()).flatten() {
        Some(n) if n < 2 => {
            return Err(ctx.err(
                &key("stop"),
                &format!(
                    "a stepped sine needs at least two steps for an FRF: start {} Hz, stop {} Hz, step {} Hz give {n}",
                    num(r.start),
                    num(r.stop),
                    num(r.step)
                ),
            ))
        }
        Some(n) if n <= MAX_STEPS => {}
        _ => {
            return Err(ctx.err(
                &key("step"),
                &format!(
                    "{}..{} Hz in {} Hz steps gives more than {MAX_STEPS} steps",
                    num(r.start),
                    num(r.stop),
                    num(r.step)
                ),
            ))
        }
    }
    let d = s.duration_s();
    if !(d <= MAX_DURATION_S) {
        return Err(ctx.err(
            section,
            &format!(
                "the schedule lasts {} s, longer than the limit of {MAX_DURATION_S} s per run: {} steps (`start`, `stop`, `step`), each settling `settle_time` / `settle_cycles` and measuring `measure_cycles` / `measure_time`",
                num(d.round()),
                s.len().unwrap_or(0)
            ),
        ));
    }
    Ok(s)
}

/// An error inside a data file: names the file and the 1-based line.
fn file_err(path: &Path, line: Option<usize>, message: String) -> ModelError {
    ModelError::Table {
        at: crate::Location::file(path).at_line(line),
        why: message,
    }
}

/// Reads a CSV of numbers (`file_key`: the scenario key naming the file). Blank lines and
/// lines starting with `#` are skipped; the first other line is the header, checked by
/// `header` (1-based line, text, trimmed comma-separated names), which gives the table's
/// state; then each row must hold as many finite numbers as the header has names, with
/// the first column (`first`: its name and unit) strictly increasing from 0 (within 1e-9),
/// and is checked by `row` (state, line, numbers). Returns the state and the first column.
fn read_table<T>(
    path: &Path,
    ctx: &Ctx,
    file_key: &str,
    first: (&str, &str),
    empty: &str,
    header: impl FnOnce(usize, &str, &[&str]) -> Result<T, ModelError>,
    mut row: impl FnMut(&mut T, usize, &[f64]) -> Result<(), ModelError>,
) -> Result<(T, Vec<f64>), ModelError> {
    let (name, unit) = first;
    let text = crate::read_text(path, crate::MAX_TABLE_BYTES)
        .map_err(|e| ctx.err(file_key, &format!("cannot read `{}`: {e}", path.display())))?;
    let mut rows = text
        .lines()
        .enumerate()
        .filter(|(_, l)| !l.trim().is_empty() && !l.trim_start().starts_with('#'));
    let (hl, head) = rows
        .next()
        .ok_or_else(|| file_err(path, None, format!("empty file: expected a header {empty}")))?;
    let names: Vec<&str> = head.split(',').map(|s| s.trim()).collect();
    let mut state = header(hl + 1, head, &names)?;
    let mut firsts = Vec::new();
    for (i, line) in rows {
        let vals: Vec<&str> = line.split(',').map(|s| s.trim()).collect();
        if vals.len() != names.len() {
            return Err(file_err(
                path,
                Some(i + 1),
                format!("expected {} values, found {}", names.len(), vals.len()),
            ));
        }
        let mut nums = Vec::with_capacity(vals.len());
        for v in &vals {
            let x: f64 = v
                .parse()
                .ok()
                .filter(|x: &f64| x.is_finite())
                .ok_or_else(|| {
                    file_err(
                        path,
                        Some(i + 1),
                        format!("expected a finite number, found `{v}`"),
                    )
                })?;
            nums.push(x);
        }
        if let Some(&last) = firsts.last() {
            if !(nums[0] > last) {
                return Err(file_err(
                    path,
                    Some(i + 1),
                    format!("{name} {} {unit} does not increase", nums[0]),
                ));
            }
        } else if nums[0].abs() > 1e-9 {
            return Err(file_err(
                path,
                Some(i + 1),
                format!("the first {name} must be 0, found {} {unit}", nums[0]),
            ));
        }
        row(&mut state, i + 1, &nums)?;
        firsts.push(nums[0]);
    }
    Ok((state, firsts))
}

/// Reads a CSV of post displacements: a header `time, <tyre>, <tyre>, ...` (any subset of
/// the model's tyres, metres), then one row per sample with strictly increasing times
/// from 0. `#` starts a comment line.
fn read_post_table(path: &Path, model: &Model, ctx: &Ctx) -> Result<PostTable, ModelError> {
    let (columns, times) = read_table(
        path,
        ctx,
        "four_post.table.file",
        ("time", "s"),
        "`time, fl, fr, ...`",
        |hl, header, names| {
            if names.first().map(|s| s.to_ascii_lowercase()) != Some("time".into())
                || names.len() < 2
            {
                return Err(file_err(
                    path,
                    Some(hl),
                    format!("expected a header `time, <tyre>, ...`, found `{header}`"),
                ));
            }
            let mut columns: Vec<(usize, Vec<f64>)> = Vec::new();
            for n in &names[1..] {
                let t = model
                    .tyres
                    .iter()
                    .position(|t| t.name == *n)
                    .ok_or_else(|| {
                        let all: Vec<&str> = model.tyres.iter().map(|t| t.name.as_str()).collect();
                        file_err(
                            path,
                            Some(hl),
                            format!(
                                "unknown tyre `{n}` in the header; the tyres are: {}",
                                all.join(", ")
                            ),
                        )
                    })?;
                if columns.iter().any(|(c, _)| *c == t) {
                    return Err(file_err(
                        path,
                        Some(hl),
                        format!("tyre `{n}` appears twice"),
                    ));
                }
                columns.push((t, Vec::new()));
            }
            Ok(columns)
        },
        |columns, line, nums| {
            for (c, &x) in columns.iter_mut().zip(&nums[1..]) {
                if x.abs() > MAX_POST_STROKE_M {
                    return Err(file_err(
                        path,
                        Some(line),
                        format!("{x} m: more than 50 mm of post travel (expected metres)"),
                    ));
                }
                c.1.push(x);
            }
            Ok(())
        },
    )?;
    if times.len() < 2 {
        return Err(file_err(path, None, "expected at least two samples".into()));
    }
    if *times.last().unwrap() > MAX_DURATION_S {
        return Err(file_err(
            path,
            None,
            format!("lasts longer than the limit of {MAX_DURATION_S} s per run"),
        ));
    }
    Ok(PostTable {
        file: path.to_path_buf(),
        times,
        columns,
    })
}

/// The option `value` names at `key` (`None`: `default`). Otherwise an error that lists the
/// options (`(name, what it means or "", value)`): `expected "a" (…), "b" or "c", found "x"`.
fn one_of<T: Copy>(
    ctx: &Ctx,
    key: &str,
    value: Option<&str>,
    default: T,
    options: &[(&str, &str, T)],
) -> Result<T, ModelError> {
    let Some(v) = value else {
        return Ok(default);
    };
    if let Some((_, _, t)) = options.iter().find(|(name, _, _)| *name == v) {
        return Ok(*t);
    }
    let names: Vec<String> = options
        .iter()
        .map(|(name, what, _)| match *what {
            "" => format!("\"{name}\""),
            w => format!("\"{name}\" ({w})"),
        })
        .collect();
    let list = match names.split_last() {
        Some((last, rest)) if !rest.is_empty() => format!("{} or {last}", rest.join(", ")),
        _ => names.concat(),
    };
    Err(ctx.err(key, &format!("expected {list}, found \"{v}\"")))
}
