//! Test-vs-model overlay plots of `carvib compare`: magnitude + phase or the imaginary part,
//! on a logarithmic or linear frequency axis, with vertical markers at the paired modes.
use crate::{on_backend, perr, PlotError, Result, Series, FONT_FAMILY};
use carvib_signal::Complex64;
use plotters::coord::ranged1d::{AsRangedCoord, ValueFormatter};
use plotters::coord::Shift;
use plotters::prelude::*;
use std::path::Path;

/// What an overlay shows.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum OverlayKind {
    /// |H| (log) over phase.
    Bode,
    /// Im(H), linear.
    Imag,
}

/// Options of [`plot_overlay`].
#[derive(Debug, Clone, PartialEq)]
pub struct OverlayOptions {
    pub title: String,
    /// Unit of the values as the reader's file has it (e.g. "g/N").
    pub unit: String,
    pub log_frequency: bool,
    /// Vertical markers: (frequency, label), e.g. (3.10, "2").
    pub markers: Vec<(f64, String)>,
    pub width: u32,
    pub height: u32,
}

impl Default for OverlayOptions {
    fn default() -> Self {
        OverlayOptions {
            title: String::new(),
            unit: String::new(),
            log_frequency: true,
            markers: Vec::new(),
            width: 1200,
            height: 800,
        }
    }
}

/// A tick value printed cleanly: values within 1e-9 of the axis span of zero print "0"
/// (not `1.4e-17`), others with at most 4 significant digits or in `1.0e-4` style.
pub fn tick_label(v: f64, span: f64) -> String {
    if v.abs() <= 1e-9 * span.abs() || v == 0.0 {
        return "0".into();
    }
    crate::short_number(v)
}

/// Draws test and model (or any) series overlaid to `.svg` / `.png`.
pub fn plot_overlay(
    path: impl AsRef<Path>,
    series: &[Series],
    kind: OverlayKind,
    o: &OverlayOptions,
) -> Result<()> {
    let path = path.as_ref();
    let pos = |f: &f64| !o.log_frequency || *f > 0.0;
    let lo = series
        .iter()
        .flat_map(|s| s.frequency_hz.iter().filter(|f| pos(f)))
        .cloned()
        .fold(f64::INFINITY, f64::min);
    let hi = series
        .iter()
        .flat_map(|s| s.frequency_hz.iter())
        .cloned()
        .fold(f64::NEG_INFINITY, f64::max);
    if !(lo.is_finite() && hi.is_finite() && hi > lo) {
        return Err(PlotError::Range {
            plot: o.title.clone(),
            lo,
            hi,
        });
    }
    for s in series {
        if s.frequency_hz.len() != s.values.len() {
            return Err(PlotError::Length {
                series: s.label.clone(),
                frequencies: s.frequency_hz.len(),
                values: s.values.len(),
            });
        }
    }
    let unit = if o.unit.is_empty() {
        String::new()
    } else {
        format!(" [{}]", o.unit)
    };
    on_backend!(path, (o.width, o.height), |root| {
        let (fr, unit) = ((lo, hi), unit.as_str());
        if o.log_frequency {
            let x = || (lo..hi).log_scale();
            Overlay {
                series,
                o,
                fr,
                unit,
                x,
            }
            .draw(root, kind)
        } else {
            let x = || lo..hi;
            Overlay {
                series,
                o,
                fr,
                unit,
                x,
            }
            .draw(root, kind)
        }
    })
}

fn color(i: usize) -> RGBColor {
    [
        RGBColor(31, 119, 180),
        RGBColor(214, 39, 40),
        RGBColor(44, 160, 44),
    ][i % 3]
}

/// The points of `s` inside the frequency band.
fn in_band<'s>(
    s: &'s Series,
    inside: &'s impl Fn(f64) -> bool,
) -> impl Iterator<Item = (f64, Complex64)> + 's {
    s.frequency_hz
        .iter()
        .zip(&s.values)
        .filter(|(f, _)| inside(**f))
        .map(|(&f, &v)| (f, v))
}

