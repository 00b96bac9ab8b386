"""Turning under several normal-load models, and a turning profile that turns the same way under all.

* :func:`load_model_variants`: the load models the analysis compares (``equal``, ``static`` with the
  robot's stated foot stiffness, ``static`` with rigid feet, and a load table if one is given);
* :func:`turning_by_load_model`: heading change per cycle against A3 for named profiles under each;
* :func:`robust_profile_search`: the profile choice with a robustness criterion over the
  time-reversal-symmetric family ``f = c + a sin(phi) + b cos(2 phi)`` (peak ``|f| = 1``): straight at
  A3 = 0, exact mirrors (both by the symmetry of the model, checked), the same sign at every A3 in
  [1, 20] deg and ``|dtheta|`` strictly increasing under every load model of the criterion and every
  ``k1``, and among those the largest worst-case ``|dtheta|`` at A3 = 20 deg;
* :func:`plant_comparison`: the GM prediction under each load model at the physics plant's cases.

The family: ``f(pi - phi) = f(phi)`` makes the backward gait (``w1`` negated, i.e. the forward shape
sequence run backwards) turn exactly the opposite of the forward one, so forward and backward are
equally robust; ``sin(phi)`` alone turns zero (the half-cycle mirror) but not combined with the others;
the constant, ``cos 2phi`` and their sums are the families gm-model.md and the seed name.
"""
from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from arcnav.gm.analysis import is_strictly_monotone, profile_turning
from arcnav.gm.robot import Gait, Robot, TurningProfile, symmetric_series_profile

__all__ = [
    "LoadVariant",
    "load_model_variants",
    "turning_by_load_model",
    "sphere_members",
    "linear_slopes",
    "RobustSearch",
    "robust_profile_search",
    "verify_profile",
    "ProfileCheck",
    "plant_comparison",
]


@dataclass(frozen=True)
class LoadVariant:
    """A named load model: the robot and gait it runs with, and whether the profile criterion uses it."""

    name: str
    robot: Robot
    gait: Gait
    in_criterion: bool


def load_model_variants(robot: Robot, gait: Gait, table_gait: Gait | None = None) -> tuple[LoadVariant, ...]:
    """``equal`` and ``static`` (the criterion), ``static, rigid feet`` (sensitivity) and ``table`` if given."""
    out = [LoadVariant("equal", robot, gait.with_(normal_load="equal", load_table=None), True),
           LoadVariant("static", robot, gait.with_(normal_load="static", load_table=None), True)]
    if not robot.rigid_feet:
        out.append(LoadVariant("static, rigid feet", dataclasses.replace(robot, rigid_feet=True),
                               gait.with_(normal_load="static", load_table=None), False))
    if table_gait is not None:
        out.append(LoadVariant("table", robot, table_gait, False))
    return tuple(out)


def turning_by_load_model(variants: Sequence[LoadVariant], profiles: Sequence[TurningProfile],
                          a3_deg: NDArray[np.float64], k1_values: Sequence[float] = (0.0,),
                          direction: str = "forward", steps_per_cycle: int = 192
                          ) -> dict[tuple[str, float], NDArray[np.float64]]:
    """``{(load model, k1): displacement (P, L, 3)}`` per cycle, amplitudes normalised (``A3`` bounds ``|w3|``)."""
    out = {}
    for v in variants:
        for k1 in k1_values:
            out[(v.name, float(k1))] = profile_turning(v.robot, v.gait, list(profiles), a3_deg, k1, direction,
                                                       steps_per_cycle)
    return out


def sphere_members(step_deg: float, centre: tuple[float, float] | None = None, half_width_deg: float = 0.0
                   ) -> NDArray[np.float64]:
    """Unit vectors ``(c, a, b)`` on the hemisphere ``b >= 0`` (the overall sign is chosen later).

    Polar angle ``theta`` from the ``b`` (``cos 2phi``) axis, azimuth ``psi`` in the ``(c, a)`` plane:
    ``c = sin theta cos psi``, ``a = sin theta sin psi``, ``b = cos theta``. With ``centre = (theta, psi)``
    (deg) a patch of ``+-half_width_deg`` around it; otherwise the whole hemisphere.
    """
    if centre is None:
        thetas = np.arange(0.0, 90.0 + 1e-9, step_deg)
        pts = []
        for th in thetas:
            n = 1 if th == 0 else int(round(360.0 / step_deg))
            for k in range(n):
                ps = 360.0 * k / n
                if th >= 90.0 - 1e-9 and ps >= 180.0 - 1e-9:
                    continue                                   # the equator: half is the other half's negative
                pts.append((th, ps))
    else:
        t0, p0 = centre
        offs = np.arange(-half_width_deg, half_width_deg + 1e-9, step_deg)
        pts = [(t0 + dt, p0 + dp) for dt in offs for dp in offs]
    out = []
    for th, ps in pts:
        t, p = math.radians(round(th, 6)), math.radians(round(ps % 360.0, 6))
        out.append((math.sin(t) * math.cos(p), math.sin(t) * math.sin(p), math.cos(t)))
    return np.unique(np.round(np.array(out), 9), axis=0)


