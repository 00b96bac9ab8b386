"""``arcnav map ...``: inspect map files.

``arcnav map info MAP [--resolution M] [--unknown-free] [--json] [--png FILE]``
prints what was read (format, size, resolution, bounds, occupied fraction,
obstacles, scenario); bad input is one line on stderr and exit 2 (raised as
:class:`~arcnav.errors.InputError`, printed by :mod:`arcnav.cli.main`).
"""
from __future__ import annotations

import json
from pathlib import Path

import typer

from arcnav.errors import InputError


def register(app: typer.Typer) -> None:
    """Add the ``map`` group to ``app``."""
    group = typer.Typer(name="map", help="Inspect map files (ROS map_server YAML, Moving AI .map, GeoJSON, arcnav YAML).",
                        no_args_is_help=True, add_completion=False, pretty_exceptions_enable=False,
                        rich_markup_mode=None)

    @group.command("info")
    def info(
        map_path: str = typer.Argument(..., metavar="MAP", help="Map file: ROS .yaml, Moving AI .map, .geojson, arcnav .yaml."),
        resolution: float | None = typer.Option(
            None, "--resolution", metavar="M_PER_CELL",
            help="Metres per cell: required for Moving AI maps; the raster resolution of vector maps."),
        unknown_free: bool = typer.Option(False, "--unknown-free", help="Treat unknown cells (ROS maps) as free."),
        as_json: bool = typer.Option(False, "--json", help="Print one JSON object instead of the table."),
        png: Path | None = typer.Option(None, "--png", metavar="FILE", help="Also draw the map to this PNG."),
    ) -> None:
        """Print what was read from MAP (and why it will not load, if it does not)."""
        from arcnav.maps import load_map  # noqa: PLC0415  (keep `arcnav --help` fast)
        from arcnav.maps.summary import map_summary, summary_lines  # noqa: PLC0415

        m = load_map(map_path, resolution_m=resolution, unknown_is_free=unknown_free)
        if png is not None:
            _write_png(m, png)
        if as_json:
            summary = map_summary(m)
            if png is not None:
                summary["png"] = str(png)
            typer.echo(json.dumps(summary, allow_nan=False))
            return
        rows = summary_lines(m)
        if png is not None:
            rows.append(("png", str(png)))
        width = max(len(k) for k, _ in rows)
        for key, text in rows:
            typer.echo(f"{key:<{width}}  {text}")

    app.add_typer(group, name="map")


def _write_png(m: object, png: Path) -> None:
    from arcnav.viz.map_png import save_map_png  # noqa: PLC0415

    if png.suffix.lower() != ".png":
        raise InputError("--png", f"{png}: the file name must end in .png")
    from arcnav.textio import atomic_output, check_writable  # noqa: PLC0415

    check_writable(png, f"--png {png}")
    with atomic_output(png, f"--png {png}") as tmp:
        save_map_png(m, tmp)
