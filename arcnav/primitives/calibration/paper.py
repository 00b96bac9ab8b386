"""The shipped default library: a constraint fit to the seed paper's published statements.

:data:`PAPER_STATEMENTS` quotes each statement and says how it is used;
:data:`PAPER_NOT_DETERMINED` lists what the paper does not determine;
:func:`paper_default_library` builds the library (no invented data points).
"""
from __future__ import annotations

import datetime as _dt
import math
from collections.abc import Mapping
from types import MappingProxyType
from typing import Any

import numpy as np

from arcnav.errors import InputError
from arcnav.primitives.calibration.correction import Correction, SettingCorrection, apply_correction, measure_library, refine_transfer
from arcnav.primitives.calibration.odd_maps import MonotoneOddMap, OddPiecewise
from arcnav.primitives.calibration.pipeline import CalibrationResult, library_checks
from arcnav.primitives.control import FORWARD
from arcnav.primitives.library import PrimitiveLibrary
from arcnav.primitives.synthetic_tracks import (
    MarkerModel,
    marker_model_for,
)

__all__ = ["TOOL", "PAPER_STATEMENTS", "PAPER_NOT_DETERMINED", "paper_target_dtheta", "paper_target_curvature", "paper_default_library"]

TOOL = "arcnav 0.1 calibrate"



PAPER_STATEMENTS: tuple[Mapping[str, str], ...] = tuple(MappingProxyType(d) for d in (
    {"id": "S1", "quote": "appears to be linearly related to A3 until it begins to saturate after 10 deg "
                          "where the slope decreases",
     "used_as": "dtheta_cal(A3) = c A3 for |A3| <= 10 deg; for 10 < |A3| <= 20 deg a quadratic with value and "
                "slope continuous at 10 deg and the slope falling linearly to rho c at 20 deg"},
    {"id": "S2", "quote": "a maximum heading angle change of 20 +/- 1.4 degrees per cycle; ... A3 = 20 deg "
                          "resulting in the robot sweeping 60 deg over the course of 3 cycles",
     "used_as": "dtheta_cal(20 deg) = 20 deg per cycle, which fixes c = 20 / (20 - 5 (1 - rho)); "
                "1.4 deg is the one-cycle sigma of dtheta"},
    {"id": "S3", "quote": "the curvature of the steering arcs generally increases with amplitude, demonstrating that "
                          "smaller steering radii are achievable with an inversely proportional relationship to "
                          "amplitude",
     "used_as": "robot curvature proportional to A3: kappa_cal(A3) = k A3"},
    {"id": "S4", "quote": "The arc length of the robot path ... remains relatively constant until A3 = 10 deg ... "
                          "the robot is able to maintain its translational displacement equivalent to purely "
                          "forward motion (0 deg) while its net displacement slowly decays on larger amplitude turns",
     "used_as": "arc length = the straight-gait step s0 for |A3| <= 10 deg, which with S1 and S3 fixes "
                "k = c / s0 (per degree); the decay beyond 10 deg then follows (s(20 deg) = s0 / c): checked"},
    {"id": "S5", "quote": "The rotation angle gamma remained constant and close to zero (< 4 deg)",
     "used_as": "gamma: the simulated (marker) gamma, shifted by the least amount that brings it into [-4, 4] deg"},
    {"id": "S6", "quote": "While only counterclockwise (CCW) steering data was tracked and reported, clockwise "
                          "(CW) steering is achieved by negating the shape bases",
     "used_as": "the correction is odd in A3 (CW = mirror of CCW)"},
    {"id": "S7", "quote": "numerical simulations for curvature based on GM closely match the linear relationship "
                          "and bounds for the curvature while the predictions for heading change underestimate",
     "used_as": "not a constraint: it compares the paper's own simulation with its robot, and our GM model is not "
                "that simulation; reported as a check of ours (curvature ratio cal/sim, heading ratio cal/sim)"},
))

PAPER_NOT_DETERMINED = (
    "how strongly dtheta saturates between 10 and 20 deg: rho (slope at 20 deg relative to the slope below "
    "10 deg) is a parameter, default 0.5; rho in [0, 1) gives dtheta(10 deg) between 13.3 and 10 deg per cycle "
    "(rho = 1 would contradict S4's decay)",
    "the straight-gait step s0 (the robot's forward distance per cycle): taken from the simulated library "
    "(its A3 = 0, k1 = 0 forward primitive, measured like the robot)",
    "any k1 other than 0 (the paper's Fig. 7 is not in the text): the k1 = 0 corrections g(dtheta_sim), "
    "h(kappa_sim) are applied to the simulated values",
    "backward gaits (not measured): the forward corrections are applied to the simulated backward values",
    "the spread at other A3 (one number, no trend given): 1.4 deg at every A3",
    "the position spread: sigma of dx, dy only from propagating the 1.4 deg heading spread at a fixed arc length",
    "A3 beyond 20 deg (self-collision): the corrections continue linearly with their last slopes",
)


