"""Monotone, odd maps of one variable: the shape of every calibration correction.

:class:`MonotoneOddMap` (``g(-x) = -g(x)``, non-decreasing; a weighted isotonic
regression through measured means interpolated by a monotone PCHIP, a
parametric ``c1 x + c2 s tanh(x / s)``, or a plain scale) and
:class:`OddPiecewise` (odd, piecewise linear), fitted by
:func:`fit_monotone_odd`.
"""
from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.interpolate import PchipInterpolator
from scipy.optimize import least_squares

__all__ = ["MODELS", "MonotoneOddMap", "fit_monotone_odd", "OddPiecewise"]

MODELS = ("pchip", "tanh", "linear")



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


def fit_monotone_odd(x: ArrayLike, y: ArrayLike, w: ArrayLike, kind: str = "pchip") -> MonotoneOddMap:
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

        sols = [least_squares(res, np.array([0.2 * c_lin, 0.8 * c_lin, s0]),
                              bounds=([0.0, 0.0, xm / 50], [np.inf, np.inf, 100 * xm])) for s0 in (0.5 * xm, xm, 3 * xm)]
        best = min(sols, key=lambda sol: sol.cost)  # the first of equal costs, as before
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
    def fit(cls, x: ArrayLike, y: ArrayLike, w: ArrayLike, even: bool = False) -> OddPiecewise:
        xa, ya, wa = (np.asarray(v, dtype=float) for v in (x, y, w))
        if even:
            X, Y, W = np.abs(xa), ya, wa
        else:
            X, Y, W = _fold(xa, ya, wa)
        if len(X) == 0:
            return cls((), (), even)
        ux, uy, uw = _merge_equal_x(X, Y, W)
        return cls(tuple(ux), tuple(uy), even)
