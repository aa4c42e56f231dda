//! The rigid-ring belt (carvib_tyre::ring): parameters from the MF-Swift keys, the ring's
//! in-plane modes against their closed form, the level-road steady state equal to the
//! point-contact tyre's, and the 20 mm cleat with the tandem-cam road (hump + ringing).
use carvib_signal::road::{Obstacle, RoadProfile, TandemCam, Track};
use carvib_tyre::ring::{fixed_axle_run, AxleSample, RimMotion, RoadPoint};
use carvib_tyre::*;
use nalgebra::Matrix3;
use std::f64::consts::PI;

/// The project's 205/55 R16 file with MF-Swift belt keys added (values of the order of the
/// public MF-Swift example tyre; `extra` replaces keys, e.g. zero damping).
fn tyre_with(belt: bool, extra: &[(&str, &str)]) -> TyreModel {
    let p = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../scenes/tyres/205_55R16.tir"
    );
    let mut text = std::fs::read_to_string(p).unwrap();
    if belt {
        text = text.replace(
            "[STRUCTURAL]\n",
            "[STRUCTURAL]\nFREQ_LONG = 77.17\nFREQ_WINDUP = 58.95\nDAMP_LONG = 0.056\nDAMP_WINDUP = 0.05\n",
        );
        text = text.replace(
            "[VERTICAL]\n",
            "BELT_MASS = 9.0\nBELT_IYY = 0.64\n[VERTICAL]\n",
        );
    }
    for (k, v) in extra {
        let mut out = String::new();
        let mut done = false;
        for line in text.lines() {
            if line.trim_start().starts_with(&format!("{k} "))
                || line.trim_start().starts_with(&format!("{k}="))
            {
                out.push_str(&format!("{k} = {v}\n"));
                done = true;
            } else {
                out.push_str(line);
                out.push('\n');
            }
        }
        if !done {
            out = out.replace("[STRUCTURAL]\n", &format!("[STRUCTURAL]\n{k} = {v}\n"));
        }
        text = out;
    }
    TyreModel::from_tir_str(&text, "ring_test.tir").unwrap().0
}

#[test]
fn parameters_from_the_file_and_documented_defaults() {
    let r = RingParameters::from_model(&tyre_with(true, &[])).unwrap();
    let w = 2.0 * PI * 77.17;
    assert!((r.c_translation - 9.0 * w * w).abs() < 1e-6 * r.c_translation);
    assert!((r.k_translation - 2.0 * 0.056 * 9.0 * w).abs() < 1e-9);
    let (ft, fr) = r.free_frequencies();
    assert!((ft - 77.17).abs() < 1e-9 && (fr - 58.95).abs() < 1e-9);
    assert!(r.defaulted == vec!["GRAVITY"], "{:?}", r.defaulted);
    // Without the keys: 0.78 × MASS, 0.77 × IYY and the example tyre's frequencies, named.
    let t = tyre_with(false, &[]);
    let d = RingParameters::from_model(&t).unwrap();
    let (m, _, iyy) = t.inertia();
    assert!((d.mass - 0.78 * m).abs() < 1e-12 && (d.iyy - 0.77 * iyy).abs() < 1e-12);
    assert!(d.from_file.is_empty() && d.defaulted.len() == 7);
    // A belt softer than the tyre has no residual spring: refused, naming the key.
    let e = RingParameters::from_model(&tyre_with(true, &[("FREQ_LONG", "20")])).unwrap_err();
    assert!(
        matches!(&e, carvib_tyre::RingError::BeltTooSoft { belt_n_per_m, tyre_n_per_m, .. } if belt_n_per_m < tyre_n_per_m),
        "{e:?}"
    );
    assert!(e.to_string().contains("FREQ_LONG"), "{e}");
}

/// Zero-crossing frequency [Hz] of a signal sampled at dt (between the first and the last
/// upward crossing).
fn crossing_frequency(x: &[f64], dt: f64) -> f64 {
    let mean = x.iter().sum::<f64>() / x.len() as f64;
    let ups: Vec<f64> = (1..x.len())
        .filter(|&i| x[i - 1] - mean < 0.0 && x[i] - mean >= 0.0)
        .map(|i| {
            let (a, b) = (x[i - 1] - mean, x[i] - mean);
            (i as f64 - 1.0 + a / (a - b)) * dt
        })
        .collect();
    (ups.len() - 1) as f64 / (ups[ups.len() - 1] - ups[0])
}

