//! The fit: a bounded nonlinear least-squares problem solved by Levenberg–Marquardt
//! (crate `levenberg-marquardt`, MINPACK's trust-region variant), with the targets' modes
//! tracked by MAC from one accepted model to the next.
//!
//! Variables: `x_j = ln(p_j/p0_j)` within the log bounds `[a_j, b_j]`, reached through
//! `x = a + (b − a)(1 + sin u)/2` so that every model the optimiser evaluates respects the
//! bounds (MINUIT's transformation). The Jacobian is a central difference of the residuals
//! in `x` (each column two full modal analyses, modes tracked against the centre's), times
//! `dx/du`.
//!
//! Residuals (each times its weight): frequency `100·(f − f_t)/f_t` [%], damping
//! `100·(ζ − ζ_t)` [% points], shape `100·(1 − MAC)` at the target's sensors, FRF
//! `20·log10(|H|/|H_t|)/√N` on the N lines of a target's band (its sum of squares is the
//! mean square dB difference), and last the priors `100·ln(p/p_prior)` [~%].
//!
//! Tracking: a trial point's modes are matched (one global assignment by MAC,
//! [`track_modes_global`]) to the modes of the last *accepted* point, never to a rejected
//! one, so the cost of a point does not depend on which trial points were tried before it
//! (`HistoryEntry::reference` names the point whose modes were the reference).
//!
//! At the solution ([`analyse`]): identifiability from the full SVD of the Jacobian (a
//! direction the Jacobian does not see is checked against the curvature the residual left
//! gives it: a fold, not a free split), reachability (the part of the residual the
//! parameters cannot reduce: targets named, other scene parameters ranked by how much
//! each would remove), and every warning in one list with its severity.

use crate::analytic::{amplitude_derivatives, mac_derivative, mode_derivatives, ParamDerivative};
use crate::pairing::{pair, Candidate};
use crate::sensitivity::ParamInfo;
use crate::spec::{JacobianMethod, ModeTarget, UpdateSpec};
use crate::{select_tied, Error, Evaluator, Result};
use carvib_input::Location;
use carvib_mech::derivatives::ElementValue;
use carvib_mech::frf::{linear_frf_values, FrfInput};
use carvib_mech::linear::{Linearization, Mode};
use carvib_mech::tracking::track_modes_global;
use carvib_mech::Mechanism;
use carvib_model::{FrictionMode, Param, SceneParams};
use carvib_signal::modal::mac;
use carvib_signal::FrfSet;
use levenberg_marquardt::{LeastSquaresProblem, LevenbergMarquardt, TerminationReason};
use nalgebra::{Complex, DMatrix, DVector};
use nalgebra034 as na34;
use serde::Serialize;
use std::cell::{Cell, RefCell};
use std::sync::Arc;

type C64 = Complex<f64>;
/// The MAC of a target's measured shape with a model mode.
type ShapeMac = Box<dyn Fn(&Mode) -> f64>;

/// Residual of a target mode that was lost (no model mode tracked above `min_mac`) at a
/// trial point: large, so the optimiser rejects the step.
const LOST: f64 = 1e3;
/// Log step of the Jacobian's differences (see crate::sensitivity on the choice).
const STEP: f64 = 1e-3;
/// A singular value below this fraction of the largest marks a direction the data do not
/// determine.
pub const SINGULAR_RATIO: f64 = 1e-3;
/// |correlation| above this flags a pair as hard to tell apart.
pub const CORRELATION_FLAG: f64 = 0.95;
/// A parameter within this fraction of its (log) bound range from a bound is at the bound.
pub const AT_BOUND: f64 = 1e-3;
/// A mode target whose weighted residual (1 = 1 % of frequency, 1 % point of damping, 1 %
/// of 1 − MAC at weight 1) stays above this at a stationary point is not reached.
pub const REACH_TOL: f64 = 1.0;
/// The solution is stationary when a Gauss–Newton step from it would remove less than this
/// fraction of the cost.
pub const STATIONARY: f64 = 1e-3;
/// Log step of the second differences along a direction the Jacobian does not see.
const CURVATURE_STEP: f64 = 1e-2;
/// Other scene parameters suggested (best first) when targets are out of reach.
const SUGGESTIONS: usize = 5;
/// A suggested parameter is judged by what it does within this factor of its file value
/// (linear prediction: a weak parameter would otherwise "reach" anything by a huge change).
pub const SUGGESTION_RANGE: f64 = 2.0;

/// Measured FRFs of one `[[frf]]` entry, read by the caller (`carvib_analysis::read_measured`,
/// units converted to the model's) with the linear input of the scenario's rig.
#[derive(Debug, Clone)]
pub struct FrfTarget {
    pub name: String,
    pub measured: FrfSet,
    pub input: FrfInput,
    pub band: (f64, f64),
    pub weight: f64,
}

/// What a warning is about.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum WarningKind {
    /// A target not paired with any start mode (not used).
    Unpaired,
    /// A pairing whose alternative is nearly as good.
    NearTie,
    /// A target lost at the solution, or its final MAC below `min_mac`.
    Lost,
    /// The final paired mode is further from the target than the pairing window.
    FarOff,
    /// Tracked step by step a target ends on another mode than its start mode's shape
    /// points to.
    PairingChanged,
    /// A parameter at (within [`AT_BOUND`] of the range of) a bound.
    AtBound,
    /// A direction the targets do not determine (zero or small singular value).
    Unidentifiable,
    /// Two parameters the targets barely tell apart.
    Correlated,
    /// A target the parameters cannot reach.
    Unreachable,
    /// The solver stopped without converging.
    NotConverged,
    /// Trial points whose model could not be built (rejected).
    FailedTrials,
    /// Bounds narrowed to what the scene accepts (inertia triangle inequality).
    Narrowed,
    /// An FRF channel without lines in its band.
    Frf,
}

/// A warning of the update; `serious` ones keep the result from being called converged.
#[derive(Debug, Clone, Serialize)]
pub struct Warning {
    pub kind: WarningKind,
    pub serious: bool,
    pub message: String,
}

impl Warning {
    fn serious(kind: WarningKind, message: String) -> Warning {
        Warning {
            kind,
            serious: true,
            message,
        }
    }
    fn note(kind: WarningKind, message: String) -> Warning {
        Warning {
            kind,
            serious: false,
            message,
        }
    }
    /// Whether the message contains `s`.
    pub fn contains(&self, s: &str) -> bool {
        self.message.contains(s)
    }
}

impl std::fmt::Display for Warning {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        if self.serious {
            write!(f, "{}", self.message)
        } else {
            write!(f, "(note) {}", self.message)
        }
    }
}

/// A target mode and its partner in the start model.
#[derive(Debug, Clone)]
struct Paired {
    target: ModeTarget,
    /// Indices of the shape's sensors among the model's sensors.
    sensors: Vec<usize>,
    shape: Vec<C64>,
    /// Amplitude targets: model sensor index, the measured level in dB, the sensor's name.
    amplitude: Vec<(usize, f64, String)>,
    /// Index of the start model's mode, or None (reported, not used).
    start: Option<usize>,
    pairing: String,
}

impl Paired {
    fn label(&self) -> String {
        match &self.target.name {
            Some(n) => format!("{n} ({:.3} Hz)", self.target.frequency_hz),
            None => format!(
                "{} ({:.3} Hz)",
                self.target.origin, self.target.frequency_hz
            ),
        }
    }
}

/// One FRF channel prepared: model sensor index, lines in band, measured dB.
#[derive(Debug, Clone)]
struct FrfChan {
    target: usize,
    name: String,
    sensor: usize,
    lines: Vec<f64>,
    /// Measured dB as read, and as compared (smoothed in the current stage).
    db_raw: Vec<f64>,
    db: Vec<f64>,
    /// Smoothing weights per line (empty: none).
    kernel: Vec<Vec<(usize, f64)>>,
}

/// Gaussian smoothing in ln f with standard deviation `sigma` (0: none), weights per line.
fn kernel(lines: &[f64], sigma: f64) -> Vec<Vec<(usize, f64)>> {
    if sigma <= 0.0 {
        return Vec::new();
    }
    let lf: Vec<f64> = lines.iter().map(|f| f.ln()).collect();
    lf.iter()
        .map(|&a| {
            let w: Vec<(usize, f64)> = lf
                .iter()
                .enumerate()
                .filter(|(_, &b)| (b - a).abs() <= 3.0 * sigma)
                .map(|(k, &b)| (k, (-0.5 * ((b - a) / sigma).powi(2)).exp()))
                .collect();
            let sum: f64 = w.iter().map(|v| v.1).sum();
            w.into_iter().map(|(k, v)| (k, v / sum)).collect()
        })
        .collect()
}

fn smooth(kernel: &[Vec<(usize, f64)>], v: &[f64]) -> Vec<f64> {
    if kernel.is_empty() {
        return v.to_vec();
    }
    kernel
        .iter()
        .map(|w| w.iter().map(|&(k, c)| c * v[k]).sum())
        .collect()
}

/// What one residual row measures.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Row {
    Frequency(usize),
    Damping(usize),
    Shape(usize),
    /// Target, entry of its amplitude list.
    Amplitude(usize, usize),
    Frf(usize),
    Prior(usize),
}

struct Fit {
    ev: Evaluator,
    lo: Vec<f64>,
    hi: Vec<f64>,
    priors: Vec<(f64, f64)>,
    paired: Vec<Paired>,
    wf: f64,
    wd: f64,
    ws: f64,
    wa: f64,
    /// The rig's linear input (amplitude targets).
    amplitude_input: Option<FrfInput>,
    min_mac: f64,
    frf: Vec<FrfChan>,
    frf_inputs: Vec<FrfInput>,
    frf_norm: Vec<f64>,
    /// Per parameter, the element values of its keys when every one has a known matrix
    /// derivative and the Jacobian is analytic (`None`: central differences).
    analytic: Vec<Option<Vec<ElementValue>>>,
    jacobian: JacobianMethod,
}

/// One evaluated point.
#[derive(Debug, Clone)]
struct Point {
    x: Vec<f64>,
    r: Vec<f64>,
    /// Per paired target: the tracked model mode (index into `modes`).
    tracked: Vec<Option<usize>>,
    modes: Vec<Mode>,
    /// Per FRF channel, the model's dB on its lines.
    frf_db: Vec<Vec<f64>>,
    /// Per paired target, the model's amplitude |H| at its amplitude sensors (empty: none
    /// or lost).
    amplitudes: Vec<Vec<f64>>,
    /// The model it was evaluated on (for the analytic Jacobian).
    model: Option<Arc<(Mechanism, Linearization)>>,
}

fn half_sq(r: &[f64]) -> f64 {
    0.5 * r.iter().map(|v| v * v).sum::<f64>()
}

impl Point {
    fn cost(&self) -> f64 {
        half_sq(&self.r)
    }
    fn lost(&self, fit: &Fit) -> usize {
        fit.paired
            .iter()
            .zip(&self.tracked)
            .filter(|(p, t)| p.start.is_some() && t.is_none())
            .count()
    }
}

impl Fit {
    /// The FRF residuals of the next stage compare log magnitudes smoothed over `sigma` in
    /// ln f (both sides).
    fn set_smoothing(&mut self, sigma: f64) {
        for c in &mut self.frf {
            c.kernel = kernel(&c.lines, sigma);
            c.db = smooth(&c.kernel, &c.db_raw);
        }
    }
    fn x_of_u(&self, u: &[f64]) -> Vec<f64> {
        u.iter()
            .enumerate()
            .map(|(j, &u)| self.lo[j] + (self.hi[j] - self.lo[j]) * (1.0 + u.sin()) / 2.0)
            .collect()
    }
    fn u_of_x(&self, x: &[f64]) -> Vec<f64> {
        x.iter()
            .enumerate()
            .map(|(j, &x)| {
                let s = 2.0 * (x - self.lo[j]) / (self.hi[j] - self.lo[j]) - 1.0;
                s.clamp(-1.0, 1.0).asin()
            })
            .collect()
    }
    fn dx_du(&self, u: &[f64]) -> Vec<f64> {
        u.iter()
            .enumerate()
            .map(|(j, &u)| (self.hi[j] - self.lo[j]) / 2.0 * u.cos())
            .collect()
    }
    /// Whether every residual row has an analytic derivative (no FRF rows).
    fn rows_analytic(&self) -> bool {
        self.frf.is_empty()
    }
    fn needs_modes(&self) -> bool {
        self.paired.iter().any(|p| p.start.is_some())
    }

