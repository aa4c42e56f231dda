//! Nonlinear force elements evaluated in the time domain over one period (the "T" of AFT).
//!
//! Each element acts on one scalar coordinate `x` (a relative displacement) and returns
//! its force `f(t_n)` (acting against `x`: the equation is `… + Gᵀ f = b u`) together with
//! the exact derivatives of `f(t_n)` with respect to the samples of `x`, which the Newton
//! Jacobian of the harmonic residual is built from.

/// One nonlinear element.
#[derive(Debug, Clone, PartialEq)]
pub enum Element {
    /// No force (a coordinate kept for output only, or a friction element "removed").
    Zero,
    /// Cubic (Duffing) spring `f = k3·x³`.
    Cubic { k3: f64 },
    /// Elastic dry-friction slider (Jenkins element): a spring `stiffness` in series with
    /// a Coulomb slider that breaks away at `static_level` and slides at `kinetic_level`.
    /// With `stiffness` far above the neighbouring stiffnesses this is the rigid
    /// stick–slip law of the time domain (stuck below the breakaway force, sliding at the
    /// kinetic level until the relative velocity reverses); the spring is the only
    /// regularisation and it keeps the residual piecewise linear, so Newton converges.
    Jenkins {
        stiffness: f64,
        static_level: f64,
        kinetic_level: f64,
    },
    /// Velocity-regularised dry friction on the relative velocity v = ẋ:
    /// `f = (fk + b·exp(−(v/v_s)²))·tanh(v/ε)` — a steep viscous "stick" (|v| < ε), a
    /// peak of exactly the breakaway level fs (the Stribeck bump `b` is sized for it by
    /// [`Element::smooth_coulomb`]; with v_s = ε the tanh would mask the bump and the law
    /// would never exceed fk), then sliding at fk once |v| ≫ v_s. Smooth, so Newton
    /// converges quadratically; its stick is a creep at |v| < ε.
    SmoothCoulomb {
        kinetic_level: f64,
        /// Stribeck bump b [N] (≥ fs − fk).
        bump: f64,
        /// Regularisation velocity ε [m/s].
        epsilon: f64,
        /// Stribeck velocity v_s [m/s].
        stribeck: f64,
    },
    /// Exact (unregularised) Coulomb friction with stick memory, by the dynamic
    /// Lagrangian frequency–time method (DLFT; Nacivet et al., J. Sound Vib. 265, 2003):
    /// stuck while the force the linear part demands stays within `static_level`
    /// (breakaway), sliding at `kinetic_level` until the slip velocity reverses. Evaluated
    /// by [`crate::Hbm`] (the force needs the linear part's demand, see [`dlft`]), not by
    /// [`Element::evaluate`]. `penalty` ε_p [N/m] only conditions the marching: the root
    /// is the exact law for any ε_p. `stiffness` is the stuck tangent Floquet uses (as the
    /// Jenkins spring: a rigid stick is a constraint the variational equation approximates
    /// by a stiff spring).
    Exact {
        static_level: f64,
        kinetic_level: f64,
        penalty: f64,
        stiffness: f64,
    },
    /// A tyre's vertical force beyond its linearisation: the Magic-Formula vertical force
    /// is the quadratic `F = P + k x + q x² + c ẋ` in the deflection change `x` about the
    /// static one (exact for the polynomial law at standstill, rim bottoming aside), and
    /// zero where that would pull (lift-off). The linear model carries `P + k x + c ẋ`;
    /// this element adds the rest: `q x²` in contact, `−(P + k x + c ẋ)` off the road.
    TyreVertical {
        preload: f64,
        stiffness: f64,
        quadratic: f64,
        damping: f64,
    },
}

/// The element's time-domain response over one period.
#[derive(Debug, Clone, Default)]
pub struct Evaluation {
    /// Force samples.
    pub force: Vec<f64>,
    /// ∂f_n/∂x_n.
    pub dfdx: Vec<f64>,
    /// ∂f_n/∂ẋ_n.
    pub dfdxd: Vec<f64>,
    /// ∂f_n/∂x_m for earlier samples m (the sample that fixed a Jenkins slider's
    /// position, the previous sample at a breakaway): (m, value).
    pub anchor: Vec<Vec<(usize, f64)>>,
    /// Sample is in a "stuck" (elastic, not sliding / in contact) state.
    pub stuck: Vec<bool>,
}

