//! Rust errors as `carvib.CarvibError`: the message the command line prints (the error and
//! its causes, joined by ": ") and, where the error names them, the file, line and key.
use carvib_model::Located;
use pyo3::prelude::*;
use std::error::Error as StdError;
use std::path::Path;

pyo3::create_exception!(
    carvib,
    CarvibError,
    pyo3::exceptions::PyException,
    "An error of carvib. `file`, `line` and `key` name where the input is wrong, where the \
     error says so (else None); str(e) is the message the command line prints."
);

/// Where an error points: file, line and key of the first error along the chain that names
/// a file.
#[derive(Default)]
struct Found {
    file: Option<String>,
    line: Option<usize>,
    key: Option<String>,
}

/// The error as one of the libraries' located errors (each type tried once; a wrapper's
/// `Located` impl looks into what its `transparent` variants hide from `source()`).
fn located<'a>(e: &'a (dyn StdError + 'static)) -> Option<&'a dyn Located> {
    fn as_located<'a, T: Located + 'static>(
        e: &'a (dyn StdError + 'static),
    ) -> Option<&'a dyn Located> {
        e.downcast_ref::<T>().map(|t| t as &dyn Located)
    }
    as_located::<carvib_model::ModelError>(e)
        .or_else(|| as_located::<carvib_study::StudyError>(e))
        .or_else(|| as_located::<carvib_study::Error>(e))
        .or_else(|| as_located::<carvib_rig::Error>(e))
        .or_else(|| as_located::<carvib_analysis::Error>(e))
        .or_else(|| as_located::<carvib_update::Error>(e))
        .or_else(|| as_located::<carvib_tyre::TyreError>(e))
}

/// The file a recording error names (carvib-record's errors name paths only).
fn record_file<'a>(e: &'a (dyn StdError + 'static)) -> Option<&'a Path> {
    e.downcast_ref::<carvib_record::RecordError>()
        .and_then(carvib_analysis::error::record_file)
}

impl Found {
    /// Takes the place `e` names, unless an error before it along the chain named a file.
    fn take(&mut self, e: &(dyn StdError + 'static)) {
        if self.file.is_some() {
            return;
        }
        if let Some(l) = located(e) {
            if let Some(f) = l.file() {
                self.file = Some(f.display().to_string());
                self.line = l.line();
                self.key = (!l.key().is_empty()).then(|| l.key().to_string());
            }
        } else if let Some(f) = record_file(e) {
            self.file = Some(f.display().to_string());
        }
    }
}

/// A Rust error as a `CarvibError` with its location.
pub fn to_py(e: &(dyn StdError + 'static)) -> PyErr {
    let mut msg = e.to_string();
    let mut loc = Found::default();
    loc.take(e);
    let mut cur = e.source();
    while let Some(s) = cur {
        let t = s.to_string();
        if !msg.contains(&t) {
            msg.push_str(": ");
            msg.push_str(&t);
        }
        loc.take(s);
        cur = s.source();
    }
    with_location(msg, loc.file, loc.line, loc.key)
}

/// A `CarvibError` from a message and its location.
pub fn with_location(
    msg: String,
    file: Option<String>,
    line: Option<usize>,
    key: Option<String>,
) -> PyErr {
    Python::attach(|py| {
        let err = CarvibError::new_err(msg.clone());
        let v = err.value(py);
        // Setting attributes on a fresh exception instance cannot fail.
        let _ = v.setattr("message", msg);
        let _ = v.setattr("file", file);
        let _ = v.setattr("line", line);
        let _ = v.setattr("key", key);
        err
    })
}

/// A plain message (bad arguments of the Python call itself).
pub fn invalid(msg: impl Into<String>) -> PyErr {
    with_location(msg.into(), None, None, None)
}

/// `?` on library results inside the functions: `.map_err(py_err)`.
pub fn py_err<E: StdError + 'static>(e: E) -> PyErr {
    to_py(&e)
}
