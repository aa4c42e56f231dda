//! Stability of a periodic solution from its Floquet multipliers.
//!
//! The variational equation of the full (uncondensed) model about the solution,
//! `M δq̈ + C δq̇ + K δq + Gᵀ δf = 0`, with each element's tangent over each AFT sample
//! interval (piecewise constant): a smooth element adds `∂f/∂x`, `∂f/∂ẋ`; a Jenkins slider
//! (and an exact DLFT slider, as a Jenkins one with its `stiffness` on the DLFT solution's
//! stick–slip pattern) carries an extra state δw (slider position): stuck, `δf = k_t (δx − δw)`, `δẇ = 0`;
//! sliding, `δf = 0` and δw is reset to δx after the interval. The monodromy matrix is
//! the product of the interval matrix exponentials and resets (runs of equal tangents
//! share one exponential). The solution is stable when every multiplier lies in the unit
//! circle up to `1e-5`; multipliers at 1 by the model's structure (free wheel spin, the
//! undetermined position of a slider that never slips; counted by
//! [`Hbm::neutral_multipliers`]) are neutral: they are set aside, and the largest of the
//! others is the reported `max_multiplier`.

use crate::elements::{Element, Evaluation};
use crate::expm::expm;
use crate::solve::{mul, Hbm, Solution};
use nalgebra::{DMatrix, DVector};

/// Floquet result of one solution.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Floquet {
    /// Largest modulus among the multipliers that are not structurally neutral.
    pub max_multiplier: f64,
    /// Multipliers set aside as neutral (the ones nearest 1, as many as
    /// [`Hbm::neutral_multipliers`] counts).
    pub neutral: usize,
    pub stable: bool,
}

/// Elements carrying a slider position state: the Jenkins element and the exact (DLFT)
/// slider, whose rigid stick the variational equation takes as its Jenkins tangent (the
/// spring `stiffness`, stuck samples only, on the DLFT solution's stick–slip pattern).
fn is_slider(e: &Element) -> bool {
    matches!(e, Element::Jenkins { .. } | Element::Exact { .. })
}

/// Tolerance on |μ| − 1 for "stable".
pub const MULTIPLIER_TOLERANCE: f64 = 1e-5;

impl Hbm {
    /// Stability of `s` from its largest Floquet multiplier that is not structurally
    /// neutral (see the module text and [`Hbm::neutral_multipliers`]).
    pub fn floquet(&self, s: &Solution) -> Floquet {
        let evals = self.evaluations(s);
        let neutral = self.neutral_of(&evals);
        let mu = match self.multipliers_of(s, &evals) {
            Some(mut m) => {
                // Set aside the `neutral` multipliers nearest 1 (exactly 1 in exact
                // arithmetic); the largest of the rest decides.
                m.sort_by(|a, b| (a - 1.0).norm().total_cmp(&(b - 1.0).norm()));
                m.iter().skip(neutral).map(|z| z.norm()).fold(0.0, f64::max)
            }
            None => f64::NAN,
        };
        Floquet {
            max_multiplier: mu,
            neutral,
            stable: mu.is_finite() && mu <= 1.0 + MULTIPLIER_TOLERANCE,
        }
    }

    /// How many multipliers of `s` are 1 by the model's structure, whatever the solution:
    /// a constant displacement δq that no spring and no element sees (`K δq = 0`,
    /// `G δq = 0`: a free wheel spin) is a periodic solution of the variational equation
    /// (one multiplier 1 each); where it is undamped too (`C δq = 0`) the drift `t·δq` is
    /// one as well (a second multiplier 1, a Jordan pair). A Jenkins slider stuck over the
    /// whole period keeps its position as a constant state (one more).
    pub fn neutral_multipliers(&self, s: &Solution) -> usize {
        self.neutral_of(&self.evaluations(s))
    }

    /// [`Hbm::neutral_multipliers`] from the solution's element evaluations.
    fn neutral_of(&self, evals: &[Evaluation]) -> usize {
        let md = &self.model;
        let n = md.dofs();
        let null = |rows: &[&DMatrix<f64>]| -> usize {
            let total: usize = rows.iter().map(|r| r.nrows()).sum();
            let mut a = DMatrix::<f64>::zeros(total.max(n), n);
            let mut at = 0;
            for r in rows {
                // Each block scaled to unit largest entry, so K (N/m) and G (1) weigh alike.
                let scale = r.amax().max(1e-300);
                a.view_mut((at, 0), (r.nrows(), n)).copy_from(&(*r / scale));
                at += r.nrows();
            }
            let sv = a.singular_values();
            let top = sv.amax().max(1e-300);
            n - sv.iter().filter(|v| **v > 1e-9 * top).count()
        };
        let positions = null(&[&md.k, &md.g]);
        let drifts = null(&[&md.k, &md.g, &md.c]);
        let stuck_sliders = self
            .elements
            .iter()
            .zip(evals)
            .filter(|(e, ev)| is_slider(e) && ev.stuck_fraction() == 1.0)
            .count();
        positions + drifts + stuck_sliders
    }

    /// All Floquet multipliers of `s` (None: singular mass matrix).
    pub fn multipliers(&self, s: &Solution) -> Option<Vec<nalgebra::Complex<f64>>> {
        self.multipliers_of(s, &self.evaluations(s))
    }

