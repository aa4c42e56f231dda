//! Readers for scalar channels: read the summary (channels, chunk indexes, statistics,
//! metadata indexes), then decompress chunks and parse message records directly — all of
//! them at once into memory ([`read`], behind `read_recording`), or one chunk at a time as
//! the samples are consumed ([`ScalarStream`]).

use std::collections::BTreeMap;
use std::path::Path;

use crate::{io_err, proto, Channel, RecordError, Recording, Result};

fn format_err(path: &Path, message: impl Into<String>) -> RecordError {
    RecordError::Format {
        path: path.to_owned(),
        message: message.into(),
    }
}

/// Opens a finished recording and reads its summary (not the data).
fn open_file(path: &Path) -> Result<(std::fs::File, mcap::Summary)> {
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
    Ok((file, summary))
}

/// A scalar channel as stored: MCAP channel `id` and, in a group channel, its protobuf
/// `field` (0: a `carvib.Scalar` channel of its own, recordings before the groups).
#[derive(Debug, Clone)]
struct Source {
    id: u16,
    field: u32,
    topic: String,
    unit: String,
    /// Position in the writer's setup (grouped files: `index` in the metadata), else the id.
    order: u64,
}

/// The scalar channels in the writer's order: `carvib.Scalar` channels and the
/// fields of group channels (channel metadata [`crate::groups::CHANNELS_KEY`]).
fn scalar_channels(path: &Path, summary: &mcap::Summary) -> Result<Vec<Source>> {
    let mut scalar = Vec::new();
    for c in summary.channels.values() {
        if let Some(list) = c.metadata.get(crate::groups::CHANNELS_KEY) {
            let bad = |m: String| {
                format_err(
                    path,
                    format!(
                        "channel `{}`: metadata `{}`: {m}",
                        c.topic,
                        crate::groups::CHANNELS_KEY
                    ),
                )
            };
            let v: serde_json::Value =
                serde_json::from_str(list).map_err(|e| bad(e.to_string()))?;
            for (k, f) in v
                .as_array()
                .map(|a| a.as_slice())
                .unwrap_or_default()
                .iter()
                .enumerate()
            {
                let field = f["field"].as_u64().filter(|&n| n == k as u64 + 1);
                let topic = f["topic"].as_str();
                let (Some(field), Some(topic)) = (field, topic) else {
                    return Err(bad(format!(
                        "entry {} needs `field` = {} and a `topic`",
                        k + 1,
                        k + 1
                    )));
                };
                scalar.push(Source {
                    id: c.id,
                    field: field as u32,
                    topic: topic.to_string(),
                    unit: f["unit"].as_str().unwrap_or_default().to_string(),
                    order: f["index"].as_u64().unwrap_or(c.id as u64),
                });
            }
        } else if c
            .schema
            .as_ref()
            .is_some_and(|s| s.name == proto::SCALAR_SCHEMA_NAME)
        {
            scalar.push(Source {
                id: c.id,
                field: 0,
                topic: c.topic.clone(),
                unit: c.metadata.get("unit").cloned().unwrap_or_default(),
                order: c.id as u64,
            });
        }
    }
    scalar.sort_by_key(|c| (c.order, c.id, c.field));
    Ok(scalar)
}

/// The channels `topics` asks for (all when `None`), in that order.
fn select(path: &Path, scalar: &[Source], topics: Option<&[&str]>) -> Result<Vec<Source>> {
    let Some(want) = topics else {
        return Ok(scalar.to_vec());
    };
    let mut out = Vec::with_capacity(want.len());
    for t in want {
        match scalar.iter().find(|c| c.topic == *t) {
            Some(c) => out.push(c.clone()),
            None => {
                let avail: Vec<&str> = scalar.iter().map(|c| c.topic.as_str()).collect();
                return Err(RecordError::Usage(format!(
                    "{}: no scalar channel `{t}`; it has: {}",
                    path.display(),
                    avail.join(", ")
                )));
            }
        }
    }
    Ok(out)
}

/// Where the values of one MCAP channel go: `out[k]` is the selected channel of field
/// k + 1 (`NONE`: not selected); a `carvib.Scalar` channel has one entry.
#[derive(Debug, Clone, Default)]
struct Route {
    scalar: bool,
    out: Vec<usize>,
}

const NONE: usize = usize::MAX;

