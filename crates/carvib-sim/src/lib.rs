//! Time-domain simulation of a carvib model on Rapier (rapier3d-f64) multibody joints.
//!
//! Design, from the facts in `shared/spec/RAPIER.md`:
//! * every elementary DOF is a 1-DOF Rapier multibody joint; multi-DOF joints are chains
//!   through massless links (Rapier has no joint with exactly two free angular DOFs);
//! * joint springs are Rapier's implicit passive springs, which behave like an extra
//!   damper k·h (h = dt/substeps): the joint damping is set to c − k·h so the scheme is
//!   symplectic Euler with the physical damping (measured in docs/accuracy.md);
//! * loop-closing springs, tyres and rig forces are computed here each step from the
//!   shared force laws of `carvib-mech` and applied as body forces, at the start-of-step
//!   positions and a velocity extrapolated to the start of the step (symplectic Euler's
//!   velocity belongs half a step earlier: using it as is makes every such damper lag by
//!   h/2, a first-order error of the forced response); with several substeps they are
//!   held and slightly anti-damped;
//! * body velocities are rebuilt from the generalised velocities and the body Jacobians
//!   (link velocities lag one substep), accelerations from the change of generalised
//!   velocity over the step;
//! * dry friction uses Rapier's per-DOF friction bound, switched between the breakaway
//!   and the sliding level each step (stick-slip);
//! * sleeping is disabled: vibrations are micrometres.
//!
//! Rapier types never leave this crate.

use carvib_mech::elements::BodyState;
use carvib_mech::Mechanism;
use carvib_model::{DofKind, Model};
use carvib_tyre::{ContactOutput, ContactState, RingState, RingTyre};
use nalgebra::{DVector, Quaternion, UnitQuaternion, Vector3};
use rapier3d_f64::prelude::*;
use std::sync::Arc;
use std::time::{Duration, Instant};

pub mod verify;

/// Longest sub-step of a rigid-ring belt [s]: its modes are at 60–110 Hz.
const RING_SUBSTEP_S: f64 = 1e-4;

/// Construction options of a [`Simulation`]; `Default` = the model's `[simulation]`
/// settings with the implicit-spring damping compensated.
#[derive(Debug, Clone, Copy)]
pub struct SimOptions {
    /// Time step [s]; None = the model's `simulation.dt`.
    pub dt: Option<f64>,
    /// Rapier substeps (solver iterations) per step; None = the model's `simulation.substeps`.
    pub substeps: Option<usize>,
    /// Set the joint damping to c − k·h so Rapier's implicit springs do not add the
    /// numerical damping k·h (true by default; false shows Rapier's raw behaviour).
    pub spring_damping_compensation: bool,
    /// Rapier's internal PGS sweeps per solver iteration (default 4), so the (up to four,
    /// coupled) friction constraints converge.
    pub pgs_iterations: usize,
}

impl Default for SimOptions {
    fn default() -> Self {
        SimOptions {
            dt: None,
            substeps: None,
            spring_damping_compensation: true,
            pgs_iterations: 4,
        }
    }
}

/// Accumulated wall time of the parts of [`Simulation::step`].
#[derive(Debug, Clone, Copy, Default)]
pub struct StepTiming {
    pub steps: u64,
    /// Body states, springs, tyres, input forces, applying them, friction levels.
    pub forces: Duration,
    /// Rapier `world.step()`.
    pub rapier: Duration,
    /// Accelerations and friction bookkeeping after the step.
    pub post: Duration,
}

/// External inputs held over one step.
#[derive(Debug, Clone, Default)]
pub struct Inputs {
    /// Forces at body points: (body, point in the design position, force in world) [N].
    pub point_forces: Vec<(usize, Vector3<f64>, Vector3<f64>)>,
    /// Road displacement under each tyre relative to the design position and its rate
    /// [m, m/s]; empty = level ground.
    pub road: Vec<(f64, f64)>,
    /// Forward slope dh/ds of the effective road under each tyre (a vehicle driving over
    /// a profile; the contact normal tilts with it); empty = level.
    pub road_slope: Vec<f64>,
    /// Pure torques on bodies: (body, torque in world) [Nm] — drive and brake torques on
    /// wheels, with their reactions on the body that carries the drive.
    pub body_torques: Vec<(usize, Vector3<f64>)>,
}

/// State of one dry-friction DOF after a step.
#[derive(Debug, Clone, Copy, Default)]
pub struct FrictionState {
    pub stuck: bool,
    /// Relative velocity of the DOF [m/s or rad/s].
    pub velocity: f64,
    /// Friction force on the child side (estimated from the strut's equation of motion) [N].
    pub force: f64,
}

