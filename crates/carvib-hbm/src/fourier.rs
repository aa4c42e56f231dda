//! Real Fourier basis of one period and the alternating frequency–time (AFT) transforms.
//!
//! A coordinate is `x(t) = a0 + Σ_{k=1..H} a_k cos kωt + b_k sin kωt`, stored as the
//! `2H+1` coefficients `[a0, a1, b1, …, aH, bH]`. The complex amplitude of harmonic k is
//! `X_k = a_k − i b_k` (so `x = Re Σ X_k e^{ikωt}`, the convention of the stepped-sine fit).
//!
//! The transforms are dense matrices (N × (2H+1)) rather than an FFT: N ≤ 1024 and
//! 2H+1 ≤ 101 here, and the Newton Jacobian needs exactly these matrices anyway.
//! Sampling N ≥ 2H+2 points makes the projection exact for the retained harmonics;
//! N ≫ 4H+1 is chosen for the friction elements so that the stick–slip instants are
//! resolved (see docs/harmonic-balance.md for the check).

use crate::solve::{product, view};
use nalgebra::DMatrix;
use std::f64::consts::PI;

#[derive(Debug, Clone)]
pub struct Fourier {
    /// Harmonics H.
    pub harmonics: usize,
    /// Time samples N per period.
    pub samples: usize,
    /// N × (2H+1): coefficient → sample.
    synth: Vec<f64>,
    /// N × (2H+1): coefficient → d/dθ sample (multiply by ω for d/dt).
    synth_d: Vec<f64>,
    /// (2H+1) × N: sample → coefficient (exact inverse on the retained harmonics).
    project: Vec<f64>,
    /// `[T; T']` (2N × (2H+1)) and the projection P ((2H+1) × N) as matrices, for the
    /// transforms of all coordinates at once (one matrix product each).
    synth_stack: DMatrix<f64>,
    project_m: DMatrix<f64>,
    /// (4H+1) × N: the discrete Fourier sums `[1, cos pθ_n, sin pθ_n]/N`, p = 1..2H, of a
    /// tangent, from which its Jacobian block is assembled ([`Fourier::local_blocks`]).
    dft: DMatrix<f64>,
}

impl Fourier {
    /// Basis with `harmonics` harmonics on `samples` points per period.
    ///
    /// Panics when `samples < 2·harmonics + 2` (the projection would alias).
    pub fn new(harmonics: usize, samples: usize) -> Fourier {
        assert!(
            samples >= 2 * harmonics + 2,
            "AFT: {samples} samples cannot carry {harmonics} harmonics"
        );
        let m = 2 * harmonics + 1;
        let mut synth = vec![0.0; samples * m];
        let mut synth_d = vec![0.0; samples * m];
        let mut project = vec![0.0; m * samples];
        for n in 0..samples {
            let th = 2.0 * PI * n as f64 / samples as f64;
            synth[n * m] = 1.0;
            project[n] = 1.0 / samples as f64;
            for k in 1..=harmonics {
                let (s, c) = (k as f64 * th).sin_cos();
                synth[n * m + 2 * k - 1] = c;
                synth[n * m + 2 * k] = s;
                synth_d[n * m + 2 * k - 1] = -(k as f64) * s;
                synth_d[n * m + 2 * k] = k as f64 * c;
                project[(2 * k - 1) * samples + n] = 2.0 * c / samples as f64;
                project[2 * k * samples + n] = 2.0 * s / samples as f64;
            }
        }
        let synth_stack = DMatrix::from_fn(2 * samples, m, |r, j| {
            if r < samples {
                synth[r * m + j]
            } else {
                synth_d[(r - samples) * m + j]
            }
        });
        let project_m = DMatrix::from_row_slice(m, samples, &project);
        let dft = DMatrix::from_fn(4 * harmonics + 1, samples, |r, n| {
            let th = 2.0 * PI * n as f64 / samples as f64;
            let p = r.div_ceil(2) as f64;
            let v = match r {
                0 => 1.0,
                _ if r % 2 == 1 => (p * th).cos(),
                _ => (p * th).sin(),
            };
            v / samples as f64
        });
        Fourier {
            harmonics,
            samples,
            synth,
            synth_d,
            project,
            synth_stack,
            project_m,
            dft,
        }
    }

    /// Coefficients per coordinate: 2H+1.
    pub fn width(&self) -> usize {
        2 * self.harmonics + 1
    }

    /// Time samples of `coef` (and of its time derivative at frequency `omega`).
    pub fn to_time(&self, coef: &[f64], omega: f64, x: &mut [f64], xd: &mut [f64]) {
        let m = self.width();
        for n in 0..self.samples {
            let row = &self.synth[n * m..(n + 1) * m];
            let rowd = &self.synth_d[n * m..(n + 1) * m];
            let mut s = 0.0;
            let mut sd = 0.0;
            for j in 0..m {
                s += row[j] * coef[j];
                sd += rowd[j] * coef[j];
            }
            x[n] = s;
            xd[n] = omega * sd;
        }
    }

