"""The sweep file (``format: arcnav.eval``, version 1) and the flags, expanded to :class:`~arcnav.eval.task.Task` s.

A spec is a YAML mapping (every path in it relative to the spec file; degrees only in ``start`` /
``goal`` / ``goal_tol``)::

    format: arcnav.eval
    version: 1
    name: closed-vs-open            # the table's `spec` column
    kind: run                       # plan | run
    maps:                           # files or globs, or entries with their own settings
      - maps/*.yaml                 #   arcnav / ROS / GeoJSON maps: their scenarios
      - {path: ../shared/maps-real/Berlin_0_256.map, resolution_m: 0.5, queries: 20}
      - {path: maps/wall_corner.yaml, world: maps/worlds/wall_corner_hidden.yaml}
      - {path: my.yaml, start: [1, 1, 0], goal: [5, 4, 90], goal_tol: [0.3, 30]}   # [0.3, any]: any heading
    seeds: 0-19                     # N, "A-B", or a list of both
    robots: [sim]                   # run: sim | mujoco
    libraries: [default]            # "default" (the shipped library) or files
    planners: [lattice]             # every planner named (plan: the benchmark's planners)
    modes: [closed, open]           # run: closed loop, open-loop replay, closed without A3 correction (uncorrected)
    turn_scale: [1.0, 1.2]          # run, sim: error models
    drift_m: [0.0]
    noise: [1.0]
    terrains: [carpet, linoleum]    # run, mujoco: the physics file's terrains (null: its default)
    friction: null                  # run, mujoco
    tracker: true                   # run
    time_limit_s: 5                 # per (re)plan
    max_cycles: 400                 # run
    weight: [1.5]                   # plan
    risk: [0]                       # plan: the risk margin K
    clearance: [0.2]                # plan and run: the clearance cost's clearance_m (m; 0: off; default the planner's)
    resolution_m: 0.5               # Moving AI maps (and the raster of vector maps)
    queries: 50                     # Moving AI .scen: N spread by length (usable ones), "all", or names [b3-120, ...]
    min_length_m: 8                 # .scen queries by 8-connected optimal length
    max_length_m: 40
    out: results.parquet            # the table (the --out flag overrides)
    logs: results.logs              # per-task run logs / plans (run: default TABLE.logs; false: none)
    retries: 3                      # a task whose worker dies is tried this many times more
    tasks:                          # optional: a listed set instead of one product; each entry is a
      - {maps: [maps/forest.yaml], seeds: 0-4, turn_scale: 1.3}   # product of its own settings over the above

A map entry's own ``start`` / ``goal`` query has the tolerance ``goal_tol`` (default 0.25 m and 0.25 rad, Nav2's
goal checker: a goal pose means a pose; ``[0.3, any]`` or ``{xy_m: 0.3, any_heading: true}`` for any heading).

Without ``tasks`` the spec is one product over every list; with it, each entry is a product of its
own settings laid over the top-level ones. The flags (``--maps``, ``--seeds``, ...) lay over both.
Tasks that come out the same (a lattice plan does not depend on the seed, a sim run not on a
terrain) are kept once. Every problem is an :class:`~arcnav.errors.InputError` naming the spec file
(or the flag) and the key.
"""
from __future__ import annotations

import glob
import math
import os
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from arcnav.errors import InputError
from arcnav.eval.task import KINDS, MODES, ROBOTS, FileRef, Task, code_version, display_path, file_digest
from arcnav.fields import angle_rad
from arcnav.goal_tolerance import (
    ANY_HEADING_WORD,
    DEFAULT_TOL_THETA_RAD,
    DEFAULT_TOL_XY_M,
    tolerance_from_degrees,
    tolerance_from_mapping,
)
from arcnav.robot.registry import robot_spec, robot_specs
from arcnav.settings import coerce, default_of, front_end_names, knob_of

__all__ = ["SPEC_FORMAT", "SPEC_VERSION", "MapEntry", "Sweep", "load_spec", "sweep_from_dict", "parse_seeds",
           "expand", "expand_each", "SETTINGS", "FLAGS", "flag_settings"]

SPEC_FORMAT = "arcnav.eval"
SPEC_VERSION = 1
MAX_SEED = 2**63 - 1
_META = {"format", "version", "name", "kind", "out", "logs", "retries", "tasks"}
_RUN_ONLY = ("robots", "modes", "turn_scale", "drift_m", "noise", "terrains", "friction", "tracker", "max_cycles")
_PLAN_ONLY = ("weight", "risk")


