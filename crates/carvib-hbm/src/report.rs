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
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Condvar, Mutex, OnceLock};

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
    /// Within two lines of a strut's whole-period stick beginning or ending (where the
    /// hybrid law refines with the exact one; [`crate::vehicle::Line::near_stick_onset`]).
    pub near_stick_onset: bool,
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
    /// Wall time of the sweep [s], with the lines' condensed matrices (computed once for
    /// all levels, on all threads).
    pub wall_s: f64,
    /// Largest relative change of |H1| over outputs and checked lines when H is doubled.
    pub harmonics_check: f64,
    pub harmonics_checked_lines: usize,
    /// Line of the largest change (None: no line re-solved).
    pub harmonics_check_at_hz: Option<f64>,
    /// Lines whose 2H re-solve stalled: (frequency [Hz], its relative residual).
    pub harmonics_stalled: Vec<(f64, f64)>,
    /// "local", "all" or "off" ([`Checks`]).
    pub checks: &'static str,
    /// Lines with Floquet multipliers.
    pub stability_checked_lines: usize,
    /// Wall time of the checks [s], summed over the threads that ran them.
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

/// Runs the harmonic balance of `sc` into `out_dir`, on all cores ([`run_on`]).
pub fn run(sc: &Scenario, out_dir: &Path, o: &RunOptions) -> Result<Outcome, VehicleError> {
    let threads = std::thread::available_parallelism().map_or(1, |n| n.get());
    run_on(sc, out_dir, o, threads)
}

/// What one level's check tasks do: Floquet multipliers of a line, or its 2H re-solve.
#[derive(Debug, Clone, Copy)]
enum Unit {
    Floquet(usize),
    Doubled(usize),
}

/// One level's state while the tasks run.
#[derive(Default)]
struct LevelWork {
    /// The sweep and its wall time [s].
    lines: OnceLock<Result<(Vec<Line>, f64), VehicleError>>,
    /// The sweep's parts as they finish ([`VehicleHbm::sweep_parts`]), and when the first
    /// began.
    parts: Mutex<Vec<Option<Result<Vec<Line>, VehicleError>>>>,
    started: OnceLock<std::time::Instant>,
    /// Lines checked (stability, 2H) and the units to compute, the 2H re-solves first.
    plan: OnceLock<(Vec<usize>, Vec<usize>, Vec<Unit>)>,
    /// Next unit to take (the level's check tasks share them).
    next_unit: AtomicUsize,
    /// Results per unit: multipliers, or the 2H change; and the units' summed wall [s].
    floquet: Mutex<Vec<(usize, crate::Floquet)>>,
    /// 2H units: (line, change, the re-solve's residual).
    doubled: Mutex<Vec<Result<(usize, f64, f64), VehicleError>>>,
    checks_s: Mutex<f64>,
    /// The FRF and its files, written as soon as the sweep is done (no checks needed).
    frf: Mutex<Option<Result<(FrfSet, Vec<PathBuf>), VehicleError>>>,
}

/// A level's report and the files it wrote.
type Reported = Result<(LevelReport, Vec<PathBuf>), VehicleError>;

/// Task flags, waited on by the tasks that need an earlier one.
#[derive(Default)]
struct Done {
    swept: Vec<bool>,
    /// Check tasks finished per level.
    checked: Vec<usize>,
    written: Vec<bool>,
}

/// The lines' condensed matrices, shared by the levels' sweeps, computed on all
/// threads (each line's alone: the same numbers as `VehicleHbm::line_blocks`).
fn blocks_on(v: &VehicleHbm, threads: usize) -> Vec<crate::solve::Blocks> {
    let chunk = v.lines.len().div_ceil(threads).max(1);
    std::thread::scope(|scope| {
        let parts: Vec<_> = v
            .lines
            .chunks(chunk)
            .map(|fs| {
                let v = &v;
                scope.spawn(move || {
                    fs.iter()
                        .map(|&f| v.blocks(2.0 * std::f64::consts::PI * f))
                        .collect::<Vec<_>>()
                })
            })
            .collect();
        parts
            .into_iter()
            .flat_map(|p| p.join().expect("blocks thread"))
            .collect()
    })
}

