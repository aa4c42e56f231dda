//! Scene overrides of tyre property-file keys reach the tyre law.

use carvib_mech::Mechanism;

/// A scene's `tyres.<name>.tir.VERTICAL_STIFFNESS` override reaches the tyre law: the
/// static deflection under the same load shrinks by about the stiffness ratio (the MF
/// vertical law is nearly linear at this load).
#[test]
fn vertical_stiffness_override_changes_the_static_deflection() {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenes/vehicle.toml");
    let sp = carvib_model::SceneParams::open(&path).unwrap();
    let cz = sp.select("tyres.*.tir.VERTICAL_STIFFNESS").unwrap();
    let deflection = |m: &Mechanism| {
        let t = &m.tyres[0];
        let z = m.model.bodies[t.wheel].cog.z;
        t.model.unloaded_radius() - (z - t.road_height)
    };
    let nominal = Mechanism::new(&sp.model_with(&[]).unwrap()).unwrap();
    let stiff = Mechanism::new(&sp.model_with(&[(&cz, 1.5 * cz.nominal)]).unwrap()).unwrap();
    let (d0, d1) = (deflection(&nominal), deflection(&stiff));
    assert!(d0 > 0.01 && d0 < 0.03, "nominal deflection {d0}");
    let ratio = d1 / d0;
    assert!((ratio - 1.0 / 1.5).abs() < 0.05, "deflection ratio {ratio}");
    assert_eq!(
        nominal.tyres[0].static_load.0.round(),
        stiff.tyres[0].static_load.0.round()
    );
}
