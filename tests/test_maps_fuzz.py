"""Mutated map files (truncated, bytes flipped, junk inserted) fail only with InputError."""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from arcnav.errors import InputError
from arcnav.maps import load_map

ROS = b"image: m.pgm\nresolution: 0.05\norigin: [0.0, 0.0, 0.0]\nnegate: 0\noccupied_thresh: 0.65\nfree_thresh: 0.196\nmode: trinary\n"
MAI = b"type octile\nheight 3\nwidth 4\nmap\n....\n.@@.\n....\n"
GEO = json.dumps({"type": "FeatureCollection", "bbox": [-1, -1, 5, 5], "features": [
    {"type": "Feature", "properties": {}, "geometry": {"type": "Polygon", "coordinates": [[[0, 0], [2, 0], [2, 2], [0, 2], [0, 0]]]}}],
    "scenario": {"start": [4, 4, 0], "goal": [-0.5, -0.5, 90]}}).encode()
SHIPPED = Path(__file__).resolve().parents[1] / "maps" / "cluttered_room.yaml"
JUNK = list(b" -[]{}:,.0123456789e!&*#|>\n\t\"'")


def mutate(data: bytes, rng: np.random.Generator) -> bytes:
    b = bytearray(data)
    op = int(rng.integers(4))
    if op == 0:
        return bytes(b[: int(rng.integers(len(b)))])
    if op == 1:
        for _ in range(int(rng.integers(1, 4))):
            b[int(rng.integers(len(b)))] = int(rng.integers(256))
    elif op == 2:
        i = int(rng.integers(len(b)))
        b[i:i] = bytes(rng.choice(JUNK, size=int(rng.integers(1, 6))).tolist())
    else:
        i, j = sorted(int(v) for v in rng.integers(len(b), size=2))
        del b[i:j]
    return bytes(b)


@pytest.mark.parametrize("name", ["m.yaml", "m.map", "m.geojson", "room.yaml", "m.pgm"])
def test_mutations_fail_cleanly(tmp_path, name):
    rng = np.random.default_rng(sum(name.encode()))
    Image.fromarray(np.full((6, 6), 254, dtype=np.uint8)).save(tmp_path / "m.pgm")
    pgm = (tmp_path / "m.pgm").read_bytes()
    seeds = {"m.yaml": ROS, "m.map": MAI, "m.geojson": GEO, "room.yaml": SHIPPED.read_bytes(), "m.pgm": pgm}
    loaded = failed = 0
    for _ in range(80):
        target = tmp_path / name
        target.write_bytes(mutate(seeds[name], rng))
        path = tmp_path / ("m.yaml" if name == "m.pgm" else name)
        if name == "m.pgm":
            path.write_bytes(ROS)
        try:
            load_map(path, resolution_m={"m.map": 1.0, "room.yaml": 0.5}.get(name))
            loaded += 1
        except InputError as exc:
            assert "\n" not in str(exc) and str(path) in str(exc) or str(target) in str(exc)
            failed += 1
    assert failed > 0  # the mutations do break files
