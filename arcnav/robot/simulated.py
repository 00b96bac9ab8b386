"""A simulated robot for the closed loop: library motion with noise and model error, an antenna, a tracker.

:class:`SimulatedRobot` implements :class:`arcnav.execution.robot_interface.Robot`. One
cycle at a (continuous) A3 runs the library's pose track for it (the plan
format's linear rule between entries, :func:`arcnav.primitives.interpolation.cycle_track`)
with, in the cycle's start body frame:

* **systematic model error**: ``turn_scale`` multiplies the heading change of
  every sub-step of the track (the real robot turns ``turn_scale`` times what
  the library says; the positions are re-chained), and ``drift_m_per_cycle``
  adds a lateral (+y, left) drift spread evenly over the cycle;
* **per-cycle noise**: ``eps ~ N(0, (noise sigma)^2)`` with the library's
  one-cycle sigma of the nearest entry, added to the track in proportion to
  the phase (``u eps`` at phase ``u``), so the end pose gets exactly ``eps``.

The **antennae** are body-frame segments of ``antenna_length_m`` from the head
``(L/2, 0)`` (``L`` the library's body length) at the angles
``antenna_angles_rad`` to the body axis (default two, at +/-30 deg, like a
centipede's, so that obstacles ahead of the front corners are felt too). At each sampled pose they are checked against the
TRUE map's obstacles and the map's edge; in a forward cycle, the first sampled
pose where one is pushed deeper into an obstacle than at the start of the
cycle by more than ``stop_depth_m`` (the stop force ``stiffness_n_per_m x
stop_depth_m``; so a contact present at the start does not stop a cycle that
turns away from it) stops the cycle there (``completed=False``, ``fraction``
the phase), with
a :class:`Contact` per touching antenna at its touching point nearest the head
(body frame) and a force ``stiffness_n_per_m x`` the antenna length inside the
obstacle. Backward cycles are not stopped (the head moves away from what the
antennae feel).

The **body** at every sampled pose until the stop is checked against the true
map and its edge (evaluation only): for a library whose robot has a GM
morphology, the GM body at that phase of the cycle (segment rectangles and leg
capsules of the nearest library entry, as the footprints are built), else the
library's bulk rectangle, or a polygon you pass (``body``); hits count in
:attr:`collisions` and :attr:`collision_poses`.

The **tracker** reports the true end pose plus ``N(0, tracker_sigma^2)``
(``tracker=False``: no pose, the executor dead-reckons). ``true_pose`` is in
every observation (simulators only).
"""
from __future__ import annotations

import logging
import math
from collections.abc import Sequence
from typing import Any

import numpy as np
import shapely
from numpy.typing import NDArray
from shapely.geometry import Polygon

from arcnav import se2
from arcnav.collision.footprint import gm_body_parts, resolve_body_model
from arcnav.execution.robot_interface import Contact, CycleCommand, Observation
from arcnav.maps.model import Map
from arcnav.primitives.control import FORWARD
from arcnav.primitives.interpolation import cycle_track
from arcnav.primitives.library import PrimitiveLibrary
from arcnav.se2 import PoseLike

__all__ = ["SimulatedRobot", "true_track"]

log = logging.getLogger(__name__)


def true_track(track: NDArray[np.float64], turn_scale: float = 1.0, drift_m: float = 0.0,
               eps: PoseLike = (0.0, 0.0, 0.0)) -> NDArray[np.float64]:
    """The simulated body track ``(M, 3)`` (start frame) of a library track with model error and noise."""
    t: NDArray[np.float64] = np.asarray(track, dtype=float)
    if turn_scale != 1.0:
        rel = se2.relative(t[:-1], t[1:])  # sub-step motions in the moving body frame
        rel[:, 2] = rel[:, 2] * float(turn_scale)
        out = np.zeros_like(t)
        for i in range(rel.shape[0]):
            out[i + 1] = se2.compose(out[i], rel[i])
        t = out
    u = np.linspace(0.0, 1.0, t.shape[0])[:, None]
    add: NDArray[np.float64] = u * (np.asarray(eps, dtype=float)[None, :] + np.array([[0.0, float(drift_m), 0.0]]))
    out = t + add
    out[:, 2] = se2.wrap_angle(out[:, 2])
    return out