def paper_target_dtheta(a3_deg: Any, rho: float = 0.5) -> Any:
    """The statement-fitted heading change per cycle (rad) at signed ``a3_deg`` (S1, S2)."""
    if not 0.0 <= rho <= 1.0:
        raise ValueError(f"saturation slope ratio must be in [0, 1], got {rho}")
    a = np.abs(np.asarray(a3_deg, dtype=float))
    c = 20.0 / (20.0 - 5.0 * (1.0 - rho))
    u = np.clip(a - 10.0, 0.0, 10.0)
    deg = c * (np.minimum(a, 10.0) + u - (1.0 - rho) * u**2 / 20.0) + c * rho * np.maximum(a - 20.0, 0.0)
    out = np.sign(np.asarray(a3_deg, dtype=float)) * np.radians(deg)
    return float(out) if out.ndim == 0 else out


def paper_target_curvature(a3_deg: Any, step_m: float, rho: float = 0.5) -> Any:
    """The statement-fitted curvature (1/m, signed) at ``a3_deg``: ``radians(c A3) / s0`` (S3, S4)."""
    c = 20.0 / (20.0 - 5.0 * (1.0 - rho))
    out = np.radians(c * np.asarray(a3_deg, dtype=float)) / step_m
    return float(out) if np.ndim(out) == 0 else out


