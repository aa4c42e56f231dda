//! MCAP recordings of carvib runs (replayable in Foxglove, readable offline) and WAV export.
//!
//! The API below is the contract with the simulation runner (writer) and the FRF
//! command (reader). Keep it small; Rapier and scene types never appear here.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

mod clock;
mod foxglove;
mod groups;
pub mod interrupt;
pub mod output;
pub mod proto;
mod reader;
mod summary_order;
mod wav;

pub use clock::{format_rfc3339, now_ns, parse_time};
pub use groups::{envelope_paths, group_of, plot_path, ENVELOPE_WINDOW_NS};
pub use proto::FrameTransform;
pub use reader::{ScalarRows, ScalarSample, ScalarStream, StreamChannel};
pub use wav::{export_wav, sidecar_path, WavExport};

/// A scalar time series, named like a topic (e.g. `/accel/body_front_right`) and recorded as
/// a field of its subsystem's group message (`/accel`, field `body_front_right`; [`group_of`]).
#[derive(Debug, Clone)]
pub struct ScalarChannel {
    /// Topic name, e.g. `/accel/body_front_right`.
    pub topic: String,
    /// SI unit, e.g. `m/s^2`, `N`, `m`, `1` for flags.
    pub unit: String,
    /// One line for humans (sensor body, point, axis ...).
    pub description: String,
}

/// A coordinate frame whose pose is written on `/tf` (protobuf `foxglove.FrameTransforms`),
/// relative to `parent` (`world` or a frame listed before it).
#[derive(Debug, Clone)]
pub struct FrameDef {
    pub id: String,
    pub parent: String,
    /// Written at the low rate instead: on [`TF_SLOW_TOPIC`] with the first and every
    /// [`SLOW_FRAME_EVERY`]-th `write_frames` call (frames looked at now and then, such as
    /// a second, stronger view, or that stand still, such as a camera frame).
    pub slow: bool,
}

impl FrameDef {
    /// A frame whose pose is given in `world`, written with every `write_frames` call.
    pub fn in_world(id: impl Into<String>) -> FrameDef {
        FrameDef {
            id: id.into(),
            parent: "world".into(),
            slow: false,
        }
    }

    /// The same frame written at the low rate ([`FrameDef::slow`]).
    pub fn at_low_rate(self) -> FrameDef {
        FrameDef { slow: true, ..self }
    }
}

/// Shape kinds drawn once in a `foxglove.SceneUpdate`, attached to a frame.
#[derive(Debug, Clone)]
pub enum ShapeKind {
    /// Box with full edge lengths [m].
    Cuboid { size: [f64; 3] },
    /// Cylinder whose axis is the frame's local y axis (wheels), diameter and width [m].
    Cylinder { diameter: f64, width: f64 },
    /// A text label at the shape's offset, facing the viewer, `font_size` in screen pixels.
    Text { text: String, font_size: f64 },
    /// A triangle mesh: vertices in the shape's pose [m], three indices per triangle.
    Mesh {
        points: Vec<[f64; 3]>,
        indices: Vec<u32>,
    },
}

/// A second, static scene on its own topic (e.g. the same car at a stronger
/// magnification, on its own frames), re-published like [`SCENE_TOPIC`].
#[derive(Debug, Clone)]
pub struct ExtraScene {
    pub topic: String,
    pub shapes: Vec<Shape>,
    pub metadata: Vec<(String, String)>,
}

/// An arrow that shows a scalar channel in the 3D view: on `topic`, a `foxglove.SceneUpdate`
/// written with every `/tf` message, at the point `offset` in `frame`, pointing along
/// `direction` (unit vector in `frame`) when the channel's last value is positive, against
/// it when negative, its length `metres_per_unit` × |value|. It lies on the side of the
/// point opposite `direction` (a shaker's side): its head at the point for a positive
/// value, its tail there for a negative one.
#[derive(Debug, Clone)]
pub struct ChannelArrow {
    pub topic: String,
    pub frame: String,
    pub offset: [f64; 3],
    pub direction: [f64; 3],
    /// Index of the channel in [`RecordingSetup::scalars`].
    pub channel: usize,
    pub metres_per_unit: f64,
    pub color: [f64; 4],
}

#[derive(Debug, Clone)]
pub struct Shape {
    /// Frame the shape moves with.
    pub frame: String,
    pub kind: ShapeKind,
    /// Shape centre in the frame [m].
    pub offset: [f64; 3],
    /// Orientation of the shape in the frame, unit quaternion [x, y, z, w].
    pub rotation: [f64; 4],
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
    /// Key/value pairs written into every entity of the scene (Foxglove shows them in the
    /// entity's details and in a Raw Messages panel), e.g. the 3D view's magnification.
    pub scene_metadata: Vec<(String, String)>,
    /// Further static scenes on their own topics.
    pub extra_scenes: Vec<ExtraScene>,
    /// Arrows drawn from scalar channels (a shaker's force).
    pub arrows: Vec<ChannelArrow>,
    /// MCAP metadata records: name -> key/value map.
    pub metadata: BTreeMap<String, BTreeMap<String, String>>,
    pub attachments: Vec<Attachment>,
    /// Added to every time the runner passes (simulation time) to give the log time:
    /// the run's wall-clock start in ns since the Unix epoch, so that Foxglove's clock shows
    /// when the test ran; 0 = log time is simulation time. When not 0 it is recorded in the
    /// metadata record [`TIME_METADATA`] and [`Recording::log_time_offset_ns`] returns it.
    pub log_time_offset_ns: u64,
}

