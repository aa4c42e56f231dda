//! carvib's vehicle model: scene files (TOML) in, a validated model out.
//!
//! A [`Model`] is the compiled, immutable description of a multibody vibration model
//! (MuJoCo's `mjModel` idea): every reference resolved to an index, every value in SI
//! units, every check done. A [`Scenario`] is a model plus the rig that drives it
//! (shaker, hydropuls) and the analysis settings. Nothing here knows about Rapier.
//!
//! Conventions (MODEL.md): x rearward, y right, z up, origin on the ground midway
//! between the front contact points. All coordinates are in the design position, which
//! is the static equilibrium under gravity.

mod error;
mod exact;
pub mod params;
mod rig_rules;
mod rig_section;
mod scene;

pub use error::{Located, Location, ModelError};
pub use rig_rules::shaker_record_s;
pub use rig_section::{axles, MAX_DURATION_S};

pub use nalgebra::{Unit, Vector3};
pub use params::{Param, SceneParams};
pub use scene::{limits, load_model, load_scenario, load_scenario_with, num};

/// The largest scene or scenario file read [bytes] (the shipped ones are ~10 kB): a
/// device (`/dev/zero`) or a runaway generated file is refused instead of filling memory.
pub const MAX_SCENE_BYTES: u64 = 4 << 20;
/// The largest data file (road table, four-post table) read [bytes].
pub const MAX_TABLE_BYTES: u64 = 256 << 20;

/// Reads a text input of at most `limit` bytes (devices and FIFOs included: read up to
/// the limit, never further).
pub fn read_text(path: &std::path::Path, limit: u64) -> std::io::Result<String> {
    use std::io::Read;
    let f = std::fs::File::open(path)?;
    let mut text = String::new();
    f.take(limit + 1).read_to_string(&mut text)?;
    if text.len() as u64 > limit {
        return Err(std::io::Error::new(
            std::io::ErrorKind::InvalidData,
            format!(
                "larger than the limit of {} MB for this kind of file (or not a regular file)",
                limit >> 20
            ),
        ));
    }
    Ok(text)
}
use std::path::PathBuf;

/// A rigid body. Its frame sits at the CoG with axes parallel to the world axes in the
/// design position; `inertia` holds the principal moments about those axes.
#[derive(Debug, Clone)]
pub struct Body {
    pub name: String,
    /// [kg]; 0 only for a declared massless link (a kinematic frame such as a hub).
    pub mass: f64,
    /// Ixx, Iyy, Izz about the CoG [kg m^2].
    pub inertia: Vector3<f64>,
    /// CoG in the design position [m].
    pub cog: Vector3<f64>,
    pub massless: bool,
    /// Drawing only (3D view).
    pub shape: Option<Shape>,
    /// Orientation of the drawing in the body frame (rotation vector [rad]).
    pub shape_rotation: Vector3<f64>,
}

#[derive(Debug, Clone, PartialEq)]
pub enum Shape {
    /// Full edge lengths along x, y, z [m].
    Box([f64; 3]),
    /// Plate (windscreen): a thin box.
    Plate([f64; 3]),
    /// Wheel: diameter and width, axis along y [m].
    Cylinder { diameter: f64, width: f64 },
}

/// Either the fixed ground or a body (by index into [`Model::bodies`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Attach {
    Ground,
    Body(usize),
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DofKind {
    Translation,
    Rotation,
}

/// Coulomb friction on a joint DOF with a breakaway (static) and a sliding (kinetic) level.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DryFriction {
    /// Breakaway force/torque [N or Nm].
    pub static_level: f64,
    /// Sliding force/torque [N or Nm].
    pub kinetic_level: f64,
    /// Below this relative speed the DOF counts as stuck [m/s or rad/s].
    pub stick_velocity: f64,
}

/// One elementary DOF of a joint, in the order it is chained (parent side first).
#[derive(Debug, Clone, PartialEq)]
pub struct JointDof {
    pub kind: DofKind,
    /// Unit axis in world coordinates at the design position.
    pub axis: Unit<Vector3<f64>>,
    /// [N/m or Nm/rad]
    pub stiffness: f64,
    /// [Ns/m or Nms/rad]
    pub damping: f64,
    pub friction: Option<DryFriction>,
}

/// A tree joint: the child body moves relative to the parent through `dofs`, all acting
/// at `anchor`. Multi-DOF joints are chains of 1-DOF joints through massless links.
#[derive(Debug, Clone)]
pub struct Joint {
    pub name: String,
    pub parent: Attach,
    pub child: usize,
    pub anchor: Vector3<f64>,
    pub dofs: Vec<JointDof>,
}

