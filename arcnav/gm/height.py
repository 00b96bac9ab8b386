"""Local connection and rotational height functions.

The Coulomb body velocity is nonlinear in the shape velocity, so the local
connection is the column linearisation ``A(r) = [xi(r, e_1), xi(r, e_2)]``
(``../shared/docs/gm-model.md`` sec. 4). Two shape spaces:

* the two-wave template ``(w1, w2)``, legs prescribed by the polar angle of
  ``(w1, w2)``;
* the three-wave cylinder ``(phi, w3)`` with ``w1 = a cos(phi)``,
  ``w2 = a sin(phi)`` (``phi`` is the absolute body-wave phase, periodic).

Height function (conventional curl): ``H = d A^th_2 / d x_1 - d A^th_1 / d x_2``.
On the cylinder a gait ``w3 = f(phi)`` is closed by the reference loop
``w3 = 0`` and Stokes gives::

    dtheta(gait) = dtheta(ref) - int_0^{2 pi} int_0^{f(phi)} H(phi, s) ds dphi

(the region under the curve lies to the right of the curve traversed with
increasing ``phi``, hence the minus sign; :func:`area_turning` applies it and
the tests check it against :func:`line_integral`). Contact switches make ``A``
jump in ``phi`` (the switch phases do not depend on ``w3``), so ``H`` has
ridges; :func:`area_turning` uses the exact discrete curl on grid cells, which
integrates those jumps exactly.
"""
from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from arcnav.gm.integrate import body_velocity
from arcnav.gm.robot import Gait, Robot
from arcnav.gm.shape import shape_bases

__all__ = [
    "CylinderConnection",
    "PlaneConnection",
    "cylinder_connection",
    "plane_connection",
    "cylinder_height",
    "plane_height",
    "area_turning",
    "line_integral",
    "contact_switch_phases",
    "cylinder_phi_nodes",
]

TWO_PI = 2.0 * np.pi


@dataclass(frozen=True)
class CylinderConnection:
    """``A (n_phi, n_w, 3, 2)`` at nodes ``phi_rad (n_phi,)`` x ``w3_rad (n_w,)``; columns d/dphi, d/dw3."""

    phi_rad: NDArray[np.float64]
    w3_rad: NDArray[np.float64]
    A: NDArray[np.float64]


@dataclass(frozen=True)
class PlaneConnection:
    """``A (n1, n2, 3, 2)`` at nodes ``w1_rad (n1,)`` x ``w2_rad (n2,)``; columns d/dw1, d/dw2."""

    w1_rad: NDArray[np.float64]
    w2_rad: NDArray[np.float64]
    A: NDArray[np.float64]


def _cyl_shapes(gait: Gait, phi: NDArray[np.float64], w3: NDArray[np.float64]):
    a = gait.amplitude_rad
    w = np.stack([a * np.cos(phi), a * np.sin(phi), w3], axis=-1)
    e_phi = np.stack([-a * np.sin(phi), a * np.cos(phi), np.zeros_like(phi)], axis=-1)
    e_w = np.zeros_like(w)
    e_w[..., 2] = 1.0
    return w, e_phi, e_w


def _columns(robot: Robot, gait: Gait, bases, w, e1, e2, tangent: bool = False, h: float = 1e-4) -> NDArray[np.float64]:
    """``(K, 3, 2)``: body velocities for unit shape velocities ``e1`` and ``e2`` at shapes ``w (K, 3)``.

    With ``tangent`` the second column is instead the derivative of the body
    velocity along ``e2`` at the shape velocity ``e1``:
    ``(xi(e1 + h e2) - xi(e1 - h e2)) / 2h`` (the response to a small ``e2``
    rate added on top of the ``e1`` motion).
    """
    K = w.shape[0]
    if not tangent:
        xi = body_velocity(robot, gait, bases, np.concatenate([w, w]), np.concatenate([e1, e2]))
        return np.stack([xi[:K], xi[K:]], axis=-1)
    xi = body_velocity(robot, gait, bases, np.concatenate([w, w, w]), np.concatenate([e1, e1 + h * e2, e1 - h * e2]))
    return np.stack([xi[:K], (xi[K:2 * K] - xi[2 * K:]) / (2 * h)], axis=-1)


def cylinder_phi_nodes(robot: Robot, gait: Gait, n_phi: int, switch_aware: bool = False) -> NDArray[np.float64]:
    """``phi`` nodes of the cylinder grid, sorted in ``[0, 2 pi)``.

    Uniform cell midpoints ``(i + 1/2) 2 pi / n_phi``; with ``switch_aware``
    each contact-switch phase also gets a node pair ``phi_s -/+ h/2`` (``h`` a
    twentieth of a cell) so that the jump of the connection sits at the centre
    of its own thin cell, where :func:`area_turning` evaluates the gait.
    """
    d = TWO_PI / n_phi
    nodes = np.asarray((np.arange(n_phi) + 0.5) * d, dtype=np.float64)
    if not switch_aware:
        return nodes
    h = d / 20.0
    sw = contact_switch_phases(robot, gait)
    pairs = np.mod(np.concatenate([sw - h / 2, sw + h / 2]), TWO_PI)
    gap = np.abs(((nodes[:, None] - sw[None, :]) + np.pi) % TWO_PI - np.pi).min(axis=1)
    return np.sort(np.concatenate([nodes[gap > 0.25 * d], pairs]))


