//! Multisine excitation and the robust BLA: exact on a linear system (no leakage), noise
//! variance matching the added noise, nonlinear distortion separated from noise.
use carvib_signal::multisine::*;
use carvib_signal::Complex64;
use std::f64::consts::PI;

const FS: f64 = 1000.0;

/// A lightly damped resonator (10 Hz, ζ 2 %) as a digital biquad (bilinear, prewarped):
/// its exact frequency response is known on every line.
struct Resonator {
    b: [f64; 3],
    a: [f64; 2],
}

impl Resonator {
    fn new() -> Self {
        let (f0, z) = (10.0, 0.02);
        let w0 = 2.0 * PI * f0;
        let k = w0 / (w0 / (2.0 * FS)).tan();
        // H(s) = w0² / (s² + 2 z w0 s + w0²), s = k (1 − q)/(1 + q)
        let (a0, a1, a2) = (
            k * k + 2.0 * z * w0 * k + w0 * w0,
            2.0 * (w0 * w0 - k * k),
            k * k - 2.0 * z * w0 * k + w0 * w0,
        );
        let g = w0 * w0;
        Resonator {
            b: [g / a0, 2.0 * g / a0, g / a0],
            a: [a1 / a0, a2 / a0],
        }
    }
    fn run(&self, x: &[f64]) -> Vec<f64> {
        let (mut x1, mut x2, mut y1, mut y2) = (0.0, 0.0, 0.0, 0.0);
        x.iter()
            .map(|&v| {
                let y = self.b[0] * v + self.b[1] * x1 + self.b[2] * x2
                    - self.a[0] * y1
                    - self.a[1] * y2;
                (x2, x1, y2, y1) = (x1, v, y1, y);
                y
            })
            .collect()
    }
    fn response(&self, f: f64) -> Complex64 {
        let q = Complex64::from_polar(1.0, -2.0 * PI * f / FS);
        (self.b[0] + self.b[1] * q + self.b[2] * q * q) / (1.0 + self.a[0] * q + self.a[1] * q * q)
    }
}

fn opts(m: usize, p: usize, phases: Phases) -> MultisineOptions {
    MultisineOptions {
        f_lo_hz: 1.0,
        f_hi_hz: 40.0,
        resolution_hz: 0.5,
        rms: 1.0,
        phases,
        realisations: m,
        periods: p,
        seed: 3,
    }
}

/// Runs `sys` over `transient + p` periods of each realisation and keeps the steady ones.
fn records(
    o: &MultisineOptions,
    sys: &dyn Fn(&[f64]) -> Vec<f64>,
) -> (usize, Vec<usize>, Vec<Vec<f64>>, Vec<Vec<f64>>) {
    let n = period_samples(FS, o.resolution_hz).unwrap();
    let lines = excited_lines(o, FS, n);
    let (mut xs, mut ys) = (Vec::new(), Vec::new());
    for m in 0..o.realisations {
        let period = multisine_period(o, FS, m).unwrap();
        let total = 10 + o.periods;
        let x: Vec<f64> = (0..total * n).map(|i| period[i % n]).collect();
        let y = sys(&x);
        let p0 = first_steady_period(&[&y], n, 1e-8).expect("steady");
        assert!(p0 >= 1 && p0 + o.periods <= total, "transient periods {p0}");
        xs.push(x[p0 * n..(p0 + o.periods) * n].to_vec());
        ys.push(y[p0 * n..(p0 + o.periods) * n].to_vec());
    }
    (n, lines, xs, ys)
}

#[test]
fn period_rms_band_and_crest_factor() {
    let o = opts(1, 1, Phases::Random);
    let x = multisine_period(&o, FS, 0).unwrap();
    assert_eq!(x.len(), 2000);
    let rms = (x.iter().map(|v| v * v).sum::<f64>() / x.len() as f64).sqrt();
    assert!((rms - 1.0).abs() < 1e-12);
    let s = multisine_period(&opts(1, 1, Phases::Schroeder), FS, 0).unwrap();
    assert!(
        crest_factor(&s) < 2.0,
        "Schroeder crest {}",
        crest_factor(&s)
    );
    assert!(crest_factor(&x) > crest_factor(&s));
    // Only the band's lines carry power.
    let n = x.len();
    let lines = excited_lines(&o, FS, n);
    assert_eq!(lines.first(), Some(&2));
    assert_eq!(lines.last(), Some(&80));
    // Realisations differ, the same seed reproduces.
    assert_ne!(multisine_period(&o, FS, 1).unwrap(), x);
    assert_eq!(multisine_period(&o, FS, 0).unwrap(), x);
    assert!(
        period_samples(FS, 0.3).is_err(),
        "1000/0.3 is not a whole number of samples"
    );
}

