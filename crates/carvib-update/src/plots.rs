//! Plots of this crate (SVG or PNG by the file extension): the sensitivity heat map
//! (modes × parameters) and the residual history of an update.

use crate::update::HistoryEntry;
use crate::{Error, Result, Sensitivity};
use plotters::coord::Shift;
use plotters::prelude::*;
use std::path::Path;

fn perr<E: std::fmt::Display>(e: E) -> Error {
    Error::Plot { why: e.to_string() }
}

fn with_backend(
    path: &Path,
    size: (u32, u32),
    svg: impl FnOnce(DrawingArea<SVGBackend, Shift>) -> Result<()>,
    png: impl FnOnce(DrawingArea<BitMapBackend, Shift>) -> Result<()>,
) -> Result<()> {
    carvib_plot::register_fonts();
    match path
        .extension()
        .and_then(|e| e.to_str())
        .map(|e| e.to_ascii_lowercase())
        .as_deref()
    {
        Some("svg") => svg(SVGBackend::new(path, size).into_drawing_area()),
        Some("png") => png(BitMapBackend::new(path, size).into_drawing_area()),
        _ => Err(Error::PlotFormat {
            path: path.to_path_buf(),
        }),
    }
}

/// Colour of a normalised sensitivity in [−1, 1]: blue (negative) – white – red.
fn diverging(v: f64) -> RGBColor {
    let v = v.clamp(-1.0, 1.0);
    let w = |t: f64| (255.0 * (1.0 - t)) as u8;
    if v >= 0.0 {
        RGBColor(255, w(v * 0.85), w(v * 0.85))
    } else {
        RGBColor(w(-v * 0.85), w(-v * 0.85), 255)
    }
}

/// The parameters shown in the heat map: those with |(p/f)∂f/∂p| ≥ `min_abs` for some mode
/// (all when fewer than 2 pass).
pub fn shown_params(s: &Sensitivity, min_abs: f64) -> Vec<usize> {
    let keep: Vec<usize> = (0..s.params.len())
        .filter(|&j| {
            s.modes
                .iter()
                .any(|m| m.frequency[j].is_some_and(|v| v.abs() >= min_abs))
        })
        .collect();
    if keep.len() < 2 {
        (0..s.params.len()).collect()
    } else {
        keep
    }
}

/// Heat map of the normalised frequency sensitivities, modes (rows, labelled as `carvib
/// modes` labels them) × parameters (columns, those reaching `min_abs` for some mode).
pub fn sensitivity_heatmap(path: &Path, s: &Sensitivity, min_abs: f64) -> Result<()> {
    let cols = shown_params(s, min_abs);
    let rows = s.modes.len();
    let cell = 22u32;
    let left = 330u32;
    let top = 60u32;
    let longest = cols
        .iter()
        .map(|&j| s.params[j].selector.chars().count())
        .max()
        .unwrap_or(10);
    let bottom = 30 + 7 * longest as u32;
    let w = (left + cell * cols.len() as u32 + 40).max(820);
    let h = top + cell * rows as u32 + bottom;
    fn draw<DB: DrawingBackend>(
        root: &DrawingArea<DB, Shift>,
        s: &Sensitivity,
        cols: &[usize],
        min_abs: f64,
        (cell, left, top): (u32, u32, u32),
    ) -> Result<()> {
        let rows = s.modes.len();
        root.fill(&WHITE).map_err(perr)?;
        let font = (carvib_plot::FONT_FAMILY, 13).into_font();
        root.draw(&Text::new(
            format!(
                "{}: (p/f)·∂f/∂p ({} of {} parameters, |value| ≥ {min_abs} somewhere; blue −, red +, full colour ±0.5 = √k)",
                s.model,
                cols.len(),
                s.params.len()
            ),
            (10, 20),
            font.clone(),
        ))
        .map_err(perr)?;
        for (i, m) in s.modes.iter().enumerate() {
            let y = (top + cell * i as u32) as i32;
            root.draw(&Text::new(
                format!("{} {:.2} Hz {}", m.number, m.frequency_hz, m.label),
                (10, y + 5),
                font.clone(),
            ))
            .map_err(perr)?;
            for (c, &j) in cols.iter().enumerate() {
                let x = (left + cell * c as u32) as i32;
                let colour = match m.frequency[j] {
                    Some(v) => diverging(2.0 * v),
                    None => RGBColor(200, 200, 200),
                };
                root.draw(&Rectangle::new(
                    [(x, y), (x + cell as i32 - 1, y + cell as i32 - 1)],
                    colour.filled(),
                ))
                .map_err(perr)?;
            }
        }
        let yb = (top + cell * rows as u32 + 8) as i32;
        let vfont = font.clone().transform(FontTransform::Rotate90);
        for (c, &j) in cols.iter().enumerate() {
            let x = (left + cell * c as u32) as i32 + cell as i32 - 4;
            root.draw(&Text::new(
                s.params[j].selector.clone(),
                (x, yb),
                vfont.clone(),
            ))
            .map_err(perr)?;
        }
        root.present().map_err(perr)?;
        Ok(())
    }
    let g = (cell, left, top);
    with_backend(
        path,
        (w, h),
        |r| draw(&r, s, &cols, min_abs, g),
        |r| draw(&r, s, &cols, min_abs, g),
    )
}