    /// The residual rows in the order [`Fit::eval`] writes them.
    fn rows(&self, with_priors: bool) -> Vec<Row> {
        let mut rows = Vec::new();
        for (i, p) in self.paired.iter().enumerate() {
            if p.start.is_none() {
                continue;
            }
            if self.wf > 0.0 {
                rows.push(Row::Frequency(i));
            }
            if p.target.damping_ratio.is_some() && self.wd > 0.0 {
                rows.push(Row::Damping(i));
            }
            if !p.shape.is_empty() && self.ws > 0.0 {
                rows.push(Row::Shape(i));
            }
            if self.wa > 0.0 {
                rows.extend((0..p.amplitude.len()).map(|k| Row::Amplitude(i, k)));
            }
        }
        for (c, ch) in self.frf.iter().enumerate() {
            rows.extend(std::iter::repeat_n(Row::Frf(c), ch.lines.len()));
        }
        if with_priors {
            for (j, &(_, w)) in self.priors.iter().enumerate() {
                if w > 0.0 {
                    rows.push(Row::Prior(j));
                }
            }
        }
        rows
    }

    fn row_label(&self, row: Row) -> String {
        match row {
            Row::Frequency(i) => format!("{} frequency", self.paired[i].label()),
            Row::Damping(i) => format!("{} damping", self.paired[i].label()),
            Row::Shape(i) => format!("{} shape", self.paired[i].label()),
            Row::Amplitude(i, k) => format!(
                "{} amplitude at {}",
                self.paired[i].label(),
                self.paired[i].amplitude[k].2
            ),
            Row::Frf(c) => format!("FRF {}", self.frf[c].name),
            Row::Prior(j) => format!("prior of {}", self.ev.params[j].selector),
        }
    }

    /// Residuals at `x`, each target mode tracked from its mode in `reference`.
    fn eval(&self, x: &[f64], reference: &[Option<Mode>], with_priors: bool) -> Result<Point> {
        self.eval_with(&self.ev, x, reference, with_priors)
    }

    /// As [`Fit::eval`] with another evaluator (more parameters: the priors cover the
    /// first ones).
    fn eval_with(
        &self,
        ev: &Evaluator,
        x: &[f64],
        reference: &[Option<Mode>],
        with_priors: bool,
    ) -> Result<Point> {
        let (modes, mech, lin) = if self.needs_modes() {
            let e = ev.evaluate(x)?;
            (e.modes, e.mech, e.lin)
        } else {
            let (m, l) = ev.linearize(x)?;
            (Vec::new(), m, l)
        };
        let refs: Vec<Mode> = reference.iter().flatten().cloned().collect();
        let t = track_modes_global(&refs, &modes, self.min_mac);
        let mut tracked = vec![None; self.paired.len()];
        let mut k = 0;
        for (i, r) in reference.iter().enumerate() {
            if r.is_some() {
                tracked[i] = t[k].map(|t| t.index);
                k += 1;
            }
        }
        // Amplitude targets: the model's |H| at each sensor at its mode's damped natural
        // frequency, for the rig's input.
        let mut amplitudes = vec![Vec::new(); self.paired.len()];
        if let (Some(input), true) = (&self.amplitude_input, self.wa > 0.0) {
            let mut sensor_rows = None;
            for (i, (p, tr)) in self.paired.iter().zip(&tracked).enumerate() {
                let (Some(_), Some(k), false) = (p.start, tr, p.amplitude.is_empty()) else {
                    continue;
                };
                let m = &modes[*k];
                let f = if m.overdamped {
                    m.frequency_hz
                } else {
                    m.damped_frequency_hz
                };
                let rows = sensor_rows.get_or_insert_with(|| mech.sensor_rows(&lin));
                let out: Vec<_> = p.amplitude.iter().map(|a| rows[a.0].clone()).collect();
                amplitudes[i] = linear_frf_values(&mech, &lin, input, &out, &[f])
                    .iter()
                    .map(|h| h[0].norm())
                    .collect();
            }
        }
        let mut r = Vec::new();
        for (i, (p, tr)) in self.paired.iter().zip(&tracked).enumerate() {
            if p.start.is_none() {
                continue;
            }
            let w = p.target.weight;
            let m = tr.map(|i| &modes[i]);
            if self.wf > 0.0 {
                r.push(m.map_or(LOST, |m| {
                    w * self.wf * 100.0 * (m.frequency_hz - p.target.frequency_hz)
                        / p.target.frequency_hz
                }));
            }
            if let (Some(z), true) = (p.target.damping_ratio, self.wd > 0.0) {
                r.push(m.map_or(LOST, |m| w * self.wd * 100.0 * (m.damping_ratio - z)));
            }
            if !p.shape.is_empty() && self.ws > 0.0 {
                r.push(m.map_or(LOST, |m| w * self.ws * 100.0 * (1.0 - shape_mac(p, m))));
            }
            if self.wa > 0.0 {
                for (k, a) in p.amplitude.iter().enumerate() {
                    r.push(
                        amplitudes[i]
                            .get(k)
                            .map_or(LOST, |h| w * self.wa * (20.0 * h.max(1e-300).log10() - a.1)),
                    );
                }
            }
        }
        let mut frf_db = Vec::with_capacity(self.frf.len());
        if !self.frf.is_empty() {
            let rows = mech.sensor_rows(&lin);
            // Channels of one target on the same lines share one evaluation (one Hessenberg
            // reduction of the state matrix).
            let mut i = 0;
            while i < self.frf.len() {
                let c0 = &self.frf[i];
                let mut k = i + 1;
                while k < self.frf.len()
                    && self.frf[k].target == c0.target
                    && self.frf[k].lines == c0.lines
                {
                    k += 1;
                }
                let out: Vec<_> = self.frf[i..k]
                    .iter()
                    .map(|c| rows[c.sensor].clone())
                    .collect();
                let h =
                    linear_frf_values(&mech, &lin, &self.frf_inputs[c0.target], &out, &c0.lines);
                for (c, h) in self.frf[i..k].iter().zip(&h) {
                    let db: Vec<f64> = h
                        .iter()
                        .map(|v| 20.0 * v.norm().max(1e-300).log10())
                        .collect();
                    let s = self.frf_norm[c.target];
                    let sm = smooth(&c.kernel, &db);
                    for (a, b) in sm.iter().zip(&c.db) {
                        r.push(s * (a - b));
                    }
                    frf_db.push(db);
                }
                i = k;
            }
        }
        if with_priors {
            for (j, &(xp, w)) in self.priors.iter().enumerate() {
                if w > 0.0 {
                    r.push(w * 100.0 * (x[j] - xp));
                }
            }
        }
        Ok(Point {
            x: x.to_vec(),
            r,
            tracked,
            modes,
            frf_db,
            amplitudes,
            model: Some(Arc::new((mech, lin))),
        })
    }

    fn tracked_modes(&self, p: &Point) -> Vec<Option<Mode>> {
        p.tracked
            .iter()
            .map(|t| t.map(|i| p.modes[i].clone()))
            .collect()
    }

    /// Jacobian ∂r/∂x around `p` and the model evaluations it took: analytic columns where
    /// [`Fit::analytic`] allows (no evaluation), central differences for the others.
    fn jacobian_x(&self, p: &Point, with_priors: bool) -> Result<(DMatrix<f64>, usize)> {
        let n = p.x.len();
        let exact: Vec<usize> = (0..n).filter(|&j| self.analytic[j].is_some()).collect();
        if !exact.is_empty() {
            if let Some(ja) = self.jacobian_analytic(p, with_priors, &exact) {
                let rest: Vec<usize> = (0..n).filter(|j| !exact.contains(j)).collect();
                let (jd, e) = self.jacobian_differences(p, with_priors, &rest)?;
                let m = ja.nrows();
                let mut j = DMatrix::zeros(m, n);
                for (c, &k) in exact.iter().enumerate() {
                    j.set_column(k, &ja.column(c));
                }
                for (c, &k) in rest.iter().enumerate() {
                    j.set_column(k, &jd.column(c));
                }
                return Ok((j, e));
            }
        }
        self.jacobian_differences(p, with_priors, &(0..n).collect::<Vec<_>>())
    }

    /// The columns `cols` of ∂r/∂x from eigenvalue and eigenvector derivatives at `p`
    /// (`crate::analytic`); `None` where they do not apply (FRF targets, a point without its
    /// model, a repeated eigenvalue of a target's mode): then differences.
    fn jacobian_analytic(
        &self,
        p: &Point,
        with_priors: bool,
        cols: &[usize],
    ) -> Option<DMatrix<f64>> {
        let elements: Vec<(Option<usize>, &[ElementValue])> = cols
            .iter()
            .map(|&j| (Some(j), self.analytic[j].as_deref().unwrap_or(&[])))
            .collect();
        self.jacobian_analytic_of(p, with_priors, &elements)
    }

    /// Analytic columns for parameters given by their element values (with the index of
    /// the fitted parameter each is, for its prior row; `None`: a parameter not fitted).
    fn jacobian_analytic_of(
        &self,
        p: &Point,
        with_priors: bool,
        elements: &[(Option<usize>, &[ElementValue])],
    ) -> Option<DMatrix<f64>> {
        if !self.frf.is_empty() {
            return None;
        }
        let model = p.model.as_ref()?;
        let (mech, lin) = (&model.0, &model.1);
        let nk = lin.kept.len();
        let derivs: Vec<ParamDerivative> = elements
            .iter()
            .map(|(_, values)| {
                let mut d = ParamDerivative::zeros(nk);
                for &v in values.iter() {
                    d.add(&mech.matrix_derivative(lin, v));
                }
                d
            })
            .collect();
        let sensor_rows: Vec<DVector<f64>> =
            mech.sensor_rows(lin).into_iter().map(|r| r.row).collect();
        // Per target: its mode's derivatives (lost targets: none, their residual is constant).
        let mut per_target = Vec::with_capacity(self.paired.len());
        for (pp, tr) in self.paired.iter().zip(&p.tracked) {
            per_target.push(match (pp.start, tr) {
                (Some(_), Some(k)) => {
                    Some(mode_derivatives(lin, &p.modes[*k], &sensor_rows, &derivs)?)
                }
                _ => None,
            });
        }
        let rows = self.rows(with_priors);
        // Per target with amplitudes: ∂dB per parameter and sensor, at the mode's damped
        // natural frequency (which moves: Im ∂λ).
        let mut amplitude: Vec<Option<Vec<Vec<f64>>>> = vec![None; self.paired.len()];
        if let Some(input) = self.amplitude_input.as_ref().filter(|_| self.wa > 0.0) {
            let iv = mech.input_vector(lin, input);
            for (t, pp) in self.paired.iter().enumerate() {
                let (Some(d), Some(k), false) =
                    (&per_target[t], p.tracked[t], pp.amplitude.is_empty())
                else {
                    continue;
                };
                let m = &p.modes[k];
                if m.overdamped {
                    return None;
                }
                let w = m.eigenvalue.im;
                let fac = match input {
                    FrfInput::Force { .. } => (-w * w, -2.0 * w),
                    FrfInput::Road { .. } => (1.0, 0.0),
                };
                let rows: Vec<DVector<f64>> = pp
                    .amplitude
                    .iter()
                    .map(|a| sensor_rows[a.0].clone())
                    .collect();
                let dw: Vec<f64> = d.iter().map(|dc| dc.eigenvalue.im).collect();
                amplitude[t] = Some(amplitude_derivatives(
                    lin, &iv, fac, w, &rows, &derivs, &dw,
                )?);
            }
        }
        let mut j = DMatrix::zeros(rows.len(), elements.len());
        for (i, &row) in rows.iter().enumerate() {
            let target = match row {
                Row::Amplitude(t, a) => {
                    let Some(da) = &amplitude[t] else { continue };
                    let w = self.paired[t].target.weight * self.wa;
                    for (c, col) in da.iter().enumerate() {
                        j[(i, c)] = w * col[a];
                    }
                    continue;
                }
                Row::Frequency(t) | Row::Damping(t) | Row::Shape(t) => t,
                Row::Prior(q) => {
                    if let Some(c) = elements.iter().position(|e| e.0 == Some(q)) {
                        j[(i, c)] = 100.0 * self.priors[q].1;
                    }
                    continue;
                }
                Row::Frf(_) => return None,
            };
            let (Some(d), Some(k)) = (&per_target[target], p.tracked[target]) else {
                continue;
            };
            let pp = &self.paired[target];
            let m = &p.modes[k];
            let w = pp.target.weight;
            for (c, dc) in d.iter().enumerate() {
                let (dlnf, dz) = dc.frequency_and_damping(m.eigenvalue);
                j[(i, c)] = match row {
                    Row::Frequency(_) => {
                        w * self.wf * 100.0 * m.frequency_hz / pp.target.frequency_hz * dlnf
                    }
                    Row::Damping(_) => w * self.wd * 100.0 * dz,
                    _ => {
                        let a: Vec<f64> = pp.shape.iter().map(|v| v.re).collect();
                        let b: Vec<f64> = pp.sensors.iter().map(|&s| m.sensors[s].re).collect();
                        let db: Vec<f64> = pp.sensors.iter().map(|&s| dc.sensors[s].re).collect();
                        -w * self.ws * 100.0 * mac_derivative(&a, &b, &db)
                    }
                };
            }
        }
        Some(j)
    }

