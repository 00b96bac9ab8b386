"""Benchmark runner in the style of OMPL's benchmarking, and its log writer.

:func:`run_benchmark` runs planners on map sets: each arcnav map with its
scenarios, and each Moving AI ``.map`` with the queries of its ``.scen`` file
scaled by a resolution (queries chosen by length, see :func:`select_queries`;
the Moving AI reader heads the start toward the goal). Every run's plan is
verified by the planner itself; a run is a success only when it returns a
verified plan. :func:`write_ompl_log` writes one OMPL benchmark log per map
set that ``ompl.tools.readBenchmarkLog`` (``ompl_benchmark_statistics.py``)
reads; :func:`format_table` prints success, planning time median/IQR/p95,
cycles, length, minimum clearance, direction changes and expansions.
"""
from __future__ import annotations

import logging
import math
import platform
import socket
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import numpy as np
from shapely.geometry import Polygon

from arcnav.errors import InputError, NoSolutionError
from arcnav.maps.model import Map, Scenario
from arcnav.planning.planner import plan_query
from arcnav.planning.problem import PlannerOptions, PlanningContext, Query
from arcnav.planning.verify import PlanVerificationError
from arcnav.primitives.library import PrimitiveLibrary
from arcnav.textio import atomic_write_text

log = logging.getLogger(__name__)

__all__ = ["Run", "MapSetResult", "BenchResult", "default_map_sets", "select_queries", "usable_scenarios", "run_benchmark",
           "write_ompl_log", "format_table", "result_to_dict"]

_PROPS = (("solved", "BOOLEAN"), ("time", "REAL"), ("cycles", "INTEGER"), ("length", "REAL"),
          ("min_clearance", "REAL"), ("direction_changes", "INTEGER"), ("expansions", "INTEGER"),
          ("query", "INTEGER"), ("verify_failed", "BOOLEAN"))


@dataclass(frozen=True)
class Run:
    planner: str
    query: int
    solved: bool
    time_s: float
    cycles: int | None = None
    length_m: float | None = None
    min_clearance_m: float | None = None
    direction_changes: int | None = None
    expansions: int | None = None
    reason: str = ""
    verify_failed: bool = False


@dataclass
class MapSetResult:
    name: str
    source: str
    queries: list[Scenario]
    runs: list[Run] = field(default_factory=list)
    prep_time_s: float = 0.0
    skipped: int = 0


@dataclass
class BenchResult:
    planners: list[str]
    sets: list[MapSetResult]
    options: PlannerOptions
    library: str
    time_limit_s: float
    started: str
    total_time_s: float = 0.0
    selection: str = ""
    seed: int = 0  # the sampling planners' random seed


def default_map_sets() -> list[str]:
    """The shipped ``maps/*.yaml`` and, when present, ``../shared/maps-real/*.map``."""
    root = Path(__file__).resolve().parents[2]
    out = sorted(str(p) for p in (root / "maps").glob("*.yaml"))
    real = root.parent / "shared" / "maps-real"
    out += sorted(str(p) for p in real.glob("*.map"))
    return out


def _length(s: Scenario, resolution_m: float) -> float:
    ex = dict(s.extra)
    if "optimal_length_m" in ex:
        return float(ex["optimal_length_m"])
    if "optimal_length_cells" in ex:
        return float(ex["optimal_length_cells"]) * resolution_m
    return math.hypot(s.goal[0] - s.start[0], s.goal[1] - s.start[1])


def select_queries(scen: Sequence[Scenario], resolution_m: float, n: int, min_length_m: float, max_length_m: float) -> list[Scenario]:
    """``n`` queries whose 8-connected optimal length (m) lies in ``[min, max]``, spread evenly over that range.

    Sorted by length, then every k-th so that short and long queries are all
    represented; deterministic.
    """
    def length(s: Scenario) -> float:
        return _length(s, resolution_m)

    pool = sorted((s for s in scen if min_length_m <= length(s) <= max_length_m), key=length)
    if len(pool) <= n:
        return pool
    idx = np.unique(np.linspace(0, len(pool) - 1, n).round().astype(int))
    return [pool[i] for i in idx]


