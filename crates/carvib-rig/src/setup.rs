//! What a run records: channels, 3D frames and shapes, metadata and attachments.
use crate::view::Magnification;
use crate::{Error, Result, Rig, RigDeclaration, RunOptions};
use carvib_analysis::{AnalysisSettings, ANALYSIS_METADATA};
use carvib_mech::Mechanism;
use carvib_model::Scenario;
use carvib_record::{Attachment, FramePose, RecordingSetup, ScalarChannel};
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

fn vec_text(v: &nalgebra::Vector3<f64>, p: usize) -> String {
    format!("{:.p$}, {:.p$}, {:.p$}", v.x, v.y, v.z)
}

/// The recorded scalar channels in a sample's order: accelerometers, the rig's declared
/// channels, stuck/velocity/force of every friction DOF; with the number of sensors and
/// the friction joints' names.
fn scalar_channels(
    model: &carvib_model::Model,
    mech: &Mechanism,
    decl: &RigDeclaration,
) -> (Vec<ScalarChannel>, usize, Vec<String>) {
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
    scalars.extend(decl.channels.iter().cloned());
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
    (scalars, n_sensors, friction_names)
}

/// The recording's metadata: the run, the sensors, the scene files and the analysis
/// settings.
fn metadata(
    sc: &Scenario,
    model: &carvib_model::Model,
    decl: &RigDeclaration,
    magnification: &Magnification,
    settings: &AnalysisSettings,
) -> Result<BTreeMap<String, BTreeMap<String, String>>> {
    let mag_text = format!("{}", magnification.factor);
    let s = &model.simulation;
    let mut metadata = BTreeMap::new();
    metadata.insert(
        "carvib".to_string(),
        BTreeMap::from([
            ("version".to_string(), env!("CARGO_PKG_VERSION").to_string()),
            ("scenario".to_string(), sc.name.clone()),
            ("model".to_string(), model.name.clone()),
            ("rig".to_string(), decl.description.clone()),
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
    let json = serde_json::to_string(settings).map_err(|cause| Error::Json {
        what: "the analysis settings",
        cause,
    })?;
    metadata.insert(
        ANALYSIS_METADATA.to_string(),
        BTreeMap::from([("settings".to_string(), json)]),
    );
    Ok(metadata)
}

/// The scene files and the tyres' property files, attached to the recording.
fn attachments(model: &carvib_model::Model) -> Result<Vec<Attachment>> {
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
    Ok(attachments)
}

pub(crate) fn layout(
    sc: &Scenario,
    mech: &Mechanism,
    rig: &dyn Rig,
    decl: &RigDeclaration,
    settings: &AnalysisSettings,
    opts: &RunOptions,
) -> Result<Layout> {
    let model = &mech.model;
    let magnification = crate::view::choose_magnification(sc, mech, rig, opts.magnification)?;
    let view_pose = crate::view::view_pose(model);
    let start_ns = opts.start_time_ns.unwrap_or_else(carvib_record::now_ns);
    let (scalars, n_sensors, friction_names) = scalar_channels(model, mech, decl);
    let frame_bodies = crate::scene::frame_bodies(model);
    let post_tyres = decl.posts.clone();
    let scene = crate::scene::scene(sc, rig, &magnification, view_pose, &post_tyres, &scalars);
    let frames = crate::scene::frames(
        model,
        &frame_bodies,
        &post_tyres,
        decl.travel_speed_mps != 0.0,
    );
    let metadata = metadata(sc, model, decl, &magnification, settings)?;
    let attachments = attachments(model)?;
    Ok(Layout {
        setup: RecordingSetup {
            scalars,
            frames,
            shapes: scene.shapes,
            scene_metadata: scene.metadata,
            extra_scenes: scene.extra,
            arrows: scene.arrows,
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