class _Where:
    """Where a value came from, for messages: a spec file and key, or a flag."""

    def __init__(self, source: str, key: str = "") -> None:
        self.source, self.key = source, key

    def at(self, key: str) -> _Where:
        return _Where(self.source, f"{self.key}.{key}" if self.key else key)

    def error(self, msg: str) -> InputError:
        return InputError(self.source, f"{self.key}: {msg}" if self.key else msg)


def _list(v: Any) -> list[Any]:
    if isinstance(v, str) and "," in v:
        return [x.strip() for x in v.split(",") if x.strip()]
    return list(v) if isinstance(v, (list, tuple)) else [v]


def parse_seeds(v: Any, w: _Where) -> list[int]:
    """``N``, ``"A-B"`` (inclusive), ``"A,B,C-D"`` or a list of those -> seeds (0 .. 2^63-1)."""
    out: list[int] = []
    for item in _list(v):
        if isinstance(item, bool):
            raise w.error(f"expected seeds (N, A-B or a list), got {item!r}")
        if isinstance(item, int):
            a = b = item
        elif isinstance(item, str) and item.strip():
            s = item.strip()
            lo, sep, hi = s.partition("-")
            try:
                a = int(lo)
                b = int(hi) if sep else a
            except ValueError:
                raise w.error(f"expected seeds as N, A-B or a list, got {item!r}") from None
        else:
            raise w.error(f"expected seeds (N, A-B or a list), got {item!r}")
        if not (0 <= a <= b <= MAX_SEED):
            raise w.error(f"seeds must be 0 <= A <= B <= 2^63-1, got {item!r}")
        if b - a >= 1_000_000:
            raise w.error(f"{item!r} is more than a million seeds")
        out.extend(range(a, b + 1))
    if not out:
        raise w.error("no seeds")
    return list(dict.fromkeys(out))


def _floats(check: Callable[[float], bool], what: str) -> Callable[[Any, _Where], list[float]]:
    def parse(v: Any, w: _Where) -> list[float]:
        out = []
        for x in _list(v):
            try:
                if isinstance(x, bool):
                    raise ValueError
                f = float(x)
            except (TypeError, ValueError):
                raise w.error(f"expected numbers, got {x!r}") from None
            if not (math.isfinite(f) and check(f)):
                raise w.error(f"must be {what}, got {x!r}")
            out.append(f)
        if not out:
            raise w.error("empty list")
        return list(dict.fromkeys(out))
    return parse


def _float(check: Callable[[float], bool], what: str, none_ok: bool = False) -> Callable[[Any, _Where], float | None]:
    def parse(v: Any, w: _Where) -> float | None:
        if v is None and none_ok:
            return None
        if isinstance(v, (list, tuple)):
            raise w.error(f"expected one number, got a list {v!r}")
        return _floats(check, what)(v, w)[0]
    return parse


def _names(allowed: Sequence[str] | None, none_ok: bool = False) -> Callable[[Any, _Where], list[Any]]:
    def parse(v: Any, w: _Where) -> list[Any]:
        out: list[Any] = []
        for x in _list(v):
            if x is None and none_ok:
                out.append(None)
                continue
            if not isinstance(x, str) or not x.strip():
                raise w.error(f"expected names, got {x!r}")
            x = x.strip()
            if allowed is not None and x not in allowed:
                raise w.error(f"unknown {x!r} (choose from {', '.join(allowed)})")
            out.append(x)
        if not out:
            raise w.error("empty list")
        return list(dict.fromkeys(out))
    return parse


def _planners(v: Any, w: _Where) -> list[str]:
    from arcnav.planning.planner import PLANNERS, available_planners  # noqa: PLC0415

    names = _names(PLANNERS)(v, w)
    avail = set(available_planners())
    for n in names:
        if n not in avail:
            raise w.error(f"{n}: the installed OMPL wheel does not bind it (no constructor)")
    return names


def _bool(v: Any, w: _Where) -> bool:
    if isinstance(v, bool):
        return v
    if isinstance(v, str) and v.lower() in ("true", "false", "yes", "no"):
        return v.lower() in ("true", "yes")
    raise w.error(f"expected true or false, got {v!r}")


