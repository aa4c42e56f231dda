//! Universal File Format (UFF): dataset 58 / 58b (function at nodal DOF: FRFs, spectra, time
//! data), read with 151 (header) and 164 (units) where present; every other dataset is
//! skipped with a note. A writer of dataset 58 (ASCII or 58b, single or double precision,
//! even or uneven abscissa) is here too, for `carvib export uff` and for tests.
//!
//! Layout (the I-DEAS / Simcenter Testlab definition, as `pyuff` reads and writes it):
//! every dataset sits between lines `    -1`; the line after the opening `-1` holds the
//! dataset number (I6), for 58b followed by `b` and the binary description (byte order
//! 1 = little / 2 = big endian, floating point format 2 = IEEE 754, number of ASCII lines
//! 11, number of bytes). Dataset 58 has 11 header records, then the data:
//!
//! | ordinate type | even abscissa | uneven abscissa |
//! |---|---|---|
//! | 2 real single | 6E13.5 (y) | 6E13.5 (x, y) |
//! | 4 real double | 4E20.12 (y) | 2(E13.5, E20.12) (x, y) |
//! | 5 complex single | 6E13.5 (re, im) | 6E13.5 (x, re, im) |
//! | 6 complex double | 4E20.12 (re, im) | E13.5, 2E20.12 (x, re, im) |
//!
//! 58b holds the same values as binary floats of the ordinate's precision (the abscissa of an
//! uneven record in that precision as well, as pyuff does). Directions: 1..3 = +X/+Y/+Z,
//! 4..6 = rotations, negative = the opposite sense (a sensor on −Z).
//!
//! Errors name the line (ASCII) or the dataset's line and byte offset (binary); nothing is
//! returned from a malformed file.
use crate::{Error, Location, Result};
use carvib_signal::Complex64;
use std::path::Path;

/// Why UFF bytes do not read as a UFF file (the line is in the error's [`Location`]).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum UffSyntax {
    #[error("the file is empty (0 bytes)")]
    Empty,
    #[error("the file holds only blank lines ({bytes} bytes)")]
    BlankLines { bytes: usize },
    /// Text but no `    -1` delimiter in lines `from..=to` (`first`: the start of the first).
    #[error("no dataset found (lines {from}–{to} hold no `    -1` delimiter; first: `{first}`): not a UFF file")]
    NoDataset {
        from: usize,
        to: usize,
        first: String,
    },
    #[error("file ends after a dataset delimiter")]
    EndsAfterDelimiter,
    #[error("dataset type `{text}` is not a number (expected I6)")]
    DatasetType { text: String },
    #[error("binary dataset {dataset}b is not supported (only 58b)")]
    UnsupportedBinary { dataset: i64 },
    /// A dataset without its closing delimiter (`binary`: a 58b's data).
    #[error("{}", if *binary { "dataset 58b is not closed by `    -1`" } else { "dataset is not closed by `    -1` (file truncated?)" })]
    NotClosed { binary: bool },
    /// An integer field (`columns`: 1-based, inclusive) that is not one.
    #[error("{what}: `{text}` (columns {}-{}) is not an integer", columns.0, columns.1)]
    NotAnInteger {
        what: &'static str,
        text: String,
        columns: (usize, usize),
    },
    /// A real field that is not a number (`widths`: the data section's field widths).
    #[error("{what}: `{text}` is not a number{}", widths_note(widths))]
    NotANumber {
        what: String,
        text: String,
        widths: Option<&'static [usize]>,
    },
    #[error("{what}: `{text}` is not finite{}", widths_note(widths))]
    NotFinite {
        what: String,
        text: String,
        widths: Option<&'static [usize]>,
    },
    #[error("empty field at columns {}-{}", columns.0, columns.1)]
    EmptyField { columns: (usize, usize) },
    /// A header value outside what the format allows.
    #[error("{what} {found} (expected {expected})")]
    HeaderValue {
        what: &'static str,
        found: i64,
        expected: &'static str,
    },
    #[error("dataset 164 needs 3 records")]
    UnitsRecords,
    #[error("dataset 164: expected 3 factors and an offset")]
    UnitsFactors,
    #[error("58b header `{text}` has a non-integer field")]
    BinaryHeaderField { text: String },
    #[error("58b header needs byte order, format, ASCII lines, bytes")]
    BinaryHeaderShort,
    /// A dataset 58 that ends (`at` the delimiter) before header record `record` (1-based).
    #[error("truncated dataset 58 (from line {start}): record {record} missing")]
    RecordMissing { start: usize, record: usize },
    #[error("truncated dataset 58: file ends in header record {record}")]
    EndsInHeader { record: usize },
    /// A point count the bytes left cannot hold (`min_bytes`: of one value).
    #[error("truncated dataset 58{}: {points} points ({per_point} values each, at least {min_bytes} bytes a value) cannot be in the {bytes_left} bytes left in the file (a wrong count?)", if *binary { "b".to_string() } else { format!(" (from line {start})") })]
    CountTooLarge {
        binary: bool,
        start: usize,
        points: usize,
        per_point: usize,
        min_bytes: usize,
        bytes_left: usize,
    },
    #[error("truncated dataset 58b: {needed} bytes of data expected, {found} in the file")]
    BinaryShort { needed: usize, found: usize },
    /// A 58b value (`index` 0-based, at `byte` of the data) that is NaN or infinite.
    #[error("dataset 58b: value {index} (byte {byte}) is not finite")]
    BinaryNotFinite { index: usize, byte: usize },
    #[error("dataset 58b: data longer than {points} points of type {ordinate_type} (no `-1` after {bytes} bytes)")]
    BinaryTooLong {
        points: usize,
        ordinate_type: i32,
        bytes: usize,
    },
    #[error("truncated dataset 58: file ends after {values} of {total} values")]
    EndsInData { values: usize, total: usize },
    #[error(
        "truncated dataset 58 (from line {start}): {values} of {total} values ({points} points)"
    )]
    TooFewValues {
        start: usize,
        values: usize,
        total: usize,
        points: usize,
    },
    #[error("dataset 58 (from line {start}): more values than {points} points")]
    TooManyValues { start: usize, points: usize },
}

