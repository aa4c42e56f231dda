//! The report of `carvib tyre`: a property file read and evaluated at an operating point
//! (checked against the file's validity ranges), rendered as text or as one JSON object.
//! The inputs are named by their command-line flags (`--fz`, `--alpha`, ...), as the
//! messages say them.
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use crate::{
    CarcassLinear, MfOutput, MfVersion, OperatingPoint, Quantity, RangeViolation, RingParameters,
    StructuralSource, TyreError, TyreModel, Warning, WarningKind,
};

/// The operating point as the user gives it; `None` takes the file's value.
#[derive(Debug, Clone, Default)]
pub struct PointRequest {
    /// Vertical load [N] (default FNOMIN).
    pub fz: Option<f64>,
    /// Longitudinal slip [-].
    pub kappa: f64,
    /// Slip angle [rad], or [deg] with `degrees`.
    pub alpha: f64,
    /// Inclination angle [rad], or [deg] with `degrees`.
    pub gamma: f64,
    /// Forward speed [m/s] (default LONGVL).
    pub vx: Option<f64>,
    /// Inflation pressure [Pa] (default INFLPRES).
    pub pressure: Option<f64>,
    /// `alpha` and `gamma` are in degrees.
    pub degrees: bool,
    /// Inputs outside the file's validity ranges are errors, not warnings.
    pub strict: bool,
}

