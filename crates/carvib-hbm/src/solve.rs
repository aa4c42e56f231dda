//! Harmonic residual, its analytic Jacobian, Newton and pseudo-arclength continuation.
//!
//! On the nonlinear coordinates the harmonic balance reads, per harmonic k = 0..H,
//!
//! ```text
//! r_k = X_k − level·e_k δ_k1 + R_k F_k(X) = 0
//! ```
//!
//! (`R_k`, `e_k` from [`LinearModel::block`]; the input is `u = level·cos ωt`). `F_k` are
//! the Fourier coefficients of the element forces evaluated over one period of samples
//! (AFT); `∂F/∂X = P·diag(∂f/∂x)·T + ω P·diag(∂f/∂ẋ)·T' (+ the Jenkins anchor terms)`
//! is exact, so Newton converges quadratically on smooth elements and in a few steps on
//! the piecewise-linear friction element.

use crate::elements::{Element, Evaluation};
use crate::fourier::Fourier;
use crate::linear::{HarmonicBlock, LinearModel, C64};
use nalgebra::{DMatrix, DVector};
use std::borrow::Cow;

/// Errors of the solver, each saying what did not converge where.
#[derive(Debug, thiserror::Error)]
pub enum HbmError {
    #[error("harmonic balance: Newton did not converge at {frequency_hz:.4} Hz, level {level} ({iterations} iterations, residual {residual:.3e} of {scale:.3e})")]
    NoConvergence {
        frequency_hz: f64,
        level: f64,
        iterations: usize,
        residual: f64,
        scale: f64,
    },
    #[error("harmonic balance: continuation stopped at {frequency_hz:.4} Hz, level {level}: step {step:.2e} below the minimum")]
    StepTooSmall {
        frequency_hz: f64,
        level: f64,
        step: f64,
    },
    #[error("harmonic balance: {elements} elements for {coordinates} nonlinear coordinates (expected one element per coordinate)")]
    ElementCount { elements: usize, coordinates: usize },
    #[error("harmonic balance: expected harmonics ≥ 1 and time samples ≥ 2H+2, found H = {harmonics}, N = {samples}")]
    Resolution { harmonics: usize, samples: usize },
    #[error("harmonic balance: the {parameter:?} continuation cannot start at {frequency_hz:.4} Hz, level {level}: the extended Jacobian is singular there")]
    SingularStart {
        parameter: Parameter,
        frequency_hz: f64,
        level: f64,
    },
}

/// A harmonic-balance problem: linear part + one element per nonlinear coordinate.
#[derive(Debug, Clone)]
pub struct Hbm {
    pub model: LinearModel,
    pub elements: Vec<Element>,
    pub fourier: Fourier,
    /// Newton: relative residual tolerance and iteration bound.
    pub tolerance: f64,
    pub max_iterations: usize,
    /// Relative residual accepted when Newton stalls (a stick–slip pattern switching
    /// between two samples has no exact root of the sampled problem); the solution then
    /// carries its residual and the report flags it.
    pub accept: f64,
    /// Floquet: matrix exponentials per period at most for smooth elements (the tangent
    /// averaged over groups of samples; `usize::MAX`: one per sample).
    pub floquet_intervals: usize,
    /// Newton: keep a factorised Jacobian for the next (chord) steps while they contract
    /// the residual by [`CHORD_CONTRACTION`] (false: a fresh Jacobian every step).
    pub reuse_jacobian: bool,
    /// Newton: leave the weakly nonlinear elements' own derivatives out of the Jacobian
    /// ([`Element::weakly_nonlinear`]: a tyre in contact the whole period), so only the
    /// strongly nonlinear coordinates' block is factorised (see [`Factorised`]). The root
    /// is the same; if such a step fails to contract, the solve falls back to the full
    /// Jacobian.
    pub reduced_jacobian: bool,
}

/// A dense LU factorisation with partial pivoting (faer's blocked LU: on the vehicle's
/// 124- and 244-unknown Newton Jacobians it is several times faster than nalgebra's
/// unblocked one; docs/performance.md).
#[derive(Debug, Clone)]
pub struct Lu {
    lu: faer::linalg::solvers::PartialPivLu<f64>,
    /// A zero or non-finite pivot: [`Lu::solve`] answers None (as nalgebra's LU does).
    singular: bool,
}

impl Lu {
    pub fn new(a: &DMatrix<f64>) -> Lu {
        let view = faer::MatRef::from_column_major_slice(a.as_slice(), a.nrows(), a.ncols());
        let lu = faer::linalg::solvers::PartialPivLu::new(view);
        let singular = lu
            .U()
            .diagonal()
            .column_vector()
            .iter()
            .any(|d| *d == 0.0 || !d.is_finite());
        Lu { lu, singular }
    }

    /// Solves `A X = rhs` for all columns of `rhs` in place (false: singular).
    pub fn solve_in_place(&self, rhs: &mut DMatrix<f64>) -> bool {
        use faer::linalg::solvers::Solve;
        if self.singular {
            return false;
        }
        let (r, c) = rhs.shape();
        self.lu
            .solve_in_place(faer::MatMut::from_column_major_slice_mut(
                rhs.as_mut_slice(),
                r,
                c,
            ));
        true
    }

    /// Solves `A x = rhs` (None: singular).
    pub fn solve(&self, rhs: &DVector<f64>) -> Option<DVector<f64>> {
        use faer::linalg::solvers::Solve;
        if self.singular {
            return None;
        }
        let mut x = rhs.clone();
        let n = x.len();
        self.lu
            .solve_in_place(faer::MatMut::from_column_major_slice_mut(
                x.as_mut_slice(),
                n,
                1,
            ));
        Some(x)
    }
}

/// faer's view of a nalgebra matrix (both column-major).
pub(crate) fn view(m: &DMatrix<f64>) -> faer::MatRef<'_, f64> {
    faer::MatRef::from_column_major_slice(m.as_slice(), m.nrows(), m.ncols())
}

/// `c = a · b` by faer's matrix product (single-threaded; `c` resized to fit): on the
/// small products here (≤ 1024 × 61) it avoids matrixmultiply's packing of both factors.
pub(crate) fn product(c: &mut DMatrix<f64>, a: faer::MatRef<'_, f64>, b: faer::MatRef<'_, f64>) {
    let (r, k) = (a.nrows(), b.ncols());
    if c.shape() != (r, k) {
        // (resize_mut copies entry by entry; the product overwrites them all anyway)
        *c = DMatrix::zeros(r, k);
    }
    faer::linalg::matmul::matmul(
        faer::MatMut::from_column_major_slice_mut(c.as_mut_slice(), r, k),
        faer::Accum::Replace,
        a,
        b,
        1.0,
        faer::Par::Seq,
    );
}

