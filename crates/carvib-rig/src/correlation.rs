//! Test–model correlation (`carvib compare`): a measured FRF set (UFF 58/58b or CSV) is
//! brought onto carvib's channels (map file: node + direction → sensor, sign per direction),
//! units (g ↔ m/s², accelerance ↔ mobility ↔ receptance by iω) and frequency lines; both
//! sides are fitted with the same LSCF modal fit; modes are paired by MAC of the shapes at
//! the shared channels (one to one, best MAC first, within a frequency window); the validation
//! table, the relative amplitude table (model |Im H| at each paired peak in % of the test),
//! FRAC per channel, overlay plots and a MAC matrix heat map are written (docs/validation.md).
use crate::{Error, Result};
use carvib_signal::uff::{parse_dir, Uff58, UffFile};
use carvib_signal::{
    fit_modes, mac, Complex64, FrfChannel, FrfKind, FrfSet, ModalFitOptions, Mode,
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
    let to = parse_frf_unit(target).ok_or_else(|| {
        Error::Invalid(format!(
            "model FRF unit `{target}` is not an FRF unit carvib can convert"
        ))
    })?;
    for c in &mut set.channels {
        let from = parse_frf_unit(&c.unit).ok_or_else(|| {
            Error::Invalid(format!(
                "cannot convert the measured unit `{}` (channel {}) to the model's `{target}`",
                c.unit, c.name
            ))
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

fn dir_value(v: &Option<toml::Value>, what: &str) -> Result<Option<i32>> {
    match v {
        None => Ok(None),
        Some(toml::Value::Integer(i)) => parse_dir(&i.to_string())
            .map(Some)
            .ok_or_else(|| Error::Invalid(format!("map: {what} dir {i} (expected ±1..±6)"))),
        Some(toml::Value::String(s)) => parse_dir(s).map(Some).ok_or_else(|| {
            Error::Invalid(format!(
                "map: {what} dir `{s}` (expected +X, -Z, RX, 3, ...)"
            ))
        }),
        Some(o) => Err(Error::Invalid(format!("map: {what} dir {o}"))),
    }
}

impl ChannelMap {
    pub fn load(path: &Path) -> Result<ChannelMap> {
        let s = std::fs::read_to_string(path).map_err(crate::error::io(path))?;
        let m: ChannelMap =
            toml::from_str(&s).map_err(|e| Error::Invalid(format!("{}: {e}", path.display())))?;
        for (i, c) in m.channel.iter().enumerate() {
            if c.name.is_none() && c.node.is_none() {
                return Err(Error::Invalid(format!(
                    "{}: channel {} (sensor {}) needs `node` (+ `dir`) or `name`",
                    path.display(),
                    i + 1,
                    c.sensor
                )));
            }
            if c.sign.abs() != 1.0 {
                return Err(Error::Invalid(format!(
                    "{}: channel {} sign {} (expected 1 or -1)",
                    path.display(),
                    c.sensor,
                    c.sign
                )));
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

/// FRFs of a UFF file on carvib's sensor names (map or names), sign per direction applied.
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
        return Err(Error::Invalid(
            "the UFF file holds no FRF (dataset 58 with function type 4)".into(),
        ));
    }
    if let Some(u) = &f.units {
        if (u.length - 1.0).abs() > 1e-12 || (u.force - 1.0).abs() > 1e-12 {
            notes.push(format!(
                "dataset 164 `{}`: length factor {}, force factor {} (unit labels of the FRFs are used)",
                u.description, u.length, u.force
            ));
        }
    }
    let mut channels = Vec::new();
    let mut origin = Vec::new();
    let units = map.and_then(|m| m.units.as_ref());
    for r in frfs {
        let (sensor, msign) = match map.filter(|m| !m.channel.is_empty()) {
            Some(m) => {
                let mut hit = None;
                for c in &m.channel {
                    let by_name = c.name.as_deref().is_some_and(|n| Some(n) == r.name());
                    let by_node = c.node == Some(r.rsp_node)
                        && match dir_value(&c.dir, &c.sensor)? {
                            None => true,
                            Some(d) => d.abs() == r.rsp_dir.abs(),
                        };
                    if by_name || by_node {
                        hit = Some((c.sensor.clone(), c.sign));
                        break;
                    }
                }
                match hit {
                    Some(h) => h,
                    None => {
                        notes.push(format!(
                            "line {}: {} ({}) not in the map: skipped",
                            r.line,
                            r.rsp_label(),
                            r.name().unwrap_or("unnamed")
                        ));
                        continue;
                    }
                }
            }
            None => match r.name() {
                Some(n) => (n.to_string(), 1.0),
                None => {
                    notes.push(format!(
                        "line {}: {} has no name and there is no map: skipped",
                        r.line,
                        r.rsp_label()
                    ));
                    continue;
                }
            },
        };
        if let Some(rf) = map.and_then(|m| m.reference.as_ref()) {
            let node_ok = rf.node.is_none_or(|n| n == r.ref_node);
            let dir_ok =
                dir_value(&rf.dir, "reference")?.is_none_or(|d| d.abs() == r.ref_dir.abs());
            if !(node_ok && dir_ok) {
                notes.push(format!(
                    "line {}: reference {} is not the map's reference: skipped",
                    r.line,
                    r.ref_label()
                ));
                continue;
            }
        }
        let rsign = map
            .and_then(|m| m.reference.as_ref())
            .map(|r| r.sign)
            .unwrap_or(1.0);
        let dsign = if r.rsp_dir < 0 { -1.0 } else { 1.0 } * if r.ref_dir < 0 { -1.0 } else { 1.0 };
        let sign = msign * rsign * dsign;
        let vals: Vec<Complex64> = r.data.iter().map(|c| c * sign).collect();
        let unit = uff_unit(r, units);
        origin.push(format!(
            "{} ref {} [{}]{} → {sensor}",
            r.rsp_label(),
            r.ref_label(),
            unit,
            if sign < 0.0 { ", sign −1" } else { "" }
        ));
        if channels.iter().any(|c: &FrfChannel| c.name == sensor) {
            return Err(Error::Invalid(format!(
                "two measured FRFs map to sensor `{sensor}` (the second at line {})",
                r.line
            )));
        }
        channels.push(FrfChannel::from_complex(&sensor, &unit, r.x.clone(), &vals));
    }
    if channels.is_empty() {
        return Err(Error::Invalid(
            "no measured FRF could be assigned to a carvib sensor (give --map)".into(),
        ));
    }
    let mut frf = empty_set();
    frf.channels = channels;
    Ok(Measured { frf, origin, notes })
}

fn empty_set() -> FrfSet {
    FrfSet {
        channels: Vec::new(),
        estimator: "measured".into(),
        resolution_hz: 0.0,
        averages: 0,
        sample_rate_hz: None,
        nperseg: None,
        noverlap: None,
        window: None,
        detrend: None,
        input_name: None,
        input_unit: None,
        gxx: None,
    }
}

/// A mode of the model's own modal analysis (the model side is a scenario) and how well
/// the test set-up sees it.
#[derive(Debug, Clone, serde::Serialize)]
pub struct AnalysisMode {
    pub label: String,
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
}

/// [`model_side`] without the modal analysis.
pub fn model_frf(path: &Path, lines: &[f64]) -> Result<(FrfSet, String)> {
    let m = model_side(path, lines)?;
    Ok((m.frf, m.what))
}

/// The model side: a `frf.json`, a recording (`.mcap`, FRFs as its analysis settings say) or
/// a scenario (`.toml`: linear FRFs of the model on `lines`, friction as the scenario's
/// analysis says, and its modal analysis with each mode's observability).
pub fn model_side(path: &Path, lines: &[f64]) -> Result<ModelSide> {
    let plain = |(frf, what): (FrfSet, String)| ModelSide {
        frf,
        what,
        analysis: Vec::new(),
    };
    let ext = path
        .extension()
        .map(|e| e.to_string_lossy().to_ascii_lowercase())
        .unwrap_or_default();
    match ext.as_str() {
        "json" => Ok(plain((
            carvib_signal::read_frf_json(path)
                .map_err(|e| Error::Invalid(format!("{}: {e}", path.display())))?,
            format!("FRF file {}", path.display()),
        ))),
        "mcap" => {
            let rec = carvib_record::read_recording(path, None)?;
            let s = crate::AnalysisSettings::from_recording(&rec)?;
            let mut w = Vec::new();
            let set = crate::recording_frf(&rec, &s, &crate::Overrides::default(), &mut w)?;
            Ok(plain((set, format!("recording {}", path.display()))))
        }
        "toml" => {
            let sc = carvib_model::load_scenario(path)?;
            let mech = carvib_mech::Mechanism::new(&sc.model)?;
            let rig = crate::build_rig(
                &sc,
                &crate::RigOptions {
                    threads: 1,
                    ..Default::default()
                },
            )?;
            let input = rig.linear_input()?;
            let grid: Vec<f64> = lines.iter().copied().filter(|&f| f > 0.0).collect();
            if grid.len() < 8 {
                return Err(Error::Invalid(
                    "fewer than 8 measured lines above 0 Hz".into(),
                ));
            }
            let lin = mech.linearize(sc.analysis.friction);
            let set = carvib_mech::frf::linear_frf(&mech, &lin, &input, &grid);
            let analysis = observability(&mech, &lin, &input, &set, &grid);
            Ok(ModelSide {
                frf: set,
                what: format!(
                    "linear FRFs of {} ({:?} friction) on the measured lines",
                    path.display(),
                    sc.analysis.friction
                ),
                analysis,
            })
        }
        _ => Err(Error::Invalid(format!(
            "{}: the model side must be a frf.json, a recording (.mcap) or a scenario (.toml)",
            path.display()
        ))),
    }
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
    let mut unit = "m/s^2/N".to_string();
    let mut rows: Vec<(usize, Vec<&str>)> = Vec::new();
    let mut header: Option<Vec<String>> = None;
    for (i, l) in text.lines().enumerate() {
        let t = l.trim();
        if t.is_empty() {
            continue;
        }
        if let Some(c) = t.strip_prefix('#') {
            if let Some(u) = c.trim().strip_prefix("unit:") {
                unit = u.trim().to_string();
            }
            continue;
        }
        if header.is_none() {
            header = Some(t.split(',').map(|s| s.trim().to_string()).collect());
        } else {
            rows.push((i + 1, t.split(',').map(|s| s.trim()).collect()));
        }
    }
    if let Some(u) = map.and_then(|m| m.units.as_ref()) {
        if let (Some(r), Some(e)) = (&u.response, &u.excitation) {
            unit = format!("{r}/{e}");
        } else if let Some(r) = &u.response {
            unit = format!("{r}/N");
        }
    }
    let h = header.ok_or_else(|| Error::Invalid("CSV: no header line".into()))?;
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
        return Err(Error::Invalid(
            "CSV: header needs `<name>_re,<name>_im` or `<name>_mag,<name>_phase_deg` columns"
                .into(),
        ));
    }
    let col = |n: &str| h.iter().position(|c| c == n);
    let num = |line: usize, r: &[&str], k: usize| -> Result<f64> {
        let s = r.get(k).copied().unwrap_or("");
        let v: f64 = s.parse().map_err(|_| {
            Error::Invalid(format!(
                "CSV line {line}: column {} `{s}` is not a number",
                k + 1
            ))
        })?;
        if !v.is_finite() {
            return Err(Error::Invalid(format!(
                "CSV line {line}: column {} is not finite",
                k + 1
            )));
        }
        Ok(v)
    };
    let f: Vec<f64> = rows
        .iter()
        .map(|(l, r)| num(*l, r, 0))
        .collect::<Result<_>>()?;
    let mut channels = Vec::new();
    let mut origin = Vec::new();
    for n in &names {
        let (sensor, sign) =
            match map.and_then(|m| m.channel.iter().find(|c| c.name.as_deref() == Some(n))) {
                Some(c) => (c.sensor.clone(), c.sign),
                None => (n.clone(), 1.0),
            };
        let vals: Vec<Complex64> = match (col(&format!("{n}_re")), col(&format!("{n}_im"))) {
            (Some(a), Some(b)) => rows
                .iter()
                .map(|(l, r)| Ok(Complex64::new(num(*l, r, a)?, num(*l, r, b)?) * sign))
                .collect::<Result<_>>()?,
            _ => {
                let (a, b) = match (col(&format!("{n}_mag")), col(&format!("{n}_phase_deg"))) {
                    (Some(a), Some(b)) => (a, b),
                    _ => {
                        return Err(Error::Invalid(format!(
                            "CSV: channel {n} needs _re/_im or _mag/_phase_deg"
                        )))
                    }
                };
                rows.iter()
                    .map(|(l, r)| {
                        Ok(
                            Complex64::from_polar(num(*l, r, a)?, num(*l, r, b)?.to_radians())
                                * sign,
                        )
                    })
                    .collect::<Result<_>>()?
            }
        };
        origin.push(format!("column {n} [{unit}] → {sensor}"));
        channels.push(FrfChannel::from_complex(&sensor, &unit, f.clone(), &vals));
    }
    let mut m = Measured {
        frf: empty_set(),
        origin: Vec::new(),
        notes: Vec::new(),
    };
    m.frf.channels = channels;
    m.origin = origin;
    Ok(m)
}

/// Reads a measured file: `.uff`/`.unv`/`.uf` (or any file starting with a `-1` line) as UFF,
/// otherwise CSV.
pub fn read_measured(path: &Path, map: Option<&ChannelMap>) -> Result<Measured> {
    let b = std::fs::read(path).map_err(crate::error::io(path))?;
    let head = String::from_utf8_lossy(&b[..b.len().min(200)]).to_string();
    let is_uff = head
        .lines()
        .find(|l| !l.trim().is_empty())
        .map(|l| l.trim() == "-1")
        == Some(true);
    let r = if is_uff {
        let f = carvib_signal::uff::parse_uff(&b)
            .map_err(|e| Error::Invalid(format!("{}: {e}", path.display())))?;
        measured_from_uff(&f, map)
    } else {
        let t = String::from_utf8(b).map_err(|_| {
            Error::Invalid(format!("{}: neither UFF nor UTF-8 CSV", path.display()))
        })?;
        measured_from_csv(&t, map)
    };
    r.map_err(|e| match e {
        Error::Invalid(m) if !m.starts_with(&path.display().to_string()) => {
            Error::Invalid(format!("{}: {m}", path.display()))
        }
        e => e,
    })
}

/// carvib's FRFs as UFF 58 records (complex double, ASCII unless `binary`): response node
/// = channel index + 1, direction +Z, reference node 0 +Z (the input), ID line 1 the
/// sensor name, ID line 2 the input name; units from the channel's unit.
pub fn frf_to_uff(set: &FrfSet, binary: bool) -> Result<Vec<Uff58>> {
    let mut v = Vec::new();
    for (i, c) in set.channels.iter().enumerate() {
        let (r, e) = parse_frf_unit(&c.unit).ok_or_else(|| {
            Error::Invalid(format!(
                "channel {}: unit `{}` has no UFF form",
                c.name, c.unit
            ))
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
}

impl Default for CorrelationOptions {
    fn default() -> Self {
        CorrelationOptions {
            band_hz: None,
            min_mac: 0.5,
            max_df: 0.25,
        }
    }
}

/// One paired mode (validation table row).
#[derive(Debug, Clone, serde::Serialize)]
pub struct ModePair {
    pub test: usize,
    pub model: usize,
    pub f_test_hz: f64,
    pub f_model_hz: f64,
    pub df_hz: f64,
    pub df_percent: f64,
    pub zeta_test: f64,
    pub zeta_model: f64,
    pub mac: f64,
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
    pub shape_re: Vec<f64>,
    pub shape_im: Vec<f64>,
}

fn fitted(m: &Mode) -> FittedMode {
    let s = m.shape();
    FittedMode {
        frequency_hz: m.frequency_hz,
        damping_ratio: m.damping_ratio,
        stable_orders: m.stable_orders,
        shape_re: s.iter().map(|c| c.re).collect(),
        shape_im: s.iter().map(|c| c.im).collect(),
    }
}

/// Everything `carvib compare` reports (compare.json).
#[derive(Debug, Clone, serde::Serialize)]
pub struct Correlation {
    pub unit: String,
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
    pub notes: Vec<String>,
    /// The two FRF sets on the common lines (not in compare.json).
    #[serde(skip)]
    pub test: FrfSet,
    #[serde(skip)]
    pub model: FrfSet,
}

fn kind_of(unit: &str) -> FrfKind {
    match parse_frf_unit(unit).map(|u| u.0.quantity) {
        Some(Quantity::Velocity) => FrfKind::Mobility,
        Some(Quantity::Displacement) => FrfKind::Receptance,
        _ => FrfKind::Accelerance,
    }
}

/// LSCF fit in sub-bands (edges a factor ~2 apart, each fitted with 25 % margins on both
/// sides, modes kept in its core): one fit over a wide band resolves the low modes poorly.
fn fit(set: &FrfSet, lo: f64, hi: f64) -> Vec<Mode> {
    let Some(c0) = set.channels.first() else {
        return Vec::new();
    };
    let vals: Vec<Vec<Complex64>> = set.channels.iter().map(|c| c.values()).collect();
    let refs: Vec<&[Complex64]> = vals.iter().map(|v| v.as_slice()).collect();
    let lo = lo.max(1e-3);
    let n = ((hi / lo).ln() / 2f64.ln()).ceil().max(1.0) as usize;
    let r = (hi / lo).powf(1.0 / n as f64);
    let mut out: Vec<Mode> = Vec::new();
    for k in 0..n {
        let (a, b) = (lo * r.powi(k as i32), lo * r.powi(k as i32 + 1));
        let opts = ModalFitOptions {
            f_lo_hz: (a / 1.25).max(lo),
            f_hi_hz: (b * 1.25).min(hi),
            frf_kind: kind_of(&c0.unit),
            // measured data: damping scatters more between orders than frequency
            damping_tolerance: 0.2,
            min_stable: 4,
            max_order: 40,
            max_damping: MAX_FIT_DAMPING,
            ..Default::default()
        };
        let lines = c0
            .frequency_hz
            .iter()
            .filter(|&&f| f >= opts.f_lo_hz && f <= opts.f_hi_hz)
            .count();
        if lines < 16 {
            continue;
        }
        for m in fit_modes(&c0.frequency_hz, &refs, &opts).unwrap_or_default() {
            let last = k + 1 == n;
            if m.frequency_hz >= a && (m.frequency_hz < b || last && m.frequency_hz <= b) {
                out.push(m);
            }
        }
    }
    out.sort_by(|a, b| a.frequency_hz.total_cmp(&b.frequency_hz));
    out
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
        return Err(Error::Invalid("the model FRF has no channels".into()));
    };
    let unit = m0.unit.clone();
    let test_all = convert_units(measured.frf.clone(), &unit)?;
    // shared channels in the model's order
    let mut names = Vec::new();
    let mut origin = Vec::new();
    for c in &model.channels {
        if let Some(k) = test_all.channels.iter().position(|t| t.name == c.name) {
            names.push(c.name.clone());
            origin.push(measured.origin.get(k).cloned().unwrap_or_default());
        }
    }
    for t in &test_all.channels {
        if model.channel(&t.name).is_none() {
            notes.push(format!(
                "measured channel {} has no model sensor: not compared",
                t.name
            ));
        }
    }
    if names.is_empty() {
        return Err(Error::Invalid(format!(
            "no measured channel matches a model sensor (measured: {}; model: {}); give --map",
            test_all
                .channels
                .iter()
                .map(|c| c.name.as_str())
                .collect::<Vec<_>>()
                .join(", "),
            model
                .channels
                .iter()
                .map(|c| c.name.as_str())
                .collect::<Vec<_>>()
                .join(", ")
        )));
    }
    // common lines: the test's lines inside both ranges
    let t0 = test_all.channel(&names[0]).unwrap();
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
        return Err(Error::Invalid(format!(
            "measured ({tlo}..{thi} Hz) and model ({mlo}..{mhi} Hz) share {} lines in {lo}..{hi} Hz (need ≥ 8)",
            lines.len()
        )));
    }
    let on = |c: &FrfChannel| -> Result<FrfChannel> {
        let v: Vec<Complex64> = interp(c, &lines)
            .into_iter()
            .map(|x| x.unwrap_or(Complex64::new(f64::NAN, f64::NAN)))
            .collect();
        if v.iter().any(|x| !x.re.is_finite() || !x.im.is_finite()) {
            return Err(Error::Invalid(format!(
                "channel {}: non-finite FRF values on the compared lines",
                c.name
            )));
        }
        Ok(FrfChannel::from_complex(&c.name, &unit, lines.clone(), &v))
    };
    let mk = |src: &FrfSet| -> Result<FrfSet> {
        let mut s = src.clone();
        s.channels = names
            .iter()
            .map(|n| on(src.channel(n).unwrap()))
            .collect::<Result<_>>()?;
        s.gxx = None;
        Ok(s)
    };
    let test = mk(&test_all)?;
    let modl = mk(model)?;
    let (flo, fhi) = (lines[0], lines[lines.len() - 1]);
    let tm = fit(&test, flo, fhi);
    let mm = fit(&modl, flo, fhi);
    if tm.is_empty() {
        notes.push("no mode could be fitted to the measured FRFs".into());
    }
    if mm.is_empty() {
        notes.push("no mode could be fitted to the model FRFs".into());
    }
    let ts: Vec<Vec<Complex64>> = tm.iter().map(|m| m.shape()).collect();
    let ms: Vec<Vec<Complex64>> = mm.iter().map(|m| m.shape()).collect();
    let macm: Vec<Vec<f64>> = ts
        .iter()
        .map(|a| ms.iter().map(|b| mac(a, b)).collect())
        .collect();
    // pairing: best MAC first, one to one, within the frequency window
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
                test: i,
                model: j,
                f_test_hz: ft,
                f_model_hz: fm,
                df_hz: fm - ft,
                df_percent: 100.0 * (fm - ft) / ft,
                zeta_test: tm[i].damping_ratio,
                zeta_model: mm[j].damping_ratio,
                mac: macm[i][j],
            });
        }
    }
    pairs.sort_by(|a, b| a.f_test_hz.total_cmp(&b.f_test_hz));
    // The model's modal analysis: observability on the compared channels, and the pair
    // each mode is in (the fitted model mode within 1 % of it, the closest).
    let mut analysis: Vec<AnalysisMode> = Vec::new();
    for a in &side.analysis {
        if a.frequency_hz < flo || a.frequency_hz > fhi {
            continue;
        }
        let mut a = a.clone();
        let (mut best, mut at) = (0.0, String::new());
        for n in &names {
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
        if a.pair.is_none() && a.observability < OBSERVABLE_SHARE {
            notes.push(format!(
                "model mode {:.3} Hz ({}) is not observable by this test set-up: its share of |H| at its frequency is {:.1} % at best ({}), below {:.0} %; not expected in the test",
                a.frequency_hz,
                a.label,
                100.0 * a.observability,
                if a.best_channel.is_empty() { "-" } else { &a.best_channel },
                100.0 * OBSERVABLE_SHARE
            ));
        } else if a.pair.is_none() && a.damping_ratio > MAX_FIT_DAMPING {
            notes.push(format!(
                "model mode {:.3} Hz ({}) is heavily damped (ζ {:.0} %): beyond the modal fit's limit of {:.0} %, not paired",
                a.frequency_hz,
                a.label,
                100.0 * a.damping_ratio,
                100.0 * MAX_FIT_DAMPING
            ));
        } else if a.pair.is_none() {
            notes.push(format!(
                "model mode {:.3} Hz ({}, observability {:.0} % at {}) is NOT PAIRED with a test mode",
                a.frequency_hz,
                a.label,
                100.0 * a.observability,
                a.best_channel
            ));
        }
        analysis.push(a);
    }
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
    Ok(Correlation {
        unit,
        band_hz: (flo, fhi),
        channels: names,
        channel_origin: origin,
        unpaired_test: (0..tm.len()).filter(|&i| ut[i]).collect(),
        unpaired_model: (0..mm.len()).filter(|&j| um[j]).collect(),
        analysis_modes: analysis,
        test_modes: tm.iter().map(fitted).collect(),
        model_modes: mm.iter().map(fitted).collect(),
        mac: macm,
        pairs,
        amplitudes,
        frac,
        notes,
        test,
        model: modl,
    })
}

impl Correlation {
    /// The tables as Markdown (compare.md).
    pub fn to_markdown(&self, title: &str) -> String {
        let mut s = format!(
            "# {title}\n\nFRF unit {} (both sides), {:.2}–{:.2} Hz, {} shared channels.\n\n",
            self.unit,
            self.band_hz.0,
            self.band_hz.1,
            self.channels.len()
        );
        s.push_str("## Validation table\n\n| mode | f test [Hz] | f model [Hz] | Δf [Hz] | Δf [%] | ζ test [%] | ζ model [%] | MAC |\n|---:|---:|---:|---:|---:|---:|---:|---:|\n");
        for (k, p) in self.pairs.iter().enumerate() {
            let _ = writeln!(
                s,
                "| {} | {:.3} | {:.3} | {:+.3} | {:+.2} | {:.2} | {:.2} | {:.3} |",
                k + 1,
                p.f_test_hz,
                p.f_model_hz,
                p.df_hz,
                p.df_percent,
                100.0 * p.zeta_test,
                100.0 * p.zeta_model,
                p.mac
            );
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
                "\n## Modes of the model's modal analysis\n\nObservability: the mode's share of |H| at its own frequency on the best compared channel (below {:.0} %: drowned by its neighbours for this excitation and these sensors).\n\n| f [Hz] | ζ [%] | label | observability [%] | best channel | validation row |\n|---:|---:|---|---:|---|---|\n",
                100.0 * OBSERVABLE_SHARE
            );
            for a in &self.analysis_modes {
                let row = match a.pair {
                    Some(k) => format!("{}", k + 1),
                    None if a.observability < OBSERVABLE_SHARE => "not observable".into(),
                    None if a.damping_ratio > MAX_FIT_DAMPING => "heavily damped".into(),
                    None => "**NOT PAIRED**".into(),
                };
                let _ = writeln!(
                    s,
                    "| {:.3} | {:.2} | {} | {:.1} | {} | {row} |",
                    a.frequency_hz,
                    100.0 * a.damping_ratio,
                    a.label,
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
        s.push_str("\n## Fitted modes\n\n| side | # | f [Hz] | ζ [%] | stable orders |\n|---|---:|---:|---:|---:|\n");
        for (side, v) in [("test", &self.test_modes), ("model", &self.model_modes)] {
            for (k, m) in v.iter().enumerate() {
                let _ = writeln!(
                    s,
                    "| {side} | {} | {:.3} | {:.2} | {} |",
                    k + 1,
                    m.frequency_hz,
                    100.0 * m.damping_ratio,
                    m.stable_orders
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

/// Writes compare.json, compare.md, mac.svg/.png and per channel `overlay_<channel>_bode.svg/.png`
/// and `overlay_<channel>_imag.svg/.png` into `out_dir`; refuses existing files unless `overwrite`.
pub fn write_correlation(
    c: &Correlation,
    out_dir: &Path,
    title: &str,
    overwrite: bool,
) -> Result<Vec<PathBuf>> {
    let mut paths: Vec<PathBuf> = ["compare.json", "compare.md", "mac.svg", "mac.png"]
        .iter()
        .map(|n| out_dir.join(n))
        .collect();
    for ch in &c.channels {
        for suf in ["bode.svg", "bode.png", "imag.svg", "imag.png"] {
            paths.push(out_dir.join(format!("overlay_{ch}_{suf}")));
        }
    }
    crate::check_writable(&paths, overwrite)?;
    std::fs::create_dir_all(out_dir).map_err(crate::error::io(out_dir))?;
    let json = serde_json::to_string_pretty(c)
        .map_err(|e| Error::Invalid(format!("compare.json: {e}")))?;
    std::fs::write(&paths[0], json).map_err(crate::error::io(&paths[0]))?;
    std::fs::write(&paths[1], c.to_markdown(title)).map_err(crate::error::io(&paths[1]))?;
    if !c.test_modes.is_empty() && !c.model_modes.is_empty() {
        let h = c.mac_heatmap(title);
        for p in &paths[2..4] {
            carvib_plot::plot_heatmap(p, &h).map_err(|e| Error::Plot {
                path: p.clone(),
                message: e.to_string(),
            })?;
        }
    }
    let mut k = 4;
    for (ci, ch) in c.channels.iter().enumerate() {
        let series = vec![
            carvib_plot::Series::from_channel(&c.test.channels[ci]).with_label("test"),
            carvib_plot::Series::from_channel(&c.model.channels[ci]).with_label("model"),
        ];
        let o = carvib_plot::PlotOptions {
            title: format!("{title} — {ch}"),
            unit: c.unit.clone(),
            ..Default::default()
        };
        for (i, p) in paths[k..k + 4].iter().enumerate() {
            let r = if i < 2 {
                carvib_plot::plot_bode(p, &series, &o)
            } else {
                carvib_plot::plot_imag(p, &series, &o)
            };
            r.map_err(|e| Error::Plot {
                path: p.clone(),
                message: e.to_string(),
            })?;
        }
        k += 4;
    }
    Ok(paths)
}
