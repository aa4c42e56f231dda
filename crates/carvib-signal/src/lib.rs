//! carvib-signal: excitation signals, FRF estimation (H1/H2/Hv/coherence by Welch averaging,
//! stepped sine), resonance identification and modal-parameter fitting, FRF file formats.
//!
//! Conventions used throughout (see `docs/signal.md`):
//! * time of sample `n` is `n / fs` (signals start at t = 0);
//! * cross spectra are `Gxy = E[conj(X)·Y]` (scipy `csd(x, y)`, MATLAB `cpsd`), so
//!   `H1 = Gxy / Gxx`, `H2 = Gyy / Gyx`, coherence `|Gxy|² / (Gxx·Gyy)`;
//! * spectral densities are one-sided, in unit²/Hz (scipy `scaling='density'`);
//! * complex amplitudes of sines: `y(t) = Re(A·e^{iωt})`, i.e. `A = a − i·b` for
//!   `y = a·cos ωt + b·sin ωt`.

// `!(x > 0.0)` is used on purpose: it also rejects NaN.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

pub mod excitation;
pub mod io;
pub mod iso2631;
pub mod local_fit;
pub mod modal;
pub mod multisine;
pub mod road;
pub mod spectral;
pub mod stepped;

pub use rustfft::num_complex::Complex64;

pub use excitation::{
    band_limited_noise, frequency_grid, swept_sine, NoiseOptions, NoiseStream, SineStep,
    SteppedSineSchedule, SweepKind,
};
pub use io::{
    frf_csv_string, read_frf_json, write_frf_csv, write_frf_json, ModeRow, ResonanceRow,
    ResonanceTable,
};
pub use iso2631::{
    comfort_metrics, weight_signal, weighted_rms, weighting_factor, ComfortResult, Weighting,
    WeightingFilter,
};
pub use local_fit::{fit_local, fit_local_searching, AddedPole, LocalFit, LocalFitOptions};
pub use modal::{
    find_peaks, fit_modes, fit_modes_with_diagram, half_power_damping, mac, mac_matrix,
    stabilisation_diagram, FrfKind, ModalFitOptions, Mode, Peak, PeakKind, PeakOptions,
    StabilisationDiagram,
};
pub use road::{
    displacement_psd, generate_road, temporal_psd, RoadClass, RoadOptions, RoadProfile, Track,
    TrackCoupling,
};
pub use spectral::{
    cross_spectra, nperseg_for_resolution, welch_frf, CrossSpectra, Detrend, Estimator,
    SegmentRule, WelchOptions, Window,
};
pub use stepped::{
    sine_fit, stepped_sine_frf, SineFit, StepQuality, SteppedSineOptions, SteppedSineResult,
};

/// Errors of this crate. Each variant is one kind of problem and carries what was wrong
/// (the quantity, the value, what was expected), so a caller can match on it.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// A parameter outside the values it can take (`fs = 0: expected finite and > 0`).
    #[error("{what} = {value}: expected {expected}")]
    Parameter {
        what: &'static str,
        value: f64,
        expected: String,
    },
    /// A frequency band that is empty, negative or above `max` (usually fs/2).
    #[error("band [{lo}, {hi}] {unit} must satisfy 0 ≤ lo < hi ≤ {max}")]
    Band {
        lo: f64,
        hi: f64,
        max: f64,
        unit: &'static str,
    },
    /// No line of the record's frequency spacing falls inside the band.
    #[error("no {what} line inside [{lo}, {hi}] {unit} with spacing {spacing} {unit}; {remedy}")]
    NoLineInBand {
        what: &'static str,
        lo: f64,
        hi: f64,
        spacing: f64,
        unit: &'static str,
        remedy: &'static str,
    },
    /// Arrays that must have the same length do not.
    #[error("{what}: {found} values, expected {expected}")]
    Length {
        what: String,
        found: usize,
        expected: usize,
    },
    /// A value of the input data is NaN or infinite (`what` names which one).
    #[error("{what} is not finite")]
    NotFinite { what: String },
    /// A request over a size limit that guards memory.
    #[error("{what} needs {needed:.3e} samples, more than the limit of {limit}")]
    TooLarge {
        what: String,
        needed: f64,
        limit: usize,
    },
    /// A name that is not one of the known ones.
    #[error("unknown {what} {found:?}: expected one of {expected}")]
    UnknownName {
        what: &'static str,
        found: String,
        expected: &'static str,
    },
    /// Input data of the wrong shape (`what` names the item).
    #[error("{what}: expected {expected}")]
    Malformed {
        what: String,
        expected: &'static str,
    },
    /// Nothing to work on (`no steps`, `no FRFs`).
    #[error("no {0}")]
    Nothing(&'static str),
    #[error("signal too short: {0}")]
    TooShort(String),
    /// (The cause is in the message, not a `source`: printed once in an error chain.)
    #[error("I/O error: {0}")]
    Io(std::io::Error),
    #[error("JSON error: {0}")]
    Json(serde_json::Error),
    #[error("numerical failure: {0}")]
    Numerical(String),
}

