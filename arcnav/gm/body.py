"""The body over a cycle, in the body frame, for footprints and drawings."""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from arcnav.gm.chain import kinematics
from arcnav.gm.robot import Gait, Robot
from arcnav.gm.shape import shape_bases, three_wave_path

__all__ = ["BodyShape", "body_shape"]


def _ro(a: NDArray) -> NDArray:
    a = np.array(a, copy=True)
    a.setflags(write=False)
    return a


@dataclass(frozen=True)
class BodyShape:
    """Body geometry at ``M`` phases, each in the body frame of that instant (metres, radians).

    The body frame has its origin at the mean of the segment centres and the
    mean segment heading as its x axis, the same frame a primitive's ``poses``
    track; so ``se2.apply(pose[m], seg_centers[m])`` gives the segment centres
    in the primitive's start frame.

    Shapes (read-only arrays): ``phases_rad (M,)``, ``seg_centers (M, N, 2)``,
    ``seg_headings (M, N)``, ``hips (M, N, 2, 2)`` and ``feet (M, N, 2, 2)``
    (axis 2: left, right), ``stance (M, N, 2)`` bool, ``markers (M, 2, 2)``
    (head, tail marker). ``segment_length_m`` / ``segment_width_m`` size each
    segment's rectangle (centred on its centre, along its heading).
    """

    phases_rad: NDArray[np.float64]
    seg_centers: NDArray[np.float64]
    seg_headings: NDArray[np.float64]
    hips: NDArray[np.float64]
    feet: NDArray[np.float64]
    stance: NDArray[np.bool_]
    markers: NDArray[np.float64]
    segment_length_m: float
    segment_width_m: float

    def __post_init__(self) -> None:
        for name in ("phases_rad", "seg_centers", "seg_headings", "hips", "feet", "stance", "markers"):
            object.__setattr__(self, name, _ro(getattr(self, name)))


def body_shape(robot: Robot, gait: Gait, a3_deg: float, k1: float, direction: str,
               phases_rad: NDArray[np.float64]) -> BodyShape:
    """The three-wave gait's body at ``phases_rad (M,)`` (each in its own body frame).

    ``a3_deg`` is signed (negative: the mirror gait), ``direction`` is
    ``"forward"`` or ``"backward"``.
    """
    phases = np.atleast_1d(np.asarray(phases_rad, dtype=float))
    w, _ = three_wave_path(gait, math.radians(a3_deg), direction, phases)
    kin = kinematics(robot, gait, shape_bases(robot.n_segments, gait.k0, k1), w)
    return BodyShape(phases_rad=phases, seg_centers=kin.seg_centers, seg_headings=kin.seg_headings,
                     hips=kin.hips, feet=kin.feet, stance=kin.stance, markers=kin.markers,
                     segment_length_m=robot.segment_length_m, segment_width_m=robot.segment_width_m)
