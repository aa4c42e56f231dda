//! A study prepared for evaluation: the scene's parameters selected, the nominal
//! reference (modes to track, FRF lines, result columns), and the evaluation of a sample.

use crate::design::Design;
use crate::spec::{AnalysisKind, Fail, ModeRef, ModeSelect, Study, StudyError};
use carvib_mech::frf::{linear_frf_values, FrfInput};
use carvib_mech::linear::{FrictionMode, Mode};
use carvib_mech::tracking::track_modes;
use carvib_mech::Mechanism;
use carvib_model::{Param, SceneParams};
use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;
use std::sync::Arc;

/// The nominal reference of the analysis.
pub enum Reference {
    Modes {
        friction: FrictionMode,
        /// Every nominal mode (tracked one-to-one), and the kept ones: (index, column stem).
        modes: Vec<Mode>,
        keep: Vec<(usize, String)>,
    },
    Frf {
        friction: FrictionMode,
        input: FrfInput,
        grid: Vec<f64>,
        /// Kept sensor channels (model sensor names).
        channels: Vec<String>,
        /// Index into `channels` of the envelope plot's channel.
        envelope: usize,
        /// Nominal |H| of every kept channel.
        nominal: Vec<Vec<f64>>,
    },
    Run {
        sensors: Vec<String>,
        friction_joints: Vec<String>,
        comfort: bool,
    },
}

/// One evaluated sample.
#[derive(Debug, Clone, PartialEq)]
pub struct SampleResult {
    pub index: usize,
    /// Parameter values (absolute, as set in the scene).
    pub params: Vec<f64>,
    /// The result columns (NaN where a value is undefined: an untracked mode).
    pub results: Vec<f64>,
    /// "ok", or what failed (the results are then NaN).
    pub status: String,
    /// |H| of the envelope channel on the grid (FRF studies).
    pub envelope: Option<Vec<f64>>,
}

/// A study ready to evaluate samples.
pub struct Prepared {
    pub study: Study,
    pub scene: SceneParams,
    /// Per study parameter: the scene parameters it sets (one per selector).
    pub selected: Vec<Vec<Param>>,
    pub nominal: Vec<f64>,
    pub design: Design,
    pub reference: Reference,
    pub param_columns: Vec<String>,
    pub result_columns: Vec<String>,
    /// FNV-1a 64 of what defines the samples: the study file's defining part, empirical
    /// distributions' values and every file of the scene (hex).
    pub hash: String,
    /// Set to stop time-domain samples early.
    pub cancel: Option<Arc<AtomicBool>>,
    /// The scenario file's text with `[scenario] duration` set (`analysis.duration`).
    scenario_text: Option<(PathBuf, String)>,
}

fn fnv1a(h: &mut u64, bytes: &[u8]) {
    for b in bytes {
        *h ^= *b as u64;
        *h = h.wrapping_mul(0x0000_0100_0000_01B3);
    }
}

/// Column-safe text: letters, digits, `_`, `-`, `.`; everything else `_`.
pub fn column_stem(s: &str) -> String {
    s.chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '-' || c == '.' {
                c
            } else {
                '_'
            }
        })
        .collect()
}

