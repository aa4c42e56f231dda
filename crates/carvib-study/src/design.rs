//! Designs (points in the unit cube, one per sample) and distributions (the unit cube to
//! parameter values by inverse CDFs).
//!
//! Every random number of a study comes from SplitMix64 of (study seed, sample index,
//! dimension): sample i gets the same point wherever and in whatever order it is computed.

/// The design of a study.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DesignKind {
    /// Independent uniforms per sample and dimension through the inverse CDFs.
    MonteCarlo,
    /// One point per stratum of every dimension (random permutations, jittered).
    LatinHypercube,
    /// Owen-scrambled Sobol sequence (sobol_burley), seeded by the study seed.
    Sobol,
    /// Saltelli's design for first-order and total Sobol indices: blocks of d + 2 samples
    /// (A_j, B_j, then A_j with column i from B_j for each parameter i) from a 2d-dimensional
    /// scrambled Sobol sequence.
    Saltelli,
    /// Every combination of the parameters' levels (the first parameter varies slowest).
    FullFactorial,
}

/// A distribution of a parameter (of a factor on the nominal value unless `absolute`).
#[derive(Debug, Clone, PartialEq)]
pub enum Dist {
    Uniform {
        lo: f64,
        hi: f64,
    },
    /// Normal, truncated to [lo, hi] (infinite bounds: not truncated).
    Normal {
        mean: f64,
        std: f64,
        lo: f64,
        hi: f64,
    },
    /// ln x ~ N(mu, sigma), truncated to [exp lo, exp hi] (bounds on ln x).
    LogNormal {
        mu: f64,
        sigma: f64,
        lo: f64,
        hi: f64,
    },
    /// Discrete, equally likely levels (full factorial; other designs pick one by u).
    Levels(Vec<f64>),
}

/// Standard normal CDF.
pub fn norm_cdf(x: f64) -> f64 {
    0.5 * libm::erfc(-x / std::f64::consts::SQRT_2)
}

/// Standard normal quantile: Acklam's rational approximation refined by one Halley step
/// on erfc (full double precision).
pub fn norm_quantile(p: f64) -> f64 {
    if p <= 0.0 {
        return f64::NEG_INFINITY;
    }
    if p >= 1.0 {
        return f64::INFINITY;
    }
    const A: [f64; 6] = [
        -3.969683028665376e1,
        2.209460984245205e2,
        -2.759285104469687e2,
        1.383_577_518_672_69e2,
        -3.066479806614716e1,
        2.506628277459239,
    ];
    const B: [f64; 5] = [
        -5.447609879822406e1,
        1.615858368580409e2,
        -1.556989798598866e2,
        6.680131188771972e1,
        -1.328068155288572e1,
    ];
    const C: [f64; 6] = [
        -7.784894002430293e-3,
        -3.223964580411365e-1,
        -2.400758277161838,
        -2.549732539343734,
        4.374664141464968,
        2.938163982698783,
    ];
    const D: [f64; 4] = [
        7.784695709041462e-3,
        3.224671290700398e-1,
        2.445134137142996,
        3.754408661907416,
    ];
    let pl = 0.02425;
    let x = if p < pl {
        let q = (-2.0 * p.ln()).sqrt();
        (((((C[0] * q + C[1]) * q + C[2]) * q + C[3]) * q + C[4]) * q + C[5])
            / ((((D[0] * q + D[1]) * q + D[2]) * q + D[3]) * q + 1.0)
    } else if p <= 1.0 - pl {
        let q = p - 0.5;
        let r = q * q;
        (((((A[0] * r + A[1]) * r + A[2]) * r + A[3]) * r + A[4]) * r + A[5]) * q
            / (((((B[0] * r + B[1]) * r + B[2]) * r + B[3]) * r + B[4]) * r + 1.0)
    } else {
        let q = (-2.0 * (1.0 - p).ln()).sqrt();
        -(((((C[0] * q + C[1]) * q + C[2]) * q + C[3]) * q + C[4]) * q + C[5])
            / ((((D[0] * q + D[1]) * q + D[2]) * q + D[3]) * q + 1.0)
    };
    // Halley step.
    let e = norm_cdf(x) - p;
    let u = e * (2.0 * std::f64::consts::PI).sqrt() * (x * x / 2.0).exp();
    x - u / (1.0 + x * u / 2.0)
}

