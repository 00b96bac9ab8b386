"""The correction of a simulated library onto measurements, and its application.

The simulated library is measured like the robot (:func:`measure_library`),
:func:`fit_correction` fits the odd monotone maps per ``(k1, direction)``
(:class:`SettingCorrection`, pooled over all settings as well:
:class:`Correction`), :func:`corrected_primitive` rebuilds one primitive from
the corrected arc, :func:`refine_transfer` closes the marker/body-frame gap
and :func:`apply_correction` corrects every primitive of a library
(the package doc, :mod:`arcnav.primitives.calibration`, gives the rules).
"""
from __future__ import annotations

import logging
import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from types import MappingProxyType
from typing import Any

import numpy as np
from numpy.typing import NDArray

from arcnav import se2
from arcnav.primitives.calibration.odd_maps import MODELS, MonotoneOddMap, OddPiecewise, fit_monotone_odd
from arcnav.primitives.control import BACKWARD, FORWARD
from arcnav.primitives.library import Primitive, PrimitiveLibrary, Sigma
from arcnav.primitives.measure import Measurement, MeasureOptions, TrialMeasurement, measure_trial
from arcnav.primitives.synthetic_tracks import (
    MarkerModel,
    arc_displacement,
    marker_model_for,
    primitive_trial,
    warp_poses,
)

__all__ = [
    "SettingCorrection", "Correction", "measure_library", "fit_correction", "corrected_primitive",
    "refine_transfer", "apply_correction",
]

log = logging.getLogger(__name__)




def _fwd(dtheta_sim: float, direction: str) -> float:
    """Forward-sense heading change: negated for a backward cycle (see ``SettingCorrection``)."""
    return -dtheta_sim if direction == BACKWARD else dtheta_sim


