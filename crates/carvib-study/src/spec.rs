//! The study file: scene, parameters and their distributions, design, analysis, results.
//!
//! Read with serde (unknown keys are refused, with toml's line and column) and then
//! validated; semantic errors name the file, the line of the table and the dotted key.

use crate::design::{DesignKind, Dist};
use carvib_input::{Located, Location};
use carvib_model::{FrictionMode, ModelError};
use serde::Deserialize;
use std::path::{Path, PathBuf};
use toml::Spanned;

/// An error in a study file (or in what it refers to), at a [`Location`]: file, line of
/// the table, dotted key (`parameter[2].std`).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum StudyError {
    /// The study file could not be read.
    #[error("{at}: cannot read the study file: {why}")]
    Read { at: Location, why: String },
    /// Not TOML, or a key or a type the study format does not have (toml's message; the
    /// line where toml knows it).
    #[error("{at}: invalid study file: {why}")]
    Syntax { at: Location, why: String },
    /// The scene the study names (`study.scene`) does not load; `model` says where in the
    /// scene.
    #[error("{at}: the scene does not load: {model}")]
    Scene { at: Location, model: ModelError },
    /// A rule of the study format that the file breaks, in a sentence that names what was
    /// expected and what was found.
    #[error("{at}: {rule}")]
    Rule { at: Location, rule: String },
}

impl StudyError {
    /// A broken rule of the study format at `at`.
    pub fn rule(at: Location, rule: impl Into<String>) -> Self {
        StudyError::Rule {
            at,
            rule: rule.into(),
        }
    }
}

/// Every variant is at a place of the study file (`file()`, `line()`, `key()`,
/// `message()` come with the trait).
impl Located for StudyError {
    fn location(&self) -> Option<&Location> {
        Some(match self {
            StudyError::Read { at, .. }
            | StudyError::Syntax { at, .. }
            | StudyError::Scene { at, .. }
            | StudyError::Rule { at, .. } => at,
        })
    }
}

/// How the readers' phases report a broken rule: (line, key, message) to the error.
pub(crate) type Fail<'a> = dyn Fn(Option<usize>, &str, String) -> StudyError + 'a;

/// The place of `key` at `line` of the study file `file`.
pub(crate) fn at(file: &Path, line: Option<usize>, key: &str) -> Location {
    Location::file(file).at_line(line).at_key(key)
}

/// What each sample computes.
#[derive(Debug, Clone, PartialEq)]
pub enum AnalysisKind {
    /// Linear modes: frequency, damping and MAC of the nominal modes tracked by MAC.
    Modes,
    /// Linear FRFs on the rig's lines: peak magnitude and frequency per channel.
    Frf,
    /// A time-domain run of the scenario (`carvib_rig::run_scenario`): FRF peaks, strut
    /// stick fractions, ISO 2631 weighted RMS (four-post road rig).
    Run,
}

/// Which nominal modes are kept.
#[derive(Debug, Clone, PartialEq)]
pub enum ModeSelect {
    /// Every oscillating mode of the nominal model with its frequency in the band.
    Band([f64; 2]),
    /// Mode numbers (1-based, in the nominal model's frequency order) and labels.
    List(Vec<ModeRef>),
}

#[derive(Debug, Clone, PartialEq)]
pub enum ModeRef {
    Number(usize),
    Label(String),
}

/// One parameter of the study: a value shared by every scene key its selectors match.
#[derive(Debug, Clone)]
pub struct ParamSpec {
    /// Column name in the results.
    pub name: String,
    /// Selectors of the scene (`carvib_model::SceneParams::select`): all tied to one value.
    pub keys: Vec<String>,
    pub dist: Dist,
    /// The distribution is of the value itself; otherwise (default) of a factor on the
    /// nominal value.
    pub absolute: bool,
    /// Line of the `[[parameter]]` table and of each selector.
    pub line: usize,
    pub key_lines: Vec<usize>,
}

