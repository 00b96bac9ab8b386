"""The robot on the plant: :class:`arcnav.robot.hardware.DynamixelRobot` driving a :class:`MujocoBus`.

:func:`open_mujoco_robot` builds the whole stand-in for a real robot from a
primitive library (its robot and gait), the robot's physics file, a true
world and a terrain: the :class:`~arcnav.sim.plant.Plant`, its
:class:`~arcnav.sim.servos.MujocoBus` (the true wiring), the overhead tracker
stand-in and the physics clock, and returns a :class:`MujocoRobot`: the
unchanged ``DynamixelRobot`` control loop (joint targets in ticks at the servo
map's control rate, tracking error, faults, antenna load -> contacts and the
stop force, blending) plus what only a simulator knows: ``true_pose`` (the
physics' GM body frame) in every observation and ``collisions`` (monitor
samples at which a segment or a leg touched an obstacle).
"""
from __future__ import annotations

import logging
from collections.abc import Mapping, Sequence
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

from arcnav.errors import InputError
from arcnav.execution.robot_interface import CycleCommand, Observation
from arcnav.maps.model import Map
from arcnav.primitives.library import PrimitiveLibrary
from arcnav.robot.hardware import DynamixelRobot
from arcnav.robot.joints import GaitModel
from arcnav.robot.servomap import ServoMap, load_servo_map
from arcnav.sim.physics import PhysicsSpec, load_physics, physics_path_for
from arcnav.sim.plant import Plant
from arcnav.sim.record import BodyRecorder
from arcnav.sim.servos import MujocoBus
from arcnav.sim.tracker import PlantClock, PlantTracker
from arcnav.sim.world import height_field, obstacle_shapes, wall_shapes

__all__ = ["MujocoRobot", "open_mujoco_robot", "build_plant", "resolve_physics", "gait_shape"]

log = logging.getLogger(__name__)


class MujocoRobot(DynamixelRobot):
    """``DynamixelRobot`` on a plant, with the simulator's truth (module doc)."""

    def __init__(self, plant: Plant, bus: MujocoBus, servo_map: ServoMap, library: PrimitiveLibrary,
                 tracker: PlantTracker | None, **kwargs: Any) -> None:
        super().__init__(bus, servo_map, library, pose_source=tracker, clock=PlantClock(plant), **kwargs)  # type: ignore[arg-type]
        self.plant = plant
        self.plant_bus = bus
        self.tracker = tracker
        self.recorder: BodyRecorder | None = None

    def execute(self, command: CycleCommand) -> Observation:
        obs = super().execute(command)
        return replace(obs, true_pose=self.plant.body_pose())

    @property
    def collisions(self) -> int:
        """Monitor samples so far at which the robot's body or legs touched an obstacle."""
        return int(self.plant.body_contact_samples)

    def summary(self) -> dict[str, Any]:
        """What the plant saw (contacts, forces, temperatures) for reports and logs."""
        p = self.plant
        temps = self.plant_bus.temperatures_c()
        return {"sim_time_s": p.time_s, "body_contact_samples": p.body_contact_samples,
                "body_contact_events": p.body_contact_events, "max_body_contact_force_n": p.max_body_force_n,
                "antenna_contact_samples": p.antenna_contact_samples, "max_temperature_c": max(temps.values()),
                "voltage_v": self.plant_bus.voltage_v, "first_body_contacts": [
                    {"t_s": c.t_s, "robot_geom": c.robot_geom, "obstacle": c.obstacle, "normal_force_n": c.normal_force_n}
                    for c in p.contact_log[:5]]}


def resolve_physics(physics: str | Path | PhysicsSpec | None, robot_name: str) -> PhysicsSpec:
    """A physics spec: given, a file path, or the shipped file of ``robot_name``."""
    if isinstance(physics, PhysicsSpec):
        return physics
    path = physics_path_for(robot_name) if physics is None else Path(physics)
    return load_physics(path)


def gait_shape(library: PrimitiveLibrary, command: CycleCommand, lift_rad: float, phase: float = 0.0) -> dict[str, float]:
    """Joint angles (rad, by joint name) of a command's cycle at ``phase`` (for placing the robot)."""
    model = GaitModel.from_library(library, lift_rad=lift_rad)
    by = model.targets(command.a3_deg, command.k1, command.direction, np.array([phase])).by_name()
    return {k: float(v[0]) for k, v in by.items()}


