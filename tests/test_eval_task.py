"""One eval task is one `arcnav run` / `arcnav plan`: the row says what the command in its `command` column says
when a person runs it by hand; a seeded task gives the same row twice; a task never raises for its own problems."""
from __future__ import annotations

import json
import shlex
from dataclasses import replace

import pytest
from eval_fixtures import cli, final_line, write_tiny_map

from arcnav.eval.spec import expand, sweep_from_dict
from arcnav.eval.table import outcome
from arcnav.eval.task import TaskCache, code_version, run_task


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    d = tmp_path_factory.mktemp("tiny")
    return write_tiny_map(d), d


def _tasks(d, **settings):
    return expand(sweep_from_dict({"kind": "run", "maps": ["tiny.yaml"], **settings}, "s", d))


def test_a_run_task_is_the_arcnav_run_of_its_command(tiny, tmp_path, capsys):
    _, d = tiny
    tasks = _tasks(d, turn_scale=[1.7], tasks=[{"seeds": 1}, {"seeds": 4, "modes": "open"}])
    cache = TaskCache()
    for t in tasks:
        row = run_task(t, cache).row
        assert row["status"] != "error", row["reason"]
        args = shlex.split(row["command"])
        assert args[:2] == ["arcnav", "run"]
        log = tmp_path / f"{t.key}.jsonl"
        code, _, err = cli([*args[1:], "--log", log], capsys)
        fin = final_line(log)
        assert code == (0 if fin["success"] else 1), err
        assert row["success"] == fin["success"] and row["status"] == fin["status"]
        assert row["cycles"] == fin["cycles"] and row["replans"] == fin["replans"]
        assert row["collisions"] == fin["collisions"] and row["true_reached"] == fin["true_reached"]
        assert row["final_error_m"] == fin["true_error"]["xy_m"]
        assert row["estimate_error_m"] == fin["final_error"]["xy_m"]
        assert row["success"] == (t.mode == "closed")   # the tiny map makes the closed loop work and the open one miss


def test_a_run_task_keeps_its_log_and_it_is_the_logs_of_arcnav_run(tiny, tmp_path, capsys):
    _, d = tiny
    t = replace(_tasks(d, seeds=[2], turn_scale=[1.2])[0], keep_log=True)
    res = run_task(t)
    mine = [json.loads(x) for x in res.log_text.splitlines()]
    log = tmp_path / "by-hand.jsonl"
    cli([*shlex.split(res.row["command"])[1:], "--log", log], capsys)
    theirs = [json.loads(x) for x in log.read_text().splitlines()]
    assert len(mine) == len(theirs)
    strip = lambda r: {k: v for k, v in r.items() if k not in ("step_time_s", "planning_time_s", "new_plan", "plan")}  # noqa: E731
    assert [strip(r) for r in mine] == [strip(r) for r in theirs]
    assert mine[0]["sim"] == theirs[0]["sim"] and mine[0]["robot"] == "sim"


def test_a_plan_task_is_the_arcnav_plan_of_its_command(tiny, tmp_path, capsys):
    _, d = tiny
    tasks = expand(sweep_from_dict({"kind": "plan", "maps": ["tiny.yaml"], "seeds": [3], "time_limit_s": 2,
                                    "planners": ["lattice", "ompl-rrtconnect"]}, "s", d))
    assert [(t.planner, t.seed, t.weight) for t in tasks] == [("lattice", None, 1.5), ("ompl-rrtconnect", 3, 1.5)]
    cache = TaskCache()
    for t in tasks:
        row = run_task(t, cache).row
        args = shlex.split(row["command"])
        out = tmp_path / f"{t.key}.json"
        code, _, err = cli([*args[1:], "--json", out], capsys)
        if not row["success"]:
            assert code == 1 and row["reason"] in err
            continue
        assert code == 0, err
        plan = json.loads(out.read_text())
        assert row["cycles"] == plan["cycles"] and row["expansions"] == plan["expansions"]
        assert row["length_m"] == pytest.approx(plan["length_m"], abs=1e-9)


def test_a_seeded_task_gives_the_same_row_twice(tiny):
    _, d = tiny
    t = _tasks(d, seeds=[5], turn_scale=[1.25], drift_m=[0.01])[0]
    cache = TaskCache()
    a, b = run_task(t, cache).row, run_task(t, TaskCache()).row   # a cold cache: nothing carried over
    c = run_task(t, cache).row   # a warm one changes nothing either
    assert outcome(a) == outcome(b) == outcome(c)
    assert a["smooth_stopped"] != "time limit"   # the planner's budgets counted work, not seconds


