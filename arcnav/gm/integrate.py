"""Body velocity along a gait and SE(2) integration over one cycle.

``g_{m+1} = g_m exp(xi_m dphi)`` with ``xi_m`` the exact Coulomb body velocity
at the mid-step phase ``(m + 1/2) dphi`` (``../shared/docs/gm-model.md`` sec. 5),
batched over every case and every step: one kinematics call and one Newton
solve for the whole batch. Phase is the time variable (``phi_dot = 1``); by
rate independence the displacement per cycle does not depend on the period.
"""
from __future__ import annotations

import math
import os
from collections.abc import Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from arcnav import se2
from arcnav.gm.chain import kinematics
from arcnav.gm.forces import solve_body_velocity
from arcnav.gm.loads import load_shares
from arcnav.gm.robot import Gait, Robot
from arcnav.gm.shape import shape_bases, three_wave_path

__all__ = [
    "CycleResult",
    "body_velocity",
    "foot_problem",
    "integrate_twists",
    "simulate_paths",
    "simulate_three_wave",
    "marker_pose_in_body",
    "effective_steps",
]

TWO_PI = 2.0 * np.pi


@dataclass(frozen=True)
class CycleResult:
    """One gait cycle of ``B`` cases.

    ``displacement (B, 3)`` body pose after one cycle in the start body frame;
    ``poses (B, M, 3)`` body poses at ``phases (M,)`` (``linspace(0, 2 pi, M)``);
    ``marker_displacement (B, 3)`` the experiments' marker pose (mean of head and
    tail marker, heading tail -> head) after one cycle in its own start frame;
    ``xi (B, S, 3)`` body velocities per unit phase at the mid-steps.
    """

    displacement: NDArray[np.float64]
    poses: NDArray[np.float64]
    marker_displacement: NDArray[np.float64]
    phases: NDArray[np.float64]
    xi: NDArray[np.float64]


def effective_steps(steps_per_cycle: int, poses_per_cycle: int) -> int:
    """Steps actually used: ``steps_per_cycle`` rounded up to a multiple of ``M - 1``."""
    seg = max(poses_per_cycle - 1, 1)
    return int(math.ceil(steps_per_cycle / seg) * seg)


