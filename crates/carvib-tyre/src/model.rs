//! `TyreModel`: validated property data, vertical model, carcass (structural) model.

use carvib_input::Location;
use std::path::Path;

use crate::curve::LoadCurve;
use crate::mf::{self, MfInput, MfOutput};
use crate::params::{self, Coeffs, KeyClass, MfVersion};
use crate::tir::{TirError, TirFile, TirValue};
use crate::validity::{self, OperatingPoint, Quantity, RangeViolation, ValidityRanges};

/// Keys read only for information (header, validity ranges): never reported as unknown.
pub use crate::params::INFORMATIONAL_KEYS;

/// Keys used only by the MF 6.x equations (not reported as defaulted in MF 5.2 files).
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
/// Keys used only by the MF 6.2 equations (vertical force and overturning moment).
const MF62_ONLY: &[&str] = &[
    "QFCY2", "QCAM1", "QCAM2", "QCAM3", "QFYS1", "QFYS2", "QFYS3", "QSX12", "QSX13", "QSX14",
];
/// Keys used only by the MF 5.2 / PAC2002 equations.
const MF52_ONLY: &[&str] = &["PHY3", "QBZ4"];
/// Coefficients the MF 5.2 equations of this crate ignore (only the MF 6.x branches or the
/// pressure dependence use them): reported when an MF 5.2 file sets them non-zero.
const IGNORED_BY_MF52: &[&str] = &[
    "PKY6", "PKY7", "QSX4", "QSX5", "QSX6", "QSX7", "QSX8", "QSX9", "QSX10", "QSX11", "PPMX1",
    "QSY5", "QSY6", "QSY7", "QSY8", "QDZ10", "QDZ11", "QBZ6", "PFZ1", "PPX1", "PPX2", "PPX3",
    "PPX4", "PPY1", "PPY2", "PPY3", "PPY4", "PPY5", "PPZ1", "PPZ2", "PCFX3", "PCFY3",
];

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
    if v != MfVersion::Mf62 && MF62_ONLY.contains(&key) {
        return false;
    }
    if key == "BOTTOMING_RADIUS" {
        return false; // only with a [BOTTOMING_CURVE]
    }
    if !v.is_mf6() && MF6_ONLY.contains(&key) {
        return false;
    }
    if key == "QFZ1" && has_cz {
        return false;
    }
    if key == "VERTICAL_STIFFNESS" && !has_cz {
        return false; // derived from Q_FZ1 (reported as Derived)
    }
    if matches!(key, "PTX1" | "PTX2" | "PTX3" | "LSGKP") && long == StructuralSource::Stiffness {
        return false;
    }
    if matches!(key, "PTY1" | "PTY2" | "LSGAL") && lat == StructuralSource::Stiffness {
        return false;
    }
    true
}

/// Why a model could not be built. Every variant names the file; errors at a line of the
/// file carry it (`file:line: expected ...`).
#[derive(Debug, thiserror::Error)]
pub enum TyreError {
    /// The file cannot be read.
    /// (The OS error is part of the message, not a `source`: printed once.)
    #[error("{at}: cannot read: {error}")]
    Io { at: Location, error: std::io::Error },
    /// An error at a line of the file: syntax, or a value of the wrong kind or outside its
    /// domain (text for a number, unsupported FITTYP, UNLOADED_RADIUS ≤ 0, ...).
    #[error(transparent)]
    Parse(#[from] TirError),
    /// Required sections or coefficients are not in the file (cut or incomplete file).
    #[error(transparent)]
    Missing(Box<MissingData>),
    /// A numeric override of a key (a scene's `[tyres.<name>.tir]`) that cannot apply:
    /// the key is in no section or in several, or the value or the key is not numeric.
    #[error("{at}: override {key} = {value}: expected {expected}")]
    Override {
        at: Location,
        key: String,
        value: f64,
        expected: String,
    },
    /// Coefficients each readable but together unusable (inconsistent or degenerate: no
    /// friction, no slip stiffness, no vertical stiffness); `why` names them and their lines.
    #[error("{at}: {why}")]
    Degenerate { at: Location, why: String },
}

impl carvib_input::Located for TyreError {
    fn location(&self) -> Option<&Location> {
        match self {
            TyreError::Io { at, .. }
            | TyreError::Override { at, .. }
            | TyreError::Degenerate { at, .. } => Some(at),
            TyreError::Parse(e) => Some(&e.at),
            TyreError::Missing(_) => None,
        }
    }

    fn file(&self) -> Option<&Path> {
        match self {
            TyreError::Missing(m) => Some(Path::new(&m.file)),
            other => other.location().map(|at| at.file.as_path()),
        }
    }
}

impl From<MissingData> for TyreError {
    fn from(m: MissingData) -> Self {
        TyreError::Missing(Box::new(m))
    }
}

/// The required sections and coefficients a property file lacks.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub struct MissingData {
    pub file: String,
    /// The equations the file asks for, when that is known.
    pub version: Option<MfVersion>,
    /// `FITTYP` as written, if any.
    pub fittyp: Option<f64>,
    /// Required sections without a header in the file, e.g. `LATERAL_COEFFICIENTS`.
    pub sections: Vec<String>,
    /// Required coefficients not found: (section, key), alternatives as `KEY (or OTHER)`.
    pub keys: Vec<(String, String)>,
    /// Unknown keys of the file that look like misspellings of missing ones:
    /// (line, key as written, the missing key it resembles).
    pub misspelt: Vec<(usize, String, String)>,
    /// Number of lines in the file.
    pub lines: usize,
}

impl MissingData {
    /// The missing keys as `[SECTION] KEY`.
    pub fn key_names(&self) -> Vec<String> {
        self.keys
            .iter()
            .map(|(s, k)| format!("[{s}] {k}"))
            .collect()
    }
}

impl std::fmt::Display for MissingData {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let what = match (self.version, self.fittyp) {
            (Some(v), Some(x)) => format!("{} property file (FITTYP = {x})", v.label()),
            (Some(v), None) => format!("{} property file", v.label()),
            (None, _) => "property file".to_string(),
        };
        write!(f, "{}: incomplete {what}: expected ", self.file)?;
        let mut by_section: Vec<(String, Vec<String>)> = Vec::new();
        for (s, k) in &self.keys {
            match by_section.iter_mut().find(|(ss, _)| ss == s) {
                Some((_, v)) => v.push(k.clone()),
                None => by_section.push((s.clone(), vec![k.clone()])),
            }
        }
        let list: Vec<String> = by_section
            .iter()
            .map(|(s, ks)| format!("[{s}] {}", ks.join(", ")))
            .collect();
        write!(f, "{}, not found", list.join("; "))?;
        if !self.sections.is_empty() {
            let secs: Vec<String> = self.sections.iter().map(|s| format!("[{s}]")).collect();
            write!(
                f,
                "; section{} {} not in the file, which ends at line {} (cut short?)",
                if secs.len() > 1 { "s" } else { "" },
                secs.join(", "),
                self.lines
            )?;
        }
        for (line, written, meant) in &self.misspelt {
            write!(
                f,
                "; {}:{line}: `{written}` is not a known key: did you mean {meant}?",
                self.file
            )?;
        }
        Ok(())
    }
}

