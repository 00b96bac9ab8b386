"""Collision world: swept footprints, the planner's conservative checker, exact FCL checks.

* :mod:`~arcnav.collision.footprint`: the area the body sweeps over one gait
  cycle (GM body chain or bulk rectangle), in the cycle's start frame.
* :mod:`~arcnav.collision.search`: the conservative check the planner searches
  with (:class:`~arcnav.collision.search.CycleChecker`: a disc cover of every
  footprint against a distance field, any continuous A3); never says free
  when the footprint collides.
* :mod:`~arcnav.collision.raster`: :class:`RasterChecker`, footprints
  rasterised per heading bin and checked in batches against the occupancy
  raster (conservative too, with a proof); fastest for large batches of
  poses; the planner does not use it (``benchmarks/bench_search_checker.py``).
* :mod:`~arcnav.collision.fcl_world`: :class:`FclWorld`, exact checks and
  clearance with python-fcl (the plan verifier,
  :func:`arcnav.planning.verify.verify_plan`, uses it).
* :mod:`~arcnav.collision.strtree`: :class:`StrTreeChecker`, an exact batched
  shapely check (second oracle and benchmark baseline).
"""
from arcnav.collision.fcl_world import FclBody, FclWorld
from arcnav.collision.footprint import (
    BODY_MODELS,
    DEFAULT_MARGIN_M,
    bulk_rectangle,
    cycle_footprints,
    footprint_from_library,
    instantaneous_body,
    resolve_body_model,
)
from arcnav.collision.raster import RasterChecker
from arcnav.collision.strtree import StrTreeChecker

__all__ = [
    "BODY_MODELS",
    "DEFAULT_MARGIN_M",
    "bulk_rectangle",
    "cycle_footprints",
    "footprint_from_library",
    "instantaneous_body",
    "resolve_body_model",
    "RasterChecker",
    "FclBody",
    "FclWorld",
    "StrTreeChecker",
]
