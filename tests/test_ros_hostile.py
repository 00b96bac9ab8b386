"""The ROS nodes under hostile input (issue 24): bad parameters at start-up and at run time, files and
devices that are not there, OccupancyGrid values outside -1..100.

Start-up: each repro is ``arcnav ros ...`` in a subprocess (they run a few at a time, each only until its
node refuses to start): exit 2 and exactly one line on stderr, the expected one, never a traceback. The
expected ranges are read from the declarations (the knobs, the parameter tables), not restated. Run time:
``set_parameters`` on a node in this process is refused with a reason and the node keeps its values. Maps:
-7, -2 (a uint8 costmap's 254 cast to int8) and 101 are lethal, and the node says so once per map.
"""
from __future__ import annotations

import array
import os
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import numpy as np
import pytest

pytest.importorskip("rclpy")  # skipped only where the ROS extra is truly missing

os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"   # before any context exists

from nav_msgs.msg import OccupancyGrid  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402

from arcnav.planning.options import PlannerOptions  # noqa: E402
from arcnav.planning.planner import PLANNERS  # noqa: E402
from arcnav.ros import convert  # noqa: E402
from arcnav.ros.params import PLANNER_PARAMS, validator  # noqa: E402
from arcnav.ros.session import RosSession  # noqa: E402
from arcnav.settings import front_end_names, knob_of  # noqa: E402

REPO = Path(__file__).resolve().parents[1]
DOMAIN = 1 + (os.getpid() + 37) % 100
PLANNER = {p.name: p for p in PLANNER_PARAMS}
RISK = knob_of(PlannerOptions, front_end_names(PlannerOptions, "ros")["risk"])
NO_PORT = "/dev/arcnav-no-such-port"
ERR = "arcnav: error: "


def _env(i: int) -> dict[str, str]:
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST", ROS_DOMAIN_ID=str(1 + (os.getpid() + 41 + i) % 100),
               PYTHONUNBUFFERED="1")
    env.pop("RMW_IMPLEMENTATION", None)
    return env


def _cases(tmp: Path) -> dict[str, tuple[list[str], str]]:
    """``{id: (arguments of arcnav, the one line expected on stderr)}``; a line ending in ``...`` is a prefix."""
    bad_json = tmp / "bad.json"
    bad_json.write_text("{not json")
    missing = tmp / "missing.json"
    wrong_type = tmp / "wrong_type.yaml"
    wrong_type.write_text("/**:\n  ros__parameters:\n    goal_tolerance_xy_m: far\n")
    broken = tmp / "broken.yaml"
    broken.write_text("/**:\n  ros__parameters:\n    goal_tolerance_xy_m: [\n")
    world = str(REPO / "maps" / "wall_corner.yaml")
    tol = f"{ERR}ros planner: parameter goal_tolerance_xy_m: "
    p = ["ros", "planner", "--ros-args", "-p"]
    return {
        "negative tolerance": (p + ["goal_tolerance_xy_m:=-1.0"], f"{tol}must be at least {PLANNER['goal_tolerance_xy_m'].lo:g}, got -1"),
        "NaN tolerance": (p + ["goal_tolerance_xy_m:=.nan"], f"{tol}must be a finite number, got nan"),
        "text for a number": (p + ["goal_tolerance_xy_m:=abc"], f"{tol}must be a number, got 'abc'"),
        "knob out of range": (p + ["risk:=1e9"], f"{ERR}ros planner: parameter risk: must be {RISK.range_text()}, got 1e+09"),
        "integer for a double": (p + ["risk:=1"], f"{ERR}ros planner: parameter risk: must be a number with a decimal "
                                                  "point (write 1.0), got the integer 1"),
        "unknown planner": (p + ["planner:=dijkstra"], f"{ERR}ros planner: parameter planner: unknown planner 'dijkstra' "
                                                       f"(choose from {', '.join(PLANNERS)})"),
        "missing library": (p + [f"library:={missing}"], f"{ERR}ros planner: parameter library: {missing}: no such file"),
        "library not JSON": (p + [f"library:={bad_json}"], f"{ERR}ros planner: parameter library: {bad_json}: not valid JSON..."),
        "params file, wrong type": (["ros", "planner", "--ros-args", "--params-file", str(wrong_type)],
                                    f"{tol}must be a number, got 'far'"),
        "params file, not YAML": (["ros", "planner", "--ros-args", "--params-file", str(broken)],
                                  f"{ERR}--ros-args: ROS could not start: failed to initialize rcl: Couldn't parse params file..."),
        "no serial port": (["ros", "executor", "--ros-args", "-p", "robot:=dynamixel", "-p", f"port:={NO_PORT}", "-p",
                            "servo_map:=robots/robophysical.servos.yaml"],
                           f"{ERR}ros executor: parameter port: {NO_PORT}: no such serial device (is the adapter plugged in?)"),
        "executor NaN knob": (["ros", "executor", "--ros-args", "-p", "replan_xy_m:=.nan"],
                              f"{ERR}ros executor: parameter replan_xy_m: must be a finite number, got nan"),
        "sim list length": (["ros", "sim", "--ros-args", "-p", f"world:={world}", "-p", "tracker_sigma:=[1.0]"],
                            f"{ERR}ros sim: parameter tracker_sigma: must be a list of 3 items, got 1: [1.0]"),
        "map negative resolution": (["ros", "map", world, "--ros-args", "-p", "resolution_m:=-1.0"],
                                    f"{ERR}ros map: parameter resolution_m: must be between 0 and 100, got -1"),
        "map resolution 1e9": (["ros", "map", world, "--ros-args", "-p", "resolution_m:=1.0e9"],
                               f"{ERR}ros map: parameter resolution_m: must be between 0 and 100, got 1e+09"),
    }


