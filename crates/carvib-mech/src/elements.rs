//! Force laws of the elements that close loops of the tree: springs and tyres.
//!
//! They work on body states (CoG position, orientation, world velocities), so the
//! time-domain simulator and the linearisation evaluate the very same code.

use carvib_model::{Attach, DofKind, Model};
use carvib_tyre::{ContactOutput, ContactState, TyreModel, WheelKinematics};
use nalgebra::{UnitQuaternion, Vector3};

/// State of one body: CoG position, orientation relative to the design position, and the
/// world-frame velocity of the CoG and angular velocity.
#[derive(Debug, Clone, Copy)]
pub struct BodyState {
    pub position: Vector3<f64>,
    pub rotation: UnitQuaternion<f64>,
    pub linvel: Vector3<f64>,
    pub angvel: Vector3<f64>,
}

impl BodyState {
    /// Current position of the body point that is at `p_design` in the design position.
    pub fn point(&self, cog_design: &Vector3<f64>, p_design: &Vector3<f64>) -> Vector3<f64> {
        self.position + self.rotation * (p_design - cog_design)
    }
    /// Velocity of that point.
    pub fn point_velocity(
        &self,
        cog_design: &Vector3<f64>,
        p_design: &Vector3<f64>,
    ) -> Vector3<f64> {
        self.linvel
            + self
                .angvel
                .cross(&(self.rotation * (p_design - cog_design)))
    }
}

/// A loop-closing linear spring-damper on `s = Σ cᵢ·(term displacement)` (see
/// [`carvib_model::Spring`]). Term axes are fixed in the world: the motions here are
/// micrometres, so a body-fixed axis would differ only at second order.
#[derive(Debug, Clone)]
pub struct SpringElement {
    pub name: String,
    pub stiffness: f64,
    pub damping: f64,
    pub terms: Vec<carvib_model::Term>,
    /// Preload: the coordinate at which the spring is unloaded (derived by the statics).
    pub rest: f64,
}

impl SpringElement {
    pub fn new(s: &carvib_model::Spring, _model: &Model) -> Self {
        SpringElement {
            name: s.name.clone(),
            stiffness: s.stiffness,
            damping: s.damping,
            terms: s.terms.clone(),
            rest: 0.0,
        }
    }

    fn term_value(t: &carvib_model::Term, model: &Model, states: &[BodyState]) -> (f64, f64) {
        let Attach::Body(b) = t.attach else {
            return (0.0, 0.0);
        };
        let st = &states[b];
        let cog = model.bodies[b].cog;
        match t.kind {
            DofKind::Translation => {
                let d = st.point(&cog, &t.point) - t.point;
                let v = st.point_velocity(&cog, &t.point);
                (d.dot(&t.axis), v.dot(&t.axis))
            }
            DofKind::Rotation => (
                st.rotation.scaled_axis().dot(&t.axis),
                st.angvel.dot(&t.axis),
            ),
        }
    }

    /// The spring coordinate (relative to the design position, as a function of states).
    pub fn coordinate_of(&self, model: &Model, states: &[BodyState]) -> (f64, f64) {
        let mut s = 0.0;
        let mut sd = 0.0;
        for t in &self.terms {
            let (x, v) = Self::term_value(t, model, states);
            s += t.coefficient * x;
            sd += t.coefficient * v;
        }
        (s, sd)
    }

    /// Coordinate at a tree configuration (used by the statics).
    pub fn coordinate(&self, model: &Model, kin: &crate::Kinematics, body_link: &[usize]) -> f64 {
        let states: Vec<BodyState> = model
            .bodies
            .iter()
            .enumerate()
            .map(|(bi, b)| {
                let pose = kin.link_pose[body_link[bi]];
                BodyState {
                    position: (pose * nalgebra::Point3::from(b.cog)).coords,
                    rotation: pose.rotation,
                    linvel: Vector3::zeros(),
                    angvel: Vector3::zeros(),
                }
            })
            .collect();
        self.coordinate_of(model, &states).0
    }

    /// Element force F = -k (s - rest) - c ṡ along the coordinate.
    pub fn force(&self, model: &Model, states: &[BodyState]) -> f64 {
        let (s, sd) = self.coordinate_of(model, states);
        -self.stiffness * (s - self.rest) - self.damping * sd
    }

    /// Adds the element's force and torque (about each CoG) to `wrench[body]`.
    pub fn add_wrenches(
        &self,
        model: &Model,
        states: &[BodyState],
        wrench: &mut [(Vector3<f64>, Vector3<f64>)],
    ) {
        let f = self.force(model, states);
        for t in &self.terms {
            let Attach::Body(b) = t.attach else { continue };
            let st = &states[b];
            let cog = model.bodies[b].cog;
            match t.kind {
                DofKind::Translation => {
                    let force = t.coefficient * f * t.axis.into_inner();
                    let arm = st.point(&cog, &t.point) - st.position;
                    wrench[b].0 += force;
                    wrench[b].1 += arm.cross(&force);
                }
                DofKind::Rotation => wrench[b].1 += t.coefficient * f * t.axis.into_inner(),
            }
        }
    }
}