/// Free vibration of the ring on a locked rim from the state `st0`: the history of
/// (x, z, θ).
fn free_run(t: &RingTyre, h: f64, st0: RingState, dt: f64, n: usize) -> Vec<(f64, f64, f64)> {
    let rim = RimMotion {
        x: 0.0,
        z: h,
        vx: 0.0,
        vz: 0.0,
        spin: 0.0,
        spin_rate: 0.0,
    };
    let road = RoadPoint::default();
    let mut st = st0;
    (0..n)
        .map(|_| {
            t.step(&mut st, &rim, &road, dt);
            (st.x, st.z, st.theta)
        })
        .collect()
}

#[test]
fn ring_modes_match_their_closed_form() {
    let undamped = [
        ("DAMP_LONG", "0"),
        ("DAMP_WINDUP", "0"),
        ("DAMP_VLOW", "0"),
        ("VERTICAL_DAMPING", "0"),
    ];
    let t = RingTyre::new(tyre_with(true, &undamped)).unwrap();
    let r = t.ring.clone();
    let (ft, fr) = r.free_frequencies();
    let dt = 5e-6;
    // Off the road (rim high): translation and rotation at FREQ_LONG, FREQ_WINDUP.
    let off = free_run(
        &t,
        1.0,
        RingState {
            x: 1e-4,
            z: 1e-4,
            theta: 1e-4,
            ..Default::default()
        },
        dt,
        80_000,
    );
    let f = |k: usize, v: &[(f64, f64, f64)]| {
        let s: Vec<f64> = v.iter().map(|p| [p.0, p.1, p.2][k]).collect();
        crossing_frequency(&s, dt)
    };
    for (k, want) in [(0, ft), (1, ft), (2, fr)] {
        let got = f(k, &off);
        assert!(
            (got / want - 1.0).abs() < 2e-4,
            "off road dof {k}: {got} Hz vs {want} Hz"
        );
    }
    // On the road at standstill, 4 kN: vertical c_b + k_r (k_r the residual spring's
    // slope, k·c_b/(c_b − k) with k the tyre's), fore-aft/rotation coupled through the
    // contact's carcass spring kx on (x − Re·θ) at arm r_l.
    let m = &t.model;
    let fz = 4000.0;
    let rho = m.static_deflection(fz);
    let h = m.unloaded_radius() - rho;
    let st0 = t.settle(h);
    let k = m.vertical_stiffness_at(rho);
    let cb = r.c_translation;
    let kr = k * cb / (cb - k);
    let f_vert = ((cb + kr) / r.mass).sqrt() / (2.0 * PI);
    let kx = m.carcass_kx(fz);
    let re = m.effective_rolling_radius(rho, 0.0);
    let rl = m.unloaded_radius() - rho;
    // M⁻¹K of (x, θ); eigenvalues of a 2×2 in closed form.
    let (a, b, c, d) = (
        (cb + kx) / r.mass,
        -kx * re / r.mass,
        -kx * rl / r.iyy,
        (r.c_rotation + kx * rl * re) / r.iyy,
    );
    let disc = ((a - d) * (a - d) + 4.0 * b * c).sqrt();
    let lam = [(a + d - disc) / 2.0, (a + d + disc) / 2.0];
    let z_run = free_run(
        &t,
        h,
        RingState {
            z: st0.z + 1e-5,
            ..st0
        },
        dt,
        40_000,
    );
    let got = f(1, &z_run);
    eprintln!("vertical in contact: {got:.3} Hz (closed form {f_vert:.3} Hz)");
    assert!(
        (got / f_vert - 1.0).abs() < 2e-3,
        "vertical in contact: {got} vs {f_vert} Hz"
    );
    for l in lam {
        // Start in the mode shape: (x, θ) ∝ (−b, a − λ).
        let (vx, vt) = (-b, a - l);
        let s = 1e-5 / vx.abs().max(vt.abs() * re);
        let run = free_run(
            &t,
            h,
            // The contact's tread spring stretched like the ring: u = −(x − Re·θ).
            RingState {
                x: vx * s,
                theta: vt * s,
                contact: ContactState {
                    u: -(vx - re * vt) * s,
                    v: 0.0,
                },
                ..st0
            },
            dt,
            40_000,
        );
        let want = l.sqrt() / (2.0 * PI);
        let got = f(0, &run);
        assert!(
            (got / want - 1.0).abs() < 1e-3,
            "in-plane coupled mode: {got} vs {want} Hz"
        );
        eprintln!("coupled mode: {got:.2} Hz (closed form {want:.2} Hz)");
    }
    eprintln!("free {ft:.2}/{fr:.2} Hz; vertical in contact {f_vert:.2} Hz");
}

