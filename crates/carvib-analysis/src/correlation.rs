//! Test–model correlation (`carvib compare`): a measured FRF set (UFF 58/58b or CSV) is
//! brought onto carvib's channels (map file: node + direction → sensor, sign per direction),
//! units (g ↔ m/s², accelerance ↔ mobility ↔ receptance by iω) and frequency lines; both
//! sides are fitted with the same LSCF modal fit; modes are paired by MAC of the shapes at
//! the shared channels (one to one, best MAC first, within a frequency window); the validation
//! table, the relative amplitude table (model |Im H| at each paired peak in % of the test),
//! FRAC per channel, overlay plots and a MAC matrix heat map are written (docs/validation.md).
use crate::uff::{parse_dir, Uff58, UffFile};
use crate::{CsvProblem, Error, Result, UffProblem, Unassigned};
use carvib_input::Location;
use carvib_signal::{
    fit_modes_with_diagram, mac, Complex64, FrfChannel, FrfKind, FrfSet, ModalFitOptions, Mode,
};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// Physical quantity of one side of an FRF unit.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
pub enum Quantity {
    Displacement,
    Velocity,
    Acceleration,
    Force,
}

impl Quantity {
    /// Power of iω relative to displacement (force: none).
    fn power(self) -> i32 {
        match self {
            Quantity::Displacement => 0,
            Quantity::Velocity => 1,
            Quantity::Acceleration => 2,
            Quantity::Force => 0,
        }
    }
}

/// A unit with its quantity and the factor to SI (SI value = value · factor).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct UnitOf {
    pub quantity: Quantity,
    pub to_si: f64,
}

/// Parses a response or excitation unit label: m/s^2 (m/s2, m/s**2, m/s²), g, mm/s^2, m/s,
/// mm/s, m, mm, um (µm), N, kN, lbf.
pub fn parse_unit(s: &str) -> Option<UnitOf> {
    let t: String = s
        .trim()
        .trim_matches(|c| c == '(' || c == ')')
        .replace("**", "^")
        .replace('²', "^2")
        .replace(' ', "")
        .to_ascii_lowercase();
    let t = t.replace("s2", "s^2").replace("sec", "s");
    use Quantity::*;
    let (q, f) = match t.as_str() {
        "m/s^2" => (Acceleration, 1.0),
        "g" | "g0" | "gn" => (Acceleration, 9.80665),
        "mm/s^2" => (Acceleration, 1e-3),
        "m/s" => (Velocity, 1.0),
        "mm/s" => (Velocity, 1e-3),
        "m" => (Displacement, 1.0),
        "mm" => (Displacement, 1e-3),
        "um" | "µm" | "μm" => (Displacement, 1e-6),
        "n" => (Force, 1.0),
        "kn" => (Force, 1e3),
        "lbf" => (Force, 4.4482216152605),
        _ => return None,
    };
    Some(UnitOf {
        quantity: q,
        to_si: f,
    })
}

/// An FRF unit "response/excitation", e.g. `m/s^2/N`, `g/N`, `(m/s²)/N`, `mm/s/N`.
pub fn parse_frf_unit(s: &str) -> Option<(UnitOf, UnitOf)> {
    let t = s.trim();
    // split at the last '/' whose right part is an excitation unit
    for (i, _) in t.match_indices('/').collect::<Vec<_>>().into_iter().rev() {
        let (a, b) = (&t[..i], &t[i + 1..]);
        if let (Some(r), Some(e)) = (parse_unit(a), parse_unit(b)) {
            if e.quantity == Quantity::Force && r.quantity != Quantity::Force {
                return Some((r, e));
            }
        }
    }
    None
}

/// Multiplies `v` at `f` so that an FRF in `from` becomes one in `to` (both response/force).
fn conversion(from: (UnitOf, UnitOf), to: (UnitOf, UnitOf), f: f64) -> Complex64 {
    let p = to.0.quantity.power() - from.0.quantity.power();
    let s = Complex64::new(0.0, 2.0 * std::f64::consts::PI * f);
    s.powi(p) * (from.0.to_si / to.0.to_si) * (to.1.to_si / from.1.to_si)
}

/// Converts every channel of `set` to `target` (an FRF unit); refuses a unit that cannot be
/// converted, naming both.
pub fn convert_units(mut set: FrfSet, target: &str) -> Result<FrfSet> {
    let to = parse_frf_unit(target).ok_or_else(|| Error::UnknownFrfUnit {
        unit: target.to_string(),
    })?;
    for c in &mut set.channels {
        let from = parse_frf_unit(&c.unit).ok_or_else(|| Error::Unconvertible {
            channel: c.name.clone(),
            unit: c.unit.clone(),
            target: target.to_string(),
        })?;
        for i in 0..c.frequency_hz.len() {
            let h = Complex64::new(c.re[i], c.im[i]) * conversion(from, to, c.frequency_hz[i]);
            c.re[i] = h.re;
            c.im[i] = h.im;
        }
        c.unit = target.to_string();
    }
    Ok(set)
}

/// The map file: measured node/direction → carvib sensor (TOML, docs/validation.md).
#[derive(Debug, Clone, Default, serde::Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields)]
pub struct ChannelMap {
    #[serde(default)]
    pub channel: Vec<MapEntry>,
    #[serde(default)]
    pub reference: Option<MapReference>,
    /// Units overriding the file's labels, e.g. `response = "g"`, `excitation = "N"`.
    #[serde(default)]
    pub units: Option<MapUnits>,
}

#[derive(Debug, Clone, serde::Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields)]
pub struct MapEntry {
    /// Response node in the file.
    #[serde(default)]
    pub node: Option<i64>,
    /// Direction in the file ("+Z", "-Z", "Z", 3, ...); matched by axis, the file's sign is applied.
    #[serde(default)]
    pub dir: Option<toml::Value>,
    /// Name in the file (UFF ID line 1 or CSV column prefix) instead of node/dir.
    #[serde(default)]
    pub name: Option<String>,
    /// carvib sensor name.
    pub sensor: String,
    /// Extra factor ±1 (a sensor mounted upside down without the file saying so).
    #[serde(default = "one")]
    pub sign: f64,
}

#[derive(Debug, Clone, serde::Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields)]
pub struct MapReference {
    #[serde(default)]
    pub node: Option<i64>,
    #[serde(default)]
    pub dir: Option<toml::Value>,
    #[serde(default = "one")]
    pub sign: f64,
}

#[derive(Debug, Clone, serde::Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields)]
pub struct MapUnits {
    #[serde(default)]
    pub response: Option<String>,
    #[serde(default)]
    pub excitation: Option<String>,
}

fn one() -> f64 {
    1.0
}

fn map_dir(what: &str, found: String, expected: &'static str) -> Error {
    Error::MapDir {
        what: what.to_string(),
        found,
        expected,
    }
}

fn dir_value(v: &Option<toml::Value>, what: &str) -> Result<Option<i32>> {
    match v {
        None => Ok(None),
        Some(toml::Value::Integer(i)) => parse_dir(&i.to_string())
            .map(Some)
            .ok_or_else(|| map_dir(what, i.to_string(), "±1..±6")),
        Some(toml::Value::String(s)) => parse_dir(s)
            .map(Some)
            .ok_or_else(|| map_dir(what, format!("`{s}`"), "+X, -Z, RX, 3, ...")),
        Some(o) => Err(map_dir(what, o.to_string(), "+X, -Z, RX, ±1..±6, ...")),
    }
}

impl ChannelMap {
    /// Takes only FRFs with this reference (`--reference`), keeping the map's reference sign.
    pub fn set_reference(&mut self, node: i64, dir: &str) {
        let sign = self.reference.as_ref().map(|r| r.sign).unwrap_or(1.0);
        self.reference = Some(MapReference {
            node: Some(node),
            dir: Some(toml::Value::String(dir.to_string())),
            sign,
        });
    }
    pub fn load(path: &Path) -> Result<ChannelMap> {
        let s = std::fs::read_to_string(path).map_err(crate::error::io(path))?;
        let m: ChannelMap = toml::from_str(&s).map_err(|cause| Error::MapToml {
            at: Location::file(path),
            cause,
        })?;
        for (i, c) in m.channel.iter().enumerate() {
            if c.name.is_none() && c.node.is_none() {
                return Err(Error::MapChannelUnplaced {
                    at: Location::file(path),
                    index: i + 1,
                    sensor: c.sensor.clone(),
                });
            }
            if c.sign.abs() != 1.0 {
                return Err(Error::MapSign {
                    at: Location::file(path),
                    sensor: c.sensor.clone(),
                    sign: c.sign,
                });
            }
            dir_value(&c.dir, &c.sensor)?;
        }
        Ok(m)
    }
}

/// A measured FRF set on carvib's sensor names, with notes on what was done.
#[derive(Debug, Clone)]
pub struct Measured {
    pub frf: FrfSet,
    /// Per channel: where it came from, e.g. "101-Z (sign −1) → body_front_right".
    pub origin: Vec<String>,
    /// Map entries that matched no record, e.g. "node 108 Z → hub_rl".
    pub unused_map_entries: Vec<String>,
    /// The file's text encoding ("UTF-8", "Windows-1252"; empty for CSV).
    pub encoding: String,
    /// Whether the channels were named through a map file (else by the names in the file).
    pub mapped: bool,
    pub notes: Vec<String>,
}

fn uff_unit(r: &Uff58, units: Option<&MapUnits>) -> String {
    let resp = units
        .and_then(|u| u.response.clone())
        .unwrap_or_else(|| r.ordinate_axis.unit_label.clone());
    let exc = units
        .and_then(|u| u.excitation.clone())
        .unwrap_or_else(|| r.denominator_axis.unit_label.clone());
    let clean = |s: &str| {
        let t = s.trim();
        if t.is_empty() || t.eq_ignore_ascii_case("none") {
            None
        } else {
            Some(t.to_string())
        }
    };
    match (clean(&resp), clean(&exc)) {
        (Some(a), Some(b)) if parse_frf_unit(&a).is_none() => format!("{a}/{b}"),
        (Some(a), None) => a,
        (Some(a), Some(_)) => a, // the label already holds the FRF unit, e.g. "g/N"
        (None, _) => {
            // fall back on the specific data types, SI
            let q = match r.ordinate_axis.spec_data_type {
                8 => "m",
                11 => "m/s",
                12 => "m/s^2",
                _ => "?",
            };
            format!("{q}/N")
        }
    }
}

/// A warning when the record's specific data type (record 9: 8 displacement, 11 velocity,
/// 12 acceleration) contradicts the unit label it is read with (an accelerance labelled
/// m/s, a mobility labelled g).
fn unit_mismatch(r: &Uff58, unit: &str) -> Option<String> {
    let q = parse_frf_unit(unit)?.0.quantity;
    let by_type = match r.ordinate_axis.spec_data_type {
        8 => Quantity::Displacement,
        11 => Quantity::Velocity,
        12 => Quantity::Acceleration,
        _ => return None,
    };
    (q != by_type).then(|| {
        format!(
            "WARNING: line {}: the ordinate's specific data type {} ({:?}) contradicts its unit `{unit}` ({q:?}): the unit is used; check the export (or set `[units]` in the map)",
            r.line, r.ordinate_axis.spec_data_type, by_type
        )
    })
}

/// The record's abscissa in Hz: "Hz" (or no label) as is, "rad/s" divided by 2π; any other
/// unit, and lines that do not increase, refused naming the record's line.
fn abscissa_hz(r: &Uff58) -> Result<(Vec<f64>, Option<String>)> {
    let u = r.abscissa_axis.unit_label.trim();
    let lu = u.to_ascii_lowercase().replace(' ', "");
    let (factor, note) = match lu.as_str() {
        "hz" | "1/s" | "" | "none" => (1.0, None),
        "rad/s" | "rad/sec" | "rad/s(omega)" => (
            1.0 / (2.0 * std::f64::consts::PI),
            Some(format!(
                "line {}: abscissa in {u}: converted to Hz (÷ 2π)",
                r.line
            )),
        ),
        _ => {
            return Err(uff_record(
                r,
                UffProblem::AbscissaUnit {
                    unit: u.to_string(),
                    label: r.abscissa_axis.label.clone(),
                },
            ))
        }
    };
    let x: Vec<f64> = r.x.iter().map(|v| v * factor).collect();
    if let Some(k) = (1..x.len()).find(|&k| x[k] <= x[k - 1]) {
        return Err(uff_record(
            r,
            UffProblem::NotIncreasing {
                index: k + 1,
                value: r.x[k],
                previous: r.x[k - 1],
                repeats: x[k] == x[k - 1],
                even: r.even,
            },
        ));
    }
    Ok((x, note))
}