impl Dist {
    /// Probability mass kept by the truncation (1 for untruncated distributions).
    pub fn truncated_mass(&self) -> f64 {
        match self {
            Dist::Normal { mean, std, lo, hi } => {
                norm_cdf((hi - mean) / std) - norm_cdf((lo - mean) / std)
            }
            Dist::LogNormal { mu, sigma, lo, hi } => {
                norm_cdf((hi - mu) / sigma) - norm_cdf((lo - mu) / sigma)
            }
            _ => 1.0,
        }
    }

    /// The value at probability `u` in (0, 1).
    pub fn quantile(&self, u: f64) -> f64 {
        let u = u.clamp(1e-15, 1.0 - 1e-15);
        let trunc = |mean: f64, std: f64, lo: f64, hi: f64| {
            let (a, b) = (norm_cdf((lo - mean) / std), norm_cdf((hi - mean) / std));
            let x = mean + std * norm_quantile(a + u * (b - a));
            x.clamp(lo, hi)
        };
        match self {
            Dist::Uniform { lo, hi } => lo + u * (hi - lo),
            Dist::Normal { mean, std, lo, hi } => trunc(*mean, *std, *lo, *hi),
            Dist::LogNormal { mu, sigma, lo, hi } => trunc(*mu, *sigma, *lo, *hi).exp(),
            Dist::Levels(l) => l[((u * l.len() as f64) as usize).min(l.len() - 1)],
        }
    }

    /// Mean and standard deviation (of the untruncated distribution for normal and
    /// log-normal ones; for reports).
    pub fn describe(&self) -> String {
        match self {
            Dist::Uniform { lo, hi } => format!("uniform [{lo}, {hi}]"),
            Dist::Normal { mean, std, lo, hi } => {
                let mut s = format!("normal {mean} ± {std}");
                if lo.is_finite() || hi.is_finite() {
                    s += &format!(", truncated to [{lo}, {hi}]");
                }
                s
            }
            Dist::LogNormal { mu, sigma, lo, hi } => {
                let mut s = format!("log-normal median {:.6}, sigma {sigma}", mu.exp());
                if lo.is_finite() || hi.is_finite() {
                    s += &format!(", truncated to [{}, {}]", lo.exp(), hi.exp());
                }
                s
            }
            Dist::Levels(l) => format!("levels {l:?}"),
        }
    }
}

