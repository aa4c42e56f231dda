//! `TyreModel`: validated property data, vertical model, carcass (structural) model.

use std::path::Path;

use crate::mf::{self, MfInput, MfOutput};
use crate::params::{self, Coeffs, MfVersion};
use crate::tir::{TirError, TirFile};

/// Keys read only for information (header, validity ranges): never reported as unknown.
pub const INFORMATIONAL_KEYS: &[&str] = &[
    "PROPERTY_FILE_FORMAT",
    "TYRESIDE",
    "FILE_TYPE",
    "FILE_VERSION",
    "FILE_FORMAT",
    "USE_MODE",
    "FZMIN",
    "FZMAX",
    "KPUMIN",
    "KPUMAX",
    "ALPMIN",
    "ALPMAX",
    "CAMMIN",
    "CAMMAX",
    "PRESMIN",
    "PRESMAX",
    "TYRE_NAME",
    "MANUFACTURER",
    "COMMENT",
];

/// Keys used only by the MF 6.x equations.
const MF6_ONLY: &[&str] = &[
    "INFLPRES",
    "NOMPRES",
    "PFZ1",
    "QFZ3",
    "PPX1",
    "PPX2",
    "PPX3",
    "PPX4",
    "PPY1",
    "PPY2",
    "PPY3",
    "PPY4",
    "PPY5",
    "PKY4",
    "PKY5",
    "PKY6",
    "PKY7",
    "PEY5",
    "QSX4",
    "QSX5",
    "QSX6",
    "QSX7",
    "QSX8",
    "QSX9",
    "QSX10",
    "QSX11",
    "PPMX1",
    "QSY5",
    "QSY6",
    "QSY7",
    "QSY8",
    "QDZ10",
    "QDZ11",
    "QBZ6",
    "RBX3",
    "RBY4",
    "PPZ1",
    "PPZ2",
    "PCFX1",
    "PCFX2",
    "PCFX3",
    "PCFY1",
    "PCFY2",
    "PCFY3",
    "LONGITUDINAL_STIFFNESS",
    "LATERAL_STIFFNESS",
    "DAMP_VLOW",
];
/// Keys used only by the MF 5.2 / PAC2002 equations.
const MF52_ONLY: &[&str] = &["PHY3", "QBZ4"];

fn relevant_default(
    key: &str,
    v: MfVersion,
    long: StructuralSource,
    lat: StructuralSource,
    has_cz: bool,
) -> bool {
    if v.is_mf6() && MF52_ONLY.contains(&key) {
        return false;
    }
    if !v.is_mf6() && MF6_ONLY.contains(&key) {
        return false;
    }
    if key == "QFZ1" && has_cz {
        return false;
    }
    if matches!(key, "PTX1" | "PTX2" | "PTX3" | "LSGKP") && long == StructuralSource::Stiffness {
        return false;
    }
    if matches!(key, "PTY1" | "PTY2" | "LSGAL") && lat == StructuralSource::Stiffness {
        return false;
    }
    true
}

/// Why a model could not be built.
#[derive(Debug, thiserror::Error)]
pub enum TyreError {
    #[error("{path}: cannot read: {source}")]
    Io {
        path: String,
        #[source]
        source: std::io::Error,
    },
    #[error(transparent)]
    Parse(#[from] TirError),
    #[error("{file}: {message}")]
    Invalid { file: String, message: String },
}

/// What kind of non-fatal finding a [`Warning`] is.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
pub enum WarningKind {
    /// A coefficient was missing and the MF default was used.
    Defaulted,
    /// A value was derived from others (e.g. carcass stiffness from relaxation length).
    Derived,
    /// A key this crate does not use (kept in [`TyreModel::tir`]).
    UnknownKey,
    /// Anything else (duplicate key, key in an unexpected section, ...).
    Note,
}

/// A non-fatal finding while reading a property file.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Warning {
    pub kind: WarningKind,
    pub message: String,
}

impl std::fmt::Display for Warning {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{:?}: {}", self.kind, self.message)
    }
}

/// Linearised contact at standstill (for the linear modal analysis), contact-point axes:
/// x forward, y lateral, z normal. Stiffness [N/m], damping [Ns/m].
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct CarcassLinear {
    pub kx: f64,
    pub ky: f64,
    pub kz: f64,
    pub cx: f64,
    pub cy: f64,
    pub cz: f64,
}

