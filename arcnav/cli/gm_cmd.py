"""`arcnav gm analyze | simulate`: the gait analysis behind the library, and single cycles."""
from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import typer

from arcnav.errors import InputError
from arcnav.textio import atomic_write_text

gm_app = typer.Typer(help="Geometric-mechanics simulation and gait analysis.", no_args_is_help=True,
                     add_completion=False, rich_markup_mode=None)


def _robot_and_gait(robot: str, gait_file: Path | None):
    from arcnav.cli.primitives_cmd import _resolve_robot  # noqa: PLC0415

    return _resolve_robot(robot, gait_file)


def _summary(res) -> tuple[str, dict]:
    """Markdown summary and a JSON-able dict of the analysis."""
    lines = [f"# GM gait analysis: {res.robot.name}", "",
             f"Gait: {res.gait.leg_template} legs, duty factor {res.gait.duty_factor:g}, body-leg phase "
             f"{math.degrees(res.gait.body_leg_phase_rad):.1f} deg, shoulder {math.degrees(res.gait.shoulder_amplitude_rad):.0f} deg; "
             "A3 bounds |w3| for every profile (amplitude A3 / max|f|).", "",
             "## Heading change per cycle (deg) by turning profile, leg template and k1", "",
             "| template | k1 | profile | A3=0 | A3=10 | A3=20 | monotone |", "|---|---|---|---|---|---|---|"]
    data: dict = {"robot": res.robot.name, "profiles": {}, "two_wave_offset": {}, "choice": {}, "linear_vs_exact": {}}
    a3 = res.a3_deg
    i10 = int(np.argmin(np.abs(a3 - 10.0)))
    from arcnav.gm.analysis import is_strictly_monotone  # noqa: PLC0415

    for (t, k1), disp in sorted(res.table.items()):
        for name, d in zip(res.profile_names, disp, strict=True):
            dth = np.degrees(d[:, 2])
            mono = is_strictly_monotone(dth) and abs(dth[0]) < 1e-6
            lines.append(f"| {t} | {k1:g} | {name} | {dth[0]:+.2f} | {dth[i10]:+.2f} | {dth[-1]:+.2f} | "
                         f"{'yes' if mono else 'no'} |")
            data["profiles"].setdefault(t, {}).setdefault(f"{k1:g}", {})[name] = {
                "a3_deg": a3.tolist(), "dtheta_deg": dth.tolist(), "dx_m": d[:, 0].tolist()}
    best = np.abs(res.offset_disp[..., 2]).max(axis=1)
    lines += ["", "## Two-wave circle with an offset centre (best over offset directions)", "",
              "| offset (deg) | best abs(dtheta) (deg/cycle) |", "|---|---|"]
    for o, b in zip(res.offsets_deg, best, strict=True):
        lines.append(f"| {o:g} | {math.degrees(b):.2f} |")
        data["two_wave_offset"][f"{o:g}"] = math.degrees(b)
    ch = res.choice
    lines += ["", "## Profile choice: f = -(cos b - sin b cos 2 phi)/(cos b + sin b)", "",
              "| beta (deg) | monotone (all k1, both directions) | worst abs(dtheta) at A3 = 20 | worst R^2 on [0, 10] |",
              "|---|---|---|---|"]
    for b, m, w, r in zip(ch.betas_deg, ch.monotone, ch.worst_at_bound_deg, ch.worst_r2, strict=True):
        lines.append(f"| {b:g} | {'yes' if m else 'no'} | {w:.2f} | {r:.4f} |")
    lines.append(f"\nchosen beta: {ch.chosen_beta_deg} deg; the library's profile: w3 = A3 * "
                 f"({res.gait.turning_profile.describe()})")
    data["choice"] = {"betas_deg": ch.betas_deg.tolist(), "monotone": ch.monotone.tolist(),
                      "worst_at_bound_deg": ch.worst_at_bound_deg.tolist(), "worst_r2": ch.worst_r2.tolist(),
                      "chosen_beta_deg": ch.chosen_beta_deg}
    lines += ["", "## Linearised (height-function) predictions vs the exact cycle, k1 = 0 (deg)", "",
              "column: A = [xi(e_phi), xi(e_w3)]; tangent: the w3 column as d xi / d w3_dot at the body-wave motion", "",
              "| profile | A3 = 5: column | tangent | exact | A3 = 20: column | tangent | exact |",
              "|---|---|---|---|---|---|---|"]
    for n, vals in res.linear_vs_exact.items():
        v = [math.degrees(x) for x in vals]
        lines.append(f"| {n} | " + " | ".join(f"{x:+.2f}" for x in v) + " |")
        data["linear_vs_exact"][n] = {"a3_deg": [5.0, 20.0], "column_deg": [v[0], v[3]], "tangent_deg": [v[1], v[4]],
                                      "exact_deg": [v[2], v[5]]}
    dist = np.hypot(res.delta_disp[:, 0, 0], res.delta_disp[:, 0, 1])
    i = int(np.argmax(dist))
    lines += ["", "## Body-leg phase offset", "",
              f"fastest straight gait on this {res.deltas_deg[1] - res.deltas_deg[0]:g} deg grid: delta = "
              f"{res.deltas_deg[i]:g} deg ({dist[i] / res.robot.body_length_m:.3f} BL/cycle); "
              f"the chosen gait's turning at A3 = 20 ranges {np.degrees(res.delta_disp[:, 1, 2]).min():+.1f} .. "
              f"{np.degrees(res.delta_disp[:, 1, 2]).max():+.1f} deg/cycle over delta."]
    data["delta"] = {"deltas_deg": res.deltas_deg.tolist(), "straight_distance_m": dist.tolist(),
                     "chosen_a3_20_dtheta_deg": np.degrees(res.delta_disp[:, 1, 2]).tolist()}
    return "\n".join(lines) + "\n", data