/// Vertical mode markers from `y.0` to `y.1`, labelled at `label_y`.
fn draw_markers<'a, DB: DrawingBackend + 'a, CT: CoordTranslate<From = (f64, f64)>>(
    c: &mut ChartContext<'a, DB, CT>,
    o: &OverlayOptions,
    inside: impl Fn(f64) -> bool,
    y: (f64, f64),
    label_y: f64,
) -> Result<()>
where
    DB::ErrorType: 'static,
{
    for (f, l) in o.markers.iter().filter(|(f, _)| inside(*f)) {
        c.draw_series(LineSeries::new(
            vec![(*f, y.0), (*f, y.1)],
            BLACK.mix(0.3).stroke_width(1),
        ))
        .map_err(perr)?;
        c.draw_series(std::iter::once(Text::new(
            l.clone(),
            (*f, label_y),
            (FONT_FAMILY, 13).into_font(),
        )))
        .map_err(perr)?;
    }
    Ok(())
}

/// One labelled curve per series, `value` of each point inside the band, and the legend.
fn draw_curves<'a, DB: DrawingBackend + 'a, CT: CoordTranslate<From = (f64, f64)>>(
    c: &mut ChartContext<'a, DB, CT>,
    series: &[Series],
    inside: &impl Fn(f64) -> bool,
    value: impl Fn(Complex64) -> f64,
) -> Result<()>
where
    DB::ErrorType: 'static,
{
    for (k, s) in series.iter().enumerate() {
        crate::curve(
            c,
            in_band(s, inside).map(|(f, v)| (f, value(v))),
            color(k).stroke_width(2),
            s.label.clone(),
        )?;
    }
    crate::legend(c)
}

/// The finite values `value` of all points inside the band.
fn values_in_band(
    series: &[Series],
    inside: &impl Fn(f64) -> bool,
    value: impl Fn(Complex64) -> f64,
) -> Vec<f64> {
    series
        .iter()
        .flat_map(|s| in_band(s, inside).map(|(_, v)| value(v)))
        .filter(|v| v.is_finite())
        .collect()
}

/// What both overlay kinds are drawn from: the series, the options, the frequency band and
/// its axis (`x`: log or linear, a type of its own each).
struct Overlay<'a, F> {
    series: &'a [Series],
    o: &'a OverlayOptions,
    fr: (f64, f64),
    /// ` [unit]`, or empty.
    unit: &'a str,
    x: F,
}

