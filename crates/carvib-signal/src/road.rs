//! ISO 8608 random road profiles: road classes, the displacement PSD, a two-track generator
//! (left/right wheel paths, independent or coherent by the isotropic-surface model) and the
//! spatial → temporal conversion at a constant speed.
//!
//! Units: distance x in m, spatial frequency n in cycles/m, heights in m, spatial PSD Gd(n)
//! in m³ (= m²/(cycles/m)), one-sided. See `docs/road-and-comfort.md`.

use crate::{Complex64, Error, Result};
use rand::rngs::StdRng;
use rand::SeedableRng;
use rand_distr::{Distribution, StandardNormal};
use realfft::RealFftPlanner;
use std::f64::consts::PI;
use std::str::FromStr;

/// Reference spatial frequency of ISO 8608, n0 = 0.1 cycles/m.
pub const N0: f64 = 0.1;
/// Waviness (slope of log Gd against log n) of the ISO 8608 classification, w = 2.
pub const WAVINESS: f64 = 2.0;
/// Largest number of samples per track a generated profile may have (2²² ≈ 4.2 million:
/// e.g. 42 km at 1 cm). Bounds memory (two tracks + FFT buffers ≈ 200 MB) and time.
pub const MAX_ROAD_SAMPLES: usize = 1 << 22;

/// ISO 8608 road class, A (very good) … H (very poor). Parses from "A".."H"
/// (case-insensitive, surrounding whitespace ignored).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
pub enum RoadClass {
    A,
    B,
    C,
    D,
    E,
    F,
    G,
    H,
}

impl RoadClass {
    /// All classes, A first.
    pub const ALL: [RoadClass; 8] = [
        RoadClass::A,
        RoadClass::B,
        RoadClass::C,
        RoadClass::D,
        RoadClass::E,
        RoadClass::F,
        RoadClass::G,
        RoadClass::H,
    ];

    /// Gd(n0) in m³: the geometric mean of the class (ISO 8608 classification,
    /// A = 16·10⁻⁶, each class 4× the previous one, up to H = 262 144·10⁻⁶).
    pub fn gd_n0(self) -> f64 {
        // 16e-6 · 4^index
        16e-6 * 4f64.powi(self as i32)
    }

    /// The class letter.
    pub fn letter(self) -> char {
        (b'A' + self as u8) as char
    }
}

impl std::fmt::Display for RoadClass {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}", self.letter())
    }
}

impl FromStr for RoadClass {
    type Err = Error;
    fn from_str(s: &str) -> Result<Self> {
        let t = s.trim();
        let mut chars = t.chars();
        if let (Some(c), None) = (chars.next(), chars.next()) {
            let c = c.to_ascii_uppercase();
            if let Some(k) = RoadClass::ALL.iter().find(|k| k.letter() == c) {
                return Ok(*k);
            }
        }
        Err(Error::UnknownName {
            what: "ISO 8608 road class",
            found: s.to_string(),
            expected: "A, B, C, D, E, F, G, H",
        })
    }
}

/// ISO 8608 displacement PSD Gd(n) = Gd(n0)·(n/n0)^(−w), w = 2, in m³ (one-sided,
/// m² per cycle/m). `n` in cycles/m; not defined at n ≤ 0 (returns +∞ at 0, NaN below).
pub fn displacement_psd(class: RoadClass, n: f64) -> f64 {
    if n < 0.0 {
        return f64::NAN;
    }
    class.gd_n0() * (n / N0).powf(-WAVINESS)
}

/// Temporal frequency f = n·v [Hz] seen at speed `v` [m/s] for spatial frequency `n` [cycles/m].
pub fn temporal_frequency(n: f64, speed_mps: f64) -> f64 {
    n * speed_mps
}

