use carvib_signal::*;

#[test]
fn band_limited_noise_rms_band_seed() {
    let fs = 2000.0;
    let n = 200_000;
    let o = NoiseOptions {
        rms: 49.0,
        seed: 42,
        ..Default::default()
    };
    let x = band_limited_noise(n, fs, &o).unwrap();
    assert_eq!(x.len(), n);
    let rms = (x.iter().map(|v| v * v).sum::<f64>() / n as f64).sqrt();
    assert!((rms - 49.0).abs() < 1e-9, "rms {rms}");
    assert!(x.iter().sum::<f64>().abs() / (n as f64) < 1e-9, "zero mean");
    assert_eq!(x, band_limited_noise(n, fs, &o).unwrap(), "reproducible");
    assert_ne!(
        x,
        band_limited_noise(
            n,
            fs,
            &NoiseOptions {
                seed: 43,
                ..o.clone()
            }
        )
        .unwrap()
    );
    // flat inside the band, nothing outside
    let s = cross_spectra(
        &x,
        &[],
        fs,
        &WelchOptions {
            resolution_hz: 1.0,
            window: Window::Hann,
            ..Default::default()
        },
    )
    .unwrap();
    let level = 49.0f64.powi(2) / 100.0; // unit²/Hz
    let inband: Vec<f64> = s
        .frequency_hz
        .iter()
        .zip(&s.gxx)
        .filter(|(f, _)| **f >= 3.0 && **f <= 97.0)
        .map(|(_, g)| *g)
        .collect();
    let mean = inband.iter().sum::<f64>() / inband.len() as f64;
    assert!(
        (mean / level - 1.0).abs() < 0.02,
        "mean in-band density {mean} vs {level}"
    );
    for g in &inband {
        assert!((g / level - 1.0).abs() < 0.35, "flatness: {g} vs {level}"); // ~400 averages → ±5 % std
    }
    let out: f64 = s
        .frequency_hz
        .iter()
        .zip(&s.gxx)
        .filter(|(f, _)| **f >= 110.0)
        .map(|(_, g)| *g)
        .fold(0.0, f64::max);
    assert!(out < 1e-5 * level, "out of band {out}");
}

#[test]
fn noise_stream_is_block_independent_and_band_limited() {
    let fs = 2000.0;
    let o = NoiseOptions {
        f_lo_hz: 2.0,
        f_hi_hz: 100.0,
        rms: 3.0,
        seed: 5,
    };
    let mut a = NoiseStream::new(fs, &o).unwrap();
    let whole = a.next_block(300_000);
    let mut b = NoiseStream::new(fs, &o).unwrap();
    let mut parts = b.next_block(777);
    parts.extend(b.next_block(1));
    parts.extend(b.next_block(300_000 - 778));
    assert_eq!(whole, parts);
    let rms = (whole.iter().map(|v| v * v).sum::<f64>() / whole.len() as f64).sqrt();
    assert!((rms / 3.0 - 1.0).abs() < 0.02, "stream rms {rms}");
    let s = cross_spectra(
        &whole,
        &[],
        fs,
        &WelchOptions {
            resolution_hz: 1.0,
            ..Default::default()
        },
    )
    .unwrap();
    let level = 9.0 / 98.0;
    let out: f64 = s
        .frequency_hz
        .iter()
        .zip(&s.gxx)
        .filter(|(f, _)| **f >= 120.0)
        .map(|(_, g)| *g)
        .fold(0.0, f64::max);
    assert!(out < 1e-4 * level, "out of band {out} vs {level}");
    let mid: Vec<f64> = s
        .frequency_hz
        .iter()
        .zip(&s.gxx)
        .filter(|(f, _)| **f >= 10.0 && **f <= 90.0)
        .map(|(_, g)| *g)
        .collect();
    let mean = mid.iter().sum::<f64>() / mid.len() as f64;
    assert!(
        (mean / level - 1.0).abs() < 0.05,
        "in-band {mean} vs {level}"
    );
}

