//! Fast reader for scalar channels: reads the summary (channels, chunk indexes, statistics,
//! metadata indexes), then decompresses every chunk and parses message records directly.

use std::collections::BTreeMap;
use std::path::Path;

use crate::{io_err, proto, Channel, RecordError, Recording, Result};

fn format_err(path: &Path, message: impl Into<String>) -> RecordError {
    RecordError::Format { path: path.to_owned(), message: message.into() }
}

pub(crate) fn read(path: &Path, topics: Option<&[&str]>) -> Result<Recording> {
    if path.extension().is_some_and(|e| e == "partial") {
        return Err(format_err(
            path,
            "this is an unfinished recording (`.partial`: the run was interrupted or is still running)",
        ));
    }
    let buf = match std::fs::read(path) {
        Ok(b) => b,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound && crate::partial_path(path).exists() => {
            return Err(RecordError::Io {
                path: path.to_owned(),
                message: format!(
                    "not found; only the unfinished {} exists (the run was interrupted or is still running)",
                    crate::partial_path(path).display()
                ),
            })
        }
        Err(e) => return Err(io_err(path, "cannot read", e)),
    };
    if !buf.starts_with(mcap::MAGIC) {
        return Err(format_err(path, "not an MCAP file (bad magic)"));
    }
    if buf.len() < 2 * mcap::MAGIC.len() + 29 || !buf.ends_with(mcap::MAGIC) {
        return Err(format_err(path, "truncated MCAP file (no footer: the writer did not finish)"));
    }
    let summary = mcap::Summary::read(&buf)
        .map_err(|e| format_err(path, format!("damaged MCAP summary: {e}")))?
        .ok_or_else(|| format_err(path, "MCAP file has no summary section (cannot index it)"))?;

    // Scalar channels.
    let mut scalar: Vec<(u16, &str, String)> = summary
        .channels
        .values()
        .filter(|c| c.schema.as_ref().is_some_and(|s| s.name == proto::SCALAR_SCHEMA_NAME))
        .map(|c| (c.id, c.topic.as_str(), c.metadata.get("unit").cloned().unwrap_or_default()))
        .collect();
    scalar.sort_by_key(|c| c.0);
    let selected: Vec<(u16, &str, String)> = match topics {
        None => scalar.clone(),
        Some(want) => {
            let mut out = Vec::with_capacity(want.len());
            for t in want {
                match scalar.iter().find(|c| c.1 == *t) {
                    Some(c) => out.push(c.clone()),
                    None => {
                        let avail: Vec<&str> = scalar.iter().map(|c| c.1).collect();
                        return Err(RecordError::Usage(format!(
                            "{}: no scalar channel `{t}`; it has: {}",
                            path.display(),
                            avail.join(", ")
                        )));
                    }
                }
            }
            out
        }
    };
    let mut slot = vec![usize::MAX; 1 << 16];
    for (i, c) in selected.iter().enumerate() {
        slot[c.0 as usize] = i;
    }
    let counts = summary.stats.as_ref().map(|s| &s.channel_message_counts);
    let mut times: Vec<Vec<u64>> = Vec::new();
    let mut values: Vec<Vec<f64>> = Vec::new();
    for c in &selected {
        let n = counts.and_then(|m| m.get(&c.0)).copied().unwrap_or(0) as usize;
        times.push(Vec::with_capacity(n));
        values.push(Vec::with_capacity(n));
    }

    let t0 = summary
        .stats
        .as_ref()
        .filter(|s| s.message_count > 0)
        .map(|s| s.message_start_time)
        .or_else(|| summary.chunk_indexes.iter().map(|c| c.message_start_time).min())
        .unwrap_or(0);

    if !selected.is_empty() {
        let mut chunks: Vec<&mcap::records::ChunkIndex> = summary.chunk_indexes.iter().collect();
        chunks.sort_by_key(|c| (c.message_start_time, c.chunk_start_offset));
        // Decompress and parse contiguous runs of chunks in parallel, then concatenate in order.
        let threads = std::thread::available_parallelism().map(|n| n.get()).unwrap_or(1).min(8);
        let per = chunks.len().div_ceil(threads.max(1)).max(1);
        let slot = &slot;
        let buf = &buf;
        let parts: Vec<Result<(Vec<Vec<u64>>, Vec<Vec<f64>>)>> = std::thread::scope(|sc| {
            let handles: Vec<_> = chunks
                .chunks(per)
                .map(|group| {
                    let nsel = selected.len();
                    sc.spawn(move || {
                        let mut t: Vec<Vec<u64>> = vec![Vec::new(); nsel];
                        let mut v: Vec<Vec<f64>> = vec![Vec::new(); nsel];
                        let mut scratch = Vec::new();
                        for ci in group {
                            read_chunk(path, buf, ci, slot, &mut scratch, &mut t, &mut v)?;
                        }
                        Ok((t, v))
                    })
                })
                .collect();
            handles.into_iter().map(|h| h.join().expect("reader thread panicked")).collect()
        });
        for part in parts {
            let (t, v) = part?;
            for (i, (t, v)) in t.into_iter().zip(v).enumerate() {
                times[i].extend_from_slice(&t);
                values[i].extend_from_slice(&v);
            }
        }
    }

    let mut channels = Vec::with_capacity(selected.len());
    for ((c, mut t), mut v) in selected.iter().zip(times).zip(values) {
        if t.windows(2).any(|w| w[1] < w[0]) {
            let mut idx: Vec<usize> = (0..t.len()).collect();
            idx.sort_by_key(|&i| t[i]);
            (t, v) = (idx.iter().map(|&i| t[i]).collect(), idx.iter().map(|&i| v[i]).collect());
        }
        channels.push(Channel {
            topic: c.1.to_string(),
            unit: c.2.clone(),
            times: t.iter().map(|&x| x.saturating_sub(t0) as f64 * 1e-9).collect(),
            values: v,
        });
    }

    let mut metadata = BTreeMap::new();
    for mi in &summary.metadata_indexes {
        let m = mcap::read::metadata(&buf, mi).map_err(|e| format_err(path, format!("bad metadata record: {e}")))?;
        metadata.insert(m.name, m.metadata);
    }
    Ok(Recording { channels, metadata })
}

