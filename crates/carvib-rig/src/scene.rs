//! Which frames and shapes the 3D view of a recording has (how they are encoded is
//! carvib-record's business).
//!
//! **Frames** (docs/recording.md, "The 3D scene"):
//! * `<body>`: the TRUE pose of every massive body, relative to its kinematic parent (the
//!   nearest massive body up the chain of joints; `world` for the root), so that the
//!   transform tree is the model's and Foxglove's measuring tool gives true lengths;
//!   `post_<tyre>`: the true post (top face at the road input), in `world`;
//! * `magnified/<body>`, `magnified/post_<tyre>`: the motion about the design position
//!   magnified by the view's factor, in `world` (the shapes of [`carvib_record::SCENE_TOPIC`]
//!   hang on these);
//! * `strong/<body>`, `strong/post_<tyre>`: the same at [`STRONG_FACTOR`] × that factor
//!   (the shapes of [`STRONG_SCENE_TOPIC`]);
//! * [`crate::VIEW_FRAME`] last: level, under the car, travelling with it on a drive.
use crate::setup::{post_frame, Layout};
use carvib_mech::elements::BodyState;
use carvib_model::{Model, Shape as ModelShape};
use carvib_record::{FrameDef, FramePose, Shape, ShapeKind};
use nalgebra::{UnitQuaternion, Vector3};

/// Prefix of the frames the main 3D scene is drawn on.
pub const MAGNIFIED: &str = "magnified/";
/// Prefix of the frames of the stronger view.
pub const STRONG: &str = "strong/";
/// Scene topic of the stronger view (the same car on the [`STRONG`] frames).
pub const STRONG_SCENE_TOPIC: &str = "/vehicle/scene_strong";
/// The stronger view's magnification over the main view's.
pub const STRONG_FACTOR: f64 = 5.0;
/// Topic of the shaker's force arrow.
pub const FORCE_ARROW_TOPIC: &str = "/rig/force_arrow";
/// Colour of the rig's parts (posts, shaker): the Foxglove check counts these pixels.
pub(crate) const RIG_COLOR: [f64; 4] = [0.85, 0.55, 0.1, 1.0];

/// The kinematic parent of massive body `b` among the frames: the nearest massive body up
/// its chain of joints (massless links are skipped), `None` for the root (`world`).
pub fn frame_parent(model: &Model, b: usize) -> Option<usize> {
    let mut at = b;
    while let Some(j) = model.parent_joint(at) {
        match model.joints[j].parent {
            carvib_model::Attach::Ground => return None,
            carvib_model::Attach::Body(p) if !model.bodies[p].massless => return Some(p),
            carvib_model::Attach::Body(p) => at = p,
        }
    }
    None
}

/// The massive bodies, parents before their children (by depth in the tree, then index).
pub(crate) fn frame_bodies(model: &Model) -> Vec<usize> {
    let depth = |mut b: usize| {
        let mut d = 0;
        while let Some(p) = frame_parent(model, b) {
            b = p;
            d += 1;
        }
        d
    };
    let mut bodies: Vec<usize> = (0..model.bodies.len())
        .filter(|&b| !model.bodies[b].massless)
        .collect();
    bodies.sort_by_key(|&b| (depth(b), b));
    bodies
}

/// The frames of a recording, in the order [`frame_poses`] gives their poses. The stronger
/// view's set, and `view` unless it travels (`view_moves`: a drive), are written at the low
/// rate (`/tf_slow`, 25 Hz): the one is looked at now and then, the other stands still.
pub(crate) fn frames(
    model: &Model,
    bodies: &[usize],
    post_tyres: &[usize],
    view_moves: bool,
) -> Vec<FrameDef> {
    let name = |b: usize| model.bodies[b].name.clone();
    let posts: Vec<String> = post_tyres
        .iter()
        .map(|&t| post_frame(&model.tyres[t].name))
        .collect();
    let mut out: Vec<FrameDef> = bodies
        .iter()
        .map(|&b| FrameDef {
            id: name(b),
            parent: frame_parent(model, b).map_or("world".into(), name),
            slow: false,
        })
        .collect();
    out.extend(posts.iter().map(FrameDef::in_world));
    for prefix in [MAGNIFIED, STRONG] {
        let shown = bodies.iter().map(|&b| name(b)).chain(posts.iter().cloned());
        let slow = prefix == STRONG;
        out.extend(shown.map(|n| FrameDef {
            slow,
            ..FrameDef::in_world(format!("{prefix}{n}"))
        }));
    }
    let view = FrameDef::in_world(crate::VIEW_FRAME);
    out.push(if view_moves { view } else { view.at_low_rate() });
    out
}

