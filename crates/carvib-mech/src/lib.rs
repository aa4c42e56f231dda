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

pub mod derivatives;
pub mod elements;
pub mod frf;
pub mod linear;
pub mod modes_report;
pub mod tracking;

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

/// Newton iterations of the statics (it converges in 2–4 for the shipped models).
pub const MAX_NEWTON_ITERATIONS: usize = 20;

/// Largest gravity sag (translation [m], rotation [rad]) the statics accepts between the
/// design position and the unloaded elements (a soft suspension sags 0.1–0.2 m).
pub const MAX_SAG_M: f64 = 0.25;
pub const MAX_SAG_RAD: f64 = 0.1;

/// Iterations of nalgebra's SVD (statics) and Schur (modes) per matrix dimension: they
/// converge in a few per dimension; without a bound a NaN makes them loop forever.
pub const MAX_ITERATIONS_PER_DIM: usize = 200;

/// A model that cannot be assembled: its tyre data, or its statics.
#[derive(Debug, thiserror::Error)]
pub enum MechError {
    /// The tyre's error is the source (not repeated in this message: error chains print
    /// it once).
    #[error("tyre `{tyre}`")]
    Tyre {
        tyre: String,
        #[source]
        source: Box<carvib_tyre::TyreError>,
    },
    /// A tyre cannot carry its static load: lift-off, a load beyond its data, no carcass
    /// deflection that carries it (`why` names the tyre and the loads).
    #[error("{why}")]
    TyreLoad { tyre: String, why: String },
    /// The statics failed: the design position is not an equilibrium that Newton's method
    /// reaches (non-finite forces or matrices, unbalanced gravity, too much sag, no
    /// convergence); `why` names the DOFs and the springs to check.
    #[error("{why}")]
    Statics { why: String },
    /// The linearised system has no modes: non-finite or singular matrices, or an
    /// eigenvalue iteration that does not converge.
    #[error("{why}")]
    Modes { why: String },
    /// The model cannot drive: the root is not free along x, or a wheel cannot spin.
    #[error("{why}")]
    CannotDrive { why: String },
    /// A number of the model (built or changed in code) is not finite: `what` is its key and value.
    #[error("the model holds a non-finite number: {what}")]
    NonFinite { what: String },
}

impl Mechanism {
    /// Builds the tree, reads the tyre property files and derives the static preloads.
    pub fn new(model: &Model) -> Result<Mechanism, MechError> {
        check_finite_inputs(model)?;
        let mut tyre_models = Vec::new();
        for t in &model.tyres {
            let (tm, _warnings) = TyreModel::from_tir_file_with(&t.property_file, &t.tir_overrides)
                .map_err(|source| MechError::Tyre {
                    tyre: t.name.clone(),
                    source: Box::new(source),
                })?;
            tyre_models.push(tm);
        }
        let mut m = Self::build(model, tyre_models);
        m.derive_preloads()?;
        m.check_matrices()?;
        Ok(m)
    }

    /// The mass, stiffness and damping matrices at the equilibrium are finite and M is
    /// positive definite, so the linearisation and the modes get matrices they can handle.
    fn check_matrices(&self) -> Result<(), MechError> {
        let zero = vec![0.0; self.ndofs()];
        let m = self.mass_matrix(&zero);
        self.finite_matrix(&m, "mass matrix")?;
        if m.clone().cholesky().is_none() {
            return Err(MechError::Statics { why: "the mass matrix is not positive definite: a DOF moves no mass (check massless bodies and their children)".into(), });
        }
        self.finite_matrix(&self.tangent_stiffness(), "tangent stiffness")?;
        self.finite_matrix(&self.damping_matrix(), "damping matrix")?;
        Ok(())
    }

    /// Names the first DOF whose row or column of `a` holds a NaN or infinity.
    fn finite_matrix(&self, a: &DMatrix<f64>, what: &str) -> Result<(), MechError> {
        for j in 0..a.ncols() {
            for i in 0..a.nrows() {
                if !a[(i, j)].is_finite() {
                    return Err(MechError::Statics { why: format!(
                        "statics: the {what} became non-finite ({} at DOFs `{}` / `{}`): check the values of the elements acting there",
                        a[(i, j)],
                        self.dof_key(i),
                        self.dof_key(j)
                    ) });
                }
            }
        }
        Ok(())
    }

