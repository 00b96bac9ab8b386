"""The planner on maps it was not tuned on, with two libraries, side by side with OMPL's RRTConnect (issue 22).

Usage (from the repository root)::

    python benchmarks/bench_unseen.py [--queries 5] [--time-limit 5] [--maps NAME_OR_FAMILY,...]
        [--held-out all|only|exclude] [--libraries gm,default] [--option KEY=VALUE ...] [--seed 0]
        [--maps-dir /work/bench-maps] [--json OUT.json] [--fetch-help]

The maps are those of ``benchmarks/unseen_maps.yaml`` (Moving AI street, maze and room grids, real ROS SLAM
maps, generated forests and floors); fetched files are read from ``--maps-dir`` and checked against their
SHA-256 first (``--fetch-help`` prints how to get them; a missing or changed file stops the run with one
line). Per map, ``--queries`` start/goal pairs are drawn at random (seeded by ``--seed`` and the map's name)
in free space: both poses pass arcnav's own checks for every library (``validate_scenario``, the body
rectangle against the exact world, at least one collision-free cycle from each), the OMPL rectangle is free
at both, they are 8-40 m apart (at most 0.8 x the map's diagonal) and in one connected component of the
cells with 0.3 m of room. The goal tolerance is 0.25 m and 0.25 rad (Nav2's goal checker).

On each query, in this one process and alternating which runs first, for each library (``gm`` =
``primitives/robophysical.gm-sim.json``, the GM-built one; ``default`` = what ``arcnav plan`` uses,
``default_library_path()``):

* ``lattice``: arcnav's planner (``plan_query``, every plan verified with python-fcl), ``PlannerOptions``
  with ``time_limit_s=--time-limit`` and every ``--option``;
* ``ompl-rs``: OMPL's RRTConnect in the Reeds-Shepp space at the library's minimum turning radius
  (``ompl_adapter.solve_geometric``, with its path simplification), states checked as a rectangle of the
  bulk body widened to the legs' span (plus the lattice's 0.02 m margin) on the same distance field the
  lattice checks with, motions every 0.05 m; solved when the curve ends inside the goal tolerance. The
  curve is not converted to gait cycles (that is the ``ompl-rrtconnect`` planner of ``arcnav plan``).

Prints per map family and overall, for each library and planner: solved, the share of the queries OMPL
solved that the lattice solved, the median and p95 planning time (of every run, solved or not, as OMPL's
benchmarks count), the lattice/OMPL ratio of the medians, expansions (median, and per second), with the
library, the time limit and the machine's load average (``os.getloadavg``, at the start and end of the
family) beside every figure. ``--json`` writes every run.
"""
from __future__ import annotations

import argparse
import dataclasses
import math
import os
import re
import statistics
import sys
import tempfile
import time
import zlib
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from unseen_maps import MapEntry, MapFileError, fetch_help, load_manifest, materialise

from arcnav.eval.table import write_result_rows

ROOT = Path(__file__).resolve().parents[1]
MANIFEST = ROOT / "benchmarks" / "unseen_maps.yaml"
TOL_XY_M = 0.25
TOL_THETA_RAD = 0.25
ROOMY_M = 0.15  # the clearance goal: this much where the corridor allows it (corridor_room_m)
ROOM_M = 0.3   # the connected component a query's start and goal share: cells with this much room


def library_paths(spec: str) -> dict[str, Path]:
    """``gm`` / ``default`` / a path, comma-separated -> {name: library file}."""
    from arcnav.primitives.library import default_library_path  # noqa: PLC0415

    out = {}
    for s in (v.strip() for v in spec.split(",") if v.strip()):
        if s == "gm":
            out["gm"] = ROOT / "primitives" / "robophysical.gm-sim.json"
        elif s == "default":
            out["default"] = default_library_path()
        else:
            out[Path(s).stem] = Path(s)
    return out


