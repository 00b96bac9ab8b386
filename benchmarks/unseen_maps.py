"""The maps of ``bench_unseen.py``: the manifest, checking the downloaded files, turning each entry into a map file.

``benchmarks/unseen_maps.yaml`` lists maps from public repositories (Moving AI grids, ROS SLAM maps) and
generated ones (seeded forests and building floors). Fetched files are never committed: they live in a
maps directory (default ``/work/bench-maps``) as ``<maps-dir>/<owner>_<repo>/<path in the repo>``, and every
file's SHA-256 is checked before it is used (:func:`check_files` raises :class:`MapFileError` with one line).

:func:`materialise` turns an entry into a file arcnav's :func:`arcnav.maps.load_map` reads, written in a
work directory:

* ``movingai``: the ``.map`` grid (optionally a ``crop`` window) becomes a ROS map_server YAML + PGM at the
  entry's ``resolution_m`` (:func:`movingai_to_ros`; ``@ O T W`` and any other character blocked, ``. G S``
  free; text row 0 is the image's top row);
* ``ros``: the repository's own YAML + image, used in place;
* ``ros-image``: an image with no YAML in its repository; the manifest's ``ros_yaml`` fields are written
  beside a link to the image;
* ``generated``: ``forest`` (seeded discs and boxes) or ``floor`` (:func:`arcnav.maps.floorplan.generate_floor`),
  written as ROS YAML + PGM.
"""
from __future__ import annotations

import hashlib
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import yaml

#: fields every manifest entry must have; fetched entries (not ``generated``) also need :data:`FETCHED_FIELDS`
COMMON_FIELDS = ("name", "family", "kind", "licence", "resolution_m", "resolution_note", "held_out")
FETCHED_FIELDS = ("repo", "commit", "files")
KINDS = ("movingai", "ros", "ros-image", "generated")
FREE_CHARS = ".GS"


class MapFileError(Exception):
    """A map file is missing, or its content is not the one the manifest names (one line)."""


@dataclass(frozen=True)
class MapFile:
    path: str      # inside the repository
    sha256: str


@dataclass(frozen=True)
class MapEntry:
    name: str
    family: str
    kind: str
    licence: str
    resolution_m: float
    resolution_note: str
    held_out: bool
    repo: str = ""
    commit: str = ""
    files: tuple[MapFile, ...] = ()
    crop: tuple[int, int, int, int] | None = None   # col0, row0, width, height (text rows from the top)
    ros_yaml: dict[str, Any] | None = None
    generator: str = ""
    seed: int = 0
    size_m: tuple[float, float] | None = None

    def local_path(self, maps_dir: Path, f: MapFile) -> Path:
        """Where the file is expected in the maps directory."""
        return maps_dir / self.repo.replace("/", "_") / f.path

    def url(self, f: MapFile) -> str:
        return f"https://raw.githubusercontent.com/{self.repo}/{self.commit}/{f.path}"


def load_manifest(path: str | Path) -> list[MapEntry]:
    """Parse and check the manifest; raises ``ValueError`` naming the entry and the field."""
    doc = yaml.safe_load(Path(path).read_text())
    if not isinstance(doc, dict) or doc.get("format") != "arcnav.unseen-maps" or doc.get("version") != 1:
        raise ValueError(f"{path}: not an arcnav.unseen-maps version 1 manifest")
    out: list[MapEntry] = []
    seen: set[str] = set()
    for i, e in enumerate(doc.get("maps") or []):
        where = f"{path}: maps[{i}] ({e.get('name', '?') if isinstance(e, dict) else '?'})"
        if not isinstance(e, dict):
            raise ValueError(f"{where}: not a mapping")
        need = COMMON_FIELDS + (FETCHED_FIELDS if e.get("kind") != "generated" else ("generator", "seed"))
        missing = [k for k in need if e.get(k) in (None, "", [])]
        if missing:
            raise ValueError(f"{where}: missing {', '.join(missing)}")
        if e["kind"] not in KINDS:
            raise ValueError(f"{where}: kind must be one of {', '.join(KINDS)}, got {e['kind']!r}")
        if e["name"] in seen:
            raise ValueError(f"{where}: duplicate name")
        seen.add(e["name"])
        files = []
        for f in e.get("files") or []:
            sha = str(f.get("sha256", ""))
            if len(sha) != 64 or any(c not in "0123456789abcdef" for c in sha) or not f.get("path"):
                raise ValueError(f"{where}: every file needs a path and a 64-hex-digit sha256")
            files.append(MapFile(str(f["path"]), sha))
        if e["kind"] != "generated" and len(str(e["commit"])) != 40:
            raise ValueError(f"{where}: commit must be the 40-hex-digit commit the files were read at")
        if not (float(e["resolution_m"]) > 0) or not isinstance(e["held_out"], bool):
            raise ValueError(f"{where}: resolution_m must be positive and held_out true or false")
        crop = tuple(int(v) for v in e["crop"]) if e.get("crop") is not None else None
        if crop is not None and len(crop) != 4:
            raise ValueError(f"{where}: crop is [col0, row0, width, height]")
        size = tuple(float(v) for v in e["size_m"]) if e.get("size_m") is not None else None
        out.append(MapEntry(str(e["name"]), str(e["family"]), str(e["kind"]), str(e["licence"]), float(e["resolution_m"]),
                            str(e["resolution_note"]), bool(e["held_out"]), str(e.get("repo", "")), str(e.get("commit", "")),
                            tuple(files), crop, e.get("ros_yaml"), str(e.get("generator", "")), int(e.get("seed", 0)),
                            size))  # type: ignore[arg-type]
    if not out:
        raise ValueError(f"{path}: no maps")
    return out


