//! `carvib frf --harmonic-balance`: the HBM sweep of a scenario at one or several levels,
//! written in carvib's FRF formats plus `hbm.md` / `hbm.json` (per line: how it was
//! solved, stick fraction per strut, harmonic distortion, Floquet stability, and the
//! harmonics convergence check), with a validity verdict and the time-domain fall-back.

use crate::checks::{self, Checks};
use crate::vehicle::{HbmOptions, Line, VehicleError, VehicleHbm};
use carvib_model::Scenario;
use carvib_signal::FrfSet;
use serde::Serialize;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

#[derive(Debug, Clone)]
pub struct RunOptions {
    pub hbm: HbmOptions,
    /// Factors on the scenario's amplitude (one sweep each); `[1]` by default.
    pub levels: Vec<f64>,
    /// Which lines get the Floquet multipliers and the 2H re-solve ([`Checks`]).
    pub checks: Checks,
    pub overwrite: bool,
}

/// Share of a line's largest first harmonic below which an output's distortion is not
/// reported (the output sits at a node of the forced response).
pub const NODE_SHARE: f64 = 1e-3;

/// The distortion of each output on `line`, `None` at a node ([`NODE_SHARE`]).
pub fn line_distortion(v: &VehicleHbm, line: &Line) -> Vec<Option<f64>> {
    let first: Vec<f64> = line.solution.outputs.iter().map(|y| y[1].norm()).collect();
    let largest = first.iter().copied().fold(0.0, f64::max);
    (0..v.output_names.len())
        .map(|k| (first[k] >= NODE_SHARE * largest).then(|| v.distortion(line, k)))
        .collect()
}

/// Per-line record of hbm.json.
#[derive(Debug, Clone, Serialize)]
pub struct LineReport {
    pub frequency_hz: f64,
    pub method: &'static str,
    /// Friction law of the solution ([`crate::vehicle::Line::friction`]).
    pub friction: &'static str,
    pub iterations: usize,
    /// Relative harmonic residual of the solution.
    pub residual: f64,
    /// Stuck share of the period per friction DOF (joint name order of `friction`).
    pub stuck_fraction: Vec<f64>,
    /// Acceleration harmonic distortion per output; `None` where the output's first
    /// harmonic is below [`NODE_SHARE`] of the line's largest (a node of the forced shape,
    /// e.g. the windscreen on a symmetric input: a ratio to ~0 says nothing).
    pub distortion: Vec<Option<f64>>,
    /// Share of the coefficients' energy in the upper third of the harmonics
    /// ([`checks::harmonic_tail`]).
    pub harmonic_tail: f64,
    /// Floquet result where computed ([`Checks`]); `None` = not computed. The largest
    /// multiplier modulus apart from the structurally neutral ones
    /// ([`crate::Hbm::neutral_multipliers`]).
    pub max_multiplier: Option<f64>,
    /// Multipliers set aside as neutral (at 1 by the model's structure).
    pub neutral_multipliers: Option<usize>,
    pub stable: Option<bool>,
}

#[derive(Debug, Clone, Serialize)]
pub struct LevelReport {
    pub level: f64,
    pub amplitude: f64,
    pub wall_s: f64,
    /// Largest relative change of |H1| over outputs and checked lines when H is doubled.
    pub harmonics_check: f64,
    pub harmonics_checked_lines: usize,
    /// Line of the largest change (None: no line re-solved).
    pub harmonics_check_at_hz: Option<f64>,
    /// "local", "all" or "off" ([`Checks`]).
    pub checks: &'static str,
    /// Lines with Floquet multipliers.
    pub stability_checked_lines: usize,
    /// Wall time of the checks [s].
    pub checks_wall_s: f64,
    pub lines: Vec<LineReport>,
    pub warnings: Vec<String>,
    #[serde(skip)]
    pub frf: FrfSet,
}

pub struct Outcome {
    pub levels: Vec<LevelReport>,
    pub files: Vec<PathBuf>,
    pub dofs: usize,
    pub friction: Vec<String>,
    pub harmonics: usize,
    pub samples: usize,
}

fn io(p: &Path) -> impl FnOnce(std::io::Error) -> VehicleError + '_ {
    move |cause| VehicleError::Io {
        path: p.to_path_buf(),
        cause,
    }
}

