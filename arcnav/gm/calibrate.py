"""Model choices derived from the model itself (no data, no tuning to the seed).

* :func:`best_body_leg_phase`: the body-leg phase offset ``delta`` that
  maximises the forward speed of the straight gait (``../shared/docs/gm-model.md``
  sec. 3: "calibrate it: pick the delta that maximises forward speed").
* :func:`straight_start_phase`: where a cycle starts. A cycle's net
  displacement depends on the body-wave phase it starts at (by conjugation;
  ``dtheta`` does not). The straight gait's lateral offset ``dy(phi0)`` is odd
  under ``phi0 -> phi0 + pi`` (the half-cycle mirror symmetry), so it has a
  root; starting there the straight cycle is ``(dx, 0, 0)`` and the CCW and CW
  branches of a library meet continuously at ``A3 = 0``.
"""
from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray
from scipy.optimize import brentq

from arcnav.gm.forces import solve_body_velocity
from arcnav.gm.integrate import effective_steps, foot_problem, integrate_twists, simulate_paths
from arcnav.gm.robot import Gait, Robot
from arcnav.gm.shape import shape_bases, three_wave_path

__all__ = ["straight_displacements", "best_body_leg_phase", "straight_start_phase", "aligned_gait"]

TWO_PI = 2.0 * np.pi


def straight_displacements(robot: Robot, gait: Gait, start_phases_rad: NDArray[np.float64], direction: str,
                           steps_per_cycle: int = 192, a3_rad: float = 0.0, k1: float = 0.0) -> NDArray[np.float64]:
    """One-cycle displacements ``(P, 3)`` of the ``a3_rad`` gait started at each body-wave phase."""
    starts = np.atleast_1d(np.asarray(start_phases_rad, dtype=float))
    S = effective_steps(steps_per_cycle, 2)
    mid = (np.arange(S) + 0.5) * TWO_PI / S
    W, dW, W0 = [], [], []
    key = "start_phase_rad" if direction == "forward" else "backward_start_phase_rad"
    for s0 in starts:
        g = gait.with_(**{key: float(s0)})
        w, dw = three_wave_path(g, a3_rad, direction, mid)
        W.append(w)
        dW.append(dw)
        W0.append(three_wave_path(g, a3_rad, direction, np.zeros(1))[0][0])
    bases = np.repeat(shape_bases(robot.n_segments, gait.k0, k1)[None], len(starts), axis=0)
    return simulate_paths(robot, gait, np.stack(W), np.stack(dW), bases, 2, w0=np.stack(W0)).displacement


def best_body_leg_phase(robot: Robot, gait: Gait, step_deg: float = 1.0, steps_per_cycle: int = 192,
                        rel_tol: float = 1e-6) -> tuple[float, NDArray[np.float64], NDArray[np.float64]]:
    """``(delta_rad, deltas_rad, distance_per_cycle_m)``: the delta of the fastest straight forward gait.

    Deltas whose speed is within ``rel_tol`` of the best count as ties (the
    speed has exactly equal maxima for this model); the smallest wins.
    """
    deltas = np.radians(np.arange(0.0, 360.0, step_deg))
    S = effective_steps(steps_per_cycle, 2)
    mid = (np.arange(S) + 0.5) * TWO_PI / S
    bases = shape_bases(robot.n_segments, gait.k0, 0.0)
    ps, us, ws = [], [], []
    for d in deltas:  # legs differ per delta: kinematics per delta, one batched solve for all
        g = gait.with_(body_leg_phase_rad=float(d))
        w, dw = three_wave_path(g, 0.0, "forward", mid)
        p, u, wt = foot_problem(robot, g, bases, w, dw)
        ps.append(p)
        us.append(u)
        ws.append(wt)
    xi = solve_body_velocity(np.concatenate(ps), np.concatenate(us), np.concatenate(ws),
                             eps_rel=gait.solver_eps_rel).reshape(len(deltas), S, 3)
    end = integrate_twists(xi, TWO_PI / S, record_every=S)[:, -1]
    # distance per cycle: the straight cycle is a pure translation, whose length does not depend on
    # where the cycle starts (dx alone does)
    dx = np.hypot(end[:, 0], end[:, 1])
    best = float(np.max(dx))
    i = int(np.flatnonzero(dx >= best - rel_tol * abs(best))[0])
    return float(deltas[i]), deltas, dx


def straight_start_phase(robot: Robot, gait: Gait, direction: str = "forward", n_scan: int = 24,
                         steps_per_cycle: int = 384) -> float:
    """The smallest start phase in ``[0, 2 pi)`` at which the straight cycle has ``dy = 0``.

    Raises ``ValueError`` if ``dy`` has no sign change (a gait without the
    half-cycle symmetry, e.g. ``inphase`` legs, need not have one).
    """
    scan = np.linspace(0.0, TWO_PI, n_scan, endpoint=False)
    dy = straight_displacements(robot, gait, scan, direction, steps_per_cycle)[:, 1]
    for i in range(n_scan):
        a, b = scan[i], scan[i] + TWO_PI / n_scan
        ya, yb = dy[i], dy[(i + 1) % n_scan]
        if ya == 0.0:
            return float(a)
        if ya * yb < 0:
            def f(s: float) -> float:
                return float(straight_displacements(robot, gait, np.array([s]), direction, steps_per_cycle)[0, 1])
            return float(math.fmod(brentq(f, a, b, xtol=1e-10), TWO_PI))
    raise ValueError("the straight gait's lateral offset has no root in the start phase")


def aligned_gait(robot: Robot, gait: Gait, steps_per_cycle: int = 384) -> Gait:
    """``gait`` with both start phases set by :func:`straight_start_phase` (at that resolution)."""
    return gait.with_(
        start_phase_rad=straight_start_phase(robot, gait, "forward", steps_per_cycle=steps_per_cycle),
        backward_start_phase_rad=straight_start_phase(robot, gait, "backward", steps_per_cycle=steps_per_cycle))
