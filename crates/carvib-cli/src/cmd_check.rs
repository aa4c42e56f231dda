//! `carvib check`: everything a run does before simulating — load and validate the scene or
//! scenario, assemble the mechanism and derive its statics, build the rig (when there is
//! one) and the Rapier assembly, linear modes — then a one-screen summary. Any error exits
//! non-zero with the message.
use anyhow::{anyhow, Context, Result};
use carvib_mech::Mechanism;
use carvib_model::Rig;
use clap::Args;
use std::path::PathBuf;
use std::sync::Arc;

/// Check a scene or scenario before simulating it: validation, statics, rig, modes.
#[derive(Args)]
pub struct CheckArgs {
    /// Model or scenario file (TOML).
    pub scene: PathBuf,
}

/// Milliseconds or seconds, whichever reads better.
fn time(s: f64) -> String {
    if s < 0.1 {
        format!("{} ms", (s * 1e3 * 1e6).round() / 1e6)
    } else {
        format!("{} s", (s * 1e3).round() / 1e3)
    }
}

pub fn run(a: CheckArgs) -> Result<()> {
    let file = a.scene.display().to_string();
    let sc = carvib_model::load_scenario(&a.scene)?;
    let model = &sc.model;
    // A scenario (it names a model file) without a rig is what `run` refuses: so does
    // `check`. A model file on its own is checked as a model.
    if matches!(sc.rig, Rig::None) && model.source_texts.len() > 1 {
        return Err(anyhow!(
            "{file}: a scenario without a rig: `carvib run` needs a [shaker], [hydropuls], [four_post] or [drive] section (check the model file {} on its own to check only the model)",
            model.source.display()
        ));
    }
    let mech =
        Mechanism::new(model).with_context(|| format!("{file}: cannot assemble the model"))?;
    let rig = match sc.rig {
        Rig::None => None,
        _ => Some(
            carvib_rig::build_rig(&sc, &carvib_rig::RigOptions::default())
                .with_context(|| format!("{file}: cannot build the rig"))?,
        ),
    };
    // The road against the tyres' geometry, as `run` checks it before simulating.
    let road_warnings = carvib_rig::check_road_geometry(&sc, &mech).context(file.clone())?;
    let lin = mech.linearize(sc.analysis.friction);
    let modes = mech.try_modes(&lin).context(file.clone())?;
    let mech = Arc::new(mech);
    carvib_sim::Simulation::new(mech.clone())
        .with_context(|| format!("{file}: cannot assemble the simulation"))?;

    print_model(&file, &sc, &mech, rig.as_deref());
    print_modes(&sc, &lin, &modes, &road_warnings);
    Ok(())
}

/// The summary's first part: the model, the solver, the statics and the rig.
fn print_model(
    file: &str,
    sc: &carvib_model::Scenario,
    mech: &Mechanism,
    rig: Option<&dyn carvib_rig::Rig>,
) {
    let model = &sc.model;
    let sim = &model.simulation;
    let weight = model.total_mass() * model.gravity.norm();
    let residual = mech.static_residual().amax();
    let friction_dofs = mech.dofs.iter().filter(|d| d.friction.is_some()).count();
    let friction = friction_name(sc.analysis.friction);
    println!("{file}: ok — {}", sc.name);
    println!(
        "  model       {} ({}): {} bodies ({} massless), {:.1} kg; {} joints, {} DOF ({} with friction); {} springs; {} tyres; {} sensors",
        model.name,
        model.source.display(),
        model.bodies.len(),
        model.bodies.iter().filter(|b| b.massless).count(),
        model.total_mass(),
        model.joints.len(),
        mech.ndofs(),
        friction_dofs,
        model.springs.len(),
        model.tyres.len(),
        model.sensors.len()
    );
    let g = model.gravity;
    println!(
        "  solver      dt {}, {} substep{}, sensors at {} Hz (Nyquist {} Hz); gravity [{}, {}, {}] m/s²",
        time(sim.dt),
        sim.substeps,
        if sim.substeps == 1 { "" } else { "s" },
        sim.sample_rate,
        sim.sample_rate / 2.0,
        g.x,
        g.y,
        g.z
    );
    let tyres: Vec<String> = mech
        .tyres
        .iter()
        .map(|t| {
            format!(
                "{} {:.0} N / {:.1} mm",
                t.name,
                t.static_load.0,
                1e3 * t.model.static_deflection(t.static_load.0)
            )
        })
        .collect();
    println!(
        "  statics     residual {residual:.2e} ({:.1e} of the weight {weight:.0} N){}{}",
        residual / weight.max(1e-300),
        if tyres.is_empty() { "" } else { "; tyres " },
        tyres.join(", ")
    );
    match rig {
        None => {
            println!("  rig         none (a model file; a scenario adds the rig and the analysis)")
        }
        Some(r) => {
            let steps: usize = r.blocks().iter().map(|b| b.end - b.warm_start).sum();
            let d = r.declaration(&sc);
            println!("  rig         {}", d.description);
            println!(
                "  run         {:.1} s simulated in {} block{}: {} steps, {} samples per channel",
                d.duration_s,
                r.blocks().len(),
                if r.blocks().len() == 1 { "" } else { "s" },
                steps,
                (d.duration_s * sim.sample_rate).round()
            );
            let an = &sc.analysis;
            println!(
                "  analysis    {} Hz resolution, {} averages at {} % overlap, {:?} window, {:?}, band {}–{} Hz, friction {friction}",
                an.resolution_hz,
                an.averages,
                100.0 * an.overlap,
                an.window,
                an.estimator,
                an.band[0],
                an.band[1]
            );
        }
    }
}