    /// The columns `cols` of ∂r/∂x by central differences around `p` (modes tracked from
    /// `p`'s), two model evaluations each.
    fn jacobian_differences(
        &self,
        p: &Point,
        with_priors: bool,
        cols_wanted: &[usize],
    ) -> Result<(DMatrix<f64>, usize)> {
        let reference = self.tracked_modes(p);
        let evals: Vec<(usize, f64)> = cols_wanted
            .iter()
            .flat_map(|&c| [(c, STEP), (c, -STEP)])
            .collect();
        let n = p.x.len();
        let results = par_map(&evals, |&(c, h)| {
            let mut xp = p.x.clone();
            xp[c] += h;
            self.eval(&xp, &reference, with_priors).map(|e| e.r)
        });
        let mut plus: Vec<Option<Result<Vec<f64>>>> = (0..n).map(|_| None).collect();
        let mut minus: Vec<Option<Result<Vec<f64>>>> = (0..n).map(|_| None).collect();
        for (&(c, h), v) in evals.iter().zip(results) {
            if h > 0.0 {
                plus[c] = Some(v);
            } else {
                minus[c] = Some(v);
            }
        }
        // A neighbour whose model cannot be built or solved (near the edge of what the
        // scene accepts): a one-sided difference from the other side.
        let mut centre: Option<Vec<f64>> = None;
        let mut centre_r = |fit: &Fit| -> Result<Vec<f64>> {
            if centre.is_none() {
                centre = Some(fit.eval(&p.x, &reference, with_priors)?.r);
            }
            Ok(centre.clone().unwrap_or_default())
        };
        let mut cols: Vec<Vec<f64>> = Vec::with_capacity(cols_wanted.len());
        for &c in cols_wanted {
            let col = match (plus[c].take(), minus[c].take()) {
                (Some(Ok(a)), Some(Ok(b))) => a
                    .iter()
                    .zip(&b)
                    .map(|(a, b)| (a - b) / (2.0 * STEP))
                    .collect(),
                (Some(Ok(a)), Some(Err(_))) => {
                    let z = centre_r(self)?;
                    a.iter().zip(&z).map(|(a, z)| (a - z) / STEP).collect()
                }
                (Some(Err(_)), Some(Ok(b))) => {
                    let z = centre_r(self)?;
                    z.iter().zip(&b).map(|(z, b)| (z - b) / STEP).collect()
                }
                (Some(Err(e)), _) | (_, Some(Err(e))) => {
                    return Err(Error::Jacobian {
                        values: self.ev.values(&p.x),
                        selector: self.ev.params[c].selector.clone(),
                        cause: Box::new(e),
                    })
                }
                _ => unreachable!("both sides of every column are evaluated"),
            };
            cols.push(col);
        }
        let m = cols.first().map_or(self.rows(with_priors).len(), Vec::len);
        let j = DMatrix::from_fn(m, cols.len(), |i, c| cols[c][i]);
        // (A one-sided column also evaluated the centre: one more.)
        Ok((j, evals.len() + usize::from(centre.is_some())))
    }
}

/// `f` over `items` on up to two threads (the machine is usually shared; two halve the
/// wall time of a Jacobian), results in the items' order.
fn par_map<T: Sync, R: Send>(items: &[T], f: impl Fn(&T) -> R + Sync) -> Vec<R> {
    let threads = std::thread::available_parallelism()
        .map_or(1, |v| v.get())
        .clamp(1, 2);
    if items.is_empty() {
        return Vec::new();
    }
    let chunk = items.len().div_ceil(threads);
    std::thread::scope(|sc| {
        let f = &f;
        let handles: Vec<_> = items
            .chunks(chunk)
            .map(|part| sc.spawn(move || part.iter().map(f).collect::<Vec<R>>()))
            .collect();
        handles
            .into_iter()
            .flat_map(|h| h.join().expect("a worker thread panicked"))
            .collect()
    })
}

/// MAC of the measured (real, normal-mode) shape with the real part of the model's sensor
/// shape (normalised as `carvib modes` prints it: the largest component real).
fn shape_mac(p: &Paired, m: &Mode) -> f64 {
    let model: Vec<C64> = p
        .sensors
        .iter()
        .map(|&s| C64::new(m.sensors[s].re, 0.0))
        .collect();
    mac(&p.shape, &model)
}

/// Progress of a running update, once per iteration (each new Jacobian).
#[derive(Debug, Clone)]
pub struct Progress {
    pub iteration: usize,
    /// Model evaluations so far (trial points and Jacobian columns).
    pub evaluations: usize,
    pub cost: f64,
    /// The largest residual and what it measures.
    pub worst: (String, f64),
}

struct Problem<'a> {
    stage: usize,
    fit: &'a Fit,
    u: na34::DVector<f64>,
    cur: Option<Point>,
    /// Modes of the last accepted point (changed only in `jacobian`, which the solver calls
    /// at accepted points only) and that point's evaluation number (0: the start pairing).
    reference: RefCell<Vec<Option<Mode>>>,
    reference_id: Cell<usize>,
    history: RefCell<Vec<HistoryEntry>>,
    evaluations: usize,
    jacobians: Cell<usize>,
    /// Model evaluations of the Jacobians (central-difference columns).
    jacobian_evaluations: Cell<usize>,
    error: Option<Error>,
    /// Trial points that could not be evaluated (rejected).
    failures: Vec<String>,
    progress: &'a dyn Fn(&Progress),
}

impl Problem<'_> {
    fn set(&mut self, u: &[f64]) {
        let x = self.fit.x_of_u(u);
        let result = self.fit.eval(&x, &self.reference.borrow(), true);
        let reference = self.reference_id.get();
        match result {
            Ok(p) => {
                self.evaluations += 1;
                let lost = p.lost(self.fit);
                self.history.borrow_mut().push(HistoryEntry {
                    evaluation: self.evaluations,
                    cost: p.cost(),
                    lost_modes: lost,
                    stage: self.stage,
                    accepted: false,
                    reference,
                    x: x.clone(),
                    values: self.fit.ev.values(&x),
                    frequencies: p
                        .tracked
                        .iter()
                        .map(|t| t.map(|k| p.modes[k].frequency_hz))
                        .collect(),
                });
                self.cur = Some(p);
            }
            Err(e) => match self.cur.as_ref().map(|p| p.r.len()) {
                // A trial point whose model cannot be built or solved (statics, modes):
                // a large residual, so the optimiser rejects the step and shortens it.
                Some(len) if len > 0 => {
                    self.evaluations += 1;
                    let r = vec![LOST; len];
                    self.history.borrow_mut().push(HistoryEntry {
                        evaluation: self.evaluations,
                        cost: half_sq(&r),
                        lost_modes: usize::MAX,
                        stage: self.stage,
                        accepted: false,
                        reference,
                        x: x.clone(),
                        values: self.fit.ev.values(&x),
                        frequencies: vec![None; self.fit.paired.len()],
                    });
                    self.failures.push(e.to_string());
                    self.cur = Some(Point {
                        x,
                        r,
                        tracked: vec![None; self.fit.paired.len()],
                        modes: Vec::new(),
                        frf_db: Vec::new(),
                        amplitudes: vec![Vec::new(); self.fit.paired.len()],
                        model: None,
                    });
                }
                _ => {
                    self.cur = None;
                    self.error = Some(e);
                }
            },
        }
    }

    /// The current point is accepted: it becomes the tracking reference.
    fn accept(&self) {
        let Some(p) = self.cur.as_ref() else { return };
        let mut h = self.history.borrow_mut();
        let Some(last) = h.last_mut() else { return };
        last.accepted = true;
        if p.lost(self.fit) == 0 && last.lost_modes != usize::MAX {
            *self.reference.borrow_mut() = self.fit.tracked_modes(p);
            self.reference_id.set(last.evaluation);
        }
    }
}

impl LeastSquaresProblem<f64, na34::Dyn, na34::Dyn> for Problem<'_> {
    type ResidualStorage = na34::VecStorage<f64, na34::Dyn, na34::U1>;
    type JacobianStorage = na34::VecStorage<f64, na34::Dyn, na34::Dyn>;
    type ParameterStorage = na34::VecStorage<f64, na34::Dyn, na34::U1>;

    fn set_params(&mut self, u: &na34::DVector<f64>) {
        self.u = u.clone();
        let v: Vec<f64> = u.iter().copied().collect();
        self.set(&v);
    }
    fn params(&self) -> na34::DVector<f64> {
        self.u.clone()
    }
    fn residuals(&self) -> Option<na34::DVector<f64>> {
        let p = self.cur.as_ref()?;
        Some(na34::DVector::from_vec(p.r.clone()))
    }
    fn jacobian(&self) -> Option<na34::DMatrix<f64>> {
        // The solver asks for a Jacobian at the start and after each accepted step only.
        self.accept();
        let p = self.cur.as_ref()?;
        let (jx, e) = self.fit.jacobian_x(p, true).ok()?;
        self.jacobian_evaluations
            .set(self.jacobian_evaluations.get() + e);
        let u: Vec<f64> = self.u.iter().copied().collect();
        let d = self.fit.dx_du(&u);
        let (m, n) = jx.shape();
        self.jacobians.set(self.jacobians.get() + 1);
        let rows = self.fit.rows(true);
        let worst =
            p.r.iter()
                .enumerate()
                .max_by(|a, b| a.1.abs().total_cmp(&b.1.abs()))
                .map(|(i, &v)| {
                    (
                        rows.get(i)
                            .map_or(String::new(), |&r| self.fit.row_label(r)),
                        v,
                    )
                })
                .unwrap_or_default();
        (self.progress)(&Progress {
            iteration: self.jacobians.get(),
            evaluations: self.evaluations + self.jacobian_evaluations.get(),
            cost: p.cost(),
            worst,
        });
        Some(na34::DMatrix::from_fn(m, n, |i, j| jx[(i, j)] * d[j]))
    }
}