fn read_chunk(
    path: &Path,
    buf: &[u8],
    ci: &mcap::records::ChunkIndex,
    slot: &[usize],
    scratch: &mut Vec<u8>,
    times: &mut [Vec<u64>],
    values: &mut [Vec<f64>],
) -> Result<()> {
    let bad = |m: String| format_err(path, format!("chunk at offset {}: {m}", ci.chunk_start_offset));
    let start = ci.chunk_start_offset as usize;
    let end = start.checked_add(ci.chunk_length as usize).filter(|&e| e <= buf.len() && start + 9 <= e);
    let end = end.ok_or_else(|| bad("outside the file".into()))?;
    let (header, data) = match mcap::parse_record(mcap::records::op::CHUNK, &buf[start + 9..end]) {
        Ok(mcap::records::Record::Chunk { header, data }) => (header, data),
        Ok(_) => return Err(bad("index does not point at a chunk".into())),
        Err(e) => return Err(bad(e.to_string())),
    };
    let records: &[u8] = match header.compression.as_str() {
        "" => &data,
        "zstd" => {
            let size = usize::try_from(header.uncompressed_size)
                .ok()
                .filter(|&n| n <= 1 << 31)
                .ok_or_else(|| bad("implausible uncompressed size".into()))?;
            scratch.clear();
            scratch.resize(size, 0);
            let n = zstd::bulk::decompress_to_buffer(&data[..], &mut scratch[..]).map_err(|e| bad(format!("zstd: {e}")))?;
            if n != size {
                return Err(bad(format!("zstd: {n} bytes, header says {size}")));
            }
            scratch
        }
        "lz4" => {
            scratch.clear();
            let mut d = lz4::Decoder::new(&data[..]).map_err(|e| bad(e.to_string()))?;
            std::io::Read::read_to_end(&mut d, scratch).map_err(|e| bad(format!("lz4: {e}")))?;
            scratch
        }
        other => return Err(bad(format!("unsupported compression `{other}`"))),
    };
    let mut p = records;
    while !p.is_empty() {
        if p.len() < 9 {
            return Err(bad("record cut short".into()));
        }
        let op = p[0];
        let len = u64::from_le_bytes(p[1..9].try_into().unwrap()) as usize;
        let body = p.get(9..9usize.saturating_add(len)).ok_or_else(|| bad("record cut short".into()))?;
        p = &p[9 + len..];
        if op != mcap::records::op::MESSAGE || body.len() < 22 {
            continue;
        }
        let ch = u16::from_le_bytes([body[0], body[1]]) as usize;
        let s = slot[ch];
        if s == usize::MAX {
            continue;
        }
        let log_time = u64::from_le_bytes(body[6..14].try_into().unwrap());
        let v = proto::decode_scalar(&body[22..]).ok_or_else(|| bad(format!("undecodable carvib.Scalar on channel {ch}")))?;
        times[s].push(log_time);
        values[s].push(v);
    }
    Ok(())
}