def _angles(u: NDArray[np.float64]) -> tuple[float, float]:
    """``(theta, psi)`` in degrees of a unit vector ``(c, a, b)`` (``b >= 0`` side)."""
    u = u if u[2] >= 0 else -u
    th = math.degrees(math.acos(max(-1.0, min(1.0, u[2]))))
    ps = math.degrees(math.atan2(u[1], u[0])) % 360.0
    return th, ps


def linear_slopes(variants: Sequence[LoadVariant], k1_values: Sequence[float], steps_per_cycle: int = 192,
                  a3_deg: float = 0.5) -> dict[tuple[str, float], NDArray[np.float64]]:
    """d(dtheta)/dA3 at A3 = 0 (deg per deg) of ``1``, ``sin phi`` and ``cos 2phi`` (un-normalised), per model and k1.

    At small amplitude the turning is linear in the profile's coefficients, so these three numbers
    per case give the small-A3 sign of every member of the family.
    """
    basis = [TurningProfile.constant(1.0), TurningProfile.sin(), TurningProfile.harmonic_wave(2, math.pi / 2)]
    out = {}
    for v in variants:
        for k1 in k1_values:
            d = profile_turning(v.robot, v.gait, basis, np.array([a3_deg]), k1, "forward", steps_per_cycle,
                                normalise=False)
            out[(v.name, float(k1))] = np.degrees(d[:, 0, 2]) / a3_deg
    return out


def _robust(vals: Sequence[NDArray[np.float64]]) -> bool:
    """Every curve (A3 = 0 first) non-zero with one common sign after A3 = 0, and ``|dtheta|`` strictly increasing."""
    s = np.sign(vals[0][-1])
    if s == 0:
        return False
    return all(bool(np.all(np.sign(v[1:]) == s)) and is_strictly_monotone(v) for v in vals)


@dataclass(frozen=True)
class RobustSearch:
    """The robust profile search: every member evaluated, per stage.

    ``members (M, 3)``: ``(c, a, b)`` with peak ``|f| = 1`` and the sign that turns CCW (for robust
    members; others keep the sign of their equal-load turning at A3 = 20); ``stage (M,)`` 1 (coarse) or
    2 (refined); ``robust (M,)``; ``worst_deg (M,)`` the smallest ``|dtheta|`` at A3 = 20 over the
    criterion's models and k1; ``at20_deg (M, V, K)`` dtheta at A3 = 20 per model and k1;
    ``pruned (M,)``: left out of the evaluation because the small-A3 slopes already disagree in sign.
    ``chosen``: the index of the chosen member (``None`` if no member is robust).
    """

    members: NDArray[np.float64]
    stage: NDArray[np.int_]
    robust: NDArray[np.bool_]
    worst_deg: NDArray[np.float64]
    at20_deg: NDArray[np.float64]
    pruned: NDArray[np.bool_]
    models: tuple[str, ...]
    k1_values: tuple[float, ...]
    chosen: int | None

    @property
    def chosen_profile(self) -> TurningProfile | None:
        if self.chosen is None:
            return None
        c, a, b = self.members[self.chosen]
        return symmetric_series_profile(float(c), float(a), float(b))


def _evaluate(members: NDArray[np.float64], variants: Sequence[LoadVariant], k1_values: Sequence[float],
              a3: NDArray[np.float64], steps: int, chunk: int = 48):
    profs = [symmetric_series_profile(*map(float, m)) for m in members]
    per = {}
    for v in variants:
        for k1 in k1_values:
            parts = [profile_turning(v.robot, v.gait, profs[i:i + chunk], a3, k1, "forward", steps)[:, :, 2]
                     for i in range(0, len(profs), chunk)]
            per[(v.name, float(k1))] = np.degrees(np.concatenate(parts)) if parts else np.zeros((0, len(a3)))
    return per


