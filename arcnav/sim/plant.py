"""The MuJoCo plant: the model, stepping, the body's pose and what touches what.

:class:`Plant` owns one ``mujoco.MjModel`` / ``MjData`` built by
:func:`arcnav.sim.mjcf.build_mjcf`. It knows nothing of servo ticks (that is
:class:`arcnav.sim.servos.MujocoBus`); it gives

* :meth:`advance_to` -- step the physics to a time, running the monitors
  (body-obstacle contact check, the servo models' thermal / overload state)
  at ``simulation.monitor_rate_hz`` and any samplers (camera, recorder) at
  their own rates;
* :meth:`body_pose` -- the GM body frame of the physics (mean of the segment
  centres, mean segment heading, in the ground plane), which is what
  ``true_pose`` reports and what the library's primitives describe;
* :meth:`markers_xy` -- the head and tail marker sites;
* :meth:`reset` -- put the robot at a body-frame pose in a given joint shape,
  standing on the ground, and let it settle.

Contacts: every monitor sample looks at MuJoCo's active contacts and counts a
*body contact* when a segment box, thigh, shin or foot touches an obstacle
(the antenna touching is allowed and counted apart). ``contact_log`` keeps the
first few hundred body-contact samples (time, robot geom, obstacle, normal
force) for diagnosis.

:func:`planar_chain` is the GM chain's planar geometry (``../shared/docs/gm-model.md``
sec. 2) for given joint yaw angles: the tracker stand-in uses it to put the
marker pose into the body frame, :meth:`reset` to place the chain.
"""
from __future__ import annotations

import logging
import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import mujoco
import numpy as np
from numpy.typing import NDArray

from arcnav import se2
from arcnav.gm.robot import Robot
from arcnav.robot.servomap import ServoMap
from arcnav.sim.mjcf import ModelSpec, build_mjcf, stance_height_m
from arcnav.sim.physics import PhysicsSpec, Terrain
from arcnav.sim.world import HeightFieldData, StaticShape

__all__ = ["Plant", "planar_chain", "ChainGeometry", "ContactSample"]

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class ChainGeometry:
    """Planar chain in the head frame: ``centres (N, 2)``, ``headings (N,)``, ``markers (2, 2)`` (head, tail),
    and the body frame ``body (3,)`` (mean centre, mean heading)."""

    centres: NDArray[np.float64]
    headings: NDArray[np.float64]
    markers: NDArray[np.float64]
    body: NDArray[np.float64]

    @property
    def marker_pose(self) -> NDArray[np.float64]:
        """``[x, y, theta]`` of the marker midpoint with the tail-to-head heading (head frame)."""
        h, t = self.markers
        d = h - t
        return np.array([0.5 * (h[0] + t[0]), 0.5 * (h[1] + t[1]), math.atan2(d[1], d[0])])


def planar_chain(alpha_rad: Sequence[float] | NDArray[np.float64], robot: Robot) -> ChainGeometry:
    """The GM chain (segment 1 = head at the origin, heading 0) for joint yaw angles ``alpha_rad (N-1,)``."""
    a = np.asarray(alpha_rad, dtype=float).reshape(-1)
    if a.shape[0] != robot.n_segments - 1:
        raise ValueError(f"want {robot.n_segments - 1} yaw angles, got {a.shape[0]}")
    th = np.concatenate([[0.0], np.cumsum(a)])
    u = np.stack([np.cos(th), np.sin(th)], axis=-1)
    step = -(0.5 * robot.segment_length_m) * (u[:-1] + u[1:])
    c = np.concatenate([np.zeros((1, 2)), np.cumsum(step, axis=0)], axis=0)
    head = c[0] + robot.head_marker_offset_m * u[0]
    tail = c[-1] - robot.tail_marker_offset_m * u[-1]
    body = np.array([c[:, 0].mean(), c[:, 1].mean(), th.mean()])
    return ChainGeometry(centres=c, headings=th, markers=np.stack([head, tail]), body=body)


@dataclass(frozen=True)
class ContactSample:
    """A monitor sample at which a robot geom touched an obstacle."""

    t_s: float
    robot_geom: str
    obstacle: str
    normal_force_n: float


