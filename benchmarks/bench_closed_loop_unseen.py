"""The simulated closed loop on real-map queries, with two libraries, over seeds: a spec over ``arcnav eval`` (issue 22).

Usage (from the repository root)::

    python benchmarks/bench_closed_loop_unseen.py [--queries 3] [--seeds 5] [--maps NAME_OR_FAMILY,...]
        [--held-out all|only|exclude] [--libraries gm,default] [--seed 0] [--turn-scale 1.2] [--noise 1.0]
        [--maps-dir /work/bench-maps] [--workers 2] [--out DIR] [--fresh] [--no-run] [--json OUT.json]

Issue 22's goal: "the simulated closed loop on real-map queries reaches the goal in at least 98 % of seeded
runs". The maps are those of ``benchmarks/unseen_maps.yaml`` (by default the ``ros-real`` family: real ROS
SLAM maps; ``--maps`` and ``--held-out`` select as in ``bench_unseen.py``), read from ``--maps-dir`` and
checked against their SHA-256. Per map, ``--queries`` start/goal pairs are drawn exactly as ``bench_unseen.py``
draws them (its ``draw_queries``, seeded by ``--seed`` and the map's name, valid for every library: so they
are the first ``--queries`` queries of ``bench_unseen.py --seed S`` on that map); goal tolerance 0.25 m and
0.25 rad.

The sweep is written to ``DIR/closed_loop_unseen.yaml`` (``arcnav.eval`` version 1, kind ``run``: one maps
entry per query with its ``start`` / ``goal`` / ``goal_tol``, the ``sim`` robot in ``closed`` mode, the
``lattice`` planner, each library (``gm`` = ``primitives/robophysical.gm-sim.json``; ``default`` = the
shipped default), seeds 0..``--seeds``-1, and the error model of ``benchmarks/specs/executor.yaml``:
the robot turning 1.2 x what the library says, library sigma x 1.0 per cycle, the tracker's 1 cm / 1 deg
pose observations, 5 s per (re)plan, at most 400 cycles). The drawn queries go to
``DIR/closed_loop_unseen.queries.json``, the converted maps to ``DIR/maps/``. Then, as ``bench_executor.py``
does, ``arcnav eval DIR/closed_loop_unseen.yaml --out DIR/closed_loop_unseen.parquet --workers W`` runs in a
child process (its own progress, summary and figures; every run's log in ``DIR/closed_loop_unseen.logs/``),
and the benchmark's figures are printed from the table.

A run succeeds, as in ``bench_executor.py``, when the executor stopped (reached / finished) with the *true*
pose within the goal tolerance and no body collision (the table's ``success``). Prints per map and library:
runs, successes, success %, median cycles, total replans and each failure (query, seed, its kind as
``bench_executor.failure_kind`` names it, the reason's first 100 characters and the run's log); then per
library over all maps (and the held-out maps apart), also of the runs whose first plan was found (a
query no plan reaches is the planner's failure, counted in ``bench_unseen.py``, not the closed loop's),
against the goal (98 % of those), with the library, the
budget and the load average at the start and at the end beside the figures. Rows the table already holds
for these tasks are not run again (``--fresh`` starts a new table; ``--no-run`` only reports the table,
with the queries of the last run's ``queries.json``). ``--json`` writes the queries, every run's row and
the summaries.
"""
from __future__ import annotations

import argparse
import json
import math
import statistics
import sys
import time
import zlib
from collections import Counter
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np
from bench_executor import failure_kind  # noqa: E402
from bench_unseen import (  # noqa: E402
    TOL_THETA_RAD,
    TOL_XY_M,
    RectChecker,
    add_map_arguments,
    draw_queries,
    library_paths,
    select_entries,
)
from evalspec import load_line, load_template, sweep, write_spec  # noqa: E402
from unseen_maps import MapEntry, MapFileError, load_manifest, materialise  # noqa: E402

from arcnav.eval.table import write_result_rows

SPEC_NAME = "closed-loop-unseen"
STEM = "closed_loop_unseen"
GOAL_PCT = 98.0
DEFAULT_MAPS = "ros-real"
REASON_CHARS = 100


