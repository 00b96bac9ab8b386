"""Calibrate a simulated primitive library to measured (or published) arcs.

The simulated library is first measured *like the robot is measured*: each
primitive is repeated for three cycles, its head and tail markers are tracked
(noise-free, with the library's own marker model, see
:func:`arcnav.primitives.synthetic_tracks.marker_model_for`) and the same
:func:`arcnav.primitives.measure.measure_trial` gives its circle radius,
heading change, gamma and arc length. The correction then maps these
simulated curves onto the measured ones:

* heading change ``dtheta_cal = g(dtheta_sim)`` and marker curvature
  ``kappa_cal = h(kappa_sim)`` with ``g`` and ``h`` **odd** and **monotone
  non-decreasing** (:class:`MonotoneOddMap`; default a weighted isotonic
  regression through the measured means, interpolated by a monotone PCHIP and
  mirrored; or a parametric ``c1 x + c2 s tanh(x / s)``, or a plain scale);
* ``gamma_cal = gamma_sim + dgamma(x)`` with ``dgamma`` odd, piecewise
  linear through the measured offsets, ``x`` the forward-sense simulated
  heading change (negated for backward cycles);
* each primitive is rebuilt from (arc length, dtheta, gamma): the arc length
  scales by ``[g(x)/x] / [h(k)/k]`` (so ``r dtheta`` stays consistent with
  both corrections; a cycle that does not turn in the simulation takes the
  measured straight step when there is one), the displacement is the arc's
  (:func:`~arcnav.primitives.synthetic_tracks.arc_displacement`), and the
  poses are warped to it keeping the simulated wobble
  (:func:`~arcnav.primitives.synthetic_tracks.warp_poses`);
* ``sigma``: the measured trial-to-trial standard deviations of dtheta, arc
  length and gamma, interpolated over ``|dtheta_sim|`` and propagated through
  the arc displacement's Jacobian to ``(dx, dy)``.

The maps are fitted between marker measurements and applied to body-frame
primitives; :func:`refine_transfer` closes that gap by a short fixed-point
iteration, so the calibrated library, measured like the robot, reproduces
the fitted marker values.

Every A3 of the library is corrected, not only the measured ones: ``g``,
``h``, ``dgamma`` are functions of the *simulated* value, so the simulation's
shape interpolates between measured amplitudes and carries the correction to
``k1`` values and directions without measurements (per ``(k1, direction)``
maps where that setting was measured, else maps pooled over all
measurements). Since ``g``/``h`` are odd and monotone, a mirror-symmetric,
monotone simulation stays mirror-symmetric and monotone.

:func:`paper_default_library` builds the shipped default from the seed
paper's published statements (a constraint fit, no invented data points);
:func:`physical_fit` fits the GM model's uncertain parameters instead.
"""
from __future__ import annotations

import datetime as _dt
import logging
import math
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.interpolate import PchipInterpolator
from scipy.optimize import least_squares

from arcnav import se2
from arcnav.errors import InputError
from arcnav.primitives.library import Primitive, PrimitiveLibrary, Sigma
from arcnav.primitives.measure import Measurement, MeasureOptions, TrialMeasurement, measure_trial
from arcnav.primitives.synthetic_tracks import (
    MarkerModel,
    arc_displacement,
    marker_model_for,
    primitive_at,
    primitive_trial,
    warp_poses,
)

__all__ = [
    "MODELS", "MonotoneOddMap", "fit_monotone_odd", "OddPiecewise", "SettingCorrection", "Correction",
    "measure_library", "fit_correction", "apply_correction", "calibrate_library", "CalibrationResult",
    "paper_default_library", "PAPER_STATEMENTS", "physical_fit", "library_checks",
]

log = logging.getLogger(__name__)

MODELS = ("pchip", "tanh", "linear")
TOOL = "arcnav 0.1 calibrate"


# -- monotone odd maps --------------------------------------------------------

