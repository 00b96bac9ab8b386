"""Servo bus throughput: control ticks per second the bus sustains against the emulator.

Run from the repository root::

    python benchmarks/bench_servo.py [--repeats 5] [--ticks 200] [--servo-map robots/robophysical.servos.yaml]

One control tick is what :class:`arcnav.robot.hardware.DynamixelRobot` does
every tick: a sync write of goal positions (116/4) plus a sync read of
present positions (132/4) of every servo of the map, here through the real
dynamixel-sdk over a pseudo-terminal to :class:`arcnav.robot.emulator.DynamixelEmulator`
(both in this process, so the emulator's parsing shares the CPU with the SDK).
It also times the parts alone: the sync write only, the sync read only, and
a tick with the antenna's present-load read added. Each figure is the median
of ``--repeats`` runs of ``--ticks`` ticks; it prints ticks per second, the
ratio to the map's control rate (>= 1 means the bus keeps up) and the ratio
to the sync-write-only baseline measured in the same process. A real U2D2 at
1 Mbaud is bounded by the line: about 29 x 15 status bytes + the packets per
tick, roughly 0.6 ms of wire time, plus each servo's return delay.
"""
from __future__ import annotations

import argparse
import statistics
import time
from pathlib import Path

import numpy as np

from arcnav.robot.dynamixel_bus import DynamixelBus
from arcnav.robot.emulator import DynamixelEmulator
from arcnav.robot.servomap import load_servo_map

ROOT = Path(__file__).resolve().parents[1]


def median_rate(fn, ticks: int, repeats: int) -> float:
    rates = []
    for _ in range(repeats):
        t = time.perf_counter()
        for k in range(ticks):
            fn(k)
        rates.append(ticks / (time.perf_counter() - t))
    return statistics.median(rates)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--servo-map", default=str(ROOT / "robots" / "robophysical.servos.yaml"))
    ap.add_argument("--ticks", type=int, default=200)
    ap.add_argument("--repeats", type=int, default=5)
    args = ap.parse_args()
    smap = load_servo_map(args.servo_map)
    rng = np.random.default_rng(0)
    servos = smap.all_servos
    goals = [{s.id: int(rng.integers(s.min_ticks, s.max_ticks + 1)) for s in servos} for _ in range(64)]
    with DynamixelEmulator.from_servo_map(smap, speed_ticks_per_s=1e6) as emu:
        bus = DynamixelBus.open(emu.port_name, smap.ids, baud_rate=smap.baud_rate)
        try:
            bus.ping_all()
            bus.set_position_mode()
            bus.set_torque(True)
            aid = smap.antenna.servo.id if smap.antenna is not None else None

            def write_only(k: int) -> None:
                bus.write_goal_ticks(goals[k % 64])

            def read_only(k: int) -> None:
                bus.read_present_ticks()

            def tick(k: int) -> None:
                bus.write_goal_ticks(goals[k % 64])
                bus.read_present_ticks()

            def tick_antenna(k: int) -> None:
                tick(k)
                if aid is not None:
                    bus.read_load_permille(aid)

            tick(0)  # warm-up
            rows = [(name, median_rate(fn, args.ticks, args.repeats)) for name, fn in (
                ("sync write only (baseline)", write_only), ("sync read only", read_only),
                ("tick: sync write + sync read", tick), ("tick + antenna load read", tick_antenna))]
        finally:
            bus.close()
    base = rows[0][1]
    print(f"{len(servos)} servos ({args.servo_map}), control rate {smap.control_rate_hz:g} Hz, "
          f"median of {args.repeats} x {args.ticks} ticks, emulator on a pty")
    print(f"{'operation':32s} {'per s':>10s} {'ms each':>9s} {'/ control rate':>15s} {'/ baseline':>11s}")
    for name, r in rows:
        print(f"{name:32s} {r:10.0f} {1000 / r:9.2f} {r / smap.control_rate_hz:15.1f} {r / base:11.3f}")


if __name__ == "__main__":
    main()