def _int(lo: int) -> Callable[[Any, _Where], int]:
    def parse(v: Any, w: _Where) -> int:
        if isinstance(v, bool) or not isinstance(v, (int, str)):
            raise w.error(f"expected a whole number, got {v!r}")
        try:
            n = int(v)
        except ValueError:
            raise w.error(f"expected a whole number, got {v!r}") from None
        if n < lo:
            raise w.error(f"must be at least {lo}, got {n}")
        return n
    return parse


def _knob(cls: Any, name: str, listed: bool) -> Callable[[Any, _Where], Any]:
    """The parser of a spec key declared as a knob of ``cls`` (:mod:`arcnav.settings`): its kind and range."""
    k = knob_of(cls, name)

    def one(x: Any, w: _Where) -> Any:
        if isinstance(x, str) and k.kind in (int, float):
            try:
                x = int(x) if k.kind is int else float(x)
            except ValueError:
                raise w.error(f"expected {'a whole number' if k.kind is int else 'a number'}, got {x!r}") from None
        try:
            return coerce(k, x)
        except ValueError as exc:
            raise w.error(str(exc)) from None

    def parse(v: Any, w: _Where) -> Any:
        if not listed:
            if isinstance(v, (list, tuple)):
                raise w.error(f"expected one value, got a list {v!r}")
            return one(v, w)
        out = [one(x, w) for x in _list(v)]
        if not out:
            raise w.error("empty list")
        return list(dict.fromkeys(out))
    return parse


def _knob_settings() -> dict[str, tuple[Callable[[Any, _Where], Any], Any, tuple[str, ...]]]:
    """The spec keys that are planner or executor knobs, derived from their one declaration."""
    from arcnav.execution.step import ExecutorOptions  # noqa: PLC0415
    from arcnav.planning.problem import PlannerOptions  # noqa: PLC0415

    out: dict[str, tuple[Callable[[Any, _Where], Any], Any, tuple[str, ...]]] = {}
    for cls in (PlannerOptions, ExecutorOptions):
        for key, name in front_end_names(cls, "spec").items():
            listed = key in _SWEPT
            # a swept clearance defaults to "the planner's own" (None): the task keys of older tables stay
            default = ([None] if key == "clearance" else [default_of(cls, name)]) if listed else default_of(cls, name)
            out[key] = (_knob(cls, name, listed), default, _KNOB_ALIASES.get(key, ()))
    return out


# spec keys -> the RobotOptions field they set (arcnav.robot.registry)
_ROBOT_FIELD = {"terrains": "terrain"}
# knob keys a spec sweeps over (lists), and their other spellings
_SWEPT = frozenset({"weight", "risk", "clearance"})
_KNOB_ALIASES = {"time_limit_s": ("time_limit",), "weight": ("weights",), "risk": ("risk_k",), "clearance": ("clearance_m",)}


def _queries(v: Any, w: _Where) -> int | str | list[str]:
    if v is None or v == "all":
        return "all"
    if isinstance(v, int) and not isinstance(v, bool):
        if v < 1:
            raise w.error(f"must be at least 1, got {v}")
        return v
    if isinstance(v, str) and v.strip().isdigit():
        return _queries(int(v), w)
    return [str(x) for x in _names(None)(v, w)]


def _num(v: Any, w: _Where, check: Callable[[float], bool] = math.isfinite, what: str = "finite") -> float:
    try:
        if isinstance(v, bool):
            raise ValueError
        f = float(v)
    except (TypeError, ValueError):
        raise w.error(f"expected a number, got {v!r}") from None
    if not (math.isfinite(f) and check(f)):
        raise w.error(f"must be {what}, got {v!r}")
    return f


def _pose_deg(v: Any, w: _Where) -> tuple[float, float, float]:
    vals = list(v) if isinstance(v, (list, tuple)) else _list(v)
    if len(vals) != 3:
        raise w.error(f"expected [x_m, y_m, heading_deg], got {v!r}")
    x, y, deg = (_num(a, w) for a in vals)
    return x, y, angle_rad(deg, w.source, f"{w.key} heading_deg" if w.key else "heading_deg", "deg")


