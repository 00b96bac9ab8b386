"""OMPL baselines through the adapter: they solve easy queries, their plans are verified, no nanobind noise."""
from __future__ import annotations

import math
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest
from planning_fixtures import independent_check, open_map, small_library

from arcnav.planning import ompl_adapter
from arcnav.planning.planner import available_planners, plan_query
from arcnav.planning.problem import PlannerOptions, PlanningContext, Query


@pytest.fixture(scope="module")
def ctx():
    return PlanningContext(open_map(10.0, 8.0), small_library(), PlannerOptions(time_limit_s=5.0), "small")


def test_curve_distances():
    rs = ompl_adapter.CurveDistance(1.0, reverse=True)
    du = ompl_adapter.CurveDistance(1.0, reverse=False)
    assert rs((0, 0, 0), (3, 0, 0)) == pytest.approx(3.0)
    assert du((0, 0, 0), (3, 0, 0)) == pytest.approx(3.0)
    # straight behind: Reeds-Shepp reverses, Dubins must loop round
    assert rs((0, 0, 0), (-2, 0, 0)) == pytest.approx(2.0)
    assert du((0, 0, 0), (-2, 0, 0)) > 2.0 + math.pi
    # a quarter circle at the radius
    assert du((0, 0, 0), (1, 1, math.pi / 2)) == pytest.approx(math.pi / 2)
    path = ompl_adapter.CurvePath(1.0, reverse=False)
    ref, dirs = path((0, 0, 0), (1, 1, math.pi / 2))
    assert np.allclose(ref[-1], (1, 1, math.pi / 2), atol=1e-6)
    assert np.allclose(np.hypot(ref[:, 0], ref[:, 1] - 1.0), 1.0, atol=1e-6) and np.all(dirs == 1)


def test_sst_detected_at_run_time():
    ctl = ompl_adapter.control_planners()
    assert {"RRT", "KPIECE1", "EST"} <= set(ctl)
    names = available_planners()
    assert ("ompl-sst" in names) == ("SST" in ctl)


@pytest.mark.parametrize("planner", ["ompl-rrt", "ompl-rrtconnect"])
def test_baselines_solve_an_open_map(ctx, planner):
    q = Query((1.5, 4.0, 0.0), (7.5, 5.0, 0.0), 0.3, math.pi)
    plan = plan_query(ctx, q, planner)
    assert plan.planner == planner
    independent_check(plan, ctx.lib, ctx.map)


def test_no_nanobind_leak_lines():
    code = textwrap.dedent("""
        import math, sys
        from planning_fixtures import open_map, small_library
        from arcnav.planning.planner import plan_query
        from arcnav.planning.problem import PlannerOptions, PlanningContext, Query
        ctx = PlanningContext(open_map(8.0, 6.0), small_library(), PlannerOptions(time_limit_s=3.0))
        for name in ("ompl-rrt", "ompl-rrtconnect", "lattice"):
            plan_query(ctx, Query((1.5, 3.0, 0.0), (6.0, 3.5, 0.0), 0.3, math.pi), name)
        print("done")
    """)
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(Path(__file__).parent), os.environ.get("PYTHONPATH", "")])}
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120, env=env)
    assert proc.returncode == 0, proc.stderr
    assert "done" in proc.stdout
    assert "leaked" not in proc.stderr and "leaked" not in proc.stdout
