"""Hostile input files (issue 24): each bad file is one InputError naming the file, never a hang or a traceback.

* map readers: a cell size, origin, extent or raster size beyond the physical bounds
  (``arcnav.fields.MIN_RESOLUTION_M`` .. ``MAX_RESOLUTION_M``, ``arcnav.maps.model.MAX_COORDINATE_M``,
  ``MAX_GRID_CELLS``), in every format and for ``--resolution``; the search's distance field
  terminates whatever resolution it is given;
* the tracks CSV of ``arcnav calibrate``: a header of millions of fields is refused at once;
* primitive libraries: A3 values of one (k1, direction) that are not distinct, a ``gait.poses_per_cycle``
  that contradicts the primitives' poses;
* GeoJSON: linear rings that are not closed (RFC 7946 sec. 3.1.6).

The good inputs next to each (the shipped and real maps and libraries) still load.
"""
from __future__ import annotations

import contextlib
import copy
import json
import math
import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from arcnav.collision.search import DistanceField, field_subdivision
from arcnav.errors import InputError
from arcnav.maps import load_map
from arcnav.maps.model import MAX_GRID_CELLS, Map
from arcnav.primitives.library import library_from_dict, load_library
from arcnav.primitives.tracks import MAX_COLUMNS, REQUIRED_COLUMNS, parse_tracks, read_tracks

REPO = Path(__file__).resolve().parents[1]
REAL_MAPS = Path("/work/shared/maps-real")
ARCNAV = [sys.executable, "-m", "arcnav.cli.main"]


@contextlib.contextmanager
def deadline(seconds: int) -> Iterator[None]:
    """Fail (instead of hanging) when the block runs longer than ``seconds`` (SIGALRM; the main thread)."""

    def _late(signum, frame):
        raise TimeoutError(f"still running after {seconds} s")

    old = signal.signal(signal.SIGALRM, _late)
    signal.alarm(seconds)
    try:
        yield
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, old)


@contextlib.contextmanager
def bad(path: Path, *words: str) -> Iterator[pytest.ExceptionInfo[InputError]]:
    """``pytest.raises(InputError)`` whose one-line message names ``path`` and holds ``words``."""
    with pytest.raises(InputError) as info:
        yield info
    msg = str(info.value)
    assert "\n" not in msg, msg
    assert str(path) in msg, msg
    for w in words:
        assert w in msg, (w, msg)


# -- maps: bounds ------------------------------------------------------------------------------------------------

def ros_map(tmp_path: Path, name: str = "m", resolution: str = "0.05", origin: str = "[0.0, 0.0, 0.0]",
            size: tuple[int, int] = (4, 4)) -> Path:
    """A free ROS map (YAML + PNG, ``size`` = (width, height) pixels)."""
    img = tmp_path / f"{name}.png"
    Image.new("L", size, 254).save(img)
    y = tmp_path / f"{name}.yaml"
    y.write_text(f"image: {img.name}\nresolution: {resolution}\norigin: {origin}\nnegate: 0\n"
                 "occupied_thresh: 0.65\nfree_thresh: 0.196\n")
    return y


@pytest.mark.parametrize("res, words", [
    ("1.0e+9", ["'resolution'", "[0.001, 100]"]),
    ("1.0e-9", ["'resolution'", "[0.001, 100]"]),
    ("100.5", ["'resolution'"]),
    ("-1", ["'resolution' must be positive"]),
])
def test_ros_resolution_out_of_bounds(tmp_path, res, words):
    y = ros_map(tmp_path, resolution=res)
    with deadline(30), bad(y, *words):
        load_map(y)


@pytest.mark.parametrize("origin, words", [
    ("[1.0e+12, 0.0, 0.0]", ["'origin' x"]),
    ("[0.0, -2.0e+6, 0.0]", ["'origin' y"]),
    ("[0.0, 0.0, 90.0]", ["yaw"]),
])
def test_ros_origin_out_of_bounds(tmp_path, origin, words):
    y = ros_map(tmp_path, origin=origin)
    with bad(y, *words):
        load_map(y)


def test_ros_map_whose_far_corner_is_beyond_the_frame(tmp_path):
    # 20 000 cells of 100 m: 2000 km wide; each number alone is in range
    y = ros_map(tmp_path, resolution="100", size=(20_000, 1))
    with bad(y, "beyond"):
        load_map(y)


