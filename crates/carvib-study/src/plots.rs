//! Plots of a collected study (SVG): histograms and a scatter matrix of the key results,
//! a tornado chart (rank correlation with each parameter) per key result, and for FRF
//! studies the p5–p95 envelope of the samples' |H| over the nominal FRF (carvib-plot).

use crate::eval::{Prepared, Reference};
use crate::stats::{column_stats, percentile};
use crate::store::Row;
use crate::{Error, StudyError};
use carvib_plot::{Series, FONT_FAMILY};
use carvib_signal::Complex64;
use plotters::coord::Shift;
use plotters::prelude::*;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// Draws with `$draw(root, ..)` into an SVG or PNG file by the extension of `$path`.
macro_rules! draw_to {
    ($path:expr, $size:expr, $draw:ident($($arg:expr),*)) => {{
        let path: &Path = $path;
        if path.extension().is_some_and(|e| e == "png") {
            $draw(BitMapBackend::new(path, $size).into_drawing_area(), $($arg),*)
        } else {
            $draw(SVGBackend::new(path, $size).into_drawing_area(), $($arg),*)
        }
    }};
}

fn perr<E: std::fmt::Display>(e: E) -> Error {
    Error::Plot { why: e.to_string() }
}

/// The key results: the study's `results.key`, else the first four result columns that
/// vary.
pub fn key_results(p: &Prepared, rows: &[Row]) -> Vec<usize> {
    let np = p.param_columns.len();
    if !p.study.key_results.is_empty() {
        return p
            .study
            .key_results
            .iter()
            .filter_map(|k| p.result_columns.iter().position(|c| c == k))
            .collect();
    }
    (0..p.result_columns.len())
        .filter(|&r| {
            let v: Vec<f64> = rows.iter().map(|x| x.values[np + r]).collect();
            let s = column_stats("", &v);
            s.n > 1 && s.std > 0.0
        })
        .take(4)
        .collect()
}

/// Checks the key results named in the study exist (an error names the columns).
pub fn check_key_results(p: &Prepared) -> Result<(), Error> {
    for k in &p.study.key_results {
        if !p.result_columns.contains(k) {
            return Err(StudyError::rule(
                crate::spec::at(&p.study.file, None, "results.key"),
                format!(
                    "`{k}` is not a result column (columns: {})",
                    p.result_columns.join(", ")
                ),
            )
            .into());
        }
    }
    Ok(())
}

fn finite(v: impl Iterator<Item = f64>) -> Vec<f64> {
    v.filter(|x| x.is_finite()).collect()
}

fn range(v: &[f64]) -> (f64, f64) {
    let lo = v.iter().copied().fold(f64::INFINITY, f64::min);
    let hi = v.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    if !(lo.is_finite() && hi.is_finite()) {
        return (0.0, 1.0);
    }
    let pad = if hi > lo {
        0.05 * (hi - lo)
    } else {
        0.5 * lo.abs().max(1e-12)
    };
    (lo - pad, hi + pad)
}

