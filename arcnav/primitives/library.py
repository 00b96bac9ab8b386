"""The primitive library: what one gait cycle of each turning-wave setting does.

A :class:`Primitive` is one gait cycle at one ``(a3_deg, k1, direction)``: its
net displacement ``(dx_m, dy_m, dtheta_rad)`` in the start body frame, the arc
parameters (radius, gamma, arc length) and the body pose over the cycle.
A :class:`PrimitiveLibrary` is a set of them plus the robot, the gait and where
the numbers came from. The file format is ``arcnav.primitives`` version 1
(``../shared/docs/formats.md``); :func:`load_library` validates a file and raises
:class:`arcnav.errors.InputError` naming the file and the problem.

Beyond each field's type and range the reader checks what the format's consumers rely on:
the A3 values of one ``(k1, direction)`` are distinct (more than
:data:`~arcnav.primitives.interpolation.A3_EXACT_TOL_DEG` apart: the plan format interpolates
linearly between neighbouring entries, sorted by A3, and an A3 that close to an entry *is* that
entry; the file's order is free), and a ``gait.poses_per_cycle`` the file gives is the number of
poses every primitive carries.
"""
from __future__ import annotations

import itertools
import json
import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path
from types import MappingProxyType
from typing import Any

import numpy as np
from numpy.typing import NDArray

from arcnav import se2
from arcnav.arrays import readonly
from arcnav.errors import InputError
from arcnav.fields import number as read_number
from arcnav.frozen import PicklableFrozen
from arcnav.primitives.control import DIRECTIONS, FORWARD, Direction
from arcnav.primitives.interpolation import A3_EXACT_TOL_DEG
from arcnav.textio import atomic_write_text, read_document

__all__ = [
    "FORMAT",
    "VERSION",
    "DIRECTIONS",
    "Sigma",
    "Primitive",
    "PrimitiveLibrary",
    "arc_parameters",
    "load_library",
    "save_library",
    "library_from_dict",
    "library_to_dict",
    "default_library_path",
]

FORMAT = "arcnav.primitives"
VERSION = 1
PERIOD_RANGE_S = (0.05, 3600.0)  # a gait cycle outside this is a unit error, not a robot
_REQUIRED_ROBOT = {
    "name": str,
    "n_segments": int,
    "segment_length_m": float,
    "body_length_m": float,
    "body_width_m": float,
}
_REQUIRED_GAIT = {
    "k0": float,
    "amplitude_rad": float,
    "period_s": float,
    "leg_template": str,
    "turning_profile": str,
}


def _freeze(obj: Any) -> Any:
    if isinstance(obj, Mapping):
        return MappingProxyType({k: _freeze(v) for k, v in obj.items()})
    if isinstance(obj, (list, tuple)) and not hasattr(obj, "_fields"):
        return tuple(_freeze(v) for v in obj)
    return obj