def parse_options(items: Sequence[str]) -> dict[str, Any]:
    """``KEY=VALUE`` pairs -> PlannerOptions keyword arguments, each converted to the field's type."""
    from arcnav.planning.problem import PlannerOptions  # noqa: PLC0415

    fields = {f.name: f for f in dataclasses.fields(PlannerOptions)}
    defaults = PlannerOptions()
    out: dict[str, Any] = {}
    for item in items:
        key, sep, text = item.partition("=")
        key = key.strip().replace("-", "_")
        if not sep or key not in fields:
            raise SystemExit(f"bench_unseen: --option {item!r}: expected KEY=VALUE with KEY one of {', '.join(fields)}")
        default = getattr(defaults, key)
        t = text.strip()
        if t.lower() in ("none", "null"):
            out[key] = None
        elif isinstance(default, bool):
            if t.lower() not in ("true", "false", "1", "0", "yes", "no"):
                raise SystemExit(f"bench_unseen: --option {key}: expected true or false, got {t!r}")
            out[key] = t.lower() in ("true", "1", "yes")
        elif isinstance(default, int) and not isinstance(default, bool):
            out[key] = int(t)
        else:
            out[key] = float(t)
    return out


def select_entries(entries: list[MapEntry], maps: str | None, held_out: str) -> list[MapEntry]:
    out = entries
    if maps:
        want = {v.strip() for v in maps.split(",") if v.strip()}
        unknown = want - {e.name for e in entries} - {e.family for e in entries}
        if unknown:
            raise SystemExit(f"bench_unseen: --maps: no map or family named {', '.join(sorted(unknown))}")
        out = [e for e in out if e.name in want or e.family in want]
    if held_out == "only":
        out = [e for e in out if e.held_out]
    elif held_out == "exclude":
        out = [e for e in out if not e.held_out]
    return out


class RectChecker:
    """The OMPL baseline's state check: a rectangle (half extents, m) on a distance field's disc cover."""

    def __init__(self, dfield: Any, half_l_m: float, half_w_m: float, spacing_m: float) -> None:
        from shapely.geometry import Polygon  # noqa: PLC0415

        from arcnav.collision.search import SearchChecker  # noqa: PLC0415

        rect = Polygon([(half_l_m, half_w_m), (-half_l_m, half_w_m), (-half_l_m, -half_w_m), (half_l_m, -half_w_m)])
        self._checker = SearchChecker(dfield, [rect], spacing_m=spacing_m)

    def __call__(self, x: float, y: float, th: float) -> bool:
        return bool(self._checker.check_all((x, y, th))[0])


def component_labels(m: Any) -> np.ndarray:
    """Connected components (8-connected) of the cells with at least :data:`ROOM_M` to the nearest blocked one."""
    from scipy import ndimage  # noqa: PLC0415

    room = ndimage.distance_transform_edt(~np.pad(m.occupied, 1, constant_values=True))[1:-1, 1:-1] * m.resolution_m
    labels, _ = ndimage.label(room >= ROOM_M, structure=np.ones((3, 3)))
    return labels


def draw_queries(m: Any, ctxs: Sequence[Any], rects: Sequence[RectChecker], n: int, rng: np.random.Generator,
                 min_m: float = 8.0, max_m: float = 40.0, tries: int = 20000) -> list[Any]:
    """``n`` queries valid for every context and rectangle (module doc)."""
    from arcnav.errors import InputError  # noqa: PLC0415
    from arcnav.maps import validate_scenario  # noqa: PLC0415
    from arcnav.planning.problem import Query  # noqa: PLC0415

    x0, y0, x1, y1 = m.bounds
    diag = math.hypot(x1 - x0, y1 - y0)
    hi = min(max_m, 0.8 * diag)
    lo = min(min_m, 0.4 * hi)
    labels = component_labels(m)

    def label(p: tuple[float, float, float]) -> int:
        c = int((p[0] - m.origin_xy_m[0]) / m.resolution_m)
        r = int((p[1] - m.origin_xy_m[1]) / m.resolution_m)
        return int(labels[r, c]) if 0 <= r < labels.shape[0] and 0 <= c < labels.shape[1] else 0

    def pose() -> tuple[float, float, float]:
        return (float(rng.uniform(x0, x1)), float(rng.uniform(y0, y1)), float(rng.uniform(-math.pi, math.pi)))

    def good(p: tuple[float, float, float]) -> bool:
        return label(p) > 0 and all(r(*p) for r in rects) and all(c.fits_at(p) for c in ctxs)

    out: list[Any] = []
    for _ in range(tries):
        if len(out) == n:
            break
        s = pose()
        if not good(s):
            continue
        for _ in range(50):
            g = pose()
            if lo <= math.hypot(g[0] - s[0], g[1] - s[1]) <= hi and label(g) == label(s) and good(g):
                break
        else:
            continue
        q = Query(s, g, TOL_XY_M, TOL_THETA_RAD)
        try:
            validate_scenario(m, s, g)
            for c in ctxs:
                c.validate_query(q)
        except InputError:
            continue
        out.append(q)
    return out


