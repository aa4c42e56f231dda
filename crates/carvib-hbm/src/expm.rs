//! The matrix exponential for the Floquet monodromy: scaling and squaring with the
//! [m/m] Padé approximants (Al-Mohy & Higham, "A new scaling and squaring algorithm for
//! the matrix exponential", SIAM J. Matrix Anal. Appl. 31(3), 2009, Algorithm 5.1, with
//! exact norms of the powers): the scaling 2^s comes from `‖A^k‖^(1/k)`, k = 6…10, not from
//! ‖A‖₁. That matters here: a stiff spring ω² in the first-order form `[[0, I], [−ω², …]]`
//! has ‖A‖₁ ≈ ω² but ‖A^k‖^(1/k) ≈ ω; scaling by the 1-norm (Higham 2005) took 13–16
//! squarings per interval on the vehicle's stuck sliders instead of 0–3.
//!
//! It is the algorithm of nalgebra's `exp`, on faer's products and LU (nalgebra packs both
//! factors of every 54 × 54 product and solves with its unblocked LU); in the release
//! build the Floquet check of the vehicle costs ~10 % less with it (docs/performance.md).
//! `tests` checks it against nalgebra's and against closed forms.

use crate::solve::{mul, mul_into, Lu};
use nalgebra::DMatrix;

/// θ_m: the largest norm for which the [m/m] Padé approximant is accurate to the unit
/// round-off (Higham 2005, Table 2.3; θ_13 as in Al-Mohy & Higham 2009, Algorithm 5.1).
const THETA: [(usize, f64); 5] = [
    (3, 1.495585217958292e-2),
    (5, 2.539398330063230e-1),
    (7, 9.504178996162932e-1),
    (9, 2.097847961257068e0),
    (13, 4.25),
];

/// The largest column sum of |a| (nalgebra's `lp_norm(1)` takes a power per entry).
fn one_norm(a: &DMatrix<f64>) -> f64 {
    a.as_slice()
        .chunks_exact(a.nrows().max(1))
        .map(|c| c.iter().map(|v| v.abs()).sum::<f64>())
        .fold(0.0, f64::max)
}

/// Extra squarings ℓ that keep the [13/13] approximant's relative backward error below
/// the unit round-off for a non-normal `a` (Al-Mohy & Higham 2009, eq. (5.1)):
/// `α = |c_27|·‖|A|^27‖₁ / ‖A‖₁`, ℓ = ⌈log2(α/u)/26⌉⁺.
fn extra_squarings(a: &DMatrix<f64>) -> i32 {
    // ‖B^27‖₁ of the non-negative B = |A| is the largest entry of 1ᵀB^27: 27 products
    // of a row with B, column by column (four partial sums, so they vectorise).
    let n = a.nrows();
    let (mut v, mut w) = (vec![1.0; n], vec![0.0; n]);
    for _ in 0..27 {
        for (wc, col) in w.iter_mut().zip(a.as_slice().chunks_exact(n)) {
            let mut acc = [0.0; 4];
            let (head, tail) = col.split_at(n - n % 4);
            for (c4, v4) in head.chunks_exact(4).zip(v.chunks_exact(4)) {
                for l in 0..4 {
                    acc[l] += c4[l].abs() * v4[l];
                }
            }
            let rest: f64 = tail
                .iter()
                .zip(&v[n - n % 4..])
                .map(|(c, x)| c.abs() * x)
                .sum();
            *wc = acc.iter().sum::<f64>() + rest;
        }
        std::mem::swap(&mut v, &mut w);
    }
    let p = v.iter().cloned().fold(0.0, f64::max);
    if p == 0.0 {
        return 0;
    }
    // |c_27| = (13!)² / (26!·27!).
    let f = |n: u32| (1..=n).map(f64::from).product::<f64>();
    let c = f(13) * f(13) / (f(26) * f(27));
    let alpha = c * p / one_norm(a);
    ((alpha / 2f64.powi(-53)).log2() / 26.0).ceil().max(0.0) as i32
}

