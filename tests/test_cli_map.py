"""``arcnav map info``: the table, --json, --png, and one-line exit-2 errors for bad files."""
from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from arcnav.cli.main import run

REPO = Path(__file__).resolve().parents[1]
REAL = REPO.parent / "shared" / "maps-real"
needs_real = pytest.mark.skipif(not REAL.is_dir(), reason="../shared/maps-real is not beside the repository")

ROS_OK = "image: m.pgm\nresolution: 0.05\norigin: [0.0, 0.0, 0.0]\nnegate: 0\noccupied_thresh: 0.65\nfree_thresh: 0.196\n"
ARC_OK = (
    "format: arcnav.map\nversion: 1\nbounds: [0, 0, 10, 10]\nresolution_m: 0.1\n"
    "obstacles:\n  boxes:\n    - {centre: [5, 5], size: [2, 2]}\n"
    "scenario:\n  start: [1, 1, 0]\n  goal: [9, 9, 90]\n"
)
MAI_OK = "type octile\nheight 3\nwidth 4\nmap\n....\n.@@.\n....\n"
GEO_OK = {"type": "FeatureCollection", "features": [
    {"type": "Feature", "properties": {}, "geometry": {"type": "Polygon", "coordinates": [[[0, 0], [2, 0], [2, 2], [0, 2], [0, 0]]]}}]}


def _pgm(tmp: Path, name: str = "m.pgm") -> None:
    Image.fromarray(np.full((8, 8), 254, dtype=np.uint8)).save(tmp / name)


def ros(text: str, image: Callable[[Path], None] | None = _pgm) -> Callable[[Path], list[str]]:
    def make(tmp: Path) -> list[str]:
        if image is not None:
            image(tmp)
        (tmp / "m.yaml").write_text(text)
        return [str(tmp / "m.yaml")]
    return make


def file(name: str, content: str | bytes, *extra: str) -> Callable[[Path], list[str]]:
    def make(tmp: Path) -> list[str]:
        p = tmp / name
        if isinstance(content, bytes):
            p.write_bytes(content)
        else:
            p.write_text(content)
        return [str(p), *extra]
    return make


def geo(doc: object) -> Callable[[Path], list[str]]:
    return file("m.geojson", json.dumps(doc) if not isinstance(doc, str) else doc)


def poly(coords: object) -> dict:
    return {"type": "Feature", "properties": {}, "geometry": {"type": "Polygon", "coordinates": coords}}


def arc(old: str, new: str) -> Callable[[Path], list[str]]:
    assert old in ARC_OK
    return file("m.yaml", ARC_OK.replace(old, new))


def _text_as_image(tmp: Path) -> None:
    (tmp / "m.pgm").write_text("this is not an image\n")


def _truncated_pgm(tmp: Path) -> None:
    (tmp / "m.pgm").write_bytes(b"P5\n100 100\n255\n" + b"\xfe" * 300)


def _dir_as_image(tmp: Path) -> None:
    (tmp / "m.pgm").mkdir()


