//! Where in a user's input a problem is.
//!
//! Every crate that reads a file a user wrote (scene, scenario, study, update, `.tir`,
//! UFF, CSV tables) reports problems at a [`Location`]: the file, the 1-based line where
//! it is known and the dotted key (`joints.D.dofs[1].stiffness`). Error types carry a
//! `Location` in their variants instead of formatting one into a string, so a caller can
//! match on the key or the line, and every message reads the same way:
//! `file:line: `key`: what was expected`.

use std::fmt;
use std::path::{Path, PathBuf};

/// A place in an input file. `line` and `key` are optional: a whole-file problem has
/// neither; a row of a data table has a line and no key.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct Location {
    pub file: PathBuf,
    /// 1-based line, where it could be found.
    pub line: Option<usize>,
    /// Dotted key path; `None` for whole-file or table-row problems.
    pub key: Option<String>,
}

impl Location {
    /// The whole file.
    pub fn file(path: impl AsRef<Path>) -> Self {
        Location {
            file: path.as_ref().to_path_buf(),
            line: None,
            key: None,
        }
    }

    /// The same place at a line (`None` keeps it unknown).
    pub fn at_line(mut self, line: impl Into<Option<usize>>) -> Self {
        self.line = line.into();
        self
    }

    /// The same place at a key (an empty key means none).
    pub fn at_key(mut self, key: impl Into<String>) -> Self {
        let key = key.into();
        self.key = (!key.is_empty()).then_some(key);
        self
    }

    /// The key, or `""` when there is none.
    pub fn key_str(&self) -> &str {
        self.key.as_deref().unwrap_or("")
    }
}

/// `file`, `file:line`, `file: `key`` or `file:line: `key``.
impl fmt::Display for Location {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}", self.file.display())?;
        if let Some(l) = self.line {
            write!(f, ":{l}")?;
        }
        if let Some(k) = &self.key {
            write!(f, ": `{k}`")?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reads_like_a_compiler_message() {
        let at = Location::file("scenes/car.toml");
        assert_eq!(at.to_string(), "scenes/car.toml");
        assert_eq!(at.clone().at_line(12).to_string(), "scenes/car.toml:12");
        assert_eq!(
            at.clone().at_key("joints.D.stiffness").to_string(),
            "scenes/car.toml: `joints.D.stiffness`"
        );
        let full = at.at_line(12).at_key("joints.D.stiffness");
        assert_eq!(full.to_string(), "scenes/car.toml:12: `joints.D.stiffness`");
        assert_eq!(full.key_str(), "joints.D.stiffness");
        assert_eq!(full.clone().at_key("").key, None);
    }
}
