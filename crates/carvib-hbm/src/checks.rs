//! Which lines of a sweep get the two expensive checks: the Floquet multipliers and the
//! re-solve with 2H harmonics.
//!
//! Both cost more than the sweep itself when done everywhere (a 54-state monodromy from
//! N matrix exponentials per line; Newton on twice the unknowns). `Checks::Local`, the
//! default, spends them where the verdict can change:
//!
//! * **Stability** can only change at a bifurcation of the periodic branch. The sweep
//!   detects folds (a line it could reach only by arc-length or level continuation) and
//!   the non-smooth events of this model: an element entering or leaving a whole-period
//!   regime (a strut that stuck the whole period begins to slip, a tyre that was always in
//!   contact lifts off). The multipliers are computed on those lines and their
//!   neighbours, on the largest-response line, on the first and last line, and on every
//!   `STABILITY_STRIDE`-th line as a backstop against period doubling or a
//!   Neimark–Sacker bifurcation, which a sweep does not see. Other lines report no
//!   multiplier ("–"), not "stable".
//! * **H convergence** is measured by the re-solve at 2H on the largest-response line and
//!   on the `TAIL_LINES` lines whose coefficients carry the largest share in their upper
//!   third of harmonics (the `harmonic_tail`, computed on every line for free): where the
//!   spectrum has not decayed, truncation errs most.
//!
//! `Checks::All` is the earlier behaviour (Floquet on every line, 2H on every 5th line and
//! the peak), kept to measure what `Local` misses (docs/harmonic-balance.md).

use crate::vehicle::{HbmOptions, Line, VehicleError, VehicleHbm};

/// How much of the sweep the stability and harmonics checks cover.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Checks {
    /// Only where the verdict can change (see the module text). The default.
    #[default]
    Local,
    /// Floquet on every line, 2H on every 5th line and the peak.
    All,
    /// Neither: the report says stability and H convergence were not checked.
    Off,
}

impl std::str::FromStr for Checks {
    type Err = String;
    fn from_str(s: &str) -> Result<Checks, String> {
        match s {
            "local" => Ok(Checks::Local),
            "all" => Ok(Checks::All),
            "off" => Ok(Checks::Off),
            _ => Err(format!("expected local, all or off, found `{s}`")),
        }
    }
}

/// Backstop spacing of the local stability check.
pub const STABILITY_STRIDE: usize = 25;
/// Lines with the largest harmonic tail re-solved at 2H by the local check.
pub const TAIL_LINES: usize = 2;

/// Element regime over a whole period: 0 never stuck / in contact, 2 always, 1 mixed.
fn regime(share: f64) -> u8 {
    if share >= 1.0 - 1e-12 {
        2
    } else if share <= 1e-12 {
        0
    } else {
        1
    }
}

/// Index of the line with the largest |H1| over all outputs.
pub fn peak_line(v: &VehicleHbm, lines: &[Line]) -> usize {
    let m = |i: usize| {
        (0..v.output_names.len())
            .map(|o| v.h1(&lines[i], o).norm())
            .fold(0.0, f64::max)
    };
    (0..lines.len())
        .max_by(|&a, &b| m(a).total_cmp(&m(b)))
        .unwrap_or(0)
}

/// Lines (sorted, unique) whose Floquet multipliers `checks` asks for.
pub fn stability_lines(v: &VehicleHbm, lines: &[Line], checks: Checks) -> Vec<usize> {
    let n = lines.len();
    let mut pick = vec![false; n];
    match checks {
        Checks::Off => {}
        Checks::All => pick.iter_mut().for_each(|p| *p = true),
        Checks::Local => {
            let mut mark = |i: usize| {
                let (lo, hi) = (i.saturating_sub(1), (i + 1).min(n.saturating_sub(1)));
                pick[lo..=hi].iter_mut().for_each(|p| *p = true);
            };
            for i in 0..n {
                if lines[i].method != "newton" && lines[i].method != crate::vehicle::REFINED {
                    mark(i);
                }
                if i > 0 {
                    let (a, b) = (&lines[i - 1].solution, &lines[i].solution);
                    let switched = a
                        .stuck_fraction
                        .iter()
                        .zip(&b.stuck_fraction)
                        .any(|(x, y)| regime(*x) != regime(*y));
                    if switched {
                        mark(i - 1);
                        mark(i);
                    }
                }
            }
            if n > 0 {
                pick[peak_line(v, lines)] = true;
                pick[n - 1] = true;
            }
            for i in (0..n).step_by(STABILITY_STRIDE) {
                pick[i] = true;
            }
        }
    }
    (0..n).filter(|&i| pick[i]).collect()
}

/// Share of a solution's coefficient energy (over the nonlinear coordinates, harmonics
/// 1..H) in the upper third of the harmonics: a free indicator of truncation.
pub fn harmonic_tail(v: &VehicleHbm, s: &crate::Solution) -> f64 {
    let h = v.hbm.fourier.harmonics;
    let m = v.hbm.fourier.width();
    let top = h - h / 3;
    let (mut all, mut tail) = (0.0, 0.0);
    for c in 0..v.hbm.elements.len() {
        for k in 1..=h {
            let e = s.coef[c * m + 2 * k - 1].powi(2) + s.coef[c * m + 2 * k].powi(2);
            all += e;
            if k > top {
                tail += e;
            }
        }
    }
    (tail / all.max(1e-300)).sqrt()
}