/// Temporal displacement PSD [m²/Hz] at `f_hz` when driving at `speed_mps`:
/// G(f) = Gd(n)/v with n = f/v. (The variance in df = v·dn is conserved:
/// G(f)·df = Gd(n)·dn.) Error if the speed is not finite and > 0 or f is not finite and > 0.
pub fn temporal_psd(class: RoadClass, f_hz: f64, speed_mps: f64) -> Result<f64> {
    if !(speed_mps > 0.0 && speed_mps.is_finite()) {
        return Err(Error::parameter("speed_mps", speed_mps, "finite and > 0"));
    }
    if !(f_hz > 0.0 && f_hz.is_finite()) {
        return Err(Error::parameter("f_hz", f_hz, "finite and > 0"));
    }
    Ok(displacement_psd(class, f_hz / speed_mps) / speed_mps)
}

/// How the right track is related to the left one.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum TrackCoupling {
    /// Left and right are independent realisations (coherence 0).
    Independent,
    /// Homogeneous **isotropic** Gaussian surface (Dodds & Robson 1973; Kamash & Robson
    /// 1978). For a track PSD ∝ n^(−2) (w = 2) the cross-spectrum of two parallel tracks a
    /// distance B apart is real and equals Gd(n)·ρ(n) with
    /// ρ(n) = x·K₁(x), x = 2π·n·B (K₁: modified Bessel function of the second kind),
    /// so the squared coherence is γ²(n) = ρ(n)² (1 at n → 0, 0.5 at n ≈ 0.121/B).
    /// Derivation: the 2-D spectrum of an isotropic surface with this track PSD is ∝ k⁻³;
    /// integrating it across the track direction with and without cos(2π m B) gives the ratio
    /// above (see `docs/road-and-comfort.md`).
    Isotropic {
        /// Distance between the left and right wheel paths B in m (e.g. the track width).
        track_width_m: f64,
    },
}

impl TrackCoupling {
    /// Real cross-spectrum ratio ρ(n) = G_LR(n)/Gd(n) (the "coherence amplitude") used as
    /// the coupling c(n) in right = c·L + √(1 − c²)·Z.
    pub fn correlation(&self, n: f64) -> f64 {
        match *self {
            TrackCoupling::Independent => 0.0,
            TrackCoupling::Isotropic { track_width_m } => {
                let x = 2.0 * PI * n.abs() * track_width_m;
                x_k1(x)
            }
        }
    }

    /// Squared coherence γ²(n) = |G_LR|²/(G_LL·G_RR) prescribed by the model.
    pub fn coherence(&self, n: f64) -> f64 {
        self.correlation(n).powi(2)
    }

    fn validate(&self) -> Result<()> {
        if let TrackCoupling::Isotropic { track_width_m } = *self {
            if !(track_width_m > 0.0 && track_width_m.is_finite()) {
                return Err(Error::parameter(
                    "track_width_m",
                    track_width_m,
                    "finite and > 0",
                ));
            }
        }
        Ok(())
    }
}

/// x·K₁(x) for x ≥ 0 (1 at x = 0). Polynomial approximations of Abramowitz & Stegun
/// 9.8.3 (I₁), 9.8.7 (x ≤ 2, |error| < 8·10⁻⁹) and 9.8.8 (x > 2, relative error < 2.2·10⁻⁷).
pub fn x_k1(x: f64) -> f64 {
    if x <= 0.0 {
        return 1.0;
    }
    if x <= 2.0 {
        let t = x / 3.75;
        let t2 = t * t;
        // I₁(x)/x, A&S 9.8.3
        let i1_over_x = 0.5
            + t2 * (0.87890594
                + t2 * (0.51498869
                    + t2 * (0.15084934 + t2 * (0.02658733 + t2 * (0.00301532 + t2 * 0.00032411)))));
        let y = x * x / 4.0;
        // x·K₁(x) = x·ln(x/2)·I₁(x) + poly(y), A&S 9.8.7
        let poly = 1.0
            + y * (0.15443144
                + y * (-0.67278579
                    + y * (-0.18156897 + y * (-0.01919402 + y * (-0.00110404 + y * -0.00004686)))));
        x * x * (x / 2.0).ln() * i1_over_x + poly
    } else {
        let y = 2.0 / x;
        // √x·eˣ·K₁(x), A&S 9.8.8
        let poly = 1.25331414
            + y * (0.23498619
                + y * (-0.03655620
                    + y * (0.01504268 + y * (-0.00780353 + y * (0.00325614 + y * -0.00068245)))));
        x.sqrt() * (-x).exp() * poly
    }
}

