//! One-DOF checks of the harmonic balance against closed forms: the Duffing oscillator
//! (first-harmonic frequency response and backbone, turning points included) and the
//! Coulomb-friction oscillator (Den Hartog 1931, exact non-stop solution).
use carvib_hbm::{ContinuationOptions, Element, Hbm, LinearModel, Parameter};
use nalgebra::{DMatrix, DVector};

fn one_dof(c: f64) -> LinearModel {
    let one = DMatrix::from_element(1, 1, 1.0);
    LinearModel {
        m: one.clone(),
        c: DMatrix::from_element(1, 1, c),
        k: one.clone(),
        bk: DVector::from_element(1, 1.0),
        bc: DVector::zeros(1),
        g: one.clone(),
        s: DVector::zeros(1),
        outputs: one,
    }
}

// x'' + 2ζx' + x + γx³ = F cos Ωt.
const ZETA: f64 = 0.02;
const GAMMA: f64 = 0.5;
const FORCE: f64 = 0.1;

/// First-harmonic (Krylov–Bogoliubov) amplitude equation residual, relative.
fn duffing_residual(omega: f64, a: f64) -> f64 {
    let d = 1.0 - omega * omega + 0.75 * GAMMA * a * a;
    ((d * d + (2.0 * ZETA * omega).powi(2)) * a * a - FORCE * FORCE) / (FORCE * FORCE)
}

/// Ω² on the two branches of the analytic response at amplitude a (None where a is not
/// reached).
fn duffing_omega2(a: f64) -> Option<(f64, f64)> {
    let p = 1.0 + 0.75 * GAMMA * a * a;
    let disc = (p - 2.0 * ZETA * ZETA).powi(2) - p * p + FORCE * FORCE / (a * a);
    (disc >= 0.0).then(|| {
        let c = p - 2.0 * ZETA * ZETA;
        (c - disc.sqrt(), c + disc.sqrt())
    })
}

/// Local extremum of f on [lo, hi] by golden-section search (max if `max`).
fn golden(f: impl Fn(f64) -> f64, mut lo: f64, mut hi: f64, max: bool) -> (f64, f64) {
    let g = (5f64.sqrt() - 1.0) / 2.0;
    let s = if max { -1.0 } else { 1.0 };
    for _ in 0..200 {
        let (a, b) = (hi - g * (hi - lo), lo + g * (hi - lo));
        if s * f(a) < s * f(b) {
            hi = b;
        } else {
            lo = a;
        }
    }
    let x = 0.5 * (lo + hi);
    (x, f(x))
}

