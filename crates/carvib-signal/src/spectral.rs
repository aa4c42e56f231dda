//! Welch-averaged auto/cross spectra and FRF estimators (H1, H2, Hv, coherence).
//!
//! Matches `scipy.signal.csd/welch/coherence` with `scaling='density'`,
//! `return_onesided=True`, `average='mean'`, periodic windows (`get_window(name, nperseg)`),
//! segments starting at `k·(nperseg − noverlap)` and the incomplete tail dropped
//! (scipy's default `boundary=None, padded=False` behaviour of `csd`/`welch`).

use crate::{Complex64, Error, FrfChannel, FrfSet, Result};
use realfft::RealFftPlanner;

/// Data window applied to every segment. Periodic (DFT-even) versions, as scipy's
/// `get_window` returns for spectral analysis.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Window {
    /// w[n] = 0.5 − 0.5·cos(2πn/N)  (default)
    Hann,
    /// w[n] = 0.54 − 0.46·cos(2πn/N)
    Hamming,
    /// w[n] = 1 (a.k.a. boxcar / uniform)
    Rectangular,
}

impl Window {
    /// Window coefficients of length `n` (periodic).
    pub fn coefficients(self, n: usize) -> Vec<f64> {
        let nf = n as f64;
        (0..n)
            .map(|i| {
                let c = (2.0 * std::f64::consts::PI * i as f64 / nf).cos();
                match self {
                    Window::Hann => 0.5 - 0.5 * c,
                    Window::Hamming => 0.54 - 0.46 * c,
                    Window::Rectangular => 1.0,
                }
            })
            .collect()
    }
    pub fn name(self) -> &'static str {
        match self {
            Window::Hann => "hann",
            Window::Hamming => "hamming",
            Window::Rectangular => "rectangular",
        }
    }
}

/// Per-segment detrending.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Detrend {
    /// No detrending.
    None,
    /// Subtract the segment mean (scipy's default `detrend='constant'`). Default.
    Constant,
}

impl Detrend {
    pub fn name(self) -> &'static str {
        match self {
            Detrend::None => "none",
            Detrend::Constant => "constant",
        }
    }
}

/// FRF estimator written into `FrfChannel::re/im` by [`welch_frf`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub enum Estimator {
    /// H1 = Gxy / Gxx — unbiased by output noise (default; the lab standard for shaker tests).
    H1,
    /// H2 = Gyy / Gyx — unbiased by input noise.
    H2,
    /// Hv — total-least-squares (geometric) estimator, lies between H1 and H2:
    /// Hv = (Gyy − Gxx + sqrt((Gxx − Gyy)² + 4|Gxy|²)) / (2·Gyx).
    Hv,
}

impl Estimator {
    pub fn name(self) -> &'static str {
        match self {
            Estimator::H1 => "H1",
            Estimator::H2 => "H2",
            Estimator::Hv => "Hv",
        }
    }
}

/// How the segment length is derived from `WelchOptions::resolution_hz`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub enum SegmentRule {
    /// nperseg = round(fs / df) — the resolution is (almost exactly) the requested one. Default.
    Round,
    /// nperseg = next power of two ≥ fs / df — resolution equal to or finer than requested.
    NextPowerOfTwo,
}

/// Options of the Welch estimators. `Default` gives: resolution 0.25 Hz, `SegmentRule::Round`,
/// Hann window, 50 % overlap, constant detrend, H1.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct WelchOptions {
    /// Requested frequency resolution df in Hz (default 0.25). Ignored if `nperseg` is set.
    pub resolution_hz: f64,
    /// Rule turning `resolution_hz` into a segment length (default `Round`).
    pub segment_rule: SegmentRule,
    /// Explicit segment length in samples; overrides `resolution_hz` (default `None`).
    pub nperseg: Option<usize>,
    /// Overlap as a fraction of the segment, 0 ≤ overlap < 1 (default 0.5);
    /// noverlap = floor(overlap · nperseg) (scipy's default is nperseg // 2).
    pub overlap: f64,
    /// Window (default Hann).
    pub window: Window,
    /// Detrend per segment (default Constant, as scipy).
    pub detrend: Detrend,
    /// Estimator written into the FRF values (default H1).
    pub estimator: Estimator,
}

