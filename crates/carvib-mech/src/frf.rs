//! Linear forced response (FRFs) about the design position (issue 7).
//!
//! With the linearisation `M q̈ + C q̇ + K q = B(ω) u` on the kept DOFs, the response of a
//! sensor (displacement row `c`) to a harmonic input `u = û e^{jωt}` is
//!
//! ```text
//! X(jω) = (−ω² M + jω C + K)⁻¹ B(ω),     y = c·X
//! ```
//!
//! * **Force input** (shaker): `B = J_pointᵀ·axis` (constant); the FRF written is the
//!   accelerance `−ω² c·X` [m/s²/N].
//! * **Road input** (hydropuls): the road under each excited tyre moves by `sign·z_r`;
//!   `B(ω) = B_k + jω B_c` with `B_k = Σ sign·∂Q/∂h`, `B_c = Σ sign·∂Q/∂ḣ` (central
//!   differences of the nonlinear generalised forces). The FRF written is sensor
//!   acceleration over post acceleration, `(−ω² c·X)/(−ω²) = c·X` [1].
//!
//! Evaluation: the first-order form `ẋ = A x + b(ω)`, `A = [0 I; −M⁻¹K −M⁻¹C]`, is reduced
//! once to Hessenberg form `A = Q H Qᵀ`; per frequency one O(N²) Hessenberg solve of
//! `(jωI − H) z = Qᵀ b(ω)` gives every output `y = (c Q_top)·z`. Exact (no modal
//! truncation, no eigenvectors needed, robust to repeated/defective eigenvalues).
//!
//! [`modal_contributions`] splits the same FRF into the terms of the modes of
//! [`Mechanism::modes`]: `c v_r (w_rᵀ b)/(jω − λ_r)` plus the conjugate term, with right
//! and left state-space eigenvectors `v_r`, `w_r` normalised to `w_rᵀ v_r = 1`. Their sum
//! is the FRF when the eigenvalues are distinct.

use crate::linear::Linearization;
use crate::Mechanism;
use carvib_model::Vector3;
use carvib_signal::{FrfChannel, FrfSet};
use nalgebra::{Complex, DMatrix, DVector};

type C64 = Complex<f64>;

/// What drives the linear model.
#[derive(Debug, Clone)]
pub enum FrfInput {
    /// Unit force at a body point along a (world, design-position) axis.
    Force {
        body: usize,
        point: Vector3<f64>,
        axis: Vector3<f64>,
    },
    /// Unit road displacement under the listed tyres, each with a sign (+1 left, −1 right).
    Road { tyres: Vec<(usize, f64)> },
}

impl FrfInput {
    /// Unit of the FRF written for this input.
    pub fn unit(&self) -> &'static str {
        match self {
            FrfInput::Force { .. } => "m/s^2/N",
            FrfInput::Road { .. } => "1",
        }
    }
    fn name(&self) -> &'static str {
        match self {
            FrfInput::Force { .. } => "shaker_force",
            FrfInput::Road { .. } => "post_acceleration",
        }
    }
    fn input_unit(&self) -> &'static str {
        match self {
            FrfInput::Force { .. } => "N",
            FrfInput::Road { .. } => "m/s^2",
        }
    }
}

/// Generalised input `B(ω) = bk + jω·bc` on the kept DOFs.
#[derive(Debug, Clone)]
pub struct InputVector {
    pub bk: DVector<f64>,
    pub bc: DVector<f64>,
}

/// A linear output: a name and a displacement row on the kept DOFs.
#[derive(Debug, Clone)]
pub struct OutputRow {
    pub name: String,
    pub row: DVector<f64>,
}

impl Mechanism {
    /// [`Mechanism::generalized_forces`] (gravity included) with the road under tyre `i`
    /// displaced by `road[i].0` [m] and moving at `road[i].1` [m/s] relative to the design
    /// road height. `road` may be shorter than the tyre list (missing = (0, 0)).
    pub fn generalized_forces_with_road(
        &self,
        q: &[f64],
        qd: &[f64],
        road: &[(f64, f64)],
    ) -> DVector<f64> {
        self.generalized_forces_on_road(q, qd, true, road)
    }

