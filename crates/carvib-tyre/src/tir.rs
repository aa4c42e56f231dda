//! Reader for tyre property files (`.tir`) as written by MF-Tyre, ADAMS (PAC2002),
//! MFeval, fitting tools and hand editors.
//!
//! Grammar accepted (line oriented; LF, CRLF or CR line ends; blanks are spaces or tabs):
//! * comments start with `$` or `!` anywhere outside a quoted string and run to the end of
//!   the line (full-line and trailing comments); blank lines; trailing whitespace;
//! * section headers `[NAME]` (any case);
//! * assignments `KEY = value` (key in any case); the value is a number (`-1.2`, `1.2e+05`,
//!   `1.2E5`, `.5`, `5.`, Fortran `1.0D-3`), a quoted string (`'...'` or `"..."`), a bare word
//!   (kept as a string) or nothing (`MFSAFE3 =`, kept as an empty string: an error only
//!   where a number is needed);
//! * tables: a line `{col1 col2 ...}` starts a table in the current section, followed by
//!   rows of whitespace-separated numbers (e.g. `[SHAPE]` with `{radial width}`); rows of
//!   numbers without a `{...}` line are a table too (`[SHAPE]` columns `radial width`).
//!
//! Keys are case-insensitive (stored upper case) and are addressed as (section, key).

use carvib_input::Location;
use std::collections::BTreeMap;
use std::fmt;

/// An error located in a property file: the file and 1-based line (none when the error
/// concerns the file as a whole), and what was expected (syntax errors, and values of the
/// wrong kind such as text for a number).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{at}: {message}")]
pub struct TirError {
    pub at: Location,
    pub message: String,
}

impl carvib_input::Located for TirError {
    fn location(&self) -> Option<&Location> {
        Some(&self.at)
    }
}

impl TirError {
    /// An error at `line` of `file` (`line` 0: the file as a whole).
    pub fn new(file: &str, line: usize, message: String) -> TirError {
        TirError {
            at: Location::file(file).at_line((line > 0).then_some(line)),
            message,
        }
    }
}

/// A value on the right-hand side of `KEY = value`.
#[derive(Debug, Clone, PartialEq)]
pub enum TirValue {
    Number(f64),
    /// A quoted string (quotes removed), a bare word that is not a number, or `""` for an
    /// assignment without a value.
    Text(String),
}

impl fmt::Display for TirValue {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            TirValue::Number(x) => write!(f, "{x}"),
            TirValue::Text(s) => write!(f, "'{s}'"),
        }
    }
}

/// One `KEY = value` entry with the line it came from.
#[derive(Debug, Clone, PartialEq)]
pub struct TirEntry {
    pub value: TirValue,
    pub line: usize,
}

/// A table such as `[SHAPE]` `{radial width}`.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct TirTable {
    /// Column names of the `{...}` header (`radial width` for a `[SHAPE]` table without a
    /// header line, empty for other tables without one).
    pub columns: Vec<String>,
    pub rows: Vec<Vec<f64>>,
    /// Line of the header (or of the first row when there is no header).
    pub line: usize,
    /// False when the rows came without a `{...}` header line.
    pub has_header: bool,
}

/// The parsed file: entries by (SECTION, KEY), tables by section, plus non-fatal notes.
#[derive(Debug, Clone, Default)]
pub struct TirFile {
    pub name: String,
    pub entries: BTreeMap<(String, String), TirEntry>,
    pub tables: BTreeMap<String, TirTable>,
    /// Section names in order of appearance.
    pub sections: Vec<String>,
    /// Line of each section header (first occurrence).
    pub section_lines: BTreeMap<String, usize>,
    /// Number of lines in the file.
    pub lines: usize,
    /// Non-fatal findings (duplicate keys, ...), already prefixed with file:line.
    pub notes: Vec<String>,
    /// Earlier values of keys given more than once, by (SECTION, KEY), in file order (the
    /// last value is in `entries`).
    pub earlier: BTreeMap<(String, String), Vec<TirEntry>>,
}

impl TirFile {
    /// The entry for (section, key), case-insensitive.
    pub fn get(&self, section: &str, key: &str) -> Option<&TirEntry> {
        self.entries
            .get(&(section.to_ascii_uppercase(), key.to_ascii_uppercase()))
    }

