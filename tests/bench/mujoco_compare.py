#!/usr/bin/env python3
"""carvib against MuJoCo on the same 27-DOF tree (issue 15, docs/performance.md).

    pip install --user mujoco
    cargo build --release -p carvib-cli -p carvib-sim --example bench_sim
    python3 tests/bench/mujoco_compare.py [--seconds 10]

One run: builds an MJCF of scenes/vehicle.toml's kinematic tree (middle body free, the
joints' 1-DOF chains as MuJoCo joints on the child body — MuJoCo needs no massless
intermediate links —, joint stiffness and damping; the massless hubs merged into the
wheels, whose bodies then carry the suspension slider and the bearing: 27 DOF), the loop
springs as fixed tendons on the joint coordinates (engine left mount z and rot y,
anti-roll bars on the left/right suspension travel), the tyres as linear springs at the
contact point (vertical 2.15e5 N/m with 100 Ns/m, longitudinal 3.5e5, lateral 1.7e5 N/m:
the .tir's standstill values; no relaxation, no load dependence), no gravity (the linear
dynamics about the design position; carvib's preloads and geometric stiffness are not
modelled).

Then, in the same run:
* wall time per simulated second of MuJoCo (Euler and implicit at 1 ms, RK4 at 0.5 ms;
  200 N at 10 Hz on the front body, the load of carvib's bench_sim) and of carvib
  (`target/release/examples/bench_sim`), and their ratios;
* modal frequencies and damping: each MuJoCo integrator's discrete-time transition
  matrix (central differences of mj_step) → eigenvalues → s = ln(μ)/dt, against MuJoCo's
  continuous modes ((A − I)/dt at dt = 1e-7 s) — the integrator's own error — and against carvib's
  linear modes (`carvib modes scenes/vehicle.toml`) — the error of the MJCF as a copy of
  carvib's model plus the integrator's.
"""
import argparse
import math
import os
import re
import subprocess
import sys
import time
import tomllib

import numpy as np
import mujoco

ROOT = os.path.abspath(os.path.join(os.path.dirname(__file__), "..", ".."))
SCENE = os.path.join(ROOT, "scenes", "vehicle.toml")
TARGET = os.environ.get("CARGO_TARGET_DIR", os.path.join(ROOT, "target"))

TYRE_KZ, TYRE_CZ, TYRE_KX, TYRE_KY = 2.15e5, 100.0, 3.5e5, 1.7e5


def fmt(v):
    return " ".join(f"{x:.9g}" for x in v)


