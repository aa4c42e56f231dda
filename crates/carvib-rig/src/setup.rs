//! What a run records: channels, 3D frames and shapes, metadata and attachments.
use crate::analysis::{AnalysisSettings, ANALYSIS_METADATA};
use crate::view::{Magnification, VIEW_FRAME};
use crate::{Error, Result, Rig, RunOptions};
use carvib_mech::Mechanism;
use carvib_model::{Scenario, Shape};
use carvib_record::{Attachment, FramePose, RecordingSetup, ScalarChannel, ShapeKind};
use std::collections::BTreeMap;

/// The recorded channels, in the order of a sample's values: accelerometers, the rig's
/// excitation channels, then stuck/velocity/force of every friction DOF.
pub(crate) struct Layout {
    pub setup: RecordingSetup,
    pub n_sensors: usize,
    /// Names of the friction joints, in the simulation's friction-state order.
    pub friction_names: Vec<String>,
    /// Bodies with a 3D frame (the massive ones); the frames are these, then `view`.
    pub frame_bodies: Vec<usize>,
    /// Magnification of the body motion in the 3D view.
    pub magnification: Magnification,
    /// Pose of the world-aligned camera frame [`VIEW_FRAME`] (constant).
    pub view_pose: FramePose,
    /// Tyres on moving posts: their frames (`post_<tyre>`) follow the body frames.
    pub post_tyres: Vec<usize>,
}

/// Frame id of the post under tyre `name`.
pub(crate) fn post_frame(name: &str) -> String {
    format!("post_{name}")
}

/// Size of a drawn post [m] (its top face is the frame's origin, at the road input).
const POST_SIZE: [f64; 3] = [0.5, 0.4, 0.35];