/// Coefficients b_0..b_m of the [m/m] Padé approximant of e^x (numerator Σ b_j x^j).
fn pade_coefficients(m: usize) -> &'static [f64] {
    match m {
        3 => &[120.0, 60.0, 12.0, 1.0],
        5 => &[30240.0, 15120.0, 3360.0, 420.0, 30.0, 1.0],
        7 => &[
            17297280.0, 8648640.0, 1995840.0, 277200.0, 25200.0, 1512.0, 56.0, 1.0,
        ],
        9 => &[
            17643225600.0,
            8821612800.0,
            2075673600.0,
            302702400.0,
            30270240.0,
            2162160.0,
            110880.0,
            3960.0,
            90.0,
            1.0,
        ],
        _ => &[
            64764752532480000.0,
            32382376266240000.0,
            7771770303897600.0,
            1187353796428800.0,
            129060195264000.0,
            10559470521600.0,
            670442572800.0,
            33522128640.0,
            1323241920.0,
            40840800.0,
            960960.0,
            16380.0,
            182.0,
            1.0,
        ],
    }
}

/// Σ c_i · M_i + c_I · I.
fn combine(terms: &[(f64, &DMatrix<f64>)], identity: f64) -> DMatrix<f64> {
    let n = terms[0].1.nrows();
    let mut out = DMatrix::zeros(n, n);
    for (c, m) in terms {
        for (o, v) in out.as_mut_slice().iter_mut().zip(m.as_slice()) {
            *o += c * v;
        }
    }
    for i in 0..n {
        out[(i, i)] += identity;
    }
    out
}

