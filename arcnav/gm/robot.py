"""Robot morphology and gait parameters as data, the shipped robots, and file loading.

A :class:`Robot` is the geometry of the chain (segments, hips, legs, markers).
A :class:`Gait` is how it is driven: the body wave (``k0``, ``amplitude_rad``),
the turning wave's temporal profile, and the leg coordination (template, duty
factor, shoulder amplitude, body-leg phase offset). The leg coordination lives
in the gait (not the robot) because the primitive library file records it in
its ``gait`` section (``../shared/docs/formats.md``).

Every number not stated in the seed paper is marked *assumed* in
``docs/gm-analysis.md``; none is a hidden constant: all are fields here and
are written into every library file.

``robot_from_dict`` / ``gait_from_dict`` rebuild the model from a library's
``robot`` / ``gait`` sections and raise :class:`arcnav.errors.InputError` on a
bad field; ``load_robot_file`` reads a YAML or JSON robot (and optional gait)
file.
"""
from __future__ import annotations

import functools
import math
from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass, field, fields, replace
from pathlib import Path
from types import MappingProxyType
from typing import Any

import numpy as np

from arcnav.errors import InputError
from arcnav.fields import number as read_number
from arcnav.gm.loads import GRAVITY_M_S2, LOAD_MODELS, LoadTable
from arcnav.textio import read_mapping

__all__ = [
    "LEG_TEMPLATES",
    "RELATIVE_FOOT_SINK",
    "PROFILE_KINDS",
    "Robot",
    "TurningProfile",
    "Gait",
    "ROBOTS",
    "ROBOTS_DIR",
    "RobotFile",
    "read_robot_file",
    "shipped_robot_files",
    "DEFAULT_ROBOT",
    "get_robot",
    "default_gait",
    "robot_from_dict",
    "robot_to_dict",
    "gait_from_dict",
    "gait_to_dict",
    "symmetric_series_profile",
    "robust_family_profile",
    "ROBUST_TURNING_PROFILE",
    "load_robot_file",
    "load_gait_file",
]

LEG_TEMPLATES = ("antiphase", "inphase")
# the shipped robophysical robot's sink under its whole weight on one foot, relative to its leg length
# (2 kg * g / 1929 N/m / 0.144 m): the foot stiffness of a robot that does not state one
RELATIVE_FOOT_SINK = 2.0 * 9.80665 / 1929.0 / 0.144
PROFILE_KINDS = ("sin", "offset-sin", "constant", "harmonic", "series", "callable")


@dataclass(frozen=True)
class Robot:
    """Geometry of an elongate multi-legged robot (metres).

    Segment 1 is the head. Each segment carries one leg pair whose hips sit at
    ``+/- hip_width_m / 2`` along the segment's left normal, and whose feet are
    ``leg_length_m`` from the hip. The head marker is ``head_marker_offset_m``
    ahead of segment 1's centre, the tail marker ``tail_marker_offset_m``
    behind segment N's centre (along the segment axis).
    ``leg_mass_fraction`` of ``mass_kg`` is in the legs (the rest in the
    segments) and ``foot_stiffness_n_per_m`` is each foot's vertical stiffness
    (``None``: not stated, derived with the shipped robots' relative sink,
    :attr:`foot_stiffness`); ``rigid_feet`` takes the rigid limit instead. They
    matter only to the ``static`` load model (:mod:`arcnav.gm.loads`).
    """

    name: str
    n_segments: int
    segment_length_m: float
    segment_width_m: float
    hip_width_m: float
    leg_length_m: float
    mass_kg: float = 1.0
    head_marker_offset_m: float = 0.0
    tail_marker_offset_m: float = 0.0
    description: str = ""
    leg_mass_fraction: float = 0.25
    foot_stiffness_n_per_m: float | None = None
    rigid_feet: bool = False

    def __post_init__(self) -> None:
        if not isinstance(self.n_segments, (int, np.integer)) or isinstance(self.n_segments, bool):
            raise ValueError(f"n_segments must be an integer, got {self.n_segments!r}")
        if self.n_segments < 2:
            raise ValueError(f"n_segments must be at least 2, got {self.n_segments}")
        for name in ("segment_length_m", "segment_width_m", "hip_width_m", "leg_length_m", "mass_kg"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise ValueError(f"{name} must be a positive number, got {v!r}")
        for name in ("head_marker_offset_m", "tail_marker_offset_m"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v)):
                raise ValueError(f"{name} must be a finite number, got {v!r}")
        v = self.leg_mass_fraction
        if not (isinstance(v, (int, float)) and math.isfinite(v) and 0.0 <= v < 1.0):
            raise ValueError(f"leg_mass_fraction must be in [0, 1), got {v!r}")
        v = self.foot_stiffness_n_per_m
        if v is not None and not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
            raise ValueError(f"foot_stiffness_n_per_m must be a positive number or None, got {v!r}")
        if not isinstance(self.rigid_feet, (bool, np.bool_)):
            raise ValueError(f"rigid_feet must be true or false, got {self.rigid_feet!r}")

    @property
    def foot_stiffness(self) -> float | None:
        """The foot stiffness the ``static`` loads use (N/m), ``None`` for rigid feet.

        Stated (``foot_stiffness_n_per_m``), or derived from the mass and leg
        length with the shipped robots' relative sink: the whole weight on one
        foot sinks it by :data:`RELATIVE_FOOT_SINK` of the leg length.
        """
        if self.rigid_feet:
            return None
        if self.foot_stiffness_n_per_m is not None:
            return float(self.foot_stiffness_n_per_m)
        return self.mass_kg * GRAVITY_M_S2 / (RELATIVE_FOOT_SINK * self.leg_length_m)

    @property
    def body_length_m(self) -> float:
        """Length of the bulk rectangle, ``N * segment_length_m``."""
        return self.n_segments * self.segment_length_m

    @property
    def body_width_m(self) -> float:
        """Width of the bulk rectangle (the body, legs excluded)."""
        return self.segment_width_m

    @property
    def n_feet(self) -> int:
        return 2 * self.n_segments


