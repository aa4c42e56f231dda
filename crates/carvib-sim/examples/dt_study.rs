//! Frequency error of the vehicle's lightly damped modes against dt (is it the integrator?).
//!
//!     cargo run -p carvib-sim --release --example dt_study [-- biw.toml]
use carvib_mech::linear::FrictionMode;
use carvib_mech::Mechanism;
use carvib_sim::verify::check_modes;
use carvib_sim::SimOptions;
use std::sync::Arc;

fn main() {
    let scene = std::env::args()
        .nth(1)
        .unwrap_or_else(|| "vehicle.toml".into());
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../scenes")
        .join(scene);
    let model = carvib_model::load_model(&path).unwrap();
    let mech = Arc::new(Mechanism::new(&model).unwrap());
    for dt in [1.0e-3, 5.0e-4, 2.5e-4, 1.25e-4] {
        let opts = SimOptions {
            dt: Some(dt),
            substeps: Some(1),
            spring_damping_compensation: true,
            ..Default::default()
        };
        for c in check_modes(&mech, FrictionMode::Stuck, opts, 10.0, 1.5) {
            if c.zeta_modal < 0.1 {
                println!(
                    "dt {:.3} ms  {:<20} {:8.3} Hz  df {:+.3} %  dzeta {:+.2} %",
                    dt * 1e3,
                    c.label,
                    c.f_modal,
                    c.df_percent(),
                    c.dzeta_percent()
                );
            }
        }
    }
}