def _pava(y: NDArray[np.float64], w: NDArray[np.float64]) -> NDArray[np.float64]:
    """Weighted isotonic (non-decreasing) regression, pool-adjacent-violators."""
    vals, wts, cnt = [], [], []
    for yi, wi in zip(y, w, strict=True):
        vals.append(float(yi))
        wts.append(float(wi))
        cnt.append(1)
        while len(vals) > 1 and vals[-2] > vals[-1]:
            v2, w2, c2 = vals.pop(), wts.pop(), cnt.pop()
            v1, w1, c1 = vals.pop(), wts.pop(), cnt.pop()
            vals.append((v1 * w1 + v2 * w2) / (w1 + w2))
            wts.append(w1 + w2)
            cnt.append(c1 + c2)
    return np.repeat(vals, cnt)


@dataclass(frozen=True)
class MonotoneOddMap:
    """An odd, monotone map ``g(x) = sense sign(x) G(|x|)``, ``G(0) = 0``, ``G`` non-decreasing.

    ``sense`` is ``+1`` (``g`` non-decreasing: the measurement turns the way the
    simulation does) or ``-1`` (``g`` non-increasing: the measured turning has the
    opposite sign to the simulated one, e.g. a robot for which ``A3 > 0`` turns
    CW while the model says CCW). It is fitted, never assumed.

    ``kind``:

    * ``"identity"``: ``G(u) = u``;
    * ``"linear"``: ``G(u) = c u`` (``params = (c,)``);
    * ``"tanh"``: ``G(u) = c1 u + c2 s tanh(u / s)`` (``params = (c1, c2, s)``, all >= 0);
    * ``"pchip"``: monotone PCHIP through ``(0, 0)`` and the nodes ``(x_nodes, y_nodes)``
      (non-decreasing), mirrored; beyond the last node linear with the last chord's slope.
    """

    kind: str
    params: tuple[float, ...] = ()
    x_nodes: tuple[float, ...] = ()
    y_nodes: tuple[float, ...] = ()
    sense: int = 1

    def __post_init__(self) -> None:
        if self.sense not in (1, -1):
            raise ValueError(f"sense must be 1 or -1, got {self.sense!r}")

    def _G(self, u: NDArray[np.float64]) -> NDArray[np.float64]:
        if self.kind == "identity":
            return u.copy()
        if self.kind == "linear":
            return self.params[0] * u
        if self.kind == "tanh":
            c1, c2, s = self.params
            return c1 * u + c2 * s * np.tanh(u / s)
        if self.kind == "pchip":
            xn = np.array((0.0,) + self.x_nodes)
            yn = np.array((0.0,) + self.y_nodes)
            if len(xn) == 1:
                return np.zeros_like(u)
            xs = np.concatenate([-xn[:0:-1], xn])
            ys = np.concatenate([-yn[:0:-1], yn])
            f = PchipInterpolator(xs, ys, extrapolate=False)
            out = np.asarray(f(np.minimum(u, xn[-1])), dtype=float)
            slope = (yn[-1] - yn[-2]) / (xn[-1] - xn[-2])
            return np.where(u > xn[-1], yn[-1] + slope * (u - xn[-1]), out)
        raise ValueError(f"unknown map kind {self.kind!r}")

    def __call__(self, x: Any) -> Any:
        a = np.asarray(x, dtype=float)
        out = self.sense * np.sign(a) * self._G(np.abs(a))
        return float(out) if out.ndim == 0 else out

    def slope0(self) -> float:
        """``g'(0)`` (the limit of ``g(x) / x``; negative when ``sense`` is -1)."""
        if self.kind == "identity":
            return float(self.sense)
        if self.kind == "linear":
            return self.sense * float(self.params[0])
        if self.kind == "tanh":
            return self.sense * float(self.params[0] + self.params[1])
        if not self.x_nodes:
            return 0.0
        h = 1e-6 * self.x_nodes[0]
        return self.sense * float(self._G(np.array([h]))[0] / h)

    def ratio(self, x: Any) -> Any:
        """``g(x) / x`` with its limit ``g'(0)`` at ``x = 0``."""
        a = np.asarray(x, dtype=float)
        small = np.abs(a) < 1e-12
        safe = np.where(small, 1.0, a)
        out = np.where(small, self.slope0(), np.asarray(self(safe)) / safe)
        return float(out) if out.ndim == 0 else out

    def to_dict(self) -> dict[str, Any]:
        d: dict[str, Any] = {"kind": self.kind, "sense": self.sense}
        if self.params:
            d["params"] = list(self.params)
        if self.x_nodes:
            d["x_nodes"] = list(self.x_nodes)
            d["y_nodes"] = list(self.y_nodes)
        return d

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> MonotoneOddMap:
        return cls(str(d["kind"]), tuple(d.get("params", ())), tuple(d.get("x_nodes", ())), tuple(d.get("y_nodes", ())),
                   int(d.get("sense", 1)))