@dataclass(frozen=True)
class TurningProfile:
    """Temporal profile of the turning wave: ``w3(phi) = A3 * f(phi)``.

    ``f(phi) = offset + sin_amplitude * sin(harmonic * phi + phase_rad)`` for
    the built-in kinds, or ``func(phi)`` for ``kind == "callable"`` (then
    ``func`` maps an array of phases to an array of values; its derivative is
    taken by central differences). Kinds:

    * ``"sin"``: ``sin(phi + phase_rad)`` (the seed's ``A3 sin(phi)`` and,
      with ``phase_rad = pi``, ``A3 sin(phi + pi)``),
    * ``"offset-sin"``: ``offset + sin_amplitude * sin(phi + phase_rad)``,
    * ``"constant"``: ``offset`` (a constant turning wave),
    * ``"harmonic"``: ``offset + sin_amplitude * sin(harmonic * phi + phase_rad)``,
    * ``"series"``: ``offset + sum_i amplitude_i * sin(h_i phi + phase_i)`` over
      ``terms = ((h_i, amplitude_i, phase_i), ...)`` (the other fields unused),
    * ``"callable"``: any function (cannot be written to a file).
    """

    kind: str = "constant"
    offset: float = 1.0
    sin_amplitude: float = 0.0
    harmonic: int = 1
    phase_rad: float = 0.0
    func: Callable[[np.ndarray], np.ndarray] | None = field(default=None, compare=False)
    label: str = ""
    terms: tuple[tuple[int, float, float], ...] = ()

    def __post_init__(self) -> None:
        if self.kind not in PROFILE_KINDS:
            raise ValueError(f"turning profile kind must be one of {PROFILE_KINDS}, got {self.kind!r}")
        if self.kind == "callable" and not callable(self.func):
            raise ValueError("a 'callable' turning profile needs func")
        if self.kind == "sin":
            object.__setattr__(self, "offset", 0.0)
            object.__setattr__(self, "sin_amplitude", 1.0)
            object.__setattr__(self, "harmonic", 1)
        elif self.kind == "constant":
            object.__setattr__(self, "sin_amplitude", 0.0)
        elif self.kind == "offset-sin":
            object.__setattr__(self, "harmonic", 1)
        elif self.kind == "series":
            terms = []
            for t in self.terms:
                if len(t) != 3:
                    raise ValueError(f"a series term is (harmonic, amplitude, phase_rad), got {t!r}")
                h, a, ph = t
                if isinstance(h, bool) or not float(h).is_integer() or int(h) < 1:
                    raise ValueError(f"series harmonic must be a positive integer, got {h!r}")
                if not (math.isfinite(float(a)) and math.isfinite(float(ph))):
                    raise ValueError(f"series amplitude and phase must be finite, got {t!r}")
                terms.append((int(h), float(a), float(ph)))
            object.__setattr__(self, "terms", tuple(terms))
            object.__setattr__(self, "sin_amplitude", 0.0)
        if not isinstance(self.harmonic, (int, np.integer)) or self.harmonic < 1:
            raise ValueError(f"turning profile harmonic must be a positive integer, got {self.harmonic!r}")

    # -- constructors -----------------------------------------------------
    @classmethod
    def sin(cls, phase_rad: float = 0.0) -> TurningProfile:
        return cls(kind="sin", phase_rad=phase_rad)

    @classmethod
    def offset_sin(cls, offset: float, sin_amplitude: float = 1.0, phase_rad: float = 0.0) -> TurningProfile:
        return cls(kind="offset-sin", offset=offset, sin_amplitude=sin_amplitude, phase_rad=phase_rad)

    @classmethod
    def constant(cls, offset: float = 1.0) -> TurningProfile:
        return cls(kind="constant", offset=offset)

    @classmethod
    def harmonic_wave(cls, harmonic: int, phase_rad: float = 0.0, offset: float = 0.0,
                      sin_amplitude: float = 1.0) -> TurningProfile:
        return cls(kind="harmonic", harmonic=harmonic, phase_rad=phase_rad, offset=offset,
                   sin_amplitude=sin_amplitude)

    @classmethod
    def series(cls, offset: float, terms: tuple[tuple[int, float, float], ...]) -> TurningProfile:
        """``offset + sum amplitude sin(h phi + phase)`` over ``terms = ((h, amplitude, phase_rad), ...)``."""
        return cls(kind="series", offset=offset, terms=tuple(terms))

    @classmethod
    def from_callable(cls, func: Callable[[np.ndarray], np.ndarray], label: str = "") -> TurningProfile:
        return cls(kind="callable", func=func, label=label or getattr(func, "__name__", "callable"))

    # -- evaluation -------------------------------------------------------
    def value(self, phi: np.ndarray) -> np.ndarray:
        """``f(phi)`` (dimensionless), same shape as ``phi``."""
        phi = np.asarray(phi, dtype=float)
        if self.kind == "callable":
            assert self.func is not None
            return np.broadcast_to(np.asarray(self.func(phi), dtype=float), phi.shape).copy()
        if self.kind == "series":
            out = np.full(phi.shape, float(self.offset))
            for h, a, ph in self.terms:
                out = out + a * np.sin(h * phi + ph)
            return out
        return self.offset + self.sin_amplitude * np.sin(self.harmonic * phi + self.phase_rad)

    def derivative(self, phi: np.ndarray) -> np.ndarray:
        """``df/dphi``, same shape as ``phi``."""
        phi = np.asarray(phi, dtype=float)
        if self.kind == "callable":
            h = 1e-6
            return (self.value(phi + h) - self.value(phi - h)) / (2 * h)
        if self.kind == "series":
            out = np.zeros(phi.shape)
            for hh, a, ph in self.terms:
                out = out + a * hh * np.cos(hh * phi + ph)
            return out
        return self.sin_amplitude * self.harmonic * np.cos(self.harmonic * phi + self.phase_rad)

    def peak(self, n: int = 3600) -> float:
        """``max |f|`` over a cycle (so that ``|w3| <= |A3| * peak``)."""
        phi = np.linspace(0.0, 2 * np.pi, n, endpoint=False)
        return float(np.max(np.abs(self.value(phi))))

    @property
    def name(self) -> str:
        """Canonical one-word name written to files (``gait.turning_profile``)."""
        if self.kind == "callable":
            return f"callable:{self.label}"
        return self.kind

    def describe(self) -> str:
        """Human-readable formula, e.g. ``-1 + 0 sin(phi)``."""
        if self.kind == "callable":
            return f"{self.label}(phi)"
        if self.kind == "constant":
            return f"{self.offset:g}"
        if self.kind == "series":
            parts = [f"{self.offset:.4g}"] if self.offset != 0 or not self.terms else []
            for h, a, ph in self.terms:
                hs = "" if h == 1 else f"{h} "
                if abs(ph - math.pi / 2) < 1e-12:
                    parts.append(f"{a:.4g} cos({hs}phi)")
                    continue
                phs = "" if ph == 0 else f" + {math.degrees(ph):g} deg"
                parts.append(f"{a:.4g} sin({hs}phi{phs})")
            return " + ".join(parts).replace("+ -", "- ")
        h_txt = "" if self.harmonic == 1 else f"{self.harmonic} "
        ph_txt = "" if self.phase_rad == 0 else f" + {math.degrees(self.phase_rad):g} deg"
        amp = "" if self.sin_amplitude == 1 else f"{self.sin_amplitude:g} "
        s = f"{amp}sin({h_txt}phi{ph_txt})"
        return s if self.offset == 0 else f"{self.offset:g} + {s}"

    def to_dict(self) -> dict[str, Any]:
        if self.kind == "callable":
            raise ValueError("a callable turning profile cannot be written to a file")
        d = {"turning_profile": self.kind, "turning_offset": float(self.offset),
             "turning_sin_amplitude": float(self.sin_amplitude),
             "turning_harmonic": int(self.harmonic), "turning_phase_rad": float(self.phase_rad),
             "turning_formula": f"w3 = A3 * ({self.describe()})"}
        if self.kind == "series":
            d["turning_terms"] = [[int(h), float(a), float(ph)] for h, a, ph in self.terms]
        return d


