"""``arcnav ros ...``: the ROS 2 nodes (the optional extra ``pip install -e '.[ros]'``).

``arcnav ros planner|executor|sim [--ros-args ...]``, ``arcnav ros map MAP [--ros-args ...]`` and
``arcnav ros demo [MAP] [--world TRUE_MAP] [--time-scale F] [--seed N] [--rrd FILE] [--timeout S]``.
Everything after the command is handed to ROS (``--ros-args -p name:=value``,
``--params-file FILE``, ``-r __ns:=/robot1``, remappings).

rclpy is imported only when one of these runs (``arcnav --help`` stays fast and works without
the extra; without it each command is one line and exit 2). SIGINT and SIGTERM stop safely as
in ``arcnav run`` (the executor stops and releases the robot first): exit 130 / 143. A bad
parameter (a wrong type, NaN, out of its range, an unknown planner), a library or map that does
not load, a serial port that does not exist: one line naming the command and the parameter
(``arcnav: error: ros planner: parameter goal_tolerance_xy_m: must be at least 0.001, got -1``),
exit 2, before the node spins. ``demo`` exits 0 when the simulated robot's true pose reached the
goal, else 1.
"""
from __future__ import annotations

import contextlib
import math
import os
import sys
import tempfile
from collections.abc import Callable, Iterator
from typing import Any

import typer

from arcnav.cli.common import GOAL_TOL_HELP
from arcnav.errors import InputError

_PASS = {"allow_extra_args": True, "ignore_unknown_options": True}


def _ros_args(extra: list[str]) -> list[str]:
    if extra and extra[0] != "--ros-args" and not extra[0].startswith("--params-file"):
        raise InputError("arcnav ros", f"unexpected argument {extra[0]!r}: ROS arguments follow --ros-args "
                                       f"(e.g. --ros-args -p risk:=2.0)")
    return list(extra)


def _session(args: list[str]) -> Any:
    from arcnav.ros import require_ros  # noqa: PLC0415

    require_ros()
    from rclpy._rclpy_pybind11 import RCLError  # noqa: PLC0415

    from arcnav.ros.session import RosSession  # noqa: PLC0415

    with _stderr_held() as held:
        try:
            return RosSession(args)
        except RCLError as exc:
            held.drop()   # rcl logged "Failed to parse global arguments" itself: the one line below says it all
            raise InputError("--ros-args", f"ROS could not start: {str(exc).splitlines()[0]}") from None


class _Held:
    def __init__(self) -> None:
        self.dropped = False

    def drop(self) -> None:
        self.dropped = True


@contextlib.contextmanager
def _stderr_held() -> Iterator[_Held]:
    """Hold what C code writes on stderr (fd 2) meanwhile, and write it out afterwards unless ``drop()`` was
    called: rcl logs its own line before it raises on malformed ROS arguments (a second line and no news)."""
    held = _Held()
    try:
        sys.stderr.flush()
        saved = os.dup(2)
    except (OSError, ValueError):   # no real stderr (embedded): nothing to hold
        yield held
        return
    with tempfile.TemporaryFile() as tmp:
        os.dup2(tmp.fileno(), 2)
        try:
            yield held
        finally:
            os.dup2(saved, 2)
            os.close(saved)
            if not held.dropped:
                tmp.seek(0)
                data = tmp.read()
                if data:
                    os.write(2, data)


def _started(command: str, session: Any, make: Callable[[Any], list[Any]]) -> list[Any]:
    """``make(session)``: the nodes, each of which checks its parameters, files and devices before it spins.

    A refusal is one :class:`InputError` naming the command and the parameter (the CLI: one line, exit 2):
    the nodes' own, and whatever rclpy raises while a node is made (a parameter's type or range, a topic,
    node or namespace name), never a traceback.
    """
    from rclpy.exceptions import NameValidationException, ParameterException  # noqa: PLC0415

    try:
        return make(session)
    except InputError as exc:
        raise InputError(f"ros {command}", exc.one_line()) from None
    except (ParameterException, NameValidationException) as exc:
        raise InputError(f"ros {command}", str(exc).splitlines()[0]) from None


def _serve(command: str, args: list[str], make: Callable[[Any], list[Any]]) -> None:
    """Start the nodes ``make(session)`` builds and spin until SIGINT/SIGTERM (then stop safely)."""
    from arcnav.signals import Interrupted, SignalGuard  # noqa: PLC0415

    session = _session(_ros_args(args))
    nodes: list[Any] = []
    with SignalGuard() as guard:
        session.critical = guard.critical   # signals are raised between spin slices, never inside rclpy
        try:
            nodes = _started(command, session, make)
            session.spin()
        except Interrupted as exc:
            with guard.holding():
                for n in nodes:
                    if hasattr(n, "request_stop"):   # the executor: stop and release the robot, say why
                        n.shutdown(f"interrupted ({exc.signal_name})")
                session.close()
            print(f"arcnav: ros: interrupted ({exc.signal_name}); nodes shut down", file=sys.stderr, flush=True)
            raise typer.Exit(exc.exit_code) from None
        finally:
            with guard.holding():
                session.close()


