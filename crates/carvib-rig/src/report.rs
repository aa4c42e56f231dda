//! The test report (report.md) of a run.
use crate::{Rig, SimulationStats};
use carvib_analysis::AnalysisOutput;
use carvib_mech::linear::Mode;
use carvib_model::Scenario;
use std::fmt::Write as _;

pub(crate) fn markdown(
    sc: &Scenario,
    rig: &dyn Rig,
    stats: &SimulationStats,
    an: &AnalysisOutput,
    modes: &[Mode],
    analysis_s: f64,
) -> String {
    let mut s = String::new();
    let m = &sc.model.simulation;
    let _ = writeln!(s, "# {} — carvib test report\n", sc.name);
    let _ = writeln!(
        s,
        "Scenario `{}`, model *{}*, seed {}.\n\nRig: {}.\n",
        sc.model.source_texts[0].0.display(),
        sc.model.name,
        sc.seed,
        rig.declaration(sc).description
    );
    let _ = writeln!(s, "Simulated {:.1} s ({} steps in {} block{}) at dt = {} s ({} substep), {} Hz output: {:.1} s wall ({:.3} s per simulated s); FRFs in {:.2} s.\n",
        stats.duration_s, stats.steps, stats.blocks, if stats.blocks > 1 { "s" } else { "" },
        m.dt, m.substeps, m.sample_rate, stats.wall_s, stats.wall_s / stats.duration_s, analysis_s);
    let _ = writeln!(
        s,
        "Largest body rotation from the design position: {:.4} deg.\n",
        stats.max_rotation_deg
    );
    for w in &an.warnings {
        let _ = writeln!(s, "> Note: {w}\n");
    }
    s += &schedule_markdown(stats);
    if !stats.stuck_fraction.is_empty() {
        s += "## Suspension friction\n\n| strut | time stuck |\n|---|---|\n";
        for (n, f) in &stats.stuck_fraction {
            let _ = writeln!(s, "| {n} | {:.1} % |", 100.0 * f);
        }
        s += "\n";
    }
    if !an.comfort.is_empty() {
        s += "## Ride comfort (ISO 2631-1 frequency-weighted accelerations)\n\n";
        s += &carvib_analysis::comfort_markdown(&an.comfort);
        s += "\nAcceleration PSDs: `psd.csv`.\n\n";
    }
    if an.frf.channels.is_empty() {
        // A response-only test (a drive over a level road or an obstacle): no FRF.
        s += "No FRFs: the excitation of this test is no steady input to refer them to (a level road or a single obstacle); its results are the response PSDs, the ride comfort and the rig's own section below.\n\n";
        return s + &linear_modes_section(sc, modes);
    }
    let coh = an.frf.channels.iter().any(|c| c.coherence.is_some());
    let _ = writeln!(s, "## Resonances\n\nPlots: `bode.svg`, `imag.svg`{}; data: `frf.json`, `frf.csv`, `resonances.json`.\n", if coh { ", `coherence.svg`" } else { "" });
    s += "### Mode table\n\nOne row per resonance across channels: the frequency and damping (LSCF fit where it converged, else the half-power width of the peaks), the linear mode whose sensor shape matches the operational deflection shape at that frequency best (MAC), and what deforms in it (largest strain-energy share).\n\n";
    s += &mode_table(an, modes);
    s += "\n### Per channel\n\n";
    s += &an.resonances.to_markdown();
    s += &linear_modes_section(sc, modes);
    s
}

/// The linear modes in the analysis band.
fn linear_modes_section(sc: &Scenario, modes: &[Mode]) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "\n## Linear modes ({:?} friction), `carvib modes`\n\n| mode | f [Hz] | ζ [%] | label |\n|---|---|---|---|",
        sc.analysis.friction
    );
    for (i, md) in modes.iter().enumerate().filter(|(_, m)| {
        m.frequency_hz >= sc.analysis.band[0] && m.frequency_hz <= sc.analysis.band[1]
    }) {
        let _ = writeln!(
            s,
            "| {} | {:.3} | {:.2} | {} |",
            i + 1,
            md.frequency_hz,
            100.0 * md.damping_ratio,
            md.label
        );
    }
    s
}

/// One row per resonance: (frequency, damping) from the fitted modes, or from magnitude
/// peaks grouped across channels (within 3 %) when the fit found none.
fn resonances(an: &AnalysisOutput) -> Vec<(f64, Option<f64>)> {
    if !an.resonances.modes.is_empty() {
        return an
            .resonances
            .modes
            .iter()
            .map(|m| (m.frequency_hz, Some(m.damping_ratio)))
            .collect();
    }
    let mut peaks: Vec<(f64, Option<f64>)> = an
        .resonances
        .peaks
        .iter()
        .filter(|p| p.peak.kind == carvib_signal::PeakKind::Magnitude)
        .map(|p| (p.peak.frequency_hz, p.peak.zeta_half_power))
        .collect();
    peaks.sort_by(|a, b| a.0.total_cmp(&b.0));
    let mut groups: Vec<Vec<(f64, Option<f64>)>> = Vec::new();
    for p in peaks {
        match groups.last_mut() {
            Some(g) if p.0 <= g[0].0 * 1.03 => g.push(p),
            _ => groups.push(vec![p]),
        }
    }
    groups
        .into_iter()
        .map(|g| {
            let f = g.iter().map(|p| p.0).sum::<f64>() / g.len() as f64;
            let mut z: Vec<f64> = g.iter().filter_map(|p| p.1).collect();
            z.sort_by(f64::total_cmp);
            (f, z.get(z.len() / 2).copied())
        })
        .collect()
}

