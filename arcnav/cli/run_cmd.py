"""``arcnav run MAP``: plan, then execute the plan in closed loop on a simulated or a real robot.

``arcnav run MAP [--start X,Y,DEG] [--goal X,Y,DEG] [--goal-tol XY_M,DEG] [--library FILE]
[--resolution M] [--planner NAME] [--time-limit S] [--robot sim|dynamixel|mujoco] [--world TRUE_MAP]
[--seed N] [--noise K] [--turn-scale F] [--drift M] [--tracker/--no-tracker] [--correction/--no-correction]
[--open-loop] [--max-cycles N] [--log RUN.jsonl] [--rrd RUN.rrd] [--json FINAL_PLAN.json]
[--port DEV --servo-map FILE [--tracker-port N]] [--terrain NAME] [--friction MU] [--physics FILE]``

``--robot mujoco`` runs the same ``DynamixelRobot`` on the MuJoCo plant (:mod:`arcnav.sim`): the
library's robot with its physics file, the true world's obstacles as geoms, ``--terrain`` /
``--friction``, the overhead-tracker stand-in (``--no-tracker``: dead reckoning) and, with
``--servo-map``, a servo map of the robot's software other than the plant's true wiring.

Exit codes: 0 the goal was reached (on the simulated robot: its *true* pose, with
no body collision); 1 not reached (planner failure, cycle limit, a hardware fault
that stopped the robot, or in simulation a true pose outside the tolerance or a
body collision with the true world; the reason on stderr); 2 bad input or an
output that cannot be written (one line naming the file or flag); 130 / 143
interrupted by SIGINT / SIGTERM (the robot is stopped and released, and the
log's final line says so).

Safety (see :mod:`arcnav.signals`): SIGINT and SIGTERM lead to the
same shutdown, never inside a bus transaction; further signals are held until
it has ended. Outputs are checked for writability before anything moves, the
run log is opened before the first plan and keeps whole lines only, and the
other outputs are written atomically.
"""
from __future__ import annotations

import json
import math
import sys
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import typer

from arcnav.cli.args import check_number, check_outputs, check_plan_flags
from arcnav.cli.common import GOAL_TOL_HELP, check_planner, library_flag, resolve_query, spinner
from arcnav.cli.knobs import option, options_from_flags
from arcnav.errors import InputError, NoSolutionError
from arcnav.execution.options import ExecutorOptions
from arcnav.planning.options import PlannerOptions
from arcnav.robot.registry import RobotOptions, RobotSpec, robot_names, robot_spec, robot_specs, simulated_robot_names


