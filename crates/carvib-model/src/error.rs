//! Errors in scene and scenario files, each at a [`Location`] (file, line, dotted key).
//!
//! The kinds that recur (unreadable file, TOML syntax, a number out of its range, a bad
//! axis, a data-table row) are variants with their data; the one-off rules of the scene
//! format (a joint whose parent is its child, a rig section that contradicts another) are
//! [`ModelError::Rule`] with the rule's sentence.

pub use carvib_input::{Located, Location};

/// An error in a scene file: names the file, the key and what was expected.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ModelError {
    /// The file could not be read (missing, unreadable, larger than the limit).
    #[error("{at}: cannot read: {why}")]
    Read { at: Location, why: String },
    /// Not TOML, or a key or a type the scene format does not have (serde's message, with
    /// toml's line and column).
    #[error("{at}: invalid scene file:\n{why}")]
    Syntax { at: Location, why: String },
    /// A list of numbers (a point, a vector) with a NaN or an infinity in it.
    #[error("{at}: expected finite numbers")]
    NotFinite { at: Location },
    /// A number that must be finite and is not.
    #[error("{at}: expected a finite {what}, found {value}")]
    NotFiniteValue {
        at: Location,
        what: String,
        value: f64,
    },
    /// A number that must be > 0 (and finite).
    #[error("{at}: expected a {what} > 0, found {value}")]
    NotPositive {
        at: Location,
        what: String,
        value: f64,
    },
    /// A finite number outside `[min, max]` (`(min, max]` when `open_min`): below the range
    /// the message says what was expected, above it that the value is not plausible.
    #[error("{at}: {}", range_text(*.value, .what, *.min, *.open_min, *.max))]
    OutOfRange {
        at: Location,
        what: String,
        value: f64,
        min: f64,
        open_min: bool,
        max: f64,
    },
    /// An axis that is neither a name (`"x"`, `"-z"`) nor a vector.
    #[error("{at}: expected an axis \"x\", \"y\", \"z\" (optionally signed) or a vector [ax, ay, az], found \"{found}\"")]
    BadAxis { at: Location, found: String },
    /// An axis vector of zero length.
    #[error("{at}: axis vector has zero length")]
    ZeroAxis { at: Location },
    /// A row or the header of a data file (road profile, four-post table); `at.line` is
    /// the line in that file.
    #[error("{at}: {why}")]
    Table { at: Location, why: String },
    /// A rule of the scene format that the file breaks, in a sentence that names what was
    /// expected and what was found.
    #[error("{at}: {rule}")]
    Rule { at: Location, rule: String },
}

impl ModelError {
    /// A broken rule of the scene format at `at`.
    pub fn rule(at: Location, rule: impl Into<String>) -> Self {
        ModelError::Rule {
            at,
            rule: rule.into(),
        }
    }
}

/// Every variant has its place (file, line, key): `file()`, `line()`, `key()` and
/// `message()` come with the trait.
impl Located for ModelError {
    fn location(&self) -> Option<&Location> {
        Some(match self {
            ModelError::Read { at, .. }
            | ModelError::Syntax { at, .. }
            | ModelError::NotFinite { at }
            | ModelError::NotFiniteValue { at, .. }
            | ModelError::NotPositive { at, .. }
            | ModelError::OutOfRange { at, .. }
            | ModelError::BadAxis { at, .. }
            | ModelError::ZeroAxis { at }
            | ModelError::Table { at, .. }
            | ModelError::Rule { at, .. } => at,
        })
    }
}

/// The message of [`ModelError::OutOfRange`].
fn range_text(v: f64, what: &str, min: f64, open_min: bool, max: f64) -> String {
    use crate::scene::num;
    if v < min || (open_min && v == min) {
        let op = if open_min { ">" } else { ">=" };
        if min > 0.0 && v <= 0.0 {
            format!(
                "expected a {what} > 0 (at least {}), found {}",
                num(min),
                num(v)
            )
        } else if min > 0.0 {
            format!(
                "{} is below the plausible range of a {what}: expected {op} {}",
                num(v),
                num(min)
            )
        } else {
            format!("expected a {what} {op} {}, found {}", num(min), num(v))
        }
    } else {
        format!(
            "{} is not a plausible {what}: the limit is {} (a unit or typing mistake?)",
            num(v),
            num(max)
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn message_is_the_text_after_the_location() {
        let at = Location::file("car.toml")
            .at_line(3)
            .at_key("bodies.a.mass");
        let e = ModelError::NotPositive {
            at,
            what: "mass [kg]".into(),
            value: -1.0,
        };
        assert_eq!(
            e.to_string(),
            "car.toml:3: `bodies.a.mass`: expected a mass [kg] > 0, found -1"
        );
        assert_eq!(e.message(), "expected a mass [kg] > 0, found -1");
        assert_eq!((e.key(), e.line()), ("bodies.a.mass", Some(3)));
        let whole = ModelError::Read {
            at: Location::file("x.toml"),
            why: "gone".into(),
        };
        assert_eq!(whole.to_string(), "x.toml: cannot read: gone");
        assert_eq!((whole.key(), whole.line()), ("", None));
    }

    #[test]
    fn out_of_range_reads_as_before() {
        let e = |v, min, open_min| ModelError::OutOfRange {
            at: Location::file("f"),
            what: "time step [s]".into(),
            value: v,
            min,
            open_min,
            max: 1.0,
        };
        assert_eq!(
            e(0.0, 1e-6, true).message(),
            "expected a time step [s] > 0 (at least 1e-6), found 0"
        );
        assert_eq!(
            e(1e-7, 1e-6, false).message(),
            "1e-7 is below the plausible range of a time step [s]: expected >= 1e-6"
        );
        assert_eq!(
            e(-1.0, 0.0, false).message(),
            "expected a time step [s] >= 0, found -1"
        );
        assert_eq!(
            e(2.0, 0.0, false).message(),
            "2 is not a plausible time step [s]: the limit is 1 (a unit or typing mistake?)"
        );
    }
}
