"""Servo-map files: which Dynamixel drives which joint, and radians <-> ticks.

A servo map (YAML, ``format: arcnav.servomap``, ``version: 1``) says how a
robot's joints are wired::

    format: arcnav.servomap
    version: 1
    robot: robophysical          # the library robot it is for (name, informative)
    n_segments: 5                # must equal the library's robot.n_segments
    port: {baud_rate: 1000000, protocol: 2.0}
    control_rate_hz: 50          # joint targets streamed per second
    read_every: 1                # read present positions every k-th tick
    step_lift_deg: 25            # stepping servo angle at mid-swing
    limits: {min_voltage_v: 10.0, max_voltage_v: 12.8, max_temperature_c: 70, max_tracking_error_deg: 15}
    fault_actions: {hardware_error: stop, voltage: stop, temperature: stop, tracking_error: stop}
    joints:
      - {name: yaw_1, id: 1, model: 2XL430, sign: 1, zero_ticks: 2048, min_ticks: 1024, max_ticks: 3072}
      ...
      - {name: antenna, id: 40, model: XL430, sign: 1, zero_ticks: 2048, min_ticks: 1536, max_ticks: 2560,
         length_m: 0.15, side_offset_m: 0.02, stall_torque_nm: 1.4, contact_force_n: 1.0, stop_force_n: 3.0}

Joint names: ``yaw_1..yaw_{N-1}`` and ``shoulder_L0, shoulder_R0, ..``,
``step_L0, ..`` (legs 0..N-1 from the head) are required; ``pitch_1..`` are
optional (all or none); ``antenna`` is optional. A joint's servo angle is
``ticks = zero_ticks + sign * angle_rad * 4096 / (2 pi)``, clamped to
``[min_ticks, max_ticks]``.

``fault_actions`` (optional) says, per limit, whether a fault stops the run
(``stop``, the default for every limit) or is only logged (``warn``). A servo
that no longer answers, or a bus that fails, always stops the run; a control
loop that cannot keep ``control_rate_hz`` always only warns.

:func:`load_servo_map` validates everything and raises
:class:`~arcnav.errors.InputError` naming the file with a one-line problem.
"""
from __future__ import annotations

import math
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from arcnav.errors import InputError
from arcnav.fields import mapping as read_mapping
from arcnav.fields import number as read_number
from arcnav.robot.joints import joint_names
from arcnav.textio import read_document

__all__ = [
    "FORMAT", "VERSION", "TICKS_PER_TURN", "CENTRE_TICKS", "MODELS", "BAUD_RATES",
    "Servo", "Antenna", "ServoLimits", "FaultActions", "ServoMap", "load_servo_map", "servo_map_from_dict",
]

FORMAT = "arcnav.servomap"
VERSION = 1
TICKS_PER_TURN = 4096
CENTRE_TICKS = 2048
MAX_TICKS = 4095
MODELS = {"XL430": 1060, "2XL430": 1090}  # model name -> Dynamixel model number (XL430-W250, 2XL430-W250)
BAUD_RATES = (9600, 57600, 115200, 1000000, 2000000, 3000000, 4000000, 4500000)
_RAD_TO_TICKS = TICKS_PER_TURN / (2.0 * math.pi)

_TOP_KEYS = {"format", "version", "robot", "n_segments", "port", "control_rate_hz", "read_every",
             "step_lift_deg", "limits", "fault_actions", "joints", "description"}
_FAULT_ACTION_KEYS = {"hardware_error", "voltage", "temperature", "tracking_error"}
_PORT_KEYS = {"baud_rate", "protocol"}
_LIMIT_KEYS = {"min_voltage_v", "max_voltage_v", "max_temperature_c", "max_tracking_error_deg", "tracking_lag_s"}
_JOINT_KEYS = {"name", "id", "model", "sign", "zero_ticks", "min_ticks", "max_ticks"}
_ANTENNA_KEYS = {"length_m", "side_offset_m", "stall_torque_nm", "contact_force_n", "stop_force_n"}
_NAME_RE = re.compile(r"^(yaw|pitch)_(\d+)$|^(shoulder|step)_([LR])(\d+)$|^antenna$")


@dataclass(frozen=True)
class Servo:
    """One servo: the joint it drives and how its ticks map to the joint angle."""

    name: str
    id: int
    model: str
    sign: int
    zero_ticks: int
    min_ticks: int
    max_ticks: int

    def to_ticks(self, angle_rad: float) -> tuple[int, bool]:
        """``(ticks, clamped)`` for a joint angle (rad)."""
        raw = self.zero_ticks + self.sign * angle_rad * _RAD_TO_TICKS
        t = int(round(raw))
        c = min(max(t, self.min_ticks), self.max_ticks)
        return c, c != t

    def to_rad(self, ticks: int | float) -> float:
        """Joint angle (rad) of a servo position (ticks)."""
        return self.sign * (float(ticks) - self.zero_ticks) / _RAD_TO_TICKS + 0.0  # never -0.0

    @property
    def model_number(self) -> int:
        return MODELS[self.model]


