//! Benchmark: H1 + coherence of 14 channels from 200 s at 2 kHz (shaker-scenario size).
//!
//!     cargo run --release -p carvib-signal --example bench_frf
use carvib_signal::*;
use std::time::Instant;

fn main() {
    let fs = 2000.0;
    let n = 400_000; // 200 s
    let nch = 14;
    let t = Instant::now();
    let x = band_limited_noise(
        n,
        fs,
        &NoiseOptions {
            rms: 49.0,
            seed: 1,
            ..Default::default()
        },
    )
    .unwrap();
    println!(
        "band-limited noise, {n} samples: {:.1} ms",
        t.elapsed().as_secs_f64() * 1e3
    );
    // outputs: x through different 2nd-order resonators (+ a little noise)
    let outs: Vec<Vec<f64>> = (0..nch)
        .map(|c| {
            let f0 = 10.0 + 5.0 * c as f64;
            let w = 2.0 * std::f64::consts::PI * f0 / fs;
            let r = 0.995f64;
            let (a1, a2) = (-2.0 * r * w.cos(), r * r);
            let e = band_limited_noise(
                n,
                fs,
                &NoiseOptions {
                    rms: 0.1,
                    seed: 100 + c as u64,
                    f_hi_hz: 1000.0,
                    ..Default::default()
                },
            )
            .unwrap();
            let mut y = vec![0.0; n];
            for i in 0..n {
                let y1 = if i >= 1 { y[i - 1] } else { 0.0 };
                let y2 = if i >= 2 { y[i - 2] } else { 0.0 };
                y[i] = x[i] - a1 * y1 - a2 * y2;
            }
            y.iter().zip(&e).map(|(a, b)| a + b).collect()
        })
        .collect();
    let refs: Vec<&[f64]> = outs.iter().map(|v| v.as_slice()).collect();
    for rule in [SegmentRule::Round, SegmentRule::NextPowerOfTwo] {
        let opts = WelchOptions {
            resolution_hz: 0.25,
            segment_rule: rule,
            ..Default::default()
        };
        let mut best = f64::INFINITY;
        let mut set = None;
        for _ in 0..5 {
            let t = Instant::now();
            set = Some(welch_frf(&x, &refs, fs, &opts).unwrap());
            best = best.min(t.elapsed().as_secs_f64());
        }
        let set = set.unwrap();
        println!(
            "welch_frf H1+coherence, {nch} channels x {n} samples, nperseg {} ({:?}), {} averages: {:.1} ms (best of 5)",
            set.nperseg.unwrap(),
            rule,
            set.averages,
            best * 1e3
        );
    }
}
