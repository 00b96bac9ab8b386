"""One task of a sweep: one plan or one closed-loop run, seeded, every input named; its key and its row.

A :class:`Task` is a frozen value holding everything the result depends on: the map (the file the
workers read, and the SHA-256 of its bytes), the query in SI units, the library (path and digest),
the planner and its limits, the seed and, for a run, the robot, the executor's mode, the error model
(``turn_scale``, ``drift_m``, ``noise``, for the library-driven ``sim`` robot) or the terrain (for the
``mujoco`` plant), and arcnav's version (:func:`code_version`). :attr:`Task.key` hashes all of it
(file *contents*, not where they lie), so a row is found again whatever directory the sweep runs
from, and a changed map, library or arcnav gives a new key.

:func:`run_task` runs a task in this process exactly as ``arcnav plan`` / ``arcnav run`` does with
the flags of :func:`reproduce_command` (the same map reading, query check, planner options, robot
and seed), and returns a :class:`TaskResult`: the table row (:data:`COLUMNS` of
:mod:`arcnav.eval.table`) and the run's ``arcnav.run`` log (or the plan's ``arcnav.plan`` document)
as text. A task never raises for a problem of its own (a bad file on the worker, a planner failure,
a bug): the row says ``status = "error"`` and why. Results do not depend on where a task ran: the
planner's budgets count work (expansions, smoothing evaluations) and a seed fixes every random draw;
wall-clock limits remain only as safety stops, and a row says when one fired.

:class:`TaskCache` keeps, per worker process, the maps, libraries and planning contexts that tasks
share (building a context takes seconds, a plan a fraction of one); the cache never changes a result
(the sweep's tests compare a warm worker's rows with cold one-by-one runs).
"""
from __future__ import annotations

import contextlib
import hashlib
import io
import json
import logging
import math
import os
import shlex
import socket
import statistics
import subprocess
import time
from collections import OrderedDict
from collections.abc import Callable, Mapping
from dataclasses import asdict, dataclass, field, replace
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

from arcnav.errors import InputError, NoSolutionError
from arcnav.goal_tolerance import ANY_HEADING_WORD, any_heading
from arcnav.robot.registry import RobotOptions, robot_names, robot_spec, simulated_robot_names

log = logging.getLogger(__name__)

__all__ = ["FileRef", "Task", "TaskResult", "TaskCache", "code_version", "file_digest", "run_task", "reproduce_command",
           "KINDS", "ROBOTS", "MODES", "display_path", "context_group"]

KINDS = ("plan", "run")
ROBOTS = simulated_robot_names()   # a sweep runs the robots that walk a true world (arcnav.robot.registry)
MODES = ("closed", "open", "uncorrected")   # closed loop; open-loop replay (--open-loop); no A3 correction (--no-correction)
_DATA_DIRS = ("arcnav", "primitives", "robots")   # what a result depends on besides its inputs


def code_version() -> str:
    """arcnav's version, plus the git commit (and a digest of uncommitted changes to the code and data) when
    arcnav runs from a git checkout: ``0.1.0+g1234abcd5678`` or ``0.1.0+g1234abcd5678.dirty9f8e7d6c``.

    Rows are keyed by it, so a result computed by other code is never taken for this code's.
    """
    import arcnav  # noqa: PLC0415

    v = str(arcnav.__version__)
    root = Path(arcnav.__file__).resolve().parents[1]
    if not (root / ".git").exists():
        return v

    def git(*args: str) -> bytes | None:
        try:
            out = subprocess.run(["git", "-C", str(root), *args], capture_output=True, timeout=20, check=True)
        except (OSError, subprocess.SubprocessError):
            return None
        return out.stdout

    head = git("rev-parse", "--short=12", "HEAD")
    if not head:
        return v
    v += f"+g{head.decode().strip()}"
    diff = git("diff", "HEAD", "--no-ext-diff", "--", *_DATA_DIRS)
    if diff:
        v += ".dirty" + hashlib.sha256(diff).hexdigest()[:8]
    return v