impl Prepared {
    /// Opens the scene, selects the parameters and computes the nominal reference.
    pub fn new(study: Study) -> Result<Prepared, StudyError> {
        let fail = |line: Option<usize>, key: &str, message: String| {
            StudyError::rule(crate::spec::at(&study.file, line, key), message)
        };
        let scene = SceneParams::open(&study.scene).map_err(|model| StudyError::Scene {
            at: crate::spec::at(&study.file, None, "study.scene"),
            model,
        })?;
        let (selected, nominal) = select_params(&study, &scene, &fail)?;
        let scenario_text = scenario_text(&study, &scene, &fail)?;
        let sc = scenario(&scene, scenario_text.as_ref(), &[])
            .map_err(|e| fail(None, "study.scene", e.to_string()))?;
        let mech = Mechanism::new(&sc.model).map_err(|e| {
            fail(
                None,
                "study.scene",
                format!("the nominal model cannot be assembled: {e}"),
            )
        })?;
        let friction = study.friction.unwrap_or(sc.analysis.friction);
        let reference = match study.analysis {
            AnalysisKind::Modes => modes_reference(&study, &mech, friction, &fail)?,
            AnalysisKind::Frf => frf_reference(&study, &sc, &mech, friction, &fail)?,
            AnalysisKind::Run => run_reference(&study, &sc, &mech, &fail)?,
        };
        let result_columns = result_columns(&reference);
        let param_columns: Vec<String> = study.params.iter().map(|p| p.name.clone()).collect();
        check_columns(&study, &result_columns, &param_columns, &fail)?;
        let hash = study_hash(&study, &sc);
        let dists: Vec<_> = study.params.iter().map(|p| p.dist.clone()).collect();
        let mut design = Design::new(study.design, study.seed, study.total_samples(), &dists)
            .with_morris_levels(study.morris_levels);
        if let Some(m) = &study.copula {
            // Checked positive definite when the study was read.
            design = design
                .with_copula(m)
                .map_err(|_| fail(None, "correlation", "not positive definite".into()))?;
        }
        Ok(Prepared {
            study,
            scene,
            selected,
            nominal,
            design,
            reference,
            param_columns,
            result_columns,
            hash,
            cancel: None,
            scenario_text,
        })
    }

    /// The parameter values of sample `i`.
    pub fn values(&self, i: usize) -> Vec<f64> {
        let u = self.design.point(i);
        self.study
            .params
            .iter()
            .zip(&u)
            .zip(&self.nominal)
            .map(|((p, &u), &nom)| {
                let x = p.dist.quantile(u);
                if p.absolute {
                    x
                } else {
                    nom * x
                }
            })
            .collect()
    }

    /// Evaluates sample `i` (`run_dir`: where a time-domain sample runs).
    pub fn evaluate(&self, i: usize, run_dir: &Path) -> SampleResult {
        let values = self.values(i);
        let seed = self
            .study
            .vary_seed
            .then(|| crate::design::sample_seed(self.study.seed, i as u64));
        match self.evaluate_seeded(&values, run_dir, seed) {
            Ok((results, envelope)) => SampleResult {
                index: i,
                params: values,
                results,
                status: "ok".into(),
                envelope,
            },
            Err(e) => SampleResult {
                index: i,
                params: values,
                results: vec![f64::NAN; self.result_columns.len()],
                status: format!("error: {e}"),
                envelope: None,
            },
        }
    }

    /// The results for parameter values (absolute), and the envelope channel's |H|.
    pub fn evaluate_values(
        &self,
        values: &[f64],
        run_dir: &Path,
    ) -> Result<(Vec<f64>, Option<Vec<f64>>), String> {
        self.evaluate_seeded(values, run_dir, None)
    }