/// Where the longitudinal / lateral carcass stiffness comes from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
pub enum StructuralSource {
    /// `[STRUCTURAL] LONGITUDINAL_STIFFNESS` / `LATERAL_STIFFNESS`.
    Stiffness,
    /// Relaxation length PTX1..3 / PTY1..2 with the slip stiffness: k = K/σ.
    RelaxationLength,
    /// Neither in the file: assumed relaxation length (0.5·R0 longitudinal, 1.0·R0 lateral).
    Assumed,
}

/// Parsed, validated tyre property data. Immutable; cheap to clone; `Send + Sync`.
#[derive(Debug, Clone)]
pub struct TyreModel {
    name: String,
    version: MfVersion,
    c: Coeffs,
    tir: TirFile,
    defaulted: Vec<String>,
    /// Operating inflation pressure [Pa] (INFLPRES, or set with `with_pressure`).
    pressure: f64,
    /// Vertical stiffness at FNOMIN, zero camber, nominal pressure [N/m].
    cz_nominal: f64,
    long_source: StructuralSource,
    lat_source: StructuralSource,
}

impl TyreModel {
    /// Read and validate a `.tir` file. The warnings list defaulted keys, derived values,
    /// unknown keys and other notes.
    pub fn from_tir_file(path: impl AsRef<Path>) -> Result<(TyreModel, Vec<Warning>), TyreError> {
        let path = path.as_ref();
        let bytes = std::fs::read(path).map_err(|e| TyreError::Io {
            path: path.display().to_string(),
            source: e,
        })?;
        // Property files are ASCII in practice; tolerate Latin-1 comments.
        let text = match String::from_utf8(bytes) {
            Ok(s) => s,
            Err(e) => e.into_bytes().iter().map(|&b| b as char).collect(),
        };
        Self::from_tir_str(&text, &path.display().to_string())
    }

