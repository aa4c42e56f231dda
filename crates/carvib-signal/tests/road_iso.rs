//! ISO 8608 road profiles and ISO 2631-1 weightings (src/road.rs, src/iso2631.rs).

use carvib_signal::iso2631::{response, MIN_SAMPLE_RATE_HZ};
use carvib_signal::road::{band_variance, x_k1, MAX_ROAD_SAMPLES};
use carvib_signal::*;
use std::f64::consts::{PI, SQRT_2};

// ---------------------------------------------------------------------------------------
// ISO 8608
// ---------------------------------------------------------------------------------------

#[test]
fn road_classes_and_parse() {
    // ISO 8608 geometric means Gd(n0), 10⁻⁶ m³, typed in as independent data
    let expected = [
        16.0, 64.0, 256.0, 1024.0, 4096.0, 16384.0, 65536.0, 262144.0,
    ];
    for (k, (c, e)) in RoadClass::ALL.iter().zip(expected).enumerate() {
        assert!((c.gd_n0() / (e * 1e-6) - 1.0).abs() < 1e-12, "{c}");
        let letter = ["A", "B", "C", "D", "E", "F", "G", "H"][k];
        assert_eq!(letter.parse::<RoadClass>().unwrap(), *c);
        assert_eq!(c.to_string(), letter);
        // Gd(n) = Gd(n0)(n/n0)^-2
        assert!((displacement_psd(*c, 0.1) / c.gd_n0() - 1.0).abs() < 1e-12);
        assert!((displacement_psd(*c, 0.2) / (c.gd_n0() / 4.0) - 1.0).abs() < 1e-12);
        assert!((displacement_psd(*c, 1.0) / (c.gd_n0() / 100.0) - 1.0).abs() < 1e-12);
    }
    assert_eq!(" c ".parse::<RoadClass>().unwrap(), RoadClass::C);
    for bad in ["I", "", "AB", "1"] {
        let e = bad.parse::<RoadClass>().unwrap_err().to_string();
        assert!(e.contains("expected one of A, B, C, D, E, F, G, H"), "{e}");
    }
}

#[test]
fn temporal_psd_conserves_variance() {
    let v = 20.0;
    // G(f) = Gd(f/v)/v
    let g = temporal_psd(RoadClass::B, 2.0, v).unwrap();
    assert!((g - displacement_psd(RoadClass::B, 0.1) / v).abs() < 1e-18);
    // ∫ G(f) df over [n_lo·v, n_hi·v] = ∫ Gd(n) dn over [n_lo, n_hi] (midpoint rule, log grid)
    let (lo, hi) = (0.05, 2.0);
    let m = 20_000;
    let mut sum = 0.0;
    for i in 0..m {
        let f0 = lo * v * (hi / lo).powf(i as f64 / m as f64);
        let f1 = lo * v * (hi / lo).powf((i + 1) as f64 / m as f64);
        sum += temporal_psd(RoadClass::B, (f0 * f1).sqrt(), v).unwrap() * (f1 - f0);
    }
    let exact = band_variance(RoadClass::B, lo, hi);
    assert!((sum / exact - 1.0).abs() < 1e-4, "{sum} vs {exact}");
    assert!(temporal_psd(RoadClass::B, 1.0, 0.0).is_err());
    assert!(temporal_psd(RoadClass::B, f64::NAN, 10.0).is_err());
}

/// K1(x) = ∫_0^∞ exp(−x·cosh t)·cosh t dt by the trapezoidal rule (independent of the
/// Abramowitz & Stegun polynomials in the crate).
fn k1_integral(x: f64) -> f64 {
    let h: f64 = 1e-3;
    let mut s = 0.5 * (-x).exp();
    let mut t = h;
    loop {
        let v = (-x * t.cosh()).exp() * t.cosh();
        s += v;
        if v < 1e-30 {
            break;
        }
        t += h;
    }
    s * h
}