/// One evaluation of the optimiser (a trial point).
#[derive(Debug, Clone, Serialize)]
pub struct HistoryEntry {
    pub evaluation: usize,
    /// ½ Σ r² (with priors).
    pub cost: f64,
    /// Target modes lost at this point (the step was rejected); `usize::MAX`: the model
    /// could not be evaluated (rejected, reported in the warnings).
    pub lost_modes: usize,
    /// Stage of the FRF continuation (0 for a fit without FRF targets).
    pub stage: usize,
    /// The optimiser accepted this point (it became the tracking reference).
    pub accepted: bool,
    /// The evaluation whose modes were the tracking reference (0: the start pairing).
    pub reference: usize,
    /// `ln(p/p0)` of the parameters (exact, for re-evaluation).
    pub x: Vec<f64>,
    pub values: Vec<f64>,
    /// Per mode target, the frequency of its tracked mode (`None`: not used or lost).
    pub frequencies: Vec<Option<f64>>,
}

#[derive(Debug, Clone, Serialize)]
pub struct ParamResult {
    pub name: String,
    #[serde(flatten)]
    pub param: ParamInfo,
    pub start: f64,
    pub updated: f64,
    pub change_percent: f64,
    pub bounds: (f64, f64),
    pub at_bound: bool,
    /// Standard deviation of ln p (from the residual's scatter and the Jacobian) in %.
    pub std_percent: Option<f64>,
}

#[derive(Debug, Clone, Serialize)]
pub struct ModeState {
    pub number: usize,
    pub label: String,
    pub frequency_hz: f64,
    pub damping_ratio: f64,
    /// MAC with the measured shape (when the target has one).
    pub mac: Option<f64>,
}

#[derive(Debug, Clone, Serialize)]
pub struct ModeTargetResult {
    pub name: String,
    pub origin: String,
    pub frequency_hz: f64,
    pub damping_ratio: Option<f64>,
    pub shape_sensors: usize,
    /// How it was paired with a start mode, or why it was not (then unused).
    pub pairing: String,
    pub used: bool,
    pub before: Option<ModeState>,
    pub after: Option<ModeState>,
    /// Amplitude targets: per sensor, the measured |H| and the model's before and after.
    pub amplitudes: Vec<AmplitudeResult>,
}

/// One amplitude target: |H| at a sensor at the mode's damped natural frequency.
#[derive(Debug, Clone, Serialize)]
pub struct AmplitudeResult {
    pub sensor: String,
    pub target: f64,
    pub before: Option<f64>,
    pub after: Option<f64>,
}

#[derive(Debug, Clone, Serialize)]
pub struct FrfChannelResult {
    pub target: String,
    pub channel: String,
    pub lines: usize,
    pub rms_db_before: f64,
    pub rms_db_after: f64,
}

/// A direction of the parameters the Jacobian does not see at the solution.
#[derive(Debug, Clone, Serialize)]
pub struct Unidentifiable {
    pub singular_value_ratio: f64,
    /// √(curvature of the cost along the direction) over the largest singular value: the
    /// Jacobian's part plus the residual's (Σ rᵢ vᵀ∇²rᵢ v). Above [`SINGULAR_RATIO`] the
    /// targets do determine the direction, through the residual left (a fold).
    pub curvature_ratio: Option<f64>,
    /// (parameter index, component of the direction in ln p) for components > 0.2.
    pub direction: Vec<(usize, f64)>,
    pub message: String,
}

/// A part of a mode target the parameters cannot reach.
#[derive(Debug, Clone, Serialize)]
pub struct Unreachable {
    pub target: String,
    /// `frequency`, `damping` or `shape`.
    pub quantity: String,
    pub target_value: f64,
    /// The model's value at the solution: the closest these parameters come (Hz, ratio or
    /// MAC).
    pub closest: f64,
    /// The weighted residual left.
    pub residual: f64,
    /// A bound of a parameter stops the fit (else the model itself cannot go further).
    pub bound_limited: bool,
}

/// Another scene parameter and what freeing it would do (linear prediction at the
/// solution, the fitted parameters re-adjusting).
#[derive(Debug, Clone, Serialize)]
pub struct Suggestion {
    pub selector: String,
    pub nominal: f64,
    /// The change it would need, in % of its file value, at most a factor of
    /// [`SUGGESTION_RANGE`] (and within what the scene accepts).
    pub change_percent: f64,
    /// What limits the change (`None`: the change removes all it can).
    pub limited_by: Option<String>,
    /// The targets' cost ½Σr² now and predicted with it freed.
    pub cost_now: f64,
    pub cost_predicted: f64,
    /// The unreachable residuals predicted with it freed (same order as `unreachable`).
    pub residuals_predicted: Vec<f64>,
}

#[derive(Debug, Clone, Serialize)]
pub struct UpdateResult {
    pub update_file: String,
    pub scene: String,
    pub model_file: String,
    pub friction: FrictionMode,
    /// "Converged" only when the solver converged and no warning is serious.
    pub status: String,
    pub converged: bool,
    pub parameters: Vec<ParamResult>,
    pub mode_targets: Vec<ModeTargetResult>,
    pub frf_channels: Vec<FrfChannelResult>,
    pub cost_before: f64,
    pub cost_after: f64,
    pub iterations: usize,
    pub evaluations: usize,
    /// How the Jacobian was obtained, and for how many of the parameters analytically
    /// (eigenvalue and eigenvector derivatives: no model evaluation).
    pub jacobian: JacobianMethod,
    pub analytic_parameters: usize,
    /// How the solver stopped (per FRF stage).
    pub termination: String,
    pub history: Vec<HistoryEntry>,
    /// Of the weighted Jacobian ∂r/∂ln p at the solution (targets only, no priors): all n
    /// of them (zeros where there are fewer residuals than parameters).
    pub singular_values: Vec<f64>,
    pub correlation: Vec<Vec<f64>>,
    pub unidentifiable: Vec<Unidentifiable>,
    /// Directions the Jacobian does not see but the residual left determines.
    pub folds: Vec<Unidentifiable>,
    pub correlated_pairs: Vec<(usize, usize, f64)>,
    pub unreachable: Vec<Unreachable>,
    pub suggestions: Vec<Suggestion>,
    /// MAC of each used target's measured shape (rows) with the final mode of each used
    /// target (columns), with the targets' names.
    pub final_mac: Vec<Vec<f64>>,
    pub final_mac_labels: Vec<String>,
    pub warnings: Vec<Warning>,
    pub wall_s: f64,
    /// The model file with the adjusted numbers changed (old values as comments).
    #[serde(skip)]
    pub updated_text: String,
}

impl UpdateResult {
    pub fn serious_warnings(&self) -> impl Iterator<Item = &Warning> {
        self.warnings.iter().filter(|w| w.serious)
    }
}

/// Everything the fit needs, set up from the update file.
struct Prepared {
    scene: SceneParams,
    friction: FrictionMode,
    params: Vec<Param>,
    names: Vec<String>,
    fit: Fit,
    start_modes: Vec<Mode>,
    start_ref: Vec<Option<Mode>>,
    warnings: Vec<Warning>,
    stages: Vec<f64>,
}

/// The feasible interval of a principal moment of inertia given the other two (triangle
/// inequality), or `None` for a key that is not one.
fn inertia_interval(scene: &SceneParams, key: &str) -> Option<(f64, f64, String)> {
    let (body, rest) = key.strip_prefix("bodies.")?.split_once(".inertia[")?;
    let k: usize = rest.strip_suffix(']')?.parse().ok()?;
    if k > 2 {
        return None;
    }
    let other = |j: usize| {
        scene
            .select(&format!("bodies.{body}.inertia[{j}]"))
            .ok()
            .map(|p| p.nominal)
    };
    let (a, b) = (other((k + 1) % 3)?, other((k + 2) % 3)?);
    Some((
        (a - b).abs(),
        a + b,
        format!("bodies.{body}.inertia[{}, {}]", (k + 1) % 3, (k + 2) % 3),
    ))
}

fn prepare(spec: &UpdateSpec, frfs: &[FrfTarget]) -> Result<Prepared> {
    let scene = SceneParams::open(&spec.scene)?;
    let friction = match spec.friction {
        Some(f) => f,
        None => carvib_model::load_scenario(&spec.scene)?.analysis.friction,
    };
    let mut warnings = Vec::new();
    let Parameters {
        params,
        names,
        lo,
        hi,
        priors,
    } = select_parameters(spec, &scene, &mut warnings)?;
    let n = params.len();
    let ev = Evaluator::new(scene.clone(), params.clone(), friction);
    let x0 = vec![0.0; n];
    let start = ev.evaluate(&x0)?;
    let model = &start.mech.model;

    let paired = pair_targets(spec, model, &start.modes, &mut warnings)?;
    let FrfChannels {
        frf,
        frf_norm,
        frf_inputs,
    } = frf_channels(frfs, model, &mut warnings)?;
    let analytic: Vec<Option<Vec<ElementValue>>> = params
        .iter()
        .map(|p| {
            if spec.jacobian != JacobianMethod::Analytic {
                return None;
            }
            p.keys
                .iter()
                .map(|k| start.mech.element_value(k))
                .collect::<Option<Vec<_>>>()
        })
        .collect();
    let fit = Fit {
        analytic,
        jacobian: spec.jacobian,
        ev,
        lo,
        hi,
        priors,
        paired,
        wf: spec.weight_frequency,
        wd: spec.weight_damping,
        ws: spec.weight_shape,
        wa: spec.weight_amplitude,
        amplitude_input: spec.amplitude_input.clone(),
        min_mac: spec.min_mac,
        frf,
        frf_inputs,
        frf_norm,
    };
    if !fit.needs_modes() && fit.frf.is_empty() {
        return Err(Error::NoUsableTarget {
            file: spec.file.clone(),
            why: warnings.iter().map(|w| w.message.clone()).collect(),
        });
    }
    let start_ref: Vec<Option<Mode>> = fit
        .paired
        .iter()
        .map(|p| p.start.map(|k| start.modes[k].clone()))
        .collect();
    // FRF targets: a continuation over smoothed log magnitudes (wide first: a peak the
    // start model puts 10 % off is still "seen" by the residual), ending unsmoothed.
    let stages: Vec<f64> = if fit.frf.is_empty() {
        vec![0.0]
    } else {
        spec.frf_smoothing.clone()
    };
    Ok(Prepared {
        scene,
        friction,
        params,
        names,
        fit,
        start_modes: start.modes,
        start_ref,
        warnings,
        stages,
    })
}

/// The update file's parameters selected in the scene, with their log-space bounds and
/// priors.
struct Parameters {
    params: Vec<Param>,
    names: Vec<String>,
    lo: Vec<f64>,
    hi: Vec<f64>,
    priors: Vec<(f64, f64)>,
}

