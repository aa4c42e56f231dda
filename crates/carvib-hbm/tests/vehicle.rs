//! The vehicle on the hydropuls: with the friction removed the harmonic balance is the
//! linear (sliding) FRF; with sliders that never slip it is the linear FRF with the
//! slider springs added, and within their compliance of the stuck (locked) one.
use carvib_hbm::checks::{self, Checks};
use carvib_hbm::vehicle::{FrictionTreatment, HbmOptions, VehicleHbm};
use carvib_mech::frf::linear_frf;
use carvib_mech::linear::FrictionMode;
use carvib_mech::Mechanism;
use carvib_signal::FrfSet;

fn scenario(name: &str) -> carvib_model::Scenario {
    let p = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../scenes")
        .join(name);
    carvib_model::load_scenario(&p).unwrap()
}

/// max over channels and lines of |a − b| over the largest |b| of all channels (the
/// windscreen's response to the out-of-phase posts is zero by symmetry, 1e-10 of noise).
fn max_rel_diff(a: &FrfSet, b: &FrfSet) -> f64 {
    let mut worst: f64 = 0.0;
    let peak = b
        .channels
        .iter()
        .flat_map(|c| c.magnitude())
        .fold(0.0, f64::max);
    for (ca, cb) in a.channels.iter().zip(&b.channels) {
        assert_eq!(ca.name, cb.name);
        assert_eq!(ca.frequency_hz, cb.frequency_hz);
        let (va, vb) = (ca.values(), cb.values());
        for (x, y) in va.iter().zip(&vb) {
            worst = worst.max((x - y).norm() / peak);
        }
    }
    worst
}

#[test]
fn friction_removed_and_never_slipping_equal_the_linear_frfs() {
    let sc = scenario("hydropuls_front.toml");
    let mech = Mechanism::new(&sc.model).unwrap();
    let opts = HbmOptions {
        harmonics: 3,
        samples: 16,
        friction: FrictionTreatment::Removed,
        tyres: false,
        ..Default::default()
    };
    let v = VehicleHbm::new(&sc, &opts).unwrap();
    assert_eq!(v.lines.len(), 126);
    let lin = mech.linearize(FrictionMode::Sliding);
    let hbm = v.frf_set(&v.sweep(1.0).unwrap());
    let reference = linear_frf(&mech, &lin, &v.input, &v.lines);
    let d = max_rel_diff(&hbm, &reference);
    println!("removed vs linear sliding: {d:.2e}");
    assert!(d < 1e-9, "{d:e}");

    // Never slipping: the linear model plus the Jenkins springs on the friction DOFs.
    let stuck = VehicleHbm::new(
        &sc,
        &HbmOptions {
            friction: FrictionTreatment::NeverSlip,
            ..opts.clone()
        },
    )
    .unwrap();
    let lines = stuck.sweep(1.0).unwrap();
    assert!(lines
        .iter()
        .all(|l| l.solution.stuck_fraction.iter().all(|&s| s == 1.0)));
    let hbm = stuck.frf_set(&lines);
    let mut lin_kt = lin.clone();
    for (c, &d) in lin.kept.iter().enumerate() {
        if mech.dofs[d].friction.is_some() {
            lin_kt.k[(c, c)] += opts.slider_stiffness_factor * lin.k[(c, c)].abs();
        }
    }
    let d = max_rel_diff(&hbm, &linear_frf(&mech, &lin_kt, &v.input, &v.lines));
    // The slider springs (10³ × the DOF's stiffness) cost three digits of conditioning.
    println!("never slipping vs linear + slider springs: {d:.2e}");
    assert!(d < 1e-8, "{d:e}");
    // ... and the stuck (locked) linearisation is their stiff limit.
    let locked = mech.linearize(FrictionMode::Stuck);
    let d = max_rel_diff(&hbm, &linear_frf(&mech, &locked, &v.input, &v.lines));
    println!("never slipping vs linear stuck: {d:.2e}");
    assert!(d < 1e-2, "{d:e}");
}