    /// [`Self::evaluate_values`] with the scenario's seed replaced (time-domain runs with
    /// `analysis.vary_seed`: the sample's derived seed).
    pub fn evaluate_seeded(
        &self,
        values: &[f64],
        run_dir: &Path,
        seed: Option<u64>,
    ) -> Result<(Vec<f64>, Option<Vec<f64>>), String> {
        let set: Vec<(&Param, f64)> = self
            .selected
            .iter()
            .zip(values)
            .flat_map(|(ps, &v)| ps.iter().map(move |p| (p, v)))
            .collect();
        let mut sc =
            scenario(&self.scene, self.scenario_text.as_ref(), &set).map_err(|e| e.to_string())?;
        if let Some(s) = seed {
            sc.seed = s;
        }
        match &self.reference {
            Reference::Modes {
                friction,
                modes,
                keep,
            } => {
                let mech = Mechanism::new(&sc.model).map_err(|e| e.to_string())?;
                let lin = mech.linearize(*friction);
                let cur = mech.try_modes(&lin).map_err(|e| e.to_string())?;
                let t = track_modes(modes, &cur, self.study.min_mac);
                let mut out = Vec::with_capacity(keep.len() * 3);
                for (i, _) in keep {
                    match t[*i] {
                        Some(tr) => {
                            let m = &cur[tr.index];
                            out.extend([m.frequency_hz, m.damping_ratio, tr.mac]);
                        }
                        None => out.extend([f64::NAN; 3]),
                    }
                }
                Ok((out, None))
            }
            Reference::Frf {
                friction,
                input,
                grid,
                channels,
                envelope,
                ..
            } => {
                let mech = Mechanism::new(&sc.model).map_err(|e| e.to_string())?;
                let lin = mech.linearize(*friction);
                let rows: Vec<_> = mech
                    .sensor_rows(&lin)
                    .into_iter()
                    .filter(|r| channels.contains(&r.name))
                    .collect();
                let vals = linear_frf_values(&mech, &lin, input, &rows, grid);
                let mut out = Vec::new();
                let mut env = None;
                for (k, v) in vals.iter().enumerate() {
                    let mag: Vec<f64> = v.iter().map(|c| c.norm()).collect();
                    let (f, p) = peak(grid, &mag);
                    out.extend([p, f]);
                    if k == *envelope {
                        env = Some(mag);
                    }
                }
                Ok((out, env))
            }
            Reference::Run {
                sensors,
                friction_joints,
                comfort,
            } => {
                let opts = carvib_rig::RunOptions {
                    rig: carvib_rig::RigOptions {
                        threads: self.study.threads_per_sample,
                        duration_s: None, // in the scenario text (every rig)
                        level: 1.0,
                    },
                    overwrite: true,
                    cancel: self.cancel.clone(),
                    start_time_ns: Some(0),
                    magnification: Some(1.0),
                };
                let res = carvib_rig::run_scenario(&sc, run_dir, &opts, &|_| {});
                let o = match res {
                    Ok(o) => o,
                    Err(e) => {
                        if !self.study.keep_runs {
                            let _ = std::fs::remove_dir_all(run_dir);
                        }
                        return Err(e.to_string());
                    }
                };
                let strip = |n: &str| n.trim_start_matches("/accel/").to_string();
                let mut out = Vec::new();
                for s in sensors {
                    match o
                        .analysis
                        .frf
                        .channels
                        .iter()
                        .find(|c| &strip(&c.name) == s)
                    {
                        Some(c) => {
                            let (f, p) = peak(&c.frequency_hz, &c.magnitude());
                            out.extend([p, f]);
                        }
                        None => out.extend([f64::NAN; 2]),
                    }
                }
                for j in friction_joints {
                    out.push(
                        o.stats
                            .stuck_fraction
                            .iter()
                            .find(|(n, _)| n == j)
                            .map_or(f64::NAN, |x| x.1),
                    );
                }
                if *comfort {
                    for s in sensors {
                        out.push(
                            o.analysis
                                .comfort
                                .iter()
                                .find(|c| &strip(&c.channel) == s)
                                .map_or(f64::NAN, |c| c.rms),
                        );
                    }
                }
                if !self.study.keep_runs {
                    let _ = std::fs::remove_dir_all(run_dir);
                    // `runs/` itself, once empty.
                    if let Some(parent) = run_dir.parent() {
                        let _ = std::fs::remove_dir(parent);
                    }
                }
                Ok((out, None))
            }
        }
    }

    /// The nominal results (every parameter at its nominal value).
    pub fn nominal_results(&self, run_dir: &Path) -> Result<Vec<f64>, String> {
        let v: Vec<f64> = self.nominal.clone();
        self.evaluate_values(&v, run_dir).map(|r| r.0)
    }

    /// Per-sample run folder of a time-domain study.
    pub fn run_dir(&self, out: &Path, i: usize) -> PathBuf {
        out.join("runs").join(format!("sample-{i:06}"))
    }
}

/// The scenario with the parameters set (and the scenario text replaced, if given).
fn scenario(
    scene: &SceneParams,
    scenario_text: Option<&(PathBuf, String)>,
    set: &[(&Param, f64)],
) -> Result<carvib_model::Scenario, carvib_model::ModelError> {
    match scenario_text {
        None => scene.scenario_with(set),
        Some(st) => carvib_model::load_scenario_with(
            &scene.file,
            &[
                (scene.model_file.clone(), scene.text_with(set, false)?),
                st.clone(),
            ],
        ),
    }
}