#[test]
fn standstill_fore_aft_stiffness_of_the_whole_tyre_is_the_files() {
    // Rim pushed 1 mm forward at 1 mm/s with the ring on the road at 4 kN, then held: the
    // belt force on the rim over the push is the whole tyre's stiffness (belt translation,
    // belt rotation and residual tread in series), which must be the file's kx.
    let t = RingTyre::new(tyre_with(true, &[])).unwrap();
    assert!(t.tread_scale > 1.0 && t.tread_scale.is_finite());
    let m = &t.model;
    let fz = 4000.0;
    let h = m.unloaded_radius() - m.static_deflection(fz);
    let mut st = t.settle(h);
    let dt = 1e-5;
    let v = 1e-3;
    let road = RoadPoint::default();
    let mut fx = 0.0;
    for k in 0..150_000 {
        let tk = k as f64 * dt;
        let (x, vx) = if tk < 1.0 { (v * tk, v) } else { (v, 0.0) };
        let rim = RimMotion {
            x,
            z: h,
            vx,
            vz: 0.0,
            spin: 0.0,
            spin_rate: 0.0,
        };
        fx = t.step(&mut st, &rim, &road, dt).rim_force.0;
    }
    let k_whole = -fx / v;
    let kx = t.point.carcass_kx(fz);
    eprintln!(
        "whole tyre fore-aft {k_whole:.0} N/m, file kx {kx:.0} N/m, tread x{:.3}",
        t.tread_scale
    );
    // The contact relaxes by |Vcx|·u/σ while pushed: ~δ/(2σ) of the force.
    assert!((k_whole / kx - 1.0).abs() < 1e-2, "{k_whole} vs {kx}");
}

fn mean_of(v: &[AxleSample], from: f64, f: impl Fn(&AxleSample) -> f64) -> f64 {
    let s: Vec<f64> = v.iter().filter(|p| p.t >= from).map(f).collect();
    s.iter().sum::<f64>() / s.len() as f64
}

#[test]
fn level_road_steady_state_equals_the_point_contact_tyre() {
    let t = RingTyre::new(tyre_with(true, &[])).unwrap();
    let m = &t.model;
    let h = m.unloaded_radius() - m.static_deflection(4000.0);
    let flat = |_s: f64| (0.0, 0.0);
    for kmh in [40.0, 100.0] {
        let v = kmh / 3.6;
        let ring = fixed_axle_run(&t, true, h, v, 0.6, &flat, 1.5, 2e-5, 10);
        let point = fixed_axle_run(&t, false, h, v, 1.24, &flat, 1.5, 2e-5, 10);
        for (what, g) in [
            ("Fz", (|p: &AxleSample| p.fz) as fn(&AxleSample) -> f64),
            ("Fx", |p: &AxleSample| p.fx),
            ("spin", |p: &AxleSample| p.spin),
        ] {
            let (a, b) = (mean_of(&ring, 1.2, g), mean_of(&point, 1.2, g));
            eprintln!("{kmh} km/h {what}: ring {a:.6} point {b:.6}");
            assert!(
                (a / b - 1.0).abs() < 1e-3,
                "{kmh} km/h {what}: ring {a} vs point {b}"
            );
        }
    }
}

/// The effective road (height, slope) of the 20 mm × 20 mm cleat at 2 m under the cams of
/// `t`, as `drive.enveloping = "cam"` builds it; and the moving average (basic).
fn cleat_roads(m: &TyreModel, fz: f64) -> (RoadProfile, RoadProfile, RoadProfile) {
    let foot = 2.0 * (m.unloaded_radius() * m.static_deflection(fz)).sqrt();
    let c = m.tandem_cam(foot);
    let road = RoadProfile::with_obstacle(
        Obstacle::Cleat {
            height_m: 0.02,
            length_m: 0.02,
        },
        2.0,
        None,
        8.0,
        0.002,
    )
    .unwrap();
    let e = road
        .cam_enveloped(&TandemCam {
            half_length_m: c.half_length,
            half_height_m: c.half_height,
            order: c.order,
            shift_m: c.shift,
        })
        .unwrap();
    (e.height, e.slope, road.enveloped(foot))
}