/// A block of a run (a stretch simulated on its own, possibly on another core), marked on
/// [`BLOCK_TOPIC`] at its first and last sample and announced on [`LOG_TOPIC`].
#[derive(Debug, Clone)]
pub struct BlockMarker {
    /// 0-based index and number of blocks.
    pub block: usize,
    pub blocks: usize,
    /// True when the block was warmed up (from rest, before its first recorded sample) over
    /// the same excitation as the block before: the excitation continues exactly and the
    /// response differs from one continuous run only by what is left of that start. False
    /// when it starts from rest at the design position here (poses and channels jump).
    pub warmed_up: bool,
    /// Recorded span, simulation time [s] (`end_s` NaN when not known yet: a block whose
    /// driver decides its end; written as null).
    pub start_s: f64,
    pub end_s: f64,
    /// One line for humans: what the block is (e.g. "realisation 2 of 4").
    pub note: String,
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
    /// A recording that cannot be exported as a WAV file (`path` names the recording, or
    /// the output that would replace it): no matching channel, non-uniform sampling, a
    /// rate that is not whole Hz, non-finite values, a range 32-bit floats cannot hold.
    #[error("{}: {why}", path.display())]
    Wav { path: PathBuf, why: String },
    #[error("no space left on {path} ({})", output::space_note(*needed_mb, *free_mb))]
    NoSpace {
        path: PathBuf,
        needed_mb: Option<f64>,
        free_mb: Option<f64>,
    },
}

pub type Result<T> = std::result::Result<T, RecordError>;

/// Topic of the `foxglove.FrameTransforms` messages.
pub const TF_TOPIC: &str = "/tf";
/// Topic of the frames written at the low rate ([`FrameDef::slow`]), `foxglove.FrameTransforms`
/// too (Foxglove's 3D panel joins the frames of every transform topic into one tree).
pub const TF_SLOW_TOPIC: &str = "/tf_slow";
/// Slow frames are written with every this-many-th `write_frames` call (the runner writes
/// poses at 100 Hz: 25 Hz).
pub const SLOW_FRAME_EVERY: u64 = 4;
/// Poses on `/tf` are rounded to this grid (2^-30: 0.93 nm, and quaternion components to
/// 2^-30, 1.9e-9 rad): their last 20-odd mantissa bits, noise far below anything drawn or
/// measured, are then zeros that compress, which makes `/tf` 2× smaller
/// (docs/recording.md). A power of two, so the rounding is exact and the same everywhere.
pub const TF_RESOLUTION: f64 = 1.0 / (1u64 << 30) as f64;

/// `v` rounded to the nearest multiple of [`TF_RESOLUTION`], as written on `/tf`.
pub fn tf_round(v: f64) -> f64 {
    (v / TF_RESOLUTION).round() * TF_RESOLUTION
}
/// Topic of the `foxglove.SceneUpdate` that draws the vehicle.
pub const SCENE_TOPIC: &str = "/vehicle/scene";
/// Topic of the block markers (`carvib.RunBlock`, JSON), [`RecordingWriter::write_block_start`].
pub const BLOCK_TOPIC: &str = "/run/block";
/// Topic of the run's log messages (`foxglove.Log`, JSON): one at every block start.
pub const LOG_TOPIC: &str = "/run/log";
/// The scene is re-published every this many ns of log time: a viewer that missed the first
/// one (Foxglove playing on after a panel subscribed late, a reader starting mid-file
/// without back-fill) has the vehicle within a second.
pub const SCENE_REPUBLISH_NS: u64 = 1_000_000_000;
/// Metadata record of the time base (written when the log time offset is not 0):
/// `log_time_offset_ns` (log time − simulation time), `start_time` (RFC 3339, UTC).
pub const TIME_METADATA: &str = "carvib.time";
/// Target uncompressed chunk size [bytes]: bounds the writer's memory and the seek granularity.
pub const CHUNK_SIZE: u64 = 1 << 20;

/// The name a recording has while it is being written: `<path>.partial`.
pub fn partial_path(path: &Path) -> PathBuf {
    let mut s = path.as_os_str().to_owned();
    s.push(".partial");
    PathBuf::from(s)
}

type McapWriter = mcap::Writer<std::io::BufWriter<std::fs::File>>;

/// Streams a recording to `<path>.partial` and renames it to `path` in [`RecordingWriter::finish`].
///
/// Dropping the writer without calling `finish` leaves the unfinished `<path>.partial` on disk
/// (no summary, no footer: readers reject it) and never creates `path`.
pub struct RecordingWriter {
    mcap: Option<McapWriter>,
    path: PathBuf,
    partial: PathBuf,
    overwrite: bool,
    /// The scalar groups with their channel and envelope channel ids.
    groups: Vec<(groups::Group, u16, u16)>,
    n_scalars: usize,
    envelope: groups::Envelope,
    /// Envelope messages written at `finish`: their bytes one after the other, and per
    /// message (channel, log time, end of its bytes).
    held_envelopes: Vec<u8>,
    held_index: Vec<(u16, u64, usize)>,
    /// Scratch for one message's bytes and one group's values.
    buf: Vec<u8>,
    vals: Vec<f64>,
    frames: Vec<FrameDef>,
    tf_id: Option<u16>,
    /// `/tf_slow`, when a frame is slow; `write_frames` calls so far.
    tf_slow_id: Option<u16>,
    frame_calls: u64,
    scene_id: Option<u16>,
    extra_scenes: Vec<(u16, ExtraScene)>,
    /// Arrow channels, the last value written of each arrow's scalar, whether its frame is slow.
    arrows: Vec<(u16, ChannelArrow, f64, bool)>,
    /// `/run/block` and `/run/log`, added with the first block marker.
    marker_ids: Option<(u16, u16)>,
    shapes: Vec<Shape>,
    scene_metadata: Vec<(String, String)>,
    offset: u64,
    last_t: Option<u64>,
    last_scalar_t: Option<u64>,
    last_frame_t: Option<u64>,
    next_scene_t: Option<u64>,
}

