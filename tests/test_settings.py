"""One declaration per knob (arcnav.settings): every front end's default, range and name is derived from it.

The oracle is the options dataclass's own field default: the CLI's options (read back from the built typer
app), the ROS parameter tables, the serve request keys and the eval spec's defaults are each compared to it.
"""
from __future__ import annotations

import dataclasses
import math

import pytest
import typer

from arcnav.cli.main import build_app
from arcnav.errors import InputError
from arcnav.eval.spec import SETTINGS
from arcnav.execution.options import ExecutorOptions
from arcnav.planning.options import PlannerOptions
from arcnav.planning.service import _REQUEST_KEYS, Planner, handle_request
from arcnav.settings import Knob, changes_from_mapping, check_knobs, default_of, front_end_names, knob, knob_problem, knobs

OPTION_CLASSES = (PlannerOptions, ExecutorOptions)


def _click_commands():
    """Every (name, click command) of the arcnav app, sub-commands included."""
    root = typer.main.get_command(build_app())
    todo = [("arcnav", root)]
    while todo:
        name, cmd = todo.pop()
        yield name, cmd
        for sub_name, sub in getattr(cmd, "commands", {}).items():
            todo.append((f"{name} {sub_name}", sub))


def _flags(k: Knob) -> set[str]:
    assert k.cli is not None
    return set(k.cli.split("/"))


def test_every_knob_has_help_and_a_default_inside_its_own_range():
    for cls in OPTION_CLASSES:
        ks = knobs(cls)
        assert ks, cls
        for name, k in ks.items():
            assert k.help.strip(), f"{cls.__name__}.{name} has no help"
            assert knob_problem(k, default_of(cls, name)) is None, f"{cls.__name__}.{name}'s default is out of range"
        cls()   # the defaults construct


#: options spelled like a knob's flag that are another thing (each says what)
OTHER_MEANINGS = {
    ("arcnav sim experiment", "--k1"): "the k1 values a calibration experiment sweeps (a list)",
    ("arcnav primitives build", "--k1"): "the k1 values a library is built for (a list)",
    ("arcnav primitives build", "--a3-step"): "the library's A3 grid, not the search's successor spacing",
}


def test_cli_options_take_their_defaults_from_the_knobs():
    """Each CLI option spelled like a knob's flag defaults to the knob's default (or to None: 'not given')."""
    by_flag = {}
    for cls in OPTION_CLASSES:
        for name, k in knobs(cls).items():
            if k.cli is not None:
                for f in _flags(k):
                    by_flag[f] = (cls, name, k)
    seen = set()
    for cmd_name, cmd in _click_commands():
        for p in getattr(cmd, "params", []):
            hits = [by_flag[o] for o in list(p.opts) + list(p.secondary_opts) if o in by_flag]
            if not hits:
                continue
            cls, name, k = hits[0]
            if (cmd_name, p.opts[0]) in OTHER_MEANINGS:
                continue
            seen.add((cls.__name__, name))
            if p.default is None or isinstance(p.default, (list, tuple)):
                continue   # eval's lay-over flags: unset means the spec's (whose default is the knob's, below)
            want = k.to_person(default_of(cls, name))
            assert p.default == want, f"{cmd_name} {p.opts}: default {p.default!r}, the knob says {want!r}"
    # the commands that plan offer every CLI knob of the planner
    for name, k in knobs(PlannerOptions).items():
        if k.cli is not None:
            assert ("PlannerOptions", name) in seen, name


def test_plan_serve_and_run_offer_the_same_planner_flags_with_the_same_help():
    cmds = dict(_click_commands())
    helps: dict[str, set[str]] = {}
    for c in ("arcnav plan", "arcnav serve", "arcnav run"):
        for p in cmds[c].params:
            for o in p.opts:
                if o in ("--weight", "--time-limit", "--clearance", "--risk"):
                    helps.setdefault(o, set()).add(p.help)
    assert helps and all(len(h) == 1 for h in helps.values()), helps


def test_the_eval_spec_defaults_are_the_knobs():
    for cls in OPTION_CLASSES:
        for key, name in front_end_names(cls, "spec").items():
            _, default, _ = SETTINGS[key]
            want = default_of(cls, name)
            if isinstance(default, list):
                assert default in ([want], [None]), key   # None: "the planner's own" (the same default)
            else:
                assert default == want, key


def test_the_serve_request_keys_are_the_knobs_serve_names():
    names = front_end_names(PlannerOptions, "serve")
    assert {"weight", "risk_k", "time_limit_s", "backward", "k1", "clearance_m"} <= set(names)
    assert set(names) <= _REQUEST_KEYS


