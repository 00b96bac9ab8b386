"""The runner: owns the clock and the robot, drives :func:`~arcnav.execution.step.step`, writes the run log.

``run(robot, state, env, options)`` loops ``command -> robot.execute ->
observation -> step`` until the executor stops (reached / failed / finished),
writing one ``arcnav.run`` JSON line per cycle as it goes (flushed), a header
line first and a final line last (``docs/run-format.md``).

Before every cycle and after the last the runner calls ``check_signals()``
(the CLI's guard: a signal that reached the process but whose exception was
swallowed on its way still stops the run there). The shutdown always runs, in
``finally``, inside ``hold_signals()`` (the CLI's signal guard: no further
SIGINT/SIGTERM can cut it short): ``robot.stop()``, then ``robot.close()``
(torque off, best effort, with a report of servos that may still be powered),
then the final line, which says what happened
(``interrupted`` / ``error`` when an exception ends the run, before it goes
on), lists every fault the robot reported and the shutdown's outcome, and
whether the run succeeded (for a simulator: the *true* pose's success). A log
that cannot be written stops the run the same way (the log keeps its whole
lines; the error goes on as an :class:`~arcnav.textio.OutputError`).
"""
from __future__ import annotations

import contextlib
import json
import logging
import math
import sys
import time
from collections.abc import Callable, Mapping, Sequence
from contextlib import AbstractContextManager
from dataclasses import dataclass
from typing import IO, Any

import numpy as np

from arcnav import se2
from arcnav.execution.robot_interface import Fault, Observation, Robot, ShutdownReport
from arcnav.execution.step import ExecEnv, ExecState, ExecutorOptions, step
from arcnav.goal_tolerance import tolerance_to_mapping
from arcnav.planning.goal import CHECK_SLACK
from arcnav.planning.plan import plan_to_dict
from arcnav.planning.problem import Query
from arcnav.se2 import PoseLike
from arcnav.textio import LineLog, OutputError

log = logging.getLogger(__name__)

__all__ = ["RUN_FORMAT", "RUN_VERSION", "RunResult", "RunStopped", "run", "header_record", "cycle_record", "final_record", "final_error",
           "write_unplanned_run"]

RUN_FORMAT = "arcnav.run"
RUN_VERSION = 1


def _f(v: Any) -> Any:
    """JSON-ready floats / lists (numpy values converted; None kept)."""
    if v is None:
        return None
    if isinstance(v, (list, tuple, np.ndarray)):
        return [_f(x) for x in v]
    if isinstance(v, (bool, np.bool_)):
        return bool(v)
    if isinstance(v, (int, np.integer)):
        return int(v)
    if isinstance(v, (float, np.floating)):
        x = float(v)
        return x if math.isfinite(x) else None
    return v


@dataclass(frozen=True)
class RunResult:
    """The outcome of :func:`run`: the last state, the per-cycle records and the final record."""

    state: ExecState
    records: tuple[Mapping[str, Any], ...]
    final: Mapping[str, Any]

    @property
    def status(self) -> str:
        return str(self.final["status"])

    @property
    def success(self) -> bool:
        """The run reached the goal (a simulator: the true pose within the tolerance, no body collision)."""
        return bool(self.final.get("success"))


def final_error(pose: PoseLike | None, goal: PoseLike) -> dict[str, float] | None:
    """``{"xy_m", "theta_rad"}`` from ``pose`` to ``goal`` (None without a pose)."""
    if pose is None:
        return None
    return {"xy_m": float(math.hypot(pose[0] - goal[0], pose[1] - goal[1])),
            "theta_rad": float(abs(se2.angle_diff(pose[2], goal[2])))}


def header_record(state: ExecState | None, env: ExecEnv, options: ExecutorOptions,
                  extra: Mapping[str, Any] | None = None, query: Query | None = None) -> dict[str, Any]:
    """The log's first line; ``state`` ``None`` (with ``query``): no plan (``"plan": null``)."""
    q = state.query if state is not None else query
    if q is None:
        raise ValueError("header_record needs a state or a query")
    return {
        "format": RUN_FORMAT, "version": RUN_VERSION, "type": "header",
        "map": env.map_name or env.map.source, "library": env.library_name, "planner": env.planner,
        "start": _f(q.start), "goal": _f(q.goal),
        "goal_tolerance": tolerance_to_mapping(q.tol_xy_m, q.tol_theta_rad),
        "options": _f_map(options.as_dict()), "plan": plan_to_dict(state.plan) if state is not None else None,
        **(dict(extra) if extra else {}),
    }


