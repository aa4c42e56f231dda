//! Plots of a collected study.
use crate::eval::Prepared;
use crate::store::Row;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// Writes the study's plots into `dir`; returns the files.
pub fn write_plots(
    _p: &Prepared,
    _dir: &Path,
    _rows: &[Row],
    _rank: &[Vec<f64>],
    _nominal: Option<&[f64]>,
    _envelopes: &BTreeMap<usize, Vec<f64>>,
) -> Result<Vec<PathBuf>, String> {
    Ok(Vec::new())
}