def file_digest(path: str | os.PathLike[str]) -> str:
    """SHA-256 (hex) of a map or library file's bytes; a ROS map YAML includes its image's bytes.

    Raises :class:`InputError` naming the file when it cannot be read.
    """
    p = Path(path)
    h = hashlib.sha256()
    try:
        data = p.read_bytes()
    except OSError as exc:
        raise InputError(str(path), f"cannot be read ({exc.strerror or exc})") from None
    h.update(data)
    if p.suffix.lower() in (".yaml", ".yml") and b"image" in data:
        import yaml  # noqa: PLC0415

        with contextlib.suppress(yaml.YAMLError, UnicodeDecodeError):
            doc = yaml.safe_load(data.decode("utf-8"))
            if isinstance(doc, dict) and isinstance(doc.get("image"), str):
                img = p.parent / doc["image"]
                with contextlib.suppress(OSError):
                    h.update(b"\0image\0" + img.read_bytes())
    return h.hexdigest()


@dataclass(frozen=True)
class FileRef:
    """An input file: as the user named it (``display``), where workers read it (``path``), its digest."""

    display: str
    path: str
    sha256: str

    @property
    def name(self) -> str:
        """The file's stem without format suffixes (``wall_corner``, ``robophysical``)."""
        return Path(self.path).name.split(".")[0]


@dataclass(frozen=True)
class Task:
    """One plan or one run (module doc). Angles in radians; ``None`` where a field does not apply."""

    kind: str
    map: FileRef
    resolution_m: float | None
    query: str                          # the scenario's name
    start: tuple[float, float, float]
    goal: tuple[float, float, float]
    tol_xy_m: float
    tol_theta_rad: float
    scenario_default: bool              # the map's own first scenario: `arcnav run MAP` needs no --start / --goal
    library: FileRef                    # display "default": the shipped default library
    planner: str
    time_limit_s: float
    seed: int | None
    code_version: str
    weight: float | None = None         # plan: the weighted A* weight
    risk_k: float | None = None         # plan: the risk margin K
    clearance_m: float | None = None    # plan, run: the clearance cost's clearance (m; None: the planner's default)
    robot: str | None = None            # run: sim | mujoco
    mode: str | None = None             # run: closed | open | uncorrected
    turn_scale: float | None = None     # run, sim: the robot turns F x what the library says
    drift_m: float | None = None        # run, sim: lateral drift per cycle (m)
    noise: float | None = None          # run, sim: per-cycle noise, K x the library's sigma
    tracker: bool | None = None         # run: observe the pose each cycle
    terrain: str | None = None          # run, mujoco: the physics file's terrain preset (None: its default)
    friction: float | None = None       # run, mujoco: friction override
    world: FileRef | None = None        # run: the true world (None: the map)
    max_cycles: int | None = None       # run
    spec: str = field(default="", compare=False)       # the sweep's name (not an input)
    keep_log: bool = field(default=False, compare=False)  # return the run log / plan document (not an input)

    def inputs(self) -> dict[str, Any]:
        """What the result depends on: every field but display names and paths (files by name and digest)."""
        d = asdict(self)
        for k in ("spec", "keep_log"):
            d.pop(k)
        for k in ("map", "library", "world"):
            ref = getattr(self, k)
            d[k] = None if ref is None else {"name": Path(ref.path).name, "sha256": ref.sha256}
        d["start"] = [repr(float(v)) for v in self.start]
        d["goal"] = [repr(float(v)) for v in self.goal]
        return d

    @property
    def key(self) -> str:
        """A hash of :meth:`inputs` (which include arcnav's version): the row's key in the table."""
        blob = json.dumps(self.inputs(), sort_keys=True, separators=(",", ":"), default=repr)
        return hashlib.sha256(blob.encode()).hexdigest()[:24]

    def params(self) -> dict[str, Any]:
        """The task's columns of the result row."""
        return {
            "key": self.key, "arcnav_version": self.code_version, "spec": self.spec, "kind": self.kind,
            "map": self.map.display, "map_name": self.map.name, "map_sha256": self.map.sha256,
            "resolution_m": self.resolution_m, "query": self.query,
            "start_x_m": self.start[0], "start_y_m": self.start[1], "start_theta_rad": self.start[2],
            "goal_x_m": self.goal[0], "goal_y_m": self.goal[1], "goal_theta_rad": self.goal[2],
            "tol_xy_m": self.tol_xy_m, "tol_theta_rad": self.tol_theta_rad,
            "library": self.library.display, "library_name": self.library.name, "library_sha256": self.library.sha256,
            "planner": self.planner, "time_limit_s": self.time_limit_s, "seed": self.seed,
            "weight": self.weight, "risk_k": self.risk_k, "clearance_m": self.clearance_m, "robot": self.robot, "mode": self.mode,
            "turn_scale": self.turn_scale, "drift_m": self.drift_m, "noise": self.noise, "tracker": self.tracker,
            "terrain": self.terrain, "friction": self.friction,
            "world": None if self.world is None else self.world.display, "max_cycles": self.max_cycles,
            "command": reproduce_command(self),
        }