def _fold(x: NDArray[np.float64], y: NDArray[np.float64], w: NDArray[np.float64]):
    """Odd symmetry: map points to ``(|x|, sign(x) y)``; drop ``|x| <= 1e-9`` (a simulated cycle that does
    not turn carries no information about an odd map: a measured drift there cannot be represented)."""
    x, y, w = (np.asarray(v, dtype=float) for v in (x, y, w))
    keep = np.abs(x) > 1e-9  # the library's "straight" threshold
    return np.abs(x[keep]), np.sign(x[keep]) * y[keep], w[keep]


def fit_monotone_odd(x: Sequence[float], y: Sequence[float], w: Sequence[float], kind: str = "pchip") -> MonotoneOddMap:
    """Fit an odd monotone map ``y ~ g(x)`` by weighted least squares.

    The map's sense comes from the data: ``-1`` (non-increasing) when the
    weighted correlation of the folded points is negative (the measurement
    turns the other way than the simulation), else ``+1``; the fit is then of
    ``sense * y`` by a non-decreasing ``G``.

    Parameters
    ----------
    x : (K,) simulated values; y : (K,) measured values; w : (K,) weights (> 0).
    kind : ``"pchip"`` | ``"tanh"`` | ``"linear"``.

    Raises
    ------
    ValueError
        No point with ``x != 0``.
    """
    X, Y, W = _fold(np.asarray(x), np.asarray(y), np.asarray(w))
    if len(X) == 0:
        raise ValueError("no measurement where the simulation turns: nothing to fit")
    sense = -1 if float(np.sum(W * X * Y)) < 0 else 1
    fitted = _fit_nondecreasing(X, sense * Y, W, kind)
    return fitted if sense == 1 else MonotoneOddMap(fitted.kind, fitted.params, fitted.x_nodes, fitted.y_nodes, -1)


def _fit_nondecreasing(X: NDArray[np.float64], Y: NDArray[np.float64], W: NDArray[np.float64], kind: str) -> MonotoneOddMap:
    """``G`` non-decreasing with ``G(0) = 0`` fitted to folded points ``(X > 0, Y)``."""
    if kind == "linear":
        c = max(float(np.sum(W * X * Y) / np.sum(W * X * X)), 0.0)
        return MonotoneOddMap("linear", (c,))
    if kind == "tanh":
        c_lin = max(float(np.sum(W * X * Y) / np.sum(W * X * X)), 1e-9)
        if len(X) < 3:
            return MonotoneOddMap("linear", (c_lin,))
        xm = float(X.max())
        sw = np.sqrt(W)

        def res(q: NDArray[np.float64]) -> NDArray[np.float64]:
            c1, c2, s = q
            return sw * (c1 * X + c2 * s * np.tanh(X / s) - Y)

        best = None
        for s0 in (0.5 * xm, xm, 3 * xm):
            sol = least_squares(res, np.array([0.2 * c_lin, 0.8 * c_lin, s0]),
                                bounds=([0.0, 0.0, xm / 50], [np.inf, np.inf, 100 * xm]))
            if best is None or sol.cost < best.cost:
                best = sol
        return MonotoneOddMap("tanh", tuple(float(v) for v in best.x))
    if kind != "pchip":
        raise ValueError(f"unknown model {kind!r}; one of {MODELS}")
    # merge equal |x| (e.g. +A3 and -A3 of a symmetric simulation)
    ux, uy, uw = _merge_equal_x(X, Y, W)
    # isotonic with the anchor G(0) = 0 (heavy weight) so that G stays >= 0
    yy = _pava(np.array([0.0] + uy), np.array([1e12] + uw))[1:]
    return MonotoneOddMap("pchip", x_nodes=tuple(float(v) for v in ux), y_nodes=tuple(float(v) for v in yy))


