//! The mechanics of a carvib model, independent of Rapier.
//!
//! * [`Mechanism`]: the kinematic tree of 1-DOF joints (multi-DOF joints become chains
//!   through massless links, exactly as the Rapier assembly does), with a nonlinear
//!   forward kinematics of its own.
//! * [`elements`]: the force laws of the loop-closing springs and the tyres, shared with
//!   the time-domain simulator so both see the same physics.
//! * Statics: the preloads that make the design position the static equilibrium.
//! * [`linear`]: linearisation about that equilibrium (M, C, K), modes and forced response.
//!
//! Generalised coordinates: one per elementary joint DOF, in tree order; a free-floating
//! root contributes 6 (translation of its CoG along world x, y, z, then a small rotation
//! vector about world x, y, z through the CoG), as Rapier's free multibody root does.

pub mod elements;
pub mod frf;
pub mod linear;

use carvib_model::{Attach, DofKind, DryFriction, Model};
use carvib_tyre::TyreModel;
use elements::{BodyState, TyreElement};
use nalgebra::{DMatrix, DVector, Isometry3, Matrix3xX, Translation3, UnitQuaternion, Vector3};

/// One generalised coordinate.
#[derive(Debug, Clone)]
pub struct Dof {
    /// `joint.dof_index` (e.g. `D.rot_x`), or `root.<body>.tx` for a free root.
    pub name: String,
    pub link: usize,
    pub kind: DofKind,
    /// Axis in world coordinates at the design position.
    pub axis: Vector3<f64>,
    /// Point on the axis (design position).
    pub anchor: Vector3<f64>,
    pub stiffness: f64,
    pub damping: f64,
    pub friction: Option<DryFriction>,
    /// Spring rest coordinate derived by the statics (0 for unloaded DOFs).
    pub rest: f64,
    /// Index of the model joint (None for a free root).
    pub joint: Option<usize>,
}

/// A link of the tree: a model body, or a massless link inside a multi-DOF joint chain.
#[derive(Debug, Clone)]
pub struct Link {
    pub name: String,
    pub body: Option<usize>,
    pub parent: Option<usize>,
    /// DOFs between the parent link (or the ground) and this link, in chain order.
    pub dofs: Vec<usize>,
    /// Frame origin in the design position: the CoG for bodies, the joint anchor otherwise.
    pub origin: Vector3<f64>,
    /// All DOFs from the ground to this link (ancestors first).
    pub path: Vec<usize>,
}

/// The kinematic tree plus the force elements of a model, with derived preloads.
#[derive(Debug, Clone)]
pub struct Mechanism {
    pub model: Model,
    pub links: Vec<Link>,
    pub dofs: Vec<Dof>,
    /// Link of each body.
    pub body_link: Vec<usize>,
    /// True when the root body is free-floating (6 DOF), false when joined to ground.
    pub free_root: bool,
    pub springs: Vec<elements::SpringElement>,
    pub tyres: Vec<TyreElement>,
}

/// Configuration of the whole tree: the pose and the world-frame DOF axes at `q`.
pub struct Kinematics {
    /// Pose of each link (maps design-position world points to current world points).
    pub link_pose: Vec<Isometry3<f64>>,
    /// Current world axis and anchor of each DOF.
    pub axis: Vec<Vector3<f64>>,
    pub anchor: Vec<Vector3<f64>>,
}

/// A model that cannot be assembled: its tyre data, or its statics.
#[derive(Debug, thiserror::Error)]
pub enum MechError {
    #[error("tyre `{tyre}`: {source}")]
    Tyre {
        tyre: String,
        #[source]
        source: carvib_tyre::TyreError,
    },
    #[error("{0}")]
    Model(String),
}

impl Mechanism {
    /// Builds the tree, reads the tyre property files and derives the static preloads.
    pub fn new(model: &Model) -> Result<Mechanism, MechError> {
        let mut tyre_models = Vec::new();
        for t in &model.tyres {
            let (tm, _warnings) =
                TyreModel::from_tir_file(&t.property_file).map_err(|source| MechError::Tyre {
                    tyre: t.name.clone(),
                    source,
                })?;
            tyre_models.push(tm);
        }
        let mut m = Self::build(model, tyre_models);
        m.derive_preloads()?;
        Ok(m)
    }