def register(app: typer.Typer) -> None:
    """Add ``run`` to ``app``."""

    @app.command("run")
    def run_command(
        map_path: str = typer.Argument(..., metavar="MAP", help="Planning map (any supported format)."),
        start: str | None = typer.Option(None, "--start", metavar="X,Y,DEG", help="Start pose; default: the map's scenario."),
        goal: str | None = typer.Option(None, "--goal", metavar="X,Y,DEG", help="Goal pose; default: the map's scenario."),
        goal_tol: str | None = typer.Option(None, "--goal-tol", metavar="XY_M,DEG", help=GOAL_TOL_HELP),
        library: Path | None = typer.Option(None, "--library", metavar="FILE", help="Primitive library (default: shipped)."),
        resolution: float | None = typer.Option(None, "--resolution", metavar="M_PER_CELL", help="Metres per cell."),
        planner: str = typer.Option("lattice", "--planner", metavar="NAME", help="Planner (as in 'arcnav plan')."),
        time_limit: float = option(PlannerOptions, "time_limit_s"),
        clearance: float = option(PlannerOptions, "clearance_m"),
        robot: str = typer.Option(robot_names()[0], "--robot", metavar="|".join(robot_names()),
                                  help="The robot to run: " + "; ".join(f"{s.name}: {s.summary}" for s in robot_specs()) + "."),
        world: str | None = typer.Option(None, "--world", metavar="TRUE_MAP", help="The simulated robot's true world (default: MAP)."),
        seed: int = typer.Option(0, "--seed", metavar="N", help="Seed of the simulation's noise (0 .. 2^63-1)."),
        noise: float | None = typer.Option(None, "--noise", metavar="K",
                                           help="sim: per-cycle noise, K x the library's sigma [default 1]."),
        turn_scale: float | None = typer.Option(None, "--turn-scale", metavar="F",
                                                help="sim: the robot turns F x what the library says [default 1]."),
        drift: float | None = typer.Option(None, "--drift", metavar="M", help="sim: lateral drift per cycle (m) [default 0]."),
        tracker: bool = typer.Option(True, "--tracker/--no-tracker", help="Observe the pose each cycle (else dead reckoning)."),
        correction: bool = option(ExecutorOptions, "correction"),
        open_loop: bool = option(ExecutorOptions, "open_loop"),
        max_cycles: int = option(ExecutorOptions, "max_cycles"),
        log_path: Path | None = typer.Option(None, "--log", metavar="RUN.jsonl", help="Write the arcnav.run log here."),
        rrd: Path | None = typer.Option(None, "--rrd", metavar="RUN.rrd", help="Write a Rerun recording of the run."),
        json_out: Path | None = typer.Option(None, "--json", metavar="FINAL_PLAN.json", help="Write the last plan (arcnav.plan v1)."),
        port: str | None = typer.Option(None, "--port", metavar="DEV", help="Serial port of the Dynamixel bus."),
        servo_map: Path | None = typer.Option(None, "--servo-map", metavar="FILE",
                                              help="Servo map file (dynamixel; mujoco: the software's, default the plant's wiring)."),
        tracker_port: int | None = typer.Option(None, "--tracker-port", metavar="N",
                                                help="dynamixel: UDP port of an external pose tracker (else dead reckoning)."),
        terrain: str | None = typer.Option(None, "--terrain", metavar="NAME", help="mujoco: terrain preset of the physics file."),
        no_cache: bool = typer.Option(False, "--no-cache",
                                      help="Do not read or write the preparation cache (swept footprints and tables)."),
        friction: float | None = typer.Option(None, "--friction", metavar="MU", help="mujoco: override the terrain's friction."),
        physics: Path | None = typer.Option(None, "--physics", metavar="FILE",
                                            help="mujoco: physics file (default robots/<robot>.physics.yaml)."),
    ) -> None:
        """Plan on MAP and run the plan in closed loop (antenna contacts, replanning, A3 correction)."""
        # everything the run needs is imported before the signal guard is installed: a signal that lands
        # inside an import would leave a half-initialised module behind for the shutdown to trip over
        import platformdirs  # noqa: F401, PLC0415  (the disk cache's directory)

        import arcnav.execution.runner  # noqa: F401, PLC0415
        import arcnav.execution.step  # noqa: F401, PLC0415
        import arcnav.maps  # noqa: F401, PLC0415
        import arcnav.planning.planner  # noqa: F401, PLC0415
        import arcnav.planning.prep  # noqa: F401, PLC0415
        import arcnav.planning.service  # noqa: F401, PLC0415
        from arcnav.signals import Interrupted, SignalGuard  # noqa: PLC0415
        from arcnav.textio import LineLog  # noqa: PLC0415

        spec = robot_spec(robot)   # an unknown robot is bad input (exit 2) before anything is read
        spec.import_modules()
        if rrd is not None:
            import arcnav.viz.run_rerun  # noqa: F401, PLC0415

        # -- flags, checked before anything is read or moves ------------------------------------
        popts = options_from_flags(PlannerOptions, time_limit_s=time_limit, clearance_m=clearance)
        eopts = options_from_flags(ExecutorOptions, correction=correction, max_cycles=max_cycles, open_loop=open_loop)
        check_plan_flags(resolution=resolution, seed=seed)
        if noise is not None:
            check_number("--noise", noise, nonnegative=True)
        if turn_scale is not None:
            check_number("--turn-scale", turn_scale, positive=True)
        if drift is not None:
            check_number("--drift", drift)
        if tracker_port is not None and not 1 <= tracker_port <= 65535:
            raise InputError("--tracker-port", f"must be a UDP port in 1..65535, got {tracker_port}")
        if not spec.simulated and world is not None:
            sims = " or ".join(simulated_robot_names())
            raise InputError("--world", f"a true world is for the simulated robots only (--robot {sims})")
        if friction is not None:
            check_number("--friction", friction, positive=True)
        ropts = RobotOptions(seed=seed, tracker=tracker, noise=noise, turn_scale=turn_scale, drift_m=drift,
                             terrain=terrain, friction=friction, physics=physics, servo_map=servo_map, port=port,
                             tracker_port=tracker_port, record_rate_hz=10.0 if rrd is not None
                             else None)
        spec.check(ropts)
        check_outputs((("--log", log_path), ("--rrd", rrd), ("--json", json_out)))

        with SignalGuard() as guard:
            log_fh = LineLog.open(log_path, f"--log {log_path}") if log_path is not None else None
            try:
                code = _run(map_path, start, goal, goal_tol, library, resolution, planner, popts, eopts, spec, ropts,
                            world, log_path, log_fh, rrd, json_out, guard, no_cache=no_cache)
            except KeyboardInterrupt as exc:   # Interrupted (SIGINT / SIGTERM via the guard) or a bare Ctrl-C
                name = exc.signal_name if isinstance(exc, Interrupted) else "SIGINT"
                final = getattr(exc, "run_final", None)
                what = final["reason"] if final else f"interrupted ({name})"
                if log_fh is not None and log_fh.lines == 0:   # interrupted before anything was logged
                    _early_log(log_fh, map_path, library, planner, spec.header(world, map_path, ropts),
                               "interrupted", f"interrupted ({name}) before the run started", guard)
                where = f"; {log_path} ends with the 'interrupted' line" if log_fh is not None else ""
                print(f"arcnav: run: {what}{where}", file=sys.stderr, flush=True)
                raise typer.Exit(exc.exit_code if isinstance(exc, Interrupted) else 130) from None
            finally:
                if log_fh is not None:
                    log_fh.close()
            if guard.exit_code is not None:   # a signal arrived during the shutdown: it was held, not lost
                raise typer.Exit(guard.exit_code)
        if code:
            raise typer.Exit(code)


