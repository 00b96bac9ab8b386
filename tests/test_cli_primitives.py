"""`arcnav primitives build | show | plot` and `arcnav gm`: outputs and the one-line error contract."""
from __future__ import annotations

import json
from pathlib import Path

import pytest

from arcnav.cli.main import run
from arcnav.primitives.library import load_library

ROOT = Path(__file__).resolve().parents[1]
SHIPPED = ROOT / "primitives" / "robophysical.gm-sim.json"
SMALL = ["--a3-max", "2", "--a3-step", "1", "--k1", "0,0.4", "--steps", "64", "--poses", "9"]


def _one_line_error(capsys, code):
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2
    assert len(err) == 1, err
    assert err[0].startswith("arcnav: error:") and "Traceback" not in err[0]
    return err[0]


def test_build_small_library(tmp_path, capsys):
    out = tmp_path / "lib.json"
    assert run(["primitives", "build", "--out", str(out), *SMALL]) == 0
    lib = load_library(out)
    assert len(lib) == 5 * 2 * 2
    assert lib.provenance["source"] == "gm-sim"
    assert lib.robot["name"] == "robophysical"
    assert lib.by_id("f+2.0_k0.4").dtheta_rad > 0
    assert "wrote" in capsys.readouterr().out


def test_build_from_a_robot_file(tmp_path):
    robot = tmp_path / "bot.yaml"
    robot.write_text("robot:\n  name: bot\n  n_segments: 6\n  segment_length_m: 0.2\n  segment_width_m: 0.08\n"
                     "  hip_width_m: 0.1\n  leg_length_m: 0.12\n")
    out = tmp_path / "bot.json"
    assert run(["primitives", "build", "--robot", str(robot), "--out", str(out), *SMALL]) == 0
    lib = load_library(out)
    assert lib.robot["n_segments"] == 6
    straight = lib.by_id("f+0.0_k0.0")
    assert abs(straight.dtheta_rad) < 1e-9 and abs(straight.dy_m) < 1e-6  # cycle start re-aligned


def test_show_prints_the_table(capsys):
    assert run(["primitives", "show", str(SHIPPED), "--k1", "0.2", "--direction", "forward"]) == 0
    out = capsys.readouterr().out
    assert "f+12.0_k0.2" in out and "b+12.0_k0.2" not in out and "f+12.0_k0.4" not in out


def test_plot_writes_a_png(tmp_path):
    out = tmp_path / "lib.png"
    assert run(["primitives", "plot", str(SHIPPED), "--out", str(out)]) == 0
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


@pytest.mark.parametrize("content,suffix", [
    ("robot:\n  n_segments: 5\n  segment_length_m: 0.2\n", ".yaml"),       # missing fields
    ("robot: [1, 2\n", ".yaml"),                                              # not YAML
    ('{"robot": {"n_segments": "x"}}', ".json"),                             # wrong type
    ('{"robot": ', ".json"),                                                  # not JSON
    ("", ".yaml"),                                                            # empty
])
def test_malformed_robot_file_is_exit_2(tmp_path, capsys, content, suffix):
    p = tmp_path / f"bad{suffix}"
    p.write_text(content)
    line = _one_line_error(capsys, run(["primitives", "build", "--robot", str(p), "--out", str(tmp_path / "o.json")]))
    assert str(p) in line


@pytest.mark.parametrize("content", [
    "gait:\n  leg_template: tripod\n", "gait:\n  duty_factor: 2\n", "gait:\n  turning_profile: 3\n", "gait: [\n",
])
def test_malformed_gait_file_is_exit_2(tmp_path, capsys, content):
    p = tmp_path / "gait.yaml"
    p.write_text(content)
    line = _one_line_error(capsys, run(["primitives", "build", "--gait", str(p), "--out", str(tmp_path / "o.json"), *SMALL]))
    assert str(p) in line


@pytest.mark.parametrize("argv", [
    ["primitives", "build", "--robot", "wall-e"],
    ["primitives", "build", "--k1", "a,b"],
    ["primitives", "build", "--directions", "sideways"],
    ["primitives", "show", "/nonexistent/lib.json"],
    ["primitives", "show", str(SHIPPED), "--direction", "up"],
    ["primitives", "plot", str(SHIPPED), "--out", "x.jpg"],
])
def test_bad_arguments_are_exit_2(capsys, argv):
    _one_line_error(capsys, run(argv))


def test_show_of_a_broken_library_is_exit_2(tmp_path, capsys):
    p = tmp_path / "lib.json"
    data = json.loads(SHIPPED.read_text())
    data["primitives"][0]["poses"] = [[0, 0]]
    p.write_text(json.dumps(data))
    _one_line_error(capsys, run(["primitives", "show", str(p)]))
