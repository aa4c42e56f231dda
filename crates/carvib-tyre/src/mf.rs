//! The Magic Formula (steady-state forces and moments at the contact point).
//!
//! Equations: H. B. Pacejka, *Tire and Vehicle Dynamics*, 3rd ed. (2012), section 4.3.2,
//! eqs. (4.E1)-(4.E78) (MF 6.1 as in the MF-Tyre 6.1 documentation); MF 5.2 / PAC2002 files
//! use the MF 5.2 variants where they differ (camber in SHy via PHY3, Bt via QBZ4, Dt via
//! QDZ3·γ, Dr without QDZ10/11, Mx without QSX4.., My ∝ Fz). Turn slip is not modelled
//! (all ζ = 1). ISO-W (TYDEX) contact axes: x forward, y left, z up; κ = −Vsx/|Vcx|,
//! α = atan(Vcy/|Vcx|) (ISO 8855 / MF-Tyre sign: files have PKY1 < 0 so that Fy opposes the
//! lateral sliding), γ = asin(spin_axis·z): positive = top of the wheel tilted to the right.

use crate::params::{Coeffs, MfVersion};

/// Inputs of one steady-state evaluation.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct MfInput {
    /// Vertical load [N] (≥ 0).
    pub fz: f64,
    /// Longitudinal slip [-].
    pub kappa: f64,
    /// Slip angle [rad].
    pub alpha: f64,
    /// Inclination (camber) angle [rad].
    pub gamma: f64,
    /// Forward speed of the wheel centre [m/s] (only My and the sign of the trail use it).
    pub vx: f64,
    /// Inflation pressure [Pa]; `None` = INFLPRES of the file.
    pub pressure: Option<f64>,
    /// Factor replacing sgn(Vcx) in the trail and residual torque (Dt, Dr); `None` = the
    /// book's sgn(Vcx) with +1 at standstill. The contact passes a smooth value that is 0
    /// at standstill (no pneumatic trail without rolling, no sign flip as Vx crosses 0).
    pub direction: Option<f64>,
}

/// Forces [N] and moments [Nm] in the contact-point axes (ISO-W), plus by-products.
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize)]
pub struct MfOutput {
    pub fx: f64,
    pub fy: f64,
    pub fz: f64,
    pub mx: f64,
    pub my: f64,
    pub mz: f64,
    /// Pure-slip values.
    pub fx0: f64,
    pub fy0: f64,
    pub mz0: f64,
    /// Longitudinal slip stiffness dFx0/dκ [N] and cornering stiffness dFy0/dα [N/rad].
    pub kxk: f64,
    pub kya: f64,
    /// Peak friction coefficients.
    pub mux: f64,
    pub muy: f64,
    /// Pneumatic trail [m].
    pub trail: f64,
    /// Pure-slip shape parameters (B, C, E; E at positive slip) of Fx0 and Fy0.
    pub bx: f64,
    pub cx: f64,
    pub ex: f64,
    pub by: f64,
    pub cy: f64,
    pub ey: f64,
}

const EPS: f64 = 1e-9;

fn sgn(x: f64) -> f64 {
    if x > 0.0 {
        1.0
    } else if x < 0.0 {
        -1.0
    } else {
        0.0
    }
}

/// Sign-preserving "+ ε" used in the MF denominators.
fn nz(x: f64) -> f64 {
    if x >= 0.0 {
        x + EPS
    } else {
        x - EPS
    }
}

/// The Magic Formula core sin(C atan(Bx − E(Bx − atan Bx))).
#[inline]
pub(crate) fn mf_sin(b: f64, c: f64, e: f64, x: f64) -> f64 {
    let bx = b * x;
    (c * (bx - e * (bx - bx.atan())).atan()).sin()
}

#[inline]
fn mf_cos(b: f64, c: f64, e: f64, x: f64) -> f64 {
    let bx = b * x;
    (c * (bx - e * (bx - bx.atan())).atan()).cos()
}

/// The operating point in the Magic Formula's normalised quantities, shared by every
/// force and moment (4.E1 - 4.E8).
struct Point {
    mf6: bool,
    fz: f64,
    r0: f64,
    /// Fz0' (4.E1).
    fz0p: f64,
    /// dfz (4.E2a).
    dfz: f64,
    /// Inflation pressure used [Pa].
    p: f64,
    /// dpi (4.E2b), 0 for MF 5.2.
    dpi: f64,
    kappa: f64,
    /// α* (4.E3), forward rolling.
    alpha_s: f64,
    gamma: f64,
    /// γ* (4.E4).
    gs: f64,
    cos_a: f64,
    /// sgn(Vcx), forward at standstill.
    sv: f64,
    lmux_s: f64,
    lmuy_s: f64,
    lmux_p: f64,
    lmuy_p: f64,
}