def test_a_task_never_raises_for_its_own_problems(tiny, tmp_path):
    m, d = tiny
    t = _tasks(d)[0]
    other = write_tiny_map(tmp_path)
    changed = replace(t, map=replace(t.map, path=str(other), sha256="0" * 64))
    row = run_task(changed).row
    assert row["status"] == "error" and "differs from the one the sweep was made with" in row["reason"]
    gone = replace(t, map=replace(t.map, path=str(tmp_path / "gone.yaml")))
    row = run_task(gone).row
    assert row["status"] == "error" and "workers must see it at" in row["reason"]
    row = run_task(replace(t, code_version="0.0.1+gdeadbeef")).row
    assert row["status"] == "error" and f"runs arcnav {code_version()}" in row["reason"]
    assert row["key"] == replace(t, code_version="0.0.1+gdeadbeef").key and row["wall_s"] >= 0


def test_a_plan_row_says_the_risk_margin_it_kept(tiny):
    from arcnav.planning.problem import PlannerOptions, PlanningContext
    from arcnav.primitives.library import default_library_path, load_library

    _, d = tiny
    tasks = expand(sweep_from_dict({"kind": "plan", "maps": ["tiny.yaml"], "risk": [0, 1, 2], "time_limit_s": 2}, "s", d))
    assert [t.risk_k for t in tasks] == [0.0, 1.0, 2.0]
    cache = TaskCache()
    rows = [run_task(t, cache).row for t in tasks]
    assert all(r["status"] != "error" for r in rows), [r["reason"] for r in rows]
    m0, m1, m2 = (r["margin_m"] for r in rows)   # solved or not, the row says the margin the planner kept
    assert m0 == 0.0 and m1 > 0.0 and m2 == pytest.approx(2.0 * m1, rel=1e-12)   # K sigma of one cycle's deviation
    lib = load_library(default_library_path())   # the margin of a context built here, apart from the sweep
    from arcnav.maps import load_map

    ctx = PlanningContext(load_map(str(d / "tiny.yaml")), lib, PlannerOptions(risk_k=1.0))
    assert m1 == pytest.approx(ctx.margin_m, rel=1e-12)


def test_expand_each_gives_the_tasks_of_each_entry_and_expand_keeps_shared_ones_once(tiny):
    from arcnav.eval.spec import expand_each

    _, d = tiny
    sw = sweep_from_dict({"kind": "plan", "maps": ["tiny.yaml"], "time_limit_s": 2,
                          "tasks": [{"planners": ["lattice", "ompl-rrtconnect"]}, {"risk": [0, 1]}]}, "s", d)
    a, b = expand_each(sw, version="test")
    assert [(t.planner, t.risk_k) for t in a] == [("lattice", 0.0), ("ompl-rrtconnect", 0.0)]
    assert [(t.planner, t.risk_k) for t in b] == [("lattice", 0.0), ("lattice", 1.0)]
    assert a[0].key == b[0].key   # the same task in both entries ...
    assert [t.key for t in expand(sw, version="test")] == [a[0].key, a[1].key, b[1].key]   # ... is one task of the sweep


def test_the_clearance_axis_reaches_the_planner_and_the_command(tiny, tmp_path, capsys):
    # plan and run tasks over clearances: each row's command carries --clearance, and the plan the command makes by
    # hand is the task's (same cycles and clearance); without the key the planner's default applies (no flag)
    _, d = tiny
    plan_tasks = expand(sweep_from_dict({"kind": "plan", "maps": ["tiny.yaml"], "clearance": [0, 0.3],
                                         "time_limit_s": 2}, "s", d))
    assert [t.clearance_m for t in plan_tasks] == [0.0, 0.3]
    cache = TaskCache()
    for t in plan_tasks:
        row = run_task(t, cache).row
        assert row["status"] == "solved", row["reason"]
        args = shlex.split(row["command"])
        assert args[args.index("--clearance") + 1] == repr(t.clearance_m) and row["clearance_m"] == t.clearance_m
        out = tmp_path / f"{t.key}.json"
        code, _, err = cli([*args[1:], "--json", out], capsys)
        assert code == 0, err
        doc = json.loads(out.read_text())
        assert len(doc["steps"]) == row["cycles"]
    (default,) = expand(sweep_from_dict({"kind": "plan", "maps": ["tiny.yaml"], "time_limit_s": 2}, "s", d))
    assert default.clearance_m is None and "--clearance" not in run_task(default, cache).row["command"]
    (run_t,) = _tasks(d, seeds=[1], clearance=[0.25])
    assert "--clearance 0.25" in run_task(run_t, cache).row["command"]
