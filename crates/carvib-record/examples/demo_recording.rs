//! Writes a synthetic carvib recording: a fake car (three body boxes, engine, windscreen and
//! four wheel cylinders) bouncing on sines, with accelerometer and excitation channels.
//!
//!     cargo run -p carvib-record --example demo_recording -- recordings/demo/recording.mcap \
//!         [--seconds 10] [--rate 1000] [--overwrite] [--noise CHANNELS]
//!
//! `--noise N`: N more accelerometer channels of pseudo-random noise (as incompressible as a
//! simulation's samples), to measure sizes and viewer load times of long runs.
use std::collections::BTreeMap;
use std::f64::consts::TAU;
use std::path::PathBuf;

use carvib_record::*;

const BODIES: [(&str, [f64; 3]); 5] = [
    ("front_body", [-0.141, 0.0, 0.52]),
    ("middle_body", [1.223, 0.0, 0.52]),
    ("rear_body", [2.586, 0.0, 0.52]),
    ("engine", [0.20, 0.0, 0.52]),
    ("windscreen", [0.766, 0.0, 1.019]),
];
const WHEELS: [(&str, [f64; 3]); 4] = [
    ("wheel_fr", [0.0, 0.737, 0.319]),
    ("wheel_fl", [0.0, -0.737, 0.319]),
    ("wheel_rr", [2.495, 0.762, 0.319]),
    ("wheel_rl", [2.495, -0.762, 0.319]),
];
pub const ACCELS: [&str; 6] = [
    "body_front_right",
    "body_front_left",
    "body_rear_right",
    "body_rear_left",
    "engine_front_left",
    "windscreen_top",
];

fn setup(seconds: f64, rate: f64, noise: usize) -> RecordingSetup {
    let mut scalars: Vec<ScalarChannel> = ACCELS
        .iter()
        .map(|a| ScalarChannel {
            topic: format!("/accel/{a}"),
            unit: "m/s^2".into(),
            description: format!("{a}, z (synthetic)"),
        })
        .collect();
    scalars.extend((0..noise).map(|i| ScalarChannel {
        topic: format!("/accel/noise_{i:02}"),
        unit: "m/s^2".into(),
        description: "pseudo-random noise".into(),
    }));
    scalars.push(ScalarChannel {
        topic: "/excitation/shaker_force".into(),
        unit: "N".into(),
        description: "shaker force, +z".into(),
    });
    scalars.push(ScalarChannel {
        topic: "/friction/strut_fr/stuck".into(),
        unit: "1".into(),
        description: "1 while the FR strut sticks".into(),
    });
    let frames = BODIES
        .iter()
        .chain(&WHEELS)
        .map(|(id, _)| FrameDef::in_world(id.to_string()))
        .collect();
    let grey = [0.6, 0.62, 0.66, 0.55];
    let mut shapes: Vec<Shape> = BODIES[..3]
        .iter()
        .map(|(id, _)| Shape {
            frame: id.to_string(),
            kind: ShapeKind::Cuboid {
                size: [1.364, 1.781, 0.69],
            },
            offset: [0.0; 3],
            rotation: [0.0, 0.0, 0.0, 1.0],
            color: grey,
        })
        .collect();
    shapes.push(Shape {
        frame: "engine".into(),
        kind: ShapeKind::Cuboid {
            size: [0.65, 0.45, 0.45],
        },
        offset: [0.0; 3],
        rotation: [0.0, 0.0, 0.0, 1.0],
        color: [0.8, 0.3, 0.2, 1.0],
    });
    shapes.push(Shape {
        frame: "windscreen".into(),
        kind: ShapeKind::Cuboid {
            size: [0.05, 1.3, 0.6],
        },
        offset: [0.0; 3],
        rotation: [0.0, 0.0, 0.0, 1.0],
        color: [0.3, 0.6, 0.9, 0.6],
    });
    for (id, _) in WHEELS {
        shapes.push(Shape {
            frame: id.into(),
            kind: ShapeKind::Cylinder {
                diameter: 0.632,
                width: 0.205,
            },
            offset: [0.0; 3],
            rotation: [0.0, 0.0, 0.0, 1.0],
            color: [0.1, 0.1, 0.1, 1.0],
        });
    }
    let metadata = BTreeMap::from([
        (
            "carvib".to_string(),
            BTreeMap::from([
                ("version".to_string(), env!("CARGO_PKG_VERSION").to_string()),
                ("scene".to_string(), "demo (synthetic)".to_string()),
            ]),
        ),
        (
            "run".to_string(),
            BTreeMap::from([
                ("duration_s".to_string(), seconds.to_string()),
                ("sample_rate_hz".to_string(), rate.to_string()),
                ("seed".to_string(), "0".to_string()),
            ]),
        ),
    ]);
    let attachments = vec![Attachment {
        name: "scene.toml".into(),
        media_type: "application/toml".into(),
        data: b"# synthetic demo scene\n".to_vec(),
    }];
    RecordingSetup {
        scalars,
        frames,
        shapes,
        metadata,
        attachments,
        ..Default::default()
    }
}