fn friction_name(f: carvib_model::FrictionMode) -> &'static str {
    match f {
        carvib_model::FrictionMode::Stuck => "stuck",
        carvib_model::FrictionMode::Sliding => "sliding",
    }
}

/// The summary's second part: the modes (the first elastic ones), instabilities, road
/// warnings and the Nyquist note.
fn print_modes(
    sc: &carvib_model::Scenario,
    lin: &carvib_mech::linear::Linearization,
    modes: &[carvib_mech::linear::Mode],
    road_warnings: &[String],
) {
    let sim = &sc.model.simulation;
    let friction = friction_name(sc.analysis.friction);
    let scale = modes
        .iter()
        .map(|m| m.eigenvalue.norm())
        .fold(0.0, f64::max)
        .max(1.0);
    let top = modes.last().map(|m| m.frequency_hz).unwrap_or(0.0);
    let band = sc.analysis.band;
    let in_band = modes
        .iter()
        .filter(|m| m.frequency_hz >= band[0] && m.frequency_hz <= band[1])
        .count();
    println!(
        "  modes       {} DOF (friction {friction}): {} modes, {in_band} in {}–{} Hz, highest {top:.1} Hz (ω·dt = {:.2})",
        lin.kept.len(),
        modes.len(),
        band[0],
        band[1],
        2.0 * std::f64::consts::PI * top * sim.dt
    );
    let elastic: Vec<&carvib_mech::linear::Mode> = modes
        .iter()
        .filter(|m| m.frequency_hz >= band[0].max(0.1) && !m.overdamped)
        .collect();
    for m in elastic.iter().take(8) {
        println!(
            "    {:8.3} Hz  {:6.2} %  {}",
            m.frequency_hz,
            100.0 * m.damping_ratio,
            m.label
        );
    }
    if elastic.len() > 8 {
        println!(
            "    … and {} more up to {:.1} Hz (`carvib modes` lists them)",
            elastic.len() - 8,
            elastic.last().unwrap().frequency_hz
        );
    }
    let unstable: Vec<String> = modes
        .iter()
        .filter(|m| m.eigenvalue.re > 1e-6 * scale)
        .map(|m| {
            format!(
                "{:.3} Hz {} (Re λ = {:.3e} 1/s)",
                m.frequency_hz, m.label, m.eigenvalue.re
            )
        })
        .collect();
    if !unstable.is_empty() {
        println!(
            "  warning: the equilibrium is unstable along {} mode{}: {}",
            unstable.len(),
            if unstable.len() == 1 { "" } else { "s" },
            unstable.join("; ")
        );
    }
    for w in road_warnings {
        println!("  warning: {w}");
    }
    if top > sim.sample_rate / 2.0 {
        println!(
            "  note: modes above the Nyquist frequency {} Hz are simulated but not resolved in the recording",
            sim.sample_rate / 2.0
        );
    }
}