@dataclass(frozen=True)
class TaskResult:
    """A finished task: its row and, when asked for, its run log / plan document (text)."""

    row: Mapping[str, Any]
    log_text: str | None = None


def display_path(p: str | os.PathLike[str]) -> str:
    """A path as a person would type it from the working directory (absolute when far outside it)."""
    try:
        rel = os.path.relpath(p, Path.cwd())
    except ValueError:
        return str(p)
    return rel if not rel.startswith(os.pardir + os.sep + os.pardir + os.sep) else str(Path(p).resolve())


def _deg(rad: float) -> str:
    return repr(math.degrees(float(rad)))


def reproduce_command(t: Task) -> str:
    """The ``arcnav plan`` / ``arcnav run`` command line that computes this task by hand."""
    a = ["arcnav", t.kind, t.map.display]
    if t.resolution_m is not None:
        a += ["--resolution", repr(float(t.resolution_m))]
    if not t.scenario_default:
        a += ["--start", ",".join([repr(t.start[0]), repr(t.start[1]), _deg(t.start[2])]),
              "--goal", ",".join([repr(t.goal[0]), repr(t.goal[1]), _deg(t.goal[2])]),
              "--goal-tol", f"{t.tol_xy_m!r},{ANY_HEADING_WORD if any_heading(t.tol_theta_rad) else _deg(t.tol_theta_rad)}"]
    if t.library.display != "default":
        a += ["--library", t.library.display]
    a += ["--planner", t.planner, "--time-limit", repr(float(t.time_limit_s))]
    if t.clearance_m is not None:
        a += ["--clearance", repr(float(t.clearance_m))]
    if t.kind == "plan":
        if t.seed is not None:
            a += ["--seed", str(t.seed)]
        if t.weight is not None:
            a += ["--weight", repr(float(t.weight))]
        if t.risk_k:
            a += ["--risk", repr(float(t.risk_k))]
        return shlex.join(a)
    spec = robot_spec(str(t.robot))
    if spec.name != robot_names()[0]:
        a += ["--robot", spec.name]
    if t.world is not None:
        a += ["--world", t.world.display]
    a += ["--seed", str(t.seed)]
    if "noise" in spec.own:
        a += ["--noise", repr(float(t.noise or 0.0)), "--turn-scale", repr(float(t.turn_scale or 1.0)),
              "--drift", repr(float(t.drift_m or 0.0))]
    if t.terrain is not None:
        a += ["--terrain", t.terrain]
    if t.friction is not None:
        a += ["--friction", repr(float(t.friction))]
    if t.tracker is False:
        a += ["--no-tracker"]
    if t.mode == "open":
        a += ["--open-loop"]
    elif t.mode == "uncorrected":
        a += ["--no-correction"]
    a += ["--max-cycles", str(t.max_cycles)]
    return shlex.join(a)


class _Lru:
    """A small least-recently-used cache (a worker's maps, contexts)."""

    def __init__(self, n: int) -> None:
        self.n = int(n)
        self._d: OrderedDict[Any, Any] = OrderedDict()

    def get(self, key: Any, build: Callable[[], Any]) -> Any:
        if key in self._d:
            self._d.move_to_end(key)
            return self._d[key]
        v = build()
        self._d[key] = v
        while len(self._d) > self.n:
            self._d.popitem(last=False)
        return v