/// A running simulation (the mutable data; the [`Mechanism`] is shared read-only).
pub struct Simulation {
    mech: Arc<Mechanism>,
    world: PhysicsWorld,
    /// Rapier body of each mechanism link (a merged link: its child's body).
    link_body: Vec<RigidBodyHandle>,
    /// Per mechanism link: `Some(child link)` when the link has no Rapier body of its own
    /// because its DOF was merged with its child's into one 2-DOF Rapier joint.
    merged_into: Vec<Option<usize>>,
    multibody: MultibodyIndex,
    /// Multibody link id of each mechanism link.
    link_id: Vec<usize>,
    /// Rapier generalised DOF index of each mechanism DOF.
    dof_index: Vec<usize>,
    tyre_states: Vec<ContactState>,
    /// Rigid-ring belts (`carvib_tyre::ring`) of the tyres that have one, with their
    /// states; `None`: the point contact on the wheel.
    rings: Vec<Option<(RingTyre, RingState)>>,
    /// Tyre forces applied over the last step (from the state at its start).
    tyre_outputs: Vec<ContactOutput>,
    /// Generalised velocity at the start of the previous step (None: no step since the
    /// velocity was set), for the velocity of the body forces (see `force_velocity`).
    qd_previous: Option<DVector<f64>>,
    friction_dofs: Vec<usize>,
    friction: Vec<FrictionState>,
    /// Body states at the current time (refreshed after every change of the state).
    states: Vec<BodyState>,
    accel: Vec<(Vector3<f64>, Vector3<f64>)>,
    time: f64,
    dt: f64,
    substeps: usize,
    compensation: bool,
    timing: StepTiming,
}

/// A model Rapier cannot assemble, or options it cannot run with.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SimError {
    /// The time step must be > 0 and the substep count ≥ 1.
    #[error("invalid time step {dt} s / substeps {substeps}")]
    TimeStep { dt: f64, substeps: usize },
    /// Rapier would not insert this joint into the multibody (it would close a loop).
    #[error("Rapier refused joint `{joint}` (a loop?)")]
    JointRefused { joint: String },
    /// A model without joints has nothing to simulate.
    #[error("the model has no joints")]
    NoJoints,
    /// The links do not form one tree under the ground (`link` is the first outside it).
    #[error("the model's tree is not one multibody (link {link} is outside it)")]
    NotOneTree { link: usize },
    /// Rapier's generalised coordinates do not match the mechanism's DOFs.
    #[error("Rapier multibody has {rapier} DOFs, the mechanism {mechanism}")]
    DofCount { rapier: usize, mechanism: usize },
}

fn v(x: &Vector3<f64>) -> Vector {
    Vector::new(x.x, x.y, x.z)
}
fn nv(x: Vector) -> Vector3<f64> {
    Vector3::new(x.x, x.y, x.z)
}
fn uq(r: Rotation) -> UnitQuaternion<f64> {
    UnitQuaternion::from_quaternion(Quaternion::new(r.w, r.x, r.y, r.z))
}

impl Simulation {
    /// Assembles the mechanism in Rapier at its design position, at rest.
    pub fn new(mech: Arc<Mechanism>) -> Result<Simulation, SimError> {
        Self::with_options(mech, SimOptions::default())
    }

    /// Like [`Simulation::new`] with a time step, substep count or damping compensation
    /// other than the model's.
    pub fn with_options(mech: Arc<Mechanism>, opts: SimOptions) -> Result<Simulation, SimError> {
        let mech_ref = mech.clone();
        let model: &Model = &mech_ref.model;
        let dt = opts.dt.unwrap_or(model.simulation.dt);
        let substeps = opts.substeps.unwrap_or(model.simulation.substeps);
        if !(dt > 0.0) || substeps == 0 {
            return Err(SimError::TimeStep { dt, substeps });
        }
        let mut world = PhysicsWorld::new();
        world.gravity = v(&model.gravity);
        world.integration_parameters.dt = dt;
        world.integration_parameters.num_solver_iterations = substeps;
        world.integration_parameters.num_internal_pgs_iterations = opts.pgs_iterations.max(1);

        let ground = world.insert_body(RigidBodyBuilder::fixed());
        let merged_into = mergeable_links(&mech);
        let link_body = insert_link_bodies(&mut world, &mech, ground, &merged_into);
        insert_joints(&mut world, &mech, ground, &link_body, &merged_into)?;
        let (multibody, link_id, dof_index) =
            map_dofs(&mut world, &mech, &link_body, &merged_into, dt)?;
        let mbm = world.multibody_joints.get_multibody_mut(multibody).unwrap();
        let friction_dofs: Vec<usize> = (0..mech.dofs.len())
            .filter(|&d| mech.dofs[d].friction.is_some())
            .collect();
        for &d in &friction_dofs {
            mbm.frictions_mut()[dof_index[d]] = mech.dofs[d].friction.unwrap().static_level;
        }
        mbm.generalized_velocity_mut().fill(0.0);
        let tyre_states = mech.tyres.iter().map(|t| t.initial_state()).collect();
        let rings = vec![None; mech.tyres.len()];
        let nf = friction_dofs.len();
        let nb = model.bodies.len();
        let mut sim = Simulation {
            mech,
            world,
            link_body,
            merged_into,
            multibody,
            link_id,
            dof_index,
            tyre_states,
            rings,
            tyre_outputs: Vec::new(),
            qd_previous: None,
            friction_dofs,
            friction: vec![
                FrictionState {
                    stuck: true,
                    ..Default::default()
                };
                nf
            ],
            states: Vec::new(),
            accel: vec![(Vector3::zeros(), Vector3::zeros()); nb],
            time: 0.0,
            dt,
            substeps,
            compensation: opts.spring_damping_compensation,
            timing: StepTiming::default(),
        };
        sim.apply_damping();
        sim.reset_pose();
        Ok(sim)
    }

