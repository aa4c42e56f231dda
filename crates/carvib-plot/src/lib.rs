//! carvib-plot: FRF plots (Bode, imaginary part, real part, coherence) as SVG or PNG.
//!
//! The output format follows the file extension: `.svg` (plotters' SVG backend) or `.png`
//! (bitmap backend). Text uses a bundled font, DejaVu Sans (`fonts/DejaVuSans.ttf`, compiled
//! in), registered with plotters' `ab_glyph` text renderer as family [`FONT_FAMILY`]: no system
//! fonts, fontconfig or freetype are needed to build or to draw. SVG files name the family
//! `sans-serif` and leave the glyphs to the viewer; the layout uses DejaVu Sans' metrics.
//!
//! Every function takes a slice of [`Series`]: one series = one curve; several series are
//! overlaid with a legend (e.g. time-domain vs. linear model, or several channels).

use carvib_signal::{Complex64, FrfChannel, FrfSet};
use plotters::coord::Shift;
use plotters::prelude::*;
use std::path::Path;

mod time;
pub use time::{plot_time, TimePanel};
mod overlay;
pub use overlay::{plot_overlay, tick_label, OverlayKind, OverlayOptions};
mod lines;
pub use lines::{plot_lines, LinePlot};
mod stabilisation;
pub use stabilisation::{plot_stabilisation, DiagramPole, PoleClass, StabilisationPlot};

/// The font family of all text in carvib plots: plotters' "sans-serif", which
/// [`register_fonts`] maps to the bundled DejaVu Sans.
pub const FONT_FAMILY: &str = "sans-serif";

/// DejaVu Sans 2.37 (Bitstream Vera licence + public-domain DejaVu changes: `fonts/LICENSE`).
static DEJAVU_SANS: &[u8] = include_bytes!("../fonts/DejaVuSans.ttf");

/// Registers the bundled DejaVu Sans with plotters as [`FONT_FAMILY`] (all styles fall back
/// to it). Idempotent and cheap after the first call; the plot functions of this crate call
/// it themselves. Code that draws text with plotters directly must call it once before (with
/// plotters' `ab_glyph` text renderer an unregistered family is a `FontUnavailable` error).
pub fn register_fonts() {
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| {
        if plotters::style::register_font(FONT_FAMILY, FontStyle::Normal, DEJAVU_SANS).is_err() {
            panic!("carvib-plot: the bundled fonts/DejaVuSans.ttf is not a valid font");
        }
    });
}

