#!/usr/bin/env python3
"""Independent oracle for the carvib-tyre Magic Formula tests.

Written directly from the published equations (Pacejka, Tire and Vehicle Dynamics, 3rd ed.,
section 4.3.2, eqs. 4.E1-4.E78, MF 6.1; MF 5.2 variants for PAC2002 / FITTYP 5), with its
own minimal .tir reader. It shares no code with the Rust crate. Turn slip off (zeta = 1),
LMUV = 0, forward rolling (sgn Vcx = +1, cos'alpha = cos alpha).

Usage: python3 mf_oracle.py   (prints the reference values pasted into tests/oracle_values.rs)
"""
import math
import os
import re

HERE = os.path.dirname(os.path.abspath(__file__))
DATA = os.path.join(HERE, "..", "data")
SCENES = os.path.join(HERE, "..", "..", "..", "..", "scenes", "tyres")


def read_tir(path):
    """Return {KEY: value} (numbers only, sections ignored) and the format string."""
    d = {}
    fmt = ""
    for raw in open(path, encoding="latin-1").read().splitlines():
        s = raw.strip()
        if not s or s[0] in "!$[{" or "=" not in s:
            continue
        k, v = s.split("=", 1)
        k = k.strip().upper()
        v = v.strip()
        if v[0] in "'\"":
            q = v[0]
            val = v[1:].split(q)[0]
            if k == "PROPERTY_FILE_FORMAT":
                fmt = val
            continue
        v = re.split(r"[$!\s]", v)[0]
        d[k] = float(v)
    return d, fmt


SCALING = "LFZO LCX LMUX LEX LKX LHX LVX LCY LMUY LEY LKY LKYC LKZC LHY LVY LTR LRES LXAL LYKA LVYKA LS LMX LVMX LMY".split()


class P:
    def __init__(self, d):
        self.d = d

    def __getattr__(self, k):
        if k in self.d:
            return self.d[k]
        if k in SCALING:
            return 1.0
        if k == "PKY4":
            return 2.0
        if k == "QRE0":
            return 1.0
        return 0.0


def sign(x):
    return (x > 0) - (x < 0)