/// Largest magnitude and its frequency (the first line on ties; NaN for no lines).
pub fn peak(f: &[f64], mag: &[f64]) -> (f64, f64) {
    let mut best = (f64::NAN, f64::NAN);
    for (x, m) in f.iter().zip(mag) {
        if best.1.is_nan() || *m > best.1 {
            best = (*x, *m);
        }
    }
    best
}

/// The scene's parameters each study parameter sets (tied keys with one nominal value,
/// no key set twice), and their nominal values.
fn select_params(
    study: &Study,
    scene: &SceneParams,
    fail: &Fail,
) -> Result<(Vec<Vec<Param>>, Vec<f64>), StudyError> {
    let mut selected = Vec::new();
    let mut nominal = Vec::new();
    for (i, p) in study.params.iter().enumerate() {
        let mut ps = Vec::new();
        for (k, sel) in p.keys.iter().enumerate() {
            let key = if p.keys.len() == 1 {
                format!("parameter[{i}].key")
            } else {
                format!("parameter[{i}].keys[{k}]")
            };
            let q = scene
                .select(sel)
                .map_err(|e| fail(Some(p.key_lines[k]), &key, e.to_string()))?;
            if let Some(first) = ps.first() {
                let first: &Param = first;
                if (q.nominal - first.nominal).abs() > 1e-12 * first.nominal.abs() {
                    return Err(fail(
                        Some(p.line),
                        &key,
                        format!(
                            "`{sel}` is {} in the scene but `{}` is {}: tied keys need one nominal value",
                            q.nominal, first.selector, first.nominal
                        ),
                    ));
                }
            }
            ps.push(q);
        }
        nominal.push(ps[0].nominal);
        selected.push(ps);
    }
    for (i, a) in selected.iter().enumerate() {
        for b in &selected[..i] {
            if let Some(k) = a
                .iter()
                .flat_map(|p| &p.keys)
                .find(|k| b.iter().flat_map(|p| &p.keys).any(|l| l == *k))
            {
                return Err(fail(
                    Some(study.params[i].line),
                    &format!("parameter[{i}]"),
                    format!("`{k}` is set by two parameters"),
                ));
            }
        }
    }
    Ok((selected, nominal))
}

/// A time-domain study with `analysis.duration`: the scenario's text with that duration.
fn scenario_text(
    study: &Study,
    scene: &SceneParams,
    fail: &Fail,
) -> Result<Option<(PathBuf, String)>, StudyError> {
    let scenario_text = match (study.analysis == AnalysisKind::Run, study.duration_s) {
        (true, Some(d)) => {
            if scene.file == scene.model_file {
                return Err(fail(
                    None,
                    "analysis.duration",
                    "a time-domain study needs a scenario (with a rig), not a model file".into(),
                ));
            }
            let t = std::fs::read_to_string(&scene.file).map_err(|e| {
                fail(
                    None,
                    "study.scene",
                    format!("{}: {e}", scene.file.display()),
                )
            })?;
            let t = carvib_model::params::scenario_with_duration(&scene.file, &t, d)
                .map_err(|e| fail(None, "analysis.duration", e.to_string()))?;
            Some((scene.file.clone(), t))
        }
        _ => None,
    };
    Ok(scenario_text)
}

