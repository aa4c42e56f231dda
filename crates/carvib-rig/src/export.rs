//! `carvib export uff`: the FRFs of a `frf.json`, a recording or a scenario (its linear
//! FRFs on the analysis lines) as UFF 58 records, one per channel, written as one output
//! ([`carvib_record::output`]: refused if it exists, staged, renamed into place).
use std::path::{Path, PathBuf};

use carvib_analysis::uff::Uff58;
use carvib_record::output;

/// Why there is nothing to export.
#[derive(Debug, thiserror::Error)]
pub enum ExportError {
    #[error(transparent)]
    Rig(#[from] crate::Error),
    /// A response-only recording: PSDs, no FRFs.
    #[error("{}: {what} has no FRF channels: nothing to export (a response-only recording has PSDs, not FRFs)", input.display())]
    NoFrfChannels { input: PathBuf, what: String },
    #[error("{}: channel `{channel}` has no finite FRF line: nothing to export for it", input.display())]
    NoFiniteLine { input: PathBuf, channel: String },
    #[error("{}: output and input are the same file", .0.display())]
    SameFile(PathBuf),
    #[error(transparent)]
    Output(#[from] carvib_record::RecordError),
    #[error("writing {}", path.display())]
    Write {
        path: PathBuf,
        #[source]
        source: carvib_analysis::Error,
    },
}

/// What [`export_uff`] wrote: the records, and what they are the FRFs of.
#[derive(Debug, Clone)]
pub struct UffExport {
    pub records: Vec<Uff58>,
    pub what: String,
}

/// Writes the FRFs of `input` to `out` as UFF 58 (`binary`: 58b). Refused before any work
/// when `out` exists (unless `overwrite`) or its folder is locked or read-only; a device or
/// FIFO `out` is written to directly. A full disk is said for the folder (or the device).
pub fn export_uff(
    input: &Path,
    out: &Path,
    binary: bool,
    overwrite: bool,
) -> Result<UffExport, ExportError> {
    if out == input {
        return Err(ExportError::SameFile(out.to_path_buf()));
    }
    let set = if output::is_special(out) {
        None
    } else {
        let (dir, name) = output::split_target(out)?;
        let set = output::OutputSet::open(&dir, overwrite)?;
        set.refuse_existing(&[&name])?;
        Some((set, name))
    };
    let (records, what) = uff_records(input, binary)?;
    let (target, full) = match &set {
        Some((set, name)) => (set.path(name), set.dir().to_path_buf()),
        None => (out.to_path_buf(), out.to_path_buf()),
    };
    if let Err(e) = carvib_analysis::uff::write_uff58(&target, &records) {
        if output::is_no_space(&e) {
            return Err(output::no_space(&full, None).into());
        }
        let path = out.to_path_buf();
        return Err(ExportError::Write { path, source: e });
    }
    if let Some((set, _)) = set {
        set.commit(Some(&[]))?;
    }
    Ok(UffExport { records, what })
}

/// The FRFs of `input` as UFF 58 (`binary`: 58b) records, and what they are the FRFs of.
pub fn uff_records(input: &Path, binary: bool) -> Result<(Vec<Uff58>, String), ExportError> {
    // A scenario: its linear FRFs on the analysis lines.
    let is_toml = input.extension().is_some_and(|e| e == "toml");
    let lines: Vec<f64> = if is_toml {
        let sc = carvib_model::load_scenario(input).map_err(crate::Error::from)?;
        let an = &sc.analysis;
        carvib_signal::frequency_grid(an.band[0], an.band[1], an.resolution_hz)
    } else {
        Vec::new()
    };
    let (frf_set, what) = crate::model_frf(input, &lines)?;
    if frf_set.channels.is_empty() {
        let input = input.to_path_buf();
        return Err(ExportError::NoFrfChannels { input, what });
    }
    let recs = carvib_analysis::frf_to_uff(&frf_set, binary).map_err(crate::Error::from)?;
    if let Some(r) = recs.iter().find(|r| r.data.is_empty()) {
        return Err(ExportError::NoFiniteLine {
            input: input.to_path_buf(),
            channel: r.id[0].clone(),
        });
    }
    Ok((recs, what))
}

#[cfg(test)]
mod tests {
    use super::*;
    use carvib_signal::{FrfChannel, FrfSet};

    #[test]
    fn one_record_per_channel_and_a_channel_without_finite_lines_is_named() {
        let dir = std::env::temp_dir().join(format!("carvib-rig-export-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let ch = |name: &str, re: f64| FrfChannel {
            name: name.into(),
            unit: "m/s^2/N".into(),
            frequency_hz: vec![1.0, 2.0, 3.0],
            re: vec![re; 3],
            im: vec![0.5; 3],
            coherence: None,
            gyy: None,
            noise_variance: None,
            total_variance: None,
        };
        let p = dir.join("frf.json");
        let set = FrfSet::new(vec![ch("a", 1.0), ch("b", 2.0)], "H1", 1.0, 1);
        carvib_signal::write_frf_json(&p, &set).unwrap();
        let (recs, _) = uff_records(&p, false).unwrap();
        assert_eq!(recs.len(), 2);
        assert_eq!((recs[1].id[0].as_str(), recs[1].data.len()), ("b", 3));
        let bad = FrfSet::new(vec![ch("a", 1.0), ch("c", f64::NAN)], "H1", 1.0, 1);
        carvib_signal::write_frf_json(&p, &bad).unwrap();
        let e = uff_records(&p, false).unwrap_err();
        std::fs::remove_dir_all(&dir).unwrap();
        assert!(
            matches!(&e, ExportError::NoFiniteLine { channel, .. } if channel == "c"),
            "{e}"
        );
    }
}
