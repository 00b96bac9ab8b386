"""arcnav YAML and GeoJSON maps: exact geometry, conservative raster, scenarios in degrees."""
from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
import shapely

from arcnav.errors import InputError
from arcnav.maps import load_map, validate_pose, validate_scenario
from arcnav.maps.arcnav_yaml import circle_polygon

BASIC = """\
format: arcnav.map
version: 1
name: basic
bounds: [-2.0, -1.0, 8.0, 5.0]
resolution_m: 0.1
obstacles:
  polygons:
    - [[0.0, 0.0], [2.0, 0.0], [1.0, 1.5]]
  circles:
    - {centre: [5.0, 3.0], radius_m: 0.5}
  boxes:
    - {centre: [6.0, 0.5], size: [2.0, 0.4], yaw_deg: 90}
scenario:
  start: [-1.0, 4.0, 90.0]
  goal: [7.0, 4.0, -45.0]
  goal_tolerance: {xy_m: 0.3, theta_deg: 20}
"""


def write(tmp_path: Path, text: str, name: str = "m.yaml") -> Path:
    p = tmp_path / name
    p.write_text(text)
    return p


def test_arcnav_map_geometry_by_hand(tmp_path):
    m = load_map(write(tmp_path, BASIC))
    assert m.format == "arcnav" and m.meta["name"] == "basic"
    assert m.bounds == pytest.approx((-2.0, -1.0, 8.0, 5.0))
    assert m.shape == (60, 100) and m.resolution_m == 0.1
    # triangle area 1.5; circle >= pi r^2 (circumscribed); box 0.8
    tri = shapely.intersection(m.obstacles, shapely.box(-0.5, -0.5, 2.5, 2.0)).area
    assert tri == pytest.approx(1.5)
    circ = shapely.intersection(m.obstacles, shapely.box(4.0, 2.0, 6.0, 4.0)).area
    assert math.pi * 0.25 < circ < math.pi * 0.25 * 1.01
    # the box is rotated 90 deg about its centre: 0.4 wide in x, 2 long in y
    assert m.is_occupied([6.15, 1.4]) and not m.is_occupied([6.3, 0.5]) and not m.is_occupied([6.0, 1.6])
    (s,) = m.scenarios
    assert s.start == pytest.approx((-1.0, 4.0, math.pi / 2))
    assert s.goal == pytest.approx((7.0, 4.0, -math.pi / 4))
    assert s.goal_tol_xy_m == 0.3 and s.goal_tol_theta_rad == pytest.approx(math.radians(20))


def test_vector_raster_is_conservative(tmp_path):
    m = load_map(write(tmp_path, BASIC))
    rng = np.random.default_rng(0)
    pts = rng.uniform((-2, -1), (8, 5), size=(50000, 2))
    inside = shapely.contains_xy(m.obstacles, pts[:, 0], pts[:, 1])
    assert inside.sum() > 500
    assert m.is_occupied(pts[inside]).all()
    # and not wildly so: occupied area within one cell's rim of the obstacles
    rim = m.obstacles.buffer(m.resolution_m * math.sqrt(2)).area
    assert m.obstacles.area < m.occupied.sum() * 0.01 <= rim


def test_circle_polygon_contains_the_circle():
    poly = circle_polygon((1.0, -2.0), 0.7)
    theta = np.linspace(0, 2 * np.pi, 2000)
    r = 0.7 * (1 - 1e-9)
    ring = np.stack([1.0 + r * np.cos(theta), -2.0 + r * np.sin(theta)], axis=1)
    assert shapely.contains_xy(poly, ring[:, 0], ring[:, 1]).all()
    assert poly.exterior.distance(shapely.Point(1.0, -2.0)) == pytest.approx(0.7, abs=1e-9)  # edges tangent
    assert poly.area < math.pi * 0.49 * 1.002