@dataclass(frozen=True)
class DrawnQuery:
    """One start/goal pair of one map (angles in radians), and the file the sweep reads the map from."""

    map: str          # the manifest's name
    family: str
    held_out: bool
    index: int        # the query's number on its map (0, 1, ...)
    path: str         # the materialised map file (absolute)
    sha256: str       # arcnav.eval's digest of it (a ROS YAML's image included): the table's map_sha256
    start: tuple[float, float, float]
    goal: tuple[float, float, float]

    @property
    def label(self) -> str:
        return f"{self.map} q{self.index}"


def draw_map_queries(entry: MapEntry, map_path: Path, libs: Mapping[str, Any], n: int, seed: int,
                     time_limit_s: float = 5.0, fp_caches: dict[str, dict] | None = None,
                     disk_cache: Any = None) -> list[DrawnQuery]:
    """``n`` queries on one map valid for every library, drawn as ``bench_unseen.run_map`` draws them."""
    from arcnav.collision.footprint import DEFAULT_MARGIN_M, bulk_half_extents  # noqa: PLC0415
    from arcnav.eval.task import file_digest  # noqa: PLC0415
    from arcnav.maps import load_map  # noqa: PLC0415
    from arcnav.planning.problem import PlannerOptions, PlanningContext  # noqa: PLC0415

    fp_caches = {} if fp_caches is None else fp_caches
    m = load_map(map_path)
    opts = PlannerOptions(time_limit_s=time_limit_s)
    ctxs, rects = [], []
    for name, lib in libs.items():
        ctx = PlanningContext(m, lib, opts, name, footprint_cache=fp_caches.setdefault(name, {}), disk_cache=disk_cache)
        ctx.prepare()
        ctxs.append(ctx)
        hl, hw = bulk_half_extents(lib, widen=True)
        rects.append(RectChecker(ctx.dfield, hl + DEFAULT_MARGIN_M, hw + DEFAULT_MARGIN_M, opts.disc_spacing_m))
    rng = np.random.default_rng([seed, zlib.crc32(entry.name.encode())])
    qs = draw_queries(m, ctxs, rects, n, rng)
    path = str(Path(map_path).resolve())
    digest = file_digest(path)
    return [DrawnQuery(entry.name, entry.family, entry.held_out, i, path, digest,
                       tuple(float(v) for v in q.start), tuple(float(v) for v in q.goal))  # type: ignore[arg-type]
            for i, q in enumerate(qs)]


def _pose_deg(p: Sequence[float]) -> list[float]:
    return [float(p[0]), float(p[1]), math.degrees(float(p[2]))]


def map_entry(q: DrawnQuery) -> dict[str, Any]:
    """The spec's ``maps`` entry of one query (``start`` / ``goal`` headings and ``goal_tol``'s angle in degrees)."""
    return {"path": q.path, "start": _pose_deg(q.start), "goal": _pose_deg(q.goal),
            "goal_tol": [TOL_XY_M, math.degrees(TOL_THETA_RAD)]}


def spec_library(name: str, path: Path) -> str:
    """How the spec names a library: ``default`` for the shipped one, else its file (absolute)."""
    return "default" if name == "default" else str(Path(path).resolve())


def build_spec(queries: Sequence[DrawnQuery], lib_files: Mapping[str, Path], seeds: int,
               turn_scale: float | None = None, noise: float | None = None) -> dict[str, Any]:
    """The sweep (module doc): one maps entry per query, the error model and limits of ``specs/executor.yaml``."""
    if not queries:
        raise ValueError("no queries: nothing to run")
    if seeds < 1:
        raise ValueError("seeds must be at least 1")
    tpl = load_template("executor")
    doc: dict[str, Any] = {
        "format": "arcnav.eval", "version": 1, "name": SPEC_NAME, "kind": "run",
        "maps": [map_entry(q) for q in queries],
        "planners": ["lattice"],
        "libraries": [spec_library(n, p) for n, p in lib_files.items()],
        "robots": ["sim"],
        "seeds": f"0-{seeds - 1}",
        "modes": ["closed"],
        "turn_scale": tpl["turn_scale"] if turn_scale is None else turn_scale,
        "noise": tpl["noise"] if noise is None else noise,
        "tracker": tpl["tracker"],
        "time_limit_s": tpl["time_limit_s"],
        "max_cycles": tpl["max_cycles"],
    }
    return doc


def library_digests(lib_files: Mapping[str, Path]) -> dict[str, str]:
    """{library_sha256 as the table has it: library name}."""
    from arcnav.eval.task import file_digest  # noqa: PLC0415

    return {file_digest(p): n for n, p in lib_files.items()}


