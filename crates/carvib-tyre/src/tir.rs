//! Reader for tyre property files (`.tir`) as written by MF-Tyre, ADAMS (PAC2002),
//! MFeval, fitting tools and hand editors.
//!
//! Grammar accepted (line oriented, CRLF or LF):
//! * comment lines starting with `!` or `$` (after optional blanks), blank lines;
//! * section headers `[NAME]`, optionally followed by a comment;
//! * assignments `KEY = value` followed by an optional `$` or `!` comment; the value is a
//!   number (`-1.2`, `1.2e+05`, `1.2E5`, `.5`), a quoted string (`'...'` or `"..."`) or a
//!   bare word (kept as a string);
//! * tables: a line `{col1 col2 ...}` starts a table in the current section, followed by
//!   rows of whitespace-separated numbers (e.g. `[SHAPE]` with `{radial width}`).
//!
//! Keys are case-insensitive (stored upper case) and are addressed as (section, key).

use std::collections::BTreeMap;
use std::fmt;

/// A parse error: file name, 1-based line number and what was expected.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{file}:{line}: {message}")]
pub struct TirError {
    pub file: String,
    /// 1-based line number (0 when the error concerns the file as a whole).
    pub line: usize,
    pub message: String,
}

/// A value on the right-hand side of `KEY = value`.
#[derive(Debug, Clone, PartialEq)]
pub enum TirValue {
    Number(f64),
    /// A quoted string (quotes removed) or a bare word that is not a number.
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
    pub columns: Vec<String>,
    pub rows: Vec<Vec<f64>>,
    pub line: usize,
}

/// The parsed file: entries by (SECTION, KEY), tables by section, plus non-fatal notes.
#[derive(Debug, Clone, Default)]
pub struct TirFile {
    pub name: String,
    pub entries: BTreeMap<(String, String), TirEntry>,
    pub tables: BTreeMap<String, TirTable>,
    /// Section names in order of appearance.
    pub sections: Vec<String>,
    /// Non-fatal findings (duplicate keys, ...), already prefixed with file:line.
    pub notes: Vec<String>,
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

    /// A text value (e.g. `PROPERTY_FILE_FORMAT`), numbers rendered as text.
    pub fn text(&self, section: &str, key: &str) -> Option<String> {
        self.get(section, key).map(|e| match &e.value {
            TirValue::Text(s) => s.clone(),
            TirValue::Number(x) => format!("{x}"),
        })
    }

