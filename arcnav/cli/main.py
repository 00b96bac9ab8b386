"""The ``arcnav`` command: parses, wires the parts, maps errors to exit codes.

Exit codes (``../shared/docs/formats.md``): 0 success; 1 a well-formed problem
with no solution (:class:`~arcnav.errors.NoSolutionError`); 2 bad input
(:class:`~arcnav.errors.InputError`, a bad flag); 3 out of memory (a
``MemoryError``, e.g. under a ``ulimit -v`` or a container's memory cap:
``arcnav: out of memory while running arcnav plan ...``, with the failed
allocation and the address-space limit when known); each as one line on stderr
and never a traceback.

Each command group lives in its own module with a ``register(app)`` function.
"""
from __future__ import annotations

import sys
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from collections.abc import Sequence

    import typer

# Nothing else is imported at the top: a Ctrl-C during the imports is inside run()'s handling (see run).


def build_app() -> typer.Typer:
    """A fresh Typer app with every command group registered."""
    import typer  # noqa: PLC0415  (imported in run's Ctrl-C handling: see run)

    app = typer.Typer(
        name="arcnav",
        help="Plan and navigate elongate multi-legged robots that steer with body-wave arcs.",
        no_args_is_help=True,
        add_completion=False,
        pretty_exceptions_enable=False,
        rich_markup_mode=None,
    )

    @app.callback()
    def _root(
        verbose: int = typer.Option(0, "--verbose", "-v", count=True, help="More log output (-v info, -vv debug)."),
    ) -> None:
        import logging  # noqa: PLC0415

        level = logging.WARNING - 10 * min(verbose, 2)
        logging.basicConfig(level=level, format="%(levelname)s %(name)s: %(message)s", stream=sys.stderr, force=True)

    from arcnav.cli import (  # noqa: PLC0415  (import here: keep `arcnav --help` fast)
        calibrate_cmd,
        gm_cmd,
        map_cmd,
        plan_cmd,
        primitives_cmd,
    )

    for mod in (primitives_cmd, gm_cmd, map_cmd, plan_cmd, calibrate_cmd):
        mod.register(app)
    from arcnav.cli import robot_cmd  # noqa: PLC0415  (Dynamixel servo layer)
    robot_cmd.register(app)
    from arcnav.cli import run_cmd  # noqa: PLC0415  (closed-loop execution)
    run_cmd.register(app)
    from arcnav.cli import sim_cmd  # noqa: PLC0415  (the MuJoCo plant; imports mujoco only when run)
    sim_cmd.register(app)
    from arcnav.cli import eval_cmd  # noqa: PLC0415  (sweeps: imports dask and pyarrow only when run)
    eval_cmd.register(app)
    from arcnav.cli import serve_cmd  # noqa: PLC0415  (the planning service)
    serve_cmd.register(app)
    from arcnav.cli import ros_cmd  # noqa: PLC0415  (ROS 2 nodes; imports rclpy only when one runs)
    ros_cmd.register(app)
    return app


def _fail(message: str, code: int) -> int:
    sys.stdout.flush()
    print(f"arcnav: error: {' '.join(message.split())}", file=sys.stderr, flush=True)
    return code


#: The exit code of a command that ran out of memory (a ``MemoryError``).
EXIT_OUT_OF_MEMORY = 3


def _out_of_memory(exc: MemoryError, args: Sequence[str]) -> int:
    """One line for a ``MemoryError`` (what ran, what failed to allocate, the limit) and exit 3."""
    exc.__traceback__ = None          # let the frames (and whatever they held) go before formatting anything
    import gc  # noqa: PLC0415
    import shlex  # noqa: PLC0415

    gc.collect()
    command = shlex.join(["arcnav", *args])
    if len(command) > 160:
        command = command[:157] + "..."
    detail = " ".join(str(exc).split())
    if len(detail) > 200:
        detail = detail[:197] + "..."
    limit = ""
    try:
        import resource  # noqa: PLC0415  (POSIX only)

        soft = resource.getrlimit(resource.RLIMIT_AS)[0]
        if soft != resource.RLIM_INFINITY:
            limit = f"address-space limit {soft / 2**20:.0f} MiB"
    except (ImportError, OSError, ValueError):
        pass
    extra = "; ".join(x for x in (detail, limit) if x)
    sys.stdout.flush()
    print(f"arcnav: out of memory while running {command}" + (f" ({extra})" if extra else ""),
          file=sys.stderr, flush=True)
    return EXIT_OUT_OF_MEMORY


