//! The drive rig: the car rolls at a constant speed over a road on its MF-Tyre contacts.
//!
//! It starts rolling at the speed (every body translating, the wheels spinning at
//! speed / effective rolling radius) and a PI controller holds the speed with a drive
//! torque on the driven axle's wheels, its reaction on the body that carries that axle.
//! No steering DOF is modelled: the wheels stay straight, and a symmetric car on a level
//! road runs straight (checked, crates/carvib-sim/tests/driving.rs).
//!
//! Road: the profile is sampled under each wheel centre at its distance travelled and
//! filtered by the tyre's footprint (MF basic enveloping: the moving average over the
//! contact length 2a = 2√(R0·ρ) gives the effective height, its gradient the effective
//! forward slope, which tilts the contact normal — carvib_tyre::WheelKinematics), or with
//! `drive.enveloping = "cam"` the tandem elliptical cams of MF-Swift (height from the cams'
//! mean, the tilt from their difference; `RoadProfile::cam_enveloped`).
//! Distance s = 0 is the front axle's start position, growing forwards (the car drives
//! towards −x); a random road is the four-post rig's profile, read so that the same seed
//! gives both rigs the same road under the same tyre at the same time.
use crate::rig::split_blocks;
use crate::view::ViewKind;
use crate::{Block, BlockDriver, Error, NoLinearInput, Result, Rig, RigDeclaration, RigOptions};
use carvib_analysis::Method;
use carvib_mech::Mechanism;
use carvib_model::{
    Axle, DriveRoad, DriveTest, Enveloping, Model, Scenario, Tracks, TyreStructure,
};
use carvib_record::{ScalarChannel, Shape};
use carvib_signal::road::{RoadProfile, TandemCam, Track};
use carvib_sim::{Inputs, Simulation};
use carvib_tyre::RingTyre;
use std::f64::consts::PI;
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// Spacing of an obstacle's profile [m]: a few samples over a cleat's edge.
const OBSTACLE_DX_M: f64 = 0.002;
/// Recorded channels per tyre (after the vehicle channels).
pub(crate) const PER_TYRE: [(&str, &str, &str); 8] = [
    (
        "road_height",
        "m",
        "effective road height under the tyre (enveloped)",
    ),
    ("fz", "N", "tyre vertical load"),
    (
        "fx",
        "N",
        "tyre longitudinal force Fx (contact axes, forward +)",
    ),
    ("kappa", "1", "longitudinal slip κ (transient)"),
    (
        "wheel_force_longitudinal",
        "N",
        "road force on the wheel centre, forward + (the tilted normal's share included)",
    ),
    (
        "wheel_force_vertical",
        "N",
        "road force on the wheel centre, up +",
    ),
    ("my", "Nm", "rolling resistance moment My (contact axes)"),
    (
        "loaded_radius",
        "m",
        "wheel centre height above the effective road",
    ),
];
/// Vehicle channels: speed, drive torque, lateral position and yaw of the root body.
pub(crate) const VEHICLE: [(&str, &str, &str); 4] = [
    ("speed", "m/s", "forward speed of the root body"),
    (
        "drive_torque",
        "Nm",
        "drive torque over the driven axle (PI controller)",
    ),
    ("lateral_position", "m", "root body y position (drift)"),
    ("yaw", "rad", "root body yaw angle (heading drift)"),
];

/// Air-force channels, recorded after the tyres' when the drive has `[drive.aero]`.
pub(crate) const AERO: [(&str, &str, &str); 3] = [
    ("aero_drag", "N", "aerodynamic drag ½ρ·CdA·v² (rearwards)"),
    (
        "aero_lift_front",
        "N",
        "aerodynamic lift at the front axle (up +)",
    ),
    (
        "aero_lift_rear",
        "N",
        "aerodynamic lift at the rear axle (up +)",
    ),
];

