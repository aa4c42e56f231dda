//! The 3D view of a recording: how much the motion is magnified, the world-aligned frame the
//! camera follows, and the Foxglove layout `carvib run` writes next to the recording.
//!
//! **Magnification** (docs/recording.md): the poses are streamed while the run goes, so the
//! factor is fixed before the first step, from the linear model driven by the rig's own,
//! prepared excitation: the linearisation about the static equilibrium (friction as in the
//! scenario's analysis) is discretised exactly for the run's step (zero-order hold, as the
//! simulation holds its inputs), driven by the inputs the rig will apply, step by step, and
//! the largest rotation and CoG displacement of every drawn body over the run are taken.
//! The factor puts the larger of the two at [`TARGET_ROTATION_DEG`] or
//! [`TARGET_DISPLACEMENT_M`], rounded down to one significant digit, at least 1.
use crate::setup::Layout;
use crate::{Result, Rig};
use carvib_mech::elements::BodyState;
use carvib_mech::Mechanism;
use carvib_model::{Model, Scenario, Shape};
use carvib_record::FramePose;
use nalgebra::{DMatrix, DVector, UnitQuaternion, Vector3};
use serde_json::{json, Value};

/// Frame at the car, level with the ground and parallel to `world`: the camera follows it,
/// so the ground stays level whatever the body does and whenever the file is opened.
pub const VIEW_FRAME: &str = "view";
/// File name of the Foxglove layout written next to the recording.
pub const LAYOUT_FILE: &str = "foxglove-layout.json";
/// Largest displayed rotation of a body the automatic factor aims at [deg].
pub const TARGET_ROTATION_DEG: f64 = 3.0;
/// Largest displayed CoG displacement the automatic factor aims at [m].
pub const TARGET_DISPLACEMENT_M: f64 = 0.04;

/// The magnification of one recording.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Magnification {
    /// Displacements and rotations about the design position are multiplied by this.
    pub factor: f64,
    /// How it was chosen.
    pub source: MagnificationSource,
    /// Linear prediction of the largest true rotation [deg] and CoG displacement [m] of a
    /// drawn body over the run (NaN when not computed).
    pub predicted_rotation_deg: f64,
    pub predicted_displacement_m: f64,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum MagnificationSource {
    /// From the linear prediction (the default).
    Automatic,
    /// Given by the user (`--magnification`, [`crate::RunOptions::magnification`]).
    Given,
    /// The prediction failed (not finite, or no motion): the scenario's `magnification`.
    Scenario,
}

impl Magnification {
    /// One line for metadata and reports.
    pub fn describe(&self) -> String {
        let pred = format!(
            "linear prediction: largest rotation {:.3e}°, CoG displacement {:.3e} m",
            self.predicted_rotation_deg, self.predicted_displacement_m
        );
        match self.source {
            MagnificationSource::Automatic => format!(
                "automatic ({pred}; aims at ≤ {TARGET_ROTATION_DEG}° and ≤ {} mm on screen)",
                TARGET_DISPLACEMENT_M * 1e3
            ),
            MagnificationSource::Given => "given (--magnification)".into(),
            MagnificationSource::Scenario => {
                format!("the scenario's (the automatic choice failed: {pred})")
            }
        }
    }
}

/// The largest of 1, 2, …, 9 × 10ⁿ not above `raw` (at most 11 % below it), at least 1.
pub fn nice_factor(raw: f64) -> f64 {
    if !(raw.is_finite() && raw > 1.0) {
        return 1.0;
    }
    let e = raw.log10().floor();
    let p = 10f64.powf(e);
    let m = (1..=9)
        .rev()
        .map(f64::from)
        .find(|&m| m * p <= raw * (1.0 + 1e-12))
        .unwrap_or(1.0);
    m * p
}

/// Bodies drawn in the 3D view (those with a shape).
fn drawn_bodies(model: &Model) -> Vec<usize> {
    (0..model.bodies.len())
        .filter(|&b| model.bodies[b].shape.is_some() && !model.bodies[b].massless)
        .collect()
}