/// Errors of the plot functions.
#[derive(Debug, thiserror::Error)]
pub enum PlotError {
    /// plotters failed to draw or to write the file (its message).
    #[error("plot error: {0}")]
    Drawing(String),
    /// The path's extension is not a format this crate writes.
    #[error("plot error: unsupported file extension of {} (use .svg or .png)", path.display())]
    Extension { path: std::path::PathBuf },
    /// Nothing to draw (`plot` names the plot, empty when it has no title).
    #[error("plot error: {}{why}", if plot.is_empty() { String::new() } else { format!("{plot}: ") })]
    NoData { plot: String, why: &'static str },
    /// A series whose frequency and value lengths differ.
    #[error("plot error: series {series}: frequency and value lengths differ ({frequencies} and {values})")]
    Length {
        series: String,
        frequencies: usize,
        values: usize,
    },
    /// A frequency range that is empty, not finite, or not positive on a log axis.
    #[error("plot error: {plot}: frequency range {lo}..{hi} Hz")]
    Range { plot: String, lo: f64, hi: f64 },
    /// A heat map whose labels do not match its matrix.
    #[error("plot error: heat map {plot}: {row_labels} row and {column_labels} column labels for a {rows}-row matrix (each row as long as the column labels)")]
    Labels {
        plot: String,
        row_labels: usize,
        column_labels: usize,
        rows: usize,
    },
}

impl PlotError {
    fn no_data(plot: &str, why: &'static str) -> PlotError {
        PlotError::NoData {
            plot: plot.to_string(),
            why,
        }
    }
}

pub type Result<T> = std::result::Result<T, PlotError>;

fn perr<E: std::fmt::Display>(e: E) -> PlotError {
    PlotError::Drawing(e.to_string())
}

/// Draws `$draw` (a closure of the drawing area, pasted once per backend so that each
/// gets its own type) on the SVG or the bitmap backend, as `$path`'s extension says.
macro_rules! on_backend {
    ($path:expr, $size:expr, $draw:expr) => {{
        let path: &std::path::Path = $path;
        crate::register_fonts();
        let ext = path
            .extension()
            .and_then(|e| e.to_str())
            .map(|e| e.to_ascii_lowercase());
        match ext.as_deref() {
            Some("svg") => ($draw)(SVGBackend::new(path, $size).into_drawing_area()),
            Some("png") => ($draw)(BitMapBackend::new(path, $size).into_drawing_area()),
            _ => Err(PlotError::Extension {
                path: path.to_path_buf(),
            }),
        }
    }};
}
pub(crate) use on_backend;

/// One curve: complex FRF values (and optionally coherence) over frequency.
#[derive(Debug, Clone, PartialEq)]
pub struct Series {
    /// Legend entry.
    pub label: String,
    pub frequency_hz: Vec<f64>,
    pub values: Vec<Complex64>,
    /// Used by [`plot_coherence`]; series without coherence are skipped there.
    pub coherence: Option<Vec<f64>>,
}

impl Series {
    pub fn new(label: &str, frequency_hz: Vec<f64>, values: Vec<Complex64>) -> Self {
        Series {
            label: label.to_string(),
            frequency_hz,
            values,
            coherence: None,
        }
    }
    /// From an FRF channel; the label is the channel name.
    pub fn from_channel(ch: &FrfChannel) -> Self {
        Series {
            label: ch.name.clone(),
            frequency_hz: ch.frequency_hz.clone(),
            values: ch.values(),
            coherence: ch.coherence.clone(),
        }
    }
    /// Replace the label.
    pub fn with_label(mut self, label: &str) -> Self {
        self.label = label.to_string();
        self
    }
}

/// All channels of a set, labelled `"{prefix}{channel name}"`.
pub fn series_from_set(set: &FrfSet, prefix: &str) -> Vec<Series> {
    set.channels
        .iter()
        .map(|c| Series::from_channel(c).with_label(&format!("{prefix}{}", c.name)))
        .collect()
}

/// Plot options. `Default`: no title, FRF unit "", automatic frequency range, 1200×800 px,
/// magnitude on a log axis spanning at most `mag_decades` = 5 decades below the maximum.
#[derive(Debug, Clone, PartialEq)]
pub struct PlotOptions {
    pub title: String,
    /// Unit of the FRF values, shown in the axis labels (e.g. "(m/s²)/N").
    pub unit: String,
    /// Frequency axis range; `None` = range of the data.
    pub f_range_hz: Option<(f64, f64)>,
    pub width: u32,
    pub height: u32,
    /// Lower limit of the log magnitude axis, in decades below the largest |H| (default 5).
    pub mag_decades: f64,
}

impl Default for PlotOptions {
    fn default() -> Self {
        PlotOptions {
            title: String::new(),
            unit: String::new(),
            f_range_hz: None,
            width: 1200,
            height: 800,
            mag_decades: 5.0,
        }
    }
}

/// Axis numbers: plain decimals (≤ 4 significant digits) for 1e-3 ≤ |v| < 1e5, else `1.0e-4` style.
fn fmt_num(v: f64) -> String {
    if v.abs() < 1e-300 {
        return "0".into();
    }
    short_number(v)
}

/// A non-zero number with at most 4 significant digits for 1e-3 ≤ |v| < 1e5 (trailing zeros
/// dropped), else in `1.0e-4` style: how every axis of this crate prints its ticks.
fn short_number(v: f64) -> String {
    let a = v.abs();
    if (1e-3..1e5).contains(&a) {
        let digits = (3 - a.log10().floor() as i32).max(0) as usize;
        let s = format!("{v:.digits$}");
        if s.contains('.') {
            s.trim_end_matches('0').trim_end_matches('.').to_string()
        } else {
            s
        }
    } else {
        format!("{v:.1e}")
    }
}

fn unit_suffix(u: &str) -> String {
    if u.is_empty() {
        String::new()
    } else {
        format!(" [{u}]")
    }
}

fn f_range(series: &[Series], opts: &PlotOptions) -> Result<(f64, f64)> {
    if let Some(r) = opts.f_range_hz {
        return Ok(r);
    }
    let lo = series
        .iter()
        .flat_map(|s| s.frequency_hz.iter())
        .cloned()
        .fold(f64::INFINITY, f64::min);
    let hi = series
        .iter()
        .flat_map(|s| s.frequency_hz.iter())
        .cloned()
        .fold(f64::NEG_INFINITY, f64::max);
    if !(lo.is_finite() && hi.is_finite()) || hi <= lo {
        return Err(PlotError::no_data("", "no data to plot"));
    }
    Ok((lo, hi))
}

fn in_range<'a>(s: &'a Series, (lo, hi): (f64, f64)) -> impl Iterator<Item = (usize, f64)> + 'a {
    s.frequency_hz
        .iter()
        .cloned()
        .enumerate()
        .filter(move |&(_, f)| f >= lo && f <= hi)
}