impl Error {
    /// The caller's input is wrong (as opposed to data too short for the request, a
    /// numerical failure or an I/O problem): a fit over such input is a usage error,
    /// not a band that could not be fitted.
    pub fn is_bad_input(&self) -> bool {
        matches!(
            self,
            Error::Parameter { .. }
                | Error::Band { .. }
                | Error::NoLineInBand { .. }
                | Error::Length { .. }
                | Error::NotFinite { .. }
                | Error::TooLarge { .. }
                | Error::UnknownName { .. }
                | Error::Malformed { .. }
                | Error::Nothing(_)
        )
    }

    /// `what = value: expected …`.
    pub(crate) fn parameter(what: &'static str, value: f64, expected: impl Into<String>) -> Self {
        Error::Parameter {
            what,
            value,
            expected: expected.into(),
        }
    }
}

impl From<std::io::Error> for Error {
    fn from(e: std::io::Error) -> Self {
        Error::Io(e)
    }
}

impl From<serde_json::Error> for Error {
    fn from(e: serde_json::Error) -> Self {
        Error::Json(e)
    }
}

pub type Result<T> = std::result::Result<T, Error>;

/// A set of FRFs sharing one input (reference) channel. Serializes to the FRF JSON format
/// (`{"channels":[...], "estimator":..., "resolution_hz":..., "averages":..., ...}`).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct FrfSet {
    /// One entry per output channel.
    pub channels: Vec<FrfChannel>,
    /// "H1", "H2", "Hv" or "stepped_sine".
    pub estimator: String,
    /// Frequency resolution in Hz (fs/nperseg for Welch; the step for stepped sine).
    pub resolution_hz: f64,
    /// Number of averaged segments (Welch); 1 for stepped sine.
    pub averages: usize,
    /// Sampling rate of the time data, Hz.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sample_rate_hz: Option<f64>,
    /// Welch segment length in samples.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub nperseg: Option<usize>,
    /// Welch overlap in samples.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub noverlap: Option<usize>,
    /// Window name ("hann", "hamming", "rectangular").
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub window: Option<String>,
    /// Detrend applied per segment ("none", "constant").
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub detrend: Option<String>,
    /// Input (reference) channel name.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub input_name: Option<String>,
    /// Input unit (e.g. "N").
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub input_unit: Option<String>,
    /// One-sided input auto-spectral density Gxx (unit²/Hz), on the frequencies of the channels.
    #[serde(
        default,
        skip_serializing_if = "Option::is_none",
        deserialize_with = "de_opt_f64s"
    )]
    pub gxx: Option<Vec<f64>>,
}

// JSON has no NaN: serde_json writes non-finite floats as `null`. These read `null` back as NaN
// so that every file we write can be read again.
fn de_f64s<'de, D: serde::Deserializer<'de>>(d: D) -> std::result::Result<Vec<f64>, D::Error> {
    let v: Vec<Option<f64>> = serde::Deserialize::deserialize(d)?;
    Ok(v.into_iter().map(|x| x.unwrap_or(f64::NAN)).collect())
}

fn de_opt_f64s<'de, D: serde::Deserializer<'de>>(
    d: D,
) -> std::result::Result<Option<Vec<f64>>, D::Error> {
    let v: Option<Vec<Option<f64>>> = serde::Deserialize::deserialize(d)?;
    Ok(v.map(|v| v.into_iter().map(|x| x.unwrap_or(f64::NAN)).collect()))
}