/// Options of [`generate_road`]. `Default`: class C, 1000 m at 0.05 m, band
/// 0.011–2.83 cycles/m (the ISO 8608 range of the classification), isotropic coupling with
/// B = 1.5 m, seed 0.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct RoadOptions {
    pub class: RoadClass,
    /// Profile length in m (at least this long: the sample count is rounded up).
    pub length_m: f64,
    /// Sample spacing dx in m.
    pub dx_m: f64,
    /// Lower band edge in cycles/m (> 0; Gd is infinite at 0).
    pub n_lo: f64,
    /// Upper band edge in cycles/m (≤ 1/(2·dx)).
    pub n_hi: f64,
    pub coupling: TrackCoupling,
    /// Seed of `StdRng::seed_from_u64`.
    pub seed: u64,
}

impl Default for RoadOptions {
    fn default() -> Self {
        RoadOptions {
            class: RoadClass::C,
            length_m: 1000.0,
            dx_m: 0.05,
            n_lo: 0.011,
            n_hi: 2.83,
            coupling: TrackCoupling::Isotropic { track_width_m: 1.5 },
            seed: 0,
        }
    }
}

/// Left or right wheel path.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Track {
    Left,
    Right,
}

/// A generated two-track road profile, sampled at x_i = i·dx, i = 0..len.
///
/// The profile is exactly periodic with period `len·dx` (it is a sum of harmonics on the
/// DFT grid), so [`RoadProfile::height_periodic`] wraps seamlessly. [`RoadProfile::height`]
/// instead clamps x to [0, (len − 1)·dx] (flat road outside): give the profile a lead-in of
/// one wheelbase if the rear axle is evaluated at x − wheelbase from x = 0.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct RoadProfile {
    /// Sample spacing in m.
    pub dx_m: f64,
    /// Left track heights in m.
    pub left: Vec<f64>,
    /// Right track heights in m.
    pub right: Vec<f64>,
    /// The options the profile was generated with (`None`: an obstacle or measured profile).
    pub options: Option<RoadOptions>,
}

impl RoadProfile {
    /// Samples per track.
    pub fn len(&self) -> usize {
        self.left.len()
    }
    pub fn is_empty(&self) -> bool {
        self.left.is_empty()
    }
    /// Last sample position (len − 1)·dx in m: the end of the clamped domain.
    pub fn end_m(&self) -> f64 {
        (self.len() - 1) as f64 * self.dx_m
    }
    /// Period len·dx in m.
    pub fn period_m(&self) -> f64 {
        self.len() as f64 * self.dx_m
    }
    /// Samples of one track.
    pub fn track(&self, track: Track) -> &[f64] {
        match track {
            Track::Left => &self.left,
            Track::Right => &self.right,
        }
    }

    /// Height at `x` m by linear interpolation; x is **clamped** to [0, end_m] (and NaN
    /// gives the height at 0), so outside the profile the road is flat at its end heights.
    pub fn height(&self, track: Track, x: f64) -> f64 {
        let z = self.track(track);
        let u = (x / self.dx_m).clamp(0.0, (z.len() - 1) as f64);
        let u = if u.is_nan() { 0.0 } else { u };
        let i = (u.floor() as usize).min(z.len() - 1);
        if i + 1 >= z.len() {
            return z[z.len() - 1];
        }
        let a = u - i as f64;
        z[i] + a * (z[i + 1] - z[i])
    }

    /// Height at `x` m by linear interpolation with x taken modulo the period len·dx (the
    /// generated profile is periodic, so there is no jump: x < 0 reads the end of the road).
    /// Non-finite x gives NaN.
    pub fn height_periodic(&self, track: Track, x: f64) -> f64 {
        if !x.is_finite() {
            return f64::NAN;
        }
        let z = self.track(track);
        let n = z.len();
        let u = (x / self.dx_m).rem_euclid(n as f64);
        let i = (u.floor() as usize).min(n - 1);
        let a = u - i as f64;
        z[i] + a * (z[(i + 1) % n] - z[i])
    }

