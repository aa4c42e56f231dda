//! Periodic random-phase multisines and their FRF estimation: the best linear approximation
//! (BLA) of a possibly nonlinear system with separate noise and nonlinear-distortion
//! variances (Pintelon & Schoukens, *System Identification: A Frequency Domain Approach*,
//! 2nd ed., Wiley 2012, ch. 3–4: the "robust" method with M realisations × P periods).
//!
//! A multisine with period T = 1/resolution excites only the DFT lines k·(1/T) inside the
//! band; the DFT of a whole steady period has no leakage, so no window is needed and one
//! period of a linear noise-free system gives its exact FRF on those lines.

use crate::{Complex64, Error, FrfChannel, FrfSet, Result};
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};
use realfft::RealFftPlanner;
use std::f64::consts::PI;

/// Phases of the excited lines.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Phases {
    /// Independent uniform phases per line and realisation (the robust method's choice).
    Random,
    /// Schroeder phases φ_k = −k(k−1)π/K: a low crest factor, one deterministic signal.
    Schroeder,
}

/// A multisine: band, line spacing (1/period), RMS, phases, realisations × periods.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct MultisineOptions {
    pub f_lo_hz: f64,
    pub f_hi_hz: f64,
    /// Line spacing = 1/period [Hz]; fs/resolution must be a whole number of samples.
    pub resolution_hz: f64,
    /// RMS of each realisation (flat amplitude spectrum).
    pub rms: f64,
    pub phases: Phases,
    /// Realisations M (independent random phases) and periods P per realisation.
    pub realisations: usize,
    pub periods: usize,
    pub seed: u64,
}

/// Samples per period at `fs`, or an error if `fs/resolution` is not a whole number.
pub fn period_samples(fs: f64, resolution_hz: f64) -> Result<usize> {
    if !(fs > 0.0 && fs.is_finite()) {
        return Err(Error::parameter("fs (Hz)", fs, "finite and > 0"));
    }
    if !(resolution_hz > 0.0 && resolution_hz.is_finite()) {
        return Err(Error::parameter(
            "resolution (Hz)",
            resolution_hz,
            "finite and > 0",
        ));
    }
    let n = fs / resolution_hz;
    if (n - n.round()).abs() > 1e-6 * n || n.round() < 4.0 || n > 1e8 {
        return Err(Error::parameter(
            "fs/resolution",
            n,
            "a whole number of samples per period (4 .. 1e8)",
        ));
    }
    Ok(n.round() as usize)
}

/// Excited DFT lines k (of an `n`-sample period at `fs`) inside the band; DC excluded.
pub fn excited_lines(o: &MultisineOptions, fs: f64, n: usize) -> Vec<usize> {
    let df = fs / n as f64;
    (1..n.div_ceil(2))
        .filter(|&k| {
            let f = k as f64 * df;
            f >= o.f_lo_hz - 1e-9 && f <= o.f_hi_hz + 1e-9
        })
        .collect()
}

/// One period of realisation `m` sampled at `fs` (RMS exactly `o.rms`).
pub fn multisine_period(o: &MultisineOptions, fs: f64, m: usize) -> Result<Vec<f64>> {
    multisine_period_shaped(o, fs, m, &[])
}

/// Relative amplitude at `f` of a shape given as breakpoints `[f, a]` (increasing f,
/// a > 0), linear between them, held beyond the ends; 1 for an empty shape.
pub fn shape_at(shape: &[[f64; 2]], f: f64) -> f64 {
    match shape {
        [] => 1.0,
        [p] => p[1],
        _ => {
            let i = shape.partition_point(|p| p[0] <= f);
            if i == 0 {
                return shape[0][1];
            }
            if i >= shape.len() {
                return shape[shape.len() - 1][1];
            }
            let (a, b) = (shape[i - 1], shape[i]);
            a[1] + (b[1] - a[1]) * (f - a[0]) / (b[0] - a[0])
        }
    }
}