/// Isotropic-surface cross-spectrum ratio for w = 2: x·K1(x), x = 2πnB (test's own copy).
fn isotropic_rho(n: f64, b: f64) -> f64 {
    let x = 2.0 * PI * n * b;
    x * k1_integral(x)
}

#[test]
fn bessel_x_k1_against_integral() {
    for x in [0.01, 0.1, 0.5, 1.0, 1.9, 2.0, 2.1, 3.0, 5.0, 10.0] {
        let exact = x * k1_integral(x);
        let approx = x_k1(x);
        assert!(
            (approx - exact).abs() < 1e-6 * exact.max(1e-3),
            "x = {x}: {approx} vs {exact}"
        );
    }
    assert_eq!(x_k1(0.0), 1.0);
}

#[test]
fn isotropic_coherence_from_the_2d_spectrum() {
    // Isotropic surface with track PSD ∝ n⁻²: 2-D spectrum ∝ k⁻³. The cross-spectrum ratio of
    // two tracks B apart is ∫(n²+m²)^(−3/2)·cos(2πmB) dm / ∫(n²+m²)^(−3/2) dm (Simpson, to
    // m = 50 cycles/m); the model's closed form must reproduce it.
    let b = 1.5;
    let model = TrackCoupling::Isotropic { track_width_m: b };
    for n in [0.02, 0.05, 0.1, 0.2, 0.4] {
        let (m_max, steps) = (50.0, 1_000_000);
        let h = m_max / steps as f64;
        let (mut num, mut den) = (0.0, 0.0);
        for i in 0..=steps {
            let m = i as f64 * h;
            let wgt = if i == 0 || i == steps {
                1.0
            } else if i % 2 == 1 {
                4.0
            } else {
                2.0
            };
            let g = (n * n + m * m).powf(-1.5);
            num += wgt * g * (2.0 * PI * m * b).cos();
            den += wgt * g;
        }
        let rho = num / den;
        println!(
            "n = {n}: isotropic ratio {rho:.6}, model {:.6}",
            model.correlation(n)
        );
        assert!(
            (model.correlation(n) - rho).abs() < 1e-4,
            "n = {n}: {} vs {rho}",
            model.correlation(n)
        );
        assert!((model.coherence(n) - rho * rho).abs() < 2e-4);
    }
}

/// Band-averaged Welch estimates of many realisations: per log band, the mean ratio of the
/// estimated PSD to Gd for each track, and the coherence |ΣG_LR|²/(ΣG_LL·ΣG_RR) with the
/// band mean of the prescribed γ².
struct BandStats {
    centre: Vec<f64>,
    ratio_left: Vec<f64>,
    ratio_right: Vec<f64>,
    coherence: Vec<f64>,
    coherence_model: Vec<f64>,
}

