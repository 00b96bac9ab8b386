"""Physics files: what the MuJoCo plant needs beyond the robot's morphology, every value's source stated.

A physics file (YAML, ``format: arcnav.physics``, ``version: 1``;
``robots/<robot>.physics.yaml``) completes the GM robot (segments, widths,
hips, legs, total mass: :mod:`arcnav.gm.robot`) into a physical model::

    format: arcnav.physics
    version: 1
    robot: robophysical                 # the GM robot this file is for (name)
    servo_map: robophysical.servos.yaml # the plant's true wiring (relative to this file)
    body:      {segment_height_m, leg_mass_fraction, shin_length_m, foot_radius_m, leg_radius_m,
                antenna_radius_m, antenna_mass_kg, antenna_spring_nm_per_rad, antenna_spring_damping_nm_s_per_rad}
    joints:    {yaw|pitch|shoulder|step|antenna: {kp_nm_per_rad, kv_nm_s_per_rad, armature_kg_m2, frictionloss_nm}}
    servos:    {XL430|2XL430: {stall_torque_nm, no_load_speed_rad_s, stall_current_a, rated_voltage_v}}
    electrical: {supply_voltage_v, supply_resistance_ohm, idle_current_a}
    thermal:   {ambient_c, thermal_resistance_k_per_w, time_constant_s, shutdown_temperature_c}
    overload:  {time_s}
    contact:   {cone: elliptic|pyramidal, condim, solref: [t, d], solimp: [5 numbers], impratio,
                robot_friction, obstacle_friction}
    simulation: {timestep_s, integrator, solver, iterations, monitor_rate_hz, settle_s}
    obstacles: {height_m, wall_thickness_m}
    tracker:   {marker_noise_m, camera_fps}
    terrains:  {default: NAME, presets: {NAME: {friction, solref, solimp, description,
                                                heightfield: {rms_height_m, correlation_length_m, cell_m}}}}
    sources:   {dotted.key: "datasheet ..." | "seed paper ..." | "assumed ..." }

**Every value has a source.** ``sources`` maps a dotted key (``body.shin_length_m``,
``servos.XL430.stall_torque_nm``) or any of its parent sections (``terrains``) to
a short text; a text starting with ``assumed`` marks the value as assumed.
Loading fails when a value has no source, so nothing enters the model unannounced;
:meth:`PhysicsSpec.assumed` lists what is assumed (``arcnav sim info``).

:func:`load_physics` validates everything and raises
:class:`~arcnav.errors.InputError` naming the file with a one-line problem.
:func:`physics_path_for` finds the file of a shipped robot or of a robot file.
"""
from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from pathlib import Path
from types import MappingProxyType
from typing import Any

from arcnav.errors import InputError
from arcnav.fields import mapping as read_mapping
from arcnav.fields import number as read_number
from arcnav.textio import read_text_file

__all__ = ["FORMAT", "VERSION", "JOINT_KINDS", "Body", "JointGains", "ServoModel", "Electrical", "Thermal",
           "Contact", "Simulation", "Terrain", "HeightField", "Tracker", "PhysicsSpec", "load_physics",
           "physics_from_dict", "physics_path_for", "ROBOTS_DIR"]

FORMAT = "arcnav.physics"
VERSION = 1
JOINT_KINDS = ("yaw", "pitch", "shoulder", "step", "antenna")
ROBOTS_DIR = Path(__file__).resolve().parents[2] / "robots"
_INTEGRATORS = ("implicitfast", "implicit", "Euler", "RK4")
_SOLVERS = ("Newton", "CG", "PGS")


@dataclass(frozen=True)
class Body:
    """Geometry and masses the GM robot does not give (m, kg, N m/rad)."""

    segment_height_m: float
    leg_mass_fraction: float
    shin_length_m: float
    foot_radius_m: float
    leg_radius_m: float
    antenna_radius_m: float
    antenna_mass_kg: float
    antenna_spring_nm_per_rad: float
    antenna_spring_damping_nm_s_per_rad: float


