"""What to tell a user when the lattice search ends without a plan: where it was stuck and what would fit.

:func:`explain` appends to a failure's reason, cheaply (a few milliseconds; it never searches):

* the **narrowest gap on the body-centre corridor** -- the widest route for the body centre from
  the start to the goal, and the narrowest gap it must cross -- and its width against the swept
  body's (the straight cycle's footprint across, with the 2 cm margin): a gap narrower than the
  body explains a flood; one wider says the trouble is turning room, not width;
* "**conservative check**": the search tests cycles against disc covers on a distance field,
  which add up to about ``sqrt 2`` field cells plus ``sqrt 2`` disc spacings; where the gap is
  within that of the body's width, an exact check might find a cycle;
* the **nearest start that fits** when no cycle is free at the start, and the nearest goal pose
  that fits when none does near the goal: a ring search of positions and headings about the pose
  with the search's own check.
"""
from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from arcnav.planning.problem import PlanningContext, Query
from arcnav.se2 import PoseLike

__all__ = ["explain", "nearest_fitting_pose", "corridor_bottleneck"]


def nearest_fitting_pose(fits: Callable[[PoseLike], bool], pose: PoseLike, max_m: float = 1.5,
                         step_m: float = 0.1) -> tuple[float, float, float] | None:
    """The nearest pose to ``pose`` (positions on rings of ``step_m``, 24 headings each, the given heading
    first) at which ``fits`` holds, within ``max_m``; None when there is none."""
    x0, y0, th0 = (float(v) for v in pose)
    heads = [th0] + [th0 + s * k * math.pi / 12 for k in range(1, 13) for s in (1, -1)][:23]
    for ring in range(0, int(round(max_m / step_m)) + 1):
        r = ring * step_m
        n = 1 if ring == 0 else max(6, int(round(2 * math.pi * r / step_m)))
        for th in heads:
            for i in range(n):
                a = 2 * math.pi * i / n
                p = (x0 + r * math.cos(a), y0 + r * math.sin(a), math.atan2(math.sin(th), math.cos(th)))
                if fits(p):
                    return p
    return None


def corridor_bottleneck(ctx: PlanningContext, q: Query, dist: np.ndarray | None = None) -> tuple[float, float, float] | None:
    """``(x, y, width_m)`` of the narrowest gap the widest body-centre route from start to goal must cross.

    The widest route maximises the least clearance along it: the largest ``t`` for which the start and the
    goal are connected through corridor cells whose best clearance (the distance field's maximum in the cell)
    is at least ``t`` (bisection over 8-connected components). The width is ``2 t``; the place, the route's cell
    at that level nearest to both sides it joins. ``dist`` is not needed (kept for callers that have it).
    """
    from scipy import ndimage  # noqa: PLC0415  (only when a search failed)

    grid, df = ctx.corridor, ctx.dfield
    f = np.asarray(df.field)
    H, W = grid.passable.shape
    b = int(round(grid.cell_m / df.h_m))
    C = f[: H * b, : W * b].reshape(H, b, W, b).max(axis=(1, 3)).astype(float)
    sr, sc = (int(v) for v in grid.cell_of(np.array(q.start[:2])))
    gr, gc = (int(v) for v in grid.cell_of(np.array(q.goal[:2])))
    eight = np.ones((3, 3), dtype=bool)

    def joined(t: float) -> np.ndarray | None:
        lab, _ = ndimage.label(t <= C, structure=eight)
        return lab if lab[sr, sc] > 0 and lab[sr, sc] == lab[gr, gc] else None

    lo, hi = 0.0, float(min(C[sr, sc], C[gr, gc]))
    if joined(lo + 1e-9) is None:
        return None
    for _ in range(30):
        mid = 0.5 * (lo + hi)
        if joined(mid) is not None:
            lo = mid
        else:
            hi = mid
        if hi - lo < 1e-3:
            break
    lab = joined(lo)
    assert lab is not None
    # the place: a cell of the route at the bottleneck's level (between lo and hi), nearest to both the start's
    # and the goal's side at the level above (where they part)
    band = (lab == lab[sr, sc]) & (hi > C)
    above, _ = ndimage.label(hi <= C, structure=eight)

    def side(r0: int, c0: int) -> np.ndarray:
        m: np.ndarray = above == above[r0, c0] if above[r0, c0] > 0 else np.zeros_like(band)
        m[r0, c0] = True
        return m

    d = ndimage.distance_transform_edt(~side(sr, sc)) + ndimage.distance_transform_edt(~side(gr, gc))
    r, c = np.unravel_index(int(np.argmin(np.where(band, d, np.inf))), C.shape)
    ox, oy = grid.origin_xy_m
    return ox + (c + 0.5) * grid.cell_m, oy + (r + 0.5) * grid.cell_m, 2.0 * lo


def _body_width_m(ctx: PlanningContext) -> float:
    """The swept body's width across (m): twice the largest |y| of the straightest forward successor's footprint."""
    succ = ctx.successors.primitives
    fwd = [i for i, p in enumerate(succ) if str(p.direction) == "forward"] or list(range(len(succ)))
    j = min(fwd, key=lambda i: abs(succ[i].a3_deg))
    ys = np.asarray(ctx.cycles.footprints[j].exterior.coords)[:, 1]
    return float(2.0 * np.max(np.abs(ys)))


def explain(ctx: PlanningContext, q: Query, reason: str, dist: np.ndarray | None) -> str:
    """``reason`` with what the user can act on (module doc) appended."""
    out = [reason]
    fits = ctx.cycles.fits_at
    if not fits(q.start):
        p = nearest_fitting_pose(fits, q.start)
        out.append("no cycle fits at the start" + (f"; the nearest start that fits: ({p[0]:.2f}, {p[1]:.2f}, "
                                                     f"{math.degrees(p[2]):.0f} deg)" if p else " within 1.5 m"))
        return "; ".join(out)
    if not fits(q.goal):
        p = nearest_fitting_pose(fits, q.goal)
        if p is not None:
            out.append(f"no cycle fits at the goal pose; the nearest goal that fits: ({p[0]:.2f}, {p[1]:.2f}, "
                       f"{math.degrees(p[2]):.0f} deg)")
    if dist is not None:
        b = corridor_bottleneck(ctx, q, dist)
        if b is not None:
            body = _body_width_m(ctx)
            slack = math.sqrt(2.0) * (ctx.dfield.h_m + ctx.opts.disc_spacing_m)
            x, y, wid = b
            said = f"the corridor's narrowest point is at ({x:.2f}, {y:.2f}), {wid:.2f} m wide, the swept body {body:.2f} m"
            if wid < body:
                said += ": the body does not fit through"
            elif wid < body + slack:
                said += (f": it fits within the conservative check's {slack:.2f} m (an exact check might find a "
                         "cycle through)")
            else:
                said += (": wide enough, so turning room, not width, stops the body there (backward cycles, a "
                         "longer search or a goal heading that needs less turning may help)")
            out.append(said)
    return "; ".join(out)
