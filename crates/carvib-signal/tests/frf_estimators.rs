use carvib_signal::*;
use std::f64::consts::PI;

/// y = FIR(x): H(f) known exactly; with no noise H1 = H2 = Hv = H and coherence 1 (except
/// leakage); with output noise H1 stays unbiased and H2 > H1.
#[test]
fn h1_h2_hv_on_known_fir() {
    let fs = 1000.0;
    let n = 200_000;
    let x = band_limited_noise(
        n,
        fs,
        &NoiseOptions {
            f_hi_hz: 500.0,
            rms: 1.0,
            seed: 7,
            ..Default::default()
        },
    )
    .unwrap();
    let h = [0.5, 0.3, -0.2];
    let y: Vec<f64> = (0..n)
        .map(|i| (0..3).filter(|&j| j <= i).map(|j| h[j] * x[i - j]).sum())
        .collect();
    let opts = WelchOptions {
        resolution_hz: 2.0,
        ..Default::default()
    };
    let s = cross_spectra(&x, &[&y], fs, &opts).unwrap();
    assert_eq!(s.nperseg, 500);
    assert_eq!(s.noverlap, 250);
    assert_eq!(s.averages, (n - 250) / 250);
    let exact = |f: f64| -> Complex64 {
        (0..3)
            .map(|j| h[j] * Complex64::from_polar(1.0, -2.0 * PI * f * j as f64 / fs))
            .sum()
    };
    let h1 = s.h1(0);
    let h2 = s.h2(0);
    let hv = s.hv(0);
    let coh = s.coherence(0);
    for (k, &f) in s.frequency_hz.iter().enumerate().skip(5).take(200) {
        let e = exact(f);
        assert!((h1[k] - e).norm() < 2e-3, "H1 at {f}: {} vs {e}", h1[k]);
        assert!((h2[k] - e).norm() < 2e-3, "H2 at {f}");
        assert!((hv[k] - e).norm() < 2e-3, "Hv at {f}");
        assert!(coh[k] > 0.995, "coherence at {f}: {}", coh[k]);
    }
    // add output noise: H1 unbiased, |H2| ≥ |H1|, Hv between, coherence < 1
    let noise = band_limited_noise(
        n,
        fs,
        &NoiseOptions {
            f_hi_hz: 500.0,
            rms: 0.3,
            seed: 8,
            ..Default::default()
        },
    )
    .unwrap();
    let yn: Vec<f64> = y.iter().zip(&noise).map(|(a, b)| a + b).collect();
    let s = cross_spectra(&x, &[&yn], fs, &opts).unwrap();
    let (h1, h2, hv) = (s.h1(0), s.h2(0), s.hv(0));
    let mut err1 = 0.0;
    let mut err2 = 0.0;
    for (k, &f) in s.frequency_hz.iter().enumerate().skip(5).take(240) {
        let e = exact(f);
        err1 += (h1[k] - e).norm() / e.norm();
        err2 += (h2[k] - e).norm() / e.norm();
        assert!(h2[k].norm() >= h1[k].norm() * (1.0 - 1e-12));
        assert!(
            hv[k].norm() <= h2[k].norm() * (1.0 + 1e-12)
                && hv[k].norm() >= h1[k].norm() * (1.0 - 1e-12)
        );
    }
    assert!(err1 / 240.0 < 0.05, "H1 mean rel err {}", err1 / 240.0);
    assert!(
        err2 > 3.0 * err1,
        "H2 should be biased by output noise: {err2} vs {err1}"
    );
}

#[test]
fn segment_rules_and_defaults() {
    assert_eq!(
        nperseg_for_resolution(2000.0, 0.25, SegmentRule::Round),
        8000
    );
    assert_eq!(
        nperseg_for_resolution(2000.0, 0.25, SegmentRule::NextPowerOfTwo),
        8192
    );
    assert_eq!(
        nperseg_for_resolution(1024.0, 1.0, SegmentRule::NextPowerOfTwo),
        1024
    );
    assert_eq!(
        nperseg_for_resolution(2000.0, 0.3, SegmentRule::Round),
        6667
    );
    let o = WelchOptions::default();
    assert_eq!(
        (o.resolution_hz, o.overlap, o.window, o.detrend, o.estimator),
        (0.25, 0.5, Window::Hann, Detrend::Constant, Estimator::H1)
    );
    let x = vec![0.0; 100];
    assert!(welch_frf(&x, &[&x[..50]], 100.0, &o).is_err());
    assert!(matches!(
        welch_frf(&x, &[&x], 100.0, &o),
        Err(Error::TooShort(_))
    ));
}

/// PSD scaling: the integral of the one-sided Gxx equals the variance (Parseval).
#[test]
fn psd_integrates_to_variance() {
    let fs = 2000.0;
    let x = band_limited_noise(
        400_000,
        fs,
        &NoiseOptions {
            rms: 49.0,
            seed: 3,
            ..Default::default()
        },
    )
    .unwrap();
    for w in [Window::Hann, Window::Hamming, Window::Rectangular] {
        let s = cross_spectra(
            &x,
            &[],
            fs,
            &WelchOptions {
                resolution_hz: 0.5,
                window: w,
                ..Default::default()
            },
        )
        .unwrap();
        let var: f64 = s.gxx.iter().sum::<f64>() * 0.5;
        assert!(
            (var.sqrt() - 49.0).abs() < 0.5,
            "{w:?}: rms from PSD {}",
            var.sqrt()
        );
    }
}