/// Dominant frequency [Hz] of x (mean removed, Hann window) within [lo, hi] Hz, by a
/// direct DFT on a 0.25 Hz grid.
fn peak_frequency(x: &[f64], dt: f64, lo: f64, hi: f64) -> f64 {
    let n = x.len();
    let mean = x.iter().sum::<f64>() / n as f64;
    let w: Vec<f64> = (0..n)
        .map(|i| (x[i] - mean) * (0.5 - 0.5 * (2.0 * PI * i as f64 / n as f64).cos()))
        .collect();
    let mut best = (0.0, lo);
    let mut f = lo;
    while f <= hi {
        let (mut re, mut im) = (0.0, 0.0);
        for (i, v) in w.iter().enumerate() {
            let a = 2.0 * PI * f * i as f64 * dt;
            re += v * a.cos();
            im += v * a.sin();
        }
        let p = re * re + im * im;
        if p > best.0 {
            best = (p, f);
        }
        f += 0.25;
    }
    best.1
}

#[test]
fn cleat_with_ring_and_cam_gives_the_hump_and_the_belt_ringing() {
    let t = RingTyre::new(tyre_with(true, &[])).unwrap();
    let m = &t.model;
    let fz0 = 4000.0;
    let h = m.unloaded_radius() - m.static_deflection(fz0);
    let (height, slope, basic) = cleat_roads(m, fz0);
    let cam = |s: f64| (height.height(Track::Left, s), slope.height(Track::Left, s));
    let avg = |s: f64| (basic.height(Track::Left, s), basic.slope(Track::Left, s));
    // The effective height's extent: where it exceeds 1 % of its peak.
    let xs: Vec<f64> = (0..4000).map(|i| i as f64 * 0.002).collect();
    let wmax = xs.iter().map(|&x| cam(x).0).fold(0.0, f64::max);
    let on: Vec<f64> = xs
        .iter()
        .copied()
        .filter(|&x| cam(x).0 > 0.01 * wmax)
        .collect();
    let reach = on[on.len() - 1] - on[0];
    let dt = 2e-5;
    let rim_iyy = 0.6; // rim + hub (the belt carries BELT_IYY of the tyre)
    let mut csv = String::from("model,kmh,t,s,fx,fz\n");
    for kmh in [20.0, 40.0] {
        let v = kmh / 3.6;
        let dur = 3.0 / v; // 3 m: the cleat at 2 m, 1 m of ringing after it
        let ring = fixed_axle_run(&t, true, h, v, rim_iyy, &cam, dur, dt, 5);
        let pcam = fixed_axle_run(&t, false, h, v, rim_iyy + t.ring.iyy, &cam, dur, dt, 5);
        let pbas = fixed_axle_run(&t, false, h, v, rim_iyy + t.ring.iyy, &avg, dur, dt, 5);
        for (name, run) in [
            ("ring+cam", &ring),
            ("point+cam", &pcam),
            ("point+basic", &pbas),
        ] {
            for p in run.iter().filter(|p| p.s > 1.4 && p.s < 3.0).step_by(2) {
                csv.push_str(&format!(
                    "{name},{kmh},{:.5},{:.5},{:.3},{:.3}\n",
                    p.t, p.s, p.fx, p.fz
                ));
            }
        }
        // Steady before the cleat; the hump: Fz above static by > 10 % of its peak rise.
        let fz_s = mean_of(&ring[..ring.len() / 3], 0.0, |p| p.fz);
        let peak = ring.iter().map(|p| p.fz).fold(0.0, f64::max);
        // The main lobe: contiguous around the peak, above static by 10 % of the rise.
        let ip = ring.iter().position(|p| p.fz == peak).unwrap();
        let above = |i: usize| ring[i].fz - fz_s > 0.1 * (peak - fz_s);
        let (mut i0, mut i1) = (ip, ip);
        while i0 > 0 && above(i0 - 1) {
            i0 -= 1;
        }
        while i1 + 1 < ring.len() && above(i1 + 1) {
            i1 += 1;
        }
        let span = ring[i1].t - ring[i0].t;
        let want = reach / v;
        eprintln!(
            "{kmh} km/h: Fz static {fz_s:.0} peak {peak:.0} N, hump {:.1} ms (cam reach {:.3} m / V = {:.1} ms)",
            1e3 * span,
            reach,
            1e3 * want
        );
        assert!(
            span > 0.5 * want && span < 1.3 * want,
            "hump {span} s vs {want} s"
        );
        // Fx: the dip and the rise of the slope force, then the ringing after the cleat
        // (effective road level again): its dominant frequency in 50–150 Hz is a mode of
        // the ring in contact (the coupled fore-aft/rotation pair), and it decays.
        let after = on[on.len() - 1] + 0.01;
        let tail: Vec<f64> = ring.iter().filter(|p| p.s > after).map(|p| p.fx).collect();
        let fpk = peak_frequency(&tail[..tail.len().min(8000)], 5.0 * dt, 50.0, 150.0);
        let flow = peak_frequency(&tail[..tail.len().min(8000)], 5.0 * dt, 10.0, 50.0);
        eprintln!("{kmh} km/h: Fx ringing after the cleat at {fpk:.1} Hz (50-150 Hz), {flow:.1} Hz (10-50 Hz)");
        // The in-contact coupled modes (closed form as in ring_modes_match_their_closed_form,
        // with the rim free: three rotational/translational DOFs).
        let rho = m.static_deflection(fz_s);
        let (cb, ct, mb, ib) = (
            t.ring.c_translation,
            t.ring.c_rotation,
            t.ring.mass,
            t.ring.iyy,
        );
        let kx = m.carcass_kx(fz_s);
        let re = m.effective_rolling_radius(rho, v / m.unloaded_radius());
        let rl = m.unloaded_radius() - rho;
        // q = (x, θ_ring,abs, φ_rim): contact kx on (x − Re·θ), sidewall ct on (θ − φ).
        let kmat = Matrix3::new(
            (cb + kx) / mb,
            -kx * re / mb,
            0.0,
            -kx * rl / ib,
            (ct + kx * rl * re) / ib,
            -ct / ib,
            0.0,
            -ct / rim_iyy,
            ct / rim_iyy,
        );
        let mut modes: Vec<f64> = kmat
            .complex_eigenvalues()
            .iter()
            .filter(|l| l.re > 1.0)
            .map(|l| l.re.sqrt() / (2.0 * PI))
            .collect();
        modes.sort_by(|a, b| a.partial_cmp(b).unwrap());
        eprintln!("closed-form in-plane modes (rim free): {modes:.1?} Hz");
        let near = modes
            .iter()
            .map(|f| (fpk / f - 1.0).abs())
            .fold(f64::INFINITY, f64::min);
        assert!(near < 0.1, "ringing {fpk} Hz not within 10 % of {modes:?}");
        // and the slow one, the wheel (rim + ring) turning on the tread, the lowest mode
        assert!(
            (flow / modes[0] - 1.0).abs() < 0.1,
            "low ringing {flow} Hz vs {modes:?}"
        );
        // Bounded and decaying: the last 0.1 m of Fx swings less than half of the first
        // 0.1 m after the cleat (the slowest mode, the wheel's spin on the tread at ~23 Hz,
        // is damped by the contact's slip only).
        let amp = |s: &[f64]| s.iter().fold(0.0f64, |a, x| a.max(x.abs()));
        let fx_s = mean_of(&ring[..ring.len() / 3], 0.0, |p| p.fx);
        let first: Vec<f64> = ring
            .iter()
            .filter(|p| p.s > after && p.s < after + 0.1)
            .map(|p| p.fx - fx_s)
            .collect();
        let last: Vec<f64> = ring
            .iter()
            .filter(|p| p.s > 2.9)
            .map(|p| p.fx - fx_s)
            .collect();
        eprintln!(
            "{kmh} km/h: Fx swing after the cleat {:.0} N, 0.7 m later {:.0} N",
            amp(&first),
            amp(&last)
        );
        assert!(
            amp(&last) < 0.5 * amp(&first),
            "Fx ringing does not decay: {} vs {}",
            amp(&last),
            amp(&first)
        );
        assert!(ring
            .iter()
            .all(|p| p.fx.is_finite() && p.fz.is_finite() && p.fz < 5.0 * fz0));
        // The point-contact tyre on the same cam road: same quasi-static hump.
        let ppeak = pcam.iter().map(|p| p.fz).fold(0.0, f64::max);
        let bpeak = pbas.iter().map(|p| p.fz).fold(0.0, f64::max);
        let fxr = |r: &[AxleSample]| {
            let v: Vec<f64> = r.iter().map(|p| p.fx).collect();
            (
                v.iter().copied().fold(f64::INFINITY, f64::min),
                v.iter().copied().fold(f64::NEG_INFINITY, f64::max),
            )
        };
        eprintln!(
            "{kmh} km/h peaks: Fz ring {peak:.0} / point+cam {ppeak:.0} / point+basic {bpeak:.0} N; Fx min/max ring {:.0?} point+cam {:.0?} point+basic {:.0?}",
            fxr(&ring), fxr(&pcam), fxr(&pbas)
        );
    }
    if let Ok(dir) = std::env::var("CARVIB_RING_CSV") {
        std::fs::write(format!("{dir}/ring_cleat.csv"), csv).unwrap();
    }
}