#[test]
fn stepped_sine_schedule() {
    // hydropuls default: 5..30 Hz in 0.2 Hz steps = 126 steps
    let mut sch = SteppedSineSchedule::new(5.0, 30.0, 0.2);
    assert_eq!(sch.frequencies().len(), 126);
    (sch.settle_s, sch.settle_cycles) = (1.0, 0.0);
    (sch.measure_cycles, sch.measure_s) = (10.0, 0.0);
    let steps = sch.steps();
    assert_eq!(steps.len(), 126);
    assert_eq!(steps[0].start_s, 0.0);
    for w in steps.windows(2) {
        assert!((w[1].start_s - w[0].measure_end_s).abs() < 1e-12);
    }
    for s in &steps {
        // settling exactly the 1 s asked for (phase continuity needs no whole cycles)
        assert!((s.measure_start_s - s.start_s - 1.0).abs() < 1e-9);
        assert!(((s.measure_end_s - s.measure_start_s) * s.frequency_hz - 10.0).abs() < 1e-9);
        assert_eq!(s.measure_cycles, 10);
    }
    let fs = 1000.0;
    let x = sch.generate(fs, 1e-3);
    assert_eq!(x.len(), (sch.duration_s() * fs).ceil() as usize);
    // continuous at step boundaries (value ≈ 0 there), amplitude 1 mm
    let st = SteppedSineSchedule::step_at(&steps, 0.5).unwrap();
    assert_eq!(st.index, 0);
    assert!(x.iter().all(|v| v.abs() <= 1e-3 + 1e-15));
    // phase-continuous: no jump at any step change (at most one sample's rise)
    for st in &steps[1..] {
        let b = (st.start_s * fs).round() as usize;
        let bound = 2.0 * std::f64::consts::PI * st.frequency_hz * 1e-3 / fs * 1.01;
        assert!(
            (x[b] - x[b - 1]).abs() < bound,
            "jump at {} Hz",
            st.frequency_hz
        );
    }
    // the phase carried over equals the phase reached at the end of the previous step
    for w in steps.windows(2) {
        let end = w[0]
            .phase_at(w[0].measure_end_s)
            .rem_euclid(2.0 * std::f64::consts::PI);
        let d = (end - w[1].phase_rad).rem_euclid(2.0 * std::f64::consts::PI);
        assert!(d.min(2.0 * std::f64::consts::PI - d) < 1e-9);
    }
}

#[test]
fn swept_sines() {
    let fs = 1000.0;
    let lin = swept_sine(1.0, 50.0, 10.0, fs, 2.0, SweepKind::Linear).unwrap();
    let log = swept_sine(1.0, 50.0, 10.0, fs, 2.0, SweepKind::Logarithmic).unwrap();
    assert_eq!(lin.len(), 10_000);
    assert_eq!(lin[0], 0.0);
    assert!(lin.iter().chain(&log).all(|v| v.abs() <= 2.0));
    // instantaneous frequency by zero-crossing spacing over 4.9..5.9 s (centre 5.4 s)
    let zc = |x: &[f64], t: f64| -> f64 {
        let i0 = (t * fs) as usize;
        let idx: Vec<usize> = (i0..i0 + 1000)
            .filter(|&i| x[i] <= 0.0 && x[i + 1] > 0.0)
            .collect();
        (idx.len() - 1) as f64 / ((idx[idx.len() - 1] - idx[0]) as f64 / fs)
    };
    assert!(
        (zc(&lin, 4.9) - (1.0 + 49.0 * 0.54)).abs() < 0.3,
        "linear f(5s) {}",
        zc(&lin, 4.9)
    );
    assert!(
        (zc(&log, 4.9) - 50f64.powf(0.54)).abs() < 0.2,
        "log f(5s) {}",
        zc(&log, 4.9)
    );
}
