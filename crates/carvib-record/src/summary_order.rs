//! Deterministic summary section.
//!
//! mcap 0.24's writer collects the summary's Schema and Channel records in `HashMap`s (its
//! public `Summary` type) and writes them in that map's iteration order, which std's
//! `RandomState` re-seeds for every map: two identical runs give files that differ in the
//! order of those records, and so in the summary CRC (every message is identical). The
//! writer has no option for it, so once it has finished the file we put each group of
//! consecutive Schema / Channel records of the summary in id order — a permutation within
//! the group, so every offset (summary offsets, footer) stays valid — and rewrite the
//! summary CRC in the footer. mcap 0.26 writes them in id order itself; with it this pass
//! finds nothing to change.

use std::io::{self, Read, Seek, SeekFrom, Write};

const MAGIC: &[u8; 8] = b"\x89MCAP0\r\n";
const OP_SCHEMA: u8 = 0x03;
const OP_CHANNEL: u8 = 0x04;
const OP_FOOTER: u8 = 0x02;
/// Footer record: opcode, length (20), summary_start, summary_offset_start, summary_crc.
const FOOTER_LEN: usize = 1 + 8 + 8 + 8 + 4;
/// The part of the footer the summary CRC covers (all but the CRC itself).
const FOOTER_CRC_PART: usize = FOOTER_LEN - 4;

fn bad(what: &str) -> io::Error {
    io::Error::new(
        io::ErrorKind::InvalidData,
        format!("unexpected MCAP summary: {what}"),
    )
}

fn u64_at(b: &[u8], at: usize) -> u64 {
    u64::from_le_bytes(b[at..at + 8].try_into().expect("8 bytes"))
}