impl Point {
    fn new(c: &Coeffs, ver: MfVersion, inp: &MfInput, fz: f64) -> Point {
        let mf6 = ver.is_mf6();
        let r0 = c.UNLOADED_RADIUS;
        let fz0p = c.FNOMIN * c.LFZO; // Fz0' (4.E1)
        let dfz = (fz - fz0p) / fz0p; // (4.E2a)
        let p = inp.pressure.unwrap_or(c.INFLPRES);
        let dpi = if mf6 && c.NOMPRES > 0.0 && p > 0.0 {
            (p - c.NOMPRES) / c.NOMPRES // (4.E2b)
        } else {
            0.0
        };
        let gamma = inp.gamma;
        // Composite friction scaling (4.E7/4.E8), no speed decay (LMUV) at the contact
        // speeds here.
        let amu = 10.0;
        let lmux_s = c.LMUX;
        let lmuy_s = c.LMUY;
        let lmux_p = if mf6 {
            amu * lmux_s / (1.0 + (amu - 1.0) * lmux_s)
        } else {
            lmux_s
        };
        let lmuy_p = if mf6 {
            amu * lmuy_s / (1.0 + (amu - 1.0) * lmuy_s)
        } else {
            lmuy_s
        };
        Point {
            mf6,
            fz,
            r0,
            fz0p,
            dfz,
            p,
            dpi,
            kappa: inp.kappa,
            alpha_s: inp.alpha.tan(),
            gamma,
            gs: if mf6 { gamma.sin() } else { gamma }, // γ* (4.E4)
            cos_a: inp.alpha.cos(),
            sv: inp
                .direction
                .unwrap_or(if inp.vx < 0.0 { -1.0 } else { 1.0 }),
            lmux_s,
            lmuy_s,
            lmux_p,
            lmuy_p,
        }
    }
}

/// Pure longitudinal slip (4.E9 - 4.E18).
struct PureLongitudinal {
    cx: f64,
    mux: f64,
    kxk: f64,
    bx: f64,
    fx0: f64,
}

fn pure_longitudinal(c: &Coeffs, q: &Point) -> PureLongitudinal {
    let Point {
        fz,
        dfz,
        dpi,
        kappa,
        gamma,
        lmux_s,
        lmux_p,
        ..
    } = *q;
    let cx = c.PCX1 * c.LCX;
    let mux = (c.PDX1 + c.PDX2 * dfz)
        * (1.0 + c.PPX3 * dpi + c.PPX4 * dpi * dpi)
        * (1.0 - c.PDX3 * gamma * gamma)
        * lmux_s;
    let dx = mux * fz;
    let kxk = fz
        * (c.PKX1 + c.PKX2 * dfz)
        * (c.PKX3 * dfz).exp()
        * (1.0 + c.PPX1 * dpi + c.PPX2 * dpi * dpi)
        * c.LKX;
    let bx = kxk / nz(cx * dx);
    let shx = (c.PHX1 + c.PHX2 * dfz) * c.LHX;
    let svx = fz * (c.PVX1 + c.PVX2 * dfz) * c.LVX * lmux_p;
    let kx = kappa + shx;
    let ex =
        ((c.PEX1 + c.PEX2 * dfz + c.PEX3 * dfz * dfz) * (1.0 - c.PEX4 * sgn(kx)) * c.LEX).min(1.0);
    let fx0 = dx * mf_sin(bx, cx, ex, kx) + svx;
    PureLongitudinal {
        cx,
        mux,
        kxk,
        bx,
        fx0,
    }
}

/// Pure lateral slip (4.E19 - 4.E30).
struct PureLateral {
    cy: f64,
    muy: f64,
    kya: f64,
    /// Kyα + ε (sign kept), the denominator of the shifts.
    kya_p: f64,
    by: f64,
    svy: f64,
    shy: f64,
    fy0: f64,
}