    /// All sections in which `key` occurs.
    pub fn sections_with(&self, key: &str) -> Vec<&str> {
        let k = key.to_ascii_uppercase();
        self.entries
            .keys()
            .filter(|(_, kk)| *kk == k)
            .map(|(s, _)| s.as_str())
            .collect()
    }

    /// Does the file have a `[section]` header (case-insensitive)?
    pub fn has_section(&self, section: &str) -> bool {
        let s = section.to_ascii_uppercase();
        self.sections.contains(&s)
    }

    /// A text value (e.g. `PROPERTY_FILE_FORMAT`), numbers rendered as text.
    pub fn text(&self, section: &str, key: &str) -> Option<String> {
        self.get(section, key).map(|e| match &e.value {
            TirValue::Text(s) => s.clone(),
            TirValue::Number(x) => format!("{x}"),
        })
    }

    /// Lines of every value of (section, key) when it is given more than once (file order).
    pub fn duplicate_lines(&self, section: &str, key: &str) -> Option<Vec<usize>> {
        let k = (section.to_ascii_uppercase(), key.to_ascii_uppercase());
        let earlier = self.earlier.get(&k)?;
        let mut lines: Vec<usize> = earlier.iter().map(|e| e.line).collect();
        lines.extend(self.entries.get(&k).map(|e| e.line));
        Some(lines)
    }

    /// Parse the text of a property file; `name` is used in error messages. Line by line:
    /// a section header, a table header, an assignment or a table row (see the module doc).
    pub fn parse(text: &str, name: &str) -> Result<TirFile, TirError> {
        let mut r = Reader {
            name,
            f: TirFile {
                name: name.to_string(),
                ..Default::default()
            },
            section: String::new(),
            in_table: false,
        };
        // Strip a UTF-8 byte-order mark some Windows editors write.
        let text = text.strip_prefix('\u{feff}').unwrap_or(text);
        // LF, CRLF and (old Mac) CR line ends.
        let text = text.replace("\r\n", "\n").replace('\r', "\n");
        let mut nlines = 0;
        for (i, raw) in text.split('\n').enumerate() {
            let lineno = i + 1;
            if !raw.is_empty() {
                nlines = lineno;
            }
            let (code, _comment) = split_comment(raw);
            let t = code.trim();
            if t.is_empty() {
                continue;
            }
            if let Some(rest) = t.strip_prefix('[') {
                r.section_header(t, rest, lineno)?;
            } else if let Some(rest) = t.strip_prefix('{') {
                r.table_header(rest, lineno)?;
            } else if let Some(eq) = t.find('=') {
                r.assignment(t, eq, lineno)?;
            } else if !r.table_row(t, lineno)? {
                return Err(TirError::new(
                    name,
                    lineno,
                    format!("expected `KEY = value`, a `[SECTION]` header, a `{{...}}` table header, a row of numbers or a comment, found `{t}`"),
                ));
            }
        }
        r.f.lines = nlines;
        Ok(r.f)
    }
}

/// The state of [`TirFile::parse`] between lines.
struct Reader<'a> {
    name: &'a str,
    f: TirFile,
    /// The current section (upper case; empty before the first header).
    section: String,
    /// The previous line was a table header or row.
    in_table: bool,
}