fn band_stats(coupling: TrackCoupling, realisations: u64) -> BandStats {
    let dx = 0.1;
    let opts0 = RoadOptions {
        class: RoadClass::B,
        length_m: 2000.0,
        dx_m: dx,
        n_lo: 0.01,
        n_hi: 4.0,
        coupling,
        seed: 0,
    };
    let welch = WelchOptions {
        nperseg: Some(2000), // 200 m segments: Δn = 0.005 cycles/m
        ..Default::default()
    };
    let (mut gll, mut grr, mut glr) = (Vec::new(), Vec::new(), Vec::new());
    let mut freq = Vec::new();
    for seed in 0..realisations {
        let p = generate_road(&RoadOptions {
            seed: 1000 + seed,
            ..opts0.clone()
        })
        .unwrap();
        let s = cross_spectra(&p.left, &[&p.right], 1.0 / dx, &welch).unwrap();
        if gll.is_empty() {
            freq = s.frequency_hz.clone();
            gll = vec![0.0; freq.len()];
            grr = vec![0.0; freq.len()];
            glr = vec![Complex64::new(0.0, 0.0); freq.len()];
        }
        for k in 0..freq.len() {
            gll[k] += s.gxx[k] / realisations as f64;
            grr[k] += s.gyy[0][k] / realisations as f64;
            glr[k] += s.gxy[0][k] / realisations as f64;
        }
    }
    // 10 log-spaced bands over 0.05–2 cycles/m
    let (lo, hi, nb) = (0.05f64, 2.0f64, 10);
    let edge = |i: usize| lo * (hi / lo).powf(i as f64 / nb as f64);
    let mut out = BandStats {
        centre: vec![],
        ratio_left: vec![],
        ratio_right: vec![],
        coherence: vec![],
        coherence_model: vec![],
    };
    for b in 0..nb {
        let (e0, e1) = (edge(b), edge(b + 1));
        let lines: Vec<usize> = (0..freq.len())
            .filter(|&k| freq[k] >= e0 && freq[k] < e1)
            .collect();
        assert!(lines.len() >= 4, "band {b} has {} lines", lines.len());
        let m = lines.len() as f64;
        let gd = |k: usize| displacement_psd(RoadClass::B, freq[k]);
        out.centre.push((e0 * e1).sqrt());
        out.ratio_left
            .push(lines.iter().map(|&k| gll[k] / gd(k)).sum::<f64>() / m);
        out.ratio_right
            .push(lines.iter().map(|&k| grr[k] / gd(k)).sum::<f64>() / m);
        let sl: f64 = lines.iter().map(|&k| gll[k]).sum();
        let sr: f64 = lines.iter().map(|&k| grr[k]).sum();
        let slr: Complex64 = lines.iter().map(|&k| glr[k]).sum();
        // coherence of the band-summed spectra (weights lines by their PSD, as the model
        // mean below does)
        out.coherence.push(slr.norm_sqr() / (sl * sr));
        // prescribed coherence from the test's own formula, not the crate's
        let rho = |n: f64| match coupling {
            TrackCoupling::Independent => 0.0,
            TrackCoupling::Isotropic { track_width_m } => isotropic_rho(n, track_width_m),
        };
        let wsum: f64 = lines.iter().map(|&k| gd(k)).sum();
        out.coherence_model.push(
            lines
                .iter()
                .map(|&k| gd(k) * rho(freq[k]))
                .sum::<f64>()
                .powi(2)
                / (wsum * wsum),
        );
    }
    out
}

#[test]
fn road_psd_matches_class_and_coherence() {
    let width = 1.5;
    for coupling in [
        TrackCoupling::Independent,
        TrackCoupling::Isotropic {
            track_width_m: width,
        },
    ] {
        let s = band_stats(coupling, 32);
        let mut worst: f64 = 0.0;
        for b in 0..s.centre.len() {
            println!(
                "{coupling:?} n = {:.3} cycles/m: PSD/Gd left {:.3} right {:.3}, coherence {:.3} (model {:.3})",
                s.centre[b], s.ratio_left[b], s.ratio_right[b], s.coherence[b], s.coherence_model[b]
            );
            for r in [s.ratio_left[b], s.ratio_right[b]] {
                worst = worst.max((r - 1.0).abs());
                assert!(
                    (r - 1.0).abs() < 0.10,
                    "{coupling:?}: PSD/Gd = {r} at {} cycles/m",
                    s.centre[b]
                );
            }
            match coupling {
                TrackCoupling::Independent => assert!(
                    s.coherence[b] < 0.05,
                    "independent tracks: coherence {} at {}",
                    s.coherence[b],
                    s.centre[b]
                ),
                TrackCoupling::Isotropic { .. } => assert!(
                    (s.coherence[b] - s.coherence_model[b]).abs() < 0.05,
                    "isotropic: coherence {} vs model {} at {}",
                    s.coherence[b],
                    s.coherence_model[b],
                    s.centre[b]
                ),
            }
        }
        println!(
            "{coupling:?}: worst band PSD deviation {:.1} %",
            100.0 * worst
        );
        if let TrackCoupling::Isotropic { .. } = coupling {
            // the coupling is really there: strong at long wavelengths, gone at short ones
            assert!(s.coherence[0] > 0.5, "{}", s.coherence[0]);
            assert!(*s.coherence.last().unwrap() < 0.05);
        }
    }
}