/// e^A (None: the Padé denominator is singular, i.e. A is not finite).
pub fn expm(a: &DMatrix<f64>) -> Option<DMatrix<f64>> {
    let n = a.nrows();
    if !a.iter().all(|v| v.is_finite()) {
        return None;
    }
    let norm = one_norm(a);
    if norm == 0.0 {
        return Some(DMatrix::identity(n, n));
    }
    let (a, u_inner, v, s) = if let Some(&(m, _)) = THETA[..4].iter().find(|(_, t)| norm <= *t) {
        // Small norm (‖A^k‖^(1/k) ≤ ‖A‖₁ ≤ θ_m): a low degree, no scaling. Powers A², A⁴,
        // … up to A^(m−1): U = A Σ b_odd A^(j−1), V = Σ b_even A^j.
        let b = pade_coefficients(m);
        let mut powers = vec![mul(a, a)];
        while 2 * (powers.len() + 1) < m {
            let next = mul(powers.last().unwrap(), &powers[0]);
            powers.push(next);
        }
        let odd: Vec<(f64, &DMatrix<f64>)> = powers
            .iter()
            .enumerate()
            .map(|(i, p)| (b[2 * i + 3], p))
            .collect();
        let even: Vec<(f64, &DMatrix<f64>)> = powers
            .iter()
            .enumerate()
            .map(|(i, p)| (b[2 * i + 2], p))
            .collect();
        (a.clone(), combine(&odd, b[1]), combine(&even, b[0]), 0)
    } else {
        let b = pade_coefficients(13);
        let a2 = mul(a, a);
        let a4 = mul(&a2, &a2);
        let a6 = mul(&a4, &a2);
        let d = |p: &DMatrix<f64>, k: f64| one_norm(p).powf(1.0 / k);
        let (d6, d8, d10) = (d(&a6, 6.0), d(&mul(&a4, &a4), 8.0), d(&mul(&a4, &a6), 10.0));
        let eta = d6.max(d8).min(d8.max(d10));
        let s_eta = (eta / THETA[4].1).log2().ceil().max(0.0) as i32;
        // The 1-norm scaling (Higham 2005, θ_13 = 5.37) is safe without the correction ℓ;
        // the η one needs it, and is taken when it still squares less.
        let s_norm = (norm / 5.371920351148152).log2().ceil().max(0.0) as i32;
        let s = if s_eta < s_norm {
            s_norm.min(s_eta + extra_squarings(&(a * 2f64.powi(-s_eta))))
        } else {
            s_norm
        };
        // The powers of 2^−s A.
        let (a, a2, a4, a6) = (
            a * 2f64.powi(-s),
            a2 * 2f64.powi(-2 * s),
            a4 * 2f64.powi(-4 * s),
            a6 * 2f64.powi(-6 * s),
        );
        let hi_u = combine(&[(b[13], &a6), (b[11], &a4), (b[9], &a2)], 0.0);
        let lo_u = combine(&[(b[7], &a6), (b[5], &a4), (b[3], &a2)], b[1]);
        let hi_v = combine(&[(b[12], &a6), (b[10], &a4), (b[8], &a2)], 0.0);
        let lo_v = combine(&[(b[6], &a6), (b[4], &a4), (b[2], &a2)], b[0]);
        let (u_inner, v) = (mul(&a6, &hi_u) + lo_u, mul(&a6, &hi_v) + lo_v);
        (a, u_inner, v, s)
    };
    let u = mul(&a, &u_inner);
    // (V − U) X = V + U.
    let mut x = &v + &u;
    if !Lu::new(&(v - u)).solve_in_place(&mut x) {
        return None;
    }
    let mut y = DMatrix::zeros(n, n);
    for _ in 0..s {
        mul_into(&mut y, &x, &x);
        std::mem::swap(&mut x, &mut y);
    }
    Some(x)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rotation_and_nilpotent_closed_forms() {
        // exp([[0, t], [−t, 0]]) = [[cos t, sin t], [−sin t, cos t]] at norms across all
        // degrees and many squarings; exp of a nilpotent Jordan block is its finite series.
        for t in [1e-3, 0.1, 0.9, 2.0, 5.0, 40.0, 1e3] {
            let a = DMatrix::from_row_slice(2, 2, &[0.0, t, -t, 0.0]);
            let e = expm(&a).unwrap();
            let want = DMatrix::from_row_slice(2, 2, &[t.cos(), t.sin(), -t.sin(), t.cos()]);
            // Error grows with the squarings as for any method: ~u·t.
            assert!((&e - &want).amax() < 1e-15 * (1.0 + t) * 8.0, "t {t}");
        }
        let j = DMatrix::from_row_slice(3, 3, &[0.0, 3.0, 0.0, 0.0, 0.0, 3.0, 0.0, 0.0, 0.0]);
        let want = DMatrix::from_row_slice(3, 3, &[1.0, 3.0, 4.5, 0.0, 1.0, 3.0, 0.0, 0.0, 1.0]);
        assert!((expm(&j).unwrap() - want).amax() < 1e-14);
    }

    #[test]
    fn agrees_with_nalgebra_on_damped_systems() {
        // First-order forms of stiff damped oscillators like the Floquet intervals', at
        // norms from below θ_3 to far above θ_13.
        let n = 6;
        for (i, h) in [1e-5, 1e-3, 2e-2, 0.1, 1.0].iter().enumerate() {
            let mut a = DMatrix::zeros(2 * n, 2 * n);
            for r in 0..n {
                a[(r, n + r)] = 1.0;
                for c in 0..n {
                    let kv = ((r * 5 + c * 3 + i) as f64 * 0.7).sin();
                    a[(n + r, c)] = -200.0 * kv - if r == c { 900.0 } else { 0.0 };
                    a[(n + r, n + c)] = -3.0 * kv.abs() - if r == c { 40.0 } else { 0.0 };
                }
            }
            let a = a * *h;
            let want = a.clone().exp();
            let got = expm(&a).unwrap();
            let err = (&got - &want).amax() / want.amax();
            assert!(err < 1e-12, "h {h}: {err:e}");
        }
        assert!(expm(&DMatrix::from_element(2, 2, f64::NAN)).is_none());
    }

    #[test]
    fn stiff_spring_scales_by_its_frequency_not_its_stiffness() {
        // [[0, h], [−ω² h, −2ζω h]]: ‖A‖₁ ≈ ω²h but the exponential is a rotation at ωh.
        // Against the closed form of the damped oscillator's transition matrix.
        let (w, z, h) = (3e4f64, 0.02f64, 1e-4f64);
        let a = DMatrix::from_row_slice(2, 2, &[0.0, h, -w * w * h, -2.0 * z * w * h]);
        let e = expm(&a).unwrap();
        let wd = w * (1.0 - z * z).sqrt();
        let (c, s, g) = ((wd * h).cos(), (wd * h).sin(), (-z * w * h).exp());
        let want = DMatrix::from_row_slice(
            2,
            2,
            &[
                g * (c + z * w / wd * s),
                g * s / wd,
                -g * w * w / wd * s,
                g * (c - z * w / wd * s),
            ],
        );
        for (i, (x, y)) in e.iter().zip(want.iter()).enumerate() {
            let scale = want.column(i / 2).amax().max(want.row(i % 2).amax());
            assert!((x - y).abs() < 1e-13 * scale, "{i}: {x} {y}");
        }
    }
}
