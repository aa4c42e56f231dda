//! `carvib export`: recordings and FRFs in other tools' formats (WAV, UFF 58).
use std::path::{Path, PathBuf};

use anyhow::Context;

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
    let x = carvib_rig::export_uff(input, out, binary, overwrite)?;
    let said = carvib_analysis::tables::uff_export_text(out, &x.records, &x.what, binary);
    print!("{said}");
    Ok(())
}
