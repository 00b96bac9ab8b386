"""Transition cycles: what the first cycle after a change of command does, as a library extension.

A primitive describes a *steady* cycle: the robot ran the same command the
cycle before. The first cycle after a change (A3, direction) is not one: the
robot blends the new shape in over part of the cycle
(:class:`arcnav.robot.hardware.DynamixelRobot`, ``blend_fraction``), and the body
is still bent as the old gait bent it. On the MuJoCo plant such a cycle turns
up to 5 deg more or less than the steady cycle of the new command (half-cycle
blend; a reversal A3 -20 -> +20 deg: 5.3 deg less, 0 -> -20: 2.7 deg more).

A library may carry a measured model of that (``arcnav sim transitions``
measures it on the plant): the top-level key ``"transitions"`` of the
library file (an extension of ``../shared/docs/formats.md``'s library; a
library without it has no transition model and every cycle is predicted as a
steady one)::

    "transitions": {
      "format": "arcnav.transitions", "version": 1,
      "blend_fraction": 0.5,            # the robot's blend the cycles were measured with
      "continuous_mirror": true,        # the robot ran A3 < 0 half a cycle later (arcnav.robot.joints)
      "provenance": {...},              # what measured it (plant, terrain, trials, seed, tool)
      "tables": [
        {"k1": 0.0, "from_direction": "forward", "to_direction": "forward",
         "from_a3_deg": [a_0, ...],     # strictly increasing; the previous cycle's A3
         "to_a3_deg": [b_0, ...],       # strictly increasing; the new cycle's A3
         "delta": [[[dx_m, dy_m, dtheta_rad], ...], ...],   # (from, to, 3): the excess (below)
         "sigma": [[[dx_m, dy_m, dtheta_rad], ...], ...],   # its trial sd, same shape
         "trials": [[n, ...], ...]}     # trials per entry (0 on the diagonal: nothing to measure)
      ]
    }

**The excess.** ``delta(from, to) = S(to)^-1 T(from, to)``: the transition
cycle ``T`` (from the start of the changed cycle to its end, start body frame)
relative to the steady cycle ``S`` of the new command measured right after it
in the same trial, so ``T = S (+) delta`` (``se2.compose``). Measured against
the robot's own steady cycle, it is the part a steady library cannot know,
and it is zero when nothing changed: a same-direction table has equal axes
and zeros on its diagonal. The prediction of a transition cycle is then the
library's steady displacement of the new command composed with the
interpolated excess; a cycle cut short after ``fraction`` of it gets
``fraction x delta`` (the blend acts in the cycle's first half: an
approximation).

**Interpolation** (:meth:`TransitionTable.at`): linear on the triangles of the
grid split along the diagonal direction (``from`` and ``to`` growing
together), so on a same-direction table the excess is exactly zero for
``from == to`` at any A3, on a grid node or not, and continuous across it; A3
values outside a table's range are clamped to it. A table with one ``from``
(or ``to``) value is linear in the other. A change the model has no table for
(another ``k1``, a direction pair not measured), and a cycle after one that
did not run to its end (the robot blends from wherever it stopped), get no
excess.
"""
from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any

import numpy as np
from numpy.typing import NDArray

from arcnav import se2
from arcnav.arrays import readonly
from arcnav.errors import InputError
from arcnav.primitives.control import DIRECTIONS, Control, Direction
from arcnav.primitives.interpolation import displacement_table, pose_after

__all__ = ["TRANSITIONS_KEY", "TRANSITIONS_FORMAT", "TRANSITIONS_VERSION", "TransitionTable", "TransitionModel",
           "transition_model", "with_transitions", "model_from_dict", "model_to_dict", "transition_displacement",
           "transition_ends"]

TRANSITIONS_KEY = "transitions"
TRANSITIONS_FORMAT = "arcnav.transitions"
TRANSITIONS_VERSION = 1
_K1_TOL = 1e-9


def _f3(a: Any) -> NDArray[np.float64]:
    return np.asarray(a, dtype=float)