#[test]
fn strut_friction_makes_the_body_mode_level_dependent_as_in_the_time_domain() {
    // |H| of body_front_left at 6 and 7 Hz from the time-domain stepped sine
    // (`carvib run scenes/hydropuls_front.toml --levels 1,2`, 2026-12-20, debug build;
    // docs/harmonic-balance.md): the reference. The linear sliding FRF misses 6 Hz by 17 %.
    let reference = [(1.0, [1.7750, 0.7784]), (2.0, [1.4586, 0.6150])];
    let sc = scenario("hydropuls_front.toml");
    let mut v = VehicleHbm::new(&sc, &HbmOptions::default()).unwrap();
    v.lines = (0..=10).map(|i| 5.0 + 0.2 * i as f64).collect();
    let o = v
        .output_names
        .iter()
        .position(|n| n == "body_front_left")
        .unwrap();
    let mut stuck = Vec::new();
    for (level, want) in reference {
        let lines = v.sweep(level).unwrap();
        for (f, w) in [(6.0, want[0]), (7.0, want[1])] {
            let l = lines
                .iter()
                .find(|l| (l.frequency_hz - f).abs() < 1e-9)
                .unwrap();
            let h = v.h1(l, o).norm();
            println!(
                "×{level} {f} Hz: HBM {h:.4}, time domain {w:.4} ({:+.2} %)",
                100.0 * (h / w - 1.0)
            );
            assert!((h / w - 1.0).abs() < 0.03);
        }
        stuck.push(lines[5].solution.stuck_fraction[0]);
    }
    // More slip at the higher level.
    assert!(stuck[1] < stuck[0], "{stuck:?}");
}

#[test]
fn a_rig_without_a_sine_is_refused_with_the_time_domain_fallback() {
    for name in ["shaker.toml", "hydropuls_front_multisine.toml"] {
        let e = VehicleHbm::new(&scenario(name), &HbmOptions::default())
            .err()
            .unwrap_or_else(|| panic!("{name} accepted"))
            .to_string();
        assert!(
            e.contains("needs a sine") && e.contains("carvib run"),
            "{name}: {e}"
        );
    }
}

#[test]
fn strut_stick_share_and_the_high_lines_match_the_converged_time_domain() {
    // References from the time-domain stepped sine, 2026-12-20 (docs/harmonic-balance.md):
    // stuck share of the measure window of a front strut (|v| < 1e-4 m/s) at 10 Hz,
    // `carvib run scenes/hydropuls_front.toml --levels 0.5,1` (dt = 1 ms): 1.000 / 0.400.
    // The earlier friction law (peak 90 N, not the 120 N breakaway) gave 0.805 / 0.297.
    let sc = scenario("hydropuls_front.toml");
    let mut v = VehicleHbm::new(&sc, &HbmOptions::default()).unwrap();
    v.lines = vec![9.6, 9.8, 10.0];
    for (level, want) in [(0.5, 1.0), (1.0, 0.400)] {
        let lines = v.sweep(level).unwrap();
        let s = lines[2].solution.stuck_fraction[1];
        println!("×{level} 10 Hz: front strut stuck {s:.3}, time domain {want:.3}");
        assert!((s - want).abs() < 0.03, "{s}");
    }
    // |H1| of body_front_left at ×1 from the stepped sine at dt = 0.25 ms (the 1 ms run,
    // the shipped reference, is 2.1 % lower / 3.9 % higher here: its own step-size error).
    let o = v
        .output_names
        .iter()
        .position(|n| n == "body_front_left")
        .unwrap();
    for (band, f, want, at_1ms) in [
        (vec![19.4, 19.6], 19.6, 1.2599, 1.2338),
        (vec![28.8, 29.0], 29.0, 0.027708, 0.028787),
    ] {
        v.lines = band;
        let lines = v.sweep(1.0).unwrap();
        let l = lines
            .iter()
            .find(|l| (l.frequency_hz - f).abs() < 1e-9)
            .unwrap();
        let h = v.h1(l, o).norm();
        println!(
            "{f} Hz: HBM {h:.5}, time domain dt 0.25 ms {want:.5} ({:+.2} %), dt 1 ms {at_1ms:.5} ({:+.2} %)",
            100.0 * (h / want - 1.0),
            100.0 * (h / at_1ms - 1.0)
        );
        assert!((h / want - 1.0).abs() < 0.015);
    }
}

