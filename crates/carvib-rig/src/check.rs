//! The summary of `carvib check`: a scene or scenario validated, assembled and built,
//! then the model, solver, statics, rig, run length, analysis and the first modes on one
//! screen.
use std::fmt::Write as _;

use carvib_mech::linear::{Linearization, Mode};
use carvib_mech::Mechanism;
use carvib_model::Scenario;

/// What `carvib check` derived from a scene, for its summary.
pub struct CheckSummary<'a> {
    /// The file checked, as the user named it.
    pub file: &'a str,
    pub scenario: &'a Scenario,
    pub mech: &'a Mechanism,
    /// The built rig (none for a model file).
    pub rig: Option<&'a dyn crate::Rig>,
    pub lin: &'a Linearization,
    pub modes: &'a [Mode],
    /// [`crate::check_road_geometry`]'s warnings.
    pub road_warnings: &'a [String],
}

/// Milliseconds or seconds, whichever reads better.
fn time(s: f64) -> String {
    if s < 0.1 {
        format!("{} ms", (s * 1e3 * 1e6).round() / 1e6)
    } else {
        format!("{} s", (s * 1e3).round() / 1e3)
    }
}

impl CheckSummary<'_> {
    /// The one-screen summary: the model, solver, statics and rig, then the modes.
    pub fn text(&self) -> String {
        let mut s = self.model_text();
        s += &self.modes_text();
        s
    }

    /// The summary's first part: the model, the solver, the statics and the rig.
    fn model_text(&self) -> String {
        let (file, sc, mech, rig) = (self.file, self.scenario, self.mech, self.rig);
        let mut s = String::new();
        let model = &sc.model;
        let sim = &model.simulation;
        let weight = model.total_mass() * model.gravity.norm();
        let residual = mech.static_residual().amax();
        let friction_dofs = mech.dofs.iter().filter(|d| d.friction.is_some()).count();
        let friction = friction_name(sc.analysis.friction);
        writeln!(s, "{file}: ok — {}", sc.name).unwrap();
        writeln!(
        s,
        "  model       {} ({}): {} bodies ({} massless), {:.1} kg; {} joints, {} DOF ({} with friction); {} springs; {} tyres; {} sensors",
        model.name,
        model.source.display(),
        model.bodies.len(),
        model.bodies.iter().filter(|b| b.massless).count(),
        model.total_mass(),
        model.joints.len(),
        mech.ndofs(),
        friction_dofs,
        model.springs.len(),
        model.tyres.len(),
        model.sensors.len()
    )
    .unwrap();
        let g = model.gravity;
        writeln!(
        s,
        "  solver      dt {}, {} substep{}, sensors at {} Hz (Nyquist {} Hz); gravity [{}, {}, {}] m/s²",
        time(sim.dt),
        sim.substeps,
        if sim.substeps == 1 { "" } else { "s" },
        sim.sample_rate,
        sim.sample_rate / 2.0,
        g.x,
        g.y,
        g.z
    )
    .unwrap();
        let tyres: Vec<String> = mech
            .tyres
            .iter()
            .map(|t| {
                format!(
                    "{} {:.0} N / {:.1} mm",
                    t.name,
                    t.static_load.0,
                    1e3 * t.model.static_deflection(t.static_load.0)
                )
            })
            .collect();
        writeln!(
            s,
            "  statics     residual {residual:.2e} ({:.1e} of the weight {weight:.0} N){}{}",
            residual / weight.max(1e-300),
            if tyres.is_empty() { "" } else { "; tyres " },
            tyres.join(", ")
        )
        .unwrap();
        match rig {
            None => writeln!(
                s,
                "  rig         none (a model file; a scenario adds the rig and the analysis)"
            )
            .unwrap(),
            Some(r) => {
                let steps: usize = r.blocks().iter().map(|b| b.end - b.warm_start).sum();
                let d = r.declaration(sc);
                writeln!(s, "  rig         {}", d.description).unwrap();
                writeln!(
                s,
                "  run         {:.1} s simulated in {} block{}: {} steps, {} samples per channel",
                d.duration_s,
                r.blocks().len(),
                if r.blocks().len() == 1 { "" } else { "s" },
                steps,
                (d.duration_s * sim.sample_rate).round()
            )
                .unwrap();
                let an = &sc.analysis;
                writeln!(
                s,
                "  analysis    {} Hz resolution, {} averages at {} % overlap, {:?} window, {:?}, band {}–{} Hz, friction {friction}",
                an.resolution_hz,
                an.averages,
                100.0 * an.overlap,
                an.window,
                an.estimator,
                an.band[0],
                an.band[1]
            )
            .unwrap();
            }
        }
        s
    }
}

fn friction_name(f: carvib_model::FrictionMode) -> &'static str {
    match f {
        carvib_model::FrictionMode::Stuck => "stuck",
        carvib_model::FrictionMode::Sliding => "sliding",
    }
}

