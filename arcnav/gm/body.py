"""The body over a cycle, in the body frame, for footprints and drawings."""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from arcnav.arrays import readonly
from arcnav.gm.chain import kinematics
from arcnav.gm.robot import Gait, Robot
from arcnav.gm.shape import shape_bases, three_wave_path

__all__ = ["BodyShape", "body_shape"]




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
            object.__setattr__(self, name, readonly(getattr(self, name), dtype=None))

    def parts(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """The body's rigid parts at every phase, each in its instant's body frame.

        Segment rectangle corners ``(M, N, 4, 2)`` (``segment_length_m x
        segment_width_m`` about each centre, along its heading; corners
        front-left, rear-left, rear-right, front-right) and leg segments
        ``(M, 2N, 2, 2)`` (hip, foot; segment ``j`` left leg ``2j``, right leg ``2j + 1``).
        """
        half_l, half_w = 0.5 * self.segment_length_m, 0.5 * self.segment_width_m
        local = np.array([[half_l, half_w], [-half_l, half_w], [-half_l, -half_w], [half_l, -half_w]])
        centers = np.asarray(self.seg_centers, dtype=float)
        heads = np.asarray(self.seg_headings, dtype=float)
        c, s = np.cos(heads)[..., None], np.sin(heads)[..., None]
        rx = centers[..., None, 0] + c * local[:, 0] - s * local[:, 1]
        ry = centers[..., None, 1] + s * local[:, 0] + c * local[:, 1]
        n_s, n = heads.shape
        legs = np.stack([np.asarray(self.hips, dtype=float).reshape(n_s, 2 * n, 2),
                         np.asarray(self.feet, dtype=float).reshape(n_s, 2 * n, 2)], axis=2)
        return np.stack([rx, ry], axis=-1), legs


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