    /// [`Hbm::multipliers`] from the solution's element evaluations.
    fn multipliers_of(
        &self,
        s: &Solution,
        evals: &[Evaluation],
    ) -> Option<Vec<nalgebra::Complex<f64>>> {
        let md = &self.model;
        let n = md.dofs();
        let jenkins: Vec<usize> = self
            .elements
            .iter()
            .enumerate()
            .filter(|(_, e)| is_slider(e))
            .map(|(i, _)| i)
            .collect();
        let nw = jenkins.len();
        let ns = 2 * n + nw;
        let minv = md.m.clone().try_inverse()?;
        let nt = self.fourier.samples;
        let dt = 2.0 * std::f64::consts::PI / s.omega / nt as f64;
        // Tangent of each element on each sample: (k, c, stuck Jenkins k_t or sliding).
        let tangent = |t: usize| -> Vec<(f64, f64, bool)> {
            self.elements
                .iter()
                .zip(evals)
                .map(|(e, ev)| match e {
                    Element::Jenkins { .. } => (ev.dfdx[t], 0.0, ev.stuck[t]),
                    // The rigid stick as a stiff spring on the solution's stick pattern.
                    Element::Exact { stiffness, .. } => {
                        (if ev.stuck[t] { *stiffness } else { 0.0 }, 0.0, ev.stuck[t])
                    }
                    _ => (ev.dfdx[t], ev.dfdxd[t], false),
                })
                .collect()
        };
        // Every interval's matrix is A0 = [[0, I], [−M⁻¹K, −M⁻¹C]] plus, per element, the
        // rank-one terms −(k, c)·u_i g_i in the lower blocks (u_i = M⁻¹ g_iᵀ) and, for a
        // slider, its state's column +k_t u_i (the force −Gᵀ(−k_t δw)).
        let mut a0 = DMatrix::zeros(ns, ns);
        a0.view_mut((0, n), (n, n))
            .copy_from(&DMatrix::identity(n, n));
        a0.view_mut((n, 0), (n, n)).copy_from(&(-&minv * &md.k));
        a0.view_mut((n, n), (n, n)).copy_from(&(-&minv * &md.c));
        let u: Vec<DVector<f64>> = (0..md.g.nrows())
            .map(|i| &minv * md.g.row(i).transpose())
            .collect();
        let build = |tg: &[(f64, f64, bool)]| -> DMatrix<f64> {
            let mut a = a0.clone();
            for (i, &(kx, cx, _)) in tg.iter().enumerate() {
                let gi = md.g.row(i);
                for (off, v) in [(0, kx), (n, cx)] {
                    if v == 0.0 {
                        continue;
                    }
                    for c in 0..n {
                        let gv = v * gi[c];
                        if gv != 0.0 {
                            let mut col = a.column_mut(off + c);
                            col.rows_mut(n, n).axpy(-gv, &u[i], 1.0);
                        }
                    }
                }
                if let Some(w) = jenkins.iter().position(|&j| j == i) {
                    a.column_mut(2 * n + w)
                        .rows_mut(n, n)
                        .copy_from(&(&u[i] * kx));
                }
            }
            a
        };
        // A sliding slider's state is reset to δx = g_i δq after the interval: row 2n + w
        // of the monodromy becomes g_i times its rows 0..n (the other rows stay).
        let reset = |tg: &[(f64, f64, bool)], phi: &mut DMatrix<f64>| {
            for (w, &i) in jenkins.iter().enumerate() {
                if !tg[i].2 {
                    let row = md.g.row(i) * phi.rows(0, n);
                    phi.row_mut(2 * n + w).copy_from(&row);
                }
            }
        };
        // The tangent is averaged over groups of samples (the first Magnus term of each
        // group, a second-order exponential integrator), so at most `floquet_intervals`
        // exponentials per period — within runs of equal slider states: a group never
        // spans a slider's stick/slip switch, so each slider's stuck spring and its reset
        // stay exact (a sliding slider carries no force, and its reset at the end of the
        // group equals the per-sample ones). (`floquet_intervals` ≥ N: one interval per
        // sample, the earlier scheme.)
        let group = nt.div_ceil(self.floquet_intervals.max(1)).max(1);
        let states = |t: usize| -> Vec<bool> { jenkins.iter().map(|&i| tangent(t)[i].2).collect() };
        let mean_tangent = |t0: usize, len: usize| -> Vec<(f64, f64, bool)> {
            let mut tg = tangent(t0);
            for t in t0 + 1..t0 + len {
                for (a, b) in tg.iter_mut().zip(tangent(t)) {
                    a.0 += b.0;
                    a.1 += b.1;
                }
            }
            for a in tg.iter_mut() {
                a.0 /= len as f64;
                a.1 /= len as f64;
            }
            tg
        };
        let mut phi = DMatrix::<f64>::identity(ns, ns);
        let mut t = 0;
        while t < nt {
            // The group: up to `group` samples of the slider states at t.
            let st = states(t);
            let mut len = 1;
            while len < group && t + len < nt && (nw == 0 || states(t + len) == st) {
                len += 1;
            }
            let tg = mean_tangent(t, len);
            let e = expm(&(build(&tg) * (dt * len as f64)))?;
            phi = mul(&e, &phi);
            reset(&tg, &mut phi);
            t += len;
        }
        Some(phi.complex_eigenvalues().iter().copied().collect())
    }
}
