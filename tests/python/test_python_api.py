"""The `carvib` Python package against the `carvib` command line: the same input through
both gives the same numbers, bit for bit (docs/python.md).

Run by .ci/run in a fresh virtual environment with the wheel installed:

    CARVIB_CLI=target/debug/carvib python -m pytest tests/python/test_python_api.py

CARVIB_CLI is the command-line binary to compare with (default: target/debug/carvib, then
target/release/carvib). Without the package or the binary the tests skip, unless
CARVIB_REQUIRE_PYTHON=1 (CI), where they fail.
"""

from __future__ import annotations

import csv
import json
import os
import shutil
import signal
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
SCENES = ROOT / "scenes"
REQUIRE = os.environ.get("CARVIB_REQUIRE_PYTHON") == "1"


def _need(what: str) -> None:
    if REQUIRE:
        pytest.fail(f"{what} (CARVIB_REQUIRE_PYTHON=1)")
    pytest.skip(what)


try:
    import carvib
except ImportError:  # pragma: no cover - reported by the fixtures
    carvib = None  # type: ignore[assignment]


def _cli() -> Path:
    env = os.environ.get("CARVIB_CLI")
    cands = [Path(env)] if env else [ROOT / "target/debug/carvib", ROOT / "target/release/carvib"]
    for c in cands:
        if c.is_file():
            return c
    _need(f"no carvib binary (CARVIB_CLI or {cands[0]})")
    raise AssertionError


@pytest.fixture(scope="session")
def cli() -> Path:
    if carvib is None:
        _need("the carvib package is not installed (pip install ./python)")
    return _cli()


def run_cli(cli: Path, *args: object, env: dict | None = None, ok: bool = True) -> subprocess.CompletedProcess:
    p = subprocess.run(
        [str(cli), *map(str, args)], capture_output=True, text=True, env=env, cwd=ROOT
    )
    if ok:
        assert p.returncode == 0, f"carvib {args}: {p.stderr}"
    return p


def frf_json(path: Path) -> dict:
    return json.loads(path.read_text())


def assert_frf_equal(got: "carvib.Frf", want: dict) -> None:
    """Bit-identical FRFs: every line, real and imaginary part."""
    assert got.estimator == want["estimator"]
    assert got.resolution_hz == want["resolution_hz"]
    assert got.names == [c["name"] for c in want["channels"]]
    for c in want["channels"]:
        g = got[c["name"]]
        assert g.unit == c["unit"]
        assert g.frequency_hz.tolist() == c["frequency_hz"], c["name"]
        assert g.h.real.tolist() == c["re"], c["name"]
        assert g.h.imag.tolist() == c["im"], c["name"]


def listing(d: Path):
    """The names a command left in a folder (its lock file aside); None: no folder at all
    (an interrupted or refused first run removes the folder it created)."""
    if not d.exists():
        return None
    return sorted(p.name for p in d.iterdir() if p.name != ".carvib.lock")


@pytest.fixture()
def scenes(tmp_path: Path) -> Path:
    """A copy of scenes/ (for files a test writes beside the shipped ones)."""
    d = tmp_path / "scenes"
    shutil.copytree(SCENES, d)
    return d


# --------------------------------------------------------------------------- modes, Scene


def test_modes_match_cli(cli: Path) -> None:
    want = json.loads(run_cli(cli, "modes", SCENES / "vehicle.toml", "--json").stdout)
    got = carvib.modes(SCENES / "vehicle.toml")
    assert len(got) == len(want["modes"]) > 10
    assert got.dofs == want["dofs"]
    assert got.friction == want["friction"]
    assert got.frequency_hz.tolist() == [m["frequency_hz"] for m in want["modes"]]
    assert got.damping_ratio.tolist() == [m["damping_ratio"] for m in want["modes"]]
    assert got.labels == [m["label"] for m in want["modes"]]
    for i, m in enumerate(want["modes"]):
        assert [s["name"] for s in m["sensors"]] == got.sensors
        assert got.shapes[i].real.tolist() == [s["re"] for s in m["sensors"]]
        assert got.shapes[i].imag.tolist() == [s["im"] for s in m["sensors"]]
    sliding = carvib.modes(SCENES / "vehicle.toml", friction="sliding")
    want_s = json.loads(run_cli(cli, "modes", SCENES / "vehicle.toml", "--json", "--sliding").stdout)
    assert sliding.frequency_hz.tolist() == [m["frequency_hz"] for m in want_s["modes"]]
    assert sliding.frequency_hz.tolist() != got.frequency_hz.tolist()


