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