@dataclass(frozen=True)
class SettingCorrection:
    """Corrections of one ``(k1, direction)`` (or pooled), functions of the simulated values.

    dtheta : g, heading change per cycle (rad -> rad).
    curvature : h, marker-circle signed curvature (1/m -> 1/m).
    gamma_offset : dgamma(x) (rad), added to the simulated gamma, with ``x`` the *forward-sense*
        simulated heading change (``dtheta_sim``, negated for a backward cycle: reversing a cycle
        flips dtheta but keeps gamma, so gamma shifts are odd in A3 rather than in dtheta).
    sigma_dtheta, sigma_arc_rel, sigma_gamma : even functions of dtheta_sim: the trial
        standard deviations (rad, relative, rad).
    straight_step_ratio : measured / simulated arc length per cycle of the straight gait
        (``None`` when no straight gait was measured): used for primitives that do not turn
        in the simulation instead of the limit ``g'(0) / h'(0)``.
    measured : the measurements it was fitted to.
    arc_length_ratio, arc_ratio_below_rad : measured / simulated arc length per cycle as an
        even function of dtheta_sim, used instead of ``[g(x)/x] / [h(k)/k]`` for
        ``|dtheta_sim| <= arc_ratio_below_rad``: when some measured setting's curvature was not
        measurable (a trial too straight for the circle fit), up to that setting's simulated turn
        or the first one with a measured curvature, whichever is larger; there ``h`` is only
        extrapolated and says nothing (a robot whose arcs are too wide for the circle fit still
        has a measured arc length). ``inf`` when no curvature was measured at all.
    """

    dtheta: MonotoneOddMap
    curvature: MonotoneOddMap
    gamma_offset: OddPiecewise
    sigma_dtheta: OddPiecewise
    sigma_arc_rel: OddPiecewise
    sigma_gamma: OddPiecewise
    straight_step_ratio: float | None = None
    measured: tuple[tuple[float, float, str], ...] = ()
    transfer_curvature: OddPiecewise | None = None
    transfer_gamma: OddPiecewise | None = None
    arc_length_ratio: OddPiecewise | None = None
    arc_ratio_below_rad: float = 0.0

    def arc_ratio(self, dtheta_sim: float, curvature_sim: float) -> float:
        """Calibrated / simulated arc length per cycle: ``[g(x)/x] / ([h(k)/k] f(x))``.

        ``f`` is the marker-to-body transfer factor (1 unless refined, see
        :func:`refine_transfer`).
        """
        if abs(dtheta_sim) < 1e-9 and self.straight_step_ratio is not None:
            return float(self.straight_step_ratio)
        if (self.arc_length_ratio is not None and self.arc_length_ratio.x_nodes
                and abs(dtheta_sim) <= self.arc_ratio_below_rad + 1e-12):
            return float(self.arc_length_ratio(dtheta_sim))
        # |g(x)/x| / |h(k)/k|: when the measurement turns the other way both maps reverse the sense
        # (g(x)/x and h(k)/k both negative); the arc length keeps its sign
        rg = abs(float(self.dtheta.ratio(dtheta_sim)))
        rh = abs(float(self.curvature.ratio(curvature_sim)))
        if self.transfer_curvature is not None and self.transfer_curvature.x_nodes:
            rh *= float(self.transfer_curvature(dtheta_sim))
        return rg / rh if rh > 1e-12 else 1.0

    def gamma_shift(self, dtheta_sim: float, direction: str = FORWARD) -> float:
        """Added to the simulated body gamma: ``dgamma(x)`` plus the transfer term (``x`` forward-sense)."""
        x = _fwd(dtheta_sim, direction)
        d = float(self.gamma_offset(x))
        if self.transfer_gamma is not None:
            d += float(self.transfer_gamma(x))
        return d

    def to_dict(self) -> dict[str, Any]:
        return {"straight_step_ratio": self.straight_step_ratio,
                "arc_length_ratio": None if self.arc_length_ratio is None else self.arc_length_ratio.to_dict(),
                "arc_ratio_below_rad": self.arc_ratio_below_rad if math.isfinite(self.arc_ratio_below_rad) else None,
                "transfer_curvature": None if self.transfer_curvature is None else self.transfer_curvature.to_dict(),
                "transfer_gamma_rad": None if self.transfer_gamma is None else self.transfer_gamma.to_dict(),
                "straight_step_limit_ratio": (abs(self.dtheta.slope0() / self.curvature.slope0())
                                              if abs(self.curvature.slope0()) > 1e-12 else None),
                "dtheta": self.dtheta.to_dict(), "curvature": self.curvature.to_dict(),
                "gamma_offset": self.gamma_offset.to_dict(), "sigma_dtheta_rad": self.sigma_dtheta.to_dict(),
                "sigma_arc_length_rel": self.sigma_arc_rel.to_dict(), "sigma_gamma_rad": self.sigma_gamma.to_dict(),
                "measured": [{"a3_deg": a, "k1": k, "direction": d} for a, k, d in self.measured]}


@dataclass(frozen=True)
class Correction:
    """Per-``(k1, direction)`` corrections plus the pooled fallback."""

    per_setting: Mapping[tuple[float, str], SettingCorrection]
    pooled: SettingCorrection
    model: str

    def __post_init__(self) -> None:
        object.__setattr__(self, "per_setting", MappingProxyType(dict(self.per_setting)))

    def for_setting(self, k1: float, direction: str) -> tuple[SettingCorrection, str]:
        for (k, d), c in self.per_setting.items():
            if math.isclose(k, k1, abs_tol=1e-9) and d == direction:
                return c, f"k1={k:g},{d}"
        return self.pooled, "pooled"

    def to_dict(self) -> dict[str, Any]:
        return {"model": self.model,
                "per_setting": {f"k1={k:g},{d}": c.to_dict() for (k, d), c in self.per_setting.items()},
                "pooled": self.pooled.to_dict()}