/// Body vertical motion [m] of frame `i` at time `t` (magnified for viewing).
fn heave(i: usize, t: f64) -> f64 {
    0.05 * (TAU * (0.7 + 0.15 * i as f64) * t + i as f64).sin()
}

fn main() -> std::result::Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let mut out = PathBuf::from("recordings/demo/recording.mcap");
    let (mut seconds, mut rate, mut overwrite, mut noise) = (10.0, 1000.0, false, 0usize);
    while let Some(a) = args.next() {
        match a.as_str() {
            "--seconds" => seconds = args.next().ok_or("--seconds N")?.parse()?,
            "--rate" => rate = args.next().ok_or("--rate HZ")?.parse()?,
            "--overwrite" => overwrite = true,
            "--noise" => noise = args.next().ok_or("--noise CHANNELS")?.parse()?,
            p => out = PathBuf::from(p),
        }
    }
    let setup = setup(seconds, rate, noise);
    let mut rng = 0x2545_f491_4f6c_dd1du64;
    let mut w = RecordingWriter::create(&out, &setup, overwrite)?;
    let n = (seconds * rate).round() as u64;
    let frame_every = (rate / 100.0).round().max(1.0) as u64; // 100 Hz poses, as the runner
    let nframes = BODIES.len() + WHEELS.len();
    let mut vals = vec![0.0; setup.scalars.len()];
    let mut poses = vec![
        FramePose {
            translation: [0.0; 3],
            rotation: [0.0, 0.0, 0.0, 1.0]
        };
        nframes
    ];
    for k in 0..n {
        let t_ns = k * 1_000_000_000 / rate as u64;
        let t = t_ns as f64 * 1e-9;
        for (i, v) in vals.iter_mut().take(ACCELS.len()).enumerate() {
            let f = 8.0 + 3.0 * i as f64;
            *v = (1.0 + 0.2 * i as f64) * (TAU * f * t).sin();
        }
        for v in vals.iter_mut().skip(ACCELS.len()).take(noise) {
            // xorshift64: uniform in [-1, 1), full 52-bit mantissas
            rng ^= rng << 13;
            rng ^= rng >> 7;
            rng ^= rng << 17;
            *v = (rng >> 11) as f64 / (1u64 << 52) as f64 - 1.0;
        }
        vals[ACCELS.len() + noise] = 49.0 * (TAU * 17.0 * t).sin();
        vals[ACCELS.len() + noise + 1] = if (t % 2.0) < 1.0 { 1.0 } else { 0.0 };
        w.write_scalars(t_ns, &vals)?;
        if k % frame_every == 0 {
            for (i, (_, p0)) in BODIES.iter().chain(&WHEELS).enumerate() {
                let pitch = 0.02 * (TAU * 0.9 * t + i as f64).sin();
                poses[i] = FramePose {
                    translation: [
                        p0[0],
                        p0[1],
                        p0[2] + heave(i.min(4), t) * if i >= 5 { 0.5 } else { 1.0 },
                    ],
                    rotation: [0.0, (pitch / 2.0).sin(), 0.0, (pitch / 2.0).cos()],
                };
            }
            w.write_frames(t_ns, &poses)?;
        }
    }
    let path = w.finish()?;
    println!("wrote {}", path.display());
    Ok(())
}
