//! Stabilisation diagram of a modal fit (as PolyMAX / LSCF users read it): the poles of every
//! model order over frequency, marked by how they recur in the order below, with a mode
//! indicator curve behind them and the selected modes as vertical lines.
use crate::{on_backend, perr, PlotError, Result, FONT_FAMILY};
use plotters::coord::Shift;
use plotters::prelude::*;
use std::path::Path;

/// How a pole of one order recurs in the order below (the diagram's symbols).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PoleClass {
    /// No pole of the order below within the frequency tolerance (red circle).
    New,
    /// Frequency within tolerance, damping not (blue triangle).
    Frequency,
    /// Frequency and damping within tolerance (green cross): a stable pole.
    Stable,
}

/// One pole of the diagram.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DiagramPole {
    pub frequency_hz: f64,
    pub order: usize,
    pub class: PoleClass,
}

/// A stabilisation diagram to draw.
#[derive(Debug, Clone, PartialEq)]
pub struct StabilisationPlot {
    pub title: String,
    pub f_range_hz: (f64, f64),
    /// Logarithmic frequency axis.
    pub log_frequency: bool,
    pub poles: Vec<DiagramPole>,
    /// Frequencies of the selected modes (vertical lines).
    pub selected_hz: Vec<f64>,
    /// Mode indicator behind the poles, (frequency, value in 0..1): drawn scaled to the
    /// order axis.
    pub indicator: Vec<(f64, f64)>,
    pub width: u32,
    pub height: u32,
}

/// Draws a [`StabilisationPlot`] to `.svg` or `.png` (the extension decides).
pub fn plot_stabilisation(path: impl AsRef<Path>, p: &StabilisationPlot) -> Result<()> {
    let path = path.as_ref();
    let (lo, hi) = p.f_range_hz;
    if !(lo.is_finite() && hi.is_finite() && lo < hi) || (p.log_frequency && lo <= 0.0) {
        return Err(PlotError::Range {
            plot: format!("stabilisation diagram {}", p.title),
            lo,
            hi,
        });
    }
    if p.poles.is_empty() {
        return Err(PlotError::NoData {
            plot: format!("stabilisation diagram {}", p.title),
            why: "no poles",
        });
    }
    on_backend!(path, (p.width, p.height), |root| {
        if p.log_frequency {
            draw(root, p, (lo..hi).log_scale())
        } else {
            draw(root, p, lo..hi)
        }
    })
}

fn draw<DB: DrawingBackend, X>(
    root: DrawingArea<DB, Shift>,
    p: &StabilisationPlot,
    x: X,
) -> Result<()>
where
    DB::ErrorType: 'static,
    X: plotters::coord::ranged1d::AsRangedCoord<Value = f64>,
    X::CoordDescType: plotters::coord::ranged1d::ValueFormatter<f64>,
{
    root.fill(&WHITE).map_err(perr)?;
    let root = root.titled(&p.title, (FONT_FAMILY, 22)).map_err(perr)?;
    let omax = p.poles.iter().map(|q| q.order).max().unwrap_or(2) as f64 + 2.0;
    let mut chart = ChartBuilder::on(&root)
        .margin(12)
        .x_label_area_size(50)
        .y_label_area_size(70)
        .build_cartesian_2d(x, 0.0..omax)
        .map_err(perr)?;
    chart
        .configure_mesh()
        .x_desc("frequency [Hz]")
        .y_desc("model order")
        .y_label_formatter(&|v| format!("{v:.0}"))
        .label_style((FONT_FAMILY, 16))
        .draw()
        .map_err(perr)?;
    let (lo, hi) = p.f_range_hz;
    let inside = |f: f64| f >= lo && f <= hi;
    if !p.indicator.is_empty() {
        chart
            .draw_series(LineSeries::new(
                p.indicator
                    .iter()
                    .filter(|(f, _)| inside(*f))
                    .map(|&(f, v)| (f, v.clamp(0.0, 1.0) * (omax - 1.0))),
                RGBColor(120, 120, 120).stroke_width(1),
            ))
            .map_err(perr)?
            .label("mode indicator (sum of |H|, normalised)")
            .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], RGBColor(120, 120, 120)));
    }
    for &f in p.selected_hz.iter().filter(|f| inside(**f)) {
        chart
            .draw_series(LineSeries::new(
                vec![(f, 0.0), (f, omax)],
                RGBColor(0, 0, 0).mix(0.35).stroke_width(1),
            ))
            .map_err(perr)?;
    }
    let red = RGBColor(214, 39, 40);
    let blue = RGBColor(31, 119, 180);
    let green = RGBColor(44, 160, 44);
    let pts = |c: PoleClass| {
        p.poles
            .iter()
            .filter(move |q| q.class == c && inside(q.frequency_hz))
            .map(|q| (q.frequency_hz, q.order as f64))
    };
    chart
        .draw_series(pts(PoleClass::New).map(|c| Circle::new(c, 3, red.stroke_width(1))))
        .map_err(perr)?
        .label("new pole")
        .legend(move |(x, y)| Circle::new((x + 10, y), 3, red.stroke_width(1)));
    chart
        .draw_series(pts(PoleClass::Frequency).map(|c| TriangleMarker::new(c, 4, blue.filled())))
        .map_err(perr)?
        .label("stable in frequency")
        .legend(move |(x, y)| TriangleMarker::new((x + 10, y), 4, blue.filled()));
    chart
        .draw_series(pts(PoleClass::Stable).map(|c| Cross::new(c, 4, green.stroke_width(2))))
        .map_err(perr)?
        .label("stable in frequency and damping")
        .legend(move |(x, y)| Cross::new((x + 10, y), 4, green.stroke_width(2)));
    crate::legend(&mut chart)?;
    root.present().map_err(perr)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn diagram_svg_png_and_refusals() {
        let d = std::env::temp_dir().join(format!("carvib_stab_{}", std::process::id()));
        std::fs::create_dir_all(&d).unwrap();
        let mut poles = Vec::new();
        for o in (4..=20).step_by(2) {
            poles.push(DiagramPole {
                frequency_hz: 3.1,
                order: o,
                class: if o == 4 {
                    PoleClass::New
                } else {
                    PoleClass::Stable
                },
            });
            poles.push(DiagramPole {
                frequency_hz: 1.0 + o as f64 * 0.37,
                order: o,
                class: PoleClass::Frequency,
            });
        }
        let p = StabilisationPlot {
            title: "test side".into(),
            f_range_hz: (0.5, 100.0),
            log_frequency: true,
            poles,
            selected_hz: vec![3.1],
            indicator: vec![(1.0, 0.1), (3.1, 1.0), (10.0, 0.2)],
            width: 900,
            height: 600,
        };
        plot_stabilisation(d.join("s.svg"), &p).unwrap();
        plot_stabilisation(d.join("s.png"), &p).unwrap();
        let svg = std::fs::read_to_string(d.join("s.svg")).unwrap();
        assert!(svg.contains("model order") && svg.contains("stable in frequency and damping"));
        let lin = StabilisationPlot {
            log_frequency: false,
            ..p.clone()
        };
        plot_stabilisation(d.join("l.svg"), &lin).unwrap();
        let bad = StabilisationPlot {
            f_range_hz: (0.0, 100.0),
            ..p.clone()
        };
        assert!(
            plot_stabilisation(d.join("b.svg"), &bad).is_err(),
            "log axis from 0 Hz"
        );
        let empty = StabilisationPlot {
            poles: Vec::new(),
            ..p
        };
        assert!(plot_stabilisation(d.join("e.svg"), &empty).is_err());
        let _ = std::fs::remove_dir_all(&d);
    }
}
