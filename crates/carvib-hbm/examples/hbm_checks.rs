//! Diagnostic: what the local checks miss and what they cost, on one level of a scenario.
//! `cargo run --release -p carvib-hbm --example hbm_checks -- SCENE LEVEL`
//! Prints the CPU time of the sweep and of each check (all lines / local lines), the
//! largest |μ| difference between the grouped (64 exponentials) and the per-sample
//! monodromy, and the 2H change found by the local and by the full selection.
use carvib_hbm::checks::{self, Checks};
use carvib_hbm::vehicle::{HbmOptions, VehicleHbm};

mod common;
use common::cpu;

fn main() {
    let a: Vec<String> = std::env::args().collect();
    let sc = carvib_model::load_scenario(std::path::Path::new(&a[1])).unwrap();
    let level: f64 = a[2].parse().unwrap();
    let o = HbmOptions::default();
    let t0 = cpu();
    let v = VehicleHbm::new(&sc, &o).unwrap();
    let t1 = cpu();
    let lines = v.sweep(level).unwrap();
    let t2 = cpu();
    println!(
        "setup {:.2} s CPU, sweep {:.2} s CPU ({} lines)",
        t1 - t0,
        t2 - t1,
        lines.len()
    );
    // The same sweep with a fresh Jacobian at every Newton step (no chord steps).
    let mut vn = v.clone();
    vn.hbm.reuse_jacobian = false;
    let t3 = cpu();
    let ln = vn.sweep(level).unwrap();
    let t4 = cpu();
    let mut dh: f64 = 0.0;
    for (a, b) in lines.iter().zip(&ln) {
        for o in 0..v.output_names.len() {
            let (x, y) = (v.h1(a, o).norm(), v.h1(b, o).norm());
            dh = dh.max((x - y).abs() / y.max(1e-300));
        }
    }
    let its =
        |l: &[carvib_hbm::vehicle::Line]| l.iter().map(|x| x.solution.iterations).sum::<usize>();
    println!(
        "sweep without chord steps {:.2} s CPU; iterations {} (chord) vs {}; max |H1| difference {dh:.2e}",
        t4 - t3,
        its(&lines),
        its(&ln)
    );
    // The same sweep factorising the whole Jacobian (tyre blocks included) at every refresh.
    let mut vf = v.clone();
    vf.hbm.reduced_jacobian = false;
    let t5 = cpu();
    let lf = vf.sweep(level).unwrap();
    let t6 = cpu();
    let mut df: f64 = 0.0;
    for (a, b) in lines.iter().zip(&lf) {
        for o in 0..v.output_names.len() {
            let (x, y) = (v.h1(a, o).norm(), v.h1(b, o).norm());
            df = df.max((x - y).abs() / y.max(1e-300));
        }
    }
    println!(
        "sweep with the full Jacobian {:.2} s CPU; iterations {} (reduced) vs {}; max |H1| difference {df:.2e}",
        t6 - t5,
        its(&lines),
        its(&lf)
    );
    let mut full = v.hbm.clone();
    full.floquet_intervals = usize::MAX;
    let (mut neutral, mut reported) = (std::collections::BTreeSet::new(), 0.0f64);
    let (mut tg, mut tf, mut dmu, mut verdicts) = (0.0, 0.0, 0.0f64, 0);
    let mut worst_nonneutral: f64 = 0.0;
    let mut unstable = Vec::new();
    for l in &lines {
        let c = cpu();
        let g = v.hbm.floquet(&l.solution);
        let c2 = cpu();
        let f = full.floquet(&l.solution);
        tf += cpu() - c2;
        tg += c2 - c;
        // Every multiplier, by modulus, not only the largest (the neutral wheel spin).
        let sorted = |h: &carvib_hbm::Hbm| {
            let mut m: Vec<f64> = h
                .multipliers(&l.solution)
                .unwrap()
                .iter()
                .map(|z| z.norm())
                .collect();
            m.sort_by(f64::total_cmp);
            m
        };
        if std::env::var("SHOW")
            .is_ok_and(|f| (f.parse::<f64>().unwrap() - l.frequency_hz).abs() < 1e-6)
        {
            let (a, b) = (sorted(&v.hbm), sorted(&full));
            // Reference: the same coefficients sampled 4× finer, one exponential per sample.
            let mut fine = carvib_hbm::Hbm::new(
                v.hbm.model.clone(),
                v.hbm.elements.clone(),
                v.hbm.fourier.harmonics,
                4 * v.hbm.fourier.samples,
            )
            .unwrap();
            fine.floquet_intervals = usize::MAX;
            let c = sorted(&fine);
            for k in (0..a.len()).rev() {
                println!(
                    "  {:.2} Hz |mu| grouped {:.6}  per sample {:.6}  per sample at 4N {:.6}",
                    l.frequency_hz, a[k], b[k], c[k]
                );
            }
        }
        for (a, b) in sorted(&v.hbm).iter().zip(sorted(&full)) {
            dmu = dmu.max((a - b).abs());
        }
        let second = sorted(&full)
            .into_iter()
            .filter(|m| (m - 1.0).abs() > 1e-6)
            .fold(0.0, f64::max);
        worst_nonneutral = worst_nonneutral.max(second);
        neutral.insert(f.neutral);
        reported = reported.max(f.max_multiplier);
        verdicts += usize::from(g.stable != f.stable);
        if !f.stable {
            unstable.push(l.frequency_hz);
        }
    }
    println!(
        "floquet all lines: grouped {tg:.2} s, per sample {tf:.2} s CPU; max |mu| diff {dmu:.2e}, verdicts differing {verdicts}; largest non-neutral |mu| {worst_nonneutral:.4}; unstable (per sample) at {unstable:?}"
    );
    println!("reported max |mu| (neutral ones set aside: {neutral:?} per line) {reported:.4}");
    for ch in [Checks::Local, Checks::All] {
        let c = cpu();
        let on = checks::stability_lines(&v, &lines, ch);
        for &i in &on {
            let _ = v.hbm.floquet(&lines[i].solution);
        }
        let c2 = cpu();
        let idx = checks::harmonics_lines(&v, &lines, ch);
        let (w, at) = checks::harmonics_check(&v, &o, &lines, &idx).unwrap();
        let c3 = cpu();
        println!(
            "{ch:?}: floquet on {} lines {:.2} s CPU; 2H on {} lines {:.2} s CPU, largest change {w:.2e} at {at:?} Hz",
            on.len(),
            c2 - c,
            idx.len(),
            c3 - c2
        );
    }
}
