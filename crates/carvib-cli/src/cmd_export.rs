//! `carvib export`: recordings and FRFs in other tools' formats (WAV, UFF 58).
use std::path::{Path, PathBuf};

use anyhow::{bail, Context};

#[derive(clap::Subcommand, Debug)]
pub enum ExportCmd {
    /// Accelerometer channels as a multi-channel 32-bit float WAV (plus `<out>.json` sidecar
    /// naming the channels, units and the scale: value = sample * scale).
    Wav {
        /// The recording (`.mcap`) to read.
        recording: PathBuf,
        /// Output WAV file [default: the recording's path with extension `.wav`].
        #[arg(long, short)]
        out: Option<PathBuf>,
        /// Replace existing output files.
        #[arg(long)]
        overwrite: bool,
        /// Export the scalar channels whose topic starts with this.
        #[arg(long, default_value = "/accel/")]
        prefix: String,
    },
    /// FRFs as Universal File Format dataset 58 (ASCII) or 58b (binary), one record per
    /// channel, so they open in laboratory software and round-trip through `carvib compare`.
    Uff {
        /// The FRFs: a `frf.json`, a recording (`.mcap`, FRFs as `carvib frf` computes them)
        /// or a scenario (`.toml`, its linear FRFs on the analysis lines).
        input: PathBuf,
        /// Output file [default: the input's path with extension `.uff`].
        #[arg(long, short)]
        out: Option<PathBuf>,
        /// Binary 58b instead of ASCII 58.
        #[arg(long)]
        binary: bool,
        /// Replace an existing output file.
        #[arg(long)]
        overwrite: bool,
    },
}

pub fn run(cmd: ExportCmd) -> anyhow::Result<()> {
    match cmd {
        ExportCmd::Wav {
            recording,
            out,
            overwrite,
            prefix,
        } => {
            let out = out.unwrap_or_else(|| recording.with_extension("wav"));
            let x = carvib_record::export_wav(&recording, &out, overwrite, &prefix)
                .with_context(|| format!("exporting {} to WAV", recording.display()))?;
            print!("{}", x.summary());
            Ok(())
        }
        ExportCmd::Uff {
            input,
            out,
            binary,
            overwrite,
        } => {
            let out = out.unwrap_or_else(|| input.with_extension("uff"));
            export_uff(&input, &out, binary, overwrite)
        }
    }
}

fn export_uff(input: &Path, out: &Path, binary: bool, overwrite: bool) -> anyhow::Result<()> {
    use carvib_record::output;
    if out == input {
        bail!("{}: output and input are the same file", out.display());
    }
    // Refused before any work: an existing output, a locked or read-only folder. A device
    // or FIFO is written to directly (never replaced by a regular file).
    let special = output::is_special(out);
    let set = if special {
        None
    } else {
        let (dir, name) = output::split_target(out)?;
        let set = output::OutputSet::open(&dir, overwrite)?;
        set.refuse_existing(&[&name])?;
        Some((set, name))
    };
    // A scenario: its linear FRFs on the analysis lines.
    let is_toml = input.extension().is_some_and(|e| e == "toml");
    let lines: Vec<f64> = if is_toml {
        let sc = carvib_model::load_scenario(input)?;
        carvib_signal::frequency_grid(
            sc.analysis.band[0],
            sc.analysis.band[1],
            sc.analysis.resolution_hz,
        )
    } else {
        Vec::new()
    };
    let (frf_set, what) = carvib_rig::model_frf(input, &lines)?;
    if frf_set.channels.is_empty() {
        bail!(
            "{}: {what} has no FRF channels: nothing to export (a response-only recording has PSDs, not FRFs)",
            input.display()
        );
    }
    let recs = carvib_analysis::frf_to_uff(&frf_set, binary)?;
    if let Some(r) = recs.iter().find(|r| r.data.is_empty()) {
        bail!(
            "{}: channel `{}` has no finite FRF line: nothing to export for it",
            input.display(),
            r.id[0]
        );
    }
    // Staged into the folder's unit, or written directly to a device; a full disk is said
    // for the folder (or the device).
    let (target, full) = match &set {
        Some((set, name)) => (set.path(name), set.dir().to_path_buf()),
        None => (out.to_path_buf(), out.to_path_buf()),
    };
    if let Err(e) = carvib_analysis::uff::write_uff58(&target, &recs) {
        if output::is_no_space(&e) {
            return Err(output::no_space(&full, None).into());
        }
        return Err(e).with_context(|| format!("writing {}", out.display()));
    }
    if let Some((set, _)) = set {
        set.commit(Some(&[]))?;
    }
    print!(
        "{}",
        carvib_analysis::tables::uff_export_text(out, &recs, &what, binary)
    );
    Ok(())
}
