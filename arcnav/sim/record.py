"""Samples of the physics body over time, for Rerun (:mod:`arcnav.viz.physics_rerun`) and checks.

:class:`BodyRecorder` is a plant sampler: at ``rate_hz`` it keeps the time,
the segment frames, the hips and feet (world xyz), each foot's ground normal
force, the antenna (pivot, middle, tip) and the contacts with obstacles
(point, normal force vector, which robot geom), plus the body frame and the
markers. ``frames()`` returns them as arrays. ``time_offset_s`` shifts the
times (experiments put their trials one after another on one timeline).
"""
from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import mujoco
import numpy as np
from numpy.typing import NDArray

from arcnav.sim.plant import Plant

__all__ = ["BodyRecorder", "BodyFrames"]


@dataclass(frozen=True)
class BodyFrames:
    """``K`` samples: ``t_s (K,)``, ``segments (K, N, 3)`` (x, y, heading), ``hips (K, 2N, 3)``,
    ``feet (K, 2N, 3)``, ``foot_force_n (K, 2N)``, ``antenna (K, 3, 3)`` (NaN without one),
    ``body (K, 3)``, ``markers (K, 2, 2)``; ``contacts``: per sample a ``(M, 7)`` array of obstacle
    contacts (point xyz, force vector xyz on the robot, 1 if a body/leg geom else 0 for the antenna)."""

    t_s: NDArray[np.float64]
    segments: NDArray[np.float64]
    hips: NDArray[np.float64]
    feet: NDArray[np.float64]
    foot_force_n: NDArray[np.float64]
    antenna: NDArray[np.float64]
    body: NDArray[np.float64]
    markers: NDArray[np.float64]
    contacts: tuple[NDArray[np.float64], ...]

    def __len__(self) -> int:
        return int(len(self.t_s))


class BodyRecorder:
    """Records the physics body of a plant at ``rate_hz`` once :meth:`attach`\\ ed (module doc)."""

    def __init__(self, plant: Plant, rate_hz: float = 10.0) -> None:
        self.plant = plant
        self.rate_hz = float(rate_hz)
        self.time_offset_s = 0.0
        m = plant.model
        self._legs = np.array([mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, f"leg_{s}{i}")
                               for i in range(plant.robot.n_segments) for s in ("L", "R")])
        self._feet = np.array([mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, f"foot_{s}{i}")
                               for i in range(plant.robot.n_segments) for s in ("L", "R")])
        names = ("antenna", "antenna_tip")
        ids = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, n) for n in names]
        tip = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "antenna_tip")
        self._antenna = (ids[0], ids[1], tip) if min(ids) >= 0 and tip >= 0 else None
        self._rows: list[tuple] = []
        self._remove: Callable[[], None] | None = None

    def attach(self) -> None:
        """Start sampling (again, after a plant reset)."""
        self.detach()
        self._remove = self.plant.add_sampler(self.rate_hz, self._sample)

    def detach(self) -> None:
        if self._remove is not None:
            self._remove()
            self._remove = None

    def _sample(self, plant: Plant) -> None:
        d = plant.data
        feet = np.array(d.geom_xpos[self._feet])
        load = np.zeros(len(self._feet))
        g1, g2, f = plant.active_contacts()
        contacts = np.zeros((0, 7))
        if len(g1):
            idx = {int(g): k for k, g in enumerate(self._feet)}
            rows = []
            for c in range(len(g1)):
                a, b = int(g1[c]), int(g2[c])
                if plant.is_ground[a] or plant.is_ground[b]:
                    k = idx.get(b if plant.is_ground[a] else a)
                    if k is not None:
                        load[k] += f[c]
                elif plant.is_obstacle[a] or plant.is_obstacle[b]:
                    rob = b if plant.is_obstacle[a] else a
                    frame = np.array(d.contact.frame[c]).reshape(3, 3)
                    n = frame[0] * (1.0 if plant.is_obstacle[a] else -1.0)   # normal from the obstacle to the robot
                    rows.append([*d.contact.pos[c], *(f[c] * n), 1.0 if plant.is_body[rob] else 0.0])
            if rows:
                contacts = np.array(rows)
        ant = np.full((3, 3), np.nan)
        if self._antenna is not None:
            b0, b1, tip = self._antenna
            ant = np.array([d.xpos[b0], d.xpos[b1], d.geom_xpos[tip]])
        self._rows.append((plant.time_s + self.time_offset_s, plant.segment_frames(), np.array(d.xpos[self._legs]), feet,
                           load, ant, np.array(plant.body_pose()), plant.markers_xy(), contacts))

    def frames(self) -> BodyFrames:
        r = self._rows
        if not r:
            n, z = self.plant.robot.n_segments, np.zeros((0,))
            return BodyFrames(z, np.zeros((0, n, 3)), np.zeros((0, 2 * n, 3)), np.zeros((0, 2 * n, 3)), np.zeros((0, 2 * n)),
                              np.zeros((0, 3, 3)), np.zeros((0, 3)), np.zeros((0, 2, 2)), ())
        cols = list(zip(*r, strict=True))
        return BodyFrames(np.array(cols[0]), np.stack(cols[1]), np.stack(cols[2]), np.stack(cols[3]), np.stack(cols[4]),
                          np.stack(cols[5]), np.stack(cols[6]), np.stack(cols[7]), tuple(cols[8]))