def test_scene_set_matches_cli_on_the_edited_file(cli: Path, scenes: Path) -> None:
    key = "joints.top_mount_*.dofs[0].stiffness"
    s = carvib.Scene.load(scenes / "shaker.toml")
    assert Path(s.model_file).name == "vehicle.toml"
    k0 = s[key]
    assert k0 == s.nominal(key) > 0
    assert key in s and "no.such.key" not in s
    s[key] = 1.3 * k0
    assert s[key] == 1.3 * k0 and s.nominal(key) == k0
    assert s.changes() == [(key, 1.3 * k0)]
    # The same change through a file and the command line.
    edited = scenes / "vehicle.toml"
    edited.write_text(s.text())
    assert "was" in s.text() and "was" not in s.text(annotate=False)
    want = json.loads(run_cli(cli, "modes", scenes / "shaker.toml", "--json").stdout)
    got = carvib.modes(s)
    assert got.frequency_hz.tolist() == [m["frequency_hz"] for m in want["modes"]]
    nominal = carvib.modes(SCENES / "shaker.toml")
    assert got.frequency_hz.tolist() != nominal.frequency_hz.tolist()
    edited.write_text((SCENES / "vehicle.toml").read_text())  # reset() reads the file again
    s.reset()
    assert s.changes() == [] and s[key] == k0
    assert carvib.modes(s).frequency_hz.tolist() == nominal.frequency_hz.tolist()


def test_errors_carry_file_line_key(tmp_path: Path) -> None:
    if carvib is None:
        _need("the carvib package is not installed")
    s = carvib.Scene.load(SCENES / "vehicle.toml")
    with pytest.raises(carvib.CarvibError) as e:
        s["bodies.engine.mass"] = -5.0
    assert e.value.key == "bodies.engine.mass"
    assert e.value.file is not None and e.value.file.endswith("vehicle.toml")
    assert isinstance(e.value.line, int) and e.value.line > 0
    assert "bodies.engine.mass" in str(e.value)
    assert s["bodies.engine.mass"] > 0  # the scene is as it was
    with pytest.raises(carvib.CarvibError) as e:
        s["joints.no_such_joint.dofs[0].stiffness"] = 1.0
    assert e.value.key == "joints.no_such_joint.dofs[0].stiffness"
    # A wrong value in a file: the file, its line and the key.
    bad = tmp_path / "bad.toml"
    text = (SCENES / "biw.toml").read_text()
    assert "mass = " in text
    i = text.index("mass = ")
    j = text.index("\n", i)
    bad.write_text(text[:i] + "mass = -3.0" + text[j:])
    line = text[:i].count("\n") + 1
    with pytest.raises(carvib.CarvibError) as e:
        carvib.modes(bad)
    assert e.value.file == str(bad)
    assert e.value.key is not None and e.value.key.endswith("mass"), e.value.key
    assert e.value.line is not None and abs(e.value.line - line) <= 3, (e.value.line, line)
    with pytest.raises(carvib.CarvibError) as e:
        carvib.modes(tmp_path / "missing.toml")
    assert e.value.file == str(tmp_path / "missing.toml")
    with pytest.raises(carvib.CarvibError, match="friction"):
        carvib.modes(SCENES / "vehicle.toml", friction="glued")


# --------------------------------------------------------------------------- linear FRF


def test_linear_frf_matches_cli(cli: Path, tmp_path: Path) -> None:
    run_cli(cli, "frf", "--linear", SCENES / "shaker.toml", "--out", tmp_path / "cli")
    want = frf_json(tmp_path / "cli/frf.json")
    got = carvib.linear_frf(SCENES / "shaker.toml", out=tmp_path / "py")
    assert_frf_equal(got, want)
    assert listing(tmp_path / "py") == listing(tmp_path / "cli")
    assert frf_json(tmp_path / "py/frf.json") == want
    # Without `out`: the same numbers, no files.
    assert_frf_equal(carvib.linear_frf(SCENES / "shaker.toml"), want)
    # An existing folder is refused as by the command, unless overwrite.
    with pytest.raises(carvib.CarvibError, match="exist"):
        carvib.linear_frf(SCENES / "shaker.toml", out=tmp_path / "py")
    carvib.linear_frf(SCENES / "shaker.toml", out=tmp_path / "py", overwrite=True)