def _merge_equal_x(X: Any, Y: Any, W: Any) -> tuple[list[float], list[float], list[float]]:
    """Sort by ``X`` and merge equal ``X`` (relative 1e-9) into their weighted mean ``Y``, summed ``W``."""
    order = np.argsort(X, kind="stable")
    ux: list[float] = []
    uy: list[float] = []
    uw: list[float] = []
    for xi, yi, wi in zip(X[order], Y[order], W[order], strict=True):
        if ux and abs(xi - ux[-1]) <= 1e-9 * max(1.0, abs(xi)):
            uy[-1] = (uy[-1] * uw[-1] + yi * wi) / (uw[-1] + wi)
            uw[-1] += wi
        else:
            ux.append(float(xi))
            uy.append(float(yi))
            uw.append(float(wi))
    return ux, uy, uw


@dataclass(frozen=True)
class OddPiecewise:
    """Odd piecewise-linear function ``f(x) = sign(x) F(|x|)``, ``F(0) = 0``, constant beyond the nodes."""

    x_nodes: tuple[float, ...] = ()
    y_nodes: tuple[float, ...] = ()
    even: bool = False

    def __call__(self, x: Any) -> Any:
        a = np.asarray(x, dtype=float)
        if not self.x_nodes:
            out = np.zeros_like(a)
        else:
            xn = np.array(self.x_nodes)
            yn = np.array(self.y_nodes)
            if not self.even:
                xn, yn = np.concatenate([[0.0], xn]), np.concatenate([[0.0], yn])
            F = np.interp(np.abs(a), xn, yn)
            out = F if self.even else np.sign(a) * F
        return float(out) if out.ndim == 0 else out

    def to_dict(self) -> dict[str, Any]:
        return {"kind": "even-piecewise-linear" if self.even else "odd-piecewise-linear",
                "x_nodes": list(self.x_nodes), "y_nodes": list(self.y_nodes)}

    @classmethod
    def fit(cls, x: Sequence[float], y: Sequence[float], w: Sequence[float], even: bool = False) -> OddPiecewise:
        xa, ya, wa = (np.asarray(v, dtype=float) for v in (x, y, w))
        if even:
            X, Y, W = np.abs(xa), ya, wa
        else:
            X, Y, W = _fold(xa, ya, wa)
        if len(X) == 0:
            return cls((), (), even)
        ux, uy, uw = _merge_equal_x(X, Y, W)
        return cls(tuple(ux), tuple(uy), even)


# -- the correction -----------------------------------------------------------

def _fwd(dtheta_sim: float, direction: str) -> float:
    """Forward-sense heading change: negated for a backward cycle (see ``SettingCorrection``)."""
    return -dtheta_sim if direction == "backward" else dtheta_sim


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

    def gamma_shift(self, dtheta_sim: float, direction: str = "forward") -> float:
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


def _fold_nodes(x: Sequence[float], v: Sequence[float], odd: bool) -> tuple[tuple[float, ...], tuple[float, ...]]:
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


# -- checks and residuals ----------------------------------------------------------

def library_checks(library: PrimitiveLibrary, tol_rad: float = 1e-6) -> dict[str, Any]:
    """Monotonicity of dtheta and curvature in A3 and mirror symmetry, per ``(k1, direction)``."""
    out: dict[str, Any] = {}
    for k1 in library.k1_values():
        for d in library.directions():
            sel = library.select(k1, d)
            a = np.array([p.a3_deg for p in sel])
            dth = np.array([p.dtheta_rad for p in sel])
            kap = np.array([0.0 if p.radius_m is None else math.copysign(1.0 / p.radius_m, p.dtheta_rad) for p in sel])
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