    /// Slope dz/dx of the clamped linear interpolation at `x` (0 outside the profile);
    /// the vertical input velocity at speed v is v·slope.
    pub fn slope(&self, track: Track, x: f64) -> f64 {
        let z = self.track(track);
        let u = x / self.dx_m;
        if !(u >= 0.0 && u <= (z.len() - 1) as f64) {
            return 0.0;
        }
        let i = (u.floor() as usize).min(z.len() - 2);
        (z[i + 1] - z[i]) / self.dx_m
    }
}

/// A discrete obstacle on a flat road, across both tracks unless one is given.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(tag = "kind", rename_all = "lowercase")]
pub enum Obstacle {
    /// A rectangular bar (the cleat of tyre and ride tests): sharp edges.
    Cleat { height_m: f64, length_m: f64 },
    /// A smooth (1 − cos) bump over its length.
    Bump { height_m: f64, length_m: f64 },
    /// A rectangular hole.
    Pothole { depth_m: f64, length_m: f64 },
}

impl Obstacle {
    /// Height at `u` m from the obstacle's start (0 outside it).
    pub fn height(&self, u: f64) -> f64 {
        match *self {
            Obstacle::Cleat { height_m, length_m } => {
                if (0.0..length_m).contains(&u) {
                    height_m
                } else {
                    0.0
                }
            }
            Obstacle::Bump { height_m, length_m } => {
                if (0.0..=length_m).contains(&u) {
                    0.5 * height_m * (1.0 - (2.0 * std::f64::consts::PI * u / length_m).cos())
                } else {
                    0.0
                }
            }
            Obstacle::Pothole { depth_m, length_m } => {
                if (0.0..length_m).contains(&u) {
                    -depth_m
                } else {
                    0.0
                }
            }
        }
    }

    fn length(&self) -> f64 {
        match *self {
            Obstacle::Cleat { length_m, .. }
            | Obstacle::Bump { length_m, .. }
            | Obstacle::Pothole { length_m, .. } => length_m,
        }
    }
}

impl RoadProfile {
    /// A profile from measured or constructed tracks (heights at x_i = i·dx).
    pub fn from_tracks(dx_m: f64, left: Vec<f64>, right: Vec<f64>) -> Result<RoadProfile> {
        if !(dx_m.is_finite() && dx_m > 0.0) {
            return Err(Error::parameter("dx (m)", dx_m, "a finite spacing > 0"));
        }
        if left.len() < 2 {
            return Err(Error::TooShort(format!(
                "a track needs ≥ 2 samples, the left one has {}",
                left.len()
            )));
        }
        if left.len() != right.len() {
            return Err(Error::Length {
                what: "right track: samples (as many as the left track)".into(),
                found: right.len(),
                expected: left.len(),
            });
        }
        if let Some(i) = left.iter().chain(&right).position(|z| !z.is_finite()) {
            return Err(Error::NotFinite {
                what: format!("height sample {i}"),
            });
        }
        Ok(RoadProfile {
            dx_m,
            left,
            right,
            options: None,
        })
    }

