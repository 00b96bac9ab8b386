"""Gait -> joint angle targets over one cycle (pure, vectorised over phases).

For one gait cycle ``(a3_deg, k1, direction)`` of a library's robot and gait,
the joint angles at cycle fractions ``phase in [0, 1)`` (radians), exactly the
shape the GM simulation assumes (:mod:`arcnav.gm.shape`, :mod:`arcnav.gm.chain`):

* body yaw ``alpha_j = w(phi) . S(j)``, ``j = 1..N-1``, with
  ``w = three_wave_path(gait, a3, direction, 2 pi phase)`` and
  ``S = shape_bases(N, k0, k1)``;
* leg shoulder (rotation) angles ``b`` from ``chain.leg_phase`` +
  ``chain.shoulder_angle`` (left, right of each segment), and the stance flag;
* leg stepping (lift): 0 in stance, ``lift_rad sin^2(pi s')`` in swing
  (``s'`` the normalised swing phase, the same one ``shoulder_angle`` uses),
  so the foot leaves and touches the ground with zero lift speed;
* body pitch (vertical joints): 0 -- the GM model is planar and the library's
  gait has no vertical wave.

A cycle's phase 0 is the primitive's phase 0 (the gait's
``start_phase_rad`` / ``backward_start_phase_rad`` body-wave phase), so the
joint targets and the library's primitive poses describe the same cycle.

**The mirror gait on a robot** (:class:`GaitModel`, ``continuous_mirror``).
The GM model's mirror gait (``A3 < 0``) negates the whole shape ``w``, body
wave included: its phase 0 is half a body wave away from the ``A3 >= 0``
gaits' (``-(a cos phi, a sin phi) = (a cos(phi + pi), a sin(phi + pi))``), and
its legs are half a leg cycle away. That makes the library's primitives exact
mirrors, but the joint targets jump at ``A3 = 0``: a robot whose command goes
from +0.5 to -0.5 deg would have to swap its body wave and every leg's stance
and swing within one cycle (blended at equal phase, all legs pass through half
lift together and the body straightens). On the MuJoCo plant that turned the
robot by 6.4 deg in the cycle where the command changed from +1 to -1 deg (the
steady cycles: 0.3 deg) with 12 deg tracking errors. So a robot runs the
mirror gait *half a cycle later*: at cycle fraction ``u`` a cycle with
``A3 < 0`` has the GM mirror gait's shape at ``u + 1/2``. Its body wave and
legs are then those of every other forward gait at ``u`` (continuous in A3,
only the turning wave changes sign: ``w3 = -|A3| f(phi + pi)``), and it is
the same periodic gait, so its heading change per cycle is the library's
exactly; its chord is the library's conjugated by the half-cycle pose
(``P(1/2)^-1 D P(1/2)``, mirrored): 0.1-0.8 cm from the library's in the shipped GM library
(A3 = 1..20 deg). :func:`joint_targets` itself stays the GM model's shape.
"""
from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from arcnav.arrays import readonly
from arcnav.gm.chain import leg_phase, shoulder_angle
from arcnav.gm.robot import Gait, Robot, gait_from_dict, robot_from_dict
from arcnav.gm.shape import shape_bases, three_wave_path

if TYPE_CHECKING:  # annotations only (no import at run time)
    from arcnav.primitives.library import PrimitiveLibrary

__all__ = ["SIDES", "JointTargets", "GaitModel", "joint_targets", "joint_names", "swing_lift"]

SIDES = ("L", "R")
TWO_PI = 2.0 * math.pi




@dataclass(frozen=True)
class JointTargets:
    """Joint angles at ``K`` cycle phases (radians; read-only arrays).

    Shapes: ``phases (K,)`` cycle fractions, ``yaw_rad (K, N-1)`` (joint j
    between segments j and j+1, j = 1..N-1, positive CCW seen from above),
    ``pitch_rad (K, N-1)``, ``shoulder_rad (K, N, 2)`` and ``step_rad (K, N, 2)``
    (axis 2: left, right; legs numbered 0..N-1 from the head), ``stance (K, N, 2)``.
    """

    phases: NDArray[np.float64]
    yaw_rad: NDArray[np.float64]
    pitch_rad: NDArray[np.float64]
    shoulder_rad: NDArray[np.float64]
    step_rad: NDArray[np.float64]
    stance: NDArray[np.bool_]

    def __post_init__(self) -> None:
        for name in ("phases", "yaw_rad", "pitch_rad", "shoulder_rad", "step_rad", "stance"):
            object.__setattr__(self, name, readonly(getattr(self, name), dtype=None))

    @property
    def n_segments(self) -> int:
        return int(self.shoulder_rad.shape[1])

    def by_name(self) -> dict[str, NDArray[np.float64]]:
        """``{joint name: (K,) angles}`` for every joint :func:`joint_names` lists (no antenna)."""
        out: dict[str, NDArray[np.float64]] = {}
        n = self.n_segments
        for j in range(1, n):
            out[f"yaw_{j}"] = self.yaw_rad[:, j - 1]
            out[f"pitch_{j}"] = self.pitch_rad[:, j - 1]
        for i in range(n):
            for s, side in enumerate(SIDES):
                out[f"shoulder_{side}{i}"] = self.shoulder_rad[:, i, s]
                out[f"step_{side}{i}"] = self.step_rad[:, i, s]
        return out


