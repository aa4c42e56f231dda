#!/usr/bin/env python3
"""Acceptance test of `carvib compare` on a laboratory-like UFF file written by pyuff.

    python3 tests/python/lab_compare.py <carvib binary> <repository root> <work dir> <grid Hz>

The "laboratory": a copy of scenes/vehicle.toml with three parameters changed (windscreen
joint F stiffnesses x0.85, engine mount z stiffnesses x1.2, body bending at joints D and E
rot y x0.9), its linear FRFs (`carvib frf --linear`) on a lab grid (0-100 Hz, step <grid>),
written with pyuff as a lab system exports them: datasets 151 (header) and 164 (units),
accelerance in g/N, reference node 1 +Z, responses on nodes 101.., -Z on three channels,
2 % complex noise (uniform in a square of +-0.02 |H| per line), two channels missing
(hub_rl, engine_rear_left), a coherence record (function type 6) beside every FRF.

Checked (the oracle is the two models' own modal analyses, `carvib modes --json`): every
mode of the nominal model with zeta < 10 % that the compared sensors observe (observability
>= 10 % in compare.json) is paired with its counterpart in the perturbed model (identified
by the MAC of the two modal-analysis shapes), MAC >= 0.9, and Delta f = f model - f test
within 0.05 Hz of (f nominal - f perturbed) -- 0.25 Hz for the two windscreen modes
(zeta 5.6 / 8.6 %), which must come from the local estimator (see DF_DAMPED); the two
missing channels are named; shapes.mcap animates the pairs (read back with the mcap reader).
Exit status 0 = pass; the failure is printed.
"""
import json
import os
import subprocess
import sys

import numpy as np
import pyuff

MISSING = ["hub_rl", "engine_rear_left"]
MINUS_Z = [1, 5, 9]  # channel indices measured in -Z
NOISE = 0.02
# Modes at or above this damping (the windscreen's) are estimated by the local estimator
# (FittedMode.estimator "local ..."): paired with MAC >= 0.9, but their frequency scatters
# more at 2 % noise: tests/python/local_fit_montecarlo.py (40 noise realisations of this
# file's FRFs) gives for the roll mode (zeta 9.3 %, half-power band 8.8 Hz) a mean error of
# -0.035 / -0.051 Hz and sigma_f 0.051 / 0.067 Hz on the 0.125 / 0.25 Hz grid (bounce: +0.006 /
# +0.009, sigma 0.027 / 0.037 Hz), so Delta f is held to |bias| + 3 sigma = 0.25 Hz, not 0.05.
DAMPED = 0.05
DF_DAMPED = 0.25
G = 9.80665


def run(cmd, cwd):
    p = subprocess.run(cmd, cwd=cwd, capture_output=True, text=True)
    if p.returncode != 0:
        sys.exit(f"FAILED: {' '.join(cmd)}\n{p.stdout}\n{p.stderr}")
    return p.stdout


def perturbed_scene(root, work, grid):
    v = open(os.path.join(root, "scenes/vehicle.toml"), encoding="utf-8").read()
    subs = [
        ("{ rot = \"y\", stiffness = 302800.0,", "{ rot = \"y\", stiffness = %.1f," % (302800.0 * 0.85), 1),
        ("stiffness = 549825.0,", "stiffness = %.1f," % (549825.0 * 0.85), 1),
        ("stiffness = 340000.0", "stiffness = %.1f" % (340000.0 * 1.2), 2),
        ("{ rot = \"y\", stiffness = 1.38e6,", "{ rot = \"y\", stiffness = %.1f," % (1.38e6 * 0.9), 2),
    ]
    for a, b, n in subs:
        assert v.count(a) == n, f"{a!r} found {v.count(a)} times, expected {n}"
        v = v.replace(a, b)
    tir = os.path.join(root, "scenes/tyres/205_55R16.tir")
    v = v.replace('"tyres/205_55R16.tir"', json.dumps(tir))
    open(os.path.join(work, "vehicle.toml"), "w", encoding="utf-8").write(v)
    s = open(os.path.join(root, "scenes/shaker.toml"), encoding="utf-8").read()
    assert "band = [0.5, 100.0]" in s
    # the lab's analyser grid: 0-100 Hz
    s = s.replace("band = [0.5, 100.0]", "band = [0.0, 100.0]")
    path = os.path.join(work, "shaker.toml")
    open(path, "w", encoding="utf-8").write(s)
    return path


def modes(carvib, root, scene):
    return json.loads(run([carvib, "modes", scene, "--json"], root))["modes"]


def mac(a, b):
    a, b = np.asarray(a), np.asarray(b)
    return abs(np.vdot(a, b)) ** 2 / (np.vdot(a, a).real * np.vdot(b, b).real)


def shape(m):
    return [complex(s["re"], s["im"]) for s in m["sensors"]]


