//! Characteristic curves of a tyre: steady-state pure-slip forces swept over slip for
//! several loads (what `carvib tyre --plot` draws).
use crate::TyreModel;

/// One family of curves: a quantity against a slip, one curve per load.
#[derive(Debug, Clone, PartialEq)]
pub struct CurveFamily {
    /// File stem of the plot (`fx_kappa`, `fy_alpha`, `mz_alpha`).
    pub stem: &'static str,
    pub title: &'static str,
    pub x_label: &'static str,
    pub y_label: &'static str,
    /// `("Fz = 4000 N", [(x, y), …])` per load.
    pub curves: Vec<(String, Vec<(f64, f64)>)>,
}

/// The file stems of [`TyreModel::characteristic_curves`], in order.
pub const CURVE_STEMS: [&str; 3] = ["fx_kappa", "fy_alpha", "mz_alpha"];

impl TyreModel {
    /// Fx(κ) for κ in [−0.5, 0.5], Fy(α) and Mz(α) for α in [−15°, 15°] (x in degrees),
    /// 201 points each, at 0.5, 1, 1.5 and 2 × FNOMIN, zero camber, rolling at LONGVL.
    pub fn characteristic_curves(&self) -> [CurveFamily; 3] {
        let f0 = self.nominal_load();
        let loads = [0.5 * f0, f0, 1.5 * f0, 2.0 * f0];
        let n = 201;
        let kappas: Vec<f64> = (0..n).map(|i| -0.5 + i as f64 / (n - 1) as f64).collect();
        let alphas: Vec<f64> = (0..n)
            .map(|i| (-15.0 + 30.0 * i as f64 / (n - 1) as f64).to_radians())
            .collect();
        let family = |f: &dyn Fn(f64, f64) -> f64, xs: &[f64], xscale: f64| {
            loads
                .iter()
                .map(|&fz| {
                    (
                        format!("Fz = {fz:.0} N"),
                        xs.iter().map(|&x| (x * xscale, f(fz, x))).collect(),
                    )
                })
                .collect()
        };
        let deg = 180.0 / std::f64::consts::PI;
        let v = self.coeffs().LONGVL; // rolling at the reference speed
        [
            CurveFamily {
                stem: CURVE_STEMS[0],
                title: "Longitudinal force Fx(kappa), pure slip",
                x_label: "kappa [-]",
                y_label: "Fx [N]",
                curves: family(&|fz, k| self.steady(fz, k, 0.0, 0.0, v).fx, &kappas, 1.0),
            },
            CurveFamily {
                stem: CURVE_STEMS[1],
                title: "Lateral force Fy(alpha), pure slip",
                x_label: "alpha [deg]",
                y_label: "Fy [N]",
                curves: family(&|fz, a| self.steady(fz, 0.0, a, 0.0, v).fy, &alphas, deg),
            },
            CurveFamily {
                stem: CURVE_STEMS[2],
                title: "Aligning moment Mz(alpha), pure slip",
                x_label: "alpha [deg]",
                y_label: "Mz [Nm]",
                curves: family(&|fz, a| self.steady(fz, 0.0, a, 0.0, v).mz, &alphas, deg),
            },
        ]
    }
}