def robust_profile_search(robot: Robot, gait: Gait, variants: Sequence[LoadVariant] | None = None,
                          k1_values: Sequence[float] = (0.0, 0.2, 0.4), coarse_deg: float = 10.0,
                          refine_deg: float = 2.5, n_refine: int = 3, coarse_a3_deg: Sequence[float] = (0, 1, 2, 4, 8, 12, 16, 20),
                          fine_a3_deg: Sequence[float] | NDArray[np.float64] | None = None, steps_per_cycle: int = 192,
                          coarse_k1: Sequence[float] = (0.0, 0.4),
                          progress: Callable[[str], None] | None = None) -> RobustSearch:
    """Search ``f = c + a sin(phi) + b cos(2 phi)`` for the most worst-case turning that is robust.

    Stage 1: the hemisphere of ``(c, a, b)`` directions every ``coarse_deg`` (members whose small-A3
    slopes disagree in sign under some model and k1 are pruned: they turn the wrong way at small A3),
    at ``coarse_a3_deg`` and ``coarse_k1``. Stage 2: ``+-coarse_deg/2`` patches every ``refine_deg``
    around the ``n_refine`` best stage-1 members, at ``fine_a3_deg`` (default 0..20 every 1 deg) and
    every ``k1``. The criterion (module doc) uses the variants with ``in_criterion``.
    """
    variants = [v for v in (variants or load_model_variants(robot, gait)) if v.in_criterion]
    names = tuple(v.name for v in variants)
    k1s = tuple(float(k) for k in k1_values)
    fine = np.arange(0.0, 20.0 + 1e-9, 1.0) if fine_a3_deg is None else np.asarray(fine_a3_deg, dtype=float)
    coarse = np.asarray(coarse_a3_deg, dtype=float)
    slopes = linear_slopes(variants, k1s, steps_per_cycle)

    def prune(u: NDArray[np.float64]) -> NDArray[np.bool_]:
        s = np.stack([u[:, 0] * sl[0] + u[:, 2] * sl[2] for sl in slopes.values()], axis=1)   # sin phi: 0
        return ~(np.all(s > 0, axis=1) | np.all(s < 0, axis=1))

    rows_u, rows_stage, rows_rob, rows_worst, rows_20, rows_pruned = [], [], [], [], [], []

    def run(u: NDArray[np.float64], stage: int, a3: NDArray[np.float64], ks: Sequence[float]) -> None:
        pr = prune(u)
        per = _evaluate(u[~pr], variants, ks, a3, steps_per_cycle)
        j = 0
        for i in range(len(u)):
            at20 = np.full((len(names), len(k1s)), np.nan)
            rows_stage.append(stage)
            rows_pruned.append(bool(pr[i]))
            if pr[i]:
                rows_u.append(u[i].copy())
                rows_rob.append(False)
                rows_worst.append(0.0)
                rows_20.append(at20)
                continue
            vals = [per[(n, float(k))][j] for n in names for k in ks]
            sgn = float(np.sign(vals[0][-1]) or 1.0)
            for ia, n in enumerate(names):
                for k in ks:
                    at20[ia, k1s.index(float(k))] = sgn * per[(n, float(k))][j][-1]
            j += 1
            rob = _robust(vals)
            rows_u.append(sgn * u[i])
            rows_rob.append(rob)
            rows_worst.append(float(min(abs(v[-1]) for v in vals)) if rob else 0.0)
            rows_20.append(at20)

    if progress:
        progress("robust profile: coarse grid")
    run(sphere_members(coarse_deg), 1, coarse, coarse_k1)
    worst = np.array(rows_worst)
    best = [i for i in np.argsort(-worst) if worst[i] > 0][:n_refine]
    if progress:
        progress("robust profile: refinement")
    patches = [sphere_members(refine_deg, _angles(rows_u[i]), coarse_deg / 2.0) for i in best]
    if patches:
        run(np.unique(np.round(np.concatenate(patches), 9), axis=0), 2, fine, k1s)
    stage = np.array(rows_stage)
    rob = np.array(rows_rob)
    worst = np.array(rows_worst)
    cand = np.flatnonzero((stage == 2) & rob) if patches else np.flatnonzero(rob)
    chosen = int(cand[np.argmax(worst[cand])]) if cand.size else None
    U = np.array(rows_u)
    U = U / _raw_peak(U)[:, None]                                       # peak |f| = 1
    return RobustSearch(members=U, stage=stage, robust=rob, worst_deg=worst, at20_deg=np.array(rows_20),
                        pruned=np.array(rows_pruned), models=names, k1_values=k1s, chosen=chosen)


def _raw_peak(U: NDArray[np.float64]) -> NDArray[np.float64]:
    phi = np.linspace(0.0, 2 * np.pi, 3600, endpoint=False)
    f = U[:, :1] + U[:, 1:2] * np.sin(phi) + U[:, 2:3] * np.cos(2 * phi)
    return np.abs(f).max(axis=1)


