"""A planning query and everything the planners share for one map and library.

* :class:`Query` -- start, goal, goal tolerance (m, rad); :attr:`Query.region`
  is its :class:`~arcnav.planning.goal.GoalRegion`.
* :class:`PlannerOptions` -- the search's knobs (successor subset, costs,
  discretisation, weight, risk K, time limit); degrees only in the A3 step.
* :class:`Successors` -- the library primitives the search expands, their
  displacements and the lattice's step.
* :class:`PlanningContext` -- built once per (map, library, options), reused
  across queries on the same map (the benchmark, the executor). It holds the
  named parts the search and the smoothing pass take: the successors, the
  :class:`~arcnav.planning.costs.CostModel`, the conservative
  :class:`~arcnav.collision.search.CycleChecker`, the corridor grid of the
  2-D heuristic, the goal-connection tables
  (:class:`~arcnav.planning.analytic.FineTable`), the smoothing's run grids
  and the exact (python-fcl) world, each built when first used
  (:meth:`PlanningContext.prepare` builds them all).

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
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, fields
from functools import cached_property
from types import MappingProxyType
from typing import Any

import numpy as np
from numpy.typing import NDArray
from shapely.geometry import Polygon

from arcnav import se2
from arcnav.arrays import readonly
from arcnav.cache import DiskCache
from arcnav.collision.fcl_world import FclWorld
from arcnav.collision.footprint import resolve_body_model
from arcnav.collision.search import CycleChecker, DistanceField, cycle_footprint, disc_covers, pose_disc_cover
from arcnav.errors import InputError
from arcnav.maps.model import Map
from arcnav.planning.analytic import FineTable
from arcnav.planning.costs import CostModel
from arcnav.planning.goal import DEFAULT_TOL_THETA_RAD, DEFAULT_TOL_XY_M, GoalRegion
from arcnav.planning.heuristics import CorridorGrid
from arcnav.planning.motion_table import MotionTable, window_half_m
from arcnav.planning.options import SEARCH_ONLY_FIELDS, PlannerOptions
from arcnav.planning.prep import Prep, prepared, shared_footprints
from arcnav.planning.smooth import RunGrid
from arcnav.primitives.control import BACKWARD, FORWARD, Control, Direction
from arcnav.primitives.interpolation import LibraryIndex
from arcnav.primitives.library import Primitive, PrimitiveLibrary
from arcnav.se2 import PoseLike

log = logging.getLogger(__name__)

__all__ = ["Query", "PlannerOptions", "Successors", "PlanningContext", "risk_margin_m", "select_successors",
           "SEARCH_ONLY_FIELDS"]


@dataclass(frozen=True)
class Query:
    """Start and goal ``[x, y, theta]`` (m, rad) and the goal tolerance (default 0.25 m and 0.25 rad: a goal
    pose means a pose; ``tol_theta_rad = pi`` for any heading, :mod:`arcnav.goal_tolerance`)."""

    start: tuple[float, float, float]
    goal: tuple[float, float, float]
    tol_xy_m: float = DEFAULT_TOL_XY_M
    tol_theta_rad: float = DEFAULT_TOL_THETA_RAD

    def __post_init__(self) -> None:
        s = tuple(float(v) for v in self.start)
        g = tuple(float(v) for v in self.goal)
        if len(s) != 3 or len(g) != 3 or not all(math.isfinite(v) for v in s + g):
            raise ValueError("start and goal must be finite [x, y, theta]")
        object.__setattr__(self, "start", (s[0], s[1], float(se2.wrap_angle(s[2]))))
        object.__setattr__(self, "goal", (g[0], g[1], float(se2.wrap_angle(g[2]))))
        if not (self.tol_xy_m > 0 and self.tol_theta_rad > 0):
            raise ValueError("goal tolerances must be positive")

    @cached_property
    def region(self) -> GoalRegion:
        """The goal region (the goal and the tolerances)."""
        return GoalRegion(self.goal, self.tol_xy_m, self.tol_theta_rad)


def select_successors(lib: PrimitiveLibrary, opts: PlannerOptions, library_name: str = "") -> tuple[Primitive, ...]:
    """Library primitives the search expands: one ``k1``, A3 on a coarse subset.

    Forward (and backward unless disabled): A3 = 0, the multiples of
    ``a3_step_deg`` and the two extremes of the table.
    """
    if not any(math.isclose(p.k1, opts.k1, abs_tol=1e-9) for p in lib.primitives):
        have = ", ".join(f"{v:g}" for v in lib.k1_values())
        raise InputError(library_name or "library", f"has no primitives with k1={opts.k1:g} (it has {have})")
    out: list[Primitive] = []
    dirs = [FORWARD] + ([BACKWARD] if opts.backward else [])
    for d in dirs:
        sel = lib.select(opts.k1, d)
        if not sel:
            if d is FORWARD:
                raise InputError(library_name or "library", f"has no forward primitives with k1={opts.k1:g}")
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


@dataclass(frozen=True)
class Successors:
    """The search's successor primitives (:func:`select_successors`) and what the lattice derives from them.

    ``displacements (n, 3)`` and ``is_backward (n,)`` per primitive (read-only);
    ``step_m`` the longest one-cycle chord; ``r_min_m`` the library's smallest
    turning radius at the options' ``k1`` (the Reeds-Shepp/Dubins radius).
    """

    primitives: tuple[Primitive, ...]
    displacements: NDArray[np.float64]
    is_backward: NDArray[np.bool_]
    step_m: float
    r_min_m: float

    @classmethod
    def select(cls, lib: PrimitiveLibrary, opts: PlannerOptions, library_name: str = "") -> Successors:
        prims = select_successors(lib, opts, library_name)
        disp = readonly(lib.displacements(prims))
        step_m = float(np.hypot(disp[:, 0], disp[:, 1]).max())
        if step_m <= 1e-6:
            raise InputError(library_name or "library", "the selected primitives do not move the robot")
        radii = [p.radius_m for p in lib.select(opts.k1, None) if p.radius_m is not None]
        return cls(prims, disp, readonly([p.direction == BACKWARD for p in prims], dtype=bool), step_m,
                   float(min(radii)) if radii else 1e6)

    def __len__(self) -> int:
        return len(self.primitives)

    def control(self, i: int) -> Control:
        p = self.primitives[i]
        return Control(p.a3_deg, p.k1, p.direction)


class PlanningContext:
    """Everything reusable for one (map, library, options): the named parts (module doc)."""

    def __init__(self, m: Map, lib: PrimitiveLibrary, opts: PlannerOptions, library_name: str = "",
                 footprint_cache: dict[tuple[int, str, float], Polygon] | None = None, disk_cache: DiskCache | None = None,
                 prep: Prep | None = None, cache_map_fields: bool = True) -> None:
        self.map = m
        self.lib = lib
        self.index = LibraryIndex(lib)
        self.opts = opts
        self.library_name = library_name
        self.successors = Successors.select(lib, opts, library_name)
        self.margin_m = risk_margin_m(lib, self.successors.primitives, opts.risk_k)
        self.sigma_available = any(p.sigma is not None for p in self.successors.primitives)
        self.cell_m = float(opts.cell_m) if opts.cell_m else 0.5 * self.successors.step_m
        # library footprints depend on the library and margin only: shareable across maps
        self._lib_fp = footprint_cache if footprint_cache is not None else {}
        self.disk_cache = disk_cache
        self.cache_map_fields = bool(cache_map_fields)   # the map's distance field on disk too (a map file)
        if prep is not None:
            self.__dict__["prep"] = prep

    def with_options(self, opts: PlannerOptions) -> PlanningContext:
        """This context with ``opts``, sharing every prepared part, when ``opts`` differs from this
        context's options only in :data:`SEARCH_ONLY_FIELDS` (limits and budgets of the search); raises
        ``ValueError`` otherwise (the prepared parts would be wrong: build a new context)."""
        changed = [f.name for f in fields(PlannerOptions) if getattr(opts, f.name) != getattr(self.opts, f.name)]
        bad = [f for f in changed if f not in SEARCH_ONLY_FIELDS]
        if bad:
            raise ValueError(f"options {', '.join(bad)} change prepared parts: build a new context")
        twin = object.__new__(PlanningContext)
        twin.__dict__.update(self.__dict__)
        twin.opts = opts
        twin.cell_m = float(opts.cell_m) if opts.cell_m else 0.5 * self.successors.step_m
        return twin

    def library_footprint(self, p: Primitive) -> Polygon:
        """Swept footprint (start frame) of library primitive ``p`` with this context's margin."""
        key = (id(self.lib), p.id, round(self.margin_m, 9))
        fp = self._lib_fp.get(key)
        if fp is None:
            fp = cycle_footprint(self.lib, p, self.margin_m)
            self._lib_fp[key] = fp
        return fp

    # -- the parts ----------------------------------------------------------------------
    @cached_property
    def prep(self) -> Prep:
        """The map-independent parts (footprints, disc covers, run grids), from the disk cache when given."""
        return prepared(self.lib, [p.id for p in self.successors.primitives], self.opts, self._build_prep,
                        self.disk_cache)

    def _build_prep(self) -> Prep:
        fps = shared_footprints(self.lib, self.successors.primitives, self.margin_m, self.library_footprint,
                                self.disk_cache)
        centres, radii, owner = disc_covers(fps, self.opts.disc_spacing_m)
        pc, pr = pose_disc_cover(self.index, self.successors.primitives, self.margin_m, self.opts.disc_spacing_m)
        ends: dict[str, dict[int, NDArray[np.float64]]] = {}
        cost: dict[str, dict[int, NDArray[np.float64]]] = {}
        if self.opts.smooth:
            for d, t in self.fine_tables.items():
                g = RunGrid.build(self.costs, t)
                ends[str(d)], cost[str(d)] = dict(g.ends), dict(g.cost)
        return Prep(fps, readonly(centres), readonly(radii), readonly(owner, dtype=np.int64), readonly(pc),
                    readonly(pr), MappingProxyType(ends), MappingProxyType(cost))

    @cached_property
    def dfield(self) -> DistanceField:
        cache = self.disk_cache if self.cache_map_fields else None
        return DistanceField.from_map(self.map, max_h_m=self.opts.field_resolution_m, disk_cache=cache)

    @cached_property
    def cycles(self) -> CycleChecker:
        """The conservative checker of cycles (successors and any continuous A3)."""
        prep = self.prep
        return CycleChecker(self.index, self.dfield, self.successors.primitives, list(prep.footprints),
                            self.margin_m, self.shape_slack_m, spacing_m=self.opts.disc_spacing_m,
                            discs=(prep.disc_centres, prep.disc_radii, prep.disc_owner),
                            pose_discs=(prep.pose_centres, prep.pose_radii))

    @cached_property
    def shape_slack_m(self) -> float:
        """Bound on how much the body shape changes between neighbouring A3 entries (m per degree).

        On top of a constant 5 mm that covers the footprint builder's sampling
        and simplification tolerances: zero for the rigid bulk body; 5 mm for
        the GM body (checked against the GM footprint at other A3 values in the tests).
        """
        return 0.0 if resolve_body_model(self.lib) == "bulk" else 0.005

    @cached_property
    def core_discs(self) -> dict[str, Any]:
        """The compiled core's view of the search checker (:func:`arcnav.planning.core.discs_spec`)."""
        from arcnav.planning.core import discs_spec  # noqa: PLC0415

        return discs_spec(self.cycles.batch)

    @cached_property
    def motion_table(self) -> MotionTable:
        """The motion-model heuristic's table (:mod:`arcnav.planning.motion_table`), from the disk cache when given.

        It depends on the successors and the cost weights only (cells of half the longest step, 72 heading
        bins, a window of :func:`~arcnav.planning.motion_table.window_half_m`), so every map shares it.
        """
        succ = self.successors
        t0 = time.perf_counter()
        table = MotionTable.build(succ.displacements, self.costs.successor_costs, succ.is_backward,
                                  self.costs.direction_change_cost, 0.5 * succ.step_m,
                                  window_half_m(succ.r_min_m, succ.step_m), 72, self.disk_cache)
        log.debug("motion table %d x %d x %d in %.2f s", table.n, table.n, table.bins, time.perf_counter() - t0)
        return table

    @cached_property
    def corridor(self) -> CorridorGrid:
        return CorridorGrid.build(self.dfield, self.map.resolution_m, self.cycles.inscribed_radius_m)

    @cached_property
    def metres_per_cost_m(self) -> float:
        """Metres of travel per cycle of cost at best: the successors' greatest chord / cost (a turning cycle that
        travels farther costs more, the arc excess, so the least cost per metre, not the longest step, bounds the
        cost of covering a distance: in the GM-built library a 20 deg cycle's chord is 1.46 x the straight one's
        and costs 1.83 cycles). The corridor heuristic's metres -> cycles."""
        succ = self.successors
        chords = np.hypot(succ.displacements[:, 0], succ.displacements[:, 1])
        return float(np.max(chords / self.costs.successor_costs))

    @cached_property
    def fine_tables(self) -> Mapping[Direction, FineTable]:
        """Continuous-A3 displacement tables (0.5 deg) of the allowed directions (goal connection), forward first."""
        out = {FORWARD: FineTable.build(self.index, self.opts.k1, FORWARD, step_deg=0.5)}
        if self.opts.backward and self.index.select(self.opts.k1, BACKWARD):
            out[BACKWARD] = FineTable.build(self.index, self.opts.k1, BACKWARD, step_deg=0.5)
        return MappingProxyType(out)

    @cached_property
    def costs(self) -> CostModel:
        return CostModel.build(self.opts, self.successors.primitives, self.fine_tables)

    @cached_property
    def run_grids(self) -> Mapping[Direction, RunGrid]:
        """Two-run window tables of the smoothing pass, per direction (:class:`~arcnav.planning.smooth.RunGrid`)."""
        prep = self.prep
        out = {}
        for d, t in self.fine_tables.items():
            if str(d) in prep.run_ends:
                out[d] = RunGrid.from_arrays(t, prep.run_ends[str(d)], prep.run_costs[str(d)])
            else:
                out[d] = RunGrid.build(self.costs, t)
        return MappingProxyType(out)

    @cached_property
    def exact(self) -> FclWorld:
        """Exact checks and clearance (python-fcl) against the map and its edge."""
        return FclWorld(self.map)

    def prepare(self) -> None:
        """Build every per-map structure now (so query timings exclude them)."""
        _ = self.cycles, self.corridor, self.fine_tables, self.costs
        if self.opts.motion_heuristic:
            _ = self.motion_table
        if self.opts.search_core == "compiled":
            _ = self.core_discs
        if self.opts.smooth:
            _ = self.run_grids

    @cached_property
    def _bulk_rect(self) -> Polygon:
        """The robot's bulk rectangle in its own frame (the start and goal check's)."""
        L, W = self.lib.body_length_m, self.lib.body_width_m
        return Polygon([(L / 2, W / 2), (-L / 2, W / 2), (-L / 2, -W / 2), (L / 2, -W / 2)])

    def validate_query(self, q: Query, source: str | None = None) -> None:
        """Raise InputError when the robot's bulk rectangle at the start or goal overlaps an obstacle or the map edge."""
        L, W = self.lib.body_length_m, self.lib.body_width_m
        for what, pose in (("start", q.start), ("goal", q.goal)):
            if self.exact.collides(self._bulk_rect, pose):
                raise InputError(source or self.map.source,
                                 f"{what} ({pose[0]:.3f}, {pose[1]:.3f}, {math.degrees(pose[2]):.1f} deg): the robot's body "
                                 f"({L:g} x {W:g} m) overlaps an obstacle or the map edge there")

    def fits_at(self, pose: PoseLike) -> bool:
        """Whether at least one successor cycle from ``pose`` is collision-free (conservative check)."""
        return self.cycles.fits_at(pose)