@dataclass(frozen=True)
class Gait:
    """How the robot is driven (radians, seconds).

    Body wave: ``w1 = amplitude_rad cos(phi)``, ``w2 = amplitude_rad sin(phi)``
    (``w1`` negated backward), spatial frequency ``k0``. Turning wave
    ``w3 = A3 * profile(phi)``. Legs: leg phase ``psi_j = phase(w1, w2) -
    2 pi leg_wave_number (j - 1)/N + body_leg_phase_rad`` (``phase(w1, w2)`` =
    polar angle of the body-wave shape, so legs are prescribed by the shape),
    stance iff ``psi mod 2 pi < 2 pi duty_factor``; the right leg's phase is
    the left's + pi (``antiphase``) or equal (``inphase``).
    A cycle starts at body-wave phase ``start_phase_rad`` (forward) or
    ``backward_start_phase_rad`` (backward): every ``phi`` of a primitive
    (its ``poses``, :func:`arcnav.gm.body_shape`) is measured from that start.
    ``steps_per_cycle`` is the integration resolution (at least), and
    ``poses_per_cycle`` the number of body poses stored per primitive.
    ``solver_eps_rel`` smooths ``|v|`` as ``sqrt(|v|^2 + eps^2)`` with ``eps``
    relative to the instant's rms foot speed.
    ``normal_load`` is the load model of the stance feet (``equal``,
    ``static`` or ``table``, :mod:`arcnav.gm.loads`); ``load_table`` holds the
    table of the ``table`` model. ``step_lift_rad`` is the stepping joint's
    lift at mid-swing (``sin^2`` profile); the planar model ignores it except
    for the ``static`` loads, where a low swing foot can catch a tipping body.
    """

    k0: float = 1.0
    amplitude_rad: float = math.pi / 6
    period_s: float = 4.0
    leg_template: str = "antiphase"
    turning_profile: TurningProfile = field(default_factory=TurningProfile)
    duty_factor: float = 0.5
    shoulder_amplitude_rad: float = math.radians(30.0)
    body_leg_phase_rad: float = 0.0
    leg_wave_number: float | None = None
    start_phase_rad: float = 0.0
    backward_start_phase_rad: float = 0.0
    poses_per_cycle: int = 33
    steps_per_cycle: int = 360
    solver_eps_rel: float = 1e-6
    normal_load: str = "equal"
    load_table: LoadTable | None = None
    step_lift_rad: float = math.radians(25.0)

    def __post_init__(self) -> None:
        if self.leg_template not in LEG_TEMPLATES:
            raise ValueError(f"leg_template must be one of {LEG_TEMPLATES}, got {self.leg_template!r}")
        if not 0.0 < self.duty_factor < 1.0:
            raise ValueError(f"duty_factor must be in (0, 1), got {self.duty_factor!r}")
        for name in ("k0", "amplitude_rad", "period_s"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"{name} must be positive, got {v!r}")
        if not (math.isfinite(self.step_lift_rad) and 0.0 <= self.step_lift_rad < math.pi / 2):
            raise ValueError(f"step_lift_rad must be in [0, pi/2), got {self.step_lift_rad!r}")
        for name in ("shoulder_amplitude_rad", "body_leg_phase_rad", "start_phase_rad", "backward_start_phase_rad"):
            if not math.isfinite(getattr(self, name)):
                raise ValueError(f"{name} must be finite, got {getattr(self, name)!r}")
        if self.poses_per_cycle < 2 or self.steps_per_cycle < 8:
            raise ValueError("poses_per_cycle must be >= 2 and steps_per_cycle >= 8")
        if self.normal_load not in LOAD_MODELS:
            raise ValueError(f"normal_load must be one of {', '.join(LOAD_MODELS)}, got {self.normal_load!r}")
        if (self.normal_load == "table") != (self.load_table is not None):
            raise ValueError("normal_load 'table' needs a load table (normal_load_table), and only it takes one")
        if self.load_table is not None and not isinstance(self.load_table, LoadTable):
            raise ValueError("load_table must be a LoadTable")
        if not (0 < self.solver_eps_rel < 1):
            raise ValueError(f"solver_eps_rel must be in (0, 1), got {self.solver_eps_rel!r}")
        if not isinstance(self.turning_profile, TurningProfile):
            raise ValueError("turning_profile must be a TurningProfile")

    @property
    def leg_k(self) -> float:
        """Leg spatial frequency (defaults to ``k0``)."""
        return self.k0 if self.leg_wave_number is None else float(self.leg_wave_number)

    def with_(self, **changes: Any) -> Gait:
        return replace(self, **changes)


