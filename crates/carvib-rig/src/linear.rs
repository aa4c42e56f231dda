//! The linear counterpart of a test: FRFs of the linearised model for the rig's input on
//! the rig's frequency lines, the resonance table, and the modal contributions at one
//! output (`carvib frf --linear`).
use crate::{Error, Result, RigOptions};
use carvib_analysis::Method;
use carvib_mech::frf::{frequency_grid, linear_frf, modal_contributions};
use carvib_mech::linear::FrictionMode;
use carvib_mech::Mechanism;
use carvib_model::Scenario;
use carvib_signal::{FrfSet, ResonanceTable};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// Upper bound on the lines of a linear FRF (a finer grid is a typing mistake).
pub const MAX_LINES: usize = 1_000_000;

#[derive(Debug, Clone, Default)]
pub struct LinearOptions {
    /// Friction state of the linearisation (default: the scenario's `analysis.friction`).
    pub friction: Option<FrictionMode>,
    /// Line spacing [Hz] (default: the rig's steps, or the analysis resolution).
    pub resolution_hz: Option<f64>,
    /// Sensor whose modal contributions are written (default: the largest peak).
    pub output: Option<String>,
    pub overwrite: bool,
}

pub struct LinearOutcome {
    pub frf: FrfSet,
    pub resonances: ResonanceTable,
    pub files: Vec<PathBuf>,
    pub friction: FrictionMode,
    /// Kept DOFs of the linearisation.
    pub dofs: usize,
    /// Time of the FRF evaluation [s].
    pub frf_s: f64,
    /// The sensor of `modal_contributions.*`.
    pub contributions_at: String,
}

/// The frequency lines lo..=hi at `resolution`, bounded.
fn lines(lo: f64, hi: f64, resolution: f64) -> Result<Vec<f64>> {
    if !(resolution.is_finite() && resolution > 0.0) {
        return Err(Error::Resolution {
            resolution_hz: resolution,
        });
    }
    let n = (hi - lo) / resolution;
    if !(n < MAX_LINES as f64) {
        return Err(Error::TooManyLines {
            resolution_hz: resolution,
            low_hz: lo,
            high_hz: hi,
            max: MAX_LINES,
        });
    }
    Ok(frequency_grid(lo, hi, resolution))
}

/// The lines of a scenario's linear FRF: the rig's own (stepped-sine steps, multisine
/// excited lines in the analysis band, the broadband analysis grid), or the analysis band
/// at `resolution_hz` when one is given.
pub fn linear_lines(
    sc: &Scenario,
    rig: &dyn crate::Rig,
    resolution_hz: Option<f64>,
) -> Result<Vec<f64>> {
    Ok(match rig.declaration(sc).method {
        Method::Multisine {
            period_s, band_hz, ..
        } => match resolution_hz {
            // The excited lines inside the analysis band (those the BLA has).
            None => {
                let df = 1.0 / period_s;
                let lo = band_hz[0].max(sc.analysis.band[0]);
                let hi = band_hz[1].min(sc.analysis.band[1]);
                let k0 = ((lo / df) - 1e-9).ceil().max(1.0) as usize;
                let k1 = ((hi / df) + 1e-9).floor() as usize;
                (k0..=k1).map(|k| k as f64 * df).collect()
            }
            Some(r) => lines(sc.analysis.band[0], sc.analysis.band[1], r)?,
        },
        Method::SteppedSine { steps, .. } => match resolution_hz {
            None => steps.iter().map(|s| s.frequency_hz).collect(),
            Some(r) => lines(
                steps[0].frequency_hz,
                steps[steps.len() - 1].frequency_hz,
                r,
            )?,
        },
        Method::Broadband {
            resolution_hz: r0, ..
        }
        | Method::Response {
            resolution_hz: r0, ..
        } => lines(
            sc.analysis.band[0],
            sc.analysis.band[1],
            resolution_hz.unwrap_or(r0),
        )?,
    })
}

/// Names [`linear_test`] writes beside those of [`carvib_analysis::ANALYSIS_OUTPUTS`].
pub const LINEAR_OUTPUTS: [&str; 3] = [
    "modal_contributions.md",
    "modal_contributions.svg",
    "modal_contributions.png",
];

/// Every file [`linear_test`] writes, and with `compared` those of
/// [`carvib_analysis::compare_with_linear`].
pub fn linear_output_names(compared: bool) -> Vec<&'static str> {
    let mut names: Vec<&str> = carvib_analysis::ANALYSIS_OUTPUTS.to_vec();
    names.extend(LINEAR_OUTPUTS);
    if compared {
        names.extend(carvib_analysis::COMPARE_OUTPUTS);
    }
    names
}

