"""A planner that keeps what it prepared: the library once, each map once, then only searches.

For a robot or a GUI that asks for many plans (and for the executor, which
replans on maps that grow contact discs), preparing per call wastes most of
the time: :class:`Planner` holds the library, the map-independent preparation
per planner options (:class:`~arcnav.planning.prep.Prep`: swept footprints, disc
covers, run grids; optionally from a :class:`~arcnav.cache.DiskCache`) and
the planning contexts of the last few maps (distance field, corridor grid,
exact world), so a plan request costs only the search::

    from arcnav.maps import load_map
    from arcnav.planning.service import Planner
    from arcnav.primitives.library import default_library_path, load_library

    planner = Planner(load_library(default_library_path()))
    m = load_map("maps/wall_corner.yaml")
    plan = planner.plan(m, PlanRequest.of((2.0, 3.0, 0.0), (11.0, 9.0, 0.0), tol_xy_m=0.4))

:meth:`Planner.plan` with a :class:`PlanRequest` is the one way the front ends plan (``arcnav plan``,
``serve``, the ROS nodes, ``eval``, the executor's replans): the request carries the query, the planner,
its options and its own seed, so no front end seeds OMPL for the process.

``arcnav serve MAP`` (:mod:`arcnav.cli.serve_cmd`) puts one in front of
JSON lines on stdin/stdout; the executor's :class:`~arcnav.execution.step.ExecEnv`
plans through one.
"""
from __future__ import annotations

import functools
import logging
import math
import threading
import time
from collections import OrderedDict
from collections.abc import Hashable, Mapping, Sequence
from dataclasses import dataclass, replace
from types import MappingProxyType
from typing import Any

from arcnav.cache import DiskCache
from arcnav.errors import InputError
from arcnav.goal_tolerance import DEFAULT_TOL_THETA_RAD, DEFAULT_TOL_XY_M, tolerance_from_mapping
from arcnav.maps.model import Map
from arcnav.planning.plan import Plan
from arcnav.planning.prep import PREP_OPTION_FIELDS, Prep
from arcnav.planning.problem import SEARCH_ONLY_FIELDS, PlannerOptions, PlanningContext, Query
from arcnav.primitives.library import PrimitiveLibrary
from arcnav.se2 import PoseLike
from arcnav.settings import changes_from_mapping, front_end_names

__all__ = ["Planner", "PlanRequest", "handle_request", "SERVE_FORMAT", "SERVE_VERSION"]

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class PlanRequest:
    """One plan request: the query, the planner, the options, the seed and how the plan is named.

    ``options`` are the request's own (``None``: the :class:`Planner`'s); ``seed`` seeds this request's
    sampling (OMPL) planners and nothing else (the lattice is deterministic); ``map_name`` names the map
    in the plan and in errors; ``record_tree`` keeps the lattice's search tree (for Rerun);
    ``check_poses`` checks start and goal against the map first (:func:`arcnav.maps.validate_scenario`:
    inside it, not in an obstacle), as every front end does.
    """

    query: Query
    planner: str = "lattice"
    options: PlannerOptions | None = None
    seed: int = 0
    map_name: str = ""
    record_tree: bool = False
    check_poses: bool = True

    def __post_init__(self) -> None:
        if isinstance(self.seed, bool) or not isinstance(self.seed, int) or not 0 <= self.seed < 2**63:
            raise InputError("seed", f"must be an integer in 0 .. 2^63-1, got {self.seed!r}")

    @classmethod
    def of(cls, start: PoseLike, goal: PoseLike, tol_xy_m: float = DEFAULT_TOL_XY_M,
           tol_theta_rad: float = DEFAULT_TOL_THETA_RAD, **kw: Any) -> PlanRequest:
        """A request from poses ``[x_m, y_m, theta_rad]`` and a tolerance (``tol_theta_rad >= pi``: any heading)."""
        return cls(Query(_pose(start), _pose(goal), float(tol_xy_m), min(float(tol_theta_rad), math.pi)), **kw)


@functools.lru_cache(maxsize=1)
def _search_defaults() -> Mapping[str, Any]:
    """The default of each search-only option (the key of a prepared context leaves them out)."""
    d = PlannerOptions()
    return MappingProxyType({f: getattr(d, f) for f in SEARCH_ONLY_FIELDS})