    /// Parse and validate property-file text; `name` appears in error messages.
    pub fn from_tir_str(text: &str, name: &str) -> Result<(TyreModel, Vec<Warning>), TyreError> {
        let tir = TirFile::parse(text, name)?;
        let mut notes = tir.notes.clone();
        let (mut c, defaulted) = Coeffs::read(&tir, &mut notes)?;
        let mut w: Vec<Warning> = Vec::new();
        let invalid = |m: String| TyreError::Invalid {
            file: name.to_string(),
            message: m,
        };

        // ---- version
        let fmt = tir
            .text("MODEL", "PROPERTY_FILE_FORMAT")
            .unwrap_or_default()
            .to_ascii_uppercase();
        let fittyp = c.FITTYP;
        let version = if fmt.contains("PAC2002") {
            MfVersion::Pac2002
        } else if fmt.contains("MF_05") || fmt.contains("MF05") || fittyp == 5.0 || fittyp == 52.0 {
            MfVersion::Mf52
        } else if fittyp.is_nan() {
            w.push(Warning {
                kind: WarningKind::Defaulted,
                message: "[MODEL] FITTYP missing: MF 6.1 equations assumed".into(),
            });
            MfVersion::Mf61
        } else if [61.0, 62.0].contains(&fittyp) {
            MfVersion::Mf61
        } else if [6.0, 60.0].contains(&fittyp) {
            // FITTYP = 6 is used both by MF 6.x and by older MF 5.2-style files: decide by
            // whether any MF 6-only coefficient is present.
            let mf6_key = [
                "PKY4", "PKY6", "PPX1", "PPY1", "NOMPRES", "QSY7", "QDZ10", "PEY5", "QBZ6",
            ]
            .iter()
            .any(|k| params::present(&tir, "", k));
            if mf6_key {
                MfVersion::Mf61
            } else {
                w.push(Warning {
                    kind: WarningKind::Note,
                    message: format!(
                        "FITTYP = {fittyp} without any MF 6 coefficient (PKY4, PKY6, PPX1, NOMPRES, ...): MF 5.2 equations used"
                    ),
                });
                MfVersion::Mf52
            }
        } else {
            let line = tir.get("MODEL", "FITTYP").map(|e| e.line).unwrap_or(0);
            return Err(TyreError::Parse(TirError {
                file: name.into(),
                line,
                message: format!(
                    "expected FITTYP 5 or 52 (MF 5.2), 6, 61 or 62 (MF 6.x), found {fittyp}"
                ),
            }));
        };

        // ---- required values
        let req = |v: f64, what: &str| -> Result<(), TyreError> {
            if v.is_nan() {
                Err(invalid(format!("expected {what}, not found")))
            } else if !(v > 0.0) {
                Err(invalid(format!("expected {what} > 0, found {v}")))
            } else {
                Ok(())
            }
        };
        req(c.UNLOADED_RADIUS, "[DIMENSION] UNLOADED_RADIUS")?;
        req(c.FNOMIN, "[VERTICAL] FNOMIN")?;
        if !(c.LFZO > 0.0) {
            return Err(invalid(format!(
                "expected [SCALING_COEFFICIENTS] LFZO > 0, found {}",
                c.LFZO
            )));
        }
        if c.VXLOW <= 0.0 {
            return Err(invalid(format!(
                "expected [MODEL] VXLOW > 0, found {}",
                c.VXLOW
            )));
        }
        if c.LONGVL <= 0.0 {
            return Err(invalid(format!(
                "expected [MODEL] LONGVL > 0, found {}",
                c.LONGVL
            )));
        }

        // ---- vertical stiffness: VERTICAL_STIFFNESS is the stiffness at FNOMIN; derive QFZ1.
        let r0 = c.UNLOADED_RADIUS;
        let has_cz = params::present(&tir, "VERTICAL", "VERTICAL_STIFFNESS");
        let has_q1 = params::present(&tir, "VERTICAL", "QFZ1");
        if has_cz && c.VERTICAL_STIFFNESS > 0.0 {
            let a = (c.VERTICAL_STIFFNESS * r0 / c.FNOMIN).powi(2) - 4.0 * c.QFZ2;
            if a <= 0.0 {
                return Err(invalid(format!(
                    "VERTICAL_STIFFNESS {} and Q_FZ2 {} are inconsistent ((Cz·R0/Fz0)² − 4·Q_FZ2 ≤ 0)",
                    c.VERTICAL_STIFFNESS, c.QFZ2
                )));
            }
            let q1 = a.sqrt();
            if has_q1 && (c.QFZ1 - q1).abs() > 0.01 * q1 {
                w.push(Warning {
                    kind: WarningKind::Note,
                    message: format!(
                        "Q_FZ1 = {} differs from the value {q1:.4} implied by VERTICAL_STIFFNESS; VERTICAL_STIFFNESS used",
                        c.QFZ1
                    ),
                });
            }
            c.QFZ1 = q1;
        } else if has_q1 && c.QFZ1 > 0.0 {
            c.VERTICAL_STIFFNESS = c.FNOMIN / r0 * (c.QFZ1 * c.QFZ1 + 4.0 * c.QFZ2).sqrt();
            w.push(Warning {
                kind: WarningKind::Derived,
                message: format!(
                    "VERTICAL_STIFFNESS = {:.1} N/m derived from Q_FZ1/Q_FZ2",
                    c.VERTICAL_STIFFNESS
                ),
            });
        } else {
            return Err(invalid(
                "expected [VERTICAL] VERTICAL_STIFFNESS > 0 (or Q_FZ1 > 0), not found".into(),
            ));
        }
        let cz_nominal = c.VERTICAL_STIFFNESS;
        if !params::present(&tir, "VERTICAL", "VERTICAL_DAMPING") {
            w.push(Warning {
                kind: WarningKind::Note,
                message: "no VERTICAL_DAMPING: vertical tyre damping is zero".into(),
            });
        }

        // ---- pressure
        let pressure = if c.INFLPRES > 0.0 {
            c.INFLPRES
        } else {
            c.NOMPRES
        };

        // ---- structural stiffness
        let (long_source, lat_source);
        if c.LONGITUDINAL_STIFFNESS > 0.0 {
            long_source = StructuralSource::Stiffness;
        } else if c.PTX1 > 0.0 {
            long_source = StructuralSource::RelaxationLength;
        } else {
            long_source = StructuralSource::Assumed;
        }
        if c.LATERAL_STIFFNESS > 0.0 {
            lat_source = StructuralSource::Stiffness;
        } else if c.PTY1 > 0.0 && c.PTY2 > 0.0 {
            lat_source = StructuralSource::RelaxationLength;
        } else {
            lat_source = StructuralSource::Assumed;
        }

        let mut m = TyreModel {
            name: name.to_string(),
            version,
            c,
            tir,
            defaulted: Vec::new(),
            pressure,
            cz_nominal,
            long_source,
            lat_source,
        };
        let fz0 = m.c.FNOMIN;
        for (src, dir, key) in [
            (long_source, "longitudinal", "LONGITUDINAL_STIFFNESS"),
            (lat_source, "lateral", "LATERAL_STIFFNESS"),
        ] {
            let (k, sig) = if dir == "longitudinal" {
                (m.carcass_kx(fz0), m.sigma_kappa(fz0))
            } else {
                (m.carcass_ky(fz0, 0.0), m.sigma_alpha(fz0, 0.0))
            };
            match src {
                StructuralSource::Stiffness => {}
                StructuralSource::RelaxationLength => w.push(Warning {
                    kind: WarningKind::Derived,
                    message: format!(
                        "no [STRUCTURAL] {key}: {dir} carcass stiffness {k:.0} N/m at FNOMIN derived from the relaxation length {sig:.4} m and the slip stiffness"
                    ),
                }),
                StructuralSource::Assumed => w.push(Warning {
                    kind: WarningKind::Derived,
                    message: format!(
                        "no [STRUCTURAL] {key} and no relaxation length: {dir} relaxation length assumed {sig:.4} m, carcass stiffness {k:.0} N/m at FNOMIN"
                    ),
                }),
            }
        }
        // Report only the defaults that matter for this file's equations.
        let defaulted: Vec<String> = defaulted
            .into_iter()
            .filter(|d| {
                let key = d.split_whitespace().nth(1).unwrap_or("");
                relevant_default(key, version, long_source, lat_source, has_cz)
            })
            .collect();
        m.defaulted = defaulted.clone();
        for d in &defaulted {
            w.push(Warning {
                kind: WarningKind::Defaulted,
                message: d.clone(),
            });
        }
        for n in notes {
            w.push(Warning {
                kind: WarningKind::Note,
                message: n,
            });
        }
        for ((s, k), e) in &m.tir.entries {
            let known = params::KNOWN_KEYS.iter().any(|(_, kk, _)| {
                *kk == k || kk.strip_prefix('Q').map(|r| format!("Q_{r}")) == Some(k.clone())
            });
            let header = matches!(s.as_str(), "MDI_HEADER" | "UNITS")
                || INFORMATIONAL_KEYS.contains(&k.as_str());
            if !known && !header {
                w.push(Warning {
                    kind: WarningKind::UnknownKey,
                    message: format!(
                        "{}:{}: [{s}] {k} not used by this model (kept)",
                        m.name, e.line
                    ),
                });
            }
        }
        // Sanity of the friction data the simulator relies on.
        let o = m.steady(fz0, 0.0, 0.0, 0.0, 0.0);
        if !(o.kya.is_finite() && o.kxk.is_finite()) {
            return Err(invalid(
                "Magic Formula coefficients give non-finite slip stiffness".into(),
            ));
        }
        // UNITS: only SI supported.
        for (key, ok) in [
            ("LENGTH", "meter"),
            ("FORCE", "newton"),
            ("ANGLE", "radians"),
            ("MASS", "kg"),
            ("TIME", "second"),
        ] {
            if let Some(u) = m.tir.text("UNITS", key) {
                let u = u.to_ascii_lowercase();
                if !(u.starts_with(&ok[..3.min(ok.len())])
                    || (key == "ANGLE" && u.starts_with("rad")))
                {
                    return Err(invalid(format!("expected [UNITS] {key} = '{ok}', found '{u}' (only SI files are supported)")));
                }
            }
        }
        m.defaulted.sort();
        Ok((m, w))
    }