/// Where the air forces act: the drag at the centre of pressure, the lifts at the axles,
/// each on the body that carries that point (points in the design position).
struct AeroPoints {
    aero: carvib_model::Aero,
    drag: (usize, nalgebra::Vector3<f64>),
    front: (usize, nalgebra::Vector3<f64>),
    rear: (usize, nalgebra::Vector3<f64>),
}

/// "20 mm × 20 mm cleat".
pub(crate) fn obstacle_name(o: &carvib_signal::road::Obstacle) -> String {
    use carvib_signal::road::Obstacle;
    let mm = |x: f64| format!("{:.0} mm", 1e3 * x);
    match *o {
        Obstacle::Cleat { height_m, length_m } => {
            format!("{} high, {} long cleat", mm(height_m), mm(length_m))
        }
        Obstacle::Bump { height_m, length_m } => {
            format!("{} high, {} long bump", mm(height_m), mm(length_m))
        }
        Obstacle::Pothole { depth_m, length_m } => {
            format!("{} deep, {} long pothole", mm(depth_m), mm(length_m))
        }
    }
}

/// What a tyre reads of the road.
struct TyreRoad {
    /// The effective road of this tyre (enveloped over its footprint); `None`: level.
    profile: Option<Arc<RoadProfile>>,
    /// The tandem cams' effective forward slope (`drive.enveloping = "cam"`); `None`: the
    /// gradient of `profile` (basic enveloping).
    slope: Option<Arc<RoadProfile>>,
    track: Track,
    /// Road distance of the tyre's design position (front axle 0, rear −wheelbase), plus
    /// the profile's own offset (a random road starts under the rear axle).
    s0: f64,
    /// Wheel centre x in the design position.
    x0: f64,
}

pub struct DriveRig {
    test: DriveTest,
    mech: Arc<Mechanism>,
    names: Vec<String>,
    roads: Vec<TyreRoad>,
    /// Driven tyres and the body that takes the drive torque's reaction.
    driven: Vec<usize>,
    carrier: usize,
    dt: f64,
    settle_s: f64,
    blocks: Vec<Block>,
    level: f64,
    description: String,
    /// Footprint length per tyre [m] (the enveloping window).
    footprints: Vec<f64>,
    aero: Option<AeroPoints>,
    /// The PI integral a block starts from: the drag's torque at the target speed on the
    /// driven wheels' static loaded radius (feed-forward, so that the speed does not sag
    /// while the integral builds up); 0 without air forces or integral gain.
    integral_start: f64,
    /// Rigid-ring belt per tyre (`drive.tyre_model = "rigid_ring"`), else empty.
    rings: Vec<RingTyre>,
}

/// The mechanism with rigid-ring tyres: each belt's mass and spin inertia move from its
/// wheel body onto the ring (whose weight then goes through the contact), so the car's mass
/// is unchanged; out of the wheel plane the ring is rigid, but its mass rides with the ring
/// (the wheel is that much lighter laterally). Errors name the wheel and the tyre file.
fn rigid_rings(model: &Model) -> Result<(Arc<Mechanism>, Vec<RingTyre>)> {
    let point = Mechanism::new(model)?;
    let mut m = model.clone();
    let mut rings = Vec::new();
    for (ti, t) in point.tyres.iter().enumerate() {
        let ring = RingTyre::new(t.model.clone())?;
        let b = &mut m.bodies[model.tyres[ti].wheel];
        let (mass, iyy) = (b.mass - ring.ring.mass, b.inertia.y - ring.ring.iyy);
        if !(mass > 0.0 && iyy > 0.0) {
            return Err(Error::RigSetting { key: "drive.tyre_model", message: format!(
                "drive.tyre_model = \"rigid_ring\": wheel body `{}` ({} kg, Iyy {} kg m²) is lighter than the belt of its tyre {} ({:.2} kg, {:.3} kg m²)",
                b.name, b.mass, b.inertia.y, t.model.name(), ring.ring.mass, ring.ring.iyy
            ) });
        }
        b.mass = mass;
        b.inertia.y = iyy;
        rings.push(ring);
    }
    Ok((Arc::new(Mechanism::new(&m)?), rings))
}