    /// Parse the text of a property file; `name` is used in error messages.
    pub fn parse(text: &str, name: &str) -> Result<TirFile, TirError> {
        let mut f = TirFile {
            name: name.to_string(),
            ..Default::default()
        };
        let err = |line: usize, message: String| TirError {
            file: name.to_string(),
            line,
            message,
        };
        let mut section = String::new();
        let mut in_table = false;
        // Strip a UTF-8 byte-order mark some Windows editors write.
        let text = text.strip_prefix('\u{feff}').unwrap_or(text);
        for (i, raw) in text.split('\n').enumerate() {
            let lineno = i + 1;
            let line = raw.strip_suffix('\r').unwrap_or(raw);
            let t = line.trim();
            if t.is_empty() || t.starts_with('!') || t.starts_with('$') {
                continue;
            }
            if let Some(rest) = t.strip_prefix('[') {
                let Some(end) = rest.find(']') else {
                    return Err(err(
                        lineno,
                        format!("expected `]` closing the section header `{t}`"),
                    ));
                };
                let after = rest[end + 1..].trim();
                if !(after.is_empty() || after.starts_with('$') || after.starts_with('!')) {
                    return Err(err(
                        lineno,
                        format!(
                            "expected only a comment after the section header, found `{after}`"
                        ),
                    ));
                }
                let s = rest[..end].trim().to_ascii_uppercase();
                if s.is_empty() {
                    return Err(err(
                        lineno,
                        "expected a section name between `[` and `]`".into(),
                    ));
                }
                section = s.clone();
                if !f.sections.contains(&s) {
                    f.sections.push(s);
                }
                in_table = false;
                continue;
            }
            if let Some(rest) = t.strip_prefix('{') {
                let Some(end) = rest.find('}') else {
                    return Err(err(lineno, "expected `}` closing the table header".into()));
                };
                let columns: Vec<String> = rest[..end]
                    .split_whitespace()
                    .map(|c| c.to_string())
                    .collect();
                f.tables.insert(
                    section.clone(),
                    TirTable {
                        columns,
                        rows: Vec::new(),
                        line: lineno,
                    },
                );
                in_table = true;
                continue;
            }
            if let Some(eq) = t.find('=') {
                let key = t[..eq].trim();
                if key.is_empty() || key.contains(char::is_whitespace) {
                    return Err(err(
                        lineno,
                        format!("expected a single key name before `=`, found `{key}`"),
                    ));
                }
                let value = parse_value(t[eq + 1..].trim()).map_err(|m| err(lineno, m))?;
                let k = (section.clone(), key.to_ascii_uppercase());
                if let Some(prev) = f.entries.get(&k) {
                    f.notes.push(format!(
                        "{name}:{lineno}: [{}] {} given again (first on line {}); the later value is used",
                        section, k.1, prev.line
                    ));
                }
                f.entries.insert(
                    k,
                    TirEntry {
                        value,
                        line: lineno,
                    },
                );
                in_table = false;
                continue;
            }
            if in_table {
                // Strip a trailing comment on a table row.
                let body = t.split(['$', '!']).next().unwrap_or("");
                let mut row = Vec::new();
                for tok in body.split_whitespace() {
                    row.push(parse_number(tok).ok_or_else(|| {
                        err(
                            lineno,
                            format!("expected a number in the table row, found `{tok}`"),
                        )
                    })?);
                }
                let tab = f.tables.get_mut(&section).expect("table exists");
                if !tab.columns.is_empty() && row.len() != tab.columns.len() {
                    return Err(err(
                        lineno,
                        format!(
                            "expected {} numbers in the table row ({}), found {}",
                            tab.columns.len(),
                            tab.columns.join(" "),
                            row.len()
                        ),
                    ));
                }
                tab.rows.push(row);
                continue;
            }
            return Err(err(
                lineno,
                format!("expected `KEY = value`, a `[SECTION]` header, a `{{...}}` table header or a comment, found `{t}`"),
            ));
        }
        Ok(f)
    }
}

/// Parse a number as written in .tir files (Rust float syntax plus a leading `+`, `.5`).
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
    s.parse::<f64>().ok()
}

fn parse_value(s: &str) -> Result<TirValue, String> {
    if s.is_empty() || s.starts_with('$') || s.starts_with('!') {
        return Err("expected a value after `=`".into());
    }
    let first = s.chars().next().unwrap();
    if first == '\'' || first == '"' {
        let rest = &s[1..];
        let Some(end) = rest.find(first) else {
            return Err(format!("expected a closing {first} for the quoted string"));
        };
        let after = rest[end + 1..].trim();
        if !(after.is_empty() || after.starts_with('$') || after.starts_with('!')) {
            return Err(format!(
                "expected only a comment after the quoted string, found `{after}`"
            ));
        }
        return Ok(TirValue::Text(rest[..end].to_string()));
    }
    let body = s.split(['$', '!']).next().unwrap_or("").trim();
    let mut toks = body.split_whitespace();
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
        assert_eq!(e.line, 3);
        assert!(e.to_string().starts_with("f.tir:3:"), "{e}");
        let e = TirFile::parse("[A]\nX = 'abc\n", "f.tir").unwrap_err();
        assert_eq!(e.line, 2);
        let e = TirFile::parse("[A\n", "f.tir").unwrap_err();
        assert_eq!(e.line, 1);
        let e = TirFile::parse("[A]\nX =  $ nothing\n", "f.tir").unwrap_err();
        assert_eq!(e.line, 2);
        let e = TirFile::parse("[SHAPE]\n{a b}\n1 2\n1 x\n", "f.tir").unwrap_err();
        assert_eq!(e.line, 4);
    }
}
