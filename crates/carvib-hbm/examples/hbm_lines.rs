//! Diagnostic: |H1| of every output on chosen lines, for a chosen friction treatment.
//! `cargo run -p carvib-hbm --example hbm_lines -- SCENE LEVEL FRICTION EPS TYRES H F0 F1`
//! FRICTION = exact | smooth | jenkins | removed | neverslip; TYRES = 0 | 1; lines F0..=F1 on the
//! rig's grid. Prints CSV: frequency, then |H1| of each output, then the stuck shares.
use carvib_hbm::vehicle::{FrictionTreatment, HbmOptions, VehicleHbm};

fn main() {
    let a: Vec<String> = std::env::args().collect();
    let sc = carvib_model::load_scenario(std::path::Path::new(&a[1])).unwrap();
    let level: f64 = a[2].parse().unwrap();
    let friction = match a[3].as_str() {
        "exact" => FrictionTreatment::Exact,
        "smooth" => FrictionTreatment::Smooth,
        "jenkins" => FrictionTreatment::Jenkins,
        "removed" => FrictionTreatment::Removed,
        "neverslip" => FrictionTreatment::NeverSlip,
        x => panic!("friction {x}"),
    };
    let h: usize = a[6].parse().unwrap();
    let o = HbmOptions {
        friction,
        epsilon: a[4].parse().unwrap(),
        stribeck_factor: std::env::var("STRIBECK")
            .map(|s| s.parse().unwrap())
            .unwrap_or(4.0),
        tyres: a[5] == "1",
        harmonics: h,
        samples: std::env::var("SAMPLES")
            .map(|s| s.parse().unwrap())
            .unwrap_or((16 * h).next_power_of_two().max(256)),
        penalty_factor: std::env::var("PENALTY")
            .map(|s| s.parse().unwrap())
            .unwrap_or(10.0),
        ..Default::default()
    };
    let (f0, f1): (f64, f64) = (a[7].parse().unwrap(), a[8].parse().unwrap());
    let mut v = VehicleHbm::new(&sc, &o).unwrap();
    // Sweep up from the first line so the continuation starts as in a full run.
    let keep: Vec<f64> = v
        .lines
        .iter()
        .cloned()
        .filter(|&f| f <= f1 + 1e-9)
        .collect();
    v.lines = keep;
    let lines = v.sweep(level).unwrap();
    print!("f");
    for n in &v.output_names {
        print!(",{n}");
    }
    for n in &v.friction_names {
        print!(",stuck {n}");
    }
    println!(",friction");
    for l in lines.iter().filter(|l| l.frequency_hz >= f0 - 1e-9) {
        print!("{:.3}", l.frequency_hz);
        for k in 0..v.output_names.len() {
            print!(",{:.6}", v.h1(l, k).norm());
        }
        for s in &l.solution.stuck_fraction {
            print!(",{s:.3}");
        }
        println!(",{}", l.friction);
    }
}