    /// The same tyre at another inflation pressure [Pa] (MF 6.1 pressure dependence).
    pub fn with_pressure(mut self, pressure: f64) -> TyreModel {
        self.pressure = pressure;
        self
    }

    pub fn name(&self) -> &str {
        &self.name
    }
    pub fn version(&self) -> MfVersion {
        self.version
    }
    /// All coefficients after defaults and derivations.
    pub fn coeffs(&self) -> &Coeffs {
        &self.c
    }
    /// The parsed file (unknown keys and tables such as `[SHAPE]` are here).
    pub fn tir(&self) -> &TirFile {
        &self.tir
    }
    /// Keys that were missing and defaulted, as `[SECTION] KEY = value`.
    pub fn defaulted_keys(&self) -> &[String] {
        &self.defaulted
    }
    pub fn structural_source(&self) -> (StructuralSource, StructuralSource) {
        (self.long_source, self.lat_source)
    }
    pub fn unloaded_radius(&self) -> f64 {
        self.c.UNLOADED_RADIUS
    }
    pub fn width(&self) -> f64 {
        self.c.WIDTH
    }
    pub fn rim_radius(&self) -> f64 {
        self.c.RIM_RADIUS
    }
    /// FNOMIN [N].
    pub fn nominal_load(&self) -> f64 {
        self.c.FNOMIN
    }
    /// Operating inflation pressure [Pa] (0 when the file has none).
    pub fn pressure(&self) -> f64 {
        self.pressure
    }
    /// Tyre mass and inertias from `[INERTIA]` (0 when absent).
    pub fn inertia(&self) -> (f64, f64, f64) {
        (self.c.MASS, self.c.IXX, self.c.IYY)
    }
    /// VERTICAL_DAMPING [Ns/m].
    pub fn vertical_damping(&self) -> f64 {
        self.c.VERTICAL_DAMPING
    }
    /// VERTICAL_STIFFNESS [N/m] (stiffness at FNOMIN).
    pub fn nominal_vertical_stiffness(&self) -> f64 {
        self.cz_nominal
    }