@dataclass(frozen=True)
class JointGains:
    """A joint kind's servo position loop and drive train (SI)."""

    kp_nm_per_rad: float
    kv_nm_s_per_rad: float
    armature_kg_m2: float
    frictionloss_nm: float


@dataclass(frozen=True)
class ServoModel:
    """A Dynamixel model's motor: the force limit and the DC-motor line (SI)."""

    stall_torque_nm: float
    no_load_speed_rad_s: float
    stall_current_a: float
    rated_voltage_v: float

    @property
    def back_emf_nm_s_per_rad(self) -> float:
        """Torque lost per joint speed at full drive: ``stall / no-load speed``."""
        return self.stall_torque_nm / self.no_load_speed_rad_s


@dataclass(frozen=True)
class Electrical:
    supply_voltage_v: float
    supply_resistance_ohm: float
    idle_current_a: float


@dataclass(frozen=True)
class Thermal:
    ambient_c: float
    thermal_resistance_k_per_w: float
    time_constant_s: float
    shutdown_temperature_c: float


@dataclass(frozen=True)
class Contact:
    cone: str
    condim: int
    solref: tuple[float, float]
    solimp: tuple[float, float, float, float, float]
    impratio: float
    robot_friction: float
    obstacle_friction: float


@dataclass(frozen=True)
class Simulation:
    timestep_s: float
    integrator: str
    solver: str
    iterations: int
    monitor_rate_hz: float
    settle_s: float


@dataclass(frozen=True)
class HeightField:
    """A seeded random rough ground: Gaussian heights, Gaussian correlation (m)."""

    rms_height_m: float
    correlation_length_m: float
    cell_m: float


@dataclass(frozen=True)
class Terrain:
    """A ground: Coulomb friction, contact softness, optionally a height field."""

    name: str
    friction: float
    solref: tuple[float, float]
    solimp: tuple[float, float, float, float, float]
    description: str = ""
    heightfield: HeightField | None = None

    def with_friction(self, mu: float) -> Terrain:
        return replace(self, friction=float(mu), name=f"{self.name} (friction {mu:g})")


@dataclass(frozen=True)
class Tracker:
    marker_noise_m: float
    camera_fps: float


@dataclass(frozen=True)
class PhysicsSpec:
    """A validated physics file (module doc)."""

    robot: str
    servo_map_path: Path
    body: Body
    joints: Mapping[str, JointGains]
    servos: Mapping[str, ServoModel]
    electrical: Electrical
    thermal: Thermal
    overload_time_s: float
    contact: Contact
    simulation: Simulation
    obstacle_height_m: float
    wall_thickness_m: float
    tracker: Tracker
    terrains: Mapping[str, Terrain]
    default_terrain: str
    sources: Mapping[str, str] = field(default_factory=lambda: MappingProxyType({}))
    description: str = ""
    source: str = "<physics>"

    def terrain(self, name: str | None = None, friction: float | None = None) -> Terrain:
        """A preset by name (default: the file's default), optionally with its friction overridden.

        Raises :class:`InputError` (``--terrain`` / ``--friction``) naming the presets.
        """
        key = self.default_terrain if name is None else str(name)
        if key not in self.terrains:
            raise InputError("--terrain", f"unknown terrain {key!r} in {self.source} (presets: {', '.join(self.terrains)})")
        t = self.terrains[key]
        if friction is not None:
            if not (math.isfinite(friction) and 0.0 < friction <= 5.0):
                raise InputError("--friction", f"must be a friction coefficient in (0, 5], got {friction!r}")
            t = t.with_friction(friction)
        return t

    def source_of(self, key: str) -> str:
        """The stated source of a dotted key (its own entry, else its nearest section's)."""
        parts = key.split(".")
        for n in range(len(parts), 0, -1):
            k = ".".join(parts[:n])
            if k in self.sources:
                return self.sources[k]
        return ""

    def assumed(self) -> dict[str, str]:
        """``{dotted key: source text}`` of every value marked assumed."""
        return {k: v for k, v in self.sources.items() if v.lower().startswith("assumed")}

    def with_timestep(self, timestep_s: float) -> PhysicsSpec:
        """The same plant at another time step (tests run coarse)."""
        if not (timestep_s > 0 and math.isfinite(timestep_s)):
            raise ValueError(f"timestep_s must be positive, got {timestep_s!r}")
        return replace(self, simulation=replace(self.simulation, timestep_s=float(timestep_s)))


