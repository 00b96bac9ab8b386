"""Shared set-up of the MuJoCo plant tests: a coarse time step, the shipped library, walking helpers."""
from __future__ import annotations

import dataclasses
import math
from functools import lru_cache
from pathlib import Path

import numpy as np

from arcnav import se2
from arcnav.execution.robot_interface import CycleCommand
from arcnav.primitives.library import load_library

REPO = Path(__file__).resolve().parents[1]
DT_S = 0.004          # coarse: the tests check properties, not the 2 ms figures
GM_LIB = REPO / "primitives" / "robophysical.gm-sim.json"


@lru_cache(maxsize=1)
def gm_library():
    return load_library(GM_LIB)


def library_with_profile(kind: str):
    """The GM library with another turning profile in its gait (joint targets only; primitives unchanged)."""
    lib = gm_library()
    g = dict(lib.gait)
    if kind == "sin":
        g.update(turning_profile="sin", turning_offset=0.0, turning_sin_amplitude=1.0, turning_harmonic=1, turning_phase_rad=0.0)
    elif kind == "constant":
        g.update(turning_profile="constant", turning_offset=1.0, turning_sin_amplitude=0.0)
    else:
        raise ValueError(kind)
    return dataclasses.replace(lib, gait=g)


def walk(bot, a3_deg: float, cycles: int, direction: str = "forward", k1: float = 0.0):
    """True poses after each cycle (first = before) and the per-cycle displacements in the start body frame."""
    poses = [np.array(bot.plant.body_pose())]
    for c in range(cycles):
        obs = bot.execute(CycleCommand(c, a3_deg, k1, direction))
        poses.append(np.array(obs.true_pose))
    rel = np.array([se2.relative(a, b) for a, b in zip(poses[:-1], poses[1:], strict=True)])
    return np.array(poses), rel


def deg(x) -> float:
    return math.degrees(float(x))