    /// Road input on the kept DOFs: `(∂Q/∂h, ∂Q/∂ḣ)` for the road under `tyres` moving by
    /// `sign·z_r` (central differences, steps 1e-7 m and 1e-6 m/s as K and C).
    pub fn road_input(&self, lin: &Linearization, tyres: &[(usize, f64)]) -> InputVector {
        let n = self.ndofs();
        let z = vec![0.0; n];
        let nt = self.tyres.len();
        let diff = |h: f64, rate: bool| {
            let road = |s: f64| -> Vec<(f64, f64)> {
                let mut r = vec![(0.0, 0.0); nt];
                for &(t, sign) in tyres {
                    if rate {
                        r[t].1 += s * sign * h;
                    } else {
                        r[t].0 += s * sign * h;
                    }
                }
                r
            };
            let d = (self.generalized_forces_with_road(&z, &z, &road(1.0))
                - self.generalized_forces_with_road(&z, &z, &road(-1.0)))
                / (2.0 * h);
            DVector::from_iterator(lin.kept.len(), lin.kept.iter().map(|&k| d[k]))
        };
        InputVector {
            bk: diff(1e-7, false),
            bc: diff(1e-6, true),
        }
    }

    /// Generalised input of `input` on the kept DOFs.
    pub fn input_vector(&self, lin: &Linearization, input: &FrfInput) -> InputVector {
        match input {
            FrfInput::Force { body, point, axis } => {
                let bk = self.point_row(lin, *body, point, axis);
                let bc = DVector::zeros(bk.len());
                InputVector { bk, bc }
            }
            FrfInput::Road { tyres } => self.road_input(lin, tyres),
        }
    }

    /// Displacement rows of the model's sensors (along their axes).
    pub fn sensor_rows(&self, lin: &Linearization) -> Vec<OutputRow> {
        self.model
            .sensors
            .iter()
            .map(|s| OutputRow {
                name: s.name.clone(),
                row: self.point_row(lin, s.body, &s.point, &s.axis),
            })
            .collect()
    }
}

/// The first-order system reduced to Hessenberg form, ready for many frequencies.
#[derive(Debug, Clone)]
pub struct LinearResponse {
    /// Upper Hessenberg H (N = 2n), row-major.
    h: Vec<C64>,
    nn: usize,
    /// Qᵀ·[0; M⁻¹ bk], Qᵀ·[0; M⁻¹ bc].
    rk: Vec<f64>,
    rc: Vec<f64>,
    /// Per output: (c, 0)·Q.
    g: Vec<Vec<f64>>,
    pub names: Vec<String>,
}

pub use crate::linear::state_matrix;

fn state_input(lin: &Linearization, b: &DVector<f64>) -> DVector<f64> {
    let n = lin.kept.len();
    let minv_b = lin.m.clone().lu().solve(b).expect("mass matrix is regular");
    let mut x = DVector::zeros(2 * n);
    x.rows_mut(n, n).copy_from(&minv_b);
    x
}

impl LinearResponse {
    pub fn new(lin: &Linearization, input: &InputVector, outputs: &[OutputRow]) -> LinearResponse {
        let n = lin.kept.len();
        let nn = 2 * n;
        let a = state_matrix(lin);
        let (q, h) = nalgebra::linalg::Hessenberg::new(a).unpack();
        let rk = (q.transpose() * state_input(lin, &input.bk))
            .as_slice()
            .to_vec();
        let rc = (q.transpose() * state_input(lin, &input.bc))
            .as_slice()
            .to_vec();
        let g = outputs
            .iter()
            .map(|o| {
                let mut c = DVector::zeros(nn);
                c.rows_mut(0, n).copy_from(&o.row);
                (q.transpose() * c).as_slice().to_vec()
            })
            .collect();
        let mut hv = vec![C64::new(0.0, 0.0); nn * nn];
        for i in 0..nn {
            for j in 0..nn {
                hv[i * nn + j] = C64::new(h[(i, j)], 0.0);
            }
        }
        LinearResponse {
            h: hv,
            nn,
            rk,
            rc,
            g,
            names: outputs.iter().map(|o| o.name.clone()).collect(),
        }
    }

