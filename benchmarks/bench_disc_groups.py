"""Grouped disc covers in the compiled search core: the same searches, how much faster (issue 22).

Usage (from the repository root)::

    python benchmarks/bench_disc_groups.py [--maps NAME_OR_FAMILY,...] [--queries 3] [--max-expansions 60000]
        [--group-m 0.25] [--libraries gm,default] [--maps-dir /work/bench-maps] [--seed 0]

The search's conservative check of a successor reads every disc of its footprint unless one look-up at the
footprint's centre clears it (:func:`arcnav.planning.core.discs_spec`). With groups, the discs of each
``--group-m`` square of the footprint get their own bound, so near an obstacle only the groups beside it are
read. The verdicts and every clearance below the search's need are the same, so the two searches are the
same search: this benchmark runs each query with the grouped spec and with one group per footprint (the
previous core), alternating which goes first, with a work budget (``--max-expansions``, no time limit that
could cut one short), and checks that both return the same controls or fail the same way.

On the unseen maps of ``benchmarks/unseen_maps.yaml`` (queries drawn as :mod:`bench_unseen` draws them),
with both libraries. Prints per library: the median search time of each variant, the median of the per-query
ratios (grouped / ungrouped), expansions per second, with the budget and the machine's load.
"""
from __future__ import annotations

import argparse
import os
import statistics
import sys
import tempfile
import time
import zlib
from pathlib import Path
from typing import Any

import bench_unseen as bu  # noqa: E402
import numpy as np
from unseen_maps import MapFileError, load_manifest, materialise  # noqa: E402


def plan_once(ctx: Any, q: Any, spec: dict[str, Any]) -> tuple[float, Any, int]:
    from arcnav.errors import NoSolutionError  # noqa: PLC0415
    from arcnav.planning.planner import plan_query  # noqa: PLC0415

    ctx.__dict__["discs_spec"] = spec          # the cached property's slot: this variant's spec
    t = time.perf_counter()
    try:
        p = plan_query(ctx, q, "lattice")
        return time.perf_counter() - t, [s.control for s in p.steps], int(p.expansions)
    except NoSolutionError as exc:
        return time.perf_counter() - t, f"no plan: {type(exc).__name__}", 0


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    bu.add_map_arguments(ap, "maze,room,ros-real", "map names or families (unseen_maps.yaml)")
    ap.add_argument("--queries", type=int, default=3)
    ap.add_argument("--max-expansions", type=int, default=60000)
    ap.add_argument("--group-m", type=float, default=None, help="group side (m; default: the core's GROUP_M)")
    ap.add_argument("--libraries", default="gm,default")
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args(argv)

    from arcnav.cache import DiskCache  # noqa: PLC0415
    from arcnav.collision.footprint import DEFAULT_MARGIN_M, bulk_half_extents  # noqa: PLC0415
    from arcnav.maps import load_map  # noqa: PLC0415
    from arcnav.planning.core import GROUP_M, discs_spec  # noqa: PLC0415
    from arcnav.planning.problem import PlannerOptions, PlanningContext  # noqa: PLC0415
    from arcnav.primitives.library import load_library  # noqa: PLC0415

    group_m = GROUP_M if args.group_m is None else args.group_m
    entries = bu.select_entries(load_manifest(args.manifest), args.maps, args.held_out)
    work = Path(tempfile.mkdtemp(prefix="arcnav-groups-"))
    try:
        paths = {e.name: materialise(e, args.maps_dir, work) for e in entries}
    except MapFileError as exc:
        print(f"bench_disc_groups: {exc}", file=sys.stderr)
        return 2
    lib_files = bu.library_paths(args.libraries)
    libs = {k: load_library(v) for k, v in lib_files.items()}
    opts = PlannerOptions(time_limit_s=1e6, max_expansions=args.max_expansions)
    disk = DiskCache.default()
    load0 = os.getloadavg()
    print(f"disc groups of {group_m:g} m against one group per footprint; {len(entries)} maps, {args.queries} queries "
          f"each, budget {args.max_expansions} expansions (no time limit); load {load0[0]:.2f} on {os.cpu_count()} cores",
          flush=True)
    rows: dict[str, list[tuple[float, float, int]]] = {k: [] for k in libs}
    mismatches = 0
    for e in entries:
        m = load_map(paths[e.name])
        ctxs = {k: PlanningContext(m, lib, opts, k, disk_cache=disk) for k, lib in libs.items()}
        for c in ctxs.values():
            c.prepare()
        rects = []
        for name, lib in libs.items():
            hl, hw = bulk_half_extents(lib, widen=True)
            rects.append(bu.RectChecker(ctxs[name].dfield, hl + DEFAULT_MARGIN_M, hw + DEFAULT_MARGIN_M,
                                        opts.disc_spacing_m))
        rng = np.random.default_rng([args.seed, zlib.crc32(e.name.encode())])
        queries = bu.draw_queries(m, list(ctxs.values()), rects, args.queries, rng)
        for name, ctx in ctxs.items():
            grouped = discs_spec(ctx.cycles.batch, group_m)
            single = discs_spec(ctx.cycles.batch, 1e9)
            for qi, q in enumerate(queries):
                order = [("grouped", grouped), ("single", single)]
                if qi % 2:
                    order.reverse()
                res = {label: plan_once(ctx, q, spec) for label, spec in order}
                (tg, cg, xg), (ts, cs, _) = res["grouped"], res["single"]
                same = cg == cs
                mismatches += not same
                rows[name].append((tg, ts, xg))
                print(f"  {e.name} q{qi} {name:8s} grouped {tg:6.3f} s  single {ts:6.3f} s  x{tg / ts:5.2f}  "
                      f"{xg} exp  {'same' if same else 'DIFFERENT'}", flush=True)
            ctx.__dict__.pop("discs_spec", None)
    load1 = os.getloadavg()
    for name, r in rows.items():
        if not r:
            continue
        tg = statistics.median(v[0] for v in r)
        ts = statistics.median(v[1] for v in r)
        ratio = statistics.median(v[0] / v[1] for v in r)
        eps = statistics.median(v[2] / v[0] for v in r if v[2])
        print(f"{name:8s} ({lib_files[name].name}): {len(r)} queries, median planning time grouped {tg:.3f} s, single "
              f"{ts:.3f} s, median ratio x{ratio:.2f}, grouped {eps:,.0f} expansions/s; budget {args.max_expansions} "
              f"expansions; load {load0[0]:.2f}-{load1[0]:.2f}")
    print(f"plans differing between the variants: {mismatches}")
    return 1 if mismatches else 0


if __name__ == "__main__":
    sys.exit(main())