/// Runs the harmonic balance of `sc` into `out_dir`.
pub fn run(sc: &Scenario, out_dir: &Path, o: &RunOptions) -> Result<Outcome, VehicleError> {
    let v = VehicleHbm::new(sc, &o.hbm)?;
    let levels = if o.levels.is_empty() {
        vec![1.0]
    } else {
        o.levels.clone()
    };
    if let Some(l) = levels.iter().find(|l| !(l.is_finite() && **l > 0.0)) {
        return Err(VehicleError::Level(*l));
    }
    let many = levels.len() > 1;
    let mut files = Vec::new();
    let mut reports = Vec::new();
    for &level in &levels {
        let dir = if many {
            out_dir.join(format!("level_{level}"))
        } else {
            out_dir.to_path_buf()
        };
        let extra = ["hbm.md", "hbm.json"].map(|n| dir.join(n));
        carvib_analysis::check_writable(&extra, o.overwrite)?;
        let t = std::time::Instant::now();
        let lines = v.sweep(level)?;
        let wall = t.elapsed().as_secs_f64();
        let t = std::time::Instant::now();
        let on = checks::stability_lines(&v, &lines, o.checks);
        let mut stab: Vec<Option<crate::Floquet>> = vec![None; lines.len()];
        for &i in &on {
            stab[i] = Some(v.hbm_for(&lines[i]).floquet(&lines[i].solution));
        }
        let hidx = checks::harmonics_lines(&v, &lines, o.checks);
        let (hcheck, hat) = checks::harmonics_check(&v, &o.hbm, &lines, &hidx)?;
        let checks_wall = t.elapsed().as_secs_f64();
        let frf = v.frf_set(&lines);
        let title = format!("{} — harmonic balance, level ×{level}", sc.name);
        std::fs::create_dir_all(&dir).map_err(io(&dir))?;
        files.extend(carvib_analysis::write_frf_outputs(
            &frf,
            &dir,
            &title,
            o.overwrite,
        )?);
        let line_reports: Vec<LineReport> = lines
            .iter()
            .zip(&stab)
            .map(|(l, st)| LineReport {
                frequency_hz: l.frequency_hz,
                method: l.method,
                friction: l.friction,
                iterations: l.solution.iterations,
                residual: l.solution.residual,
                stuck_fraction: l.solution.stuck_fraction.clone(),
                distortion: line_distortion(&v, l),
                harmonic_tail: checks::harmonic_tail(&v, &l.solution),
                max_multiplier: st.map(|s| s.max_multiplier),
                neutral_multipliers: st.map(|s| s.neutral),
                stable: st.map(|s| s.stable),
            })
            .collect();
        let warnings = validity(&v, &lines, &line_reports, hcheck, sc);
        let rep = LevelReport {
            level,
            amplitude: v.amplitude * level,
            wall_s: wall,
            harmonics_check: hcheck,
            harmonics_checked_lines: hidx.len(),
            harmonics_check_at_hz: hat,
            checks: match o.checks {
                Checks::Local => "local",
                Checks::All => "all",
                Checks::Off => "off",
            },
            stability_checked_lines: on.len(),
            checks_wall_s: checks_wall,
            lines: line_reports,
            warnings,
            frf,
        };
        std::fs::write(&extra[0], markdown(sc, &v, &rep)).map_err(io(&extra[0]))?;
        let json = serde_json::json!({
            "scenario": sc.name,
            "harmonics": v.hbm.fourier.harmonics,
            "samples": v.hbm.fourier.samples,
            "slider_stiffness_factor": o.hbm.slider_stiffness_factor,
            "outputs": v.output_names,
            "friction": v.friction_names,
            "level": rep,
        });
        std::fs::write(&extra[1], serde_json::to_string_pretty(&json).unwrap())
            .map_err(io(&extra[1]))?;
        files.extend(extra);
        reports.push(rep);
    }
    if many {
        files.extend(overlay(sc, &v, &reports, out_dir, o.overwrite)?);
    }
    Ok(Outcome {
        levels: reports,
        files,
        dofs: v.dofs,
        friction: v.friction_names.clone(),
        harmonics: v.hbm.fourier.harmonics,
        samples: v.hbm.fourier.samples,
    })
}

/// Where the answer is not to be trusted, each with the time-domain fall-back.
fn validity(
    v: &VehicleHbm,
    lines: &[Line],
    rep: &[LineReport],
    hcheck: f64,
    sc: &Scenario,
) -> Vec<String> {
    let mut w = Vec::new();
    let fallback = format!(
        "check with the time domain: `carvib run <scenario>` ({})",
        sc.name
    );
    if hcheck > 0.01 {
        w.push(format!("H = {} is not converged: |H1| changes by {:.1} % when H is doubled; raise --harmonics or {fallback}", v.hbm.fourier.harmonics, 100.0 * hcheck));
    }
    let unstable: Vec<String> = rep
        .iter()
        .filter(|r| r.stable == Some(false))
        .map(|r| format!("{:.2}", r.frequency_hz))
        .collect();
    if !unstable.is_empty() {
        w.push(format!("unstable periodic solutions (Floquet |μ| > 1) at {} Hz: the steady state there is another (jump, sub-harmonic or non-periodic) motion; {fallback}", unstable.join(", ")));
    }
    let stalled: Vec<String> = rep
        .iter()
        .filter(|r| r.residual > 1e-8)
        .map(|r| format!("{:.2} ({:.1e})", r.frequency_hz, r.residual))
        .collect();
    if !stalled.is_empty() {
        w.push(format!(
            "Newton stalled short of convergence (relative residual) at {} Hz; {fallback}",
            stalled.join(", ")
        ));
    }
    let arcs: Vec<String> = lines
        .iter()
        .filter(|l| l.method == "arclength")
        .map(|l| format!("{:.2}", l.frequency_hz))
        .collect();
    if !arcs.is_empty() {
        w.push(format!("lines reached by arc-length continuation (a turning point or a stick–slip switch between lines; the up-sweep branch is reported) at {} Hz", arcs.join(", ")));
    }
    w
}

