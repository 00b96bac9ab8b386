"""Quasi-static Coulomb force balance as the convex minimum of dissipated power.

For stance feet ``k`` with body-frame positions ``p_k`` and shape-driven
velocities ``u_k``, a body twist ``xi = (v_x, v_y, omega)`` gives foot
velocities ``v_k = (v_x - omega p_ky, v_y + omega p_kx) + u_k``. Isotropic
Coulomb friction ``F_k = -mu N_k v_k / |v_k|`` balances (``sum F = 0``,
``sum p x F = 0``) exactly at the minimum of the convex dissipated power
``P(xi) = sum_k mu N_k |v_k|`` (its gradient is minus the net wrench). With
``|v|`` smoothed to ``sqrt(|v|^2 + eps^2)`` the minimum is found by Newton's
method with the analytic gradient and Hessian, vectorised over all instants.
``mu`` and the weight scale out; only the load shares ``N_k / sum N`` matter.

``eps`` is relative to each instant's rms stance-foot speed, so the smoothed
problem stays exactly rate independent: ``xi(c u) = c xi(u)`` for ``c > 0``.
"""
from __future__ import annotations

import os
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

__all__ = ["SolveInfo", "solve_body_velocity", "solve_body_velocity_scipy", "dissipated_power", "net_wrench", "solve_sym3"]

_EPS_SCHEDULE = (1e-1, 3e-2, 1e-2, 3e-3, 1e-3, 3e-4, 1e-4, 3e-5, 1e-5)
_STEPS = (1.0, 0.5, 0.25, 0.125, 0.0625, 0.0)
_STEPS_A = np.array(_STEPS)


@dataclass(frozen=True)
class SolveInfo:
    """Diagnostics of a batched solve: largest last Newton step (relative to the twist) and iterations."""

    max_step: float
    iterations: int


def _foot_velocities(xi: NDArray[np.float64], p: NDArray[np.float64], u: NDArray[np.float64]) -> NDArray[np.float64]:
    vx = xi[:, None, 0] - xi[:, None, 2] * p[..., 1] + u[..., 0]
    vy = xi[:, None, 1] + xi[:, None, 2] * p[..., 0] + u[..., 1]
    return np.stack([vx, vy], axis=-1)


def dissipated_power(xi: NDArray[np.float64], p: NDArray[np.float64], u: NDArray[np.float64],
                     weight: NDArray[np.float64], eps: NDArray[np.float64] | float = 0.0) -> NDArray[np.float64]:
    """``P(xi) = sum_k weight_k sqrt(|v_k|^2 + eps^2)`` per instant, ``(K,)``."""
    v = _foot_velocities(np.asarray(xi, dtype=float).reshape(-1, 3), p, u)
    e = np.asarray(eps, dtype=float)
    e2 = (e * e)[..., None] if e.ndim else e * e
    return np.sum(weight * np.sqrt(np.sum(v * v, axis=-1) + e2), axis=-1)


def net_wrench(xi: NDArray[np.float64], p: NDArray[np.float64], u: NDArray[np.float64],
               weight: NDArray[np.float64]) -> NDArray[np.float64]:
    """Net Coulomb wrench ``(F_x, F_y, M_z)`` per unit ``mu * sum N`` (exact, unsmoothed), ``(K, 3)``.

    Feet with zero velocity (sticking) contribute nothing here, so a residual
    check must allow for them (see :func:`solve_body_velocity`).
    """
    v = _foot_velocities(xi, p, u)
    sp = np.sqrt(np.sum(v * v, axis=-1))
    f = -weight[..., None] * v / np.where(sp > 0, sp, np.inf)[..., None]
    fx, fy = f[..., 0].sum(-1), f[..., 1].sum(-1)
    mz = (p[..., 0] * f[..., 1] - p[..., 1] * f[..., 0]).sum(-1)
    return np.stack([fx, fy, mz], axis=-1)


def _grad_hess_t(xi, px, py, ux, uy, w, eps2):
    """Gradient ``(3, K)`` and Hessian entries of the smoothed power; feet-major ``(F, K)`` layout."""
    vx = xi[0] - xi[2] * py + ux
    vy = xi[1] + xi[2] * px + uy
    s2 = vx * vx + vy * vy + eps2
    s = np.sqrt(s2)
    inv = w / s
    inv3 = inv / s2
    qx, qy = -py, px
    ivx, ivy = inv * vx, inv * vy
    g = np.stack([ivx.sum(0), ivy.sum(0), (qx * ivx + qy * ivy).sum(0)])
    mxx = inv - inv3 * vx * vx
    mxy = -inv3 * vx * vy
    myy = inv - inv3 * vy * vy
    a = mxx * qx + mxy * qy
    b = mxy * qx + myy * qy
    h = (mxx.sum(0), mxy.sum(0), myy.sum(0), a.sum(0), b.sum(0), (a * qx + b * qy).sum(0))
    return g, h