/// The car's shapes on the frames of its bodies, the posts on theirs.
fn car_shapes(model: &carvib_model::Model, post_tyres: &[usize]) -> Vec<carvib_record::Shape> {
    let mut shapes: Vec<carvib_record::Shape> = model
        .bodies
        .iter()
        .filter_map(|b| {
            b.shape.as_ref().map(|s| carvib_record::Shape {
                frame: b.name.clone(),
                kind: match s {
                    Shape::Box(v) | Shape::Plate(v) => ShapeKind::Cuboid { size: *v },
                    Shape::Cylinder { diameter, width } => ShapeKind::Cylinder {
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
                    Shape::Box(_) if b.name.contains("engine") => [0.8, 0.3, 0.2, 0.9],
                    Shape::Box(_) => [0.55, 0.6, 0.7, 0.8],
                    Shape::Plate(_) => [0.3, 0.6, 0.9, 0.5],
                    Shape::Cylinder { .. } => [0.15, 0.15, 0.15, 1.0],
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
            color: crate::scene::RIG_COLOR,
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
        frame: VIEW_FRAME.to_string(),
        kind: ShapeKind::Text {
            text: format!("motion ×{factor} (plots: true values)"),
            font_size: 14.0,
        },
        offset: [0.0, 0.0, top - ground_z + 1.0],
        rotation: [0.0, 0.0, 0.0, 1.0],
        color: [0.55, 0.1, 0.6, 1.0],
    })
}

fn vec_text(v: &nalgebra::Vector3<f64>, p: usize) -> String {
    format!("{:.p$}, {:.p$}, {:.p$}", v.x, v.y, v.z)
}

pub(crate) fn layout(
    sc: &Scenario,
    mech: &Mechanism,
    rig: &dyn Rig,
    settings: &AnalysisSettings,
    opts: &RunOptions,
) -> Result<Layout> {
    let model = &mech.model;
    let magnification = crate::view::choose_magnification(sc, mech, rig, opts.magnification)?;
    let view_pose = crate::view::view_pose(model);
    let start_ns = opts.start_time_ns.unwrap_or_else(carvib_record::now_ns);
    let mut scalars: Vec<ScalarChannel> = model
        .sensors
        .iter()
        .map(|s| ScalarChannel {
            topic: format!("/accel/{}", s.name),
            unit: "m/s^2".into(),
            description: format!(
                "accelerometer on {} at ({}, {}, {}) along body-fixed ({})",
                model.bodies[s.body].name,
                s.point.x,
                s.point.y,
                s.point.z,
                vec_text(&s.axis, 3)
            ),
        })
        .collect();
    let n_sensors = scalars.len();
    scalars.extend(rig.excitation_channels(model));
    let friction_names: Vec<String> = mech
        .dofs
        .iter()
        .filter(|d| d.friction.is_some())
        .map(|d| model.joints[d.joint.unwrap()].name.clone())
        .collect();
    for n in &friction_names {
        for (q, unit, description) in [
            ("stuck", "1", "1 = stuck, 0 = sliding"),
            ("velocity", "m/s", "slider relative velocity"),
            ("force", "N", "friction force on the hub (estimated)"),
        ] {
            scalars.push(ScalarChannel {
                topic: format!("/friction/{n}/{q}"),
                unit: unit.into(),
                description: description.into(),
            });
        }
    }
    let frame_bodies = crate::scene::frame_bodies(model);
    let post_tyres = rig.posts();
    let frames = crate::scene::frames(model, &frame_bodies, &post_tyres);
    let m = magnification.factor;
    let strong = crate::scene::STRONG_FACTOR * m;
    let shaker = match &sc.rig {
        carvib_model::Rig::Shaker(s) => Some(s),
        _ => None,
    };
    let arrow_scale = shaker.map(|s| crate::scene::arrow_scale(s.rms));
    // The car, posts and rig at one magnification, each on that view's frames.
    let scene_at = |factor: f64, prefix: &str| {
        let mut shapes = crate::scene::on_frames(&car_shapes(model, &post_tyres), prefix);
        if let Some(label) = roof_label(model, view_pose.translation[2], factor) {
            shapes.push(label);
        }
        shapes.extend(rig.scene_shapes(factor, view_pose.translation[2]));
        if let Some(s) = shaker {
            shapes.extend(crate::scene::shaker_shapes(s));
        }
        shapes
    };
    let shapes = scene_at(m, crate::scene::MAGNIFIED);
    let mut arrows = Vec::new();
    if let (Some(s), Some(k)) = (shaker, arrow_scale) {
        let channel = scalars
            .iter()
            .position(|c| c.topic == "/excitation/shaker_force");
        let body = &model.bodies[s.body];
        for (topic, prefix) in [
            (
                crate::scene::FORCE_ARROW_TOPIC.to_string(),
                crate::scene::MAGNIFIED,
            ),
            (
                format!("{}_strong", crate::scene::FORCE_ARROW_TOPIC),
                crate::scene::STRONG,
            ),
        ] {
            let Some(channel) = channel else { break };
            let d = s.point - body.cog;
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
    let notes = |factor: f64| crate::scene::notes(&magnification, factor, arrow_scale);
    let extra_scenes = vec![carvib_record::ExtraScene {
        topic: crate::scene::STRONG_SCENE_TOPIC.into(),
        shapes: scene_at(strong, crate::scene::STRONG),
        metadata: notes(strong),
    }];
    let scene_metadata = notes(m);
    let mag_text = format!("{m}");
    let s = &model.simulation;
    let mut metadata = BTreeMap::new();
    metadata.insert(
        "carvib".to_string(),
        BTreeMap::from([
            ("version".to_string(), env!("CARGO_PKG_VERSION").to_string()),
            ("scenario".to_string(), sc.name.clone()),
            ("model".to_string(), model.name.clone()),
            ("rig".to_string(), rig.describe(model)),
            ("seed".to_string(), sc.seed.to_string()),
            ("dt_s".to_string(), s.dt.to_string()),
            ("substeps".to_string(), s.substeps.to_string()),
            ("sample_rate_hz".to_string(), s.sample_rate.to_string()),
            ("magnification".to_string(), mag_text.clone()),
            ("magnification_source".to_string(), magnification.describe()),
            (
                "integrator".to_string(),
                "rapier3d-f64 multibody, symplectic Euler (implicit spring damping compensated)"
                    .to_string(),
            ),
        ]),
    );
    metadata.insert(
        "carvib.sensors".to_string(),
        model
            .sensors
            .iter()
            .map(|s| {
                (
                    s.name.clone(),
                    format!(
                        "body={} point=[{}, {}, {}] axis=[{}] unit=m/s^2",
                        model.bodies[s.body].name,
                        s.point.x,
                        s.point.y,
                        s.point.z,
                        vec_text(&s.axis, 4)
                    ),
                )
            })
            .collect(),
    );
    metadata.insert(
        "carvib.scene".to_string(),
        model
            .source_texts
            .iter()
            .map(|(p, t)| (p.display().to_string(), t.clone()))
            .collect(),
    );
    let json = serde_json::to_string(settings).map_err(|e| Error::Invalid(e.to_string()))?;
    metadata.insert(
        ANALYSIS_METADATA.to_string(),
        BTreeMap::from([("settings".to_string(), json)]),
    );
    let mut attachments: Vec<Attachment> = model
        .source_texts
        .iter()
        .map(|(p, t)| Attachment {
            name: p.display().to_string(),
            media_type: "application/toml".into(),
            data: t.as_bytes().to_vec(),
        })
        .collect();
    let mut seen = std::collections::BTreeSet::new();
    for t in &model.tyres {
        if seen.insert(t.property_file.clone()) {
            let data =
                std::fs::read(&t.property_file).map_err(crate::error::io(&t.property_file))?;
            attachments.push(Attachment {
                name: t.property_file.display().to_string(),
                media_type: "text/plain".into(),
                data,
            });
        }
    }
    Ok(Layout {
        setup: RecordingSetup {
            scalars,
            frames,
            shapes,
            scene_metadata,
            extra_scenes,
            arrows,
            metadata,
            attachments,
            log_time_offset_ns: start_ns,
        },
        n_sensors,
        friction_names,
        frame_bodies,
        magnification,
        view_pose,
        post_tyres,
    })
}