fn widths_note(widths: &Option<&'static [usize]>) -> String {
    widths.map_or(String::new(), |w| {
        format!(" (expected fields of width {w:?})")
    })
}

/// Why records cannot be written as UFF.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum UffUnwritable {
    /// `record`: 0-based index in the list written.
    #[error("UFF record {record}: ordinate data type {found}")]
    OrdinateType { record: usize, found: i32 },
    #[error("UFF record {record}: {abscissa} abscissa values for {ordinates} ordinates")]
    Lengths {
        record: usize,
        abscissa: usize,
        ordinates: usize,
    },
    #[error("UFF record {record} ({id}): non-finite values cannot be written")]
    NotFinite { record: usize, id: String },
    #[error("UFF 2411: node {node} has non-finite coordinates")]
    NodeNotFinite { node: i64 },
    #[error("UFF 55 mode {mode} ({id}): non-finite values cannot be written")]
    ShapeNotFinite { mode: i64, id: String },
}

/// Axis description of record 8..11 (abscissa, ordinate numerator, denominator, z axis).
#[derive(Debug, Clone, PartialEq, Default, serde::Serialize)]
pub struct UffAxis {
    /// Specific data type: 0 unknown, 1 general, 8 displacement, 11 velocity,
    /// 12 acceleration, 13 excitation force, 18 time, 20 frequency, ...
    pub spec_data_type: i32,
    pub len_unit_exp: i32,
    pub force_unit_exp: i32,
    pub temp_unit_exp: i32,
    pub label: String,
    pub unit_label: String,
}

/// One dataset 58 (function at nodal DOF).
#[derive(Debug, Clone, PartialEq)]
pub struct Uff58 {
    /// Line (1-based) of the dataset number in the file.
    pub line: usize,
    /// ID lines 1..5 (records 1..5; record 1 usually the function's name).
    pub id: [String; 5],
    /// 0 general, 1 time response, 2 auto spectrum, 3 cross spectrum, 4 FRF, 6 coherence, ...
    pub func_type: i32,
    pub func_id: i32,
    pub version: i32,
    pub load_case: i32,
    pub rsp_entity: String,
    pub rsp_node: i64,
    /// Response direction: ±1..±6 (X, Y, Z, RX, RY, RZ), 0 scalar.
    pub rsp_dir: i32,
    pub ref_entity: String,
    pub ref_node: i64,
    pub ref_dir: i32,
    /// 2 real single, 4 real double, 5 complex single, 6 complex double.
    pub ord_data_type: i32,
    pub binary: bool,
    /// Abscissa spacing was even (min + k·increment).
    pub even: bool,
    pub z_value: f64,
    pub abscissa_axis: UffAxis,
    pub ordinate_axis: UffAxis,
    pub denominator_axis: UffAxis,
    pub z_axis: UffAxis,
    pub x: Vec<f64>,
    /// Ordinate values (real data: imaginary part 0).
    pub data: Vec<Complex64>,
}

impl Uff58 {
    /// A complex double-precision FRF record with even abscissa `x[0] + k·(x[1]-x[0])` when
    /// `x` is evenly spaced to 1e-9 relative, else uneven.
    pub fn frf(name: &str, x: Vec<f64>, data: Vec<Complex64>) -> Uff58 {
        let even = is_even(&x);
        Uff58 {
            line: 0,
            id: [
                name.to_string(),
                "NONE".into(),
                "NONE".into(),
                "NONE".into(),
                "NONE".into(),
            ],
            func_type: 4,
            func_id: 0,
            version: 0,
            load_case: 0,
            rsp_entity: "NONE".into(),
            rsp_node: 1,
            rsp_dir: 3,
            ref_entity: "NONE".into(),
            ref_node: 1,
            ref_dir: 3,
            ord_data_type: 6,
            binary: false,
            even,
            z_value: 0.0,
            abscissa_axis: UffAxis {
                spec_data_type: 18,
                label: "Frequency".into(),
                unit_label: "Hz".into(),
                ..Default::default()
            },
            ordinate_axis: UffAxis {
                spec_data_type: 12,
                len_unit_exp: 1,
                label: "Acceleration".into(),
                unit_label: "m/s^2".into(),
                ..Default::default()
            },
            denominator_axis: UffAxis {
                spec_data_type: 13,
                force_unit_exp: 1,
                label: "Force".into(),
                unit_label: "N".into(),
                ..Default::default()
            },
            z_axis: UffAxis {
                label: "NONE".into(),
                unit_label: "NONE".into(),
                ..Default::default()
            },
            x,
            data,
        }
    }
    /// Whether the ordinate is complex (type 5 or 6).
    pub fn is_complex(&self) -> bool {
        matches!(self.ord_data_type, 5 | 6)
    }
    /// Whether the ordinate is double precision (type 4 or 6).
    pub fn is_double(&self) -> bool {
        matches!(self.ord_data_type, 4 | 6)
    }
    /// The record's name: ID line 1 (trimmed), unless empty or "NONE".
    pub fn name(&self) -> Option<&str> {
        let n = self.id[0].trim();
        (!n.is_empty() && n != "NONE").then_some(n)
    }
    /// `"<node><dir>"` of the response, e.g. `101+Z`.
    pub fn rsp_label(&self) -> String {
        format!("{}{}", self.rsp_node, dir_label(self.rsp_dir))
    }
    /// `"<node><dir>"` of the reference.
    pub fn ref_label(&self) -> String {
        format!("{}{}", self.ref_node, dir_label(self.ref_dir))
    }
}

