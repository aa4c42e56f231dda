use carvib_plot::*;
use carvib_signal::Complex64;
use std::f64::consts::PI;

fn sdof(label: &str, fnat: f64, zeta: f64) -> Series {
    let f: Vec<f64> = (1..=1000).map(|i| i as f64 * 0.1).collect();
    let v = f
        .iter()
        .map(|&fk| {
            let (w, wn) = (2.0 * PI * fk, 2.0 * PI * fnat);
            -w * w / Complex64::new(wn * wn - w * w, 2.0 * zeta * wn * w)
        })
        .collect();
    let mut s = Series::new(label, f.clone(), v);
    s.coherence = Some(
        f.iter()
            .map(|&fk| 1.0 - 0.5 * (-((fk - fnat) / 2.0).powi(2)).exp())
            .collect(),
    );
    s
}

#[test]
fn writes_svg_and_png() {
    let dir = std::env::temp_dir().join(format!("carvib-plot-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let s = vec![sdof("time domain", 30.0, 0.02), sdof("linear", 31.0, 0.03)];
    let o = PlotOptions {
        title: "FRF front right".into(),
        unit: "(m/s²)/N".into(),
        ..Default::default()
    };
    for ext in ["svg", "png"] {
        let p = dir.join(format!("bode.{ext}"));
        plot_bode(&p, &s, &o).unwrap();
        plot_imag(dir.join(format!("imag.{ext}")), &s, &o).unwrap();
        plot_real(dir.join(format!("real.{ext}")), &s, &o).unwrap();
        plot_magnitude(dir.join(format!("mag.{ext}")), &s, &o).unwrap();
        plot_coherence(
            dir.join(format!("coh.{ext}")),
            &s,
            &PlotOptions {
                f_range_hz: Some((0.0, 100.0)),
                ..o.clone()
            },
        )
        .unwrap();
        assert!(std::fs::metadata(&p).unwrap().len() > 1000);
    }
    let svg = std::fs::read_to_string(dir.join("bode.svg")).unwrap();
    assert!(
        svg.contains("frequency [Hz]")
            && svg.contains("phase [deg]")
            && svg.contains("time domain")
            && svg.contains("(m/s²)/N")
    );
    let png = std::fs::read(dir.join("bode.png")).unwrap();
    assert_eq!(&png[1..4], b"PNG");
    assert!(plot_bode(dir.join("x.pdf"), &s, &o).is_err());
    if std::env::var("CARVIB_KEEP_PLOTS").is_err() {
        std::fs::remove_dir_all(&dir).ok();
    } else {
        eprintln!("plots in {}", dir.display());
    }
}

/// Decodes an 8-bit RGB(A) PNG: (width, height, channels, pixels).
fn read_png(path: &std::path::Path) -> (usize, usize, usize, Vec<u8>) {
    let dec = png::Decoder::new(std::io::BufReader::new(std::fs::File::open(path).unwrap()));
    let mut r = dec.read_info().unwrap();
    let mut buf = vec![0; r.output_buffer_size()];
    let info = r.next_frame(&mut buf).unwrap();
    assert_eq!(info.bit_depth, png::BitDepth::Eight);
    let ch = match info.color_type {
        png::ColorType::Rgb => 3,
        png::ColorType::Rgba => 4,
        c => panic!("unexpected PNG colour type {c:?}"),
    };
    buf.truncate(info.buffer_size());
    (info.width as usize, info.height as usize, ch, buf)
}

/// Dark pixels (all channels < 128) in rows `y0..y1`, columns `x0..x1`.
fn dark_pixels(
    img: &(usize, usize, usize, Vec<u8>),
    (x0, x1): (usize, usize),
    (y0, y1): (usize, usize),
) -> usize {
    let (w, _, ch, px) = img;
    (y0..y1)
        .flat_map(|y| (x0..x1).map(move |x| (y * w + x) * ch))
        .filter(|&i| px[i..i + 3].iter().all(|&c| c < 128))
        .count()
}

/// The bundled font really draws text into PNGs: no system font or fontconfig is involved,
/// and a missing font fails here (plot error, or an empty title band).
#[test]
fn png_text_is_drawn_with_the_bundled_font() {
    let dir = std::env::temp_dir().join(format!("carvib-plot-text-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let s = vec![sdof("time domain", 30.0, 0.02)];
    let titled = PlotOptions {
        title: "Title drawn with the bundled font".into(),
        width: 800,
        height: 600,
        ..Default::default()
    };
    let untitled = PlotOptions {
        title: String::new(),
        ..titled.clone()
    };
    let (a, b) = (dir.join("titled.png"), dir.join("untitled.png"));
    plot_imag(&a, &s, &titled).unwrap();
    plot_imag(&b, &s, &untitled).unwrap();
    let (a, b) = (read_png(&a), read_png(&b));
    assert_eq!((a.0, a.1), (800, 600));
    // The title is centred in the top band (26 px font): black glyph pixels there, and only
    // there when a title is given. The band's outer columns stay white either way.
    let band = ((200, 600), (0, 30));
    let with = dark_pixels(&a, band.0, band.1);
    let without = dark_pixels(&b, band.0, band.1);
    assert!(with > 300, "only {with} dark pixels in the title band");
    assert_eq!(without, 0, "title band not blank without a title");
    assert_eq!(dark_pixels(&a, (0, 150), (0, 30)), 0, "title not centred");
    // Axis text too: the x axis description "frequency [Hz]" under the plot, bottom centre.
    let xdesc = dark_pixels(&b, (300, 500), (570, 600));
    assert!(
        xdesc > 100,
        "only {xdesc} dark pixels where the x axis label is"
    );
    std::fs::remove_dir_all(&dir).ok();
}

/// Fonts can be registered by code that draws with plotters directly (the tyre plots).
#[test]
fn register_fonts_is_idempotent_and_serves_plotters() {
    register_fonts();
    register_fonts();
    use plotters::prelude::*;
    let mut buf = vec![255u8; 200 * 40 * 3];
    {
        let root = BitMapBackend::with_buffer(&mut buf, (200, 40)).into_drawing_area();
        root.draw_text("Hz", &(FONT_FAMILY, 30).into_font().color(&BLACK), (5, 5))
            .unwrap();
        root.present().unwrap();
    }
    assert!(buf.iter().filter(|&&c| c < 128).count() > 100);
}
