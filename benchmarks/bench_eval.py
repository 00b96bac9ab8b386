"""arcnav eval: the same seeded sweep in this process, then on a LocalCluster of 1 and of 2 workers (and more).

Usage (from the repository root)::

    python benchmarks/bench_eval.py [--seeds 8] [--maps maps/*.yaml] [--workers 1,2] [--repeats 3] [--kind run] [--warm]
    python benchmarks/bench_eval.py --overhead 100 [--workers 1,2]   # the dispatch's own cost per task

The sweep is closed-loop runs (``--kind run``: every map's scenario x seeds, turn scale 1.2, the sim robot)
or lattice + OMPL plans (``--kind plan``). Each configuration runs it ``--repeats`` times into a fresh
table, with a fresh cluster each time, and a cold preparation cache (``ARCNAV_CACHE_DIR``) each time, so every time includes
what a new sweep pays (reading the maps, building the planning contexts: workers that need the same
missing preparation at once build a share each, and those that need it later read it from the disk cache) but not the
cluster's start-up (printed apart). ``--warm`` fills one cache first (one untimed sweep in this process) and
times every run on it: the second sweep a user runs on the same maps and libraries.
Prints the median wall time of each, the tasks per second, and the ratios: speed-up of N workers over
1 worker and over the in-process baseline (all measured in this process, one after another). Every
configuration must give the same outcome rows (the seeded tasks do not depend on where they ran):
the script checks it and says so. Besides the ratio of the medians it prints the median of the
per-repeat ratios (each repeat runs every configuration in turn, so a slow minute of the machine
lands on all of them). ``--overhead N`` times N tasks that only sleep 50 ms on each cluster size
instead: what the sweep's dispatch costs per task beyond the task (submit, result, row). The load
average is printed before and after, and the speed-up the cores allow at that moment (the same
pure-Python loop on 1 and on N processes): on a shared machine the sweep's ratio is only as good as
the cores that were free.
"""
from __future__ import annotations

import argparse
import glob
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]


def _spin(n: int) -> int:
    s = 0
    for i in range(n):
        s += i * i
    return s