/// The poses of one `/tf` message, in the order of [`frames`]. The true body poses: the
/// simulated ones (a block that started `block_x` along the road from the design position
/// moved by that), each relative to its parent frame. The magnified sets: the motion about
/// the design position ×factor; on a drive taken relative to the travelling frame (the
/// design position moved by `travel_x` along x, not magnified), a wheel's spin about its
/// bearing shown as it is (only its other rotations magnified). The posts: under their
/// tyre's design position, top face at the ground plus the road input `post_z` (true, or
/// magnified). `max_rot` is raised to the largest true rotation [deg] (wheel spin not
/// counted).
pub(crate) fn frame_poses(
    lay: &Layout,
    model: &Model,
    states: &[BodyState],
    (travel_x, block_x): (f64, f64),
    post_z: &[f64],
    max_rot: &mut f64,
) -> Vec<FramePose> {
    let block = Vector3::new(block_x, 0.0, 0.0);
    let world = |b: usize| (states[b].position + block, states[b].rotation);
    let mut poses: Vec<FramePose> = lay
        .frame_bodies
        .iter()
        .map(|&b| {
            let (x, q) = world(b);
            let (x, q) = match frame_parent(model, b) {
                None => (x, q),
                Some(p) => {
                    let (xp, qp) = world(p);
                    (qp.inverse() * (x - xp), qp.inverse() * q)
                }
            };
            pose(x, q)
        })
        .collect();
    let ground = lay.view_pose.translation[2];
    let post = |t: usize, z: f64| {
        let c = model.bodies[model.tyres[t].wheel].cog;
        FramePose {
            translation: [c.x + travel_x, c.y, ground + z],
            rotation: [0.0, 0.0, 0.0, 1.0],
        }
    };
    for (&t, &z) in lay.post_tyres.iter().zip(post_z) {
        poses.push(post(t, z));
    }
    let m = lay.magnification.factor;
    for (i, factor) in [m, STRONG_FACTOR * m].into_iter().enumerate() {
        let mut rot = 0.0f64;
        for &b in &lay.frame_bodies {
            poses.push(magnified(
                model,
                b,
                &states[b],
                (travel_x, block),
                factor,
                &mut rot,
            ));
        }
        if i == 0 {
            *max_rot = max_rot.max(rot);
        }
        for (&t, &z) in lay.post_tyres.iter().zip(post_z) {
            poses.push(post(t, factor * z));
        }
    }
    let mut view = lay.view_pose;
    view.translation[0] += travel_x;
    poses.push(view);
    poses
}

fn pose(x: Vector3<f64>, q: UnitQuaternion<f64>) -> FramePose {
    FramePose {
        translation: [x.x, x.y, x.z],
        rotation: [q.i, q.j, q.k, q.w],
    }
}

/// Pose in `world` of body `b` with its motion about the (travelling) design position
/// multiplied by `m`; `rot` raised to its true rotation [deg] (a rolling wheel's spin left out).
fn magnified(
    model: &Model,
    b: usize,
    st: &BodyState,
    (travel_x, block): (f64, Vector3<f64>),
    m: f64,
    rot: &mut f64,
) -> FramePose {
    let cog = model.bodies[b].cog + Vector3::new(travel_x, 0.0, 0.0);
    let p = cog + m * (st.position + block - cog);
    let spins = travel_x != 0.0 && model.tyres.iter().any(|t| t.wheel == b);
    let r = if spins {
        // Swing-twist split about the spin axis: the twist (rolling) as it is.
        let q = st.rotation;
        let a = carvib_mech::elements::DESIGN_SPIN_AXIS;
        let proj = a * q.imag().dot(&a);
        let twist =
            UnitQuaternion::new_normalize(nalgebra::Quaternion::from_parts(q.scalar(), proj));
        let swing = (q * twist.inverse()).scaled_axis();
        *rot = rot.max(swing.norm().to_degrees());
        UnitQuaternion::from_scaled_axis(swing * m) * twist
    } else {
        let rv = st.rotation.scaled_axis();
        *rot = rot.max(rv.norm().to_degrees());
        UnitQuaternion::from_scaled_axis(rv * m)
    };
    pose(p, r)
}

/// Size of a drawn post [m] (its top face is the frame's origin, at the road input).
const POST_SIZE: [f64; 3] = [0.5, 0.4, 0.35];

