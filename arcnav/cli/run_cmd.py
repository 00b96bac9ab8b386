"""``arcnav run MAP``: plan, then execute the plan in closed loop on a simulated or a real robot.

``arcnav run MAP [--start X,Y,DEG] [--goal X,Y,DEG] [--goal-tol XY_M,DEG] [--library FILE]
[--resolution M] [--planner NAME] [--time-limit S] [--robot sim|dynamixel] [--world TRUE_MAP]
[--seed N] [--noise K] [--turn-scale F] [--drift M] [--tracker/--no-tracker] [--no-correction]
[--open-loop] [--max-cycles N] [--log RUN.jsonl] [--rrd RUN.rrd] [--json FINAL_PLAN.json]
[--port DEV --servo-map FILE [--tracker-port N]]``

Exit codes: 0 the goal was reached; 1 not reached (planner failure, cycle
limit, or -- in simulation -- a body collision with the true world; the
reason on stderr); 2 bad input (one line naming the file or flag); 130
interrupted (the robot is stopped and the log's final line says so).
"""
from __future__ import annotations

import json
import math
import sys
from pathlib import Path
from typing import Any

import typer

from arcnav.cli.plan_cmd import _library, _pair, _spinner, _triple
from arcnav.errors import InputError

ROBOTS = ("sim", "dynamixel")


def _open_out(path: Path | None, flag: str) -> None:
    if path is not None and not Path(path).parent.exists():
        raise InputError(flag, f"{path}: directory {Path(path).parent} does not exist")


def _dynamixel(port: str | None, servo_map: Path | None, lib: Any, start: Any, tracker_port: int | None) -> Any:
    if port is None or servo_map is None:
        raise InputError("--robot", "dynamixel needs --port DEV and --servo-map FILE")
    try:
        from arcnav.robot.hardware import DynamixelRobot  # noqa: PLC0415
    except ImportError as exc:
        raise InputError("--robot", f"dynamixel: the hardware layer arcnav.robot.hardware is not available ({exc})") from None
    source = f"udp:{tracker_port}" if tracker_port is not None else "dead-reckoning"
    return DynamixelRobot.open(port, servo_map, lib, pose_source=source, start_pose=tuple(start))


