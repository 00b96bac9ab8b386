"""Moving AI .map / .scen: the real street maps and small hand-made grids."""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import shapely

from arcnav.errors import InputError
from arcnav.maps import load_map, load_scenarios, validate_scenario

REAL = Path(__file__).resolve().parents[1].parent / "shared" / "maps-real"
needs_real = pytest.mark.skipif(not REAL.is_dir(), reason="../shared/maps-real is not beside the repository")
CITIES = ["Berlin_0_256", "Denver_1_256"]


def text_grid(path: Path) -> list[str]:
    """Oracle: the grid rows of a .map file, top row first, read with plain string ops."""
    lines = path.read_text().splitlines()
    return lines[lines.index("map") + 1 :][: int(lines[1].split()[1])]


@needs_real
@pytest.mark.parametrize("city", CITIES)
def test_known_cells_land_at_hand_computed_world_points(city):
    rows = text_grid(REAL / f"{city}.map")
    h, w = len(rows), len(rows[0])
    res = 0.5
    m = load_map(REAL / f"{city}.map", resolution_m=res)
    assert m.shape == (h, w) == (256, 256)
    assert m.bounds == (0.0, 0.0, w * res, h * res)
    rng = np.random.default_rng(0)
    for _ in range(400):
        col, row = int(rng.integers(w)), int(rng.integers(h))
        x, y = (col + 0.5) * res, (h - row - 0.5) * res  # formats.md
        blocked = rows[row][col] in "@OTW"
        assert bool(m.is_occupied([x, y])) is blocked, (col, row, rows[row][col])
        assert bool(shapely.intersects_xy(m.obstacles, x, y)) is blocked
    assert m.occupied.sum() == sum(r.count("@") + r.count("T") + r.count("O") + r.count("W") for r in rows)
    assert m.obstacles.area == pytest.approx(m.occupied.sum() * res**2)


@needs_real
@pytest.mark.parametrize("city", CITIES)
def test_scenarios_attached_and_consistent(city):
    res = 0.25
    m = load_map(REAL / f"{city}.map", resolution_m=res)
    lines = [ln for ln in (REAL / f"{city}.map.scen").read_text().splitlines()[1:] if ln.strip()]
    assert len(m.scenarios) == len(lines)
    f = lines[0].split("\t")
    s = m.scenarios[0]
    sx, sy, gx, gy = (int(v) for v in f[4:8])
    assert s.start[:2] == pytest.approx(((sx + 0.5) * res, (256 - sy - 0.5) * res))
    assert s.goal[:2] == pytest.approx(((gx + 0.5) * res, (256 - gy - 0.5) * res))
    # heading toward the goal, the same at both ends; any heading accepted at the goal
    assert s.start[2] == pytest.approx(math.atan2(s.goal[1] - s.start[1], s.goal[0] - s.start[0]))
    assert s.goal[2] == s.start[2] and s.goal_tol_theta_rad == pytest.approx(math.pi)
    assert s.extra["optimal_length_cells"] == pytest.approx(float(f[8]))
    assert s.name == f"b{int(f[0])}-0"
    for sc in m.scenarios:
        validate_scenario(m, sc.start, sc.goal)  # the benchmark's cells are free
        # the optimal 8-connected length is never shorter than the straight line
        d_cells = math.dist(sc.start[:2], sc.goal[:2]) / res
        assert sc.extra["optimal_length_cells"] >= d_cells - 1e-6
        assert sc.extra["optimal_length_m"] == pytest.approx(sc.extra["optimal_length_cells"] * res)
    assert load_scenarios(REAL / f"{city}.map.scen", m) == m.scenarios


def write_map(tmp_path: Path, rows: list[str], name: str = "g") -> Path:
    p = tmp_path / f"{name}.map"
    p.write_text(f"type octile\nheight {len(rows)}\nwidth {len(rows[0])}\nmap\n" + "\n".join(rows) + "\n")
    return p


def test_small_grid_every_character(tmp_path):
    rows = ["@OTW", ".GS.", "...@"]
    m = load_map(write_map(tmp_path, rows), resolution_m=2.0)
    assert m.occupied.tolist() == [[False, False, False, True], [False, False, False, False], [True] * 4]
    assert m.is_occupied([7.0, 1.0]) and not m.is_occupied([1.0, 1.0])
    assert not m.scenarios and not m.unknown.any()


def test_crlf_and_sibling_scen(tmp_path):
    p = tmp_path / "c.map"
    p.write_bytes(b"type octile\r\nheight 2\r\nwidth 3\r\nmap\r\n...\r\n.@.\r\n")
    (tmp_path / "c.map.scen").write_text("version 1\n3\tc.map\t3\t2\t0\t0\t2\t1\t2.41421356\n")
    m = load_map(p, resolution_m=1.0)
    assert m.occupied.tolist() == [[False, True, False], [False, False, False]]
    (s,) = m.scenarios
    assert s.start[:2] == (0.5, 1.5) and s.goal[:2] == (2.5, 0.5)
    assert s.start[2] == pytest.approx(math.atan2(-1.0, 2.0))
    assert s.name == "b3-0" and s.extra["goal_cell"] == (2, 1)


@pytest.mark.parametrize(
    "scen, match",
    [
        ("version 1\n0\tg.map\t9\t9\t0\t0\t1\t1\t1.4\n", "9 x 9 map"),
        ("version 1\n0\tg.map\t3\t2\t5\t0\t1\t1\t1.4\n", "outside"),
        ("version 1\n0\tg.map\t3\t2\t0\t0\t1\n", "9 tab-separated"),
        ("version 1\n0\tg.map\t3\t2\tx\t0\t1\t1\t1.4\n", "whole numbers"),
        ("version 7\n", "version"),
        ("version 1\n", "no scenarios"),
    ],
)
def test_bad_scen_files(tmp_path, scen, match):
    m = load_map(write_map(tmp_path, ["...", "..."]), resolution_m=1.0)
    (tmp_path / "bad.scen").write_text(scen)
    with pytest.raises(InputError, match=match):
        load_scenarios(tmp_path / "bad.scen", m)


def test_resolution_is_required(tmp_path):
    with pytest.raises(InputError, match="--resolution"):
        load_map(write_map(tmp_path, ["..."]))
