//! `carvib update <update.toml>`: fit scene parameters to measured modes and/or FRFs
//! (docs/updating.md). Writes the updated scene, report.md, update.json and plots.
use anyhow::{bail, Context, Result};
use carvib_update::{update, FrfTarget, UpdateSpec};
use clap::Args;
use std::path::PathBuf;

#[derive(Args)]
pub struct UpdateArgs {
    /// The update file (scene, parameters, targets, weights).
    pub file: PathBuf,
    /// Output directory (default: recordings/update_<file stem>/).
    #[arg(long)]
    pub out: Option<PathBuf>,
}

pub fn run(a: UpdateArgs) -> Result<()> {
    let spec = UpdateSpec::load(&a.file)?;
    let frfs = read_frf_targets(&spec)?;
    let r = update(&spec, frfs)?;
    let out = a.out.clone().unwrap_or_else(|| {
        let stem = a
            .file
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_else(|| "update".into());
        PathBuf::from("recordings").join(format!("update_{stem}"))
    });
    let files = r.write(&out, &spec.scene)?;
    println!(
        "{} iterations, {} model evaluations, {:.2} s ({}); cost {:.4e} -> {:.4e}",
        r.iterations, r.evaluations, r.wall_s, r.termination, r.cost_before, r.cost_after
    );
    println!(
        "{:<60} {:>14} {:>14} {:>9}",
        "parameter", "start", "updated", "change"
    );
    for p in &r.parameters {
        println!(
            "{:<60} {:>14.6e} {:>14.6e} {:>+8.2}%{}",
            p.name,
            p.start,
            p.updated,
            p.change_percent,
            if p.at_bound { " at bound" } else { "" }
        );
    }
    for w in &r.warnings {
        println!("warning: {w}");
    }
    for f in files {
        println!("wrote {}", f.display());
    }
    Ok(())
}

/// The `[[frf]]` targets read as `carvib compare` reads them, in the model's units, with
/// the linear input of the scenario's rig.
pub fn read_frf_targets(spec: &UpdateSpec) -> Result<Vec<FrfTarget>> {
    if spec.frfs.is_empty() {
        return Ok(Vec::new());
    }
    let sc = carvib_model::load_scenario(&spec.scene)?;
    let rig = carvib_rig::build_rig(
        &sc,
        &carvib_rig::RigOptions {
            threads: 1,
            ..Default::default()
        },
    )
    .with_context(|| format!("{}: the rig of the FRF targets", spec.scene.display()))?;
    let input = rig.linear_input().with_context(|| {
        format!(
            "{}: FRF targets need a scenario whose rig has a linear input (a shaker or a sine four-post)",
            spec.scene.display()
        )
    })?;
    let mut out = Vec::new();
    for f in &spec.frfs {
        let at = || format!("{}:{}: frf", spec.file.display(), f.line);
        let map = match &f.map {
            Some(m) => Some(carvib_rig::ChannelMap::load(m).with_context(at)?),
            None => None,
        };
        let m = carvib_rig::read_measured(&f.file, map.as_ref()).with_context(at)?;
        let set = carvib_rig::convert_units(m.frf, input.unit()).with_context(at)?;
        if set.channels.is_empty() {
            bail!("{}: no channel", at());
        }
        out.push(FrfTarget {
            name: f.file.display().to_string(),
            measured: set,
            input: input.clone(),
            band: f.band,
            weight: f.weight,
        });
    }
    Ok(out)
}
