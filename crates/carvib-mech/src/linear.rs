//! Linearisation about the static equilibrium, modal analysis and forced response.
//!
//! M is assembled from the Jacobians; K = -∂Q/∂q and C = -∂Q/∂q̇ are central differences
//! of the nonlinear generalised forces, so gravity and preload (geometric) stiffness and
//! the tyre law are linearised exactly as the simulator evaluates them. Dry-friction DOFs
//! are either stuck (removed: the DOF is locked) or sliding (kept, friction ignored).

use crate::{MechError, Mechanism};
use carvib_model::Vector3;
use nalgebra::{Complex, DMatrix, DVector};
use serde::Serialize;

type C64 = Complex<f64>;

/// Friction state of the linearisation (defined with the scenario settings).
pub use carvib_model::FrictionMode;

/// M q̈ + C q̇ + K q = B u on the kept DOFs.
#[derive(Debug, Clone)]
pub struct Linearization {
    pub m: DMatrix<f64>,
    pub c: DMatrix<f64>,
    pub k: DMatrix<f64>,
    /// Indices (into `Mechanism::dofs`) of the kept DOFs.
    pub kept: Vec<usize>,
    pub friction: FrictionMode,
}

/// One mode.
#[derive(Debug, Clone, Serialize)]
pub struct Mode {
    /// Undamped natural frequency |λ|/2π [Hz].
    pub frequency_hz: f64,
    /// Damped frequency Im(λ)/2π [Hz].
    pub damped_frequency_hz: f64,
    /// −Re(λ)/|λ|.
    pub damping_ratio: f64,
    /// A real eigenvalue (overdamped, non-oscillating).
    pub overdamped: bool,
    /// A name from the dominant kinetic energy (e.g. "engine bounce").
    pub label: String,
    /// Displacement at each sensor along its axis, normalised to max |.| = 1.
    pub sensors: Vec<SensorShape>,
    /// Share of kinetic energy per body (sums to 1), largest first.
    pub energy: Vec<EnergyShare>,
    /// Share of strain energy per elastic element (joint DOF springs, loop springs; the
    /// rest — tyres, gravity and preload stiffness — as "tyres and geometric"), largest
    /// first: names a mode by what deforms, e.g. "D rot x" = torsion at joint D. A share
    /// can exceed 1 where gravity's geometric stiffness is negative.
    pub strain_energy: Vec<StrainShare>,
    /// Shape in the kept generalised coordinates (real parts, same normalisation).
    #[serde(skip)]
    pub dof_shape: Vec<C64>,
    #[serde(skip)]
    pub eigenvalue: C64,
}

#[derive(Debug, Clone, Serialize)]
pub struct SensorShape {
    pub name: String,
    pub re: f64,
    pub im: f64,
}

#[derive(Debug, Clone, Serialize)]
pub struct StrainShare {
    pub element: String,
    pub share: f64,
}

#[derive(Debug, Clone, Serialize)]
pub struct EnergyShare {
    pub body: String,
    pub share: f64,
}

impl Mechanism {
    /// Linearises about the design position.
    pub fn linearize(&self, friction: FrictionMode) -> Linearization {
        let n = self.ndofs();
        let zero = vec![0.0; n];
        let m = self.mass_matrix(&zero);
        let k = self.tangent_stiffness();
        let c = self.damping_matrix();
        let kept: Vec<usize> = (0..n)
            .filter(|&d| friction == FrictionMode::Sliding || self.dofs[d].friction.is_none())
            .collect();
        let pick = |a: &DMatrix<f64>| {
            DMatrix::from_fn(kept.len(), kept.len(), |i, j| a[(kept[i], kept[j])])
        };
        Linearization {
            m: pick(&m),
            c: pick(&c),
            k: pick(&k),
            kept,
            friction,
        }
    }

    /// Row (1 x kept) mapping kept DOF displacements to the displacement of a body point
    /// along an axis (in the design position).
    pub fn point_row(
        &self,
        lin: &Linearization,
        body: usize,
        point: &Vector3<f64>,
        axis: &Vector3<f64>,
    ) -> DVector<f64> {
        let kin = self.kinematics(&vec![0.0; self.ndofs()]);
        let (jv, _) = self.jacobians(&kin, self.body_link[body], point);
        let row = jv.transpose() * axis;
        DVector::from_iterator(lin.kept.len(), lin.kept.iter().map(|&d| row[d]))
    }

    /// Modes sorted by frequency, rigid-body modes included.
    ///
    /// Panics where [`Self::try_modes`] fails, which a mechanism from [`Mechanism::new`]
    /// (finite matrices, positive definite mass matrix) does not do in practice.
    pub fn modes(&self, lin: &Linearization) -> Vec<Mode> {
        self.try_modes(lin)
            .unwrap_or_else(|e| panic!("modal analysis: {e}"))
    }

