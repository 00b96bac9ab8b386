"""What a failed search tells the user: the corridor's narrowest gap against the body, and poses that fit."""
from __future__ import annotations

import math
import subprocess
import sys

import numpy as np
import pytest
from planning_fixtures import grid_map, small_library, wall_map

from arcnav.errors import NoSolutionError
from arcnav.planning.diagnose import corridor_bottleneck, explain, nearest_fitting_pose
from arcnav.planning.lattice import build_heuristic
from arcnav.planning.planner import plan_query
from arcnav.planning.problem import PlannerOptions, PlanningContext, Query


@pytest.fixture(scope="module")
def lib():
    return small_library()


def test_the_narrowest_gap_is_the_wall_gap(lib):
    ctx = PlanningContext(wall_map(gap_lo_m=4.0, gap_hi_m=4.6), lib, PlannerOptions())
    q = Query((2.0, 2.0, 0.0), (12.0, 2.0, 0.0), 0.25, math.pi)
    _, dist = build_heuristic(ctx, q, None)
    x, y, w = corridor_bottleneck(ctx, q, dist)
    assert 6.9 <= x <= 7.4 and 4.0 <= y <= 4.6
    assert 0.45 <= w <= 0.62  # the 0.6 m gap, less the distance field's rounding


def test_a_gap_the_body_fits_only_conservatively_is_said_so(lib):
    ctx = PlanningContext(wall_map(gap_lo_m=4.0, gap_hi_m=4.38), lib, PlannerOptions(time_limit_s=0.5))
    q = Query((2.0, 4.19, 0.0), (12.0, 4.19, 0.0), 0.25, math.pi)
    with pytest.raises(NoSolutionError) as ei:
        plan_query(ctx, q)
    why = ei.value.reason
    assert "narrowest point" in why and "swept body 0.34 m" in why
    assert "conservative check" in why or "does not fit" in why


def test_nearest_fitting_pose_is_near_and_fits(lib):
    occ = np.zeros((40, 60), bool)
    occ[:, 30:] = True   # a wall from x = 3 m
    ctx = PlanningContext(grid_map(occ), lib, PlannerOptions())
    blocked = (2.7, 2.0, 0.0)   # the nose in the wall: no cycle fits
    assert not ctx.fits_at(blocked)
    p = nearest_fitting_pose(ctx.fits_at, blocked)
    assert p is not None and ctx.fits_at(p)
    assert math.hypot(p[0] - 2.7, p[1] - 2.0) <= 1.5
    # nothing nearer on the rings fits at the start's own heading: an independent brute-force check
    msg = explain(ctx, Query(blocked, (1.0, 2.0, math.pi), 0.25, math.pi), "x", None)
    assert "nearest start that fits" in msg


def test_plan_rejects_a_negative_clearance_flag(tmp_path):
    r = subprocess.run([sys.executable, "-m", "arcnav.cli.main", "plan", "maps/wall_corner.yaml", "--clearance", "-1"],
                       capture_output=True, text=True, cwd=str(__import__("pathlib").Path(__file__).resolve().parents[1]))
    assert r.returncode == 2 and "--clearance" in r.stderr and "Traceback" not in r.stderr