    /// Generalised velocity of the car rolling forward (−x) at `speed` [m/s] in its
    /// design position: every body translating with the root, every wheel spinning at
    /// speed / effective rolling radius (at its static load and that speed) about its
    /// bearing — the state of steady rolling, bar the small slips the drive builds up.
    pub fn rolling_velocity(&self, speed: f64) -> Result<Vec<f64>, MechError> {
        let mut qd = vec![0.0; self.dofs.len()];
        let x = self.links[self.body_link[self.model.root()]]
            .dofs
            .iter()
            .copied()
            .find(|&d| {
                self.free_root
                    && self.dofs[d].kind == carvib_model::DofKind::Translation
                    && self.dofs[d].axis.dot(&Vector3::x()) > 0.999
            })
            .ok_or_else(|| MechError::CannotDrive {
                why: format!(
                    "the root body `{}` is not free to move along x: the car cannot drive",
                    self.model.bodies[self.model.root()].name
                ),
            })?;
        qd[x] = -speed;
        for t in &self.tyres {
            let spin = self.links[self.body_link[t.wheel]]
                .dofs
                .iter()
                .copied()
                .find(|&d| {
                    self.dofs[d].kind == carvib_model::DofKind::Rotation
                        && self.dofs[d].axis.dot(&elements::DESIGN_SPIN_AXIS).abs() > 0.999
                })
                .ok_or_else(|| {
                    MechError::CannotDrive { why: format!(
                        "tyre `{}`: its wheel `{}` has no rotation DOF about the spin axis (a bearing): it cannot roll",
                        t.name, self.model.bodies[t.wheel].name
                    ) }
                })?;
            let rho = t.model.static_deflection(t.static_load.0);
            let re = t
                .model
                .effective_rolling_radius(rho, speed / t.model.unloaded_radius());
            // Forward rolling spins positively about the ISO y axis (DESIGN_SPIN_AXIS).
            qd[spin] = speed / re / self.dofs[spin].axis.dot(&elements::DESIGN_SPIN_AXIS);
        }
        Ok(qd)
    }

    /// `joints.D.dofs[1]` (or `root.<body>.tx` for the free root) of generalised coordinate `d`.
    pub fn dof_key(&self, d: usize) -> String {
        let dof = &self.dofs[d];
        match dof.joint {
            Some(j) => {
                let k = self.dofs[..d]
                    .iter()
                    .filter(|x| x.joint == dof.joint)
                    .count();
                format!("joints.{}.dofs[{k}]", self.model.joints[j].name)
            }
            None => dof.name.clone(),
        }
    }

    /// The weights that load DOFs `dofs` most (generalised gravity force), as keys, and
    /// where to look: the load comes from where the CoGs sit relative to the supports.
    fn weight_hint(&self, dofs: &[usize]) -> String {
        let kin = self.kinematics(&vec![0.0; self.ndofs()]);
        let mut load: Vec<(f64, usize)> = self
            .model
            .bodies
            .iter()
            .enumerate()
            .filter(|(_, b)| b.mass > 0.0)
            .map(|(bi, b)| {
                let (jv, _) = self.jacobians(&kin, self.body_link[bi], &b.cog);
                let f = b.mass * self.model.gravity;
                let q: f64 = dofs.iter().map(|&d| (jv.column(d).dot(&f)).abs()).sum();
                (q, bi)
            })
            .collect();
        load.sort_by(|a, b| b.0.total_cmp(&a.0));
        let top = load.first().map(|l| l.0).unwrap_or(0.0);
        let names: Vec<String> = load
            .iter()
            .take(2)
            .filter(|l| l.0 > 1e-3 * top && l.0 > 0.0)
            .map(|l| {
                let n = &self.model.bodies[l.1].name;
                format!("`{n}` (`bodies.{n}.mass` at `bodies.{n}.cog`)")
            })
            .collect();
        let mut out = String::new();
        if !names.is_empty() {
            out += &format!("; the largest weights on them: {}", names.join(", "));
        }
        out += "; check where `bodies.<name>.cog` puts the weights relative to the supports";
        if !self.tyres.is_empty() {
            out += " (the tyres, at their wheels' `cog`)";
        }
        out
    }

