"""Command-line latency: wall time from process start to exit, as a user at a shell sees it.

Usage (from the repository root)::

    python benchmarks/bench_cli.py [--runs 5]

Each figure is the median of ``--runs`` fresh processes (``python -m arcnav.cli.main ...``, the
same code as the ``arcnav`` script), with the preparation cache in a temporary directory
(``ARCNAV_CACHE_DIR``) so the first call really is cold:

* ``arcnav --help``;
* ``arcnav plan maps/wall_corner.yaml``: the first call (empty cache, so it prepares and stores the
  swept footprints), later calls (cache warm), and ``--no-cache`` (every call prepares: the baseline,
  run in the same session, against which the first call must be no slower);
* ``arcnav plan`` on a 600 x 400 cell (30 x 20 m at 0.05 m/cell) generated building floor, ROS YAML + PGM,
  a query across a door, cache warm, with the planning time the plan reports;
* ``arcnav serve`` on the same floor: the time per request once the map is prepared (the replan cost).

Prints each figure, its goal (issue 13: ``--help`` <= 0.3 s; wall_corner warm <= 1.0 s, cold no slower
than ``--no-cache``; the 600 x 400 map warm <= 1.5 s for a plan found in about 0.3 s) and whether it is
met, with each child's CPU time (user + system), which the machine's load hardly changes: wall-clock
on a loaded machine is the CPU time stretched by the load. Children run with bytecode writing on (as a
user's Python does; ``PYTHONDONTWRITEBYTECODE`` set here would make every call compile arcnav).
"""
from __future__ import annotations

import argparse
import json
import math
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]


_CPU: list[float] = []   # CPU seconds (user + system) of each child, in order: the load-independent figure


def _wall(args: list[str], env: dict[str, str], stdin: str | None = None) -> tuple[float, str]:
    r0 = resource.getrusage(resource.RUSAGE_CHILDREN)
    t = time.perf_counter()
    p = subprocess.run([sys.executable, "-m", "arcnav.cli.main", *args], cwd=ROOT, env=env, capture_output=True,
                       text=True, input=stdin, check=False)
    dt = time.perf_counter() - t
    r1 = resource.getrusage(resource.RUSAGE_CHILDREN)
    _CPU.append((r1.ru_utime - r0.ru_utime) + (r1.ru_stime - r0.ru_stime))
    if p.returncode != 0:
        raise SystemExit(f"arcnav {' '.join(args)} failed ({p.returncode}): {p.stderr.strip()}")
    return dt, p.stdout


def _timed(args: list[str], env: dict[str, str]) -> tuple[float, float]:
    w, _ = _wall(args, env)
    return w, _CPU[-1]


def _floor_600x400(out: Path) -> tuple[Path, tuple[float, float, float], tuple[float, float, float]]:
    """A generated floor cropped/padded to exactly 600 x 400 cells, and a door-crossing query the planner solves."""
    from dataclasses import replace  # noqa: PLC0415

    from arcnav.maps import load_map  # noqa: PLC0415
    from arcnav.maps.floorplan import door_queries, generate_floor, write_ros_map  # noqa: PLC0415
    from arcnav.planning.problem import PlannerOptions, PlanningContext  # noqa: PLC0415
    from arcnav.primitives.library import default_library_path, load_library  # noqa: PLC0415

    f = generate_floor(7, cols=4, rows=3, room_m=(6.5, 6.8))
    occ = np.ones((400, 600), dtype=bool)
    h, w = min(400, f.occupied.shape[0]), min(600, f.occupied.shape[1])
    occ[:h, :w] = f.occupied[:h, :w]
    rooms = tuple(r for r in f.rooms if r.x1 < 600 * f.resolution_m - 0.3 and r.y1 < 400 * f.resolution_m - 0.3)
    f = replace(f, occupied=occ, rooms=rooms)
    path = write_ros_map(f, out / "floor_600x400.yaml")
    m = load_map(path)
    ctx = PlanningContext(m, load_library(default_library_path()), PlannerOptions())
    ctx.prepare()
    rng = np.random.default_rng(0)
    qs = door_queries(f, rng, 6, fits=ctx.fits_at)
    far = max(qs, key=lambda q: math.hypot(q[0][0] - q[1][0], q[0][1] - q[1][1]))   # the longest crossing
    return path, far[0], far[1]