/// SplitMix64's output function.
pub fn splitmix64(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// The derived seed of sample `i` of a study with seed `seed`.
pub fn sample_seed(seed: u64, i: u64) -> u64 {
    splitmix64(splitmix64(seed) ^ splitmix64(i.wrapping_add(0x5851_F42D_4C95_7F2D)))
}

/// A uniform in (0, 1) from (seed, stream): 53 random bits, never 0.
pub fn unit(seed: u64, stream: u64) -> f64 {
    let z = splitmix64(seed ^ splitmix64(stream.wrapping_mul(0xD1B5_4A32_D192_ED03)));
    ((z >> 11) as f64 + 0.5) * (1.0 / (1u64 << 53) as f64)
}

/// The design of a study: the unit-cube point and the parameter values of each sample.
#[derive(Debug, Clone)]
pub struct Design {
    pub kind: DesignKind,
    pub seed: u64,
    pub dims: usize,
    pub samples: usize,
    /// Latin hypercube: the stratum of each (sample, dimension), sample-major.
    lhs: Vec<u32>,
    /// Full factorial: level counts per dimension.
    levels: Vec<usize>,
}

impl Design {
    /// `samples` is the total count (Saltelli: N (d + 2)).
    pub fn new(kind: DesignKind, seed: u64, samples: usize, dists: &[Dist]) -> Design {
        let dims = dists.len();
        let mut lhs = Vec::new();
        if kind == DesignKind::LatinHypercube {
            lhs = vec![0u32; samples * dims];
            for d in 0..dims {
                // Fisher–Yates with the design's own stream per dimension.
                let mut perm: Vec<u32> = (0..samples as u32).collect();
                for k in (1..samples).rev() {
                    let r = splitmix64(
                        splitmix64(seed ^ 0x4C48_5300) ^ splitmix64((d as u64) << 40 | k as u64),
                    );
                    let j = (r % (k as u64 + 1)) as usize;
                    perm.swap(k, j);
                }
                for (i, p) in perm.into_iter().enumerate() {
                    lhs[i * dims + d] = p;
                }
            }
        }
        let levels = dists
            .iter()
            .map(|d| match d {
                Dist::Levels(l) => l.len(),
                _ => 1,
            })
            .collect();
        Design {
            kind,
            seed,
            dims,
            samples,
            lhs,
            levels,
        }
    }

    /// Sobol base samples of a Saltelli design (N).
    pub fn saltelli_base(&self) -> usize {
        self.samples / (self.dims + 2)
    }

    /// The point of sample `i` in the unit cube (one coordinate per parameter).
    pub fn point(&self, i: usize) -> Vec<f64> {
        let d = self.dims;
        let s = sample_seed(self.seed, i as u64);
        let sobol_seed = (splitmix64(self.seed ^ 0x50B0_1000) & 0xFFFF_FFFF) as u32;
        // A half-step shift keeps f32 Sobol coordinates off 0.
        let sob = |idx: usize, dim: usize| {
            (sobol_burley::sample(idx as u32, dim as u32, sobol_seed) as f64 + 0.5 / 16_777_216.0)
                .min(1.0 - 0.5 / 16_777_216.0)
        };
        match self.kind {
            DesignKind::MonteCarlo => (0..d).map(|j| unit(s, j as u64)).collect(),
            DesignKind::LatinHypercube => (0..d)
                .map(|j| (self.lhs[i * d + j] as f64 + unit(s, j as u64)) / self.samples as f64)
                .collect(),
            DesignKind::Sobol => (0..d).map(|j| sob(i, j)).collect(),
            DesignKind::Saltelli => {
                let (block, m) = (i / (d + 2), i % (d + 2));
                let a = |j: usize| sob(block, j);
                let b = |j: usize| sob(block, d + j);
                (0..d)
                    .map(|j| match m {
                        0 => a(j),
                        1 => b(j),
                        _ if m - 2 == j => b(j),
                        _ => a(j),
                    })
                    .collect()
            }
            DesignKind::FullFactorial => {
                // Mixed radix, first dimension slowest; the level's centre as u.
                let mut rest = i;
                let mut u = vec![0.0; d];
                for j in (0..d).rev() {
                    let n = self.levels[j];
                    u[j] = ((rest % n) as f64 + 0.5) / n as f64;
                    rest /= n;
                }
                u
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn normal_quantile_matches_known_values() {
        // Φ⁻¹ at a few probabilities (tables / mpmath).
        for (p, x) in [
            (0.5, 0.0),
            (0.975, 1.959963984540054),
            (0.841_344_746_068_543, 1.0),
            (0.001, -3.090232306167814),
            (1e-10, -6.361340902404056),
        ] {
            assert!(
                (norm_quantile(p) - x).abs() < 1e-12,
                "{p}: {}",
                norm_quantile(p)
            );
        }
        assert!((norm_cdf(1.959963984540054) - 0.975).abs() < 1e-15);
    }

    #[test]
    fn truncated_normal_stays_in_bounds_and_is_symmetric() {
        let d = Dist::Normal {
            mean: 1.0,
            std: 0.1,
            lo: 0.9,
            hi: 1.1,
        };
        assert!((d.quantile(0.5) - 1.0).abs() < 1e-14);
        for k in 1..100 {
            let x = d.quantile(k as f64 / 100.0);
            assert!((0.9..=1.1).contains(&x));
        }
        assert!((d.quantile(0.25) - 1.0 + (d.quantile(0.75) - 1.0)).abs() < 1e-12);
        let ln = Dist::LogNormal {
            mu: 0.0,
            sigma: 0.2,
            lo: f64::NEG_INFINITY,
            hi: f64::INFINITY,
        };
        assert!((ln.quantile(0.975) - (0.2f64 * 1.959963984540054).exp()).abs() < 1e-12);
    }

    #[test]
    fn sample_points_do_not_depend_on_the_order_of_evaluation() {
        let dists = vec![Dist::Uniform { lo: 0.0, hi: 1.0 }; 3];
        for kind in [
            DesignKind::MonteCarlo,
            DesignKind::LatinHypercube,
            DesignKind::Sobol,
            DesignKind::Saltelli,
        ] {
            let d = Design::new(kind, 7, 50, &dists);
            let fwd: Vec<Vec<f64>> = (0..50).map(|i| d.point(i)).collect();
            let d2 = Design::new(kind, 7, 50, &dists);
            for i in (0..50).rev() {
                assert_eq!(d2.point(i), fwd[i]);
            }
            let other = Design::new(kind, 8, 50, &dists);
            assert_ne!(other.point(3), fwd[3], "{kind:?}: the seed matters");
        }
    }

    #[test]
    fn latin_hypercube_has_one_point_per_stratum() {
        let dists = vec![Dist::Uniform { lo: 0.0, hi: 1.0 }; 4];
        let n = 37;
        let d = Design::new(DesignKind::LatinHypercube, 3, n, &dists);
        for j in 0..4 {
            let mut s: Vec<usize> = (0..n)
                .map(|i| (d.point(i)[j] * n as f64) as usize)
                .collect();
            s.sort();
            assert_eq!(s, (0..n).collect::<Vec<_>>());
        }
    }

    #[test]
    fn sobol_points_are_stratified_in_every_dimension_and_pair() {
        // A (0, m, s)-net property of the (scrambled) Sobol sequence: 2^m points have one
        // point per interval of length 2^-m in each dimension, and the first two
        // dimensions one per 2^-k x 2^-(m-k) box.
        let dists = vec![Dist::Uniform { lo: 0.0, hi: 1.0 }; 5];
        let d = Design::new(DesignKind::Sobol, 11, 256, &dists);
        let pts: Vec<Vec<f64>> = (0..256).map(|i| d.point(i)).collect();
        for j in 0..5 {
            let mut s: Vec<usize> = pts.iter().map(|p| (p[j] * 256.0) as usize).collect();
            s.sort();
            assert_eq!(s, (0..256).collect::<Vec<_>>(), "dimension {j}");
        }
        let mut boxes: Vec<usize> = pts
            .iter()
            .map(|p| (p[0] * 16.0) as usize * 16 + (p[1] * 16.0) as usize)
            .collect();
        boxes.sort();
        assert_eq!(boxes, (0..256).collect::<Vec<_>>());
    }

    #[test]
    fn full_factorial_visits_every_combination() {
        let dists = vec![
            Dist::Levels(vec![1.0, 2.0]),
            Dist::Levels(vec![10.0, 20.0, 30.0]),
        ];
        let d = Design::new(DesignKind::FullFactorial, 0, 6, &dists);
        let v: Vec<(f64, f64)> = (0..6)
            .map(|i| {
                let u = d.point(i);
                (dists[0].quantile(u[0]), dists[1].quantile(u[1]))
            })
            .collect();
        assert_eq!(
            v,
            vec![
                (1.0, 10.0),
                (1.0, 20.0),
                (1.0, 30.0),
                (2.0, 10.0),
                (2.0, 20.0),
                (2.0, 30.0)
            ]
        );
    }
}
