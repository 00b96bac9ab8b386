"""Generated building floors: rooms joined by doors, as a ROS map (for benchmarks and tests).

:func:`generate_floor` lays out ``cols x rows`` rooms whose sides are drawn
from ``room_m`` (default 5-9 m), separated by walls of thickness ``wall_m``
(0.1-0.3 m, drawn per wall), with one or two doors of clear width ``door_m``
(0.8-1.4 m) in every wall two rooms share (at least ``door_margin_m`` from
the wall's ends and from each other), an outer wall all round, and pieces of
furniture (boxes of 0.4-1.6 m, tables, shelves along walls) that keep
``door_clear_m`` away from every door. Everything is drawn from one seeded
``numpy`` generator, so a seed gives the same floor on every machine.

The floor is a :class:`Floor`: the occupancy raster (row 0 at the bottom,
``resolution_m`` per cell, origin at (0, 0)), the rooms (axis-aligned boxes)
and the doors (centre, width, the axis of the wall they pierce).
:func:`write_ros_map` writes it as a map_server YAML + PGM pair (occupied 0,
free 254, trinary thresholds 0.65 / 0.196), which :func:`arcnav.maps.load_map`
reads back exactly (tested).

:func:`door_queries` draws queries whose start and goal are in different
rooms, so that every path crosses at least one door, with free headings: a
random start heading and any goal heading (tolerance pi).
"""
from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from arcnav.textio import atomic_output, atomic_write_text

__all__ = ["Room", "Door", "Floor", "generate_floor", "write_ros_map", "door_queries"]

Pose = tuple[float, float, float]


@dataclass(frozen=True)
class Room:
    """An axis-aligned room: its free interior ``[x0, x1] x [y0, y1]`` (m) and grid index ``(col, row)``."""

    x0: float
    y0: float
    x1: float
    y1: float
    col: int
    row: int

    def contains(self, x: float, y: float, margin_m: float = 0.0) -> bool:
        return self.x0 + margin_m <= x <= self.x1 - margin_m and self.y0 + margin_m <= y <= self.y1 - margin_m


@dataclass(frozen=True)
class Door:
    """A door: centre (m), clear width (m), ``axis`` ``"x"`` (in a wall along x: pass in y) or ``"y"``,
    the wall's thickness, and the two rooms it joins (indices into :attr:`Floor.rooms`)."""

    x: float
    y: float
    width_m: float
    axis: str
    wall_m: float
    rooms: tuple[int, int]


@dataclass(frozen=True)
class Floor:
    """A generated floor (module doc). ``occupied`` is ``(H, W)``, row 0 at the bottom."""

    occupied: NDArray[np.bool_]
    resolution_m: float
    rooms: tuple[Room, ...]
    doors: tuple[Door, ...]
    seed: int

    @property
    def size_m(self) -> tuple[float, float]:
        h, w = self.occupied.shape
        return w * self.resolution_m, h * self.resolution_m

    def room_of(self, x: float, y: float) -> int | None:
        for i, r in enumerate(self.rooms):
            if r.contains(x, y):
                return i
        return None


def _fill(occ: NDArray[np.bool_], res: float, x0: float, y0: float, x1: float, y1: float, value: bool = True) -> None:
    """Mark every cell that overlaps ``[x0, x1] x [y0, y1]`` (value True), or every cell inside it (False)."""
    if value:
        c0, c1 = int(math.floor(x0 / res)), int(math.ceil(x1 / res))
        r0, r1 = int(math.floor(y0 / res)), int(math.ceil(y1 / res))
    else:  # a door: clear only the cells entirely inside, so the clear width is never overstated
        c0, c1 = int(math.ceil(x0 / res - 1e-9)), int(math.floor(x1 / res + 1e-9))
        r0, r1 = int(math.ceil(y0 / res - 1e-9)), int(math.floor(y1 / res + 1e-9))
    h, w = occ.shape
    occ[max(0, r0):min(h, r1), max(0, c0):min(w, c1)] = value