/// Selects the parameters (the update file's line in errors) and narrows the bounds of
/// principal moments of inertia to the triangle inequality.
fn select_parameters(
    spec: &UpdateSpec,
    scene: &SceneParams,
    warnings: &mut Vec<Warning>,
) -> Result<Parameters> {
    let mut params: Vec<Param> = Vec::new();
    let mut names = Vec::new();
    let (mut lo, mut hi, mut priors) = (Vec::new(), Vec::new(), Vec::new());
    for (i, ps) in spec.parameters.iter().enumerate() {
        let place = |line: usize, key: &str| {
            Location::file(&spec.file)
                .at_line(line)
                .at_key(format!("parameter[{i}].{key}"))
        };
        let at = |cause: Error| Error::At {
            at: place(ps.select_line, "select"),
            cause: Box::new(cause),
        };
        let p = select_tied(scene, &ps.selectors).map_err(at)?;
        for q in &params {
            if let Some(k) = p.keys.iter().find(|k| q.keys.contains(k)) {
                return Err(at(Error::AdjustedTwice {
                    key: k.clone(),
                    by: q.selector.clone(),
                }));
            }
        }
        let (mut a, mut b) = ps.bounds.unwrap_or((p.nominal / 4.0, p.nominal * 4.0));
        if !(a <= p.nominal && p.nominal <= b) || a == b {
            return Err(Error::StartOutsideBounds {
                at: place(ps.bounds_line, "bounds"),
                start: p.nominal,
                lo: a,
                hi: b,
            });
        }
        if let Some(pr) = ps.prior {
            if !(a..=b).contains(&pr) {
                return Err(Error::OutsideBounds {
                    at: place(ps.prior_line, "prior"),
                    value: pr,
                    lo: a,
                    hi: b,
                    whose: "parameter's ",
                    note: if ps.bounds.is_none() {
                        " (the default [p0/4, 4·p0])".into()
                    } else {
                        String::new()
                    },
                });
            }
        }
        // A principal moment of inertia stays within the triangle inequality of the other
        // two (else the scene is refused and the trial point wasted): the bounds are
        // narrowed to it (a margin of 1e-6 keeps the body from degenerating to a disc).
        for key in &p.keys {
            let Some((tl, th, others)) = inertia_interval(scene, key) else {
                continue;
            };
            let others_adjusted = params
                .iter()
                .chain(std::iter::once(&p))
                .flat_map(|q| q.keys.iter())
                .filter(|k| *k != key)
                .any(|k| {
                    inertia_interval(scene, k).is_some()
                        && k.split(".inertia[").next() == key.split(".inertia[").next()
                });
            if others_adjusted {
                warnings.push(Warning::note(
                    WarningKind::Narrowed,
                    format!("{key}: another principal moment of the same body is adjusted too; trial points that violate the triangle inequality are rejected"),
                ));
                continue;
            }
            let (na, nb) = (a.max(tl * (1.0 + 1e-6)), b.min(th * (1.0 - 1e-6)));
            if na > a || nb < b {
                warnings.push(Warning::note(
                    WarningKind::Narrowed,
                    format!(
                        "{}: bounds [{a:.6e}, {b:.6e}] narrowed to [{na:.6e}, {nb:.6e}], the triangle inequality with {others} (|I₁ − I₂| ≤ I ≤ I₁ + I₂)",
                        ps.name.clone().unwrap_or_else(|| p.selector.clone())
                    ),
                ));
                a = na;
                b = nb;
            }
        }
        lo.push((a / p.nominal).ln());
        hi.push((b / p.nominal).ln());
        priors.push((
            (ps.prior.unwrap_or(p.nominal) / p.nominal).ln(),
            ps.prior_weight,
        ));
        names.push(ps.name.clone().unwrap_or_else(|| p.selector.clone()));
        params.push(p);
    }
    Ok(Parameters {
        params,
        names,
        lo,
        hi,
        priors,
    })
}

/// Pairs the target modes with the start model's modes (their sensors found in `model`).
fn pair_targets(
    spec: &UpdateSpec,
    model: &carvib_model::Model,
    start_modes: &[Mode],
    warnings: &mut Vec<Warning>,
) -> Result<Vec<Paired>> {
    let sensor_index = |name: &str, origin: &str| {
        model
            .sensors
            .iter()
            .position(|s| s.name == name)
            .ok_or_else(|| Error::NoSuchSensor {
                origin: origin.to_string(),
                sensor: name.to_string(),
                sensors: model.sensors.iter().map(|s| s.name.clone()).collect(),
            })
    };
    let mut paired: Vec<Paired> = Vec::new();
    for t in &spec.modes {
        let sensors = t
            .shape
            .iter()
            .map(|(s, _)| sensor_index(s, &t.origin))
            .collect::<Result<Vec<_>>>()?;
        let mut amplitude = Vec::new();
        for (s, v) in &t.amplitude {
            if spec.amplitude_input.is_none() {
                return Err(Error::NeedsLinearInput {
                    origin: t.origin.clone(),
                    sensor: s.clone(),
                    scene: spec.scene.clone(),
                });
            }
            amplitude.push((sensor_index(s, &t.origin)?, 20.0 * v.log10(), s.clone()));
        }
        paired.push(Paired {
            target: t.clone(),
            sensors,
            amplitude,
            shape: t.shape.iter().map(|(_, v)| C64::new(*v, 0.0)).collect(),
            start: None,
            pairing: String::new(),
        });
    }
    let macs: Vec<ShapeMac> = paired
        .iter()
        .map(|p| {
            let p = p.clone();
            Box::new(move |m: &Mode| shape_mac(&p, m)) as ShapeMac
        })
        .collect();
    let cands: Vec<Candidate> = paired
        .iter()
        .zip(&macs)
        .map(|(p, f)| Candidate {
            frequency_hz: p.target.frequency_hz,
            model_mode: p.target.model_mode,
            shape_mac: (!p.shape.is_empty()).then_some(f.as_ref()),
        })
        .collect();
    let pairs =
        pair(&cands, start_modes, spec.frequency_window, spec.min_mac).map_err(|(i, m)| {
            Error::Pairing {
                origin: paired[i].target.origin.clone(),
                why: m,
            }
        })?;
    for (p, q) in paired.iter_mut().zip(pairs) {
        p.start = q.mode;
        p.pairing = q.how;
        if p.start.is_none() {
            warnings.push(Warning::serious(
                WarningKind::Unpaired,
                format!("target mode {}: {}", p.label(), p.pairing),
            ));
        }
        if let Some(t) = q.near_tie {
            warnings.push(Warning::note(
                WarningKind::NearTie,
                format!("target mode {}: {t}", p.label()),
            ));
        }
    }

    Ok(paired)
}

/// The FRF targets' channels on model sensors, with their lines in band.
struct FrfChannels {
    frf: Vec<FrfChan>,
    frf_norm: Vec<f64>,
    frf_inputs: Vec<FrfInput>,
}

fn frf_channels(
    frfs: &[FrfTarget],
    model: &carvib_model::Model,
    warnings: &mut Vec<Warning>,
) -> Result<FrfChannels> {
    let mut frf = Vec::new();
    let mut frf_norm = Vec::new();
    let mut frf_inputs = Vec::new();
    for (ti, f) in frfs.iter().enumerate() {
        let mut count = 0;
        for c in &f.measured.channels {
            let sensor = model
                .sensors
                .iter()
                .position(|s| s.name == c.name)
                .ok_or_else(|| Error::ChannelNotASensor {
                    target: f.name.clone(),
                    channel: c.name.clone(),
                })?;
            let mut lines = Vec::new();
            let mut db = Vec::new();
            for k in 0..c.frequency_hz.len() {
                let fr = c.frequency_hz[k];
                let mag = c.re[k].hypot(c.im[k]);
                if fr >= f.band.0 && fr <= f.band.1 && fr > 0.0 && mag > 0.0 && mag.is_finite() {
                    lines.push(fr);
                    db.push(20.0 * mag.log10());
                }
            }
            if lines.is_empty() {
                warnings.push(Warning::note(
                    WarningKind::Frf,
                    format!("{}: channel {} has no line in the band", f.name, c.name),
                ));
                continue;
            }
            count += lines.len();
            frf.push(FrfChan {
                target: ti,
                name: c.name.clone(),
                sensor,
                lines,
                db_raw: db.clone(),
                db,
                kernel: Vec::new(),
            });
        }
        if count == 0 {
            return Err(Error::EmptyBand {
                target: f.name.clone(),
                lo: f.band.0,
                hi: f.band.1,
            });
        }
        frf_norm.push(f.weight / (count as f64).sqrt());
        frf_inputs.push(f.input.clone());
    }

    Ok(FrfChannels {
        frf,
        frf_norm,
        frf_inputs,
    })
}

/// Runs the update of `spec`; `frfs` are its `[[frf]]` entries read by the caller.
pub fn update(spec: &UpdateSpec, frfs: Vec<FrfTarget>) -> Result<UpdateResult> {
    update_with_progress(spec, frfs, &|_| {})
}

/// As [`update`], calling `progress` once per iteration.
pub fn update_with_progress(
    spec: &UpdateSpec,
    frfs: Vec<FrfTarget>,
    progress: &dyn Fn(&Progress),
) -> Result<UpdateResult> {
    let t0 = std::time::Instant::now();
    let Prepared {
        scene,
        friction,
        params,
        names,
        mut fit,
        start_modes,
        start_ref,
        mut warnings,
        stages,
    } = prepare(spec, &frfs)?;
    let n = params.len();
    let x0 = vec![0.0; n];
    fit.set_smoothing(stages[0]);
    let p0 = fit.eval(&x0, &start_ref, true)?;
    if p0.r.is_empty() {
        return Err(Error::AllWeightsZero);
    }

    let Solved {
        u,
        reference,
        history,
        trial_evaluations,
        jacobians,
        jacobian_evaluations,
        termination,
        converged,
    } = solve(
        &mut fit,
        &x0,
        &start_ref,
        &stages,
        spec.max_evaluations,
        progress,
        &mut warnings,
    )?;
    let x = fit.x_of_u(&u);
    let end = fit.eval(&x, &reference, true)?;
    let analysis = analyse(&fit, &scene, &params, &names, &x, &end, spec)?;
    warnings.extend(analysis.warnings);
    if !converged {
        warnings.push(Warning::serious(
            WarningKind::NotConverged,
            format!(
                "the solver did not converge ({}): the parameters are where it stopped",
                termination.last().cloned().unwrap_or_default()
            ),
        ));
    }
    let evaluations = trial_evaluations + jacobian_evaluations + analysis.evaluations;

    let values = fit.ev.values(&x);
    let parameters = parameter_results(
        &fit,
        &params,
        &names,
        &values,
        &analysis.at_bound,
        &analysis.std_percent,
    );
    let mode_targets = mode_target_results(&fit, &start_modes, &p0, &end);
    final_pair_warnings(
        &fit,
        &mode_targets,
        &start_ref,
        &start_modes,
        &end,
        spec,
        &mut warnings,
    );
    let (final_mac, final_mac_labels) = final_mac_table(&fit, &end);
    let frf_channels = frf_channel_results(&fit, &frfs, &p0, &end);
    // The scene gets 6 significant digits (far finer than any σ of a real test).
    let pairs: Vec<(&Param, f64)> = params
        .iter()
        .zip(values.iter().map(|&v| round_significant(v, 6)))
        .collect();
    let updated_text = scene.text_with(&pairs, true)?;
    // Serious first, in one list.
    warnings.sort_by_key(|w| !w.serious);
    let serious = warnings.iter().filter(|w| w.serious).count();
    let status = if converged && serious == 0 {
        "Converged".to_string()
    } else if converged {
        format!("Not a trustworthy fit: the solver stopped at a minimum, but {serious} serious warning(s) (listed first)")
    } else {
        format!("Not converged ({serious} serious warning(s), listed first)")
    };
    Ok(UpdateResult {
        update_file: spec.file.display().to_string(),
        scene: spec.scene.display().to_string(),
        model_file: scene.model_file.display().to_string(),
        friction,
        converged: converged && serious == 0,
        status,
        parameters,
        mode_targets,
        frf_channels,
        cost_before: p0.cost(),
        cost_after: end.cost(),
        iterations: jacobians,
        evaluations,
        jacobian: spec.jacobian,
        analytic_parameters: if fit.rows_analytic() {
            fit.analytic.iter().filter(|a| a.is_some()).count()
        } else {
            0
        },
        termination: termination.join(", "),
        history,
        singular_values: analysis.singular_values,
        correlation: analysis.correlation,
        unidentifiable: analysis.unidentifiable,
        folds: analysis.folds,
        correlated_pairs: analysis.correlated,
        unreachable: analysis.unreachable,
        suggestions: analysis.suggestions,
        final_mac,
        final_mac_labels,
        warnings,
        wall_s: t0.elapsed().as_secs_f64(),
        updated_text,
    })
}

/// Where the solver ended, over all smoothing stages.
struct Solved {
    u: Vec<f64>,
    reference: Vec<Option<Mode>>,
    history: Vec<HistoryEntry>,
    trial_evaluations: usize,
    jacobians: usize,
    jacobian_evaluations: usize,
    termination: Vec<String>,
    converged: bool,
}