def build_plant(library: PrimitiveLibrary, physics: PhysicsSpec, *, world: Map | None = None, terrain: str | None = None,
                friction: float | None = None, wiring: ServoMap | None = None, walls: bool = True,
                rng: np.random.Generator | None = None, timestep_s: float | None = None,
                extent: Sequence[float] | None = None) -> tuple[Plant, MujocoBus]:
    """The plant and its bus for a library's robot (see :func:`open_mujoco_robot` for the arguments).

    ``extent`` ``(xmin, ymin, xmax, ymax)`` sizes the height field when there is no world (default +-6 m).
    """
    robot = library.robot_model   # the library's typed robot (an InputError without a GM morphology)
    if physics.robot != robot.name:
        raise InputError(physics.source, f"is for robot {physics.robot!r}, the library's robot is {robot.name!r}")
    wiring = wiring if wiring is not None else load_servo_map(physics.servo_map_path)
    wiring.check_robot(robot.n_segments, physics.source)
    ter = physics.terrain(terrain, friction)
    shapes = []
    if world is not None:
        shapes = obstacle_shapes(world, physics.obstacle_height_m)
        if walls:
            shapes += wall_shapes(world, physics.obstacle_height_m, physics.wall_thickness_m)
    hf = None
    if ter.heightfield is not None:
        bounds = world.bounds if world is not None else tuple(extent or (-6.0, -6.0, 6.0, 6.0))
        hf = height_field(ter.heightfield, bounds, rng if rng is not None else np.random.default_rng(0))  # type: ignore[arg-type]
    plant = Plant(robot, physics, wiring, ter, shapes, hf, timestep_s=timestep_s)
    return plant, MujocoBus(plant, wiring)


def open_mujoco_robot(library: PrimitiveLibrary, *, physics: str | Path | PhysicsSpec | None = None,
                      world: Map | None = None, terrain: str | None = None, friction: float | None = None,
                      start_pose: Sequence[float] = (0.0, 0.0, 0.0), seed: int = 0, tracker: bool = True,
                      servo_map: ServoMap | str | Path | None = None, wiring: ServoMap | str | Path | None = None,
                      timestep_s: float | None = None, walls: bool = True, contact_source: str | None = "auto",
                      start_shape: Mapping[str, float] | None = None, tracker_frame: str = "body",
                      record_rate_hz: float | None = None, **robot_kwargs: Any) -> MujocoRobot:
    """The robot of ``library`` as a MuJoCo plant driven by ``DynamixelRobot``, ready to run.

    Parameters
    ----------
    library : PrimitiveLibrary
        The library the executor plans with: its robot and gait are the plant's morphology and the
        joint targets.
    physics : path or PhysicsSpec, optional
        Default ``robots/<robot>.physics.yaml``.
    world : Map, optional
        The true world: its obstacles become static geoms and its edge walls (``walls``).
    terrain, friction : optional
        A preset of the physics file (default its default) and a friction override.
    start_pose : (3,)
        World pose of the GM body frame at the start (the robot stands straight there).
    seed : int
        Seeds the tracker noise and the rough ground.
    tracker : bool
        Observe the pose with the tracker stand-in each cycle; False: dead reckoning.
    servo_map : optional
        The servo map the robot's software uses (default: the true wiring). Give a different one
        to see what a wrong sign or zero does.
    wiring : optional
        The plant's true wiring (default: the physics file's ``servo_map``).
    timestep_s : float, optional
        Overrides the physics file's time step.
    contact_source : "auto", "antenna" or None
        As for ``DynamixelRobot.open``.
    start_shape : mapping, optional
        Joint angles (rad) the robot stands in at the start (default straight, legs out, feet down).
    record_rate_hz : float, optional
        Record the physics body at this rate (``robot.recorder``, for Rerun).
    **robot_kwargs
        ``read_every``, ``blend_fraction`` for ``DynamixelRobot``.
    """
    robot_name = library.robot_name
    spec = resolve_physics(physics, robot_name)
    rng = np.random.default_rng(int(seed))
    ter_rng, trk_rng = rng.spawn(2)
    wmap = wiring if wiring is None or isinstance(wiring, ServoMap) else load_servo_map(wiring)
    plant, bus = build_plant(library, spec, world=world, terrain=terrain, friction=friction, wiring=wmap, walls=walls,
                             rng=ter_rng, timestep_s=timestep_s,
                             extent=(start_pose[0] - 8, start_pose[1] - 8, start_pose[0] + 8, start_pose[1] + 8))
    smap = bus.wiring if servo_map is None else (servo_map if isinstance(servo_map, ServoMap) else load_servo_map(servo_map))
    plant.reset(start_pose, start_shape, hold=bus.hold_present)
    trk = PlantTracker(plant, trk_rng, frame=tracker_frame) if tracker else None
    if contact_source == "auto":
        contact_source = "antenna" if smap.antenna is not None else None
    bot = MujocoRobot(plant, bus, smap, library, trk, contact_source=contact_source,
                      start_pose=tuple(float(v) for v in start_pose), **robot_kwargs)
    bot.prepare()
    if record_rate_hz:
        bot.recorder = BodyRecorder(plant, record_rate_hz)
        bot.recorder.attach()
    log.info("mujoco plant: %s, terrain %s (friction %.2f), %d obstacle geoms, dt %.1f ms", plant.robot.name,
             plant.terrain.name, plant.terrain.friction, len(plant.obstacles), 1e3 * plant.dt_s)
    return bot