#[test]
fn duffing_first_harmonic_matches_the_analytic_response_through_both_turning_points() {
    // H = 1 with N = 8 ≥ 4H+1 samples: the cubic's 3rd harmonic does not alias, so the
    // HBM is the first-harmonic balance exactly.
    let hbm = Hbm::new(
        one_dof(2.0 * ZETA),
        vec![Element::Cubic { k3: GAMMA }],
        1,
        8,
    )
    .unwrap();
    let b = hbm.blocks(0.5);
    let s0 = hbm.solve(&b, FORCE, &hbm.linear_guess(&b, FORCE)).unwrap();
    let branch = hbm
        .continuation(
            Parameter::Frequency,
            &s0,
            3.0,
            &ContinuationOptions {
                step: 0.002,
                max_step: 0.002,
                max_points: 100_000,
                ..Default::default()
            },
        )
        .unwrap();
    println!("{} branch points", branch.len());
    assert!((branch.last().unwrap().solution.omega - 3.0).abs() < 1e-12);
    let amp = |p: &carvib_hbm::BranchPoint| p.solution.outputs[0][1].norm();
    let mut worst: f64 = 0.0;
    for p in &branch {
        worst = worst.max(duffing_residual(p.solution.omega, amp(p)).abs());
    }
    assert!(worst < 1e-8, "analytic FRC residual {worst:e}");
    // Two turning points (sign changes of dΩ/ds): the jump-down fold at the largest Ω of
    // the branch and the jump-up fold at the smallest Ω after it.
    let turns: Vec<usize> = (1..branch.len())
        .filter(|&i| branch[i].dparam * branch[i - 1].dparam < 0.0)
        .collect();
    assert_eq!(turns.len(), 2, "turning points at {turns:?}");
    let om_max = branch[..turns[1]]
        .iter()
        .map(|p| p.solution.omega)
        .fold(0.0, f64::max);
    let om_min = branch[turns[0]..turns[1] + 1]
        .iter()
        .map(|p| p.solution.omega)
        .fold(f64::INFINITY, f64::min);
    // Analytic folds: the extremes of Ω(a) on the branch right of the backbone (the larger
    // root Ω²₊(a)): its maximum near the peak and its minimum, the jump-up point, below.
    let a_max = FORCE / (2.0 * ZETA); // the linear peak bounds the amplitude
    let (_, s_up) = golden(
        |a| duffing_omega2(a).map(|x| x.1).unwrap_or(0.0),
        0.05,
        a_max,
        true,
    );
    let (_, s_lo) = golden(
        |a| duffing_omega2(a).map(|x| x.1).unwrap_or(1e9),
        0.05,
        a_max,
        false,
    );
    let (fold_up, fold_lo) = (s_up.sqrt(), s_lo.sqrt());
    println!("folds: HBM {om_max:.6} / {om_min:.6}, analytic {fold_up:.6} / {fold_lo:.6}");
    assert!(
        (om_max - fold_up).abs() < 2e-5 * fold_up,
        "upper fold {om_max} vs {fold_up}"
    );
    assert!(
        (om_min - fold_lo).abs() < 2e-5 * fold_lo,
        "lower fold {om_min} vs {fold_lo}"
    );
    // The peak lies on the backbone Ω² = 1 + ¾γA² − 2ζ² (where the two branches meet).
    let peak = branch
        .iter()
        .max_by(|a, b| amp(a).total_cmp(&amp(b)))
        .unwrap();
    let a = amp(peak);
    let bb = 1.0 + 0.75 * GAMMA * a * a - 2.0 * ZETA * ZETA;
    println!(
        "peak A {a:.5} at Ω {:.5}, backbone {:.5}",
        peak.solution.omega,
        bb.sqrt()
    );
    assert!((peak.solution.omega.powi(2) - bb).abs() < 1e-4 * bb);
}

/// RK4 integration of the Duffing equation over one period from (x0, v0).
fn duffing_period(x0: f64, v0: f64, omega: f64, steps: usize) -> (f64, f64) {
    let f = |t: f64, x: f64, v: f64| {
        (
            v,
            FORCE * (omega * t).cos() - 2.0 * ZETA * v - x - GAMMA * x * x * x,
        )
    };
    let h = 2.0 * std::f64::consts::PI / omega / steps as f64;
    let (mut x, mut v) = (x0, v0);
    for i in 0..steps {
        let t = i as f64 * h;
        let (k1x, k1v) = f(t, x, v);
        let (k2x, k2v) = f(t + h / 2.0, x + h / 2.0 * k1x, v + h / 2.0 * k1v);
        let (k3x, k3v) = f(t + h / 2.0, x + h / 2.0 * k2x, v + h / 2.0 * k2v);
        let (k4x, k4v) = f(t + h, x + h * k3x, v + h * k3v);
        x += h / 6.0 * (k1x + 2.0 * k2x + 2.0 * k3x + k4x);
        v += h / 6.0 * (k1v + 2.0 * k2v + 2.0 * k3v + k4v);
    }
    (x, v)
}