# --------------------------------------------------------------------------- run, recording, frf

RUN_ARGS = ["--duration", "3", "--start-time", "2026-12-20T09:30:00Z", "-q"]


@pytest.fixture(scope="module")
def shaker_runs(tmp_path_factory: pytest.TempPathFactory) -> tuple:
    c = _cli() if carvib is not None else None
    if c is None:
        _need("the carvib package is not installed")
    d = tmp_path_factory.mktemp("runs")
    run_cli(c, "run", SCENES / "shaker.toml", "--out", d / "cli", *RUN_ARGS)
    seen: list = []
    r = carvib.run(
        SCENES / "shaker.toml", out=d / "py", duration=3, start_time="2026-12-20T09:30:00Z",
        progress=seen.append,
    )
    return c, d, r, seen


def test_run_matches_cli(shaker_runs: tuple) -> None:
    cli, d, r, seen = shaker_runs
    assert r.out == str(d / "py") and r.recording == str(d / "py/recording.mcap")
    assert Path(r.report).is_file() and Path(r.layout).is_file()
    assert listing(d / "py") == listing(d / "cli")
    # The same simulation: the recordings are the same bytes.
    assert (d / "py/recording.mcap").read_bytes() == (d / "cli/recording.mcap").read_bytes()
    want = frf_json(d / "cli/frf.json")
    assert_frf_equal(r.frf, want)
    assert frf_json(d / "py/frf.json") == want
    assert (d / "py/frf.csv").read_bytes() == (d / "cli/frf.csv").read_bytes()
    assert r.stats["duration_s"] == 3.0
    # Progress reached the callback, in order, as Progress objects.
    assert seen and all(isinstance(p, carvib.Progress) for p in seen)
    assert [p.steps_done for p in seen] == sorted(p.steps_done for p in seen)
    assert 0.0 <= seen[-1].fraction <= 1.0


def test_read_recording_against_the_mcap_reader(shaker_runs: tuple) -> None:
    """The channels as the independent `mcap` package decodes them."""
    mcap_reader = pytest.importorskip("mcap.reader") if not REQUIRE else __import__("mcap.reader").reader
    from mcap_protobuf.decoder import DecoderFactory

    _, d, _, _ = shaker_runs
    rec = carvib.read_recording(d / "py/recording.mcap")
    with open(d / "py/recording.mcap", "rb") as f:
        reader = mcap_reader.make_reader(f)
        summary = reader.get_summary()
        t0 = summary.statistics.message_start_time
        # Scalar channels are grouped: one protobuf message per group and time step, one
        # field per channel; the group channel's `carvib.channels` metadata names them.
        fields: dict = {}
        for c in summary.channels.values():
            for e in json.loads(c.metadata.get("carvib.channels", "[]")):
                fields.setdefault(c.topic, []).append((e["topic"], e["name"]))
        want: dict = {}
        dec = DecoderFactory()
        decoders: dict = {}
        for schema, ch, msg in reader.iter_messages(log_time_order=True):
            if ch.topic not in fields:
                continue
            if ch.id not in decoders:
                decoders[ch.id] = dec.decoder_for("protobuf", schema)
            m = decoders[ch.id](msg.data)
            for topic, name in fields[ch.topic]:
                t, v = want.setdefault(topic, ([], []))
                t.append((msg.log_time - t0) * 1e-9)
                v.append(getattr(m, name))
    assert sorted(rec.topics) == sorted(want)
    for topic, (t, v) in want.items():
        assert rec[topic].time.tolist() == t, topic
        assert rec[topic].values.tolist() == v, topic
    some = rec.topics[:2]
    part = carvib.read_recording(d / "py/recording.mcap", topics=some)
    assert part.topics == some
    assert rec.metadata == json.loads(json.dumps(rec.metadata)) and rec.metadata