impl Route {
    fn wanted(&self) -> bool {
        self.out.iter().any(|&o| o != NONE)
    }
}

/// Routes by channel id for `selected` (index = channel id); `Err` names a channel asked
/// for twice.
fn routes(path: &Path, selected: &[Source]) -> Result<Vec<Route>> {
    let n = selected
        .iter()
        .map(|c| c.id as usize + 1)
        .max()
        .unwrap_or(0);
    let mut r = vec![Route::default(); n];
    for (i, c) in selected.iter().enumerate() {
        let route = &mut r[c.id as usize];
        route.scalar = c.field == 0;
        let k = (c.field as usize).saturating_sub(1);
        if route.out.len() <= k {
            route.out.resize(k + 1, NONE);
        }
        if route.out[k] != NONE {
            return Err(RecordError::Usage(format!(
                "{}: channel `{}` asked for twice",
                path.display(),
                c.topic
            )));
        }
        route.out[k] = i;
    }
    Ok(r)
}

fn wanted_id(routes: &[Route], id: u16) -> bool {
    routes.get(id as usize).is_some_and(Route::wanted)
}

/// The log time sample times count from: the first message of the recording (any topic).
fn start_time(summary: &mcap::Summary) -> u64 {
    summary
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
        .unwrap_or(0)
}

/// Chunks in reading order: by first message time, then position in the file.
fn sorted_chunks(summary: &mcap::Summary) -> Vec<&mcap::records::ChunkIndex> {
    let mut chunks: Vec<&mcap::records::ChunkIndex> = summary.chunk_indexes.iter().collect();
    chunks.sort_by_key(|c| (c.message_start_time, c.chunk_start_offset));
    chunks
}

fn read_metadata(
    path: &Path,
    file: &std::fs::File,
    summary: &mcap::Summary,
) -> Result<BTreeMap<String, BTreeMap<String, String>>> {
    let mut metadata = BTreeMap::new();
    for mi in &summary.metadata_indexes {
        let bad =
            |m: String| format_err(path, format!("bad metadata record at {}: {m}", mi.offset));
        let mut rec = vec![0u8; usize::try_from(mi.length).map_err(|e| bad(e.to_string()))?];
        read_at(file, mi.offset, &mut rec).map_err(|e| bad(e.to_string()))?;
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
    Ok(metadata)
}

pub(crate) fn read(path: &Path, topics: Option<&[&str]>) -> Result<Recording> {
    let (file, summary) = open_file(path)?;
    let scalar = scalar_channels(path, &summary)?;
    let selected = select(path, &scalar, topics)?;
    let routes = routes(path, &selected)?;
    let counts = summary.stats.as_ref().map(|s| &s.channel_message_counts);
    let expected: Vec<usize> = selected
        .iter()
        .map(|c| counts.and_then(|m| m.get(&c.id)).copied().unwrap_or(0) as usize)
        .collect();

    let t0 = start_time(&summary);

    let mut times: Vec<Vec<f64>> = Vec::new();
    let mut values: Vec<Vec<f64>> = Vec::new();
    if !selected.is_empty() {
        let chunks = sorted_chunks(&summary);
        // Decompress and parse contiguous runs of chunks in parallel, then append in order.
        let threads = std::thread::available_parallelism()
            .map(|n| n.get())
            .unwrap_or(1)
            .min(8);
        let per = chunks.len().div_ceil(threads.max(1)).max(1);
        let (routes, file) = (&routes, &file);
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
                                &mut raw,
                                &mut scratch,
                                routes,
                                |s, t, v| {
                                    part.times[s].push(t.saturating_sub(t0) as f64 * 1e-9);
                                    part.values[s].push(v);
                                },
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
            topic: c.topic.clone(),
            unit: c.unit.clone(),
            times: t,
            values: v,
        });
    }

    let metadata = read_metadata(path, &file, &summary)?;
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

