//! Road obstacles against the tyre's geometry: an obstacle (or a step of a road table)
//! that presses the tyre onto its rim, or loads it far beyond the property file's data,
//! gives numbers the tyre model cannot stand for. The rim is not modelled as a contact,
//! so such a run would go on (or diverge) without saying why: it is refused before the
//! simulation (rim on the road), or run with a warning (beyond FZMAX).
use crate::{Error, Result};
use carvib_mech::Mechanism;
use carvib_model::{DriveRoad, Rig, Scenario};
use carvib_signal::road::Obstacle;

/// The largest height change a tyre meets on the scenario's road [m], and what it is
/// (`drive.road.height` ...); `None` for rigs and roads without steps.
fn largest_step(sc: &Scenario) -> Option<(f64, String)> {
    let Rig::Drive(d) = &sc.rig else {
        return None;
    };
    match &d.road {
        DriveRoad::Obstacle { obstacle, .. } => Some(match *obstacle {
            Obstacle::Cleat { height_m, .. } => {
                (height_m.abs(), "cleat height (drive.road.height)".into())
            }
            Obstacle::Bump { height_m, .. } => {
                (height_m.abs(), "bump height (drive.road.height)".into())
            }
            Obstacle::Pothole { depth_m, .. } => {
                (depth_m.abs(), "pothole depth (drive.road.depth)".into())
            }
        }),
        DriveRoad::Table(t) => {
            let step = |v: &[f64]| {
                v.windows(2)
                    .map(|w| (w[1] - w[0]).abs())
                    .fold(0.0f64, f64::max)
            };
            let s = step(&t.left).max(step(&t.right));
            Some((
                s,
                format!(
                    "largest step between two points of the road table {}",
                    t.file.display()
                ),
            ))
        }
        _ => None,
    }
}

/// Refuses a road that puts a tyre on its rim; returns warnings for loads beyond the
/// tyre data's FZMAX. The estimate: the static deflection plus the whole step, at once
/// (a sharp edge is met before the wheel can rise or fall).
pub fn check_road_geometry(sc: &Scenario, mech: &Mechanism) -> Result<Vec<String>> {
    let Some((h, what)) = largest_step(sc) else {
        return Ok(Vec::new());
    };
    let mut warnings = Vec::new();
    for t in &mech.tyres {
        let m = &t.model;
        let r0 = m.unloaded_radius();
        let rim = m.rim_radius();
        let rho0 = m.static_deflection(t.static_load.0);
        let rho = rho0 + h;
        if rim > 0.0 && rho >= r0 - rim {
            return Err(Error::RimContact {
                what,
                height_m: h,
                tyre: t.name.clone(),
                deflection_m: rho0,
                sidewall_m: r0 - rim,
            });
        }
        let fz = m.vertical_spring_force(rho, 0.0, 0.0);
        if let Some(max) = &m.validity_ranges().fz.max {
            if fz > max.value {
                warnings.push(format!(
                    "the {what} of {h} m loads tyre `{}` to ~{:.1} kN (static {:.1} kN + the step), beyond its data's FZMAX = {:.1} kN: the tyre forces there are extrapolated",
                    t.name,
                    fz / 1e3,
                    t.static_load.0 / 1e3,
                    max.value / 1e3
                ));
            }
        }
    }
    Ok(warnings)
}
