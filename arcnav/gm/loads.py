"""Normal loads of the stance feet: the load models of the Coulomb force balance.

The force balance (:mod:`arcnav.gm.forces`) needs each stance foot's share of
the weight. Three models, chosen by ``Gait.normal_load``:

``equal``
    Every stance foot carries the same load (``../shared/docs/gm-model.md``
    sec. 4, *assumed*). The model the first libraries were built with.

``static``
    The loads the statics of the body gives in its current shape. The body is
    rigid in roll and pitch (its joints are yaw joints; a robot's pitch joints
    are servo-held), the feet stand on flat ground, and the weight acts at the
    centre of mass of the segments (at their centres) and the legs (at the
    midpoint of hip and foot, swing legs included). Vertical force and the two
    horizontal moments give three equations; with more than three feet on the
    ground they do not determine the loads. The rule that does is a
    **compliant foundation**: every foot has the same vertical stiffness ``k``
    (identical legs, each held up by an identical position-servoed stepping
    joint), the body is a rigid plate that sinks by ``z`` and tilts by
    ``(t_x, t_y)`` until the loads balance weight and moments, and a foot's
    load is ``k`` times its penetration ``z + t_x x + t_y y - h`` where ``h`` is
    the foot's height above the ground with the body level: 0 in stance, the
    step-lift height in swing. A foot whose penetration would be negative
    would pull: it is off the ground and carries nothing (a stance foot so
    unloaded is *lifted*; a swing foot low enough to be reached, near
    touch-down or lift-off, is *caught*). Equivalently the loads minimise the
    potential energy ``sum N^2 / (2 k) + h N`` subject to statics and
    ``N >= 0``. With stance feet only (``h = 0``) the stiffness drops out and
    the rule is the minimum-norm non-negative solution; in the rigid limit
    (``k`` infinite) swing feet only catch a body whose centre of mass is not
    over its stance feet's support polygon (``tipping``). The plate is found by
    a semi-smooth Newton method on the convex dual
    ``k/2 sum max(0, pen)^2 - W z``, batched over all instants. Horizontal
    friction forces act in the ground plane, so in the quasi-static balance of
    a rigid body they add no moment about horizontal axes: the loads do not
    depend on the motion (compliance that couples friction into the legs'
    vertical deflection is not modelled; docs/gm-analysis.md).

``table``
    Loads read from a file per phase and foot (for example measured on a
    physics plant or a force plate); see :class:`LoadTable`.

Every model is invariant to the world pose (positions are taken relative to
the centre of mass) and mirror-equivariant, so the half-cycle symmetry and the
CW/CCW mirror of the gaits survive any of them.
"""
from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from arcnav.errors import InputError
from arcnav.gm.forces import solve_sym3

if TYPE_CHECKING:  # pragma: no cover
    from arcnav.gm.chain import Kinematics
    from arcnav.gm.robot import Gait, Robot

__all__ = [
    "LOAD_MODELS",
    "GRAVITY_M_S2",
    "StaticLoads",
    "LoadTable",
    "mass_points",
    "centre_of_mass",
    "static_loads",
    "load_shares",
    "describe_load_model",
]

LOAD_MODELS = ("equal", "static", "table")
GRAVITY_M_S2 = 9.80665

_MAX_ITERS = 60
_RIGID_SINK = 1e-8
_LM = 1e-6                     # Levenberg-Marquardt term of the plate Newton step (positions are O(1))


def _ro(a: NDArray) -> NDArray:
    a = np.array(a, copy=True)
    a.setflags(write=False)
    return a


