"""Shape bases and gait paths in shape space.

Joint yaw angles ``alpha_j = w1 S1(j) + w2 S2(j) + w3 S3(j)`` for joints
``j = 1..N-1`` (seed paper, Eq. 1 and 8):

* ``S1 = sin(2 pi k0 j / N)``, ``S2 = cos(2 pi k0 j / N)``,
* ``S3 = cos(2 pi k1 (j - N/2) / N)``.

A *gait path* is the shape variable ``w(phi) = (w1, w2, w3)`` over one cycle
``phi in [0, 2 pi)`` and its phase derivative ``dw/dphi``. Turning sense:
``a3 < 0`` runs the mirror gait, the shape variable of ``|a3|`` negated
(the seed's "CW = negate the shape bases"); the legs, prescribed by the shape,
follow (``chain.leg_phase``).
"""
from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from arcnav.gm.robot import Gait

__all__ = ["shape_bases", "three_wave_path", "two_wave_path", "direction_sign"]


def direction_sign(direction: str) -> float:
    """``+1`` forward, ``-1`` backward (the sign of ``w1``)."""
    if direction == "forward":
        return 1.0
    if direction == "backward":
        return -1.0
    raise ValueError(f"direction must be 'forward' or 'backward', got {direction!r}")


def shape_bases(n_segments: int, k0: float, k1: float) -> NDArray[np.float64]:
    """``(3, N - 1)`` array of the bases ``S1, S2, S3`` at joints ``j = 1..N-1``."""
    j = np.arange(1, n_segments, dtype=float)
    n = float(n_segments)
    return np.stack([
        np.sin(2 * np.pi * k0 * j / n),
        np.cos(2 * np.pi * k0 * j / n),
        np.cos(2 * np.pi * k1 * (j - n / 2) / n),
    ])


def three_wave_path(gait: Gait, a3_rad: float, direction: str, phases_rad: NDArray[np.float64]
                    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Shape ``w`` and ``dw/dphi`` of the three-wave gait, each ``(K, 3)``.

    ``w1 = d a cos(phi)`` (``d = -1`` backward), ``w2 = a sin(phi)``,
    ``w3 = |a3| f(phi)``, all negated when ``a3 < 0`` (the mirror gait).
    ``phases_rad`` count from the cycle start: the body-wave phase is
    ``phases_rad + gait.start_phase_rad`` (``backward_start_phase_rad`` backward).
    """
    d = direction_sign(direction)
    phi = np.asarray(phases_rad, dtype=float) + (gait.start_phase_rad if d > 0 else gait.backward_start_phase_rad)
    a = gait.amplitude_rad
    s = -1.0 if a3_rad < 0 else 1.0
    amp = abs(float(a3_rad))
    prof = gait.turning_profile
    w = np.stack([d * a * np.cos(phi), a * np.sin(phi), amp * prof.value(phi)], axis=-1)
    dw = np.stack([-d * a * np.sin(phi), a * np.cos(phi), amp * prof.derivative(phi)], axis=-1)
    return s * w, s * dw


def two_wave_path(gait: Gait, centre_rad: tuple[float, float], direction: str,
                  phases_rad: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Shape and ``dw/dphi`` of the two-wave circle around ``centre_rad = (o1, o2)`` (``w3 = 0``)."""
    phi = np.asarray(phases_rad, dtype=float)
    d = direction_sign(direction)
    a = gait.amplitude_rad
    o1, o2 = centre_rad
    z = np.zeros_like(phi)
    w = np.stack([d * a * np.cos(phi) + o1, a * np.sin(phi) + o2, z], axis=-1)
    dw = np.stack([-d * a * np.sin(phi), a * np.cos(phi), z], axis=-1)
    return w, dw