    /// Puts every body back at its design pose (the zero step may have moved nothing, but
    /// be explicit).
    fn reset_pose(&mut self) {
        let mb = self
            .world
            .multibody_joints
            .get_multibody_mut(self.multibody)
            .unwrap();
        mb.generalized_velocity_mut().fill(0.0);
        self.qd_previous = None;
        self.refresh_states();
    }

    /// Joint damping: physical c, minus the implicit-spring damping k·h (h = dt/substeps)
    /// when compensating; no Rapier default damping.
    fn apply_damping(&mut self) {
        let h = self.dt / self.substeps as f64;
        let comp = self.compensation;
        let mb = self
            .world
            .multibody_joints
            .get_multibody_mut(self.multibody)
            .unwrap();
        mb.damping_mut().fill(0.0);
        for (d, dof) in self.mech.dofs.iter().enumerate() {
            // Half of the damping implicit (inside Rapier), half explicit (added in `step`
            // as a joint force from the start-of-step velocity): the damper is then
            // trapezoidal (second order); fully implicit damping lowers the frequencies by
            // about ζ·ω·h/2 (first order in h, 1 % for the 51 Hz windscreen at 1 ms).
            mb.damping_mut()[self.dof_index[d]] = if comp {
                0.5 * dof.damping - dof.stiffness * h
            } else {
                dof.damping
            };
        }
    }

    /// Switches the c − k·h compensation of Rapier's implicit-spring damping on (default)
    /// or off (Rapier's raw numerical damping, for measurements).
    pub fn set_spring_damping_compensation(&mut self, on: bool) {
        self.compensation = on;
        self.apply_damping();
    }
    pub fn spring_damping_compensation(&self) -> bool {
        self.compensation
    }
    pub fn substeps(&self) -> usize {
        self.substeps
    }
    /// Wall time spent in the parts of `step` since construction or `reset_timing`.
    pub fn timing(&self) -> StepTiming {
        self.timing
    }
    pub fn reset_timing(&mut self) {
        self.timing = StepTiming::default();
    }

    pub fn mechanism(&self) -> &Mechanism {
        &self.mech
    }
    pub fn time(&self) -> f64 {
        self.time
    }
    pub fn dt(&self) -> f64 {
        self.dt
    }

    /// Generalised velocities in the mechanism's DOF order.
    pub fn generalized_velocity(&self) -> Vec<f64> {
        let mb = self
            .world
            .multibody_joints
            .get_multibody(self.multibody)
            .unwrap();
        let qd = mb.generalized_velocity();
        self.dof_index.iter().map(|&i| qd[i]).collect()
    }

    /// Sets the generalised velocities (mechanism DOF order), e.g. a modal initial condition.
    pub fn set_generalized_velocity(&mut self, qd: &[f64]) {
        let mb = self
            .world
            .multibody_joints
            .get_multibody_mut(self.multibody)
            .unwrap();
        {
            let mut g = mb.generalized_velocity_mut();
            for (d, &i) in self.dof_index.iter().enumerate() {
                g[i] = qd[d];
            }
        }
        self.qd_previous = None;
        self.refresh_states();
    }

    /// Generalised coordinates (mechanism DOF order; the free root's rotation as a
    /// rotation vector of its orientation).
    pub fn generalized_position(&self) -> Vec<f64> {
        let mb = self
            .world
            .multibody_joints
            .get_multibody(self.multibody)
            .unwrap();
        let mut q = vec![0.0; self.mech.dofs.len()];
        for (li, l) in self.mech.links.iter().enumerate() {
            let link = mb.link(self.link_id[li]).unwrap();
            let c = link.joint().coords();
            if self.mech.free_root && li == 0 {
                let rb = &self.world.bodies[self.link_body[0]];
                let p = rb.position();
                let o = self.mech.links[0].origin;
                q[0] = p.translation.x - o.x;
                q[1] = p.translation.y - o.y;
                q[2] = p.translation.z - o.z;
                let r = p.rotation;
                let rv = uq(r).scaled_axis();
                q[3] = rv.x;
                q[4] = rv.y;
                q[5] = rv.z;
            } else if self.merged_into[li].is_some() {
                q[l.dofs[0]] = c[2]; // translation along the merged joint frame's z
            } else {
                let d = l.dofs[0];
                q[d] = match self.mech.dofs[d].kind {
                    DofKind::Translation => c[0],
                    DofKind::Rotation => c[3],
                };
            }
        }
        q
    }

    /// World state of every model body, velocities from the generalised velocities.
    pub fn body_states(&self) -> &[BodyState] {
        &self.states
    }

    fn refresh_states(&mut self) {
        self.states = self.compute_states();
    }

    fn compute_states(&self) -> Vec<BodyState> {
        let mb = self
            .world
            .multibody_joints
            .get_multibody(self.multibody)
            .unwrap();
        self.states_with_velocity(&mb.generalized_velocity().into_owned())
    }