/// Linear FRFs of `sc` into `out_dir` (the same files as a run's, plus modal contributions).
pub fn linear_test(sc: &Scenario, out_dir: &Path, o: &LinearOptions) -> Result<LinearOutcome> {
    let mech = Mechanism::new(&sc.model)?;

    let friction = o.friction.unwrap_or(sc.analysis.friction);
    let rig = crate::build_rig(
        &sc,
        &RigOptions {
            threads: 1,
            ..Default::default()
        },
    )?;
    let input = rig.declaration(sc).linear_input?;
    let grid = linear_lines(sc, rig.as_ref(), o.resolution_hz)?;
    let extra = LINEAR_OUTPUTS.map(|n| out_dir.join(n));
    carvib_analysis::check_writable(&extra, o.overwrite)?;
    let t = std::time::Instant::now();
    let lin = mech.linearize(friction);
    // Modal contributions at one output: a wrong name is refused before anything is written.
    let rows = mech.sensor_rows(&lin);
    let named = match &o.output {
        Some(n) => Some(
            rows.iter()
                .position(|r| &r.name == n)
                .ok_or_else(|| Error::NoSensor {
                    name: n.clone(),
                    known: rows.iter().map(|r| r.name.clone()).collect(),
                })?,
        ),
        None => None,
    };
    let set = linear_frf(&mech, &lin, &input, &grid);
    let t_frf = t.elapsed().as_secs_f64();
    let fname = match friction {
        FrictionMode::Stuck => "stuck",
        FrictionMode::Sliding => "sliding",
    };
    let title = format!("{} — linear FRF ({fname} friction)", sc.name);
    let mut files = carvib_analysis::write_frf_outputs(&set, out_dir, &title, o.overwrite)?;
    let resonances = carvib_analysis::resonance_table(&set);
    let oi = match named {
        Some(i) => i,
        None => (0..set.channels.len())
            .max_by(|&x, &y| {
                let m = |i: usize| set.channels[i].magnitude().into_iter().fold(0.0, f64::max);
                m(x).total_cmp(&m(y))
            })
            .unwrap_or(0),
    };
    let mc = modal_contributions(&mech, &lin, &input, &rows[oi], &grid);
    let (lo, hi) = (
        grid.first().copied().unwrap_or(0.0),
        grid.last().copied().unwrap_or(0.0),
    );
    let total = set.channels[oi].values();
    let mut md = format!("# Modal contributions at `{}` ({fname} friction)\n\nPer mode: its term of the modal superposition (state-space residue), peak over {lo}–{hi} Hz, and its share of |H| at the mode's undamped natural frequency (nearest line).\n\n| mode | label | f [Hz] | zeta [%] | max abs contribution | abs(H) at f | share at f [%] |\n|---|---|---|---|---|---|---|\n", rows[oi].name);
    let mut series = vec![carvib_plot::Series::new(
        &format!("total {}", rows[oi].name),
        grid.clone(),
        total.clone(),
    )];
    for (i, c) in mc.iter().enumerate() {
        let peak = c.magnitude().into_iter().fold(0.0, f64::max);
        let k = grid
            .iter()
            .enumerate()
            .min_by(|x, y| {
                (x.1 - c.frequency_hz)
                    .abs()
                    .total_cmp(&(y.1 - c.frequency_hz).abs())
            })
            .map(|x| x.0)
            .unwrap_or(0);
        let in_band = c.frequency_hz >= lo && c.frequency_hz <= hi;
        let share = if in_band && total[k].norm() > 0.0 {
            format!("{:.0}", 100.0 * c.values[k].norm() / total[k].norm())
        } else {
            "–".into()
        };
        writeln!(
            md,
            "| {} | {} | {:.3} | {:.2} | {:.4e} | {} | {} |",
            i + 1,
            c.label,
            c.frequency_hz,
            100.0 * c.damping_ratio,
            peak,
            if in_band {
                format!("{:.4e}", total[k].norm())
            } else {
                "–".into()
            },
            share
        )
        .unwrap();
        if in_band && peak > 1e-3 * total.iter().map(|v| v.norm()).fold(0.0, f64::max) {
            series.push(carvib_plot::Series::new(
                &format!("{} {:.1} Hz", c.label, c.frequency_hz),
                grid.clone(),
                c.values.clone(),
            ));
        }
    }
    std::fs::write(&extra[0], md).map_err(crate::error::io(&extra[0]))?;
    let po = carvib_plot::PlotOptions {
        title: format!("modal contributions at {}", rows[oi].name),
        unit: set.channels[oi].unit.clone(),
        ..Default::default()
    };
    for p in &extra[1..] {
        carvib_plot::plot_magnitude(p, &series, &po).map_err(crate::error::plot(p))?;
    }
    files.extend(extra.iter().cloned());
    Ok(LinearOutcome {
        dofs: lin.kept.len(),
        contributions_at: rows[oi].name.clone(),
        frf: set,
        resonances,
        files,
        friction,
        frf_s: t_frf,
    })
}
