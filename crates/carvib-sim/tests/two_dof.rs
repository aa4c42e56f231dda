//! Analytic check of the whole chain on a 2-DOF oscillator: two masses in series on
//! prismatic z joints, ground –k1,c1– a –k2,c2– b. Generalised coordinates are the joint
//! coordinates: q1 = z_a, q2 = z_b − z_a. Then
//!   M = [[ma+mb, mb], [mb, mb]],  K = diag(k1, k2),  C = diag(c1, c2),
//! and the natural frequencies solve ma·mb·ω⁴ − (ma·k2 + mb·(k1+k2))·ω² + k1·k2 = 0.
//! C = β·K (c1/k1 = c2/k2 = β) is classical damping: ζᵢ = β·ωᵢ/2, |λᵢ| = ωᵢ.

use carvib_mech::linear::FrictionMode;
use carvib_mech::Mechanism;
use carvib_sim::verify::check_modes;
use carvib_sim::{Inputs, SimOptions, Simulation};
use nalgebra::{Complex, DMatrix};
use std::sync::Arc;

const MA: f64 = 10.0;
const MB: f64 = 5.0;
const K1: f64 = 4.0e4;
const K2: f64 = 2.0e4;
const G: f64 = 9.81;

fn scene(c1: f64, c2: f64) -> String {
    format!(
        r#"
name = "two masses in series"
gravity = [0.0, 0.0, -{G}]

[bodies.a]
mass = {MA}
inertia = [1.0, 1.0, 1.0]
cog = [0.0, 0.0, 0.5]

[bodies.b]
mass = {MB}
inertia = [0.5, 0.5, 0.5]
cog = [0.0, 0.0, 1.0]

[joints.j1]
parent = "ground"
child = "a"
at = [0.0, 0.0, 0.5]
dofs = [{{ trans = "z", stiffness = {K1}, damping = {c1} }}]

[joints.j2]
parent = "a"
child = "b"
at = [0.0, 0.0, 1.0]
dofs = [{{ trans = "z", stiffness = {K2}, damping = {c2} }}]

[simulation]
dt = 1.0e-3
substeps = 1
sample_rate = 1000.0
"#
    )
}

