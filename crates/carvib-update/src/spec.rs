//! The update file (`update.toml`, docs/updating.md): scene, parameters, targets, weights.
//!
//! ```toml
//! scene = "vehicle.toml"          # scene or scenario, relative to this file
//! friction = "stuck"              # default: the scenario's analysis.friction (scene: stuck)
//! min_mac = 0.8                   # a target mode matches a model mode only above this MAC
//! frequency_window = 0.3          # ... and within ±30 % of its frequency (start model)
//!
//! [[parameter]]
//! select = "joints.top_mount_*.dofs[0].stiffness"   # a wildcard ties the four corners
//! bounds = [3.0e5, 1.2e6]         # default [p0/4, 4·p0]
//! prior = 6.0e5                   # default the file value
//! prior_weight = 0.0              # residual per % away from the prior
//!
//! [[parameter]]
//! select = ["joints.D.dofs[0].stiffness", "joints.E.dofs[0].stiffness"]  # tied by a list
//!
//! [modes]                         # measured modes (inline and/or file = "modes.csv")
//! weight_frequency = 1.0          # residual per % of frequency
//! weight_damping = 1.0            # per % point of damping ratio
//! weight_shape = 1.0              # per % of 1 − MAC
//! weight_amplitude = 1.0          # per dB of an `amplitude`
//! [[modes.target]]
//! frequency = 12.3                # Hz
//! damping = 0.021                 # ratio (optional)
//! shape = { body_front_right = 1.0, body_front_left = -0.93 }   # optional
//! amplitude = { body_front_right = 0.012 }   # optional: |H| at the mode [rig FRF unit]
//!
//! [[frf]]                         # measured FRFs, as `carvib compare` reads them
//! file = "measured.uff"
//! map = "map.toml"                # optional
//! band = [2.0, 60.0]
//! weight = 1.0                    # residual per dB RMS of the log-magnitude difference
//! ```
//!
//! and, at the top, `frf_smoothing = [0.1, 0.03, 0.0]`: the stages of an FRF fit, log
//! magnitudes smoothed over σ in ln f, the last unsmoothed; `jacobian = "analytic"` (the
//! default) or `"differences"`.

use crate::{Error, Result};
use carvib_input::Location;
use carvib_model::FrictionMode;
use serde::Deserialize;
use std::path::{Path, PathBuf};
use toml::Spanned;

/// The update file, read and checked for form (the keys against the scene are checked by
/// [`crate::update()`], with this file's line).
#[derive(Debug, Clone)]
pub struct UpdateSpec {
    pub file: PathBuf,
    pub text: String,
    /// The scene or scenario (resolved against the update file's folder).
    pub scene: PathBuf,
    pub friction: Option<FrictionMode>,
    pub min_mac: f64,
    /// A target pairs only with a start-model mode within this fraction of its frequency.
    pub frequency_window: f64,
    pub max_evaluations: usize,
    pub parameters: Vec<ParamSpec>,
    pub modes: Vec<ModeTarget>,
    pub weight_frequency: f64,
    pub weight_damping: f64,
    pub weight_shape: f64,
    /// Residual per dB of a mode's FRF amplitude (`[modes] weight_amplitude`).
    pub weight_amplitude: f64,
    pub frfs: Vec<FrfTargetSpec>,
    /// Continuation of FRF fits: log-magnitude smoothing (σ in ln f) per stage, the last 0.
    pub frf_smoothing: Vec<f64>,
    /// How the fit's Jacobian is obtained (`jacobian = "analytic"`, the default, or
    /// `"differences"`).
    pub jacobian: JacobianMethod,
    /// The linear input of the scenario's rig, for amplitude targets: not in the file, set
    /// by the caller (`carvib update` builds the scenario's rig, as for FRF targets).
    pub amplitude_input: Option<carvib_mech::frf::FrfInput>,
}

/// The Jacobian of the residuals.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum JacobianMethod {
    /// Mode targets by eigenvalue and eigenvector derivatives (`crate::analytic`) for the
    /// parameters whose matrix derivative is known (joint and spring stiffness and damping,
    /// principal moments of inertia); central differences for the others and for FRF
    /// targets.
    Analytic,
    /// Central differences of the whole model for every column (two model evaluations each).
    Differences,
}

