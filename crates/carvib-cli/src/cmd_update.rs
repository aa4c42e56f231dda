//! `carvib update <update.toml>`: fit scene parameters to measured modes and/or FRFs
//! (docs/updating.md). Writes the updated scene, report.md, update.json and plots.
use anyhow::{Context, Result};
use carvib_record::output::{self, OutputSet};
use carvib_update::{update_with_progress, FrfTarget, UpdateSpec};
use clap::Args;
use std::path::{Path, PathBuf};

#[derive(Args)]
pub struct UpdateArgs {
    /// The update file (scene, parameters, targets, weights).
    pub file: PathBuf,
    /// Output directory (default: recordings/update_<file stem>/).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Then run the updated scenario's time-domain test (`carvib run`, into OUT/verify/) and
    /// plot its FRFs against the FRF targets.
    #[arg(long)]
    pub verify: bool,
    /// Write into an output directory that already has files (they are replaced).
    #[arg(long)]
    pub overwrite: bool,
}

pub fn run(a: UpdateArgs) -> Result<()> {
    let out = a.out.clone().unwrap_or_else(|| {
        let stem = a
            .file
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_else(|| "update".into());
        PathBuf::from("recordings").join(format!("update_{stem}"))
    });
    let mut spec = UpdateSpec::load(&a.file)?;
    // The folder is one unit (carvib_record::output): the updated scene, its report and
    // plots. Refused before the fit if it holds anything; staged, renamed at the end.
    let set = OutputSet::open(&out, a.overwrite)?;
    let earlier = set.existing_entries();
    set.refuse_existing(&earlier.iter().map(String::as_str).collect::<Vec<_>>())?;
    if spec.modes.iter().any(|t| !t.amplitude.is_empty()) {
        spec.amplitude_input = Some(rig_input(&spec, "amplitude targets")?);
    }
    let frfs = read_frf_targets(&spec)?;
    output::fault_point("analysis");
    let targets = frfs.clone();
    let r = update_with_progress(&spec, frfs, &|p| eprintln!("{}", p.line()))?;
    r.write(set.stage(), &spec.scene)
        .map_err(|e| crate::cmd_frf::no_space(e.into(), &set))?;
    // `verify/` is the update's (in its manifest: replaced by the next update, with or
    // without --verify); the verify run fills it after the commit, as a unit of its own
    // (`run`'s), from the updated scene at its final path.
    if a.verify {
        let v = set.path("verify");
        std::fs::create_dir(&v).map_err(|e| anyhow::anyhow!("{}: {e}", v.display()))?;
    }
    let files = set.commit(None)?;
    print!("{}", r.summary());
    for f in files {
        println!("wrote {}", f.display());
    }
    if a.verify {
        verify(&spec, &out, &targets)
            .context("verify (the update's files are written; the verify run is not)")?;
    }
    Ok(())
}

/// The updated scenario (the copy in `out`) through its time-domain test, and its FRFs
/// against the FRF targets: Bode overlays and the RMS dB difference per channel.
fn verify(spec: &UpdateSpec, out: &Path, targets: &[FrfTarget]) -> Result<()> {
    let name = spec
        .scene
        .file_name()
        .context("the scene has no file name")?;
    let scenario = out.join(name);
    let sc = carvib_model::load_scenario(&scenario)?;
    let dir = out.join("verify");
    println!(
        "verify: carvib run {} -> {}",
        scenario.display(),
        dir.display()
    );
    let o = carvib_rig::run_scenario(
        &sc,
        &dir,
        &carvib_rig::RunOptions {
            overwrite: true,
            ..Default::default()
        },
        &|_| {},
    )?;
    let sim = &o.analysis.frf;
    if targets.is_empty() {
        println!(
            "verify: no FRF targets; the run's report is {}",
            o.report_path.display()
        );
        return Ok(());
    }
    // The overlays join the run's files in verify/ together (staged, then renamed).
    let plots = OutputSet::open(&dir, true)?;
    let checked = carvib_update::verify::verify_frfs(targets, sim, plots.stage())?;
    let shown = |p: &Path| plots.final_path(p);
    let said: Vec<String> = checked.iter().map(|c| c.line(&shown)).collect();
    plots.commit(Some(&[]))?;
    for l in said {
        println!("{l}");
    }
    Ok(())
}

/// The linear input of the scenario's rig (FRF and amplitude targets).
fn rig_input(spec: &UpdateSpec, what: &str) -> Result<carvib_mech::frf::FrfInput> {
    let sc = carvib_model::load_scenario(&spec.scene)?;
    carvib_rig::linear_input(&sc).map_err(|e| {
        let context = match &e {
            carvib_rig::Error::NoLinearInput(_) => format!(
                "{}: {what} need a scenario whose rig has a linear input (a shaker or a sine four-post)",
                spec.scene.display()
            ),
            _ => format!("{}: the rig of the {what}", spec.scene.display()),
        };
        anyhow::Error::new(e).context(context)
    })
}

/// The `[[frf]]` targets, with the linear input of the scenario's rig (none: no rig built).
pub fn read_frf_targets(spec: &UpdateSpec) -> Result<Vec<FrfTarget>> {
    if spec.frfs.is_empty() {
        return Ok(Vec::new());
    }
    let input = rig_input(spec, "FRF targets")?;
    Ok(carvib_update::read_frf_targets(spec, &input)?)
}