fn pure_lateral(c: &Coeffs, q: &Point) -> PureLateral {
    let Point {
        mf6,
        fz,
        fz0p,
        dfz,
        dpi,
        alpha_s,
        gamma,
        gs,
        lmuy_s,
        lmuy_p,
        ..
    } = *q;
    let cy = c.PCY1 * c.LCY;
    let muy = (c.PDY1 + c.PDY2 * dfz)
        * (1.0 + c.PPY3 * dpi + c.PPY4 * dpi * dpi)
        * (1.0 - c.PDY3 * gs * gs)
        * lmuy_s;
    let dy = muy * fz;
    let kya = c.PKY1
        * fz0p
        * (1.0 + c.PPY1 * dpi)
        * (1.0 - c.PKY3 * gs.abs())
        * (c.PKY4 * (fz / fz0p / ((c.PKY2 + c.PKY5 * gs * gs) * (1.0 + c.PPY2 * dpi))).atan())
            .sin()
        * c.LKY;
    let kya_p = nz(kya);
    let by = kya / nz(cy * dy);
    let svyg = fz * (c.PVY3 + c.PVY4 * dfz) * gs * c.LKYC * lmuy_p;
    let svy = fz * (c.PVY1 + c.PVY2 * dfz) * c.LVY * lmuy_p + svyg;
    let shy = if mf6 {
        let kyg0 = fz * (c.PKY6 + c.PKY7 * dfz) * (1.0 + c.PPY5 * dpi) * c.LKYC;
        (c.PHY1 + c.PHY2 * dfz) * c.LHY + (kyg0 * gs - svyg) / kya_p
    } else {
        (c.PHY1 + c.PHY2 * dfz) * c.LHY + c.PHY3 * gamma * c.LKYC
    };
    let ay = alpha_s + shy;
    let ey = ((c.PEY1 + c.PEY2 * dfz)
        * (1.0 + c.PEY5 * gs * gs - (c.PEY3 + c.PEY4 * gs) * sgn(ay))
        * c.LEY)
        .min(1.0);
    let fy0 = dy * mf_sin(by, cy, ey, ay) + svy;
    PureLateral {
        cy,
        muy,
        kya,
        kya_p,
        by,
        svy,
        shy,
        fy0,
    }
}

/// Pneumatic trail and residual moment factors (4.E31 - 4.E49): the slip angles they are
/// evaluated at and their B, C, D, E.
struct Trail {
    at: f64,
    ar: f64,
    bt: f64,
    ct: f64,
    dt: f64,
    et: f64,
    br: f64,
    dr: f64,
}

fn trail(c: &Coeffs, q: &Point, lat: &PureLateral) -> Trail {
    let Point {
        mf6,
        fz,
        r0,
        fz0p,
        dfz,
        dpi,
        alpha_s,
        gamma,
        gs,
        cos_a,
        sv,
        lmuy_s,
        ..
    } = *q;
    let (shy, svy, kya_p, by, cy) = (lat.shy, lat.svy, lat.kya_p, lat.by, lat.cy);
    let sht = c.QHZ1 + c.QHZ2 * dfz + (c.QHZ3 + c.QHZ4 * dfz) * gs;
    let at = alpha_s + sht;
    let shf = shy + svy / kya_p;
    let ar = alpha_s + shf;
    let bt = if mf6 {
        (c.QBZ1 + c.QBZ2 * dfz + c.QBZ3 * dfz * dfz) * (1.0 + c.QBZ5 * gs.abs() + c.QBZ6 * gs * gs)
    } else {
        (c.QBZ1 + c.QBZ2 * dfz + c.QBZ3 * dfz * dfz) * (1.0 + c.QBZ4 * gamma + c.QBZ5 * gamma.abs())
    } * c.LKY
        / lmuy_s;
    let ct = c.QCZ1;
    let dt0 = fz * (r0 / fz0p) * (c.QDZ1 + c.QDZ2 * dfz) * (1.0 - c.PPZ1 * dpi) * c.LTR * sv;
    let dt = if mf6 {
        dt0 * (1.0 + c.QDZ3 * gs.abs() + c.QDZ4 * gs * gs)
    } else {
        dt0 * (1.0 + c.QDZ3 * gamma + c.QDZ4 * gamma * gamma)
    };
    let et = ((c.QEZ1 + c.QEZ2 * dfz + c.QEZ3 * dfz * dfz)
        * (1.0 + (c.QEZ4 + c.QEZ5 * gs) * (2.0 / std::f64::consts::PI) * (bt * ct * at).atan()))
    .min(1.0);
    let br = c.QBZ9 * c.LKY / lmuy_s + c.QBZ10 * by * cy;
    let dr = if mf6 {
        fz * r0
            * ((c.QDZ6 + c.QDZ7 * dfz) * c.LRES
                + ((c.QDZ8 + c.QDZ9 * dfz) * (1.0 + c.PPZ2 * dpi)
                    + (c.QDZ10 + c.QDZ11 * dfz) * gs.abs())
                    * gs
                    * c.LKZC)
            * lmuy_s
            * sv
            * cos_a
    } else {
        fz * r0
            * ((c.QDZ6 + c.QDZ7 * dfz) * c.LRES + (c.QDZ8 + c.QDZ9 * dfz) * gamma * c.LKZC)
            * lmuy_s
            * sv
            * cos_a
    };
    Trail {
        at,
        ar,
        bt,
        ct,
        dt,
        et,
        br,
        dr,
    }
}

