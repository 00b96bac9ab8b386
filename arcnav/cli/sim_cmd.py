"""``arcnav sim``: the MuJoCo plant's experiments, physics files and model.

* ``arcnav sim experiment [--robot NAME|FILE] [--physics FILE] [--library LIB] [--a3 LIST] [--k1 LIST]
  [--direction forward|backward|both] [--trials N] [--cycles N] [--terrain NAME] [--friction MU]
  [--seed N] [--timestep-s S] [--jobs N] --out TRACKS.csv [--plot PNG] [--rrd FILE]``:
  the seed paper's protocol on the plant (:mod:`arcnav.sim.experiment`), written as the tracks CSV
  ``arcnav calibrate`` reads; ``--plot`` draws heading change, curvature, arc length and gamma against
  A3 for the simulated library, the plant's measurements and the library calibrated to them.
* ``arcnav sim transitions --library LIB --out LIB_OUT [--a3 LIST] [--k1 K] [--direction forward|backward|both]
  [--no-backoff] [--trials N] [--terrain NAME] [--friction MU] [--seed N] [--timestep-s S] [--jobs N] [--blend F]``:
  the first cycle after a change of command, measured on the plant for every pair of A3 values (and the
  back-off's direction changes), written into a copy of the library as its transition model
  (:mod:`arcnav.sim.transitions`, :mod:`arcnav.primitives.transitions`).
* ``arcnav sim info [--robot NAME|FILE] [--physics FILE]``: the physics file, its terrains and every
  assumed value.
* ``arcnav sim mjcf [--robot ...] [--terrain NAME] [--world MAP] --out MODEL.xml``: the generated MJCF
  (open it in MuJoCo's viewer: ``python -m mujoco.viewer --mjcf MODEL.xml``).

Bad input (a malformed physics file, an unknown terrain, a robot without a physics file, bad lists)
is one line naming the file or flag, exit 2.
"""
from __future__ import annotations

import hashlib
import logging
import math
import sys
import time
from pathlib import Path
from typing import Any

import typer

from arcnav.cli.args import MAX_SEED, check_number, check_outputs, parse_floats
from arcnav.errors import InputError

log = logging.getLogger(__name__)

DIRECTIONS = {"forward": ("forward",), "backward": ("backward",), "both": ("forward", "backward")}


def _robot_and_physics(robot: str | None, physics: Path | None, library: Path | None) -> tuple[Any, Path, Any]:
    """``(library, library path, physics spec)`` from the flags (see the commands' help)."""
    from arcnav.gm.robot import ROBOTS  # noqa: PLC0415
    from arcnav.primitives.library import default_library_path, load_library  # noqa: PLC0415
    from arcnav.sim.physics import load_physics, physics_path_for  # noqa: PLC0415

    robot_is_file = robot is not None and Path(robot).suffix.lower() in (".yaml", ".yml", ".json")
    if robot is not None and robot_is_file and physics is None:
        physics = physics_path_for(Path(robot))   # a robot file without a physics file: say so first
    if library is not None:
        lib_path = Path(library)
    else:
        name = robot or "robophysical"
        if name not in ROBOTS:
            raise InputError("--library", f"robot {name!r} has no shipped library: give --library FILE (a GM library of it)")
        lib_path = default_library_path(name, calibrated=False)
    lib = load_library(lib_path)
    lib_robot = lib.robot_name
    if robot is not None and not robot_is_file and robot != lib_robot:
        raise InputError(lib_path, f"is a library of robot {lib_robot!r}, not {robot!r}")
    phys_path = Path(physics) if physics is not None else physics_path_for(lib_robot)
    spec = load_physics(phys_path)
    if spec.robot != lib_robot:
        raise InputError(phys_path, f"is for robot {spec.robot!r}, the library's robot is {lib_robot!r}")
    return lib, lib_path, spec


def _progress():
    from rich.console import Console  # noqa: PLC0415
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeRemainingColumn  # noqa: PLC0415

    return Progress(TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(), TimeRemainingColumn(),
                    console=Console(stderr=True), transient=True, disable=not sys.stderr.isatty())