pub(crate) fn mode_table(an: &AnalysisOutput, modes: &[Mode]) -> String {
    use carvib_signal::Complex64;
    let frf = &an.frf;
    let mut s = String::from("| f [Hz] | ζ [%] | linear mode | f linear [Hz] | MAC | main deflection |\n|---|---|---|---|---|---|\n");
    let Some(c0) = frf.channels.first() else {
        return s;
    };
    for (f, zeta) in resonances(an) {
        // Operational deflection shape: the FRF of every channel at the nearest line.
        let k = c0
            .frequency_hz
            .iter()
            .enumerate()
            .min_by(|a, b| (a.1 - f).abs().total_cmp(&(b.1 - f).abs()))
            .map(|x| x.0)
            .unwrap_or(0);
        let ods: Vec<Complex64> = frf
            .channels
            .iter()
            .map(|c| Complex64::new(c.re[k], c.im[k]))
            .collect();
        let best = modes
            .iter()
            .enumerate()
            .filter(|(_, m)| !m.overdamped && (m.frequency_hz - f).abs() <= 0.25 * f)
            .map(|(i, m)| {
                let shape: Vec<Complex64> = frf
                    .channels
                    .iter()
                    .map(|c| {
                        m.sensors
                            .iter()
                            .find(|x| x.name == c.name)
                            .map(|x| Complex64::new(x.re, x.im))
                            .unwrap_or_default()
                    })
                    .collect();
                (i, m, carvib_signal::mac(&ods, &shape))
            })
            .max_by(|a, b| a.2.total_cmp(&b.2));
        let z = zeta
            .map(|z| format!("{:.2}", 100.0 * z))
            .unwrap_or_else(|| "–".into());
        match best {
            Some((i, m, mac)) => {
                let defl = m
                    .strain_energy
                    .first()
                    .map(|e| format!("{} ({:.0} %)", e.element, 100.0 * e.share))
                    .unwrap_or_default();
                let _ = writeln!(
                    s,
                    "| {f:.3} | {z} | {} {} | {:.3} | {mac:.2} | {defl} |",
                    i + 1,
                    m.label,
                    m.frequency_hz
                );
            }
            None => {
                let _ = writeln!(s, "| {f:.3} | {z} | – | – | – | – |");
            }
        }
    }
    s
}

/// What a data-driven excitation did (multisine transients, adaptive settling).
fn schedule_markdown(stats: &SimulationStats) -> String {
    let mut s = String::new();
    if stats.block_reports.is_empty() {
        return s;
    }
    let mut steps: Vec<(carvib_signal::SineStep, carvib_analysis::AdaptiveStep)> = Vec::new();
    let mut seen = 0;
    for r in &stats.block_reports {
        if r.get("periods_simulated").is_some() {
            if s.is_empty() {
                s += "## Multisine realisations\n\n| realisation | periods simulated | first steady period |\n|---|---|---|\n";
            }
            let _ = writeln!(
                s,
                "| {} | {} | {} |",
                seen, r["periods_simulated"], r["first_steady_period"]
            );
            seen += 1;
        } else if let Ok(v) = serde_json::from_value::<
            Vec<(carvib_signal::SineStep, carvib_analysis::AdaptiveStep)>,
        >(r.clone())
        {
            for (st, q) in v {
                if steps.last().is_none_or(|(l, _)| st.index > l.index) {
                    steps.push((st, q));
                }
            }
        }
    }
    if !s.is_empty() {
        s += "\n";
    }
    if !steps.is_empty() {
        let settle: f64 = steps.iter().map(|(_, q)| q.settle_s).sum();
        let measure: f64 = steps.iter().map(|(_, q)| q.measure_s).sum();
        let unconverged: Vec<String> = steps
            .iter()
            .filter(|(_, q)| !q.converged)
            .map(|(st, _)| format!("{:.1} Hz", st.frequency_hz))
            .collect();
        let _ = writeln!(
            s,
            "## Adaptive settling\n\n{} steps: {:.1} s settling, {:.1} s measuring (recorded steps; per step in `schedule.json`). {} step{} reached the maximum settling time{}{}.\n",
            steps.len(),
            settle,
            measure,
            unconverged.len(),
            if unconverged.len() == 1 { "" } else { "s" },
            if unconverged.is_empty() { "" } else { ": " },
            unconverged.join(", ")
        );
    }
    s
}