/// A problem of record `r`, placed at its line (the file is added by [`read_measured`]).
fn uff_record(r: &Uff58, problem: UffProblem) -> Error {
    Error::UffRecord {
        at: Location::default().at_line(r.line),
        problem,
    }
}

fn unassigned(why: Unassigned) -> Error {
    Error::Unassigned {
        at: Location::default(),
        why,
    }
}

/// A map entry in words, for the lists of what matched nothing.
fn entry_label(c: &MapEntry) -> String {
    let dir = match &c.dir {
        Some(toml::Value::String(s)) => s.clone(),
        Some(v) => v.to_string(),
        None => String::new(),
    };
    match (&c.name, c.node) {
        (Some(n), _) => format!("name `{n}` → {}", c.sensor),
        (None, Some(n)) => format!(
            "node {n}{} → {}",
            if dir.is_empty() {
                String::new()
            } else {
                format!(" {dir}")
            },
            c.sensor
        ),
        _ => format!("→ {}", c.sensor),
    }
}

/// Whether the FRFs are a roving-reference set: one response DOF, several references
/// (a fixed accelerometer, the hammer moving). By reciprocity H_ij = H_ji each record is
/// then the FRF at its reference point for excitation at the fixed response point.
fn is_roving(frfs: &[&Uff58]) -> bool {
    let first = (frfs[0].rsp_node, frfs[0].rsp_dir.abs());
    let refs: std::collections::BTreeSet<(i64, i32)> =
        frfs.iter().map(|r| (r.ref_node, r.ref_dir.abs())).collect();
    frfs.len() > 1 && refs.len() > 1 && frfs.iter().all(|r| (r.rsp_node, r.rsp_dir.abs()) == first)
}

/// FRFs of a UFF file on carvib's sensor names (map or names), sign per direction applied.
/// A roving-reference file (one response DOF, several references) is read by reciprocity:
/// each record's reference becomes its point, the fixed response the excitation (a note says
/// so); the map's `[reference]` (or `--reference`) then names that fixed point.
pub fn measured_from_uff(f: &UffFile, map: Option<&ChannelMap>) -> Result<Measured> {
    let mut notes: Vec<String> = f.notes.clone();
    let frfs: Vec<&Uff58> = f.functions.iter().filter(|r| r.func_type == 4).collect();
    let skipped = f.functions.len() - frfs.len();
    if skipped > 0 {
        notes.push(format!(
            "{skipped} dataset-58 functions that are not FRFs (function type ≠ 4) skipped"
        ));
    }
    if frfs.is_empty() {
        return Err(unassigned(if f.functions.is_empty() {
            Unassigned::NoFunctions
        } else {
            Unassigned::NoFrf {
                functions: f.functions.len(),
                types: f
                    .functions
                    .iter()
                    .map(|r| r.func_type.to_string())
                    .collect::<std::collections::BTreeSet<_>>()
                    .into_iter()
                    .collect(),
            }
        }));
    }
    if let Some(u) = &f.units {
        if (u.length - 1.0).abs() > 1e-12 || (u.force - 1.0).abs() > 1e-12 {
            notes.push(format!(
                "dataset 164 `{}`: length factor {}, force factor {} (unit labels of the FRFs are used)",
                u.description, u.length, u.force
            ));
        }
    }
    // Roving reference: swap response and reference (reciprocity H_ij = H_ji).
    let roving = is_roving(&frfs);
    let swapped: Vec<Uff58>;
    let frfs: Vec<&Uff58> = if roving {
        notes.push(format!(
            "roving-reference file: every FRF has the response {} and its own reference; read by reciprocity (H_ij = H_ji) as the FRF at the reference point for excitation at {}",
            frfs[0].rsp_label(),
            frfs[0].rsp_label()
        ));
        swapped = frfs.iter().map(|r| reciprocal(r)).collect();
        swapped.iter().collect()
    } else {
        frfs
    };
    let mut channels = Vec::new();
    let mut origin = Vec::new();
    let units = map.and_then(|m| m.units.as_ref());
    let entries = map.map(|m| m.channel.as_slice()).unwrap_or(&[]);
    let mut used = vec![false; entries.len()];
    let mut other_refs: Vec<String> = Vec::new();
    for r in frfs {
        if let Some(rf) = map.and_then(|m| m.reference.as_ref()) {
            let node_ok = rf.node.is_none_or(|n| n == r.ref_node);
            let dir_ok =
                dir_value(&rf.dir, "reference")?.is_none_or(|d| d.abs() == r.ref_dir.abs());
            if !(node_ok && dir_ok) {
                if !other_refs.contains(&r.ref_label()) {
                    other_refs.push(r.ref_label());
                }
                continue;
            }
        }
        let Some((sensor, msign)) = record_sensor(r, entries, &mut used, &mut notes)? else {
            continue;
        };
        let rsign = map
            .and_then(|m| m.reference.as_ref())
            .map(|r| r.sign)
            .unwrap_or(1.0);
        let dsign = if r.rsp_dir < 0 { -1.0 } else { 1.0 } * if r.ref_dir < 0 { -1.0 } else { 1.0 };
        let sign = msign * rsign * dsign;
        let vals: Vec<Complex64> = r.data.iter().map(|c| c * sign).collect();
        let unit = uff_unit(r, units);
        let (x, xnote) = abscissa_hz(r)?;
        if let Some(n) = xnote {
            if !notes.iter().any(|m| m.ends_with("converted to Hz (÷ 2π)")) {
                notes.push(n);
            }
        }
        if let Some(w) = unit_mismatch(r, &unit) {
            if !notes.contains(&w) {
                notes.push(w);
            }
        }
        if channels.iter().any(|c: &FrfChannel| c.name == sensor) {
            let refs: std::collections::BTreeSet<String> = f
                .functions
                .iter()
                .filter(|r| r.func_type == 4)
                .map(|r| r.ref_label())
                .collect();
            return Err(unassigned(Unassigned::TwoForOneSensor {
                sensor,
                line: r.line,
                response: r.rsp_label(),
                reference: r.ref_label(),
                references: refs.into_iter().collect(),
            }));
        }
        origin.push(format!(
            "{} ref {} [{}]{} → {sensor}",
            r.rsp_label(),
            r.ref_label(),
            unit,
            if sign < 0.0 { ", sign −1" } else { "" }
        ));
        channels.push(FrfChannel::from_complex(&sensor, &unit, x, &vals));
    }
    if !other_refs.is_empty() {
        notes.push(format!(
            "FRFs with other references skipped (not the chosen reference): {}",
            other_refs.join(", ")
        ));
    }
    let unused_map_entries: Vec<String> = entries
        .iter()
        .zip(&used)
        .filter(|(_, &u)| !u)
        .map(|(c, _)| entry_label(c))
        .collect();
    if channels.is_empty() {
        return Err(nothing_assigned(
            f,
            map.is_some(),
            entries,
            &used,
            other_refs,
        ));
    }
    let mut frf = empty_set();
    frf.channels = channels;
    Ok(Measured {
        frf,
        origin,
        unused_map_entries,
        encoding: f.encoding.clone(),
        mapped: !entries.is_empty(),
        notes,
    })
}

/// Record `r` with response and reference swapped (reciprocity H_ij = H_ji).
fn reciprocal(r: &Uff58) -> Uff58 {
    let mut s = r.clone();
    std::mem::swap(&mut s.rsp_node, &mut s.ref_node);
    std::mem::swap(&mut s.rsp_dir, &mut s.ref_dir);
    std::mem::swap(&mut s.rsp_entity, &mut s.ref_entity);
    s
}

/// The sensor (and the map's sign) record `r` is read as: the map entry it matches by name
/// or node and direction (marked `used`), else its own name without a map; `None` (with a
/// note) when it has none.
fn record_sensor(
    r: &Uff58,
    entries: &[MapEntry],
    used: &mut [bool],
    notes: &mut Vec<String>,
) -> Result<Option<(String, f64)>> {
    if !entries.is_empty() {
        let mut hit = None;
        for (k, c) in entries.iter().enumerate() {
            let by_name = c.name.as_deref().is_some_and(|n| Some(n) == r.name());
            let by_node = c.node == Some(r.rsp_node)
                && match dir_value(&c.dir, &c.sensor)? {
                    None => true,
                    Some(d) => d.abs() == r.rsp_dir.abs(),
                };
            if by_name || by_node {
                hit = Some((c.sensor.clone(), c.sign));
                used[k] = true;
                break;
            }
        }
        match hit {
            Some(h) => Ok(Some(h)),
            None => {
                notes.push(format!(
                    "line {}: {} ({}) not in the map: skipped",
                    r.line,
                    r.rsp_label(),
                    r.name().unwrap_or("unnamed")
                ));
                return Ok(None);
            }
        }
    } else {
        match r.name() {
            Some(n) => Ok(Some((n.to_string(), 1.0))),
            None => {
                notes.push(format!(
                    "line {}: {} has no name and there is no map: skipped",
                    r.line,
                    r.rsp_label()
                ));
                return Ok(None);
            }
        }
    }
}

/// Why no record of `f` became a channel: no map, no record with the chosen reference, or
/// no record matching an entry of the map.
fn nothing_assigned(
    f: &UffFile,
    mapped: bool,
    entries: &[MapEntry],
    used: &[bool],
    other_refs: Vec<String>,
) -> Error {
    unassigned(if !mapped {
        Unassigned::NoMatchingNames
    } else if !other_refs.is_empty() && used.iter().all(|u| !u) {
        Unassigned::NoChosenReference {
            references: other_refs,
        }
    } else {
        Unassigned::NoMapMatch {
            records: f
                .functions
                .iter()
                .filter(|r| r.func_type == 4)
                .map(|r| format!("{} `{}`", r.rsp_label(), r.name().unwrap_or("")))
                .collect(),
            map: entries.iter().map(entry_label).collect(),
        }
    })
}

fn empty_set() -> FrfSet {
    FrfSet::new(Vec::new(), "measured", 0.0, 0)
}

/// A mode of the model's own modal analysis (the model side is a scenario) and how well
/// the test set-up sees it.
#[derive(Debug, Clone, serde::Serialize)]
pub struct AnalysisMode {
    pub label: String,
    /// The element deforming most (largest share of strain energy), e.g. "D rot x 62 %".
    pub main_deflection: String,
    pub frequency_hz: f64,
    pub damping_ratio: f64,
    /// Per model channel: the mode's term of the modal superposition at its own frequency
    /// as a share of |H| there (0–1). A mode below [`OBSERVABLE_SHARE`] on every compared
    /// channel is drowned by its neighbours for this excitation and these sensors: no fit
    /// of a real measurement can be expected to find it.
    pub share: Vec<f64>,
    /// Filled by [`correlate`]: the largest share over the compared channels, where, and the
    /// validation-table row (0-based) the mode ended up in.
    pub observability: f64,
    pub best_channel: String,
    pub pair: Option<usize>,
    /// Filled by [`correlate`]: "paired", "not observable", "heavily damped", "not fitted: <why>"
    /// (the fit could not estimate the mode: too few lines, no stable pole) or "NOT PAIRED"
    /// (both fits found it, no test mode matches it in MAC and frequency).
    pub status: String,
}

/// Smallest share of |H| at its frequency (on the best channel) for a model mode to count as
/// observable by the test set-up (a pre-test criterion; see docs/validation.md).
pub const OBSERVABLE_SHARE: f64 = 0.10;

/// Poles with more damping are discarded by the modal fit (non-physical or unresolvable).
pub const MAX_FIT_DAMPING: f64 = 0.2;

/// The model side of a comparison.
#[derive(Debug, Clone)]
pub struct ModelSide {
    pub frf: FrfSet,
    /// What it is, in words.
    pub what: String,
    /// The modal analysis when the model side is a scenario (empty otherwise), oscillating
    /// modes in the band.
    pub analysis: Vec<AnalysisMode>,
    /// Sensor positions and axes when the model side is a scenario (empty otherwise).
    pub sensors: Vec<SensorGeometry>,
}

