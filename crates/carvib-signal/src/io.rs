//! FRF and resonance-table files (JSON, CSV, markdown).

use crate::modal::{find_peaks, Mode, Peak, PeakKind, PeakOptions};
use crate::{Error, FrfSet, Result};
use std::fmt::Write as _;
use std::path::Path;

/// Write `set` as pretty JSON (the [`FrfSet`] serde format).
pub fn write_frf_json(path: impl AsRef<Path>, set: &FrfSet) -> Result<()> {
    let f = std::io::BufWriter::new(std::fs::File::create(path)?);
    serde_json::to_writer_pretty(f, set)?;
    Ok(())
}

/// Read an FRF JSON file written by [`write_frf_json`] (or by hand in the same format).
pub fn read_frf_json(path: impl AsRef<Path>) -> Result<FrfSet> {
    let f = std::io::BufReader::new(std::fs::File::open(path)?);
    let set: FrfSet = serde_json::from_reader(f)?;
    for c in &set.channels {
        let n = c.frequency_hz.len();
        if let Some((part, found)) = [("re", c.re.len()), ("im", c.im.len())]
            .into_iter()
            .find(|&(_, len)| len != n)
        {
            return Err(Error::Length {
                what: format!("channel {}: {part} values (one per frequency)", c.name),
                found,
                expected: n,
            });
        }
    }
    Ok(set)
}

/// CSV text: header `frequency_hz,<name>_re,<name>_im,<name>_mag,<name>_phase_deg,<name>_coh,...`,
/// one row per frequency line. All channels must share the frequency axis of the first one.
/// The `_coh` cell is empty where a channel has no coherence.
pub fn frf_csv_string(set: &FrfSet) -> Result<String> {
    let mut s = String::from("frequency_hz");
    let Some(first) = set.channels.first() else {
        s.push('\n');
        return Ok(s);
    };
    for c in &set.channels {
        if c.frequency_hz != first.frequency_hz {
            return Err(Error::Malformed {
                what: format!("channel {}: frequency axis", c.name),
                expected: "the frequency axis of the first channel",
            });
        }
        let n = &c.name;
        write!(s, ",{n}_re,{n}_im,{n}_mag,{n}_phase_deg,{n}_coh").unwrap();
    }
    s.push('\n');
    for (i, f) in first.frequency_hz.iter().enumerate() {
        write!(s, "{f}").unwrap();
        for c in &set.channels {
            let (re, im) = (c.re[i], c.im[i]);
            write!(
                s,
                ",{re:e},{im:e},{:e},{:.4}",
                re.hypot(im),
                im.atan2(re).to_degrees()
            )
            .unwrap();
            match &c.coherence {
                Some(v) => write!(s, ",{:.6}", v[i]).unwrap(),
                None => s.push(','),
            }
        }
        s.push('\n');
    }
    Ok(s)
}

/// Write [`frf_csv_string`] to `path`.
pub fn write_frf_csv(path: impl AsRef<Path>, set: &FrfSet) -> Result<()> {
    std::fs::write(path, frf_csv_string(set)?)?;
    Ok(())
}

/// 5 significant digits, plain for 1e-3 ≤ |v| < 1e5, else scientific.
fn sig(v: f64) -> String {
    let a = v.abs();
    if a == 0.0 || !a.is_finite() {
        return format!("{v}");
    }
    if (1e-3..1e5).contains(&a) {
        let d = (4 - a.log10().floor() as i32).max(0) as usize;
        format!("{v:.d$}")
    } else {
        format!("{v:.4e}")
    }
}

/// One row of the resonance table.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ResonanceRow {
    pub channel: String,
    #[serde(flatten)]
    pub peak: Peak,
}

/// One fitted mode in the resonance table.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ModeRow {
    pub frequency_hz: f64,
    pub damping_ratio: f64,
    /// Channel names, in the order of `shape_re/shape_im`.
    pub channels: Vec<String>,
    /// Normalised shape (largest component +1), see [`Mode::shape`].
    pub shape_re: Vec<f64>,
    pub shape_im: Vec<f64>,
    pub stable_orders: usize,
}