    /// Complex displacement responses c·X per output at `omega` [rad/s] (per unit input).
    pub fn displacement(&self, omega: f64, work: &mut Vec<C64>, out: &mut [C64]) {
        let nn = self.nn;
        work.clear();
        work.extend(self.h.iter().map(|&x| -x));
        let jw = C64::new(0.0, omega);
        for i in 0..nn {
            work[i * nn + i] += jw;
        }
        let mut z: Vec<C64> = (0..nn)
            .map(|i| C64::new(self.rk[i], omega * self.rc[i]))
            .collect();
        let tiny = 1e-300;
        // Elimination of the single subdiagonal, with partial pivoting between rows k, k+1.
        for k in 0..nn - 1 {
            let (r0, r1) = (k * nn, (k + 1) * nn);
            if work[r1 + k].norm_sqr() > work[r0 + k].norm_sqr() {
                for j in k..nn {
                    work.swap(r0 + j, r1 + j);
                }
                z.swap(k, k + 1);
            }
            let p = work[r0 + k];
            let s = work[r1 + k];
            if s == C64::new(0.0, 0.0) {
                continue;
            }
            let l = if p.norm() > tiny {
                s / p
            } else {
                C64::new(0.0, 0.0)
            };
            for j in k..nn {
                let v = work[r0 + j];
                work[r1 + j] -= l * v;
            }
            let zk = z[k];
            z[k + 1] -= l * zk;
        }
        for i in (0..nn).rev() {
            let mut s = z[i];
            for j in i + 1..nn {
                s -= work[i * nn + j] * z[j];
            }
            let p = work[i * nn + i];
            // A singular pencil (rigid mode at ω = 0): regularise the pivot.
            let p = if p.norm() > 1e-14 {
                p
            } else {
                C64::new(1e-14, 0.0)
            };
            z[i] = s / p;
        }
        for (o, g) in out.iter_mut().zip(&self.g) {
            *o = g.iter().zip(&z).map(|(&gi, &zi)| zi * gi).sum();
        }
    }
}

/// Output factor turning the displacement response into the FRF written for `input`.
fn output_factor(input: &FrfInput, omega: f64) -> f64 {
    match input {
        FrfInput::Force { .. } => -omega * omega,
        FrfInput::Road { .. } => 1.0,
    }
}

/// Complex FRFs (accelerance for a force input, acceleration transmissibility for a road
/// input) at `outputs` on the grid `frequency_hz`; one vector per output.
pub fn linear_frf_values(
    mech: &Mechanism,
    lin: &Linearization,
    input: &FrfInput,
    outputs: &[OutputRow],
    frequency_hz: &[f64],
) -> Vec<Vec<C64>> {
    let iv = mech.input_vector(lin, input);
    let lr = LinearResponse::new(lin, &iv, outputs);
    let mut res = vec![Vec::with_capacity(frequency_hz.len()); outputs.len()];
    let mut work = Vec::new();
    let mut y = vec![C64::new(0.0, 0.0); outputs.len()];
    for &f in frequency_hz {
        let w = 2.0 * std::f64::consts::PI * f;
        lr.displacement(w, &mut work, &mut y);
        let fac = output_factor(input, w);
        for (r, v) in res.iter_mut().zip(&y) {
            r.push(v * fac);
        }
    }
    res
}