# -- the shipped robots -----------------------------------------------------------
# Each shipped robot is a robot file, robots/<name>.robot.yaml (format arcnav.robot v1, docs/robot.md),
# beside its physics file (robots/<name>.physics.yaml) and servo map: its morphology, the gait period,
# and where every assumed value comes from. Nothing of a robot's description is written in Python.

#: The folder of the shipped robot, physics and servo-map files.
ROBOTS_DIR = Path(__file__).resolve().parents[2] / "robots"
ROBOT_FORMAT = "arcnav.robot"
ROBOT_VERSION = 1
_ROBOT_FILE_KEYS = ("format", "version", "robot", "default_gait", "physics", "servo_map", "sources")


@dataclass(frozen=True)
class RobotFile:
    """A robot file (``arcnav.robot`` v1): the robot, what it lays over the default gait, its other files."""

    robot: Robot
    default_gait: Mapping[str, Any]
    physics_path: Path | None
    servo_map_path: Path | None
    source: Path


def read_robot_file(path: str | Path) -> RobotFile:
    """Read an ``arcnav.robot`` v1 file (an :class:`InputError` naming the file and the field otherwise).

    ``physics`` and ``servo_map`` name files relative to this one; ``default_gait`` holds gait fields
    (``period_s``) laid over :func:`default_gait`'s derived ones.
    """
    p = Path(path)
    src = str(p)
    data = _read_mapping(p)
    fmt, ver = data.get("format"), data.get("version")
    if fmt != ROBOT_FORMAT or ver != ROBOT_VERSION:
        raise InputError(src, f"not an {ROBOT_FORMAT} v{ROBOT_VERSION} file (format {fmt!r}, version {ver!r})")
    unknown = sorted(str(k) for k in data if k not in _ROBOT_FILE_KEYS)
    if unknown:
        raise InputError(src, f"unknown key(s) {', '.join(unknown)} (allowed: {', '.join(_ROBOT_FILE_KEYS)})")
    if "robot" not in data:
        raise InputError(src, "is missing 'robot' (the morphology)")
    robot = robot_from_dict(data["robot"], source=src)
    dg = data.get("default_gait") or {}
    if not isinstance(dg, Mapping) or any(k != "period_s" for k in dg):
        raise InputError(src, f"'default_gait' may set period_s only, got {dg!r}")
    if "period_s" in dg:
        read_number(dg["period_s"], src, "'default_gait.period_s'", positive=True)

    def rel(key: str) -> Path | None:
        v = data.get(key)
        if v is None:
            return None
        if not isinstance(v, str) or not v:
            raise InputError(src, f"'{key}' must be a file name, got {v!r}")
        return p.parent / v

    return RobotFile(robot, MappingProxyType(dict(dg)), rel("physics"), rel("servo_map"), p)