def _thaw(obj: Any) -> Any:
    if isinstance(obj, Mapping):
        return {k: _thaw(v) for k, v in obj.items()}
    if isinstance(obj, tuple):
        return [_thaw(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, np.generic):
        return obj.item()
    return obj


def arc_parameters(dx_m: float, dy_m: float, dtheta_rad: float) -> tuple[float | None, float, float]:
    """Arc through one cycle's displacement: ``(radius_m | None, gamma_rad, arc_length_m)``.

    The chord from the start to the end position subtends ``dtheta`` on a circle
    of radius ``r = chord / (2 |sin(dtheta / 2)|)``; ``gamma`` is the body's
    rotation relative to the arc tangent, ``atan2(dy, dx) - dtheta / 2``, and the
    arc length is ``r |dtheta|`` (the chord when straight). ``radius_m`` is
    ``None`` when ``|dtheta| < 1e-9`` (straight).

    For a backward cycle the chord points backwards; gamma is then measured
    against the reversed tangent so that a straight backward cycle has gamma 0.
    """
    chord = math.hypot(dx_m, dy_m)
    backward = dx_m < 0.0
    heading = math.atan2(-dy_m, -dx_m) if backward else math.atan2(dy_m, dx_m)
    gamma = float(se2.wrap_angle(heading - dtheta_rad / 2.0))
    if abs(dtheta_rad) < 1e-9:
        return None, gamma, chord
    r = chord / (2.0 * abs(math.sin(dtheta_rad / 2.0)))
    return r, gamma, r * abs(dtheta_rad)


@dataclass(frozen=True, slots=True)
class Sigma:
    """One-cycle standard deviation of the displacement (start body frame)."""

    dx_m: float
    dy_m: float
    dtheta_rad: float

    def as_array(self) -> NDArray[np.float64]:
        return np.array([self.dx_m, self.dy_m, self.dtheta_rad])


@dataclass(frozen=True)
class Primitive(PicklableFrozen):
    """One gait cycle of one turning-wave setting.

    ``poses`` is ``(M, 3)``, read-only: the body pose over the cycle in the start
    body frame, first ``[0, 0, 0]``, last ``[dx_m, dy_m, dtheta_rad]``.
    ``extra`` keeps any further fields of the file (written back unchanged).
    """

    id: str
    a3_deg: float
    k1: float
    direction: Direction
    dx_m: float
    dy_m: float
    dtheta_rad: float
    radius_m: float | None
    gamma_rad: float
    arc_length_m: float
    poses: NDArray[np.float64]
    sigma: Sigma | None = None
    extra: Mapping[str, Any] = field(default_factory=lambda: MappingProxyType({}))

    def __post_init__(self) -> None:
        if self.direction not in DIRECTIONS:
            raise ValueError(f"direction must be one of {tuple(map(str, DIRECTIONS))}, got {self.direction!r}")
        object.__setattr__(self, "direction", Direction(self.direction))
        object.__setattr__(self, "poses", readonly(se2.as_poses(self.poses)))
        object.__setattr__(self, "dtheta_rad", float(se2.wrap_angle(self.dtheta_rad)))
        object.__setattr__(self, "extra", _freeze(dict(self.extra)))

    @property
    def displacement(self) -> NDArray[np.float64]:
        """``[dx_m, dy_m, dtheta_rad]`` of one cycle (start body frame)."""
        return np.array([self.dx_m, self.dy_m, self.dtheta_rad])

    @property
    def curvature_per_m(self) -> float:
        """Signed curvature of the cycle's arc (1/m; the sign of ``dtheta_rad``, 0 when straight)."""
        return 0.0 if self.radius_m is None else math.copysign(1.0 / self.radius_m, self.dtheta_rad)

    @property
    def sense(self) -> str:
        """``"CCW"``, ``"CW"`` (from the sign of the heading change, never of A3) or ``"FWD"``/``"BWD"``."""
        if self.dtheta_rad > 1e-9:
            return "CCW" if self.direction is FORWARD else "CCW-BWD"
        if self.dtheta_rad < -1e-9:
            return "CW" if self.direction is FORWARD else "CW-BWD"
        return "FWD" if self.direction is FORWARD else "BWD"

    @classmethod
    def from_displacement(
        cls,
        id: str,
        a3_deg: float,
        k1: float,
        direction: str | Direction,
        poses: NDArray[np.float64],
        sigma: Sigma | None = None,
        extra: Mapping[str, Any] | None = None,
    ) -> Primitive:
        """Build a primitive from its pose track; the displacement is ``poses[-1]``."""
        p = se2.as_poses(poses)
        dx, dy, dth = (float(v) for v in p[-1])
        r, gamma, arc = arc_parameters(dx, dy, dth)
        return cls(
            id=id, a3_deg=float(a3_deg), k1=float(k1), direction=Direction(direction),
            dx_m=dx, dy_m=dy, dtheta_rad=dth, radius_m=r, gamma_rad=gamma,
            arc_length_m=arc, poses=p, sigma=sigma, extra=extra or {},
        )


@dataclass(frozen=True)
class PrimitiveLibrary(PicklableFrozen):
    """A primitive library (``arcnav.primitives`` v1), immutable.

    ``robot``, ``gait`` and ``provenance`` are read-only mappings holding the
    file's sections as they are (extra fields kept).
    """

    robot: Mapping[str, Any]
    gait: Mapping[str, Any]
    provenance: Mapping[str, Any]
    primitives: tuple[Primitive, ...]
    extra: Mapping[str, Any] = field(default_factory=lambda: MappingProxyType({}))

    def __post_init__(self) -> None:
        object.__setattr__(self, "robot", _freeze(dict(self.robot)))
        object.__setattr__(self, "gait", _freeze(dict(self.gait)))
        object.__setattr__(self, "provenance", _freeze(dict(self.provenance)))
        object.__setattr__(self, "primitives", tuple(self.primitives))
        object.__setattr__(self, "extra", _freeze(dict(self.extra)))
        ids = [p.id for p in self.primitives]
        if len(set(ids)) != len(ids):
            dup = sorted({i for i in ids if ids.count(i) > 1})
            raise ValueError(f"duplicate primitive ids: {dup[:5]}")

    # -- look-ups ---------------------------------------------------------
    def __len__(self) -> int:
        return len(self.primitives)

    def __iter__(self):
        return iter(self.primitives)

    @property
    def robot_name(self) -> str:
        """The robot's name (``robot.name``; empty when the file has none)."""
        return str(self.robot.get("name", ""))

    @cached_property
    def _robot_model(self) -> Any:
        from arcnav.gm.robot import robot_from_dict  # noqa: PLC0415  (gm imports the library: not at module level)

        try:
            return robot_from_dict(self.robot, source=f"library robot {self.robot_name!r}")
        except InputError as exc:
            return exc

    @property
    def robot_model(self) -> Any:
        """The robot as a typed :class:`arcnav.gm.robot.Robot` (its GM morphology), parsed once.

        Raises the :class:`~arcnav.errors.InputError` of the robot section when it has no GM
        morphology (a bulk-only robot: name, segments and the bulk rectangle); :attr:`has_morphology`
        says which.
        """
        m = self._robot_model
        if isinstance(m, InputError):
            raise m
        return m

    @property
    def has_morphology(self) -> bool:
        """Whether the robot section is a whole GM morphology (:attr:`robot_model` exists)."""
        return not isinstance(self._robot_model, InputError)

    @property
    def body_length_m(self) -> float:
        return float(self.robot["body_length_m"])

    @property
    def body_width_m(self) -> float:
        return float(self.robot["body_width_m"])

    @property
    def period_s(self) -> float:
        return float(self.gait["period_s"])

    def by_id(self, primitive_id: str) -> Primitive:
        for p in self.primitives:
            if p.id == primitive_id:
                return p
        raise KeyError(primitive_id)

    def k1_values(self) -> tuple[float, ...]:
        return tuple(sorted({p.k1 for p in self.primitives}))

    def directions(self) -> tuple[Direction, ...]:
        return tuple(d for d in DIRECTIONS if any(p.direction == d for p in self.primitives))

    def select(self, k1: float | None = None, direction: str | Direction | None = None) -> tuple[Primitive, ...]:
        """Primitives of one ``k1`` and/or ``direction``, sorted by ``a3_deg``."""
        out = [
            p for p in self.primitives
            if (k1 is None or math.isclose(p.k1, k1, abs_tol=1e-9))
            and (direction is None or p.direction == direction)
        ]
        return tuple(sorted(out, key=lambda p: p.a3_deg))

    def a3_range_deg(self, k1: float, direction: str) -> tuple[float, float]:
        sel = self.select(k1, direction)
        if not sel:
            raise KeyError(f"no primitives with k1={k1} direction={direction}")
        return sel[0].a3_deg, sel[-1].a3_deg

    def interpolate(self, a3_deg: float, k1: float, direction: str) -> tuple[NDArray[np.float64], Primitive]:
        """Displacement ``[dx_m, dy_m, dtheta_rad]`` of a continuous ``a3_deg`` and the nearest entry.

        The plan format's linear rule (:func:`arcnav.primitives.interpolation.displacement`).
        Raises ``ValueError`` outside the library's A3 range.
        """
        from arcnav.primitives.interpolation import displacement  # noqa: PLC0415  (it imports this module)

        return displacement(self, a3_deg, k1, direction)

    def displacements(self, primitives: Sequence[Primitive] | None = None) -> NDArray[np.float64]:
        """``(K, 3)`` displacements of ``primitives`` (default: all, in file order)."""
        prims = self.primitives if primitives is None else primitives
        return np.array([p.displacement for p in prims]).reshape(-1, 3)

    def with_primitives(self, primitives: Iterable[Primitive], provenance: Mapping[str, Any] | None = None) -> PrimitiveLibrary:
        return PrimitiveLibrary(
            robot=self.robot, gait=self.gait,
            provenance=self.provenance if provenance is None else provenance,
            primitives=tuple(primitives), extra=self.extra,
        )


# -- file IO --------------------------------------------------------------

def _num(src: str, where: str, value: Any, kind: type = float, allow_none: bool = False) -> Any:
    return read_number(value, src, where, kind=kind, allow_none=allow_none)   # the reader toolkit's check


def _section(src: str, data: Mapping[str, Any], name: str, required: Mapping[str, type]) -> dict[str, Any]:
    sec = data.get(name)
    if not isinstance(sec, Mapping):
        raise InputError(src, f"'{name}' must be an object, got {type(sec).__name__}")
    out = dict(sec)
    for key, kind in required.items():
        if key not in sec:
            raise InputError(src, f"'{name}.{key}' is missing")
        if kind is str:
            if not isinstance(sec[key], str):
                raise InputError(src, f"'{name}.{key}' must be a string, got {sec[key]!r}")
        else:
            out[key] = _num(src, f"'{name}.{key}'", sec[key], kind)
    return out


_PRIM_KEYS = ("id", "a3_deg", "k1", "direction", "dx_m", "dy_m", "dtheta_rad", "radius_m",
              "gamma_rad", "arc_length_m", "poses", "sigma")


def _primitive_from_dict(src: str, i: int, d: Any) -> Primitive:
    where = f"primitives[{i}]"
    if not isinstance(d, Mapping):
        raise InputError(src, f"{where} must be an object")
    for key in _PRIM_KEYS:
        if key not in d:
            raise InputError(src, f"{where}.{key} is missing")
    if not isinstance(d["id"], str) or not d["id"]:
        raise InputError(src, f"{where}.id must be a non-empty string")
    if d["direction"] not in DIRECTIONS:
        raise InputError(src, f"{where}.direction must be 'forward' or 'backward', got {d['direction']!r}")
    vals = {k: _num(src, f"{where}.{k}", d[k]) for k in
            ("a3_deg", "k1", "dx_m", "dy_m", "dtheta_rad", "gamma_rad", "arc_length_m")}
    radius = _num(src, f"{where}.radius_m", d["radius_m"], allow_none=True)
    if radius is not None and radius <= 0:
        raise InputError(src, f"{where}.radius_m must be positive or null, got {radius}")
    poses_raw = d["poses"]
    try:
        poses = np.asarray(poses_raw, dtype=float)
    except (TypeError, ValueError):
        raise InputError(src, f"{where}.poses must be a list of [x, y, theta] triples") from None
    if poses.ndim != 2 or poses.shape[1] != 3 or poses.shape[0] < 2:
        raise InputError(src, f"{where}.poses must be a list of at least two [x, y, theta] triples, got shape {poses.shape}")
    if not np.all(np.isfinite(poses)):
        raise InputError(src, f"{where}.poses has non-finite values")
    if np.abs(poses[0]).max() > 1e-6:
        raise InputError(src, f"{where}.poses must start at [0, 0, 0], got {poses[0].tolist()}")
    # the last pose in the frame of (dx_m, dy_m, dtheta_rad): se2.relative, in scalars (246 primitives a load)
    ex, ey, eth = vals["dx_m"], vals["dy_m"], vals["dtheta_rad"]
    lx, ly, lth = (float(v) for v in poses[-1])
    c, s_ = math.cos(eth), math.sin(eth)
    rx, ry = c * (lx - ex) + s_ * (ly - ey), -s_ * (lx - ex) + c * (ly - ey)
    if max(abs(rx), abs(ry)) > 1e-3 * max(1.0, math.hypot(ex, ey)) or abs(se2.wrap_scalar(lth - eth)) > 1e-3:
        raise InputError(src, f"{where}.poses must end at [dx_m, dy_m, dtheta_rad]; last pose {poses[-1].tolist()} "
                              f"vs {[ex, ey, eth]}")
    sigma = None
    if d["sigma"] is not None:
        s = d["sigma"]
        if not isinstance(s, Mapping) or any(k not in s for k in ("dx_m", "dy_m", "dtheta_rad")):
            raise InputError(src, f"{where}.sigma must be null or an object with dx_m, dy_m, dtheta_rad")
        sv = [_num(src, f"{where}.sigma.{k}", s[k]) for k in ("dx_m", "dy_m", "dtheta_rad")]
        if min(sv) < 0:
            raise InputError(src, f"{where}.sigma values must be non-negative")
        sigma = Sigma(*sv)
    if "a3_rad" in d:
        a3_rad = _num(src, f"{where}.a3_rad", d["a3_rad"])
        if abs(a3_rad - math.radians(vals["a3_deg"])) > 1e-6:
            raise InputError(src, f"{where}.a3_rad ({a3_rad:g} rad = {math.degrees(a3_rad):.4g} deg) contradicts "
                                  f"a3_deg ({vals['a3_deg']:g})")
    extra = {k: v for k, v in d.items() if k not in _PRIM_KEYS}
    return Primitive(
        id=d["id"], a3_deg=vals["a3_deg"], k1=vals["k1"], direction=Direction(d["direction"]),
        dx_m=vals["dx_m"], dy_m=vals["dy_m"], dtheta_rad=vals["dtheta_rad"], radius_m=radius,
        gamma_rad=vals["gamma_rad"], arc_length_m=vals["arc_length_m"], poses=poses,
        sigma=sigma, extra=extra,
    )


def _check_a3(src: str, prims: Sequence[Primitive]) -> None:
    """The A3 values of each ``(k1, direction)`` are distinct: sorted, each more than ``A3_EXACT_TOL_DEG`` above
    the one before (the module doc); the message names both entries (index and id)."""
    groups: dict[tuple[float, str], list[int]] = {}
    for i, p in enumerate(prims):
        groups.setdefault((round(p.k1, 9), str(p.direction)), []).append(i)
    for (_, direction), members in groups.items():
        order = sorted(members, key=lambda i: (prims[i].a3_deg, i))
        for i, j in itertools.pairwise(order):
            a, b = prims[i], prims[j]
            if b.a3_deg - a.a3_deg > A3_EXACT_TOL_DEG:
                continue
            first, second = sorted((i, j))
            pa, pb = prims[first], prims[second]
            what = (f"both a3_deg {pa.a3_deg:g}" if pa.a3_deg == pb.a3_deg else
                    f"a3_deg {pa.a3_deg!r} and {pb.a3_deg!r}, closer than {A3_EXACT_TOL_DEG:g} deg,")
            raise InputError(src, f"primitives[{first}] ({pa.id!r}) and primitives[{second}] ({pb.id!r}) are {what} "
                                  f"at k1 {pa.k1:g}, {direction}: each (a3_deg, k1, direction) must appear once "
                                  f"(A3 values of one k1 and direction more than {A3_EXACT_TOL_DEG:g} deg apart)")


def _check_poses_per_cycle(src: str, gait: Mapping[str, Any], prims: Sequence[Primitive]) -> None:
    """``gait.poses_per_cycle``, when given, is a whole number >= 2 and every primitive's pose count."""
    if gait.get("poses_per_cycle") is None:
        return
    n = _num(src, "'gait.poses_per_cycle'", gait["poses_per_cycle"], int)
    if n < 2:
        raise InputError(src, f"'gait.poses_per_cycle' must be at least 2, got {n}")
    for i, p in enumerate(prims):
        if len(p.poses) != n:
            raise InputError(src, f"primitives[{i}] ({p.id!r}) has {len(p.poses)} poses, but 'gait.poses_per_cycle' "
                                  f"says {n}: the poses of every primitive sample one cycle at poses_per_cycle phases")


def library_from_dict(data: Any, source: str = "<library>") -> PrimitiveLibrary:
    """Validate a parsed ``arcnav.primitives`` document; raise :class:`InputError`."""
    src = source
    if not isinstance(data, Mapping):
        raise InputError(src, "a primitive library must be a JSON object")
    if data.get("format") != FORMAT:
        raise InputError(src, f"'format' must be {FORMAT!r}, got {data.get('format')!r}")
    if data.get("version") != VERSION:
        raise InputError(src, f"unsupported version {data.get('version')!r} (this arcnav reads version {VERSION})")
    robot = _section(src, data, "robot", _REQUIRED_ROBOT)
    for key in ("segment_length_m", "body_length_m", "body_width_m"):
        if robot[key] <= 0:
            raise InputError(src, f"'robot.{key}' must be positive, got {robot[key]}")
    if robot["n_segments"] < 2:
        raise InputError(src, f"'robot.n_segments' must be at least 2, got {robot['n_segments']}")
    n_seg, seg_len, body_len = robot["n_segments"], robot["segment_length_m"], robot["body_length_m"]
    if abs(n_seg * seg_len - body_len) > 1e-6 * max(1.0, body_len):
        raise InputError(src, f"'robot.body_length_m' ({body_len:g}) must be n_segments x segment_length_m "
                              f"({n_seg} x {seg_len:g} = {n_seg * seg_len:g})")
    for key in ("segment_width_m", "hip_width_m", "leg_length_m", "mass_kg"):
        if key in robot:
            v = _num(src, f"'robot.{key}'", robot[key])
            if v <= 0:
                raise InputError(src, f"'robot.{key}' must be positive, got {v:g}")
    if "segment_width_m" in robot and abs(float(robot["segment_width_m"]) - float(robot["body_width_m"])) > 1e-6:
        raise InputError(src, f"'robot.body_width_m' ({robot['body_width_m']:g}) contradicts 'robot.segment_width_m' "
                              f"({robot['segment_width_m']:g}): the bulk rectangle is the segments' width")
    gait = _section(src, data, "gait", _REQUIRED_GAIT)
    if not PERIOD_RANGE_S[0] <= gait["period_s"] <= PERIOD_RANGE_S[1]:
        raise InputError(src, f"'gait.period_s' must be in [{PERIOD_RANGE_S[0]:g}, {PERIOD_RANGE_S[1]:g}] s (one gait "
                              f"cycle of a legged robot), got {gait['period_s']:g}")
    prov = data.get("provenance")
    if not isinstance(prov, Mapping) or prov.get("source") not in ("gm-sim", "calibrated"):
        raise InputError(src, "'provenance.source' must be 'gm-sim' or 'calibrated'")
    prims_raw = data.get("primitives")
    if not isinstance(prims_raw, list) or not prims_raw:
        raise InputError(src, "'primitives' must be a non-empty list")
    prims = [_primitive_from_dict(src, i, d) for i, d in enumerate(prims_raw)]
    ids = [p.id for p in prims]
    if len(set(ids)) != len(ids):
        dup = next(i for i in ids if ids.count(i) > 1)
        raise InputError(src, f"primitive ids must be unique ({dup!r} appears {ids.count(dup)} times)")
    _check_a3(src, prims)
    _check_poses_per_cycle(src, gait, prims)
    extra = {k: v for k, v in data.items() if k not in ("format", "version", "robot", "gait", "provenance", "primitives")}
    if "transitions" in extra:   # the transition-cycle extension (arcnav.primitives.transitions): checked on load
        from arcnav.primitives.transitions import model_from_dict  # noqa: PLC0415

        model_from_dict(extra["transitions"], source=src)
    return PrimitiveLibrary(robot=robot, gait=gait, provenance=dict(prov), primitives=tuple(prims), extra=extra)


def _primitive_to_dict(p: Primitive, pose_decimals: int) -> dict[str, Any]:
    d: dict[str, Any] = {
        "id": p.id, "a3_deg": p.a3_deg, "k1": p.k1, "direction": p.direction.value,
        "dx_m": p.dx_m, "dy_m": p.dy_m, "dtheta_rad": float(se2.wrap_angle(p.dtheta_rad)),
        "radius_m": p.radius_m, "gamma_rad": float(se2.wrap_angle(p.gamma_rad)),
        "arc_length_m": p.arc_length_m,
        "poses": np.round(p.poses, pose_decimals).tolist(),
        "sigma": None if p.sigma is None else {
            "dx_m": p.sigma.dx_m, "dy_m": p.sigma.dy_m, "dtheta_rad": p.sigma.dtheta_rad},
    }
    d["poses"][-1] = [p.dx_m, p.dy_m, float(se2.wrap_angle(p.dtheta_rad))]
    d["poses"][0] = [0.0, 0.0, 0.0]
    d.update(_thaw(p.extra))
    return d


def library_to_dict(lib: PrimitiveLibrary, pose_decimals: int = 6) -> dict[str, Any]:
    out: dict[str, Any] = {
        "format": FORMAT, "version": VERSION,
        "robot": _thaw(lib.robot), "gait": _thaw(lib.gait), "provenance": _thaw(lib.provenance),
    }
    out.update(_thaw(lib.extra))
    out["primitives"] = [_primitive_to_dict(p, pose_decimals) for p in lib.primitives]
    return out


def load_library(path: str | Path) -> PrimitiveLibrary:
    """Read and validate a library file; raise :class:`InputError` naming it."""
    p = Path(path)
    return library_from_dict(read_document(p, "primitive library file", "json"), source=str(p))


def save_library(lib: PrimitiveLibrary, path: str | Path, pose_decimals: int = 6) -> None:
    """Write ``lib`` as ``arcnav.primitives`` v1 JSON (atomic replace)."""
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    atomic_write_text(p, json.dumps(library_to_dict(lib, pose_decimals), indent=1) + "\n")


def default_library_path(robot: str = "robophysical", calibrated: bool = True) -> Path:
    """The shipped library for ``robot`` in the repository's ``primitives/`` folder.

    The calibrated one when it exists and ``calibrated`` is true, else the
    ``gm-sim`` one.
    """
    root = Path(__file__).resolve().parents[2] / "primitives"
    if calibrated:
        cal = root / f"{robot}.calibrated.json"
        if cal.exists():
            return cal
    return root / f"{robot}.gm-sim.json"
