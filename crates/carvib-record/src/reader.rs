//! Fast reader for scalar channels: reads the summary (channels, chunk indexes, statistics,
//! metadata indexes), then decompresses every chunk and parses message records directly.

use std::collections::BTreeMap;
use std::path::Path;

use crate::{io_err, proto, Channel, RecordError, Recording, Result};

fn format_err(path: &Path, message: impl Into<String>) -> RecordError {
    RecordError::Format {
        path: path.to_owned(),
        message: message.into(),
    }
}

pub(crate) fn read(path: &Path, topics: Option<&[&str]>) -> Result<Recording> {
    if path.extension().is_some_and(|e| e == "partial") {
        return Err(format_err(
            path,
            "this is an unfinished recording (`.partial`: the run was interrupted or is still running)",
        ));
    }
    let file = match std::fs::File::open(path) {
        Ok(f) => f,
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
    let len = file
        .metadata()
        .map_err(|e| io_err(path, "cannot read", e))?
        .len();
    let magic_len = mcap::MAGIC.len() as u64;
    let mut head = [0u8; 8];
    if len < magic_len || read_at(&file, 0, &mut head).is_err() || head[..] != *mcap::MAGIC {
        return Err(format_err(path, "not an MCAP file (bad magic)"));
    }
    let mut tail = [0u8; 8];
    if len < 2 * magic_len + 29
        || read_at(&file, len - magic_len, &mut tail).is_err()
        || tail[..] != *mcap::MAGIC
    {
        return Err(format_err(
            path,
            "truncated MCAP file (no footer: the writer did not finish)",
        ));
    }
    let summary = read_summary(&file, len)
        .map_err(|e| format_err(path, format!("damaged MCAP summary: {e}")))?
        .ok_or_else(|| format_err(path, "MCAP file has no summary section (cannot index it)"))?;

    // Scalar channels.
    let mut scalar: Vec<(u16, &str, String)> = summary
        .channels
        .values()
        .filter(|c| {
            c.schema
                .as_ref()
                .is_some_and(|s| s.name == proto::SCALAR_SCHEMA_NAME)
        })
        .map(|c| {
            (
                c.id,
                c.topic.as_str(),
                c.metadata.get("unit").cloned().unwrap_or_default(),
            )
        })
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
    let expected: Vec<usize> = selected
        .iter()
        .map(|c| counts.and_then(|m| m.get(&c.0)).copied().unwrap_or(0) as usize)
        .collect();

    let t0 = summary
        .stats
        .as_ref()
        .filter(|s| s.message_count > 0)
        .map(|s| s.message_start_time)
        .or_else(|| {
            summary
                .chunk_indexes
                .iter()
                .map(|c| c.message_start_time)
                .min()
        })
        .unwrap_or(0);

    let mut times: Vec<Vec<f64>> = Vec::new();
    let mut values: Vec<Vec<f64>> = Vec::new();
    if !selected.is_empty() {
        let mut chunks: Vec<&mcap::records::ChunkIndex> = summary.chunk_indexes.iter().collect();
        chunks.sort_by_key(|c| (c.message_start_time, c.chunk_start_offset));
        // Decompress and parse contiguous runs of chunks in parallel, then append in order.
        let threads = std::thread::available_parallelism()
            .map(|n| n.get())
            .unwrap_or(1)
            .min(8);
        let per = chunks.len().div_ceil(threads.max(1)).max(1);
        let (slot, file) = (&slot, &file);
        let ngroups = chunks.len().div_ceil(per);
        let parts: Vec<Result<Part>> = std::thread::scope(|sc| {
            let handles: Vec<_> = chunks
                .chunks(per)
                .enumerate()
                .map(|(g, group)| {
                    // The first group's vectors become the result: give them the full size.
                    let cap: Vec<usize> = expected
                        .iter()
                        .map(|&n| if g == 0 { n } else { n / ngroups + n / 20 })
                        .collect();
                    sc.spawn(move || {
                        let mut part = Part {
                            times: cap.iter().map(|&n| Vec::with_capacity(n)).collect(),
                            values: cap.iter().map(|&n| Vec::with_capacity(n)).collect(),
                        };
                        let (mut raw, mut scratch) = (Vec::new(), Vec::new());
                        for ci in group {
                            read_chunk(
                                path,
                                file,
                                ci,
                                slot,
                                t0,
                                &mut raw,
                                &mut scratch,
                                &mut part,
                            )?;
                        }
                        Ok(part)
                    })
                })
                .collect();
            handles
                .into_iter()
                .map(|h| h.join().expect("reader thread panicked"))
                .collect()
        });
        for part in parts {
            let part = part?;
            if times.is_empty() {
                (times, values) = (part.times, part.values);
            } else {
                for (i, (t, v)) in part.times.into_iter().zip(part.values).enumerate() {
                    times[i].extend_from_slice(&t);
                    values[i].extend_from_slice(&v);
                }
            }
        }
    } else {
        times = vec![Vec::new(); selected.len()];
        values = vec![Vec::new(); selected.len()];
    }

    let mut channels = Vec::with_capacity(selected.len());
    for ((c, mut t), mut v) in selected.iter().zip(times).zip(values) {
        if t.windows(2).any(|w| w[1] < w[0]) {
            let mut idx: Vec<usize> = (0..t.len()).collect();
            idx.sort_by(|&i, &j| t[i].total_cmp(&t[j]));
            (t, v) = (
                idx.iter().map(|&i| t[i]).collect(),
                idx.iter().map(|&i| v[i]).collect(),
            );
        }
        channels.push(Channel {
            topic: c.1.to_string(),
            unit: c.2.clone(),
            times: t,
            values: v,
        });
    }

    let mut metadata = BTreeMap::new();
    for mi in &summary.metadata_indexes {
        let bad =
            |m: String| format_err(path, format!("bad metadata record at {}: {m}", mi.offset));
        let mut rec = vec![0u8; usize::try_from(mi.length).map_err(|e| bad(e.to_string()))?];
        read_at(&file, mi.offset, &mut rec).map_err(|e| bad(e.to_string()))?;
        match rec
            .get(9..)
            .map(|b| mcap::parse_record(mcap::records::op::METADATA, b))
        {
            Some(Ok(mcap::records::Record::Metadata(m))) => {
                metadata.insert(m.name, m.metadata);
            }
            Some(Err(e)) => return Err(bad(e.to_string())),
            _ => return Err(bad("not a metadata record".into())),
        }
    }
    Ok(Recording { channels, metadata })
}

struct Part {
    times: Vec<Vec<f64>>,
    values: Vec<Vec<f64>>,
}

fn read_at(file: &std::fs::File, offset: u64, buf: &mut [u8]) -> std::io::Result<()> {
    #[cfg(unix)]
    {
        std::os::unix::fs::FileExt::read_exact_at(file, buf, offset)
    }
    #[cfg(not(unix))]
    {
        use std::io::{Read, Seek};
        let mut f = file;
        f.seek(std::io::SeekFrom::Start(offset))?;
        f.read_exact(buf)
    }
}

/// `mcap::Summary::read`, but seeking in the file instead of needing all of it in memory.
fn read_summary(file: &std::fs::File, len: u64) -> mcap::McapResult<Option<mcap::Summary>> {
    use mcap::sans_io::{SummaryReadEvent, SummaryReader, SummaryReaderOptions};
    use std::io::{Read, Seek};
    let mut f = file;
    let mut reader =
        SummaryReader::new_with_options(SummaryReaderOptions::default().with_file_size(len));
    while let Some(event) = reader.next_event() {
        match event? {
            SummaryReadEvent::ReadRequest(n) => {
                let read = f.read(reader.insert(n))?;
                reader.notify_read(read);
            }
            SummaryReadEvent::SeekRequest(to) => {
                let pos = f.seek(to)?;
                reader.notify_seeked(pos);
            }
        }
    }
    Ok(reader.finish())
}

#[allow(clippy::too_many_arguments)]
fn read_chunk(
    path: &Path,
    file: &std::fs::File,
    ci: &mcap::records::ChunkIndex,
    slot: &[usize],
    t0: u64,
    raw: &mut Vec<u8>,
    scratch: &mut Vec<u8>,
    part: &mut Part,
) -> Result<()> {
    let bad = |m: String| {
        format_err(
            path,
            format!("chunk at offset {}: {m}", ci.chunk_start_offset),
        )
    };
    let len = usize::try_from(ci.chunk_length)
        .ok()
        .filter(|&n| (9..1 << 31).contains(&n));
    let len = len.ok_or_else(|| bad("implausible chunk length".into()))?;
    raw.clear();
    raw.resize(len, 0);
    read_at(file, ci.chunk_start_offset, raw).map_err(|e| bad(format!("cannot read: {e}")))?;
    let (header, data) = match mcap::parse_record(mcap::records::op::CHUNK, &raw[9..]) {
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
            let n = zstd::bulk::decompress_to_buffer(&data[..], &mut scratch[..])
                .map_err(|e| bad(format!("zstd: {e}")))?;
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
        let body = p
            .get(9..9usize.saturating_add(len))
            .ok_or_else(|| bad("record cut short".into()))?;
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
        let v = proto::decode_scalar(&body[22..])
            .ok_or_else(|| bad(format!("undecodable carvib.Scalar on channel {ch}")))?;
        part.times[s].push(log_time.saturating_sub(t0) as f64 * 1e-9);
        part.values[s].push(v);
    }
    Ok(())
}
