"""Every demo runs as a user runs it, and its --json holds the numbers it promises."""

import json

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