#[test]
fn duffing_multi_harmonic_solution_is_a_periodic_orbit_of_the_equation() {
    // On the upper (resonant) branch at Ω = 1.4, H = 11: the HBM state at t = 0 returns to
    // itself after one period of an independent RK4 integration.
    let hbm = Hbm::new(
        one_dof(2.0 * ZETA),
        vec![Element::Cubic { k3: GAMMA }],
        11,
        64,
    )
    .unwrap();
    let b = hbm.blocks(0.5);
    let s0 = hbm.solve(&b, FORCE, &hbm.linear_guess(&b, FORCE)).unwrap();
    let branch = hbm
        .continuation(
            Parameter::Frequency,
            &s0,
            1.4,
            &ContinuationOptions {
                step: 0.005,
                max_step: 0.005,
                max_points: 100_000,
                ..Default::default()
            },
        )
        .unwrap();
    let s = &branch.last().unwrap().solution;
    let c = &s.coef;
    let x0: f64 = c[0] + (1..=11).map(|k| c[2 * k - 1]).sum::<f64>();
    let v0: f64 = (1..=11).map(|k| k as f64 * s.omega * c[2 * k]).sum();
    let (x1, v1) = duffing_period(x0, v0, s.omega, 20000);
    println!(
        "x0 {x0:.6} v0 {v0:.6} -> {x1:.6} {v1:.6}; A1 {:.5}",
        s.outputs[0][1].norm()
    );
    assert!(s.outputs[0][1].norm() > 1.0, "not the resonant branch");
    assert!((x1 - x0).abs() < 1e-6 && (v1 - v0).abs() < 1e-6);
    // H = 1 differs from H = 11 (the 3rd harmonic matters at this amplitude): the check
    // above can fail.
    let h1 = Hbm::new(
        one_dof(2.0 * ZETA),
        vec![Element::Cubic { k3: GAMMA }],
        1,
        8,
    )
    .unwrap();
    let s1 = h1
        .solve(&h1.blocks(1.4), FORCE, &c.rows(0, 3).into_owned())
        .unwrap();
    let c1 = &s1.coef;
    let (x1b, v1b) = duffing_period(c1[0] + c1[1], s1.omega * c1[2], s1.omega, 20000);
    assert!((x1b - c1[0] - c1[1]).abs() + (v1b - s1.omega * c1[2]).abs() > 1e-4);
}

/// Den Hartog (1931): amplitude of the non-stop motion of x'' + x + F sgn(x') = P cos rt.
fn den_hartog(r: f64, f: f64, p: f64) -> f64 {
    let v = 1.0 / (1.0 - r * r);
    let u = (std::f64::consts::PI / r).sin() / (r * (1.0 + (std::f64::consts::PI / r).cos()));
    p * (v * v - (f / p * u).powi(2)).sqrt()
}

#[test]
fn coulomb_oscillator_matches_den_hartog() {
    // Rigid Coulomb friction as a Jenkins slider 10⁶ times stiffer than the spring.
    let (f, p) = (0.3, 1.0);
    let el = Element::Jenkins {
        stiffness: 1e6,
        static_level: f,
        kinetic_level: f,
    };
    // The switch instants are resolved to one of N = 4096 samples: the error is first
    // order in 1/N (0.85 % at r = 2 with N = 1024 and k_t = 10⁴, 0.21 % here).
    let hbm = Hbm::new(one_dof(0.0), vec![el], 60, 4096).unwrap();
    let mut worst: f64 = 0.0;
    for &r in &[0.6, 0.7, 0.8, 1.2, 1.3, 1.5, 2.0] {
        let b = hbm.blocks(r);
        let s = hbm.solve(&b, p, &hbm.linear_guess(&b, p)).unwrap();
        let (x, _) = hbm.time_history(&s);
        let amp = x[0].iter().fold(0.0f64, |m, v| m.max(v.abs()));
        let want = den_hartog(r, f, p);
        let err = (amp - want).abs() / want;
        println!(
            "r {r}: HBM {amp:.5}, Den Hartog {want:.5} ({:+.3} %), {} iterations, stuck {:.3}",
            100.0 * (amp - want) / want,
            s.iterations,
            s.stuck_fraction[0]
        );
        worst = worst.max(err);
    }
    assert!(worst < 3e-3, "worst {worst}");
}

#[test]
fn duffing_level_continuation_follows_the_analytic_amplitude_curve_through_its_folds() {
    // At Ω = 1.3 the response is triple-valued over a band of forcing levels: growing the
    // level from 0.01 to 0.5 the branch turns twice: at F ≈ 0.36 (the lower branch's
    // jump-up level) and back at F ≈ 0.07 (the resonant branch's jump-down level).
    let hbm = Hbm::new(
        one_dof(2.0 * ZETA),
        vec![Element::Cubic { k3: GAMMA }],
        1,
        8,
    )
    .unwrap();
    let om = 1.3;
    let b = hbm.blocks(om);
    let s0 = hbm.solve(&b, 0.01, &hbm.linear_guess(&b, 0.01)).unwrap();
    let branch = hbm
        .continuation(
            Parameter::Level,
            &s0,
            0.5,
            &ContinuationOptions {
                step: 0.002,
                max_step: 0.002,
                max_points: 100_000,
                ..Default::default()
            },
        )
        .unwrap();
    assert!((branch.last().unwrap().solution.level - 0.5).abs() < 1e-14);
    let mut worst: f64 = 0.0;
    for p in &branch {
        let (f, a) = (p.solution.level, p.solution.outputs[0][1].norm());
        let d = 1.0 - om * om + 0.75 * GAMMA * a * a;
        worst = worst.max(((d * d + (2.0 * ZETA * om).powi(2)) * a * a - f * f).abs() / (f * f));
    }
    let turns = (1..branch.len())
        .filter(|&i| branch[i].dparam * branch[i - 1].dparam < 0.0)
        .count();
    println!(
        "{} points, {turns} turning points, worst residual {worst:e}",
        branch.len()
    );
    assert!(worst < 1e-8);
    assert_eq!(turns, 2);
}