/// `a · b` (faer's product).
pub(crate) fn mul(a: &DMatrix<f64>, b: &DMatrix<f64>) -> DMatrix<f64> {
    let mut c = DMatrix::zeros(0, 0);
    product(&mut c, view(a), view(b));
    c
}

/// `c = a · b` into an existing matrix (faer's product).
pub(crate) fn mul_into(c: &mut DMatrix<f64>, a: &DMatrix<f64>, b: &DMatrix<f64>) {
    product(c, view(a), view(b));
}

/// A factorised Newton Jacobian of the harmonic residual.
///
/// With the weak elements' derivatives left out, their coefficients' columns of
/// `J = I + R̃·∂F/∂X` are unit columns: ordered strong first, `J = [[J_ss, 0], [J_ws, I]]`,
/// so `J_ss` alone is factorised (the 4 struts' 124 unknowns instead of all 248 on the
/// vehicle: an 8× cheaper LU) and the weak unknowns follow by one product. With no weak
/// element this is the LU of the whole Jacobian.
#[derive(Debug, Clone)]
pub struct Factorised {
    lu: Lu,
    /// Unknowns of the strong coordinates (the factorised block), then of the weak ones.
    strong: Vec<usize>,
    weak: Vec<usize>,
    /// `J_ws` (weak rows × strong columns).
    coupling: DMatrix<f64>,
}

impl Factorised {
    /// Factorises `jac`, whose columns of the coordinates marked in `weak` are unit
    /// columns (`m` unknowns per coordinate).
    fn new(jac: DMatrix<f64>, weak: &[bool], m: usize) -> Factorised {
        let (mut strong, mut weak_idx) = (Vec::new(), Vec::new());
        for (i, &w) in weak.iter().enumerate() {
            let range = i * m..(i + 1) * m;
            if w {
                weak_idx.extend(range)
            } else {
                strong.extend(range)
            }
        }
        if weak_idx.is_empty() {
            return Factorised {
                lu: Lu::new(&jac),
                strong,
                weak: weak_idx,
                coupling: DMatrix::zeros(0, 0),
            };
        }
        let jss = jac.select_rows(&strong).select_columns(&strong);
        let coupling = jac.select_rows(&weak_idx).select_columns(&strong);
        Factorised {
            lu: Lu::new(&jss),
            strong,
            weak: weak_idx,
            coupling,
        }
    }

    /// Whether weak elements were left out.
    pub fn reduced(&self) -> bool {
        !self.weak.is_empty()
    }

    /// Solves `J x = rhs` (None: singular).
    pub fn solve(&self, rhs: &DVector<f64>) -> Option<DVector<f64>> {
        if self.weak.is_empty() {
            return self.lu.solve(rhs);
        }
        let rs = rhs.select_rows(&self.strong);
        let xs = self.lu.solve(&rs)?;
        let xw = rhs.select_rows(&self.weak) - &self.coupling * &xs;
        let mut x = DVector::zeros(rhs.len());
        for (k, &i) in self.strong.iter().enumerate() {
            x[i] = xs[k];
        }
        for (k, &i) in self.weak.iter().enumerate() {
            x[i] = xw[k];
        }
        Some(x)
    }
}

/// A chord step (the Jacobian of an earlier point) is accepted when it reduces the
/// residual's 2-norm at least this much; otherwise the Jacobian is refreshed.
pub const CHORD_CONTRACTION: f64 = 0.25;

/// The condensed matrices of all harmonics at one frequency.
#[derive(Debug, Clone)]
pub struct Blocks {
    pub omega: f64,
    pub harmonic: Vec<HarmonicBlock>,
    /// Per harmonic, for the exact-friction (DLFT) sliders s and the other coordinates o:
    /// `(R_ss⁻¹, R_ss⁻¹ R_so)` (empty without such sliders).
    pub dlft: Vec<(DMatrix<C64>, DMatrix<C64>)>,
}

/// `a · M` for the real (2H+1)² matrix M of a complex factor per harmonic acting on
/// coefficients `[a0, a1, b1, …]` (X_k = a_k − i b_k; the DC factor's real part), without
/// forming M: per harmonic it mixes the columns (2k−1, 2k) by its 2 × 2 block.
fn times_harmonic_map(a: &DMatrix<f64>, c: impl Fn(usize) -> C64, h: usize) -> DMatrix<f64> {
    let mut out = DMatrix::zeros(a.nrows(), a.ncols());
    out.column_mut(0).axpy(c(0).re, &a.column(0), 0.0);
    for k in 1..=h {
        let z = c(k);
        let (ia, ib) = (2 * k - 1, 2 * k);
        for r in 0..a.nrows() {
            let (x, y) = (a[(r, ia)], a[(r, ib)]);
            out[(r, ia)] = x * z.re - y * z.im;
            out[(r, ib)] = x * z.im + y * z.re;
        }
    }
    out
}

/// A periodic solution.
#[derive(Debug, Clone)]
pub struct Solution {
    pub omega: f64,
    pub level: f64,
    /// Fourier coefficients of the nonlinear coordinates, coordinate-major.
    pub coef: DVector<f64>,
    pub iterations: usize,
    /// Relative harmonic residual (≤ `tolerance` when converged, ≤ `accept` when stalled).
    pub residual: f64,
    /// Share of the period each element spends stuck / in contact.
    pub stuck_fraction: Vec<f64>,
    /// Complex amplitude of each output per harmonic 0..=H.
    pub outputs: Vec<Vec<C64>>,
}

impl Solution {
    pub fn frequency_hz(&self) -> f64 {
        self.omega / (2.0 * std::f64::consts::PI)
    }
}

/// Which parameter a continuation follows.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Parameter {
    Frequency,
    Level,
}

/// Step control of [`Hbm::continuation`] (steps in scaled units: coefficients over their
/// start magnitude, parameter over the span to cover).
#[derive(Debug, Clone, Copy)]
pub struct ContinuationOptions {
    pub step: f64,
    pub max_step: f64,
    pub min_step: f64,
    pub max_points: usize,
}