# -- the shipped default from the paper's statements ------------------------------------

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
        raise InputError("--saturation-slope-ratio", f"must be in [0, 1) (1 contradicts the paper's arc-length decay), got {rho}")
    src = sim_source or "--library"
    mk = markers if markers is not None else marker_model_for(sim)
    T = sim.period_s
    fwd = sim.select(0.0, "forward")
    base = [p for p in fwd if 0.0 < p.a3_deg <= 20.0 + 1e-9]
    zero = [p for p in fwd if abs(p.a3_deg) < 1e-9]
    if not base or not zero:
        raise InputError(src, "needs forward k1 = 0 primitives at A3 = 0 and in (0, 20] deg to fit the paper's statements")
    sim_all = measure_library(sim, mk, T)
    x = np.array([sim_all[p.id].dtheta_rad for p in base])
    xk = np.array([sim_all[p.id].curvature_per_m for p in base])
    for name, v in (("heading change", x), ("curvature", xk)):
        if np.any(v <= 0) or np.any(np.diff(v) <= 0):
            raise InputError(src, f"the simulated {name} of forward k1 = 0 is not positive and strictly increasing in "
                                  f"A3 over (0, 20] deg (got {np.round(v, 4).tolist()}): a monotone correction "
                                  "cannot map it onto the paper's curves")
    s0 = float(sim_all[zero[0].id].arc_length_m)
    a3 = np.array([p.a3_deg for p in base])
    y = np.atleast_1d(paper_target_dtheta(a3, rho))
    yk = np.atleast_1d(paper_target_curvature(a3, s0, rho))
    g = MonotoneOddMap("pchip", x_nodes=tuple(float(v) for v in x), y_nodes=tuple(float(v) for v in y))
    h = MonotoneOddMap("pchip", x_nodes=tuple(float(v) for v in xk), y_nodes=tuple(float(v) for v in yk))
    gam_sim = np.array([sim_all[p.id].gamma_rad for p in base])
    bound = math.radians(gamma_bound_deg)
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
        "max_abs_curvature_target_error_per_m": float(np.max(np.abs(gk - yk))),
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


# -- physical fit ------------------------------------------------------------------------

