"""Exact circular-arc primitive libraries from a few numbers.

:func:`analytic_library` builds a library whose every cycle is an exact arc:
the body moves along a circle of curvature ``kappa(A3)`` for an arc length
``s(A3)`` with its heading offset from the tangent by ``gamma``. It is the
known-answer library for tests (planner, calibration round trips, collision)
and a starting point for a robot that has been measured but not modelled.

For a forward cycle with curvature ``kappa`` and arc length ``s`` the body
pose at fraction ``u`` of the cycle is the SE(2) exponential of
``u * [s, 0, kappa s]`` rotated by the constant offset ``gamma``:
``T(u) = R(gamma) exp(u xi) R(-gamma)`` composed so the heading offset holds
at every instant.
"""
from __future__ import annotations

from collections.abc import Callable, Sequence
from datetime import date

import numpy as np

from arcnav import se2
from arcnav.primitives.control import BACKWARD, FORWARD
from arcnav.primitives.library import Primitive, PrimitiveLibrary, Sigma

__all__ = ["arc_poses", "analytic_library", "primitive_id"]


def primitive_id(direction: str, a3_deg: float, k1: float) -> str:
    """Canonical id: ``f+12.0_k0.2`` (direction letter, signed A3, k1)."""
    a3 = round(float(a3_deg), 1) + 0.0  # no "-0.0"
    k = round(float(k1), 1) + 0.0
    return f"{direction[0]}{a3:+.1f}_k{k:.1f}"


def arc_poses(arc_length_m: float, curvature_per_m: float, gamma_rad: float = 0.0, n_poses: int = 33) -> np.ndarray:
    """Poses ``(n_poses, 3)`` along one arc cycle, starting at the identity.

    The bulk point travels a circle of the given signed curvature for
    ``arc_length_m`` (negative: backwards); the body heading stays rotated by
    ``gamma_rad`` from the direction of travel, relative to the start pose.
    The heading change of the cycle is ``curvature * arc_length``.
    """
    u = np.linspace(0.0, 1.0, n_poses)
    xi = np.array([arc_length_m, 0.0, curvature_per_m * arc_length_m])
    # Travel frame: rotated by gamma from the body frame at the start.
    R = np.array([0.0, 0.0, gamma_rad])
    travel = se2.exp(u[:, None] * xi[None, :])
    # body(u) = R * travel(u) * R^-1: the body keeps the gamma offset to the tangent.
    return se2.compose(se2.compose(R, travel), se2.inverse(R))


def analytic_library(
    robot_name: str = "analytic",
    body_length_m: float = 1.2,
    body_width_m: float = 0.3,
    n_segments: int = 5,
    a3_deg: Sequence[float] = tuple(np.arange(-20.0, 20.5, 1.0)),
    k1_values: Sequence[float] = (0.0,),
    step_m: Callable[[float], float] | float = 0.3,
    dtheta_rad: Callable[[float], float] | None = None,
    gamma_rad: Callable[[float], float] | float = 0.0,
    backward: bool = True,
    backward_step_scale: float = 1.0,
    sigma: Sigma | None = None,
    period_s: float = 10.0,
    n_poses: int = 33,
) -> PrimitiveLibrary:
    """A library of exact arcs.

    Parameters
    ----------
    step_m : float or callable(a3_deg) -> float
        Arc length of one forward cycle (m).
    dtheta_rad : callable(a3_deg) -> float, optional
        Heading change of one cycle; must be odd in A3. Default:
        ``radians(a3_deg)`` (1 deg of heading per degree of A3).
    gamma_rad : float or callable(a3_deg) -> float
        Heading offset from the arc tangent (odd in A3 when callable).
    backward : bool
        Also add backward cycles: the forward arc run in reverse (w1 flipped):
        same radius, displacement ``-dx``, heading change ``-dtheta`` mirrored
        so a CCW wave still turns the body CCW relative to its travel.
    """
    def call(f: Callable[[float], float] | float | None, a: float, default: Callable[[float], float]) -> float:
        if f is None:
            return float(default(a))
        return float(f(a)) if callable(f) else float(f)

    prims: list[Primitive] = []
    for k1 in k1_values:
        for a in a3_deg:
            s = call(step_m, a, lambda _a: 0.3)
            dth = call(dtheta_rad, a, np.radians)
            g = call(gamma_rad, a, lambda _a: 0.0)
            kappa = dth / s
            dirs = [(FORWARD, s, kappa)]
            if backward:
                # Backward: travel -s along a circle that turns the heading by -dth.
                sb = -s * backward_step_scale
                dirs.append((BACKWARD, sb, kappa * s / (s * backward_step_scale)))
            for direction, length, kap in dirs:
                poses = arc_poses(length, kap, g, n_poses)
                prims.append(
                    Primitive.from_displacement(
                        primitive_id(direction, float(a), float(k1)), float(a), float(k1), direction, poses,
                        sigma=sigma, extra={"model": "analytic-arc"},
                    )
                )
    robot = {
        "name": robot_name, "n_segments": int(n_segments),
        "segment_length_m": body_length_m / n_segments,
        "body_length_m": body_length_m, "body_width_m": body_width_m,
    }
    gait = {
        "k0": 1.0, "amplitude_rad": float(np.pi / 6), "period_s": float(period_s),
        "leg_template": "none", "turning_profile": "analytic-arc", "poses_per_cycle": int(n_poses),
    }
    prov = {"source": "gm-sim", "created": date.today().isoformat(), "tool": "arcnav analytic_library",
            "note": "exact circular arcs from analytic parameters (test/known-answer library)"}
    return PrimitiveLibrary(robot=robot, gait=gait, provenance=prov, primitives=tuple(prims))