impl Default for ContinuationOptions {
    fn default() -> Self {
        ContinuationOptions {
            step: 0.01,
            max_step: 0.05,
            min_step: 1e-7,
            max_points: 5000,
        }
    }
}

/// A point of a continuation branch.
#[derive(Debug, Clone)]
pub struct BranchPoint {
    pub solution: Solution,
    /// d(parameter)/ds of the tangent: its sign changes at a turning point.
    pub dparam: f64,
}

/// Which Jacobian [`Hbm::evaluate`] builds.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Jac {
    None,
    Full,
    /// Without the weakly nonlinear elements' derivatives ([`Hbm::reduced_jacobian`]).
    Reduced,
}

struct Eval {
    r: DVector<f64>,
    jac: Option<DMatrix<f64>>,
    /// Per coordinate: its element's derivatives are left out of `jac`.
    weak: Vec<bool>,
    evals: Vec<Evaluation>,
    /// Force coefficients, a column per element.
    forces: DMatrix<f64>,
}

impl Hbm {
    pub fn new(
        model: LinearModel,
        elements: Vec<Element>,
        harmonics: usize,
        samples: usize,
    ) -> Result<Hbm, HbmError> {
        if elements.len() != model.coordinates() {
            return Err(HbmError::ElementCount {
                elements: elements.len(),
                coordinates: model.coordinates(),
            });
        }
        if harmonics == 0 || samples < 2 * harmonics + 2 {
            return Err(HbmError::Resolution { harmonics, samples });
        }
        let fourier = Fourier::new(harmonics, samples);
        Ok(Hbm {
            model,
            elements,
            fourier,
            tolerance: 1e-10,
            max_iterations: 40,
            accept: 1e-3,
            floquet_intervals: 64,
            reuse_jacobian: true,
            reduced_jacobian: true,
        })
    }

    pub fn unknowns(&self) -> usize {
        self.elements.len() * self.fourier.width()
    }

    pub fn blocks(&self, omega: f64) -> Blocks {
        let harmonic: Vec<HarmonicBlock> = (0..=self.fourier.harmonics)
            .map(|k| self.model.block(k as f64 * omega))
            .collect();
        let (sl, other) = self.dlft_split();
        let dlft = if sl.is_empty() {
            Vec::new()
        } else {
            harmonic
                .iter()
                .map(|hb| {
                    let inv =
                        hb.r.select_rows(&sl)
                            .select_columns(&sl)
                            .try_inverse()
                            .unwrap_or_else(|| {
                                DMatrix::from_element(sl.len(), sl.len(), C64::new(f64::NAN, 0.0))
                            });
                    let cpl = &inv * hb.r.select_rows(&sl).select_columns(&other);
                    (inv, cpl)
                })
                .collect()
        };
        Blocks {
            omega,
            harmonic,
            dlft,
        }
    }

    /// Coordinates of the exact-friction (DLFT) sliders, and the others.
    fn dlft_split(&self) -> (Vec<usize>, Vec<usize>) {
        (0..self.elements.len()).partition(|&i| self.elements[i].is_exact_friction())
    }

    /// Magnitude the residual is measured against: the coefficients and the linear
    /// response to the input.
    fn scale(&self, b: &Blocks, level: f64, coef: &DVector<f64>) -> f64 {
        let e = b.harmonic[1].e.iter().map(|v| v.norm()).fold(0.0, f64::max);
        coef.amax().max(level.abs() * e).max(1e-300)
    }

    /// Residual at `coef`, with the Jacobian when `jac` is not [`Jac::None`].
    fn evaluate(&self, b: &Blocks, level: f64, coef: &DVector<f64>, jac: Jac) -> Eval {
        let want_jac = jac != Jac::None;
        let (samples, mut evals, mut forces) = self.element_forces(b, coef);
        // ∂F_i/∂X_c as (c, block) pairs per element (only its own coordinate, except the
        // DLFT sliders).
        let nl = self.elements.len();
        let mut jf: Vec<Vec<(usize, DMatrix<f64>)>> = vec![Vec::new(); nl];
        let mut weak = vec![false; nl];
        if want_jac {
            self.element_jacobians(b, coef, jac, &evals, &mut weak, &mut jf);
        }
        self.dlft_forces(
            b,
            level,
            coef,
            &samples,
            want_jac,
            &weak,
            &mut evals,
            &mut forces,
            &mut jf,
        );
        let r = self.residual_of(b, level, coef, &forces);
        let jac = want_jac.then(|| self.assemble_jacobian(b, &jf));
        Eval {
            r,
            jac,
            weak,
            evals,
            forces,
        }
    }

    /// The samples `[x; ẋ]` of every coordinate (2N × nl), and the evaluations and force
    /// coefficients ((2H+1) × nl) of every element but the DLFT sliders (their columns
    /// zero: [`Hbm::dlft_forces`] fills them in).
    fn element_forces(
        &self,
        b: &Blocks,
        coef: &DVector<f64>,
    ) -> (DMatrix<f64>, Vec<Evaluation>, DMatrix<f64>) {
        let f = &self.fourier;
        let (nt, nl) = (f.samples, self.elements.len());
        let mut samples = DMatrix::zeros(2 * nt, nl);
        f.to_time_all(coef.as_slice(), b.omega, &mut samples);
        let mut evals = vec![Evaluation::default(); nl];
        let mut fsamp = DMatrix::zeros(nt, nl);
        for (i, el) in self.elements.iter().enumerate() {
            if el.is_exact_friction() {
                continue; // after the others: their demand needs the others' forces
            }
            let (x, xd) = samples.as_slice()[2 * i * nt..2 * (i + 1) * nt].split_at(nt);
            el.evaluate(x, xd, &mut evals[i]);
            fsamp.column_mut(i).copy_from_slice(&evals[i].force);
        }
        let mut forces = DMatrix::zeros(f.width(), nl);
        f.to_coefficients_all(&fsamp, &mut forces);
        (samples, evals, forces)
    }

