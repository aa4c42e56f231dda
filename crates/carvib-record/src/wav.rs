//! WAV export of a recording's accelerometer channels (multi-channel 32-bit float) with a
//! JSON sidecar that names the channels and states the scale.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use crate::output::{self, OutputSet};
use crate::{io_err, read_recording, RecordError, Result};

/// What [`export_wav`] wrote.
#[derive(Debug, Clone)]
pub struct WavExport {
    pub wav: PathBuf,
    /// `<wav>.json`; `None` when the WAV went to a device or FIFO (`/dev/stdout`), which
    /// has no folder to put a sidecar beside.
    pub sidecar: Option<PathBuf>,
    /// Topics, in WAV channel order.
    pub topics: Vec<String>,
    pub sample_rate: u32,
    /// Samples per channel.
    pub frames: usize,
    /// Per channel: physical value = sample * scale (the channel's peak |value|; 1 if all
    /// its samples are 0).
    pub scales: Vec<f64>,
}

impl WavExport {
    /// What `carvib export wav` says: the files, channels, samples and each channel's scale.
    pub fn summary(&self) -> String {
        let mut s = String::new();
        writeln!(
            s,
            "wrote {} ({} channels x {} samples at {} Hz, value = sample * the channel's scale){}",
            self.wav.display(),
            self.topics.len(),
            self.frames,
            self.sample_rate,
            match &self.sidecar {
                Some(p) => format!(" and {}", p.display()),
                None => " (a device: no sidecar)".into(),
            }
        )
        .unwrap();
        for (t, scale) in self.topics.iter().zip(&self.scales) {
            writeln!(s, "  {t}: scale {scale:.6e}").unwrap();
        }
        s
    }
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
/// Each channel is normalised by its own peak |value| (one wild channel does not scale the
/// others to zero), so samples lie in [-1, 1] as audio tools expect; the sidecar
/// `<out>.json` gives the scales, channel names and units (value = sample * scale). A
/// channel whose non-zero samples would become 0 in 32-bit floats is refused (naming the
/// time), as are non-finite values. Both files are staged and renamed into place together
/// ([`crate::output`]); a device or FIFO `out` is written to directly, without a sidecar.
pub fn export_wav(
    recording: &Path,
    out: &Path,
    overwrite: bool,
    topics_prefix: &str,
) -> Result<WavExport> {
    let special = output::is_special(out);
    if out == recording {
        return Err(RecordError::Wav {
            path: out.to_path_buf(),
            why: "the WAV output would replace the recording".into(),
        });
    }
    // Refused before reading anything: existing outputs, a locked or read-only folder.
    let set = if special {
        None
    } else {
        let (dir, name) = output::split_target(out)?;
        let set = OutputSet::open(&dir, overwrite)?;
        let side_name = format!("{name}.json");
        set.refuse_existing(&[&name, &side_name])?;
        Some((set, name, side_name))
    };
    let rec = read_recording(recording, None)?;
    let chans = wav_channels(&rec, recording, topics_prefix)?;
    let (sample_rate, rate_exact) = sample_rate(recording, &chans)?;
    let scales = channel_scales(recording, &chans)?;
    let n = chans[0].values.len();
    let t = &chans[0].times;
    let needed = 44 + 4 * (n * chans.len()) as u64;
    let bytes = encode(recording, &chans, &scales, sample_rate, needed)?;
    let topics: Vec<String> = chans.iter().map(|c| c.topic.clone()).collect();
    let Some((set, name, side_name)) = set else {
        std::fs::OpenOptions::new()
            .write(true)
            .open(out)
            .and_then(|mut f| std::io::Write::write_all(&mut f, &bytes))
            .map_err(|e| match output::is_no_space(&e) {
                true => output::no_space(out, Some(needed)),
                false => io_err(out, "cannot write", e),
            })?;
        return Ok(WavExport {
            wav: out.to_owned(),
            sidecar: None,
            topics,
            sample_rate,
            frames: n,
            scales,
        });
    };
    output::check_space(set.dir(), needed)?;

    let channels: Vec<serde_json::Value> = chans
        .iter()
        .zip(&scales)
        .enumerate()
        .map(|(i, (c, s))| serde_json::json!({"index": i, "topic": c.topic, "unit": c.unit, "scale": s}))
        .collect();
    let json = serde_json::json!({
        "format": "carvib-wav-sidecar/2",
        "recording": recording.display().to_string(),
        "wav": name,
        "sample_format": "IEEE float 32-bit, interleaved",
        "sample_rate_hz": sample_rate,
        "sample_rate_hz_exact": rate_exact,
        "frames": n,
        "start_time_s": t[0],
        "value_formula": "value[unit] = sample * channels[i].scale",
        "channels": channels,
    });
    let text = serde_json::to_string_pretty(&json).expect("json") + "\n";
    let write = |p: PathBuf, b: &[u8]| {
        std::fs::write(&p, b).map_err(|e| match output::is_no_space(&e) {
            true => output::no_space(set.dir(), Some(needed)),
            false => io_err(&p, "cannot write", e),
        })
    };
    write(set.path(&name), &bytes)?;
    write(set.path(&side_name), text.as_bytes())?;
    let dir = set.dir().to_owned();
    set.commit(Some(&[]))?;
    Ok(WavExport {
        wav: out.to_owned(),
        sidecar: Some(dir.join(side_name)),
        topics,
        sample_rate,
        frames: n,
        scales,
    })
}

/// The channels under `prefix`, all sampled at the same times (they are interleaved).
fn wav_channels<'r>(
    rec: &'r crate::Recording,
    recording: &Path,
    topics_prefix: &str,
) -> Result<Vec<&'r crate::Channel>> {
    let chans: Vec<_> = rec
        .channels
        .iter()
        .filter(|c| c.topic.starts_with(topics_prefix))
        .collect();
    if chans.is_empty() {
        let avail: Vec<&str> = rec.channels.iter().map(|c| c.topic.as_str()).collect();
        return Err(RecordError::Wav {
            path: recording.to_path_buf(),
            why: format!(
                "no channel starts with `{topics_prefix}`; it has: {}",
                avail.join(", ")
            ),
        });
    }
    let n = chans[0].values.len();
    if let Some(c) = chans
        .iter()
        .find(|c| c.values.len() != n || c.times != chans[0].times)
    {
        return Err(RecordError::Wav {
            path: recording.to_path_buf(),
            why: format!(
            "`{}` is not sampled at the same times as `{}`; cannot interleave them into one WAV",
                        c.topic,
            chans[0].topic
        ),
        });
    }
    Ok(chans)
}

