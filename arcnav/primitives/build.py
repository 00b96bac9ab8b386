"""Build a primitive library from the geometric-mechanics simulation.

One primitive per ``(a3_deg, k1, direction)``: one gait cycle simulated by
:mod:`arcnav.gm` (every case, including ``-A3``, is simulated; nothing is
mirrored or copied). The library records the full robot and gait and the
model choices in its ``provenance``.
"""
from __future__ import annotations

import datetime as _dt
import logging
import math
from collections.abc import Callable, Sequence

import numpy as np
from numpy.typing import ArrayLike

from arcnav.gm.integrate import effective_steps, simulate_three_wave
from arcnav.gm.loads import describe_load_model
from arcnav.gm.robot import Gait, Robot, gait_to_dict, robot_to_dict
from arcnav.primitives.library import DIRECTIONS, Primitive, PrimitiveLibrary, arc_parameters

__all__ = ["build_library", "primitive_id", "TOOL"]

TOOL = "arcnav 0.1"
logger = logging.getLogger(__name__)


def primitive_id(direction: str, a3_deg: float, k1: float) -> str:
    """``f+12.0_k0.2`` / ``b-3.0_k0.0``: direction letter, signed A3 (1 decimal), k1."""
    a = float(a3_deg)
    if a == 0:
        a = 0.0  # no "-0.0"
    k = f"{k1:.1f}" if abs(round(k1, 1) - k1) < 1e-9 else f"{k1:g}"
    return f"{direction[0]}{a:+.1f}_k{k}"


def build_library(
    robot: Robot,
    gait: Gait,
    a3_deg: ArrayLike | None = None,
    k1_values: Sequence[float] = (0.0, 0.2, 0.4),
    directions: Sequence[str] = DIRECTIONS,
    steps_per_cycle: int = 360,
    poses_per_cycle: int = 33,
    progress: Callable[[int, int], None] | None = None,
    provenance_extra: dict | None = None,
) -> PrimitiveLibrary:
    """Simulate every ``(a3_deg, k1, direction)`` and return the library.

    Parameters
    ----------
    robot, gait
        The model (the gait's own ``steps_per_cycle`` / ``poses_per_cycle`` are
        replaced by the arguments).
    a3_deg : (L,) array
        Signed turning-wave amplitudes in degrees (negative: the mirror gait);
        default -20..20 every 1 deg.
    k1_values, directions
        Spatial frequencies of the turning wave and ``"forward"``/``"backward"``.
    steps_per_cycle : int
        Integration steps per cycle (at least; rounded up to a multiple of
        ``poses_per_cycle - 1``).
    poses_per_cycle : int
        ``M`` body poses stored per primitive at ``linspace(0, 2 pi, M)``.
    progress : callable(done, total), optional
        Called after each ``(k1, direction)`` batch.

    Returns
    -------
    PrimitiveLibrary
        Provenance ``source = "gm-sim"``.
    """
    a3s = np.arange(-20, 20.5, 1.0) if a3_deg is None else np.atleast_1d(np.asarray(a3_deg, dtype=float))
    if gait.normal_load == "static" and robot.foot_stiffness_n_per_m is None and not robot.rigid_feet:
        logger.warning("%s: static loads with no foot_stiffness_n_per_m: %.4g N/m derived from the shipped robots' "
                       "relative sink (docs/gm-analysis.md sec. 1a); state the robot's foot stiffness", robot.name,
                       robot.foot_stiffness)
    for d in directions:
        if d not in DIRECTIONS:
            raise ValueError(f"direction must be one of {DIRECTIONS}, got {d!r}")
    S = effective_steps(steps_per_cycle, poses_per_cycle)
    g = gait.with_(steps_per_cycle=S, poses_per_cycle=poses_per_cycle)
    groups = [(k1, d) for k1 in k1_values for d in directions]
    prims: list[Primitive] = []
    for gi, (k1, d) in enumerate(groups):
        cases = [(math.radians(a), float(k1), d) for a in a3s]
        res = simulate_three_wave(robot, g, cases, steps_per_cycle=S, poses_per_cycle=poses_per_cycle)
        for b, a in enumerate(a3s):
            mdx, mdy, mdth = (float(v) for v in res.marker_displacement[b])
            mr, mgam, marc = arc_parameters(mdx, mdy, mdth)
            extra = {"a3_rad": math.radians(float(a)),
                     "marker": {"dx_m": mdx, "dy_m": mdy, "dtheta_rad": mdth, "radius_m": mr,
                                "gamma_rad": mgam, "arc_length_m": marc}}
            prims.append(Primitive.from_displacement(primitive_id(d, a, k1), float(a), float(k1), d,
                                                     res.poses[b], extra=extra))
        if progress is not None:
            progress(gi + 1, len(groups))
    provenance = {
        "source": "gm-sim",
        "created": _dt.datetime.now(_dt.UTC).date().isoformat(),
        "tool": TOOL,
        "model": f"geometric mechanics, quasi-static isotropic Coulomb friction, {g.normal_load} normal loads "
                 "(../shared/docs/gm-model.md; choices in docs/gm-analysis.md)",
        "normal_load": _load_provenance(robot, g),
        "body_frame": "origin = mean of segment centres, heading = mean segment heading",
        "pose_sampling": f"poses at linspace(0, 2 pi, {poses_per_cycle}) of the gait phase",
        "steps_per_cycle": S,
        "integration": "product of SE(2) exponentials at mid-steps",
        "cw_rule": "A3 < 0 is the mirror gait (shape variable of |A3| negated), simulated",
        "marker_pose": "primitive.marker: head/tail marker pose (mean position, tail->head heading) per cycle",
        "model_choices": _choices(gait),
    }
    if provenance_extra:
        provenance.update(provenance_extra)
    return PrimitiveLibrary(robot=robot_to_dict(robot), gait=gait_to_dict(g), provenance=provenance,
                            primitives=tuple(prims))


