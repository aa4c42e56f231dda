//! Foxglove well-known schemas `foxglove.FrameTransforms` and `foxglove.SceneUpdate`,
//! JSON-encoded (`jsonschema` schema encoding, `json` message encoding).
//!
//! Foxglove recognises these types by schema *name*; the schema *data* is a JSON Schema that
//! describes the subset of fields carvib writes (written here, not copied from Foxglove).

use serde_json::{json, Value};

use crate::{ChannelArrow, Shape, ShapeKind};

pub const SCENE_UPDATE: &str = "foxglove.SceneUpdate";

fn time_schema() -> Value {
    json!({"type": "object", "title": "time",
           "properties": {"sec": {"type": "integer", "minimum": 0},
                          "nsec": {"type": "integer", "minimum": 0, "maximum": 999_999_999u32}}})
}
fn vec3_schema(title: &str) -> Value {
    json!({"type": "object", "title": title,
           "properties": {"x": {"type": "number"}, "y": {"type": "number"}, "z": {"type": "number"}}})
}
fn quat_schema() -> Value {
    json!({"type": "object", "title": "foxglove.Quaternion",
           "properties": {"x": {"type": "number"}, "y": {"type": "number"},
                          "z": {"type": "number"}, "w": {"type": "number"}}})
}
fn pose_schema() -> Value {
    json!({"type": "object", "title": "foxglove.Pose",
           "properties": {"position": vec3_schema("foxglove.Vector3"), "orientation": quat_schema()}})
}
fn color_schema() -> Value {
    json!({"type": "object", "title": "foxglove.Color",
           "properties": {"r": {"type": "number"}, "g": {"type": "number"},
                          "b": {"type": "number"}, "a": {"type": "number"}}})
}

/// JSON Schema of `foxglove.SceneUpdate` (fields written by carvib).
pub fn scene_update_schema() -> Vec<u8> {
    let cube = json!({"title": "foxglove.CubePrimitive", "type": "object",
        "properties": {"pose": pose_schema(), "size": vec3_schema("foxglove.Vector3"), "color": color_schema()}});
    let cylinder = json!({"title": "foxglove.CylinderPrimitive", "type": "object",
        "properties": {"pose": pose_schema(), "size": vec3_schema("foxglove.Vector3"),
                       "bottom_scale": {"type": "number"}, "top_scale": {"type": "number"},
                       "color": color_schema()}});
    let text = json!({"title": "foxglove.TextPrimitive", "type": "object",
        "properties": {"pose": pose_schema(), "billboard": {"type": "boolean"},
                       "font_size": {"type": "number"}, "scale_invariant": {"type": "boolean"},
                       "color": color_schema(), "text": {"type": "string"}}});
    let point = vec3_schema("foxglove.Point3");
    let triangles = json!({"title": "foxglove.TriangleListPrimitive", "type": "object",
        "properties": {"pose": pose_schema(), "points": {"type": "array", "items": point},
                       "color": color_schema(), "colors": {"type": "array", "items": color_schema()},
                       "indices": {"type": "array", "items": {"type": "integer", "minimum": 0}}}});
    let arrow = json!({"title": "foxglove.ArrowPrimitive", "type": "object",
        "properties": {"pose": pose_schema(), "shaft_length": {"type": "number"},
                       "shaft_diameter": {"type": "number"}, "head_length": {"type": "number"},
                       "head_diameter": {"type": "number"}, "color": color_schema()}});
    // Arrays carvib leaves empty: items typed loosely (Foxglove's schema parser needs `items`).
    let empty = json!({"type": "array", "items": {"type": "object", "properties": {}}});
    let s = json!({
        "title": SCENE_UPDATE,
        "description": "The vehicle's shapes, each locked to the frame it moves with",
        "type": "object",
        "properties": {
            "deletions": empty.clone(),
            "entities": {"type": "array", "items": {
                "title": "foxglove.SceneEntity", "type": "object",
                "properties": {
                    "timestamp": time_schema(),
                    "frame_id": {"type": "string"},
                    "id": {"type": "string"},
                    "lifetime": {"type": "object", "title": "duration",
                                 "properties": {"sec": {"type": "integer"}, "nsec": {"type": "integer"}}},
                    "frame_locked": {"type": "boolean"},
                    "metadata": {"type": "array", "items": {"title": "foxglove.KeyValuePair", "type": "object",
                        "properties": {"key": {"type": "string"}, "value": {"type": "string"}}}},
                    "arrows": {"type": "array", "items": arrow}, "spheres": empty.clone(), "lines": empty.clone(),
                    "triangles": {"type": "array", "items": triangles}, "texts": {"type": "array", "items": text}, "models": empty.clone(),
                    "cubes": {"type": "array", "items": cube},
                    "cylinders": {"type": "array", "items": cylinder}}}}}
    });
    serde_json::to_vec(&s).expect("static schema")
}