/// [`multisine_period`] with a shaped amplitude spectrum: line k has the relative
/// amplitude `shape_at(shape, f_k)` (the phases are those of the flat multisine of the
/// same seed and realisation); RMS exactly `o.rms`.
pub fn multisine_period_shaped(
    o: &MultisineOptions,
    fs: f64,
    m: usize,
    shape: &[[f64; 2]],
) -> Result<Vec<f64>> {
    if shape
        .iter()
        .any(|p| !(p[1] > 0.0 && p[1].is_finite() && p[0].is_finite()))
        || shape.windows(2).any(|w| !(w[1][0] > w[0][0]))
    {
        return Err(Error::Malformed {
            what: "amplitude shape".into(),
            expected: "[f, a] pairs with increasing f and a > 0",
        });
    }
    if !(o.f_hi_hz > o.f_lo_hz && o.f_lo_hz >= 0.0 && o.f_hi_hz <= fs / 2.0) {
        return Err(Error::Band {
            lo: o.f_lo_hz,
            hi: o.f_hi_hz,
            max: fs / 2.0,
            unit: "Hz",
        });
    }
    if !(o.rms > 0.0 && o.rms.is_finite()) {
        return Err(Error::parameter("rms", o.rms, "finite and > 0"));
    }
    let n = period_samples(fs, o.resolution_hz)?;
    let lines = excited_lines(o, fs, n);
    if lines.is_empty() {
        return Err(Error::NoLineInBand {
            what: "DFT",
            lo: o.f_lo_hz,
            hi: o.f_hi_hz,
            spacing: fs / n as f64,
            unit: "Hz",
            remedy: "use a finer resolution",
        });
    }
    // One generator per realisation, so realisation m does not depend on M.
    let mut rng = StdRng::seed_from_u64(o.seed ^ (m as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15));
    let kk = lines.len() as f64;
    let mut planner = RealFftPlanner::<f64>::new();
    let ifft = planner.plan_fft_inverse(n);
    let mut spec = ifft.make_input_vec();
    for (i, &k) in lines.iter().enumerate() {
        let phi = match o.phases {
            Phases::Random => rng.random::<f64>() * 2.0 * PI,
            Phases::Schroeder => {
                let j = (i + 1) as f64;
                -j * (j - 1.0) * PI / kk
            }
        };
        spec[k] = Complex64::from_polar(shape_at(shape, k as f64 * fs / n as f64), phi);
    }
    let mut out = ifft.make_output_vec();
    ifft.process(&mut spec, &mut out)
        .map_err(|e| Error::Numerical(e.to_string()))?;
    let rms = (out.iter().map(|v| v * v).sum::<f64>() / n as f64).sqrt();
    out.iter_mut().for_each(|v| *v *= o.rms / rms);
    Ok(out)
}

/// Crest factor max|x| / rms.
pub fn crest_factor(x: &[f64]) -> f64 {
    let rms = (x.iter().map(|v| v * v).sum::<f64>() / x.len().max(1) as f64).sqrt();
    let peak = x.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    if rms > 0.0 {
        peak / rms
    } else {
        0.0
    }
}

/// First steady period of a record of whole periods: the first period p whose difference
/// to the next one, ‖y_{p+1} − y_p‖ / ‖y_{p+1}‖, is below `tolerance` on every signal
/// (the transient of the start has died out). `None` if no period is steady.
pub fn first_steady_period(signals: &[&[f64]], n: usize, tolerance: f64) -> Option<usize> {
    let periods = signals.iter().map(|s| s.len() / n).min()?;
    (0..periods.saturating_sub(1)).find(|&p| {
        signals.iter().all(|s| {
            let (a, b) = (&s[p * n..(p + 1) * n], &s[(p + 1) * n..(p + 2) * n]);
            let d: f64 = a.iter().zip(b).map(|(x, y)| (y - x).powi(2)).sum();
            let e: f64 = b.iter().map(|y| y * y).sum();
            e == 0.0 || (d / e).sqrt() < tolerance
        })
    })
}

/// The BLA of one output with its variances, per excited line.
#[derive(Debug, Clone, PartialEq)]
pub struct BlaChannel {
    pub bla: Vec<Complex64>,
    /// Variance of the BLA due to noise (from the spread over periods), σ²_n / (M·P).
    pub noise_variance: Vec<f64>,
    /// Total variance of the BLA (spread over realisations): noise + nonlinear distortion.
    pub total_variance: Vec<f64>,
}

impl BlaChannel {
    /// Variance of the nonlinear (stochastic) distortions of the BLA, total − noise
    /// (≥ 0), per line.
    pub fn distortion_variance(&self) -> Vec<f64> {
        self.total_variance
            .iter()
            .zip(&self.noise_variance)
            .map(|(t, n)| (t - n).max(0.0))
            .collect()
    }
}

