//! WAV export of a recording's accelerometer channels (multi-channel 32-bit float) with a
//! JSON sidecar that names the channels and states the scale.

use std::path::{Path, PathBuf};

use crate::{io_err, partial_path, read_recording, RecordError, Result};

/// What [`export_wav`] wrote.
#[derive(Debug, Clone)]
pub struct WavExport {
    pub wav: PathBuf,
    /// `<wav>.json`
    pub sidecar: PathBuf,
    /// Topics, in WAV channel order.
    pub topics: Vec<String>,
    pub sample_rate: u32,
    /// Samples per channel.
    pub frames: usize,
    /// Physical value = sample * scale (the largest |value| over all channels; 1 if all are 0).
    pub scale: f64,
}

/// The sidecar of a WAV file: `<wav>.json`.
pub fn sidecar_path(wav: &Path) -> PathBuf {
    let mut s = wav.as_os_str().to_owned();
    s.push(".json");
    PathBuf::from(s)
}

/// Write the scalar channels whose topic starts with `topics_prefix` (e.g. `"/accel/"`), in
/// recording order, as one multi-channel IEEE-float 32-bit WAV at the recording's sample rate.
///
/// Samples are normalised by one per-file scale (the peak |value| over all exported channels),
/// so they lie in [-1, 1] as audio tools expect; the sidecar `<out>.json` gives the scale,
/// channel names and units (value = sample * scale). Both files are written as `.partial`
/// and renamed at the end; existing files are replaced only when `overwrite` is true.
pub fn export_wav(
    recording: &Path,
    out: &Path,
    overwrite: bool,
    topics_prefix: &str,
) -> Result<WavExport> {
    let sidecar = sidecar_path(out);
    for p in [out, sidecar.as_path()] {
        if p.exists() && !overwrite {
            return Err(RecordError::Exists { path: p.to_owned() });
        }
    }
    if out == recording {
        return Err(RecordError::Usage(format!(
            "{}: the WAV output would replace the recording",
            out.display()
        )));
    }
    let rec = read_recording(recording, None)?;
    let chans: Vec<_> = rec
        .channels
        .iter()
        .filter(|c| c.topic.starts_with(topics_prefix))
        .collect();
    if chans.is_empty() {
        let avail: Vec<&str> = rec.channels.iter().map(|c| c.topic.as_str()).collect();
        return Err(RecordError::Usage(format!(
            "{}: no channel starts with `{topics_prefix}`; it has: {}",
            recording.display(),
            avail.join(", ")
        )));
    }
    let n = chans[0].values.len();
    if let Some(c) = chans
        .iter()
        .find(|c| c.values.len() != n || c.times != chans[0].times)
    {
        return Err(RecordError::Usage(format!(
            "{}: `{}` is not sampled at the same times as `{}`; cannot interleave them into one WAV",
            recording.display(),
            c.topic,
            chans[0].topic
        )));
    }
    if n < 2 {
        return Err(RecordError::Usage(format!(
            "{}: fewer than 2 samples; no sample rate",
            recording.display()
        )));
    }
    let t = &chans[0].times;
    let dt = (t[n - 1] - t[0]) / (n - 1) as f64;
    // Uniform sampling, to the ns rounding of the timestamps.
    if dt.is_nan()
        || dt <= 0.0
        || t.windows(2)
            .any(|w| ((w[1] - w[0]) - dt).abs() > 1e-3 * dt + 2e-9)
    {
        return Err(RecordError::Usage(format!(
            "{}: `{}` is not uniformly sampled; a WAV needs a constant sample rate",
            recording.display(),
            chans[0].topic
        )));
    }
    let rate_exact = 1.0 / dt;
    let sample_rate = rate_exact.round();
    if !(1.0..=u32::MAX as f64).contains(&sample_rate)
        || (rate_exact - sample_rate).abs() > 1e-3 * sample_rate
    {
        return Err(RecordError::Usage(format!(
            "{}: sample rate {rate_exact:.4} Hz is not a whole number of Hz (WAV needs one)",
            recording.display()
        )));
    }
    let sample_rate = sample_rate as u32;
    if let Some(c) = chans
        .iter()
        .find(|c| c.values.iter().any(|v| !v.is_finite()))
    {
        return Err(RecordError::Usage(format!(
            "{}: `{}` has non-finite values",
            recording.display(),
            c.topic
        )));
    }
    let peak = chans
        .iter()
        .flat_map(|c| c.values.iter())
        .fold(0.0f64, |m, v| m.max(v.abs()));
    let scale = if peak > 0.0 { peak } else { 1.0 };

    if let Some(dir) = out.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).map_err(|e| io_err(dir, "cannot create directory", e))?;
    }
    let wav_partial = partial_path(out);
    let spec = hound::WavSpec {
        channels: u16::try_from(chans.len())
            .map_err(|_| RecordError::Usage("too many channels for a WAV".into()))?,
        sample_rate,
        bits_per_sample: 32,
        sample_format: hound::SampleFormat::Float,
    };
    let herr = |e: hound::Error| RecordError::Io {
        path: wav_partial.clone(),
        message: format!("WAV write failed: {e}"),
    };
    let mut w = hound::WavWriter::create(&wav_partial, spec).map_err(herr)?;
    for i in 0..n {
        for c in &chans {
            w.write_sample((c.values[i] / scale) as f32).map_err(herr)?;
        }
    }
    w.finalize().map_err(herr)?;

    let channels: Vec<serde_json::Value> = chans
        .iter()
        .enumerate()
        .map(|(i, c)| serde_json::json!({"index": i, "topic": c.topic, "unit": c.unit, "scale": scale}))
        .collect();
    let json = serde_json::json!({
        "format": "carvib-wav-sidecar/1",
        "recording": recording.display().to_string(),
        "wav": out.file_name().map(|f| f.to_string_lossy().into_owned()),
        "sample_format": "IEEE float 32-bit, interleaved",
        "sample_rate_hz": sample_rate,
        "sample_rate_hz_exact": rate_exact,
        "frames": n,
        "start_time_s": t[0],
        "scale": scale,
        "value_formula": "value[unit] = sample * scale",
        "channels": channels,
    });
    let side_partial = partial_path(&sidecar);
    let text = serde_json::to_string_pretty(&json).expect("json") + "\n";
    std::fs::write(&side_partial, text).map_err(|e| io_err(&side_partial, "cannot write", e))?;
    std::fs::rename(&wav_partial, out)
        .map_err(|e| io_err(out, "cannot rename the .partial file to", e))?;
    std::fs::rename(&side_partial, &sidecar)
        .map_err(|e| io_err(&sidecar, "cannot rename the .partial file to", e))?;
    Ok(WavExport {
        wav: out.to_owned(),
        sidecar,
        topics: chans.iter().map(|c| c.topic.clone()).collect(),
        sample_rate,
        frames: n,
        scale,
    })
}