#[test]
fn road_variance_reproducibility_and_seed() {
    let o = RoadOptions {
        class: RoadClass::D,
        length_m: 500.0,
        dx_m: 0.05,
        n_lo: 0.05,
        n_hi: 5.0,
        seed: 7,
        ..Default::default()
    };
    let a = generate_road(&o).unwrap();
    let b = generate_road(&o).unwrap();
    assert_eq!(a, b, "same seed, same profile");
    let c = generate_road(&RoadOptions {
        seed: 8,
        ..o.clone()
    })
    .unwrap();
    assert_eq!(a.len(), c.len());
    let diff = a
        .left
        .iter()
        .zip(&c.left)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max);
    assert!(diff > 1e-3, "another seed gives another road ({diff})");
    assert_eq!(a.len(), 10_001); // ceil(500/0.05) + 1
    assert!(a.end_m() >= 500.0);
    // mean 0 (no DC line); variance close to ∫Gd dn (many lines, one realisation: loose)
    let mean = a.left.iter().sum::<f64>() / a.len() as f64;
    assert!(mean.abs() < 1e-12);
    let var = a.left.iter().map(|v| v * v).sum::<f64>() / a.len() as f64;
    let expect = band_variance(RoadClass::D, 0.05, 5.0);
    assert!((var / expect - 1.0).abs() < 0.35, "{var} vs {expect}");
}

#[test]
fn road_interpolation_clamp_and_wrap() {
    let p = generate_road(&RoadOptions {
        length_m: 10.0,
        dx_m: 0.5,
        n_lo: 0.1,
        n_hi: 1.0,
        ..Default::default()
    })
    .unwrap();
    let z = &p.left;
    let n = z.len();
    assert_eq!(n, 21);
    assert_eq!(p.height(Track::Left, 1.0), z[2]);
    assert!((p.height(Track::Left, 1.25) - 0.5 * (z[2] + z[3])).abs() < 1e-15);
    assert!((p.height(Track::Right, 1.25) - 0.5 * (p.right[2] + p.right[3])).abs() < 1e-15);
    // clamped outside
    assert_eq!(p.height(Track::Left, -3.0), z[0]);
    assert_eq!(p.height(Track::Left, 1e9), z[n - 1]);
    assert_eq!(p.height(Track::Left, f64::NAN), z[0]);
    // periodic: period n·dx, last interval joins back to sample 0
    assert!((p.height_periodic(Track::Left, -0.25) - 0.5 * (z[n - 1] + z[0])).abs() < 1e-15);
    assert!(
        (p.height_periodic(Track::Left, 1.25 + p.period_m()) - p.height(Track::Left, 1.25)).abs()
            < 1e-12
    );
    assert!(p.height_periodic(Track::Left, f64::INFINITY).is_nan());
    // slope of the linear interpolation
    assert!((p.slope(Track::Left, 1.2) - (z[3] - z[2]) / 0.5).abs() < 1e-12);
    assert_eq!(p.slope(Track::Left, -1.0), 0.0);
}

