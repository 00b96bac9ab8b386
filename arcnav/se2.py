"""SE(2): planar rigid-body poses, batched on ``(..., 3)`` arrays.

Conventions (used everywhere in arcnav):

* A pose is ``[x, y, theta]``: x forward, y left, theta counter-clockwise
  positive (REP-103). Metres and radians.
* Angles are always wrapped to the half-open range ``[-pi, pi)``
  (:func:`wrap_angle`); every function here returns wrapped angles.
* ``compose(T_a_b, T_b_c) == T_a_c``: the second pose is expressed in the
  frame of the first.
* A twist ``xi = [v_x, v_y, omega]`` is a body-frame velocity; ``exp(xi)`` is
  the pose reached by following it for unit time, ``log`` its inverse.

All functions accept a single pose of shape ``(3,)`` or a batch ``(N, 3)`` (any
leading shape broadcasts) and return arrays of the broadcast shape.

>>> import numpy as np
>>> T = compose([1.0, 0.0, np.pi / 2], [1.0, 0.0, 0.0])
>>> np.round(T, 12).tolist()
[1.0, 1.0, -3.141592653589793]
"""
from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, TypeAlias

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = [
    "PoseLike",
    "SE2Array",
    "Pose2",
    "wrap_angle",
    "wrap_scalar",
    "angle_diff",
    "as_poses",
    "compose",
    "compose_one",
    "compose_fast",
    "pose_tuple",
    "inverse",
    "relative",
    "exp",
    "log",
    "apply",
    "matrix",
    "from_matrix",
    "chain",
]

SE2Array = NDArray[np.float64]  # shape (..., 3): [x, y, theta]
PoseLike: TypeAlias = Sequence[float] | NDArray[np.floating[Any]]  # one pose [x, y, theta]: a sequence or a (3,) array
TWO_PI = 2.0 * np.pi
_TWO_PI_F = 2.0 * math.pi
_BELOW_PI = math.nextafter(math.pi, 0.0)  # the largest double below pi
_SMALL = 1e-9


def wrap_angle(angle_rad: ArrayLike) -> Any:
    """Wrap angles (radians) to ``[-pi, pi)``. Scalars stay scalars.

    ``(a + pi) mod 2 pi - pi``, which rounding can lift to exactly ``+pi`` for
    an angle just below ``-pi``; that is taken to the largest double below
    ``pi`` (the nearest angle inside the range), with one ``minimum``.
    """
    w = np.minimum(np.mod(np.asarray(angle_rad, dtype=float) + np.pi, TWO_PI) - np.pi, _BELOW_PI)
    if w.ndim == 0:
        return float(w)
    return w


def wrap_scalar(angle_rad: float) -> float:
    """:func:`wrap_angle` of one Python float with scalar arithmetic: the fast path for loops."""
    w = (angle_rad + math.pi) % _TWO_PI_F - math.pi
    return w if w < math.pi else _BELOW_PI


def angle_diff(a_rad: ArrayLike, b_rad: ArrayLike) -> Any:
    """Shortest signed difference ``a - b`` wrapped to ``[-pi, pi)``."""
    return wrap_angle(np.asarray(a_rad, dtype=float) - np.asarray(b_rad, dtype=float))


def as_poses(poses: ArrayLike) -> SE2Array:
    """Return ``poses`` as a float array whose last axis has length 3.

    Raises ``ValueError`` naming the received shape otherwise.
    """
    arr = np.asarray(poses, dtype=float)
    if arr.ndim == 0 or arr.shape[-1] != 3:
        raise ValueError(f"expected poses of shape (..., 3), got shape {arr.shape}")
    return arr


def compose(T_a_b: ArrayLike, T_b_c: ArrayLike) -> SE2Array:
    """Compose poses: ``T_a_c = T_a_b * T_b_c`` (batched, broadcasting)."""
    a = as_poses(T_a_b)
    b = as_poses(T_b_c)
    c, s = np.cos(a[..., 2]), np.sin(a[..., 2])
    x = a[..., 0] + c * b[..., 0] - s * b[..., 1]
    y = a[..., 1] + s * b[..., 0] + c * b[..., 1]
    th = wrap_angle(a[..., 2] + b[..., 2])
    return np.stack(np.broadcast_arrays(x, y, th), axis=-1)