impl CheckSummary<'_> {
    /// The summary's second part: the modes (the first elastic ones), instabilities, road
    /// warnings and the Nyquist note.
    fn modes_text(&self) -> String {
        let (sc, lin, modes) = (self.scenario, self.lin, self.modes);
        let mut s = String::new();
        let sim = &sc.model.simulation;
        let friction = friction_name(sc.analysis.friction);
        let scale = modes
            .iter()
            .map(|m| m.eigenvalue.norm())
            .fold(0.0, f64::max)
            .max(1.0);
        let top = modes.last().map(|m| m.frequency_hz).unwrap_or(0.0);
        let band = sc.analysis.band;
        let in_band = modes
            .iter()
            .filter(|m| m.frequency_hz >= band[0] && m.frequency_hz <= band[1])
            .count();
        writeln!(
        s,
        "  modes       {} DOF (friction {friction}): {} modes, {in_band} in {}–{} Hz, highest {top:.1} Hz (ω·dt = {:.2})",
        lin.kept.len(),
        modes.len(),
        band[0],
        band[1],
        2.0 * std::f64::consts::PI * top * sim.dt
    )
    .unwrap();
        let elastic: Vec<&carvib_mech::linear::Mode> = modes
            .iter()
            .filter(|m| m.frequency_hz >= band[0].max(0.1) && !m.overdamped)
            .collect();
        for m in elastic.iter().take(8) {
            writeln!(
                s,
                "    {:8.3} Hz  {:6.2} %  {}",
                m.frequency_hz,
                100.0 * m.damping_ratio,
                m.label
            )
            .unwrap();
        }
        if elastic.len() > 8 {
            writeln!(
                s,
                "    … and {} more up to {:.1} Hz (`carvib modes` lists them)",
                elastic.len() - 8,
                elastic.last().unwrap().frequency_hz
            )
            .unwrap();
        }
        let unstable: Vec<String> = modes
            .iter()
            .filter(|m| m.eigenvalue.re > 1e-6 * scale)
            .map(|m| {
                format!(
                    "{:.3} Hz {} (Re λ = {:.3e} 1/s)",
                    m.frequency_hz, m.label, m.eigenvalue.re
                )
            })
            .collect();
        if !unstable.is_empty() {
            writeln!(
                s,
                "  warning: the equilibrium is unstable along {} mode{}: {}",
                unstable.len(),
                if unstable.len() == 1 { "" } else { "s" },
                unstable.join("; ")
            )
            .unwrap();
        }
        for w in self.road_warnings {
            writeln!(s, "  warning: {w}").unwrap();
        }
        if top > sim.sample_rate / 2.0 {
            writeln!(
            s,
            "  note: modes above the Nyquist frequency {} Hz are simulated but not resolved in the recording",
            sim.sample_rate / 2.0
        )
        .unwrap();
        }
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A model file (no rig) of a mass on a spring and damper: the summary names no rig
    /// and lists the analytic mode, f = √(k/m)/2π, ζ = c/(2√(km)).
    #[test]
    fn a_model_file_is_summarised_with_its_analytic_mode() {
        let (m, k, c): (f64, f64, f64) = (10.0, 4.0e4, 30.0);
        let dir = std::env::temp_dir().join(format!("carvib-check-summary-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("one_dof.toml");
        let text = format!(
            "name = \"one dof\"\ngravity = [0.0, 0.0, -9.81]\n[bodies.mass]\nmass = {m}\ninertia = [1.0, 1.0, 1.0]\ncog = [0.0, 0.0, 0.5]\n[joints.ground_mass]\nparent = \"ground\"\nchild = \"mass\"\nat = [0.0, 0.0, 0.5]\ndofs = [{{ trans = \"z\", stiffness = {k}, damping = {c} }}]\n"
        );
        std::fs::write(&path, text).unwrap();
        let sc = carvib_model::load_scenario(&path).unwrap();
        std::fs::remove_dir_all(&dir).unwrap();
        let mech = Mechanism::new(&sc.model).unwrap();
        let lin = mech.linearize(sc.analysis.friction);
        let modes = mech.try_modes(&lin).unwrap();
        let t = CheckSummary {
            file: "one_dof.toml",
            scenario: &sc,
            mech: &mech,
            rig: None,
            lin: &lin,
            modes: &modes,
            road_warnings: &["a road note".to_string()],
        }
        .text();
        let f = (k / m).sqrt() / (2.0 * std::f64::consts::PI);
        let zeta = c / (2.0 * (k * m).sqrt());
        let row = format!("    {:8.3} Hz  {:6.2} %  ", f, 100.0 * zeta);
        assert!(t.starts_with("one_dof.toml: ok — "), "{t}");
        assert!(
            t.contains("1 bodies (0 massless), 10.0 kg; 1 joints, 1 DOF"),
            "{t}"
        );
        assert!(t.contains("\n  rig         none (a model file;"), "{t}");
        assert!(t.lines().any(|l| l.starts_with(&row)), "{row:?} in\n{t}");
        assert!(t.ends_with("  warning: a road note\n"), "{t}");
    }
}
