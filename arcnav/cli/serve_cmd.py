"""``arcnav serve MAP [MAP ...]``: a long-running planner answering JSON-lines plan requests.

It loads the maps and the library once, prepares each map's planning context
(:class:`~arcnav.planning.service.Planner`), announces itself with one
``"status": "ready"`` line and then answers one JSON object per line, in order,
on stdin/stdout (default) or on a Unix-domain socket (``--socket PATH``; one
client at a time, each connection a stream of request lines). The protocol is
:func:`arcnav.planning.service.handle_request` (docs/planner.md, "The planning service").

A bad request gets an ``"status": "error"`` response and the service goes on;
bad start-up input (a map, the library, a flag) is exit 2 like every command.
EOF on stdin ends the service with exit 0; SIGINT/SIGTERM end it with
130/143 after the response under way (if any) is written.
"""
from __future__ import annotations

import json
import logging
import sys
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import IO, Any

import typer

from arcnav.cli.args import check_plan_flags
from arcnav.cli.common import check_k1, library_flag
from arcnav.cli.knobs import option, options_from_flags
from arcnav.errors import InputError
from arcnav.planning.options import PlannerOptions

log = logging.getLogger(__name__)


def _map_names(paths: list[Path]) -> list[str]:
    """Each map's request name: its file stem, or the path as given where stems collide."""
    stems = [p.stem for p in paths]
    return [s if stems.count(s) == 1 else str(p) for s, p in zip(stems, paths, strict=True)]


def serve_lines(lines: Iterable[str], write: Callable[[str], None], answer: Callable[[Any], dict[str, Any]],
                check: Callable[[], None] = lambda: None) -> int:
    """Answer each non-blank line of ``lines`` with one JSON line through ``write``; return the count answered.

    A line that is not JSON gets an error response (``id`` null). ``check`` runs between
    requests (the signal guard's ``recheck``).
    """
    from arcnav.planning.service import SERVE_FORMAT, SERVE_VERSION  # noqa: PLC0415

    n = 0
    for line in lines:
        check()
        if not line.strip():
            continue
        try:
            req = json.loads(line)
        except json.JSONDecodeError as exc:
            resp: dict[str, Any] = {"format": SERVE_FORMAT, "version": SERVE_VERSION, "id": None, "status": "error",
                                    "error": f"request: not JSON ({exc.msg} at column {exc.colno})"}
        else:
            resp = answer(req)
        write(json.dumps(resp, separators=(",", ":")) + "\n")
        n += 1
    return n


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
    ) -> None:
        """Answer plan requests (JSON lines) on MAP(s), preparing each map once."""
        from arcnav.cache import DiskCache  # noqa: PLC0415
        from arcnav.maps import load_map  # noqa: PLC0415
        from arcnav.planning.service import SERVE_FORMAT, SERVE_VERSION, Planner, handle_request  # noqa: PLC0415
        from arcnav.signals import Interrupted, SignalGuard, deferred  # noqa: PLC0415

        check_plan_flags(resolution=resolution)
        opts = options_from_flags(PlannerOptions, k1=k1, a3_step_deg=a3_step, backward=backward, weight=weight,
                                  risk_k=risk, time_limit_s=time_limit, clearance_m=clearance)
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
                    with guard.critical():   # a signal during a plan ends the service after its response
                        return handle_request(planner, req, loaded, names[0])

                if socket_path is None:
                    write = _stdout_writer(sys.stdout)
                    write(json.dumps(ready, separators=(",", ":")) + "\n")
                    serve_lines(sys.stdin, write, answer, guard.recheck)
                else:
                    _serve_socket(socket_path, json.dumps(ready, separators=(",", ":")) + "\n", answer, guard.recheck)
            except Interrupted as exc:
                print(f"arcnav: serve stopped by {exc.signal_name}", file=sys.stderr, flush=True)
                raise typer.Exit(exc.exit_code) from None
            except BrokenPipeError:
                return


def _serve_socket(path: Path, ready_line: str, answer: Callable[[Any], dict[str, Any]],
                  check: Callable[[], None]) -> None:
    """Accept clients on a Unix-domain socket at ``path``, one at a time; remove the socket at exit."""
    import socket  # noqa: PLC0415

    if path.exists():
        path.unlink()   # a stale socket of an earlier service (checked to be a socket by the caller)
    srv = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
    try:
        srv.bind(str(path))
        srv.listen(4)
        print(ready_line, end="", file=sys.stdout, flush=True)
        while True:
            check()
            conn, _ = srv.accept()
            with conn, conn.makefile("r", encoding="utf-8", newline="\n") as rf, \
                    conn.makefile("w", encoding="utf-8", newline="\n") as wf:
                conn_write = _stdout_writer(wf)
                try:
                    conn_write(ready_line)
                    serve_lines(rf, conn_write, answer, check)
                except (BrokenPipeError, ConnectionResetError):
                    log.info("client went away")
    finally:
        srv.close()
        path.unlink(missing_ok=True)
