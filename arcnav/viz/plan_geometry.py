"""World-frame geometry of a plan, shared by the Rerun logger and the PNG renderer.

Pure numpy/shapely (no rerun, no matplotlib): it turns a plan dict
(``arcnav.plan`` v1, see ``formats.md``) plus its primitive library into the
things both renderers draw, all in world metres:

* the path poses and, for every path pose, the (fractional) gait cycle it
  belongs to (``path_cycle``), found by matching each step's ``end_pose`` in the
  path;
* per step: the primitive's arc (the library entry's own pose track when the
  step is that entry, else the constant-curvature arc through the step's start
  and end pose) and the body footprint rings (the given swept footprint of the
  step's primitive placed at the step's start pose, else the bulk rectangle at
  each path pose of that cycle);
* obstacle outlines as closed rings, decimated when huge.
"""
from __future__ import annotations

import contextlib
import logging
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import shapely
from numpy.typing import NDArray

from arcnav import se2
from arcnav.arrays import readonly
from arcnav.primitives.library import PrimitiveLibrary

__all__ = [
    "PlanGeometry",
    "plan_geometry",
    "geometry_rings",
    "rectangle_ring",
    "circle_ring",
    "place_rings",
    "cycle_boundaries",
]

log = logging.getLogger(__name__)

#: Outline vertex budget above which obstacle outlines are simplified.
MAX_OUTLINE_VERTICES = 200_000
#: Bulk rectangles drawn per cycle when no swept footprint is given (evenly spaced, ends included).
MAX_BODY_POSES_PER_CYCLE = 9




def rectangle_ring(length_m: float, width_m: float) -> NDArray[np.float64]:
    """Closed ring ``(5, 2)`` of a ``length_m`` x ``width_m`` rectangle centred on the origin, long side along x."""
    hl, hw = 0.5 * length_m, 0.5 * width_m
    return np.array([[hl, hw], [-hl, hw], [-hl, -hw], [hl, -hw], [hl, hw]])


def circle_ring(center_xy: Sequence[float] | NDArray[np.float64], radius_m: float, n: int = 65) -> NDArray[np.float64]:
    """Closed ring ``(n, 2)`` approximating a circle (first point repeated last)."""
    t = np.linspace(0.0, 2.0 * np.pi, n)
    return np.stack([center_xy[0] + radius_m * np.cos(t), center_xy[1] + radius_m * np.sin(t)], axis=-1)


def place_rings(pose: Any, rings: Sequence[NDArray[np.float64]]) -> list[NDArray[np.float64]]:
    """Transform body-frame rings (each ``(N, 2)``) to the world by ``pose`` ``[x, y, theta]``."""
    return [se2.apply(pose, r) for r in rings]


def geometry_rings(geom: Any, max_vertices: int = MAX_OUTLINE_VERTICES,
                   tolerance_m: float | None = None) -> list[NDArray[np.float64]]:
    """All boundary rings of a (multi)polygon geometry as ``(N, 2)`` arrays.

    Exterior and interior rings of every polygon part; line parts are returned
    as they are. ``None`` or an empty geometry gives ``[]``. When the geometry has
    more than ``max_vertices`` coordinates it is simplified first (tolerance
    ``tolerance_m``, default: growing until under the budget), so that huge
    raster-derived outlines stay cheap to draw.
    """
    if geom is None or shapely.is_empty(geom):
        return []
    n = int(shapely.get_num_coordinates(geom))
    if n > max_vertices:
        xmin, ymin, xmax, ymax = shapely.bounds(geom)
        tol = tolerance_m if tolerance_m is not None else max(xmax - xmin, ymax - ymin) * 1e-4
        simplified = shapely.simplify(geom, tol, preserve_topology=False)
        while tolerance_m is None and int(shapely.get_num_coordinates(simplified)) > max_vertices:
            tol *= 2.0
            simplified = shapely.simplify(geom, tol, preserve_topology=False)
        log.info("obstacle outlines simplified from %d to %d vertices (tolerance %.3g m)",
                 n, int(shapely.get_num_coordinates(simplified)), tol)
        geom = simplified
    parts = shapely.get_parts(geom)
    # Nested collections: flatten until no multi-part geometry is left.
    while np.any(shapely.get_num_geometries(parts) > 1):
        parts = shapely.get_parts(parts)
    types = shapely.get_type_id(parts)
    polys = parts[types == 3]
    lines = parts[(types == 1) | (types == 2)]
    rings = np.concatenate([shapely.get_rings(polys), lines]) if len(polys) else lines
    if len(rings) == 0:
        return []
    coords, index = shapely.get_coordinates(rings, return_index=True)
    cuts = np.flatnonzero(np.diff(index)) + 1
    return [c for c in np.split(coords, cuts) if len(c) >= 2]