def joint_names(n_segments: int, pitch: bool = True) -> tuple[str, ...]:
    """Joint names of an ``n_segments`` robot, in servo-map order.

    ``yaw_1..yaw_{N-1}``, (``pitch_1..pitch_{N-1}``), ``shoulder_L0, shoulder_R0, ...``,
    ``step_L0, step_R0, ...`` (the antenna, if any, is not a gait joint).
    """
    n = int(n_segments)
    names = [f"yaw_{j}" for j in range(1, n)]
    if pitch:
        names += [f"pitch_{j}" for j in range(1, n)]
    names += [f"shoulder_{side}{i}" for i in range(n) for side in SIDES]
    names += [f"step_{side}{i}" for i in range(n) for side in SIDES]
    return tuple(names)


def swing_lift(gait: Gait, psi: NDArray[np.float64], lift_rad: float) -> NDArray[np.float64]:
    """Stepping angle at leg phases ``psi`` (any shape): 0 in stance, ``lift sin^2(pi s')`` in swing."""
    D = gait.duty_factor
    m = np.mod(np.asarray(psi, dtype=float), TWO_PI)
    s2 = (m - TWO_PI * D) / (TWO_PI * (1.0 - D))
    return np.where(m < TWO_PI * D, 0.0, lift_rad * np.sin(np.pi * s2) ** 2)


def joint_targets(robot: Robot, gait: Gait, a3_deg: float, k1: float, direction: str,
                  phases: NDArray[np.float64] | float, lift_rad: float = 0.0) -> JointTargets:
    """Joint angles of the cycle ``(a3_deg, k1, direction)`` at cycle fractions ``phases``.

    Parameters
    ----------
    robot, gait
        The library's morphology and gait (``robot_from_dict(lib.robot)``, ...).
    a3_deg : float
        Turning-wave amplitude (deg, signed; negative runs the mirror gait).
    k1 : float
        Turning-wave spatial frequency.
    direction : {"forward", "backward"}
    phases : (K,) array or float
        Cycle fractions (0 = cycle start, 1 = its end, periodic).
    lift_rad : float
        Stepping angle of a swing leg at mid-swing (rad, from the servo map).

    Returns
    -------
    JointTargets
    """
    ph = np.atleast_1d(np.asarray(phases, dtype=float))
    w, _ = three_wave_path(gait, math.radians(a3_deg), direction, TWO_PI * ph)      # (K, 3)
    S = shape_bases(robot.n_segments, gait.k0, k1)                                   # (3, N-1)
    yaw = w @ S
    psi = leg_phase(robot, gait, w)                                                  # (K, N, 2)
    b, _, stance = shoulder_angle(gait, psi)
    step = swing_lift(gait, psi, lift_rad)
    return JointTargets(phases=ph, yaw_rad=yaw, pitch_rad=np.zeros_like(yaw), shoulder_rad=b,
                        step_rad=step, stance=stance)


@dataclass(frozen=True)
class GaitModel:
    """A library's robot and gait, ready to produce joint targets.

    Build it with :meth:`from_library` (or from the library's ``robot`` /
    ``gait`` dicts); ``targets(a3_deg, k1, direction, phases)`` is
    :func:`joint_targets` with the stored lift, at the GM phase
    :meth:`gm_phase` (with ``continuous_mirror``, the default, a cycle with
    ``A3 < 0`` runs the mirror gait half a cycle later: module doc).
    """

    robot: Robot
    gait: Gait
    lift_rad: float = 0.0
    continuous_mirror: bool = True

    @classmethod
    def from_dicts(cls, robot: Mapping[str, Any], gait: Mapping[str, Any], lift_rad: float = 0.0,
                   source: str = "library", continuous_mirror: bool = True) -> GaitModel:
        return cls(robot=robot_from_dict(robot, source=source), gait=gait_from_dict(gait, source=source),
                   lift_rad=float(lift_rad), continuous_mirror=bool(continuous_mirror))

    @classmethod
    def from_library(cls, library: PrimitiveLibrary, lift_rad: float = 0.0, continuous_mirror: bool = True) -> GaitModel:
        """From a :class:`~arcnav.primitives.library.PrimitiveLibrary` (its robot and gait sections)."""
        return cls.from_dicts(dict(library.robot), dict(library.gait), lift_rad=lift_rad,
                              continuous_mirror=continuous_mirror)

    def gm_phase(self, a3_deg: float, phases: NDArray[np.float64] | float) -> NDArray[np.float64]:
        """The GM model's cycle fraction of a command's cycle fractions (``+ 1/2`` for the mirror gait)."""
        ph = np.asarray(phases, dtype=float)
        return ph + 0.5 if (self.continuous_mirror and float(a3_deg) < 0.0) else ph

    def targets(self, a3_deg: float, k1: float, direction: str,
                phases: NDArray[np.float64] | float) -> JointTargets:
        """Joint targets of the command's cycle at cycle fractions ``phases`` (``JointTargets.phases`` the GM's)."""
        return joint_targets(self.robot, self.gait, a3_deg, k1, direction, self.gm_phase(a3_deg, phases), self.lift_rad)
