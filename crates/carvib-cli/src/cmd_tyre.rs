//! `carvib tyre <file.tir>`: key data of a tyre property file, Magic Formula forces at a
//! given operating point, and characteristic curves as SVG and PNG.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use carvib_tyre::{OperatingPoint, Quantity, RangeViolation, TyreModel, Warning, WarningKind};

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

/// The command-line flag of a quantity.
fn flag(q: Quantity) -> &'static str {
    match q {
        Quantity::Fz => "--fz",
        Quantity::Kappa => "--kappa",
        Quantity::Alpha => "--alpha",
        Quantity::Gamma => "--gamma",
        Quantity::Pressure => "--pressure",
    }
}

/// A range violation phrased for the command line: which flag (or file default) it is.
fn describe(v: &RangeViolation, a: &TyreArgs) -> String {
    let q = v.quantity;
    let given = match q {
        Quantity::Fz => a.fz.is_some(),
        Quantity::Pressure => a.pressure.is_some(),
        _ => true,
    };
    let source = match (given, q) {
        (false, Quantity::Fz) => format!("Fz = {} (FNOMIN of the file)", q.with_unit(v.value)),
        (false, _) => format!("pressure {} (INFLPRES of the file)", q.with_unit(v.value)),
        (true, Quantity::Alpha | Quantity::Gamma) if a.degrees => format!(
            "{} {} deg ({})",
            flag(q),
            (v.value.to_degrees() * 1e6).round() / 1e6,
            q.with_unit(v.value)
        ),
        (true, _) => format!("{} {}", flag(q), q.with_unit(v.value)),
    };
    format!(
        "{source} is {}: outside the {}range of the file's data",
        v.reason(),
        if v.is_unusable() { "usable " } else { "" }
    )
}

/// The tyre read and evaluated at the operating point of the flags (checked against the
/// file's validity ranges and for finite results).
struct Evaluated {
    tyre: TyreModel,
    warnings: Vec<Warning>,
    fz: f64,
    alpha: f64,
    gamma: f64,
    vx: f64,
    violations: Vec<RangeViolation>,
    /// The violations phrased for the command line.
    range_msgs: Vec<String>,
    out: carvib_tyre::MfOutput,
    rho: f64,
    lin: carvib_tyre::CarcassLinear,
    rho_op: f64,
    long_src: carvib_tyre::StructuralSource,
    lat_src: carvib_tyre::StructuralSource,
}

pub fn run(a: TyreArgs) -> Result<()> {
    let e = evaluate(&a)?;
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
        print_json(&a, &e, &plots)
    } else {
        print_text(&a, &e, &plots);
        Ok(())
    }
}

fn evaluate(a: &TyreArgs) -> Result<Evaluated> {
    // NaN and infinite inputs are errors whatever the file says.
    for (name, v) in [
        ("--fz", a.fz),
        ("--kappa", Some(a.kappa)),
        ("--alpha", Some(a.alpha)),
        ("--gamma", Some(a.gamma)),
        ("--vx", a.vx),
        ("--pressure", a.pressure),
    ] {
        if let Some(v) = v {
            anyhow::ensure!(v.is_finite(), "{name} must be a finite number, got {v}");
        }
    }
    if let Some(fz) = a.fz {
        anyhow::ensure!(fz >= 0.0, "--fz must be >= 0 N, got {fz}");
    }
    if let Some(p) = a.pressure {
        anyhow::ensure!(p > 0.0, "--pressure must be > 0 Pa, got {p}");
    }
    let (mut tyre, warnings) =
        TyreModel::from_tir_file(&a.file).context("reading the tyre property file")?; // the error names the file
    if let Some(p) = a.pressure {
        tyre = tyre.with_pressure(p);
    }
    let fz = a.fz.unwrap_or(tyre.nominal_load());
    let deg = if a.degrees {
        std::f64::consts::PI / 180.0
    } else {
        1.0
    };
    let alpha = a.alpha * deg;
    let gamma = a.gamma * deg;
    let vx = a.vx.unwrap_or(tyre.coeffs().LONGVL);
    // The file's own validity ranges: warnings, or errors with --strict.
    let violations = tyre.check_operating_point(&OperatingPoint {
        fz,
        kappa: a.kappa,
        alpha,
        gamma,
        pressure: a.pressure,
    });
    let range_msgs: Vec<String> = violations.iter().map(|v| describe(v, a)).collect();
    // Where the file's data are unusable (a negative carcass stiffness, ...): always refused.
    let unusable: Vec<&String> = violations
        .iter()
        .zip(&range_msgs)
        .filter(|(v, _)| v.is_unusable())
        .map(|(_, m)| m)
        .collect();
    if let Some(m) = unusable.first() {
        anyhow::bail!("{m}: refused ({})", a.file.display());
    }
    if a.strict && !range_msgs.is_empty() {
        anyhow::bail!(
            "{} input{} outside the validity ranges of {} (--strict):\n  {}",
            range_msgs.len(),
            if range_msgs.len() > 1 { "s" } else { "" },
            a.file.display(),
            range_msgs.join("\n  ")
        );
    }
    let r = tyre.evaluate_point(fz, a.kappa, alpha, gamma, vx);
    // Far outside the data (--fz 1e300, --kappa 1e300, --vx 1e300) the Magic Formula
    // overflows: refuse, naming the inputs, instead of printing NaN.
    let bad = r.not_finite();
    if !bad.is_empty() {
        let why = if range_msgs.is_empty() {
            "the inputs are far outside any tyre's operating range".to_string()
        } else {
            range_msgs.join("; ")
        };
        anyhow::bail!(
            "{}: the tyre model is not finite at this operating point ({}): {why}",
            a.file.display(),
            bad.join(", ")
        );
    }

    Ok(Evaluated {
        tyre,
        warnings,
        fz,
        alpha,
        gamma,
        vx,
        violations,
        range_msgs,
        out: r.out,
        rho: r.rho,
        lin: r.lin,
        rho_op: r.rho_op,
        long_src: r.long_src,
        lat_src: r.lat_src,
    })
}