impl RecordingWriter {
    /// Create a writer. Fails with [`RecordError::Exists`] if `path` exists and `overwrite` is false.
    pub fn create(path: &Path, setup: &RecordingSetup, overwrite: bool) -> Result<Self> {
        validate_setup(setup)?;
        let groups = groups::groups(&setup.scalars)?;
        let (partial, file) = open_partial(path, overwrite)?;
        let opts = mcap::WriteOptions::new()
            .compression(Some(mcap::Compression::Zstd))
            .chunk_size(Some(CHUNK_SIZE))
            .compression_threads(0)
            .library(format!("carvib-record {}", env!("CARGO_PKG_VERSION")));
        // Message indexes stay on: Foxglove refuses chunks without them.
        let mut w = RecordingWriter {
            mcap: None,
            path: path.to_owned(),
            partial,
            overwrite,
            groups: Vec::new(),
            n_scalars: setup.scalars.len(),
            envelope: groups::Envelope::new(setup.scalars.len()),
            held_envelopes: Vec::new(),
            held_index: Vec::new(),
            buf: Vec::new(),
            vals: Vec::new(),
            frames: setup.frames.clone(),
            tf_id: None,
            tf_slow_id: None,
            frame_calls: 0,
            scene_id: None,
            extra_scenes: Vec::new(),
            arrows: Vec::new(),
            marker_ids: None,
            shapes: setup.shapes.clone(),
            scene_metadata: setup.scene_metadata.clone(),
            offset: setup.log_time_offset_ns,
            last_t: None,
            last_scalar_t: None,
            last_frame_t: None,
            next_scene_t: None,
        };
        let mut m = opts
            .create(std::io::BufWriter::with_capacity(1 << 16, file))
            .map_err(|e| w.mcap_err(e))?;
        (|| -> mcap::McapResult<()> {
            write_metadata_and_attachments(&mut m, setup)?;
            w.add_group_channels(&mut m, &groups, &setup.scalars)?;
            w.add_scene_channels(&mut m, setup)
        })()
        .map_err(|e| w.mcap_err(e))?;
        w.mcap = Some(m);
        Ok(w)
    }

    /// Every group's channel and its envelope's, in the order of the groups (ids in that order).
    fn add_group_channels(
        &mut self,
        m: &mut McapWriter,
        groups: &[groups::Group],
        scalars: &[ScalarChannel],
    ) -> mcap::McapResult<()> {
        for g in groups {
            let sid = m.add_schema(
                &format!("carvib.{}", g.message),
                "protobuf",
                &proto::doubles_descriptor_set(&g.message, &g.fields),
            )?;
            let meta = groups::group_metadata(g, scalars);
            let id = m.add_channel(sid, &g.topic, "protobuf", &meta)?;
            let env = format!("{}Envelope", g.message);
            let sid = m.add_schema(
                &format!("carvib.{env}"),
                "protobuf",
                &proto::doubles_descriptor_set(&env, &groups::envelope_fields(g)),
            )?;
            let meta = BTreeMap::from([
                (groups::ENVELOPE_OF_KEY.to_string(), g.topic.clone()),
                (
                    "window_s".to_string(),
                    format!("{}", ENVELOPE_WINDOW_NS as f64 * 1e-9),
                ),
                (
                    "note".to_string(),
                    "min and max of every channel of the group over each window, logged at the first sample after it".to_string(),
                ),
            ]);
            let topic = format!("{}{}", g.topic, groups::ENVELOPE_SUFFIX);
            let eid = m.add_channel(sid, &topic, "protobuf", &meta)?;
            self.groups.push((g.clone(), id, eid));
        }
        Ok(())
    }

    /// `/tf` (and `/tf_slow` when a frame is slow), then the scene, the extra scenes and the
    /// arrows, in setup order.
    fn add_scene_channels(
        &mut self,
        m: &mut McapWriter,
        setup: &RecordingSetup,
    ) -> mcap::McapResult<()> {
        if !setup.frames.is_empty() {
            let sid = m.add_schema(
                proto::FRAME_TRANSFORMS_SCHEMA_NAME,
                "protobuf",
                &proto::frame_transforms_descriptor_set(),
            )?;
            self.tf_id = Some(m.add_channel(sid, TF_TOPIC, "protobuf", &BTreeMap::new())?);
            if setup.frames.iter().any(|f| f.slow) {
                let meta = BTreeMap::from([(
                    "note".to_string(),
                    format!(
                        "frames written with every {SLOW_FRAME_EVERY}th pose message of {TF_TOPIC}"
                    ),
                )]);
                self.tf_slow_id = Some(m.add_channel(sid, TF_SLOW_TOPIC, "protobuf", &meta)?);
            }
        }
        if setup.shapes.is_empty() {
            return Ok(());
        }
        let sid = m.add_schema(
            foxglove::SCENE_UPDATE,
            "jsonschema",
            &foxglove::scene_update_schema(),
        )?;
        self.scene_id = Some(m.add_channel(sid, SCENE_TOPIC, "json", &BTreeMap::new())?);
        for e in &setup.extra_scenes {
            let id = m.add_channel(sid, &e.topic, "json", &BTreeMap::new())?;
            self.extra_scenes.push((id, e.clone()));
        }
        for a in &setup.arrows {
            let id = m.add_channel(sid, &a.topic, "json", &BTreeMap::new())?;
            // An arrow on a slow frame is drawn at the frame's rate.
            let slow = setup.frames.iter().any(|f| f.id == a.frame && f.slow);
            self.arrows.push((id, a.clone(), 0.0, slow));
        }
        Ok(())
    }