# -- validation -------------------------------------------------------------------------

def _mapping(src: str, where: str, v: Any, allowed: set[str] | None = None, required: set[str] | None = None) -> Mapping[str, Any]:
    return read_mapping(v, src, where, allowed, required)   # the reader toolkit's check


def _num(src: str, where: str, v: Any, lo: float | None = None, hi: float | None = None, positive: bool = False,
         integer: bool = False) -> float:
    return float(read_number(v, src, where, kind=int if integer else float, lo=lo, hi=hi, positive=positive))


def _vec(src: str, where: str, v: Any, n: int) -> tuple[float, ...]:
    if not isinstance(v, (list, tuple)) or len(v) != n:
        raise InputError(src, f"{where} must be a list of {n} numbers, got {v!r}")
    return tuple(_num(src, f"{where}[{i}]", x) for i, x in enumerate(v))


def _solref(src: str, where: str, v: Any) -> tuple[float, float]:
    t, d = _vec(src, where, v, 2)
    if t <= 0 or d <= 0:
        raise InputError(src, f"{where} must be [time constant > 0, damping ratio > 0], got {v!r}")
    return (t, d)


def _solimp(src: str, where: str, v: Any) -> tuple[float, float, float, float, float]:
    s = _vec(src, where, v, 5)
    d0, d1, width, mid, power = s
    if not (0 < d0 < 1 and 0 < d1 < 1 and width > 0 and 0 < mid < 1 and power >= 1):
        raise InputError(src, f"{where} must be [dmin, dmax in (0, 1), width > 0, midpoint in (0, 1), power >= 1], got {v!r}")
    return s  # type: ignore[return-value]


_BODY_KEYS = {f for f in Body.__dataclass_fields__}
_GAIN_KEYS = {f for f in JointGains.__dataclass_fields__}
_SERVO_KEYS = {f for f in ServoModel.__dataclass_fields__}
_ELEC_KEYS = {f for f in Electrical.__dataclass_fields__}
_THERM_KEYS = {f for f in Thermal.__dataclass_fields__}
_CONTACT_KEYS = {f for f in Contact.__dataclass_fields__}
_SIM_KEYS = {f for f in Simulation.__dataclass_fields__}
_TOP_KEYS = {"format", "version", "robot", "servo_map", "description", "body", "joints", "servos", "electrical",
             "thermal", "overload", "contact", "simulation", "obstacles", "tracker", "terrains", "sources"}


def _positive_fields(src: str, section: str, d: Mapping[str, Any], keys: set[str], zero_ok: frozenset[str] | set[str] = frozenset(),
                     limits: Mapping[str, tuple[float, float]] | None = None) -> dict[str, float]:
    out = {}
    for k in sorted(keys):
        lo, hi = (limits or {}).get(k, (None, None))
        if k in zero_ok:
            out[k] = _num(src, f"'{section}.{k}'", d[k], lo=0.0 if lo is None else lo, hi=hi)
        else:
            out[k] = _num(src, f"'{section}.{k}'", d[k], positive=True, lo=lo, hi=hi)
    return out


def _leaf_keys(d: Any, prefix: str = "") -> list[str]:
    """Dotted keys of every value in a parsed document (lists and strings are leaves)."""
    if isinstance(d, Mapping):
        out: list[str] = []
        for k, v in d.items():
            out += _leaf_keys(v, f"{prefix}.{k}" if prefix else str(k))
        return out
    return [prefix]