/// One folder per level (`level_<factor>/`) when there are several, else `out_dir`.
fn level_dirs(out_dir: &Path, levels: &[f64]) -> Vec<PathBuf> {
    let many = levels.len() > 1;
    levels
        .iter()
        .map(|level| {
            if many {
                out_dir.join(format!("level_{level}"))
            } else {
                out_dir.to_path_buf()
            }
        })
        .collect()
}

/// A level's FRF files (frf.json/csv, resonances, plots) in `dir`.
fn write_level_frf(
    sc: &Scenario,
    v: &VehicleHbm,
    lines: &[Line],
    dir: &Path,
    level: f64,
    overwrite: bool,
) -> Result<(FrfSet, Vec<PathBuf>), VehicleError> {
    let title = format!("{} — harmonic balance, level ×{level}", sc.name);
    std::fs::create_dir_all(dir).map_err(io(dir))?;
    let frf = v.frf_set(lines);
    let f = carvib_analysis::write_frf_outputs(&frf, dir, &title, overwrite)?;
    Ok((frf, f))
}

/// Task: part `p` of `parts` of a level's sweep into `w`; the last part of the level to
/// finish joins the parts and finishes the sweep (hybrid refinement, [`VehicleHbm::finish`])
/// and answers true (the level is swept).
fn sweep_part_of_level(
    v: &VehicleHbm,
    w: &LevelWork,
    level: f64,
    blocks: &[crate::solve::Blocks],
    (p, parts): (usize, &[std::ops::Range<usize>]),
    blocks_s: f64,
) -> bool {
    let tm = *w.started.get_or_init(std::time::Instant::now);
    let r = v.sweep_part(level, blocks, parts[p].clone());
    let mut done_parts = w.parts.lock().unwrap();
    done_parts.resize_with(parts.len(), || None);
    done_parts[p] = Some(r);
    if done_parts.iter().any(|x| x.is_none()) {
        return false;
    }
    let joined: Result<Vec<Line>, VehicleError> = done_parts
        .drain(..)
        .map(|x| x.expect("every part done"))
        .try_fold(Vec::new(), |mut all, part| {
            all.extend(part?);
            Ok(all)
        });
    drop(done_parts);
    let r = joined.map(|mut lines| {
        v.finish(level, blocks, &mut lines);
        (lines, blocks_s + tm.elapsed().as_secs_f64())
    });
    let _ = w.lines.set(r);
    true
}

