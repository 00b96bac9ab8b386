"""`arcnav gm analyze | simulate`: the gait analysis behind the library, and single cycles."""
from __future__ import annotations

import json
import math
from pathlib import Path

import typer

from arcnav.errors import InputError
from arcnav.primitives.control import DIRECTIONS
from arcnav.textio import atomic_write_text

gm_app = typer.Typer(help="Geometric-mechanics simulation and gait analysis.", no_args_is_help=True,
                     add_completion=False, rich_markup_mode=None)


def _robot_and_gait(robot: str, gait_file: Path | None):
    from arcnav.cli.primitives_cmd import _resolve_robot  # noqa: PLC0415

    return _resolve_robot(robot, gait_file)


def _f(x, fmt="+.2f") -> str:
    return "-" if x is None or (isinstance(x, float) and not math.isfinite(x)) else format(x, fmt)


def _summary(res) -> tuple[str, dict]:
    """Markdown summary and a JSON-able dict of the analysis."""
    import numpy as np  # noqa: PLC0415

    from arcnav.gm.analysis import is_strictly_monotone  # noqa: PLC0415
    from arcnav.gm.loads import describe_load_model  # noqa: PLC0415

    g = res.gait
    lines = [f"# GM gait analysis: {res.robot.name}", "",
             f"Gait: {g.leg_template} legs, duty factor {g.duty_factor:g}, body-leg phase "
             f"{math.degrees(g.body_leg_phase_rad):.1f} deg, shoulder {math.degrees(g.shoulder_amplitude_rad):.0f} deg, "
             f"{g.normal_load} normal loads; library profile w3 = A3 * ({g.turning_profile.describe()}); "
             "A3 bounds |w3| for every profile (amplitude A3 / max|f|).", "",
             "## Load models", ""]
    data: dict = {"robot": res.robot.name, "gait_normal_load": g.normal_load, "load_models": {}, "load_table": {},
                  "slopes": {}, "robust_search": {}, "profiles": {}, "two_wave_offset": {}, "linear_vs_exact": {},
                  "plant": res.plant}
    for v in res.load_models:
        rule = describe_load_model(v.robot, v.gait)
        lines.append(f"* **{v.name}**{' (criterion)' if v.in_criterion else ''}: {rule}")
        data["load_models"][v.name] = {"rule": rule, "in_criterion": v.in_criterion}
    a3 = res.a3_deg
    idx = {x: int(np.argmin(np.abs(a3 - x))) for x in (4.0, 10.0, 20.0)}
    lines += ["", "## Heading change per cycle (deg) by turning profile and load model (forward)", "",
              "| profile | k1 | load model | A3=4 | A3=10 | A3=20 | abs(dtheta) increasing | same sign as equal |",
              "|---|---|---|---|---|---|---|---|"]
    for i, name in enumerate(res.load_profile_names):
        for k1 in (0.0, 0.4):
            ref = res.load_table.get(("equal", k1))
            for v in res.load_models:
                d = res.load_table.get((v.name, k1))
                if d is None:
                    continue
                dth = np.degrees(d[i, :, 2])
                same = ref is not None and bool(np.all(np.sign(dth[1:]) == np.sign(np.degrees(ref[i, 1:, 2]))))
                mono = is_strictly_monotone(dth) and abs(dth[0]) < 1e-6
                lines.append(f"| {name} | {k1:g} | {v.name} | {dth[idx[4.0]]:+.2f} | {dth[idx[10.0]]:+.2f} | "
                             f"{dth[idx[20.0]]:+.2f} | {'yes' if mono else 'no'} | {'yes' if same else 'no'} |")
                data["load_table"].setdefault(name, {}).setdefault(v.name, {})[f"{k1:g}"] = {
                    "a3_deg": a3.tolist(), "dtheta_deg": dth.tolist(), "dx_m": d[i, :, 0].tolist()}
    lines += ["", "## Small-amplitude slopes d(dtheta)/dA3 at A3 = 0 (deg per deg), un-normalised basis", "",
              "| load model | k1 | 1 (constant) | sin(phi) | cos(2 phi) |", "|---|---|---|---|---|"]
    for (m, k1), sl in res.slopes.items():
        lines.append(f"| {m} | {k1:g} | {sl[0]:+.4f} | {sl[1]:+.4f} | {sl[2]:+.4f} |")
        data["slopes"].setdefault(m, {})[f"{k1:g}"] = sl.tolist()
    sr = res.search
    lines += ["", "## Robust profile choice: f = c + a sin(phi) + b cos(2 phi), peak 1", "",
              f"Criterion models: {', '.join(sr.models)}; k1 = {', '.join(f'{k:g}' for k in sr.k1_values)}; "
              f"{len(sr.members)} members ({int(sr.pruned.sum())} pruned by their small-A3 slopes, "
              f"{int(sr.robust.sum())} robust); the table: the best robust members of the last stage (every k1, "
              "A3 every 1 deg).", "",
              "| rank | c | a | b | stage | worst abs(dtheta) at A3 = 20 | " +
              " | ".join(f"{m} k1={k:g}" for m in sr.models for k in sr.k1_values) + " |",
              "|---|---|---|---|---|---|" + "---|" * (len(sr.models) * len(sr.k1_values))]
    order = [i for i in np.argsort(-sr.worst_deg, kind="stable") if sr.robust[i] and sr.stage[i] == sr.stage.max()][:12]
    for r, i in enumerate(order, 1):
        c, a_, b_ = sr.members[i]
        cells = " | ".join(_f(float(sr.at20_deg[i, m, k])) for m in range(len(sr.models)) for k in range(len(sr.k1_values)))
        mark = " **(chosen)**" if i == sr.chosen else ""
        lines.append(f"| {r}{mark} | {c:+.3f} | {a_:+.3f} | {b_:+.3f} | {int(sr.stage[i])} | {sr.worst_deg[i]:.2f} | {cells} |")
    data["robust_search"] = {"members": sr.members.tolist(), "stage": sr.stage.tolist(), "robust": sr.robust.tolist(),
                             "pruned": sr.pruned.tolist(), "worst_deg": sr.worst_deg.tolist(), "models": list(sr.models),
                             "k1_values": list(sr.k1_values), "chosen": sr.chosen,
                             "chosen_profile": None if sr.chosen is None else sr.chosen_profile.describe()}
    for label, chk in (("robust choice", res.check), ("library profile", res.library_check)):
        if chk is None:
            lines += ["", f"## {label}: none (no member is robust)"]
            continue
        lines += ["", f"## Check of the {label} (every 1 deg, 384 steps unless --quick)", "",
                  f"criterion holds: **{'yes' if chk.robust else 'no'}**; straight at A3 = 0: max abs(dtheta) "
                  f"{chk.straight_max_deg:.2e} deg; -A3 vs mirror of +A3: max difference {chk.mirror_max:.1e}", "",
                  "| load model | k1 | direction | A3=1 | A3=5 | A3=10 | A3=20 | abs(dtheta) increasing |",
                  "|---|---|---|---|---|---|---|---|"]
        ci = {x: int(np.argmin(np.abs(chk.a3_deg - x))) for x in (1.0, 5.0, 10.0, 20.0)}
        for (m, k1, d), v in chk.dtheta_deg.items():
            lines.append(f"| {m} | {k1:g} | {d} | {v[ci[1.0]]:+.3f} | {v[ci[5.0]]:+.2f} | {v[ci[10.0]]:+.2f} | "
                         f"{v[ci[20.0]]:+.2f} | {'yes' if is_strictly_monotone(v) else 'no'} |")
        data[label.replace(' ', '_')] = {"robust": chk.robust, "a3_deg": chk.a3_deg.tolist(),
                                         "dtheta_deg": {f"{m}|{k1:g}|{d}": v.tolist() for (m, k1, d), v in chk.dtheta_deg.items()}}
    lines += ["", "## Against the physics reference (MuJoCo study, ../shared/docs/mujoco-plant.md), k1 = 0, forward", "",
              "| profile | A3 | " + " | ".join(f"GM {v.name}" for v in res.load_models if v.name != "table") +
              " | plant mu 0.3 / 0.6 / 1.0 | GM with plant loads |",
              "|---|---|" + "---|" * (len([v for v in res.load_models if v.name != "table"]) + 2)]
    for r in res.plant:
        gm = " | ".join(f"{r['gm'][v.name]['dtheta_deg']:+.2f}" for v in res.load_models if v.name != "table")
        pl = " / ".join(_f(x) for x in r["plant_dtheta_deg"].values())
        lines.append(f"| {r['profile']} | {r['a3_deg']:g} | {gm} | {pl} | {_f(r['gm_with_plant_loads_dtheta_deg'])} |")
    lines += ["", "| load model | mean abs error of dtheta vs the plant at mu 0.6 (deg/cycle) | same sign (turning cases) | "
              "error of the straight dx |", "|---|---|---|---|"]
    data["plant_errors"] = {}
    for v in res.load_models:
        if v.name == "table":
            continue
        errs, signs, n_sign, dx_err = [], 0, 0, None
        for r in res.plant:
            ref = r["plant_dtheta_deg"].get("mu 0.6")
            if ref is None:
                continue
            gm = r["gm"][v.name]["dtheta_deg"]
            if r["a3_deg"] == 0.0:
                ref_dx = r["plant_dx_bl"].get("mu 0.6")
                dx_err = r["gm"][v.name]["dx_bl"] / ref_dx - 1.0 if ref_dx else None
                continue
            errs.append(abs(gm - ref))
            if abs(ref) > 0.5:
                n_sign += 1
                signs += int(np.sign(gm) == np.sign(ref))
        mae = float(np.mean(errs)) if errs else float("nan")
        lines.append(f"| {v.name} | {mae:.2f} (over {len(errs)} cases) | {signs} of {n_sign} | "
                     f"{'-' if dx_err is None else f'{100 * dx_err:+.0f} %'} |")
        data["plant_errors"][v.name] = {"mae_dtheta_deg": mae, "same_sign": signs, "turning_cases": n_sign,
                                        "straight_dx_rel_error": dx_err}
    st = [r for r in res.plant if r["a3_deg"] == 0.0]
    if st:
        r = st[0]
        lines.append("\nstraight gait dx per cycle (BL): " + ", ".join(
            f"GM {k} {v['dx_bl']:.3f}" for k, v in r["gm"].items()) + "; plant " +
            " / ".join(_f(x, ".3f") for x in r["plant_dx_bl"].values()))
    sw = res.stiffness_sweep
    data["stiffness_sweep"] = sw
    lines += ["", "## Sensitivity to the foot stiffness (static loads, k1 = 0, forward; dtheta in deg at A3 = "
              + " / ".join(f"{a:g}" for a in sw["a3_deg"]) + ")", "",
              "| foot stiffness (N/m) | straight dx (BL) | " + " | ".join(sw["dtheta_deg"]) + " |",
              "|---|---|" + "---|" * len(sw["dtheta_deg"])]
    for j, k in enumerate(sw["stiffness_n_per_m"]):
        mark = " (robot)" if k == sw["robot_stiffness_n_per_m"] else ""
        cells = " | ".join(" / ".join(f"{x:+.2f}" for x in v[j]) for v in sw["dtheta_deg"].values())
        lines.append(f"| {'rigid' if k is None else f'{k:g}'}{mark} | {sw['straight_dx_bl'][j]:.3f} | {cells} |")
    lines += ["", "## Heading change per cycle (deg) by turning profile, leg template and k1 "
              f"({g.normal_load} loads)", "",
              "| template | k1 | profile | A3=0 | A3=10 | A3=20 | monotone |", "|---|---|---|---|---|---|---|"]
    for (t, k1), disp in sorted(res.table.items()):
        for name, d in zip(res.profile_names, disp, strict=True):
            dth = np.degrees(d[:, 2])
            mono = is_strictly_monotone(dth) and abs(dth[0]) < 1e-6
            lines.append(f"| {t} | {k1:g} | {name} | {dth[0]:+.2f} | {dth[idx[10.0]]:+.2f} | {dth[-1]:+.2f} | "
                         f"{'yes' if mono else 'no'} |")
            data["profiles"].setdefault(t, {}).setdefault(f"{k1:g}", {})[name] = {
                "a3_deg": a3.tolist(), "dtheta_deg": dth.tolist(), "dx_m": d[:, 0].tolist()}
    best = np.abs(res.offset_disp[..., 2]).max(axis=1)
    lines += ["", "## Two-wave circle with an offset centre (best over offset directions)", "",
              "| offset (deg) | best abs(dtheta) (deg/cycle) |", "|---|---|"]
    for o, b in zip(res.offsets_deg, best, strict=True):
        lines.append(f"| {o:g} | {math.degrees(b):.2f} |")
        data["two_wave_offset"][f"{o:g}"] = math.degrees(b)
    lines += ["", "## Linearised (height-function) predictions vs the exact cycle, k1 = 0 (deg)", "",
              "column: A = [xi(e_phi), xi(e_w3)]; tangent: the w3 column as d xi / d w3_dot at the body-wave motion", "",
              "| profile | A3 = 5: column | tangent | exact | A3 = 20: column | tangent | exact |",
              "|---|---|---|---|---|---|---|"]
    for n, vals in res.linear_vs_exact.items():
        v = [math.degrees(x) for x in vals]
        lines.append(f"| {n} | " + " | ".join(f"{x:+.2f}" for x in v) + " |")
        data["linear_vs_exact"][n] = {"a3_deg": [5.0, 20.0], "column_deg": [v[0], v[3]], "tangent_deg": [v[1], v[4]],
                                      "exact_deg": [v[2], v[5]]}
    lines += ["", "## Body-leg phase offset (robust profile)", ""]
    data["delta"] = {"deltas_deg": res.deltas_deg.tolist()}
    for name, dd in res.delta_disp.items():
        dist = np.hypot(dd[:, 0, 0], dd[:, 0, 1])
        i = int(np.argmax(dist))
        lines.append(f"* {name} loads: fastest straight gait on this {res.deltas_deg[1] - res.deltas_deg[0]:g} deg grid at "
                     f"delta = {res.deltas_deg[i]:g} deg ({dist[i] / res.robot.body_length_m:.3f} BL/cycle); turning at "
                     f"A3 = 20 ranges {np.degrees(dd[:, 1, 2]).min():+.1f} .. {np.degrees(dd[:, 1, 2]).max():+.1f} deg/cycle "
                     "over delta.")
        data["delta"][name] = {"straight_distance_m": dist.tolist(), "a3_20_dtheta_deg": np.degrees(dd[:, 1, 2]).tolist()}
    return "\n".join(lines) + "\n", data