/// Puts the summary's Schema and Channel records of a finished MCAP file in id order and
/// fixes the summary CRC. Returns whether anything had to move.
pub(crate) fn sort_schemas_and_channels<F: Read + Write + Seek>(f: &mut F) -> io::Result<bool> {
    let end = f.seek(SeekFrom::End(0))?;
    let tail_len = (FOOTER_LEN + MAGIC.len()) as u64;
    if end < tail_len + MAGIC.len() as u64 {
        return Err(bad("file too short"));
    }
    let footer_pos = end - tail_len;
    let mut tail = [0u8; FOOTER_LEN + 8];
    f.seek(SeekFrom::Start(footer_pos))?;
    f.read_exact(&mut tail)?;
    if tail[0] != OP_FOOTER || u64_at(&tail, 1) != 20 || &tail[FOOTER_LEN..] != MAGIC {
        return Err(bad("no footer"));
    }
    let summary_start = u64_at(&tail, 9);
    let stored_crc = u32::from_le_bytes(tail[25..29].try_into().expect("4 bytes"));
    if summary_start == 0 {
        return Ok(false); // no summary section
    }
    if summary_start >= footer_pos {
        return Err(bad("summary start out of range"));
    }
    let mut summary = vec![0u8; (footer_pos - summary_start) as usize];
    f.seek(SeekFrom::Start(summary_start))?;
    f.read_exact(&mut summary)?;
    let crc = |summary: &[u8]| {
        let mut h = crc32fast::Hasher::new();
        h.update(summary);
        h.update(&tail[..FOOTER_CRC_PART]);
        h.finalize()
    };
    // A stored CRC of 0 means "not computed"; otherwise it must match what we read.
    if stored_crc != 0 && crc(&summary) != stored_crc {
        return Err(bad("summary CRC mismatch"));
    }

    // Records: (opcode, id for Schema/Channel, byte range).
    let mut records = Vec::new();
    let mut pos = 0;
    while pos < summary.len() {
        if pos + 9 > summary.len() {
            return Err(bad("truncated record header"));
        }
        let op = summary[pos];
        let len = usize::try_from(u64_at(&summary, pos + 1)).map_err(|_| bad("record length"))?;
        let next = pos
            .checked_add(9 + len)
            .filter(|&n| n <= summary.len())
            .ok_or_else(|| bad("record runs past the summary"))?;
        let id = if matches!(op, OP_SCHEMA | OP_CHANNEL) {
            if len < 2 {
                return Err(bad("schema or channel record without an id"));
            }
            u16::from_le_bytes([summary[pos + 9], summary[pos + 10]])
        } else {
            0
        };
        records.push((op, id, pos..next));
        pos = next;
    }

    let mut sorted = Vec::with_capacity(summary.len());
    for group in records.chunk_by_mut(|a, b| a.0 == b.0) {
        if matches!(group[0].0, OP_SCHEMA | OP_CHANNEL) {
            group.sort_by_key(|r| r.1);
        }
        for (_, _, range) in group.iter() {
            sorted.extend_from_slice(&summary[range.clone()]);
        }
    }
    if sorted == summary {
        return Ok(false);
    }
    f.seek(SeekFrom::Start(summary_start))?;
    f.write_all(&sorted)?;
    if stored_crc != 0 {
        f.seek(SeekFrom::Start(footer_pos + FOOTER_CRC_PART as u64))?;
        f.write_all(&crc(&sorted).to_le_bytes())?;
    }
    f.flush()?;
    Ok(true)
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::borrow::Cow;
    use std::collections::BTreeMap;
    use std::io::Cursor;
    use std::sync::Arc;

    /// A file with schemas and channels registered in a scrambled id order, reordered.
    #[test]
    fn sorts_by_id_and_keeps_the_file_valid() {
        let mut w = mcap::WriteOptions::new()
            .compression(None)
            .create(Cursor::new(Vec::new()))
            .unwrap();
        // `write` keeps the ids of the channel and schema it is given
        for id in [7u16, 3, 12, 1, 5, 9, 2, 11, 4, 10, 8, 6] {
            let schema = mcap::Schema {
                id,
                name: format!("s{id}"),
                encoding: "jsonschema".into(),
                data: Cow::Owned(b"{}".to_vec()),
            };
            let channel = mcap::Channel {
                id,
                topic: format!("/t{id}"),
                schema: Some(Arc::new(schema)),
                message_encoding: "json".into(),
                metadata: BTreeMap::new(),
            };
            w.write(&mcap::Message {
                channel: Arc::new(channel),
                sequence: 0,
                log_time: id as u64,
                publish_time: id as u64,
                data: Cow::Borrowed(b"{}"),
            })
            .unwrap();
        }
        w.finish().unwrap();
        let mut file = w.into_inner();
        sort_schemas_and_channels(&mut file).unwrap();
        // a second pass finds nothing to do
        assert!(!sort_schemas_and_channels(&mut file).unwrap());
        let data = file.into_inner();

        let mut in_summary = false;
        let (mut schemas, mut channels) = (Vec::new(), Vec::new());
        for r in mcap::read::LinearReader::new(&data).unwrap() {
            match r.unwrap() {
                mcap::records::Record::DataEnd(_) => in_summary = true,
                mcap::records::Record::Schema { header, .. } if in_summary => {
                    schemas.push(header.id)
                }
                mcap::records::Record::Channel(c) if in_summary => channels.push(c.id),
                _ => {}
            }
        }
        let expected: Vec<u16> = (1..=12).collect();
        assert_eq!((schemas, channels), (expected.clone(), expected));
        // Offsets still point at the right records: the indexed reader finds everything.
        let summary = mcap::Summary::read(&data).unwrap().unwrap();
        assert_eq!((summary.channels.len(), summary.schemas.len()), (12, 12));
        let n = mcap::MessageStream::new(&data).unwrap().count();
        assert_eq!(n, 12);
        // summary CRC recomputed: covers summary start .. footer's summary_offset_start
        let f = data.len() - 8 - FOOTER_LEN;
        let start = u64_at(&data, f + 9) as usize;
        let stored = u32::from_le_bytes(data[f + 25..f + 29].try_into().unwrap());
        assert_ne!(stored, 0);
        assert_eq!(crc32fast::hash(&data[start..f + FOOTER_CRC_PART]), stored);
    }

    #[test]
    fn rejects_a_file_without_footer() {
        let mut c =
            Cursor::new(b"\x89MCAP0\r\nnot an mcap file at all, no footer here.....".to_vec());
        assert!(sort_schemas_and_channels(&mut c).is_err());
    }
}