/// What kind of non-fatal finding a [`Warning`] is.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
pub enum WarningKind {
    /// A coefficient was missing and the MF default was used.
    Defaulted,
    /// A value was derived from others (e.g. carcass stiffness from relaxation length).
    Derived,
    /// A key this crate does not know (kept in [`TyreModel::tir`]); the message names the
    /// file and line and suggests known keys of similar spelling.
    UnknownKey,
    /// Known MF-Tyre keys this model does not evaluate (turn slip, MF-Swift, MF 6.2-only
    /// terms, ...), one warning per topic.
    NotEvaluated,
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

/// A load [N] beyond which the data fail, and what fails there.
type LoadLimit = (f64, &'static str);

/// Tandem elliptical-cam parameters of a tyre ([`TyreModel::tandem_cam`]), SI units.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct CamParameters {
    /// a_e [m].
    pub half_length: f64,
    /// b_e [m].
    pub half_height: f64,
    /// c_e [-].
    pub order: f64,
    /// l_s [m].
    pub shift: f64,
    /// How many of the four factors came from the file (the rest are MF-Swift defaults).
    pub from_file: usize,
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
///
/// A model that was built has every [`params::REQUIRED`] coefficient from the file, a
/// positive peak friction, slip stiffness and shape factor in both directions at FNOMIN, and
/// positive, finite carcass and vertical stiffnesses from 0.1 to 2 × FNOMIN.
#[derive(Debug, Clone)]
pub struct TyreModel {
    name: String,
    version: MfVersion,
    c: Coeffs,
    tir: TirFile,
    defaulted: Vec<String>,
    ranges: ValidityRanges,
    /// Operating inflation pressure [Pa] (INFLPRES, or set with `with_pressure`).
    pressure: f64,
    /// Vertical stiffness at FNOMIN, zero camber, nominal pressure [N/m].
    cz_nominal: f64,
    long_source: StructuralSource,
    lat_source: StructuralSource,
    /// Factor on the longitudinal carcass stiffness (÷ on σκ): 1, except for the residual
    /// tread spring of a rigid-ring tyre (`ring::RingTyre`).
    tread_x_scale: f64,
    /// Loads [N] beyond which the file's data are unusable (a non-positive carcass or
    /// vertical stiffness, ...), found inside the band the file is valid for: (below, above)
    /// with what fails there; `None` = usable over the whole band.
    unusable: (Option<LoadLimit>, Option<LoadLimit>),
    /// `[DEFLECTION_LOAD_CURVE]`: replaces the polynomial vertical spring where present.
    deflection_curve: Option<LoadCurve>,
    /// `[BOTTOMING_CURVE]`: the rim's force against its penetration.
    bottoming_curve: Option<LoadCurve>,
}

/// The line of a key (in its section, else anywhere but the header), 0 if absent.
fn line_of(tir: &TirFile, section: &str, key: &str) -> usize {
    let spell = [key.to_string(), key.replacen('Q', "Q_", 1)];
    for k in &spell {
        if let Some(e) = tir.get(section, k) {
            return e.line;
        }
    }
    for k in &spell {
        if let Some(s) = tir
            .sections_with(k)
            .into_iter()
            .find(|s| !matches!(*s, "UNITS" | "MDI_HEADER"))
        {
            return tir.get(s, k).map(|e| e.line).unwrap_or(0);
        }
    }
    0
}

/// An error at the line of (section, key).
fn at(tir: &TirFile, section: &str, key: &str, message: String) -> TyreError {
    TyreError::Parse(TirError::new(
        &tir.name,
        line_of(tir, section, key),
        message,
    ))
}

/// The required sections and coefficients `tir` lacks (None when complete).
fn missing_data(
    tir: &TirFile,
    version: Option<MfVersion>,
    fittyp: Option<f64>,
    c: &Coeffs,
) -> Option<MissingData> {
    let mut sections: Vec<String> = params::REQUIRED_SECTIONS
        .iter()
        .filter(|s| !tir.has_section(s))
        .map(|s| s.to_string())
        .collect();
    let mut keys = Vec::new();
    for (sec, alts) in params::REQUIRED {
        if *alts == ["FITTYP"] && version.is_some() {
            continue; // PROPERTY_FILE_FORMAT names the equations
        }
        if !alts.iter().any(|k| params::present(tir, sec, k)) {
            let names: Vec<String> = alts
                .iter()
                .map(|k| match *k {
                    "QFZ1" => "Q_FZ1".to_string(),
                    k => k.to_string(),
                })
                .collect();
            let name = match names.split_first() {
                Some((first, [])) => first.clone(),
                Some((first, rest)) => format!("{first} (or {})", rest.join(", ")),
                None => String::new(),
            };
            keys.push((sec.to_string(), name));
        }
    }
    // MF 6.x: the pressure-dependent coefficients need the reference pressure.
    if version.is_some_and(|v| v.is_mf6())
        && !params::present(tir, "OPERATING_CONDITIONS", "NOMPRES")
    {
        let map = coeff_map(c);
        let used: Vec<&str> = params::PRESSURE_KEYS
            .iter()
            .copied()
            .filter(|k| params::present(tir, "", k) && nonzero(&map, k))
            .collect();
        if !used.is_empty() {
            keys.push((
                "OPERATING_CONDITIONS".to_string(),
                format!("NOMPRES (the reference pressure of {})", used.join(", ")),
            ));
            if !tir.has_section("OPERATING_CONDITIONS") {
                sections.push("OPERATING_CONDITIONS".to_string());
            }
        }
    }
    if keys.is_empty() && sections.is_empty() {
        return None;
    }
    // Unknown keys that look like the missing ones.
    let mut misspelt = Vec::new();
    for ((s, k), e) in &tir.entries {
        if params::classify_key(k) != KeyClass::Unknown {
            continue;
        }
        for (_, wanted) in &keys {
            let first = wanted.split_whitespace().next().unwrap_or("");
            if params::suggestions(k, s).iter().any(|x| x == first)
                || params::edit_distance(k, first) <= 1
            {
                misspelt.push((e.line, k.clone(), first.to_string()));
            }
        }
    }
    misspelt.sort();
    Some(MissingData {
        file: tir.name.clone(),
        version,
        fittyp,
        sections,
        keys,
        misspelt,
        lines: tir.lines,
    })
}

/// The coefficients by key name (the serialised fields of [`Coeffs`]).
fn coeff_map(c: &Coeffs) -> serde_json::Value {
    serde_json::to_value(c).unwrap_or_default()
}

/// A non-zero coefficient `key` in `map`?
fn nonzero(map: &serde_json::Value, key: &str) -> bool {
    map.get(key)
        .and_then(|v| v.as_f64())
        .is_some_and(|x| x != 0.0)
}

/// "; FNOMIN is given 2 times (lines 40, 52), the last value is used" for each of `keys`
/// that the file gives more than once (errors then name the duplicate, not only its effect).
fn duplicate_hint(tir: &TirFile, keys: &[(&str, &str)]) -> String {
    let mut out = String::new();
    for (sec, key) in keys {
        for k in [key.to_string(), key.replacen('Q', "Q_", 1)] {
            if let Some(lines) = tir.duplicate_lines(sec, &k) {
                let l: Vec<String> = lines.iter().map(|x| x.to_string()).collect();
                out.push_str(&format!(
                    "; [{sec}] {k} is given {} times (lines {}): the last value is used — remove the duplicate",
                    lines.len(),
                    l.join(", ")
                ));
                break;
            }
        }
    }
    out
}

/// One note listing the keys written without a value (`WIDTH =`): they count as absent.
fn empty_values_note(tir: &TirFile) -> Option<String> {
    let mut empty: Vec<(usize, String)> = tir
        .entries
        .iter()
        .filter(|(_, e)| matches!(&e.value, TirValue::Text(t) if t.trim().is_empty()))
        .map(|((s, k), e)| (e.line, format!("[{s}] {k} (line {})", e.line)))
        .collect();
    if empty.is_empty() {
        return None;
    }
    empty.sort();
    let list: Vec<String> = empty.into_iter().map(|(_, x)| x).collect();
    Some(format!(
        "{}: {} key{} without a value, treated as absent (defaults or derived values used): {}",
        tir.name,
        list.len(),
        if list.len() > 1 { "s" } else { "" },
        list.join(", ")
    ))
}

/// A note when `PROPERTY_FILE_FORMAT` names a format other than the equations used (the
/// motorcycle `PAC_MC`, or an MF version other than FITTYP's).
fn format_note(
    tir: &TirFile,
    fmt: &str,
    fittyp: Option<f64>,
    version: Option<MfVersion>,
) -> Option<String> {
    let version = version?;
    let line = line_of(tir, "MODEL", "PROPERTY_FILE_FORMAT");
    let used = match fittyp {
        Some(x) => format!("the {} equations of FITTYP = {x} are used", version.label()),
        None => format!("the {} equations are used", version.label()),
    };
    let f = fmt.trim();
    if f.is_empty()
        || f == "USER"
        || f.contains("PAC2002")
        || f.contains("MF_05")
        || f.contains("MF05")
    {
        return None;
    }
    if f.contains("MC") {
        return Some(format!(
            "{}:{line}: PROPERTY_FILE_FORMAT = '{f}' is the motorcycle Magic Formula (PAC-MC: its own camber and crown-contour terms, not evaluated here); {used}",
            tir.name
        ));
    }
    let named = if f.contains("62") {
        Some(MfVersion::Mf62)
    } else if f.contains("61") {
        Some(MfVersion::Mf61)
    } else if f.contains("52") || f.contains("05") {
        Some(MfVersion::Mf52)
    } else {
        None
    };
    match named {
        Some(v) if v == version => None,
        Some(v) => Some(format!(
            "{}:{line}: PROPERTY_FILE_FORMAT = '{f}' names {} but {used}",
            tir.name,
            v.label()
        )),
        None => Some(format!(
            "{}:{line}: PROPERTY_FILE_FORMAT = '{f}' is not a format this crate knows; {used}",
            tir.name
        )),
    }
}

/// The equations the file asks for (PROPERTY_FILE_FORMAT, else FITTYP), once the
/// required sections and coefficients are known to be there: (version, FITTYP as
/// written, PROPERTY_FILE_FORMAT upper case).
fn equations(tir: &TirFile, c: &Coeffs) -> Result<(MfVersion, Option<f64>, String), TyreError> {
    let fmt = tir
        .text("MODEL", "PROPERTY_FILE_FORMAT")
        .unwrap_or_default()
        .to_ascii_uppercase();
    let fittyp = (!c.FITTYP.is_nan()).then_some(c.FITTYP);
    let version = if fmt.contains("PAC2002") {
        Some(MfVersion::Pac2002)
    } else if fmt.contains("MF_05") || fmt.contains("MF05") {
        Some(MfVersion::Mf52)
    } else if let Some(x) = fittyp {
        match MfVersion::from_fittyp(x) {
            Some(v) => Some(v),
            None => {
                return Err(at(
                    tir,
                    "MODEL",
                    "FITTYP",
                    format!(
                        "expected [MODEL] FITTYP = 6 or 21 (MF 5.2), 61 (MF 6.1) or 62 (MF 6.2), found {x}"
                    ),
                ))
            }
        }
    } else {
        None
    };

    // ---- required sections and coefficients
    if let Some(m) = missing_data(tir, version, fittyp, c) {
        return Err(m.into());
    }
    let version = version.expect("checked by missing_data");
    Ok((version, fittyp, fmt))
}

/// Notes on the file's format and on coefficients the chosen equations do not use.
fn version_notes(
    tir: &TirFile,
    name: &str,
    fmt: &str,
    fittyp: Option<f64>,
    version: MfVersion,
    c: &Coeffs,
) -> Vec<Warning> {
    let mut w = Vec::new();
    if let (MfVersion::Pac2002, Some(x)) = (version, fittyp) {
        if MfVersion::from_fittyp(x) != Some(MfVersion::Mf52) {
            w.push(Warning {
                kind: WarningKind::Note,
                message: format!(
                    "{name}:{}: FITTYP = {x} with PROPERTY_FILE_FORMAT = 'PAC2002': the PAC2002 (MF 5.2) equations are used",
                    line_of(tir, "MODEL", "FITTYP")
                ),
            });
        }
    }
    if let Some(n) = format_note(tir, fmt, fittyp, Some(version)) {
        w.push(Warning {
            kind: WarningKind::Note,
            message: n,
        });
    }
    if let Some(n) = empty_values_note(tir) {
        w.push(Warning {
            kind: WarningKind::Note,
            message: n,
        });
    }
    // Coefficients the chosen equations do not use, but the file sets.
    let mut unused: Vec<(&[&str], &str)> = Vec::new();
    if version.is_mf6() {
        unused.push((
            MF52_ONLY,
            "MF 5.2-only coefficients, not used by the MF 6.x equations",
        ));
    } else {
        unused.push((
            IGNORED_BY_MF52,
            "MF 6.x coefficients, not used by the MF 5.2 equations this file's FITTYP selects",
        ));
    }
    if version != MfVersion::Mf62 {
        unused.push((
            MF62_ONLY,
            "MF 6.2 coefficients, not used by the equations this file's FITTYP selects",
        ));
    }
    let map = coeff_map(c);
    for (ignored, why) in unused {
        let set: Vec<String> = ignored
            .iter()
            .filter(|k| params::present(tir, "", k) && nonzero(&map, k))
            .map(|k| format!("{k} (line {})", line_of(tir, "", k)))
            .collect();
        if !set.is_empty() {
            w.push(Warning {
                kind: WarningKind::Note,
                message: format!("{name}: {}: {why}", set.join(", ")),
            });
        }
    }

    w
}

/// Values that must be positive, and the primary Magic Formula coefficients, whose zero
/// makes a force channel vanish.
fn check_required(tir: &TirFile, c: &Coeffs) -> Result<(), TyreError> {
    // ---- values that must be positive
    for (sec, key, v) in [
        ("DIMENSION", "UNLOADED_RADIUS", c.UNLOADED_RADIUS),
        ("VERTICAL", "FNOMIN", c.FNOMIN),
        ("SCALING_COEFFICIENTS", "LFZO", c.LFZO),
        ("MODEL", "VXLOW", c.VXLOW),
        ("MODEL", "LONGVL", c.LONGVL),
    ] {
        if !(v > 0.0 && v.is_finite()) {
            return Err(at(
                tir,
                sec,
                key,
                format!("expected [{sec}] {key} > 0, found {v}"),
            ));
        }
    }

    // ---- the primary Magic Formula coefficients: zero makes a force channel vanish
    for (sec, key, v, what) in [
        (
            "LONGITUDINAL_COEFFICIENTS",
            "PCX1",
            c.PCX1,
            "shape factor Cx",
        ),
        (
            "LONGITUDINAL_COEFFICIENTS",
            "PDX1",
            c.PDX1,
            "peak friction mu_x at FNOMIN",
        ),
        (
            "LONGITUDINAL_COEFFICIENTS",
            "PKX1",
            c.PKX1,
            "slip stiffness Kxk/Fz at FNOMIN",
        ),
        ("LATERAL_COEFFICIENTS", "PCY1", c.PCY1, "shape factor Cy"),
        (
            "LATERAL_COEFFICIENTS",
            "PDY1",
            c.PDY1,
            "peak friction mu_y at FNOMIN",
        ),
        (
            "LATERAL_COEFFICIENTS",
            "PKY1",
            c.PKY1,
            "maximum cornering stiffness / FNOMIN",
        ),
        (
            "LATERAL_COEFFICIENTS",
            "PKY2",
            c.PKY2,
            "load of the maximum cornering stiffness / FNOMIN",
        ),
    ] {
        if !(v != 0.0 && v.is_finite()) {
            return Err(at(
                tir,
                sec,
                key,
                format!("expected a non-zero [{sec}] {key} ({what}), found {v}"),
            ));
        }
    }

    Ok(())
}

/// VERTICAL_STIFFNESS is the stiffness at FNOMIN: derives Q_FZ1 from it (or it from
/// Q_FZ1); notes on vertical damping and rim bottoming.
fn vertical_stiffness(
    tir: &TirFile,
    name: &str,
    c: &mut Coeffs,
) -> Result<Vec<Warning>, TyreError> {
    let mut w = Vec::new();
    let invalid = |why: String| TyreError::Degenerate {
        at: Location::file(name),
        why,
    };
    let r0 = c.UNLOADED_RADIUS;
    let has_cz = params::present(tir, "VERTICAL", "VERTICAL_STIFFNESS");
    let has_q1 = params::present(tir, "VERTICAL", "QFZ1");
    if has_cz && c.VERTICAL_STIFFNESS > 0.0 {
        let a = (c.VERTICAL_STIFFNESS * r0 / c.FNOMIN).powi(2) - 4.0 * c.QFZ2;
        if a <= 0.0 {
            return Err(invalid(format!(
                "VERTICAL_STIFFNESS {} (line {}), UNLOADED_RADIUS {} (line {}), FNOMIN {} (line {}) and Q_FZ2 {} (line {}) are inconsistent: expected (Cz·R0/Fz0)² − 4·Q_FZ2 > 0{}",
                c.VERTICAL_STIFFNESS,
                line_of(tir, "VERTICAL", "VERTICAL_STIFFNESS"),
                c.UNLOADED_RADIUS,
                line_of(tir, "DIMENSION", "UNLOADED_RADIUS"),
                c.FNOMIN,
                line_of(tir, "VERTICAL", "FNOMIN"),
                c.QFZ2,
                line_of(tir, "VERTICAL", "QFZ2"),
                duplicate_hint(tir, &[("VERTICAL", "FNOMIN"), ("VERTICAL", "VERTICAL_STIFFNESS"), ("VERTICAL", "QFZ2"), ("DIMENSION", "UNLOADED_RADIUS")])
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
    } else if has_q1 && c.QFZ1 > 0.0 && !has_cz {
        c.VERTICAL_STIFFNESS = c.FNOMIN / r0 * (c.QFZ1 * c.QFZ1 + 4.0 * c.QFZ2).sqrt();
        w.push(Warning {
            kind: WarningKind::Derived,
            message: format!(
                "VERTICAL_STIFFNESS = {:.1} N/m derived from Q_FZ1/Q_FZ2",
                c.VERTICAL_STIFFNESS
            ),
        });
    } else {
        let (key, v) = if has_cz {
            ("VERTICAL_STIFFNESS", c.VERTICAL_STIFFNESS)
        } else {
            ("QFZ1", c.QFZ1)
        };
        return Err(at(
            tir,
            "VERTICAL",
            key,
            format!("expected [VERTICAL] VERTICAL_STIFFNESS > 0 (or Q_FZ1 > 0), found {v}"),
        ));
    }
    if !params::present(tir, "VERTICAL", "VERTICAL_DAMPING") {
        w.push(Warning {
            kind: WarningKind::Note,
            message: "no VERTICAL_DAMPING: vertical tyre damping is zero".into(),
        });
    }
    if c.BOTTOM_STIFF > 0.0 && !(c.RIM_RADIUS > 0.0) {
        w.push(Warning {
            kind: WarningKind::Note,
            message: format!(
                "{name}:{}: BOTTOM_STIFF without RIM_RADIUS: no rim bottoming",
                line_of(tir, "VERTICAL", "BOTTOM_STIFF")
            ),
        });
    }

    Ok(w)
}

/// The tabulated vertical curves (PAC2002 / ADAMS files): deflection–load and bottoming.
#[allow(clippy::type_complexity)]
fn load_curves(
    tir: &TirFile,
    name: &str,
    c: &Coeffs,
) -> Result<(Option<LoadCurve>, Option<LoadCurve>, Vec<Warning>), TyreError> {
    let mut w = Vec::new();
    let curve = |sec: &str| -> Result<Option<LoadCurve>, TyreError> {
        match tir.tables.get(sec) {
            Some(t) => Ok(Some(LoadCurve::from_table(t, sec, name)?)),
            None => Ok(None),
        }
    };
    let deflection_curve = curve("DEFLECTION_LOAD_CURVE")?;
    let bottoming_curve = curve("BOTTOMING_CURVE")?;
    if let Some(b) = &bottoming_curve {
        if !(c.BOTTOMING_RADIUS > 0.0 || c.RIM_RADIUS > 0.0) {
            w.push(Warning {
                kind: WarningKind::Note,
                message: format!(
                    "{name}:{}: [BOTTOMING_CURVE] without BOTTOMING_RADIUS or RIM_RADIUS: where the rim hits is unknown, the curve is not used",
                    b.line
                ),
            });
        }
    }

    Ok((deflection_curve, bottoming_curve, w))
}

/// Where the longitudinal and lateral carcass stiffness come from.
fn structural_sources(c: &Coeffs) -> (StructuralSource, StructuralSource) {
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

    (long_source, lat_source)
}

impl TyreModel {
    /// Read and validate a `.tir` file. The warnings list defaulted keys, derived values,
    /// unknown keys and other notes.
    pub fn from_tir_file(path: impl AsRef<Path>) -> Result<(TyreModel, Vec<Warning>), TyreError> {
        Self::from_tir_file_with(path, &[])
    }

    /// As [`TyreModel::from_tir_file`], with some numeric keys of the file replaced (a scene's
    /// `[tyres.<name>.tir]` overrides, e.g. `VERTICAL_STIFFNESS`): each key must occur in
    /// exactly one section of the file, so an override cannot silently miss.
    pub fn from_tir_file_with(
        path: impl AsRef<Path>,
        overrides: &[(String, f64)],
    ) -> Result<(TyreModel, Vec<Warning>), TyreError> {
        let path = path.as_ref();
        let bytes = std::fs::read(path).map_err(|e| TyreError::Io {
            at: Location::file(path),
            error: e,
        })?;
        // ASCII in practice; UTF-16 from Windows tools, Latin-1 comments tolerated.
        let text = crate::tir::decode_text(&bytes);
        let name = path.display().to_string();
        let mut tir = TirFile::parse(&text, &name)?;
        for (key, value) in overrides {
            let sections: Vec<String> = tir
                .sections_with(key)
                .into_iter()
                .map(str::to_string)
                .collect();
            let [section] = sections.as_slice() else {
                return Err(TyreError::Override {
                    at: Location::file(&name),
                    key: key.clone(),
                    value: *value,
                    expected: format!(
                        "the key in exactly one section of the file, found it in {}",
                        if sections.is_empty() {
                            "none".to_string()
                        } else {
                            sections.join(", ")
                        }
                    ),
                });
            };
            let k = (section.clone(), key.to_ascii_uppercase());
            let entry = tir.entries.get_mut(&k).expect("key found above");
            if !matches!(entry.value, TirValue::Number(_)) || !value.is_finite() {
                return Err(TyreError::Override {
                    at: Location::file(&name),
                    key: key.clone(),
                    value: *value,
                    expected: "a finite number for a numeric key".into(),
                });
            }
            entry.value = TirValue::Number(*value);
        }
        Self::from_tir(tir, &name)
    }

    /// Parse and validate property-file text; `name` appears in error messages.
    pub fn from_tir_str(text: &str, name: &str) -> Result<(TyreModel, Vec<Warning>), TyreError> {
        Self::from_tir(TirFile::parse(text, name)?, name)
    }

    /// Reads a parsed file in phases: which equations, the notes on the file, the
    /// required values, the vertical stiffness and curves, the carcass stiffness sources;
    /// then the model's own checks (units, degenerate coefficients, load band). Warnings keep
    /// the order of the phases.
    fn from_tir(tir: TirFile, name: &str) -> Result<(TyreModel, Vec<Warning>), TyreError> {
        let mut notes = tir.notes.clone();
        let (mut c, defaulted) = Coeffs::read(&tir, &mut notes)?;
        let ranges = ValidityRanges::read(&tir, &mut notes)?;
        let (version, fittyp, fmt) = equations(&tir, &c)?;
        let mut w = version_notes(&tir, name, &fmt, fittyp, version, &c);
        check_required(&tir, &c)?;
        w.extend(vertical_stiffness(&tir, name, &mut c)?);
        let cz_nominal = c.VERTICAL_STIFFNESS;
        let (deflection_curve, bottoming_curve, curve_notes) = load_curves(&tir, name, &c)?;
        w.extend(curve_notes);
        let pressure = if c.INFLPRES > 0.0 {
            c.INFLPRES
        } else {
            c.NOMPRES
        };
        let (long_source, lat_source) = structural_sources(&c);
        let has_cz = params::present(&tir, "VERTICAL", "VERTICAL_STIFFNESS");
        let mut m = TyreModel {
            name: name.to_string(),
            version,
            c,
            tir,
            defaulted: Vec::new(),
            ranges,
            pressure,
            cz_nominal,
            long_source,
            lat_source,
            tread_x_scale: 1.0,
            unusable: (None, None),
            deflection_curve,
            bottoming_curve,
        };
        w.extend(m.structural_warnings());
        w.extend(m.file_warnings(defaulted, notes, has_cz));
        m.check_units()?;
        m.check_degenerate()?;
        w.extend(m.find_load_band());
        w.extend(m.curve_use_notes());
        m.defaulted.sort();
        Ok((m, w))
    }

    /// How the carcass stiffness was found (file, relaxation length, assumed), with the
    /// derived values.
    fn structural_warnings(&self) -> Vec<Warning> {
        let (m, long_source, lat_source) = (self, self.long_source, self.lat_source);
        let mut w = Vec::new();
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
        w
    }

    /// The defaults that matter for this file's equations (kept in `defaulted`), the
    /// reader's notes, unknown and unevaluated keys, and a missing `[UNITS]`.
    fn file_warnings(
        &mut self,
        defaulted: Vec<String>,
        notes: Vec<String>,
        has_cz: bool,
    ) -> Vec<Warning> {
        let (name, version) = (self.name.clone(), self.version);
        let (long_source, lat_source) = (self.long_source, self.lat_source);
        let m = self;
        let mut w = Vec::new();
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
                message: format!("{name}: {d} (not in the file)"),
            });
        }
        for n in notes {
            w.push(Warning {
                kind: WarningKind::Note,
                message: n,
            });
        }
        w.extend(m.key_warnings());
        if !m.tir.has_section("UNITS") {
            w.push(Warning {
                kind: WarningKind::Note,
                message: format!("{name}: no [UNITS] section: SI units assumed"),
            });
        }
        w
    }

    /// Only SI files are supported: a `[UNITS]` entry naming another unit is an error.
    fn check_units(&self) -> Result<(), TyreError> {
        let m = self;
        for (key, ok) in [
            ("LENGTH", "meter"),
            ("FORCE", "newton"),
            ("ANGLE", "radians"),
            ("MASS", "kg"),
            ("TIME", "second"),
        ] {
            if let Some(u) = m.tir.text("UNITS", key).filter(|u| !u.trim().is_empty()) {
                let u = u.to_ascii_lowercase();
                if !(u.starts_with(&ok[..3.min(ok.len())])
                    || (key == "ANGLE" && u.starts_with("rad")))
                {
                    return Err(at(
                        &m.tir,
                        "UNITS",
                        key,
                        format!("expected [UNITS] {key} = '{ok}', found '{u}' (only SI files are supported)"),
                    ));
                }
            }
        }
        Ok(())
    }

    /// Notes on the tabulated curves the model uses (deflection–load, bottoming).
    fn curve_use_notes(&self) -> Vec<Warning> {
        let (m, name) = (self, &self.name);
        let mut w = Vec::new();
        if let Some(dc) = &m.deflection_curve {
            let fz0 = m.c.FNOMIN;
            let rho = m.static_deflection(fz0);
            let linear = m.polynomial_deflection(fz0);
            let (xn, yn) = dc.last_point();
            w.push(Warning {
                kind: WarningKind::Note,
                message: format!(
                    "{name}:{}: [DEFLECTION_LOAD_CURVE] ({} points up to {:.1} mm / {} N) used for the vertical force instead of VERTICAL_STIFFNESS/Q_FZ*: static deflection at FNOMIN {:.2} mm ({:.2} mm from VERTICAL_STIFFNESS), local stiffness there {:.0} N/m (statics and modes use it); beyond the last point the end slope is extended",
                    dc.line,
                    dc.len(),
                    xn * 1e3,
                    validity::num(yn),
                    rho * 1e3,
                    linear * 1e3,
                    m.vertical_stiffness_at(rho)
                ),
            });
        }
        if let Some(bc) = &m.bottoming_curve {
            if m.bottoming_radius() > 0.0 {
                w.push(Warning {
                    kind: WarningKind::Note,
                    message: format!(
                        "{name}:{}: [BOTTOMING_CURVE] ({} points) used for the rim force below the loaded radius {:.4} m ({})",
                        bc.line,
                        bc.len(),
                        m.bottoming_radius(),
                        if m.c.BOTTOMING_RADIUS > 0.0 { "BOTTOMING_RADIUS" } else { "RIM_RADIUS + BOTTOM_OFFST" }
                    ),
                });
            }
        }
        w
    }

    /// Unknown keys (file:line, with "did you mean"), and known keys that are not evaluated
    /// (one warning per topic).
    fn key_warnings(&self) -> Vec<Warning> {
        let mut w = Vec::new();
        let mut unused: Vec<(&'static str, Vec<(usize, String)>)> = Vec::new();
        let mut entries: Vec<(&(String, String), &crate::tir::TirEntry)> =
            self.tir.entries.iter().collect();
        entries.sort_by_key(|(_, e)| e.line);
        for ((s, k), e) in entries {
            if matches!(s.as_str(), "MDI_HEADER" | "UNITS") {
                continue;
            }
            match params::classify_key(k) {
                KeyClass::Coefficient | KeyClass::Informational => {}
                KeyClass::NotEvaluated(topic) => {
                    match unused.iter_mut().find(|(t, _)| *t == topic) {
                        Some((_, v)) => v.push((e.line, k.clone())),
                        None => unused.push((topic, vec![(e.line, k.clone())])),
                    }
                }
                KeyClass::Unknown => {
                    let sug = params::suggestions(k, s);
                    let hint = match sug.len() {
                        0 => String::new(),
                        1 => format!("; did you mean {}?", sug[0]),
                        _ => format!("; did you mean one of {}?", sug.join(", ")),
                    };
                    w.push(Warning {
                        kind: WarningKind::UnknownKey,
                        message: format!(
                            "{}:{}: [{s}] {k} is not a known MF-Tyre key, not used by this model (kept){hint}",
                            self.name, e.line
                        ),
                    });
                }
            }
        }
        for (topic, keys) in unused {
            let list: Vec<String> = keys.iter().map(|(l, k)| format!("{k} ({l})")).collect();
            w.push(Warning {
                kind: WarningKind::NotEvaluated,
                message: format!(
                    "{}: not evaluated by this model ({topic}), kept: {}",
                    self.name,
                    list.join(", ")
                ),
            });
        }
        w
    }

    /// Refuse coefficients that make the contact degenerate: no friction, no slip stiffness,
    /// no carcass or vertical stiffness (a model with them would give 0/0 in the statics).
    fn check_degenerate(&self) -> Result<(), TyreError> {
        let c = &self.c;
        let fz0 = c.FNOMIN;
        let bad = |why: String| TyreError::Degenerate {
            at: Location::file(&self.name),
            why,
        };
        let o = self.steady(fz0, 0.0, 0.0, 0.0, 0.0);
        let line = |s: &str, k: &str| line_of(&self.tir, s, k);
        let lon = "LONGITUDINAL_COEFFICIENTS";
        let lat = "LATERAL_COEFFICIENTS";
        let checks: [(bool, String); 6] = [
            (
                o.mux != 0.0 && o.mux.is_finite(),
                format!(
                    "expected a non-zero peak friction mu_x at FNOMIN, found {} (PDX1 = {} on line {}, LMUX = {})",
                    o.mux, c.PDX1, line(lon, "PDX1"), c.LMUX
                ),
            ),
            (
                o.muy != 0.0 && o.muy.is_finite(),
                format!(
                    "expected a non-zero peak friction mu_y at FNOMIN, found {} (PDY1 = {} on line {}, LMUY = {})",
                    o.muy, c.PDY1, line(lat, "PDY1"), c.LMUY
                ),
            ),
            (
                o.kxk > 0.0 && o.kxk.is_finite(),
                format!(
                    "expected a positive longitudinal slip stiffness at FNOMIN, found {} N (PKX1 = {} on line {}, LKX = {})",
                    o.kxk, c.PKX1, line(lon, "PKX1"), c.LKX
                ),
            ),
            (
                o.kya != 0.0 && o.kya.is_finite(),
                format!(
                    "expected a non-zero cornering stiffness at FNOMIN, found {} N/rad (PKY1 = {} on line {}, PKY2 = {} on line {}, LKY = {})",
                    o.kya, c.PKY1, line(lat, "PKY1"), c.PKY2, line(lat, "PKY2"), c.LKY
                ),
            ),
            (
                o.cx > 0.0 && o.cx.is_finite(),
                format!(
                    "expected a positive shape factor Cx, found {} (PCX1 = {} on line {}, LCX = {})",
                    o.cx, c.PCX1, line(lon, "PCX1"), c.LCX
                ),
            ),
            (
                o.cy > 0.0 && o.cy.is_finite(),
                format!(
                    "expected a positive shape factor Cy, found {} (PCY1 = {} on line {}, LCY = {})",
                    o.cy, c.PCY1, line(lat, "PCY1"), c.LCY
                ),
            ),
        ];
        for (ok, msg) in checks {
            if !ok {
                return Err(bad(msg));
            }
        }
        // The data must be usable at the effective nominal load Fz0' = FNOMIN·LFZO (the
        // load the fit is centred on); a bad band elsewhere is a warning (find_load_band).
        let fz0p = fz0 * c.LFZO;
        if let Some((what, v)) = self.load_defect(fz0p) {
            return Err(bad(format!(
                "expected a positive, finite {what} at the nominal load FNOMIN·LFZO = {} N, found {v} (check [STRUCTURAL] and the slip stiffness coefficients)",
                validity::num(fz0p)
            )));
        }
        Ok(())
    }

    /// What fails at load f: (quantity, value) of the first non-positive or non-finite
    /// carcass / vertical stiffness, static deflection or relaxation length.
    fn load_defect(&self, f: f64) -> Option<(&'static str, f64)> {
        let lin = self.standstill_stiffness(f);
        let rho = self.static_deflection(f);
        [
            ("longitudinal carcass stiffness kx [N/m]", lin.kx),
            ("lateral carcass stiffness ky [N/m]", lin.ky),
            ("vertical stiffness kz [N/m]", lin.kz),
            ("static deflection [m]", rho),
            ("longitudinal relaxation length [m]", self.sigma_kappa(f)),
            ("lateral relaxation length [m]", self.sigma_alpha(f, 0.0)),
        ]
        .into_iter()
        .find(|(_, v)| !(*v > 0.0 && v.is_finite()))
    }

    /// Scan the load band of the file (FZMIN–FZMAX, else 0.1–2 × FNOMIN·LFZO) outwards from
    /// FNOMIN·LFZO; where the data fail (`load_defect`), record the limit (bisection to
    /// 1e-6 relative) and warn. Loads beyond it are then refused (`check_load`).
    fn find_load_band(&mut self) -> Vec<Warning> {
        let fz0p = self.c.FNOMIN * self.c.LFZO;
        let lo = self
            .ranges
            .fz
            .min
            .map(|l| l.value)
            .filter(|x| *x > 0.0)
            .unwrap_or(0.1 * fz0p)
            .min(0.1 * fz0p.max(1.0));
        let hi = self
            .ranges
            .fz
            .max
            .map(|l| l.value)
            .unwrap_or(2.0 * self.c.FNOMIN)
            .max(2.0 * fz0p);
        let mut out = Vec::new();
        for (end, above) in [(hi, true), (lo, false)] {
            let n = 64;
            let mut good = fz0p;
            let mut found = None;
            for i in 1..=n {
                let f = fz0p + (end - fz0p) * i as f64 / n as f64;
                if let Some((what, v)) = self.load_defect(f) {
                    found = Some((f, what, v));
                    break;
                }
                good = f;
            }
            let Some((mut badf, what, v)) = found else {
                continue;
            };
            let at = badf;
            for _ in 0..60 {
                let mid = 0.5 * (good + badf);
                if self.load_defect(mid).is_some() {
                    badf = mid;
                } else {
                    good = mid;
                }
                if (badf - good).abs() <= 1e-6 * fz0p {
                    break;
                }
            }
            let (word, limit_key) = if above {
                ("above", "FZMAX")
            } else {
                ("below", "FZMIN")
            };
            let range = match (above, self.ranges.fz.max, self.ranges.fz.min) {
                (true, Some(l), _) | (false, _, Some(l)) => format!(
                    "{} the file's range ({limit_key} = {} N, line {})",
                    if (above && good < l.value) || (!above && good > l.value) {
                        "inside"
                    } else {
                        "outside"
                    },
                    validity::num(l.value),
                    l.line
                ),
                _ => format!(
                    "inside the checked band {}–{} N",
                    validity::num(lo),
                    validity::num(hi)
                ),
            };
            out.push(Warning {
                kind: WarningKind::Note,
                message: format!(
                    "{}: the data give a non-positive or non-finite {what} {word} Fz = {} N ({} at {} N), {range}; the effective nominal load FNOMIN·LFZO is {} N: loads {word} {} N are refused",
                    self.name,
                    validity::num(good),
                    validity::num(v),
                    validity::num(at),
                    validity::num(fz0p),
                    validity::num(good)
                ),
            });
            if above {
                self.unusable.1 = Some((good, what));
            } else {
                self.unusable.0 = Some((good, what));
            }
        }
        out
    }

    /// Loads outside the band where the file's data are usable (see the warnings of
    /// [`TyreModel::from_tir_file`]): `Err` naming the limit and what fails beyond it.
    pub fn check_load(&self, fz: f64) -> Result<(), String> {
        let fail = |limit: f64, what: &str, word: &str| {
            Err(format!(
                "{}: Fz = {} N is {word} {} N, where the file's data give a non-positive {what}",
                self.name,
                validity::num(fz),
                validity::num(limit)
            ))
        };
        if !fz.is_finite() {
            return Err(format!("{}: Fz = {fz} is not a finite number", self.name));
        }
        if let Some((l, what)) = self.unusable.1 {
            if fz > l {
                return fail(l, what, "above");
            }
        }
        if let Some((l, what)) = self.unusable.0 {
            if fz < l && fz > 0.0 {
                return fail(l, what, "below");
            }
        }
        Ok(())
    }

    /// The load band [N] in which the data are usable: (lower, upper) limit where one was
    /// found inside the file's range (`None`: no limit found).
    pub fn usable_load_band(&self) -> (Option<f64>, Option<f64>) {
        (self.unusable.0.map(|x| x.0), self.unusable.1.map(|x| x.0))
    }

    /// The validity ranges the file gives for its data (FZMIN/FZMAX, KPUMIN/KPUMAX,
    /// ALPMIN/ALPMAX, CAMMIN/CAMMAX, PRESMIN/PRESMAX; absent bounds are `None`).
    pub fn validity_ranges(&self) -> &ValidityRanges {
        &self.ranges
    }

    /// Check an operating point against the file's validity ranges: one entry per input
    /// outside its range, and one per NaN / infinite input (whether or not the file has a
    /// range for it). Empty = inside every range the file gives. The pressure is checked
    /// only for MF 6.x (`None` = the model's operating pressure, when it has one).
    pub fn check_operating_point(&self, op: &OperatingPoint) -> Vec<RangeViolation> {
        let mut out = Vec::new();
        let r = &self.ranges;
        validity::check(Quantity::Fz, op.fz, &r.fz, &self.name, &mut out);
        if op.fz.is_finite() && self.check_load(op.fz).is_err() {
            let (limit, what, above) = match self.unusable {
                (_, Some((l, w))) if op.fz > l => (l, w, true),
                (Some((l, w)), _) => (l, w, false),
                _ => (0.0, "", true),
            };
            out.retain(|v| v.quantity != Quantity::Fz);
            out.push(RangeViolation {
                quantity: Quantity::Fz,
                value: op.fz,
                kind: validity::ViolationKind::Unusable { limit, above, what },
                file: self.name.clone(),
            });
        }
        validity::check(Quantity::Kappa, op.kappa, &r.kappa, &self.name, &mut out);
        validity::check(Quantity::Alpha, op.alpha, &r.alpha, &self.name, &mut out);
        validity::check(Quantity::Gamma, op.gamma, &r.gamma, &self.name, &mut out);
        let p = op.pressure.unwrap_or(self.pressure);
        if op.pressure.is_some() || (self.version.is_mf6() && p > 0.0) {
            validity::check(Quantity::Pressure, p, &r.pressure, &self.name, &mut out);
        }
        out
    }

    /// The same tyre with its longitudinal carcass stiffness × `f` (relaxation length ÷ f):
    /// the residual tread spring of the rigid ring.
    pub(crate) fn with_tread_x_scale(mut self, f: f64) -> TyreModel {
        self.tread_x_scale = f;
        self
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
    /// The inflation pressure [Pa] the file states and where: `INFLPRES`, else `NOMPRES`,
    /// else `[TIRE_CONDITIONS] IP` (PAC2002-style files); `None` when it has none (then
    /// [`pressure`](Self::pressure) is 0 and nothing depends on it).
    pub fn file_pressure(&self) -> Option<(f64, String)> {
        let c = &self.c;
        if self.pressure > 0.0 {
            let key = if c.INFLPRES > 0.0 && self.pressure == c.INFLPRES {
                "INFLPRES"
            } else if self.pressure == c.NOMPRES {
                "NOMPRES"
            } else {
                "set"
            };
            return Some((self.pressure, key.to_string()));
        }
        let (s, _, e) = params::find(&self.tir, "TIRE_CONDITIONS", "IP")?;
        match e.value {
            TirValue::Number(x) if x > 0.0 => Some((x, format!("[{s}] IP"))),
            _ => None,
        }
    }

    /// The tandem elliptical-cam road feeler of this tyre (MF-Swift effective road; Schmeitz
    /// 2004, Pacejka 3rd ed. 10.1.3) for a contact length 2a [m]: half length a_e =
    /// ELLIPS_LENGTH·R0, half height b_e = ELLIPS_HEIGHT·R0, order c_e = ELLIPS_ORDER, cam
    /// distance l_s = ELLIPS_SHIFT·2a, the factors from `[CONTACT_PATCH]` (or any section,
    /// e.g. `[CONTACT_COEFFICIENTS]`), else MF-Swift's defaults 1.0, 1.0, 1.8 and 0.8.
    pub fn tandem_cam(&self, contact_length: f64) -> CamParameters {
        let get = |k: &str, d: f64| -> (f64, bool) {
            match params::find(&self.tir, "CONTACT_PATCH", k).map(|x| &x.2.value) {
                Some(TirValue::Number(v)) if *v > 0.0 && v.is_finite() => (*v, true),
                _ => (d, false),
            }
        };
        let (l, f1) = get("ELLIPS_LENGTH", 1.0);
        let (h, f2) = get("ELLIPS_HEIGHT", 1.0);
        let (o, f3) = get("ELLIPS_ORDER", 1.8);
        let (s, f4) = get("ELLIPS_SHIFT", 0.8);
        let r0 = self.c.UNLOADED_RADIUS;
        CamParameters {
            half_length: l * r0,
            half_height: h * r0,
            order: o,
            shift: s * contact_length,
            from_file: [f1, f2, f3, f4].iter().filter(|x| **x).count(),
        }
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

    /// The longitudinal slip κ at which the steady Magic Formula gives `fx` at load `fz`
    /// and speed `vx` (no side slip or camber), within ±`kappa_max` (bisection: Fx(κ) is
    /// monotonic below the peak); `None` when `fx` is not reached there.
    pub fn slip_for_fx(&self, fz: f64, fx: f64, vx: f64, kappa_max: f64) -> Option<f64> {
        let f = |k: f64| self.steady(fz, k, 0.0, 0.0, vx).fx;
        let (mut lo, mut hi) = (-kappa_max, kappa_max);
        if !(f(lo) <= fx && fx <= f(hi)) {
            return None;
        }
        for _ in 0..100 {
            let mid = 0.5 * (lo + hi);
            if f(mid) < fx {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        Some(0.5 * (lo + hi))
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

    /// Elastic vertical force [N] at deflection ρ [m], camber γ, spin rate Ω [rad/s], with
    /// no longitudinal or lateral force (see [`vertical_spring_force_with`]). 0 for ρ ≤ 0.
    ///
    /// [`vertical_spring_force_with`]: Self::vertical_spring_force_with
    pub fn vertical_spring_force(&self, rho: f64, gamma: f64, omega: f64) -> f64 {
        self.vertical_spring_force_with(rho, gamma, omega, 0.0, 0.0)
    }

    /// Elastic vertical force [N] at deflection ρ = R0 − Rl [m], camber γ, spin rate Ω and
    /// the contact forces Fx, Fy [N], plus bottoming on the rim; 0 for ρ ≤ 0.
    ///
    /// * MF 5.2 / 6.1: Fz = (1 + Q_V2·|Ω|R0/V0)·((Q_FZ1 + Q_FZ3γ²)ρ/R0 + Q_FZ2(ρ/R0)²)
    ///   ·(1 + PFZ1·dpi)·Fz0 (Fx, Fy unused);
    /// * MF 6.2 (MF-Tyre/MF-Swift 6.2 equation manual): deflection ρz = ρzfr + ργ with
    ///   ρzfr = max(Rω − Rl, 0), Rω = R0(Q_RE0 + Q_V1(ΩR0/V0)²), the camber deflection
    ///   ργ = ((Q_CAM1·Rl + Q_CAM2·Rl²)γ)²(rtw/8)|tan γ| / ((Q_CAM1·Rω + Q_CAM2·Rω²)γ)²
    ///   − Q_CAM3·ρzfr·|γ| (0 when γ = 0 or Q_CAM1 = Q_CAM2 = 0), rtw = (1.075 −
    ///   0.5·ASPECT_RATIO)·WIDTH; Fz = (1 + Q_V2|Ω|R0/V0 − (Q_FCX·Fx/Fz0)² −
    ///   ((ρz/R0)^Q_FCY2·Q_FCY(Fy − Sfyγ)/Fz0)²)(1 + PFZ1·dpi)(Q_FZ1·ρz/R0 + Q_FZ2(ρz/R0)²)Fz0,
    ///   Sfyγ = (Q_FYS1 + Q_FYS2·Rl/Rω + Q_FYS3(Rl/Rω)²)γ;
    /// * with a `[DEFLECTION_LOAD_CURVE]`: the curve at ρ times (1 + Q_V2·|Ω|R0/V0).
    pub fn vertical_spring_force_with(
        &self,
        rho: f64,
        gamma: f64,
        omega: f64,
        fx: f64,
        fy: f64,
    ) -> f64 {
        if !(rho > 0.0) {
            return 0.0;
        }
        let c = &self.c;
        let r0 = c.UNLOADED_RADIUS;
        let speed = 1.0 + c.QV2 * omega.abs() * r0 / c.LONGVL;
        let mut f = if let Some(curve) = &self.deflection_curve {
            speed * curve.eval(rho).0
        } else if self.version == MfVersion::Mf62 {
            self.mf62_vertical(rho, gamma, omega, fx, fy)
        } else {
            let x = rho / r0;
            speed
                * ((c.QFZ1 + c.QFZ3 * gamma * gamma) * x + c.QFZ2 * x * x)
                * (1.0 + c.PFZ1 * self.dpi())
                * c.FNOMIN
        };
        f += self.bottoming(rho).0;
        f.max(0.0)
    }

    /// The MF 6.2 elastic vertical force (see [`vertical_spring_force_with`]).
    ///
    /// [`vertical_spring_force_with`]: Self::vertical_spring_force_with
    fn mf62_vertical(&self, rho: f64, gamma: f64, omega: f64, fx: f64, fy: f64) -> f64 {
        let c = &self.c;
        let (r0, fz0) = (c.UNLOADED_RADIUS, c.FNOMIN);
        let rl = r0 - rho;
        let romega = r0 * (c.QRE0 + c.QV1 * (omega * r0 / c.LONGVL).powi(2));
        let rho_fr = (romega - rl).max(0.0);
        let rtw = (1.075 - 0.5 * c.ASPECT_RATIO) * c.WIDTH;
        let num = (c.QCAM1 * rl + c.QCAM2 * rl * rl) * gamma;
        let den = (c.QCAM1 * romega + c.QCAM2 * romega * romega) * gamma;
        let rho_gamma = if den != 0.0 && den.is_finite() {
            num * num * (rtw / 8.0) * gamma.tan().abs() / (den * den)
                - c.QCAM3 * rho_fr * gamma.abs()
        } else {
            0.0 // 0/0 in the manual's formula: no camber deflection
        };
        let rho_z = rho_fr + rho_gamma;
        if !(rho_z > 0.0) {
            return 0.0;
        }
        let q = rl / romega;
        let sfyg = (c.QFYS1 + c.QFYS2 * q + c.QFYS3 * q * q) * gamma;
        let x = rho_z / r0;
        let fcorr = (1.0 + c.QV2 * (r0 / c.LONGVL) * omega.abs()
            - (c.QFCX * fx / fz0).powi(2)
            - (x.powf(c.QFCY2) * c.QFCY * (fy - sfyg) / fz0).powi(2))
            * (1.0 + c.PFZ1 * self.dpi());
        fcorr * (c.QFZ1 * x + c.QFZ2 * x * x) * fz0
    }

    /// (force, stiffness) of the rim bottoming: the `[BOTTOMING_CURVE]` at the rim's
    /// penetration ρ − (R0 − Rb), Rb = BOTTOMING_RADIUS (else RIM_RADIUS + BOTTOM_OFFST),
    /// or the linear BOTTOM_STIFF below RIM_RADIUS + BOTTOM_OFFST.
    fn bottoming(&self, rho: f64) -> (f64, f64) {
        let c = &self.c;
        let rl = c.UNLOADED_RADIUS - rho;
        if let Some(curve) = &self.bottoming_curve {
            let rb = self.bottoming_radius();
            if rb > 0.0 && rl < rb {
                return curve.eval(rb - rl);
            }
            return (0.0, 0.0);
        }
        if c.BOTTOM_STIFF > 0.0 && c.RIM_RADIUS > 0.0 {
            let rb = c.RIM_RADIUS + c.BOTTOM_OFFST;
            if rl < rb {
                return (c.BOTTOM_STIFF * (rb - rl), c.BOTTOM_STIFF);
            }
        }
        (0.0, 0.0)
    }

    /// The loaded radius [m] below which the rim bottoms with a `[BOTTOMING_CURVE]`.
    fn bottoming_radius(&self) -> f64 {
        let c = &self.c;
        if c.BOTTOMING_RADIUS > 0.0 {
            c.BOTTOMING_RADIUS
        } else if c.RIM_RADIUS > 0.0 {
            c.RIM_RADIUS + c.BOTTOM_OFFST
        } else {
            0.0
        }
    }

    /// Deflection [m] of the MF polynomial spring (Q_FZ1 from VERTICAL_STIFFNESS, Q_FZ2) at
    /// load fz, standstill, no camber: what the file gives without its deflection curve.
    pub fn polynomial_deflection(&self, fz: f64) -> f64 {
        let c = &self.c;
        let b = fz.max(0.0) / c.FNOMIN;
        let x = if c.QFZ2.abs() > 1e-12 {
            (-c.QFZ1 + (c.QFZ1 * c.QFZ1 + 4.0 * c.QFZ2 * b).sqrt()) / (2.0 * c.QFZ2)
        } else {
            b / c.QFZ1
        };
        x * c.UNLOADED_RADIUS
    }

    /// The tabulated vertical curves the model uses (`[DEFLECTION_LOAD_CURVE]`,
    /// `[BOTTOMING_CURVE]`), where the file has them.
    pub fn load_curves(&self) -> (Option<&LoadCurve>, Option<&LoadCurve>) {
        (
            self.deflection_curve.as_ref(),
            self.bottoming_curve.as_ref(),
        )
    }

    /// Total vertical force: spring + VERTICAL_DAMPING·dρ/dt, never negative (lift-off).
    pub fn vertical_force(&self, rho: f64, rho_rate: f64, gamma: f64, omega: f64) -> f64 {
        self.vertical_force_with(rho, rho_rate, gamma, omega, 0.0, 0.0)
    }

    /// As [`vertical_force`](Self::vertical_force) with the contact forces Fx, Fy (MF 6.2).
    pub fn vertical_force_with(
        &self,
        rho: f64,
        rho_rate: f64,
        gamma: f64,
        omega: f64,
        fx: f64,
        fy: f64,
    ) -> f64 {
        if !(rho > 0.0) {
            return 0.0;
        }
        (self.vertical_spring_force_with(rho, gamma, omega, fx, fy)
            + self.c.VERTICAL_DAMPING * rho_rate)
            .max(0.0)
    }

    /// Local vertical stiffness dFz/dρ [N/m] at deflection ρ (standstill, zero camber).
    pub fn vertical_stiffness_at(&self, rho: f64) -> f64 {
        self.vertical_stiffness_cambered(rho, 0.0)
    }

    /// Local vertical stiffness dFz/dρ [N/m] at deflection ρ and camber γ (standstill):
    /// analytic for the MF 5.2 / 6.1 polynomial and the curves, a central difference of the
    /// MF 6.2 law.
    pub fn vertical_stiffness_cambered(&self, rho: f64, gamma: f64) -> f64 {
        let c = &self.c;
        let r0 = c.UNLOADED_RADIUS;
        if let Some(curve) = &self.deflection_curve {
            return curve.eval(rho.max(0.0)).1 + self.bottoming(rho).1;
        }
        if self.version == MfVersion::Mf62 {
            let h = 1e-6 * r0;
            let f = |r: f64| self.vertical_spring_force(r, gamma, 0.0);
            let r = rho.max(h);
            return (f(r + h) - f(r - h)) / (2.0 * h);
        }
        let q1 = c.QFZ1 + c.QFZ3 * gamma * gamma;
        let p = (1.0 + c.PFZ1 * self.dpi()) * c.FNOMIN;
        if !(rho > 0.0) {
            // One-sided: the stiffness the tyre has as soon as it touches.
            return q1 * p / r0;
        }
        (q1 / r0 + 2.0 * c.QFZ2 * rho / (r0 * r0)) * p + self.bottoming(rho).1
    }

    /// Static deflection ρ [m] under load fz [N] (standstill, zero camber): the inverse of
    /// [`vertical_spring_force`](Self::vertical_spring_force). 0 for fz ≤ 0; at most R0
    /// (loaded radius 0) for a load the tyre cannot carry.
    pub fn static_deflection(&self, fz: f64) -> f64 {
        self.static_deflection_cambered(fz, 0.0)
    }

    /// Static deflection ρ [m] (in the wheel plane) under load fz [N] at camber γ.
    pub fn static_deflection_cambered(&self, fz: f64, gamma: f64) -> f64 {
        self.static_deflection_with(fz, gamma, 0.0, 0.0, 0.0)
    }

    /// Deflection ρ [m] under load fz [N] at camber γ, spin rate Ω [rad/s] and with the
    /// contact forces Fx, Fy [N] (which reduce the MF 6.2 vertical force): the inverse of
    /// [`vertical_spring_force_with`](Self::vertical_spring_force_with) on (0, R0].
    pub fn static_deflection_with(&self, fz: f64, gamma: f64, omega: f64, fx: f64, fy: f64) -> f64 {
        if !(fz > 0.0) {
            return 0.0;
        }
        let r0 = self.c.UNLOADED_RADIUS;
        let f = |r: f64| self.vertical_spring_force_with(r, gamma, omega, fx, fy) - fz;
        // The loaded radius cannot be negative: search ρ in (0, R0].
        let mut hi = (fz / self.cz_nominal.max(1.0)).min(r0);
        let mut n = 0;
        while f(hi) < 0.0 && hi < r0 && n < 60 {
            hi = (hi * 1.5).min(r0);
            n += 1;
        }
        if !(f(hi) >= 0.0) {
            // Even flat on the rim the tyre does not carry fz (far beyond FZMAX): R0.
            return hi;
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
                    * self.tread_x_scale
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
                    / self.tread_x_scale
            }
            StructuralSource::Assumed => {
                0.5 * c.UNLOADED_RADIUS * (fz / (c.FNOMIN * c.LFZO)).min(2.0) / self.tread_x_scale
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
