//! The matrix exponential for the Floquet monodromy: scaling and squaring with the
//! [m/m] Padé approximants, m ∈ {3, 5, 7, 9, 13}, chosen from the 1-norm (Higham, "The
//! scaling and squaring method for the matrix exponential revisited", SIAM J. Matrix
//! Anal. Appl. 26(4), 2005, Algorithm 2.3: backward error below the unit round-off).
//!
//! nalgebra's `exp` (the 2009 refinement of the same method) spends most of its time on
//! exact norms of A⁴…A¹⁰ and on an unblocked LU with 2n right-hand sides; here the
//! products and the LU are faer's, and the degree comes from ‖A‖₁ alone (at most one
//! squaring more). Both are accurate to round-off; `tests` checks the two against each
//! other and against closed forms.

use crate::solve::{mul, mul_into, Lu};
use nalgebra::DMatrix;

/// θ_m: the largest ‖A‖₁ for which the [m/m] Padé approximant is accurate to the unit
/// round-off (Higham 2005, Table 2.3).
const THETA: [(usize, f64); 5] = [
    (3, 1.495585217958292e-2),
    (5, 2.539398330063230e-1),
    (7, 9.504178996162932e-1),
    (9, 2.097847961257068e0),
    (13, 5.371920351148152e0),
];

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
    let norm = a.column_iter().map(|c| c.lp_norm(1)).fold(0.0, f64::max);
    if norm == 0.0 {
        return Some(DMatrix::identity(n, n));
    }
    let (m, s) = match THETA[..4].iter().find(|(_, t)| norm <= *t) {
        Some(&(m, _)) => (m, 0),
        None => (13, (norm / THETA[4].1).log2().ceil().max(0.0) as i32),
    };
    let a = a * 2f64.powi(-s);
    let b = pade_coefficients(m);
    let a2 = mul(&a, &a);
    let (u_inner, v) = if m < 13 {
        // Powers A², A⁴, … up to A^(m−1): U = A Σ b_odd A^(j−1), V = Σ b_even A^j.
        let mut powers = vec![a2];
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
        (combine(&odd, b[1]), combine(&even, b[0]))
    } else {
        let a4 = mul(&a2, &a2);
        let a6 = mul(&a4, &a2);
        let hi_u = combine(&[(b[13], &a6), (b[11], &a4), (b[9], &a2)], 0.0);
        let lo_u = combine(&[(b[7], &a6), (b[5], &a4), (b[3], &a2)], b[1]);
        let hi_v = combine(&[(b[12], &a6), (b[10], &a4), (b[8], &a2)], 0.0);
        let lo_v = combine(&[(b[6], &a6), (b[4], &a4), (b[2], &a2)], b[0]);
        (mul(&a6, &hi_u) + lo_u, mul(&a6, &hi_v) + lo_v)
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
}
