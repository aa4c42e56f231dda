//! Summary statistics, rank correlations and Sobol indices (Saltelli design).

/// Statistics of one column over the finite values.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct ColumnStats {
    pub column: String,
    /// Finite values.
    pub n: usize,
    pub mean: f64,
    /// Sample standard deviation (n − 1).
    pub std: f64,
    pub min: f64,
    pub p5: f64,
    pub p50: f64,
    pub p95: f64,
    pub max: f64,
}

/// Percentile `q` in [0, 1] of sorted values (linear interpolation between order
/// statistics, numpy's default).
pub fn percentile(sorted: &[f64], q: f64) -> f64 {
    if sorted.is_empty() {
        return f64::NAN;
    }
    let h = q * (sorted.len() - 1) as f64;
    let lo = h.floor() as usize;
    let hi = (lo + 1).min(sorted.len() - 1);
    sorted[lo] + (h - lo as f64) * (sorted[hi] - sorted[lo])
}

pub fn mean_std(x: &[f64]) -> (f64, f64) {
    let n = x.len() as f64;
    if x.is_empty() {
        return (f64::NAN, f64::NAN);
    }
    let m = x.iter().sum::<f64>() / n;
    if x.len() < 2 {
        return (m, f64::NAN);
    }
    let v = x.iter().map(|v| (v - m) * (v - m)).sum::<f64>() / (n - 1.0);
    (m, v.sqrt())
}

pub fn column_stats(column: &str, values: &[f64]) -> ColumnStats {
    let mut v: Vec<f64> = values.iter().copied().filter(|x| x.is_finite()).collect();
    v.sort_by(f64::total_cmp);
    let (mean, std) = mean_std(&v);
    ColumnStats {
        column: column.to_string(),
        n: v.len(),
        mean,
        std,
        min: v.first().copied().unwrap_or(f64::NAN),
        p5: percentile(&v, 0.05),
        p50: percentile(&v, 0.5),
        p95: percentile(&v, 0.95),
        max: v.last().copied().unwrap_or(f64::NAN),
    }
}

/// Ranks (1-based, ties get their mean rank).
pub fn ranks(x: &[f64]) -> Vec<f64> {
    let mut idx: Vec<usize> = (0..x.len()).collect();
    idx.sort_by(|&a, &b| x[a].total_cmp(&x[b]));
    let mut r = vec![0.0; x.len()];
    let mut i = 0;
    while i < idx.len() {
        let mut j = i;
        while j + 1 < idx.len() && x[idx[j + 1]] == x[idx[i]] {
            j += 1;
        }
        let mean = (i + j) as f64 / 2.0 + 1.0;
        for k in i..=j {
            r[idx[k]] = mean;
        }
        i = j + 1;
    }
    r
}

pub fn pearson(x: &[f64], y: &[f64]) -> f64 {
    let (mx, _) = mean_std(x);
    let (my, _) = mean_std(y);
    let (mut sxy, mut sxx, mut syy) = (0.0, 0.0, 0.0);
    for (a, b) in x.iter().zip(y) {
        sxy += (a - mx) * (b - my);
        sxx += (a - mx) * (a - mx);
        syy += (b - my) * (b - my);
    }
    if sxx == 0.0 || syy == 0.0 {
        return f64::NAN;
    }
    sxy / (sxx * syy).sqrt()
}

/// Spearman's rank correlation over the pairs where both are finite.
pub fn spearman(x: &[f64], y: &[f64]) -> f64 {
    let (a, b): (Vec<f64>, Vec<f64>) = x
        .iter()
        .zip(y)
        .filter(|(a, b)| a.is_finite() && b.is_finite())
        .map(|(a, b)| (*a, *b))
        .unzip();
    if a.len() < 3 {
        return f64::NAN;
    }
    pearson(&ranks(&a), &ranks(&b))
}

/// First-order and total Sobol indices of one output.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct SobolIndices {
    pub first: Vec<f64>,
    pub total: Vec<f64>,
    /// Base samples used (blocks with every value finite).
    pub n: usize,
}

