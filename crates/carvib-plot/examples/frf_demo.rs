//! Demo: band-limited noise → 2-mode system (time domain) → H1, overlaid with the analytic FRF;
//! writes Bode, Im, coherence plots (SVG + PNG), FRF JSON/CSV and the resonance table.
//!
//!     cargo run -p carvib-plot --example frf_demo -- /tmp/frf_demo
use carvib_plot::*;
use carvib_signal::*;
use std::f64::consts::PI;

fn main() -> std::result::Result<(), Box<dyn std::error::Error>> {
    let dir =
        std::path::PathBuf::from(std::env::args().nth(1).unwrap_or_else(|| "frf_demo".into()));
    std::fs::create_dir_all(&dir)?;
    let fs = 500.0;
    let n = 100_000;
    let force = band_limited_noise(
        n,
        fs,
        &NoiseOptions {
            rms: 49.0,
            seed: 1,
            ..Default::default()
        },
    )?;
    let modes = [(30.0, 0.01), (34.0, 0.01)];
    let shapes = [[1.0, 0.6], [0.8, -1.0]];
    // modal RK4, accelerations of 2 points
    let dt = 1.0 / fs;
    let mut acc = vec![vec![0.0; n]; 2];
    for (r, &(fr, z)) in modes.iter().enumerate() {
        let w = 2.0 * PI * fr;
        let a = |x: f64, v: f64, f: f64| shapes[r][0] * f - 2.0 * z * w * v - w * w * x;
        let (mut x, mut v) = (0.0, 0.0);
        for i in 0..n {
            let (f0, f1) = (force[i], *force.get(i + 1).unwrap_or(&force[i]));
            let fm = 0.5 * (f0 + f1);
            let a0 = a(x, v, f0);
            for o in 0..2 {
                acc[o][i] += shapes[r][o] * a0;
            }
            let (k2x, k2v) = (
                v + 0.5 * dt * a0,
                a(x + 0.5 * dt * v, v + 0.5 * dt * a0, fm),
            );
            let (k3x, k3v) = (
                v + 0.5 * dt * k2v,
                a(x + 0.5 * dt * k2x, v + 0.5 * dt * k2v, fm),
            );
            let (k4x, k4v) = (v + dt * k3v, a(x + dt * k3x, v + dt * k3v, f1));
            x += dt / 6.0 * (v + 2.0 * k2x + 2.0 * k3x + k4x);
            v += dt / 6.0 * (a0 + 2.0 * k2v + 2.0 * k3v + k4v);
        }
    }
    let outs: Vec<&[f64]> = acc.iter().map(|v| v.as_slice()).collect();
    let set = welch_frf(
        &force,
        &outs,
        fs,
        &WelchOptions {
            resolution_hz: 0.1,
            ..Default::default()
        },
    )?
    .with_labels(&["front_right", "front_left"], &["(m/s²)/N"; 2])
    .with_input("shaker", "N");
    let f = set.channels[0].frequency_hz.clone();
    let analytic: Vec<Series> = (0..2)
        .map(|o| {
            let v = f
                .iter()
                .map(|&fk| {
                    let w = 2.0 * PI * fk;
                    modes
                        .iter()
                        .enumerate()
                        .map(|(r, &(fr, z))| {
                            let wr = 2.0 * PI * fr;
                            -w * w * shapes[r][o] * shapes[r][0]
                                / Complex64::new(wr * wr - w * w, 2.0 * z * wr * w)
                        })
                        .sum()
                })
                .collect();
            Series::new(&format!("analytic {}", set.channels[o].name), f.clone(), v)
        })
        .collect();
    let sim = series_from_set(&set, "H1 ");
    let opts = PlotOptions {
        title: "shaker FRF (demo)".into(),
        unit: "(m/s²)/N".into(),
        f_range_hz: Some((5.0, 60.0)),
        ..Default::default()
    };
    let overlay = vec![
        sim[0].clone(),
        analytic[0].clone(),
        sim[1].clone(),
        analytic[1].clone(),
    ];
    for ext in ["svg", "png"] {
        plot_bode(dir.join(format!("bode.{ext}")), &overlay, &opts)?;
        plot_imag(dir.join(format!("imag.{ext}")), &overlay, &opts)?;
        plot_coherence(dir.join(format!("coherence.{ext}")), &sim, &opts)?;
    }
    write_frf_json(dir.join("frf.json"), &set)?;
    write_frf_csv(dir.join("frf.csv"), &set)?;
    let vals: Vec<Vec<Complex64>> = set.channels.iter().map(|c| c.values()).collect();
    let refs: Vec<&[Complex64]> = vals.iter().map(|v| v.as_slice()).collect();
    let fit = fit_modes(
        &f,
        &refs,
        &ModalFitOptions {
            f_lo_hz: 20.0,
            f_hi_hz: 45.0,
            n_modes: Some(2),
            ..Default::default()
        },
    )?;
    let table = ResonanceTable::from_frf(
        &set,
        &PeakOptions {
            band_hz: Some((5.0, 60.0)),
            ..Default::default()
        },
        &fit,
    );
    table.write_json(dir.join("resonances.json"))?;
    table.write_markdown(dir.join("resonances.md"))?;
    println!("{}", table.to_markdown());
    println!("wrote {}", dir.display());
    Ok(())
}