    /// One sample of every scalar channel, in the order of `setup.scalars`; `t_ns`
    /// (simulation time; the log time is `t_ns + setup.log_time_offset_ns`) monotonic.
    pub fn write_scalars(&mut self, t_ns: u64, values: &[f64]) -> Result<()> {
        if values.len() != self.n_scalars {
            return Err(RecordError::Usage(format!(
                "write_scalars: got {} values for {} scalar channels",
                values.len(),
                self.n_scalars
            )));
        }
        self.check_time(t_ns, self.last_scalar_t, "write_scalars")?;
        self.maybe_scene(t_ns)?;
        let window = t_ns / ENVELOPE_WINDOW_NS;
        if self.envelope.window.is_some_and(|w| w != window) {
            self.write_envelopes(t_ns)?;
        }
        self.envelope.add(window, values);
        let (mut buf, mut vals) = (
            std::mem::take(&mut self.buf),
            std::mem::take(&mut self.vals),
        );
        let mut r = Ok(());
        for k in 0..self.groups.len() {
            let (g, id, _) = &self.groups[k];
            vals.clear();
            vals.extend(g.members.iter().map(|&i| values[i]));
            buf.clear();
            proto::encode_doubles(&mut buf, &vals);
            r = self.write_msg(*id, t_ns, &buf);
            if r.is_err() {
                break;
            }
        }
        (self.buf, self.vals) = (buf, vals);
        r?;
        for a in &mut self.arrows {
            a.2 = values[a.1.channel];
        }
        self.last_scalar_t = Some(t_ns);
        self.last_t = Some(t_ns);
        Ok(())
    }

    /// The envelope of the window held, one message per group at `t_ns`, then reset.
    ///
    /// Held in memory until [`finish`](Self::finish) writes them into chunks of their own
    /// (about 0.7 kB a second of run: 25 MB for an hour), so a full-range plot of an
    /// envelope reads those chunks and not the samples' (docs/recording.md, "Long runs").
    fn write_envelopes(&mut self, t_ns: u64) -> Result<()> {
        let log_time = self.log_time(t_ns)?;
        for (g, _, eid) in &self.groups {
            self.envelope.take(g, &mut self.held_envelopes);
            self.held_index
                .push((*eid, log_time, self.held_envelopes.len()));
        }
        self.envelope.reset();
        Ok(())
    }

    /// Ends the samples' last chunk and writes the held envelope messages after it, in
    /// chunks that hold nothing else.
    fn write_held_envelopes(&mut self) -> Result<()> {
        let m = self.mcap.as_mut().expect("writer present until finish");
        let r = m.flush();
        r.map_err(|e| self.mcap_err(e))?;
        let (data, index) = (
            std::mem::take(&mut self.held_envelopes),
            std::mem::take(&mut self.held_index),
        );
        let mut start = 0;
        for (channel_id, log_time, end) in index {
            let header = mcap::records::MessageHeader {
                channel_id,
                sequence: 0,
                log_time,
                publish_time: log_time,
            };
            let m = self.mcap.as_mut().expect("writer present until finish");
            let r = m.write_to_known_channel(&header, &data[start..end]);
            r.map_err(|e| self.mcap_err(e))?;
            start = end;
        }
        Ok(())
    }

    /// One pose per frame of `setup.frames`, in order (already magnified by the caller).
    pub fn write_frames(&mut self, t_ns: u64, poses: &[FramePose]) -> Result<()> {
        let Some(tf_id) = self.tf_id else {
            return Err(RecordError::Usage(
                "write_frames: the recording setup has no frames".into(),
            ));
        };
        if poses.len() != self.frames.len() {
            return Err(RecordError::Usage(format!(
                "write_frames: got {} poses for {} frames",
                poses.len(),
                self.frames.len()
            )));
        }
        if let Some((f, _)) = self.frames.iter().zip(poses).find(|(_, p)| {
            !(p.translation
                .iter()
                .chain(&p.rotation)
                .all(|v| v.is_finite()))
        }) {
            return Err(RecordError::Usage(format!(
                "write_frames: non-finite pose of frame `{}` at t = {t_ns} ns",
                f.id
            )));
        }
        self.check_time(t_ns, self.last_frame_t, "write_frames")?;
        self.maybe_scene(t_ns)?;
        let log_time = self.log_time(t_ns)?;
        let slow_now = self.frame_calls.is_multiple_of(SLOW_FRAME_EVERY);
        self.frame_calls += 1;
        let mut topics = vec![(Some(tf_id), false)];
        if slow_now {
            topics.push((self.tf_slow_id, true));
        }
        for (id, slow) in topics {
            let Some(id) = id else { continue };
            let transforms = tf_transforms(&self.frames, poses, log_time, slow);
            if !transforms.is_empty() {
                self.write_msg(id, t_ns, &proto::encode_frame_transforms(&transforms))?;
            }
        }
        for i in 0..self.arrows.len() {
            let (id, a, v, slow) = &self.arrows[i];
            if *slow && !slow_now {
                continue;
            }
            let data = foxglove::channel_arrow(log_time, a, *v);
            self.write_msg(*id, t_ns, &data)?;
        }
        self.last_frame_t = Some(t_ns);
        self.last_t = Some(t_ns);
        Ok(())
    }