fn time(t_ns: u64) -> Value {
    json!({"sec": t_ns / 1_000_000_000, "nsec": t_ns % 1_000_000_000})
}

/// Rotation taking a Foxglove cylinder's axis (its local z) onto the frame's y axis:
/// -90 degrees about x.
const Z_TO_Y: [f64; 4] = [
    -std::f64::consts::FRAC_1_SQRT_2,
    0.0,
    0.0,
    std::f64::consts::FRAC_1_SQRT_2,
];

/// One entity per frame that has shapes (entity id = frame id), frame-locked, infinite
/// lifetime, each carrying `metadata` as key/value pairs.
pub fn scene_update(t_ns: u64, shapes: &[Shape], metadata: &[(String, String)]) -> Vec<u8> {
    let mut frames: Vec<&str> = Vec::new();
    for s in shapes {
        if !frames.contains(&s.frame.as_str()) {
            frames.push(&s.frame);
        }
    }
    let ts = time(t_ns);
    let entities: Vec<Value> = frames
        .iter()
        .map(|frame| {
            let (mut cubes, mut cylinders, mut texts) = (Vec::new(), Vec::new(), Vec::new());
            let mut triangles = Vec::new();
            for s in shapes.iter().filter(|s| s.frame == *frame) {
                let [r, g, b, a] = s.color;
                let color = json!({"r": r, "g": g, "b": b, "a": a});
                let position = json!({"x": s.offset[0], "y": s.offset[1], "z": s.offset[2]});
                match &s.kind {
                    ShapeKind::Cuboid { size } => cubes.push(json!({
                        "pose": {"position": position, "orientation": {"x": s.rotation[0], "y": s.rotation[1], "z": s.rotation[2], "w": s.rotation[3]}},
                        "size": {"x": size[0], "y": size[1], "z": size[2]},
                        "color": color})),
                    ShapeKind::Text { text, font_size } => texts.push(json!({
                        "pose": {"position": position, "orientation": {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0}},
                        "billboard": true, "font_size": font_size, "scale_invariant": true,
                        "color": color, "text": text})),
                    ShapeKind::Mesh { points, indices } => triangles.push(json!({
                        "pose": {"position": position, "orientation": {"x": s.rotation[0], "y": s.rotation[1], "z": s.rotation[2], "w": s.rotation[3]}},
                        "points": points.iter().map(|p| json!({"x": p[0], "y": p[1], "z": p[2]})).collect::<Vec<_>>(),
                        "color": color, "colors": [], "indices": indices})),
                    ShapeKind::Cylinder { diameter, width } => {
                        let q = quat_mul(s.rotation, Z_TO_Y);
                        cylinders.push(json!({
                        "pose": {"position": position,
                                 "orientation": {"x": q[0], "y": q[1], "z": q[2], "w": q[3]}},
                        "size": {"x": diameter, "y": diameter, "z": width},
                        "bottom_scale": 1.0, "top_scale": 1.0,
                        "color": color}))
                    }
                }
            }
            let metadata: Vec<Value> = metadata
                .iter()
                .map(|(k, v)| json!({"key": k, "value": v}))
                .collect();
            json!({"timestamp": ts, "frame_id": frame, "id": frame,
                   "lifetime": {"sec": 0, "nsec": 0}, "frame_locked": true, "metadata": metadata,
                   "arrows": [], "cubes": cubes, "spheres": [], "cylinders": cylinders,
                   "lines": [], "triangles": triangles, "texts": texts, "models": []})
        })
        .collect();
    serde_json::to_vec(&json!({"deletions": [], "entities": entities})).expect("json")
}

