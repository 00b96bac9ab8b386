"""The gait analysis behind the library: which turning profile turns, under which leg template.

Everything here is a sweep of the exact simulation (``integrate``), batched:

* :func:`profile_turning`: heading change per cycle against A3 for named
  turning profiles (``w3 = A3 f(phi) / max|f|``, so ``A3`` bounds ``|w3|``
  for every profile alike);
* :func:`family_search`: the profile family ``f = cos(beta) + sin(beta)
  sin(h phi + psi)`` scanned for the largest monotone turning at the
  amplitude bound;
* :func:`two_wave_offset_turning`: the two-wave circle with its centre
  offset by at most the same bound, in every direction;
* :func:`delta_sensitivity`: how the chosen gait's forward speed and turning
  depend on the (assumed) body-leg phase offset.
"""
from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from arcnav.gm.forces import solve_body_velocity
from arcnav.gm.integrate import effective_steps, foot_problem, integrate_twists, simulate_paths
from arcnav.gm.robot import Gait, Robot, TurningProfile
from arcnav.gm.shape import shape_bases, three_wave_path, two_wave_path

__all__ = [
    "standard_profiles",
    "profile_turning",
    "FamilyResult",
    "family_search",
    "family_profile",
    "template_table",
    "ProfileChoice",
    "choose_profile",
    "AnalysisResult",
    "run_analysis",
    "stiffness_sweep",
    "two_wave_offset_turning",
    "delta_sensitivity",
    "linear_r2",
    "is_strictly_monotone",
]

TWO_PI = 2.0 * np.pi


def standard_profiles() -> dict[str, TurningProfile]:
    """The profiles the issue names, plus the even harmonics of gm-model.md."""
    return {
        "A3 sin(phi)": TurningProfile.sin(),
        "A3 sin(phi + pi)": TurningProfile.sin(math.pi),
        "A3 (1 + sin(phi))/2": TurningProfile.offset_sin(0.5, 0.5),
        "A3 (constant)": TurningProfile.constant(1.0),
        "A3 cos(2 phi)": TurningProfile.harmonic_wave(2, math.pi / 2),
        "A3 sin(2 phi)": TurningProfile.harmonic_wave(2, 0.0),
        "A3 (2 + cos(2 phi))/3": TurningProfile.harmonic_wave(2, math.pi / 2, offset=2.0),
    }


def _mid(steps: int) -> NDArray[np.float64]:
    return (np.arange(steps) + 0.5) * TWO_PI / steps


def profile_turning(robot: Robot, gait: Gait, profiles: Sequence[TurningProfile], a3_deg: NDArray[np.float64],
                    k1: float = 0.0, direction: str = "forward", steps_per_cycle: int = 192,
                    normalise: bool = True) -> NDArray[np.float64]:
    """Displacements ``(P, L, 3)`` per cycle for each profile and A3 (one batch).

    With ``normalise`` the amplitude is ``A3 / max|f|`` so that ``max|w3| = |A3|``.
    """
    a3 = np.atleast_1d(np.asarray(a3_deg, dtype=float))
    S = effective_steps(steps_per_cycle, 2)
    mid = _mid(S)
    W, dW, W0 = [], [], []
    for prof in profiles:
        g = gait.with_(turning_profile=prof)
        scale = 1.0 / prof.peak() if normalise else 1.0
        for a in a3:
            w, dw = three_wave_path(g, math.radians(a) * scale, direction, mid)
            W.append(w)
            dW.append(dw)
            W0.append(three_wave_path(g, math.radians(a) * scale, direction, np.zeros(1))[0][0])
    bases = np.repeat(shape_bases(robot.n_segments, gait.k0, k1)[None], len(W), axis=0)
    res = simulate_paths(robot, gait, np.stack(W), np.stack(dW), bases, 2, w0=np.stack(W0))
    return res.displacement.reshape(len(profiles), len(a3), 3)