    /// [`Self::modes`], with an error instead of a hang or a panic when the matrices are
    /// not finite, the mass matrix is singular, or the eigenvalue (Schur) iteration or an
    /// inverse iteration does not converge within its bound.
    pub fn try_modes(&self, lin: &Linearization) -> Result<Vec<Mode>, MechError> {
        let n = lin.kept.len();
        check_matrices(lin)?;
        let a = state_matrix(lin);
        let max_niter = crate::MAX_ITERATIONS_PER_DIM * a.nrows().max(1);
        let eig = nalgebra::linalg::Schur::try_new(a.clone(), f64::EPSILON, max_niter)
            .ok_or_else(|| {
                MechError::Modes { why: format!(
                    "modes: the eigenvalue (Schur) iteration of the {0} x {0} state matrix did not converge in {max_niter} iterations",
                    a.nrows()
                ) }
            })?
            .complex_eigenvalues();
        if eig.iter().any(|l| !(l.re.is_finite() && l.im.is_finite())) {
            return Err(MechError::Modes {
                why: "modes: non-finite eigenvalues".into(),
            });
        }
        let ac: DMatrix<C64> = a.map(|x| C64::new(x, 0.0));
        let sensors: Vec<(String, DVector<f64>)> = self
            .model
            .sensors
            .iter()
            .map(|s| {
                (
                    s.name.clone(),
                    self.point_row(lin, s.body, &s.point, &s.axis),
                )
            })
            .collect();
        // Per-body mass matrices in the kept coordinates, for energy shares.
        let body_m: Vec<DMatrix<f64>> = (0..self.model.bodies.len())
            .map(|b| self.body_mass_matrix(lin, b))
            .collect();
        let elements = self.elastic_elements(lin);
        let mut modes = Vec::new();
        let scale = eig.iter().map(|l| l.norm()).fold(0.0, f64::max).max(1.0);
        for lam in eig.iter() {
            if lam.im < -1e-9 * scale {
                continue; // one of each conjugate pair
            }
            let overdamped = lam.im.abs() <= 1e-9 * scale;
            let x = try_inverse_iteration(&ac, *lam).ok_or_else(|| {
                MechError::Modes { why: format!(
                    "modes: the inverse iteration for the eigenvalue {lam} found no finite eigenvector in {INVERSE_ITERATIONS} iterations"
                ) }
            })?;
            let mut phi: Vec<C64> = (0..n).map(|i| x[i]).collect();
            // Normalise: largest generalised displacement... by sensors when there are any.
            let sens_vals: Vec<C64> = sensors
                .iter()
                .map(|(_, r)| (0..n).map(|i| phi[i] * r[i]).sum())
                .collect();
            let energies: Vec<f64> = body_m
                .iter()
                .map(|mb| {
                    let mut e = 0.0;
                    for i in 0..n {
                        for j in 0..n {
                            e += (phi[i].conj() * mb[(i, j)] * phi[j]).re;
                        }
                    }
                    e.max(0.0)
                })
                .collect();
            let big = sens_vals
                .iter()
                .copied()
                .max_by(|a, b| {
                    a.norm()
                        .partial_cmp(&b.norm())
                        .unwrap_or(std::cmp::Ordering::Equal)
                })
                .filter(|v| v.norm() > 1e-300);
            let pivot = big.unwrap_or_else(|| {
                phi.iter()
                    .copied()
                    .max_by(|a, b| {
                        a.norm()
                            .partial_cmp(&b.norm())
                            .unwrap_or(std::cmp::Ordering::Equal)
                    })
                    .unwrap()
            });
            let unit = C64::new(1.0, 0.0) / pivot;
            for p in &mut phi {
                *p *= unit;
            }
            let total: f64 = energies.iter().sum::<f64>().max(1e-300);
            let mut energy: Vec<EnergyShare> = self
                .model
                .bodies
                .iter()
                .zip(&energies)
                .filter(|(b, _)| !b.massless)
                .map(|(b, e)| EnergyShare {
                    body: b.name.clone(),
                    share: e / total,
                })
                .collect();
            energy.sort_by(|a, b| {
                b.share
                    .partial_cmp(&a.share)
                    .unwrap_or(std::cmp::Ordering::Equal)
            });
            let label = self.mode_label(&phi, lin, &energy);
            let strain_energy = strain_shares(lin, &elements, &phi);
            let w = lam.norm();
            modes.push(Mode {
                frequency_hz: w / (2.0 * std::f64::consts::PI),
                damped_frequency_hz: lam.im.abs() / (2.0 * std::f64::consts::PI),
                // A zero eigenvalue is a rigid-body mode without stiffness (rolling on free bearings).
                damping_ratio: if w > 1e-6 { -lam.re / w } else { 0.0 },
                overdamped,
                label,
                sensors: sensors
                    .iter()
                    .zip(&sens_vals)
                    .map(|((name, _), v)| {
                        let v = v * unit;
                        SensorShape {
                            name: name.clone(),
                            re: v.re,
                            im: v.im,
                        }
                    })
                    .collect(),
                energy,
                strain_energy,
                dof_shape: phi,
                eigenvalue: *lam,
            });
        }
        modes.sort_by(|a, b| {
            a.frequency_hz
                .partial_cmp(&b.frequency_hz)
                .unwrap_or(std::cmp::Ordering::Equal)
        });
        Ok(modes)
    }

