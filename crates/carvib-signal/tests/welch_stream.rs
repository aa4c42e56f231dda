//! The streaming Welch accumulator gives the same numbers as `cross_spectra` on the same
//! data: bit-identical (same segments, same operations in the same order).
use carvib_signal::spectral::WelchAccumulator;
use carvib_signal::*;
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};

fn signals(n: usize, outputs: usize, seed: u64) -> (Vec<f64>, Vec<Vec<f64>>) {
    let mut rng = StdRng::seed_from_u64(seed);
    let x: Vec<f64> = (0..n).map(|_| rng.random_range(-1.0..1.0) + 0.3).collect();
    let ys = (0..outputs)
        .map(|o| {
            // A filtered, delayed copy of x plus noise and an offset.
            let mut s = 0.0;
            x.iter()
                .map(|v| {
                    s = 0.9 * s + v * (o as f64 + 1.0);
                    s + 0.1 * rng.random_range(-1.0..1.0) - 2.0
                })
                .collect()
        })
        .collect();
    (x, ys)
}

fn streamed(
    x: &[f64],
    ys: &[Vec<f64>],
    fs: f64,
    opts: &WelchOptions,
    chunk: usize,
) -> Result<CrossSpectra> {
    let mut acc = WelchAccumulator::new(ys.len(), fs, opts)?;
    if chunk == 1 {
        let mut row = vec![0.0; ys.len()];
        for (k, &v) in x.iter().enumerate() {
            for (r, y) in row.iter_mut().zip(ys) {
                *r = y[k];
            }
            acc.push(v, &row)?;
        }
    } else {
        for a in (0..x.len()).step_by(chunk) {
            let b = (a + chunk).min(x.len());
            let yr: Vec<&[f64]> = ys.iter().map(|y| &y[a..b]).collect();
            acc.push_slices(&x[a..b], &yr)?;
        }
    }
    assert_eq!(acc.samples(), x.len());
    acc.finish()
}

#[test]
fn streamed_spectra_are_bit_identical_to_cross_spectra() {
    let (x, ys) = signals(10_007, 3, 1);
    let yr: Vec<&[f64]> = ys.iter().map(|v| v.as_slice()).collect();
    let cases = [
        (Some(512), 0.5, Window::Hann, Detrend::Constant),
        (Some(512), 0.0, Window::Hann, Detrend::Constant),
        (Some(1000), 0.75, Window::Hamming, Detrend::None),
        (Some(333), 0.66, Window::Rectangular, Detrend::Constant),
        (Some(10_007), 0.5, Window::Hann, Detrend::Constant), // exactly one segment
        (None, 0.5, Window::Hann, Detrend::Constant),         // from resolution_hz
    ];
    for (nperseg, overlap, window, detrend) in cases {
        let opts = WelchOptions {
            nperseg,
            resolution_hz: 0.7,
            overlap,
            window,
            detrend,
            ..Default::default()
        };
        let whole = cross_spectra(&x, &yr, 500.0, &opts).unwrap();
        for chunk in [1, 7, 4096] {
            let s = streamed(&x, &ys, 500.0, &opts, chunk).unwrap();
            assert_eq!(s, whole, "{opts:?}, chunks of {chunk}");
        }
        // And the FRF set built from it.
        let s = streamed(&x, &ys, 500.0, &opts, 1).unwrap();
        assert_eq!(
            s.to_frf_set(Estimator::H2),
            welch_frf(
                &x,
                &yr,
                500.0,
                &WelchOptions {
                    estimator: Estimator::H2,
                    ..opts.clone()
                }
            )
            .unwrap()
        );
    }
}

#[test]
fn streamed_spectra_without_outputs_and_errors() {
    let (x, _) = signals(4000, 0, 2);
    let opts = WelchOptions {
        nperseg: Some(256),
        ..Default::default()
    };
    let s = streamed(&x, &[], 100.0, &opts, 1).unwrap();
    assert_eq!(s, cross_spectra(&x, &[], 100.0, &opts).unwrap());
    assert!(s.averages > 1);

    // Shorter than one segment: the same error as the slice version.
    let (short, ys) = signals(255, 1, 3);
    let a = streamed(&short, &ys, 100.0, &opts, 1)
        .unwrap_err()
        .to_string();
    let b = cross_spectra(&short, &[&ys[0]], 100.0, &opts)
        .unwrap_err()
        .to_string();
    assert_eq!(a, b);
    assert!(a.contains("255 samples < one segment of 256"), "{a}");

    // Invalid options fail at construction, a wrong row length at the push.
    let bad = WelchOptions {
        overlap: 1.0,
        ..opts.clone()
    };
    assert!(WelchAccumulator::new(1, 100.0, &bad).is_err());
    assert!(WelchAccumulator::new(1, 0.0, &opts).is_err());
    let mut acc = WelchAccumulator::new(2, 100.0, &opts).unwrap();
    assert!(acc.push(1.0, &[1.0]).is_err());
    assert!(acc
        .push_slices(&[1.0, 2.0], &[&[1.0], &[1.0, 2.0]])
        .is_err());
    assert_eq!(acc.nperseg(), 256);
    assert_eq!(acc.segments(), 0);
}