    /// Marks the start of block `m` at `t_ns` (its first recorded sample; call before that
    /// sample): a `/run/block` message and a `/run/log` line that says whether the
    /// recording jumps here (warning) or continues (info). The two topics are added to the
    /// file with the first marker.
    pub fn write_block_start(&mut self, t_ns: u64, m: &BlockMarker) -> Result<()> {
        let (block_id, log_id) = self.marker_channels(t_ns)?;
        let data = foxglove::run_block(self.log_time(t_ns)?, m, "start");
        self.write_msg(block_id, t_ns, &data)?;
        let (level, what) = if m.warmed_up || m.block == 0 {
            (
                2,
                if m.block == 0 {
                    "starts from rest at the design position"
                } else {
                    "continues the excitation of the block before (computed apart, warmed up over the same excitation from rest: the response may differ from one continuous run by a little, dying out)"
                },
            )
        } else {
            (3, "starts from rest at the design position: poses and channels jump here (an independent block, not the continuation of the one before)")
        };
        let text = format!(
            "block {} of {} ({}{}) {what}",
            m.block + 1,
            m.blocks,
            // The end of a block whose driver decides it is known only at its end marker.
            if m.end_s.is_finite() {
                format!("{:.3}–{:.3} s", m.start_s, m.end_s)
            } else {
                format!("from {:.3} s, as long as its driver decides", m.start_s)
            },
            if m.note.is_empty() {
                String::new()
            } else {
                format!(", {}", m.note)
            }
        );
        let data = foxglove::log(self.log_time(t_ns)?, level, &text);
        self.write_msg(log_id, t_ns, &data)?;
        self.last_t = Some(t_ns);
        Ok(())
    }

    /// Marks the last recorded sample of block `m` (call after writing it).
    pub fn write_block_end(&mut self, t_ns: u64, m: &BlockMarker) -> Result<()> {
        let (block_id, _) = self.marker_channels(t_ns)?;
        let data = foxglove::run_block(self.log_time(t_ns)?, m, "end");
        self.write_msg(block_id, t_ns, &data)?;
        self.last_t = Some(t_ns);
        Ok(())
    }

    fn marker_channels(&mut self, t_ns: u64) -> Result<(u16, u16)> {
        self.check_time(t_ns, None, "block marker")?;
        if let Some(ids) = self.marker_ids {
            return Ok(ids);
        }
        let m = self.mcap.as_mut().expect("writer present until finish");
        let r = (|| -> mcap::McapResult<(u16, u16)> {
            let sid = m.add_schema(
                foxglove::RUN_BLOCK,
                "jsonschema",
                &foxglove::run_block_schema(),
            )?;
            let b = m.add_channel(sid, BLOCK_TOPIC, "json", &BTreeMap::new())?;
            let sid = m.add_schema(foxglove::LOG, "jsonschema", &foxglove::log_schema())?;
            let l = m.add_channel(sid, LOG_TOPIC, "json", &BTreeMap::new())?;
            Ok((b, l))
        })();
        let ids = r.map_err(|e| self.mcap_err(e))?;
        self.marker_ids = Some(ids);
        Ok(ids)
    }

    /// Writes a metadata record after the messages (e.g. what a run actually did). A
    /// record with the name of an earlier one replaces it for the readers (the reader
    /// keeps the last record of a name).
    pub fn write_metadata(&mut self, name: &str, map: &BTreeMap<String, String>) -> Result<()> {
        let r = self
            .mcap
            .as_mut()
            .expect("writer present until finish")
            .write_metadata(&mcap::records::Metadata {
                name: name.to_string(),
                metadata: map.clone(),
            });
        r.map_err(|e| self.mcap_err(e))
    }

    /// Write summary/index, flush, rename `<path>.partial` -> `path`. Returns the final path.
    ///
    /// Identical input gives a bit-identical file: the summary's schema and channel records
    /// are put in id order (mcap 0.24 writes them in random `HashMap` order).
    pub fn finish(mut self) -> Result<PathBuf> {
        if self.envelope.window.is_some() {
            // The last window, at the last message's time (log time must not decrease).
            let t = self.last_t.unwrap_or(0);
            self.write_envelopes(t)?;
        }
        self.write_held_envelopes()?;
        let mut m = self.mcap.take().expect("writer present until finish");
        m.finish().map_err(|e| self.mcap_err(e))?;
        let buf = m.into_inner();
        let mut file = buf
            .into_inner()
            .map_err(|e| io_err(&self.partial, "cannot write", e.into_error()))?;
        summary_order::sort_schemas_and_channels(&mut file)
            .map_err(|e| io_err(&self.partial, "cannot order the summary records", e))?;
        file.sync_all()
            .map_err(|e| io_err(&self.partial, "cannot sync", e))?;
        drop(file);
        if !self.overwrite && self.path.exists() {
            // Appeared while we were recording: keep both, say where the new one is.
            return Err(RecordError::Io {
                path: self.path.clone(),
                message: format!(
                    "appeared during the run and overwrite is off; the finished recording is left at {}",
                    self.partial.display()
                ),
            });
        }
        std::fs::rename(&self.partial, &self.path)
            .map_err(|e| io_err(&self.path, "cannot rename the .partial file to", e))?;
        Ok(self.path.clone())
    }