def _poses(plan: Mapping[str, Any], key: str, shape_hint: str) -> NDArray[np.float64]:
    try:
        a = np.asarray(plan[key], dtype=float)
    except KeyError:
        raise ValueError(f"plan has no '{key}'") from None
    except (TypeError, ValueError):
        raise ValueError(f"plan '{key}' must be {shape_hint} of numbers") from None
    return a


def cycle_boundaries(path: NDArray[np.float64], step_ends: NDArray[np.float64]) -> NDArray[np.int64]:
    """Index in ``path`` where each cycle starts and ends: ``(N + 1,)``, first 0.

    ``b[k + 1]`` is the first path pose at or after ``b[k]`` that coincides with
    step ``k``'s ``end_pose`` (position within 1e-6 m, heading within 1e-6 rad);
    if none does (a path resampled differently), the closest one after ``b[k]``.
    The last boundary is forced to the last path pose.
    """
    n = len(step_ends)
    b = np.zeros(n + 1, dtype=np.int64)
    if n == 0:
        return b
    last = len(path) - 1
    # Look a few cycles' worth of poses ahead first (keeps long plans linear).
    window = max(16, 4 * last // n)

    def cost(lo: int, hi: int, k: int) -> NDArray[np.float64]:
        cand = path[lo:hi]
        d = np.hypot(cand[:, 0] - step_ends[k, 0], cand[:, 1] - step_ends[k, 1])
        dth = np.abs(np.mod(cand[:, 2] - step_ends[k, 2] + np.pi, 2.0 * np.pi) - np.pi)
        return d + 0.1 * dth

    for k in range(n):
        lo = min(int(b[k]) + 1, last)
        d = cost(lo, min(lo + window, last + 1), k)
        hit = np.flatnonzero(d < 1e-6)
        if not len(hit):
            d = cost(lo, last + 1, k)
            hit = np.flatnonzero(d < 1e-6)
        b[k + 1] = lo + (int(hit[0]) if len(hit) else int(np.argmin(d)))
    b[-1] = last
    return np.maximum.accumulate(b)


@dataclass(frozen=True)
class PlanGeometry:
    """What a plan looks like in the world (metres, radians).

    Attributes
    ----------
    start, goal : ndarray (3,)
    goal_tol_xy_m, goal_tol_theta_rad : float
    path : ndarray (P, 3)
        World poses from start to end.
    path_cycle : ndarray (P,)
        Fractional gait-cycle index of each path pose (0 at the start, N at the end).
    boundaries : ndarray (N + 1,) of int
        Path index where each cycle starts (see :func:`cycle_boundaries`).
    step_starts, step_ends : ndarray (N, 3)
    a3_deg : ndarray (N,)
    primitive_ids, directions : tuple of str, length N
    arcs : tuple of ndarray (M_k, 2)
        Each step's primitive arc in world coordinates.
    footprints : tuple of tuple of ndarray (R, 2)
        Each step's body footprint rings in world coordinates: the swept
        footprint placed at the step's start pose, else the bulk rectangle at
        (at most ``MAX_BODY_POSES_PER_CYCLE`` evenly spaced) path poses of the cycle.
    start_footprints : tuple of tuple of ndarray (R, 2)
        The footprint at each step's start pose only (the swept polygon when
        given, else one bulk rectangle): what the PNG draws.
    cycles : int
    length_m : float
    """

    start: NDArray[np.float64]
    goal: NDArray[np.float64]
    goal_tol_xy_m: float
    goal_tol_theta_rad: float
    path: NDArray[np.float64]
    path_cycle: NDArray[np.float64]
    boundaries: NDArray[np.int64]
    step_starts: NDArray[np.float64]
    step_ends: NDArray[np.float64]
    a3_deg: NDArray[np.float64]
    primitive_ids: tuple[str, ...]
    directions: tuple[str, ...]
    arcs: tuple[NDArray[np.float64], ...]
    footprints: tuple[tuple[NDArray[np.float64], ...], ...]
    start_footprints: tuple[tuple[NDArray[np.float64], ...], ...]
    cycles: int
    length_m: float

    @property
    def n_steps(self) -> int:
        return len(self.primitive_ids)

    @property
    def turn_rad(self) -> NDArray[np.float64]:
        """``(N,)`` heading change of each step (CCW positive): what its colour says, whatever A3's sign."""
        return np.asarray(se2.angle_diff(self.step_ends[:, 2], self.step_starts[:, 2]), dtype=float).reshape(-1)


def _step_arcs(library: PrimitiveLibrary, ids: Sequence[str], starts: NDArray[np.float64],
               ends: NDArray[np.float64]) -> list[NDArray[np.float64]]:
    """World ``(M_k, 2)`` positions of every step's arc (batched by track length).

    A step whose displacement is its named library entry's draws that entry's
    own pose track; otherwise (interpolated A3, unknown id) the constant-twist
    arc from start to end (the exact circle for arc-shaped cycles).
    """
    n = len(ids)
    if n == 0:
        return []
    rel = se2.relative(starts, ends)  # (N, 3) each step's displacement
    locals_: list[NDArray[np.float64] | None] = [None] * n
    twist_len = np.full(n, 33)
    prims = {}
    for pid in set(ids):
        with contextlib.suppress(KeyError):
            prims[pid] = library.by_id(pid)
    known = np.array([i in prims for i in ids])
    disp = np.array([prims[i].displacement if i in prims else (0.0, 0.0, 0.0) for i in ids]).reshape(n, 3)
    err = np.abs(se2.relative(disp, rel))
    tol = 1e-6 * np.maximum(1.0, np.hypot(rel[:, 0], rel[:, 1]))
    exact = known & (err[:, :2].max(axis=1) < tol) & (err[:, 2] < 1e-6)
    for k, pid in enumerate(ids):
        if pid in prims:
            if exact[k]:
                locals_[k] = prims[pid].poses
            twist_len[k] = max(len(prims[pid].poses), 9)
    for m in np.unique(twist_len[~exact]):
        idx = np.flatnonzero(~exact & (twist_len == m))
        u = np.linspace(0.0, 1.0, int(m))[None, :, None]
        tracks = se2.exp(u * se2.log(rel[idx])[:, None, :])
        for j, k in enumerate(idx.tolist()):
            locals_[k] = tracks[j]
    out: list[NDArray[np.float64]] = [np.empty((0, 2))] * n
    lengths = np.array([len(t) for t in locals_])  # type: ignore[arg-type]
    for m in np.unique(lengths):
        idx = np.flatnonzero(lengths == m)
        world = se2.compose(starts[idx][:, None, :], np.stack([locals_[k] for k in idx]))  # type: ignore[misc]  # all set above
        for j, k in enumerate(idx.tolist()):
            out[k] = readonly(world[j, :, :2])
    return out


def plan_geometry(plan: Mapping[str, Any], library: PrimitiveLibrary,
                  footprints: Mapping[str, Any] | None = None) -> PlanGeometry:
    """Everything the renderers draw for ``plan``, in world coordinates.

    Parameters
    ----------
    plan : mapping
        An ``arcnav.plan`` v1 dict (``formats.md``).
    library : PrimitiveLibrary
        The library the plan was made with (arcs, body size).
    footprints : mapping of primitive id -> shapely Polygon, optional
        Swept footprint of each primitive in its start body frame (m).

    Raises
    ------
    ValueError
        If the plan lacks ``start``/``goal``/``steps``/``path`` or they have the
        wrong shapes.
    """
    start = _poses(plan, "start", "[x, y, theta]")
    goal = _poses(plan, "goal", "[x, y, theta]")
    if start.shape != (3,) or goal.shape != (3,):
        raise ValueError(f"plan start/goal must be [x, y, theta], got shapes {start.shape}, {goal.shape}")
    steps = plan.get("steps")
    if steps is None or not isinstance(steps, Sequence):
        raise ValueError("plan 'steps' must be a list")
    path = _poses(plan, "path", "a list of [x, y, theta]")
    if path.ndim != 2 or path.shape[1] != 3 or len(path) == 0:
        raise ValueError(f"plan 'path' must be a non-empty list of [x, y, theta], got shape {path.shape}")
    tol = plan.get("goal_tolerance") or {}
    tol_xy = float(tol.get("xy_m", 0.0))
    tol_th = np.pi if tol.get("any_heading") else float(tol.get("theta_rad", np.pi))
    n = len(steps)
    try:
        step_starts = np.array([s["start_pose"] for s in steps], dtype=float).reshape(n, 3)
        step_ends = np.array([s["end_pose"] for s in steps], dtype=float).reshape(n, 3)
        a3 = np.array([float(s.get("a3_deg", 0.0)) for s in steps], dtype=float)
        ids = tuple(str(s["primitive"]) for s in steps)
        dirs = tuple(str(s.get("direction", "forward")) for s in steps)
    except (KeyError, TypeError, ValueError) as exc:
        raise ValueError(f"plan 'steps' malformed: {exc}") from None

    b = cycle_boundaries(path, step_ends)
    if n > 0 and len(path) > 1:
        path_cycle = np.interp(np.arange(len(path)), b, np.arange(n + 1, dtype=float))
    else:
        path_cycle = np.zeros(len(path))

    body = rectangle_ring(library.body_length_m, library.body_width_m)
    fp_body: dict[str, list[NDArray[np.float64]]] = {}
    if footprints:
        for pid, poly in footprints.items():
            fp_body[pid] = geometry_rings(poly)
    arcs = _step_arcs(library, ids, step_starts, step_ends)
    rects = readonly(se2.apply(path[:, None, :], body[None, :, :]))  # (P, 5, 2) bulk body at every path pose
    fps = []
    start_fps = []
    for k in range(n):
        if ids[k] in fp_body:
            rings = tuple(readonly(r) for r in place_rings(step_starts[k], fp_body[ids[k]]))
            fps.append(rings)
            start_fps.append(rings)
            continue
        if len(path) > 1 and b[k + 1] > b[k]:
            sel = np.unique(np.linspace(b[k], b[k + 1], min(MAX_BODY_POSES_PER_CYCLE, b[k + 1] - b[k] + 1))
                            .round().astype(int))
            fps.append(tuple(rects[sel]))
        else:
            fps.append((readonly(se2.apply(step_starts[k], body)), readonly(se2.apply(step_ends[k], body))))
        start_fps.append((readonly(se2.apply(step_starts[k], body)),))

    if "length_m" in plan:
        length = float(plan["length_m"])
    else:
        length = float(np.hypot(*np.diff(path[:, :2], axis=0).T).sum()) if len(path) > 1 else 0.0
    b.setflags(write=False)
    return PlanGeometry(
        start=readonly(start), goal=readonly(goal), goal_tol_xy_m=tol_xy, goal_tol_theta_rad=tol_th,
        path=readonly(path), path_cycle=readonly(path_cycle), boundaries=b,
        step_starts=readonly(step_starts), step_ends=readonly(step_ends), a3_deg=readonly(a3),
        primitive_ids=ids, directions=dirs, arcs=tuple(arcs), footprints=tuple(fps),
        start_footprints=tuple(start_fps), cycles=int(plan.get("cycles", n)), length_m=length,
    )
