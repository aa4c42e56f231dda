//! The harmonic-balance problem of a scenario: the model linearised about its static
//! equilibrium with the friction DOFs free (the "sliding" linearisation), plus one friction
//! element per friction DOF carrying the scene's breakaway and sliding levels (velocity-
//! regularised by default, Jenkins on request) and one vertical-force element per tyre
//! (quadratic spring, lift-off); the rig's stepped-sine input and lines.
//! `carvib frf --harmonic-balance`.

use crate::elements::Element;
use crate::linear::{LinearModel, C64};
use crate::solve::{ContinuationOptions, Hbm, HbmError, Parameter, Solution};
use carvib_mech::frf::FrfInput;
use carvib_mech::linear::FrictionMode;
use carvib_mech::Mechanism;
use carvib_model::{PostDrive, Rig, Scenario};
use carvib_signal::{FrfChannel, FrfSet};
use nalgebra::DMatrix;
use std::f64::consts::PI;

#[derive(Debug, thiserror::Error)]
pub enum VehicleError {
    #[error(transparent)]
    Rig(#[from] carvib_rig::Error),
    #[error(transparent)]
    Analysis(#[from] carvib_analysis::Error),
    #[error("cannot assemble the model")]
    Mechanism(#[from] carvib_mech::MechError),
    #[error(transparent)]
    Hbm(#[from] HbmError),
    #[error("harmonic balance needs a sine excitation: this four-post drive is a {drive} (use the time domain, `carvib run`)")]
    NotSineDrive { drive: &'static str },
    #[error("harmonic balance needs a sine rig (`[hydropuls]` or a four-post stepped sine); this scenario's rig is {rig} (use the time domain, `carvib run`)")]
    NotSineRig { rig: &'static str },
    #[error("harmonic balance: the level continuation at {frequency_hz:.3} Hz stopped at {reached:.4e} of {level:.4e} ({points} points)")]
    LevelContinuationStopped {
        frequency_hz: f64,
        reached: f64,
        level: f64,
        points: usize,
    },
    #[error("--levels: expected factors > 0, found {0}")]
    Level(f64),
    // The OS cause in the message and not as a source: a `{:#}` chain prints it once.
    #[error("{}: {cause}", path.display())]
    Io {
        path: std::path::PathBuf,
        cause: std::io::Error,
    },
    #[error("plot {}: {cause}", path.display())]
    Plot {
        path: std::path::PathBuf,
        cause: carvib_plot::PlotError,
    },
}

/// Newton iterations of an exact-friction attempt on a line before the smooth law is used.
pub const EXACT_ITERATIONS: usize = 15;

/// `--friction hybrid|smooth|exact` (the laws a user chooses between; the others are
/// checks).
impl std::str::FromStr for FrictionTreatment {
    type Err = String;
    fn from_str(s: &str) -> Result<FrictionTreatment, String> {
        match s {
            "hybrid" => Ok(FrictionTreatment::Hybrid),
            "smooth" => Ok(FrictionTreatment::Smooth),
            "exact" => Ok(FrictionTreatment::Exact),
            _ => Err(format!("expected hybrid, smooth or exact, found {s:?}")),
        }
    }
}

/// How the friction DOFs enter.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum FrictionTreatment {
    /// The default: the sweep with [`Self::Smooth`], then, on the lines within two lines of
    /// a strut's whole-period stick beginning or ending ([`VehicleHbm::stick_onset`], where
    /// the smooth law's creep misses the time domain by 3–6 %), Newton on the exact law
    /// ([`Self::Exact`]) from the smooth solution; a line where that fails keeps the smooth
    /// solution (`Line::friction` says which). The exact law's accuracy at the smooth
    /// law's cost: the exact law's Newton runs on a few lines per level.
    Hybrid,
    /// Velocity-regularised friction with the scene's levels (smooth, Newton converges on
    /// every line; its stick is a creep at |v| < ε).
    Smooth,
    /// Exact stick–slip friction (DLFT, [`Element::Exact`]) with the scene's levels: the
    /// time domain's law (rigid stick up to the breakaway level, sliding at the kinetic
    /// one). Where Newton fails on a line, the line is solved with [`Self::Smooth`] and
    /// Newton on the exact law restarted from that; failing again, the line keeps the
    /// smooth solution (`Line::friction` says which).
    Exact,
    /// Jenkins sliders with the scene's levels (exact stick; Newton stalls on the vehicle
    /// where a strut starts to slip — see docs/harmonic-balance.md).
    Jenkins,
    /// No friction force (checks against `carvib frf --linear --sliding`).
    Removed,
    /// Jenkins sliders that never break away (checks against the stuck linearisation).
    NeverSlip,
}

#[derive(Debug, Clone)]
pub struct HbmOptions {
    /// Harmonics H.
    pub harmonics: usize,
    /// Time samples per period of the AFT.
    pub samples: usize,
    /// Jenkins spring = this factor × the friction DOF's diagonal stiffness.
    pub slider_stiffness_factor: f64,
    pub friction: FrictionTreatment,
    /// Smooth friction: regularisation velocity ε [m/s].
    pub epsilon: f64,
    /// Smooth friction: Stribeck velocity / ε (the bump is sized so the law peaks at the
    /// breakaway level; it must be wide enough for the tanh to have risen first).
    pub stribeck_factor: f64,
    /// Exact friction: DLFT penalty ε_p = this factor × the slider's condensed dynamic
    /// stiffness 1/|R_ii| at the first harmonic of the middle line (conditioning only).
    pub penalty_factor: f64,
    /// Line spacing [Hz] instead of the rig's steps.
    pub resolution_hz: Option<f64>,
    /// Tyre vertical force elements (quadratic spring, lift-off); off = linear tyres.
    pub tyres: bool,
    /// Newton's relative residual tolerance ([`Hbm::tolerance`]): [`CONVERGED`], the
    /// report's threshold for a converged line (front ×1: |H1| within 1.4e-9 of the peak
    /// of the 1e-10 solution, 15 % less CPU for the sweep).
    pub tolerance: f64,
}

impl Default for HbmOptions {
    fn default() -> Self {
        HbmOptions {
            harmonics: 15,
            samples: 256,
            slider_stiffness_factor: 1e3,
            epsilon: 1e-3,
            stribeck_factor: 4.0,
            friction: FrictionTreatment::Hybrid,
            penalty_factor: 10.0,
            resolution_hz: None,
            tyres: true,
            tolerance: CONVERGED,
        }
    }
}

/// A scenario's harmonic-balance problem.
#[derive(Clone)]
pub struct VehicleHbm {
    pub hbm: Hbm,
    /// With exact friction: the same problem with the smooth law, for the lines where
    /// Newton fails with the exact one.
    pub fallback: Option<Hbm>,
    /// With hybrid friction: the same problem with the exact law, for the lines near a
    /// whole-period stick ([`VehicleHbm::refine`]).
    pub refinement: Option<Hbm>,
    pub input: FrfInput,
    /// Input amplitude at level 1 (post stroke [m]).
    pub amplitude: f64,
    /// Lines [Hz].
    pub lines: Vec<f64>,
    pub output_names: Vec<String>,
    /// Name of each nonlinear element: the friction DOFs' joints (the time domain's
    /// stuck-fraction names), then "tyre <name>" (stuck = in contact).
    pub friction_names: Vec<String>,
    /// Kept DOFs.
    pub dofs: usize,
    /// Friction law of `hbm` (as [`Line::friction`]).
    pub friction: &'static str,
}

/// One line of a sweep.
#[derive(Debug, Clone)]
pub struct Line {
    pub frequency_hz: f64,
    pub solution: Solution,
    /// How it was reached: "newton" from the previous line, "arclength" (frequency
    /// continuation from the previous line) around a turning point / a switch Newton could
    /// not make, or "level continuation" from a small, fully stuck level; with exact
    /// friction also "newton from the smooth law" (Newton on the exact law from the
    /// smooth law's solution of the line); with hybrid friction [`REFINED`] (the sweep's
    /// Newton, then the exact law's from it; a refined line the sweep reached otherwise
    /// keeps the sweep's method).
    pub method: &'static str,
    /// Friction law of the solution: "exact" (DLFT), "smooth" (regularised; as the
    /// fall-back of exact friction where Newton failed), "jenkins", "removed",
    /// "never slipping".
    pub friction: &'static str,
    /// Within two lines of a strut's whole-period stick beginning or ending in the sweep
    /// ([`VehicleHbm::stick_onset`]; before a hybrid refinement).
    pub near_stick_onset: bool,
}

/// Output factor from displacement to the FRF written (as `carvib frf --linear`).
fn output_factor(input: &FrfInput, omega: f64) -> f64 {
    match input {
        FrfInput::Force { .. } => -omega * omega,
        FrfInput::Road { .. } => 1.0,
    }
}

/// The post amplitude of a sine rig (stepped sine on the four posts / hydropuls); every
/// other rig or drive is refused with the time-domain fall-back.
fn sine_amplitude(sc: &Scenario) -> Result<f64, VehicleError> {
    Ok(match &sc.rig {
        Rig::FourPost(fp) => match &fp.drive {
            PostDrive::SteppedSine { amplitude, .. } => *amplitude,
            PostDrive::Multisine { .. } => {
                return Err(VehicleError::NotSineDrive { drive: "multisine" })
            }
            PostDrive::Road(_) => return Err(VehicleError::NotSineDrive { drive: "road" }),
            PostDrive::Table(_) => {
                return Err(VehicleError::NotSineDrive {
                    drive: "table of post motions",
                })
            }
        },
        Rig::None => {
            return Err(VehicleError::NotSineRig {
                rig: "missing (the scene has no rig)",
            })
        }
        Rig::Shaker(_) => return Err(VehicleError::NotSineRig { rig: "a shaker" }),
        Rig::Drive(_) => return Err(VehicleError::NotSineRig { rig: "a drive" }),
    })
}

/// The element of one friction DOF with levels `f` under `o`'s treatment (`kt`: the
/// Jenkins spring).
fn friction_element(o: &HbmOptions, f: &carvib_model::DryFriction, kt: f64) -> Element {
    match o.friction {
        FrictionTreatment::Exact => Element::Exact {
            static_level: f.static_level,
            kinetic_level: f.kinetic_level,
            penalty: 0.0, // set below, from the condensed model
            stiffness: kt,
        },
        FrictionTreatment::Smooth | FrictionTreatment::Hybrid => Element::smooth_coulomb(
            f.static_level,
            f.kinetic_level,
            o.epsilon,
            o.stribeck_factor * o.epsilon,
        ),
        FrictionTreatment::Jenkins => Element::Jenkins {
            stiffness: kt,
            static_level: f.static_level,
            kinetic_level: f.kinetic_level,
        },
        FrictionTreatment::Removed => Element::Zero,
        FrictionTreatment::NeverSlip => Element::Jenkins {
            stiffness: kt,
            static_level: f64::INFINITY,
            kinetic_level: f64::INFINITY,
        },
    }
}

/// Parts of a sweep solved independently (on the cores by `carvib frf`), and the fewest
/// lines a part has.
pub const SWEEP_PARTS: usize = 2;
pub const MIN_PART_LINES: usize = 20;

/// `Line::method` of a hybrid line the sweep reached by Newton and the exact law refined.
pub const REFINED: &str = "newton, refined by the exact law";

/// Relative residual below which a line counts as converged (above it the report calls
/// the line stalled).
pub const CONVERGED: f64 = 1e-8;

/// Points of the first arclength attempt between two lines, and of the last resort.
pub const ARC_POINTS: usize = 80;
pub const ARC_POINTS_LAST: usize = 400;

/// The problems of `o.friction` on `model` with `elements` (the first `frictions.len()`
/// the friction DOFs', with their levels and Jenkins springs): the sweep's, exact
/// friction's smooth fall-back, hybrid friction's exact refinement.
fn the_laws(
    o: &HbmOptions,
    model: LinearModel,
    elements: Vec<Element>,
    lines: &[f64],
    frictions: &[(carvib_model::DryFriction, f64)],
) -> Result<(Hbm, Option<Hbm>, Option<Hbm>), VehicleError> {
    // The exact law's penalty is scaled by the slider's condensed dynamic stiffness at the
    // middle line.
    let mid = lines.get(lines.len() / 2).copied().unwrap_or(1.0);
    let r = model.block(2.0 * PI * mid).r;
    // The problem with the friction DOFs' elements of `law` (None: as given).
    let problem = |law: Option<FrictionTreatment>| -> Result<Hbm, VehicleError> {
        let mut els = elements.clone();
        if let Some(law) = law {
            let lo = HbmOptions {
                friction: law,
                ..o.clone()
            };
            for (i, (f, kt)) in frictions.iter().enumerate() {
                els[i] = friction_element(&lo, f, *kt);
                if let Element::Exact { penalty, .. } = &mut els[i] {
                    *penalty = o.penalty_factor / r[(i, i)].norm().max(1e-300);
                }
            }
        }
        let mut h = Hbm::new(model.clone(), els, o.harmonics, o.samples)?;
        h.tolerance = o.tolerance;
        // An exact-friction attempt that needs more Newton steps than EXACT_ITERATIONS
        // goes to the smooth law (a stalled exact attempt is the exact sweep's main cost).
        if law == Some(FrictionTreatment::Exact) {
            h.max_iterations = EXACT_ITERATIONS;
        }
        Ok(h)
    };
    let (exact, smooth) = (
        || problem(Some(FrictionTreatment::Exact)),
        || problem(Some(FrictionTreatment::Smooth)),
    );
    Ok(match o.friction {
        FrictionTreatment::Exact => (exact()?, Some(smooth()?), None),
        FrictionTreatment::Hybrid => (smooth()?, None, Some(exact()?)),
        _ => (problem(None)?, None, None),
    })
}

impl VehicleHbm {
    pub fn new(sc: &Scenario, o: &HbmOptions) -> Result<VehicleHbm, VehicleError> {
        let amplitude = sine_amplitude(sc)?;
        let mech = Mechanism::new(&sc.model)?;
        let rig = carvib_rig::build_rig(
            sc,
            &carvib_rig::RigOptions {
                threads: 1,
                ..Default::default()
            },
        )?;
        let input = rig
            .declaration(sc)
            .linear_input
            .map_err(carvib_rig::Error::from)?;
        let lines = carvib_rig::linear_lines(sc, rig.as_ref(), o.resolution_hz)?;
        let lin = mech.linearize(FrictionMode::Sliding);
        let iv = mech.input_vector(&lin, &input);
        let rows = mech.sensor_rows(&lin);
        let n = lin.kept.len();
        let fdofs: Vec<(usize, usize)> = lin
            .kept
            .iter()
            .enumerate()
            .filter(|(_, &d)| mech.dofs[d].friction.is_some())
            .map(|(c, &d)| (c, d))
            .collect();
        let mut g = DMatrix::zeros(fdofs.len(), n);
        let mut elements = Vec::new();
        let mut frictions = Vec::new();
        let mut friction_names = Vec::new();
        for (i, &(c, d)) in fdofs.iter().enumerate() {
            g[(i, c)] = 1.0;
            let f = mech.dofs[d].friction.unwrap();
            let kt = o.slider_stiffness_factor * lin.k[(c, c)].abs();
            elements.push(friction_element(o, &f, kt));
            frictions.push((f, kt));
            friction_names.push(
                mech.dofs[d]
                    .joint
                    .map(|j| sc.model.joints[j].name.clone())
                    .unwrap_or_else(|| mech.dofs[d].name.clone()),
            );
        }
        // Tyres: x = (road rise under the tyre) − (wheel centre rise), the deflection change.
        let mut tyre_rows = Vec::new();
        let mut s_in = vec![0.0; fdofs.len()];
        if o.tyres {
            for (t, te) in mech.tyres.iter().enumerate() {
                let z = carvib_model::Vector3::z();
                let row = -mech.point_row(&lin, te.wheel, &sc.model.bodies[te.wheel].cog, &z);
                let sign = match &input {
                    FrfInput::Road { tyres } => tyres
                        .iter()
                        .find(|(i, _)| *i == t)
                        .map(|x| x.1)
                        .unwrap_or(0.0),
                    FrfInput::Force { .. } => 0.0,
                };
                let fz = te.static_load.0;
                let rho = te.model.static_deflection(fz);
                let k = te.model.vertical_stiffness_at(rho);
                let h = 1e-4 * rho.max(1e-6);
                let q = (te.model.vertical_stiffness_at(rho + h)
                    - te.model.vertical_stiffness_at(rho - h))
                    / (4.0 * h);
                elements.push(Element::TyreVertical {
                    preload: fz,
                    stiffness: k,
                    quadratic: q,
                    damping: te.model.vertical_damping(),
                });
                tyre_rows.push(row);
                s_in.push(sign);
                friction_names.push(format!("tyre {}", te.name));
            }
        }
        let n_friction = fdofs.len();
        let mut g = g.resize_vertically(n_friction + tyre_rows.len(), 0.0);
        for (i, r) in tyre_rows.iter().enumerate() {
            g.set_row(n_friction + i, &r.transpose());
        }
        let outputs = DMatrix::from_fn(rows.len(), n, |i, j| rows[i].row[j]);
        let model = LinearModel {
            m: lin.m.clone(),
            c: lin.c.clone(),
            k: lin.k.clone(),
            bk: iv.bk,
            bc: iv.bc,
            s: nalgebra::DVector::from_vec(s_in),
            g,
            outputs,
        };
        let (hbm, fallback, refinement) = the_laws(o, model, elements, &lines, &frictions)?;
        Ok(VehicleHbm {
            hbm,
            fallback,
            refinement,
            friction: match o.friction {
                FrictionTreatment::Exact => "exact",
                FrictionTreatment::Hybrid => "smooth",
                FrictionTreatment::Smooth => "smooth",
                FrictionTreatment::Jenkins => "jenkins",
                FrictionTreatment::Removed => "removed",
                FrictionTreatment::NeverSlip => "never slipping",
            },
            input,
            amplitude,
            lines,
            output_names: rows.iter().map(|r| r.name.clone()).collect(),
            friction_names,
            dofs: n,
        })
    }

    /// Periodic solutions on every line at `level` × the scenario's amplitude: the lines
    /// in [`SWEEP_PARTS`] parts ([`VehicleHbm::sweep_parts`]), each swept up in frequency
    /// from its first line ([`VehicleHbm::sweep_part`]; `carvib frf` runs the parts on
    /// the cores), then with hybrid friction the lines near a whole-period stick refined
    /// with the exact law ([`VehicleHbm::refine`]).
    pub fn sweep(&self, level: f64) -> Result<Vec<Line>, VehicleError> {
        self.sweep_with(level, &self.line_blocks())
    }

    /// The condensed matrices of every line ([`VehicleHbm::blocks`]): they do not depend
    /// on the level, so a level sweep computes them once ([`VehicleHbm::sweep_with`]).
    pub fn line_blocks(&self) -> Vec<crate::solve::Blocks> {
        self.lines
            .iter()
            .map(|&f| self.blocks(2.0 * PI * f))
            .collect()
    }

    /// The condensed matrices at `omega`, with the exact law's slider blocks whenever one
    /// of the problems has the exact law (the others do not read them).
    pub fn blocks(&self, omega: f64) -> crate::solve::Blocks {
        self.refinement.as_ref().unwrap_or(&self.hbm).blocks(omega)
    }

    /// [`VehicleHbm::sweep`] with the lines' blocks given ([`VehicleHbm::line_blocks`]).
    pub fn sweep_with(
        &self,
        level: f64,
        blocks: &[crate::solve::Blocks],
    ) -> Result<Vec<Line>, VehicleError> {
        let mut lines = Vec::new();
        for part in self.sweep_parts() {
            lines.extend(self.sweep_part(level, blocks, part)?);
        }
        self.finish(level, blocks, &mut lines);
        Ok(lines)
    }

    /// The lines' index ranges swept independently: [`SWEEP_PARTS`] equal parts (fewer
    /// when there are fewer than [`MIN_PART_LINES`] lines per part). Each part starts
    /// from the linear solution at its first line, as each block of the time domain's
    /// stepped sine starts from the static state; the parts do not depend on the cores.
    pub fn sweep_parts(&self) -> Vec<std::ops::Range<usize>> {
        let n = self.lines.len();
        let parts = (n / MIN_PART_LINES).clamp(1, SWEEP_PARTS);
        let size = n.div_ceil(parts).max(1);
        (0..n).step_by(size).map(|a| a..(a + size).min(n)).collect()
    }

    /// Periodic solutions on the lines `part` at `level`, swept up in frequency: Newton
    /// from the secant prediction of the two previous lines, and pseudo-arclength
    /// continuation from the previous line where that fails (turning points, stick–slip
    /// switches). With exact friction the continuations are the smooth law's (see the
    /// comment in the loop).
    pub fn sweep_part(
        &self,
        level: f64,
        blocks: &[crate::solve::Blocks],
        part: std::ops::Range<usize>,
    ) -> Result<Vec<Line>, VehicleError> {
        let u = self.amplitude * level;
        let mut out: Vec<Line> = Vec::new();
        // The last factorised Jacobian, reused (chord steps) on the next line.
        let mut jacobian = None;
        for (&f, b) in self.lines[part.clone()].iter().zip(&blocks[part]) {
            let om = 2.0 * PI * f;
            let guess = match out.len() {
                0 => self.hbm.linear_guess(b, u),
                1 => out[0].solution.coef.clone(),
                k => {
                    let (a, c) = (&out[k - 2].solution, &out[k - 1].solution);
                    let t = (om - c.omega) / (c.omega - a.omega);
                    &c.coef + t * (&c.coef - &a.coef)
                }
            };
            let prev = out.last().map(|l: &Line| &l.solution);
            let (solution, method, friction) = match &self.fallback {
                None => {
                    let (s, m) = self.solve_line(&self.hbm, b, u, &guess, prev, &mut jacobian)?;
                    (s, m, self.friction)
                }
                // Exact friction: Newton only (its continuations cost ~100× a line); where
                // it fails, the smooth law's solution of the line, then Newton on the
                // exact law again from it; failing that the line keeps the smooth law.
                Some(fb) => match self.hbm.solve_reusing(b, u, &guess, &mut jacobian) {
                    Ok(s) => (s, "newton", self.friction),
                    Err(_) => {
                        jacobian = None;
                        let (smooth, m) = self.solve_line(fb, b, u, &guess, prev, &mut None)?;
                        match self.hbm.solve(b, u, &smooth.coef) {
                            Ok(s) => (s, "newton from the smooth law", self.friction),
                            Err(_) => (smooth, m, "smooth"),
                        }
                    }
                },
            };
            out.push(Line {
                frequency_hz: f,
                solution,
                method,
                friction,
                near_stick_onset: false,
            });
        }
        Ok(out)
    }

    /// The swept parts joined: the lines near a whole-period stick marked
    /// ([`Line::near_stick_onset`]), then with hybrid friction the smooth ones among them
    /// re-solved by Newton on the exact law ([`VehicleHbm::refine`]).
    pub fn finish(&self, level: f64, blocks: &[crate::solve::Blocks], lines: &mut [Line]) {
        for i in self.stick_onset(lines) {
            lines[i].near_stick_onset = true;
        }
        self.refine(level, blocks, lines);
    }

    /// Hybrid friction: each smooth line marked near a whole-period stick re-solved by
    /// Newton on the exact law, from its smooth solution and, where that does not
    /// converge, from the previous line's exact one (the exact sweep's start); the
    /// converged result is kept, else the one with the smaller residual (a stalled
    /// solution carries its residual: the report flags it), else the line stays smooth.
    /// Each run of consecutive marked lines is one task; the runs are shared by the cores
    /// (the result does not depend on how many). No-op for the other laws.
    pub fn refine(&self, level: f64, blocks: &[crate::solve::Blocks], lines: &mut [Line]) {
        let Some(exact) = &self.refinement else {
            return;
        };
        let u = self.amplitude * level;
        let marked = |l: &Line| l.near_stick_onset && l.friction == "smooth";
        let mut runs: Vec<std::ops::Range<usize>> = Vec::new();
        for i in (0..lines.len()).filter(|&i| marked(&lines[i])) {
            match runs.last_mut() {
                Some(r) if r.end == i => r.end = i + 1,
                _ => runs.push(i..i + 1),
            }
        }
        let refine_run = |run: std::ops::Range<usize>| -> Vec<(usize, Option<Solution>)> {
            let mut out: Vec<(usize, Option<Solution>)> = Vec::new();
            for i in run.clone() {
                let b = &blocks[i];
                let mut best = exact.solve(b, u, &lines[i].solution.coef).ok();
                let converged = best.as_ref().is_some_and(|s| s.residual <= CONVERGED);
                // The previous line's exact solution: refined in this run, or exact already.
                let prev = match out.last() {
                    Some((_, s)) => s.as_ref(),
                    None => {
                        (i > 0 && lines[i - 1].friction == "exact").then(|| &lines[i - 1].solution)
                    }
                };
                if let (false, Some(p)) = (converged, prev) {
                    let again = exact.solve(b, u, &p.coef).ok();
                    if let Some(a) = again {
                        if best.as_ref().is_none_or(|b| a.residual < b.residual) {
                            best = Some(a);
                        }
                    }
                }
                out.push((i, best));
            }
            out
        };
        let threads = std::thread::available_parallelism().map_or(1, |n| n.get());
        let next = std::sync::atomic::AtomicUsize::new(0);
        let results: Vec<(usize, Option<Solution>)> = std::thread::scope(|scope| {
            let workers: Vec<_> = (0..threads.min(runs.len()))
                .map(|_| {
                    scope.spawn(|| {
                        let mut mine = Vec::new();
                        loop {
                            let r = next.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                            let Some(run) = runs.get(r) else { break };
                            mine.extend(refine_run(run.clone()));
                        }
                        mine
                    })
                })
                .collect();
            workers
                .into_iter()
                .flat_map(|w| w.join().expect("refinement thread"))
                .collect()
        });
        for (i, s) in results {
            if let Some(s) = s {
                lines[i].solution = s;
                // A line the sweep reached by plain Newton keeps that: the refinement is
                // not a fold or a switch (the local checks look for those).
                if lines[i].method == "newton" {
                    lines[i].method = REFINED;
                }
                lines[i].friction = "exact";
            }
        }
    }

    /// Lines within two lines of a strut's whole-period stick beginning or ending: where
    /// the smoothed law's creep was measured to miss the time domain by 3–6 % (session 5;
    /// the exact law meets it there).
    pub fn stick_onset(&self, lines: &[Line]) -> Vec<usize> {
        let struts: Vec<usize> = (0..self.friction_names.len())
            .filter(|&j| !self.friction_names[j].starts_with("tyre "))
            .collect();
        let whole = |i: usize, j: usize| lines[i].solution.stuck_fraction[j] >= 1.0;
        let n = lines.len();
        let mut near = vec![false; n];
        for i in 1..n {
            if struts.iter().any(|&j| whole(i, j) != whole(i - 1, j)) {
                for k in i.saturating_sub(2)..(i + 2).min(n) {
                    near[k] = true;
                }
            }
        }
        (0..n).filter(|&i| near[i]).collect()
    }

    /// One line with `hbm`: Newton from `guess`; where that fails (a stick–slip switch or
    /// a turning point between the lines), in order of cost: Newton from the previous
    /// line's solution `prev` (as the stepped sine starts each step from the last steady
    /// state; when `guess` was extrapolated from it, and kept only if converged — a
    /// stalled restart is left to the continuations, which reach the root); arclength in
    /// frequency from `prev` (through a turning point; at most 80 points — a longer branch
    /// between two lines 0.2 Hz apart is a stick–slip staircase the step control crawls
    /// along: with 400 points it cost ~6 s CPU on the rear scenario ×1 at 5.6 Hz before it
    /// gave up); failing that (and on the first line), from a level so small that every
    /// slider sticks (a linear problem) up in level; failing that, the arclength with
    /// [`ARC_POINTS_LAST`] points.
    fn solve_line(
        &self,
        hbm: &Hbm,
        b: &crate::solve::Blocks,
        u: f64,
        guess: &nalgebra::DVector<f64>,
        prev: Option<&Solution>,
        jacobian: &mut Option<crate::solve::Factorised>,
    ) -> Result<(Solution, &'static str), VehicleError> {
        let om = b.omega;
        match hbm.solve_reusing(b, u, guess, jacobian) {
            Ok(s) => Ok((s, "newton")),
            Err(e) => {
                *jacobian = None;
                if let Some(p) = prev.filter(|p| p.coef != *guess) {
                    match hbm.solve(b, u, &p.coef) {
                        Ok(s) if s.residual <= hbm.tolerance => {
                            return Ok((s, "newton from the previous line"))
                        }
                        _ => {}
                    }
                }
                let arc = |points: usize| {
                    prev.and_then(|prev| {
                        let br = hbm
                            .continuation(
                                Parameter::Frequency,
                                prev,
                                om,
                                &ContinuationOptions {
                                    step: 0.05,
                                    max_step: 0.25,
                                    min_step: 1e-6,
                                    max_points: points,
                                },
                            )
                            .ok()?;
                        let last = br.last()?.solution.clone();
                        ((last.omega - om).abs() <= 1e-9 * om).then_some(last)
                    })
                };
                if let Some(s) = arc(ARC_POINTS) {
                    return Ok((s, "arclength"));
                }
                if let Ok(s) = self.solve_from_small_level(hbm, b, u) {
                    return Ok((s, "level continuation"));
                }
                // The last resort: the long arclength (the exact law's smooth fall-back
                // at front ×2, 5.2 Hz, needs it: the level continuation fails there).
                match arc(ARC_POINTS_LAST) {
                    Some(s) => Ok((s, "arclength")),
                    None => Err(e.into()),
                }
            }
        }
    }

    /// The problem a line was solved with (the smooth fall-back or `hbm`).
    pub fn hbm_for(&self, line: &Line) -> &Hbm {
        match line.friction {
            "smooth" => self.fallback.as_ref().unwrap_or(&self.hbm),
            "exact" => self.refinement.as_ref().unwrap_or(&self.hbm),
            _ => &self.hbm,
        }
    }

    /// The solution at level `u` on `b`'s frequency by pseudo-arclength continuation in
    /// the level from 10⁻³·u.
    fn solve_from_small_level(
        &self,
        hbm: &Hbm,
        b: &crate::solve::Blocks,
        u: f64,
    ) -> Result<Solution, VehicleError> {
        let u0 = 1e-3 * u;
        let s0 = hbm.solve(b, u0, &hbm.linear_guess(b, u0))?;
        let br = hbm.continuation(
            Parameter::Level,
            &s0,
            u,
            &ContinuationOptions {
                step: 0.02,
                max_step: 0.1,
                min_step: 1e-7,
                max_points: 2000,
            },
        )?;
        let last = br.last().unwrap().solution.clone();
        if (last.level - u).abs() > 1e-9 * u {
            return Err(VehicleError::LevelContinuationStopped {
                frequency_hz: b.omega / (2.0 * PI),
                reached: last.level,
                level: u,
                points: br.len(),
            });
        }
        Ok(last)
    }

    /// First-harmonic FRF (the unit of `carvib frf --linear`) of output `o` on a line.
    pub fn h1(&self, line: &Line, o: usize) -> C64 {
        let s = &line.solution;
        s.outputs[o][1] / s.level * output_factor(&self.input, s.omega)
    }

    /// Harmonic distortion of output `o`'s acceleration: √(Σ_{k≥2} |A_k|²)/|A_1| — the
    /// quantity the stepped-sine fit reports as residual RMS over |A|/√2.
    pub fn distortion(&self, line: &Line, o: usize) -> f64 {
        let y = &line.solution.outputs[o];
        let a = |k: usize| (k * k) as f64 * y[k].norm();
        let hi: f64 = (2..y.len()).map(|k| a(k).powi(2)).sum();
        hi.sqrt() / a(1).max(1e-300)
    }

    /// The sweep as carvib's FRF set (estimator "harmonic_balance").
    pub fn frf_set(&self, lines: &[Line]) -> FrfSet {
        let f: Vec<f64> = lines.iter().map(|l| l.frequency_hz).collect();
        let channels = self
            .output_names
            .iter()
            .enumerate()
            .map(|(o, name)| {
                let h: Vec<C64> = lines.iter().map(|l| self.h1(l, o)).collect();
                FrfChannel::from_complex(name, self.input.unit(), f.clone(), &h)
            })
            .collect();
        let estimator = format!(
            "harmonic_balance (H = {}, N = {})",
            self.hbm.fourier.harmonics, self.hbm.fourier.samples
        );
        let resolution_hz = if f.len() > 1 { f[1] - f[0] } else { 0.0 };
        let (input_name, input_unit) = match self.input {
            FrfInput::Force { .. } => ("shaker_force", "N"),
            FrfInput::Road { .. } => ("post_acceleration", "m/s^2"),
        };
        FrfSet::new(channels, estimator, resolution_hz, 1).with_input(input_name, input_unit)
    }
}