fn histogram<DB: DrawingBackend>(
    root: DrawingArea<DB, Shift>,
    name: &str,
    v: &[f64],
    nominal: Option<f64>,
) -> Result<(), Error>
where
    DB::ErrorType: 'static,
{
    root.fill(&WHITE).map_err(perr)?;
    let (lo, hi) = range(v);
    let bins = ((v.len() as f64).sqrt().ceil() as usize).clamp(5, 40);
    let w = (hi - lo) / bins as f64;
    let mut counts = vec![0usize; bins];
    for x in v {
        counts[(((x - lo) / w) as usize).min(bins - 1)] += 1;
    }
    let top = counts.iter().copied().max().unwrap_or(1) as f64 * 1.1;
    let mut chart = ChartBuilder::on(&root)
        .caption(format!("{name} ({} samples)", v.len()), (FONT_FAMILY, 22))
        .margin(15)
        .x_label_area_size(45)
        .y_label_area_size(55)
        .build_cartesian_2d(lo..hi, 0.0..top)
        .map_err(perr)?;
    chart
        .configure_mesh()
        .x_desc(name)
        .y_desc("samples")
        .label_style((FONT_FAMILY, 14))
        .draw()
        .map_err(perr)?;
    chart
        .draw_series(counts.iter().enumerate().map(|(i, c)| {
            let x0 = lo + i as f64 * w;
            Rectangle::new([(x0, 0.0), (x0 + w, *c as f64)], BLUE.mix(0.5).filled())
        }))
        .map_err(perr)?;
    if let Some(n) = nominal.filter(|n| n.is_finite()) {
        chart
            .draw_series(LineSeries::new([(n, 0.0), (n, top)], RED.stroke_width(2)))
            .map_err(perr)?
            .label("nominal")
            .legend(|(x, y)| PathElement::new([(x, y), (x + 20, y)], RED.stroke_width(2)));
        carvib_plot::legend(&mut chart).map_err(perr)?;
    }
    root.present().map_err(perr)
}

fn scatter_matrix<DB: DrawingBackend>(
    root: DrawingArea<DB, Shift>,
    names: &[String],
    cols: &[Vec<f64>],
) -> Result<(), Error>
where
    DB::ErrorType: 'static,
{
    let k = cols.len();
    root.fill(&WHITE).map_err(perr)?;
    let root = root
        .titled("scatter matrix of the key results", (FONT_FAMILY, 20))
        .map_err(perr)?;
    let panels = root.split_evenly((k, k));
    let ranges: Vec<(f64, f64)> = cols
        .iter()
        .map(|c| range(&finite(c.iter().copied())))
        .collect();
    for (idx, area) in panels.iter().enumerate() {
        let (i, j) = (idx / k, idx % k);
        let mut chart = ChartBuilder::on(area)
            .margin(4)
            .x_label_area_size(if i == k - 1 { 30 } else { 0 })
            .y_label_area_size(if j == 0 { 45 } else { 0 })
            .build_cartesian_2d(ranges[j].0..ranges[j].1, ranges[i].0..ranges[i].1)
            .map_err(perr)?;
        chart
            .configure_mesh()
            .x_labels(3)
            .y_labels(3)
            .label_style((FONT_FAMILY, 10))
            .disable_mesh()
            .draw()
            .map_err(perr)?;
        if i == j {
            chart
                .draw_series(std::iter::once(Text::new(
                    names[i].clone(),
                    (ranges[j].0, ranges[i].1),
                    (FONT_FAMILY, 12),
                )))
                .map_err(perr)?;
            continue;
        }
        chart
            .draw_series(
                cols[j]
                    .iter()
                    .zip(&cols[i])
                    .filter(|(x, y)| x.is_finite() && y.is_finite())
                    .map(|(x, y)| Circle::new((*x, *y), 2, BLUE.mix(0.6).filled())),
            )
            .map_err(perr)?;
    }
    root.present().map_err(perr)
}