impl Reader<'_> {
    /// `[NAME]`: `rest` is the line after the `[`.
    fn section_header(&mut self, t: &str, rest: &str, lineno: usize) -> Result<(), TirError> {
        let name = self.name;
        let err = |line: usize, message: String| TirError::new(name, line, message);
        let Some(end) = rest.find(']') else {
            return Err(err(
                lineno,
                format!("expected `]` closing the section header `{t}`"),
            ));
        };
        let after = rest[end + 1..].trim();
        if !after.is_empty() {
            return Err(err(
                lineno,
                format!("expected only a comment after the section header, found `{after}`"),
            ));
        }
        let s = rest[..end].trim().to_ascii_uppercase();
        if s.is_empty() {
            return Err(err(
                lineno,
                "expected a section name between `[` and `]`".into(),
            ));
        }
        self.section = s.clone();
        if !self.f.sections.contains(&s) {
            self.f.sections.push(s.clone());
            self.f.section_lines.insert(s, lineno);
        }
        self.in_table = false;
        Ok(())
    }

    /// `{col1 col2 ...}`: starts a table in the current section.
    fn table_header(&mut self, rest: &str, lineno: usize) -> Result<(), TirError> {
        let name = self.name;
        let err = |line: usize, message: String| TirError::new(name, line, message);
        let section = &self.section;
        let Some(end) = rest.find('}') else {
            return Err(err(lineno, "expected `}` closing the table header".into()));
        };
        let after = rest[end + 1..].trim();
        if !after.is_empty() {
            return Err(err(
                lineno,
                format!("expected only a comment after the table header, found `{after}`"),
            ));
        }
        let columns: Vec<String> = rest[..end]
            .split_whitespace()
            .map(|c| c.to_string())
            .collect();
        if self.f.tables.contains_key(section) {
            self.f.notes.push(format!(
                "{name}:{lineno}: a second table in [{section}]; it replaces the first"
            ));
        }
        self.f.tables.insert(
            section.clone(),
            TirTable {
                columns,
                rows: Vec::new(),
                line: lineno,
                has_header: true,
            },
        );
        self.in_table = true;
        Ok(())
    }

    /// `KEY = value` (`eq` is the position of the `=`); a repeated key keeps the later value.
    fn assignment(&mut self, t: &str, eq: usize, lineno: usize) -> Result<(), TirError> {
        let name = self.name;
        let err = |line: usize, message: String| TirError::new(name, line, message);
        let section = &self.section;
        let key = t[..eq].trim();
        if key.is_empty() || key.contains(char::is_whitespace) {
            return Err(err(
                lineno,
                format!("expected a single key name before `=`, found `{key}`"),
            ));
        }
        let value = parse_value(t[eq + 1..].trim()).map_err(|m| err(lineno, m))?;
        let k = (section.clone(), key.to_ascii_uppercase());
        if let Some(prev) = self.f.entries.get(&k).cloned() {
            self.f.notes.push(format!(
                "{name}:{lineno}: [{}] {} given again (first on line {}); the later value is used",
                section, k.1, prev.line
            ));
            self.f.earlier.entry(k.clone()).or_default().push(prev);
        }
        self.f.entries.insert(
            k,
            TirEntry {
                value,
                line: lineno,
            },
        );
        self.in_table = false;
        Ok(())
    }

    /// A row of numbers (in a table, or starting one without a header line); `false` when
    /// the line is not a table row at all.
    fn table_row(&mut self, t: &str, lineno: usize) -> Result<bool, TirError> {
        let name = self.name;
        let err = |line: usize, message: String| TirError::new(name, line, message);
        let toks: Vec<&str> = t.split_whitespace().collect();
        let nums: Vec<Option<f64>> = toks.iter().map(|s| parse_number(s)).collect();
        let all_numbers = nums.iter().all(|x| x.is_some());
        if !(self.in_table || all_numbers) {
            return Ok(false);
        }
        let section = &self.section;
        if section.is_empty() {
            return Err(err(
                lineno,
                format!("expected a `[SECTION]` header before the table row `{t}`"),
            ));
        }
        if let Some(bad) = toks.iter().zip(&nums).find(|(_, x)| x.is_none()) {
            return Err(err(
                lineno,
                format!("expected a number in the table row, found `{}`", bad.0),
            ));
        }
        let row: Vec<f64> = nums.into_iter().flatten().collect();
        let tab = self.f.tables.entry(section.clone()).or_insert_with(|| {
            let columns = if section == "SHAPE" {
                vec!["radial".to_string(), "width".to_string()]
            } else {
                Vec::new()
            };
            TirTable {
                columns,
                rows: Vec::new(),
                line: lineno,
                has_header: false,
            }
        });
        if !tab.has_header && tab.rows.is_empty() && section != "SHAPE" {
            self.f.notes.push(format!(
                "{name}:{lineno}: rows of numbers without a `{{...}}` header in [{section}]: read as a table"
            ));
        }
        let expected = if tab.columns.is_empty() {
            tab.rows.first().map(|r| r.len())
        } else {
            Some(tab.columns.len())
        };
        if let Some(n) = expected {
            if row.len() != n {
                let what = if tab.columns.is_empty() {
                    "as in the first row".to_string()
                } else {
                    format!("({})", tab.columns.join(" "))
                };
                return Err(err(
                    lineno,
                    format!(
                        "expected {n} numbers in the table row {what}, found {}",
                        row.len()
                    ),
                ));
            }
        }
        tab.rows.push(row);
        self.in_table = true;
        Ok(true)
    }
}