fn color(i: usize) -> RGBColor {
    const C: [RGBColor; 10] = [
        RGBColor(31, 119, 180),
        RGBColor(214, 39, 40),
        RGBColor(44, 160, 44),
        RGBColor(255, 127, 14),
        RGBColor(148, 103, 189),
        RGBColor(140, 86, 75),
        RGBColor(227, 119, 194),
        RGBColor(127, 127, 127),
        RGBColor(188, 189, 34),
        RGBColor(23, 190, 207),
    ];
    C[i % C.len()]
}

enum Kind {
    Bode,
    Magnitude,
    Imag,
    Real,
    Coherence,
}

fn render(path: &Path, series: &[Series], opts: &PlotOptions, kind: Kind) -> Result<()> {
    if series.is_empty() {
        return Err(PlotError::no_data("", "no series"));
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
    on_backend!(path, (opts.width, opts.height), |root| draw(
        root, series, opts, kind
    ))
}

fn draw<DB: DrawingBackend>(
    root: DrawingArea<DB, Shift>,
    series: &[Series],
    opts: &PlotOptions,
    kind: Kind,
) -> Result<()>
where
    DB::ErrorType: 'static,
{
    root.fill(&WHITE).map_err(perr)?;
    let root = if opts.title.is_empty() {
        root
    } else {
        root.titled(&opts.title, (FONT_FAMILY, 26)).map_err(perr)?
    };
    let fr = f_range(series, opts)?;
    let unit = unit_suffix(&opts.unit);
    match kind {
        Kind::Bode => {
            let (top, bottom) = root.split_vertically((opts.height as f64 * 0.6) as u32);
            magnitude_panel(&top, series, opts, fr, &unit, false)?;
            phase_panel(&bottom, series, fr)?;
        }
        Kind::Magnitude => magnitude_panel(&root, series, opts, fr, &unit, true)?,
        Kind::Imag => linear_panel(&root, series, fr, &format!("Im(H){unit}"), |c| c.im)?,
        Kind::Real => linear_panel(&root, series, fr, &format!("Re(H){unit}"), |c| c.re)?,
        Kind::Coherence => coherence_panel(&root, series, fr)?,
    }
    root.present().map_err(perr)?;
    Ok(())
}

/// The legend of every carvib plot: series labels upper right, 16 px, on translucent
/// white with a black border. Plots drawn with plotters outside this crate call it too,
/// so all legends look alike.
pub fn legend<'a, DB: DrawingBackend + 'a, CT: CoordTranslate>(
    chart: &mut ChartContext<'a, DB, CT>,
) -> Result<()>
where
    DB::ErrorType: 'static,
{
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .position(SeriesLabelPosition::UpperRight)
        .label_font((FONT_FAMILY, 16))
        .draw()
        .map_err(perr)
}

/// A curve through `points` in `style`, labelled `label` in the legend (a short line of the
/// same style).
fn curve<'a, DB: DrawingBackend + 'a, CT: CoordTranslate<From = (f64, f64)>>(
    chart: &mut ChartContext<'a, DB, CT>,
    points: impl IntoIterator<Item = (f64, f64)>,
    style: ShapeStyle,
    label: impl Into<String>,
) -> Result<()>
where
    DB::ErrorType: 'static,
{
    chart
        .draw_series(LineSeries::new(points, style))
        .map_err(perr)?
        .label(label)
        .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], style));
    Ok(())
}

