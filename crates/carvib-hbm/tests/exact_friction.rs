//! Exact (DLFT) strut friction on the vehicle against the time-domain stepped sine, where
//! the regularised law missed by +6 %: hydropuls front, ×0.5, 5.6–6.6 Hz; the hybrid
//! default (smooth sweep, exact refinement next to whole-period sticks) meets it too.
use carvib_hbm::vehicle::{FrictionTreatment, HbmOptions, VehicleHbm};

/// The converged time-domain reference (dt = 0.25 ms, second-order body-force dampers):
/// `carvib run scenes/hydropuls_front_dt025.toml --levels 0.5` (session 5, the lead's
/// reference run), |H| of body_front_left from its frf.json, and the stuck share of the
/// front and rear struts over each step's measure window (from its recording).
const REFERENCE: [(f64, f64, f64, f64); 6] = [
    (5.6, 1.532762, 1.000, 1.000),
    (5.8, 2.047027, 1.000, 0.693),
    (6.0, 2.440838, 0.690, 0.539),
    (6.2, 2.235498, 0.538, 0.569),
    (6.4, 1.911311, 0.501, 0.678),
    (6.6, 1.542634, 0.509, 1.000),
];

#[test]
fn exact_friction_meets_the_time_domain_at_half_level_where_the_smooth_law_missed() {
    let p =
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenes/hydropuls_front.toml");
    let sc = carvib_model::load_scenario(&p).unwrap();
    let mut exact = VehicleHbm::new(
        &sc,
        &HbmOptions {
            friction: FrictionTreatment::Exact,
            ..Default::default()
        },
    )
    .unwrap();
    // The sweep starts at 5.0 Hz (all stuck) so that 5.6 Hz is reached from the previous
    // lines, as in a full sweep (from the linear guess Newton fails there).
    let lead_in = [5.0, 5.2, 5.4];
    exact.lines = lead_in
        .iter()
        .chain(REFERENCE.iter().map(|r| &r.0))
        .copied()
        .collect();
    let with = |friction| {
        let mut v = VehicleHbm::new(
            &sc,
            &HbmOptions {
                friction,
                ..Default::default()
            },
        )
        .unwrap();
        v.lines = exact.lines.clone();
        v
    };
    let (smooth, hybrid) = (
        with(FrictionTreatment::Smooth),
        with(FrictionTreatment::Hybrid),
    );
    let le = exact.sweep(0.5).unwrap();
    let ls = smooth.sweep(0.5).unwrap();
    let lh = hybrid.sweep(0.5).unwrap();
    let o = exact
        .output_names
        .iter()
        .position(|n| n == "body_front_left")
        .unwrap();
    let share = |l: &carvib_hbm::vehicle::Line, name: &str| {
        let i = exact.friction_names.iter().position(|n| n == name).unwrap();
        l.solution.stuck_fraction[i]
    };
    let (mut worst_exact, mut worst_smooth, mut worst_stuck): (f64, f64, f64) = (0.0, 0.0, 0.0);
    let mut worst_hybrid: f64 = 0.0;
    for (((e, s), h), &(f, td, front, rear)) in
        le[3..].iter().zip(&ls[3..]).zip(&lh[3..]).zip(&REFERENCE)
    {
        let de = exact.h1(e, o).norm() / td - 1.0;
        let ds = smooth.h1(s, o).norm() / td - 1.0;
        let dh = hybrid.h1(h, o).norm() / td - 1.0;
        let (fe, re) = (share(e, "suspension_fl"), share(e, "suspension_rl"));
        // Stability: the exact law's verdict (its sliders as Jenkins tangents on the DLFT
        // stick pattern) is the smooth law's.
        let (fle, fls) = (
            exact.hbm_for(e).floquet(&e.solution),
            smooth.hbm_for(s).floquet(&s.solution),
        );
        println!(
            "{f:.1} Hz: hybrid {:+.2} % ({}), exact {:+.2} % ({}, {}), smooth {:+.2} %; stuck front {fe:.3} / TD {front:.3}, rear {re:.3} / TD {rear:.3}; |mu| {:.4} / {:.4}",
            100.0 * dh,
            h.friction,
            100.0 * de,
            e.friction,
            e.method,
            100.0 * ds,
            fle.max_multiplier,
            fls.max_multiplier
        );
        if (5.7..6.5).contains(&f) {
            // Where the smooth law misses, the exact one must have converged (at 5.6 and
            // 6.6 Hz the smooth fall-back is within 0.7 % too).
            assert_eq!(e.friction, "exact", "{f} Hz fell back to the smooth law");
            // The hybrid default refines exactly these lines (next to the struts'
            // whole-period stick ending at 5.8 and beginning at 6.6 Hz).
            assert_eq!(h.friction, "exact", "hybrid: {f} Hz was not refined");
        }
        assert_eq!(fle.stable, fls.stable, "{f} Hz: stability verdicts differ");
        worst_exact = worst_exact.max(de.abs());
        worst_smooth = worst_smooth.max(ds.abs());
        worst_hybrid = worst_hybrid.max(dh.abs());
        worst_stuck = worst_stuck.max((fe - front).abs()).max((re - rear).abs());
    }
    // Measured: exact (with the fall-back at 6.6 Hz) 0.61 %, smooth 6.06 %; stuck shares
    // within 0.04.
    assert!(worst_exact < 0.01, "exact law {:.2} %", 100.0 * worst_exact);
    assert!(
        worst_hybrid < 0.01,
        "hybrid law {:.2} %",
        100.0 * worst_hybrid
    );
    assert!(
        worst_smooth > 0.05,
        "the smooth law's miss is gone: the check lost its point"
    );
    assert!(worst_stuck < 0.05, "stuck shares {worst_stuck:.3} off");
}