@functools.lru_cache(maxsize=4)
def shipped_robot_files(folder: Path = ROBOTS_DIR) -> Mapping[str, RobotFile]:
    """The robot files in ``folder`` (``*.robot.yaml``) by robot name (read once: they are shipped data)."""
    out: dict[str, RobotFile] = {}
    for f in sorted(folder.glob("*.robot.yaml")):
        rf = read_robot_file(f)
        out[rf.robot.name] = rf
    return MappingProxyType(out)


DEFAULT_ROBOT = "robophysical"

# The library's gait, derived by `arcnav gm analyze` (docs/gm-analysis.md; the
# analysis recomputes every number below and the tests check them):
# * body-leg phase offset: the fastest straight gait under equal loads (gm.calibrate.best_body_leg_phase,
#   1 deg grid; 0.2456 BL at 113 deg and 173 deg); kept at 113 deg under static loads (docs sec. 5);
# * normal loads: static (compliant foundation, the robot's foot stiffness; docs sec. 1a, 4a: it predicts
#   the physics plant better than equal loads);
# * turning profile: the member of c + a sin(phi) + b cos(2 phi) that turns the same way with |dtheta|
#   strictly increasing under equal and static loads (gm.robust.robust_profile_search; docs sec. 4);
# * cycle start phases: the straight cycle has no lateral offset under the static loads
#   (gm.calibrate.straight_start_phase, 384 steps).
PROFILE_BETA_DEG = 20.0


def symmetric_profile(beta_deg: float, sign: float = -1.0) -> TurningProfile:
    """``f = sign (cos b - sin b cos 2 phi) / (cos b + sin b)``, peak ``|f| = 1`` (``b = 0``: constant)."""
    b = math.radians(beta_deg)
    c, s = math.cos(b), math.sin(b)
    if s < 1e-12:
        return TurningProfile.constant(sign)
    return TurningProfile.harmonic_wave(2, math.pi / 2, offset=sign * c / (c + s), sin_amplitude=-sign * s / (c + s))