    /// Why DOF `d` cannot carry an unbalanced static load: its keys and what to change.
    fn unloaded_hint(&self, d: usize) -> String {
        let dof = &self.dofs[d];
        let key = self.dof_key(d);
        let Some(j) = dof.joint else {
            let what = match dof.kind {
                DofKind::Translation => "translation",
                DofKind::Rotation => "rotation",
            };
            let a = ["x", "y", "z"][d % 3];
            return format!(
                "`{key}` (the free root's {what} along {a}: nothing holds it against `gravity` = [{}, {}, {}])",
                self.model.gravity.x, self.model.gravity.y, self.model.gravity.z
            );
        };
        let joint = &self.model.joints[j];
        let stiff = if dof.stiffness > 0.0 {
            format!("`{key}.stiffness` = {:e}", dof.stiffness)
        } else {
            format!("no stiffness (`{key}.stiffness`)")
        };
        match dof.kind {
            DofKind::Translation => format!("`{key}`: {stiff}"),
            DofKind::Rotation => format!(
                "`{key}`: {stiff}, and the weight has a moment about its axis through `joints.{}.at` = [{}, {}, {}]",
                joint.name, joint.anchor.x, joint.anchor.y, joint.anchor.z
            ),
        }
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
        if let Ok(None) = self.preload_newton(false) {
            return Ok(());
        }
        // The linear carcass inversion fails where the tyres carry horizontal loads large
        // enough for the Magic Formula's curvature (a tilted gravity, a wheel off its
        // bearing axis): it stagnates, or leaves a net force along the free rolling
        // direction. Again with the exact inversion, whose error is the one reported. (Not
        // first: the shipped models converge with the linear one, and their results stay
        // bit-identical.)
        match self.preload_newton(true)? {
            None => Ok(()),
            Some((r, sag)) => Err(with_sag(self.not_converged_error(&r), &sag)),
        }
    }