/// One term of a spring's measured coordinate: the displacement of a body point along
/// an axis (translation) or the body's rotation about an axis, times `coefficient`.
#[derive(Debug, Clone, PartialEq)]
pub struct Term {
    pub attach: Attach,
    pub kind: DofKind,
    /// Body point (design position, world) for translation terms; unused for rotation.
    pub point: Vector3<f64>,
    pub axis: Unit<Vector3<f64>>,
    pub coefficient: f64,
}

/// A force element that closes a loop of the tree (second engine mount, anti-roll bar):
/// a linear spring-damper on the coordinate `s = Σ coefficient·(term displacement)`.
/// The element force `F = -k (s - s_preload) - c ṡ` acts on each term with weight
/// `coefficient`, so action equals reaction.
#[derive(Debug, Clone)]
pub struct Spring {
    pub name: String,
    pub stiffness: f64,
    pub damping: f64,
    pub terms: Vec<Term>,
}

/// A tyre–road contact on a wheel body.
#[derive(Debug, Clone)]
pub struct Tyre {
    pub name: String,
    pub wheel: usize,
    /// Resolved path of the `.tir` property file.
    pub property_file: PathBuf,
    /// Numeric property-file keys replaced by the scene (`[tyres.<name>.tir]`).
    pub tir_overrides: Vec<(String, f64)>,
}

/// An accelerometer: measures the acceleration of a body point along a body-fixed axis
/// (vibration acceleration, gravity excluded, as an AC-coupled accelerometer).
#[derive(Debug, Clone)]
pub struct Sensor {
    pub name: String,
    pub body: usize,
    pub point: Vector3<f64>,
    pub axis: Unit<Vector3<f64>>,
}

/// Solver and output settings.
#[derive(Debug, Clone, PartialEq)]
pub struct SimSettings {
    /// Time step [s].
    pub dt: f64,
    /// Rapier solver iterations (substeps) per step.
    pub substeps: usize,
    /// Sensor output rate [Hz]; must divide 1/dt.
    pub sample_rate: f64,
}

/// The validated model.
#[derive(Debug, Clone)]
pub struct Model {
    pub name: String,
    /// The scene file the model was read from.
    pub source: PathBuf,
    /// Text of every file the model was read from (for recordings' metadata).
    pub source_texts: Vec<(PathBuf, String)>,
    pub gravity: Vector3<f64>,
    pub bodies: Vec<Body>,
    pub joints: Vec<Joint>,
    pub springs: Vec<Spring>,
    pub tyres: Vec<Tyre>,
    pub sensors: Vec<Sensor>,
    pub simulation: SimSettings,
}

impl Model {
    pub fn body_index(&self, name: &str) -> Option<usize> {
        self.bodies.iter().position(|b| b.name == name)
    }
    /// Index of the joint whose child is `body`, if any (the root has none).
    pub fn parent_joint(&self, body: usize) -> Option<usize> {
        self.joints.iter().position(|j| j.child == body)
    }
    /// The body that is no body's child (free-floating, or joined to ground).
    pub fn root(&self) -> usize {
        (0..self.bodies.len())
            .find(|&b| {
                self.parent_joint(b)
                    .is_none_or(|j| self.joints[j].parent == Attach::Ground)
            })
            .expect("validated model has a root")
    }
    pub fn total_mass(&self) -> f64 {
        self.bodies.iter().map(|b| b.mass).sum()
    }
}

/// A point force on a body along a body-fixed axis (the shaker's stinger).
#[derive(Debug, Clone)]
pub struct Shaker {
    pub body: usize,
    pub point: Vector3<f64>,
    pub axis: Unit<Vector3<f64>>,
    /// Force RMS [N].
    pub rms: f64,
    /// Excitation band [Hz].
    pub band: [f64; 2],
    /// White noise (default) or a periodic multisine (`[shaker.multisine]`).
    pub excitation: ShakerExcitation,
}

/// What the shaker drives.
#[derive(Debug, Clone, PartialEq)]
pub enum ShakerExcitation {
    /// Band-limited Gaussian white noise of `rms` in `band` (Welch H1).
    Noise,
    /// Periodic multisine, M realisations × P periods (robust BLA).
    Multisine(MultisineSpec),
}

pub use rig_section::{AdaptiveSettle, MultisineSpec};

/// Displacement posts under the tyres (four-post road rig; the hydropuls test is its
/// stepped-sine case with two posts moving out of phase).
#[derive(Debug, Clone)]
pub struct FourPost {
    pub drive: PostDrive,
}