impl Evaluation {
    fn reset(&mut self, n: usize) {
        self.force.clear();
        self.force.resize(n, 0.0);
        self.dfdx.clear();
        self.dfdx.resize(n, 0.0);
        self.dfdxd.clear();
        self.dfdxd.resize(n, 0.0);
        self.anchor.clear();
        self.anchor.resize(n, Vec::new());
        self.stuck.clear();
        self.stuck.resize(n, true);
    }
    /// Share of the period stuck.
    pub fn stuck_fraction(&self) -> f64 {
        self.stuck.iter().filter(|s| **s).count() as f64 / self.stuck.len().max(1) as f64
    }
}

impl Element {
    /// The velocity-regularised friction law with a peak of exactly `static_level`
    /// (breakaway) and sliding at `kinetic_level`: the Stribeck bump is found by bisection
    /// on the peak of `tanh(s)·(fk + b·exp(−(s/κ)²))`, κ = `stribeck`/`epsilon`.
    pub fn smooth_coulomb(
        static_level: f64,
        kinetic_level: f64,
        epsilon: f64,
        stribeck: f64,
    ) -> Element {
        let kappa = stribeck / epsilon;
        let peak = |b: f64| smooth_coulomb_peak(kinetic_level, b, kappa).1;
        let bump = if static_level <= kinetic_level {
            0.0
        } else {
            // peak(b) rises with b from below fk + b·… ; bracket, then bisect.
            let (mut lo, mut hi) = (static_level - kinetic_level, static_level - kinetic_level);
            while peak(hi) < static_level {
                hi *= 2.0;
            }
            for _ in 0..200 {
                let mid = 0.5 * (lo + hi);
                if peak(mid) < static_level {
                    lo = mid;
                } else {
                    hi = mid;
                }
                if hi - lo <= 1e-12 * hi {
                    break;
                }
            }
            0.5 * (lo + hi)
        };
        Element::SmoothCoulomb {
            kinetic_level,
            bump,
            epsilon,
            stribeck,
        }
    }

    /// False where the Jacobian is taken by differences of the coefficients (the
    /// slip-weakening slider, whose force depends on the whole slip history).
    pub fn analytic_jacobian(&self) -> bool {
        !matches!(self, Element::Jenkins { static_level, kinetic_level, .. } if static_level > kinetic_level)
    }

    /// Whether Newton may leave this element's derivatives out of its Jacobian
    /// ([`crate::Hbm::reduced_jacobian`]) after `ev`: a tyre in contact over the whole
    /// period, whose only nonlinearity is its small quadratic stiffness `2q·x` (on the
    /// vehicle ~1 % of the tyre's linear stiffness, so the Newton steps still contract by
    /// about that). A tyre that lifts off, and every friction element, stays in.
    pub fn weakly_nonlinear(&self, ev: &Evaluation) -> bool {
        matches!(self, Element::TyreVertical { .. }) && ev.stuck.iter().all(|s| *s)
    }

    /// The DLFT slider ([`Element::Exact`]), whose force is not a function of its own
    /// coordinate alone.
    pub fn is_exact_friction(&self) -> bool {
        matches!(self, Element::Exact { .. })
    }