def is_strictly_monotone(values: NDArray[np.float64]) -> bool:
    """``|values|`` strictly increasing and of one sign (after the first entry, A3 = 0)."""
    v = np.asarray(values, dtype=float)
    s = np.sign(v[-1]) or 1.0
    return bool(np.all(np.diff(s * v) > 0))


def linear_r2(x: NDArray[np.float64], y: NDArray[np.float64]) -> float:
    """Coefficient of determination of the least-squares line through ``(x, y)``."""
    x = np.asarray(x, dtype=float)
    y = np.asarray(y, dtype=float)
    A = np.stack([x, np.ones_like(x)], axis=1)
    coef, *_ = np.linalg.lstsq(A, y, rcond=None)
    ss_res = float(np.sum((y - A @ coef) ** 2))
    ss_tot = float(np.sum((y - y.mean()) ** 2))
    return 1.0 - ss_res / ss_tot if ss_tot > 0 else 1.0


@dataclass(frozen=True)
class FamilyResult:
    """One profile of the family scan: its parameters and heading change per cycle (rad) at ``a3_deg``."""

    beta_deg: float
    harmonic: int
    psi_deg: float
    profile: TurningProfile
    a3_deg: NDArray[np.float64]
    dtheta_rad: NDArray[np.float64]

    @property
    def monotone(self) -> bool:
        return is_strictly_monotone(self.dtheta_rad)

    @property
    def at_bound_deg(self) -> float:
        return float(np.degrees(self.dtheta_rad[-1]))


def family_profile(beta_deg: float, harmonic: int, psi_deg: float) -> TurningProfile:
    """``f = cos(beta) + sin(beta) sin(h phi + psi)`` (``beta = 0``: the constant profile)."""
    b = math.radians(beta_deg)
    c, s = math.cos(b), math.sin(b)
    if abs(s) < 1e-12:
        return TurningProfile.constant(c)
    return TurningProfile.harmonic_wave(harmonic, math.radians(psi_deg), offset=c, sin_amplitude=s)


def family_search(robot: Robot, gait: Gait, k1: float = 0.0, betas_deg: Sequence[float] = tuple(range(0, 91, 15)),
                  harmonics: Sequence[int] = (1, 2), psis_deg: Sequence[float] = tuple(range(0, 360, 30)),
                  a3_deg: NDArray[np.float64] | None = None, steps_per_cycle: int = 192,
                  chunk: int = 48) -> list[FamilyResult]:
    """Scan the profile family; returns every member, best monotone first (``a3_deg`` default 0..20 every 2.5)."""
    if a3_deg is None:
        a3_deg = np.arange(0.0, 20.01, 2.5)
    members: list[tuple[float, int, float]] = [(0.0, 1, 0.0)]
    for b in betas_deg:
        if b == 0:
            continue
        for h in harmonics:
            for p in psis_deg:
                members.append((float(b), int(h), float(p)))
    profiles = [family_profile(*m) for m in members]
    out: list[FamilyResult] = []
    for i0 in range(0, len(profiles), chunk):
        d = profile_turning(robot, gait, profiles[i0:i0 + chunk], a3_deg, k1, "forward", steps_per_cycle)
        for j, prof in enumerate(profiles[i0:i0 + chunk]):
            b, h, p = members[i0 + j]
            out.append(FamilyResult(b, h, p, prof, np.asarray(a3_deg, dtype=float), d[j, :, 2]))
    out.sort(key=lambda r: (not r.monotone, -abs(r.at_bound_deg)))
    return out