/// One FRF channel: output/input at each frequency. Non-finite values (e.g. H1 at a line
/// where Gxx = 0) are written as JSON `null` and read back as NaN.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct FrfChannel {
    pub name: String,
    /// Unit of the FRF (e.g. "(m/s²)/N").
    pub unit: String,
    #[serde(deserialize_with = "de_f64s")]
    pub frequency_hz: Vec<f64>,
    #[serde(deserialize_with = "de_f64s")]
    pub re: Vec<f64>,
    #[serde(deserialize_with = "de_f64s")]
    pub im: Vec<f64>,
    /// Ordinary coherence (Welch); `null`/absent where it does not apply (stepped sine).
    #[serde(default, deserialize_with = "de_opt_f64s")]
    pub coherence: Option<Vec<f64>>,
    /// One-sided output auto-spectral density Gyy (Welch only).
    #[serde(
        default,
        skip_serializing_if = "Option::is_none",
        deserialize_with = "de_opt_f64s"
    )]
    pub gyy: Option<Vec<f64>>,
    /// Multisine BLA: variance of the FRF due to noise (spread over periods).
    #[serde(
        default,
        skip_serializing_if = "Option::is_none",
        deserialize_with = "de_opt_f64s"
    )]
    pub noise_variance: Option<Vec<f64>>,
    /// Multisine BLA: total variance (spread over realisations: noise + nonlinear distortion).
    #[serde(
        default,
        skip_serializing_if = "Option::is_none",
        deserialize_with = "de_opt_f64s"
    )]
    pub total_variance: Option<Vec<f64>>,
}

impl FrfChannel {
    /// Build from complex values.
    pub fn from_complex(name: &str, unit: &str, frequency_hz: Vec<f64>, h: &[Complex64]) -> Self {
        FrfChannel {
            name: name.to_string(),
            unit: unit.to_string(),
            frequency_hz,
            re: h.iter().map(|c| c.re).collect(),
            im: h.iter().map(|c| c.im).collect(),
            coherence: None,
            gyy: None,
            noise_variance: None,
            total_variance: None,
        }
    }
    /// Complex FRF values.
    pub fn values(&self) -> Vec<Complex64> {
        self.re
            .iter()
            .zip(&self.im)
            .map(|(&r, &i)| Complex64::new(r, i))
            .collect()
    }
    /// |H|.
    pub fn magnitude(&self) -> Vec<f64> {
        self.re
            .iter()
            .zip(&self.im)
            .map(|(r, i)| r.hypot(*i))
            .collect()
    }
    /// Phase in degrees, (−180, 180].
    pub fn phase_deg(&self) -> Vec<f64> {
        self.re
            .iter()
            .zip(&self.im)
            .map(|(r, i)| i.atan2(*r).to_degrees())
            .collect()
    }
}

impl FrfSet {
    /// FRFs `channels` estimated by `estimator` at `resolution_hz` from `averages` averages;
    /// the settings that only some estimators have (sample rate, Welch segment and window,
    /// input, Gxx) unset: set those that apply on the value returned.
    pub fn new(
        channels: Vec<FrfChannel>,
        estimator: impl Into<String>,
        resolution_hz: f64,
        averages: usize,
    ) -> Self {
        FrfSet {
            channels,
            estimator: estimator.into(),
            resolution_hz,
            averages,
            sample_rate_hz: None,
            nperseg: None,
            noverlap: None,
            window: None,
            detrend: None,
            input_name: None,
            input_unit: None,
            gxx: None,
        }
    }

    /// Set channel names and units (slices may be shorter than the channel count; the rest
    /// keep their defaults "ch0", "ch1", ... and "").
    pub fn with_labels(mut self, names: &[&str], units: &[&str]) -> Self {
        for (c, n) in self.channels.iter_mut().zip(names) {
            c.name = n.to_string();
        }
        for (c, u) in self.channels.iter_mut().zip(units) {
            c.unit = u.to_string();
        }
        self
    }
    /// Set the input channel name/unit.
    pub fn with_input(mut self, name: &str, unit: &str) -> Self {
        self.input_name = Some(name.to_string());
        self.input_unit = Some(unit.to_string());
        self
    }
    /// Multiply every channel by (iω)^p, ω = 2πf — e.g. p = −2 turns
    /// (acceleration / post displacement) into (acceleration / post acceleration), p = 2 turns
    /// receptance into accelerance. Gxx/Gyy and coherence are left unchanged.
    pub fn multiply_by_iw_power(mut self, p: i32) -> Self {
        for c in &mut self.channels {
            for i in 0..c.frequency_hz.len() {
                let g = Complex64::new(0.0, 2.0 * std::f64::consts::PI * c.frequency_hz[i]).powi(p);
                let h = Complex64::new(c.re[i], c.im[i]) * g;
                c.re[i] = h.re;
                c.im[i] = h.im;
            }
        }
        self
    }
    /// Channel by name.
    pub fn channel(&self, name: &str) -> Option<&FrfChannel> {
        self.channels.iter().find(|c| c.name == name)
    }
}
