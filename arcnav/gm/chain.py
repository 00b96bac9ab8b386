"""Body chain, legs and contacts, in the body frame, with shape derivatives.

Chain (``../shared/docs/gm-model.md`` sec. 2): segment headings ``th_1 = 0``,
``th_{j+1} = th_j + alpha_j``; centres ``c_1 = 0``,
``c_{j+1} = c_j - (Ls/2)(u(th_j) + u(th_{j+1}))`` (segment 1 is the head).
Body frame: origin at the mean of the segment centres, orientation the mean
of the segment headings. Everything returned is in that body frame.

Legs (sec. 3): hips at ``c_j +/- (W/2) n_j``; foot at
``hip + l (cos b s n_j + sin b t_j)`` with ``s = +1`` left, ``-1`` right, so a
positive shoulder angle ``b`` points the foot forward on both sides. Leg phase
``psi = atan2(w2, w1) - 2 pi xi_l (j - 1)/N + delta`` (+ pi on the right in the
``antiphase`` template); stance iff ``psi mod 2 pi < 2 pi D``; ``b = theta0
cos(pi s)`` in stance and ``-theta0 cos(pi s')`` in swing (``s, s'`` the
normalised phase within stance / swing), so a stance foot always retracts.

All functions are vectorised over ``K`` instants, and carry forward-mode
derivatives along ``D`` shape-space tangent vectors.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from arcnav.gm.robot import Gait, Robot

__all__ = ["Kinematics", "kinematics", "leg_phase", "shoulder_angle"]

TWO_PI = 2.0 * np.pi


@dataclass(frozen=True)
class Kinematics:
    """Body-frame geometry at ``K`` instants (metres, radians).

    Shapes: ``seg_centers (K, N, 2)``, ``seg_headings (K, N)``,
    ``hips (K, N, 2, 2)`` and ``feet (K, N, 2, 2)`` (axis 2: left, right),
    ``stance (K, N, 2)`` bool, ``markers (K, 2, 2)`` (head, tail),
    ``dfeet (K, D, N, 2, 2)`` derivatives of the feet along the ``D``
    tangents, ``shoulder_rad (K, N, 2)``, ``foot_height (K, N, 2)`` the
    height of each foot above flat ground with the body level (0 in stance,
    ``leg_length sin(step_lift sin^2(pi s'))`` in swing, :func:`foot_height`).
    """

    seg_centers: NDArray[np.float64]
    seg_headings: NDArray[np.float64]
    hips: NDArray[np.float64]
    feet: NDArray[np.float64]
    stance: NDArray[np.bool_]
    markers: NDArray[np.float64]
    dfeet: NDArray[np.float64]
    shoulder_rad: NDArray[np.float64]
    foot_height: NDArray[np.float64]


def _perp(v: NDArray[np.float64]) -> NDArray[np.float64]:
    """Rotate 2-vectors by +90 deg: ``J v = (-v_y, v_x)``."""
    return np.stack([-v[..., 1], v[..., 0]], axis=-1)


def leg_phase(robot: Robot, gait: Gait, w: NDArray[np.float64]) -> NDArray[np.float64]:
    """Leg phases ``(K, N, 2)`` (left, right), unwrapped, from the shape ``w (K, 3)``."""
    n = robot.n_segments
    base = np.arctan2(w[:, 1], w[:, 0])
    j = np.arange(n, dtype=float)
    left = base[:, None] - TWO_PI * gait.leg_k * j[None, :] / n + gait.body_leg_phase_rad
    right = left + (np.pi if gait.leg_template == "antiphase" else 0.0)
    return np.stack([left, right], axis=-1)


def shoulder_angle(gait: Gait, psi: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.bool_]]:
    """Shoulder angle ``b``, ``db/dpsi`` and stance flag at leg phases ``psi`` (any shape)."""
    D = gait.duty_factor
    th0 = gait.shoulder_amplitude_rad
    m = np.mod(psi, TWO_PI)
    stance = m < TWO_PI * D
    s = m / (TWO_PI * D)
    s2 = (m - TWO_PI * D) / (TWO_PI * (1.0 - D))
    b = np.where(stance, th0 * np.cos(np.pi * s), -th0 * np.cos(np.pi * s2))
    db = np.where(stance, -th0 * np.pi * np.sin(np.pi * s) / (TWO_PI * D),
                  th0 * np.pi * np.sin(np.pi * s2) / (TWO_PI * (1.0 - D)))
    return b, db, stance


def foot_height(robot: Robot, gait: Gait, psi: NDArray[np.float64]) -> NDArray[np.float64]:
    """Height of the feet above flat ground (m) at leg phases ``psi`` with the body level.

    0 in stance; in swing the stepping joint lifts the leg by
    ``gait.step_lift_rad sin^2(pi s')`` (``s'`` the normalised phase within
    swing, the profile ``arcnav.robot.joints`` drives), which raises the foot
    by ``leg_length sin(lift)``. Only the ``static`` load model uses it (a
    swing foot near touch-down or lift-off can catch a tipping body).
    """
    D = gait.duty_factor
    m = np.mod(psi, TWO_PI)
    s2 = (m - TWO_PI * D) / (TWO_PI * (1.0 - D))
    lift = np.where(m < TWO_PI * D, 0.0, gait.step_lift_rad * np.sin(np.pi * s2) ** 2)
    return robot.leg_length_m * np.sin(lift)


def kinematics(robot: Robot, gait: Gait, bases: NDArray[np.float64], w: NDArray[np.float64],
               tangents: NDArray[np.float64] | None = None) -> Kinematics:
    """Body-frame chain, legs and contacts at shapes ``w`` and their derivatives.

    Parameters
    ----------
    robot, gait
        Morphology and leg coordination.
    bases : (3, N-1) or (K, 3, N-1)
        Shape bases (``shape.shape_bases``), per instant if they differ.
    w : (K, 3)
        Shape variables ``(w1, w2, w3)`` (radians).
    tangents : (K, D, 3), optional
        Shape-space directions along which to differentiate (e.g. ``dw/dphi``).

    Returns
    -------
    Kinematics
    """
    w = np.asarray(w, dtype=float)
    K = w.shape[0]
    Ls = robot.segment_length_m
    T = np.zeros((K, 0, 3)) if tangents is None else np.asarray(tangents, dtype=float)
    S = np.asarray(bases, dtype=float)
    if S.ndim == 2:
        alpha = w @ S                                   # (K, N-1)
        dalpha = T @ S                                  # (K, D, N-1)
    else:
        alpha = np.einsum("ki,kij->kj", w, S)
        dalpha = np.einsum("kdi,kij->kdj", T, S)

    # -- chain in the head frame -------------------------------------------------
    th = np.concatenate([np.zeros((K, 1)), np.cumsum(alpha, axis=-1)], axis=-1)          # (K, N)
    dth = np.concatenate([np.zeros(dalpha.shape[:2] + (1,)), np.cumsum(dalpha, axis=-1)], axis=-1)  # (K, D, N)
    u = np.stack([np.cos(th), np.sin(th)], axis=-1)                                       # (K, N, 2)
    nrm = _perp(u)
    step = -(Ls / 2.0) * (u[:, :-1] + u[:, 1:])
    c = np.concatenate([np.zeros((K, 1, 2)), np.cumsum(step, axis=1)], axis=1)           # (K, N, 2)
    dn_u = nrm[:, None] * dth[..., None]                                                  # du = n dth, (K, D, N, 2)
    dstep = -(Ls / 2.0) * (dn_u[:, :, :-1] + dn_u[:, :, 1:])
    dc = np.concatenate([np.zeros(dstep.shape[:2] + (1, 2)), np.cumsum(dstep, axis=2)], axis=2)

    # -- legs (head frame) ---------------------------------------------------------
    side = np.array([1.0, -1.0])                                                          # left, right
    half_w = robot.hip_width_m / 2.0
    hips = c[:, :, None, :] + half_w * side[None, None, :, None] * nrm[:, :, None, :]   # (K, N, 2, 2)
    dn = -u[:, None] * dth[..., None]                                                     # dn = -u dth
    dhips = dc[:, :, :, None, :] + half_w * side[None, None, None, :, None] * dn[:, :, :, None, :]

    psi = leg_phase(robot, gait, w)                                                       # (K, N, 2)
    b, db_dpsi, stance = shoulder_angle(gait, psi)
    r2 = w[:, 0] ** 2 + w[:, 1] ** 2
    r2 = np.where(r2 > 0, r2, np.inf)
    dbase = (-w[:, None, 1] * T[..., 0] + w[:, None, 0] * T[..., 1]) / r2[:, None]        # (K, D)
    db = db_dpsi[:, None] * dbase[:, :, None, None]                                       # (K, D, N, 2)

    leg_m = robot.leg_length_m
    cb, sb = np.cos(b)[..., None], np.sin(b)[..., None]                                   # (K, N, 2, 1)
    e_out = side[None, None, :, None] * nrm[:, :, None, :]                                # (K, N, 2, 2)
    tang = u[:, :, None, :]
    feet = hips + leg_m * (cb * e_out + sb * tang)
    de_out = side[None, None, None, :, None] * dn[:, :, :, None, :]                       # (K, D, N, 2, 2)
    dtang = dn_u[:, :, :, None, :]
    dfeet = dhips + leg_m * ((-sb * e_out + cb * tang)[:, None] * db[..., None]
                         + cb[:, None] * de_out + sb[:, None] * dtang)

    # -- markers (head frame) ---------------------------------------------------
    head = c[:, 0] + robot.head_marker_offset_m * u[:, 0]
    tail = c[:, -1] - robot.tail_marker_offset_m * u[:, -1]
    markers = np.stack([head, tail], axis=1)                                              # (K, 2, 2)

    # -- to the body frame --------------------------------------------------------
    cbar = c.mean(axis=1)                                                                 # (K, 2)
    thbar = th.mean(axis=1)                                                               # (K,)
    dcbar = dc.mean(axis=2)                                                               # (K, D, 2)
    dthbar = dth.mean(axis=2)                                                             # (K, D)
    cs, sn = np.cos(thbar), np.sin(thbar)

    def to_body(p: NDArray[np.float64]) -> NDArray[np.float64]:
        extra = (None,) * (p.ndim - 2)
        q = p - cbar[(slice(None),) + extra]
        cc, ss = cs[(slice(None),) + extra], sn[(slice(None),) + extra]
        return np.stack([cc * q[..., 0] + ss * q[..., 1], -ss * q[..., 0] + cc * q[..., 1]], axis=-1)

    feet_b = to_body(feet)                                                                # (K, N, 2, 2)
    # d(p_b) = R(-thbar)(dp - dcbar) - dthbar J p_b
    q = dfeet - dcbar[:, :, None, None, :]
    ccd, ssd = cs[:, None, None, None], sn[:, None, None, None]
    rq = np.stack([ccd * q[..., 0] + ssd * q[..., 1], -ssd * q[..., 0] + ccd * q[..., 1]], axis=-1)
    dfeet_b = rq - dthbar[:, :, None, None, None] * _perp(feet_b)[:, None]

    return Kinematics(
        seg_centers=to_body(c),
        seg_headings=th - thbar[:, None],
        hips=to_body(hips),
        feet=feet_b,
        stance=stance,
        markers=to_body(markers),
        dfeet=dfeet_b,
        shoulder_rad=b,
        foot_height=foot_height(robot, gait, psi),
    )