    /// Elastic elements as (name, stiffness, row G with coordinate = G·q) on the kept DOFs.
    fn elastic_elements(&self, lin: &Linearization) -> Vec<(String, f64, DVector<f64>)> {
        let axis_name = |a: &Vector3<f64>| {
            for (i, n) in ["x", "y", "z"].iter().enumerate() {
                if a[i].abs() > 1.0 - 1e-9 {
                    return n.to_string();
                }
            }
            format!("[{:.2}, {:.2}, {:.2}]", a.x, a.y, a.z)
        };
        let mut out = Vec::new();
        for (c, &d) in lin.kept.iter().enumerate() {
            let dof = &self.dofs[d];
            if dof.stiffness > 0.0 {
                let j = dof
                    .joint
                    .map(|j| self.model.joints[j].name.as_str())
                    .unwrap_or("root");
                let kind = match dof.kind {
                    carvib_model::DofKind::Rotation => "rot",
                    carvib_model::DofKind::Translation => "trans",
                };
                let mut g = DVector::zeros(lin.kept.len());
                g[c] = 1.0;
                out.push((
                    format!("{j} {kind} {}", axis_name(&dof.axis)),
                    dof.stiffness,
                    g,
                ));
            }
        }
        let n = self.ndofs();
        let h = 1e-7;
        for s in self.springs.iter().filter(|s| s.stiffness > 0.0) {
            let g = DVector::from_iterator(
                lin.kept.len(),
                lin.kept.iter().map(|&d| {
                    let mut q = vec![0.0; n];
                    q[d] = h;
                    let p = s.coordinate(&self.model, &self.kinematics(&q), &self.body_link);
                    q[d] = -h;
                    let m = s.coordinate(&self.model, &self.kinematics(&q), &self.body_link);
                    (p - m) / (2.0 * h)
                }),
            );
            out.push((s.name.clone(), s.stiffness, g));
        }
        out
    }

    /// Mass matrix of one body in the kept coordinates.
    fn body_mass_matrix(&self, lin: &Linearization, b: usize) -> DMatrix<f64> {
        let body = &self.model.bodies[b];
        let n = lin.kept.len();
        if body.mass == 0.0 {
            return DMatrix::zeros(n, n);
        }
        let kin = self.kinematics(&vec![0.0; self.ndofs()]);
        let (jv, jw) = self.jacobians(&kin, self.body_link[b], &body.cog);
        let pick = |j: &nalgebra::Matrix3xX<f64>| {
            nalgebra::Matrix3xX::from_fn(n, |r, c| j[(r, lin.kept[c])])
        };
        let (jv, jw) = (pick(&jv), pick(&jw));
        body.mass * jv.transpose() * &jv
            + jw.transpose() * nalgebra::Matrix3::from_diagonal(&body.inertia) * &jw
    }

    /// "engine bounce", "front_body roll", ...: the body with the most kinetic energy and
    /// its dominant motion.
    fn mode_label(&self, phi: &[C64], lin: &Linearization, energy: &[EnergyShare]) -> String {
        let Some(top) = energy.first() else {
            return String::new();
        };
        let b = self.model.body_index(&top.body).unwrap();
        let body = &self.model.bodies[b];
        let kin = self.kinematics(&vec![0.0; self.ndofs()]);
        let (jv, jw) = self.jacobians(&kin, self.body_link[b], &body.cog);
        let mut v = [C64::new(0.0, 0.0); 6];
        for (c, &d) in lin.kept.iter().enumerate() {
            for r in 0..3 {
                v[r] += jv[(r, d)] * phi[c];
                v[r + 3] += jw[(r, d)] * phi[c];
            }
        }
        let e: Vec<f64> = (0..6)
            .map(|i| {
                if i < 3 {
                    body.mass * v[i].norm_sqr()
                } else {
                    body.inertia[i - 3] * v[i].norm_sqr()
                }
            })
            .collect();
        let names = ["fore-aft", "lateral", "bounce", "roll", "pitch", "yaw"];
        let (imax, _) = e
            .iter()
            .enumerate()
            .max_by(|a, b| a.1.partial_cmp(b.1).unwrap_or(std::cmp::Ordering::Equal))
            .unwrap();
        format!("{} {}", top.body, names[imax])
    }
}