/// The residual history: cost ½Σr² of every evaluated trial point and the best so far.
pub fn residual_history(path: &Path, history: &[HistoryEntry], title: &str) -> Result<()> {
    if history.is_empty() {
        return Err(Error::NothingToPlot { what: "no history" });
    }
    let history: Vec<HistoryEntry> = history
        .iter()
        .filter(|h| h.lost_modes != usize::MAX)
        .cloned()
        .collect();
    let history = &history[..];
    if history.is_empty() {
        return Err(Error::NothingToPlot {
            what: "no evaluated trial point",
        });
    }
    let pos: Vec<f64> = history.iter().map(|h| h.cost.max(1e-30)).collect();
    let ymax = pos.iter().copied().fold(f64::MIN, f64::max) * 3.0;
    let ymin = pos.iter().copied().fold(f64::MAX, f64::min) / 3.0;
    fn draw<DB: DrawingBackend>(
        root: &DrawingArea<DB, Shift>,
        history: &[HistoryEntry],
        title: &str,
        (ymin, ymax): (f64, f64),
    ) -> Result<()> {
        let n = history.iter().map(|h| h.evaluation).max().unwrap_or(1);
        root.fill(&WHITE).map_err(perr)?;
        let mut chart = ChartBuilder::on(root)
            .caption(title, (carvib_plot::FONT_FAMILY, 18))
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(70)
            .build_cartesian_2d(1f64..(n.max(2) as f64), (ymin..ymax).log_scale())
            .map_err(perr)?;
        chart
            .configure_mesh()
            .x_desc("evaluation of the optimiser (trial point)")
            .y_desc("cost ½Σr²")
            .label_style((carvib_plot::FONT_FAMILY, 13))
            .draw()
            .map_err(perr)?;
        let stages = history.iter().map(|h| h.stage).max().unwrap_or(0) + 1;
        let colours = [BLUE, GREEN, MAGENTA, CYAN, BLACK];
        for st in 0..stages {
            let c = colours[st % colours.len()];
            let label = if stages == 1 {
                "trial point".to_string()
            } else if st + 1 == stages {
                format!("trial point, stage {} (unsmoothed)", st + 1)
            } else {
                format!("trial point, stage {} (smoothed FRFs)", st + 1)
            };
            chart
                .draw_series(
                    history.iter().filter(|h| h.stage == st).map(|h| {
                        Circle::new((h.evaluation as f64, h.cost.max(1e-30)), 3, c.filled())
                    }),
                )
                .map_err(perr)?
                .label(label)
                .legend(move |(x, y)| Circle::new((x, y), 3, c.filled()));
        }
        // Best so far within each stage (the stages' costs are of different residuals).
        let mut best = f64::MAX;
        let mut stage = usize::MAX;
        let mut segs: Vec<Vec<(f64, f64)>> = Vec::new();
        for h in history {
            if h.stage != stage {
                stage = h.stage;
                best = f64::MAX;
                segs.push(Vec::new());
            }
            if h.lost_modes == 0 {
                best = best.min(h.cost.max(1e-30));
            }
            if best < f64::MAX {
                if let Some(s) = segs.last_mut() {
                    s.push((h.evaluation as f64, best));
                }
            }
        }
        for (k, seg) in segs.into_iter().enumerate() {
            let series = chart
                .draw_series(LineSeries::new(seg, RED.stroke_width(2)))
                .map_err(perr)?;
            if k == 0 {
                series.label("best so far (per stage)").legend(|(x, y)| {
                    PathElement::new(vec![(x, y), (x + 20, y)], RED.stroke_width(2))
                });
            }
        }
        chart
            .configure_series_labels()
            .label_font((carvib_plot::FONT_FAMILY, 13))
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .draw()
            .map_err(perr)?;
        root.present().map_err(perr)?;
        Ok(())
    }
    with_backend(
        path,
        (800, 500),
        |r| draw(&r, history, title, (ymin, ymax)),
        |r| draw(&r, history, title, (ymin, ymax)),
    )
}

