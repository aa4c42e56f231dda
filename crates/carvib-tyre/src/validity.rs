//! The validity ranges a property file gives for its own data (FZMIN/FZMAX,
//! KPUMIN/KPUMAX, ALPMIN/ALPMAX, CAMMIN/CAMMAX, PRESMIN/PRESMAX) and the check of an
//! operating point against them.
//!
//! The Magic Formula is a fit: outside the measured range it extrapolates without bound
//! (at 250 × FNOMIN the load-dependent friction of a typical file is −19). The ranges are
//! only information in the file, so a check reports violations and the caller decides
//! (`carvib tyre` warns, or fails with `--strict`). Non-finite inputs are always reported.

use std::fmt;

use crate::tir::{TirError, TirFile, TirValue};

/// An input quantity of the tyre model that a property file may bound.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
pub enum Quantity {
    /// Vertical load Fz [N] (`[VERTICAL_FORCE_RANGE] FZMIN/FZMAX`).
    Fz,
    /// Longitudinal slip κ [-] (`[LONG_SLIP_RANGE] KPUMIN/KPUMAX`).
    Kappa,
    /// Slip angle α [rad] (`[SLIP_ANGLE_RANGE] ALPMIN/ALPMAX`).
    Alpha,
    /// Inclination angle γ [rad] (`[INCLINATION_ANGLE_RANGE] CAMMIN/CAMMAX`).
    Gamma,
    /// Inflation pressure [Pa] (`[INFLATION_PRESSURE_RANGE] PRESMIN/PRESMAX`, MF 6.x).
    Pressure,
}

impl Quantity {
    pub const ALL: [Quantity; 5] = [
        Quantity::Fz,
        Quantity::Kappa,
        Quantity::Alpha,
        Quantity::Gamma,
        Quantity::Pressure,
    ];

    /// Symbol used in messages: `Fz`, `kappa`, `alpha`, `gamma`, `pressure`.
    pub fn symbol(self) -> &'static str {
        match self {
            Quantity::Fz => "Fz",
            Quantity::Kappa => "kappa",
            Quantity::Alpha => "alpha",
            Quantity::Gamma => "gamma",
            Quantity::Pressure => "pressure",
        }
    }

    /// SI unit (`-` for the slip ratio).
    pub fn unit(self) -> &'static str {
        match self {
            Quantity::Fz => "N",
            Quantity::Kappa => "-",
            Quantity::Alpha | Quantity::Gamma => "rad",
            Quantity::Pressure => "Pa",
        }
    }

    /// (section, minimum key, maximum key) in the property file.
    pub fn keys(self) -> (&'static str, &'static str, &'static str) {
        match self {
            Quantity::Fz => ("VERTICAL_FORCE_RANGE", "FZMIN", "FZMAX"),
            Quantity::Kappa => ("LONG_SLIP_RANGE", "KPUMIN", "KPUMAX"),
            Quantity::Alpha => ("SLIP_ANGLE_RANGE", "ALPMIN", "ALPMAX"),
            Quantity::Gamma => ("INCLINATION_ANGLE_RANGE", "CAMMIN", "CAMMAX"),
            Quantity::Pressure => ("INFLATION_PRESSURE_RANGE", "PRESMIN", "PRESMAX"),
        }
    }

    /// `x` with its unit, e.g. `10000 N`, `0.5 rad`, `0.2` (slip ratio).
    pub fn with_unit(self, x: f64) -> String {
        match self {
            Quantity::Kappa => num(x),
            _ => format!("{} {}", num(x), self.unit()),
        }
    }
}

/// One bound from the file: its value, key and line.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Limit {
    pub value: f64,
    pub key: &'static str,
    pub line: usize,
}

/// The range of one quantity; either bound may be absent.
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize)]
pub struct ValidityRange {
    pub min: Option<Limit>,
    pub max: Option<Limit>,
}

/// All validity ranges of a property file.
#[derive(Debug, Clone, PartialEq, Default, serde::Serialize)]
pub struct ValidityRanges {
    pub fz: ValidityRange,
    pub kappa: ValidityRange,
    pub alpha: ValidityRange,
    pub gamma: ValidityRange,
    pub pressure: ValidityRange,
}

impl ValidityRanges {
    pub fn get(&self, q: Quantity) -> &ValidityRange {
        match q {
            Quantity::Fz => &self.fz,
            Quantity::Kappa => &self.kappa,
            Quantity::Alpha => &self.alpha,
            Quantity::Gamma => &self.gamma,
            Quantity::Pressure => &self.pressure,
        }
    }

    fn get_mut(&mut self, q: Quantity) -> &mut ValidityRange {
        match q {
            Quantity::Fz => &mut self.fz,
            Quantity::Kappa => &mut self.kappa,
            Quantity::Alpha => &mut self.alpha,
            Quantity::Gamma => &mut self.gamma,
            Quantity::Pressure => &mut self.pressure,
        }
    }