/// The Levenberg–Marquardt fit, stage by stage (smoothed FRF stages first), from the start
/// point `x0`; failed trial points are noted in `warnings`.
fn solve(
    fit: &mut Fit,
    x0: &[f64],
    start_ref: &[Option<Mode>],
    stages: &[f64],
    max_evaluations: usize,
    progress: &dyn Fn(&Progress),
    warnings: &mut Vec<Warning>,
) -> Result<Solved> {
    let n = x0.len();
    let mut u = fit.u_of_x(x0);
    let mut reference = start_ref.to_vec();
    let mut reference_id = 0;
    let mut history = Vec::new();
    let mut trial_evaluations = 0;
    let mut jacobians = 0;
    let mut jacobian_evaluations = 0;
    let mut termination = Vec::new();
    let mut converged = true;
    for (stage, &sigma) in stages.iter().enumerate() {
        let last = stage + 1 == stages.len();
        fit.set_smoothing(sigma);
        let mut prob = Problem {
            stage,
            fit: &*fit,
            u: na34::DVector::from_vec(u.clone()),
            cur: None,
            reference: RefCell::new(reference.clone()),
            reference_id: Cell::new(reference_id),
            history: RefCell::new(std::mem::take(&mut history)),
            evaluations: trial_evaluations,
            jacobians: Cell::new(jacobians),
            jacobian_evaluations: Cell::new(jacobian_evaluations),
            error: None,
            failures: Vec::new(),
            progress,
        };
        prob.set(&u);
        let mut lm = LevenbergMarquardt::new();
        lm = if last {
            // Relative step 1e-6 in the (scaled) variables: parameters to ~1e-6, far below
            // any σ; MINPACK's default (~1e-8) spends a dozen rejected steps on the last digits.
            lm.with_xtol(1e-6)
        } else {
            // A smoothed stage only has to bring the start near.
            lm.with_ftol(1e-4).with_xtol(1e-4)
        };
        if max_evaluations > 0 {
            lm = lm.with_patience(max_evaluations.div_ceil(n + 1).max(1));
        }
        let (prob, report) = lm.minimize(prob);
        if let Some(e) = prob.error {
            return Err(e);
        }
        // The point the solver ends on is its accepted one (re-evaluated after a rejected
        // last trial).
        prob.accept();
        if let Some(f) = prob.failures.first() {
            warnings.push(Warning::note(
                WarningKind::FailedTrials,
                format!(
                    "{} trial point(s) could not be evaluated and were rejected (first: {f})",
                    prob.failures.len()
                ),
            ));
        }
        u = prob.u.iter().copied().collect();
        reference = prob.reference.into_inner();
        reference_id = prob.reference_id.get();
        history = prob.history.into_inner();
        trial_evaluations = prob.evaluations;
        jacobians = prob.jacobians.get();
        jacobian_evaluations = prob.jacobian_evaluations.get();
        let how = termination_text(&report.termination, last, &mut converged);
        termination.push(if stages.len() > 1 {
            format!("{how} (smoothing {sigma})")
        } else {
            how
        });
    }
    Ok(Solved {
        u,
        reference,
        history,
        trial_evaluations,
        jacobians,
        jacobian_evaluations,
        termination,
        converged,
    })
}

/// The solver's termination in words; a stop without convergence at the last stage
/// clears `converged`.
fn termination_text(t: &TerminationReason, last: bool, converged: &mut bool) -> String {
    match t {
        TerminationReason::Converged { ftol, xtol } => format!(
            "solver stopped: {}",
            match (ftol, xtol) {
                (true, true) => "cost and step tolerances met",
                (true, false) => "cost tolerance met",
                _ => "step tolerance met",
            }
        ),
        TerminationReason::ResidualsZero => "solver stopped: residuals zero".into(),
        TerminationReason::Orthogonal => {
            "solver stopped: gradient orthogonal to the residuals".into()
        }
        TerminationReason::NoImprovementPossible(what) => {
            format!("solver stopped: no improvement possible ({what} at machine precision)")
        }
        other => {
            if last {
                *converged = false;
            }
            format!("solver did not converge: {other:?}")
        }
    }
}

/// Warnings on the final pairs: lost, far off, below min_mac, and changed against the
/// start model's shapes (tracked step by step vs. matched directly).
fn final_pair_warnings(
    fit: &Fit,
    mode_targets: &[ModeTargetResult],
    start_ref: &[Option<Mode>],
    start_modes: &[Mode],
    end: &Point,
    spec: &UpdateSpec,
    warnings: &mut Vec<Warning>,
) {
    let direct = track_modes_global(
        &start_ref.iter().flatten().cloned().collect::<Vec<_>>(),
        &end.modes,
        0.0,
    );
    let mut k = 0;
    for ((pp, t), tr) in fit.paired.iter().zip(mode_targets).zip(&end.tracked) {
        if pp.start.is_none() {
            continue;
        }
        let d = direct.get(k).copied().flatten();
        k += 1;
        let Some(a) = &t.after else {
            warnings.push(Warning::serious(
                WarningKind::Lost,
                format!(
                    "target {}: lost at the solution (MAC below {})",
                    pp.label(),
                    spec.min_mac
                ),
            ));
            continue;
        };
        let off = a.frequency_hz / t.frequency_hz - 1.0;
        if off.abs() > spec.frequency_window {
            warnings.push(Warning::serious(
                WarningKind::FarOff,
                format!(
                    "target {}: paired with mode {} ({:.2} Hz, {}), {:+.2} % off — more than the ±{:.0} % pairing window: this pair does not fit",
                    pp.label(),
                    a.number,
                    a.frequency_hz,
                    a.label,
                    100.0 * off,
                    100.0 * spec.frequency_window
                ),
            ));
        }
        if let Some(m) = a.mac {
            if m < spec.min_mac {
                warnings.push(Warning::serious(
                    WarningKind::Lost,
                    format!(
                        "target {}: the updated mode's MAC with the measured shape is {m:.3} (below min_mac {})",
                        pp.label(),
                        spec.min_mac
                    ),
                ));
            }
        }
        if let (Some(d), Some(tr)) = (d, tr) {
            if d.index != *tr {
                let s0 = pp.start.map(|s| &start_modes[s]);
                let mac_tr = s0.map_or(0.0, |s| mac(&s.dof_shape, &end.modes[*tr].dof_shape));
                warnings.push(Warning::serious(
                    WarningKind::PairingChanged,
                    format!(
                        "target {}: followed step by step it ends on mode {} ({:.2} Hz, MAC {mac_tr:.3} with its start mode), but the final mode most like its start mode is mode {} ({:.2} Hz, MAC {:.3}): the modes exchanged shapes on the way; check the pairing (final MAC table)",
                        pp.label(),
                        tr + 1,
                        end.modes[*tr].frequency_hz,
                        d.index + 1,
                        end.modes[d.index].frequency_hz,
                        d.mac
                    ),
                ));
            }
        }
    }
}

/// Each mode target before (start model) and after (solution), with its amplitudes.
fn mode_target_results(
    fit: &Fit,
    start_modes: &[Mode],
    p0: &Point,
    end: &Point,
) -> Vec<ModeTargetResult> {
    let state = |pp: &Paired, m: &Mode, k: usize| ModeState {
        number: k + 1,
        label: m.label.clone(),
        frequency_hz: m.frequency_hz,
        damping_ratio: m.damping_ratio,
        mac: (!pp.shape.is_empty()).then(|| shape_mac(pp, m)),
    };
    fit.paired
        .iter()
        .zip(&end.tracked)
        .enumerate()
        .map(|(i, (pp, tr))| {
            let before = pp.start.map(|k| state(pp, &start_modes[k], k));
            let after = tr.map(|k| state(pp, &end.modes[k], k));
            ModeTargetResult {
                name: pp.target.name.clone().unwrap_or_default(),
                origin: pp.target.origin.clone(),
                frequency_hz: pp.target.frequency_hz,
                damping_ratio: pp.target.damping_ratio,
                shape_sensors: pp.shape.len(),
                pairing: pp.pairing.clone(),
                used: pp.start.is_some(),
                before,
                after,
                amplitudes: pp
                    .amplitude
                    .iter()
                    .enumerate()
                    .map(|(k, a)| AmplitudeResult {
                        sensor: a.2.clone(),
                        target: 10f64.powf(a.1 / 20.0),
                        before: p0.amplitudes[i].get(k).copied(),
                        after: end.amplitudes[i].get(k).copied(),
                    })
                    .collect(),
            }
        })
        .collect()
}

/// Each parameter: start, updated, bounds, at a bound, σ.
fn parameter_results(
    fit: &Fit,
    params: &[Param],
    names: &[String],
    values: &[f64],
    at_bound: &[bool],
    std_percent: &[Option<f64>],
) -> Vec<ParamResult> {
    (0..params.len())
        .map(|j| {
            let p = &params[j];
            let b = (p.nominal * fit.lo[j].exp(), p.nominal * fit.hi[j].exp());
            ParamResult {
                name: names[j].clone(),
                param: ParamInfo::from(p),
                start: p.nominal,
                updated: values[j],
                change_percent: 100.0 * (values[j] / p.nominal - 1.0),
                bounds: b,
                at_bound: at_bound[j],
                std_percent: std_percent[j],
            }
        })
        .collect()
}

/// MAC of the measured shapes (rows) with the final modes of all shape targets
/// (columns), and the targets' labels.
fn final_mac_table(fit: &Fit, end: &Point) -> (Vec<Vec<f64>>, Vec<String>) {
    let used: Vec<(usize, &Paired)> = fit
        .paired
        .iter()
        .enumerate()
        .filter(|(i, p)| !p.shape.is_empty() && end.tracked[*i].is_some())
        .collect();
    let final_mac: Vec<Vec<f64>> = used
        .iter()
        .map(|(_, p)| {
            used.iter()
                .map(|(j, _)| shape_mac(p, &end.modes[end.tracked[*j].unwrap_or(0)]))
                .collect()
        })
        .collect();
    let final_mac_labels: Vec<String> = used.iter().map(|(_, p)| p.label()).collect();
    (final_mac, final_mac_labels)
}

/// Each FRF target channel's RMS dB difference at the start and at the solution.
fn frf_channel_results(
    fit: &Fit,
    frfs: &[FrfTarget],
    p0: &Point,
    end: &Point,
) -> Vec<FrfChannelResult> {
    let rms = |a: &[f64], b: &[f64]| {
        (a.iter().zip(b).map(|(x, y)| (x - y).powi(2)).sum::<f64>() / a.len().max(1) as f64).sqrt()
    };
    fit.frf
        .iter()
        .enumerate()
        .map(|(i, c)| FrfChannelResult {
            target: frfs[c.target].name.clone(),
            channel: c.name.clone(),
            lines: c.lines.len(),
            rms_db_before: rms(&p0.frf_db[i], &c.db),
            rms_db_after: rms(&end.frf_db[i], &c.db),
        })
        .collect()
}

/// The costs of the accepted points of `history` evaluated afresh (a new model per point,
/// tracking from the accepted point each names as its reference): the cost is a function
/// of the parameters and the accepted path alone, so these equal the history's bit for bit.
pub fn reevaluate_accepted(
    spec: &UpdateSpec,
    frfs: &[FrfTarget],
    history: &[HistoryEntry],
) -> Result<Vec<(usize, f64)>> {
    let mut pr = prepare(spec, frfs)?;
    let mut refs: std::collections::HashMap<usize, Vec<Option<Mode>>> =
        std::collections::HashMap::new();
    refs.insert(0, pr.start_ref.clone());
    let mut stage = usize::MAX;
    let mut out = Vec::new();
    for h in history.iter().filter(|h| h.accepted) {
        if h.stage != stage {
            stage = h.stage;
            pr.fit.set_smoothing(pr.stages[stage]);
        }
        let reference = refs.get(&h.reference).ok_or_else(|| Error::NotAccepted {
            evaluation: h.evaluation,
            reference: h.reference,
        })?;
        let p = pr.fit.eval(&h.x, reference, true)?;
        out.push((h.evaluation, p.cost()));
        if p.lost(&pr.fit) == 0 {
            refs.insert(h.evaluation, pr.fit.tracked_modes(&p));
        }
    }
    Ok(out)
}