def foot_problem(robot: Robot, gait: Gait, bases: NDArray[np.float64], w: NDArray[np.float64],
                 dw: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """Feet ``p (K, F, 2)``, shape-driven foot velocities ``u (K, F, 2)`` and load shares ``(K, F)``.

    The load shares follow ``gait.normal_load`` (:func:`arcnav.gm.loads.load_shares`;
    rows sum to 1, zero for swing and lifted feet). Raises ``ValueError`` if
    some instant has no foot in stance.
    """
    w = np.asarray(w, dtype=float)
    dw = np.asarray(dw, dtype=float)
    K = w.shape[0]
    kin = kinematics(robot, gait, bases, w, dw[:, None, :])
    F = robot.n_feet
    p = kin.feet.reshape(K, F, 2)
    u = kin.dfeet[:, 0].reshape(K, F, 2)
    phase = np.arctan2(w[:, 1], w[:, 0]) if gait.normal_load == "table" else None
    return p, u, load_shares(robot, gait, kin, phase)


def body_velocity(robot: Robot, gait: Gait, bases: NDArray[np.float64], w: NDArray[np.float64],
                  dw: NDArray[np.float64], eps_rel: float | None = None, block: int = 4096,
                  workers: int | None = None) -> NDArray[np.float64]:
    """Exact (Coulomb, smoothed) body twist for shapes ``w (K, 3)`` moving at ``dw (K, 3)``.

    ``bases`` is ``(3, N-1)`` or ``(K, 3, N-1)``. Returns ``(K, 3)`` twists in
    the body frame, in the units of ``dw`` per unit time. Blocks of ``block``
    instants (kinematics + solve) run on ``workers`` threads (default
    ``min(2, os.cpu_count())``); the result does not depend on either.
    """
    w = np.asarray(w, dtype=float)
    dw = np.asarray(dw, dtype=float)
    S = np.asarray(bases, dtype=float)
    eps = gait.solver_eps_rel if eps_rel is None else eps_rel
    K = w.shape[0]

    def run(i0: int) -> NDArray[np.float64]:
        sl = slice(i0, i0 + block)
        p, u, weight = foot_problem(robot, gait, S if S.ndim == 2 else S[sl], w[sl], dw[sl])
        return solve_body_velocity(p, u, weight, eps_rel=eps, block=block, workers=1)

    starts = list(range(0, K, block))
    nw = workers if workers is not None else min(2, os.cpu_count() or 1)
    if nw > 1 and len(starts) > 1:
        with ThreadPoolExecutor(max_workers=nw) as pool:
            parts = list(pool.map(run, starts))
    else:
        parts = [run(i0) for i0 in starts]
    return np.concatenate(parts) if parts else np.zeros((0, 3))


def integrate_twists(xi: NDArray[np.float64], dphi: float, record_every: int = 1) -> NDArray[np.float64]:
    """Product integration ``g_{m+1} = g_m exp(xi_m dphi)`` for ``B`` tracks at once.

    ``xi`` is ``(B, S, 3)``; returns the poses ``(B, S // record_every + 1, 3)``
    at every ``record_every``-th step, starting at the identity.
    """
    B, S, _ = xi.shape
    steps = se2.exp(xi * dphi)                     # (B, S, 3)
    g = np.zeros((B, 3))
    out = [g]
    for m in range(S):
        g = se2.compose(g, steps[:, m])
        if (m + 1) % record_every == 0:
            out.append(g)
    return np.stack(out, axis=1)


def marker_pose_in_body(markers: NDArray[np.float64]) -> NDArray[np.float64]:
    """Marker pose ``(..., 3)`` from ``markers (..., 2, 2)`` (head, tail) in the body frame."""
    head, tail = markers[..., 0, :], markers[..., 1, :]
    mid = 0.5 * (head + tail)
    d = head - tail
    return np.concatenate([mid, np.arctan2(d[..., 1], d[..., 0])[..., None]], axis=-1)


def simulate_paths(robot: Robot, gait: Gait, w: NDArray[np.float64], dw: NDArray[np.float64],
                   bases: NDArray[np.float64], poses_per_cycle: int, w0: NDArray[np.float64] | None = None
                   ) -> CycleResult:
    """Integrate ``B`` gait paths sampled at mid-steps.

    Parameters
    ----------
    w, dw : (B, S, 3)
        Shape and ``dw/dphi`` at the mid-step phases ``(m + 1/2) 2 pi / S``;
        ``S`` must be a multiple of ``poses_per_cycle - 1``.
    bases : (B, 3, N-1)
        Shape bases per case.
    poses_per_cycle : int
        ``M``: poses recorded at ``linspace(0, 2 pi, M)``.
    w0 : (B, 3), optional
        Shape at phase 0, for the marker pose (default: the first mid-step
        shape, an approximation; :func:`simulate_three_wave` passes it).
    """
    B, S, _ = w.shape
    seg = max(poses_per_cycle - 1, 1)
    if S % seg:
        raise ValueError(f"steps per cycle ({S}) must be a multiple of poses_per_cycle - 1 ({seg})")
    bases_k = np.repeat(bases, S, axis=0)
    xi = body_velocity(robot, gait, bases_k, w.reshape(-1, 3), dw.reshape(-1, 3)).reshape(B, S, 3)
    poses = integrate_twists(xi, TWO_PI / S, record_every=S // seg)
    disp = poses[:, -1].copy()
    if w0 is None:
        w0 = w[:, 0]
    kin0 = kinematics(robot, gait, bases, w0)
    m0 = marker_pose_in_body(kin0.markers)
    marker = se2.compose(se2.compose(se2.inverse(m0), disp), m0)
    return CycleResult(displacement=disp, poses=poses, marker_displacement=marker,
                       phases=np.linspace(0.0, TWO_PI, poses_per_cycle), xi=xi)


def simulate_three_wave(robot: Robot, gait: Gait, cases: Sequence[tuple[float, float, str]],
                        steps_per_cycle: int | None = None, poses_per_cycle: int | None = None) -> CycleResult:
    """One cycle of each three-wave case ``(a3_rad, k1, direction)``, all in one batch."""
    M = gait.poses_per_cycle if poses_per_cycle is None else poses_per_cycle
    S = effective_steps(gait.steps_per_cycle if steps_per_cycle is None else steps_per_cycle, M)
    mid = (np.arange(S) + 0.5) * TWO_PI / S
    W, dW, BS, W0 = [], [], [], []
    for a3, k1, direction in cases:
        w, dw = three_wave_path(gait, a3, direction, mid)
        W.append(w)
        dW.append(dw)
        BS.append(shape_bases(robot.n_segments, gait.k0, k1))
        W0.append(three_wave_path(gait, a3, direction, np.zeros(1))[0][0])
    return simulate_paths(robot, gait, np.stack(W), np.stack(dW), np.stack(BS), M, w0=np.stack(W0))
