//! Rigid-ring tyre (the in-plane belt of MF-Swift; Pacejka, *Tire and Vehicle Dynamics*,
//! 3rd ed., ch. 9; Schmeitz 2004): the belt is a rigid ring of mass m_b and spin inertia
//! I_b on the rim, held by sidewall springs and dampers in the wheel plane — translation
//! x (fore–aft) and z (vertical) with c_bx = c_bz, rotation θ about the spin axis with
//! c_bθ — and the road acts on the ring through the Magic Formula contact of
//! [`TyreModel::contact`] (slip from the ring's own spin and velocity).
//!
//! Parameters (`[INERTIA]`, `[STRUCTURAL]` of an MF-Swift `.tir`): BELT_MASS, BELT_IYY,
//! FREQ_LONG ("undamped frequency fore/aft and vertical mode"), FREQ_WINDUP ("undamped
//! frequency wind-up mode"), DAMP_LONG, DAMP_WINDUP (fractions of critical), GRAVITY (on the
//! belt, 0 in the MF-Swift example files). The frequencies are those of the ring on the
//! fixed rim without road contact, so c_bx = c_bz = m_b·(2π·FREQ_LONG)², c_bθ =
//! I_b·(2π·FREQ_WINDUP)², damping 2ζ√(c·m). Missing keys take documented defaults: the
//! values of the public MF-Swift example tyre (205/60 R15: FREQ_LONG 77.17 Hz, FREQ_WINDUP
//! 58.95 Hz, DAMP_LONG 0.056, DAMP_WINDUP 0.05) and a belt of 0.78 × MASS and 0.77 × IYY of
//! the tyre (its ratios 7.247/9.3 and 0.5698/0.736).
//!
//! Vertical: the belt spring is in series with a residual (tread/contact) spring, chosen so
//! that the two together give the file's own load–deflection law F(ρ): the residual force
//! at residual deflection ρ_r is the F solving F = F_file(ρ_r + F/c_bz). So the static
//! deflection and the steady rolling forces on a level road are the point-contact tyre's.
//! Longitudinal: as in MF-Swift, the contact's carcass (tread) spring is the residual one,
//! so that at standstill with the rim fixed the tyre's whole fore–aft stiffness stays the
//! file's kx (LONGITUDINAL_STIFFNESS or Kxκ/σκ): 1/k_tread = 1/kx − 1/c_bx − Re·R_l/c_bθ at
//! FNOMIN (the ring rotating under the contact force at arm R_l moves the contact by Re·θ);
//! the contact's relaxation length shrinks by the same factor.
use nalgebra::Vector3;

use crate::contact::{ContactOutput, ContactState, WheelKinematics};
use crate::model::TyreModel;
use crate::params;
use crate::tir::TirValue;

/// Why a tyre cannot have a rigid ring: each variant names the tyre (`tyre`: its name), the
/// key and what was expected.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum RingError {
    /// A belt mass, inertia or frequency that must be > 0 (`key` as the message names it).
    #[error("{tyre}: rigid ring: expected a positive {key}, found {value}")]
    NotPositive {
        tyre: String,
        key: &'static str,
        value: f64,
    },
    /// A damping ratio outside [0, 2).
    #[error("{tyre}: rigid ring: expected {key} in [0, 2) (fraction of critical), found {value}")]
    Damping {
        tyre: String,
        key: &'static str,
        value: f64,
    },
    /// The belt's vertical stiffness does not exceed the tyre's (no positive residual spring).
    #[error("{tyre}: rigid ring: the belt's vertical stiffness m_b·(2π·FREQ_LONG)² = {belt_n_per_m:.0} N/m must exceed the tyre's vertical stiffness (up to {tyre_n_per_m:.0} N/m at loads to {load_n:.0} N): raise FREQ_LONG or BELT_MASS")]
    BeltTooSoft {
        tyre: String,
        belt_n_per_m: f64,
        tyre_n_per_m: f64,
        load_n: f64,
    },
    /// The belt's fore-aft compliance is not below the tyre's (no positive tread spring).
    #[error("{tyre}: rigid ring: the belt's fore-aft compliance 1/c_b + Re·Rl/c_bθ = {belt_m_per_n:.3e} m/N exceeds the tyre's 1/kx = {tyre_m_per_n:.3e} m/N (LONGITUDINAL_STIFFNESS): raise FREQ_LONG / FREQ_WINDUP")]
    BeltTooCompliant {
        tyre: String,
        belt_m_per_n: f64,
        tyre_m_per_n: f64,
    },
}