fn tornado<DB: DrawingBackend>(
    root: DrawingArea<DB, Shift>,
    result: &str,
    params: &[String],
    rho: &[f64],
) -> Result<(), Error>
where
    DB::ErrorType: 'static,
{
    let mut order: Vec<usize> = (0..params.len()).collect();
    order.sort_by(|&a, &b| {
        let (x, y) = (rho[a].abs(), rho[b].abs());
        y.total_cmp(&x).then(a.cmp(&b))
    });
    let n = params.len();
    root.fill(&WHITE).map_err(perr)?;
    let mut chart = ChartBuilder::on(&root)
        .caption(
            format!("{result}: Spearman rank correlation"),
            (FONT_FAMILY, 20),
        )
        .margin(15)
        .x_label_area_size(40)
        .y_label_area_size(10)
        .build_cartesian_2d(-1.0..1.0, 0.0..n as f64)
        .map_err(perr)?;
    chart
        .configure_mesh()
        .y_labels(0)
        .x_desc("rank correlation")
        .label_style((FONT_FAMILY, 13))
        .disable_y_mesh()
        .draw()
        .map_err(perr)?;
    // Names inside the plot, on the side away from the bar.
    chart
        .draw_series(order.iter().rev().enumerate().map(|(row, &i)| {
            let r = if rho[i].is_finite() { rho[i] } else { 0.0 };
            let x = if r >= 0.0 { -0.97 } else { 0.03 };
            Text::new(
                format!("{} ({:+.2})", params[i], rho[i]),
                (x, row as f64 + 0.65),
                (FONT_FAMILY, 14),
            )
        }))
        .map_err(perr)?;
    chart
        .draw_series(order.iter().rev().enumerate().map(|(row, &i)| {
            let r = if rho[i].is_finite() { rho[i] } else { 0.0 };
            let c = if r >= 0.0 {
                RED.mix(0.6)
            } else {
                BLUE.mix(0.6)
            };
            Rectangle::new(
                [(0.0, row as f64 + 0.15), (r, row as f64 + 0.85)],
                c.filled(),
            )
        }))
        .map_err(perr)?;
    root.present().map_err(perr)
}

/// Writes the plots; returns the files.
pub fn write_plots(
    p: &Prepared,
    dir: &Path,
    rows: &[Row],
    rank: &[Vec<f64>],
    nominal: Option<&[f64]>,
    envelopes: &BTreeMap<usize, Vec<f64>>,
) -> Result<Vec<PathBuf>, Error> {
    carvib_plot::register_fonts();
    check_key_results(p)?;
    let dir = dir.join("plots");
    std::fs::create_dir_all(&dir).map_err(|e| Error::Io {
        path: dir.clone(),
        why: e.to_string(),
    })?;
    let np = p.param_columns.len();
    let ok: Vec<&Row> = rows.iter().filter(|r| r.status == "ok").collect();
    let keys = key_results(p, rows);
    let ext = &p.study.plot_format;
    let mut files = Vec::new();
    for &r in &keys {
        let name = &p.result_columns[r];
        let v = finite(ok.iter().map(|x| x.values[np + r]));
        if v.is_empty() {
            continue;
        }
        let f = dir.join(format!("hist_{name}.{ext}"));
        draw_to!(&f, (800, 500), histogram(name, &v, nominal.map(|n| n[r])))?;
        files.push(f);
        let f = dir.join(format!("tornado_{name}.{ext}"));
        let h = 120 + 40 * np as u32;
        draw_to!(&f, (800, h), tornado(name, &p.param_columns, &rank[r]))?;
        files.push(f);
    }
    if keys.len() >= 2 {
        let names: Vec<String> = keys.iter().map(|&r| p.result_columns[r].clone()).collect();
        let cols: Vec<Vec<f64>> = keys
            .iter()
            .map(|&r| ok.iter().map(|x| x.values[np + r]).collect())
            .collect();
        let f = dir.join(format!("scatter_matrix.{ext}"));
        let size = (250 * keys.len() as u32).max(500);
        draw_to!(&f, (size, size), scatter_matrix(&names, &cols))?;
        files.push(f);
    }
    if let Reference::Frf {
        grid,
        channels,
        envelope,
        nominal: nom,
        ..
    } = &p.reference
    {
        let ok_idx: Vec<&Vec<f64>> = ok.iter().filter_map(|r| envelopes.get(&r.index)).collect();
        if !ok_idx.is_empty() {
            let band = |q: f64| -> Vec<Complex64> {
                (0..grid.len())
                    .map(|k| {
                        let mut v: Vec<f64> = ok_idx.iter().map(|m| m[k]).collect();
                        v.sort_by(f64::total_cmp);
                        Complex64::new(percentile(&v, q), 0.0)
                    })
                    .collect()
            };
            let series = vec![
                Series::new("p5 of the samples", grid.clone(), band(0.05)),
                Series::new("p95 of the samples", grid.clone(), band(0.95)),
                Series::new("median", grid.clone(), band(0.5)),
                Series::new(
                    "nominal",
                    grid.clone(),
                    nom[*envelope]
                        .iter()
                        .map(|m| Complex64::new(*m, 0.0))
                        .collect(),
                ),
            ];
            let f = dir.join(format!("frf_envelope.{ext}"));
            carvib_plot::plot_magnitude(
                &f,
                &series,
                &carvib_plot::PlotOptions {
                    title: format!(
                        "{}: |H| at {} over {} samples (p5–p95)",
                        p.study.name,
                        channels[*envelope],
                        ok_idx.len()
                    ),
                    ..Default::default()
                },
            )
            .map_err(perr)?;
            files.push(f);
        }
    }
    Ok(files)
}