/// Direction code as text: 3 → "+Z", −3 → "-Z", 4 → "+RX", 0 → "".
pub fn dir_label(d: i32) -> String {
    let n = ["", "X", "Y", "Z", "RX", "RY", "RZ"];
    match n.get(d.unsigned_abs() as usize) {
        Some(s) if d != 0 => format!("{}{}", if d < 0 { "-" } else { "+" }, s),
        Some(_) => String::new(),
        None => format!("dir{d}"),
    }
}

/// Parse a direction: "+Z", "-z", "Z", "3", "-3", "RX", ... → code.
pub fn parse_dir(s: &str) -> Option<i32> {
    let t = s.trim().to_ascii_uppercase();
    if let Ok(v) = t.parse::<i32>() {
        return (-6..=6).contains(&v).then_some(v);
    }
    let (sign, body) = match t.strip_prefix('-') {
        Some(b) => (-1, b),
        None => (1, t.strip_prefix('+').unwrap_or(&t)),
    };
    let k = ["X", "Y", "Z", "RX", "RY", "RZ"]
        .iter()
        .position(|n| *n == body)?;
    Some(sign * (k as i32 + 1))
}

/// Dataset 164 (units).
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Uff164 {
    pub line: usize,
    pub code: i32,
    pub description: String,
    pub temp_mode: i32,
    /// Factors converting file units to SI: SI value = file value / factor.
    pub length: f64,
    pub force: f64,
    pub temperature: f64,
    pub temperature_offset: f64,
}

/// Dataset 151 (header).
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Uff151 {
    pub line: usize,
    /// The text records (model name, description, program, dates, ...), trimmed.
    pub records: Vec<String>,
}

/// A read UFF file.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct UffFile {
    pub functions: Vec<Uff58>,
    pub units: Option<Uff164>,
    pub header: Option<Uff151>,
    /// Datasets skipped, e.g. "line 12: dataset 15 (not read)", text skipped, the encoding.
    pub notes: Vec<String>,
    /// "UTF-8" (ASCII included) or "Windows-1252" (some line was not UTF-8).
    pub encoding: String,
}

/// A problem at `line` of UFF bytes (the file is filled in by [`read_uff`] or the caller).
fn err(line: usize, problem: UffSyntax) -> Error {
    Error::UffSyntax {
        at: Location::file("").at_line(line),
        problem,
    }
}

/// Lines of a byte buffer with their start offsets (end excludes `\n` and `\r`). A line that
/// is not UTF-8 is decoded as Windows-1252 (Latin-1 plus the printable 0x80–0x9F characters
/// of Windows lab exports: "m/s²" written as the single byte 0xB2); the first such line is
/// remembered for a note.
struct Lines<'a> {
    b: &'a [u8],
    pos: usize,
    /// 1-based number of the next line.
    line: usize,
    /// The first line decoded as Windows-1252 and how many were.
    legacy: Option<(usize, usize)>,
}

/// Windows-1252 characters of the bytes 0x80–0x9F (undefined ones as the Latin-1 control
/// code points).
const CP1252_80: [char; 32] = [
    '€', '\u{81}', '‚', 'ƒ', '„', '…', '†', '‡', 'ˆ', '‰', 'Š', '‹', 'Œ', '\u{8D}', 'Ž', '\u{8F}',
    '\u{90}', '‘', '’', '“', '”', '•', '–', '—', '˜', '™', 'š', '›', 'œ', '\u{9D}', 'ž', 'Ÿ',
];

/// Decodes Windows-1252 bytes (every byte is one character).
pub fn decode_windows_1252(b: &[u8]) -> String {
    b.iter()
        .map(|&c| match c {
            0x80..=0x9F => CP1252_80[(c - 0x80) as usize],
            _ => c as char,
        })
        .collect()
}

impl<'a> Lines<'a> {
    fn next_line(&mut self) -> Option<(usize, std::borrow::Cow<'a, str>)> {
        if self.pos >= self.b.len() {
            return None;
        }
        let start = self.pos;
        let end = self.b[start..]
            .iter()
            .position(|&c| c == b'\n')
            .map(|k| start + k)
            .unwrap_or(self.b.len());
        self.pos = (end + 1).min(self.b.len().max(end + 1));
        let mut s = &self.b[start..end];
        if s.last() == Some(&b'\r') {
            s = &s[..s.len() - 1];
        }
        let n = self.line;
        self.line += 1;
        Some((
            n,
            match std::str::from_utf8(s) {
                Ok(t) => std::borrow::Cow::Borrowed(t),
                Err(_) => {
                    self.legacy = Some(match self.legacy {
                        None => (n, 1),
                        Some((f, k)) => (f, k + 1),
                    });
                    std::borrow::Cow::Owned(decode_windows_1252(s))
                }
            },
        ))
    }
    fn bytes_left(&self) -> usize {
        self.b.len().saturating_sub(self.pos)
    }
}

fn is_delim(s: &str) -> bool {
    s.trim() == "-1"
}