@dataclass(frozen=True)
class Antenna:
    """The force-sensing antenna: a servo whose present load means contact.

    ``length_m`` pivot-to-tip (the pivot sits at the head segment's front
    edge); ``side_offset_m`` lateral offset of the contact point from the tip
    toward the touched side; the sensed force is
    ``|load| / 1000 * stall_torque_nm / length_m`` (N, load in 0.1 % units);
    a force >= ``contact_force_n`` is a contact, >= ``stop_force_n`` stops the cycle.
    Sign: a positive load (after the servo's ``sign``) is an obstacle on the
    antenna's left.
    """

    servo: Servo
    length_m: float = 0.15
    side_offset_m: float = 0.02
    stall_torque_nm: float = 1.4
    contact_force_n: float = 1.0
    stop_force_n: float = 3.0

    def force_n(self, load_permille: int) -> float:
        """Sensed force (N) of a present load (signed, 0.1 % of stall torque)."""
        return abs(load_permille) / 1000.0 * self.stall_torque_nm / self.length_m

    def side_sign(self, load_permille: int) -> float:
        """``+1`` obstacle on the left, ``-1`` on the right."""
        return 1.0 if self.servo.sign * load_permille > 0 else -1.0


@dataclass(frozen=True)
class ServoLimits:
    """Fault limits checked every cycle.

    ``max_tracking_error_deg``: a servo further than this from its goal is stalled or blocked, where
    "its goal" is the nearest of the goals written over the last ``tracking_lag_s`` (0: the latest
    goal only). A loaded position servo follows a fast goal late, not off it: on the MuJoCo plant
    the yaw servos run up to 15 deg behind the latest goal in the cycle that reverses a turn, but
    within 2.3 deg of one of the goals of the last 0.16 s; a blocked servo is far from all of them.
    """

    min_voltage_v: float = 10.0
    max_voltage_v: float = 12.8
    max_temperature_c: float = 70.0
    max_tracking_error_deg: float = 15.0
    tracking_lag_s: float = 0.0


@dataclass(frozen=True)
class FaultActions:
    """Per limit: ``True`` when a fault of that kind stops the run (``stop``), ``False`` to only warn."""

    hardware_error: bool = True
    voltage: bool = True
    temperature: bool = True
    tracking_error: bool = True

    def stops(self, kind: str) -> bool:
        """Whether a fault of ``kind`` (:data:`arcnav.execution.robot_interface.FAULT_KINDS`) stops the run."""
        if kind in ("servo_lost", "bus"):
            return True
        if kind == "rate":
            return False
        return bool(getattr(self, kind))


@dataclass(frozen=True)
class ServoMap:
    """A validated servo map (see the module docstring for the file)."""

    n_segments: int
    servos: tuple[Servo, ...]
    antenna: Antenna | None = None
    baud_rate: int = 1000000
    protocol: float = 2.0
    control_rate_hz: float = 50.0
    read_every: int = 1
    step_lift_rad: float = math.radians(25.0)
    limits: ServoLimits = field(default_factory=ServoLimits)
    fault_actions: FaultActions = field(default_factory=FaultActions)
    robot: str = ""
    source: str = "<servo map>"

    @property
    def gait_servos(self) -> tuple[Servo, ...]:
        """The servos the gait drives (all but the antenna), in file order."""
        return tuple(s for s in self.servos if s.name != "antenna")

    @property
    def all_servos(self) -> tuple[Servo, ...]:
        return self.servos + ((self.antenna.servo,) if self.antenna is not None else ())

    @property
    def ids(self) -> tuple[int, ...]:
        return tuple(s.id for s in self.all_servos)

    @property
    def has_pitch(self) -> bool:
        return any(s.name.startswith("pitch_") for s in self.servos)

    def by_name(self, name: str) -> Servo:
        for s in self.all_servos:
            if s.name == name:
                return s
        raise KeyError(name)

    def by_id(self, servo_id: int) -> Servo:
        for s in self.all_servos:
            if s.id == servo_id:
                return s
        raise KeyError(servo_id)

    def check_robot(self, n_segments: int, source: str | None = None) -> None:
        """Raise :class:`InputError` unless the map drives an ``n_segments`` robot."""
        if int(n_segments) != self.n_segments:
            raise InputError(source or self.source,
                             f"servo map is for {self.n_segments} segments, the library's robot has {n_segments}")

    def to_ticks(self, angles_rad: Mapping[str, float]) -> tuple[dict[int, int], int]:
        """``({id: ticks}, n_clamped)`` of joint angles by name (rad)."""
        out: dict[int, int] = {}
        n_clamped = 0
        for name, a in angles_rad.items():
            s = self.by_name(name)
            t, c = s.to_ticks(float(a))
            out[s.id] = t
            n_clamped += int(c)
        return out, n_clamped

    def to_rad(self, ticks: Mapping[int, int]) -> dict[str, float]:
        """Joint angles by name (rad) of servo positions by ID (ticks)."""
        return {self.by_id(i).name: self.by_id(i).to_rad(t) for i, t in ticks.items()}

    def ticks_array(self, angles_rad: NDArray[np.float64], servos: Sequence[Servo]) -> tuple[NDArray[np.int64], int]:
        """Vectorised :meth:`Servo.to_ticks`: ``angles_rad (..., S)`` for ``servos`` -> ticks, n_clamped."""
        a = np.asarray(angles_rad, dtype=float)
        zero = np.array([s.zero_ticks for s in servos], dtype=float)
        sign = np.array([s.sign for s in servos], dtype=float)
        lo = np.array([s.min_ticks for s in servos])
        hi = np.array([s.max_ticks for s in servos])
        raw = np.rint(zero + sign * a * _RAD_TO_TICKS).astype(np.int64)
        t = np.clip(raw, lo, hi)
        return t, int(np.count_nonzero(t != raw))


