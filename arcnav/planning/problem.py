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
from collections.abc import Sequence
from dataclasses import dataclass
from functools import cached_property
from typing import Any

import numpy as np
from numpy.typing import NDArray
from shapely.geometry import Polygon

from arcnav import se2
from arcnav.errors import InputError
from arcnav.maps.model import Map
from arcnav.planning.collision_seam import (
    DistanceField,
    ExactChecker,
    SearchChecker,
    cycle_footprint,
    disc_cover,
    pose_footprint,
)
from arcnav.planning.heuristics import CorridorGrid
from arcnav.planning.plan import IndexedLibrary, _resample, cycle_track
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
    steer_change_cost: float = 0.1     # extra cycles per change of A3 by the largest |A3| between cycles
    arc_excess_cost: float = 1.5       # x (chord / straight chord - 1) for cycles that travel farther than straight
    smooth: bool = True                # lattice: post-search smoothing (arcnav.planning.smooth)
    # smoothing work budget (evaluations, arcnav.planning.smooth): max(smooth_evaluations, per expansion x the
    # search's expansions); about what the former 20 ms / 20 % of the search time bought on 2 cores
    smooth_evaluations: int = 48
    smooth_evaluations_per_expansion: float = 0.12
    smooth_time_limit_s: float | None = None  # smoothing safety stop (s; None: half the time limit), reported when it fires
    weight: float = 1.5                # weighted A*: f = g + weight h
    cell_m: float | None = None        # closed-set cell; default half the longest step
    heading_bins: int = 72
    risk_k: float = 0.0
    time_limit_s: float = 5.0
    max_expansions: int = 5_000_000
    approach_cycles: int = 2           # final approach: up to this many cycles of one continuous A3
    fine_expansion_budget: int | None = 3000  # then retry on a coarse lattice (None: fine only)
    pocket_search: bool = True         # lattice, past the fine budget: search backward from the goal too (GoalFlood)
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
        if self.steer_change_cost < 0 or self.turn_cost < 0:
            raise InputError("PlannerOptions", "turn_cost and steer_change_cost must be non-negative")
        if self.heading_bins < 8:
            raise InputError("--heading-bins", f"must be at least 8, got {self.heading_bins}")
        if self.smooth_evaluations < 0 or self.smooth_evaluations_per_expansion < 0:
            raise InputError("PlannerOptions", "smooth_evaluations and smooth_evaluations_per_expansion must be non-negative")
        if self.smooth_time_limit_s is not None and not (self.smooth_time_limit_s > 0):
            raise InputError("PlannerOptions", f"smooth_time_limit_s must be positive, got {self.smooth_time_limit_s}")
        if self.cell_m is not None and not (self.cell_m > 0):
            raise InputError("--cell", f"must be positive, got {self.cell_m}")