def measure_library(library: PrimitiveLibrary, markers: MarkerModel | None = None, period_s: float | None = None,
                    primitives: Iterable[Primitive] | None = None, n_cycles: int = 3,
                    frames_per_cycle: int = 30) -> dict[str, TrialMeasurement]:
    """Measure primitives like the robot: noise-free marker tracks through :func:`measure_trial`.

    Two differences from a robot trial, both because the track is exact: the
    straightness threshold is ``1e-7`` rad instead of the noise-driven 3 deg,
    and dtheta is the paper's literal (final - initial) / cycles
    (``dtheta_method="endpoint"``, exact for whole noise-free cycles; the
    harmonic fit would leave a ~0.01 deg bias from a GM body's non-sinusoidal
    heading wobble).

    Returns ``{primitive id: TrialMeasurement}`` (``n_cycles`` cycles each).
    """
    T = library.period_s if period_s is None else period_s
    mk = markers if markers is not None else marker_model_for(library)
    # Same method as for the robot, but a noise-free track has no noise floor: only a cycle that
    # does not turn at all is straight.
    opt = MeasureOptions(period_s=T, min_turn_rad=1e-7, dtheta_method="endpoint")
    prims = library.primitives if primitives is None else tuple(primitives)
    return {p.id: measure_trial(primitive_trial(p, T, mk, n_cycles, frames_per_cycle), opt) for p in prims}


def _weights(std: NDArray[np.float64], n: NDArray[np.float64], floor: float) -> NDArray[np.float64]:
    s = np.maximum(np.asarray(std, dtype=float), floor)
    return np.asarray(n, dtype=float) / s**2


def _setting_correction(rows: list[tuple[Measurement, TrialMeasurement]], model: str) -> SettingCorrection:
    m = [r[0] for r in rows]
    s = [r[1] for r in rows]
    n = np.array([x.n_trials for x in m], dtype=float)
    x_dth = np.array([x.dtheta_rad for x in s])
    y_dth = np.array([x.dtheta_rad for x in m])
    std_dth = np.array([x.dtheta_std_rad for x in m])
    # Curvature: settings where some trial was too straight for a circle carry no curvature
    # information (their zeros would pull h to 0 while dtheta is not): left out of h.
    ck = np.array([x.n_straight == 0 or abs(b.dtheta_rad) < 1e-9 for x, b in zip(m, s, strict=True)])
    x_k = np.array([x.curvature_per_m for x in s])[ck]
    y_k = np.array([x.curvature_per_m for x in m])[ck]
    std_k = np.array([x.curvature_std_per_m for x in m])[ck]
    floor_dth = math.radians(0.25)
    floor_k = 0.02 * max(float(np.max(np.abs(y_k), initial=0.0)), 1e-3)
    g = fit_monotone_odd(x_dth, y_dth, _weights(std_dth, n, floor_dth), model)
    # where a setting's curvature could not be measured, h says nothing: the arc length follows the measured one
    arc_sim = np.array([b.arc_length_m for b in s])
    ok = arc_sim > 1e-9
    arc_meas = OddPiecewise.fit(x_dth[ok], np.array([a.arc_length_m for a in m])[ok] / arc_sim[ok], n[ok], even=True)
    unmeasured = np.abs(x_dth[~ck])
    below = 0.0
    if unmeasured.size:   # up to the next setting whose curvature was measured, h is only an extrapolation
        top = float(unmeasured.max())
        beyond = np.abs(x_dth[ck])[np.abs(x_dth[ck]) > top + 1e-12]
        below = float(beyond.min()) if beyond.size else math.inf
    try:
        h = fit_monotone_odd(x_k, y_k, _weights(std_k, n[ck], floor_k), model)
    except ValueError:
        h = MonotoneOddMap("identity", sense=g.sense)
        below = math.inf
    x_fwd = np.array([_fwd(b.dtheta_rad, a.direction) for a, b in zip(m, s, strict=True)])
    dg = OddPiecewise.fit(x_fwd, np.array([a.gamma_rad - b.gamma_rad for a, b in zip(m, s, strict=True)]), n)
    sd = OddPiecewise.fit(x_dth, std_dth, n, even=True)
    arc = np.array([x.arc_length_m for x in m])
    sa = OddPiecewise.fit(x_dth, np.array([x.arc_length_std_m for x in m]) / np.maximum(arc, 1e-9), n, even=True)
    sg = OddPiecewise.fit(x_dth, np.array([x.gamma_std_rad for x in m]), n, even=True)
    straight = [(a, b) for a, b in zip(m, s, strict=True) if abs(b.dtheta_rad) < 1e-9 and b.arc_length_m > 0]
    ratio = None
    if straight:
        w = np.array([a.n_trials for a, _ in straight], dtype=float)
        ratio = float(np.sum(w * [a.arc_length_m / b.arc_length_m for a, b in straight]) / np.sum(w))
    return SettingCorrection(g, h, dg, sd, sa, sg, ratio, tuple(x.key for x in m), arc_length_ratio=arc_meas,
                             arc_ratio_below_rad=below if below > 1e-9 else 0.0)


