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