def generate_floor(seed: int, cols: int = 3, rows: int = 2, room_m: tuple[float, float] = (5.0, 9.0),
                   wall_m: tuple[float, float] = (0.1, 0.3), door_m: tuple[float, float] = (0.8, 1.4),
                   doors_per_wall: tuple[int, int] = (1, 2), furniture_per_room: tuple[int, int] = (1, 4),
                   resolution_m: float = 0.05, door_margin_m: float = 0.6, door_clear_m: float = 1.6) -> Floor:
    """A seeded floor of ``cols x rows`` rooms (module doc)."""
    if cols < 1 or rows < 1 or cols * rows < 2:
        raise ValueError("a floor needs at least two rooms")
    rng = np.random.default_rng(seed)
    res = float(resolution_m)
    outer = 0.2
    widths = rng.uniform(*room_m, size=cols)
    heights = rng.uniform(*room_m, size=rows)
    # wall thickness between neighbouring columns / rows, and the outer wall
    vwall = rng.uniform(*wall_m, size=cols - 1)
    hwall = rng.uniform(*wall_m, size=rows - 1)
    xs = [outer]
    for c in range(cols):
        xs.append(xs[-1] + widths[c])
        if c < cols - 1:
            xs.append(xs[-1] + vwall[c])
    ys = [outer]
    for r in range(rows):
        ys.append(ys[-1] + heights[r])
        if r < rows - 1:
            ys.append(ys[-1] + hwall[r])
    W_m, H_m = xs[-1] + outer, ys[-1] + outer
    W, H = int(math.ceil(W_m / res)), int(math.ceil(H_m / res))
    occ = np.ones((H, W), dtype=bool)
    rooms: list[Room] = []
    for r in range(rows):
        for c in range(cols):
            x0, x1 = xs[2 * c], xs[2 * c + 1]
            y0, y1 = ys[2 * r], ys[2 * r + 1]
            rooms.append(Room(x0, y0, x1, y1, c, r))
    # free the rooms: only cells entirely inside, so walls are never thinner than drawn
    for rm in rooms:
        _fill(occ, res, rm.x0, rm.y0, rm.x1, rm.y1, value=False)
    index = {(rm.col, rm.row): i for i, rm in enumerate(rooms)}
    doors: list[Door] = []

    def place(lo: float, hi: float, n: int) -> list[tuple[float, float]]:
        """``n`` door intervals (centre, width) inside ``[lo, hi]`` with margins, not overlapping."""
        out: list[tuple[float, float]] = []
        for _ in range(200):
            if len(out) == n:
                break
            w = float(rng.uniform(*door_m))
            a, b = lo + door_margin_m + w / 2, hi - door_margin_m - w / 2
            if b <= a:
                continue
            ctr = float(rng.uniform(a, b))
            if all(abs(ctr - c2) > (w + w2) / 2 + door_margin_m for c2, w2 in out):
                out.append((ctr, w))
        return out

    for r in range(rows):
        for c in range(cols):
            me = index[(c, r)]
            rm = rooms[me]
            if c + 1 < cols:  # the wall to the right: a vertical wall, pass along x
                other = index[(c + 1, r)]
                wx0, wx1 = rm.x1, rooms[other].x0
                for ctr, w in place(rm.y0, rm.y1, int(rng.integers(doors_per_wall[0], doors_per_wall[1] + 1))):
                    _fill(occ, res, wx0 - res, ctr - w / 2, wx1 + res, ctr + w / 2, value=False)
                    doors.append(Door((wx0 + wx1) / 2, ctr, w, "y", wx1 - wx0, (me, other)))
            if r + 1 < rows:  # the wall above: a horizontal wall, pass along y
                other = index[(c, r + 1)]
                wy0, wy1 = rm.y1, rooms[other].y0
                for ctr, w in place(rm.x0, rm.x1, int(rng.integers(doors_per_wall[0], doors_per_wall[1] + 1))):
                    _fill(occ, res, ctr - w / 2, wy0 - res, ctr + w / 2, wy1 + res, value=False)
                    doors.append(Door(ctr, (wy0 + wy1) / 2, w, "x", wy1 - wy0, (me, other)))
    # furniture: boxes away from the doors, often against a wall
    for i, rm in enumerate(rooms):
        near = [d for d in doors if i in d.rooms]
        for _ in range(int(rng.integers(furniture_per_room[0], furniture_per_room[1] + 1))):
            for _try in range(50):
                a, b = float(rng.uniform(0.4, 1.6)), float(rng.uniform(0.4, 1.2))
                if rng.random() < 0.5:
                    a, b = b, a
                if rng.random() < 0.5:  # against a wall
                    side = int(rng.integers(4))
                    if side == 0:
                        x0, y0 = rm.x0, float(rng.uniform(rm.y0, rm.y1 - b))
                    elif side == 1:
                        x0, y0 = rm.x1 - a, float(rng.uniform(rm.y0, rm.y1 - b))
                    elif side == 2:
                        x0, y0 = float(rng.uniform(rm.x0, rm.x1 - a)), rm.y0
                    else:
                        x0, y0 = float(rng.uniform(rm.x0, rm.x1 - a)), rm.y1 - b
                else:
                    x0 = float(rng.uniform(rm.x0 + 1.0, rm.x1 - a - 1.0))
                    y0 = float(rng.uniform(rm.y0 + 1.0, rm.y1 - b - 1.0))
                cx, cy = x0 + a / 2, y0 + b / 2
                if all(math.hypot(max(0.0, abs(cx - d.x) - a / 2), max(0.0, abs(cy - d.y) - b / 2)) > door_clear_m
                       for d in near):
                    _fill(occ, res, x0, y0, x0 + a, y0 + b)
                    break
    return Floor(occupied=occ, resolution_m=res, rooms=tuple(rooms), doors=tuple(doors), seed=int(seed))