/// [`run`] on at most `threads` threads. Tasks, in this order: every level's sweep parts
/// (the parts of [`VehicleHbm::sweep_parts`], joined by the last to finish); then
/// per level its FRF files and `threads` check tasks sharing its lines' Floquet and 2H
/// units; then per level its reports. Each task waits only for earlier ones, so the
/// threads take them in order without a deadlock; the results do not depend on
/// `threads` (every unit is computed as in the sequential code).
pub fn run_on(
    sc: &Scenario,
    out_dir: &Path,
    o: &RunOptions,
    threads: usize,
) -> Result<Outcome, VehicleError> {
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
    let dirs = level_dirs(out_dir, &levels);
    for dir in &dirs {
        carvib_analysis::check_writable(&["hbm.md", "hbm.json"].map(|n| dir.join(n)), o.overwrite)?;
    }
    let doubled = match o.checks {
        Checks::Off => None,
        _ => Some(checks::Doubled::new(&v, &o.hbm)?),
    };
    let threads = threads.max(1);
    let tm = std::time::Instant::now();
    let blocks = blocks_on(&v, threads);
    let blocks_s = tm.elapsed().as_secs_f64();
    let nl = levels.len();
    let work: Vec<LevelWork> = (0..nl).map(|_| LevelWork::default()).collect();
    let done = Mutex::new(Done {
        swept: vec![false; nl],
        checked: vec![0; nl],
        written: vec![false; nl],
    });
    let changed = Condvar::new();
    let wait = |ready: &dyn Fn(&Done) -> bool| {
        let mut d = done.lock().unwrap();
        while !ready(&d) {
            d = changed.wait(d).unwrap();
        }
    };
    let mark = |f: &dyn Fn(&mut Done)| {
        f(&mut done.lock().unwrap());
        changed.notify_all();
    };
    let reports: Vec<OnceLock<Reported>> = (0..nl).map(|_| OnceLock::new()).collect();
    // Task t: [0, nl·np) the levels' sweep parts (the last of a level's parts joins them);
    // then per level 1 + threads (FRF files, check tasks); then nl reports.
    let parts = v.sweep_parts();
    let np = parts.len();
    let per_level = 1 + threads;
    let tasks = nl * np + nl * per_level + nl;
    let next = AtomicUsize::new(0);
    let task = |t: usize| {
        if t < nl * np {
            let (l, p) = (t / np, t % np);
            if !sweep_part_of_level(&v, &work[l], levels[l], &blocks, (p, &parts), blocks_s) {
                return;
            }
            mark(&|d| d.swept[l] = true);
        } else if t < nl * np + nl * per_level {
            let (l, k) = ((t - nl * np) / per_level, (t - nl * np) % per_level);
            wait(&|d| d.swept[l]);
            let w = &work[l];
            let Some(Ok((lines, _))) = w.lines.get() else {
                // A failed sweep: nothing to check or write.
                mark(&|d| match k {
                    0 => d.written[l] = true,
                    _ => d.checked[l] += 1,
                });
                return;
            };
            if k == 0 {
                let r = write_level_frf(sc, &v, lines, &dirs[l], levels[l], o.overwrite);
                *w.frf.lock().unwrap() = Some(r);
                mark(&|d| d.written[l] = true);
                return;
            }
            let (_, _, units) = w.plan.get_or_init(|| {
                let on = checks::stability_lines(&v, lines, o.checks);
                let hidx = checks::harmonics_lines(&v, lines, o.checks);
                let units = hidx
                    .iter()
                    .map(|&i| Unit::Doubled(i))
                    .chain(on.iter().map(|&i| Unit::Floquet(i)))
                    .collect();
                (on, hidx, units)
            });
            loop {
                let u = w.next_unit.fetch_add(1, Ordering::Relaxed);
                let Some(&unit) = units.get(u) else { break };
                let tm = std::time::Instant::now();
                match unit {
                    Unit::Floquet(i) => {
                        let f = v.hbm_for(&lines[i]).floquet(&lines[i].solution);
                        w.floquet.lock().unwrap().push((i, f));
                    }
                    Unit::Doubled(i) => {
                        let d = doubled.as_ref().expect("2H units only with checks on");
                        let r = d.resolve(&v, &lines[i]).map(|(c, res)| (i, c, res));
                        w.doubled.lock().unwrap().push(r);
                    }
                }
                *w.checks_s.lock().unwrap() += tm.elapsed().as_secs_f64();
            }
            mark(&|d| d.checked[l] += 1);
        } else {
            let l = t - nl * np - nl * per_level;
            wait(&|d| d.checked[l] == threads && d.written[l]);
            if let Some(Ok((lines, wall))) = work[l].lines.get() {
                let r = level_report(sc, &v, o, (levels[l], *wall), lines, &dirs[l], &work[l]);
                let _ = reports[l].set(r);
            }
        }
    };
    std::thread::scope(|scope| {
        for _ in 0..threads.min(tasks) {
            scope.spawn(|| loop {
                let t = next.fetch_add(1, Ordering::Relaxed);
                if t >= tasks {
                    break;
                }
                task(t);
            });
        }
    });
    let mut files = Vec::new();
    let mut level_reports = Vec::new();
    for (w, r) in work.into_iter().zip(reports) {
        // A failed sweep has no report: its error comes first.
        if let Some(Err(e)) = w.lines.into_inner() {
            return Err(e);
        }
        let (rep, f) = r.into_inner().expect("every level reported")?;
        files.extend(f);
        level_reports.push(rep);
    }
    if many {
        files.extend(overlay(sc, &v, &level_reports, out_dir, o.overwrite)?);
    }
    Ok(Outcome {
        levels: level_reports,
        files,
        dofs: v.dofs,
        friction: v.friction_names.clone(),
        harmonics: v.hbm.fourier.harmonics,
        samples: v.hbm.fourier.samples,
    })
}