def _tol_deg(v: Any, w: _Where) -> tuple[float, float]:
    """``[xy_m, theta_deg]`` (``theta_deg`` a number or ``any``; 180 or more: any heading) or the mapping form
    ``{xy_m, theta_rad, any_heading}`` (:mod:`arcnav.goal_tolerance`) -> ``(tol_xy_m, tol_theta_rad)``."""
    if isinstance(v, Mapping):
        try:
            return tolerance_from_mapping(v, w.source)
        except InputError as exc:
            raise w.error(exc.message) from None
    vals = list(v) if isinstance(v, (list, tuple)) else _list(v)
    if len(vals) != 2:
        raise w.error(f"expected [xy_m, theta_deg] (theta_deg a number or 'any') or {{xy_m, theta_rad, any_heading}}, "
                      f"got {v!r}")
    a = _num(vals[0], w, lambda f: f > 0, "positive")
    b = vals[1]
    if not (isinstance(b, str) and b.strip().lower() == ANY_HEADING_WORD):
        b = _num(b, w, lambda f: f > 0, "positive (or 'any')")
    return tolerance_from_degrees(a, b, w.source, w.key)


# name -> (parser, default, aliases)
SETTINGS: dict[str, tuple[Callable[[Any, _Where], Any], Any, tuple[str, ...]]] = {
    "maps": (lambda v, w: v, None, ("map",)),
    "seeds": (parse_seeds, [0], ("seed",)),
    "robots": (_names(ROBOTS), [ROBOTS[0]], ("robot",)),
    "libraries": (_names(None), ["default"], ("library",)),
    "planners": (_planners, ["lattice"], ("planner",)),
    "modes": (_names(MODES), ["closed"], ("mode",)),
    "turn_scale": (_floats(lambda f: f > 0, "positive"), [1.0], ()),
    "drift_m": (_floats(lambda f: True, "finite"), [0.0], ("drift",)),
    "noise": (_floats(lambda f: f >= 0, "zero or positive"), [1.0], ()),
    "terrains": (_names(None, none_ok=True), [None], ("terrain",)),
    "friction": (_float(lambda f: f > 0, "positive", none_ok=True), None, ()),
    "tracker": (_bool, True, ()),
    **_knob_settings(),   # time_limit_s, max_cycles, weight, risk, clearance
    "resolution_m": (_float(lambda f: f > 0, "positive", none_ok=True), None, ("resolution",)),
    "queries": (_queries, "all", ()),
    "min_length_m": (_float(lambda f: f >= 0, "zero or positive"), 8.0, ()),
    "max_length_m": (_float(lambda f: f > 0, "positive"), 40.0, ()),
}
_ALIAS = {a: k for k, (_, _, al) in SETTINGS.items() for a in al}
# the `arcnav eval` flag of each setting (for messages)
FLAGS = {"maps": "--maps", "seeds": "--seeds", "robots": "--robot", "libraries": "--library", "planners": "--planner",
         "modes": "--mode", "turn_scale": "--turn-scale", "drift_m": "--drift", "noise": "--noise", "terrains": "--terrain",
         "tracker": "--no-tracker", "time_limit_s": "--time-limit", "max_cycles": "--max-cycles", "weight": "--weight",
         "risk": "--risk", "clearance": "--clearance", "resolution_m": "--resolution", "queries": "--queries"}
_MAP_KEYS = {"path", "resolution_m", "queries", "min_length_m", "max_length_m", "world", "start", "goal", "goal_tol"}


@dataclass(frozen=True)
class MapEntry:
    """One ``maps`` item: a file or glob (resolved against ``base``) and its own settings."""

    pattern: str
    base: Path
    where: str
    settings: Mapping[str, Any] = field(default_factory=dict)
    world: str | None = None
    start: tuple[float, float, float] | None = None
    goal: tuple[float, float, float] | None = None
    goal_tol: tuple[float, float] | None = None

    def files(self) -> list[Path]:
        p = self.pattern if os.path.isabs(self.pattern) else str(self.base / self.pattern)
        if glob.has_magic(self.pattern):
            hits = sorted(Path(x) for x in glob.glob(p) if not x.endswith(".scen"))
            if not hits:
                raise InputError(self.where, f"maps: {self.pattern!r} matches no file")
            return hits
        if not Path(p).is_file():
            raise InputError(self.where, f"maps: {self.pattern}: no such file")
        return [Path(p)]


@dataclass(frozen=True)
class Sweep:
    """A parsed spec: its name, kind, output settings and the settings of each product (module doc)."""

    name: str
    kind: str
    source: str
    base: Path
    products: tuple[Mapping[str, Any], ...]
    out: Path | None = None
    logs: Path | bool | None = None      # a directory, False (none) or None (the default for the kind)
    retries: int = 3