def _terrain(src: str, name: str, d: Any, contact: Contact) -> Terrain:
    where = f"'terrains.presets.{name}'"
    d = _mapping(src, where, d, {"friction", "solref", "solimp", "description", "heightfield"}, {"friction"})
    mu = _num(src, f"{where} friction", d["friction"], positive=True, hi=5.0)
    solref = _solref(src, f"{where} solref", d["solref"]) if "solref" in d else contact.solref
    solimp = _solimp(src, f"{where} solimp", d["solimp"]) if "solimp" in d else contact.solimp
    hf = None
    if "heightfield" in d:
        h = _mapping(src, f"{where} heightfield", d["heightfield"], {"rms_height_m", "correlation_length_m", "cell_m"},
                     {"rms_height_m", "correlation_length_m", "cell_m"})
        hf = HeightField(rms_height_m=_num(src, f"{where} heightfield.rms_height_m", h["rms_height_m"], positive=True, hi=0.2),
                         correlation_length_m=_num(src, f"{where} heightfield.correlation_length_m", h["correlation_length_m"],
                                                   positive=True, hi=10.0),
                         cell_m=_num(src, f"{where} heightfield.cell_m", h["cell_m"], positive=True, hi=1.0))
        if hf.cell_m > hf.correlation_length_m:
            raise InputError(src, f"{where} heightfield.cell_m ({hf.cell_m}) must not exceed correlation_length_m "
                                  f"({hf.correlation_length_m})")
    desc = d.get("description", "")
    if not isinstance(desc, str):
        raise InputError(src, f"{where} description must be a string")
    return Terrain(name=name, friction=mu, solref=solref, solimp=solimp, description=desc, heightfield=hf)


