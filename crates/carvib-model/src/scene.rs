//! Scene and scenario files: TOML -> raw serde structs -> validated [`Model`].
//!
//! Syntax and type errors come from `toml` with line and column; semantic errors name
//! the dotted key (and the line of its table header when it can be found).

use crate::rig_section::{build_rig, RawFourPost, RawHydropuls, RawShaker};
use crate::*;
use indexmap::IndexMap;
use serde::Deserialize;
use std::path::{Path, PathBuf};

/// Anchors and sensor points farther than this from their body's CoG are rejected as
/// implausible (the largest body of a car is ~1.8 m across; a misplaced decimal point
/// lands metres away).
const MAX_REACH_M: f64 = 3.0;

#[derive(Deserialize, Default)]
#[serde(deny_unknown_fields)]
struct RawFile {
    /// Scenario files: path of the model file they drive (relative to this file).
    model: Option<String>,
    name: Option<String>,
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
    analysis: Option<RawAnalysis>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawBody {
    mass: Option<f64>,
    inertia: Option<[f64; 3]>,
    cog: [f64; 3],
    #[serde(default)]
    massless: bool,
    shape: Option<RawShape>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawShape {
    #[serde(rename = "box")]
    cuboid: Option<[f64; 3]>,
    plate: Option<[f64; 3]>,
    /// [diameter, width]
    cylinder: Option<[f64; 2]>,
    /// Orientation of the drawing in the body frame: a rotation vector [rad].
    rotation: Option<[f64; 3]>,
}

#[derive(Deserialize, Clone)]
#[serde(untagged)]
pub(crate) enum RawAxis {
    Name(String),
    Vector([f64; 3]),
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawJoint {
    parent: String,
    child: String,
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
        at_left: [f64; 3],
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
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawSensor {
    body: String,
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
            let mpath = resolve(path, rel);
            if !mpath.exists() {
                return Err(ctx.err(
                    "model",
                    &format!("model file `{}` does not exist", mpath.display()),
                ));
            }
            let (m, mtext) = read_raw(&mpath)?;
            if m.model.is_some() {
                return Err(ModelError {
                    file: mpath,
                    key: "model".into(),
                    line: None,
                    message: "a model file cannot itself point to another model".into(),
                });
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
    if scenario_only {
        if let Some(s) = raw.sensors.take() {
            model_raw.sensors = Some(s);
        }
        let mut sim = model_raw.simulation.clone().unwrap_or_default();
        if let Some(o) = raw.simulation.take() {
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
        raw.analysis = model_raw.analysis.take();
    }
    // Sensors may come from the scenario file: their errors must name that file.
    let model = build_model(&model_raw, &model_ctx, texts)?;
    build_scenario(&raw, model, &ctx)
}

#[derive(Clone)]
pub(crate) struct Ctx {
    pub(crate) file: PathBuf,
    text: String,
}

impl Ctx {
    pub(crate) fn err(&self, key: &str, message: &str) -> ModelError {
        ModelError {
            file: self.file.clone(),
            key: key.to_string(),
            line: self.line_of(key),
            message: message.to_string(),
        }
    }
    /// Line of the table header `[a.b]` (or `a = `) of the first two key parts.
    fn line_of(&self, key: &str) -> Option<usize> {
        let parts: Vec<&str> = key.split('.').collect();
        let head: String = parts
            .iter()
            .take(2)
            .map(|p| p.split('[').next().unwrap_or(p))
            .collect::<Vec<_>>()
            .join(".");
        let lines: Vec<&str> = self.text.lines().collect();
        for (i, l) in lines.iter().enumerate() {
            let t = l.trim();
            if t == format!("[{head}]") || t.starts_with(&format!("[{head}]")) {
                // The key's own line inside the table, when it is written there.
                if let Some(sub) = parts.get(2).map(|p| p.split('[').next().unwrap_or(p)) {
                    for (j, l2) in lines.iter().enumerate().skip(i + 1) {
                        let t2 = l2.trim_start();
                        if t2.starts_with('[') {
                            break;
                        }
                        if t2.starts_with(&format!("{sub} ")) || t2.starts_with(&format!("{sub}="))
                        {
                            return Some(j + 1);
                        }
                    }
                }
                return Some(i + 1);
            }
        }
        let first = parts.first()?.split('[').next()?;
        self.text
            .lines()
            .position(|l| {
                l.trim_start().starts_with(&format!("{first} "))
                    || l.trim_start().starts_with(&format!("{first}="))
            })
            .map(|i| i + 1)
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
    let text = std::fs::read_to_string(path).map_err(|e| ModelError {
        file: path.to_path_buf(),
        key: String::new(),
        line: None,
        message: format!("cannot read: {e}"),
    })?;
    let raw: RawFile = toml::from_str(&text).map_err(|e| ModelError {
        file: path.to_path_buf(),
        key: String::new(),
        line: None,
        message: format!("invalid scene file:\n{e}"),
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
        Err(ctx.err(key, "expected finite numbers"))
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
            _ => return Err(ctx.err(key, &format!("expected an axis \"x\", \"y\", \"z\" (optionally signed) or a vector [ax, ay, az], found \"{n}\""))),
        },
        RawAxis::Vector(v) => {
            finite(ctx, key, v)?;
            vec3(*v)
        }
    };
    let n = v.norm();
    if n < 1e-9 {
        return Err(ctx.err(key, "axis vector has zero length"));
    }
    Ok(Unit::new_normalize(v))
}

pub(crate) fn nonneg(ctx: &Ctx, key: &str, v: f64, what: &str) -> Result<f64, ModelError> {
    if v.is_finite() && v >= 0.0 {
        Ok(v)
    } else {
        Err(ctx.err(key, &format!("expected a {what} >= 0, found {v}")))
    }
}

pub(crate) fn positive(ctx: &Ctx, key: &str, v: f64, what: &str) -> Result<f64, ModelError> {
    if v.is_finite() && v > 0.0 {
        Ok(v)
    } else {
        Err(ctx.err(key, &format!("expected a {what} > 0, found {v}")))
    }
}

fn build_model(
    raw: &RawFile,
    ctx: &Ctx,
    source_texts: Vec<(PathBuf, String)>,
) -> Result<Model, ModelError> {
    if raw.bodies.is_empty() {
        return Err(ctx.err(
            "bodies",
            "the model has no bodies (expected [bodies.<name>] tables)",
        ));
    }
    let mut bodies = Vec::new();
    for (name, b) in &raw.bodies {
        let key = format!("bodies.{name}");
        if name == "ground" {
            return Err(ctx.err(&key, "`ground` is reserved for the fixed world"));
        }
        finite(ctx, &format!("{key}.cog"), &b.cog)?;
        if b.cog.iter().any(|c| c.abs() > 20.0) {
            return Err(ctx.err(
                &format!("{key}.cog"),
                "CoG more than 20 m from the origin: expected metres",
            ));
        }
        let (mass, inertia) = if b.massless {
            if b.mass.unwrap_or(0.0) != 0.0
                || b.inertia.is_some_and(|i| i.iter().any(|&x| x != 0.0))
            {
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
            let m = positive(ctx, &format!("{key}.mass"), m, "mass [kg]")?;
            let i = b.inertia.ok_or_else(|| {
                ctx.err(
                    &format!("{key}.inertia"),
                    "missing: expected [Ixx, Iyy, Izz] about the CoG [kg m^2]",
                )
            })?;
            for (k, v) in i.iter().enumerate() {
                positive(
                    ctx,
                    &format!("{key}.inertia[{k}]"),
                    *v,
                    "principal moment of inertia [kg m^2]",
                )?;
            }
            // Principal moments of any real body satisfy the triangle inequality.
            let (a, bb, c) = (i[0], i[1], i[2]);
            let tol = 1e-9 * (a + bb + c);
            if a + bb < c - tol || bb + c < a - tol || a + c < bb - tol {
                return Err(ctx.err(&format!("{key}.inertia"), &format!("[{a}, {bb}, {c}] violates the triangle inequality (Ixx+Iyy >= Izz, ...): no rigid body has these moments")));
            }
            (m, vec3(i))
        };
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
                finite(ctx, &format!("{key}.shape.rotation"), &r)?;
                vec3(r)
            }
            None => Vector3::zeros(),
        };
        bodies.push(Body {
            name: name.clone(),
            mass,
            inertia,
            cog: vec3(b.cog),
            massless: b.massless,
            shape,
            shape_rotation,
        });
    }
    let body_idx = |key: &str, name: &str, allow_ground: bool| -> Result<Attach, ModelError> {
        if name == "ground" {
            return if allow_ground {
                Ok(Attach::Ground)
            } else {
                Err(ctx.err(key, "expected a body, found `ground`"))
            };
        }
        bodies
            .iter()
            .position(|b| b.name == name)
            .map(Attach::Body)
            .ok_or_else(|| {
                let names: Vec<&str> = bodies.iter().map(|b| b.name.as_str()).collect();
                ctx.err(
                    key,
                    &format!(
                        "unknown body `{name}`; the bodies are: {}",
                        names.join(", ")
                    ),
                )
            })
    };
    let reach = |key: &str, p: Vector3<f64>, a: Attach, what: &str| -> Result<(), ModelError> {
        if let Attach::Body(i) = a {
            let d = (p - bodies[i].cog).norm();
            if d > MAX_REACH_M {
                return Err(ctx.err(key, &format!("{what} at {:?} is {d:.2} m from the CoG of `{}`: not plausible (limit {MAX_REACH_M} m); check the coordinates", [p.x, p.y, p.z], bodies[i].name)));
            }
        }
        Ok(())
    };

    let mut joints = Vec::new();
    for (name, j) in &raw.joints {
        let key = format!("joints.{name}");
        let parent = body_idx(&format!("{key}.parent"), &j.parent, true)?;
        let child = match body_idx(&format!("{key}.child"), &j.child, false)? {
            Attach::Body(c) => c,
            Attach::Ground => unreachable!(),
        };
        if parent == Attach::Body(child) {
            return Err(ctx.err(&key, "parent and child are the same body"));
        }
        finite(ctx, &format!("{key}.at"), &j.at)?;
        let anchor = vec3(j.at);
        reach(&format!("{key}.at"), anchor, parent, "joint location")?;
        reach(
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
        let mut dofs = Vec::new();
        for (k, d) in j.dofs.iter().enumerate() {
            let dk = format!("{key}.dofs[{k}]");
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
            let stiffness = nonneg(
                ctx,
                &format!("{dk}.stiffness"),
                d.stiffness,
                "stiffness [N/m or Nm/rad]",
            )?;
            let damping = nonneg(
                ctx,
                &format!("{dk}.damping"),
                d.damping,
                "damping [Ns/m or Nms/rad]",
            )?;
            let friction = match &d.friction {
                None => None,
                Some(f) => {
                    let fk = format!("{dk}.friction");
                    let s = nonneg(
                        ctx,
                        &format!("{fk}.static"),
                        f.static_level,
                        "breakaway force",
                    )?;
                    let kn = nonneg(ctx, &format!("{fk}.kinetic"), f.kinetic, "sliding force")?;
                    if kn > s {
                        return Err(ctx.err(
                            &fk,
                            &format!("kinetic level {kn} exceeds the static (breakaway) level {s}"),
                        ));
                    }
                    let v = positive(
                        ctx,
                        &format!("{fk}.stick_velocity"),
                        f.stick_velocity.unwrap_or(1e-4),
                        "stick velocity",
                    )?;
                    Some(DryFriction {
                        static_level: s,
                        kinetic_level: kn,
                        stick_velocity: v,
                    })
                }
            };
            dofs.push(JointDof {
                kind,
                axis,
                stiffness,
                damping,
                friction,
            });
        }
        // Two DOFs of the same kind about parallel axes at one point are degenerate.
        for a in 0..dofs.len() {
            for b in a + 1..dofs.len() {
                if dofs[a].kind == dofs[b].kind
                    && dofs[a].axis.dot(&dofs[b].axis).abs() > 1.0 - 1e-6
                {
                    return Err(ctx.err(
                        &format!("{key}.dofs"),
                        &format!("DOFs {a} and {b} have the same kind and parallel axes"),
                    ));
                }
            }
        }
        joints.push(Joint {
            name: name.clone(),
            parent,
            child,
            anchor,
            dofs,
        });
    }
    // Tree: each body is the child of at most one joint; exactly one root; no cycles.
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

    let mut springs = Vec::new();
    for (name, s) in &raw.springs {
        let key = format!("springs.{name}");
        let t =
            |a: Attach, kind: DofKind, point: Vector3<f64>, axis: Unit<Vector3<f64>>, c: f64| {
                Term {
                    attach: a,
                    kind,
                    point,
                    axis,
                    coefficient: c,
                }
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
                let a = body_idx(&format!("{key}.body_a"), body_a, true)?;
                let b = body_idx(&format!("{key}.body_b"), body_b, true)?;
                finite(ctx, &format!("{key}.at"), at)?;
                let p = vec3(*at);
                reach(&format!("{key}.at"), p, a, "spring point")?;
                reach(&format!("{key}.at"), p, b, "spring point")?;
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
                let a = body_idx(&format!("{key}.body_a"), body_a, true)?;
                let b = body_idx(&format!("{key}.body_b"), body_b, true)?;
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
                let bd = body_idx(&format!("{key}.body"), body, false)?;
                let l = body_idx(&format!("{key}.left"), left, false)?;
                let r = body_idx(&format!("{key}.right"), right, false)?;
                finite(ctx, &format!("{key}.at_left"), at_left)?;
                finite(ctx, &format!("{key}.at_right"), at_right)?;
                let (pl, pr) = (vec3(*at_left), vec3(*at_right));
                reach(&format!("{key}.at_left"), pl, l, "bar end")?;
                reach(&format!("{key}.at_right"), pr, r, "bar end")?;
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
        let stiffness = nonneg(ctx, &format!("{key}.stiffness"), k, "stiffness")?;
        let damping = nonneg(ctx, &format!("{key}.damping"), c, "damping")?;
        springs.push(Spring {
            name: name.clone(),
            stiffness,
            damping,
            terms,
        });
    }

    let mut tyres = Vec::new();
    for (name, t) in &raw.tyres {
        let key = format!("tyres.{name}");
        let wheel = match body_idx(&format!("{key}.wheel"), &t.wheel, false)? {
            Attach::Body(w) => w,
            Attach::Ground => unreachable!(),
        };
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
        tyres.push(Tyre {
            name: name.clone(),
            wheel,
            property_file,
        });
    }

    let mut sensors = Vec::new();
    if let Some(ss) = &raw.sensors {
        for (name, s) in ss {
            let key = format!("sensors.{name}");
            let body = match body_idx(&format!("{key}.body"), &s.body, false)? {
                Attach::Body(b) => b,
                Attach::Ground => unreachable!(),
            };
            finite(ctx, &format!("{key}.at"), &s.at)?;
            let point = vec3(s.at);
            reach(&format!("{key}.at"), point, Attach::Body(body), "sensor")?;
            let axis = axis(ctx, &format!("{key}.axis"), &s.axis)?;
            sensors.push(Sensor {
                name: name.clone(),
                body,
                point,
                axis,
            });
        }
    }

    let sim = raw.simulation.clone().unwrap_or_default();
    let dt = positive(
        ctx,
        "simulation.dt",
        sim.dt.unwrap_or(5e-4),
        "time step [s]",
    )?;
    if dt > 0.01 {
        return Err(ctx.err("simulation.dt", &format!("{dt} s is too coarse for vibration up to 100 Hz: expected <= 0.01 s (seconds, not milliseconds?)")));
    }
    let substeps = sim.substeps.unwrap_or(1);
    if substeps == 0 {
        return Err(ctx.err("simulation.substeps", "expected >= 1"));
    }
    let sample_rate = positive(
        ctx,
        "simulation.sample_rate",
        sim.sample_rate.unwrap_or(1000.0),
        "sample rate [Hz]",
    )?;
    let ratio = 1.0 / (dt * sample_rate);
    if ratio < 1.0 - 1e-9 || (ratio - ratio.round()).abs() > 1e-6 {
        return Err(ctx.err(
            "simulation.sample_rate",
            &format!(
                "{sample_rate} Hz must be 1/dt = {} Hz divided by a whole number",
                1.0 / dt
            ),
        ));
    }
    let gravity = raw
        .gravity
        .map(vec3)
        .unwrap_or(Vector3::new(0.0, 0.0, -9.81));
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
        simulation: SimSettings {
            dt,
            substeps,
            sample_rate,
        },
    })
}

fn build_scenario(raw: &RawFile, model: Model, ctx: &Ctx) -> Result<Scenario, ModelError> {
    let nyquist = model.simulation.sample_rate / 2.0;
    let settle_s = nonneg(
        ctx,
        "scenario.settle",
        raw.scenario.as_ref().and_then(|s| s.settle).unwrap_or(2.0),
        "settling time [s]",
    )?;
    let duration_s = match raw.scenario.as_ref().and_then(|s| s.duration) {
        Some(d) => Some(positive(ctx, "scenario.duration", d, "duration [s]")?),
        None => None,
    };
    let rig = build_rig(
        raw.shaker.as_ref(),
        raw.hydropuls.as_ref(),
        raw.four_post.as_ref(),
        &model,
        ctx,
        duration_s,
    )?;
    let a = raw.analysis.as_ref();
    let band_default = match &rig {
        Rig::Shaker(s) => s.band,
        Rig::FourPost(FourPost {
            drive: PostDrive::SteppedSine { schedule, .. },
        }) => [schedule.start_hz, schedule.stop_hz.min(nyquist)],
        _ => [0.5, nyquist.min(100.0)],
    };
    // Posts moving millimetres break the strut friction loose; a shaker does not.
    let friction_default = match &rig {
        Rig::FourPost(_) => FrictionMode::Sliding,
        _ => FrictionMode::Stuck,
    };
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
    if averages == 0 {
        return Err(ctx.err("analysis.averages", "expected at least 1 average"));
    }
    let analysis = Analysis {
        resolution_hz: positive(
            ctx,
            "analysis.resolution",
            a.and_then(|a| a.resolution).unwrap_or(0.05),
            "resolution [Hz]",
        )?,
        averages,
        overlap: a.and_then(|a| a.overlap).unwrap_or(0.5),
        window,
        estimator,
        band: a.and_then(|a| a.band).unwrap_or(band_default),
        friction,
    };
    if !(0.0..0.95).contains(&analysis.overlap) {
        return Err(ctx.err(
            "analysis.overlap",
            "expected a fraction 0 <= overlap < 0.95",
        ));
    }
    let [lo, hi] = analysis.band;
    if !(lo.is_finite() && hi.is_finite() && lo >= 0.0 && hi > lo) {
        return Err(ctx.err(
            "analysis.band",
            &format!("expected [low, high] with 0 <= low < high [Hz], found [{lo}, {hi}]"),
        ));
    }
    if analysis.band[1] > nyquist {
        return Err(ctx.err(
            "analysis.band",
            &format!(
                "upper edge {} Hz is above the Nyquist frequency {} Hz",
                analysis.band[1], nyquist
            ),
        ));
    }
    let sc = raw.scenario.as_ref();
    Ok(Scenario {
        name: sc
            .and_then(|s| s.name.clone())
            .unwrap_or_else(|| model.name.clone()),
        seed: sc.and_then(|s| s.seed).unwrap_or(1),
        settle_s,
        duration_s,
        magnification: positive(
            ctx,
            "scenario.magnification",
            sc.and_then(|s| s.magnification).unwrap_or(2000.0),
            "magnification",
        )?,
        model,
        rig,
        analysis,
    })
}
