"""The robots a run can drive, by name: one :class:`RobotSpec` each, instead of string branches in every front end.

``arcnav run --robot NAME``, ``arcnav eval``'s ``robots`` and the run log's header all go through here:

* ``sim`` -- :class:`~arcnav.robot.simulated.SimulatedRobot`, the library's motion with noise and model
  error in a true world (``--noise``, ``--turn-scale``, ``--drift``);
* ``mujoco`` -- :class:`~arcnav.robot.hardware.DynamixelRobot` on the MuJoCo physics plant
  (``--terrain``, ``--friction``, ``--physics``, ``--servo-map``);
* ``dynamixel`` -- :class:`~arcnav.robot.hardware.DynamixelRobot` on a real servo bus (``--port``,
  ``--servo-map``, ``--tracker-port``).

A spec knows which :class:`RobotOptions` fields are its own (:meth:`RobotSpec.check` refuses the others,
naming the flags), which modules a run must import before its signal guard goes up, how to open the robot
and what the run log's header says about it. A new robot kind is one more entry in :func:`robot_specs`.
"""
from __future__ import annotations

import importlib
from collections.abc import Callable
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any

from arcnav.errors import InputError

__all__ = ["RobotOptions", "RobotSpec", "robot_specs", "robot_spec", "robot_names", "simulated_robot_names"]


@dataclass(frozen=True)
class RobotOptions:
    """What a front end says about the robot beyond the map and the library (``None``: not given).

    ``seed``, ``tracker`` and ``record_rate_hz`` are every simulator's; the others belong to the robots
    whose :attr:`RobotSpec.own` lists them.
    """

    seed: int = 0
    tracker: bool = True
    noise: float | None = None
    turn_scale: float | None = None
    drift_m: float | None = None
    terrain: str | None = None
    friction: float | None = None
    physics: Path | str | None = None
    servo_map: Path | str | None = None
    port: str | None = None
    tracker_port: int | None = None
    record_rate_hz: float | None = None
    antenna_length_m: float | None = None
    antenna_angles_rad: tuple[float, ...] | None = None
    clock: Any = None
    contact_source: str | None = None


#: The flag of each RobotOptions field (for messages).
FLAGS = {"noise": "--noise", "turn_scale": "--turn-scale", "drift_m": "--drift", "terrain": "--terrain",
         "friction": "--friction", "physics": "--physics", "servo_map": "--servo-map", "port": "--port",
         "tracker_port": "--tracker-port", "antenna_length_m": "antenna_length_m",
         "antenna_angles_rad": "antenna_angles_deg", "clock": "clock", "contact_source": "contact_source"}
_COMMON = frozenset({"seed", "tracker", "record_rate_hz"})


@dataclass(frozen=True)
class RobotSpec:
    """One robot kind (module doc).

    ``simulated``: it walks a true world (``--world``) and reports the true pose; ``own``: the
    :class:`RobotOptions` fields it takes; ``modules``: imported before a run's signal guard is
    installed (a signal inside an import would leave a half-initialised module); ``opener`` builds the
    robot; ``contact_text`` names what its collision counter counts, in a run's summary; ``sim_header`` says
    how a simulated robot is simulated, in the run log's header (``None``: a real robot).
    """

    name: str
    summary: str
    simulated: bool
    own: frozenset[str]
    modules: tuple[str, ...]
    opener: Callable[[RobotSpec, Any, Any, tuple[float, float, float], RobotOptions, Any], Any]
    contact_text: str = ""
    sim_header: Callable[[RobotOptions], dict[str, Any]] | None = None

    def check(self, options: RobotOptions, flag: str = "--robot") -> None:
        """Refuse options given for another robot (an :class:`InputError` naming their flags)."""
        foreign = [FLAGS[f.name] for f in fields(options)
                   if f.name not in _COMMON and f.name not in self.own and getattr(options, f.name) is not None]
        if foreign:
            owners = {FLAGS[n]: [s.name for s in robot_specs() if n in s.own] for n in FLAGS}
            parts = [f"{fl} is for --robot {' or '.join(owners[fl])}" for fl in foreign]
            raise InputError(flag, f"{self.name}: " + "; ".join(parts))

    def import_modules(self) -> None:
        for m in self.modules:
            importlib.import_module(m)

    def open(self, library: Any, world: Any, start: tuple[float, float, float], options: RobotOptions,
             transaction_guard: Any = None) -> Any:
        """The robot, ready to run from ``start`` (raises :class:`InputError` when it cannot be prepared)."""
        self.check(options)
        return self.opener(self, library, world, start, options, transaction_guard)

    def header(self, world: str | None, map_path: str, options: RobotOptions) -> dict[str, Any]:
        """The run log header's ``robot``, ``world`` and ``sim`` (``docs/run-format.md``): a simulated robot
        walks ``world`` (default the planning map) and says how it is simulated; a real one neither."""
        if self.sim_header is None:
            return {"robot": self.name, "world": None, "sim": None}
        return {"robot": self.name, "world": world or map_path, "sim": self.sim_header(options)}