/// Where a model sensor sits (design position, global frame, m) and what it measures.
#[derive(Debug, Clone, serde::Serialize)]
pub struct SensorGeometry {
    pub name: String,
    pub position_m: [f64; 3],
    pub axis: [f64; 3],
}

/// The model side from a file that needs no rig: a `frf.json` or a recording (`.mcap`, FRFs
/// as its analysis settings say). A scenario (`.toml`) needs its rig's linear input:
/// `carvib_rig::model_side` reads all three and calls [`linear_model_side`] for it.
pub fn model_side_of_file(path: &Path) -> Result<ModelSide> {
    let plain = |(frf, what): (FrfSet, String)| ModelSide {
        frf,
        what,
        analysis: Vec::new(),
        sensors: Vec::new(),
    };
    let ext = path
        .extension()
        .map(|e| e.to_string_lossy().to_ascii_lowercase())
        .unwrap_or_default();
    match ext.as_str() {
        "json" => Ok(plain((
            carvib_signal::read_frf_json(path).map_err(|cause| Error::FrfFile {
                path: path.to_path_buf(),
                cause,
            })?,
            format!("FRF file {}", path.display()),
        ))),
        "mcap" => {
            let rec = carvib_record::read_recording(path, None)?;
            let s = crate::AnalysisSettings::from_recording(&rec)?;
            let mut w = Vec::new();
            let set = crate::recording_frf(&rec, &s, &crate::Overrides::default(), &mut w)?;
            Ok(plain((set, format!("recording {}", path.display()))))
        }
        _ => Err(Error::UnknownModelSide {
            path: path.to_path_buf(),
        }),
    }
}

/// The model side of scenario `sc` read from `path`: linear FRFs of its model driven by
/// `input` (its rig's linear input) on the measured `lines`, friction as the scenario's
/// analysis says, and its modal analysis with each mode's observability.
pub fn linear_model_side(
    sc: &carvib_model::Scenario,
    path: &Path,
    input: &carvib_mech::frf::FrfInput,
    lines: &[f64],
) -> Result<ModelSide> {
    let mech = carvib_mech::Mechanism::new(&sc.model)?;
    let grid: Vec<f64> = lines.iter().copied().filter(|&f| f > 0.0).collect();
    if grid.len() < 8 {
        return Err(Error::TooFewMeasuredLines {
            found: grid.len(),
            needed: 8,
        });
    }
    let lin = mech.linearize(sc.analysis.friction);
    let set = carvib_mech::frf::linear_frf(&mech, &lin, input, &grid);
    let analysis = observability(&mech, &lin, input, &set, &grid);
    Ok(ModelSide {
        frf: set,
        what: format!(
            "linear FRFs of {} ({:?} friction) on the measured lines",
            path.display(),
            sc.analysis.friction
        ),
        analysis,
        sensors: sc
            .model
            .sensors
            .iter()
            .map(|s| SensorGeometry {
                name: s.name.clone(),
                position_m: [s.point.x, s.point.y, s.point.z],
                axis: [s.axis.x, s.axis.y, s.axis.z],
            })
            .collect(),
    })
}

/// The oscillating modes inside the lines' range with their share of |H| per channel.
fn observability(
    mech: &carvib_mech::Mechanism,
    lin: &carvib_mech::linear::Linearization,
    input: &carvib_mech::frf::FrfInput,
    set: &FrfSet,
    grid: &[f64],
) -> Vec<AnalysisMode> {
    let rows = mech.sensor_rows(lin);
    let (lo, hi) = (grid[0], grid[grid.len() - 1]);
    let Ok(modes) = mech.try_modes(lin) else {
        return Vec::new(); // no modal analysis: the comparison goes on without it
    };
    let keep: Vec<usize> = (0..modes.len())
        .filter(|&i| {
            let m = &modes[i];
            !m.overdamped && m.frequency_hz >= lo && m.frequency_hz <= hi
        })
        .collect();
    let mut out: Vec<AnalysisMode> = keep
        .iter()
        .map(|&i| AnalysisMode {
            label: modes[i].label.clone(),
            main_deflection: modes[i]
                .strain_energy
                .first()
                .map(|e| format!("{} {:.0} %", e.element, 100.0 * e.share))
                .unwrap_or_default(),
            status: String::new(),
            frequency_hz: modes[i].frequency_hz,
            damping_ratio: modes[i].damping_ratio,
            share: Vec::new(),
            observability: 0.0,
            best_channel: String::new(),
            pair: None,
        })
        .collect();
    for c in &set.channels {
        let Some(row) = rows.iter().find(|r| r.name == c.name) else {
            for a in &mut out {
                a.share.push(0.0);
            }
            continue;
        };
        // each mode's term at its own frequency, and |H| there
        let at: Vec<f64> = keep.iter().map(|&i| modes[i].frequency_hz).collect();
        let h =
            carvib_mech::frf::linear_frf_values(mech, lin, input, std::slice::from_ref(row), &at)
                .remove(0);
        let mc = carvib_mech::frf::modal_contributions(mech, lin, input, row, &at);
        for (k, &i) in keep.iter().enumerate() {
            let term = mc[i].values[k].norm();
            let total = h[k].norm();
            out[k].share.push(if total > 0.0 {
                (term / total).min(1.0)
            } else {
                0.0
            });
        }
    }
    out
}

/// A measured CSV: header `frequency_hz,<name>_re,<name>_im,...` (carvib's frf.csv) or
/// `<name>_mag,<name>_phase_deg`; `#` lines are comments, `# unit: g/N` sets the unit
/// (default m/s^2/N); the map's `name` entries rename columns, their sign applies.
pub fn measured_from_csv(text: &str, map: Option<&ChannelMap>) -> Result<Measured> {
    let table = CsvTable::split(text);
    let mut unit = table.unit.clone();
    if let Some(u) = map.and_then(|m| m.units.as_ref()) {
        if let (Some(r), Some(e)) = (&u.response, &u.excitation) {
            unit = format!("{r}/{e}");
        } else if let Some(r) = &u.response {
            unit = format!("{r}/N");
        }
    }
    let Some(h) = &table.header else {
        return Err(if text.trim().is_empty() {
            Error::EmptyFile {
                at: Location::default(),
                bytes: text.len(),
            }
        } else {
            csv_err(None, CsvProblem::NoHeader)
        });
    };
    let names = csv_channel_names(h, table.header_line)?;
    let f: Vec<f64> = table
        .rows
        .iter()
        .map(|(l, r)| csv_number(*l, r, 0))
        .collect::<Result<_>>()?;
    csv_check_increasing(&f, &table.rows)?;
    let mut m = Measured {
        frf: empty_set(),
        origin: Vec::new(),
        unused_map_entries: Vec::new(),
        encoding: String::new(),
        mapped: map.is_some_and(|m| !m.channel.is_empty()),
        notes: Vec::new(),
    };
    for n in &names {
        let (sensor, sign) =
            match map.and_then(|m| m.channel.iter().find(|c| c.name.as_deref() == Some(n))) {
                Some(c) => (c.sensor.clone(), c.sign),
                None => (n.clone(), 1.0),
            };
        let vals = csv_channel_values(h, &table.rows, n, sign)?;
        m.origin.push(format!("column {n} [{unit}] → {sensor}"));
        m.frf
            .channels
            .push(FrfChannel::from_complex(&sensor, &unit, f.clone(), &vals));
    }
    Ok(m)
}

/// A measured CSV cut into its parts: the `# unit:` comment, the header and the data rows
/// (1-based line, cells).
struct CsvTable<'a> {
    unit: String,
    header: Option<Vec<String>>,
    header_line: usize,
    rows: Vec<(usize, Vec<&'a str>)>,
}

impl<'a> CsvTable<'a> {
    fn split(text: &'a str) -> Self {
        let mut t = CsvTable {
            unit: "m/s^2/N".to_string(),
            header: None,
            header_line: 0,
            rows: Vec::new(),
        };
        for (i, l) in text.lines().enumerate() {
            let l = l.trim();
            if l.is_empty() {
                continue;
            }
            if let Some(c) = l.strip_prefix('#') {
                if let Some(u) = c.trim().strip_prefix("unit:") {
                    t.unit = u.trim().to_string();
                }
                continue;
            }
            if t.header.is_none() {
                t.header = Some(l.split(',').map(|s| s.trim().to_string()).collect());
                t.header_line = i + 1;
            } else {
                t.rows
                    .push((i + 1, l.split(',').map(|s| s.trim()).collect()));
            }
        }
        t
    }
}

/// A CSV problem at `line` (none: the whole table); the file is added by [`read_measured`].
fn csv_err(line: Option<usize>, problem: CsvProblem) -> Error {
    Error::Csv {
        at: Location::default().at_line(line),
        problem,
    }
}

/// The channel names of header `h` (from `<name>_re` / `<name>_mag` columns), after checking
/// the frequency column and that no column repeats.
fn csv_channel_names(h: &[String], header_line: usize) -> Result<Vec<String>> {
    let freq = h[0].to_ascii_lowercase();
    if ![
        "frequency_hz",
        "frequency",
        "freq",
        "f",
        "f_hz",
        "frequency [hz]",
        "freq_hz",
    ]
    .contains(&freq.as_str())
    {
        return Err(csv_err(
            Some(header_line),
            CsvProblem::NotFrequency {
                column: h[0].clone(),
            },
        ));
    }
    for (k, c) in h.iter().enumerate() {
        if let Some(j) = h[..k].iter().position(|d| d == c) {
            return Err(csv_err(
                Some(header_line),
                CsvProblem::DuplicateColumn {
                    column: c.clone(),
                    first: j + 1,
                    second: k + 1,
                },
            ));
        }
    }
    let mut names: Vec<String> = Vec::new();
    for c in h.iter().skip(1) {
        for suf in ["_re", "_mag"] {
            if let Some(n) = c.strip_suffix(suf) {
                if !names.contains(&n.to_string()) {
                    names.push(n.to_string());
                }
            }
        }
    }
    if names.is_empty() {
        return Err(csv_err(None, CsvProblem::NoChannelColumns));
    }
    Ok(names)
}

/// Cell `k` (0-based) of row `r` at `line` as a finite number.
fn csv_number(line: usize, r: &[&str], k: usize) -> Result<f64> {
    let s = r.get(k).copied().unwrap_or("");
    let v: f64 = s.parse().map_err(|_| {
        csv_err(
            Some(line),
            CsvProblem::NotANumber {
                column: k + 1,
                text: s.to_string(),
            },
        )
    })?;
    if !v.is_finite() {
        return Err(csv_err(Some(line), CsvProblem::NotFinite { column: k + 1 }));
    }
    Ok(v)
}

fn csv_check_increasing(f: &[f64], rows: &[(usize, Vec<&str>)]) -> Result<()> {
    for k in 1..f.len() {
        if f[k] <= f[k - 1] {
            return Err(csv_err(
                Some(rows[k].0),
                CsvProblem::NotIncreasing {
                    frequency_hz: f[k],
                    previous_hz: f[k - 1],
                    previous_line: rows[k - 1].0,
                },
            ));
        }
    }
    Ok(())
}

/// Channel `n`'s complex values times `sign`, from its `_re`/`_im` columns or else its
/// `_mag`/`_phase_deg` columns.
fn csv_channel_values(
    h: &[String],
    rows: &[(usize, Vec<&str>)],
    n: &str,
    sign: f64,
) -> Result<Vec<Complex64>> {
    let col = |c: String| h.iter().position(|d| *d == c);
    if let (Some(a), Some(b)) = (col(format!("{n}_re")), col(format!("{n}_im"))) {
        return rows
            .iter()
            .map(|(l, r)| Ok(Complex64::new(csv_number(*l, r, a)?, csv_number(*l, r, b)?) * sign))
            .collect();
    }
    let (Some(a), Some(b)) = (col(format!("{n}_mag")), col(format!("{n}_phase_deg"))) else {
        return Err(csv_err(
            None,
            CsvProblem::ChannelColumns {
                channel: n.to_string(),
            },
        ));
    };
    rows.iter()
        .map(|(l, r)| {
            Ok(
                Complex64::from_polar(csv_number(*l, r, a)?, csv_number(*l, r, b)?.to_radians())
                    * sign,
            )
        })
        .collect()
}