def two_wave_offset_turning(robot: Robot, gait: Gait, offset_deg: Sequence[float] = (5.0, 10.0, 15.0, 20.0),
                            n_directions: int = 24, steps_per_cycle: int = 192) -> tuple[NDArray, NDArray, NDArray]:
    """Two-wave circle centred at ``offset (cos b, sin b)``: ``(offsets_deg, directions_rad, disp (O, D, 3))``."""
    offs = np.asarray(offset_deg, dtype=float)
    dirs = np.linspace(0.0, TWO_PI, n_directions, endpoint=False)
    S = effective_steps(steps_per_cycle, 2)
    mid = _mid(S)
    W, dW, W0 = [], [], []
    for o in offs:
        for b in dirs:
            c = (math.radians(o) * math.cos(b), math.radians(o) * math.sin(b))
            w, dw = two_wave_path(gait, c, "forward", mid)
            W.append(w)
            dW.append(dw)
            W0.append(two_wave_path(gait, c, "forward", np.zeros(1))[0][0])
    bases = np.repeat(shape_bases(robot.n_segments, gait.k0, 0.0)[None], len(W), axis=0)
    res = simulate_paths(robot, gait, np.stack(W), np.stack(dW), bases, 2, w0=np.stack(W0))
    return offs, dirs, res.displacement.reshape(len(offs), len(dirs), 3)


def delta_sensitivity(robot: Robot, gait: Gait, deltas_deg: NDArray[np.float64], a3_deg: float = 20.0,
                      k1: float = 0.0, steps_per_cycle: int = 192) -> NDArray[np.float64]:
    """``(n_delta, 2, 3)``: displacement of the straight gait and of the ``a3_deg`` gait per delta."""
    S = effective_steps(steps_per_cycle, 2)
    mid = _mid(S)
    bases = shape_bases(robot.n_segments, gait.k0, k1)
    ps, us, ws = [], [], []
    for d in deltas_deg:
        g = gait.with_(body_leg_phase_rad=math.radians(float(d)))
        for a in (0.0, a3_deg):
            w, dw = three_wave_path(g, math.radians(a), "forward", mid)
            p, u, wt = foot_problem(robot, g, bases, w, dw)
            ps.append(p)
            us.append(u)
            ws.append(wt)
    xi = solve_body_velocity(np.concatenate(ps), np.concatenate(us), np.concatenate(ws),
                             eps_rel=gait.solver_eps_rel).reshape(-1, S, 3)
    disp = integrate_twists(xi, TWO_PI / S, record_every=S)[:, -1]
    return disp.reshape(len(deltas_deg), 2, 3)


def template_table(robot: Robot, gait: Gait, profiles: Mapping[str, TurningProfile], a3_deg: NDArray[np.float64],
                   k1_values: Sequence[float] = (0.0, 0.2, 0.4), templates: Sequence[str] = ("antiphase", "inphase"),
                   steps_per_cycle: int = 192) -> dict[tuple[str, float], NDArray[np.float64]]:
    """``{(template, k1): disp (P, L, 3)}`` for the named profiles (normalised amplitude)."""
    out = {}
    for t in templates:
        g = gait.with_(leg_template=t)
        for k1 in k1_values:
            out[(t, float(k1))] = profile_turning(robot, g, list(profiles.values()), a3_deg, k1, "forward",
                                                  steps_per_cycle)
    return out


@dataclass(frozen=True)
class ProfileChoice:
    """Result of :func:`choose_profile`: per ``beta``, whether every case is monotone, the smallest
    ``|dtheta|`` at the bound (deg) and the smallest R^2 of a line on ``[0, 10]`` deg."""

    betas_deg: NDArray[np.float64]
    monotone: NDArray[np.bool_]
    worst_at_bound_deg: NDArray[np.float64]
    worst_r2: NDArray[np.float64]
    chosen_beta_deg: float | None


