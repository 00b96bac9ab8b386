"""Circle and line fits to a planar trajectory, robust to outliers.

:func:`fit_circle` is the paper's "circle fitted to the trajectory": an
algebraic fit (Taubin's, via SVD: unbiased to first order, stable for short
arcs) refined by geometric least squares on the point-to-circle distances
with ``scipy.optimize.least_squares(loss="soft_l1")``, so that a few tracking
outliers do not pull the circle. :func:`fit_line` is the total-least-squares
line used when the trajectory is too straight for a circle to mean anything.

A trajectory is *straight* for :func:`fit_circle` when the algebraic fit is
degenerate (the circle is a line within floating point) or the points span an
arc of less than ``min_arc_rad`` of the fitted circle; the caller decides
what a straight trial means (``radius_m = None``).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.optimize import least_squares

__all__ = ["CircleFit", "LineFit", "taubin_fit", "fit_circle", "fit_line", "robust_scale"]


def robust_scale(residuals: ArrayLike) -> float:
    """1.4826 x the median absolute deviation from the median (0 for < 2 values)."""
    r = np.asarray(residuals, dtype=float).reshape(-1)
    if r.size < 2:
        return 0.0
    return float(1.4826 * np.median(np.abs(r - np.median(r))))


@dataclass(frozen=True)
class LineFit:
    """Total-least-squares line: a point on it, its unit direction, residual scale."""

    point_xy_m: tuple[float, float]
    direction: tuple[float, float]
    rms_m: float
    extent_m: float


@dataclass(frozen=True)
class CircleFit:
    """A fitted circle.

    Attributes
    ----------
    center_xy_m : (float, float)
        Centre (m). NaN when straight and degenerate.
    radius_m : float
        Radius (m); ``inf`` when degenerate.
    rms_m, robust_scale_m : float
        RMS and MAD-based scale of the point-to-circle distances (m).
    arc_span_rad : float
        Angle the points sweep around the centre (unwrapped in the given order).
    orientation : int
        +1 when the points go counter-clockwise around the centre, -1 clockwise.
    straight : bool
        Degenerate or ``arc_span_rad < min_arc_rad``.
    n_points : int
    line : LineFit
        The line fit of the same points (always computed).
    wobble_amplitude_m : float
        RMS-equivalent amplitude of the fitted radial wobble (0 without one).
    """

    center_xy_m: tuple[float, float]
    radius_m: float
    rms_m: float
    robust_scale_m: float
    arc_span_rad: float
    orientation: int
    straight: bool
    n_points: int
    line: LineFit
    wobble_amplitude_m: float = 0.0

    @property
    def curvature_per_m(self) -> float:
        """Unsigned curvature ``1 / r`` (0 when straight)."""
        return 0.0 if self.straight or not math.isfinite(self.radius_m) else 1.0 / self.radius_m


def taubin_fit(xy: ArrayLike) -> tuple[NDArray[np.float64], float]:
    """Taubin's algebraic circle fit (Chernov's SVD form).

    Parameters
    ----------
    xy : array_like, shape (N, 2), N >= 3

    Returns
    -------
    center : ndarray (2,), radius : float
        ``(nan, nan), inf`` when the points are collinear to floating point.
    """
    p = np.asarray(xy, dtype=float).reshape(-1, 2)
    if len(p) < 3:
        raise ValueError(f"a circle fit needs at least 3 points, got {len(p)}")
    mean = p.mean(axis=0)
    u, v = (p - mean).T
    z = u * u + v * v
    zm = z.mean()
    if zm <= 0:
        return np.array([np.nan, np.nan]), math.inf
    z0 = (z - zm) / (2.0 * math.sqrt(zm))
    M = np.column_stack([z0, u, v])
    _, _, vt = np.linalg.svd(M, full_matrices=False)
    a = vt[2].copy()
    a0 = a[0] / (2.0 * math.sqrt(zm))
    a3 = -zm * a0
    scale = math.sqrt(zm)
    if abs(a0) * scale < 1e-12:
        return np.array([np.nan, np.nan]), math.inf
    center = -a[1:3] / (2.0 * a0) + mean
    radius = math.sqrt(max(a[1] ** 2 + a[2] ** 2 - 4.0 * a0 * a3, 0.0)) / (2.0 * abs(a0))
    return center, float(radius)


def fit_line(xy: ArrayLike) -> LineFit:
    """Total-least-squares line through ``xy`` (N, 2); direction oriented first-to-last point."""
    p = np.asarray(xy, dtype=float).reshape(-1, 2)
    mean = p.mean(axis=0)
    _, s, vt = np.linalg.svd(p - mean, full_matrices=False)
    d = vt[0]
    if np.dot(p[-1] - p[0], d) < 0:
        d = -d
    proj = (p - mean) @ d
    normal = np.array([-d[1], d[0]])
    res = (p - mean) @ normal
    return LineFit(point_xy_m=(float(mean[0]), float(mean[1])), direction=(float(d[0]), float(d[1])),
                   rms_m=float(np.sqrt(np.mean(res**2))), extent_m=float(proj.max() - proj.min()))


def _span_and_orientation(p: NDArray[np.float64], c: NDArray[np.float64]) -> tuple[float, int]:
    ang = np.unwrap(np.arctan2(p[:, 1] - c[1], p[:, 0] - c[0]))
    total = float(ang[-1] - ang[0])
    return float(ang.max() - ang.min()), (1 if total >= 0 else -1)


def fit_circle(xy: ArrayLike, min_arc_rad: float = math.radians(3.0), f_scale_m: float | None = None,
               t_s: ArrayLike | None = None, period_s: float | None = None, wobble_harmonics: int = 0) -> CircleFit:
    """Fit a circle to a trajectory (points in time order), robustly.

    Parameters
    ----------
    xy : array_like, shape (N, 2), N >= 5
        Trajectory points (m), in time order (used for orientation and span).
    min_arc_rad : float
        Below this swept angle the fit is flagged ``straight``.
    f_scale_m : float, optional
        Soft-L1 transition scale (m); default: 2 x the MAD scale of the
        algebraic fit's residuals, at least 1e-4 m.
    t_s, period_s, wobble_harmonics : optional
        With frame times ``t_s (N,)`` and the gait period, the geometric fit
        also estimates a radial wobble ``sum_h a_h cos(h w t) + b_h sin(h w t)``
        (``w = 2 pi / period_s``, ``h = 1..wobble_harmonics``): the body's
        lateral undulation at the gait frequency, which otherwise leaks into
        the radius of a short arc. Use it with two or more cycles of data.

    Returns
    -------
    CircleFit
    """
    p = np.asarray(xy, dtype=float).reshape(-1, 2)
    if len(p) < 5:
        raise ValueError(f"a circle fit needs at least 5 points, got {len(p)}")
    line = fit_line(p)
    c0, r0 = taubin_fit(p)
    extent = max(line.extent_m, 1e-9)
    if not math.isfinite(r0) or r0 > 1e4 * extent:
        return CircleFit((math.nan, math.nan), math.inf, line.rms_m, robust_scale(
            (p - np.array(line.point_xy_m)) @ np.array([-line.direction[1], line.direction[0]])),
            0.0, 1, True, len(p), line)
    d0 = np.hypot(p[:, 0] - c0[0], p[:, 1] - c0[1]) - r0
    fs = f_scale_m if f_scale_m is not None else max(2.0 * robust_scale(d0), 1e-4)

    H = int(wobble_harmonics) if (t_s is not None and period_s) else 0
    if H > 0:
        assert period_s is not None
        tt = np.asarray(t_s, dtype=float).reshape(-1)
        w = 2.0 * math.pi / float(period_s)
        B = np.column_stack([f(h * w * (tt - tt[0])) for h in range(1, H + 1) for f in (np.cos, np.sin)])
    else:
        B = np.zeros((len(p), 0))

    def resid(q: NDArray[np.float64]) -> NDArray[np.float64]:
        return np.hypot(p[:, 0] - q[0], p[:, 1] - q[1]) - q[2] - B @ q[3:]

    def jac(q: NDArray[np.float64]) -> NDArray[np.float64]:
        dxy = p - q[:2]
        dist = np.maximum(np.hypot(dxy[:, 0], dxy[:, 1]), 1e-12)
        return np.column_stack([-dxy[:, 0] / dist, -dxy[:, 1] / dist, -np.ones(len(p)), -B])

    q0 = np.concatenate([[c0[0], c0[1], r0], np.zeros(B.shape[1])])
    sol = least_squares(resid, q0, jac=jac, loss="soft_l1", f_scale=fs, x_scale="jac", max_nfev=200)
    q = sol.x
    if not np.all(np.isfinite(q)) or q[2] <= 0:
        q = q0
    c, r = q[:2], float(abs(q[2]))
    d = resid(np.array([c[0], c[1], r, *q[3:]]))
    span, orient = _span_and_orientation(p, c)
    straight = span < min_arc_rad
    wob = float(np.sqrt(2.0 * np.mean((B @ q[3:]) ** 2))) if B.shape[1] else 0.0
    return CircleFit((float(c[0]), float(c[1])), r, float(np.sqrt(np.mean(d**2))), robust_scale(d),
                     span, orient, bool(straight), len(p), line, wob)
