//! The linear part of the model and its condensation onto the nonlinear coordinates.
//!
//! `M q̈ + C q̇ + K q + Gᵀ f(x) = (b_k + jω b_c) u,   x = G q + s·u,   y = O q`.
//! Per harmonic frequency ω_k = kω the dynamic stiffness `D_k = K − ω_k² M + jω_k C` is
//! factorised once and gives
//!
//! * `R_k = G D_k⁻¹ Gᵀ` (receptance between the nonlinear coordinates),
//! * `e_k = G D_k⁻¹ b(ω_k) + s` (their response to a unit input),
//! * `O D_k⁻¹ b(ω_k)` and `O D_k⁻¹ Gᵀ` (the outputs),
//!
//! so the harmonic balance is solved on the few nonlinear coordinates only: the linear
//! DOFs are condensed exactly (no modal truncation).

use nalgebra::{Complex, DMatrix, DVector};

pub type C64 = Complex<f64>;

/// The linear system (all matrices on the same n DOFs).
#[derive(Debug, Clone)]
pub struct LinearModel {
    pub m: DMatrix<f64>,
    pub c: DMatrix<f64>,
    pub k: DMatrix<f64>,
    /// Input vector: generalised force `(bk + jω bc)·u`.
    pub bk: DVector<f64>,
    pub bc: DVector<f64>,
    /// Nonlinear coordinates `x = G q + s u` (rows of G).
    pub g: DMatrix<f64>,
    pub s: DVector<f64>,
    /// Output displacement rows.
    pub outputs: DMatrix<f64>,
}

/// The condensed matrices at one harmonic frequency.
#[derive(Debug, Clone)]
pub struct HarmonicBlock {
    /// R_k (nnl × nnl).
    pub r: DMatrix<C64>,
    /// e_k (nnl).
    pub e: DVector<C64>,
    /// Outputs per unit input (nout).
    pub y_input: DVector<C64>,
    /// Outputs per unit nonlinear force (nout × nnl).
    pub y_force: DMatrix<C64>,
}

impl LinearModel {
    /// A small coupled model (2 DOF, 3 nonlinear coordinates, road and force input) for
    /// tests and examples of the solver.
    pub fn two_dof_example() -> LinearModel {
        LinearModel {
            m: DMatrix::from_row_slice(2, 2, &[1.0, 0.0, 0.0, 2.0]),
            c: DMatrix::from_row_slice(2, 2, &[0.1, -0.05, -0.05, 0.05]),
            k: DMatrix::from_row_slice(2, 2, &[3.0, -1.0, -1.0, 1.5]),
            bk: DVector::from_vec(vec![1.0, 0.2]),
            bc: DVector::from_vec(vec![0.0, 0.1]),
            g: DMatrix::from_row_slice(3, 2, &[1.0, -1.0, 0.0, 1.0, 1.0, 0.5]),
            s: DVector::from_vec(vec![0.0, 0.3, -0.2]),
            outputs: DMatrix::from_row_slice(1, 2, &[0.0, 1.0]),
        }
    }

    pub fn dofs(&self) -> usize {
        self.m.nrows()
    }
    pub fn coordinates(&self) -> usize {
        self.g.nrows()
    }

    /// Condensed matrices at `omega` [rad/s]. At ω = 0 a stiffness matrix with rigid-body
    /// modes (free wheel spin) is regularised by `1e-9·(tr K/tr M)·M`: the nonlinear
    /// forces are internal and do not load those modes.
    pub fn block(&self, omega: f64) -> HarmonicBlock {
        let n = self.dofs();
        let nl = self.coordinates();
        let mut d = DMatrix::<C64>::from_fn(n, n, |i, j| {
            C64::new(
                self.k[(i, j)] - omega * omega * self.m[(i, j)],
                omega * self.c[(i, j)],
            )
        });
        if omega == 0.0 {
            let eps = 1e-9 * self.k.trace().abs().max(1e-300) / self.m.trace().abs().max(1e-300);
            for i in 0..n {
                for j in 0..n {
                    d[(i, j)] += C64::new(eps * self.m[(i, j)], 0.0);
                }
            }
        }
        let mut rhs = DMatrix::<C64>::zeros(n, 1 + nl);
        for i in 0..n {
            rhs[(i, 0)] = C64::new(self.bk[i], omega * self.bc[i]);
            for j in 0..nl {
                rhs[(i, 1 + j)] = C64::new(self.g[(j, i)], 0.0);
            }
        }
        let z = d
            .lu()
            .solve(&rhs)
            .unwrap_or_else(|| DMatrix::from_element(n, 1 + nl, C64::new(f64::NAN, 0.0)));
        let gc = self.g.map(|v| C64::new(v, 0.0));
        let oc = self.outputs.map(|v| C64::new(v, 0.0));
        let gz = &gc * &z;
        let oz = &oc * &z;
        let mut e = gz.column(0).into_owned();
        for i in 0..nl {
            e[i] += C64::new(self.s[i], 0.0);
        }
        HarmonicBlock {
            r: gz.columns(1, nl).into_owned(),
            e,
            y_input: oz.column(0).into_owned(),
            y_force: oz.columns(1, nl).into_owned(),
        }
    }
}