/// Robust BLA from M realisations of P steady periods each: `input[m]` and
/// `outputs[m][o]` hold whole periods of `n` samples (transients already removed).
/// Per realisation, Ĝ_m(k) = mean_p Y / mean_p X; BLA = mean_m Ĝ_m; the total variance
/// is var_m(Ĝ_m)/M, the noise variance mean_m(var_p(Y_p/X_p)/P)/M (Pintelon & Schoukens,
/// eqs. 4-35..4-38). Needs M ≥ 2 for the total variance and P ≥ 2 for the noise variance
/// (otherwise those are NaN).
pub fn robust_bla(
    input: &[&[f64]],
    outputs: &[Vec<&[f64]>],
    n: usize,
    lines: &[usize],
) -> Result<Vec<BlaChannel>> {
    let m_count = input.len();
    if m_count == 0 {
        return Err(Error::Nothing("realisations"));
    }
    if outputs.len() != m_count {
        return Err(Error::Length {
            what: "output sets (one per realisation)".into(),
            found: outputs.len(),
            expected: m_count,
        });
    }
    let n_out = outputs[0].len();
    let mut planner = RealFftPlanner::<f64>::new();
    let fft = planner.plan_fft_forward(n);
    let mut buf = fft.make_input_vec();
    let mut spec = fft.make_output_vec();
    let mut dft = |x: &[f64]| -> Result<Vec<Complex64>> {
        buf.copy_from_slice(x);
        fft.process(&mut buf, &mut spec)
            .map_err(|e| Error::Numerical(e.to_string()))?;
        Ok(lines.iter().map(|&k| spec[k]).collect())
    };
    // g[o][m][line], noise[o][m][line]
    let mut g = vec![vec![Vec::new(); m_count]; n_out];
    let mut noise = vec![vec![Vec::new(); m_count]; n_out];
    for m in 0..m_count {
        let p_count = input[m].len() / n;
        if p_count == 0 {
            return Err(Error::TooShort(format!(
                "realisation {m}: fewer than one period of {n} samples"
            )));
        }
        let xs: Vec<Vec<Complex64>> = (0..p_count)
            .map(|p| dft(&input[m][p * n..(p + 1) * n]))
            .collect::<Result<_>>()?;
        let x_mean: Vec<Complex64> = (0..lines.len())
            .map(|l| xs.iter().map(|x| x[l]).sum::<Complex64>() / p_count as f64)
            .collect();
        for (o, y_sig) in outputs[m].iter().enumerate() {
            if y_sig.len() / n < p_count {
                return Err(Error::Length {
                    what: format!("realisation {m}, output {o}: samples (at least the input's)"),
                    found: y_sig.len(),
                    expected: input[m].len(),
                });
            }
            let ys: Vec<Vec<Complex64>> = (0..p_count)
                .map(|p| dft(&y_sig[p * n..(p + 1) * n]))
                .collect::<Result<_>>()?;
            let mut gm = Vec::with_capacity(lines.len());
            let mut vm = Vec::with_capacity(lines.len());
            for l in 0..lines.len() {
                let y_mean = ys.iter().map(|y| y[l]).sum::<Complex64>() / p_count as f64;
                gm.push(y_mean / x_mean[l]);
                // Noise: spread of the per-period FRFs, variance of their mean.
                let per: Vec<Complex64> = (0..p_count).map(|p| ys[p][l] / xs[p][l]).collect();
                let mean = per.iter().sum::<Complex64>() / p_count as f64;
                let var = if p_count > 1 {
                    per.iter().map(|h| (h - mean).norm_sqr()).sum::<f64>()
                        / ((p_count - 1) * p_count) as f64
                } else {
                    f64::NAN
                };
                vm.push(var);
            }
            g[o][m] = gm;
            noise[o][m] = vm;
        }
    }
    let mf = m_count as f64;
    Ok((0..n_out)
        .map(|o| {
            let bla: Vec<Complex64> = (0..lines.len())
                .map(|l| g[o].iter().map(|gm| gm[l]).sum::<Complex64>() / mf)
                .collect();
            let total_variance = (0..lines.len())
                .map(|l| {
                    if m_count > 1 {
                        g[o].iter()
                            .map(|gm| (gm[l] - bla[l]).norm_sqr())
                            .sum::<f64>()
                            / ((m_count - 1) * m_count) as f64
                    } else {
                        f64::NAN
                    }
                })
                .collect();
            let noise_variance = (0..lines.len())
                .map(|l| noise[o].iter().map(|v| v[l]).sum::<f64>() / (mf * mf))
                .collect();
            BlaChannel {
                bla,
                noise_variance,
                total_variance,
            }
        })
        .collect())
}

/// The BLA as an [`FrfSet`] (estimator "multisine BLA"; the variances in each channel).
pub fn bla_frf_set(
    channels: &[BlaChannel],
    names: &[&str],
    unit: &str,
    lines: &[usize],
    fs: f64,
    n: usize,
    realisations: usize,
) -> FrfSet {
    let df = fs / n as f64;
    let f: Vec<f64> = lines.iter().map(|&k| k as f64 * df).collect();
    let channels = channels
        .iter()
        .zip(names)
        .map(|(c, name)| {
            let mut ch = FrfChannel::from_complex(name, unit, f.clone(), &c.bla);
            ch.noise_variance = Some(c.noise_variance.clone());
            ch.total_variance = Some(c.total_variance.clone());
            ch
        })
        .collect();
    FrfSet {
        sample_rate_hz: Some(fs),
        nperseg: Some(n),
        ..FrfSet::new(channels, "multisine BLA", df, realisations)
    }
}

