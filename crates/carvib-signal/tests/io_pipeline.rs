//! File formats and an end-to-end pipeline: noise → simulated 2-mode system → H1 → peaks,
//! modal fit → JSON/CSV/markdown.
use carvib_signal::*;
use std::f64::consts::PI;

/// Modal-coordinate RK4 simulation; returns accelerations of `shapes[r].len()` points.
fn simulate_modes(
    force: &[f64],
    fs: f64,
    modes: &[(f64, f64)],
    shapes: &[Vec<f64>],
    refi: usize,
) -> Vec<Vec<f64>> {
    let dt = 1.0 / fs;
    let nch = shapes[0].len();
    let mut acc_out = vec![vec![0.0; force.len()]; nch];
    for (r, &(fr, z)) in modes.iter().enumerate() {
        let w = 2.0 * PI * fr;
        let g = shapes[r][refi];
        let acc = |x: f64, v: f64, f: f64| g * f - 2.0 * z * w * v - w * w * x;
        let (mut x, mut v) = (0.0, 0.0);
        for i in 0..force.len() {
            let f0 = force[i];
            let a0 = acc(x, v, f0);
            for o in 0..nch {
                acc_out[o][i] += shapes[r][o] * a0;
            }
            let f1 = *force.get(i + 1).unwrap_or(&f0);
            let fm = 0.5 * (f0 + f1);
            let (k1x, k1v) = (v, a0);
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
    }
    acc_out
}

#[test]
fn noise_to_modes_pipeline_and_files() {
    let fs = 500.0;
    let n = 200_000; // 400 s
    let force = band_limited_noise(
        n,
        fs,
        &NoiseOptions {
            rms: 49.0,
            seed: 11,
            ..Default::default()
        },
    )
    .unwrap();
    let modes = [(30.0, 0.003), (31.5, 0.003)];
    let shapes = vec![vec![1.0, 0.6, -0.4], vec![0.8, -1.0, 0.5]];
    let acc = simulate_modes(&force, fs, &modes, &shapes, 0);
    let outs: Vec<&[f64]> = acc.iter().map(|v| v.as_slice()).collect();
    let opts = WelchOptions {
        resolution_hz: 0.05,
        ..Default::default()
    };
    let set = welch_frf(&force, &outs, fs, &opts)
        .unwrap()
        .with_labels(&["p0", "p1", "p2"], &["(m/s²)/N"; 3])
        .with_input("F", "N");
    assert_eq!(set.nperseg, Some(10_000));
    assert_eq!(set.averages, 39);
    let ch0 = &set.channels[0];
    let coh = ch0.coherence.as_ref().unwrap();
    let (i30, _) = ch0
        .frequency_hz
        .iter()
        .enumerate()
        .min_by(|a, b| (a.1 - 30.0).abs().total_cmp(&(b.1 - 30.0).abs()))
        .unwrap();
    // noise-free: coherence ≈ 1 off resonance; at a ζ = 0.003 peak the Welch leakage bias
    // (impulse response 1/(ζω) = 1.8 s vs. the Hann-windowed 20 s segment) lowers it a little
    assert!(coh[i30] > 0.85, "coherence at 30 Hz {}", coh[i30]);
    assert!(
        coh[i30 - 100] > 0.99,
        "coherence at 25 Hz {}",
        coh[i30 - 100]
    );

    // peaks: both modes seen on the driving point, Im(accelerance) > 0 there
    let peaks = find_peaks(
        &ch0.frequency_hz,
        &ch0.values(),
        &PeakOptions {
            band_hz: Some((20.0, 40.0)),
            ..Default::default()
        },
    );
    let mags: Vec<&Peak> = peaks
        .iter()
        .filter(|p| p.kind == PeakKind::Magnitude)
        .collect();
    assert_eq!(mags.len(), 2, "{mags:?}");
    assert!(
        (mags[0].frequency_hz - 30.0).abs() < 0.05 && (mags[1].frequency_hz - 31.5).abs() < 0.05
    );
    assert!(peaks
        .iter()
        .filter(|p| p.kind == PeakKind::Imaginary)
        .all(|p| p.im_sign == 1));

    // modal fit on the estimated FRFs
    let vals: Vec<Vec<Complex64>> = set.channels.iter().map(|c| c.values()).collect();
    let refs: Vec<&[Complex64]> = vals.iter().map(|v| v.as_slice()).collect();
    let fit = fit_modes(
        &ch0.frequency_hz,
        &refs,
        &ModalFitOptions {
            f_lo_hz: 25.0,
            f_hi_hz: 37.0,
            n_modes: Some(2),
            max_order: 24,
            ..Default::default()
        },
    )
    .unwrap();
    assert_eq!(fit.len(), 2);
    for (m, (&(fr, z), phi)) in fit.iter().zip(modes.iter().zip(&shapes)) {
        assert!(
            (m.frequency_hz - fr).abs() < 0.01,
            "f {} vs {fr}",
            m.frequency_hz
        );
        assert!(
            (m.damping_ratio / z - 1.0).abs() < 0.15,
            "ζ {} vs {z}",
            m.damping_ratio
        );
        let phi_c: Vec<Complex64> = phi.iter().map(|&v| Complex64::new(v, 0.0)).collect();
        assert!(mac(&m.shape(), &phi_c) > 0.99);
    }

    // files
    let dir = std::env::temp_dir().join(format!("carvib-signal-io-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let jp = dir.join("frf.json");
    write_frf_json(&jp, &set).unwrap();
    let back = read_frf_json(&jp).unwrap();
    assert!(back == set, "JSON round trip is not exact");
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&jp).unwrap()).unwrap();
    assert_eq!(v["estimator"], "H1");
    assert_eq!(v["averages"], 39);
    assert_eq!(v["channels"][1]["name"], "p1");
    assert!(v["channels"][0]["coherence"].is_array());
    let cp = dir.join("frf.csv");
    write_frf_csv(&cp, &set).unwrap();
    let csv = std::fs::read_to_string(&cp).unwrap();
    let mut lines = csv.lines();
    let header = lines.next().unwrap();
    assert!(header.starts_with("frequency_hz,p0_re,p0_im,p0_mag,p0_phase_deg,p0_coh,p1_re"));
    let row: Vec<f64> = lines
        .nth(i30)
        .unwrap()
        .split(',')
        .map(|s| s.parse().unwrap())
        .collect();
    assert_eq!(row.len(), 1 + 5 * 3);
    assert!((row[0] - ch0.frequency_hz[i30]).abs() < 1e-12);
    assert!((row[1] - ch0.re[i30]).abs() <= 1e-5 * ch0.re[i30].abs());

    let table = ResonanceTable::from_frf(
        &set,
        &PeakOptions {
            band_hz: Some((20.0, 40.0)),
            ..Default::default()
        },
        &fit,
    );
    assert_eq!(table.modes.len(), 2);
    assert_eq!(table.modes[0].channels, vec!["p0", "p1", "p2"]);
    let md = table.to_markdown();
    assert!(
        md.contains("| p0 | abs(H) | 29.99") || md.contains("| p0 | abs(H) | 30.0"),
        "{md}"
    );
    assert!(md.contains("## Fitted modes"));
    table.write_json(dir.join("res.json")).unwrap();
    let rt: ResonanceTable =
        serde_json::from_str(&std::fs::read_to_string(dir.join("res.json")).unwrap()).unwrap();
    assert!(rt == table, "resonance JSON round trip");

    // stepped-sine sets serialise with coherence null
    let ss = FrfSet {
        channels: vec![FrfChannel::from_complex(
            "a",
            "-",
            vec![1.0, 2.0],
            &[Complex64::new(1.0, 2.0); 2],
        )],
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
    let j: serde_json::Value = serde_json::to_value(&ss).unwrap();
    assert!(j["channels"][0]["coherence"].is_null());
    assert!(frf_csv_string(&ss)
        .unwrap()
        .lines()
        .nth(1)
        .unwrap()
        .ends_with(','));
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn non_finite_values_round_trip_as_null() {
    // rectangular window + mean removal: Gxx(0) = 0 → H1(0) = NaN
    let x: Vec<f64> = (0..4096)
        .map(|i| ((i * 7919) % 101) as f64 - 50.0)
        .collect();
    let y: Vec<f64> = x.iter().map(|v| 2.0 * v).collect();
    let opts = WelchOptions {
        nperseg: Some(256),
        window: Window::Rectangular,
        ..Default::default()
    };
    let set = welch_frf(&x, &[&y], 100.0, &opts).unwrap();
    let dir = std::env::temp_dir().join(format!("carvib-signal-nan-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    assert!(
        !set.channels[0].re[0].is_finite(),
        "expected a non-finite DC line, got {}",
        set.channels[0].re[0]
    );
    let p = dir.join("f.json");
    write_frf_json(&p, &set).unwrap();
    let back = read_frf_json(&p).unwrap();
    assert_eq!(back.channels[0].re.len(), set.channels[0].re.len());
    for (a, b) in back.channels[0].re.iter().zip(&set.channels[0].re) {
        assert!(a == b || (a.is_nan() && !b.is_finite()));
    }
    assert!((back.channels[0].re[10] - 2.0).abs() < 1e-9);
    std::fs::remove_dir_all(&dir).ok();
}