#[test]
fn local_checks_cover_the_slip_onsets_and_the_grouped_monodromy_matches_the_per_sample_one() {
    // ×1, 5.0–6.2 Hz: the rear struts stick the whole period up to 5.2 Hz and the front
    // ones up to 5.6 Hz, then slip (hbm.json of the full sweep).
    let sc = scenario("hydropuls_front.toml");
    let mut v = VehicleHbm::new(&sc, &HbmOptions::default()).unwrap();
    v.lines = (0..=6).map(|i| 5.0 + 0.2 * i as f64).collect();
    let lines = v.sweep(1.0).unwrap();
    let share = |i: usize, k: usize| lines[i].solution.stuck_fraction[k];
    assert_eq!((share(1, 2), share(3, 0)), (1.0, 1.0));
    assert!(share(2, 2) < 1.0 && share(4, 0) < 1.0);
    // Distortion is not reported for an output at a node of the forced shape (first
    // harmonic < 1e-3 of the line's largest): a ratio to ~0 read ~1e6 in hbm.md. The
    // others are the harmonic ratio of vehicle.rs, finite.
    let mut at_node = 0;
    for l in &lines {
        let d = carvib_hbm::report::line_distortion(&v, l);
        let first: Vec<f64> = l.solution.outputs.iter().map(|y| y[1].norm()).collect();
        let big = first.iter().copied().fold(0.0, f64::max);
        for (k, dk) in d.iter().enumerate() {
            assert_eq!(
                dk.is_none(),
                first[k] < 1e-3 * big,
                "{} Hz, output {k}",
                l.frequency_hz
            );
            at_node += dk.is_none() as usize;
            assert!(dk.is_none_or(|x| x.is_finite() && x >= 0.0));
        }
    }
    println!(
        "outputs at a node (distortion not reported): {at_node} of {}",
        lines.len() * v.output_names.len()
    );
    let local = checks::stability_lines(&v, &lines, Checks::Local);
    // Onsets between lines 1|2 and 3|4, each with its neighbours: lines 0..=5 (and the
    // first line, the backstop, the largest response).
    for i in 0..=5 {
        assert!(local.contains(&i), "line {i} not in {local:?}");
    }
    assert_eq!(
        checks::stability_lines(&v, &lines, Checks::All),
        (0..lines.len()).collect::<Vec<_>>()
    );
    assert!(checks::stability_lines(&v, &lines, Checks::Off).is_empty());
    assert!(checks::harmonics_lines(&v, &lines, Checks::Off).is_empty());
    assert!(
        checks::harmonics_lines(&v, &lines, Checks::Local).contains(&checks::peak_line(&v, &lines))
    );
    // The monodromy from 64 tangent-averaged intervals against one exponential per sample
    // (256) at 6.0 Hz, where both strut pairs slip: the five largest multipliers, which
    // decide stability (measured: to 3.5e-4; the mid-range friction-damped ones, 0.4–0.9,
    // are off by up to 0.1 — docs/harmonic-balance.md). Both laws: the hybrid default's
    // exact law on this line (its groups never span a slider's stick/slip switch), and
    // the smooth law's solution of it.
    assert_eq!(
        lines[5].friction, "exact",
        "6.0 Hz ×1 is refined by the exact law"
    );
    let mut smooth = VehicleHbm::new(
        &sc,
        &HbmOptions {
            friction: FrictionTreatment::Smooth,
            ..Default::default()
        },
    )
    .unwrap();
    smooth.lines = v.lines.clone();
    let smooth_lines = smooth.sweep(1.0).unwrap();
    for (h, s) in [
        (v.hbm_for(&lines[5]), &lines[5].solution),
        (smooth.hbm_for(&smooth_lines[5]), &smooth_lines[5].solution),
    ] {
        let mut per_sample = h.clone();
        per_sample.floquet_intervals = usize::MAX;
        let sorted = |h: &carvib_hbm::Hbm| {
            let mut m: Vec<f64> = h.multipliers(s).unwrap().iter().map(|z| z.norm()).collect();
            m.sort_by(|a, b| b.total_cmp(a));
            m
        };
        let (a, b) = (sorted(h), sorted(&per_sample));
        let d = a[..5]
            .iter()
            .zip(&b[..5])
            .map(|(x, y)| (x - y).abs())
            .fold(0.0, f64::max);
        println!(
            "6.0 Hz: five largest multipliers, grouped {:?} vs per sample {:?} (max diff {d:.2e})",
            &a[..5],
            &b[..5]
        );
        assert!(d < 1e-3, "{d:e}");
        assert_eq!(h.floquet(s).stable, per_sample.floquet(s).stable);
    }
    let (s, hbm) = (&smooth_lines[5].solution, smooth.hbm_for(&smooth_lines[5]));
    let a = {
        let mut m: Vec<f64> = hbm
            .multipliers(s)
            .unwrap()
            .iter()
            .map(|z| z.norm())
            .collect();
        m.sort_by(|a, b| b.total_cmp(a));
        m
    };
    // The reported maximum leaves out the structurally neutral multiplier (the damped free
    // wheel spin: one constant displacement no spring or element sees) and is the largest
    // of the others — independently: the largest with |μ − 1| > 1e-6.
    let f = hbm.floquet(s);
    assert_eq!(f.neutral, 1, "{f:?}");
    assert!(
        (a[0] - 1.0).abs() < 1e-6,
        "largest |mu| {} is not the neutral 1",
        a[0]
    );
    let others = hbm
        .multipliers(s)
        .unwrap()
        .iter()
        .filter(|z| (**z - 1.0).norm() > 1e-6)
        .map(|z| z.norm())
        .fold(0.0, f64::max);
    assert!(
        f.max_multiplier < 1.0 && (f.max_multiplier - others).abs() < 1e-12,
        "{f:?} vs {others}"
    );
}

