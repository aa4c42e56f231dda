//! `shapes.mcap` of `carvib compare`: the paired mode shapes, model and test side by side on
//! the compared sensors' design positions, animated one pair after the other (Foxglove).
use crate::correlation::Correlation;
use crate::Result;
use carvib_record::{
    FrameDef, FramePose, RecordingSetup, RecordingWriter, ScalarChannel, Shape, ShapeKind,
};
use carvib_signal::Complex64;
use std::collections::BTreeMap;
use std::f64::consts::PI;
use std::path::Path;

/// Seconds of log time per pair (3 cycles at [`CYCLES_PER_S`]).
pub const PAIR_SECONDS: f64 = 3.0;
/// The animation is slowed to this many cycles per second of log time (a 50 Hz mode at its
/// true rate is a blur in a viewer): the true frequencies are the `/shapes/f_*_hz` channels.
pub const CYCLES_PER_S: f64 = 1.0;
/// Poses per second of log time.
pub const FRAMES_PER_S: f64 = 25.0;
/// Displacement of the largest shape component, m.
pub const AMPLITUDE_M: f64 = 0.15;

/// The frame id of channel `name` on `side` ("model" or "test").
pub fn frame_id(side: &str, name: &str) -> String {
    format!("{side}/{name}")
}

/// Lateral offset of the test copy, m: the sensors' y extent plus 1 m.
pub fn test_offset_y(c: &Correlation) -> f64 {
    let ys = c.channel_geometry.iter().map(|g| g.position_m[1]);
    let (lo, hi) = ys.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), y| {
        (a.min(y), b.max(y))
    });
    (hi - lo).max(0.0) + 1.0
}

/// The test shape rotated in the complex plane onto the model shape (φ_t · e^{−i arg(φ_mᴴφ_t)}),
/// so that the two copies move in phase; a MAC does not see this rotation.
pub fn aligned(model: &[Complex64], test: &[Complex64]) -> Vec<Complex64> {
    let z: Complex64 = model.iter().zip(test).map(|(m, t)| m.conj() * t).sum();
    let r = if z.norm() > 0.0 {
        z.conj() / z.norm()
    } else {
        Complex64::new(1.0, 0.0)
    };
    test.iter().map(|t| t * r).collect()
}

fn shape(re: &[f64], im: &[f64]) -> Vec<Complex64> {
    re.iter()
        .zip(im)
        .map(|(&a, &b)| Complex64::new(a, b))
        .collect()
}

/// Whether `shapes.mcap` can be written: pairs and a scenario's sensor geometry.
pub fn has_shapes_recording(c: &Correlation) -> bool {
    !c.pairs.is_empty() && !c.channels.is_empty() && c.channel_geometry.len() == c.channels.len()
}

