"""``arcnav eval``: sweeps of plans and closed-loop runs on Dask, resumable; ``arcnav eval report TABLE``.

``arcnav eval SPEC.yaml [flags]`` or ``arcnav eval --kind plan|run --maps LIST [--seeds A-B] [--robot LIST]
[--library LIST] [--planner LIST] [--mode LIST] [--turn-scale LIST] [--drift LIST] [--noise LIST]
[--terrain LIST] [--weight LIST] [--risk LIST] [--clearance LIST] [--resolution M] [--queries N] [--time-limit S]
[--max-cycles N] [--workers N | --scheduler ADDRESS | --scheduler-file FILE] --out TABLE.parquet``
(LIST: comma-separated; the spec format is :mod:`arcnav.eval.spec`).

Exit codes: 0 the sweep ran (whatever its tasks' outcomes: they are data), 1 some tasks could not
run (``status = "error"``: their worker died every time, a worker could not read a file), 2 bad
input (a corrupt spec, a missing map, an unreachable scheduler, an output that cannot be written:
one line), 130 / 143 interrupted by SIGINT / SIGTERM (the table holds every task that finished;
the same command resumes).
"""
from __future__ import annotations

import math
import sys
import time
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import typer
from typer.core import TyperGroup

from arcnav.errors import InputError


class _DefaultRun(TyperGroup):
    """``arcnav eval SPEC ...`` and ``arcnav eval --maps ...`` mean ``arcnav eval run ...``."""

    def parse_args(self, ctx: Any, args: list[str]) -> list[str]:
        if args and args[0] not in self.commands and args[0] not in ("--help", "-h"):
            args = ["run", *args]
        return super().parse_args(ctx, args)


def _verbose() -> bool:
    import logging  # noqa: PLC0415

    return logging.getLogger().getEffectiveLevel() <= logging.INFO