/// Each series' curve (`points`; `None`: the series has none, its colour is skipped) in the
/// series colours, each with its legend entry.
fn curves<'a, 's, DB: DrawingBackend + 'a, CT: CoordTranslate<From = (f64, f64)>, P>(
    chart: &mut ChartContext<'a, DB, CT>,
    series: &'s [Series],
    points: impl Fn(&'s Series) -> Option<P>,
) -> Result<()>
where
    DB::ErrorType: 'static,
    P: IntoIterator<Item = (f64, f64)>,
{
    for (k, s) in series.iter().enumerate() {
        if let Some(p) = points(s) {
            curve(chart, p, color(k).stroke_width(2), s.label.clone())?;
        }
    }
    Ok(())
}

/// The phase [deg] of `points` as line segments, broken where it jumps by more than 180°
/// (a wrap at ±180°, not a change of the response).
fn phase_segments(points: impl Iterator<Item = (f64, Complex64)>) -> Vec<Vec<(f64, f64)>> {
    let mut seg: Vec<(f64, f64)> = Vec::new();
    let mut segments = Vec::new();
    for (f, v) in points {
        let p = v.im.atan2(v.re).to_degrees();
        if seg.last().is_some_and(|&(_, q)| (p - q).abs() > 180.0) {
            segments.push(std::mem::take(&mut seg));
        }
        seg.push((f, p));
    }
    segments.push(seg);
    segments
}

fn magnitude_panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    series: &[Series],
    opts: &PlotOptions,
    fr: (f64, f64),
    unit: &str,
    with_x_label: bool,
) -> Result<()>
where
    DB::ErrorType: 'static,
{
    let mags: Vec<f64> = series
        .iter()
        .flat_map(|s| in_range(s, fr).map(move |(i, _)| s.values[i].norm()))
        .collect();
    let max = mags.iter().cloned().fold(0.0, f64::max);
    if !(max > 0.0) {
        return Err(PlotError::no_data("", "all magnitudes are zero"));
    }
    let floor = max * 10f64.powf(-opts.mag_decades);
    let min = mags
        .into_iter()
        .filter(|m| *m > 0.0)
        .fold(f64::INFINITY, f64::min)
        .max(floor);
    let mut chart = ChartBuilder::on(area)
        .margin(12)
        .x_label_area_size(if with_x_label { 50 } else { 30 })
        .y_label_area_size(90)
        .build_cartesian_2d(fr.0..fr.1, (min * 0.8..max * 1.25).log_scale())
        .map_err(perr)?;
    let mut mesh = chart.configure_mesh();
    mesh.y_desc(format!("|H|{unit}"))
        .y_label_formatter(&|v| fmt_num(*v))
        .label_style((FONT_FAMILY, 16));
    if with_x_label {
        mesh.x_desc("frequency [Hz]");
    }
    mesh.draw().map_err(perr)?;
    curves(&mut chart, series, |s| {
        Some(in_range(s, fr).map(|(i, f)| (f, s.values[i].norm().max(min * 0.8))))
    })?;
    legend(&mut chart)
}