def _qkey(sha: str, sx: float, sy: float, gx: float, gy: float) -> tuple[str, float, float, float, float]:
    return (str(sha), round(float(sx), 6), round(float(sy), 6), round(float(gx), 6), round(float(gy), 6))


def label_rows(rows: Sequence[Mapping[str, Any]], queries: Sequence[DrawnQuery],
               libs_by_digest: Mapping[str, str]) -> list[dict[str, Any]]:
    """The table rows of the drawn queries and libraries, each with ``bench_map``, ``bench_family``, ``bench_held_out``,
    ``bench_query`` and ``bench_library`` added (a row is matched by its map's digest, start and goal position and
    its library's digest); other rows are left out."""
    by_q = {_qkey(q.sha256, q.start[0], q.start[1], q.goal[0], q.goal[1]): q for q in queries}
    out = []
    for r in rows:
        q = by_q.get(_qkey(r["map_sha256"], r["start_x_m"], r["start_y_m"], r["goal_x_m"], r["goal_y_m"]))
        lib = libs_by_digest.get(str(r.get("library_sha256")))
        if q is None or lib is None:
            continue
        out.append({**r, "bench_map": q.map, "bench_family": q.family, "bench_held_out": q.held_out,
                    "bench_query": q.index, "bench_library": lib})
    return out


def select_rows(rows: Sequence[Mapping[str, Any]], doc: Mapping[str, Any], seeds: int) -> list[Mapping[str, Any]]:
    """The rows of this sweep's settings when the keys do not find them (arcnav's code changed since they ran):
    one per task (map, query, library, seed), the last finished."""
    want = {"spec": doc["name"], "kind": "run", "mode": "closed", "robot": "sim", "planner": "lattice"}
    best: dict[tuple[Any, ...], Mapping[str, Any]] = {}
    for r in rows:
        if any(r.get(k) != v for k, v in want.items()) or r.get("seed") is None or not (0 <= int(r["seed"]) < seeds):
            continue
        if (not math.isclose(float(r.get("turn_scale") or 0), float(doc["turn_scale"]))
                or not math.isclose(float(r.get("noise") or 0), float(doc["noise"]))
                or int(r.get("max_cycles") or 0) != int(doc["max_cycles"])
                or not math.isclose(float(r.get("time_limit_s") or 0), float(doc["time_limit_s"]))):
            continue
        k = (r["map_sha256"], r["start_x_m"], r["start_y_m"], r["goal_x_m"], r["goal_y_m"], r["library_sha256"], r["seed"])
        if k not in best or str(r.get("finished_at") or "") > str(best[k].get("finished_at") or ""):
            best[k] = r
    return list(best.values())


def _med(v: Sequence[float]) -> float:
    return statistics.median(v) if v else float("nan")


def is_error(r: Mapping[str, Any]) -> bool:
    """A task that could not run (a worker's problem, not the robot's or the planner's): counted apart."""
    return r.get("status") == "error"


def summarise(rows: Sequence[Mapping[str, Any]]) -> dict[str, Any]:
    """Runs (rows that ran), successes, success %, median cycles, total replans, the failures and the errors."""
    ran = [r for r in rows if not is_error(r)]
    ok = sum(1 for r in ran if r.get("success"))
    fails = [{"map": r.get("bench_map", r.get("map_name")), "query": r.get("bench_query", r.get("query")),
              "library": r.get("bench_library", r.get("library")), "seed": r.get("seed"), "kind": failure_kind(r),
              "status": r.get("status"), "reason": str(r.get("reason") or "")[:REASON_CHARS],
              "cycles": r.get("cycles"), "replans": r.get("replans"), "collisions": r.get("collisions"),
              "final_error_m": r.get("final_error_m"), "log_path": r.get("log_path"), "command": r.get("command")}
             for r in ran if not r.get("success")]
    fails.sort(key=lambda f: (str(f["map"]), str(f["query"]), str(f["library"]), int(f["seed"] or 0)))
    planned = [r for r in ran if r.get("plan_cycles") is not None]
    ok_planned = sum(1 for r in planned if r.get("success"))
    return {"runs": len(ran), "successes": ok, "success_pct": 100.0 * ok / len(ran) if ran else float("nan"),
            "planned_runs": len(planned), "planned_successes": ok_planned,
            "planned_success_pct": 100.0 * ok_planned / len(planned) if planned else float("nan"),
            "cycles_median": _med([float(r["cycles"]) for r in ran if r.get("cycles") is not None]),
            "replans": int(sum(int(r["replans"]) for r in ran if r.get("replans") is not None)),
            "collisions": sum(1 for r in ran if (r.get("collisions") or 0) > 0),
            "errors": len(rows) - len(ran), "failures": fails,
            "error_reasons": dict(Counter(str(r.get("reason") or "")[:REASON_CHARS] for r in rows if is_error(r)))}


