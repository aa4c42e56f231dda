//! Results of a drive from its recording: the steady rolling state per tyre checked
//! against the tyre's own Magic Formula, the heading drift, and for an obstacle the
//! wheel-centre force response (`drive.json`, `drive.md` section, `obstacle.svg/png`).
use crate::drive::{DriveRig, AERO, PER_TYRE, VEHICLE};
use crate::{Error, Result};
use carvib_analysis::check_writable;
use carvib_model::DriveRoad;
use serde::Serialize;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// Steady state of one tyre (means over the steady window).
#[derive(Debug, Clone, Serialize)]
pub struct TyreSteady {
    pub tyre: String,
    pub driven: bool,
    pub fz_n: f64,
    pub fx_n: f64,
    pub my_nm: f64,
    pub loaded_radius_m: f64,
    pub kappa: f64,
    /// Fx the wheel must carry: a free-rolling wheel its rolling resistance My/R_l
    /// (moment balance about its bearing), a driven one its share of the other wheels'
    /// resistance and of the aerodynamic drag (Σ Fx = drag).
    pub fx_required_n: f64,
    /// κ at which the tyre's steady Magic Formula gives `fx_required_n` at `fz_n`.
    pub kappa_mf: Option<f64>,
}

/// The wheel-centre force response to an obstacle, per tyre.
#[derive(Debug, Clone, Serialize)]
pub struct ObstacleResponse {
    pub tyre: String,
    /// Vertical load before the obstacle and its extremes over the passage [N].
    pub fz_before_n: f64,
    pub fz_max_n: f64,
    pub fz_min_n: f64,
    /// Longitudinal wheel-centre force extremes (forward +) [N].
    pub fx_max_n: f64,
    pub fx_min_n: f64,
    /// Largest |Fz − before| over the last 0.5 s of the run [N] (the ringing has died out).
    pub fz_tail_n: f64,
}

#[derive(Debug, Clone, Serialize)]
pub struct DriveSummary {
    pub speed_target_mps: f64,
    pub speed_mean_mps: f64,
    pub speed_min_mps: f64,
    pub speed_max_mps: f64,
    pub drive_torque_mean_nm: f64,
    /// Largest |y| and |yaw| of the root body over the run [m, rad].
    pub max_lateral_m: f64,
    pub max_yaw_rad: f64,
    /// Window of the steady means [s].
    pub steady_window_s: [f64; 2],
    pub tyres: Vec<TyreSteady>,
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub obstacle: Vec<ObstacleResponse>,
    /// Air forces over the steady window (`[drive.aero]`); absent without them.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub aero: Option<AeroSteady>,
}

/// Means of the air forces over the steady window [N].
#[derive(Debug, Clone, Serialize)]
pub struct AeroSteady {
    pub drag_n: f64,
    pub lift_front_n: f64,
    pub lift_rear_n: f64,
    /// Drag power at the mean speed [W].
    pub drag_power_w: f64,
}

pub(crate) fn write(
    rig: &DriveRig,
    recording: &Path,
    out_dir: &Path,
    overwrite: bool,
) -> Result<(Vec<PathBuf>, String)> {
    let (summary, traces) = summarise(rig, recording)?;
    let mut paths = vec![out_dir.join("drive.json")];
    if !traces.is_empty() {
        paths.push(out_dir.join("obstacle.svg"));
        paths.push(out_dir.join("obstacle.png"));
    }
    check_writable(&paths, overwrite)?;
    let json = serde_json::to_string_pretty(&summary).map_err(|e| Error::Invalid(e.to_string()))?;
    std::fs::write(&paths[0], json).map_err(crate::error::io(&paths[0]))?;
    if !traces.is_empty() {
        let names = rig.tyre_names();
        let panel = |label: &str, k: usize| carvib_plot::TimePanel {
            y_label: label.into(),
            series: traces
                .iter()
                .enumerate()
                .map(|(t, tr)| (names[t].clone(), tr[k].clone()))
                .collect(),
        };
        let panels = [
            panel("wheel-centre vertical force [N]", 0),
            panel("wheel-centre longitudinal force, forward + [N]", 1),
        ];
        let title = format!(
            "{} at {:.0} km/h",
            obstacle_text(rig),
            3.6 * rig.test().speed_mps
        );
        for p in &paths[1..] {
            carvib_plot::plot_time(p, &title, &panels)
                .map_err(|e| Error::Invalid(format!("{}: {e}", p.display())))?;
        }
    }
    Ok((paths, markdown(rig, &summary)))
}

