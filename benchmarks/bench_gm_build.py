"""Benchmark: the full primitive-library build vs a naive per-instant scipy solver.

Run from the repository root::

    python benchmarks/bench_gm_build.py [--repeats 3] [--naive-instants 400] [--normal-load equal|static]

Prints the median wall time of the full build (3 k1 x 41 A3 x 2 directions at
>= 360 steps per cycle, the shipped robophysical library), the time of a naive
build that solves every instant with its own ``scipy.optimize.minimize`` call
(measured on a sample of instants of the same build and scaled to the full
instant count; the naive full build would take tens of minutes), and the ratio.
Also the batched solver alone on the same sample, so the per-instant ratio of
the two solvers is measured like with like. The build runs with the gait's own
normal-load model, and (for comparison, in the same process) with the other of
``equal`` / ``static``; ``--normal-load`` overrides the first.
"""
from __future__ import annotations

import argparse
import math
import os
import statistics
import time

import numpy as np

from arcnav.gm import default_gait, get_robot  # noqa: E402
from arcnav.gm.forces import solve_body_velocity, solve_body_velocity_scipy  # noqa: E402
from arcnav.gm.integrate import effective_steps, foot_problem  # noqa: E402
from arcnav.gm.shape import shape_bases, three_wave_path  # noqa: E402
from arcnav.primitives.build import build_library  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--naive-instants", type=int, default=400)
    ap.add_argument("--robot", default="robophysical")
    ap.add_argument("--normal-load", choices=("equal", "static"), default=None,
                    help="load model of the timed build (default: the shipped gait's)")
    args = ap.parse_args()

    robot = get_robot(args.robot)
    gait = default_gait(robot)
    if args.normal_load is not None:
        gait = gait.with_(normal_load=args.normal_load)
    a3 = np.arange(-20, 20.5, 1)
    k1s = (0.0, 0.2, 0.4)
    dirs = ("forward", "backward")
    S = effective_steps(360, 33)
    n_cases = len(a3) * len(k1s) * len(dirs)
    n_instants = n_cases * S
    print(f"robot {robot.name}: {n_cases} primitives x {S} steps = {n_instants} instants "
          f"(cpu_count={os.cpu_count()}, load average {os.getloadavg()[0]:.2f})")

    build_library(robot, gait, a3_deg=a3[:3], k1_values=(0.0,), steps_per_cycle=64)  # warm-up
    times, cpu = [], []
    for _ in range(args.repeats):
        t0, c0 = time.perf_counter(), time.process_time()
        lib = build_library(robot, gait, a3_deg=a3, k1_values=k1s, directions=dirs, steps_per_cycle=360,
                            poses_per_cycle=33)
        times.append(time.perf_counter() - t0)
        cpu.append(time.process_time() - c0)
    t_build = statistics.median(times)
    assert len(lib) == n_cases
    print(f"full build (batched Newton, {gait.normal_load} loads): median {t_build:.2f} s wall over {args.repeats} runs "
          f"({', '.join(f'{t:.2f}' for t in times)}); median CPU time {statistics.median(cpu):.2f} s "
          "(all threads; wall time is longer when other processes share the cores)")
    other = gait.with_(normal_load="static" if gait.normal_load == "equal" else "equal")
    t_other, c_other = [], []
    for _ in range(args.repeats):
        t0, c0 = time.perf_counter(), time.process_time()
        build_library(robot, other, a3_deg=a3, k1_values=k1s, directions=dirs, steps_per_cycle=360, poses_per_cycle=33)
        t_other.append(time.perf_counter() - t0)
        c_other.append(time.process_time() - c0)
    print(f"same build with {other.normal_load} loads: median {statistics.median(t_other):.2f} s wall, CPU "
          f"{statistics.median(c_other):.2f} s; {gait.normal_load} / {other.normal_load} wall ratio "
          f"{t_build / statistics.median(t_other):.2f}")

    # a sample of the build's own instants, spread over cases and phases
    rng = np.random.default_rng(0)
    n = args.naive_instants
    ps, us, ws = [], [], []
    mid = (np.arange(S) + 0.5) * 2 * np.pi / S
    for _ in range(n):
        a = math.radians(float(rng.choice(a3)))
        k1 = float(rng.choice(k1s))
        d = str(rng.choice(dirs))
        i = int(rng.integers(S))
        w, dw = three_wave_path(gait, a, d, mid[i:i + 1])
        p, u, wt = foot_problem(robot, gait, shape_bases(robot.n_segments, gait.k0, k1), w, dw)
        ps.append(p)
        us.append(u)
        ws.append(wt)
    p, u, wt = np.concatenate(ps), np.concatenate(us), np.concatenate(ws)
    t0 = time.perf_counter()
    xi_naive = solve_body_velocity_scipy(p, u, wt, eps_rel=gait.solver_eps_rel)
    t_naive_sample = time.perf_counter() - t0
    t0 = time.perf_counter()
    xi_fast = solve_body_velocity(p, u, wt, eps_rel=gait.solver_eps_rel)
    t_fast_sample = time.perf_counter() - t0
    err = float(np.abs(xi_naive - xi_fast).max() / np.abs(xi_fast).max())
    per_naive = t_naive_sample / n
    t_naive_full = per_naive * n_instants
    print(f"naive scipy.optimize.minimize per instant: {per_naive * 1e3:.2f} ms "
          f"(measured on {n} instants, {t_naive_sample:.1f} s); batched solver on the same sample: "
          f"{t_fast_sample * 1e3:.1f} ms; max relative difference {err:.1e}")
    print(f"naive full build (solver only, scaled to {n_instants} instants): {t_naive_full:.0f} s")
    print(f"speed-up full build vs naive: {t_naive_full / t_build:.0f}x")
    print(f"under 5 s: median {'yes' if t_build < 5.0 else 'NO'}, fastest run {'yes' if min(times) < 5.0 else 'NO'} "
          f"({min(times):.2f} s), CPU {'yes' if statistics.median(cpu) < 5.0 else 'NO'}; "
          f"at least 20x: {'yes' if t_naive_full / t_build >= 20 else 'NO'}")


if __name__ == "__main__":
    main()
