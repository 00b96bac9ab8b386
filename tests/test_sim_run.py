"""Closed loop on the plant: the run log is a valid arcnav.run log; a seed repeats a run; the experiment CLI."""
from __future__ import annotations

import io
import json
import math

import pytest
from planning_fixtures import open_map
from rerun.chunk import RrdReader
from sim_helpers import DT_S, GM_LIB, gm_library
from test_execution_loop import _documented_fields

from arcnav.cli.main import run as cli
from arcnav.execution.runner import run
from arcnav.execution.step import ExecEnv, ExecutorOptions, start
from arcnav.planning.planner import plan_query
from arcnav.planning.problem import PlannerOptions, Query
from arcnav.primitives.tracks import read_tracks
from arcnav.sim import open_mujoco_robot


@pytest.fixture(scope="module")
def straight_case():
    lib = gm_library()
    m = open_map(8.0, 5.0, 0.1)
    s, g = (2.0, 2.5, 0.0), (3.0, 2.5, 0.0)
    env = ExecEnv(m, lib, PlannerOptions(time_limit_s=5.0))
    plan = plan_query(env.context(()), Query(s, g, 0.35, math.radians(60)))
    return m, lib, env, plan, s


def _run(case, seed):
    m, lib, env, plan, s = case
    bot = open_mujoco_robot(lib, world=m, start_pose=s, seed=seed, timestep_s=DT_S)
    buf = io.StringIO()
    res = run(bot, start(plan), env, ExecutorOptions(max_cycles=12), log_file=buf)
    return res, [json.loads(x) for x in buf.getvalue().splitlines()], bot


def test_a_run_on_the_plant_writes_a_valid_run_log(straight_case):
    res, lines, bot = _run(straight_case, seed=1)
    assert lines[0]["type"] == "header" and lines[-1]["type"] == "final"
    doc = _documented_fields()
    cli_only = {"robot", "world", "sim"}
    conditional = {"faults", "fault_details", "new_plan", "collisions"}
    for rec in lines:
        names = doc[rec["type"]] | {"type"}
        assert set(rec) <= names, set(rec) - names
        assert names - cli_only - conditional <= set(rec) | {"type"}, names - set(rec)
    cycles = [r for r in lines if r["type"] == "cycle"]
    assert cycles and all(r["true_pose"] is not None and r["observed_pose"] is not None for r in cycles)
    fin = lines[-1]
    assert fin["collisions"] == bot.collisions == 0
    assert fin["true_reached"] is True, fin


def test_a_seed_makes_a_run_repeatable(straight_case):
    def strip(recs):   # wall-clock timings differ, nothing else may
        out = []
        for r in recs:
            r = {k: v for k, v in r.items() if k not in ("step_time_s", "planning_time_s")}
            if "new_plan" in r:
                r["new_plan"] = {k: v for k, v in r["new_plan"].items() if k != "planning_time_s"}
            out.append(r)
        return out

    _, a, _ = _run(straight_case, seed=3)
    _, b, _ = _run(straight_case, seed=3)
    _, c, _ = _run(straight_case, seed=4)
    assert strip(a[1:]) == strip(b[1:])
    assert strip(a[1:]) != strip(c[1:])          # the tracker's noise is seeded


def test_experiment_cli_writes_tracks_and_a_recording(tmp_path, capsys):
    out, rrd = tmp_path / "t.csv", tmp_path / "e.rrd"
    code = cli(["sim", "experiment", "--a3", "10", "--k1", "0", "--direction", "forward", "--trials", "2", "--cycles", "1",
                "--timestep-s", str(DT_S), "--out", str(out), "--rrd", str(rrd)])
    assert code == 0, capsys.readouterr().err
    trials = read_tracks(out)
    assert len(trials) == 2 and {t.a3_deg for t in trials} == {10.0}
    assert all(abs(t.duration_s - 4.0) < 0.05 and t.n_frames >= 115 for t in trials)    # 1 cycle at 30 fps
    assert all(str(t.extra["source"]).startswith("mujoco:robophysical:carpet") for t in trials)
    assert "SIMULATED" in out.read_text().splitlines()[3]
    ents = {str(c.entity_path) for c in RrdReader(rrd).stream().to_chunks()}
    assert {"/world/physics/segments", "/world/physics/feet", "/world/physics/antenna", "/world/physics/legs"} <= ents


def test_arcnav_run_robot_mujoco_end_to_end(tmp_path, capsys):
    mp = tmp_path / "open.yaml"
    mp.write_text("format: arcnav.map\nversion: 1\nbounds: [0.0, 0.0, 8.0, 5.0]\nresolution_m: 0.05\n"
                  "obstacles:\n  boxes:\n    - {centre: [6.5, 4.0], size: [0.5, 0.5], yaw_deg: 0}\n"
                  "scenario:\n  start: [2.0, 2.5, 0.0]\n  goal: [3.0, 2.5, 0.0]\n"
                  "  goal_tolerance: {xy_m: 0.35, theta_deg: 60}\n", encoding="utf-8")
    log = tmp_path / "run.jsonl"
    code = cli(["run", str(mp), "--robot", "mujoco", "--library", str(GM_LIB), "--terrain", "linoleum",
                "--max-cycles", "8", "--log", str(log), "--seed", "2"])
    out = capsys.readouterr()
    lines = [json.loads(x) for x in log.read_text().splitlines()]
    assert lines[0]["robot"] == "mujoco" and lines[0]["sim"]["terrain"] == "linoleum"
    assert lines[-1]["type"] == "final" and lines[-1]["collisions"] == 0
    assert code == (0 if lines[-1]["success"] else 1), out.err
    assert "body-obstacle contact" in out.out
    assert cli(["run", str(mp), "--robot", "mujoco", "--terrain", "mud"]) == 2
    assert "unknown terrain 'mud'" in capsys.readouterr().err
    assert cli(["run", str(mp), "--robot", "sim", "--terrain", "carpet"]) == 2
    assert "--terrain is for --robot mujoco" in capsys.readouterr().err