/// The lowest common proper ancestor body of `bodies` in the model tree (the body an
/// axle's suspensions hang from; for one wheel, the body its bearing is on).
fn common_ancestor(model: &Model, bodies: &[usize]) -> usize {
    let chain = |mut b: usize| {
        let mut c = Vec::new();
        while let Some(j) = model.parent_joint(b) {
            match model.joints[j].parent {
                carvib_model::Attach::Body(p) => {
                    c.push(p);
                    b = p;
                }
                carvib_model::Attach::Ground => break,
            }
        }
        c
    };
    let chains: Vec<Vec<usize>> = bodies.iter().map(|&b| chain(b)).collect();
    chains[0]
        .iter()
        .copied()
        .find(|b| chains.iter().all(|c| c.contains(b)))
        .unwrap_or_else(|| model.root())
}

/// The road under the drive: its profile (none for a flat road), the road distance under
/// the front axle at the start [m], a description, and whether the run may be split into
/// two warmed-up halves (not across an obstacle met once).
fn drive_road_profile(
    sc: &Scenario,
    d: &DriveTest,
    wheelbase: f64,
) -> Result<(Option<RoadProfile>, f64, String, bool)> {
    let run_m = d.speed_mps * d.duration_s;
    Ok(match &d.road {
        DriveRoad::Flat => (None, 0.0, "flat road".into(), true),
        DriveRoad::Random(r) => {
            // The four-post rig's road: same length, spacing and seed, distance 0
            // under the rear axle's start.
            let p = crate::four_post::iso8608_profile(
                r.class.to_string().parse()?,
                r.tracks,
                r.band_cycles_per_m,
                r.track_width_m,
                run_m + wheelbase + 1.0,
                sc.seed,
            )?;
            let p = if r.tracks == Tracks::Identical {
                RoadProfile::from_tracks(p.dx_m, p.left.clone(), p.left)?
            } else {
                p
            };
            (
                Some(p),
                wheelbase,
                format!(
                    "ISO 8608 class {} road ({:?} tracks, {}–{} cycles/m)",
                    r.class, r.tracks, r.band_cycles_per_m[0], r.band_cycles_per_m[1]
                ),
                true,
            )
        }
        DriveRoad::Obstacle {
            obstacle,
            at_m,
            track,
        } => {
            let reach_s = at_m / d.speed_mps;
            if reach_s < sc.settle_s {
                return Err(Error::RigSetting { key: "drive.road.at", message: format!(
                        "drive.road.at: the front axle reaches the obstacle {at_m} m ahead after {reach_s:.2} s, within the {} s settling time (`scenario.settle`): place it at least {:.1} m ahead",
                        sc.settle_s,
                        sc.settle_s * d.speed_mps
                    ) });
            }
            let p =
                RoadProfile::with_obstacle(*obstacle, *at_m, *track, run_m + 1.0, OBSTACLE_DX_M)?;
            (
                Some(p),
                0.0,
                format!(
                    "{} {at_m} m ahead{}",
                    obstacle_name(obstacle),
                    match track {
                        None => " across both tracks".to_string(),
                        Some(t) => format!(", {t:?} track"),
                    }
                ),
                false,
            )
        }
        DriveRoad::Table(t) => (
            Some(RoadProfile::from_tracks(
                t.dx_m,
                t.left.clone(),
                t.right.clone(),
            )?),
            0.0,
            format!("measured profile {}", t.file.display()),
            true,
        ),
    })
}