#: The sim robot's error model when a front end does not give it (no noise scale change, no turn error, no drift)
_SIM_DEFAULTS = {"noise": 1.0, "turn_scale": 1.0, "drift_m": 0.0}


def _sim(o: RobotOptions, name: str) -> float:
    v = getattr(o, name)
    return float(_SIM_DEFAULTS[name] if v is None else v)


def _sim_header(o: RobotOptions) -> dict[str, Any]:
    return {"seed": o.seed, "noise": _sim(o, "noise"), "turn_scale": _sim(o, "turn_scale"),
            "drift_m_per_cycle": _sim(o, "drift_m"), "tracker": o.tracker}


def _mujoco_header(o: RobotOptions) -> dict[str, Any]:
    return {"seed": o.seed, "tracker": o.tracker, "plant": "mujoco", "terrain": o.terrain, "friction": o.friction,
            "physics": None if o.physics is None else str(o.physics)}


def _open_sim(spec: RobotSpec, lib: Any, world: Any, start: tuple[float, float, float], o: RobotOptions,
              guard: Any) -> Any:
    import numpy as np  # noqa: PLC0415

    from arcnav.robot.simulated import SimulatedRobot  # noqa: PLC0415

    antenna: dict[str, Any] = {}
    if o.antenna_length_m is not None:
        antenna["antenna_length_m"] = float(o.antenna_length_m)
    if o.antenna_angles_rad is not None:
        antenna["antenna_angles_rad"] = tuple(o.antenna_angles_rad)
    return SimulatedRobot(world, lib, np.random.default_rng(o.seed), start, noise=_sim(o, "noise"),
                          turn_scale=_sim(o, "turn_scale"), drift_m_per_cycle=_sim(o, "drift_m"),
                          tracker=o.tracker, **antenna)


def _open_mujoco(spec: RobotSpec, lib: Any, world: Any, start: tuple[float, float, float], o: RobotOptions,
                 guard: Any) -> Any:
    from arcnav.sim import open_mujoco_robot  # noqa: PLC0415

    return open_mujoco_robot(lib, physics=o.physics, world=world, terrain=o.terrain, friction=o.friction,
                             start_pose=start, seed=o.seed, tracker=o.tracker, servo_map=o.servo_map,
                             record_rate_hz=o.record_rate_hz)


def _open_dynamixel(spec: RobotSpec, lib: Any, world: Any, start: tuple[float, float, float], o: RobotOptions,
                    guard: Any) -> Any:
    if o.port is None or o.servo_map is None:
        raise InputError("--robot", "dynamixel needs --port DEV and --servo-map FILE")
    try:
        from arcnav.robot.hardware import DynamixelRobot  # noqa: PLC0415
        from arcnav.robot.udp_tracker import UdpTracker  # noqa: PLC0415
    except ImportError as exc:
        raise InputError("--robot", f"dynamixel: the hardware layer arcnav.robot.hardware is not available ({exc})") from None
    source = UdpTracker(o.tracker_port) if o.tracker_port is not None else None  # None: dead reckoning
    extra: dict[str, Any] = {}
    if o.clock is not None:
        extra["clock"] = o.clock
    if o.contact_source is not None:
        extra["contact_source"] = o.contact_source
    return DynamixelRobot.open(o.port, o.servo_map, lib, pose_source=source, close_pose_source=True,
                               start_pose=tuple(start), transaction_guard=guard, **extra)


def robot_specs() -> tuple[RobotSpec, ...]:
    """Every robot kind, the default (``sim``) first."""
    return (
        RobotSpec("sim", "the library's motion with noise and model error in a true world", True,
                  frozenset({"noise", "turn_scale", "drift_m", "antenna_length_m", "antenna_angles_rad"}),
                  ("arcnav.robot.simulated",), _open_sim,
                  "collisions (sim, sampled poses): {n}", _sim_header),
        RobotSpec("dynamixel", "DynamixelRobot on a real servo bus", False,
                  frozenset({"port", "servo_map", "tracker_port", "clock", "contact_source"}), ("arcnav.robot.hardware",),
                  _open_dynamixel),
        RobotSpec("mujoco", "DynamixelRobot on the MuJoCo physics plant", True,
                  frozenset({"terrain", "friction", "physics", "servo_map"}), ("arcnav.sim",), _open_mujoco,
                  "body-obstacle contact (plant, {n} monitor samples)", _mujoco_header),
    )


def robot_names() -> tuple[str, ...]:
    return tuple(s.name for s in robot_specs())


def simulated_robot_names() -> tuple[str, ...]:
    """The robots a sweep can run (they walk a true world): ``arcnav eval``'s ``robots``."""
    return tuple(s.name for s in robot_specs() if s.simulated)


def robot_spec(name: str, flag: str = "--robot") -> RobotSpec:
    """The spec of robot ``name`` (an :class:`InputError` naming ``flag`` for an unknown one)."""
    for s in robot_specs():
        if s.name == name:
            return s
    raise InputError(flag, f"unknown robot {name!r} (choose from {', '.join(robot_names())})")