impl<X, F> Overlay<'_, F>
where
    F: Fn() -> X,
    X: AsRangedCoord<Value = f64>,
    X::CoordDescType: ValueFormatter<f64>,
{
    fn draw<DB: DrawingBackend>(
        &self,
        root: DrawingArea<DB, Shift>,
        kind: OverlayKind,
    ) -> Result<()>
    where
        DB::ErrorType: 'static,
    {
        let o = self.o;
        root.fill(&WHITE).map_err(perr)?;
        let root = if o.title.is_empty() {
            root
        } else {
            root.titled(&o.title, (FONT_FAMILY, 24)).map_err(perr)?
        };
        match kind {
            OverlayKind::Bode => self.bode(&root)?,
            OverlayKind::Imag => self.imag(&root)?,
        }
        root.present().map_err(perr)
    }

    /// |H| on a log axis over the phase.
    fn bode<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<()>
    where
        DB::ErrorType: 'static,
    {
        let Overlay {
            series,
            o,
            fr,
            unit,
            x,
        } = self;
        let fr = *fr;
        let inside = |f: f64| f >= fr.0 && f <= fr.1;
        let (top, bottom) = root.split_vertically((o.height as f64 * 0.6) as u32);
        let mags: Vec<f64> = values_in_band(series, &inside, |c| c.norm())
            .into_iter()
            .filter(|m| *m > 0.0)
            .collect();
        let max = mags.iter().cloned().fold(0.0, f64::max);
        if !(max > 0.0) {
            return Err(PlotError::NoData {
                plot: o.title.clone(),
                why: "all magnitudes are zero",
            });
        }
        let min = mags
            .iter()
            .cloned()
            .fold(f64::INFINITY, f64::min)
            .max(max * 1e-5);
        let mut c = ChartBuilder::on(&top)
            .margin(12)
            .x_label_area_size(30)
            .y_label_area_size(90)
            .build_cartesian_2d(x(), (min * 0.8..max * 1.25).log_scale())
            .map_err(perr)?;
        c.configure_mesh()
            .y_desc(format!("|H|{unit}"))
            .y_label_formatter(&|v| tick_label(*v, max))
            .label_style((FONT_FAMILY, 16))
            .draw()
            .map_err(perr)?;
        draw_markers(&mut c, o, inside, (min * 0.8, max * 1.25), max * 1.1)?;
        draw_curves(&mut c, series, &inside, |v| v.norm().max(min * 0.8))?;
        let mut p = ChartBuilder::on(&bottom)
            .margin(12)
            .x_label_area_size(50)
            .y_label_area_size(90)
            .build_cartesian_2d(x(), -180.0..180.0)
            .map_err(perr)?;
        p.configure_mesh()
            .x_desc("frequency [Hz]")
            .y_desc("phase [deg]")
            .y_labels(9)
            .y_label_formatter(&|v| tick_label(*v, 360.0))
            .label_style((FONT_FAMILY, 16))
            .draw()
            .map_err(perr)?;
        for (k, s) in series.iter().enumerate() {
            let col = color(k);
            for sg in crate::phase_segments(in_band(s, &inside)) {
                p.draw_series(LineSeries::new(sg, col.stroke_width(2)))
                    .map_err(perr)?;
            }
        }
        Ok(())
    }

    /// Im(H) on a linear axis with the zero line.
    fn imag<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<()>
    where
        DB::ErrorType: 'static,
    {
        let Overlay {
            series,
            o,
            fr,
            unit,
            x,
        } = self;
        let fr = *fr;
        let inside = |f: f64| f >= fr.0 && f <= fr.1;
        let vals = values_in_band(series, &inside, |c| c.im);
        let lo = vals.iter().cloned().fold(0.0, f64::min);
        let hi = vals.iter().cloned().fold(0.0, f64::max);
        let span = (hi - lo).max(1e-300);
        let pad = 0.08 * span;
        let mut c = ChartBuilder::on(root)
            .margin(12)
            .x_label_area_size(50)
            .y_label_area_size(90)
            .build_cartesian_2d(x(), (lo - pad)..(hi + pad))
            .map_err(perr)?;
        c.configure_mesh()
            .x_desc("frequency [Hz]")
            .y_desc(format!("Im(H){unit}"))
            .y_label_formatter(&|v| tick_label(*v, span))
            .label_style((FONT_FAMILY, 16))
            .draw()
            .map_err(perr)?;
        c.draw_series(LineSeries::new(
            vec![(fr.0, 0.0), (fr.1, 0.0)],
            BLACK.mix(0.5),
        ))
        .map_err(perr)?;
        draw_markers(&mut c, o, inside, (lo - pad, hi + pad), hi + 0.5 * pad)?;
        draw_curves(&mut c, series, &inside, |v| v.im)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use carvib_signal::Complex64;

    #[test]
    fn clean_ticks() {
        assert_eq!(tick_label(1.4e-17, 2.0), "0");
        assert_eq!(tick_label(0.25, 2.0), "0.25");
        assert_eq!(tick_label(-1.5e-6, 1e-5), "-1.5e-6");
    }

    #[test]
    fn overlay_log_and_linear_with_markers() {
        let d = std::env::temp_dir().join(format!("carvib_overlay_{}", std::process::id()));
        std::fs::create_dir_all(&d).unwrap();
        let f: Vec<f64> = (0..=800).map(|k| k as f64 * 0.125).collect();
        let h: Vec<Complex64> = f
            .iter()
            .map(|&x| Complex64::new(1.0, 0.0) / Complex64::new(9.0 - x * x / 10.0, 0.2 * x))
            .collect();
        let s = vec![
            Series::new("test", f.clone(), h.clone()),
            Series::new("model", f.clone(), h.iter().map(|c| c * 1.1).collect()),
        ];
        let o = OverlayOptions {
            title: "hub_fr".into(),
            unit: "g/N".into(),
            markers: vec![(9.49, "1".into())],
            ..Default::default()
        };
        for (n, k) in [("b.svg", OverlayKind::Bode), ("i.png", OverlayKind::Imag)] {
            plot_overlay(d.join(n), &s, k, &o).unwrap();
        }
        let svg = std::fs::read_to_string(d.join("b.svg")).unwrap();
        assert!(svg.contains("g/N") && svg.contains("frequency [Hz]"));
        let lin = OverlayOptions {
            log_frequency: false,
            ..o
        };
        plot_overlay(d.join("l.svg"), &s, OverlayKind::Imag, &lin).unwrap();
        let one = vec![Series::new("x", vec![1.0], vec![Complex64::new(1.0, 0.0)])];
        assert!(plot_overlay(d.join("x.svg"), &one, OverlayKind::Bode, &lin).is_err());
        let _ = std::fs::remove_dir_all(&d);
    }
}
