"""`arcnav gm simulate | analyze`."""
from __future__ import annotations

import json

import pytest

from arcnav.cli.main import run


def test_simulate_prints_the_cycle(capsys):
    assert run(["gm", "simulate", "--a3", "-12", "--k1", "0.2", "--steps", "96"]) == 0
    out = capsys.readouterr().out
    assert out.startswith("body") and "markers" in out and "dtheta -" in out


@pytest.mark.parametrize("argv", [["gm", "simulate", "--direction", "left"], ["gm", "simulate", "--robot", "nope"],
                                  ["gm", "analyze", "--robot", "/nonexistent/robot.yaml"]])
def test_bad_input_is_exit_2(capsys, argv):
    assert run(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("arcnav: error:")


def test_analyze_quick_writes_figures_and_summary(tmp_path, capsys):
    assert run(["gm", "analyze", "--quick", "--out", str(tmp_path)]) == 0
    for name in ("height_cylinder.png", "height_plane.png", "turning_vs_a3.png", "offset_delta.png", "load_models.png",
                 "robust_choice.png", "loads_cycle.png", "physics.png"):
        assert (tmp_path / name).read_bytes()[:4] == b"\x89PNG"
    data = json.loads((tmp_path / "summary.json").read_text())
    anti = data["profiles"]["antiphase"]["0"]
    # the symmetry: A3 sin(phi) does not turn with antiphase legs; with inphase legs the straight gait turns
    assert max(abs(v) for v in anti["A3 sin(phi)"]["dtheta_deg"]) < 1e-6
    assert abs(data["profiles"]["inphase"]["0"]["A3 sin(phi)"]["dtheta_deg"][0]) > 1.0
    assert data["two_wave_offset"] and data["robust_search"]["chosen"] is not None
    # against the physics reference the static loads do better than the equal ones (docs/gm-analysis.md sec. 4a)
    err = data["plant_errors"]
    assert err["static"]["mae_dtheta_deg"] < err["equal"]["mae_dtheta_deg"]
    assert err["static"]["same_sign"] > err["equal"]["same_sign"]
    assert "| antiphase |" in (tmp_path / "summary.md").read_text()
