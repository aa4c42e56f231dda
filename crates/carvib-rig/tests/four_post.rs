//! The four-post rig: the road reaches the rear posts exactly wheelbase/speed later,
//! the posts follow the ISO 8608 profile, a road run is reproducible, and the two-post
//! hydropuls is the four-post stepped sine with posts at 0° and 180°.
use carvib_model::{load_scenario, Rig as ModelRig};
use carvib_rig::{build_rig, FourPostRig, Rig, RigOptions};
use std::path::{Path, PathBuf};

fn scenes() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenes")
}

fn road_rig(threads: usize) -> (carvib_model::Scenario, FourPostRig) {
    let sc = load_scenario(&scenes().join("four_post_iso8608.toml")).unwrap();
    let ModelRig::FourPost(fp) = &sc.rig else {
        panic!("four-post scenario without a four-post rig")
    };
    let rig = FourPostRig::new(
        &sc,
        fp,
        &RigOptions {
            threads,
            ..Default::default()
        },
    )
    .unwrap();
    (sc, rig)
}

#[test]
fn rear_posts_lag_the_front_ones_by_wheelbase_over_speed() {
    let (sc, rig) = road_rig(1);
    let m = &sc.model;
    let tyre = |n: &str| m.tyres.iter().position(|t| t.name == n).unwrap();
    let x = |n: &str| m.bodies[m.tyres[tyre(n)].wheel].cog.x;
    let v = 80.0 / 3.6;
    for (front, rear) in [("fl", "rl"), ("fr", "rr")] {
        let lag = (x(rear) - x(front)) / v;
        assert!((lag - 2.495 / v).abs() < 1e-12, "wheelbase from the model");
        let mut moved = 0.0f64;
        for i in 0..2000 {
            let t = 3.0 + i as f64 * 0.0137;
            let zf = rig.post_displacement(tyre(front), t);
            let zr = rig.post_displacement(tyre(rear), t + lag);
            assert!(
                (zf - zr).abs() < 1e-12,
                "{front}/{rear} at {t} s: {zf} vs {zr}"
            );
            moved = moved.max(zf.abs());
        }
        assert!(
            moved > 1e-3,
            "the posts move (class B: millimetres), max {moved}"
        );
        // ... and not by any other lag: one sample off is visibly different.
        let off: f64 = (0..200)
            .map(|i| {
                let t = 3.0 + i as f64 * 0.05;
                (rig.post_displacement(tyre(front), t)
                    - rig.post_displacement(tyre(rear), t + lag + 0.01))
                .abs()
            })
            .fold(0.0, f64::max);
        assert!(off > 1e-5, "{off}");
    }
    // Left and right tracks are independent realisations.
    let d: f64 = (0..100)
        .map(|i| {
            (rig.post_displacement(tyre("fl"), 5.0 + i as f64 * 0.1)
                - rig.post_displacement(tyre("fr"), 5.0 + i as f64 * 0.1))
            .abs()
        })
        .fold(0.0, f64::max);
    assert!(d > 1e-4);
}

#[test]
fn road_posts_have_the_class_variance_after_the_fade_in() {
    // Variance of the post displacement over 2 s..60 s vs the integral of Gd(n) over
    // the band (class B): a 60 s record of a random profile scatters by tens of percent
    // at the long wavelengths, so this checks the order of magnitude and the units.
    let (_, rig) = road_rig(1);
    let z: Vec<f64> = (0..58_000)
        .map(|i| rig.post_displacement(1, 2.0 + i as f64 * 1e-3))
        .collect();
    let mean = z.iter().sum::<f64>() / z.len() as f64;
    let var = z.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / z.len() as f64;
    let expect = carvib_signal::road::band_variance(carvib_signal::RoadClass::B, 0.011, 2.83);
    assert!(
        var > 0.2 * expect && var < 5.0 * expect,
        "variance {var:.3e} m² vs class B {expect:.3e} m²"
    );
}

#[test]
fn a_road_run_splits_into_two_independent_records_on_two_cores() {
    let (sc, rig) = road_rig(2);
    let b = rig.blocks();
    assert_eq!(b.len(), 2);
    assert_eq!(b[1].record_start, b[0].end);
    assert_eq!(b[1].end, (60.0 / sc.model.simulation.dt).round() as usize);
    assert!(rig.declaration(&sc).ride_comfort);
}

#[test]
fn hydropuls_is_the_four_post_stepped_sine_at_0_and_180_degrees() {
    let sc = load_scenario(&scenes().join("hydropuls_front.toml")).unwrap();
    let rig = build_rig(&sc, &RigOptions::default()).unwrap();
    let mut inputs = rig.initial_inputs(&sc.model);
    let mut exc = Vec::new();
    let b = rig.blocks()[0];
    for k in [0usize, 17, 1234, 50_000] {
        exc.clear();
        rig.inputs(k, &b, &mut inputs, &mut exc);
        let (l, r) = (inputs.road[0], inputs.road[1]);
        // fr (index 0) and fl (index 1) move exactly out of phase; the rear stands.
        assert_eq!(l.0, -r.0);
        assert_eq!(l.1, -r.1);
        assert_eq!(inputs.road[2], (0.0, 0.0));
        assert_eq!(
            exc.len(),
            6,
            "z, a of two posts, the reference, the frequency"
        );
        // The step's frequency (/excitation/frequency): in the 5–30 Hz schedule, the first
        // step's at the start.
        let f = exc[5];
        assert!((5.0..=30.0).contains(&f), "{f}");
        if k == 0 {
            assert_eq!(f, 5.0);
        }
        assert!(l.0.abs() <= 1e-3 + 1e-15);
    }
}

#[test]
fn a_duration_override_is_refused_not_ignored() {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    for f in [
        "scenes/hydropuls_front.toml",
        "scenes/shaker_multisine.toml",
    ] {
        let sc = carvib_model::load_scenario(&root.join(f)).unwrap();
        let o = carvib_rig::RigOptions {
            duration_s: Some(10.0),
            ..Default::default()
        };
        let e = carvib_rig::build_rig(&sc, &o).err().expect(f);
        assert!(e.to_string().contains("duration override"), "{f}: {e}");
    }
}
