//! Speed of the linear FRF: complete vehicle, shaker at the front-right body corner,
//! all sensors, 0–100 Hz at 0.01 Hz (10 001 lines), stuck and sliding friction.
//!
//! `cargo run --release -p carvib-mech --example bench_linear_frf [scene.toml]`
use carvib_mech::frf::{frequency_grid, linear_frf, modal_contributions, FrfInput};
use carvib_mech::linear::FrictionMode;
use carvib_mech::Mechanism;
use carvib_model::Vector3;
use std::time::Instant;

fn main() {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let scene = std::env::args()
        .nth(1)
        .map(std::path::PathBuf::from)
        .unwrap_or_else(|| root.join("scenes/vehicle.toml"));
    let model = carvib_model::load_model(&scene).expect("scene");
    let mech = Mechanism::new(&model).expect("mechanism");
    let body = model
        .body_index("front_body")
        .or_else(|| model.body_index("front"))
        .expect("front body");
    let input = FrfInput::Force {
        body,
        point: Vector3::new(-0.823, 0.8905, 0.52),
        axis: Vector3::z(),
    };
    let f = frequency_grid(0.0, 100.0, 0.01);
    for fm in [FrictionMode::Stuck, FrictionMode::Sliding] {
        let lin = mech.linearize(fm);
        let mut best = f64::INFINITY;
        let mut set = None;
        for _ in 0..5 {
            let t = Instant::now();
            set = Some(linear_frf(&mech, &lin, &input, &f));
            best = best.min(t.elapsed().as_secs_f64());
        }
        let set = set.unwrap();
        let t = Instant::now();
        let rows = mech.sensor_rows(&lin);
        let mc = modal_contributions(&mech, &lin, &input, &rows[0], &f);
        let tm = t.elapsed().as_secs_f64();
        println!(
            "{:?}: {} DOF, {} sensors, {} lines: linear FRF {:.1} ms (best of 5); modal contributions of {} modes at one sensor {:.1} ms",
            fm,
            lin.kept.len(),
            set.channels.len(),
            f.len(),
            best * 1e3,
            mc.len(),
            tm * 1e3
        );
    }
}
