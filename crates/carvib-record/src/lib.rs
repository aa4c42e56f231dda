//! MCAP recordings of carvib runs (replayable in Foxglove, readable offline) and WAV export.
//!
//! The API below is the contract with the simulation runner (writer) and the FRF
//! command (reader). Keep it small; Rapier and scene types never appear here.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// A scalar time series written as its own topic (e.g. `/accel/body_front_right`).
#[derive(Debug, Clone)]
pub struct ScalarChannel {
    /// Topic name, e.g. `/accel/body_front_right`.
    pub topic: String,
    /// SI unit, e.g. `m/s^2`, `N`, `m`, `1` for flags.
    pub unit: String,
    /// One line for humans (sensor body, point, axis ...).
    pub description: String,
}

/// A coordinate frame whose pose is written as `foxglove.FrameTransforms` (parent `world`).
#[derive(Debug, Clone)]
pub struct FrameDef {
    pub id: String,
}

/// Shape kinds drawn once in a `foxglove.SceneUpdate`, attached to a frame.
#[derive(Debug, Clone)]
pub enum ShapeKind {
    /// Box with full edge lengths [m].
    Cuboid { size: [f64; 3] },
    /// Cylinder whose axis is the frame's local y axis (wheels), diameter and width [m].
    Cylinder { diameter: f64, width: f64 },
}

#[derive(Debug, Clone)]
pub struct Shape {
    /// Frame the shape moves with.
    pub frame: String,
    pub kind: ShapeKind,
    /// Shape centre in the frame [m].
    pub offset: [f64; 3],
    /// RGBA 0..1.
    pub color: [f64; 4],
}

#[derive(Debug, Clone)]
pub struct Attachment {
    pub name: String,
    pub media_type: String,
    pub data: Vec<u8>,
}

/// Everything fixed before the first sample.
#[derive(Debug, Clone, Default)]
pub struct RecordingSetup {
    pub scalars: Vec<ScalarChannel>,
    pub frames: Vec<FrameDef>,
    pub shapes: Vec<Shape>,
    /// MCAP metadata records: name -> key/value map.
    pub metadata: BTreeMap<String, BTreeMap<String, String>>,
    pub attachments: Vec<Attachment>,
}

/// Pose of a frame in `world`: translation [m] and unit quaternion [x, y, z, w].
#[derive(Debug, Clone, Copy)]
pub struct FramePose {
    pub translation: [f64; 3],
    pub rotation: [f64; 4],
}

#[derive(Debug, thiserror::Error)]
pub enum RecordError {
    #[error("{path}: already exists; pass --overwrite (or choose another output) to replace it")]
    Exists { path: PathBuf },
    #[error("{path}: {message}")]
    Io { path: PathBuf, message: String },
    #[error("{path}: not a carvib recording: {message}")]
    Format { path: PathBuf, message: String },
    #[error("{0}")]
    Usage(String),
}

pub type Result<T> = std::result::Result<T, RecordError>;

/// Streams a recording to `<path>.partial` and renames it to `path` in [`RecordingWriter::finish`].
pub struct RecordingWriter {
    _private: (),
}

impl RecordingWriter {
    /// Create a writer. Fails with [`RecordError::Exists`] if `path` exists and `overwrite` is false.
    pub fn create(path: &Path, setup: &RecordingSetup, overwrite: bool) -> Result<Self> {
        let _ = (path, setup, overwrite);
        todo!("carvib-record: writer")
    }

    /// One sample of every scalar channel, in the order of `setup.scalars`; `t_ns` monotonic.
    pub fn write_scalars(&mut self, t_ns: u64, values: &[f64]) -> Result<()> {
        let _ = (t_ns, values);
        todo!()
    }

    /// One pose per frame of `setup.frames`, in order (already magnified by the caller).
    pub fn write_frames(&mut self, t_ns: u64, poses: &[FramePose]) -> Result<()> {
        let _ = (t_ns, poses);
        todo!()
    }

    /// Write summary/index, flush, rename `<path>.partial` -> `path`. Returns the final path.
    pub fn finish(self) -> Result<PathBuf> {
        todo!()
    }
}

/// One scalar channel read back.
#[derive(Debug, Clone)]
pub struct Channel {
    pub topic: String,
    pub unit: String,
    /// Seconds from the first message of the recording.
    pub times: Vec<f64>,
    pub values: Vec<f64>,
}

#[derive(Debug, Clone)]
pub struct Recording {
    pub channels: Vec<Channel>,
    pub metadata: BTreeMap<String, BTreeMap<String, String>>,
}

impl Recording {
    pub fn channel(&self, topic: &str) -> Option<&Channel> {
        self.channels.iter().find(|c| c.topic == topic)
    }
}

/// Read scalar channels (all, or only `topics`) and metadata.
pub fn read_recording(path: &Path, topics: Option<&[&str]>) -> Result<Recording> {
    let _ = (path, topics);
    todo!()
}