    /// A flat road `length_m` long with `obstacle` starting at `at_m` on the given tracks
    /// (both when `track` is `None`), sampled at `dx_m` — finer than the obstacle's edges
    /// need (a few mm for a cleat).
    pub fn with_obstacle(
        obstacle: Obstacle,
        at_m: f64,
        track: Option<Track>,
        length_m: f64,
        dx_m: f64,
    ) -> Result<RoadProfile> {
        let l = obstacle.length();
        if !(l.is_finite() && l > 0.0 && at_m.is_finite() && at_m >= 0.0 && at_m + l <= length_m) {
            return Err(Error::parameter(
                "obstacle position (m)",
                at_m,
                format!("an obstacle of {l} m (> 0) lying on the {length_m} m road"),
            ));
        }
        if !(dx_m > 0.0) {
            return Err(Error::parameter("dx (m)", dx_m, "> 0"));
        }
        let n = (length_m / dx_m).ceil() as usize + 1;
        if n > MAX_ROAD_SAMPLES {
            return Err(Error::TooLarge {
                what: format!("a road of {length_m} m at {dx_m} m spacing"),
                needed: length_m / dx_m,
                limit: MAX_ROAD_SAMPLES,
            });
        }
        let z: Vec<f64> = (0..n)
            .map(|i| obstacle.height(i as f64 * dx_m - at_m))
            .collect();
        let flat = vec![0.0; n];
        let (left, right) = match track {
            None => (z.clone(), z),
            Some(Track::Left) => (z, flat),
            Some(Track::Right) => (flat, z),
        };
        RoadProfile::from_tracks(dx_m, left, right)
    }

    /// The **effective road** under a tyre whose contact patch is `length_m` long (basic
    /// enveloping): each track averaged over a centred window of that length, so a sharp
    /// cleat becomes a ramp over about one footprint — what a point follower lacks. (MF-Swift
    /// uses elliptical cams for this; the moving average is its first-order form and keeps
    /// the profile's long-wavelength content exactly.) Ends are averaged over the part of the
    /// window inside the profile.
    pub fn enveloped(&self, length_m: f64) -> RoadProfile {
        // A window of exactly `length_m` (in samples: 1 + 2m whole ones and a fraction f
        // of the next one on each side), whatever the spacing: rounding it to whole
        // samples made it up to one spacing longer (0.18 m instead of 0.151 m at 0.02 m).
        let samples = (length_m / self.dx_m).max(1.0);
        let m = ((samples - 1.0) / 2.0).floor() as usize;
        let f = (samples - 1.0 - 2.0 * m as f64) / 2.0;
        let smooth = |z: &[f64]| -> Vec<f64> {
            let n = z.len();
            let mut c = vec![0.0; n + 1];
            for i in 0..n {
                c[i + 1] = c[i] + z[i];
            }
            (0..n)
                .map(|i| {
                    let (a, b) = (i.saturating_sub(m), (i + m + 1).min(n));
                    let (mut sum, mut weight) = (c[b] - c[a], (b - a) as f64);
                    if f > 0.0 && i > m {
                        sum += f * z[i - m - 1];
                        weight += f;
                    }
                    if f > 0.0 && i + m + 1 < n {
                        sum += f * z[i + m + 1];
                        weight += f;
                    }
                    sum / weight
                })
                .collect()
        };
        RoadProfile {
            dx_m: self.dx_m,
            left: smooth(&self.left),
            right: smooth(&self.right),
            options: self.options.clone(),
        }
    }
}

/// The tandem elliptical-cam road feeler of MF-Swift (Schmeitz 2004, *A semi-empirical
/// three-dimensional model of the pneumatic tyre rolling over arbitrarily uneven road
/// surfaces*, TU Delft; Pacejka, *Tire and Vehicle Dynamics*, 3rd ed., sect. 10.1.3): two
/// cams of the superellipse contour (x/a_e)^c_e + (z/b_e)^c_e = 1, a distance l_s apart
/// along the road, each resting on the road profile without penetrating it.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct TandemCam {
    /// Half length a_e of a cam [m].
    pub half_length_m: f64,
    /// Half height b_e of a cam [m].
    pub half_height_m: f64,
    /// Exponent c_e of the contour (2: an ellipse; MF-Swift's default 1.8).
    pub order: f64,
    /// Distance l_s between the front and the rear cam [m].
    pub shift_m: f64,
}

/// The effective road of a tandem-cam follower, sampled like the road it comes from.
#[derive(Debug, Clone, PartialEq)]
pub struct EffectiveRoad {
    /// Effective height w = (w_front + w_rear)/2 [m] per track.
    pub height: RoadProfile,
    /// Effective forward slope tan β = (w_front − w_rear)/l_s per track (as heights).
    pub slope: RoadProfile,
}

