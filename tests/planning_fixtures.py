"""Shared builders for the planner tests: small maps and analytic libraries with known answers."""
from __future__ import annotations

import math

import numpy as np
import shapely
from shapely.geometry import Polygon, box

from arcnav import se2
from arcnav.maps.model import Map
from arcnav.primitives.analytic import analytic_library
from arcnav.primitives.library import Sigma


def grid_map(occ: np.ndarray, res: float = 0.1, origin=(0.0, 0.0)) -> Map:
    occ = np.asarray(occ, dtype=bool)
    boxes = [box(origin[0] + c * res, origin[1] + r * res, origin[0] + (c + 1) * res, origin[1] + (r + 1) * res)
             for r, c in zip(*np.nonzero(occ), strict=True)]
    geom = shapely.union_all(boxes) if boxes else Polygon()
    return Map("test-map", "arcnav", res, origin, occ, np.zeros_like(occ), geom)


def open_map(w_m: float = 12.0, h_m: float = 8.0, res: float = 0.1) -> Map:
    return grid_map(np.zeros((int(round(h_m / res)), int(round(w_m / res))), bool), res)


def wall_map(res: float = 0.1, gap_lo_m: float = 5.0, gap_hi_m: float = 8.0) -> Map:
    """15 x 8 m; a wall at x = 7-7.3 m, open only for gap_lo < y < gap_hi."""
    occ = np.zeros((int(8 / res), int(15 / res)), bool)
    c0, c1 = int(7.0 / res), int(7.3 / res)
    for r in range(occ.shape[0]):
        y = (r + 0.5) * res
        if not (gap_lo_m < y < gap_hi_m):
            occ[r, c0:c1] = True
    return grid_map(occ, res)


def small_library(sigma: Sigma | None = None, backward: bool = True):
    """Exact arcs: 0.3 m per cycle, 1 deg of heading per deg of A3 (radius >= 0.86 m), body 1.0 x 0.3 m."""
    return analytic_library(body_length_m=1.0, body_width_m=0.3, a3_deg=tuple(np.arange(-20.0, 20.5, 1.0)),
                            step_m=0.3, backward=backward, sigma=sigma, n_poses=17)


def body_rect(lib) -> Polygon:
    L, W = lib.body_length_m, lib.body_width_m
    return Polygon([(L / 2, W / 2), (-L / 2, W / 2), (-L / 2, -W / 2), (L / 2, -W / 2)])


def rect_hits_occupied(m: Map, lib, pose) -> bool:
    """Independent oracle: the bulk rectangle at ``pose`` against occupied cell boxes and the map edge."""
    rect = shapely.affinity.affine_transform(body_rect(lib), [math.cos(pose[2]), -math.sin(pose[2]),
                                                              math.sin(pose[2]), math.cos(pose[2]), pose[0], pose[1]])
    xmin, ymin, xmax, ymax = m.bounds
    if not box(xmin, ymin, xmax, ymax).contains(rect):
        return True
    x0, y0, x1, y1 = rect.bounds
    res = m.resolution_m
    c0, c1 = max(0, int((x0 - m.origin_xy_m[0]) // res)), min(m.shape[1] - 1, int((x1 - m.origin_xy_m[0]) // res))
    r0, r1 = max(0, int((y0 - m.origin_xy_m[1]) // res)), min(m.shape[0] - 1, int((y1 - m.origin_xy_m[1]) // res))
    for r in range(r0, r1 + 1):
        for c in range(c0, c1 + 1):
            if m.occupied[r, c]:
                cell = box(m.origin_xy_m[0] + c * res, m.origin_xy_m[1] + r * res,
                           m.origin_xy_m[0] + (c + 1) * res, m.origin_xy_m[1] + (r + 1) * res)
                if cell.intersects(rect):
                    return True
    return False


def independent_check(plan, lib, m: Map, tol: float = 1e-6) -> None:
    """Re-check a plan without the planner's code: chaining, goal, rectangle at every path pose."""
    steps = plan.steps
    pose = np.array(plan.start)
    for st in steps:
        assert np.allclose(st.start_pose[:2], pose[:2], atol=tol)
        assert abs(se2.angle_diff(st.start_pose[2], pose[2])) < tol
        sel = lib.select(st.k1, st.direction)
        a3s = np.array([p.a3_deg for p in sel])
        j = int(np.clip(np.searchsorted(a3s, st.a3_deg), 1, len(sel) - 1))
        lo, hi = sel[j - 1], sel[j]
        t = (st.a3_deg - lo.a3_deg) / (hi.a3_deg - lo.a3_deg)
        d = (1 - t) * lo.displacement + t * hi.displacement
        end = se2.compose(np.array(st.start_pose), d)
        assert np.allclose(end[:2], st.end_pose[:2], atol=tol)
        assert abs(se2.angle_diff(end[2], st.end_pose[2])) < tol
        pose = np.array(st.end_pose)
    assert math.hypot(pose[0] - plan.goal[0], pose[1] - plan.goal[1]) <= plan.goal_tol_xy_m + 1e-9
    if plan.goal_tol_theta_rad < math.pi:
        assert abs(se2.angle_diff(pose[2], plan.goal[2])) <= plan.goal_tol_theta_rad + 1e-9
    assert plan.path.shape[0] >= 8 * len(steps)
    for p in plan.path:
        assert not rect_hits_occupied(m, lib, p), p
