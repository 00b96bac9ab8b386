"""Footprints: the area a robot's body sweeps over one gait cycle.

Two body models, chosen per library (``body_model``):

* ``"gm"``: the real body of the geometric-mechanics chain
  (:func:`arcnav.gm.body_shape`): per phase, one rectangle per segment
  (``segment_length_m x segment_width_m`` around the segment centre, along
  its heading) and one capsule per leg (hip -> foot, radius
  ``foot_radius_m``), all in the body frame, placed at the primitive's body
  pose for that phase.
* ``"bulk"``: the library's bulk rectangle ``body_length_m x body_width_m``
  (widened to ``leg_span_m`` when the robot gives one, or to
  ``hip_width_m + 2 leg_length_m`` when it gives legs but the GM model is not
  available), rigid, carried along the poses. This is the model for libraries
  whose robot has no GM morphology (analytic arcs, a calibrated library of an
  unknown robot).
* ``"auto"`` (default): ``"gm"`` when the robot has a GM morphology and
  :mod:`arcnav.gm` provides ``body_shape``, else ``"bulk"``.

Whatever the model, the bulk rectangle at every library pose is part of the
union, so the footprint contains it at every pose (the library contract);
:func:`footprint_from_library` asserts it.

Sweeping between samples. The library gives the body pose at ``M`` phases.
Between two consecutive samples the pose is taken on the SE(2) geodesic
(constant twist), the samples are refined until no body point moves more
than ``max_step_m`` per sub-step, and every rigid part contributes the convex
hull of its two placements at consecutive sub-steps. The hull contains the
straight-line motion of every point of the part; the true (geodesic) motion
leaves it by at most the sagitta ``step * tan(dtheta / 4) / 2``, which is
added to the buffer. So the footprint contains the body at every instant of
the cycle under the geodesic-interpolation assumption; what the body does
between the library's samples beyond that is not known to the library.

All footprints are hole-free shapely polygons in the START BODY FRAME of the
cycle (x forward, y left, metres). A hole inside a swept area is filled:
the planner never needs to place an obstacle there.
"""
from __future__ import annotations

import logging
import math
from collections.abc import Iterable, Mapping, Sequence
from typing import Any

import numpy as np
import shapely
from numpy.typing import NDArray
from shapely.geometry import Polygon

from arcnav import se2
from arcnav.primitives.control import DIRECTIONS
from arcnav.primitives.library import Primitive, PrimitiveLibrary

__all__ = [
    "BODY_MODELS",
    "DEFAULT_MARGIN_M",
    "resolve_body_model",
    "gm_body_parts",
    "bulk_rectangle",
    "bulk_half_extents",
    "densify_poses",
    "interpolate_poses",
    "footprint_from_library",
    "cycle_footprints",
    "instantaneous_body",
    "fill_holes",
    "max_radius_m",
]

log = logging.getLogger(__name__)

BODY_MODELS = ("auto", "gm", "bulk")
#: Default clearance margin added around every footprint (m).
DEFAULT_MARGIN_M = 0.02
_DEFAULT_FOOT_RADIUS_M = 0.01
_COVER_TOL_M = 1e-7


# -- small geometry helpers -------------------------------------------------

def fill_holes(geom: Any) -> Polygon:
    """One hole-free polygon covering ``geom`` (the union of its parts' shells).

    A MultiPolygon whose parts do not touch (which a sweep of a connected body
    never produces) is closed by its convex hull, so the result is always a
    single polygon that contains ``geom``.
    """
    parts = [p for p in shapely.get_parts(geom) if shapely.get_type_id(p) == 3 and not p.is_empty]
    if not parts:
        raise ValueError("footprint geometry is empty")
    shells: Any = shapely.union_all([Polygon(p.exterior) for p in parts])
    if shells.geom_type == "Polygon":
        return Polygon(shells.exterior)
    return Polygon(shells.convex_hull.exterior)


def max_radius_m(polygon: Polygon) -> float:
    """Largest distance from the origin to a point of ``polygon`` (a vertex)."""
    c = np.asarray(polygon.exterior.coords)
    return float(np.sqrt((c**2).sum(axis=1)).max())


