"""``arcnav run`` from the command line: exit codes 0 / 1 / 2, one-line errors, the log, the plan, the Rerun recording."""
from __future__ import annotations

import json
import math

import pytest
from planning_fixtures import small_library
from rerun.chunk import RrdReader

from arcnav.cli.main import run
from arcnav.primitives.library import save_library

MAP = """format: arcnav.map
version: 1
bounds: [0.0, 0.0, 14.0, 8.0]
resolution_m: 0.1
{obstacles}
scenario:
  start: [1.5, 4.0, 0.0]
  goal: [12.0, 4.0, 0.0]
  goal_tolerance: {{xy_m: 0.3, theta_deg: 30}}
"""


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    d = tmp_path_factory.mktemp("run")
    save_library(small_library(), d / "lib.json")
    (d / "plan.yaml").write_text(MAP.format(obstacles=""))
    # a box on the straight route that the planning map does not have
    (d / "world.yaml").write_text(MAP.format(obstacles="obstacles:\n  boxes:\n    - {centre: [6.2, 4.0], size: [0.4, 2.0]}"))
    # a thin post under the rear of the body at the start (beside the reference point, so the start is valid):
    # the antennae (ahead of the head) never feel it, the body overlaps it
    (d / "post.yaml").write_text(MAP.format(obstacles="obstacles:\n  boxes:\n    - {centre: [1.2, 4.1], size: [0.04, 0.04]}"))
    return d


def _one_line_error(capsys, prefix="arcnav: error:"):
    err = [x for x in capsys.readouterr().err.strip().splitlines() if x.startswith("arcnav:")]
    assert len(err) == 1, err
    assert err[0].startswith(prefix) and "Traceback" not in err[0]
    return err[0]


def test_run_reaches_the_goal_past_a_hidden_box(files, tmp_path, capsys):
    log, rrd, final = tmp_path / "run.jsonl", tmp_path / "run.rrd", tmp_path / "final.json"
    code = run(["run", str(files / "plan.yaml"), "--library", str(files / "lib.json"), "--world", str(files / "world.yaml"),
                "--log", str(log), "--rrd", str(rrd), "--json", str(final)])
    out = capsys.readouterr().out
    assert code == 0, out
    assert "status: reached" in out and "collisions (sim, sampled poses): 0" in out
    lines = [json.loads(x) for x in log.read_text().splitlines()]
    assert lines[0]["type"] == "header" and lines[0]["robot"] == "sim"
    assert lines[-1]["type"] == "final" and lines[-1]["status"] == "reached"
    cycles = [x for x in lines if x["type"] == "cycle"]
    assert len(cycles) == lines[-1]["cycles"] and lines[-1]["contacts"] >= 1 and lines[-1]["replans"] >= 1
    assert f"cycles: {len(cycles)}" in out
    plan = json.loads(final.read_text())
    assert plan["format"] == "arcnav.plan" and plan["status"] == "solved"
    # the final plan starts where the executor last replanned: at an estimate, not at the scenario's start
    assert math.hypot(plan["start"][0] - 1.5, plan["start"][1] - 4.0) > 1.0

    reader = RrdReader(rrd)
    chunks = reader.stream().to_chunks()
    ents = {str(c.entity_path) for c in chunks}
    for e in ("/world/map/occupancy", "/world/plan/path", "/world/plan/past", "/world/run/estimate",
              "/world/run/true", "/world/run/observed", "/world/run/contacts", "/world/run/body",
              "/world/true_map/obstacles", "/metrics/deviation_m"):
        assert e in ents, e
    est_rows = sum(c.num_rows for c in chunks if str(c.entity_path) == "/world/run/estimate" and "cycle" in c.timeline_names)
    assert est_rows == len(cycles)
    replans = sum(c.num_rows for c in chunks if str(c.entity_path) == "/world/plan/path" and "replan" in c.timeline_names)
    assert replans == lines[-1]["replans"]