def summary_line(label: str, lib: str, s: Mapping[str, Any], extra: str = "") -> str:
    pct = f"{s['success_pct']:5.1f} %" if s["runs"] else "    - "
    return (f"{label:26s} {lib:38s} {s['successes']:3d}/{s['runs']:<3d} {pct}  cycles median {s['cycles_median']:5.1f}  "
            f"replans {s['replans']:4d}" + (f"  ({s['errors']} could not run)" if s["errors"] else "") + extra)


def report(rows: Sequence[Mapping[str, Any]], lib_files: Mapping[str, Path], doc: Mapping[str, Any],
           loads: tuple[str, str], table: Path | None = None) -> tuple[list[str], dict[str, Any]]:
    """The benchmark's lines and summaries of labelled rows (:func:`label_rows`)."""
    from arcnav.eval.table import log_file  # noqa: PLC0415

    libs = list(lib_files)
    libname = {n: f"{n} ({Path(p).name})" for n, p in lib_files.items()}
    budget = f"budget {float(doc['time_limit_s']):g} s per (re)plan, {int(doc['max_cycles'])} cycles"
    lines = [f"{'map':26s} {'library':38s} success        (closed loop, sim robot, turn scale {doc['turn_scale']}, "
             f"noise {doc['noise']} x sigma, tracker {doc['tracker']}; {budget})"]
    out: dict[str, Any] = {"per_map": {}, "all": {}, "held_out": {}, "tuning_maps": {}}
    for mp in dict.fromkeys(str(r["bench_map"]) for r in rows):
        out["per_map"][mp] = {}
        for lib in libs:
            sel = [r for r in rows if r["bench_map"] == mp and r["bench_library"] == lib]
            if not sel:
                continue
            s = summarise(sel)
            out["per_map"][mp][lib] = s
            nq = len({r["bench_query"] for r in sel})
            held = " (held out)" if sel[0].get("bench_held_out") else ""
            lines.append(summary_line(mp + held, libname[lib], s, f"  {nq} queries"))
    lines += ["", f"per library (goal: success in at least {GOAL_PCT:g} % of seeded runs):"]
    held_rows = [r for r in rows if r.get("bench_held_out")]
    for label, key, sel_rows in (("tuning maps", "tuning_maps", [r for r in rows if not r.get("bench_held_out")]),
                                 ("held out", "held_out", held_rows), ("all", "all", list(rows))):
        if not sel_rows or (key != "all" and len(sel_rows) == len(rows)):
            continue
        for lib in libs:
            sel = [r for r in sel_rows if r["bench_library"] == lib]
            if not sel:
                continue
            s = summarise(sel)
            out[key][lib] = s
            nm = len({r["bench_map"] for r in sel})
            nq = len({(r["bench_map"], r["bench_query"]) for r in sel})
            goal = (f"; of the runs with a first plan {s['planned_successes']}/{s['planned_runs']}"
                    + (f" = {s['planned_success_pct']:.1f} %" if s["planned_runs"] else ""))
            if key == "all":
                met = s["planned_runs"] and s["planned_success_pct"] >= GOAL_PCT
                goal += f"  goal >= {GOAL_PCT:g} % (of those): {'met' if met else 'NOT met'}"
            lines.append(summary_line(f"{label} ({nm} maps, {nq} q)", libname[lib], s,
                                      f"  {budget}; {loads[0]} (start), {loads[1]} (end){goal}"))
    fails = [f for lib in libs for f in out["all"].get(lib, {}).get("failures", [])]
    errors: Counter[str] = Counter()
    for lib in libs:
        errors.update(out["all"].get(lib, {}).get("error_reasons", {}))
    if errors:
        lines += ["", f"could not run ({sum(errors.values())} tasks, status 'error': not counted as runs): "
                  + "; ".join(f"{n} x {k!r}" for k, n in errors.most_common())]
    lines += ["", f"failures ({len(fails)}):" if fails else "failures: none"]
    for f in sorted(fails, key=lambda f: (str(f["map"]), int(f["query"]), str(f["library"]), int(f["seed"] or 0))):
        lp = f.get("log_path")
        where = str(log_file(f, table)) if table is not None and lp else (str(lp) if lp else "no log")
        kind = "" if f["reason"].startswith(f["kind"]) else f"{f['kind']}: "   # the kind is the reason's start
        lines.append(f"  {f['map']} q{f['query']} {f['library']:8s} seed {f['seed']}: {kind}{f['reason']!r} "
                     f"[status {f['status']}, {f['cycles']} cycles, {f['replans']} replans, collisions {f['collisions']}, "
                     f"final error {_fmt(f['final_error_m'])} m]  log {where}")
    return lines, out


