"""ROS map_server maps: the real Nav2 maps and synthetic images with known answers."""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import shapely
from PIL import Image

from arcnav.errors import InputError
from arcnav.maps import load_map
from arcnav.maps.ros import occupancy_values

REAL = Path(__file__).resolve().parents[1].parent / "shared" / "maps-real"
needs_real = pytest.mark.skipif(not REAL.is_dir(), reason="../shared/maps-real is not beside the repository")


def read_p5(path: Path) -> np.ndarray:
    """Independent oracle: a binary PGM (P5, 8-bit) read by hand, top row first."""
    data = path.read_bytes()
    tokens: list[bytes] = []
    pos = 0
    while len(tokens) < 4:
        while data[pos : pos + 1].isspace():
            pos += 1
        if data[pos : pos + 1] == b"#":
            pos = data.index(b"\n", pos) + 1
            continue
        end = pos
        while not data[end : end + 1].isspace():
            end += 1
        tokens.append(data[pos:end])
        pos = end
    assert tokens[0] == b"P5" and int(tokens[3]) == 255
    w, h = int(tokens[1]), int(tokens[2])
    return np.frombuffer(data[pos + 1 : pos + 1 + w * h], dtype=np.uint8).reshape(h, w)


def write_ros(tmp_path: Path, pixels: np.ndarray, name: str = "m", **fields) -> Path:
    """A ROS YAML + PNG pair in tmp_path; ``pixels`` top row first (grey, RGB or RGBA)."""
    img = tmp_path / f"{name}.png"
    Image.fromarray(pixels).save(img)
    doc = {"image": img.name, "resolution": 0.1, "origin": [0.0, 0.0, 0.0], "negate": 0,
           "occupied_thresh": 0.65, "free_thresh": 0.196}
    doc.update(fields)
    lines = [f"{k}: {v}" for k, v in doc.items()]
    y = tmp_path / f"{name}.yaml"
    y.write_text("\n".join(lines) + "\n")
    return y


@needs_real
@pytest.mark.parametrize("name, origin, res", [("warehouse", (-15.1, -25.0), 0.03), ("tb3_sandbox", (-10.0, -10.0), 0.05)])
def test_real_map_pixels_land_at_hand_computed_world_points(name, origin, res):
    pix = read_p5(REAL / f"{name}.pgm")
    h, w = pix.shape
    m = load_map(REAL / f"{name}.yaml")
    assert m.shape == (h, w)
    assert m.resolution_m == res and m.origin_xy_m == origin
    np.testing.assert_allclose(m.bounds, (origin[0], origin[1], origin[0] + w * res, origin[1] + h * res))
    rng = np.random.default_rng(0)
    for value, occupied, unknown in ((0, True, False), (254, False, False), (205, True, True)):
        rows, cols = np.nonzero(pix == value)
        assert rows.size, value
        pick = rng.choice(rows.size, size=min(50, rows.size), replace=False)
        for py, px in zip(rows[pick], cols[pick], strict=True):
            # image pixel (px, py), py counted from the top: centre in the world by hand
            x = origin[0] + (px + 0.5) * res
            y = origin[1] + (h - 1 - py + 0.5) * res
            assert bool(m.is_occupied([x, y])) is occupied, (value, px, py)
            r, c = m.world_to_cell([x, y])
            assert (r, c) == (h - 1 - py, px)
            assert bool(m.unknown[r, c]) is unknown
            assert bool(shapely.intersects_xy(m.obstacles, x, y)) is occupied


@needs_real
def test_real_map_counts_match_independent_threshold_rule():
    pix = read_p5(REAL / "tb3_sandbox.pgm").astype(float)
    occ = (255.0 - pix) / 255.0  # NOTICE.md: p = (255 - v) / 255
    m = load_map(REAL / "tb3_sandbox.yaml")
    assert m.meta["occupied_known_cells"] == int((occ > 0.65).sum())
    assert m.meta["unknown_cells"] == int(((occ >= 0.196) & (occ <= 0.65)).sum())
    free = load_map(REAL / "tb3_sandbox.yaml", unknown_is_free=True)
    assert free.occupied.sum() == int((occ > 0.65).sum())
    np.testing.assert_array_equal(free.unknown, m.unknown)


@needs_real
def test_warehouse_obstacle_geometry_equals_raster():
    m = load_map(REAL / "warehouse.yaml")
    assert m.obstacles.is_valid
    assert m.obstacles.area == pytest.approx(m.occupied.sum() * m.resolution_m**2, rel=1e-9)
    # a point in a known free aisle (hand-read from the image: pixel (503, 837) is 254)
    pix = read_p5(REAL / "warehouse.pgm")
    assert pix[837, 503] == 254
    x, y = -15.1 + 503.5 * 0.03, -25.0 + (1674 - 837 - 0.5) * 0.03
    assert not m.is_occupied([x, y])