/// Combined slip (4.E50 - 4.E78): (Fx, Fy, F'y = Fy − SVyk, trail t, Mz).
fn combined(
    c: &Coeffs,
    q: &Point,
    lon: &PureLongitudinal,
    lat: &PureLateral,
    tr: &Trail,
) -> (f64, f64, f64, f64) {
    let Point {
        fz,
        r0,
        fz0p,
        dfz,
        kappa,
        alpha_s,
        gs,
        cos_a,
        ..
    } = *q;
    let (muy, fy0, kya_p) = (lat.muy, lat.fy0, lat.kya_p);
    let Trail {
        at,
        ar,
        bt,
        ct,
        dt,
        et,
        br,
        dr,
    } = *tr;
    let bxa = (c.RBX1 + c.RBX3 * gs * gs) * (c.RBX2 * kappa).atan().cos() * c.LXAL;
    let cxa = c.RCX1;
    let exa = (c.REX1 + c.REX2 * dfz).min(1.0);
    let shxa = c.RHX1;
    let a_s = alpha_s + shxa;
    let gxa = mf_cos(bxa, cxa, exa, a_s) / mf_cos(bxa, cxa, exa, shxa);
    let fx = gxa * lon.fx0;

    let dvyk = muy * fz * (c.RVY1 + c.RVY2 * dfz + c.RVY3 * gs) * (c.RVY4 * alpha_s).atan().cos();
    let svyk = dvyk * (c.RVY5 * (c.RVY6 * kappa).atan()).sin() * c.LVYKA;
    let shyk = c.RHY1 + c.RHY2 * dfz;
    let eyk = (c.REY1 + c.REY2 * dfz).min(1.0);
    let cyk = c.RCY1;
    let byk = (c.RBY1 + c.RBY4 * gs * gs) * (c.RBY2 * (alpha_s - c.RBY3)).atan().cos() * c.LYKA;
    let ks = kappa + shyk;
    let gyk = mf_cos(byk, cyk, eyk, ks) / mf_cos(byk, cyk, eyk, shyk);
    let fy_p = gyk * fy0; // F'y = Fy − SVyk (4.E74)
    let fy = fy_p + svyk;

    let kr = lon.kxk / kya_p;
    let at_eq = (at * at + kr * kr * kappa * kappa).sqrt() * sgn(at);
    let ar_eq = (ar * ar + kr * kr * kappa * kappa).sqrt() * sgn(ar);
    let s = r0 * (c.SSZ1 + c.SSZ2 * (fy / fz0p) + (c.SSZ3 + c.SSZ4 * dfz) * gs) * c.LS;
    let t = dt * mf_cos(bt, ct, et, at_eq) * cos_a;
    let mzr = dr * (br * ar_eq).atan().cos() * cos_a;
    let mz = -t * fy_p + mzr + s * fx;
    (fx, fy, t, mz)
}

/// Overturning moment Mx at lateral force `fy`.
fn overturning(c: &Coeffs, ver: MfVersion, q: &Point, fy: f64) -> f64 {
    let Point {
        mf6,
        fz,
        r0,
        fz0p,
        dpi,
        gamma,
        ..
    } = *q;
    if mf6 {
        r0 * fz
            * c.LMX
            * (c.QSX1 * c.LVMX - c.QSX2 * gamma * (1.0 + c.PPMX1 * dpi)
                + c.QSX3 * fy / fz0p
                + c.QSX4
                    * (c.QSX5 * ((c.QSX6 * fz / fz0p).powi(2)).atan()).cos()
                    * (c.QSX7 * gamma + c.QSX8 * (c.QSX9 * fy / fz0p).atan()).sin()
                + c.QSX10 * (c.QSX11 * fz / fz0p).atan() * gamma)
            // MF 6.2 (MF-Tyre/MF-Swift 6.2 equation manual): + R0·λMx·(Fy(QSX13 +
            // QSX14|γ|) − Fz·QSX12·γ|γ|); the three are 0 in MF 6.1 files.
            + if ver == MfVersion::Mf62 {
                r0 * c.LMX * (fy * (c.QSX13 + c.QSX14 * gamma.abs()) - fz * c.QSX12 * gamma * gamma.abs())
            } else {
                0.0
            }
    } else {
        r0 * fz * (c.QSX1 * c.LVMX - c.QSX2 * gamma + c.QSX3 * fy / fz0p) * c.LMX
    }
}