def test_frf_of_a_recording_matches_cli(shaker_runs: tuple, tmp_path: Path) -> None:
    cli, d, _, _ = shaker_runs
    rec = d / "cli/recording.mcap"
    run_cli(cli, "frf", rec, "--out", tmp_path / "cli", "--resolution", "2", "--window", "hamming")
    want = frf_json(tmp_path / "cli/frf.json")
    got = carvib.frf(rec, out=tmp_path / "py", resolution=2.0, window="hamming")
    assert_frf_equal(got, want)
    assert listing(tmp_path / "py") == listing(tmp_path / "cli")
    assert_frf_equal(carvib.frf(rec, resolution=2.0, window="hamming"), want)
    with pytest.raises(carvib.CarvibError, match="window"):
        carvib.frf(rec, window="blackman")


_INTERRUPTED_RUN = """
import sys, carvib
try:
    carvib.run(sys.argv[1], out=sys.argv[2], duration=3)
except KeyboardInterrupt as e:
    print("KeyboardInterrupt:", e)
    sys.exit(130)
print("finished")
"""


def test_interrupted_run_leaves_what_the_cli_leaves(cli: Path, tmp_path: Path) -> None:
    """Ctrl-C at the same phase (CARVIB_FAULT raises SIGINT there: no timing) in both."""
    for phase in ["simulate", "outputs"]:
        env = dict(os.environ, CARVIB_FAULT=f"sigint:{phase}")
        c = run_cli(cli, "run", SCENES / "shaker.toml", "--out", tmp_path / f"cli-{phase}",
                    "--duration", "3", "-q", env=env, ok=False)
        assert c.returncode != 0
        p = subprocess.run(
            [sys.executable, "-c", _INTERRUPTED_RUN, str(SCENES / "shaker.toml"),
             str(tmp_path / f"py-{phase}")],
            capture_output=True, text=True, env=env,
        )
        assert p.returncode == 130, (p.stdout, p.stderr)
        assert "KeyboardInterrupt" in p.stdout
        left = listing(tmp_path / f"py-{phase}")
        assert left == listing(tmp_path / f"cli-{phase}"), phase
        # Nothing committed: the staged files (the .partial recording among them) are
        # removed with the staging folder, and the folder the run created with them.
        assert left is None, left


def test_ctrl_c_in_process_then_the_next_run_commits(tmp_path: Path) -> None:
    """After an interrupted run the same interpreter runs again and writes its outputs."""
    if carvib is None:
        _need("the carvib package is not installed")
    code = f"""
import os, signal, carvib
def stop(p):
    if p.fraction > 0.2:
        os.kill(os.getpid(), signal.SIGINT)
try:
    carvib.run({str(SCENES / 'shaker.toml')!r}, out={str(tmp_path / 'a')!r}, duration=3, progress=stop)
    print("not interrupted")
except KeyboardInterrupt:
    print("interrupted")
r = carvib.run({str(SCENES / 'shaker.toml')!r}, out={str(tmp_path / 'b')!r}, duration=3)
print("second", os.path.exists(r.recording))
"""
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert p.returncode == 0, p.stderr
    assert "interrupted" in p.stdout and "second True" in p.stdout, p.stdout
    assert listing(tmp_path / "a") is None


# --------------------------------------------------------------------------- compare, update, study


def test_compare_matches_cli(cli: Path, tmp_path: Path) -> None:
    uff = SCENES / "update/vehicle_frf.uff"
    run_cli(cli, "compare", uff, SCENES / "shaker.toml", "--out", tmp_path / "cli")
    c = carvib.compare(uff, SCENES / "shaker.toml", out=tmp_path / "py")
    want = json.loads((tmp_path / "cli/compare.json").read_text())
    assert json.loads((tmp_path / "py/compare.json").read_text()) == want
    assert (tmp_path / "py/compare.csv").read_bytes() == (tmp_path / "cli/compare.csv").read_bytes()
    assert listing(tmp_path / "py") == listing(tmp_path / "cli")
    assert len(want["pairs"]) >= 5
    pairs = c.pairs
    assert list(pairs["f_test_hz"]) == [p["f_test_hz"] for p in want["pairs"]]
    assert list(pairs["mac"]) == [p["mac"] for p in want["pairs"]]
    assert list(pairs["label"]) == [p["label"] for p in want["pairs"]]
    assert c.mac.tolist() == want["mac"]
    assert c.channels == want["channels"]
    with pytest.raises(carvib.CarvibError, match="min_mac"):
        carvib.compare(uff, SCENES / "shaker.toml", out=tmp_path / "x", min_mac=1.5)