def write_lab_file(frf, path, map_path):
    rng = np.random.default_rng(20261220)
    sets = [
        pyuff.prepare_151(
            model_name="carvib vehicle (perturbed)",
            description="shaker test, front right corner",
            db_app="pyuff",
            date_db_created="20-Dec-26",
            time_db_created="12:00:00",
            version_db1=1,
            version_db2=1,
            file_type=0,
            date_db_saved="20-Dec-26",
            time_db_saved="12:00:00",
            program="pyuff",
            date_db_written="20-Dec-26",
            time_db_written="12:00:00",
            return_full_dict=True,
        ),
        pyuff.prepare_164(
            units_code=1,
            units_description="SI",
            temp_mode=2,
            length=1.0,
            force=1.0,
            temp=1.0,
            temp_offset=273.15,
            return_full_dict=True,
        ),
    ]
    lines = ["# lab node -> carvib sensor", "[reference]", "node = 1", 'dir = "+Z"', ""]
    for i, c in enumerate(frf["channels"]):
        f = np.asarray(c["frequency_hz"], dtype=float)
        h = np.asarray(c["re"], dtype=float) + 1j * np.asarray(c["im"], dtype=float)
        node = 101 + i
        lines += ["[[channel]]", f"node = {node}", 'dir = "Z"', f'sensor = "{c["name"]}"', ""]
        if c["name"] in MISSING:
            continue
        noise = (rng.uniform(-1, 1, h.size) + 1j * rng.uniform(-1, 1, h.size)) * NOISE * abs(h)
        sign = -1.0 if i in MINUS_Z else 1.0
        hg = (h + noise) / G * sign
        common = dict(
            binary=0,
            id2="NONE",
            id3="NONE",
            id4="NONE",
            id5="NONE",
            ver_num=0,
            load_case_id=0,
            rsp_ent_name="NONE",
            rsp_node=node,
            rsp_dir=-3 if i in MINUS_Z else 3,
            ref_ent_name="NONE",
            ref_node=1,
            ref_dir=3,
            abscissa_spacing=1,
            abscissa_spec_data_type=18,
            abscissa_len_unit_exp=0,
            abscissa_force_unit_exp=0,
            abscissa_temp_unit_exp=0,
            abscissa_axis_units_lab="Hz",
            abscissa_min=float(f[0]),
            abscissa_inc=float(f[1] - f[0]),
            z_axis_spec_data_type=0,
            z_axis_len_unit_exp=0,
            z_axis_force_unit_exp=0,
            z_axis_temp_unit_exp=0,
            z_axis_axis_units_lab="NONE",
            z_axis_value=0.0,
            x=f,
        )
        sets.append(
            pyuff.prepare_58(
                id1=f"Point {node}",
                func_type=4,
                ord_data_type=6,
                num_pts=f.size,
                ordinate_spec_data_type=12,
                ordinate_len_unit_exp=1,
                ordinate_force_unit_exp=0,
                ordinate_temp_unit_exp=0,
                ordinate_axis_units_lab="g",
                orddenom_spec_data_type=13,
                orddenom_len_unit_exp=0,
                orddenom_force_unit_exp=1,
                orddenom_temp_unit_exp=0,
                orddenom_axis_units_lab="N",
                data=hg,
                return_full_dict=True,
                **common,
            )
        )
        sets.append(
            pyuff.prepare_58(
                id1=f"Coherence {node}",
                func_type=6,
                ord_data_type=4,
                num_pts=f.size,
                ordinate_spec_data_type=0,
                ordinate_len_unit_exp=0,
                ordinate_force_unit_exp=0,
                ordinate_temp_unit_exp=0,
                ordinate_axis_units_lab="NONE",
                orddenom_spec_data_type=0,
                orddenom_len_unit_exp=0,
                orddenom_force_unit_exp=0,
                orddenom_temp_unit_exp=0,
                orddenom_axis_units_lab="NONE",
                data=np.clip(1.0 - 4 * NOISE**2 + 0 * f, 0, 1),
                return_full_dict=True,
                **common,
            )
        )
    if os.path.exists(path):
        os.remove(path)
    pyuff.UFF(path).write_sets(sets, mode="add")
    open(map_path, "w", encoding="utf-8").write("\n".join(lines))