    /// Time samples of several coordinates at once: `coef` holds their coefficients one
    /// coordinate after the other (2H+1 each); column i of `out` (2N × count) becomes
    /// `[x_i(t_n); ẋ_i(t_n)]` at frequency `omega`. One matrix product `[T; T']·C`.
    pub fn to_time_all(&self, coef: &[f64], omega: f64, out: &mut DMatrix<f64>) {
        let (m, nt) = (self.width(), self.samples);
        let c = faer::MatRef::from_column_major_slice(coef, m, coef.len() / m);
        product(out, view(&self.synth_stack), c);
        for col in out.as_mut_slice().chunks_exact_mut(2 * nt) {
            for v in &mut col[nt..] {
                *v *= omega;
            }
        }
    }

    /// Fourier coefficients of several sampled signals at once: column i of `samples`
    /// (N × count) to column i of `out` ((2H+1) × count). One matrix product `P·F`.
    pub fn to_coefficients_all(&self, samples: &DMatrix<f64>, out: &mut DMatrix<f64>) {
        product(out, view(&self.project_m), view(samples));
    }

    /// The Jacobian blocks `∂F/∂X = P·diag(κ)·T + P·diag(γ)·T'` of elements whose force
    /// sample n depends on x_n and ẋ_n alone (κ = ∂f/∂x, γ = ω ∂f/∂ẋ): `tangents` holds
    /// κ and γ of each element as columns 2r, 2r + 1 (N × 2·count).
    ///
    /// Entry (j, l) of P·diag(κ)·T is `w_j Σ_n κ_n φ_j(θ_n) φ_l(θ_n)/N`, and every
    /// product of two basis functions is a sum of two (cos a cos b = (cos(a−b) +
    /// cos(a+b))/2, …), each a harmonic p = |a ± b| ≤ 2H. So the discrete Fourier sums of
    /// κ and γ at p = 0..2H ((4H+1)·N operations) give the whole block as a Toeplitz part
    /// (a − b) plus a Hankel part (a + b), instead of the (2H+1)²·N of the product; the
    /// identity holds sample by sample, so the two agree to round-off for any N. T' = T·D
    /// (D: d/dθ on the coefficients), so the γ block is the κ block of γ times D.
    pub fn local_blocks(&self, tangents: &DMatrix<f64>) -> Vec<DMatrix<f64>> {
        let mut sums = DMatrix::zeros(0, 0);
        product(&mut sums, view(&self.dft), view(tangents));
        (0..tangents.ncols() / 2)
            .map(|r| {
                let mut b = self.toeplitz_hankel(sums.column(2 * r).as_slice());
                let g = self.toeplitz_hankel(sums.column(2 * r + 1).as_slice());
                for k in 1..=self.harmonics {
                    let kf = k as f64;
                    for j in 0..self.width() {
                        // d/dθ: cos kθ → −k sin kθ, sin kθ → k cos kθ.
                        b[(j, 2 * k - 1)] -= kf * g[(j, 2 * k)];
                        b[(j, 2 * k)] += kf * g[(j, 2 * k - 1)];
                    }
                }
                b
            })
            .collect()
    }

    /// `P·diag(κ)·T` from the discrete Fourier sums `d = [C_0, C_1, S_1, …, C_2H, S_2H]`
    /// of κ (C_p = Σ κ_n cos pθ_n / N, S_p likewise).
    fn toeplitz_hankel(&self, d: &[f64]) -> DMatrix<f64> {
        let (h, m) = (self.harmonics, self.width());
        let c = |p: usize| if p == 0 { d[0] } else { d[2 * p - 1] };
        // S_p for p of either sign (S_−p = −S_p).
        let s = |p: isize| match p.cmp(&0) {
            std::cmp::Ordering::Equal => 0.0,
            std::cmp::Ordering::Greater => d[2 * p as usize],
            std::cmp::Ordering::Less => -d[2 * (-p) as usize],
        };
        let mut b = DMatrix::zeros(m, m);
        b[(0, 0)] = c(0);
        for a in 1..=h {
            // Row 0 (weight 1) and column 0 (rows weighted 2).
            b[(0, 2 * a - 1)] = c(a);
            b[(0, 2 * a)] = s(a as isize);
            b[(2 * a - 1, 0)] = 2.0 * c(a);
            b[(2 * a, 0)] = 2.0 * s(a as isize);
            for l in 1..=h {
                let (dif, sum) = (a.abs_diff(l), a + l);
                let sd = s(a as isize - l as isize);
                let ss = s(sum as isize);
                b[(2 * a - 1, 2 * l - 1)] = c(dif) + c(sum);
                b[(2 * a - 1, 2 * l)] = ss - sd;
                b[(2 * a, 2 * l - 1)] = ss + sd;
                b[(2 * a, 2 * l)] = c(dif) - c(sum);
            }
        }
        b
    }

    /// Fourier coefficients of a sampled periodic signal.
    pub fn to_coefficients(&self, f: &[f64], coef: &mut [f64]) {
        for (j, c) in coef.iter_mut().enumerate() {
            let row = &self.project[j * self.samples..(j + 1) * self.samples];
            *c = row.iter().zip(f).map(|(p, v)| p * v).sum();
        }
    }