class _Progress:
    """The sweep's progress on stderr: a rich bar with counts and ETA on a terminal, a line now and then elsewhere."""

    def __init__(self) -> None:
        from rich.console import Console  # noqa: PLC0415

        self.console = Console(stderr=True, soft_wrap=True)   # a log line is one line, whatever the width
        self.bar: Any = None
        self.task: Any = None
        self.counts = {"ok": 0, "failed": 0, "error": 0}
        self.total = 0
        self.t0 = time.monotonic()
        self.last_line = 0.0

    def started(self, total: int, skipped: int, where: str) -> None:
        self.total = total
        self.t0 = time.monotonic()
        skip = f", {skipped} already in the table" if skipped else ""
        self.console.print(f"arcnav eval: {total} task{'s' if total != 1 else ''} to run{skip}, on {where}",
                           highlight=False, markup=False)
        if not self.console.is_terminal:
            return
        from rich.progress import (  # noqa: PLC0415
            BarColumn,
            MofNCompleteColumn,
            Progress,
            SpinnerColumn,
            TextColumn,
            TimeElapsedColumn,
            TimeRemainingColumn,
        )

        self.bar = Progress(SpinnerColumn(), TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(),
                            TextColumn("[green]{task.fields[ok]} ok[/] [yellow]{task.fields[failed]} failed[/] "
                                       "[red]{task.fields[error]} error[/]"),
                            TimeElapsedColumn(), TextColumn("ETA"), TimeRemainingColumn(), console=self.console)
        self.bar.start()
        self.task = self.bar.add_task("eval", total=total, ok=0, failed=0, error=0)

    def finished(self, row: Mapping[str, Any]) -> None:
        k = "error" if row.get("status") == "error" else ("ok" if row.get("success") else "failed")
        self.counts[k] += 1
        n = sum(self.counts.values())
        if self.bar is not None:
            self.bar.update(self.task, advance=1, description=f"{row.get('map_name')} {row.get('query')}", **self.counts)
            return
        now = time.monotonic()
        if n == self.total or now - self.last_line > 30.0 or n % max(1, self.total // 10) == 0:
            self.last_line = now
            el = now - self.t0
            eta = el / n * (self.total - n) if n else float("nan")
            self.console.print(f"arcnav eval: {n}/{self.total} done ({self.counts['ok']} ok, {self.counts['failed']} "
                               f"failed, {self.counts['error']} error), {el:.0f} s elapsed, ETA {eta:.0f} s",
                               highlight=False, markup=False)

    def note(self, message: str) -> None:
        self.console.print(f"arcnav eval: {message}", highlight=False, markup=False)

    def stop(self) -> None:
        if self.bar is not None:
            self.bar.stop()
            self.bar = None


def _default_out(spec: str | None, sw: Any, out: Path | None) -> Path:
    if out is not None:
        return out
    if sw.out is not None:
        return Path(sw.out)
    if spec is None:
        raise InputError("--out", "give --out TABLE.parquet (where the results go)")
    return Path(spec).with_suffix(".parquet")


def _sibling(table: Path, suffix: str) -> Path:
    name = table.name[: -len(".parquet")] if table.name.endswith(".parquet") else table.name
    return table.with_name(name + suffix)


def register(app: typer.Typer) -> None:
    """Add ``eval`` (``eval run`` by default, and ``eval report``) to ``app``."""
    ev = typer.Typer(cls=_DefaultRun, no_args_is_help=True, add_completion=False, rich_markup_mode=None,
                     help="Sweeps of plans and closed-loop runs on Dask (arcnav eval SPEC.yaml), and their report.")

    @ev.command("run")
    def run_command(
        spec: str | None = typer.Argument(None, metavar="[SPEC.yaml]", help="The sweep spec (format arcnav.eval); "
                                          "or give --maps and the other flags."),
        kind: str | None = typer.Option(None, "--kind", metavar="plan|run", help="plan: planning benchmark; run: closed loop."),
        maps: str | None = typer.Option(None, "--maps", metavar="LIST", help="Map files or globs, comma-separated."),
        seeds: str | None = typer.Option(None, "--seeds", metavar="A-B", help="Seeds: N, A-B or a list."),
        robot: str | None = typer.Option(None, "--robot", metavar="LIST", help="run: sim, mujoco."),
        library: str | None = typer.Option(None, "--library", metavar="LIST", help="Libraries ('default': the shipped one)."),
        planner: str | None = typer.Option(None, "--planner", metavar="LIST", help="Planners (as in 'arcnav plan')."),
        mode: str | None = typer.Option(None, "--mode", metavar="LIST", help="run: closed, open (open-loop replay), uncorrected."),
        turn_scale: str | None = typer.Option(None, "--turn-scale", metavar="LIST", help="run, sim: turning error factors."),
        drift: str | None = typer.Option(None, "--drift", metavar="LIST", help="run, sim: lateral drift per cycle (m)."),
        noise: str | None = typer.Option(None, "--noise", metavar="LIST", help="run, sim: noise, K x the library's sigma."),
        terrain: str | None = typer.Option(None, "--terrain", metavar="LIST", help="run, mujoco: terrains of the physics file."),
        weight: str | None = typer.Option(None, "--weight", metavar="LIST", help="plan: weighted A* weights."),
        risk: str | None = typer.Option(None, "--risk", metavar="LIST", help="plan: risk margins K."),
        clearance: str | None = typer.Option(None, "--clearance", metavar="LIST",
                                             help="plan, run: clearances (m) of the clearance cost (0: off)."),
        resolution: float | None = typer.Option(None, "--resolution", metavar="M_PER_CELL", help="Moving AI maps' resolution."),
        queries: str | None = typer.Option(None, "--queries", metavar="N|all", help="Moving AI maps: .scen queries per map."),
        time_limit: float | None = typer.Option(None, "--time-limit", metavar="S", help="Planning time limit per (re)plan."),
        max_cycles: int | None = typer.Option(None, "--max-cycles", metavar="N", help="run: give up after N cycles."),
        no_tracker: bool = typer.Option(False, "--no-tracker", help="run: dead reckoning (no pose observations)."),
        name: str | None = typer.Option(None, "--name", metavar="NAME", help="The sweep's name (the table's 'spec' column)."),
        out: Path | None = typer.Option(None, "--out", metavar="TABLE.parquet", help="The result table (appended; resumable)."),
        logs: Path | None = typer.Option(None, "--logs", metavar="DIR", help="Per-task run logs / plans (run: default TABLE.logs/)."),
        no_logs: bool = typer.Option(False, "--no-logs", help="Keep no per-task logs."),
        workers: int | None = typer.Option(None, "--workers", metavar="N", help="LocalCluster worker processes (default: cores)."),
        scheduler: str | None = typer.Option(None, "--scheduler", metavar="ADDRESS", help="An existing Dask scheduler (tcp://HOST:8786)."),
        scheduler_file: str | None = typer.Option(None, "--scheduler-file", metavar="FILE", help="An existing scheduler's file."),
        connect_timeout: float = typer.Option(10.0, "--connect-timeout", metavar="S", help="How long to try to reach --scheduler."),
        retries: int | None = typer.Option(None, "--retries", metavar="N", help="Tries more for a task whose worker died (3)."),
        retry_errors: bool = typer.Option(False, "--retry-errors", help="Run again the tasks recorded with status 'error'."),
        in_process: bool = typer.Option(False, "--in-process", help="Run the tasks here, one after another (no Dask)."),
        dry_run: bool = typer.Option(False, "--dry-run", help="List the tasks and what is already in the table; run nothing."),
        figures: Path | None = typer.Option(None, "--figures", metavar="DIR", help="Report figures here (default TABLE.figures/)."),
        no_figures: bool = typer.Option(False, "--no-figures", help="Draw no figures."),
    ) -> None:
        """Run a sweep of plans or closed-loop runs (SPEC.yaml, or flags) into a resumable Parquet table."""
        from arcnav.eval.engine import connect, pending_tasks, run_sweep  # noqa: PLC0415
        from arcnav.eval.spec import expand, load_spec, sweep_from_dict  # noqa: PLC0415
        from arcnav.eval.table import ResultTable  # noqa: PLC0415
        from arcnav.signals import Interrupted, SignalGuard  # noqa: PLC0415

        chosen = [f for f, v in (("--workers", workers), ("--scheduler", scheduler), ("--scheduler-file", scheduler_file))
                  if v is not None]
        if len(chosen) > 1:
            raise InputError(chosen[1], f"give one of --workers, --scheduler and --scheduler-file, not {' and '.join(chosen)}")
        if in_process and chosen:
            raise InputError("--in-process", f"runs here: {chosen[0]} does not apply")
        if not (connect_timeout > 0 and math.isfinite(connect_timeout)):
            raise InputError("--connect-timeout", f"must be a positive number of seconds, got {connect_timeout}")
        if retries is not None and retries < 0:
            raise InputError("--retries", f"must be 0 or more, got {retries}")
        if no_logs and logs is not None:
            raise InputError("--no-logs", "and --logs both given")
        flags = {"kind": kind, "name": name, "maps": maps, "seeds": seeds, "robots": robot, "libraries": library,
                 "planners": planner, "modes": mode, "turn_scale": turn_scale, "drift_m": drift, "noise": noise,
                 "terrains": terrain, "weight": weight, "risk": risk, "clearance": clearance,
                 "resolution_m": resolution, "queries": queries,
                 "time_limit_s": time_limit, "max_cycles": max_cycles, "tracker": False if no_tracker else None}
        flags = {k: v for k, v in flags.items() if v is not None}
        if spec is not None:
            sw = load_spec(spec, flags)
        else:
            sw = sweep_from_dict(None, "arcnav eval", Path.cwd(), flags)
        table_path = _default_out(spec, sw, out)
        log_dir: Path | None
        if no_logs or sw.logs is False:
            log_dir = None
        elif logs is not None:
            log_dir = logs
        elif isinstance(sw.logs, Path):
            log_dir = sw.logs
        else:
            log_dir = _sibling(table_path, ".logs") if sw.kind == "run" else None
        fig_dir = None if no_figures else (figures or _sibling(table_path, ".figures"))
        from arcnav.cli.common import spinner  # noqa: PLC0415

        with spinner("reading the maps and choosing the queries ..."):
            tasks = expand(sw, keep_logs=log_dir is not None)
        if not tasks:
            raise InputError(sw.source, "the sweep has no tasks")
        table = ResultTable.open(table_path)
        try:
            todo = pending_tasks(tasks, table, retry_errors)
            if dry_run:
                typer.echo(f"{len(tasks)} tasks ({sw.kind}), {len(tasks) - len(todo)} already in {table_path}, "
                           f"{len(todo)} to run")
                for t in todo[:20]:
                    typer.echo(f"  {t.key}  {t.params()['command']}")
                if len(todo) > 20:
                    typer.echo(f"  ... and {len(todo) - 20} more")
                return
            progress = _Progress()
            stats = None
            code = 0
            if not todo:
                progress.note(f"all {len(tasks)} tasks are already in {table_path}: nothing to run")
            else:
                cluster = None
                try:
                    with SignalGuard() as guard:   # from before the cluster starts: no moment of the sweep loses a signal
                        try:
                            if not in_process:
                                cluster = connect(workers, scheduler, scheduler_file, connect_timeout, _verbose())
                            stats = run_sweep(tasks, table, cluster, logs=log_dir,
                                              retries=sw.retries if retries is None else retries, retry_errors=retry_errors,
                                              listener=progress, critical=guard.critical, check=guard.recheck)
                        except KeyboardInterrupt as exc:
                            progress.stop()
                            with guard.holding():
                                if cluster is not None:
                                    cluster.close()
                                    cluster = None
                                table.close()
                            done = len(table.select(t.key for t in tasks))
                            name_ = exc.signal_name if isinstance(exc, Interrupted) else "SIGINT"
                            print(f"arcnav: eval: interrupted ({name_}): {done} of {len(tasks)} tasks are in {table_path} "
                                  "(a valid table); run the same command again to finish the rest", file=sys.stderr,
                                  flush=True)
                            raise typer.Exit(exc.exit_code if isinstance(exc, Interrupted) else 130) from None
                        finally:
                            progress.stop()
                finally:
                    if cluster is not None:
                        cluster.close()
                if stats is not None and stats.errors:
                    code = 1
            rows = table.select(t.key for t in tasks)
            table.close()
            _report(rows, fig_dir, sw.name if spec is not None or name else table_path.stem, markdown=False)
            errs = [r for r in rows if r.get("status") == "error"]
            if errs:
                print(f"arcnav: eval: {len(errs)} task(s) could not run (status 'error'), e.g. {errs[0]['reason']}",
                      file=sys.stderr, flush=True)
                code = 1
            typer.echo(f"table: {table_path} ({len(rows)} rows of this sweep, {len(table)} in all)")
            if code:
                raise typer.Exit(code)
        finally:
            table.close()

    @ev.command("report")
    def report_command(
        table: Path = typer.Argument(..., metavar="TABLE.parquet", help="A result table of 'arcnav eval'."),
        by: str | None = typer.Option(None, "--by", metavar="COLS", help="Group by these columns (default: what varies)."),
        kind: str | None = typer.Option(None, "--kind", metavar="plan|run", help="Only the rows of this kind."),
        spec: str | None = typer.Option(None, "--spec", metavar="NAME", help="Only the rows of this sweep."),
        markdown: bool = typer.Option(False, "--markdown", help="Print the summary as a Markdown table."),
        figures: Path | None = typer.Option(None, "--figures", metavar="DIR", help="Figures here (default TABLE.figures/)."),
        no_figures: bool = typer.Option(False, "--no-figures", help="Draw no figures."),
        ompl_log: Path | None = typer.Option(None, "--ompl-log", metavar="FILE", help="plan: an OMPL benchmark log (ompl.tools)."),
    ) -> None:
        """Summarise a result table: success with a Wilson interval, errors, cycles, replans, planning time; figures."""
        from arcnav.eval.table import NAMES, read_rows  # noqa: PLC0415

        rows = read_rows(table)
        if kind is not None:
            if kind not in ("plan", "run"):
                raise InputError("--kind", f"must be plan or run, got {kind!r}")
            rows = [r for r in rows if r.get("kind") == kind]
        if spec is not None:
            rows = [r for r in rows if r.get("spec") == spec]
        kinds = {r.get("kind") for r in rows}
        if len(kinds) > 1:
            raise InputError(str(table), "holds plan and run rows: choose with --kind")
        cols = None
        if by is not None:
            cols = [c.strip() for c in by.split(",") if c.strip()]
            bad = [c for c in cols if c not in NAMES]
            if bad:
                raise InputError("--by", f"unknown column {bad[0]!r}")
        if ompl_log is not None:
            from arcnav.cli.args import check_outputs  # noqa: PLC0415
            from arcnav.eval.report import ompl_log as write_log  # noqa: PLC0415

            check_outputs((("--ompl-log", ompl_log),))
            for p in write_log(rows, ompl_log):
                typer.echo(f"OMPL log: {p}")
        _report(rows, None if no_figures else (figures or _sibling(table, ".figures")), table.stem, markdown, cols)

    app.add_typer(ev, name="eval")


def _report(rows: list[dict[str, Any]], fig_dir: Path | None, title: str, markdown: bool,
            by: list[str] | None = None) -> None:
    from arcnav.eval.report import draw_figures, format_summary, summarise  # noqa: PLC0415

    typer.echo(format_summary(summarise(rows, by), markdown=markdown))
    if fig_dir is not None and rows:
        try:
            fig_dir.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise InputError(str(fig_dir), f"the figure directory cannot be made ({exc.strerror or exc})") from None
        for p in draw_figures(rows, fig_dir, title):
            typer.echo(f"figure: {p}")