def physical_fit(sim: PrimitiveLibrary, measurements: Sequence[Measurement], plain: CalibrationResult | None = None,
                 grid: Mapping[str, Sequence[Any]] | None = None, steps_per_cycle: int = 180,
                 refine: bool = True, progress: Callable[[int, int], None] | None = None,
                 markers: MarkerModel | None = None) -> dict[str, Any]:
    """Fit the GM model's uncertain gait parameters to the measurements.

    A coarse grid over ``body_leg_phase_rad``, ``duty_factor`` and
    ``leg_template`` (``grid`` overrides it), each candidate simulated with
    :func:`arcnav.primitives.build.build_library` at the measured A3 values
    only, scored by the weighted sum of squared standard-error residuals of
    dtheta and curvature (both measured like the robot); the best grid point
    is refined locally over the two continuous parameters (Nelder-Mead).

    Returns a dict for the report's ``fit.physical`` with the best parameters,
    their residuals and ``explains_better_than_correction`` (compared with
    ``plain``'s residual score when given). Raises :class:`InputError` if the
    library does not describe a GM robot.
    """
    from scipy.optimize import minimize  # noqa: PLC0415

    from arcnav import gm  # noqa: PLC0415
    from arcnav.primitives.build import build_library  # noqa: PLC0415

    try:
        robot = gm.robot_from_dict(dict(sim.robot))
        gait0 = gm.gait_from_dict(dict(sim.gait))
    except (InputError, KeyError, TypeError, ValueError) as exc:
        raise InputError("--library", f"--physical needs a GM-simulated library (robot and gait sections): {exc}") from None
    meas = [m for m in measurements if m.n_trials > 0]
    if not meas:
        raise InputError("--physical", "no measurements")
    grid = dict(grid or {
        "body_leg_phase_rad": list(np.radians(np.arange(0, 360, 45))),
        "duty_factor": [0.4, 0.5, 0.6],
        "leg_template": ["antiphase", "inphase"],
    })
    keys = sorted({(m.k1, m.direction) for m in meas})
    mk = markers if markers is not None else marker_model_for(sim)
    T = sim.period_s

    def score_of(gait) -> tuple[float, list[dict]]:
        a3s = sorted({m.a3_deg for m in meas})
        rows: list[dict] = []
        total = 0.0
        for k1, d in keys:
            lib = build_library(robot, gait, a3_deg=a3s, k1_values=(k1,), directions=(d,),
                                steps_per_cycle=steps_per_cycle, poses_per_cycle=33)
            ms = [m for m in meas if m.k1 == k1 and m.direction == d]
            got = _measure_at(lib, ms, mk, T)
            r = _residual_rows(ms, got)
            rows += r
            total += float(sum(x["dtheta_z"] ** 2 + x["curvature_z"] ** 2 for x in r))
        return total, rows

    cands = [(b, D, tpl) for b in grid["body_leg_phase_rad"] for D in grid["duty_factor"] for tpl in grid["leg_template"]]
    results = []
    for i, (b, D, tpl) in enumerate(cands):
        g = gait0.with_(body_leg_phase_rad=float(b), duty_factor=float(D), leg_template=str(tpl))
        s, _ = score_of(g)
        results.append((s, float(b), float(D), str(tpl)))
        if progress is not None:
            progress(i + 1, len(cands) + (20 if refine else 0))
    results.sort(key=lambda r: r[0])
    best_s, best_b, best_D, best_t = results[0]
    if refine:
        count = [len(cands)]

        def f(q: NDArray[np.float64]) -> float:
            D = float(np.clip(q[1], 0.05, 0.95))
            count[0] += 1
            if progress is not None:
                progress(min(count[0], len(cands) + 20), len(cands) + 20)
            return score_of(gait0.with_(body_leg_phase_rad=float(q[0]), duty_factor=D, leg_template=best_t))[0]

        opt = minimize(f, np.array([best_b, best_D]), method="Nelder-Mead",
                       options={"maxfev": 20, "xatol": 1e-3, "fatol": 1e-3,
                                "initial_simplex": np.array([[best_b, best_D], [best_b + 0.2, best_D],
                                                             [best_b, best_D + 0.05]])})
        if opt.fun < best_s:
            best_s, best_b, best_D = float(opt.fun), float(opt.x[0]), float(np.clip(opt.x[1], 0.05, 0.95))
    best_gait = gait0.with_(body_leg_phase_rad=best_b, duty_factor=best_D, leg_template=best_t)
    _, rows = score_of(best_gait)
    out: dict[str, Any] = {
        "parameters": {"body_leg_phase_rad": best_b, "duty_factor": best_D, "leg_template": best_t},
        "score": best_s,
        "score_definition": "sum over measured settings of dtheta_z^2 + curvature_z^2 (z in standard errors)",
        "residuals": rows, "residual_summary": _summary(rows),
        "grid": {k: [float(v) if not isinstance(v, str) else v for v in vals] for k, vals in grid.items()},
        "grid_scores": [{"score": s, "body_leg_phase_rad": b, "duty_factor": D, "leg_template": t}
                        for s, b, D, t in results[:10]],
        "steps_per_cycle": steps_per_cycle,
        "simulated_gait": {"body_leg_phase_rad": gait0.body_leg_phase_rad, "duty_factor": gait0.duty_factor,
                           "leg_template": gait0.leg_template},
    }
    if plain is not None:
        ps = float(sum(x["dtheta_z"] ** 2 + x["curvature_z"] ** 2 for x in plain.residuals))
        out["correction_score"] = ps
        out["explains_better_than_correction"] = bool(best_s < ps)
        out["note"] = ("the correction has as many free values as measured settings (pchip) or 2-3 (tanh), "
                       "the physical fit 3 (phase, duty factor, template); compare scores with that in mind")
    return out