/// Largest rotation [rad] and CoG displacement [m] of a drawn body in the linear model
/// driven by the rig's inputs over the whole run. Rotation about a wheel's own axis is left
/// out (a cylinder looks the same).
pub fn linear_peak_motion(sc: &Scenario, mech: &Mechanism, rig: &dyn Rig) -> (f64, f64) {
    let model = &mech.model;
    let dt = model.simulation.dt;
    let lin = mech.linearize(sc.analysis.friction);
    let n = lin.kept.len();
    if n == 0 {
        return (0.0, 0.0);
    }
    // Input structure: the rig's point forces (three world axes each) and road heights and
    // rates under every tyre.
    let blocks = rig.blocks();
    let mut inputs = rig.initial_inputs(model);
    let mut exc = Vec::new();
    rig.inputs(blocks[0].warm_start, &blocks[0], &mut inputs, &mut exc);
    let forces: Vec<(usize, Vector3<f64>)> =
        inputs.point_forces.iter().map(|f| (f.0, f.1)).collect();
    let n_road = inputs.road.len();
    let mut gen: Vec<DVector<f64>> = Vec::new();
    for (body, point) in &forces {
        for axis in [Vector3::x(), Vector3::y(), Vector3::z()] {
            gen.push(mech.point_row(&lin, *body, point, &axis));
        }
    }
    for t in 0..n_road {
        let iv = mech.road_input(&lin, &[(t, 1.0)]);
        gen.push(iv.bk);
        gen.push(iv.bc);
    }
    let m_in = gen.len();
    if m_in == 0 {
        return (0.0, 0.0);
    }
    // Exact discretisation (zero-order hold): exp([[A, B], [0, 0]]·dt).
    let a = carvib_mech::linear::state_matrix(&lin);
    let lu = lin.m.clone().lu();
    let nn = 2 * n;
    let mut aug = DMatrix::<f64>::zeros(nn + m_in, nn + m_in);
    aug.view_mut((0, 0), (nn, nn)).copy_from(&a);
    for (j, g) in gen.iter().enumerate() {
        let Some(mg) = lu.solve(g) else {
            return (f64::NAN, f64::NAN);
        };
        aug.view_mut((n, nn + j), (n, 1)).copy_from(&mg);
    }
    let e = (aug * dt).exp();
    let phi = e.view((0, 0), (nn, nn)).clone_owned();
    let gam = e.view((0, nn), (nn, m_in)).clone_owned();
    // Output rows on the kept DOFs: CoG translation (3) and rotation (3, the wheel axis
    // component removed) of every drawn body.
    let kin = mech.kinematics(&vec![0.0; mech.ndofs()]);
    let drawn = drawn_bodies(model);
    let mut rows: Vec<Vec<f64>> = Vec::new();
    for &b in &drawn {
        let body = &model.bodies[b];
        let (jv, jw) = mech.jacobians(&kin, mech.body_link[b], &body.cog);
        let pick = |v: Vector3<f64>, jm: &nalgebra::Matrix3xX<f64>| -> Vec<f64> {
            let r = jm.transpose() * v;
            lin.kept
                .iter()
                .map(|&d| r[d])
                .chain(std::iter::repeat_n(0.0, n))
                .collect()
        };
        let axes = [Vector3::x(), Vector3::y(), Vector3::z()];
        for ax in axes {
            rows.push(pick(ax, &jv));
        }
        let spin = match body.shape {
            Some(Shape::Cylinder { .. }) => {
                Some(UnitQuaternion::from_scaled_axis(body.shape_rotation) * Vector3::y())
            }
            _ => None,
        };
        for ax in axes {
            // Rotation component about `ax`, minus the part along the wheel axis.
            let v = match spin {
                Some(s) => ax - s * s.dot(&ax),
                None => ax,
            };
            rows.push(pick(v, &jw));
        }
    }
    let c = DMatrix::from_row_iterator(rows.len(), nn, rows.iter().flatten().copied());
    let every = ((1.0 / dt / 200.0).round() as usize).max(1);
    let mut x = DVector::<f64>::zeros(nn);
    let mut xn = DVector::<f64>::zeros(nn);
    let mut u = DVector::<f64>::zeros(m_in);
    let mut y = DVector::<f64>::zeros(rows.len());
    let (mut rot, mut disp) = (0.0f64, 0.0f64);
    for block in blocks {
        for k in block.record_start..block.end {
            exc.clear();
            rig.inputs(k, block, &mut inputs, &mut exc);
            let mut j = 0;
            for (i, f) in inputs.point_forces.iter().enumerate().take(forces.len()) {
                debug_assert_eq!(f.0, forces[i].0);
                for c in 0..3 {
                    u[j] = f.2[c];
                    j += 1;
                }
            }
            for r in inputs.road.iter().take(n_road) {
                u[j] = r.0;
                u[j + 1] = r.1;
                j += 2;
            }
            xn.gemv(1.0, &phi, &x, 0.0);
            xn.gemv(1.0, &gam, &u, 1.0);
            std::mem::swap(&mut x, &mut xn);
            if (k + 1) % every == 0 {
                y.gemv(1.0, &c, &x, 0.0);
                for b in 0..drawn.len() {
                    let d = y.rows(6 * b, 3).norm();
                    let r = y.rows(6 * b + 3, 3).norm();
                    disp = disp.max(d);
                    rot = rot.max(r);
                }
                if !(rot.is_finite() && disp.is_finite()) {
                    return (f64::NAN, f64::NAN);
                }
            }
        }
    }
    (rot, disp)
}