/// What moves the posts.
#[derive(Debug, Clone)]
pub enum PostDrive {
    /// Phase-continuous stepped sine: post `tyre` moves `amplitude·sin(φ(t) + phase)`;
    /// tyres without a post stand on fixed ground.
    SteppedSine {
        amplitude: f64,
        posts: Vec<SinePost>,
        schedule: SteppedSineSchedule,
        /// Data-driven settling per step (`adaptive = {..}`); `None` = the fixed schedule.
        adaptive: Option<AdaptiveSettle>,
    },
    /// Periodic multisine displacement of the posts (`[four_post.multisine]`): every post
    /// moves the same multisine (RMS `spec.rms` [m]) shifted by its phase.
    Multisine {
        posts: Vec<SinePost>,
        spec: MultisineSpec,
    },
    /// An ISO 8608 random road driven over at `speed`: left and right tracks, the rear
    /// posts see the front ones' profile delayed by wheelbase/speed.
    Road(RoadDrive),
    /// Measured post displacements: times and one column per tyre (missing tyres fixed).
    Table(PostTable),
}

/// One post of a stepped sine.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SinePost {
    pub tyre: usize,
    /// Phase of this post [deg] (hydropuls: left 0, right 180).
    pub phase_deg: f64,
}

/// Track coupling of a random road.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Tracks {
    /// Left and right profiles statistically independent.
    Independent,
    /// Left and right coherent at long wavelengths (isotropic-surface coherence model).
    Coherent,
    /// Both tracks identical (pure heave/pitch input).
    Identical,
}

#[derive(Debug, Clone, PartialEq)]
pub struct RoadDrive {
    /// ISO 8608 class, 'A' ..= 'H'.
    pub class: char,
    /// Vehicle speed [m/s].
    pub speed_mps: f64,
    pub tracks: Tracks,
    /// Spatial band of the generated profile [cycles/m].
    pub band_cycles_per_m: [f64; 2],
    /// Duration of the run [s] (settling included).
    pub duration_s: f64,
    /// Track width for the coherence model [m] (from the tyre positions).
    pub track_width_m: f64,
}

#[derive(Debug, Clone, PartialEq)]
pub struct PostTable {
    pub file: PathBuf,
    /// Sample times [s], strictly increasing, starting at 0.
    pub times: Vec<f64>,
    /// Per column: the tyre and its displacements [m].
    pub columns: Vec<(usize, Vec<f64>)>,
}

/// The stepped-sine schedule of carvib-signal (one schedule for every rig).
pub use carvib_signal::SteppedSineSchedule;

#[derive(Debug, Clone)]
pub enum Rig {
    /// No excitation (a model file on its own).
    None,
    Shaker(Shaker),
    FourPost(FourPost),
    Drive(DriveTest),
}

/// The car driven at a constant speed over a road (`[drive]`): it starts rolling at the
/// speed and a PI speed controller applies drive torque at the driven axle's wheels.
/// No steering DOF is modelled: the wheels stay straight.
#[derive(Debug, Clone, PartialEq)]
pub struct DriveTest {
    /// Vehicle speed [m/s] (`drive.speed`, given in km/h).
    pub speed_mps: f64,
    pub driven_axle: Axle,
    /// PI speed controller: total drive torque over the driven axle per speed error
    /// [Nm/(m/s)] and per integrated speed error [Nm/m].
    pub kp: f64,
    pub ki: f64,
    /// Simulated time [s] (`scenario.duration`, required), settling included.
    pub duration_s: f64,
    pub road: DriveRoad,
    /// Aerodynamic drag and lift (`[drive.aero]`); `None`: no air forces (a drum-like
    /// test with rolling resistance only).
    pub aero: Option<Aero>,
    /// How the tyres read the road (`drive.enveloping`, default basic).
    pub enveloping: Enveloping,
    /// The tyres' structure (`drive.tyre_model`, default point contact).
    pub tyre_model: TyreStructure,
}

/// The tyres' structure in a drive (`drive.tyre_model`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TyreStructure {
    /// `"point"`: the MF contact on the wheel (carcass springs only).
    #[default]
    Point,
    /// `"rigid_ring"`: MF-Swift's in-plane belt, a rigid ring on sidewall springs with the
    /// contact on the ring (`carvib_tyre::ring`).
    RigidRing,
}

/// The tyres' effective road in a drive (`drive.enveloping`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Enveloping {
    /// `"basic"`: the moving average over the footprint.
    #[default]
    Basic,
    /// `"cam"`: the tandem elliptical-cam follower (MF-Swift's effective road).
    Cam,
}

