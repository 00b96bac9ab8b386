"""A planning query and everything the planners share for one map and library.

* :class:`Query` -- start, goal, goal tolerance (m, rad).
* :class:`PlannerOptions` -- the search's knobs (successor subset, costs,
  discretisation, weight, risk K, time limit); degrees only in the A3 step.
* :class:`PlanningContext` -- built once per (map, library, options): the
  successor primitives, the risk margin, the swept footprints, the fast
  conservative checker, the corridor grid for the 2-D heuristic, the exact
  (python-fcl) checker. Reused across queries on the same map (the benchmark).

Risk margin: the library's one-cycle sigma (start body frame) gives a
position deviation ``sqrt(sigma_dx^2 + sigma_dy^2)`` plus the sweep of the body
ends under a heading deviation, ``sigma_dtheta * body_length / 2``; with
``--risk K`` every footprint is grown by ``K`` times the largest of these over
the successor primitives. The executor corrects every cycle, so one cycle's
deviation (not an accumulated one) is what the plan must leave room for.
"""
from __future__ import annotations

import logging
import math
from dataclasses import dataclass, field
from functools import cached_property
from typing import Any, Sequence

import numpy as np
from numpy.typing import NDArray

from arcnav import se2
from arcnav.errors import InputError
from arcnav.maps.model import Map
from arcnav.planning.collision_seam import (
    DistanceField, ExactChecker, SearchChecker, cycle_footprint, disc_cover,
)
from arcnav.planning.heuristics import CorridorGrid
from arcnav.planning.plan import cycle_track
from arcnav.primitives.library import Primitive, PrimitiveLibrary

log = logging.getLogger(__name__)

__all__ = ["Query", "PlannerOptions", "PlanningContext", "risk_margin_m", "select_successors"]


@dataclass(frozen=True)
class Query:
    """Start and goal ``[x, y, theta]`` (m, rad) and the goal tolerance."""

    start: tuple[float, float, float]
    goal: tuple[float, float, float]
    tol_xy_m: float = 0.25
    tol_theta_rad: float = math.pi

    def __post_init__(self) -> None:
        s = tuple(float(v) for v in self.start)
        g = tuple(float(v) for v in self.goal)
        if len(s) != 3 or len(g) != 3 or not all(math.isfinite(v) for v in s + g):
            raise ValueError("start and goal must be finite [x, y, theta]")
        object.__setattr__(self, "start", (s[0], s[1], float(se2.wrap_angle(s[2]))))
        object.__setattr__(self, "goal", (g[0], g[1], float(se2.wrap_angle(g[2]))))
        if not (self.tol_xy_m > 0 and self.tol_theta_rad > 0):
            raise ValueError("goal tolerances must be positive")


@dataclass(frozen=True)
class PlannerOptions:
    """Knobs of the planners (defaults are the shipped configuration)."""

    k1: float = 0.0
    a3_step_deg: float = 4.0           # successor A3 values: 0, every a3_step_deg, and the extremes
    backward: bool = True
    backward_cost: float = 1.5         # cycles charged per backward cycle
    direction_change_cost: float = 3.0  # cycles charged per forward/backward switch
    turn_cost: float = 0.05            # extra cycles at the largest |A3|, linear in |A3|
    weight: float = 1.5                # weighted A*: f = g + weight h
    cell_m: float | None = None        # closed-set cell; default half the longest step
    heading_bins: int = 72
    risk_k: float = 0.0
    time_limit_s: float = 5.0
    max_expansions: int = 5_000_000
    approach_cycles: int = 2           # final approach: up to this many cycles of one continuous A3
    seed: int = 0

    def __post_init__(self) -> None:
        if not (self.a3_step_deg > 0):
            raise InputError("--a3-step", f"must be positive, got {self.a3_step_deg}")
        if not (self.weight >= 1.0):
            raise InputError("--weight", f"must be at least 1, got {self.weight}")
        if self.risk_k < 0:
            raise InputError("--risk", f"must be non-negative, got {self.risk_k}")
        if not (self.time_limit_s > 0):
            raise InputError("--time-limit", f"must be positive, got {self.time_limit_s}")
        if self.heading_bins < 8:
            raise InputError("--heading-bins", f"must be at least 8, got {self.heading_bins}")
        if self.cell_m is not None and not (self.cell_m > 0):
            raise InputError("--cell", f"must be positive, got {self.cell_m}")


def select_successors(lib: PrimitiveLibrary, opts: PlannerOptions) -> tuple[Primitive, ...]:
    """Library primitives the search expands: one ``k1``, A3 on a coarse subset.

    Forward (and backward unless disabled): A3 = 0, the multiples of
    ``a3_step_deg`` and the two extremes of the table.
    """
    if not any(math.isclose(p.k1, opts.k1, abs_tol=1e-9) for p in lib.primitives):
        raise InputError("--k1", f"the library has no primitives with k1={opts.k1:g} (it has {', '.join(f'{v:g}' for v in lib.k1_values())})")
    out: list[Primitive] = []
    dirs = ["forward"] + (["backward"] if opts.backward else [])
    for d in dirs:
        sel = lib.select(opts.k1, d)
        if not sel:
            if d == "forward":
                raise InputError("--library", f"the library has no forward primitives with k1={opts.k1:g}")
            continue
        a3s = np.array([p.a3_deg for p in sel])
        keep = set()
        keep.add(int(np.argmin(np.abs(a3s))))
        keep.add(0)
        keep.add(len(sel) - 1)
        for i, a in enumerate(a3s):
            q = a / opts.a3_step_deg
            if abs(q - round(q)) < 1e-6:
                keep.add(i)
        out.extend(sel[i] for i in sorted(keep))
    return tuple(out)