/// One JSON object: the file's data, the results at the operating point, the plots.
fn print_json(a: &TyreArgs, e: &Evaluated, plots: &[PathBuf]) -> Result<()> {
    let Evaluated {
        tyre,
        warnings,
        violations,
        range_msgs,
        out,
        lin,
        long_src,
        lat_src,
        ..
    } = e;
    let (fz, alpha, gamma, vx, rho, rho_op) = (e.fz, e.alpha, e.gamma, e.vx, e.rho, e.rho_op);
    let v = serde_json::json!({
        "file": a.file.display().to_string(),
        "version": tyre.version(),
        "unloaded_radius": tyre.unloaded_radius(),
        "width": tyre.width(),
        "rim_radius": tyre.rim_radius(),
        "fnomin": tyre.nominal_load(),
        "pressure": tyre.file_pressure().map(|p| p.0),
        "pressure_source": tyre.file_pressure().map(|p| p.1),
        "deflection_at_input": rho_op,
        "load_curves": {
            "deflection_load_curve": tyre.load_curves().0,
            "bottoming_curve": tyre.load_curves().1,
        },
        "usable_load_band": tyre.usable_load_band(),
        "vertical_stiffness_nominal": tyre.nominal_vertical_stiffness(),
        "vertical_damping": tyre.vertical_damping(),
        "static_deflection": rho,
        "loaded_radius": tyre.loaded_radius(rho),
        "effective_rolling_radius": tyre.effective_rolling_radius(rho, 0.0),
        "standstill": lin,
        "relaxation_length_long": tyre.sigma_kappa(fz),
        "relaxation_length_lat": tyre.sigma_alpha(fz, gamma),
        "structural_source": [long_src, lat_src],
        "defaulted_keys": tyre.defaulted_keys(),
        "warnings": warnings,
        "validity_ranges": tyre.validity_ranges(),
        "range_violations": violations
            .iter()
            .zip(range_msgs)
            .map(|(v, m)| serde_json::json!({"violation": v, "message": m}))
            .collect::<Vec<_>>(),
        "input": {"fz": fz, "kappa": a.kappa, "alpha": alpha, "gamma": gamma, "vx": vx},
        "output": out,
        "plots": plots.iter().map(|p| p.display().to_string()).collect::<Vec<_>>(),
    });
    println!("{}", serde_json::to_string(&v)?);
    Ok(())
}

/// The text summary: the file's data, then the operating point.
fn print_text(a: &TyreArgs, e: &Evaluated, plots: &[PathBuf]) {
    let Evaluated {
        tyre,
        warnings,
        range_msgs,
        ..
    } = e;
    println!("tyre           {}", a.file.display());
    println!(
        "equations      {}{}",
        tyre.version().label(),
        if tyre.version() == carvib_tyre::MfVersion::Mf62 {
            " (MF 6.1 force equations + MF 6.2 vertical force and Mx terms; turn slip and MF-Swift not evaluated)"
        } else {
            ""
        }
    );
    println!(
        "radius         R0 {:.4} m, rim {:.4} m, width {:.3} m",
        tyre.unloaded_radius(),
        tyre.rim_radius(),
        tyre.width()
    );
    match tyre.file_pressure() {
        Some((p, key)) => println!(
            "nominal load   Fz0 {:.0} N, pressure {:.0} Pa{}",
            tyre.nominal_load(),
            p,
            if tyre.version().is_mf6() {
                if key == "INFLPRES" || a.pressure.is_some() {
                    String::new()
                } else {
                    format!(" ({key})")
                }
            } else {
                format!(
                    " ({key}; not used by the {} equations)",
                    tyre.version().label()
                )
            }
        ),
        None => println!(
            "nominal load   Fz0 {:.0} N (the file gives no inflation pressure)",
            tyre.nominal_load()
        ),
    }
    let (dc, bc) = tyre.load_curves();
    if let Some(dc) = dc {
        println!(
            "vertical curve [DEFLECTION_LOAD_CURVE] ({} points, line {}) used instead of Cz; statics and modes on its local slope",
            dc.len(),
            dc.line
        );
    }
    if let Some(bc) = bc {
        println!(
            "bottoming      [BOTTOMING_CURVE] ({} points, line {}) used for the rim force",
            bc.len(),
            bc.line
        );
    }
    if let (lo, Some(hi)) = tyre.usable_load_band() {
        println!(
            "usable loads   {:.0} to {:.0} N (the file's data fail beyond; see the warnings)",
            lo.unwrap_or(0.0),
            hi
        );
    }
    println!(
        "vertical       Cz {:.0} N/m at Fz0, damping {:.1} Ns/m",
        tyre.nominal_vertical_stiffness(),
        tyre.vertical_damping()
    );
    print_operating_point(a, e);
    for m in range_msgs {
        println!("warning        {m}");
    }
    let defaulted = tyre.defaulted_keys();
    if defaulted.is_empty() {
        println!("defaulted keys none");
    } else {
        println!("defaulted keys {} (MF defaults used):", defaulted.len());
        for d in defaulted {
            println!("  {d}");
        }
    }
    let shown: Vec<&Warning> = warnings
        .iter()
        .filter(|w| a.all_warnings || w.kind != WarningKind::Defaulted)
        .collect();
    for w in shown {
        println!("warning        {w}");
    }
    for p in plots {
        println!("wrote          {}", p.display());
    }
}

