//! # carvib-tyre: MF-Tyre / Pacejka tyre model
//!
//! * [`tir`]: reader for `.tir` property files (MF 5.2, PAC2002, MF 6.1/6.2);
//! * [`mf`]: the Magic Formula (Pacejka, *Tire and Vehicle Dynamics*, 3rd ed., 4.3.2);
//! * [`TyreModel`]: validated data, vertical model, carcass stiffness, contact;
//! * [`validity`]: the file's own validity ranges and the check of an operating point;
//! * [`report`]: a file evaluated at an operating point as `carvib tyre` prints it.
//!
//! Building a model fails with a [`TyreError`] naming the file (and the line, where there
//! is one) when the file does not parse, lacks required sections or coefficients
//! ([`params::REQUIRED`], listed by name in [`MissingData`]), or has degenerate data (zero
//! friction, slip stiffness or carcass stiffness).
//!
//! ## API used by the simulator
//! ```ignore
//! let (tyre, warnings) = TyreModel::from_tir_file("scenes/tyres/205_55R16.tir")?;
//! let rho0 = tyre.static_deflection(fz_static);          // design-position deflection
//! let lin = tyre.standstill_stiffness(fz_static);        // kx, ky, kz, cx, cy, cz
//! let mut st = ContactState::default();
//! let kin = WheelKinematics { centre, velocity, spin_axis, angular_velocity,
//!                             road_height, road_height_rate, road_slope };
//! let out = tyre.contact(&st, &kin);   // out.force / out.moment on the wheel, world axes,
//!                                      // moment about the wheel centre
//! tyre.advance(&mut st, &kin, dt);     // exact update, stable for any dt
//! // inputs outside FZMIN/FZMAX, KPUMIN/KPUMAX, ... of the file (and NaN / inf):
//! let v = tyre.check_operating_point(&OperatingPoint { fz, kappa, alpha, gamma, pressure: None });
//! ```
//! Conventions: SI units, world frame with z = road normal (up). `spin_axis` is the ISO
//! wheel y axis and points to the *left* of the tyre's forward direction
//! (forward = spin_axis × z); in the carvib world (forward = −x, y to the right) that is
//! ≈ (0, −1, 0) for all four wheels. Forward rolling has `angular_velocity·spin_axis > 0`.
//! Deflection ρ = R0 − (centre.z − road_height)/cos γ; Fz ≥ 0 always.
//!
//! Design position: put the wheel centre at `static_centre_height(fz, γ)` above level road
//! (= `R0 − static_deflection(fz)` for γ = 0); `contact` then returns exactly fz.
//! Call `contact` for the forces of a step, and `advance` with the kinematics (velocity)
//! that the integrator uses to move the wheel over the same step, so that tread and wheel
//! displacements stay consistent. `ContactOutput::kappa/alpha` are the transient slips.
//! See docs/tyre.md for the standstill formulation.

// `!(x > 0.0)` is deliberate: it is also true for NaN.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

pub mod contact;
pub mod curve;
pub mod mf;
pub mod model;
pub mod params;
pub mod point;
pub mod report;
pub mod ring;
pub mod sweep;
pub mod tir;
pub mod validity;

pub use contact::{ContactOutput, ContactState, FlatRoad, RoadSurface, WheelKinematics};
pub use curve::LoadCurve;
pub use mf::{MfInput, MfOutput};
pub use model::{
    CamParameters, CarcassLinear, MissingData, StructuralSource, TyreError, TyreModel, Warning,
    WarningKind,
};
pub use params::{Coeffs, MfVersion};
pub use point::PointResult;
pub use ring::{RingError, RingParameters, RingState, RingTyre};
pub use sweep::{CurveFamily, CURVE_STEMS};
pub use tir::{TirError, TirFile, TirValue};
pub use validity::{
    Limit, OperatingPoint, Quantity, RangeViolation, ValidityRange, ValidityRanges, ViolationKind,
};