    /// Each element's own block `∂F_i/∂X_i` (the DLFT sliders' come with their forces);
    /// marks the weak elements left out of a reduced Jacobian in `weak`.
    fn element_jacobians(
        &self,
        b: &Blocks,
        coef: &DVector<f64>,
        jac: Jac,
        evals: &[Evaluation],
        weak: &mut [bool],
        jf: &mut [Vec<(usize, DMatrix<f64>)>],
    ) {
        let f = &self.fourier;
        let nt = f.samples;
        // Elements whose derivative is local in time: their blocks from the discrete
        // Fourier sums of the tangents, all at once (Fourier::local_blocks).
        let mut local = Vec::new();
        for (i, el) in self.elements.iter().enumerate() {
            if el.is_exact_friction() {
                continue;
            }
            let ev = &evals[i];
            // A weak element's derivatives are left out: not computed at all.
            weak[i] = jac == Jac::Reduced && el.weakly_nonlinear(ev);
            if weak[i] || matches!(el, Element::Zero) {
            } else if !el.analytic_jacobian() {
                jf[i].push((i, self.difference_block(i, b.omega, coef)));
            } else if ev.anchor.iter().any(|a| !a.is_empty()) {
                jf[i].push((i, self.anchored_block(ev, b.omega)));
            } else {
                local.push(i);
            }
        }
        if local.is_empty() {
            return;
        }
        let mut tangents = DMatrix::zeros(nt, 2 * local.len());
        for (r, &i) in local.iter().enumerate() {
            let ev = &evals[i];
            tangents.column_mut(2 * r).copy_from_slice(&ev.dfdx);
            for (t, d) in tangents.column_mut(2 * r + 1).iter_mut().zip(&ev.dfdxd) {
                *t = d * b.omega;
            }
        }
        for (&i, blk) in local.iter().zip(f.local_blocks(&tangents)) {
            jf[i].push((i, blk));
        }
    }

    /// `∂F/∂X = P·W` of an element with anchor rows (a Jenkins slider's force depends on
    /// the sample that fixed its position): W = diag(dfdx) T + ω diag(dfdxd) T' + anchors.
    fn anchored_block(&self, ev: &Evaluation, omega: f64) -> DMatrix<f64> {
        let f = &self.fourier;
        let (m, nt) = (f.width(), f.samples);
        let mut w = DMatrix::<f64>::zeros(nt, m);
        for n in 0..nt {
            let (kx, cx) = (ev.dfdx[n], ev.dfdxd[n] * omega);
            let t = f.synth_row(n);
            let td = f.synth_d_row(n);
            for l in 0..m {
                w[(n, l)] = kx * t[l] + cx * td[l];
            }
            for &(s, v) in &ev.anchor[n] {
                let ts = f.synth_row(s);
                for l in 0..m {
                    w[(n, l)] += v * ts[l];
                }
            }
        }
        mul(f.projection_matrix(), &w)
    }

    /// Central differences of element `i`'s coefficients (the elements without an
    /// analytic derivative; cheap: one element over one period per coefficient).
    fn difference_block(&self, i: usize, omega: f64, coef: &DVector<f64>) -> DMatrix<f64> {
        let f = &self.fourier;
        let (m, nt) = (f.width(), f.samples);
        let el = &self.elements[i];
        let c0 = &coef.as_slice()[i * m..(i + 1) * m];
        let hstep = 1e-7 * c0.iter().fold(0.0f64, |a, v| a.max(v.abs())).max(1e-12);
        let mut a = DMatrix::<f64>::zeros(m, m);
        let (mut xp, mut xdp) = (vec![0.0; nt], vec![0.0; nt]);
        let mut fp = vec![0.0; m];
        let mut fm = vec![0.0; m];
        let mut evp = Evaluation::default();
        let mut cp = c0.to_vec();
        for l in 0..m {
            for (sgn, fout) in [(1.0, &mut fp), (-1.0, &mut fm)] {
                cp[l] = c0[l] + sgn * hstep;
                f.to_time(&cp, omega, &mut xp, &mut xdp);
                el.evaluate(&xp, &xdp, &mut evp);
                f.to_coefficients(&evp.force, fout);
            }
            cp[l] = c0[l];
            for j in 0..m {
                a[(j, l)] = (fp[j] - fm[j]) / (2.0 * hstep);
            }
        }
        a
    }

    /// `r = X − level·e δ_k1 + R̃ F` from the force coefficients.
    fn residual_of(
        &self,
        b: &Blocks,
        level: f64,
        coef: &DVector<f64>,
        forces: &DMatrix<f64>,
    ) -> DVector<f64> {
        let (m, nl, h) = (
            self.fourier.width(),
            self.elements.len(),
            self.fourier.harmonics,
        );
        let mut r = coef.clone();
        for i in 0..nl {
            let b0 = &b.harmonic[0];
            for j in 0..nl {
                r[i * m] += b0.r[(i, j)].re * forces[(0, j)];
            }
            for k in 1..=h {
                let bk = &b.harmonic[k];
                let (ia, ib) = (i * m + 2 * k - 1, i * m + 2 * k);
                if k == 1 {
                    r[ia] -= level * bk.e[i].re;
                    r[ib] += level * bk.e[i].im;
                }
                for j in 0..nl {
                    let (rr, ri) = (bk.r[(i, j)].re, bk.r[(i, j)].im);
                    let (fa, fb) = (forces[(2 * k - 1, j)], forces[(2 * k, j)]);
                    r[ia] += rr * fa + ri * fb;
                    r[ib] += -ri * fa + rr * fb;
                }
            }
        }
        r
    }

    /// `J = I + R̃·∂F/∂X`, block by block: the (i, c) block gains `R̃_ij·∂F_j/∂X_c`, R̃_ij
    /// acting on each column of ∂F_j/∂X_c harmonic by harmonic (its 2 × 2 blocks).
    fn assemble_jacobian(&self, b: &Blocks, jf: &[Vec<(usize, DMatrix<f64>)>]) -> DMatrix<f64> {
        let (m, nl, h) = (
            self.fourier.width(),
            self.elements.len(),
            self.fourier.harmonics,
        );
        let mut jac = DMatrix::<f64>::identity(nl * m, nl * m);
        let mut rk = vec![(0.0, 0.0); h + 1];
        for (j, blocks) in jf.iter().enumerate() {
            if blocks.is_empty() {
                continue;
            }
            for i in 0..nl {
                for (k, v) in rk.iter_mut().enumerate() {
                    let z = b.harmonic[k].r[(i, j)];
                    *v = (z.re, z.im);
                }
                for (c, blk) in blocks {
                    let cols = &mut jac.as_mut_slice()[c * m * nl * m..(c + 1) * m * nl * m];
                    for (src, col) in blk
                        .as_slice()
                        .chunks_exact(m)
                        .zip(cols.chunks_exact_mut(nl * m))
                    {
                        let dst = &mut col[i * m..(i + 1) * m];
                        dst[0] += rk[0].0 * src[0];
                        for ((d, s), &(rr, ri)) in dst[1..]
                            .chunks_exact_mut(2)
                            .zip(src[1..].chunks_exact(2))
                            .zip(&rk[1..])
                        {
                            d[0] += rr * s[0] + ri * s[1];
                            d[1] += -ri * s[0] + rr * s[1];
                        }
                    }
                }
            }
        }
        jac
    }