def bulk_half_extents(lib: PrimitiveLibrary, widen: bool = True, body_model: str = "bulk") -> tuple[float, float]:
    """Half length and half width (m) of the rectangle the bulk model sweeps.

    ``widen``: use ``robot.leg_span_m`` as the width when present (and larger),
    or, for the bulk model of a robot that has legs, ``hip_width_m +
    2 leg_length_m`` (the legs' reach when the GM body is not used).
    """
    robot = lib.robot
    half_l = 0.5 * lib.body_length_m
    width = lib.body_width_m
    if widen:
        if robot.get("leg_span_m") is not None:
            width = max(width, float(robot["leg_span_m"]))
        elif body_model == "bulk" and robot.get("leg_length_m") is not None:
            width = max(width, float(robot.get("hip_width_m", lib.body_width_m)) + 2.0 * float(robot["leg_length_m"]))
    return half_l, 0.5 * width


def _rect_corners(half_l: float, half_w: float) -> NDArray[np.float64]:
    return np.array([[half_l, half_w], [-half_l, half_w], [-half_l, -half_w], [half_l, -half_w]])


def bulk_rectangle(lib: PrimitiveLibrary, pose: Any = (0.0, 0.0, 0.0)) -> Polygon:
    """The library's bulk rectangle ``body_length_m x body_width_m`` centred on ``pose``."""
    c = se2.apply(np.asarray(pose, dtype=float), _rect_corners(0.5 * lib.body_length_m, 0.5 * lib.body_width_m))
    return Polygon(c)


