//! Excitation signals: band-limited Gaussian white noise, stepped-sine schedules, swept sines.

use crate::{Complex64, Error, Result};
use rand::rngs::StdRng;
use rand::SeedableRng;
use rand_distr::{Distribution, StandardNormal};
use realfft::RealFftPlanner;
use std::f64::consts::PI;

/// Band-limited Gaussian white noise. `Default`: 0–100 Hz, RMS 1.0, seed 0.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct NoiseOptions {
    /// Lower band edge in Hz (default 0; the DC bin is always zero, so the mean is 0).
    pub f_lo_hz: f64,
    /// Upper band edge in Hz (default 100), must be ≤ fs/2.
    pub f_hi_hz: f64,
    /// RMS of the generated (band-limited) signal (default 1.0).
    pub rms: f64,
    /// Seed of `StdRng::seed_from_u64` (default 0).
    pub seed: u64,
}

impl Default for NoiseOptions {
    fn default() -> Self {
        NoiseOptions {
            f_lo_hz: 0.0,
            f_hi_hz: 100.0,
            rms: 1.0,
            seed: 0,
        }
    }
}

/// `n` samples at `fs` of Gaussian noise whose spectrum is flat inside
/// `[f_lo_hz, f_hi_hz]` and exactly zero outside (on the n-point DFT grid).
///
/// Method: complex Gaussian amplitudes (independent N(0,1) real and imaginary parts) on the
/// DFT bins inside the band (DC excluded), zero elsewhere, inverse real FFT, then scaled so
/// that the sample RMS of the returned vector is exactly `rms`. The signal is periodic with
/// period n/fs. Deterministic for a given seed, n and fs.
pub fn band_limited_noise(n: usize, fs: f64, opts: &NoiseOptions) -> Result<Vec<f64>> {
    check_band(fs, opts)?;
    if n < 2 {
        return Err(Error::TooShort("need at least 2 samples".into()));
    }
    let mut rng = StdRng::seed_from_u64(opts.seed);
    let mut planner = RealFftPlanner::<f64>::new();
    let ifft = planner.plan_fft_inverse(n);
    let mut spec = ifft.make_input_vec();
    let df = fs / n as f64;
    let mut any = false;
    for (k, s) in spec.iter_mut().enumerate() {
        let f = k as f64 * df;
        // draw for every bin so the sequence does not depend on the band
        let re: f64 = StandardNormal.sample(&mut rng);
        let im: f64 = StandardNormal.sample(&mut rng);
        let nyq = n % 2 == 0 && k == n / 2;
        if k > 0 && f >= opts.f_lo_hz && f <= opts.f_hi_hz {
            *s = if nyq {
                Complex64::new(re, 0.0)
            } else {
                Complex64::new(re, im)
            };
            any = true;
        }
    }
    if !any {
        return Err(Error::NoLineInBand {
            what: "DFT",
            lo: opts.f_lo_hz,
            hi: opts.f_hi_hz,
            spacing: df,
            unit: "Hz",
            remedy: "use more samples",
        });
    }
    let mut out = ifft.make_output_vec();
    ifft.process(&mut spec, &mut out)
        .map_err(|e| Error::Numerical(e.to_string()))?;
    let rms = (out.iter().map(|v| v * v).sum::<f64>() / n as f64).sqrt();
    let g = opts.rms / rms;
    out.iter_mut().for_each(|v| *v *= g);
    Ok(out)
}

fn check_band(fs: f64, opts: &NoiseOptions) -> Result<()> {
    if !(fs > 0.0) {
        return Err(Error::parameter("fs (Hz)", fs, "> 0"));
    }
    if !(opts.f_lo_hz >= 0.0 && opts.f_hi_hz > opts.f_lo_hz && opts.f_hi_hz <= fs / 2.0) {
        return Err(Error::Band {
            lo: opts.f_lo_hz,
            hi: opts.f_hi_hz,
            max: fs / 2.0,
            unit: "Hz",
        });
    }
    if !(opts.rms >= 0.0) {
        return Err(Error::parameter("rms", opts.rms, "≥ 0"));
    }
    Ok(())
}

/// Streaming band-limited noise for block-wise generation (e.g. inside a time-stepping
/// simulation where the duration is not known in advance).
///
/// White Gaussian noise filtered by a linear-phase FIR band-pass (windowed sinc, Blackman
/// window, `taps` coefficients, default 1023 via [`NoiseStream::new`]). The filter state is
/// carried across blocks, so the output does **not** depend on how it is split into blocks.
/// The RMS equals `rms` in expectation (scaled with the filter's noise gain Σh²), not
/// sample-exactly; the band edges have a transition width of about 5.5·fs/taps.
/// Use [`band_limited_noise`] when the whole length is known (exact RMS and band).
#[derive(Debug, Clone)]
pub struct NoiseStream {
    rng: StdRng,
    h: Vec<f64>,
    hist: Vec<f64>,
    pos: usize,
}

