"""The executor's pose estimate: an extended Kalman filter over whole gait cycles.

State: the world pose ``x = [x, y, theta]`` (m, m, rad) and its covariance
``P`` (3 x 3). The error state is the tangent of ``R^2 x SO(2)`` at the
current pose: a world-frame offset ``(dx_w, dy_w)`` of the position and a
heading offset ``dtheta``, so ``x_true = [x + dx_w, y + dy_w, wrap(theta +
dtheta)]``.

Predict (one commanded cycle, possibly cut short after ``fraction`` of it)::

    x' = x (+) d            (+) = se2.compose, d = the cycle's displacement
    P' = Jx P Jx^T + Jd Q Jd^T

with ``d`` the library displacement at the commanded (continuous) A3 (the
plan format's linear rule), or the pose the library's track reaches after
``fraction`` of the cycle; ``Q = diag(sigma^2) * fraction`` the library's
one-cycle sigma (start body frame) as process noise, and the Jacobians of the
composition ``Jx = [[1, 0, -s dx - c dy], [0, 1, c dx - s dy], [0, 0, 1]]``,
``Jd = [[c, -s, 0], [s, c, 0], [0, 0, 1]]`` (``c, s`` of the prior heading).

Update (an observed pose ``z`` with standard deviation ``sigma_z``): the
innovation ``nu = [zx - x, zy - y, wrap(ztheta - theta)]`` in that tangent
frame, ``K = P (P + R)^-1``, ``x+ = x (+)_tangent K nu`` (heading wrapped),
``P+ = (I - K) P (I - K)^T + K R K^T`` (Joseph form). With ``P = R`` the
estimate lands halfway between the prediction and the observation.

No observation: prediction only (dead reckoning); its mean is exactly the
plan's chained poses when the commands are the plan's.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from arcnav import se2
from arcnav.arrays import readonly
from arcnav.primitives.interpolation import displacement, pose_after
from arcnav.primitives.library import PrimitiveLibrary
from arcnav.se2 import PoseLike

__all__ = ["Estimate", "cycle_displacement", "cycle_sigma", "predict", "update", "compose_jacobians"]

#: Process noise per cycle when the library gives no sigma (m, m, rad): small, not zero.
DEFAULT_SIGMA = (0.005, 0.005, math.radians(1.0))


@dataclass(frozen=True)
class Estimate:
    """A pose estimate: ``pose`` ``(3,)`` world ``[x, y, theta]`` and ``cov`` ``(3, 3)`` (read-only)."""

    pose: NDArray[np.float64]
    cov: NDArray[np.float64]

    def __post_init__(self) -> None:
        p = np.array(self.pose, dtype=float).reshape(3)
        p[2] = se2.wrap_angle(p[2])
        c = np.array(self.cov, dtype=float).reshape(3, 3)
        if not (np.all(np.isfinite(p)) and np.all(np.isfinite(c))):
            raise ValueError("estimate must be finite")
        object.__setattr__(self, "pose", readonly(p))
        object.__setattr__(self, "cov", readonly(0.5 * (c + c.T)))

    @classmethod
    def at(cls, pose: PoseLike, sigma: PoseLike = (0.0, 0.0, 0.0)) -> Estimate:
        """An estimate at ``pose`` with independent standard deviations ``sigma`` (m, m, rad)."""
        return cls(np.asarray(pose, dtype=float), np.diag(np.square(np.asarray(sigma, dtype=float))))

    @property
    def sigma(self) -> NDArray[np.float64]:
        """Standard deviations ``(3,)`` (m, m, rad)."""
        return np.sqrt(np.maximum(np.diag(self.cov), 0.0))

    def as_list(self) -> list[float]:
        return [float(v) for v in self.pose]


def compose_jacobians(pose: PoseLike, d: PoseLike) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Jacobians ``(Jx, Jd)`` (each 3 x 3) of ``se2.compose(pose, d)`` in the module's error state."""
    th = float(pose[2])
    c, s = math.cos(th), math.sin(th)
    dx, dy = float(d[0]), float(d[1])
    jx = np.array([[1.0, 0.0, -s * dx - c * dy], [0.0, 1.0, c * dx - s * dy], [0.0, 0.0, 1.0]])
    jd = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    return jx, jd


def cycle_displacement(lib: PrimitiveLibrary, a3_deg: float, k1: float, direction: str,
                       fraction: float = 1.0) -> NDArray[np.float64]:
    """The library's displacement ``(3,)`` of one cycle, or of its first ``fraction`` (0..1).

    :func:`arcnav.primitives.interpolation.pose_after`: a whole cycle is the
    plan format's displacement, a part of one the pose track at that fraction.
    """
    return pose_after(lib, a3_deg, k1, direction, fraction)


def cycle_sigma(lib: PrimitiveLibrary, a3_deg: float, k1: float, direction: str) -> NDArray[np.float64]:
    """One-cycle sigma ``(3,)`` at ``a3_deg``: the nearest library entry's, else :data:`DEFAULT_SIGMA`."""
    _, nearest = displacement(lib, a3_deg, k1, direction)
    if nearest.sigma is None:
        return np.array(DEFAULT_SIGMA)
    return nearest.sigma.as_array()


def predict(est: Estimate, d: PoseLike, sigma: PoseLike, fraction: float = 1.0,
            scale: float = 1.0) -> Estimate:
    """Compose ``est`` with displacement ``d`` ``(3,)``; process noise ``(scale sigma)^2 fraction``.

    ``sigma`` ``(3,)`` is the one-cycle standard deviation (start body frame).
    """
    d = np.asarray(d, dtype=float)
    jx, jd = compose_jacobians(est.pose, d)
    q = np.diag(np.square(scale * np.asarray(sigma, dtype=float))) * float(min(max(fraction, 0.0), 1.0))
    pose = se2.compose(est.pose, d)
    cov = jx @ est.cov @ jx.T + jd @ q @ jd.T
    return Estimate(pose, cov)


def update(est: Estimate, z: PoseLike, sigma_z: PoseLike) -> Estimate:
    """Kalman update with an observed world pose ``z`` ``(3,)`` of standard deviation ``sigma_z``."""
    z = np.asarray(z, dtype=float)
    r = np.diag(np.square(np.asarray(sigma_z, dtype=float)))
    nu = np.array([z[0] - est.pose[0], z[1] - est.pose[1], float(se2.angle_diff(z[2], est.pose[2]))])
    s = est.cov + r
    if np.linalg.matrix_rank(s) < 3:
        # a perfect observation and/or a perfect prior in some direction: pseudo-inverse
        k = est.cov @ np.linalg.pinv(s)
    else:
        k = np.linalg.solve(s.T, est.cov.T).T
    ik = np.eye(3) - k
    pose = est.pose + k @ nu
    cov = ik @ est.cov @ ik.T + k @ r @ k.T
    return Estimate(pose, cov)
