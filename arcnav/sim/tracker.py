"""The overhead-tracker stand-in and the physics clock.

:class:`PlantTracker` is what an overhead camera tracking the robot's two
markers gives: each marker's position with Gaussian noise (``marker_noise_m``
per axis, the physics file's ``tracker`` section), the marker midpoint and
the tail-to-head heading. ``frame="body"`` (the default, for the executor)
then moves that marker pose into the GM body frame the library's primitives
describe, through the chain's geometry at the joints' measured yaw angles
(encoder resolution): the marker pose and the body frame differ by up to
11 cm and 4 deg at the end of a cycle, far more than the tracker's noise.
``frame="markers"`` reports the marker pose itself. It has the pose-source
interface :class:`arcnav.robot.hardware.DynamixelRobot` uses
(``latest() -> (t, pose, sigma)``), so the robot takes it where it takes a
UDP tracker. The reported sigma is the noise's propagation: ``noise / sqrt 2``
per position axis, ``sqrt 2 noise / marker separation`` in heading (floored at
1 mm and 0.1 deg).

:class:`PlantClock` is the robot's :class:`~arcnav.robot.hardware.Clock`:
``now()`` is the simulation time and ``sleep_until(t)`` steps the physics to
``t``, so the unchanged control loop drives the plant.
"""
from __future__ import annotations

import math

import numpy as np

from arcnav import se2
from arcnav.robot.servomap import TICKS_PER_TURN
from arcnav.sim.plant import Plant, planar_chain

__all__ = ["PlantTracker", "PlantClock", "marker_to_body"]


def marker_to_body(marker_pose: np.ndarray, yaw_rad: np.ndarray, plant: Plant) -> np.ndarray:
    """World body-frame pose from a world marker pose and the joint yaw angles (GM chain geometry)."""
    chain = planar_chain(yaw_rad, plant.robot)
    T_marker_body = se2.compose(se2.inverse(chain.marker_pose), chain.body)
    out = se2.compose(np.asarray(marker_pose, dtype=float), T_marker_body)
    out[2] = se2.wrap_angle(out[2])
    return out


class PlantTracker:
    """Overhead tracker stand-in on a plant (module doc).

    Parameters
    ----------
    plant : Plant
    rng : numpy.random.Generator
        Seeded noise.
    noise_m : float, optional
        Marker noise sd per axis (default: the physics file's).
    frame : "body" or "markers"
    """

    def __init__(self, plant: Plant, rng: np.random.Generator, noise_m: float | None = None, frame: str = "body") -> None:
        if frame not in ("body", "markers"):
            raise ValueError(f"frame must be 'body' or 'markers', got {frame!r}")
        self.plant = plant
        self.rng = rng
        self.noise_m = float(plant.physics.tracker.marker_noise_m if noise_m is None else noise_m)
        self.frame = frame
        self.fixes = 0

    def measure_markers(self) -> np.ndarray:
        """``(2, 2)`` noisy head and tail positions now."""
        xy = self.plant.markers_xy()
        if self.noise_m > 0:
            xy = xy + self.rng.normal(0.0, self.noise_m, size=xy.shape)
        return xy

    def latest(self) -> tuple[float, tuple[float, float, float], tuple[float, float, float]]:
        """``(t, pose, sigma)``: the pose now (a fresh camera frame)."""
        head, tail = self.measure_markers()
        d = head - tail
        sep = float(np.hypot(*d))
        pose = np.array([0.5 * (head[0] + tail[0]), 0.5 * (head[1] + tail[1]), math.atan2(d[1], d[0])])
        if self.frame == "body":
            q = 2.0 * math.pi / TICKS_PER_TURN
            yaw = np.round(self.plant.yaw_angles() / q) * q     # what the joint encoders read
            pose = marker_to_body(pose, yaw, self.plant)
        s_xy = max(self.noise_m / math.sqrt(2.0), 0.001)
        s_th = max(math.sqrt(2.0) * self.noise_m / max(sep, 1e-6), math.radians(0.1))
        self.fixes += 1
        return (self.plant.time_s, (float(pose[0]), float(pose[1]), float(se2.wrap_angle(pose[2]))), (s_xy, s_xy, s_th))

    def close(self) -> None:
        """Nothing to release."""


class PlantClock:
    """The control loop's clock on a plant: ``sleep_until`` steps the physics (module doc)."""

    def __init__(self, plant: Plant) -> None:
        self.plant = plant

    def now(self) -> float:
        return self.plant.time_s

    def sleep_until(self, t_s: float) -> None:
        self.plant.advance_to(t_s)