/// Measured FRFs for a fit, read as `carvib compare` reads them: `file` (UFF or CSV) through
/// the channel map at `map` if any, converted to the model's FRF `unit`; a file that yields
/// no channel is refused.
pub fn read_measured_frf(file: &Path, map: Option<&Path>, unit: &str) -> Result<FrfSet> {
    let map = map.map(ChannelMap::load).transpose()?;
    let m = read_measured(file, map.as_ref())?;
    let set = convert_units(m.frf, unit)?;
    if set.channels.is_empty() {
        return Err(Error::NoChannel {
            path: file.to_path_buf(),
        });
    }
    Ok(set)
}

/// Reads a measured file: `.uff`/`.unv`/`.uf` (or any file starting with a `-1` line) as UFF,
/// otherwise CSV.
pub fn read_measured(path: &Path, map: Option<&ChannelMap>) -> Result<Measured> {
    let b = std::fs::read(path).map_err(crate::error::io(path))?;
    if b.iter().all(|c| c.is_ascii_whitespace()) {
        return Err(Error::EmptyFile {
            at: Location::file(path),
            bytes: b.len(),
        });
    }
    let head = String::from_utf8_lossy(&b[..b.len().min(200)]).to_string();
    let ext = path
        .extension()
        .map(|e| e.to_string_lossy().to_ascii_lowercase())
        .unwrap_or_default();
    let is_uff = ["uff", "unv", "uf"].contains(&ext.as_str())
        || head
            .lines()
            .find(|l| !l.trim().is_empty())
            .map(|l| l.trim() == "-1")
            == Some(true);
    let r = if is_uff {
        let f = crate::uff::parse_uff(&b).map_err(|e| e.in_file(path))?;
        measured_from_uff(&f, map)
    } else {
        let t = match String::from_utf8(b) {
            Ok(t) => t,
            Err(e) => crate::uff::decode_windows_1252(e.as_bytes()),
        };
        measured_from_csv(&t, map)
    };
    r.map_err(|e| e.in_file(path))
}

/// carvib's FRFs as UFF 58 records (complex double, ASCII unless `binary`): response node
/// = channel index + 1, direction +Z, reference node 0 +Z (the input), ID line 1 the
/// sensor name, ID line 2 the input name; units from the channel's unit.
pub fn frf_to_uff(set: &FrfSet, binary: bool) -> Result<Vec<Uff58>> {
    let mut v = Vec::new();
    for (i, c) in set.channels.iter().enumerate() {
        let (r, e) = parse_frf_unit(&c.unit).ok_or_else(|| Error::NoUffUnit {
            channel: c.name.clone(),
            unit: c.unit.clone(),
        })?;
        let keep: Vec<usize> = (0..c.frequency_hz.len())
            .filter(|&k| c.re[k].is_finite() && c.im[k].is_finite())
            .collect();
        let mut u = Uff58::frf(
            &c.name,
            keep.iter().map(|&k| c.frequency_hz[k]).collect(),
            keep.iter()
                .map(|&k| Complex64::new(c.re[k], c.im[k]))
                .collect(),
        );
        u.binary = binary;
        u.rsp_node = i as i64 + 1;
        u.ref_node = 0;
        u.id[1] = set.input_name.clone().unwrap_or_else(|| "NONE".into());
        u.id[2] = "carvib".into();
        let (label, sdt, ustr) = match r.quantity {
            Quantity::Acceleration => ("Acceleration", 12, "m/s^2"),
            Quantity::Velocity => ("Velocity", 11, "m/s"),
            _ => ("Displacement", 8, "m"),
        };
        u.ordinate_axis.label = label.into();
        u.ordinate_axis.spec_data_type = sdt;
        u.ordinate_axis.unit_label = ustr.into();
        let _ = e;
        // the values in SI
        let k = r.to_si / e.to_si;
        u.data.iter_mut().for_each(|x| *x *= k);
        v.push(u);
    }
    Ok(v)
}

/// Complex linear interpolation of a channel onto `f` (None outside its range).
fn interp(c: &FrfChannel, f: &[f64]) -> Vec<Option<Complex64>> {
    let x = &c.frequency_hz;
    f.iter()
        .map(|&t| {
            if x.is_empty() || t < x[0] - 1e-9 || t > x[x.len() - 1] + 1e-9 {
                return None;
            }
            let j = x.partition_point(|&v| v < t);
            if j < x.len() && (x[j] - t).abs() <= 1e-9 * t.abs().max(1.0) {
                return Some(Complex64::new(c.re[j], c.im[j]));
            }
            if j == 0 {
                return Some(Complex64::new(c.re[0], c.im[0]));
            }
            let j = j.min(x.len() - 1);
            let (a, b) = (j - 1, j);
            let w = (t - x[a]) / (x[b] - x[a]);
            Some(
                Complex64::new(c.re[a], c.im[a]) * (1.0 - w) + Complex64::new(c.re[b], c.im[b]) * w,
            )
        })
        .collect()
}

/// Options of [`correlate`].
#[derive(Debug, Clone)]
pub struct CorrelationOptions {
    /// Band compared (default: the overlap of both sides, above 0.5 Hz·line).
    pub band_hz: Option<(f64, f64)>,
    /// Lowest MAC of a pair (default 0.5).
    pub min_mac: f64,
    /// Largest |Δf|/f of a pair (default 0.25).
    pub max_df: f64,
    /// Plots on a logarithmic frequency axis (default true).
    pub log_frequency: bool,
}

impl Default for CorrelationOptions {
    fn default() -> Self {
        CorrelationOptions {
            band_hz: None,
            min_mac: 0.5,
            max_df: 0.25,
            log_frequency: true,
        }
    }
}

/// One paired mode (validation table row).
#[derive(Debug, Clone, serde::Serialize)]
pub struct ModePair {
    /// The model mode's label and main deflection from the model's modal analysis (empty
    /// when the model side is not a scenario).
    pub label: String,
    pub main_deflection: String,
    pub test: usize,
    pub model: usize,
    pub f_test_hz: f64,
    pub f_model_hz: f64,
    pub df_hz: f64,
    pub df_percent: f64,
    pub zeta_test: f64,
    pub zeta_model: f64,
    pub mac: f64,
    /// The estimator of the test and of the model mode ([`FittedMode::estimator`]).
    pub estimator_test: String,
    pub estimator_model: String,
}

/// Relative amplitude at one paired mode and channel.
#[derive(Debug, Clone, serde::Serialize)]
pub struct AmplitudeRow {
    pub pair: usize,
    pub channel: String,
    pub test_abs_imag: f64,
    pub model_abs_imag: f64,
    /// model |Im H| at its peak in % of the test's at its peak.
    pub model_percent_of_test: f64,
}

#[derive(Debug, Clone, serde::Serialize)]
pub struct FracRow {
    pub channel: String,
    pub frac: f64,
}

#[derive(Debug, Clone, serde::Serialize)]
pub struct FittedMode {
    pub frequency_hz: f64,
    pub damping_ratio: f64,
    pub stable_orders: usize,
    /// Which estimator gave the mode: [`GLOBAL_ESTIMATOR`] or [`LOCAL_ESTIMATOR`] (with its
    /// band).
    pub estimator: String,
    pub shape_re: Vec<f64>,
    pub shape_im: Vec<f64>,
}

/// The sub-band LSCF poles with LSFD residues.
pub const GLOBAL_ESTIMATOR: &str = "global LSCF + LSFD";
/// [`carvib_signal::fit_local`]: poles and residues refined over the mode's own band.
pub const LOCAL_ESTIMATOR: &str = "local";
/// Fitted modes with a damping ratio in this range are re-estimated by the local estimator:
/// their half-power bands (≥ 10 % of f) overlap their neighbours' and the heavily damped
/// modes' skirts, which the global fit's real residual terms do not describe, so its residues
/// (the shapes) come out mixed. Above 12 % the local band (±2.5 ζ f) spans more than a factor
/// 1.8 and is no longer local: such modes keep the global estimate.
pub const LOCAL_FIT_DAMPING: (f64, f64) = (0.05, 0.12);

fn fitted(m: &Mode, estimator: &str) -> FittedMode {
    let s = m.shape();
    FittedMode {
        frequency_hz: m.frequency_hz,
        damping_ratio: m.damping_ratio,
        stable_orders: m.stable_orders,
        estimator: estimator.to_string(),
        shape_re: s.iter().map(|c| c.re).collect(),
        shape_im: s.iter().map(|c| c.im).collect(),
    }
}

/// Everything `carvib compare` reports (compare.json).
#[derive(Debug, Clone, serde::Serialize)]
pub struct Correlation {
    pub unit: String,
    /// The measured file's FRF unit (the overlays are drawn in it), e.g. "g/N".
    pub measured_unit: String,
    /// The UFF file's text encoding as read ("UTF-8", "Windows-1252"; empty for CSV).
    pub encoding: String,
    pub band_hz: (f64, f64),
    /// The shared channels, in the order of the shapes.
    pub channels: Vec<String>,
    pub channel_origin: Vec<String>,
    pub test_modes: Vec<FittedMode>,
    pub model_modes: Vec<FittedMode>,
    /// The model's modal analysis (model side a scenario), with observability and pairing.
    pub analysis_modes: Vec<AnalysisMode>,
    /// MAC[test][model].
    pub mac: Vec<Vec<f64>>,
    pub pairs: Vec<ModePair>,
    pub unpaired_test: Vec<usize>,
    pub unpaired_model: Vec<usize>,
    pub amplitudes: Vec<AmplitudeRow>,
    pub frac: Vec<FracRow>,
    /// Model sensors without a measured channel.
    pub unmeasured_sensors: Vec<String>,
    /// Measured channels that are not model sensors.
    pub unmatched_measured: Vec<String>,
    /// Map entries (`[[channel]]`) that matched no record of the file.
    pub unused_map_entries: Vec<String>,
    /// The sub-bands of both modal fits, with the reason where a band was not fitted.
    pub fit_bands: Vec<FitBand>,
    pub notes: Vec<String>,
    /// The two FRF sets on the common lines (not in compare.json).
    #[serde(skip)]
    pub test: FrfSet,
    #[serde(skip)]
    pub model: FrfSet,
    /// Plots on a logarithmic frequency axis.
    #[serde(skip)]
    pub log_frequency: bool,
    /// Position and axis of each compared channel's model sensor (empty when the model side
    /// is not a scenario): the geometry of shapes_*.uff.
    pub channel_geometry: Vec<SensorGeometry>,
}

fn kind_of(unit: &str) -> FrfKind {
    match parse_frf_unit(unit).map(|u| u.0.quantity) {
        Some(Quantity::Velocity) => FrfKind::Mobility,
        Some(Quantity::Displacement) => FrfKind::Receptance,
        _ => FrfKind::Accelerance,
    }
}

/// One sub-band of the modal fit of one side and what came of it (compare.json `fit_bands`).
#[derive(Debug, Clone, serde::Serialize)]
pub struct FitBand {
    /// "test" or "model".
    pub side: String,
    /// The band whose modes are kept (its core), Hz.
    pub core_hz: (f64, f64),
    /// The band fitted (the core with 25 % margins), Hz.
    pub fit_hz: (f64, f64),
    /// Lines in the fitted band, the fewest the fit can use, the highest model order used.
    pub lines: usize,
    pub lines_needed: usize,
    pub highest_order: usize,
    /// Modes kept from this band (0 when not fitted).
    pub modes: usize,
    /// Why the band was not fitted ("22 lines in 1.44–4.38 Hz, need ≥ 14: use a finer
    /// resolution"); `None` when it was.
    pub not_fitted: Option<String>,
    /// The band's stabilisation diagram, poles in its core (stabilisation_<side>.svg).
    #[serde(skip)]
    pub diagram: Vec<carvib_plot::DiagramPole>,
}