class Planner:
    """Plans on any map with one library, preparing each (map, options) once (module doc).

    Parameters
    ----------
    library : PrimitiveLibrary
    options : PlannerOptions, optional
        The default options; :meth:`plan` and :meth:`context` accept others.
    library_name : str
        Named in errors and in the plans.
    disk_cache : DiskCache, optional
        Where the map-independent preparation is kept between processes.
    max_contexts : int
        How many map contexts are kept (least recently used first out).
    cache_map_fields : bool
        Keep each map's distance field in ``disk_cache`` too (keyed by the map's content): right
        for map files planned on again and again, wrong for maps made on the fly (the executor's
        maps with contact discs), which would fill the cache with entries never read again.
    footprint_cache : dict, optional
        The library's swept footprints (they depend on the library and the margin only), to share
        with other services of the same library (``arcnav.ros``: the planner and executor nodes of
        one process); default: this service's own.
    """

    def __init__(self, library: PrimitiveLibrary, options: PlannerOptions | None = None, library_name: str = "",
                 disk_cache: DiskCache | None = None, max_contexts: int = 4, cache_map_fields: bool = True,
                 footprint_cache: dict[Any, Any] | None = None) -> None:
        self.library = library
        self.options = options or PlannerOptions()
        self.library_name = library_name
        self.disk_cache = disk_cache
        self.max_contexts = max(1, int(max_contexts))
        self.cache_map_fields = bool(cache_map_fields)
        self._footprints: dict[Any, Any] = footprint_cache if footprint_cache is not None else {}
        self._preps: dict[tuple[Any, ...], Prep] = {}   # by the options the preparation depends on
        self._contexts: OrderedDict[tuple[Hashable, PlannerOptions], PlanningContext] = OrderedDict()
        self._maps: dict[Hashable, Map] = {}   # keeps a map alive while its key (its id) is in use
        self.contexts_built = 0
        self._lock = threading.Lock()   # the caches above: a Planner serves threads (arcnav serve --socket)
        self._building: dict[tuple[Hashable, PlannerOptions], threading.Lock] = {}

    def context(self, m: Map, options: PlannerOptions | None = None, key: Hashable | None = None) -> PlanningContext:
        """The prepared planning context of ``m`` (built on first use, then reused).

        ``key`` names the map for the cache (default: the map object itself, by identity). Options
        that differ only in :data:`~arcnav.planning.problem.SEARCH_ONLY_FIELDS` share one prepared context.
        """
        opts = options or self.options
        mk: Hashable = ("id", id(m)) if key is None else key
        base = replace(opts, **_search_defaults())
        ck = (mk, base)
        with self._lock:
            ctx = self._cached(ck)
            if ctx is not None:
                return ctx if ctx.opts == opts else ctx.with_options(opts)
            building = self._building.setdefault(ck, threading.Lock())
        with building:   # one thread builds a context; others asking for the same one wait for it
            with self._lock:
                ctx = self._cached(ck)
                pk = tuple(getattr(opts, f) for f in PREP_OPTION_FIELDS)
                prep = self._preps.get(pk)
            if ctx is None:
                ctx = PlanningContext(m, self.library, base, self.library_name, footprint_cache=self._footprints,
                                      disk_cache=self.disk_cache, prep=prep, cache_map_fields=self.cache_map_fields)
                ctx.prepare()
                with self._lock:
                    self._preps[pk] = ctx.prep
                    self.contexts_built += 1
                    self._contexts[ck] = ctx
                    self._maps[mk] = m
                    while len(self._contexts) > self.max_contexts:
                        (old_mk, _), _ = self._contexts.popitem(last=False)
                        if not any(k[0] == old_mk for k in self._contexts):
                            self._maps.pop(old_mk, None)
                    self._building.pop(ck, None)
        return ctx if ctx.opts == opts else ctx.with_options(opts)

    def _cached(self, ck: tuple[Hashable, PlannerOptions]) -> PlanningContext | None:
        ctx = self._contexts.get(ck)
        if ctx is not None:
            self._contexts.move_to_end(ck)
        return ctx

    def lookup(self, key: Hashable, options: PlannerOptions | None = None) -> PlanningContext | None:
        """The context prepared under ``key`` for these options, or ``None`` (nothing is built)."""
        opts = options or self.options
        base = replace(opts, **_search_defaults())
        with self._lock:
            ctx = self._cached((key, base))
        if ctx is None:
            return None
        return ctx if ctx.opts == opts else ctx.with_options(opts)

    def plan(self, m: Map, request: PlanRequest, key: Hashable | None = None) -> Plan:
        """Plan ``request`` on ``m`` (``key`` names the map in the context cache: :meth:`context`).

        Raises :class:`~arcnav.errors.NoSolutionError` (no plan) and :class:`~arcnav.errors.InputError`
        (a bad pose, planner or option), as ``plan_query`` does.
        """
        q = request.query
        if request.check_poses:
            from arcnav.maps.validate import validate_scenario  # noqa: PLC0415

            validate_scenario(m, q.start, q.goal, source=request.map_name or None)
        return self.plan_in(self.context(m, request.options or self.options, key), request)

    def plan_in(self, ctx: PlanningContext, request: PlanRequest) -> Plan:
        """Plan ``request`` in a context this planner prepared (:meth:`context`; the executor's working maps).

        ``request.options`` may differ from the context's only in search-only fields (a time limit, a weight).
        """
        from arcnav.planning.planner import plan_query  # noqa: PLC0415  (imports the OMPL adapter)

        if request.options is not None and request.options != ctx.opts:
            ctx = ctx.with_options(request.options)
        return plan_query(ctx, request.query, request.planner, map_name=request.map_name,
                          record_tree=request.record_tree, seed=request.seed)