/// The magnification of a run: `given` (the user's) if any, else from the linear
/// prediction; the scenario's value if the prediction is not usable.
pub fn choose_magnification(
    sc: &Scenario,
    mech: &Mechanism,
    rig: &dyn Rig,
    given: Option<f64>,
) -> Result<Magnification> {
    if let Some(f) = given {
        if !(f.is_finite() && f > 0.0) {
            return Err(crate::Error::Magnification { factor: f });
        }
        return Ok(Magnification {
            factor: f,
            source: MagnificationSource::Given,
            predicted_rotation_deg: f64::NAN,
            predicted_displacement_m: f64::NAN,
        });
    }
    let (rot, disp) = linear_peak_motion(sc, mech, rig);
    let (rot_deg, ok) = (rot.to_degrees(), rot.is_finite() && disp.is_finite());
    if !ok || (rot <= 0.0 && disp <= 0.0) {
        return Ok(Magnification {
            factor: sc.magnification,
            source: MagnificationSource::Scenario,
            predicted_rotation_deg: rot_deg,
            predicted_displacement_m: disp,
        });
    }
    let raw = (TARGET_ROTATION_DEG / rot_deg).min(TARGET_DISPLACEMENT_M / disp);
    Ok(Magnification {
        factor: nice_factor(raw),
        source: MagnificationSource::Automatic,
        predicted_rotation_deg: rot_deg,
        predicted_displacement_m: disp,
    })
}

/// Pose of [`VIEW_FRAME`] in `world`: under the middle of the drawn bodies, at the height of
/// the ground under the wheels (the lowest point of the wheel cylinders; 0 without wheels),
/// not rotated.
pub fn view_pose(model: &Model) -> FramePose {
    let drawn = drawn_bodies(model);
    let (mut lo, mut hi) = (
        Vector3::repeat(f64::INFINITY),
        Vector3::repeat(f64::NEG_INFINITY),
    );
    let mut ground = f64::INFINITY;
    for &b in &drawn {
        let body = &model.bodies[b];
        lo = lo.inf(&body.cog);
        hi = hi.sup(&body.cog);
        if let Some(Shape::Cylinder { diameter, .. }) = body.shape {
            ground = ground.min(body.cog.z - 0.5 * diameter);
        }
    }
    let mid = if drawn.is_empty() {
        Vector3::zeros()
    } else {
        0.5 * (lo + hi)
    };
    FramePose {
        translation: [mid.x, mid.y, if ground.is_finite() { ground } else { 0.0 }],
        rotation: [0.0, 0.0, 0.0, 1.0],
    }
}