# -- validation -------------------------------------------------------------------

def _num(src: str, where: str, v: Any, kind: type = float, lo: float | None = None, hi: float | None = None,
         positive: bool = False) -> Any:
    return read_number(v, src, where, kind=kind, lo=lo, hi=hi, positive=positive)   # the reader toolkit's check


def _mapping(src: str, where: str, v: Any, allowed: set[str]) -> Mapping[str, Any]:
    return read_mapping(v, src, where, allowed)


def _servo(src: str, i: int, d: Any) -> tuple[Servo, Mapping[str, Any]]:
    where = f"joints[{i}]"
    name = d.get("name") if isinstance(d, Mapping) else None
    if isinstance(name, str):
        where = f"joint {name!r}"
    allowed = _JOINT_KEYS | (_ANTENNA_KEYS if name == "antenna" else set())
    d = _mapping(src, where, d, allowed)
    for key in sorted(_JOINT_KEYS):
        if key not in d:
            raise InputError(src, f"{where} is missing '{key}'")
    if not isinstance(name, str) or not _NAME_RE.match(name):
        raise InputError(src, f"{where}: bad joint name {name!r} (yaw_J, pitch_J, shoulder_L0/R0.., step_L0/R0.., antenna)")
    sid = _num(src, f"{where} id", d["id"], int, 0, 252)
    model = d["model"]
    if model not in MODELS:
        raise InputError(src, f"{where} model must be one of {', '.join(MODELS)}, got {model!r}")
    sign = _num(src, f"{where} sign", d["sign"], int)
    if sign not in (-1, 1):
        raise InputError(src, f"{where} sign must be 1 or -1, got {sign}")
    zero = _num(src, f"{where} zero_ticks", d["zero_ticks"], int, 0, MAX_TICKS)
    lo = _num(src, f"{where} min_ticks", d["min_ticks"], int, 0, MAX_TICKS)
    hi = _num(src, f"{where} max_ticks", d["max_ticks"], int, 0, MAX_TICKS)
    if not lo < hi:
        raise InputError(src, f"{where} min_ticks ({lo}) must be below max_ticks ({hi})")
    if not lo <= zero <= hi:
        raise InputError(src, f"{where} zero_ticks ({zero}) must lie within [min_ticks, max_ticks] = [{lo}, {hi}]")
    return Servo(name=name, id=sid, model=model, sign=sign, zero_ticks=zero, min_ticks=lo, max_ticks=hi), d