/// First-order form x = [q; q̇], ẋ = A x, of a linearisation.
pub fn state_matrix(lin: &Linearization) -> DMatrix<f64> {
    let n = lin.kept.len();
    let minv = lin.m.clone().try_inverse().expect("regular mass matrix");
    let mut a = DMatrix::<f64>::zeros(2 * n, 2 * n);
    a.view_mut((0, n), (n, n))
        .copy_from(&DMatrix::identity(n, n));
    a.view_mut((n, 0), (n, n)).copy_from(&(-&minv * &lin.k));
    a.view_mut((n, n), (n, n)).copy_from(&(-&minv * &lin.c));
    a
}

/// Iterations of [`inverse_iteration`] (from a shift this close, 1–2 suffice).
pub const INVERSE_ITERATIONS: usize = 4;

/// [`inverse_iteration`], or `None` when no iteration gave a finite vector (singular or
/// non-finite shifted matrix).
pub fn try_inverse_iteration(a: &DMatrix<C64>, lam: C64) -> Option<DVector<C64>> {
    let (x, solved) = inverse_iteration_counted(a, lam);
    (solved > 0 && x.iter().all(|v| v.re.is_finite() && v.im.is_finite())).then_some(x)
}

/// Eigenvector of `a` for eigenvalue `lam` by inverse iteration.
pub fn inverse_iteration(a: &DMatrix<C64>, lam: C64) -> DVector<C64> {
    inverse_iteration_counted(a, lam).0
}

/// The vector after [`INVERSE_ITERATIONS`] iterations and how many of them succeeded.
fn inverse_iteration_counted(a: &DMatrix<C64>, lam: C64) -> (DVector<C64>, usize) {
    let n = a.nrows();
    let shift = lam + C64::new(1e-9 * (1.0 + lam.norm()), 1e-9 * (1.0 + lam.norm()));
    let mut m = a.clone();
    for i in 0..n {
        m[(i, i)] -= shift;
    }
    let lu = m.lu();
    let mut x = DVector::from_fn(n, |i, _| {
        C64::new(1.0 + 0.1 * (i as f64).sin(), 0.05 * (i as f64).cos())
    });
    let mut solved = 0;
    for _ in 0..INVERSE_ITERATIONS {
        if let Some(y) = lu.solve(&x) {
            let nrm = y.norm();
            if nrm > 0.0 && nrm.is_finite() {
                x = y / C64::new(nrm, 0.0);
                solved += 1;
            }
        }
    }
    (x, solved)
}

/// Strain-energy shares of a mode shape (real part of the complex shape's energy).
fn strain_shares(
    lin: &Linearization,
    elements: &[(String, f64, DVector<f64>)],
    phi: &[C64],
) -> Vec<StrainShare> {
    let n = phi.len();
    let mut total = 0.0;
    for i in 0..n {
        for j in 0..n {
            total += (phi[i].conj() * lin.k[(i, j)] * phi[j]).re;
        }
    }
    if !(total > 0.0) {
        return Vec::new();
    }
    let mut shares: Vec<StrainShare> = elements
        .iter()
        .map(|(name, k, g)| {
            let s: C64 = (0..n).map(|i| phi[i] * g[i]).sum();
            StrainShare {
                element: name.clone(),
                share: k * s.norm_sqr() / total,
            }
        })
        .collect();
    let rest = 1.0 - shares.iter().map(|s| s.share).sum::<f64>();
    shares.push(StrainShare {
        element: "tyres and geometric".into(),
        share: rest,
    });
    shares.retain(|s| s.share > 1e-4);
    shares.sort_by(|a, b| {
        b.share
            .partial_cmp(&a.share)
            .unwrap_or(std::cmp::Ordering::Equal)
    });
    shares
}

/// The linearised matrices are finite and the mass matrix is positive definite (else no
/// modes can be computed).
fn check_matrices(lin: &Linearization) -> Result<(), MechError> {
    for (what, m) in [("mass", &lin.m), ("stiffness", &lin.k), ("damping", &lin.c)] {
        if m.iter().any(|x| !x.is_finite()) {
            return Err(MechError::Modes {
                why: format!("modes: the linearised {what} matrix is not finite"),
            });
        }
    }
    if lin.m.clone().cholesky().is_none() {
        return Err(MechError::Modes {
            why: "modes: the mass matrix is not positive definite".into(),
        });
    }
    Ok(())
}