def check_shapes_uff(out, c):
    """shapes_<side>.uff read back by pyuff: 2411 nodes at the sensor positions, one 55 per
    fitted mode equal to the shape in compare.json (5 significant digits of E13.5)."""
    bad = []
    for side in ["test", "model"]:
        sets = pyuff.UFF(os.path.join(out, f"shapes_{side}.uff")).read_sets()
        if isinstance(sets, dict):
            sets = [sets]
        geo = [s for s in sets if s["type"] == 2411]
        shapes = [s for s in sets if s["type"] == 55]
        modes = c[f"{side}_modes"]
        if len(geo) != 1 or len(shapes) != len(modes):
            bad.append(f"shapes_{side}.uff: {len(geo)} datasets 2411, {len(shapes)} datasets 55 for {len(modes)} modes")
            continue
        want = np.array([g["position_m"] for g in c["channel_geometry"]])
        got = np.column_stack([geo[0]["x"], geo[0]["y"], geo[0]["z"]])
        if want.shape != got.shape or np.max(np.abs(want - got)) > 1e-12:
            bad.append(f"shapes_{side}.uff: node coordinates differ from the sensor positions")
        for m, d in zip(modes, shapes):
            phi = np.array(m["shape_re"]) + 1j * np.array(m["shape_im"])
            ax = np.array([g["axis"] for g in c["channel_geometry"]])
            for k, r in enumerate(["r1", "r2", "r3"]):
                if np.max(np.abs(np.asarray(d[r]) - phi * ax[:, k])) > 1e-5:
                    bad.append(f"shapes_{side}.uff mode {d['mode_n']}: {r} differs from compare.json")
            wn = 2 * np.pi * m["frequency_hz"]
            if abs(abs(d["eig"]) - wn) > 1e-4 * wn or abs(-d["eig"].real / abs(d["eig"]) - m["damping_ratio"]) > 1e-4:
                bad.append(f"shapes_{side}.uff mode {d['mode_n']}: eigenvalue {d['eig']} vs f {m['frequency_hz']}, zeta {m['damping_ratio']}")
    return bad


def check_shapes_mcap(out, c):
    """shapes.mcap read with the mcap reader: one /tf message per animation frame of every
    pair, the model and test copies of every channel; the poses are the sensor positions plus
    the shapes of compare.json animated (test rotated in phase onto the model, shifted in y);
    the windscreen sensors move against each other in roll and together in bounce."""
    from mcap.reader import make_reader

    bad = []
    with open(os.path.join(out, "shapes.mcap"), "rb") as fh:
        r = make_reader(fh)
        meta = {m.name: m.metadata for m in r.iter_metadata()}
        fh.seek(0)
        # /tf is protobuf foxglove.FrameTransforms, decoded from the file's own descriptor.
        from mcap_protobuf.decoder import DecoderFactory

        r = make_reader(fh, decoder_factories=[DecoderFactory()])
        tf = [
            {"transforms": [{"child_frame_id": t.child_frame_id,
                             "translation": {"x": t.translation.x, "y": t.translation.y, "z": t.translation.z}}
                            for t in d.transforms]}
            for _, _, _, d in r.iter_decoded_messages(topics=["/tf"])
        ]
    info = meta.get("carvib.shapes")
    if info is None:
        return ["shapes.mcap: no carvib.shapes metadata"]
    amp, dy = float(info["amplitude_m"]), float(info["test_offset_y_m"])
    per = int(round(float(info["pair_seconds"]) * 25))
    if len(tf) != per * len(c["pairs"]):
        return [f"shapes.mcap: {len(tf)} /tf messages for {len(c['pairs'])} pairs x {per}"]
    geo = c["channel_geometry"]
    names = c["channels"]
    for k, p in enumerate(c["pairs"]):
        pm = np.array(c["model_modes"][p["model"]]["shape_re"]) + 1j * np.array(c["model_modes"][p["model"]]["shape_im"])
        pt = np.array(c["test_modes"][p["test"]]["shape_re"]) + 1j * np.array(c["test_modes"][p["test"]]["shape_im"])
        z = np.vdot(pm, pt)
        pt = pt * np.conj(z) / abs(z)
        for i in [0, 7, 31]:
            msg = {t["child_frame_id"]: t["translation"] for t in tf[k * per + i]["transforms"]}
            e = np.exp(2j * np.pi * i / 25)
            for side, phi, off in [("model", pm, 0.0), ("test", pt, dy)]:
                for g, v in zip(geo, phi):
                    want = np.array(g["position_m"]) + amp * (v * e).real * np.array(g["axis"]) + [0, off, 0]
                    t = msg.get(f"{side}/{g['name']}")
                    if t is None or np.max(np.abs(np.array([t["x"], t["y"], t["z"]]) - want)) > 1e-9:
                        bad.append(f"shapes.mcap pair {k + 1} frame {i}: {side}/{g['name']} at {t}, expected {want}")
        if p["label"].startswith("windscreen"):
            a, b = names.index("windscreen_top_right"), names.index("windscreen_top_left")
            for side, phi in [("model", pm), ("test", pt)]:
                same = (phi[a] * np.conj(phi[b])).real > 0
                if same != (p["label"] == "windscreen bounce"):
                    bad.append(f"shapes.mcap {p['label']} ({side}): the windscreen sensors move {'together' if same else 'against each other'}")
    return bad