    /// Evaluates the element over one period of samples `x`, `xd`.
    ///
    /// Panics for [`Element::Exact`]: its force depends on the linear part too
    /// ([`dlft`], called by [`crate::Hbm`]).
    pub fn evaluate(&self, x: &[f64], xd: &[f64], out: &mut Evaluation) {
        let n = x.len();
        out.reset(n);
        match *self {
            Element::Zero => out.stuck.iter_mut().for_each(|s| *s = false),
            Element::Exact { .. } => {
                panic!("Element::Exact is evaluated by Hbm (DLFT needs the linear part)")
            }
            Element::Cubic { k3 } => {
                for i in 0..n {
                    out.force[i] = k3 * x[i] * x[i] * x[i];
                    out.dfdx[i] = 3.0 * k3 * x[i] * x[i];
                }
            }
            Element::SmoothCoulomb {
                kinetic_level,
                bump,
                epsilon,
                stribeck,
            } => {
                for i in 0..n {
                    let v = xd[i];
                    let g = (-(v / stribeck).powi(2)).exp();
                    let level = kinetic_level + bump * g;
                    let dlevel = bump * g * (-2.0 * v / (stribeck * stribeck));
                    let th = (v / epsilon).tanh();
                    out.force[i] = level * th;
                    out.dfdxd[i] = dlevel * th + level * (1.0 - th * th) / epsilon;
                    out.stuck[i] = v.abs() < epsilon;
                }
            }
            Element::TyreVertical {
                preload,
                stiffness,
                quadratic,
                damping,
            } => {
                for i in 0..n {
                    let lin = preload + stiffness * x[i] + damping * xd[i];
                    if lin + quadratic * x[i] * x[i] > 0.0 {
                        out.force[i] = quadratic * x[i] * x[i];
                        out.dfdx[i] = 2.0 * quadratic * x[i];
                    } else {
                        out.force[i] = -lin;
                        out.dfdx[i] = -stiffness;
                        out.dfdxd[i] = -damping;
                        out.stuck[i] = false;
                    }
                }
            }
            Element::Jenkins {
                stiffness,
                static_level,
                kinetic_level,
            } => {
                if static_level > kinetic_level {
                    jenkins_weakening(x, stiffness, static_level, kinetic_level, out)
                } else {
                    jenkins(x, stiffness, static_level, kinetic_level, out)
                }
            }
        }
    }
}

/// Return mapping of the Jenkins element over two periods (the first settles the slider
/// position; the second is periodic whenever the slider slips in it, and when it never
/// slips the slider stays where it started: at the design position, zero force there).
///
/// The drop from the breakaway to the sliding level happens within a sample interval; at
/// the sample after the breakaway the force is `fk + (fs − fk)·τ`, τ the share of the
/// interval before the elastic force reached `fs` (x linear in between). This keeps the
/// force samples — and the harmonic residual — continuous in the coefficients where the
/// breakaway moves from one sample to the next (with a plain drop, Newton cycles between
/// the two samples and never converges). It smears the drop over one sample, T/N.
fn jenkins(x: &[f64], kt: f64, fs: f64, fk: f64, out: &mut Evaluation) {
    let n = x.len();
    // Slider position w and how it depends on x: w = x_m − s·fk/kt (anchor m) or fixed.
    let mut w = 0.0;
    let mut anchor: Option<usize> = None;
    let mut slipping: Option<f64> = None; // sign of the sliding force
    for pass in 0..2 {
        for i in 0..n {
            let trial = kt * (x[i] - w);
            let prev = if i == 0 { n - 1 } else { i - 1 };
            let mut deriv: Vec<(usize, f64)> = Vec::new();
            let (f, dfdx, slip) = match slipping {
                Some(s) if s * trial > fk => {
                    w = x[i] - s * fk / kt;
                    anchor = Some(i);
                    (s * fk, 0.0, Some(s))
                }
                _ if trial.abs() > fs => {
                    // Breakaway within (prev, i]: the elastic force kt(x − w) reached s·fs
                    // at the share τ of the interval.
                    let s = trial.signum();
                    let dx = x[i] - x[prev];
                    let target = w + s * fs / kt; // x at the crossing
                    let (tau, dtau_i, dtau_p, dtau_w) = if dx.abs() > 0.0 && slipping.is_none() {
                        let t = (target - x[prev]) / dx;
                        if (0.0..=1.0).contains(&t) {
                            // ∂τ/∂x_i, ∂τ/∂x_prev, ∂τ/∂w.
                            (t, -t / dx, (t - 1.0) / dx, 1.0 / dx)
                        } else {
                            (0.0, 0.0, 0.0, 0.0)
                        }
                    } else {
                        (0.0, 0.0, 0.0, 0.0)
                    };
                    let df = s * (fs - fk);
                    if dtau_p != 0.0 {
                        deriv.push((prev, df * dtau_p));
                    }
                    if let (Some(m), true) = (anchor, dtau_w != 0.0) {
                        // w = x_m − s'·fk/kt: ∂w/∂x_m = 1.
                        deriv.push((m, df * dtau_w));
                    }
                    w = x[i] - s * fk / kt;
                    anchor = Some(i);
                    (s * fk + df * tau, df * dtau_i, Some(s))
                }
                _ => {
                    if let Some(m) = anchor {
                        deriv.push((m, -kt));
                    }
                    (trial, kt, None)
                }
            };
            slipping = slip;
            if pass == 1 {
                out.force[i] = f;
                out.dfdx[i] = dfdx;
                out.anchor[i] = deriv;
                out.stuck[i] = slip.is_none();
            }
        }
    }
}