@dataclass(frozen=True)
class StaticLoads:
    """Static normal loads at ``K`` instants of ``F`` feet (newtons, metres).

    ``loads_n (K, F)``: the normal load of every foot (0 for feet off the
    ground); rows sum to ``weight_n``. ``loaded (K, F)``: feet carrying load.
    ``lifted (K, F)``: stance feet the statics lifts (they would pull).
    ``caught (K, F)``: swing feet carrying load (the body tipped onto them, or
    with compliant feet, a swing foot low enough to touch). ``tipping (K,)``:
    the centre of mass is outside (or on the edge of) the stance feet's
    support polygon. ``resting (K,)``: it is outside the polygon of every foot
    that can touch: the body rests on the polygon's nearest edge and the
    moments are not balanced (the quasi-static model has nothing else to hold
    it). ``com (K, 2)``: the centre of mass in the frame of the feet.
    ``iterations``: Newton iterations of the slowest instant.
    """

    loads_n: NDArray[np.float64]
    loaded: NDArray[np.bool_]
    lifted: NDArray[np.bool_]
    caught: NDArray[np.bool_]
    tipping: NDArray[np.bool_]
    resting: NDArray[np.bool_]
    com: NDArray[np.float64]
    weight_n: float
    iterations: int

    def __post_init__(self) -> None:
        for name in ("loads_n", "loaded", "lifted", "caught", "tipping", "resting", "com"):
            object.__setattr__(self, name, _ro(getattr(self, name)))

    @property
    def shares(self) -> NDArray[np.float64]:
        """``loads_n / weight_n``: each foot's share of the weight, ``(K, F)``."""
        return self.loads_n / self.weight_n


# -- mass distribution ------------------------------------------------------------------------

