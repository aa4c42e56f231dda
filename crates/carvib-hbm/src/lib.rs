//! carvib-hbm: nonlinear FRFs by the harmonic balance method (issue 26).
//!
//! The model linearised about its static equilibrium is condensed onto the coordinates of
//! its nonlinear elements (strut friction sliders, …) through the dynamic stiffness at
//! each harmonic ([`linear`]); the periodic steady state is the root of the harmonic
//! residual, with the element forces evaluated over one period in the time domain
//! (alternating frequency–time, [`fourier`], [`elements`]), solved by Newton with the
//! analytic Jacobian and followed over frequency or excitation level by pseudo-arclength
//! continuation ([`solve`]). Stability from Floquet multipliers ([`stability`]).
//! [`vehicle`] builds the problem from a scenario (`carvib frf --harmonic-balance`).
//!
//! Method, validity and the checks against the time domain: docs/harmonic-balance.md.

pub mod checks;
pub mod elements;
mod expm;
pub mod fourier;
pub mod linear;
pub mod report;
pub mod solve;
pub mod stability;
pub mod vehicle;

pub use checks::Checks;
pub use elements::{Element, Evaluation};
pub use fourier::Fourier;
pub use linear::{HarmonicBlock, LinearModel, C64};
pub use solve::{
    Blocks, BranchPoint, ContinuationOptions, Factorised, Hbm, HbmError, Parameter, Solution,
};
pub use stability::Floquet;
