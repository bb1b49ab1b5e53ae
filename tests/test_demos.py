"""Every demo runs as a user runs it, and its --json holds the numbers it promises."""

import json
import math

import pytest

from ancf_ufl import TABLE1, RectangularSection
from ancf_ufl import analytic as an

from .conftest import run_script

SEC = RectangularSection(0.02, 0.02)


def test_cantilever_demo(tmp_path):
    out = tmp_path / "c.json"
    fig = tmp_path / "c.png"
    p = run_script(["demos/cantilever.py", "--json", out, "--figure", fig, "--refine", "4"])
    assert p.returncode == 0, p.stderr
    assert "Table 2" in p.stdout and "Traceback" not in p.stderr
    d = json.loads(out.read_text())
    assert d["tip_deflection_nonlocking_1el"] == pytest.approx(
        an.tip_deflection_nonlocking_1el(1, 1, TABLE1.E, SEC.I, 0.02), rel=1e-9)
    assert d["tip_deflection_classical_1el"] == pytest.approx(
        an.tip_deflection_classical_1el(1, 1, TABLE1.E, SEC.I, 0.02), rel=5e-5)
    assert [e["k"] for e in d["elastica"]] == [1, 2, 5, 10]
    for e in d["elastica"]:
        assert e["elements"] == 8
        assert e["v_over_L"] == pytest.approx(an.elastica_cantilever(e["k"])[0], rel=5e-4)
    assert fig.stat().st_size > 10_000


def test_thickness_locking_demo(tmp_path):
    out = tmp_path / "t.json"
    p = run_script(["demos/thickness_locking.py", "--json", out, "--figure", tmp_path / "t.png"])
    assert p.returncode == 0, p.stderr
    d = json.loads(out.read_text())
    assert d["mid_thickness_classical"] == pytest.approx(0.018540, abs=1e-6)
    assert d["mid_thickness_nonlocking"] == pytest.approx(0.02, rel=1e-3)


def test_pendulum_demo_short(tmp_path):
    out = tmp_path / "p.json"
    p = run_script(["demos/pendulum.py", "--t-end", "0.5", "--elements", "2", "--json", out,
                    "--figure", tmp_path / "f14.png", "--shapes", tmp_path / "f15.png"])
    assert p.returncode == 0, p.stderr
    d = json.loads(out.read_text())
    assert [round(x["t"], 6) for x in d["tip"]] == [0.0, 0.25, 0.5]
    for k in ("elements", "dt", "steps", "newton_iterations", "wall_time_solve", "wall_time_total"):
        assert k in d
    assert d["steps"] == 500 and d["elements"] == 2
    # the tip stays at distance ~L from the pin (axial strain of a hanging bar ~ 1e-4)
    for x in d["tip"]:
        assert math.hypot(x["x"], x["y"]) == pytest.approx(1.0, abs=1e-2)