/// DLFT marching of one exact Coulomb slider over two periods (the first settles the
/// slider's stick position y; the second is periodic whenever it slips, and a slider that
/// never slips stays at y = 0, the design position, as [`jenkins`] does).
///
/// `x`: the slider's displacement samples; `lamu`: the force the linear part demands of it
/// (`λu = R_ss⁻¹(x_lin − X − R_st F_t)` per harmonic). Per sample the stick predictor is
/// `λ* = λu + ε_p (x − y)`:
/// * stuck before and |λ*| ≤ fs, or slipping in direction s before and s·λ* ≤ fk with
///   |λ*| ≤ fs (the slip velocity reversed: re-stick): stuck, λ = λ*, y kept;
/// * slipping in s and s·λ* > fk: slipping on, λ = s·fk;
/// * otherwise (|λ*| > fs) breakaway in s = sign λ*.
///
/// While slipping `y = x + (λu − λ)/ε_p`. At a root λ = λu, so a stuck slider has x = y
/// (no creep) and the law is exact for any ε_p. As in [`jenkins`] the fs → fk drop is
/// interpolated within the breakaway's sample interval: λ = s·(fk + (fs − fk)·τ), τ the
/// share of the interval before λ* reached s·fs (λ* linear in between), so the force
/// samples stay continuous in the coefficients where the breakaway moves between samples.
///
/// With `rows` (the synthesis rows T_n one after the other, N × (2H+1) row-major) it
/// returns the exact derivatives `dλ_n` as the columns of a 2(2H+1) × N matrix: first
/// with respect to the coefficients of x, then of λu (the recurrence of the marching
/// carried through both periods).
pub fn dlft(
    x: &[f64],
    lamu: &[f64],
    (fs, fk, eps): (f64, f64, f64),
    rows: Option<&[f64]>,
    out: &mut Evaluation,
) -> Option<nalgebra::DMatrix<f64>> {
    let n = x.len();
    out.reset(n);
    let width = rows.map(|r| r.len() / n).unwrap_or(0);
    let row = |i: usize| rows.map(|r| &r[i * width..(i + 1) * width]).unwrap_or(&[]);
    let w2 = 2 * width;
    let mut d = rows.map(|_| nalgebra::DMatrix::<f64>::zeros(w2, n));
    // Slider position and its derivative; the last force and its derivative.
    let (mut y, mut dy) = (0.0, vec![0.0; w2]);
    let mut lam_prev = lamu[n - 1] + eps * x[n - 1];
    let mut dprev = vec![0.0; w2];
    let t = row(n - 1);
    for l in 0..width {
        dprev[l] = eps * t[l];
        dprev[width + l] = t[l];
    }
    let mut slipping: Option<f64> = None;
    let mut dstar = vec![0.0; w2];
    let mut dlam = vec![0.0; w2];
    for pass in 0..2 {
        for i in 0..n {
            let t = row(i);
            let star = lamu[i] + eps * (x[i] - y);
            for l in 0..width {
                dstar[l] = eps * (t[l] - dy[l]);
                dstar[width + l] = t[l] - eps * dy[width + l];
            }
            // (force, slip direction or None: stuck).
            let (lam, slip) = match slipping {
                Some(s) if s * star > fk => {
                    dlam.iter_mut().for_each(|v| *v = 0.0);
                    (s * fk, Some(s))
                }
                _ if star.abs() > fs => {
                    let s = star.signum();
                    let delta = star - lam_prev;
                    let tau = (s * fs - lam_prev) / delta;
                    if slipping.is_none() && delta != 0.0 && (0.0..=1.0).contains(&tau) {
                        // dτ = −((1 − τ) dλ_prev + τ dλ*)/Δ.
                        let c = s * (fs - fk) / delta;
                        for l in 0..w2 {
                            dlam[l] = -c * ((1.0 - tau) * dprev[l] + tau * dstar[l]);
                        }
                        (s * (fk + (fs - fk) * tau), Some(s))
                    } else {
                        dlam.iter_mut().for_each(|v| *v = 0.0);
                        (s * fk, Some(s))
                    }
                }
                _ => {
                    dlam.copy_from_slice(&dstar);
                    (star, None)
                }
            };
            slipping = slip;
            if slip.is_some() {
                y = x[i] + (lamu[i] - lam) / eps;
                for l in 0..width {
                    dy[l] = t[l] - dlam[l] / eps;
                    dy[width + l] = (t[l] - dlam[width + l]) / eps;
                }
            }
            lam_prev = lam;
            dprev.copy_from_slice(&dlam);
            if pass == 1 {
                out.force[i] = lam;
                out.stuck[i] = slipping.is_none();
                if let Some(d) = d.as_mut() {
                    d.column_mut(i).copy_from_slice(&dlam);
                }
            }
        }
    }
    d
}