/// Convergence of the indices of one result: (base samples, first, total) per prefix.
pub type SobolConvergence = Vec<(usize, Vec<f64>, Vec<f64>)>;

fn sobol_bars<DB: DrawingBackend>(
    root: DrawingArea<DB, Shift>,
    result: &str,
    params: &[String],
    s: &crate::stats::SobolIndices,
) -> Result<(), Error>
where
    DB::ErrorType: 'static,
{
    let np = params.len();
    let hi = s
        .first_ci
        .iter()
        .chain(&s.total_ci)
        .map(|c| c[1])
        .chain(s.first.iter().chain(&s.total).copied())
        .filter(|x| x.is_finite())
        .fold(1.0f64, f64::max)
        * 1.05;
    let lo = s
        .first_ci
        .iter()
        .map(|c| c[0])
        .chain(s.first.iter().copied())
        .filter(|x| x.is_finite())
        .fold(0.0f64, f64::min)
        * 1.05;
    root.fill(&WHITE).map_err(perr)?;
    let mut chart = ChartBuilder::on(&root)
        .caption(
            format!(
                "{result}: Sobol indices, 95 % bootstrap intervals ({} base samples)",
                s.n
            ),
            (FONT_FAMILY, 18),
        )
        .margin(15)
        .x_label_area_size(40)
        .y_label_area_size(50)
        .build_cartesian_2d(0.0..np as f64, lo..hi)
        .map_err(perr)?;
    chart
        .configure_mesh()
        .x_labels(0)
        .y_desc("index")
        .label_style((FONT_FAMILY, 13))
        .disable_x_mesh()
        .draw()
        .map_err(perr)?;
    for (k, (vals, ci, off, color, label)) in [
        (&s.first, &s.first_ci, 0.15, BLUE, "first order S1"),
        (&s.total, &s.total_ci, 0.5, RED, "total ST"),
    ]
    .into_iter()
    .enumerate()
    {
        let v = |i: usize| if vals[i].is_finite() { vals[i] } else { 0.0 };
        chart
            .draw_series((0..np).map(|i| {
                let x = i as f64 + off;
                Rectangle::new([(x, 0.0), (x + 0.35, v(i))], color.mix(0.55).filled())
            }))
            .map_err(perr)?
            .label(label)
            .legend(move |(x, y)| {
                Rectangle::new([(x, y - 5), (x + 15, y + 5)], color.mix(0.55).filled())
            });
        chart
            .draw_series((0..np).filter(|&i| ci[i][0].is_finite()).map(|i| {
                let x = i as f64 + off + 0.175;
                PathElement::new([(x, ci[i][0]), (x, ci[i][1])], BLACK.stroke_width(2))
            }))
            .map_err(perr)?;
        if k == 0 {
            chart
                .draw_series((0..np).map(|i| {
                    let flag = if s.first_above_total[i] {
                        " S1>ST!"
                    } else {
                        ""
                    };
                    Text::new(
                        format!("{}{flag}", params[i]),
                        (i as f64 + 0.1, hi * 0.97),
                        (FONT_FAMILY, 13),
                    )
                }))
                .map_err(perr)?;
        }
    }
    carvib_plot::legend(&mut chart).map_err(perr)?;
    root.present().map_err(perr)
}

