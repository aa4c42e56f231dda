//! Statics regression: a BiW whose parameters an update happened to visit (a torsion
//! stiffness and an inertia with many digits) was refused as "gravity acts along a
//! direction without stiffness" — a residual of 2e-6 of the weight left by the inaccuracy
//! of the SVD solve, not by a free direction. The Newton step is now refined.

#[test]
fn a_well_conditioned_biw_is_not_refused_by_a_solver_residual() {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenes/biw.toml");
    let sp = carvib_model::SceneParams::open(&path).unwrap();
    let k = sp.select("joints.A.dofs[0].stiffness").unwrap();
    let i = sp.select("bodies.front.inertia[0]").unwrap();
    let m = sp
        .model_with(&[(&k, 1234055.3274433413), (&i, 63.04500000055749)])
        .unwrap();
    let mech =
        carvib_mech::Mechanism::new(&m).expect("the statics of a stiff, well-conditioned BiW");
    assert!(
        mech.static_residual().amax() < 1e-6,
        "{}",
        mech.static_residual().amax()
    );
    // The check itself still works: without the air springs' z stiffness the weight is
    // unbalanced.
    let z = sp.select("joints.air_springs.dofs[0].stiffness").unwrap();
    let e = carvib_mech::Mechanism::new(&sp.model_with(&[(&z, 0.0)]).unwrap())
        .err()
        .expect("no z stiffness: refused");
    assert!(e.to_string().contains("without stiffness"), "{e}");
}