/// A level's hbm.md and hbm.json from its finished sweep, checks and FRF files.
fn level_report(
    sc: &Scenario,
    v: &VehicleHbm,
    o: &RunOptions,
    (level, wall): (f64, f64),
    lines: &[Line],
    dir: &Path,
    w: &LevelWork,
) -> Reported {
    let (frf, mut files) = w.frf.lock().unwrap().take().expect("the FRF task ran")?;
    let (on, hidx, _) = w.plan.get().expect("planned by the check tasks");
    let mut stab: Vec<Option<crate::Floquet>> = vec![None; lines.len()];
    for &(i, f) in w.floquet.lock().unwrap().iter() {
        stab[i] = Some(f);
    }
    let mut changes = vec![0.0; lines.len()];
    // A 2H re-solve that does not converge is a finding about the check, not a failed
    // run: it is reported (below) and the line counts as not checked.
    let mut not_checked = Vec::new();
    let mut stalled_2h = Vec::new();
    for r in w.doubled.lock().unwrap().drain(..) {
        match r {
            Ok((i, c, res)) => {
                changes[i] = c;
                if res > crate::vehicle::CONVERGED {
                    stalled_2h.push((lines[i].frequency_hz, res));
                }
            }
            Err(e) => not_checked.push(e.to_string()),
        }
    }
    stalled_2h.sort_by(|a, b| a.0.total_cmp(&b.0));
    // In line order, as the sequential check (the first line of the largest change).
    let (hcheck, hat) =
        checks::largest_change(hidx.iter().map(|&i| (changes[i], lines[i].frequency_hz)));
    let line_reports: Vec<LineReport> = lines
        .iter()
        .zip(&stab)
        .map(|(l, st)| LineReport {
            frequency_hz: l.frequency_hz,
            method: l.method,
            friction: l.friction,
            near_stick_onset: l.near_stick_onset,
            iterations: l.solution.iterations,
            residual: l.solution.residual,
            stuck_fraction: l.solution.stuck_fraction.clone(),
            distortion: line_distortion(v, l),
            harmonic_tail: checks::harmonic_tail(v, &l.solution),
            max_multiplier: st.map(|s| s.max_multiplier),
            neutral_multipliers: st.map(|s| s.neutral),
            stable: st.map(|s| s.stable),
        })
        .collect();
    let mut warnings = validity(v, lines, &line_reports, hcheck, sc);
    if !stalled_2h.is_empty() {
        let at: Vec<String> = stalled_2h
            .iter()
            .map(|(f, r)| format!("{f:.2} ({r:.1e})"))
            .collect();
        warnings.push(format!(
            "the 2H re-solve stalled short of convergence (relative residual) at {} Hz: the H-doubling change there is measured against an unconverged 2H solution",
            at.join(", ")
        ));
    }
    for e in not_checked {
        warnings.push(format!(
            "H convergence not checked on a line: the 2H re-solve failed ({e}); check with the time domain: `carvib run <scenario>`"
        ));
    }
    let rep = LevelReport {
        level,
        amplitude: v.amplitude * level,
        wall_s: wall,
        harmonics_check: hcheck,
        harmonics_checked_lines: hidx.len(),
        harmonics_check_at_hz: hat,
        harmonics_stalled: stalled_2h,
        checks: match o.checks {
            Checks::Local => "local",
            Checks::All => "all",
            Checks::Off => "off",
        },
        stability_checked_lines: on.len(),
        checks_wall_s: *w.checks_s.lock().unwrap(),
        lines: line_reports,
        warnings,
        frf,
    };
    let extra = ["hbm.md", "hbm.json"].map(|n| dir.join(n));
    std::fs::write(&extra[0], markdown(sc, v, &rep)).map_err(io(&extra[0]))?;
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
    Ok((rep, files))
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
        .filter(|r| r.residual > crate::vehicle::CONVERGED)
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
    let creep = stick_onset_lines(lines);
    if !creep.is_empty() {
        let why = match v.refinement {
            Some(_) => "the exact law's Newton did not converge there, so the smoothed law is kept",
            None => "`--friction hybrid` (the default) re-solves such lines with the exact law",
        };
        w.push(format!("smoothed friction within two lines of a whole-period stick at {} Hz ({why}): its creep at |v| < ε can put |H1| a few per cent off there (measured up to 6 % at ×0.5 on the front axle; docs/harmonic-balance.md); `--friction exact` (stick–slip without creep, slower) or {fallback}", creep.join(", ")));
    }
    w
}

/// The lines solved with the smoothed law near a whole-period stick
/// ([`Line::near_stick_onset`]; with hybrid friction: where the exact law's Newton
/// failed), as "%.2f" Hz.
pub fn stick_onset_lines(lines: &[Line]) -> Vec<String> {
    lines
        .iter()
        .filter(|l| l.near_stick_onset && l.friction == "smooth")
        .map(|l| format!("{:.2}", l.frequency_hz))
        .collect()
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