def mass_points(robot: Robot, kin: Kinematics) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Point masses of the body in the frame of ``kin``: positions ``(K, P, 2)`` and masses ``(P,)`` (kg).

    ``P = N + 2N``: every segment's share of the body mass at its centre, then
    every leg's (left, right per segment) at the midpoint of its hip and foot.
    """
    n = robot.n_segments
    K = kin.seg_centers.shape[0]
    m_leg = robot.mass_kg * robot.leg_mass_fraction / (2 * n)
    m_seg = robot.mass_kg * (1.0 - robot.leg_mass_fraction) / n
    legs = 0.5 * (kin.hips + kin.feet).reshape(K, 2 * n, 2)
    pts = np.concatenate([kin.seg_centers, legs], axis=1)
    masses = np.concatenate([np.full(n, m_seg), np.full(2 * n, m_leg)])
    return pts, masses


def centre_of_mass(robot: Robot, kin: Kinematics) -> NDArray[np.float64]:
    """Horizontal position of the centre of mass ``(K, 2)`` in the frame of ``kin``."""
    pts, m = mass_points(robot, kin)
    return np.einsum("kpi,p->ki", pts, m) / m.sum()


# -- the static rule ---------------------------------------------------------------------------

def _hess(a1: NDArray, a2: NDArray, act: NDArray) -> tuple[NDArray, ...]:
    """Entries ``(00, 01, 11, 02, 12, 22)`` of ``sum_active a a^T`` for ``a = (1, a1, a2)``; ``(F, K)`` inputs."""
    w = act.astype(float)
    return (w.sum(0), (w * a1).sum(0), (w * a1 * a1).sum(0), (w * a2).sum(0), (w * a1 * a2).sum(0),
            (w * a2 * a2).sum(0))


def _pen(a1: NDArray, a2: NDArray, h: NDArray, q: NDArray) -> NDArray:
    """Penetration of every foot under the plate ``q = (sink, tilt x, tilt y)``, ``(F, K)``."""
    return q[0] + q[1] * a1 + q[2] * a2 - h


def _dual(a1: NDArray, a2: NDArray, h: NDArray, cand: NDArray, q: NDArray, delta: NDArray) -> NDArray:
    """``1/2 sum max(0, pen)^2 - delta sink`` over the candidate feet, ``(K,)`` (convex in ``q``)."""
    pen = _pen(a1, a2, h, q)
    pos = np.where(cand & (pen > 0), pen, 0.0)
    return 0.5 * (pos * pos).sum(0) - delta * q[0]


def _exact_step(pen: NDArray, a1: NDArray, a2: NDArray, cand: NDArray, step: NDArray, delta: NDArray) -> NDArray:
    """Exact line search of the dual along ``step``: the minimiser ``t >= 0`` of a convex piecewise quadratic, ``(K,)``.

    ``phi'(t) = sum_f max(0, pen_f + t dpen_f) dpen_f - delta step_0`` is
    piecewise linear and non-decreasing; its root lies between two of the
    breakpoints ``t_f = -pen_f / dpen_f``, where it is found exactly.
    """
    dp = step[0] + step[1] * a1 + step[2] * a2                         # (F, K)
    dp = np.where(cand, dp, 0.0)
    pen = np.where(cand, pen, -np.inf)

    def slope(t: NDArray) -> NDArray:                                   # phi'(t) at t (T, K)
        x = pen[None] + t[:, None] * dp[None]
        return (np.where(x > 0, x, 0.0) * dp[None]).sum(1) - delta * step[0]

    with np.errstate(divide="ignore", invalid="ignore"):
        tb = np.where(dp != 0, -pen / dp, np.inf)
    tb = np.where(np.isfinite(tb) & (tb > 0), tb, np.inf)
    tb = np.sort(np.concatenate([np.zeros((1,) + tb.shape[1:]), tb]), axis=0)      # (F+1, K): 0 and the breakpoints
    tbf = np.where(np.isfinite(tb), tb, 0.0)
    d = slope(tbf)                                                      # (F+1, K), non-decreasing where finite
    d = np.where(np.isfinite(tb), d, np.inf)
    # the last breakpoint with a negative slope: the root lies in the interval after it, where phi' is linear
    n = tb.shape[0]
    neg = d < 0
    j = (neg * np.arange(n)[:, None]).max(0)
    cols = np.arange(tb.shape[1])
    t0, d0 = tbf[j, cols], d[j, cols]
    t1 = np.where(j + 1 < n, tb[np.minimum(j + 1, n - 1), cols], np.inf)
    t1 = np.where(j + 1 < n, t1, np.inf)
    tm = np.where(np.isfinite(t1), 0.5 * (t0 + t1), t0 + 1.0)
    x = pen + tm * dp
    curv = (np.where(x > 0, 1.0, 0.0) * dp * dp).sum(0)                 # slope of phi' on the interval
    with np.errstate(divide="ignore", invalid="ignore"):
        t = t0 - d0 / curv
    t = np.where(curv > 0, np.minimum(t, t1), np.where(np.isfinite(t1), t1, 1.0))
    return np.where(d[0] < 0, t, 0.0)


def _angular_gap(dx: NDArray, dy: NDArray, s: NDArray) -> NDArray:
    """Largest angle between consecutive feet of ``s`` around the centre of mass, ``(K,)`` (``(K, F)`` inputs).

    The centre of mass is strictly inside the feet's convex hull iff it is below pi.
    """
    with np.errstate(invalid="ignore"):
        ang = np.sort(np.where(s, np.arctan2(dy, dx), np.inf), axis=1)
        n = s.sum(1)
        F = s.shape[1]
        gaps = np.where(np.arange(F - 1)[None] < (n - 1)[:, None], np.diff(ang, axis=1), -np.inf)
    last = np.take_along_axis(ang, np.maximum(n - 1, 0)[:, None], axis=1)[:, 0]
    wrap = np.where(n > 0, ang[:, 0] + 2 * np.pi - last, 2 * np.pi)
    return np.maximum(wrap, gaps.max(axis=1, initial=-np.inf))


def _edge_loads(dx: NDArray, dy: NDArray, s: NDArray) -> NDArray:
    """Unit loads of a body resting on the support polygon's edge (or corner) nearest the centre of mass.

    Over all pairs of feet of ``s``, the point of their segment nearest the
    centre of mass; the nearest such point splits the load between the pair
    by the lever rule. ``(K, F)`` inputs (foot minus centre of mass).
    """
    K, F = s.shape
    i, j = np.triu_indices(F, k=0)                                      # pairs, including i == j (corners)
    ax, ay, bx, by = dx[:, i], dy[:, i], dx[:, j], dy[:, j]
    ex, ey = bx - ax, by - ay
    L2 = ex * ex + ey * ey
    t = np.clip(np.where(L2 > 0, -(ax * ex + ay * ey) / np.where(L2 > 0, L2, 1.0), 0.0), 0.0, 1.0)
    qx, qy = ax + t * ex, ay + t * ey
    d2 = np.where(s[:, i] & s[:, j], qx * qx + qy * qy, np.inf)
    best = np.argmin(d2, axis=1)
    rows = np.arange(K)
    tb = t[rows, best]
    out = np.zeros((K, F))
    np.add.at(out, (rows, i[best]), 1.0 - tb)
    np.add.at(out, (rows, j[best]), tb)
    return out


def _plate(a1: NDArray, a2: NDArray, h: NDArray, cand: NDArray, start: NDArray, sinks: list[float],
           tol: float) -> tuple[NDArray, int]:
    """Plates ``q (3, K)`` minimising the dual at the last of ``sinks`` (continuation), and the iterations.

    Semi-smooth Newton on the convex piecewise-quadratic dual, the Hessian of
    the feet in contact plus a small Levenberg-Marquardt term (it keeps the
    step finite while fewer than three feet touch), and an exact line search.
    Only instants not yet converged are iterated (their arithmetic does not
    depend on the batch). ``start (F, K)``: the feet whose Hessian gives the
    first step.
    """
    k = a1.shape[1]
    delta = np.full(k, sinks[0])
    e0 = np.zeros((3, k))
    e0[0] = delta
    q = solve_sym3(_hess(a1, a2, start), e0, reg=1e-12)
    iters = 0
    for sink in sinks:
        delta = np.full(k, sink)
        for _ in range(_MAX_ITERS):
            pen = _pen(a1, a2, h, q)
            pos = np.where(cand & (pen > 0), pen, 0.0)
            g = np.stack([pos.sum(0) - delta, (pos * a1).sum(0), (pos * a2).sum(0)])
            todo = np.abs(g).max(axis=0) > tol * delta
            if not todo.any():
                break
            iters += 1
            idx = np.flatnonzero(todo)
            sa1, sa2, sc = a1[:, idx], a2[:, idx], cand[:, idx]
            act = sc & (pen[:, idx] > 0)
            hs = _hess(sa1, sa2, act)
            hs = (hs[0] + _LM, hs[1], hs[2] + _LM, hs[3], hs[4], hs[5] + _LM)
            step = -solve_sym3(hs, g[:, idx], reg=0.0)
            # the full step stays on the current quadratic piece (no foot touches down or lifts) and three
            # or more feet carry load (the step is then Newton's, not a damped step along a flat direction)
            pi = pen[:, idx]
            after = pi + step[0] + step[1] * sa1 + step[2] * sa2
            same = np.all(~sc | ((after > 0) == (pi > 0)), axis=0) & (act.sum(0) >= 3)
            t = np.ones(len(idx))
            hard = ~same
            if hard.any():
                t[hard] = _exact_step(pi[:, hard], sa1[:, hard], sa2[:, hard], sc[:, hard], step[:, hard], delta[idx][hard])
            q[:, idx] = q[:, idx] + t * step
    # polish: on the converged piece (the feet in contact) the plate solves a linear system exactly; solving it
    # directly leaves rounding error only, so mirrored bodies get mirrored loads to ~1e-15, not to the tolerance
    pen = _pen(a1, a2, h, q)
    act = cand & (pen > 0)
    hh = np.where(act, h, 0.0)
    rhs = np.stack([delta + hh.sum(0), (hh * a1).sum(0), (hh * a2).sum(0)])
    qp = solve_sym3(_hess(a1, a2, act), rhs, reg=1e-15)
    pp = _pen(a1, a2, h, qp)
    keep = (act.sum(0) >= 3) & np.all(~cand | ((pp > 0) == act), axis=0) & np.all(np.isfinite(qp), axis=0)
    q = np.where(keep, qp, q)
    return q, iters


def static_loads(feet: NDArray[np.float64], stance: NDArray[np.bool_], com: NDArray[np.float64],
                 weight_n: float = 1.0, heights: NDArray[np.float64] | None = None,
                 foot_stiffness_n_per_m: float | None = None, tol: float = 1e-9) -> StaticLoads:
    """Normal loads by the compliant-foundation rule (see the module doc), for ``K`` instants at once.

    The body is a rigid plate over feet of equal stiffness ``k``: it sinks by
    ``z`` and tilts by ``(t_x, t_y)`` until the loads
    ``N_f = k max(0, z + t_x x_f + t_y y_f - h_f)`` balance the weight and its
    moments (``h_f``: the foot's height above the ground with the body level,
    0 for stance feet). Equivalently the loads minimise the potential energy
    ``sum_f N_f^2 / (2 k) + h_f N_f`` under statics and ``N >= 0``; the plate
    is the minimiser of the convex dual ``k/2 sum max(0, pen_f)^2 - W z``
    (semi-smooth Newton, batched). In the rigid limit (``k`` infinite) a body
    whose centre of mass is over its stance feet's support polygon stands on
    them with the minimum-norm non-negative loads, and one that is not tips
    until the lowest swing feet catch it (``sum h_f N_f`` least).

    Parameters
    ----------
    feet : (K, F, 2)
        Horizontal foot positions (m), any frame.
    stance : (K, F) bool
        Feet the gait puts down.
    com : (K, 2)
        Horizontal position of the centre of mass in the same frame.
    weight_n : float
        The body's weight (N); the loads sum to it.
    heights : (K, F), optional
        Height of every foot above the ground with the body level (m; 0 in
        stance). Given, swing feet can catch a body that would tip; omitted,
        only stance feet carry load and a tipping body rests on the nearest
        edge of their support polygon (``resting``).
    foot_stiffness_n_per_m : float, optional
        Each foot's vertical stiffness. ``None``: the rigid limit.
    tol : float
        Convergence tolerance on the force and moment residual, relative to the weight.

    Returns
    -------
    StaticLoads
    """
    feet = np.asarray(feet, dtype=float)
    s = np.asarray(stance, dtype=bool)
    com = np.asarray(com, dtype=float)
    K, F = s.shape
    W = float(weight_n)
    if K == 0:
        z = np.zeros((0, F))
        zb = z.astype(bool)
        return StaticLoads(z, zb, zb, zb, np.zeros(0, bool), np.zeros(0, bool), np.zeros((0, 2)), W, 0)
    if np.any(s.sum(1) == 0):
        raise ValueError("no foot in stance at some instant: the normal loads are undefined")
    d = feet - com[:, None, :]
    dx, dy = d[..., 0], d[..., 1]
    h = np.zeros((K, F)) if heights is None else np.where(s, 0.0, np.asarray(heights, dtype=float))
    cand = s if heights is None else np.ones((K, F), bool)
    # length scale: rms distance of the stance feet from the centre of mass (invariant to the world pose)
    L = np.sqrt(np.where(s, dx * dx + dy * dy, 0.0).sum(1) / s.sum(1))
    L = np.where(L > 0, L, 1.0)
    tip = _angular_gap(dx, dy, s) >= np.pi - 1e-12                      # the stance feet alone cannot hold it
    rest = _angular_gap(dx, dy, cand) >= np.pi - 1e-12                  # nothing can: rests on an edge
    a1 = (dx / L[:, None]).T
    a2 = (dy / L[:, None]).T
    shares = np.zeros((K, F))
    iters = 0
    groups = []
    if foot_stiffness_n_per_m is not None:
        groups.append((~rest, cand, [W / foot_stiffness_n_per_m], False))
    else:
        # rigid limit: over the stance polygon only stance feet touch (the sink scale drops out); a tipping
        # body is caught by swing feet, with a sink of 1e-8 body scales (nanometres: the loads agree with
        # 1e-9 to 2e-8 of the weight; smaller sinks reach the floating-point floor)
        groups.append((~tip, s, [1.0], False))
        if heights is not None:
            groups.append((tip & ~rest, cand, [_RIGID_SINK * float(np.median(L))], True))
    for sel, cset, sinks, rigid_limit in groups:
        if not sel.any():
            continue
        cs = cset[sel].T
        sa1, sa2 = np.where(cs, a1[:, sel], 0.0), np.where(cs, a2[:, sel], 0.0)
        q, it = _plate(sa1, sa2, h[sel].T, cs, s[sel].T, sinks, tol)
        iters += it
        pen = _pen(sa1, sa2, h[sel].T, q)
        pos = np.where(cs & (pen > 0), pen, 0.0)
        if rigid_limit:
            # rigid limit of a tipping body: the plate rests on the contact set C and the loads are the limit of
            # the order-sink penetrations, the minimum-norm statics on C; computed directly, since the tiny sink
            # leaves the penetrations with a relative rounding error of ~1e-9
            act = pos > 0
            lam = solve_sym3(_hess(sa1, sa2, act), np.stack([np.ones(act.shape[1]), np.zeros(act.shape[1]),
                                                              np.zeros(act.shape[1])]), reg=1e-15)
            mn = np.where(act, lam[0] + lam[1] * sa1 + lam[2] * sa2, 0.0)
            good = (act.sum(0) >= 3) & np.all(~act | (mn > 0), axis=0) & np.all(np.isfinite(mn), axis=0)
            pos = np.where(good, mn, pos)
        shares[sel] = (pos / pos.sum(0)).T                              # exact weight (the residual is below tol)
    if rest.any():
        shares[rest] = _edge_loads(dx[rest], dy[rest], cand[rest])
    loaded = shares > 0
    return StaticLoads(loads_n=shares * W, loaded=loaded, lifted=s & ~loaded, caught=~s & loaded, tipping=tip,
                       resting=rest, com=com, weight_n=W, iterations=iters)


# -- tables of measured loads -------------------------------------------------------------------

@dataclass(frozen=True)
class LoadTable:
    """Normal loads read from a file: per gait phase, each foot's load (any unit: only shares matter).

    ``phases_rad (P,)`` increasing in ``[0, 2 pi)``, body-wave phase (the
    gait's ``phi`` before the cycle start is added, so one table serves
    forward, backward and both mirror gaits of the case it was measured on);
    ``loads (P, F)`` with feet ordered ``L0, R0, L1, R1, ...`` (segment ``j``
    from the head, left then right). Between rows the loads are interpolated
    linearly (periodically). A foot the kinematics has in swing carries nothing
    whatever the table says; a stance foot with zero load is lifted. ``source``
    names the file (it is recorded in the library's provenance).
    """

    phases_rad: NDArray[np.float64]
    loads: NDArray[np.float64]
    source: str = ""

    def __post_init__(self) -> None:
        ph = np.asarray(self.phases_rad, dtype=float)
        ld = np.asarray(self.loads, dtype=float)
        if ph.ndim != 1 or ld.ndim != 2 or ld.shape[0] != ph.shape[0] or ph.size < 1:
            raise ValueError("a load table needs phases (P,) and loads (P, F)")
        if not (np.all(np.isfinite(ph)) and np.all(np.isfinite(ld))):
            raise ValueError("load table values must be finite")
        if np.any(ld < 0):
            raise ValueError("load table loads must be non-negative")
        if np.any(np.diff(ph) <= 0) or ph[0] < 0 or ph[-1] >= 2 * np.pi:
            raise ValueError("load table phases must increase strictly within [0, 2 pi)")
        object.__setattr__(self, "phases_rad", _ro(ph))
        object.__setattr__(self, "loads", _ro(ld))

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, LoadTable):
            return NotImplemented
        return (self.source == other.source and np.array_equal(self.phases_rad, other.phases_rad)
                and np.array_equal(self.loads, other.loads))

    def __hash__(self) -> int:
        return hash((self.source, self.phases_rad.tobytes(), self.loads.tobytes()))

    @property
    def n_feet(self) -> int:
        return int(self.loads.shape[1])

    def at(self, phase_rad: NDArray[np.float64]) -> NDArray[np.float64]:
        """Loads ``(K, F)`` at body-wave phases ``(K,)`` (periodic linear interpolation)."""
        ph = np.mod(np.asarray(phase_rad, dtype=float), 2 * np.pi)
        xp = np.concatenate([self.phases_rad, [self.phases_rad[0] + 2 * np.pi]])
        fp = np.concatenate([self.loads, self.loads[:1]], axis=0)
        ph = np.where(ph < xp[0], ph + 2 * np.pi, ph)
        return np.stack([np.interp(ph, xp, fp[:, f]) for f in range(self.n_feet)], axis=-1)

    def to_dict(self) -> dict[str, Any]:
        return {"phases_rad": self.phases_rad.tolist(), "loads": self.loads.tolist()}

    @classmethod
    def from_dict(cls, d: Mapping[str, Any], source: str = "load table") -> LoadTable:
        if not isinstance(d, Mapping):
            raise InputError(source, f"a load table must be a mapping, got {type(d).__name__}")
        for key in ("phases_rad", "loads"):
            if key not in d:
                raise InputError(source, f"load table: '{key}' is missing")
        try:
            ph = np.asarray(d["phases_rad"], dtype=float)
            ld = np.asarray(d["loads"], dtype=float)
            return cls(ph, ld, source=str(d.get("source", source)))
        except (TypeError, ValueError) as exc:
            raise InputError(source, f"load table: {exc}") from None

    @classmethod
    def read(cls, path: str | Path) -> LoadTable:
        """Read a JSON/YAML table (``{phases_rad: [...], loads: [[...], ...]}``) or a CSV
        (``phase_rad, L0, R0, L1, R1, ...`` with a header row)."""
        from arcnav.textio import read_text_file  # noqa: PLC0415

        p = Path(path)
        text = read_text_file(p, "load table")
        if p.suffix.lower() == ".csv":
            rows = [r for r in (line.strip() for line in text.splitlines()) if r and not r.startswith("#")]
            if len(rows) < 2:
                raise InputError(p, "load table: a header row and at least one data row are needed")
            try:
                data = np.array([[float(x) for x in r.split(",")] for r in rows[1:]])
            except ValueError:
                raise InputError(p, "load table: every data cell must be a number") from None
            if data.ndim != 2 or data.shape[1] < 2:
                raise InputError(p, "load table: rows of phase_rad and one load per foot expected")
            try:
                return cls(data[:, 0], data[:, 1:], source=str(p))
            except ValueError as exc:
                raise InputError(p, f"load table: {exc}") from None
        import json  # noqa: PLC0415

        import yaml  # noqa: PLC0415

        try:
            d = json.loads(text) if p.suffix.lower() == ".json" else yaml.safe_load(text)
        except (json.JSONDecodeError, yaml.YAMLError):
            raise InputError(p, "load table: not valid JSON/YAML") from None
        t = cls.from_dict(d, source=str(p))
        return LoadTable(t.phases_rad, t.loads, source=str(p))


# -- the dispatcher used by the force balance ---------------------------------------------------

def load_shares(robot: Robot, gait: Gait, kin: Kinematics, body_phase_rad: NDArray[np.float64] | None = None
                ) -> NDArray[np.float64]:
    """Each foot's share of the weight ``(K, F)`` (rows sum to 1) under ``gait.normal_load``.

    ``body_phase_rad (K,)`` (the body-wave phase of each instant) is needed by
    the ``table`` model only. Raises ``ValueError`` if some instant has no foot
    in stance.
    """
    K = kin.stance.shape[0]
    F = robot.n_feet
    st = kin.stance.reshape(K, F)
    n_st = st.sum(-1)
    if np.any(n_st == 0):
        raise ValueError("no foot in stance at some instant: the quasi-static body velocity is undefined "
                         "(raise the duty factor)")
    model = gait.normal_load
    if model == "equal":
        stf = st.astype(float)
        return stf / n_st[:, None]
    if model == "static":
        com = centre_of_mass(robot, kin)
        return static_loads(kin.feet.reshape(K, F, 2), st, com, weight_n=robot.mass_kg * GRAVITY_M_S2,
                            heights=kin.foot_height.reshape(K, F), foot_stiffness_n_per_m=robot.foot_stiffness).shares
    if model == "table":
        table = gait.load_table
        if table is None:
            raise ValueError("normal_load 'table' needs a load table")
        if table.n_feet != F:
            raise ValueError(f"the load table has {table.n_feet} feet, the robot {F}")
        if body_phase_rad is None:
            raise ValueError("the 'table' load model needs the body-wave phase of every instant")
        ld = np.where(st, table.at(body_phase_rad), 0.0)
        tot = ld.sum(-1)
        if np.any(tot <= 0):
            raise ValueError("the load table gives no load to any stance foot at some instant")
        return ld / tot[:, None]
    raise ValueError(f"normal_load must be one of {LOAD_MODELS}, got {model!r}")


def describe_load_model(robot: Robot, gait: Gait) -> str:
    """One line for a library's provenance: the load model and its rule."""
    model = gait.normal_load
    if model == "equal":
        return "equal: every stance foot carries the same normal load (gm-model.md sec. 4)"
    if model == "static":
        k = robot.foot_stiffness
        how = "stated" if robot.foot_stiffness_n_per_m is not None else "derived from the shipped robots' relative sink"
        feet = ("rigid feet (the limit: the minimum-norm non-negative loads on the stance feet; swing feet only "
                "catch a body that would tip)" if k is None else
                f"foot stiffness {k:.4g} N/m ({how}; sink {robot.mass_kg * GRAVITY_M_S2 / k * 1000:.1f} mm under the "
                f"whole weight), swing feet at their step-lift heights touch when the plate reaches them")
        return (f"static: rigid body on a compliant foundation of equal foot stiffness (loads proportional to the "
                f"penetration of a rigid plate that balances weight and moments; feet that would pull are lifted); "
                f"{feet}; mass {robot.mass_kg:g} kg, {100 * robot.leg_mass_fraction:g} % of it in the legs at the "
                f"hip-foot midpoints, the rest at the segment centres (arcnav.gm.loads, docs/gm-analysis.md)")
    if model == "table":
        src = gait.load_table.source if gait.load_table is not None else "?"
        return f"table: per-phase normal loads read from {src} (interpolated in phase; swing feet carry nothing)"
    return model