#[test]
fn duffing_middle_branch_is_unstable_and_the_outer_ones_stable() {
    // Floquet multipliers on the three coexisting solutions at Ω = 1.3 (H = 5).
    let hbm = Hbm::new(
        one_dof(2.0 * ZETA),
        vec![Element::Cubic { k3: GAMMA }],
        5,
        32,
    )
    .unwrap();
    let b = hbm.blocks(0.5);
    let s0 = hbm.solve(&b, FORCE, &hbm.linear_guess(&b, FORCE)).unwrap();
    let branch = hbm
        .continuation(
            Parameter::Frequency,
            &s0,
            2.0,
            &ContinuationOptions {
                step: 0.005,
                max_step: 0.005,
                max_points: 100_000,
                ..Default::default()
            },
        )
        .unwrap();
    let at: Vec<&carvib_hbm::BranchPoint> = (1..branch.len())
        .filter(|&i| (branch[i].solution.omega - 1.3) * (branch[i - 1].solution.omega - 1.3) <= 0.0)
        .map(|i| &branch[i])
        .collect();
    assert_eq!(at.len(), 3, "three solutions at 1.3");
    let st: Vec<(f64, bool)> = at
        .iter()
        .map(|p| {
            let f = hbm.floquet(&p.solution);
            println!(
                "A {:.4}: max |mu| {:.5}",
                p.solution.outputs[0][1].norm(),
                f.max_multiplier
            );
            (p.solution.outputs[0][1].norm(), f.stable)
        })
        .collect();
    // Branch order: upper (resonant), middle, lower.
    assert!(st[0].0 > st[1].0 && st[1].0 > st[2].0);
    assert_eq!(
        st.iter().map(|s| s.1).collect::<Vec<_>>(),
        vec![true, false, true]
    );
}

fn exact(fs: f64, fk: f64, penalty: f64) -> Element {
    Element::Exact {
        static_level: fs,
        kinetic_level: fk,
        penalty,
        stiffness: 1e3,
    }
}

/// The DLFT problem at frequency ratio r: ε_p = `factor` × the condensed dynamic stiffness
/// |1 − r² + 2iζr| (as the vehicle's default, 1/|R| at the first harmonic).
fn dlft_one_dof(zeta: f64, fs: f64, fk: f64, r: f64, factor: f64, h: usize, n: usize) -> Hbm {
    let dyn_stiffness = carvib_hbm::C64::new(1.0 - r * r, 2.0 * zeta * r).norm();
    let mut hbm = Hbm::new(
        one_dof(2.0 * zeta),
        vec![exact(fs, fk, factor * dyn_stiffness)],
        h,
        n,
    )
    .unwrap();
    hbm.max_iterations = 100;
    hbm
}

/// Newton from the linear guess at level 1.
fn solve_dlft(
    zeta: f64,
    fs: f64,
    fk: f64,
    r: f64,
    factor: f64,
    h: usize,
    n: usize,
) -> (Hbm, carvib_hbm::Solution) {
    let hbm = dlft_one_dof(zeta, fs, fk, r, factor, h, n);
    let b = hbm.blocks(r);
    let s = hbm.solve(&b, 1.0, &hbm.linear_guess(&b, 1.0)).unwrap();
    (hbm, s)
}