/// Writes `shapes.mcap` (see the module doc); `path` must be writable (checked by the caller).
pub fn write_shapes_recording(c: &Correlation, path: &Path, title: &str) -> Result<()> {
    let dy = test_offset_y(c);
    let sides = [
        ("model", [0.2, 0.45, 0.9, 1.0]),
        ("test", [0.95, 0.5, 0.1, 1.0]),
    ];
    let mut frames = Vec::new();
    let mut shapes = Vec::new();
    for (side, color) in sides {
        for n in &c.channels {
            let id = frame_id(side, n);
            frames.push(FrameDef::in_world(id.clone()));
            shapes.push(Shape {
                frame: id,
                kind: ShapeKind::Cuboid {
                    size: [0.08, 0.08, 0.08],
                },
                offset: [0.0; 3],
                rotation: [0.0, 0.0, 0.0, 1.0],
                color,
            });
        }
        let id = format!("{side}/label");
        frames.push(FrameDef::in_world(id.clone()));
        shapes.push(Shape {
            frame: id,
            kind: ShapeKind::Text {
                text: format!("{side} (fitted shapes)"),
                font_size: 16.0,
            },
            offset: [0.0; 3],
            rotation: [0.0, 0.0, 0.0, 1.0],
            color,
        });
    }
    let geo = &c.channel_geometry;
    let top = geo
        .iter()
        .map(|g| g.position_m[2])
        .fold(f64::NEG_INFINITY, f64::max);
    let mid = |k: usize| geo.iter().map(|g| g.position_m[k]).sum::<f64>() / geo.len() as f64;
    let label_at = |off: f64| [mid(0), mid(1) + off, top + 0.6];
    let scalars = ["pair", "f_test_hz", "f_model_hz", "mac"]
        .iter()
        .map(|q| ScalarChannel {
            topic: format!("/shapes/{q}"),
            unit: if q.ends_with("hz") { "Hz" } else { "1" }.into(),
            description: match *q {
                "pair" => "row of the validation table being animated (1-based)".into(),
                "mac" => "MAC of the pair".into(),
                _ => format!(
                    "true frequency of the {} mode of the pair",
                    &q[2..q.len() - 3]
                ),
            },
        })
        .collect();
    let mut info = BTreeMap::from([
        ("title".to_string(), title.to_string()),
        (
            "animation".to_string(),
            format!(
                "each pair {PAIR_SECONDS} s of log time in table order, slowed to {CYCLES_PER_S} cycle/s (true frequencies in /shapes/f_test_hz, /shapes/f_model_hz); largest shape component {AMPLITUDE_M} m along the sensor axis; test copy shifted by {dy:.3} m in y and rotated in phase onto the model shape"
            ),
        ),
        ("test_offset_y_m".to_string(), format!("{dy}")),
        ("amplitude_m".to_string(), format!("{AMPLITUDE_M}")),
        ("pair_seconds".to_string(), format!("{PAIR_SECONDS}")),
        ("cycles_per_s".to_string(), format!("{CYCLES_PER_S}")),
    ]);
    for (k, p) in c.pairs.iter().enumerate() {
        info.insert(
            format!("pair {}", k + 1),
            format!(
                "{} | test {:.3} Hz ({}) | model {:.3} Hz ({}) | MAC {:.3}",
                p.label, p.f_test_hz, p.estimator_test, p.f_model_hz, p.estimator_model, p.mac
            ),
        );
    }
    let setup = RecordingSetup {
        scalars,
        frames,
        shapes,
        scene_metadata: vec![(
            "shows".to_string(),
            "fitted mode shapes at the sensors (model blue, test orange), not the true motion amplitude".to_string(),
        )],
        metadata: BTreeMap::from([("carvib.shapes".to_string(), info)]),
        ..Default::default()
    };
    let mut w = RecordingWriter::create(path, &setup, true)?;
    let n = (PAIR_SECONDS * FRAMES_PER_S).round() as usize;
    let still = [0.0, 0.0, 0.0, 1.0];
    for (k, p) in c.pairs.iter().enumerate() {
        let tm = &c.model_modes[p.model];
        let tt = &c.test_modes[p.test];
        let phi_m = shape(&tm.shape_re, &tm.shape_im);
        let phi_t = aligned(&phi_m, &shape(&tt.shape_re, &tt.shape_im));
        for i in 0..n {
            let t = (k * n + i) as f64 / FRAMES_PER_S;
            let e = Complex64::from_polar(1.0, 2.0 * PI * CYCLES_PER_S * (i as f64 / FRAMES_PER_S));
            let mut poses = Vec::with_capacity(2 * geo.len() + 2);
            for (phi, off) in [(&phi_m, 0.0), (&phi_t, dy)] {
                for (g, v) in geo.iter().zip(phi.iter()) {
                    let d = AMPLITUDE_M * (v * e).re;
                    poses.push(FramePose {
                        translation: [
                            g.position_m[0] + d * g.axis[0],
                            g.position_m[1] + off + d * g.axis[1],
                            g.position_m[2] + d * g.axis[2],
                        ],
                        rotation: still,
                    });
                }
                poses.push(FramePose {
                    translation: label_at(off),
                    rotation: still,
                });
            }
            let t_ns = (t * 1e9).round() as u64;
            w.write_frames(t_ns, &poses)?;
            w.write_scalars(t_ns, &[(k + 1) as f64, p.f_test_hz, p.f_model_hz, p.mac])?;
        }
    }
    w.finish()?;
    Ok(())
}