impl Default for WelchOptions {
    fn default() -> Self {
        WelchOptions {
            resolution_hz: 0.25,
            segment_rule: SegmentRule::Round,
            nperseg: None,
            overlap: 0.5,
            window: Window::Hann,
            detrend: Detrend::Constant,
            estimator: Estimator::H1,
        }
    }
}

/// The longest Welch segment [samples] (2^24: 4.7 h at 1 kHz; the window, FFT buffers and
/// spectra of one segment are allocated up front, ~0.4 GB per channel at this length).
pub const MAX_SEGMENT: usize = 1 << 24;

/// Segment length for a requested resolution: `Round` → round(fs/df),
/// `NextPowerOfTwo` → smallest power of two ≥ fs/df.
pub fn nperseg_for_resolution(fs: f64, df: f64, rule: SegmentRule) -> usize {
    let n = fs / df;
    match rule {
        SegmentRule::Round => (n.round() as usize).max(2),
        SegmentRule::NextPowerOfTwo => ((n - 1e-9).ceil().max(2.0) as usize).next_power_of_two(),
    }
}

/// Averaged one-sided spectra of one input and several outputs.
#[derive(Debug, Clone, PartialEq)]
pub struct CrossSpectra {
    /// Frequencies k·fs/nperseg, k = 0..=nperseg/2.
    pub frequency_hz: Vec<f64>,
    /// Input auto-spectral density Gxx (unit_x²/Hz).
    pub gxx: Vec<f64>,
    /// Output auto-spectral densities Gyy per output.
    pub gyy: Vec<Vec<f64>>,
    /// Cross-spectral densities Gxy = E[conj(X)·Y] per output.
    pub gxy: Vec<Vec<Complex64>>,
    pub fs: f64,
    pub nperseg: usize,
    pub noverlap: usize,
    /// Number of averaged segments.
    pub averages: usize,
    pub window: Window,
    pub detrend: Detrend,
}

impl CrossSpectra {
    /// H1 = Gxy/Gxx for output `o`.
    pub fn h1(&self, o: usize) -> Vec<Complex64> {
        self.gxy[o]
            .iter()
            .zip(&self.gxx)
            .map(|(g, x)| g / x)
            .collect()
    }
    /// H2 = Gyy/Gyx for output `o` (Gyx = conj(Gxy)).
    pub fn h2(&self, o: usize) -> Vec<Complex64> {
        self.gxy[o]
            .iter()
            .zip(&self.gyy[o])
            .map(|(g, y)| *y / g.conj())
            .collect()
    }
    /// Hv (total least squares) for output `o`.
    pub fn hv(&self, o: usize) -> Vec<Complex64> {
        self.gxy[o]
            .iter()
            .zip(&self.gxx)
            .zip(&self.gyy[o])
            .map(|((g, &x), &y)| {
                let d = ((x - y).powi(2) + 4.0 * g.norm_sqr()).sqrt();
                Complex64::new(y - x + d, 0.0) / (2.0 * g.conj())
            })
            .collect()
    }
    /// Ordinary coherence |Gxy|²/(Gxx·Gyy) for output `o` (0 where a density is 0).
    pub fn coherence(&self, o: usize) -> Vec<f64> {
        self.gxy[o]
            .iter()
            .zip(&self.gxx)
            .zip(&self.gyy[o])
            .map(|((g, &x), &y)| {
                if x * y > 0.0 {
                    g.norm_sqr() / (x * y)
                } else {
                    0.0
                }
            })
            .collect()
    }
    /// FRF of output `o` with the given estimator.
    pub fn frf(&self, o: usize, est: Estimator) -> Vec<Complex64> {
        match est {
            Estimator::H1 => self.h1(o),
            Estimator::H2 => self.h2(o),
            Estimator::Hv => self.hv(o),
        }
    }
    /// Build an [`FrfSet`] (channels named "ch0", "ch1", ..., empty units).
    pub fn to_frf_set(&self, est: Estimator) -> FrfSet {
        let channels = (0..self.gxy.len())
            .map(|o| {
                let mut c = FrfChannel::from_complex(
                    &format!("ch{o}"),
                    "",
                    self.frequency_hz.clone(),
                    &self.frf(o, est),
                );
                c.coherence = Some(self.coherence(o));
                c.gyy = Some(self.gyy[o].clone());
                c
            })
            .collect();
        FrfSet {
            sample_rate_hz: Some(self.fs),
            nperseg: Some(self.nperseg),
            noverlap: Some(self.noverlap),
            window: Some(self.window.name().to_string()),
            detrend: Some(self.detrend.name().to_string()),
            gxx: Some(self.gxx.clone()),
            ..FrfSet::new(
                channels,
                est.name(),
                self.fs / self.nperseg as f64,
                self.averages,
            )
        }
    }
}