class TaskCache:
    """What the tasks of one worker share (module doc): maps, libraries, planning contexts, file digests."""

    def __init__(self, max_contexts: int = 6, disk_cache: Any = "default") -> None:
        self._disk_arg = disk_cache   # "default": arcnav's preparation cache, as `arcnav plan/run` use it; None: none
        self._disk: Any = None
        self._digests: dict[tuple[str, int, int], str] = {}
        self._maps = _Lru(max_contexts)
        self._libs = _Lru(4)
        self._envs = _Lru(max_contexts)
        self._planners = _Lru(4)
        self._max_contexts = max_contexts
        self._version: str | None = None

    @property
    def disk(self) -> Any:
        """The disk cache of planning preparation (swept footprints, tables, distance fields), shared by the worker
        processes of a machine: a context built once is read back by the others (it never changes a result)."""
        if self._disk is None:
            from arcnav.cache import DiskCache  # noqa: PLC0415

            self._disk = DiskCache.default() if self._disk_arg == "default" else (self._disk_arg or DiskCache(None))
        return self._disk

    @property
    def version(self) -> str:
        if self._version is None:
            self._version = code_version()
        return self._version

    def check(self, ref: FileRef, what: str) -> None:
        """The file the worker reads is the one the sweep was made with (same bytes), else InputError."""
        try:
            st = os.stat(ref.path)
        except OSError as exc:
            raise InputError(ref.display, f"the {what} cannot be read on this worker ({exc.strerror or exc}): "
                                          f"workers must see it at {ref.path}") from None
        k = (ref.path, st.st_size, st.st_mtime_ns)
        if k not in self._digests:
            self._digests[k] = file_digest(ref.path)
        if self._digests[k] != ref.sha256:
            raise InputError(ref.display, f"the {what} at {ref.path} on this worker differs from the one the sweep was "
                                          "made with (its SHA-256 changed)")

    def map(self, ref: FileRef, resolution_m: float | None) -> Any:
        from arcnav.maps import load_map  # noqa: PLC0415

        self.check(ref, "map")
        return self._maps.get((ref.path, ref.sha256, resolution_m), lambda: load_map(ref.path, resolution_m=resolution_m))

    def library(self, ref: FileRef) -> Any:
        from arcnav.primitives.library import load_library  # noqa: PLC0415

        self.check(ref, "library")
        return self._libs.get((ref.path, ref.sha256), lambda: load_library(ref.path))

    def exec_env(self, t: Task, m: Any, lib: Any, lib_name: str) -> Any:
        """The executor's environment (its context cache shared by the runs of one map, library and planner)."""
        from arcnav.execution.step import ExecEnv  # noqa: PLC0415

        key = (t.map.path, t.map.sha256, t.resolution_m, t.library.sha256, t.planner, t.time_limit_s, t.clearance_m,
               t.map.display, lib_name)
        return self._envs.get(key, lambda: ExecEnv(m, lib, planner_options(t), t.planner,
                                                   map_name=t.map.display, library_name=lib_name, disk_cache=self.disk))

    def planner(self, t: Task, lib: Any, lib_name: str) -> Any:
        """The planner service of a library (:class:`~arcnav.planning.service.Planner`): it prepares and keeps
        the planning contexts of the plan tasks, as ``arcnav serve`` does."""
        from arcnav.planning.service import Planner  # noqa: PLC0415

        return self._planners.get((t.library.sha256, lib_name),
                                  lambda: Planner(lib, library_name=lib_name, disk_cache=self.disk,
                                                  max_contexts=self._max_contexts))

    def context(self, t: Task, m: Any, lib: Any, lib_name: str, opts: Any) -> Any:
        """A prepared planning context for (map, library, options), from the library's planner service."""
        return self.planner(t, lib, lib_name).context(m, opts, key=(t.map.path, t.map.sha256, t.resolution_m))


def context_group(t: Task) -> tuple[Any, ...]:
    """What a task shares with others in a worker's :class:`TaskCache`: the map, the library and the planning
    options its context is built for (building one takes seconds). The sweep sends the tasks of one group to
    the workers that have built its context."""
    opts = (t.planner, t.time_limit_s) if t.kind == "run" else (t.time_limit_s, t.weight, t.risk_k)
    return (t.kind, t.clearance_m, t.map.sha256, t.resolution_m, t.library.sha256, *opts)


def planner_options(t: Task) -> Any:
    """The ``PlannerOptions`` a task's (re)plans use, as ``arcnav plan/run`` builds them from its flags (time
    limit, clearance; a plan task's weight and risk are laid over them by :func:`_plan`)."""
    from arcnav.planning.problem import PlannerOptions  # noqa: PLC0415

    opts = PlannerOptions(time_limit_s=t.time_limit_s)
    return opts if t.clearance_m is None else replace(opts, clearance_m=float(t.clearance_m))