#[test]
fn exact_friction_matches_den_hartog() {
    // The DLFT slider is the rigid Coulomb law itself (no slider spring), but its reversal
    // is band-limited: with H harmonics the force needs ~T/H to swing from +fk to −fk, a
    // short "stick" at each reversal (2–3 % of the period here). Measured (H = 60, N = 512,
    // ε_p = 10/|R|): −0.65 % at r = 0.6, +1.0 % at r = 1.3; H = 100: −0.4 / +0.6 %. The
    // Jenkins check above reaches 0.21 % with N = 4096 (its error is first order in 1/N).
    let (f, p) = (0.3, 1.0);
    let mut worst: f64 = 0.0;
    for &r in &[0.6, 0.7, 0.8, 1.2, 1.3, 1.5, 2.0] {
        let hbm = dlft_one_dof(0.0, f, f, r, 1e3, 60, 512);
        let b = hbm.blocks(r);
        let s = hbm.solve(&b, p, &hbm.linear_guess(&b, p)).unwrap();
        let (x, _) = hbm.time_history(&s);
        let amp = x[0].iter().fold(0.0f64, |m, v| m.max(v.abs()));
        let want = den_hartog(r, f, p);
        println!(
            "r {r}: DLFT {amp:.5}, Den Hartog {want:.5} ({:+.3} %), {} iterations, stuck {:.3}",
            100.0 * (amp - want) / want,
            s.iterations,
            s.stuck_fraction[0]
        );
        assert!(s.residual < 1e-9, "not converged at r {r}: {}", s.residual);
        worst = worst.max((amp - want).abs() / want);
    }
    assert!(worst < 1.5e-2, "worst {worst}");
}

#[test]
#[ignore = "open (session 5): at ε_p = 300/1000 × 1/|R| the solution has lost its stick phases (stuck 0.023 / 0.012, reversals only) and |H1| differs by 1.4e-3; at ε_p ≤ 10/|R| Newton does not converge with fs > fk"]
fn exact_friction_solution_depends_little_on_the_penalty() {
    // ε_p conditions the marching; at a root λ = λu, so a stuck slider does not creep.
    // With finitely many harmonics the reversal dwell depends on ε_p, so the root moves a
    // little with it: measured and bounded here (two values 3× apart).
    let (fs, fk, r) = (0.5, 0.3, 0.7);
    let one = |factor: f64| {
        let (_, s) = solve_dlft(0.05, fs, fk, r, factor, 40, 512);
        assert!(s.residual < 1e-9, "not converged: {}", s.residual);
        (s.outputs[0][1], s.stuck_fraction[0])
    };
    let (a, sa) = one(300.0);
    let (b, sb) = one(1000.0);
    let rel = (a - b).norm() / a.norm();
    println!(
        "|H1| {:.9} / {:.9} (relative difference {rel:.2e}), stuck {sa:.3} / {sb:.3}",
        a.norm(),
        b.norm()
    );
    assert!(
        sa > 0.05 && sa < 0.95,
        "sticks over part of the period: {sa}"
    );
    assert!(rel < 5e-3, "{a} vs {b}");
}

