//! The test report (report.md) of a run.
use crate::{AnalysisOutput, Rig, SimulationStats};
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
        rig.describe(&sc.model)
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
    if !stats.stuck_fraction.is_empty() {
        s += "## Suspension friction\n\n| strut | time stuck |\n|---|---|\n";
        for (n, f) in &stats.stuck_fraction {
            let _ = writeln!(s, "| {n} | {:.1} % |", 100.0 * f);
        }
        s += "\n";
    }
    if !an.comfort.is_empty() {
        s += "## Ride comfort (ISO 2631-1 frequency-weighted accelerations)\n\n";
        s += &crate::outputs::comfort_markdown(&an.comfort);
        s += "\nAcceleration PSDs: `psd.csv`.\n\n";
    }
    let coh = an.frf.channels.iter().any(|c| c.coherence.is_some());
    let _ = writeln!(s, "## Resonances\n\nPlots: `bode.svg`, `imag.svg`{}; data: `frf.json`, `frf.csv`, `resonances.json`.\n", if coh { ", `coherence.svg`" } else { "" });
    s += &an.resonances.to_markdown();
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