/// Resonance table: picked peaks per channel plus (optionally) fitted modes.
#[derive(Debug, Clone, PartialEq, Default, serde::Serialize, serde::Deserialize)]
pub struct ResonanceTable {
    pub peaks: Vec<ResonanceRow>,
    pub modes: Vec<ModeRow>,
}

impl ResonanceTable {
    /// Pick peaks of every channel of `set` with `opts`; attach `modes` (fitted on the channels
    /// of `set` in order, e.g. by [`crate::fit_modes`]).
    pub fn from_frf(set: &FrfSet, opts: &PeakOptions, modes: &[Mode]) -> Self {
        let mut peaks = Vec::new();
        for c in &set.channels {
            for p in find_peaks(&c.frequency_hz, &c.values(), opts) {
                peaks.push(ResonanceRow {
                    channel: c.name.clone(),
                    peak: p,
                });
            }
        }
        let names: Vec<String> = set.channels.iter().map(|c| c.name.clone()).collect();
        let modes = modes
            .iter()
            .map(|m| {
                let s = m.shape();
                ModeRow {
                    frequency_hz: m.frequency_hz,
                    damping_ratio: m.damping_ratio,
                    channels: names.iter().take(s.len()).cloned().collect(),
                    shape_re: s.iter().map(|c| c.re).collect(),
                    shape_im: s.iter().map(|c| c.im).collect(),
                    stable_orders: m.stable_orders,
                }
            })
            .collect();
        ResonanceTable { peaks, modes }
    }

    /// Write as pretty JSON.
    pub fn write_json(&self, path: impl AsRef<Path>) -> Result<()> {
        let f = std::io::BufWriter::new(std::fs::File::create(path)?);
        serde_json::to_writer_pretty(f, self)?;
        Ok(())
    }

    /// Markdown: a peak table (channel, kind, f, |H|, phase, Im sign, ζ half-power) and a
    /// mode table (f, ζ, shape magnitude/phase per channel).
    pub fn to_markdown(&self) -> String {
        let mut s = String::from("## Resonance peaks\n\n| channel | peak of | f [Hz] | abs(H) | phase [deg] | Im sign | zeta half-power |\n|---|---|---|---|---|---|---|\n");
        for r in &self.peaks {
            let p = &r.peak;
            let kind = match p.kind {
                PeakKind::Magnitude => "abs(H)",
                PeakKind::Imaginary => "Im(H)",
            };
            let sign = match p.im_sign {
                1 => "+",
                -1 => "−",
                _ => "0",
            };
            let z = p
                .zeta_half_power
                .map(|z| format!("{z:.4}"))
                .unwrap_or_else(|| "–".into());
            writeln!(
                s,
                "| {} | {} | {:.3} | {} | {:.1} | {} | {} |",
                r.channel,
                kind,
                p.frequency_hz,
                sig(p.magnitude),
                p.phase_deg,
                sign,
                z
            )
            .unwrap();
        }
        if !self.modes.is_empty() {
            s.push_str("\n## Fitted modes\n\n| mode | f [Hz] | zeta | shape (abs ∠deg per channel) |\n|---|---|---|---|\n");
            for (i, m) in self.modes.iter().enumerate() {
                let shape: Vec<String> = m
                    .channels
                    .iter()
                    .zip(m.shape_re.iter().zip(&m.shape_im))
                    .map(|(n, (r, im))| {
                        format!("{n}: {:.3} ∠{:.0}", r.hypot(*im), im.atan2(*r).to_degrees())
                    })
                    .collect();
                writeln!(
                    s,
                    "| {} | {:.3} | {:.5} | {} |",
                    i + 1,
                    m.frequency_hz,
                    m.damping_ratio,
                    shape.join("; ")
                )
                .unwrap();
            }
        }
        s
    }

    /// Write [`Self::to_markdown`] to `path`.
    pub fn write_markdown(&self, path: impl AsRef<Path>) -> Result<()> {
        std::fs::write(path, self.to_markdown())?;
        Ok(())
    }
}