def mf(path, Fz, kappa, alpha, gamma, Vx):
    d, fmt = read_tir(path)
    p = P(d)
    mf6 = not ("PAC2002" in fmt.upper() or p.FITTYP in (5.0, 52.0))
    R0 = p.UNLOADED_RADIUS
    Fz0 = p.FNOMIN
    Fz0p = Fz0 * p.LFZO                                   # 4.E1
    dfz = (Fz - Fz0p) / Fz0p                              # 4.E2a
    if mf6 and p.NOMPRES > 0:
        pi = p.INFLPRES if p.INFLPRES > 0 else p.NOMPRES
        dpi = (pi - p.NOMPRES) / p.NOMPRES                # 4.E2b
    else:
        pi, dpi = 0.0, 0.0
    a_ = math.tan(alpha)                                  # 4.E3
    g_ = math.sin(gamma) if mf6 else gamma                # 4.E4
    eps = 1e-9
    A = 10.0
    LMUXs, LMUYs = p.LMUX, p.LMUY                         # 4.E7 (LMUV = 0)
    if mf6:
        LMUXp = A * LMUXs / (1 + (A - 1) * LMUXs)         # 4.E8
        LMUYp = A * LMUYs / (1 + (A - 1) * LMUYs)
    else:
        LMUXp, LMUYp = LMUXs, LMUYs

    # --- Fx0: 4.E9-4.E18
    Cx = p.PCX1 * p.LCX
    mux = (p.PDX1 + p.PDX2 * dfz) * (1 + p.PPX3 * dpi + p.PPX4 * dpi ** 2) * (1 - p.PDX3 * gamma ** 2) * LMUXs
    Dx = mux * Fz
    SHx = (p.PHX1 + p.PHX2 * dfz) * p.LHX
    kx = kappa + SHx
    Ex = (p.PEX1 + p.PEX2 * dfz + p.PEX3 * dfz ** 2) * (1 - p.PEX4 * sign(kx)) * p.LEX
    Ex = min(Ex, 1.0)
    Kxk = Fz * (p.PKX1 + p.PKX2 * dfz) * math.exp(p.PKX3 * dfz) * (1 + p.PPX1 * dpi + p.PPX2 * dpi ** 2) * p.LKX
    Bx = Kxk / (Cx * Dx + (eps if Cx * Dx >= 0 else -eps))
    SVx = Fz * (p.PVX1 + p.PVX2 * dfz) * p.LVX * LMUXp
    Fx0 = Dx * math.sin(Cx * math.atan(Bx * kx - Ex * (Bx * kx - math.atan(Bx * kx)))) + SVx

    # --- Fy0: 4.E19-4.E30
    Cy = p.PCY1 * p.LCY
    muy = (p.PDY1 + p.PDY2 * dfz) * (1 + p.PPY3 * dpi + p.PPY4 * dpi ** 2) * (1 - p.PDY3 * g_ ** 2) * LMUYs
    Dy = muy * Fz
    Kya = (p.PKY1 * Fz0p * (1 + p.PPY1 * dpi) * (1 - p.PKY3 * abs(g_))
           * math.sin(p.PKY4 * math.atan((Fz / Fz0p) / ((p.PKY2 + p.PKY5 * g_ ** 2) * (1 + p.PPY2 * dpi)))) * p.LKY)
    Kyap = Kya + (eps if Kya >= 0 else -eps)
    SVyg = Fz * (p.PVY3 + p.PVY4 * dfz) * g_ * p.LKYC * LMUYp
    SVy = Fz * (p.PVY1 + p.PVY2 * dfz) * p.LVY * LMUYp + SVyg
    if mf6:
        Kyg0 = Fz * (p.PKY6 + p.PKY7 * dfz) * (1 + p.PPY5 * dpi) * p.LKYC
        SHy = (p.PHY1 + p.PHY2 * dfz) * p.LHY + (Kyg0 * g_ - SVyg) / Kyap
    else:
        SHy = (p.PHY1 + p.PHY2 * dfz) * p.LHY + p.PHY3 * gamma * p.LKYC
    ay = a_ + SHy
    Ey = (p.PEY1 + p.PEY2 * dfz) * (1 + p.PEY5 * g_ ** 2 - (p.PEY3 + p.PEY4 * g_) * sign(ay)) * p.LEY
    Ey = min(Ey, 1.0)
    By = Kya / (Cy * Dy + (eps if Cy * Dy >= 0 else -eps))
    Fy0 = Dy * math.sin(Cy * math.atan(By * ay - Ey * (By * ay - math.atan(By * ay)))) + SVy

    # --- Mz0: 4.E31-4.E49
    SHt = p.QHZ1 + p.QHZ2 * dfz + (p.QHZ3 + p.QHZ4 * dfz) * g_
    at = a_ + SHt
    SHf = SHy + SVy / Kyap
    ar = a_ + SHf
    if mf6:
        Bt = (p.QBZ1 + p.QBZ2 * dfz + p.QBZ3 * dfz ** 2) * (1 + p.QBZ5 * abs(g_) + p.QBZ6 * g_ ** 2) * p.LKY / LMUYs
    else:
        Bt = (p.QBZ1 + p.QBZ2 * dfz + p.QBZ3 * dfz ** 2) * (1 + p.QBZ4 * gamma + p.QBZ5 * abs(gamma)) * p.LKY / LMUYs
    Ct = p.QCZ1
    Dt0 = Fz * (R0 / Fz0p) * (p.QDZ1 + p.QDZ2 * dfz) * (1 - p.PPZ1 * dpi) * p.LTR
    if mf6:
        Dt = Dt0 * (1 + p.QDZ3 * abs(g_) + p.QDZ4 * g_ ** 2)
    else:
        Dt = Dt0 * (1 + p.QDZ3 * gamma + p.QDZ4 * gamma ** 2)
    Et = (p.QEZ1 + p.QEZ2 * dfz + p.QEZ3 * dfz ** 2) * (1 + (p.QEZ4 + p.QEZ5 * g_) * (2 / math.pi) * math.atan(Bt * Ct * at))
    Et = min(Et, 1.0)
    ca = math.cos(alpha)
    Br = p.QBZ9 * p.LKY / LMUYs + p.QBZ10 * By * Cy
    if mf6:
        Dr = Fz * R0 * ((p.QDZ6 + p.QDZ7 * dfz) * p.LRES
                        + ((p.QDZ8 + p.QDZ9 * dfz) * (1 + p.PPZ2 * dpi) + (p.QDZ10 + p.QDZ11 * dfz) * abs(g_)) * g_ * p.LKZC) * LMUYs * ca
    else:
        Dr = Fz * R0 * ((p.QDZ6 + p.QDZ7 * dfz) * p.LRES + (p.QDZ8 + p.QDZ9 * dfz) * gamma * p.LKZC) * LMUYs * ca

    def trail(x):
        return Dt * math.cos(Ct * math.atan(Bt * x - Et * (Bt * x - math.atan(Bt * x)))) * ca

    Mz0 = -trail(at) * Fy0 + Dr * math.cos(math.atan(Br * ar)) * ca

    # --- combined: 4.E50-4.E78
    Bxa = (p.RBX1 + p.RBX3 * g_ ** 2) * math.cos(math.atan(p.RBX2 * kappa)) * p.LXAL
    Cxa = p.RCX1
    Exa = min(p.REX1 + p.REX2 * dfz, 1.0)
    SHxa = p.RHX1
    As = a_ + SHxa

    def gfun(B, C, E, x):
        return math.cos(C * math.atan(B * x - E * (B * x - math.atan(B * x))))

    Gxa = gfun(Bxa, Cxa, Exa, As) / gfun(Bxa, Cxa, Exa, SHxa)
    Fx = Gxa * Fx0

    DVyk = muy * Fz * (p.RVY1 + p.RVY2 * dfz + p.RVY3 * g_) * math.cos(math.atan(p.RVY4 * a_))
    SVyk = DVyk * math.sin(p.RVY5 * math.atan(p.RVY6 * kappa)) * p.LVYKA
    SHyk = p.RHY1 + p.RHY2 * dfz
    Eyk = min(p.REY1 + p.REY2 * dfz, 1.0)
    Cyk = p.RCY1
    Byk = (p.RBY1 + p.RBY4 * g_ ** 2) * math.cos(math.atan(p.RBY2 * (a_ - p.RBY3))) * p.LYKA
    Ks = kappa + SHyk
    Gyk = gfun(Byk, Cyk, Eyk, Ks) / gfun(Byk, Cyk, Eyk, SHyk)
    Fy = Gyk * Fy0 + SVyk

    r = Kxk / Kyap
    at_eq = math.sqrt(at ** 2 + (r * kappa) ** 2) * sign(at)
    ar_eq = math.sqrt(ar ** 2 + (r * kappa) ** 2) * sign(ar)
    s = R0 * (p.SSZ1 + p.SSZ2 * (Fy / Fz0p) + (p.SSZ3 + p.SSZ4 * dfz) * g_) * p.LS
    Fyp = Fy - SVyk
    Mz = -trail(at_eq) * Fyp + Dr * math.cos(math.atan(Br * ar_eq)) * ca + s * Fx

    # --- Mx, My
    if mf6:
        Mx = R0 * Fz * p.LMX * (p.QSX1 * p.LVMX - p.QSX2 * gamma * (1 + p.PPMX1 * dpi) + p.QSX3 * Fy / Fz0p
                                + p.QSX4 * math.cos(p.QSX5 * math.atan((p.QSX6 * Fz / Fz0p) ** 2))
                                * math.sin(p.QSX7 * gamma + p.QSX8 * math.atan(p.QSX9 * Fy / Fz0p))
                                + p.QSX10 * math.atan(p.QSX11 * Fz / Fz0p) * gamma)
    else:
        Mx = R0 * Fz * (p.QSX1 * p.LVMX - p.QSX2 * gamma + p.QSX3 * Fy / Fz0p) * p.LMX
    V0 = p.LONGVL
    # The crate fades rolling resistance in with tanh(Vx/VXLOW); at Vx = 20 m/s that is 1 - 8e-18.
    th = math.tanh(Vx / (p.VXLOW if p.VXLOW > 0 else 1.0))
    if mf6:
        pr = pi / p.NOMPRES if p.NOMPRES > 0 else 1.0
        My = (-R0 * Fz0p * p.LMY * (p.QSY1 * th + p.QSY2 * Fx / Fz0p + p.QSY3 * abs(Vx / V0) * th + p.QSY4 * (Vx / V0) ** 4 * th
                                   + (p.QSY5 + p.QSY6 * Fz / Fz0p) * gamma ** 2 * th) * (Fz / Fz0p) ** p.QSY7 * pr ** p.QSY8)
    else:
        My = -R0 * Fz * p.LMY * (p.QSY1 * th + p.QSY2 * Fx / Fz0p + p.QSY3 * abs(Vx / V0) * th + p.QSY4 * (Vx / V0) ** 4 * th)
    return dict(fx=Fx, fy=Fy, mz=Mz, mx=Mx, my=My, fx0=Fx0, fy0=Fy0, mz0=Mz0, kxk=Kxk, kya=Kya)