def fit_correction(measurements: Sequence[Measurement], sim_measured: Sequence[TrialMeasurement],
                   model: str = "pchip") -> Correction:
    """Fit the corrections from measurements and the like-with-like simulated measurements (same order).

    Raises
    ------
    ValueError
        When no measured setting turns in the simulation (nothing to fit).
    """
    if model not in MODELS:
        raise ValueError(f"unknown model {model!r}; one of {MODELS}")
    rows = list(zip(measurements, sim_measured, strict=True))
    groups: dict[tuple[float, str], list] = {}
    for r in rows:
        groups.setdefault((r[0].k1, r[0].direction), []).append(r)
    pooled = _setting_correction(rows, model)
    per = {}
    for key, rs in groups.items():
        try:
            per[key] = _setting_correction(rs, model)
        except ValueError:
            log.info("setting k1=%g %s has no turning measurement: using the pooled correction", *key)
    return Correction(per, pooled, model)


def _sigma_from(dtheta: float, arc: float, gamma: float, direction: str,
                s_dth: float, s_arc: float, s_gam: float) -> Sigma:
    """Propagate (dtheta, arc length, gamma) standard deviations to the displacement (first order)."""
    base = arc_displacement(arc, dtheta, gamma, direction)
    J = np.zeros((2, 3))
    for j, (d, eps) in enumerate(((np.array([1.0, 0, 0]), 1e-6), (np.array([0, 1.0, 0]), 1e-6 * max(arc, 1e-3)),
                                  (np.array([0, 0, 1.0]), 1e-6))):
        q = np.array([dtheta, arc, gamma]) + eps * d
        J[:, j] = (arc_displacement(q[1], q[0], q[2], direction)[:2] - base[:2]) / eps
    var = (J**2) @ np.array([s_dth**2, s_arc**2, s_gam**2])
    return Sigma(float(math.sqrt(var[0])), float(math.sqrt(var[1])), float(s_dth))


def corrected_primitive(p: Primitive, sim: TrialMeasurement, corr: SettingCorrection, setting: str) -> Primitive:
    """One primitive with the correction applied (see the module docstring)."""
    x = p.dtheta_rad
    dth = float(corr.dtheta(x))
    arc = p.arc_length_m * corr.arc_ratio(x, sim.curvature_per_m)
    gam = float(se2.wrap_angle(p.gamma_rad + corr.gamma_shift(x, p.direction)))
    end = arc_displacement(arc, dth, gam, p.direction)
    sig = _sigma_from(dth, arc, gam, p.direction, float(corr.sigma_dtheta(x)),
                      float(corr.sigma_arc_rel(x)) * arc, float(corr.sigma_gamma(x)))
    extra = dict(p.extra)
    extra.pop("marker", None)  # the simulated marker numbers no longer describe this cycle
    extra["calibration"] = {"setting": setting, "sim_dtheta_rad": p.dtheta_rad, "sim_radius_m": p.radius_m,
                            "sim_gamma_rad": p.gamma_rad, "sim_arc_length_m": p.arc_length_m}
    return Primitive.from_displacement(p.id, p.a3_deg, p.k1, p.direction, warp_poses(p.poses, end), sigma=sig,
                                       extra=extra)


