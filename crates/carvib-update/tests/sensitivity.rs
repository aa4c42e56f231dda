//! Sensitivities: the central differences of the modal analysis against the eigenvalue
//! derivatives, and the physics they must show.
use carvib_model::{FrictionMode, SceneParams};
use carvib_update::{sensitivity, Method, SensitivityOptions};
use std::path::Path;

fn scene(name: &str) -> SceneParams {
    SceneParams::open(
        &Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../../scenes")
            .join(name),
    )
    .unwrap()
}

#[test]
fn differences_and_eigenvalue_derivatives_agree_on_the_biw() {
    let sp = scene("biw.toml");
    let params = sp.physical_parameters();
    let t = std::time::Instant::now();
    let fd = sensitivity(&sp, &params, &SensitivityOptions::default()).unwrap();
    let t_fd = t.elapsed();
    let t = std::time::Instant::now();
    let an = sensitivity(
        &sp,
        &params,
        &SensitivityOptions {
            method: Method::Analytic,
            ..Default::default()
        },
    )
    .unwrap();
    eprintln!(
        "{} params: differences {t_fd:?}, analytic {:?}",
        params.len(),
        t.elapsed()
    );
    let mut worst: f64 = 0.0;
    for (a, b) in fd.modes.iter().zip(&an.modes) {
        for j in 0..params.len() {
            let (fa, fb) = (a.frequency[j].unwrap(), b.frequency[j].unwrap());
            let (za, zb) = (a.damping[j].unwrap(), b.damping[j].unwrap());
            worst = worst.max((fa - fb).abs()).max((za - zb).abs());
        }
    }
    eprintln!("largest difference {worst:.2e}");
    // 3.6e-5 at the BiW's two close rigid-body modes (front and rear bounce, 2 Hz), whose
    // eigenvalues curve strongly with the air springs (second-order terms ~ coupling²/gap
    // that the differences of the modal analysis see and the first-order derivative does
    // not); < 1e-6 elsewhere.
    assert!(worst < 1e-4, "{worst}");
    // Physics: a stiffness raises every frequency, a mass lowers it; the normalised
    // sensitivities of a mode to all stiffnesses sum to 1/2 minus the geometric share,
    // to all masses and inertias −1/2 (f ∝ √(k/m), scaling every k or every m).
    for m in &fd.modes {
        let sum = |q: &[&str]| -> f64 {
            params
                .iter()
                .enumerate()
                .filter(|(_, p)| q.contains(&p.quantity()))
                .map(|(j, _)| m.frequency[j].unwrap())
                .sum()
        };
        let sk = sum(&["stiffness"]);
        let sm = sum(&["mass", "inertia"]);
        assert!((sm + 0.5).abs() < 0.05, "mode {}: masses {sm}", m.number);
        assert!(sk > 0.3 && sk < 0.55, "mode {}: stiffnesses {sk}", m.number);
    }
    // The first torsion mode depends on A and B torsion, not on their bending.
    let tor = fd
        .modes
        .iter()
        .find(|m| {
            m.frequency_hz > 10.0 && {
                let j = params
                    .iter()
                    .position(|p| p.selector == "joints.A.dofs[0].stiffness")
                    .unwrap();
                m.frequency[j].unwrap() > 0.1
            }
        })
        .expect("a torsion mode");
    let idx = |s: &str| params.iter().position(|p| p.selector == s).unwrap();
    assert!(
        tor.frequency[idx("joints.A.dofs[1].stiffness")]
            .unwrap()
            .abs()
            < 0.02
    );
    let _ = FrictionMode::Stuck;
}