def _pose(p: Sequence[float] | PoseLike) -> tuple[float, float, float]:
    x, y, th = (float(v) for v in p)
    return (x, y, th)


# -- the JSON-lines protocol of `arcnav serve` ---------------------------------------------------------

SERVE_FORMAT = "arcnav.serve"
SERVE_VERSION = 1
#: The request keys: these, and the serve names of the planner's knobs (arcnav.settings)
_PROTOCOL_KEYS = {"id", "op", "start", "goal", "goal_tolerance", "planner", "map", "seed"}
_REQUEST_KEYS = _PROTOCOL_KEYS | set(front_end_names(PlannerOptions, "serve"))


def _request_pose(req: Mapping[str, Any], key: str) -> tuple[float, float, float]:
    v = req.get(key)
    if not isinstance(v, (list, tuple)) or len(v) != 3:
        raise InputError(key, f"must be [x_m, y_m, theta_rad], got {v!r}")
    try:
        out = tuple(float(x) for x in v)
    except (TypeError, ValueError):
        raise InputError(key, f"must be three numbers, got {v!r}") from None
    if not all(math.isfinite(x) for x in out):
        raise InputError(key, f"must be finite numbers, got {v!r}")
    if abs(out[2]) > 2.0 * math.pi:
        # radians in the protocol; a heading beyond a full turn is almost surely degrees typed by a person
        raise InputError(key, f"theta {out[2]:g} is beyond a full turn: headings are radians here "
                              f"({out[2]:g} deg would be {math.radians(out[2]):.4f} rad)")
    return out  # type: ignore[return-value]


def handle_request(planner: Planner, req: Any, maps: Mapping[str, tuple[Map, str]],
                   default_map: str) -> dict[str, Any]:
    """One ``arcnav serve`` request (a parsed JSON object) -> its response object (never raises for bad input).

    ``maps`` names the maps the service knows (``map`` in a request picks one; default ``default_map``).
    Response ``status``: ``solved`` (with ``plan``, an ``arcnav.plan`` v1 document), ``no_plan`` (with
    ``reason``), ``error`` (a malformed request or bad input, with ``error``), or ``ok`` for ``op: ping``.
    """
    from arcnav.errors import NoSolutionError  # noqa: PLC0415
    from arcnav.planning.plan import plan_to_dict  # noqa: PLC0415

    rid = req.get("id") if isinstance(req, Mapping) else None
    out: dict[str, Any] = {"format": SERVE_FORMAT, "version": SERVE_VERSION, "id": rid}
    t0 = time.perf_counter()
    try:
        if not isinstance(req, Mapping):
            raise InputError("request", "must be a JSON object")
        unknown = sorted(str(k) for k in req if k not in _REQUEST_KEYS)
        if unknown:
            raise InputError("request", f"unknown key(s) {', '.join(unknown)} (allowed: {', '.join(sorted(_REQUEST_KEYS))})")
        op = req.get("op", "plan")
        if op == "ping":
            out.update(status="ok", maps=sorted(maps))
            return out
        if op != "plan":
            raise InputError("op", f"must be 'plan' or 'ping', got {op!r}")
        name = str(req.get("map", default_map))
        if name not in maps:
            raise InputError("map", f"unknown map {name!r} (this service has {', '.join(sorted(maps))})")
        m, map_name = maps[name]
        start, goal = _request_pose(req, "start"), _request_pose(req, "goal")
        # {"xy_m", "theta_rad", "any_heading"}, each optional: default 0.25 m and 0.25 rad
        tol_xy, tol_th = tolerance_from_mapping(req.get("goal_tolerance"), "goal_tolerance")
        # the option keys are the knobs' serve names (arcnav.settings), checked against their ranges
        changes = changes_from_mapping(PlannerOptions, req, "serve", "request")
        planner_name = req.get("planner", "lattice")
        if not isinstance(planner_name, str):
            raise InputError("planner", f"must be a planner name, got {planner_name!r}")
        seed = req.get("seed", 0)
        if isinstance(seed, bool) or not isinstance(seed, int) or not 0 <= seed < 2**31:
            raise InputError("seed", f"must be an integer in [0, 2^31), got {seed!r}")
        request = PlanRequest(Query(start, goal, tol_xy, min(tol_th, math.pi)), planner_name,
                              replace(planner.options, **changes), seed=seed, map_name=map_name)
        plan = planner.plan(m, request, key=("map", name))
        out.update(status="solved", plan=plan_to_dict(plan))
    except NoSolutionError as exc:
        out.update(status="no_plan", reason=exc.reason)
    except (InputError, TypeError, ValueError) as exc:
        msg = exc.one_line() if isinstance(exc, InputError) else str(exc)
        out.update(status="error", error=" ".join(msg.split()))
    out["wall_s"] = time.perf_counter() - t0
    return out