def mjcf(model):
    bodies = model["bodies"]
    joints = model["joints"]
    parent_of = {}
    joint_of = {}
    for name, j in joints.items():
        parent_of[j["child"]] = j["parent"]
        joint_of[j["child"]] = (name, j)
    # Massless hubs: their joints move to their child (the wheel).
    massless = {n for n, b in bodies.items() if b.get("massless")}
    merged = {}  # wheel -> [(joint name, joint)] from the hub
    for h in massless:
        wheel = next(c for c, p in parent_of.items() if p == h)
        merged[wheel] = [joint_of[h], joint_of[wheel]]
        parent_of[wheel] = parent_of[h]
    cog = {n: np.array(b["cog"], float) for n, b in bodies.items()}
    children = {}
    for c, p in parent_of.items():
        if c in massless:
            continue
        children.setdefault(p, []).append(c)
    dof_names = []

    def joint_xml(jname, j, body):
        out = []
        anchor = np.array(j["at"], float) - cog[body]
        for i, d in enumerate(j["dofs"]):
            kind = "hinge" if "rot" in d else "slide"
            ax = d.get("rot", d.get("trans"))
            if isinstance(ax, str):
                ax = {"x": [1, 0, 0], "y": [0, 1, 0], "z": [0, 0, 1]}[ax]
            ax = np.array(ax, float)
            ax /= np.linalg.norm(ax)
            nm = f"{jname}_{i}"
            dof_names.append(nm)
            out.append(
                f'<joint name="{nm}" type="{kind}" pos="{fmt(anchor)}" axis="{fmt(ax)}" '
                f'stiffness="{d.get("stiffness", 0.0)}" damping="{d.get("damping", 0.0)}"/>'
            )
        return out

    def body_xml(name, parent, depth):
        b = bodies[name]
        pos = cog[name] - (cog[parent] if parent else np.zeros(3))
        ind = "  " * depth
        lines = [f'{ind}<body name="{name}" pos="{fmt(pos)}">']
        lines.append(
            f'{ind}  <inertial pos="0 0 0" mass="{b["mass"]}" diaginertia="{fmt(b["inertia"])}"/>'
        )
        if parent is None:
            lines.append(f'{ind}  <freejoint name="root"/>')
            dof_names.extend(["root"] * 6)
        elif name in merged:
            for jn, j in merged[name]:
                lines += [ind + "  " + x for x in joint_xml(jn, j, name)]
        else:
            jn, j = joint_of[name]
            lines += [ind + "  " + x for x in joint_xml(jn, j, name)]
        lines.append(f'{ind}  <site name="{name}_cog" pos="0 0 0"/>')
        for c in children.get(name, []):
            lines += body_xml(c, name, depth + 1)
        lines.append(f"{ind}</body>")
        return lines

    root = next(n for n in bodies if n not in parent_of)
    world = body_xml(root, None, 2)
    # Tyre contact sites: below the wheel centre on the ground plane of carvib's statics
    # (the contact height only sets the lever arm of the horizontal tyre forces).
    tyre_sites, tendons = [], []
    for tn, t in model["tyres"].items():
        w = t["wheel"]
        c = cog[w]
        contact = np.array([c[0], c[1], 0.0204])
        rel = contact - cog[w]
        world_extra = []
        for axis, k, cdamp in (("z", TYRE_KZ, TYRE_CZ), ("x", TYRE_KX, 0.0), ("y", TYRE_KY, 0.0)):
            off = {"x": [1, 0, 0], "y": [0, 1, 0], "z": [0, 0, -1]}[axis]
            anchor = contact + np.array(off, float)
            tyre_sites.append(f'<site name="ground_{tn}_{axis}" pos="{fmt(anchor)}"/>')
            world_extra.append((axis, k, cdamp))
        # The wheel's contact site is added to the wheel body below.
        for axis, k, cdamp in world_extra:
            tendons.append(
                f'<spatial name="tyre_{tn}_{axis}" stiffness="{k}" damping="{cdamp}">'
                f'<site site="ground_{tn}_{axis}"/><site site="{w}_contact"/></spatial>'
            )
        # insert the site into the wheel body text
        for i, line in enumerate(world):
            if f'<body name="{w}"' in line:
                world.insert(i + 2, line[: len(line) - len(line.lstrip())] + f'  <site name="{w}_contact" pos="{fmt(rel)}"/>')
                break
    # Loop springs as fixed tendons on joint coordinates (small motions).
    fixed = []
    for sn, s in model.get("springs", {}).items():
        if s["kind"] == "translation":
            # engine left mount z: dz = z − 0.6 θx at y offset −0.6 m from the right mount.
            a = model["joints"]["engine_mount_right"]
            dy = s["at"][1] - a["at"][1]
            fixed.append(
                f'<fixed name="{sn}" stiffness="{s["stiffness"]}" damping="{s["damping"]}">'
                f'<joint joint="engine_mount_right_0" coef="1"/>'
                f'<joint joint="engine_mount_right_1" coef="{dy}"/></fixed>'
            )
        elif s["kind"] == "rotation":
            fixed.append(
                f'<fixed name="{sn}" stiffness="{s["stiffness"]}" damping="{s["damping"]}">'
                f'<joint joint="engine_mount_right_2" coef="1"/></fixed>'
            )
        elif s["kind"] == "anti_roll_bar":
            side = lambda hub: hub.split("_")[1]
            l, r = side(s["left"]), side(s["right"])
            fixed.append(
                f'<fixed name="{sn}" stiffness="{s["stiffness"]}" damping="{s["damping"]}">'
                f'<joint joint="top_mount_{l}_0" coef="1"/><joint joint="suspension_{l}_0" coef="1"/>'
                f'<joint joint="top_mount_{r}_0" coef="-1"/><joint joint="suspension_{r}_0" coef="-1"/></fixed>'
            )
    xml = "\n".join(
        [
            '<mujoco model="carvib vehicle tree">',
            '  <option timestep="0.001" gravity="0 0 0" integrator="Euler"/>',
            "  <worldbody>",
            *["    " + s for s in tyre_sites],
            *world,
            "  </worldbody>",
            "  <tendon>",
            *["    " + t for t in tendons + fixed],
            "  </tendon>",
            "</mujoco>",
        ]
    )
    return xml