def test_cycle_lines_are_whole_lines_with_an_eta(files, capsys, monkeypatch):
    # a narrow "terminal" (or none: pytest's capture is not one): every cycle is one line, whole, with the cycles
    # left of the current plan and the time they take at the library's period
    monkeypatch.setenv("COLUMNS", "40")
    code = run(["run", str(files / "plan.yaml"), "--library", str(files / "lib.json")])
    assert code == 0
    lines = capsys.readouterr().err.splitlines()
    cyc = [x for x in lines if x.startswith("cycle ")]
    assert cyc and all("est (" in x and x.rstrip().endswith(")") for x in cyc), cyc[:3]
    assert not [x for x in lines if x.startswith(" ")]   # no continuation of a wrapped line
    left = [int(x.split(" to go")[0].rsplit(None, 1)[-1]) for x in cyc if " to go " in x]
    assert left and left[0] > left[-1] >= 0


def test_cycle_limit_is_exit_1_with_the_reason(files, capsys):
    code = run(["run", str(files / "plan.yaml"), "--library", str(files / "lib.json"), "--max-cycles", "3"])
    assert code == 1
    line = _one_line_error(capsys, "arcnav: run: goal not reached:")
    assert "3 cycles" in line


def test_body_collision_in_sim_is_exit_1(files, capsys):
    code = run(["run", str(files / "plan.yaml"), "--library", str(files / "lib.json"), "--world", str(files / "post.yaml"),
                "--noise", "0"])
    assert code == 1
    assert "collided" in _one_line_error(capsys, "arcnav: run: goal not reached:")


def test_unreachable_goal_is_exit_1(files, tmp_path, capsys):
    # goal inside a closed room: a well-formed problem with no plan
    room = MAP.format(obstacles="obstacles:\n  boxes:\n"
                      "    - {centre: [12.0, 2.1], size: [3.0, 0.2]}\n    - {centre: [12.0, 5.9], size: [3.0, 0.2]}\n"
                      "    - {centre: [10.6, 4.0], size: [0.2, 4.0]}\n    - {centre: [13.4, 4.0], size: [0.2, 4.0]}")
    p = tmp_path / "room.yaml"
    p.write_text(room)
    code = run(["run", str(p), "--library", str(files / "lib.json"), "--time-limit", "1"])
    assert code == 1
    assert "no plan" in _one_line_error(capsys)


@pytest.mark.parametrize("args,needle", [
    (["--robot", "tank"], "--robot"),
    (["--turn-scale", "0"], "--turn-scale"),
    (["--noise", "-1"], "--noise"),
    (["--max-cycles", "0"], "--max-cycles"),
    (["--world", "no-such-world.yaml"], "no-such-world.yaml"),
    (["--log", "no/such/dir/run.jsonl"], "--log"),
    (["--start", "1,2"], "--start"),
    (["--robot", "dynamixel"], "--robot"),
    (["--robot", "dynamixel", "--world", "w.yaml"], "--world"),
])
def test_bad_input_is_exit_2_with_one_line(files, capsys, args, needle):
    code = run(["run", str(files / "plan.yaml"), "--library", str(files / "lib.json")] + args)
    assert code == 2
    assert needle in _one_line_error(capsys)


def test_missing_map_is_exit_2(capsys):
    assert run(["run", "no-such-map.yaml"]) == 2
    assert "no-such-map.yaml" in _one_line_error(capsys)


def test_interrupt_stops_the_robot_and_ends_the_log(files, tmp_path, capsys, monkeypatch):
    from arcnav.robot.simulated import SimulatedRobot  # noqa: PLC0415

    real = SimulatedRobot.execute
    stopped = []

    def execute(self, command):
        if command.cycle == 2:
            raise KeyboardInterrupt
        return real(self, command)

    monkeypatch.setattr(SimulatedRobot, "execute", execute)
    monkeypatch.setattr(SimulatedRobot, "stop", lambda self: stopped.append(True))
    log = tmp_path / "run.jsonl"
    code = run(["run", str(files / "plan.yaml"), "--library", str(files / "lib.json"), "--log", str(log)])
    assert code == 130 and stopped
    assert "interrupted (SIGINT); robot stopped" in _one_line_error(capsys, "arcnav: run: interrupted")
    lines = [json.loads(x) for x in log.read_text().splitlines()]
    assert [x["cycle"] for x in lines[1:-1]] == [0, 1]
    assert lines[-1]["type"] == "final" and lines[-1]["status"] == "interrupted"
