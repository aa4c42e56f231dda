//! Time to a converged FRF (issue 15, docs/performance.md): runs shaker scenarios (Welch
//! noise, multisine) and reports simulated time, wall time and the |H| error against the
//! linear FRF (suspension stuck) at the lightly damped peaks.
//!
//!     cargo run --release -p carvib-rig --example bench_time_to_frf -- \
//!         scenes/shaker.toml scenes/shaker_multisine.toml
//!
//! Error metric: every FRF line within the half-power band f_n(1 ± ζ) (at least the
//! nearest line) of each linear mode with ζ < 4 %, on every channel where the linear |H|
//! there is at least 10 % of that channel's peak; |H| relative error against the linear
//! FRF on the same lines — plain, and with the lines moved by the integrator's frequency
//! error f·(1 − (2πf·dt)²/24) (docs/accuracy.md), which is not the estimator's.
use carvib_mech::frf::linear_frf;
use carvib_mech::Mechanism;
use carvib_rig::{run_scenario, RunOptions};
use std::f64::consts::PI;

fn main() {
    let files: Vec<String> = std::env::args().skip(1).collect();
    for file in &files {
        let sc = carvib_model::load_scenario(file.as_ref()).expect("scenario");
        let out = std::env::temp_dir().join(format!("carvib-bench-ttf-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&out);
        let t = std::time::Instant::now();
        let r = run_scenario(&sc, &out, &RunOptions::default(), &|_| {}).expect("run");
        let wall = t.elapsed().as_secs_f64();
        let frf = &r.analysis.frf;
        let mech = Mechanism::new(&sc.model).unwrap();
        let lin = mech.linearize(carvib_model::FrictionMode::Stuck);
        let modes = mech.modes(&lin);
        let input = carvib_rig::linear_input(&sc).unwrap();
        let f = frf.channels[0].frequency_hz.clone();
        let h = sc.model.simulation.dt;
        let warped: Vec<f64> = f
            .iter()
            .map(|&f| f * (1.0 - (2.0 * PI * f * h).powi(2) / 24.0))
            .collect();
        let plain = linear_frf(&mech, &lin, &input, &f);
        let warp = linear_frf(&mech, &lin, &input, &warped);
        let df = if f.len() > 1 { f[1] - f[0] } else { 1.0 };
        let (lo, hi) = (f[0], f[f.len() - 1]);
        let mut errs = [Vec::new(), Vec::new()];
        let mut worst = [(0.0f64, String::new()), (0.0, String::new())];
        for m in modes
            .iter()
            .filter(|m| !m.overdamped && m.damping_ratio < 0.04)
            .filter(|m| m.frequency_hz >= lo && m.frequency_hz <= hi)
        {
            let half = (m.damping_ratio * m.frequency_hz).max(0.5 * df);
            for (i, &fi) in f.iter().enumerate() {
                if (fi - m.frequency_hz).abs() > half + 1e-9 {
                    continue;
                }
                for (k, set) in [&plain, &warp].iter().enumerate() {
                    for (c, l) in frf.channels.iter().zip(&set.channels) {
                        let hl = l.magnitude();
                        let peak = hl.iter().cloned().fold(0.0, f64::max);
                        if hl[i] < 0.1 * peak {
                            continue;
                        }
                        let e = c.magnitude()[i] / hl[i] - 1.0;
                        errs[k].push(e);
                        if e.abs() > worst[k].0 {
                            worst[k] = (e.abs(), format!("{} {:.2} Hz", c.name, fi));
                        }
                    }
                }
            }
        }
        let rms = |v: &[f64]| (v.iter().map(|e| e * e).sum::<f64>() / v.len().max(1) as f64).sqrt();
        println!(
            "{file}: simulated {:.1} s, wall {:.1} s (simulation {:.1} s, FRF {:.2} s), {} lines, estimator {}",
            r.stats.duration_s,
            wall,
            r.stats.wall_s,
            r.analysis_s,
            f.len(),
            frf.estimator
        );
        println!(
            "  |H| error at the lightly damped peaks ({} line/channel pairs): max {:.2} % ({}), rms {:.2} %; with the integrator's frequency error: max {:.2} % ({}), rms {:.2} %",
            errs[0].len(),
            100.0 * worst[0].0,
            worst[0].1,
            100.0 * rms(&errs[0]),
            100.0 * worst[1].0,
            worst[1].1,
            100.0 * rms(&errs[1])
        );
        let _ = std::fs::remove_dir_all(&out);
    }
}
