//! Rust errors as `carvib.CarvibError`: the message the command line prints (the error and
//! its causes, joined by ": ") and, where the error names them, the file, line and key.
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

/// Where an error points: the first file/line/key found along its chain.
#[derive(Default)]
struct Location {
    file: Option<String>,
    line: Option<usize>,
    key: Option<String>,
}

impl Location {
    fn path(&mut self, p: &Path) {
        self.file.get_or_insert_with(|| p.display().to_string());
    }
    fn at(&mut self, file: &Path, line: Option<usize>, key: &str) {
        if self.file.is_none() && self.key.is_none() {
            self.file = Some(file.display().to_string());
            self.line = line;
            self.key = (!key.is_empty()).then(|| key.to_string());
        }
    }
    fn is_full(&self) -> bool {
        self.file.is_some() && self.key.is_some()
    }
}

/// The located errors of the libraries (`transparent` variants hide their inner error from
/// `source()`, so the enums are matched here).
fn locate(e: &(dyn StdError + 'static), loc: &mut Location) {
    if let Some(m) = e.downcast_ref::<carvib_model::ModelError>() {
        loc.at(m.file(), m.line(), m.key());
    } else if let Some(s) = e.downcast_ref::<carvib_study::StudyError>() {
        loc.at(s.file(), s.line(), s.key());
    } else if let Some(r) = e.downcast_ref::<carvib_record::RecordError>() {
        record(r, loc);
    } else if let Some(r) = e.downcast_ref::<carvib_rig::Error>() {
        match r {
            carvib_rig::Error::Model(m) => loc.at(m.file(), m.line(), m.key()),
            carvib_rig::Error::Record(r) => record(r, loc),
            carvib_rig::Error::Io { path, .. } | carvib_rig::Error::Plot { path, .. } => {
                loc.path(path)
            }
            carvib_rig::Error::Analysis(a) => analysis(a, loc),
            _ => {}
        }
    } else if let Some(a) = e.downcast_ref::<carvib_analysis::Error>() {
        analysis(a, loc);
    } else if let Some(u) = e.downcast_ref::<carvib_update::Error>() {
        match u {
            carvib_update::Error::Io { path, .. } => loc.path(path),
            carvib_update::Error::Model(m) => loc.at(m.file(), m.line(), m.key()),
            other => {
                if let Some(at) = other.location() {
                    loc.at(&at.file, at.line, at.key_str());
                }
            }
        }
    } else if let Some(s) = e.downcast_ref::<carvib_study::Error>() {
        use carvib_study::Error as S;
        match s {
            S::Study(s) => loc.at(s.file(), s.line(), s.key()),
            S::Corrupt { at, .. } => loc.at(&at.file, at.line, at.key_str()),
            S::Record(r) => record(r, loc),
            S::Io { path, .. }
            | S::ForeignShard { path, .. }
            | S::SampleBeyond { path, .. }
            | S::SampleDiffers { path, .. } => loc.path(path),
            S::NoShards { dir } | S::SamplesMissing { dir, .. } => loc.path(dir),
            S::Interrupted { file, .. } => loc.path(file),
            _ => {}
        }
    }
}

fn analysis(a: &carvib_analysis::Error, loc: &mut Location) {
    use carvib_analysis::Error as A;
    match a {
        A::Model(m) => loc.at(m.file(), m.line(), m.key()),
        A::Record(r) => record(r, loc),
        A::Io { path, .. } | A::Plot { path, .. } => loc.path(path),
        other => {
            // A table read from text (no file) has an empty path: the file is found further up.
            if let Some(at) = other
                .location()
                .filter(|at| !at.file.as_os_str().is_empty())
            {
                loc.at(&at.file, at.line, at.key_str());
            }
        }
    }
}

fn record(r: &carvib_record::RecordError, loc: &mut Location) {
    use carvib_record::RecordError as R;
    match r {
        R::Exists { path } | R::Io { path, .. } | R::Format { path, .. } | R::Wav { path, .. } => {
            loc.path(path)
        }
        R::NoSpace { path, .. } => loc.path(path),
        R::Usage(_) => {}
    }
}

/// A Rust error as a `CarvibError` with its location.
pub fn to_py(e: &(dyn StdError + 'static)) -> PyErr {
    let mut msg = e.to_string();
    let mut loc = Location::default();
    locate(e, &mut loc);
    let mut cur = e.source();
    while let Some(s) = cur {
        let t = s.to_string();
        if !msg.contains(&t) {
            msg.push_str(": ");
            msg.push_str(&t);
        }
        if !loc.is_full() {
            locate(s, &mut loc);
        }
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