/// The text of a property file from its bytes: UTF-8 (with or without a byte-order mark),
/// UTF-16 little- or big-endian (with a BOM, or without one when every other byte is zero,
/// as Windows tools write it), else Latin-1 (comments with accented letters).
pub fn decode_text(bytes: &[u8]) -> String {
    let utf16 = |b: &[u8], le: bool| -> String {
        let units = b.chunks_exact(2).map(|c| {
            if le {
                u16::from_le_bytes([c[0], c[1]])
            } else {
                u16::from_be_bytes([c[0], c[1]])
            }
        });
        char::decode_utf16(units)
            .map(|r| r.unwrap_or(char::REPLACEMENT_CHARACTER))
            .collect()
    };
    if let Some(rest) = bytes.strip_prefix(&[0xFF, 0xFE]) {
        return utf16(rest, true);
    }
    if let Some(rest) = bytes.strip_prefix(&[0xFE, 0xFF]) {
        return utf16(rest, false);
    }
    // No BOM: ASCII text in UTF-16 has a zero in every second byte.
    if bytes.len() >= 4 && bytes.len().is_multiple_of(2) {
        let n = bytes.len() / 2;
        let zeros = |odd: usize| {
            bytes
                .iter()
                .skip(odd)
                .step_by(2)
                .filter(|&&b| b == 0)
                .count()
        };
        let (even0, odd0) = (zeros(0), zeros(1));
        if odd0 * 10 >= n * 9 && even0 == 0 {
            return utf16(bytes, true);
        }
        if even0 * 10 >= n * 9 && odd0 == 0 {
            return utf16(bytes, false);
        }
    }
    match String::from_utf8(bytes.to_vec()) {
        Ok(s) => s,
        Err(e) => e.into_bytes().iter().map(|&b| b as char).collect(),
    }
}

/// Split a line into code and comment: the comment starts at the first `$` or `!` outside
/// a quoted string (`'...'` or `"..."`).
pub fn split_comment(line: &str) -> (&str, Option<&str>) {
    let mut quote: Option<char> = None;
    for (i, c) in line.char_indices() {
        match quote {
            Some(q) if c == q => quote = None,
            Some(_) => {}
            None => match c {
                '\'' | '"' => quote = Some(c),
                '$' | '!' => return (&line[..i], Some(&line[i + 1..])),
                _ => {}
            },
        }
    }
    (line, None)
}

/// Parse a number as written in .tir files: Rust float syntax plus a leading `+`, `.5`,
/// `5.` and Fortran double-precision exponents (`1.0D-3`, `2.5d+02`).
pub fn parse_number(s: &str) -> Option<f64> {
    let s = s.trim();
    if s.is_empty() {
        return None;
    }
    // Reject words Rust would accept but .tir never means as numbers.
    let lower = s.to_ascii_lowercase();
    if lower.contains("inf") || lower.contains("nan") {
        return None;
    }
    if let Ok(x) = s.parse::<f64>() {
        return Some(x);
    }
    // Fortran: mantissa, D or d, exponent (with digits on both sides of the letter).
    let pos = s.find(['d', 'D'])?;
    let (m, e) = (&s[..pos], &s[pos + 1..]);
    let digits = |t: &str| t.chars().any(|c| c.is_ascii_digit());
    let e_ok = {
        let e = e.strip_prefix(['+', '-']).unwrap_or(e);
        !e.is_empty() && e.chars().all(|c| c.is_ascii_digit())
    };
    if digits(m) && e_ok && !m.contains(['e', 'E']) {
        format!("{m}e{e}").parse::<f64>().ok()
    } else {
        None
    }
}

