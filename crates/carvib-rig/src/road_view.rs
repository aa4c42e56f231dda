//! The drive's road in the 3D view, fixed in `world`: each front track's effective road (the
//! height the tyre reads, after enveloping) as a triangle strip at the magnified height, the
//! obstacle part of it in the rig colour with a label, a flat road base between the tracks,
//! and distance markers (a white stripe and a text) every 10 m or more.
//!
//! The strip follows the effective height sampled every 1 cm, simplified (Douglas–Peucker)
//! until it deviates from the samples by at most [`TOLERANCE_M`] on screen (doubled until a
//! track has at most [`MAX_POINTS`] points: a long random road is drawn coarser, and says so
//! in the label below it). Coordinates are rounded to 0.1 mm.
use crate::drive::DriveRig;
use carvib_record::{Shape, ShapeKind};

/// Largest on-screen (magnified) height error of the drawn road [m], before coarsening.
pub const TOLERANCE_M: f64 = 0.002;
/// Most points of one track's strip.
pub const MAX_POINTS: usize = 600;
/// Width of a drawn track [m].
const TRACK_WIDTH: f64 = 0.4;

/// The road shapes at `magnification` on the ground at `ground_z`.
pub(crate) fn road_shapes(rig: &DriveRig, magnification: f64, ground_z: f64) -> Vec<Shape> {
    let d = rig.test();
    let model = &rig.mechanism().model;
    let (_, front, _) = carvib_model::axles(model);
    let len = d.speed_mps * d.duration_s + 10.0;
    let x_front = rig.road_x0(front[0]);
    let width = front
        .iter()
        .map(|&t| model.bodies[model.tyres[t].wheel].cog.y.abs())
        .fold(0.0, f64::max)
        * 2.0
        + 0.6;
    let g = rig.level() * magnification;
    let mut shapes = vec![mesh(
        &[(-5.0, -0.004), (len, -0.004)],
        x_front,
        (0.0, width),
        ground_z,
        [0.62, 0.62, 0.6, 1.0],
    )];
    let mut worst_tol = TOLERANCE_M;
    let mut obstacle: Option<(f64, f64)> = None;
    for &t in &front {
        let y = model.bodies[model.tyres[t].wheel].cog.y;
        let ds = (len / 200_000.0).max(0.01);
        let n = ((len + 5.0) / ds).ceil() as usize;
        let samples: Vec<(f64, f64)> = (0..=n)
            .map(|i| {
                let s = -5.0 + i as f64 * ds;
                (s, g * rig.road_height(t, s))
            })
            .collect();
        let (kept, tol) = simplify(&samples);
        worst_tol = worst_tol.max(tol);
        let peak = samples.iter().fold(0.0f64, |a, p| a.max(p.1.abs()));
        // The obstacle: where the road stands out by more than a tenth of its peak.
        let is_obstacle = matches!(d.road, carvib_model::DriveRoad::Obstacle { .. });
        let (mut plain, mut raised) = (Vec::new(), Vec::new());
        for w in kept.windows(2) {
            let high = is_obstacle && w[0].1.abs().max(w[1].1.abs()) > 0.1 * peak && peak > 0.0;
            let into = if high { &mut raised } else { &mut plain };
            into.push([w[0], w[1]]);
        }
        let strip = |segs: &[[(f64, f64); 2]], color| {
            segments_mesh(segs, x_front, (y, TRACK_WIDTH), ground_z, color)
        };
        shapes.push(strip(&plain, [0.3, 0.3, 0.33, 1.0]));
        if !raised.is_empty() {
            shapes.push(strip(&raised, crate::scene::RIG_COLOR));
            let top = samples
                .iter()
                .max_by(|a, b| a.1.abs().total_cmp(&b.1.abs()))
                .copied()
                .unwrap_or_default();
            obstacle.get_or_insert(top);
        }
    }
    if let Some((s, z)) = obstacle {
        shapes.push(text(
            [x_front - s, -0.5 * width - 0.3, ground_z + z + 0.3],
            format!(
                "obstacle: effective height {:.1} mm, drawn ×{magnification}",
                z.abs() / g * 1e3
            ),
            [0.85, 0.4, 0.0, 1.0],
        ));
    }
    if worst_tol > TOLERANCE_M {
        shapes.push(text(
            [x_front, -0.5 * width - 0.6, ground_z + 0.05],
            format!(
                "road drawn to ±{:.0} mm on screen (long road: at most {MAX_POINTS} points a track)",
                worst_tol * 1e3
            ),
            [0.2, 0.2, 0.2, 1.0],
        ));
    }
    let spacing = 10.0 * (len / 200.0).ceil().max(1.0);
    let mut s = 0.0;
    while s < len {
        shapes.push(Shape {
            frame: "world".into(),
            kind: ShapeKind::Cuboid {
                size: [0.15, width, 0.006],
            },
            offset: [round(x_front - s), 0.0, round(ground_z)],
            rotation: [0.0, 0.0, 0.0, 1.0],
            color: [0.97, 0.97, 0.97, 1.0],
        });
        shapes.push(text(
            [x_front - s, 0.5 * width + 0.3, ground_z + 0.05],
            format!("{s:.0} m"),
            [0.1, 0.1, 0.1, 1.0],
        ));
        s += spacing;
    }
    shapes
}