    /// The DLFT sliders' forces (and derivatives): the linear part's demand
    /// `Λu = R_ss⁻¹(x_lin − X_s) − R_ss⁻¹R_so F_o` per harmonic, marched by
    /// [`crate::elements::dlft`], then chained: `∂F_s/∂X = P D_x (own) − P D_λu ·
    /// (R_ss⁻¹ on X_s', R_ss⁻¹R_so ∂F_o/∂X_o on the others)`; a left-out (weak)
    /// coordinate's ∂F_o term is left out here too, so its Jacobian columns stay unit ones.
    #[allow(clippy::too_many_arguments)]
    fn dlft_forces(
        &self,
        b: &Blocks,
        level: f64,
        coef: &DVector<f64>,
        samples: &DMatrix<f64>,
        want_jac: bool,
        weak: &[bool],
        evals: &mut [Evaluation],
        forces: &mut DMatrix<f64>,
        jf: &mut [Vec<(usize, DMatrix<f64>)>],
    ) {
        let (sl, other) = self.dlft_split();
        if sl.is_empty() {
            return;
        }
        let f = &self.fourier;
        let (m, nt, h) = (f.width(), f.samples, f.harmonics);
        // The demands' samples, all sliders at once.
        let demand = self.dlft_demand(b, level, coef, forces, &sl, &other);
        let mut lamu = DMatrix::zeros(2 * nt, sl.len());
        f.to_time_all(demand.as_slice(), b.omega, &mut lamu);
        let mut fsamp = DMatrix::zeros(nt, sl.len());
        for (a, &i) in sl.iter().enumerate() {
            let Element::Exact {
                static_level,
                kinetic_level,
                penalty,
                ..
            } = self.elements[i]
            else {
                unreachable!()
            };
            let d = crate::elements::dlft(
                &samples.as_slice()[2 * i * nt..(2 * i + 1) * nt],
                &lamu.as_slice()[2 * a * nt..(2 * a + 1) * nt],
                (static_level, kinetic_level, penalty),
                want_jac.then(|| f.synth_rows()),
                &mut evals[i],
            );
            fsamp.column_mut(a).copy_from_slice(&evals[i].force);
            let Some(d) = d else { continue };
            // d is 2(2H+1) × N (a column per sample): P·dᵀ.
            let mut pd = DMatrix::zeros(0, 0);
            let dt = faer::MatRef::from_column_major_slice(d.as_slice(), 2 * m, nt).transpose();
            product(&mut pd, view(f.projection_matrix()), dt);
            let (dx, dl) = (pd.columns(0, m), pd.columns(m, m).into_owned());
            let mut own = dx.into_owned();
            for (c, &j) in sl.iter().enumerate() {
                let blk = -times_harmonic_map(&dl, |k| b.dlft[k].0[(a, c)], h);
                if j == i {
                    own += blk;
                } else {
                    jf[i].push((j, blk));
                }
            }
            for (c, &j) in other.iter().enumerate() {
                if weak[j] {
                    continue;
                }
                let Some((_, dfo)) = jf[j].iter().find(|(cc, _)| *cc == j) else {
                    continue;
                };
                let blk = -mul(&times_harmonic_map(&dl, |k| b.dlft[k].1[(a, c)], h), dfo);
                jf[i].push((j, blk));
            }
            jf[i].push((i, own));
        }
        let mut fc = DMatrix::zeros(m, sl.len());
        f.to_coefficients_all(&fsamp, &mut fc);
        for (a, &i) in sl.iter().enumerate() {
            forces.set_column(i, &fc.column(a));
        }
    }

    /// The coefficients of the force the linear part demands of each DLFT slider
    /// ((2H+1) × sliders): `Λu = R_ss⁻¹(x_lin − X_s) − R_ss⁻¹R_so F_o` per harmonic.
    fn dlft_demand(
        &self,
        b: &Blocks,
        level: f64,
        coef: &DVector<f64>,
        forces: &DMatrix<f64>,
        sl: &[usize],
        other: &[usize],
    ) -> DMatrix<f64> {
        let (m, h) = (self.fourier.width(), self.fourier.harmonics);
        let cx = |i: usize, k: usize| -> C64 {
            if k == 0 {
                C64::new(coef[i * m], 0.0)
            } else {
                C64::new(coef[i * m + 2 * k - 1], -coef[i * m + 2 * k])
            }
        };
        let cf = |j: usize, k: usize| -> C64 {
            if k == 0 {
                C64::new(forces[(0, j)], 0.0)
            } else {
                C64::new(forces[(2 * k - 1, j)], -forces[(2 * k, j)])
            }
        };
        let mut lc = DMatrix::zeros(m, sl.len());
        for a in 0..sl.len() {
            for k in 0..=h {
                let (inv, cpl) = &b.dlft[k];
                let mut z = C64::new(0.0, 0.0);
                for (c, &j) in sl.iter().enumerate() {
                    let xl = if k == 1 {
                        b.harmonic[1].e[j] * level
                    } else {
                        C64::new(0.0, 0.0)
                    };
                    z += inv[(a, c)] * (xl - cx(j, k));
                }
                for (c, &j) in other.iter().enumerate() {
                    z -= cpl[(a, c)] * cf(j, k);
                }
                if k == 0 {
                    lc[(0, a)] = z.re;
                } else {
                    lc[(2 * k - 1, a)] = z.re;
                    lc[(2 * k, a)] = -z.im;
                }
            }
        }
        lc
    }

    /// The residual alone (for tests of the Jacobian).
    pub fn residual(&self, b: &Blocks, level: f64, coef: &DVector<f64>) -> DVector<f64> {
        self.evaluate(b, level, coef, Jac::None).r
    }

