//! A family of x–y curves on linear axes with a legend (the tyre's characteristic curves:
//! Fx(κ), Fy(α), Mz(α) for several loads).
use crate::{on_backend, perr, PlotError, Result};
use plotters::coord::Shift;
use plotters::prelude::*;
use std::path::Path;

/// One chart: a title, axis labels and labelled curves of (x, y) points.
#[derive(Debug, Clone, PartialEq)]
pub struct LinePlot {
    pub title: String,
    pub x_label: String,
    pub y_label: String,
    pub curves: Vec<(String, Vec<(f64, f64)>)>,
}

/// Draws `plot` as SVG or PNG (by the extension of `path`), 900 × 600.
pub fn plot_lines(path: impl AsRef<Path>, plot: &LinePlot) -> Result<()> {
    on_backend!(path.as_ref(), (900, 600), |root: DrawingArea<_, Shift>| {
        draw(&root, plot)?;
        root.present().map_err(perr)
    })
}

fn draw<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, plot: &LinePlot) -> Result<()> {
    let e = |e: DrawingAreaErrorKind<DB::ErrorType>| PlotError::Drawing(format!("{e:?}"));
    root.fill(&WHITE).map_err(e)?;
    let (mut x0, mut x1, mut y0, mut y1) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
    for (_, pts) in &plot.curves {
        for &(x, y) in pts {
            x0 = x0.min(x);
            x1 = x1.max(x);
            y0 = y0.min(y);
            y1 = y1.max(y);
        }
    }
    let pad = 0.05 * (y1 - y0).max(1e-9);
    let mut chart = ChartBuilder::on(root)
        .caption(&plot.title, (crate::FONT_FAMILY, 22))
        .margin(12)
        .x_label_area_size(45)
        .y_label_area_size(70)
        .build_cartesian_2d(x0..x1, (y0 - pad)..(y1 + pad))
        .map_err(e)?;
    chart
        .configure_mesh()
        .x_desc(&plot.x_label)
        .y_desc(&plot.y_label)
        .draw()
        .map_err(e)?;
    for (i, (label, pts)) in plot.curves.iter().enumerate() {
        let color = Palette99::pick(i).to_rgba();
        chart
            .draw_series(LineSeries::new(pts.iter().copied(), color.stroke_width(2)))
            .map_err(e)?
            .label(label.clone())
            .legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(2))
            });
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .position(SeriesLabelPosition::UpperLeft)
        .draw()
        .map_err(e)?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn writes_svg_and_png_and_refuses_other_extensions() {
        let d = std::env::temp_dir().join(format!("carvib-plot-lines-{}", std::process::id()));
        std::fs::create_dir_all(&d).unwrap();
        let plot = LinePlot {
            title: "y = x², y = 2x".into(),
            x_label: "x".into(),
            y_label: "y".into(),
            curves: vec![
                (
                    "square".into(),
                    (0..20).map(|i| (i as f64, (i * i) as f64)).collect(),
                ),
                (
                    "double".into(),
                    (0..20).map(|i| (i as f64, 2.0 * i as f64)).collect(),
                ),
            ],
        };
        plot_lines(d.join("a.svg"), &plot).unwrap();
        let svg = std::fs::read_to_string(d.join("a.svg")).unwrap();
        assert!(svg.contains("square") && svg.contains("double"), "legend");
        plot_lines(d.join("a.png"), &plot).unwrap();
        let png = std::fs::read(d.join("a.png")).unwrap();
        assert_eq!(&png[1..4], b"PNG");
        assert!(plot_lines(d.join("a.jpg"), &plot).is_err());
        std::fs::remove_dir_all(&d).unwrap();
    }
}