def solve_sym3(h, g, reg: float = 1e-14):
    """Solve the symmetric 3x3 systems ``H x = g`` (entries ``h = (00, 01, 11, 02, 12, 22)``, each ``(K,)``,
    ``g (3, K)``) by cofactors, with ``reg`` times the trace added to the diagonal."""
    h00, h01, h11, h02, h12, h22 = h
    tr = h00 + h11 + h22
    reg = reg * tr
    h00, h11, h22 = h00 + reg, h11 + reg, h22 + reg
    c00 = h11 * h22 - h12 * h12
    c01 = h02 * h12 - h01 * h22
    c02 = h01 * h12 - h02 * h11
    c11 = h00 * h22 - h02 * h02
    c12 = h01 * h02 - h00 * h12
    c22 = h00 * h11 - h01 * h01
    det = h00 * c00 + h01 * c01 + h02 * c02
    det = np.where(det != 0, det, 1e-300)
    x0 = (c00 * g[0] + c01 * g[1] + c02 * g[2]) / det
    x1 = (c01 * g[0] + c11 * g[1] + c12 * g[2]) / det
    x2 = (c02 * g[0] + c12 * g[1] + c22 * g[2]) / det
    return np.stack([x0, x1, x2])


_solve3 = solve_sym3


def _viscous_start_t(px, py, ux, uy, w):
    """Least-squares twist (minimum of ``sum w |v|^2``): the Newton start, ``(3, K)``."""
    qx, qy = -py, px
    ws = w.sum(0)
    h = (ws, np.zeros_like(ws), ws, (w * qx).sum(0), (w * qy).sum(0), (w * (qx * qx + qy * qy)).sum(0))
    g = np.stack([(w * ux).sum(0), (w * uy).sum(0), (w * (qx * ux + qy * uy)).sum(0)])
    return -_solve3(h, g)


def solve_body_velocity(p: NDArray[np.float64], u: NDArray[np.float64], weight: NDArray[np.float64],
                        eps_rel: float = 1e-6, iters_per_eps: int = 2, final_iters: int = 4,
                        return_info: bool = False, block: int = 4096, workers: int | None = None,
                        _grouped: bool = False):
    """Body twist minimising the dissipated power, for ``K`` instants at once.

    Parameters
    ----------
    p : (K, F, 2)
        Foot positions in the body frame (m).
    u : (K, F, 2)
        Shape-driven foot velocities in the body frame (m per unit phase, or m/s).
    weight : (K, F)
        Normal-load shares (0 for swing feet); each row should sum to 1.
    eps_rel : float
        Final smoothing relative to the rms stance-foot speed.
    iters_per_eps, final_iters : int
        Newton iterations per continuation level and at the final level
        (fixed counts: every instant gets the same arithmetic).
    return_info : bool
        Also return :class:`SolveInfo`.
    block : int
        Instants per block (blocks stay in cache); the result does not depend on it.
    workers : int, optional
        Threads working on blocks (numpy releases the GIL); default
        ``min(2, os.cpu_count())``.

    Returns
    -------
    xi : (K, 3)
        ``(v_x, v_y, omega)`` in the body frame, in the units of ``u``.
    """
    p = np.asarray(p, dtype=float)
    u = np.asarray(u, dtype=float)
    weight = np.asarray(weight, dtype=float)
    K = p.shape[0]
    kw = dict(eps_rel=eps_rel, iters_per_eps=iters_per_eps, final_iters=final_iters)
    # a block carries as many foot columns as its most loaded instant: group instants by their number of
    # loaded feet (zero-weight columns add exact zeros, so an instant's result does not depend on its block)
    n_loaded = np.count_nonzero(weight > 0, axis=-1)
    if not _grouped and K > 1 and np.any(n_loaded != n_loaded[0]):
        order = np.argsort(n_loaded, kind="stable")
        res = solve_body_velocity(p[order], u[order], weight[order], eps_rel=eps_rel, iters_per_eps=iters_per_eps,
                                  final_iters=final_iters, return_info=True, block=block, workers=workers,
                                  _grouped=True)
        xi = np.empty_like(res[0])
        xi[order] = res[0]
        return (xi, res[1]) if return_info else xi
    if block >= K:
        xi, info = _solve_block(p, u, weight, **kw)
    else:
        starts = list(range(0, K, block))
        nw = workers if workers is not None else min(2, os.cpu_count() or 1)

        def run(i0: int):
            return _solve_block(p[i0:i0 + block], u[i0:i0 + block], weight[i0:i0 + block], **kw)

        if nw > 1:
            with ThreadPoolExecutor(max_workers=nw) as pool:
                parts = list(pool.map(run, starts))
        else:
            parts = [run(i0) for i0 in starts]
        xi = np.concatenate([x for x, _ in parts])
        info = SolveInfo(max_step=max(i.max_step for _, i in parts), iterations=parts[0][1].iterations)
    return (xi, info) if return_info else xi