BAD: dict[str, Callable[[Path], list[str]]] = {
    # any file
    "missing file": lambda tmp: [str(tmp / "nope.yaml")],
    "directory": lambda tmp: [str(tmp)],
    "empty yaml": file("m.yaml", ""),
    "blank yaml": file("m.yaml", "  \n\n"),
    "not utf-8": file("m.yaml", b"\xff\xfe\x00garbage\x80"),
    "yaml syntax": file("m.yaml", "image: [m.pgm\nresolution: 0.05\n"),
    "yaml tab indent": file("m.yaml", "image: m.pgm\n\tresolution: 0.05\n"),
    "yaml python tag": file("m.yaml", "image: !!python/object/apply:os.system ['echo hacked']\n"),
    "yaml custom tag": file("m.yaml", "format: !arcnav/map x\n"),
    "yaml top-level list": file("m.yaml", "- image\n- resolution\n"),
    "yaml neither format": file("m.yaml", "hello: world\n"),
    "scen given as map": file("m.map.scen", "version 1\n"),
    "image given as map": lambda tmp: (_pgm(tmp), [str(tmp / "m.pgm")])[1],
    # ROS map_server
    "ros missing resolution": ros(ROS_OK.replace("resolution: 0.05\n", "")),
    "ros missing image key": ros(ROS_OK.replace("image: m.pgm\n", "image:\n")),
    "ros resolution string": ros(ROS_OK.replace("0.05", "fine")),
    "ros resolution negative": ros(ROS_OK.replace("0.05", "-0.05")),
    "ros resolution zero": ros(ROS_OK.replace("0.05", "0")),
    "ros resolution nan": ros(ROS_OK.replace("0.05", ".nan")),
    "ros origin two numbers": ros(ROS_OK.replace("[0.0, 0.0, 0.0]", "[0.0, 0.0]")),
    "ros origin not a list": ros(ROS_OK.replace("[0.0, 0.0, 0.0]", "{x: 0}")),
    "ros occupied_thresh above 1": ros(ROS_OK.replace("0.65", "1.5")),
    "ros free above occupied": ros(ROS_OK.replace("0.196", "0.9")),
    "ros negate 2": ros(ROS_OK.replace("negate: 0", "negate: 2")),
    "ros bad mode": ros(ROS_OK + "mode: fancy\n"),
    "ros image missing": ros(ROS_OK, image=None),
    "ros image not an image": ros(ROS_OK, image=_text_as_image),
    "ros image truncated": ros(ROS_OK, image=_truncated_pgm),
    "ros image is a directory": ros(ROS_OK, image=_dir_as_image),
    # Moving AI
    "movingai no resolution": file("m.map", MAI_OK),
    "movingai resolution negative": file("m.map", MAI_OK, "--resolution", "-1"),
    "movingai resolution zero": file("m.map", MAI_OK, "--resolution", "0"),
    "movingai truncated grid": file("m.map", MAI_OK.rsplit("....\n", 1)[0], "--resolution", "1"),
    "movingai short row": file("m.map", MAI_OK.replace(".@@.", ".@@"), "--resolution", "1"),
    "movingai bad cell": file("m.map", MAI_OK.replace(".@@.", ".@x."), "--resolution", "1"),
    "movingai height not a number": file("m.map", MAI_OK.replace("height 3", "height three"), "--resolution", "1"),
    "movingai no map line": file("m.map", "type octile\nheight 3\nwidth 4\n", "--resolution", "1"),
    "movingai bad header line": file("m.map", "tipe octile\n" + MAI_OK, "--resolution", "1"),
    "movingai bad sibling scen": lambda tmp: (
        (tmp / "m.map.scen").write_text("version 1\n0\tm.map\t4\t3\t0\t0\t9\t9\t1.0\n"),
        file("m.map", MAI_OK, "--resolution", "1")(tmp),
    )[1],
    # GeoJSON
    "geojson invalid json": geo('{"type": "FeatureCollection", "features": [}'),
    "geojson nan": geo('{"type": "Polygon", "coordinates": [[[0, 0], [NaN, 0], [1, 1]]]}'),
    "geojson top-level list": geo([1, 2, 3]),
    "geojson unknown type": geo({"type": "Banana"}),
    "geojson features not a list": geo({"type": "FeatureCollection", "features": {}}),
    "geojson point only": geo({"type": "Point", "coordinates": [1, 2]}),
    "geojson self-intersecting": geo({"type": "FeatureCollection", "features": [poly([[[0, 0], [2, 2], [2, 0], [0, 2], [0, 0]]])]}),
    "geojson two-point ring": geo({"type": "FeatureCollection", "features": [poly([[[0, 0], [1, 1], [0, 0]]])]}),
    "geojson coordinates string": geo({"type": "FeatureCollection", "features": [poly("0 0 1 1")]}),
    "geojson geographic crs": geo({**GEO_OK, "crs": {"type": "name", "properties": {"name": "urn:ogc:def:crs:EPSG::4326"}}}),
    "geojson empty collection": geo({"type": "FeatureCollection", "features": []}),
    # arcnav YAML
    "arcnav wrong format": arc("format: arcnav.map", "format: arcnav.mapp"),
    "arcnav version 2": arc("version: 1", "version: 2"),
    "arcnav version string": arc("version: 1", "version: one"),
    "arcnav missing bounds": arc("bounds: [0, 0, 10, 10]\n", ""),
    "arcnav bounds reversed": arc("bounds: [0, 0, 10, 10]", "bounds: [10, 0, 0, 10]"),
    "arcnav bounds three numbers": arc("bounds: [0, 0, 10, 10]", "bounds: [0, 0, 10]"),
    "arcnav typo key": arc("obstacles:", "obstacle:"),
    "arcnav typo in box": arc("size: [2, 2]", "sise: [2, 2]"),
    "arcnav box size three": arc("size: [2, 2]", "size: [2, 2, 2]"),
    "arcnav box size negative": arc("size: [2, 2]", "size: [2, -2]"),
    "arcnav radius bool": arc("  boxes:\n    - {centre: [5, 5], size: [2, 2]}", "  circles:\n    - {centre: [5, 5], radius_m: true}"),
    "arcnav polygon two points": arc("  boxes:\n    - {centre: [5, 5], size: [2, 2]}", "  polygons:\n    - [[0, 0], [1, 1]]"),
    "arcnav polygon bowtie": arc("  boxes:\n    - {centre: [5, 5], size: [2, 2]}", "  polygons:\n    - [[3, 3], [5, 5], [5, 3], [3, 5]]"),
    "arcnav resolution negative": arc("resolution_m: 0.1", "resolution_m: -0.1"),
    "arcnav raster too fine": arc("resolution_m: 0.1", "resolution_m: 0.0001"),
    "arcnav start in obstacle": arc("start: [1, 1, 0]", "start: [5, 5, 0]"),
    "arcnav goal outside": arc("goal: [9, 9, 90]", "goal: [11, 9, 90]"),
    "arcnav start string": arc("start: [1, 1, 0]", "start: 'here'"),
    "arcnav start two numbers": arc("start: [1, 1, 0]", "start: [1, 1]"),
    "arcnav tolerance negative": arc("goal: [9, 9, 90]\n", "goal: [9, 9, 90]\n  goal_tolerance: {xy_m: -1}\n"),
    "arcnav scenario missing goal": arc("  goal: [9, 9, 90]\n", ""),
}


