//! The 3D view of a recording: how much the motion is magnified and the world-aligned frame
//! the camera follows (the scene's frames and shapes: `scene.rs`; the Foxglove layout:
//! `layout.rs`).
//!
//! **Magnification** (docs/recording.md): the poses are streamed while the run goes, so the
//! factor is fixed before the first step, from the linear model driven by the rig's own,
//! prepared excitation: the linearisation about the static equilibrium (friction as in the
//! scenario's analysis) is discretised exactly for the run's step (zero-order hold, as the
//! simulation holds its inputs), driven by the inputs the rig will apply, step by step, and
//! the largest rotation and CoG displacement of every drawn body over the run are taken.
//! The factor puts the larger of the two at [`TARGET_ROTATION_DEG`] or
//! [`TARGET_DISPLACEMENT_M`], rounded down to one significant digit, at least 1.
pub use crate::layout::{foxglove_layout, recording_frames, write_layout, Grid, LAYOUT_FILE};
use crate::{Result, Rig};
use carvib_mech::Mechanism;
use carvib_model::{Model, Scenario, Shape};
use carvib_record::FramePose;
use nalgebra::{DMatrix, DVector, UnitQuaternion, Vector3};

/// Frame at the car, level with the ground and parallel to `world`: the camera follows it,
/// so the ground stays level whatever the body does and whenever the file is opened.
pub const VIEW_FRAME: &str = "view";
/// Largest displayed rotation of a body the automatic factor aims at [deg]: on a 4.4 m
/// car, its ends move 0.19 m (16 px in a 600 px high 3D panel at the layout's camera,
/// 8.5 m away with a 45° field of view: 85 px/m).
pub const TARGET_ROTATION_DEG: f64 = 5.0;
/// Largest displayed CoG displacement the automatic factor aims at [m] (13 px there).
pub const TARGET_DISPLACEMENT_M: f64 = 0.15;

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