def risk_margin_m(lib: PrimitiveLibrary, prims: Sequence[Primitive], risk_k: float) -> float:
    """Clearance margin (m) for ``risk_k`` sigma of one cycle's deviation (module doc)."""
    if risk_k <= 0:
        return 0.0
    half = 0.5 * lib.body_length_m
    worst = 0.0
    for p in prims:
        if p.sigma is None:
            continue
        dev = math.hypot(p.sigma.dx_m, p.sigma.dy_m) + p.sigma.dtheta_rad * half
        worst = max(worst, dev)
    return float(risk_k) * worst


class PlanningContext:
    """Everything reusable for one (map, library, options); see the module doc."""

    def __init__(self, m: Map, lib: PrimitiveLibrary, opts: PlannerOptions, library_name: str = "") -> None:
        self.map = m
        self.lib = lib
        self.opts = opts
        self.library_name = library_name
        self.successors = select_successors(lib, opts)
        self.margin_m = risk_margin_m(lib, self.successors, opts.risk_k)
        self.sigma_available = any(p.sigma is not None for p in self.successors)
        self.displacements = lib.displacements(self.successors)
        self.is_backward = np.array([p.direction == "backward" for p in self.successors])
        a3max = max(1e-9, max(abs(p.a3_deg) for p in self.successors))
        self.costs = np.array([
            (opts.backward_cost if p.direction == "backward" else 1.0) + opts.turn_cost * abs(p.a3_deg) / a3max
            for p in self.successors
        ])
        chords = np.hypot(self.displacements[:, 0], self.displacements[:, 1])
        self.step_m = float(chords.max())
        if self.step_m <= 1e-6:
            raise InputError(library_name or "--library", "the selected primitives do not move the robot")
        self.cell_m = float(opts.cell_m) if opts.cell_m else 0.5 * self.step_m
        radii = [p.radius_m for p in lib.select(opts.k1, None) if p.radius_m is not None]
        self.r_min_m = float(min(radii)) if radii else 1e6
        self._footprint_cache: dict[tuple[float, str], tuple[Any, NDArray[np.float64], NDArray[np.float64]]] = {}

    # -- collision ------------------------------------------------------------
    @cached_property
    def dfield(self) -> DistanceField:
        return DistanceField.from_map(self.map)

    @cached_property
    def footprints(self) -> list[Any]:
        return [cycle_footprint(self.lib, p.poses, self.margin_m, primitive=p) for p in self.successors]

    @cached_property
    def checker(self) -> SearchChecker:
        return SearchChecker(self.dfield, self.footprints)

    @cached_property
    def inscribed_radius_m(self) -> float:
        """Radius of the largest disc about the body centre inside every footprint (m)."""
        from shapely.geometry import Point  # noqa: PLC0415

        r = math.inf
        for fp in self.footprints:
            r = min(r, float(fp.exterior.distance(Point(0.0, 0.0))))
        return r

    @cached_property
    def corridor(self) -> CorridorGrid:
        return CorridorGrid.build(self.dfield, self.map.resolution_m, self.inscribed_radius_m)

    @cached_property
    def exact(self) -> ExactChecker:
        return ExactChecker(self.map)

    def prepare(self) -> None:
        """Build every per-map structure now (so query timings exclude them)."""
        _ = self.checker, self.corridor

    def cycle_footprint(self, a3_deg: float, k1: float, direction: str) -> Any:
        """Footprint polygon (start frame) of one cycle at a possibly continuous A3."""
        return self._cycle_entry(a3_deg, k1, direction)[0]

    def _cycle_entry(self, a3_deg: float, k1: float, direction: str) -> tuple[Any, NDArray[np.float64], NDArray[np.float64]]:
        key = (round(float(a3_deg), 6), direction, round(float(k1), 6))
        hit = self._footprint_cache.get(key)
        if hit is not None:
            return hit
        for p, fp in zip(self.successors, self.footprints):
            if p.direction == direction and abs(p.a3_deg - a3_deg) < 1e-6 and math.isclose(p.k1, k1, abs_tol=1e-9):
                track, prim = p.poses, p
                break
        else:
            fp = None
            track, prim = cycle_track(self.lib, a3_deg, k1, direction)
            if abs(prim.a3_deg - a3_deg) >= 1e-6:
                prim = None
        if fp is None:
            fp = cycle_footprint(self.lib, track, self.margin_m, primitive=prim)
        c, r = disc_cover(fp)
        entry = (fp, c, r)
        self._footprint_cache[key] = entry
        return entry

    @cached_property
    def _pose_discs(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        fp = cycle_footprint(self.lib, np.zeros((2, 3)), self.margin_m)
        return disc_cover(fp)

    def check_pose(self, x: float, y: float, theta: float) -> bool:
        """Conservative check of the (grown) body footprint at one world pose."""
        c, r = self._pose_discs
        P = se2.apply(np.array([x, y, theta]), c)
        return bool(np.all(self.dfield.lower_bound(P) >= r))

    def check_cycle(self, pose: Sequence[float], a3_deg: float, k1: float, direction: str) -> bool:
        """Conservative check of one cycle (any A3) started at world ``pose``."""
        _, c, r = self._cycle_entry(a3_deg, k1, direction)
        P = se2.apply(np.asarray(pose, dtype=float), c)
        return bool(np.all(self.dfield.lower_bound(P) >= r))
