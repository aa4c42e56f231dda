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

/// How the friction DOFs enter.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum FrictionTreatment {
    /// Velocity-regularised friction with the scene's levels (the default: smooth, Newton
    /// converges on every line).
    Smooth,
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
    /// Line spacing [Hz] instead of the rig's steps.
    pub resolution_hz: Option<f64>,
    /// Tyre vertical force elements (quadratic spring, lift-off); off = linear tyres.
    pub tyres: bool,
}

impl Default for HbmOptions {
    fn default() -> Self {
        HbmOptions {
            harmonics: 15,
            samples: 256,
            slider_stiffness_factor: 1e3,
            epsilon: 1e-3,
            stribeck_factor: 4.0,
            friction: FrictionTreatment::Smooth,
            resolution_hz: None,
            tyres: true,
        }
    }
}

/// A scenario's harmonic-balance problem.
#[derive(Clone)]
pub struct VehicleHbm {
    pub hbm: Hbm,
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
}

/// One line of a sweep.
#[derive(Debug, Clone)]
pub struct Line {
    pub frequency_hz: f64,
    pub solution: Solution,
    /// How it was reached: "newton" from the previous line, "arclength" (frequency
    /// continuation from the previous line) around a turning point / a switch Newton could
    /// not make, or "level continuation" from a small, fully stuck level.
    pub method: &'static str,
}

/// Output factor from displacement to the FRF written (as `carvib frf --linear`).
fn output_factor(input: &FrfInput, omega: f64) -> f64 {
    match input {
        FrfInput::Force { .. } => -omega * omega,
        FrfInput::Road { .. } => 1.0,
    }
}

impl VehicleHbm {
    pub fn new(sc: &Scenario, o: &HbmOptions) -> Result<VehicleHbm, VehicleError> {
        let amplitude = match &sc.rig {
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
        };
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
        let mut friction_names = Vec::new();
        for (i, &(c, d)) in fdofs.iter().enumerate() {
            g[(i, c)] = 1.0;
            let f = mech.dofs[d].friction.unwrap();
            let kt = o.slider_stiffness_factor * lin.k[(c, c)].abs();
            elements.push(match o.friction {
                FrictionTreatment::Smooth => Element::smooth_coulomb(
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
            });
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
        let hbm = Hbm::new(model, elements, o.harmonics, o.samples)?;
        Ok(VehicleHbm {
            hbm,
            input,
            amplitude,
            lines,
            output_names: rows.iter().map(|r| r.name.clone()).collect(),
            friction_names,
            dofs: n,
        })
    }

    /// Periodic solutions on every line at `level` × the scenario's amplitude, swept up in
    /// frequency: Newton from the secant prediction of the two previous lines, and
    /// pseudo-arclength continuation from the previous line where that fails (turning
    /// points, stick–slip switches).
    pub fn sweep(&self, level: f64) -> Result<Vec<Line>, VehicleError> {
        self.sweep_with(level, &self.line_blocks())
    }

    /// The condensed matrices of every line ([`Hbm::blocks`]): they do not depend on the
    /// level, so a level sweep computes them once ([`VehicleHbm::sweep_with`]).
    pub fn line_blocks(&self) -> Vec<crate::solve::Blocks> {
        self.lines
            .iter()
            .map(|&f| self.hbm.blocks(2.0 * PI * f))
            .collect()
    }

    /// [`VehicleHbm::sweep`] with the lines' blocks given ([`VehicleHbm::line_blocks`]).
    pub fn sweep_with(
        &self,
        level: f64,
        blocks: &[crate::solve::Blocks],
    ) -> Result<Vec<Line>, VehicleError> {
        let u = self.amplitude * level;
        let mut out: Vec<Line> = Vec::new();
        // The last factorised Jacobian, reused (chord steps) on the next line.
        let mut jacobian = None;
        for (&f, b) in self.lines.iter().zip(blocks) {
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
            let (solution, method) = match self.hbm.solve_reusing(b, u, &guess, &mut jacobian) {
                Ok(s) => (s, "newton"),
                Err(e) => {
                    jacobian = None;
                    // Around a turning point or a stick–slip switch: arclength from the
                    // previous line; failing that (and on the first line), from a level
                    // so small that every slider sticks (a linear problem) up in level.
                    let arc = out.last().and_then(|prev| {
                        let br = self
                            .hbm
                            .continuation(
                                Parameter::Frequency,
                                &prev.solution,
                                om,
                                &ContinuationOptions {
                                    step: 0.05,
                                    max_step: 0.25,
                                    min_step: 1e-6,
                                    max_points: 400,
                                },
                            )
                            .ok()?;
                        let last = br.last()?.solution.clone();
                        ((last.omega - om).abs() <= 1e-9 * om).then_some(last)
                    });
                    match arc {
                        Some(s) => (s, "arclength"),
                        None => match self.solve_from_small_level(b, u) {
                            Ok(s) => (s, "level continuation"),
                            Err(_) => return Err(e.into()),
                        },
                    }
                }
            };
            out.push(Line {
                frequency_hz: f,
                solution,
                method,
            });
        }
        Ok(out)
    }

    /// The solution at level `u` on `b`'s frequency by pseudo-arclength continuation in
    /// the level from 10⁻³·u.
    fn solve_from_small_level(
        &self,
        b: &crate::solve::Blocks,
        u: f64,
    ) -> Result<Solution, VehicleError> {
        let u0 = 1e-3 * u;
        let s0 = self.hbm.solve(b, u0, &self.hbm.linear_guess(b, u0))?;
        let br = self.hbm.continuation(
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
