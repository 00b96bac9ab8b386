"""What the pictures say about a plan's direction and its goal: backward cycles dashed (PNG) and on their own
entity (Rerun), the goal's heading tolerance as a wedge about the goal arrow."""
from __future__ import annotations

import math

import numpy as np
import pytest
from matplotlib.collections import LineCollection
from matplotlib.patches import Wedge
from PIL import Image
from rrd_reading import Recording
from test_viz_cases import box_map, chained_plan, library

from arcnav.viz import palette as pal
from arcnav.viz.plan_png import plan_figure, render_plan_png
from arcnav.viz.rerun_log import log_plan_recording

FWD, BWD = "f+0.0_k0.0", "b+0.0_k0.0"
START = (1.0, 1.0, 0.0)


@pytest.fixture(scope="module")
def lib():
    return library()


def _plan(lib, ids, tol=(0.3, 0.25)):
    d = chained_plan(lib, ids=ids, start=START)
    d["goal_tolerance"] = {"xy_m": tol[0], "theta_rad": tol[1], "any_heading": tol[1] >= math.pi}
    return d


def _arc_collection(fig, n):
    ax = fig.axes[0]
    (lc,) = [c for c in ax.collections if isinstance(c, LineCollection) and len(c.get_segments()) == n
             and len({len(s) for s in c.get_segments()}) >= 1 and c.get_linewidths()[0] > 2.0]
    return lc


def test_backward_cycles_are_dashed_with_a_legend_entry(lib):
    ids = (FWD,) * 3 + (BWD,) * 5
    fig = plan_figure(box_map(), _plan(lib, ids), lib)
    styles = _arc_collection(fig, len(ids)).get_linestyles()
    dashed = [ls[1] is not None for ls in styles]
    assert dashed == [False] * 3 + [True] * 5
    labels = [t.get_text() for t in fig.legends[0].get_texts()]
    assert "walked backward (5 cycles)" in labels
    assert "5 backward" in fig.axes[0].get_title()


def test_a_forward_plan_has_no_dashes_and_no_backward_legend(lib):
    fig = plan_figure(box_map(), _plan(lib, (FWD,) * 6), lib)
    assert all(ls[1] is None for ls in _arc_collection(fig, 6).get_linestyles())
    assert not any("backward" in t.get_text() for t in fig.legends[0].get_texts())
    assert "backward" not in fig.axes[0].get_title()


@pytest.mark.parametrize("tol_theta", [0.25, 0.6])
def test_goal_heading_tolerance_is_a_wedge_about_the_goal_arrow(lib, tol_theta):
    plan = _plan(lib, (FWD,) * 4, tol=(0.3, tol_theta))
    fig = plan_figure(box_map(), plan, lib)
    (w,) = [p for p in fig.axes[0].patches if isinstance(p, Wedge)]
    goal = plan["goal"]
    assert w.center == pytest.approx(goal[:2])
    assert (w.theta1, w.theta2) == pytest.approx((math.degrees(goal[2] - tol_theta), math.degrees(goal[2] + tol_theta)))
    assert w.r > 0.3  # reaches past the position tolerance circle
    labels = [t.get_text() for t in fig.legends[0].get_texts()]
    assert f"goal tolerance 0.3 m, {math.degrees(tol_theta):.1f} deg" in labels


def test_any_heading_draws_no_wedge_and_says_so(lib):
    fig = plan_figure(box_map(), _plan(lib, (FWD,) * 4, tol=(0.3, math.pi)), lib)
    assert not [p for p in fig.axes[0].patches if isinstance(p, Wedge)]
    assert "goal tolerance 0.3 m, any heading" in [t.get_text() for t in fig.legends[0].get_texts()]


def _green_fraction(png, fig, pts):
    """Fraction of the world points ``pts`` whose PNG pixel shows the straight-cycle colour (green)."""
    img = np.asarray(Image.open(png).convert("RGB"), dtype=float)
    ax = fig.axes[0]
    hits = 0
    for xy in pts:
        px, py = ax.transData.transform(xy)
        r, g, b = img[int(round(img.shape[0] - py)), int(round(px))]
        hits += (g - r > 50) and (g - b > 10)
    return hits / len(pts)


def test_png_dashes_leave_gaps_along_a_backward_arc(lib, tmp_path):
    """Oracle: the pixels along the arc. A forward straight run is green all along; the same run walked
    backward shows gaps between its dashes (the start and goal arrows, 0.72 m, left out)."""
    n = 16  # 4.8 m of straight cycles at y = 1 (clear of the boxes)
    for ids, start, expect_gaps in (((FWD,) * n, (1.0, 1.0, 0.0), False), ((BWD,) * n, (8.0, 1.0, 0.0), True)):
        plan = chained_plan(lib, ids=ids, start=start)
        plan["goal_tolerance"] = {"xy_m": 0.05, "theta_rad": 0.05, "any_heading": False}
        fig = plan_figure(box_map(), plan, lib, dpi=100, size_in=(7.0, 6.0))
        fig.canvas.draw()  # the constrained layout places the axes when drawn
        png = render_plan_png(tmp_path / f"p{expect_gaps}.png", box_map(), plan, lib, dpi=100, size_in=(7.0, 6.0))
        a, b = sorted((start[0], plan["goal"][0]))
        # the middle of every cycle (the dots where cycles meet left out), away from the arrows
        mids = [np.linspace(*sorted((st["start_pose"][0], st["end_pose"][0])), 40)[10:-10] for st in plan["steps"]]
        xs = np.concatenate(mids)
        xs = xs[(xs > a + 0.9) & (xs < b - 0.9)]
        frac = _green_fraction(png, fig, np.c_[xs, np.full_like(xs, 1.0)])
        if expect_gaps:
            assert 0.3 < frac < 0.85, frac
        else:
            assert frac > 0.95, frac


def test_rerun_backward_cycles_are_their_own_entity(lib, tmp_path):
    ids = (FWD,) * 3 + (BWD,) * 4
    plan = _plan(lib, ids)
    log_plan_recording(tmp_path / "b.rrd", box_map(), plan, lib, recording_id="test-backward")
    rec = Recording(tmp_path / "b.rrd")
    assert "/world/plan/backward" in rec.entities
    strips = [np.asarray(s) for s in rec.column("/world/plan/backward", "LineStrips2D:strips")[0]]
    colors = rec.column("/world/plan/backward", "LineStrips2D:colors")[0]
    assert len(strips) >= 4 * 3  # several dashes per backward cycle
    assert tuple(int(c) >> 24 & 255 for c in np.atleast_1d(colors))[:1] == (pal.BACKWARD[0],)
    # every dash lies on the backward part of the path (x between the start of cycle 3 and the end)
    x3 = plan["steps"][3]["start_pose"][0]
    pts = np.vstack(strips)
    lo, hi = min(x3, plan["goal"][0]), max(x3, plan["goal"][0])
    assert (pts[:, 0] >= lo - 1e-6).all() and (pts[:, 0] <= hi + 1e-6).all()
    assert np.allclose(pts[:, 1], START[1], atol=1e-6)
    assert "walked backward" in rec.column("/legend", "TextDocument:text")[0][0]


def test_rerun_forward_plan_has_no_backward_entity(lib, tmp_path):
    log_plan_recording(tmp_path / "f.rrd", box_map(), _plan(lib, (FWD,) * 4), lib, recording_id="test-forward")
    assert "/world/plan/backward" not in Recording(tmp_path / "f.rrd").entities
