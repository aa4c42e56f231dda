//! Time histories: stacked panels sharing one time axis (e.g. wheel-centre forces at a
//! cleat), to `.svg` or `.png` (the extension decides).
use crate::{color, curve, legend, on_backend, perr, PlotError, Result, FONT_FAMILY};
use plotters::coord::Shift;
use plotters::prelude::*;
use std::path::Path;

/// One panel: its y-axis label (with unit) and its curves (label, (t, y) points).
#[derive(Debug, Clone, PartialEq)]
pub struct TimePanel {
    pub y_label: String,
    pub series: Vec<(String, Vec<(f64, f64)>)>,
}

/// Draws `panels` stacked over the time range of their data, titled `title`.
pub fn plot_time(path: impl AsRef<Path>, title: &str, panels: &[TimePanel]) -> Result<()> {
    let path = path.as_ref();
    let pts = || {
        panels
            .iter()
            .flat_map(|p| p.series.iter().flat_map(|s| s.1.iter()))
    };
    let (t0, t1) = pts().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), p| {
        (a.min(p.0), b.max(p.0))
    });
    if panels.is_empty() || !(t1 > t0) || pts().any(|p| !(p.0.is_finite() && p.1.is_finite())) {
        return Err(PlotError::NoData {
            plot: path.display().to_string(),
            why: "no finite time data to plot",
        });
    }
    let size = (1200, 380 * panels.len() as u32 + 60);
    on_backend!(path, size, |root| draw(root, title, panels, (t0, t1)))
}

fn draw<DB: DrawingBackend>(
    root: DrawingArea<DB, Shift>,
    title: &str,
    panels: &[TimePanel],
    (t0, t1): (f64, f64),
) -> Result<()>
where
    DB::ErrorType: 'static,
{
    root.fill(&WHITE).map_err(perr)?;
    let root = root.titled(title, (FONT_FAMILY, 26)).map_err(perr)?;
    let areas = root.split_evenly((panels.len(), 1));
    for (i, (area, p)) in areas.iter().zip(panels).enumerate() {
        let (lo, hi) = p
            .series
            .iter()
            .flat_map(|s| s.1.iter())
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), q| {
                (a.min(q.1), b.max(q.1))
            });
        let pad = 0.05 * (hi - lo).max(1e-12 * hi.abs().max(1.0));
        let last = i + 1 == panels.len();
        let mut chart = ChartBuilder::on(area)
            .margin(12)
            .x_label_area_size(if last { 50 } else { 30 })
            .y_label_area_size(90)
            .build_cartesian_2d(t0..t1, (lo - pad)..(hi + pad))
            .map_err(perr)?;
        let mut mesh = chart.configure_mesh();
        mesh.y_desc(p.y_label.as_str())
            .label_style((FONT_FAMILY, 16));
        if last {
            mesh.x_desc("time [s]");
        }
        mesh.draw().map_err(perr)?;
        for (k, (label, xy)) in p.series.iter().enumerate() {
            curve(
                &mut chart,
                xy.iter().copied(),
                color(k).stroke_width(2),
                label.as_str(),
            )?;
        }
        legend(&mut chart)?;
    }
    root.present().map_err(perr)?;
    Ok(())
}
