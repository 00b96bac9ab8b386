"""Speed of the MuJoCo plant: real-time factor of a gait cycle with everything a run needs.

Usage (from the repository root)::

    python benchmarks/bench_physics_speed.py [--cycles 5] [--repeats 3] [--timestep-s 0.002]

Measured in one process (one thread), median over ``--repeats`` runs of ``--cycles`` gait cycles
(4 s each) of the A3 = 10 deg gait:

* **bare physics**: ``mujoco.mj_step`` of the same model with the joint targets written into
  ``ctrl`` at 50 Hz from a precomputed table (no servo layer, no Python per tick beyond that);
* **full stack**: ``DynamixelRobot.execute`` on the plant, as ``arcnav run --robot mujoco`` does:
  joint targets -> ticks -> :class:`~arcnav.sim.servos.MujocoBus` at the servo map's 50 Hz, the
  present-position read-back and the antenna's load every tick, the servo electrical / thermal model,
  body-obstacle contact monitoring at 100 Hz, the overhead-tracker stand-in, on the forest map
  (35 trunks and 4 walls as static geoms).

Prints the wall time per 4 s cycle, the real-time factor (simulated / wall time) and, for the
full stack, the share of the wall time spent inside ``mj_step``; the ratio full / bare. The
machine's load average is printed with them: the figures depend on what else runs.
"""
from __future__ import annotations

import argparse
import math
import os
import statistics
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--cycles", type=int, default=5)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--timestep-s", type=float, default=None)
    args = ap.parse_args(argv)

    import mujoco

    from arcnav.execution.robot_interface import CycleCommand
    from arcnav.maps import load_map
    from arcnav.primitives.library import load_library
    from arcnav.robot.joints import GaitModel
    from arcnav.sim import open_mujoco_robot
    from arcnav.sim.physics import load_physics, physics_path_for

    lib = load_library(ROOT / "primitives" / "robophysical.gm-sim.json")
    spec = load_physics(physics_path_for("robophysical"))
    dt = args.timestep_s or spec.simulation.timestep_s
    world = load_map(ROOT / "maps" / "forest.yaml")
    start = tuple(world.scenario.start)
    period = lib.period_s
    sim_s = args.cycles * period
    print(f"{args.cycles} cycles of {period:g} s per repeat, {args.repeats} repeats, dt {dt * 1e3:g} ms; "
          f"load average {os.getloadavg()[0]:.2f} (2 cores shared)", flush=True)

    bare, full, share = [], [], []
    for _ in range(args.repeats):
        bot = open_mujoco_robot(lib, world=world, start_pose=start, timestep_s=dt)
        # bare: the same model, targets into ctrl at 50 Hz from a table
        plant = bot.plant
        m, d = plant.model, plant.data
        gm = GaitModel.from_library(lib, lift_rad=bot.servo_map.step_lift_rad)
        n = int(round(period * 50))
        by = gm.targets(10.0, 0.0, "forward", np.arange(1, n + 1) / n).by_name()
        acts = [plant.actuator[s.name] for s in bot.servo_map.gait_servos]
        table = np.stack([by[s.name] for s in bot.servo_map.gait_servos], axis=-1)
        k = max(1, int(round(period / n / m.opt.timestep)))
        d2 = mujoco.MjData(m)
        d2.qpos[:] = d.qpos
        mujoco.mj_forward(m, d2)
        t0 = time.perf_counter()
        for _c in range(args.cycles):
            for i in range(n):
                d2.ctrl[acts] = table[i]
                mujoco.mj_step(m, d2, nstep=k)
        bare.append((time.perf_counter() - t0) / args.cycles)
        # full stack
        p0 = plant.physics_wall_s
        t0 = time.perf_counter()
        for c in range(args.cycles):
            bot.execute(CycleCommand(c, 10.0, 0.0, "forward"))
        w = time.perf_counter() - t0
        full.append(w / args.cycles)
        share.append((plant.physics_wall_s - p0) / w)
        bot.close()
    b, f = statistics.median(bare), statistics.median(full)
    print(f"bare physics : {b:.3f} s per {period:g} s cycle, {period / b:.1f} x real time")
    print(f"full stack   : {f:.3f} s per {period:g} s cycle, {period / f:.1f} x real time; "
          f"physics {statistics.median(share):.0%} of it, the rest (servo layer, monitors, tracker) "
          f"{1 - statistics.median(share):.0%}")
    print(f"full / bare  : {f / b:.2f}; goal >= 10 x real time: {'met' if period / f >= 10 else 'NOT met'}")
    print(f"load average at the end {os.getloadavg()[0]:.2f}; simulated {sim_s * args.repeats * 2:.0f} s in all")
    return 0 if math.isfinite(f) else 1


if __name__ == "__main__":
    sys.exit(main())
