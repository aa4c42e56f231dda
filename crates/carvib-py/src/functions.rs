//! The functions of `carvib._carvib`: each is the library path of one `carvib` command.
use crate::errors::{invalid, py_err};
use crate::scene::scenario_arg;
use carvib_record::output::OutputSet;
use pyo3::prelude::*;
use pyo3::types::PyBytes;
use serde_json::{json, Value};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicPtr, AtomicU64, Ordering};
use std::sync::{mpsc, Arc};
use std::time::Duration;

fn to_json(v: &Value) -> PyResult<String> {
    serde_json::to_string(v).map_err(|e| invalid(e.to_string()))
}

fn ser<T: serde::Serialize>(v: &T) -> PyResult<Value> {
    serde_json::to_value(v).map_err(|e| invalid(e.to_string()))
}

fn paths(files: &[PathBuf]) -> Vec<String> {
    files.iter().map(|f| f.display().to_string()).collect()
}

fn stem(p: &Path, default: &str) -> String {
    p.file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| default.into())
}

fn friction_arg(s: Option<&str>) -> PyResult<Option<carvib_model::FrictionMode>> {
    match s {
        None => Ok(None),
        Some(s) => s
            .parse::<carvib_model::FrictionMode>()
            .map(Some)
            .map_err(|_| {
                invalid(format!(
                    "friction: expected \"stuck\" or \"sliding\", found {s:?}"
                ))
            }),
    }
}

/// A folder for outputs nobody asked for (`out=None` of the array functions): removed
/// when dropped.
struct Scratch(PathBuf);

impl Scratch {
    fn new() -> Scratch {
        static N: AtomicU64 = AtomicU64::new(0);
        let n = N.fetch_add(1, Ordering::Relaxed);
        Scratch(std::env::temp_dir().join(format!("carvib-py-{}-{n}", std::process::id())))
    }
}

impl Drop for Scratch {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

// ---------------------------------------------------------------------------------------
// Ctrl-C during a long call. While a run or a study works (on a thread of its own), SIGINT
// and SIGTERM are handled as the command line handles them: the run's cancel flag is set
// and carvib_record::output is told, so the run stops at its next check and leaves what
// `carvib run` leaves (the `.partial` recording; no outputs committed). Python's own
// handlers are put back afterwards and KeyboardInterrupt is raised.

/// The cancel flag of the call in progress (null when none).
static ACTIVE_CANCEL: AtomicPtr<AtomicBool> = AtomicPtr::new(std::ptr::null_mut());
/// The signal received during the call (0: none).
static SIGNALLED: std::sync::atomic::AtomicI32 = std::sync::atomic::AtomicI32::new(0);

extern "C" fn on_signal(sig: libc::c_int) {
    carvib_record::output::note_interrupt();
    SIGNALLED.store(sig, Ordering::SeqCst);
    let p = ACTIVE_CANCEL.load(Ordering::SeqCst);
    if !p.is_null() {
        // SAFETY: the flag outlives the handler's installation (see SignalGuard::drop).
        unsafe { (*p).store(true, Ordering::SeqCst) };
    }
}

/// Our handlers for SIGINT and SIGTERM while a call works; Python's are restored on drop.
/// Installed only on the main thread (where Python's own handlers live).
struct SignalGuard {
    old: Vec<(libc::c_int, libc::sigaction)>,
    _cancel: Arc<AtomicBool>,
}

impl SignalGuard {
    fn install(cancel: &Arc<AtomicBool>) -> SignalGuard {
        let mut old = Vec::new();
        let main = unsafe { libc::getpid() == libc::gettid() };
        if main {
            SIGNALLED.store(0, Ordering::SeqCst);
            ACTIVE_CANCEL.store(Arc::as_ptr(cancel) as *mut AtomicBool, Ordering::SeqCst);
            for sig in [libc::SIGINT, libc::SIGTERM] {
                // SAFETY: plain sigaction calls with zeroed, then filled, structs.
                unsafe {
                    let mut new: libc::sigaction = std::mem::zeroed();
                    new.sa_sigaction = on_signal as extern "C" fn(libc::c_int) as usize;
                    libc::sigemptyset(&mut new.sa_mask);
                    let mut prev: libc::sigaction = std::mem::zeroed();
                    if libc::sigaction(sig, &new, &mut prev) == 0 {
                        old.push((sig, prev));
                    }
                }
            }
        }
        SignalGuard {
            old,
            _cancel: cancel.clone(),
        }
    }