/// A validated study.
#[derive(Debug, Clone)]
pub struct Study {
    pub file: PathBuf,
    /// The study file's text (hashed into every shard).
    pub text: String,
    pub name: String,
    /// The scene or scenario the parameters live in.
    pub scene: PathBuf,
    pub seed: u64,
    pub design: DesignKind,
    /// Sample count asked for (Saltelli: base samples N, the design has N (d + 2); Morris:
    /// trajectories r, the design has r (d + 1)).
    pub samples: usize,
    pub params: Vec<ParamSpec>,
    pub analysis: AnalysisKind,
    pub friction: Option<FrictionMode>,
    pub min_mac: f64,
    pub modes: ModeSelect,
    /// FRF channels kept (empty = all).
    pub channels: Vec<String>,
    /// Linear FRF line spacing [Hz] (default: the rig's lines).
    pub resolution_hz: Option<f64>,
    /// Time-domain runs: simulated duration [s] (broadband rigs), threads per sample,
    /// whether each sample's run directory is kept.
    pub duration_s: Option<f64>,
    pub threads_per_sample: usize,
    pub keep_runs: bool,
    /// Time-domain runs: each sample's random signals (noise, road) from its derived seed
    /// instead of the scenario's seed (default: the scenario's, common random numbers).
    pub vary_seed: bool,
    /// Results shown in the plots (scatter matrix, histograms, tornado); default: the first
    /// few result columns.
    pub key_results: Vec<String>,
    /// Channel of the FRF envelope plot (default: the first kept channel).
    pub envelope_channel: Option<String>,
    pub plots: bool,
    /// "svg" (default) or "png".
    pub plot_format: String,
    /// Morris: grid levels per parameter.
    pub morris_levels: usize,
    /// Gaussian copula: the normal scores' correlation over every parameter (identity
    /// where `[correlation]` says nothing); `None`: independent parameters.
    pub copula: Option<Vec<Vec<f64>>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct FileStudy {
    study: Spanned<StudySection>,
    design: Spanned<DesignSection>,
    #[serde(default)]
    parameter: Vec<Spanned<ParamSection>>,
    #[serde(default)]
    analysis: Option<Spanned<AnalysisSection>>,
    #[serde(default)]
    results: Option<Spanned<ResultsSection>>,
    #[serde(default)]
    correlation: Option<Spanned<CorrelationSection>>,
}

/// `[correlation]`: a Gaussian copula over some parameters.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct CorrelationSection {
    parameters: Vec<String>,
    spearman: Vec<Vec<f64>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct StudySection {
    name: Option<String>,
    scene: String,
    #[serde(default)]
    seed: u64,
    analysis: String,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct DesignSection {
    kind: String,
    samples: Option<usize>,
    /// Morris: grid levels (even, default 4).
    levels: Option<usize>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct ParamSection {
    name: Option<String>,
    key: Option<Spanned<String>>,
    keys: Option<Spanned<Vec<String>>>,
    distribution: Option<Spanned<String>>,
    #[serde(default)]
    absolute: bool,
    mean: Option<f64>,
    std: Option<f64>,
    median: Option<f64>,
    sigma: Option<f64>,
    min: Option<f64>,
    max: Option<f64>,
    levels: Option<Vec<f64>>,
    mode: Option<f64>,
    alpha: Option<f64>,
    beta: Option<f64>,
    /// Empirical: a CSV file of values (relative to the study file) and its column.
    file: Option<String>,
    column: Option<String>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct AnalysisSection {
    friction: Option<String>,
    min_mac: Option<f64>,
    modes: Option<Vec<toml::Value>>,
    band: Option<[f64; 2]>,
    channels: Option<Vec<String>>,
    resolution: Option<f64>,
    duration: Option<f64>,
    threads_per_sample: Option<usize>,
    keep_runs: Option<bool>,
    vary_seed: Option<bool>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct ResultsSection {
    key: Option<Vec<String>>,
    envelope_channel: Option<String>,
    plots: Option<bool>,
    plot_format: Option<String>,
}

/// Largest sample count of a study (a larger one is a typing mistake).
pub const MAX_SAMPLES: usize = 10_000_000;

fn line_of(text: &str, byte: usize) -> usize {
    text[..byte.min(text.len())].matches('\n').count() + 1
}

impl Study {
    /// Reads and validates a study file (the scene it names is checked when the study is
    /// prepared: [`crate::Prepared::new`]).
    pub fn open(file: &Path) -> Result<Study, StudyError> {
        let text = std::fs::read_to_string(file).map_err(|e| StudyError::Read {
            at: Location::file(file),
            why: e.to_string(),
        })?;
        Study::parse(file, &text)
    }

    /// [`Study::open`] of a text (`file` names it in errors and resolves the scene path).
    pub fn parse(file: &Path, text: &str) -> Result<Study, StudyError> {
        let fail = |line: Option<usize>, key: &str, message: String| {
            StudyError::rule(at(file, line, key), message)
        };
        let f: FileStudy = toml::from_str(text).map_err(|e| {
            let line = e.span().map(|s| line_of(text, s.start));
            StudyError::Syntax {
                at: at(file, line, ""),
                why: e.message().trim_end().to_string(),
            }
        })?;
        let sline = line_of(text, f.study.span().start);
        let st = f.study.into_inner();
        let analysis = match st.analysis.as_str() {
            "modes" => AnalysisKind::Modes,
            "frf" => AnalysisKind::Frf,
            "run" => AnalysisKind::Run,
            o => {
                return Err(fail(
                    Some(sline),
                    "study.analysis",
                    format!("expected \"modes\", \"frf\" or \"run\", found \"{o}\""),
                ))
            }
        };
        let scene = carvib_model_resolve(file, &st.scene);
        let dline = line_of(text, f.design.span().start);
        let ds = f.design.into_inner();
        let (design, morris_levels) = design_kind(&ds, dline, &fail)?;
        if f.parameter.is_empty() {
            return Err(fail(
                None,
                "parameter",
                "no parameters: add [[parameter]] tables with `key` and a distribution".into(),
            ));
        }
        let mut params = Vec::new();
        for (i, p) in f.parameter.into_iter().enumerate() {
            let line = line_of(text, p.span().start);
            params.push(param(file, text, i, line, p.into_inner())?);
        }
        for (i, p) in params.iter().enumerate() {
            if params[..i].iter().any(|q| q.name == p.name) {
                return Err(fail(
                    Some(p.line),
                    &format!("parameter[{i}].name"),
                    format!("`{}` names two parameters", p.name),
                ));
            }
        }
        let samples = sample_count(&ds, design, dline, &params, &fail)?;
        let copula = match f.correlation {
            None => None,
            Some(c) => Some(copula(c, text, design, &params, &fail)?),
        };
        let (aline, a) = match f.analysis {
            Some(a) => (Some(line_of(text, a.span().start)), a.into_inner()),
            None => (
                None,
                AnalysisSection {
                    friction: None,
                    min_mac: None,
                    modes: None,
                    band: None,
                    channels: None,
                    resolution: None,
                    duration: None,
                    threads_per_sample: None,
                    keep_runs: None,
                    vary_seed: None,
                },
            ),
        };
        let friction = match a.friction.as_deref() {
            None => None,
            Some("stuck") => Some(FrictionMode::Stuck),
            Some("sliding") => Some(FrictionMode::Sliding),
            Some(o) => {
                return Err(fail(
                    aline,
                    "analysis.friction",
                    format!("expected \"stuck\" or \"sliding\", found \"{o}\""),
                ))
            }
        };
        let min_mac = a.min_mac.unwrap_or(0.7);
        if !(0.0..=1.0).contains(&min_mac) {
            return Err(fail(
                aline,
                "analysis.min_mac",
                format!("expected a MAC in 0..=1, found {min_mac}"),
            ));
        }
        let modes = mode_select(aline, &a, &fail)?;
        check_analysis(aline, &a, &analysis, &fail)?;
        let threads_per_sample = a.threads_per_sample.unwrap_or(1);
        if threads_per_sample == 0 {
            return Err(fail(
                aline,
                "analysis.threads_per_sample",
                "expected at least 1".into(),
            ));
        }
        let (r, plot_format) = results_section(f.results, text, &fail)?;
        Ok(Study {
            file: file.to_path_buf(),
            text: text.to_string(),
            name: st.name.unwrap_or_else(|| {
                file.file_stem()
                    .map(|s| s.to_string_lossy().into_owned())
                    .unwrap_or_default()
            }),
            scene,
            seed: st.seed,
            design,
            samples,
            params,
            analysis,
            friction,
            min_mac,
            modes,
            channels: a.channels.unwrap_or_default(),
            resolution_hz: a.resolution,
            duration_s: a.duration,
            threads_per_sample,
            keep_runs: a.keep_runs.unwrap_or(false),
            vary_seed: a.vary_seed.unwrap_or(false),
            key_results: r.key.unwrap_or_default(),
            envelope_channel: r.envelope_channel,
            plots: r.plots.unwrap_or(true),
            plot_format,
            morris_levels,
            copula,
        })
    }

    /// Whether sample i is the same whatever the sample count (Monte Carlo, Sobol
    /// sequence, Saltelli, Morris): such a study extended to more samples keeps the
    /// finished ones. A Latin hypercube's strata and a full factorial's grid depend on it.
    pub fn extensible(&self) -> bool {
        matches!(
            self.design,
            DesignKind::MonteCarlo | DesignKind::Sobol | DesignKind::Saltelli | DesignKind::Morris
        )
    }

    /// What defines the samples and their results, in a canonical text (keys sorted,
    /// comments and layout dropped), for the study hash: every table but `[results]`
    /// (plots, key results) and except `study.name`, `analysis.keep_runs` and, for an
    /// [`Study::extensible`] design, `design.samples`. Editing a comment, the plots or the
    /// sample count of such a design therefore keeps every finished shard.
    pub fn defining_text(&self) -> String {
        fn canon(v: &toml::Value, out: &mut String) {
            match v {
                toml::Value::Table(t) => {
                    let mut keys: Vec<&String> = t.keys().collect();
                    keys.sort();
                    out.push('{');
                    for k in keys {
                        out.push_str(&format!("{k:?}="));
                        canon(&t[k], out);
                        out.push(';');
                    }
                    out.push('}');
                }
                toml::Value::Array(a) => {
                    out.push('[');
                    for x in a {
                        canon(x, out);
                        out.push(',');
                    }
                    out.push(']');
                }
                toml::Value::Float(x) => out.push_str(&format!("{x:e}")),
                o => out.push_str(&o.to_string()),
            }
        }
        let Ok(mut t) = self.text.parse::<toml::Table>() else {
            return self.text.clone();
        };
        t.remove("results");
        let mut drop = |table: &str, key: &str| {
            if let Some(toml::Value::Table(x)) = t.get_mut(table) {
                x.remove(key);
            }
        };
        drop("study", "name");
        drop("analysis", "keep_runs");
        if self.extensible() {
            drop("design", "samples");
        }
        let mut out = String::new();
        canon(&toml::Value::Table(t), &mut out);
        out
    }

    /// The samples of the design (Saltelli: N (d + 2)).
    pub fn total_samples(&self) -> usize {
        match self.design {
            DesignKind::Saltelli => self.samples * (self.params.len() + 2),
            DesignKind::Morris => self.samples * (self.params.len() + 1),
            _ => self.samples,
        }
    }
}

/// A path in the study file, relative to the study file's folder.
fn carvib_model_resolve(file: &Path, p: &str) -> PathBuf {
    let p = Path::new(p);
    if p.is_absolute() {
        p.to_path_buf()
    } else {
        file.parent().unwrap_or(Path::new(".")).join(p)
    }
}

/// `[design]`: the kind, and the Morris grid levels (only for kind = "morris").
fn design_kind(
    ds: &DesignSection,
    dline: usize,
    fail: &Fail,
) -> Result<(DesignKind, usize), StudyError> {
    let design = match ds.kind.as_str() {
        "monte-carlo" => DesignKind::MonteCarlo,
        "latin-hypercube" => DesignKind::LatinHypercube,
        "sobol" => DesignKind::Sobol,
        "saltelli" => DesignKind::Saltelli,
        "full-factorial" => DesignKind::FullFactorial,
        "morris" => DesignKind::Morris,
        o => return Err(fail(
            Some(dline),
            "design.kind",
            format!("expected \"monte-carlo\", \"latin-hypercube\", \"sobol\", \"saltelli\", \"morris\" or \"full-factorial\", found \"{o}\""),
        )),
    };
    let morris_levels = match (design, ds.levels) {
        (DesignKind::Morris, None) => 4,
        (DesignKind::Morris, Some(l)) if l >= 2 && l % 2 == 0 && l <= 1000 => l,
        (DesignKind::Morris, Some(l)) => {
            return Err(fail(
                Some(dline),
                "design.levels",
                format!("expected an even number of Morris grid levels in 2..=1000 (4 is usual), found {l}"),
            ))
        }
        (_, Some(_)) => {
            return Err(fail(
                Some(dline),
                "design.levels",
                "`levels` is the Morris design's grid (kind = \"morris\"); a parameter's levels go in its [[parameter]] table".into(),
            ))
        }
        (_, None) => 4,
    };
    Ok((design, morris_levels))
}

/// `design.samples` (a full factorial's from its levels), within the limits of the design.
fn sample_count(
    ds: &DesignSection,
    design: DesignKind,
    dline: usize,
    params: &[ParamSpec],
    fail: &Fail,
) -> Result<usize, StudyError> {
    let samples = match design {
        DesignKind::FullFactorial => {
            if ds.samples.is_some() {
                return Err(fail(
                    Some(dline),
                    "design.samples",
                    "a full factorial design has one sample per combination of the levels: remove `samples`".into(),
                ));
            }
            let mut n: usize = 1;
            for (i, p) in params.iter().enumerate() {
                let Dist::Levels(l) = &p.dist else {
                    return Err(fail(
                        Some(p.line),
                        &format!("parameter[{i}].levels"),
                        "a full factorial design needs `levels = [...]` for every parameter".into(),
                    ));
                };
                n = n.saturating_mul(l.len());
            }
            n
        }
        _ => ds.samples.ok_or_else(|| {
            fail(
                Some(dline),
                "design.samples",
                "expected the number of samples".into(),
            )
        })?,
    };
    let per_sample = match design {
        DesignKind::Saltelli => params.len() + 2,
        DesignKind::Morris => params.len() + 1,
        _ => 1,
    };
    if samples == 0 || samples.saturating_mul(per_sample) > MAX_SAMPLES {
        return Err(fail(
            Some(dline),
            "design.samples",
            format!(
                "expected 1..={} samples, found {samples}",
                MAX_SAMPLES / per_sample
            ),
        ));
    }
    if matches!(design, DesignKind::Sobol | DesignKind::Saltelli) {
        let dims = params.len() * if design == DesignKind::Saltelli { 2 } else { 1 };
        if samples > 1 << 16 || dims > 256 {
            return Err(fail(
                Some(dline),
                "design.samples",
                format!("the Sobol sequence (sobol_burley) has at most 65536 points in 256 dimensions; this design needs {samples} points in {dims}"),
            ));
        }
    }
    Ok(samples)
}

/// `[correlation]`: the Gaussian copula's correlation over all parameters (rank
/// correlations of the listed ones, converted), positive definite.
fn copula(
    c: Spanned<CorrelationSection>,
    text: &str,
    design: DesignKind,
    params: &[ParamSpec],
    fail: &Fail,
) -> Result<Vec<Vec<f64>>, StudyError> {
    let cline = Some(line_of(text, c.span().start));
    let c = c.into_inner();
    if matches!(
        design,
        DesignKind::Saltelli | DesignKind::Morris | DesignKind::FullFactorial
    ) {
        return Err(fail(
            cline,
            "correlation",
            format!("correlated parameters need a sampling design (\"monte-carlo\", \"latin-hypercube\" or \"sobol\"): {:?} assumes independent parameters", design),
        ));
    }
    let n = c.parameters.len();
    let mut idx = Vec::new();
    for (k, name) in c.parameters.iter().enumerate() {
        let Some(i) = params.iter().position(|p| &p.name == name) else {
            return Err(fail(
                cline,
                &format!("correlation.parameters[{k}]"),
                format!(
                    "`{name}` is not a parameter (parameters: {})",
                    params
                        .iter()
                        .map(|p| p.name.as_str())
                        .collect::<Vec<_>>()
                        .join(", ")
                ),
            ));
        };
        if idx.contains(&i) {
            return Err(fail(
                cline,
                &format!("correlation.parameters[{k}]"),
                format!("`{name}` is listed twice"),
            ));
        }
        idx.push(i);
    }
    if c.spearman.len() != n || c.spearman.iter().any(|r| r.len() != n) {
        return Err(fail(
            cline,
            "correlation.spearman",
            format!("expected a {n} × {n} matrix (one row and column per listed parameter)"),
        ));
    }
    for a in 0..n {
        for b in 0..n {
            let v = c.spearman[a][b];
            let key = format!("correlation.spearman[{a}][{b}]");
            if a == b && v != 1.0 {
                return Err(fail(
                    cline,
                    &key,
                    format!("expected 1 on the diagonal, found {v}"),
                ));
            }
            if a != b && !(v.is_finite() && v > -1.0 && v < 1.0) {
                return Err(fail(
                    cline,
                    &key,
                    format!("expected a rank correlation in (−1, 1), found {v}"),
                ));
            }
            if c.spearman[b][a] != v {
                return Err(fail(
                    cline,
                    &key,
                    format!(
                        "the matrix is not symmetric: {v} against {} at [{b}][{a}]",
                        c.spearman[b][a]
                    ),
                ));
            }
        }
    }
    let d = params.len();
    let mut m: Vec<Vec<f64>> = (0..d)
        .map(|i| (0..d).map(|j| if i == j { 1.0 } else { 0.0 }).collect())
        .collect();
    for a in 0..n {
        for b in 0..n {
            if a != b {
                m[idx[a]][idx[b]] = crate::design::copula_correlation(c.spearman[a][b]);
            }
        }
    }
    if let Err(row) = crate::design::cholesky(&m) {
        let name = &params[row].name;
        return Err(fail(
            cline,
            "correlation.spearman",
            format!("not a correlation matrix (not positive definite; the Cholesky factorisation fails at `{name}`): some rank correlations contradict each other"),
        ));
    }
    Ok(m)
}

/// `analysis.modes` (numbers or labels) or `analysis.band`: which nominal modes are kept.
fn mode_select(
    aline: Option<usize>,
    a: &AnalysisSection,
    fail: &Fail,
) -> Result<ModeSelect, StudyError> {
    let modes = match (&a.modes, a.band) {
        (Some(_), Some(_)) => {
            return Err(fail(
                aline,
                "analysis.band",
                "give either `modes` (numbers or labels) or `band`, not both".into(),
            ))
        }
        (Some(list), None) => {
            let mut out = Vec::new();
            for (i, v) in list.iter().enumerate() {
                match v {
                    toml::Value::Integer(n) if *n >= 1 => out.push(ModeRef::Number(*n as usize)),
                    toml::Value::String(s) => out.push(ModeRef::Label(s.clone())),
                    o => {
                        return Err(fail(
                            aline,
                            &format!("analysis.modes[{i}]"),
                            format!("expected a mode number (1-based) or a mode label, found {o}"),
                        ))
                    }
                }
            }
            ModeSelect::List(out)
        }
        (None, band) => {
            let b = band.unwrap_or([0.5, 200.0]);
            if !(b[0].is_finite() && b[1].is_finite() && b[0] < b[1]) {
                return Err(fail(
                    aline,
                    "analysis.band",
                    format!("expected [low, high] in Hz, found {b:?}"),
                ));
            }
            ModeSelect::Band(b)
        }
    };
    Ok(modes)
}

/// `analysis.resolution`, `analysis.duration` and `analysis.vary_seed` where given.
fn check_analysis(
    aline: Option<usize>,
    a: &AnalysisSection,
    analysis: &AnalysisKind,
    fail: &Fail,
) -> Result<(), StudyError> {
    if let Some(r) = a.resolution {
        if !(r.is_finite() && r > 0.0) {
            return Err(fail(
                aline,
                "analysis.resolution",
                format!("expected a line spacing > 0 Hz, found {r}"),
            ));
        }
    }
    if let Some(d) = a.duration {
        if !(d.is_finite() && d > 0.0) {
            return Err(fail(
                aline,
                "analysis.duration",
                format!("expected a duration > 0 s, found {d}"),
            ));
        }
    }
    if a.vary_seed == Some(true) && *analysis != AnalysisKind::Run {
        return Err(fail(
            aline,
            "analysis.vary_seed",
            "applies to time-domain studies (analysis = \"run\"): the linear analyses have no random signals".into(),
        ));
    }
    Ok(())
}

/// `[results]`, with its defaults where the study has none.
fn results_section(
    results: Option<Spanned<ResultsSection>>,
    text: &str,
    fail: &Fail,
) -> Result<(ResultsSection, String), StudyError> {
    let (rline, r) = match results {
        Some(r) => (Some(line_of(text, r.span().start)), r.into_inner()),
        None => (
            None,
            ResultsSection {
                key: None,
                envelope_channel: None,
                plots: None,
                plot_format: None,
            },
        ),
    };
    let plot_format = r.plot_format.clone().unwrap_or_else(|| "svg".into());
    if plot_format != "svg" && plot_format != "png" {
        return Err(fail(
            rline,
            "results.plot_format",
            format!("expected \"svg\" or \"png\", found \"{plot_format}\""),
        ));
    }
    Ok((r, plot_format))
}

fn param(
    file: &Path,
    text: &str,
    i: usize,
    line: usize,
    p: ParamSection,
) -> Result<ParamSpec, StudyError> {
    let key_of = |key: &str| {
        format!(
            "parameter[{i}]{}{key}",
            if key.is_empty() { "" } else { "." }
        )
    };
    let fail =
        |key: &str, message: String| StudyError::rule(at(file, Some(line), &key_of(key)), message);
    let dist_line = p
        .distribution
        .as_ref()
        .map_or(line, |d| line_of(text, d.span().start));
    let (keys, key_lines) = param_keys(p.key, p.keys, text, &fail)?;
    let name = p.name.unwrap_or_else(|| keys[0].clone());
    if name.is_empty() || name.contains([',', '"', '\n']) {
        return Err(fail(
            "name",
            format!("`{name}`: a column name needs at least one character and no comma, quote or newline"),
        ));
    }
    let finite = |k: &str, v: Option<f64>| -> Result<Option<f64>, StudyError> {
        match v {
            Some(x) if !x.is_finite() => {
                Err(fail(k, format!("expected a finite number, found {x}")))
            }
            o => Ok(o),
        }
    };
    let (mean, std, median, sigma, min, max) = (
        finite("mean", p.mean)?,
        finite("std", p.std)?,
        finite("median", p.median)?,
        finite("sigma", p.sigma)?,
        finite("min", p.min)?,
        finite("max", p.max)?,
    );
    let dname = p.distribution.map(|d| d.into_inner()).unwrap_or_else(|| {
        if p.levels.is_some() {
            "levels".into()
        } else {
            String::new()
        }
    });
    let given = [
        ("mean", mean.is_some()),
        ("std", std.is_some()),
        ("median", median.is_some()),
        ("sigma", sigma.is_some()),
        ("min", min.is_some()),
        ("max", max.is_some()),
        ("levels", p.levels.is_some()),
        ("mode", p.mode.is_some()),
        ("alpha", p.alpha.is_some()),
        ("beta", p.beta.is_some()),
        ("file", p.file.is_some()),
        ("column", p.column.is_some()),
    ];
    // Every key given that the distribution does not take is refused.
    let only = |allowed: &[&str]| -> Result<(), StudyError> {
        for (n, g) in given {
            if g && !allowed.contains(&n) {
                return Err(fail(
                    n,
                    format!("`{n}` does not apply to distribution \"{dname}\""),
                ));
            }
        }
        Ok(())
    };
    let (mode, alpha, beta) = (
        finite("mode", p.mode)?,
        finite("alpha", p.alpha)?,
        finite("beta", p.beta)?,
    );
    let fields = DistFields {
        mean,
        std,
        median,
        sigma,
        min,
        max,
        mode,
        alpha,
        beta,
        levels: p.levels,
        file: p.file,
        column: p.column,
        absolute: p.absolute,
    };
    let unknown = |o: &str| {
        StudyError::rule(
            at(file, Some(dist_line), &key_of("distribution")),
            format!("expected \"uniform\", \"normal\", \"log-normal\", \"triangular\", \"beta\", \"empirical\" or \"levels\", found \"{o}\""),
        )
    };
    let dist = distribution(&dname, fields, file, &only, &fail, &unknown)?;
    Ok(ParamSpec {
        name,
        keys,
        dist,
        absolute: p.absolute,
        line,
        key_lines,
    })
}

/// `key` (one selector) or `keys` (several, tied) and the line of each.
fn param_keys(
    key: Option<Spanned<String>>,
    keys: Option<Spanned<Vec<String>>>,
    text: &str,
    fail: &dyn Fn(&str, String) -> StudyError,
) -> Result<(Vec<String>, Vec<usize>), StudyError> {
    Ok(match (key, keys) {
        (Some(k), None) => {
            let l = line_of(text, k.span().start);
            (vec![k.into_inner()], vec![l])
        }
        (None, Some(ks)) if !ks.get_ref().is_empty() => {
            let l = line_of(text, ks.span().start);
            let ks = ks.into_inner();
            let n = ks.len();
            (ks, vec![l; n])
        }
        (Some(_), Some(_)) => {
            return Err(fail(
                "keys",
                "give `key` (one selector) or `keys` (several, tied), not both".into(),
            ))
        }
        _ => return Err(fail(
            "key",
            "expected the scene key to vary, e.g. `key = \"joints.top_mount_*.dofs[0].stiffness\"`"
                .into(),
        )),
    })
}

/// `min` < `max` (each unbounded where not given).
fn bounds(
    lo: Option<f64>,
    hi: Option<f64>,
    fail: &dyn Fn(&str, String) -> StudyError,
) -> Result<(f64, f64), StudyError> {
    let (lo, hi) = (lo.unwrap_or(f64::NEG_INFINITY), hi.unwrap_or(f64::INFINITY));
    if lo >= hi {
        return Err(fail(
            "max",
            format!("expected min < max, found {lo} and {hi}"),
        ));
    }
    Ok((lo, hi))
}

/// The numbers and data of a [[parameter]] table that a distribution reads (the numbers
/// checked finite).
struct DistFields {
    mean: Option<f64>,
    std: Option<f64>,
    median: Option<f64>,
    sigma: Option<f64>,
    min: Option<f64>,
    max: Option<f64>,
    mode: Option<f64>,
    alpha: Option<f64>,
    beta: Option<f64>,
    levels: Option<Vec<f64>>,
    file: Option<String>,
    column: Option<String>,
    absolute: bool,
}

/// The distribution `dname` from its fields (`only` refuses the fields it does not take;
/// `unknown` is the error of a name that is no distribution).
fn distribution(
    dname: &str,
    fields: DistFields,
    file: &Path,
    only: &dyn Fn(&[&str]) -> Result<(), StudyError>,
    fail: &dyn Fn(&str, String) -> StudyError,
    unknown: &dyn Fn(&str) -> StudyError,
) -> Result<Dist, StudyError> {
    let DistFields {
        mean,
        std,
        median,
        sigma,
        min,
        max,
        mode,
        alpha,
        beta,
        levels,
        file: data_file,
        column,
        absolute,
    } = fields;
    Ok(match dname {
        "uniform" => {
            only(&["min", "max"])?;
            let (Some(lo), Some(hi)) = (min, max) else {
                return Err(fail("min", "a uniform distribution needs `min` and `max`".into()));
            };
            let (lo, hi) = bounds(Some(lo), Some(hi), fail)?;
            Dist::Uniform { lo, hi }
        }
        "normal" => {
            only(&["mean", "std", "min", "max"])?;
            let mean = mean.unwrap_or(if absolute { f64::NAN } else { 1.0 });
            if !mean.is_finite() {
                return Err(fail("mean", "an absolute normal distribution needs `mean`".into()));
            }
            let Some(std) = std.filter(|s| *s > 0.0) else {
                return Err(fail("std", "a normal distribution needs `std` > 0".into()));
            };
            let (lo, hi) = bounds(min, max, fail)?;
            let d = Dist::Normal { mean, std, lo, hi };
            if d.truncated_mass() < 1e-6 {
                return Err(fail("min", format!("the truncation [{lo}, {hi}] keeps almost nothing of N({mean}, {std}²)")));
            }
            d
        }
        "log-normal" => {
            only(&["median", "sigma", "min", "max"])?;
            let median = median.unwrap_or(if absolute { f64::NAN } else { 1.0 });
            if !(median > 0.0) {
                return Err(fail("median", "a log-normal distribution needs `median` > 0 (absolute: give it)".into()));
            }
            let Some(sigma) = sigma.filter(|s| *s > 0.0) else {
                return Err(fail("sigma", "a log-normal distribution needs `sigma` > 0 (the std of ln x)".into()));
            };
            let (lo, hi) = bounds(min, max, fail)?;
            if hi <= 0.0 {
                return Err(fail("max", "a log-normal value is positive: expected max > 0".into()));
            }
            let d = Dist::LogNormal {
                mu: median.ln(),
                sigma,
                lo: if lo > 0.0 { lo.ln() } else { f64::NEG_INFINITY },
                hi: hi.ln(),
            };
            if d.truncated_mass() < 1e-6 {
                return Err(fail("min", format!("the truncation [{lo}, {hi}] keeps almost nothing of the distribution")));
            }
            d
        }
        "levels" => {
            only(&["levels"])?;
            let l = levels.unwrap_or_default();
            if l.is_empty() || l.iter().any(|x| !x.is_finite()) {
                return Err(fail("levels", "expected a list of finite values".into()));
            }
            Dist::Levels(l)
        }
        "triangular" => {
            only(&["min", "mode", "max"])?;
            let (Some(lo), Some(c), Some(hi)) = (min, mode, max) else {
                return Err(fail("mode", "a triangular distribution needs `min`, `mode` and `max`".into()));
            };
            if !(lo < hi && lo <= c && c <= hi) {
                return Err(fail("mode", format!("expected min <= mode <= max and min < max, found {lo}, {c}, {hi}")));
            }
            Dist::Triangular { lo, mode: c, hi }
        }
        "beta" => {
            only(&["alpha", "beta", "min", "max"])?;
            let (Some(a), Some(b)) = (alpha, beta) else {
                return Err(fail("alpha", "a beta distribution needs `alpha` and `beta` (> 0) and `min`, `max`".into()));
            };
            for (k, v) in [("alpha", a), ("beta", b)] {
                if !(v > 0.0 && v <= 1e4) {
                    return Err(fail(k, format!("expected a shape in (0, 1e4], found {v}")));
                }
            }
            let (Some(lo), Some(hi)) = (min, max) else {
                return Err(fail("min", "a beta distribution needs `min` and `max` (its support)".into()));
            };
            let (lo, hi) = bounds(Some(lo), Some(hi), fail)?;
            Dist::Beta { a, b, lo, hi }
        }
        "empirical" => {
            only(&["file", "column"])?;
            let Some(f) = &data_file else {
                return Err(fail("file", "an empirical distribution needs `file`: a CSV of measured values (one column, or `column = \"name\"` of a header)".into()));
            };
            let path = carvib_model_resolve(file, f);
            let v = read_values(&path, column.as_deref()).map_err(|m| fail("file", m))?;
            Dist::Empirical(v)
        }
        "" => {
            return Err(fail(
                "distribution",
                "expected `distribution = \"uniform\" | \"normal\" | \"log-normal\" | \"triangular\" | \"beta\" | \"empirical\"` or `levels = [...]`".into(),
            ))
        }
        o => return Err(unknown(o)),
    })
}

/// The values of an empirical distribution, sorted: one number per line of a CSV, from the
/// column named `column` of its header line (or the only column); `#` lines and blank
/// lines skipped. Errors name the file and line.
fn read_values(path: &Path, column: Option<&str>) -> Result<Vec<f64>, String> {
    let text = std::fs::read_to_string(path)
        .map_err(|e| format!("{}: cannot read the values: {e}", path.display()))?;
    let mut col: Option<usize> = None;
    let mut out = Vec::new();
    for (n, line) in text.lines().enumerate() {
        let line = line.trim();
        if line.is_empty() || line.starts_with('#') {
            continue;
        }
        let cells: Vec<&str> = line.split(',').map(|c| c.trim()).collect();
        let Some(j) = col else {
            // The first line: a header (names) or already a value.
            let named = cells.iter().position(|c| Some(*c) == column);
            let numeric = cells.iter().all(|c| c.parse::<f64>().is_ok());
            col = Some(match (column, named, numeric) {
                (Some(_), Some(j), _) => j,
                (Some(c), None, _) => {
                    return Err(format!(
                        "{}:{}: no column `{c}` in the header ({})",
                        path.display(),
                        n + 1,
                        cells.join(", ")
                    ))
                }
                (None, _, _) if cells.len() > 1 => {
                    return Err(format!(
                        "{}:{}: {} columns: name the one to use with `column = \"…\"`",
                        path.display(),
                        n + 1,
                        cells.len()
                    ))
                }
                _ => 0,
            });
            if !numeric || column.is_some() {
                continue;
            }
            let j = col.unwrap();
            out.push(parse_cell(path, n, cells[j])?);
            continue;
        };
        let Some(c) = cells.get(j) else {
            return Err(format!(
                "{}:{}: expected at least {} columns",
                path.display(),
                n + 1,
                j + 1
            ));
        };
        out.push(parse_cell(path, n, c)?);
    }
    if out.len() < 2 {
        return Err(format!(
            "{}: {} value(s): an empirical distribution needs at least 2",
            path.display(),
            out.len()
        ));
    }
    out.sort_by(f64::total_cmp);
    Ok(out)
}

fn parse_cell(path: &Path, n: usize, c: &str) -> Result<f64, String> {
    match c.parse::<f64>() {
        Ok(v) if v.is_finite() => Ok(v),
        _ => Err(format!(
            "{}:{}: expected a finite number, found `{c}`",
            path.display(),
            n + 1
        )),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const STUDY: &str = "[study]\nscene = \"car.toml\"\nanalysis = \"modes\"\n\n[design]\nkind = \"monte-carlo\"\nsamples = 3\n\n[[parameter]]\nkey = \"bodies.a.mass\"\nstd = 0.05\ndistribution = \"normal\"\n";

    fn error_of(from: &str, to: &str) -> StudyError {
        assert!(STUDY.contains(from), "{from}");
        Study::parse(Path::new("s.toml"), &STUDY.replace(from, to)).expect_err("must fail")
    }

    #[test]
    fn study_errors_are_typed_and_located() {
        assert!(Study::parse(Path::new("s.toml"), STUDY).is_ok());
        // A rule of the format: at the key, with the line of its table.
        let e = error_of("kind = \"monte-carlo\"", "kind = \"grid\"");
        assert!(
            matches!(&e, StudyError::Rule { rule, .. } if rule.contains("found \"grid\"")),
            "{e:?}"
        );
        assert_eq!(
            (e.file(), e.key()),
            (Some(Path::new("s.toml")), "design.kind")
        );
        assert!(e.line().is_some_and(|l| (5..=6).contains(&l)), "{e}");
        assert_eq!(
            e.to_string(),
            format!("{}: {}", e.location().unwrap(), e.message())
        );
        // A parameter's key is prefixed by its table.
        let e = error_of("std = 0.05", "std = -1.0");
        assert_eq!(e.key(), "parameter[0].std");
        assert!(e.message().contains("`std` > 0"), "{e}");
        // An unknown key: toml's message and line, no key of ours.
        let e = error_of("samples = 3", "sample = 3");
        assert!(
            matches!(&e, StudyError::Syntax { why, .. } if why.contains("sample")),
            "{e:?}"
        );
        assert_eq!((e.key(), e.line()), ("", Some(7)));
        assert!(
            e.to_string().starts_with("s.toml:7: invalid study file: "),
            "{e}"
        );
    }
}