def densify_poses(poses: Any, extent_m: float, max_step_m: float) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Refine a pose track on SE(2) geodesics so no body point moves more than ``max_step_m``.

    Parameters
    ----------
    poses : array, shape (M, 3)
        Body poses (m, rad), consecutive samples of one motion.
    extent_m : float
        Largest distance of a body point from the body origin.
    max_step_m : float
        Largest allowed displacement of any body point between two outputs.

    Returns
    -------
    dense : ndarray, shape (M', 3)
        The refined track; it contains every input pose.
    u : ndarray, shape (M',)
        Fractional sample index of each output (``u = m`` at input ``m``).
    """
    p = se2.as_poses(poses).reshape(-1, 3)
    if p.shape[0] < 2:
        return p.copy(), np.zeros(p.shape[0])
    rel = se2.relative(p[:-1], p[1:])
    xi = se2.log(rel)
    # Bound on a body point's displacement along the geodesic: |v| + extent |w|.
    move = np.hypot(xi[:, 0], xi[:, 1]) + extent_m * np.abs(xi[:, 2])
    n_sub = np.maximum(1, np.ceil(move / max_step_m).astype(int))
    out = [p[:1]]
    us = [np.zeros(1)]
    for m in range(p.shape[0] - 1):
        t = np.arange(1, n_sub[m] + 1) / n_sub[m]
        out.append(se2.compose(p[m], se2.exp(t[:, None] * xi[m][None, :])))
        us.append(m + t)
    return np.concatenate(out), np.concatenate(us)


def interpolate_poses(poses: Any, u: Any) -> NDArray[np.float64]:
    """Poses at fractional sample indices ``u`` (SE(2) geodesic between samples).

    ``poses`` (M, 3), ``u`` (K,) in ``[0, M - 1]``; returns (K, 3).
    """
    p = se2.as_poses(poses).reshape(-1, 3)
    uu = np.clip(np.asarray(u, dtype=float), 0.0, p.shape[0] - 1.0)
    m = np.clip(np.floor(uu).astype(int), 0, max(0, p.shape[0] - 2))
    if p.shape[0] < 2:
        return np.repeat(p, uu.size, axis=0)
    t = uu - m
    xi = se2.log(se2.relative(p[m], p[m + 1]))
    return se2.compose(p[m], se2.exp(t[:, None] * xi))


def _sagitta_m(dense: NDArray[np.float64], extent_m: float) -> float:
    """Bound on how far a point on the geodesic leaves the chord between two samples."""
    if dense.shape[0] < 2:
        return 0.0
    xi = se2.log(se2.relative(dense[:-1], dense[1:]))
    step = np.hypot(xi[:, 0], xi[:, 1]) + extent_m * np.abs(xi[:, 2])
    return float(np.max(0.5 * step * np.tan(np.minimum(np.abs(xi[:, 2]), np.pi) / 4.0)))


def _hulls_of_consecutive(pts: NDArray[np.float64]) -> NDArray[Any]:
    """Convex hulls of consecutive placements.

    ``pts`` has shape (S, P, V, 2): S samples, P rigid parts, V vertices.
    Returns (S - 1) * P hull geometries.
    """
    s, p, v, _ = pts.shape
    if s == 1:
        pair = pts.reshape(p, v, 2)
    else:
        pair = np.concatenate([pts[:-1], pts[1:]], axis=2).reshape((s - 1) * p, 2 * v, 2)
    return np.asarray(shapely.convex_hull(shapely.multipoints(pair)))


def _union_strips(pts: NDArray[np.float64]) -> Any:
    """Union of :func:`_hulls_of_consecutive`, part by part first (faster in GEOS)."""
    hulls = _hulls_of_consecutive(pts)
    n_parts = pts.shape[1]
    per_part = hulls.reshape(-1, n_parts)
    return shapely.union_all([shapely.union_all(per_part[:, k]) for k in range(n_parts)])


# -- body models ------------------------------------------------------------

def _gm_module() -> Any | None:
    try:
        import arcnav.gm as gm  # noqa: PLC0415
    except ImportError:
        return None
    if not all(hasattr(gm, n) for n in ("body_shape", "robot_from_dict", "gait_from_dict")):
        return None
    return gm


def resolve_body_model(lib: PrimitiveLibrary, body_model: str | None = None) -> str:
    """``"gm"`` or ``"bulk"`` for ``lib`` (see the module docstring)."""
    model = "auto" if body_model is None else body_model
    if model not in BODY_MODELS:
        raise ValueError(f"body_model must be one of {BODY_MODELS}, got {model!r}")
    if model == "bulk":
        return "bulk"
    gm = _gm_module()
    usable = gm is not None and lib.gait.get("leg_template") not in (None, "none")
    if usable:
        assert gm is not None
        try:
            lib.robot_model   # noqa: B018  (parsed once by the library; raises without a GM morphology)
            gm.gait_from_dict(lib.gait)
        except Exception as exc:  # the robot has no (valid) GM morphology: fall back
            log.debug("library robot %r has no GM morphology (%s): bulk body model", lib.robot_name, exc)
            usable = False
    if model == "gm" and not usable:
        raise ValueError(f"robot {lib.robot_name!r} has no GM morphology (or arcnav.gm.body_shape is missing)")
    return "gm" if usable else "bulk"


def gm_body_parts(lib: PrimitiveLibrary, prim: Primitive,
                  phases_rad: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64], float]:
    """The GM body of ``lib``'s robot for ``prim`` at ``phases_rad``, in each instant's BODY frame.

    Segment rectangle corners ``(S, N, 4, 2)``, leg end points ``(S, 2N, 2, 2)``
    (hip, foot) -- :meth:`arcnav.gm.body.BodyShape.parts` -- and the leg (foot)
    radius (``robot.foot_radius_m``, default 1 cm). The robot must have a GM
    morphology (:func:`resolve_body_model` gives ``"gm"``).
    """
    gm = _gm_module()
    if gm is None:
        raise ValueError("arcnav.gm is not available")
    robot = lib.robot_model
    gait = gm.gait_from_dict(lib.gait)
    rects, legs = gm.body_shape(robot, gait, prim.a3_deg, prim.k1, prim.direction, phases_rad).parts()
    radius = float(lib.robot.get("foot_radius_m", _DEFAULT_FOOT_RADIUS_M))
    return rects, legs, radius



def _place(pose: NDArray[np.float64], pts: NDArray[np.float64]) -> NDArray[np.float64]:
    """Transform body-frame points ``(S, ..., 2)`` by per-sample poses ``(S, 3)``."""
    extra = pts.ndim - 2
    return se2.apply(pose.reshape(pose.shape[:1] + (1,) * extra + (3,)), pts)


def _part_sagitta_m(pts: NDArray[np.float64], angle: NDArray[np.float64]) -> float:
    """Sagitta bound for rigid parts moving on constant twists between samples.

    ``pts`` (S, P, V, 2) placed vertices, ``angle`` (S, P) world orientation of
    each part. A point moving on a circular arc of angle ``d`` with chord ``c``
    stays within ``(c / 2) tan(|d| / 4)`` of the chord.
    """
    if pts.shape[0] < 2:
        return 0.0
    chord = np.sqrt(((pts[1:] - pts[:-1]) ** 2).sum(axis=-1)).max(axis=-1)       # (S-1, P)
    turn = np.abs(se2.angle_diff(angle[1:], angle[:-1]))
    return float(np.max(0.5 * chord * np.tan(np.minimum(turn, np.pi) / 4.0)))


def _outside_distance(geom: Any, pts: NDArray[np.float64]) -> float:
    """Largest distance from ``pts`` (n, 2) outside ``geom`` to ``geom`` (0 if all inside).

    Points within 1e-6 m of ``geom`` (on its boundary) count as inside.
    """
    grown = geom.buffer(1e-6, quad_segs=1)
    shapely.prepare(grown)
    out = pts[~shapely.contains_xy(grown, pts[:, 0], pts[:, 1])]
    if out.shape[0] == 0:
        return 0.0
    return float(shapely.distance(geom, shapely.points(out)).max()) + 1e-6


def _gm_placed(lib: PrimitiveLibrary, prim: Primitive, u: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64], float]:
    """Segment corners ``(S, N, 4, 2)`` and leg ends ``(S, 2N, 2, 2)`` in the start frame at samples ``u``."""
    n_pose = prim.poses.shape[0]
    poses = interpolate_poses(prim.poses, u)
    # The library's poses sit at phases linspace(0, 2 pi, M): sample index u <-> phase.
    rects, legs, radius = gm_body_parts(lib, prim, 2.0 * np.pi * u / (n_pose - 1))
    return _place(poses, rects), _place(poses, legs), radius


def _gm_sweep(lib: PrimitiveLibrary, prim: Primitive, max_step_m: float) -> tuple[Any, float]:
    n_pose = prim.poses.shape[0]
    # Pass 1: a 4x grid measures the path length of every body point (pose AND
    # shape: a leg that swings out and back within a library interval has a
    # short chord but a long path); pass 2: each library interval is split so
    # no vertex moves more than max_step_m between samples.
    fine = 4
    u0 = np.linspace(0.0, n_pose - 1.0, fine * (n_pose - 1) + 1)
    s0, l0, _ = _gm_placed(lib, prim, u0)
    pts0 = np.concatenate([s0.reshape(u0.size, -1, 2), l0.reshape(u0.size, -1, 2)], axis=1)
    step_len = np.sqrt(((pts0[1:] - pts0[:-1]) ** 2).sum(axis=-1))          # (4(M-1), V)
    path = step_len.reshape(n_pose - 1, fine, -1).sum(axis=1).max(axis=1)   # per library interval
    n_sub = np.maximum(1, np.ceil(path / max_step_m).astype(int))
    u = np.concatenate([[0.0]] + [m + np.arange(1, n + 1) / n for m, n in enumerate(n_sub)])
    seg_w, leg_w, radius = _gm_placed(lib, prim, u)
    seg_angle = np.arctan2(seg_w[:, :, 0, 1] - seg_w[:, :, 1, 1], seg_w[:, :, 0, 0] - seg_w[:, :, 1, 0])
    leg_vec = leg_w[:, :, 1] - leg_w[:, :, 0]
    leg_angle = np.arctan2(leg_vec[..., 1], leg_vec[..., 0])
    sag = max(_part_sagitta_m(seg_w, seg_angle), _part_sagitta_m(leg_w, leg_angle))
    segs = _union_strips(seg_w)
    legs_core = _union_strips(leg_w)
    # Check at the midpoints between samples: how far does the body leave the
    # sweep there? (0 when the hulls hold it; added to the buffer otherwise.)
    um = 0.5 * (u[1:] + u[:-1])
    sm, lm, _ = _gm_placed(lib, prim, um)
    resid = max(_outside_distance(segs, sm.reshape(-1, 2)), _outside_distance(legs_core, lm.reshape(-1, 2)))
    # Buffering distributes over union: buffer the union of leg hulls once.
    legs_swept = legs_core.buffer(radius, quad_segs=4)
    return shapely.union_all([segs, legs_swept]), max(sag, 2.0 * resid)


def _rigid_sweep(corners: NDArray[np.float64], poses: NDArray[np.float64], max_step_m: float) -> tuple[Any, float]:
    extent = float(np.sqrt((corners**2).sum(axis=1)).max())
    dense, _ = densify_poses(poses, extent, max_step_m)
    pts = _place(dense, np.broadcast_to(corners, (dense.shape[0], 1) + corners.shape))
    return shapely.union_all(_hulls_of_consecutive(pts)), _sagitta_m(dense, extent)


def _grow(union: Polygon, margin_m: float, extra_m: float = 0.0) -> Polygon:
    """``union`` grown by ``margin_m + extra_m``, simplified, still containing ``union`` so grown.

    Simplify (far fewer vertices for FCL and shapely), measure how far the
    union sticks out of the simplified polygon (boundary sampled every 1 mm,
    + 0.5 mm for between samples) and add that to the buffer.
    """
    if margin_m + extra_m <= 0:
        return union
    tol = min(0.005, 0.5 * margin_m)
    simple = union.simplify(tol, preserve_topology=True) if tol > 0 else union
    out_m = 0.0
    if simple is not union:
        pts = shapely.get_coordinates(shapely.segmentize(union.exterior, 1e-3))
        out_m = _outside_distance(simple, pts) + 5e-4
    # Radius / cos(pi / 12): the 3-segments-per-quarter arcs then lie outside the true circle.
    radius = (margin_m + extra_m + out_m) / math.cos(math.pi / 12.0) + _COVER_TOL_M
    return fill_holes(simple.buffer(radius, quad_segs=3))


def footprint_from_library(
    lib: PrimitiveLibrary,
    primitive: Primitive | str,
    margin_m: float = DEFAULT_MARGIN_M,
    body_model: str | None = None,
    max_step_m: float | None = None,
) -> Polygon:
    """Swept footprint of one gait cycle of ``primitive``, in its start body frame.

    Parameters
    ----------
    lib : PrimitiveLibrary
    primitive : Primitive or str
        The primitive (or its id).
    margin_m : float
        Clearance added all round (m, >= 0).
    body_model : {"auto", "gm", "bulk"}, optional
        See the module docstring.
    max_step_m : float, optional
        Largest motion of a body point between sweep samples (m); default
        0.03. The sagitta of each part's arc between samples is added to the
        buffer, so this trades time for a slightly larger footprint.

    Returns
    -------
    shapely.Polygon
        Hole-free, in metres, start body frame of the cycle. It contains the
        bulk rectangle at every pose of the primitive (asserted).
    """
    prim = lib.by_id(primitive) if isinstance(primitive, str) else primitive
    if margin_m < 0:
        raise ValueError(f"margin_m must be >= 0, got {margin_m}")
    step = float(max_step_m) if max_step_m is not None else 0.03
    model = resolve_body_model(lib, body_model)
    half_l, half_w = bulk_half_extents(lib, widen=True, body_model=model)
    # The bulk rectangle (widened for the bulk model) is always part of the sweep.
    bulk, sag_b = _rigid_sweep(_rect_corners(half_l, half_w), prim.poses, step)
    parts = [bulk]
    sag = sag_b
    if model == "gm":
        body, sag_g = _gm_sweep(lib, prim, step)
        parts.append(body)
        sag = max(sag, sag_g)
    union = fill_holes(shapely.union_all(parts))
    fp = _grow(union, margin_m, sag)
    if not fp.buffer(_COVER_TOL_M).covers(union):
        raise AssertionError(f"footprint of {prim.id} does not cover the swept body")
    _assert_contains_bulk(lib, prim, fp)
    return fp


def _assert_contains_bulk(lib: PrimitiveLibrary, prim: Primitive, fp: Polygon) -> None:
    rects = shapely.polygons(se2.apply(prim.poses[:, None, :], _rect_corners(0.5 * lib.body_length_m, 0.5 * lib.body_width_m)[None]))
    ok = shapely.covers(fp.buffer(_COVER_TOL_M), rects)
    if not np.all(ok):
        bad = int(np.flatnonzero(~ok)[0])
        raise AssertionError(f"footprint of {prim.id} does not contain the bulk rectangle at pose {bad}")


def cycle_footprints(
    lib: PrimitiveLibrary,
    primitives: Iterable[Primitive | str] | None = None,
    margin_m: float = DEFAULT_MARGIN_M,
    body_model: str | None = None,
) -> dict[str, Polygon]:
    """``{primitive id: footprint}`` for ``primitives`` (default: all of ``lib``)."""
    prims = lib.primitives if primitives is None else [lib.by_id(p) if isinstance(p, str) else p for p in primitives]
    return {p.id: footprint_from_library(lib, p, margin_m, body_model) for p in prims}


def _outline_samples(rects: NDArray[np.float64], legs: NDArray[np.float64], radius: float) -> NDArray[np.float64]:
    """Points on the outlines of segment rectangles (corners, edge midpoints) and leg capsules, ``(K, 2)``."""
    r = rects.reshape(-1, 4, 2)
    mids = 0.5 * (r + np.roll(r, -1, axis=1))
    lg = legs.reshape(-1, 2, 2)
    hip, foot = lg[:, 0], lg[:, 1]
    t = foot - hip
    t = t / np.maximum(np.linalg.norm(t, axis=1, keepdims=True), 1e-12)
    n = np.stack([-t[:, 1], t[:, 0]], axis=1)
    mid = 0.5 * (hip + foot)
    caps = [hip + radius * n, hip - radius * n, hip - radius * t, foot + radius * n, foot - radius * n,
            foot + radius * t, mid + radius * n, mid - radius * n]
    return np.concatenate([r.reshape(-1, 2), mids.reshape(-1, 2), np.concatenate(caps)])


def _phase_envelope(lib: PrimitiveLibrary, prims: Iterable[Primitive], phases: NDArray[np.float64]) -> Any:
    """Union over ``phases`` and ``prims`` of the body-frame segment rectangles and leg capsules."""
    parts = []
    for prim in prims:
        rects, legs, radius = gm_body_parts(lib, prim, phases)
        # Part by part: one union per segment / leg over the phases (faster in GEOS).
        for j in range(rects.shape[1]):
            parts.append(shapely.union_all(shapely.polygons(rects[:, j])))
        for j in range(legs.shape[1]):
            parts.append(shapely.union_all(shapely.buffer(shapely.linestrings(legs[:, j]), radius, quad_segs=3)))
    return shapely.union_all(parts)


def instantaneous_body(
    lib: PrimitiveLibrary,
    primitive: Primitive | str | Sequence[Primitive | str] | None = None,
    margin_m: float = DEFAULT_MARGIN_M,
    body_model: str | None = None,
    n_phases: int = 64,
    max_exact: int = 3,
) -> Polygon:
    """The body at one instant, in its own body frame, whatever the phase.

    For the GM model: the union over ``n_phases`` phases of the segment
    rectangles and leg capsules in the body frame, i.e. the phase envelope of
    the body, plus the bulk rectangle, plus ``margin_m``. ``primitive`` is one
    primitive (or id), a sequence of them, or None for all of ``lib``. For
    more than ``max_exact`` primitives the union is built from at most
    ``max_exact`` primitives per ``(k1, direction)`` (spread over A3),
    then the outlines of all primitives at all sampled phases are tested
    against it and the largest distance by which one sticks out is added to
    the buffer. Use it to check a single intermediate pose of a plan when its
    phase is not tracked (the whole 246-primitive shipped library takes some
    seconds: pass the primitives a plan uses). It is exact at the sampled phases; ``n_phases`` = 64
    leaves at most 1/128 of a cycle between a phase and a sample, for the
    margin to cover. For the bulk model: the (widened) bulk rectangle plus
    ``margin_m``.
    """
    model = resolve_body_model(lib, body_model)
    half_l, half_w = bulk_half_extents(lib, widen=True, body_model=model)
    bulk = Polygon(_rect_corners(half_l, half_w))
    if model != "gm":
        return fill_holes(bulk.buffer(margin_m, quad_segs=4)) if margin_m > 0 else bulk
    if primitive is None:
        prims = list(lib.primitives)
    elif isinstance(primitive, (str, Primitive)):
        prims = [lib.by_id(primitive) if isinstance(primitive, str) else primitive]
    else:
        prims = [lib.by_id(p) if isinstance(p, str) else p for p in primitive]
    phases = np.linspace(0.0, 2.0 * np.pi, n_phases, endpoint=False)
    core = prims
    if len(prims) > max_exact:
        core = []
        for k1 in sorted({p.k1 for p in prims}):
            for d in DIRECTIONS:
                group = sorted((p for p in prims if p.k1 == k1 and p.direction == d), key=lambda p: p.a3_deg)
                if group:
                    pick = np.unique(np.rint(np.linspace(0, len(group) - 1, min(max_exact, len(group)))).astype(int))
                    core.extend(group[i] for i in pick)
    body = fill_holes(shapely.union_all([bulk, _phase_envelope(lib, core, phases)]))
    resid = 0.0
    if len(core) < len(prims):
        core_ids = {p.id for p in core}
        pts = [_outline_samples(*gm_body_parts(lib, p, phases)) for p in prims if p.id not in core_ids]
        resid = _outside_distance(body, np.concatenate(pts))
    return _grow(body, margin_m, resid)


def footprint_extents(footprints: Mapping[str, Polygon]) -> float:
    """Largest :func:`max_radius_m` over a set of footprints."""
    return max(max_radius_m(fp) for fp in footprints.values())