/// Trajectories over the accepted points of an update: each parameter's change from its
/// start value (top) and each mode target's frequency error (bottom), both in %.
pub fn trajectories(
    path: &Path,
    history: &[HistoryEntry],
    names: &[String],
    targets: &[(String, f64)],
    title: &str,
) -> Result<()> {
    let acc: Vec<&HistoryEntry> = history.iter().filter(|h| h.accepted).collect();
    if acc.is_empty() {
        return Err(Error::NothingToPlot {
            what: "no accepted point",
        });
    }
    let par: Vec<Vec<(f64, f64)>> = (0..names.len())
        .map(|j| {
            acc.iter()
                .enumerate()
                .map(|(k, h)| (k as f64, 100.0 * (h.x[j].exp() - 1.0)))
                .collect()
        })
        .collect();
    let fre: Vec<Vec<(f64, f64)>> = targets
        .iter()
        .enumerate()
        .map(|(i, (_, ft))| {
            acc.iter()
                .enumerate()
                .filter_map(|(k, h)| {
                    h.frequencies
                        .get(i)
                        .copied()
                        .flatten()
                        .map(|f| (k as f64, 100.0 * (f / ft - 1.0)))
                })
                .collect()
        })
        .collect();
    fn range(v: &[Vec<(f64, f64)>]) -> (f64, f64) {
        let (lo, hi) = v
            .iter()
            .flatten()
            .fold((f64::MAX, f64::MIN), |(a, b), p| (a.min(p.1), b.max(p.1)));
        if lo > hi {
            return (-1.0, 1.0);
        }
        let pad = 0.05 * (hi - lo).max(1e-3);
        (lo - pad, hi + pad)
    }
    #[allow(clippy::too_many_arguments)]
    fn draw<DB: DrawingBackend>(
        root: &DrawingArea<DB, Shift>,
        title: &str,
        n: usize,
        par: &[Vec<(f64, f64)>],
        fre: &[Vec<(f64, f64)>],
        names: &[String],
        targets: &[(String, f64)],
    ) -> Result<()> {
        root.fill(&WHITE).map_err(perr)?;
        let root = root
            .titled(title, (carvib_plot::FONT_FAMILY, 18))
            .map_err(perr)?;
        let (top, bottom) = root.split_vertically(root.dim_in_pixel().1 / 2);
        let xmax = (n.max(2) - 1) as f64;
        for (area, data, labels, ydesc) in [
            (&top, par, names.to_vec(), "parameter change [%]"),
            (
                &bottom,
                fre,
                targets.iter().map(|t| t.0.clone()).collect::<Vec<_>>(),
                "frequency − target [%]",
            ),
        ] {
            let (y0, y1) = range(data);
            let mut chart = ChartBuilder::on(area)
                .margin(10)
                .x_label_area_size(35)
                .y_label_area_size(60)
                .right_y_label_area_size(0)
                .build_cartesian_2d(0f64..xmax, y0..y1)
                .map_err(perr)?;
            chart
                .configure_mesh()
                .x_desc("accepted point (iteration)")
                .y_desc(ydesc)
                .label_style((carvib_plot::FONT_FAMILY, 12))
                .draw()
                .map_err(perr)?;
            for (k, (d, l)) in data.iter().zip(&labels).enumerate() {
                let c = Palette99::pick(k).to_rgba();
                chart
                    .draw_series(LineSeries::new(d.iter().copied(), c.stroke_width(2)))
                    .map_err(perr)?
                    .label(l.clone())
                    .legend(move |(x, y)| {
                        PathElement::new(vec![(x, y), (x + 16, y)], c.stroke_width(2))
                    });
            }
            chart
                .configure_series_labels()
                .position(SeriesLabelPosition::UpperRight)
                .label_font((carvib_plot::FONT_FAMILY, 11))
                .background_style(WHITE.mix(0.8))
                .border_style(BLACK)
                .draw()
                .map_err(perr)?;
        }
        root.present().map_err(perr)?;
        Ok(())
    }
    let n = acc.len();
    with_backend(
        path,
        (900, 800),
        |r| draw(&r, title, n, &par, &fre, names, targets),
        |r| draw(&r, title, n, &par, &fre, names, targets),
    )
}