def servo_map_from_dict(data: Any, source: str = "<servo map>") -> ServoMap:
    """Validate a parsed servo-map document; raise :class:`InputError` naming ``source``."""
    src = str(source)
    data = _mapping(src, "the servo map", data, _TOP_KEYS)
    if data.get("format") != FORMAT:
        raise InputError(src, f"'format' must be {FORMAT!r}, got {data.get('format')!r}")
    if data.get("version") != VERSION:
        raise InputError(src, f"unsupported servo-map version {data.get('version')!r} (this arcnav reads version {VERSION})")
    if "n_segments" not in data:
        raise InputError(src, "'n_segments' is missing")
    n = _num(src, "'n_segments'", data["n_segments"], int, 2, 64)
    port = _mapping(src, "'port'", data.get("port", {}), _PORT_KEYS)
    baud = _num(src, "'port.baud_rate'", port.get("baud_rate", 1000000), int)
    if baud not in BAUD_RATES:
        raise InputError(src, f"'port.baud_rate' must be one of {', '.join(map(str, BAUD_RATES))}, got {baud}")
    protocol = _num(src, "'port.protocol'", port.get("protocol", 2.0))
    if protocol != 2.0:
        raise InputError(src, f"'port.protocol' must be 2.0 (the only protocol arcnav speaks), got {protocol}")
    rate = _num(src, "'control_rate_hz'", data.get("control_rate_hz", 50.0), positive=True, hi=1000.0)
    read_every = _num(src, "'read_every'", data.get("read_every", 1), int, 1, 1000)
    lift_deg = _num(src, "'step_lift_deg'", data.get("step_lift_deg", 25.0), lo=-90.0, hi=90.0)
    lim = _mapping(src, "'limits'", data.get("limits", {}), _LIMIT_KEYS)
    limits = ServoLimits(**{k: (_num(src, f"'limits.{k}'", v, lo=0.0, hi=2.0) if k == "tracking_lag_s"
                                else _num(src, f"'limits.{k}'", v, positive=True)) for k, v in lim.items()})
    if limits.min_voltage_v >= limits.max_voltage_v:
        raise InputError(src, f"'limits.min_voltage_v' ({limits.min_voltage_v}) must be below max_voltage_v ({limits.max_voltage_v})")
    acts = _mapping(src, "'fault_actions'", data.get("fault_actions", {}), _FAULT_ACTION_KEYS)
    for k, v in acts.items():
        if v not in ("stop", "warn"):
            raise InputError(src, f"'fault_actions.{k}' must be 'stop' or 'warn', got {v!r}")
    fault_actions = FaultActions(**{k: v == "stop" for k, v in acts.items()})
    robot = data.get("robot", "")
    if not isinstance(robot, str):
        raise InputError(src, f"'robot' must be a string, got {robot!r}")

    joints = data.get("joints")
    if not isinstance(joints, list) or not joints:
        raise InputError(src, "'joints' must be a non-empty list")
    servos: list[Servo] = []
    antenna: Antenna | None = None
    seen_ids: dict[int, str] = {}
    seen_names: set[str] = set()
    for i, d in enumerate(joints):
        s, raw = _servo(src, i, d)
        if s.name in seen_names:
            raise InputError(src, f"joint {s.name!r} appears twice")
        if s.id in seen_ids:
            raise InputError(src, f"duplicate servo ID {s.id} ({seen_ids[s.id]} and {s.name})")
        seen_names.add(s.name)
        seen_ids[s.id] = s.name
        if s.name == "antenna":
            kw = {k: _num(src, f"joint 'antenna' {k}", raw[k], positive=(k != "side_offset_m"), lo=0.0)
                  for k in _ANTENNA_KEYS if k in raw}
            antenna = Antenna(servo=s, **kw)
            if antenna.stop_force_n < antenna.contact_force_n:
                raise InputError(src, f"joint 'antenna' stop_force_n ({antenna.stop_force_n}) must be at least "
                                      f"contact_force_n ({antenna.contact_force_n})")
        else:
            servos.append(s)

    names = {s.name for s in servos}
    with_pitch = any(nm.startswith("pitch_") for nm in names)
    expected = set(joint_names(n, pitch=with_pitch))
    extra = sorted(names - expected)
    if extra:
        raise InputError(src, f"joint(s) {', '.join(extra)} do not exist on a {n}-segment robot")
    missing = [nm for nm in joint_names(n, pitch=with_pitch) if nm not in names]
    if missing:
        more = "" if len(missing) <= 6 else f" (and {len(missing) - 6} more)"
        raise InputError(src, f"missing joint(s) for a {n}-segment robot: {', '.join(missing[:6])}{more}")
    order = {nm: k for k, nm in enumerate(joint_names(n, pitch=with_pitch))}
    servos.sort(key=lambda s: order[s.name])
    return ServoMap(n_segments=n, servos=tuple(servos), antenna=antenna, baud_rate=baud, protocol=protocol,
                    control_rate_hz=rate, read_every=read_every, step_lift_rad=math.radians(lift_deg),
                    limits=limits, fault_actions=fault_actions, robot=robot, source=src)


def load_servo_map(path: str | Path) -> ServoMap:
    """Read and validate a servo-map YAML file (raises :class:`InputError` naming it)."""
    p = Path(path)
    return servo_map_from_dict(read_document(p, "servo map", "yaml"), source=str(p))