/// Columns `a..a+w` (0-based, in characters: a Windows-1252 byte is one column).
fn field(s: &str, a: usize, w: usize) -> std::borrow::Cow<'_, str> {
    if s.is_ascii() {
        let a = a.min(s.len());
        let b = (a + w).min(s.len());
        std::borrow::Cow::Borrowed(&s[a..b])
    } else {
        std::borrow::Cow::Owned(s.chars().skip(a).take(w).collect())
    }
}

fn int_field(line: usize, s: &str, a: usize, w: usize, what: &'static str) -> Result<i64> {
    let f = field(s, a, w);
    let f = f.trim();
    if f.is_empty() {
        return Ok(0);
    }
    f.parse::<i64>().map_err(|_| {
        err(
            line,
            UffSyntax::NotAnInteger {
                what,
                text: f.to_string(),
                columns: (a + 1, a + w),
            },
        )
    })
}

/// A real field (Fortran `D` exponents read as `E`); `widths`: the data section's field
/// widths, named in the error.
fn parse_real(line: usize, f: &str, what: &str, widths: Option<&'static [usize]>) -> Result<f64> {
    let t = f.trim().replace(['D', 'd'], "E");
    let (what, text) = (what.to_string(), f.trim().to_string());
    let Ok(v) = t.parse::<f64>() else {
        return Err(err(line, UffSyntax::NotANumber { what, text, widths }));
    };
    if !v.is_finite() {
        return Err(err(line, UffSyntax::NotFinite { what, text, widths }));
    }
    Ok(v)
}

fn real_field(line: usize, s: &str, a: usize, w: usize, what: &'static str) -> Result<f64> {
    let f = field(s, a, w);
    if f.trim().is_empty() {
        return Ok(0.0);
    }
    parse_real(line, &f, what, None)
}

fn axis(line: usize, s: &str) -> Result<UffAxis> {
    // I10, 3I5, 2(1X, A20)
    Ok(UffAxis {
        spec_data_type: int_field(line, s, 0, 10, "specific data type")? as i32,
        len_unit_exp: int_field(line, s, 10, 5, "length unit exponent")? as i32,
        force_unit_exp: int_field(line, s, 15, 5, "force unit exponent")? as i32,
        temp_unit_exp: int_field(line, s, 20, 5, "temperature unit exponent")? as i32,
        label: field(s, 26, 20).trim().to_string(),
        unit_label: field(s, 47, 20).trim().to_string(),
    })
}

/// Values per point of the data section and the ASCII field widths of one line.
fn layout(ord: i32, even: bool) -> (usize, &'static [usize]) {
    const S6: &[usize] = &[13; 6];
    const D4: &[usize] = &[20; 4];
    match (ord, even) {
        (2, true) => (1, S6),
        (2, false) => (2, S6),
        (5, true) => (2, S6),
        (5, false) => (3, S6),
        (4, true) => (1, D4),
        (4, false) => (2, &[13, 20, 13, 20]),
        (6, true) => (2, D4),
        _ => (3, &[13, 20, 20]),
    }
}

/// Reads a UFF file (see the module documentation).
pub fn read_uff(path: impl AsRef<Path>) -> Result<UffFile> {
    let p = path.as_ref();
    let b = std::fs::read(p).map_err(crate::error::io(p))?;
    parse_uff(&b).map_err(|e| e.in_file(p))
}

/// Parses UFF bytes (see the module documentation).
pub fn parse_uff(b: &[u8]) -> Result<UffFile> {
    let mut out = UffFile::default();
    if b.iter().all(|c| c.is_ascii_whitespace()) {
        return Err(Error::UffSyntax {
            at: Location::file(""),
            problem: if b.is_empty() {
                UffSyntax::Empty
            } else {
                UffSyntax::BlankLines { bytes: b.len() }
            },
        });
    }
    let mut ls = Lines {
        b,
        pos: 0,
        line: 1,
        legacy: None,
    };
    // Text between datasets (blank lines, or a comment some tools write): skipped with a
    // note, as pyuff does.
    let mut stray: Option<(usize, usize, String)> = None;
    let flush = |stray: &mut Option<(usize, usize, String)>, notes: &mut Vec<String>| {
        if let Some((a, z, t)) = stray.take() {
            notes.push(if a == z {
                format!("line {a}: text outside a dataset skipped: `{t}`")
            } else {
                format!("lines {a}–{z}: text outside a dataset skipped (from `{t}`)")
            });
        }
    };
    while let Some((n, s)) = ls.next_line() {
        if s.trim().is_empty() {
            continue;
        }
        if !is_delim(&s) {
            match &mut stray {
                Some((_, z, _)) => *z = n,
                None => stray = Some((n, n, s.trim().chars().take(60).collect())),
            }
            continue;
        }
        flush(&mut stray, &mut out.notes);
        let Some((n, s)) = ls.next_line() else {
            return Err(err(n, UffSyntax::EndsAfterDelimiter));
        };
        let head = field(&s, 0, 6);
        let head = head.trim();
        let binary = s
            .as_bytes()
            .get(6)
            .is_some_and(|c| c.eq_ignore_ascii_case(&b'b'));
        let ty: i64 = head.parse().map_err(|_| {
            err(
                n,
                UffSyntax::DatasetType {
                    text: s.trim().to_string(),
                },
            )
        })?;
        match ty {
            58 => {
                let bin = if binary {
                    Some(bin_header(n, &s)?)
                } else {
                    None
                };
                let r = read58(&mut ls, n, bin)?;
                out.functions.push(r);
            }
            151 if !binary => {
                let recs = read_until_delim(&mut ls, n)?;
                out.header = Some(Uff151 {
                    line: n,
                    records: recs.into_iter().map(|s| s.trim().to_string()).collect(),
                });
            }
            164 if !binary => {
                let recs = read_until_delim(&mut ls, n)?;
                out.units = Some(read164(n, &recs)?);
            }
            _ => {
                if binary {
                    return Err(err(n, UffSyntax::UnsupportedBinary { dataset: ty }));
                }
                read_until_delim(&mut ls, n)?;
                out.notes
                    .push(format!("line {n}: dataset {ty} skipped (not read)"));
            }
        }
    }
    if let Some((a, z, t)) = &stray {
        if out.functions.is_empty() && out.header.is_none() && out.units.is_none() {
            return Err(err(
                *a,
                UffSyntax::NoDataset {
                    from: *a,
                    to: *z,
                    first: t.clone(),
                },
            ));
        }
    }
    flush(&mut stray, &mut out.notes);
    if let Some((first, k)) = ls.legacy {
        out.notes.push(format!(
            "{k} line(s) from line {first} are not UTF-8: decoded as Windows-1252 / Latin-1"
        ));
        out.encoding = "Windows-1252".into();
    } else {
        out.encoding = "UTF-8".into();
    }
    Ok(out)
}