    fn dpi(&self) -> f64 {
        if self.version.is_mf6() && self.c.NOMPRES > 0.0 && self.pressure > 0.0 {
            (self.pressure - self.c.NOMPRES) / self.c.NOMPRES
        } else {
            0.0
        }
    }

    /// Steady-state Magic Formula at the operating pressure (vx only matters for My and
    /// the sign of the trail: forward for vx ≥ 0).
    pub fn steady(&self, fz: f64, kappa: f64, alpha: f64, gamma: f64, vx: f64) -> MfOutput {
        self.steady_dir(fz, kappa, alpha, gamma, vx, None)
    }

    pub(crate) fn steady_dir(
        &self,
        fz: f64,
        kappa: f64,
        alpha: f64,
        gamma: f64,
        vx: f64,
        direction: Option<f64>,
    ) -> MfOutput {
        mf::evaluate(
            &self.c,
            self.version,
            &MfInput {
                fz,
                kappa,
                alpha,
                gamma,
                vx,
                pressure: Some(self.pressure),
                direction,
            },
        )
    }

    // ------------------------------------------------------------------ vertical

    /// Elastic vertical force [N] at deflection ρ [m], camber γ, spin rate Ω [rad/s]
    /// (MF 6.1: Fz = (1 + QV2·|Ω|R0/V0)·((QFZ1 + QFZ3γ²)ρ/R0 + QFZ2(ρ/R0)²)·(1 + PFZ1·dpi)·Fz0,
    /// plus bottoming on the rim). 0 for ρ ≤ 0.
    pub fn vertical_spring_force(&self, rho: f64, gamma: f64, omega: f64) -> f64 {
        if !(rho > 0.0) {
            return 0.0;
        }
        let c = &self.c;
        let r0 = c.UNLOADED_RADIUS;
        let x = rho / r0;
        let speed = 1.0 + c.QV2 * omega.abs() * r0 / c.LONGVL;
        let mut f = speed
            * ((c.QFZ1 + c.QFZ3 * gamma * gamma) * x + c.QFZ2 * x * x)
            * (1.0 + c.PFZ1 * self.dpi())
            * c.FNOMIN;
        f += self.bottoming(rho).0;
        f.max(0.0)
    }

    /// (force, stiffness) of the optional rim bottoming spring.
    fn bottoming(&self, rho: f64) -> (f64, f64) {
        let c = &self.c;
        if c.BOTTOM_STIFF > 0.0 && c.RIM_RADIUS > 0.0 {
            let rl = c.UNLOADED_RADIUS - rho;
            let rb = c.RIM_RADIUS + c.BOTTOM_OFFST;
            if rl < rb {
                return (c.BOTTOM_STIFF * (rb - rl), c.BOTTOM_STIFF);
            }
        }
        (0.0, 0.0)
    }