def _resolve(v: Any, base: Path) -> Path:
    p = Path(str(v))
    return p if p.is_absolute() else base / p


def _settings(d: Mapping[str, Any], w: _Where, allow: set[str] = frozenset()) -> dict[str, Any]:  # type: ignore[assignment]
    out: dict[str, Any] = {}
    for k, v in d.items():
        if k in allow:
            continue
        name = _ALIAS.get(str(k), str(k))
        if name not in SETTINGS:
            known = sorted(set(SETTINGS) | allow)
            raise w.error(f"unknown key {k!r} (known: {', '.join(known)})")
        if name in out:
            raise w.error(f"{k!r} given twice (as {name} and an alias)")
        out[name] = v if name == "maps" else SETTINGS[name][0](v, w.at(str(k)))
    return out


def _map_entries(v: Any, w: _Where, base: Path) -> list[MapEntry]:
    items = _list(v) if not isinstance(v, Mapping) else [v]
    out = []
    for i, it in enumerate(items):
        wi = w.at(f"maps[{i}]")
        if isinstance(it, str) and it.strip():
            out.append(MapEntry(it.strip(), base, w.source))
            continue
        if not isinstance(it, Mapping):
            raise wi.error(f"expected a file, a glob or a mapping with 'path', got {it!r}")
        unknown = set(it) - _MAP_KEYS
        if unknown:
            raise wi.error(f"unknown key {sorted(unknown)[0]!r} (known: {', '.join(sorted(_MAP_KEYS))})")
        if not isinstance(it.get("path"), str) or not it["path"].strip():
            raise wi.error("needs 'path' (a file or a glob)")
        own = _settings({k: it[k] for k in ("resolution_m", "queries", "min_length_m", "max_length_m") if k in it}, wi)
        start = _pose_deg(it["start"], wi.at("start")) if "start" in it else None
        goal = _pose_deg(it["goal"], wi.at("goal")) if "goal" in it else None
        if (start is None) != (goal is None):
            raise wi.error("give both 'start' and 'goal' (or neither: the map's scenarios)")
        tol = _tol_deg(it["goal_tol"], wi.at("goal_tol")) if "goal_tol" in it else None
        world = it.get("world")
        if world is not None and not isinstance(world, str):
            raise wi.at("world").error(f"expected a map file, got {world!r}")
        if world is not None and not _resolve(world, base).is_file():
            raise wi.at("world").error(f"{world}: no such file")
        out.append(MapEntry(it["path"].strip(), base, w.source, own, None if world is None else str(_resolve(world, base)),
                            start, goal, tol))
    if not out:
        raise w.error("maps: no maps given")
    return out


