"""Geometric-mechanics simulation of an elongate multi-legged robot.

Morphology and gaits (:mod:`~arcnav.gm.robot`, :mod:`~arcnav.gm.shape`), the
body chain with legs and contacts (:mod:`~arcnav.gm.chain`), the Coulomb force
balance as a batched convex minimum (:mod:`~arcnav.gm.forces`), cycle
integration on SE(2) (:mod:`~arcnav.gm.integrate`), height functions
(:mod:`~arcnav.gm.height`) and the gait analysis (:mod:`~arcnav.gm.analysis`).
The model is ``../shared/docs/gm-model.md``; the choices are in
``docs/gm-analysis.md``.
"""
from arcnav.gm.body import BodyShape, body_shape
from arcnav.gm.integrate import CycleResult, simulate_three_wave
from arcnav.gm.robot import (
    DEFAULT_ROBOT,
    ROBOTS,
    Gait,
    Robot,
    TurningProfile,
    default_gait,
    gait_from_dict,
    gait_to_dict,
    get_robot,
    load_gait_file,
    load_robot_file,
    robot_from_dict,
    robot_to_dict,
)
from arcnav.gm.shape import shape_bases

__all__ = [
    "BodyShape",
    "body_shape",
    "CycleResult",
    "simulate_three_wave",
    "DEFAULT_ROBOT",
    "ROBOTS",
    "Gait",
    "Robot",
    "TurningProfile",
    "default_gait",
    "gait_from_dict",
    "gait_to_dict",
    "get_robot",
    "load_gait_file",
    "load_robot_file",
    "robot_from_dict",
    "robot_to_dict",
    "shape_bases",
]