def vertical(path, Fz):
    """Static deflection: invert Fz = Fz0 (1+PFZ1 dpi) (q1 x + q2 x^2), x = rho/R0 (quadratic root)."""
    d, fmt = read_tir(path)
    p = P(d)
    mf6 = not ("PAC2002" in fmt.upper() or p.FITTYP in (5.0, 52.0))
    R0, Fz0, Cz = p.UNLOADED_RADIUS, p.FNOMIN, p.VERTICAL_STIFFNESS
    q2 = p.QFZ2 if "QFZ2" in d else p.Q_FZ2
    q1 = math.sqrt((Cz * R0 / Fz0) ** 2 - 4 * q2)
    dpi = 0.0
    if mf6 and p.NOMPRES > 0:
        dpi = (p.INFLPRES - p.NOMPRES) / p.NOMPRES
    f = Fz / (Fz0 * (1 + p.PFZ1 * dpi))
    x = f / q1 if q2 == 0 else (-q1 + math.sqrt(q1 * q1 + 4 * q2 * f)) / (2 * q2)
    rho = x * R0
    k = Fz0 * (1 + p.PFZ1 * dpi) * (q1 / R0 + 2 * q2 * rho / R0 ** 2)
    rfz = rho * Cz / Fz0
    re = R0 * (p.Q_RE0 if "Q_RE0" in d else 1.0) - Fz0 / Cz * (p.DREFF * math.atan(p.BREFF * rfz) + p.FREFF * rfz)
    return rho, k, re