fn round(v: f64) -> f64 {
    (v * 1e4).round() / 1e4
}

fn text(at: [f64; 3], text: String, color: [f64; 4]) -> Shape {
    Shape {
        frame: "world".into(),
        kind: ShapeKind::Text {
            text,
            font_size: 13.0,
        },
        offset: at.map(round),
        rotation: [0.0, 0.0, 0.0, 1.0],
        color,
    }
}

/// A strip along the road through the (road distance, height) points `line`, centred on
/// `y` with `width`.
fn mesh(
    line: &[(f64, f64)],
    x_front: f64,
    (y, width): (f64, f64),
    ground_z: f64,
    color: [f64; 4],
) -> Shape {
    let segs: Vec<[(f64, f64); 2]> = line.windows(2).map(|w| [w[0], w[1]]).collect();
    segments_mesh(&segs, x_front, (y, width), ground_z, color)
}

/// A strip of quads, one per segment (shared vertices where segments meet).
fn segments_mesh(
    segs: &[[(f64, f64); 2]],
    x_front: f64,
    (y, width): (f64, f64),
    ground_z: f64,
    color: [f64; 4],
) -> Shape {
    let (mut points, mut indices) = (Vec::<[f64; 3]>::new(), Vec::<u32>::new());
    let mut last: Option<(f64, f64)> = None;
    let pair = |points: &mut Vec<[f64; 3]>, p: (f64, f64)| {
        let (x, z) = (round(x_front - p.0), round(ground_z + p.1));
        points.push([x, round(y - 0.5 * width), z]);
        points.push([x, round(y + 0.5 * width), z]);
        points.len() as u32 - 2
    };
    for [a, b] in segs {
        let i = match last {
            Some(l) if l == *a => points.len() as u32 - 2,
            _ => pair(&mut points, *a),
        };
        let j = pair(&mut points, *b);
        // Counter-clockwise seen from above (x falls along the road, y to the right).
        indices.extend([i, i + 1, j, i + 1, j + 1, j]);
        last = Some(*b);
    }
    Shape {
        frame: "world".into(),
        kind: ShapeKind::Mesh { points, indices },
        offset: [0.0; 3],
        rotation: [0.0, 0.0, 0.0, 1.0],
        color,
    }
}

/// The samples kept by Douglas–Peucker at [`TOLERANCE_M`], the tolerance doubled until at
/// most [`MAX_POINTS`] are kept; and the tolerance used.
pub(crate) fn simplify(samples: &[(f64, f64)]) -> (Vec<(f64, f64)>, f64) {
    let mut tol = TOLERANCE_M;
    loop {
        let kept = douglas_peucker(samples, tol);
        if kept.len() <= MAX_POINTS || tol > 10.0 {
            return (kept, tol);
        }
        tol *= 2.0;
    }
}

/// Douglas–Peucker on a function z(s): the vertical distance to the chord decides.
fn douglas_peucker(p: &[(f64, f64)], tol: f64) -> Vec<(f64, f64)> {
    if p.len() < 3 {
        return p.to_vec();
    }
    let mut keep = vec![false; p.len()];
    keep[0] = true;
    keep[p.len() - 1] = true;
    let mut stack = vec![(0, p.len() - 1)];
    while let Some((a, b)) = stack.pop() {
        let (s0, z0) = p[a];
        let (s1, z1) = p[b];
        let (mut worst, mut at) = (0.0, a);
        for (i, &(s, z)) in p.iter().enumerate().take(b).skip(a + 1) {
            let chord = z0 + (z1 - z0) * (s - s0) / (s1 - s0);
            let e = (z - chord).abs();
            if e > worst {
                (worst, at) = (e, i);
            }
        }
        if worst > tol {
            keep[at] = true;
            stack.push((a, at));
            stack.push((at, b));
        }
    }
    p.iter()
        .zip(&keep)
        .filter(|(_, &k)| k)
        .map(|(q, _)| *q)
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every sample within the tolerance of the simplified line; a flat road with one bump
    /// keeps a handful of points.
    #[test]
    fn simplified_road_stays_within_tolerance() {
        let bump = |s: f64| 0.05 * (-((s - 16.0) / 0.05).powi(2)).exp();
        let samples: Vec<(f64, f64)> = (0..4000)
            .map(|i| i as f64 * 0.01)
            .map(|s| (s, bump(s)))
            .collect();
        let (kept, tol) = simplify(&samples);
        assert_eq!(tol, TOLERANCE_M);
        assert!(kept.len() < 30, "{} points", kept.len());
        for &(s, z) in &samples {
            let k = kept.partition_point(|p| p.0 <= s).clamp(1, kept.len() - 1);
            let (a, b) = (kept[k - 1], kept[k]);
            let line = a.1 + (b.1 - a.1) * (s - a.0) / (b.0 - a.0);
            assert!((z - line).abs() <= tol + 1e-15, "at {s}: {z} vs {line}");
        }
        // Noise: coarsened to the point cap.
        let noisy: Vec<(f64, f64)> = (0..20000)
            .map(|i| (i as f64 * 0.01, 0.01 * ((i * 7919 % 1000) as f64 / 1000.0)))
            .collect();
        let (kept, tol) = simplify(&noisy);
        assert!(kept.len() <= MAX_POINTS && tol > TOLERANCE_M);
    }
}