    /// Body states at the current positions with the generalised velocity `qd`.
    fn states_with_velocity(&self, qd: &DVector<f64>) -> Vec<BodyState> {
        let mb = self
            .world
            .multibody_joints
            .get_multibody(self.multibody)
            .unwrap();
        self.mech
            .body_link
            .iter()
            .enumerate()
            .map(|(bi, &li)| {
                let rb = &self.world.bodies[self.link_body[li]];
                let p = rb.position();
                let j = mb.body_jacobian(self.link_id[li]);
                let vel = j * qd;
                let mut st = BodyState {
                    position: nv(p.translation),
                    rotation: uq(p.rotation),
                    linvel: Vector3::new(vel[0], vel[1], vel[2]),
                    angvel: Vector3::new(vel[3], vel[4], vel[5]),
                };
                if let Some(c) = self.merged_into[li] {
                    // A body on a merged link (a hub): the child's motion without the
                    // child's rotation about the joint axis.
                    let dc = self.mech.links[c].dofs[0];
                    let a = self.mech.dofs[dc].axis;
                    let (q_rot, qd_rot) = (self.joint_angle(c), qd[self.dof_index[dc]]);
                    let r =
                        st.rotation * (self.mech.model.bodies[bi].cog - self.mech.links[c].origin);
                    let a_w = st.rotation * a;
                    st.position += r;
                    st.linvel += st.angvel.cross(&r);
                    st.angvel -= qd_rot * a_w;
                    st.rotation *=
                        UnitQuaternion::from_axis_angle(&nalgebra::Unit::new_normalize(a), -q_rot);
                }
                st
            })
            .collect()
    }

    /// Angle of the rotational DOF of a (merged or plain) 1-DOF link.
    fn joint_angle(&self, li: usize) -> f64 {
        let mb = self
            .world
            .multibody_joints
            .get_multibody(self.multibody)
            .unwrap();
        mb.link(self.link_id[li]).unwrap().joint().coords()[3]
    }

    /// Advances one step with `inputs` held over it.
    pub fn step(&mut self, inputs: &Inputs) {
        let t0 = Instant::now();
        // The states after the previous step are the states at the start of this one.
        let states = std::mem::take(&mut self.states);
        let qd_before: DVector<f64> = self
            .world
            .multibody_joints
            .get_multibody(self.multibody)
            .unwrap()
            .generalized_velocity()
            .into_owned();
        let force_states = self.states_with_velocity(&self.force_velocity(&qd_before));
        self.qd_previous = Some(qd_before.clone());
        let wrench = self.body_wrenches(&force_states, inputs);
        let link_wrench = self.link_wrenches(&states, &wrench, &qd_before);
        self.apply_link_wrenches(&link_wrench);
        self.set_friction_levels();
        drop(states);
        // Positions at the start of the step: the joint springs act with them over the step.
        let q_start = if self.friction_dofs.is_empty() {
            Vec::new()
        } else {
            self.generalized_position()
        };
        let t1 = Instant::now();
        self.world.step();
        let t2 = Instant::now();
        self.time += self.dt;
        let qd = self.update_accelerations(&qd_before);
        self.refresh_states();
        self.advance_contacts(inputs);
        self.update_friction(&q_start, &qd_before, &qd);
        let t3 = Instant::now();
        self.timing.steps += 1;
        self.timing.forces += t1 - t0;
        self.timing.rapier += t2 - t1;
        self.timing.post += t3 - t2;
    }

    /// The velocity the body forces of this step see: qd(t) at the start of the step.
    ///
    /// Rapier's symplectic Euler is Störmer–Verlet: the positions are the states at tₙ,
    /// and the velocity qdₙ = (qₙ − qₙ₋₁)/h is qd(tₙ − h/2). A damper fed with qdₙ acts
    /// half a step late, which adds a stiffness c·ω²·h/2: first order, and where a forced
    /// response sits near a resonance it moves |H| by several % (11 % on the vehicle's
    /// engine mount at 1 ms, docs/accuracy.md). The linear extrapolation
    /// qdₙ + (qdₙ − qdₙ₋₁)/2 is qd(tₙ) to O(h²) (Adams–Bashforth 2 in the dampers); the
    /// joint dampers need none of this (their half-explicit, half-implicit split is
    /// trapezoidal already). The first step after the velocity is set uses qdₙ.
    fn force_velocity(&self, qd: &DVector<f64>) -> DVector<f64> {
        match &self.qd_previous {
            Some(prev) => qd + 0.5 * (qd - prev),
            None => qd.clone(),
        }
    }

    /// External wrenches on each model body at the start of the step: loop springs,
    /// tyre contacts (on the road displaced by the inputs), point forces.
    fn body_wrenches(
        &mut self,
        states: &[BodyState],
        inputs: &Inputs,
    ) -> Vec<(Vector3<f64>, Vector3<f64>)> {
        let model = &self.mech.model;
        let mut wrench = vec![(Vector3::zeros(), Vector3::zeros()); model.bodies.len()];
        for s in &self.mech.springs {
            s.add_wrenches(model, states, &mut wrench);
        }
        self.tyre_outputs.clear();
        for (ti, t) in self.mech.tyres.iter().enumerate() {
            let kin = self.tyre_kinematics(ti, states, inputs);
            let o = match &self.rings[ti] {
                // The belt's springs on the wheel and the contact's out-of-plane forces.
                Some((ring, st)) => ring.wheel_output(st, &kin),
                None => t.model.contact(&self.tyre_states[ti], &kin),
            };
            wrench[t.wheel].0 += o.force;
            wrench[t.wheel].1 += o.moment;
            self.tyre_outputs.push(o);
        }
        for (b, m) in &inputs.body_torques {
            wrench[*b].1 += m;
        }
        for (b, p, f) in &inputs.point_forces {
            let st = &states[*b];
            let arm = st.point(&model.bodies[*b].cog, p) - st.position;
            wrench[*b].0 += f;
            wrench[*b].1 += arm.cross(f);
        }
        wrench
    }