    fn build(model: &Model, tyre_models: Vec<TyreModel>) -> Mechanism {
        let mut links: Vec<Link> = Vec::new();
        let mut dofs: Vec<Dof> = Vec::new();
        let mut body_link = vec![usize::MAX; model.bodies.len()];
        let root = model.root();
        let root_joint = model.parent_joint(root);
        let free_root = root_joint.is_none();
        // Adds the chain of a joint from `parent_link` to `body`.
        let add_joint = |links: &mut Vec<Link>,
                         dofs: &mut Vec<Dof>,
                         ji: usize,
                         parent_link: Option<usize>|
         -> usize {
            let j = &model.joints[ji];
            let body = &model.bodies[j.child];
            let mut parent = parent_link;
            let n = j.dofs.len();
            for (k, d) in j.dofs.iter().enumerate() {
                let last = k + 1 == n;
                let li = links.len();
                let di = dofs.len();
                let tag = match d.kind {
                    DofKind::Rotation => "rot",
                    DofKind::Translation => "trans",
                };
                dofs.push(Dof {
                    name: format!("{}.{}{}", j.name, tag, k),
                    link: li,
                    kind: d.kind,
                    axis: d.axis.into_inner(),
                    anchor: j.anchor,
                    stiffness: d.stiffness,
                    damping: d.damping,
                    friction: d.friction,
                    rest: 0.0,
                    joint: Some(ji),
                });
                let mut path = parent.map(|p| links[p].path.clone()).unwrap_or_default();
                path.push(di);
                links.push(Link {
                    name: if last {
                        body.name.clone()
                    } else {
                        format!("{}#{}", j.name, k)
                    },
                    body: if last { Some(j.child) } else { None },
                    parent,
                    dofs: vec![di],
                    origin: if last { body.cog } else { j.anchor },
                    path,
                });
                parent = Some(li);
            }
            parent.unwrap()
        };
        if free_root {
            let c = model.bodies[root].cog;
            let names = ["tx", "ty", "tz", "rx", "ry", "rz"];
            let mut ids = Vec::new();
            for (k, nm) in names.iter().enumerate() {
                ids.push(dofs.len());
                dofs.push(Dof {
                    name: format!("root.{}.{}", model.bodies[root].name, nm),
                    link: 0,
                    kind: if k < 3 {
                        DofKind::Translation
                    } else {
                        DofKind::Rotation
                    },
                    axis: Vector3::ith(k % 3, 1.0),
                    anchor: c,
                    stiffness: 0.0,
                    damping: 0.0,
                    friction: None,
                    rest: 0.0,
                    joint: None,
                });
            }
            links.push(Link {
                name: model.bodies[root].name.clone(),
                body: Some(root),
                parent: None,
                dofs: ids.clone(),
                origin: c,
                path: ids,
            });
            body_link[root] = 0;
        } else {
            let li = add_joint(&mut links, &mut dofs, root_joint.unwrap(), None);
            body_link[root] = li;
        }
        // Breadth-first over the joints whose parent is placed.
        let mut placed = vec![false; model.joints.len()];
        if let Some(rj) = root_joint {
            placed[rj] = true;
        }
        loop {
            let mut progress = false;
            for ji in 0..model.joints.len() {
                if placed[ji] {
                    continue;
                }
                if let Attach::Body(p) = model.joints[ji].parent {
                    if body_link[p] != usize::MAX {
                        let li = add_joint(&mut links, &mut dofs, ji, Some(body_link[p]));
                        body_link[model.joints[ji].child] = li;
                        placed[ji] = true;
                        progress = true;
                    }
                }
            }
            if !progress {
                break;
            }
        }
        let springs = model
            .springs
            .iter()
            .map(|s| elements::SpringElement::new(s, model))
            .collect();
        let tyres = model
            .tyres
            .iter()
            .zip(tyre_models)
            .map(|(t, tm)| TyreElement::new(t, tm, model))
            .collect();
        Mechanism {
            model: model.clone(),
            links,
            dofs,
            body_link,
            free_root,
            springs,
            tyres,
        }
    }