/// Decompresses one chunk and hands every value `routes` selects to `sink(selected
/// channel, log time, value)`, in file order, a group message's fields in field order
/// (other channels are skipped before their payload is decoded).
fn read_chunk(
    path: &Path,
    file: &std::fs::File,
    ci: &mcap::records::ChunkIndex,
    raw: &mut Vec<u8>,
    scratch: &mut Vec<u8>,
    routes: &[Route],
    mut sink: impl FnMut(usize, u64, f64),
) -> Result<()> {
    let mut vals = Vec::new();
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
        let Some(route) = routes.get(ch).filter(|r| r.wanted()) else {
            continue;
        };
        let log_time = u64::from_le_bytes(body[6..14].try_into().unwrap());
        if route.scalar {
            let v = proto::decode_scalar(&body[22..])
                .ok_or_else(|| bad(format!("undecodable carvib.Scalar on channel {ch}")))?;
            sink(route.out[0], log_time, v);
        } else {
            vals.resize(route.out.len(), 0.0);
            proto::decode_doubles(&body[22..], &mut vals)
                .ok_or_else(|| bad(format!("undecodable group message on channel {ch}")))?;
            for (&o, &v) in route.out.iter().zip(&vals) {
                if o != NONE {
                    sink(o, log_time, v);
                }
            }
        }
    }
    Ok(())
}

/// A scalar channel of a [`ScalarStream`]: what is known before its samples are read.
#[derive(Debug, Clone, PartialEq)]
pub struct StreamChannel {
    pub topic: String,
    pub unit: String,
    /// Number of samples in the recording.
    pub samples: usize,
    /// Time of its first and last sample [s from the first message of the recording]
    /// (`None` without samples); the same numbers as `times[0]` and `times[n − 1]` of
    /// [`crate::read_recording`].
    pub first_time_s: Option<f64>,
    pub last_time_s: Option<f64>,
}

/// One sample of a [`ScalarStream`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ScalarSample {
    /// Index of the channel in [`ScalarStream::channels`].
    pub channel: usize,
    /// Seconds from the first message of the recording (as [`crate::Channel::times`]).
    pub time_s: f64,
    pub value: f64,
}

/// The scalar samples of chosen channels in time order, read chunk by chunk: one chunk is
/// decompressed at a time, so the memory does not depend on the length of the recording.
///
/// Every channel yields exactly the sequence [`crate::read_recording`] gives it (the same
/// times and values, in the same order). Samples of different channels come in the order
/// they are in the file, chunk by chunk (carvib writes all scalar channels of one instant
/// together). A recording whose chunks overlap in time (not written by carvib) cannot be
/// streamed in time order: [`ScalarStream::open`] refuses it; read it with
/// [`crate::read_recording`].
pub struct ScalarStream {
    path: std::path::PathBuf,
    file: std::fs::File,
    /// Chunks that can hold samples of the selected channels, in reading order.
    chunks: Vec<mcap::records::ChunkIndex>,
    next_chunk: usize,
    /// Channel id → where its values go in `channels`.
    routes: Vec<Route>,
    t0: u64,
    raw: Vec<u8>,
    scratch: Vec<u8>,
    /// Samples of the current chunk and the next one to hand out.
    pending: Vec<ScalarSample>,
    pos: usize,
    channels: Vec<StreamChannel>,
    metadata: BTreeMap<String, BTreeMap<String, String>>,
    topics: Vec<String>,
}

impl ScalarStream {
    /// Opens `path` for streaming the scalar channels `topics` (all when `None`, in
    /// the recording's order); the errors of [`crate::read_recording`] for a missing channel or
    /// a damaged, truncated or unfinished file. Reads the summary, the metadata and the
    /// first and last chunks holding each channel (for [`StreamChannel`]'s times).
    pub fn open(path: &Path, topics: Option<&[&str]>) -> Result<ScalarStream> {
        let (file, summary) = open_file(path)?;
        let scalar = scalar_channels(path, &summary)?;
        let selected = select(path, &scalar, topics)?;
        let routes = routes(path, &selected)?;
        // Chunks without any selected channel are skipped (when the file has message
        // indexes to tell).
        let chunks: Vec<mcap::records::ChunkIndex> = if selected.is_empty() {
            Vec::new()
        } else {
            sorted_chunks(&summary)
                .into_iter()
                .filter(|c| {
                    c.message_index_offsets.is_empty()
                        || c.message_index_offsets
                            .keys()
                            .any(|&id| wanted_id(&routes, id))
                })
                .cloned()
                .collect()
        };
        let mut end = None;
        for c in &chunks {
            if end.is_some_and(|e| c.message_start_time < e) {
                return Err(format_err(
                    path,
                    format!(
                        "chunks overlap in time (the one at offset {} starts before the previous ones end): it cannot be streamed in time order; read it whole",
                        c.chunk_start_offset
                    ),
                ));
            }
            end = Some(end.map_or(c.message_end_time, |e: u64| e.max(c.message_end_time)));
        }
        let metadata = read_metadata(path, &file, &summary)?;
        let counts = summary.stats.as_ref().map(|s| &s.channel_message_counts);
        let mut s = ScalarStream {
            path: path.to_owned(),
            file,
            chunks,
            next_chunk: 0,
            routes,
            t0: start_time(&summary),
            raw: Vec::new(),
            scratch: Vec::new(),
            pending: Vec::new(),
            pos: 0,
            channels: selected
                .iter()
                .map(|c| StreamChannel {
                    topic: c.topic.clone(),
                    unit: c.unit.clone(),
                    samples: counts.and_then(|m| m.get(&c.id)).copied().unwrap_or(0) as usize,
                    first_time_s: None,
                    last_time_s: None,
                })
                .collect(),
            metadata,
            topics: scalar.iter().map(|c| c.topic.clone()).collect(),
        };
        if counts.is_some() {
            s.edge_times()?;
        } else {
            s.count_all()?;
        }
        Ok(s)
    }