def usable_scenarios(m: Map, ctx: PlanningContext, scenarios: Sequence[Scenario]) -> list[Scenario]:
    """The scenarios that are valid input on ``m`` and where the robot fits at the start (one free cycle)."""
    from arcnav.maps import validate_scenario  # noqa: PLC0415

    def usable(s: Scenario) -> bool:
        try:
            validate_scenario(m, s.start, s.goal)
            ctx.validate_query(Query(s.start, s.goal, s.goal_tol_xy_m, min(s.goal_tol_theta_rad, math.pi)))
        except InputError:
            return False
        return ctx.fits_at(s.start)

    return [s for s in scenarios if usable(s)]


def run_benchmark(map_paths: Sequence[str], planners: Sequence[str], lib: PrimitiveLibrary, library_name: str,
                  opts: PlannerOptions, resolution_m: float = 0.5, n_queries: int = 50, min_length_m: float = 8.0,
                  max_length_m: float = 40.0, seed: int = 0,
                  on_run: Callable[[str, int, int, Run], None] | None = None) -> BenchResult:
    """Run every planner on every query of every map set (see the module doc).

    ``on_run(map_name, query_index, n_queries, run)`` is called after each run
    (progress display).
    """
    from arcnav.maps import load_map  # noqa: PLC0415
    from arcnav.planning.planner import PLANNERS, available_planners  # noqa: PLC0415

    avail = set(available_planners())
    for p in planners:
        if p not in PLANNERS:
            raise InputError("--planners", f"unknown planner {p!r} (choose from {', '.join(PLANNERS)})")
    planners = [p for p in planners if p in avail]
    t_all = time.perf_counter()
    res = BenchResult(list(planners), [], opts, library_name, opts.time_limit_s,
                      datetime.now(UTC).strftime("%Y-%m-%d %H:%M:%S"),
                      seed=int(seed), selection=f".scen queries with 8-connected optimal length in [{min_length_m:g}, {max_length_m:g}] m "
                                f"at {resolution_m:g} m/cell where the robot fits at the start, {n_queries} per map "
                                "spread evenly by length")
    fp_cache: dict[tuple[int, str, float], Polygon] = {}
    for path in map_paths:
        is_movingai = str(path).endswith(".map")
        m: Map = load_map(path, resolution_m=resolution_m if is_movingai else None)
        ctx = PlanningContext(m, lib, opts, library_name, footprint_cache=fp_cache)
        t0 = time.perf_counter()
        ctx.prepare()
        prep = time.perf_counter() - t0
        if is_movingai:
            pool = usable_scenarios(m, ctx, m.scenarios)
            skipped = len([s for s in m.scenarios if _length(s, resolution_m) is not None
                           and min_length_m <= _length(s, resolution_m) <= max_length_m]) - \
                len([s for s in pool if min_length_m <= _length(s, resolution_m) <= max_length_m])
            valid = select_queries(pool, resolution_m, n_queries, min_length_m, max_length_m)
        else:
            valid = usable_scenarios(m, ctx, m.scenarios)
            skipped = len(m.scenarios) - len(valid)
        ms = MapSetResult(Path(path).stem, str(path), valid, skipped=skipped)
        ms.prep_time_s = prep
        for qi, s in enumerate(valid):
            q = Query(s.start, s.goal, s.goal_tol_xy_m, min(s.goal_tol_theta_rad, math.pi))
            for p in planners:
                t1 = time.perf_counter()
                try:
                    # each query its own seed: a sampling planner's result does not depend on what ran before it
                    plan = plan_query(ctx, q, p, map_name=str(path), seed=seed + qi)
                    ms.runs.append(Run(p, qi, True, plan.planning_time_s, plan.cycles, plan.length_m,
                                       plan.stats.get("min_clearance_m"), plan.direction_changes, plan.expansions))
                except PlanVerificationError as exc:
                    log.error("verification failure: %s", exc)
                    ms.runs.append(Run(p, qi, False, time.perf_counter() - t1, reason=str(exc), verify_failed=True))
                except NoSolutionError as exc:
                    ms.runs.append(Run(p, qi, False, time.perf_counter() - t1, reason=exc.reason))
                except InputError as exc:
                    ms.runs.append(Run(p, qi, False, time.perf_counter() - t1, reason=f"bad input: {exc}"))
                if on_run is not None:
                    on_run(ms.name, qi, len(valid), ms.runs[-1])
        res.sets.append(ms)
    res.total_time_s = time.perf_counter() - t_all
    return res


