//! `carvib modes`: linear modal analysis about the static equilibrium.
use anyhow::Context;
use carvib_mech::linear::FrictionMode;
use carvib_mech::Mechanism;
use clap::Args;

#[derive(Args)]
pub struct ModesArgs {
    /// Model or scenario file (TOML).
    pub scene: std::path::PathBuf,
    /// Print one JSON object instead of a table.
    #[arg(long)]
    pub json: bool,
    /// Treat dry-friction DOFs as sliding (free) instead of stuck (locked).
    #[arg(long)]
    pub sliding: bool,
    /// Print the mode shape at the sensors in the table.
    #[arg(long)]
    pub shapes: bool,
}

pub fn run(a: ModesArgs) -> anyhow::Result<()> {
    let model = carvib_model::load_model(&a.scene)?;
    let mech = Mechanism::new(&model)
        .with_context(|| format!("{}: cannot assemble the model", a.scene.display()))?;
    let friction = if a.sliding {
        FrictionMode::Sliding
    } else {
        FrictionMode::Stuck
    };
    let lin = mech.linearize(friction);
    let modes = mech
        .try_modes(&lin)
        .with_context(|| format!("{}: modal analysis", a.scene.display()))?;
    // Static equilibrium as derived (the design position under gravity).
    let residual = mech.static_residual().amax();
    let tyres: Vec<serde_json::Value> = mech
        .tyres
        .iter()
        .map(|t| {
            serde_json::json!({
                "name": t.name,
                "fz_n": t.static_load.0,
                "fx_n": t.static_load.1,
                "fy_n": t.static_load.2,
                "deflection_m": t.model.static_deflection(t.static_load.0),
                "road_height_m": t.road_height,
            })
        })
        .collect();
    if a.json {
        let out = serde_json::json!({
            "model": model.name,
            "scene": a.scene.display().to_string(),
            "friction": friction,
            "dofs": lin.kept.len(),
            "statics": { "residual_generalized_force": residual, "tyres": tyres },
            "modes": modes,
        });
        println!("{}", serde_json::to_string_pretty(&out)?);
        return Ok(());
    }
    println!(
        "{}: {} DOF ({} friction DOFs {})",
        model.name,
        lin.kept.len(),
        mech.dofs.iter().filter(|d| d.friction.is_some()).count(),
        match friction {
            FrictionMode::Stuck => "stuck",
            FrictionMode::Sliding => "sliding",
        }
    );
    println!(
        "static equilibrium at the design position: residual generalised force {residual:.2e}"
    );
    for t in &mech.tyres {
        println!(
            "  tyre {:<4} Fz {:8.1} N  deflection {:6.2} mm  road at z = {:+.4} m",
            t.name,
            t.static_load.0,
            1e3 * t.model.static_deflection(t.static_load.0),
            t.road_height
        );
    }
    println!(
        "{:>4} {:>10} {:>9}  {:<24} {:<44} strain energy",
        "mode", "f [Hz]", "zeta [%]", "label", "kinetic energy"
    );
    for (i, m) in modes.iter().enumerate() {
        let e: Vec<String> = m
            .energy
            .iter()
            .take(3)
            .filter(|e| e.share > 0.05)
            .map(|e| format!("{} {:.0}%", e.body, 100.0 * e.share))
            .collect();
        let se: Vec<String> = m
            .strain_energy
            .iter()
            .take(2)
            .filter(|e| e.share > 0.05)
            .map(|e| format!("{} {:.0}%", e.element, 100.0 * e.share))
            .collect();
        println!(
            "{:>4} {:>10.3} {:>9.3}  {:<24} {:<44} {}{}",
            i + 1,
            m.frequency_hz,
            100.0 * m.damping_ratio,
            m.label,
            e.join(", "),
            se.join(", "),
            if m.overdamped { " (overdamped)" } else { "" }
        );
        if a.shapes {
            for s in &m.sensors {
                println!("{:>26} {:>8.4} {:>8.4}", s.name, s.re, s.im);
            }
        }
    }
    Ok(())
}