fn markdown(sc: &Scenario, v: &VehicleHbm, r: &LevelReport) -> String {
    let mut md = format!(
        "# {} — harmonic balance, level ×{} (amplitude {:.4e})\n\n{} DOF condensed onto {} friction coordinates; H = {}, N = {} samples per period (friction and tyre elements: docs/harmonic-balance.md). Sweep {:.3} s wall ({} lines), checks {:.3} s ({}).\n\n",
        sc.name,
        r.level,
        r.amplitude,
        v.dofs,
        v.friction_names.len(),
        v.hbm.fourier.harmonics,
        v.hbm.fourier.samples,
        r.wall_s,
        r.lines.len(),
        r.checks_wall_s,
        r.checks,
    );
    match r.harmonics_check_at_hz {
        Some(f) => {
            let _ = writeln!(md, "Doubling H changes |H1| by at most {:.2e} (relative, at {f:.3} Hz; {} lines re-solved: {}).\n", r.harmonics_check, r.harmonics_checked_lines,
                if r.checks == "local" { "the largest response and the largest harmonic tails" } else { "every 5th line and the largest response" });
        }
        None => md.push_str("H convergence not checked (`--checks off`).\n\n"),
    }
    let tail = r.lines.iter().map(|l| l.harmonic_tail).fold(0.0, f64::max);
    let _ = writeln!(md, "Floquet multipliers on {} of {} lines{}; largest harmonic tail (energy share of the upper third of the harmonics) {tail:.2e}.\n", r.stability_checked_lines, r.lines.len(),
        match r.checks { "local" => " (local: folds, stick/slip and lift-off onsets and their neighbours, the largest response, the ends, every 25th line; \"–\" = not computed)", "off" => " (`--checks off`)", _ => "" });
    let neutral: Vec<usize> = r
        .lines
        .iter()
        .filter_map(|l| l.neutral_multipliers)
        .collect();
    if let (Some(lo), Some(hi)) = (neutral.iter().min(), neutral.iter().max()) {
        let count = if lo == hi {
            format!("{lo}")
        } else {
            format!("{lo}–{hi}")
        };
        let _ = writeln!(md, "max abs(mu) leaves out {count} multiplier(s) per line at 1 by the model's structure: constant displacements no spring and no element sees (free wheel spin), their undamped drifts, and Jenkins sliders stuck the whole period.\n");
    }
    if r.warnings.is_empty() {
        md.push_str(
            "Validity: periodic, converged in H and (where computed) stable on every line.\n\n",
        );
    } else {
        md.push_str("Validity:\n\n");
        for w in &r.warnings {
            let _ = writeln!(md, "* {w}");
        }
        md.push('\n');
    }
    let _ = writeln!(
        md,
        "| f [Hz] | solved by, friction law | iterations | residual | {} | max distortion | max abs(mu), non-neutral | stable |",
        v.friction_names
            .iter()
            .map(|n| state_name(n))
            .collect::<Vec<_>>()
            .join(" | ")
    );
    let _ = writeln!(
        md,
        "|---|---|---|---|{}---|---|---|",
        "---|".repeat(v.friction_names.len())
    );
    for l in &r.lines {
        let _ = writeln!(
            md,
            "| {:.3} | {}, {} | {} | {:.1e} | {} | {:.3} | {} | {} |",
            l.frequency_hz,
            l.method,
            l.friction,
            l.iterations,
            l.residual,
            l.stuck_fraction
                .iter()
                .map(|s| format!("{s:.3}"))
                .collect::<Vec<_>>()
                .join(" | "),
            l.distortion.iter().flatten().copied().fold(0.0, f64::max),
            l.max_multiplier
                .map(|m| format!("{m:.4}"))
                .unwrap_or_else(|| "–".into()),
            match l.stable {
                Some(true) => "yes",
                Some(false) => "NO",
                None => "–",
            }
        );
    }
    md
}