def cylinder_connection(robot: Robot, gait: Gait, k1: float, n_phi: int = 180, w3_max_rad: float = np.radians(25.0),
                        n_w: int = 51, switch_aware: bool = False, tangent: bool = False) -> CylinderConnection:
    """Column-linearised connection on the ``(phi, w3)`` cylinder (forward body wave).

    ``phi`` nodes from :func:`cylinder_phi_nodes`, ``w3`` nodes
    ``linspace(-w3_max, w3_max, n_w)``. ``tangent`` replaces the ``w3`` column
    by the tangent linearisation about the body-wave motion (see ``_columns``).
    """
    phi = cylinder_phi_nodes(robot, gait, n_phi, switch_aware)
    w3 = np.linspace(-w3_max_rad, w3_max_rad, n_w)
    P, Wg = np.meshgrid(phi, w3, indexing="ij")
    w, e_phi, e_w = _cyl_shapes(gait, P.ravel(), Wg.ravel())
    A = _columns(robot, gait, shape_bases(robot.n_segments, gait.k0, k1), w, e_phi, e_w, tangent=tangent)
    return CylinderConnection(phi_rad=phi, w3_rad=w3, A=A.reshape(len(phi), n_w, 3, 2))


def _phi_cells(phi: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Widths and centres of the periodic cells between consecutive ``phi`` nodes."""
    nxt = np.concatenate([phi[1:], phi[:1] + TWO_PI])
    return nxt - phi, np.mod(0.5 * (phi + nxt), TWO_PI)


def plane_connection(robot: Robot, gait: Gait, w_max_rad: float = np.radians(55.0), n: int = 61
                     ) -> PlaneConnection:
    """Column-linearised connection on the two-wave ``(w1, w2)`` plane (``w3 = 0``).

    An even ``n`` keeps the origin (where the leg phase is undefined) off the grid.
    """
    if n % 2:
        n += 1
    g1 = np.linspace(-w_max_rad, w_max_rad, n)
    W1, W2 = np.meshgrid(g1, g1, indexing="ij")
    w = np.stack([W1.ravel(), W2.ravel(), np.zeros(W1.size)], axis=-1)
    e1 = np.zeros_like(w)
    e1[:, 0] = 1.0
    e2 = np.zeros_like(w)
    e2[:, 1] = 1.0
    A = _columns(robot, gait, shape_bases(robot.n_segments, gait.k0, 0.0), w, e1, e2)
    return PlaneConnection(w1_rad=g1, w2_rad=g1, A=A.reshape(n, n, 3, 2))


def cylinder_height(conn: CylinderConnection, row: int = 2) -> NDArray[np.float64]:
    """Discrete curl on cells, ``(n_phi, n_w - 1)``; cell ``i`` spans ``phi_i .. phi_{i+1}`` (periodic).

    ``H = (<A_w>_{i+1} - <A_w>_i) / dphi - (<A_phi>_{j+1} - <A_phi>_j) / dw``
    with edge averages (trapezoid), so the sum of ``H dphi dw`` over any block
    of cells equals the trapezoid line integral around the block.
    """
    Ap = conn.A[..., row, 0]
    Aw = conn.A[..., row, 1]
    dphi = _phi_cells(conn.phi_rad)[0][:, None]
    dw = np.diff(conn.w3_rad)
    Aw_edge = 0.5 * (Aw[:, 1:] + Aw[:, :-1])                     # (n_phi, n_w-1) on phi-lines
    Ap_edge = 0.5 * (Ap[1:] + Ap[:-1])                           # interior phi edges
    Ap_edge = np.concatenate([Ap_edge, 0.5 * (Ap[:1] + Ap[-1:])], axis=0)   # wrap edge (last -> first)
    dAw = (np.roll(Aw_edge, -1, axis=0) - Aw_edge) / dphi
    dAp = (Ap_edge[:, 1:] - Ap_edge[:, :-1]) / dw[None]
    return dAw - dAp


def plane_height(conn: PlaneConnection, row: int = 2) -> NDArray[np.float64]:
    """Discrete curl ``d A_2/d w1 - d A_1/d w2`` at cell centres, ``(n1 - 1, n2 - 1)``."""
    A1 = conn.A[..., row, 0]
    A2 = conn.A[..., row, 1]
    d1 = np.diff(conn.w1_rad)[:, None]
    d2 = np.diff(conn.w2_rad)[None, :]
    A2e = 0.5 * (A2[:, 1:] + A2[:, :-1])
    A1e = 0.5 * (A1[1:] + A1[:-1])
    return (A2e[1:] - A2e[:-1]) / d1 - (A1e[:, 1:] - A1e[:, :-1]) / d2


def area_turning(H: NDArray[np.float64], conn: CylinderConnection, f: Callable[[NDArray[np.float64]], NDArray[np.float64]],
                 sub: int = 8) -> float:
    """``-int dphi int_0^{f(phi)} H ds`` (radians): the gait's turning minus the reference loop's.

    ``f`` maps phases (rad) to ``w3`` (rad). ``H`` is constant on each cell;
    the area under the curve inside a cell is averaged over ``sub`` phases
    across the cell (partial cells in ``w3`` included).
    """
    dphi, _ = _phi_cells(conn.phi_rad)
    t = (np.arange(sub) + 0.5) / sub
    phis = np.mod(conn.phi_rad[:, None] + dphi[:, None] * t[None, :], TWO_PI)      # (n_phi, sub)
    fv = np.asarray(f(phis.ravel()), dtype=float).reshape(phis.shape)
    edges = conn.w3_rad
    if np.any(np.abs(fv) > max(abs(edges[0]), abs(edges[-1])) + 1e-12):
        raise ValueError("the gait leaves the height function's w3 range")
    lo = np.minimum(0.0, fv)[..., None]
    hi = np.maximum(0.0, fv)[..., None]
    overlap = np.clip(np.minimum(edges[1:], hi) - np.maximum(edges[:-1], lo), 0.0, None)   # (n_phi, sub, n_w-1)
    signed = (np.sign(fv)[..., None] * overlap).mean(axis=1)
    return float(-np.sum(H * signed * dphi[:, None]))


def contact_switch_phases(robot: Robot, gait: Gait) -> NDArray[np.float64]:
    """Body-wave phases in ``[0, 2 pi)`` where some foot lands or lifts (forward body wave), sorted."""
    n = robot.n_segments
    j = np.arange(n, dtype=float)
    base = -TWO_PI * gait.leg_k * j / n + gait.body_leg_phase_rad       # psi = phi + base (left)
    sides = [0.0, np.pi] if gait.leg_template == "antiphase" else [0.0]
    out = []
    for side in sides:
        for edge in (0.0, TWO_PI * gait.duty_factor):
            out.append(np.mod(edge - base - side, TWO_PI))
    return np.unique(np.round(np.concatenate(out), 12))


def _piecewise_nodes(breaks: NDArray[np.float64], n: int, order: int = 6) -> tuple[NDArray, NDArray]:
    """Gauss-Legendre nodes and weights on ``[0, 2 pi)`` with no panel straddling a break."""
    edges = np.unique(np.concatenate([np.linspace(0.0, TWO_PI, max(n // order, 1) + 1), np.mod(breaks, TWO_PI)]))
    x, wts = np.polynomial.legendre.leggauss(order)
    a, b = edges[:-1], edges[1:]
    nodes = (0.5 * (b - a))[:, None] * x[None] + (0.5 * (a + b))[:, None]
    weights = (0.5 * (b - a))[:, None] * wts[None]
    return nodes.ravel(), weights.ravel()


def line_integral(robot: Robot, gait: Gait, k1: float, f: Callable[[NDArray[np.float64]], NDArray[np.float64]],
                  df: Callable[[NDArray[np.float64]], NDArray[np.float64]], n: int = 720, row: int = 2,
                  tangent: bool = False) -> float:
    """``int A^row . dr`` along ``w3 = f(phi)`` minus along ``w3 = 0``.

    Gauss-Legendre panels (about ``n`` nodes) split at the contact switches,
    where the connection jumps, so the quadrature converges fast. ``tangent``:
    the tangent linearisation of the ``w3`` column (see ``_columns``).
    """
    phi, quad_w = _piecewise_nodes(contact_switch_phases(robot, gait), n)
    bases = shape_bases(robot.n_segments, gait.k0, k1)
    fv = np.asarray(f(phi), dtype=float)
    w, e_phi, e_w = _cyl_shapes(gait, phi, fv)
    A = _columns(robot, gait, bases, w, e_phi, e_w, tangent=tangent)
    w0, e0, ew0 = _cyl_shapes(gait, phi, np.zeros_like(phi))
    A0 = _columns(robot, gait, bases, w0, e0, ew0)
    gait_int = np.sum(quad_w * (A[:, row, 0] + A[:, row, 1] * np.asarray(df(phi), dtype=float)))
    ref_int = np.sum(quad_w * A0[:, row, 0])
    return float(gait_int - ref_int)
