"""``arcnav serve MAP [MAP ...]``: a long-running planner answering JSON-lines plan requests.

It loads the maps and the library once, prepares each map's planning context
(:class:`~arcnav.planning.service.Planner`), announces itself with one
``"status": "ready"`` line and then answers one JSON object per line, in order,
on stdin/stdout (default) or on a Unix-domain socket (``--socket PATH``; many
clients at once, each connection a stream of request lines: :mod:`arcnav.cli.serve_socket`).
The protocol is :func:`arcnav.planning.service.handle_request` (docs/planner.md, "The planning
service"); :mod:`arcnav.planning.serve_protocol` is what stands between it and a hostile client.

Every request line, however malformed or large, gets one answer (an ``"status": "error"``
response for a bad one) and the service goes on; bad start-up input (a map, the library, a
flag) is exit 2 like every command. EOF on stdin ends the service with exit 0; SIGINT/SIGTERM
end it with 130/143 after the response under way (if any) is written.
"""
from __future__ import annotations

import json
import logging
import sys
from collections.abc import Callable
from contextlib import AbstractContextManager, nullcontext
from pathlib import Path
from typing import IO, Any

import typer

from arcnav.cli.args import check_plan_flags
from arcnav.cli.common import check_k1, library_flag
from arcnav.cli.knobs import option, options_from_flags
from arcnav.errors import InputError
from arcnav.planning.options import PlannerOptions
from arcnav.planning.serve_protocol import ServeLimits, answer_line, read_line

log = logging.getLogger(__name__)


def _map_names(paths: list[Path]) -> list[str]:
    """Each map's request name: its file stem, or the path as given where stems collide."""
    stems = [p.stem for p in paths]
    return [s if stems.count(s) == 1 else str(p) for s, p in zip(stems, paths, strict=True)]


def serve_lines(stream: IO[bytes], write: Callable[[str], None], answer: Callable[[Any], dict[str, Any]],
                check: Callable[[], None] = lambda: None,
                critical: Callable[[], AbstractContextManager[None]] = nullcontext,
                limits: ServeLimits | None = None) -> int:
    """Answer each non-blank line of a binary ``stream`` with one JSON line through ``write``; return the count.

    Every line gets an answer, whatever its size or bytes (:func:`~arcnav.planning.serve_protocol.answer_line`).
    ``check`` runs between requests (the signal guard's ``recheck``); each answer is computed and written
    inside ``critical()`` (the guard's critical block), so a signal stops the service after the answer
    under way is written, not before.
    """
    limits = limits or ServeLimits()
    n = 0
    while True:
        check()
        line = read_line(stream, limits.max_line_bytes)
        if line is None:
            return n
        with critical():
            out = answer_line(line, answer, limits)
            if out is not None:
                write(out)
                n += 1


def _positive_int(flag: str, value: int) -> int:
    if not 1 <= value <= 1 << 30:
        raise InputError(flag, f"must be in 1 .. {1 << 30}, got {value}")
    return value


def _stdout_writer(stream: IO[str]) -> Callable[[str], None]:
    def write(text: str) -> None:
        stream.write(text)
        stream.flush()
    return write