def _stats(runs: list[Run], any_solved: set[int]) -> dict[str, Any]:
    n = len(runs)
    ok = [r for r in runs if r.solved]
    t_ok = np.array([r.time_s for r in ok]) if ok else np.array([])
    t_all = np.array([r.time_s for r in runs]) if runs else np.array([])

    def med(v: list[float | None]) -> float:
        a = np.array([x for x in v if x is not None], dtype=float)
        return float(np.median(a)) if a.size else float("nan")

    return {
        "runs": n, "solved": len(ok),
        "success": len(ok) / n if n else float("nan"),
        "success_of_any": (sum(1 for r in ok if r.query in any_solved) / len(any_solved)) if any_solved else float("nan"),
        "time_median_s": float(np.median(t_all)) if n else float("nan"),
        "time_iqr_s": float(np.percentile(t_all, 75) - np.percentile(t_all, 25)) if n else float("nan"),
        "time_p95_s": float(np.percentile(t_all, 95)) if n else float("nan"),
        "time_median_solved_s": float(np.median(t_ok)) if ok else float("nan"),
        "cycles_median": med([r.cycles for r in ok]),
        "length_median_m": med([r.length_m for r in ok]),
        "min_clearance_median_m": med([r.min_clearance_m for r in ok]),
        "direction_changes_mean": float(np.mean(np.array([r.direction_changes for r in ok], dtype=float))) if ok else float("nan"),
        "expansions_median": med([r.expansions for r in ok]),
        "verify_failures": sum(1 for r in runs if r.verify_failed),
    }


def summarise(res: BenchResult) -> list[tuple[str, str, dict[str, Any]]]:
    rows = []
    for ms in res.sets:
        any_solved = {r.query for r in ms.runs if r.solved}
        for p in res.planners:
            rows.append((ms.name, p, _stats([r for r in ms.runs if r.planner == p], any_solved)))
    return rows


def format_table(res: BenchResult) -> str:
    """The benchmark table (one row per map set and planner)."""
    head = (f"{'map':<18} {'planner':<16} {'succ':>9} {'of-any':>7} {'t_med':>7} {'t_IQR':>7} {'t_p95':>7} "
            f"{'cycles':>7} {'len_m':>7} {'clear_m':>7} {'dirchg':>6} {'expand':>7}")
    lines = [f"library {res.library}; time limit {res.time_limit_s:g} s; weight {res.options.weight:g}; "
             f"risk {res.options.risk_k:g}; backward {res.options.backward}", f"queries: {res.selection}", head,
             "-" * len(head)]
    for name, p, s in summarise(res):
        lines.append(
            f"{name[:18]:<18} {p:<16} {s['solved']:>4}/{s['runs']:<4} {100 * s['success_of_any']:>6.1f}% "
            f"{s['time_median_s']:>7.3f} {s['time_iqr_s']:>7.3f} {s['time_p95_s']:>7.3f} {s['cycles_median']:>7.1f} "
            f"{s['length_median_m']:>7.2f} {s['min_clearance_median_m']:>7.3f} {s['direction_changes_mean']:>6.2f} "
            f"{s['expansions_median']:>7.0f}")
    by_set: dict[str, dict[str, dict[str, Any]]] = {}
    for name, p, s in summarise(res):
        by_set.setdefault(name, {})[p] = s
    for name, d in by_set.items():
        if "lattice" in d:
            base = [(p, s) for p, s in d.items() if p != "lattice" and s["solved"] > 0]
            if base:
                bp, bs = min(base, key=lambda t: t[1]["time_median_s"])
                ratio = bs["time_median_s"] / max(1e-9, d["lattice"]["time_median_s"])
                lines.append(f"{name}: fastest OMPL baseline {bp} median {bs['time_median_s']:.3f} s = "
                             f"{ratio:.1f}x the lattice median")
        skipped = next(ms.skipped for ms in res.sets if ms.name == name)
        prep = next(ms.prep_time_s for ms in res.sets if ms.name == name)
        lines.append(f"{name}: map/library preparation {prep:.2f} s (once per map); {skipped} queries in the length "
                     "range skipped (start/goal body in an obstacle, or no collision-free cycle from the start)")
    lines.append(f"total {res.total_time_s:.1f} s")
    return "\n".join(lines)