@dataclass(frozen=True)
class TransitionTable:
    """The excess of transition cycles of one ``k1`` from one direction to another (module doc).

    ``delta``, ``sigma`` ``(n_from, n_to, 3)``; ``trials`` ``(n_from, n_to)``.
    """

    k1: float
    from_direction: Direction
    to_direction: Direction
    from_a3_deg: NDArray[np.float64]
    to_a3_deg: NDArray[np.float64]
    delta: NDArray[np.float64]
    sigma: NDArray[np.float64]
    trials: NDArray[np.int64]

    def __post_init__(self) -> None:
        fa, ta = _f3(self.from_a3_deg).reshape(-1), _f3(self.to_a3_deg).reshape(-1)
        d, s = _f3(self.delta), _f3(self.sigma)
        n = np.asarray(self.trials, dtype=np.int64)
        if fa.size < 1 or ta.size < 1 or np.any(np.diff(fa) <= 0) or np.any(np.diff(ta) <= 0):
            raise ValueError("from_a3_deg and to_a3_deg must be non-empty and strictly increasing")
        if d.shape != (fa.size, ta.size, 3) or s.shape != d.shape or n.shape != d.shape[:2]:
            raise ValueError(f"delta and sigma must be ({fa.size}, {ta.size}, 3) and trials ({fa.size}, {ta.size})")
        if not (np.all(np.isfinite(d)) and np.all(np.isfinite(s)) and np.all(s >= 0) and np.all(n >= 0)):
            raise ValueError("delta and sigma must be finite, sigma and trials non-negative")
        if self.from_direction not in DIRECTIONS or self.to_direction not in DIRECTIONS:
            raise ValueError(f"directions must be forward or backward, got {self.from_direction!r}, {self.to_direction!r}")
        if self.same_direction:
            if fa.shape != ta.shape or not np.allclose(fa, ta, atol=1e-9):
                raise ValueError("a table within one direction must have equal from/to axes (its diagonal is the steady cycle)")
            d = d.copy()
            s = s.copy()
            d[np.arange(fa.size), np.arange(fa.size)] = 0.0   # nothing changed: the steady cycle itself
            s[np.arange(fa.size), np.arange(fa.size)] = 0.0
        object.__setattr__(self, "from_direction", Direction(self.from_direction))
        object.__setattr__(self, "to_direction", Direction(self.to_direction))
        object.__setattr__(self, "from_a3_deg", readonly(fa))
        object.__setattr__(self, "to_a3_deg", readonly(ta))
        object.__setattr__(self, "delta", readonly(d))
        object.__setattr__(self, "sigma", readonly(s))
        object.__setattr__(self, "trials", readonly(n, dtype=np.int64))

    @property
    def same_direction(self) -> bool:
        return str(self.from_direction) == str(self.to_direction)

    def at(self, from_a3_deg: float, to_a3_deg: Any) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """``(delta (K, 3), sigma (K, 3))`` at one previous A3 and ``K`` new ones (module doc's rule)."""
        b = np.atleast_1d(np.asarray(to_a3_deg, dtype=float))
        a = np.full_like(b, float(from_a3_deg))
        return _simplex(self.from_a3_deg, self.to_a3_deg, self.delta, a, b), \
            _simplex(self.from_a3_deg, self.to_a3_deg, self.sigma, a, b)


def _cell(axis: NDArray[np.float64], x: NDArray[np.float64]) -> tuple[NDArray[np.int64], NDArray[np.float64]]:
    """Cell index and local coordinate in [0, 1] of ``x`` (clamped to the axis)."""
    if axis.size == 1:
        return np.zeros(x.shape, dtype=np.int64), np.zeros(x.shape)
    xc = np.clip(x, axis[0], axis[-1])
    i = np.clip(np.searchsorted(axis, xc, side="right") - 1, 0, axis.size - 2)
    u = (xc - axis[i]) / (axis[i + 1] - axis[i])
    return i.astype(np.int64), np.clip(u, 0.0, 1.0)


def _simplex(fa: NDArray[np.float64], ta: NDArray[np.float64], v: NDArray[np.float64],
             a: NDArray[np.float64], b: NDArray[np.float64]) -> NDArray[np.float64]:
    """Linear interpolation of ``v (n, m, C)`` on the grid's triangles split along the diagonal direction."""
    i, u = _cell(fa, a)
    j, w = _cell(ta, b)
    i1 = np.minimum(i + 1, fa.size - 1)
    j1 = np.minimum(j + 1, ta.size - 1)
    f00, f10, f01, f11 = v[i, j], v[i1, j], v[i, j1], v[i1, j1]
    u, w = u[:, None], w[:, None]
    lower = f00 + u * (f10 - f00) + w * (f11 - f10)     # u >= w: triangle (0,0) (1,0) (1,1)
    upper = f00 + w * (f01 - f00) + u * (f11 - f01)     # u <  w: triangle (0,0) (0,1) (1,1)
    return np.asarray(np.where(u >= w, lower, upper), dtype=float)