/// The nominal modes and the ones kept (by band, number or label).
fn modes_reference(
    study: &Study,
    mech: &Mechanism,
    friction: FrictionMode,
    fail: &Fail,
) -> Result<Reference, StudyError> {
    let lin = mech.linearize(friction);
    let modes = mech
        .try_modes(&lin)
        .map_err(|e| fail(None, "study.scene", format!("nominal modes: {e}")))?;
    let mut keep: Vec<usize> = Vec::new();
    match &study.modes {
        ModeSelect::Band(b) => keep.extend((0..modes.len()).filter(|&i| {
            !modes[i].overdamped && modes[i].frequency_hz >= b[0] && modes[i].frequency_hz <= b[1]
        })),
        ModeSelect::List(list) => {
            for (k, r) in list.iter().enumerate() {
                let key = format!("analysis.modes[{k}]");
                match r {
                    ModeRef::Number(n) => {
                        if *n > modes.len() {
                            return Err(fail(
                                None,
                                &key,
                                format!("the nominal model has {} modes, not {n}", modes.len()),
                            ));
                        }
                        keep.push(n - 1);
                    }
                    ModeRef::Label(l) => {
                        let hits: Vec<usize> =
                            (0..modes.len()).filter(|&i| &modes[i].label == l).collect();
                        if hits.is_empty() {
                            let mut labels: Vec<&str> =
                                modes.iter().map(|m| m.label.as_str()).collect();
                            labels.dedup();
                            return Err(fail(
                                None,
                                &key,
                                format!(
                                    "no nominal mode is labelled `{l}` (labels: {})",
                                    labels.join(", ")
                                ),
                            ));
                        }
                        keep.extend(hits);
                    }
                }
            }
        }
    }
    let mut seen = Vec::new();
    keep.retain(|i| {
        let new = !seen.contains(i);
        seen.push(*i);
        new
    });
    if keep.is_empty() {
        return Err(fail(
            None,
            "analysis.band",
            "no nominal mode is kept".into(),
        ));
    }
    let keep = keep
        .into_iter()
        .map(|i| (i, format!("m{}_{}", i + 1, column_stem(&modes[i].label))))
        .collect();
    Ok(Reference::Modes {
        friction,
        modes,
        keep,
    })
}

/// The scene's rig on one thread (the nominal reference).
fn nominal_rig(
    sc: &carvib_model::Scenario,
    fail: &Fail,
) -> Result<Box<dyn carvib_rig::Rig>, StudyError> {
    carvib_rig::build_rig(
        sc,
        &carvib_rig::RigOptions {
            threads: 1,
            ..Default::default()
        },
    )
    .map_err(|e| fail(None, "study.scene", format!("the rig: {e}")))
}

/// The rig's linear input, the FRF lines and kept channels, and the nominal |H|.
fn frf_reference(
    study: &Study,
    sc: &carvib_model::Scenario,
    mech: &Mechanism,
    friction: FrictionMode,
    fail: &Fail,
) -> Result<Reference, StudyError> {
    let rig = nominal_rig(sc, fail)?;
    let input = rig
        .declaration(sc)
        .linear_input
        .map_err(|e| fail(None, "study.scene", format!("the rig's linear input: {e}")))?;
    let grid = carvib_rig::linear_lines(sc, rig.as_ref(), study.resolution_hz)
        .map_err(|e| fail(None, "analysis.resolution", e.to_string()))?;
    if grid.len() > carvib_rig::MAX_LINES {
        return Err(fail(
            None,
            "analysis.resolution",
            format!("more than {} lines", carvib_rig::MAX_LINES),
        ));
    }
    let all: Vec<String> = sc.model.sensors.iter().map(|s| s.name.clone()).collect();
    let channels = channels(study, &all, fail)?;
    let envelope = match &study.envelope_channel {
        None => 0,
        Some(c) => channels.iter().position(|x| x == c).ok_or_else(|| {
            fail(
                None,
                "results.envelope_channel",
                format!("`{c}` is not a kept channel ({})", channels.join(", ")),
            )
        })?,
    };
    let lin = mech.linearize(friction);
    let rows: Vec<_> = mech
        .sensor_rows(&lin)
        .into_iter()
        .filter(|r| channels.contains(&r.name))
        .collect();
    let vals = linear_frf_values(&mech, &lin, &input, &rows, &grid);
    Ok(Reference::Frf {
        friction,
        input,
        grid,
        channels,
        envelope,
        nominal: vals
            .iter()
            .map(|v| v.iter().map(|c| c.norm()).collect())
            .collect(),
    })
}