/// One line for reports: speed, drive, controller, road, tyre options, air forces.
fn describe_drive(d: &DriveTest, what: &str) -> String {
    format!(
        "driving at {:.0} km/h, {} drive (PI {} Nm/(m/s), {} Nm/m), {what}{}{}, {:.0} s",
        3.6 * d.speed_mps,
        match d.driven_axle {
            Axle::Front => "front",
            Axle::Rear => "rear",
        },
        d.kp,
        d.ki,
        match (d.enveloping, d.tyre_model) {
            (Enveloping::Basic, TyreStructure::Point) => "",
            (Enveloping::Cam, TyreStructure::Point) => " (tandem-cam enveloping)",
            (Enveloping::Basic, TyreStructure::RigidRing) => " (rigid-ring tyres)",
            (Enveloping::Cam, TyreStructure::RigidRing) => {
                " (tandem-cam enveloping, rigid-ring tyres)"
            }
        },
        match &d.aero {
            Some(a) => format!(
                ", air drag CdA {} m², lift ClA {}/{} m²",
                a.cd_a_m2, a.cl_a_front_m2, a.cl_a_rear_m2
            ),
            None => ", no air forces".into(),
        },
        d.duration_s
    )
}

/// Where the air forces act: drag at the aero height over the ground between the axles,
/// lift at each axle's wheel centres (carried by the bodies the wheels hang from).
fn aero_points(
    model: &carvib_model::Model,
    mech: &Mechanism,
    a: &carvib_model::Aero,
    front: &[usize],
    rear: &[usize],
    [x_front, x_rear]: [f64; 2],
    mid_y: f64,
) -> AeroPoints {
    // Ground under the design position: the wheel centres less their static
    // loaded radius R0 − ρ.
    let ground_z = mech
        .tyres
        .iter()
        .map(|t| {
            model.bodies[t.wheel].cog.z - t.model.unloaded_radius()
                + t.model.static_deflection(t.static_load.0)
        })
        .sum::<f64>()
        / mech.tyres.len().max(1) as f64;
    let axle = |tyres: &[usize], x: f64| {
        let wheels: Vec<usize> = tyres.iter().map(|&t| model.tyres[t].wheel).collect();
        let z = wheels.iter().map(|&w| model.bodies[w].cog.z).sum::<f64>() / wheels.len() as f64;
        (
            common_ancestor(model, &wheels),
            nalgebra::Vector3::new(x, mid_y, z),
        )
    };
    AeroPoints {
        aero: a.clone(),
        drag: (
            model.root(),
            nalgebra::Vector3::new(0.5 * (x_front + x_rear), mid_y, ground_z + a.height_m),
        ),
        front: axle(front, x_front),
        rear: axle(rear, x_rear),
    }
}