    /// One Newton solution of the preloads from scratch; `Some(residual, first sag)` when
    /// it did not converge in [`MAX_NEWTON_ITERATIONS`].
    fn preload_newton(
        &mut self,
        exact_carcass: bool,
    ) -> Result<Option<(DVector<f64>, String)>, MechError> {
        let n = self.ndofs();
        for d in &mut self.dofs {
            d.rest = 0.0;
        }
        for s in &mut self.springs {
            s.rest = 0.0;
        }
        // First guess: the weight shared equally by the tyres.
        let weight = self.model.total_mass() * self.model.gravity.norm();
        let share = weight / self.tyres.len().max(1) as f64;
        if let Some(t) = self.tyres.first() {
            t.check_static_load(share, "on average")?;
        }
        for t in &mut self.tyres {
            t.set_static_load(share, 0.0, 0.0, exact_carcass)?;
        }
        let zero = vec![0.0; n];
        let scale = weight.max(1.0);
        // The largest sag of the first step: where a later failure comes from.
        let mut first_sag = String::new();
        // Newton on the preloads: shifting every element's unloaded state by the sag -Δ
        // changes the forces at q = 0 into those the old preloads gave at q = +Δ.
        for iter in 0..MAX_NEWTON_ITERATIONS {
            let r = self.generalized_forces(&zero, &zero, true);
            if let Some(d) = r.iter().position(|x| !x.is_finite()) {
                return Err(MechError::Statics { why: format!(
                    "statics: the generalised force on `{}` at the design position became non-finite ({}): check the values of the elements acting there",
                    self.dof_key(d),
                    r[d]
                ) });
            }
            if r.amax() < 1e-10 * scale {
                return Ok(None);
            }
            let k = self.tangent_stiffness();
            // A NaN makes the SVD below loop forever: stop here and say where.
            self.finite_matrix(&k, "tangent stiffness")?;
            // Pseudo-inverse: zero-stiffness directions (a car rolling on free wheel
            // bearings) carry no gravity load and are left alone.
            let svd = nalgebra::SVD::try_new(
                k.clone(),
                true,
                true,
                // nalgebra's `svd()` tolerance: the same decomposition, bounded.
                5.0 * f64::EPSILON,
                MAX_ITERATIONS_PER_DIM * n.max(1),
            )
            .ok_or_else(|| {
                MechError::Statics { why: format!(
                    "statics: the SVD of the {n} x {n} tangent stiffness did not converge in {} iterations",
                    MAX_ITERATIONS_PER_DIM * n.max(1)
                ) }
            })?;
            let tol = 1e-9 * svd.singular_values.max();
            let solve = |rhs: &DVector<f64>| {
                svd.solve(rhs, tol).map_err(|e| MechError::Statics {
                    why: format!("statics: {e}"),
                })
            };
            let mut delta = solve(&r)?;
            let mut unbalanced = &r - &k * &delta;
            // Iterative refinement where the check below would fail: nalgebra's SVD can
            // reproduce K only to ~1e-5 relative (seen: a BiW tangent stiffness of
            // condition 66), which alone left a spurious "unbalanced" residual of 2e-6 of
            // the weight. Components in the null space (free directions) are not changed by
            // the refinement, so the check still finds gravity acting along them. (Only
            // then: models that pass today keep their statics to the last bit.)
            for _ in 0..3 {
                if unbalanced.amax() <= 1e-6 * scale {
                    break;
                }
                delta += solve(&unbalanced)?;
                unbalanced = &r - &k * &delta;
            }
            if unbalanced.amax() > 1e-6 * scale {
                return Err(self.unbalanced_error(&unbalanced));
            }
            self.check_sag(&delta)?;
            if iter == 0 {
                first_sag = self.largest_sag(&delta);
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
                if !(fz > 0.0) {
                    let w = &self.model.bodies[t.wheel].name;
                    let e = MechError::TyreLoad { tyre: t.name.clone(), why: format!("tyre `{}` carries no load in the design position (lift-off, Fz = {fz:.4e} N): check the wheel position `bodies.{w}.cog` and how the mass is distributed", t.name) };
                    return Err(with_sag(e, &first_sag));
                }
                t.check_static_load(fz, "")
                    .and_then(|_| t.set_static_load(fz, fx, fy, exact_carcass))
                    .map_err(|e| with_sag(e, &first_sag))?;
            }
        }
        let r = self.generalized_forces(&zero, &zero, true);
        Ok((!(r.amax() <= 1e-6 * scale)).then_some((r, first_sag)))
    }

    /// The DOF with the largest sag relative to its limit, described with its keys.
    fn largest_sag(&self, delta: &DVector<f64>) -> String {
        let rel = |d: usize| {
            delta[d].abs()
                / match self.dofs[d].kind {
                    DofKind::Translation => MAX_SAG_M,
                    DofKind::Rotation => MAX_SAG_RAD,
                }
        };
        let Some(d) = (0..delta.len()).max_by(|a, b| rel(*a).total_cmp(&rel(*b))) else {
            return String::new();
        };
        let unit = match self.dofs[d].kind {
            DofKind::Translation => "m",
            DofKind::Rotation => "rad",
        };
        format!("{:.3e} {unit} along {}", delta[d], self.unloaded_hint(d))
    }

