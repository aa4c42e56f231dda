//! The coefficients of an MF-Tyre / Pacejka property file, read by (section, key), with
//! the defaults of the MF documentation (coefficients 0, scaling factors 1) where an
//! optional key is missing. Missing keys are listed so the user sees what was assumed; the
//! [`REQUIRED`] ones (and [`REQUIRED_SECTIONS`]) must be in the file. Keys are classified
//! ([`classify_key`]) so that unknown ones can be reported with [`suggestions`].

use crate::tir::{TirEntry, TirError, TirFile, TirValue};

/// Which set of Magic Formula equations the file was fitted for. `FITTYP` follows the
/// MF-Tyre convention (as MFeval reads it): 6 and 21 = MF 5.2, 61 = MF 6.1, 62 = MF 6.2;
/// 5 and 52 are accepted as MF 5.2 too (older MF-Tool files write 5).
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
pub enum MfVersion {
    /// MF 5.2 (FITTYP = 6 / 21, or 5 / 52; `PROPERTY_FILE_FORMAT = 'MF_05'`).
    Mf52,
    /// ADAMS PAC2002 (`PROPERTY_FILE_FORMAT = 'PAC2002'`): MF 5.2 equations.
    Pac2002,
    /// MF 6.1 (FITTYP = 61).
    Mf61,
    /// MF 6.2 (FITTYP = 62): the MF 6.1 force equations plus the MF 6.2 vertical force
    /// (Q_CAM1..3, Q_FYS1..3, Q_FCX, Q_FCY, Q_FCY2) and overturning terms (QSX12..14).
    Mf62,
}

impl MfVersion {
    /// MF 6.x equation set (pressure, PKY4..7, QDZ10/11, ...)?
    pub fn is_mf6(self) -> bool {
        matches!(self, MfVersion::Mf61 | MfVersion::Mf62)
    }

    /// Human-readable name, e.g. "MF 6.1".
    pub fn label(self) -> &'static str {
        match self {
            MfVersion::Mf52 => "MF 5.2",
            MfVersion::Pac2002 => "PAC2002",
            MfVersion::Mf61 => "MF 6.1",
            MfVersion::Mf62 => "MF 6.2",
        }
    }

    /// The version a `FITTYP` value stands for (MF-Tyre convention), `None` if unknown.
    pub fn from_fittyp(fittyp: f64) -> Option<MfVersion> {
        if [6.0, 21.0, 5.0, 52.0].contains(&fittyp) {
            Some(MfVersion::Mf52)
        } else if fittyp == 61.0 {
            Some(MfVersion::Mf61)
        } else if fittyp == 62.0 {
            Some(MfVersion::Mf62)
        } else {
            None
        }
    }
}

/// The coefficients without which the model would silently be degenerate (zero friction,
/// zero slip stiffness, zero shape factor, no trail, no geometry): (section, key
/// alternatives). They must be in the file, for every version; `[MODEL] FITTYP` may be
/// replaced by `PROPERTY_FILE_FORMAT = 'PAC2002'` / `'MF_05'`. MF 6.x files that use
/// pressure-dependent coefficients also need `[OPERATING_CONDITIONS] NOMPRES` (checked by
/// the model).
pub const REQUIRED: &[(&str, &[&str])] = &[
    ("MODEL", &["FITTYP"]),
    ("DIMENSION", &["UNLOADED_RADIUS"]),
    ("VERTICAL", &["FNOMIN"]),
    ("VERTICAL", &["VERTICAL_STIFFNESS", "QFZ1"]),
    ("LONGITUDINAL_COEFFICIENTS", &["PCX1"]),
    ("LONGITUDINAL_COEFFICIENTS", &["PDX1"]),
    ("LONGITUDINAL_COEFFICIENTS", &["PKX1"]),
    ("LATERAL_COEFFICIENTS", &["PCY1"]),
    ("LATERAL_COEFFICIENTS", &["PDY1"]),
    ("LATERAL_COEFFICIENTS", &["PKY1"]),
    ("LATERAL_COEFFICIENTS", &["PKY2"]),
    ("ALIGNING_COEFFICIENTS", &["QBZ1"]),
    ("ALIGNING_COEFFICIENTS", &["QCZ1"]),
    ("ALIGNING_COEFFICIENTS", &["QDZ1"]),
];

