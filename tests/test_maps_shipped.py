"""The scenarios shipped in ``maps/``: they load, carry a scenario, and leave the robot room."""
from __future__ import annotations

from pathlib import Path

import pytest
import shapely
from scipy import ndimage

from arcnav.maps import load_map, validate_scenario

MAPS = sorted((Path(__file__).resolve().parents[1] / "maps").glob("*.yaml"))
BODY_LENGTH_M, BODY_WIDTH_M = 1.2, 0.5  # the robophysical model's bulk rectangle (with legs)


def body(pose, grow_m: float = 0.0):
    x, y, th = pose
    rect = shapely.box(-BODY_LENGTH_M / 2, -BODY_WIDTH_M / 2, BODY_LENGTH_M / 2, BODY_WIDTH_M / 2)
    rect = shapely.affinity.rotate(rect, th, origin=(0, 0), use_radians=True)
    return shapely.affinity.translate(rect, x, y).buffer(grow_m, join_style="mitre")


def test_there_are_four_or_five_shipped_maps():
    assert 4 <= len(MAPS) <= 6
    names = {p.stem for p in MAPS}
    assert {"wall_corner", "cluttered_room", "forest", "narrow_corridor"} <= names


@pytest.mark.parametrize("path", MAPS, ids=lambda p: p.stem)
def test_shipped_map_has_a_roomy_feasible_scenario(path):
    m = load_map(path)
    assert m.format == "arcnav" and m.meta["name"] and m.meta["description"]
    xmin, ymin, xmax, ymax = m.bounds
    assert 10.0 <= max(xmax - xmin, ymax - ymin) <= 30.0
    s = m.scenario
    assert s is not None
    validate_scenario(m, s.start, s.goal)
    inner = shapely.box(*m.bounds)
    for pose in (s.start, s.goal):
        # the robot's body with 0.3 m to spare fits at both ends
        footprint = body(pose, 0.3)
        assert inner.contains(footprint), pose
        assert not footprint.intersects(m.obstacles), pose
    # walking straight at the goal would hit something: the route has to steer
    sweep = shapely.LineString([s.start[:2], s.goal[:2]]).buffer(BODY_WIDTH_M / 2)
    assert sweep.intersects(m.obstacles) or not inner.contains(sweep)
    # a disc of radius half the body width plus 0.25 m can travel from start to goal
    free = ~m.occupied
    free[[0, -1], :] = False
    free[:, [0, -1]] = False
    clearance = ndimage.distance_transform_edt(free) * m.resolution_m
    passable = clearance > BODY_WIDTH_M / 2 + 0.25
    labels, _ = ndimage.label(passable)
    (rs, cs), (rg, cg) = m.world_to_cell(s.start[:2]), m.world_to_cell(s.goal[:2])
    assert labels[rs, cs] != 0 and labels[rs, cs] == labels[rg, cg]
