//! `carvib frf`: FRFs of a recording (from its `carvib.analysis` metadata), or with
//! `--linear` the FRFs of the linearised model of a scenario; `--compare` overlays a
//! time-domain `frf.json` on the linear FRF.
use anyhow::{anyhow, bail, Context, Result};
use carvib_mech::frf::{frequency_grid, linear_frf, modal_contributions};
use carvib_mech::linear::FrictionMode;
use carvib_mech::Mechanism;
use carvib_rig::{Method, Overrides, RigOptions};
use carvib_signal::{PeakKind, ResonanceTable};
use clap::Args;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

#[derive(Args)]
pub struct FrfArgs {
    /// Recording (.mcap), or with --linear a scenario (.toml).
    pub input: PathBuf,
    /// Linear FRF of the scenario's linearised model instead of a recording's FRF.
    #[arg(long)]
    pub linear: bool,
    /// Output directory (default: `<stem>_frf/` next to the recording; with --linear
    /// `recordings/<scenario stem>_linear/`).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Frequency resolution [Hz] (overrides the recording's / scenario's).
    #[arg(long)]
    pub resolution: Option<f64>,
    /// hann | hamming | rectangular (overrides the recording's).
    #[arg(long, value_parser = parse_window)]
    pub window: Option<carvib_model::Window>,
    /// H1 | H2 | Hv (overrides the recording's).
    #[arg(long, value_parser = parse_estimator)]
    pub estimator: Option<carvib_model::Estimator>,
    /// Linear: friction DOFs sliding (free).
    #[arg(long, conflicts_with = "stuck")]
    pub sliding: bool,
    /// Linear: friction DOFs stuck (locked).
    #[arg(long)]
    pub stuck: bool,
    /// Linear: sensor whose modal contributions are written (default: largest peak).
    #[arg(long)]
    pub output: Option<String>,
    /// A time-domain frf.json to compare with the linear FRF (overlay plots + difference table).
    #[arg(long)]
    pub compare: Option<PathBuf>,
    /// Replace existing output files.
    #[arg(long)]
    pub overwrite: bool,
}

fn parse_window(s: &str) -> Result<carvib_model::Window, String> {
    serde_json::from_value(serde_json::Value::String(s.into()))
        .map_err(|_| format!("expected hann, hamming or rectangular, found `{s}`"))
}

fn parse_estimator(s: &str) -> Result<carvib_model::Estimator, String> {
    serde_json::from_value(serde_json::Value::String(s.into()))
        .map_err(|_| format!("expected H1, H2 or Hv, found `{s}`"))
}

/// Upper bound on the lines of a linear FRF (a finer grid is a typing mistake).
const MAX_LINES: usize = 1_000_000;

fn stem(p: &Path) -> String {
    p.file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "out".into())
}

pub fn run(a: FrfArgs) -> Result<()> {
    if a.linear {
        return run_linear(&a);
    }
    if a.compare.is_some() {
        bail!("--compare needs --linear (it compares a time-domain frf.json with the linear FRF)");
    }
    let rec = carvib_record::read_recording(&a.input, None)
        .with_context(|| format!("reading {}", a.input.display()))?;
    let out = a
        .out
        .clone()
        .unwrap_or_else(|| a.input.with_file_name(format!("{}_frf", stem(&a.input))));
    if let Some(r) = a.resolution {
        if !(r.is_finite() && r > 0.0) {
            bail!("--resolution: expected a resolution > 0 Hz, found {r}");
        }
    }
    let ov = Overrides {
        resolution_hz: a.resolution,
        window: a.window,
        estimator: a.estimator,
    };
    let t = std::time::Instant::now();
    let r = carvib_rig::analyse_recording(&rec, &out, a.overwrite, &ov)?;
    for w in &r.warnings {
        eprintln!("warning: {w}");
    }
    println!(
        "{}: {} channels, {} lines ({}), {:.2} s",
        a.input.display(),
        r.frf.channels.len(),
        r.frf
            .channels
            .first()
            .map(|c| c.frequency_hz.len())
            .unwrap_or(0),
        r.frf.estimator,
        t.elapsed().as_secs_f64()
    );
    print!("{}", summary(&r.resonances));
    println!("wrote {} files to {}", r.files.len(), out.display());
    Ok(())
}

