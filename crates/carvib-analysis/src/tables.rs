//! The printed tables of the analysis commands: the resonance summary of an FRF set, the
//! time-domain against linear peak table (`carvib frf --linear --compare`) and the
//! correlation summary of `carvib compare`.
use std::fmt::Write as _;
use std::path::Path;

use carvib_signal::{PeakKind, ResonanceTable};

use crate::{CompareRow, Correlation};

/// Short resonance summary: the magnitude peaks, one line each.
pub fn resonance_summary(table: &ResonanceTable) -> String {
    let mut s = String::new();
    for r in table
        .peaks
        .iter()
        .filter(|r| r.peak.kind == PeakKind::Magnitude)
    {
        let z = r
            .peak
            .zeta_half_power
            .map(|z| format!("ζ {:.2} %", 100.0 * z))
            .unwrap_or_default();
        writeln!(
            s,
            "  {:<24} {:>8.3} Hz  |H| {:.4e}  {}",
            r.channel, r.peak.frequency_hz, r.peak.magnitude, z
        )
        .unwrap();
    }
    if !table.modes.is_empty() {
        let fs: Vec<String> = table
            .modes
            .iter()
            .map(|m| {
                format!(
                    "{:.2} Hz ({:.2} %)",
                    m.frequency_hz,
                    100.0 * m.damping_ratio
                )
            })
            .collect();
        writeln!(s, "  fitted modes: {}", fs.join(", ")).unwrap();
    }
    s
}

/// What `carvib frf` says of a recording's analysis (taking `elapsed_s`): the channels,
/// lines and estimator with the resonance summary, or for a response-only recording (no
/// input to refer FRFs to) that it has PSDs and ride comfort.
pub fn recording_frf_text(input: &Path, r: &crate::AnalysisOutput, elapsed_s: f64) -> String {
    if r.frf.channels.is_empty() {
        return format!(
            "{}: response-only recording (no FRF): acceleration PSDs and ride comfort, {:.2} s\n",
            input.display(),
            elapsed_s
        );
    }
    let lines = r.frf.channels[0].frequency_hz.len();
    let mut s = format!(
        "{}: {} channels, {} lines ({}), {:.2} s\n",
        input.display(),
        r.frf.channels.len(),
        lines,
        r.frf.estimator,
        elapsed_s
    );
    s += &resonance_summary(&r.resonances);
    s
}

/// The peaks of a time-domain `frf.json` (`compared`) against the linear FRF, one line each.
pub fn compare_rows_text(compared: &Path, rows: &[CompareRow]) -> String {
    let mut s = String::new();
    writeln!(
        s,
        "compared with {}: {} peaks",
        compared.display(),
        rows.len()
    )
    .unwrap();
    for r in rows {
        if let (Some(fl), Some(dm)) = (r.f_linear_hz, r.dmag_percent) {
            writeln!(
                s,
                "  {:<24} {:>8.3} Hz (linear {:>8.3})  |H| {:+.1} %",
                r.channel, r.f_time_hz, fl, dm
            )
            .unwrap();
        } else {
            writeln!(
                s,
                "  {:<24} {:>8.3} Hz (no linear peak nearby)",
                r.channel, r.f_time_hz
            )
            .unwrap();
        }
    }
    s
}

/// The title that heads every plot of a comparison: the file names (not paths).
pub fn compare_title(measured: &Path, simulated: &Path) -> String {
    let name = |p: &Path| {
        p.file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_else(|| p.display().to_string())
    };
    format!("{} vs {}", name(measured), name(simulated))
}

/// The summary of a correlation: the measured file and its channels, the model side,
/// shared channels, band and unit, what was left unpaired, the mode-pair table, unpaired
/// model modes and notes.
pub fn correlation_summary(
    c: &Correlation,
    measured: &Path,
    measured_channels: usize,
    model: &str,
) -> String {
    let mut s = String::new();
    writeln!(
        s,
        "measured: {} ({} channels)",
        measured.display(),
        measured_channels
    )
    .unwrap();
    for o in &c.channel_origin {
        writeln!(s, "  {o}").unwrap();
    }
    writeln!(s, "model: {model}").unwrap();
    writeln!(
        s,
        "{} shared channels, {:.2}-{:.2} Hz, unit {}; {} test modes, {} model modes fitted",
        c.channels.len(),
        c.band_hz.0,
        c.band_hz.1,
        c.unit,
        c.test_modes.len(),
        c.model_modes.len()
    )
    .unwrap();
    let list = |v: &[String]| {
        if v.is_empty() {
            "none".to_string()
        } else {
            v.join(", ")
        }
    };
    writeln!(
        s,
        "  model sensors not measured: {}",
        list(&c.unmeasured_sensors)
    )
    .unwrap();
    writeln!(
        s,
        "  measured channels without a model sensor: {}",
        list(&c.unmatched_measured)
    )
    .unwrap();
    writeln!(
        s,
        "  map entries matching no record: {}",
        list(&c.unused_map_entries)
    )
    .unwrap();
    s += &c.pair_table_text();
    for m in c.analysis_modes.iter().filter(|m| m.pair.is_none()) {
        writeln!(
            s,
            "  model mode {:8.3} Hz {:<22}: {}",
            m.frequency_hz, m.label, m.status
        )
        .unwrap();
    }
    for n in &c.notes {
        writeln!(s, "note: {n}").unwrap();
    }
    s
}

/// What `carvib export uff` says: the file, the records of `what` and each record's node.
pub fn uff_export_text(out: &Path, recs: &[crate::uff::Uff58], what: &str, binary: bool) -> String {
    let mut s = String::new();
    writeln!(
        s,
        "wrote {} ({} FRFs of {what} as UFF 58{}; node = channel number, +Z, reference node 0)",
        out.display(),
        recs.len(),
        if binary { "b" } else { "" }
    )
    .unwrap();
    for r in recs {
        writeln!(s, "  node {:3} {}  {}", r.rsp_node, r.rsp_label(), r.id[0]).unwrap();
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn peaks_without_a_linear_partner_say_so() {
        let row = |f_linear_hz: Option<f64>| CompareRow {
            channel: "seat_z".into(),
            f_time_hz: 1.25,
            f_linear_hz,
            df_hz: None,
            mag_time: 1.0,
            mag_linear: None,
            dmag_percent: f_linear_hz.map(|_| -2.04),
        };
        let t = compare_rows_text(Path::new("frf.json"), &[row(Some(1.3)), row(None)]);
        let want = format!(
            "compared with frf.json: 2 peaks\n  {:<24} {:>8.3} Hz (linear {:>8.3})  |H| -2.0 %\n  {:<24} {:>8.3} Hz (no linear peak nearby)\n",
            "seat_z", 1.25, 1.3, "seat_z", 1.25
        );
        assert_eq!(t, want);
    }
}