fn load(c1: f64, c2: f64, tag: &str) -> Mechanism {
    let dir = std::env::temp_dir().join(format!("carvib-two-dof-{}-{tag}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("two_dof.toml");
    std::fs::write(&path, scene(c1, c2)).unwrap();
    let model = carvib_model::load_model(&path).unwrap();
    Mechanism::new(&model).unwrap()
}

/// Analytic natural frequencies [rad/s], ascending.
fn omegas() -> [f64; 2] {
    let a = MA * MB;
    let b = MA * K2 + MB * (K1 + K2);
    let c = K1 * K2;
    let d = (b * b - 4.0 * a * c).sqrt();
    [((b - d) / (2.0 * a)).sqrt(), ((b + d) / (2.0 * a)).sqrt()]
}

const BETA: f64 = 5.0e-4;

fn close(a: f64, b: f64, rel: f64) -> bool {
    (a - b).abs() <= rel * b.abs().max(1e-300)
}

#[test]
fn linearisation_matches_analytic_matrices_and_eigenvalues() {
    let (c1, c2) = (BETA * K1, BETA * K2);
    let mech = load(c1, c2, "lin");
    assert_eq!(mech.ndofs(), 2);
    let lin = mech.linearize(FrictionMode::Stuck);
    let m = DMatrix::from_row_slice(2, 2, &[MA + MB, MB, MB, MB]);
    let k = DMatrix::from_row_slice(2, 2, &[K1, 0.0, 0.0, K2]);
    let c = DMatrix::from_row_slice(2, 2, &[c1, 0.0, 0.0, c2]);
    println!("M = {}K = {}C = {}", lin.m, lin.k, lin.c);
    assert!((&lin.m - &m).amax() < 1e-9 * m.amax(), "M");
    assert!((&lin.k - &k).amax() < 1e-6 * k.amax(), "K");
    assert!((&lin.c - &c).amax() < 1e-6 * c.amax(), "C");
    // Preloads: the design position is the equilibrium, so each spring's rest coordinate
    // lies above it by the weight it carries over its stiffness (the gravity sag).
    println!(
        "rest = {:.6e}, {:.6e}",
        mech.dofs[0].rest, mech.dofs[1].rest
    );
    assert!(
        close(mech.dofs[0].rest, (MA + MB) * G / K1, 1e-9),
        "rest of j1"
    );
    assert!(close(mech.dofs[1].rest, MB * G / K2, 1e-9), "rest of j2");

    // Independent state-space eigenvalues of the analytic M, C, K.
    let minv = m.clone().try_inverse().unwrap();
    let mut a = DMatrix::<f64>::zeros(4, 4);
    a.view_mut((0, 2), (2, 2))
        .copy_from(&DMatrix::identity(2, 2));
    a.view_mut((2, 0), (2, 2)).copy_from(&(-&minv * &k));
    a.view_mut((2, 2), (2, 2)).copy_from(&(-&minv * &c));
    let mut lam: Vec<Complex<f64>> = a
        .complex_eigenvalues()
        .iter()
        .copied()
        .filter(|l| l.im > 0.0)
        .collect();
    lam.sort_by(|x, y| x.norm().partial_cmp(&y.norm()).unwrap());
    assert_eq!(lam.len(), 2);
    let modes = mech.modes(&lin);
    let osc: Vec<_> = modes.iter().filter(|m| !m.overdamped).collect();
    assert_eq!(osc.len(), 2);
    let w = omegas();
    for i in 0..2 {
        let md = osc[i];
        let f = w[i] / (2.0 * std::f64::consts::PI);
        let zeta = BETA * w[i] / 2.0;
        println!(
            "mode {i}: analytic f {f:.6} Hz zeta {zeta:.6e}; modes() f {:.6} zeta {:.6e} lambda {:.6}; state space {:.6}",
            md.frequency_hz, md.damping_ratio, md.eigenvalue, lam[i]
        );
        assert!(close(md.frequency_hz, f, 1e-8), "frequency of mode {i}");
        assert!(close(md.damping_ratio, zeta, 1e-6), "damping of mode {i}");
        assert!(
            (md.eigenvalue - lam[i]).norm() < 1e-8 * lam[i].norm(),
            "eigenvalue of mode {i}"
        );
    }
}

#[test]
fn simulated_free_response_matches_analytic_modes() {
    let mech = Arc::new(load(BETA * K1, BETA * K2, "free"));
    let w = omegas();
    // dt = 0.5 ms: (ωh)²/24 = 8e-5 on the upper mode.
    let opts = SimOptions {
        dt: Some(5.0e-4),
        substeps: Some(1),
        ..Default::default()
    };
    let checks = check_modes(&mech, FrictionMode::Stuck, opts, 0.0, 10.0);
    assert_eq!(checks.len(), 2);
    for (i, c) in checks.iter().enumerate() {
        let f = w[i] / (2.0 * std::f64::consts::PI);
        let zeta = BETA * w[i] / 2.0;
        let df = (c.f_sim / f - 1.0) * 100.0;
        let dz = (c.zeta_sim / zeta - 1.0) * 100.0;
        // The scheme itself: symplectic Euler with a trapezoidal damper (half implicit in
        // Rapier, half explicit in carvib), v' = v + h(−ω²q − ζω(v + v')), q' = q + h v',
        // per classical mode: (1 + α) z² − (2 − b) z + (1 − α) = 0, α = ζωh, b = (ωh)².
        let h = 5.0e-4;
        let (al, b) = (zeta * w[i] * h, (w[i] * h).powi(2));
        let disc = Complex::new((2.0 - b).powi(2) - 4.0 * (1.0 + al) * (1.0 - al), 0.0).sqrt();
        let z = (Complex::new(2.0 - b, 0.0) + disc) / (2.0 * (1.0 + al));
        let lam = z.ln() / h;
        let (f_map, zeta_map) = (
            lam.norm() / (2.0 * std::f64::consts::PI),
            -lam.re / lam.norm(),
        );
        println!(
            "mode {i}: f {f:.4} Hz sim {:.4} ({df:+.4} %), zeta {zeta:.5} sim {:.5} ({dz:+.2} %); discrete map f {f_map:.4} zeta {zeta_map:.5}",
            c.f_sim, c.zeta_sim
        );
        assert!(df.abs() < 0.1, "mode {i}: frequency off by {df:.4} %");
        assert!(dz.abs() < 1.0, "mode {i}: damping off by {dz:.2} %");
        assert!(
            close(c.f_sim, f_map, 2e-5),
            "mode {i}: {} vs discrete map {f_map}",
            c.f_sim
        );
        assert!(
            close(c.zeta_sim, zeta_map, 2e-3),
            "mode {i}: {} vs discrete map {zeta_map}",
            c.zeta_sim
        );
    }
}

#[test]
fn symplectic_euler_frequency_error_is_omega_h_squared_over_24() {
    // Undamped-ish (ζ ~ 1e-4) at a coarse step: symplectic Euler's discrete frequency
    // solves cos(ω̃h) = 1 − (ωh)²/2, i.e. ω̃ = ω (1 + (ωh)²/24 + O(h⁴)).
    let beta = 2.0e-6;
    let mech = Arc::new(load(beta * K1, beta * K2, "se"));
    let w = omegas();
    let dt = 3.0e-3;
    let opts = SimOptions {
        dt: Some(dt),
        substeps: Some(1),
        ..Default::default()
    };
    let checks = check_modes(&mech, FrictionMode::Stuck, opts, 0.0, 5.0);
    for (i, c) in checks.iter().enumerate() {
        let wh = w[i] * dt;
        let predicted = wh * wh / 24.0;
        let exact_map = (1.0 - wh * wh / 2.0).acos() / wh - 1.0;
        let measured = c.f_sim * 2.0 * std::f64::consts::PI / w[i] - 1.0;
        println!("mode {i}: omega h = {wh:.4}: error measured {:.4e}, (omega h)^2/24 = {predicted:.4e}, exact map {exact_map:.4e}", measured);
        assert!(
            (measured - exact_map).abs() < 0.03 * exact_map,
            "mode {i}: {measured:.4e} vs {exact_map:.4e}"
        );
        assert!(
            (measured - predicted).abs() < 0.05 * predicted,
            "mode {i}: {measured:.4e} vs {predicted:.4e}"
        );
    }
}

#[test]
fn static_deflection_under_gravity() {
    // Heavily damped, preloads removed: the springs start unloaded at the design
    // position and gravity must sag them by the weight they carry over k.
    let mut mech = load(600.0, 300.0, "static");
    for d in &mut mech.dofs {
        d.rest = 0.0;
    }
    let mut sim = Simulation::new(Arc::new(mech)).unwrap();
    for _ in 0..4000 {
        sim.step(&Inputs::default());
    }
    let q = sim.generalized_position();
    let (s1, s2) = (-(MA + MB) * G / K1, -MB * G / K2);
    println!(
        "static q = {:.6e}, {:.6e}; analytic {s1:.6e}, {s2:.6e}",
        q[0], q[1]
    );
    assert!(close(q[0], s1, 1e-6), "sag of j1");
    assert!(close(q[1], s2, 1e-6), "sag of j2");
    // The point forces path: an extra 30 N down on b adds 30/k1 and 30/k2.
    let f = 30.0;
    let b_cog = sim.mechanism().model.bodies[1].cog;
    let inputs = Inputs {
        point_forces: vec![(1, b_cog, nalgebra::Vector3::new(0.0, 0.0, -f))],
        ..Default::default()
    };
    for _ in 0..4000 {
        sim.step(&inputs);
    }
    let q2 = sim.generalized_position();
    println!(
        "extra force: dq = {:.6e}, {:.6e}; analytic {:.6e}, {:.6e}",
        q2[0] - q[0],
        q2[1] - q[1],
        -f / K1,
        -f / K2
    );
    assert!(close(q2[0] - q[0], -f / K1, 1e-5));
    assert!(close(q2[1] - q[1], -f / K2, 1e-5));
}
