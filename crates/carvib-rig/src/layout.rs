//! The Foxglove layout `carvib run` writes next to the recording: a 3D panel following
//! [`VIEW_FRAME`] with a grid fixed in `world`, a "3D view" table of the scene's notes, the
//! plots of the recorded channels and the run's log.
use crate::scene::{FORCE_ARROW_TOPIC, STRONG_SCENE_TOPIC};
use crate::view::{ViewKind, VIEW_FRAME};
use crate::Result;
use carvib_model::{Model, Scenario};
use serde_json::{json, Value};

/// File name of the Foxglove layout written next to the recording.
pub const LAYOUT_FILE: &str = "foxglove-layout.json";

/// The 3D panel's grid, fixed in `world` (1 m cells where it fits): under the car on a
/// rig, along the whole road on a drive.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Grid {
    /// Centre [m] in `world`.
    pub centre: [f64; 3],
    /// Edge length [m] and number of cells along an edge.
    pub size: f64,
    pub divisions: u32,
}

impl Grid {
    /// The grid of a recording of `sc`: 10 m × 10 m under the car, or the road's length
    /// (1 m cells up to 400 cells, else coarser), just below the ground (the road on top).
    pub fn of(sc: &Scenario) -> Grid {
        let v = crate::view::view_pose(&sc.model).translation;
        let z = v[2] - 0.01;
        match &sc.rig {
            carvib_model::Rig::Drive(d) => {
                let len = d.speed_mps * d.duration_s + 10.0;
                let size = (len + 10.0).ceil();
                let cell = [1.0, 2.0, 5.0, 10.0, 20.0, 50.0]
                    .into_iter()
                    .find(|c| size / c <= 400.0)
                    .unwrap_or(100.0);
                let size = (size / cell).ceil() * cell;
                Grid {
                    centre: [v[0] - 0.5 * size + 10.0, v[1], z],
                    size,
                    divisions: (size / cell) as u32,
                }
            }
            _ => Grid {
                centre: [v[0], v[1], z],
                size: 10.0,
                divisions: 10,
            },
        }
    }
}

fn unit_text(unit: &str) -> String {
    match unit {
        "m/s^2" => "m/s²".into(),
        "" | "1" => "1".into(),
        u => u.into(),
    }
}

/// A Foxglove layout for a recording of `kind` with the scalar channels `topics`
/// (topic, unit), in recording order: a 3D panel following [`VIEW_FRAME`] on
/// `/vehicle/scene` (frame axes hidden, `grid` in `world`; the stronger view's scene
/// listed, off), a small "3D view" table of the scene's notes, and plots of the recorded
/// channels only, units in titles and series labels, legends beside the plots, then the
/// run's log. `frames` are the recording's frame ids.
pub fn foxglove_layout(
    kind: ViewKind,
    topics: &[(String, String)],
    frames: &[String],
    grid: Grid,
) -> Value {
    let plots = plots(kind, topics);
    let mut config = serde_json::Map::new();
    config.insert("3D!carvib".into(), three_d_panel(kind, frames, grid));
    // Also the reason the scene reaches the 3D panel on every open: this panel subscribes
    // to the scene topic from the start, so the player's first read includes it even when
    // the 3D panel subscribes while that read is under way (docs/recording.md).
    config.insert(
        "Table!view".into(),
        json!({"topicPath": format!("{}.entities[0].metadata", carvib_record::SCENE_TOPIC),
               "foxglovePanelTitle": "3D view"}),
    );
    for (id, title, paths) in &plots {
        config.insert(
            id.clone(),
            json!({"paths": paths, "showLegend": true, "legendDisplay": "left",
                   "showPlotValuesInLegend": false, "isSynced": true, "xAxisVal": "timestamp",
                   "showXAxisLabels": true, "showYAxisLabels": true, "sidebarDimension": 210,
                   "foxglovePanelTitle": title}),
        );
    }
    // The run's log: one line per block, saying where the recording jumps (blocks that
    // start from rest) and where it continues.
    config.insert(
        "RosOut!runlog".into(),
        json!({"searchTerms": [], "minLogLevel": 1, "topicToRender": carvib_record::LOG_TOPIC,
               "foxglovePanelTitle": "Run log (blocks)"}),
    );
    let mut ids: Vec<&str> = plots.iter().map(|p| p.0.as_str()).collect();
    ids.push("RosOut!runlog");
    json!({"configById": config, "layout": arrange(&ids), "globalVariables": {},
           "userNodes": {}, "playbackConfig": {"speed": 1}})
}