    /// Per-link wrenches from the body wrenches, plus the explicit half of the joint
    /// dampers; a merged link's share moved to its child and parent.
    fn link_wrenches(
        &self,
        states: &[BodyState],
        wrench: &[(Vector3<f64>, Vector3<f64>)],
        qd_before: &DVector<f64>,
    ) -> Vec<(Vector3<f64>, Vector3<f64>)> {
        // The model bodies' wrenches the model bodies' plus the explicit half of the joint dampers
        // (equal and opposite on child and parent link, at the joint, so they act on that
        // DOF only).
        let mut link_wrench = vec![(Vector3::zeros(), Vector3::zeros()); self.link_body.len()];
        for (bi, w) in wrench.iter().enumerate() {
            let li = self.mech.body_link[bi];
            link_wrench[li] = *w;
            if self.merged_into[li].is_some() {
                // Wrenches of a merged link are kept about its Rapier body's CoM.
                let x = nv(self.world.bodies[self.link_body[li]].position().translation);
                link_wrench[li].1 += (states[bi].position - x).cross(&w.0);
            }
        }
        if self.compensation {
            for (d, dof) in self.mech.dofs.iter().enumerate() {
                if dof.damping == 0.0 || dof.joint.is_none() {
                    continue;
                }
                let tau = -0.5 * dof.damping * qd_before[self.dof_index[d]];
                let li = dof.link;
                let parent = self.mech.links[li].parent;
                let (a_w, p_w) = match parent {
                    Some(p) => {
                        let pose = self.world.bodies[self.link_body[p]].position();
                        let r = uq(pose.rotation);
                        (
                            r * dof.axis,
                            nv(pose.translation) + r * (dof.anchor - self.mech.links[p].origin),
                        )
                    }
                    None => (dof.axis, dof.anchor),
                };
                let x_child = nv(self.world.bodies[self.link_body[li]].position().translation);
                match dof.kind {
                    DofKind::Rotation => {
                        link_wrench[li].1 += tau * a_w;
                        if let Some(p) = parent {
                            link_wrench[p].1 -= tau * a_w;
                        }
                    }
                    DofKind::Translation => {
                        let f = tau * a_w;
                        link_wrench[li].0 += f;
                        link_wrench[li].1 += (p_w - x_child).cross(&f);
                        if let Some(p) = parent {
                            let x_p =
                                nv(self.world.bodies[self.link_body[p]].position().translation);
                            link_wrench[p].0 -= f;
                            link_wrench[p].1 -= (p_w - x_p).cross(&f);
                        }
                    }
                }
            }
        }
        // A merged link has no body: its force goes to the child (about the child's CoM,
        // on the joint axis), its torque about the axis to its parent, the rest to the child.
        for li in 0..link_wrench.len() {
            if let Some(c) = self.merged_into[li] {
                let (f, m) = std::mem::take(&mut link_wrench[li]);
                let pose = self.world.bodies[self.link_body[c]].position();
                let r = uq(pose.rotation);
                let a_w = r * self.mech.dofs[self.mech.links[c].dofs[0]].axis;
                let m_axis = m.dot(&a_w) * a_w;
                link_wrench[c].0 += f;
                link_wrench[c].1 += m - m_axis;
                if let Some(p) = self.mech.links[li].parent {
                    link_wrench[p].1 += m_axis;
                }
            }
        }
        link_wrench
    }

    fn apply_link_wrenches(&mut self, link_wrench: &[(Vector3<f64>, Vector3<f64>)]) {
        for (li, (f, m)) in link_wrench.iter().enumerate() {
            if self.merged_into[li].is_some() {
                continue;
            }
            let rb = &mut self.world.bodies[self.link_body[li]];
            rb.reset_forces(false);
            rb.reset_torques(false);
            rb.add_force(v(f), false);
            rb.add_torque(v(m), false);
        }
    }

    /// Stick-slip: breakaway level while stuck, sliding level while moving.
    fn set_friction_levels(&mut self) {
        {
            let mb = self
                .world
                .multibody_joints
                .get_multibody_mut(self.multibody)
                .unwrap();
            for (k, &d) in self.friction_dofs.iter().enumerate() {
                let f = self.mech.dofs[d].friction.unwrap();
                let level = if self.friction[k].stuck {
                    f.static_level
                } else {
                    f.kinetic_level
                };
                mb.frictions_mut()[self.dof_index[d]] = level;
            }
        }
    }