def _run(map_path: str, start: str | None, goal: str | None, goal_tol: str | None, library: Path | None,
         resolution: float | None, planner: str, popts: PlannerOptions, opts: ExecutorOptions, spec: RobotSpec,
         ropts: RobotOptions, world: str | None, log_path: Path | None, log_fh: Any, rrd: Path | None,
         json_out: Path | None, guard: Any, no_cache: bool = False) -> int:
    """The run after the flags are checked and the log is open; returns the exit code (0 or 1)."""
    from rich.console import Console  # noqa: PLC0415

    from arcnav.cache import DiskCache  # noqa: PLC0415
    from arcnav.execution.runner import run, write_unplanned_run  # noqa: PLC0415
    from arcnav.execution.step import ExecEnv  # noqa: PLC0415
    from arcnav.execution.step import start as exec_start  # noqa: PLC0415
    from arcnav.goal_tolerance import tolerance_text  # noqa: PLC0415
    from arcnav.maps import load_map, validate_pose  # noqa: PLC0415
    from arcnav.planning.plan import backward_note, plan_to_dict  # noqa: PLC0415
    from arcnav.signals import Interrupted  # noqa: PLC0415
    from arcnav.textio import atomic_output, atomic_write_text  # noqa: PLC0415

    header = spec.header(world, map_path, ropts)
    query = None
    env = None

    def unplanned(status: str, reason: str) -> None:
        """Leave a log that says why the run ended before it started (never raises over the original error)."""
        if log_fh is None or query is None or env is None:
            return
        try:
            with guard.holding():
                write_unplanned_run(log_fh, query, env, opts, reason, status=status, header_extra=header)
        except InputError:
            pass

    try:
        check_planner(planner)
        m = load_map(map_path, resolution_m=resolution)
        q = resolve_query(m, map_path, start, goal, goal_tol)
        s = q.start
        lib, lib_name = library_flag(library)
        true_map = m
        if spec.simulated and world is not None:
            true_map = load_map(world, resolution_m=resolution)
            validate_pose(true_map, s, "start", source=world)
        env = ExecEnv(m, lib, popts, planner, map_name=map_path, library_name=lib_name,
                      disk_cache=DiskCache.default(enabled=not no_cache))
        query = q
    except InputError as exc:
        if log_fh is not None:   # the log says what happened, even for bad input
            _early_log(log_fh, map_path, library, planner, header, "error", f"bad input: {exc.one_line()}", guard)
        raise
    console = Console(stderr=True, soft_wrap=True)   # a cycle's line is one line, whatever the width (or no terminal)
    try:
        with spinner("planning ..."):
            ctx = env.context(())
            plan = env.plan(ctx, query)
    except NoSolutionError as exc:
        unplanned("failed", f"no plan: {exc.reason}")
        raise
    except Interrupted as exc:
        unplanned("interrupted", f"interrupted ({exc.signal_name}) while planning")
        raise
    except InputError as exc:
        unplanned("error", exc.one_line())
        raise
    state = exec_start(plan, opts)
    try:
        bot = spec.open(lib, true_map, s, ropts, transaction_guard=guard.critical)
    except Interrupted as exc:
        unplanned("interrupted", f"interrupted ({exc.signal_name}) while preparing the robot; robot released")
        raise
    except InputError as exc:
        unplanned("error", f"the robot could not be prepared: {exc.one_line()}")
        raise
    st = plan.stats
    typer.echo(f"initial plan: {plan.cycles} cycles, travelled {float(st.get('travelled_m', math.nan)):.2f} m in "
               f"{float(st.get('duration_s', math.nan)):.0f} s (body path {plan.length_m:.2f} m), goal tolerance "
               f"{tolerance_text(plan.goal_tol_xy_m, plan.goal_tol_theta_rad)}, planned in {plan.planning_time_s:.3f} s")
    note = backward_note(plan.cycles, plan.backward_cycles)
    if note:
        typer.echo(f"note: {note}")

    def on_cycle(rec: Mapping[str, Any], st: Any) -> None:
        est = rec["estimate"]
        msg = (f"cycle {rec['cycle']:4d}  a3 {rec['command']['a3_deg']:+6.2f} {rec['command']['direction'][:3]}  "
               f"est ({est[0]:6.2f}, {est[1]:6.2f}, {math.degrees(est[2]):6.1f} deg)")
        if rec["contacts"]:
            msg += f"  CONTACT x{len(rec['contacts'])}"
        if rec["replanned"]:
            msg += f"  replanned ({rec['replan_reason']})"
        if rec.get("faults"):
            msg += f"  FAULT x{len(rec['faults'])}"
        left = max(0, int(st.plan.cycles) - int(st.index))   # of the current plan: the ETA if nothing changes
        if st.status == "running":
            eta = int(round(left * float(lib.period_s)))
            msg += f"  {left} to go (~{eta // 60}:{eta % 60:02d})"
        console.print(msg, highlight=False, markup=False)

    result = run(bot, state, env, opts, on_cycle=on_cycle, log_file=log_fh, header_extra=header,
                 hold_signals=guard.holding, check_signals=guard.recheck)
    fin = result.final
    shut = fin.get("shutdown") or {}
    if shut.get("may_be_powered"):
        print(f"arcnav: warning: torque off not confirmed: servo(s) {', '.join(shut['may_be_powered'])} may still be "
              f"powered: switch the robot's power off", file=sys.stderr, flush=True)
    if json_out is not None:
        atomic_write_text(json_out, json.dumps(plan_to_dict(result.state.plan), indent=1) + "\n", f"--json {json_out}")
    if rrd is not None:
        from arcnav.viz.run_rerun import log_run_recording  # noqa: PLC0415

        extra = None
        if getattr(bot, "recorder", None) is not None:   # a robot that recorded its body (the physics plant)
            from arcnav.viz.physics_rerun import log_physics_body  # noqa: PLC0415

            frames = bot.recorder.frames()
            model = lib.robot_model
            extra = lambda rec: log_physics_body(rec, frames, float(model.segment_length_m),  # noqa: E731
                                                 float(model.segment_width_m))
        with atomic_output(rrd, f"--rrd {rrd}") as tmp:
            log_run_recording(tmp, m, lib, result, true_map=true_map if true_map is not m else None,
                              contact_radius_m=opts.contact_radius_m, extra=extra)
    _summary(fin, spec)
    if fin.get("success"):
        return 0
    print(f"arcnav: run: goal not reached: {_why(fin)}", file=sys.stderr, flush=True)
    return 1


