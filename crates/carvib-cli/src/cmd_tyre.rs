//! `carvib tyre <file.tir>`: key data of a tyre property file, Magic Formula forces at a
//! given operating point, and characteristic curves as SVG and PNG.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use carvib_tyre::report::{plot_files, PointRequest, TyreReport};
use carvib_tyre::TyreModel;

#[derive(clap::Args, Debug, Clone)]
pub struct TyreArgs {
    /// Tyre property file (.tir: MF 5.2, PAC2002, MF 6.1/6.2).
    pub file: PathBuf,
    /// Vertical load [N] (default: FNOMIN of the file).
    #[arg(long, allow_hyphen_values = true)]
    pub fz: Option<f64>,
    /// Longitudinal slip [-].
    #[arg(long, default_value_t = 0.0, allow_hyphen_values = true)]
    pub kappa: f64,
    /// Slip angle [rad] (ISO sign: tan α = Vy/|Vx|), or [deg] with --degrees.
    #[arg(long, default_value_t = 0.0, allow_hyphen_values = true)]
    pub alpha: f64,
    /// Inclination (camber) angle [rad], or [deg] with --degrees.
    #[arg(long, default_value_t = 0.0, allow_hyphen_values = true)]
    pub gamma: f64,
    /// Forward speed [m/s] (rolling resistance only; default: LONGVL of the file).
    #[arg(long, allow_hyphen_values = true)]
    pub vx: Option<f64>,
    /// Inflation pressure [Pa] (default: INFLPRES of the file).
    #[arg(long)]
    pub pressure: Option<f64>,
    /// --alpha and --gamma are in degrees.
    #[arg(long)]
    pub degrees: bool,
    /// Print one JSON object instead of text.
    #[arg(long)]
    pub json: bool,
    /// List every warning (all defaulted keys, unknown keys, notes).
    #[arg(long)]
    pub all_warnings: bool,
    /// Write Fx(κ), Fy(α), Mz(α) families for several loads as SVG and PNG into DIR.
    #[arg(long, value_name = "DIR")]
    pub plot: Option<PathBuf>,
    /// Replace the plots of an earlier `--plot` into the same folder.
    #[arg(long, requires = "plot")]
    pub overwrite: bool,
    /// Inputs outside the validity ranges of the file (FZMIN/FZMAX, KPUMIN/KPUMAX,
    /// ALPMIN/ALPMAX, CAMMIN/CAMMAX, PRESMIN/PRESMAX) are errors, not warnings.
    #[arg(long)]
    pub strict: bool,
}

pub fn run(a: TyreArgs) -> Result<()> {
    let request = PointRequest {
        fz: a.fz,
        kappa: a.kappa,
        alpha: a.alpha,
        gamma: a.gamma,
        vx: a.vx,
        pressure: a.pressure,
        degrees: a.degrees,
        strict: a.strict,
    };
    let e = TyreReport::evaluate(&a.file, &request)?;
    // The plots' folder as one unit (carvib_record::output): staged, renamed together.
    let plots = match &a.plot {
        Some(dir) => {
            let set = carvib_record::output::OutputSet::open(dir, a.overwrite)?;
            let files = plot_files();
            set.refuse_existing(&files.iter().map(String::as_str).collect::<Vec<_>>())?;
            carvib_record::output::fault_point("analysis");
            write_plots(&e.tyre, set.stage()).map_err(|e| crate::cmd_frf::no_space(e, &set))?;
            set.commit(Some(&[]))?
        }
        None => Vec::new(),
    };
    if a.json {
        println!("{}", serde_json::to_string(&e.json(&plots))?);
    } else {
        print!("{}", e.text(a.all_warnings, &plots));
    }
    Ok(())
}

/// Fx(κ), Fy(α) and Mz(α) for 0.5, 1, 1.5 and 2 × FNOMIN (carvib_tyre's characteristic
/// curves) as `fx_kappa`, `fy_alpha`, `mz_alpha` .svg and .png in `dir`.
fn write_plots(tyre: &TyreModel, dir: &Path) -> Result<Vec<PathBuf>> {
    let name = tyre.name().rsplit('/').next().unwrap_or("");
    let mut written = Vec::new();
    for f in tyre.characteristic_curves() {
        let plot = carvib_plot::LinePlot {
            title: format!("{} - {name}", f.title),
            x_label: f.x_label.into(),
            y_label: f.y_label.into(),
            curves: f.curves,
        };
        for ext in ["svg", "png"] {
            let p = dir.join(format!("{}.{ext}", f.stem));
            carvib_plot::plot_lines(&p, &plot)
                .with_context(|| format!("writing {}", p.display()))?;
            written.push(p);
        }
    }
    Ok(written)
}