impl NoiseStream {
    /// Stream with the default 1023-tap filter.
    pub fn new(fs: f64, opts: &NoiseOptions) -> Result<Self> {
        Self::with_taps(fs, opts, 1023)
    }
    /// Stream with an FIR of `taps` coefficients (odd; even values are increased by one).
    pub fn with_taps(fs: f64, opts: &NoiseOptions, taps: usize) -> Result<Self> {
        check_band(fs, opts)?;
        let taps = taps.max(3) | 1;
        let m = (taps - 1) as f64 / 2.0;
        let lo = opts.f_lo_hz / fs;
        let hi = opts.f_hi_hz / fs;
        let sinc = |x: f64| {
            if x == 0.0 {
                1.0
            } else {
                (PI * x).sin() / (PI * x)
            }
        };
        let mut h: Vec<f64> = (0..taps)
            .map(|i| {
                let t = i as f64 - m;
                let ideal = 2.0 * hi * sinc(2.0 * hi * t) - 2.0 * lo * sinc(2.0 * lo * t);
                let x = 2.0 * PI * i as f64 / (taps - 1) as f64;
                let w = 0.42 - 0.5 * x.cos() + 0.08 * (2.0 * x).cos();
                ideal * w
            })
            .collect();
        let gain = h.iter().map(|v| v * v).sum::<f64>().sqrt();
        h.iter_mut().for_each(|v| *v *= opts.rms / gain);
        let mut rng = StdRng::seed_from_u64(opts.seed);
        let hist: Vec<f64> = (0..taps).map(|_| StandardNormal.sample(&mut rng)).collect();
        Ok(NoiseStream {
            rng,
            h,
            hist,
            pos: 0,
        })
    }
    /// Next sample.
    pub fn next_sample(&mut self) -> f64 {
        let n = self.h.len();
        self.hist[self.pos] = StandardNormal.sample(&mut self.rng);
        self.pos = (self.pos + 1) % n;
        // hist[pos] is now the oldest sample
        let mut acc = 0.0;
        for (j, hj) in self.h.iter().enumerate() {
            acc += hj * self.hist[(self.pos + j) % n];
        }
        acc
    }
    /// Fill `out` with the next samples.
    pub fn fill(&mut self, out: &mut [f64]) {
        for v in out {
            *v = self.next_sample();
        }
    }
    /// Next `n` samples.
    pub fn next_block(&mut self, n: usize) -> Vec<f64> {
        let mut v = vec![0.0; n];
        self.fill(&mut v);
        v
    }
}

/// Uniform grid lo, lo+df, … ≤ hi (+1e-9 slack): frequency lines of linear FRFs and the
/// steps of a stepped sine.
pub fn frequency_grid(lo: f64, hi: f64, df: f64) -> Vec<f64> {
    let n = ((hi - lo) / df + 1e-9).floor() as usize;
    (0..=n).map(|i| lo + i as f64 * df).collect()
}

/// A phase-continuous stepped-sine schedule (the one schedule every rig uses).
///
/// Frequencies `start_hz + i·step_hz` up to `stop_hz`. Each step settles for
/// `max(settle_s, settle_cycles/f)` and then measures a whole number of cycles,
/// `max(measure_cycles, ⌈measure_s·f⌉)`. The phase of each step continues the previous
/// step's, so the excitation and its rate stay continuous at every step change and a new
/// step does not kick lightly damped modes (settling then needs no whole cycles).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct SteppedSineSchedule {
    pub start_hz: f64,
    pub stop_hz: f64,
    pub step_hz: f64,
    /// Settling before each measurement: at least this long [s] ...
    pub settle_s: f64,
    /// ... and at least this many cycles.
    pub settle_cycles: f64,
    /// Whole cycles measured per step: at least this many ...
    pub measure_cycles: f64,
    /// ... and at least this long [s].
    pub measure_s: f64,
}

/// One step of a [`SteppedSineSchedule`]; times in seconds from the start of the run.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct SineStep {
    pub index: usize,
    pub frequency_hz: f64,
    pub start_s: f64,
    pub measure_start_s: f64,
    pub measure_end_s: f64,
    pub measure_cycles: u32,
    /// Phase of the sine at `start_s` [rad] (continues the previous step's).
    #[serde(default)]
    pub phase_rad: f64,
}

impl SineStep {
    /// Phase of the excitation at time `t` within this step [rad].
    pub fn phase_at(&self, t: f64) -> f64 {
        2.0 * PI * self.frequency_hz * (t - self.start_s) + self.phase_rad
    }
}

