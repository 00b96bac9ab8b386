"""The planner's map-independent preparation, cached on disk: swept footprints, disc covers, run grids.

Building a planning context on a new map used to spend most of its time on
things that depend only on the library and the checker settings, not on the
map: the swept footprints of the successor cycles (GM body and legs over a
cycle, shapely unions: about 2.5 s), their disc covers, the body at one
instant, and the smoothing pass's run grids. :class:`Prep` holds them;
:func:`prepared` builds it, or reads it from a :class:`~arcnav.cache.DiskCache`.

The cache key is everything the values depend on: the library's content (a
SHA-256 of its canonical document, not its file name), the planner options
that select and grow the successors and set the disc spacing and costs, and
the source code of the modules that compute them (so a changed algorithm never
reads an old entry). The payload is geometry as WKB and ``numpy`` arrays (no
pickle); a damaged or stale entry is rebuilt (:mod:`arcnav.cache`).
"""
from __future__ import annotations

import hashlib
import json
import logging
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import shapely
from numpy.typing import NDArray
from shapely.geometry import Polygon

from arcnav.cache import DiskCache, pack_arrays, unpack_arrays
from arcnav.primitives.library import PrimitiveLibrary

__all__ = ["Prep", "PREP_OPTION_FIELDS", "library_digest", "prepared", "shared_footprints"]

log = logging.getLogger(__name__)

#: The :class:`~arcnav.planning.problem.PlannerOptions` fields the preparation depends on.
PREP_OPTION_FIELDS = ("k1", "a3_step_deg", "backward", "risk_k", "disc_spacing_m", "backward_cost",
                      "direction_change_cost", "turn_cost", "steer_change_cost", "arc_excess_cost")
_VERSION = 1


@dataclass(frozen=True)
class Prep:
    """Map-independent parts of a planning context (start-frame geometry, read-only arrays).

    ``footprints[i]`` is successor ``i``'s swept footprint; ``disc_*`` its disc
    cover (centres ``(D, 2)``, radii ``(D,)``, owner index ``(D,)``);
    ``pose_centres``/``pose_radii`` the instantaneous body's discs; ``run_ends``
    and ``run_costs`` the smoothing pass's two-run windows per direction and
    window length (:class:`~arcnav.planning.smooth.RunGrid`).
    """

    footprints: tuple[Polygon, ...]
    disc_centres: NDArray[np.float64]
    disc_radii: NDArray[np.float64]
    disc_owner: NDArray[np.int64]
    pose_centres: NDArray[np.float64]
    pose_radii: NDArray[np.float64]
    run_ends: Mapping[str, Mapping[int, NDArray[np.float64]]]
    run_costs: Mapping[str, Mapping[int, NDArray[np.float64]]]


def library_digest(lib: PrimitiveLibrary) -> str:
    """SHA-256 of the library's content (whatever the file is called): its robot, gait and provenance
    documents and every primitive's settings, displacement, arc, pose track and sigma (exact floats)."""
    h = hashlib.sha256()
    head = {"robot": dict(lib.robot), "gait": dict(lib.gait)}
    h.update(json.dumps(head, sort_keys=True, default=str).encode("utf-8"))
    for p in lib.primitives:
        h.update(f"|{p.id}|{p.direction}|".encode())
        s = p.sigma
        h.update(np.array([p.a3_deg, p.k1, p.dx_m, p.dy_m, p.dtheta_rad, -1.0 if p.radius_m is None else p.radius_m,
                           p.gamma_rad, p.arc_length_m] + ([s.dx_m, s.dy_m, s.dtheta_rad] if s is not None else []),
                          dtype=np.float64).tobytes())
        h.update(np.ascontiguousarray(p.poses, dtype=np.float64).tobytes())
    return h.hexdigest()


_CACHED_CODE = ("collision/footprint.py", "collision/search.py", "gm/body.py", "gm/chain.py", "planning/analytic.py",
                "planning/costs.py", "planning/smooth.py", "primitives/interpolation.py")  # under the package