    /// The signal received while installed.
    fn signalled(&self) -> Option<i32> {
        if self.old.is_empty() {
            return None;
        }
        match SIGNALLED.load(Ordering::SeqCst) {
            0 => None,
            s => Some(s),
        }
    }
}

impl Drop for SignalGuard {
    fn drop(&mut self) {
        if self.old.is_empty() {
            return;
        }
        for (sig, prev) in &self.old {
            unsafe { libc::sigaction(*sig, prev, std::ptr::null_mut()) };
        }
        ACTIVE_CANCEL.store(std::ptr::null_mut(), Ordering::SeqCst);
        // This process goes on: its next command commits again.
        carvib_record::output::clear_interrupt();
    }
}

/// Runs `work` on a thread of its own with the GIL released, passing its progress
/// reports to `on_progress` on this (the Python) thread, latest first, and checking
/// Python's signals every 100 ms. A Ctrl-C or an exception in `on_progress` sets `cancel`
/// (the work stops at its next check) and is raised when the work has ended.
fn run_polling<T, P>(
    py: Python<'_>,
    cancel: &Arc<AtomicBool>,
    work: impl FnOnce(&(dyn Fn(P) + Sync)) -> T + Send,
    mut on_progress: impl FnMut(Python<'_>, P) -> PyResult<()>,
) -> PyResult<T>
where
    T: Send,
    P: Send,
{
    let guard = SignalGuard::install(cancel);
    let (tx, rx) = mpsc::channel::<P>();
    // A Mutex only to make the receiver shareable with `detach` (one thread uses it).
    let rx = std::sync::Mutex::new(rx);
    let mut pending: Option<PyErr> = None;
    let out = std::thread::scope(|s| {
        let h = s.spawn(move || {
            let tx = tx;
            work(&|p| {
                let _ = tx.send(p);
            })
        });
        loop {
            let got = py.detach(|| {
                let rx = rx.lock().unwrap_or_else(|e| e.into_inner());
                let mut got = rx.recv_timeout(Duration::from_millis(100));
                // Only the latest report matters.
                while let (Ok(_), Ok(q)) = (&got, rx.try_recv()) {
                    got = Ok(q);
                }
                got
            });
            match got {
                Ok(p) => {
                    if pending.is_none() {
                        if let Err(e) = on_progress(py, p) {
                            cancel.store(true, Ordering::SeqCst);
                            pending = Some(e);
                        }
                    }
                }
                Err(mpsc::RecvTimeoutError::Timeout) => {}
                Err(mpsc::RecvTimeoutError::Disconnected) => break,
            }
            if let Err(e) = py.check_signals() {
                cancel.store(true, Ordering::SeqCst);
                pending.get_or_insert(e);
            }
        }
        py.detach(|| h.join())
    });
    let signalled = guard.signalled();
    drop(guard);
    let out = match out {
        Ok(v) => v,
        Err(_) => return Err(invalid("carvib: the computation panicked")),
    };
    if let Some(e) = pending {
        return Err(e);
    }
    if let Some(sig) = signalled {
        let what = if sig == libc::SIGTERM {
            "SIGTERM"
        } else {
            "interrupted"
        };
        return Err(pyo3::exceptions::PyKeyboardInterrupt::new_err(format!(
            "carvib: {what}: stopped cleanly"
        )));
    }
    Ok(out)
}

// ---------------------------------------------------------------------------------------

/// Modes of a scene about its static equilibrium (`carvib modes --json`), as JSON.
#[pyfunction]
#[pyo3(signature = (scene, friction = None))]
pub fn modes(scene: &Bound<'_, PyAny>, friction: Option<&str>) -> PyResult<String> {
    let (sc, path) = scenario_arg(scene)?;
    let friction = friction_arg(friction)?.unwrap_or(carvib_model::FrictionMode::Stuck);
    let v = scene.py().detach(|| -> PyResult<Value> {
        let mech = carvib_mech::Mechanism::new(&sc.model).map_err(py_err)?;
        let lin = mech.linearize(friction);
        let modes = mech.try_modes(&lin).map_err(py_err)?;
        Ok(json!({
            "model": sc.model.name,
            "scene": path.display().to_string(),
            "friction": friction,
            "dofs": lin.kept.len(),
            "statics": { "residual_generalized_force": mech.static_residual().amax() },
            "modes": modes,
        }))
    })?;
    to_json(&v)
}

/// Linear FRFs of a scenario (`carvib frf --linear`), as JSON.
#[pyfunction]
#[pyo3(signature = (scenario, out = None, resolution = None, friction = None, output = None, overwrite = false))]
pub fn linear_frf(
    scenario: &Bound<'_, PyAny>,
    out: Option<PathBuf>,
    resolution: Option<f64>,
    friction: Option<&str>,
    output: Option<String>,
    overwrite: bool,
) -> PyResult<String> {
    let (sc, _) = scenario_arg(scenario)?;
    let friction = friction_arg(friction)?;
    if let Some(r) = resolution {
        if !(r.is_finite() && r > 0.0) {
            return Err(invalid(format!(
                "resolution: expected a resolution > 0 Hz, found {r}"
            )));
        }
    }
    let opts = carvib_rig::LinearOptions {
        friction,
        resolution_hz: resolution,
        output,
        overwrite: true,
    };
    let v = scenario.py().detach(|| -> PyResult<Value> {
        let (r, files) = match &out {
            Some(dir) => {
                let set = OutputSet::open(dir, overwrite).map_err(py_err)?;
                let mut names: Vec<&str> = carvib_analysis::ANALYSIS_OUTPUTS.to_vec();
                names.extend(carvib_rig::LINEAR_OUTPUTS);
                set.refuse_existing(&names).map_err(py_err)?;
                let r = carvib_rig::linear_test(&sc, set.stage(), &opts).map_err(py_err)?;
                let files = set.commit(Some(&names)).map_err(py_err)?;
                (r, files)
            }
            None => {
                let tmp = Scratch::new();
                (
                    carvib_rig::linear_test(&sc, &tmp.0, &opts).map_err(py_err)?,
                    Vec::new(),
                )
            }
        };
        Ok(json!({
            "frf": ser(&r.frf)?,
            "resonances": ser(&r.resonances)?,
            "friction": r.friction,
            "dofs": r.dofs,
            "contributions_at": r.contributions_at,
            "files": paths(&files),
            "out": out.as_ref().map(|o| o.display().to_string()),
        }))
    })?;
    to_json(&v)
}

/// The scalar channels of a recording: (metadata JSON, [(topic, unit, times, values)])
/// with times and values as little-endian f64 bytes.
#[pyfunction]
#[pyo3(signature = (path, topics = None))]
#[allow(clippy::type_complexity)]
pub fn read_recording<'py>(
    py: Python<'py>,
    path: PathBuf,
    topics: Option<Vec<String>>,
) -> PyResult<(
    String,
    Vec<(String, String, Bound<'py, PyBytes>, Bound<'py, PyBytes>)>,
)> {
    let rec = py
        .detach(|| {
            let t: Option<Vec<&str>> = topics
                .as_ref()
                .map(|v| v.iter().map(|s| s.as_str()).collect());
            carvib_record::read_recording(&path, t.as_deref())
        })
        .map_err(py_err)?;
    let bytes = |v: &[f64]| {
        let b: Vec<u8> = v.iter().flat_map(|x| x.to_le_bytes()).collect();
        PyBytes::new(py, &b)
    };
    let chans = rec
        .channels
        .iter()
        .map(|c| {
            (
                c.topic.clone(),
                c.unit.clone(),
                bytes(&c.times),
                bytes(&c.values),
            )
        })
        .collect();
    Ok((to_json(&ser(&rec.metadata)?)?, chans))
}

fn parse_window(s: &str) -> PyResult<carvib_model::Window> {
    serde_json::from_value(Value::String(s.into())).map_err(|_| {
        invalid(format!(
            "window: expected \"hann\", \"hamming\" or \"rectangular\", found {s:?}"
        ))
    })
}

fn parse_estimator(s: &str) -> PyResult<carvib_model::Estimator> {
    serde_json::from_value(Value::String(s.into())).map_err(|_| {
        invalid(format!(
            "estimator: expected \"H1\", \"H2\" or \"Hv\", found {s:?}"
        ))
    })
}

/// FRFs of a recording (`carvib frf REC.mcap`), as JSON.
#[pyfunction]
#[pyo3(signature = (recording, out = None, resolution = None, window = None, estimator = None, overwrite = false))]
pub fn frf(
    py: Python<'_>,
    recording: PathBuf,
    out: Option<PathBuf>,
    resolution: Option<f64>,
    window: Option<&str>,
    estimator: Option<&str>,
    overwrite: bool,
) -> PyResult<String> {
    if let Some(r) = resolution {
        if !(r.is_finite() && r > 0.0) {
            return Err(invalid(format!(
                "resolution: expected a resolution > 0 Hz, found {r}"
            )));
        }
    }
    let ov = carvib_analysis::Overrides {
        resolution_hz: resolution,
        window: window.map(parse_window).transpose()?,
        estimator: estimator.map(parse_estimator).transpose()?,
    };
    let v = py.detach(|| -> PyResult<Value> {
        let (r, files) = match &out {
            Some(dir) => {
                let set = OutputSet::open(dir, overwrite).map_err(py_err)?;
                set.refuse_existing(&carvib_analysis::ANALYSIS_OUTPUTS)
                    .map_err(py_err)?;
                let rec = carvib_record::read_recording(&recording, None).map_err(py_err)?;
                let r = carvib_analysis::analyse_recording(&rec, set.stage(), true, &ov)
                    .map_err(py_err)?;
                let files = set
                    .commit(Some(&carvib_analysis::ANALYSIS_OUTPUTS))
                    .map_err(py_err)?;
                (r, files)
            }
            None => {
                let tmp = Scratch::new();
                let rec = carvib_record::read_recording(&recording, None).map_err(py_err)?;
                let r =
                    carvib_analysis::analyse_recording(&rec, &tmp.0, true, &ov).map_err(py_err)?;
                (r, Vec::new())
            }
        };
        Ok(json!({
            "frf": ser(&r.frf)?,
            "resonances": ser(&r.resonances)?,
            "comfort": ser(&r.comfort)?,
            "warnings": r.warnings,
            "files": paths(&files),
            "out": out.as_ref().map(|o| o.display().to_string()),
        }))
    })?;
    to_json(&v)
}

/// A scenario end to end (`carvib run`), as JSON; `progress(steps_done, steps_total,
/// elapsed_s, duration_s)` is called on the calling thread.
#[pyfunction]
#[pyo3(signature = (scenario, out = None, progress = None, overwrite = false, duration = None, seed = None, magnification = None, start_time = None))]
#[allow(clippy::too_many_arguments)]
pub fn run(
    scenario: &Bound<'_, PyAny>,
    out: Option<PathBuf>,
    progress: Option<Bound<'_, PyAny>>,
    overwrite: bool,
    duration: Option<f64>,
    seed: Option<u64>,
    magnification: Option<f64>,
    start_time: Option<String>,
) -> PyResult<String> {
    let py = scenario.py();
    let (mut sc, path) = scenario_arg(scenario)?;
    if matches!(sc.rig, carvib_model::Rig::None) {
        return Err(invalid(format!(
            "{}: has no rig section (a model file?): `run` needs a scenario with [shaker], [four_post] or [drive]",
            path.display()
        )));
    }
    if let Some(s) = seed {
        sc.seed = s;
    }
    use carvib_model::limits::{MAX_MAGNIFICATION, MIN_MAGNIFICATION};
    use carvib_model::num;
    if let Some(m) = magnification {
        if !(MIN_MAGNIFICATION..=MAX_MAGNIFICATION).contains(&m) {
            return Err(invalid(format!(
                "magnification: expected a factor in [{}, {}] (as scenario.magnification), found {}",
                num(MIN_MAGNIFICATION),
                num(MAX_MAGNIFICATION),
                num(m)
            )));
        }
    }
    if let Some(d) = duration {
        if !(d.is_finite() && d > 0.0 && d <= carvib_model::MAX_DURATION_S) {
            return Err(invalid(format!(
                "duration: expected a duration in (0, {}] s, found {}",
                carvib_model::MAX_DURATION_S,
                num(d)
            )));
        }
        if let Some(length) = sc.rig.fixed_length() {
            return Err(invalid(format!(
                "duration applies to broadband shaker runs only: {length}"
            )));
        }
    }
    let start_time_ns = match &start_time {
        Some(t) => {
            Some(carvib_record::parse_time(t).map_err(|e| invalid(format!("start_time: {e}")))?)
        }
        None => None,
    };
    let out = out.unwrap_or_else(|| PathBuf::from("recordings").join(stem(&path, "run")));
    let cancel = Arc::new(AtomicBool::new(false));
    let opts = carvib_rig::RunOptions {
        rig: carvib_rig::RigOptions {
            duration_s: duration,
            ..Default::default()
        },
        overwrite,
        cancel: Some(cancel.clone()),
        start_time_ns,
        magnification,
    };
    let r = run_polling(
        py,
        &cancel,
        |report| carvib_rig::run_scenario(&sc, &out, &opts, report),
        |_py, p: carvib_rig::Progress| match &progress {
            Some(cb) => cb
                .call1((p.steps_done, p.steps_total, p.elapsed_s, p.duration_s))
                .map(|_| ()),
            None => Ok(()),
        },
    )?
    .map_err(py_err)?;
    let st = &r.stats;
    let v = json!({
        "name": sc.name,
        "rig": r.rig,
        "out": out.display().to_string(),
        "recording": r.recording.display().to_string(),
        "report": r.report_path.display().to_string(),
        "layout": out.join(carvib_rig::LAYOUT_FILE).display().to_string(),
        "frf": ser(&r.analysis.frf)?,
        "resonances": ser(&r.analysis.resonances)?,
        "comfort": ser(&r.analysis.comfort)?,
        "warnings": r.analysis.warnings,
        "files": paths(&r.analysis.files),
        "stats": {
            "duration_s": st.duration_s,
            "steps": st.steps,
            "blocks": st.blocks,
            "stuck_fraction": st.stuck_fraction,
            "max_rotation_deg": st.max_rotation_deg,
            "wall_s": st.wall_s,
        },
        "analysis_s": r.analysis_s,
    });
    to_json(&v)
}

fn parse_reference(s: &str) -> PyResult<(i64, String)> {
    let t = s.trim();
    let bad = || {
        invalid(format!(
            "reference: expected NODE+DIR like \"1+Z\", found {s:?}"
        ))
    };
    let k = t.find(|c: char| !c.is_ascii_digit()).ok_or_else(bad)?;
    let (n, d) = t.split_at(k);
    let d = d.trim_start_matches(':');
    let node: i64 = n.parse().map_err(|_| bad())?;
    if carvib_analysis::uff::parse_dir(d).is_none() {
        return Err(invalid(format!(
            "reference: direction `{d}` of {s:?} (expected +X, -Z, RX, 3, ...)"
        )));
    }
    Ok((node, d.to_string()))
}

/// Test–model correlation (`carvib compare`), as JSON (compare.json's content, the
/// files written and the output folder).
#[pyfunction]
#[pyo3(signature = (measured, model, map = None, out = None, band = None, min_mac = 0.5, max_df = 0.25, reference = None, linear_frequency = false, overwrite = false))]
#[allow(clippy::too_many_arguments)]
pub fn compare(
    py: Python<'_>,
    measured: PathBuf,
    model: PathBuf,
    map: Option<PathBuf>,
    out: Option<PathBuf>,
    band: Option<(f64, f64)>,
    min_mac: f64,
    max_df: f64,
    reference: Option<&str>,
    linear_frequency: bool,
    overwrite: bool,
) -> PyResult<String> {
    if !(0.0..=1.0).contains(&min_mac) {
        return Err(invalid(format!(
            "min_mac: expected a MAC in [0, 1], found {min_mac}"
        )));
    }
    if !(max_df > 0.0 && max_df <= 1.0) {
        return Err(invalid(format!(
            "max_df: expected a relative frequency difference |Δf|/f in (0, 1], found {max_df}"
        )));
    }
    if let Some((a, b)) = band {
        if !(a.is_finite() && b.is_finite() && 0.0 <= a && a < b) {
            return Err(invalid(format!(
                "band: expected (lo, hi) with 0 <= lo < hi, found ({a}, {b})"
            )));
        }
    }
    let reference = reference.map(parse_reference).transpose()?;
    let out = out.unwrap_or_else(|| {
        PathBuf::from("recordings").join(format!("compare_{}", stem(&measured, "measured")))
    });
    let v = py.detach(|| -> PyResult<Value> {
        // As `carvib compare`: one unit of outputs, refused before reading and fitting,
        // staged, renamed into place together.
        let set = OutputSet::open(&out, overwrite).map_err(py_err)?;
        let earlier = carvib_analysis::earlier_compare_outputs(&set);
        set.refuse_existing(&earlier.iter().map(String::as_str).collect::<Vec<_>>())
            .map_err(py_err)?;
        let mut map = match &map {
            Some(p) => Some(carvib_analysis::ChannelMap::load(p).map_err(py_err)?),
            None => None,
        };
        if let Some((node, dir)) = &reference {
            map.get_or_insert_with(carvib_analysis::ChannelMap::default)
                .set_reference(*node, dir);
        }
        let m = carvib_analysis::read_measured(&measured, map.as_ref()).map_err(py_err)?;
        let lines = m
            .frf
            .channels
            .first()
            .map(|c| c.frequency_hz.clone())
            .unwrap_or_default();
        let side = carvib_rig::model_side(&model, &lines).map_err(py_err)?;
        let o = carvib_analysis::CorrelationOptions {
            band_hz: band,
            min_mac,
            max_df,
            log_frequency: !linear_frequency,
        };
        let c = carvib_analysis::correlate(&m, &side, &o).map_err(py_err)?;
        let name = |p: &Path| {
            p.file_name()
                .map(|n| n.to_string_lossy().into_owned())
                .unwrap_or_else(|| p.display().to_string())
        };
        let title = format!("{} vs {}", name(&measured), name(&model));
        carvib_analysis::write_correlation(&c, set.stage(), &title, true).map_err(py_err)?;
        let stale = carvib_analysis::earlier_compare_outputs(&set);
        let files = set
            .commit(Some(&stale.iter().map(String::as_str).collect::<Vec<_>>()))
            .map_err(py_err)?;
        Ok(json!({
            "correlation": ser(&c)?,
            "model": side.what,
            "files": paths(&files),
            "out": out.display().to_string(),
        }))
    })?;
    to_json(&v)
}

/// The linear input of the update's scenario rig (`carvib update`'s `rig_input`), for FRF
/// and amplitude targets.
fn rig_linear_input(
    spec: &carvib_update::UpdateSpec,
    what: &str,
) -> PyResult<carvib_mech::frf::FrfInput> {
    let sc = carvib_model::load_scenario(&spec.scene).map_err(py_err)?;
    carvib_rig::linear_input(&sc).map_err(|e| match e {
        carvib_rig::Error::NoLinearInput(e) => invalid(format!(
            "{}: {what} need a scenario whose rig has a linear input (a shaker or a sine four-post): {e}",
            spec.scene.display()
        )),
        e => py_err(e),
    })
}

/// The `[[frf]]` targets of an update file, read as `carvib update` reads them
/// (crates/carvib-cli/src/cmd_update.rs `read_frf_targets`; the CLI's copy stays until
/// issue 25 gives the function a library home that sees both carvib-rig and carvib-update).
fn frf_targets(spec: &carvib_update::UpdateSpec) -> PyResult<Vec<carvib_update::FrfTarget>> {
    if spec.frfs.is_empty() {
        return Ok(Vec::new());
    }
    let input = rig_linear_input(spec, "FRF targets")?;
    carvib_update::read_frf_targets(spec, &input).map_err(py_err)
}

/// Model updating (`carvib update`), as JSON (update.json's content, files, folder);
/// `progress(iteration, cost, evaluations)` is called on the calling thread.
#[pyfunction]
#[pyo3(signature = (spec, out = None, progress = None, overwrite = false))]
pub fn update(
    py: Python<'_>,
    spec: PathBuf,
    out: Option<PathBuf>,
    progress: Option<Bound<'_, PyAny>>,
    overwrite: bool,
) -> PyResult<String> {
    let out = out.unwrap_or_else(|| {
        PathBuf::from("recordings").join(format!("update_{}", stem(&spec, "update")))
    });
    let mut s = py
        .detach(|| carvib_update::UpdateSpec::load(&spec))
        .map_err(py_err)?;
    // As `carvib update`: the folder is one unit (carvib_record::output), refused before
    // the fit if it holds anything, staged and renamed at the end.
    let set = OutputSet::open(&out, overwrite).map_err(py_err)?;
    let earlier = set.existing_entries();
    set.refuse_existing(&earlier.iter().map(String::as_str).collect::<Vec<_>>())
        .map_err(py_err)?;
    if s.modes.iter().any(|t| !t.amplitude.is_empty()) {
        s.amplitude_input = Some(py.detach(|| rig_linear_input(&s, "amplitude targets"))?);
    }
    let frfs = py.detach(|| frf_targets(&s))?;
    // The update has no cancel flag: a Ctrl-C is raised when it has finished.
    let cancel = Arc::new(AtomicBool::new(false));
    let r = run_polling(
        py,
        &cancel,
        |report| {
            carvib_update::update_with_progress(&s, frfs, &|p| {
                report((p.iteration, p.cost, p.evaluations))
            })
        },
        |_py, p: (usize, f64, usize)| match &progress {
            Some(cb) => cb.call1(p).map(|_| ()),
            None => Ok(()),
        },
    )?
    .map_err(py_err)?;
    py.detach(|| r.write(set.stage(), &s.scene))
        .map_err(py_err)?;
    let files = set.commit(None).map_err(py_err)?;
    let v = json!({
        "result": ser(&r)?,
        "files": paths(&files),
        "out": out.display().to_string(),
    });
    to_json(&v)
}

/// A parameter study (`carvib study`, all shards here), as JSON: columns, rows,
/// statistics, indices, files; `progress(done, total, failed, elapsed_s)` is called on
/// the calling thread; Ctrl-C stops it resumably (as the command line).
#[pyfunction]
#[pyo3(signature = (spec, out = None, jobs = None, progress = None))]
pub fn study(
    py: Python<'_>,
    spec: PathBuf,
    out: Option<PathBuf>,
    jobs: Option<usize>,
    progress: Option<Bound<'_, PyAny>>,
) -> PyResult<String> {
    let study = py
        .detach(|| carvib_study::Study::open(&spec))
        .map_err(py_err)?;
    let out =
        out.unwrap_or_else(|| PathBuf::from("studies").join(spec.file_stem().unwrap_or_default()));
    let cancel = Arc::new(AtomicBool::new(false));
    let mut p = carvib_study::Prepared::new(study).map_err(py_err)?;
    p.cancel = Some(cancel.clone());
    let jobs = match jobs {
        Some(0) => return Err(invalid("jobs=0: expected at least 1")),
        Some(j) => j,
        None => std::thread::available_parallelism()
            .map(|n| n.get())
            .unwrap_or(1)
            .div_ceil(p.study.threads_per_sample)
            .max(1),
    };
    let o = carvib_study::ShardOptions {
        out: out.clone(),
        jobs,
        shard: 0,
        shards: 1,
        cancel: Some(cancel.clone()),
    };
    let p = &p;
    run_polling(
        py,
        &cancel,
        |report| {
            carvib_study::run_shard(p, &o, &|s: &carvib_study::StudyProgress| {
                report((s.done, s.total, s.failed, s.elapsed_s))
            })
        },
        |_py, q: (usize, usize, usize, f64)| match &progress {
            Some(cb) => cb.call1(q).map(|_| ()),
            None => Ok(()),
        },
    )?
    .map_err(py_err)?;
    let c = py
        .detach(|| carvib_study::collect(p, &out))
        .map_err(py_err)?;
    let rows: Vec<Value> = c
        .rows
        .iter()
        .map(|r| json!({"index": r.index, "status": r.status, "values": r.values}))
        .collect();
    let v = json!({
        "parameters": p.param_columns,
        "results": p.result_columns,
        "rows": rows,
        "stats": ser(&c.stats)?,
        "rank_correlation": c.rank_correlation,
        "sobol": ser(&c.sobol)?,
        "morris": ser(&c.morris)?,
        "nominal": c.nominal,
        "failed": c.failed,
        "summary_md": c.summary_md,
        "files": paths(&c.files),
        "out": out.display().to_string(),
    });
    to_json(&v)
}