    /// The residual and its analytic Jacobian.
    pub fn residual_jacobian(
        &self,
        b: &Blocks,
        level: f64,
        coef: &DVector<f64>,
    ) -> (DVector<f64>, DMatrix<f64>) {
        let e = self.evaluate(b, level, coef, Jac::Full);
        (e.r, e.jac.unwrap())
    }

    /// The linear response (all elements removed) as a starting guess.
    pub fn linear_guess(&self, b: &Blocks, level: f64) -> DVector<f64> {
        let m = self.fourier.width();
        let mut c = DVector::zeros(self.unknowns());
        for i in 0..self.elements.len() {
            c[i * m + 1] = level * b.harmonic[1].e[i].re;
            c[i * m + 2] = -level * b.harmonic[1].e[i].im;
        }
        c
    }

    /// Newton at fixed frequency and level from `guess`, with a backtracking line search.
    pub fn solve(
        &self,
        b: &Blocks,
        level: f64,
        guess: &DVector<f64>,
    ) -> Result<Solution, HbmError> {
        self.solve_reusing(b, level, guess, &mut None)
    }

    /// [`Hbm::solve`] starting with chord steps on `jacobian` (a factorised Jacobian of a
    /// nearby problem, e.g. the previous line of a sweep) when given; on return it holds
    /// the last factorisation made (for the next call).
    pub fn solve_reusing(
        &self,
        b: &Blocks,
        level: f64,
        guess: &DVector<f64>,
        jacobian: &mut Option<Factorised>,
    ) -> Result<Solution, HbmError> {
        let mut coef = guess.clone();
        // The factorised Jacobian, and whether it belongs to the current point.
        let mut lu = if self.reuse_jacobian {
            jacobian.take()
        } else {
            None
        };
        let mut fresh = false;
        // Reduced Jacobians until one fails to contract at its own point; then full ones.
        let mut kind = if self.reduced_jacobian {
            Jac::Reduced
        } else {
            Jac::Full
        };
        let want = |lu: &Option<Factorised>, kind: Jac| if lu.is_none() { kind } else { Jac::None };
        let mut e = self.evaluate(b, level, &coef, want(&lu, kind));
        let mut best: Option<(f64, DVector<f64>, usize)> = None;
        let m = self.fourier.width();
        for it in 0..self.max_iterations {
            let scale = self.scale(b, level, &coef);
            let norm = e.r.amax();
            if best.as_ref().is_none_or(|b| norm / scale < b.0) {
                best = Some((norm / scale, coef.clone(), it));
            }
            if norm <= self.tolerance * scale {
                *jacobian = lu;
                return Ok(self.finish(b, level, coef, it, &e));
            }
            if lu.is_none() {
                if e.jac.is_none() {
                    e = self.evaluate(b, level, &coef, kind);
                }
                lu = Some(Factorised::new(e.jac.take().unwrap(), &e.weak, m));
                fresh = true;
            }
            let Some(dx) = lu.as_ref().unwrap().solve(&(-&e.r)) else {
                break;
            };
            let n2 = e.r.norm();
            if !fresh {
                // Chord step with an earlier point's Jacobian: kept while it contracts
                // the residual by CHORD_CONTRACTION, else the Jacobian is refreshed here.
                let trial = &coef + &dx;
                let et = self.evaluate(b, level, &trial, Jac::None);
                if et.r.norm() <= CHORD_CONTRACTION * n2 {
                    coef = trial;
                    e = et;
                } else {
                    lu = None;
                }
                continue;
            }
            // Backtracking on the 2-norm: the exact Jacobian makes the step a descent
            // direction, but the stick–slip pieces can be short.
            let mut t = 1.0;
            let et = loop {
                let trial = &coef + t * &dx;
                let et = self.evaluate(b, level, &trial, Jac::None);
                if et.r.norm() < (1.0 - 1e-4 * t) * n2 || t < 1.0 / 4096.0 {
                    coef = trial;
                    break et;
                }
                t *= 0.5;
            };
            let contracted = t == 1.0 && et.r.norm() <= CHORD_CONTRACTION * n2;
            if self.reuse_jacobian && contracted {
                // A full step that contracted well: the next steps reuse this factorisation.
                e = et;
                fresh = false;
            } else {
                if !contracted && lu.as_ref().is_some_and(Factorised::reduced) {
                    kind = Jac::Full;
                }
                lu = None;
                e = self.evaluate(b, level, &coef, kind);
            }
        }
        *jacobian = lu;
        let scale = self.scale(b, level, &coef);
        if e.r.amax() / scale < best.as_ref().map(|b| b.0).unwrap_or(f64::INFINITY) {
            best = Some((e.r.amax() / scale, coef.clone(), self.max_iterations));
        }
        match best {
            Some((rel, c, _)) if rel <= self.accept => {
                let e = self.evaluate(b, level, &c, Jac::None);
                Ok(self.finish(b, level, c, self.max_iterations, &e))
            }
            _ => Err(HbmError::NoConvergence {
                frequency_hz: b.omega / (2.0 * std::f64::consts::PI),
                level,
                iterations: self.max_iterations,
                residual: best.as_ref().map(|b| b.0).unwrap_or(f64::NAN) * scale,
                scale,
            }),
        }
    }

    fn finish(
        &self,
        b: &Blocks,
        level: f64,
        coef: DVector<f64>,
        iterations: usize,
        e: &Eval,
    ) -> Solution {
        let h = self.fourier.harmonics;
        let nout = self.model.outputs.nrows();
        let mut outputs = vec![vec![C64::new(0.0, 0.0); h + 1]; nout];
        for k in 0..=h {
            let bk = &b.harmonic[k];
            for (o, out) in outputs.iter_mut().enumerate() {
                let mut y = if k == 1 {
                    bk.y_input[o] * level
                } else {
                    C64::new(0.0, 0.0)
                };
                for (j, fj) in e.forces.column_iter().enumerate() {
                    let fk = if k == 0 {
                        C64::new(fj[0], 0.0)
                    } else {
                        C64::new(fj[2 * k - 1], -fj[2 * k])
                    };
                    y -= bk.y_force[(o, j)] * fk;
                }
                if k == 0 {
                    y = C64::new(y.re, 0.0);
                }
                out[k] = y;
            }
        }
        let residual = e.r.amax() / self.scale(b, level, &coef);
        Solution {
            omega: b.omega,
            level,
            coef,
            iterations,
            residual,
            stuck_fraction: e.evals.iter().map(|v| v.stuck_fraction()).collect(),
            outputs,
        }
    }