def _load_provenance(robot: Robot, gait: Gait) -> dict:
    """The load model and its rule, with the parameters it used."""
    d: dict = {"model": gait.normal_load, "rule": describe_load_model(robot, gait)}
    if gait.normal_load == "static":
        d.update({"mass_kg": robot.mass_kg, "leg_mass_fraction": robot.leg_mass_fraction,
                  "foot_stiffness_n_per_m": robot.foot_stiffness, "foot_stiffness_stated": robot.foot_stiffness_n_per_m is not None,
                  "rigid_feet": robot.rigid_feet, "step_lift_rad": gait.step_lift_rad})
    elif gait.normal_load == "table" and gait.load_table is not None:
        d["table_source"] = gait.load_table.source
    return d


def _choices(gait: Gait) -> dict:
    """Why the gait is what it is: the shipped choices, or a note for a caller's own gait."""
    from arcnav.gm.robot import DEFAULT_BODY_LEG_PHASE_RAD, DEFAULT_NORMAL_LOAD, DEFAULT_TURNING_PROFILE  # noqa: PLC0415

    if not (gait.leg_template == "antiphase" and gait.turning_profile == DEFAULT_TURNING_PROFILE
            and gait.normal_load == DEFAULT_NORMAL_LOAD
            and math.isclose(gait.body_leg_phase_rad, DEFAULT_BODY_LEG_PHASE_RAD)):
        return {"note": "gait chosen by the caller (not the shipped gait of docs/gm-analysis.md)"}
    return {
        "leg_template": "antiphase: the only template whose A3 = 0 gait goes straight (inphase turns ~20 deg/cycle)",
        "normal_load": "static (compliant foundation): predicts the MuJoCo plant's turning sign in 4 of 5 cases and "
                       "its heading change 5x better than equal loads (docs/gm-analysis.md sec. 1a, 4a)",
        "turning_profile": "w3 = A3 (c + a sin phi + b cos 2 phi) family member that turns the same way with |dtheta| "
                           "strictly increasing on A3 = 1..20 deg under equal and static loads for k1 = 0, 0.2, 0.4, "
                           "with the most worst-case turning at A3 = 20 deg; A3 sin(phi) turns exactly 0 with antiphase "
                           "legs (docs/gm-analysis.md sec. 2-4)",
        "body_leg_phase": "the fastest straight gait under equal loads, kept under static loads (docs/gm-analysis.md sec. 5)",
        "cycle_start": "the straight cycle has dy = 0 (docs/gm-analysis.md sec. 1)",
        "amplitude": "A3 bounds |w3| (the profile's peak |f| is 1)",
    }
