"""Benchmark: calibration speed, and the accuracy gained by the wobble-aware circle fit.

Run from the repository root::

    python benchmarks/bench_calibrate.py [--repeats 3] [--trials 5]

Prints, as medians over ``--repeats`` runs in this process:

* the time to measure one synthetic trial (3 cycles at 30 fps) with the default
  method and with the plain paper method (circle fit without the radial wobble
  terms, heading/gamma without harmonics) as the baseline, and their ratio;
* the time to measure the shipped GM library like the robot (every primitive,
  GM chain markers) and a full ``calibrate_library`` of it to synthetic tracks
  of the shipped calibrated library (5 A3 values x ``--trials`` trials);
* the radius bias (mean relative error over trials at A3 = 15 deg, 2 cm marker
  wobble, no other noise) of both methods: the figure behind docs/calibration.md's
  "about 3 %" claim.
"""
from __future__ import annotations

import argparse
import math
import statistics
import time
from pathlib import Path

import numpy as np

from arcnav.primitives.analytic import analytic_library  # noqa: E402
from arcnav.primitives.calibration import calibrate_library, measure_library  # noqa: E402
from arcnav.primitives.library import load_library  # noqa: E402
from arcnav.primitives.measure import MeasureOptions, aggregate, measure_trial, measure_trials  # noqa: E402
from arcnav.primitives.synthetic_tracks import (  # noqa: E402
    TrackNoise,
    TrialSpread,
    marker_model_for,
    primitive_at,
    synthetic_trials,
)

ROOT = Path(__file__).resolve().parents[1]


def _median_time(f, repeats: int) -> float:
    ts = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        f()
        ts.append(time.perf_counter() - t0)
    return statistics.median(ts)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--trials", type=int, default=5)
    args = ap.parse_args()

    lib = analytic_library(a3_deg=tuple(np.arange(-20.0, 20.5, 5.0)), dtheta_rad=lambda a: math.radians(0.9 * a))
    wob = synthetic_trials(lib, [15.0], np.random.default_rng(0), n_trials=10, noise=TrackNoise.none(),
                           spread=TrialSpread(0.0, 0.0, 0.0, wobble_m=0.02))
    default = MeasureOptions(period_s=lib.period_s)
    plain = MeasureOptions(period_s=lib.period_s, harmonics=0, wobble_min_cycles=1e9)
    t_def = _median_time(lambda: [measure_trial(t, default) for t in wob], args.repeats) / len(wob)
    t_pln = _median_time(lambda: [measure_trial(t, plain) for t in wob], args.repeats) / len(wob)
    r_true = primitive_at(lib, 15.0, 0.0, "forward").radius_m
    bias = {}
    for name, opt in (("default", default), ("plain", plain)):
        ms = [measure_trial(t, opt) for t in wob]
        bias[name] = float(np.mean([m.radius_m / r_true - 1.0 for m in ms]))
    print(f"measure one trial (3 cycles, 30 fps): default {1e3 * t_def:.1f} ms, plain paper method "
          f"{1e3 * t_pln:.1f} ms, ratio {t_def / t_pln:.2f}")
    print(f"radius bias at A3 = 15 deg with 2 cm wobble: default {100 * bias['default']:+.3f} %, "
          f"plain {100 * bias['plain']:+.3f} %")

    sim = load_library(ROOT / "primitives" / "robophysical.gm-sim.json")
    robot = load_library(ROOT / "primitives" / "robophysical.calibrated.json")
    mk = marker_model_for(sim)
    t_lib = _median_time(lambda: measure_library(sim, mk), args.repeats)
    trials = synthetic_trials(robot, [0.0, 5.0, 10.0, 15.0, 20.0], np.random.default_rng(1), n_trials=args.trials,
                              markers=marker_model_for(robot))
    meas = aggregate(measure_trials(trials, MeasureOptions(period_s=robot.period_s)))
    t_cal = _median_time(lambda: calibrate_library(sim, meas, {"source": "calibrated"}, compare_models=False),
                         args.repeats)
    print(f"measure the GM library like the robot ({len(sim)} primitives): {t_lib:.2f} s "
          f"({1e3 * t_lib / len(sim):.1f} ms per primitive)")
    print(f"calibrate_library to {len(trials)} synthetic trials: {t_cal:.2f} s "
          f"(ratio to measuring the library once: {t_cal / t_lib:.2f})")


if __name__ == "__main__":
    main()