def _library_name(t: Task) -> str:
    """The library's name as ``arcnav plan/run`` writes it into plans and logs (the path as given)."""
    if t.library.display == "default":
        from arcnav.primitives.library import default_library_path  # noqa: PLC0415

        return str(default_library_path())
    return t.library.display


def _query(t: Task, m: Any) -> Any:
    """The planning query, checked against the map as ``arcnav plan/run`` check it."""
    from arcnav.maps import validate_scenario  # noqa: PLC0415
    from arcnav.planning.problem import Query  # noqa: PLC0415

    validate_scenario(m, t.start, t.goal, source=t.map.display)
    return Query(t.start, t.goal, t.tol_xy_m, min(t.tol_theta_rad, math.pi))


def _median(v: list[float]) -> float | None:
    return float(statistics.median(v)) if v else None


def _plan(t: Task, cache: TaskCache) -> TaskResult:
    from arcnav.planning.options import PlannerOptions  # noqa: PLC0415
    from arcnav.planning.plan import plan_to_dict  # noqa: PLC0415
    from arcnav.planning.service import PlanRequest  # noqa: PLC0415
    from arcnav.planning.verify import PlanVerificationError  # noqa: PLC0415

    m = cache.map(t.map, t.resolution_m)
    q = _query(t, m)
    lib = cache.library(t.library)
    lib_name = _library_name(t)
    base = PlannerOptions()   # a plan task's weight and risk default to the planner's own
    opts = replace(planner_options(t), weight=float(t.weight if t.weight is not None else base.weight),
                   risk_k=float(t.risk_k if t.risk_k is not None else base.risk_k))
    svc = cache.planner(t, lib, lib_name)
    ctx = cache.context(t, m, lib, lib_name, opts)
    request = PlanRequest(q, t.planner, seed=int(t.seed or 0), map_name=t.map.display, check_poses=False)
    row: dict[str, Any] = {}
    t0 = time.perf_counter()   # a failed plan's planning time: what it spent before giving up (as OMPL's benchmarks count it)
    try:
        plan = svc.plan_in(ctx, request)
    except PlanVerificationError as exc:
        return TaskResult({"status": "failed", "success": False, "reason": exc.reason, "verify_failed": True,
                           "planning_time_s": time.perf_counter() - t0, "margin_m": ctx.margin_m})
    except NoSolutionError as exc:
        return TaskResult({"status": "failed", "success": False, "reason": exc.reason, "verify_failed": False,
                           "planning_time_s": time.perf_counter() - t0, "margin_m": ctx.margin_m})
    st = plan.stats
    row.update(status="solved", success=True, reason="", verify_failed=False, cycles=plan.cycles,
               length_m=plan.length_m, planning_time_s=plan.planning_time_s, min_clearance_m=st.get("min_clearance_m"),
               direction_changes=plan.direction_changes, expansions=plan.expansions, turn_flips=st.get("turn_flips"),
               smooth_evaluations=st.get("smooth_evaluations"), smooth_stopped=st.get("smooth_stopped"),
               plan_cost=ctx.costs.plan_cost([s.control for s in plan.steps]), margin_m=ctx.margin_m)
    if opts.risk_k > 0:   # the clearance the robot's own body keeps (the K = 0 footprints)
        base = cache.context(t, m, lib, lib_name, replace(opts, risk_k=0.0))
        row["body_clearance_m"] = min((base.exact.min_distance_m(base.cycles.footprint(s.control), s.start_pose)
                                       for s in plan.steps), default=None)
    else:
        row["body_clearance_m"] = row["min_clearance_m"]
    text = json.dumps(plan_to_dict(plan), indent=1) + "\n" if t.keep_log else None
    return TaskResult(row, text)


