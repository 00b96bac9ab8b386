"""A3 interpolation between library entries: the plan format's linear rule, in one place.

A cycle at a continuous ``a3_deg`` between two library entries ``lo`` and
``hi`` of the same ``k1`` and direction (``t = (a3 - lo.a3) / (hi.a3 -
lo.a3)``) has the displacement ``(1 - t) lo + t hi`` (heading wrapped) and
the pose track blended the same way, sample by sample, after resampling both
tracks to a common length (``../shared/docs/formats.md``). An ``a3_deg`` on
an entry (within 1e-6 deg) is that entry. Everything that needs the motion of
a continuous-A3 cycle calls this module: plan steps and their verification,
the planner's goal shots and smoothing, the executor's correction and pose
estimate, the robots.

* :func:`neighbours` -- the two entries around an ``a3_deg`` and ``t``;
* :func:`displacement` -- one cycle's displacement (and the nearest entry);
* :class:`DisplacementTable` -- the entries of one ``k1`` and direction as
  arrays: :meth:`DisplacementTable.at` is the same rule for many A3 values
  at once (``np.interp`` per component; equal to :func:`displacement` to
  rounding, and exactly the table value on an entry);
* :func:`cycle_track` -- the body pose over the cycle (start frame);
* :func:`pose_after` -- the pose after a fraction of the cycle (linear in the
  phase between the track's samples, heading unwrapped);
* :func:`resample_track` -- a pose track resampled by index fraction;
* :class:`LibraryIndex` -- a library with these look-ups memoised (one per
  planning context, or per robot).

Raises ``ValueError`` for an A3 outside the library's range or a
``(k1, direction)`` it does not have.
"""
from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, TypeVar

import numpy as np
from numpy.typing import NDArray

from arcnav import se2
from arcnav.arrays import readonly

if TYPE_CHECKING:
    from arcnav.primitives.library import Primitive, PrimitiveLibrary

__all__ = [
    "A3_EXACT_TOL_DEG",
    "DisplacementTable",
    "LibraryIndex",
    "MIN_POSES_PER_CYCLE",
    "cycle_track",
    "displacement",
    "displacement_table",
    "neighbours",
    "pose_after",
    "resample_track",
]

A3_EXACT_TOL_DEG = 1e-6  # an a3_deg this close to a library entry is that entry
MIN_POSES_PER_CYCLE = 8  # path samples per cycle required by the plan format (tracks have >= 9 incl. both ends)

T = TypeVar("T")


def resample_track(track: NDArray[np.float64], n: int) -> NDArray[np.float64]:
    """A pose track ``(M, 3)`` resampled to ``n`` poses by index fraction (heading unwrapped, not rewrapped)."""
    t = np.asarray(track, dtype=float)
    u_old = np.linspace(0.0, 1.0, t.shape[0])
    u_new = np.linspace(0.0, 1.0, n)
    th = np.unwrap(t[:, 2])
    return np.stack([np.interp(u_new, u_old, t[:, 0]), np.interp(u_new, u_old, t[:, 1]),
                     np.interp(u_new, u_old, th)], axis=-1)


@dataclass(frozen=True)
class DisplacementTable:
    """The entries of one ``k1`` and direction: ``a3_deg (n,)`` ascending and displacements ``disp (n, 3)``."""

    a3_deg: NDArray[np.float64]
    disp: NDArray[np.float64]

    @classmethod
    def of(cls, entries: Sequence[Primitive]) -> DisplacementTable:
        if not entries:
            raise ValueError("no library entries to interpolate")
        return cls(readonly([p.a3_deg for p in entries]),
                   readonly(np.array([p.displacement for p in entries]).reshape(-1, 3)))

    def at(self, a3_deg: Any) -> NDArray[np.float64]:
        """Displacements ``(..., 3)`` at ``a3_deg (...)`` by the linear rule (clamped to the table's range)."""
        a = np.asarray(a3_deg, dtype=float)
        return np.stack([np.interp(a, self.a3_deg, self.disp[:, j]) for j in range(3)], axis=-1)