@gm_app.command("analyze")
def analyze_cmd(
    out: Path = typer.Option(Path("out/gm-analysis"), "--out", "-o", help="Output directory (PNGs, summary.md, summary.json)."),
    robot: str = typer.Option("robophysical", "--robot", "-r", help="Shipped robot name or a YAML/JSON robot file."),
    gait_file: Path | None = typer.Option(None, "--gait", help="YAML/JSON gait file."),
    quick: bool = typer.Option(False, "--quick", help="Coarser grids (about 4x faster)."),
) -> None:
    """Height functions, turning per profile and leg template, two-wave offset turning, the profile choice."""
    from rich.console import Console  # noqa: PLC0415
    from rich.progress import Progress  # noqa: PLC0415

    from arcnav.gm.analysis import run_analysis  # noqa: PLC0415
    from arcnav.viz.gm_figures import write_figures  # noqa: PLC0415

    rob, gait = _robot_and_gait(robot, gait_file)
    with Progress(console=Console(stderr=True), transient=True) as bar:
        task = bar.add_task("analysis", total=7)
        res = run_analysis(rob, gait, quick=quick,
                           progress=lambda i, n, label: bar.update(task, completed=i, description=label))
    out.mkdir(parents=True, exist_ok=True)
    figs = write_figures(res, out)
    md, data = _summary(res)
    atomic_write_text(out / "summary.md", md)
    atomic_write_text(out / "summary.json", json.dumps(data, indent=1) + "\n")
    typer.echo(md)
    typer.echo("wrote " + ", ".join(str(p) for p in [*figs, out / "summary.md", out / "summary.json"]))


@gm_app.command("simulate")
def simulate_cmd(
    a3_deg: float = typer.Option(0.0, "--a3", help="Turning-wave amplitude A3 in degrees (negative: CW mirror gait)."),
    k1: float = typer.Option(0.0, "--k1", help="Spatial frequency of the turning wave."),
    direction: str = typer.Option("forward", "--direction", help="forward or backward."),
    robot: str = typer.Option("robophysical", "--robot", "-r", help="Shipped robot name or a YAML/JSON robot file."),
    gait_file: Path | None = typer.Option(None, "--gait", help="YAML/JSON gait file."),
    steps: int = typer.Option(384, "--steps", help="Integration steps per cycle."),
) -> None:
    """Simulate one gait cycle and print (dx, dy, dtheta), r, gamma and the marker pose change."""
    from arcnav.gm.integrate import simulate_three_wave  # noqa: PLC0415
    from arcnav.primitives.library import arc_parameters  # noqa: PLC0415

    if direction not in ("forward", "backward"):
        raise InputError("--direction", f"expected forward or backward, got {direction!r}")
    if not (math.isfinite(a3_deg) and math.isfinite(k1)) or steps < 8:
        raise InputError("--a3", "A3 and k1 must be finite and --steps >= 8")
    rob, gait = _robot_and_gait(robot, gait_file)
    res = simulate_three_wave(rob, gait, [(math.radians(a3_deg), k1, direction)], steps_per_cycle=steps,
                              poses_per_cycle=2)
    for label, d in (("body", res.displacement[0]), ("markers", res.marker_displacement[0])):
        r, gam, arc = arc_parameters(*map(float, d))
        typer.echo(f"{label:8s} dx {d[0]:+.4f} m  dy {d[1]:+.4f} m  dtheta {math.degrees(d[2]):+.3f} deg  "
                   f"r {'inf' if r is None else f'{r:.3f} m'}  gamma {math.degrees(gam):+.2f} deg  arc {arc:.4f} m")


def register(app: typer.Typer) -> None:
    """Add this group's commands to ``app``."""
    app.add_typer(gm_app, name="gm")
