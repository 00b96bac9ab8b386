"""`arcnav primitives build | show | plot`: build a library from the GM simulation, print it, draw it."""
from __future__ import annotations

import math
from pathlib import Path

import typer

from arcnav.cli.args import check_outputs, parse_floats
from arcnav.errors import InputError
from arcnav.primitives.control import DIRECTIONS
from arcnav.textio import atomic_output

primitives_app = typer.Typer(help="Build, print and plot primitive libraries.", no_args_is_help=True,
                             add_completion=False, rich_markup_mode=None)


def _resolve_robot(robot: str, gait_file: Path | None, steps_per_cycle: int = 384):
    from arcnav.gm import default_gait, get_robot, load_gait_file, load_robot_file  # noqa: PLC0415
    from arcnav.gm.calibrate import aligned_gait  # noqa: PLC0415

    p = Path(robot)
    if p.suffix.lower() in (".yaml", ".yml", ".json") or p.exists():
        rob, gait = load_robot_file(p)
        if gait is None:  # the shipped gait, with the cycle start re-derived for this geometry
            try:
                gait = aligned_gait(rob, default_gait(rob), steps_per_cycle)
            except ValueError as exc:
                raise InputError(p, f"cannot align the cycle start for this robot: {exc}") from None
    else:
        rob = get_robot(robot)
        gait = default_gait(rob)
    if gait_file is not None:
        gait = load_gait_file(gait_file)
    return rob, gait


@primitives_app.command("build")
def build_cmd(
    out: Path | None = typer.Option(None, "--out", "-o", help="Output file (default: primitives/<robot>.gm-sim.json)."),
    robot: str = typer.Option("robophysical", "--robot", "-r", help="Shipped robot name or a YAML/JSON robot file."),
    gait_file: Path | None = typer.Option(None, "--gait", help="YAML/JSON gait file (overrides the robot's gait)."),
    a3_max_deg: float = typer.Option(20.0, "--a3-max", help="Largest |A3| in degrees."),
    a3_step_deg: float = typer.Option(1.0, "--a3-step", help="A3 spacing in degrees."),
    k1: str = typer.Option("0,0.2,0.4", "--k1", help="Comma-separated k1 values."),
    directions: str = typer.Option("forward,backward", "--directions", help="forward, backward or both."),
    steps: int = typer.Option(360, "--steps", help="Integration steps per cycle (at least)."),
    poses: int = typer.Option(33, "--poses", help="Body poses stored per primitive."),
) -> None:
    """Simulate the GM model and write a primitive library (arcnav.primitives v1)."""
    import numpy as np  # noqa: PLC0415
    from rich.console import Console  # noqa: PLC0415
    from rich.progress import Progress  # noqa: PLC0415

    from arcnav.gm.integrate import effective_steps  # noqa: PLC0415
    from arcnav.primitives.build import build_library  # noqa: PLC0415
    from arcnav.primitives.library import save_library  # noqa: PLC0415

    if steps < 8 or poses < 2:
        raise InputError("--steps", "need --steps >= 8 and --poses >= 2")
    check_outputs((("--out", out),))
    rob, gait = _resolve_robot(robot, gait_file, effective_steps(steps, poses))
    if not (a3_step_deg > 0 and a3_max_deg >= 0 and math.isfinite(a3_max_deg)):
        raise InputError("--a3-step", "A3 step must be positive and --a3-max non-negative")
    n = int(round(a3_max_deg / a3_step_deg))
    a3s = np.round(np.arange(-n, n + 1) * a3_step_deg, 10)
    k1s = parse_floats(k1, "--k1")
    dirs = tuple(d.strip() for d in directions.split(",") if d.strip())
    if not dirs or any(d not in DIRECTIONS for d in dirs):
        raise InputError("--directions", f"expected forward and/or backward, got {directions!r}")
    out_path = out if out is not None else Path("primitives") / f"{rob.name}.gm-sim.json"
    console = Console(stderr=True)
    with Progress(console=console, transient=True) as bar:
        task = bar.add_task(f"simulating {rob.name}", total=len(k1s) * len(dirs))
        lib = build_library(rob, gait, a3_deg=a3s, k1_values=k1s, directions=dirs, steps_per_cycle=steps,
                            poses_per_cycle=poses, progress=lambda done, total: bar.update(task, completed=done))
    save_library(lib, out_path)
    typer.echo(f"wrote {out_path}: {len(lib)} primitives ({rob.name}, profile w3 = A3 * "
               f"({gait.turning_profile.describe()}), {gait.leg_template} legs)")


@primitives_app.command("show")
def show_cmd(
    file: Path = typer.Argument(..., help="A primitive library file."),
    k1: float | None = typer.Option(None, "--k1", help="Only this k1."),
    direction: str | None = typer.Option(None, "--direction", help="Only forward or backward."),
) -> None:
    """Print a library's primitives as a table."""
    from rich.console import Console  # noqa: PLC0415
    from rich.table import Table  # noqa: PLC0415

    from arcnav.primitives.library import load_library  # noqa: PLC0415

    lib = load_library(file)
    if direction is not None and direction not in DIRECTIONS:
        raise InputError("--direction", f"expected forward or backward, got {direction!r}")
    prims = lib.select(k1, direction)
    if not prims:
        raise InputError(file, "no primitives match the selection")
    rob = lib.robot
    prov = lib.provenance
    title = (f"{file} - robot {rob.get('name')} ({rob.get('n_segments')} segments, "
             f"{float(rob['body_length_m']):.2f} x {float(rob['body_width_m']):.2f} m), "
             f"gait {lib.gait.get('leg_template')} / {lib.gait.get('turning_formula', lib.gait.get('turning_profile'))}, "
             f"source {prov.get('source')} {prov.get('created', '')}")
    table = Table(title=title, title_justify="left")
    for col in ("id", "A3 deg", "k1", "dir", "dx m", "dy m", "dtheta deg", "radius m", "gamma deg", "arc m"):
        table.add_column(col, justify="right")
    for p in sorted(prims, key=lambda p: (p.k1, p.direction, p.a3_deg)):
        table.add_row(p.id, f"{p.a3_deg:+.1f}", f"{p.k1:.2f}", p.direction[0],
                      f"{p.dx_m:+.4f}", f"{p.dy_m:+.4f}", f"{math.degrees(p.dtheta_rad):+.2f}",
                      "inf" if p.radius_m is None else f"{p.radius_m:.3f}",
                      f"{math.degrees(p.gamma_rad):+.2f}", f"{p.arc_length_m:.4f}")
    Console(width=160).print(table)


@primitives_app.command("plot")
def plot_cmd(
    file: Path = typer.Argument(..., help="A primitive library file."),
    out: Path = typer.Option(..., "--out", "-o", help="Output PNG."),
) -> None:
    """Draw heading change, curvature, gamma and arc length per cycle against A3."""
    from arcnav.primitives.library import load_library  # noqa: PLC0415
    from arcnav.viz.library_plot import plot_library  # noqa: PLC0415

    lib = load_library(file)
    if out.suffix.lower() != ".png":
        raise InputError("--out", f"expected a .png file name, got {str(out)!r}")
    check_outputs((("--out", out),))
    with atomic_output(out, f"--out {out}") as tmp:
        plot_library(lib, tmp, title=str(file))
    typer.echo(f"wrote {out}")


def register(app: typer.Typer) -> None:
    """Add this group's commands to ``app``."""
    app.add_typer(primitives_app, name="primitives")