    /// The preload method moves the unloaded states by the gravity sag of the linearised
    /// structure: a sag beyond [`MAX_SAG_M`] / [`MAX_SAG_RAD`] means that a DOF carrying
    /// weight has (almost) no stiffness, and the design position is not an equilibrium
    /// the method can reach.
    fn check_sag(&self, delta: &DVector<f64>) -> Result<(), MechError> {
        let limit = |d: usize| match self.dofs[d].kind {
            DofKind::Translation => MAX_SAG_M,
            DofKind::Rotation => MAX_SAG_RAD,
        };
        let mut big: Vec<usize> = (0..delta.len())
            .filter(|&d| !(delta[d].abs() <= limit(d)))
            .collect();
        if big.is_empty() {
            return Ok(());
        }
        big.sort_by(|a, b| (delta[*b].abs() / limit(*b)).total_cmp(&(delta[*a].abs() / limit(*a))));
        big.truncate(3);
        let what: Vec<String> = big
            .iter()
            .map(|&d| {
                let unit = match self.dofs[d].kind {
                    DofKind::Translation => "m",
                    DofKind::Rotation => "rad",
                };
                format!("by {:.3e} {unit} along {}", delta[d], self.unloaded_hint(d))
            })
            .collect();
        Err(MechError::Statics { why: format!(
            "the design position is far from the static equilibrium (limits {MAX_SAG_M} m, {MAX_SAG_RAD} rad): gravity would sag the structure {}{}. A DOF that carries weight has too little stiffness",
            what.join("; "),
            self.weight_hint(&big)
        ) })
    }

    /// Names the DOFs with the largest residual after the Newton iterations, DOFs without
    /// stiffness first.
    fn not_converged_error(&self, r: &DVector<f64>) -> MechError {
        let top = r.amax();
        let mut idx: Vec<usize> = (0..r.len()).filter(|&d| r[d].abs() > 1e-2 * top).collect();
        idx.sort_by(|a, b| {
            let soft = |d: usize| self.dofs[d].stiffness > 1e-6;
            soft(*a)
                .cmp(&soft(*b))
                .then(r[*b].abs().total_cmp(&r[*a].abs()))
        });
        idx.truncate(3);
        let dofs: Vec<String> = idx
            .iter()
            .map(|&d| format!("{:.3e} on {}", r[d], self.unloaded_hint(d)))
            .collect();
        MechError::Statics { why: format!(
            "static equilibrium not reached in {MAX_NEWTON_ITERATIONS} Newton iterations: residual generalised force {}{}",
            dofs.join("; "),
            self.weight_hint(&idx)
        ) }
    }