/// The diagram's poles in `core`, classed against the order below (tolerances of `o`).
fn classify(
    d: &carvib_signal::StabilisationDiagram,
    o: &ModalFitOptions,
    core: (f64, f64),
) -> Vec<carvib_plot::DiagramPole> {
    use carvib_plot::PoleClass;
    let mut out = Vec::new();
    let mut prev: &[(f64, f64, Complex64)] = &[];
    for (order, cur) in d {
        for &(f, z, _) in cur {
            let fmatch: Vec<&(f64, f64, Complex64)> = prev
                .iter()
                .filter(|p| (f - p.0).abs() <= o.freq_tolerance * f)
                .collect();
            let class = if fmatch.is_empty() {
                PoleClass::New
            } else if fmatch
                .iter()
                .any(|p| (z - p.1).abs() <= o.damping_tolerance * z)
            {
                PoleClass::Stable
            } else {
                PoleClass::Frequency
            };
            if f >= core.0 && f < core.1 {
                out.push(carvib_plot::DiagramPole {
                    frequency_hz: f,
                    order: *order,
                    class,
                });
            }
        }
        prev = cur;
    }
    out
}

/// Modal-fit options of `carvib compare` for one band of `unit`: orders 4..=40 (fewer when
/// the band has fewer lines), stability within 0.5 % in frequency and 20 % in damping over
/// ≥ 4 orders (measured damping scatters more between orders than frequency).
fn fit_options(unit: &str, lo: f64, hi: f64) -> ModalFitOptions {
    ModalFitOptions {
        f_lo_hz: lo,
        f_hi_hz: hi,
        frf_kind: kind_of(unit),
        damping_tolerance: 0.2,
        min_stable: 4,
        max_order: 40,
        max_damping: MAX_FIT_DAMPING,
        order_from_lines: true,
        // damped poles (ζ 5–9 %) wander ~1 % between orders at 2 % noise
        freq_tolerance_per_damping: 0.15,
        ..Default::default()
    }
}

/// LSCF fit in sub-bands (edges a factor ~2 apart, each fitted with 25 % margins on both
/// sides, modes kept in its core): one fit over a wide band resolves the low modes poorly.
/// The model order of each band follows its lines (a 0.125 Hz grid has 24 lines in
/// 1.4–4.4 Hz: orders up to 22); a band with too few lines is reported, not dropped.
fn fit(set: &FrfSet, lo: f64, hi: f64, side: &str) -> Result<(Vec<Mode>, Vec<FitBand>)> {
    let Some(c0) = set.channels.first() else {
        return Ok((Vec::new(), Vec::new()));
    };
    let vals: Vec<Vec<Complex64>> = set.channels.iter().map(|c| c.values()).collect();
    let refs: Vec<&[Complex64]> = vals.iter().map(|v| v.as_slice()).collect();
    let lo = lo.max(1e-3);
    let n = ((hi / lo).ln() / 2f64.ln()).ceil().max(1.0) as usize;
    let r = (hi / lo).powf(1.0 / n as f64);
    let mut out: Vec<Mode> = Vec::new();
    let mut bands = Vec::new();
    for k in 0..n {
        let (a, b) = (lo * r.powi(k as i32), lo * r.powi(k as i32 + 1));
        let count = |l: f64, h: f64| {
            c0.frequency_hz
                .iter()
                .filter(|&&f| f >= l && f <= h && f > 0.0)
                .count()
        };
        let (mut fl, mut fh) = ((a / 1.25).max(lo), (b * 1.25).min(hi));
        // Adaptive margins: on a coarse grid the fitted band grows (×1.1 a step on both
        // sides, within the compared band) until it holds the lines for orders up to ~2×
        // the minimum; its modes are still kept in the core only.
        let want = fit_options(&c0.unit, fl, fh).lines_needed() + 10;
        while count(fl, fh) < want && (fl > lo || fh < hi) && fh / fl < 8.0 * b / a {
            fl = (fl / 1.1).max(lo);
            fh = (fh * 1.1).min(hi);
        }
        let opts = fit_options(&c0.unit, fl, fh);
        let lines = count(fl, fh);
        let mut band = FitBand {
            side: side.to_string(),
            core_hz: (a, b),
            fit_hz: (opts.f_lo_hz, opts.f_hi_hz),
            lines,
            lines_needed: opts.lines_needed(),
            highest_order: opts.highest_order(lines),
            modes: 0,
            not_fitted: None,
            diagram: Vec::new(),
        };
        if lines < opts.lines_needed() {
            band.not_fitted = Some(format!(
                "{lines} lines in {:.2}–{:.2} Hz, need ≥ {}: use a finer resolution",
                opts.f_lo_hz,
                opts.f_hi_hz,
                opts.lines_needed()
            ));
            bands.push(band);
            continue;
        }
        match fit_modes_with_diagram(&c0.frequency_hz, &refs, &opts) {
            Ok((v, d)) => {
                band.diagram = classify(&d, &opts, (a, b));
                for m in v {
                    let last = k + 1 == n;
                    if m.frequency_hz >= a && (m.frequency_hz < b || last && m.frequency_hz <= b) {
                        out.push(m);
                        band.modes += 1;
                    }
                }
            }
            Err(cause) if cause.is_bad_input() => {
                return Err(Error::BadFitInput {
                    side: side.to_string(),
                    cause,
                })
            }
            Err(e) => {
                band.not_fitted = Some(format!(
                    "fit of {:.2}–{:.2} Hz failed: {e}",
                    opts.f_lo_hz, opts.f_hi_hz
                ))
            }
        }
        bands.push(band);
    }
    out.sort_by(|a, b| a.frequency_hz.total_cmp(&b.frequency_hz));
    Ok((out, bands))
}

/// Re-estimates the damped modes (ζ in [`LOCAL_FIT_DAMPING`]) of a global fit with the local
/// estimator, in clusters of modes whose local bands overlap, holding the other fitted poles
/// within a factor 1.5 of the band (their skirts cross it). A refined mode must stay within
/// its own half-power half-width ζf of the global estimate, else the cluster keeps the global
/// modes (with a note). Returns the modes (sorted) and the estimator of each.
fn refine_damped(
    set: &FrfSet,
    modes: Vec<Mode>,
    side: &str,
    notes: &mut Vec<String>,
) -> (Vec<Mode>, Vec<String>) {
    let mut est = vec![GLOBAL_ESTIMATOR.to_string(); modes.len()];
    let Some(c0) = set.channels.first() else {
        return (modes, est);
    };
    let opts = carvib_signal::LocalFitOptions {
        frf_kind: kind_of(&c0.unit),
        ..Default::default()
    };
    let pole = |m: &Mode| Complex64::new(m.pole_re, m.pole_im);
    let damped: Vec<usize> = (0..modes.len())
        .filter(|&i| {
            let z = modes[i].damping_ratio;
            z >= LOCAL_FIT_DAMPING.0 && z <= LOCAL_FIT_DAMPING.1
        })
        .collect();
    // clusters of damped modes whose bands overlap (modes are sorted by frequency)
    let mut clusters: Vec<Vec<usize>> = Vec::new();
    for i in damped {
        let (lo, _) = opts.band_of(&[pole(&modes[i])]);
        match clusters.last_mut() {
            Some(c) if opts.band_of(&[pole(&modes[*c.last().unwrap()])]).1 >= lo => c.push(i),
            _ => clusters.push(vec![i]),
        }
    }
    if clusters.is_empty() {
        return (modes, est);
    }
    let vals: Vec<Vec<Complex64>> = set.channels.iter().map(|c| c.values()).collect();
    let refs: Vec<&[Complex64]> = vals.iter().map(|v| v.as_slice()).collect();
    let mut out = modes.clone();
    for c in clusters {
        let start: Vec<Complex64> = c.iter().map(|&i| pole(&modes[i])).collect();
        let (lo, hi) = opts.band_of(&start);
        let fixed: Vec<Complex64> = (0..modes.len())
            .filter(|i| !c.contains(i))
            .filter(|&i| modes[i].frequency_hz >= lo / 1.5 && modes[i].frequency_hz <= hi * 1.5)
            .map(|i| pole(&modes[i]))
            .collect();
        let list = |v: &[Mode]| {
            c.iter()
                .map(|&i| {
                    format!(
                        "{:.3} Hz ζ {:.2} %",
                        v[i].frequency_hz,
                        100.0 * v[i].damping_ratio
                    )
                })
                .collect::<Vec<_>>()
                .join(", ")
        };
        let moved = |fit: &carvib_signal::LocalFit| {
            c.iter().zip(&fit.modes[..c.len()]).find_map(|(&i, m)| {
                let (f0, z0) = (modes[i].frequency_hz, modes[i].damping_ratio);
                ((m.frequency_hz - f0).abs() > z0 * f0).then(|| {
                    format!(
                        "the {f0:.3} Hz mode moved to {:.3} Hz, beyond its half-power half-width {:.3} Hz",
                        m.frequency_hz,
                        z0 * f0
                    )
                })
            })
        };
        match carvib_signal::fit_local_searching(&c0.frequency_hz, &refs, &start, &fixed, &opts)
            .map_err(|e| e.to_string())
            .and_then(|fit| match moved(&fit) {
                Some(why) => Err(why),
                None => Ok(fit),
            }) {
            Ok(fit) => {
                let name = format!(
                    "{LOCAL_ESTIMATOR} ({:.2}–{:.2} Hz, {} lines)",
                    fit.band_hz.0, fit.band_hz.1, fit.lines
                );
                let before = list(&modes);
                for (&i, m) in c.iter().zip(&fit.modes) {
                    out[i] = Mode {
                        stable_orders: modes[i].stable_orders,
                        ..m.clone()
                    };
                    est[i] = name.clone();
                }
                let mut after = list(&out);
                if let Some(a) = &fit.added {
                    let m = &fit.modes[a.mode];
                    out.push(m.clone());
                    est.push(format!(
                        "{name}, added by the local fit (F = {:.0}, cost −{:.0} %)",
                        a.f_statistic,
                        100.0 * a.cost_drop
                    ));
                    after = format!(
                        "{after}, and a mode the global fit missed, {:.3} Hz ζ {:.2} % (F = {:.0} ≥ {:.0}, weighted cost −{:.0} % ≥ {:.0} %)",
                        m.frequency_hz,
                        100.0 * m.damping_ratio,
                        a.f_statistic,
                        carvib_signal::local_fit::ADD_POLE_F,
                        100.0 * a.cost_drop,
                        100.0 * carvib_signal::local_fit::ADD_POLE_DROP
                    );
                }
                notes.push(format!(
                    "{side} side: damped modes {before} (global fit) re-estimated by the local estimator over {:.2}–{:.2} Hz ({} lines, {} neighbouring poles held, {} background terms, weighted residual {:.2} %): {after}",
                    fit.band_hz.0,
                    fit.band_hz.1,
                    fit.lines,
                    fixed.len(),
                    opts.background_terms,
                    100.0 * fit.relative_rms,
                ));
            }
            Err(e) => notes.push(format!(
                "{side} side: local estimator refused for the damped modes {} ({e}): the global fit's values are kept",
                list(&modes)
            )),
        }
    }
    let mut k: Vec<usize> = (0..out.len()).collect();
    k.sort_by(|&a, &b| out[a].frequency_hz.total_cmp(&out[b].frequency_hz));
    (
        k.iter().map(|&i| out[i].clone()).collect(),
        k.iter().map(|&i| est[i].clone()).collect(),
    )
}

/// A warning when the measured FRFs are uniformly 9.81 times (or 1/9.81 of) the model's: the
/// median over channels and lines of |H model| / |H test| within ±15 % of g₀ or 1/g₀ — data
/// in g labelled m/s² (or the reverse). A real difference between test and model does not
/// scale every channel and line alike.
fn scale_warning(test: &FrfSet, model: &FrfSet) -> Option<String> {
    let mut r: Vec<f64> = Vec::new();
    for (t, m) in test.channels.iter().zip(&model.channels) {
        for (a, b) in t.values().iter().zip(m.values()) {
            let (x, y) = (a.norm(), b.norm());
            if x > 0.0 && y > 0.0 && x.is_finite() && y.is_finite() {
                r.push(y / x);
            }
        }
    }
    if r.len() < 8 {
        return None;
    }
    r.sort_by(|a, b| a.total_cmp(b));
    let med = r[r.len() / 2];
    let g = 9.80665;
    if (med / g - 1.0).abs() <= 0.15 {
        Some(format!("WARNING: the model's |H| is {med:.2} times the test's (median over all channels and lines), close to g = 9.81: the measurement is probably in g but labelled m/s² — check the unit label (or `[units]` in the map)"))
    } else if (med * g - 1.0).abs() <= 0.15 {
        Some(format!("WARNING: the model's |H| is 1/{:.2} of the test's (median over all channels and lines), close to 1/g: the measurement is probably in m/s² but labelled g — check the unit label (or `[units]` in the map)", 1.0 / med))
    } else {
        None
    }
}