def _fmt(v: Any) -> str:
    if v is None:
        return ""
    if isinstance(v, bool):
        return "1" if v else "0"
    if isinstance(v, float):
        return "nan" if not math.isfinite(v) else repr(v)
    return str(v)


def write_ompl_log(res: BenchResult, path: str | Path) -> list[Path]:
    """Write OMPL benchmark logs: one file per map set (``PATH`` itself when there is one set).

    The format is the one ``ompl::tools::Benchmark::saveResultsToStream``
    writes and ``ompl.tools.readBenchmarkLog`` parses.
    """
    p = Path(path)
    out = []
    try:
        import ompl  # noqa: PLC0415  (version string only)

        version = getattr(ompl, "__version__", "2.0.1")
    except ImportError:  # pragma: no cover
        version = "2.0.1"
    for ms in res.sets:
        f = p if len(res.sets) == 1 else p.with_name(f"{p.stem}-{ms.name}{p.suffix or '.log'}")
        lines = [f"OMPL version {version}", f"Experiment arcnav-bench-{ms.name}", "2 experiment properties",
                 f"map VARCHAR(512) = {ms.source}".replace(" = ", " = ", 1), f"queries INTEGER = {len(ms.queries)}",
                 f"Running on {socket.gethostname()}", f"Starting at {res.started}", "<<<|",
                 f"arcnav bench: library {res.library}; {res.selection}; options {res.options}", "|>>>", "<<<|",
                 f"{platform.processor() or platform.machine()}", "|>>>",
                 f"{res.seed} is the random seed", f"{res.time_limit_s:g} seconds per run", "0 MB per run",
                 f"{len(ms.queries)} runs per planner", f"{res.total_time_s:.3f} seconds spent to collect the data",
                 "0 enum types", f"{len(res.planners)} planners"]
        for pl in res.planners:
            lines.append(f"arcnav_{pl}")
            lines.append("0 common properties")
            lines.append(f"{len(_PROPS)} properties for each run")
            lines.extend(f"{name} {kind}" for name, kind in _PROPS)
            runs = [r for r in ms.runs if r.planner == pl]
            lines.append(f"{len(runs)} runs")
            for r in runs:
                vals = [r.solved, r.time_s, r.cycles, r.length_m, r.min_clearance_m, r.direction_changes, r.expansions,
                        r.query, r.verify_failed]
                lines.append("".join(f"{_fmt(v)}; " for v in vals))
            lines.append(".")
        atomic_write_text(f, "\n".join(lines) + "\n")
        out.append(f)
    return out


def result_to_dict(res: BenchResult) -> dict[str, Any]:
    return {
        "planners": res.planners, "library": res.library, "time_limit_s": res.time_limit_s, "selection": res.selection,
        "sets": [{"name": ms.name, "source": ms.source, "prep_time_s": ms.prep_time_s, "skipped": ms.skipped,
                  "runs": [r.__dict__ for r in ms.runs]} for ms in res.sets],
        "summary": [{"map": n, "planner": p, **s} for n, p, s in summarise(res)],
    }
