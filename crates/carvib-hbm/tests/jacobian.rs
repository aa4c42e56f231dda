//! The analytic Jacobian of the harmonic residual against central differences.
use carvib_hbm::{Element, Hbm, LinearModel};
use nalgebra::{DMatrix, DVector};

#[test]
fn analytic_jacobian_equals_finite_differences() {
    let els = vec![
        Element::Jenkins {
            stiffness: 50.0,
            static_level: 0.3,
            kinetic_level: 0.2,
        },
        Element::Cubic { k3: 0.7 },
        // Lifts off over part of the period (velocity-dependent there).
        lifting_tyre(),
    ];
    let (hbm, b, x, j) = at_a_test_point(els);
    // The tyre coordinate (x = q1 + 0.5 q2 − 0.2 u) is off the road over part of the period.
    let m = hbm.fourier.width();
    let (mut xt, mut xd) = (vec![0.0; 64], vec![0.0; 64]);
    hbm.fourier
        .to_time(&x.as_slice()[2 * m..3 * m], b.omega, &mut xt, &mut xd);
    let mut ev = carvib_hbm::Evaluation::default();
    hbm.elements[2].evaluate(&xt, &xd, &mut ev);
    let contact = ev.stuck_fraction();
    assert!(contact > 0.1 && contact < 0.9, "contact {contact}");
    let worst = worst_column_difference(&hbm, &b, &x, &j);
    // Piecewise linear: exact away from a switch of the stick–slip pattern.
    assert!(worst < 1e-5, "worst column difference {worst:e}");
}

#[test]
fn analytic_jacobian_of_the_smooth_friction_law_equals_finite_differences() {
    // The velocity-regularised law with its Stribeck bump, ε and v_s within the
    // coordinate's velocity range (so the steep and the falling parts are both sampled).
    let els = vec![
        Element::smooth_coulomb(0.3, 0.2, 0.05, 0.2),
        Element::Cubic { k3: 0.7 },
        Element::Zero,
    ];
    let (hbm, b, x, j) = at_a_test_point(els);
    let worst = worst_column_difference(&hbm, &b, &x, &j);
    assert!(worst < 1e-6, "worst column difference {worst:e}");
}

#[test]
fn analytic_jacobian_of_the_exact_friction_sliders_equals_finite_differences() {
    // Two DLFT sliders (fs > fk, so the breakaway interpolation is exercised) coupled
    // through the linear part with a tyre that lifts off: the sliders' forces depend on
    // all three coordinates (the demand R_ss⁻¹(x_lin − X_s − R_st F_t)).
    let els = vec![
        Element::Exact {
            static_level: 0.3,
            kinetic_level: 0.2,
            penalty: 2.0,
            stiffness: 100.0,
        },
        Element::Exact {
            static_level: 0.7,
            kinetic_level: 0.7,
            penalty: 5.0,
            stiffness: 100.0,
        },
        lifting_tyre(),
    ];
    let (hbm, b, x, j) = at_a_test_point(els);
    let s = hbm.solve(&b, 1.0, &x).ok();
    let worst = worst_column_difference(&hbm, &b, &x, &j);
    // Both sliders stick and slip over the period at this point (the test can fail).
    let evs = hbm.evaluations(&carvib_hbm::Solution {
        omega: b.omega,
        level: 1.0,
        coef: x.clone(),
        iterations: 0,
        residual: 0.0,
        stuck_fraction: vec![],
        outputs: vec![],
    });
    println!("worst {worst:e}; solved: {:?}", s.map(|s| s.residual));
    for ev in &evs[..2] {
        let st = ev.stuck_fraction();
        println!("stuck {st} force {:?}", &ev.force[..8]);
        assert!(st > 0.05 && st < 0.95, "stuck share {st}");
    }
    assert!(worst < 1e-5, "worst column difference {worst:e}");
}

/// Largest difference between the columns of the analytic Jacobian `j` at `x` and central
/// differences of the residual (level 1).
/// The two-DOF model with `els`, its blocks at ω = 1.3, a point x in the coefficients
/// and the analytic Jacobian there.
fn at_a_test_point(els: Vec<Element>) -> (Hbm, carvib_hbm::Blocks, DVector<f64>, DMatrix<f64>) {
    let hbm = Hbm::new(LinearModel::two_dof_example(), els, 4, 64).unwrap();
    let b = hbm.blocks(1.3);
    let x = DVector::from_fn(hbm.unknowns(), |i, _| 0.3 * ((i as f64) * 1.7).sin());
    let (_, j) = hbm.residual_jacobian(&b, 1.0, &x);
    (hbm, b, x, j)
}

/// A tyre element that lifts off over part of the period at the test point.
fn lifting_tyre() -> Element {
    Element::TyreVertical {
        preload: 0.3,
        stiffness: 2.0,
        quadratic: 0.5,
        damping: 0.4,
    }
}

fn worst_column_difference(
    hbm: &Hbm,
    b: &carvib_hbm::Blocks,
    x: &DVector<f64>,
    j: &DMatrix<f64>,
) -> f64 {
    let h = 1e-7;
    let mut worst: f64 = 0.0;
    for c in 0..x.len() {
        let (mut p, mut m) = (x.clone(), x.clone());
        p[c] += h;
        m[c] -= h;
        let d = (hbm.residual(b, 1.0, &p) - hbm.residual(b, 1.0, &m)) / (2.0 * h);
        worst = worst.max((d - j.column(c)).amax());
    }
    worst
}