/// Ring parameters in SI units, and where each came from.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct RingParameters {
    /// Belt mass m_b [kg].
    pub mass: f64,
    /// Belt spin inertia I_b [kg m²].
    pub iyy: f64,
    /// Translational sidewall stiffness c_bx = c_bz [N/m] and damping [N s/m].
    pub c_translation: f64,
    pub k_translation: f64,
    /// Rotational sidewall stiffness c_bθ [N m/rad] and damping [N m s/rad].
    pub c_rotation: f64,
    pub k_rotation: f64,
    /// Gravity on the belt [m/s²], along −z (the file's GRAVITY magnitude; 0 when absent).
    pub gravity: f64,
    /// Keys taken from the file; the others are the documented defaults.
    pub from_file: Vec<&'static str>,
    pub defaulted: Vec<&'static str>,
}

impl RingParameters {
    /// The ring of `tyre` from its MF-Swift keys (defaults where absent, see the module).
    /// Errors name the key: a non-positive tyre mass or inertia without belt data, or a
    /// belt stiffness not above the tyre's vertical stiffness (no positive residual spring).
    pub fn from_model(tyre: &TyreModel) -> Result<RingParameters, RingError> {
        let mut from_file = Vec::new();
        let mut defaulted = Vec::new();
        let mut get = |key: &'static str, section: &str, default: f64| -> f64 {
            match params::find(tyre.tir(), section, key).map(|x| &x.2.value) {
                Some(TirValue::Number(v)) if v.is_finite() => {
                    from_file.push(key);
                    *v
                }
                _ => {
                    defaulted.push(key);
                    default
                }
            }
        };
        let (mass, _, iyy) = tyre.inertia();
        let mb = get("BELT_MASS", "INERTIA", 0.78 * mass);
        let ib = get("BELT_IYY", "INERTIA", 0.77 * iyy);
        let f_long = get("FREQ_LONG", "STRUCTURAL", 77.17);
        let f_wind = get("FREQ_WINDUP", "STRUCTURAL", 58.95);
        let z_long = get("DAMP_LONG", "STRUCTURAL", 0.056);
        let z_wind = get("DAMP_WINDUP", "STRUCTURAL", 0.05);
        let g = get("GRAVITY", "INERTIA", 0.0).abs();
        let name = tyre.name();
        for (k, v) in [
            ("BELT_MASS (or MASS)", mb),
            ("BELT_IYY (or IYY)", ib),
            ("FREQ_LONG", f_long),
            ("FREQ_WINDUP", f_wind),
        ] {
            if !(v > 0.0 && v.is_finite()) {
                return Err(RingError::NotPositive {
                    tyre: name.to_string(),
                    key: k,
                    value: v,
                });
            }
        }
        for (k, v) in [("DAMP_LONG", z_long), ("DAMP_WINDUP", z_wind)] {
            if !(0.0..2.0).contains(&v) {
                return Err(RingError::Damping {
                    tyre: name.to_string(),
                    key: k,
                    value: v,
                });
            }
        }
        let w_long = 2.0 * std::f64::consts::PI * f_long;
        let w_wind = 2.0 * std::f64::consts::PI * f_wind;
        let p = RingParameters {
            mass: mb,
            iyy: ib,
            c_translation: mb * w_long * w_long,
            k_translation: 2.0 * z_long * mb * w_long,
            c_rotation: ib * w_wind * w_wind,
            k_rotation: 2.0 * z_wind * ib * w_wind,
            gravity: g,
            from_file,
            defaulted,
        };
        // The residual spring must be positive: the belt stiffer than the whole tyre over
        // the loads the tyre carries (up to FZMAX, at least 2·FNOMIN).
        let fmax = tyre
            .validity_ranges()
            .fz
            .max
            .map_or(0.0, |l| l.value)
            .max(2.0 * tyre.nominal_load());
        let kmax = (0..=40)
            .map(|i| {
                let rho = tyre.static_deflection(fmax * i as f64 / 40.0);
                tyre.vertical_stiffness_at(rho)
            })
            .fold(0.0, f64::max);
        if !(p.c_translation > kmax) {
            return Err(RingError::BeltTooSoft {
                tyre: name.to_string(),
                belt_n_per_m: p.c_translation,
                tyre_n_per_m: kmax,
                load_n: fmax,
            });
        }
        Ok(p)
    }

    /// Closed-form frequencies [Hz] of the ring on the fixed rim, off the road:
    /// (translation √(c_b/m_b)/2π, rotation √(c_bθ/I_b)/2π).
    pub fn free_frequencies(&self) -> (f64, f64) {
        let tau = 2.0 * std::f64::consts::PI;
        (
            (self.c_translation / self.mass).sqrt() / tau,
            (self.c_rotation / self.iyy).sqrt() / tau,
        )
    }
}