def test_resolution_override_and_bounds_not_multiple(tmp_path):
    m = load_map(write(tmp_path, BASIC), resolution_m=0.25)
    assert m.resolution_m == 0.25 and m.shape == (24, 40)
    odd = BASIC.replace("bounds: [-2.0, -1.0, 8.0, 5.0]", "bounds: [0.0, 0.0, 10.05, 5.0]").replace(
        "start: [-1.0, 4.0, 90.0]", "start: [1.0, 4.0, 90.0]"
    )
    m2 = load_map(write(tmp_path, odd, "odd.yaml"), resolution_m=0.5)
    assert m2.shape == (10, 21)  # one extra column beyond x = 10.05 ...
    assert m2.occupied[:, -1].all()  # ... blocked, since it lies mostly outside the declared bounds
    assert shapely.intersects_xy(m2.obstacles, 10.3, 2.0)


def test_scenarios_list_and_defaults(tmp_path):
    text = BASIC.split("scenario:")[0] + (
        "scenarios:\n  - {start: [-1, 4, 0], goal: [7, 4, 0]}\n  - {name: back, start: [7, 4, 180], goal: [-1, 4, 0]}\n"
    )
    m = load_map(write(tmp_path, text))
    assert [s.name for s in m.scenarios] == ["0", "back"]
    # no tolerance: the default, 0.25 m and 0.25 rad (a goal pose means a pose), not any heading
    assert m.scenarios[0].goal_tol_xy_m == 0.25 and m.scenarios[0].goal_tol_theta_rad == 0.25
    assert m.scenarios[1].start[2] == pytest.approx(-math.pi)  # 180 deg wraps to -pi


@pytest.mark.parametrize("tol, expect", [
    ("{xy_m: 0.3}", (0.3, 0.25)),
    ("{xy_m: 0.3, any_heading: true}", (0.3, math.pi)),
    ("{any_heading: false, theta_deg: 20}", (0.25, math.radians(20))),
    ("{theta_deg: 180, any_heading: true}", (0.25, math.pi)),
    ("{theta_deg: 200}", (0.25, math.pi)),
])
def test_scenario_tolerance_any_heading_only_when_asked(tmp_path, tol, expect):
    text = BASIC.split("scenario:")[0] + f"scenario: {{start: [-1, 4, 0], goal: [7, 4, 0], goal_tolerance: {tol}}}\n"
    s = load_map(write(tmp_path, text)).scenario
    assert (s.goal_tol_xy_m, s.goal_tol_theta_rad) == pytest.approx(expect)


@pytest.mark.parametrize("tol, needle", [
    ("{any_heading: 1}", "any_heading must be true or false"),
    ("{any_heading: true, theta_deg: 30}", "contradicts"),
    ("{any_heading: false, theta_deg: 180}", "contradicts"),
])
def test_bad_scenario_any_heading_names_the_file(tmp_path, tol, needle):
    text = BASIC.split("scenario:")[0] + f"scenario: {{start: [-1, 4, 0], goal: [7, 4, 0], goal_tolerance: {tol}}}\n"
    path = write(tmp_path, text)
    with pytest.raises(InputError, match=needle) as ei:
        load_map(path)
    assert str(path) in ei.value.one_line()


@pytest.mark.parametrize(
    "pose, match",
    [([1.0, 0.5, 0.0], "inside an obstacle"), ([9.0, 1.0, 0.0], "outside the map"), ([5.0, 3.0, 0.0], "inside an obstacle")],
)
def test_scenario_in_obstacle_or_outside_is_rejected_at_load(tmp_path, pose, match):
    text = BASIC.replace("start: [-1.0, 4.0, 90.0]", f"start: {pose}")
    with pytest.raises(InputError, match=match) as err:
        load_map(write(tmp_path, text))
    assert str(tmp_path / "m.yaml") in str(err.value)