/// The sensors, friction joints and ride-comfort flag of a time-domain run.
fn run_reference(
    study: &Study,
    sc: &carvib_model::Scenario,
    mech: &Mechanism,
    fail: &Fail,
) -> Result<Reference, StudyError> {
    let rig = nominal_rig(sc, fail)?;
    let all: Vec<String> = sc.model.sensors.iter().map(|s| s.name.clone()).collect();
    Ok(Reference::Run {
        sensors: channels(study, &all, fail)?,
        friction_joints: mech
            .dofs
            .iter()
            .filter(|d| d.friction.is_some())
            .filter_map(|d| d.joint.map(|j| sc.model.joints[j].name.clone()))
            .collect(),
        comfort: rig.declaration(sc).ride_comfort,
    })
}

/// The result columns of the reference, in the results table's order.
fn result_columns(reference: &Reference) -> Vec<String> {
    match reference {
        Reference::Modes { keep, .. } => keep
            .iter()
            .flat_map(|(_, s)| [format!("{s}.f_hz"), format!("{s}.zeta"), format!("{s}.mac")])
            .collect(),
        Reference::Frf { channels, .. } => channels
            .iter()
            .flat_map(|c| {
                let c = column_stem(c);
                [format!("{c}.peak"), format!("{c}.peak_hz")]
            })
            .collect(),
        Reference::Run {
            sensors,
            friction_joints,
            comfort,
        } => {
            let mut v: Vec<String> = sensors
                .iter()
                .flat_map(|c| {
                    let c = column_stem(c);
                    [format!("{c}.peak"), format!("{c}.peak_hz")]
                })
                .collect();
            v.extend(
                friction_joints
                    .iter()
                    .map(|j| format!("{}.stick", column_stem(j))),
            );
            if *comfort {
                v.extend(sensors.iter().map(|c| format!("{}.aw_rms", column_stem(c))));
            }
            v
        }
    }
}

/// `results.key` names result columns, and no result column is named like a parameter.
fn check_columns(
    study: &Study,
    result_columns: &[String],
    param_columns: &[String],
    fail: &Fail,
) -> Result<(), StudyError> {
    for (k, c) in study.key_results.iter().enumerate() {
        if !result_columns.contains(c) {
            return Err(fail(
                None,
                &format!("results.key[{k}]"),
                format!(
                    "`{c}` is not a result column (columns: {})",
                    result_columns.join(", ")
                ),
            ));
        }
    }
    for c in result_columns {
        if param_columns.contains(c) {
            return Err(fail(
                None,
                "parameter",
                format!("`{c}` names a parameter and a result column"),
            ));
        }
    }
    Ok(())
}

/// What in the study file defines the samples (not comments, plots or an extensible
/// design's sample count: Study::defining_text) and every file the scene reads, hashed.
fn study_hash(study: &Study, sc: &carvib_model::Scenario) -> String {
    let mut h = 0xCBF2_9CE4_8422_2325u64;
    fnv1a(&mut h, study.defining_text().as_bytes());
    for p in &study.params {
        if let crate::design::Dist::Empirical(v) = &p.dist {
            fnv1a(&mut h, &[2]);
            for x in v {
                fnv1a(&mut h, &x.to_bits().to_le_bytes());
            }
        }
    }
    for (_, t) in &sc.model.source_texts {
        fnv1a(&mut h, &[0]);
        fnv1a(&mut h, t.as_bytes());
    }
    for t in &sc.model.tyres {
        fnv1a(&mut h, &[1]);
        fnv1a(&mut h, &std::fs::read(&t.property_file).unwrap_or_default());
    }
    format!("{h:016x}")
}

fn channels(study: &Study, all: &[String], fail: &Fail) -> Result<Vec<String>, StudyError> {
    if study.channels.is_empty() {
        return Ok(all.to_vec());
    }
    for (k, c) in study.channels.iter().enumerate() {
        if !all.contains(c) {
            return Err(fail(
                None,
                &format!("analysis.channels[{k}]"),
                format!("no sensor `{c}` in the model (sensors: {})", all.join(", ")),
            ));
        }
    }
    // In the model's order.
    Ok(all
        .iter()
        .filter(|s| study.channels.contains(s))
        .cloned()
        .collect())
}