def register(app: typer.Typer) -> None:
    """Add ``run`` to ``app``."""

    @app.command("run")
    def run_command(
        map_path: str = typer.Argument(..., metavar="MAP", help="Planning map (any supported format)."),
        start: str | None = typer.Option(None, "--start", metavar="X,Y,DEG", help="Start pose; default: the map's scenario."),
        goal: str | None = typer.Option(None, "--goal", metavar="X,Y,DEG", help="Goal pose; default: the map's scenario."),
        goal_tol: str | None = typer.Option(None, "--goal-tol", metavar="XY_M,DEG", help="Goal tolerance (m, deg)."),
        library: Path | None = typer.Option(None, "--library", metavar="FILE", help="Primitive library (default: shipped)."),
        resolution: float | None = typer.Option(None, "--resolution", metavar="M_PER_CELL", help="Metres per cell."),
        planner: str = typer.Option("lattice", "--planner", metavar="NAME", help="Planner (as in 'arcnav plan')."),
        time_limit: float = typer.Option(5.0, "--time-limit", metavar="S", help="Planning time limit per (re)plan (s)."),
        robot: str = typer.Option("sim", "--robot", metavar="sim|dynamixel", help="The robot to run."),
        world: str | None = typer.Option(None, "--world", metavar="TRUE_MAP", help="The simulated robot's true world (default: MAP)."),
        seed: int = typer.Option(0, "--seed", metavar="N", help="Seed of the simulation's noise."),
        noise: float = typer.Option(1.0, "--noise", metavar="K", help="Per-cycle noise: K x the library's sigma (sim)."),
        turn_scale: float = typer.Option(1.0, "--turn-scale", metavar="F", help="The sim robot turns F x what the library says."),
        drift: float = typer.Option(0.0, "--drift", metavar="M", help="Lateral drift per cycle of the sim robot (m)."),
        tracker: bool = typer.Option(True, "--tracker/--no-tracker", help="Observe the pose each cycle (else dead reckoning)."),
        no_correction: bool = typer.Option(False, "--no-correction", help="Run the planned A3 (no per-cycle correction)."),
        open_loop: bool = typer.Option(False, "--open-loop", help="Replay the plan's controls, ignoring every observation."),
        max_cycles: int = typer.Option(400, "--max-cycles", metavar="N", help="Give up after N cycles."),
        log_path: Path | None = typer.Option(None, "--log", metavar="RUN.jsonl", help="Write the arcnav.run log here."),
        rrd: Path | None = typer.Option(None, "--rrd", metavar="RUN.rrd", help="Write a Rerun recording of the run."),
        json_out: Path | None = typer.Option(None, "--json", metavar="FINAL_PLAN.json", help="Write the last plan (arcnav.plan v1)."),
        port: str | None = typer.Option(None, "--port", metavar="DEV", help="Serial port of the Dynamixel bus."),
        servo_map: Path | None = typer.Option(None, "--servo-map", metavar="FILE", help="Servo map file (dynamixel)."),
        tracker_port: int | None = typer.Option(None, "--tracker-port", metavar="N",
                                                   help="dynamixel: UDP port of an external pose tracker (else dead reckoning)."),
    ) -> None:
        """Plan on MAP and run the plan in closed loop (antenna contacts, replanning, A3 correction)."""
        import numpy as np  # noqa: PLC0415
        from rich.console import Console  # noqa: PLC0415

        from arcnav.execution.runner import run  # noqa: PLC0415
        from arcnav.execution.step import ExecEnv, ExecutorOptions  # noqa: PLC0415
        from arcnav.execution.step import start as exec_start
        from arcnav.maps import load_map, validate_pose, validate_scenario  # noqa: PLC0415
        from arcnav.planning.plan import plan_to_dict  # noqa: PLC0415
        from arcnav.planning.planner import PLANNERS, plan_query  # noqa: PLC0415
        from arcnav.planning.problem import PlannerOptions, Query  # noqa: PLC0415

        if robot not in ROBOTS:
            raise InputError("--robot", f"unknown robot {robot!r} (choose from {', '.join(ROBOTS)})")
        if planner not in PLANNERS:
            raise InputError("--planner", f"unknown planner {planner!r} (choose from {', '.join(PLANNERS)})")
        if max_cycles < 1:
            raise InputError("--max-cycles", f"must be at least 1, got {max_cycles}")
        if noise < 0:
            raise InputError("--noise", f"must be non-negative, got {noise}")
        if not (turn_scale > 0 and math.isfinite(turn_scale)):
            raise InputError("--turn-scale", f"must be positive, got {turn_scale}")
        if not math.isfinite(drift):
            raise InputError("--drift", f"must be finite, got {drift}")
        if robot != "sim" and world is not None:
            raise InputError("--world", "a true world is for the simulated robot only (--robot sim)")
        for f, pth in (("--log", log_path), ("--rrd", rrd), ("--json", json_out)):
            _open_out(pth, f)
        m = load_map(map_path, resolution_m=resolution)
        sc = m.scenario
        if (start is None or goal is None) and sc is None:
            raise InputError(map_path, "has no scenario: give --start X,Y,DEG and --goal X,Y,DEG")
        s = _triple(start, "--start") if start is not None else tuple(sc.start)
        g = _triple(goal, "--goal") if goal is not None else tuple(sc.goal)
        if goal_tol is not None:
            tol_xy, tol_th = _pair(goal_tol, "--goal-tol")
        elif sc is not None and goal is None:
            tol_xy, tol_th = sc.goal_tol_xy_m, sc.goal_tol_theta_rad
        else:
            tol_xy, tol_th = 0.25, math.pi
        validate_scenario(m, s, g, source=map_path)
        lib, lib_name = _library(library)
        true_map = m
        if robot == "sim" and world is not None:
            true_map = load_map(world, resolution_m=resolution)
            validate_pose(true_map, s, "start", source=world)
        popts = PlannerOptions(time_limit_s=time_limit)
        env = ExecEnv(m, lib, popts, planner, map_name=map_path, library_name=lib_name)
        console = Console(stderr=True)
        with _spinner("planning ..."):
            ctx = env.context(())
            plan = plan_query(ctx, Query(s, g, tol_xy, min(tol_th, math.pi)), planner, map_name=map_path)
        opts = ExecutorOptions(correction=not no_correction, max_cycles=max_cycles, open_loop=open_loop)
        state = exec_start(plan, opts)
        if robot == "sim":
            from arcnav.robot.simulated import SimulatedRobot  # noqa: PLC0415

            bot = SimulatedRobot(true_map, lib, np.random.default_rng(seed), s, noise=noise, turn_scale=turn_scale,
                                 drift_m_per_cycle=drift, tracker=tracker)
        else:
            bot = _dynamixel(port, servo_map, lib, s, tracker_port)
        typer.echo(f"initial plan: {plan.cycles} cycles, {plan.length_m:.2f} m, planned in {plan.planning_time_s:.3f} s")

        def on_cycle(rec: dict, st: Any) -> None:
            est = rec["estimate"]
            msg = (f"cycle {rec['cycle']:4d}  a3 {rec['command']['a3_deg']:+6.2f} {rec['command']['direction'][:3]}  "
                   f"est ({est[0]:6.2f}, {est[1]:6.2f}, {math.degrees(est[2]):6.1f} deg)")
            if rec["contacts"]:
                msg += f"  CONTACT x{len(rec['contacts'])}"
            if rec["replanned"]:
                msg += f"  replanned ({rec['replan_reason']})"
            console.print(msg, highlight=False, markup=False)

        header = {"robot": robot, "world": (world or map_path) if robot == "sim" else None,
                  "sim": {"seed": seed, "noise": noise, "turn_scale": turn_scale, "drift_m_per_cycle": drift,
                          "tracker": tracker} if robot == "sim" else None}
        log_fh = None
        try:
            if log_path is not None:
                try:
                    log_fh = open(log_path, "w", encoding="utf-8")  # noqa: SIM115
                except OSError as exc:
                    raise InputError("--log", f"{log_path}: cannot be written ({exc.strerror or exc})") from None
            try:
                result = run(bot, state, env, opts, on_cycle=on_cycle, log_file=log_fh, header_extra=header)
            except KeyboardInterrupt:
                print("arcnav: run: interrupted: the robot was stopped" + (f"; {log_path} ends with the 'interrupted' line"
                                                                          if log_path is not None else ""),
                      file=sys.stderr, flush=True)
                raise typer.Exit(130) from None
        finally:
            if log_fh is not None:
                log_fh.close()
        fin = result.final
        final_plan = result.state.plan
        if json_out is not None:
            Path(json_out).write_text(json.dumps(plan_to_dict(final_plan), indent=1) + "\n", encoding="utf-8")
        if rrd is not None:
            from arcnav.viz.run_rerun import log_run_recording  # noqa: PLC0415

            log_run_recording(rrd, m, lib, result, true_map=true_map if true_map is not m else None,
                              contact_radius_m=opts.contact_radius_m)
        _summary(fin, robot)
        collided = robot == "sim" and int(fin.get("collisions", 0)) > 0
        if fin["status"] == "reached" and not collided:
            return
        if fin["status"] == "finished":
            reached = bool(fin.get("true_reached"))
            if reached and not collided:
                return
            why = "open loop: the true pose is not within the goal tolerance" if not reached else ""
        else:
            why = fin["reason"]
        if collided:
            why = (why + "; " if why and fin["status"] != "reached" else "") + \
                f"the body collided with the true world at {fin['collisions']} sampled poses"
        print(f"arcnav: run: goal not reached: {why}", file=sys.stderr, flush=True)
        raise typer.Exit(1)


def _summary(fin: dict, robot: str) -> None:
    err = fin.get("final_error") or {}
    lines = [f"status: {fin['status']} ({fin['reason']})",
             f"cycles: {fin['cycles']}, replans: {fin['replans']}, contacts: {fin['contacts']}"]
    if err:
        lines.append(f"final error (estimate): {err['xy_m']:.3f} m, {math.degrees(err['theta_rad']):.1f} deg")
    if fin.get("true_error"):
        te = fin["true_error"]
        lines.append(f"final error (true pose): {te['xy_m']:.3f} m, {math.degrees(te['theta_rad']):.1f} deg")
    if robot == "sim":
        lines.append(f"collisions (sim, sampled poses): {fin.get('collisions', 0)}")
    typer.echo("\n".join(lines))