def symmetric_series_profile(c: float, a: float, b: float) -> TurningProfile:
    """``f = (c + a sin(phi) + b cos(2 phi)) / peak``: the time-reversal-symmetric family
    (``f(pi - phi) = f(phi)``) of ``arcnav.gm.robust``, normalised to peak ``|f| = 1``."""
    phi = np.linspace(0.0, 2 * np.pi, 3600, endpoint=False)
    peak = float(np.max(np.abs(c + a * np.sin(phi) + b * np.cos(2 * phi))))
    if not peak > 0:
        raise ValueError("the profile is identically zero")
    terms = tuple(t for t in ((1, a / peak, 0.0), (2, b / peak, math.pi / 2)) if t[1] != 0.0)
    return TurningProfile.series(c / peak, terms)


def robust_family_profile(theta_deg: float, psi_deg: float) -> TurningProfile:
    """The member of ``c + a sin(phi) + b cos(2 phi)`` at sphere angles ``(theta, psi)`` (``arcnav.gm.robust``):
    ``c = sin theta cos psi``, ``a = sin theta sin psi``, ``b = cos theta``, normalised to peak 1."""
    t, p = math.radians(theta_deg), math.radians(psi_deg)
    return symmetric_series_profile(math.sin(t) * math.cos(p), math.sin(t) * math.sin(p), math.cos(t))


# The robust choice of `arcnav gm analyze` (gm.robust.robust_profile_search; docs/gm-analysis.md sec. 4):
# the member of c + a sin(phi) + b cos(2 phi) that turns the same way with |dtheta| strictly increasing on
# A3 = 1..20 deg under equal and static loads for k1 = 0, 0.2, 0.4, with the most worst-case turning at 20 deg.
ROBUST_PROFILE_ANGLES_DEG = (70.0, 325.0)
ROBUST_TURNING_PROFILE = robust_family_profile(*ROBUST_PROFILE_ANGLES_DEG)
# the first libraries' profile (equal loads only; turns the other way under static loads and in the plant)
FIRST_TURNING_PROFILE = symmetric_profile(PROFILE_BETA_DEG)
DEFAULT_TURNING_PROFILE = ROBUST_TURNING_PROFILE
DEFAULT_NORMAL_LOAD = "static"
DEFAULT_BODY_LEG_PHASE_RAD = math.radians(113.0)
DEFAULT_START_PHASE_RAD = math.radians(106.65769845347097)
DEFAULT_BACKWARD_START_PHASE_RAD = math.radians(73.34230155287678)


def get_robot(name: str) -> Robot:
    """A shipped robot by name (``robophysical`` or ``major_tom``)."""
    try:
        return ROBOTS[name]
    except KeyError:
        raise InputError("--robot", f"unknown robot {name!r}; shipped robots: {', '.join(ROBOTS)}") from None


def default_gait(robot: Robot | str) -> Gait:
    """The gait the shipped library of ``robot`` is built with.

    The derived numbers hold for the shipped geometry (both shipped robots
    have the same proportions); for another robot rerun
    ``gm.calibrate.aligned_gait`` (``arcnav primitives build`` does that for
    a robot file without a gait).
    """
    name = robot if isinstance(robot, str) else robot.name
    rf = shipped_robot_files().get(name)
    extra = dict(rf.default_gait) if rf is not None else {}
    return Gait(turning_profile=DEFAULT_TURNING_PROFILE, body_leg_phase_rad=DEFAULT_BODY_LEG_PHASE_RAD,
                start_phase_rad=DEFAULT_START_PHASE_RAD, backward_start_phase_rad=DEFAULT_BACKWARD_START_PHASE_RAD,
                normal_load=DEFAULT_NORMAL_LOAD,
                **extra)


# -- dict conversion ---------------------------------------------------------------

def robot_to_dict(robot: Robot) -> dict[str, Any]:
    """The library file's ``robot`` section (all morphology fields)."""
    d: dict[str, Any] = {f.name: getattr(robot, f.name) for f in fields(robot)}
    d["n_segments"] = int(robot.n_segments)
    d["body_length_m"] = robot.body_length_m
    d["body_width_m"] = robot.body_width_m
    return d


def _get_num(src: str, d: Mapping[str, Any], key: str, default: Any = None, kind: type = float,
             required: bool = False) -> Any:
    if key not in d or d[key] is None:
        if required:
            raise InputError(src, f"'{key}' is missing")
        return default
    return read_number(d[key], src, f"'{key}'", kind=kind)   # the reader toolkit's check