def _f_map(d: Mapping[str, Any]) -> dict[str, Any]:
    return {k: _f(v) for k, v in d.items()}


def cycle_record(cmd_control: Any, obs: Observation, state: ExecState, step_s: float) -> dict[str, Any]:
    """The log line of one cycle (``docs/run-format.md``); also for loops other than :func:`run` (``arcnav.ros``)."""
    last = state.last
    dev = last.get("deviation")
    rec: dict[str, Any] = {
        "type": "cycle", "cycle": int(obs.cycle),
        "command": {"a3_deg": float(cmd_control[0]), "k1": float(cmd_control[1]), "direction": cmd_control[2]},
        "completed": bool(obs.completed), "fraction": float(obs.fraction), "t_s": float(obs.t_s),
        "estimate": _f(state.estimate.pose), "estimate_sigma": _f(state.estimate.sigma),
        "observed_pose": _f(obs.pose), "true_pose": _f(obs.true_pose),
        "contacts": [{"point_body_m": _f(c.point_body_m), "force_n": float(c.force_n), "phase": float(c.phase),
                      "side": c.side, "pose_at_contact": _f(c.pose_at_contact)} for c in obs.contacts],
        "contacts_world": _f(last.get("contacts_world", [])),
        "known_contacts_world": _f(last.get("known_contacts_world", [])),
        "deviation": None if dev is None else {"xy_m": float(dev[0]), "theta_rad": float(dev[1])},
        "replanned": last.get("replan") is not None, "replan_reason": last.get("replan"),
        "planning_time_s": _f(last.get("planning_time_s")),
        "next_command": None if state.last_command is None or state.status != "running"
        else _f(list(state.last_command.control[:2])) + [state.last_command.direction],
        "backoff": bool(last.get("backoff", False)), "corrected": bool(last.get("corrected", False)),
        "step_time_s": float(step_s), "status": state.status,
    }
    if last.get("replan") is not None and state.status == "running" and state.plans:
        p = state.plans[-1][2]
        rec["new_plan"] = {"cycles": int(p.cycles), "planning_time_s": float(p.planning_time_s),
                           "controls": [[float(s.a3_deg), float(s.k1), s.direction] for s in p.steps]}
    if obs.faults:
        rec["faults"] = [str(f) for f in obs.faults]
        rec["fault_details"] = [f.as_dict() for f in obs.faults]
    return rec


class _Log:
    """The run log: a :class:`~arcnav.textio.LineLog` (whole lines, fsynced) or any text stream."""

    def __init__(self, out: LineLog | IO[str] | Any | None) -> None:
        self.out = out

    def write(self, rec: Mapping[str, Any]) -> None:
        if self.out is None:
            return
        line = json.dumps(rec, allow_nan=False)
        if hasattr(self.out, "write_line"):   # a LineLog, or a sink that publishes too (arcnav.ros)
            self.out.write_line(line)
        else:
            self.out.write(line + "\n")
            self.out.flush()

    @property
    def broken(self) -> bool:
        return hasattr(self.out, "write_line") and getattr(self.out, "broken", None) is not None


def _shutdown_record(report: ShutdownReport | None) -> dict[str, Any] | None:
    if report is None:
        return None
    return {"torque_off_confirmed": int(report.confirmed_off), "may_be_powered": list(report.may_be_powered),
            "notes": list(report.notes)}


def _shutdown_text(report: ShutdownReport | None) -> str:
    if report is None:   # released without a report (nothing to confirm)
        return "robot stopped and released"
    if report.may_be_powered:
        return f"robot stopped, but servo(s) {', '.join(report.may_be_powered)} may still be powered"
    if not report.confirmed_off:   # a robot without servos of its own to confirm (a driver node, a simulator)
        return "robot stopped and released"
    return f"robot stopped, torque off on all {report.confirmed_off} servos"