/// The scenes of a recording: the main one at the view's magnification (its shapes and
/// notes), the stronger view, and a shaker's force arrows on the channel
/// `/excitation/shaker_force` of `scalars`.
pub(crate) struct Scenes {
    pub shapes: Vec<Shape>,
    pub metadata: Vec<(String, String)>,
    pub extra: Vec<carvib_record::ExtraScene>,
    pub arrows: Vec<carvib_record::ChannelArrow>,
}

pub(crate) fn scene(
    sc: &carvib_model::Scenario,
    rig: &dyn crate::Rig,
    magnification: &crate::view::Magnification,
    view_pose: FramePose,
    post_tyres: &[usize],
    scalars: &[carvib_record::ScalarChannel],
) -> Scenes {
    let model = &sc.model;
    let m = magnification.factor;
    let shaker = match &sc.rig {
        carvib_model::Rig::Shaker(s) => Some(s),
        _ => None,
    };
    let arrow_scale = shaker.map(|s| arrow_scale(s.rms));
    // The car, posts and rig at one magnification, each on that view's frames.
    let scene_at = |factor: f64, prefix: &str| {
        let mut shapes = on_frames(&car_shapes(model, post_tyres), prefix);
        shapes.extend(roof_label(model, view_pose.translation[2], factor));
        shapes.extend(rig.scene_shapes(factor, view_pose.translation[2]));
        if let Some(s) = shaker {
            shapes.extend(shaker_shapes(s));
        }
        shapes
    };
    let channel = scalars
        .iter()
        .position(|c| c.topic == "/excitation/shaker_force");
    let mut arrows = Vec::new();
    if let (Some(s), Some(k), Some(channel)) = (shaker, arrow_scale, channel) {
        let body = &model.bodies[s.body];
        let d = s.point - body.cog;
        for (topic, prefix) in [
            (FORCE_ARROW_TOPIC.to_string(), MAGNIFIED),
            (format!("{FORCE_ARROW_TOPIC}_strong"), STRONG),
        ] {
            arrows.push(carvib_record::ChannelArrow {
                topic,
                frame: format!("{prefix}{}", body.name),
                offset: [d.x, d.y, d.z],
                direction: [s.axis.x, s.axis.y, s.axis.z],
                channel,
                metres_per_unit: k,
                color: [0.9, 0.1, 0.1, 1.0],
            });
        }
    }
    let strong = STRONG_FACTOR * m;
    Scenes {
        shapes: scene_at(m, MAGNIFIED),
        metadata: notes(magnification, m, arrow_scale),
        extra: vec![carvib_record::ExtraScene {
            topic: STRONG_SCENE_TOPIC.into(),
            shapes: scene_at(strong, STRONG),
            metadata: notes(magnification, strong, arrow_scale),
        }],
        arrows,
    }
}

/// The car's shapes on the frames of its bodies, the posts on theirs.
fn car_shapes(model: &carvib_model::Model, post_tyres: &[usize]) -> Vec<carvib_record::Shape> {
    let mut shapes: Vec<carvib_record::Shape> = model
        .bodies
        .iter()
        .filter_map(|b| {
            b.shape.as_ref().map(|s| carvib_record::Shape {
                frame: b.name.clone(),
                kind: match s {
                    ModelShape::Box(v) | ModelShape::Plate(v) => ShapeKind::Cuboid { size: *v },
                    ModelShape::Cylinder { diameter, width } => ShapeKind::Cylinder {
                        diameter: *diameter,
                        width: *width,
                    },
                },
                offset: [0.0; 3],
                rotation: {
                    let q = nalgebra::UnitQuaternion::from_scaled_axis(b.shape_rotation);
                    [q.i, q.j, q.k, q.w]
                },
                color: match s {
                    ModelShape::Box(_) if b.name.contains("engine") => [0.8, 0.3, 0.2, 0.9],
                    ModelShape::Box(_) => [0.55, 0.6, 0.7, 0.8],
                    ModelShape::Plate(_) => [0.3, 0.6, 0.9, 0.5],
                    ModelShape::Cylinder { .. } => [0.15, 0.15, 0.15, 1.0],
                },
            })
        })
        .collect();
    for &t in post_tyres {
        shapes.push(carvib_record::Shape {
            frame: post_frame(&model.tyres[t].name),
            kind: ShapeKind::Cuboid { size: POST_SIZE },
            offset: [0.0, 0.0, -0.5 * POST_SIZE[2]],
            rotation: [0.0, 0.0, 0.0, 1.0],
            color: RIG_COLOR,
        });
    }
    shapes
}