class LibraryIndex:
    """A :class:`~arcnav.primitives.library.PrimitiveLibrary` with its look-ups memoised.

    ``select(k1, direction)``, the entries' A3 values and
    :class:`DisplacementTable` per ``(k1, direction)``, and the results of
    :func:`displacement` / :func:`cycle_track` per control (read-only). Build
    one per planning context (``lib`` is the library itself).
    """

    _MEMO_MAX = 8192  # continuous A3 values are unbounded: start over past this many

    def __init__(self, lib: PrimitiveLibrary) -> None:
        self.lib = lib
        self._sel: dict[tuple[float | None, str | None], tuple[Primitive, ...]] = {}
        self._a3: dict[tuple[float | None, str | None], NDArray[np.float64]] = {}
        self._tables: dict[tuple[float, str], DisplacementTable] = {}
        self._memo: dict[tuple[Any, ...], Any] = {}

    def memo(self, key: tuple[Any, ...], make: Callable[[], T]) -> T:
        """``make()`` once per ``key`` (the caller returns read-only values only)."""
        hit = self._memo.get(key)
        if hit is None:
            if len(self._memo) >= self._MEMO_MAX:
                self._memo.clear()
            hit = make()
            self._memo[key] = hit
        return hit

    def select(self, k1: float | None = None, direction: str | None = None) -> tuple[Primitive, ...]:
        key = (None if k1 is None else round(float(k1), 9), direction)
        hit = self._sel.get(key)
        if hit is None:
            hit = self.lib.select(k1, direction)
            self._sel[key] = hit
            self._a3[key] = np.array([p.a3_deg for p in hit])
        return hit

    def a3_values(self, k1: float, direction: str) -> NDArray[np.float64]:
        self.select(k1, direction)
        return self._a3[(round(float(k1), 9), direction)]

    def table(self, k1: float, direction: str) -> DisplacementTable:
        """The :class:`DisplacementTable` of ``(k1, direction)`` (``ValueError`` when the library has none)."""
        key = (round(float(k1), 9), str(direction))
        tab = self._tables.get(key)
        if tab is None:
            sel = self.select(k1, direction)
            if not sel:
                raise ValueError(f"no primitives with k1={k1} direction={direction}")
            tab = self._tables[key] = DisplacementTable.of(sel)
        return tab



def _select(lib: PrimitiveLibrary | LibraryIndex, k1: float, direction: str) -> tuple[tuple[Primitive, ...], NDArray[np.float64]]:
    sel = lib.select(k1, direction)
    if not sel:
        raise ValueError(f"no primitives with k1={k1} direction={direction}")
    a3s = lib.a3_values(k1, direction) if isinstance(lib, LibraryIndex) else np.array([p.a3_deg for p in sel])
    return sel, a3s


def displacement_table(lib: PrimitiveLibrary | LibraryIndex, k1: float, direction: str) -> DisplacementTable:
    """The :class:`DisplacementTable` of ``(k1, direction)`` (memoised by a :class:`LibraryIndex`)."""
    if isinstance(lib, LibraryIndex):
        return lib.table(k1, direction)
    return DisplacementTable.of(_select(lib, k1, direction)[0])


def neighbours(lib: PrimitiveLibrary | LibraryIndex, a3_deg: float, k1: float,
               direction: str) -> tuple[Primitive, Primitive, float]:
    """The entries ``lo``, ``hi`` around ``a3_deg`` and ``t`` in [0, 1] (``lo is hi`` for a one-entry table)."""
    sel, a3s = _select(lib, k1, direction)
    if a3_deg < a3s[0] - 1e-9 or a3_deg > a3s[-1] + 1e-9:
        raise ValueError(f"a3_deg={a3_deg} outside [{a3s[0]}, {a3s[-1]}]")
    if len(sel) == 1:
        return sel[0], sel[0], 0.0
    j = int(np.clip(np.searchsorted(a3s, a3_deg), 1, len(sel) - 1))
    lo, hi = sel[j - 1], sel[j]
    t = float((a3_deg - lo.a3_deg) / (hi.a3_deg - lo.a3_deg))
    return lo, hi, min(max(t, 0.0), 1.0)


def _frozen(res: tuple[NDArray[np.float64], Primitive]) -> tuple[NDArray[np.float64], Primitive]:
    return readonly(res[0]), res[1]