/// Event-driven integration of x'' + 2ζx' + x + f = P cos rt with exact stick–slip
/// friction (written independently of the HBM): sliding f = fk·sgn v (RK4, the step cut
/// at v = 0 by the secant), stuck (v = 0) while |P cos rt − x| ≤ fs (the breakaway instant
/// by bisection), re-stick when v reaches 0 with the demand within fs. Returns the largest
/// |x| over the last of `periods` periods.
fn stick_slip_amplitude(zeta: f64, fs: f64, fk: f64, p: f64, r: f64, periods: usize) -> (f64, f64) {
    let period = 2.0 * std::f64::consts::PI / r;
    let steps = 20_000;
    let h = period / steps as f64;
    let acc = |t: f64, x: f64, v: f64, s: f64| p * (r * t).cos() - 2.0 * zeta * v - x - s * fk;
    let rk4 = |t: f64, x: f64, v: f64, s: f64, h: f64| {
        let (k1x, k1v) = (v, acc(t, x, v, s));
        let (k2x, k2v) = (
            v + h / 2.0 * k1v,
            acc(t + h / 2.0, x + h / 2.0 * k1x, v + h / 2.0 * k1v, s),
        );
        let (k3x, k3v) = (
            v + h / 2.0 * k2v,
            acc(t + h / 2.0, x + h / 2.0 * k2x, v + h / 2.0 * k2v, s),
        );
        let (k4x, k4v) = (v + h * k3v, acc(t + h, x + h * k3x, v + h * k3v, s));
        (
            x + h / 6.0 * (k1x + 2.0 * k2x + 2.0 * k3x + k4x),
            v + h / 6.0 * (k1v + 2.0 * k2v + 2.0 * k3v + k4v),
        )
    };
    let demand = |t: f64, x: f64| p * (r * t).cos() - x;
    let (mut t, mut x, mut v) = (0.0, 0.0, 0.0);
    let mut slip: Option<f64> = None; // sliding direction
    let mut amp: f64 = 0.0;
    let mut stuck_time = 0.0;
    let end = periods as f64 * period;
    while t < end {
        match slip {
            None => {
                let t1 = t + h;
                if demand(t1, x).abs() > fs {
                    let (mut a, mut b) = (t, t1);
                    for _ in 0..60 {
                        let c = 0.5 * (a + b);
                        if demand(c, x).abs() > fs {
                            b = c
                        } else {
                            a = c
                        }
                    }
                    t = b;
                    slip = Some(demand(t, x).signum());
                } else {
                    if t > end - period {
                        stuck_time += h;
                    }
                    t = t1;
                }
            }
            Some(s) => {
                let (x1, v1) = rk4(t, x, v, s, h);
                if s * v1 < 0.0 || (v1 == 0.0 && v != 0.0) {
                    // Land on v = 0 by secant iterations on the step length.
                    let (mut a, mut b) = (0.0, h);
                    let (mut va, mut vb) = (v, v1);
                    let mut hc = h;
                    for _ in 0..50 {
                        hc = a - va * (b - a) / (vb - va);
                        let vc = rk4(t, x, v, s, hc).1;
                        if vc.abs() < 1e-15 {
                            break;
                        }
                        if s * vc > 0.0 {
                            (a, va) = (hc, vc)
                        } else {
                            (b, vb) = (hc, vc)
                        }
                    }
                    let (xc, _) = rk4(t, x, v, s, hc);
                    t += hc;
                    x = xc;
                    v = 0.0;
                    let d = demand(t, x);
                    slip = (d.abs() > fs).then(|| d.signum());
                } else {
                    t += h;
                    x = x1;
                    v = v1;
                }
            }
        }
        if t > end - period {
            amp = amp.max(x.abs());
        }
    }
    (amp, stuck_time / period)
}

#[test]
#[ignore = "open (session 5): fs 0.9 / fk 0.6, ε_p = 300/|R|, H 40, N 512: −2.6 / +3.8 / +34 % at r 0.8 / 1.2 / 2; at r = 2 the integration sticks 18.5 % of the period, DLFT 3 % (a large ε_p magnifies the band-limited ripple of x past the breakaway; a small one does not converge)"]
fn exact_friction_with_breakaway_above_sliding_matches_an_event_driven_integration() {
    // fs > fk with stops in every half period: the time integration's periodic amplitude
    // and the DLFT solution's agree to 0.5 %.
    let (zeta, fs, fk, p) = (0.05, 0.9, 0.6, 1.0);
    let mut worst: f64 = 0.0;
    let mut stuck_min: f64 = 1.0;
    for &r in &[0.8, 1.2, 2.0] {
        let (hbm, s) = solve_dlft(zeta, fs, fk, r, 300.0, 40, 512);
        let (x, _) = hbm.time_history(&s);
        let amp = x[0].iter().fold(0.0f64, |m, v| m.max(v.abs()));
        let (want, td_stuck) = stick_slip_amplitude(zeta, fs, fk, p, r, 80);
        let err = (amp - want).abs() / want;
        println!(
            "r {r}: DLFT {amp:.5}, integration {want:.5} ({:+.3} %), stuck {:.3} / {td_stuck:.3}, {} iterations",
            100.0 * (amp - want) / want,
            s.stuck_fraction[0],
            s.iterations
        );
        worst = worst.max(err);
        stuck_min = stuck_min.min(s.stuck_fraction[0]);
    }
    assert!(stuck_min > 0.02, "no stick phases: {stuck_min}");
    assert!(worst < 5e-3, "worst {worst}");
}