def main():
    files = [("mf61_full", os.path.join(DATA, "mf61_full.tir")),
             ("pac2002", os.path.join(DATA, "pac2002.tir")),
             ("ours", os.path.join(SCENES, "205_55R16.tir"))]
    points = [(4000.0, 0.0, 0.0, 0.0), (3000.0, 0.05, 0.03, 0.02), (6000.0, -0.1, -0.08, -0.03),
              (2000.0, 0.2, 0.15, 0.05), (4500.0, 0.0, 0.1, 0.0), (4500.0, -0.03, 0.0, 0.04),
              (5000.0, 0.3, -0.25, -0.06)]
    vx = 20.0
    print("// generated by tests/oracle/mf_oracle.py: (file, fz, kappa, alpha, gamma, vx,")
    print("//   fx, fy, mz, mx, my, fx0, fy0, mz0, kxk, kya)")
    print("pub const MF_POINTS: &[(&str, [f64; 5], [f64; 10])] = &[")
    for name, path in files:
        for (fz, k, a, g) in points:
            o = mf(path, fz, k, a, g, vx)
            vals = ", ".join("%.12e" % o[key] for key in ["fx", "fy", "mz", "mx", "my", "fx0", "fy0", "mz0", "kxk", "kya"])
            print('    ("%s", [%r, %r, %r, %r, %r], [%s]),' % (name, fz, k, a, g, vx, vals))
    print("];")
    print("// (file, fz, static deflection, stiffness there, effective rolling radius)")
    print("pub const VERTICAL_POINTS: &[(&str, f64, [f64; 3])] = &[")
    for name, path in files:
        for fz in (1000.0, 4000.0, 7000.0):
            rho, k, re = vertical(path, fz)
            print('    ("%s", %r, [%.12e, %.12e, %.12e]),' % (name, fz, rho, k, re))
    print("];")


if __name__ == "__main__":
    main()