/// The Jacobian ∂r/∂ln p of an update file's residuals (priors included) by both routes at
/// one point: the check of the analytic one.
#[derive(Debug, Clone)]
pub struct JacobianCheck {
    /// What each row measures, and each column's parameter.
    pub rows: Vec<String>,
    pub params: Vec<String>,
    /// The fit's Jacobian (analytic columns where the parameter allows, see
    /// [`JacobianMethod::Analytic`]) and the central differences of the whole model.
    pub analytic: DMatrix<f64>,
    pub differences: DMatrix<f64>,
    /// Which columns were analytic.
    pub analytic_columns: Vec<bool>,
}

/// [`JacobianCheck`] at `x = ln(p/p0)` (the start model at `x = 0`), the targets paired as
/// the update pairs them.
pub fn check_jacobian(spec: &UpdateSpec, frfs: &[FrfTarget], x: &[f64]) -> Result<JacobianCheck> {
    let mut spec = spec.clone();
    spec.jacobian = JacobianMethod::Analytic;
    let mut pr = prepare(&spec, frfs)?;
    if x.len() != pr.params.len() {
        return Err(Error::WrongLength {
            what: "check_jacobian",
            got: x.len(),
            expected: pr.params.len(),
        });
    }
    pr.fit
        .set_smoothing(pr.stages.last().copied().unwrap_or(0.0));
    let p = pr.fit.eval(x, &pr.start_ref, true)?;
    let (analytic, _) = pr.fit.jacobian_x(&p, true)?;
    let all: Vec<usize> = (0..x.len()).collect();
    let (differences, _) = pr.fit.jacobian_differences(&p, true, &all)?;
    Ok(JacobianCheck {
        rows: pr
            .fit
            .rows(true)
            .into_iter()
            .map(|r| pr.fit.row_label(r))
            .collect(),
        params: pr.names.clone(),
        analytic,
        differences,
        analytic_columns: pr
            .fit
            .analytic
            .iter()
            .map(|a| a.is_some() && pr.fit.rows_analytic())
            .collect(),
    })
}

/// What [`analyse`] finds at the solution.
struct Analysis {
    singular_values: Vec<f64>,
    correlation: Vec<Vec<f64>>,
    unidentifiable: Vec<Unidentifiable>,
    folds: Vec<Unidentifiable>,
    correlated: Vec<(usize, usize, f64)>,
    unreachable: Vec<Unreachable>,
    suggestions: Vec<Suggestion>,
    at_bound: Vec<bool>,
    std_percent: Vec<Option<f64>>,
    warnings: Vec<Warning>,
    evaluations: usize,
}

/// Orthonormal basis of the column space of `a` (singular values above `rel` of the
/// largest).
fn range_basis(a: &DMatrix<f64>, rel: f64) -> DMatrix<f64> {
    if a.ncols() == 0 || a.nrows() == 0 {
        return DMatrix::zeros(a.nrows(), 0);
    }
    let svd = a.clone().svd(true, false);
    let u = svd.u.expect("U was asked for");
    let smax = svd.singular_values.iter().copied().fold(0.0, f64::max);
    let keep: Vec<usize> = (0..svd.singular_values.len())
        .filter(|&k| smax > 0.0 && svd.singular_values[k] > rel * smax)
        .collect();
    DMatrix::from_fn(a.nrows(), keep.len(), |i, c| u[(i, keep[c])])
}

fn project_out(q: &DMatrix<f64>, v: &DVector<f64>) -> DVector<f64> {
    if q.ncols() == 0 {
        return v.clone();
    }
    v - q * (q.transpose() * v)
}

/// Identifiability, reachability and bounds at the solution `x` (`end`: its point with
/// priors).
fn analyse(
    fit: &Fit,
    scene: &SceneParams,
    params: &[Param],
    names: &[String],
    x: &[f64],
    end: &Point,
    spec: &UpdateSpec,
) -> Result<Analysis> {
    let n = x.len();
    let mut warnings = Vec::new();
    let mut evaluations = 0;
    let reference = fit.tracked_modes(end);
    // Targets only (the priors are the last rows).
    let rows = fit.rows(false);
    let mt = rows.len();
    let (jf, e) = fit.jacobian_x(end, true)?;
    evaluations += e;
    let jt = jf.rows(0, mt).into_owned();
    let rt = DVector::from_column_slice(&end.r[..mt]);

    // Full SVD: with fewer residuals than parameters the missing directions are zero
    // singular values (rows of zeros added), not dropped.
    let padded = if jt.nrows() < n {
        let mut p = DMatrix::zeros(n, n);
        p.rows_mut(0, jt.nrows()).copy_from(&jt);
        p
    } else {
        jt.clone()
    };
    let svd = padded.svd(false, true);
    let sv: Vec<f64> = svd.singular_values.iter().copied().collect();
    let smax = sv.iter().copied().fold(0.0, f64::max);
    let jtj = jt.transpose() * &jt;
    let eps = 1e-9 * smax * smax + 1e-300;
    let cov = (jtj.clone() + DMatrix::identity(n, n) * eps)
        .try_inverse()
        .unwrap_or_else(|| DMatrix::zeros(n, n));
    let correlation: Vec<Vec<f64>> = (0..n)
        .map(|i| {
            (0..n)
                .map(|j| cov[(i, j)] / (cov[(i, i)] * cov[(j, j)]).sqrt().max(1e-300))
                .collect()
        })
        .collect();

    // Bounds: at a bound relative to the bound's range; active where the gradient pushes
    // outward.
    let g = jf.transpose() * DVector::from_column_slice(&end.r);
    let at_bound: Vec<bool> = (0..n)
        .map(|j| {
            let range = fit.hi[j] - fit.lo[j];
            (x[j] - fit.lo[j]) < AT_BOUND * range || (fit.hi[j] - x[j]) < AT_BOUND * range
        })
        .collect();
    let active: Vec<bool> = (0..n)
        .map(|j| {
            let range = fit.hi[j] - fit.lo[j];
            let at_lo = (x[j] - fit.lo[j]) < AT_BOUND * range;
            let at_hi = (fit.hi[j] - x[j]) < AT_BOUND * range;
            (at_lo && g[j] > 0.0) || (at_hi && g[j] < 0.0)
        })
        .collect();
    bound_warnings(fit, params, names, x, &at_bound, &active, &mut warnings);

    let vt = svd.v_t.expect("V was asked for");
    let (unidentifiable, folds) = unseen_directions(
        fit,
        x,
        &reference,
        &sv,
        &vt,
        &rt,
        names,
        &mut warnings,
        &mut evaluations,
    );
    let correlated = correlated_pairs(&correlation, &unidentifiable, &folds, names, &mut warnings);
    // Standard deviations from the scatter of the residuals (targets only).
    let s2 = (mt > n).then(|| rt.norm_squared() / (mt - n) as f64);
    let std_percent: Vec<Option<f64>> = (0..n)
        .map(|j| s2.map(|s2| 100.0 * (s2 * cov[(j, j)]).sqrt()))
        .collect();

    // Reachability: the residual the free parameters can still reduce (its projection on
    // the range of their Jacobian columns, priors included) and the rest.
    let free: Vec<usize> = (0..n).filter(|&j| !active[j]).collect();
    let jfree = DMatrix::from_fn(jf.nrows(), free.len(), |i, c| jf[(i, free[c])]);
    // Directions of tiny singular value are left out: at a fold the residual can have a
    // large component along one without the parameters being able to remove it.
    let q = range_basis(&jfree, SINGULAR_RATIO);
    let rfull = DVector::from_column_slice(&end.r);
    let reducible = 0.5 * (q.transpose() * &rfull).norm_squared();
    let total = half_sq(&end.r);
    let stationary = reducible <= STATIONARY * total;
    let (unreachable, urows) = out_of_reach(fit, &rows, &rt, end, &active, stationary);
    // Other scene parameters ranked by the reduction each would bring (linear, the fitted
    // ones re-adjusting): only when something is out of reach.
    let mut suggestions = Vec::new();
    if !unreachable.is_empty() {
        suggestions = self::suggestions(
            fit,
            scene,
            params,
            x,
            end,
            &reference,
            &q,
            &rfull,
            &urows,
            &mut evaluations,
        );
        warnings.push(unreachable_warning(&unreachable, &suggestions));
    }
    let _ = spec;
    Ok(Analysis {
        singular_values: sv,
        correlation,
        unidentifiable,
        folds,
        correlated,
        unreachable,
        suggestions,
        at_bound,
        std_percent,
        warnings,
        evaluations,
    })
}

/// A serious warning for each parameter at a bound (`active`: the data push outward).
fn bound_warnings(
    fit: &Fit,
    params: &[Param],
    names: &[String],
    x: &[f64],
    at_bound: &[bool],
    active: &[bool],
    warnings: &mut Vec<Warning>,
) {
    let n = x.len();
    for j in 0..n {
        if at_bound[j] {
            let b = (
                params[j].nominal * fit.lo[j].exp(),
                params[j].nominal * fit.hi[j].exp(),
            );
            let pct = 100.0 * (x[j].exp() - 1.0);
            warnings.push(Warning::serious(
                WarningKind::AtBound,
                format!(
                    "{} ended at a bound ({pct:+.2} %, bounds {:.6e} … {:.6e}){}",
                    names[j],
                    b.0,
                    b.1,
                    if active[j] {
                        ": the data would move it further"
                    } else {
                        ""
                    }
                ),
            ));
        }
    }
}

/// Directions the Jacobian does not see (singular value below SINGULAR_RATIO of the
/// largest): undetermined, or determined by the curvature the residual left gives them
/// (a fold, from second differences along the direction).
#[allow(clippy::too_many_arguments)]
fn unseen_directions(
    fit: &Fit,
    x: &[f64],
    reference: &[Option<Mode>],
    sv: &[f64],
    vt: &DMatrix<f64>,
    rt: &DVector<f64>,
    names: &[String],
    warnings: &mut Vec<Warning>,
    evaluations: &mut usize,
) -> (Vec<Unidentifiable>, Vec<Unidentifiable>) {
    let n = x.len();
    let mt = rt.len();
    let smax = sv.iter().copied().fold(0.0, f64::max);
    let mut unidentifiable = Vec::new();
    let mut folds = Vec::new();
    for (k, &s) in sv.iter().enumerate() {
        let ratio = if smax > 0.0 { s / smax } else { 0.0 };
        if ratio >= SINGULAR_RATIO {
            continue;
        }
        let v: Vec<f64> = (0..n).map(|j| vt[(k, j)]).collect();
        // Σ rᵢ vᵀ∇²rᵢ v from second differences of the residuals along v.
        let curvature = {
            let h = CURVATURE_STEP;
            let side = |sgn: f64| {
                let xs: Vec<f64> = x.iter().zip(&v).map(|(a, b)| a + sgn * h * b).collect();
                fit.eval(&xs, reference, false).map(|p| p.r)
            };
            *evaluations += 2;
            match (side(1.0), side(-1.0)) {
                (Ok(a), Ok(b)) if a.len() == mt && b.len() == mt => {
                    let second: f64 = (0..mt)
                        .map(|i| rt[i] * (a[i] + b[i] - 2.0 * rt[i]) / (h * h))
                        .sum();
                    Some(s * s + second)
                }
                _ => None,
            }
        };
        let curvature_ratio = curvature.map(|c| c.max(0.0).sqrt() / smax.max(1e-300));
        let dir: Vec<(usize, f64)> = (0..n)
            .map(|j| (j, v[j]))
            .filter(|(_, v)| v.abs() > 0.2)
            .collect();
        let sign = if dir.first().is_some_and(|d| d.1 < 0.0) {
            -1.0
        } else {
            1.0
        };
        let terms: Vec<String> = dir
            .iter()
            .map(|&(j, v)| format!("{:+.2}·ln({})", sign * v, names[j]))
            .collect();
        let who: Vec<&str> = dir.iter().map(|&(j, _)| names[j].as_str()).collect();
        if let Some(c) = curvature_ratio.filter(|&c| c >= SINGULAR_RATIO) {
            let message = format!(
                "the Jacobian alone does not tell apart {} at the solution (singular value {ratio:.1e} of the largest), but the residual left does (curvature along {}: {c:.1e} of the best-determined direction): the split is the data's, not the start's — the solution lies on a fold, where the targets ask for more than these parameters can give",
                who.join(" and "),
                terms.join(" ")
            );
            warnings.push(Warning::note(WarningKind::Unidentifiable, message.clone()));
            folds.push(Unidentifiable {
                singular_value_ratio: ratio,
                curvature_ratio,
                direction: dir,
                message,
            });
            continue;
        }
        let message = if who.len() == 1 {
            format!(
                "the targets do not determine {} (singular value {:.1e} of the largest): it stays near its start value, not fitted by the data",
                who[0], ratio
            )
        } else {
            format!(
                "the targets cannot tell apart {}: moving along {} changes the residual only {:.1e} as much as the best-determined direction; only a combination of them (a product, ratio or sum) is determined, and the split between them is the start's, not the data's",
                who.join(" and "),
                terms.join(" "),
                ratio
            )
        };
        warnings.push(Warning::serious(
            WarningKind::Unidentifiable,
            message.clone(),
        ));
        unidentifiable.push(Unidentifiable {
            singular_value_ratio: ratio,
            curvature_ratio,
            direction: dir,
            message,
        });
    }
    (unidentifiable, folds)
}