def _fmt(p: tuple[float, float, float]) -> str:
    return f"{p[0]:.3f},{p[1]:.3f},{math.degrees(p[2]):.1f}"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--runs", type=int, default=5)
    args = ap.parse_args(argv)
    n = max(1, args.runs)
    print(f"load average {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores; medians of {n} processes")
    rows: list[tuple[str, float, float, str, bool]] = []
    with tempfile.TemporaryDirectory(prefix="arcnav-bench-cli-") as tmp:
        env = dict(os.environ, ARCNAV_CACHE_DIR=str(Path(tmp) / "cache"), PYTHONPATH=str(ROOT))
        env.pop("COLUMNS", None)
        env.pop("PYTHONDONTWRITEBYTECODE", None)   # a user's Python keeps bytecode: compiling every module costs 0.3 s
        _wall(["--help"], env)                      # writes the bytecode (the install's first run)
        helps = [_timed(["--help"], env) for _ in range(n)]
        h = statistics.median(w for w, _ in helps)
        rows.append(("arcnav --help", h, statistics.median(c for _, c in helps), "<= 0.3 s", h <= 0.3))

        wc = ["plan", "maps/wall_corner.yaml"]
        cold, warm, nocache = [], [], []
        for i in range(n):   # each round: a cold first call, then a warm one, then --no-cache
            env_i = dict(env, ARCNAV_CACHE_DIR=str(Path(tmp) / f"cache{i}"))
            cold.append(_timed(wc, env_i))
            warm.append(_timed(wc, env_i))
            nocache.append(_timed([*wc, "--no-cache"], env_i))

        def med(xs: list[tuple[float, float]], k: int) -> float:
            return statistics.median(x[k] for x in xs)

        c, w_, nc = med(cold, 0), med(warm, 0), med(nocache, 0)
        rows.append(("plan wall_corner, first call (cold cache)", c, med(cold, 1), f"<= --no-cache ({nc:.2f} s)",
                     c <= nc * 1.05))
        rows.append(("plan wall_corner, second call (warm cache)", w_, med(warm, 1), "<= 1.0 s", w_ <= 1.0))
        rows.append(("plan wall_corner, --no-cache (baseline)", nc, med(nocache, 1), "", True))

        path, s, g = _floor_600x400(Path(tmp))
        big = ["plan", str(path), "--start", _fmt(s), "--goal", _fmt(g), "--goal-tol", "0.3,any"]  # any heading, asked
        _wall(big, env)   # fills the cache for this map's options (the library's footprints are shared)
        big_runs, plan_ts = [], []
        for _ in range(n):
            jf = Path(tmp) / "big.json"
            big_runs.append(_timed([*big, "--json", str(jf)], env))
            plan_ts.append(float(json.loads(jf.read_text())["planning_time_s"]))
        b, pt = med(big_runs, 0), statistics.median(plan_ts)
        rows.append((f"plan 600x400 floor, warm (plan found in {pt:.2f} s)", b, med(big_runs, 1), "<= 1.5 s", b <= 1.5))

        req = json.dumps({"start": list(s), "goal": list(g), "goal_tolerance": {"xy_m": 0.3, "any_heading": True}})
        _, out = _wall(["serve", str(path)], env, stdin="\n".join([req] * (2 * n + 1)) + "\n")
        resp = [json.loads(x) for x in out.splitlines()[1:]]
        per = statistics.median(r["wall_s"] for r in resp[1:])
        rows.append(("serve 600x400 floor, per request once prepared", per, float("nan"), "",
                     all(r["status"] == "solved" for r in resp)))

    print(f"{'':52s} {'wall s':>8s} {'cpu s':>7s}  goal (wall)")
    for name, v, cpu, goal, ok in rows:
        print(f"{name:52s} {v:8.3f} {cpu:7.3f}  {goal:24s} {'met' if ok else 'NOT met' if goal else ''}")
    return 0 if all(r[-1] for r in rows) else 1


if __name__ == "__main__":
    sys.exit(main())