    pub fn ndofs(&self) -> usize {
        self.dofs.len()
    }

    /// Nonlinear forward kinematics at `q`.
    pub fn kinematics(&self, q: &[f64]) -> Kinematics {
        let n = self.dofs.len();
        let mut link_pose = vec![Isometry3::identity(); self.links.len()];
        let mut axis = vec![Vector3::zeros(); n];
        let mut anchor = vec![Vector3::zeros(); n];
        for (li, l) in self.links.iter().enumerate() {
            let parent = l
                .parent
                .map(|p| link_pose[p])
                .unwrap_or_else(Isometry3::identity);
            let mut pose = parent;
            if self.free_root && li == 0 {
                let c = l.origin;
                let t = Vector3::new(q[0], q[1], q[2]);
                let rv = Vector3::new(q[3], q[4], q[5]);
                let r = UnitQuaternion::from_scaled_axis(rv);
                // p = c + t + R (x - c)
                pose = Isometry3::from_parts(Translation3::from(c + t - (r * c)), r);
                for k in 0..3 {
                    axis[k] = Vector3::ith(k, 1.0);
                    anchor[k] = c + t;
                    axis[k + 3] = Vector3::ith(k, 1.0);
                    anchor[k + 3] = c + t;
                }
            } else {
                for &d in &l.dofs {
                    let dof = &self.dofs[d];
                    let a_w = pose.rotation * dof.axis;
                    let c_w = pose * nalgebra::Point3::from(dof.anchor);
                    axis[d] = a_w;
                    anchor[d] = c_w.coords;
                    let local = match dof.kind {
                        DofKind::Rotation => {
                            let r = UnitQuaternion::from_axis_angle(
                                &nalgebra::Unit::new_normalize(dof.axis),
                                q[d],
                            );
                            Isometry3::from_parts(
                                Translation3::from(dof.anchor - r * dof.anchor),
                                r,
                            )
                        }
                        DofKind::Translation => Isometry3::from_parts(
                            Translation3::from(dof.axis * q[d]),
                            UnitQuaternion::identity(),
                        ),
                    };
                    pose *= local;
                }
            }
            link_pose[li] = pose;
        }
        Kinematics {
            link_pose,
            axis,
            anchor,
        }
    }

    /// Jacobian (3 x n) of the world velocity of the point that is at `p_design` on `link`
    /// in the design position, and (3 x n) of the link's angular velocity, at `kin`.
    pub fn jacobians(
        &self,
        kin: &Kinematics,
        link: usize,
        p_design: &Vector3<f64>,
    ) -> (Matrix3xX<f64>, Matrix3xX<f64>) {
        let n = self.dofs.len();
        let p = kin.link_pose[link] * nalgebra::Point3::from(*p_design);
        let mut jv = Matrix3xX::zeros(n);
        let mut jw = Matrix3xX::zeros(n);
        for &d in &self.links[link].path {
            let a = kin.axis[d];
            match self.dofs[d].kind {
                DofKind::Translation => jv.set_column(d, &a),
                DofKind::Rotation => {
                    jv.set_column(d, &a.cross(&(p.coords - kin.anchor[d])));
                    jw.set_column(d, &a);
                }
            }
        }
        (jv, jw)
    }

    /// World state of every body at (q, qd) (CoG frame, world velocities).
    pub fn body_states(&self, kin: &Kinematics, qd: &[f64]) -> Vec<BodyState> {
        let qd = DVector::from_column_slice(qd);
        self.model
            .bodies
            .iter()
            .enumerate()
            .map(|(bi, b)| {
                let li = self.body_link[bi];
                let pose = kin.link_pose[li];
                let (jv, jw) = self.jacobians(kin, li, &b.cog);
                let position = pose * nalgebra::Point3::from(b.cog);
                BodyState {
                    position: position.coords,
                    rotation: pose.rotation,
                    linvel: &jv * &qd,
                    angvel: &jw * &qd,
                }
            })
            .collect()
    }

    /// Generalised forces at (q, qd) from gravity, joint springs/dampers, springs and tyres
    /// (friction excluded). `tyre_states` are the tyres' transient states.
    pub fn generalized_forces(&self, q: &[f64], qd: &[f64], include_gravity: bool) -> DVector<f64> {
        self.generalized_forces_on_road(q, qd, include_gravity, &[])
    }

