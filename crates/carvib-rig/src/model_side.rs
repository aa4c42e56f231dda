//! The model side of a test–model comparison read from a file: a scenario needs its rig (the
//! linear input), the other kinds (frf.json, a recording) are carvib-analysis's.
use crate::{linear_input, Result};
use carvib_analysis::{linear_model_side, model_side_of_file, ModelSide};
use carvib_signal::FrfSet;
use std::path::Path;

/// [`model_side`] without the modal analysis.
pub fn model_frf(path: &Path, lines: &[f64]) -> Result<(FrfSet, String)> {
    let m = model_side(path, lines)?;
    Ok((m.frf, m.what))
}

/// The model side: a `frf.json`, a recording (`.mcap`, FRFs as its analysis settings say) or
/// a scenario (`.toml`: linear FRFs of the model on `lines`, friction as the scenario's
/// analysis says, and its modal analysis with each mode's observability).
pub fn model_side(path: &Path, lines: &[f64]) -> Result<ModelSide> {
    let is_scenario = path
        .extension()
        .is_some_and(|e| e.to_string_lossy().eq_ignore_ascii_case("toml"));
    if !is_scenario {
        return Ok(model_side_of_file(path)?);
    }
    let sc = carvib_model::load_scenario(path)?;
    let input = linear_input(&sc)?;
    Ok(linear_model_side(&sc, path, &input, lines)?)
}