/// A tyre with a rigid-ring belt: the point-contact model and its ring.
#[derive(Debug, Clone)]
pub struct RingTyre {
    /// The contact on the ring: the file's tyre with the residual tread spring.
    pub model: TyreModel,
    pub ring: RingParameters,
    /// k_tread / kx at FNOMIN (> 1: the tread is stiffer than the whole tyre).
    pub tread_scale: f64,
    /// The file's tyre as it is (the point-contact model, for comparisons).
    pub point: TyreModel,
}

/// Ring states relative to the rim (world axes: x forward, z up; θ about the spin axis,
/// positive like forward rolling), and the contact's transient states.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct RingState {
    pub x: f64,
    pub z: f64,
    pub theta: f64,
    pub vx: f64,
    pub vz: f64,
    pub omega: f64,
    pub contact: ContactState,
}

/// The rim's in-plane motion: centre (x forward, z up) [m], its velocity [m/s], its spin
/// rate [rad/s] (forward rolling > 0) and spin acceleration [rad/s²].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RimMotion {
    pub x: f64,
    pub z: f64,
    pub vx: f64,
    pub vz: f64,
    pub spin: f64,
    pub spin_rate: f64,
}

/// Road under the ring: effective height [m], its rate [m/s] and forward slope.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct RoadPoint {
    pub height: f64,
    pub rate: f64,
    pub slope: f64,
}

/// Forces of a step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RingOutput {
    /// The road contact on the ring (forces in contact axes, fz, fx, ...).
    pub contact: ContactOutput,
    /// Force of the belt on the rim (what a wheel-force transducer reads) [N]: (x, z).
    pub rim_force: (f64, f64),
    /// Torque of the belt on the rim about the spin axis [N m].
    pub rim_torque: f64,
}

impl RingTyre {
    pub fn new(model: TyreModel) -> Result<RingTyre, RingError> {
        let ring = RingParameters::from_model(&model)?;
        let fz0 = model.nominal_load();
        let rho = model.static_deflection(fz0);
        let kx = model.carcass_kx(fz0);
        let arm = model.effective_rolling_radius(rho, 0.0) * model.loaded_radius(rho);
        let belt = 1.0 / ring.c_translation + arm / ring.c_rotation;
        let tread = 1.0 / (1.0 / kx - belt);
        if !(tread > 0.0 && tread.is_finite()) {
            return Err(RingError::BeltTooCompliant {
                tyre: model.name().to_string(),
                belt_m_per_n: belt,
                tyre_m_per_n: 1.0 / kx,
            });
        }
        let tread_scale = tread / kx;
        Ok(RingTyre {
            model: model.clone().with_tread_x_scale(tread_scale),
            ring,
            tread_scale,
            point: model,
        })
    }

    /// Residual (tread) spring force at residual deflection ρ_r and spin Ω: the F with
    /// F = F_file(ρ_r + F/c_bz) (Newton on a function with slope 1 − k/c_bz > 0).
    pub fn residual_force(&self, rho_r: f64, omega: f64) -> f64 {
        let cb = self.ring.c_translation;
        let m = &self.model;
        if !(rho_r > 0.0) {
            return 0.0;
        }
        let mut f = m.vertical_spring_force(rho_r, 0.0, omega).max(0.0);
        for _ in 0..50 {
            let rho = rho_r + f / cb;
            let g = f - m.vertical_spring_force(rho, 0.0, omega);
            let k = m.vertical_stiffness_at(rho);
            let d = 1.0 - k / cb;
            let fnew = if d > 1e-6 { f - g / d } else { 0.5 * f };
            if (fnew - f).abs() < 1e-10 * (1.0 + f.abs()) {
                return fnew.max(0.0);
            }
            f = fnew.max(0.0);
        }
        f
    }