impl DriveRig {
    pub fn new(sc: &Scenario, d: &DriveTest, opts: &RigOptions) -> Result<DriveRig> {
        let model = &sc.model;
        let (mech, rings) = match d.tyre_model {
            TyreStructure::Point => (Arc::new(Mechanism::new(model)?), Vec::new()),
            TyreStructure::RigidRing => rigid_rings(model)?,
        };
        // Fails early (naming the wheel) when a wheel cannot spin.
        mech.rolling_velocity(d.speed_mps)?;
        let dt = model.simulation.dt;
        let (all, front, rear) = carvib_model::axles(model);
        let x = |t: usize| model.bodies[model.tyres[t].wheel].cog.x;
        let x_front = front.iter().map(|&t| x(t)).fold(f64::INFINITY, f64::min);
        let x_rear = rear.iter().map(|&t| x(t)).fold(f64::NEG_INFINITY, f64::max);
        let wheelbase = x_rear - x_front;
        let driven = match d.driven_axle {
            Axle::Front => front.clone(),
            Axle::Rear => rear.clone(),
        };
        let wheels: Vec<usize> = driven.iter().map(|&t| model.tyres[t].wheel).collect();
        let carrier = common_ancestor(model, &wheels);
        let mid_y = front
            .iter()
            .map(|&t| model.bodies[model.tyres[t].wheel].cog.y)
            .sum::<f64>()
            / front.len().max(1) as f64;
        // Footprint 2a = 2√(R0·ρ) at the static load.
        let footprints: Vec<f64> = mech
            .tyres
            .iter()
            .map(|t| {
                2.0 * (t.model.unloaded_radius() * t.model.static_deflection(t.static_load.0))
                    .sqrt()
            })
            .collect();
        let (profile, offset, what, split) = drive_road_profile(sc, d, wheelbase)?;
        // One effective road per footprint length (tyres of an axle share theirs): the
        // moving average (basic) or the tandem cams (height and their own slope).
        type Effective = (Arc<RoadProfile>, Option<Arc<RoadProfile>>);
        let mut enveloped: Vec<(f64, Effective)> = Vec::new();
        let mut roads = Vec::new();
        for &t in &all {
            let f = footprints[t];
            let eff = match &profile {
                None => None,
                Some(p) => Some(match enveloped.iter().find(|(l, _)| (l - f).abs() < 1e-9) {
                    Some((_, e)) => e.clone(),
                    None => {
                        let e: Effective = match d.enveloping {
                            Enveloping::Basic => (Arc::new(p.enveloped(f)), None),
                            Enveloping::Cam => {
                                let c = mech.tyres[t].model.tandem_cam(f);
                                let e = p.cam_enveloped(&TandemCam {
                                    half_length_m: c.half_length,
                                    half_height_m: c.half_height,
                                    order: c.order,
                                    shift_m: c.shift,
                                })?;
                                (Arc::new(e.height), Some(Arc::new(e.slope)))
                            }
                        };
                        enveloped.push((f, e.clone()));
                        e
                    }
                }),
            };
            let left = model.bodies[model.tyres[t].wheel].cog.y < mid_y;
            roads.push(TyreRoad {
                profile: eff.as_ref().map(|e| e.0.clone()),
                slope: eff.and_then(|e| e.1),
                track: if left { Track::Left } else { Track::Right },
                s0: offset + (x_front - x(t)),
                x0: x(t),
            });
        }
        let n = (d.duration_s / dt).round() as usize;
        let two = opts.threads > 1 && split;
        // The second half warmed up over the same road: the recording has no seam.
        let halves = crate::rig::warmed_halves(d.duration_s, sc.settle_s, dt, two);
        let names: Vec<String> = model.tyres.iter().map(|t| t.name.clone()).collect();
        let aero = d
            .aero
            .as_ref()
            .map(|a| aero_points(model, &mech, a, &front, &rear, [x_front, x_rear], mid_y));
        let integral_start = match &d.aero {
            Some(a) if d.ki > 0.0 => {
                let r = driven
                    .iter()
                    .map(|&t| {
                        let m = &mech.tyres[t];
                        m.model.unloaded_radius() - m.model.static_deflection(m.static_load.0)
                    })
                    .sum::<f64>()
                    / driven.len().max(1) as f64;
                a.drag(d.speed_mps) * r / d.ki
            }
            _ => 0.0,
        };
        let description = describe_drive(d, &what);
        Ok(DriveRig {
            test: d.clone(),
            mech,
            names,
            roads,
            driven,
            carrier,
            dt,
            settle_s: sc.settle_s,
            blocks: split_blocks(n, halves),
            level: opts.level,
            description,
            footprints,
            aero,
            integral_start,
            rings,
        })
    }