def register(app: typer.Typer) -> None:
    """Add the ``ros`` group to ``app``."""
    ros = typer.Typer(help="ROS 2 nodes: planner, executor, simulated robot, map publisher, demo (needs '.[ros]').",
                      no_args_is_help=True)
    app.add_typer(ros, name="ros")

    @ros.command("planner", context_settings=_PASS)
    def planner(ctx: typer.Context) -> None:
        """Plan from the map topic to goal_pose (plan, plan_markers, plan_json, ~/status)."""
        def make(s: Any) -> list[Any]:
            from arcnav.ros.planner_node import PlannerNode  # noqa: PLC0415

            return [s.add(PlannerNode(context=s.context))]

        _serve("planner", list(ctx.args), make)

    @ros.command("executor", context_settings=_PASS)
    def executor(ctx: typer.Context) -> None:
        """Run the closed loop from ROS topics (pose, antennae, gait driver or Dynamixel servos)."""
        def make(s: Any) -> list[Any]:
            from arcnav.ros.executor_node import ExecutorNode  # noqa: PLC0415

            return [s.add(ExecutorNode(context=s.context))]

        _serve("executor", list(ctx.args), make)

    @ros.command("sim", context_settings=_PASS)
    def sim(ctx: typer.Context) -> None:
        """The simulated robot as a gait-driver node (pose, antenna wrenches, gait_status). Needs -p world:=FILE."""
        def make(s: Any) -> list[Any]:
            from arcnav.ros.sim_node import SimRobotNode  # noqa: PLC0415

            return [s.add(SimRobotNode(context=s.context))]

        _serve("sim", list(ctx.args), make)

    @ros.command("map", context_settings=_PASS)
    def map_(ctx: typer.Context, map_file: str = typer.Argument(..., metavar="MAP", help="Map file to publish.")) -> None:
        """Publish MAP as an OccupancyGrid on 'map' (transient local, as map_server does)."""
        def make(s: Any) -> list[Any]:
            from rclpy.parameter import Parameter  # noqa: PLC0415

            from arcnav.maps import load_map  # noqa: PLC0415
            from arcnav.ros.map_node import MapPublisherNode  # noqa: PLC0415

            load_map(map_file)   # bad input: one line, exit 2, before anything is published
            return [s.add(MapPublisherNode(context=s.context, parameter_overrides=[Parameter("map_file", value=map_file)]))]

        _serve("map", list(ctx.args), make)

    @ros.command("demo", context_settings=_PASS)
    def demo(
        ctx: typer.Context,
        map_path: str = typer.Argument("maps/wall_corner.yaml", metavar="MAP", help="Planning map with a scenario."),
        world: str | None = typer.Option(None, "--world", metavar="TRUE_MAP",
                                         help="The simulated robot's true world (default: MAP)."),
        time_scale: float = typer.Option(20.0, "--time-scale", metavar="F", help="Gait cycles run F x real time."),
        seed: int = typer.Option(0, "--seed", metavar="N", help="Seed of the simulation's noise."),
        rrd: str | None = typer.Option(None, "--rrd", metavar="FILE", help="Write a Rerun recording of the run."),
        timeout: float = typer.Option(600.0, "--timeout", metavar="S", help="Give up after S seconds."),
        start: str | None = typer.Option(None, "--start", metavar="X,Y,DEG", help="Start pose (default: the map's scenario)."),
        goal: str | None = typer.Option(None, "--goal", metavar="X,Y,DEG", help="Goal pose (default: the map's scenario)."),
        goal_tol: str | None = typer.Option(None, "--goal-tol", metavar="M[,DEG|any]", help=GOAL_TOL_HELP),
    ) -> None:
        """The simulated graph in one process: map, planner, simulated robot, executor, a goal; then a summary."""
        from arcnav.cli.args import check_number, check_outputs  # noqa: PLC0415
        from arcnav.ros import require_ros  # noqa: PLC0415
        from arcnav.signals import Interrupted, SignalGuard  # noqa: PLC0415

        check_number("--time-scale", time_scale, positive=True)
        check_number("--timeout", timeout, positive=True)
        check_outputs((("--rrd", rrd),))
        require_ros()
        from arcnav.ros.demo import run_demo  # noqa: PLC0415

        extra = list(ctx.args)
        if map_path.startswith("--"):   # no MAP given: click took the first ROS argument for it
            extra, map_path = [map_path, *extra], "maps/wall_corner.yaml"
        from arcnav.cli.common import resolve_query  # noqa: PLC0415
        from arcnav.maps import load_map  # noqa: PLC0415

        query = resolve_query(load_map(map_path), map_path, start, goal, goal_tol)   # bad poses: exit 2, one line
        args = _ros_args(extra)
        with SignalGuard() as guard:
            try:
                res = run_demo(map_path, world, time_scale, seed, rrd, timeout, args=args, critical=guard.critical,
                               query=query)
            except Interrupted as exc:
                print(f"arcnav: ros demo: interrupted ({exc.signal_name}); robot stopped and released", file=sys.stderr,
                      flush=True)
                raise typer.Exit(exc.exit_code) from None
            if guard.exit_code is not None:
                raise typer.Exit(guard.exit_code)
        fin = res.final
        ps = res.planner_status
        lines = [f"planner: {ps.get('message', ps.get('state'))}",
                 f"executor: {fin.get('status')} ({fin.get('reason')})",
                 f"cycles: {fin.get('cycles')}, replans: {fin.get('replans')}, contacts: {fin.get('contacts')}, "
                 f"estimates published: {res.estimates}",
                 f"true pose: ({res.true_pose[0]:.3f}, {res.true_pose[1]:.3f}, {math.degrees(res.true_pose[2]):.1f} deg), "
                 f"{res.true_error_m:.3f} m from the goal ({'inside' if res.true_reached else 'outside'} the tolerance)",
                 f"wall time: {res.wall_s:.1f} s"]
        if rrd:
            lines.append(f"recording: {rrd}")
        typer.echo("\n".join(lines))
        if not res.success:
            raise typer.Exit(1)