def corridor_room_m(ctx: Any, q: Any, pool: int = 2) -> float:
    """The clearance (m) the widest route from start to goal leaves beside the straight cycle's swept body.

    The largest ``t`` such that start and goal are joined through points at least ``t`` from every obstacle
    (the context's distance field, min-pooled ``pool`` x ``pool``, 8-connected; bisection), less half the
    straight cycle's swept width (``diagnose._body_width_m``, with the lattice's margin). An upper bound of
    the least clearance any plan can keep (turning sweeps wider than going straight): the plans' clearance
    goal ("0.15 m where the corridor allows it") is judged on the queries where this is at least 0.15 m.
    """
    from scipy import ndimage  # noqa: PLC0415

    from arcnav.planning.diagnose import _body_width_m  # noqa: PLC0415

    df = ctx.dfield
    f = np.asarray(df.field, dtype=float)
    H, W = (f.shape[0] // pool) * pool, (f.shape[1] // pool) * pool
    F = f[:H, :W].reshape(H // pool, pool, W // pool, pool).min(axis=(1, 3)) - math.sqrt(2.0) * pool * df.h_m
    h = pool * df.h_m

    def cell(p: Sequence[float]) -> tuple[int, int]:
        return (min(F.shape[0] - 1, max(0, int((p[1] - df.origin_xy_m[1]) / h))),
                min(F.shape[1] - 1, max(0, int((p[0] - df.origin_xy_m[0]) / h))))

    s, g = cell(q.start), cell(q.goal)
    eight = np.ones((3, 3), dtype=bool)

    def joined(t: float) -> bool:
        if F[s] < t or F[g] < t:
            return False
        lab, _ = ndimage.label(t <= F, structure=eight)
        return bool(lab[s] == lab[g])

    lo, hi = 0.0, float(min(F[s], F[g]))
    if not joined(1e-9):
        return 0.0
    while hi - lo > 0.005:
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if joined(mid) else (lo, mid)
    return lo - 0.5 * _body_width_m(ctx)


_EXPANSIONS = re.compile(r"after ([\d,]+) expansions")


def run_lattice(ctx: Any, q: Any) -> dict[str, Any]:
    from arcnav.errors import InputError, NoSolutionError  # noqa: PLC0415
    from arcnav.planning.planner import plan_query  # noqa: PLC0415
    from arcnav.planning.verify import PlanVerificationError  # noqa: PLC0415

    t = time.perf_counter()
    try:
        p = plan_query(ctx, q, "lattice")
        return {"solved": True, "time_s": p.planning_time_s, "expansions": p.expansions, "cycles": p.cycles,
                "min_clearance_m": p.stats.get("min_clearance_m"),
                "phases_s": {k: float(v) for k, v in p.stats.items() if k.endswith("_time_s")},
                "smooth_evaluations": p.stats.get("smooth_evaluations")}
    except (NoSolutionError, InputError, PlanVerificationError) as exc:
        reason = str(getattr(exc, "reason", exc))
        hits = [int(v.replace(",", "")) for v in _EXPANSIONS.findall(reason)]
        return {"solved": False, "time_s": time.perf_counter() - t, "expansions": sum(hits) if hits else None,
                "reason": reason[:200], "verify_failed": isinstance(exc, PlanVerificationError)}


def run_ompl(ctx: Any, q: Any, rect: RectChecker, seed: int = 0) -> dict[str, Any]:
    from arcnav.planning import ompl_adapter  # noqa: PLC0415

    r_min = ctx.successors.r_min_m
    # a goal ball in the Reeds-Shepp metric small enough that its poses are inside both tolerances
    thr = min(q.tol_xy_m, q.tol_theta_rad * r_min)
    res = ompl_adapter.solve_geometric("RRTConnect", r_min, bool(ctx.opts.backward), ctx.map.bounds, q.start, q.goal,
                                       thr, rect, ctx.opts.time_limit_s, seed=seed)
    solved = bool(res.solved and res.curve is not None and q.region.contains(res.curve[-1]))
    return {"solved": solved, "time_s": float(res.time_s), "status": str(res.status)}


def run_map(entry: MapEntry, map_path: Path, libs: dict[str, Any], opts_kw: dict[str, Any], n_queries: int, seed: int,
            fp_caches: dict[str, dict], log: Any, disk_cache: Any = None) -> tuple[list[dict[str, Any]], dict[str, Any]]:
    from arcnav.collision.footprint import DEFAULT_MARGIN_M, bulk_half_extents  # noqa: PLC0415
    from arcnav.maps import load_map  # noqa: PLC0415
    from arcnav.planning.problem import PlannerOptions, PlanningContext  # noqa: PLC0415

    m = load_map(map_path)
    opts = PlannerOptions(**opts_kw)
    ctxs, rects, prep = {}, {}, {}
    for name, lib in libs.items():
        t0 = time.perf_counter()
        ctx = PlanningContext(m, lib, opts, name, footprint_cache=fp_caches.setdefault(name, {}), disk_cache=disk_cache)
        ctx.prepare()
        ctxs[name] = ctx
        hl, hw = bulk_half_extents(lib, widen=True)
        rects[name] = RectChecker(ctx.dfield, hl + DEFAULT_MARGIN_M, hw + DEFAULT_MARGIN_M, opts.disc_spacing_m)
        prep[name] = time.perf_counter() - t0
    rng = np.random.default_rng([seed, zlib.crc32(entry.name.encode())])
    queries = draw_queries(m, list(ctxs.values()), list(rects.values()), n_queries, rng)
    info = {"map": entry.name, "family": entry.family, "held_out": entry.held_out, "queries": len(queries),
            "prep_s": prep, "shape": list(m.shape), "resolution_m": m.resolution_m}
    rows = []
    for qi, q in enumerate(queries):
        jobs = [(lib, kind) for lib in libs for kind in ("lattice", "ompl-rs")]
        if qi % 2:
            jobs.reverse()
        for lib, kind in jobs:
            load = os.getloadavg()[0]
            cpu = time.process_time()
            r = run_lattice(ctxs[lib], q) if kind == "lattice" else run_ompl(ctxs[lib], q, rects[lib],
                                                                                       seed=(seed + 7919 * qi) % 2**31)
            if kind == "lattice":
                r["room_m"] = corridor_room_m(ctxs[lib], q)
            r.update(cpu_s=time.process_time() - cpu, map=entry.name, family=entry.family, held_out=entry.held_out, query=qi,
                     library=lib, planner=kind, load=load, start=list(q.start), goal=list(q.goal),
                     distance_m=math.hypot(q.goal[0] - q.start[0], q.goal[1] - q.start[1]))
            rows.append(r)
            log(f"  {entry.name} q{qi} {lib:8s} {kind:8s} {'ok ' if r['solved'] else 'no '} {r['time_s']:6.3f} s"
                + (f"  {r['expansions']} exp" if r.get("expansions") else "")
                + ("" if r["solved"] else f"  ({r.get('reason') or r.get('status', '')})"[:110]))
    return rows, info


def _pct(v: Sequence[float], q: float) -> float:
    return float(np.percentile(v, q)) if len(v) else float("nan")


def summary(rows: list[dict[str, Any]], libs: Sequence[str]) -> list[dict[str, Any]]:
    """Per library: the lattice against OMPL on the same queries (see the module doc)."""
    out = []
    for lib in libs:
        lat = {(r["map"], r["query"]): r for r in rows if r["library"] == lib and r["planner"] == "lattice"}
        omp = {(r["map"], r["query"]): r for r in rows if r["library"] == lib and r["planner"] == "ompl-rs"}
        keys = sorted(set(lat) & set(omp))
        if not keys:
            continue
        o_ok = [k for k in keys if omp[k]["solved"]]
        l_of_o = sum(1 for k in o_ok if lat[k]["solved"])
        lt = [lat[k]["time_s"] for k in keys]
        ot = [omp[k]["time_s"] for k in keys]
        ex = [lat[k]["expansions"] for k in keys if lat[k].get("expansions")]
        ex_s = [lat[k]["expansions"] / lat[k]["time_s"] for k in keys if lat[k]["solved"] and lat[k].get("expansions")]
        loads = [r["load"] for r in rows if r["library"] == lib]
        both = [k for k in o_ok if lat[k]["solved"]]
        clear = [lat[k]["min_clearance_m"] for k in keys if lat[k]["solved"] and lat[k].get("min_clearance_m") is not None]
        roomy = [lat[k]["min_clearance_m"] for k in keys if lat[k]["solved"] and lat[k].get("min_clearance_m") is not None
                 and (lat[k].get("room_m") or 0.0) >= ROOMY_M]
        out.append({
            "library": lib, "queries": len(keys),
            "lattice_solved": sum(1 for k in keys if lat[k]["solved"]), "ompl_solved": len(o_ok),
            "lattice_of_ompl_pct": 100.0 * l_of_o / len(o_ok) if o_ok else float("nan"),
            "lattice_only": sum(1 for k in keys if lat[k]["solved"] and not omp[k]["solved"]),
            "lattice_median_s": statistics.median(lt), "lattice_p95_s": _pct(lt, 95),
            "ompl_median_s": statistics.median(ot), "ompl_p95_s": _pct(ot, 95),
            "ratio_median": statistics.median(lt) / max(1e-9, statistics.median(ot)),
            "both_solved": len(both),
            "ratio_median_both": (statistics.median(lat[k]["time_s"] for k in both)
                                  / max(1e-9, statistics.median(omp[k]["time_s"] for k in both))) if both else float("nan"),
            "lattice_cpu_median_s": statistics.median(lat[k]["cpu_s"] for k in keys),
            "expansions_median": statistics.median(ex) if ex else float("nan"),
            "expansions_per_s": statistics.median(ex_s) if ex_s else float("nan"),
            "clearance_median_m": statistics.median(clear) if clear else float("nan"),
            "roomy_queries": len(roomy),
            "clearance_roomy_median_m": statistics.median(roomy) if roomy else float("nan"),
            "clearance_roomy_share": sum(1 for c in roomy if c >= ROOMY_M) / len(roomy) if roomy else float("nan"),
            "verify_failures": sum(1 for k in keys if lat[k].get("verify_failed")),
            "load_min": min(loads), "load_max": max(loads),
        })
    return out


def format_rows(label: str, summ: list[dict[str, Any]], lib_files: dict[str, Path], time_limit_s: float) -> list[str]:
    lines = []
    for s in summ:
        lib = f"{s['library']} ({lib_files[s['library']].name})"
        budget = f"{time_limit_s:g} s"
        load = f"load {s['load_min']:.1f}-{s['load_max']:.1f}"
        lines.append(f"{label:14s} {lib:42s} lattice  {s['lattice_solved']:3d}/{s['queries']:<3d} "
                     f"{s['lattice_of_ompl_pct']:6.1f}% of OMPL's  median {s['lattice_median_s']:6.3f} s  p95 "
                     f"{s['lattice_p95_s']:6.3f} s  x{s['ratio_median']:6.2f} OMPL  exp {s['expansions_median']:7.0f}  "
                     f"{s['expansions_per_s']:6.0f}/s  cpu {s['lattice_cpu_median_s']:6.3f} s  budget {budget}  {load}"
                     + (f"  (both solved {s['both_solved']}: x{s['ratio_median_both']:.2f})" if s["both_solved"] else "")
                     + f"  clearance median {s['clearance_median_m']:.3f} m, {s['clearance_roomy_median_m']:.3f} m where "
                       f"the corridor leaves {ROOMY_M:g} m ({s['roomy_queries']}; {100 * s['clearance_roomy_share']:.0f} % keep it)")
        lines.append(f"{label:14s} {lib:42s} ompl-rs  {s['ompl_solved']:3d}/{s['queries']:<3d} "
                     f"{'':17s}  median {s['ompl_median_s']:6.3f} s  p95 {s['ompl_p95_s']:6.3f} s  "
                     f"{'':46s}  budget {budget}  {load}"
                     + (f"  (lattice solved {s['lattice_only']} OMPL did not)" if s["lattice_only"] else "")
                     + (f"  VERIFY FAILURES {s['verify_failures']}" if s["verify_failures"] else ""))
    return lines


def add_map_arguments(ap: argparse.ArgumentParser, maps_default: str | None, maps_help: str) -> None:
    """The flags that choose the manifest's maps (``--manifest``, ``--maps-dir``, ``--maps``, ``--held-out``)."""
    ap.add_argument("--manifest", type=Path, default=MANIFEST)
    ap.add_argument("--maps-dir", type=Path, default=Path("/work/bench-maps"))
    ap.add_argument("--maps", default=maps_default, help=maps_help)
    ap.add_argument("--held-out", choices=("all", "only", "exclude"), default="all")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    add_map_arguments(ap, None, "comma-separated map names or families (street, maze, room, ros-real, generated)")
    ap.add_argument("--queries", type=int, default=5, help="queries per map")
    ap.add_argument("--time-limit", type=float, default=5.0, help="seconds per query and planner")
    ap.add_argument("--libraries", default="gm,default", help="gm, default or library files, comma-separated")
    ap.add_argument("--option", action="append", default=[], metavar="KEY=VALUE", help="a PlannerOptions field (repeatable)")
    ap.add_argument("--seed", type=int, default=0, help="seed of the queries and of OMPL")
    ap.add_argument("--json", type=Path, default=None, help="write every run and the summaries here")
    ap.add_argument("--work-dir", type=Path, default=None, help="where converted and generated maps go (default: a temporary dir)")
    ap.add_argument("--fetch-help", action="store_true", help="print how to fetch the maps into --maps-dir and exit")
    ap.add_argument("--quiet", action="store_true", help="no line per run")
    ap.add_argument("--no-cache", action="store_true", help="do not use arcnav's preparation cache (only preparation, never timed)")
    args = ap.parse_args(argv)

    try:
        entries = load_manifest(args.manifest)
    except (OSError, ValueError) as exc:
        print(f"bench_unseen: {exc}", file=sys.stderr)
        return 2
    if args.fetch_help:
        print(fetch_help([e for e in entries if e.kind != "generated"], args.maps_dir))
        return 0
    entries = select_entries(entries, args.maps, args.held_out)
    opts_kw = {"time_limit_s": args.time_limit, **parse_options(args.option)}

    from arcnav.primitives.library import load_library  # noqa: PLC0415

    lib_files = library_paths(args.libraries)
    libs = {n: load_library(p) for n, p in lib_files.items()}
    log = (lambda s: None) if args.quiet else (lambda s: print(s, flush=True))
    work = Path(args.work_dir) if args.work_dir else Path(tempfile.mkdtemp(prefix="arcnav-unseen-"))
    # every fetched file first: a missing or changed one stops the run before any planning
    paths = {}
    for e in entries:
        try:
            paths[e.name] = materialise(e, args.maps_dir, work)
        except MapFileError as exc:
            print(f"bench_unseen: {exc}", file=sys.stderr)
            return 2
    load0 = os.getloadavg()
    t_all = time.perf_counter()
    print(f"unseen maps: {len(entries)} maps, {args.queries} queries each, goal tolerance {TOL_XY_M} m / {TOL_THETA_RAD} rad, "
          f"budget {args.time_limit:g} s per planner and query, seed {args.seed}, options {opts_kw}; "
          f"load average {load0[0]:.2f} {load0[1]:.2f} {load0[2]:.2f} on {os.cpu_count()} cores", flush=True)
    rows: list[dict[str, Any]] = []
    infos = []
    fp_caches: dict[str, dict] = {}
    from arcnav.cache import DiskCache  # noqa: PLC0415

    disk = DiskCache.default(enabled=not args.no_cache)
    for e in entries:
        r, info = run_map(e, paths[e.name], libs, opts_kw, args.queries, args.seed, fp_caches, log, disk)
        rows += r
        infos.append(info)
        log(f"{e.name} ({e.family}{', held out' if e.held_out else ''}): {info['queries']} queries, preparation "
            + ", ".join(f"{k} {v:.1f} s" for k, v in info["prep_s"].items()))
    wall = time.perf_counter() - t_all
    load1 = os.getloadavg()
    names = list(libs)
    lines = [f"\n{'set':14s} {'library':42s} planner  solved  ... (times: every run, solved or not)"]
    families = list(dict.fromkeys(e.family for e in entries))
    summaries: dict[str, Any] = {}
    for fam in families:
        s = summary([r for r in rows if r["family"] == fam], names)
        summaries[fam] = s
        lines += format_rows(fam, s, lib_files, args.time_limit)
    for label, sel in (("tuning maps", [r for r in rows if not r["held_out"]]),
                       ("held out", [r for r in rows if r["held_out"]]), ("all", rows)):
        if sel and (label == "all" or len(sel) < len(rows)):
            s = summary(sel, names)
            summaries[label] = s
            lines += format_rows(label, s, lib_files, args.time_limit)
    print("\n".join(lines))
    print("\nper map (lattice solved / OMPL solved, median lattice / OMPL s):")
    for info in infos:
        per = summary([r for r in rows if r["map"] == info["map"]], names)
        print(f"  {info['map']:20s} {info['family']:10s}{' held out' if info['held_out'] else '         '} "
              + "   ".join(f"{s['library']}: {s['lattice_solved']}/{s['ompl_solved']} of {s['queries']}, "
                           f"{s['lattice_median_s']:.3f} / {s['ompl_median_s']:.3f}" for s in per))
    print(f"total {wall:.0f} s; load average {load0[0]:.2f} at the start, {load1[0]:.2f} {load1[1]:.2f} {load1[2]:.2f} at the end; "
          f"{time.strftime('%Y-%m-%d %H:%M %Z')}")
    for s in summaries.get("all", []):
        ok = s["lattice_of_ompl_pct"] >= 97.0 and s["ratio_median"] <= 0.5 and s["lattice_p95_s"] < 1.0
        print(f"goals ({s['library']}): {s['lattice_of_ompl_pct']:.1f} % of OMPL's solved (>= 97), median "
              f"x{s['ratio_median']:.2f} OMPL's (<= 0.5), p95 {s['lattice_p95_s']:.2f} s (< 1): {'met' if ok else 'NOT met'}; "
              f"median clearance {s['clearance_roomy_median_m']:.3f} m where the corridor leaves {ROOMY_M:g} m "
              f"(>= {ROOMY_M:g}): {'met' if s['clearance_roomy_median_m'] >= ROOMY_M else 'NOT met'}")
    if args.json:
        write_result_rows(args.json, rows, args={k: str(v) for k, v in vars(args).items()}, options=opts_kw,
                          libraries={k: str(v) for k, v in lib_files.items()}, maps=infos, load_start=load0,
                          load_end=load1, wall_s=wall, summaries=summaries)
    return 0


if __name__ == "__main__":
    sys.exit(main())