/// Welch-averaged Gxx, Gyy and Gxy of one input and any number of outputs (all the same
/// length as the input). One real-FFT plan is reused; the input spectrum is computed once
/// per segment. [`WelchAccumulator`] gives the same numbers from samples pushed one by one.
pub fn cross_spectra(
    input: &[f64],
    outputs: &[&[f64]],
    fs: f64,
    opts: &WelchOptions,
) -> Result<CrossSpectra> {
    let nperseg = check_options(fs, opts)?;
    for (i, o) in outputs.iter().enumerate() {
        if o.len() != input.len() {
            return Err(Error::Length {
                what: format!("output {i}: samples (as many as the input)"),
                found: o.len(),
                expected: input.len(),
            });
        }
    }
    if input.len() < nperseg {
        return Err(too_short(input.len(), nperseg, fs));
    }
    let mut sums = SegmentSums::new(fs, nperseg, outputs.len(), opts);
    let step = sums.step();
    let nseg = (input.len() - sums.noverlap) / step;
    for k in 0..nseg {
        let a = k * step;
        sums.add(
            &input[a..a + nperseg],
            outputs.iter().map(|y| &y[a..a + nperseg]),
        )?;
    }
    Ok(sums.finish())
}

/// Validates `fs` and the options; returns nperseg.
fn check_options(fs: f64, opts: &WelchOptions) -> Result<usize> {
    if !(fs > 0.0) {
        return Err(Error::parameter("fs (Hz)", fs, "> 0"));
    }
    if !(0.0..1.0).contains(&opts.overlap) {
        return Err(Error::parameter("overlap", opts.overlap, "in [0, 1)"));
    }
    let nperseg = match opts.nperseg {
        Some(n) => n,
        None => {
            if !(opts.resolution_hz > 0.0) {
                return Err(Error::parameter("resolution_hz", opts.resolution_hz, "> 0"));
            }
            // Bounded before the cast and before anything one segment long is allocated.
            let n = fs / opts.resolution_hz;
            if !(n <= MAX_SEGMENT as f64) {
                return Err(Error::TooLarge {
                    what: format!(
                        "a segment at resolution {} Hz and {fs} Hz sampling (use a coarser resolution)",
                        opts.resolution_hz
                    ),
                    needed: n,
                    limit: MAX_SEGMENT,
                });
            }
            nperseg_for_resolution(fs, opts.resolution_hz, opts.segment_rule)
        }
    };
    if nperseg < 2 {
        return Err(Error::parameter("nperseg", nperseg as f64, "≥ 2"));
    }
    if nperseg > MAX_SEGMENT {
        return Err(Error::TooLarge {
            what: "a segment (nperseg)".into(),
            needed: nperseg as f64,
            limit: MAX_SEGMENT,
        });
    }
    Ok(nperseg)
}

fn too_short(n: usize, nperseg: usize, fs: f64) -> Error {
    Error::TooShort(format!(
        "{n} samples < one segment of {nperseg} (df = {} Hz)",
        fs / nperseg as f64
    ))
}

/// The running sums of the Welch estimate over whole segments: the one place where a
/// segment is detrended, windowed, transformed and added (so [`cross_spectra`] and
/// [`WelchAccumulator`] give bit-identical numbers).
struct SegmentSums {
    fs: f64,
    nperseg: usize,
    noverlap: usize,
    window: Window,
    detrend: Detrend,
    win: Vec<f64>,
    wsum2: f64,
    fft: std::sync::Arc<dyn realfft::RealToComplex<f64>>,
    buf: Vec<f64>,
    xspec: Vec<Complex64>,
    yspec: Vec<Complex64>,
    scratch: Vec<Complex64>,
    gxx: Vec<f64>,
    gyy: Vec<Vec<f64>>,
    gxy: Vec<Vec<Complex64>>,
    nseg: usize,
}

