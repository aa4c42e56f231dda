use carvib_signal::*;
use std::f64::consts::PI;
fn main() {
    let modes = [(30.0, 0.003), (31.5, 0.003), (44.0, 0.01)];
    let shapes = vec![vec![1.0, 0.8, -0.5, 0.3], vec![0.7, -0.9, 0.4, 1.0], vec![0.5, 0.5, 1.0, -0.8]];
    let f: Vec<f64> = (0..=1750).map(|i| 20.0 + i as f64 * 0.02).collect();
    let frfs: Vec<Vec<Complex64>> = (0..4).map(|o| f.iter().map(|&fk| {
        let w = 2.0*PI*fk; let mut h = Complex64::new(0.0,0.0);
        for (r,&(fr,z)) in modes.iter().enumerate() { let wr=2.0*PI*fr; h += shapes[r][o]*shapes[r][0]/Complex64::new(wr*wr-w*w, 2.0*z*wr*w); }
        -w*w*h }).collect()).collect();
    let refs: Vec<&[Complex64]> = frfs.iter().map(|v| v.as_slice()).collect();
    let opts = ModalFitOptions { f_lo_hz: 25.0, f_hi_hz: 50.0, ..Default::default() };
    for (o, p) in stabilisation_diagram(&f, &refs, &opts).unwrap() {
        println!("order {o}: {:?}", p.iter().map(|m| format!("{:.5}/{:.5}", m.0, m.1)).collect::<Vec<_>>());
    }
}
