//! Welch spectra against scipy.signal (fixtures/gen_welch_scipy.py → fixtures/welch_scipy.json).
use carvib_signal::*;
use serde_json::Value;

fn vecf(v: &Value) -> Vec<f64> {
    v.as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect()
}

fn close(a: &[f64], b: &[f64], scale: f64, tol: f64, what: &str) {
    assert_eq!(a.len(), b.len(), "{what}: length");
    for (i, (x, y)) in a.iter().zip(b).enumerate() {
        assert!(
            (x - y).abs() <= tol * scale,
            "{what}[{i}]: rust {x} scipy {y} (scale {scale})"
        );
    }
}

#[test]
fn welch_csd_coherence_match_scipy() {
    let txt = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/tests/fixtures/welch_scipy.json"
    ))
    .unwrap();
    let d: Value = serde_json::from_str(&txt).unwrap();
    let fs = d["fs"].as_f64().unwrap();
    let x = vecf(&d["x"]);
    let ys: Vec<Vec<f64>> = d["y"].as_array().unwrap().iter().map(vecf).collect();
    let yr: Vec<&[f64]> = ys.iter().map(|v| v.as_slice()).collect();
    for c in d["cases"].as_array().unwrap() {
        let nperseg = c["nperseg"].as_u64().unwrap() as usize;
        let noverlap = c["noverlap"].as_u64().unwrap() as usize;
        let opts = WelchOptions {
            nperseg: Some(nperseg),
            overlap: noverlap as f64 / nperseg as f64 + 1e-12,
            window: serde_json::from_value(c["window"].clone()).unwrap(),
            detrend: serde_json::from_value(c["detrend"].clone()).unwrap(),
            ..Default::default()
        };
        let s = cross_spectra(&x, &yr, fs, &opts).unwrap();
        let tag = format!("{} {nperseg}/{noverlap} {}", c["window"], c["detrend"]);
        assert_eq!(s.noverlap, noverlap, "{tag}");
        close(
            &s.frequency_hz,
            &vecf(&c["f"]),
            1.0,
            1e-12,
            &format!("{tag} f"),
        );
        let pxx = vecf(&c["pxx"]);
        let mx = pxx.iter().cloned().fold(0.0, f64::max);
        close(&s.gxx, &pxx, mx, 1e-10, &format!("{tag} Gxx"));
        for o in 0..ys.len() {
            let pyy = vecf(&c["pyy"][o]);
            let my = pyy.iter().cloned().fold(0.0, f64::max);
            close(&s.gyy[o], &pyy, my, 1e-10, &format!("{tag} Gyy{o}"));
            let re = vecf(&c["pxy_re"][o]);
            let im = vecf(&c["pxy_im"][o]);
            let mxy = re
                .iter()
                .zip(&im)
                .map(|(a, b)| a.hypot(*b))
                .fold(0.0, f64::max);
            let gre: Vec<f64> = s.gxy[o].iter().map(|z| z.re).collect();
            let gim: Vec<f64> = s.gxy[o].iter().map(|z| z.im).collect();
            close(&gre, &re, mxy, 1e-10, &format!("{tag} Re Gxy{o}"));
            close(&gim, &im, mxy, 1e-10, &format!("{tag} Im Gxy{o}"));
            // rectangular window + mean removal leaves DC at round-off level: 0/0 there
            let skip = usize::from(c["window"] == "rectangular" && c["detrend"] == "constant");
            close(
                &s.coherence(o)[skip..],
                &vecf(&c["coh"][o])[skip..],
                1.0,
                1e-8,
                &format!("{tag} coh{o}"),
            );
        }
        // the FrfSet carries the same numbers
        let set = s.to_frf_set(Estimator::H1);
        assert_eq!(set.averages, s.averages);
        assert_eq!(set.channels[0].coherence.as_ref().unwrap(), &s.coherence(0));
    }
}