    /// Body accelerations after the step from the change of the generalised velocity;
    /// returns the new generalised velocity.
    fn update_accelerations(&mut self, qd_before: &DVector<f64>) -> DVector<f64> {
        let mb = self
            .world
            .multibody_joints
            .get_multibody(self.multibody)
            .unwrap();
        let qd = mb.generalized_velocity().into_owned();
        let qdd = (&qd - qd_before) / self.dt;
        // Body accelerations (CoG linear, angular): J q̈ (+ the J̇ q̇ centripetal part is
        // added per sensor point from ω).
        for (bi, &li) in self.mech.body_link.iter().enumerate() {
            let j = mb.body_jacobian(self.link_id[li]);
            let a = j * &qdd;
            let (mut lin, mut ang) = (
                Vector3::new(a[0], a[1], a[2]),
                Vector3::new(a[3], a[4], a[5]),
            );
            if let Some(c) = self.merged_into[li] {
                // The merged child's acceleration, moved to this body's CoG (on the joint
                // axis), without the child's angular acceleration about the axis.
                let dc = self.mech.links[c].dofs[0];
                let pose = self.world.bodies[self.link_body[c]].position();
                let rc = uq(pose.rotation);
                let r = rc * (self.mech.model.bodies[bi].cog - self.mech.links[c].origin);
                lin += ang.cross(&r);
                ang -= qdd[self.dof_index[dc]] * (rc * self.mech.dofs[dc].axis);
            }
            self.accel[bi] = (lin, ang);
        }
        qd
    }

    fn advance_contacts(&mut self, inputs: &Inputs) {
        let states = &self.states;
        // Tyre transient states advance with the velocity Rapier moved the wheel with
        // over this step (v at the end of the step: symplectic Euler), so the tread
        // deflection stays the integral of the slip velocity; advancing with the old
        // velocity would lag it by Δv·dt each step — an artificial carcass damping of
        // order k·dt, as large as the physical one.
        let g = self.mech.model.gravity.norm();
        for (ti, t) in self.mech.tyres.iter().enumerate() {
            let kin = self.tyre_kinematics(ti, states, inputs);
            match &mut self.rings[ti] {
                // The ring in sub-steps of at most RING_SUBSTEP_S on the wheel's motion
                // at the end of the step (its acceleration over the step included).
                Some((ring, st)) => {
                    let n = (self.dt / RING_SUBSTEP_S).ceil().max(1.0) as usize;
                    ring.wheel_advance(st, &kin, self.accel[t.wheel], g, self.dt, n);
                }
                None => t.model.advance(&mut self.tyre_states[ti], &kin, self.dt),
            }
        }
    }

    /// Gives tyre `ti` a rigid-ring belt (MF-Swift's in-plane belt on sidewall springs,
    /// the contact on the ring; `carvib_tyre::ring`). The ring starts where its springs
    /// carry the tyre's static load; its weight (gravity on the belt) goes through the
    /// contact, so the wheel body should not also carry the belt's mass.
    pub fn set_rigid_ring(&mut self, ti: usize, ring: RingTyre) {
        let t = &self.mech.tyres[ti];
        let st = RingState {
            z: t.static_load.0 / ring.ring.c_translation,
            contact: t.initial_state(),
            ..Default::default()
        };
        self.rings[ti] = Some((ring, st));
    }

    /// The rigid-ring states (None for a point-contact tyre).
    pub fn ring_states(&self) -> Vec<Option<RingState>> {
        self.rings
            .iter()
            .map(|r| r.as_ref().map(|(_, s)| *s))
            .collect()
    }

    /// Kinematics of tyre `ti` on the road the inputs displace (height, rate, slope).
    fn tyre_kinematics(
        &self,
        ti: usize,
        states: &[BodyState],
        inputs: &Inputs,
    ) -> carvib_tyre::WheelKinematics {
        let t = &self.mech.tyres[ti];
        let (dh, dhd) = inputs.road.get(ti).copied().unwrap_or((0.0, 0.0));
        let slope = inputs.road_slope.get(ti).copied().unwrap_or(0.0);
        t.kinematics_sloped(&states[t.wheel], (t.road_height + dh, dhd), slope)
    }

    fn update_friction(&mut self, q_start: &[f64], qd_before: &DVector<f64>, qd: &DVector<f64>) {
        // Friction bookkeeping.
        for (k, &d) in self.friction_dofs.iter().enumerate() {
            let f = self.mech.dofs[d].friction.unwrap();
            let vel = qd[self.dof_index[d]];
            self.friction[k].velocity = vel;
            self.friction[k].stuck = vel.abs() < f.stick_velocity;
            self.friction[k].force = self.friction_force_estimate(d, q_start, qd_before, qd);
        }
    }

    /// Friction force on a translational friction DOF from the Newton equation of the
    /// DOF's parent body (the strut) along the DOF axis: m a = F_parent_joint − F_slider −
    /// m g. Returns 0 where the parent is not a single-DOF translational link.
    fn friction_force_estimate(
        &self,
        d: usize,
        q: &[f64],
        qd0: &DVector<f64>,
        qd1: &DVector<f64>,
    ) -> f64 {
        let mech = &self.mech;
        let dof = &mech.dofs[d];
        let link = &mech.links[dof.link];
        let Some(parent) = link.parent else {
            return 0.0;
        };
        let pl = &mech.links[parent];
        let Some(pb) = pl.body else { return 0.0 };
        if pl.dofs.len() != 1
            || mech.dofs[pl.dofs[0]].kind != DofKind::Translation
            || dof.kind != DofKind::Translation
        {
            return 0.0;
        }
        let axis = dof.axis;
        let m = mech.model.bodies[pb].mass;
        // The joint forces exactly as the step applied them (start-of-step position, the
        // implicit spring's k·h·v⁺, the damper split between v⁺ and vₙ), so that the
        // impulse balance of the strut closes.
        let h = self.dt / self.substeps as f64;
        let joint_force = |j: usize| {
            let dj = &mech.dofs[j];
            let (v0, v1) = (qd0[self.dof_index[j]], qd1[self.dof_index[j]]);
            if self.compensation {
                -dj.stiffness * (q[j] - dj.rest) - 0.5 * dj.damping * (v0 + v1)
            } else {
                -dj.stiffness * (q[j] + h * v1 - dj.rest) - dj.damping * v1
            }
        };
        let f_parent = joint_force(pl.dofs[0]);
        let f_slider = joint_force(d);
        let a = self.accel[pb].0.dot(&axis);
        let g = mech.model.gravity.dot(&axis);

        // Strut: m a = f_parent (from the body side) − f_slider (reaction of the hub side)
        //        + m g − F_friction (on the strut, reaction of the friction on the hub).
        f_parent - f_slider + m * g - m * a
    }