/// Why a tyre report could not be made.
#[derive(Debug, thiserror::Error)]
pub enum ReportError {
    #[error("{flag} must be a finite number, got {value}")]
    NotFinite { flag: &'static str, value: f64 },
    #[error("--fz must be >= 0 N, got {0}")]
    NegativeLoad(f64),
    #[error("--pressure must be > 0 Pa, got {0}")]
    NonPositivePressure(f64),
    #[error("reading the tyre property file")]
    Read(#[source] TyreError),
    /// The file's data are unusable at the input (a negative carcass stiffness, ...).
    #[error("{message}: refused ({})", file.display())]
    Unusable { message: String, file: PathBuf },
    /// `strict`: inputs outside the validity ranges.
    #[error("{} input{} outside the validity ranges of {} (--strict):\n  {}", messages.len(), if messages.len() > 1 { "s" } else { "" }, file.display(), messages.join("\n  "))]
    OutOfRange {
        messages: Vec<String>,
        file: PathBuf,
    },
    /// The Magic Formula overflows far outside the data (`--fz 1e300`).
    #[error("{}: the tyre model is not finite at this operating point ({}): {why}", file.display(), values.join(", "))]
    NotFiniteResult {
        file: PathBuf,
        values: Vec<String>,
        why: String,
    },
}

/// The tyre read and evaluated at the operating point of a [`PointRequest`].
#[derive(Debug, Clone)]
pub struct TyreReport {
    pub file: PathBuf,
    pub request: PointRequest,
    pub tyre: TyreModel,
    pub warnings: Vec<Warning>,
    /// The operating point in SI units, defaults filled in.
    pub fz: f64,
    pub alpha: f64,
    pub gamma: f64,
    pub vx: f64,
    pub violations: Vec<RangeViolation>,
    /// The violations phrased for the command line.
    pub range_msgs: Vec<String>,
    pub out: MfOutput,
    pub rho: f64,
    pub lin: CarcassLinear,
    pub rho_op: f64,
    pub long_src: StructuralSource,
    pub lat_src: StructuralSource,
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
fn describe(v: &RangeViolation, a: &PointRequest) -> String {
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

/// The inputs of `a` that no file accepts: NaN, infinite, a negative load or pressure.
fn check_inputs(a: &PointRequest) -> Result<(), ReportError> {
    for (flag, v) in [
        ("--fz", a.fz),
        ("--kappa", Some(a.kappa)),
        ("--alpha", Some(a.alpha)),
        ("--gamma", Some(a.gamma)),
        ("--vx", a.vx),
        ("--pressure", a.pressure),
    ] {
        if let Some(value) = v.filter(|v| !v.is_finite()) {
            return Err(ReportError::NotFinite { flag, value });
        }
    }
    if let Some(fz) = a.fz.filter(|fz| !(*fz >= 0.0)) {
        return Err(ReportError::NegativeLoad(fz));
    }
    if let Some(p) = a.pressure.filter(|p| !(*p > 0.0)) {
        return Err(ReportError::NonPositivePressure(p));
    }
    Ok(())
}

impl TyreReport {
    /// Read `file` and evaluate it at `a`: refused for unusable data, for out-of-range
    /// inputs with `a.strict`, and where the results are not finite.
    pub fn evaluate(file: &Path, a: &PointRequest) -> Result<TyreReport, ReportError> {
        check_inputs(a)?;
        let (mut tyre, warnings) = TyreModel::from_tir_file(file).map_err(ReportError::Read)?;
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
        let violations = tyre.check_operating_point(&OperatingPoint {
            fz,
            kappa: a.kappa,
            alpha,
            gamma,
            pressure: a.pressure,
        });
        let range_msgs: Vec<String> = violations.iter().map(|v| describe(v, a)).collect();
        // Where the file's data are unusable: always refused.
        if let Some((_, m)) = violations
            .iter()
            .zip(&range_msgs)
            .find(|(v, _)| v.is_unusable())
        {
            return Err(ReportError::Unusable {
                message: m.clone(),
                file: file.to_path_buf(),
            });
        }
        if a.strict && !range_msgs.is_empty() {
            return Err(ReportError::OutOfRange {
                messages: range_msgs,
                file: file.to_path_buf(),
            });
        }
        let r = tyre.evaluate_point(fz, a.kappa, alpha, gamma, vx);
        let bad = r.not_finite();
        if !bad.is_empty() {
            let why = if range_msgs.is_empty() {
                "the inputs are far outside any tyre's operating range".to_string()
            } else {
                range_msgs.join("; ")
            };
            return Err(ReportError::NotFiniteResult {
                file: file.to_path_buf(),
                values: bad,
                why,
            });
        }
        Ok(TyreReport {
            file: file.to_path_buf(),
            request: a.clone(),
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

    /// One JSON object: the file's data, the results at the operating point, the `plots`.
    pub fn json(&self, plots: &[PathBuf]) -> serde_json::Value {
        let (tyre, fz, gamma, rho) = (&self.tyre, self.fz, self.gamma, self.rho);
        serde_json::json!({
            "file": self.file.display().to_string(),
            "version": tyre.version(),
            "unloaded_radius": tyre.unloaded_radius(),
            "width": tyre.width(),
            "rim_radius": tyre.rim_radius(),
            "fnomin": tyre.nominal_load(),
            "pressure": tyre.file_pressure().map(|p| p.0),
            "pressure_source": tyre.file_pressure().map(|p| p.1),
            "deflection_at_input": self.rho_op,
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
            "standstill": self.lin,
            "relaxation_length_long": tyre.sigma_kappa(fz),
            "relaxation_length_lat": tyre.sigma_alpha(fz, gamma),
            "structural_source": [self.long_src, self.lat_src],
            "defaulted_keys": tyre.defaulted_keys(),
            "warnings": self.warnings,
            "validity_ranges": tyre.validity_ranges(),
            "range_violations": self.violations
                .iter()
                .zip(&self.range_msgs)
                .map(|(v, m)| serde_json::json!({"violation": v, "message": m}))
                .collect::<Vec<_>>(),
            "input": {"fz": fz, "kappa": self.request.kappa, "alpha": self.alpha, "gamma": gamma, "vx": self.vx},
            "output": self.out,
            "plots": plots.iter().map(|p| p.display().to_string()).collect::<Vec<_>>(),
        })
    }

    /// The text summary: the file's data, the operating point, the warnings (the
    /// defaulted-key ones only with `all_warnings`) and the `plots` written.
    pub fn text(&self, all_warnings: bool, plots: &[PathBuf]) -> String {
        let tyre = &self.tyre;
        let mut s = String::new();
        writeln!(s, "tyre           {}", self.file.display()).unwrap();
        writeln!(
            s,
            "equations      {}{}",
            tyre.version().label(),
            if tyre.version() == MfVersion::Mf62 {
                " (MF 6.1 force equations + MF 6.2 vertical force and Mx terms; turn slip and MF-Swift not evaluated)"
            } else {
                ""
            }
        )
        .unwrap();
        writeln!(
            s,
            "radius         R0 {:.4} m, rim {:.4} m, width {:.3} m",
            tyre.unloaded_radius(),
            tyre.rim_radius(),
            tyre.width()
        )
        .unwrap();
        match tyre.file_pressure() {
            Some((p, key)) => writeln!(
                s,
                "nominal load   Fz0 {:.0} N, pressure {:.0} Pa{}",
                tyre.nominal_load(),
                p,
                if tyre.version().is_mf6() {
                    if key == "INFLPRES" || self.request.pressure.is_some() {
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
            None => writeln!(
                s,
                "nominal load   Fz0 {:.0} N (the file gives no inflation pressure)",
                tyre.nominal_load()
            ),
        }
        .unwrap();
        let (dc, bc) = tyre.load_curves();
        if let Some(dc) = dc {
            writeln!(
                s,
                "vertical curve [DEFLECTION_LOAD_CURVE] ({} points, line {}) used instead of Cz; statics and modes on its local slope",
                dc.len(),
                dc.line
            )
            .unwrap();
        }
        if let Some(bc) = bc {
            writeln!(
                s,
                "bottoming      [BOTTOMING_CURVE] ({} points, line {}) used for the rim force",
                bc.len(),
                bc.line
            )
            .unwrap();
        }
        if let (lo, Some(hi)) = tyre.usable_load_band() {
            writeln!(
                s,
                "usable loads   {:.0} to {:.0} N (the file's data fail beyond; see the warnings)",
                lo.unwrap_or(0.0),
                hi
            )
            .unwrap();
        }
        writeln!(
            s,
            "vertical       Cz {:.0} N/m at Fz0, damping {:.1} Ns/m",
            tyre.nominal_vertical_stiffness(),
            tyre.vertical_damping()
        )
        .unwrap();
        s += &self.operating_point_text();
        for m in &self.range_msgs {
            writeln!(s, "warning        {m}").unwrap();
        }
        let defaulted = tyre.defaulted_keys();
        if defaulted.is_empty() {
            writeln!(s, "defaulted keys none").unwrap();
        } else {
            writeln!(s, "defaulted keys {} (MF defaults used):", defaulted.len()).unwrap();
            for d in defaulted {
                writeln!(s, "  {d}").unwrap();
            }
        }
        let shown = self
            .warnings
            .iter()
            .filter(|w| all_warnings || w.kind != WarningKind::Defaulted);
        for w in shown {
            writeln!(s, "warning        {w}").unwrap();
        }
        for p in plots {
            writeln!(s, "wrote          {}", p.display()).unwrap();
        }
        s
    }

    /// The text at the operating point: deflection, carcass, relaxation, cam road, rigid
    /// ring, slip stiffnesses and forces.
    fn operating_point_text(&self) -> String {
        let (tyre, out, lin) = (&self.tyre, &self.out, &self.lin);
        let (fz, alpha, gamma, vx, rho) = (self.fz, self.alpha, self.gamma, self.vx, self.rho);
        let mut s = String::new();
        writeln!(
            s,
            "at Fz {:.0} N   deflection {:.2} mm, loaded radius {:.4} m, Re {:.4} m, kz {:.0} N/m",
            fz,
            rho * 1e3,
            tyre.loaded_radius(rho),
            tyre.effective_rolling_radius(rho, 0.0),
            lin.kz
        )
        .unwrap();
        if tyre.version() == MfVersion::Mf62 && (gamma != 0.0 || out.fx != 0.0 || out.fy != 0.0) {
            writeln!(
                s,
                "MF 6.2 Fz      deflection {:.2} mm at this gamma, Fx, Fy and vx (loaded radius {:.4} m)",
                self.rho_op * 1e3,
                tyre.loaded_radius(self.rho_op)
            )
            .unwrap();
        }
        writeln!(
            s,
            "carcass        kx {:.0} N/m ({:?}), ky {:.0} N/m ({:?}), cx {:.0}, cy {:.0} Ns/m",
            lin.kx, self.long_src, lin.ky, self.lat_src, lin.cx, lin.cy
        )
        .unwrap();
        writeln!(
            s,
            "relaxation     sigma_kappa {:.3} m, sigma_alpha {:.3} m",
            tyre.sigma_kappa(fz),
            tyre.sigma_alpha(fz, gamma)
        )
        .unwrap();
        // What the drive's options would use: the tandem cams and the rigid ring.
        let foot = 2.0 * (tyre.unloaded_radius() * rho).sqrt();
        let cam = tyre.tandem_cam(foot);
        writeln!(
            s,
            "cam road       a_e {:.3} m, b_e {:.3} m, c_e {:.2}, l_s {:.3} m at this load ({} of 4 ELLIPS_* factors from the file; drive.enveloping = \"cam\")",
            cam.half_length, cam.half_height, cam.order, cam.shift, cam.from_file
        )
        .unwrap();
        match RingParameters::from_model(tyre) {
            Ok(r) => {
                let (ft, fr) = r.free_frequencies();
                writeln!(
                    s,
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
                )
                .unwrap();
            }
            Err(e) => writeln!(s, "rigid ring     not available: {e}").unwrap(),
        }
        writeln!(
            s,
            "slip stiffness Kxk {:.0} N, Kya {:.0} N/rad ({:.1} Fz/rad), mu_x {:.3}, mu_y {:.3}",
            out.kxk,
            out.kya,
            out.kya.abs() / fz.max(1e-9),
            out.mux,
            out.muy
        )
        .unwrap();
        writeln!(
            s,
            "forces at      kappa {} alpha {:.5} rad gamma {:.5} rad vx {} m/s",
            self.request.kappa, alpha, gamma, vx
        )
        .unwrap();
        writeln!(
            s,
            "               Fx {:.1} N  Fy {:.1} N  Mz {:.2} Nm  Mx {:.2} Nm  My {:.2} Nm",
            out.fx, out.fy, out.mz, out.mx, out.my
        )
        .unwrap();
        s
    }
}

/// The files a plot of the characteristic curves writes: each family as SVG and PNG.
pub fn plot_files() -> Vec<String> {
    crate::CURVE_STEMS
        .iter()
        .flat_map(|s| [format!("{s}.svg"), format!("{s}.png")])
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ours() -> PathBuf {
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenes/tyres/205_55R16.tir")
    }

    #[test]
    fn text_and_json_agree_with_the_model() {
        let a = PointRequest {
            fz: Some(4000.0),
            alpha: 2.0,
            degrees: true,
            ..Default::default()
        };
        let r = TyreReport::evaluate(&ours(), &a).unwrap();
        // The slip angle in radians, and Fy from the Magic Formula directly.
        assert!((r.alpha - 2f64.to_radians()).abs() < 1e-15);
        let direct = r.tyre.steady(4000.0, 0.0, r.alpha, 0.0, r.vx);
        let t = r.text(false, &[]);
        assert!(t.contains(&format!("Fy {:.1} N", direct.fy)), "{t}");
        assert!(t.starts_with("tyre           "));
        let j = r.json(&[]);
        assert_eq!(j["output"]["fy"].as_f64(), Some(direct.fy));
        assert_eq!(j["input"]["fz"].as_f64(), Some(4000.0));
    }

    #[test]
    fn bad_inputs_are_refused_by_name() {
        let nan = PointRequest {
            kappa: f64::NAN,
            ..Default::default()
        };
        let e = TyreReport::evaluate(&ours(), &nan).unwrap_err();
        assert_eq!(e.to_string(), "--kappa must be a finite number, got NaN");
        let far = PointRequest {
            fz: Some(20000.0),
            strict: true,
            ..Default::default()
        };
        match TyreReport::evaluate(&ours(), &far).unwrap_err() {
            ReportError::OutOfRange { messages, .. } => {
                assert!(messages[0].starts_with("--fz 20000"), "{messages:?}")
            }
            e => panic!("{e}"),
        }
    }
}