/// levels.md and levels_bode.svg/.png: |H1| of the largest channel per level, unstable
/// lines as their own series.
fn overlay(
    sc: &Scenario,
    v: &VehicleHbm,
    reps: &[LevelReport],
    out: &Path,
    overwrite: bool,
) -> Result<Vec<PathBuf>, VehicleError> {
    let paths: Vec<PathBuf> = ["levels.md", "levels_bode.svg", "levels_bode.png"]
        .iter()
        .map(|n| out.join(n))
        .collect();
    carvib_analysis::check_writable(&paths, overwrite)?;
    let mut md = format!("# {} — harmonic balance level sweep\n\n| level | wall [s] | {} | max distortion |\n|---|---|{}---|\n", sc.name,
        v.friction_names.iter().map(|n| format!("{} (mean)", state_name(n))).collect::<Vec<_>>().join(" | "),
        "---|".repeat(v.friction_names.len()));
    let mut series = Vec::new();
    for r in reps {
        let nf = v.friction_names.len();
        let mean: Vec<f64> = (0..nf)
            .map(|k| {
                r.lines.iter().map(|l| l.stuck_fraction[k]).sum::<f64>()
                    / r.lines.len().max(1) as f64
            })
            .collect();
        let dmax = r
            .lines
            .iter()
            .flat_map(|l| l.distortion.iter().flatten().copied())
            .fold(0.0, f64::max);
        let _ = writeln!(
            md,
            "| ×{} | {:.3} | {} | {:.3} |",
            r.level,
            r.wall_s,
            mean.iter()
                .map(|m| format!("{m:.3}"))
                .collect::<Vec<_>>()
                .join(" | "),
            dmax
        );
        for c in &r.frf.channels {
            series.push(carvib_plot::Series::new(
                &format!("×{} {}", r.level, c.name),
                c.frequency_hz.clone(),
                c.values(),
            ));
        }
        let unstable: Vec<usize> = (0..r.lines.len())
            .filter(|&i| r.lines[i].stable == Some(false))
            .collect();
        if !unstable.is_empty() {
            let c = &r.frf.channels[0];
            series.push(carvib_plot::Series::new(
                &format!("×{} UNSTABLE", r.level),
                unstable.iter().map(|&i| c.frequency_hz[i]).collect(),
                unstable.iter().map(|&i| c.values()[i]).collect(),
            ));
        }
    }
    std::fs::write(&paths[0], md).map_err(io(&paths[0]))?;
    let po = carvib_plot::PlotOptions {
        title: format!("{} — harmonic balance, levels", sc.name),
        unit: v.input.unit().into(),
        ..Default::default()
    };
    for p in &paths[1..] {
        carvib_plot::plot_magnitude(p, &series, &po).map_err(|cause| VehicleError::Plot {
            path: p.clone(),
            cause,
        })?;
    }
    Ok(paths)
}

/// |H1| of the harmonic balance against a time-domain FRF, per channel over the common
/// lines (those not in `skip_hz`, e.g. steps where the time domain was not periodic).
#[derive(Debug, Clone, Serialize)]
pub struct CompareRow {
    pub channel: String,
    pub lines: usize,
    /// Largest |(|H_hbm| − |H_time|)| / |H_time|.
    pub max_rel: f64,
    pub at_hz: f64,
    pub rms_rel: f64,
    /// Lines beyond 3 %.
    pub over_3_percent: usize,
}

pub fn compare_magnitudes(hbm: &FrfSet, time: &FrfSet, skip_hz: &[f64]) -> Vec<CompareRow> {
    let mut rows = Vec::new();
    for c in &hbm.channels {
        let Some(t) = time.channels.iter().find(|t| t.name == c.name) else {
            continue;
        };
        let (hv, tv) = (c.values(), t.values());
        let mut row = CompareRow {
            channel: c.name.clone(),
            lines: 0,
            max_rel: 0.0,
            at_hz: f64::NAN,
            rms_rel: 0.0,
            over_3_percent: 0,
        };
        for (i, &f) in c.frequency_hz.iter().enumerate() {
            if skip_hz.iter().any(|s| (s - f).abs() < 1e-6) {
                continue;
            }
            let Some(j) = t.frequency_hz.iter().position(|g| (g - f).abs() < 1e-6) else {
                continue;
            };
            let rel = (hv[i].norm() - tv[j].norm()).abs() / tv[j].norm().max(1e-300);
            row.lines += 1;
            row.rms_rel += rel * rel;
            if rel > 0.03 {
                row.over_3_percent += 1;
            }
            if rel > row.max_rel {
                row.max_rel = rel;
                row.at_hz = f;
            }
        }
        row.rms_rel = (row.rms_rel / row.lines.max(1) as f64).sqrt();
        rows.push(row);
    }
    rows
}

/// Column title of an element's state share: friction "stuck", tyre "contact".
fn state_name(n: &str) -> String {
    if n.starts_with("tyre ") {
        format!("{n} contact")
    } else {
        format!("{n} stuck")
    }
}