#[test]
fn bla_of_a_linear_system_is_exact_and_noise_free() {
    let r = Resonator::new();
    let o = opts(4, 2, Phases::Random);
    let (n, lines, xs, ys) = records(&o, &|x| r.run(x));
    let input: Vec<&[f64]> = xs.iter().map(|v| v.as_slice()).collect();
    let outputs: Vec<Vec<&[f64]>> = ys.iter().map(|v| vec![v.as_slice()]).collect();
    let bla = robust_bla(&input, &outputs, n, &lines).unwrap();
    let df = FS / n as f64;
    let mut worst: f64 = 0.0;
    for (l, &k) in lines.iter().enumerate() {
        let exact = r.response(k as f64 * df);
        worst = worst.max((bla[0].bla[l] - exact).norm() / exact.norm());
        assert!(bla[0].total_variance[l] < 1e-12 * exact.norm_sqr());
    }
    // No window, no leakage: the steady-state DFT ratio is the response to rounding.
    assert!(worst < 1e-6, "worst relative error {worst:e}");
    let set = bla_frf_set(&bla, &["y"], "1", &lines, FS, n, 4);
    assert_eq!(set.channels[0].frequency_hz.len(), lines.len());
    assert!(set.channels[0].noise_variance.is_some());
}

#[test]
fn noise_variance_estimates_the_added_noise_and_distortion_is_separated() {
    use rand::SeedableRng;
    use rand_distr::{Distribution, Normal};
    let r = Resonator::new();
    // (a) Linear system with output noise: total variance ≈ noise variance.
    let sigma = 0.01;
    let noisy = |x: &[f64]| {
        let mut rng = rand::rngs::StdRng::seed_from_u64(x.len() as u64 + (x[7] * 1e9) as u64);
        let nd = Normal::new(0.0, sigma).unwrap();
        r.run(x)
            .into_iter()
            .map(|y| y + nd.sample(&mut rng))
            .collect::<Vec<f64>>()
    };
    let o = opts(8, 6, Phases::Random);
    let n = period_samples(FS, o.resolution_hz).unwrap();
    let lines = excited_lines(&o, FS, n);
    let (mut xs, mut ys) = (Vec::new(), Vec::new());
    for m in 0..o.realisations {
        let period = multisine_period(&o, FS, m).unwrap();
        let x: Vec<f64> = (0..(4 + o.periods) * n).map(|i| period[i % n]).collect();
        let y = noisy(&x);
        xs.push(x[4 * n..].to_vec());
        ys.push(y[4 * n..].to_vec());
    }
    let input: Vec<&[f64]> = xs.iter().map(|v| v.as_slice()).collect();
    let outputs: Vec<Vec<&[f64]>> = ys.iter().map(|v| vec![v.as_slice()]).collect();
    let b = &robust_bla(&input, &outputs, n, &lines).unwrap()[0];
    let ratio: f64 = b
        .total_variance
        .iter()
        .zip(&b.noise_variance)
        .map(|(t, v)| t / v)
        .sum::<f64>()
        / lines.len() as f64;
    assert!(
        (ratio - 1.0).abs() < 0.25,
        "linear + noise: total/noise = {ratio}"
    );
    // Expected noise variance of the BLA: σ²·(n/2)/(|X|²·M·P) with |X|² the line power of
    // the DFT (flat amplitude: n²·rms²/(2K) per line).
    let k = lines.len() as f64;
    let x_line = (n as f64).powi(2) / (2.0 * k);
    let expect = sigma * sigma * n as f64 / x_line / (o.realisations * o.periods) as f64;
    let mean_noise = b.noise_variance.iter().sum::<f64>() / k;
    assert!(
        (mean_noise / expect - 1.0).abs() < 0.25,
        "noise variance {mean_noise:e} vs {expect:e}"
    );
    // (b) A cubic nonlinearity, no noise: distortion variance ≫ noise variance (≈ 0).
    let cubic = |x: &[f64]| {
        r.run(x)
            .into_iter()
            .map(|y| y + 0.3 * y * y * y)
            .collect::<Vec<f64>>()
    };
    let o = opts(8, 2, Phases::Random);
    let (n, lines, xs, ys) = records(&o, &cubic);
    let input: Vec<&[f64]> = xs.iter().map(|v| v.as_slice()).collect();
    let outputs: Vec<Vec<&[f64]>> = ys.iter().map(|v| vec![v.as_slice()]).collect();
    let b = &robust_bla(&input, &outputs, n, &lines).unwrap()[0];
    let nl: f64 = b.distortion_variance().iter().sum();
    let nv: f64 = b.noise_variance.iter().sum();
    assert!(
        nl > 1e6 * nv.max(1e-300),
        "distortion {nl:e} vs noise {nv:e}"
    );
    assert!(nl > 0.0);
}
