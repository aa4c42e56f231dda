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
    let json = serde_json::to_string_pretty(&summary).map_err(|cause| Error::Json {
        what: "drive.json",
        cause,
    })?;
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
            carvib_plot::plot_time(p, &title, &panels).map_err(crate::error::plot(p))?;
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

/// The drive's summary and obstacle traces from its recording: one pass over the rows
/// ([`Sums::add`]), then the steady means per tyre against the Magic Formula.
fn summarise(rig: &DriveRig, recording: &Path) -> Result<(DriveSummary, Traces)> {
    let topics = topics(rig);
    let refs: Vec<&str> = topics.iter().map(|s| s.as_str()).collect();
    let mut rows = carvib_record::stream_recording(recording, Some(&refs))?.rows();
    let n = topics.len();
    let (mut t, mut v) = (vec![0.0; n], vec![0.0; n]);
    let w = Windows::of(rig);
    let has_aero = rig.test().aero.is_some();
    let mut sums = Sums::new(rig.tyre_names().len(), w.obstacle.is_some());
    while rows.next_row(&mut t, &mut v)? {
        sums.add(&w, has_aero, t[0], &v);
    }
    if sums.count < 1.0 {
        return Err(Error::NoSteadySamples {
            recording: recording.to_path_buf(),
            settle_s: w.settle,
            obstacle: w.obstacle.is_some(),
        });
    }
    let means: Vec<[f64; 5]> = sums
        .tyres
        .iter()
        .map(|s| s.map(|x| x / sums.count))
        .collect();
    let air = sums.air.map(|x| x / sums.count);
    let d = rig.test();
    let count = sums.count;
    let first = w.records.first().map_or(0.0, |r| r[0] + w.settle);
    Ok((
        DriveSummary {
            speed_target_mps: d.speed_mps,
            speed_mean_mps: sums.speed / count,
            speed_min_mps: sums.vmin,
            speed_max_mps: sums.vmax,
            drive_torque_mean_nm: sums.torque / count,
            max_lateral_m: sums.lat,
            max_yaw_rad: sums.yaw,
            steady_window_s: [first, w.steady_end.min(w.end)],
            tyres: tyre_steady(rig, &means, if has_aero { air[0] } else { 0.0 }),
            obstacle: if w.obstacle.is_some() {
                obstacle_rows(rig.tyre_names(), &means, &sums.extremes)
            } else {
                Vec::new()
            },
            aero: has_aero.then(|| AeroSteady {
                drag_n: air[0],
                lift_front_n: air[1],
                lift_rear_n: air[2],
                drag_power_w: air[0] * sums.speed / count,
            }),
        },
        sums.traces,
    ))
}

/// The channels [`summarise`] reads, in the order of a row: [`VEHICLE`], [`PER_TYRE`] for
/// each tyre, then [`AERO`] when the drive has air forces.
fn topics(rig: &DriveRig) -> Vec<String> {
    let mut topics: Vec<String> = VEHICLE.iter().map(|v| format!("/drive/{}", v.0)).collect();
    for n in rig.tyre_names() {
        topics.extend(PER_TYRE.iter().map(|c| format!("/tyre/{n}/{}", c.0)));
    }
    if rig.test().aero.is_some() {
        topics.extend(AERO.iter().map(|c| format!("/drive/{}", c.0)));
    }
    topics
}

/// When the steady means and the obstacle trace are taken [s].
struct Windows {
    /// Recorded blocks [start, end); the steady window starts a settling time into each.
    records: Vec<[f64; 2]>,
    settle: f64,
    /// When the front axle reaches the obstacle, if there is one.
    obstacle: Option<f64>,
    /// Steady before the front axle reaches the obstacle (0.3 s margin).
    steady_end: f64,
    /// The trace from 0.3 s before the obstacle to 1.5 s after the rear axle left it.
    trace: Option<[f64; 2]>,
    /// End of the last record.
    end: f64,
}

impl Windows {
    fn of(rig: &DriveRig) -> Windows {
        let d = rig.test();
        let dt = rig.mechanism().model.simulation.dt;
        let records = crate::rig::records_of(crate::Rig::blocks(rig), dt);
        let wheelbase = {
            let m = &rig.mechanism().model;
            let (_, f, r) = carvib_model::axles(m);
            let x = |t: usize| m.bodies[m.tyres[t].wheel].cog.x;
            x(r[0]) - x(f[0])
        };
        let obstacle = match &d.road {
            DriveRoad::Obstacle { at_m, .. } => Some(at_m / d.speed_mps),
            _ => None,
        };
        Windows {
            end: records.last().map_or(0.0, |r| r[1]),
            records,
            settle: rig.settle_s(),
            obstacle,
            steady_end: obstacle.map_or(f64::INFINITY, |a| a - 0.3),
            trace: obstacle.map(|a| [a - 0.3, a + wheelbase / d.speed_mps + 1.5]),
        }
    }

    fn is_steady(&self, time: f64) -> bool {
        time < self.steady_end
            && self
                .records
                .iter()
                .any(|r| time >= r[0] + self.settle && time < r[1])
    }
}