    /// Acceleration of a body point along a body-fixed axis (design-position point and axis),
    /// gravity excluded.
    pub fn point_acceleration(
        &self,
        states: &[BodyState],
        body: usize,
        point: &Vector3<f64>,
        axis: &Vector3<f64>,
    ) -> f64 {
        let st = &states[body];
        let r = st.rotation * (point - self.mech.model.bodies[body].cog);
        let (a, alpha) = self.accel[body];
        let ap = a + alpha.cross(&r) + st.angvel.cross(&st.angvel.cross(&r));
        ap.dot(&(st.rotation * axis))
    }

    /// Accelerations of the model's sensors (last step).
    pub fn sensor_accelerations(&self) -> Vec<f64> {
        self.mech
            .model
            .sensors
            .iter()
            .map(|s| self.point_acceleration(&self.states, s.body, &s.point, &s.axis))
            .collect()
    }

    pub fn friction_states(&self) -> &[FrictionState] {
        &self.friction
    }
    /// Mechanism DOF index of each friction state.
    pub fn friction_dofs(&self) -> &[usize] {
        &self.friction_dofs
    }
    /// The tyre forces applied over the last step (empty before the first), per tyre.
    pub fn tyre_outputs(&self) -> &[ContactOutput] {
        &self.tyre_outputs
    }

    pub fn tyre_states(&self) -> &[ContactState] {
        &self.tyre_states
    }
}

/// One Rapier body per mechanism link (a merged link shares its child's body).
fn insert_link_bodies(
    world: &mut PhysicsWorld,
    mech: &Mechanism,
    ground: RigidBodyHandle,
    merged_into: &[Option<usize>],
) -> Vec<RigidBodyHandle> {
    let model = &mech.model;
    let mut link_body = Vec::new();
    for (li, l) in mech.links.iter().enumerate() {
        if merged_into[li].is_some() {
            // Placeholder, replaced by the child's body below.
            link_body.push(ground);
            continue;
        }
        let (mass, inertia) = match l.body {
            Some(b) => (model.bodies[b].mass, model.bodies[b].inertia),
            None => (0.0, Vector3::zeros()),
        };
        let mp = MassProperties::new(Vector::ZERO, mass, v(&inertia));
        let rb = RigidBodyBuilder::dynamic()
            .translation(v(&l.origin))
            .additional_mass_properties(mp)
            .can_sleep(false);
        link_body.push(world.insert_body(rb));
    }
    for (li, m) in merged_into.iter().enumerate() {
        if let Some(c) = m {
            link_body[li] = link_body[*c];
        }
    }
    link_body
}

/// The tree's joints as Rapier multibody joints with their springs.
fn insert_joints(
    world: &mut PhysicsWorld,
    mech: &Mechanism,
    ground: RigidBodyHandle,
    link_body: &[RigidBodyHandle],
    merged_into: &[Option<usize>],
) -> Result<(), SimError> {
    let mut first_handle = None;
    for (li, l) in mech.links.iter().enumerate() {
        if (mech.free_root && li == 0) || merged_into[li].is_some() {
            continue;
        }
        let d = &mech.dofs[l.dofs[0]];
        // A merged parent: this joint also carries the parent's translation.
        let merged_parent = l.parent.filter(|&p| merged_into[p] == Some(li));
        let rapier_parent = match merged_parent {
            Some(p) => mech.links[p].parent,
            None => l.parent,
        };
        let parent_origin = rapier_parent
            .map(|p| mech.links[p].origin)
            .unwrap_or(Vector3::zeros());
        let parent_body = rapier_parent.map(|p| link_body[p]).unwrap_or(ground);
        let mut springs: Vec<(usize, f64, f64)> = Vec::new();
        let (mask, rot) = match merged_parent {
            None => {
                // Joint frame: its local x axis is the DOF axis.
                let rot = Rotation::from_rotation_arc(Vector::X, v(&d.axis.normalize()));
                let (mask, axis) = match d.kind {
                    DofKind::Rotation => (JointAxesMask::LOCKED_REVOLUTE_AXES, 3),
                    DofKind::Translation => (JointAxesMask::LOCKED_PRISMATIC_AXES, 0),
                };
                springs.push((axis, d.stiffness, d.rest));
                (mask, rot)
            }
            Some(p) => {
                // Translation along the frame's z, then rotation about its x.
                let dt_ = &mech.dofs[mech.links[p].dofs[0]];
                let (x, z) = (d.axis.normalize(), dt_.axis.normalize());
                let y = z.cross(&x);
                let m = rapier3d_f64::math::Matrix::from_cols(v(&x), v(&y), v(&z));
                let rot = Rotation::from_mat3(&m);
                springs.push((2, dt_.stiffness, dt_.rest));
                springs.push((3, d.stiffness, d.rest));
                let mask = JointAxesMask::LIN_X
                    | JointAxesMask::LIN_Y
                    | JointAxesMask::ANG_Y
                    | JointAxesMask::ANG_Z;
                (mask, rot)
            }
        };
        let f1 = Pose::from_parts(v(&(d.anchor - parent_origin)), rot);
        let f2 = Pose::from_parts(v(&(d.anchor - l.origin)), rot);
        let joint: GenericJoint = GenericJointBuilder::new(mask)
            .local_frame1(f1)
            .local_frame2(f2)
            .build();
        let handle = world
            .multibody_joints
            .insert(parent_body, link_body[li], joint, true)
            .ok_or_else(|| SimError::JointRefused {
                joint: d.name.clone(),
            })?;
        // `insert` takes a GenericJoint: set the springs on the stored joint.
        let (mb, lid) = world.multibody_joints.get_mut(handle).unwrap();
        for (axis, k, rest) in springs {
            if k > 0.0 {
                mb.link_mut(lid).unwrap().joint.set_spring(axis, k, rest);
            }
        }
        first_handle.get_or_insert(handle);
    }
    if first_handle.is_none() {
        return Err(SimError::NoJoints);
    }
    Ok(())
}