    /// The final path (`<path>`, which exists only after [`finish`](Self::finish)).
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The file being written (`<path>.partial`).
    pub fn partial_path(&self) -> &Path {
        &self.partial
    }

    fn check_time(&self, t_ns: u64, last_same: Option<u64>, what: &str) -> Result<()> {
        if let Some(last) = self.last_t.filter(|&l| t_ns < l) {
            return Err(RecordError::Usage(format!(
                "{what}: time {t_ns} ns is before the previous message at {last} ns (log time must not decrease)"
            )));
        }
        if let Some(last) = last_same.filter(|&l| t_ns <= l) {
            return Err(RecordError::Usage(format!(
                "{what}: time {t_ns} ns is not after the previous {what} at {last} ns"
            )));
        }
        Ok(())
    }

    fn maybe_scene(&mut self, t_ns: u64) -> Result<()> {
        let Some(id) = self.scene_id else {
            return Ok(());
        };
        if self.next_scene_t.is_some_and(|n| t_ns < n) {
            return Ok(());
        }
        let data = foxglove::scene_update(self.log_time(t_ns)?, &self.shapes, &self.scene_metadata);
        self.write_msg(id, t_ns, &data)?;
        for i in 0..self.extra_scenes.len() {
            let (id, e) = &self.extra_scenes[i];
            let data = foxglove::scene_update(self.log_time(t_ns)?, &e.shapes, &e.metadata);
            self.write_msg(*id, t_ns, &data)?;
        }
        self.next_scene_t = Some(t_ns.saturating_add(SCENE_REPUBLISH_NS));
        Ok(())
    }

    fn log_time(&self, t_ns: u64) -> Result<u64> {
        t_ns.checked_add(self.offset).ok_or_else(|| {
            RecordError::Usage(format!(
                "time {t_ns} ns plus the log time offset {} ns overflows",
                self.offset
            ))
        })
    }

    fn write_msg(&mut self, channel_id: u16, t_ns: u64, data: &[u8]) -> Result<()> {
        let log_time = self.log_time(t_ns)?;
        // Sequence 0 ("not assigned" in the MCAP spec): a counter would be 4 bytes of
        // nothing-to-compress in every message header (1.2 % of a file), read by no one.
        let header = mcap::records::MessageHeader {
            channel_id,
            sequence: 0,
            log_time,
            publish_time: log_time,
        };
        let m = self.mcap.as_mut().expect("writer present until finish");
        let r = m.write_to_known_channel(&header, data);
        r.map_err(|e| self.mcap_err(e))
    }

    fn mcap_err(&self, e: mcap::McapError) -> RecordError {
        if output::is_no_space(&e) {
            let dir = self.partial.parent().unwrap_or(Path::new("."));
            return output::no_space(dir, None);
        }
        // The OS cause is the source of mcap's error: say it.
        let cause = std::error::Error::source(&e)
            .map(|s| format!(": {s}"))
            .unwrap_or_default();
        RecordError::Io {
            path: self.partial.clone(),
            message: format!("MCAP write failed: {e}{cause}"),
        }
    }
}

impl Drop for RecordingWriter {
    fn drop(&mut self) {
        // Not finished: flush what we have but write no summary/footer (mcap's own Drop would
        // finish the file), so the `.partial` stays recognisably unfinished. Never renamed.
        if let Some(m) = self.mcap.take() {
            let _ = m.into_inner().into_inner();
        }
    }
}

/// Checks `path` and opens `<path>.partial` for writing (a stale one from an interrupted run
/// is replaced), creating the parent directory.
fn open_partial(path: &Path, overwrite: bool) -> Result<(PathBuf, std::fs::File)> {
    if path.exists() && !overwrite {
        return Err(RecordError::Exists {
            path: path.to_owned(),
        });
    }
    if path.is_dir() {
        return Err(RecordError::Io {
            path: path.to_owned(),
            message: "is a directory".into(),
        });
    }
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).map_err(|e| io_err(dir, "cannot create directory", e))?;
    }
    let partial = partial_path(path);
    // Readable too: `finish` puts the summary's schema and channel records in id order in place.
    let file = std::fs::OpenOptions::new()
        .read(true)
        .write(true)
        .create(true)
        .truncate(true)
        .open(&partial)
        .map_err(|e| io_err(&partial, "cannot create", e))?;
    Ok((partial, file))
}