/// Air forces on the travelling car (`[drive.aero]`), from the speed through still air:
/// drag D = ½ρ·CdA·v² rearwards at the centre of pressure (its height pitches the car
/// nose-up and moves load to the rear axle), lift L = ½ρ·ClA·v² up at each axle.
#[derive(Debug, Clone, PartialEq)]
pub struct Aero {
    /// Drag area Cd·A [m²] (`cd_a`).
    pub cd_a_m2: f64,
    /// Lift areas Cl·A at the front and the rear axle [m²] (`cl_a_front`, `cl_a_rear`;
    /// negative = downforce).
    pub cl_a_front_m2: f64,
    pub cl_a_rear_m2: f64,
    /// Air density [kg/m³] (`air_density`, default 1.204: 20 °C at sea level).
    pub air_density: f64,
    /// Height of the drag's line of action above the ground [m] (`height`).
    pub height_m: f64,
}

impl Aero {
    /// Dynamic pressure ½ρv² [Pa] at the speed `v` [m/s].
    pub fn dynamic_pressure(&self, v: f64) -> f64 {
        0.5 * self.air_density * v * v
    }
    /// Drag force [N] at the speed `v` [m/s] (opposing the motion).
    pub fn drag(&self, v: f64) -> f64 {
        self.cd_a_m2 * self.dynamic_pressure(v)
    }
    /// Lift forces at the front and rear axle [N] (up +) at the speed `v` [m/s].
    pub fn lift(&self, v: f64) -> (f64, f64) {
        let q = self.dynamic_pressure(v);
        (self.cl_a_front_m2 * q, self.cl_a_rear_m2 * q)
    }
}

/// An axle of the car (`drive.driven_axle`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Axle {
    Front,
    Rear,
}

/// The road of a drive (`[drive.road]`, `kind = ...`).
#[derive(Debug, Clone, PartialEq)]
pub enum DriveRoad {
    Flat,
    /// ISO 8608 random profile per track (the four-post rig's generator and options).
    Random(RandomRoad),
    /// One obstacle on a flat road; its start `at_m` ahead of the front axle's start
    /// position; across both tracks (`track` None) or one.
    Obstacle {
        obstacle: carvib_signal::road::Obstacle,
        at_m: f64,
        track: Option<carvib_signal::road::Track>,
    },
    /// A measured profile.
    Table(RoadTable),
}

/// An ISO 8608 random road under a drive (`kind = "iso8608"`).
#[derive(Debug, Clone, PartialEq)]
pub struct RandomRoad {
    /// ISO 8608 class 'A'..='H'.
    pub class: char,
    pub tracks: Tracks,
    pub band_cycles_per_m: [f64; 2],
    /// Track width for the coherence model [m] (from the tyre positions).
    pub track_width_m: f64,
}

/// A measured road profile (`kind = "table"`), resampled onto a uniform grid.
#[derive(Debug, Clone, PartialEq)]
pub struct RoadTable {
    pub file: PathBuf,
    /// Uniform spacing of the resampled profile [m]; left and right heights at i·dx_m from
    /// the profile's start (distance 0 = the front axle's start position) [m].
    pub dx_m: f64,
    pub left: Vec<f64>,
    pub right: Vec<f64>,
}

/// Friction state of the linearised model.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum FrictionMode {
    /// Friction DOFs locked (the breakaway force is never reached).
    Stuck,
    /// Friction DOFs free (friction force neglected: fully sliding).
    Sliding,
}

impl std::str::FromStr for FrictionMode {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "stuck" => Ok(FrictionMode::Stuck),
            "sliding" => Ok(FrictionMode::Sliding),
            _ => Err(format!("expected \"stuck\" or \"sliding\", found \"{s}\"")),
        }
    }
}

pub use carvib_signal::{Estimator, Window};

/// FRF settings of a scenario.
#[derive(Debug, Clone, PartialEq)]
pub struct Analysis {
    /// Frequency resolution [Hz].
    pub resolution_hz: f64,
    /// Minimum number of Welch averages.
    pub averages: usize,
    /// Segment overlap, 0..1.
    pub overlap: f64,
    pub window: Window,
    pub estimator: Estimator,
    /// Band of the FRF and resonance table [Hz].
    pub band: [f64; 2],
    /// Friction DOFs treated as stuck or sliding in the linear reference.
    pub friction: FrictionMode,
}

/// A model driven by a rig.
#[derive(Debug, Clone)]
pub struct Scenario {
    pub name: String,
    pub model: Model,
    pub rig: Rig,
    pub analysis: Analysis,
    /// Seed of every random signal.
    pub seed: u64,
    /// Transient discarded before recording analysis data [s].
    pub settle_s: f64,
    /// Simulated duration for broadband rigs [s]; derived from the analysis if absent.
    pub duration_s: Option<f64>,
    /// 3D view magnification of displacements.
    pub magnification: f64,
}