impl SegmentSums {
    fn new(fs: f64, nperseg: usize, n_outputs: usize, opts: &WelchOptions) -> Self {
        let noverlap = ((opts.overlap * nperseg as f64).floor() as usize).min(nperseg - 1);
        let nf = nperseg / 2 + 1;
        let win = opts.window.coefficients(nperseg);
        let wsum2: f64 = win.iter().map(|w| w * w).sum();
        let mut planner = RealFftPlanner::<f64>::new();
        let fft = planner.plan_fft_forward(nperseg);
        SegmentSums {
            fs,
            nperseg,
            noverlap,
            window: opts.window,
            detrend: opts.detrend,
            win,
            wsum2,
            buf: fft.make_input_vec(),
            xspec: fft.make_output_vec(),
            yspec: fft.make_output_vec(),
            scratch: fft.make_scratch_vec(),
            fft,
            gxx: vec![0.0; nf],
            gyy: vec![vec![0.0; nf]; n_outputs],
            gxy: vec![vec![Complex64::new(0.0, 0.0); nf]; n_outputs],
            nseg: 0,
        }
    }

    /// Samples from one segment start to the next.
    fn step(&self) -> usize {
        self.nperseg - self.noverlap
    }

    fn load(&mut self, seg: &[f64]) {
        let mean = match self.detrend {
            Detrend::None => 0.0,
            Detrend::Constant => seg.iter().sum::<f64>() / seg.len() as f64,
        };
        for ((b, s), w) in self.buf.iter_mut().zip(seg).zip(&self.win) {
            *b = (s - mean) * w;
        }
    }

    /// Adds one segment (`nperseg` samples of the input and of every output).
    fn add<'a>(&mut self, x: &[f64], ys: impl Iterator<Item = &'a [f64]>) -> Result<()> {
        self.load(x);
        self.fft
            .process_with_scratch(&mut self.buf, &mut self.xspec, &mut self.scratch)
            .map_err(|e| Error::Numerical(e.to_string()))?;
        for (g, x) in self.gxx.iter_mut().zip(&self.xspec) {
            *g += x.norm_sqr();
        }
        for (o, y) in ys.enumerate() {
            self.load(y);
            self.fft
                .process_with_scratch(&mut self.buf, &mut self.yspec, &mut self.scratch)
                .map_err(|e| Error::Numerical(e.to_string()))?;
            let gy = &mut self.gyy[o];
            let gc = &mut self.gxy[o];
            for i in 0..self.xspec.len() {
                let x = self.xspec[i];
                let y = self.yspec[i];
                gy[i] += y.norm_sqr();
                gc[i] += x.conj() * y;
            }
        }
        self.nseg += 1;
        Ok(())
    }

    /// The densities: one-sided scaling 1/(fs·Σw²)/nseg, doubled except at DC and (even N)
    /// Nyquist.
    fn finish(self) -> CrossSpectra {
        let SegmentSums {
            fs,
            nperseg,
            noverlap,
            window,
            detrend,
            wsum2,
            mut gxx,
            mut gyy,
            mut gxy,
            nseg,
            ..
        } = self;
        let nf = nperseg / 2 + 1;
        let base = 1.0 / (fs * wsum2 * nseg as f64);
        let scale: Vec<f64> = (0..nf)
            .map(|i| {
                let edge = i == 0 || (nperseg % 2 == 0 && i == nf - 1);
                if edge {
                    base
                } else {
                    2.0 * base
                }
            })
            .collect();
        for (g, s) in gxx.iter_mut().zip(&scale) {
            *g *= s;
        }
        for o in 0..gyy.len() {
            for i in 0..nf {
                gyy[o][i] *= scale[i];
                gxy[o][i] *= scale[i];
            }
        }
        let frequency_hz = (0..nf).map(|i| i as f64 * fs / nperseg as f64).collect();
        CrossSpectra {
            frequency_hz,
            gxx,
            gyy,
            gxy,
            fs,
            nperseg,
            noverlap,
            averages: nseg,
            window,
            detrend,
        }
    }
}