/// Sums, extremes and traces over the rows of a drive's recording.
struct Sums {
    /// Steady samples counted.
    count: f64,
    speed: f64,
    torque: f64,
    vmin: f64,
    vmax: f64,
    /// Largest |y| and |yaw| over the whole run.
    lat: f64,
    yaw: f64,
    /// Per tyre: steady sums of Fz, Fx, κ, My, loaded radius.
    tyres: Vec<[f64; 5]>,
    /// Steady sums of the drag and the two lifts.
    air: [f64; 3],
    traces: Traces,
    /// Per tyre over the obstacle trace: max, min Fz; max, min Fx; largest |Fz − before|
    /// over the last 0.5 s.
    extremes: Vec<[f64; 5]>,
}

impl Sums {
    fn new(tyres: usize, obstacle: bool) -> Sums {
        Sums {
            count: 0.0,
            speed: 0.0,
            torque: 0.0,
            vmin: f64::INFINITY,
            vmax: f64::NEG_INFINITY,
            lat: 0.0,
            yaw: 0.0,
            tyres: vec![[0.0; 5]; tyres],
            air: [0.0; 3],
            traces: vec![[Vec::new(), Vec::new()]; if obstacle { tyres } else { 0 }],
            extremes: vec![
                [
                    f64::NEG_INFINITY,
                    f64::INFINITY,
                    f64::NEG_INFINITY,
                    f64::INFINITY,
                    0.0
                ];
                tyres
            ],
        }
    }

    /// One row `v` (in the order of [`topics`]) at `time`.
    fn add(&mut self, w: &Windows, has_aero: bool, time: f64, v: &[f64]) {
        let per = PER_TYRE.len();
        let nv = VEHICLE.len();
        let nt = self.tyres.len();
        self.lat = self.lat.max(v[2].abs());
        self.yaw = self.yaw.max(v[3].abs());
        if w.is_steady(time) {
            self.count += 1.0;
            self.speed += v[0];
            self.torque += v[1];
            self.vmin = self.vmin.min(v[0]);
            self.vmax = self.vmax.max(v[0]);
            for (ti, s) in self.tyres.iter_mut().enumerate() {
                let b = nv + ti * per;
                // fz, fx, kappa, my, loaded radius
                for (x, k) in s.iter_mut().zip([1, 2, 3, 6, 7]) {
                    *x += v[b + k];
                }
            }
            if has_aero {
                let a = nv + nt * per;
                for (x, k) in self.air.iter_mut().zip(0..3) {
                    *x += v[a + k];
                }
            }
        }
        if let Some([a, b]) = w.trace {
            for ti in 0..nt {
                let base = nv + ti * per;
                let (fl, fv) = (v[base + 4], v[base + 5]);
                if time >= a && time <= b {
                    self.traces[ti][0].push((time, fv));
                    self.traces[ti][1].push((time, fl));
                    let e = &mut self.extremes[ti];
                    e[0] = e[0].max(fv);
                    e[1] = e[1].min(fv);
                    e[2] = e[2].max(fl);
                    e[3] = e[3].min(fl);
                }
            }
        }
        if w.obstacle.is_some() && time >= w.end - 0.5 {
            for (ti, e) in self.extremes.iter_mut().enumerate() {
                let fz = v[nv + ti * per + 1];
                let before = self.tyres[ti][0] / self.count.max(1.0);
                e[4] = f64::max(e[4], (fz - before).abs());
            }
        }
    }
}

/// Per tyre: its steady means (`means`: Fz, Fx, κ, My, R_l), the Fx it must carry
/// (`drag`: the mean air drag, 0 without air forces) and the MF slip that gives it.
fn tyre_steady(rig: &DriveRig, means: &[[f64; 5]], drag: f64) -> Vec<TyreSteady> {
    let nt = means.len();
    let driven = rig.driven_tyres();
    let names = rig.tyre_names();
    let mech = rig.mechanism();
    let speed = rig.test().speed_mps;
    // Free-rolling wheels: −R_l·Fx + My = 0 about the bearing.
    let resistance: f64 = (0..nt)
        .filter(|t| !driven.contains(t))
        .map(|t| means[t][3] / means[t][4])
        .sum();
    (0..nt)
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
                kappa_mf: mech.tyres[ti].model.slip_for_fx(fz, need, speed, 0.05),
            }
        })
        .collect()
}

/// The obstacle table: per tyre its steady Fz before and the extremes of [`Sums`].
fn obstacle_rows(
    names: &[String],
    means: &[[f64; 5]],
    extremes: &[[f64; 5]],
) -> Vec<ObstacleResponse> {
    names
        .iter()
        .zip(means.iter().zip(extremes))
        .map(|(name, (m, e))| ObstacleResponse {
            tyre: name.clone(),
            fz_before_n: m[0],
            fz_max_n: e[0],
            fz_min_n: e[1],
            fx_max_n: e[2],
            fx_min_n: e[3],
            fz_tail_n: e[4],
        })
        .collect()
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