#: The issue's repros: each in its own process (the whole CLI, exit code and stderr as a shell sees them)
REPROS = ("negative tolerance", "NaN tolerance", "text for a number", "knob out of range", "unknown planner",
          "missing library", "library not JSON", "no serial port")
#: The other cases: the same CLI in this process (``cli()``, stderr read at the file descriptor), faster
IN_PROCESS = ("integer for a double", "params file, wrong type", "params file, not YAML", "executor NaN knob",
              "sim list length", "map negative resolution", "map resolution 1e9")


@pytest.fixture(scope="module")
def startups(tmp_path_factory: pytest.TempPathFactory) -> dict[str, tuple[tuple[list[str], str], Any]]:
    """Every repro run once, three at a time (each is a node's start-up only, ~2 s)."""
    cases = _cases(tmp_path_factory.mktemp("hostile"))

    def run(item: tuple[int, str]) -> tuple[str, Any]:
        i, name = item
        try:
            r = subprocess.run([sys.executable, "-m", "arcnav.cli.main", *cases[name][0]], capture_output=True,
                               text=True, timeout=90, env=_env(i), cwd=REPO)
        except subprocess.TimeoutExpired as exc:   # the node started and waited: the refusal did not happen
            r = SimpleNamespace(returncode=None, stderr=f"timed out after {exc.timeout} s: {exc.stderr!r}")
        return name, r

    with ThreadPoolExecutor(max_workers=3) as pool:
        results = dict(pool.map(run, enumerate(REPROS)))
    return {name: (cases[name], results[name]) for name in REPROS}


def _one_line(code: int | None, stderr: str, want: str) -> None:
    assert "Traceback" not in stderr, stderr
    assert code == 2, stderr
    lines = stderr.strip().splitlines()
    assert len(lines) == 1, stderr
    if want.endswith("..."):
        assert lines[0].startswith(want[:-3]), lines[0]
    else:
        assert lines[0] == want


@pytest.mark.parametrize("case", REPROS)
def test_a_bad_start_is_one_line_and_exit_2(startups, case):
    (_, want), r = startups[case]
    _one_line(r.returncode, r.stderr, want)


@pytest.mark.parametrize("case", IN_PROCESS)
def test_a_bad_start_in_process_is_one_line_and_exit_2(tmp_path, capfd, case):
    from arcnav.cli.main import run as cli

    args, want = _cases(tmp_path)[case]
    capfd.readouterr()
    code = cli(args)
    _one_line(code, capfd.readouterr().err, want)


def test_every_start_up_case_is_tested(tmp_path):
    assert sorted(REPROS + IN_PROCESS) == sorted(_cases(tmp_path))


# -- run time ------------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def session():
    s = RosSession(domain_id=DOMAIN)
    yield s
    s.close()


def test_set_parameters_at_run_time_are_refused_with_a_reason(session):
    from arcnav.ros.planner_node import PlannerNode

    node = session.add(PlannerNode(node_name="hostile_planner", namespace=f"/h{os.getpid()}", context=session.context))
    before = {n: node.get_parameter(n).value for n in ("goal_tolerance_xy_m", "weight", "planner", "library", "k1")}
    for name, value, words in (
            ("goal_tolerance_xy_m", -1.0, "goal_tolerance_xy_m"),          # rclpy's range
            ("goal_tolerance_xy_m", float("nan"), "goal_tolerance_xy_m"),
            ("goal_tolerance_xy_m", "abc", "type"),                           # rclpy's type check
            ("weight", 0.5, "weight"),
            ("planner", "dijkstra", "unknown planner 'dijkstra'"),
            ("library", "/no/such/library.json", "parameter library: /no/such/library.json: no such file"),
            ("k1", 3.0, "parameter k1:"),                                     # no primitives with it
            ("odom_in_map", [1.0, 2.0], "parameter odom_in_map: must be a list of 3 items"),
            ("map_frame", "", "parameter map_frame: must not be empty"),
            ("map_topic", "elsewhere", "read-only")):                        # subscribed at start-up
        res = node.set_parameters([Parameter(name, value=value)])[0]
        assert not res.successful, (name, value)
        assert words in res.reason, (name, value, res.reason)
    assert {n: node.get_parameter(n).value for n in before} == before
    assert node.set_parameters([Parameter("weight", value=2.0)])[0].successful   # and it still takes a good one


