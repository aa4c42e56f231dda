//! Scene and scenario files: TOML -> raw serde structs -> validated [`Model`].
//!
//! Syntax and type errors come from `toml` with line and column; semantic errors name
//! the dotted key (and the line of its table header when it can be found).

use crate::rig_section::{read_rig, RawDrive, RawFourPost, RawHydropuls, RawShaker};
use crate::*;
use indexmap::IndexMap;
use serde::Deserialize;
use std::path::{Path, PathBuf};

/// Anchors and sensor points farther than this from their body's CoG are rejected as
/// implausible (the largest body of a car is ~1.8 m across; a misplaced decimal point
/// lands metres away).
const MAX_REACH_M: f64 = 3.0;

/// Ranges of the numeric inputs (docs/model.md, "What is validated"). Outside them a value
/// is a unit or typing mistake, or would make the mechanics ill-conditioned (the statics'
/// pseudo-inverse keeps 9 decades of stiffness), or a run too large to allocate.
/// The plausible ranges of the numeric inputs (the CLI flags of the same quantities use them too).
pub mod limits {
    /// |gravity| [m/s²] (about 10 g).
    pub const MAX_GRAVITY: f64 = 100.0;
    /// Body mass [kg]: a gram to 100 t.
    pub const MIN_MASS: f64 = 1e-3;
    pub const MAX_MASS: f64 = 1e5;
    /// Principal moments of inertia [kg m²].
    pub const MIN_INERTIA: f64 = 1e-6;
    pub const MAX_INERTIA: f64 = 1e5;
    /// |CoG coordinate| [m] from the origin.
    pub const MAX_COG_M: f64 = 20.0;
    /// Edge, diameter or width of a drawing shape [m].
    pub const MAX_SHAPE_M: f64 = 20.0;
    /// Joint DOF and spring stiffness [N/m or Nm/rad]; the shipped models go to 1.8e6.
    pub const MAX_STIFFNESS: f64 = 1e10;
    /// Joint DOF and spring damping [Ns/m or Nms/rad].
    pub const MAX_DAMPING: f64 = 1e7;
    /// Breakaway and sliding friction levels [N or Nm].
    pub const MAX_FRICTION: f64 = 1e5;
    /// Stick velocity of dry friction [m/s or rad/s].
    pub const MIN_STICK_VELOCITY: f64 = 1e-8;
    pub const MAX_STICK_VELOCITY: f64 = 0.1;
    /// Time step [s].
    pub const MIN_DT: f64 = 1e-6;
    pub const MAX_DT: f64 = 1e-2;
    /// Solver iterations per step.
    pub const MAX_SUBSTEPS: usize = 100;
    /// Sensor output rate [Hz] (at most 1/dt).
    pub const MIN_SAMPLE_RATE: f64 = 1.0;
    /// Time steps of one run (duration / dt): 10^7 steps are ~20 min of wall time and
    /// 80 MB per excitation channel.
    pub const MAX_STEPS: f64 = 1e7;
    /// FRF lines in the analysis band (band width / resolution).
    pub const MAX_LINES: f64 = 1e6;
    /// Welch averages.
    pub const MAX_AVERAGES: usize = 10_000;
    /// 3D view magnification of displacements.
    pub const MIN_MAGNIFICATION: f64 = 1e-3;
    pub const MAX_MAGNIFICATION: f64 = 1e6;
}
use limits::*;