def robot_from_dict(d: Mapping[str, Any], source: str = "robot") -> Robot:
    """Rebuild a :class:`Robot` from a dict (a library's ``robot`` section).

    Raises :class:`InputError` naming ``source`` on a missing or bad field.
    ``body_length_m`` / ``body_width_m`` are derived and, when present, must
    agree with the segments.
    """
    if not isinstance(d, Mapping):
        raise InputError(source, f"robot must be a mapping, got {type(d).__name__}")
    name = d.get("name", "robot")
    if not isinstance(name, str) or not name:
        raise InputError(source, f"'name' must be a non-empty string, got {name!r}")
    kw: dict[str, Any] = {"name": name}
    kw["n_segments"] = _get_num(source, d, "n_segments", kind=int, required=True)
    kw["segment_length_m"] = _get_num(source, d, "segment_length_m", required=True)
    width = _get_num(source, d, "segment_width_m", default=_get_num(source, d, "body_width_m"))
    if width is None:
        raise InputError(source, "'segment_width_m' (or 'body_width_m') is missing")
    kw["segment_width_m"] = width
    for key in ("hip_width_m", "leg_length_m"):
        kw[key] = _get_num(source, d, key, required=True)
    for key in ("mass_kg", "head_marker_offset_m", "tail_marker_offset_m", "leg_mass_fraction", "foot_stiffness_n_per_m"):
        v = _get_num(source, d, key)
        if v is not None:
            kw[key] = v
    if "description" in d:
        kw["description"] = str(d["description"])
    if d.get("rigid_feet") is not None:
        if not isinstance(d["rigid_feet"], bool):
            raise InputError(source, f"'rigid_feet' must be true or false, got {d['rigid_feet']!r}")
        kw["rigid_feet"] = d["rigid_feet"]
    # other fields are allowed (library files carry more) and ignored
    try:
        robot = Robot(**kw)
    except ValueError as exc:
        raise InputError(source, str(exc)) from None
    bl = _get_num(source, d, "body_length_m")
    if bl is not None and abs(bl - robot.body_length_m) > 1e-6 * max(1.0, bl):
        raise InputError(source, f"'body_length_m' ({bl}) must equal n_segments * segment_length_m ({robot.body_length_m})")
    return robot


def gait_to_dict(gait: Gait) -> dict[str, Any]:
    """The library file's ``gait`` section (all gait fields, flat)."""
    d: dict[str, Any] = {
        "k0": float(gait.k0), "amplitude_rad": float(gait.amplitude_rad), "period_s": float(gait.period_s),
        "leg_template": gait.leg_template,
    }
    d.update(gait.turning_profile.to_dict())
    d.update({
        "duty_factor": float(gait.duty_factor),
        "shoulder_amplitude_rad": float(gait.shoulder_amplitude_rad),
        "body_leg_phase_rad": float(gait.body_leg_phase_rad),
        "start_phase_rad": float(gait.start_phase_rad),
        "backward_start_phase_rad": float(gait.backward_start_phase_rad),
        "phase_origin": "phi = 0 of every primitive is body-wave phase start_phase_rad (backward_start_phase_rad backward)",
        "leg_wave_number": None if gait.leg_wave_number is None else float(gait.leg_wave_number),
        "poses_per_cycle": int(gait.poses_per_cycle),
        "steps_per_cycle": int(gait.steps_per_cycle),
        "solver_eps_rel": float(gait.solver_eps_rel),
        "normal_load": gait.normal_load,
        "step_lift_rad": float(gait.step_lift_rad),
        **({"normal_load_table": {**gait.load_table.to_dict(), "source": gait.load_table.source}}
           if gait.load_table is not None else {}),
        "body_wave": "w1 = +/-amplitude cos(phi) (minus: backward), w2 = amplitude sin(phi)",
        "cw_rule": "A3 < 0: the shape variable (w1, w2, w3) of |A3| negated (the mirror gait)",
        "s3_basis": "cos(2 pi k1 (j - N/2) / N), j = 1..N-1",
    })
    return d