/// Slip distance over which a slider's level falls from breakaway to sliding, in units
/// of the spring's stretch (fs − fk)/k_t. Above 1 the slide after a breakaway stays stable
/// (the friction unloads more slowly than the spring).
pub const WEAKENING_STRETCHES: f64 = 4.0;

/// The Jenkins element with breakaway above the sliding level (fs > fk). The plain
/// element drops the force from fs to fk at the breakaway instant and moves the slider by
/// (fs − fk)/k_t in no time: the periodic solution then jumps with the coefficients and
/// Newton cycles without converging (measured on the vehicle at 5.8–6.6 Hz). Here the
/// level falls linearly with the slip distance σ since the breakaway, from fs to fk over
/// d = 4 (fs − fk)/k_t (0.2 µm on the vehicle's struts): continuous, and otherwise the
/// time domain's law (breakaway at fs, sliding at fk, re-stick at reversal).
fn jenkins_weakening(x: &[f64], kt: f64, fs: f64, fk: f64, out: &mut Evaluation) {
    let n = x.len();
    let d = WEAKENING_STRETCHES * (fs - fk) / kt;
    let kappa = (fs - fk) / d;
    let level = |sigma: f64| fk + (fs - fk) * (1.0 - sigma / d).max(0.0);
    let mut w = 0.0;
    let mut slipping: Option<(f64, f64)> = None; // (sign, slip distance)
    for pass in 0..2 {
        for i in 0..n {
            let trial = kt * (x[i] - w);
            let start = match slipping {
                Some((s, sigma)) if s * trial > level(sigma) => Some((s, sigma)),
                _ if trial.abs() > fs => Some((trial.signum(), 0.0)),
                _ => None,
            };
            let (f, dfdx) = match start {
                Some((s, sigma)) => {
                    // Slide Δ ≥ 0 so that s·k_t(x − w − sΔ) = L(σ + Δ).
                    let plateau = (s * trial - fk) / kt;
                    let (delta, k) = if sigma + plateau >= d {
                        (plateau, 0.0)
                    } else {
                        (
                            (s * trial - level(sigma)) / (kt - kappa),
                            -kt * kappa / (kt - kappa),
                        )
                    };
                    w += s * delta;
                    slipping = Some((s, sigma + delta));
                    (trial - s * kt * delta, k)
                }
                None => {
                    slipping = None;
                    (trial, kt)
                }
            };
            if pass == 1 {
                out.force[i] = f;
                out.dfdx[i] = dfdx;
                out.stuck[i] = start.is_none();
            }
        }
    }
}