/// The multibody, each link's id in it and each mechanism DOF's generalised index.
fn map_dofs(
    world: &mut PhysicsWorld,
    mech: &Mechanism,
    link_body: &[RigidBodyHandle],
    merged_into: &[Option<usize>],
    dt: f64,
) -> Result<(MultibodyIndex, Vec<usize>, Vec<usize>), SimError> {
    let multibody = world
        .multibody_joints
        .rigid_body_link(link_body[mech.links.len() - 1])
        .map(|l| l.multibody)
        .unwrap();
    let mut link_id = Vec::new();
    for (i, &b) in link_body.iter().enumerate() {
        let l = world
            .multibody_joints
            .rigid_body_link(b)
            .filter(|l| l.multibody == multibody)
            .ok_or(SimError::NotOneTree { link: i })?;
        link_id.push(l.id);
    }
    // Rapier turns a dynamic root into a free (6-DOF) root lazily, inside `step`: take
    // one negligible step (1e-12 s) so the DOF layout is final before mapping it.
    world.integration_parameters.dt = 1e-12;
    world.step();
    world.integration_parameters.dt = dt;
    let mb = &world.multibody_joints.get_multibody(multibody).unwrap();
    let mut dof_index = vec![0; mech.dofs.len()];
    for (li, l) in mech.links.iter().enumerate() {
        let link = mb.link(link_id[li]).unwrap();
        // A merged joint's DOFs: the parent's translation first, then the rotation.
        let offset = match merged_into[li] {
            Some(_) => 0,
            None if l.parent.is_some_and(|p| merged_into[p] == Some(li)) => 1,
            None => 0,
        };
        for (k, &d) in l.dofs.iter().enumerate() {
            dof_index[d] = link.assembly_id() + offset + k;
        }
    }
    if mb.ndofs() != mech.dofs.len() {
        return Err(SimError::DofCount {
            rapier: mb.ndofs(),
            mechanism: mech.dofs.len(),
        });
    }
    Ok((multibody, link_id, dof_index))
}

/// Links whose single translational DOF can share one Rapier joint with their child's
/// single rotational DOF (Rapier joints take one linear plus one angular free axis): a
/// link without mass, with exactly one child, orthogonal axes, and its frame origin, the
/// child's origin and the child's joint anchor on the rotation axis. Each merge removes a
/// Rapier link: Rapier's multibody cost grows with links × DOF².
fn mergeable_links(mech: &Mechanism) -> Vec<Option<usize>> {
    let n = mech.links.len();
    let mut out = vec![None; n];
    for li in 0..n {
        let l = &mech.links[li];
        if (mech.free_root && li == 0) || l.dofs.len() != 1 {
            continue;
        }
        let massless = l.body.is_none_or(|b| mech.model.bodies[b].mass == 0.0);
        let dl = &mech.dofs[l.dofs[0]];
        if !massless || dl.kind != DofKind::Translation {
            continue;
        }
        let children: Vec<usize> = (0..n)
            .filter(|&c| mech.links[c].parent == Some(li))
            .collect();
        let [c] = children[..] else { continue };
        let lc = &mech.links[c];
        if lc.dofs.len() != 1 || out.contains(&Some(c)) {
            continue;
        }
        let dc = &mech.dofs[lc.dofs[0]];
        if dc.kind != DofKind::Rotation || dc.axis.dot(&dl.axis).abs() > 1e-9 {
            continue;
        }
        let on_axis = |p: &Vector3<f64>| {
            let r = p - dc.anchor;
            (r - r.dot(&dc.axis) * dc.axis).norm() < 1e-9
        };
        let body_cog_ok = l.body.is_none_or(|b| on_axis(&mech.model.bodies[b].cog));
        if on_axis(&l.origin) && on_axis(&lc.origin) && body_cog_ok {
            out[li] = Some(c);
        }
    }
    out
}