def test_the_executor_refuses_a_robot_it_could_not_open(session):
    from arcnav.ros.executor_node import ExecutorNode

    node = session.add(ExecutorNode(node_name="hostile_executor", namespace=f"/h{os.getpid()}", context=session.context))
    res = node.set_parameters([Parameter("robot", value="dynamixel")])[0]
    assert not res.successful and "needs the 'port' and 'servo_map'" in res.reason
    res = node.set_parameters_atomically([Parameter("robot", value="dynamixel"), Parameter("port", value=NO_PORT),
                                          Parameter("servo_map", value=str(REPO / "robots" / "robophysical.servos.yaml"))])
    assert not res.successful and f"parameter port: {NO_PORT}: no such serial device" in res.reason
    res = node.set_parameters([Parameter("pose_sigma", value=[0.01, 0.0, 1.0])])[0]
    assert not res.successful and "item 1 of [0.01, 0.0, 1.0] must be positive" in res.reason
    assert node.get_parameter("robot").value == "topic"
    assert node.set_parameters([Parameter("max_cycles", value=50)])[0].successful


def test_a_check_that_breaks_refuses_the_change_and_never_raises(session):
    from rclpy.node import Node

    node = session.add(Node("hostile_bare", namespace=f"/h{os.getpid()}", context=session.context))

    def broken(values: dict[str, Any], changed: set[str]) -> None:
        raise RuntimeError("boom")

    cb = validator(node, (), check=broken)
    res = cb([Parameter("anything", value=1.0)])
    assert not res.successful and res.reason == "refused: RuntimeError: boom"


# -- OccupancyGrid values outside -1..100 -------------------------------------------------------------
def grid(values: np.ndarray, frame: str = "map") -> OccupancyGrid:
    msg = OccupancyGrid()
    msg.header.frame_id = frame
    msg.info.resolution = 0.1
    msg.info.height, msg.info.width = values.shape
    msg.info.origin.orientation.w = 1.0
    msg.data = array.array("b", np.ascontiguousarray(values, dtype=np.int8).tobytes())
    return msg


#: -1 unknown, 0 free, 50 free (below 100), 100 lethal, then -7, 254 of a uint8 costmap cast to int8 (-2), 101
ROW = np.array([[-1, 0, 50, 100, -7, np.uint8(254).astype(np.int8), 101]], dtype=np.int16)


@pytest.mark.parametrize("unknown_is_free", [False, True])
def test_values_outside_minus_1_to_100_are_lethal(unknown_is_free):
    assert ROW[0, 5] == -2
    m = convert.map_from_grid(grid(ROW), "/map", unknown_is_free=unknown_is_free)
    assert m.occupied.tolist() == [[not unknown_is_free, False, False, True, True, True, True]]
    assert m.unknown.tolist() == [[True, False, False, False, False, False, False]]   # only -1 is unknown
    assert m.meta["out_of_range_cells"] == 3 and m.meta["out_of_range_values"] == [-7, -2, 101]


def test_the_warning_is_said_once_per_map():
    notes = convert.GridNotes()
    bad = convert.map_from_grid(grid(ROW), "/map")
    first = notes.note(bad)
    assert first == ("/map: 3 cells of the OccupancyGrid outside -1..100 (values -7, -2, 101; a uint8 costmap's 254 "
                     "cast to int8 is -2): taken as lethal (occupied)")
    assert [notes.note(convert.map_from_grid(grid(ROW), "/map")) for _ in range(20)] == [None] * 20   # a flood
    other = ROW.copy()
    other[0, 1] = 120
    assert "4 cells" in (notes.note(convert.map_from_grid(grid(other), "/map")) or "")          # another map
    assert notes.note(convert.map_from_grid(grid(np.zeros((1, 7), dtype=np.int16)), "/map")) is None   # a clean one
    assert notes.note(bad) == first                                                               # bad again
    assert notes.said == 3


def test_the_planner_node_plans_on_them_as_obstacles_and_warns_once(session, monkeypatch):
    from arcnav.ros import planner_node

    node = session.add(planner_node.PlannerNode(node_name="hostile_grid", namespace=f"/h{os.getpid()}",
                                                context=session.context))
    said: list[tuple[str, str]] = []
    monkeypatch.setattr(planner_node, "node_log", lambda n, level, message: said.append((level, message)))
    prepared: list[Any] = []

    def prepare(m: Any, seq: int, library: str, options: Any) -> Any:   # the context itself is not what is tested
        prepared.append(m)
        return SimpleNamespace(preparation_time_s=0.0)

    monkeypatch.setattr(node.setup, "prepare", prepare)
    for seq in range(1, 6):   # the same costmap, five times
        node._prepare(grid(ROW), seq)
    assert node.last_status["state"] == "ready"
    assert [m.occupied.tolist() for m in prepared] == [[[True, False, False, True, True, True, True]]] * 5
    warnings = [msg for level, msg in said if "outside -1..100" in msg]
    assert len(warnings) == 1 and all(level == "warning" for level, msg in said if msg in warnings), said