def choose_profile(robot: Robot, gait: Gait, betas_deg: Sequence[float] = tuple(range(0, 46, 5)),
                   k1_values: Sequence[float] = (0.0, 0.2, 0.4), directions: Sequence[str] = ("forward", "backward"),
                   a3_deg: NDArray[np.float64] | None = None, steps_per_cycle: int = 384,
                   min_r2: float = 0.98) -> ProfileChoice:
    """Scan the time-reversal-symmetric family ``-(cos b - sin b cos 2 phi)/(cos b + sin b)``.

    The chosen ``b`` has ``|dtheta|`` strictly increasing on ``a3_deg`` and
    ``R^2 >= min_r2`` on ``[0, 10]`` deg for every ``k1`` and direction, and
    the largest worst-case ``|dtheta|`` at the bound. ``cos 2 phi`` is
    unchanged by the backward re-timing ``phi -> pi - phi``, so forward and
    backward turn alike. ``a3_deg`` defaults to 0..20 every 1 deg.
    """
    from arcnav.gm.robot import symmetric_profile  # noqa: PLC0415

    betas = np.asarray(betas_deg, dtype=float)
    profs = [symmetric_profile(float(b)) for b in betas]
    a3 = np.arange(0.0, 20.01, 1.0) if a3_deg is None else np.asarray(a3_deg, dtype=float)
    lin = a3 <= 10.0 + 1e-9
    mono = np.ones(len(betas), bool)
    worst = np.full(len(betas), np.inf)
    r2 = np.ones(len(betas))
    for k1 in k1_values:
        for d in directions:
            disp = profile_turning(robot, gait, profs, a3, k1, d, steps_per_cycle)
            for i in range(len(betas)):
                dth = np.degrees(disp[i, :, 2])
                mono[i] &= is_strictly_monotone(dth)
                worst[i] = min(worst[i], abs(dth[-1]))
                r2[i] = min(r2[i], linear_r2(a3[lin], dth[lin]))
    ok = mono & (r2 >= min_r2)
    chosen = float(betas[np.flatnonzero(ok)[np.argmax(worst[ok])]]) if ok.any() else None
    return ProfileChoice(betas, mono, worst, r2, chosen)


@dataclass(frozen=True)
class AnalysisResult:
    """Everything ``arcnav gm analyze`` reports (angles in radians, lengths in metres, unless ``_deg``)."""

    robot: Robot
    gait: Gait
    profile_names: tuple[str, ...]
    a3_deg: NDArray[np.float64]
    table: Mapping[tuple[str, float], NDArray[np.float64]]     # (template, k1) -> (P, L, 3)
    offsets_deg: NDArray[np.float64]
    offset_dirs_rad: NDArray[np.float64]
    offset_disp: NDArray[np.float64]                             # (O, D, 3)
    deltas_deg: NDArray[np.float64]
    delta_disp: Mapping[str, NDArray[np.float64]]                # load model -> (n_delta, 2, 3), robust profile
    cylinders: Mapping[float, tuple]                             # k1 -> (CylinderConnection, H)
    plane: tuple                                                 # (PlaneConnection, H)
    linear_vs_exact: Mapping[str, tuple[float, ...]]             # profile -> (column, tangent, exact) at 5 and 20 deg
    load_models: tuple                                           # robust.LoadVariant, the compared load models
    load_profile_names: tuple[str, ...]
    load_table: Mapping[tuple[str, float], NDArray[np.float64]]  # (load model, k1) -> (P, L, 3)
    slopes: Mapping[tuple[str, float], NDArray[np.float64]]      # (load model, k1) -> small-A3 slopes of 1, sin, cos 2phi
    search: Any                                                  # robust.RobustSearch
    check: Any                                                   # robust.ProfileCheck of the robust choice, or None
    library_check: Any                                           # robust.ProfileCheck of the gait's own profile
    plant: list                                                  # robust.plant_comparison rows
    loads_cycle: Mapping[float, tuple]                           # A3 deg -> (phases, StaticLoads) of the robust choice
    stiffness_sweep: Mapping[str, Any]                           # foot stiffness -> dtheta of the plant's and robust profiles


