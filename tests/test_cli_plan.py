"""``arcnav plan`` and ``arcnav bench`` from the command line: outputs, exit codes, the OMPL log."""
from __future__ import annotations

import itertools
import json
import math
import sqlite3
from pathlib import Path

import numpy as np
import pytest

from arcnav import se2
from arcnav.cli.main import run

ROOT = Path(__file__).resolve().parents[1]
MAPS = ROOT / "maps"


def _one_line_error(capsys):
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    assert err[0].startswith("arcnav: error:") and "Traceback" not in err[0]
    return err[0]


def test_plan_shipped_scenario_writes_plan_json(tmp_path, capsys, lib_file):
    out = tmp_path / "plan.json"
    code = run(["plan", str(MAPS / "wall_corner.yaml"), "--library", str(lib_file), "--json", str(out)])
    text = capsys.readouterr().out
    assert code == 0
    assert "cycles" in text and "planned in" in text and "gaits:" in text
    d = json.loads(out.read_text())
    # the robot's size and how tightly the library turns, where a newcomer looks (from the library itself)
    from arcnav.primitives.library import load_library

    lib = load_library(lib_file)
    line = next(x for x in text.splitlines() if x.startswith("robot "))
    assert f"body {lib.body_length_m:.2f} x {lib.body_width_m:.2f} m" in line and "turning radius" in line
    turn = max(abs(p.dtheta_rad) for p in lib.primitives)
    assert f"at most {np.degrees(turn):.1f} deg per cycle" in line
    assert d["format"] == "arcnav.plan" and d["status"] == "solved" and d["planner"] == "lattice"
    assert d["cycles"] == len(d["steps"]) > 0
    assert np.allclose(d["steps"][0]["start_pose"], d["start"])
    for a, b in itertools.pairwise(d["steps"]):
        assert a["end_pose"] == b["start_pose"]
    end = d["steps"][-1]["end_pose"]
    assert math.hypot(end[0] - d["goal"][0], end[1] - d["goal"][1]) <= d["goal_tolerance"]["xy_m"]
    assert abs(se2.angle_diff(end[2], d["goal"][2])) <= d["goal_tolerance"]["theta_rad"] + 1e-9
    assert len(d["path"]) >= 8 * d["cycles"]
    assert f"{d['cycles']} cycles" in text


def test_plan_with_explicit_query_and_flags(tmp_path, capsys, lib_file):
    out = tmp_path / "p.json"
    code = run(["plan", str(MAPS / "wall_corner.yaml"), "--library", str(lib_file), "--start", "2,3,0",
                "--goal", "4,9,90", "--goal-tol", "0.3,20", "--weight", "2", "--no-backward", "--time-limit", "5",
                "--json", str(out)])
    assert code == 0, capsys.readouterr().err
    d = json.loads(out.read_text())
    assert all(s["direction"] == "forward" for s in d["steps"])
    assert d["goal_tolerance"]["theta_rad"] == pytest.approx(math.radians(20))


def test_plan_default_library(capsys):
    code = run(["plan", str(MAPS / "wall_corner.yaml")])
    assert code == 0, capsys.readouterr().err
    assert "robophysical" not in capsys.readouterr().err


@pytest.mark.parametrize("args, needle", [
    (["--start", "6,3.5,0"], "start"),            # inside the wall
    (["--start", "1,2"], "--start"),             # malformed
    (["--goal", "100,100,0"], "goal"),            # outside the map
    (["--planner", "nope"], "--planner"),
    (["--library", "/no/such/library.json"], "library.json"),
    (["--weight", "0.5"], "--weight"),
])
def test_bad_input_exit_2(capsys, lib_file, args, needle):
    argv = ["plan", str(MAPS / "wall_corner.yaml")] + (["--library", str(lib_file)] if "--library" not in args else []) + args
    assert run(argv) == 2
    assert needle in _one_line_error(capsys)


def test_unreachable_exit_1(tmp_path, capsys, lib_file):
    m = tmp_path / "split.yaml"
    m.write_text("format: arcnav.map\nversion: 1\nname: split\nbounds: [0, 0, 10, 6]\nresolution_m: 0.1\n"
                 "obstacles:\n  boxes:\n    - {centre: [5.0, 3.0], size: [0.4, 6.0], yaw_deg: 0}\n"
                 "scenario:\n  start: [2.0, 3.0, 0.0]\n  goal: [8.0, 3.0, 0.0]\n  goal_tolerance: {xy_m: 0.3, theta_deg: 180}\n")
    assert run(["plan", str(m), "--library", str(lib_file)]) == 1
    assert "unreachable" in _one_line_error(capsys)


def test_plan_rrd(tmp_path, capsys, lib_file):
    rrd = tmp_path / "plan.rrd"
    code = run(["plan", str(MAPS / "wall_corner.yaml"), "--library", str(lib_file), "--rrd", str(rrd), "--tree"])
    assert code == 0, capsys.readouterr().err
    assert rrd.exists() and rrd.stat().st_size > 1000


def test_bench_writes_an_ompl_log(tmp_path, capsys, lib_file):
    log = tmp_path / "bench.log"
    code = run(["bench", str(MAPS / "wall_corner.yaml"), str(MAPS / "forest.yaml"), "--planners", "lattice,ompl-rrtconnect",
                "--library", str(lib_file), "--time-limit", "3", "--log", str(log)])
    out = capsys.readouterr().out
    assert code == 0
    assert "lattice" in out and "t_med" in out
    logs = sorted(tmp_path.glob("bench-*.log"))
    assert len(logs) == 2
    from ompl.tools import readBenchmarkLog

    db = tmp_path / "bench.db"
    readBenchmarkLog(str(db), [str(p) for p in logs], False)
    con = sqlite3.connect(db)
    n_runs = con.execute("SELECT COUNT(*) FROM runs").fetchone()[0]
    planners = {r[0] for r in con.execute("SELECT name FROM plannerConfigs")}
    solved = con.execute("SELECT SUM(solved) FROM runs r JOIN plannerConfigs p ON r.plannerid = p.id "
                         "WHERE p.name = 'arcnav_lattice'").fetchone()[0]
    con.close()
    assert n_runs == 4 and planners == {"arcnav_lattice", "arcnav_ompl-rrtconnect"}
    assert solved == 2


def test_plan_png_draws_the_plan(tmp_path, capsys, lib_file):
    from PIL import Image

    out = tmp_path / "plan.png"
    code = run(["plan", str(MAPS / "wall_corner.yaml"), "--library", str(lib_file), "--png", str(out)])
    assert code == 0, capsys.readouterr().err
    with Image.open(out) as im:
        assert im.format == "PNG" and im.size[0] > 200 and im.size[1] > 200
    assert out.stat().st_size < 200_000


def test_plan_png_into_missing_directory_is_exit_2(tmp_path, capsys, lib_file):
    code = run(["plan", str(MAPS / "wall_corner.yaml"), "--library", str(lib_file), "--png", str(tmp_path / "no" / "p.png")])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and "--png" in err[0]