/// A tyre on a wheel body, with its design-position preload.
#[derive(Debug, Clone)]
pub struct TyreElement {
    pub name: String,
    pub wheel: usize,
    pub model: TyreModel,
    /// Road height under the tyre in the design position (derived: the deflection that
    /// carries the static load) [m].
    pub road_height: f64,
    /// Carcass pre-deflection carrying the static horizontal loads [m].
    pub u0: f64,
    pub v0: f64,
    /// Static loads [N] (contact axes: Fz, Fx forward, Fy left).
    pub static_load: (f64, f64, f64),
    cog: Vector3<f64>,
    r: Vector3<f64>,
    re: f64,
}

/// Iterations of [`TyreElement::set_static_load`]'s carcass pre-deflection.
pub const STATIC_LOAD_ITERATIONS: usize = 50;

/// The wheel's spin axis in the design position: the ISO wheel y axis points to the left
/// of forward (−x in carvib axes), i.e. along −y.
pub const DESIGN_SPIN_AXIS: Vector3<f64> = Vector3::new(0.0, -1.0, 0.0);

impl TyreElement {
    pub fn new(t: &carvib_model::Tyre, tm: TyreModel, model: &Model) -> Self {
        let cog = model.bodies[t.wheel].cog;
        TyreElement {
            name: t.name.clone(),
            wheel: t.wheel,
            model: tm,
            road_height: 0.0,
            u0: 0.0,
            v0: 0.0,
            static_load: (0.0, 0.0, 0.0),
            cog,
            r: Vector3::zeros(),
            re: 0.0,
        }
    }

    /// Sets the preload so the tyre carries (fz, fx, fy) in the design position. Fails,
    /// naming the tyre, when the tyre law gives no finite deflection or stiffness there.
    /// With `exact_carcass`, the pre-deflection is corrected until the nonlinear contact
    /// law carries (fx, fy); otherwise it is the linear (standstill stiffness) one.
    pub fn set_static_load(
        &mut self,
        fz: f64,
        fx: f64,
        fy: f64,
        exact_carcass: bool,
    ) -> Result<(), crate::MechError> {
        // Refuse a static load where the tyre file's data are unusable (e.g. a negative
        // carcass stiffness at the top of a PAC2002 file's load range).
        if fz.is_finite() {
            self.model
                .check_load(fz)
                .map_err(|m| crate::MechError::TyreLoad {
                    tyre: self.name.clone(),
                    why: format!("tyre `{}`: {m}", self.name),
                })?;
        }
        let rho = self.model.static_deflection(fz);
        let rl = self.model.unloaded_radius() - rho;
        let lin = self.model.standstill_stiffness(fz);
        let (mut u0, mut v0) = (fx / lin.kx, fy / lin.ky);
        let re = self.model.effective_rolling_radius(rho, 0.0);
        let bad = |x: &[f64]| !x.iter().all(|x| x.is_finite());
        if bad(&[rho, rl, u0, v0, re]) {
            return Err(crate::MechError::TyreLoad { tyre: self.name.clone(), why: format!(
                "tyre `{}` ({}): the static loads Fz {fz:.4e} N, Fx {fx:.4e} N, Fy {fy:.4e} N give a non-finite deflection {rho:e} m or carcass pre-deflection ({u0:e}, {v0:e}) m",
                self.name,
                self.model.name()
            ) });
        }
        self.road_height = self.cog.z - rl;
        self.r = Vector3::new(0.0, 0.0, -rl);
        self.re = re;
        self.static_load = (fz, fx, fy);
        // The carcass law is linear only for small loads: correct the pre-deflection until
        // the contact carries (fx, fy) (chord iteration on the standstill stiffness).
        let design = BodyState {
            position: self.cog,
            rotation: UnitQuaternion::identity(),
            linvel: Vector3::zeros(),
            angvel: Vector3::zeros(),
        };
        let tol = 1e-12 * fz.abs().max(1.0);
        let mut converged = !exact_carcass;
        for _ in 0..if exact_carcass {
            STATIC_LOAD_ITERATIONS
        } else {
            0
        } {
            let st = ContactState { u: u0, v: v0 };
            let o = self.contact(&design, &st, (self.road_height, 0.0));
            let (ex, ey) = (fx - o.fx, fy - o.fy);
            if bad(&[ex, ey]) {
                break;
            }
            if ex.abs() <= tol && ey.abs() <= tol {
                converged = true;
                break;
            }
            u0 += ex / lin.kx;
            v0 += ey / lin.ky;
        }
        if !converged {
            return Err(crate::MechError::TyreLoad { tyre: self.name.clone(), why: format!(
                "tyre `{}` ({}): no carcass deflection carries the static loads Fx {fx:.4e} N, Fy {fy:.4e} N at Fz {fz:.4e} N within {STATIC_LOAD_ITERATIONS} iterations (beyond the tyre's grip?): check `gravity` and the wheel positions",
                self.name,
                self.model.name()
            ) });
        }
        self.u0 = u0;
        self.v0 = v0;
        Ok(())
    }

