"""Calibration end to end: measure, fit, correct, check, report (:func:`calibrate_library`).

Also the checks of a calibrated library (:func:`library_checks`: monotone in
A3, mirror symmetric) and the residual tables of the report.
"""
from __future__ import annotations

import logging
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from arcnav import se2
from arcnav.errors import InputError
from arcnav.primitives.calibration.correction import (
    Correction,
    apply_correction,
    corrected_primitive,
    fit_correction,
    measure_library,
    refine_transfer,
)
from arcnav.primitives.calibration.odd_maps import MODELS
from arcnav.primitives.library import Primitive, PrimitiveLibrary
from arcnav.primitives.measure import Measurement, TrialMeasurement
from arcnav.primitives.synthetic_tracks import (
    MarkerModel,
    marker_model_for,
    primitive_at,
)

__all__ = ["library_checks", "correction_items", "CalibrationResult", "calibrate_library"]

log = logging.getLogger(__name__)




def library_checks(library: PrimitiveLibrary, tol_rad: float = 1e-6) -> dict[str, Any]:
    """Monotonicity of dtheta and curvature in A3 and mirror symmetry, per ``(k1, direction)``."""
    out: dict[str, Any] = {}
    for k1 in library.k1_values():
        for d in library.directions():
            sel = library.select(k1, d)
            a = np.array([p.a3_deg for p in sel])
            dth = np.array([p.dtheta_rad for p in sel])
            kap = np.array([p.curvature_per_m for p in sel])
            sgn = 1.0 if np.sum(dth * a) >= 0 else -1.0
            mono_d = bool(np.all(np.diff(sgn * dth) >= -tol_rad))
            mono_k = bool(np.all(np.diff(sgn * kap) >= -tol_rad * 10))
            mirror = 0.0
            for p in sel:
                if abs(p.a3_deg) < 1e-9:  # A3 = 0 is not its own mirror (the mirror gait is half a cycle on)
                    continue
                q = [o for o in sel if math.isclose(o.a3_deg, -p.a3_deg, abs_tol=1e-9)]
                if q:
                    m = np.array([q[0].dx_m, -q[0].dy_m, -q[0].dtheta_rad])
                    mirror = max(mirror, float(np.max(np.abs(se2.relative(p.displacement, m)))))
            out[f"k1={k1:g},{d}"] = {"monotone_dtheta": mono_d, "monotone_curvature": mono_k,
                                      "mirror_max_error": mirror, "dtheta_sign": int(sgn)}
    return out


def _residual_rows(measurements: Sequence[Measurement], model_measured: Sequence[TrialMeasurement]) -> list[dict]:
    rows = []
    for m, c in zip(measurements, model_measured, strict=True):
        n_trials = max(m.n_trials, 1)
        se = lambda s, n=n_trials: max(s, 1e-12) / math.sqrt(n)  # noqa: E731
        rows.append({
            "a3_deg": m.a3_deg, "k1": m.k1, "direction": m.direction,
            "dtheta_rad": c.dtheta_rad - m.dtheta_rad,
            "curvature_per_m": c.curvature_per_m - m.curvature_per_m,
            "gamma_rad": c.gamma_rad - m.gamma_rad,
            "arc_length_m": c.arc_length_m - m.arc_length_m,
            "radius_m": None if (c.radius_m is None or m.radius_m is None) else c.radius_m - m.radius_m,
            "dtheta_z": (c.dtheta_rad - m.dtheta_rad) / se(m.dtheta_std_rad),
            "curvature_z": (c.curvature_per_m - m.curvature_per_m) / se(m.curvature_std_per_m),
        })
    return rows


def _rms(rows: list[dict], key: str) -> float | None:
    v = [r[key] for r in rows if r[key] is not None and math.isfinite(r[key])]
    return float(np.sqrt(np.mean(np.square(v)))) if v else None


def _summary(rows: list[dict]) -> dict[str, Any]:
    return {"rms_dtheta_rad": _rms(rows, "dtheta_rad"), "rms_curvature_per_m": _rms(rows, "curvature_per_m"),
            "rms_gamma_rad": _rms(rows, "gamma_rad"), "rms_arc_length_m": _rms(rows, "arc_length_m"),
            "rms_dtheta_z": _rms(rows, "dtheta_z"), "rms_curvature_z": _rms(rows, "curvature_z")}


def _measure_at(library: PrimitiveLibrary, measurements: Sequence[Measurement], markers: MarkerModel,
                period_s: float) -> list[TrialMeasurement]:
    prims = [primitive_at(library, m.a3_deg, m.k1, m.direction) for m in measurements]
    got = measure_library(library, markers, period_s, prims)
    return [got[p.id] for p in prims]


def _refined(corr: Correction, usable: Sequence[Measurement], at: Sequence[Primitive],
             sim_meas: Sequence[TrialMeasurement], mk: MarkerModel, T: float) -> Correction:
    """:func:`refine_transfer` for every setting's correction (pooled: at all measured settings)."""
    per = {}
    for key, c in correction_items(corr):
        nodes = [(p, s) for m, p, s in zip(usable, at, sim_meas, strict=True)
                 if key is None or (math.isclose(m.k1, key[0], abs_tol=1e-9) and m.direction == key[1])]
        per[key] = refine_transfer(c, nodes, mk, T)
    pooled = per.pop(None)
    return Correction(per, pooled, corr.model)