fn phase_panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    series: &[Series],
    fr: (f64, f64),
) -> Result<()>
where
    DB::ErrorType: 'static,
{
    let mut chart = ChartBuilder::on(area)
        .margin(12)
        .x_label_area_size(50)
        .y_label_area_size(90)
        .build_cartesian_2d(fr.0..fr.1, -180.0..180.0)
        .map_err(perr)?;
    chart
        .configure_mesh()
        .x_desc("frequency [Hz]")
        .y_desc("phase [deg]")
        .y_labels(9)
        .label_style((FONT_FAMILY, 16))
        .draw()
        .map_err(perr)?;
    for (k, s) in series.iter().enumerate() {
        let c = color(k);
        for sg in phase_segments(in_range(s, fr).map(|(i, f)| (f, s.values[i]))) {
            chart
                .draw_series(LineSeries::new(sg, c.stroke_width(2)))
                .map_err(perr)?;
        }
    }
    Ok(())
}

fn linear_panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    series: &[Series],
    fr: (f64, f64),
    ydesc: &str,
    part: fn(&Complex64) -> f64,
) -> Result<()>
where
    DB::ErrorType: 'static,
{
    let vals: Vec<f64> = series
        .iter()
        .flat_map(|s| in_range(s, fr).map(move |(i, _)| part(&s.values[i])))
        .collect();
    let lo = vals.iter().cloned().fold(0.0, f64::min);
    let hi = vals.iter().cloned().fold(0.0, f64::max);
    let pad = 0.05 * (hi - lo).max(1e-300);
    let mut chart = ChartBuilder::on(area)
        .margin(12)
        .x_label_area_size(50)
        .y_label_area_size(90)
        .build_cartesian_2d(fr.0..fr.1, (lo - pad)..(hi + pad))
        .map_err(perr)?;
    chart
        .configure_mesh()
        .x_desc("frequency [Hz]")
        .y_desc(ydesc)
        .y_label_formatter(&|v| fmt_num(*v))
        .label_style((FONT_FAMILY, 16))
        .draw()
        .map_err(perr)?;
    chart
        .draw_series(LineSeries::new(
            vec![(fr.0, 0.0), (fr.1, 0.0)],
            BLACK.mix(0.5),
        ))
        .map_err(perr)?;
    curves(&mut chart, series, |s| {
        Some(in_range(s, fr).map(|(i, f)| (f, part(&s.values[i]))))
    })?;
    legend(&mut chart)
}

fn coherence_panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    series: &[Series],
    fr: (f64, f64),
) -> Result<()>
where
    DB::ErrorType: 'static,
{
    if series.iter().all(|s| s.coherence.is_none()) {
        return Err(PlotError::no_data("", "no series has coherence"));
    }
    let mut chart = ChartBuilder::on(area)
        .margin(12)
        .x_label_area_size(50)
        .y_label_area_size(70)
        .build_cartesian_2d(fr.0..fr.1, 0.0..1.05)
        .map_err(perr)?;
    chart
        .configure_mesh()
        .x_desc("frequency [Hz]")
        .y_desc("coherence [-]")
        .label_style((FONT_FAMILY, 16))
        .draw()
        .map_err(perr)?;
    curves(&mut chart, series, |s| {
        let coh = s.coherence.as_ref()?;
        Some(in_range(s, fr).map(|(i, f)| (f, coh[i])))
    })?;
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .position(SeriesLabelPosition::LowerRight)
        .label_font((FONT_FAMILY, 16))
        .draw()
        .map_err(perr)
}

/// Bode plot: |H| on a log axis (top, 60 %) and phase in degrees (bottom), series overlaid.
pub fn plot_bode(path: impl AsRef<Path>, series: &[Series], opts: &PlotOptions) -> Result<()> {
    render(path.as_ref(), series, opts, Kind::Bode)
}

/// |H| on a log axis only.
pub fn plot_magnitude(path: impl AsRef<Path>, series: &[Series], opts: &PlotOptions) -> Result<()> {
    render(path.as_ref(), series, opts, Kind::Magnitude)
}

/// Imaginary part of H on a linear axis (sign shows in-/out-of-phase motion at resonances).
pub fn plot_imag(path: impl AsRef<Path>, series: &[Series], opts: &PlotOptions) -> Result<()> {
    render(path.as_ref(), series, opts, Kind::Imag)
}