def transition(m, dt, integrator, eps=1e-6):
    """One step's transition matrix about the design position at rest, by central
    differences of mj_step (any integrator, RK4 included)."""
    m.opt.timestep = dt
    m.opt.integrator = integrator
    nv = m.nv
    d = mujoco.MjData(m)
    q0 = d.qpos.copy()

    def step(dx):
        d = mujoco.MjData(m)
        q = q0.copy()
        mujoco.mj_integratePos(m, q, dx[:nv], 1.0)
        d.qpos[:] = q
        d.qvel[:] = dx[nv:]
        mujoco.mj_step(m, d)
        out = np.zeros(2 * nv)
        dq = np.zeros(nv)
        mujoco.mj_differentiatePos(m, dq, 1.0, q0, d.qpos)
        out[:nv] = dq
        out[nv:] = d.qvel
        return out

    A = np.zeros((2 * nv, 2 * nv))
    for i in range(2 * nv):
        e = np.zeros(2 * nv)
        e[i] = eps
        A[:, i] = (step(e) - step(-e)) / (2 * eps)
    return A


def modes_of(m, dt, integrator, continuous=False):
    A = transition(m, dt, integrator)
    if continuous:
        # dt → 0: A ≈ I + dt·Ac.
        s = np.linalg.eigvals((A - np.eye(len(A))) / dt)
    else:
        s = np.log(np.linalg.eigvals(A).astype(complex)) / dt
    out = []
    for x in s:
        if x.imag > 1e-6:
            wn = abs(x)
            out.append((wn / (2 * math.pi), -x.real / wn))
    return sorted(out)


def carvib_modes():
    exe = os.path.join(TARGET, "release", "carvib")
    # Sliding friction: the struts free, as the MJCF's sliders (27 DOF).
    txt = subprocess.run([exe, "modes", SCENE, "--sliding"], capture_output=True, text=True, check=True).stdout
    out = []
    for line in txt.splitlines():
        mm = re.match(r"\s*(\d+)\s+([\d.]+)\s+([\d.]+)\s+(.*?)\s{2,}", line)
        if mm and float(mm.group(2)) > 0.5 and float(mm.group(3)) < 99:
            out.append((float(mm.group(2)), float(mm.group(3)) / 100, mm.group(4)))
    return out


def time_mujoco(m, dt, integrator, seconds):
    m.opt.timestep = dt
    m.opt.integrator = integrator
    d = mujoco.MjData(m)
    b = m.body("front_body").id
    n = int(round(seconds / dt))
    chunk = 10
    t0 = time.perf_counter()
    for k in range(0, n, chunk):
        d.xfrc_applied[b, 2] = 200.0 * math.sin(2 * math.pi * 10.0 * k * dt)
        mujoco.mj_step(m, d, nstep=chunk)
    wall = time.perf_counter() - t0
    # The C loop alone (constant force): MuJoCo's step without Python.
    d2 = mujoco.MjData(m)
    d2.xfrc_applied[b, 2] = 200.0
    t0 = time.perf_counter()
    mujoco.mj_step(m, d2, nstep=n)
    wall_c = time.perf_counter() - t0
    return wall / seconds, wall_c / seconds, bool(np.all(np.isfinite(d.qpos)))


