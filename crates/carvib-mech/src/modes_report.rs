//! The modal analysis of `carvib modes` as a table or one JSON object: the static
//! equilibrium (residual, tyre loads) and every mode's frequency, damping, label and
//! energy shares.
use std::fmt::Write as _;
use std::path::Path;

use crate::linear::{FrictionMode, Linearization, Mode};
use crate::Mechanism;

/// A mechanism's modes about its static equilibrium, for printing.
pub struct ModesReport<'a> {
    /// The scene file, as the user named it.
    pub scene: &'a Path,
    pub mech: &'a Mechanism,
    pub friction: FrictionMode,
    pub lin: &'a Linearization,
    pub modes: &'a [Mode],
}

impl ModesReport<'_> {
    /// One JSON object: model, scene, friction, kept DOFs, statics and the modes.
    pub fn json(&self) -> serde_json::Value {
        let (mech, lin) = (self.mech, self.lin);
        // Static equilibrium as derived (the design position under gravity).
        let residual = mech.static_residual().amax();
        let tyres: Vec<serde_json::Value> = mech
            .tyres
            .iter()
            .map(|t| {
                serde_json::json!({
                    "name": t.name,
                    "fz_n": t.static_load.0,
                    "fx_n": t.static_load.1,
                    "fy_n": t.static_load.2,
                    "deflection_m": t.model.static_deflection(t.static_load.0),
                    "road_height_m": t.road_height,
                })
            })
            .collect();
        serde_json::json!({
            "model": mech.model.name,
            "scene": self.scene.display().to_string(),
            "friction": self.friction,
            "dofs": lin.kept.len(),
            "statics": { "residual_generalized_force": residual, "tyres": tyres },
            "modes": self.modes,
        })
    }

    /// The table: statics, then one line per mode (with `shapes`, the mode shape at the
    /// sensors under it).
    pub fn table(&self, shapes: bool) -> String {
        let (mech, lin, modes, friction) = (self.mech, self.lin, self.modes, self.friction);
        let model = &mech.model;
        let residual = mech.static_residual().amax();
        let mut s = String::new();
        writeln!(
            s,
            "{}: {} DOF ({} friction DOFs {})",
            model.name,
            lin.kept.len(),
            mech.dofs.iter().filter(|d| d.friction.is_some()).count(),
            match friction {
                FrictionMode::Stuck => "stuck",
                FrictionMode::Sliding => "sliding",
            }
        )
        .unwrap();
        writeln!(
            s,
            "static equilibrium at the design position: residual generalised force {residual:.2e}"
        )
        .unwrap();
        for t in &mech.tyres {
            writeln!(
                s,
                "  tyre {:<4} Fz {:8.1} N  deflection {:6.2} mm  road at z = {:+.4} m",
                t.name,
                t.static_load.0,
                1e3 * t.model.static_deflection(t.static_load.0),
                t.road_height
            )
            .unwrap();
        }
        writeln!(
            s,
            "{:>4} {:>10} {:>9}  {:<24} {:<44} strain energy",
            "mode", "f [Hz]", "zeta [%]", "label", "kinetic energy"
        )
        .unwrap();
        for (i, m) in modes.iter().enumerate() {
            let e: Vec<String> = m
                .energy
                .iter()
                .take(3)
                .filter(|e| e.share > 0.05)
                .map(|e| format!("{} {:.0}%", e.body, 100.0 * e.share))
                .collect();
            let se: Vec<String> = m
                .strain_energy
                .iter()
                .take(2)
                .filter(|e| e.share > 0.05)
                .map(|e| format!("{} {:.0}%", e.element, 100.0 * e.share))
                .collect();
            writeln!(
                s,
                "{:>4} {:>10.3} {:>9.3}  {:<24} {:<44} {}{}",
                i + 1,
                m.frequency_hz,
                100.0 * m.damping_ratio,
                m.label,
                e.join(", "),
                se.join(", "),
                if m.overdamped { " (overdamped)" } else { "" }
            )
            .unwrap();
            if shapes {
                for p in &m.sensors {
                    writeln!(s, "{:>26} {:>8.4} {:>8.4}", p.name, p.re, p.im).unwrap();
                }
            }
        }
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A mass on a spring and damper to ground: f = √(k/m)/2π, ζ = c/(2√(km)).
    #[test]
    fn the_table_shows_the_analytic_mode_of_a_mass_on_a_spring() {
        let (m, k, c): (f64, f64, f64) = (10.0, 4.0e4, 30.0);
        let dir = std::env::temp_dir().join(format!("carvib-modes-report-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("one_dof.toml");
        let text = format!(
            "name = \"one dof\"\ngravity = [0.0, 0.0, -9.81]\n[bodies.mass]\nmass = {m}\ninertia = [1.0, 1.0, 1.0]\ncog = [0.0, 0.0, 0.5]\n[joints.ground_mass]\nparent = \"ground\"\nchild = \"mass\"\nat = [0.0, 0.0, 0.5]\ndofs = [{{ trans = \"z\", stiffness = {k}, damping = {c} }}]\n"
        );
        std::fs::write(&path, text).unwrap();
        let model = carvib_model::load_model(&path).unwrap();
        std::fs::remove_dir_all(&dir).unwrap();
        let mech = Mechanism::new(&model).unwrap();
        let lin = mech.linearize(FrictionMode::Stuck);
        let modes = mech.try_modes(&lin).unwrap();
        let r = ModesReport {
            scene: &path,
            mech: &mech,
            friction: FrictionMode::Stuck,
            lin: &lin,
            modes: &modes,
        };
        let t = r.table(false);
        let f = (k / m).sqrt() / (2.0 * std::f64::consts::PI);
        let zeta = c / (2.0 * (k * m).sqrt());
        let row = format!("{:>4} {:>10.3} {:>9.3}  ", 1, f, 100.0 * zeta);
        assert!(
            t.starts_with("one dof: 1 DOF (0 friction DOFs stuck)\n"),
            "{t}"
        );
        assert!(t.lines().any(|l| l.starts_with(&row)), "{row:?} in\n{t}");
        assert_eq!(t.lines().count(), 4, "{t}");
        let j = r.json();
        assert_eq!(j["dofs"], 1);
        assert!((j["modes"][0]["frequency_hz"].as_f64().unwrap() - f).abs() < 1e-9 * f);
    }
}