def _fold_nodes(x: Sequence[float] | NDArray[np.float64], v: Sequence[float] | NDArray[np.float64],
                odd: bool) -> tuple[tuple[float, ...], tuple[float, ...]]:
    """Fold ``(x, v)`` onto ``|x|`` (``v`` sign-flipped when ``odd``) and average equal ``|x|``."""
    acc: dict[float, list[float]] = {}
    for xi, vi in zip(x, v, strict=True):
        if abs(xi) < 1e-9:
            continue
        acc.setdefault(round(abs(xi), 12), []).append(math.copysign(1.0, xi) * vi if odd else vi)
    keys = sorted(acc)
    return tuple(keys), tuple(float(np.mean(acc[k])) for k in keys)


def refine_transfer(corr: SettingCorrection, nodes: Sequence[tuple[Primitive, TrialMeasurement]],
                    markers: MarkerModel, period_s: float, iterations: int = 4) -> SettingCorrection:
    """Make the calibrated primitives *measure* as the correction intends (fixed point).

    The correction is fitted in marker space (circle of the marker midpoint,
    tail-to-head heading) but applied to the body-frame primitive; for a
    chain whose markers do not sit on the body axis (a GM robot) the two
    differ, and the difference changes with the radius. At each node (a
    simulated primitive and its like-with-like measurement) this iterates a
    body curvature factor ``f(x)`` and a gamma term until the re-measured
    calibrated primitive has the target marker curvature ``h(kappa_sim)`` and
    gamma ``gamma_sim + dgamma(x)``. A no-op (``f = 1``, term 0 to rounding)
    when markers sit on the body axis, as for the analytic libraries.
    """
    nodes = [(p, m) for p, m in nodes if abs(p.dtheta_rad) > 1e-9 and not m.straight]
    if not nodes:
        return corr
    from dataclasses import replace  # noqa: PLC0415

    x = [p.dtheta_rad for p, _ in nodes]
    k_t = [float(corr.curvature(m.curvature_per_m)) for _, m in nodes]
    g_t = [m.gamma_rad + float(corr.gamma_offset(_fwd(p.dtheta_rad, p.direction))) for p, m in nodes]
    xg = [_fwd(p.dtheta_rad, p.direction) for p, _ in nodes]
    f = np.ones(len(nodes))
    d = np.zeros(len(nodes))
    cur = corr
    for _ in range(iterations):
        fixed = [corrected_primitive(p, m, cur, "refine") for p, m in nodes]
        opt = MeasureOptions(period_s=period_s, min_turn_rad=1e-7, dtheta_method="endpoint")
        got = [measure_trial(primitive_trial(q, period_s, markers), opt) for q in fixed]
        for i, g in enumerate(got):
            if g.straight or abs(g.curvature_per_m) < 1e-12 or abs(k_t[i]) < 1e-12:
                continue
            f[i] *= k_t[i] / g.curvature_per_m
            d[i] += float(se2.wrap_angle(g_t[i] - g.gamma_rad))
        fx, fv = _fold_nodes(x, f, odd=False)
        dx, dv = _fold_nodes(xg, d, odd=True)
        cur = replace(corr, transfer_curvature=OddPiecewise(fx, fv, even=True), transfer_gamma=OddPiecewise(dx, dv))
    return cur


def apply_correction(library: PrimitiveLibrary, sim_measured: Mapping[str, TrialMeasurement], correction: Correction,
                     provenance: Mapping[str, Any]) -> PrimitiveLibrary:
    """The calibrated library: every primitive corrected; ``provenance`` replaces the simulated one."""
    out = []
    for p in library.primitives:
        corr, setting = correction.for_setting(p.k1, p.direction)
        out.append(corrected_primitive(p, sim_measured[p.id], corr, setting))
    return library.with_primitives(out, provenance=provenance)