fn read_until_delim(ls: &mut Lines, start: usize) -> Result<Vec<String>> {
    let mut v = Vec::new();
    loop {
        match ls.next_line() {
            None => return Err(err(start, UffSyntax::NotClosed { binary: false })),
            Some((_, s)) if is_delim(&s) => return Ok(v),
            Some((_, s)) => v.push(s.to_string()),
        }
    }
}

fn read164(n: usize, r: &[String]) -> Result<Uff164> {
    if r.len() < 3 {
        return Err(err(n, UffSyntax::UnitsRecords));
    }
    let l1 = &r[0];
    let nums = |k: usize| -> Result<Vec<f64>> {
        r[k].split_whitespace()
            .map(|t| parse_real(n + 1 + k, t, "dataset 164 factor", None))
            .collect()
    };
    let a = nums(1)?;
    let b = nums(2)?;
    if a.len() < 3 || b.is_empty() {
        return Err(err(n + 2, UffSyntax::UnitsFactors));
    }
    Ok(Uff164 {
        line: n,
        code: int_field(n + 1, l1, 0, 10, "units code")? as i32,
        description: field(l1, 10, 20).trim().to_string(),
        temp_mode: int_field(n + 1, l1, 30, 10, "temperature mode")? as i32,
        length: a[0],
        force: a[1],
        temperature: a[2],
        temperature_offset: b[0],
    })
}

#[derive(Clone, Copy)]
struct BinHeader {
    little: bool,
    n_bytes: usize,
}

fn bin_header(n: usize, s: &str) -> Result<BinHeader> {
    // I6, A1, I6 byte order, I6 fp format, I12 ASCII lines, I12 bytes, ...
    let rest = s.get(7..).unwrap_or("");
    let v: Vec<i64> = rest
        .split_whitespace()
        .map(|t| t.parse::<i64>())
        .collect::<std::result::Result<_, _>>()
        .map_err(|_| {
            err(
                n,
                UffSyntax::BinaryHeaderField {
                    text: s.trim().to_string(),
                },
            )
        })?;
    if v.len() < 4 {
        return Err(err(n, UffSyntax::BinaryHeaderShort));
    }
    let bad = |what, found, expected| {
        err(
            n,
            UffSyntax::HeaderValue {
                what,
                found,
                expected,
            },
        )
    };
    if v[0] != 1 && v[0] != 2 {
        return Err(bad("58b byte order", v[0], "1 or 2"));
    }
    if v[1] != 2 {
        return Err(bad("58b floating point format", v[1], "2 = IEEE 754"));
    }
    if v[2] != 11 {
        return Err(bad("58b ASCII lines", v[2], "11"));
    }
    Ok(BinHeader {
        little: v[0] == 1,
        n_bytes: v[3].max(0) as usize,
    })
}