    /// [`Self::generalized_forces`] with the road under tyre `i` displaced by `road[i].0`
    /// [m] and moving at `road[i].1` [m/s] (missing entries: level, at rest).
    pub(crate) fn generalized_forces_on_road(
        &self,
        q: &[f64],
        qd: &[f64],
        include_gravity: bool,
        road: &[(f64, f64)],
    ) -> DVector<f64> {
        let n = self.dofs.len();
        let kin = self.kinematics(q);
        let states = self.body_states(&kin, qd);
        let mut wrench = vec![(Vector3::zeros(), Vector3::zeros()); self.model.bodies.len()];
        if include_gravity {
            for (bi, b) in self.model.bodies.iter().enumerate() {
                wrench[bi].0 += b.mass * self.model.gravity;
            }
        }
        for s in &self.springs {
            s.add_wrenches(&self.model, &states, &mut wrench);
        }
        for (ti, t) in self.tyres.iter().enumerate() {
            let st = t.standstill_state(&self.model, &states);
            let (dh, dhd) = road.get(ti).copied().unwrap_or((0.0, 0.0));
            let (f, m) = t.wrench(&states[t.wheel], &st, (t.road_height + dh, dhd));
            wrench[t.wheel].0 += f;
            wrench[t.wheel].1 += m;
        }
        let mut qf = DVector::zeros(n);
        for (bi, b) in self.model.bodies.iter().enumerate() {
            let (f, m) = wrench[bi];
            if f == Vector3::zeros() && m == Vector3::zeros() {
                continue;
            }
            let (jv, jw) = self.jacobians(&kin, self.body_link[bi], &b.cog);
            qf += jv.transpose() * f + jw.transpose() * m;
        }
        for (d, dof) in self.dofs.iter().enumerate() {
            qf[d] += -dof.stiffness * (q[d] - dof.rest) - dof.damping * qd[d];
        }
        qf
    }

    /// Mass matrix at `q`.
    pub fn mass_matrix(&self, q: &[f64]) -> DMatrix<f64> {
        let n = self.dofs.len();
        let kin = self.kinematics(q);
        let mut m = DMatrix::zeros(n, n);
        for (bi, b) in self.model.bodies.iter().enumerate() {
            if b.mass == 0.0 {
                continue;
            }
            let li = self.body_link[bi];
            let (jv, jw) = self.jacobians(&kin, li, &b.cog);
            let r = kin.link_pose[li].rotation.to_rotation_matrix();
            let i_world =
                r.matrix() * nalgebra::Matrix3::from_diagonal(&b.inertia) * r.matrix().transpose();
            m += b.mass * jv.transpose() * &jv + jw.transpose() * i_world * &jw;
        }
        m
    }