    /// Road height and slope under tyre `t` at road distance `s`, faded in over the
    /// settling time from the block start (`u` = time since it): (h, ḣ, slope).
    fn road_at(&self, t: usize, s: f64, vx: f64, u: f64) -> (f64, f64, f64) {
        let r = &self.roads[t];
        let Some(p) = &r.profile else {
            return (0.0, 0.0, 0.0);
        };
        let (w, wd) = if self.settle_s > 0.0 && u < self.settle_s {
            let a = PI * u.max(0.0) / self.settle_s;
            (0.5 - 0.5 * a.cos(), 0.5 * PI / self.settle_s * a.sin())
        } else {
            (1.0, 0.0)
        };
        let (h, slope) = (p.height(r.track, s), p.slope(r.track, s));
        // The contact plane's tilt: the cams' own slope, else the height's gradient.
        let tilt = r.slope.as_ref().map_or(slope, |b| b.height(r.track, s));
        let g = self.level;
        (g * w * h, g * (w * slope * vx + wd * h), g * w * tilt)
    }

    /// Whether the analysis has an FRF reference (a road that excites all the time).
    fn broadband(&self) -> bool {
        matches!(self.test.road, DriveRoad::Random(_) | DriveRoad::Table(_))
    }
}

impl DriveRig {
    fn excitation_channels(&self) -> Vec<ScalarChannel> {
        let mut c: Vec<ScalarChannel> = VEHICLE
            .iter()
            .map(|(n, u, d)| ScalarChannel {
                topic: format!("/drive/{n}"),
                unit: (*u).into(),
                description: (*d).into(),
            })
            .collect();
        // The road heights (set before each step), then the tyres' forces (what the
        // simulation applied over the step, read after it), then the air forces.
        let channel = |name: &str, (n, u, d): (&str, &str, &str)| ScalarChannel {
            topic: format!("/tyre/{name}/{n}"),
            unit: u.into(),
            description: d.into(),
        };
        c.extend(self.names.iter().map(|name| channel(name, PER_TYRE[0])));
        for name in &self.names {
            c.extend(PER_TYRE[1..].iter().map(|&q| channel(name, q)));
        }
        if self.aero.is_some() {
            c.extend(AERO.iter().map(|(n, u, d)| ScalarChannel {
                topic: format!("/drive/{n}"),
                unit: (*u).into(),
                description: (*d).into(),
            }));
        }
        c
    }
    fn reference(&self) -> (String, String) {
        // The road under the first front tyre (as the four-post road: one track of
        // several delayed, partly coherent inputs).
        let (_, front, _) = carvib_model::axles(&self.mech.model);
        (
            format!("/tyre/{}/road_height", self.names[front[0]]),
            "m".into(),
        )
    }
    fn method(&self, sc: &Scenario) -> Method {
        let records = crate::rig::records_of(&self.blocks, self.dt);
        let a = &sc.analysis;
        if self.broadband() {
            Method::broadband(sc, a.resolution_hz, records)
        } else {
            Method::Response {
                resolution_hz: a.resolution_hz,
                overlap: a.overlap,
                window: a.window,
                settle_s: sc.settle_s,
                records,
            }
        }
    }
}