    /// Highest static load the tyre data cover [N]: the file's FZMAX, else 3 × FNOMIN.
    pub fn max_static_load(&self) -> f64 {
        self.model
            .validity_ranges()
            .fz
            .max
            .map(|l| l.value)
            .unwrap_or(3.0 * self.model.nominal_load())
    }

    /// A static load `fz` beyond the tyre data (FZMAX) is an error naming the masses and
    /// gravity: the Magic Formula extrapolates without bound, and a statics far outside
    /// its data fails with misleading symptoms.
    pub fn check_static_load(&self, fz: f64, how: &str) -> Result<(), crate::MechError> {
        let max = self.max_static_load();
        if fz.is_finite() && fz <= max {
            return Ok(());
        }
        let how = if how.is_empty() {
            String::new()
        } else {
            format!(" {how}")
        };
        Err(crate::MechError::TyreLoad { tyre: self.name.clone(), why: format!(
            "tyre `{}` would carry {:.4e} N{how} in the design position, beyond the {:.4e} N its data cover (FZMAX, or 3 × FNOMIN, of {}): check the masses (`bodies.<name>.mass`) and `gravity`",
            self.name,
            fz,
            max,
            self.model.name()
        ) })
    }

    /// Wheel kinematics for the tyre crate on level road at height and rate `road`.
    pub fn kinematics(&self, wheel: &BodyState, road: (f64, f64)) -> WheelKinematics {
        self.kinematics_sloped(wheel, road, 0.0)
    }

    /// Wheel kinematics on a road plane rising by `slope` (dh/ds) ahead of the wheel.
    pub fn kinematics_sloped(
        &self,
        wheel: &BodyState,
        road: (f64, f64),
        slope: f64,
    ) -> WheelKinematics {
        WheelKinematics {
            centre: wheel.position,
            velocity: wheel.linvel,
            spin_axis: wheel.rotation * DESIGN_SPIN_AXIS,
            angular_velocity: wheel.angvel,
            road_height: road.0,
            road_height_rate: road.1,
            road_slope: slope,
        }
    }

    /// The transient state a tyre standing still has at this wheel displacement: the
    /// states integrate the slip velocity, so at standstill they are the pre-deflection
    /// minus the slip displacement of the contact point (first order).
    pub fn standstill_state(&self, _model: &Model, states: &[BodyState]) -> ContactState {
        let w = &states[self.wheel];
        let dc = w.position - self.cog;
        let phi = w.rotation.scaled_axis();
        let spin = phi.dot(&DESIGN_SPIN_AXIS);
        let phi_ns = phi - spin * DESIGN_SPIN_AXIS;
        let x_fwd = DESIGN_SPIN_AXIS.cross(&Vector3::z());
        let y_lat = Vector3::z().cross(&x_fwd);
        let slip = dc + phi_ns.cross(&self.r);
        ContactState {
            u: self.u0 - (slip.dot(&x_fwd) - self.re * spin),
            v: self.v0 - slip.dot(&y_lat),
        }
    }

    /// Force and moment (about the wheel centre) of the road on the wheel.
    pub fn contact(
        &self,
        wheel: &BodyState,
        state: &ContactState,
        road: (f64, f64),
    ) -> ContactOutput {
        self.model.contact(state, &self.kinematics(wheel, road))
    }

    pub fn wrench(
        &self,
        wheel: &BodyState,
        state: &ContactState,
        road: (f64, f64),
    ) -> (Vector3<f64>, Vector3<f64>) {
        let o = self.contact(wheel, state, road);
        (o.force, o.moment)
    }

    /// Loads (Fz, Fx, Fy) at a standstill configuration.
    pub fn loads_at(&self, model: &Model, states: &[BodyState]) -> (f64, f64, f64) {
        let st = self.standstill_state(model, states);
        let o = self.contact(&states[self.wheel], &st, (self.road_height, 0.0));
        (o.fz, o.fx, o.fy)
    }

    /// Initial transient state in the design position.
    pub fn initial_state(&self) -> ContactState {
        ContactState {
            u: self.u0,
            v: self.v0,
        }
    }
}