    /// The statics' error when gravity loads directions without stiffness: names the DOFs
    /// that carry the unbalanced load and the springs without stiffness.
    fn unbalanced_error(&self, unbalanced: &DVector<f64>) -> MechError {
        let top = unbalanced.amax();
        let mut idx: Vec<usize> = (0..unbalanced.len())
            .filter(|&d| unbalanced[d].abs() > 1e-3 * top)
            .collect();
        idx.sort_by(|a, b| unbalanced[*b].abs().total_cmp(&unbalanced[*a].abs()));
        idx.truncate(3);
        let dofs: Vec<String> = idx.iter().map(|&d| self.unloaded_hint(d)).collect();
        let soft: Vec<String> = self
            .springs
            .iter()
            .filter(|s| !(s.stiffness > 1e-6))
            .map(|s| format!("`springs.{}.stiffness` = {:e}", s.name, s.stiffness))
            .collect();
        // The other DOFs without stiffness: one of them may be what was meant to carry it.
        let free: Vec<String> = (0..self.ndofs())
            .filter(|d| !idx.contains(d) && self.dofs[*d].joint.is_some())
            .filter(|&d| !(self.dofs[d].stiffness > 1e-6))
            .map(|d| {
                format!(
                    "`{}.stiffness` = {:e}",
                    self.dof_key(d),
                    self.dofs[d].stiffness
                )
            })
            .collect();
        let mut msg = format!(
            "the model cannot stand in static equilibrium: gravity acts along a direction without stiffness (unbalanced generalised force {top:.3e}) on {}",
            dofs.join("; ")
        );
        if !soft.is_empty() {
            msg += &format!("; springs without stiffness: {}", soft.join(", "));
        }
        if !free.is_empty() {
            msg += &format!("; the other DOFs without stiffness: {}", free.join(", "));
        }
        msg += &self.weight_hint(&idx);
        msg += ". Every DOF that carries weight needs a spring";
        MechError::Statics { why: msg }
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

/// Appends where the statics' first step went to an error of a later step.
fn with_sag(e: MechError, sag: &str) -> MechError {
    match e {
        _ if sag.is_empty() => e,
        MechError::Statics { why } => MechError::Statics {
            why: format!("{why} (the first Newton step sagged the structure by {sag})"),
        },
        MechError::TyreLoad { tyre, why } => MechError::TyreLoad {
            tyre,
            why: format!("{why} (the first Newton step sagged the structure by {sag})"),
        },
        e => e,
    }
}

/// Every number the mechanics use is finite (a model from `carvib_model` is validated; one
/// built or changed in code may not be): names the first that is not.
fn check_finite_inputs(model: &Model) -> Result<(), MechError> {
    let mut bad: Option<String> = None;
    let mut check = |key: String, v: &[f64]| {
        if bad.is_none() && v.iter().any(|x| !x.is_finite()) {
            bad = Some(format!("`{key}` = {v:?}"));
        }
    };
    check("gravity".into(), model.gravity.as_slice());
    for b in &model.bodies {
        let k = format!("bodies.{}", b.name);
        check(format!("{k}.mass"), &[b.mass]);
        check(format!("{k}.inertia"), b.inertia.as_slice());
        check(format!("{k}.cog"), b.cog.as_slice());
    }
    for j in &model.joints {
        let k = format!("joints.{}", j.name);
        check(format!("{k}.at"), j.anchor.as_slice());
        for (i, d) in j.dofs.iter().enumerate() {
            check(format!("{k}.dofs[{i}].stiffness"), &[d.stiffness]);
            check(format!("{k}.dofs[{i}].damping"), &[d.damping]);
            check(format!("{k}.dofs[{i}] axis"), d.axis.as_slice());
            if let Some(f) = &d.friction {
                let v = [f.static_level, f.kinetic_level, f.stick_velocity];
                check(format!("{k}.dofs[{i}].friction"), &v);
            }
        }
    }
    for sp in &model.springs {
        let k = format!("springs.{}", sp.name);
        check(format!("{k}.stiffness"), &[sp.stiffness]);
        check(format!("{k}.damping"), &[sp.damping]);
        for t in &sp.terms {
            check(format!("{k} point"), t.point.as_slice());
            check(format!("{k}.axis"), t.axis.as_slice());
            check(format!("{k} coefficient"), &[t.coefficient]);
        }
    }
    match bad {
        None => Ok(()),
        Some(what) => Err(MechError::NonFinite { what }),
    }
}

/// Rotation vector of a rotation (log map).
pub fn rotation_vector(r: &UnitQuaternion<f64>) -> Vector3<f64> {
    r.scaled_axis()
}

#[cfg(test)]
mod tests {
    //! The statics and the modes end with an error, never a hang: non-finite values are
    //! caught before nalgebra's SVD / Schur iterations (which loop forever on a NaN), the
    //! iterations are bounded, and the messages name the keys to change.
    use super::*;
    use std::time::Duration;

    fn scene(name: &str) -> Model {
        let p = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../../scenes")
            .join(name);
        carvib_model::load_model(&p).unwrap()
    }

    /// Runs `f` on a thread and fails the test if it takes longer than 60 s (a hang).
    fn within<T: Send + 'static>(what: &str, f: impl FnOnce() -> T + Send + 'static) -> T {
        let (tx, rx) = std::sync::mpsc::channel();
        std::thread::spawn(move || {
            let _ = tx.send(f());
        });
        rx.recv_timeout(Duration::from_secs(60))
            .unwrap_or_else(|_| panic!("{what}: no answer within 60 s (hang)"))
    }

    fn assemble_err(what: &str, m: Model) -> String {
        within(what, move || Mechanism::new(&m).map(|_| ()))
            .expect_err(what)
            .to_string()
    }

    #[test]
    fn non_finite_gravity_or_stiffness_is_an_error_not_a_hang() {
        for file in ["biw.toml", "vehicle.toml"] {
            let mut m = scene(file);
            m.gravity.z = f64::NAN;
            let e = assemble_err(file, m);
            assert!(e.contains("non-finite"), "{file}: {e}");
            let mut m = scene(file);
            m.joints[0].dofs[0].stiffness = f64::NAN;
            let e = assemble_err(file, m);
            assert!(
                e.contains("non-finite") && e.contains("joints."),
                "{file}: {e}"
            );
            let mut m = scene(file);
            m.gravity.x = f64::INFINITY;
            let e = assemble_err(file, m);
            assert!(
                e.contains("non-finite") || e.contains("FZMAX"),
                "{file}: {e}"
            );
        }
    }

    #[test]
    fn a_non_finite_tangent_stiffness_stops_the_statics_before_the_svd() {
        // The inputs are checked first; a NaN arising inside (here: set after assembly)
        // must still stop the Newton before nalgebra's SVD, which would never return.
        let mut mech = Mechanism::new(&scene("vehicle.toml")).unwrap();
        let d = mech.dofs.iter().position(|d| d.stiffness > 0.0).unwrap();
        mech.dofs[d].stiffness = f64::NAN;
        let e = within("statics", move || mech.derive_preloads())
            .expect_err("NaN stiffness")
            .to_string();
        assert!(e.contains("non-finite") && e.contains("joints."), "{e}");
    }

    #[test]
    fn a_weight_without_stiffness_names_the_dof_and_its_keys() {
        // BiW: the air springs' z spring carries the whole weight.
        let mut m = scene("biw.toml");
        m.joints[0].dofs[0].stiffness = 0.0;
        let e = assemble_err("biw z", m);
        assert!(
            e.contains("`joints.air_springs.dofs[0]`")
                && e.contains("joints.air_springs.dofs[0].stiffness"),
            "{e}"
        );
        // BiW: without the bending stiffness of joint A the front body's weight has a
        // moment about A's y axis that nothing holds (gravity's geometric stiffness aside).
        let mut m = scene("biw.toml");
        let a = m.joints.iter().position(|j| j.name == "A").unwrap();
        m.joints[a].dofs[1].stiffness = 0.0;
        let e = assemble_err("biw A", m);
        assert!(
            e.contains("joints.A.dofs[1].stiffness") && e.contains("joints.A.at"),
            "{e}"
        );
        // Vehicle: the front body's bending at D (was "tyre fr carries no load").
        let mut m = scene("vehicle.toml");
        let d = m.joints.iter().position(|j| j.name == "D").unwrap();
        m.joints[d].dofs[1].stiffness = 0.0;
        let e = assemble_err("vehicle D", m);
        assert!(e.contains("joints.D.dofs[1].stiffness"), "{e}");
        assert!(!e.contains("lift-off"), "{e}");
    }

    #[test]
    fn a_load_beyond_the_tyre_data_names_masses_and_gravity() {
        // Was "gravity acts along a direction without stiffness" / "lift-off".
        let mut m = scene("vehicle.toml");
        let e = m.body_index("engine").unwrap();
        m.bodies[e].mass = 9e4;
        let err = assemble_err("heavy engine", m);
        assert!(
            err.contains("FZMAX") && err.contains("mass") && err.contains("gravity"),
            "{err}"
        );
    }

    #[test]
    fn horizontal_tyre_loads_converge_with_the_exact_carcass_inversion() {
        // A lateral gravity component: the tyres carry ~390 N each sideways, where the
        // linear carcass inversion stagnated at a residual of 2.8 N.
        let mut m = scene("vehicle.toml");
        m.gravity.y = -1.0;
        let mech = within("tilted", move || Mechanism::new(&m)).unwrap();
        let weight = mech.model.total_mass() * mech.model.gravity.norm();
        assert!(mech.static_residual().amax() < 1e-9 * weight);
        let fy: f64 = mech.tyres.iter().map(|t| t.static_load.2).sum();
        assert!(
            (fy.abs() - mech.model.total_mass()).abs() < 1e-3 * mech.model.total_mass(),
            "lateral tyre loads {fy} N"
        );
    }

    #[test]
    fn modes_of_non_finite_matrices_are_an_error_not_a_hang() {
        let mech = Mechanism::new(&scene("biw.toml")).unwrap();
        let mut lin = mech.linearize(crate::linear::FrictionMode::Stuck);
        lin.k[(0, 0)] = f64::NAN;
        let e = within("modes", move || mech.try_modes(&lin).map(|m| m.len()))
            .expect_err("NaN stiffness");
        assert!(e.to_string().contains("not finite"), "{e}");
    }
}