impl RoadProfile {
    /// The **effective road** under a tandem-cam follower (see [`TandemCam`]): each cam's
    /// lowest point rides at w_cam(x) = max over |ξ − x| ≤ a_e of [h(ξ) − b_e·(1 −
    /// (1 − |(ξ − x)/a_e|^c_e)^(1/c_e))] (the cam touches the road, nowhere below it); the
    /// front cam at x + l_s/2, the rear one at x − l_s/2; effective height their mean,
    /// effective slope their difference over l_s. On a road whose curvature stays below the
    /// cams' this is the road itself; on a step it rises over about a_e + l_s, its slope a
    /// single hump. Beyond the ends the end heights continue (as `height` clamps).
    pub fn cam_enveloped(&self, cam: &TandemCam) -> Result<EffectiveRoad> {
        let TandemCam {
            half_length_m: a,
            half_height_m: b,
            order: c,
            shift_m: ls,
        } = *cam;
        for (what, value) in [
            ("tandem cam half length (m)", a),
            ("tandem cam half height (m)", b),
            ("tandem cam order", c),
            ("tandem cam shift (m)", ls),
        ] {
            if !(value.is_finite() && value > 0.0) {
                return Err(Error::parameter(what, value, "finite and > 0"));
            }
        }
        let dx = self.dx_m;
        let m = (a / dx).floor() as usize;
        if m > MAX_ROAD_SAMPLES {
            return Err(Error::TooLarge {
                what: format!("tandem cam half length {a} m at {dx} m spacing"),
                needed: a / dx,
                limit: MAX_ROAD_SAMPLES,
            });
        }
        // The cam contour below its centre, relative to its lowest point (≤ 0 off centre).
        let kernel: Vec<f64> = (0..=m)
            .map(|j| {
                let u = (j as f64 * dx / a).min(1.0);
                -b * (1.0 - (1.0 - u.powf(c)).max(0.0).powf(1.0 / c))
            })
            .collect();
        let cam_track = |z: &[f64]| -> Vec<f64> {
            let n = z.len() as isize;
            let at = |i: isize| z[i.clamp(0, n - 1) as usize];
            (0..n)
                .map(|i| {
                    let mut best = at(i) + kernel[0];
                    for (j, k) in kernel.iter().enumerate().skip(1) {
                        let j = j as isize;
                        best = best.max(at(i - j) + k).max(at(i + j) + k);
                    }
                    best
                })
                .collect()
        };
        let lerp = |w: &[f64], x: f64| -> f64 {
            let u = (x / dx).clamp(0.0, (w.len() - 1) as f64);
            let i = (u.floor() as usize).min(w.len() - 1);
            if i + 1 >= w.len() {
                return w[w.len() - 1];
            }
            w[i] + (u - i as f64) * (w[i + 1] - w[i])
        };
        let effective = |z: &[f64]| -> (Vec<f64>, Vec<f64>) {
            let wc = cam_track(z);
            (0..z.len())
                .map(|i| {
                    let x = i as f64 * dx;
                    let (wf, wr) = (lerp(&wc, x + 0.5 * ls), lerp(&wc, x - 0.5 * ls));
                    (0.5 * (wf + wr), (wf - wr) / ls)
                })
                .unzip()
        };
        let (hl, sl) = effective(&self.left);
        let (hr, sr) = effective(&self.right);
        let profile = |left, right| RoadProfile {
            dx_m: dx,
            left,
            right,
            options: self.options.clone(),
        };
        Ok(EffectiveRoad {
            height: profile(hl, hr),
            slope: profile(sl, sr),
        })
    }
}