/// Linear FRF of every model sensor as an [`FrfSet`] (estimator "linear", coherence None).
pub fn linear_frf(
    mech: &Mechanism,
    lin: &Linearization,
    input: &FrfInput,
    frequency_hz: &[f64],
) -> FrfSet {
    let outputs = mech.sensor_rows(lin);
    let vals = linear_frf_values(mech, lin, input, &outputs, frequency_hz);
    let channels: Vec<FrfChannel> = outputs
        .iter()
        .zip(&vals)
        .map(|(o, h)| FrfChannel::from_complex(&o.name, input.unit(), frequency_hz.to_vec(), h))
        .collect();
    let resolution = if frequency_hz.len() > 1 {
        frequency_hz[1] - frequency_hz[0]
    } else {
        0.0
    };
    let estimator = match lin.friction {
        crate::linear::FrictionMode::Stuck => "linear (stuck)",
        crate::linear::FrictionMode::Sliding => "linear (sliding)",
    };
    FrfSet::new(channels, estimator, resolution, 1).with_input(input.name(), input.input_unit())
}

/// The one frequency-grid formula of the project (carvib-signal).
pub use carvib_signal::frequency_grid;

/// One mode's share of an FRF.
#[derive(Debug, Clone)]
pub struct ModalContribution {
    pub label: String,
    pub frequency_hz: f64,
    pub damping_ratio: f64,
    /// Complex contribution per frequency (same units as the FRF).
    pub values: Vec<C64>,
}

impl ModalContribution {
    pub fn magnitude(&self) -> Vec<f64> {
        self.values.iter().map(|v| v.norm()).collect()
    }
}

/// Left eigenvector of `a` (wᵀ a = λ wᵀ) by inverse iteration on aᵀ.
fn left_eigenvector(a: &DMatrix<f64>, lam: C64) -> DVector<C64> {
    crate::linear::inverse_iteration(&a.transpose().map(|x| C64::new(x, 0.0)), lam)
}

/// Modal superposition of the FRF at one output: per mode of [`Mechanism::modes`] its term
/// `c v_r (w_rᵀ b(ω))/(jω − λ_r)` (+ the conjugate mode's term for oscillating modes), in
/// the FRF's units. Sorted as the modes (by frequency). Their sum equals
/// [`linear_frf_values`] for distinct eigenvalues.
pub fn modal_contributions(
    mech: &Mechanism,
    lin: &Linearization,
    input: &FrfInput,
    output: &OutputRow,
    frequency_hz: &[f64],
) -> Vec<ModalContribution> {
    let n = lin.kept.len();
    let a = state_matrix(lin);
    let iv = mech.input_vector(lin, input);
    let bk = state_input(lin, &iv.bk);
    let bc = state_input(lin, &iv.bc);
    let modes = mech.modes(lin);
    let mut out = Vec::new();
    for m in &modes {
        let lam = m.eigenvalue;
        // Right state vector [φ; λφ].
        let v: Vec<C64> = (0..2 * n)
            .map(|i| {
                if i < n {
                    m.dof_shape[i]
                } else {
                    lam * m.dof_shape[i - n]
                }
            })
            .collect();
        let w = left_eigenvector(&a, lam);
        let wv: C64 = (0..2 * n).map(|i| w[i] * v[i]).sum();
        let cv: C64 = (0..n).map(|i| v[i] * output.row[i]).sum::<C64>() / wv;
        let wbk: C64 = (0..2 * n).map(|i| w[i] * bk[i]).sum();
        let wbc: C64 = (0..2 * n).map(|i| w[i] * bc[i]).sum();
        let conj = !m.overdamped;
        let values = frequency_hz
            .iter()
            .map(|&f| {
                let om = 2.0 * std::f64::consts::PI * f;
                let jw = C64::new(0.0, om);
                let mut t = cv * (wbk + jw * wbc) / (jw - lam);
                if conj {
                    t += cv.conj() * (wbk.conj() + jw * wbc.conj()) / (jw - lam.conj());
                }
                t * output_factor(input, om)
            })
            .collect();
        out.push(ModalContribution {
            label: m.label.clone(),
            frequency_hz: m.frequency_hz,
            damping_ratio: m.damping_ratio,
            values,
        });
    }
    out
}