def calibrate_to_trials(sim: Any, trials: Any, source: str) -> tuple[Any, Any]:
    """``(CalibrationResult, marker model)``: ``sim`` calibrated to ``trials`` as ``arcnav calibrate`` does."""
    from arcnav.primitives.calibration import calibrate_library  # noqa: PLC0415
    from arcnav.primitives.measure import MeasureOptions, aggregate, marker_separation_m, measure_trials  # noqa: PLC0415
    from arcnav.primitives.synthetic_tracks import markers_matching  # noqa: PLC0415

    mk, desc = markers_matching(sim, marker_separation_m(trials))
    tm = measure_trials(trials, MeasureOptions(period_s=sim.period_s))
    meas = aggregate(tm)
    if not meas:
        raise InputError(source, "no usable trial to calibrate against (all rejected by the measurement)")
    prov = {"source": "calibrated", "tool": "arcnav sim experiment --plot", "fitted_to": {"tracks": source},
            "marker_model": desc}
    return calibrate_library(sim, meas, prov, period_s=sim.period_s, markers=mk, source=source), mk



def _check_physics_flags(timestep_s: float | None, friction: float | None) -> None:
    """``--timestep-s`` (positive, at most 0.01 s for this model) and ``--friction`` (positive), when given."""
    if timestep_s is not None:
        check_number("--timestep-s", timestep_s, positive=True)
        if timestep_s > 0.01:
            raise InputError("--timestep-s", f"must be at most 0.01 s for this model, got {timestep_s:g}")
    if friction is not None:
        check_number("--friction", friction, positive=True)