def paper_default_library(sim: PrimitiveLibrary, rho: float = 0.5, sigma_dtheta_deg: float = 1.4,
                          gamma_bound_deg: float = 4.0, markers: MarkerModel | None = None,
                          sim_source: str = "") -> CalibrationResult:
    """The calibrated default from the seed paper's statements (:data:`PAPER_STATEMENTS`).

    A constraint fit, no invented data: over the simulated forward ``k1 = 0``
    primitives with ``0 < A3 <= 20`` deg, ``g`` is the monotone PCHIP through
    ``(dtheta_sim(A3), dtheta_target(A3))`` and ``h`` the one through
    ``(kappa_sim(A3), kappa_target(A3))`` (targets from S1-S4, the simulated
    values measured like the robot); gamma is moved into ``+-gamma_bound_deg``
    (S5); sigma is ``sigma_dtheta_deg`` at every A3. ``rho`` is the one shape
    parameter the paper leaves open (:data:`PAPER_NOT_DETERMINED`).

    Raises
    ------
    InputError
        The library lacks forward ``k1 = 0`` primitives at A3 = 0 and in (0, 20]
        deg, or its simulated heading change or curvature there is not positive
        and strictly increasing in A3 (no monotone map can carry it onto the
        paper's curves).
    """
    if not 0.0 <= rho < 1.0:
        raise InputError("paper_default_library", f"rho must be in [0, 1) (1 contradicts the paper's arc-length decay), got {rho}")
    src = sim_source or "library"
    mk = markers if markers is not None else marker_model_for(sim)
    T = sim.period_s
    fwd = sim.select(0.0, FORWARD)
    base = [p for p in fwd if 0.0 < p.a3_deg <= 20.0 + 1e-9]
    zero = [p for p in fwd if abs(p.a3_deg) < 1e-9]
    if not base or not zero:
        raise InputError(src, "needs forward k1 = 0 primitives at A3 = 0 and in (0, 20] deg to fit the paper's statements")
    sim_all = measure_library(sim, mk, T)
    x = np.array([sim_all[p.id].dtheta_rad for p in base])
    # curvature nodes: a simulated trial that turns but whose track the circle fit calls straight (a small
    # turn within the body's lateral wobble) carries no curvature information, as in the correction's fit
    ck = np.array([not sim_all[p.id].straight for p in base])
    xk = np.array([sim_all[p.id].curvature_per_m for p in base])[ck]
    for name, v in (("heading change", x), ("curvature", xk)):
        if np.any(v <= 0) or np.any(np.diff(v) <= 0):
            raise InputError(src, f"the simulated {name} of forward k1 = 0 is not positive and strictly increasing in "
                                  f"A3 over (0, 20] deg (got {np.round(v, 4).tolist()}): a monotone correction "
                                  "cannot map it onto the paper's curves")
    s0 = float(sim_all[zero[0].id].arc_length_m)
    a3 = np.array([p.a3_deg for p in base])
    y = np.atleast_1d(paper_target_dtheta(a3, rho))
    yk = np.atleast_1d(paper_target_curvature(a3, s0, rho))[ck]
    g = MonotoneOddMap("pchip", x_nodes=tuple(float(v) for v in x), y_nodes=tuple(float(v) for v in y))
    h = MonotoneOddMap("pchip", x_nodes=tuple(float(v) for v in xk), y_nodes=tuple(float(v) for v in yk))
    gam_sim = np.array([sim_all[p.id].gamma_rad for p in base])
    # clipped 0.01 deg inside the bound: the re-measured gamma lands within ~0.003 deg of its target, and the
    # statement is "under" the bound (a GM library's gamma far outside it is moved a long way)
    bound = max(math.radians(gamma_bound_deg) - math.radians(0.01), 0.0)
    dgam = np.clip(gam_sim, -bound, bound) - gam_sim
    sig = OddPiecewise((float(x[-1]),), (math.radians(sigma_dtheta_deg),), even=True)
    nil = OddPiecewise((float(x[-1]),), (0.0,), even=True)
    sc = SettingCorrection(g, h, OddPiecewise(tuple(float(v) for v in x), tuple(float(v) for v in dgam)),
                           sig, nil, nil, straight_step_ratio=1.0)
    sc = refine_transfer(sc, [(p, sim_all[p.id]) for p in base], mk, T)
    corr = Correction({}, sc, "paper-constraints")
    c = 20.0 / (20.0 - 5.0 * (1.0 - rho))
    prov = {
        "source": "calibrated",
        "created": _dt.datetime.now(_dt.UTC).date().isoformat(),
        "tool": TOOL,
        "fitted_to": "published statements of the seed paper (Flores, Chong, Soto, Goldman, 'Steering Elongate "
                     "Multi-legged Robots By Modulating Body Undulation Waves', Sec. V-A), not data: the paper "
                     "publishes no data table, so no measurement point was used or invented",
        "statements": [dict(st) for st in PAPER_STATEMENTS],
        "not_determined": list(PAPER_NOT_DETERMINED),
        "parameters": {"saturation_slope_ratio_rho": rho, "slope_c_deg_per_deg": c,
                       "straight_step_s0_m": s0, "curvature_slope_per_m_per_deg": math.radians(c) / s0,
                       "sigma_dtheta_deg": sigma_dtheta_deg, "gamma_bound_deg": gamma_bound_deg},
        "simulated_library": {"path": sim_source, "provenance": dict(sim.provenance)},
        "correction": corr.to_dict(),
        "measurement_method": "simulated library measured like the robot: noise-free head/tail marker tracks, "
                              "3 cycles, circle fit (docs/calibration.md)",
    }
    cal = apply_correction(sim, sim_all, corr, prov)
    cal_meas = measure_library(cal, mk, T, [cal.by_id(p.id) for p in zero + base])
    checks = library_checks(cal)
    got = np.array([cal_meas[p.id].dtheta_rad for p in base])
    gk = np.array([cal_meas[p.id].curvature_per_m for p in base])
    arcs = np.array([cal_meas[p.id].arc_length_m for p in base])
    lo = arcs[a3 <= 10.0 + 1e-9]
    hi = arcs[a3 > 10.0 + 1e-9]
    checks["paper"] = {
        "dtheta_at_20deg_deg": float(np.degrees(got[-1])) if math.isclose(a3[-1], 20.0) else None,
        "max_abs_dtheta_target_error_deg": float(np.degrees(np.max(np.abs(got - y)))),
        "max_abs_curvature_target_error_per_m": float(np.max(np.abs(gk[ck] - yk))),
        "max_abs_gamma_deg": float(np.degrees(np.max(np.abs([cal_meas[p.id].gamma_rad for p in base])))),
        "straight_step_m": float(cal_meas[zero[0].id].arc_length_m),
        "S4_arc_length_rel_spread_up_to_10deg": float(np.ptp(np.append(lo, s0)) / s0),
        "S4_arc_length_decays_after_10deg": bool(len(hi) > 0 and np.all(np.diff(hi) < 0) and hi[-1] < s0),
        "S7_heading_ratio_cal_over_sim_at_20deg": float(got[-1] / x[-1]),
        "S7_curvature_ratio_cal_over_sim_at_20deg": float(gk[-1] / xk[-1]),
        "arc_length_m": {f"{a:g}": float(v) for a, v in zip(a3, arcs, strict=True)},
    }
    cal = cal.with_primitives(cal.primitives, provenance={**prov, "checks": checks["paper"]})
    return CalibrationResult(cal, corr, (), (), tuple(sim_all[p.id] for p in base), tuple(cal_meas[p.id] for p in base),
                             (), (), {}, checks)