def sweep_from_dict(doc: Any, source: str, base: Path, flags: Mapping[str, Any] | None = None) -> Sweep:
    """A :class:`Sweep` of a spec document (``doc``; None for flags only) with ``flags`` laid over it.

    ``flags`` maps setting names (and ``kind``, ``name``) to flag values; their paths are relative
    to the working directory, the spec's to ``base``.
    """
    flags = dict(flags or {})
    w = _Where(source)
    if doc is None:
        doc = {}
    if not isinstance(doc, Mapping):
        raise InputError(source, f"a sweep spec must be a mapping, got {type(doc).__name__}")
    if "format" in doc and doc["format"] != SPEC_FORMAT:
        raise w.at("format").error(f"must be {SPEC_FORMAT!r}, got {doc['format']!r}")
    if "version" in doc and doc["version"] != SPEC_VERSION:
        raise w.at("version").error(f"unsupported version {doc['version']!r} (this arcnav reads {SPEC_VERSION})")
    kind = flags.pop("kind", None) or doc.get("kind", "run")
    if kind not in KINDS:
        raise (InputError("--kind", f"must be plan or run, got {kind!r}") if "kind" not in doc or flags
               else w.at("kind").error(f"must be plan or run, got {kind!r}"))
    name = str(flags.pop("name", None) or doc.get("name") or (Path(source).stem if doc else "eval"))
    top = _settings({k: v for k, v in doc.items() if k not in _META}, w)
    fw: dict[str, Any] = {}
    for k, v in flags.items():   # flags: one source each (the flag)
        if v is None:
            continue
        key = _ALIAS.get(str(k), str(k))
        if key not in SETTINGS:
            raise InputError(f"--{k}", "is not a sweep setting")
        fw[key] = v if key == "maps" else SETTINGS[key][0](v, _Where(FLAGS.get(key, "--" + key.replace("_", "-"))))
    cwd = Path.cwd()
    _paths(top, w, base)
    _paths(fw, _Where("--maps"), cwd)
    entries = doc.get("tasks")
    products: list[dict[str, Any]] = []
    if entries is None:
        products.append({**top, **fw})
    else:
        if not isinstance(entries, list) or not entries:
            raise w.at("tasks").error("expected a list of settings (each a product of its own)")
        for i, e in enumerate(entries):
            wi = w.at(f"tasks[{i}]")
            if not isinstance(e, Mapping):
                raise wi.error(f"expected a mapping of settings, got {e!r}")
            own = _settings(e, wi)
            _paths(own, wi, base)
            products.append({**top, **own, **fw})
    for i, p in enumerate(products):
        wi = w if entries is None else w.at(f"tasks[{i}]")
        if "maps" not in p:
            raise (InputError("--maps", "give --maps LIST or a spec file") if not doc else wi.error("maps: no maps given"))
        _check_kind(kind, p, wi)
    out = None
    if doc.get("out") is not None:
        if not isinstance(doc["out"], str):
            raise w.at("out").error(f"expected a file name, got {doc['out']!r}")
        out = _resolve(doc["out"], base)
    logs: Path | bool | None = None
    if "logs" in doc:
        lv = doc["logs"]
        if isinstance(lv, bool):
            logs = None if lv else False
        elif isinstance(lv, str) and lv.strip():
            logs = _resolve(lv, base)
        elif lv is not None:
            raise w.at("logs").error(f"expected a directory, true or false, got {lv!r}")
    retries = _int(0)(doc.get("retries", 3), w.at("retries"))
    return Sweep(name, kind, source, base, tuple(products), out, logs, retries)


def _paths(s: dict[str, Any], w: _Where, base: Path) -> None:
    """Resolve the maps and library files of one source of settings against its directory."""
    if "maps" in s:
        s["maps"] = _map_entries(s["maps"], w, base)
    if "libraries" in s:
        s["libraries"] = [n if n == "default" else str(_resolve(n, base)) for n in s["libraries"]]


def _check_kind(kind: str, p: Mapping[str, Any], w: _Where) -> None:
    if kind == "plan":
        bad = [k for k in _RUN_ONLY if k in p]
        if bad:
            raise w.error(f"{bad[0]} is for kind run (closed-loop runs), not plan")
        return
    bad = [k for k in _PLAN_ONLY if k in p]
    if bad:
        raise w.error(f"{bad[0]} is for kind plan ('arcnav run' has no --{bad[0]})")
    robots = [robot_spec(r) for r in p.get("robots", SETTINGS["robots"][1])]
    # each robot's own settings (arcnav.robot.registry): a setting no robot of the sweep takes is a mistake
    given = [k for k in ("terrains", "friction", "turn_scale", "drift_m", "noise")
             if k in p and p[k] != SETTINGS[k][1] and p[k] not in ([None], None)]
    for k in given:
        field = _ROBOT_FIELD.get(k, k)
        if not any(field in r.own for r in robots):
            owners = [r.name for r in robot_specs() if field in r.own]
            raise w.error(f"{k} is for the {' or '.join(owners)} robot (add it to robots)")


def load_spec(path: str | os.PathLike[str], flags: Mapping[str, Any] | None = None) -> Sweep:
    """Read a spec file (module doc); ``flags`` lay over it. InputError naming the file for every problem."""
    from arcnav.textio import read_document  # noqa: PLC0415

    p = Path(path)
    if p.suffix.lower() in (".parquet",):
        raise InputError(str(path), "is a result table, not a sweep spec (did you mean 'arcnav eval report'?)")
    doc = read_document(p, "sweep spec")
    if doc is None:
        raise InputError(str(path), "is empty (a sweep spec is a YAML mapping: kind, maps, seeds, ...)")
    return sweep_from_dict(doc, str(path), p.resolve().parent, flags)


def flag_settings(**flags: Any) -> dict[str, Any]:
    """The flags given (not None), as setting names (``--turn-scale`` -> ``turn_scale``)."""
    return {k: v for k, v in flags.items() if v is not None}


