"""What the ROS nodes plan with: the library, the map of the latest map message, a prepared context.

:class:`PlanningSetup` holds them and rebuilds only what a change needs: the library once
per library file, the planning context (footprints, distance field, heuristic grids) once
per map message and planner options, never per goal (in the planner service's cache,
:class:`~arcnav.planning.service.Planner`), and plans through its one request path. No rclpy here: the nodes feed it
values read from messages and parameters, from their worker threads.
"""
from __future__ import annotations

import logging
import math
import threading
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from arcnav.errors import InputError
from arcnav.maps.model import Map
from arcnav.maps.validate import validate_scenario
from arcnav.planning.plan import Plan
from arcnav.planning.problem import PlannerOptions, PlanningContext, Query
from arcnav.planning.service import Planner, PlanRequest
from arcnav.primitives.library import PrimitiveLibrary, default_library_path, load_library

__all__ = ["Libraries", "PlanningSetup", "Prepared", "load_library_param"]

log = logging.getLogger(__name__)


def load_library_param(path: str) -> tuple[PrimitiveLibrary, str]:
    """The library named by the ``library`` parameter (empty: the shipped default), and its name."""
    p = Path(path) if path else default_library_path()
    if not path and not p.exists():
        raise InputError(str(p), "the default primitive library is missing: set the 'library' parameter")
    return load_library(p), str(p)


@dataclass(frozen=True)
class Prepared:
    """A context ready for queries: the map it was built on, its options, how long preparing took (s)."""

    context: PlanningContext
    map: Map
    options: PlannerOptions
    library: PrimitiveLibrary
    library_name: str
    map_seq: int
    preparation_time_s: float
    planner: Planner


class Libraries:
    """Libraries by ``library`` parameter value, each loaded once, with its swept-footprint cache.

    Footprints depend on the library and the risk margin only, so every map's context shares
    them; nodes of one process given the same :class:`Libraries` (the demo) share them too.
    Thread-safe.
    """

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._libs: dict[str, tuple[PrimitiveLibrary, str]] = {}
        self._footprints: dict[str, dict] = {}
        self._building: dict[str, threading.Lock] = {}

    def library(self, path: str) -> tuple[PrimitiveLibrary, str]:
        with self._lock:
            hit = self._libs.get(path)
            if hit is None:
                hit = load_library_param(path)
                self._libs[path] = hit
            return hit

    def footprints(self, name: str) -> dict:
        with self._lock:
            return self._footprints.setdefault(name, {})

    def building(self, name: str) -> threading.Lock:
        """Held while a context of library ``name`` is prepared: a second node waits, then finds the footprints built."""
        with self._lock:
            return self._building.setdefault(name, threading.Lock())


class PlanningSetup:
    """Library, map and options -> a :class:`Prepared` context (module doc). Thread-safe.

    The contexts are prepared and kept by one :class:`~arcnav.planning.service.Planner` per library (the
    planner service's cache, the same as ``arcnav serve`` and the executor use), keyed by the map message.
    """

    def __init__(self, libraries: Libraries | None = None) -> None:
        self._lock = threading.Lock()
        self.libraries = libraries if libraries is not None else Libraries()
        self._prepared: Prepared | None = None
        self._planners: dict[str, Planner] = {}

    def _planner(self, lib: PrimitiveLibrary, name: str) -> Planner:
        with self._lock:
            svc = self._planners.get(name)
            if svc is None or svc.library is not lib:
                svc = Planner(lib, library_name=name, max_contexts=2, cache_map_fields=False,
                              footprint_cache=self.libraries.footprints(name))
                self._planners[name] = svc
            return svc

    def library(self, path: str) -> tuple[PrimitiveLibrary, str]:
        return self.libraries.library(path)

    def prepare(self, m: Map, map_seq: int, library_path: str, options: PlannerOptions) -> Prepared:
        """The context for ``m`` (message ``map_seq``) and ``options``: the cached one when nothing changed."""
        lib, name = self.library(library_path)
        with self._lock:
            cur = self._prepared
        if cur is not None and cur.map_seq == map_seq and cur.options == options and cur.library is lib:
            return cur
        svc = self._planner(lib, name)
        t0 = time.perf_counter()
        with self.libraries.building(name):
            ctx = svc.context(m, options, key=("map message", map_seq))
        prep = Prepared(ctx, m, options, lib, name, map_seq, time.perf_counter() - t0, svc)
        log.info("planning context for map %d prepared in %.2f s", map_seq, prep.preparation_time_s)
        with self._lock:
            self._prepared = prep
        return prep

    @property
    def prepared(self) -> Prepared | None:
        with self._lock:
            return self._prepared

    @staticmethod
    def plan(prep: Prepared, start: Sequence[float], goal: Sequence[float], tol: tuple[float, float], planner: str,
             map_name: str, seed: int = 0) -> Plan:
        """A verified plan from ``start`` to ``goal`` (InputError: bad start/goal; NoSolutionError: none)."""
        s = (float(start[0]), float(start[1]), float(start[2]))
        g = (float(goal[0]), float(goal[1]), float(goal[2]))
        validate_scenario(prep.map, s, g, source=map_name)
        q = Query(s, g, float(tol[0]), min(float(tol[1]), math.pi))
        return prep.planner.plan_in(prep.context, PlanRequest(q, planner, seed=int(seed), map_name=map_name,
                                                              check_poses=False))

    @staticmethod
    def footprints(prep: Prepared, plan: Plan) -> Mapping[str, Any]:
        """The swept footprint of each primitive of ``plan`` (for the markers), keyed by primitive id."""
        out: dict[str, Any] = {}
        for st in plan.steps:
            if st.primitive not in out:
                out[st.primitive] = prep.context.cycles.footprint(st.control)
        return out
