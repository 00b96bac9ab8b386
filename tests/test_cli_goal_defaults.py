"""``arcnav plan`` / ``arcnav run``: a goal pose means a pose by default, "any heading" only when asked, and the
honest figures of a plan (travelled length, duration, backward cycles, the goal error) in the summary and JSON."""
from __future__ import annotations

import json
import math
import re
from pathlib import Path

import pytest

from arcnav import se2
from arcnav.cli.main import run
from arcnav.primitives.library import load_library

ROOT = Path(__file__).resolve().parents[1]
OPEN_MAP = ("format: arcnav.map\nversion: 1\nname: open\nbounds: [0, 0, 12, 8]\nresolution_m: 0.05\n"
            "obstacles:\n  boxes:\n    - {centre: [10.5, 1.0], size: [0.4, 0.4], yaw_deg: 0}\n")


@pytest.fixture(scope="module")
def open_map(tmp_path_factory):
    p = tmp_path_factory.mktemp("map") / "open.yaml"
    p.write_text(OPEN_MAP)
    return p


def _one_line_error(capsys):
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    assert err[0].startswith("arcnav: error:") and "Traceback" not in err[0]
    return err[0]


def _plan(capsys, tmp_path, open_map, lib_file, *args):
    out = tmp_path / "p.json"
    code = run(["plan", str(open_map), "--library", str(lib_file), "--json", str(out), *args])
    text = capsys.readouterr()
    assert code == 0, text.err
    return json.loads(out.read_text()), text.out


@pytest.mark.parametrize("command", ["plan", "run"])
def test_help_shows_the_default_tolerance_and_the_any_form(capsys, command):
    assert run([command, "--help"]) == 0
    text = " ".join(capsys.readouterr().out.split())  # the help as one line, however it is wrapped
    opt = text[text.index("--goal-tol"):][:240]
    assert "default 0.25 m, 14.3 deg" in opt and "'any' for any heading" in opt


def test_a_goal_pose_means_a_pose_by_default(tmp_path, capsys, open_map, lib_file):
    """--goal without --goal-tol: 0.25 m and 0.25 rad; the plan's end (re-chained here from the steps'
    poses) is within both."""
    d, text = _plan(capsys, tmp_path, open_map, lib_file, "--start", "2,2,0", "--goal", "8,5,-60")
    assert d["goal_tolerance"] == {"xy_m": 0.25, "theta_rad": 0.25, "any_heading": False}
    end = d["steps"][-1]["end_pose"]
    assert abs(se2.angle_diff(end[2], math.radians(-60))) <= 0.25 + 1e-9
    assert math.hypot(end[0] - 8, end[1] - 5) <= 0.25 + 1e-9
    assert "(tolerance 0.25 m, 14.3 deg)" in text


def test_any_heading_only_when_asked(tmp_path, capsys, open_map, lib_file):
    d, text = _plan(capsys, tmp_path, open_map, lib_file, "--start", "2,2,0", "--goal", "8,5,-60",
                    "--goal-tol", "0.3,any")
    assert d["goal_tolerance"] == {"xy_m": 0.3, "theta_rad": math.pi, "any_heading": True}
    assert "(tolerance 0.3 m, any heading)" in text


@pytest.mark.parametrize("value", ["0.3", "0.3,anyway", "0.3,-5", "0,20", "a,b", "0.3,20,1", "0.3,nan"])
def test_bad_goal_tol_is_exit_2_naming_the_flag(capsys, open_map, lib_file, value):
    code = run(["plan", str(open_map), "--library", str(lib_file), "--start", "2,2,0", "--goal", "8,5,0",
                "--goal-tol", value])
    assert code == 2
    assert _one_line_error(capsys).startswith("arcnav: error: --goal-tol:")


def test_bad_goal_tol_of_run_is_exit_2(capsys, open_map, lib_file, tmp_path):
    code = run(["run", str(open_map), "--library", str(lib_file), "--start", "2,2,0", "--goal", "8,5,0",
                "--goal-tol", "0.3,sideways", "--log", str(tmp_path / "run.jsonl")])
    assert code == 2
    assert "--goal-tol" in _one_line_error(capsys)


def test_summary_and_json_figures_of_a_backward_plan(tmp_path, capsys, open_map, lib_file):
    """A goal 3 m straight behind the start, heading unchanged: the plan walks backward. Oracles: the
    library's own arc lengths and period, summed here over the steps' primitives; the steps' directions."""
    d, text = _plan(capsys, tmp_path, open_map, lib_file, "--start", "6,4,0", "--goal", "3,4,0")
    lib = load_library(lib_file)
    by_id = {p.id: p for p in lib}
    n_back = sum(1 for s in d["steps"] if s["direction"] == "backward")
    assert n_back > 0 and d["backward_cycles"] == n_back
    exact = [s for s in d["steps"] if not s["interpolated"]]
    assert exact, "the straight run is made of library entries"
    assert d["travelled_m"] == pytest.approx(sum(by_id[s["primitive"]].arc_length_m for s in d["steps"]), rel=0.02)
    assert d["travelled_m"] == pytest.approx(3.0, abs=0.3)          # what it walks: about the 3 m asked
    assert d["duration_s"] == pytest.approx(d["cycles"] * lib.period_s) and d["gait_period_s"] == lib.period_s
    end = d["steps"][-1]["end_pose"]
    assert d["goal_error"]["xy_m"] == pytest.approx(math.hypot(end[0] - 3, end[1] - 4))
    assert d["goal_error"]["theta_rad"] == pytest.approx(abs(se2.angle_diff(end[2], 0.0)))
    # the summary says the same, labelled
    assert f"{d['cycles']} cycles, travelled {d['travelled_m']:.2f} m in {d['duration_s']:.0f} s" in text
    assert f"body path {d['length_m']:.2f} m" in text
    assert f"goal error {d['goal_error']['xy_m']:.3f} m, {math.degrees(d['goal_error']['theta_rad']):.1f} deg" in text
    assert (f"note: {n_back} of {d['cycles']} cycles backward (the antennae face forward: the robot is blind "
            "walking backward)") in text


def test_a_forward_plan_has_no_backward_note(tmp_path, capsys, open_map, lib_file):
    d, text = _plan(capsys, tmp_path, open_map, lib_file, "--start", "2,4,0", "--goal", "6,4,0", "--no-backward")
    assert d["backward_cycles"] == 0 and "backward cycles 0" in text
    assert "blind" not in text
    m = re.search(r"travelled ([\d.]+) m", text)
    assert m and float(m.group(1)) == pytest.approx(4.0, abs=0.3)


def test_run_says_the_initial_plans_figures_and_that_it_walks_backward(tmp_path, capsys, open_map, lib_file):
    code = run(["run", str(open_map), "--library", str(lib_file), "--start", "6,4,0", "--goal", "3,4,0",
                "--log", str(tmp_path / "run.jsonl")])
    out = capsys.readouterr().out
    assert code == 0, out
    line = next(ln for ln in out.splitlines() if ln.startswith("initial plan:"))
    m = re.match(r"initial plan: (\d+) cycles, travelled ([\d.]+) m in (\d+) s \(body path [\d.]+ m\), "
                 r"goal tolerance 0.25 m, 14.3 deg", line)
    assert m, line
    n = int(m.group(1))
    assert float(m.group(2)) == pytest.approx(3.0, abs=0.3) and int(m.group(3)) == n * load_library(lib_file).period_s
    assert f"note: {n} of {n} cycles backward" in out