#[test]
fn road_validation() {
    let ok = RoadOptions::default();
    assert!(generate_road(&ok).is_ok());
    let cases: Vec<(RoadOptions, &str)> = vec![
        (
            RoadOptions {
                length_m: f64::NAN,
                ..ok.clone()
            },
            "length_m",
        ),
        (
            RoadOptions {
                length_m: -1.0,
                ..ok.clone()
            },
            "length_m",
        ),
        (
            RoadOptions {
                dx_m: 0.0,
                ..ok.clone()
            },
            "dx_m",
        ),
        (
            RoadOptions {
                dx_m: f64::INFINITY,
                ..ok.clone()
            },
            "dx_m",
        ),
        (
            RoadOptions {
                n_lo: 0.0,
                ..ok.clone()
            },
            "n_lo",
        ),
        (
            RoadOptions {
                n_hi: 0.005,
                ..ok.clone()
            },
            "n_hi",
        ),
        (
            RoadOptions {
                n_hi: 11.0,
                ..ok.clone()
            },
            "n_hi",
        ), // > 1/(2·0.05) = 10
        (
            RoadOptions {
                length_m: 1e12,
                ..ok.clone()
            },
            "MAX_ROAD_SAMPLES",
        ),
        (
            RoadOptions {
                length_m: 1e300,
                ..ok.clone()
            },
            "MAX_ROAD_SAMPLES",
        ),
        (
            RoadOptions {
                length_m: 5.0,
                n_lo: 0.011,
                n_hi: 0.1,
                ..ok.clone()
            },
            "increase length_m",
        ),
        (
            RoadOptions {
                coupling: TrackCoupling::Isotropic {
                    track_width_m: -1.0,
                },
                ..ok.clone()
            },
            "track_width_m",
        ),
    ];
    for (o, needle) in cases {
        match generate_road(&o) {
            Err(e) if e.is_bad_input() => {
                let m = e.to_string();
                assert!(m.contains(needle), "{m:?} should name {needle}")
            }
            other => panic!("{o:?}: expected a bad-input error naming {needle}, got {other:?}"),
        }
    }
    let big = generate_road(&RoadOptions {
        length_m: 1e12,
        ..ok.clone()
    })
    .unwrap_err();
    assert!(
        big.to_string().contains(&MAX_ROAD_SAMPLES.to_string()),
        "{big}"
    );
}

// ---------------------------------------------------------------------------------------
// ISO 2631-1
// ---------------------------------------------------------------------------------------

/// ISO 2631-1:1997 Table 3, weighting factors at the one-third-octave bands 0.5 … 80 Hz
/// (band numbers −3 … 19), typed in as independent data.
/// Note: Table 3 prints Wd = 0.212 at 10 Hz, whereas the Annex A formula (and the
/// neighbouring entries, which it matches to 3 digits) gives 0.202 (−0.43 dB).
const TABLE3_WK: [f64; 23] = [
    0.418, 0.459, 0.477, 0.482, 0.484, 0.494, 0.531, 0.631, 0.804, 0.967, 1.039, 1.054, 1.036,
    0.988, 0.902, 0.768, 0.636, 0.513, 0.405, 0.314, 0.246, 0.186, 0.132,
];
const TABLE3_WD: [f64; 23] = [
    0.853, 0.944, 0.992, 1.011, 1.008, 0.968, 0.890, 0.776, 0.642, 0.512, 0.409, 0.323, 0.253,
    0.212, 0.161, 0.125, 0.100, 0.0800, 0.0632, 0.0494, 0.0388, 0.0295, 0.0211,
];

/// Exact band centre 10^(x/10) Hz of band number x (nominal 0.5, 0.63, …, 80).
fn band_centres() -> Vec<f64> {
    (-3..=19).map(|x| 10f64.powf(x as f64 / 10.0)).collect()
}

fn db(a: f64, b: f64) -> f64 {
    20.0 * (a / b).log10()
}

fn table(w: Weighting) -> &'static [f64; 23] {
    match w {
        Weighting::Wk => &TABLE3_WK,
        Weighting::Wd => &TABLE3_WD,
    }
}

#[test]
fn analytic_weighting_matches_table3() {
    for w in [Weighting::Wk, Weighting::Wd] {
        let mut worst = (0.0f64, 0.0);
        for (f, t) in band_centres().into_iter().zip(table(w)) {
            let d = db(response(w, f).norm(), *t);
            if d.abs() > worst.0.abs() {
                worst = (d, f);
            }
            assert!(
                d.abs() <= 0.5,
                "{w} at {f:.3} Hz: |W| {} vs table {t} ({d:.2} dB)",
                response(w, f).norm()
            );
        }
        println!(
            "{w}: analytic vs Table 3 worst {:+.3} dB at {:.2} Hz",
            worst.0, worst.1
        );
    }
    // a few spot values straight from the formula's structure
    assert_eq!(response(Weighting::Wk, 0.0).norm(), 0.0);
    assert!((weighting_factor(Weighting::Wd, 1.0) - 1.011).abs() < 0.002);
}