/// (s, f) at the peak over s = v/ε > 0 of `tanh(s)·(fk + b·exp(−(s/κ)²))`: a scan, then
/// golden-section refinement (the peak is single for b ≥ 0).
pub fn smooth_coulomb_peak(fk: f64, b: f64, kappa: f64) -> (f64, f64) {
    let f = |s: f64| s.tanh() * (fk + b * (-(s / kappa).powi(2)).exp());
    let top = 10.0 * (1.0 + kappa);
    let m = 2000;
    let (mut best, mut fbest) = (0.0, 0.0);
    for i in 1..=m {
        let s = top * i as f64 / m as f64;
        if f(s) > fbest {
            (best, fbest) = (s, f(s));
        }
    }
    let h = top / m as f64;
    let (mut a, mut c) = ((best - h).max(0.0), best + h);
    let r = 0.5 * (5f64.sqrt() - 1.0);
    for _ in 0..100 {
        let (x1, x2) = (c - r * (c - a), a + r * (c - a));
        if f(x1) > f(x2) {
            c = x2;
        } else {
            a = x1;
        }
    }
    let s = 0.5 * (a + c);
    (s, f(s).max(fbest))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn jenkins_loop_is_the_elastic_perfectly_plastic_loop() {
        // x = A cos θ with kt·A far beyond the slip level: the force is ±fk while sliding
        // and kt·(x − x_turn) ± fk after each reversal.
        let n = 400;
        let (kt, fs, fk, a) = (1000.0, 1.0, 1.0, 0.01);
        let x: Vec<f64> = (0..n)
            .map(|i| a * (2.0 * std::f64::consts::PI * i as f64 / n as f64).cos())
            .collect();
        let mut e = Evaluation::default();
        Element::Jenkins {
            stiffness: kt,
            static_level: fs,
            kinetic_level: fk,
        }
        .evaluate(&x, &vec![0.0; n], &mut e);
        // At θ = 0 (x max, just reversed) the force is +fk; at θ = π it is −fk.
        assert!((e.force[0] - fk).abs() < 1e-9, "{}", e.force[0]);
        assert!((e.force[n / 2] + fk).abs() < 1e-9);
        // Stick after the reversal lasts until kt·(A − x) = 2 fk: x = A − 2fk/kt.
        let stuck_theta = ((a - 2.0 * fk / kt) / a).acos();
        let want = 2.0 * stuck_theta / (2.0 * std::f64::consts::PI);
        assert!(
            (e.stuck_fraction() - want).abs() < 2.0 / n as f64,
            "{} {want}",
            e.stuck_fraction()
        );
    }

    #[test]
    fn jenkins_below_breakaway_stays_elastic_about_the_design_position() {
        let n = 64;
        let x: Vec<f64> = (0..n).map(|i| 1e-4 * (i as f64).sin()).collect();
        let mut e = Evaluation::default();
        Element::Jenkins {
            stiffness: 1000.0,
            static_level: 1.0,
            kinetic_level: 0.5,
        }
        .evaluate(&x, &vec![0.0; n], &mut e);
        for i in 0..n {
            assert_eq!(e.force[i], 1000.0 * x[i]);
        }
        assert_eq!(e.stuck_fraction(), 1.0);
    }

    #[test]
    fn smooth_coulomb_peaks_at_the_breakaway_level_and_slides_at_the_kinetic_one() {
        // Dense sampling of the evaluated law (not the peak search): its largest force is
        // the breakaway level, and far beyond the Stribeck velocity it is the sliding one.
        let (fs, fk, eps) = (120.0, 90.0, 1e-3);
        for kappa in [2.0, 4.0, 10.0] {
            let el = Element::smooth_coulomb(fs, fk, eps, kappa * eps);
            let v: Vec<f64> = (0..200_000).map(|i| i as f64 * 1e-7).collect();
            let mut e = Evaluation::default();
            el.evaluate(&vec![0.0; v.len()], &v, &mut e);
            let top = e.force.iter().cloned().fold(0.0, f64::max);
            assert!((top / fs - 1.0).abs() < 1e-6, "κ {kappa}: peak {top}");
            el.evaluate(&[0.0, 0.0], &[1.0, -1.0], &mut e);
            assert!((e.force[0] - fk).abs() < 1e-9 && (e.force[1] + fk).abs() < 1e-9);
        }
        // The earlier law (bump fs − fk, Stribeck width = ε) never exceeded fk: the tanh
        // masks the bump, so the struts broke away at 90 N instead of 120 N.
        let old = Element::SmoothCoulomb {
            kinetic_level: fk,
            bump: fs - fk,
            epsilon: eps,
            stribeck: eps,
        };
        let v: Vec<f64> = (0..200_000).map(|i| i as f64 * 1e-7).collect();
        let mut e = Evaluation::default();
        old.evaluate(&vec![0.0; v.len()], &v, &mut e);
        assert!(e.force.iter().cloned().fold(0.0, f64::max) <= fk + 1e-9);
    }
}
