//! Multisine excitation (issue 15): the BLA of a linear structure equals its linear FRF on
//! the excited lines, with no nonlinear distortion; the transient periods are discarded by
//! the measured criterion.
use carvib_mech::frf::linear_frf;
use carvib_mech::Mechanism;
use carvib_model::{FrictionMode, Scenario};
use carvib_rig::{run_scenario, RigOptions, RunOptions, RunOutcome};
use carvib_signal::FrfSet;
use std::f64::consts::PI;
use std::path::Path;

fn data(name: &str) -> std::path::PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data")
        .join(name)
}

fn run(sc: &Scenario, name: &str) -> RunOutcome {
    let out = std::env::temp_dir().join(format!("carvib-ms-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&out);
    let opts = RunOptions {
        rig: RigOptions {
            threads: 2,
            ..Default::default()
        },
        ..Default::default()
    };
    let r = run_scenario(sc, &out, &opts, &|_| {}).unwrap();
    // A run with drivers writes its analysis settings once, after the blocks (what the
    // drivers did), not a planned record first (docs/recording.md, "Blocks").
    let data = std::fs::read(out.join("recording.mcap")).unwrap();
    let mut names = Vec::new();
    for rec in mcap::read::LinearReader::new(&data).unwrap() {
        if let mcap::records::Record::Metadata(m) = rec.unwrap() {
            names.push(m.name);
        }
    }
    let n = names.iter().filter(|n| *n == "carvib.analysis").count();
    assert_eq!(n, 1, "carvib.analysis written {n} times: {names:?}");
    let _ = std::fs::remove_dir_all(&out);
    r
}

/// The linear FRF on `f`, each line evaluated at f·(1 − (2πf·dt)²/24): the frequency
/// error of carvib's second-order integrator (docs/accuracy.md), which shifts every
/// resonance up by (ωh)²/24 — at a 0.3 %-damped mode enough to move |H| on the flanks by
/// several per cent. `warp = false`: the plain linear FRF.
fn linear(sc: &Scenario, friction: FrictionMode, f: &[f64], warp: bool) -> FrfSet {
    let mech = Mechanism::new(&sc.model).unwrap();
    let lin = mech.linearize(friction);
    let input = carvib_rig::linear_input(sc).unwrap();
    let h = sc.model.simulation.dt;
    let grid: Vec<f64> = f
        .iter()
        .map(|&f| {
            if warp {
                f * (1.0 - (2.0 * PI * f * h).powi(2) / 24.0)
            } else {
                f
            }
        })
        .collect();
    linear_frf(&mech, &lin, &input, &grid)
}

/// Largest relative |H| error over the lines where the linear |H| is above 30 % of its
/// peak (the resonance peaks), over all channels.
fn peak_error(bla: &FrfSet, lin: &FrfSet) -> f64 {
    let mut worst: f64 = 0.0;
    for (b, l) in bla.channels.iter().zip(&lin.channels) {
        let (hb, hl) = (b.magnitude(), l.magnitude());
        let peak = hl.iter().cloned().fold(0.0, f64::max);
        for i in 0..hb.len() {
            if hl[i] > 0.3 * peak {
                worst = worst.max((hb[i] / hl[i] - 1.0).abs());
            }
        }
    }
    worst
}

#[test]
fn linear_multisine_bla_is_the_linear_frf_with_no_distortion() {
    let sc = carvib_model::load_scenario(&data("biw_multisine.toml")).unwrap();
    let r = run(&sc, "biw");
    let bla = &r.analysis.frf;
    assert_eq!(bla.estimator, "multisine BLA");
    let f = bla.channels[0].frequency_hz.clone();
    // 20–70 Hz at 0.25 Hz: every excited line, the same as the linear FRF's.
    assert_eq!(f.len(), 201);
    let plain = peak_error(bla, &linear(&sc, FrictionMode::Stuck, &f, false));
    let warped = peak_error(bla, &linear(&sc, FrictionMode::Stuck, &f, true));
    println!(
        "simulated {:.1} s; |H| at the peaks: {:.2} % from the linear FRF, {:.3} % with the integrator's frequency error; {:?}",
        r.stats.duration_s,
        100.0 * plain,
        100.0 * warped,
        r.stats.block_reports
    );
    assert!(warped < 0.01, "{warped}");
    // The transient was measured, not assumed: the realisations stopped before their bound
    // (2 × (8 + 2) periods of 4 s).
    assert!(r.stats.duration_s < 60.0, "{}", r.stats.duration_s);
    // Linear structure: no nonlinear distortion, the total variance is the noise variance
    // (here the residue of the transient), both tiny against the BLA.
    for c in &bla.channels {
        let peak = c.magnitude().into_iter().fold(0.0, f64::max);
        let tv = c.total_variance.as_ref().unwrap();
        let nv = c.noise_variance.as_ref().unwrap();
        let t_max = tv.iter().cloned().fold(0.0, f64::max).sqrt();
        let n_max = nv.iter().cloned().fold(0.0, f64::max).sqrt();
        println!(
            "{}: σ_total {:.1e}, σ_noise {:.1e} of the peak",
            c.name,
            t_max / peak,
            n_max / peak
        );
        assert!(
            t_max < 0.01 * peak,
            "{}: σ_total {t_max} vs peak {peak}",
            c.name
        );
        // Over the realisations the BLA varies as much as over the periods (no
        // distortion): the median ratio of the variances is of order 1 (2 realisations).
        let mut ratio: Vec<f64> = tv.iter().zip(nv).map(|(t, n)| t / n).collect();
        ratio.sort_by(f64::total_cmp);
        let med = ratio[ratio.len() / 2];
        println!("{}: median σ²_total/σ²_noise {med:.2}", c.name);
        assert!(med < 5.0, "{}: {med}", c.name);
    }
}

#[test]
fn sliding_friction_shows_as_nonlinear_distortion_above_the_noise() {
    let sc = carvib_model::load_scenario(&data("hydropuls_multisine.toml")).unwrap();
    let r = run(&sc, "hydropuls");
    let bla = &r.analysis.frf;
    println!(
        "simulated {:.1} s; {:?}; warnings {:?}",
        r.stats.duration_s, r.stats.block_reports, r.analysis.warnings
    );
    let median = |mut v: Vec<f64>| {
        v.sort_by(f64::total_cmp);
        v[v.len() / 2]
    };
    for c in &bla.channels {
        let h = c.magnitude();
        let tv = c.total_variance.as_ref().unwrap();
        let nv = c.noise_variance.as_ref().unwrap();
        let ratio = median(tv.iter().zip(nv).map(|(t, n)| t / n).collect());
        let rel = median(tv.iter().zip(&h).map(|(t, h)| t.sqrt() / h).collect());
        println!(
            "{}: median σ²_total/σ²_noise {ratio:.1}, median σ_total/|BLA| {rel:.3}",
            c.name
        );
        if c.name.starts_with("body_front") {
            // The struts under the excited axle stick and slip: the BLA varies from one
            // random-phase realisation to the next far more than from period to period.
            assert!(ratio > 10.0, "{}: {ratio}", c.name);
            assert!(rel > 0.01, "{}: {rel}", c.name);
        }
    }
}

#[test]
fn one_schroeder_realisation_gives_the_bla_with_its_noise_variance_only() {
    let mut sc = carvib_model::load_scenario(&data("biw_multisine.toml")).unwrap();
    let carvib_model::Rig::Shaker(s) = &mut sc.rig else {
        panic!("shaker scenario")
    };
    let carvib_model::ShakerExcitation::Multisine(m) = &mut s.excitation else {
        panic!("multisine shaker")
    };
    m.phases = carvib_signal::multisine::Phases::Schroeder;
    m.realisations = 1;
    let r = run(&sc, "schroeder");
    let bla = &r.analysis.frf;
    assert!(bla.channels.iter().all(|c| c.total_variance.is_none()));
    assert!(bla.channels.iter().all(|c| c.noise_variance.is_some()));
    assert!(r.analysis.files.iter().any(|p| p.ends_with("bla.png")));
    let f = bla.channels[0].frequency_hz.clone();
    let warped = peak_error(bla, &linear(&sc, FrictionMode::Stuck, &f, true));
    assert!(warped < 0.01, "{warped}");
}