    /// Time samples of the nonlinear coordinates and element forces of a solution.
    pub fn time_history(&self, s: &Solution) -> (Vec<Vec<f64>>, Vec<Vec<f64>>) {
        let f = &self.fourier;
        let m = f.width();
        let xs = (0..self.elements.len())
            .map(|i| {
                let mut x = vec![0.0; f.samples];
                let mut xd = vec![0.0; f.samples];
                f.to_time(
                    &s.coef.as_slice()[i * m..(i + 1) * m],
                    s.omega,
                    &mut x,
                    &mut xd,
                );
                x
            })
            .collect();
        let fs = self.evaluations(s).into_iter().map(|e| e.force).collect();
        (xs, fs)
    }

    /// Element evaluations of a solution (for stability and reporting).
    pub fn evaluations(&self, s: &Solution) -> Vec<Evaluation> {
        let b = if self.dlft_split().0.is_empty() {
            // Only the DLFT sliders need the condensed matrices.
            Blocks {
                omega: s.omega,
                harmonic: Vec::new(),
                dlft: Vec::new(),
            }
        } else {
            self.blocks(s.omega)
        };
        self.evaluate_forces(&b, s.level, &s.coef)
    }

    /// The element evaluations at `coef` (no Jacobian, no residual).
    fn evaluate_forces(&self, b: &Blocks, level: f64, coef: &DVector<f64>) -> Vec<Evaluation> {
        let (samples, mut evals, mut forces) = self.element_forces(b, coef);
        let nl = self.elements.len();
        let weak = vec![false; nl];
        let mut jf = vec![Vec::new(); nl];
        self.dlft_forces(
            b,
            level,
            coef,
            &samples,
            false,
            &weak,
            &mut evals,
            &mut forces,
            &mut jf,
        );
        evals
    }

    /// ∂r/∂p: exact for the level, central difference for the frequency.
    fn dparam(&self, p: Parameter, b: &Blocks, level: f64, coef: &DVector<f64>) -> DVector<f64> {
        match p {
            Parameter::Level => {
                let m = self.fourier.width();
                let mut d = DVector::zeros(self.unknowns());
                for i in 0..self.elements.len() {
                    d[i * m + 1] = -b.harmonic[1].e[i].re;
                    d[i * m + 2] = b.harmonic[1].e[i].im;
                }
                d
            }
            Parameter::Frequency => {
                let h = 1e-6 * b.omega.abs().max(1e-3);
                let rp = self.residual(&self.blocks(b.omega + h), level, coef);
                let rm = self.residual(&self.blocks(b.omega - h), level, coef);
                (rp - rm) / (2.0 * h)
            }
        }
    }