class _CtrlC:
    """Notes a Ctrl-C that no command's own signal guard handled (the imports, the reading of inputs).

    typer turns a ``KeyboardInterrupt`` into a silent exit 130; this handler (installed for the command,
    in the main thread, when SIGINT has Python's default handler) raises it as before and remembers it,
    so :func:`run` can say ``interrupted``. A command's :class:`~arcnav.signals.SignalGuard` replaces it
    while installed and reports its own stops.
    """

    def __init__(self) -> None:
        self.hit = False
        self._old: Any = None

    def _handle(self, signum: int, frame: Any) -> None:
        self.hit = True
        raise KeyboardInterrupt

    def __enter__(self) -> _CtrlC:
        import signal  # noqa: PLC0415
        import threading  # noqa: PLC0415

        if threading.current_thread() is threading.main_thread() and \
                signal.getsignal(signal.SIGINT) is signal.default_int_handler:
            self._old = signal.signal(signal.SIGINT, self._handle)
        return self

    def __exit__(self, *exc: object) -> None:
        import signal  # noqa: PLC0415

        if self._old is not None:
            signal.signal(signal.SIGINT, self._old)
            self._old = None


def run(argv: Sequence[str] | None = None) -> int:
    """Run the CLI on ``argv``; return the exit code (never raises for user errors).

    Everything but this module's few standard-library imports happens in here, inside the Ctrl-C
    handling, so a Ctrl-C at any moment after the interpreter started is ``interrupted`` and exit 130.
    """
    args = list(sys.argv[1:] if argv is None else argv)
    ctrl_c = _CtrlC()
    try:
        with ctrl_c:
            return _run(args, ctrl_c)
    except KeyboardInterrupt:
        return _fail("interrupted", 130)


def _run(args: list[str], ctrl_c: _CtrlC) -> int:
    import typer  # noqa: PLC0415
    from typer._click import exceptions as click_exc  # noqa: PLC0415  (typer vendors click)

    from arcnav.errors import CoreBuildError, InputError, NoSolutionError  # noqa: PLC0415

    try:
        rv = build_app()(args=args, prog_name="arcnav", standalone_mode=False)
        if ctrl_c.hit:   # typer turned it into a silent Exit(130); say what happened
            return _fail("interrupted", 130)
    except InputError as exc:
        return _fail(exc.one_line(), 2)
    except NoSolutionError as exc:
        return _fail(f"no plan: {exc.reason}", 1)
    except CoreBuildError as exc:  # an installation problem, said in one line
        return _fail(f"arcnav: {exc}", 2)
    except click_exc.NoArgsIsHelpError as exc:  # pragma: no cover - help text
        print(exc.ctx.get_help() if exc.ctx else "", file=sys.stderr)
        return 2
    except click_exc.UsageError as exc:
        cmd = exc.ctx.command_path if exc.ctx is not None else "arcnav"
        return _fail(f"{cmd}: {exc.format_message()} (see '{cmd} --help')", 2)
    except click_exc.ClickException as exc:
        return _fail(exc.format_message(), exc.exit_code or 2)
    except typer.Abort:
        return _fail("aborted", 130)
    except typer.Exit as exc:
        if ctrl_c.hit:
            return _fail("interrupted", 130)
        return int(exc.exit_code or 0)
    except KeyboardInterrupt:
        return _fail("interrupted", 130)
    except MemoryError as exc:
        return _out_of_memory(exc, args)
    except BrokenPipeError:  # pragma: no cover
        return 0
    if isinstance(rv, int):
        return rv
    return 0


def main() -> None:
    """Console-script entry point."""
    sys.exit(run())


if __name__ == "__main__":  # pragma: no cover
    main()