@gm_app.command("analyze")
def analyze_cmd(
    out: Path = typer.Option(Path("out/gm-analysis"), "--out", "-o", help="Output directory (PNGs, summary.md, summary.json)."),
    robot: str = typer.Option("robophysical", "--robot", "-r", help="Shipped robot name or a YAML/JSON robot file."),
    gait_file: Path | None = typer.Option(None, "--gait", help="YAML/JSON gait file."),
    quick: bool = typer.Option(False, "--quick", help="Coarser grids (about 4x faster)."),
    load_table: Path | None = typer.Option(None, "--load-table", help="CSV/JSON/YAML table of per-phase foot loads, "
                                           "compared as a further load model (not part of the profile criterion)."),
) -> None:
    """Turning per profile under each load model, the robust profile choice, physics reference, height functions."""
    from rich.console import Console  # noqa: PLC0415
    from rich.progress import Progress  # noqa: PLC0415

    from arcnav.gm.analysis import run_analysis  # noqa: PLC0415
    from arcnav.gm.loads import LoadTable  # noqa: PLC0415
    from arcnav.viz.gm_figures import write_figures  # noqa: PLC0415

    rob, gait = _robot_and_gait(robot, gait_file)
    table_gait = None
    if load_table is not None:
        t = LoadTable.read(load_table)
        if t.n_feet != rob.n_feet:
            raise InputError(load_table, f"load table has {t.n_feet} feet, the robot {rob.n_feet}")
        table_gait = gait.with_(normal_load="table", load_table=t)
    with Progress(console=Console(stderr=True), transient=True) as bar:
        task = bar.add_task("analysis", total=9)
        res = run_analysis(rob, gait, quick=quick, table_gait=table_gait,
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

    if direction not in DIRECTIONS:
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