/// Value, first and second time derivative of the periodic band-limited signal whose
/// samples over one period are `x` (at `fs`), evaluated at `t_i + shift_s` for every
/// sample i: the DFT of the period times e^{iω·shift}, (iω)·…, (iω)²·… (exact for a
/// multisine, whose lines are those of the DFT). Used to drive a displacement post with a
/// multisine at mid-step with consistent velocity and acceleration.
pub fn periodic_derivatives(x: &[f64], fs: f64, shift_s: f64) -> Result<[Vec<f64>; 3]> {
    let n = x.len();
    if n < 4 {
        return Err(Error::TooShort(format!(
            "a period needs at least 4 samples, found {n}"
        )));
    }
    let mut planner = RealFftPlanner::<f64>::new();
    let fft = planner.plan_fft_forward(n);
    let ifft = planner.plan_fft_inverse(n);
    let mut buf = x.to_vec();
    let mut spec = fft.make_output_vec();
    fft.process(&mut buf, &mut spec)
        .map_err(|e| Error::Numerical(e.to_string()))?;
    let half = spec.len();
    let mut out: [Vec<f64>; 3] = [Vec::new(), Vec::new(), Vec::new()];
    for (p, o) in out.iter_mut().enumerate() {
        let mut s: Vec<Complex64> = (0..half)
            .map(|k| {
                let w = 2.0 * PI * k as f64 * fs / n as f64;
                // The Nyquist line (even n) of a multisine is never excited: drop it so
                // the result stays real.
                if n % 2 == 0 && k == half - 1 {
                    return Complex64::new(0.0, 0.0);
                }
                let iw = Complex64::new(0.0, w);
                spec[k] * Complex64::from_polar(1.0, w * shift_s) * iw.powu(p as u32) / n as f64
            })
            .collect();
        s[0].im = 0.0;
        let mut y = ifft.make_output_vec();
        ifft.process(&mut s, &mut y)
            .map_err(|e| Error::Numerical(e.to_string()))?;
        *o = y;
    }
    Ok(out)
}

#[cfg(test)]
mod derivative_tests {
    use super::*;

    #[test]
    fn shaped_multisine_has_the_shape_on_its_lines() {
        let o = MultisineOptions {
            f_lo_hz: 1.0,
            f_hi_hz: 40.0,
            resolution_hz: 1.0,
            rms: 2.0,
            phases: Phases::Random,
            realisations: 1,
            periods: 1,
            seed: 4,
        };
        let shape = [[0.0, 1.0], [20.0, 1.0], [40.0, 0.25]];
        let x = multisine_period_shaped(&o, 200.0, 0, &shape).unwrap();
        let rms = (x.iter().map(|v| v * v).sum::<f64>() / x.len() as f64).sqrt();
        assert!((rms - 2.0).abs() < 1e-12);
        let mut planner = RealFftPlanner::<f64>::new();
        let fft = planner.plan_fft_forward(x.len());
        let (mut b, mut sp) = (x.clone(), fft.make_output_vec());
        fft.process(&mut b, &mut sp).unwrap();
        let a10 = sp[10].norm();
        for k in 1..=40 {
            let want = shape_at(&shape, k as f64);
            assert!((sp[k].norm() / a10 - want).abs() < 1e-9, "line {k}");
        }
        assert!(sp[41].norm() < 1e-9 * a10);
        assert!(multisine_period_shaped(&o, 200.0, 0, &[[5.0, 1.0], [4.0, 1.0]]).is_err());
    }

    #[test]
    fn periodic_derivatives_of_a_sine() {
        let (fs, n) = (100.0, 200);
        let w = 2.0 * PI * 1.5;
        let x: Vec<f64> = (0..n).map(|i| (w * i as f64 / fs).sin()).collect();
        let [z, zd, zdd] = periodic_derivatives(&x, fs, 0.003).unwrap();
        for i in 0..n {
            let t = i as f64 / fs + 0.003;
            assert!((z[i] - (w * t).sin()).abs() < 1e-12);
            assert!((zd[i] - w * (w * t).cos()).abs() < 1e-10);
            assert!((zdd[i] + w * w * (w * t).sin()).abs() < 1e-9);
        }
    }
}