/// The scene of one [`ChannelArrow`] for the channel value `v`: one entity (id = the
/// topic) with one arrow (none at 0), replacing the one before.
pub fn channel_arrow(t_ns: u64, a: &ChannelArrow, v: f64) -> Vec<u8> {
    let len = a.metres_per_unit * v.abs();
    let d = if v < 0.0 {
        a.direction.map(|c| -c)
    } else {
        a.direction
    };
    // Foxglove's arrow points along the pose's +x: rotate x onto d (half-way vector).
    let h = [1.0 + d[0], d[1], d[2]];
    let n = (h[0] * h[0] + h[1] * h[1] + h[2] * h[2]).sqrt();
    let q = if n < 1e-12 {
        [0.0, 0.0, 1.0, 0.0] // d = −x: half a turn about z
    } else {
        // q = (x × h, x · h) / |h|
        [0.0, -h[2] / n, h[1] / n, h[0] / n]
    };
    let head = (0.3 * len).min(0.15);
    // On the side of the point opposite `direction` (where a shaker pushes from): the
    // head at the point for a positive value, the tail there for a negative one.
    let back = if v > 0.0 { len } else { 0.0 };
    let tail: [f64; 3] = std::array::from_fn(|i| a.offset[i] - back * a.direction[i]);
    let arrows: Vec<Value> = if len > 0.0 {
        vec![json!({
            "pose": {"position": {"x": tail[0], "y": tail[1], "z": tail[2]},
                     "orientation": {"x": q[0], "y": q[1], "z": q[2], "w": q[3]}},
            "shaft_length": len - head, "shaft_diameter": 0.05,
            "head_length": head, "head_diameter": 0.12,
            "color": {"r": a.color[0], "g": a.color[1], "b": a.color[2], "a": a.color[3]}})]
    } else {
        Vec::new()
    };
    serde_json::to_vec(&json!({"deletions": [], "entities": [{
        "timestamp": time(t_ns), "frame_id": a.frame, "id": a.topic,
        "lifetime": {"sec": 0, "nsec": 0}, "frame_locked": true, "metadata": [],
        "arrows": arrows, "cubes": [], "spheres": [], "cylinders": [], "lines": [],
        "triangles": [], "texts": [], "models": []}]}))
    .expect("json")
}

/// Hamilton product a·b of quaternions [x, y, z, w].
fn quat_mul(a: [f64; 4], b: [f64; 4]) -> [f64; 4] {
    let [ax, ay, az, aw] = a;
    let [bx, by, bz, bw] = b;
    [
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
        aw * bw - ax * bx - ay * by - az * bz,
    ]
}

pub const LOG: &str = "foxglove.Log";
/// carvib's own schema of the block markers (JSON; no Foxglove type has these fields).
pub const RUN_BLOCK: &str = "carvib.RunBlock";

/// JSON Schema of `foxglove.Log` (fields written by carvib; level 2 = INFO, 3 = WARNING).
pub fn log_schema() -> Vec<u8> {
    let s = json!({
        "title": LOG, "type": "object",
        "description": "What the run did at this instant (block boundaries)",
        "properties": {"timestamp": time_schema(), "level": {"type": "integer"},
                       "message": {"type": "string"}, "name": {"type": "string"},
                       "file": {"type": "string"}, "line": {"type": "integer"}}
    });
    serde_json::to_vec(&s).expect("static schema")
}

/// JSON Schema of `carvib.RunBlock`.
pub fn run_block_schema() -> Vec<u8> {
    let s = json!({
        "title": RUN_BLOCK, "type": "object",
        "description": "The simulation block these samples belong to; written at the first and the last sample of every block",
        "properties": {
            "timestamp": time_schema(),
            "block": {"type": "integer", "description": "block index, 0-based"},
            "blocks": {"type": "integer", "description": "number of blocks of the run"},
            "edge": {"type": "string", "description": "`start` or `end` of the block"},
            "start": {"type": "string", "description": "`from rest` (independent of the block before: poses and channels jump here) or `warmed up` (computed apart but warmed up over the same excitation: it continues the block before, the response differing by what is left of its start)"},
            "start_s": {"type": "number", "description": "first recorded sample, simulation time [s]"},
            "end_s": {"type": "number", "description": "last recorded sample, simulation time [s]"},
            "note": {"type": "string"}}
    });
    serde_json::to_vec(&s).expect("static schema")
}

pub fn log(t_ns: u64, level: u8, message: &str) -> Vec<u8> {
    serde_json::to_vec(
        &json!({"timestamp": time(t_ns), "level": level, "message": message,
                               "name": "carvib run", "file": "", "line": 0}),
    )
    .expect("json")
}

pub fn run_block(t_ns: u64, m: &crate::BlockMarker, edge: &str) -> Vec<u8> {
    serde_json::to_vec(
        &json!({"timestamp": time(t_ns), "block": m.block, "blocks": m.blocks,
        "edge": edge, "start": if m.warmed_up { "warmed up" } else { "from rest" },
        "start_s": m.start_s, "end_s": m.end_s, "note": m.note}),
    )
    .expect("json")
}