def main():
    carvib, root, work, grid = (os.path.abspath(sys.argv[1]), os.path.abspath(sys.argv[2]), os.path.abspath(sys.argv[3]), float(sys.argv[4]))
    os.makedirs(work, exist_ok=True)
    scene = perturbed_scene(root, work, grid)
    lin = os.path.join(work, "lin")
    run([carvib, "frf", "--linear", scene, "--resolution", str(grid), "--out", lin, "--overwrite"], root)
    frf = json.load(open(os.path.join(lin, "frf.json"), encoding="utf-8"))
    f0 = frf["channels"][0]["frequency_hz"]
    assert abs(f0[1] - f0[0] - grid) < 1e-9 and f0[0] < grid and f0[-1] > 99.0, (f0[:3], f0[-1])
    uff = os.path.join(work, "lab.uff")
    mp = os.path.join(work, "map.toml")
    write_lab_file(frf, uff, mp)
    out = os.path.join(work, "cmp")
    console = run(
        [carvib, "compare", uff, "scenes/shaker.toml", "--map", mp, "--out", out, "--overwrite"], root
    )
    print(console)
    c = json.load(open(os.path.join(out, "compare.json"), encoding="utf-8"))
    nominal = modes(carvib, root, os.path.join(root, "scenes/shaker.toml"))
    pert = modes(carvib, root, scene)
    shared = c["channels"]
    failures = []
    for name in MISSING:
        if name in shared:
            failures.append(f"missing channel {name} is among the compared channels")
        if name not in c.get("unmeasured_sensors", []):
            failures.append(f"missing channel {name} not named in unmeasured_sensors")
        if not any(name in line for line in console.splitlines() if "not measured" in line or "unmeasured" in line):
            failures.append(f"the console does not name the missing channel {name}")

    def light(m):
        return (not m["overdamped"]) and m["damping_ratio"] < 0.10 and 0.6 < m["frequency_hz"] < 99.0

    checked = 0
    for m in filter(light, nominal):
        fm = m["frequency_hz"]
        a = next((a for a in c["analysis_modes"] if abs(a["frequency_hz"] - fm) < 1e-6 * fm), None)
        if a is None:
            failures.append(f"nominal mode {fm:.3f} Hz missing from analysis_modes")
            continue
        if a["observability"] < 0.10:
            print(f"{fm:8.3f} Hz {m['label']:>22}: not observable ({100 * a['observability']:.1f} %), not required")
            continue
        p = max(filter(light, pert), key=lambda q: mac(shape(m), shape(q)))
        fp = p["frequency_hz"]
        pair = next((q for q in c["pairs"] if abs(q["f_model_hz"] - fm) <= 0.005 * fm), None)
        if pair is None:
            failures.append(f"nominal mode {fm:.3f} Hz ({m['label']}, observability {100 * a['observability']:.0f} %) not paired; status: {a.get('status')}")
            continue
        ft = pair["f_test_hz"]
        want = fm - fp
        got = pair["df_hz"]
        damped = m["damping_ratio"] >= DAMPED
        tol = DF_DAMPED if damped else 0.05
        print(f"{fm:8.3f} Hz {m['label']:>22}: test {ft:8.3f} (modal {fp:8.3f}), df {got:+.3f} Hz (modal {want:+.3f}, allowed +-{tol}), MAC {pair['mac']:.3f}, estimators {pair['estimator_test']} / {pair['estimator_model']}")
        if pair["mac"] < 0.9:
            failures.append(f"{fm:.3f} Hz: MAC {pair['mac']:.3f} < 0.9")
        if abs(got - want) > tol:
            failures.append(f"{fm:.3f} Hz: df {got:+.3f} Hz, the modal analyses give {want:+.3f} Hz (allowed +-{tol})")
        if damped and not (pair["estimator_test"].startswith("local") and pair["estimator_model"].startswith("local")):
            failures.append(f"{fm:.3f} Hz: damped mode not from the local estimator ({pair['estimator_test']} / {pair['estimator_model']})")
        checked += 1
    if checked < 11:
        failures.append(f"only {checked} modes checked (9 lightly damped + 2 windscreen expected)")
    failures += check_shapes_uff(out, c)
    failures += check_shapes_mcap(out, c)
    for name in ["compare.csv", "stabilisation_test.svg", "stabilisation_model.png", "mac.svg", "shapes.mcap"]:
        if not os.path.exists(os.path.join(out, name)):
            failures.append(f"{name} not written")
    if failures:
        print("FAILED:\n  " + "\n  ".join(failures))
        sys.exit(1)
    print(f"OK: {checked} modes paired on the {grid} Hz grid")


if __name__ == "__main__":
    main()