    /// Total vertical force: spring + VERTICAL_DAMPING·dρ/dt, never negative (lift-off).
    pub fn vertical_force(&self, rho: f64, rho_rate: f64, gamma: f64, omega: f64) -> f64 {
        if !(rho > 0.0) {
            return 0.0;
        }
        (self.vertical_spring_force(rho, gamma, omega) + self.c.VERTICAL_DAMPING * rho_rate)
            .max(0.0)
    }

    /// Local vertical stiffness dFz/dρ [N/m] at deflection ρ (standstill, zero camber).
    pub fn vertical_stiffness_at(&self, rho: f64) -> f64 {
        self.vertical_stiffness_cambered(rho, 0.0)
    }

    /// Local vertical stiffness dFz/dρ [N/m] at deflection ρ and camber γ (standstill).
    pub fn vertical_stiffness_cambered(&self, rho: f64, gamma: f64) -> f64 {
        let c = &self.c;
        let r0 = c.UNLOADED_RADIUS;
        let q1 = c.QFZ1 + c.QFZ3 * gamma * gamma;
        let p = (1.0 + c.PFZ1 * self.dpi()) * c.FNOMIN;
        if !(rho > 0.0) {
            // One-sided: the stiffness the tyre has as soon as it touches.
            return q1 * p / r0;
        }
        (q1 / r0 + 2.0 * c.QFZ2 * rho / (r0 * r0)) * p + self.bottoming(rho).1
    }

    /// Static deflection ρ [m] under load fz [N] (standstill, zero camber): the inverse of
    /// [`vertical_spring_force`](Self::vertical_spring_force). 0 for fz ≤ 0.
    pub fn static_deflection(&self, fz: f64) -> f64 {
        self.static_deflection_cambered(fz, 0.0)
    }

    /// Static deflection ρ [m] (in the wheel plane) under load fz [N] at camber γ.
    pub fn static_deflection_cambered(&self, fz: f64, gamma: f64) -> f64 {
        if !(fz > 0.0) {
            return 0.0;
        }
        let r0 = self.c.UNLOADED_RADIUS;
        let f = |r: f64| self.vertical_spring_force(r, gamma, 0.0) - fz;
        let mut hi = fz / self.cz_nominal.max(1.0);
        let mut n = 0;
        while f(hi) < 0.0 && n < 60 {
            hi *= 1.5;
            n += 1;
            if hi > r0 {
                hi = r0;
                break;
            }
        }
        let mut lo = 0.0;
        // Safeguarded Newton.
        let mut r = 0.5 * (lo + hi);
        for _ in 0..100 {
            let fr = f(r);
            if fr > 0.0 {
                hi = r
            } else {
                lo = r
            }
            let k = self.vertical_stiffness_cambered(r, gamma);
            let mut rn = r - fr / k;
            if !(rn > lo && rn < hi && k.is_finite() && k > 0.0) {
                rn = 0.5 * (lo + hi);
            }
            if (rn - r).abs() < 1e-15 {
                r = rn;
                break;
            }
            r = rn;
        }
        r
    }

    /// Height of the wheel centre above a level road [m] at which the tyre carries fz [N]
    /// at rest with camber γ: (R0 − ρ)·cos γ. Use it to place the design position.
    pub fn static_centre_height(&self, fz: f64, gamma: f64) -> f64 {
        (self.c.UNLOADED_RADIUS - self.static_deflection_cambered(fz, gamma)) * gamma.cos()
    }

    /// Loaded radius R0 − ρ [m].
    pub fn loaded_radius(&self, rho: f64) -> f64 {
        self.c.UNLOADED_RADIUS - rho.max(0.0)
    }

    /// Effective rolling radius Re [m] (MF 6.1): Re = R0(QRE0 + QV1(ΩR0/V0)²) −
    /// (Fz0/Cz)(DREFF·atan(BREFF·ρFz) + FREFF·ρFz), ρFz = ρ·Cz/Fz0.
    pub fn effective_rolling_radius(&self, rho: f64, omega: f64) -> f64 {
        let c = &self.c;
        let r0 = c.UNLOADED_RADIUS;
        let romega = r0 * (c.QRE0 + c.QV1 * (omega * r0 / c.LONGVL).powi(2));
        let cz = self.cz_nominal;
        let rho_fz = rho.max(0.0) * cz / c.FNOMIN;
        romega - c.FNOMIN / cz * (c.DREFF * (c.BREFF * rho_fz).atan() + c.FREFF * rho_fz)
    }

    // ------------------------------------------------------------------ structure