def write_ros_map(floor: Floor, yaml_path: str | Path) -> Path:
    """Write ``floor`` as a ROS map_server pair: ``NAME.yaml`` + ``NAME.pgm`` (atomic); returns the YAML path."""
    from PIL import Image  # noqa: PLC0415

    y = Path(yaml_path)
    pgm = y.with_suffix(".pgm")
    img = np.where(floor.occupied[::-1], 0, 254).astype(np.uint8)  # image row 0 is the top row
    with atomic_output(pgm) as tmp:
        Image.fromarray(img, mode="L").save(tmp, format="PPM")
    doors = "; ".join(f"({d.x:.2f}, {d.y:.2f}) {d.width_m:.2f} m" for d in floor.doors)
    text = (f"# generated building floor, seed {floor.seed}: {len(floor.rooms)} rooms, {len(floor.doors)} doors\n"
            f"# doors (centre, clear width): {doors}\n"
            f"image: {pgm.name}\nresolution: {floor.resolution_m}\norigin: [0.0, 0.0, 0.0]\n"
            "negate: 0\noccupied_thresh: 0.65\nfree_thresh: 0.196\nmode: trinary\n")
    atomic_write_text(y, text)
    return y


def door_queries(floor: Floor, rng: np.random.Generator, n: int, fits: Callable[[Pose], bool] | None = None,
                 wall_clear_m: float = 0.9, max_tries: int = 5000) -> list[tuple[Pose, Pose]]:
    """``n`` (start, goal) pairs in different rooms (so every path crosses a door), headings free.

    The start heading is uniform; the goal heading is drawn too but meant to be
    free (use a heading tolerance of pi). ``fits(pose) -> bool`` (e.g. a
    planning context's ``fits_at``) rejects poses where the robot does not fit.
    """
    out: list[tuple[Pose, Pose]] = []
    for _ in range(max_tries):
        if len(out) == n:
            break
        a, b = rng.choice(len(floor.rooms), size=2, replace=False)
        poses: list[Pose] = []
        for i in (a, b):
            rm = floor.rooms[int(i)]
            x = float(rng.uniform(rm.x0 + wall_clear_m, rm.x1 - wall_clear_m))
            y = float(rng.uniform(rm.y0 + wall_clear_m, rm.y1 - wall_clear_m))
            th = float(rng.uniform(-math.pi, math.pi))
            poses.append((x, y, th))
        if fits is not None and not (fits(poses[0]) and fits(poses[1])):
            continue
        out.append((poses[0], poses[1]))
    return out


def door_widths(floors: Sequence[Floor]) -> NDArray[np.float64]:
    """Every door's clear width (m) over ``floors``."""
    return np.array([d.width_m for f in floors for d in f.doors])