def register(app: typer.Typer) -> None:
    @app.command("serve")
    def serve(
        maps: list[Path] = typer.Argument(..., metavar="MAP...", help="Map files (ROS YAML, Moving AI .map, arcnav JSON)."),
        library: Path | None = typer.Option(None, "--library", metavar="FILE",
                                            help="Primitive library (default: the shipped calibrated one)."),
        resolution: float | None = typer.Option(None, "--resolution", metavar="M_PER_CELL",
                                                help="Metres per cell for Moving AI maps."),
        socket_path: Path | None = typer.Option(None, "--socket", metavar="PATH",
                                                help="Serve on this Unix-domain socket instead of stdin/stdout."),
        # the requests' defaults (a request's own keys override them)
        time_limit: float = option(PlannerOptions, "time_limit_s"),
        weight: float = option(PlannerOptions, "weight"),
        risk: float = option(PlannerOptions, "risk_k"),
        clearance: float = option(PlannerOptions, "clearance_m"),
        backward: bool = option(PlannerOptions, "backward"),
        k1: float = option(PlannerOptions, "k1"),
        a3_step: float = option(PlannerOptions, "a3_step_deg"),
        no_cache: bool = typer.Option(False, "--no-cache", help="Do not read or write the preparation cache."),
        max_clients: int = typer.Option(64, "--max-clients", metavar="N",
                                        help="--socket: clients served at once (one more is told 'busy')."),
        idle_timeout: float = typer.Option(120.0, "--idle-timeout", metavar="S",
                                           help="--socket: close a connection idle for S seconds."),
        max_line: int = typer.Option(ServeLimits().max_line_bytes, "--max-line-bytes", metavar="BYTES",
                                     help="Longest request line (a longer one is answered with an error)."),
    ) -> None:
        """Answer plan requests (JSON lines) on MAP(s), preparing each map once."""
        from arcnav.cache import DiskCache  # noqa: PLC0415
        from arcnav.cli.serve_socket import SocketOptions, serve_socket  # noqa: PLC0415
        from arcnav.maps import load_map  # noqa: PLC0415
        from arcnav.planning.service import SERVE_FORMAT, SERVE_VERSION, Planner, handle_request  # noqa: PLC0415
        from arcnav.signals import Interrupted, SignalGuard, deferred  # noqa: PLC0415

        check_plan_flags(resolution=resolution)
        limits = ServeLimits(max_line_bytes=_positive_int("--max-line-bytes", max_line))
        opts = options_from_flags(PlannerOptions, k1=k1, a3_step_deg=a3_step, backward=backward, weight=weight,
                                  risk_k=risk, time_limit_s=time_limit, clearance_m=clearance)
        sock_opts = SocketOptions(max_clients=_positive_int("--max-clients", max_clients),
                                  idle_timeout_s=float(idle_timeout),
                                  drain_timeout_s=max(60.0, 2.0 * opts.time_limit_s + 10.0))
        if socket_path is not None:
            if sys.platform == "win32":  # pragma: no cover
                raise InputError("--socket", "Unix-domain sockets are not available on this platform")
            if socket_path.exists() and not socket_path.is_socket():
                raise InputError(f"--socket {socket_path}", "exists and is not a socket (refusing to replace it)")
            if not socket_path.parent.is_dir():
                raise InputError(f"--socket {socket_path}", f"directory {socket_path.parent} does not exist")
        lib, lib_name = library_flag(library)
        check_k1(lib, lib_name, k1)
        names = _map_names(list(maps))
        loaded = {name: (load_map(p, resolution_m=resolution), str(p)) for name, p in zip(names, maps, strict=True)}
        planner = Planner(lib, opts, lib_name, DiskCache.default(enabled=not no_cache), max_contexts=max(4, len(loaded)))
        with SignalGuard() as guard:
            try:
                for name, (m, src) in loaded.items():
                    with deferred():
                        planner.context(m, opts, key=("map", name))
                    log.info("prepared %s (%s)", name, src)
                ready = {"format": SERVE_FORMAT, "version": SERVE_VERSION, "id": None, "status": "ready",
                         "maps": sorted(loaded), "library": lib_name}

                def answer(req: Any) -> dict[str, Any]:
                    return handle_request(planner, req, loaded, names[0])

                ready_line = json.dumps(ready, separators=(",", ":")) + "\n"
                if socket_path is None:
                    write = _stdout_writer(sys.stdout)
                    write(ready_line)
                    serve_lines(sys.stdin.buffer, write, answer, guard.recheck, guard.critical, limits)
                else:
                    serve_socket(socket_path, ready_line, lambda line: answer_line(line, answer, limits),
                                 guard.recheck, limits, sock_opts, announce=_stdout_writer(sys.stdout))
            except Interrupted as exc:
                print(f"arcnav: serve stopped by {exc.signal_name}", file=sys.stderr, flush=True)
                raise typer.Exit(exc.exit_code) from None
            except BrokenPipeError:
                return