#[derive(Debug, Clone)]
pub struct ParamSpec {
    pub selectors: Vec<String>,
    pub name: Option<String>,
    pub bounds: Option<(f64, f64)>,
    pub prior: Option<f64>,
    pub prior_weight: f64,
    /// Line of the `[[parameter]]` table in the update file, and of its keys (the table's
    /// line where a key is absent).
    pub line: usize,
    pub select_line: usize,
    pub bounds_line: usize,
    pub prior_line: usize,
}

#[derive(Debug, Clone)]
pub struct ModeTarget {
    pub name: Option<String>,
    pub frequency_hz: f64,
    pub damping_ratio: Option<f64>,
    /// Shape at named sensors (real values).
    pub shape: Vec<(String, f64)>,
    /// Measured FRF amplitude |H| at named sensors at the mode's damped natural frequency,
    /// in the unit of the rig's linear FRF (m/s²/N for a shaker, 1 for posts): levels, so
    /// damping is fitted to amplitudes, not only to damping ratios.
    pub amplitude: Vec<(String, f64)>,
    /// 1-based mode number of the start model to pair with (else by shape, else frequency).
    pub model_mode: Option<usize>,
    pub weight: f64,
    /// Where it was given: `update.toml:37` or `modes.csv:4`.
    pub origin: String,
}