fn nearest(f: &[f64], t: f64) -> usize {
    (0..f.len())
        .min_by(|&a, &b| (f[a] - t).abs().total_cmp(&(f[b] - t).abs()))
        .unwrap_or(0)
}

/// Correlates a measured set with a model set: units, shared channels, common lines, modal
/// fits of both, MAC pairing, tables.
pub fn correlate(
    measured: &Measured,
    side: &ModelSide,
    o: &CorrelationOptions,
) -> Result<Correlation> {
    let model = &side.frf;
    let mut notes = measured.notes.clone();
    let Some(m0) = model.channels.first() else {
        return Err(Error::NoModelChannels);
    };
    let unit = m0.unit.clone();
    let test_all = convert_units(measured.frf.clone(), &unit)?;
    let shared = SharedChannels::of(measured, model, &test_all, &mut notes)?;
    let names = &shared.names;
    let lines = common_lines(&test_all, m0, &names[0], o)?;
    let test = on_lines(&test_all, names, &lines, &unit)?;
    let modl = on_lines(model, names, &lines, &unit)?;
    let (flo, fhi) = (lines[0], lines[lines.len() - 1]);
    let (tm, test_bands) = fit(&test, flo, fhi, "test")?;
    let (mm, model_bands) = fit(&modl, flo, fhi, "model")?;
    let (tm, te) = refine_damped(&test, tm, "test", &mut notes);
    let (mm, me) = refine_damped(&modl, mm, "model", &mut notes);
    for b in test_bands.iter().chain(&model_bands) {
        // (a band without a mode of the model's analysis is only listed in fit_bands)
        let relevant = side.analysis.is_empty()
            || side
                .analysis
                .iter()
                .any(|a| a.frequency_hz >= b.core_hz.0 && a.frequency_hz <= b.core_hz.1);
        if let (Some(r), true) = (&b.not_fitted, relevant) {
            notes.push(format!(
                "{} side, modes in {:.2}–{:.2} Hz not fitted: {r}",
                b.side, b.core_hz.0, b.core_hz.1
            ));
        }
    }
    if tm.is_empty() {
        notes.push("no mode could be fitted to the measured FRFs".into());
    }
    if mm.is_empty() {
        notes.push("no mode could be fitted to the model FRFs".into());
    }
    let macm = mac_matrix(&tm, &mm);
    let (mut pairs, ut, um) = pair_modes(&tm, &mm, &te, &me, &macm, o);
    // The model's modal analysis: observability on the compared channels, and the pair
    // each mode is in (the fitted model mode within 1 % of it, the closest).
    let fits = SideFits {
        model_modes: &mm,
        model_bands: &model_bands,
        test_bands: &test_bands,
    };
    let analysis: Vec<AnalysisMode> = side
        .analysis
        .iter()
        .filter(|a| a.frequency_hz >= flo && a.frequency_hz <= fhi)
        .map(|a| analysis_mode(a, names, model, &pairs, &fits, &mut notes))
        .collect();
    for a in &analysis {
        if let Some(k) = a.pair {
            pairs[k].label = a.label.clone();
            pairs[k].main_deflection = a.main_deflection.clone();
        }
    }
    if let Some(w) = scale_warning(&test, &modl) {
        notes.push(w);
    }
    let amplitudes = amplitude_rows(&pairs, names, &lines, &test, &modl);
    let frac = names
        .iter()
        .enumerate()
        .map(|(ci, n)| {
            let a = test.channels[ci].values();
            let b = modl.channels[ci].values();
            FracRow {
                channel: n.clone(),
                frac: mac(&a, &b),
            }
        })
        .collect();
    let SharedChannels {
        names,
        origin,
        unmatched_measured,
        unmeasured_sensors,
    } = shared;
    Ok(Correlation {
        unit,
        measured_unit: measured
            .frf
            .channels
            .first()
            .map(|c| c.unit.clone())
            .unwrap_or_default(),
        encoding: measured.encoding.clone(),
        log_frequency: o.log_frequency,
        channel_geometry: names
            .iter()
            .filter_map(|n| side.sensors.iter().find(|s| &s.name == n).cloned())
            .collect(),
        band_hz: (flo, fhi),
        channels: names,
        channel_origin: origin,
        unpaired_test: (0..tm.len()).filter(|&i| ut[i]).collect(),
        unpaired_model: (0..mm.len()).filter(|&j| um[j]).collect(),
        analysis_modes: analysis,
        test_modes: tm.iter().zip(&te).map(|(m, e)| fitted(m, e)).collect(),
        model_modes: mm.iter().zip(&me).map(|(m, e)| fitted(m, e)).collect(),
        mac: macm,
        pairs,
        amplitudes,
        frac,
        unmeasured_sensors,
        unmatched_measured,
        unused_map_entries: measured.unused_map_entries.clone(),
        fit_bands: test_bands.into_iter().chain(model_bands).collect(),
        notes,
        test,
        model: modl,
    })
}

/// The channels both sides have, in the model's order, with what matched nothing.
struct SharedChannels {
    names: Vec<String>,
    /// Where each shared channel came from in the measured file.
    origin: Vec<String>,
    unmatched_measured: Vec<String>,
    unmeasured_sensors: Vec<String>,
}

impl SharedChannels {
    /// The shared channels of `measured` (converted: `test_all`) and `model`; a note for each
    /// one-sided channel and unused map entry; refused when none is shared.
    fn of(
        measured: &Measured,
        model: &FrfSet,
        test_all: &FrfSet,
        notes: &mut Vec<String>,
    ) -> Result<Self> {
        let mut names = Vec::new();
        let mut origin = Vec::new();
        for c in &model.channels {
            if let Some(k) = test_all.channels.iter().position(|t| t.name == c.name) {
                names.push(c.name.clone());
                origin.push(measured.origin.get(k).cloned().unwrap_or_default());
            }
        }
        let mut unmatched_measured = Vec::new();
        for t in &test_all.channels {
            if model.channel(&t.name).is_none() {
                notes.push(format!(
                    "measured channel {} has no model sensor: not compared",
                    t.name
                ));
                unmatched_measured.push(t.name.clone());
            }
        }
        let unmeasured_sensors: Vec<String> = model
            .channels
            .iter()
            .filter(|c| !names.contains(&c.name))
            .map(|c| c.name.clone())
            .collect();
        if !unmeasured_sensors.is_empty() {
            notes.push(format!(
                "model sensors not measured (not compared): {}",
                unmeasured_sensors.join(", ")
            ));
        }
        for e in &measured.unused_map_entries {
            notes.push(format!("map entry {e} matches no record of the file"));
        }
        if names.is_empty() {
            return Err(Error::NoPairedChannel {
                measured: test_all.channels.iter().map(|c| c.name.clone()).collect(),
                model: model.channels.iter().map(|c| c.name.clone()).collect(),
                mapped: measured.mapped,
            });
        }
        Ok(SharedChannels {
            names,
            origin,
            unmatched_measured,
            unmeasured_sensors,
        })
    }
}

/// The common lines: the measured lines (of the first shared channel, `first`) inside both
/// ranges and the band asked for, above 0 Hz; refused below 8.
fn common_lines(
    test_all: &FrfSet,
    m0: &FrfChannel,
    first: &str,
    o: &CorrelationOptions,
) -> Result<Vec<f64>> {
    let t0 = test_all.channel(first).unwrap();
    let (mlo, mhi) = (
        m0.frequency_hz.first().copied().unwrap_or(0.0),
        m0.frequency_hz.last().copied().unwrap_or(0.0),
    );
    let (tlo, thi) = (
        t0.frequency_hz.first().copied().unwrap_or(0.0),
        t0.frequency_hz.last().copied().unwrap_or(0.0),
    );
    let (lo, hi) = o.band_hz.unwrap_or((tlo.max(mlo), thi.min(mhi)));
    let lines: Vec<f64> = t0
        .frequency_hz
        .iter()
        .copied()
        .filter(|&f| {
            f >= lo - 1e-9 && f <= hi + 1e-9 && f >= mlo - 1e-9 && f <= mhi + 1e-9 && f > 0.0
        })
        .collect();
    if lines.len() < 8 {
        return Err(Error::TooFewSharedLines {
            measured_hz: (tlo, thi),
            model_hz: (mlo, mhi),
            band_hz: (lo, hi),
            found: lines.len(),
            needed: 8,
        });
    }
    Ok(lines)
}

/// `src`'s channels `names` interpolated onto `lines` (in `unit`, no Gxx); refused when a
/// value is not finite there.
fn on_lines(src: &FrfSet, names: &[String], lines: &[f64], unit: &str) -> Result<FrfSet> {
    let on = |c: &FrfChannel| -> Result<FrfChannel> {
        let v: Vec<Complex64> = interp(c, lines)
            .into_iter()
            .map(|x| x.unwrap_or(Complex64::new(f64::NAN, f64::NAN)))
            .collect();
        if v.iter().any(|x| !x.re.is_finite() || !x.im.is_finite()) {
            return Err(Error::NonFiniteFrf {
                channel: c.name.clone(),
            });
        }
        Ok(FrfChannel::from_complex(&c.name, unit, lines.to_vec(), &v))
    };
    let mut s = src.clone();
    s.channels = names
        .iter()
        .map(|n| on(src.channel(n).unwrap()))
        .collect::<Result<_>>()?;
    s.gxx = None;
    Ok(s)
}

/// MAC of every test mode (rows) with every model mode (columns).
fn mac_matrix(tm: &[Mode], mm: &[Mode]) -> Vec<Vec<f64>> {
    let ts: Vec<Vec<Complex64>> = tm.iter().map(|m| m.shape()).collect();
    let ms: Vec<Vec<Complex64>> = mm.iter().map(|m| m.shape()).collect();
    ts.iter()
        .map(|a| ms.iter().map(|b| mac(a, b)).collect())
        .collect()
}

/// Pairing: best MAC first, one to one, within the frequency window. The pairs by test
/// frequency (no label yet) and which test and model modes stay unpaired.
fn pair_modes(
    tm: &[Mode],
    mm: &[Mode],
    te: &[String],
    me: &[String],
    macm: &[Vec<f64>],
    o: &CorrelationOptions,
) -> (Vec<ModePair>, Vec<bool>, Vec<bool>) {
    let mut cand: Vec<(f64, usize, usize)> = Vec::new();
    for (i, row) in macm.iter().enumerate() {
        for (j, &v) in row.iter().enumerate() {
            let df = (mm[j].frequency_hz - tm[i].frequency_hz).abs() / tm[i].frequency_hz;
            if v >= o.min_mac && df <= o.max_df {
                cand.push((v - df, i, j)); // MAC first, closer frequency breaks near-ties
            }
        }
    }
    cand.sort_by(|a, b| b.0.total_cmp(&a.0));
    let (mut ut, mut um) = (vec![true; tm.len()], vec![true; mm.len()]);
    let mut pairs = Vec::new();
    for (_, i, j) in cand {
        if ut[i] && um[j] {
            ut[i] = false;
            um[j] = false;
            let (ft, fm) = (tm[i].frequency_hz, mm[j].frequency_hz);
            pairs.push(ModePair {
                label: String::new(),
                main_deflection: String::new(),
                test: i,
                model: j,
                f_test_hz: ft,
                f_model_hz: fm,
                df_hz: fm - ft,
                df_percent: 100.0 * (fm - ft) / ft,
                zeta_test: tm[i].damping_ratio,
                zeta_model: mm[j].damping_ratio,
                mac: macm[i][j],
                estimator_test: te[i].clone(),
                estimator_model: me[j].clone(),
            });
        }
    }
    pairs.sort_by(|a, b| a.f_test_hz.total_cmp(&b.f_test_hz));
    (pairs, ut, um)
}

/// What the fits of the two sides found, for the status of the model's analysis modes.
struct SideFits<'a> {
    model_modes: &'a [Mode],
    model_bands: &'a [FitBand],
    test_bands: &'a [FitBand],
}

