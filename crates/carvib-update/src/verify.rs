//! `carvib update --verify`: the FRF targets against the updated scenario's time-domain
//! FRFs (the run itself is the caller's: this crate does not run rigs). Per target channel
//! the RMS of the dB difference on the target's lines in band, and a Bode overlay.
use crate::{Error, FrfTarget, Result};
use carvib_signal::{FrfChannel, FrfSet};
use std::path::{Path, PathBuf};

/// The comparison of one target channel with the run.
#[derive(Debug, Clone, PartialEq)]
pub enum VerifiedChannel {
    /// The run has no channel of this name (nothing compared, no plot).
    NotInRun { channel: String },
    /// Compared: `rms_db` on `lines` target lines (`None` where no target line in band
    /// falls inside the run's frequency range with both magnitudes > 0), and the overlay.
    Compared {
        channel: String,
        rms_db: Option<f64>,
        lines: usize,
        plot: PathBuf,
    },
}

/// RMS of `20 log10(|run| / |target|)` over the target's lines in `band` [Hz], the run's
/// magnitude interpolated linearly between its lines; lines outside the run's range or
/// with a zero magnitude are left out. Returns the RMS (`None` on no line) and the count.
pub fn rms_db_difference(
    target: &FrfChannel,
    run: &FrfChannel,
    band: (f64, f64),
) -> (Option<f64>, usize) {
    let mag = |c: &FrfChannel, q: usize| c.re[q].hypot(c.im[q]);
    let f = &run.frequency_hz;
    let mut sq = 0.0;
    let mut k = 0;
    for (i, &fi) in target.frequency_hz.iter().enumerate() {
        if fi < band.0 || fi > band.1 {
            continue;
        }
        let j = f.partition_point(|&x| x < fi);
        if j == 0 || j >= f.len() {
            continue;
        }
        let w = (fi - f[j - 1]) / (f[j] - f[j - 1]);
        let ms = mag(run, j - 1) * (1.0 - w) + mag(run, j) * w;
        let mt = mag(target, i);
        if ms > 0.0 && mt > 0.0 {
            sq += (20.0 * (ms / mt).log10()).powi(2);
            k += 1;
        }
    }
    ((k > 0).then(|| (sq / k as f64).sqrt()), k)
}

/// Every FRF target's channels against `run` (the updated scenario's FRFs): the RMS dB
/// difference and a Bode overlay `verify_<channel>.png` written into `dir`.
pub fn verify_frfs(
    targets: &[FrfTarget],
    run: &FrfSet,
    dir: &Path,
) -> Result<Vec<VerifiedChannel>> {
    let mut out = Vec::new();
    for t in targets {
        for c in &t.measured.channels {
            let Some(s) = run.channels.iter().find(|s| s.name == c.name) else {
                out.push(VerifiedChannel::NotInRun {
                    channel: c.name.clone(),
                });
                continue;
            };
            let (rms_db, lines) = rms_db_difference(c, s, t.band);
            let plot = dir.join(format!("verify_{}.png", c.name));
            carvib_plot::plot_bode(
                &plot,
                &[
                    carvib_plot::Series::from_channel(c).with_label("target"),
                    carvib_plot::Series::from_channel(s)
                        .with_label("updated model, time domain (carvib run)"),
                ],
                &carvib_plot::PlotOptions {
                    title: format!("{}: target against the updated model", c.name),
                    unit: c.unit.clone(),
                    f_range_hz: Some(t.band),
                    ..Default::default()
                },
            )
            .map_err(|e| Error::Plot { why: e.to_string() })?;
            out.push(VerifiedChannel::Compared {
                channel: c.name.clone(),
                rms_db,
                lines,
                plot,
            });
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn channel(f: &[f64], mag: impl Fn(f64) -> f64) -> FrfChannel {
        // magnitude split over re and im: the difference is of |H|, not of Re H
        let h: Vec<_> = f
            .iter()
            .map(|&x| carvib_signal::Complex64::new(0.6 * mag(x), 0.8 * mag(x)))
            .collect();
        FrfChannel::from_complex("a", "1", f.to_vec(), &h)
    }

    #[test]
    fn a_factor_two_is_6_02_db_on_every_line_in_band() {
        let f: Vec<f64> = (1..=20).map(|i| i as f64).collect();
        let target = channel(&f, |_| 1.0);
        let run = channel(&f, |_| 2.0);
        let (rms, k) = rms_db_difference(&target, &run, (5.0, 10.0));
        // lines 5..=10 Hz, all inside the run's range
        assert_eq!(k, 6);
        assert!((rms.unwrap() - 20.0 * 2f64.log10()).abs() < 1e-12);
    }

    #[test]
    fn the_run_is_interpolated_between_its_lines() {
        // run |H| = f on whole hertz, target lines at half hertz with |H| = f: linear
        // interpolation of a linear magnitude is exact, so the difference is zero
        let fr: Vec<f64> = (1..=10).map(|i| i as f64).collect();
        let ft: Vec<f64> = (1..9).map(|i| i as f64 + 0.5).collect();
        let (rms, k) = rms_db_difference(&channel(&ft, |x| x), &channel(&fr, |x| x), (0.0, 100.0));
        assert_eq!(k, 8);
        assert!(rms.unwrap().abs() < 1e-12);
    }

    #[test]
    fn no_line_in_common_is_said_not_zero() {
        let target = channel(&[50.0, 60.0], |_| 1.0);
        let run = channel(&[1.0, 2.0, 3.0], |_| 1.0);
        assert_eq!(rms_db_difference(&target, &run, (0.0, 100.0)), (None, 0));
    }
}