#[test]
fn digital_filter_response_matches_analytic_and_table() {
    // (fs, bound vs analytic in dB over 0.5–80 Hz); Table 3 checked at 500 Hz and 1 kHz
    for (fs, bound) in [(200.0, 0.3), (250.0, 0.3), (500.0, 0.05), (1000.0, 0.05)] {
        for w in [Weighting::Wk, Weighting::Wd] {
            let filt = WeightingFilter::new(w, fs).unwrap();
            // dense log grid 0.5–80 Hz: digital response of the biquads vs analytic
            let mut worst = (0.0f64, 0.0);
            for i in 0..=400 {
                let f = 0.5 * (160f64).powf(i as f64 / 400.0);
                let d = db(filt.response(f).norm(), response(w, f).norm());
                if d.abs() > worst.0.abs() {
                    worst = (d, f);
                }
            }
            println!(
                "{w} fs = {fs}: digital vs analytic worst {:+.4} dB at {:.2} Hz",
                worst.0, worst.1
            );
            assert!(worst.0.abs() < bound, "{w} fs {fs}: {worst:?}");
            if fs < 500.0 {
                continue;
            }
            let mut worst_t = (0.0f64, 0.0);
            for (f, t) in band_centres().into_iter().zip(table(w)) {
                let d = db(filt.response(f).norm(), *t);
                if d.abs() > worst_t.0.abs() {
                    worst_t = (d, f);
                }
                assert!(d.abs() <= 0.5, "{w} fs {fs} at {f:.3} Hz: {d:.2} dB");
            }
            println!(
                "{w} fs = {fs}: digital vs Table 3 worst {:+.3} dB at {:.2} Hz",
                worst_t.0, worst_t.1
            );
        }
    }
}

#[test]
fn filtered_sines_have_the_table3_gain() {
    // pure unit sines through the time-domain filter, amplitude by a sine fit after settling
    let (settle, measure) = (20.0, 10.0);
    for fs in [500.0, 1000.0] {
        for w in [Weighting::Wk, Weighting::Wd] {
            let mut worst_table = (0.0f64, 0.0);
            let mut worst_analytic = 0.0f64;
            for (f, t) in band_centres().into_iter().zip(table(w)) {
                let n = ((settle + measure) * fs) as usize;
                let x: Vec<f64> = (0..n)
                    .map(|i| (2.0 * PI * f * i as f64 / fs).sin())
                    .collect();
                let y = weight_signal(&x, fs, w).unwrap();
                let fit = sine_fit(&y, fs, f, settle, settle + measure).unwrap();
                let gain = fit.amplitude.norm();
                let d = db(gain, *t);
                if d.abs() > worst_table.0.abs() {
                    worst_table = (d, f);
                }
                worst_analytic = worst_analytic.max(db(gain, response(w, f).norm()).abs());
                assert!(
                    d.abs() <= 0.5,
                    "{w} fs {fs} at {f:.3} Hz: gain {gain} vs {t} ({d:.2} dB)"
                );
            }
            println!(
                "{w} fs = {fs}: sine gain vs Table 3 worst {:+.3} dB at {:.2} Hz; vs analytic worst {:.4} dB",
                worst_table.0, worst_table.1, worst_analytic
            );
            assert!(worst_analytic < 0.1);
        }
    }
}