impl SteppedSineSchedule {
    /// `start..=stop` in `step` with the defaults of a scenario's `[hydropuls]` section
    /// (settle ≥ 1 s and ≥ 10 cycles, measure ≥ 10 cycles and ≥ 0.5 s).
    pub fn new(start_hz: f64, stop_hz: f64, step_hz: f64) -> Self {
        SteppedSineSchedule {
            start_hz,
            stop_hz,
            step_hz,
            settle_s: 1.0,
            settle_cycles: 10.0,
            measure_cycles: 10.0,
            measure_s: 0.5,
        }
    }

    /// Number of steps; `None` when the settings give no valid grid.
    pub fn len(&self) -> Option<usize> {
        let n = (self.stop_hz - self.start_hz) / self.step_hz + 1e-9;
        (self.step_hz > 0.0 && self.start_hz > 0.0 && n.is_finite() && n >= 0.0)
            .then(|| n.floor() as usize + 1)
    }

    /// Step frequencies (empty for an invalid grid).
    pub fn frequencies(&self) -> Vec<f64> {
        match self.len() {
            Some(_) => frequency_grid(self.start_hz, self.stop_hz, self.step_hz),
            None => Vec::new(),
        }
    }

    /// The steps, back to back from t = 0.
    pub fn steps(&self) -> Vec<SineStep> {
        let mut t = 0.0;
        let mut phase = 0.0;
        self.frequencies()
            .into_iter()
            .enumerate()
            .map(|(index, f)| {
                let settle = self.settle_s.max(self.settle_cycles / f);
                let cycles = self.measure_cycles.max((self.measure_s * f).ceil()).ceil();
                let measure = cycles / f;
                let step = SineStep {
                    index,
                    frequency_hz: f,
                    start_s: t,
                    measure_start_s: t + settle,
                    measure_end_s: t + settle + measure,
                    measure_cycles: cycles as u32,
                    phase_rad: phase,
                };
                // (end − start, not settle + measure: the same rounding as the step's own times)
                phase = (phase + 2.0 * PI * f * (step.measure_end_s - step.start_s)) % (2.0 * PI);
                t += settle + measure;
                step
            })
            .collect()
    }

    pub fn duration_s(&self) -> f64 {
        self.steps().last().map(|s| s.measure_end_s).unwrap_or(0.0)
    }

    /// The step running at time `t` (the last one after the end; None before 0).
    pub fn step_at(steps: &[SineStep], t: f64) -> Option<&SineStep> {
        if steps.is_empty() || t < 0.0 {
            return None;
        }
        let i = steps
            .partition_point(|s| s.measure_end_s <= t)
            .min(steps.len() - 1);
        Some(&steps[i])
    }

    /// `amplitude·sin(phase)` at time `t`; 0 after the last step.
    pub fn value_at(steps: &[SineStep], amplitude: f64, t: f64) -> f64 {
        match Self::step_at(steps, t) {
            Some(s) if t <= s.measure_end_s => amplitude * s.phase_at(t).sin(),
            _ => 0.0,
        }
    }

    /// The signal sampled at `fs` over the whole schedule.
    pub fn generate(&self, fs: f64, amplitude: f64) -> Vec<f64> {
        let steps = self.steps();
        let n = (self.duration_s() * fs).ceil() as usize;
        (0..n)
            .map(|i| Self::value_at(&steps, amplitude, i as f64 / fs))
            .collect()
    }
}

/// Swept-sine law.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub enum SweepKind {
    /// f(t) = f0 + (f1 − f0)·t/T
    Linear,
    /// f(t) = f0·(f1/f0)^(t/T)
    Logarithmic,
}

/// Swept sine `amplitude·sin(φ(t))` of duration `t_s` from `f0` to `f1`, n = round(t_s·fs)
/// samples (same phase law as `scipy.signal.chirp(..., phi=-90)`: starts at phase 0).
pub fn swept_sine(
    f0: f64,
    f1: f64,
    t_s: f64,
    fs: f64,
    amplitude: f64,
    kind: SweepKind,
) -> Result<Vec<f64>> {
    for (what, value) in [
        ("f0 (Hz)", f0),
        ("f1 (Hz)", f1),
        ("duration (s)", t_s),
        ("fs (Hz)", fs),
    ] {
        if !(value > 0.0) {
            return Err(Error::parameter(what, value, "> 0"));
        }
    }
    let n = (t_s * fs).round() as usize;
    let k = (f1 / f0).ln();
    Ok((0..n)
        .map(|i| {
            let t = i as f64 / fs;
            let phase = match kind {
                SweepKind::Linear => 2.0 * PI * (f0 * t + 0.5 * (f1 - f0) * t * t / t_s),
                SweepKind::Logarithmic => {
                    if (f1 - f0).abs() < 1e-12 {
                        2.0 * PI * f0 * t
                    } else {
                        2.0 * PI * f0 * t_s / k * ((k * t / t_s).exp() - 1.0)
                    }
                }
            };
            amplitude * phase.sin()
        })
        .collect())
}