/// Real part of H on a linear axis.
pub fn plot_real(path: impl AsRef<Path>, series: &[Series], opts: &PlotOptions) -> Result<()> {
    render(path.as_ref(), series, opts, Kind::Real)
}

/// Coherence (0..1) of the series that carry one.
pub fn plot_coherence(path: impl AsRef<Path>, series: &[Series], opts: &PlotOptions) -> Result<()> {
    render(path.as_ref(), series, opts, Kind::Coherence)
}

/// A labelled matrix drawn as coloured cells with the value printed in each (MAC matrices,
/// sensitivity tables). `values[i][j]`: row i, column j; NaN cells stay blank.
#[derive(Debug, Clone, PartialEq)]
pub struct Heatmap {
    pub title: String,
    pub row_labels: Vec<String>,
    pub col_labels: Vec<String>,
    /// Axis captions (e.g. "test mode", "model mode").
    pub row_caption: String,
    pub col_caption: String,
    pub values: Vec<Vec<f64>>,
    /// Colour scale: `[lo, hi]`; with `lo < 0 < hi` a diverging red–white–blue scale
    /// (signed sensitivities), else white → dark blue.
    pub range: [f64; 2],
    /// Digits printed in the cells.
    pub decimals: usize,
}

/// Draws a [`Heatmap`] to `.svg` or `.png` (the extension decides), sized to its cells.
pub fn plot_heatmap(path: impl AsRef<Path>, h: &Heatmap) -> Result<()> {
    let path = path.as_ref();
    let (nr, nc) = (h.row_labels.len(), h.col_labels.len());
    if nr == 0 || nc == 0 || h.values.len() != nr || h.values.iter().any(|r| r.len() != nc) {
        return Err(PlotError::Labels {
            plot: h.title.clone(),
            row_labels: nr,
            column_labels: nc,
            rows: h.values.len(),
        });
    }
    if !(h.range[0] < h.range[1]) {
        return Err(PlotError::no_data(
            &format!("heat map {}", h.title),
            "empty colour range",
        ));
    }
    let cell = 52i32;
    let left = 12
        + 7 * h
            .row_labels
            .iter()
            .map(|s| s.chars().count())
            .max()
            .unwrap_or(4) as i32;
    let top = 40
        + (6.0
            * h.col_labels
                .iter()
                .map(|s| s.chars().count())
                .max()
                .unwrap_or(4) as f64) as i32;
    let size = (
        (left + cell * nc as i32 + 20).max(360) as u32,
        (top + cell * nr as i32 + 30) as u32,
    );
    on_backend!(path, size, |root| draw_heatmap(root, h, left, top, cell))
}

fn heat_color(h: &Heatmap, v: f64) -> RGBColor {
    let [lo, hi] = h.range;
    let mix = |a: (f64, f64, f64), b: (f64, f64, f64), t: f64| {
        let t = t.clamp(0.0, 1.0);
        RGBColor(
            (a.0 + (b.0 - a.0) * t).round() as u8,
            (a.1 + (b.1 - a.1) * t).round() as u8,
            (a.2 + (b.2 - a.2) * t).round() as u8,
        )
    };
    let white = (255.0, 255.0, 255.0);
    let blue = (8.0, 48.0, 107.0);
    let red = (165.0, 15.0, 21.0);
    if lo < 0.0 && hi > 0.0 {
        if v >= 0.0 {
            mix(white, blue, v / hi)
        } else {
            mix(white, red, v / lo)
        }
    } else {
        mix(white, blue, (v - lo) / (hi - lo))
    }
}