#[test]
fn a_line_where_newton_stalls_is_recovered_converged_and_matches_the_time_domain() {
    // Rear scenario ×1: the front struts begin to slip at 5.4 Hz (stuck 1.0 at 5.2, 0.60 at
    // 5.4, 0.48 at 5.6 Hz); at 5.6 Hz Newton from the extrapolated guess fails, and a
    // restart from the 5.4 Hz solution stalls at a relative residual of 6e-4 — which the
    // sweep must not accept as a restart: the line is recovered by continuation and
    // converged. Reference: the time-domain stepped sine at dt = 0.25 ms (`carvib run` of
    // hydropuls_rear.toml with simulation.dt = 2.5e-4, --levels 1, release, 2026-12-21):
    // |H| of body_front_left / body_rear_left at 5.6 Hz.
    let reference = [1.6583, 1.8368];
    // The smooth law: this is the sweep's recovery path (the hybrid default refines the
    // line afterwards); at the tolerance of session 5, 1e-10 (at the default 1e-8 plain
    // Newton reaches 2.7e-9 in its 40th iteration here).
    let sc = scenario("hydropuls_rear.toml");
    let smooth = HbmOptions {
        friction: FrictionTreatment::Smooth,
        tolerance: 1e-10,
        ..Default::default()
    };
    let mut v = VehicleHbm::new(&sc, &smooth).unwrap();
    v.lines = vec![5.0, 5.2, 5.4, 5.6];
    let lines = v.sweep(1.0).unwrap();
    for l in &lines {
        println!(
            "{} Hz: {} ({} iterations, residual {:.1e})",
            l.frequency_hz, l.method, l.solution.iterations, l.solution.residual
        );
    }
    let l = &lines[3];
    assert_ne!(l.method, "newton");
    assert!(l.solution.residual <= 1e-10, "{}", l.solution.residual);
    assert!(lines[1].solution.stuck_fraction[0] == 1.0 && l.solution.stuck_fraction[0] < 0.6);
    for (name, want) in ["body_front_left", "body_rear_left"].iter().zip(reference) {
        let o = v.output_names.iter().position(|n| n == name).unwrap();
        let h = v.h1(l, o).norm();
        println!(
            "{name} 5.6 Hz: HBM {h:.4}, time domain {want:.4} ({:+.2} %)",
            100.0 * (h / want - 1.0)
        );
        assert!((h / want - 1.0).abs() < 0.03);
    }
}

#[test]
fn smoothed_friction_lines_next_to_a_whole_period_stick_are_flagged() {
    // Front ×0.5: the smoothed law misses the 0.25 ms time domain by +6.1 % at 6.0 Hz and
    // +5.6 % at 6.4 Hz (docs/harmonic-balance.md, session 5), next to the front struts'
    // whole-period stick ending (5.8 | 6.0 Hz) and the rear struts' one beginning
    // (6.4 | 6.6 Hz): with `--friction smooth` both lines must carry the report's warning;
    // 10 Hz, far from any change of the stick pattern, must not. The hybrid default
    // re-solves them with the exact law: no warning left.
    let sc = scenario("hydropuls_front.toml");
    let smooth = HbmOptions {
        friction: FrictionTreatment::Smooth,
        ..Default::default()
    };
    let mut v = VehicleHbm::new(&sc, &smooth).unwrap();
    v.lines = vec![5.6, 5.8, 6.0, 6.2, 6.4, 6.6];
    let lines = v.sweep(0.5).unwrap();
    let flagged = carvib_hbm::report::stick_onset_lines(&lines);
    println!("{flagged:?}");
    assert!(flagged.contains(&"6.00".to_string()) && flagged.contains(&"6.40".to_string()));
    v.lines = vec![9.8, 10.0, 10.2];
    let lines = v.sweep(0.5).unwrap();
    assert!(carvib_hbm::report::stick_onset_lines(&lines).is_empty());
    let mut h = VehicleHbm::new(&sc, &HbmOptions::default()).unwrap();
    h.lines = vec![5.6, 5.8, 6.0, 6.2, 6.4, 6.6];
    let lines = h.sweep(0.5).unwrap();
    for l in &lines {
        println!(
            "hybrid {} Hz: {} ({})",
            l.frequency_hz, l.friction, l.method
        );
    }
    for l in &lines[2..5] {
        let refined = l.near_stick_onset && l.friction == "exact";
        assert!(refined, "{} Hz", l.frequency_hz);
    }
    let left = carvib_hbm::report::stick_onset_lines(&lines);
    assert!(!left.contains(&"6.00".to_string()) && !left.contains(&"6.40".to_string()));
}