fn read58(ls: &mut Lines, start: usize, bin: Option<BinHeader>) -> Result<Uff58> {
    let mut rec: Vec<(usize, String)> = Vec::with_capacity(11);
    for k in 0..11 {
        match ls.next_line() {
            Some((n, s)) if is_delim(&s) => {
                return Err(err(
                    n,
                    UffSyntax::RecordMissing {
                        start,
                        record: k + 1,
                    },
                ))
            }
            Some((n, s)) => rec.push((n, s.to_string())),
            None => return Err(err(start, UffSyntax::EndsInHeader { record: k + 1 })),
        }
    }
    let id = std::array::from_fn(|k| rec[k].1.trim_end().to_string());
    let (n6, r6) = (&rec[5].0, rec[5].1.as_str());
    // I5, I10, I5, I10, 1X, A10, I10, I4, 1X, A10, I10, I4
    let func_type = int_field(*n6, r6, 0, 5, "function type")? as i32;
    let func_id = int_field(*n6, r6, 5, 10, "function id")? as i32;
    let version = int_field(*n6, r6, 15, 5, "version")? as i32;
    let load_case = int_field(*n6, r6, 20, 10, "load case")? as i32;
    let rsp_entity = field(r6, 31, 10).trim().to_string();
    let rsp_node = int_field(*n6, r6, 41, 10, "response node")?;
    let rsp_dir = int_field(*n6, r6, 51, 4, "response direction")? as i32;
    let ref_entity = field(r6, 56, 10).trim().to_string();
    let ref_node = int_field(*n6, r6, 66, 10, "reference node")?;
    let ref_dir = int_field(*n6, r6, 76, 4, "reference direction")? as i32;
    let (n7, r7) = (rec[6].0, rec[6].1.as_str());
    // 3I10, 3E13.5
    let ord = int_field(n7, r7, 0, 10, "ordinate data type")? as i32;
    let bad = |what, found, expected| {
        err(
            n7,
            UffSyntax::HeaderValue {
                what,
                found,
                expected,
            },
        )
    };
    if ![2, 4, 5, 6].contains(&ord) {
        return Err(bad("ordinate data type", ord as i64, "2, 4, 5 or 6"));
    }
    let npts = int_field(n7, r7, 10, 10, "number of points")?;
    if npts <= 0 {
        return Err(bad("number of points", npts, "> 0"));
    }
    let npts = npts as usize;
    let spacing = int_field(n7, r7, 20, 10, "abscissa spacing")?;
    if spacing != 0 && spacing != 1 {
        return Err(bad("abscissa spacing", spacing, "0 or 1"));
    }
    let even = spacing == 1;
    let xmin = real_field(n7, r7, 30, 13, "abscissa minimum")?;
    let dx = real_field(n7, r7, 43, 13, "abscissa increment")?;
    let z_value = real_field(n7, r7, 56, 13, "z axis value")?;
    let axes = [
        axis(rec[7].0, &rec[7].1)?,
        axis(rec[8].0, &rec[8].1)?,
        axis(rec[9].0, &rec[9].1)?,
        axis(rec[10].0, &rec[10].1)?,
    ];
    let (per, widths) = layout(ord, even);
    // Nothing is allocated for a count the file cannot hold: an ASCII value takes at least
    // 13 columns, a binary one 4 or 8 bytes.
    let min_bytes = match bin {
        Some(_) if matches!(ord, 4 | 6) => 8,
        Some(_) => 4,
        None => 13,
    };
    let total = npts
        .checked_mul(per)
        .filter(|t| {
            t.checked_mul(min_bytes)
                .is_some_and(|b| b <= ls.bytes_left())
        })
        .ok_or_else(|| {
            let problem = UffSyntax::CountTooLarge {
                binary: bin.is_some(),
                start,
                points: npts,
                per_point: per,
                min_bytes,
                bytes_left: ls.bytes_left(),
            };
            err(if bin.is_some() { start } else { n7 }, problem)
        })?;
    let vals = match bin {
        Some(h) => read58b_values(ls, start, h, total, ord, npts)?,
        None => read58_ascii_values(ls, start, total, npts, widths)?,
    };
    let complex = matches!(ord, 5 | 6);
    let (x, data): (Vec<f64>, Vec<Complex64>) = match (even, complex) {
        (true, false) => (
            (0..npts).map(|k| xmin + k as f64 * dx).collect(),
            vals.iter().map(|&v| Complex64::new(v, 0.0)).collect(),
        ),
        (true, true) => (
            (0..npts).map(|k| xmin + k as f64 * dx).collect(),
            vals.chunks(2).map(|c| Complex64::new(c[0], c[1])).collect(),
        ),
        (false, false) => (
            vals.chunks(2).map(|c| c[0]).collect(),
            vals.chunks(2).map(|c| Complex64::new(c[1], 0.0)).collect(),
        ),
        (false, true) => (
            vals.chunks(3).map(|c| c[0]).collect(),
            vals.chunks(3).map(|c| Complex64::new(c[1], c[2])).collect(),
        ),
    };
    let [abscissa_axis, ordinate_axis, denominator_axis, z_axis] = axes;
    Ok(Uff58 {
        line: start,
        id,
        func_type,
        func_id,
        version,
        load_case,
        rsp_entity,
        rsp_node,
        rsp_dir,
        ref_entity,
        ref_node,
        ref_dir,
        ord_data_type: ord,
        binary: bin.is_some(),
        even,
        z_value,
        abscissa_axis,
        ordinate_axis,
        denominator_axis,
        z_axis,
        x,
        data,
    })
}

/// The `total` binary values of a dataset 58b (`ord`: 4 and 6 are 8-byte doubles, else
/// 4-byte floats) and its closing delimiter.
fn read58b_values(
    ls: &mut Lines,
    start: usize,
    h: BinHeader,
    total: usize,
    ord: i32,
    npts: usize,
) -> Result<Vec<f64>> {
    let mut vals: Vec<f64> = Vec::with_capacity(total);
    let w = if matches!(ord, 4 | 6) { 8 } else { 4 };
    let need = total * w;
    let from = ls.pos;
    if from + need > ls.b.len() {
        return Err(err(
            start,
            UffSyntax::BinaryShort {
                needed: need,
                found: ls.b.len().saturating_sub(from),
            },
        ));
    }
    let _ = h.n_bytes; // pyuff writes num_pts·8 here even for complex data: not trusted
    for k in 0..total {
        let c = &ls.b[from + k * w..from + (k + 1) * w];
        let v = if w == 8 {
            let a: [u8; 8] = c.try_into().unwrap();
            if h.little {
                f64::from_le_bytes(a)
            } else {
                f64::from_be_bytes(a)
            }
        } else {
            let a: [u8; 4] = c.try_into().unwrap();
            (if h.little {
                f32::from_le_bytes(a)
            } else {
                f32::from_be_bytes(a)
            }) as f64
        };
        if !v.is_finite() {
            return Err(err(
                start,
                UffSyntax::BinaryNotFinite {
                    index: k,
                    byte: k * w,
                },
            ));
        }
        vals.push(v);
    }
    ls.pos = from + need;
    // The closing delimiter may follow directly or after a line break.
    let mut closed = false;
    while let Some((_, s)) = ls.next_line() {
        if s.trim().is_empty() {
            continue;
        }
        if is_delim(&s) {
            closed = true;
            break;
        }
        return Err(err(
            start,
            UffSyntax::BinaryTooLong {
                points: npts,
                ordinate_type: ord,
                bytes: need,
            },
        ));
    }
    if !closed {
        return Err(err(start, UffSyntax::NotClosed { binary: true }));
    }
    Ok(vals)
}