def gait_from_dict(d: Mapping[str, Any], source: str = "gait") -> Gait:
    """Rebuild a :class:`Gait` from a dict (a library's ``gait`` section).

    Missing optional fields take the defaults; bad fields raise
    :class:`InputError` naming ``source``.
    """
    if not isinstance(d, Mapping):
        raise InputError(source, f"gait must be a mapping, got {type(d).__name__}")
    kw: dict[str, Any] = {}
    for key in ("k0", "amplitude_rad", "period_s", "duty_factor", "shoulder_amplitude_rad",
                "body_leg_phase_rad", "solver_eps_rel", "start_phase_rad", "backward_start_phase_rad",
                "step_lift_rad"):
        v = _get_num(source, d, key)
        if v is not None:
            kw[key] = v
    v = _get_num(source, d, "leg_wave_number")
    if v is not None:
        kw["leg_wave_number"] = v
    for key in ("poses_per_cycle", "steps_per_cycle"):
        v = _get_num(source, d, key, kind=int)
        if v is not None:
            kw[key] = v
    for key in ("leg_template", "normal_load"):
        if key in d:
            if not isinstance(d[key], str):
                raise InputError(source, f"'{key}' must be a string, got {d[key]!r}")
            kw[key] = d[key]
    if "leg_template" in kw and kw["leg_template"] not in LEG_TEMPLATES:
        raise InputError(source, f"'leg_template' must be one of {', '.join(LEG_TEMPLATES)}, got {kw['leg_template']!r}")
    if "normal_load" in kw and kw["normal_load"] not in LOAD_MODELS:
        raise InputError(source, f"'normal_load' must be one of {', '.join(LOAD_MODELS)}, got {kw['normal_load']!r}")
    if d.get("normal_load_table") is not None:
        kw["load_table"] = _load_table(d["normal_load_table"], source)
    kind = d.get("turning_profile", "constant")
    if not isinstance(kind, str):
        raise InputError(source, f"'turning_profile' must be a string, got {kind!r}")
    if kind.startswith("callable"):
        raise InputError(source, f"'turning_profile' {kind!r} is a Python callable and cannot be read from a file")
    if kind not in PROFILE_KINDS:
        raise InputError(source, f"'turning_profile' must be one of {', '.join(PROFILE_KINDS[:-1])}, got {kind!r}")
    pk: dict[str, Any] = {"kind": kind}
    for key, name, k in (("turning_offset", "offset", float), ("turning_sin_amplitude", "sin_amplitude", float),
                         ("turning_harmonic", "harmonic", int), ("turning_phase_rad", "phase_rad", float)):
        v = _get_num(source, d, key, kind=k)
        if v is not None:
            pk[name] = v
    if kind == "series":
        terms = d.get("turning_terms")

        def _seq(x: Any) -> bool:
            return isinstance(x, (list, tuple))

        if not isinstance(terms, (list, tuple)) or not all(_seq(t) and len(t) == 3 for t in terms):
            raise InputError(source, "'turning_terms' must be a list of [harmonic, amplitude, phase_rad] for a 'series' profile")
        for t in terms:
            if any(isinstance(x, bool) or not isinstance(x, (int, float)) for x in t):
                raise InputError(source, f"'turning_terms' entries must be numbers, got {t!r}")
        pk["terms"] = tuple(tuple(t) for t in terms)
    try:
        kw["turning_profile"] = TurningProfile(**pk)
        return Gait(**kw)
    except ValueError as exc:
        raise InputError(source, str(exc)) from None


def _load_table(v: Any, source: str) -> LoadTable:
    """``normal_load_table``: an embedded table (mapping) or a file path (relative to the gait file)."""
    if isinstance(v, Mapping):
        return LoadTable.from_dict(v, source=str(v.get("source", source)))
    if isinstance(v, str) and v:
        p = Path(v)
        if not p.is_absolute():
            base = Path(source).parent if Path(source).exists() else Path.cwd()
            p = base / p
        return LoadTable.read(p)
    raise InputError(source, f"'normal_load_table' must be a mapping or a file path, got {v!r}")


# -- files ---------------------------------------------------------------------------

def _read_mapping(path: str | Path) -> dict[str, Any]:
    return read_mapping(path, "robot or gait file")


def load_robot_file(path: str | Path) -> tuple[Robot, Gait | None]:
    """Read a YAML/JSON robot file: ``{robot: {...}, gait: {...}}`` or the robot fields alone.

    Also accepts a primitive library file (its ``robot`` and ``gait``
    sections). Returns the robot and the gait (``None`` when the file has no
    ``gait`` section). Raises :class:`InputError` naming the file.
    """
    data = _read_mapping(path)
    src = str(path)
    robot_d = data.get("robot", data)
    robot = robot_from_dict(robot_d, source=src)
    gait = gait_from_dict(data["gait"], source=src) if "gait" in data else None
    return robot, gait


def load_gait_file(path: str | Path) -> Gait:
    """Read a YAML/JSON gait file: ``{gait: {...}}`` or the gait fields alone."""
    data = _read_mapping(path)
    return gait_from_dict(data.get("gait", data), source=str(path))


class _ShippedRobots(Mapping[str, Robot]):
    """The shipped robots by name, read from their robot files on first use (not at import: ``arcnav plan``
    imports this module and needs no robot file)."""

    def _files(self) -> Mapping[str, RobotFile]:
        return shipped_robot_files()

    def __getitem__(self, name: str) -> Robot:
        return self._files()[name].robot

    def __iter__(self) -> Iterator[str]:
        return iter(self._files())

    def __len__(self) -> int:
        return len(self._files())

    def __repr__(self) -> str:
        return f"ROBOTS({', '.join(self)})"


#: The shipped robots by name (from their robot files).
ROBOTS: Mapping[str, Robot] = _ShippedRobots()