/// Sections every property file must have (those of the [`REQUIRED`] coefficients).
pub const REQUIRED_SECTIONS: &[&str] = &[
    "MODEL",
    "DIMENSION",
    "VERTICAL",
    "LONGITUDINAL_COEFFICIENTS",
    "LATERAL_COEFFICIENTS",
    "ALIGNING_COEFFICIENTS",
];

/// MF 6.x coefficients that act only through the inflation pressure (dpi, p/NOMPRES).
pub const PRESSURE_KEYS: &[&str] = &[
    "PFZ1", "PPX1", "PPX2", "PPX3", "PPX4", "PPY1", "PPY2", "PPY3", "PPY4", "PPY5", "PPZ1", "PPZ2",
    "PPMX1", "PCFX3", "PCFY3", "QSY8",
];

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
    // [TIRE_CONDITIONS] IP: the inflation pressure of PAC2002-style files (information).
    "IP",
    // The tandem-cam effective road's factors (read by `TyreModel::tandem_cam`).
    "ELLIPS_SHIFT",
    "ELLIPS_LENGTH",
    "ELLIPS_HEIGHT",
    "ELLIPS_ORDER",
];

/// MF-Tyre / PAC2002 / MF-Swift keys this crate knows but does not evaluate, by topic.
pub const NOT_EVALUATED: &[(&str, &[&str])] = &[
    (
        "solver settings",
        &[
            "FUNCTION_NAME",
            "TYPE",
            "MFSAFE1",
            "MFSAFE2",
            "MFSAFE3",
            "ROAD_INCREMENT",
            "ROAD_DIRECTION",
            "N_TIRE_STATES",
            "USER_SUB_ID",
            "HMAX_LOCAL",
            "TIME_SWITCH_INTEG",
        ],
    ),
    (
        "belt dynamics (MF-Swift)",
        &["BELT_MASS", "BELT_IXX", "BELT_IYY", "GRAVITY", "MBELT"],
    ),
    ("MF 6.1 camber-stiffness term", &["Q_CAM"]),
    (
        "structural dynamics (MF-Swift)",
        &[
            "YAW_STIFFNESS",
            "FREQ_LONG",
            "FREQ_LAT",
            "FREQ_YAW",
            "FREQ_WINDUP",
            "DAMP_LONG",
            "DAMP_LAT",
            "DAMP_YAW",
            "DAMP_WINDUP",
            "DAMP_RESIDUAL",
            "Q_BVX",
            "Q_BVT",
            "PCMZ1",
        ],
    ),
    (
        "contact patch and enveloping",
        &[
            "Q_RA1",
            "Q_RA2",
            "Q_RB1",
            "Q_RB2",
            "Q_A1",
            "Q_A2",
            "ELLIPS_MAX_STEP",
            "ELLIPS_NWIDTH",
            "ELLIPS_NLENGTH",
            "ENV_C1",
            "ENV_C2",
        ],
    ),
    (
        "PAC2002 camber / parking scaling",
        &["LGAX", "LGAY", "LGAZ", "LMP"],
    ),
    ("gyroscopic torque (PAC2002)", &["QTZ1"]),
    (
        "turn slip",
        &[
            "PDXP1", "PDXP2", "PDXP3", "PKYP1", "PDYP1", "PDYP2", "PDYP3", "PDYP4", "PHYP1",
            "PHYP2", "PHYP3", "PHYP4", "PECP1", "PECP2", "QDTP1", "QCRP1", "QCRP2", "QBRP1",
            "QDRP1", "QDRP2",
        ],
    ),
];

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
        BOTTOM_OFFST = 0.0, BOTTOM_STIFF = 0.0, BOTTOMING_RADIUS = 0.0,
        QFCY2 = 0.0, QCAM1 = 0.0, QCAM2 = 0.0, QCAM3 = 0.0, QFYS1 = 0.0, QFYS2 = 0.0, QFYS3 = 0.0,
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
        QSX8 = 0.0, QSX9 = 0.0, QSX10 = 0.0, QSX11 = 0.0, QSX12 = 0.0, QSX13 = 0.0, QSX14 = 0.0,
        PPMX1 = 0.0,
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
            "QRE0"
                | "QV1"
                | "QV2"
                | "QFZ1"
                | "QFZ2"
                | "QFZ3"
                | "QFCX"
                | "QFCY"
                | "QFCY2"
                | "QCAM1"
                | "QCAM2"
                | "QCAM3"
                | "QFYS1"
                | "QFYS2"
                | "QFYS3"
        ) {
            v.push(format!("Q_{rest}"));
        }
    }
    v
}