def register(app: typer.Typer) -> None:
    """Add the ``sim`` command group to ``app``."""
    sim_app = typer.Typer(name="sim", help="The MuJoCo physics plant: experiments, physics files, the model.",
                          no_args_is_help=True, rich_markup_mode=None)
    app.add_typer(sim_app, name="sim")

    @sim_app.command("experiment")
    def experiment(
        robot: str | None = typer.Option(None, "--robot", metavar="NAME|FILE",
                                         help="Shipped robot (robophysical, major_tom) or a robot file with a .physics.yaml beside it."),
        physics: Path | None = typer.Option(None, "--physics", metavar="FILE", help="Physics file (default: the robot's)."),
        library: Path | None = typer.Option(None, "--library", metavar="LIB",
                                            help="GM library whose gait the robot walks (default: the robot's gm-sim library)."),
        a3: str = typer.Option("-20,-15,-10,-5,0,5,10,15,20", "--a3", metavar="LIST", help="A3 values (deg, comma-separated)."),
        k1: str = typer.Option("0,0.2,0.4", "--k1", metavar="LIST", help="k1 values (comma-separated)."),
        direction: str = typer.Option("both", "--direction", metavar="forward|backward|both", help="Walking directions."),
        trials: int = typer.Option(5, "--trials", metavar="N", help="Trials per setting."),
        cycles: int = typer.Option(3, "--cycles", metavar="N", help="Measured cycles per trial (after one settling cycle)."),
        terrain: str | None = typer.Option(None, "--terrain", metavar="NAME", help="Terrain preset (default: the physics file's)."),
        friction: float | None = typer.Option(None, "--friction", metavar="MU", help="Override the terrain's friction."),
        seed: int = typer.Option(0, "--seed", metavar="N", help="Seed of start poses, friction spread and marker noise."),
        timestep_s: float | None = typer.Option(None, "--timestep-s", metavar="S", help="Physics time step (default: the file's)."),
        jobs: int = typer.Option(1, "--jobs", metavar="N", help="Worker processes (settings run in parallel)."),
        out: Path = typer.Option(..., "--out", metavar="TRACKS.csv", help="Tracks CSV to write (arcnav calibrate reads it)."),
        plot: Path | None = typer.Option(None, "--plot", metavar="PNG", help="Figure: library, plant and calibrated library."),
        rrd: Path | None = typer.Option(None, "--rrd", metavar="FILE", help="Rerun recording of the physics body, trial after trial."),
    ) -> None:
        """Run the seed paper's experiment protocol on the MuJoCo plant and write the marker tracks."""
        from arcnav.primitives.tracks import write_tracks  # noqa: PLC0415
        from arcnav.sim.experiment import ExperimentProtocol, describe, run_experiment  # noqa: PLC0415

        if direction not in DIRECTIONS:
            raise InputError("--direction", f"must be forward, backward or both, got {direction!r}")
        a3_list = tuple(parse_floats(a3, "--a3", form="A3 values in degrees"))
        k1_list = tuple(parse_floats(k1, "--k1", form="k1 values"))
        if any(abs(v) > 90 for v in a3_list):
            raise InputError("--a3", f"A3 values are degrees within +-90, got {a3!r}")
        for flag, v in (("--trials", trials), ("--cycles", cycles), ("--jobs", jobs)):
            if v < 1:
                raise InputError(flag, f"must be at least 1, got {v}")
        if not 0 <= seed <= MAX_SEED:
            raise InputError("--seed", f"must be an integer in 0 .. 2^63-1, got {seed}")
        _check_physics_flags(timestep_s, friction)
        check_outputs([("--out", out), ("--plot", plot), ("--rrd", rrd)])
        lib, lib_path, spec = _robot_and_physics(robot, physics, library)
        ter = spec.terrain(terrain, friction)
        for k in k1_list:
            if not any(math.isclose(k, v, abs_tol=1e-9) for v in lib.k1_values()):
                raise InputError("--k1", f"{k:g} is not in the library {lib_path} (k1 = {', '.join(f'{v:g}' for v in lib.k1_values())})")
        for d in DIRECTIONS[direction]:
            if d not in lib.directions():
                raise InputError("--direction", f"the library {lib_path} has no {d} primitives")
        protocol = ExperimentProtocol(a3_deg=a3_list, k1=k1_list, directions=DIRECTIONS[direction], trials=trials,
                                      cycles=cycles, seed=seed)
        dt = spec.simulation.timestep_s if timestep_s is None else timestep_s
        n_set = len(protocol.settings())
        typer.echo(f"plant: {spec.robot} on {ter.name} (friction {ter.friction:g}), dt {dt * 1e3:g} ms; "
                   f"{n_set} settings x {trials} trials x {1 + cycles} cycles", err=True)
        t0 = time.perf_counter()
        with _progress() as bar:
            task = bar.add_task("experiment", total=n_set)
            result = run_experiment(lib, spec, protocol, terrain=terrain, friction=friction, timestep_s=timestep_s,
                                    jobs=jobs, progress=lambda d, n: bar.update(task, completed=d),
                                    record_rate_hz=10.0 if rrd is not None else None, library_path=str(lib_path))
        wall = time.perf_counter() - t0
        notes = describe(str(lib_path), spec, ter, protocol, dt)
        write_tracks(result.trials, out, comments=notes, extra_columns=("source",))
        faulted = [r for r in result.records if r.faults]
        worst = max((r.max_tracking_error_deg for r in result.records), default=0.0)
        typer.echo(f"wrote {out}: {len(result.records)} trials, {result.sim_time_s:.0f} s simulated in {wall:.1f} s "
                   f"({result.sim_time_s / max(wall, 1e-9):.1f} x real time); largest tracking error {worst:.1f} deg")
        if faulted:
            typer.echo(f"warning: {len(faulted)} trial(s) reported servo faults, e.g. trial {faulted[0].trial.trial_id} "
                       f"A3 {faulted[0].trial.a3_deg:g}: {faulted[0].faults[0]}", err=True)
        if plot is not None:
            from arcnav.viz.calibration_plot import plot_calibration  # noqa: PLC0415

            res, mk = calibrate_to_trials(lib, result.trials, str(out))
            title = (f"{spec.robot} on the MuJoCo plant ({ter.name}, mu {ter.friction:g}): GM library, plant "
                     f"measurements, calibrated")
            plot_calibration(res, lib, plot, title=title, markers=mk)
            typer.echo(f"wrote {plot}")
        if rrd is not None:
            from arcnav.viz.physics_rerun import log_body_recording  # noqa: PLC0415

            r = lib.robot
            log_body_recording(rrd, result.body, float(r["segment_length_m"]), float(r["segment_width_m"]),
                               name=f"arcnav sim experiment {spec.robot}", notes=notes)
            typer.echo(f"wrote {rrd}")

    @sim_app.command("transitions")
    def transitions(
        library: Path = typer.Option(..., "--library", metavar="LIB",
                                     help="The library to extend (usually the one calibrated to the plant); its gait is walked."),
        out: Path = typer.Option(..., "--out", metavar="LIB_OUT", help="Library file to write: LIB plus its transition model."),
        physics: Path | None = typer.Option(None, "--physics", metavar="FILE", help="Physics file (default: the robot's)."),
        a3: str = typer.Option("-20,-15,-10,-5,0,5,10,15,20", "--a3", metavar="LIST", help="A3 grid (deg, comma-separated)."),
        k1: float = typer.Option(0.0, "--k1", metavar="K", help="k1 of the measured cycles."),
        direction: str = typer.Option("forward", "--direction", metavar="forward|backward|both",
                                      help="Directions whose A3 changes are measured."),
        backoff: bool = typer.Option(True, "--backoff/--no-backoff",
                                     help="Also forward -> straight backward -> forward (the executor's back-off)."),
        trials: int = typer.Option(3, "--trials", metavar="N", help="Trials per pair."),
        terrain: str | None = typer.Option(None, "--terrain", metavar="NAME", help="Terrain preset (default: the physics file's)."),
        friction: float | None = typer.Option(None, "--friction", metavar="MU", help="Override the terrain's friction."),
        seed: int = typer.Option(0, "--seed", metavar="N", help="Seed of start poses, friction spread and marker noise."),
        timestep_s: float | None = typer.Option(None, "--timestep-s", metavar="S", help="Physics time step (default: the file's)."),
        jobs: int = typer.Option(1, "--jobs", metavar="N", help="Worker processes (pairs run in parallel)."),
        blend: float = typer.Option(0.5, "--blend", metavar="F", help="The robot's blend fraction (DynamixelRobot's default)."),
    ) -> None:
        """Measure transition cycles on the MuJoCo plant and write the library with its transition model."""
        import numpy as np  # noqa: PLC0415

        from arcnav.primitives.library import save_library  # noqa: PLC0415
        from arcnav.primitives.transitions import with_transitions  # noqa: PLC0415
        from arcnav.sim.transitions import TransitionProtocol, measure_transitions  # noqa: PLC0415

        if direction not in DIRECTIONS:
            raise InputError("--direction", f"must be forward, backward or both, got {direction!r}")
        a3_list = tuple(parse_floats(a3, "--a3", form="A3 values in degrees"))
        if any(abs(v) > 90 for v in a3_list) or len(set(a3_list)) < 2:
            raise InputError("--a3", f"want at least two distinct A3 values in degrees within +-90, got {a3!r}")
        for flag, v in (("--trials", trials), ("--jobs", jobs)):
            if v < 1:
                raise InputError(flag, f"must be at least 1, got {v}")
        if not 0 <= seed <= MAX_SEED:
            raise InputError("--seed", f"must be an integer in 0 .. 2^63-1, got {seed}")
        check_number("--blend", blend)
        if not 0.0 <= blend <= 1.0:
            raise InputError("--blend", f"must be in [0, 1], got {blend:g}")
        _check_physics_flags(timestep_s, friction)
        check_outputs([("--out", out)])
        lib, lib_path, spec = _robot_and_physics(None, physics, library)
        spec.terrain(terrain, friction)
        if not any(math.isclose(k1, v, abs_tol=1e-9) for v in lib.k1_values()):
            raise InputError("--k1", f"{k1:g} is not in the library {lib_path} (k1 = {', '.join(f'{v:g}' for v in lib.k1_values())})")
        dirs = DIRECTIONS[direction]
        for d in dirs + (("forward", "backward") if backoff else ()):
            if d not in lib.directions():
                raise InputError("--direction" if d in dirs else "--backoff", f"the library {lib_path} has no {d} primitives")
        lo, hi = lib.a3_range_deg(k1, "forward")
        if min(a3_list) < lo - 1e-9 or max(a3_list) > hi + 1e-9:
            raise InputError("--a3", f"A3 values must lie in the library's range [{lo:g}, {hi:g}] deg")
        protocol = TransitionProtocol(a3_deg=a3_list, k1=k1, directions=dirs, backoff=backoff, trials=trials, seed=seed,
                                      blend_fraction=blend)
        pairs = protocol.pairs()
        typer.echo(f"plant: {spec.robot}, {len(pairs)} transitions x {trials} trials x {protocol.settle_cycles + 2} cycles",
                   err=True)
        t0 = time.perf_counter()
        try:
            with _progress() as bar:
                task = bar.add_task("transitions", total=len(pairs))
                model, trials_out = measure_transitions(lib, spec, protocol, terrain=terrain, friction=friction,
                                                        timestep_s=timestep_s, jobs=jobs, library_path=str(lib_path),
                                                        progress=lambda d, n: bar.update(task, completed=d))
        except ValueError as exc:
            raise InputError(lib_path, str(exc)) from None
        wall = time.perf_counter() - t0
        save_library(with_transitions(lib, model), out)
        worst = max((t.max_tracking_error_deg for t in trials_out), default=0.0)
        faulted = [t for t in trials_out if t.faults]
        ex = np.array([t.excess[2] for t in trials_out if t.excess is not None])
        typer.echo(f"wrote {out}: {len(pairs)} transitions, {len(trials_out)} trials in {wall:.0f} s; excess heading "
                   f"change per transition cycle median |{math.degrees(float(np.median(np.abs(ex)))):.2f}| deg, largest "
                   f"|{math.degrees(float(np.abs(ex).max())):.2f}| deg; largest tracking error {worst:.1f} deg")
        if faulted:
            typer.echo(f"warning: {len(faulted)} trial(s) reported servo faults, e.g. {faulted[0].faults[0]}", err=True)

    @sim_app.command("info")
    def info(
        robot: str | None = typer.Option(None, "--robot", metavar="NAME|FILE", help="Shipped robot or robot file."),
        physics: Path | None = typer.Option(None, "--physics", metavar="FILE", help="Physics file."),
    ) -> None:
        """Show a physics file: the robot, servos, terrains and every assumed value."""
        from arcnav.sim.physics import load_physics, physics_path_for  # noqa: PLC0415

        path = Path(physics) if physics is not None else physics_path_for(robot or "robophysical")
        spec = load_physics(path)
        digest = hashlib.sha256(path.read_bytes()).hexdigest()[:12]
        lines = [f"{path} (sha256 {digest}): robot {spec.robot}, wiring {spec.servo_map_path}",
                 f"  time step {spec.simulation.timestep_s * 1e3:g} ms, {spec.simulation.integrator}, {spec.contact.cone} cone",
                 "  servos: " + "; ".join(f"{k} {v.stall_torque_nm:g} N m stall, {v.no_load_speed_rad_s:g} rad/s no-load"
                                          for k, v in spec.servos.items()),
                 f"  terrains (default {spec.default_terrain}):"]
        for t in spec.terrains.values():
            hf = "" if t.heightfield is None else (f", height field rms {t.heightfield.rms_height_m * 1e3:g} mm, "
                                                   f"correlation {t.heightfield.correlation_length_m:g} m")
            lines.append(f"    {t.name}: friction {t.friction:g}, solref {list(t.solref)}{hf}  {t.description}")
        assumed = spec.assumed()
        lines.append(f"  assumed ({len(assumed)} of {len(spec.sources)} sources):")
        lines += [f"    {k}: {v}" for k, v in assumed.items()]
        typer.echo("\n".join(lines))

    @sim_app.command("mjcf")
    def mjcf(
        robot: str | None = typer.Option(None, "--robot", metavar="NAME|FILE", help="Shipped robot or robot file."),
        physics: Path | None = typer.Option(None, "--physics", metavar="FILE", help="Physics file."),
        library: Path | None = typer.Option(None, "--library", metavar="LIB", help="Library (its robot)."),
        terrain: str | None = typer.Option(None, "--terrain", metavar="NAME", help="Terrain preset."),
        friction: float | None = typer.Option(None, "--friction", metavar="MU", help="Override the terrain's friction."),
        world: str | None = typer.Option(None, "--world", metavar="MAP", help="A map whose obstacles become static geoms."),
        seed: int = typer.Option(0, "--seed", metavar="N", help="Seed of the rough ground."),
        out: Path = typer.Option(..., "--out", metavar="MODEL.xml", help="MJCF file to write."),
    ) -> None:
        """Write the generated MJCF model (a rough ground's heights go to MODEL.hfield.bin beside it)."""
        import numpy as np  # noqa: PLC0415

        from arcnav.maps import load_map  # noqa: PLC0415
        from arcnav.sim.robot import build_plant  # noqa: PLC0415
        from arcnav.textio import atomic_write_bytes, atomic_write_text  # noqa: PLC0415

        if not 0 <= seed <= MAX_SEED:
            raise InputError("--seed", f"must be an integer in 0 .. 2^63-1, got {seed}")
        check_outputs([("--out", out)])
        lib, _, spec = _robot_and_physics(robot, physics, library)
        wmap = load_map(world) if world is not None else None
        plant, _ = build_plant(lib, spec, world=wmap, terrain=terrain, friction=friction,
                               rng=np.random.default_rng(seed).spawn(2)[0])
        xml = plant.xml
        if plant.heightfield is not None:
            z = np.asarray(plant.heightfield.heights_m, dtype=np.float32)
            norm = ((z - z.min()) / max(float(z.max() - z.min()), 1e-9)).astype(np.float32)
            bin_path = out.with_suffix(".hfield.bin")
            atomic_write_bytes(bin_path, np.array(norm.shape, dtype=np.int32).tobytes() + norm.tobytes())
            import xml.etree.ElementTree as ET  # noqa: PLC0415

            root = ET.fromstring(xml)
            hf = root.find("./asset/hfield")
            if hf is not None:   # MuJoCo takes the grid size from the file
                hf.attrib.pop("nrow", None)
                hf.attrib.pop("ncol", None)
                hf.set("file", bin_path.name)
            xml = ET.tostring(root, encoding="unicode")
        atomic_write_text(out, xml)
        typer.echo(f"wrote {out}: {plant.model.nbody} bodies, {plant.model.njnt} joints, {plant.model.nu} actuators, "
                   f"{len(plant.obstacles)} obstacle geoms")