def compose_one(T_a_b: Any, T_b_c: Any) -> tuple[float, float, float]:
    """:func:`compose` of two single poses with scalar float arithmetic (no arrays).

    For chaining many single poses in a loop, where numpy's per-call overhead
    dominates; the same result as :func:`compose` to rounding.
    """
    ax, ay, at = float(T_a_b[0]), float(T_a_b[1]), float(T_a_b[2])
    bx, by, bt = float(T_b_c[0]), float(T_b_c[1]), float(T_b_c[2])
    c, s = math.cos(at), math.sin(at)
    return (ax + c * bx - s * by, ay + s * bx + c * by, wrap_scalar(at + bt))


def compose_fast(T_a_b: NDArray[np.float64], T_b_c: NDArray[np.float64]) -> SE2Array:
    """:func:`compose` for float arrays without conversion or shape checks (the batched fast path).

    ``T_a_b (..., 3)`` and ``T_b_c (..., 3)`` broadcast; the result is the same
    as :func:`compose` bit for bit.
    """
    th = T_a_b[..., 2]
    c, s = np.cos(th), np.sin(th)
    out = np.empty(np.broadcast_shapes(T_a_b.shape, T_b_c.shape))
    out[..., 0] = T_a_b[..., 0] + c * T_b_c[..., 0] - s * T_b_c[..., 1]
    out[..., 1] = T_a_b[..., 1] + s * T_b_c[..., 0] + c * T_b_c[..., 1]
    out[..., 2] = wrap_angle(th + T_b_c[..., 2])
    return out


def pose_tuple(pose: PoseLike) -> tuple[float, float, float]:
    """One pose as a tuple of three Python floats (for frozen values and JSON), angle as given."""
    return (float(pose[0]), float(pose[1]), float(pose[2]))


def inverse(T_a_b: ArrayLike) -> SE2Array:
    """Inverse pose: ``T_b_a``."""
    a = as_poses(T_a_b)
    c, s = np.cos(a[..., 2]), np.sin(a[..., 2])
    x = -(c * a[..., 0] + s * a[..., 1])
    y = -(-s * a[..., 0] + c * a[..., 1])
    th = wrap_angle(-a[..., 2])
    return np.stack([x, y, th], axis=-1)


def relative(T_w_a: ArrayLike, T_w_b: ArrayLike) -> SE2Array:
    """Pose of ``b`` in the frame of ``a``: ``T_a_b = inverse(T_w_a) * T_w_b``."""
    return compose(inverse(T_w_a), T_w_b)


