"""Shared test cases for the viz tests: a small box map and plans chained from exact arcs.

Imported by the other ``test_viz_*`` modules; its own tests check that the
cases really satisfy the plan format's rules (so the viz tests rest on valid
input).
"""
from __future__ import annotations

import itertools

import numpy as np
import shapely
from shapely.geometry import box

from arcnav import se2
from arcnav.maps.model import Map, Scenario
from arcnav.primitives.analytic import analytic_library

RES_M = 0.1
ORIGIN = (-1.0, -2.0)
SHAPE = (80, 100)  # H, W: the map spans x [-1, 9), y [-2, 6)
#: Boxes (xmin, ymin, xmax, ymax): deliberately not symmetric about the map's
#: middle row, so that a vertical flip anywhere is caught.
BOXES = ((5.0, 3.0, 7.0, 5.0), (1.0, -1.5, 2.0, -0.5))
STEP_IDS = ("f+0.0_k0.0",) * 3 + ("f+10.0_k0.0",) * 4 + ("f-5.0_k0.0",) * 2


def box_map() -> Map:
    """A ``Map`` whose occupied cells are exactly those with centres inside ``BOXES``."""
    obst = shapely.union_all([box(*b) for b in BOXES])
    rows, cols = np.mgrid[0:SHAPE[0], 0:SHAPE[1]]
    cx = ORIGIN[0] + (cols + 0.5) * RES_M
    cy = ORIGIN[1] + (rows + 0.5) * RES_M
    occ = shapely.contains_xy(obst, cx, cy)
    return Map(source="boxes.yaml", format="arcnav", resolution_m=RES_M, origin_xy_m=ORIGIN,
               occupied=occ, unknown=np.zeros_like(occ), obstacles=obst,
               scenarios=(Scenario(start=(0, 0, 0), goal=(2.5, 0.7, 0.5)),))


def library():
    return analytic_library()


def chained_plan(lib, ids=STEP_IDS, start=(0.0, 0.0, 0.0), a3_override=None):
    """A plan dict chaining primitives ``ids`` from ``start`` (formats.md ``arcnav.plan`` v1).

    ``a3_override`` maps a step index to ``(a3_deg, k1, direction)``: that step
    uses the library's linear interpolation at that A3 (the plan format's rule),
    with an exact constant-twist path in between.
    """
    pose = np.asarray(start, dtype=float)
    steps, path = [], [pose]
    for k, pid in enumerate(ids):
        prim = lib.by_id(pid)
        if a3_override and k in a3_override:
            a3, k1, direction = a3_override[k]
            disp, nearest = lib.interpolate(a3, k1, direction)
            u = np.linspace(0.0, 1.0, 17)[:, None]
            local = se2.exp(u * se2.log(disp)[None, :])
            pid, a3_deg = nearest.id, a3
        else:
            disp, local, a3_deg, k1, direction = prim.displacement, prim.poses, prim.a3_deg, prim.k1, prim.direction
        end = se2.compose(pose, disp)
        steps.append({"primitive": pid, "a3_deg": float(a3_deg), "k1": float(k1), "direction": direction,
                      "start_pose": pose.tolist(), "end_pose": end.tolist()})
        path.extend(se2.compose(pose, local)[1:])
        pose = end
    path = np.array(path)
    return {
        "format": "arcnav.plan", "version": 1, "status": "solved", "map": "boxes.yaml",
        "library": "analytic", "planner": "chain", "start": list(map(float, start)), "goal": pose.tolist(),
        "goal_tolerance": {"xy_m": 0.25, "theta_rad": float(np.pi)}, "steps": steps, "path": path.tolist(),
        "cycles": len(steps), "length_m": float(np.hypot(*np.diff(path[:, :2], axis=0).T).sum()),
        "planning_time_s": 0.0, "expansions": 0,
    }


# -- the cases are valid -----------------------------------------------------

def test_box_map_cells_match_boxes():
    m = box_map()
    for b in BOXES:
        cx, cy = (b[0] + b[2]) / 2, (b[1] + b[3]) / 2
        assert m.is_occupied([cx, cy])
    assert not m.is_occupied([0.0, 0.0])
    # (6, 4) is inside a box, its vertical mirror about the map's middle is free.
    ymid = (m.bounds[1] + m.bounds[3]) / 2
    assert m.is_occupied([6.0, 4.0]) and not m.is_occupied([6.0, 2 * ymid - 4.0])


def test_chained_plan_obeys_format_rules():
    lib = library()
    plan = chained_plan(lib, a3_override={4: (2.5, 0.0, "forward")})
    steps = plan["steps"]
    assert np.allclose(steps[0]["start_pose"], plan["start"])
    for a, b in itertools.pairwise(steps):
        assert np.allclose(a["end_pose"], b["start_pose"])
    for s in steps:
        if s["a3_deg"] == lib.by_id(s["primitive"]).a3_deg:
            expect = se2.compose(s["start_pose"], lib.by_id(s["primitive"]).displacement)
            assert np.allclose(s["end_pose"], expect)
    assert np.allclose(steps[-1]["end_pose"], plan["goal"])
    assert len(plan["path"]) >= 8 * len(steps) + 1
    assert np.allclose(plan["path"][-1], plan["goal"])