def time_carvib(seconds):
    exe = os.path.join(TARGET, "release", "examples", "bench_sim")
    txt = subprocess.run([exe, str(seconds)], capture_output=True, text=True, check=True).stdout
    # "vehicle.toml: 27 DOF ..." then "  Rapier simulation  0.13387 s wall / simulated s"
    seen = False
    for line in txt.splitlines():
        if line.startswith("vehicle.toml"):
            seen = True
        elif seen and "Rapier simulation" in line:
            return float(re.findall(r"([\d.]+) s wall", line)[0]), txt
    return None, txt


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--seconds", type=float, default=10.0)
    ap.add_argument("--xml", help="also write the MJCF here")
    a = ap.parse_args()
    with open(SCENE, "rb") as f:
        model = tomllib.load(f)
    xml = mjcf(model)
    if a.xml:
        open(a.xml, "w").write(xml)
    m = mujoco.MjModel.from_xml_string(xml)
    print(f"MJCF: {m.nbody - 1} bodies, {m.nv} DOF, {m.ntendon} tendons (MuJoCo {mujoco.__version__})")
    I = mujoco.mjtIntegrator
    runs = [("Euler", I.mjINT_EULER, 1e-3), ("implicit", I.mjINT_IMPLICIT, 1e-3), ("RK4", I.mjINT_RK4, 5e-4)]
    cv, cv_txt = time_carvib(a.seconds)
    print(f"\ncarvib (Rapier, dt 1 ms, bench_sim): {cv} s wall per simulated s" if cv else cv_txt)
    print("\n| MuJoCo integrator | dt | s wall / simulated s (Python loop, 10 steps per call) | C loop only | carvib / MuJoCo (C loop) |")
    print("|---|---|---|---|---|")
    for name, integ, dt in runs:
        w, wc, ok = time_mujoco(m, dt, integ, a.seconds)
        ratio = f"{cv / wc:.0f}" if cv else "?"
        print(f"| {name} | {dt * 1e3:g} ms | {w:.5f} | {wc:.5f} | {ratio} |" + ("" if ok else " (diverged)"))
    cont = modes_of(m, 1e-7, I.mjINT_EULER, continuous=True)
    cm = carvib_modes()
    disc = {name: modes_of(m, dt, integ) for name, integ, dt in runs}
    print("\nModes with ζ < 10 % (carvib's linear modal analysis, `carvib modes --sliding`: the struts free, as")
    print("the MJCF's sliders, which have their spring and damper only):")
    print("\n| carvib mode | f carvib [Hz] | ζ | MuJoCo continuous f [Hz] (Δ vs carvib) | " + " | ".join(f"{n} {dt*1e3:g} ms: Δf vs MuJoCo continuous, ζ" for n, _, dt in runs) + " |")
    print("|---|---|---|---|" + "---|" * len(runs))
    for f, z, label in cm:
        if z >= 0.10:
            continue
        # nearest continuous MuJoCo mode
        j = min(range(len(cont)), key=lambda i: abs(cont[i][0] - f) / f + abs(cont[i][1] - z))
        fc, zc = cont[j]
        cells = []
        for n, _, dt in runs:
            dm = disc[n]
            k = min(range(len(dm)), key=lambda i: abs(dm[i][0] - fc))
            cells.append(f"{100 * (dm[k][0] / fc - 1):+.3f} %, {100 * dm[k][1]:.2f} %")
        print(f"| {label} | {f:.3f} | {100 * z:.2f} % | {fc:.3f} ({100 * (fc / f - 1):+.1f} %), ζ {100 * zc:.2f} % | " + " | ".join(cells) + " |")


if __name__ == "__main__":
    main()