# -- expansion ---------------------------------------------------------------------------------------------

def _display(p: Path) -> str:
    return display_path(p)


class _Expander:
    """Loads what the expansion needs once (maps, libraries, contexts for the usable-query check, digests)."""

    def __init__(self) -> None:
        self.maps: dict[tuple[str, float | None], Any] = {}
        self.libs: dict[str, tuple[Any, FileRef]] = {}
        self.digests: dict[str, str] = {}
        self.ctxs: dict[tuple[str, float | None, str], Any] = {}

    def ref(self, p: Path, display: str | None = None) -> FileRef:
        a = str(p.resolve())
        if a not in self.digests:
            self.digests[a] = file_digest(a)
        return FileRef(display or _display(p), a, self.digests[a])

    def map(self, p: Path, res: float | None) -> Any:
        from arcnav.maps import load_map  # noqa: PLC0415

        k = (str(p.resolve()), res)
        if k not in self.maps:
            self.maps[k] = load_map(_display(p), resolution_m=res)
        return self.maps[k]

    def library(self, name: str) -> tuple[Any, FileRef]:
        from arcnav.primitives.library import default_library_path, load_library  # noqa: PLC0415

        if name not in self.libs:
            if name == "default":
                p = Path(default_library_path())
                if not p.exists():
                    raise InputError(str(p), "the default primitive library is missing: name a library")
                ref = self.ref(p, "default")
            else:
                p = Path(name)
                if not p.is_file():
                    raise InputError(_display(p), "no such library file")
                ref = self.ref(p)
            self.libs[name] = (load_library(ref.path), ref)
        return self.libs[name]

    def check_terrains(self, lib: Any, ref: FileRef, terrains: Sequence[str | None], friction: float | None,
                       source: str) -> None:
        """Every terrain is one of the physics file of the library's robot (the mujoco plant's)."""
        from arcnav.sim.physics import load_physics, physics_path_for  # noqa: PLC0415

        phys = load_physics(physics_path_for(lib.robot_name))
        for t in terrains:
            try:
                phys.terrain(t, friction)
            except InputError as exc:
                raise InputError(source, f"terrains: {exc.message}") from None

    def context(self, m: Any, mkey: tuple[str, float | None], lib: Any, ref: FileRef) -> Any:
        from arcnav.planning.problem import PlannerOptions, PlanningContext  # noqa: PLC0415

        k = (*mkey, ref.sha256)
        if k not in self.ctxs:
            self.ctxs[k] = PlanningContext(m, lib, PlannerOptions(), ref.display)
        return self.ctxs[k]


def _queries_of(entry: MapEntry, path: Path, m: Any, lib: Any, lib_ref: FileRef, s: Mapping[str, Any],
                exp: _Expander) -> list[tuple[str, tuple[float, float, float], tuple[float, float, float], float, float, bool]]:
    """``(name, start, goal, tol_xy_m, tol_theta_rad, scenario_default)`` of a map's queries."""
    from arcnav.maps import validate_scenario  # noqa: PLC0415
    from arcnav.planning import bench  # noqa: PLC0415

    src = _display(path)
    if entry.start is not None and entry.goal is not None:
        tol = entry.goal_tol or (DEFAULT_TOL_XY_M, DEFAULT_TOL_THETA_RAD)  # a goal pose means a pose
        validate_scenario(m, entry.start, entry.goal, source=src)
        return [("custom", entry.start, entry.goal, tol[0], tol[1], False)]
    sel = s.get("queries", "all")
    scen = list(m.scenarios)
    if not scen:
        raise InputError(src, "has no scenario: give start and goal in its maps entry")
    movingai = m.format == "movingai"
    if isinstance(sel, list):
        by = {sc.name: sc for sc in scen}
        missing = [n for n in sel if n not in by]
        if missing:
            raise InputError(entry.where, f"maps: {src} has no query named {missing[0]!r}")
        chosen = [by[n] for n in sel]
    elif movingai:
        res = float(m.resolution_m)
        ctx = exp.context(m, (str(path.resolve()), s.get("resolution_m")), lib, lib_ref)
        lo, hi = float(s.get("min_length_m", 8.0)), float(s.get("max_length_m", 40.0))
        pool = bench.usable_scenarios(m, ctx, [sc for sc in scen if lo <= bench._length(sc, res) <= hi])
        chosen = pool if sel == "all" else bench.select_queries(pool, res, int(sel), lo, hi)
        if not chosen:
            raise InputError(src, f"no usable .scen query of {lo:g}-{hi:g} m (where the robot fits at the start)")
    else:
        chosen = scen if sel == "all" else scen[:int(sel)]
    out: list[tuple[str, tuple[float, float, float], tuple[float, float, float], float, float, bool]] = []
    for sc in chosen:
        if not movingai:
            validate_scenario(m, sc.start, sc.goal, source=src)
        out.append((sc.name or "scenario", sc.start, sc.goal, float(sc.goal_tol_xy_m),
                    float(min(sc.goal_tol_theta_rad, math.pi)), (not movingai) and sc is scen[0]))
    return out


