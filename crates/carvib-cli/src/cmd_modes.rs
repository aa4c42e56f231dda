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
    let report = carvib_mech::modes_report::ModesReport {
        scene: &a.scene,
        mech: &mech,
        friction,
        lin: &lin,
        modes: &modes,
    };
    if a.json {
        println!("{}", serde_json::to_string_pretty(&report.json())?);
    } else {
        print!("{}", report.table(a.shapes));
    }
    Ok(())
}