def select_successors(lib: PrimitiveLibrary, opts: PlannerOptions) -> tuple[Primitive, ...]:
    """Library primitives the search expands: one ``k1``, A3 on a coarse subset.

    Forward (and backward unless disabled): A3 = 0, the multiples of
    ``a3_step_deg`` and the two extremes of the table.
    """
    if not any(math.isclose(p.k1, opts.k1, abs_tol=1e-9) for p in lib.primitives):
        have = ", ".join(f"{v:g}" for v in lib.k1_values())
        raise InputError("--k1", f"the library has no primitives with k1={opts.k1:g} (it has {have})")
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

    def __init__(self, m: Map, lib: PrimitiveLibrary, opts: PlannerOptions, library_name: str = "",
                 footprint_cache: dict | None = None) -> None:
        self.map = m
        self.lib = lib
        self.index = IndexedLibrary(lib)
        self.opts = opts
        self.library_name = library_name
        self.successors = select_successors(lib, opts)
        self.margin_m = risk_margin_m(lib, self.successors, opts.risk_k)
        self.sigma_available = any(p.sigma is not None for p in self.successors)
        self.displacements = lib.displacements(self.successors)
        self.is_backward = np.array([p.direction == "backward" for p in self.successors])
        a3max = max(1e-9, max(abs(p.a3_deg) for p in self.successors))
        self.a3_max_deg = float(a3max)
        chords = np.hypot(self.displacements[:, 0], self.displacements[:, 1])
        self.costs = np.array([
            (opts.backward_cost if p.direction == "backward" else 1.0) + opts.turn_cost * abs(p.a3_deg) / a3max
            + self.arc_excess(p.a3_deg, p.direction, float(c))
            for p, c in zip(self.successors, chords, strict=True)
        ])
        self.step_m = float(chords.max())
        if self.step_m <= 1e-6:
            raise InputError(library_name or "--library", "the selected primitives do not move the robot")
        self.cell_m = float(opts.cell_m) if opts.cell_m else 0.5 * self.step_m
        radii = [p.radius_m for p in lib.select(opts.k1, None) if p.radius_m is not None]
        self.r_min_m = float(min(radii)) if radii else 1e6
        self._footprint_cache: dict[tuple[float, str, float], tuple[Any, NDArray[np.float64], NDArray[np.float64]]] = {}
        # library footprints depend on the library and margin only: shareable across maps
        self._lib_fp = footprint_cache if footprint_cache is not None else {}

    def arc_excess(self, a3_deg: Any, direction: str, chord_m: Any) -> Any:
        """Extra cost (cycles) of cycles whose chord exceeds the straight cycle's.

        ``arc_excess_cost * max(0, chord / straight chord - 1)``: with it no
        turning cycle costs less per metre than a straight one, whatever the
        library's arc lengths (in the robophysical library a 12 deg cycle
        travels 4 % farther than a straight one, so a cycle-count cost alone
        prefers weaving). The factor above 1 also covers the weighted search's
        ``w h``, which rewards longer steps. Scalar or array ``chord_m``.
        """
        ref = self._straight_chord.get(direction)
        if not ref or self.opts.arc_excess_cost <= 0:
            return 0.0 * np.asarray(chord_m) if np.ndim(chord_m) else 0.0
        return self.opts.arc_excess_cost * np.maximum(0.0, np.asarray(chord_m) / ref - 1.0) if np.ndim(chord_m) \
            else self.opts.arc_excess_cost * max(0.0, float(chord_m) / ref - 1.0)

    @cached_property
    def _straight_chord(self) -> dict[str, float]:
        out = {}
        for d in ("forward", "backward"):
            sel = [p for p in self.successors if p.direction == d]
            if sel:
                p0 = min(sel, key=lambda p: abs(p.a3_deg))
                out[d] = float(math.hypot(p0.displacement[0], p0.displacement[1]))
        return out

    def library_footprint(self, p: Primitive) -> Any:
        """Swept footprint (start frame) of library primitive ``p`` with this context's margin."""
        key = (id(self.lib), p.id, round(self.margin_m, 9))
        fp = self._lib_fp.get(key)
        if fp is None:
            fp = cycle_footprint(self.lib, p, self.margin_m)
            self._lib_fp[key] = fp
        return fp

    # -- collision ------------------------------------------------------------
    @cached_property
    def dfield(self) -> DistanceField:
        return DistanceField.from_map(self.map)

    @cached_property
    def footprints(self) -> list[Any]:
        return [self.library_footprint(p) for p in self.successors]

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
    def fine_tables(self) -> tuple[Any, ...]:
        """Continuous-A3 displacement tables (0.5 deg) of the allowed directions (goal connection)."""
        from arcnav.planning.analytic import FineTable  # noqa: PLC0415

        out = [FineTable.build(self.index, self.opts.k1, "forward", step_deg=0.5)]
        if self.opts.backward and self.index.select(self.opts.k1, "backward"):
            out.append(FineTable.build(self.index, self.opts.k1, "backward", step_deg=0.5))
        return tuple(out)

    @cached_property
    def run_grids(self) -> dict[str, Any]:
        """Two-run window tables of the smoothing pass, per direction (:class:`~arcnav.planning.smooth.RunGrid`)."""
        from arcnav.planning.smooth import build_run_grids  # noqa: PLC0415

        return build_run_grids(self)

    @cached_property
    def exact(self) -> ExactChecker:
        return ExactChecker(self.map)

    def prepare(self) -> None:
        """Build every per-map structure now (so query timings exclude them)."""
        _ = self.checker, self.corridor, self.fine_tables
        if self.opts.smooth:
            _ = self.run_grids


    def _cycle_entry(self, a3_deg: float, k1: float, direction: str) -> tuple[Any, NDArray[np.float64], NDArray[np.float64]]:
        """``(footprint or None, disc centres, disc radii)`` of one cycle at any A3.

        A successor primitive uses its own footprint. Any other A3 (a library
        entry that is not a successor, or a continuous value) uses the nearest
        successor's footprint grown by ``delta``: the largest distance a body
        point moves between that successor's pose track and this cycle's
        track (``|dxy| + R |dtheta|`` per phase, ``R`` the footprint's reach),
        plus 5 mm, plus :attr:`shape_slack_m` per degree of A3 between them
        for the change of the body shape itself. The footprint polygon is built
        lazily (verification); the search uses the grown disc cover.
        """
        key = (round(float(a3_deg), 6), direction, round(float(k1), 6))
        hit = self._footprint_cache.get(key)
        if hit is not None:
            return hit
        cands = [i for i, p in enumerate(self.successors)
                 if p.direction == direction and math.isclose(p.k1, k1, abs_tol=1e-9)]
        if not cands:
            raise ValueError(f"no successor primitives with direction {direction} and k1 {k1}")
        j = min(cands, key=lambda i: abs(self.successors[i].a3_deg - a3_deg))
        sp = self.successors[j]
        ck = self.checker
        a, b = ck.starts[j], (ck.starts[j + 1] if j + 1 < ck.n else len(ck.radii))
        centres = ck.centres[a:b]
        radii = ck.radii[a:b] - self.dfield.slack_m
        if abs(sp.a3_deg - a3_deg) < 1e-6:
            entry = (self.footprints[j], centres, radii)
        else:
            track, _ = cycle_track(self.index, float(a3_deg), float(k1), direction)
            ref = sp.poses
            n = max(len(track), len(ref))
            T = _resample(track, n) if len(track) != n else track
            S = _resample(ref, n) if len(ref) != n else ref
            reach = self._reach(j)
            dev = np.hypot(T[:, 0] - S[:, 0], T[:, 1] - S[:, 1]) + reach * np.abs(se2.angle_diff(T[:, 2], S[:, 2]))
            delta = float(dev.max()) + 0.005 + self.shape_slack_m * abs(sp.a3_deg - a3_deg)
            entry = (("grow", j, delta), centres, radii + delta)
        self._footprint_cache[key] = entry
        return entry

    def _reach(self, j: int) -> float:
        xy = np.asarray(self.footprints[j].exterior.coords)
        return float(np.hypot(xy[:, 0], xy[:, 1]).max())

    def cycle_footprint(self, a3_deg: float, k1: float, direction: str) -> Any:
        """Footprint polygon (start frame) of one cycle at a possibly continuous A3."""
        key = (round(float(a3_deg), 6), direction, round(float(k1), 6))
        fp, c, r = self._cycle_entry(a3_deg, k1, direction)
        if isinstance(fp, tuple):
            _, j, delta = fp
            fp = Polygon(self.footprints[j].buffer(delta + 1e-6, quad_segs=3).exterior)
            self._footprint_cache[key] = (fp, c, r)
        return fp

    @cached_property
    def shape_slack_m(self) -> float:
        """Bound on how much the body shape changes between neighbouring A3 entries (m).

        Per degree of A3 (on top of a constant 5 mm that covers the footprint
        builder's sampling and simplification tolerances): zero for the rigid
        bulk body; 5 mm for the GM body (checked against the GM footprint at
        other A3 values in the tests).
        """
        from arcnav.collision.footprint import resolve_body_model  # noqa: PLC0415

        return 0.0 if resolve_body_model(self.lib) == "bulk" else 0.005

    @cached_property
    def _pose_discs(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        fwd = [p for p in self.successors if p.direction == "forward"]
        pick = {fwd[0].id: fwd[0], fwd[-1].id: fwd[-1]}
        straight = min(fwd, key=lambda p: abs(p.a3_deg))
        pick[straight.id] = straight
        return disc_cover(pose_footprint(self.lib, list(pick.values()), self.margin_m))

    def maybe_free_centres(self, poses: NDArray[np.float64]) -> NDArray[np.bool_]:
        """False where the body centre surely collides (clearance upper bound below the inscribed radius)."""
        P = np.asarray(poses, dtype=float).reshape(-1, 3)
        upper = self.dfield.lower_bound(P[:, :2]) + self.dfield.slack_m + self.dfield.h_m / math.sqrt(2.0)
        return upper >= self.inscribed_radius_m

    def check_pose(self, x: float, y: float, theta: float) -> bool:
        """Conservative check of the (grown) body footprint at one world pose."""
        c, r = self._pose_discs
        P = se2.apply(np.array([x, y, theta]), c)
        return bool(np.all(self.dfield.lower_bound(P) >= r))

    def validate_query(self, q: Query, source: str | None = None) -> None:
        """Raise InputError when the robot's bulk rectangle at the start or goal overlaps an obstacle or the map edge."""
        from shapely.geometry import Polygon as _P  # noqa: PLC0415

        L, W = self.lib.body_length_m, self.lib.body_width_m
        rect = _P([(L / 2, W / 2), (-L / 2, W / 2), (-L / 2, -W / 2), (L / 2, -W / 2)])
        for what, pose in (("start", q.start), ("goal", q.goal)):
            if self.exact.collides(rect, pose):
                raise InputError(source or self.map.source,
                                 f"{what} ({pose[0]:.3f}, {pose[1]:.3f}, {math.degrees(pose[2]):.1f} deg): the robot's body "
                                 f"({L:g} x {W:g} m) overlaps an obstacle or the map edge there")

    def fits_at(self, pose: Sequence[float]) -> bool:
        """Whether at least one successor cycle from ``pose`` is collision-free (conservative check)."""
        return bool(self.checker.check_all(np.asarray(pose, dtype=float)).any())

    def check_poses(self, poses: NDArray[np.float64]) -> NDArray[np.bool_]:
        """Conservative check of the body at world poses ``(N, 3)`` -> free ``(N,)``.

        The body is the instantaneous body (phase envelope) of the straight and
        the two extreme forward successors, for the geometric planners.
        """
        c, r = self._pose_discs
        P = np.asarray(poses, dtype=float).reshape(-1, 3)
        cs, sn = np.cos(P[:, 2])[:, None], np.sin(P[:, 2])[:, None]
        X = P[:, 0:1] + cs * c[None, :, 0] - sn * c[None, :, 1]
        Y = P[:, 1:2] + sn * c[None, :, 0] + cs * c[None, :, 1]
        d = self.dfield.lower_bound(np.stack([X, Y], axis=-1))
        return np.all(d >= r[None, :], axis=1)

    def check_cycle(self, pose: Sequence[float], a3_deg: float, k1: float, direction: str) -> bool:
        """Conservative check of one cycle (any A3) started at world ``pose``."""
        _, c, r = self._cycle_entry(a3_deg, k1, direction)
        P = se2.apply(np.asarray(pose, dtype=float), c)
        return bool(np.all(self.dfield.lower_bound(P) >= r))

    def check_cycles(self, poses: NDArray[np.float64], controls: Sequence[tuple[float, float, str]]) -> bool:
        """Whether every cycle ``controls[i]`` started at world ``poses[i]`` passes :meth:`check_cycle`.

        The same test as calling :meth:`check_cycle` per cycle, with one
        distance-field look-up for all the discs of all the cycles.
        """
        n = len(controls)
        if n == 0:
            return True
        entries = [self._cycle_entry(c[0], c[1], c[2]) for c in controls]
        counts = np.array([len(e[2]) for e in entries])
        c = np.concatenate([e[1] for e in entries], axis=0)
        r = np.concatenate([e[2] for e in entries])
        P = np.repeat(np.asarray(poses, dtype=float)[:n], counts, axis=0)
        cs, sn = np.cos(P[:, 2]), np.sin(P[:, 2])
        xy = np.stack([P[:, 0] + cs * c[:, 0] - sn * c[:, 1], P[:, 1] + sn * c[:, 0] + cs * c[:, 1]], axis=-1)
        return bool(np.all(self.dfield.lower_bound(xy) >= r))