/// Generates a two-track ISO 8608 profile.
///
/// Method (frequency domain): N = ceil(length/dx) + 1 samples; on the N-point DFT grid
/// n_k = k/(N·dx), every bin with n_lo ≤ n_k ≤ n_hi (DC and the Nyquist bin excluded) gets
/// complex Gaussian amplitudes L_k, Z_k with E|·|² = Gd(n_k)·Δn/2 (Δn = 1/(N·dx)), so each
/// bin contributes Gd(n_k)·Δn to the variance and the one-sided PSD is Gd(n) in
/// expectation. Left = L, right = c(n)·L + √(1 − c²)·Z with c = [`TrackCoupling::correlation`]
/// — the right track has the same PSD and coherence c² with the left. Inverse real FFT.
/// The random numbers are drawn for every bin (band-independent sequence) from
/// `StdRng::seed_from_u64(seed)` (ChaCha12 in rand 0.9): same options → same profile.
///
/// Errors (`Error::Parameter` naming the argument, `TooLarge`, `NoLineInBand`): non-finite or non-positive length/dx,
/// n_lo ≤ 0, n_hi ≤ n_lo, n_hi > 1/(2dx), more than [`MAX_ROAD_SAMPLES`] samples, no DFT
/// bin inside the band (profile too short for the band), invalid track width.
pub fn generate_road(opts: &RoadOptions) -> Result<RoadProfile> {
    let RoadOptions {
        length_m,
        dx_m,
        n_lo,
        n_hi,
        ..
    } = *opts;
    if !(length_m > 0.0 && length_m.is_finite()) {
        return Err(Error::parameter("length_m", length_m, "finite and > 0"));
    }
    if !(dx_m > 0.0 && dx_m.is_finite()) {
        return Err(Error::parameter("dx_m", dx_m, "finite and > 0"));
    }
    let nyq = 0.5 / dx_m;
    if !(n_lo > 0.0 && n_lo.is_finite()) {
        return Err(Error::parameter("n_lo", n_lo, "finite and > 0 cycles/m"));
    }
    if !(n_hi > n_lo && n_hi <= nyq) {
        return Err(Error::parameter(
            "n_hi",
            n_hi,
            format!("n_lo = {n_lo} < n_hi ≤ 1/(2·dx) = {nyq} cycles/m"),
        ));
    }
    opts.coupling.validate()?;
    // Compare in f64 before converting: a huge length must not overflow usize.
    let steps = (length_m / dx_m - 1e-9).ceil();
    if !(steps + 1.0 <= MAX_ROAD_SAMPLES as f64) {
        return Err(Error::TooLarge {
            what: format!(
                "a track of length_m / dx_m = {length_m} / {dx_m} (MAX_ROAD_SAMPLES; shorten \
                 length_m or increase dx_m)"
            ),
            needed: steps + 1.0,
            limit: MAX_ROAD_SAMPLES,
        });
    }
    let n = (steps as usize).max(1) + 1;
    let dn = 1.0 / (n as f64 * dx_m);

    let mut rng = StdRng::seed_from_u64(opts.seed);
    let mut planner = RealFftPlanner::<f64>::new();
    let ifft = planner.plan_fft_inverse(n);
    let mut spec_l = ifft.make_input_vec();
    let mut spec_r = ifft.make_input_vec();
    let mut gauss = || -> f64 { StandardNormal.sample(&mut rng) };
    let mut bins = 0usize;
    for k in 0..spec_l.len() {
        let l = Complex64::new(gauss(), gauss());
        let z = Complex64::new(gauss(), gauss());
        let nk = k as f64 * dn;
        let nyquist_bin = 2 * k == n;
        if k == 0 || nyquist_bin || nk < n_lo || nk > n_hi {
            continue;
        }
        // E|a·(g1 + i g2)|² = 2a² = Gd·Δn/2, and realfft's inverse adds the conjugate bin.
        let a = (displacement_psd(opts.class, nk) * dn / 4.0).sqrt();
        let c = opts.coupling.correlation(nk).clamp(-1.0, 1.0);
        spec_l[k] = l * a;
        spec_r[k] = (l * c + z * (1.0 - c * c).sqrt()) * a;
        bins += 1;
    }
    if bins == 0 {
        return Err(Error::NoLineInBand {
            what: "spatial-frequency",
            lo: n_lo,
            hi: n_hi,
            spacing: dn,
            unit: "cycles/m",
            remedy: "increase length_m",
        });
    }
    let mut left = ifft.make_output_vec();
    let mut right = ifft.make_output_vec();
    ifft.process(&mut spec_l, &mut left)
        .map_err(|e| Error::Numerical(e.to_string()))?;
    ifft.process(&mut spec_r, &mut right)
        .map_err(|e| Error::Numerical(e.to_string()))?;
    Ok(RoadProfile {
        dx_m,
        left,
        right,
        options: Some(opts.clone()),
    })
}