#[derive(Deserialize, Default)]
#[serde(deny_unknown_fields)]
struct RawFile {
    /// Scenario files: path of the model file they drive (relative to this file).
    model: Option<String>,
    name: Option<String>,
    #[serde(default, deserialize_with = "crate::exact::opt")]
    gravity: Option<[f64; 3]>,
    #[serde(default)]
    bodies: IndexMap<String, RawBody>,
    #[serde(default)]
    joints: IndexMap<String, RawJoint>,
    #[serde(default)]
    springs: IndexMap<String, RawSpring>,
    #[serde(default)]
    tyres: IndexMap<String, RawTyre>,
    sensors: Option<IndexMap<String, RawSensor>>,
    simulation: Option<RawSim>,
    scenario: Option<RawScenario>,
    shaker: Option<RawShaker>,
    hydropuls: Option<RawHydropuls>,
    four_post: Option<RawFourPost>,
    drive: Option<RawDrive>,
    analysis: Option<RawAnalysis>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawBody {
    mass: Option<f64>,
    #[serde(default, deserialize_with = "crate::exact::opt")]
    inertia: Option<[f64; 3]>,
    #[serde(deserialize_with = "crate::exact::arr")]
    cog: [f64; 3],
    #[serde(default)]
    massless: bool,
    shape: Option<RawShape>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawShape {
    #[serde(rename = "box")]
    #[serde(default, deserialize_with = "crate::exact::opt")]
    cuboid: Option<[f64; 3]>,
    #[serde(default, deserialize_with = "crate::exact::opt")]
    plate: Option<[f64; 3]>,
    /// [diameter, width]
    #[serde(default, deserialize_with = "crate::exact::opt")]
    cylinder: Option<[f64; 2]>,
    /// Orientation of the drawing in the body frame: a rotation vector [rad].
    #[serde(default, deserialize_with = "crate::exact::opt")]
    rotation: Option<[f64; 3]>,
}

#[derive(Deserialize, Clone)]
#[serde(untagged)]
pub(crate) enum RawAxis {
    Name(String),
    Vector(#[serde(deserialize_with = "crate::exact::arr")] [f64; 3]),
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawJoint {
    parent: String,
    child: String,
    #[serde(deserialize_with = "crate::exact::arr")]
    at: [f64; 3],
    dofs: Vec<RawDof>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawDof {
    rot: Option<RawAxis>,
    trans: Option<RawAxis>,
    #[serde(default)]
    stiffness: f64,
    #[serde(default)]
    damping: f64,
    friction: Option<RawFriction>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawFriction {
    #[serde(rename = "static")]
    static_level: f64,
    kinetic: f64,
    stick_velocity: Option<f64>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields, tag = "kind", rename_all = "snake_case")]
enum RawSpring {
    /// Relative translation of `body_b` w.r.t. `body_a` at point `at` along `axis`.
    Translation {
        body_a: String,
        body_b: String,
        #[serde(deserialize_with = "crate::exact::arr")]
        at: [f64; 3],
        axis: RawAxis,
        stiffness: f64,
        #[serde(default)]
        damping: f64,
    },
    /// Relative rotation of `body_b` w.r.t. `body_a` about `axis`.
    Rotation {
        body_a: String,
        body_b: String,
        axis: RawAxis,
        stiffness: f64,
        #[serde(default)]
        damping: f64,
    },
    /// Spring on the difference of the left and right suspension travels (relative to `body`).
    AntiRollBar {
        body: String,
        left: String,
        right: String,
        #[serde(deserialize_with = "crate::exact::arr")]
        at_left: [f64; 3],
        #[serde(deserialize_with = "crate::exact::arr")]
        at_right: [f64; 3],
        axis: RawAxis,
        stiffness: f64,
        #[serde(default)]
        damping: f64,
    },
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawTyre {
    wheel: String,
    property_file: String,
    /// Numeric keys of the property file replaced for this tyre (`VERTICAL_STIFFNESS = ...`).
    #[serde(default)]
    tir: IndexMap<String, f64>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawSensor {
    body: String,
    #[serde(deserialize_with = "crate::exact::arr")]
    at: [f64; 3],
    axis: RawAxis,
}

#[derive(Deserialize, Default, Clone)]
#[serde(deny_unknown_fields)]
struct RawSim {
    dt: Option<f64>,
    substeps: Option<usize>,
    sample_rate: Option<f64>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawScenario {
    name: Option<String>,
    seed: Option<u64>,
    settle: Option<f64>,
    duration: Option<f64>,
    magnification: Option<f64>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawAnalysis {
    resolution: Option<f64>,
    averages: Option<usize>,
    overlap: Option<f64>,
    window: Option<String>,
    estimator: Option<String>,
    #[serde(default, deserialize_with = "crate::exact::opt")]
    band: Option<[f64; 2]>,
    friction: Option<String>,
}

/// Reads a model file (or the model a scenario file points to).
pub fn load_model(path: &Path) -> Result<Model, ModelError> {
    Ok(load_scenario(path)?.model)
}

/// Reads a scenario file: `model = "..."` plus rig and analysis; a plain model file is a
/// scenario without a rig.
pub fn load_scenario(path: &Path) -> Result<Scenario, ModelError> {
    load_scenario_with(path, &[])
}

/// As [`load_scenario`], with the text of some files given instead of read from disk (a
/// parameter study's edited copy of the model file): `texts` holds (path, text) pairs, the
/// paths as the scenario resolves them (`model = "..."` joined to the scenario's folder).
pub fn load_scenario_with(
    path: &Path,
    texts: &[(PathBuf, String)],
) -> Result<Scenario, ModelError> {
    let read_raw = |p: &Path| match texts.iter().find(|(q, _)| q == p) {
        Some((_, t)) => parse_raw(p, t.clone()),
        None => read_raw(p),
    };
    let (raw, text) = read_raw(path)?;
    let mut texts = vec![(path.to_path_buf(), text.clone())];
    let ctx = Ctx {
        file: path.to_path_buf(),
        text: text.clone(),
    };
    // A scenario reuses a model file; its own sensors/simulation override the model's.
    let (mut model_raw, model_ctx) = match &raw.model {
        Some(rel) => {
            if !raw.bodies.is_empty() || !raw.joints.is_empty() {
                return Err(ctx.err(
                    "model",
                    "a scenario that names a model file must not define bodies or joints itself",
                ));
            }
            // Model keys a scenario cannot override: say so instead of ignoring them.
            for (key, present) in [
                ("springs", !raw.springs.is_empty()),
                ("tyres", !raw.tyres.is_empty()),
                ("gravity", raw.gravity.is_some()),
            ] {
                if present {
                    return Err(ctx.err(
                        key,
                        &format!("`{key}` belongs in the model file `{rel}`: a scenario may only replace [sensors] and override [simulation]"),
                    ));
                }
            }
            let mpath = resolve(path, rel);
            if !mpath.exists() {
                return Err(ctx.err(
                    "model",
                    &format!("model file `{}` does not exist", mpath.display()),
                ));
            }
            let (m, mtext) = read_raw(&mpath)?;
            if m.model.is_some() {
                return Err(ModelError::rule(
                    Location::file(&mpath).at_key("model"),
                    "a model file cannot itself point to another model",
                ));
            }
            texts.push((mpath.clone(), mtext.clone()));
            (
                m,
                Ctx {
                    file: mpath,
                    text: mtext,
                },
            )
        }
        None => (RawFile::default(), ctx.clone()),
    };
    let scenario_only = raw.model.is_some();
    let mut raw = raw;
    // Which file each overridable value comes from: its errors name that file.
    let mut src = Sources {
        sensors: &model_ctx,
        dt: &model_ctx,
        substeps: &model_ctx,
        sample_rate: &model_ctx,
    };
    if scenario_only {
        if let Some(s) = raw.sensors.take() {
            model_raw.sensors = Some(s);
            src.sensors = &ctx;
        }
        let mut sim = model_raw.simulation.clone().unwrap_or_default();
        if let Some(o) = raw.simulation.take() {
            if o.dt.is_some() {
                src.dt = &ctx;
            }
            if o.substeps.is_some() {
                src.substeps = &ctx;
            }
            if o.sample_rate.is_some() {
                src.sample_rate = &ctx;
            }
            sim.dt = o.dt.or(sim.dt);
            sim.substeps = o.substeps.or(sim.substeps);
            sim.sample_rate = o.sample_rate.or(sim.sample_rate);
        }
        model_raw.simulation = Some(sim);
    } else {
        model_raw = std::mem::take(&mut raw);
        // Keep the rig sections where the code below looks for them.
        raw.scenario = model_raw.scenario.take();
        raw.shaker = model_raw.shaker.take();
        raw.hydropuls = model_raw.hydropuls.take();
        raw.four_post = model_raw.four_post.take();
        raw.drive = model_raw.drive.take();
        raw.analysis = model_raw.analysis.take();
    }
    let model = build_model(&model_raw, &model_ctx, &src, texts)?;
    build_scenario(&raw, model, &ctx, src.dt)
}

/// The file each value that a scenario may override was read from.
struct Sources<'a> {
    sensors: &'a Ctx,
    dt: &'a Ctx,
    substeps: &'a Ctx,
    sample_rate: &'a Ctx,
}

#[derive(Clone)]
pub(crate) struct Ctx {
    pub(crate) file: PathBuf,
    text: String,
}

impl Ctx {
    /// A broken rule of the scene format at `key`.
    pub(crate) fn err(&self, key: &str, message: &str) -> ModelError {
        ModelError::rule(self.at(key), message)
    }
    /// The place of `key` in this file (with its line, where it can be found).
    pub(crate) fn at(&self, key: &str) -> Location {
        Location::file(&self.file)
            .at_line(self.line_of(key))
            .at_key(key)
    }
    /// Line of a dotted key: the line of the key inside the longest table header `[a.b]`
    /// that prefixes it (the k-th `{ ... }` line of a multi-line array for `key[k]`), else
    /// the header's line, else a top-level `a = ...` line.
    fn line_of(&self, key: &str) -> Option<usize> {
        let parts: Vec<&str> = key.split('.').collect();
        let bare = |p: &str| p.split('[').next().unwrap_or(p).to_string();
        let index = |p: &str| -> Option<usize> {
            let i = p.find('[')?;
            p[i + 1..].trim_end_matches(']').parse().ok()
        };
        let lines: Vec<&str> = self.text.lines().collect();
        let header = |l: &str| -> Option<String> {
            let t = l.trim();
            let t = t.strip_prefix('[')?;
            if t.starts_with('[') {
                return None;
            }
            Some(t[..t.find(']')?].trim().to_string())
        };
        let is_key = |l: &str, k: &str| {
            let t = l.trim_start();
            t.strip_prefix(k)
                .is_some_and(|r| r.trim_start().starts_with('='))
        };
        // The line of `sub` (or of its k-th element) in the table starting after line `from`.
        let in_table = |from: usize, sub: &str| -> Option<usize> {
            let name = bare(sub);
            for (j, l) in lines.iter().enumerate().skip(from) {
                if header(l).is_some() {
                    return None;
                }
                if is_key(l, &name) {
                    if let Some(k) = index(sub) {
                        let rest = l.split_once('=').map(|x| x.1.trim()).unwrap_or("");
                        if rest == "[" || rest.starts_with("[ #") || rest.starts_with("[#") {
                            let mut n = 0;
                            for (m, l2) in lines.iter().enumerate().skip(j + 1) {
                                let t2 = l2.trim_start();
                                if t2.starts_with(']') || header(l2).is_some() {
                                    break;
                                }
                                if t2.starts_with('{') {
                                    if n == k {
                                        return Some(m + 1);
                                    }
                                    n += 1;
                                }
                            }
                        }
                    }
                    return Some(j + 1);
                }
            }
            None
        };
        let names: Vec<String> = parts.iter().map(|p| bare(p)).collect();
        for n in (1..=parts.len()).rev() {
            let head = names[..n].join(".");
            if let Some(i) = lines
                .iter()
                .position(|l| header(l).as_deref() == Some(&head))
            {
                return parts
                    .get(n)
                    .and_then(|sub| in_table(i + 1, sub))
                    .or(Some(i + 1));
            }
        }
        in_table(0, parts.first()?)
    }
}

pub(crate) fn resolve(base: &Path, rel: &str) -> PathBuf {
    let p = Path::new(rel);
    if p.is_absolute() {
        p.to_path_buf()
    } else {
        base.parent().unwrap_or(Path::new(".")).join(p)
    }
}

fn read_raw(path: &Path) -> Result<(RawFile, String), ModelError> {
    let text = crate::read_text(path, crate::MAX_SCENE_BYTES).map_err(|e| ModelError::Read {
        at: Location::file(path),
        why: e.to_string(),
    })?;
    parse_raw(path, text)
}

fn parse_raw(path: &Path, text: String) -> Result<(RawFile, String), ModelError> {
    let raw: RawFile = toml::from_str(&text).map_err(|e| ModelError::Syntax {
        at: Location::file(path),
        why: e.to_string(),
    })?;
    Ok((raw, text))
}

pub(crate) fn vec3(v: [f64; 3]) -> Vector3<f64> {
    Vector3::new(v[0], v[1], v[2])
}

pub(crate) fn finite(ctx: &Ctx, key: &str, v: &[f64]) -> Result<(), ModelError> {
    if v.iter().all(|x| x.is_finite()) {
        Ok(())
    } else {
        Err(ModelError::NotFinite { at: ctx.at(key) })
    }
}

pub(crate) fn axis(ctx: &Ctx, key: &str, a: &RawAxis) -> Result<Unit<Vector3<f64>>, ModelError> {
    let v = match a {
        RawAxis::Name(n) => match n.as_str() {
            "x" | "+x" => Vector3::x(),
            "y" | "+y" => Vector3::y(),
            "z" | "+z" => Vector3::z(),
            "-x" => -Vector3::x(),
            "-y" => -Vector3::y(),
            "-z" => -Vector3::z(),
            _ => {
                return Err(ModelError::BadAxis {
                    at: ctx.at(key),
                    found: n.clone(),
                })
            }
        },
        RawAxis::Vector(v) => {
            finite(ctx, key, v)?;
            let v = vec3(*v);
            // Whose norm overflows ([1e300, 0, 1e300]): scaled by the largest component
            // first (only then, so that ordinary axes keep their bits).
            if v.norm().is_finite() {
                v
            } else {
                v / v.amax()
            }
        }
    };
    let n = v.norm();
    if n < 1e-9 {
        return Err(ModelError::ZeroAxis { at: ctx.at(key) });
    }
    Ok(Unit::new_normalize(v))
}

pub(crate) fn positive(ctx: &Ctx, key: &str, v: f64, what: &str) -> Result<f64, ModelError> {
    if v.is_finite() && v > 0.0 {
        Ok(v)
    } else {
        Err(ModelError::NotPositive {
            at: ctx.at(key),
            what: what.to_string(),
            value: v,
        })
    }
}

/// A number for messages: `1e-6`, `1e10`, `0.05`, `3600`.
/// A derived number (a product, a sum) for a message: 6 significant digits, so that
/// 162.51500000000001 reads 162.515 (`num` keeps what the user typed exactly).
pub(crate) fn approx(x: f64) -> String {
    if x == 0.0 || !x.is_finite() {
        return format!("{x}");
    }
    let digits = (5 - x.abs().log10().floor() as i32).clamp(0, 12) as usize;
    let t = format!("{x:.digits$}");
    if t.contains('.') {
        t.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        t
    }
}

/// A number for messages as typed (`1e-6`, `1e300`, `0.05`, `3600`): the CLI flags' errors use it too.
pub fn num(x: f64) -> String {
    if x != 0.0 && x.is_finite() && (x.abs() >= 1e6 || x.abs() < 1e-3) {
        format!("{x:e}")
    } else {
        format!("{x}")
    }
}

/// `v` finite and in `[min, max]` (`(min, max]` when `open_min`): below the range says what
/// was expected, above it says the value is not plausible and gives the limit.
pub(crate) fn ranged(
    ctx: &Ctx,
    key: &str,
    v: f64,
    what: &str,
    min: f64,
    open_min: bool,
    max: f64,
) -> Result<f64, ModelError> {
    if !v.is_finite() {
        return Err(ModelError::NotFiniteValue {
            at: ctx.at(key),
            what: what.to_string(),
            value: v,
        });
    }
    if v < min || (open_min && v == min) || v > max {
        return Err(ModelError::OutOfRange {
            at: ctx.at(key),
            what: what.to_string(),
            value: v,
            min,
            open_min,
            max,
        });
    }
    Ok(v)
}

fn build_model(
    raw: &RawFile,
    ctx: &Ctx,
    src: &Sources,
    source_texts: Vec<(PathBuf, String)>,
) -> Result<Model, ModelError> {
    if raw.bodies.is_empty() {
        return Err(ctx.err(
            "bodies",
            "the model has no bodies (expected [bodies.<name>] tables)",
        ));
    }
    let bodies = raw
        .bodies
        .iter()
        .map(|(name, b)| body(ctx, name, b))
        .collect::<Result<Vec<_>, _>>()?;
    let joints = raw
        .joints
        .iter()
        .map(|(name, j)| joint(ctx, &bodies, name, j))
        .collect::<Result<Vec<_>, _>>()?;
    check_tree(ctx, &bodies, &joints)?;
    let springs = raw
        .springs
        .iter()
        .map(|(name, s)| spring(ctx, &bodies, name, s))
        .collect::<Result<Vec<_>, _>>()?;
    let tyres = tyres(ctx, &bodies, &joints, &raw.tyres)?;
    let sensors = sensors(raw, src, &bodies)?;
    let simulation = sim_settings(raw, src)?;
    let gravity = gravity(raw, ctx, !tyres.is_empty())?;
    Ok(Model {
        name: raw.name.clone().unwrap_or_else(|| {
            ctx.file
                .file_stem()
                .map(|s| s.to_string_lossy().into_owned())
                .unwrap_or_default()
        }),
        source: ctx.file.clone(),
        source_texts,
        gravity,
        bodies,
        joints,
        springs,
        tyres,
        sensors,
        simulation,
    })
}

/// One `[bodies.<name>]` table: mass and inertia (plausible, a real rigid body), CoG,
/// drawing.
fn body(ctx: &Ctx, name: &str, b: &RawBody) -> Result<Body, ModelError> {
    let key = format!("bodies.{name}");
    if name == "ground" {
        return Err(ctx.err(&key, "`ground` is reserved for the fixed world"));
    }
    for (k, c) in b.cog.iter().enumerate() {
        let ck = format!("{key}.cog[{k}]");
        if !c.is_finite() {
            return Err(ctx.err(&ck, &format!("expected a finite coordinate [m], found {c}")));
        }
        if c.abs() > MAX_COG_M {
            return Err(ctx.err(
                &ck,
                &format!(
                    "CoG {} m from the origin: expected metres (limit {MAX_COG_M} m)",
                    num(*c)
                ),
            ));
        }
    }
    let (mass, inertia) = if b.massless {
        if b.mass.unwrap_or(0.0) != 0.0 || b.inertia.is_some_and(|i| i.iter().any(|&x| x != 0.0)) {
            return Err(ctx.err(
                &key,
                "a body declared `massless = true` must not have mass or inertia",
            ));
        }
        (0.0, Vector3::zeros())
    } else {
        let m = b.mass.ok_or_else(|| {
            ctx.err(
                &format!("{key}.mass"),
                "missing: expected the mass [kg] (or `massless = true` for a kinematic link)",
            )
        })?;
        let m = ranged(
            ctx,
            &format!("{key}.mass"),
            m,
            "mass [kg]",
            MIN_MASS,
            false,
            MAX_MASS,
        )?;
        let i = b.inertia.ok_or_else(|| {
            ctx.err(
                &format!("{key}.inertia"),
                "missing: expected [Ixx, Iyy, Izz] about the CoG [kg m^2]",
            )
        })?;
        for (k, v) in i.iter().enumerate() {
            ranged(
                ctx,
                &format!("{key}.inertia[{k}]"),
                *v,
                "principal moment of inertia [kg m^2]",
                MIN_INERTIA,
                false,
                MAX_INERTIA,
            )?;
            // A radius of gyration beyond the reach of a body's points is a slip.
            let r = (v / m).sqrt();
            if r > MAX_REACH_M {
                return Err(ctx.err(&format!("{key}.inertia[{k}]"), &format!("{} kg m^2 on a body of {} kg (`{key}.mass`) is a radius of gyration of {r:.1} m: not plausible (limit {MAX_REACH_M} m)", num(*v), num(m))));
            }
        }
        // Principal moments of any real body satisfy the triangle inequality.
        let (a, bb, c) = (i[0], i[1], i[2]);
        let tol = 1e-9 * (a + bb + c);
        if a + bb < c - tol || bb + c < a - tol || a + c < bb - tol {
            return Err(ctx.err(&format!("{key}.inertia"), &format!("[{a}, {bb}, {c}] violates the triangle inequality (Ixx+Iyy >= Izz, ...): no rigid body has these moments")));
        }
        (m, vec3(i))
    };
    if let Some(s) = &b.shape {
        let sizes = [
            ("box", s.cuboid.map(|v| v.to_vec())),
            ("plate", s.plate.map(|v| v.to_vec())),
            ("cylinder", s.cylinder.map(|v| v.to_vec())),
        ];
        for (n, v) in sizes {
            for (k, x) in v.iter().flatten().enumerate() {
                ranged(
                    ctx,
                    &format!("{key}.shape.{n}[{k}]"),
                    *x,
                    "shape size [m]",
                    0.0,
                    true,
                    MAX_SHAPE_M,
                )?;
            }
        }
    }
    let shape = match &b.shape {
        None => None,
        Some(s) => Some(match (s.cuboid, s.plate, s.cylinder) {
            (Some(v), None, None) => Shape::Box(v),
            (None, Some(v), None) => Shape::Plate(v),
            (None, None, Some([d, w])) => Shape::Cylinder { diameter: d, width: w },
            _ => return Err(ctx.err(&format!("{key}.shape"), "expected exactly one of box = [lx, ly, lz], plate = [lx, ly, lz], cylinder = [diameter, width] (and optionally rotation = [rx, ry, rz])")),
        }),
    };
    let shape_rotation = match b.shape.as_ref().and_then(|s| s.rotation) {
        Some(r) => {
            for (k, x) in r.iter().enumerate() {
                ranged(
                    ctx,
                    &format!("{key}.shape.rotation[{k}]"),
                    *x,
                    "rotation-vector component [rad]",
                    -2.0 * std::f64::consts::PI,
                    false,
                    2.0 * std::f64::consts::PI,
                )?;
            }
            vec3(r)
        }
        None => Vector3::zeros(),
    };
    Ok(Body {
        name: name.to_string(),
        mass,
        inertia,
        cog: vec3(b.cog),
        massless: b.massless,
        shape,
        shape_rotation,
    })
}

/// The model's bodies, for the sections that name them.
struct Bodies<'a>(&'a [Body]);

impl Bodies<'_> {
    /// The body (or, where `allow_ground`, the ground) called `name`.
    fn attach(
        &self,
        ctx: &Ctx,
        key: &str,
        name: &str,
        allow_ground: bool,
    ) -> Result<Attach, ModelError> {
        if name == "ground" {
            return if allow_ground {
                Ok(Attach::Ground)
            } else {
                Err(ctx.err(key, "expected a body, found `ground`"))
            };
        }
        self.0
            .iter()
            .position(|b| b.name == name)
            .map(Attach::Body)
            .ok_or_else(|| {
                let names: Vec<&str> = self.0.iter().map(|b| b.name.as_str()).collect();
                ctx.err(
                    key,
                    &format!(
                        "unknown body `{name}`; the bodies are: {}",
                        names.join(", ")
                    ),
                )
            })
    }

    /// A point `p` of the body `a` must lie within [`MAX_REACH_M`] of its CoG.
    fn reach(
        &self,
        ctx: &Ctx,
        key: &str,
        p: Vector3<f64>,
        a: Attach,
        what: &str,
    ) -> Result<(), ModelError> {
        if let Attach::Body(i) = a {
            let d = (p - self.0[i].cog).norm();
            if !(d <= MAX_REACH_M) {
                let c = self.0[i].cog;
                let dist = if d.is_finite() {
                    format!("{} m", num((d * 100.0).round() / 100.0))
                } else {
                    "beyond 1e300 m".to_string()
                };
                return Err(ctx.err(key, &format!("{what} at [{}, {}, {}] is {dist} from the CoG of `{}` (`bodies.{}.cog` = [{}, {}, {}]): not plausible (limit {MAX_REACH_M} m); check the coordinates", num(p.x), num(p.y), num(p.z), self.0[i].name, self.0[i].name, c.x, c.y, c.z)));
            }
        }
        Ok(())
    }
}

/// One `[joints.<name>]` table: parent, child, anchor and its DOFs.
fn joint(ctx: &Ctx, bodies: &[Body], name: &str, j: &RawJoint) -> Result<Joint, ModelError> {
    let refs = Bodies(bodies);
    let key = format!("joints.{name}");
    let parent = refs.attach(ctx, &format!("{key}.parent"), &j.parent, true)?;
    let child = match refs.attach(ctx, &format!("{key}.child"), &j.child, false)? {
        Attach::Body(c) => c,
        Attach::Ground => unreachable!(),
    };
    if parent == Attach::Body(child) {
        return Err(ctx.err(&key, "parent and child are the same body"));
    }
    finite(ctx, &format!("{key}.at"), &j.at)?;
    let anchor = vec3(j.at);
    refs.reach(ctx, &format!("{key}.at"), anchor, parent, "joint location")?;
    refs.reach(
        ctx,
        &format!("{key}.at"),
        anchor,
        Attach::Body(child),
        "joint location",
    )?;
    if j.dofs.is_empty() {
        return Err(ctx.err(
            &format!("{key}.dofs"),
            "a joint needs at least one DOF ({ rot = \"x\", ... } or { trans = \"z\", ... })",
        ));
    }
    let dofs = j
        .dofs
        .iter()
        .enumerate()
        .map(|(k, d)| joint_dof(ctx, &format!("{key}.dofs[{k}]"), d))
        .collect::<Result<Vec<_>, _>>()?;
    // Two DOFs of the same kind about parallel axes at one point are degenerate.
    for a in 0..dofs.len() {
        for b in a + 1..dofs.len() {
            if dofs[a].kind == dofs[b].kind && dofs[a].axis.dot(&dofs[b].axis).abs() > 1.0 - 1e-6 {
                return Err(ctx.err(
                    &format!("{key}.dofs"),
                    &format!("DOFs {a} and {b} have the same kind and parallel axes (`{key}.dofs[{a}].{t}` ∥ `{key}.dofs[{b}].{t}`)", t = match dofs[a].kind { DofKind::Rotation => "rot", DofKind::Translation => "trans" }),
                ));
            }
        }
    }
    Ok(Joint {
        name: name.to_string(),
        parent,
        child,
        anchor,
        dofs,
    })
}

/// One DOF `{ rot | trans = <axis>, stiffness, damping, friction }` of a joint (`dk`: its key).
fn joint_dof(ctx: &Ctx, dk: &str, d: &RawDof) -> Result<JointDof, ModelError> {
    let (kind, ax) = match (&d.rot, &d.trans) {
        (Some(a), None) => (DofKind::Rotation, a),
        (None, Some(a)) => (DofKind::Translation, a),
        _ => {
            return Err(ctx.err(
                &dk,
                "expected exactly one of `rot = <axis>` or `trans = <axis>`",
            ))
        }
    };
    let axis = axis(
        ctx,
        &format!(
            "{dk}.{}",
            if kind == DofKind::Rotation {
                "rot"
            } else {
                "trans"
            }
        ),
        ax,
    )?;
    let stiffness = ranged(
        ctx,
        &format!("{dk}.stiffness"),
        d.stiffness,
        "stiffness [N/m or Nm/rad]",
        0.0,
        false,
        MAX_STIFFNESS,
    )?;
    let damping = ranged(
        ctx,
        &format!("{dk}.damping"),
        d.damping,
        "damping [Ns/m or Nms/rad]",
        0.0,
        false,
        MAX_DAMPING,
    )?;
    let friction = match &d.friction {
        None => None,
        Some(f) => {
            let fk = format!("{dk}.friction");
            let s = ranged(
                ctx,
                &format!("{fk}.static"),
                f.static_level,
                "breakaway force [N or Nm]",
                0.0,
                false,
                MAX_FRICTION,
            )?;
            let kn = ranged(
                ctx,
                &format!("{fk}.kinetic"),
                f.kinetic,
                "sliding force [N or Nm]",
                0.0,
                false,
                MAX_FRICTION,
            )?;
            if kn > s {
                return Err(ctx.err(
                    &fk,
                    &format!("kinetic level {} exceeds the static (breakaway) level {} (`{fk}.kinetic` > `{fk}.static`)", num(kn), num(s)),
                ));
            }
            let v = ranged(
                ctx,
                &format!("{fk}.stick_velocity"),
                f.stick_velocity.unwrap_or(1e-4),
                "stick velocity [m/s or rad/s]",
                MIN_STICK_VELOCITY,
                false,
                MAX_STICK_VELOCITY,
            )?;
            Some(DryFriction {
                static_level: s,
                kinetic_level: kn,
                stick_velocity: v,
            })
        }
    };
    Ok(JointDof {
        kind,
        axis,
        stiffness,
        damping,
        friction,
    })
}

/// The joints form a tree: each body the child of at most one joint, one root (the only
/// body that may be joined to `ground`), no cycles, massless links carrying mass.
fn check_tree(ctx: &Ctx, bodies: &[Body], joints: &[Joint]) -> Result<(), ModelError> {
    for (bi, b) in bodies.iter().enumerate() {
        let n = joints.iter().filter(|j| j.child == bi).count();
        if n > 1 {
            return Err(ctx.err(
                &format!("bodies.{}", b.name),
                "is the child of more than one joint: close loops with [springs] instead",
            ));
        }
    }
    let roots: Vec<usize> = (0..bodies.len())
        .filter(|&b| {
            !joints
                .iter()
                .any(|j| j.child == b && j.parent != Attach::Ground)
        })
        .collect();
    if roots.len() != 1 {
        let names: Vec<&str> = roots.iter().map(|&r| bodies[r].name.as_str()).collect();
        return Err(ctx.err("joints", &format!("expected exactly one root body (no parent joint, or joined to `ground`), found {}: {}", roots.len(), names.join(", "))));
    }
    if joints.iter().any(|j| j.parent == Attach::Ground)
        && joints.iter().filter(|j| j.parent == Attach::Ground).count() > 1
    {
        return Err(ctx.err("joints", "only the root body may be joined to `ground` (close other ground connections with [springs])"));
    }
    if let Some(j) = joints.iter().find(|j| j.parent == Attach::Ground) {
        if j.child != roots[0] {
            return Err(ctx.err(
                &format!("joints.{}", j.name),
                "only the root body may be joined to `ground`",
            ));
        }
    }
    // Cycle check: walk up from every body.
    for start in 0..bodies.len() {
        let mut b = start;
        let mut steps = 0;
        while let Some(j) = joints.iter().find(|j| j.child == b) {
            match j.parent {
                Attach::Ground => break,
                Attach::Body(p) => b = p,
            }
            steps += 1;
            if steps > bodies.len() {
                return Err(ctx.err(
                    &format!("bodies.{}", bodies[start].name),
                    "joints form a cycle: close loops with [springs]",
                ));
            }
        }
    }
    // Massless links must carry mass downstream, else their DOFs have no inertia.
    for (bi, b) in bodies.iter().enumerate() {
        if b.massless && !joints.iter().any(|j| j.parent == Attach::Body(bi)) {
            return Err(ctx.err(
                &format!("bodies.{}", b.name),
                "a massless body must be the parent of another body (its DOFs need inertia)",
            ));
        }
    }
    Ok(())
}

/// One `[springs.<name>]` element that closes a loop: its terms, stiffness and damping.
fn spring(ctx: &Ctx, bodies: &[Body], name: &str, s: &RawSpring) -> Result<Spring, ModelError> {
    let refs = Bodies(bodies);
    let key = format!("springs.{name}");
    let t =
        |a: Attach, kind: DofKind, point: Vector3<f64>, axis: Unit<Vector3<f64>>, c: f64| Term {
            attach: a,
            kind,
            point,
            axis,
            coefficient: c,
        };
    let (k, c, terms) = match s {
        RawSpring::Translation {
            body_a,
            body_b,
            at,
            axis: ax,
            stiffness,
            damping,
        } => {
            let a = refs.attach(ctx, &format!("{key}.body_a"), body_a, true)?;
            let b = refs.attach(ctx, &format!("{key}.body_b"), body_b, true)?;
            finite(ctx, &format!("{key}.at"), at)?;
            let p = vec3(*at);
            refs.reach(ctx, &format!("{key}.at"), p, a, "spring point")?;
            refs.reach(ctx, &format!("{key}.at"), p, b, "spring point")?;
            let ax = axis(ctx, &format!("{key}.axis"), ax)?;
            (
                *stiffness,
                *damping,
                vec![
                    t(b, DofKind::Translation, p, ax, 1.0),
                    t(a, DofKind::Translation, p, ax, -1.0),
                ],
            )
        }
        RawSpring::Rotation {
            body_a,
            body_b,
            axis: ax,
            stiffness,
            damping,
        } => {
            let a = refs.attach(ctx, &format!("{key}.body_a"), body_a, true)?;
            let b = refs.attach(ctx, &format!("{key}.body_b"), body_b, true)?;
            let ax = axis(ctx, &format!("{key}.axis"), ax)?;
            let z = Vector3::zeros();
            (
                *stiffness,
                *damping,
                vec![
                    t(b, DofKind::Rotation, z, ax, 1.0),
                    t(a, DofKind::Rotation, z, ax, -1.0),
                ],
            )
        }
        RawSpring::AntiRollBar {
            body,
            left,
            right,
            at_left,
            at_right,
            axis: ax,
            stiffness,
            damping,
        } => {
            let bd = refs.attach(ctx, &format!("{key}.body"), body, false)?;
            let l = refs.attach(ctx, &format!("{key}.left"), left, false)?;
            let r = refs.attach(ctx, &format!("{key}.right"), right, false)?;
            finite(ctx, &format!("{key}.at_left"), at_left)?;
            finite(ctx, &format!("{key}.at_right"), at_right)?;
            let (pl, pr) = (vec3(*at_left), vec3(*at_right));
            refs.reach(ctx, &format!("{key}.at_left"), pl, l, "bar end")?;
            refs.reach(ctx, &format!("{key}.at_right"), pr, r, "bar end")?;
            let ax = axis(ctx, &format!("{key}.axis"), ax)?;
            (
                *stiffness,
                *damping,
                vec![
                    t(l, DofKind::Translation, pl, ax, 1.0),
                    t(bd, DofKind::Translation, pl, ax, -1.0),
                    t(r, DofKind::Translation, pr, ax, -1.0),
                    t(bd, DofKind::Translation, pr, ax, 1.0),
                ],
            )
        }
    };
    let stiffness = ranged(
        ctx,
        &format!("{key}.stiffness"),
        k,
        "stiffness [N/m or Nm/rad]",
        0.0,
        false,
        MAX_STIFFNESS,
    )?;
    let damping = ranged(
        ctx,
        &format!("{key}.damping"),
        c,
        "damping [Ns/m or Nms/rad]",
        0.0,
        false,
        MAX_DAMPING,
    )?;
    Ok(Spring {
        name: name.to_string(),
        stiffness,
        damping,
        terms,
    })
}

/// The `[tyres.<name>]` tables: one tyre per wheel, an existing property file, a wheel that
/// spins about its CoG.
fn tyres(
    ctx: &Ctx,
    bodies: &[Body],
    joints: &[Joint],
    raw_tyres: &IndexMap<String, RawTyre>,
) -> Result<Vec<Tyre>, ModelError> {
    let refs = Bodies(bodies);
    let mut tyres = Vec::new();
    for (name, t) in raw_tyres {
        let key = format!("tyres.{name}");
        let wheel = match refs.attach(ctx, &format!("{key}.wheel"), &t.wheel, false)? {
            Attach::Body(w) => w,
            Attach::Ground => unreachable!(),
        };
        if let Some(other) = tyres.iter().find(|o: &&Tyre| o.wheel == wheel) {
            return Err(ctx.err(
                &format!("{key}.wheel"),
                &format!(
                    "tyres `{}` and `{name}` are on the same wheel `{}`: one tyre per wheel",
                    other.name, t.wheel
                ),
            ));
        }
        let property_file = resolve(&ctx.file, &t.property_file);
        if !property_file.is_file() {
            return Err(ctx.err(
                &format!("{key}.property_file"),
                &format!(
                    "tyre property file `{}` does not exist",
                    property_file.display()
                ),
            ));
        }
        // The tyre law takes the wheel's CoG as its centre: the wheel must spin about it.
        if let Some(j) = joints.iter().find(|j| j.child == wheel) {
            let c = bodies[wheel].cog;
            for (k, d) in j.dofs.iter().enumerate() {
                let off = (c - j.anchor).cross(&d.axis).norm();
                if d.kind == DofKind::Rotation && d.axis.y.abs() > 0.99 && !(off <= 5e-3) {
                    return Err(ctx.err(
                        &format!("joints.{}.at", j.name),
                        &format!("the spin axis of `{}` (`joints.{}.dofs[{k}]`) through [{}, {}, {}] misses its CoG (`bodies.{}.cog` = [{}, {}, {}]) by {} m: the wheel of tyre `{name}` must spin about its centre (limit 5 mm)", t.wheel, j.name, j.anchor.x, j.anchor.y, j.anchor.z, t.wheel, c.x, c.y, c.z, num((off * 1e4).round() / 1e4)),
                    ));
                }
            }
        }
        for (k, v) in &t.tir {
            if !v.is_finite() {
                return Err(ctx.err(&format!("{key}.tir.{k}"), "expected a finite number"));
            }
        }
        tyres.push(Tyre {
            name: name.clone(),
            wheel,
            property_file,
            tir_overrides: t.tir.iter().map(|(k, v)| (k.clone(), *v)).collect(),
        });
    }
    Ok(tyres)
}

/// The `[sensors.<name>]` tables (from the scenario where it replaces them).
fn sensors(raw: &RawFile, src: &Sources, bodies: &[Body]) -> Result<Vec<Sensor>, ModelError> {
    let refs = Bodies(bodies);
    let mut sensors = Vec::new();
    if let Some(ss) = &raw.sensors {
        for (name, s) in ss {
            let key = format!("sensors.{name}");
            let sctx = src.sensors;
            let body = match refs.attach(sctx, &format!("{key}.body"), &s.body, false)? {
                Attach::Body(b) => b,
                Attach::Ground => unreachable!(),
            };
            finite(sctx, &format!("{key}.at"), &s.at)?;
            let point = vec3(s.at);
            refs.reach(
                sctx,
                &format!("{key}.at"),
                point,
                Attach::Body(body),
                "sensor",
            )?;
            let axis = axis(sctx, &format!("{key}.axis"), &s.axis)?;
            sensors.push(Sensor {
                name: name.clone(),
                body,
                point,
                axis,
            });
        }
    }
    Ok(sensors)
}

/// `[simulation]`: time step, solver iterations, sample rate (a whole divisor of 1/dt); each
/// value's errors name the file it came from.
fn sim_settings(raw: &RawFile, src: &Sources) -> Result<SimSettings, ModelError> {
    let sim = raw.simulation.clone().unwrap_or_default();
    let dt = sim.dt.unwrap_or(5e-4);
    if dt.is_finite() && dt > MAX_DT {
        return Err(src.dt.err("simulation.dt", &format!("{} s is too coarse for vibration up to 100 Hz: expected <= {MAX_DT} s (seconds, not milliseconds?)", num(dt))));
    }
    let dt = ranged(
        src.dt,
        "simulation.dt",
        dt,
        "time step [s]",
        MIN_DT,
        false,
        MAX_DT,
    )?;
    let substeps = sim.substeps.unwrap_or(1);
    if !(1..=MAX_SUBSTEPS).contains(&substeps) {
        return Err(src.substeps.err(
            "simulation.substeps",
            &format!("expected 1 to {MAX_SUBSTEPS} solver iterations per step, found {substeps}"),
        ));
    }
    let sample_rate = ranged(
        src.sample_rate,
        "simulation.sample_rate",
        sim.sample_rate.unwrap_or(1000.0),
        "sample rate [Hz]",
        MIN_SAMPLE_RATE,
        false,
        f64::INFINITY,
    )?;
    let ratio = 1.0 / (dt * sample_rate);
    if ratio < 1.0 - 1e-9 || (ratio - ratio.round()).abs() > 1e-6 {
        let from = if std::ptr::eq(src.dt, src.sample_rate) {
            String::new()
        } else {
            format!(
                " (`simulation.dt` = {} s from {})",
                num(dt),
                src.dt.file.display()
            )
        };
        return Err(src.sample_rate.err(
            "simulation.sample_rate",
            &format!(
                "{} Hz must be 1/dt = {} Hz divided by a whole number{from}",
                num(sample_rate),
                num(1.0 / dt)
            ),
        ));
    }
    Ok(SimSettings {
        dt,
        substeps,
        sample_rate,
    })
}

/// `gravity`: finite, plausible, and pressing the tyres (if any) on the road.
fn gravity(raw: &RawFile, ctx: &Ctx, has_tyres: bool) -> Result<Vector3<f64>, ModelError> {
    let gravity = raw
        .gravity
        .map(vec3)
        .unwrap_or(Vector3::new(0.0, 0.0, -9.81));
    for k in 0..3 {
        if !gravity[k].is_finite() {
            return Err(ctx.err(
                &format!("gravity[{k}]"),
                &format!(
                    "expected a finite acceleration [m/s^2], found {}",
                    gravity[k]
                ),
            ));
        }
    }
    let g = gravity.amax() * (gravity / gravity.amax().max(1e-300)).norm();
    if g > MAX_GRAVITY {
        return Err(ctx.err(
            "gravity",
            &format!(
                "|gravity| = {} m/s^2 is not plausible: the limit is {MAX_GRAVITY} m/s^2",
                num(g)
            ),
        ));
    }
    if has_tyres && !(gravity.z < -1e-3 * g.max(1.0)) {
        return Err(ctx.err(
            "gravity",
            &format!("the tyres need gravity pressing them on the road: expected a downward (negative z) component, found [{}, {}, {}] m/s^2", num(gravity.x), num(gravity.y), num(gravity.z)),
        ));
    }
    Ok(gravity)
}

fn build_scenario(
    raw: &RawFile,
    model: Model,
    ctx: &Ctx,
    dt_ctx: &Ctx,
) -> Result<Scenario, ModelError> {
    let nyquist = model.simulation.sample_rate / 2.0;
    let (settle_s, duration_s) = scenario_times(raw, ctx)?;
    let rig = read_rig(
        raw.shaker.as_ref(),
        raw.hydropuls.as_ref(),
        raw.four_post.as_ref(),
        raw.drive.as_ref(),
        &model,
        ctx,
        duration_s,
    )?;
    let analysis = analysis(raw.analysis.as_ref(), ctx, &rig, nyquist)?;
    check_run_length(
        ctx,
        dt_ctx,
        &rig,
        model.simulation.dt,
        settle_s,
        duration_s,
        &analysis,
    )?;
    let sc = raw.scenario.as_ref();
    Ok(Scenario {
        name: sc
            .and_then(|s| s.name.clone())
            .unwrap_or_else(|| model.name.clone()),
        seed: sc.and_then(|s| s.seed).unwrap_or(1),
        settle_s,
        duration_s,
        magnification: ranged(
            ctx,
            "scenario.magnification",
            sc.and_then(|s| s.magnification).unwrap_or(2000.0),
            "magnification",
            MIN_MAGNIFICATION,
            false,
            MAX_MAGNIFICATION,
        )?,
        model,
        rig,
        analysis,
    })
}

/// `scenario.settle` and `scenario.duration` (longer than the settling, where given).
fn scenario_times(raw: &RawFile, ctx: &Ctx) -> Result<(f64, Option<f64>), ModelError> {
    let settle_s = ranged(
        ctx,
        "scenario.settle",
        raw.scenario.as_ref().and_then(|s| s.settle).unwrap_or(2.0),
        "settling time [s]",
        0.0,
        false,
        MAX_DURATION_S,
    )?;
    let duration_s = match raw.scenario.as_ref().and_then(|s| s.duration) {
        Some(d) => {
            let d = ranged(
                ctx,
                "scenario.duration",
                d,
                "duration [s]",
                0.0,
                true,
                MAX_DURATION_S,
            )?;
            if d <= settle_s {
                return Err(ctx.err(
                    "scenario.duration",
                    &format!(
                        "{} s: expected more than the {} s settling time (`scenario.settle`)",
                        num(d),
                        num(settle_s)
                    ),
                ));
            }
            Some(d)
        }
        None => None,
    };
    Ok((settle_s, duration_s))
}

/// `[analysis]`: window, estimator, friction, Welch averages and overlap, band and
/// resolution, checked against the rig and the sample rate.
fn analysis(
    a: Option<&RawAnalysis>,
    ctx: &Ctx,
    rig: &Rig,
    nyquist: f64,
) -> Result<Analysis, ModelError> {
    let (band_default, friction_default) = (rig.default_band(nyquist), rig.default_friction());
    let window = match a.and_then(|a| a.window.as_deref()) {
        None | Some("hann") => Window::Hann,
        Some("hamming") => Window::Hamming,
        Some("rectangular") => Window::Rectangular,
        Some(w) => {
            return Err(ctx.err(
                "analysis.window",
                &format!("expected \"hann\", \"hamming\" or \"rectangular\", found \"{w}\""),
            ))
        }
    };
    let estimator = match a.and_then(|a| a.estimator.as_deref()) {
        None | Some("H1") => Estimator::H1,
        Some("H2") => Estimator::H2,
        Some("Hv") => Estimator::Hv,
        Some(e) => {
            return Err(ctx.err(
                "analysis.estimator",
                &format!("expected \"H1\", \"H2\" or \"Hv\", found \"{e}\""),
            ))
        }
    };
    let friction = match a.and_then(|a| a.friction.as_deref()) {
        None => friction_default,
        Some(f) => f
            .parse()
            .map_err(|e: String| ctx.err("analysis.friction", &e))?,
    };
    let averages = a.and_then(|a| a.averages).unwrap_or(8);
    if !(1..=MAX_AVERAGES).contains(&averages) {
        return Err(ctx.err(
            "analysis.averages",
            &format!("expected 1 to {MAX_AVERAGES} Welch averages, found {averages}"),
        ));
    }
    let overlap = a.and_then(|a| a.overlap).unwrap_or(0.5);
    if !(0.0..0.95).contains(&overlap) {
        return Err(ctx.err(
            "analysis.overlap",
            &format!(
                "expected a fraction 0 <= overlap < 0.95, found {}",
                num(overlap)
            ),
        ));
    }
    let band = a.and_then(|a| a.band).unwrap_or(band_default);
    let [lo, hi] = band;
    if !(lo.is_finite() && hi.is_finite() && lo >= 0.0 && hi > lo) {
        return Err(ctx.err(
            "analysis.band",
            &format!(
                "expected [low, high] with 0 <= low < high [Hz], found [{}, {}]",
                num(lo),
                num(hi)
            ),
        ));
    }
    if hi > nyquist {
        return Err(ctx.err(
            "analysis.band",
            &format!(
                "upper edge {} Hz is above the Nyquist frequency {} Hz (half of `simulation.sample_rate`)",
                num(hi),
                num(nyquist)
            ),
        ));
    }
    let resolution_hz = ranged(
        ctx,
        "analysis.resolution",
        a.and_then(|a| a.resolution).unwrap_or(0.05),
        "resolution [Hz]",
        0.0,
        true,
        f64::INFINITY,
    )?;
    check_resolution(ctx, rig, resolution_hz, band)?;
    Ok(Analysis {
        resolution_hz,
        averages,
        overlap,
        window,
        estimator,
        band,
        friction,
    })
}

/// `analysis.resolution` gives FRF lines in the band, not too many, segments within a run's
/// limit, and is finer than a shaker's excitation band.
fn check_resolution(
    ctx: &Ctx,
    rig: &Rig,
    resolution_hz: f64,
    [lo, hi]: [f64; 2],
) -> Result<(), ModelError> {
    if resolution_hz > hi - lo {
        return Err(ctx.err(
            "analysis.resolution",
            &format!(
                "{} Hz is coarser than the analysis band {}..{} Hz (`analysis.band`): no FRF lines",
                num(resolution_hz),
                num(lo),
                num(hi)
            ),
        ));
    }
    let lines = (hi - lo) / resolution_hz;
    if !(lines <= MAX_LINES) {
        return Err(ctx.err(
            "analysis.resolution",
            &format!(
                "{} Hz over the band {}..{} Hz (`analysis.band`) gives {} FRF lines, more than the limit of {}",
                num(resolution_hz),
                num(lo),
                num(hi),
                num(lines.ceil()),
                num(MAX_LINES)
            ),
        ));
    }
    if 1.0 / resolution_hz > MAX_DURATION_S {
        return Err(ctx.err(
            "analysis.resolution",
            &format!(
                "{} Hz needs segments of {} s, longer than the limit of {MAX_DURATION_S} s per run",
                num(resolution_hz),
                num(1.0 / resolution_hz)
            ),
        ));
    }
    if let Rig::Shaker(s) = rig {
        if s.band[1] - s.band[0] < resolution_hz {
            return Err(ctx.err(
                "shaker.band",
                &format!(
                    "the excitation band {}..{} Hz is narrower than the analysis resolution {} Hz (`analysis.resolution`)",
                    num(s.band[0]),
                    num(s.band[1]),
                    num(resolution_hz)
                ),
            ));
        }
    }
    Ok(())
}

/// The run's length per rig kind, bounded before anything is allocated for it (steps,
/// record length), and room for one Welch segment after the settling in a broadband run.
fn check_run_length(
    ctx: &Ctx,
    dt_ctx: &Ctx,
    rig: &Rig,
    dt: f64,
    settle_s: f64,
    duration_s: Option<f64>,
    analysis: &Analysis,
) -> Result<(), ModelError> {
    let Analysis {
        resolution_hz,
        averages,
        overlap,
        ..
    } = *analysis;
    // The length of the run, bounded before anything is allocated for it.
    let run_s = rig.run_length_s(duration_s, settle_s, &analysis);
    if let Some(run_s) = run_s {
        if matches!(rig, Rig::Shaker(_)) && !(run_s <= MAX_DURATION_S) {
            return Err(ctx.err(
                "analysis.resolution",
                &format!(
                    "the analysis needs {} s of simulation (`scenario.settle` {} s, then `analysis.averages` = {averages} segments of 1/`analysis.resolution` = {} s at `analysis.overlap` {}), longer than the limit of {MAX_DURATION_S} s per run",
                    num(run_s.round()),
                    num(settle_s),
                    num(1.0 / resolution_hz),
                    num(overlap)
                ),
            ));
        }
        let steps = run_s / dt;
        if !(steps <= MAX_STEPS) {
            return Err(dt_ctx.err(
                "simulation.dt",
                &format!(
                    "{} s steps over the run's {} s are {} steps, more than the limit of {} per run (a larger dt or a shorter run)",
                    num(dt),
                    num(run_s),
                    num(steps.ceil()),
                    num(MAX_STEPS)
                ),
            ));
        }
    }
    // Broadband runs of a given length: one Welch segment must fit after the settling.
    let given = rig.given_length_s(duration_s);
    if let Some(d) = given {
        let seg = 1.0 / resolution_hz;
        if seg > d - settle_s && !matches!(rig, Rig::Shaker(_)) {
            return Err(ctx.err(
                "analysis.resolution",
                &format!(
                    "{} Hz needs segments of {} s, longer than the {} s recorded after the settling (`scenario.duration` − `scenario.settle`)",
                    num(resolution_hz),
                    num(seg),
                    num(d - settle_s)
                ),
            ));
        }
    }
    Ok(())
}