/// Is this entry a value at all? An empty value (`WIDTH =`) counts as absent, and so does
/// a non-numeric value of a key given more than once (a fitting tool writes `MASS = kg` as
/// a second `[INERTIA]` line; MFeval treats it as missing).
fn usable(f: &TirFile, section: &str, key: &str, e: &TirEntry) -> bool {
    match &e.value {
        TirValue::Number(_) => true,
        TirValue::Text(t) if t.trim().is_empty() => false,
        TirValue::Text(_) => f.duplicate_lines(section, key).is_none(),
    }
}

/// The entry that gives (section, key): in its section, else (with a note) in another one,
/// never in `[UNITS]` or the header; empty values and non-numeric duplicates skipped.
pub(crate) fn find<'a>(
    f: &'a TirFile,
    section: &str,
    key: &str,
) -> Option<(String, String, &'a TirEntry)> {
    let names = spellings(key);
    for n in &names {
        if let Some(e) = f.get(section, n) {
            if usable(f, section, n, e) {
                return Some((section.to_ascii_uppercase(), n.clone(), e));
            }
        }
    }
    for n in &names {
        for s in f.sections_with(n) {
            if matches!(s, "UNITS" | "MDI_HEADER") || s == section.to_ascii_uppercase() {
                continue;
            }
            if let Some(e) = f.get(s, n) {
                if matches!(e.value, TirValue::Number(_)) {
                    return Some((s.to_string(), n.clone(), e));
                }
            }
        }
    }
    None
}

fn lookup(
    f: &TirFile,
    section: &str,
    key: &str,
    default: f64,
    defaulted: &mut Vec<String>,
    notes: &mut Vec<String>,
) -> Result<f64, TirError> {
    // Say why a value that is written is not used.
    for n in spellings(key) {
        if let Some(e) = f.get(section, &n) {
            if let (TirValue::Text(t), Some(lines)) = (&e.value, f.duplicate_lines(section, &n)) {
                if !t.trim().is_empty() {
                    let l: Vec<String> = lines.iter().map(|x| x.to_string()).collect();
                    notes.push(format!(
                        "{}:{}: [{section}] {n} is given {} times (lines {}) and the last value `{t}` is not a number: treated as missing (as MFeval does)",
                        f.name,
                        e.line,
                        lines.len(),
                        l.join(", ")
                    ));
                }
            }
        }
    }
    match find(f, section, key) {
        Some((s, n, e)) => match &e.value {
            TirValue::Number(x) => {
                if s != section {
                    // Tolerate a key in another section (some tools move FNOMIN, NOMPRES ...).
                    notes.push(format!(
                        "{}:{}: {} expected in [{}], found in [{}]; used",
                        f.name, e.line, n, section, s
                    ));
                }
                Ok(*x)
            }
            TirValue::Text(t) => Err(TirError::new(
                &f.name,
                e.line,
                format!("expected a number for [{s}] {n}, found `{t}`"),
            )),
        },
        None => {
            if !default.is_nan() {
                defaulted.push(format!("[{section}] {key} = {default}"));
            }
            Ok(default)
        }
    }
}