def physics_from_dict(data: Any, source: str = "<physics>", base_dir: Path | None = None) -> PhysicsSpec:
    """Validate a parsed physics document; raise :class:`InputError` naming ``source``."""
    src = str(source)
    data = _mapping(src, "the physics file", data, _TOP_KEYS)
    if data.get("format") != FORMAT:
        raise InputError(src, f"'format' must be {FORMAT!r}, got {data.get('format')!r}")
    if data.get("version") != VERSION:
        raise InputError(src, f"unsupported physics-file version {data.get('version')!r} (this arcnav reads version {VERSION})")
    for key in ("robot", "servo_map", "body", "joints", "servos", "electrical", "thermal", "overload", "contact",
                "simulation", "obstacles", "tracker", "terrains", "sources"):
        if key not in data:
            raise InputError(src, f"'{key}' is missing")
    robot = data["robot"]
    if not isinstance(robot, str) or not robot:
        raise InputError(src, f"'robot' must be a robot name, got {robot!r}")
    sm = data["servo_map"]
    if not isinstance(sm, str) or not sm:
        raise InputError(src, f"'servo_map' must be a file name, got {sm!r}")
    sm_path = Path(sm)
    if not sm_path.is_absolute():
        sm_path = (base_dir or Path(".")) / sm_path

    b = _mapping(src, "'body'", data["body"], _BODY_KEYS, _BODY_KEYS)
    body = Body(**_positive_fields(src, "body", b, _BODY_KEYS, zero_ok={"antenna_spring_damping_nm_s_per_rad"},
                                   limits={"leg_mass_fraction": (0.0, 0.9)}))

    jd = _mapping(src, "'joints'", data["joints"], set(JOINT_KINDS), set(JOINT_KINDS))
    joints = {}
    for kind in JOINT_KINDS:
        g = _mapping(src, f"'joints.{kind}'", jd[kind], _GAIN_KEYS, _GAIN_KEYS)
        joints[kind] = JointGains(**_positive_fields(src, f"joints.{kind}", g, _GAIN_KEYS,
                                                     zero_ok={"kv_nm_s_per_rad", "frictionloss_nm"}))

    sd = _mapping(src, "'servos'", data["servos"])
    if not sd:
        raise InputError(src, "'servos' must name at least one servo model")
    servos = {}
    for name, v in sd.items():
        g = _mapping(src, f"'servos.{name}'", v, _SERVO_KEYS, _SERVO_KEYS)
        servos[str(name)] = ServoModel(**_positive_fields(src, f"servos.{name}", g, _SERVO_KEYS))

    e = _mapping(src, "'electrical'", data["electrical"], _ELEC_KEYS, _ELEC_KEYS)
    electrical = Electrical(**_positive_fields(src, "electrical", e, _ELEC_KEYS, zero_ok={"supply_resistance_ohm", "idle_current_a"}))
    th = _mapping(src, "'thermal'", data["thermal"], _THERM_KEYS, _THERM_KEYS)
    thermal = Thermal(**_positive_fields(src, "thermal", th, _THERM_KEYS, zero_ok={"ambient_c"},
                                         limits={"ambient_c": (-40.0, 80.0)}))
    if thermal.shutdown_temperature_c <= thermal.ambient_c:
        raise InputError(src, "'thermal.shutdown_temperature_c' must be above 'thermal.ambient_c'")
    ov = _mapping(src, "'overload'", data["overload"], {"time_s"}, {"time_s"})
    overload_s = _num(src, "'overload.time_s'", ov["time_s"], positive=True)

    c = _mapping(src, "'contact'", data["contact"], _CONTACT_KEYS, _CONTACT_KEYS)
    if c["cone"] not in ("elliptic", "pyramidal"):
        raise InputError(src, f"'contact.cone' must be elliptic or pyramidal, got {c['cone']!r}")
    condim = int(_num(src, "'contact.condim'", c["condim"], integer=True))
    if condim not in (3, 4, 6):
        raise InputError(src, f"'contact.condim' must be 3, 4 or 6, got {c['condim']!r}")
    contact = Contact(cone=c["cone"], condim=condim, solref=_solref(src, "'contact.solref'", c["solref"]),
                      solimp=_solimp(src, "'contact.solimp'", c["solimp"]),
                      impratio=_num(src, "'contact.impratio'", c["impratio"], positive=True),
                      robot_friction=_num(src, "'contact.robot_friction'", c["robot_friction"], positive=True),
                      obstacle_friction=_num(src, "'contact.obstacle_friction'", c["obstacle_friction"], positive=True))

    s = _mapping(src, "'simulation'", data["simulation"], _SIM_KEYS, _SIM_KEYS)
    if s["integrator"] not in _INTEGRATORS:
        raise InputError(src, f"'simulation.integrator' must be one of {', '.join(_INTEGRATORS)}, got {s['integrator']!r}")
    if s["solver"] not in _SOLVERS:
        raise InputError(src, f"'simulation.solver' must be one of {', '.join(_SOLVERS)}, got {s['solver']!r}")
    sim = Simulation(timestep_s=_num(src, "'simulation.timestep_s'", s["timestep_s"], positive=True, hi=0.02),
                     integrator=s["integrator"], solver=s["solver"],
                     iterations=int(_num(src, "'simulation.iterations'", s["iterations"], lo=1, hi=1000, integer=True)),
                     monitor_rate_hz=_num(src, "'simulation.monitor_rate_hz'", s["monitor_rate_hz"], positive=True, hi=10000),
                     settle_s=_num(src, "'simulation.settle_s'", s["settle_s"], lo=0.0, hi=10.0))
    if contact.solref[0] < 2 * sim.timestep_s:
        raise InputError(src, f"'contact.solref' time constant {contact.solref[0]} s is below twice the time step "
                              f"({sim.timestep_s} s): MuJoCo would stiffen it silently")

    ob = _mapping(src, "'obstacles'", data["obstacles"], {"height_m", "wall_thickness_m"}, {"height_m", "wall_thickness_m"})
    tr = _mapping(src, "'tracker'", data["tracker"], {"marker_noise_m", "camera_fps"}, {"marker_noise_m", "camera_fps"})
    tracker = Tracker(marker_noise_m=_num(src, "'tracker.marker_noise_m'", tr["marker_noise_m"], lo=0.0, hi=0.1),
                      camera_fps=_num(src, "'tracker.camera_fps'", tr["camera_fps"], positive=True, hi=1000))

    t = _mapping(src, "'terrains'", data["terrains"], {"default", "presets"}, {"default", "presets"})
    presets = _mapping(src, "'terrains.presets'", t["presets"])
    if not presets:
        raise InputError(src, "'terrains.presets' must define at least one terrain")
    terrains = {str(k): _terrain(src, str(k), v, contact) for k, v in presets.items()}
    for name, ter in terrains.items():
        if ter.solref[0] < 2 * sim.timestep_s:
            raise InputError(src, f"terrain {name!r}: solref time constant {ter.solref[0]} s is below twice the time step")
    if t["default"] not in terrains:
        raise InputError(src, f"'terrains.default' {t['default']!r} is not a preset ({', '.join(terrains)})")

    srcs = _mapping(src, "'sources'", data["sources"])
    sources: dict[str, str] = {}
    for k, v in srcs.items():
        if not isinstance(v, str) or not v.strip():
            raise InputError(src, f"'sources.{k}' must be a non-empty text (a citation, or 'assumed ...')")
        sources[str(k)] = " ".join(v.split())
    skip = {"format", "version", "robot", "servo_map", "description", "sources"}
    for key in _leaf_keys({k: v for k, v in data.items() if k not in skip}):
        parts = key.split(".")
        if not any(".".join(parts[:n]) in sources for n in range(len(parts), 0, -1)):
            raise InputError(src, f"'{key}' has no entry in 'sources' (say where the value comes from, or 'assumed ...')")
    desc = data.get("description", "")
    return PhysicsSpec(
        robot=robot, servo_map_path=sm_path, body=body, joints=MappingProxyType(joints),
        servos=MappingProxyType(servos), electrical=electrical, thermal=thermal, overload_time_s=overload_s,
        contact=contact, simulation=sim,
        obstacle_height_m=_num(src, "'obstacles.height_m'", ob["height_m"], positive=True),
        wall_thickness_m=_num(src, "'obstacles.wall_thickness_m'", ob["wall_thickness_m"], positive=True),
        tracker=tracker, terrains=MappingProxyType(terrains), default_terrain=str(t["default"]),
        sources=MappingProxyType(sources), description=str(desc), source=src)


