//! The coefficients of an MF-Tyre / Pacejka property file, read by (section, key), with
//! the defaults of the MF documentation (coefficients 0, scaling factors 1) where a key is
//! missing. Missing keys are listed so the user sees what was assumed.

use crate::tir::{TirError, TirFile, TirValue};

/// Which set of Magic Formula equations the file was fitted for.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
pub enum MfVersion {
    /// MF 5.2 (FITTYP = 5 / 52).
    Mf52,
    /// ADAMS PAC2002 (`PROPERTY_FILE_FORMAT = 'PAC2002'`): MF 5.2 equations.
    Pac2002,
    /// MF 6.1 / 6.2 (FITTYP = 6 / 61 / 62); MF 6.2-only terms are kept but not evaluated.
    Mf61,
}

impl MfVersion {
    /// MF 6.x equation set (pressure, PKY4..7, QDZ10/11, ...)?
    pub fn is_mf6(self) -> bool {
        matches!(self, MfVersion::Mf61)
    }
}

macro_rules! coeffs {
    ($( $sec:literal { $( $name:ident = $def:expr ),* $(,)? } )*) => {
        /// All numeric coefficients, field name = .tir key.
        #[allow(non_snake_case)]
        #[derive(Debug, Clone, PartialEq, serde::Serialize)]
        pub struct Coeffs { $( $( pub $name: f64, )* )* }

        /// (section, key, default) of every coefficient known to this crate.
        pub const KNOWN_KEYS: &[(&str, &str, f64)] = &[ $( $( ($sec, stringify!($name), $def), )* )* ];

        impl Coeffs {
            /// Read every known key; returns the coefficients and the keys that were defaulted.
            pub(crate) fn read(f: &TirFile, notes: &mut Vec<String>) -> Result<(Coeffs, Vec<String>), TirError> {
                let mut defaulted = Vec::new();
                let c = Coeffs { $( $( $name: lookup(f, $sec, stringify!($name), $def, &mut defaulted, notes)?, )* )* };
                Ok((c, defaulted))
            }
        }
    };
}

/// Not a valid default: the key is required (checked after reading).
const REQ: f64 = f64::NAN;

coeffs! {
    "MODEL" { FITTYP = REQ, LONGVL = 16.7, VXLOW = 1.0 }
    "DIMENSION" { UNLOADED_RADIUS = REQ, WIDTH = 0.0, ASPECT_RATIO = 0.0, RIM_RADIUS = 0.0, RIM_WIDTH = 0.0 }
    "OPERATING_CONDITIONS" { INFLPRES = 0.0, NOMPRES = 0.0 }
    "INERTIA" { MASS = 0.0, IXX = 0.0, IYY = 0.0 }
    "VERTICAL" {
        FNOMIN = REQ, VERTICAL_STIFFNESS = 0.0, VERTICAL_DAMPING = 0.0,
        BREFF = 0.0, DREFF = 0.0, FREFF = 0.0, QRE0 = 1.0, QV1 = 0.0, QV2 = 0.0,
        QFZ1 = 0.0, QFZ2 = 0.0, QFZ3 = 0.0, QFCX = 0.0, QFCY = 0.0, PFZ1 = 0.0,
        BOTTOM_OFFST = 0.0, BOTTOM_STIFF = 0.0,
    }
    "STRUCTURAL" {
        LONGITUDINAL_STIFFNESS = 0.0, LATERAL_STIFFNESS = 0.0, DAMP_VLOW = 0.001,
        PCFX1 = 0.0, PCFX2 = 0.0, PCFX3 = 0.0, PCFY1 = 0.0, PCFY2 = 0.0, PCFY3 = 0.0,
    }
    "SCALING_COEFFICIENTS" {
        LFZO = 1.0, LCX = 1.0, LMUX = 1.0, LEX = 1.0, LKX = 1.0, LHX = 1.0, LVX = 1.0,
        LCY = 1.0, LMUY = 1.0, LEY = 1.0, LKY = 1.0, LKYC = 1.0, LKZC = 1.0, LHY = 1.0, LVY = 1.0,
        LTR = 1.0, LRES = 1.0, LXAL = 1.0, LYKA = 1.0, LVYKA = 1.0, LS = 1.0,
        LSGKP = 1.0, LSGAL = 1.0, LMX = 1.0, LVMX = 1.0, LMY = 1.0, LMUV = 0.0,
    }
    "LONGITUDINAL_COEFFICIENTS" {
        PCX1 = 0.0, PDX1 = 0.0, PDX2 = 0.0, PDX3 = 0.0, PEX1 = 0.0, PEX2 = 0.0, PEX3 = 0.0, PEX4 = 0.0,
        PKX1 = 0.0, PKX2 = 0.0, PKX3 = 0.0, PHX1 = 0.0, PHX2 = 0.0, PVX1 = 0.0, PVX2 = 0.0,
        PPX1 = 0.0, PPX2 = 0.0, PPX3 = 0.0, PPX4 = 0.0,
        RBX1 = 0.0, RBX2 = 0.0, RBX3 = 0.0, RCX1 = 0.0, REX1 = 0.0, REX2 = 0.0, RHX1 = 0.0,
        PTX1 = 0.0, PTX2 = 0.0, PTX3 = 0.0,
    }
    "OVERTURNING_COEFFICIENTS" {
        QSX1 = 0.0, QSX2 = 0.0, QSX3 = 0.0, QSX4 = 0.0, QSX5 = 0.0, QSX6 = 0.0, QSX7 = 0.0,
        QSX8 = 0.0, QSX9 = 0.0, QSX10 = 0.0, QSX11 = 0.0, PPMX1 = 0.0,
    }
    "LATERAL_COEFFICIENTS" {
        PCY1 = 0.0, PDY1 = 0.0, PDY2 = 0.0, PDY3 = 0.0,
        PEY1 = 0.0, PEY2 = 0.0, PEY3 = 0.0, PEY4 = 0.0, PEY5 = 0.0,
        PKY1 = 0.0, PKY2 = 0.0, PKY3 = 0.0, PKY4 = 2.0, PKY5 = 0.0, PKY6 = 0.0, PKY7 = 0.0,
        PHY1 = 0.0, PHY2 = 0.0, PHY3 = 0.0, PVY1 = 0.0, PVY2 = 0.0, PVY3 = 0.0, PVY4 = 0.0,
        PPY1 = 0.0, PPY2 = 0.0, PPY3 = 0.0, PPY4 = 0.0, PPY5 = 0.0,
        RBY1 = 0.0, RBY2 = 0.0, RBY3 = 0.0, RBY4 = 0.0, RCY1 = 0.0, REY1 = 0.0, REY2 = 0.0,
        RHY1 = 0.0, RHY2 = 0.0, RVY1 = 0.0, RVY2 = 0.0, RVY3 = 0.0, RVY4 = 0.0, RVY5 = 0.0, RVY6 = 0.0,
        PTY1 = 0.0, PTY2 = 0.0,
    }
    "ROLLING_COEFFICIENTS" {
        QSY1 = 0.0, QSY2 = 0.0, QSY3 = 0.0, QSY4 = 0.0, QSY5 = 0.0, QSY6 = 0.0, QSY7 = 0.0, QSY8 = 0.0,
    }
    "ALIGNING_COEFFICIENTS" {
        QBZ1 = 0.0, QBZ2 = 0.0, QBZ3 = 0.0, QBZ4 = 0.0, QBZ5 = 0.0, QBZ6 = 0.0, QBZ9 = 0.0, QBZ10 = 0.0,
        QCZ1 = 0.0, QDZ1 = 0.0, QDZ2 = 0.0, QDZ3 = 0.0, QDZ4 = 0.0, QDZ6 = 0.0, QDZ7 = 0.0,
        QDZ8 = 0.0, QDZ9 = 0.0, QDZ10 = 0.0, QDZ11 = 0.0,
        QEZ1 = 0.0, QEZ2 = 0.0, QEZ3 = 0.0, QEZ4 = 0.0, QEZ5 = 0.0,
        QHZ1 = 0.0, QHZ2 = 0.0, QHZ3 = 0.0, QHZ4 = 0.0, PPZ1 = 0.0, PPZ2 = 0.0,
        SSZ1 = 0.0, SSZ2 = 0.0, SSZ3 = 0.0, SSZ4 = 0.0,
    }
}