/// The poses written with one `/tf` message: every body frame of the layout (its motion
/// about the design position magnified), the posts (under their tyre's design position,
/// top face at the ground plus the magnified road input `post_z` under that tyre), then
/// [`VIEW_FRAME`]. On a drive the motion is
/// taken relative to the travelling frame (the design position moved by `travel_x` along
/// x since the run's start, not magnified; a block that started `block_x` along the road
/// from the design position has its positions moved by that), and a wheel's spin about
/// its bearing is shown as it is: only its other rotations are magnified. `max_rot` is
/// raised to the largest true rotation [deg] (the wheels' spin not counted).
pub(crate) fn frame_poses(
    lay: &Layout,
    model: &Model,
    states: &[BodyState],
    (travel_x, block_x): (f64, f64),
    post_z: &[f64],
    max_rot: &mut f64,
) -> Vec<FramePose> {
    let m = lay.magnification.factor;
    let shift = Vector3::new(travel_x, 0.0, 0.0);
    let block = Vector3::new(block_x, 0.0, 0.0);
    let mut poses: Vec<FramePose> = lay
        .frame_bodies
        .iter()
        .map(|&bi| {
            let st = &states[bi];
            let cog = model.bodies[bi].cog + shift;
            let p = cog + m * (st.position + block - cog);
            let spins = travel_x != 0.0 && model.tyres.iter().any(|t| t.wheel == bi);
            let r = if spins {
                // Swing-twist split about the spin axis: the twist (rolling) as it is.
                let q = st.rotation;
                let a = carvib_mech::elements::DESIGN_SPIN_AXIS;
                let proj = a * q.imag().dot(&a);
                let twist = UnitQuaternion::new_normalize(nalgebra::Quaternion::from_parts(
                    q.scalar(),
                    proj,
                ));
                let swing = (q * twist.inverse()).scaled_axis();
                *max_rot = max_rot.max(swing.norm().to_degrees());
                UnitQuaternion::from_scaled_axis(swing * m) * twist
            } else {
                let rv = st.rotation.scaled_axis();
                *max_rot = max_rot.max(rv.norm().to_degrees());
                UnitQuaternion::from_scaled_axis(rv * m)
            };
            FramePose {
                translation: [p.x, p.y, p.z],
                rotation: [r.i, r.j, r.k, r.w],
            }
        })
        .collect();
    let ground = lay.view_pose.translation[2];
    for (&t, z) in lay.post_tyres.iter().zip(post_z) {
        let c = model.bodies[model.tyres[t].wheel].cog;
        poses.push(FramePose {
            translation: [c.x + travel_x, c.y, ground + m * z],
            rotation: [0.0, 0.0, 0.0, 1.0],
        });
    }
    let mut view = lay.view_pose;
    view.translation[0] += travel_x;
    poses.push(view);
    poses
}