    /// The selected channels, in the order asked for.
    pub fn channels(&self) -> &[StreamChannel] {
        &self.channels
    }

    /// The recording's metadata records (name → key/value map), as in [`crate::Recording`].
    pub fn metadata(&self) -> &BTreeMap<String, BTreeMap<String, String>> {
        &self.metadata
    }

    /// Every scalar topic of the recording (selected or not), in the recording's order (the writer's setup).
    pub fn topics(&self) -> &[String] {
        &self.topics
    }

    /// Decodes chunk `i` into `pending` (in time order, stable).
    fn load_chunk(&mut self, i: usize) -> Result<()> {
        let ScalarStream {
            path,
            file,
            chunks,
            routes,
            t0,
            raw,
            scratch,
            pending,
            ..
        } = self;
        pending.clear();
        let t0 = *t0;
        read_chunk(path, file, &chunks[i], raw, scratch, routes, |s, t, v| {
            pending.push(ScalarSample {
                channel: s,
                time_s: t.saturating_sub(t0) as f64 * 1e-9,
                value: v,
            })
        })?;
        // As read_recording: a channel whose times decrease is sorted by time (stable).
        // Chunks do not overlap in time, so sorting each one sorts the whole channel.
        if pending.windows(2).any(|w| w[1].time_s < w[0].time_s) {
            pending.sort_by(|a, b| a.time_s.total_cmp(&b.time_s));
        }
        Ok(())
    }

    /// First and last sample times, from the chunks at either end holding each channel.
    fn edge_times(&mut self) -> Result<()> {
        let n = self.chunks.len();
        let wanted = |s: &ScalarStream, last: bool| {
            s.channels.iter().any(|c| {
                c.samples > 0
                    && if last {
                        c.last_time_s.is_none()
                    } else {
                        c.first_time_s.is_none()
                    }
            })
        };
        let mut i = 0;
        while i < n && wanted(self, false) {
            self.load_chunk(i)?;
            for p in &self.pending {
                let c = &mut self.channels[p.channel];
                c.first_time_s = Some(c.first_time_s.map_or(p.time_s, |t| t.min(p.time_s)));
            }
            i += 1;
        }
        let mut i = n;
        while i > 0 && wanted(self, true) {
            i -= 1;
            self.load_chunk(i)?;
            for p in &self.pending {
                let c = &mut self.channels[p.channel];
                c.last_time_s = Some(c.last_time_s.map_or(p.time_s, |t| t.max(p.time_s)));
            }
        }
        self.pending.clear();
        Ok(())
    }

    /// Counts and edge times from the data (a file without statistics): one pass.
    fn count_all(&mut self) -> Result<()> {
        for i in 0..self.chunks.len() {
            self.load_chunk(i)?;
            for p in &self.pending {
                let c = &mut self.channels[p.channel];
                c.samples += 1;
                c.first_time_s.get_or_insert(p.time_s);
                c.last_time_s = Some(p.time_s);
            }
        }
        self.pending.clear();
        Ok(())
    }

