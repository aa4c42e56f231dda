//! The fit: a bounded nonlinear least-squares problem solved by Levenberg–Marquardt
//! (crate `levenberg-marquardt`, MINPACK's trust-region variant), with the targets' modes
//! tracked by MAC from one evaluated model to the next.
//!
//! Variables: `x_j = ln(p_j/p0_j)` within the log bounds `[a_j, b_j]`, reached through
//! `x = a + (b − a)(1 + sin u)/2` so that every model the optimiser evaluates respects the
//! bounds (MINUIT's transformation). The Jacobian is a central difference of the residuals
//! in `x` (each column two full modal analyses, modes tracked against the centre's), times
//! `dx/du`.
//!
//! Residuals (each times its weight): frequency `100·(f − f_t)/f_t` [%], damping
//! `100·(ζ − ζ_t)` [% points], shape `100·(1 − MAC)` at the target's sensors, prior
//! `100·ln(p/p_prior)` [~%], FRF `20·log10(|H|/|H_t|)/√N` on the N lines of a target's
//! band (its sum of squares is the mean square dB difference).

use crate::sensitivity::ParamInfo;
use crate::spec::{ModeTarget, UpdateSpec};
use crate::{select_tied, Error, Evaluator, Result};
use carvib_mech::frf::{linear_frf_values, FrfInput};
use carvib_mech::linear::Mode;
use carvib_mech::tracking::track_modes;
use carvib_model::{FrictionMode, Param, SceneParams};
use carvib_signal::modal::mac;
use carvib_signal::FrfSet;
use levenberg_marquardt::{LeastSquaresProblem, LevenbergMarquardt};
use nalgebra::{Complex, DMatrix};
use nalgebra034 as na34;
use serde::Serialize;
use std::cell::RefCell;

type C64 = Complex<f64>;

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

/// Measured FRFs of one `[[frf]]` entry, read by the caller (`carvib_rig::read_measured`,
/// units converted to the model's) with the linear input of the scenario's rig.
#[derive(Debug, Clone)]
pub struct FrfTarget {
    pub name: String,
    pub measured: FrfSet,
    pub input: FrfInput,
    pub band: (f64, f64),
    pub weight: f64,
}