/// The 3D panel: camera on the view frame, no frame axes, the grid in `world`, the
/// scene topics (the main one and the rig's arrow on, the stronger view off).
fn three_d_panel(kind: ViewKind, frames: &[String], grid: Grid) -> Value {
    let mut transforms = serde_json::Map::new();
    for f in frames.iter().map(|s| s.as_str()).chain(["world"]) {
        transforms.insert(format!("frame:{f}"), json!({"visible": false}));
    }
    let mut topics = serde_json::Map::new();
    topics.insert(carvib_record::SCENE_TOPIC.into(), json!({"visible": true}));
    topics.insert(STRONG_SCENE_TOPIC.into(), json!({"visible": false}));
    // The frames at the low rate (the stronger view's, a still `view`) have a topic of their own.
    topics.insert(
        carvib_record::TF_SLOW_TOPIC.into(),
        json!({"visible": true}),
    );
    if kind == ViewKind::Shaker {
        topics.insert(FORCE_ARROW_TOPIC.into(), json!({"visible": true}));
        topics.insert(
            format!("{FORCE_ARROW_TOPIC}_strong"),
            json!({"visible": false}),
        );
    }
    let cell = grid.size / grid.divisions as f64;
    json!({
        "followTf": VIEW_FRAME,
        "followMode": "follow-pose",
        "cameraState": {"distance": 8.5, "thetaOffset": 50, "phi": 62,
                        "target": [0, 0, 0], "targetOffset": [0, 0, 0.6],
                        "targetOrientation": [0, 0, 0, 1], "perspective": true,
                        "fovy": 45, "near": 0.2, "far": 500},
        "scene": {"transforms": {"showLabel": false, "axisScale": 0.3}},
        "transforms": transforms,
        "topics": topics,
        "layers": {"grid": {"visible": true, "frameId": "world", "size": grid.size,
                            "divisions": grid.divisions, "lineWidth": 1, "color": "#248eff",
                            "position": grid.centre, "rotation": [0, 0, 0], "order": 1,
                            "layerId": "foxglove.Grid",
                            "label": format!("Grid ({cell} m, fixed in world)"),
                            "instanceId": "grid"}},
        "foxglovePanelTitle": "3D (motion magnified; see the 3D view panel)"
    })
}

/// Left column: 3D over the small notes table (that panel's early subscription is what
/// brings the scene on every open); right column: `ids` stacked, equal heights.
fn arrange(ids: &[&str]) -> Value {
    fn stack(ids: &[&str]) -> Value {
        match ids {
            [] => Value::Null,
            [one] => json!(one),
            [first, rest @ ..] => json!({"direction": "column", "first": first,
                "second": stack(rest),
                "splitPercentage": 100.0 / ids.len() as f64}),
        }
    }
    let left = json!({"direction": "column", "first": "3D!carvib", "second": "Table!view",
                      "splitPercentage": 85});
    if ids.is_empty() {
        left
    } else {
        json!({"direction": "row", "first": left, "second": stack(ids), "splitPercentage": 50})
    }
}

type Series<'a> = Vec<&'a (String, String)>;
/// A plot panel: id suffix, title, series, label of a series from its topic.
type Panel<'a> = (&'a str, &'a str, Series<'a>, &'a dyn Fn(&str) -> String);