    /// Pseudo-arclength continuation of `start` in `param` up to `end` (either direction),
    /// through turning points. The last point is at `end` exactly when the branch gets
    /// there within `max_points`.
    pub fn continuation(
        &self,
        param: Parameter,
        start: &Solution,
        end: f64,
        o: &ContinuationOptions,
    ) -> Result<Vec<BranchPoint>, HbmError> {
        let n = self.unknowns();
        let pval = |s: &Solution| match param {
            Parameter::Frequency => s.omega,
            Parameter::Level => s.level,
        };
        let p0 = pval(start);
        let ps = (end - p0).abs().max(1e-300);
        let dir = if end >= p0 { 1.0 } else { -1.0 };
        // Coefficient scale: the start's, grown with the level (the response is about
        // proportional to it) so the parameter keeps its share of the arclength.
        let grow = match param {
            Parameter::Level if p0 > 0.0 => (end / p0).abs().max(1.0),
            _ => 1.0,
        };
        let xs = (start.coef.amax() * grow).max(1e-300);
        let at = |z: &DVector<f64>| -> (DVector<f64>, f64, f64) {
            let coef = z.rows(0, n) * xs;
            let p = z[n] * ps;
            match param {
                Parameter::Frequency => (coef, p, start.level),
                Parameter::Level => (coef, start.omega, p),
            }
        };
        // Along a level continuation the frequency stays the start's: its matrices once.
        let fixed = (param == Parameter::Level).then(|| self.blocks(start.omega));
        let blocks_at = |om| {
            fixed
                .as_ref()
                .map_or_else(|| Cow::Owned(self.blocks(om)), Cow::Borrowed)
        };
        // Scaled Jacobian [J·xs, ∂r/∂p·ps].
        let jz = |z: &DVector<f64>| -> (DVector<f64>, DMatrix<f64>, Cow<'_, Blocks>, f64) {
            let (coef, om, lv) = at(z);
            let b = blocks_at(om);
            let (r, j) = self.residual_jacobian(&b, lv, &coef);
            let dp = self.dparam(param, &b, lv, &coef);
            let mut full = DMatrix::zeros(n, n + 1);
            full.view_mut((0, 0), (n, n)).copy_from(&(j * xs));
            full.set_column(n, &(dp * ps));
            (r, full, b, lv)
        };
        let mut z = DVector::zeros(n + 1);
        z.rows_mut(0, n).copy_from(&(&start.coef / xs));
        z[n] = p0 / ps;
        let tangent = |jf: &DMatrix<f64>, prev: &DVector<f64>| -> Option<DVector<f64>> {
            let mut a = DMatrix::zeros(n + 1, n + 1);
            a.view_mut((0, 0), (n, n + 1)).copy_from(jf);
            a.set_row(n, &prev.transpose());
            let mut rhs = DVector::zeros(n + 1);
            rhs[n] = 1.0;
            let t = Lu::new(&a).solve(&rhs)?;
            let nrm = t.norm();
            (nrm.is_finite() && nrm > 0.0).then(|| t / nrm)
        };
        let mut prev = DVector::zeros(n + 1);
        prev[n] = dir;
        let (_, jf, _, _) = jz(&z);
        let mut t = tangent(&jf, &prev).ok_or(HbmError::SingularStart {
            parameter: param,
            frequency_hz: start.frequency_hz(),
            level: start.level,
        })?;
        let mut out = vec![BranchPoint {
            solution: start.clone(),
            dparam: t[n],
        }];
        let mut ds = o.step;
        let lam_end = end / ps;
        while out.len() < o.max_points {
            let pred = &z + ds * &t;
            // Corrector: Newton on [r; tᵀ(z − pred)] = 0.
            let mut zc = pred.clone();
            let mut ok = None;
            for it in 0..12 {
                let (r, jf, b, lv) = jz(&zc);
                let (coef, _, _) = at(&zc);
                let scale = self.scale(&b, lv, &coef);
                let g = t.dot(&(&zc - &pred));
                if r.amax() <= self.tolerance * scale && g.abs() <= 1e-9 {
                    ok = Some((it, jf));
                    break;
                }
                let mut a = DMatrix::zeros(n + 1, n + 1);
                a.view_mut((0, 0), (n, n + 1)).copy_from(&jf);
                a.set_row(n, &t.transpose());
                let mut rhs = DVector::zeros(n + 1);
                rhs.rows_mut(0, n).copy_from(&(-&r));
                rhs[n] = -g;
                match Lu::new(&a).solve(&rhs) {
                    Some(d) if d.iter().all(|v| v.is_finite()) => zc += d,
                    _ => break,
                }
            }
            let Some((iters, jf)) = ok else {
                ds *= 0.5;
                if ds < o.min_step {
                    let (_, om, lv) = at(&z);
                    return Err(HbmError::StepTooSmall {
                        frequency_hz: om / (2.0 * std::f64::consts::PI),
                        level: lv,
                        step: ds,
                    });
                }
                continue;
            };
            let tn = tangent(&jf, &t).unwrap_or_else(|| t.clone());
            // Passed the end: finish exactly at it.
            if (zc[n] - lam_end) * dir >= 0.0 {
                let f = (lam_end - z[n]) / (zc[n] - z[n]);
                let guess = (z.rows(0, n) + f * (zc.rows(0, n) - z.rows(0, n))) * xs;
                let (om, lv) = match param {
                    Parameter::Frequency => (end, start.level),
                    Parameter::Level => (start.omega, end),
                };
                let b = blocks_at(om);
                let s = self.solve(&b, lv, &guess)?;
                out.push(BranchPoint {
                    solution: s,
                    dparam: tn[n],
                });
                return Ok(out);
            }
            let (coef, om, lv) = at(&zc);
            let b = blocks_at(om);
            let e = self.evaluate(&b, lv, &coef, Jac::None);
            out.push(BranchPoint {
                solution: self.finish(&b, lv, coef, iters, &e),
                dparam: tn[n],
            });
            z = zc;
            t = tn;
            if iters <= 3 {
                ds = (ds * 1.5).min(o.max_step);
            }
        }
        Ok(out)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The real (2H+1)² matrix of a complex factor per harmonic acting on coefficients
    /// `[a0, a1, b1, …]` (X_k = a_k − i b_k; the DC factor's real part).
    fn harmonic_map(c: impl Fn(usize) -> C64, h: usize) -> DMatrix<f64> {
        let m = 2 * h + 1;
        let mut a = DMatrix::zeros(m, m);
        a[(0, 0)] = c(0).re;
        for k in 1..=h {
            let z = c(k);
            let (ia, ib) = (2 * k - 1, 2 * k);
            a[(ia, ia)] = z.re;
            a[(ia, ib)] = z.im;
            a[(ib, ia)] = -z.im;
            a[(ib, ib)] = z.re;
        }
        a
    }

    #[test]
    fn times_harmonic_map_equals_the_product_with_the_map() {
        let h = 6;
        let m = 2 * h + 1;
        let a = DMatrix::from_fn(m, m, |i, j| ((i * 7 + j * 3) as f64 * 0.37).sin());
        let c = |k: usize| C64::new(1.0 + 0.3 * k as f64, (k as f64 * 1.1).cos());
        let want = &a * harmonic_map(c, h);
        let got = times_harmonic_map(&a, c, h);
        assert!((got - &want).amax() < 1e-14 * want.amax());
    }

    #[test]
    fn element_blocks_equal_the_projection_of_the_sampled_derivatives() {
        // Every element kind with an analytic Jacobian: the blocks evaluate() uses (the
        // Toeplitz + Hankel assembly where the derivative is local in time, P·W where a
        // Jenkins slider has anchor rows) against P·W formed from its evaluation, at
        // random coefficients large enough that the Jenkins slider slips, the smooth law
        // crosses its Stribeck range and the tyre lifts off.
        let kinds = [
            Element::Cubic { k3: 0.7 },
            Element::smooth_coulomb(0.3, 0.2, 1.0, 3.0),
            Element::TyreVertical {
                preload: 0.3,
                stiffness: 2.0,
                quadratic: 0.5,
                damping: 0.4,
            },
            Element::Jenkins {
                stiffness: 10.0,
                static_level: 0.3,
                kinetic_level: 0.3,
            },
        ];
        for (seed, el) in kinds.iter().enumerate() {
            let els = vec![el.clone(), Element::Zero, el.clone()];
            let hbm = Hbm::new(LinearModel::two_dof_example(), els, 5, 64).unwrap();
            let b = hbm.blocks(1.3);
            let coef = DVector::from_fn(hbm.unknowns(), |i, _| {
                0.3 * ((i as f64) * (1.7 + seed as f64)).sin()
            });
            let (_, evals, _) = hbm.element_forces(&b, &coef);
            let mut weak = vec![false; 3];
            let mut jf = vec![Vec::new(); 3];
            hbm.element_jacobians(&b, &coef, Jac::Full, &evals, &mut weak, &mut jf);
            assert!(jf[1].is_empty(), "no block for a Zero element");
            for i in [0, 2] {
                let ev = &evals[i];
                let st = ev.stuck_fraction();
                if !matches!(el, Element::Cubic { .. }) {
                    assert!(st > 0.05 && st < 0.95, "{el:?}: stuck share {st}");
                }
                // The Jenkins slider goes the P·W way (anchor rows), the others not.
                let anchored = ev.anchor.iter().any(|a| !a.is_empty());
                assert_eq!(anchored, matches!(el, Element::Jenkins { .. }), "{el:?}");
                let want = hbm.anchored_block(ev, b.omega);
                let (c, got) = &jf[i][0];
                assert_eq!(*c, i);
                let err = (got - &want).amax() / want.amax().max(1e-300);
                assert!(err < 1e-12, "{el:?}: {err:e}");
            }
        }
    }
}