/// Lines re-solved at 2H under `checks`.
pub fn harmonics_lines(v: &VehicleHbm, lines: &[Line], checks: Checks) -> Vec<usize> {
    let n = lines.len();
    let mut idx: Vec<usize> = match checks {
        Checks::Off => return Vec::new(),
        Checks::All => (0..n).step_by(5).collect(),
        Checks::Local => {
            let mut by_tail: Vec<(f64, usize)> = (0..n)
                .map(|i| (harmonic_tail(v, &lines[i].solution), i))
                .collect();
            by_tail.sort_by(|a, b| b.0.total_cmp(&a.0));
            by_tail.iter().take(TAIL_LINES).map(|x| x.1).collect()
        }
    };
    if n > 0 {
        idx.push(peak_line(v, lines));
    }
    idx.sort_unstable();
    idx.dedup();
    idx
}

/// Channels below this share of a line's largest |H1| are compared with the H-doubling
/// check against that share (nodes of the forced shape; [`Doubled::change`]).
pub const NODE_FLOOR: f64 = 1e-2;

/// The problem re-solved with 2H harmonics and 2N samples (built once, shared by every
/// checked line and level).
pub struct Doubled {
    v2: VehicleHbm,
    /// Coefficients per coordinate at H.
    m1: usize,
}

impl Doubled {
    pub fn new(v: &VehicleHbm, opts: &HbmOptions) -> Result<Doubled, VehicleError> {
        let h2 = 2 * opts.harmonics;
        let n2 = (2 * opts.samples).max(4 * h2 + 2);
        let mut v2 = v.clone();
        // Each line is re-solved with the law it was solved with.
        // So are exact friction's smooth fall-back and hybrid friction's exact refinement.
        // The tolerance and the exact law's iteration bound kept (its 2H re-solve stalls at a relative
        // residual ~1e-4 on the stick–slip lines: 40 iterations cost 0.7 s a line for the
        // same change to 1e-3).
        let doubled = |p: &crate::Hbm| -> Result<crate::Hbm, VehicleError> {
            let mut d = crate::Hbm::new(p.model.clone(), p.elements.clone(), h2, n2)?;
            d.max_iterations = p.max_iterations;
            d.tolerance = p.tolerance;
            Ok(d)
        };
        v2.hbm = doubled(&v.hbm)?;
        v2.fallback = v.fallback.as_ref().map(doubled).transpose()?;
        v2.refinement = v.refinement.as_ref().map(doubled).transpose()?;
        Ok(Doubled {
            v2,
            m1: v.hbm.fourier.width(),
        })
    }

    /// Largest relative |H1| change over outputs (a node's against [`NODE_FLOOR`] of the
    /// largest) between `line` (solved by `v` at H) and its re-solve at 2H, started from `line`'s coefficients (the added harmonics zero).
    pub fn change(&self, v: &VehicleHbm, line: &Line) -> Result<f64, VehicleError> {
        Ok(self.resolve(v, line)?.0)
    }

    /// [`Doubled::change`] and the 2H re-solve's relative residual (above
    /// [`crate::vehicle::CONVERGED`]: it stalled, and the change is measured against an
    /// unconverged solution — the report says so).
    pub fn resolve(&self, v: &VehicleHbm, line: &Line) -> Result<(f64, f64), VehicleError> {
        let s = &line.solution;
        let (m1, m2) = (self.m1, self.v2.hbm.fourier.width());
        let nl = v.hbm.elements.len();
        let mut guess = nalgebra::DVector::zeros(nl * m2);
        for c in 0..nl {
            for j in 0..m1 {
                guess[c * m2 + j] = s.coef[c * m1 + j];
            }
        }
        let hbm = self.v2.hbm_for(line);
        let b = hbm.blocks(s.omega);
        let s2 = hbm.solve(&b, s.level, &guess)?;
        let l2 = Line {
            frequency_hz: line.frequency_hz,
            solution: s2,
            method: "check",
            friction: line.friction,
            near_stick_onset: line.near_stick_onset,
        };
        // Relative to the channel's own |H1|, but not below NODE_FLOOR × the line's
        // largest: a channel at a node of the forced shape (the windscreen on the
        // out-of-phase hydropuls, |H1| ~1e-10 of the body's) moves by ~1e-4 of the
        // body's at 2H where the exact law's re-solve stalls a little asymmetrically
        // (measured: front ×0.5, 6.0 Hz), which says nothing about H.
        let n = v.output_names.len();
        let b: Vec<f64> = (0..n).map(|o| self.v2.h1(&l2, o).norm()).collect();
        let floor = NODE_FLOOR * b.iter().fold(0.0f64, |x, y| x.max(*y));
        let mut worst: f64 = 0.0;
        for (o, bo) in b.iter().enumerate() {
            let a = v.h1(line, o).norm();
            worst = worst.max((a - bo).abs() / bo.max(floor).max(1e-300));
        }
        Ok((worst, l2.solution.residual))
    }
}

/// The largest of per-line changes ([`Doubled::change`]) and the line where it is
/// largest (the first such line; None: no line).
pub fn largest_change(changes: impl IntoIterator<Item = (f64, f64)>) -> (f64, Option<f64>) {
    let mut worst: (f64, Option<f64>) = (0.0, None);
    for (d, hz) in changes {
        if d > worst.0 || worst.1.is_none() {
            worst = (worst.0.max(d), Some(hz));
        }
    }
    worst
}

/// Largest relative |H1| change over outputs between `lines[idx]` (H) and a re-solve at
/// 2H harmonics and 2N samples, and the line where it is largest.
pub fn harmonics_check(
    v: &VehicleHbm,
    opts: &HbmOptions,
    lines: &[Line],
    idx: &[usize],
) -> Result<(f64, Option<f64>), VehicleError> {
    if idx.is_empty() {
        return Ok((0.0, None));
    }
    let d = Doubled::new(v, opts)?;
    let changes = idx
        .iter()
        .map(|&i| Ok((d.change(v, &lines[i])?, lines[i].frequency_hz)))
        .collect::<Result<Vec<_>, VehicleError>>()?;
    Ok(largest_change(changes))
}
