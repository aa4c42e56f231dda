//! Linear FRF checks: analytic 2-DOF accelerance, modal superposition, peaks at the modal
//! frequencies, Im H ratios = mode-shape ratios, road input identities.
use carvib_mech::frf::{
    frequency_grid, linear_frf, linear_frf_values, modal_contributions, FrfInput, OutputRow,
};
use carvib_mech::linear::FrictionMode;
use carvib_mech::Mechanism;
use carvib_model::Vector3;
use nalgebra::Complex;
use std::path::PathBuf;

type C64 = Complex<f64>;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..")
}

const M1: f64 = 10.0;
const M2: f64 = 4.0;
const K1: f64 = 4.0e4;
const K2: f64 = 1.5e4;
const C1: f64 = 30.0;
const C2: f64 = 10.0;

fn two_dof() -> Mechanism {
    let dir = std::env::temp_dir().join(format!("carvib_frf_test_{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("two_dof.toml");
    let text = format!(
        r#"
name = "two dof"
gravity = [0.0, 0.0, -9.81]
[bodies.lower]
mass = {M1}
inertia = [1.0, 1.0, 1.0]
cog = [0.0, 0.0, 0.5]
[bodies.upper]
mass = {M2}
inertia = [0.5, 0.5, 0.5]
cog = [0.0, 0.0, 1.0]
[joints.ground_lower]
parent = "ground"
child = "lower"
at = [0.0, 0.0, 0.5]
dofs = [{{ trans = "z", stiffness = {K1}, damping = {C1} }}]
[joints.lower_upper]
parent = "lower"
child = "upper"
at = [0.0, 0.0, 1.0]
dofs = [{{ trans = "z", stiffness = {K2}, damping = {C2} }}]
[sensors.s_lower]
body = "lower"
at = [0.0, 0.0, 0.5]
axis = "z"
[sensors.s_upper]
body = "upper"
at = [0.0, 0.0, 1.0]
axis = "z"
"#
    );
    std::fs::write(&path, text).unwrap();
    let model = carvib_model::load_model(&path).expect("2-DOF scene");
    Mechanism::new(&model).expect("mechanism")
}

/// Analytic accelerance of the 2-DOF chain (absolute coordinates z1, z2), force on mass 2:
/// D = (k1+k2 − ω²m1 + jω(c1+c2))(k2 − ω²m2 + jωc2) − (k2 + jωc2)²,
/// A_12 = −ω² (k2 + jωc2)/D,  A_22 = −ω² (k1+k2 − ω²m1 + jω(c1+c2))/D.
fn analytic(f: f64) -> (C64, C64) {
    let w = 2.0 * std::f64::consts::PI * f;
    let j = C64::new(0.0, 1.0);
    let a = C64::new(K1 + K2 - w * w * M1, 0.0) + j * w * (C1 + C2);
    let b = C64::new(K2 - w * w * M2, 0.0) + j * w * C2;
    let k12 = C64::new(K2, 0.0) + j * w * C2;
    let d = a * b - k12 * k12;
    (-w * w * k12 / d, -w * w * a / d)
}

#[test]
fn two_dof_matches_analytic_accelerance() {
    let mech = two_dof();
    let lin = mech.linearize(FrictionMode::Stuck);
    let upper = mech.model.body_index("upper").unwrap();
    let input = FrfInput::Force {
        body: upper,
        point: Vector3::new(0.0, 0.0, 1.0),
        axis: Vector3::z(),
    };
    let f = frequency_grid(0.0, 40.0, 0.01);
    let set = linear_frf(&mech, &lin, &input, &f);
    assert_eq!(set.channels.len(), 2);
    assert_eq!(set.channels[0].name, "s_lower");
    assert_eq!(set.channels[0].unit, "m/s^2/N");
    let (h_lo, h_up) = (set.channels[0].values(), set.channels[1].values());
    let mut max_err: f64 = 0.0;
    for (i, &fi) in f.iter().enumerate() {
        let (a12, a22) = analytic(fi);
        let e1 = (h_lo[i] - a12).norm() / a12.norm().max(1e-12);
        let e2 = (h_up[i] - a22).norm() / a22.norm().max(1e-12);
        if fi > 0.0 {
            max_err = max_err.max(e1).max(e2);
        }
    }
    assert!(max_err < 1e-5, "max relative error {max_err}");
    // Modal superposition of the two modes reproduces the FRF.
    let rows = mech.sensor_rows(&lin);
    let mc = modal_contributions(&mech, &lin, &input, &rows[1], &f);
    assert_eq!(mc.len(), 2);
    for (i, &fi) in f.iter().enumerate().skip(1).step_by(97) {
        let s: C64 = mc.iter().map(|m| m.values[i]).sum();
        let (_, a22) = analytic(fi);
        assert!(
            (s - a22).norm() < 1e-6 * a22.norm().max(1e-9),
            "modal sum at {fi} Hz: {s} vs {a22}"
        );
    }
}

fn vehicle() -> Mechanism {
    let model = carvib_model::load_model(&root().join("scenes/vehicle.toml")).unwrap();
    Mechanism::new(&model).unwrap()
}

fn shaker(mech: &Mechanism) -> FrfInput {
    FrfInput::Force {
        body: mech.model.body_index("front_body").unwrap(),
        point: Vector3::new(-0.823, 0.8905, 0.52),
        axis: Vector3::z(),
    }
}

/// For every lightly damped, well-separated mode that dominates a sensor's FRF: |H| peaks at
/// the damped frequency, and Im H ratios between sensors equal the mode-shape ratios.
fn check_peaks_and_shapes(mech: &Mechanism, input: &FrfInput, fm: FrictionMode) -> (usize, usize) {
    let mut shapes = 0;
    let lin = mech.linearize(fm);
    let modes = mech.modes(&lin);
    let rows = mech.sensor_rows(&lin);
    let mut checked = 0;
    for (mi, m) in modes.iter().enumerate() {
        if m.overdamped || m.damping_ratio > 0.08 || m.frequency_hz < 1.0 {
            continue;
        }
        let sep = modes.iter().enumerate().all(|(j, o)| {
            j == mi || (o.frequency_hz - m.frequency_hz).abs() > 0.1 * m.frequency_hz
        });
        if !sep {
            continue;
        }
        let fd = m.damped_frequency_hz;
        // FRF at the resonance and the mode's own contribution there.
        let at = [fd];
        let h: Vec<C64> = linear_frf_values(mech, &lin, input, &rows, &at)
            .into_iter()
            .map(|v| v[0])
            .collect();
        let best = (0..rows.len())
            .max_by(|&a, &b| h[a].norm().partial_cmp(&h[b].norm()).unwrap())
            .unwrap();
        let mc = modal_contributions(mech, &lin, input, &rows[best], &at);
        let own = mc
            .iter()
            .find(|c| (c.frequency_hz - m.frequency_hz).abs() < 1e-9)
            .unwrap()
            .values[0];
        if own.norm() < 0.9 * h[best].norm() {
            continue; // not dominant at this sensor
        }
        // Peak of |H| at the best sensor within the half-power band of the mode.
        let df = (m.damping_ratio * fd).max(1e-3) / 20.0;
        let grid = frequency_grid(fd * 0.9, fd * 1.1, df);
        let row = [OutputRow {
            name: rows[best].name.clone(),
            row: rows[best].row.clone(),
        }];
        let hh = &linear_frf_values(mech, &lin, input, &row, &grid)[0];
        let (imax, _) = hh
            .iter()
            .enumerate()
            .max_by(|a, b| a.1.norm().partial_cmp(&b.1.norm()).unwrap())
            .unwrap();
        let fpk = grid[imax];
        assert!(
            imax > 0 && imax + 1 < grid.len(),
            "mode {} at {fd:.3} Hz: peak at the grid edge",
            m.label
        );
        assert!(
            (fpk - fd).abs() < 2.0 * m.damping_ratio * fd + 2.0 * df,
            "mode {} ({fd:.3} Hz, ζ {:.4}): |H| peak at {fpk:.3} Hz",
            m.label,
            m.damping_ratio
        );
        // Im H ratios vs mode-shape ratios, for sensors with a large shape entry where this
        // mode gives ≥ 95 % of Im H (the other modes' residual is then small).
        let sb = m.sensors[best].re;
        let big = m.sensors.iter().map(|s| s.re.abs()).fold(0.0, f64::max);
        for (o, s) in m.sensors.iter().enumerate() {
            if s.re.abs() < 0.5 * big || o == best {
                continue;
            }
            let mo = modal_contributions(mech, &lin, input, &rows[o], &at);
            let own_o = mo
                .iter()
                .find(|c| (c.frequency_hz - m.frequency_hz).abs() < 1e-9)
                .unwrap()
                .values[0];
            if (own_o.im - h[o].im).abs() > 0.05 * h[o].im.abs()
                || (own.im - h[best].im).abs() > 0.05 * h[best].im.abs()
            {
                continue;
            }
            let ratio_h = h[o].im / h[best].im;
            let ratio_s = s.re / sb;
            assert!(
                (ratio_h - ratio_s).abs() < 0.1 * ratio_s.abs(),
                "mode {} sensor {}: Im H ratio {ratio_h:.4} vs shape ratio {ratio_s:.4}",
                m.label,
                s.name
            );
            shapes += 1;
        }
        checked += 1;
    }
    eprintln!("{checked} peaks, {shapes} shape ratios checked");
    (checked, shapes)
}

#[test]
fn vehicle_peaks_at_modes_and_shapes() {
    let mech = vehicle();
    let (n, s) = check_peaks_and_shapes(&mech, &shaker(&mech), FrictionMode::Stuck);
    assert!(
        n >= 2 && s >= 8,
        "only {n} peaks / {s} shape ratios checked"
    );
}

#[test]
fn biw_peaks_at_modes_and_shapes() {
    let model = carvib_model::load_model(&root().join("scenes/biw.toml")).unwrap();
    let mech = Mechanism::new(&model).unwrap();
    let input = FrfInput::Force {
        body: model.body_index("front").unwrap(),
        point: Vector3::new(0.033, 0.6, 0.146),
        axis: Vector3::z(),
    };
    let (n, s) = check_peaks_and_shapes(&mech, &input, FrictionMode::Stuck);
    assert!(
        n >= 1 && s >= 2,
        "only {n} peaks / {s} shape ratios checked"
    );
}

#[test]
fn vehicle_modal_sum_equals_direct() {
    let mech = vehicle();
    for fm in [FrictionMode::Stuck, FrictionMode::Sliding] {
        let lin = mech.linearize(fm);
        let input = shaker(&mech);
        let rows = mech.sensor_rows(&lin);
        let f = frequency_grid(0.5, 100.0, 0.5);
        let h = linear_frf_values(&mech, &lin, &input, &rows[..1], &f);
        let mc = modal_contributions(&mech, &lin, &input, &rows[0], &f);
        let hmax = h[0].iter().map(|v| v.norm()).fold(0.0, f64::max);
        for i in 0..f.len() {
            let s: C64 = mc.iter().map(|m| m.values[i]).sum();
            assert!(
                (s - h[0][i]).norm() < 1e-4 * hmax,
                "{fm:?} at {} Hz: modal sum {s} vs direct {}",
                f[i],
                h[0][i]
            );
        }
    }
}

#[test]
fn road_input_identities() {
    let mech = vehicle();
    let lin = mech.linearize(FrictionMode::Stuck);
    // Lifting the road under all four tyres = translating the whole vehicle up:
    // ∂Q/∂h = K·e_tz (root vertical translation), and the quasi-static transmissibility is 1.
    let all: Vec<(usize, f64)> = (0..mech.tyres.len()).map(|t| (t, 1.0)).collect();
    let iv = mech.road_input(&lin, &all);
    let tz = mech
        .dofs
        .iter()
        .position(|d| d.name.ends_with(".tz"))
        .expect("free root");
    let ctz = lin.kept.iter().position(|&k| k == tz).unwrap();
    let kcol = lin.k.column(ctz);
    let err = (&iv.bk - kcol).norm() / kcol.norm();
    assert!(err < 1e-4, "road B_k vs K e_tz: relative error {err}");
    let set = linear_frf(&mech, &lin, &FrfInput::Road { tyres: all }, &[0.0, 0.01]);
    for c in &set.channels {
        assert_eq!(c.unit, "1");
        for i in 0..2 {
            assert!(
                (c.re[i] - 1.0).abs() < 1e-3 && c.im[i].abs() < 1e-3,
                "{} at {} Hz: {} + {}j",
                c.name,
                c.frequency_hz[i],
                c.re[i],
                c.im[i]
            );
        }
    }
    // Out-of-phase front axle: antisymmetric response of symmetric sensor pairs (the model
    // is left/right symmetric), and a nonzero damping part B_c.
    let fr = mech.tyres.iter().position(|t| t.name == "fr").unwrap();
    let fl = mech.tyres.iter().position(|t| t.name == "fl").unwrap();
    let input = FrfInput::Road {
        tyres: vec![(fl, 1.0), (fr, -1.0)],
    };
    assert!(mech.road_input(&lin, &[(fl, 1.0), (fr, -1.0)]).bc.norm() > 0.0);
    let set = linear_frf(&mech, &lin, &input, &frequency_grid(5.0, 30.0, 0.2));
    let r = set.channel("body_front_right").unwrap().values();
    let l = set.channel("body_front_left").unwrap().values();
    let big = r.iter().map(|v| v.norm()).fold(0.0, f64::max);
    assert!(big > 1e-3);
    for (a, b) in r.iter().zip(&l) {
        assert!(
            (a + b).norm() < 1e-2 * big,
            "left/right not antisymmetric: {a} vs {b}"
        );
    }
}