/// Rolling resistance moment My at forward speed `vx` and longitudinal force `fx`.
fn rolling_resistance(c: &Coeffs, q: &Point, vx: f64, fx: f64) -> f64 {
    let Point {
        mf6,
        fz,
        r0,
        fz0p,
        p,
        gamma,
        ..
    } = *q;
    let vr = vx / c.LONGVL;
    // Rolling resistance vanishes smoothly at standstill (tanh over VXLOW).
    let roll_sign = (vx / c.VXLOW.max(1e-3)).tanh();
    if mf6 {
        let pr = if c.NOMPRES > 0.0 && p > 0.0 {
            p / c.NOMPRES
        } else {
            1.0
        };
        -r0 * fz0p
            * c.LMY
            * (c.QSY1 * roll_sign
                + c.QSY2 * fx / fz0p
                + c.QSY3 * vr.abs() * roll_sign
                + c.QSY4 * vr.powi(4) * roll_sign
                + (c.QSY5 + c.QSY6 * fz / fz0p) * gamma * gamma * roll_sign)
            * (fz / fz0p).powf(c.QSY7)
            * pr.powf(c.QSY8)
    } else {
        -r0 * fz
            * c.LMY
            * (c.QSY1 * roll_sign
                + c.QSY2 * fx / fz0p
                + c.QSY3 * vr.abs() * roll_sign
                + c.QSY4 * vr.powi(4) * roll_sign)
    }
}

/// Evaluate the Magic Formula. `cos_alpha` replaces cos'α = Vcx/|Vc| (the caller passes the
/// cosine of the (transient) slip angle so the moments stay defined at standstill).
/// Phases: the normalised operating point, pure longitudinal and lateral slip, the trail
/// factors, combined slip, then the overturning and rolling-resistance moments.
pub fn evaluate(c: &Coeffs, ver: MfVersion, inp: &MfInput) -> MfOutput {
    let fz = inp.fz.max(0.0);
    if fz <= 0.0 {
        return MfOutput::default();
    }
    let q = Point::new(c, ver, inp, fz);
    let lon = pure_longitudinal(c, &q);
    let lat = pure_lateral(c, &q);
    let tr = trail(c, &q, &lat);
    // Pure aligning moment (4.E31 - 4.E49).
    let t0 = tr.dt * mf_cos(tr.bt, tr.ct, tr.et, tr.at) * q.cos_a;
    let mzr0 = tr.dr * (tr.br * tr.ar).atan().cos() * q.cos_a;
    let mz0 = -t0 * lat.fy0 + mzr0;
    let (fx, fy, t, mz) = combined(c, &q, &lon, &lat, &tr);
    let mx = overturning(c, ver, &q, fy);
    let my = rolling_resistance(c, &q, inp.vx, fx);
    let (dfz, gs) = (q.dfz, q.gs);
    MfOutput {
        fx,
        fy,
        fz,
        mx,
        my,
        mz,
        fx0: lon.fx0,
        fy0: lat.fy0,
        mz0,
        kxk: lon.kxk,
        kya: lat.kya,
        mux: lon.mux,
        muy: lat.muy,
        trail: t,
        bx: lon.bx,
        cx: lon.cx,
        ex: ((c.PEX1 + c.PEX2 * dfz + c.PEX3 * dfz * dfz) * (1.0 - c.PEX4) * c.LEX).min(1.0),
        by: lat.by,
        cy: lat.cy,
        ey: ((c.PEY1 + c.PEY2 * dfz) * (1.0 + c.PEY5 * gs * gs - (c.PEY3 + c.PEY4 * gs)) * c.LEY)
            .min(1.0),
    }
}

/// The slip x ≥ 0 at which Dsin(C atan(Bx − E(Bx − atan Bx))) peaks (for C > 1), else `None`.
pub(crate) fn peak_slip(b: f64, c: f64, e: f64) -> Option<f64> {
    if !(c > 1.0) || !(b > 0.0) || !(e < 1.0) {
        return None;
    }
    let target = (std::f64::consts::PI / (2.0 * c)).tan();
    // y(x) = Bx − E(Bx − atan Bx) is increasing for E < 1; bisection on x.
    let y = |x: f64| b * x - e * (b * x - (b * x).atan());
    let mut hi = 1.0 / b;
    let mut n = 0;
    while y(hi) < target && n < 200 {
        hi *= 2.0;
        n += 1;
    }
    let mut lo = 0.0;
    for _ in 0..60 {
        let m = 0.5 * (lo + hi);
        if y(m) < target {
            lo = m
        } else {
            hi = m
        }
    }
    Some(0.5 * (lo + hi))
}