    fn next_sample(&mut self) -> Result<Option<ScalarSample>> {
        while self.pos >= self.pending.len() {
            if self.next_chunk >= self.chunks.len() {
                return Ok(None);
            }
            let i = self.next_chunk;
            self.next_chunk += 1;
            self.pos = 0;
            if let Err(e) = self.load_chunk(i) {
                self.next_chunk = self.chunks.len();
                self.pending.clear();
                return Err(e);
            }
        }
        self.pos += 1;
        Ok(Some(self.pending[self.pos - 1]))
    }

    /// Rows of samples: the `i`-th sample of every selected channel together.
    pub fn rows(self) -> ScalarRows {
        let n = self.channels.len();
        ScalarRows {
            delivered: vec![0; n],
            queues: vec![std::collections::VecDeque::new(); n],
            stream: self,
        }
    }
}

impl Iterator for ScalarStream {
    type Item = Result<ScalarSample>;
    fn next(&mut self) -> Option<Self::Item> {
        self.next_sample().transpose()
    }
}

/// Samples of one channel that may wait for the others in [`ScalarRows`] (channels that
/// are not sampled together would otherwise pile up in memory).
const MAX_ROW_LAG: usize = 1 << 20;

/// The samples of a [`ScalarStream`] by index: row `i` holds the `i`-th sample of every
/// selected channel (the alignment of `values[i]` across the channels of
/// [`crate::read_recording`]); rows end with the shortest channel. For channels sampled
/// together, as carvib records them, only the samples of one instant wait.
pub struct ScalarRows {
    stream: ScalarStream,
    queues: Vec<std::collections::VecDeque<(f64, f64)>>,
    delivered: Vec<usize>,
}

impl ScalarRows {
    pub fn channels(&self) -> &[StreamChannel] {
        self.stream.channels()
    }

    pub fn metadata(&self) -> &BTreeMap<String, BTreeMap<String, String>> {
        self.stream.metadata()
    }

    /// Rows a full pass gives: the fewest samples of any channel.
    pub fn len(&self) -> usize {
        self.stream
            .channels
            .iter()
            .map(|c| c.samples)
            .min()
            .unwrap_or(0)
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Fills `times` and `values` (one per channel) with the next row; `false` at the end.
    pub fn next_row(&mut self, times: &mut [f64], values: &mut [f64]) -> Result<bool> {
        let n = self.queues.len();
        if times.len() != n || values.len() != n {
            return Err(RecordError::Usage(format!(
                "next_row: {} times and {} values for {n} channels",
                times.len(),
                values.len()
            )));
        }
        if n == 0 || self.delivered[0] >= self.len() {
            return Ok(false);
        }
        while let Some(empty) = self.queues.iter().position(|q| q.is_empty()) {
            match self.stream.next_sample()? {
                Some(s) => {
                    let q = &mut self.queues[s.channel];
                    q.push_back((s.time_s, s.value));
                    if q.len() > MAX_ROW_LAG {
                        return Err(RecordError::Usage(format!(
                            "{}: channels `{}` and `{}` are not sampled together (more than {MAX_ROW_LAG} samples of one before the next of the other); read the recording whole",
                            self.stream.path.display(),
                            self.stream.channels[s.channel].topic,
                            self.stream.channels[empty].topic
                        )));
                    }
                }
                None => return Ok(false),
            }
        }
        for (i, q) in self.queues.iter_mut().enumerate() {
            let (t, v) = q.pop_front().expect("every queue has a sample");
            times[i] = t;
            values[i] = v;
            self.delivered[i] += 1;
        }
        Ok(true)
    }
}

#[cfg(test)]
mod tests {
    use crate::*;
    use std::path::PathBuf;

    fn write(name: &str, n: u64) -> PathBuf {
        let dir = std::env::temp_dir().join(format!(
            "carvib-record-stream-{}-{name}",
            std::process::id()
        ));
        let _ = std::fs::remove_dir_all(&dir);
        let sc = |t: &str| ScalarChannel {
            topic: t.into(),
            unit: "m/s^2".into(),
            description: String::new(),
        };
        let setup = RecordingSetup {
            scalars: vec![sc("/a"), sc("/b"), sc("/c"), sc("/d")],
            frames: vec![FrameDef::in_world("body")],
            metadata: BTreeMap::from([(
                "carvib.analysis".to_string(),
                BTreeMap::from([("settings".to_string(), "{}".to_string())]),
            )]),
            ..Default::default()
        };
        let path = dir.join("rec.mcap");
        let mut w = RecordingWriter::create(&path, &setup, false).unwrap();
        for k in 0..n {
            // Starts at 3 s, 1 kHz; values that are not round in binary.
            let t = 3_000_000_000 + k * 1_000_000;
            let v: Vec<f64> = (0..4)
                .map(|c| ((k as f64) * 0.0137 * (c + 1) as f64).sin() + 1e-15 * k as f64)
                .collect();
            w.write_scalars(t, &v).unwrap();
            if k % 5 == 0 {
                let p = FramePose {
                    translation: [0.0, 0.0, 0.001 * (k as f64).sin()],
                    rotation: [0.0, 0.0, 0.0, 1.0],
                };
                w.write_frames(t, &[p]).unwrap();
            }
        }
        w.finish().unwrap()
    }