def correction_items(corr: Correction):
    """``[(key | None, SettingCorrection)]``: per-setting then the pooled one (key ``None``)."""
    return list(corr.per_setting.items()) + [(None, corr.pooled)]


@dataclass(frozen=True)
class CalibrationResult:
    """A calibrated library and everything the report needs."""

    library: PrimitiveLibrary
    correction: Correction
    measurements: tuple[Measurement, ...]
    unused: tuple[dict, ...]
    sim_at_measured: tuple[TrialMeasurement, ...]
    cal_at_measured: tuple[TrialMeasurement, ...]
    residuals: tuple[dict, ...]
    sim_residuals: tuple[dict, ...]
    candidates: Mapping[str, Any] = field(default_factory=dict)
    checks: Mapping[str, Any] = field(default_factory=dict)
    warnings: tuple[str, ...] = ()

    def fit_dict(self) -> dict[str, Any]:
        return {
            "model": self.correction.model,
            "correction": self.correction.to_dict(),
            "residuals": list(self.residuals),
            "residual_summary": _summary(list(self.residuals)),
            "simulation_residuals": list(self.sim_residuals),
            "simulation_residual_summary": _summary(list(self.sim_residuals)),
            "candidates": dict(self.candidates),
            "unused_measurements": list(self.unused),
            "warnings": list(self.warnings),
            "checks": dict(self.checks),
            "residual_convention": "model minus measurement, the model measured like the robot "
                                   "(noise-free marker tracks, same circle fit); *_z in standard errors",
        }


def calibrate_library(sim: PrimitiveLibrary, measurements: Sequence[Measurement], provenance: Mapping[str, Any],
                      model: str = "pchip", period_s: float | None = None, markers: MarkerModel | None = None,
                      compare_models: bool = True, source: str = "<measurements>") -> CalibrationResult:
    """Fit the correction of ``sim`` to ``measurements`` and build the calibrated library.

    Raises
    ------
    InputError (``source``)
        No measurement usable against this library (settings it does not have,
        A3 outside its range, or nothing that turns).
    """
    T = sim.period_s if period_s is None else float(period_s)
    mk = markers if markers is not None else marker_model_for(sim)
    usable, unused = [], []
    for m in measurements:
        sel = sim.select(m.k1, m.direction)
        if not sel:
            unused.append({**m.to_dict(), "reason": f"library has no primitives with k1={m.k1:g}, {m.direction}"})
        elif not (sel[0].a3_deg - 1e-9 <= m.a3_deg <= sel[-1].a3_deg + 1e-9):
            unused.append({**m.to_dict(), "reason": f"A3 outside the library range [{sel[0].a3_deg:g}, {sel[-1].a3_deg:g}]"})
        else:
            usable.append(m)
    if not usable:
        raise InputError(source, "no measurement matches the library's settings (k1, direction, A3 range)")
    sim_meas = _measure_at(sim, usable, mk, T)
    try:
        corr = fit_correction(usable, sim_meas, model)
    except ValueError as exc:
        raise InputError(source, f"cannot fit a correction: {exc}") from None
    at = [primitive_at(sim, m.a3_deg, m.k1, m.direction) for m in usable]
    corr = _refined(corr, usable, at, sim_meas, mk, T)
    sim_all = measure_library(sim, mk, T)
    cal = apply_correction(sim, sim_all, corr, provenance)
    cal_meas = _measure_at(cal, usable, mk, T)
    res = _residual_rows(usable, cal_meas)
    cands: dict[str, Any] = {}
    if compare_models:
        for other in MODELS:
            if other == model:
                cands[other] = _summary(res)
                continue
            try:
                c2 = _refined(fit_correction(usable, sim_meas, other), usable, at, sim_meas, mk, T)
            except ValueError:
                continue
            # only the primitives at the measured settings are needed to score a candidate
            fixed = [corrected_primitive(p, sm, *c2.for_setting(p.k1, p.direction)) for p, sm in zip(at, sim_meas, strict=True)]
            got = measure_library(sim, mk, T, fixed)
            cands[other] = _summary(_residual_rows(usable, [got[p.id] for p in fixed]))
    warn = []
    for m, sm in zip(usable, sim_meas, strict=True):
        se = m.dtheta_std_rad / math.sqrt(max(m.n_trials, 1))
        if abs(sm.dtheta_rad) > 1e-9 and sm.dtheta_rad * m.dtheta_rad < 0 and abs(m.dtheta_rad) > max(2 * se, math.radians(0.5)):
            warn.append(f"A3={m.a3_deg:g} k1={m.k1:g} {m.direction}: measured heading change "
                        f"{math.degrees(m.dtheta_rad):+.2f} deg/cycle has the opposite sign to the simulation's "
                        f"{math.degrees(sm.dtheta_rad):+.2f}: the calibrated library turns the measured way "
                        f"(if that is not what the robot did, check the sign convention of A3 in the tracks)")
    for w in warn:
        log.warning("%s: %s", source, w)
    return CalibrationResult(cal, corr, tuple(usable), tuple(unused), tuple(sim_meas), tuple(cal_meas), tuple(res),
                             tuple(_residual_rows(usable, sim_meas)), cands, library_checks(cal), tuple(warn))