def run_analysis(robot: Robot, gait: Gait, quick: bool = False, progress=None, table_gait: Gait | None = None
                 ) -> AnalysisResult:
    """All sweeps of the analysis. ``progress(step, total, label)`` is called between stages.

    ``table_gait``: a gait with ``normal_load = "table"`` to compare as a further load model.
    """
    from arcnav.gm.chain import kinematics  # noqa: PLC0415
    from arcnav.gm.height import cylinder_connection, cylinder_height, line_integral, plane_connection, plane_height  # noqa: PLC0415
    from arcnav.gm.loads import GRAVITY_M_S2, centre_of_mass, static_loads  # noqa: PLC0415
    from arcnav.gm.physics_reference import plant_profiles  # noqa: PLC0415
    from arcnav.gm.robust import (  # noqa: PLC0415
        linear_slopes,
        load_model_variants,
        plant_comparison,
        robust_profile_search,
        turning_by_load_model,
        verify_profile,
    )

    steps = 128 if quick else 192
    total = 9
    tick = (lambda i, label: progress(i, total, label)) if progress else (lambda i, label: None)
    variants = load_model_variants(robot, gait, table_gait)
    tick(0, "robust profile search")
    search = robust_profile_search(
        robot, gait, variants, coarse_deg=20.0 if quick else 10.0, refine_deg=10.0 if quick else 2.5,
        n_refine=1 if quick else 3, coarse_a3_deg=(0, 1, 4, 10, 20) if quick else (0, 1, 2, 4, 8, 12, 16, 20),
        fine_a3_deg=np.arange(0.0, 20.01, 4.0 if quick else 1.0), steps_per_cycle=steps,
        coarse_k1=(0.0, 0.4), progress=(lambda label: tick(0, label)))
    robust_prof = search.chosen_profile
    tick(1, "robust profile: check")
    kw: dict[str, Any] = {"a3_deg": np.arange(0.0, 20.01, 4.0 if quick else 1.0), "steps_per_cycle": steps if quick else 384}
    if quick:
        kw["directions"] = ("forward",)
    check = verify_profile(variants, robust_prof, **kw) if robust_prof is not None else None
    library_check = verify_profile(variants, gait.turning_profile, **kw)
    tick(2, "profiles x load models")
    profiles = dict(standard_profiles())
    first = plant_profiles()["-0.733 + 0.267 cos 2phi (first shipped)"]
    profiles["-0.733 + 0.267 cos 2phi (first shipped)"] = first
    if gait.turning_profile != first:
        profiles["library: " + gait.turning_profile.describe()] = gait.turning_profile
    phi_chk = np.linspace(0.0, TWO_PI, 97)
    if robust_prof is not None and not np.allclose(robust_prof.value(phi_chk), gait.turning_profile.value(phi_chk),
                                                   atol=1e-6):
        profiles["robust choice: " + robust_prof.describe()] = robust_prof
    a3 = np.arange(0.0, 20.01, 4.0 if quick else 2.0)
    load_table = turning_by_load_model(variants, list(profiles.values()), a3, (0.0, 0.4), "forward", steps)
    slopes = linear_slopes(variants, (0.0, 0.2, 0.4), steps)
    tick(3, "profiles x templates")
    table = template_table(robot, gait, profiles, a3, k1_values=(0.0,) if quick else (0.0, 0.2, 0.4), steps_per_cycle=steps)
    tick(4, "two-wave offset")
    offs, dirs, odisp = two_wave_offset_turning(robot, gait, (5.0, 10.0, 15.0, 20.0), 12 if quick else 24, steps)
    tick(5, "body-leg phase")
    deltas = np.arange(0.0, 360.0, 15.0 if quick else 5.0)
    prof_d = robust_prof if robust_prof is not None else gait.turning_profile
    ddisp = {v.name: delta_sensitivity(v.robot, v.gait.with_(turning_profile=prof_d), deltas, 20.0, 0.0, steps)
             for v in variants if v.in_criterion}
    tick(6, "height functions")
    cyl = {}
    for k1 in (0.0, 0.2, 0.4):
        conn = cylinder_connection(robot, gait, k1, n_phi=72 if quick else 144, w3_max_rad=np.radians(25.0),
                                   n_w=21 if quick else 41)
        cyl[k1] = (conn, cylinder_height(conn))
    pc = plane_connection(robot, gait, np.radians(55.0), 24 if quick else 48)
    plane = (pc, plane_height(pc))
    tick(7, "linearised vs exact, physics reference")
    lin = {}
    names = ["A3 (constant)", "A3 sin(phi)", "A3 cos(2 phi)", "A3 (2 + cos(2 phi))/3"] + \
        [n for n in profiles if n.startswith(("library", "robust"))]
    amps = (5.0, 20.0)
    exact = profile_turning(robot, gait, [profiles[n] for n in names], np.array(amps), 0.0, "forward", steps)
    for i, n in enumerate(names):
        p = profiles[n]
        row = []
        for j, amp in enumerate(amps):
            s = np.radians(amp) / p.peak()
            args = (robot, gait, 0.0, lambda ph, p=p, s=s: s * p.value(ph), lambda ph, p=p, s=s: s * p.derivative(ph))
            nq = 240 if quick else 480
            row += [line_integral(*args, n=nq), line_integral(*args, n=nq, tangent=True), float(exact[i, j, 2])]
        lin[n] = tuple(row)
    plant = plant_comparison(variants, steps if quick else 384)
    loads_cycle = {}
    g_static = gait.with_(normal_load="static", turning_profile=prof_d, load_table=None)
    phases = (np.arange(2 * steps) + 0.5) * 2 * np.pi / (2 * steps)
    for amp in (0.0, 20.0):
        w, _ = three_wave_path(g_static, math.radians(amp), "forward", phases)
        kin = kinematics(robot, g_static, shape_bases(robot.n_segments, gait.k0, 0.0), w)
        K = len(phases)
        loads_cycle[amp] = (phases, static_loads(kin.feet.reshape(K, -1, 2), kin.stance.reshape(K, -1),
                                                 centre_of_mass(robot, kin), robot.mass_kg * GRAVITY_M_S2,
                                                 heights=kin.foot_height.reshape(K, -1),
                                                 foot_stiffness_n_per_m=robot.foot_stiffness))
    sweep = stiffness_sweep(robot, gait, {**plant_profiles(), **({"robust choice": robust_prof} if robust_prof else {})},
                            steps_per_cycle=steps)
    tick(8, "done")
    return AnalysisResult(robot, gait, tuple(profiles), a3, table, offs, dirs, odisp, deltas, ddisp, cyl, plane, lin,
                          variants, tuple(profiles), load_table, slopes, search, check, library_check, plant, loads_cycle,
                          sweep)


