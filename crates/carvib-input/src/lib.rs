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

/// An error that may say where in a user's input the problem is. Each crate's error type
/// implements [`Located::location`]; the accessors are written once here. An error about a
/// whole file it only has a path of (unreadable, already exists) overrides [`Located::file`].
pub trait Located: std::error::Error {
    /// Where the problem is, if the error says (for a wrapped error: the inner one's).
    fn location(&self) -> Option<&Location>;

    /// The file the problem is in.
    fn file(&self) -> Option<&Path> {
        self.location().map(|at| at.file.as_path())
    }

    /// The 1-based line, where known.
    fn line(&self) -> Option<usize> {
        self.location().and_then(|at| at.line)
    }

    /// The dotted key; `""` for whole-file and table-row problems.
    fn key(&self) -> &str {
        self.location().map_or("", Location::key_str)
    }

    /// What is wrong, without the location (the text after `file:line: `key`: `).
    fn message(&self) -> String {
        let full = self.to_string();
        let Some(at) = self.location() else {
            return full;
        };
        let at = at.to_string();
        full.strip_prefix(&at)
            .and_then(|s| s.strip_prefix(": "))
            .map(str::to_string)
            .unwrap_or(full)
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

    #[derive(Debug)]
    struct Bad(Option<Location>);
    impl fmt::Display for Bad {
        fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
            match &self.0 {
                Some(at) => write!(f, "{at}: expected a mass > 0"),
                None => write!(f, "expected a mass > 0"),
            }
        }
    }
    impl std::error::Error for Bad {}
    impl Located for Bad {
        fn location(&self) -> Option<&Location> {
            self.0.as_ref()
        }
    }

    #[test]
    fn accessors_read_the_location() {
        let e = Bad(Some(
            Location::file("car.toml")
                .at_line(3)
                .at_key("bodies.a.mass"),
        ));
        assert_eq!(e.file(), Some(Path::new("car.toml")));
        assert_eq!((e.line(), e.key()), (Some(3), "bodies.a.mass"));
        assert_eq!(e.message(), "expected a mass > 0");
        let none = Bad(None);
        assert_eq!((none.file(), none.line(), none.key()), (None, None, ""));
        assert_eq!(none.message(), "expected a mass > 0");
    }
}