fn run_linear(a: &FrfArgs) -> Result<()> {
    let sc = carvib_model::load_scenario(&a.input)?;
    let mech = Mechanism::new(&sc.model)
        .with_context(|| format!("{}: cannot assemble the model", a.input.display()))?;
    let friction = if a.sliding {
        FrictionMode::Sliding
    } else if a.stuck {
        FrictionMode::Stuck
    } else {
        sc.analysis.friction
    };
    let rig = carvib_rig::build_rig(
        &sc,
        &RigOptions {
            threads: 1,
            ..Default::default()
        },
    )?;
    let input = rig.linear_input()?;
    let grid = match rig.method(&sc) {
        Method::SteppedSine { steps } => match a.resolution {
            None => steps.iter().map(|s| s.frequency_hz).collect(),
            Some(r) => lines(
                steps[0].frequency_hz,
                steps[steps.len() - 1].frequency_hz,
                r,
            )?,
        },
        Method::Broadband { resolution_hz, .. } => lines(
            sc.analysis.band[0],
            sc.analysis.band[1],
            a.resolution.unwrap_or(resolution_hz),
        )?,
    };
    let out = a
        .out
        .clone()
        .unwrap_or_else(|| PathBuf::from("recordings").join(format!("{}_linear", stem(&a.input))));
    let extra = [
        "modal_contributions.md",
        "modal_contributions.svg",
        "modal_contributions.png",
    ]
    .map(|n| out.join(n));
    carvib_rig::check_writable(&extra, a.overwrite)?;
    let t = std::time::Instant::now();
    let lin = mech.linearize(friction);
    let set = linear_frf(&mech, &lin, &input, &grid);
    let t_frf = t.elapsed().as_secs_f64();
    let fname = match friction {
        FrictionMode::Stuck => "stuck",
        FrictionMode::Sliding => "sliding",
    };
    let title = format!("{} — linear FRF ({fname} friction)", sc.name);
    let files = carvib_rig::write_frf_outputs(&set, &out, &title, a.overwrite)?;
    let table = carvib_rig::resonance_table(&set);
    println!(
        "{}: linear FRF, {} DOF ({fname}), {} channels × {} lines in {:.1} ms",
        a.input.display(),
        lin.kept.len(),
        set.channels.len(),
        grid.len(),
        1e3 * t_frf
    );
    print!("{}", summary(&table));
    // Modal contributions at one output.
    let rows = mech.sensor_rows(&lin);
    let oi = match &a.output {
        Some(n) => rows
            .iter()
            .position(|r| &r.name == n)
            .ok_or_else(|| anyhow!("--output: no sensor `{n}`"))?,
        None => (0..set.channels.len())
            .max_by(|&x, &y| {
                let m = |i: usize| set.channels[i].magnitude().into_iter().fold(0.0, f64::max);
                m(x).partial_cmp(&m(y)).unwrap()
            })
            .unwrap_or(0),
    };
    let mc = modal_contributions(&mech, &lin, &input, &rows[oi], &grid);
    let (lo, hi) = (
        grid.first().copied().unwrap_or(0.0),
        grid.last().copied().unwrap_or(0.0),
    );
    let total = set.channels[oi].values();
    let mut md = format!("# Modal contributions at `{}` ({fname} friction)\n\nPer mode: its term of the modal superposition (state-space residue), peak over {lo}–{hi} Hz, and its share of |H| at the mode's undamped natural frequency (nearest line).\n\n| mode | label | f [Hz] | zeta [%] | max abs contribution | abs(H) at f | share at f [%] |\n|---|---|---|---|---|---|---|\n", rows[oi].name);
    let mut series = vec![carvib_plot::Series::new(
        &format!("total {}", rows[oi].name),
        grid.clone(),
        total.clone(),
    )];
    for (i, c) in mc.iter().enumerate() {
        let peak = c.magnitude().into_iter().fold(0.0, f64::max);
        let k = grid
            .iter()
            .enumerate()
            .min_by(|x, y| {
                (x.1 - c.frequency_hz)
                    .abs()
                    .partial_cmp(&(y.1 - c.frequency_hz).abs())
                    .unwrap()
            })
            .map(|x| x.0)
            .unwrap_or(0);
        let in_band = c.frequency_hz >= lo && c.frequency_hz <= hi;
        let share = if in_band && total[k].norm() > 0.0 {
            format!("{:.0}", 100.0 * c.values[k].norm() / total[k].norm())
        } else {
            "–".into()
        };
        writeln!(
            md,
            "| {} | {} | {:.3} | {:.2} | {:.4e} | {} | {} |",
            i + 1,
            c.label,
            c.frequency_hz,
            100.0 * c.damping_ratio,
            peak,
            if in_band {
                format!("{:.4e}", total[k].norm())
            } else {
                "–".into()
            },
            share
        )
        .unwrap();
        if in_band && peak > 1e-3 * total.iter().map(|v| v.norm()).fold(0.0, f64::max) {
            series.push(carvib_plot::Series::new(
                &format!("{} {:.1} Hz", c.label, c.frequency_hz),
                grid.clone(),
                c.values.clone(),
            ));
        }
    }
    std::fs::write(&extra[0], md)?;
    let po = carvib_plot::PlotOptions {
        title: format!("modal contributions at {}", rows[oi].name),
        unit: set.channels[oi].unit.clone(),
        ..Default::default()
    };
    for p in &extra[1..] {
        carvib_plot::plot_magnitude(p, &series, &po)
            .map_err(|e| anyhow!("plot {}: {e}", p.display()))?;
    }
    let mut n_files = files.len() + extra.len();
    if let Some(c) = &a.compare {
        let time =
            carvib_signal::read_frf_json(c).with_context(|| format!("reading {}", c.display()))?;
        let (paths, rows) = carvib_rig::compare_with_linear(&time, &set, &out, a.overwrite)?;
        n_files += paths.len();
        println!("compared with {}: {} peaks", c.display(), rows.len());
        for r in &rows {
            if let (Some(fl), Some(dm)) = (r.f_linear_hz, r.dmag_percent) {
                println!(
                    "  {:<24} {:>8.3} Hz (linear {:>8.3})  |H| {:+.1} %",
                    r.channel, r.f_time_hz, fl, dm
                );
            } else {
                println!(
                    "  {:<24} {:>8.3} Hz (no linear peak nearby)",
                    r.channel, r.f_time_hz
                );
            }
        }
    }
    println!("wrote {n_files} files to {}", out.display());
    Ok(())
}

