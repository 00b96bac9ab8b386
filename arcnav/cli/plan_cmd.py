"""``arcnav plan MAP`` and ``arcnav bench``: plan gait-cycle sequences; benchmark planners.

``arcnav plan MAP [--start X,Y,DEG] [--goal X,Y,DEG] [--goal-tol XY_M,DEG]
[--library FILE] [--planner NAME] [--resolution M] [--time-limit S] [--json FILE]
[--rrd FILE] [--view] [--risk K] [--weight W] [--backward/--no-backward] [--k1 K1]
[--a3-step DEG] [--seed N]``

Exit codes (formats.md): 0 solved; 1 no plan (reason on stderr); 2 bad input.
"""
from __future__ import annotations

import json
import time
from pathlib import Path
from typing import Any

import typer

from arcnav.cli.args import check_outputs, check_plan_flags
from arcnav.cli.common import GOAL_TOL_HELP, check_k1, check_planner, display_available, library_flag, resolve_query, spinner
from arcnav.cli.knobs import option, options_from_flags
from arcnav.errors import NoSolutionError
from arcnav.planning.options import PlannerOptions
from arcnav.textio import atomic_output, atomic_write_text


def _failure_png(png: Path, ctx: Any, query: Any, map_path: str, planner: str, reason: str) -> None:
    """The --png of a query without a plan: start, goal, tolerance, the reason and the corridor's narrowest gap."""
    from arcnav.planning.diagnose import corridor_bottleneck  # noqa: PLC0415
    from arcnav.viz.plan_png import render_plan_png  # noqa: PLC0415

    try:
        gap = corridor_bottleneck(ctx, query)
    except Exception:  # noqa: BLE001  (the picture goes without the gap rather than not at all)
        gap = None
    doc = {"map": map_path, "planner": planner, "start": list(query.start), "goal": list(query.goal),
           "goal_tolerance": {"xy_m": query.tol_xy_m, "theta_rad": query.tol_theta_rad}, "steps": [],
           "path": [list(query.start)]}
    with atomic_output(png, f"--png {png}") as tmp:
        render_plan_png(tmp, ctx.map, doc, ctx.lib, failure={"reason": reason, "gap": gap})
    typer.echo(f"picture (no plan): {png}", err=True)


def robot_line(ctx: Any) -> str:
    """What the plan was made for, where a newcomer looks: the robot's size and how tightly its library turns."""
    import math  # noqa: PLC0415

    from arcnav.collision.footprint import bulk_half_extents  # noqa: PLC0415

    lib = ctx.lib
    _, half_w = bulk_half_extents(lib, widen=True)
    turn = max((abs(p.dtheta_rad) for p in ctx.successors.primitives), default=0.0)
    return (f"robot {lib.robot_name or '?'}: body {lib.body_length_m:.2f} x {lib.body_width_m:.2f} m "
            f"({2 * half_w:.2f} m across the legs); library {ctx.library_name}: at most {math.degrees(turn):.1f} deg per "
            f"cycle, turning radius {ctx.successors.r_min_m:.2f} m at the largest |A3|")


