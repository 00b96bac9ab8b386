"""Closed loop vs open loop on the shipped scenarios, over seeds, with a systematic model error.

Usage (from the repository root)::

    python benchmarks/bench_executor.py [--seeds 20] [--turn-scale 1.2] [--noise 1.0] [--maps maps/*.yaml]

For every shipped ``maps/*.yaml`` scenario the lattice planner plans once with
the default library; then, for each seed, the same plan is run on the
simulated robot (library sigma x ``--noise`` per cycle, the robot turning
``--turn-scale`` x what the library says, tracker 1 cm / 1 deg) twice:
open loop (the plan's controls replayed, observations ignored) and closed loop
(estimate, A3 correction, replanning). The true world is the planning map.
Prints per map and mode: success rate (true pose within the goal tolerance,
no body collision), median final true position error, median cycles, total
replans, median per-cycle executor step time (ms, cycles with no replan) and
median replanning time (ms); then the same over all maps, and the ratio of the
closed loop's median step time to the open loop's (same process). Failures are
listed by kind (a body collision with the world, the true pose outside the
tolerance although the executor stopped, or the executor's reason).
"""
from __future__ import annotations

import argparse
import glob
import math
import statistics
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--seeds", type=int, default=20)
    ap.add_argument("--turn-scale", type=float, default=1.2)
    ap.add_argument("--noise", type=float, default=1.0)
    ap.add_argument("--maps", nargs="*", default=sorted(glob.glob(str(ROOT / "maps" / "*.yaml"))))
    args = ap.parse_args(argv)

    from arcnav.execution.runner import run
    from arcnav.execution.step import ExecEnv, ExecutorOptions, start
    from arcnav.maps import load_map
    from arcnav.planning.planner import plan_query
    from arcnav.planning.problem import PlannerOptions, Query
    from arcnav.primitives.library import default_library_path, load_library
    from arcnav.robot.simulated import SimulatedRobot

    lib_path = default_library_path()
    lib = load_library(lib_path)
    modes = {"open": ExecutorOptions(open_loop=True), "closed": ExecutorOptions()}
    rows = []
    agg: dict[str, dict[str, list]] = {m: {"ok": [], "err": [], "cycles": [], "replans": [], "step": [], "plan": []}
                                       for m in modes}
    print(f"library {Path(lib_path).name}, turn scale {args.turn_scale}, noise {args.noise} x sigma, "
          f"{args.seeds} seeds", flush=True)
    for mp in args.maps:
        m = load_map(mp)
        sc = m.scenario
        env = ExecEnv(m, lib, PlannerOptions(), map_name=mp, library_name=str(lib_path))
        q = Query(sc.start, sc.goal, sc.goal_tol_xy_m, min(sc.goal_tol_theta_rad, math.pi))
        plan = plan_query(env.context(()), q)
        for mode, opts in modes.items():
            res_ok, res_err, res_cyc, res_rep, steps, plans = [], [], [], [], [], []
            why: dict[str, int] = {}
            for seed in range(args.seeds):
                bot = SimulatedRobot(m, lib, np.random.default_rng(seed), sc.start, noise=args.noise,
                                     turn_scale=args.turn_scale)
                res = run(bot, start(plan, opts), env, opts)
                fin = res.final
                res_ok.append(bool(fin["true_reached"]) and bot.collisions == 0)
                if not res_ok[-1]:
                    k = ("collision" if bot.collisions else "") or \
                        ("true pose outside the tolerance" if fin["status"] in ("reached", "finished") else fin["reason"][:60])
                    why[k] = why.get(k, 0) + 1
                res_err.append(fin["true_error"]["xy_m"])
                res_cyc.append(fin["cycles"])
                res_rep.append(fin["replans"])
                for r in res.records:
                    if r["replanned"] and r["planning_time_s"] is not None:
                        plans.append(r["planning_time_s"])
                    else:
                        steps.append(r["step_time_s"])
            a = agg[mode]
            a["ok"] += res_ok
            a["err"] += res_err
            a["cycles"] += res_cyc
            a["replans"] += res_rep
            a["step"] += steps
            a["plan"] += plans
            rows.append((Path(mp).stem, mode, res_ok, res_err, res_cyc, res_rep, steps, plans))
            print(_row(Path(mp).stem, mode, res_ok, res_err, res_cyc, res_rep, steps, plans), flush=True)
            if why:
                print("    failures: " + "; ".join(f"{n} x {k}" for k, n in sorted(why.items(), key=lambda kv: -kv[1])))
    print()
    print("all maps:")
    for mode, a in agg.items():
        print(_row("all", mode, a["ok"], a["err"], a["cycles"], a["replans"], a["step"], a["plan"]))
    so, sc_ = statistics.median(agg["open"]["step"]), statistics.median(agg["closed"]["step"])
    print(f"closed / open median step time: {sc_ / so:.1f} x ({1e3 * sc_:.2f} ms vs {1e3 * so:.3f} ms)")
    return 0


def _med(v: list) -> float:
    return statistics.median(v) if v else float("nan")


def _row(name, mode, ok, err, cyc, rep, steps, plans) -> str:
    return (f"{name:16s} {mode:6s} success {sum(ok):3d}/{len(ok):<3d} final error median {_med(err):6.3f} m  "
            f"cycles median {_med(cyc):5.1f}  replans {sum(rep):4d}  step {1e3 * _med(steps):7.2f} ms  "
            f"replanning {1e3 * _med(plans):8.1f} ms ({len(plans)} replans)")


if __name__ == "__main__":
    t0 = time.perf_counter()
    code = main()
    print(f"({time.perf_counter() - t0:.0f} s)", file=sys.stderr)
    sys.exit(code)
