//! The `[[frf]]` targets of an update spec, read from their measured files.
use crate::{Error, FrfTarget, Result, UpdateSpec};
use carvib_input::Location;
use carvib_mech::frf::FrfInput;

/// The `[[frf]]` targets read as `carvib compare` reads them
/// ([`carvib_analysis::read_measured_frf`]), in the units of `input` (the linear input of the
/// scenario's rig); an error names the spec's file, the entry's line and `frf`.
pub fn read_frf_targets(spec: &UpdateSpec, input: &FrfInput) -> Result<Vec<FrfTarget>> {
    spec.frfs
        .iter()
        .map(|f| {
            let measured =
                carvib_analysis::read_measured_frf(&f.file, f.map.as_deref(), input.unit())
                    .map_err(|source| Error::FrfTarget {
                        at: Location::file(&spec.file).at_line(f.line).at_key("frf"),
                        source,
                    })?;
            Ok(FrfTarget {
                name: f.file.display().to_string(),
                measured,
                input: input.clone(),
                band: f.band,
                weight: f.weight,
            })
        })
        .collect()
}