/// Model analysis mode `a` on the compared channels `names`: its observability, its pair
/// and its status (with a note saying why when it is not paired).
fn analysis_mode(
    a: &AnalysisMode,
    names: &[String],
    model: &FrfSet,
    pairs: &[ModePair],
    fits: &SideFits,
    notes: &mut Vec<String>,
) -> AnalysisMode {
    let (mm, model_bands, test_bands) = (fits.model_modes, fits.model_bands, fits.test_bands);
    let mut a = a.clone();
    let (mut best, mut at) = (0.0, String::new());
    for n in names {
        if let Some(k) = model.channels.iter().position(|c| &c.name == n) {
            let v = a.share.get(k).copied().unwrap_or(0.0);
            if v > best {
                best = v;
                at = n.clone();
            }
        }
    }
    a.observability = best;
    a.best_channel = at;
    a.pair = pairs
        .iter()
        .enumerate()
        .filter(|(_, p)| (p.f_model_hz - a.frequency_hz).abs() <= 0.01 * a.frequency_hz)
        .min_by(|x, y| {
            (x.1.f_model_hz - a.frequency_hz)
                .abs()
                .total_cmp(&(y.1.f_model_hz - a.frequency_hz).abs())
        })
        .map(|(k, _)| k);
    // Where the fit of either side could not estimate the mode, say so (and why).
    let near = |v: &[Mode], tol: f64| {
        v.iter()
            .any(|m| (m.frequency_hz - a.frequency_hz).abs() <= tol * a.frequency_hz)
    };
    let band_reason = |bands: &[FitBand]| {
        bands
            .iter()
            .find(|b| a.frequency_hz >= b.core_hz.0 && a.frequency_hz <= b.core_hz.1)
            .and_then(|b| b.not_fitted.clone())
    };
    let not_fitted = if a.pair.is_some() {
        None
    } else if let Some(r) = band_reason(&model_bands) {
        Some(format!("model side: {r}"))
    } else if !near(&mm, 0.01) {
        Some("model side: no stable pole within 1 % of the mode".to_string())
    } else {
        band_reason(&test_bands).map(|r| format!("test side: {r}"))
    };
    a.status = if a.pair.is_some() {
        "paired".into()
    } else if a.observability < OBSERVABLE_SHARE {
        notes.push(format!(
                "model mode {:.3} Hz ({}) is not observable by this test set-up: its share of |H| at its frequency is {:.1} % at best ({}), below {:.0} %; not expected in the test",
                a.frequency_hz,
                a.label,
                100.0 * a.observability,
                if a.best_channel.is_empty() { "-" } else { &a.best_channel },
                100.0 * OBSERVABLE_SHARE
            ));
        "not observable".into()
    } else if a.damping_ratio > MAX_FIT_DAMPING {
        notes.push(format!(
                "model mode {:.3} Hz ({}) is heavily damped (ζ {:.0} %): beyond the modal fit's limit of {:.0} %, not paired",
                a.frequency_hz,
                a.label,
                100.0 * a.damping_ratio,
                100.0 * MAX_FIT_DAMPING
            ));
        "heavily damped".into()
    } else if let Some(r) = not_fitted {
        notes.push(format!(
                "model mode {:.3} Hz ({}, observability {:.0} % at {}) is NOT FITTED ({r}): a limit of the estimation, not a finding about the structure",
                a.frequency_hz,
                a.label,
                100.0 * a.observability,
                a.best_channel
            ));
        format!("not fitted: {r}")
    } else {
        notes.push(format!(
            "model mode {:.3} Hz ({}, observability {:.0} % at {}) is NOT PAIRED with a test mode",
            a.frequency_hz,
            a.label,
            100.0 * a.observability,
            a.best_channel
        ));
        "NOT PAIRED".into()
    };
    a
}

/// |Im H| of each pair's test and model modes, at the line nearest each one's frequency, per
/// channel.
fn amplitude_rows(
    pairs: &[ModePair],
    names: &[String],
    lines: &[f64],
    test: &FrfSet,
    modl: &FrfSet,
) -> Vec<AmplitudeRow> {
    let mut amplitudes = Vec::new();
    for (p, pr) in pairs.iter().enumerate() {
        let kt = nearest(&lines, pr.f_test_hz);
        let km = nearest(&lines, pr.f_model_hz);
        for (ci, n) in names.iter().enumerate() {
            let a = test.channels[ci].im[kt].abs();
            let b = modl.channels[ci].im[km].abs();
            amplitudes.push(AmplitudeRow {
                pair: p,
                channel: n.clone(),
                test_abs_imag: a,
                model_abs_imag: b,
                model_percent_of_test: if a > 0.0 { 100.0 * b / a } else { f64::NAN },
            });
        }
    }
    amplitudes
}

impl Correlation {
    /// The tables as Markdown (compare.md).
    /// The mode-pair (validation) table, one row per pair: number, label, main deflection,
    /// f test, f model [Hz], Δf [Hz], Δf [%], ζ test, ζ model [%], MAC — formatted once
    /// here for comparison.md and the command line's table.
    pub fn pair_rows(&self) -> Vec<[String; 10]> {
        self.pairs
            .iter()
            .enumerate()
            .map(|(k, p)| {
                [
                    (k + 1).to_string(),
                    p.label.clone(),
                    p.main_deflection.clone(),
                    format!("{:.3}", p.f_test_hz),
                    format!("{:.3}", p.f_model_hz),
                    format!("{:+.3}", p.df_hz),
                    format!("{:+.2}", p.df_percent),
                    format!("{:.2}", 100.0 * p.zeta_test),
                    format!("{:.2}", 100.0 * p.zeta_model),
                    format!("{:.3}", p.mac),
                ]
            })
            .collect()
    }

    /// [`Correlation::pair_rows`] as a fixed-width text table (heading line first), each line
    /// indented by two spaces, for a terminal.
    pub fn pair_table_text(&self) -> String {
        let mut s = format!(
            "  mode {:<22} {:<16}  f test    f model    Δf [Hz]  Δf [%]  ζ test  ζ model   MAC\n",
            "label", "main deflection"
        );
        for [k, label, deflection, ft, fm, df, dfp, zt, zm, mac] in self.pair_rows() {
            let _ = writeln!(
                s,
                "  {k:>4} {label:<22} {deflection:<16} {ft:>8} {fm:>10} {df:>10} {dfp:>7} {zt:>6} % {zm:>6} % {mac:>6}"
            );
        }
        s
    }

    pub fn to_markdown(&self, title: &str) -> String {
        let mut s = format!(
            "# {title}\n\nFRF unit {} (both sides), {:.2}–{:.2} Hz, {} shared channels.\n\n",
            self.unit,
            self.band_hz.0,
            self.band_hz.1,
            self.channels.len()
        );
        let list = |v: &[String]| {
            if v.is_empty() {
                "none".to_string()
            } else {
                v.join(", ")
            }
        };
        let _ = write!(
            s,
            "Not compared — model sensors not measured: {}; measured channels without a model sensor: {}; map entries matching no record: {}.\n\n",
            list(&self.unmeasured_sensors),
            list(&self.unmatched_measured),
            list(&self.unused_map_entries)
        );
        s.push_str("## Validation table\n\n| mode | label | main deflection | f test [Hz] | f model [Hz] | Δf [Hz] | Δf [%] | ζ test [%] | ζ model [%] | MAC |\n|---:|---|---|---:|---:|---:|---:|---:|---:|---:|\n");
        for row in self.pair_rows() {
            let _ = writeln!(s, "| {} |", row.join(" | "));
        }
        if !self.unpaired_test.is_empty() || !self.unpaired_model.is_empty() {
            let f = |v: &[usize], m: &[FittedMode]| {
                v.iter()
                    .map(|&i| format!("{:.2} Hz", m[i].frequency_hz))
                    .collect::<Vec<_>>()
                    .join(", ")
            };
            let _ = writeln!(
                s,
                "\nUnpaired test modes: {}; unpaired model modes: {}.",
                if self.unpaired_test.is_empty() {
                    "none".into()
                } else {
                    f(&self.unpaired_test, &self.test_modes)
                },
                if self.unpaired_model.is_empty() {
                    "none".into()
                } else {
                    f(&self.unpaired_model, &self.model_modes)
                }
            );
        }
        if !self.analysis_modes.is_empty() {
            let _ = write!(
                s,
                "\n## Modes of the model's modal analysis\n\nObservability: the mode's share of |H| at its own frequency on the best compared channel (below {:.0} %: drowned by its neighbours for this excitation and these sensors). *Not fitted*: the modal fit could not estimate the mode (the reason follows) — a limit of the data or the estimator, not a finding; **NOT PAIRED**: both fits found modes there, no test mode matches it.\n\n| f [Hz] | ζ [%] | label | main deflection | observability [%] | best channel | validation row |\n|---:|---:|---|---|---:|---|---|\n",
                100.0 * OBSERVABLE_SHARE
            );
            for a in &self.analysis_modes {
                let row = match a.pair {
                    Some(k) => format!("{}", k + 1),
                    None if a.status == "NOT PAIRED" => "**NOT PAIRED**".into(),
                    None => a.status.clone(),
                };
                let _ = writeln!(
                    s,
                    "| {:.3} | {:.2} | {} | {} | {:.1} | {} | {row} |",
                    a.frequency_hz,
                    100.0 * a.damping_ratio,
                    a.label,
                    a.main_deflection,
                    100.0 * a.observability,
                    a.best_channel
                );
            }
        }
        s.push_str(
            "\n## Relative amplitude (model |Im H| at its peak, % of the test)\n\n| channel |",
        );
        for k in 0..self.pairs.len() {
            let _ = write!(s, " mode {} ({:.1} Hz) |", k + 1, self.pairs[k].f_test_hz);
        }
        s.push_str("\n|---|");
        s.push_str(&"---:|".repeat(self.pairs.len()));
        s.push('\n');
        for c in &self.channels {
            let _ = write!(s, "| {c} |");
            for k in 0..self.pairs.len() {
                let r = self
                    .amplitudes
                    .iter()
                    .find(|a| a.pair == k && &a.channel == c)
                    .map(|a| a.model_percent_of_test)
                    .unwrap_or(f64::NAN);
                let _ = write!(s, " {r:.0} |");
            }
            s.push('\n');
        }
        s.push_str("\n## FRAC per channel\n\n| channel | FRAC | test channel |\n|---|---:|---|\n");
        for (k, r) in self.frac.iter().enumerate() {
            let _ = writeln!(
                s,
                "| {} | {:.3} | {} |",
                r.channel,
                r.frac,
                self.channel_origin.get(k).map(|s| s.as_str()).unwrap_or("")
            );
        }
        s.push_str("\n## Fitted modes\n\n| side | # | f [Hz] | ζ [%] | stable orders | estimator |\n|---|---:|---:|---:|---:|---|\n");
        for (side, v) in [("test", &self.test_modes), ("model", &self.model_modes)] {
            for (k, m) in v.iter().enumerate() {
                let _ = writeln!(
                    s,
                    "| {side} | {} | {:.3} | {:.2} | {} | {} |",
                    k + 1,
                    m.frequency_hz,
                    100.0 * m.damping_ratio,
                    m.stable_orders,
                    m.estimator
                );
            }
        }
        if !self.notes.is_empty() {
            s.push_str("\n## Notes\n\n");
            for n in &self.notes {
                let _ = writeln!(s, "* {n}");
            }
        }
        s
    }

    /// The validation table as CSV (compare.csv): one row per pair, then one per mode of the
    /// model's modal analysis that is not paired, with its status.
    pub fn to_csv(&self) -> String {
        let q = |t: &str| format!("\"{}\"", t.replace('"', "\"\""));
        let mut s = String::from("row,status,label,main_deflection,f_test_hz,f_model_hz,df_hz,df_percent,zeta_test_percent,zeta_model_percent,mac\n");
        for (k, p) in self.pairs.iter().enumerate() {
            let _ = writeln!(
                s,
                "{},paired,{},{},{:.4},{:.4},{:.4},{:.3},{:.3},{:.3},{:.4}",
                k + 1,
                q(&p.label),
                q(&p.main_deflection),
                p.f_test_hz,
                p.f_model_hz,
                p.df_hz,
                p.df_percent,
                100.0 * p.zeta_test,
                100.0 * p.zeta_model,
                p.mac
            );
        }
        for a in self.analysis_modes.iter().filter(|a| a.pair.is_none()) {
            let _ = writeln!(
                s,
                ",{},{},{},,{:.4},,,,{:.3},",
                q(&a.status),
                q(&a.label),
                q(&a.main_deflection),
                a.frequency_hz,
                100.0 * a.damping_ratio
            );
        }
        s
    }

