//! Amplitude targets (issue 22, point 6): FRF levels at named sensors and modes, so damping
//! is fitted to levels, not only to modal damping ratios.
use carvib_mech::frf::{linear_frf_values, FrfInput};
use carvib_model::{FrictionMode, SceneParams};
use carvib_update::{check_jacobian, select_tied, update, Evaluator, UpdateSpec};
use std::path::{Path, PathBuf};

fn scenes() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenes")
}

fn shaker_input() -> FrfInput {
    let sc = carvib_model::load_scenario(&scenes().join("shaker.toml")).unwrap();
    carvib_rig::linear_input(&sc).unwrap()
}

const DAMPING: [&[&str]; 3] = [
    &[
        "joints.engine_mount_right.dofs[0].damping",
        "springs.engine_mount_left_z.damping",
    ],
    &["joints.D.dofs[0].damping", "joints.E.dofs[0].damping"],
    &["joints.F.dofs[1].damping"],
];
const TRUTH: [f64; 3] = [1.4, 0.7, 1.3];

/// Three damping values of the vehicle (engine mounts z, body torsion, windscreen torsion,
/// truth ×1.4, ×0.7, ×1.3) from the frequencies and the shaker FRF amplitudes of its modes
/// at the sensors that move in them (|shape| ≥ 0.3) — no damping ratio given.
#[test]
fn damping_is_recovered_from_frf_amplitudes_at_the_modes() {
    let input = shaker_input();
    let sp = SceneParams::open(&scenes().join("vehicle.toml")).unwrap();
    let ps: Vec<_> = DAMPING
        .iter()
        .map(|s| {
            let v: Vec<String> = s.iter().map(|s| s.to_string()).collect();
            select_tied(&sp, &v).unwrap()
        })
        .collect();
    let ev = Evaluator::new(sp, ps, FrictionMode::Stuck);
    let x: Vec<f64> = TRUTH.iter().map(|f| f.ln()).collect();
    let truth = ev.evaluate(&x).unwrap();
    let rows = truth.mech.sensor_rows(&truth.lin);
    let mut targets = String::new();
    let mut count = 0;
    for m in truth
        .modes
        .iter()
        .filter(|m| m.frequency_hz > 2.0 && m.frequency_hz < 60.0 && !m.overdamped)
    {
        let big: Vec<usize> = (0..m.sensors.len())
            .filter(|&s| m.sensors[s].re.hypot(m.sensors[s].im) >= 0.3)
            .collect();
        let out: Vec<_> = big.iter().map(|&s| rows[s].clone()).collect();
        let h = linear_frf_values(
            &truth.mech,
            &truth.lin,
            &input,
            &out,
            &[m.damped_frequency_hz],
        );
        let amp: Vec<String> = big
            .iter()
            .zip(&h)
            .map(|(&s, h)| format!("{} = {:e}", m.sensors[s].name, h[0].norm()))
            .collect();
        let shape: Vec<String> = m
            .sensors
            .iter()
            .map(|v| format!("{} = {}", v.name, v.re))
            .collect();
        count += big.len();
        targets += &format!(
            "[[modes.target]]\nfrequency = {}\nshape = {{ {} }}\namplitude = {{ {} }}\n",
            m.frequency_hz,
            shape.join(", "),
            amp.join(", ")
        );
    }
    let mut text = format!(
        "scene = \"{}\"\nmin_mac = 0.6\n",
        scenes().join("shaker.toml").display()
    );
    for s in DAMPING {
        let sel: Vec<String> = s.iter().map(|s| format!("\"{s}\"")).collect();
        text += &format!("[[parameter]]\nselect = [{}]\n", sel.join(", "));
    }
    text += &format!("[modes]\nweight_shape = 0.0\nweight_amplitude = 1.0\n{targets}");
    let dir = std::env::temp_dir().join(format!("carvib-amplitude-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let f = dir.join("update.toml");
    std::fs::write(&f, &text).unwrap();

    // Without the rig's input the amplitudes cannot be compared: a clear error.
    let spec = UpdateSpec::load(&f).unwrap();
    let e = update(&spec, vec![])
        .expect_err("no input: refused")
        .to_string();
    assert!(e.contains("`amplitude`") && e.contains("rig"), "{e}");

    let mut spec = spec;
    spec.amplitude_input = Some(input);

    // The analytic amplitude rows (the FRF at the moving damped natural frequency, from the
    // mode's eigenvalue derivative and ∂Z = K' − ω²M' + iωC') equal central differences of
    // the whole model.
    // With two stiffnesses too, which move the modes' frequencies (the ∂ω term).
    let f2 = dir.join("update_k.toml");
    std::fs::write(
        &f2,
        text.replacen(
            "[modes]\n",
            "[[parameter]]\nselect = \"joints.F.dofs[1].stiffness\"\n[[parameter]]\nselect = [\"joints.engine_mount_right.dofs[0].stiffness\", \"springs.engine_mount_left_z.stiffness\"]\n[modes]\n",
            1,
        ),
    )
    .unwrap();
    let mut spec_k = UpdateSpec::load(&f2).unwrap();
    spec_k.amplitude_input = spec.amplitude_input.clone();
    let c = check_jacobian(&spec_k, &[], &[0.1, -0.1, 0.05, -0.05, 0.08]).unwrap();
    assert!(c.analytic_columns.iter().all(|&a| a));
    for col in 0..c.params.len() {
        let scale = c.differences.column(col).amax();
        let mut worst = (0.0, 0);
        for i in 0..c.rows.len() {
            let e = (c.analytic[(i, col)] - c.differences[(i, col)]).abs() / scale;
            if e > worst.0 {
                worst = (e, i);
            }
        }
        eprintln!(
            "{}: largest difference {:.2e} of the column's largest entry {scale:.3e} ({})",
            c.params[col], worst.0, c.rows[worst.1]
        );
        assert!(worst.0 < 1e-4, "{}: {}", c.params[col], worst.0);
    }
    let r = update(&spec, vec![]).unwrap();
    eprintln!(
        "{} amplitude targets; {}; {} iterations, {} evaluations ({}), cost {:.3e} -> {:.3e}",
        count,
        r.status,
        r.iterations,
        r.evaluations,
        r.jacobian_text(),
        r.cost_before,
        r.cost_after
    );
    for w in &r.warnings {
        eprintln!("  {w}");
    }
    for (p, t) in r.parameters.iter().zip(TRUTH) {
        let err = p.updated / (p.start * t) - 1.0;
        eprintln!(
            "{}: {:+.3} % (truth {:+.1} %), error {err:.1e}",
            p.name,
            p.change_percent,
            100.0 * (t - 1.0)
        );
        assert!(err.abs() < 1e-4, "{}: {err}", p.name);
    }
    assert_eq!(r.status, "Converged", "{:?}", r.warnings);
    // Every amplitude is met at the end; at the start the damping put them off.
    let amps: Vec<_> = r.mode_targets.iter().flat_map(|t| &t.amplitudes).collect();
    assert_eq!(amps.len(), count);
    let db = |h: Option<f64>, t: f64| (20.0 * (h.unwrap() / t).log10()).abs();
    let worst_before = amps
        .iter()
        .map(|a| db(a.before, a.target))
        .fold(0.0, f64::max);
    let worst_after = amps
        .iter()
        .map(|a| db(a.after, a.target))
        .fold(0.0, f64::max);
    eprintln!(
        "largest amplitude difference: {worst_before:.2} dB before, {worst_after:.1e} dB after"
    );
    assert!(worst_before > 1.0 && worst_after < 1e-3);
    assert!(r.to_markdown().contains("| amplitude") || r.to_markdown().contains("Amplitudes"));
}