@dataclass(frozen=True)
class TransitionModel:
    """The transition tables of a library (module doc) and what they were measured with."""

    tables: tuple[TransitionTable, ...]
    blend_fraction: float | None = None
    continuous_mirror: bool = True
    provenance: Mapping[str, Any] = field(default_factory=lambda: MappingProxyType({}))

    def __post_init__(self) -> None:
        object.__setattr__(self, "tables", tuple(self.tables))
        object.__setattr__(self, "provenance", MappingProxyType(dict(self.provenance)))
        seen = set()
        for t in self.tables:
            key = (round(t.k1, 9), str(t.from_direction), str(t.to_direction))
            if key in seen:
                raise ValueError(f"two transition tables for k1={t.k1:g} {t.from_direction} -> {t.to_direction}")
            seen.add(key)

    def table(self, k1: float, from_direction: str, to_direction: str) -> TransitionTable | None:
        for t in self.tables:
            if abs(t.k1 - float(k1)) <= _K1_TOL and t.from_direction == from_direction and t.to_direction == to_direction:
                return t
        return None

    def excess(self, previous: Control | None, to_a3_deg: Any, k1: float,
               direction: str) -> tuple[NDArray[np.float64], NDArray[np.float64]] | None:
        """``(delta (K, 3), sigma (K, 3))`` of cycles at ``to_a3_deg`` after ``previous``; None: not modelled.

        ``previous`` ``None`` (the first cycle, or one after a cycle cut short), another ``k1``
        than the new cycle's, or a pair of directions without a table: None (a steady cycle).
        """
        if previous is None or abs(float(previous.k1) - float(k1)) > _K1_TOL:
            return None
        t = self.table(k1, previous.direction, direction)
        if t is None:
            return None
        return t.at(float(previous.a3_deg), to_a3_deg)


def _table_from_dict(src: str, i: int, d: Any) -> TransitionTable:
    where = f"transitions.tables[{i}]"
    if not isinstance(d, Mapping):
        raise InputError(src, f"{where} must be a mapping")
    need = ("k1", "from_direction", "to_direction", "from_a3_deg", "to_a3_deg", "delta", "sigma")
    missing = [k for k in need if k not in d]
    if missing:
        raise InputError(src, f"{where} lacks {', '.join(missing)}")
    try:
        fa = np.asarray(d["from_a3_deg"], dtype=float)
        ta = np.asarray(d["to_a3_deg"], dtype=float)
        delta = np.asarray(d["delta"], dtype=float)
        sigma = np.asarray(d["sigma"], dtype=float)
        trials = np.asarray(d.get("trials", np.ones(delta.shape[:2], dtype=int)), dtype=np.int64)
        return TransitionTable(k1=float(d["k1"]), from_direction=d["from_direction"], to_direction=d["to_direction"],
                               from_a3_deg=fa, to_a3_deg=ta, delta=delta, sigma=sigma, trials=trials)
    except (TypeError, ValueError) as exc:
        raise InputError(src, f"{where}: {exc}") from None


def model_from_dict(data: Any, source: str = "<library>") -> TransitionModel:
    """A :class:`TransitionModel` from a library's ``"transitions"`` block (InputError naming ``source``)."""
    if not isinstance(data, Mapping):
        raise InputError(source, "'transitions' must be a mapping")
    if data.get("format") != TRANSITIONS_FORMAT:
        raise InputError(source, f"'transitions.format' must be {TRANSITIONS_FORMAT!r}, got {data.get('format')!r}")
    if data.get("version") != TRANSITIONS_VERSION:
        raise InputError(source, f"'transitions.version' {data.get('version')!r} is not supported (this arcnav reads "
                         f"version {TRANSITIONS_VERSION})")
    tables = data.get("tables")
    if not isinstance(tables, Sequence) or isinstance(tables, (str, bytes)):
        raise InputError(source, "'transitions.tables' must be a list")
    bf = data.get("blend_fraction")
    if bf is not None and not (isinstance(bf, (int, float)) and 0.0 <= float(bf) <= 1.0):
        raise InputError(source, f"'transitions.blend_fraction' must be in [0, 1] or null, got {bf!r}")
    prov = data.get("provenance", {})
    if not isinstance(prov, Mapping):
        raise InputError(source, "'transitions.provenance' must be a mapping")
    try:
        return TransitionModel(tables=tuple(_table_from_dict(source, i, t) for i, t in enumerate(tables)),
                               blend_fraction=None if bf is None else float(bf),
                               continuous_mirror=bool(data.get("continuous_mirror", True)), provenance=dict(prov))
    except ValueError as exc:
        raise InputError(source, f"transitions: {exc}") from None