def test_there_are_many_distinct_malformed_inputs():
    assert len(BAD) >= 20


@pytest.mark.parametrize("case", sorted(BAD))
def test_malformed_input_is_one_line_exit_2(case, tmp_path, capsys):
    argv = BAD[case](tmp_path)
    code = run(["map", "info", *argv])
    out, err = capsys.readouterr()
    lines = err.strip().splitlines()
    assert code == 2, (case, out, err)
    assert len(lines) == 1, (case, err)
    assert lines[0].startswith("arcnav: error: ")
    assert argv[0] in lines[0], (case, lines[0])  # names the file
    assert "Traceback" not in err


def test_error_messages_say_what_is_wrong(tmp_path, capsys):
    expectations = {
        "ros resolution negative": "'resolution' must be positive",
        "yaml python tag": "!!python/object/apply:os.system is not allowed",
        "movingai no resolution": "--resolution",
        "movingai truncated grid": "truncated grid",
        "ros image not an image": "not an image",
        "arcnav start in obstacle": "start (5.000, 5.000) is inside an obstacle",
        "arcnav typo key": "unknown key 'obstacle'",
        "geojson self-intersecting": "not a valid polygon",
    }
    for i, (case, words) in enumerate(expectations.items()):
        sub = tmp_path / str(i)
        sub.mkdir()
        assert run(["map", "info", *BAD[case](sub)]) == 2
        assert words in capsys.readouterr().err, case


def test_table_output_for_a_shipped_map(capsys):
    assert run(["map", "info", str(REPO / "maps" / "wall_corner.yaml")]) == 0
    out = capsys.readouterr().out.splitlines()
    rows = dict(line.split(None, 1) for line in out)
    assert rows["format"].startswith("arcnav")
    assert rows["size"] == "280 x 240 cells"
    assert rows["resolution"] == "0.05 m/cell"
    assert "start (2.00, 3.00, 0.0 deg)" in rows["scenario"]
    # aligned: every value starts in the same column
    assert len({len(line) - len(line.split(None, 1)[1]) for line in out}) == 1


def test_json_output_is_one_object(tmp_path, capsys):
    p = tmp_path / "a.yaml"
    p.write_text(ARC_OK)
    assert run(["map", "info", str(p), "--json"]) == 0
    out = capsys.readouterr().out
    assert len(out.strip().splitlines()) == 1
    d = json.loads(out)
    assert d["format"] == "arcnav" and d["size_cells"] == [100, 100] and d["resolution_m"] == 0.1
    assert d["bounds_m"] == [0, 0, 10, 10]
    assert d["obstacle_count"] == 1 and d["obstacle_area_m2"] == pytest.approx(4.0)
    assert d["occupied_fraction"] == pytest.approx(0.04)
    assert d["scenario_count"] == 1
    assert d["scenario"]["goal"] == pytest.approx([9, 9, np.pi / 2])


@needs_real
def test_json_for_real_maps(capsys):
    assert run(["map", "info", str(REAL / "warehouse.yaml"), "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["size_cells"] == [1006, 1674] and d["meta"]["mode"] == "trinary"
    assert run(["map", "info", str(REAL / "warehouse.yaml"), "--json", "--unknown-free"]) == 0
    free = json.loads(capsys.readouterr().out)
    assert free["occupied_fraction"] < d["occupied_fraction"]
    assert free["unknown_fraction"] == pytest.approx(d["unknown_fraction"])
    assert run(["map", "info", str(REAL / "Denver_1_256.map"), "--resolution", "0.5", "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["format"] == "movingai" and d["scenario_count"] > 100 and d["bounds_m"] == [0, 0, 128, 128]


def test_png_is_drawn(tmp_path, capsys):
    png = tmp_path / "corner.png"
    assert run(["map", "info", str(REPO / "maps" / "wall_corner.yaml"), "--png", str(png)]) == 0
    with Image.open(png) as im:
        assert im.format == "PNG" and im.size[0] > 300
        rgb = np.asarray(im.convert("RGB"))
    assert (rgb.min(axis=-1) > 240).mean() > 0.3  # mostly free floor
    assert (rgb.max(axis=-1) < 40).any()  # the wall is drawn dark
    # start arrow green-ish, goal arrow red-ish somewhere in the picture
    assert ((rgb[..., 1] > 120) & (rgb[..., 0] < 80) & (rgb[..., 2] < 80)).any()
    assert ((rgb[..., 0] > 180) & (rgb[..., 1] < 80) & (rgb[..., 2] < 80)).any()


def test_png_into_missing_directory_is_exit_2(tmp_path, capsys):
    code = run(["map", "info", str(REPO / "maps" / "wall_corner.yaml"), "--png", str(tmp_path / "no" / "x.png")])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and "--png" in err[0]
