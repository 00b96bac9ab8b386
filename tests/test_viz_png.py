"""The plan PNG: a valid, small image whose pixels show the map the right way up."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from PIL import Image
from shapely.geometry import Polygon
from test_viz_cases import BOXES, box_map, chained_plan, library

from arcnav.viz.plan_png import plan_figure, render_plan_png

REAL_MAPS = Path(__file__).resolve().parents[1].parent / "shared" / "maps-real"


@pytest.fixture(scope="module")
def case():
    lib = library()
    return box_map(), chained_plan(lib), lib


def _grey_at(png: Path, fig, xy) -> float:
    """Grey level (0..255) of the PNG pixel showing world point ``xy`` (located via the figure's axes)."""
    ax = fig.axes[0]
    px, py = ax.transData.transform(xy)
    img = np.asarray(Image.open(png).convert("L"), dtype=float)
    row, col = int(round(img.shape[0] - py)), int(round(px))
    return float(img[row - 1: row + 2, col - 1: col + 2].mean())


def test_png_is_valid_small_and_of_the_requested_size(case, tmp_path):
    m, plan, lib = case
    out = render_plan_png(tmp_path / "sub" / "plan.png", m, plan, lib, dpi=80, size_in=(6.0, 5.0))
    assert out == tmp_path / "sub" / "plan.png"
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    with Image.open(out) as im:
        im.verify()
    with Image.open(out) as im:
        assert im.format == "PNG" and im.size == (480, 400)
    assert out.stat().st_size < 150_000


def test_obstacles_are_dark_and_their_mirror_images_light(case, tmp_path):
    """Independent y-flip check: each box centre is dark, its mirror about the map's middle row is light."""
    m, plan, lib = case
    out = render_plan_png(tmp_path / "plan.png", m, plan, lib)
    fig = plan_figure(m, plan, lib)
    fig.canvas.draw()
    with Image.open(out) as im:
        assert im.size == (700, 600)
    ymid = (m.bounds[1] + m.bounds[3]) / 2
    for b in BOXES:
        cx, cy = (b[0] + b[2]) / 2, (b[1] + b[3]) / 2
        assert not m.is_occupied([cx, 2 * ymid - cy])  # the mirror point is free in the map
        assert _grey_at(out, fig, (cx, cy)) < 100, f"box centre {(cx, cy)} is not dark"
        assert _grey_at(out, fig, (cx, 2 * ymid - cy)) > 200, f"mirror of {(cx, cy)} is not light"


def test_swept_footprints_are_drawn(case, tmp_path):
    m, plan, lib = case
    fp = {s["primitive"]: Polygon([(0.9, 0.4), (-0.9, 0.4), (-0.9, -0.4), (0.9, -0.4)]) for s in plan["steps"]}
    plain = render_plan_png(tmp_path / "a.png", m, plan, lib)
    swept = render_plan_png(tmp_path / "b.png", m, plan, lib, footprints=fp)
    fig = plan_figure(m, plan, lib, footprints=fp)
    fig.canvas.draw()
    # 0.35 m left of the first cycle start: inside the wide given footprint, outside the bulk body (0.15 m).
    x, y, _ = plan["steps"][0]["start_pose"]
    assert _grey_at(plain, fig, (x, y + 0.35)) > 240
    assert _grey_at(swept, fig, (x, y + 0.35)) < 235


@pytest.mark.skipif(not (REAL_MAPS / "Berlin_0_256.map").exists(), reason="shared real maps not present")
def _berlin_straight(cycles):
    """The test library, Berlin at 0.5 m/cell, and a straight plan of ``cycles`` from a free cell in its middle."""
    from arcnav.maps.load import load_map

    lib = library()
    m = load_map(REAL_MAPS / "Berlin_0_256.map", resolution_m=0.5)
    free = np.argwhere(~m.occupied)
    c = m.cell_center(*free[len(free) // 2])
    return lib, m, chained_plan(lib, ids=["f+5.0_k0.0"] * cycles, start=(c[0], c[1], 0.0))


def test_real_street_map_png_stays_small(tmp_path):

    lib, m, plan = _berlin_straight(20)
    out = render_plan_png(tmp_path / "berlin.png", m, plan, lib)
    assert out.stat().st_size < 150_000


def test_view_box_zooms_only_where_the_plan_is_small():
    from arcnav.viz.plan_png import ZOOM_SHARE, view_box

    bounds = (0.0, 0.0, 100.0, 80.0)
    # a 10 m route with 2 m of margin: a 14 m square around its middle, inside the map
    box = view_box(bounds, np.array([[40.0, 40.0], [50.0, 42.0]]), 2.0)
    assert box == pytest.approx((38.0, 34.0, 52.0, 48.0))
    # near the edge the square slides inside rather than being cut
    box = view_box(bounds, np.array([[1.0, 1.0], [5.0, 3.0]]), 2.0)
    assert box[0] == 0.0 and box[1] == 0.0 and box[2] - box[0] == pytest.approx(8.0)
    # a route across most of the map: the whole map
    assert view_box(bounds, np.array([[5.0, 5.0], [5.0 + ZOOM_SHARE * 100.0, 10.0]]), 1.0) == bounds
    assert view_box(bounds, np.zeros((0, 2)), 1.0) == bounds


def test_real_map_picture_zooms_to_a_short_plan(tmp_path):

    lib, m, plan = _berlin_straight(8)
    fig = plan_figure(m, plan, lib)
    x0, x1 = fig.axes[0].get_xlim()
    y0, y1 = fig.axes[0].get_ylim()
    path = np.asarray(plan["path"])[:, :2]
    assert x1 - x0 < 0.3 * (m.bounds[2] - m.bounds[0])            # zoomed in on a 128 m map
    assert (path[:, 0] >= x0).all() and (path[:, 0] <= x1).all() and (path[:, 1] >= y0).all() and (path[:, 1] <= y1).all()
    assert "view:" in fig.axes[0].get_title()


def test_cli_writes_a_picture_of_a_query_without_a_plan(tmp_path, capsys):
    # Berlin's street at (120, 64) is a pocket the swept body cannot enter (tests/test_planning_pocket.py)
    if not (REAL_MAPS / "Berlin_0_256.map").exists():
        pytest.skip("../shared/maps-real is not beside the checkout")
    from arcnav.cli.main import run

    out = tmp_path / "nope.png"
    code = run(["plan", str(REAL_MAPS / "Berlin_0_256.map"), "--resolution", "0.5", "--start", "5,64,0",
                "--goal", "120,64,0", "--png", str(out)])
    err = capsys.readouterr().err
    assert code == 1 and "goal unreachable" in err
    img = Image.open(out)
    assert img.format == "PNG" and img.size == (700, 600)