/// The plot panels (id, title, series) of a recording of `kind` with channels `topics`.
fn plots(kind: ViewKind, topics: &[(String, String)]) -> Vec<(String, String, Vec<Value>)> {
    let short = |t: &str| t.rsplit('/').next().unwrap_or(t).to_string();
    let series = |sel: &[&(String, String)], label: &dyn Fn(&str) -> String| -> Vec<Value> {
        sel.iter()
            .map(|(t, u)| {
                json!({"value": carvib_record::plot_path(t), "enabled": true,
                       "timestampMethod": "receiveTime",
                       "label": format!("{} [{}]", label(t), unit_text(u))})
            })
            .collect()
    };
    let pick =
        |f: &dyn Fn(&str) -> bool| -> Series { topics.iter().filter(|(t, _)| f(t)).collect() };
    let accel = pick(&|t| t.starts_with("/accel/"));
    let (body, other): (Series, Series) = accel
        .iter()
        .partition(|(t, _)| short(t).starts_with("body_") || short(t).starts_with("floor_"));
    let excitation = pick(&|t| match kind {
        ViewKind::Shaker => t.starts_with("/excitation/"),
        // Post heights: the input a viewer reads (the accelerations are its second derivative).
        ViewKind::SteppedSine | ViewKind::Road => {
            t.starts_with("/excitation/") && t.ends_with("_displacement")
        }
        ViewKind::Drive => t.starts_with("/tyre/") && t.ends_with("/road_height"),
    });
    let loads = pick(&|t| kind == ViewKind::Drive && t.starts_with("/tyre/") && t.ends_with("/fz"));
    let stuck = pick(&|t| t.starts_with("/friction/") && t.ends_with("/stuck"));
    let tyre = |t: &str| {
        let t = t.trim_start_matches("/tyre/");
        t.split('/').next().unwrap_or(t).to_string()
    };
    let strut = |t: &str| {
        t.trim_start_matches("/friction/")
            .trim_end_matches("/stuck")
            .to_string()
    };
    let post = |t: &str| {
        short(t)
            .trim_start_matches("post_")
            .trim_end_matches("_displacement")
            .to_string()
    };
    let (body_title, other_title) = match kind {
        ViewKind::Road | ViewKind::Drive => (
            "Body floor and corners [m/s²]",
            "Other accelerometers [m/s²]",
        ),
        _ => ("Body corners [m/s²]", "Engine, windscreen, hubs [m/s²]"),
    };
    let exc_title = match kind {
        ViewKind::Shaker => "Shaker force [N]",
        ViewKind::SteppedSine => "Post displacement, stepped sine [m]",
        ViewKind::Road => "Post displacement, road [m]",
        ViewKind::Drive => "Effective road height under the tyres [m]",
    };
    let exc_label: Box<dyn Fn(&str) -> String> = match kind {
        ViewKind::Shaker => Box::new(short),
        ViewKind::Drive => Box::new(tyre),
        _ => Box::new(post),
    };
    let frequency = pick(&|t| t == "/excitation/frequency");
    let no_stuck = if kind == ViewKind::Shaker {
        Vec::new()
    } else {
        stuck
    };
    // Long runs: the raw channels are 1 000 messages a second, which Foxglove cannot
    // preload for an hour; the envelope topic (10 a second) plots the whole run at once.
    let range = body.first().or(other.first()).copied().map(|(t, u)| {
        (
            "Plot!range".to_string(),
            format!(
                "Full range: {}, min/max per {} s [{}]",
                short(t),
                carvib_record::ENVELOPE_WINDOW_NS as f64 * 1e-9,
                unit_text(u)
            ),
            envelope_series(t, u),
        )
    });
    let range_at = usize::from(!body.is_empty());
    let panels: [Panel; 6] = [
        ("body", body_title, body, &short),
        ("other", other_title, other, &short),
        ("excitation", exc_title, excitation, &*exc_label),
        ("loads", "Tyre vertical loads Fz [N]", loads, &tyre),
        (
            "frequency",
            "Stepped-sine frequency [Hz]",
            frequency,
            &|_| "step frequency".to_string(),
        ),
        (
            "friction",
            "Strut friction state [1 = stuck, 0 = sliding]",
            no_stuck,
            &strut,
        ),
    ];
    let mut out: Vec<(String, String, Vec<Value>)> = panels
        .into_iter()
        .filter(|p| !p.2.is_empty())
        .map(|(id, title, sel, label)| {
            (format!("Plot!{id}"), title.to_string(), series(&sel, label))
        })
        .collect();
    // After the body plot (the channel it shows), else first.
    if let Some(r) = range {
        out.insert(range_at, r);
    }
    out
}

/// The min and max series of a channel's envelope topic (`carvib_record::envelope_paths`).
fn envelope_series(topic: &str, unit: &str) -> Vec<Value> {
    let name = topic.rsplit('/').next().unwrap_or(topic);
    carvib_record::envelope_paths(topic)
        .iter()
        .zip(["min", "max"])
        .map(|(p, w)| {
            json!({"value": p, "enabled": true, "timestampMethod": "receiveTime",
                   "label": format!("{name} {w} [{}]", unit_text(unit))})
        })
        .collect()
}

/// Frame ids of a recording of `model` with posts under the tyres `posts`, in order.
pub fn recording_frames(model: &Model, posts: &[usize]) -> Vec<String> {
    let bodies = crate::scene::frame_bodies(model);
    crate::scene::frames(model, &bodies, posts, false)
        .into_iter()
        .map(|f| f.id)
        .collect()
}

/// Writes [`LAYOUT_FILE`] into `out_dir`: the layout of `kind` (the rig's
/// [`crate::RigDeclaration::view`]) with the recording's scalar `topics` (topic, unit), the
/// frames of the scenario's model and of `posts` (tyre indices), and the grid that suits the
/// scenario's road. Returns the path.
pub fn write_layout(
    kind: ViewKind,
    sc: &Scenario,
    topics: &[(String, String)],
    out_dir: &std::path::Path,
    overwrite: bool,
    posts: &[usize],
) -> Result<std::path::PathBuf> {
    let path = out_dir.join(LAYOUT_FILE);
    carvib_analysis::check_writable(std::slice::from_ref(&path), overwrite)?;
    let frames = recording_frames(&sc.model, posts);
    let v = foxglove_layout(kind, topics, &frames, Grid::of(sc));
    let text = serde_json::to_string_pretty(&v).expect("json") + "\n";
    std::fs::write(&path, text).map_err(crate::error::io(&path))?;
    Ok(path)
}