    /// The contact kinematics of the ring: the MF contact is evaluated at the whole tyre's
    /// deflection ρ_r + F/c_bz that carries the residual spring's force F (so Fz, the
    /// effective rolling radius and the slip stiffness see the load the ring carries).
    fn ring_kinematics(
        &self,
        st: &RingState,
        rim: &RimMotion,
        road: &RoadPoint,
    ) -> WheelKinematics {
        let spin = rim.spin + st.omega;
        let n_z = 1.0 / (1.0 + road.slope * road.slope).sqrt();
        let centre_z = rim.z + st.z;
        let rho_r = self.model.unloaded_radius() - (centre_z - road.height) * n_z;
        let f = self.residual_force(rho_r, spin);
        let drop = f / self.ring.c_translation / n_z;
        WheelKinematics {
            centre: Vector3::new(rim.x + st.x, 0.0, centre_z - drop),
            velocity: Vector3::new(rim.vx + st.vx, 0.0, rim.vz + st.vz),
            spin_axis: Vector3::y(),
            angular_velocity: Vector3::new(0.0, spin, 0.0),
            road_height: road.height,
            road_height_rate: road.rate,
            road_slope: road.slope,
        }
    }

    /// Forces now (pure function of the states).
    pub fn output(&self, st: &RingState, rim: &RimMotion, road: &RoadPoint) -> RingOutput {
        let kin = self.ring_kinematics(st, rim, road);
        let contact = self.model.contact(&st.contact, &kin);
        let r = &self.ring;
        RingOutput {
            contact,
            rim_force: (
                r.c_translation * st.x + r.k_translation * st.vx,
                r.c_translation * st.z + r.k_translation * st.vz,
            ),
            rim_torque: r.c_rotation * st.theta + r.k_rotation * st.omega,
        }
    }

    /// One step of dt: semi-implicit Euler of the ring (velocities from the forces now,
    /// then positions from the new velocities; stable for dt below 2/ω of the ring's
    /// fastest mode), and the contact's transient states with the same kinematics.
    pub fn step(
        &self,
        st: &mut RingState,
        rim: &RimMotion,
        road: &RoadPoint,
        dt: f64,
    ) -> RingOutput {
        let kin = self.ring_kinematics(st, rim, road);
        let contact = self.model.contact(&st.contact, &kin);
        let out = {
            let r = &self.ring;
            RingOutput {
                contact,
                rim_force: (
                    r.c_translation * st.x + r.k_translation * st.vx,
                    r.c_translation * st.z + r.k_translation * st.vz,
                ),
                rim_torque: r.c_rotation * st.theta + r.k_rotation * st.omega,
            }
        };
        let r = &self.ring;
        let ax = (contact.force.x - out.rim_force.0) / r.mass;
        let az = (contact.force.z - out.rim_force.1) / r.mass - r.gravity;
        // Absolute spin acceleration of the ring, less the rim's: the relative rate.
        let alpha = (contact.moment.y - out.rim_torque) / r.iyy - rim.spin_rate;
        st.vx += ax * dt;
        st.vz += az * dt;
        st.omega += alpha * dt;
        st.x += st.vx * dt;
        st.z += st.vz * dt;
        st.theta += st.omega * dt;
        self.model.advance(&mut st.contact, &kin, dt);
        out
    }

    /// The ring's static position on a level road under the rim at height `h` (no spin):
    /// z from the vertical balance c_bz·z = F − m_b·g (fixed point on the residual force).
    pub fn settle(&self, h: f64) -> RingState {
        let r = &self.ring;
        let mut z = 0.0;
        for _ in 0..200 {
            let rho_r = self.model.unloaded_radius() - (h + z);
            let f = self.residual_force(rho_r, 0.0);
            let zn = (f - r.mass * r.gravity) / r.c_translation;
            if (zn - z).abs() < 1e-14 {
                z = zn;
                break;
            }
            z = 0.5 * (z + zn);
        }
        RingState {
            z,
            ..Default::default()
        }
    }
}

/// One sample of a fixed-axle run ([`fixed_axle_run`]).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct AxleSample {
    pub t: f64,
    /// Distance travelled [m].
    pub s: f64,
    /// Force on the axle (rim), forward + and up + [N].
    pub fx: f64,
    pub fz: f64,
    /// Rim spin rate [rad/s].
    pub spin: f64,
    /// Ring displacement relative to the rim [m] and rotation [rad] (0 without a ring).
    pub ring_x: f64,
    pub ring_z: f64,
    pub ring_theta: f64,
}