/// The text summary at the operating point: deflection, carcass, relaxation, cam road,
/// rigid ring, slip stiffnesses and forces.
fn print_operating_point(a: &TyreArgs, e: &Evaluated) {
    let Evaluated {
        tyre,
        out,
        lin,
        long_src,
        lat_src,
        ..
    } = e;
    let (fz, alpha, gamma, vx, rho, rho_op) = (e.fz, e.alpha, e.gamma, e.vx, e.rho, e.rho_op);
    println!(
        "at Fz {:.0} N   deflection {:.2} mm, loaded radius {:.4} m, Re {:.4} m, kz {:.0} N/m",
        fz,
        rho * 1e3,
        tyre.loaded_radius(rho),
        tyre.effective_rolling_radius(rho, 0.0),
        lin.kz
    );
    if tyre.version() == carvib_tyre::MfVersion::Mf62
        && (gamma != 0.0 || out.fx != 0.0 || out.fy != 0.0)
    {
        println!(
            "MF 6.2 Fz      deflection {:.2} mm at this gamma, Fx, Fy and vx (loaded radius {:.4} m)",
            rho_op * 1e3,
            tyre.loaded_radius(rho_op)
        );
    }
    println!(
        "carcass        kx {:.0} N/m ({:?}), ky {:.0} N/m ({:?}), cx {:.0}, cy {:.0} Ns/m",
        lin.kx, long_src, lin.ky, lat_src, lin.cx, lin.cy
    );
    println!(
        "relaxation     sigma_kappa {:.3} m, sigma_alpha {:.3} m",
        tyre.sigma_kappa(fz),
        tyre.sigma_alpha(fz, gamma)
    );
    // What the drive's options would use: the tandem cams and the rigid ring.
    let foot = 2.0 * (tyre.unloaded_radius() * rho).sqrt();
    let cam = tyre.tandem_cam(foot);
    println!(
        "cam road       a_e {:.3} m, b_e {:.3} m, c_e {:.2}, l_s {:.3} m at this load ({} of 4 ELLIPS_* factors from the file; drive.enveloping = \"cam\")",
        cam.half_length, cam.half_height, cam.order, cam.shift, cam.from_file
    );
    match carvib_tyre::RingParameters::from_model(&tyre) {
        Ok(r) => {
            let (ft, fr) = r.free_frequencies();
            println!(
                "rigid ring     belt {:.2} kg, Iyy {:.3} kg m2, {:.1} Hz fore-aft/vertical, {:.1} Hz wind-up (rim fixed){} (drive.tyre_model = \"rigid_ring\")",
                r.mass,
                r.iyy,
                ft,
                fr,
                if r.defaulted.is_empty() {
                    String::new()
                } else {
                    format!("; defaults for {}", r.defaulted.join(", "))
                }
            );
        }
        Err(e) => println!("rigid ring     not available: {e}"),
    }
    println!(
        "slip stiffness Kxk {:.0} N, Kya {:.0} N/rad ({:.1} Fz/rad), mu_x {:.3}, mu_y {:.3}",
        out.kxk,
        out.kya,
        out.kya.abs() / fz.max(1e-9),
        out.mux,
        out.muy
    );
    println!(
        "forces at      kappa {} alpha {:.5} rad gamma {:.5} rad vx {} m/s",
        a.kappa, alpha, gamma, vx
    );
    println!(
        "               Fx {:.1} N  Fy {:.1} N  Mz {:.2} Nm  Mx {:.2} Nm  My {:.2} Nm",
        out.fx, out.fy, out.mz, out.mx, out.my
    );
}

/// The files `--plot` writes: each characteristic curve family as SVG and PNG.
fn plot_files() -> Vec<String> {
    carvib_tyre::CURVE_STEMS
        .iter()
        .flat_map(|s| [format!("{s}.svg"), format!("{s}.png")])
        .collect()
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