/// The frequency lines lo..=hi at `resolution`, bounded.
fn lines(lo: f64, hi: f64, resolution: f64) -> Result<Vec<f64>> {
    if !(resolution.is_finite() && resolution > 0.0) {
        bail!("--resolution: expected a resolution > 0 Hz, found {resolution}");
    }
    let n = (hi - lo) / resolution;
    if !(n < MAX_LINES as f64) {
        bail!("--resolution {resolution} Hz over {lo}..{hi} Hz gives more than {MAX_LINES} lines");
    }
    Ok(frequency_grid(lo, hi, resolution))
}

/// Short resonance summary: the magnitude peaks, one line each.
pub fn summary(table: &ResonanceTable) -> String {
    let mut s = String::new();
    for r in table
        .peaks
        .iter()
        .filter(|r| r.peak.kind == PeakKind::Magnitude)
    {
        let z = r
            .peak
            .zeta_half_power
            .map(|z| format!("ζ {:.2} %", 100.0 * z))
            .unwrap_or_default();
        writeln!(
            s,
            "  {:<24} {:>8.3} Hz  |H| {:.4e}  {}",
            r.channel, r.peak.frequency_hz, r.peak.magnitude, z
        )
        .unwrap();
    }
    if !table.modes.is_empty() {
        let fs: Vec<String> = table
            .modes
            .iter()
            .map(|m| {
                format!(
                    "{:.2} Hz ({:.2} %)",
                    m.frequency_hz,
                    100.0 * m.damping_ratio
                )
            })
            .collect();
        writeln!(s, "  fitted modes: {}", fs.join(", ")).unwrap();
    }
    s
}
