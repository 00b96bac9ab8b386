"""Shared set-up for the safe-stop tests: the shipped library (optionally with a short gait period),
an open planning map, a plan of straight cycles, and the protocol 2.0 emulator of the shipped servo map."""
from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import yaml

from arcnav.execution.step import ExecEnv
from arcnav.maps.arcnav_yaml import read_arcnav_map
from arcnav.planning.plan import Plan, make_steps, plan_path
from arcnav.planning.problem import PlannerOptions
from arcnav.primitives.library import default_library_path, library_from_dict, library_to_dict, load_library
from arcnav.robot.servomap import load_servo_map

REPO = Path(__file__).resolve().parents[1]
SERVO_MAP_FILE = REPO / "robots" / "robophysical.servos.yaml"
LIB = load_library(default_library_path())

OPEN_MAP = """format: arcnav.map
version: 1
bounds: [0.0, 0.0, 14.0, 8.0]
resolution_m: 0.1
scenario:
  start: [1.5, 4.0, 0.0]
  goal: [12.0, 4.0, 0.0]
  goal_tolerance: {xy_m: 0.3, theta_deg: 30}
"""


def short_library(period_s: float = 0.4):
    """The shipped library with a short gait period (only the timing changes): real-clock tests in a second."""
    d = library_to_dict(LIB)
    d["gait"]["period_s"] = float(period_s)
    return library_from_dict(d, source=f"<shipped library, period {period_s:g} s>")


def servo_map(rate_hz: float | None = None, **changes):
    smap = load_servo_map(SERVO_MAP_FILE)
    if rate_hz is not None:
        changes["control_rate_hz"] = float(rate_hz)
    return dataclasses.replace(smap, **changes)


def open_map():
    return read_arcnav_map("open.yaml", doc=yaml.safe_load(OPEN_MAP))


def straight_plan(lib, n: int = 12, start=(1.5, 4.0, 0.0)) -> Plan:
    steps = make_steps(lib, start, [(0.0, 0.0, "forward")] * n)
    return Plan(map="open.yaml", library="lib", planner="lattice", start=tuple(start), goal=steps[-1].end_pose,
                goal_tol_xy_m=0.05, goal_tol_theta_rad=math.radians(5), steps=steps,
                path=plan_path(lib, steps, start), planning_time_s=0.0, expansions=0)


def exec_env(lib) -> ExecEnv:
    return ExecEnv(open_map(), lib, PlannerOptions(time_limit_s=5.0), map_name="open.yaml", library_name="lib")
