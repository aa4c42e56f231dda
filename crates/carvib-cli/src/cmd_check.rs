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

    let summary = carvib_rig::CheckSummary {
        file: &file,
        scenario: &sc,
        mech: &mech,
        rig: rig.as_deref(),
        lin: &lin,
        modes: &modes,
        road_warnings: &road_warnings,
    };
    print!("{}", summary.text());
    Ok(())
}