    /// Derives the preloads: every spring's rest coordinate, every tyre's road height and
    /// carcass pre-deflection, such that the design position (q = 0) is in equilibrium.
    ///
    /// Statically indeterminate load paths (two engine mounts, four tyres) share the load
    /// as the linear elastic structure does: the gravity sag Δ solves K_el Δ = Q_g and each
    /// element carries k·(its share of Δ). Tyre vertical loads then set the tyre
    /// deflections through the (nonlinear) MF vertical law; iterated for its stiffness.
    fn derive_preloads(&mut self) -> Result<(), MechError> {
        let n = self.ndofs();
        for d in &mut self.dofs {
            d.rest = 0.0;
        }
        for s in &mut self.springs {
            s.rest = 0.0;
        }
        // First guess: the weight shared equally by the tyres.
        let share =
            self.model.total_mass() * self.model.gravity.norm() / self.tyres.len().max(1) as f64;
        for t in &mut self.tyres {
            t.set_static_load(share, 0.0, 0.0);
        }
        let zero = vec![0.0; n];
        let scale = (self.model.total_mass() * self.model.gravity.norm()).max(1.0);
        // Newton on the preloads: shifting every element's unloaded state by the sag -Δ
        // changes the forces at q = 0 into those the old preloads gave at q = +Δ.
        for _iter in 0..20 {
            let r = self.generalized_forces(&zero, &zero, true);
            if r.amax() < 1e-10 * scale {
                break;
            }
            let k = self.tangent_stiffness();
            // Pseudo-inverse: zero-stiffness directions (a car rolling on free wheel
            // bearings) carry no gravity load and are left alone.
            let svd = k.clone().svd(true, true);
            let tol = 1e-9 * svd.singular_values.max();
            let delta = svd
                .solve(&r, tol)
                .map_err(|e| MechError::Model(format!("statics: {e}")))?;
            let unbalanced = &r - &k * &delta;
            if unbalanced.amax() > 1e-6 * scale {
                return Err(MechError::Model(format!(
                    "the model cannot stand in static equilibrium: gravity acts along a direction without stiffness (residual {:.3e}); check that every DOF that carries weight has a spring",
                    unbalanced.amax()
                )));
            }
            let dq: Vec<f64> = delta.iter().copied().collect();
            let kin0 = self.kinematics(&zero);
            let kin_d = self.kinematics(&dq);
            for (d, dof) in self.dofs.iter_mut().enumerate() {
                if dof.stiffness > 0.0 {
                    dof.rest -= dq[d];
                }
            }
            for s in &mut self.springs {
                let shift = s.coordinate(&self.model, &kin_d, &self.body_link)
                    - s.coordinate(&self.model, &kin0, &self.body_link);
                s.rest -= shift;
            }
            let states_d = self.body_states(&kin_d, &zero);
            let loads: Vec<(f64, f64, f64)> = self
                .tyres
                .iter()
                .map(|t| t.loads_at(&self.model, &states_d))
                .collect();
            for (t, (fz, fx, fy)) in self.tyres.iter_mut().zip(loads) {
                if fz <= 0.0 {
                    return Err(MechError::Model(format!("tyre `{}` carries no load in the design position (lift-off): check the wheel positions", t.name)));
                }
                t.set_static_load(fz, fx, fy);
            }
        }
        let r = self.generalized_forces(&zero, &zero, true);
        if r.amax() > 1e-6 * scale {
            return Err(MechError::Model(format!(
                "static equilibrium not reached: residual generalised force {:.3e}",
                r.amax()
            )));
        }
        Ok(())
    }

    /// Tangent stiffness -dQ/dq at the design position (gravity and preloads included),
    /// by central differences.
    pub fn tangent_stiffness(&self) -> DMatrix<f64> {
        let zero = vec![0.0; self.ndofs()];
        self.negative_jacobian(1e-7, |x| self.generalized_forces(x, &zero, true))
    }

    /// Damping matrix -dQ/dqd at the design position.
    pub fn damping_matrix(&self) -> DMatrix<f64> {
        let zero = vec![0.0; self.ndofs()];
        self.negative_jacobian(1e-6, |x| self.generalized_forces(&zero, x, true))
    }

    /// -df/dx at x = 0 by central differences with step h.
    fn negative_jacobian(&self, h: f64, f: impl Fn(&[f64]) -> DVector<f64>) -> DMatrix<f64> {
        let n = self.ndofs();
        let mut out = DMatrix::zeros(n, n);
        let mut x = vec![0.0; n];
        for j in 0..n {
            x[j] = h;
            let fp = f(&x);
            x[j] = -h;
            let fm = f(&x);
            x[j] = 0.0;
            out.set_column(j, &(-(fp - fm) / (2.0 * h)));
        }
        out
    }

    /// Residual generalised force at the design position (should be ~0).
    pub fn static_residual(&self) -> DVector<f64> {
        let z = vec![0.0; self.ndofs()];
        self.generalized_forces(&z, &z, true)
    }

    /// Design-position pose of a body's frame (CoG, world-aligned).
    pub fn design_pose(&self, body: usize) -> Isometry3<f64> {
        Isometry3::from_parts(
            Translation3::from(self.model.bodies[body].cog),
            UnitQuaternion::identity(),
        )
    }
}

/// Rotation vector of a rotation (log map).
pub fn rotation_vector(r: &UnitQuaternion<f64>) -> Vector3<f64> {
    r.scaled_axis()
}