impl Rig for DriveRig {
    fn declaration(&self, sc: &Scenario) -> RigDeclaration {
        RigDeclaration {
            description: self.description.clone(),
            duration_s: self.test.duration_s,
            channels: self.excitation_channels(),
            reference: self.reference(),
            method: self.method(sc),
            view: ViewKind::Drive,
            linear_input: Err(NoLinearInput {
                why: "linear FRF of a drive: its tyre inputs are delayed copies of the road, not one input; use the modes, or a four-post sine drive".into(),
            }),
            ride_comfort: true,
            posts: Vec::new(),
            travel_speed_mps: self.test.speed_mps,
        }
    }
    fn blocks(&self) -> &[Block] {
        &self.blocks
    }
    fn simulated_mechanism(&self) -> Option<Arc<Mechanism>> {
        (!self.rings.is_empty()).then(|| self.mech.clone())
    }
    fn prepare(&self, sim: &mut Simulation) {
        for (ti, r) in self.rings.iter().enumerate() {
            sim.set_rigid_ring(ti, r.clone());
        }
    }
    fn initial_inputs(&self, _model: &Model) -> Inputs {
        let n = self.names.len();
        Inputs {
            road: vec![(0.0, 0.0); n],
            road_slope: vec![0.0; n],
            ..Default::default()
        }
    }
    /// The road inputs at the nominal travel (the blocks run with their drivers; this is
    /// what the linear prediction of the 3D view's motion sees). No excitation values.
    fn inputs(&self, k: usize, b: &Block, inputs: &mut Inputs, _excitation: &mut Vec<f64>) {
        let v = self.test.speed_mps;
        let u = (k - b.warm_start) as f64 * self.dt;
        for ti in 0..self.roads.len() {
            let s = self.roads[ti].s0 + v * (k as f64 + 0.5) * self.dt;
            let (h, hd, slope) = self.road_at(ti, s, v, u);
            inputs.road[ti] = (h, hd);
            inputs.road_slope[ti] = slope;
        }
    }
    fn initial_velocity(&self) -> Option<Vec<f64>> {
        self.mech.rolling_velocity(self.test.speed_mps).ok()
    }
    fn driver(&self, b: usize) -> Option<Box<dyn BlockDriver + '_>> {
        let k0 = self.blocks[b].warm_start;
        Some(Box::new(SpeedController {
            rig: self,
            k0,
            s_start: self.test.speed_mps * k0 as f64 * self.dt,
            integral: self.integral_start,
            air: [0.0; 3],
        }))
    }
    fn scene_shapes(&self, magnification: f64, ground_z: f64) -> Vec<Shape> {
        crate::road_view::road_shapes(self, magnification, ground_z)
    }
    fn write_outputs(
        &self,
        recording: &Path,
        out_dir: &Path,
        overwrite: bool,
    ) -> Result<(Vec<PathBuf>, String)> {
        crate::drive_outputs::write(self, recording, out_dir, overwrite)
    }
}

impl DriveRig {
    pub(crate) fn test(&self) -> &DriveTest {
        &self.test
    }
    pub(crate) fn tyre_names(&self) -> &[String] {
        &self.names
    }
    pub(crate) fn settle_s(&self) -> f64 {
        self.settle_s
    }
    pub(crate) fn footprints(&self) -> &[f64] {
        &self.footprints
    }
    pub(crate) fn driven_tyres(&self) -> &[usize] {
        &self.driven
    }
    pub(crate) fn mechanism(&self) -> &Mechanism {
        &self.mech
    }
    /// The effective road height under tyre `t` at road distance `s` from that tyre's
    /// design position, before the fade-in and `--level` [m]; and the wheel's design x.
    pub(crate) fn road_height(&self, t: usize, s: f64) -> f64 {
        let r = &self.roads[t];
        r.profile
            .as_ref()
            .map_or(0.0, |p| p.height(r.track, s + r.s0))
    }
    pub(crate) fn road_x0(&self, t: usize) -> f64 {
        self.roads[t].x0
    }
    /// The road level factor (`--level`).
    pub(crate) fn level(&self) -> f64 {
        self.level
    }
}

/// The per-block speed controller: sets the drive torques and the road under each tyre
/// from the state at the start of every step, and records what it applies.
struct SpeedController<'a> {
    rig: &'a DriveRig,
    k0: usize,
    /// Road distance travelled before this block (a later block starts further on).
    s_start: f64,
    integral: f64,
    /// Air forces applied at the last step: drag, front lift, rear lift [N].
    air: [f64; 3],
}