def test_serve_checks_a_request_knob_against_its_range(tiny_planner_setup):
    planner, maps = tiny_planner_setup
    base = {"start": [1.0, 1.0, 0.0], "goal": [2.0, 1.0, 0.0]}
    for key, value, words in (("risk_k", 1e6, "between 0 and 100"), ("weight", 0.5, "between 1 and 100"),
                              ("time_limit_s", -1, "positive"), ("backward", 1, "true or false"),
                              ("weight", float("nan"), "finite"), ("time_limit_s", 10**5000, "digit")):
        out = handle_request(planner, {**base, key: value}, maps, "m")
        assert out["status"] == "error", (key, value, out)
        assert key in out["error"] and words in out["error"], out["error"]


@pytest.fixture(scope="module")
def tiny_planner_setup():
    from planning_fixtures import small_library, wall_map

    m = wall_map()
    return Planner(small_library()), {"m": (m, "wall")}


def test_ros_parameters_take_their_defaults_and_ranges_from_the_knobs():
    pytest.importorskip("rclpy")
    from arcnav.ros.executor_node import EXECUTOR_PARAMS
    from arcnav.ros.params import PLANNER_PARAMS, options_of

    for cls, table in ((PlannerOptions, PLANNER_PARAMS), (ExecutorOptions, EXECUTOR_PARAMS)):
        by_name = {p.name: p for p in table}
        assert len(by_name) == len(table), "a parameter declared twice"
        for ros_name, field in front_end_names(cls, "ros").items():
            p = by_name[ros_name]
            k = knobs(cls)[field]
            assert p.default == k.to_person(default_of(cls, field)), ros_name
            assert p.check(p.default) is None
        # the defaults read back as the dataclass's defaults (degrees converted)
        assert options_of(cls, {p.name: p.default for p in table}) == cls()
    # the executor's heading threshold is typed in degrees on ROS, radians inside
    p = {q.name: q for q in EXECUTOR_PARAMS}["replan_deg"]
    assert p.default == pytest.approx(25.0) and p.check(200.0) and p.check(0.0)
    assert options_of(ExecutorOptions, {"replan_deg": 10.0}).replan_theta_rad == pytest.approx(math.radians(10.0))


def test_knob_problem_reads_ranges_kinds_and_nulls():
    k = Knob("x", float, lo=0.0, lo_open=True, hi=5.0)
    assert knob_problem(k, 1.0) is None and knob_problem(k, 5.0) is None
    assert "positive" in knob_problem(k, 0.0)
    assert "at most 5" in knob_problem(k, 5.5)
    assert "finite" in knob_problem(k, math.inf)
    assert "number" in knob_problem(k, "3")
    assert "number" in knob_problem(k, True)
    assert "null" in knob_problem(k, None)
    assert knob_problem(Knob("x", float, optional=True), None) is None
    i = Knob("n", int, lo=1)
    assert knob_problem(i, 3) is None and "whole" in knob_problem(i, 2.5) and "at least 1" in knob_problem(i, 0)
    assert "digit" in knob_problem(Knob("n", float), 10**400)
    c = Knob("c", str, choices=("a", "b"))
    assert knob_problem(c, "a") is None and "one of a, b" in knob_problem(c, "z")


def test_changes_from_mapping_converts_degrees_and_names_the_key():
    ch = changes_from_mapping(ExecutorOptions, {"replan_deg": 30, "other": 1}, "ros", "params", person=True)
    assert ch == {"replan_theta_rad": pytest.approx(math.radians(30))}
    with pytest.raises(InputError, match="replan_deg"):
        changes_from_mapping(ExecutorOptions, {"replan_deg": 500}, "ros", "params", person=True)


def test_an_options_dataclass_refuses_out_of_range_fields_naming_them():
    with pytest.raises(InputError, match="weight"):
        PlannerOptions(weight=0.5)
    with pytest.raises(InputError, match="search_core"):
        PlannerOptions(search_core="fortran")
    with pytest.raises(InputError, match="contact_radius_m"):
        ExecutorOptions(contact_radius_m=0.0)

    @dataclasses.dataclass(frozen=True)
    class Mine:
        a: float = knob(1.0, "a", lo=0.0)

        def __post_init__(self):
            check_knobs(self)

    assert Mine().a == 1.0
    with pytest.raises(InputError, match="Mine: a must be zero or positive"):
        Mine(a=-1.0)