def _fmt(v: Any) -> str:
    return "-" if v is None or (isinstance(v, float) and math.isnan(v)) else f"{float(v):.3f}"


def table_rows(spec: Path, table: Path, doc: Mapping[str, Any], seeds: int) -> tuple[list[Mapping[str, Any]], str]:
    """This sweep's rows of the table: by the tasks' keys (``evalspec.rows_of_each``) or, when some are not found
    (arcnav changed since they ran), by their settings (:func:`select_rows`); and how they were found."""
    from arcnav.eval.spec import expand_each, load_spec  # noqa: PLC0415
    from arcnav.eval.table import read_rows  # noqa: PLC0415

    all_rows = read_rows(table)
    by_key = {str(r["key"]): r for r in all_rows}
    tasks = [t for g in expand_each(load_spec(spec)) for t in g]
    found: list[Mapping[str, Any]] = [by_key[t.key] for t in tasks if t.key in by_key]
    if len(found) == len(tasks):
        return found, f"all {len(tasks)} tasks found by key"
    alt = select_rows(all_rows, doc, seeds)
    if len(alt) > len(found):
        versions = sorted({str(r.get("arcnav_version")) for r in alt})
        return alt, (f"{len(found)} of {len(tasks)} tasks found by key (arcnav's code changed since the rows ran?); "
                     f"reporting {len(alt)} rows matched by settings, arcnav {', '.join(versions)}")
    return found, f"{len(found)} of {len(tasks)} tasks found by key"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=(__doc__ or "").split("\n")[0])
    add_map_arguments(ap, DEFAULT_MAPS, "comma-separated map names or families (default: ros-real)")
    ap.add_argument("--queries", type=int, default=3, help="queries per map")
    ap.add_argument("--seeds", type=int, default=5, help="seeds 0..N-1 of every run")
    ap.add_argument("--seed", type=int, default=0, help="seed of the queries (as bench_unseen's --seed)")
    ap.add_argument("--libraries", default="gm,default", help="gm, default or library files, comma-separated")
    ap.add_argument("--turn-scale", type=float, default=None, help="the robot turns F x the library (executor.yaml: 1.2)")
    ap.add_argument("--noise", type=float, default=None, help="noise, K x the library's sigma (executor.yaml: 1.0)")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--out", type=Path, default=Path("/tmp/arcnav-bench"))
    ap.add_argument("--fresh", action="store_true", help=f"start a new table (delete DIR/{STEM}.parquet first)")
    ap.add_argument("--no-run", action="store_true", help="run nothing: report the table for the queries of the last run")
    ap.add_argument("--json", type=Path, default=None, help="write the queries, every run's row and the summaries here")
    a = ap.parse_args(argv)
    if a.queries < 1 or a.seeds < 1:
        ap.error("--queries and --seeds must be at least 1")
    out: Path = a.out
    spec_path = out / f"{STEM}.yaml"
    table = out / f"{STEM}.parquet"
    qfile = out / f"{STEM}.queries.json"
    load0 = load_line()
    t0 = time.perf_counter()
    lib_files = library_paths(a.libraries)
    if a.no_run:
        if not qfile.is_file():
            print(f"bench_closed_loop_unseen: {qfile}: no queries (run without --no-run first)", file=sys.stderr)
            return 2
        queries = [DrawnQuery(**{**d, "start": tuple(d["start"]), "goal": tuple(d["goal"])})
                   for d in json.loads(qfile.read_text())["queries"]]
    else:
        try:
            entries = select_entries(load_manifest(a.manifest), a.maps, a.held_out)
        except (OSError, ValueError) as exc:
            print(f"bench_closed_loop_unseen: {exc}", file=sys.stderr)
            return 2
        if not entries:
            print("bench_closed_loop_unseen: no maps selected", file=sys.stderr)
            return 2
        paths = {}
        for e in entries:   # every fetched file first: a missing or changed one stops the run before anything else
            try:
                paths[e.name] = materialise(e, a.maps_dir, out / "maps")
            except MapFileError as exc:
                print(f"bench_closed_loop_unseen: {exc}", file=sys.stderr)
                return 2
        from arcnav.cache import DiskCache  # noqa: PLC0415
        from arcnav.primitives.library import load_library  # noqa: PLC0415

        libs = {n: load_library(p) for n, p in lib_files.items()}
        disk = DiskCache.default(enabled=True)
        fp: dict[str, dict] = {}
        queries = []
        print(f"drawing {a.queries} queries on each of {len(entries)} maps ({', '.join(e.name for e in entries)}), "
              f"seed {a.seed}, valid for {', '.join(lib_files)}; {load0}", flush=True)
        for e in entries:
            tq = time.perf_counter()
            qs = draw_map_queries(e, paths[e.name], libs, a.queries, a.seed, fp_caches=fp, disk_cache=disk)
            queries += qs
            print(f"  {e.name} ({e.family}{', held out' if e.held_out else ''}): {len(qs)} queries "
                  f"({time.perf_counter() - tq:.1f} s)" + "".join(
                      f"\n    q{q.index} start {_pose_deg(q.start)[0]:.2f} {_pose_deg(q.start)[1]:.2f} {_pose_deg(q.start)[2]:.1f} deg"
                      f"  goal {_pose_deg(q.goal)[0]:.2f} {_pose_deg(q.goal)[1]:.2f} {_pose_deg(q.goal)[2]:.1f} deg"
                      f"  {math.hypot(q.goal[0] - q.start[0], q.goal[1] - q.start[1]):.1f} m" for q in qs), flush=True)
        out.mkdir(parents=True, exist_ok=True)
        qfile.write_text(json.dumps({"seed": a.seed, "queries_per_map": a.queries, "queries": [asdict(q) for q in queries]},
                                    indent=1) + "\n")
    try:
        doc = build_spec(queries, lib_files, a.seeds, a.turn_scale, a.noise)
    except ValueError as exc:
        print(f"bench_closed_loop_unseen: {exc}", file=sys.stderr)
        return 2
    spec = write_spec(doc, spec_path)
    n_tasks = len(queries) * len(lib_files) * a.seeds
    print(f"libraries {', '.join(f'{n} ({p})' for n, p in lib_files.items())}; {len(queries)} queries x "
          f"{len(lib_files)} libraries x {a.seeds} seeds = {n_tasks} closed-loop runs; spec {spec}; " + load_line(), flush=True)
    code = sweep(spec, table, a.workers, a.fresh, a.no_run)
    if code is not None:
        return code
    rows, how = table_rows(spec, table, doc, a.seeds)
    labelled = label_rows(rows, queries, library_digests(lib_files))
    load1 = load_line()
    loads = (load0, load1) if not a.no_run else (f"{load0} now (--no-run: the rows ran earlier, at their own load)", load1)
    lines, summ = report(labelled, lib_files, doc, loads, table)
    print()
    print("\n".join(lines))
    span = sorted(str(r.get("finished_at")) for r in labelled if r.get("finished_at"))
    print(f"\n{len(labelled)} runs ({how}){', finished ' + span[0] + ' .. ' + span[-1] if span else ''}; table {table}; "
          f"total {time.perf_counter() - t0:.0f} s")
    if a.json:
        write_result_rows(a.json, labelled, args={k: str(v) for k, v in vars(a).items()}, spec=doc,
                          libraries={k: str(v) for k, v in lib_files.items()}, queries=[asdict(q) for q in queries],
                          load_start=load0, load_end=load1, wall_s=time.perf_counter() - t0, summaries=summ)
    return 0


if __name__ == "__main__":
    sys.exit(main())