fn draw_heatmap<DB: DrawingBackend>(
    root: DrawingArea<DB, Shift>,
    h: &Heatmap,
    left: i32,
    top: i32,
    cell: i32,
) -> Result<()> {
    root.fill(&WHITE).map_err(perr)?;
    let font = |s: f64| (FONT_FAMILY, s).into_font();
    root.draw(&Text::new(h.title.clone(), (10, 8), font(16.0)))
        .map_err(perr)?;
    let small = font(11.0);
    let (nr, nc) = (h.row_labels.len() as i32, h.col_labels.len() as i32);
    for (j, l) in h.col_labels.iter().enumerate() {
        let x = left + cell * j as i32 + cell / 2;
        let style = small
            .clone()
            .transform(FontTransform::Rotate270)
            .color(&BLACK);
        root.draw(&Text::new(l.clone(), (x - 6, top - 6), style))
            .map_err(perr)?;
    }
    if !h.col_caption.is_empty() {
        root.draw(&Text::new(h.col_caption.clone(), (left, 26), small.clone()))
            .map_err(perr)?;
    }
    if !h.row_caption.is_empty() {
        root.draw(&Text::new(
            h.row_caption.clone(),
            (8, top + cell * nr + 8),
            small.clone(),
        ))
        .map_err(perr)?;
    }
    for (i, l) in h.row_labels.iter().enumerate() {
        let y = top + cell * i as i32 + cell / 2 - 6;
        root.draw(&Text::new(l.clone(), (8, y), small.clone()))
            .map_err(perr)?;
        for j in 0..nc as usize {
            let v = h.values[i][j];
            let (x0, y0) = (left + cell * j as i32, top + cell * i as i32);
            let fill = if v.is_finite() {
                heat_color(h, v)
            } else {
                WHITE
            };
            root.draw(&Rectangle::new(
                [(x0, y0), (x0 + cell, y0 + cell)],
                fill.filled(),
            ))
            .map_err(perr)?;
            root.draw(&Rectangle::new(
                [(x0, y0), (x0 + cell, y0 + cell)],
                RGBColor(136, 136, 136).stroke_width(1),
            ))
            .map_err(perr)?;
            if v.is_finite() {
                let dark = fill.0 as u32 + fill.1 as u32 + fill.2 as u32 <= 3 * 128;
                let txt = format!("{v:.*}", h.decimals);
                let style = small.clone().color(if dark { &WHITE } else { &BLACK });
                let w = 6 * txt.chars().count() as i32;
                root.draw(&Text::new(
                    txt,
                    (x0 + (cell - w) / 2, y0 + cell / 2 - 6),
                    style,
                ))
                .map_err(perr)?;
            }
        }
    }
    root.present().map_err(perr)
}

#[cfg(test)]
mod heatmap_tests {
    use super::*;

    #[test]
    fn heatmap_svg_and_png() {
        let d = std::env::temp_dir().join(format!("carvib_heatmap_{}", std::process::id()));
        std::fs::create_dir_all(&d).unwrap();
        let h = Heatmap {
            title: "MAC".into(),
            row_labels: vec!["test 2.56 Hz".into(), "test 3.10 Hz".into()],
            col_labels: vec!["2.59 Hz".into(), "3.19 Hz".into(), "3.43 Hz".into()],
            row_caption: "test".into(),
            col_caption: "model".into(),
            values: vec![vec![1.0, 0.1, f64::NAN], vec![0.05, 0.99, 0.3]],
            range: [0.0, 1.0],
            decimals: 2,
        };
        plot_heatmap(d.join("h.svg"), &h).unwrap();
        plot_heatmap(d.join("h.png"), &h).unwrap();
        let svg = std::fs::read_to_string(d.join("h.svg")).unwrap();
        assert!(svg.contains("0.99") && svg.contains("3.43 Hz"));
        let png = std::fs::read(d.join("h.png")).unwrap();
        assert_eq!(&png[1..4], b"PNG");
        // Diverging scale: negative red, positive blue.
        let s = Heatmap {
            range: [-1.0, 1.0],
            ..h.clone()
        };
        assert!(heat_color(&s, -1.0).0 > heat_color(&s, -1.0).2);
        assert!(heat_color(&s, 1.0).2 > heat_color(&s, 1.0).0);
        let bad = Heatmap {
            values: vec![vec![1.0]],
            ..h
        };
        assert!(plot_heatmap(d.join("x.svg"), &bad).is_err());
        let _ = std::fs::remove_dir_all(&d);
    }
}
