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
    if out == input {
        bail!("{}: output and input are the same file", out.display());
    }
    if out.exists() && !overwrite {
        bail!("{} exists (use --overwrite)", out.display());
    }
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
    let (set, what) = carvib_rig::model_frf(input, &lines)?;
    let recs = carvib_rig::frf_to_uff(&set, binary)?;
    // Written beside and renamed into place: never a half-written file under the name.
    let tmp = out.with_extension("uff.partial");
    if let Err(e) = carvib_signal::uff::write_uff58(&tmp, &recs) {
        let _ = std::fs::remove_file(&tmp);
        return Err(e).with_context(|| format!("writing {}", out.display()));
    }
    std::fs::rename(&tmp, out).with_context(|| format!("writing {}", out.display()))?;
    println!(
        "wrote {} ({} FRFs of {what} as UFF 58{}; node = channel number, +Z, reference node 0)",
        out.display(),
        recs.len(),
        if binary { "b" } else { "" }
    );
    for r in &recs {
        println!("  node {:3} {}  {}", r.rsp_node, r.rsp_label(), r.id[0]);
    }
    Ok(())
}