    /// Read the ranges (keys looked up in their section, else in any other one). A range
    /// with min > max is dropped with a note; a non-number is an error.
    pub(crate) fn read(f: &TirFile, notes: &mut Vec<String>) -> Result<ValidityRanges, TirError> {
        let mut r = ValidityRanges::default();
        for q in Quantity::ALL {
            let (sec, kmin, kmax) = q.keys();
            let one = |key: &'static str| -> Result<Option<Limit>, TirError> {
                let e = f.get(sec, key).or_else(|| {
                    f.sections_with(key)
                        .into_iter()
                        .find(|s| !matches!(*s, "UNITS" | "MDI_HEADER"))
                        .and_then(|s| f.get(s, key))
                });
                match e {
                    None => Ok(None),
                    // An empty value is absent; so is a non-numeric duplicate (noted by params).
                    Some(e)
                        if matches!(&e.value, TirValue::Text(t) if t.trim().is_empty()
                            || f.duplicate_lines(sec, key).is_some()) =>
                    {
                        Ok(None)
                    }
                    Some(e) => match &e.value {
                        TirValue::Number(x) => Ok(Some(Limit {
                            value: *x,
                            key,
                            line: e.line,
                        })),
                        TirValue::Text(t) => Err(TirError::new(
                            &f.name,
                            e.line,
                            format!("expected a number for {key}, found `{t}`"),
                        )),
                    },
                }
            };
            let min = one(kmin)?;
            let max = one(kmax)?;
            if let (Some(a), Some(b)) = (min, max) {
                if a.value > b.value {
                    notes.push(format!(
                        "{}:{}: {kmin} = {} is above {kmax} = {} (line {}): this range is not checked",
                        f.name, a.line, a.value, b.value, b.line
                    ));
                    continue;
                }
            }
            *r.get_mut(q) = ValidityRange { min, max };
        }
        Ok(r)
    }
}

/// The inputs of a steady-state evaluation to check; angles in radians.
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize)]
pub struct OperatingPoint {
    pub fz: f64,
    pub kappa: f64,
    pub alpha: f64,
    pub gamma: f64,
    /// Inflation pressure [Pa]; `None` = the model's operating pressure.
    pub pressure: Option<f64>,
}

/// What is wrong with one input.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub enum ViolationKind {
    /// NaN or infinite.
    NotFinite,
    /// Below the file's minimum.
    BelowMin(Limit),
    /// Above the file's maximum.
    AboveMax(Limit),
    /// Beyond the load where the file's data become unusable (`what` fails there, e.g. a
    /// negative carcass stiffness), even if inside the file's own range.
    Unusable {
        limit: f64,
        above: bool,
        what: &'static str,
    },
}

/// An input outside the property file's validity range (or not a finite number).
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct RangeViolation {
    pub quantity: Quantity,
    pub value: f64,
    pub kind: ViolationKind,
    /// The property file the range comes from.
    pub file: String,
}

impl RangeViolation {
    /// True for NaN / infinite inputs (always an error, whatever the caller's policy).
    pub fn is_not_finite(&self) -> bool {
        self.kind == ViolationKind::NotFinite
    }

    /// True where the file's data are unusable (always an error, like a NaN input).
    pub fn is_unusable(&self) -> bool {
        matches!(self.kind, ViolationKind::Unusable { .. })
    }

    /// What is wrong, without the value: `above FZMAX = 10000 N ([VERTICAL_FORCE_RANGE],
    /// file.tir:86)` or `not a finite number`.
    pub fn reason(&self) -> String {
        let q = self.quantity;
        let (sec, _, _) = q.keys();
        match self.kind {
            ViolationKind::NotFinite => "not a finite number".to_string(),
            ViolationKind::Unusable { limit, above, what } => format!(
                "{} {}, where the data of {} give a non-positive {what}",
                if above { "above" } else { "below" },
                q.with_unit(limit),
                self.file
            ),
            ViolationKind::BelowMin(l) | ViolationKind::AboveMax(l) => {
                let word = match self.kind {
                    ViolationKind::BelowMin(_) => "below",
                    _ => "above",
                };
                format!(
                    "{word} {} = {} ([{sec}], {}:{})",
                    l.key,
                    q.with_unit(l.value),
                    self.file,
                    l.line
                )
            }
        }
    }
}

/// A number with at most 6 significant digits (messages).
pub(crate) fn num(x: f64) -> String {
    let r: f64 = format!("{x:.5e}").parse().unwrap_or(x);
    if r != 0.0 && !(1e-6..1e15).contains(&r.abs()) {
        // 1e300 as `1e300`, not 301 digits
        return format!("{r:e}");
    }
    format!("{r}")
}

impl fmt::Display for RangeViolation {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let q = self.quantity;
        write!(
            f,
            "{} = {} is {}",
            q.symbol(),
            q.with_unit(self.value),
            self.reason()
        )?;
        if self.is_unusable() {
            write!(f, ": outside the usable range of the file's data")?;
        } else if !self.is_not_finite() {
            write!(f, ": outside the range of the file's data")?;
        }
        Ok(())
    }
}

/// Check one value against one range.
pub(crate) fn check(
    q: Quantity,
    value: f64,
    range: &ValidityRange,
    file: &str,
    out: &mut Vec<RangeViolation>,
) {
    let kind = if !value.is_finite() {
        Some(ViolationKind::NotFinite)
    } else if let Some(l) = range.min.filter(|l| value < l.value) {
        Some(ViolationKind::BelowMin(l))
    } else {
        range
            .max
            .filter(|l| value > l.value)
            .map(ViolationKind::AboveMax)
    };
    if let Some(kind) = kind {
        out.push(RangeViolation {
            quantity: q,
            value,
            kind,
            file: file.to_string(),
        });
    }
}