impl BlockDriver for SpeedController<'_> {
    fn inputs(&mut self, k: usize, sim: &Simulation, inputs: &mut Inputs, ex: &mut Vec<f64>) {
        let rig = self.rig;
        let mech = &rig.mech;
        let model = &mech.model;
        let st = sim.body_states();
        let root = &st[model.root()];
        let speed = -root.linvel.x;
        let e = rig.test.speed_mps - speed;
        self.integral += e * rig.dt;
        let torque = rig.test.kp * e + rig.test.ki * self.integral;
        inputs.body_torques.clear();
        let share = torque / rig.driven.len() as f64;
        for &t in &rig.driven {
            let wheel = mech.tyres[t].wheel;
            // Positive drive torque spins the wheel forwards (about its ISO y axis).
            let axis = st[wheel].rotation * carvib_mech::elements::DESIGN_SPIN_AXIS;
            inputs.body_torques.push((wheel, share * axis));
            inputs.body_torques.push((rig.carrier, -share * axis));
        }
        if let Some(a) = &rig.aero {
            // Still air: the drag opposes the root body's velocity, the lift is vertical
            // and grows with the forward speed's square.
            let v = root.linvel;
            let drag = a.aero.cd_a_m2 * a.aero.dynamic_pressure(v.norm());
            let (lf, lr) = a.aero.lift(speed);
            inputs.point_forces.clear();
            let dir = if v.norm() > 0.0 { -v / v.norm() } else { v };
            inputs.point_forces.push((a.drag.0, a.drag.1, drag * dir));
            let up = nalgebra::Vector3::z();
            inputs.point_forces.push((a.front.0, a.front.1, lf * up));
            inputs.point_forces.push((a.rear.0, a.rear.1, lr * up));
            self.air = [drag, lf, lr];
        }
        let u = (k - self.k0) as f64 * rig.dt;
        ex.extend_from_slice(&[
            speed,
            torque,
            root.position.y,
            root.rotation.scaled_axis().z,
        ]);
        for (ti, t) in mech.tyres.iter().enumerate() {
            let w = &st[t.wheel];
            let r = &rig.roads[ti];
            let s = self.s_start + r.s0 + (r.x0 - w.position.x);
            let (h, hd, slope) = rig.road_at(ti, s, -w.linvel.x, u);
            inputs.road[ti] = (h, hd);
            inputs.road_slope[ti] = slope;
            ex.push(h);
        }
    }
    fn after_step(&mut self, sim: &Simulation, ex: &mut Vec<f64>) {
        // The contact forces the simulation applied over the step (computed once, there).
        for (o, t) in sim.tyre_outputs().iter().zip(&self.rig.mech.tyres) {
            ex.extend_from_slice(&[
                o.fz,
                o.fx,
                o.kappa,
                -o.force.x,
                o.force.z,
                o.my,
                // Centre to contact point along the wheel plane: the lever of Fx.
                t.model.unloaded_radius() - o.deflection,
            ]);
        }
        if self.rig.aero.is_some() {
            ex.extend_from_slice(&self.air);
        }
    }
    fn recording(&self, k: usize) -> bool {
        k >= self
            .rig
            .blocks
            .iter()
            .find(|b| b.warm_start == self.k0)
            .map_or(0, |b| b.record_start)
    }
    fn observe(&mut self, _k: usize, _sensors: &[f64]) -> bool {
        true
    }
    fn report(&self) -> serde_json::Value {
        serde_json::Value::Null
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The drive reaction goes to the body an axle hangs from: the rear body for the rear
    /// wheels, the front body for the front ones; a single wheel's to its own parent.
    #[test]
    fn drive_reactions_act_on_the_axle_carrier() {
        let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenes");
        let m = carvib_model::load_model(&root.join("vehicle.toml")).unwrap();
        let wheel = |n: &str| m.tyres.iter().find(|t| t.name == n).unwrap().wheel;
        let name = |b: usize| m.bodies[b].name.clone();
        assert_eq!(
            name(common_ancestor(&m, &[wheel("rl"), wheel("rr")])),
            "rear_body"
        );
        assert_eq!(
            name(common_ancestor(&m, &[wheel("fl"), wheel("fr")])),
            "front_body"
        );
        let one = common_ancestor(&m, &[wheel("fl")]);
        let j = m.parent_joint(wheel("fl")).unwrap();
        assert_eq!(m.joints[j].parent, carvib_model::Attach::Body(one));
    }
}
