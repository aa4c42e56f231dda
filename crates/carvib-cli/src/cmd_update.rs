//! `carvib update <update.toml>`: fit scene parameters to measured modes and/or FRFs
//! (docs/updating.md). Writes the updated scene, report.md, update.json and plots.
use anyhow::{bail, Context, Result};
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
    let r = update_with_progress(&spec, frfs, &|p| {
        eprintln!(
            "iteration {:>3}: cost {:.4e}, {} model evaluations; largest residual {:+.3} ({})",
            p.iteration, p.cost, p.evaluations, p.worst.1, p.worst.0
        )
    })?;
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
    println!("{}", r.status);
    println!(
        "{} iterations, {} model evaluations ({}), {:.2} s ({}); cost {:.4e} -> {:.4e}",
        r.iterations,
        r.evaluations,
        r.jacobian_text(),
        r.wall_s,
        r.termination,
        r.cost_before,
        r.cost_after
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
        if w.serious {
            println!("warning: {}", w.message);
        } else {
            println!("note: {}", w.message);
        }
    }
    for g in &r.suggestions {
        println!(
            "suggestion: freeing `{}` ({:+.1} %) would reduce the targets' cost {:.4e} -> {:.4e} (linear prediction)",
            g.selector, g.change_percent, g.cost_now, g.cost_predicted
        );
    }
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
    let mut said = Vec::new();
    for t in targets {
        for c in &t.measured.channels {
            let Some(s) = sim.channels.iter().find(|s| s.name == c.name) else {
                println!("verify: {} is not a channel of the run", c.name);
                continue;
            };
            // RMS dB difference on the target's lines in band (run interpolated linearly).
            let mut sq = 0.0;
            let mut k = 0;
            for (i, &f) in c.frequency_hz.iter().enumerate() {
                if f < t.band.0 || f > t.band.1 {
                    continue;
                }
                let j = s.frequency_hz.partition_point(|&x| x < f);
                if j == 0 || j >= s.frequency_hz.len() {
                    continue;
                }
                let w = (f - s.frequency_hz[j - 1]) / (s.frequency_hz[j] - s.frequency_hz[j - 1]);
                let m = |q: usize| s.re[q].hypot(s.im[q]);
                let ms = m(j - 1) * (1.0 - w) + m(j) * w;
                let mt = c.re[i].hypot(c.im[i]);
                if ms > 0.0 && mt > 0.0 {
                    sq += (20.0 * (ms / mt).log10()).powi(2);
                    k += 1;
                }
            }
            let p = plots.path(&format!("verify_{}.png", c.name));
            carvib_plot::plot_bode(
                &p,
                &[
                    carvib_plot::Series::from_channel(c).with_label("target"),
                    carvib_plot::Series::from_channel(s)
                        .with_label("updated model, time domain (carvib run)"),
                ],
                &carvib_plot::PlotOptions {
                    title: format!("{}: target against the updated model", c.name),
                    unit: c.unit.clone(),
                    f_range_hz: Some(t.band),
                    ..Default::default()
                },
            )?;
            said.push(format!(
                "verify: {:<24} RMS difference {:.2} dB on {k} lines; wrote {}",
                c.name,
                (sq / k.max(1) as f64).sqrt(),
                plots.final_path(&p).display()
            ));
        }
    }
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

/// The `[[frf]]` targets read as `carvib compare` reads them, in the model's units, with
/// the linear input of the scenario's rig.
pub fn read_frf_targets(spec: &UpdateSpec) -> Result<Vec<FrfTarget>> {
    if spec.frfs.is_empty() {
        return Ok(Vec::new());
    }
    let input = rig_input(spec, "FRF targets")?;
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
