//! Diagnostic: the Newton Jacobian's LU, nalgebra's against faer's ([`carvib_hbm::solve::Lu`]),
//! on the vehicle's Jacobians at a solved line: the struts' block (the reduced Jacobian) and
//! the whole one, at H and at 2H (the harmonics check).
//! `cargo run --release -p carvib-hbm --example hbm_lu -- SCENE LEVEL FREQUENCY_HZ`
//! Prints CPU per factorisation + solve and the relative difference of the two solutions.
use carvib_hbm::solve::Lu;
use carvib_hbm::vehicle::{HbmOptions, VehicleHbm};
use nalgebra::{DMatrix, DVector};

mod common;
use common::cpu;

/// CPU seconds per call of `f`, repeated for at least 0.5 s of CPU.
fn per_call(mut f: impl FnMut()) -> f64 {
    let (t0, mut n) = (cpu(), 0usize);
    while cpu() - t0 < 0.5 || n < 5 {
        f();
        n += 1;
    }
    (cpu() - t0) / n as f64
}

fn compare(name: &str, j: &DMatrix<f64>, r: &DVector<f64>) {
    let a = j.clone().lu().solve(r).expect("nalgebra: singular");
    let b = Lu::new(j).solve(r).expect("faer: singular");
    let diff = (&a - &b).amax() / a.amax();
    let residual = (j * &b - r).amax() / r.amax();
    let tn = per_call(|| {
        std::hint::black_box(j.clone().lu().solve(r));
    });
    let tf = per_call(|| {
        std::hint::black_box(Lu::new(j).solve(r));
    });
    println!(
        "{name}: {n} × {n}: nalgebra {:.3} ms, faer {:.3} ms ({:.1}×); solutions differ by {diff:.1e} (relative), faer's residual {residual:.1e}",
        1e3 * tn,
        1e3 * tf,
        tn / tf,
        n = j.nrows()
    );
}

fn main() {
    let a: Vec<String> = std::env::args().collect();
    let sc = carvib_model::load_scenario(std::path::Path::new(&a[1])).unwrap();
    let level: f64 = a[2].parse().unwrap();
    let f_hz: f64 = a[3].parse().unwrap();
    let mut o = HbmOptions::default();
    let v = VehicleHbm::new(&sc, &o).unwrap();
    let lines = v.sweep(level).unwrap();
    let line = lines
        .iter()
        .min_by(|x, y| {
            (x.frequency_hz - f_hz)
                .abs()
                .total_cmp(&(y.frequency_hz - f_hz).abs())
        })
        .unwrap();
    let s = &line.solution;
    println!("line {:.2} Hz, level ×{level}", line.frequency_hz);
    for (label, h) in [("H", o.harmonics), ("2H", 2 * o.harmonics)] {
        o.harmonics = h;
        o.samples = if h == 2 * HbmOptions::default().harmonics {
            2 * HbmOptions::default().samples
        } else {
            HbmOptions::default().samples
        };
        let vh = VehicleHbm::new(&sc, &o).unwrap();
        let (m1, m) = (v.hbm.fourier.width(), vh.hbm.fourier.width());
        let nl = vh.hbm.elements.len();
        let mut coef = DVector::zeros(nl * m);
        for c in 0..nl {
            for j in 0..m1 {
                coef[c * m + j] = s.coef[c * m1 + j];
            }
        }
        let b = vh.hbm.blocks(s.omega);
        let (r, jac) = vh.hbm.residual_jacobian(&b, s.level, &coef);
        let r = if r.amax() > 0.0 {
            r
        } else {
            DVector::from_element(r.len(), 1.0)
        };
        // The struts come first (the reduced Jacobian's factorised block).
        let struts = (0..nl)
            .filter(|&i| !v.friction_names[i].starts_with("tyre "))
            .count();
        let k = struts * m;
        let jss = jac.view((0, 0), (k, k)).into_owned();
        compare(
            &format!("{label} struts' block"),
            &jss,
            &r.rows(0, k).into_owned(),
        );
        compare(&format!("{label} whole Jacobian"), &jac, &r);
    }
}