    fn dfz(&self, fz: f64) -> f64 {
        let fz0p = self.c.FNOMIN * self.c.LFZO;
        (fz - fz0p) / fz0p
    }

    /// Longitudinal carcass stiffness [N/m] at load fz (standstill value).
    pub fn carcass_kx(&self, fz: f64) -> f64 {
        let c = &self.c;
        match self.long_source {
            StructuralSource::Stiffness => {
                let d = self.dfz(fz);
                c.LONGITUDINAL_STIFFNESS
                    * (1.0 + c.PCFX1 * d + c.PCFX2 * d * d)
                    * (1.0 + c.PCFX3 * self.dpi())
            }
            _ => self.steady(fz.max(1e-3), 0.0, 0.0, 0.0, 0.0).kxk / self.sigma_kappa(fz),
        }
    }

    /// Lateral carcass stiffness [N/m] at load fz.
    pub fn carcass_ky(&self, fz: f64, gamma: f64) -> f64 {
        let c = &self.c;
        match self.lat_source {
            StructuralSource::Stiffness => {
                let d = self.dfz(fz);
                c.LATERAL_STIFFNESS
                    * (1.0 + c.PCFY1 * d + c.PCFY2 * d * d)
                    * (1.0 + c.PCFY3 * self.dpi())
            }
            _ => {
                self.steady(fz.max(1e-3), 0.0, 0.0, gamma, 0.0).kya.abs()
                    / self.sigma_alpha(fz, gamma)
            }
        }
    }

    /// Longitudinal relaxation length σκ [m] = Kxκ/kx (or from PTX1..3), ≥ 1e-4 m.
    pub fn sigma_kappa(&self, fz: f64) -> f64 {
        let c = &self.c;
        let fz = fz.max(0.0);
        let s = match self.long_source {
            StructuralSource::Stiffness => {
                self.steady(fz, 0.0, 0.0, 0.0, 0.0).kxk / self.carcass_kx(fz)
            }
            StructuralSource::RelaxationLength => {
                let d = self.dfz(fz);
                fz * (c.PTX1 + c.PTX2 * d) * (-c.PTX3 * d).exp() * c.LSGKP * c.UNLOADED_RADIUS
                    / (c.FNOMIN * c.LFZO)
            }
            StructuralSource::Assumed => {
                0.5 * c.UNLOADED_RADIUS * (fz / (c.FNOMIN * c.LFZO)).min(2.0)
            }
        };
        if s.is_finite() {
            s.max(1e-4)
        } else {
            1e-4
        }
    }

    /// Lateral relaxation length σα [m] = Kyα/ky (or from PTY1, PTY2), ≥ 1e-4 m.
    pub fn sigma_alpha(&self, fz: f64, gamma: f64) -> f64 {
        let c = &self.c;
        let fz = fz.max(0.0);
        let s = match self.lat_source {
            StructuralSource::Stiffness => {
                self.steady(fz, 0.0, 0.0, gamma, 0.0).kya.abs() / self.carcass_ky(fz, gamma)
            }
            StructuralSource::RelaxationLength => {
                let fz0p = c.FNOMIN * c.LFZO;
                c.PTY1
                    * (2.0 * (fz / (c.PTY2 * fz0p)).atan()).sin()
                    * (1.0 - c.PKY3 * gamma.abs())
                    * c.UNLOADED_RADIUS
                    * c.LFZO
                    * c.LSGAL
            }
            StructuralSource::Assumed => c.UNLOADED_RADIUS * (fz / (c.FNOMIN * c.LFZO)).min(2.0),
        };
        if s.is_finite() {
            s.abs().max(1e-4)
        } else {
            1e-4
        }
    }

    /// Linearised contact at standstill under load fz [N]: carcass stiffnesses, low-speed
    /// carcass damping (DAMP_VLOW·k), vertical stiffness at the static deflection and
    /// VERTICAL_DAMPING.
    pub fn standstill_stiffness(&self, fz: f64) -> CarcassLinear {
        let kx = self.carcass_kx(fz);
        let ky = self.carcass_ky(fz, 0.0);
        CarcassLinear {
            kx,
            ky,
            kz: self.vertical_stiffness_at(self.static_deflection(fz)),
            cx: self.c.DAMP_VLOW * kx,
            cy: self.c.DAMP_VLOW * ky,
            cz: self.c.VERTICAL_DAMPING,
        }
    }
}
