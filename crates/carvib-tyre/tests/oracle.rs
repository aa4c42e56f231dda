//! Reference values from the independent Python oracle (tests/oracle/mf_oracle.py, written
//! from Pacejka 3rd ed. 4.3.2), pasted into tests/oracle/values.rs.
use carvib_tyre::TyreModel;

mod values {
    include!("oracle/values.rs");
}

fn load(name: &str) -> TyreModel {
    let path = match name {
        "ours" => concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../../scenes/tyres/205_55R16.tir"
        )
        .to_string(),
        n => format!("{}/tests/data/{n}.tir", env!("CARGO_MANIFEST_DIR")),
    };
    TyreModel::from_tir_file(&path).unwrap().0
}

fn close(a: f64, b: f64, what: &str) {
    let tol = 1e-9 * b.abs().max(1.0);
    assert!((a - b).abs() <= tol, "{what}: rust {a} vs oracle {b}");
}

#[test]
fn magic_formula_matches_oracle() {
    for (name, inp, exp) in values::MF_POINTS {
        let t = load(name);
        let [fz, k, a, g, vx] = *inp;
        let o = t.steady(fz, k, a, g, vx);
        let got = [
            o.fx, o.fy, o.mz, o.mx, o.my, o.fx0, o.fy0, o.mz0, o.kxk, o.kya,
        ];
        let names = [
            "fx", "fy", "mz", "mx", "my", "fx0", "fy0", "mz0", "kxk", "kya",
        ];
        for i in 0..10 {
            close(got[i], exp[i], &format!("{name} {inp:?} {}", names[i]));
        }
    }
}

#[test]
fn vertical_matches_oracle() {
    for (name, fz, exp) in values::VERTICAL_POINTS {
        let t = load(name);
        let rho = t.static_deflection(*fz);
        close(rho, exp[0], &format!("{name} {fz} deflection"));
        close(
            t.vertical_stiffness_at(rho),
            exp[1],
            &format!("{name} {fz} stiffness"),
        );
        close(
            t.effective_rolling_radius(rho, 0.0),
            exp[2],
            &format!("{name} {fz} Re"),
        );
        // and the forward model returns the load
        close(
            t.vertical_spring_force(rho, 0.0, 0.0),
            *fz,
            &format!("{name} {fz} round trip"),
        );
    }
}