/// A wheel on an axle held at height `h` above the road datum, moving forward at `speed`,
/// its rim free to spin with inertia `rim_iyy` (rolling freely, no torque), over the road
/// `road(s) = (effective height, forward slope)`; `ring` selects the rigid-ring belt,
/// else the point-contact tyre (the contact on the rim, its spin inertia the rim's). The
/// rim starts spinning at speed / Re; returns one sample per `every` steps.
#[allow(clippy::too_many_arguments)]
pub fn fixed_axle_run(
    tyre: &RingTyre,
    ring: bool,
    h: f64,
    speed: f64,
    rim_iyy: f64,
    road: &dyn Fn(f64) -> (f64, f64),
    duration: f64,
    dt: f64,
    every: usize,
) -> Vec<AxleSample> {
    let m = &tyre.model;
    let rho0 = m.unloaded_radius() - h;
    let mut spin = speed / m.effective_rolling_radius(rho0, speed / m.unloaded_radius());
    let mut st = if ring {
        tyre.settle(h)
    } else {
        RingState::default()
    };
    let mut point = ContactState::default();
    let n = (duration / dt).round() as usize;
    let mut out = Vec::with_capacity(n / every.max(1) + 1);
    let mut prev_h = road(0.0).0;
    for k in 0..n {
        let t = k as f64 * dt;
        let s = speed * t;
        let (hr, slope) = road(s);
        let rate = if k == 0 { 0.0 } else { (hr - prev_h) / dt };
        prev_h = hr;
        let rp = RoadPoint {
            height: hr,
            rate,
            slope,
        };
        let (fx, fz, torque) = if ring {
            let rim = RimMotion {
                x: s,
                z: h,
                vx: speed,
                vz: 0.0,
                spin,
                spin_rate: 0.0,
            };
            // The rim's spin acceleration from the belt's torque (explicit, like the ring).
            let o = tyre.output(&st, &rim, &rp);
            let spin_rate = o.rim_torque / rim_iyy;
            let rim = RimMotion { spin_rate, ..rim };
            let o = tyre.step(&mut st, &rim, &rp, dt);
            (o.rim_force.0, o.rim_force.1, o.rim_torque)
        } else {
            let kin = WheelKinematics {
                centre: Vector3::new(s, 0.0, h),
                velocity: Vector3::new(speed, 0.0, 0.0),
                spin_axis: Vector3::y(),
                angular_velocity: Vector3::new(0.0, spin, 0.0),
                road_height: hr,
                road_height_rate: rate,
                road_slope: slope,
            };
            let p = &tyre.point;
            let o = p.contact(&point, &kin);
            p.advance(&mut point, &kin, dt);
            (o.force.x, o.force.z, o.moment.y)
        };
        if k % every.max(1) == 0 {
            out.push(AxleSample {
                t,
                s,
                fx,
                fz,
                spin,
                ring_x: st.x,
                ring_z: st.z,
                ring_theta: st.theta,
            });
        }
        spin += torque / rim_iyy * dt;
    }
    out
}

/// The ring of a tyre on a wheel moving in 3D (the vehicle simulation): the ring's x, z
/// are along the wheel plane's forward and radial-up directions (forward = spin × z, up =
/// forward × spin), θ about the spin axis. The road acts on the ring through the MF
/// contact; out of the wheel plane (Fy, Mx, Mz) the ring is rigid and passes the contact's
/// forces to the wheel.
impl RingTyre {
    /// The wheel plane's forward and radial-up unit vectors and the spin axis.
    fn wheel_axes(kin: &WheelKinematics) -> (Vector3<f64>, Vector3<f64>, Vector3<f64>) {
        let s = kin.spin_axis.try_normalize(1e-12).unwrap_or(Vector3::y());
        let xf = s
            .cross(&Vector3::z())
            .try_normalize(1e-6)
            .unwrap_or(Vector3::x());
        (xf, xf.cross(&s), s)
    }