def _early_log(log_fh: Any, map_path: str, library: Path | None, planner: str, header: dict, status: str,
               reason: str, guard: Any) -> None:
    """A header (what is known) and a final line for a run that ended before its query was known."""
    from arcnav.execution.runner import RUN_FORMAT, RUN_VERSION  # noqa: PLC0415

    head = {"format": RUN_FORMAT, "version": RUN_VERSION, "type": "header", "map": map_path,
            "library": None if library is None else str(library), "planner": planner, "start": None, "goal": None,
            "goal_tolerance": None, "options": None, "plan": None, **header}
    final = {"type": "final", "status": status, "reason": reason, "cycles": 0, "replans": 0,
             "contacts": 0, "contact_points": [], "final_estimate": None, "final_error": None, "true_pose": None,
             "true_error": None, "true_reached": None, "counters": {}, "faults": [], "fault_details": [],
             "shutdown": None, "success": False}
    try:
        with guard.holding():
            log_fh.write_line(json.dumps(head))
            log_fh.write_line(json.dumps(final))
    except InputError:
        pass


def _why(fin: Mapping[str, Any]) -> str:
    """Why a run that did not succeed failed, in one line."""
    parts = []
    status = fin["status"]
    te = fin.get("true_error")
    if status == "reached" and fin.get("true_reached") is False and te:
        parts.append(f"the estimate reached the goal but the true pose is {te['xy_m']:.2f} m, "
                     f"{math.degrees(te['theta_rad']):.1f} deg from it")
    elif status == "finished":
        if fin.get("true_reached") is False:
            parts.append("open loop: the true pose is not within the goal tolerance")
    elif status != "reached":
        parts.append(fin["reason"])
    if int(fin.get("collisions", 0) or 0) > 0:
        parts.append(f"the body collided with the true world at {fin['collisions']} sampled poses")
    return "; ".join(parts) or fin["reason"]


def _summary(fin: Mapping[str, Any], spec: RobotSpec) -> None:
    err = fin.get("final_error") or {}
    lines = [f"status: {fin['status']} ({fin['reason']})",
             f"cycles: {fin['cycles']}, replans: {fin['replans']}, contacts: {fin['contacts']}"]
    if err:
        lines.append(f"final error (estimate): {err['xy_m']:.3f} m, {math.degrees(err['theta_rad']):.1f} deg")
    if fin.get("true_error"):
        te = fin["true_error"]
        lines.append(f"final error (true pose): {te['xy_m']:.3f} m, {math.degrees(te['theta_rad']):.1f} deg")
    if spec.contact_text:
        lines.append(spec.contact_text.format(n=fin.get("collisions", 0)))
    if fin.get("faults"):
        lines.append(f"faults: {len(fin['faults'])}: " + "; ".join(fin["faults"][:5])
                     + (" ..." if len(fin["faults"]) > 5 else ""))
    typer.echo("\n".join(lines))