/// Spellings under which a key may appear: MF 6.1 files write `Q_FZ2`, `Q_RE0`, `Q_V1`, ...
fn spellings(key: &str) -> Vec<String> {
    let mut v = vec![key.to_string()];
    if let Some(rest) = key.strip_prefix('Q') {
        if matches!(
            key,
            "QRE0" | "QV1" | "QV2" | "QFZ1" | "QFZ2" | "QFZ3" | "QFCX" | "QFCY"
        ) {
            v.push(format!("Q_{rest}"));
        }
    }
    v
}

fn lookup(
    f: &TirFile,
    section: &str,
    key: &str,
    default: f64,
    defaulted: &mut Vec<String>,
    notes: &mut Vec<String>,
) -> Result<f64, TirError> {
    let names = spellings(key);
    let mut found = None;
    for n in &names {
        if let Some(e) = f.get(section, n) {
            found = Some((section.to_string(), n.clone(), e));
            break;
        }
    }
    if found.is_none() {
        // Tolerate a key in another section (some tools move FNOMIN, NOMPRES ...), but say so.
        for n in &names {
            // Never from [UNITS] (MASS = 'kg') or the header, and only numbers.
            let secs: Vec<&str> = f
                .sections_with(n)
                .into_iter()
                .filter(|s| !matches!(*s, "UNITS" | "MDI_HEADER"))
                .filter(|s| matches!(f.get(s, n).map(|e| &e.value), Some(TirValue::Number(_))))
                .collect();
            if let Some(s) = secs.first() {
                let e = f.get(s, n).unwrap();
                notes.push(format!(
                    "{}:{}: {} expected in [{}], found in [{}]; used",
                    f.name, e.line, n, section, s
                ));
                found = Some((s.to_string(), n.clone(), e));
                break;
            }
        }
    }
    match found {
        Some((s, n, e)) => match &e.value {
            TirValue::Number(x) => Ok(*x),
            TirValue::Text(t) => Err(TirError {
                file: f.name.clone(),
                line: e.line,
                message: format!("expected a number for [{s}] {n}, found `{t}`"),
            }),
        },
        None => {
            if !default.is_nan() {
                defaulted.push(format!("[{section}] {key} = {default}"));
            }
            Ok(default)
        }
    }
}

/// True when the file actually sets (section, key) under any accepted spelling/section.
pub(crate) fn present(f: &TirFile, section: &str, key: &str) -> bool {
    spellings(key).iter().any(|n| {
        f.get(section, n).is_some()
            || f.sections_with(n)
                .iter()
                .any(|s| !matches!(*s, "UNITS" | "MDI_HEADER"))
    })
}