def _code_digest() -> str:
    """SHA-256 of the source of the modules whose results are cached (any change invalidates the cache).

    The files are read without importing them (``arcnav.gm`` costs 25 ms to import and a plan does not need it).
    """
    root = Path(__file__).resolve().parents[1]
    h = hashlib.sha256()
    for rel in _CACHED_CODE:
        h.update((root / rel).read_bytes())
    return h.hexdigest()


def _encode(p: Prep) -> bytes:
    arrays: dict[str, NDArray[Any]] = {
        "disc_centres": p.disc_centres, "disc_radii": p.disc_radii, "disc_owner": p.disc_owner,
        "pose_centres": p.pose_centres, "pose_radii": p.pose_radii,
    }
    for i, fp in enumerate(p.footprints):
        arrays[f"fp{i}"] = np.frombuffer(shapely.to_wkb(fp), dtype=np.uint8)
    for d, by_len in p.run_ends.items():
        for L, a in by_len.items():
            arrays[f"ends_{d}_{L}"] = a
            arrays[f"cost_{d}_{L}"] = p.run_costs[d][L]
    return pack_arrays(arrays)


def _polygon_from_wkb(data: bytes, what: str) -> Polygon:
    g = shapely.from_wkb(data)
    if not isinstance(g, Polygon) or g.is_empty or not g.is_valid:
        raise ValueError(f"{what} is not a valid polygon")
    return g


def _decode(data: bytes, n_footprints: int) -> Prep:
    a = unpack_arrays(data)
    fps = [_polygon_from_wkb(a[f"fp{i}"].tobytes(), f"footprint {i}") for i in range(n_footprints)]
    ends: dict[str, dict[int, NDArray[np.float64]]] = {}
    cost: dict[str, dict[int, NDArray[np.float64]]] = {}
    for k, v in a.items():
        if k.startswith("ends_"):
            _, d, L = k.split("_")
            ends.setdefault(d, {})[int(L)] = v
            cost.setdefault(d, {})[int(L)] = a[f"cost_{d}_{L}"]
    for arr in a.values():
        arr.setflags(write=False)
    return Prep(tuple(fps), a["disc_centres"], a["disc_radii"], a["disc_owner"].astype(np.int64),
                a["pose_centres"], a["pose_radii"], ends, cost)


def shared_footprints(lib: PrimitiveLibrary, prims: Sequence[Any], margin_m: float, build: Any,
                      cache: DiskCache | None) -> tuple[Polygon, ...]:
    """The swept footprints of ``prims`` (``build(p)`` each), one cache entry per footprint, built
    cooperatively with the other processes that need them at the same time
    (:meth:`~arcnav.cache.DiskCache.get_or_build_shared`): two workers of a sweep that start on a cold
    cache each sweep about half of the successors, not all of them."""
    if cache is None or not cache.enabled:
        return tuple(build(p) for p in prims)
    lib_digest, code = library_digest(lib), _code_digest()
    items = [({"library": lib_digest, "code": code, "primitive": p.id, "margin_m": float(margin_m)},
              (lambda p=p: build(p))) for p in prims]

    return tuple(cache.get_or_build_shared("swept-footprint", 1, items, shapely.to_wkb,
                                           lambda b: _polygon_from_wkb(b, "the footprint")))


def prepared(lib: PrimitiveLibrary, successor_ids: Sequence[str], opts: Any, build: Callable[[], Prep],
             cache: DiskCache | None) -> Prep:
    """The preparation for ``lib`` and ``opts``: ``build()`` (a callable returning a :class:`Prep`), or the cache's copy."""
    if cache is None or not cache.enabled:
        return build()
    # ``smooth`` decides whether the entry holds the run grids (the smoothing pass's): it is part of the key,
    # or the entry's content would depend on which command wrote it first (a 0.15 MB entry without them,
    # which every smoothed plan then rebuilds them beside, or a 21.6 MB one with them)
    material = {"library": library_digest(lib), "code": _code_digest(), "successors": list(successor_ids),
                "options": {f: getattr(opts, f) for f in PREP_OPTION_FIELDS},
                "run_grids": bool(getattr(opts, "smooth", True))}
    n = len(successor_ids)
    return cache.get_or_build("planner-prep", _VERSION, material, build, _encode, lambda b: _decode(b, n))