#[derive(Debug, Clone)]
pub struct FrfTargetSpec {
    pub file: PathBuf,
    pub map: Option<PathBuf>,
    pub band: (f64, f64),
    pub weight: f64,
    pub line: usize,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawSpec {
    scene: Spanned<String>,
    #[serde(default)]
    friction: Option<FrictionMode>,
    #[serde(default)]
    min_mac: Option<Spanned<f64>>,
    #[serde(default)]
    frequency_window: Option<Spanned<f64>>,
    #[serde(default)]
    max_evaluations: Option<Spanned<i64>>,
    #[serde(default)]
    parameter: Vec<Spanned<RawParam>>,
    #[serde(default)]
    modes: Option<RawModes>,
    #[serde(default)]
    frf: Vec<Spanned<RawFrf>>,
    #[serde(default)]
    frf_smoothing: Option<Spanned<Vec<f64>>>,
    #[serde(default)]
    jacobian: Option<Spanned<String>>,
}

#[derive(Deserialize)]
#[serde(untagged)]
enum OneOrMany {
    One(String),
    Many(Vec<String>),
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawParam {
    select: OneOrMany,
    #[serde(default)]
    name: Option<String>,
    #[serde(default)]
    bounds: Option<Vec<f64>>,
    #[serde(default)]
    prior: Option<f64>,
    #[serde(default)]
    prior_weight: Option<f64>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawModes {
    #[serde(default)]
    file: Option<Spanned<String>>,
    #[serde(default)]
    weight_frequency: Option<f64>,
    #[serde(default)]
    weight_damping: Option<f64>,
    #[serde(default)]
    weight_shape: Option<f64>,
    #[serde(default)]
    weight_amplitude: Option<f64>,
    #[serde(default)]
    target: Vec<Spanned<RawTarget>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawTarget {
    #[serde(default)]
    name: Option<String>,
    frequency: f64,
    #[serde(default)]
    damping: Option<f64>,
    #[serde(default)]
    shape: Option<toml::Table>,
    #[serde(default)]
    amplitude: Option<toml::Table>,
    #[serde(default)]
    model_mode: Option<i64>,
    #[serde(default)]
    weight: Option<f64>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawFrf {
    file: String,
    #[serde(default)]
    map: Option<String>,
    band: Vec<f64>,
    #[serde(default)]
    weight: Option<f64>,
}

fn line_of(text: &str, byte: usize) -> usize {
    text[..byte.min(text.len())].matches('\n').count() + 1
}

/// Line of `key = …` in the table whose header starts at `span` (up to the next table
/// header; the header's line if the key is not on a line of its own, e.g. inline).
fn key_line(text: &str, span: &std::ops::Range<usize>, key: &str) -> usize {
    let start = span.start.min(text.len());
    let mut at = start;
    for (i, l) in text[start..].split_inclusive('\n').enumerate() {
        let t = l.trim_start();
        if i > 0 && t.starts_with('[') {
            break;
        }
        if let Some(rest) = t.strip_prefix(key) {
            if rest.trim_start().starts_with('=') {
                return line_of(text, at);
            }
        }
        at += l.len();
    }
    line_of(text, start)
}

/// Where in an update file: the file, the line of a span's start or of a key in a table,
/// the dotted key.
struct Places<'a> {
    file: &'a Path,
    text: &'a str,
}

impl Places<'_> {
    /// At the start of `span`.
    fn span(&self, span: std::ops::Range<usize>, key: &str) -> Location {
        Location::file(self.file)
            .at_line(line_of(self.text, span.start))
            .at_key(key)
    }
    /// At the line of `key` in the table at `table` (the table's line if not on its own),
    /// reported as `prefix.key`.
    fn key(&self, table: &std::ops::Range<usize>, prefix: &str, key: &str) -> Location {
        let top = key.split('.').next().unwrap_or(key); // `shape.x` is on the `shape = {…}` line
        Location::file(self.file)
            .at_line(key_line(self.text, table, top))
            .at_key(format!("{prefix}.{key}"))
    }
    /// The file's first line (a whole-file rule such as "no targets").
    fn top(&self, key: &str) -> Location {
        Location::file(self.file).at_line(1).at_key(key)
    }
}

/// `found: expected …` at `at`.
fn expected(at: Location, found: impl std::fmt::Display, rule: impl Into<String>) -> Error {
    Error::Expected {
        at,
        found: found.to_string(),
        expected: rule.into(),
    }
}

/// A weight: finite and ≥ 0.
fn check_weight(w: f64, at: impl FnOnce() -> Location) -> Result<f64> {
    if w >= 0.0 && w.is_finite() {
        Ok(w)
    } else {
        Err(expected(at(), w, "≥ 0"))
    }
}

/// The fit's options at the top of the file.
struct Options {
    min_mac: f64,
    frequency_window: f64,
    max_evaluations: usize,
    jacobian: JacobianMethod,
    frf_smoothing: Vec<f64>,
}

impl UpdateSpec {
    pub fn load(file: &Path) -> Result<UpdateSpec> {
        let text = std::fs::read_to_string(file).map_err(|e| Error::Io {
            path: file.to_path_buf(),
            cause: e,
        })?;
        Self::parse(file, &text)
    }

    /// Parses the text of an update file (`file` names it and anchors relative paths).
    pub fn parse(file: &Path, text: &str) -> Result<UpdateSpec> {
        let raw: RawSpec = toml::from_str(text).map_err(|e| Error::Toml {
            at: Location::file(file),
            message: e.to_string(),
        })?;
        let dir = file.parent().unwrap_or(Path::new("."));
        let rel = |s: &str| dir.join(s);
        let places = Places { file, text };
        let o = parse_options(&raw, &places)?;
        let parameters = raw
            .parameter
            .iter()
            .enumerate()
            .map(|(i, p)| parse_parameter(i, p, &places))
            .collect::<Result<Vec<_>>>()?;
        if parameters.is_empty() {
            return Err(Error::Missing {
                at: places.top("parameter"),
                what: "no [[parameter]] to adjust",
            });
        }
        let mut modes = Vec::new();
        let mut weights = [1.0; 4];
        if let Some(m) = &raw.modes {
            weights = parse_mode_weights(m, &places)?;
            for (i, t) in m.target.iter().enumerate() {
                modes.push(parse_target(i, t, &places)?);
            }
            if let Some(f) = &m.file {
                let path = rel(f.get_ref());
                let csv = std::fs::read_to_string(&path).map_err(|e| Error::At {
                    at: places.span(f.span(), "modes.file"),
                    cause: Box::new(Error::Io {
                        path: path.clone(),
                        cause: e,
                    }),
                })?;
                modes.extend(read_mode_csv(&path, &csv)?);
            }
        }
        let frfs = raw
            .frf
            .iter()
            .enumerate()
            .map(|(i, f)| parse_frf(i, f, &places, &rel))
            .collect::<Result<Vec<_>>>()?;
        if modes.is_empty() && frfs.is_empty() {
            return Err(Error::Missing {
                at: places.top("modes"),
                what: "no targets: give [[modes.target]], modes.file or [[frf]]",
            });
        }
        let [wf, wd, ws, wa] = weights;
        Ok(UpdateSpec {
            file: file.to_path_buf(),
            text: text.to_string(),
            scene: rel(raw.scene.get_ref()),
            friction: raw.friction,
            min_mac: o.min_mac,
            frequency_window: o.frequency_window,
            max_evaluations: o.max_evaluations,
            parameters,
            modes,
            weight_frequency: wf,
            weight_damping: wd,
            weight_shape: ws,
            weight_amplitude: wa,
            frfs,
            frf_smoothing: o.frf_smoothing,
            jacobian: o.jacobian,
            amplitude_input: None,
        })
    }
}

/// `min_mac`, `frequency_window`, `max_evaluations`, `jacobian`, `frf_smoothing`.
fn parse_options(raw: &RawSpec, places: &Places) -> Result<Options> {
    let min_mac = match &raw.min_mac {
        Some(m) => {
            let v = *m.get_ref();
            if !(0.0..1.0).contains(&v) {
                return Err(expected(
                    places.span(m.span(), "min_mac"),
                    v,
                    "0 ≤ min_mac < 1",
                ));
            }
            v
        }
        None => 0.8,
    };
    let frequency_window = match &raw.frequency_window {
        Some(m) => {
            let v = *m.get_ref();
            if !(v > 0.0 && v <= 10.0) {
                return Err(expected(
                    places.span(m.span(), "frequency_window"),
                    v,
                    "0 < window ≤ 10 (a fraction: 0.3 = ±30 %)",
                ));
            }
            v
        }
        None => 0.3,
    };
    let max_evaluations = match &raw.max_evaluations {
        Some(m) => {
            let v = *m.get_ref();
            if !(1..=100_000).contains(&v) {
                return Err(expected(
                    places.span(m.span(), "max_evaluations"),
                    v,
                    "1 … 100000",
                ));
            }
            v as usize
        }
        None => 0,
    };
    let jacobian = match &raw.jacobian {
        None => JacobianMethod::Analytic,
        Some(j) => match j.get_ref().as_str() {
            "analytic" => JacobianMethod::Analytic,
            "differences" => JacobianMethod::Differences,
            other => {
                return Err(expected(
                    places.span(j.span(), "jacobian"),
                    format!("`{other}`"),
                    "\"analytic\" or \"differences\"",
                ))
            }
        },
    };
    let frf_smoothing = match &raw.frf_smoothing {
        Some(v) => {
            let l = v.get_ref();
            if l.is_empty()
                || l.iter().any(|s| !(0.0..=1.0).contains(s))
                || *l.last().unwrap() != 0.0
            {
                return Err(expected(
                    places.span(v.span(), "frf_smoothing"),
                    format!("{l:?}"),
                    "σ values in ln f between 0 and 1, the last 0 (e.g. [0.1, 0.03, 0.0])",
                ));
            }
            l.clone()
        }
        None => vec![0.1, 0.03, 0.0],
    };
    Ok(Options {
        min_mac,
        frequency_window,
        max_evaluations,
        jacobian,
        frf_smoothing,
    })
}

/// One `[[parameter]]` (its keys against the scene are checked by the update).
fn parse_parameter(i: usize, p: &Spanned<RawParam>, places: &Places) -> Result<ParamSpec> {
    let span = p.span();
    let at = |k: &str| places.key(&span, &format!("parameter[{i}]"), k);
    let p = p.get_ref();
    let selectors = match &p.select {
        OneOrMany::One(s) => vec![s.clone()],
        OneOrMany::Many(v) => v.clone(),
    };
    if selectors.is_empty() {
        return Err(Error::Missing {
            at: at("select"),
            what: "no selector",
        });
    }
    let bounds = match p.bounds.as_deref() {
        Some(&[lo, hi]) => {
            if !(lo > 0.0 && hi > lo && hi.is_finite()) {
                return Err(expected(
                    at("bounds"),
                    format!("[{lo}, {hi}]"),
                    "0 < low < high (parameters are positive)",
                ));
            }
            Some((lo, hi))
        }
        Some(v) => {
            return Err(Error::Count {
                at: at("bounds"),
                found: format!("{v:?}"),
                count: v.len(),
                expected: "two: [low, high]",
            })
        }
        None => None,
    };
    if let Some(pr) = p.prior {
        if !(pr > 0.0 && pr.is_finite()) {
            return Err(expected(at("prior"), pr, "a positive value"));
        }
        if let Some((lo, hi)) = bounds {
            if !(lo..=hi).contains(&pr) {
                return Err(Error::OutsideBounds {
                    at: at("prior"),
                    value: pr,
                    lo,
                    hi,
                    whose: "",
                    note: String::new(),
                });
            }
        }
    }
    let prior_weight = check_weight(p.prior_weight.unwrap_or(0.0), || at("prior_weight"))?;
    let line = |k| key_line(places.text, &span, k);
    Ok(ParamSpec {
        selectors,
        name: p.name.clone(),
        bounds,
        prior: p.prior,
        prior_weight,
        line: line_of(places.text, span.start),
        select_line: line("select"),
        bounds_line: line("bounds"),
        prior_line: line("prior"),
    })
}

/// `[modes]`'s weights: frequency, damping, shape, amplitude.
fn parse_mode_weights(m: &RawModes, places: &Places) -> Result<[f64; 4]> {
    let mut out = [1.0; 4];
    for (o, (k, w)) in out.iter_mut().zip([
        ("weight_frequency", m.weight_frequency),
        ("weight_damping", m.weight_damping),
        ("weight_shape", m.weight_shape),
        ("weight_amplitude", m.weight_amplitude),
    ]) {
        *o = check_weight(w.unwrap_or(1.0), || places.top(&format!("modes.{k}")))?;
    }
    Ok(out)
}

/// One `[[modes.target]]`.
fn parse_target(i: usize, t: &Spanned<RawTarget>, places: &Places) -> Result<ModeTarget> {
    let span = t.span();
    let at = |k: &str| places.key(&span, &format!("modes.target[{i}]"), k);
    let t = t.get_ref();
    let origin = format!(
        "{}:{}",
        places.file.display(),
        line_of(places.text, span.start)
    );
    let numbers = |table: &Option<toml::Table>, what: &str| {
        let mut out = Vec::new();
        for (name, v) in table.iter().flatten() {
            let v = match v {
                toml::Value::Float(f) => *f,
                toml::Value::Integer(i) => *i as f64,
                other => {
                    return Err(Error::NotANumber {
                        at: at(&format!("{what}.{name}")),
                        found: other.to_string(),
                    })
                }
            };
            out.push((name.clone(), v));
        }
        Ok(out)
    };
    let shape = numbers(&t.shape, "shape")?;
    let amplitude = numbers(&t.amplitude, "amplitude")?;
    let model_mode = match t.model_mode {
        Some(n) if n < 1 => {
            return Err(expected(at("model_mode"), n, "a mode number from 1"));
        }
        n => n.map(|n| n as usize),
    };
    check_target(
        ModeTarget {
            name: t.name.clone(),
            frequency_hz: t.frequency,
            damping_ratio: t.damping,
            shape,
            amplitude,
            model_mode,
            weight: t.weight.unwrap_or(1.0),
            origin,
        },
        at,
    )
}

/// One `[[frf]]`.
fn parse_frf(
    i: usize,
    f: &Spanned<RawFrf>,
    places: &Places,
    rel: &dyn Fn(&str) -> PathBuf,
) -> Result<FrfTargetSpec> {
    let span = f.span();
    let g = f.get_ref();
    let at = |k: &str| places.key(&span, &format!("frf[{i}]"), k);
    let &[lo, hi] = g.band.as_slice() else {
        return Err(Error::Count {
            at: at("band"),
            found: format!("{:?}", g.band),
            count: g.band.len(),
            expected: "two: [low, high] in Hz",
        });
    };
    if !(lo >= 0.0 && hi > lo && hi.is_finite()) {
        return Err(expected(
            at("band"),
            format!("[{lo}, {hi}]"),
            "0 ≤ low < high",
        ));
    }
    let weight = check_weight(g.weight.unwrap_or(1.0), || at("weight"))?;
    Ok(FrfTargetSpec {
        file: rel(&g.file),
        map: g.map.as_deref().map(rel),
        band: (lo, hi),
        weight,
        line: line_of(places.text, span.start),
    })
}

fn check_target(t: ModeTarget, at: impl Fn(&str) -> Location) -> Result<ModeTarget> {
    if !(t.frequency_hz > 0.0 && t.frequency_hz.is_finite()) {
        return Err(expected(
            at("frequency"),
            t.frequency_hz,
            "a frequency > 0 Hz",
        ));
    }
    if let Some(z) = t.damping_ratio {
        if !(0.0..1.0).contains(&z) {
            return Err(expected(
                at("damping"),
                z,
                "a damping ratio 0 ≤ ζ < 1 (not in %)",
            ));
        }
    }
    check_weight(t.weight, || at("weight"))?;
    if t.shape.iter().any(|(_, v)| !v.is_finite()) {
        return Err(Error::UnusableShape {
            at: at("shape"),
            why: "values must be finite",
        });
    }
    if !t.shape.is_empty() && t.shape.iter().all(|(_, v)| *v == 0.0) {
        return Err(Error::UnusableShape {
            at: at("shape"),
            why: "all values are zero",
        });
    }
    if let Some((s, v)) = t
        .amplitude
        .iter()
        .find(|(_, v)| !(*v > 0.0 && v.is_finite()))
    {
        return Err(expected(
            at("amplitude"),
            format!("`{s}` = {v}"),
            "an FRF magnitude > 0 (not in dB)",
        ));
    }
    Ok(t)
}

/// A mode table as CSV: a header with `frequency_hz`, optionally `damping_ratio`, `weight`,
/// `model_mode`, `name`, `amplitude:<sensor>` (the FRF amplitude at that sensor), and any
/// other column is the shape at the sensor of that name;
/// empty cells are absent values, `#` starts a comment line.
pub fn read_mode_csv(path: &Path, text: &str) -> Result<Vec<ModeTarget>> {
    let mut header: Option<Vec<String>> = None;
    let mut out = Vec::new();
    for (i, l) in text.lines().enumerate() {
        let line = i + 1;
        let at = |key: &str| Location::file(path).at_line(line).at_key(key);
        let t = l.trim();
        if t.is_empty() || t.starts_with('#') {
            continue;
        }
        let cells: Vec<&str> = t.split(',').map(str::trim).collect();
        let Some(h) = &header else {
            if !cells.contains(&"frequency_hz") {
                return Err(Error::Missing {
                    at: at("frequency_hz"),
                    what: "the header needs a `frequency_hz` column",
                });
            }
            header = Some(cells.iter().map(|s| s.to_string()).collect());
            continue;
        };
        if cells.len() != h.len() {
            return Err(Error::RowLength {
                at: at(""),
                cells: cells.len(),
                header: h.len(),
            });
        }
        let mut tgt = ModeTarget {
            name: None,
            frequency_hz: f64::NAN,
            damping_ratio: None,
            shape: Vec::new(),
            amplitude: Vec::new(),
            model_mode: None,
            weight: 1.0,
            origin: format!("{}:{line}", path.display()),
        };
        for (col, cell) in h.iter().zip(&cells) {
            if cell.is_empty() {
                continue;
            }
            if col == "name" {
                tgt.name = Some(cell.to_string());
                continue;
            }
            let v: f64 = cell.parse().map_err(|_| Error::NotANumber {
                at: at(col),
                found: cell.to_string(),
            })?;
            match col.as_str() {
                "frequency_hz" => tgt.frequency_hz = v,
                "damping_ratio" => tgt.damping_ratio = Some(v),
                "weight" => tgt.weight = v,
                "model_mode" => {
                    if v < 1.0 || v.fract() != 0.0 {
                        return Err(expected(at(col), v, "a mode number from 1"));
                    }
                    tgt.model_mode = Some(v as usize)
                }
                s => match s.strip_prefix("amplitude:") {
                    Some(sensor) => tgt.amplitude.push((sensor.to_string(), v)),
                    None => tgt.shape.push((s.to_string(), v)),
                },
            }
        }
        out.push(check_target(tgt, at)?);
    }
    Ok(out)
}