    /// The synthesis rows T_n one after the other (N × (2H+1), row-major).
    pub fn synth_rows(&self) -> &[f64] {
        &self.synth
    }

    /// Synthesis row n (coefficient → sample n).
    pub fn synth_row(&self, n: usize) -> &[f64] {
        let m = self.width();
        &self.synth[n * m..(n + 1) * m]
    }

    /// Derivative synthesis row n (per unit ω).
    pub fn synth_d_row(&self, n: usize) -> &[f64] {
        let m = self.width();
        &self.synth_d[n * m..(n + 1) * m]
    }

    /// Projection weight of sample n on coefficient j.
    pub fn project_at(&self, j: usize, n: usize) -> f64 {
        self.project[j * self.samples + n]
    }

    /// The projection as a (2H+1) × N matrix.
    pub fn projection_matrix(&self) -> &DMatrix<f64> {
        &self.project_m
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trip_is_exact_on_the_retained_harmonics() {
        let f = Fourier::new(5, 16);
        let coef: Vec<f64> = (0..11).map(|j| (j as f64 * 0.7).sin() + 0.1).collect();
        let (mut x, mut xd) = (vec![0.0; 16], vec![0.0; 16]);
        f.to_time(&coef, 2.0, &mut x, &mut xd);
        let mut back = vec![0.0; 11];
        f.to_coefficients(&x, &mut back);
        for (a, b) in coef.iter().zip(&back) {
            assert!((a - b).abs() < 1e-13, "{a} {b}");
        }
        // d/dt of a1 cos ωt + b1 sin ωt at t = 0 is ω b1.
        let want: f64 = (1..=5).map(|k| 2.0 * k as f64 * coef[2 * k]).sum();
        assert!((xd[0] - want).abs() < 1e-12);
    }

    /// A deterministic pseudo-random sequence in (−1, 1) (no rand dependency).
    fn noise(seed: u64, n: usize) -> Vec<f64> {
        let mut z = seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1;
        (0..n)
            .map(|_| {
                z ^= z << 13;
                z ^= z >> 7;
                z ^= z << 17;
                (z >> 11) as f64 / (1u64 << 52) as f64 - 1.0
            })
            .collect()
    }

    #[test]
    fn transforms_of_all_coordinates_equal_the_one_by_one_ones() {
        let (h, nt, count) = (7, 40, 6);
        let f = Fourier::new(h, nt);
        let m = f.width();
        let coef = noise(1, m * count);
        let mut all = DMatrix::zeros(0, 0);
        f.to_time_all(&coef, 1.7, &mut all);
        let mut fsamp = DMatrix::zeros(nt, count);
        for i in 0..count {
            let (mut x, mut xd) = (vec![0.0; nt], vec![0.0; nt]);
            f.to_time(&coef[i * m..(i + 1) * m], 1.7, &mut x, &mut xd);
            for n in 0..nt {
                assert!((all[(n, i)] - x[n]).abs() < 1e-14, "x {n} {i}");
                assert!((all[(nt + n, i)] - xd[n]).abs() < 1e-13, "xd {n} {i}");
            }
            fsamp
                .column_mut(i)
                .copy_from_slice(&noise(10 + i as u64, nt));
        }
        let mut back = DMatrix::zeros(0, 0);
        f.to_coefficients_all(&fsamp, &mut back);
        for i in 0..count {
            let mut c = vec![0.0; m];
            f.to_coefficients(fsamp.column(i).as_slice(), &mut c);
            for j in 0..m {
                assert!((back[(j, i)] - c[j]).abs() < 1e-15, "{j} {i}");
            }
        }
    }

    #[test]
    fn local_blocks_equal_the_projection_of_the_sampled_tangent() {
        // P·(diag(κ) T + diag(γ) T') formed explicitly, against the Toeplitz + Hankel
        // assembly from the discrete Fourier sums, on random tangents; N = 2H + 2 (the
        // fewest samples, harmonics a + b up to 2H alias there: the identity is per
        // sample, so it holds anyway) and N ≫ 4H.
        for (h, nt) in [(4, 10), (5, 64), (15, 256)] {
            let f = Fourier::new(h, nt);
            let m = f.width();
            let mut tangents = DMatrix::zeros(nt, 4);
            for c in 0..4 {
                tangents
                    .column_mut(c)
                    .copy_from_slice(&noise(c as u64 + 3, nt));
            }
            let blocks = f.local_blocks(&tangents);
            let (t, td) = (
                f.synth_stack.rows(0, nt).into_owned(),
                f.synth_stack.rows(nt, nt).into_owned(),
            );
            for (r, blk) in blocks.iter().enumerate() {
                let mut w = DMatrix::zeros(nt, m);
                for n in 0..nt {
                    for l in 0..m {
                        w[(n, l)] = tangents[(n, 2 * r)] * t[(n, l)]
                            + tangents[(n, 2 * r + 1)] * td[(n, l)];
                    }
                }
                let want = f.projection_matrix() * w;
                let err = (blk - &want).amax() / want.amax();
                assert!(err < 1e-13, "H {h} N {nt} element {r}: {err:e}");
            }
        }
    }
}
