//! Timing of fit_modes on a shaker-sized problem: 14 channels, 5–100 Hz at 0.25 Hz, 6 modes.
//!
//!     cargo run --release -p carvib-signal --example bench_modal
use carvib_signal::*;
use std::f64::consts::PI;
use std::time::Instant;

fn main() {
    let modes = [
        (12.0, 0.05),
        (18.0, 0.03),
        (30.0, 0.003),
        (31.5, 0.003),
        (55.0, 0.01),
        (80.0, 0.02),
    ];
    let nch = 14;
    let f: Vec<f64> = (20..=400).map(|i| i as f64 * 0.25).collect();
    let frfs: Vec<Vec<Complex64>> = (0..nch)
        .map(|o| {
            f.iter()
                .map(|&fk| {
                    let w = 2.0 * PI * fk;
                    let mut h = Complex64::new(0.0, 0.0);
                    for (r, &(fr, z)) in modes.iter().enumerate() {
                        let wr = 2.0 * PI * fr;
                        let phi_o = ((r + 1) as f64 * (o as f64 + 0.5) * 0.7).sin();
                        let phi_0 = ((r + 1) as f64 * 0.35).sin();
                        h += phi_o * phi_0 / Complex64::new(wr * wr - w * w, 2.0 * z * wr * w);
                    }
                    -w * w * h
                })
                .collect()
        })
        .collect();
    let refs: Vec<&[Complex64]> = frfs.iter().map(|v| v.as_slice()).collect();
    let t = Instant::now();
    let fit = fit_modes(
        &f,
        &refs,
        &ModalFitOptions {
            f_lo_hz: 5.0,
            f_hi_hz: 100.0,
            n_modes: Some(6),
            ..Default::default()
        },
    )
    .unwrap();
    println!(
        "fit_modes, {nch} channels x {} lines, orders 4..=32: {:.0} ms",
        f.len(),
        t.elapsed().as_secs_f64() * 1e3
    );
    for m in &fit {
        println!(
            "  f {:.4} Hz  zeta {:.5}  stable in {} orders",
            m.frequency_hz, m.damping_ratio, m.stable_orders
        );
    }
}