class SimulatedRobot:
    """A robot simulated from its primitive library (module doc).

    Parameters
    ----------
    true_map : Map
        The world the robot really walks in (antenna contacts, body collisions).
    library : PrimitiveLibrary
    rng : numpy.random.Generator
        Seeded generator for all the noise.
    start_pose : (3,) world pose (m, m, rad)
    noise : float
        Scale of the library's sigma for the per-cycle noise (0: exact motion).
    turn_scale, drift_m_per_cycle : float
        Systematic model error (module doc).
    tracker : bool
        Report the (noisy) pose; False: ``pose=None``.
    tracker_sigma : (3,) standard deviation of the tracker (m, m, rad).
    antenna_length_m : float
        Length of each antenna (m).
    antenna_angles_rad : sequence of float
        Angle of each antenna to the body axis (rad, CCW positive).
    stiffness_n_per_m : float
        Antenna force per metre inside an obstacle (N/m).
    stop_depth_m : float
        How much deeper than at the cycle's start an antenna must be pushed to stop the cycle (m).
    body : shapely Polygon, optional
        Rigid body polygon (body frame) for the collision count; default the
        GM body per phase (GM robots) or the bulk rectangle.
    """

    def __init__(self, true_map: Map, library: PrimitiveLibrary, rng: np.random.Generator,
                 start_pose: PoseLike = (0.0, 0.0, 0.0), *, noise: float = 1.0, turn_scale: float = 1.0,
                 drift_m_per_cycle: float = 0.0, tracker: bool = True,
                 tracker_sigma: Sequence[float] = (0.01, 0.01, math.radians(1.0)),
                 antenna_length_m: float = 0.3, antenna_angles_rad: Sequence[float] = (math.radians(-30.0), math.radians(30.0)),
                 stiffness_n_per_m: float = 20.0, stop_depth_m: float = 0.02, body: Polygon | None = None) -> None:
        if noise < 0 or antenna_length_m <= 0 or turn_scale <= 0:
            raise ValueError("noise >= 0, antenna_length_m > 0 and turn_scale > 0 required")
        self.map = true_map
        self.lib = library
        self.rng = rng
        self.pose = np.array(start_pose, dtype=float)
        self.pose[2] = se2.wrap_angle(self.pose[2])
        self.noise = float(noise)
        self.turn_scale = float(turn_scale)
        self.drift_m_per_cycle = float(drift_m_per_cycle)
        self.tracker = bool(tracker)
        self.tracker_sigma = tuple(float(v) for v in tracker_sigma)
        self.antenna_length_m = float(antenna_length_m)
        self.antenna_angles_rad = tuple(float(a) for a in antenna_angles_rad)
        if not self.antenna_angles_rad:
            raise ValueError("at least one antenna angle is needed")
        self.stiffness_n_per_m = float(stiffness_n_per_m)
        self.stop_depth_m = float(stop_depth_m)
        half_l, half_w = 0.5 * library.body_length_m, 0.5 * library.body_width_m
        self.body = body if body is not None else shapely.box(-half_l, -half_w, half_l, half_w)
        self.gm_body = body is None and resolve_body_model(library) == "gm"
        self._parts: dict[tuple[str, int], Any] = {}
        xmin, ymin, xmax, ymax = true_map.bounds
        pad = 10.0 * max(xmax - xmin, ymax - ymin)
        outside = shapely.box(xmin - pad, ymin - pad, xmax + pad, ymax + pad).difference(shapely.box(xmin, ymin, xmax, ymax))
        self.blocked = shapely.union_all([true_map.obstacles, outside]) if not true_map.obstacles.is_empty else outside
        shapely.prepare(self.blocked)
        self._obstacles_only = true_map.obstacles
        shapely.prepare(self._obstacles_only)
        self.t_s = 0.0
        self.cycles = 0
        self.collisions = 0
        self.collision_poses: list[tuple[float, float, float]] = []
        self.true_poses: list[NDArray[np.float64]] = []  # every sampled true pose, for evaluation
        self.stopped = False
        self.closed = False

    # -- the Robot protocol ---------------------------------------------------
    def execute(self, command: CycleCommand) -> Observation:
        """Run one cycle (module doc) and return what the robot senses."""
        if self.closed:
            raise RuntimeError("the simulated robot is closed")
        self.stopped = False
        c = command
        track, nearest = cycle_track(self.lib, c.a3_deg, c.k1, c.direction, n_min=33)
        sig = nearest.sigma.as_array() if nearest.sigma is not None else np.zeros(3)
        eps = self.rng.normal(0.0, 1.0, 3) * sig * self.noise
        local = true_track(track, self.turn_scale, self.drift_m_per_cycle, eps)
        world = se2.compose(self.pose, local)
        u = np.linspace(0.0, 1.0, world.shape[0])
        stop, touched = self._antenna(world) if c.direction == FORWARD else (None, [])
        n_run = world.shape[0] if stop is None else stop + 1
        run = world[:n_run]
        hits = self._body_hits(nearest, run, u[:n_run])
        if np.any(hits):
            self.collisions += int(np.sum(hits))
            self.collision_poses.extend(se2.pose_tuple(p) for p in run[hits])
        self.true_poses.append(run.copy())
        self.pose = run[-1].copy()
        fraction = 1.0 if stop is None else float(u[stop])
        self.t_s += fraction * self.lib.period_s
        self.cycles += 1
        obs_pose = None
        if self.tracker:
            z = self.pose + self.rng.normal(0.0, 1.0, 3) * np.asarray(self.tracker_sigma)
            z[2] = se2.wrap_angle(z[2])
            obs_pose = se2.pose_tuple(z)
        pac = obs_pose if obs_pose is not None else se2.pose_tuple(self.pose)
        contacts = tuple(Contact(point_body_m=(float(pb[0]), float(pb[1])), force_n=float(force), phase=fraction,
                                 pose_at_contact=pac) for pb, force in touched)
        return Observation(cycle=c.cycle, completed=stop is None, fraction=fraction, pose=obs_pose,
                           pose_sigma=se2.pose_tuple(self.tracker_sigma) if self.tracker else None, contacts=contacts,
                           t_s=self.t_s, true_pose=se2.pose_tuple(self.pose))

    def stop(self) -> None:
        self.stopped = True

    def close(self) -> None:
        self.closed = True

    # -- helpers ------------------------------------------------------------------
    @staticmethod
    def _place(poly: Polygon, poses: NDArray[np.float64]) -> NDArray[Any]:
        xy = np.asarray(poly.exterior.coords)
        return np.asarray(shapely.polygons(se2.apply(poses[:, None, :], xy[None, :, :])))

    def _inside(self, poses: NDArray[np.float64]) -> NDArray[np.bool_]:
        frame = shapely.box(*self.map.bounds)
        return shapely.contains(frame, self._place(self.body, poses))

    def _body_hits(self, prim: Any, poses: NDArray[np.float64], u: NDArray[np.float64]) -> NDArray[np.bool_]:
        """Whether the body at each world pose ``(S, 3)`` (phase fractions ``u``) meets the true world."""
        if not self.gm_body:
            return shapely.intersects(self._obstacles_only, self._place(self.body, poses)) | ~self._inside(poses)
        key = (prim.id, poses.shape[0])
        parts = self._parts.get(key)
        if parts is None:
            parts = gm_body_parts(self.lib, prim, 2.0 * np.pi * u)
            self._parts[key] = parts
        rects, legs, radius = parts
        rects = rects[: poses.shape[0]]
        legs = legs[: poses.shape[0]]
        pr = se2.apply(poses[:, None, None, :], rects)   # (S, N, 4, 2)
        pl = se2.apply(poses[:, None, None, :], legs)    # (S, 2N, 2, 2)
        polys = shapely.polygons(pr)
        lines = shapely.linestrings(pl)
        hit_r = np.asarray(shapely.intersects(self.blocked, polys)).any(axis=1)
        hit_l = np.asarray(shapely.dwithin(self.blocked, lines, radius)).any(axis=1)
        return np.asarray(hit_r | hit_l)

    def antenna_segments(self) -> NDArray[np.float64]:
        """The antennae in the body frame, ``(A, 2, 2)``: head ``(L/2, 0)`` and tip of each (m)."""
        h = 0.5 * self.lib.body_length_m
        a = np.asarray(self.antenna_angles_rad)
        tips = np.stack([h + self.antenna_length_m * np.cos(a), self.antenna_length_m * np.sin(a)], axis=-1)
        heads = np.broadcast_to(np.array([h, 0.0]), tips.shape)
        return np.stack([heads, tips], axis=1)

    def _antenna(self, world: NDArray[np.float64]) -> tuple[int | None, list[tuple[tuple[float, float], float]]]:
        """First sample where an antenna is pushed deeper into an obstacle than at the cycle's start.

        Returns ``(index or None, [(contact point in the body frame, force), ...])``
        with one contact per antenna touching at that sample.
        """
        ants = self.antenna_segments()
        ends = se2.apply(world[:, None, None, :], ants[None, :, :, :])  # (S, A, 2, 2)
        segs = np.asarray(shapely.linestrings(ends))
        touch = np.asarray(shapely.intersects(self.blocked, segs))        # (S, A)
        if not np.any(touch):
            return None, []
        depth = np.zeros(touch.shape)
        first = np.zeros(touch.shape + (2,))
        for i, a in zip(*np.nonzero(touch), strict=True):
            pts = shapely.get_coordinates(shapely.intersection(self.blocked, segs[i, a]))
            if pts.size == 0:
                pts = ends[i, a, 1:2]
            local = se2.apply(se2.inverse(world[i]), pts)
            along = (local - ants[a, 0]) @ (ants[a, 1] - ants[a, 0]) / self.antenna_length_m
            k = int(np.argmin(along))
            first[i, a] = local[k]
            depth[i, a] = max(0.0, self.antenna_length_m - float(along[k]))
        deeper = touch & (depth > depth[0][None, :] + self.stop_depth_m)
        deeper[0] = False
        rows = np.flatnonzero(deeper.any(axis=1))
        if rows.size == 0:
            return None, []
        i = int(rows[0])
        out = [((float(first[i, a, 0]), float(first[i, a, 1])), self.stiffness_n_per_m * float(depth[i, a]))
               for a in np.flatnonzero(touch[i])]
        return i, out