    /// The contact kinematics of the ring on the wheel `kin` (road from `kin`), the ring
    /// centre and the residual load.
    fn ring_on_wheel(
        &self,
        st: &RingState,
        kin: &WheelKinematics,
    ) -> (WheelKinematics, Vector3<f64>) {
        let (xf, zc, s) = Self::wheel_axes(kin);
        let centre = kin.centre + st.x * xf + st.z * zc;
        let spin = kin.angular_velocity.dot(&s) + st.omega;
        // Residual deflection from the ring centre, as the contact measures it.
        let x0 = s.cross(&Vector3::z()).try_normalize(1e-6);
        let n = match x0 {
            Some(x0) if kin.road_slope != 0.0 && kin.road_slope.is_finite() => {
                (Vector3::z() - kin.road_slope * x0).normalize()
            }
            _ => Vector3::z(),
        };
        let cosg = zc.dot(&n).max(1e-6);
        let rho_r = self.model.unloaded_radius() - (centre.z - kin.road_height) * n.z / cosg;
        let f = self.residual_force(rho_r, spin);
        let drop = f / self.ring.c_translation * cosg / n.z;
        let k = WheelKinematics {
            centre: centre - drop * Vector3::z(),
            velocity: kin.velocity + st.vx * xf + st.vz * zc,
            spin_axis: kin.spin_axis,
            angular_velocity: kin.angular_velocity + st.omega * s,
            ..*kin
        };
        (k, centre)
    }

    /// Forces on the wheel now: the belt springs in the wheel plane plus the contact's
    /// out-of-plane forces, as a [`ContactOutput`] whose `force` and `moment` (about the
    /// wheel centre) act on the wheel and whose other fields are the ring's contact.
    pub fn wheel_output(&self, st: &RingState, kin: &WheelKinematics) -> ContactOutput {
        let (k, centre) = self.ring_on_wheel(st, kin);
        let o = self.model.contact(&st.contact, &k);
        let (xf, zc, s) = Self::wheel_axes(kin);
        let r = &self.ring;
        let m_ring = o.moment + (k.centre - centre).cross(&o.force);
        let f_out = o.force - o.force.dot(&xf) * xf - o.force.dot(&zc) * zc;
        let m_out = m_ring - m_ring.dot(&s) * s;
        let belt = (r.c_translation * st.x + r.k_translation * st.vx) * xf
            + (r.c_translation * st.z + r.k_translation * st.vz) * zc;
        let torque = (r.c_rotation * st.theta + r.k_rotation * st.omega) * s;
        ContactOutput {
            force: belt + f_out,
            moment: torque + m_out + (centre - kin.centre).cross(&f_out),
            ..o
        }
    }

    /// Advance the ring and its contact states over `dt` in `n` sub-steps with the wheel's
    /// motion `kin` (at the end of the step) held. `accel` (linear, angular) [m/s², rad/s²]
    /// is the wheel's velocity change over the step / dt: the ring's velocities are
    /// relative to the wheel, so they lose the whole change at once, as the wheel moved
    /// with its new velocity over the whole step (symplectic Euler).
    pub fn wheel_advance(
        &self,
        st: &mut RingState,
        kin: &WheelKinematics,
        accel: (Vector3<f64>, Vector3<f64>),
        gravity: f64,
        dt: f64,
        n: usize,
    ) {
        let (xf, zc, s) = Self::wheel_axes(kin);
        let r = &self.ring;
        let h = dt / n.max(1) as f64;
        st.vx -= accel.0.dot(&xf) * dt;
        st.vz -= accel.0.dot(&zc) * dt;
        st.omega -= accel.1.dot(&s) * dt;
        for _ in 0..n.max(1) {
            let (k, centre) = self.ring_on_wheel(st, kin);
            let o = self.model.contact(&st.contact, &k);
            let m_ring = o.moment + (k.centre - centre).cross(&o.force);
            let fb_x = r.c_translation * st.x + r.k_translation * st.vx;
            let fb_z = r.c_translation * st.z + r.k_translation * st.vz;
            let tb = r.c_rotation * st.theta + r.k_rotation * st.omega;
            let g = -gravity * Vector3::z();
            let ax = (o.force.dot(&xf) - fb_x) / r.mass + g.dot(&xf);
            let az = (o.force.dot(&zc) - fb_z) / r.mass + g.dot(&zc);
            let alpha = (m_ring.dot(&s) - tb) / r.iyy;
            st.vx += ax * h;
            st.vz += az * h;
            st.omega += alpha * h;
            st.x += st.vx * h;
            st.z += st.vz * h;
            st.theta += st.omega * h;
            let (k, _) = self.ring_on_wheel(st, kin);
            self.model.advance(&mut st.contact, &k, h);
        }
    }
}
