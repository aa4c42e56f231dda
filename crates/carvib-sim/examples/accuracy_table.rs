//! The tables of docs/accuracy.md: simulated frequency and damping of the BiW elastic modes
//! against `carvib modes` for dt = 1, 0.5, 0.25 ms, 1 and 2 substeps, with and without the
//! c − k·h compensation of Rapier's implicit-spring damping; then the vehicle (suspension
//! friction stuck) at its default settings.
//!
//!     cargo run -p carvib-sim --release --example accuracy_table

use carvib_mech::linear::FrictionMode;
use carvib_mech::Mechanism;
use carvib_sim::verify::check_modes;
use carvib_sim::SimOptions;
use std::path::Path;
use std::sync::Arc;

fn mech(name: &str) -> Arc<Mechanism> {
    let p = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../scenes")
        .join(name);
    Arc::new(Mechanism::new(&carvib_model::load_model(&p).unwrap()).unwrap())
}

fn main() {
    let biw = mech("biw.toml");
    println!("BiW elastic modes: simulated zeta (error vs modal) and frequency error");
    println!("| dt [ms] | substeps | compensation | mode | f modal [Hz] | df [%] | zeta modal | zeta sim | dzeta [%] |");
    println!("|---|---|---|---|---|---|---|---|---|");
    for &dt in &[1.0e-3, 0.5e-3, 0.25e-3] {
        for &sub in &[1usize, 2] {
            for &comp in &[true, false] {
                let opts = SimOptions {
                    dt: Some(dt),
                    substeps: Some(sub),
                    spring_damping_compensation: comp,
                    ..Default::default()
                };
                for c in check_modes(&biw, FrictionMode::Stuck, opts, 10.0, 1.5) {
                    println!(
                        "| {} | {} | {} | {} | {:.3} | {:+.3} | {:.5} | {:.5} | {:+.1} |",
                        dt * 1e3,
                        sub,
                        if comp { "on" } else { "off" },
                        c.label,
                        c.f_modal,
                        c.df_percent(),
                        c.zeta_modal,
                        c.zeta_sim,
                        c.dzeta_percent()
                    );
                }
            }
        }
    }
    let veh = mech("vehicle.toml");
    for sub in [1usize, 2] {
        println!(
            "\nVehicle, suspension friction stuck, dt = {} ms, {} substep(s)",
            veh.model.simulation.dt * 1e3,
            sub
        );
        println!("| mode | f modal [Hz] | f sim [Hz] | df [%] | zeta modal | zeta sim | dzeta [%] | max |v| friction DOFs |");
        println!("|---|---|---|---|---|---|---|---|");
        let opts = SimOptions {
            substeps: Some(sub),
            ..Default::default()
        };
        for c in check_modes(&veh, FrictionMode::Stuck, opts, 0.5, 3.0) {
            println!(
                "| {} | {:.3} | {:.3} | {:+.3} | {:.4} | {:.4} | {:+.1} | {:.1e} |",
                c.label,
                c.f_modal,
                c.f_sim,
                c.df_percent(),
                c.zeta_modal,
                c.zeta_sim,
                c.dzeta_percent(),
                c.locked_velocity
            );
        }
    }
}