/// The value of `KEY = value` with the comment already removed.
fn parse_value(s: &str) -> Result<TirValue, String> {
    if s.is_empty() {
        return Ok(TirValue::Text(String::new()));
    }
    let first = s.chars().next().unwrap();
    if first == '\'' || first == '"' {
        let rest = &s[1..];
        let Some(end) = rest.find(first) else {
            return Err(format!("expected a closing {first} for the quoted string"));
        };
        let after = rest[end + 1..].trim();
        if !after.is_empty() {
            return Err(format!(
                "expected only a comment after the quoted string, found `{after}`"
            ));
        }
        return Ok(TirValue::Text(rest[..end].to_string()));
    }
    let mut toks = s.split_whitespace();
    let tok = toks.next().unwrap_or("");
    if let Some(extra) = toks.next() {
        return Err(format!(
            "expected one value (a number or a quoted string), found `{tok}` followed by `{extra}`"
        ));
    }
    Ok(match parse_number(tok) {
        Some(x) => TirValue::Number(x),
        None => TirValue::Text(tok.to_string()),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn basic() {
        let t = "[MODEL]\r\nFITTYP = 61 $ version\r\n\tTYRESIDE\t=\t'LEFT'\r\n! c\n[SHAPE]\n{radial width}\n 1.0 0.0\n 1.0 0.4 $x\n[X]\nA=1.2E5\nB = -.5e-3 ! c\nC = \"q $ q\"\n";
        let f = TirFile::parse(t, "t.tir").unwrap();
        assert_eq!(
            f.get("model", "fittyp").unwrap().value,
            TirValue::Number(61.0)
        );
        assert_eq!(f.text("MODEL", "TYRESIDE").unwrap(), "LEFT");
        assert_eq!(f.tables["SHAPE"].rows.len(), 2);
        assert_eq!(f.get("X", "A").unwrap().value, TirValue::Number(1.2e5));
        assert_eq!(f.get("X", "B").unwrap().value, TirValue::Number(-0.5e-3));
        assert_eq!(f.text("X", "C").unwrap(), "q $ q");
        assert_eq!(f.get("X", "C").unwrap().line, 12);
    }

    #[test]
    fn errors_name_line() {
        let e = TirFile::parse("[A]\nX = 1\nY 2\n", "f.tir").unwrap_err();
        assert_eq!(e.at.line, Some(3));
        assert!(e.to_string().starts_with("f.tir:3:"), "{e}");
        let e = TirFile::parse("[A]\nX = 'abc\n", "f.tir").unwrap_err();
        assert_eq!(e.at.line, Some(2));
        let e = TirFile::parse("[A\n", "f.tir").unwrap_err();
        assert_eq!(e.at.line, Some(1));
        let e = TirFile::parse("[SHAPE]\n1 2\n1 2 3\n", "f.tir").unwrap_err();
        assert_eq!(e.at.line, Some(3));
        assert!(e.message.contains("expected 2 numbers"), "{e}");
        let e = TirFile::parse("1 2\n", "f.tir").unwrap_err();
        assert!(e.message.contains("[SECTION]"), "{e}");
        let e = TirFile::parse("[A]\nX = 1\nPDX1\n", "f.tir").unwrap_err();
        assert_eq!(e.at.line, Some(3));
        assert!(e.message.contains("found `PDX1`"), "{e}");
        let e = TirFile::parse("[SHAPE]\n{a b}\n1 2\n1 x\n", "f.tir").unwrap_err();
        assert_eq!(e.at.line, Some(4));
    }

    #[test]
    fn layouts() {
        // empty value, D exponents, CR-only line ends, headerless table, comments with `=`
        let t = "[A]\rX =  $ nothing\rY = 1.5D-3 ! fortran\rZ=2d2$x\r[shape] $ c\r 1.0 0.0 $ a = b\r1.0\t0.4\r[B]\rW = \"it's\" ! q\r";
        let f = TirFile::parse(t, "f.tir").unwrap();
        assert_eq!(
            f.get("A", "X").unwrap().value,
            TirValue::Text(String::new())
        );
        assert_eq!(f.get("A", "Y").unwrap().value, TirValue::Number(1.5e-3));
        assert_eq!(f.get("A", "Z").unwrap().value, TirValue::Number(200.0));
        let shape = &f.tables["SHAPE"];
        assert_eq!(shape.columns, ["radial", "width"]);
        assert!(!shape.has_header);
        assert_eq!(shape.rows, vec![vec![1.0, 0.0], vec![1.0, 0.4]]);
        assert_eq!(f.get("B", "W").unwrap().line, 9);
        assert_eq!(f.lines, 9);
        assert_eq!(parse_number("1.0D-3"), Some(1.0e-3));
        assert_eq!(parse_number("-.5d+01"), Some(-5.0));
        assert_eq!(parse_number("5."), Some(5.0));
        assert_eq!(parse_number("D5"), None);
        assert_eq!(parse_number("1D"), None);
        assert_eq!(parse_number("1e3D4"), None);
        assert_eq!(parse_number("LEFT"), None);
        assert_eq!(
            split_comment("A = 'x $ y' $ c"),
            ("A = 'x $ y' ", Some(" c"))
        );
    }
}