def test_update_matches_cli(cli: Path, tmp_path: Path) -> None:
    spec = SCENES / "update_vehicle.toml"
    run_cli(cli, "update", spec, "--out", tmp_path / "cli")
    iters: list = []
    u = carvib.update(spec, out=tmp_path / "py", progress=lambda i, c, n: iters.append((i, c, n)))
    want = json.loads((tmp_path / "cli/update.json").read_text())
    got = json.loads((tmp_path / "py/update.json").read_text())
    want.pop("wall_s"), got.pop("wall_s")
    assert got == want
    assert listing(tmp_path / "py") == listing(tmp_path / "cli")
    assert (tmp_path / "py/vehicle.toml").read_bytes() == (tmp_path / "cli/vehicle.toml").read_bytes()
    assert list(u.parameters["updated"]) == [p["updated"] for p in want["parameters"]]
    assert u.cost_after == want["cost_after"] < u.cost_before
    assert iters and iters[-1][1] == min(c for _, c, _ in iters)
    # The updated scene loads, and is the one the command wrote.
    s = carvib.Scene.load(u.scene)
    assert Path(s.model_file).read_bytes() == (tmp_path / "cli/vehicle.toml").read_bytes()
    with pytest.raises(carvib.CarvibError, match="exist \\(an earlier run\\)"):
        carvib.update(spec, out=tmp_path / "py")


def test_study_matches_cli(cli: Path, scenes: Path) -> None:
    text = (scenes / "study_modes.toml").read_text().replace("samples = 200", "samples = 6")
    assert "samples = 6" in text
    (scenes / "small.toml").write_text(text)
    run_cli(cli, "study", scenes / "small.toml", "--out", scenes / "cli", "--jobs", "1", "-q")
    st = carvib.study(scenes / "small.toml", out=scenes / "py", jobs=1)
    want = (scenes / "cli/results.csv").read_bytes()
    assert (scenes / "py/results.csv").read_bytes() == want
    rows = list(csv.DictReader((scenes / "cli/results.csv").read_text().splitlines()))
    assert len(rows) == 6
    res = st.results
    for col in st.parameters + st.outputs:
        assert [float(x) for x in res[col]] == [float(r[col]) for r in rows], col
    assert [int(x) for x in res["sample"]] == [int(r["sample"]) for r in rows]
    # Resume: the samples already there are kept, nothing is evaluated again.
    again = carvib.study(scenes / "small.toml", out=scenes / "py", jobs=1)
    assert (scenes / "py/results.csv").read_bytes() == want
    assert again.failed == st.failed


def test_tables_without_pandas(monkeypatch: pytest.MonkeyPatch) -> None:
    if carvib is None:
        _need("the carvib package is not installed")
    import builtins

    real = builtins.__import__

    def no_pandas(name, *a, **k):
        if name == "pandas":
            raise ImportError("no pandas here")
        return real(name, *a, **k)

    monkeypatch.setattr(builtins, "__import__", no_pandas)
    t = carvib.table([{"a": 1.5, "b": "x"}, {"a": 2.5, "b": "y"}])
    assert isinstance(t, dict) and t["a"].tolist() == [1.5, 2.5] and t["b"].tolist() == ["x", "y"]


def test_example_script_runs(tmp_path: Path) -> None:
    if carvib is None:
        _need("the carvib package is not installed")
    pytest.importorskip("pyuff") if not REQUIRE else None
    ex = ROOT / "docs/python_example.py"
    assert len(ex.read_text().splitlines()) < 40
    p = subprocess.run([sys.executable, str(ex), str(tmp_path)], capture_output=True, text=True, cwd=ROOT)
    assert p.returncode == 0, p.stderr
    assert (tmp_path / "overlay.png").is_file()
    assert "cost" in p.stdout