/// The setup's metadata records (plus [`TIME_METADATA`] for a wall-clock offset) and attachments.
fn write_metadata_and_attachments(
    m: &mut McapWriter,
    setup: &RecordingSetup,
) -> mcap::McapResult<()> {
    let mut metadata = setup.metadata.clone();
    if setup.log_time_offset_ns != 0 {
        metadata.insert(
            TIME_METADATA.to_string(),
            BTreeMap::from([
                (
                    "log_time_offset_ns".to_string(),
                    setup.log_time_offset_ns.to_string(),
                ),
                (
                    "start_time".to_string(),
                    format_rfc3339(setup.log_time_offset_ns),
                ),
                (
                    "note".to_string(),
                    "simulation time = log time - log_time_offset_ns".to_string(),
                ),
            ]),
        );
    }
    for (name, map) in &metadata {
        m.write_metadata(&mcap::records::Metadata {
            name: name.clone(),
            metadata: map.clone(),
        })?;
    }
    for a in &setup.attachments {
        m.attach(&mcap::Attachment {
            log_time: setup.log_time_offset_ns,
            create_time: setup.log_time_offset_ns,
            name: a.name.clone(),
            media_type: a.media_type.clone(),
            data: std::borrow::Cow::Borrowed(&a.data),
        })?;
    }
    Ok(())
}

/// Which transforms `/tf` (`slow` false) or `/tf_slow` holds (how they are encoded is
/// [`proto::encode_frame_transforms`]): every frame's pose in its parent, on [`TF_RESOLUTION`] ([`FrameDef::parent`]: the model's kinematic tree, and
/// the drawn frame sets), stamped with the message's log time.
fn tf_transforms(
    frames: &[FrameDef],
    poses: &[FramePose],
    log_time: u64,
    slow: bool,
) -> Vec<FrameTransform> {
    frames
        .iter()
        .zip(poses)
        .filter(|(f, _)| f.slow == slow)
        .map(|(f, p)| FrameTransform {
            parent_frame_id: f.parent.clone(),
            child_frame_id: f.id.clone(),
            translation: p.translation.map(tf_round),
            rotation: p.rotation.map(tf_round),
            timestamp_ns: log_time,
        })
        .collect()
}

fn validate_setup(setup: &RecordingSetup) -> Result<()> {
    let mut seen = std::collections::BTreeSet::new();
    for s in &setup.scalars {
        if !s.topic.starts_with('/') || s.topic.len() < 2 {
            return Err(RecordError::Usage(format!(
                "scalar topic `{}` must start with `/`",
                s.topic
            )));
        }
        let reserved = [TF_TOPIC, TF_SLOW_TOPIC, SCENE_TOPIC, BLOCK_TOPIC, LOG_TOPIC];
        if reserved.contains(&s.topic.as_str())
            || reserved.contains(&group_of(&s.topic).0.as_str())
            || !seen.insert(s.topic.as_str())
        {
            return Err(RecordError::Usage(format!(
                "scalar topic `{}` is used twice or reserved",
                s.topic
            )));
        }
    }
    let mut frames = std::collections::BTreeSet::new();
    for f in &setup.frames {
        if f.id.is_empty() || f.id == "world" || !frames.insert(f.id.as_str()) {
            return Err(RecordError::Usage(format!(
                "frame id `{}` is empty, `world` or used twice",
                f.id
            )));
        }
        if f.parent != "world" && (f.parent == f.id || !frames.contains(f.parent.as_str())) {
            return Err(RecordError::Usage(format!(
                "frame `{}`: parent `{}` is neither `world` nor a frame listed before it",
                f.id, f.parent
            )));
        }
    }
    // The scalars are recorded on their group topics and the groups' envelope topics.
    let group_topics: Vec<String> = setup
        .scalars
        .iter()
        .flat_map(|s| {
            let g = group_of(&s.topic).0;
            [format!("{g}{}", groups::ENVELOPE_SUFFIX), g]
        })
        .collect();
    let mut topics: Vec<&str> = setup.scalars.iter().map(|s| s.topic.as_str()).collect();
    topics.extend(group_topics.iter().map(String::as_str));
    topics.extend([TF_TOPIC, TF_SLOW_TOPIC, SCENE_TOPIC, BLOCK_TOPIC, LOG_TOPIC]);
    let extra = setup.extra_scenes.iter().map(|e| e.topic.as_str());
    for t in extra.chain(setup.arrows.iter().map(|a| a.topic.as_str())) {
        if !t.starts_with('/') || topics.contains(&t) {
            return Err(RecordError::Usage(format!(
                "scene topic `{t}` does not start with `/`, or is used twice or reserved"
            )));
        }
        topics.push(t);
    }
    if (!setup.extra_scenes.is_empty() || !setup.arrows.is_empty()) && setup.shapes.is_empty() {
        return Err(RecordError::Usage(
            "extra scenes and arrows need the main scene (`shapes`)".into(),
        ));
    }
    for a in &setup.arrows {
        let known = a.frame == "world" || frames.contains(a.frame.as_str());
        if !known || a.channel >= setup.scalars.len() || !a.metres_per_unit.is_finite() {
            return Err(RecordError::Usage(format!(
                "arrow `{}`: frame `{}`, channel {} of {} or scale {} not usable",
                a.topic,
                a.frame,
                a.channel,
                setup.scalars.len(),
                a.metres_per_unit
            )));
        }
    }
    if setup.metadata.contains_key(TIME_METADATA) {
        return Err(RecordError::Usage(format!(
            "metadata record `{TIME_METADATA}` is reserved (set `log_time_offset_ns`)"
        )));
    }
    let extra = setup.extra_scenes.iter().flat_map(|e| &e.shapes);
    for s in setup.shapes.iter().chain(extra) {
        // `world`, the root of every frame, holds shapes fixed in space (a road).
        if s.frame != "world" && !frames.contains(s.frame.as_str()) {
            return Err(RecordError::Usage(format!(
                "shape on unknown frame `{}`",
                s.frame
            )));
        }
    }
    Ok(())
}

