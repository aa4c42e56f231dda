//! Result files: `shard-K-of-N.csv` (one row per sample, appended as samples finish,
//! sorted by sample index when the shard ends) with its header `shard-K-of-N.json` (the
//! study hash, sample count, columns), and `envelope-K-of-N.csv` for FRF studies.
//!
//! Numbers are written in Rust's shortest round-trip exponent form (`{:e}`): the text is
//! a function of the value alone, so shards merged in any order give the same bytes.

use crate::Error;
use carvib_input::Location;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// A read or write of `path` failed.
fn io(path: &Path, e: std::io::Error) -> Error {
    Error::Io {
        path: path.to_path_buf(),
        why: e.to_string(),
    }
}

/// Line `line` (1-based) of `path` is not what this program writes.
fn corrupt(path: &Path, line: Option<usize>, why: impl Into<String>) -> Error {
    Error::Corrupt {
        at: Location::file(path).at_line(line),
        why: why.into(),
    }
}

/// The header of a shard.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ShardHeader {
    pub study_hash: String,
    pub study_name: String,
    /// The study file as given to the run, made absolute.
    pub study_file: String,
    pub samples: usize,
    pub shard: usize,
    pub shards: usize,
    pub columns: Vec<String>,
    pub carvib_version: String,
}

/// A result row as stored: index, status, the values of every column (params, results).
#[derive(Debug, Clone, PartialEq)]
pub struct Row {
    pub index: usize,
    pub status: String,
    pub values: Vec<f64>,
}

pub fn shard_stem(k: usize, n: usize) -> String {
    format!("shard-{k}-of-{n}")
}

/// A number as written.
pub fn num(x: f64) -> String {
    if x.is_nan() {
        "NaN".into()
    } else {
        format!("{x:e}")
    }
}

/// One CSV line (with the newline).
pub fn row_line(r: &Row) -> String {
    let mut s = format!("{},{}", r.index, clean_status(&r.status));
    for v in &r.values {
        s.push(',');
        s.push_str(&num(*v));
    }
    s.push('\n');
    s
}

/// A status without the CSV's separators.
pub fn clean_status(s: &str) -> String {
    s.replace([',', '\n', '\r', '"'], ";")
}

pub fn header_line(columns: &[String]) -> String {
    let mut s = String::from("sample,status");
    for c in columns {
        s.push(',');
        s.push_str(c);
    }
    s.push('\n');
    s
}

/// The rows of a results CSV; a last line without its newline (a shard still writing, or
/// killed mid-line) is not a row. Errors name the file and line.
pub fn read_rows(path: &Path, columns: &[String]) -> Result<Vec<Row>, Error> {
    let text = match std::fs::read_to_string(path) {
        Ok(t) => t,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(Vec::new()),
        Err(e) => return Err(io(path, e)),
    };
    let mut rows = Vec::new();
    let complete = match text.rfind('\n') {
        Some(i) => &text[..=i],
        None => "",
    };
    for (ln, line) in complete.lines().enumerate() {
        if ln == 0 {
            if line != header_line(columns).trim_end() {
                return Err(corrupt(
                    path,
                    Some(1),
                    "the columns differ from the study's (another study in this folder?)",
                ));
            }
            continue;
        }
        let bad = |m: &str| corrupt(path, Some(ln + 1), m);
        let mut it = line.split(',');
        let index: usize = it
            .next()
            .and_then(|s| s.parse().ok())
            .ok_or_else(|| bad("expected a sample index"))?;
        let status = it
            .next()
            .ok_or_else(|| bad("expected a status"))?
            .to_string();
        let values: Vec<f64> = it
            .map(|s| {
                s.parse::<f64>()
                    .map_err(|_| bad(&format!("`{s}` is not a number")))
            })
            .collect::<Result<_, _>>()?;
        if values.len() != columns.len() {
            return Err(bad(&format!(
                "expected {} values, found {}",
                columns.len(),
                values.len()
            )));
        }
        rows.push(Row {
            index,
            status,
            values,
        });
    }
    Ok(rows)
}

/// Writes `rows` (sorted by index) as a CSV, atomically (temporary file, rename).
pub fn write_rows(path: &Path, columns: &[String], rows: &[Row]) -> Result<(), Error> {
    let mut sorted: Vec<&Row> = rows.iter().collect();
    sorted.sort_by_key(|r| r.index);
    let mut s = header_line(columns);
    for r in sorted {
        s.push_str(&row_line(r));
    }
    write_atomic(path, s.as_bytes())
}

/// `bytes` written beside `path` and renamed over it: the old file or the new one, never
/// a cut one; a failed write (a full disk) removes its temporary file.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), Error> {
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let tmp = path.with_file_name(format!(".{name}.tmp"));
    let r = std::fs::write(&tmp, bytes)
        .map_err(|e| io(&tmp, e))
        .and_then(|_| std::fs::rename(&tmp, path).map_err(|e| io(path, e)));
    if r.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    r
}

/// Envelope rows (FRF studies): sample index and |H| on the grid.
pub fn envelope_line(index: usize, mag: &[f64]) -> String {
    let mut s = index.to_string();
    for m in mag {
        let _ = write!(s, ",{}", num(*m));
    }
    s.push('\n');
    s
}

pub fn read_envelope(path: &Path) -> Result<BTreeMap<usize, Vec<f64>>, Error> {
    let text = match std::fs::read_to_string(path) {
        Ok(t) => t,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(BTreeMap::new()),
        Err(e) => return Err(io(path, e)),
    };
    let complete = match text.rfind('\n') {
        Some(i) => &text[..=i],
        None => "",
    };
    let mut out = BTreeMap::new();
    for (ln, line) in complete.lines().enumerate() {
        let bad = || corrupt(path, Some(ln + 1), "not an envelope row");
        let mut it = line.split(',');
        let i: usize = it.next().and_then(|s| s.parse().ok()).ok_or_else(bad)?;
        let v: Vec<f64> = it
            .map(|s| s.parse::<f64>().map_err(|_| bad()))
            .collect::<Result<_, _>>()?;
        out.insert(i, v);
    }
    Ok(out)
}

/// The shard headers in `dir` (sorted by file name).
pub fn shard_headers(dir: &Path) -> Result<Vec<(PathBuf, ShardHeader)>, Error> {
    let mut out = Vec::new();
    let rd = match std::fs::read_dir(dir) {
        Ok(r) => r,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(out),
        Err(e) => return Err(io(dir, e)),
    };
    let mut names: Vec<PathBuf> = rd
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| {
            let n = p
                .file_name()
                .map(|n| n.to_string_lossy().into_owned())
                .unwrap_or_default();
            n.starts_with("shard-") && n.ends_with(".json")
        })
        .collect();
    names.sort();
    for p in names {
        let t = std::fs::read_to_string(&p).map_err(|e| io(&p, e))?;
        let h: ShardHeader = serde_json::from_str(&t)
            .map_err(|e| corrupt(&p, None, format!("not a shard header: {e}")))?;
        out.push((p, h));
    }
    Ok(out)
}