/// True when the file actually sets (section, key) under any accepted spelling/section
/// (an empty value, or a non-numeric duplicate, does not count).
pub(crate) fn present(f: &TirFile, section: &str, key: &str) -> bool {
    if find(f, section, key).is_some() {
        return true;
    }
    // A key of an unknown section (`section` = ""): anywhere but the header.
    spellings(key).iter().any(|n| {
        f.sections_with(n).iter().any(|s| {
            !matches!(*s, "UNITS" | "MDI_HEADER") && f.get(s, n).is_some_and(|e| usable(f, s, n, e))
        })
    })
}

/// How this crate treats a key of a property file.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum KeyClass {
    /// A Magic Formula / vertical / structural coefficient of [`Coeffs`].
    Coefficient,
    /// Header, format and validity-range keys (read for information).
    Informational,
    /// A known MF-Tyre key that this model does not evaluate (the topic is given).
    NotEvaluated(&'static str),
    /// Not an MF-Tyre key this crate knows (a misspelling, or a tool's own key).
    Unknown,
}

/// Classify a key (upper case, any accepted spelling such as `Q_FZ2`).
pub fn classify_key(key: &str) -> KeyClass {
    let k = key.to_ascii_uppercase();
    if KNOWN_KEYS
        .iter()
        .any(|(_, kk, _)| spellings(kk).contains(&k))
    {
        return KeyClass::Coefficient;
    }
    if INFORMATIONAL_KEYS.contains(&k.as_str()) {
        return KeyClass::Informational;
    }
    for (topic, keys) in NOT_EVALUATED {
        if keys.contains(&k.as_str()) {
            return KeyClass::NotEvaluated(topic);
        }
    }
    KeyClass::Unknown
}

/// Every key name this crate knows (all spellings), for suggestions.
fn all_known_names() -> Vec<String> {
    let mut v: Vec<String> = KNOWN_KEYS
        .iter()
        .flat_map(|(_, k, _)| spellings(k))
        .collect();
    v.extend(INFORMATIONAL_KEYS.iter().map(|k| k.to_string()));
    for (_, keys) in NOT_EVALUATED {
        v.extend(keys.iter().map(|k| k.to_string()));
    }
    v
}

/// Optimal-string-alignment edit distance (insertions, deletions, substitutions and
/// transpositions of neighbours each count 1).
pub fn edit_distance(a: &str, b: &str) -> usize {
    let a: Vec<char> = a.chars().collect();
    let b: Vec<char> = b.chars().collect();
    let (n, m) = (a.len(), b.len());
    let mut d = vec![vec![0usize; m + 1]; n + 1];
    for (i, row) in d.iter_mut().enumerate() {
        row[0] = i;
    }
    for (j, x) in d[0].iter_mut().enumerate() {
        *x = j;
    }
    for i in 1..=n {
        for j in 1..=m {
            let cost = usize::from(a[i - 1] != b[j - 1]);
            let mut x = (d[i - 1][j] + 1)
                .min(d[i][j - 1] + 1)
                .min(d[i - 1][j - 1] + cost);
            if i > 1 && j > 1 && a[i - 1] == b[j - 2] && a[i - 2] == b[j - 1] {
                x = x.min(d[i - 2][j - 2] + 1);
            }
            d[i][j] = x;
        }
    }
    d[n][m]
}

/// Known keys close to `key` (edit distance 1, or 2 for keys of 6+ characters), best first,
/// at most three; keys expected in `section` come first among equals.
pub fn suggestions(key: &str, section: &str) -> Vec<String> {
    let k = key.to_ascii_uppercase();
    let max = if k.chars().count() >= 6 { 2 } else { 1 };
    let mut c: Vec<(usize, bool, String)> = all_known_names()
        .into_iter()
        .filter(|n| *n != k)
        .map(|n| {
            let d = edit_distance(&k, &n);
            let other_section = !KNOWN_KEYS
                .iter()
                .any(|(s, kk, _)| *s == section && spellings(kk).contains(&n));
            (d, other_section, n)
        })
        .filter(|(d, _, _)| *d <= max)
        .collect();
    c.sort();
    c.dedup_by(|a, b| a.2 == b.2);
    let best = c.first().map(|x| (x.0, x.1));
    c.into_iter()
        .filter(|x| Some((x.0, x.1)) == best)
        .take(3)
        .map(|x| x.2)
        .collect()
}