class Plant:
    """A MuJoCo model of the robot in its world (module doc).

    Parameters
    ----------
    robot : Robot
        The GM morphology (the library's robot).
    physics : PhysicsSpec
    wiring : ServoMap
        The plant's true servo wiring (which joints exist, the antenna).
    terrain : Terrain
    obstacles : StaticShape sequence
        Static obstacle geoms (world frame; see :mod:`arcnav.sim.world`).
    heightfield : HeightFieldData, optional
        Rough ground (the terrain's height field, drawn by the caller).
    timestep_s : float, optional
        Overrides the physics file's time step (tests run coarse).
    obstacle_labels : sequence of str, optional
        A name per obstacle for the contact log.
    """

    def __init__(self, robot: Robot, physics: PhysicsSpec, wiring: ServoMap, terrain: Terrain,
                 obstacles: Sequence[StaticShape] = (), heightfield: HeightFieldData | None = None,
                 timestep_s: float | None = None) -> None:
        wiring.check_robot(robot.n_segments)
        self.robot = robot
        self.physics = physics
        self.wiring = wiring
        self.terrain = terrain
        self.obstacles = tuple(obstacles)
        self.heightfield = heightfield
        self.spec = ModelSpec(robot, physics, wiring, terrain, self.obstacles, heightfield, timestep_s)
        self.xml = build_mjcf(self.spec)
        self.model = mujoco.MjModel.from_xml_string(self.xml)
        if heightfield is not None:
            z = np.asarray(heightfield.heights_m)
            span = float(z.max() - z.min()) or 1.0
            self.model.hfield_data[:] = ((z - z.min()) / span).reshape(-1)
        self.data = mujoco.MjData(self.model)
        m = self.model
        self.dt_s = float(m.opt.timestep)
        name = lambda kind, i: mujoco.mj_id2name(m, kind, i) or ""  # noqa: E731
        self.geom_names = tuple(name(mujoco.mjtObj.mjOBJ_GEOM, i) for i in range(m.ngeom))
        n = robot.n_segments
        self.seg_body = np.array([mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, f"seg{i}") for i in range(1, n + 1)])
        self.marker_site = np.array([mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, s) for s in ("marker_head", "marker_tail")])
        g = np.arange(m.ngeom)
        gn = self.geom_names
        self.is_obstacle = np.array([s.startswith("obstacle_") for s in gn])
        self.is_antenna = np.array([s.startswith("antenna") for s in gn])
        self.is_foot = np.array([s.startswith("foot_") for s in gn])
        self.is_ground = np.array([s == "ground" for s in gn])
        self.is_body = (m.geom_bodyid[g] > 0) & ~self.is_antenna & ~self.is_obstacle & ~self.is_ground
        self.foot_geoms = g[self.is_foot]
        self._has_obstacles = bool(self.is_obstacle.any())
        self.joint_names = tuple(s.name for s in wiring.all_servos)
        jid = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, j) for j in self.joint_names]
        self.qpos_adr = {j: int(m.jnt_qposadr[i]) for j, i in zip(self.joint_names, jid, strict=True)}
        self.dof_adr = {j: int(m.jnt_dofadr[i]) for j, i in zip(self.joint_names, jid, strict=True)}
        self.actuator = {j: mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_ACTUATOR, j) for j in self.joint_names}
        self.yaw_qpos = np.array([self.qpos_adr[f"yaw_{j}"] for j in range(1, n)])
        if "antenna" in self.qpos_adr:
            self.spring_qpos = int(m.jnt_qposadr[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, "antenna_spring")])
        self._steps = 0
        self._monitor_every = max(1, int(round(1.0 / (physics.simulation.monitor_rate_hz * self.dt_s))))
        self._next_monitor = 0
        self._monitors: list[Callable[[Plant, float], None]] = []
        self._samplers: list[list] = []       # [period_steps (float), next_step (float), fn]
        self.contact_log: list[ContactSample] = []
        self.max_contact_log = 500
        self.reset_counters()
        self.physics_wall_s = 0.0              # wall time spent inside mj_step (for the speed benchmark)
        self.base_friction = float(terrain.friction)

    # -- time -------------------------------------------------------------------------------
    @property
    def time_s(self) -> float:
        return self._steps * self.dt_s

    def add_monitor(self, fn: Callable[[Plant, float], None]) -> None:
        """Call ``fn(plant, dt_s)`` at every monitor sample (``dt_s`` = time since the last one)."""
        self._monitors.append(fn)

    def add_sampler(self, rate_hz: float, fn: Callable[[Plant], None]) -> Callable[[], None]:
        """Call ``fn(plant)`` at ``rate_hz`` (at the nearest step) from now on; returns a remover."""
        period = 1.0 / (float(rate_hz) * self.dt_s)
        entry: list[Any] = [period, float(self._steps), fn]
        self._samplers.append(entry)
        fn(self)
        entry[1] += period

        def remove() -> None:
            if entry in self._samplers:
                self._samplers.remove(entry)
        return remove

    def advance_to(self, t_s: float) -> None:
        """Step the physics until ``time_s >= t_s`` (to the nearest step), running monitors and samplers."""
        import time as _time  # noqa: PLC0415

        target = int(math.floor(t_s / self.dt_s + 0.5))
        m, d = self.model, self.data
        while self._steps < target:
            nxt = min(target, self._next_monitor)
            for e in self._samplers:
                nxt = min(nxt, int(math.ceil(e[1] - 1e-9)))
            k = max(1, nxt - self._steps)
            w0 = _time.perf_counter()
            mujoco.mj_step(m, d, nstep=k)
            self.physics_wall_s += _time.perf_counter() - w0
            self._steps += k
            if self._steps >= self._next_monitor:
                self._monitor(self._monitor_every * self.dt_s)
                self._next_monitor = self._steps + self._monitor_every
            for e in list(self._samplers):
                if self._steps >= e[1] - 1e-9:
                    e[2](self)
                    while e[1] <= self._steps + 1e-9:
                        e[1] += e[0]

    # -- state --------------------------------------------------------------------------------
    def segment_frames(self) -> NDArray[np.float64]:
        """``(N, 3)`` planar poses of the segments (centre x, y; heading of the segment's x axis)."""
        d = self.data
        xy = d.xpos[self.seg_body, :2]
        xm = d.xmat[self.seg_body].reshape(-1, 3, 3)
        th = np.arctan2(xm[:, 1, 0], xm[:, 0, 0])
        return np.column_stack([xy, th])

    def body_pose(self) -> tuple[float, float, float]:
        """The GM body frame of the physics: mean segment centre, mean (unwrapped) segment heading."""
        f = self.segment_frames()
        th = f[0, 2] + np.concatenate([[0.0], np.cumsum(se2.angle_diff(f[1:, 2], f[:-1, 2]))])
        return (float(f[:, 0].mean()), float(f[:, 1].mean()), float(se2.wrap_angle(th.mean())))

    def markers_xy(self) -> NDArray[np.float64]:
        """``(2, 2)`` world xy of the head and tail marker sites."""
        return np.array(self.data.site_xpos[self.marker_site, :2])

    def joint_angle(self, name: str) -> float:
        return float(self.data.qpos[self.qpos_adr[name]])

    def yaw_angles(self) -> NDArray[np.float64]:
        return np.array(self.data.qpos[self.yaw_qpos])

    def tilt_rad(self) -> float:
        """Largest angle of a segment's z axis from the vertical."""
        xm = self.data.xmat[self.seg_body].reshape(-1, 3, 3)
        return float(np.max(np.arccos(np.clip(xm[:, 2, 2], -1.0, 1.0))))

    def ground_height(self, xy: Sequence[float]) -> float:
        if self.heightfield is None:
            return 0.0
        return float(self.heightfield.height_at(np.asarray(xy, dtype=float)))

    # -- contacts -------------------------------------------------------------------------------
    def reset_counters(self) -> None:
        self.body_contact_samples = 0
        self.body_contact_events = 0
        self.antenna_contact_samples = 0
        self.max_body_force_n = 0.0
        self._in_body_contact = False
        self.contact_log = []

    def active_contacts(self) -> tuple[NDArray[np.int64], NDArray[np.int64], NDArray[np.float64]]:
        """``(geom1, geom2, normal force N)`` of MuJoCo's active contacts."""
        d = self.data
        nc = d.ncon
        if nc == 0:
            z = np.zeros(0, dtype=np.int64)
            return z, z, np.zeros(0)
        con = d.contact
        g = np.asarray(con.geom[:nc], dtype=np.int64)
        adr = np.asarray(con.efc_address[:nc], dtype=np.int64)
        f = np.where(adr >= 0, d.efc_force[np.maximum(adr, 0)], 0.0)   # first efc row: the normal force
        return g[:, 0], g[:, 1], np.asarray(f, dtype=float)

    def foot_loads_n(self) -> NDArray[np.float64]:
        """``(2N,)`` normal force on each foot from the ground (N), feet in geom order."""
        g1, g2, f = self.active_contacts()
        out = np.zeros(self.model.ngeom)
        ground = self.is_ground[g1] | self.is_ground[g2]
        other = np.where(self.is_ground[g1], g2, g1)
        np.add.at(out, other[ground], f[ground])
        return out[self.foot_geoms]

    def _monitor(self, dt_s: float) -> None:
        self._check_contacts()
        for fn in self._monitors:
            fn(self, dt_s)

    def _check_contacts(self) -> None:
        d = self.data
        nc = d.ncon
        if nc == 0 or not self._has_obstacles:
            self._in_body_contact = False
            return
        g = d.contact.geom[:nc]
        obst = self.is_obstacle[g]
        if not obst.any():
            self._in_body_contact = False
            return
        g1, g2, f = self.active_contacts()
        obst1, obst2 = obst[:, 0], obst[:, 1]
        rob = np.where(obst1, g2, g1)
        with_obst = obst1 | obst2
        body = with_obst & self.is_body[rob]
        if (with_obst & self.is_antenna[rob]).any():
            self.antenna_contact_samples += 1
        if not body.any():
            self._in_body_contact = False
            return
        self.body_contact_samples += 1
        if not self._in_body_contact:
            self.body_contact_events += 1
        self._in_body_contact = True
        k = int(np.argmax(np.where(body, f, -1.0)))
        self.max_body_force_n = max(self.max_body_force_n, float(f[k]))
        if len(self.contact_log) < self.max_contact_log:
            ob = g1[k] if obst1[k] else g2[k]
            self.contact_log.append(ContactSample(self.time_s, self.geom_names[rob[k]], self.geom_names[ob], float(f[k])))

    # -- set-up ------------------------------------------------------------------------------
    def set_friction_scale(self, scale: float) -> None:
        """Scale the ground's friction (per-trial variation in experiments)."""
        gid = int(np.flatnonzero(self.is_ground)[0])
        self.model.geom_friction[gid, 0] = self.base_friction * float(scale)

    def reset(self, pose: Sequence[float], joint_angles_rad: Mapping[str, float] | None = None,
              settle_s: float | None = None, hold: Callable[[Plant], None] | None = None) -> None:
        """Place the robot with its GM body frame at world ``pose`` in the shape ``joint_angles_rad``
        (joint name -> rad; missing joints 0), feet on the ground, and let it stand ``settle_s``
        (default the physics file's) with every actuator holding that shape.

        ``hold(plant)`` is called after the shape is set and before settling (the servo bus uses it to
        hold the shape with torque on). Time restarts at 0 once the robot stands; the contact counters
        are cleared and the samplers removed (add them after the reset).
        """
        m, d = self.model, self.data
        mujoco.mj_resetData(m, d)
        q = {j: 0.0 for j in self.joint_names}
        q.update({k: float(v) for k, v in (joint_angles_rad or {}).items() if k in q})
        for j, v in q.items():
            d.qpos[self.qpos_adr[j]] = v
        alpha = np.array([q[f"yaw_{j}"] for j in range(1, self.robot.n_segments)])
        chain = planar_chain(alpha, self.robot)
        T_world_head = se2.compose(np.asarray(pose, dtype=float), se2.inverse(chain.body))
        # stand on the ground: the highest ground point under the feet and segments, plus 2 mm
        foot_xy = se2.apply(T_world_head[None, :], chain.centres)
        z_ground = max(self.ground_height(p) for p in foot_xy) if self.heightfield is not None else 0.0
        if self.heightfield is not None:
            r = self.robot.leg_length_m + 0.5 * self.robot.hip_width_m
            ring = np.array([[r * math.cos(a), r * math.sin(a)] for a in np.linspace(0, 2 * math.pi, 8, endpoint=False)])
            z_ground = max(z_ground, max(self.ground_height(c + o) for c in foot_xy for o in ring))
        z = stance_height_m(self.physics) + z_ground + (0.002 if self.heightfield is not None else 0.0)
        d.qpos[0:3] = [T_world_head[0], T_world_head[1], z]
        half = 0.5 * T_world_head[2]
        d.qpos[3:7] = [math.cos(half), 0.0, 0.0, math.sin(half)]
        for j, v in q.items():
            d.ctrl[self.actuator[j]] = v
        self._steps = 0
        self._next_monitor = 0
        d.time = 0.0
        mujoco.mj_forward(m, d)
        if hold is not None:
            hold(self)
        self.reset_counters()
        settle = self.physics.simulation.settle_s if settle_s is None else float(settle_s)
        self._samplers = []
        self.advance_to(settle)
        # time restarts at 0 after settling, so a run's clock starts with the robot standing
        self._steps = 0
        self._next_monitor = 0
        d.time = 0.0
        self.reset_counters()

    def __repr__(self) -> str:  # pragma: no cover
        return (f"Plant({self.robot.name}, terrain {self.terrain.name}, {len(self.obstacles)} obstacles, "
                f"dt {self.dt_s * 1e3:g} ms)")