/// Pairs of parameters with |ρ| > CORRELATION_FLAG; a note for those not already in an
/// unidentifiable direction or fold.
fn correlated_pairs(
    correlation: &[Vec<f64>],
    unidentifiable: &[Unidentifiable],
    folds: &[Unidentifiable],
    names: &[String],
    warnings: &mut Vec<Warning>,
) -> Vec<(usize, usize, f64)> {
    let n = correlation.len();
    let mut correlated = Vec::new();
    for i in 0..n {
        for j in i + 1..n {
            if correlation[i][j].abs() > CORRELATION_FLAG {
                correlated.push((i, j, correlation[i][j]));
            }
        }
    }
    for &(i, j, c) in &correlated {
        let in_null = unidentifiable
            .iter()
            .chain(folds)
            .any(|u| u.direction.iter().any(|d| d.0 == i) && u.direction.iter().any(|d| d.0 == j));
        if !in_null {
            warnings.push(Warning::note(
                WarningKind::Correlated,
                format!(
                    "{} and {} are strongly correlated (ρ = {c:+.3}): the targets barely tell them apart",
                    names[i], names[j]
                ),
            ));
        }
    }
    correlated
}

/// At a stationary solution, the target rows left off by more than REACH_TOL, and their
/// row indices.
fn out_of_reach(
    fit: &Fit,
    rows: &[Row],
    rt: &DVector<f64>,
    end: &Point,
    active: &[bool],
    stationary: bool,
) -> (Vec<Unreachable>, Vec<usize>) {
    let mut unreachable = Vec::new();
    let mut urows = Vec::new();
    if stationary {
        for (i, &row) in rows.iter().enumerate() {
            if rt[i].abs() <= REACH_TOL {
                continue;
            }
            let (pi, quantity) = match row {
                Row::Frequency(p) => (p, "frequency"),
                Row::Damping(p) => (p, "damping"),
                Row::Shape(p) => (p, "shape"),
                _ => continue,
            };
            let pp = &fit.paired[pi];
            let Some(m) = end.tracked[pi].map(|k| &end.modes[k]) else {
                continue;
            };
            let (target_value, closest) = match quantity {
                "frequency" => (pp.target.frequency_hz, m.frequency_hz),
                "damping" => (pp.target.damping_ratio.unwrap_or(0.0), m.damping_ratio),
                _ => (1.0, shape_mac(pp, m)),
            };
            urows.push(i);
            unreachable.push(Unreachable {
                target: pp.label(),
                quantity: quantity.into(),
                target_value,
                closest,
                residual: rt[i],
                bound_limited: active.iter().any(|&a| a),
            });
        }
    }
    (unreachable, urows)
}

/// Other scene parameters ranked by the reduction each would bring if freed (linear at
/// the solution, the fitted ones re-adjusting; `q`: basis of the fitted columns' range,
/// `urows`: the rows out of reach).
#[allow(clippy::too_many_arguments)]
fn suggestions(
    fit: &Fit,
    scene: &SceneParams,
    params: &[Param],
    x: &[f64],
    end: &Point,
    reference: &[Option<Mode>],
    q: &DMatrix<f64>,
    rfull: &DVector<f64>,
    urows: &[usize],
    evaluations: &mut usize,
) -> Vec<Suggestion> {
    let mt = fit.rows(false).len();
    let cost_t = half_sq(&end.r[..mt]);
    let mut suggestions = Vec::new();
    let fitted: Vec<&String> = params.iter().flat_map(|p| p.keys.iter()).collect();
    let others: Vec<Param> = scene
        .physical_parameters()
        .into_iter()
        .filter(|p| p.nominal > 0.0 && !p.keys.iter().any(|k| fitted.contains(&k)))
        .collect();
    let left = project_out(q, rfull);
    // Analytic columns where every key has a known matrix derivative (no evaluation),
    // central differences for the others.
    let elements: Vec<Option<Vec<ElementValue>>> = others
        .iter()
        .map(|o| {
            let mech = &end.model.as_ref()?.0;
            if fit.jacobian != JacobianMethod::Analytic {
                return None;
            }
            o.keys.iter().map(|k| mech.element_value(k)).collect()
        })
        .collect();
    let exact: Vec<usize> = (0..others.len())
        .filter(|&k| elements[k].is_some())
        .collect();
    let analytic_cols = fit
        .jacobian_analytic_of(
            end,
            true,
            &exact
                .iter()
                .map(|&k| (None, elements[k].as_deref().unwrap_or(&[])))
                .collect::<Vec<_>>(),
        )
        .filter(|_| !exact.is_empty());
    let by_differences: Vec<usize> = (0..others.len())
        .filter(|k| analytic_cols.is_none() || !exact.contains(k))
        .collect();
    let diff_cols = par_map(&by_differences, |&k| -> Option<DVector<f64>> {
        let o = &others[k];
        let mut ps = params.to_vec();
        ps.push(o.clone());
        let ev = Evaluator::new(scene.clone(), ps, fit.ev.friction);
        let side = |h: f64| {
            let mut xs = x.to_vec();
            xs.push(h);
            fit.eval_with(&ev, &xs, reference, true).ok().map(|p| p.r)
        };
        let (a, b) = (side(STEP)?, side(-STEP)?);
        (a.len() == rfull.len() && b.len() == rfull.len()).then(|| {
            DVector::from_iterator(
                a.len(),
                a.iter().zip(&b).map(|(a, b)| (a - b) / (2.0 * STEP)),
            )
        })
    });
    *evaluations += 2 * by_differences.len();
    let mut cols: Vec<Option<DVector<f64>>> = vec![None; others.len()];
    for (&k, c) in by_differences.iter().zip(diff_cols) {
        cols[k] = c;
    }
    if let Some(a) = &analytic_cols {
        for (c, &k) in exact.iter().enumerate() {
            cols[k] = Some(a.column(c).into_owned());
        }
    }
    for (o, c) in others.iter().zip(cols) {
        let Some(c) = c else { continue };
        let cp = project_out(q, &c);
        let cc = cp.norm_squared();
        if cc <= 1e-12 * c.norm_squared().max(1e-300) {
            continue;
        }
        // The change that removes most (linear), within a factor of SUGGESTION_RANGE and
        // what the scene accepts (a principal moment within the triangle inequality).
        let (mut dlo, mut dhi) = (-SUGGESTION_RANGE.ln(), SUGGESTION_RANGE.ln());
        let mut limit = format!("a factor of {SUGGESTION_RANGE}");
        if let Some((tl, th, _)) = o.keys.first().and_then(|k| inertia_interval(scene, k)) {
            let (a, b) = (
                (tl * (1.0 + 1e-6) / o.nominal).ln(),
                (th * (1.0 - 1e-6) / o.nominal).ln(),
            );
            if a > dlo || b < dhi {
                limit = "the triangle inequality of the inertia".into();
            }
            dlo = dlo.max(a);
            dhi = dhi.min(b);
        }
        let a = cp.dot(&left);
        let free = -a / cc;
        let delta = free.clamp(dlo, dhi);
        let after = &left + &cp * delta;
        suggestions.push(Suggestion {
            selector: o.selector.clone(),
            nominal: o.nominal,
            change_percent: 100.0 * (delta.exp() - 1.0),
            limited_by: (delta != free).then_some(limit),
            cost_now: cost_t,
            cost_predicted: half_sq(&after.as_slice()[..mt]),
            residuals_predicted: urows.iter().map(|&i| after[i]).collect(),
        });
    }
    // Least predicted cost first; those that remove (numerically) all of it by the
    // smallest change (their predicted costs differ only by round-off).
    let floor = 1e-12 * cost_t;
    suggestions.sort_by(|a, b| {
        let key = |s: &Suggestion| {
            (
                s.cost_predicted.max(floor),
                (1.0 + s.change_percent / 100.0).ln().abs(),
            )
        };
        let (ka, kb) = (key(a), key(b));
        ka.0.total_cmp(&kb.0).then(ka.1.total_cmp(&kb.1))
    });
    suggestions.truncate(SUGGESTIONS);
    suggestions
}

/// The serious warning on the targets out of reach, with the best suggestion.
fn unreachable_warning(unreachable: &[Unreachable], suggestions: &[Suggestion]) -> Warning {
    let what: Vec<String> = unreachable
        .iter()
        .map(|u| match u.quantity.as_str() {
            "frequency" => format!(
                "{} frequency (closest reachable {:.3} Hz, {:+.2} %)",
                u.target,
                u.closest,
                100.0 * (u.closest / u.target_value - 1.0)
            ),
            "damping" => format!(
                "{} damping {:.2} % (closest reachable {:.2} %)",
                u.target,
                100.0 * u.target_value,
                100.0 * u.closest
            ),
            _ => format!(
                "{} shape (closest reachable MAC {:.3})",
                u.target, u.closest
            ),
        })
        .collect();
    let bound = unreachable.iter().any(|u| u.bound_limited);
    let best = suggestions.first().map_or(String::new(), |s| {
        format!(
            "; freeing `{}` would reduce the targets' cost {:.3e} → {:.3e} (linear prediction, it {:+.1} %{})",
            s.selector,
            s.cost_now,
            s.cost_predicted,
            s.change_percent,
            s.limited_by
                .as_ref()
                .map_or(String::new(), |l| format!(", limited by {l}"))
        )
    });
    Warning::serious(
        WarningKind::Unreachable,
        format!(
            "out of reach with these parameters{}: {}{best}",
            if bound { " within their bounds" } else { "" },
            what.join("; ")
        ),
    )
}

/// `v` rounded to `digits` significant digits.
pub fn round_significant(v: f64, digits: i32) -> f64 {
    if v == 0.0 || !v.is_finite() {
        return v;
    }
    let e = v.abs().log10().floor() as i32;
    let scale = 10f64.powi(digits - 1 - e);
    let r = (v * scale).round() / scale;
    // print-exact: go through the decimal text
    format!("{r:.*e}", (digits - 1) as usize)
        .parse()
        .unwrap_or(r)
}