    /// The MAC matrix as a heat map (test modes down, model modes across).
    pub fn mac_heatmap(&self, title: &str) -> carvib_plot::Heatmap {
        carvib_plot::Heatmap {
            title: format!("MAC — {title}"),
            row_labels: self
                .test_modes
                .iter()
                .enumerate()
                .map(|(k, m)| format!("{} · {:.2} Hz", k + 1, m.frequency_hz))
                .collect(),
            col_labels: self
                .model_modes
                .iter()
                .enumerate()
                .map(|(k, m)| format!("{} · {:.2} Hz", k + 1, m.frequency_hz))
                .collect(),
            row_caption: "rows: test modes".into(),
            col_caption: "columns: model modes".into(),
            values: self.mac.clone(),
            range: [0.0, 1.0],
            decimals: 2,
        }
    }
}

/// The fixed names `carvib compare` writes (beside them, per channel, `overlay_<channel>_*`):
/// one list for the command line and the Python package, so a replace knows every file of
/// an earlier comparison.
/// (In groups: the first [`COMPARE_ALWAYS`] always written, then the two shapes files,
/// then the shapes recording.)
pub const COMPARE_FILES: [&str; 12] = [
    "compare.json",
    "compare.md",
    "compare.csv",
    "mac.svg",
    "mac.png",
    "stabilisation_test.svg",
    "stabilisation_test.png",
    "stabilisation_model.svg",
    "stabilisation_model.png",
    "shapes_test.uff",
    "shapes_model.uff",
    "shapes.mcap",
];

/// How many of [`COMPARE_FILES`] every comparison writes (tables, MAC, stabilisation).
const COMPARE_ALWAYS: usize = 9;

/// The outputs of an earlier comparison in `set`'s folder (its overlays by prefix: their
/// channels are known only after the fit).
pub fn earlier_compare_outputs(set: &carvib_record::output::OutputSet) -> Vec<String> {
    set.existing_entries()
        .into_iter()
        .filter(|n| COMPARE_FILES.contains(&n.as_str()) || n.starts_with("overlay_"))
        .collect()
}

/// Writes compare.json, compare.md, compare.csv, mac.svg/.png, stabilisation_test/_model
/// .svg/.png and per channel `overlay_<channel>_bode.svg/.png` and
/// `overlay_<channel>_imag.svg/.png` (in the measured file's unit, markers at the paired
/// modes) into `out_dir`; refuses existing files unless `overwrite`. Everything is drawn in
/// memory-checked order: a plot that cannot be drawn is refused before any file is written.
pub fn write_correlation(
    c: &Correlation,
    out_dir: &Path,
    title: &str,
    overwrite: bool,
) -> Result<Vec<PathBuf>> {
    let mut paths: Vec<PathBuf> = COMPARE_FILES[..COMPARE_ALWAYS]
        .iter()
        .map(|n| out_dir.join(n))
        .collect();
    for ch in &c.channels {
        for suf in ["bode.svg", "bode.png", "imag.svg", "imag.png"] {
            paths.push(out_dir.join(format!("overlay_{ch}_{suf}")));
        }
    }
    let with_shapes = !c.test_modes.is_empty() || !c.model_modes.is_empty();
    if with_shapes {
        let shapes = &COMPARE_FILES[COMPARE_ALWAYS..COMPARE_ALWAYS + 2];
        paths.extend(shapes.iter().map(|n| out_dir.join(n)));
    }
    let recording = crate::shapes_recording::has_shapes_recording(c);
    let mcap = out_dir.join(COMPARE_FILES[COMPARE_ALWAYS + 2]);
    let mut checked = paths.clone();
    if recording {
        checked.push(mcap.clone());
    }
    crate::check_writable(&checked, overwrite)?;
    // The plots' data are checked before anything is written (a compare.json beside
    // "no data to plot" would look like a finished comparison).
    if c.test
        .channels
        .iter()
        .chain(&c.model.channels)
        .any(|ch| ch.frequency_hz.len() < 2 || ch.frequency_hz.windows(2).any(|w| !(w[1] > w[0])))
    {
        return Err(Error::LinesNotIncreasing);
    }
    std::fs::create_dir_all(out_dir).map_err(crate::error::io(out_dir))?;
    let json = serde_json::to_string_pretty(c).map_err(|cause| Error::Serialize {
        what: "compare.json".into(),
        cause,
    })?;
    std::fs::write(&paths[0], json).map_err(crate::error::io(&paths[0]))?;
    std::fs::write(&paths[1], c.to_markdown(title)).map_err(crate::error::io(&paths[1]))?;
    std::fs::write(&paths[2], c.to_csv()).map_err(crate::error::io(&paths[2]))?;
    let mut written: Vec<PathBuf> = paths[..3].to_vec();
    if !c.test_modes.is_empty() && !c.model_modes.is_empty() {
        let h = c.mac_heatmap(title);
        for p in &paths[3..5] {
            carvib_plot::plot_heatmap(p, &h).map_err(crate::error::plot(p))?;
            written.push(p.clone());
        }
    }
    plot_stabilisation(c, title, &paths[5..9], &mut written)?;
    if with_shapes {
        let n = paths.len();
        for (p, side, modes) in [
            (&paths[n - 2], "test", &c.test_modes),
            (&paths[n - 1], "model", &c.model_modes),
        ] {
            let b = shapes_uff(c, side, modes, title)?;
            std::fs::write(p, b).map_err(crate::error::io(p))?;
            written.push(p.clone());
        }
    }
    plot_overlays(c, title, &paths[9..], &mut written)?;
    if recording {
        crate::shapes_recording::write_shapes_recording(c, &mcap, title)?;
        written.push(mcap);
    }
    Ok(written)
}

/// The stabilisation diagrams of the sides that have poles, to `paths` (test svg, png,
/// model svg, png).
fn plot_stabilisation(
    c: &Correlation,
    title: &str,
    paths: &[PathBuf],
    written: &mut Vec<PathBuf>,
) -> Result<()> {
    for (k, side) in ["test", "model"].iter().enumerate() {
        let bands: Vec<&FitBand> = c.fit_bands.iter().filter(|b| b.side == *side).collect();
        let poles: Vec<carvib_plot::DiagramPole> = bands
            .iter()
            .flat_map(|b| b.diagram.iter().copied())
            .collect();
        if poles.is_empty() {
            continue;
        }
        let set = if k == 0 { &c.test } else { &c.model };
        let fitted = if k == 0 {
            &c.test_modes
        } else {
            &c.model_modes
        };
        let sp = carvib_plot::StabilisationPlot {
            title: format!("Stabilisation diagram, {side} — {title}"),
            f_range_hz: c.band_hz,
            log_frequency: c.log_frequency && c.band_hz.0 > 0.0,
            poles,
            selected_hz: fitted.iter().map(|m| m.frequency_hz).collect(),
            indicator: mode_indicator(set),
            width: 1400,
            height: 800,
        };
        for p in &paths[2 * k..2 * k + 2] {
            carvib_plot::plot_stabilisation(p, &sp).map_err(crate::error::plot(p))?;
            written.push(p.clone());
        }
    }
    Ok(())
}

/// Test and model overlays (Bode and Im, svg and png) of each compared channel, to `paths`
/// (four per channel, in channel order).
fn plot_overlays(
    c: &Correlation,
    title: &str,
    paths: &[PathBuf],
    written: &mut Vec<PathBuf>,
) -> Result<()> {
    // overlays in the measured file's unit where it converts
    let (test, model, unit) = match (
        convert_units(c.test.clone(), &c.measured_unit),
        convert_units(c.model.clone(), &c.measured_unit),
    ) {
        (Ok(t), Ok(m)) if !c.measured_unit.is_empty() => (t, m, c.measured_unit.clone()),
        _ => (c.test.clone(), c.model.clone(), c.unit.clone()),
    };
    let markers: Vec<(f64, String)> = c
        .pairs
        .iter()
        .enumerate()
        .map(|(k, p)| (p.f_test_hz, format!("{}", k + 1)))
        .collect();
    let mut k = 0;
    for (ci, ch) in c.channels.iter().enumerate() {
        let series = vec![
            carvib_plot::Series::from_channel(&test.channels[ci]).with_label("test"),
            carvib_plot::Series::from_channel(&model.channels[ci]).with_label("model"),
        ];
        let o = carvib_plot::OverlayOptions {
            title: format!("{title} — {ch}"),
            unit: unit.clone(),
            log_frequency: c.log_frequency,
            markers: markers.clone(),
            ..Default::default()
        };
        for (i, p) in paths[k..k + 4].iter().enumerate() {
            let kind = if i < 2 {
                carvib_plot::OverlayKind::Bode
            } else {
                carvib_plot::OverlayKind::Imag
            };
            carvib_plot::plot_overlay(p, &series, kind, &o).map_err(crate::error::plot(p))?;
            written.push(p.clone());
        }
        k += 4;
    }
    Ok(())
}

/// The fitted shapes of one side as UFF: dataset 2411 with the compared sensors' positions
/// (node k + 1 = compared channel k, when the model side is a scenario) and one dataset 55
/// per mode (complex shape × the sensor's axis, eigenvalue from f and ζ).
fn shapes_uff(c: &Correlation, side: &str, modes: &[FittedMode], title: &str) -> Result<Vec<u8>> {
    use crate::uff::{Uff55, UffNode};
    let geo = c.channel_geometry.len() == c.channels.len();
    let nodes: Vec<UffNode> = if geo {
        c.channel_geometry
            .iter()
            .enumerate()
            .map(|(k, g)| UffNode {
                label: k as i64 + 1,
                xyz: g.position_m,
            })
            .collect()
    } else {
        Vec::new()
    };
    let shapes: Vec<Uff55> = modes
        .iter()
        .enumerate()
        .map(|(k, m)| {
            let wn = 2.0 * std::f64::consts::PI * m.frequency_hz;
            let z = m.damping_ratio;
            Uff55 {
                id: [
                    format!("carvib {side} mode {} ({title})", k + 1),
                    format!("{:.4} Hz, zeta {:.3} %", m.frequency_hz, 100.0 * z),
                    format!("nodes = compared channels: {}", c.channels.join(" ")),
                    "shape normalised: largest component +1".into(),
                    "NONE".into(),
                ],
                load_case: if side == "test" { 1 } else { 2 },
                mode: k as i64 + 1,
                eigenvalue: Complex64::new(-z * wn, wn * (1.0 - z * z).max(0.0).sqrt()),
                values: (0..c.channels.len())
                    .map(|i| {
                        let v = Complex64::new(m.shape_re[i], m.shape_im[i]);
                        let ax = if geo {
                            c.channel_geometry[i].axis
                        } else {
                            [0.0, 0.0, 1.0]
                        };
                        (i as i64 + 1, [v * ax[0], v * ax[1], v * ax[2]])
                    })
                    .collect(),
            }
        })
        .collect();
    crate::uff::uff55_bytes(&nodes, &shapes).map_err(|cause| Error::Write {
        what: format!("shapes_{side}.uff"),
        cause,
    })
}

/// Sum over channels of |H| normalised to each channel's peak, scaled to 0..1 (the curve
/// behind the stabilisation diagram).
fn mode_indicator(set: &FrfSet) -> Vec<(f64, f64)> {
    let Some(c0) = set.channels.first() else {
        return Vec::new();
    };
    let mut sum = vec![0.0; c0.frequency_hz.len()];
    for c in &set.channels {
        let v = c.values();
        let mx = v.iter().map(|x| x.norm()).fold(0.0, f64::max);
        if mx > 0.0 {
            for (s, x) in sum.iter_mut().zip(&v) {
                *s += x.norm() / mx;
            }
        }
    }
    let top = sum.iter().cloned().fold(0.0, f64::max).max(1e-300);
    c0.frequency_hz
        .iter()
        .zip(sum)
        .map(|(&f, s)| (f, s / top))
        .collect()
}