def test_validate_scenario_names_the_flag(tmp_path):
    m = load_map(write(tmp_path, BASIC))
    validate_scenario(m, (-1.0, 0.0, 0.0), (7.0, 0.0, 0.0))
    with pytest.raises(InputError, match=r"^--goal: goal \(1.000, 0.500\) is inside an obstacle$"):
        validate_pose(m, (1.0, 0.5, 0.0), "goal", "--goal")
    with pytest.raises(InputError, match="start .* outside the map"):
        validate_scenario(m, (-2.5, 0.0, 0.0), (7.0, 0.0, 0.0), "--start")


def feature(geom: dict) -> dict:
    return {"type": "Feature", "properties": {}, "geometry": geom}


def test_geojson_polygons_with_holes_and_bbox(tmp_path):
    outer = [[0, 0], [4, 0], [4, 4], [0, 4], [0, 0]]
    hole = [[1, 1], [3, 1], [3, 3], [1, 3], [1, 1]]
    doc = {
        "type": "FeatureCollection",
        "bbox": [-1, -1, 10, 6],
        "features": [
            feature({"type": "Polygon", "coordinates": [outer, hole]}),
            feature({"type": "MultiPolygon", "coordinates": [[[[6, 0], [7, 0], [7, 1], [6, 0]]],
                                                               [[[8, 2], [9, 2], [9, 3], [8, 3], [8, 2]]]]}),
            {"type": "Feature", "properties": {"note": "no geometry"}, "geometry": None},
        ],
        "scenario": {"start": [2.0, 2.0, 0.0], "goal": [9.5, 5.0, 90.0]},
    }
    p = tmp_path / "o.geojson"
    p.write_text(json.dumps(doc))
    m = load_map(p, resolution_m=0.1)
    assert m.format == "geojson" and m.bounds == pytest.approx((-1, -1, 10, 6))
    assert len(m.obstacles.geoms) == 3
    assert m.obstacles.area == pytest.approx(16 - 4 + 0.5 + 1)
    assert not m.is_occupied([2.0, 2.0])  # inside the hole
    assert m.is_occupied([0.5, 2.0]) and m.is_occupied([8.5, 2.5])
    assert m.scenario.goal[2] == pytest.approx(math.pi / 2)


def test_geojson_bare_geometry_gets_a_margin(tmp_path):
    p = tmp_path / "g.json"
    p.write_text(json.dumps({"type": "Polygon", "coordinates": [[[0, 0], [20, 0], [20, 5], [0, 5], [0, 0]]]}))
    m = load_map(p)
    assert m.bounds[0] == pytest.approx(-2.0) and m.bounds[2] == pytest.approx(22.0)
    assert m.resolution_m == 0.05


def test_shapely_reads_the_same_geojson(tmp_path):
    """Independent oracle: shapely's own GeoJSON reader gives the same polygon."""
    geom = {"type": "Polygon", "coordinates": [[[0, 0], [3, 0.5], [2, 2], [0.5, 1.5], [0, 0]]]}
    p = tmp_path / "g.geojson"
    p.write_text(json.dumps(feature(geom)))
    m = load_map(p, resolution_m=0.1)
    ref = shapely.from_geojson(json.dumps(geom))
    assert shapely.symmetric_difference(m.obstacles, ref).area < 1e-12


def test_dispatch_by_content_and_arcnav_as_json(tmp_path):
    import yaml

    doc = yaml.safe_load(BASIC)
    (tmp_path / "m.json").write_text(json.dumps(doc))
    (tmp_path / "noext").write_text(BASIC)
    (tmp_path / "grid.txt").write_text("type octile\nheight 1\nwidth 2\nmap\n.@\n")
    a = load_map(tmp_path / "m.json")
    b = load_map(tmp_path / "noext")
    assert a.format == b.format == "arcnav"
    assert a.obstacles.equals(b.obstacles) and a.scenarios == b.scenarios
    g = load_map(tmp_path / "grid.txt", resolution_m=1.0)
    assert g.format == "movingai" and g.occupied.tolist() == [[False, True]]