def stiffness_sweep(robot: Robot, gait: Gait, profiles: Mapping[str, TurningProfile],
                    stiffness_n_per_m: Sequence[float | None] = (500.0, 1000.0, 2000.0, 4000.0, 10000.0, 30000.0, None),
                    a3_deg: Sequence[float] = (5.0, 10.0, 20.0), k1: float = 0.0, steps_per_cycle: int = 192) -> dict:
    """Static loads with each foot stiffness (``None``: rigid): dtheta (deg) of each profile at ``a3_deg`` and the
    straight gait's dx (BL). The robot's own stiffness is added to the list. Returns a JSON-able dict."""
    import dataclasses  # noqa: PLC0415

    ks = list(stiffness_n_per_m)
    if robot.foot_stiffness is not None and robot.foot_stiffness not in ks:
        ks.append(robot.foot_stiffness)
    ks = sorted(ks, key=lambda k: math.inf if k is None else k)
    a3 = np.array([0.0, *a3_deg])
    g = gait.with_(normal_load="static", load_table=None)
    out: dict = {"a3_deg": list(a3_deg), "k1": k1, "stiffness_n_per_m": ks, "robot_stiffness_n_per_m": robot.foot_stiffness,
                 "dtheta_deg": {n: [] for n in profiles}, "straight_dx_bl": []}
    for k in ks:
        rob = dataclasses.replace(robot, foot_stiffness_n_per_m=k, rigid_feet=k is None)
        d = profile_turning(rob, g, list(profiles.values()), a3, k1, "forward", steps_per_cycle)
        for i, n in enumerate(profiles):
            out["dtheta_deg"][n].append(np.degrees(d[i, 1:, 2]).tolist())
        out["straight_dx_bl"].append(float(d[0, 0, 0]) / robot.body_length_m)
    return out