def _r(v: Any, nd: int) -> Any:
    return np.round(np.asarray(v, dtype=float), nd).tolist()


def model_to_dict(model: TransitionModel) -> dict[str, Any]:
    """The library file's ``"transitions"`` block (module doc)."""
    return {"format": TRANSITIONS_FORMAT, "version": TRANSITIONS_VERSION, "blend_fraction": model.blend_fraction,
            "continuous_mirror": bool(model.continuous_mirror), "provenance": dict(model.provenance),
            "tables": [{"k1": float(t.k1), "from_direction": str(t.from_direction), "to_direction": str(t.to_direction),
                        "from_a3_deg": _r(t.from_a3_deg, 6), "to_a3_deg": _r(t.to_a3_deg, 6),
                        "delta": _r(t.delta, 7), "sigma": _r(t.sigma, 7), "trials": np.asarray(t.trials).tolist()}
                       for t in model.tables]}


def transition_model(lib: Any) -> TransitionModel | None:
    """The library's transition model (its ``"transitions"`` block), None when it has none."""
    data = lib.extra.get(TRANSITIONS_KEY) if lib.extra else None
    if data is None:
        return None
    from arcnav.primitives.library import _thaw  # noqa: PLC0415  (the library's frozen sections back to plain values)

    return model_from_dict(_thaw(data), source=str(lib.provenance.get("file", "") or "library"))


def with_transitions(lib: Any, model: TransitionModel | None) -> Any:
    """``lib`` with ``model`` as its ``"transitions"`` block (None: without one)."""
    import dataclasses  # noqa: PLC0415

    extra = {k: v for k, v in dict(lib.extra).items() if k != TRANSITIONS_KEY}
    if model is not None:
        extra[TRANSITIONS_KEY] = model_to_dict(model)
    return dataclasses.replace(lib, extra=extra)


def transition_displacement(lib: Any, model: TransitionModel | None, previous: Control | None, control: Control,
                            fraction: float = 1.0) -> tuple[NDArray[np.float64], NDArray[np.float64] | None]:
    """``(displacement (3,), excess sigma (3,) or None)`` of a cycle of ``control`` after ``previous``.

    The library's steady displacement (or the pose after ``fraction`` of the cycle) composed with
    ``fraction x`` the interpolated excess (module doc); no model or no table: the steady one.
    """
    a3, k1, direction = float(control[0]), float(control[1]), str(control[2])
    d = pose_after(lib, a3, k1, direction, fraction)
    ex = None if model is None else model.excess(previous, np.array([a3]), k1, direction)
    if ex is None:
        return d, None
    f = float(min(max(fraction, 0.0), 1.0))
    out = se2.compose(d, f * ex[0][0])
    out[2] = se2.wrap_angle(out[2])
    return out, f * ex[1][0]


def transition_ends(lib: Any, model: TransitionModel | None, previous: Control | None, a3_deg: Any, k1: float,
                    direction: str) -> NDArray[np.float64]:
    """Whole-cycle displacements ``(K, 3)`` of cycles at ``a3_deg`` after ``previous`` (batched)."""
    a = np.atleast_1d(np.asarray(a3_deg, dtype=float))
    d = np.asarray(displacement_table(lib, k1, direction).at(a), dtype=float)
    ex = None if model is None else model.excess(previous, a, k1, direction)
    if ex is None:
        return d
    out = se2.compose(d, ex[0])
    out[..., 2] = se2.wrap_angle(out[..., 2])
    return np.asarray(out)