def test_ros_image_with_more_pixels_than_any_map(tmp_path):
    img = tmp_path / "big.png"
    Image.new("1", (MAX_GRID_CELLS // 1000 + 1, 1000)).save(img)  # a small file, 25 M pixels
    y = tmp_path / "big.yaml"
    y.write_text(f"image: {img.name}\nresolution: 0.05\norigin: [0, 0, 0]\nnegate: 0\n"
                 "occupied_thresh: 0.65\nfree_thresh: 0.196\n")
    with deadline(30), bad(y, "pixels"):
        load_map(y)


def test_yawed_ros_map_is_bounded_after_resampling(tmp_path):
    y = ros_map(tmp_path, resolution="0.05", origin="[999999.0, 0.0, 0.7853981633974483]", size=(100, 100))
    with bad(y, "beyond"):
        load_map(y)


MAI = "type octile\nheight 3\nwidth 4\nmap\n....\n.@@.\n....\n"


@pytest.mark.parametrize("res", [1e9, 1e-9, float("inf")])
def test_movingai_resolution_flag_out_of_bounds(tmp_path, res):
    p = tmp_path / "m.map"
    p.write_text(MAI)
    with deadline(30), bad(p, "--resolution"):
        load_map(p, resolution_m=res)


def test_movingai_header_too_large_is_refused_before_the_grid(tmp_path):
    p = tmp_path / "huge.map"
    p.write_text("type octile\nheight 100000\nwidth 100000\nmap\n....\n")
    with bad(p, "100000 x 100000 cells"):
        load_map(p, resolution_m=0.5)
    p.write_text("type octile\nheight 3\nwidth 40000\nmap\n" + ("." * 40000 + "\n") * 3)
    with bad(p, "beyond"):  # 40 000 cells of 100 m
        load_map(p, resolution_m=100.0)


ARC = """format: arcnav.map
version: 1
bounds: [0, 0, 10, 10]
resolution_m: 0.1
obstacles:
  boxes:
    - {centre: [5, 5], size: [2, 2]}
"""


@pytest.mark.parametrize("old, new, words", [
    ("resolution_m: 0.1", "resolution_m: 1.0e+9", ["'resolution_m'", "[0.001, 100]"]),
    ("resolution_m: 0.1", "resolution_m: 1.0e-6", ["'resolution_m'"]),
    ("bounds: [0, 0, 10, 10]", "bounds: [0, 0, 1.0e+300, 10]", ["'bounds'", "beyond"]),
    ("bounds: [0, 0, 10, 10]", "bounds: [0, 0, 1.0e+5, 1.0e+5]", ["cells", "more than"]),
    ("    - {centre: [5, 5], size: [2, 2]}", "    - {centre: [5, 1.0e+12], size: [2, 2]}", ["centre", "beyond"]),
    ("    - {centre: [5, 5], size: [2, 2]}", "    - {centre: [5, 5], size: [2, 1.0e+300]}", ["size"]),
    ("  boxes:\n    - {centre: [5, 5], size: [2, 2]}", "  circles:\n    - {centre: [5, 5], radius_m: 1.0e+300}",
     ["radius_m"]),
    ("  boxes:\n    - {centre: [5, 5], size: [2, 2]}", "  polygons:\n    - [[0, 0], [1.0e+200, 0], [1, 1]]",
     ["polygons[0][1]", "beyond"]),
])
def test_arcnav_map_bounds(tmp_path, old, new, words):
    assert old in ARC
    p = tmp_path / "m.yaml"
    p.write_text(ARC.replace(old, new))
    with deadline(30), bad(p, *words):
        load_map(p)


def test_arcnav_map_written_as_json_has_the_same_bounds(tmp_path):
    doc = {"format": "arcnav.map", "version": 1, "bounds": [0, 0, 10, 10], "resolution_m": 1e9}
    p = tmp_path / "m.json"
    p.write_text(json.dumps(doc))
    with bad(p, "'resolution_m'"):
        load_map(p)
    doc["resolution_m"] = 0.1
    p.write_text(json.dumps(doc))
    assert load_map(p).shape == (100, 100)
    with bad(p, "--resolution"):
        load_map(p, resolution_m=1e9)


def test_geojson_resolution_and_coordinates_bounded(tmp_path):
    ring = [[0, 0], [2, 0], [2, 2], [0, 2], [0, 0]]
    doc = {"type": "Polygon", "coordinates": [ring], "resolution_m": 1e9}
    p = tmp_path / "g.geojson"
    p.write_text(json.dumps(doc))
    with bad(p, "'resolution_m'"):
        load_map(p)
    far = [[0, 0], [2e300, 0], [2, 2], [0, 0]]
    p.write_text(json.dumps({"type": "Polygon", "coordinates": [far]}))
    with bad(p, "coordinates[0][1][0]"):
        load_map(p)


def test_the_flags_smallest_and_largest_resolutions_load(tmp_path):
    p = tmp_path / "m.map"
    p.write_text(MAI)
    assert load_map(p, resolution_m=0.001).resolution_m == 0.001
    assert load_map(p, resolution_m=100.0).bounds == (0.0, 0.0, 400.0, 300.0)
    y = ros_map(tmp_path, resolution="100")
    assert load_map(y).resolution_m == 100.0


def test_plan_on_a_resolution_1e9_ros_map_is_exit_2_one_line(tmp_path):
    y = ros_map(tmp_path, name="huge", resolution="1.0e+9")
    r = subprocess.run([*ARCNAV, "plan", str(y), "--start", "1e9,1e9,0", "--goal", "3e9,3e9,0"],
                       capture_output=True, text=True, timeout=60, cwd=tmp_path)
    assert r.returncode == 2, (r.returncode, r.stderr[-2000:])
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1, r.stderr[-2000:]
    assert str(y) in lines[0] and "resolution" in lines[0]
    assert "Traceback" not in r.stderr


# -- the search's distance field ---------------------------------------------------------------------------------

def _loop_subdivision(res: float, h: int, w: int, max_h: float, max_cells: int) -> int:
    """The definition, counted down (the oracle; only for small counts)."""
    s = max(1, math.ceil(res / max_h))
    while s > 1 and (h * s + 2 * s) * (w * s + 2 * s) > max_cells:
        s -= 1
    return s


def test_field_subdivision_equals_its_definition():
    rng = np.random.default_rng(0)
    for _ in range(2000):
        res = float(rng.choice([0.001, 0.01, 0.025, 0.05, 0.3, 1.0, 7.0, 100.0]) * rng.uniform(0.5, 2.0))
        h, w = (int(v) for v in rng.integers(1, 3000, size=2))
        max_h = float(rng.choice([0.01, 0.025, 0.05]))
        cells = int(rng.choice([100, 1_000_000, 9_000_000]))
        assert field_subdivision(res, h, w, max_h, cells) == _loop_subdivision(res, h, w, max_h, cells)


def test_distance_field_of_any_resolution_terminates():
    free = np.zeros((4, 4), dtype=bool)
    for res, cells, s in ((1e9, 9_000_000, 500), (100.0, 100_000, 52)):   # s = isqrt(cells // (6 x 6))
        m = Map("synthetic", "ros", res, (0.0, 0.0), free, free, None)
        with deadline(30):
            t0 = time.perf_counter()
            f = DistanceField.from_map(m, max_cells=cells)
            assert time.perf_counter() - t0 < 20
        assert f.field.shape == (6 * s, 6 * s) and f.h_m == pytest.approx(res / s)


# -- the tracks CSV of arcnav calibrate ----------------------------------------------------------------------------

def test_a_five_million_field_header_is_refused_at_once(tmp_path):
    p = tmp_path / "wide.csv"
    p.write_text(",".join(REQUIRED_COLUMNS) + ",x" * 5_000_000 + "\n" + "t,0,0,0,0,0,0,0\n")
    with deadline(30):
        t0 = time.perf_counter()
        with bad(p, "line 1", "5000008 columns", f"more than {MAX_COLUMNS}"):
            read_tracks(p)
        assert time.perf_counter() - t0 < 20


def test_duplicate_columns_found_in_a_wide_header():
    extra = [f"c{i}" for i in range(MAX_COLUMNS - len(REQUIRED_COLUMNS) - 1)]
    extra[-1] = "c7"
    header = ",".join([*REQUIRED_COLUMNS, *extra])
    with deadline(30), pytest.raises(InputError, match=r"x\.csv: line 1: duplicate column\(s\) c7$"):
        parse_tracks(header + "\n", "x.csv")
    extra[-1] = "last"
    header = ",".join([*REQUIRED_COLUMNS, *extra])
    row = ",".join(["t", "0", "0", "0", "1", "0", "0", "0", *(["v"] * len(extra))])
    (trial,) = parse_tracks(header + "\n" + row + "\n", "x.csv")
    assert trial.extra["last"] == "v" and len(trial.extra) == len(extra)


def test_calibrate_on_a_five_million_field_header_is_exit_2_one_line(tmp_path):
    p = tmp_path / "wide.csv"
    p.write_text(",".join(REQUIRED_COLUMNS) + ",x" * 5_000_000 + "\n")
    r = subprocess.run([*ARCNAV, "calibrate", str(p), "--out", str(tmp_path / "cal.json")],
                       capture_output=True, text=True, timeout=60, cwd=tmp_path)
    assert r.returncode == 2, (r.returncode, r.stderr[-2000:])
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and str(p) in lines[0] and "columns" in lines[0], r.stderr[-2000:]


# -- primitive libraries --------------------------------------------------------------------------------------------

SHIPPED_LIBS = sorted((REPO / "primitives").glob("*.json"))


@pytest.fixture(scope="module")
def lib_doc() -> dict:
    return json.loads((REPO / "primitives" / "robophysical.gm-sim.json").read_text())


def _index(doc: dict, a3: float, k1: float = 0.0, direction: str = "forward") -> int:
    return next(i for i, p in enumerate(doc["primitives"])
                if p["a3_deg"] == a3 and p["k1"] == k1 and p["direction"] == direction)


def _write(tmp_path: Path, doc: dict, name: str = "lib.json") -> Path:
    p = tmp_path / name
    p.write_text(json.dumps(doc))
    return p


@pytest.mark.parametrize("path", SHIPPED_LIBS, ids=lambda p: p.name)
def test_shipped_libraries_load(path):
    lib = load_library(path)
    assert len(lib) > 0 and {len(p.poses) for p in lib} == {lib.gait["poses_per_cycle"]}


def test_a_library_built_by_the_cli_loads(tmp_path):
    out = tmp_path / "built.json"
    r = subprocess.run([*ARCNAV, "primitives", "build", "--out", str(out), "--a3-max", "4", "--a3-step", "2",
                        "--k1", "0", "--directions", "forward,backward", "--steps", "64", "--poses", "9"],
                       capture_output=True, text=True, timeout=300, cwd=tmp_path)
    assert r.returncode == 0, r.stderr[-2000:]
    lib = load_library(out)
    assert len(lib) == 10 and lib.gait["poses_per_cycle"] == 9


def test_a3_values_closer_than_the_interpolation_tolerance_are_refused(tmp_path, lib_doc):
    doc = copy.deepcopy(lib_doc)
    i, j = _index(doc, 5.0), _index(doc, 6.0)
    doc["primitives"][j]["a3_deg"] = 5.0 + 1e-7       # "unique" to 9 decimals, the same entry to interpolation
    doc["primitives"][j].pop("a3_rad", None)
    p = _write(tmp_path, doc)
    with bad(p, f"primitives[{i}]", f"primitives[{j}]", "must appear once"):
        load_library(p)


def test_equal_a3_values_are_refused_naming_both_entries(tmp_path, lib_doc):
    doc = copy.deepcopy(lib_doc)
    i, j = _index(doc, 3.0, 0.2, "backward"), _index(doc, 4.0, 0.2, "backward")
    doc["primitives"][j]["a3_deg"] = 3.0
    doc["primitives"][j].pop("a3_rad", None)
    p = _write(tmp_path, doc)
    with bad(p, f"primitives[{i}]", f"primitives[{j}]", "both a3_deg 3", "backward"):
        load_library(p)


def test_a3_order_in_the_file_is_free(tmp_path, lib_doc):
    """formats.md interpolates between the neighbouring entries *by A3 value*: a shuffled file is the same library."""
    doc = copy.deepcopy(lib_doc)
    rng = np.random.default_rng(0)
    doc["primitives"] = [doc["primitives"][k] for k in rng.permutation(len(doc["primitives"]))]
    shuffled = load_library(_write(tmp_path, doc))
    ref = library_from_dict(lib_doc, "ref")
    assert [p.id for p in shuffled.select(0.2, "forward")] == [p.id for p in ref.select(0.2, "forward")]


def test_same_a3_in_other_k1_or_direction_is_fine(lib_doc):
    lib = library_from_dict(lib_doc, "ref")
    assert len({p.a3_deg for p in lib}) < len(lib)     # every A3 appears 6 times: 3 k1 x 2 directions


def test_poses_per_cycle_contradicting_the_poses_is_refused(tmp_path, lib_doc):
    doc = copy.deepcopy(lib_doc)
    k = _index(doc, -7.0, 0.4)
    doc["primitives"][k]["poses"] = doc["primitives"][k]["poses"][::2]    # 17 poses, same ends
    p = _write(tmp_path, doc)
    with bad(p, f"primitives[{k}]", doc["primitives"][k]["id"], "17 poses", "'gait.poses_per_cycle'", "33"):
        load_library(p)
    doc = copy.deepcopy(lib_doc)
    doc["gait"]["poses_per_cycle"] = 17
    p = _write(tmp_path, doc)
    with bad(p, "primitives[0]", "33 poses", "says 17"):
        load_library(p)


@pytest.mark.parametrize("value, words", [(1, "at least 2"), (2.5, "integer"), ("33", "number"), (True, "number")])
def test_poses_per_cycle_must_be_a_whole_number(tmp_path, lib_doc, value, words):
    doc = copy.deepcopy(lib_doc)
    doc["gait"]["poses_per_cycle"] = value
    p = _write(tmp_path, doc)
    with bad(p, "'gait.poses_per_cycle'", words):
        load_library(p)


def test_a_library_without_poses_per_cycle_may_carry_any_pose_count(tmp_path, lib_doc):
    doc = copy.deepcopy(lib_doc)
    del doc["gait"]["poses_per_cycle"]
    doc["primitives"][0]["poses"] = doc["primitives"][0]["poses"][::4]
    assert len(load_library(_write(tmp_path, doc)).primitives[0].poses) == 9


# -- GeoJSON rings ------------------------------------------------------------------------------------------------

SQUARE = [[0, 0], [2, 0], [2, 2], [0, 2], [0, 0]]


def _fc(*geoms: dict) -> dict:
    return {"type": "FeatureCollection",
            "features": [{"type": "Feature", "properties": {}, "geometry": g} for g in geoms]}


def _poly(*rings: list) -> dict:
    return {"type": "Polygon", "coordinates": list(rings)}


def _geo(tmp_path: Path, doc: dict) -> Path:
    p = tmp_path / "m.geojson"
    p.write_text(json.dumps(doc))
    return p


@pytest.mark.parametrize("doc, words", [
    (_fc(_poly(SQUARE), _poly([[4, 0], [6, 0], [6, 2], [4, 2]])), ["features[1]", "coordinates[0]", "not closed"]),
    (_fc(_poly([[0, 0], [8, 0], [8, 8], [0, 8], [0, 0]], [[1, 1], [3, 1], [3, 3], [1, 3]])),
     ["features[0]", "coordinates[1]", "not closed"]),
    (_fc(_poly(SQUARE), {"type": "MultiPolygon", "coordinates": [[SQUARE], [[[4, 0], [6, 0], [6, 2], [4, 2], [4, 1]]]]}),
     ["features[1]", "coordinates[1].coordinates[0]", "not closed"]),
    (_fc(_poly([[0, 0], [2, 0], [0, 0]])), ["features[0]", "3 position(s)", "at least 4"]),
    (_fc(_poly([[0, 0], [2, 0], [2, 2]])), ["features[0]", "at least 4"]),
    (_poly([[0, 0], [2, 0], [2, 2], [0, 2]]), ["feature.geometry.coordinates[0]", "not closed"]),
    (_fc({"type": "GeometryCollection", "geometries": [_poly(SQUARE), _poly([[4, 0], [6, 0], [6, 2], [4, 2]])]}),
     ["features[0]", "geometries[1]", "not closed"]),
])
def test_geojson_open_or_short_rings_are_refused(tmp_path, doc, words):
    p = _geo(tmp_path, doc)
    with bad(p, *words):
        load_map(p)


def test_geojson_closed_rings_load(tmp_path):
    hole = [[0.5, 0.5], [1.5, 0.5], [1.5, 1.5], [0.5, 1.5], [0.5, 0.5]]
    p = _geo(tmp_path, _fc(_poly(SQUARE, hole), _poly([[4, 0], [6, 0], [5, 2], [4, 0]])))
    m = load_map(p, resolution_m=0.1)
    assert m.obstacles.area == pytest.approx(4 - 1 + 2)
    # a closed ring in 3-D positions (altitude ignored) loads too
    p = _geo(tmp_path, _poly([[0, 0, 5], [2, 0, 5], [2, 2, 5], [0, 0, 5]]))
    assert load_map(p).obstacles.area == pytest.approx(2.0)


# -- the good maps ------------------------------------------------------------------------------------------------

SHIPPED_MAPS = sorted((REPO / "maps").glob("*.yaml")) + sorted((REPO / "maps" / "worlds").glob("*.yaml"))
REAL = sorted(REAL_MAPS.glob("*.yaml")) + sorted(REAL_MAPS.glob("*.map")) if REAL_MAPS.is_dir() else []


@pytest.mark.parametrize("path", SHIPPED_MAPS + REAL, ids=lambda p: p.name)
def test_shipped_and_real_maps_still_load(path):
    m = load_map(path, resolution_m=0.5 if path.suffix == ".map" else None)
    assert m.occupied.size > 0 and 0.0 < m.occupied_fraction < 1.0