def final_record(state: ExecState, status: str, reason: str, cycles: int, contacts: int,
                 true_pose: PoseLike | None, robot: Any, faults: Sequence[Fault] = (),
                 shutdown: ShutdownReport | None = None) -> dict[str, Any]:
    """The log's last line (``docs/run-format.md``); also for loops other than :func:`run` (``arcnav.ros``)."""
    q = state.query
    rec: dict[str, Any] = {
        "type": "final", "status": status, "reason": reason, "cycles": int(cycles), "replans": int(state.replans),
        "contacts": int(contacts), "contact_points": _f(list(state.contacts)),
        "final_estimate": _f(state.estimate.pose),
        "final_error": final_error(state.estimate.pose, q.goal),
        "true_pose": _f(true_pose), "true_error": final_error(true_pose, q.goal),
        "true_reached": None if true_pose is None else q.region.contains(true_pose, slack=CHECK_SLACK),
        "counters": dict(state.counters),
    }
    if hasattr(robot, "collisions"):
        rec["collisions"] = int(robot.collisions)
    uniq = list(dict.fromkeys(faults))
    rec["faults"] = [str(f) for f in uniq]
    rec["fault_details"] = [f.as_dict() for f in uniq]
    rec["shutdown"] = _shutdown_record(shutdown)
    if true_pose is not None:   # a simulator knows the truth: success is the truth's
        rec["success"] = bool(status in ("reached", "finished") and rec["true_reached"] and rec.get("collisions", 0) == 0)
    else:
        rec["success"] = status == "reached"
    return rec


def write_unplanned_run(log_file: LineLog | IO[str] | None, query: Query, env: ExecEnv, options: ExecutorOptions,
                        reason: str, status: str = "failed", header_extra: Mapping[str, Any] | None = None) -> None:
    """The log of a run that ended before its first plan: a header with ``"plan": null`` and a final line."""
    out = _Log(log_file)
    out.write(header_record(None, env, options, header_extra, query=query))
    out.write({"type": "final", "status": status, "reason": " ".join(str(reason).split()), "cycles": 0, "replans": 0,
               "contacts": 0, "contact_points": [], "final_estimate": _f(query.start), "final_error": final_error(query.start, query.goal),
               "true_pose": None, "true_error": None, "true_reached": None, "counters": {}, "faults": [],
               "fault_details": [], "shutdown": None, "success": False})


class RunStopped(Exception):  # noqa: N818  (a stop, not an error)
    """Raised by a hook of :func:`run` to end the run with ``status`` and ``reason`` (a stop request: a lost
    pose source, an operator, a node shutting down). The runner stops and releases the robot, writes the
    final line and returns; it does not re-raise."""

    def __init__(self, reason: str, status: str = "failed") -> None:
        self.reason = " ".join(str(reason).split())
        self.status = status
        super().__init__(self.reason)