fn sobol_convergence_plot<DB: DrawingBackend>(
    root: DrawingArea<DB, Shift>,
    result: &str,
    params: &[String],
    conv: &SobolConvergence,
) -> Result<(), Error>
where
    DB::ErrorType: 'static,
{
    // log2 N on a linear axis, labelled with N (plotters' log axis draws no labels over
    // less than a decade).
    let xs: Vec<f64> = conv.iter().map(|c| (c.0 as f64).log2()).collect();
    let vals = finite(conv.iter().flat_map(|c| c.1.iter().chain(&c.2).copied()));
    let (lo, hi) = range(&vals);
    let (lo, hi) = (lo.min(0.0), hi.max(1.0));
    let (x0, x1) = (xs[0] - 0.3, xs[xs.len() - 1] + 0.3);
    root.fill(&WHITE).map_err(perr)?;
    let mut chart = ChartBuilder::on(&root)
        .caption(
            format!("{result}: Sobol indices against base samples (solid S1, dashed ST)"),
            (FONT_FAMILY, 18),
        )
        .margin(15)
        .x_label_area_size(40)
        .y_label_area_size(50)
        .build_cartesian_2d(x0..x1, lo..hi)
        .map_err(perr)?;
    chart
        .configure_mesh()
        .x_desc("base samples N")
        .x_label_formatter(&|v| format!("{:.0}", v.exp2()))
        .y_desc("index")
        .label_style((FONT_FAMILY, 13))
        .draw()
        .map_err(perr)?;
    for (k, name) in params.iter().enumerate() {
        let color = Palette99::pick(k).to_rgba();
        let pts = |total: bool| -> Vec<(f64, f64)> {
            conv.iter()
                .map(|c| ((c.0 as f64).log2(), if total { c.2[k] } else { c.1[k] }))
                .filter(|p| p.1.is_finite())
                .collect()
        };
        chart
            .draw_series(LineSeries::new(pts(false), color.stroke_width(2)))
            .map_err(perr)?
            .label(name.clone())
            .legend(move |(x, y)| PathElement::new([(x, y), (x + 20, y)], color.stroke_width(2)));
        chart
            .draw_series(DashedLineSeries::new(
                pts(true),
                6,
                4,
                color.stroke_width(2),
            ))
            .map_err(perr)?;
        chart
            .draw_series(
                pts(false)
                    .into_iter()
                    .chain(pts(true))
                    .map(|p| Circle::new(p, 3, color.filled())),
            )
            .map_err(perr)?;
    }
    carvib_plot::legend(&mut chart).map_err(perr)?;
    root.present().map_err(perr)
}

/// Per key result: `sobol_<col>` (S1 and ST bars with their intervals) and
/// `sobol_convergence_<col>` (the indices against the number of base samples).
pub fn write_sobol_plots(
    p: &Prepared,
    dir: &Path,
    rows: &[Row],
    sobol: &[crate::stats::SobolIndices],
    convergence: &[SobolConvergence],
) -> Result<Vec<PathBuf>, Error> {
    carvib_plot::register_fonts();
    let dir = dir.join("plots");
    std::fs::create_dir_all(&dir).map_err(|e| Error::Io {
        path: dir.clone(),
        why: e.to_string(),
    })?;
    let ext = &p.study.plot_format;
    let mut files = Vec::new();
    for r in key_results(p, rows) {
        let name = &p.result_columns[r];
        if sobol[r].n < 2 {
            continue;
        }
        let f = dir.join(format!("sobol_{name}.{ext}"));
        draw_to!(
            &f,
            (800, 500),
            sobol_bars(name, &p.param_columns, &sobol[r])
        )?;
        files.push(f);
        if convergence[r].len() >= 2 {
            let f = dir.join(format!("sobol_convergence_{name}.{ext}"));
            draw_to!(
                &f,
                (800, 500),
                sobol_convergence_plot(name, &p.param_columns, &convergence[r])
            )?;
            files.push(f);
        }
    }
    Ok(files)
}