def register(app: typer.Typer) -> None:
    """Add ``plan`` and ``bench`` to ``app``."""

    @app.command("plan")
    def plan(
        map_path: str = typer.Argument(..., metavar="MAP", help="Map file (ROS .yaml, Moving AI .map, .geojson, arcnav .yaml)."),
        start: str | None = typer.Option(None, "--start", metavar="X,Y,DEG", help="Start pose (m, m, deg); default: the map's scenario."),
        goal: str | None = typer.Option(None, "--goal", metavar="X,Y,DEG", help="Goal pose (m, m, deg); default: the map's scenario."),
        goal_tol: str | None = typer.Option(None, "--goal-tol", metavar="XY_M,DEG", help=GOAL_TOL_HELP),
        library: Path | None = typer.Option(None, "--library", metavar="FILE",
            help="Primitive library (default: the shipped robophysical one)."),
        planner: str = typer.Option("lattice", "--planner", metavar="NAME",
                                    help="lattice (default), ompl-rrt, ompl-kpiece, ompl-est, ompl-sst (if bound), "
                                         "ompl-rrtconnect, ompl-rrtstar."),
        resolution: float | None = typer.Option(None, "--resolution", metavar="M_PER_CELL",
            help="Metres per cell (Moving AI maps; raster of vector maps)."),
        time_limit: float = option(PlannerOptions, "time_limit_s"),
        json_out: Path | None = typer.Option(None, "--json", metavar="FILE", help="Write the plan (arcnav.plan v1) here."),
        rrd: Path | None = typer.Option(None, "--rrd", metavar="FILE", help="Write a Rerun recording of the plan here."),
        view: bool = typer.Option(False, "--view", help="Spawn the Rerun viewer with the recording."),
        png: Path | None = typer.Option(None, "--png", metavar="FILE", help="Draw the plan on the map to a PNG here."),
        risk: float = option(PlannerOptions, "risk_k"),
        weight: float = option(PlannerOptions, "weight"),
        clearance: float = option(PlannerOptions, "clearance_m"),
        backward: bool = option(PlannerOptions, "backward"),
        k1: float = option(PlannerOptions, "k1"),
        a3_step: float = option(PlannerOptions, "a3_step_deg"),
        seed: int = typer.Option(0, "--seed", metavar="N", help="Random seed of the sampling planners."),
        tree: bool = typer.Option(False, "--tree", help="Also log the search tree to the Rerun recording."),
        no_cache: bool = typer.Option(False, "--no-cache",
            help="Do not read or write the preparation cache (swept footprints and tables of the library)."),
    ) -> None:
        """Plan a sequence of gait cycles from start to goal on MAP."""
        from arcnav.cache import DiskCache  # noqa: PLC0415
        from arcnav.maps import load_map  # noqa: PLC0415
        from arcnav.planning.plan import plan_summary, plan_to_dict  # noqa: PLC0415
        from arcnav.planning.service import Planner, PlanRequest  # noqa: PLC0415

        check_planner(planner)
        check_plan_flags(resolution=resolution, seed=seed)
        opts = options_from_flags(PlannerOptions, k1=k1, a3_step_deg=a3_step, backward=backward, weight=weight,
                                  risk_k=risk, time_limit_s=time_limit, clearance_m=clearance)
        check_outputs((("--json", json_out), ("--rrd", rrd), ("--png", png)))
        m = load_map(map_path, resolution_m=resolution)
        query = resolve_query(m, map_path, start, goal, goal_tol)
        lib, lib_name = library_flag(library)
        check_k1(lib, lib_name, k1)
        request = PlanRequest(query, planner, seed=seed, map_name=map_path,
                              record_tree=tree and (rrd is not None or view), check_poses=False)
        with spinner("planning ..."):
            service = Planner(lib, opts, lib_name, disk_cache=DiskCache.default(enabled=not no_cache))
            t_prep = time.perf_counter()
            ctx = service.context(m)
            prep_s = time.perf_counter() - t_prep
            try:
                result = service.plan(m, request)
            except NoSolutionError as exc:
                if png is not None:   # a picture of the query and where it is stuck: what a user looks at first
                    _failure_png(png, ctx, query, map_path, planner, exc.reason)
                raise
        d = plan_to_dict(result)
        d["preparation_time_s"] = prep_s
        if not ctx.sigma_available and opts.risk_k > 0:
            d["risk_note"] = "the library has no sigma: --risk has no effect"
        if json_out is not None:
            atomic_write_text(json_out, json.dumps(d, indent=1) + "\n", f"--json {json_out}")
        typer.echo(plan_summary(result))
        typer.echo(robot_line(ctx))
        typer.echo(f"(map/library preparation {prep_s:.2f} s, verification {float(d.get('verify_time_s', 0.0)):.2f} s)")
        if "risk_note" in d:
            typer.echo(f"note: {d['risk_note']}")
        if rrd is not None or view or png is not None:
            fps = {}
            for st in result.steps:
                if st.primitive not in fps:
                    fps[st.primitive] = ctx.cycles.footprint(st.control)
        if png is not None:
            from arcnav.viz.plan_png import render_plan_png  # noqa: PLC0415

            with atomic_output(png, f"--png {png}") as tmp:
                render_plan_png(tmp, m, d, lib, footprints=fps)
            typer.echo(f"picture: {png}")
        if view and not display_available():
            typer.echo("--view: no display here (DISPLAY and WAYLAND_DISPLAY are unset), so no viewer; "
                       + ("open the recording with `rerun FILE`" if rrd is not None else
                          "write the recording with --rrd FILE and open it with `rerun FILE` where there is one"), err=True)
            view = False
        if rrd is not None or view:
            from arcnav.viz.rerun_log import log_plan_recording  # noqa: PLC0415

            tr = result.tree
            if rrd is not None:
                with atomic_output(rrd, f"--rrd {rrd}") as tmp:
                    log_plan_recording(str(tmp), m, d, lib, footprints=fps, tree=tr)
                typer.echo(f"recording: {rrd}")
            if view:
                try:
                    log_plan_recording(None, m, d, lib, footprints=fps, tree=tr, spawn=True)
                except Exception as exc:  # noqa: BLE001  (the plan is made and written: a viewer that cannot start is a warning)
                    typer.echo(f"--view: the Rerun viewer could not be started ({type(exc).__name__}: {exc})", err=True)

    @app.command("bench")
    def bench(
        maps: list[str] = typer.Argument(None, metavar="MAP...",
            help="Maps with scenarios (default: maps/*.yaml and ../shared/maps-real/*.map)."),
        planners: str = typer.Option("lattice,ompl-rrt,ompl-kpiece,ompl-est,ompl-rrtconnect", "--planners", metavar="A,B,...",
                                     help="Comma-separated planner names (ompl-sst is added when the wheel binds it and 'all' is given)."),
        library: Path | None = typer.Option(None, "--library", metavar="FILE"),
        resolution: float = typer.Option(0.5, "--resolution", metavar="M_PER_CELL", help="Metres per cell for Moving AI maps."),
        queries: int = typer.Option(50, "--queries", metavar="N", help="Queries per Moving AI map."),
        min_length: float = typer.Option(8.0, "--min-length", metavar="M", help="Shortest .scen query used (m, 8-connected optimum)."),
        max_length: float = typer.Option(40.0, "--max-length", metavar="M", help="Longest .scen query used (m)."),
        time_limit: float = option(PlannerOptions, "time_limit_s"),
        log: Path | None = typer.Option(None, "--log", metavar="FILE",
            help="OMPL-format benchmark log (readable by ompl.tools / ompl_benchmark_statistics.py)."),
        json_out: Path | None = typer.Option(None, "--json", metavar="FILE", help="Per-run results as JSON."),
        weight: float = option(PlannerOptions, "weight"),
        risk: float = option(PlannerOptions, "risk_k"),
        backward: bool = option(PlannerOptions, "backward"),
        seed: int = typer.Option(0, "--seed", metavar="N"),
    ) -> None:
        """Run planners on map sets and print success, time, cycles, length, clearance, direction changes, expansions."""
        from arcnav.planning import bench as bench_mod  # noqa: PLC0415

        names = [p.strip() for p in planners.split(",") if p.strip()]
        check_plan_flags(resolution=resolution, seed=seed)
        opts = options_from_flags(PlannerOptions, backward=backward, weight=weight, risk_k=risk, time_limit_s=time_limit)
        check_outputs((("--log", log), ("--json", json_out)))
        lib, lib_name = library_flag(library)
        sets = bench_mod.default_map_sets() if not maps else list(maps)
        from rich.console import Console  # noqa: PLC0415
        from rich.progress import Progress  # noqa: PLC0415

        console = Console(stderr=True)
        with Progress(console=console, transient=True, disable=not console.is_terminal) as prog:
            task = prog.add_task("benchmark", total=None)

            def on_run(name: str, qi: int, n: int, r: object) -> None:
                prog.update(task, advance=1, description=f"{name} query {qi + 1}/{n}")

            result = bench_mod.run_benchmark(sets, names, lib, lib_name, opts, resolution_m=resolution,
                                             n_queries=queries, min_length_m=min_length, max_length_m=max_length,
                                             seed=seed, on_run=on_run)
        if log is not None:
            bench_mod.write_ompl_log(result, log)
        if json_out is not None:
            atomic_write_text(json_out, json.dumps(bench_mod.result_to_dict(result), indent=1) + "\n", f"--json {json_out}")
        typer.echo(bench_mod.format_table(result))