pub(crate) fn io_err(path: &Path, what: &str, e: std::io::Error) -> RecordError {
    if output::is_no_space(&e) {
        return output::no_space(path.parent().unwrap_or(path), None);
    }
    RecordError::Io {
        path: path.to_owned(),
        message: format!("{what}: {e}"),
    }
}

/// One scalar channel read back.
#[derive(Debug, Clone)]
pub struct Channel {
    pub topic: String,
    pub unit: String,
    /// Seconds from the first message of the recording (log times minus the first log time,
    /// subtracted in integer ns before the conversion to f64: the same values whether the
    /// log times start at 0 or at a wall-clock time ~1.7e18 ns).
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

    /// Log time minus simulation time [ns] (the run's wall-clock start; metadata record
    /// [`TIME_METADATA`]); 0 for recordings without it (log time = simulation time).
    pub fn log_time_offset_ns(&self) -> u64 {
        log_time_offset_ns(&self.metadata)
    }
}

/// [`Recording::log_time_offset_ns`] from a recording's metadata records.
pub fn log_time_offset_ns(metadata: &BTreeMap<String, BTreeMap<String, String>>) -> u64 {
    metadata
        .get(TIME_METADATA)
        .and_then(|m| m.get("log_time_offset_ns"))
        .and_then(|v| v.parse().ok())
        .unwrap_or(0)
}

/// Read scalar channels (all, or only `topics`, in that order) and metadata.
///
/// Scalar channels are those with the `carvib.Scalar` schema; `times` are seconds from the
/// first message of the recording (any topic). Fails with [`RecordError::Format`] naming the
/// file for a non-MCAP, truncated or unfinished (`.partial`) file.
pub fn read_recording(path: &Path, topics: Option<&[&str]>) -> Result<Recording> {
    reader::read(path, topics)
}

/// Streams scalar channels (all, or only `topics`, in that order) sample by sample in time
/// order, one chunk in memory at a time; [`ScalarStream::rows`] aligns them by index.
/// Same channels, times, values and errors as [`read_recording`], in constant memory.
pub fn stream_recording(path: &Path, topics: Option<&[&str]>) -> Result<ScalarStream> {
    ScalarStream::open(path, topics)
}

/// One `/tf` message read back: log time [ns] and the pose of every frame in it.
#[derive(Debug, Clone)]
pub struct FramesAt {
    pub log_time_ns: u64,
    pub poses: Vec<(String, FramePose)>,
}

/// The `/tf` messages of a recording, in file order, each with the `/tf_slow` poses of its
/// time appended when there are any (every [`SLOW_FRAME_EVERY`]th; for checks and tools: the
/// file is read into memory whole; recordings have a few hundred poses per second). The
/// poses are as written: on the [`TF_RESOLUTION`] grid.
pub fn read_frames(path: &Path) -> Result<Vec<FramesAt>> {
    let data = std::fs::read(path).map_err(|e| io_err(path, "cannot read", e))?;
    let bad = |m: String| RecordError::Format {
        path: path.to_owned(),
        message: m,
    };
    let mut out: Vec<FramesAt> = Vec::new();
    for m in mcap::MessageStream::new(&data).map_err(|e| bad(e.to_string()))? {
        let m = m.map_err(|e| bad(e.to_string()))?;
        let slow = m.channel.topic == TF_SLOW_TOPIC;
        if m.channel.topic != TF_TOPIC && !slow {
            continue;
        }
        let poses = if m.channel.message_encoding == "protobuf" {
            proto::decode_frame_transforms(&m.data)
                .ok_or_else(|| bad("/tf: undecodable foxglove.FrameTransforms".into()))?
                .into_iter()
                .map(|t| {
                    (
                        t.child_frame_id,
                        FramePose {
                            translation: t.translation,
                            rotation: t.rotation,
                        },
                    )
                })
                .collect()
        } else {
            // JSON: recordings before the protobuf `/tf`.
            json_frames(&m.data).map_err(|e| bad(format!("/tf: {e}")))?
        };
        match out.last_mut() {
            // Written right after the `/tf` message of the same time: one set of poses.
            Some(f) if slow && f.log_time_ns == m.log_time => f.poses.extend(poses),
            _ => out.push(FramesAt {
                log_time_ns: m.log_time,
                poses,
            }),
        }
    }
    Ok(out)
}

fn json_frames(data: &[u8]) -> serde_json::Result<Vec<(String, FramePose)>> {
    let v: serde_json::Value = serde_json::from_slice(data)?;
    let f = |t: &serde_json::Value, k: &str| t[k].as_f64().unwrap_or(f64::NAN);
    Ok(v["transforms"]
        .as_array()
        .map(|a| a.as_slice())
        .unwrap_or_default()
        .iter()
        .map(|t| {
            let (p, q) = (&t["translation"], &t["rotation"]);
            (
                t["child_frame_id"].as_str().unwrap_or_default().to_string(),
                FramePose {
                    translation: [f(p, "x"), f(p, "y"), f(p, "z")],
                    rotation: [f(q, "x"), f(q, "y"), f(q, "z"), f(q, "w")],
                },
            )
        })
        .collect())
}