/// A target mode and its partner in the start model.
#[derive(Debug, Clone)]
struct Paired {
    target: ModeTarget,
    /// Indices of the shape's sensors among the model's sensors.
    sensors: Vec<usize>,
    shape: Vec<C64>,
    /// Index of the start model's mode, or None (reported, not used).
    start: Option<usize>,
    pairing: String,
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

struct Fit {
    ev: Evaluator,
    lo: Vec<f64>,
    hi: Vec<f64>,
    priors: Vec<(f64, f64)>,
    paired: Vec<Paired>,
    wf: f64,
    wd: f64,
    ws: f64,
    min_mac: f64,
    frf: Vec<FrfChan>,
    frf_inputs: Vec<FrfInput>,
    frf_norm: Vec<f64>,
}

/// One evaluated point.
#[derive(Debug, Clone)]
struct Point {
    x: Vec<f64>,
    r: Vec<f64>,
    /// Per paired target: the tracked model mode (index into `modes`) and its MAC to the
    /// reference.
    tracked: Vec<Option<usize>>,
    modes: Vec<Mode>,
    /// Per FRF channel, the model's dB on its lines.
    frf_db: Vec<Vec<f64>>,
}

impl Point {
    fn cost(&self) -> f64 {
        0.5 * self.r.iter().map(|v| v * v).sum::<f64>()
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
    fn needs_modes(&self) -> bool {
        self.paired.iter().any(|p| p.start.is_some())
    }

    /// Residuals at `x`, each target mode tracked from its mode in `reference`.
    fn eval(&self, x: &[f64], reference: &[Option<Mode>], with_priors: bool) -> Result<Point> {
        let (modes, mech, lin) = if self.needs_modes() {
            let e = self.ev.evaluate(x)?;
            (e.modes, e.mech, e.lin)
        } else {
            let (m, l) = self.ev.linearize(x)?;
            (Vec::new(), m, l)
        };
        let refs: Vec<Mode> = reference.iter().flatten().cloned().collect();
        let t = track_modes(&refs, &modes, self.min_mac);
        let mut tracked = vec![None; self.paired.len()];
        let mut k = 0;
        for (i, r) in reference.iter().enumerate() {
            if r.is_some() {
                tracked[i] = t[k].map(|t| t.index);
                k += 1;
            }
        }
        let mut r = Vec::new();
        for (p, tr) in self.paired.iter().zip(&tracked) {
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
        }
        if with_priors {
            for (j, &(xp, w)) in self.priors.iter().enumerate() {
                if w > 0.0 {
                    r.push(w * 100.0 * (x[j] - xp));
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
        Ok(Point {
            x: x.to_vec(),
            r,
            tracked,
            modes,
            frf_db,
        })
    }

    fn tracked_modes(&self, p: &Point) -> Vec<Option<Mode>> {
        p.tracked
            .iter()
            .map(|t| t.map(|i| p.modes[i].clone()))
            .collect()
    }

    /// Jacobian ∂r/∂x by central differences around `p` (modes tracked from `p`'s).
    fn jacobian_x(&self, p: &Point, with_priors: bool) -> Result<(DMatrix<f64>, usize)> {
        let reference = self.tracked_modes(p);
        let n = p.x.len();
        // The 2n evaluations are independent: spread over the available cores (at most 2
        // threads: the machine is usually shared, and two halve the wall time).
        let evals: Vec<(usize, f64)> = (0..n).flat_map(|c| [(c, STEP), (c, -STEP)]).collect();
        let threads = std::thread::available_parallelism()
            .map_or(1, |v| v.get())
            .clamp(1, 2);
        let chunk = evals.len().div_ceil(threads);
        type Side = (usize, f64, Result<Vec<f64>>);
        let results: Vec<Vec<Side>> = std::thread::scope(|sc| {
            let handles: Vec<_> = evals
                .chunks(chunk)
                .map(|part| {
                    let reference = &reference;
                    sc.spawn(move || {
                        part.iter()
                            .map(|&(c, h)| {
                                let mut xp = p.x.clone();
                                xp[c] += h;
                                (c, h, self.eval(&xp, reference, with_priors).map(|e| e.r))
                            })
                            .collect::<Vec<_>>()
                    })
                })
                .collect();
            handles
                .into_iter()
                .map(|h| h.join().expect("a Jacobian thread panicked"))
                .collect()
        });
        let mut plus: Vec<Option<Result<Vec<f64>>>> = (0..n).map(|_| None).collect();
        let mut minus: Vec<Option<Result<Vec<f64>>>> = (0..n).map(|_| None).collect();
        for r in results {
            for (c, h, v) in r {
                if h > 0.0 {
                    plus[c] = Some(v);
                } else {
                    minus[c] = Some(v);
                }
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
        let mut cols: Vec<Vec<f64>> = Vec::with_capacity(n);
        for c in 0..n {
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
                    return Err(Error::Invalid(format!(
                        "the Jacobian at {:?}: neither neighbour of `{}` can be evaluated: {e}",
                        self.ev.values(&p.x),
                        self.ev.params[c].selector
                    )))
                }
                _ => unreachable!("both sides of every column are evaluated"),
            };
            cols.push(col);
        }
        let m = cols.first().map_or(0, Vec::len);
        let mut j = DMatrix::zeros(m, n);
        for (c, col) in cols.iter().enumerate() {
            for i in 0..m {
                j[(i, c)] = col[i];
            }
        }
        Ok((j, 2 * n))
    }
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

struct Problem<'a> {
    stage: usize,
    fit: &'a Fit,
    u: na34::DVector<f64>,
    cur: Option<Point>,
    reference: Vec<Option<Mode>>,
    history: RefCell<Vec<HistoryEntry>>,
    evaluations: usize,
    error: Option<Error>,
    /// Trial points that could not be evaluated (rejected).
    failures: Vec<String>,
}

impl Problem<'_> {
    fn set(&mut self, u: &[f64]) {
        let x = self.fit.x_of_u(u);
        match self.fit.eval(&x, &self.reference, true) {
            Ok(p) => {
                self.evaluations += 1;
                let lost = p.lost(self.fit);
                if lost == 0 {
                    self.reference = self.fit.tracked_modes(&p);
                }
                self.history.borrow_mut().push(HistoryEntry {
                    evaluation: self.evaluations,
                    cost: p.cost(),
                    lost_modes: lost,
                    stage: self.stage,
                    values: self.fit.ev.values(&x),
                });
                self.cur = Some(p);
            }
            Err(e) => match self.cur.as_ref().map(|p| p.r.len()) {
                // A trial point whose model cannot be built or solved (statics, modes):
                // a large residual, so the optimiser rejects the step and shortens it.
                Some(len) if len > 0 => {
                    self.evaluations += 1;
                    let r = vec![LOST; len];
                    let cost = 0.5 * LOST * LOST * len as f64;
                    self.history.borrow_mut().push(HistoryEntry {
                        evaluation: self.evaluations,
                        cost,
                        lost_modes: usize::MAX,
                        stage: self.stage,
                        values: self.fit.ev.values(&x),
                    });
                    self.failures.push(e.to_string());
                    self.cur = Some(Point {
                        x,
                        r,
                        tracked: vec![None; self.fit.paired.len()],
                        modes: Vec::new(),
                        frf_db: Vec::new(),
                    });
                }
                _ => {
                    self.cur = None;
                    self.error = Some(e);
                }
            },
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
        let p = self.cur.as_ref()?;
        let (jx, _) = self.fit.jacobian_x(p, true).ok()?;
        let u: Vec<f64> = self.u.iter().copied().collect();
        let d = self.fit.dx_du(&u);
        let (m, n) = jx.shape();
        // Counted through a RefCell-free path: the evaluations of the Jacobian are
        // reported from the number of calls (2n + 1 each).
        JAC_CALLS.with(|c| c.set(c.get() + 1));
        Some(na34::DMatrix::from_fn(m, n, |i, j| jx[(i, j)] * d[j]))
    }
}

thread_local! {
    static JAC_CALLS: std::cell::Cell<usize> = const { std::cell::Cell::new(0) };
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
    pub values: Vec<f64>,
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
}

#[derive(Debug, Clone, Serialize)]
pub struct FrfChannelResult {
    pub target: String,
    pub channel: String,
    pub lines: usize,
    pub rms_db_before: f64,
    pub rms_db_after: f64,
}

/// A direction of the parameters the targets do not determine.
#[derive(Debug, Clone, Serialize)]
pub struct Unidentifiable {
    pub singular_value_ratio: f64,
    /// (parameter index, component of the direction in ln p) for components > 0.2.
    pub direction: Vec<(usize, f64)>,
    pub message: String,
}

#[derive(Debug, Clone, Serialize)]
pub struct UpdateResult {
    pub update_file: String,
    pub scene: String,
    pub model_file: String,
    pub friction: FrictionMode,
    pub parameters: Vec<ParamResult>,
    pub mode_targets: Vec<ModeTargetResult>,
    pub frf_channels: Vec<FrfChannelResult>,
    pub cost_before: f64,
    pub cost_after: f64,
    pub iterations: usize,
    pub evaluations: usize,
    pub termination: String,
    pub history: Vec<HistoryEntry>,
    /// Of the weighted Jacobian ∂r/∂ln p at the solution (targets only, no priors).
    pub singular_values: Vec<f64>,
    pub correlation: Vec<Vec<f64>>,
    pub unidentifiable: Vec<Unidentifiable>,
    pub correlated_pairs: Vec<(usize, usize, f64)>,
    pub warnings: Vec<String>,
    pub wall_s: f64,
    /// The model file with the adjusted numbers changed (old values as comments).
    #[serde(skip)]
    pub updated_text: String,
}

/// Runs the update of `spec`; `frfs` are its `[[frf]]` entries read by the caller.
pub fn update(spec: &UpdateSpec, frfs: Vec<FrfTarget>) -> Result<UpdateResult> {
    let t0 = std::time::Instant::now();
    let scene = SceneParams::open(&spec.scene)?;
    let friction = match spec.friction {
        Some(f) => f,
        None => carvib_model::load_scenario(&spec.scene)?.analysis.friction,
    };
    // Parameters, with the update file's line in errors.
    let mut params: Vec<Param> = Vec::new();
    let mut names = Vec::new();
    let (mut lo, mut hi, mut priors) = (Vec::new(), Vec::new(), Vec::new());
    for (i, ps) in spec.parameters.iter().enumerate() {
        let at = |m: String| {
            crate::spec::spec_error(&spec.file, ps.line, &format!("parameter[{i}].select"), m)
        };
        let p = select_tied(&scene, &ps.selectors).map_err(|e| at(e.to_string()))?;
        for q in &params {
            if let Some(k) = p.keys.iter().find(|k| q.keys.contains(k)) {
                return Err(at(format!("`{k}` is already adjusted by `{}`", q.selector)));
            }
        }
        let (a, b) = ps.bounds.unwrap_or((p.nominal / 4.0, p.nominal * 4.0));
        if !(a <= p.nominal && p.nominal <= b) || a == b {
            return Err(crate::spec::spec_error(
                &spec.file,
                ps.line,
                &format!("parameter[{i}].bounds"),
                format!(
                    "[{a}, {b}] does not contain the start value {} (the file's) strictly",
                    p.nominal
                ),
            ));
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
    let n = params.len();
    let ev = Evaluator::new(scene.clone(), params.clone(), friction);
    let x0 = vec![0.0; n];
    let start = ev.evaluate(&x0)?;
    let model = &start.mech.model;
    let mut warnings = Vec::new();

    // Pair the target modes with the start model's modes.
    let sensor_index = |name: &str, origin: &str| {
        model
            .sensors
            .iter()
            .position(|s| s.name == name)
            .ok_or_else(|| {
                Error::Invalid(format!(
                    "{origin}: shape at `{name}`: the model has no such sensor (sensors: {})",
                    model
                        .sensors
                        .iter()
                        .map(|s| s.name.as_str())
                        .collect::<Vec<_>>()
                        .join(", ")
                ))
            })
    };
    let mut paired: Vec<Paired> = Vec::new();
    for t in &spec.modes {
        let sensors = t
            .shape
            .iter()
            .map(|(s, _)| sensor_index(s, &t.origin))
            .collect::<Result<Vec<_>>>()?;
        paired.push(Paired {
            target: t.clone(),
            sensors,
            shape: t.shape.iter().map(|(_, v)| C64::new(*v, 0.0)).collect(),
            start: None,
            pairing: String::new(),
        });
    }
    let nm = start.modes.len();
    let mut taken = vec![false; nm];
    // 1. explicit mode numbers
    for p in paired.iter_mut() {
        if let Some(k) = p.target.model_mode {
            if k > nm {
                return Err(Error::Invalid(format!(
                    "{}: model_mode = {k}, but the start model has {nm} modes",
                    p.target.origin
                )));
            }
            if taken[k - 1] {
                return Err(Error::Invalid(format!(
                    "{}: model_mode = {k} is already paired with another target",
                    p.target.origin
                )));
            }
            taken[k - 1] = true;
            p.start = Some(k - 1);
            p.pairing = format!("mode {k} as given");
        }
    }
    // 2. by the MAC of the measured shape, best pairs first
    let mut cands = Vec::new();
    for (i, p) in paired.iter().enumerate() {
        if p.start.is_none() && !p.shape.is_empty() {
            for (k, m) in start.modes.iter().enumerate() {
                if (m.frequency_hz / p.target.frequency_hz).ln().abs()
                    <= spec.frequency_window.ln_1p()
                {
                    cands.push((i, k, shape_mac(p, m)));
                }
            }
        }
    }
    cands.sort_by(|a, b| b.2.total_cmp(&a.2));
    let mut done = vec![false; paired.len()];
    for &(i, k, m) in &cands {
        if done[i] || taken[k] || m < spec.min_mac {
            continue;
        }
        done[i] = true;
        taken[k] = true;
        paired[i].start = Some(k);
        paired[i].pairing = format!("mode {} by shape (MAC {m:.3})", k + 1);
    }
    for (i, p) in paired.iter_mut().enumerate() {
        if p.start.is_none() && !p.shape.is_empty() && !done[i] {
            let best = cands
                .iter()
                .filter(|c| c.0 == i)
                .max_by(|a, b| a.2.total_cmp(&b.2));
            p.pairing = match best {
                Some(&(_, k, m)) => format!(
                    "not tracked: no free model mode within ±{:.0} % of its frequency reaches MAC {} with the measured shape (best: mode {} at {:.2} Hz, MAC {m:.3}{}); not used",
                    100.0 * spec.frequency_window,
                    spec.min_mac,
                    k + 1,
                    start.modes[k].frequency_hz,
                    if taken[k] { ", paired with another target" } else { "" }
                ),
                None => format!(
                    "not tracked: no model mode within ±{:.0} % of its frequency; not used",
                    100.0 * spec.frequency_window
                ),
            };
            warnings.push(format!(
                "target mode {} ({:.3} Hz): {}",
                p.target
                    .name
                    .clone()
                    .unwrap_or_else(|| p.target.origin.clone()),
                p.target.frequency_hz,
                p.pairing
            ));
        }
    }
    // 3. frequency-only targets: nearest free mode
    for p in paired.iter_mut() {
        if p.start.is_none() && p.shape.is_empty() {
            let d = |k: usize| {
                (start.modes[k].frequency_hz / p.target.frequency_hz)
                    .ln()
                    .abs()
            };
            let best = (0..nm)
                .filter(|&k| !taken[k] && d(k) <= spec.frequency_window.ln_1p())
                .min_by(|&a, &b| d(a).total_cmp(&d(b)));
            if let Some(k) = best {
                taken[k] = true;
                p.start = Some(k);
                p.pairing = format!("mode {} by frequency", k + 1);
            } else {
                p.pairing = format!(
                    "not paired: no free model mode within ±{:.0} % of its frequency; not used",
                    100.0 * spec.frequency_window
                );
            }
        }
    }

    // FRF targets: channels on model sensors, lines in band.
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
                .ok_or_else(|| {
                    Error::Invalid(format!(
                        "{}: channel `{}` is not a sensor of the model (give a map)",
                        f.name, c.name
                    ))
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
                warnings.push(format!(
                    "{}: channel {} has no line in the band",
                    f.name, c.name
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
            return Err(Error::Invalid(format!(
                "{}: no measured line in the band {}–{} Hz",
                f.name, f.band.0, f.band.1
            )));
        }
        frf_norm.push(f.weight / (count as f64).sqrt());
        frf_inputs.push(f.input.clone());
    }

    let mut fit = Fit {
        ev,
        lo,
        hi,
        priors,
        paired,
        wf: spec.weight_frequency,
        wd: spec.weight_damping,
        ws: spec.weight_shape,
        min_mac: spec.min_mac,
        frf,
        frf_inputs,
        frf_norm,
    };
    if !fit.needs_modes() && fit.frf.is_empty() {
        return Err(Error::Invalid(format!(
            "{}: no target could be used ({})",
            spec.file.display(),
            warnings.join("; ")
        )));
    }
    let start_ref: Vec<Option<Mode>> = fit
        .paired
        .iter()
        .map(|p| p.start.map(|k| start.modes[k].clone()))
        .collect();
    let p0 = fit.eval(&x0, &start_ref, true)?;
    if fit.paired.iter().any(|p| p.start.is_some()) && p0.r.is_empty() {
        return Err(Error::Invalid(
            "all weights are zero: nothing to fit".into(),
        ));
    }
    if p0.r.is_empty() {
        return Err(Error::Invalid(
            "all weights are zero: nothing to fit".into(),
        ));
    }

    JAC_CALLS.with(|c| c.set(0));
    let mut u = fit.u_of_x(&x0);
    let mut reference = start_ref.clone();
    let mut history = Vec::new();
    let mut trial_evaluations = 0;
    let mut termination = Vec::new();
    // FRF targets: a continuation over smoothed log magnitudes (wide first: a peak the
    // start model puts 10 % off is still "seen" by the residual), ending unsmoothed.
    let stages: Vec<f64> = if fit.frf.is_empty() {
        vec![0.0]
    } else {
        spec.frf_smoothing.clone()
    };
    for (stage, &sigma) in stages.iter().enumerate() {
        let last = stage + 1 == stages.len();
        fit.set_smoothing(sigma);
        let mut prob = Problem {
            stage,
            fit: &fit,
            u: na34::DVector::from_vec(u.clone()),
            cur: None,
            reference: reference.clone(),
            history: RefCell::new(std::mem::take(&mut history)),
            evaluations: trial_evaluations,
            error: None,
            failures: Vec::new(),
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
        if spec.max_evaluations > 0 {
            lm = lm.with_patience(spec.max_evaluations.div_ceil(n + 1).max(1));
        }
        let (prob, report) = lm.minimize(prob);
        if let Some(e) = prob.error {
            return Err(e);
        }
        if let Some(f) = prob.failures.first() {
            warnings.push(format!(
                "{} trial point(s) could not be evaluated and were rejected (first: {f})",
                prob.failures.len()
            ));
        }
        u = prob.u.iter().copied().collect();
        reference = prob.reference;
        history = prob.history.into_inner();
        trial_evaluations = prob.evaluations;
        termination.push(if stages.len() > 1 {
            format!("{:?} (smoothing {sigma})", report.termination)
        } else {
            format!("{:?}", report.termination)
        });
    }
    let jac_calls = JAC_CALLS.with(|c| c.get());
    let x = fit.x_of_u(&u);
    let end = fit.eval(&x, &reference, true)?;
    let (jt, _) = fit.jacobian_x(&end, false)?;
    let evaluations = trial_evaluations + jac_calls * 2 * n + 1;

    // Identifiability from the targets' Jacobian (no priors).
    let svd = jt.clone().svd(false, true);
    let sv: Vec<f64> = svd.singular_values.iter().copied().collect();
    let smax = sv.iter().copied().fold(0.0, f64::max);
    let jtj = jt.transpose() * &jt;
    let eps = 1e-9 * smax * smax + 1e-300;
    let cov = (jtj.clone() + DMatrix::identity(n, n) * eps)
        .try_inverse()
        .unwrap_or_else(|| DMatrix::zeros(n, n));
    let corr: Vec<Vec<f64>> = (0..n)
        .map(|i| {
            (0..n)
                .map(|j| cov[(i, j)] / (cov[(i, i)] * cov[(j, j)]).sqrt().max(1e-300))
                .collect()
        })
        .collect();
    let mut unident = Vec::new();
    if let Some(vt) = &svd.v_t {
        for (k, &s) in sv.iter().enumerate() {
            let ratio = if smax > 0.0 { s / smax } else { 0.0 };
            if ratio < SINGULAR_RATIO {
                let dir: Vec<(usize, f64)> = (0..n)
                    .map(|j| (j, vt[(k, j)]))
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
                let message = if who.len() == 1 {
                    format!(
                        "the targets do not determine {} (singular value {:.1e} of the largest): it stays near its start value, not fitted by the data",
                        who[0], ratio
                    )
                } else {
                    format!(
                        "the targets cannot tell apart {}: moving along {} changes the residual {:.1e} times less than the best-determined direction; only a combination of them (a product, ratio or sum) is determined, and the split between them is the start's, not the data's",
                        who.join(" and "),
                        terms.join(" "),
                        ratio
                    )
                };
                unident.push(Unidentifiable {
                    singular_value_ratio: ratio,
                    direction: dir,
                    message,
                });
            }
        }
    }
    let mut correlated = Vec::new();
    for i in 0..n {
        for j in i + 1..n {
            if corr[i][j].abs() > CORRELATION_FLAG {
                correlated.push((i, j, corr[i][j]));
            }
        }
    }
    for u in &unident {
        warnings.push(u.message.clone());
    }
    for &(i, j, c) in &correlated {
        let in_null = unident
            .iter()
            .any(|u| u.direction.iter().any(|d| d.0 == i) && u.direction.iter().any(|d| d.0 == j));
        if !in_null {
            warnings.push(format!(
                "{} and {} are strongly correlated (ρ = {c:+.3}): the targets barely tell them apart",
                names[i], names[j]
            ));
        }
    }
    // Standard deviations from the scatter of the residuals (targets only).
    let m_rows = jt.nrows();
    let rt: Vec<f64> = {
        let e = fit.eval(&x, &reference, false)?;
        e.r
    };
    let s2 = if m_rows > n {
        Some(rt.iter().map(|v| v * v).sum::<f64>() / (m_rows - n) as f64)
    } else {
        None
    };

    let values = fit.ev.values(&x);
    let parameters: Vec<ParamResult> = (0..n)
        .map(|j| {
            let p = &params[j];
            let b = (p.nominal * fit.lo[j].exp(), p.nominal * fit.hi[j].exp());
            let at_bound = (x[j] - fit.lo[j]).abs() < 1e-4 || (fit.hi[j] - x[j]).abs() < 1e-4;
            ParamResult {
                name: names[j].clone(),
                param: ParamInfo::from(p),
                start: p.nominal,
                updated: values[j],
                change_percent: 100.0 * (values[j] / p.nominal - 1.0),
                bounds: b,
                at_bound,
                std_percent: s2.map(|s2| 100.0 * (s2 * cov[(j, j)]).sqrt()),
            }
        })
        .collect();
    for p in &parameters {
        if p.at_bound {
            warnings.push(format!(
                "{} ended at a bound ({} … {}): the data would move it further",
                p.name, p.bounds.0, p.bounds.1
            ));
        }
    }
    let state = |pp: &Paired, m: &Mode, k: usize| ModeState {
        number: k + 1,
        label: m.label.clone(),
        frequency_hz: m.frequency_hz,
        damping_ratio: m.damping_ratio,
        mac: (!pp.shape.is_empty()).then(|| shape_mac(pp, m)),
    };
    let mode_targets: Vec<ModeTargetResult> = fit
        .paired
        .iter()
        .zip(&end.tracked)
        .map(|(pp, tr)| {
            let before = pp.start.map(|k| state(pp, &start.modes[k], k));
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
            }
        })
        .collect();
    for (t, r) in mode_targets.iter().zip(&fit.paired) {
        if r.start.is_some() && t.after.is_none() {
            warnings.push(format!(
                "target {}: lost at the solution (MAC below {})",
                t.origin, spec.min_mac
            ));
        }
        if let Some(m) = t.after.as_ref().and_then(|a| a.mac) {
            if m < spec.min_mac {
                warnings.push(format!(
                    "target {} ({:.3} Hz): the updated mode's MAC with the measured shape is {m:.3}",
                    t.origin, t.frequency_hz
                ));
            }
        }
    }
    let rms = |a: &[f64], b: &[f64]| {
        (a.iter().zip(b).map(|(x, y)| (x - y).powi(2)).sum::<f64>() / a.len().max(1) as f64).sqrt()
    };
    let frf_channels: Vec<FrfChannelResult> = fit
        .frf
        .iter()
        .enumerate()
        .map(|(i, c)| FrfChannelResult {
            target: frfs[c.target].name.clone(),
            channel: c.name.clone(),
            lines: c.lines.len(),
            rms_db_before: rms(&p0.frf_db[i], &c.db),
            rms_db_after: rms(&end.frf_db[i], &c.db),
        })
        .collect();
    // The scene gets 6 significant digits (far finer than any σ of a real test).
    let pairs: Vec<(&Param, f64)> = params
        .iter()
        .zip(values.iter().map(|&v| round_significant(v, 6)))
        .collect();
    let updated_text = scene.text_with(&pairs, true)?;
    Ok(UpdateResult {
        update_file: spec.file.display().to_string(),
        scene: spec.scene.display().to_string(),
        model_file: scene.model_file.display().to_string(),
        friction,
        parameters,
        mode_targets,
        frf_channels,
        cost_before: p0.cost(),
        cost_after: end.cost(),
        iterations: jac_calls,
        evaluations,
        termination: termination.join(", "),
        history,
        singular_values: sv,
        correlation: corr,
        unidentifiable: unident,
        correlated_pairs: correlated,
        warnings,
        wall_s: t0.elapsed().as_secs_f64(),
        updated_text,
    })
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