/// The `total` ASCII values of a dataset 58 in fields of `widths`, up to its closing
/// delimiter.
fn read58_ascii_values(
    ls: &mut Lines,
    start: usize,
    total: usize,
    npts: usize,
    widths: &'static [usize],
) -> Result<Vec<f64>> {
    let mut vals: Vec<f64> = Vec::with_capacity(total);
    loop {
        let Some((n, s)) = ls.next_line() else {
            return Err(err(
                start,
                UffSyntax::EndsInData {
                    values: vals.len(),
                    total,
                },
            ));
        };
        if is_delim(&s) {
            if vals.len() < total {
                return Err(err(
                    n,
                    UffSyntax::TooFewValues {
                        start,
                        values: vals.len(),
                        total,
                        points: npts,
                    },
                ));
            }
            break;
        }
        if vals.len() >= total {
            return Err(err(
                n,
                UffSyntax::TooManyValues {
                    start,
                    points: npts,
                },
            ));
        }
        let t = s.trim_end();
        let mut a = 0;
        let mut k = 0;
        while a < t.len() {
            let w = widths[k % widths.len()];
            let f = field(t, a, w);
            if f.trim().is_empty() {
                return Err(err(
                    n,
                    UffSyntax::EmptyField {
                        columns: (a + 1, a + w),
                    },
                ));
            }
            let what = format!("value at columns {}-{}", a + 1, a + w);
            let v = parse_real(n, &f, &what, Some(widths))?;
            vals.push(v);
            a += w;
            k += 1;
        }
        if vals.len() > total {
            return Err(err(
                n,
                UffSyntax::TooManyValues {
                    start,
                    points: npts,
                },
            ));
        }
    }
    Ok(vals)
}

fn is_even(x: &[f64]) -> bool {
    if x.len() < 2 {
        return true;
    }
    let d = x[1] - x[0];
    d > 0.0
        && x.iter().enumerate().all(|(k, &v)| {
            (v - (x[0] + k as f64 * d)).abs() <= 1e-9 * (x[0].abs() + d * k as f64).max(d)
        })
}

fn fmt_e(v: f64, w: usize, p: usize) -> String {
    // Fortran-like E format: d.ddddde+XX, right aligned in `w`.
    let s = format!("{v:.p$e}");
    let (m, e) = s.split_once('e').unwrap_or((&s, "0"));
    let e: i32 = e.parse().unwrap_or(0);
    let t = format!("{m}e{}{:02}", if e < 0 { '-' } else { '+' }, e.abs());
    format!("{t:>w$}")
}

fn axis_line(a: &UffAxis) -> String {
    format!(
        "{:10}{:5}{:5}{:5} {:<20} {:<20}\n",
        a.spec_data_type,
        a.len_unit_exp,
        a.force_unit_exp,
        a.temp_unit_exp,
        trunc(&a.label, 20),
        trunc(&a.unit_label, 20)
    )
}

fn trunc(s: &str, n: usize) -> String {
    s.chars().take(n).collect()
}

/// Writes dataset 58 records (ASCII or 58b as each record's `binary` says; precision and
/// complex/real from `ord_data_type`; even/uneven from `even`). Non-finite values are refused.
pub fn uff58_bytes(records: &[Uff58]) -> std::result::Result<Vec<u8>, UffUnwritable> {
    let mut out: Vec<u8> = Vec::new();
    for (i, r) in records.iter().enumerate() {
        if ![2, 4, 5, 6].contains(&r.ord_data_type) {
            return Err(UffUnwritable::OrdinateType {
                record: i,
                found: r.ord_data_type,
            });
        }
        if r.x.len() != r.data.len() || r.x.is_empty() {
            return Err(UffUnwritable::Lengths {
                record: i,
                abscissa: r.x.len(),
                ordinates: r.data.len(),
            });
        }
        if r.x.iter().any(|v| !v.is_finite())
            || r.data
                .iter()
                .any(|c| !c.re.is_finite() || !c.im.is_finite())
        {
            return Err(UffUnwritable::NotFinite {
                record: i,
                id: r.id[0].trim().to_string(),
            });
        }
        let n = r.x.len();
        let dx = if n > 1 { r.x[1] - r.x[0] } else { 0.0 };
        let complex = r.is_complex();
        let double = r.is_double();
        let mut vals: Vec<f64> = Vec::new();
        for k in 0..n {
            if !r.even {
                vals.push(r.x[k]);
            }
            vals.push(r.data[k].re);
            if complex {
                vals.push(r.data[k].im);
            }
        }
        let w = if double { 8 } else { 4 };
        let mut h = String::new();
        h.push_str("    -1\n");
        if r.binary {
            h.push_str(&format!(
                "    58b{:6}{:6}{:12}{:12}{:6}{:6}{:12}{:12}\n",
                if cfg!(target_endian = "little") { 1 } else { 2 },
                2,
                11,
                vals.len() * w,
                0,
                0,
                0,
                0
            ));
        } else {
            h.push_str("    58\n");
        }
        for l in &r.id {
            h.push_str(&format!("{:<80}\n", trunc(l, 80)));
        }
        h.push_str(&format!(
            "{:5}{:10}{:5}{:10} {:<10}{:10}{:4} {:<10}{:10}{:4}\n",
            r.func_type,
            r.func_id,
            r.version,
            r.load_case,
            trunc(&r.rsp_entity, 10),
            r.rsp_node,
            r.rsp_dir,
            trunc(&r.ref_entity, 10),
            r.ref_node,
            r.ref_dir
        ));
        let e = r.even as i32;
        h.push_str(&format!(
            "{:10}{:10}{:10}{}{}{}\n",
            r.ord_data_type,
            n,
            e,
            fmt_e(if r.even { r.x[0] } else { 0.0 }, 13, 5),
            fmt_e(if r.even { dx } else { 0.0 }, 13, 5),
            fmt_e(r.z_value, 13, 5)
        ));
        for a in [
            &r.abscissa_axis,
            &r.ordinate_axis,
            &r.denominator_axis,
            &r.z_axis,
        ] {
            h.push_str(&axis_line(a));
        }
        out.extend_from_slice(h.as_bytes());
        if r.binary {
            for &v in &vals {
                if double {
                    out.extend_from_slice(&v.to_ne_bytes());
                } else {
                    out.extend_from_slice(&(v as f32).to_ne_bytes());
                }
            }
        } else {
            let (_, widths) = layout(r.ord_data_type, r.even);
            let mut line = String::new();
            for (k, &v) in vals.iter().enumerate() {
                let wd = widths[k % widths.len()];
                line.push_str(&fmt_e(v, wd, if wd == 13 { 5 } else { 11 }));
                if (k + 1) % widths.len() == 0 || k + 1 == vals.len() {
                    line.push('\n');
                    out.extend_from_slice(line.as_bytes());
                    line.clear();
                }
            }
        }
        out.extend_from_slice(b"    -1\n");
    }
    Ok(out)
}