def run(robot: Robot | None, state: ExecState, env: ExecEnv, options: ExecutorOptions | None = None,
        on_cycle: Callable[[Mapping[str, Any], ExecState], None] | None = None,
        log_file: LineLog | IO[str] | Any | None = None, header_extra: Mapping[str, Any] | None = None,
        hold_signals: Callable[[], AbstractContextManager[Any]] | None = None,
        check_signals: Callable[[], None] | None = None,
        open_robot: Callable[[], Robot] | None = None,
        on_observation: Callable[[ExecState, Observation], ExecState] | None = None) -> RunResult:
    """Run the closed loop to its end (module doc): the one run loop of the CLI, ``eval`` and the ROS executor.

    Parameters
    ----------
    robot : Robot, optional
        Runs the cycles; stopped and closed at the end whatever happens. ``None`` with ``open_robot``.
    state : ExecState
        From :func:`arcnav.execution.step.start`.
    env : ExecEnv
    options : ExecutorOptions
    on_cycle : callable(record, state), optional
        Called after every cycle with its log record (progress display, Rerun, ROS topics).
    log_file : LineLog or text stream, optional
        Receives the ``arcnav.run`` JSON lines (flushed per line); anything with ``write_line(text)``
        (and a ``broken`` attribute) will do, such as a sink that also publishes each line.
    hold_signals : callable returning a context manager, optional
        Entered around the shutdown (the CLI's ``SignalGuard.holding``).
    check_signals : callable, optional
        Called before every cycle and after the last (the CLI's ``SignalGuard.recheck``, the ROS node's
        stop request): raises for a signal whose first raise was swallowed by code on its way, so a
        Ctrl-C always ends the run, or :class:`RunStopped` for a requested stop.
    open_robot : callable, optional
        Opens the robot after the header line is written (a robot that cannot be prepared, an
        :class:`~arcnav.errors.InputError`, ends the run as an ``error`` with the reason in the log).
    on_observation : callable(state, observation) -> state, optional
        Called with each cycle's observation before the executor's step (the ROS node takes a new
        goal here).
    """
    from arcnav.errors import InputError  # noqa: PLC0415

    if (robot is None) == (open_robot is None):
        raise TypeError("run() takes a robot or open_robot, not both")
    opts = options or ExecutorOptions()
    out = _Log(log_file)
    records: list[Mapping[str, Any]] = []
    faults: list[Fault] = []
    true_pose = None
    cycles = 0
    contacts = 0
    status, reason = "error", "not started"
    stopped = False   # ended by a stop request (RunStopped): the final line says how the robot was left
    try:
        out.write(header_record(state, env, opts, header_extra))
        if open_robot is not None:
            try:
                robot = open_robot()
            except InputError as exc:
                raise RunStopped(f"the robot could not be prepared: {exc.one_line()}", "error") from None
        assert robot is not None
        state, cmd = step(state, None, env, opts)
        while cmd is not None:
            if check_signals is not None:
                check_signals()
            obs = robot.execute(cmd)
            cycles += 1
            contacts += len(obs.contacts)
            faults.extend(obs.faults)
            if obs.true_pose is not None:
                true_pose = obs.true_pose
            if on_observation is not None:
                state = on_observation(state, obs)
            t0 = time.perf_counter()
            state, nxt = step(state, obs, env, opts)
            dt = time.perf_counter() - t0
            rec = cycle_record(cmd.control, obs, state, dt)
            out.write(rec)
            records.append(rec)
            if on_cycle is not None:
                on_cycle(rec, state)
            cmd = nxt
        if check_signals is not None:   # one swallowed in the last cycle: interrupted, as it would have been
            check_signals()
        status, reason = state.status, state.reason
    except RunStopped as exc:
        status, reason, stopped = exc.status, exc.reason, True
    except KeyboardInterrupt as exc:
        status, reason = "interrupted", f"interrupted ({getattr(exc, 'signal_name', 'SIGINT')})"
        raise
    except OutputError as exc:
        status, reason = "error", f"the run log cannot be written ({exc.one_line()})"
        raise
    except BaseException as exc:
        status, reason = "error", f"{type(exc).__name__}: {exc}"
        raise
    finally:
        with hold_signals() if hold_signals is not None else contextlib.nullcontext():
            report: ShutdownReport | None = None
            if robot is not None:
                try:
                    robot.stop()
                except Exception as exc:  # noqa: BLE001  (the shutdown goes on: torque off matters more)
                    log.warning("stopping the robot failed: %s", exc)
                try:
                    report = robot.close()
                except Exception as exc:  # noqa: BLE001
                    log.warning("releasing the robot failed: %s", exc)
                    report = ShutdownReport(may_be_powered=("all (release failed)",), notes=(str(exc),))
                if stopped or status in ("interrupted", "error") or (report is not None and not report.ok):
                    reason = f"{reason}; {_shutdown_text(report)}"
            final = final_record(state, status, reason, cycles, contacts, true_pose, robot, faults, report)
            pending = sys.exc_info()[1]
            if pending is not None and not isinstance(pending, RunStopped):
                # the CLI reports the outcome of the shutdown with the exception
                with contextlib.suppress(AttributeError, TypeError):
                    setattr(pending, "run_final", final)  # noqa: B010  (any exception type, maybe read-only)
            if not out.broken:
                try:
                    out.write(final)
                except OutputError as exc:
                    log.warning("could not write the run log's final line: %s", exc.one_line())
    return RunResult(state=state, records=tuple(records), final=final)