def _solve_block(p, u, weight, eps_rel, iters_per_eps, final_iters):
    """Newton with eps continuation on one block; returns ``(xi (K, 3), SolveInfo)``."""
    p = np.asarray(p, dtype=float)
    u = np.asarray(u, dtype=float)
    weight = np.asarray(weight, dtype=float)
    # keep only the columns that can carry load: stance feet first, pad with zero weight
    n_max = int(np.max(np.count_nonzero(weight > 0, axis=-1), initial=1))
    if n_max < weight.shape[-1]:
        order = np.argsort(~(weight > 0), axis=-1, kind="stable")[:, :n_max]
        p = np.take_along_axis(p, order[..., None], axis=1)
        u = np.take_along_axis(u, order[..., None], axis=1)
        weight = np.take_along_axis(weight, order, axis=1)
    px, py = np.ascontiguousarray(p[..., 0].T), np.ascontiguousarray(p[..., 1].T)   # (F, K)
    ux, uy = np.ascontiguousarray(u[..., 0].T), np.ascontiguousarray(u[..., 1].T)
    w = np.ascontiguousarray(weight.T)
    wsum = w.sum(0)
    scale = np.sqrt((w * (ux * ux + uy * uy)).sum(0) / np.where(wsum > 0, wsum, 1.0))
    scale = np.where(scale > 0, scale, 1e-300)
    xi = _viscous_start_t(px, py, ux, uy, w)
    schedule = [e for e in _EPS_SCHEDULE if e > eps_rel] + [eps_rel]
    n_it = 0
    for level, e_rel in enumerate(schedule):
        eps2 = (e_rel * scale) ** 2
        n = final_iters if level == len(schedule) - 1 else iters_per_eps
        for _ in range(n):
            g, h = _grad_hess_t(xi, px, py, ux, uy, w, eps2)
            step = -_solve3(h, g)
            # batched backtracking: P at a few step lengths along the Newton step, keep the best
            vx = xi[0] - xi[2] * py + ux
            vy = xi[1] + xi[2] * px + uy
            dvx = step[0] - step[2] * py
            dvy = step[1] + step[2] * px
            ax = vx[None] + _STEPS_A[:, None, None] * dvx[None]                  # (T, F, K)
            ay = vy[None] + _STEPS_A[:, None, None] * dvy[None]
            vals = (w[None] * np.sqrt(ax * ax + ay * ay + eps2[None, None])).sum(axis=1)   # (T, K)
            best_t = _STEPS_A[np.argmin(vals, axis=0)]
            xi = xi + best_t * step
            n_it += 1
    xi_out = np.ascontiguousarray(xi.T)
    # size of the last Newton step relative to the instant's twist scale (convergence check)
    rel = np.abs(best_t * step) / (np.abs(xi) + scale[None] * 1e-12 + 1e-300)
    return xi_out, SolveInfo(max_step=float(np.max(rel)) if rel.size else 0.0, iterations=n_it)


def solve_body_velocity_scipy(p: NDArray[np.float64], u: NDArray[np.float64], weight: NDArray[np.float64],
                              eps_rel: float = 1e-6) -> NDArray[np.float64]:
    """Reference solver: one ``scipy.optimize.minimize`` (BFGS) call per instant.

    Slow; used as an independent check in tests and as the baseline in
    ``benchmarks/bench_gm_build.py``. Same smoothing as :func:`solve_body_velocity`.
    """
    from scipy.optimize import minimize  # noqa: PLC0415

    p = np.asarray(p, dtype=float)
    u = np.asarray(u, dtype=float)
    weight = np.asarray(weight, dtype=float)
    out = np.zeros((p.shape[0], 3))
    for k in range(p.shape[0]):
        m = weight[k] > 0
        pk, uk, wk = p[k, m], u[k, m], weight[k, m]
        scale = float(np.sqrt(np.sum(wk * np.sum(uk * uk, -1)) / max(wk.sum(), 1e-300))) or 1e-300
        eps2 = (eps_rel * scale) ** 2

        def fun(x, pk=pk, uk=uk, wk=wk, eps2=eps2):
            vx = x[0] - x[2] * pk[:, 1] + uk[:, 0]
            vy = x[1] + x[2] * pk[:, 0] + uk[:, 1]
            s = np.sqrt(vx * vx + vy * vy + eps2)
            gx, gy = wk * vx / s, wk * vy / s
            grad = np.array([gx.sum(), gy.sum(), np.sum(-pk[:, 1] * gx + pk[:, 0] * gy)])
            return float(np.sum(wk * s)), grad

        x0 = np.zeros(3)
        res = minimize(fun, x0, jac=True, method="BFGS", options={"gtol": 1e-10 * max(scale, 1e-300), "maxiter": 500})
        out[k] = res.x
    return out