/// Writes dataset 58 records to `path` (see [`uff58_bytes`]); nothing is written on error.
pub fn write_uff58(path: impl AsRef<Path>, records: &[Uff58]) -> Result<()> {
    let path = path.as_ref();
    let b = uff58_bytes(records).map_err(|cause| Error::Write {
        what: path.display().to_string(),
        cause,
    })?;
    std::fs::write(path, b).map_err(crate::error::io(path))
}

/// One node of dataset 2411 (nodes, double precision): label and coordinates.
#[derive(Debug, Clone, PartialEq)]
pub struct UffNode {
    pub label: i64,
    pub xyz: [f64; 3],
}

/// One mode shape as dataset 55 (data at nodes), complex eigenvalue first order (analysis
/// type 3), three translations per node (data characteristic 2), complex values.
#[derive(Debug, Clone, PartialEq)]
pub struct Uff55 {
    /// ID lines 1..5 (e.g. "carvib model mode 3", "2.589 Hz, zeta 1.61 %").
    pub id: [String; 5],
    pub load_case: i64,
    pub mode: i64,
    /// Eigenvalue λ = −ζω_n + iω_d, rad/s.
    pub eigenvalue: Complex64,
    /// Per node: label and the complex displacement along X, Y, Z.
    pub values: Vec<(i64, [Complex64; 3])>,
}

/// Datasets 2411 (the nodes, when any) and 55 (one per shape) as UFF text, as pyuff reads
/// them. Non-finite values are refused.
pub fn uff55_bytes(
    nodes: &[UffNode],
    shapes: &[Uff55],
) -> std::result::Result<Vec<u8>, UffUnwritable> {
    let mut s = String::new();
    if !nodes.is_empty() {
        s.push_str("    -1\n  2411\n");
        for n in nodes {
            if n.xyz.iter().any(|v| !v.is_finite()) {
                return Err(UffUnwritable::NodeNotFinite { node: n.label });
            }
            s.push_str(&format!("{:10}{:10}{:10}{:10}\n", n.label, 1, 1, 11));
            for v in n.xyz {
                s.push_str(&fmt_e(v, 25, 16));
            }
            s.push('\n');
        }
        s.push_str("    -1\n");
    }
    for m in shapes {
        let finite = m.eigenvalue.re.is_finite()
            && m.eigenvalue.im.is_finite()
            && m.values
                .iter()
                .all(|(_, v)| v.iter().all(|c| c.re.is_finite() && c.im.is_finite()));
        if !finite {
            return Err(UffUnwritable::ShapeNotFinite {
                mode: m.mode,
                id: m.id[0].trim().to_string(),
            });
        }
        s.push_str("    -1\n    55\n");
        for l in &m.id {
            s.push_str(&format!("{:<80}\n", trunc(l, 80)));
        }
        // model type 1 (structural), analysis type 3 (complex eigenvalue, first order),
        // data characteristic 2 (3 DOF translation), specific data type 8 (displacement),
        // data type 5 (complex), 3 values per node
        s.push_str(&format!(
            "{:10}{:10}{:10}{:10}{:10}{:10}\n",
            1, 3, 2, 8, 5, 3
        ));
        s.push_str(&format!(
            "{:10}{:10}{:10}{:10}\n",
            2, 6, m.load_case, m.mode
        ));
        for v in [m.eigenvalue.re, m.eigenvalue.im, 0.0, 0.0, 0.0, 0.0] {
            s.push_str(&fmt_e(v, 13, 5));
        }
        s.push('\n');
        for (node, v) in &m.values {
            s.push_str(&format!("{node:10}\n"));
            for c in v {
                s.push_str(&fmt_e(c.re, 13, 5));
                s.push_str(&fmt_e(c.im, 13, 5));
            }
            s.push('\n');
        }
        s.push_str("    -1\n");
    }
    Ok(s.into_bytes())
}