def machine_parallelism(n: int = 2, work: int = 6_000_000) -> float:
    """How much faster ``n`` processes did ``n`` equal pure-Python loops than one process did them in turn, now:
    the speed-up the cores allow at this moment (about n on an idle machine, less when others hold the cores)."""
    import multiprocessing as mp

    t0 = time.perf_counter()
    for _ in range(n):
        _spin(work)
    serial = time.perf_counter() - t0
    with mp.get_context("spawn").Pool(n) as pool:
        pool.map(_spin, [work // 10] * n)   # start-up outside the timing
        t0 = time.perf_counter()
        pool.map(_spin, [work] * n)
        par = time.perf_counter() - t0
    return serial / par


def _sleep_task(t: Any) -> Any:
    from arcnav.eval.task import TaskResult

    time.sleep(0.05)
    return TaskResult({**t.params(), "status": "ok"})


def overhead(tasks: list[Any], sizes: list[int], repeats: int) -> int:
    """What the dispatch costs per task beyond the task: N tasks of 50 ms on each cluster size (medians)."""
    from arcnav.eval.engine import connect, run_sweep
    from arcnav.eval.table import ResultTable

    with tempfile.TemporaryDirectory() as tmp:
        for n in sizes:
            walls = []
            cluster = connect(workers=n)
            try:
                for rep in range(repeats):
                    with ResultTable.open(Path(tmp) / f"o{n}-{rep}.parquet") as tab:
                        t0 = time.perf_counter()
                        run_sweep(tasks, tab, cluster, fn=_sleep_task)
                        walls.append(time.perf_counter() - t0)
            finally:
                cluster.close()
            wall = statistics.median(walls)
            print(f"  {n} worker{'s' if n != 1 else ''}: {len(tasks)} tasks of 50 ms in {wall:.2f} s (median of {repeats}): "
                  f"{1000 * (wall * n / len(tasks) - 0.05):.1f} ms per task beyond the task", flush=True)
    return 0


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--kind", choices=("run", "plan"), default="run")
    ap.add_argument("--seeds", type=int, default=8)
    ap.add_argument("--maps", nargs="*", default=sorted(glob.glob(str(ROOT / "maps" / "*.yaml"))))
    ap.add_argument("--workers", default="1,2", help="comma-separated LocalCluster sizes")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--no-baseline", action="store_true", help="skip the in-process run")
    ap.add_argument("--warm", action="store_true",
                    help="a warm preparation cache (filled once before the timings, as for a user's second sweep) "
                         "instead of a cold one per run")
    ap.add_argument("--overhead", type=int, default=0, metavar="N",
                    help="time N tasks that only sleep 50 ms instead (the dispatch's cost per task)")
    args = ap.parse_args(argv)

    from arcnav.eval.engine import connect, run_sweep
    from arcnav.eval.spec import expand, sweep_from_dict
    from arcnav.eval.table import ResultTable, outcome

    spec: dict = {"kind": args.kind, "maps": args.maps, "seeds": f"0-{args.seeds - 1}"}
    if args.kind == "run":
        spec["turn_scale"] = [1.2]
    else:
        spec["planners"] = ["lattice", "ompl-rrtconnect"]
    sizes = [int(x) for x in args.workers.split(",")]
    if args.overhead:
        maps = args.maps[:1]
        print(f"{args.overhead} tasks of 50 ms; {os.cpu_count()} cores; load average {os.getloadavg()[0]:.2f}", flush=True)
        return overhead(expand(sweep_from_dict({"kind": "run", "maps": maps, "seeds": f"0-{args.overhead - 1}"},
                                               "bench_eval", ROOT)), sizes, args.repeats)
    tasks = expand(sweep_from_dict(spec, "bench_eval", ROOT))
    print(f"{len(tasks)} {args.kind} tasks ({len(args.maps)} maps x {args.seeds} seeds); {os.cpu_count()} cores; "
          f"load average {os.getloadavg()[0]:.2f}", flush=True)

    par = [machine_parallelism(max(sizes))]
    print(f"the cores allow {par[0]:.2f}x on {max(sizes)} processes now (pure-Python loops, same process)", flush=True)
    results: dict[str, list[float]] = {}
    outcomes: dict[str, dict] = {}
    configs = ([] if args.no_baseline else ["in-process"]) + [f"{n} worker{'s' if n != 1 else ''}" for n in sizes]
    with tempfile.TemporaryDirectory() as tmp:
        if args.warm:
            os.environ["ARCNAV_CACHE_DIR"] = tempfile.mkdtemp(prefix="cache-", dir=tmp)
            with ResultTable.open(Path(tmp) / "warm-up.parquet") as tab:
                run_sweep(tasks, tab, None)
            print("preparation cache filled (not timed)", flush=True)
        for rep in range(args.repeats):
            for cfg in configs:
                table_path = Path(tmp) / f"{cfg.replace(' ', '_')}-{rep}.parquet"
                # a cold preparation cache for each run (the workers inherit it): no configuration reads what an
                # earlier one built
                if not args.warm:
                    os.environ["ARCNAV_CACHE_DIR"] = tempfile.mkdtemp(prefix="cache-", dir=tmp)
                cluster = None
                t_start = 0.0
                if cfg != "in-process":
                    t0 = time.perf_counter()
                    cluster = connect(workers=int(cfg.split()[0]))
                    t_start = time.perf_counter() - t0
                try:
                    with ResultTable.open(table_path) as tab:
                        t0 = time.perf_counter()
                        st = run_sweep(tasks, tab, cluster)
                        wall = time.perf_counter() - t0
                        rows = dict(tab.rows)
                finally:
                    if cluster is not None:
                        cluster.close()
                if st.errors:
                    print(f"  {cfg}: {st.errors} task(s) could not run, e.g. "
                          f"{next(r['reason'] for r in rows.values() if r['status'] == 'error')}", file=sys.stderr)
                    return 1
                results.setdefault(cfg, []).append(wall)
                outcomes.setdefault(cfg, {k: outcome(r) for k, r in rows.items()})
                print(f"  repeat {rep + 1}: {cfg:>10}: {wall:7.2f} s ({len(tasks) / wall:5.2f} tasks/s)"
                      + (f", cluster start-up {t_start:.2f} s" if cluster is not None else "")
                      + f"; load average {os.getloadavg()[0]:.2f}", flush=True)

    ref = next(iter(outcomes.values()))
    same = all(o == ref for o in outcomes.values())
    med = {c: statistics.median(v) for c, v in results.items()}
    print(f"\nmedian wall time of {args.repeats} repeat(s), {len(tasks)} tasks:")
    one = med.get("1 worker")
    base = med.get("in-process")
    for c, m in med.items():
        extra = []
        if one is not None and c != "1 worker" and c != "in-process":
            extra.append(f"{one / m:.2f}x 1 worker")
        if base is not None and c != "in-process":
            extra.append(f"{base / m:.2f}x in-process")
        print(f"  {c:>10}: {m:7.2f} s  {len(tasks) / m:5.2f} tasks/s  " + ", ".join(extra))
    if "1 worker" in results:
        for c, v in results.items():
            if c not in ("1 worker", "in-process"):
                ratios = [a / b for a, b in zip(results["1 worker"], v, strict=True)]
                print(f"  {c:>10}: {statistics.median(ratios):.2f}x 1 worker, the median of the repeats' ratios "
                      f"({', '.join(f'{r:.2f}' for r in ratios)})")
    par.append(machine_parallelism(max(sizes)))
    print(f"the cores allowed {par[0]:.2f}x before and {par[1]:.2f}x after the sweeps on {max(sizes)} processes")
    print(f"identical outcome rows in every configuration: {'yes' if same else 'NO'}")
    print(f"load average at the end {os.getloadavg()[0]:.2f} (1 min)")
    return 0 if same else 1


if __name__ == "__main__":
    sys.exit(main())