/// "motion ×factor" above the roof, so that nobody reads the picture as the true motion
/// (none for a model without shapes).
fn roof_label(
    model: &carvib_model::Model,
    ground_z: f64,
    factor: f64,
) -> Option<carvib_record::Shape> {
    let drawn = model.bodies.iter().filter(|b| b.shape.is_some());
    let top = drawn.clone().map(|b| b.cog.z).fold(0.0, f64::max);
    drawn.count().gt(&0).then(|| carvib_record::Shape {
        frame: crate::VIEW_FRAME.to_string(),
        kind: ShapeKind::Text {
            text: format!("motion ×{factor} (plots: true values)"),
            font_size: 14.0,
        },
        offset: [0.0, 0.0, top - ground_z + 1.0],
        rotation: [0.0, 0.0, 0.0, 1.0],
        color: [0.55, 0.1, 0.6, 1.0],
    })
}

/// `shapes` (drawn on body, post and view frames) moved onto the frames with `prefix`
/// (shapes on `world` and on the view frame stay where they are).
pub(crate) fn on_frames(shapes: &[Shape], prefix: &str) -> Vec<Shape> {
    shapes
        .iter()
        .map(|s| {
            let mut s = s.clone();
            if s.frame != "world" && s.frame != crate::VIEW_FRAME {
                s.frame = format!("{prefix}{}", s.frame);
            }
            s
        })
        .collect()
}

/// The shaker drawn fixed in `world`: its body (a cylinder on the axis, below or beside
/// the point, away from the car) and the stinger up to the point.
pub(crate) fn shaker_shapes(s: &carvib_model::Shaker) -> Vec<Shape> {
    let axis = s.axis.into_inner();
    // Cylinders are drawn along their frame's y axis: turn y onto the shaker's axis.
    let q = UnitQuaternion::rotation_between(&Vector3::y(), &axis).unwrap_or_else(|| {
        UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI)
    });
    let rot = [q.i, q.j, q.k, q.w];
    let (stinger, body) = (0.25, 0.3);
    let at = |d: f64| {
        let p = s.point - axis * d;
        [p.x, p.y, p.z]
    };
    vec![
        Shape {
            frame: "world".into(),
            kind: ShapeKind::Cylinder {
                diameter: 0.015,
                width: stinger,
            },
            offset: at(0.5 * stinger),
            rotation: rot,
            color: [0.3, 0.3, 0.3, 1.0],
        },
        Shape {
            frame: "world".into(),
            kind: ShapeKind::Cylinder {
                diameter: 0.22,
                width: body,
            },
            offset: at(stinger + 0.5 * body),
            rotation: rot,
            color: RIG_COLOR,
        },
    ]
}

/// Arrow scale [m/N] for a shaker of force RMS `rms`: the RMS drawn 0.5 m long (peaks
/// of white noise, ~3 RMS, 1.5 m: seen from the layout's camera), the scale rounded down
/// to 1, 2 or 5 × 10ⁿ.
pub fn arrow_scale(rms: f64) -> f64 {
    if !(rms.is_finite() && rms > 0.0) {
        return 1e-3;
    }
    let raw = 0.5 / rms;
    let p = 10f64.powf(raw.log10().floor());
    [5.0, 2.0, 1.0]
        .into_iter()
        .map(|m| m * p)
        .find(|&v| v <= raw * (1.0 + 1e-12))
        .unwrap_or(p)
}

/// The notes of a scene drawn at `factor` (key/value pairs in every entity: the layout's
/// "3D view" table shows them): plain sentences, not identifiers.
pub(crate) fn notes(
    mag: &crate::view::Magnification,
    factor: f64,
    arrow_m_per_n: Option<f64>,
) -> Vec<(String, String)> {
    let mut notes = vec![
        (
            "Shown".to_string(),
            format!(
                "displacements and rotations about the design position ×{factor}; plots and /tf body frames are true values"
            ),
        ),
        ("Magnification".to_string(), format!("×{factor}")),
        ("Chosen".to_string(), mag.describe()),
        (
            "Views".to_string(),
            format!(
                "main view ×{} on {SCENE}, frames {MAGNIFIED}*; stronger view ×{} on {STRONG_SCENE_TOPIC}, frames {STRONG}* (tick it in the 3D panel's topics)",
                mag.factor,
                STRONG_FACTOR * mag.factor,
                SCENE = carvib_record::SCENE_TOPIC
            ),
        ),
    ];
    if let Some(k) = arrow_m_per_n {
        notes.push((
            "Force arrow".to_string(),
            format!(
                "shaker force, 1 m of arrow = {} N, from the force point along the force",
                1.0 / k
            ),
        ));
    }
    notes
}