def displacement(lib: PrimitiveLibrary | LibraryIndex, a3_deg: float, k1: float,
                 direction: str) -> tuple[NDArray[np.float64], Primitive]:
    """One cycle's displacement ``[dx_m, dy_m, dtheta_rad]`` at a (possibly continuous) A3, and the nearest entry.

    Read-only and computed once per key when ``lib`` is a :class:`LibraryIndex`.
    """
    if isinstance(lib, LibraryIndex):
        return lib.memo(("disp", round(float(a3_deg), 9), round(float(k1), 9), direction),
                        lambda: _frozen(_displacement(lib, a3_deg, k1, direction)))
    return _displacement(lib, a3_deg, k1, direction)


def _displacement(lib: PrimitiveLibrary | LibraryIndex, a3_deg: float, k1: float,
                  direction: str) -> tuple[NDArray[np.float64], Primitive]:
    lo, hi, t = neighbours(lib, a3_deg, k1, direction)
    nearest = lo if t <= 0.5 else hi
    for p in (lo, hi):
        if abs(p.a3_deg - a3_deg) < A3_EXACT_TOL_DEG:
            return p.displacement, p
    d = (1.0 - t) * lo.displacement + t * hi.displacement
    d[2] = se2.wrap_angle(d[2])
    return d, nearest


def cycle_track(lib: PrimitiveLibrary | LibraryIndex, a3_deg: float, k1: float, direction: str,
                n_min: int = MIN_POSES_PER_CYCLE + 1) -> tuple[NDArray[np.float64], Primitive]:
    """Body poses ``(M, 3)`` over one cycle in its start frame, and the nearest library entry.

    For an ``a3_deg`` that is a library entry, that entry's poses (resampled
    to at least ``n_min`` when it has fewer); otherwise the linear blend of the
    two neighbouring entries' tracks. First pose ``[0, 0, 0]``, last pose
    exactly :func:`displacement`; angles wrapped. With a :class:`LibraryIndex`
    the result is computed once per ``(a3_deg, k1, direction, n_min)`` and the
    track is read-only.
    """
    if isinstance(lib, LibraryIndex):
        return lib.memo(("track", round(float(a3_deg), 9), round(float(k1), 9), direction, int(n_min)),
                        lambda: _frozen(_cycle_track(lib, a3_deg, k1, direction, n_min)))
    return _cycle_track(lib, a3_deg, k1, direction, n_min)


def _cycle_track(lib: PrimitiveLibrary | LibraryIndex, a3_deg: float, k1: float, direction: str,
                 n_min: int) -> tuple[NDArray[np.float64], Primitive]:
    lo, hi, t = neighbours(lib, a3_deg, k1, direction)
    nearest = lo if t <= 0.5 else hi
    exact = [p for p in (lo, hi) if abs(p.a3_deg - a3_deg) < A3_EXACT_TOL_DEG]
    if exact:
        p = exact[0]
        track = np.array(p.poses, dtype=float)
        if track.shape[0] < n_min:
            track = resample_track(track, n_min)
        track[0] = 0.0
        track[-1] = p.displacement
        track[:, 2] = se2.wrap_angle(track[:, 2])
        return track, p
    n = max(n_min, lo.poses.shape[0], hi.poses.shape[0])
    a = resample_track(lo.poses, n)
    b = resample_track(hi.poses, n)
    track = (1.0 - t) * a + t * b
    track[0] = 0.0
    track[-1] = (1.0 - t) * lo.displacement + t * hi.displacement
    track[:, 2] = se2.wrap_angle(track[:, 2])
    return track, nearest


def pose_after(lib: PrimitiveLibrary | LibraryIndex, a3_deg: float, k1: float, direction: str,
               fraction: float) -> NDArray[np.float64]:
    """The pose ``(3,)`` after ``fraction`` (clipped to [0, 1]) of one cycle, in its start frame.

    A whole cycle is :func:`displacement`; a part of one is the pose track
    (:func:`cycle_track`) at that fraction, linear in the phase between its
    samples with the heading unwrapped, then wrapped.
    """
    f = float(min(max(fraction, 0.0), 1.0))
    if f >= 1.0 - 1e-12:
        d, _ = displacement(lib, a3_deg, k1, direction)
        return np.array(d, dtype=float)
    if f <= 0.0:
        return np.zeros(3)
    track, _ = cycle_track(lib, a3_deg, k1, direction)
    t = resample_track(track, track.shape[0])  # heading unwrapped
    u = np.linspace(0.0, 1.0, t.shape[0])
    out = np.array([np.interp(f, u, t[:, j]) for j in range(3)])
    out[2] = se2.wrap_angle(out[2])
    return out