def _run(t: Task, cache: TaskCache) -> TaskResult:
    from arcnav.execution.runner import run, write_unplanned_run  # noqa: PLC0415
    from arcnav.execution.step import ExecutorOptions  # noqa: PLC0415
    from arcnav.execution.step import start as exec_start  # noqa: PLC0415
    from arcnav.maps import validate_pose  # noqa: PLC0415

    m = cache.map(t.map, t.resolution_m)
    q = _query(t, m)
    lib = cache.library(t.library)
    lib_name = _library_name(t)
    true_map = m
    if t.world is not None:
        true_map = cache.map(t.world, t.resolution_m)
        validate_pose(true_map, q.start, "start", source=t.world.display)
    spec = robot_spec(str(t.robot))
    own = spec.own
    ropts = RobotOptions(seed=int(t.seed or 0), tracker=bool(t.tracker if t.tracker is not None else True),
                         noise=float(t.noise or 0.0) if "noise" in own else None,
                         turn_scale=float(t.turn_scale or 1.0) if "turn_scale" in own else None,
                         drift_m=float(t.drift_m or 0.0) if "drift_m" in own else None,
                         terrain=t.terrain if "terrain" in own else None,
                         friction=t.friction if "friction" in own else None)
    header = spec.header(None if t.world is None else t.world.display, t.map.display, ropts)
    opts = ExecutorOptions(correction=t.mode != "uncorrected", open_loop=t.mode == "open")
    if t.max_cycles is not None:
        opts = replace(opts, max_cycles=int(t.max_cycles))
    env = cache.exec_env(t, m, lib, lib_name)
    buf = io.StringIO()
    try:
        plan = env.plan(env.context(()), q, map_name=t.map.display)
    except NoSolutionError as exc:
        write_unplanned_run(buf, q, env, opts, f"no plan: {exc.reason}", status="failed", header_extra=header)
        return TaskResult({"status": "failed", "success": False, "reason": f"no plan: {exc.reason}", "cycles": 0,
                           "replans": 0}, buf.getvalue() if t.keep_log else None)
    bot = spec.open(lib, true_map, q.start, ropts)
    res = run(bot, exec_start(plan, opts), env, opts, log_file=buf, header_extra=header)
    fin = res.final
    te, fe = fin.get("true_error") or {}, fin.get("final_error") or {}
    plans = [float(r["planning_time_s"]) for r in res.records if r["replanned"] and r["planning_time_s"] is not None]
    steps = [float(r["step_time_s"]) for r in res.records if not r["replanned"]]
    counters = fin.get("counters") or {}
    row = {
        "status": fin["status"], "success": bool(fin.get("success")), "reason": fin["reason"],
        "true_reached": fin.get("true_reached"), "collisions": fin.get("collisions"), "cycles": fin["cycles"],
        "replans": fin["replans"], "contacts": fin["contacts"],
        "final_error_m": te.get("xy_m", fe.get("xy_m")), "final_error_theta_rad": te.get("theta_rad", fe.get("theta_rad")),
        "estimate_error_m": fe.get("xy_m"),
        "plan_cycles": plan.cycles, "plan_length_m": plan.length_m, "planning_time_s": plan.planning_time_s,
        "replanning_time_median_s": _median(plans), "step_time_median_s": _median(steps),
        "corrections": counters.get("corrections"), "backoffs": counters.get("backoffs"),
        "faults": len(fin.get("faults") or []),
        "smooth_stopped": plan.stats.get("smooth_stopped"),
    }
    return TaskResult(row, buf.getvalue() if t.keep_log else None)


def run_task(t: Task, cache: TaskCache | None = None) -> TaskResult:
    """Run ``t`` here (module doc); never raises for the task's own problems (the row says ``error``)."""
    cache = cache if cache is not None else TaskCache()
    t0 = time.perf_counter()
    try:
        if cache.version != t.code_version:
            raise InputError("worker", f"runs arcnav {cache.version}, the sweep was made with {t.code_version}: "
                                       "install the same arcnav on every worker")
        res = _plan(t, cache) if t.kind == "plan" else _run(t, cache)
    except InputError as exc:
        res = TaskResult({"status": "error", "success": False, "reason": exc.one_line()})
    except Exception as exc:  # noqa: BLE001  (a bug in one task must not end the sweep: the row says what happened)
        log.debug("task %s failed", t.key, exc_info=True)
        res = TaskResult({"status": "error", "success": False, "reason": f"{type(exc).__name__}: {' '.join(str(exc).split())}"})
    row = {**t.params(), **res.row, "wall_s": time.perf_counter() - t0, "worker": f"{socket.gethostname()}:{os.getpid()}",
           "finished_at": datetime.now(UTC).isoformat(timespec="seconds"), "attempts": 1}
    return TaskResult(row, res.log_text)