fn obstacle_text(rig: &DriveRig) -> String {
    match &rig.test().road {
        DriveRoad::Obstacle { obstacle, at_m, .. } => {
            format!("{}, {at_m} m ahead", crate::drive::obstacle_name(obstacle))
        }
        _ => String::new(),
    }
}

/// Per tyre: (vertical, longitudinal) wheel-centre force traces around the obstacle.
type Traces = Vec<[Vec<(f64, f64)>; 2]>;

fn summarise(rig: &DriveRig, recording: &Path) -> Result<(DriveSummary, Traces)> {
    let names = rig.tyre_names();
    let mut topics: Vec<String> = VEHICLE.iter().map(|v| format!("/drive/{}", v.0)).collect();
    for n in names {
        topics.extend(PER_TYRE.iter().map(|c| format!("/tyre/{n}/{}", c.0)));
    }
    let has_aero = rig.test().aero.is_some();
    if has_aero {
        topics.extend(AERO.iter().map(|c| format!("/drive/{}", c.0)));
    }
    let refs: Vec<&str> = topics.iter().map(|s| s.as_str()).collect();
    let mut rows = carvib_record::stream_recording(recording, Some(&refs))?.rows();
    let n = topics.len();
    let (mut t, mut v) = (vec![0.0; n], vec![0.0; n]);
    let d = rig.test();
    let settle = rig.settle_s();
    // Recorded blocks: [start, end) [s]; the steady window starts a settling time into each.
    let dt = rig.mechanism().model.simulation.dt;
    let records = crate::rig::records_of(crate::Rig::blocks(rig), dt);
    let wheelbase = {
        let m = &rig.mechanism().model;
        let (_, f, r) = carvib_model::axles(m);
        let x = |t: usize| m.bodies[m.tyres[t].wheel].cog.x;
        x(r[0]) - x(f[0])
    };
    // Obstacle: steady before the front axle reaches it; the trace from 0.3 s before to
    // 1.5 s after the rear axle left it.
    let obstacle = match &d.road {
        DriveRoad::Obstacle { at_m, .. } => Some(at_m / d.speed_mps),
        _ => None,
    };
    let steady_end = obstacle.map_or(f64::INFINITY, |a| a - 0.3);
    let trace_win = obstacle.map(|a| [a - 0.3, a + wheelbase / d.speed_mps + 1.5]);
    let end = records.last().map_or(0.0, |r| r[1]);
    let nt = names.len();
    let mut sum = vec![[0.0; 5]; nt];
    let (mut count, mut speed_sum, mut torque_sum) = (0.0f64, 0.0, 0.0);
    let mut air_sum = [0.0; 3];
    let (mut vmin, mut vmax, mut lat, mut yaw) = (f64::INFINITY, f64::NEG_INFINITY, 0.0f64, 0.0f64);
    let mut traces: Traces =
        vec![[Vec::new(), Vec::new()]; if obstacle.is_some() { nt } else { 0 }];
    let mut extremes = vec![
        [
            f64::NEG_INFINITY,
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::INFINITY,
            0.0
        ];
        nt
    ];
    let per = PER_TYRE.len();
    let nv = VEHICLE.len();
    while rows.next_row(&mut t, &mut v)? {
        let time = t[0];
        lat = lat.max(v[2].abs());
        yaw = yaw.max(v[3].abs());
        let steady =
            time < steady_end && records.iter().any(|r| time >= r[0] + settle && time < r[1]);
        if steady {
            count += 1.0;
            speed_sum += v[0];
            torque_sum += v[1];
            vmin = vmin.min(v[0]);
            vmax = vmax.max(v[0]);
            for (ti, s) in sum.iter_mut().enumerate() {
                let b = nv + ti * per;
                // fz, fx, kappa, my, loaded radius
                for (x, k) in s.iter_mut().zip([1, 2, 3, 6, 7]) {
                    *x += v[b + k];
                }
            }
            if has_aero {
                let a = nv + nt * per;
                for (x, k) in air_sum.iter_mut().zip(0..3) {
                    *x += v[a + k];
                }
            }
        }
        if let Some([a, b]) = trace_win {
            for ti in 0..nt {
                let base = nv + ti * per;
                let (fl, fv) = (v[base + 4], v[base + 5]);
                if time >= a && time <= b {
                    traces[ti][0].push((time, fv));
                    traces[ti][1].push((time, fl));
                    let e = &mut extremes[ti];
                    e[0] = e[0].max(fv);
                    e[1] = e[1].min(fv);
                    e[2] = e[2].max(fl);
                    e[3] = e[3].min(fl);
                }
            }
        }
        if obstacle.is_some() && time >= end - 0.5 {
            for (ti, e) in extremes.iter_mut().enumerate() {
                let fz = v[nv + ti * per + 1];
                let before = sum[ti][0] / count.max(1.0);
                e[4] = f64::max(e[4], (fz - before).abs());
            }
        }
    }
    if count < 1.0 {
        return Err(Error::Invalid(format!(
            "{}: no steady samples after the {settle} s settling time{}",
            recording.display(),
            if obstacle.is_some() {
                " and before the obstacle"
            } else {
                ""
            }
        )));
    }
    let mech = rig.mechanism();
    let means: Vec<[f64; 5]> = sum.iter().map(|s| s.map(|x| x / count)).collect();
    let driven = rig.driven_tyres();
    // Free-rolling wheels: −R_l·Fx + My = 0 about the bearing.
    let resistance: f64 = (0..nt)
        .filter(|t| !driven.contains(t))
        .map(|t| means[t][3] / means[t][4])
        .sum();
    let air = air_sum.map(|x| x / count);
    let drag = if has_aero { air[0] } else { 0.0 };
    let tyres = (0..nt)
        .map(|ti| {
            let [fz, fx, kappa, my, rl] = means[ti];
            let is_driven = driven.contains(&ti);
            let need = if is_driven {
                (drag - resistance) / driven.len() as f64
            } else {
                my / rl
            };
            TyreSteady {
                tyre: names[ti].clone(),
                driven: is_driven,
                fz_n: fz,
                fx_n: fx,
                my_nm: my,
                loaded_radius_m: rl,
                kappa,
                fx_required_n: need,
                kappa_mf: mech.tyres[ti]
                    .model
                    .slip_for_fx(fz, need, d.speed_mps, 0.05),
            }
        })
        .collect();
    let obstacle_rows = if obstacle.is_some() {
        (0..nt)
            .map(|ti| {
                let e = extremes[ti];
                ObstacleResponse {
                    tyre: names[ti].clone(),
                    fz_before_n: means[ti][0],
                    fz_max_n: e[0],
                    fz_min_n: e[1],
                    fx_max_n: e[2],
                    fx_min_n: e[3],
                    fz_tail_n: e[4],
                }
            })
            .collect()
    } else {
        Vec::new()
    };
    let first = records.first().map_or(0.0, |r| r[0] + settle);
    Ok((
        DriveSummary {
            speed_target_mps: d.speed_mps,
            speed_mean_mps: speed_sum / count,
            speed_min_mps: vmin,
            speed_max_mps: vmax,
            drive_torque_mean_nm: torque_sum / count,
            max_lateral_m: lat,
            max_yaw_rad: yaw,
            steady_window_s: [first, steady_end.min(end)],
            tyres,
            obstacle: obstacle_rows,
            aero: has_aero.then(|| AeroSteady {
                drag_n: air[0],
                lift_front_n: air[1],
                lift_rear_n: air[2],
                drag_power_w: air[0] * speed_sum / count,
            }),
        },
        traces,
    ))
}