/// Sobol indices from a Saltelli design: `y` holds N blocks of d + 2 outputs (f(A_j),
/// f(B_j), f(AB_j^1) .. f(AB_j^d)). First order: Saltelli et al. (2010),
/// V_i = mean(f(B)(f(AB_i) − f(A))); total: Jansen, E_i = mean((f(A) − f(AB_i))²)/2;
/// both over the variance of f(A) and f(B) together. Blocks with a non-finite value are
/// left out.
pub fn sobol_indices(y: &[f64], d: usize) -> SobolIndices {
    let blocks: Vec<&[f64]> = y
        .chunks_exact(d + 2)
        .filter(|b| b.iter().all(|v| v.is_finite()))
        .collect();
    let n = blocks.len();
    if n < 2 {
        return SobolIndices {
            first: vec![f64::NAN; d],
            total: vec![f64::NAN; d],
            n,
        };
    }
    let ab: Vec<f64> = blocks.iter().flat_map(|b| [b[0], b[1]]).collect();
    let (_, s) = mean_std(&ab);
    let var = s * s;
    let mut first = vec![0.0; d];
    let mut total = vec![0.0; d];
    for b in &blocks {
        let (fa, fb) = (b[0], b[1]);
        for i in 0..d {
            let fi = b[2 + i];
            first[i] += fb * (fi - fa);
            total[i] += 0.5 * (fa - fi) * (fa - fi);
        }
    }
    for i in 0..d {
        first[i] /= n as f64 * var;
        total[i] /= n as f64 * var;
    }
    SobolIndices { first, total, n }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::design::{Design, DesignKind, Dist};

    #[test]
    fn percentiles_and_ranks() {
        let v = [1.0, 2.0, 3.0, 4.0, 5.0];
        assert_eq!(percentile(&v, 0.5), 3.0);
        assert_eq!(percentile(&v, 0.05), 1.2);
        assert_eq!(ranks(&[3.0, 1.0, 3.0, 2.0]), vec![3.5, 1.0, 3.5, 2.0]);
        assert!((spearman(&[1.0, 2.0, 3.0, 4.0], &[1.0, 8.0, 27.0, 64.0]) - 1.0).abs() < 1e-15);
        assert!((spearman(&[1.0, 2.0, 3.0, 4.0], &[4.0, 3.0, 2.0, 1.0]) + 1.0).abs() < 1e-15);
    }

    /// The Ishigami function (a = 7, b = 0.1) on U(−π, π)³, whose indices are known
    /// analytically: S = (0.3139, 0.4424, 0), ST = (0.5576, 0.4424, 0.2437).
    #[test]
    fn sobol_indices_of_the_ishigami_function() {
        let pi = std::f64::consts::PI;
        let dists = vec![Dist::Uniform { lo: -pi, hi: pi }; 3];
        let n = 8192;
        let d = Design::new(DesignKind::Saltelli, 2026, n * 5, &dists);
        let y: Vec<f64> = (0..n * 5)
            .map(|i| {
                let u = d.point(i);
                let x: Vec<f64> = u.iter().zip(&dists).map(|(u, d)| d.quantile(*u)).collect();
                x[0].sin() + 7.0 * x[1].sin().powi(2) + 0.1 * x[2].powi(4) * x[0].sin()
            })
            .collect();
        let s = sobol_indices(&y, 3);
        let (s1, st) = ([0.3139, 0.4424, 0.0], [0.5576, 0.4424, 0.2437]);
        for i in 0..3 {
            assert!(
                (s.first[i] - s1[i]).abs() < 0.02,
                "S{}: {} vs {}",
                i + 1,
                s.first[i],
                s1[i]
            );
            assert!(
                (s.total[i] - st[i]).abs() < 0.02,
                "ST{}: {} vs {}",
                i + 1,
                s.total[i],
                st[i]
            );
        }
    }

    /// A linear model y = Σ c_i x_i with independent x_i: S_i = ST_i = c_i² σ_i² / Σ.
    #[test]
    fn sobol_indices_of_a_linear_model() {
        let dists = vec![
            Dist::Normal {
                mean: 0.0,
                std: 1.0,
                lo: f64::NEG_INFINITY,
                hi: f64::INFINITY,
            },
            Dist::Uniform { lo: 0.0, hi: 2.0 },
        ];
        let n = 4096;
        let d = Design::new(DesignKind::Saltelli, 1, n * 4, &dists);
        let y: Vec<f64> = (0..n * 4)
            .map(|i| {
                let u = d.point(i);
                2.0 * dists[0].quantile(u[0]) + 3.0 * dists[1].quantile(u[1])
            })
            .collect();
        let s = sobol_indices(&y, 2);
        // var: 4·1 and 9·(4/12) = 3 -> 4/7, 3/7.
        for (i, want) in [4.0 / 7.0, 3.0 / 7.0].into_iter().enumerate() {
            assert!((s.first[i] - want).abs() < 0.02, "S{i}: {}", s.first[i]);
            assert!((s.total[i] - want).abs() < 0.02, "ST{i}: {}", s.total[i]);
        }
    }
}