def test_y_axis_flip_and_origin_synthetic(tmp_path):
    pix = np.full((4, 6), 254, dtype=np.uint8)
    pix[0, 5] = 0  # top-right pixel
    pix[3, 0] = 0  # bottom-left pixel
    m = load_map(write_ros(tmp_path, pix, origin="[1.0, 2.0, 0.0]"))
    assert m.occupied[0, 0] and m.occupied[3, 5] and m.occupied.sum() == 2
    assert m.is_occupied([1.05, 2.05])  # bottom-left pixel centre
    assert m.is_occupied([1.0 + 5.5 * 0.1, 2.0 + 3.5 * 0.1])  # top-right pixel centre
    assert not m.is_occupied([1.05, 2.0 + 3.5 * 0.1])


def nav2_value(rgb: tuple[int, ...], alpha: int | None, mode: str, negate: bool, occ_t: float, free_t: float) -> int:
    """Oracle: map_server's per-pixel rule written out once per pixel."""
    ch = list(rgb)
    if mode == "trinary" and alpha is not None:
        ch.append(alpha)
    shade = sum(ch) / len(ch) / 255.0
    occ = shade if negate else 1.0 - shade
    if mode == "raw":
        v = math.floor(sum(rgb) / len(rgb) + 0.5)  # std::round
        return v if v <= 100 else -1
    if mode == "scale" and alpha is not None and alpha < 255:
        return -1
    if occ_t < occ:
        return 100
    if occ < free_t:
        return 0
    if mode == "trinary":
        return -1
    return int(np.rint((occ - free_t) / (occ_t - free_t) * 100.0))


@pytest.mark.parametrize("mode", ["trinary", "scale", "raw"])
@pytest.mark.parametrize("negate", [False, True])
@pytest.mark.parametrize("alpha", [False, True])
def test_modes_match_per_pixel_oracle(mode, negate, alpha):
    rng = np.random.default_rng(0)
    rgb = rng.integers(0, 256, size=(7, 9, 3))
    a = rng.choice([0, 128, 255, 255, 255], size=(7, 9)) if alpha else None
    shade = rgb.mean(axis=-1) / 255.0
    got = occupancy_values(shade, None if a is None else a / 255.0, mode, negate, 0.65, 0.25)
    for i in range(7):
        for j in range(9):
            want = nav2_value(tuple(int(v) for v in rgb[i, j]), None if a is None else int(a[i, j]), mode, negate, 0.65, 0.25)
            assert got[i, j] == want, (i, j, rgb[i, j], mode, negate)


def test_negate_and_scale_end_to_end(tmp_path):
    pix = np.array([[0, 255, 128]], dtype=np.uint8)
    m = load_map(write_ros(tmp_path, pix, negate=1))
    assert m.occupied[0].tolist() == [False, True, True]  # negate: white occupied; mid grey unknown
    assert m.unknown[0].tolist() == [False, False, True]
    s = load_map(write_ros(tmp_path, pix, name="s", mode="scale"))
    # scale: mid grey is a partial value (1..99): free, as Nav2's static layer reads it
    assert s.occupied[0].tolist() == [True, False, False]
    assert s.meta["partial_cells"] == 1 and not s.unknown.any()


def test_scale_transparent_pixels_are_unknown(tmp_path):
    rgba = np.zeros((2, 2, 4), dtype=np.uint8)
    rgba[..., :3] = 254
    rgba[..., 3] = 255
    rgba[0, 0, 3] = 0
    m = load_map(write_ros(tmp_path, rgba, mode="scale"))
    assert m.unknown.sum() == 1 and m.unknown[1, 0] and m.occupied[1, 0]


def test_raw_mode_values(tmp_path):
    pix = np.array([[0, 50, 100, 255]], dtype=np.uint8)
    m = load_map(write_ros(tmp_path, pix, mode="raw"))
    assert m.occupied[0].tolist() == [False, False, True, True]
    assert m.unknown[0].tolist() == [False, False, False, True]


def test_image_path_relative_to_yaml_not_cwd(tmp_path, monkeypatch):
    sub = tmp_path / "deep" / "dir"
    sub.mkdir(parents=True)
    y = write_ros(sub, np.full((3, 3), 254, dtype=np.uint8))
    monkeypatch.chdir(tmp_path)
    m = load_map(Path("deep/dir") / y.name)
    assert m.shape == (3, 3)
    assert Path(m.meta["image"]).resolve() == (sub / "m.png").resolve()