fn markdown(rig: &DriveRig, s: &DriveSummary) -> String {
    let mut m = String::from("\n## Driving\n\n");
    let _ = writeln!(
        m,
        "Speed {:.3} m/s target, {:.3} m/s mean ({:.3}–{:.3}) over {:.1}–{:.1} s; mean drive torque {:.1} Nm. Heading drift: |y| ≤ {:.2e} m, |yaw| ≤ {:.2e} rad over the run (no steering DOF: the wheels stay straight). Data: `drive.json`; tyre channels `/tyre/<tyre>/...` in the recording.\n",
        s.speed_target_mps,
        s.speed_mean_mps,
        s.speed_min_mps,
        s.speed_max_mps,
        s.steady_window_s[0],
        s.steady_window_s[1],
        s.drive_torque_mean_nm,
        s.max_lateral_m,
        s.max_yaw_rad
    );
    let drag_note = match &s.aero {
        Some(a) => {
            let _ = writeln!(
                m,
                "Air forces (steady means): drag {:.1} N ({:.2} kW), lift {:+.1} N front, {:+.1} N rear.\n",
                a.drag_n,
                1e-3 * a.drag_power_w,
                a.lift_front_n,
                a.lift_rear_n
            );
            "and of the aerodynamic drag"
        }
        None => "(no air forces in this drive)",
    };
    let _ = write!(m, "Steady rolling per tyre against the tyre's own steady Magic Formula: a free-rolling wheel carries its rolling resistance My/R_l (moment balance about the bearing), a driven wheel its share of the others' {drag_note}; κ MF is the slip at which the tyre's Fx(κ) gives that force.\n\n");
    m += "| tyre | driven | Fz [N] | Fx [N] | My [Nm] | R_l [m] | κ | Fx required [N] | κ MF | Δκ |\n|---|---|---|---|---|---|---|---|---|---|\n";
    for t in &s.tyres {
        let (kmf, dk) = match t.kappa_mf {
            Some(k) => (
                format!("{k:+.3e}"),
                format!("{:+.2} %", 100.0 * (t.kappa - k) / k.abs().max(1e-12)),
            ),
            None => ("–".into(), "–".into()),
        };
        let _ = writeln!(
            m,
            "| {} | {} | {:.1} | {:+.2} | {:+.3} | {:.4} | {:+.3e} | {:+.2} | {kmf} | {dk} |",
            t.tyre,
            if t.driven { "yes" } else { "no" },
            t.fz_n,
            t.fx_n,
            t.my_nm,
            t.loaded_radius_m,
            t.kappa,
            t.fx_required_n
        );
    }
    if !s.obstacle.is_empty() {
        let _ = writeln!(
            m,
            "\n### Obstacle: {}\n\nWheel-centre forces over the passage (`obstacle.svg`), the tyre's footprint {} {}:\n\n| tyre | Fz before [N] | Fz max [N] | Fz min [N] | Fx max [N] | Fx min [N] | |Fz − before| last 0.5 s [N] |\n|---|---|---|---|---|---|---|",
            obstacle_text(rig),
            rig.footprints()
                .iter()
                .map(|f| format!("{:.3} m", f))
                .collect::<Vec<_>>()
                .join(", "),
            match rig.test().enveloping {
                carvib_model::Enveloping::Basic => "filtering the profile (basic enveloping)",
                carvib_model::Enveloping::Cam =>
                    "setting the cam distance (tandem elliptical-cam enveloping, docs/driving.md)",
            }
        );
        for o in &s.obstacle {
            let _ = writeln!(
                m,
                "| {} | {:.0} | {:.0} | {:.0} | {:+.0} | {:+.0} | {:.1} |",
                o.tyre, o.fz_before_n, o.fz_max_n, o.fz_min_n, o.fx_max_n, o.fx_min_n, o.fz_tail_n
            );
        }
        m += "\n![obstacle](obstacle.svg)\n";
    }
    m
}