def _v_matrix_coeffs(w: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Coefficients ``(sin w / w, (1 - cos w) / w)`` with series near ``w = 0``."""
    small = np.abs(w) < 1e-4
    w_safe = np.where(small, 1.0, w)
    a = np.where(small, 1.0 - w**2 / 6.0 + w**4 / 120.0, np.sin(w_safe) / w_safe)
    b = np.where(small, w / 2.0 - w**3 / 24.0, (1.0 - np.cos(w_safe)) / w_safe)
    return a, b


def exp(xi: ArrayLike) -> SE2Array:
    """Exponential map: twist ``[v_x, v_y, omega]`` (unit time) -> pose.

    Rotation ``omega``; translation ``V(omega) v`` with
    ``V = (1/omega) [[sin w, -(1 - cos w)], [1 - cos w, sin w]]`` and the exact
    limit ``V = I`` at ``omega = 0``. The returned angle is wrapped.
    """
    t = as_poses(xi)
    vx, vy, w = t[..., 0], t[..., 1], t[..., 2]
    a, b = _v_matrix_coeffs(w)
    x = a * vx - b * vy
    y = b * vx + a * vy
    return np.stack([x, y, wrap_angle(w)], axis=-1)


def log(T: ArrayLike) -> SE2Array:
    """Logarithm map: pose -> twist ``[v_x, v_y, omega]`` with ``omega`` in ``[-pi, pi)``.

    ``exp(log(T)) == T`` for every pose.
    """
    g = as_poses(T)
    w = wrap_angle(g[..., 2])
    a, b = _v_matrix_coeffs(w)
    det = a * a + b * b
    # inverse of [[a, -b], [b, a]] is [[a, b], [-b, a]] / det
    vx = (a * g[..., 0] + b * g[..., 1]) / det
    vy = (-b * g[..., 0] + a * g[..., 1]) / det
    return np.stack([vx, vy, w], axis=-1)


def apply(T_a_b: ArrayLike, p_b: ArrayLike) -> NDArray[np.float64]:
    """Transform points ``p_b`` (shape ``(..., 2)``) from frame b into frame a."""
    g = as_poses(T_a_b)
    p = np.asarray(p_b, dtype=float)
    if p.ndim == 0 or p.shape[-1] != 2:
        raise ValueError(f"expected points of shape (..., 2), got shape {p.shape}")
    c, s = np.cos(g[..., 2]), np.sin(g[..., 2])
    x = g[..., 0] + c * p[..., 0] - s * p[..., 1]
    y = g[..., 1] + s * p[..., 0] + c * p[..., 1]
    return np.stack([x, y], axis=-1)


def matrix(T: ArrayLike) -> NDArray[np.float64]:
    """Homogeneous ``(..., 3, 3)`` matrices of poses."""
    g = as_poses(T)
    c, s = np.cos(g[..., 2]), np.sin(g[..., 2])
    out = np.zeros(g.shape[:-1] + (3, 3))
    out[..., 0, 0] = c
    out[..., 0, 1] = -s
    out[..., 1, 0] = s
    out[..., 1, 1] = c
    out[..., 0, 2] = g[..., 0]
    out[..., 1, 2] = g[..., 1]
    out[..., 2, 2] = 1.0
    return out


def from_matrix(M: ArrayLike) -> SE2Array:
    """Poses from homogeneous ``(..., 3, 3)`` matrices."""
    m = np.asarray(M, dtype=float)
    if m.shape[-2:] != (3, 3):
        raise ValueError(f"expected matrices of shape (..., 3, 3), got shape {m.shape}")
    th = np.arctan2(m[..., 1, 0], m[..., 0, 0])
    return np.stack([m[..., 0, 2], m[..., 1, 2], wrap_angle(th)], axis=-1)


def chain(T_0: ArrayLike, steps: ArrayLike) -> SE2Array:
    """Cumulative composition: ``out[k] = T_0 * steps[0] * ... * steps[k]``.

    ``steps`` has shape ``(K, 3)``; returns ``(K + 1, 3)`` with ``out[0] = T_0``.
    Runs a Python loop over K (cheap for plan-length chains).
    """
    d = as_poses(steps)
    if d.ndim != 2:
        raise ValueError(f"expected steps of shape (K, 3), got shape {d.shape}")
    out = np.empty((d.shape[0] + 1, 3))
    out[0] = as_poses(T_0)
    out[0, 2] = wrap_angle(out[0, 2])
    for k in range(d.shape[0]):
        out[k + 1] = compose(out[k], d[k])
    return out


@dataclass(frozen=True, slots=True)
class Pose2:
    """A single planar pose (metres, radians in ``[-pi, pi)``)."""

    x: float
    y: float
    theta: float

    def __post_init__(self) -> None:
        for name in ("x", "y", "theta"):
            v = float(getattr(self, name))
            if not np.isfinite(v):
                raise ValueError(f"Pose2.{name} must be finite, got {v}")
            object.__setattr__(self, name, v)
        object.__setattr__(self, "theta", wrap_angle(self.theta))

    @classmethod
    def from_array(cls, arr: ArrayLike) -> Pose2:
        a = np.asarray(arr, dtype=float)
        if a.shape != (3,):
            raise ValueError(f"Pose2.from_array expects shape (3,), got {a.shape}")
        return cls(float(a[0]), float(a[1]), float(a[2]))

    @classmethod
    def identity(cls) -> Pose2:
        return cls(0.0, 0.0, 0.0)

    def as_array(self) -> NDArray[np.float64]:
        return np.array([self.x, self.y, self.theta])

    def as_list(self) -> list[float]:
        return [self.x, self.y, self.theta]

    def __matmul__(self, other: Pose2) -> Pose2:
        return Pose2.from_array(compose(self.as_array(), other.as_array()))

    def inverse(self) -> Pose2:
        return Pose2.from_array(inverse(self.as_array()))

    def apply(self, p: ArrayLike) -> NDArray[np.float64]:
        return apply(self.as_array(), p)