def load_physics(path: str | Path) -> PhysicsSpec:
    """Read and validate a physics YAML file (raises :class:`InputError` naming it)."""
    import yaml  # noqa: PLC0415

    p = Path(path)
    text = read_text_file(p, "physics file")
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" at line {mark.line + 1}" if mark is not None else ""
        raise InputError(p, f"not valid YAML{where}") from None
    return physics_from_dict(data, source=str(p), base_dir=p.parent)


def physics_path_for(robot: str | Path) -> Path:
    """The physics file of a robot: ``robots/<name>.physics.yaml`` for a shipped robot's name, or
    ``<stem>.physics.yaml`` beside a robot file (``foo.yaml`` -> ``foo.physics.yaml``).

    Raises :class:`InputError` naming the robot (file) when there is none.
    """
    p = Path(robot)
    if p.suffix.lower() in (".yaml", ".yml", ".json") or p.exists():
        if p.name.endswith(".physics.yaml"):
            return p
        cand = p.with_name(p.name.split(".")[0] + ".physics.yaml")
        if not cand.exists():
            raise InputError(p, f"has no physics file (expected {cand} beside it)")
        return cand
    cand = ROBOTS_DIR / f"{robot}.physics.yaml"
    if not cand.exists():
        shipped = sorted(q.name.removesuffix(".physics.yaml") for q in ROBOTS_DIR.glob("*.physics.yaml"))
        raise InputError("--robot", f"robot {robot!r} has no physics file {cand} (robots with one: {', '.join(shipped) or 'none'})")
    return cand
