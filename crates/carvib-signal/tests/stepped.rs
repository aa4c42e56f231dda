//! Stepped-sine FRF on a simulated SDOF oscillator (RK4), compared to the analytic receptance.
use carvib_signal::*;
use std::f64::consts::PI;

fn simulate_sdof(force: &[f64], fs: f64, fn_hz: f64, zeta: f64) -> Vec<f64> {
    // x'' + 2ζω x' + ω² x = F (unit mass); F linearly interpolated inside a step (RK4)
    let w = 2.0 * PI * fn_hz;
    let dt = 1.0 / fs;
    let acc = |x: f64, v: f64, f: f64| f - 2.0 * zeta * w * v - w * w * x;
    let (mut x, mut v) = (0.0, 0.0);
    let mut out = Vec::with_capacity(force.len());
    for i in 0..force.len() {
        out.push(x);
        let f0 = force[i];
        let f1 = *force.get(i + 1).unwrap_or(&f0);
        let fm = 0.5 * (f0 + f1);
        let (k1x, k1v) = (v, acc(x, v, f0));
        let (k2x, k2v) = (
            v + 0.5 * dt * k1v,
            acc(x + 0.5 * dt * k1x, v + 0.5 * dt * k1v, fm),
        );
        let (k3x, k3v) = (
            v + 0.5 * dt * k2v,
            acc(x + 0.5 * dt * k2x, v + 0.5 * dt * k2v, fm),
        );
        let (k4x, k4v) = (v + dt * k3v, acc(x + dt * k3x, v + dt * k3v, f1));
        x += dt / 6.0 * (k1x + 2.0 * k2x + 2.0 * k3x + k4x);
        v += dt / 6.0 * (k1v + 2.0 * k2v + 2.0 * k3v + k4v);
    }
    out
}

#[test]
fn stepped_sine_frf_matches_receptance() {
    let fs = 2000.0;
    let (fn_hz, zeta) = (10.0, 0.02);
    let mut sch = SteppedSineSchedule::new(5.0, 15.0, 0.5);
    (sch.settle_s, sch.settle_cycles) = (8.0, 0.0);
    (sch.measure_cycles, sch.measure_s) = (20.0, 0.0);
    let steps = sch.steps();
    let force = sch.generate(fs, 10.0);
    let x = simulate_sdof(&force, fs, fn_hz, zeta);
    let res = stepped_sine_frf(&force, &[&x], fs, &steps, &SteppedSineOptions::default()).unwrap();
    assert!(
        res.all_steady(),
        "{:?}",
        res.steps.iter().map(|s| s.drift[0]).collect::<Vec<_>>()
    );
    let ch = &res.frf.channels[0];
    assert_eq!(ch.frequency_hz.len(), 21);
    assert!(ch.coherence.is_none());
    assert_eq!(res.frf.estimator, "stepped_sine");
    assert!((res.frf.resolution_hz - 0.5).abs() < 1e-12);
    let wn = 2.0 * PI * fn_hz;
    for (f, h) in ch.frequency_hz.iter().zip(ch.values()) {
        let w = 2.0 * PI * f;
        let exact = 1.0 / Complex64::new(wn * wn - w * w, 2.0 * zeta * wn * w);
        assert!(
            (h - exact).norm() / exact.norm() < 2e-3,
            "{f} Hz: {h} vs {exact}"
        );
    }
    for q in &res.steps {
        assert!((Complex64::new(q.input_re, q.input_im).norm() - 10.0).abs() < 1e-6);
        assert!(q.distortion[0] < 1e-2, "distortion {}", q.distortion[0]);
    }
    // peak picking on the stepped FRF: Im(H) < 0 at resonance for receptance
    let peaks = find_peaks(&ch.frequency_hz, &ch.values(), &PeakOptions::default());
    let im = peaks
        .iter()
        .find(|p| p.kind == PeakKind::Imaginary)
        .unwrap();
    assert_eq!(im.im_sign, -1);
    assert!((im.frequency_hz - 10.0).abs() < 0.1);
}

#[test]
fn stepped_sine_flags_transients() {
    let fs = 2000.0;
    let mut sch = SteppedSineSchedule::new(8.0, 12.0, 1.0);
    (sch.settle_s, sch.settle_cycles) = (0.0, 2.0);
    (sch.measure_cycles, sch.measure_s) = (10.0, 0.0);
    let steps = sch.steps();
    let force = sch.generate(fs, 1.0);
    let x = simulate_sdof(&force, fs, 10.0, 0.005);
    let res = stepped_sine_frf(&force, &[&x], fs, &steps, &SteppedSineOptions::default()).unwrap();
    assert!(!res.all_steady());
    assert!(res.steps.iter().any(|s| s.drift[0] > 0.05));
}

#[test]
fn sine_fit_exact_on_non_integer_samples_per_period() {
    let fs = 1000.0;
    let f = 7.3;
    let y: Vec<f64> = (0..5000)
        .map(|i| {
            let t = i as f64 / fs;
            0.4 + 2.0 * (2.0 * PI * f * t + 0.7).cos()
        })
        .collect();
    let fit = sine_fit(&y, fs, f, 1.0, 1.0 + 3.0 / f).unwrap();
    let expect = Complex64::from_polar(2.0, 0.7);
    assert!((fit.amplitude - expect).norm() < 1e-10, "{}", fit.amplitude);
    assert!((fit.offset - 0.4).abs() < 1e-10);
    assert!(fit.residual_rms < 1e-10);
}

#[test]
fn displacement_input_to_acceleration_ratio() {
    // H = x/x_post → (a/a_post) is the same ratio; multiply_by_iw_power(2) on a receptance gives accelerance
    let f = vec![1.0, 2.0];
    let ch = FrfChannel::from_complex("a", "", f.clone(), &[Complex64::new(1.0, 0.0); 2]);
    let set = FrfSet {
        channels: vec![ch],
        estimator: "stepped_sine".into(),
        resolution_hz: 1.0,
        averages: 1,
        sample_rate_hz: None,
        nperseg: None,
        noverlap: None,
        window: None,
        detrend: None,
        input_name: None,
        input_unit: None,
        gxx: None,
    };
    let acc = set.multiply_by_iw_power(2);
    let v = acc.channels[0].values();
    assert!((v[1] - Complex64::new(-(2.0 * PI * 2.0f64).powi(2), 0.0)).norm() < 1e-9);
}
