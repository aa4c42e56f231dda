//! `carvib export`: convert recordings to other formats.
use std::path::PathBuf;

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
            println!(
                "wrote {} ({} channels x {} samples at {} Hz, value = sample * {:.6e}) and {}",
                x.wav.display(),
                x.topics.len(),
                x.frames,
                x.sample_rate,
                x.scale,
                x.sidecar.display()
            );
            Ok(())
        }
    }
}