#[test]
fn sine_rms_crest_factor_and_vdv() {
    let fs = 1000.0;
    for (w, f) in [
        (Weighting::Wk, 4.0),
        (Weighting::Wk, 12.5),
        (Weighting::Wd, 1.0),
    ] {
        let settle = 20.0;
        let cycles = (20.0 * f) as usize; // 20 s of whole cycles
        let n_meas = (cycles as f64 * fs / f).round() as usize;
        let n = (settle * fs) as usize + n_meas;
        let x: Vec<f64> = (0..n)
            .map(|i| (2.0 * PI * f * i as f64 / fs).sin())
            .collect();
        let aw = weight_signal(&x, fs, w).unwrap();
        let r = comfort_metrics(&aw[n - n_meas..], fs, w).unwrap();
        let wf = weighting_factor(w, f);
        let expect_rms = wf / SQRT_2;
        println!(
            "{w} {f} Hz: rms {} (|W|/√2 = {expect_rms}), crest {}, vdv {}",
            r.rms, r.crest_factor, r.vdv
        );
        assert!(
            (r.rms / expect_rms - 1.0).abs() < 0.01,
            "rms {} vs {expect_rms}",
            r.rms
        );
        assert!(
            (r.crest_factor / SQRT_2 - 1.0).abs() < 0.005,
            "crest {}",
            r.crest_factor
        );
        // ∫(A sin)⁴ dt = 3A⁴T/8
        let a = r.rms * SQRT_2;
        let vdv = a * (3.0 * r.duration_s / 8.0).powf(0.25);
        assert!((r.vdv / vdv - 1.0).abs() < 1e-3, "vdv {} vs {vdv}", r.vdv);
        assert!((r.duration_s - n_meas as f64 / fs).abs() < 1e-12);
        // whole record from rest (40 s): the start transient changes the r.m.s. only a little
        let whole = weighted_rms(&x, fs, w).unwrap();
        println!(
            "  whole record from rest: rms {} ({:+.2} %)",
            whole.rms,
            100.0 * (whole.rms / expect_rms - 1.0)
        );
        assert!((whole.rms / expect_rms - 1.0).abs() < 0.03, "{}", whole.rms);
        assert_eq!(whole.weighting, w);
    }
}

#[test]
fn comfort_errors_and_serde() {
    assert!(matches!(
        comfort_metrics(&[], 500.0, Weighting::Wk),
        Err(Error::TooShort(_))
    ));
    assert!(matches!(
        comfort_metrics(&[1.0], 0.0, Weighting::Wk),
        Err(Error::Parameter { what: "fs_hz", .. })
    ));
    assert!(matches!(
        comfort_metrics(&[1.0, f64::NAN], 500.0, Weighting::Wk),
        Err(Error::NotFinite { .. })
    ));
    assert!(WeightingFilter::new(Weighting::Wk, MIN_SAMPLE_RATE_HZ - 1.0).is_err());
    assert!(WeightingFilter::new(Weighting::Wk, f64::NAN).is_err());
    assert!(weighted_rms(&[0.0; 10], 100.0, Weighting::Wd).is_err());
    let z = weighted_rms(&[0.0; 10], 500.0, Weighting::Wd).unwrap();
    assert_eq!((z.rms, z.crest_factor, z.vdv), (0.0, 0.0, 0.0));
    let r = weighted_rms(&[0.0, 1.0, -2.0, 0.5], 500.0, Weighting::Wk).unwrap();
    let json = serde_json::to_string(&r).unwrap();
    assert!(json.contains("\"weighting\":\"Wk\""), "{json}");
    let back: ComfortResult = serde_json::from_str(&json).unwrap();
    assert_eq!(back, r);
    // filter state is carried between blocks
    let x: Vec<f64> = (0..3000)
        .map(|i| ((i * 7919) % 1000) as f64 / 500.0 - 1.0)
        .collect();
    let whole = weight_signal(&x, 500.0, Weighting::Wk).unwrap();
    let mut f = WeightingFilter::new(Weighting::Wk, 500.0).unwrap();
    let mut parts = f.process(&x[..1234]);
    parts.extend(f.process(&x[1234..]));
    assert_eq!(parts, whole);
}