/// The sample rate (whole Hz, as WAV needs, and as measured) of uniformly sampled times.
fn sample_rate(recording: &Path, chans: &[&crate::Channel]) -> Result<(u32, f64)> {
    let n = chans[0].values.len();
    if n < 2 {
        return Err(RecordError::Wav {
            path: recording.to_path_buf(),
            why: "fewer than 2 samples; no sample rate".into(),
        });
    }
    let t = &chans[0].times;
    let dt = (t[n - 1] - t[0]) / (n - 1) as f64;
    // Uniform sampling, to the ns rounding of the timestamps.
    if let Some(k) = t
        .windows(2)
        .position(|w| ((w[1] - w[0]) - dt).abs() > 1e-3 * dt + 2e-9)
        .filter(|_| dt > 0.0)
    {
        return Err(RecordError::Wav {
            path: recording.to_path_buf(),
            why: format!(
            "`{}` is not uniformly sampled (a step of {:.6} s at t = {:.6} s against {:.6} s on average: a gap); a WAV needs a constant sample rate",
                        chans[0].topic,
            t[k + 1] - t[k],
            t[k],
            dt
        ) });
    }
    if !(dt > 0.0) {
        return Err(RecordError::Wav {
            path: recording.to_path_buf(),
            why: format!("`{}` has no increasing sample times", chans[0].topic),
        });
    }
    let rate_exact = 1.0 / dt;
    let sample_rate = rate_exact.round();
    if !(1.0..=u32::MAX as f64).contains(&sample_rate)
        || (rate_exact - sample_rate).abs() > 1e-3 * sample_rate
    {
        return Err(RecordError::Wav {
            path: recording.to_path_buf(),
            why: format!(
                "sample rate {rate_exact:.4} Hz is not a whole number of Hz (WAV needs one)",
            ),
        });
    }
    let sample_rate = sample_rate as u32;
    Ok((sample_rate, rate_exact))
}

/// Per channel, its peak |value| (1 for an all-zero channel), refusing non-finite values
/// and channels whose small samples would vanish in 32-bit floats.
fn channel_scales(recording: &Path, chans: &[&crate::Channel]) -> Result<Vec<f64>> {
    let mut scales = Vec::with_capacity(chans.len());
    for c in chans {
        if let Some(k) = c.values.iter().position(|v| !v.is_finite()) {
            return Err(RecordError::Wav {
                path: recording.to_path_buf(),
                why: format!(
                    "`{}` has a non-finite value ({}) at t = {:.6} s",
                    c.topic, c.values[k], c.times[k]
                ),
            });
        }
        let (kp, peak) = c.values.iter().enumerate().fold((0, 0.0f64), |m, (i, v)| {
            if v.abs() > m.1 {
                (i, v.abs())
            } else {
                m
            }
        });
        let scale = if peak > 0.0 { peak } else { 1.0 };
        // Below f32's smallest normal number, a sample is flushed or loses its digits.
        if let Some(k) = c
            .values
            .iter()
            .position(|v| *v != 0.0 && (v / scale).abs() < f32::MIN_POSITIVE as f64)
        {
            return Err(RecordError::Wav {
                path: recording.to_path_buf(),
                why: format!(
                "`{}` spans more than 32-bit floats can hold: its peak {peak:e} at t = {:.6} s (a wild sample?) would turn {:e} at t = {:.6} s into 0; leave the channel out with --prefix",
                                c.topic,
                c.times[kp],
                c.values[k],
                c.times[k]
            ) });
        }
        scales.push(scale);
    }
    Ok(scales)
}

/// The WAV file's bytes: interleaved 32-bit float samples, each channel over its scale.
fn encode(
    recording: &Path,
    chans: &[&crate::Channel],
    scales: &[f64],
    sample_rate: u32,
    needed: u64,
) -> Result<Vec<u8>> {
    let n = chans[0].values.len();
    let spec = hound::WavSpec {
        channels: u16::try_from(chans.len()).map_err(|_| RecordError::Wav {
            path: recording.to_path_buf(),
            why: "too many channels for a WAV".into(),
        })?,
        sample_rate,
        bits_per_sample: 32,
        sample_format: hound::SampleFormat::Float,
    };
    let herr = |e: hound::Error| RecordError::Wav {
        path: recording.to_path_buf(),
        why: format!("WAV encoding failed: {e}"),
    };
    // Encoded in memory (the recording is in memory already, as f64): a device or FIFO
    // target cannot seek back to patch the header.
    let mut bytes = std::io::Cursor::new(Vec::with_capacity(needed as usize));
    {
        let mut w = hound::WavWriter::new(&mut bytes, spec).map_err(herr)?;
        for i in 0..n {
            for (c, s) in chans.iter().zip(scales) {
                w.write_sample((c.values[i] / s) as f32).map_err(herr)?;
            }
        }
        w.finalize().map_err(herr)?;
    }
    Ok(bytes.into_inner())
}