    #[test]
    fn stream_gives_the_samples_of_read_recording() {
        let path = write("same", 60_000);
        let whole = read_recording(&path, None).unwrap();
        let subset = ["/c", "/a"];
        for topics in [None, Some(&subset[..])] {
            let s = stream_recording(&path, topics).unwrap();
            assert!(s.chunks.len() > 2, "several chunks: {}", s.chunks.len());
            assert_eq!(s.topics(), ["/a", "/b", "/c", "/d"]);
            assert_eq!(s.metadata(), &whole.metadata);
            let chans: Vec<StreamChannel> = s.channels().to_vec();
            let mut got: Vec<(Vec<f64>, Vec<f64>)> = vec![(Vec::new(), Vec::new()); chans.len()];
            let mut last = f64::NEG_INFINITY;
            for x in s {
                let x = x.unwrap();
                assert!(x.time_s >= last, "time order");
                last = x.time_s;
                got[x.channel].0.push(x.time_s);
                got[x.channel].1.push(x.value);
            }
            for (c, (t, v)) in chans.iter().zip(&got) {
                let w = whole.channel(&c.topic).unwrap();
                assert_eq!(&w.times, t, "{}", c.topic);
                assert_eq!(&w.values, v, "{}", c.topic);
                assert_eq!(c.unit, w.unit);
                assert_eq!(c.samples, w.times.len());
                assert_eq!(c.first_time_s, w.times.first().copied());
                assert_eq!(c.last_time_s, w.times.last().copied());
            }
        }
        // Rows: the i-th sample of every channel.
        let mut rows = stream_recording(&path, Some(&subset)).unwrap().rows();
        assert_eq!(rows.len(), 60_000);
        let (mut t, mut v) = ([0.0; 2], [0.0; 2]);
        let (c, a) = (whole.channel("/c").unwrap(), whole.channel("/a").unwrap());
        let mut i = 0;
        while rows.next_row(&mut t, &mut v).unwrap() {
            assert_eq!(
                (t, v),
                ([c.times[i], a.times[i]], [c.values[i], a.values[i]])
            );
            i += 1;
        }
        assert_eq!(i, 60_000);
        assert!(rows.next_row(&mut [0.0; 1], &mut [0.0; 1]).is_err());
    }

    #[test]
    fn stream_errors_are_those_of_read_recording() {
        let path = write("errors", 10);
        let a = stream_recording(&path, Some(&["/a", "/nope"]))
            .err()
            .unwrap()
            .to_string();
        let b = read_recording(&path, Some(&["/a", "/nope"]))
            .unwrap_err()
            .to_string();
        assert_eq!(a, b);
        assert!(stream_recording(&path, Some(&["/a", "/a"])).is_err());
        let partial = partial_path(&path);
        std::fs::copy(&path, &partial).unwrap();
        let a = stream_recording(&partial, None).err().unwrap().to_string();
        assert_eq!(a, read_recording(&partial, None).unwrap_err().to_string());
        // Truncated: no footer.
        let bytes = std::fs::read(&path).unwrap();
        let cut = path.with_file_name("cut.mcap");
        std::fs::write(&cut, &bytes[..bytes.len() - 20]).unwrap();
        assert!(stream_recording(&cut, None)
            .err()
            .unwrap()
            .to_string()
            .contains("truncated"));
        // No channels selected: nothing to read, metadata still there.
        let mut s = stream_recording(&path, Some(&[])).unwrap();
        assert!(s.metadata().contains_key("carvib.analysis"));
        assert!(s.next().is_none());
    }
}
