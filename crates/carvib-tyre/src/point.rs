//! The tyre evaluated at one operating point: steady-state forces, deflections and the
//! standstill carcass, as `carvib tyre` reports them.
use crate::{CarcassLinear, MfOutput, StructuralSource, TyreModel};

/// The results at one operating point (Fz, κ, α, γ, vx).
#[derive(Debug, Clone)]
pub struct PointResult {
    /// Steady-state Magic Formula output.
    pub out: MfOutput,
    /// Static deflection at Fz [m].
    pub rho: f64,
    /// Standstill carcass stiffness and damping at Fz (at least 1 N).
    pub lin: CarcassLinear,
    /// MF 6.2 deflection under camber, rolling speed and Fx, Fy [m].
    pub rho_op: f64,
    /// Where the longitudinal and lateral carcass stiffness come from.
    pub long_src: StructuralSource,
    pub lat_src: StructuralSource,
}

impl PointResult {
    /// The results that are not finite, as `name = value` (far outside the data, e.g.
    /// Fz 1e300, the Magic Formula overflows): empty when every value is usable.
    pub fn not_finite(&self) -> Vec<String> {
        let (out, lin) = (&self.out, &self.lin);
        [
            ("Fx", out.fx),
            ("Fy", out.fy),
            ("Mz", out.mz),
            ("Mx", out.mx),
            ("My", out.my),
            ("Kxk", out.kxk),
            ("Kya", out.kya),
            ("deflection", self.rho),
            ("kx", lin.kx),
            ("ky", lin.ky),
            ("kz", lin.kz),
        ]
        .iter()
        .filter(|(_, v)| !v.is_finite())
        .map(|(n, v)| format!("{n} = {v}"))
        .collect()
    }
}

impl TyreModel {
    /// Forces, deflections and carcass at load `fz` [N], slip `kappa`, slip angle `alpha`
    /// and camber `gamma` [rad], forward speed `vx` [m/s].
    pub fn evaluate_point(
        &self,
        fz: f64,
        kappa: f64,
        alpha: f64,
        gamma: f64,
        vx: f64,
    ) -> PointResult {
        let out = self.steady(fz, kappa, alpha, gamma, vx);
        let rho = self.static_deflection(fz);
        let lin = self.standstill_stiffness(fz.max(1.0));
        let (long_src, lat_src) = self.structural_source();
        // MF 6.2: the deflection under camber and the forces (Fz reduced by Fx, Fy).
        let rho_op =
            self.static_deflection_with(fz, gamma, vx / self.unloaded_radius(), out.fx, out.fy);
        PointResult {
            out,
            rho,
            lin,
            rho_op,
            long_src,
            lat_src,
        }
    }
}

#[cfg(test)]
mod tests {
    use crate::TyreModel;

    #[test]
    fn a_point_is_finite_in_the_data_and_named_when_not() {
        let (t, _) = TyreModel::from_tir_file(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../../scenes/tyres/205_55R16.tir"
        ))
        .unwrap();
        let fz = t.nominal_load();
        let r = t.evaluate_point(fz, 0.0, 0.0, 0.0, 20.0);
        assert!(r.not_finite().is_empty());
        // Free rolling, no camber: no lateral force; the load deflects the tyre.
        assert!(r.out.fy.abs() < 1e-6 * fz && r.rho > 0.0);
        assert_eq!(r.rho, t.static_deflection(fz));
        let far = t.evaluate_point(1e300, 0.0, 0.0, 0.0, 20.0);
        let bad = far.not_finite();
        assert!(
            !bad.is_empty() && bad.iter().all(|s| s.contains(" = ")),
            "{bad:?}"
        );
    }
}
