//! The factory: the rig a scenario describes. Adding a rig is one file implementing
//! [`Rig`] plus one arm here for its `carvib_model::Rig` variant (docs/architecture.md,
//! "How to add a rig").
use crate::{DriveRig, Error, FourPostRig, Result, Rig, RigOptions, ShakerRig};
use carvib_mech::frf::FrfInput;
use carvib_model::Scenario;

/// The rig a scenario describes, built for one run with `opts`.
pub fn build_rig(sc: &Scenario, opts: &RigOptions) -> Result<Box<dyn Rig>> {
    if !(opts.level.is_finite() && opts.level > 0.0) {
        return Err(Error::Level { level: opts.level });
    }
    if let (Some(duration_s), Some(length)) = (opts.duration_s, sc.rig.fixed_length()) {
        // Said, not ignored: the run's length follows from the rig's own settings.
        return Err(Error::DurationOverride { duration_s, length });
    }
    match &sc.rig {
        carvib_model::Rig::None => Err(Error::NoRig {
            file: sc.model.source_texts[0].0.clone(),
        }),
        carvib_model::Rig::Shaker(s) => Ok(Box::new(ShakerRig::new(sc, s, opts)?)),
        carvib_model::Rig::FourPost(f) => Ok(Box::new(FourPostRig::new(sc, f, opts)?)),
        carvib_model::Rig::Drive(d) => Ok(Box::new(DriveRig::new(sc, d, opts)?)),
    }
}

/// The input of the linear FRF that matches the scenario's rig (FRF and amplitude targets
/// of a model update, the linear check of a study): its rig built on one core.
pub fn linear_input(sc: &Scenario) -> Result<FrfInput> {
    let rig = build_rig(
        sc,
        &RigOptions {
            threads: 1,
            ..Default::default()
        },
    )?;
    Ok(rig.declaration(sc).linear_input?)
}