def expand(sw: Sweep, keep_logs: bool = False, version: str | None = None) -> list[Task]:
    """Every task of the sweep, in order, each once (module doc)."""
    tasks: dict[str, Task] = {}
    for group in expand_each(sw, keep_logs, version):
        for t in group:
            tasks.setdefault(t.key, t)
    return list(tasks.values())


def expand_each(sw: Sweep, keep_logs: bool = False, version: str | None = None) -> list[list[Task]]:
    """The tasks of each product of the sweep (each ``tasks`` entry, or the one product), in order.

    A task two entries share is in both lists (:func:`expand` keeps it once): a benchmark that
    compares the entries of its spec (a sample of queries planned with weight 1 against the same
    queries with the default weight) finds each entry's rows by these tasks' keys.
    """
    from itertools import product  # noqa: PLC0415

    version = version or code_version()
    exp = _Expander()
    groups: list[list[Task]] = []
    for p in sw.products:
        tasks: dict[str, Task] = {}
        get = lambda k, p=p: p.get(k, SETTINGS[k][1])  # noqa: E731
        libs = [exp.library(n) for n in get("libraries")]
        if sw.kind == "run" and any("terrain" in robot_spec(r).own for r in get("robots")):
            for lib, ref in libs:
                exp.check_terrains(lib, ref, get("terrains"), get("friction"), sw.source)
        for entry in p["maps"]:
            s = {**p, **entry.settings}
            res = s.get("resolution_m")
            for path in entry.files():
                if path.suffix.lower() == ".map" and res is None:
                    raise InputError(entry.where, f"maps: {_display(path)} is a Moving AI map: give resolution_m")
                m = exp.map(path, res)
                mref = exp.ref(path)
                world = exp.ref(Path(entry.world)) if entry.world else None
                queries = _queries_of(entry, path, m, libs[0][0], libs[0][1], s, exp)
                for (qname, st, gl, txy, tth, dflt), (_, lref), planner in product(queries, libs, get("planners")):
                    common = {"kind": sw.kind, "map": mref, "resolution_m": res, "query": qname, "start": st, "goal": gl,
                              "tol_xy_m": txy, "tol_theta_rad": tth, "scenario_default": dflt, "library": lref,
                              "planner": planner, "time_limit_s": float(get("time_limit_s")), "code_version": version,
                              "spec": sw.name, "keep_log": keep_logs}
                    if sw.kind == "plan":
                        seeds = get("seeds") if planner.startswith("ompl-") else [None]
                        for seed, wgt, risk, clr in product(seeds, get("weight"), get("risk"), get("clearance")):
                            t = Task(**common, seed=seed, weight=wgt, risk_k=risk, clearance_m=clr)
                            tasks.setdefault(t.key, t)
                        continue
                    for robot, mode, seed, clr in product(get("robots"), get("modes"), get("seeds"), get("clearance")):
                        own = robot_spec(robot).own   # the settings this robot takes (the others stay None)
                        errs = (product(get("turn_scale"), get("drift_m"), get("noise")) if "noise" in own
                                else [(None, None, None)])
                        terrains = get("terrains") if "terrain" in own else [None]
                        for (ts, dr, nz), terr in product(list(errs), terrains):
                            t = Task(**common, seed=seed, clearance_m=clr, robot=robot, mode=mode, turn_scale=ts, drift_m=dr, noise=nz,
                                     tracker=bool(get("tracker")), terrain=terr,
                                     friction=get("friction") if "friction" in own else None,
                                     world=world, max_cycles=int(get("max_cycles")))
                            tasks.setdefault(t.key, t)
        groups.append(list(tasks.values()))
    return groups