/// Streaming Welch cross spectra: push the samples of one input and `n_outputs` outputs
/// as they come; every segment is transformed and added as soon as it is complete, so the
/// memory is one segment per channel plus the spectra, whatever the length of the data.
/// [`WelchAccumulator::finish`] gives bit-identical numbers to [`cross_spectra`] on the
/// same samples (same segments, same order of operations).
///
/// ```
/// use carvib_signal::spectral::WelchAccumulator;
/// use carvib_signal::{cross_spectra, WelchOptions};
/// let x: Vec<f64> = (0..5000).map(|i| (i as f64 * 0.37).sin() + (i as f64 * 0.011).cos()).collect();
/// let y: Vec<f64> = x.iter().map(|v| 2.0 * v).collect();
/// let opts = WelchOptions { nperseg: Some(512), ..Default::default() };
/// let mut acc = WelchAccumulator::new(1, 1000.0, &opts).unwrap();
/// for (a, b) in x.iter().zip(&y) {
///     acc.push(*a, &[*b]).unwrap();
/// }
/// assert_eq!(acc.finish().unwrap(), cross_spectra(&x, &[&y], 1000.0, &opts).unwrap());
/// ```
pub struct WelchAccumulator {
    sums: SegmentSums,
    /// The current (incomplete) segment: input, then each output.
    bufs: Vec<Vec<f64>>,
    samples: usize,
}

impl WelchAccumulator {
    /// Same options and errors as [`cross_spectra`] (a record shorter than one segment is
    /// reported by [`WelchAccumulator::finish`]).
    pub fn new(n_outputs: usize, fs: f64, opts: &WelchOptions) -> Result<Self> {
        let nperseg = check_options(fs, opts)?;
        Ok(WelchAccumulator {
            sums: SegmentSums::new(fs, nperseg, n_outputs, opts),
            bufs: vec![Vec::with_capacity(nperseg); n_outputs + 1],
            samples: 0,
        })
    }

    /// One sample of the input and of every output (in the order of the outputs).
    pub fn push(&mut self, input: f64, outputs: &[f64]) -> Result<()> {
        if outputs.len() + 1 != self.bufs.len() {
            return Err(Error::Length {
                what: "output samples (one per output)".into(),
                found: outputs.len(),
                expected: self.bufs.len() - 1,
            });
        }
        self.bufs[0].push(input);
        for (b, &y) in self.bufs[1..].iter_mut().zip(outputs) {
            b.push(y);
        }
        self.samples += 1;
        if self.bufs[0].len() == self.sums.nperseg {
            let (x, ys) = self.bufs.split_first().expect("one input buffer");
            self.sums.add(x, ys.iter().map(|y| y.as_slice()))?;
            let step = self.sums.step();
            for b in &mut self.bufs {
                b.drain(..step);
            }
        }
        Ok(())
    }

    /// Pushes slices (input and outputs of equal length), sample by sample.
    pub fn push_slices(&mut self, input: &[f64], outputs: &[&[f64]]) -> Result<()> {
        if let Some((i, o)) = outputs
            .iter()
            .enumerate()
            .find(|(_, o)| o.len() != input.len())
        {
            return Err(Error::Length {
                what: format!("output {i}: samples (as many as the input)"),
                found: o.len(),
                expected: input.len(),
            });
        }
        let mut row = vec![0.0; outputs.len()];
        for (k, &x) in input.iter().enumerate() {
            for (r, o) in row.iter_mut().zip(outputs) {
                *r = o[k];
            }
            self.push(x, &row)?;
        }
        Ok(())
    }

    /// Samples pushed so far.
    pub fn samples(&self) -> usize {
        self.samples
    }

    /// Segments complete so far.
    pub fn segments(&self) -> usize {
        self.sums.nseg
    }

    /// Segment length [samples].
    pub fn nperseg(&self) -> usize {
        self.sums.nperseg
    }

    /// The averaged spectra; the incomplete tail is dropped (as [`cross_spectra`] does).
    pub fn finish(self) -> Result<CrossSpectra> {
        if self.sums.nseg == 0 {
            return Err(too_short(self.samples, self.sums.nperseg, self.sums.fs));
        }
        Ok(self.sums.finish())
    }
}

/// FRFs (estimator per `opts.estimator`, default H1) with coherence, Gxx and Gyy of every
/// output with respect to `input`. Channels are named "ch0", "ch1", ...; use
/// [`FrfSet::with_labels`] to name them.
pub fn welch_frf(
    input: &[f64],
    outputs: &[&[f64]],
    fs: f64,
    opts: &WelchOptions,
) -> Result<FrfSet> {
    Ok(cross_spectra(input, outputs, fs, opts)?.to_frf_set(opts.estimator))
}