@dataclass(frozen=True)
class ProfileCheck:
    """The chosen profile checked at full resolution: dtheta (deg) per (model, k1, direction) at ``a3_deg``.

    ``straight_max_deg``: the largest ``|dtheta|`` at A3 = 0; ``mirror_max``: the largest difference
    between ``-A3`` and the mirror of ``+A3`` (m, rad); ``robust``: the criterion holds for every model
    of the criterion, k1 and direction.
    """

    a3_deg: NDArray[np.float64]
    dtheta_deg: Mapping[tuple[str, float, str], NDArray[np.float64]]
    dx_m: Mapping[tuple[str, float, str], NDArray[np.float64]]
    straight_max_deg: float
    mirror_max: float
    robust: bool
    models: tuple[str, ...]


def verify_profile(variants: Sequence[LoadVariant], profile: TurningProfile, k1_values: Sequence[float] = (0.0, 0.2, 0.4),
                   directions: Sequence[str] = ("forward", "backward"), a3_deg: NDArray[np.float64] | None = None,
                   steps_per_cycle: int = 384, mirror_a3_deg: Sequence[float] = (5.0, 20.0)) -> ProfileCheck:
    """Every variant, k1 and direction at ``a3_deg`` (default 0..20 every 1 deg), and the mirror check."""
    from arcnav.gm.integrate import simulate_three_wave  # noqa: PLC0415

    a3 = np.arange(0.0, 20.0 + 1e-9, 1.0) if a3_deg is None else np.asarray(a3_deg, dtype=float)
    dth, dxs = {}, {}
    mirror = 0.0
    ok = True
    for v in variants:
        g = v.gait.with_(turning_profile=profile)
        for k1 in k1_values:
            for d in directions:
                disp = profile_turning(v.robot, g, [profile], a3, k1, d, steps_per_cycle)[0]
                dth[(v.name, float(k1), d)] = np.degrees(disp[:, 2])
                dxs[(v.name, float(k1), d)] = disp[:, 0]
        cases = [(math.radians(s * a), k1, d) for a in mirror_a3_deg for s in (1, -1) for k1 in k1_values for d in directions]
        res = simulate_three_wave(v.robot, g, cases, steps_per_cycle=steps_per_cycle // 2, poses_per_cycle=2)
        D = res.displacement.reshape(len(mirror_a3_deg), 2, -1, 3)
        mirror = max(mirror, float(np.abs(D[:, 1] - D[:, 0] * np.array([1.0, -1.0, -1.0])).max()))
    crit = [v.name for v in variants if v.in_criterion]
    for k1 in k1_values:
        for d in directions:
            vals = [dth[(n, float(k1), d)] * (1.0 if d == "forward" else -1.0) for n in crit]
            ok &= _robust(vals) and bool(np.all(vals[0][1:] > 0))
    straight = max(float(np.abs(v[0]).max()) for v in dth.values())
    return ProfileCheck(a3, dth, dxs, straight, mirror, bool(ok), tuple(crit))


def plant_comparison(variants: Sequence[LoadVariant], steps_per_cycle: int = 384) -> list[dict]:
    """GM dx (BL) and dtheta (deg) under each load model at the physics reference's cases, with the plant's figures."""
    from arcnav.gm.physics_reference import PLANT_FRICTIONS, PLANT_SOURCE, plant_cases, plant_profiles  # noqa: PLC0415

    profs = plant_profiles()
    rows = []
    for case in plant_cases():
        row: dict[str, Any] = {"profile": case.profile, "a3_deg": case.a3_deg, "source": PLANT_SOURCE,
               "plant_dtheta_deg": dict(zip((f"mu {m:g}" for m in PLANT_FRICTIONS), case.dtheta_deg, strict=True)),
               "plant_dx_bl": dict(zip((f"mu {m:g}" for m in PLANT_FRICTIONS), case.dx_bl, strict=True)),
               "gm_with_plant_loads_dtheta_deg": case.gm_loads_dtheta_deg, "gm": {}}
        for v in variants:
            if v.name == "table":
                continue
            d = profile_turning(v.robot, v.gait, [profs[case.profile]], np.array([case.a3_deg]), 0.0, "forward",
                                steps_per_cycle)[0, 0]
            row["gm"][v.name] = {"dtheta_deg": math.degrees(float(d[2])), "dx_bl": float(d[0]) / v.robot.body_length_m}
        rows.append(row)
    return rows