/// The kind of test a layout is made for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ViewKind {
    /// Shaker (force input).
    Shaker,
    /// Four-post (or hydropuls) stepped sine.
    SteppedSine,
    /// Four-post road or displacement table.
    Road,
    /// Driving over a road (the 3D view travels with the car).
    Drive,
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
/// `/vehicle/scene` (frame axes hidden, grid on the ground), a small "3D view" panel with the
/// scene's magnification, and plots of the recorded channels only, units in titles and
/// series labels, legends above the plots. `frames` are the recording's frame ids.
pub fn foxglove_layout(kind: ViewKind, topics: &[(String, String)], frames: &[String]) -> Value {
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
    let accel: Vec<&(String, String)> = topics
        .iter()
        .filter(|(t, _)| t.starts_with("/accel/"))
        .collect();
    let (body, other): (Vec<_>, Vec<_>) = accel
        .iter()
        .partition(|(t, _)| short(t).starts_with("body_") || short(t).starts_with("floor_"));
    let excitation: Vec<&(String, String)> = topics
        .iter()
        .filter(|(t, _)| match kind {
            ViewKind::Shaker => t.starts_with("/excitation/"),
            // Post heights: the input a viewer reads (the accelerations are its second derivative).
            ViewKind::SteppedSine | ViewKind::Road => {
                t.starts_with("/excitation/") && t.ends_with("_displacement")
            }
            ViewKind::Drive => t.starts_with("/tyre/") && t.ends_with("/road_height"),
        })
        .collect();
    let loads: Vec<&(String, String)> = topics
        .iter()
        .filter(|(t, _)| kind == ViewKind::Drive && t.starts_with("/tyre/") && t.ends_with("/fz"))
        .collect();
    let tyre = |t: &str| {
        t.trim_start_matches("/tyre/")
            .split('/')
            .next()
            .unwrap_or(t)
            .to_string()
    };
    let stuck: Vec<&(String, String)> = topics
        .iter()
        .filter(|(t, _)| t.starts_with("/friction/") && t.ends_with("/stuck"))
        .collect();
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
    let exc_title = match kind {
        ViewKind::Shaker => "Shaker force [N]".to_string(),
        ViewKind::SteppedSine => "Post displacement, stepped sine [m]".to_string(),
        ViewKind::Road => "Post displacement, road [m]".to_string(),
        ViewKind::Drive => "Effective road height under the tyres [m]".to_string(),
    };
    let mut plots: Vec<(String, String, Vec<Value>)> = Vec::new();
    let (body_title, other_title) = match kind {
        ViewKind::Road | ViewKind::Drive => (
            "Body floor and corners [m/s²]",
            "Other accelerometers [m/s²]",
        ),
        _ => ("Body corners [m/s²]", "Engine, windscreen, hubs [m/s²]"),
    };
    if !body.is_empty() {
        plots.push(("Plot!body".into(), body_title.into(), series(&body, &short)));
    }
    // Long runs: the raw channels are 1 000 messages a second, which Foxglove cannot
    // preload for an hour; the envelope topic (10 a second) plots the whole run at once.
    if let Some((t, u)) = body.first().or(other.first()).copied() {
        plots.push((
            "Plot!range".into(),
            format!(
                "Full range: {}, min/max per 0.1 s [{}]",
                short(t),
                unit_text(u)
            ),
            envelope_series(t, u),
        ));
    }
    if !other.is_empty() {
        plots.push((
            "Plot!other".into(),
            other_title.into(),
            series(&other, &short),
        ));
    }
    if !excitation.is_empty() {
        let label: Box<dyn Fn(&str) -> String> = match kind {
            ViewKind::Shaker => Box::new(short),
            ViewKind::Drive => Box::new(tyre),
            _ => Box::new(post),
        };
        plots.push((
            "Plot!excitation".into(),
            exc_title,
            series(&excitation, &label),
        ));
    }
    if !loads.is_empty() {
        plots.push((
            "Plot!loads".into(),
            "Tyre vertical loads Fz [N]".into(),
            series(&loads, &tyre),
        ));
    }
    if let Some(f) = topics.iter().find(|(t, _)| t == "/excitation/frequency") {
        plots.push((
            "Plot!frequency".into(),
            "Stepped-sine frequency [Hz]".into(),
            series(&[f], &|_| "step frequency".to_string()),
        ));
    }
    if !stuck.is_empty() && kind != ViewKind::Shaker {
        plots.push((
            "Plot!friction".into(),
            "Strut friction state [1 = stuck, 0 = sliding]".into(),
            series(&stuck, &strut),
        ));
    }
    let mut config = serde_json::Map::new();
    let mut transforms = serde_json::Map::new();
    for f in frames.iter().map(|s| s.as_str()).chain(["world"]) {
        transforms.insert(format!("frame:{f}"), json!({"visible": false}));
    }
    config.insert(
        "3D!carvib".into(),
        json!({
            "followTf": VIEW_FRAME,
            "followMode": "follow-pose",
            "cameraState": {"distance": 8.5, "thetaOffset": 50, "phi": 62,
                            "target": [0, 0, 0], "targetOffset": [0, 0, 0.6],
                            "targetOrientation": [0, 0, 0, 1], "perspective": true,
                            "fovy": 45, "near": 0.2, "far": 500},
            "scene": {"transforms": {"showLabel": false, "axisScale": 0.3}},
            "transforms": transforms,
            "topics": {carvib_record::SCENE_TOPIC: {"visible": true}},
            "layers": {"grid": {"visible": true, "frameId": VIEW_FRAME, "size": 10,
                                "divisions": 10, "lineWidth": 1, "color": "#248eff",
                                "position": [0, 0, 0], "rotation": [0, 0, 0], "order": 1,
                                "layerId": "foxglove.Grid", "label": "Grid (1 m)",
                                "instanceId": "grid"}},
            "foxglovePanelTitle": "3D (motion magnified; see the 3D view panel)"
        }),
    );
    // Also the reason the scene reaches the 3D panel on every open: this panel subscribes
    // to the scene topic from the start, so the player's first read includes it even when
    // the 3D panel subscribes while that read is under way (docs/recording.md).
    config.insert(
        "RawMessages!view".into(),
        json!({"topicPath": format!("{}.entities[0].metadata", carvib_record::SCENE_TOPIC),
               "diffTopicPath": "", "diffMethod": "custom", "diffEnabled": false,
               "showFullMessageForDiff": false, "foxglovePanelTitle": "3D view"}),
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
    // Right column: the plots stacked, equal heights, then the run log.
    let mut ids: Vec<&str> = plots.iter().map(|p| p.0.as_str()).collect();
    ids.push("RosOut!runlog");
    fn stack(ids: &[&str]) -> Value {
        match ids {
            [] => Value::Null,
            [one] => json!(one),
            [first, rest @ ..] => json!({"direction": "column", "first": first,
                "second": stack(rest),
                "splitPercentage": 100.0 / ids.len() as f64}),
        }
    }
    // The run's log: one line per block, saying where the recording jumps (blocks that
    // start from rest) and where it continues.
    config.insert(
        "RosOut!runlog".into(),
        json!({"searchTerms": [], "minLogLevel": 1, "topicToRender": carvib_record::LOG_TOPIC,
               "foxglovePanelTitle": "Run log (blocks)"}),
    );
    // The left column as before the log panel (3D over the small Raw Messages panel): that
    // panel's early subscription is what brings the scene on every open (above); the log
    // panel goes under the plots.
    let left = json!({"direction": "column", "first": "3D!carvib", "second": "RawMessages!view",
                      "splitPercentage": 85});
    let layout = if ids.is_empty() {
        left
    } else {
        json!({"direction": "row", "first": left, "second": stack(&ids), "splitPercentage": 50})
    };
    json!({"configById": config, "layout": layout, "globalVariables": {}, "userNodes": {},
           "playbackConfig": {"speed": 1}})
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

/// Frame ids of a scenario's recording: the massive bodies, then [`VIEW_FRAME`].
pub fn recording_frames(model: &Model) -> Vec<String> {
    model
        .bodies
        .iter()
        .filter(|b| !b.massless)
        .map(|b| b.name.clone())
        .chain([VIEW_FRAME.to_string()])
        .collect()
}

/// Writes [`LAYOUT_FILE`] into `out_dir`: the layout of `kind` (the rig's
/// [`crate::RigDeclaration::view`]) with the recording's scalar `topics` (topic, unit) and
/// the frames of `model` and of `posts` (tyre indices). Returns the path.
pub fn write_layout(
    kind: ViewKind,
    model: &carvib_model::Model,
    topics: &[(String, String)],
    out_dir: &std::path::Path,
    overwrite: bool,
    posts: &[usize],
) -> Result<std::path::PathBuf> {
    let path = out_dir.join(LAYOUT_FILE);
    carvib_analysis::check_writable(std::slice::from_ref(&path), overwrite)?;
    let mut frames = recording_frames(model);
    for &t in posts {
        frames.push(crate::setup::post_frame(&model.tyres[t].name));
    }
    let v = foxglove_layout(kind, topics, &frames);
    let text = serde_json::to_string_pretty(&v).expect("json") + "\n";
    std::fs::write(&path, text).map_err(crate::error::io(&path))?;
    Ok(path)
}