def sha256_of(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def check_files(entry: MapEntry, maps_dir: Path) -> list[Path]:
    """The entry's local files, each checked against its SHA-256; :class:`MapFileError` (one line) when not."""
    out = []
    for f in entry.files:
        p = entry.local_path(maps_dir, f)
        if not p.is_file():
            raise MapFileError(f"{entry.name}: {p} is missing (fetch it: python benchmarks/bench_unseen.py --fetch-help)")
        got = sha256_of(p)
        if got != f.sha256:
            raise MapFileError(f"{entry.name}: {p} has sha256 {got[:12]}..., the manifest says {f.sha256[:12]}... "
                               f"(not the file of {entry.repo}@{entry.commit[:8]})")
        out.append(p)
    return out


def fetch_help(entries: list[MapEntry], maps_dir: Path) -> str:
    """Shell commands that put every fetched file where the benchmark looks for it."""
    lines = [f"# the maps of benchmarks/unseen_maps.yaml, into {maps_dir} (not committed; checked by sha256 on load)",
             "# either download each file at its commit:"]
    for e in entries:
        for f in e.files:
            lines.append(f"curl -fsSL --create-dirs -o {e.local_path(maps_dir, f)} {e.url(f)}")
    lines.append("# or, from a clone of each repository (git clone https://github.com/OWNER/REPO):")
    for e in entries:
        for f in e.files:
            lines.append(f"mkdir -p {e.local_path(maps_dir, f).parent} && git -C REPO_CLONE/{e.repo} show "
                         f"{e.commit}:{f.path} > {e.local_path(maps_dir, f)}")
    return "\n".join(lines)


# -- Moving AI .map ------------------------------------------------------------------------------------------
def read_movingai_grid(text: str, source: str = ".map") -> np.ndarray:
    """Blocked cells ``(H, W)`` bool of a Moving AI ``.map`` text, row 0 the file's first (top) grid row."""
    lines = text.splitlines()
    head: dict[str, str] = {}
    i = 0
    while i < len(lines) and lines[i].strip() != "map":
        parts = lines[i].split()
        if len(parts) == 2:
            head[parts[0]] = parts[1]
        i += 1
    if i == len(lines) or "height" not in head or "width" not in head:
        raise ValueError(f"{source}: not a Moving AI map (needs 'height', 'width' and 'map' lines)")
    h, w = int(head["height"]), int(head["width"])
    rows = lines[i + 1:i + 1 + h]
    if len(rows) != h or any(len(r) < w for r in rows):
        raise ValueError(f"{source}: expected {h} rows of {w} cells")
    return np.array([[c not in FREE_CHARS for c in r[:w]] for r in rows], dtype=bool)


def write_ros_pair(blocked_top_first: np.ndarray, yaml_path: Path, resolution_m: float, comment: str) -> Path:
    """A trinary ROS map_server YAML + PGM of a blocked grid (row 0 the top row), origin at (0, 0)."""
    from PIL import Image  # noqa: PLC0415

    yaml_path.parent.mkdir(parents=True, exist_ok=True)
    pgm = yaml_path.with_suffix(".pgm")
    Image.fromarray(np.where(blocked_top_first, 0, 254).astype(np.uint8), mode="L").save(pgm, format="PPM")
    yaml_path.write_text(f"# {comment}\nimage: {pgm.name}\nresolution: {resolution_m!r}\norigin: [0.0, 0.0, 0.0]\n"
                         "negate: 0\noccupied_thresh: 0.65\nfree_thresh: 0.196\nmode: trinary\n")
    return yaml_path


def movingai_to_ros(map_path: Path, yaml_path: Path, resolution_m: float,
                    crop: tuple[int, int, int, int] | None = None) -> Path:
    """Convert a Moving AI ``.map`` (a ``crop`` window ``[col0, row0, width, height]`` of it) to ROS YAML + PGM."""
    g = read_movingai_grid(map_path.read_text(), str(map_path))
    if crop is not None:
        c0, r0, cw, rh = crop
        if c0 < 0 or r0 < 0 or c0 + cw > g.shape[1] or r0 + rh > g.shape[0] or cw <= 0 or rh <= 0:
            raise ValueError(f"{map_path}: crop {list(crop)} is outside the {g.shape[1]} x {g.shape[0]} grid")
        g = g[r0:r0 + rh, c0:c0 + cw]
    return write_ros_pair(g, yaml_path, resolution_m, f"{map_path.name} crop {list(crop) if crop else 'none'} at {resolution_m} m/cell")


# -- generated maps -----------------------------------------------------------------------------------------
def generate_forest(seed: int, size_m: tuple[float, float] = (30.0, 20.0), resolution_m: float = 0.05,
                    density_per_m2: float = 0.06) -> np.ndarray:
    """A seeded ROS-style forest: round trunks (0.1-0.35 m) and a few boxes (rocks, 0.3-1.2 m), blocked ``(H, W)``
    with row 0 the top row, a one-cell wall round the edge."""
    rng = np.random.default_rng(seed)
    W, H = int(round(size_m[0] / resolution_m)), int(round(size_m[1] / resolution_m))
    yc, xc = (np.mgrid[0:H, 0:W] + 0.5) * resolution_m
    occ = np.zeros((H, W), dtype=bool)
    n = int(density_per_m2 * size_m[0] * size_m[1])
    for _ in range(n):
        x, y = rng.uniform(0, size_m[0]), rng.uniform(0, size_m[1])
        if rng.random() < 0.8:
            r = rng.uniform(0.1, 0.35)
            occ |= (xc - x) ** 2 + (yc - y) ** 2 <= r * r
        else:
            a, b, yaw = rng.uniform(0.3, 1.2), rng.uniform(0.3, 1.2), rng.uniform(0, math.pi)
            u = (xc - x) * math.cos(yaw) + (yc - y) * math.sin(yaw)
            v = -(xc - x) * math.sin(yaw) + (yc - y) * math.cos(yaw)
            occ |= (np.abs(u) <= a / 2) & (np.abs(v) <= b / 2)
    occ[0, :] = occ[-1, :] = occ[:, 0] = occ[:, -1] = True
    return occ


def materialise(entry: MapEntry, maps_dir: Path, work_dir: Path) -> Path:
    """A map file arcnav's ``load_map`` reads for ``entry`` (files checked first); see the module doc."""
    work_dir.mkdir(parents=True, exist_ok=True)
    out = work_dir / f"{entry.name}.yaml"
    if entry.kind == "generated":
        if entry.generator == "forest":
            size = entry.size_m or (30.0, 20.0)
            return write_ros_pair(generate_forest(entry.seed, size, entry.resolution_m), out, entry.resolution_m,
                                  f"generated forest, seed {entry.seed}, {size[0]:g} x {size[1]:g} m")
        if entry.generator == "floor":
            from arcnav.maps.floorplan import generate_floor, write_ros_map  # noqa: PLC0415

            return write_ros_map(generate_floor(entry.seed, cols=4, rows=3), out)
        raise ValueError(f"{entry.name}: unknown generator {entry.generator!r} (forest, floor)")
    paths = check_files(entry, maps_dir)
    if entry.kind == "movingai":
        return movingai_to_ros(paths[0], out, entry.resolution_m, entry.crop)
    if entry.kind == "ros":
        return next(p for p in paths if p.suffix in (".yaml", ".yml"))
    # ros-image: the repository has the image only
    doc = dict(entry.ros_yaml or {})
    doc["image"] = str(paths[0].resolve())
    doc.setdefault("resolution", entry.resolution_m)
    out.write_text(f"# {entry.name}: map_server fields from benchmarks/unseen_maps.yaml for {entry.repo}/{entry.files[0].path}\n"
                   + yaml.safe_dump(doc, sort_keys=False))
    return out
