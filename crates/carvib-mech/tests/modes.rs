//! Mode naming by energy: the BiW's elastic modes deform the joints they should.

use carvib_mech::linear::FrictionMode;
use carvib_mech::Mechanism;
use std::path::Path;

fn share(m: &carvib_mech::linear::Mode, prefix: &str) -> f64 {
    m.strain_energy
        .iter()
        .filter(|s| s.element.ends_with(prefix))
        .map(|s| s.share)
        .sum()
}

#[test]
fn biw_torsion_and_bending_modes_strain_the_right_joint_dofs() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenes/biw.toml");
    let mech = Mechanism::new(&carvib_model::load_model(&path).unwrap()).unwrap();
    let lin = mech.linearize(FrictionMode::Stuck);
    let modes = mech.modes(&lin);
    let elastic: Vec<_> = modes.iter().filter(|m| m.frequency_hz > 10.0).collect();
    assert_eq!(elastic.len(), 4);
    // Order by frequency: bending, torsion, torsion, bending (MODEL.md: two of each).
    let kinds: Vec<&str> = elastic
        .iter()
        .map(|m| {
            if share(m, "rot x") > 0.9 {
                "torsion"
            } else if share(m, "rot y") > 0.9 {
                "bending"
            } else {
                "mixed"
            }
        })
        .collect();
    assert_eq!(
        kinds,
        ["bending", "torsion", "torsion", "bending"],
        "{:?}",
        elastic.iter().map(|m| &m.strain_energy).collect::<Vec<_>>()
    );
    for m in &elastic {
        let total: f64 = m.energy.iter().map(|e| e.share).sum();
        assert!((total - 1.0).abs() < 1e-9, "kinetic-energy shares sum to 1");
    }
}