def test_sixteen_bit_and_rgb_images(tmp_path):
    grey16 = np.array([[0, 65535], [32768, 65535]], dtype=np.uint16)
    img = tmp_path / "g16.png"
    Image.fromarray(grey16).save(img)
    y = tmp_path / "g16.yaml"
    y.write_text(f"image: {img.name}\nresolution: 1\norigin: [0, 0, 0]\nnegate: 0\noccupied_thresh: 0.65\nfree_thresh: 0.2\n")
    m = load_map(y)
    assert m.occupied.tolist() == [[True, False], [True, False]]  # bottom row first
    assert m.unknown.tolist() == [[True, False], [False, False]]
    rgb = np.zeros((1, 2, 3), dtype=np.uint8)
    rgb[0, 1] = (255, 255, 250)
    c = load_map(write_ros(tmp_path, rgb, name="rgb"))
    assert c.occupied[0].tolist() == [True, False]


@pytest.mark.parametrize("yaw_deg", [90.0, 30.0, -135.0])
def test_origin_yaw_rotates_obstacles_about_lower_left_pixel(tmp_path, yaw_deg):
    pix = np.full((10, 20), 254, dtype=np.uint8)
    pix[9 - 2, 5] = 0  # grid cell (row 2, col 5) in the map's own frame
    yaw = math.radians(yaw_deg)
    m = load_map(write_ros(tmp_path, pix, origin=f"[3.0, -1.0, {yaw!r}]"))
    # by hand: the cell centre (5.5, 2.5) * res in the grid frame, rotated by yaw, plus the origin
    gx, gy = 5.5 * 0.1, 2.5 * 0.1
    x = 3.0 + math.cos(yaw) * gx - math.sin(yaw) * gy
    y = -1.0 + math.sin(yaw) * gx + math.cos(yaw) * gy
    assert m.is_occupied([x, y])
    assert shapely.intersects_xy(m.obstacles, x, y)
    assert m.meta["origin_yaw_rad"] == pytest.approx(yaw)
    # the obstacle cell is a rotated 0.1 m square; outside the rotated image is blocked
    cell = shapely.intersection(m.obstacles, shapely.Point(x, y).buffer(0.2))
    assert cell.area == pytest.approx(0.01, rel=1e-6)
    # a free point 0.25 m from the image edge stays free (inflation is under one cell diagonal)
    gx, gy = 1.55, 0.75
    free_pt = (3.0 + math.cos(yaw) * gx - math.sin(yaw) * gy, -1.0 + math.sin(yaw) * gx + math.cos(yaw) * gy)
    blocked = shapely.union(m.obstacles, shapely.box(*m.bounds).exterior)  # outside the bounds is blocked too
    assert blocked.distance(shapely.Point(free_pt)) == pytest.approx(0.25, abs=1e-9)
    assert not m.is_occupied(free_pt)
    behind = (3.0 - math.cos(yaw) * 0.3, -1.0 - math.sin(yaw) * 0.3)  # behind the origin: off the image
    assert m.is_occupied(behind)
    # conservative: every obstacle point lies in an occupied world cell
    rng = np.random.default_rng(1)
    xmin, ymin, xmax, ymax = m.bounds
    pts = rng.uniform((xmin, ymin), (xmax, ymax), size=(20000, 2))
    inside = shapely.contains_xy(m.obstacles, pts[:, 0], pts[:, 1])
    assert inside.sum() > 100
    assert m.is_occupied(pts[inside]).all()
    # and the image itself, rotated, is where the map says it is
    assert m.meta["image_shape"] == (10, 20)


def test_unknown_values_and_yaml_lenient_forms(tmp_path):
    pix = np.full((2, 2), 254, dtype=np.uint8)
    y = write_ros(tmp_path, pix, negate="false", mode="trinary")
    assert load_map(y).shape == (2, 2)
    with pytest.raises(InputError, match="free_thresh"):
        load_map(write_ros(tmp_path, pix, name="t", free_thresh=0.7))


@needs_real
def test_validate_scenario_on_ros_unknown_and_obstacle():
    from arcnav.maps import validate_pose

    pix = read_p5(REAL / "tb3_sandbox.pgm")
    h = pix.shape[0]
    m = load_map(REAL / "tb3_sandbox.yaml")
    free = load_map(REAL / "tb3_sandbox.yaml", unknown_is_free=True)
    centre = lambda py, px: (-10.0 + (px + 0.5) * 0.05, -10.0 + (h - 1 - py + 0.5) * 0.05, 0.0)  # noqa: E731
    (uy, ux), (oy, ox), (fy, fx) = (np.argwhere(pix == v)[0] for v in (205, 0, 254))
    with pytest.raises(InputError, match="unknown space"):
        validate_pose(m, centre(uy, ux), "start")
    validate_pose(free, centre(uy, ux), "start")  # allowed with --unknown-free
    with pytest.raises(InputError, match="inside an obstacle"):
        validate_pose(free, centre(oy, ox), "goal")
    validate_pose(m, centre(fy, fx), "goal")