/// Variance of a track over the band in m²: ∫ Gd dn over [n_lo, n_hi]
/// = Gd(n0)·n0²·(1/n_lo − 1/n_hi) for w = 2 (in expectation; the generator's lines
/// approximate the integral by a sum).
pub fn band_variance(class: RoadClass, n_lo: f64, n_hi: f64) -> f64 {
    class.gd_n0() * N0 * N0 * (1.0 / n_lo - 1.0 / n_hi)
}

#[cfg(test)]
mod obstacle_tests {
    use super::*;

    #[test]
    fn cleat_enveloping_keeps_the_area_and_bounds_the_slope() {
        let c = Obstacle::Cleat {
            height_m: 0.02,
            length_m: 0.05,
        };
        let p = RoadProfile::with_obstacle(c, 5.0, None, 10.0, 0.002).unwrap();
        assert!((p.height(Track::Left, 5.02) - 0.02).abs() < 1e-12);
        assert_eq!(p.height(Track::Right, 4.99), 0.0);
        let e = p.enveloped(0.15);
        // The moving average keeps the area (height × length) and spreads it over the
        // footprint: peak 0.02·0.05/0.15 = 6.7 mm, slope at most 0.02/0.15.
        let area = |z: &[f64]| z.iter().sum::<f64>() * 0.002;
        assert!((area(&e.left) - area(&p.left)).abs() < 1e-9);
        let peak = e.left.iter().cloned().fold(0.0, f64::max);
        assert!((peak - 0.02 * 0.05 / 0.15).abs() < 3e-4, "{peak}");
        let max_slope = (0..e.len() - 1)
            .map(|i| e.slope(Track::Left, i as f64 * 0.002 + 1e-4).abs())
            .fold(0.0, f64::max);
        assert!(max_slope <= 0.02 / 0.15 * 1.05, "{max_slope}");
        // A long wave passes the enveloping almost unchanged (1 m wavelength, 0.15 m window:
        // sinc(0.15) = 0.963).
        let n = 5001;
        let z: Vec<f64> = (0..n)
            .map(|i| (2.0 * PI * i as f64 * 0.002).sin())
            .collect();
        let w = RoadProfile::from_tracks(0.002, z.clone(), z)
            .unwrap()
            .enveloped(0.15);
        let amp = w.left[1000..4000].iter().cloned().fold(0.0, f64::max);
        let want = (PI * 0.15).sin() / (PI * 0.15);
        assert!((amp - want).abs() < 0.01, "{amp} vs {want}");
        assert!(RoadProfile::with_obstacle(c, 9.99, None, 10.0, 0.002).is_err());
        assert!(RoadProfile::from_tracks(0.0, vec![0.0; 2], vec![0.0; 2]).is_err());
    }

    #[test]
    fn bump_and_pothole_shapes() {
        let b = Obstacle::Bump {
            height_m: 0.05,
            length_m: 1.0,
        };
        assert!((b.height(0.5) - 0.05).abs() < 1e-12);
        assert!(b.height(0.0).abs() < 1e-12 && b.height(1.0).abs() < 1e-12);
        let h = Obstacle::Pothole {
            depth_m: 0.04,
            length_m: 0.3,
        };
        let p = RoadProfile::with_obstacle(h, 2.0, Some(Track::Right), 5.0, 0.01).unwrap();
        assert_eq!(p.height(Track::Right, 2.1), -0.04);
        assert_eq!(p.height(Track::Left, 2.1), 0.0);
    }
}
