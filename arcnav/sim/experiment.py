"""The seed paper's experiment protocol on the plant: marker tracks that ``arcnav calibrate`` reads.

For every setting ``(A3, k1, direction)`` of an :class:`ExperimentProtocol`
and every trial: the robot is placed on open ground at a seeded random pose
(position within ``position_spread_m`` of the origin, any heading), standing
in the phase-0 shape of the setting's gait (so no start transient but the
one the settling cycle absorbs), with the ground's friction scaled by a
seeded factor ``1 + N(0, friction_spread)`` (trial-to-trial variation of a
real floor). It runs ``settle_cycles`` gait cycles, then ``cycles`` measured
ones, all through the servo layer (``DynamixelRobot`` on a
:class:`~arcnav.sim.servos.MujocoBus`). During the measured cycles an overhead
camera stand-in samples the head and tail markers at ``camera_fps`` with the
physics file's marker noise. Each trial becomes a
:class:`~arcnav.primitives.tracks.Trial` (the tracks CSV's columns and units;
``source = mujoco:<robot>:<terrain>``; times from the first measured frame).

Seeds: each trial's randomness comes from ``(seed, A3, k1, direction, trial)``,
so a setting's trials do not change when other settings are added, and the
result does not depend on ``jobs`` (settings run in worker processes).
"""
from __future__ import annotations

import logging
import math
import zlib
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from arcnav.eval.pool import process_map
from arcnav.execution.robot_interface import CycleCommand
from arcnav.primitives.control import Direction
from arcnav.primitives.library import PrimitiveLibrary
from arcnav.primitives.tracks import Trial
from arcnav.sim.physics import PhysicsSpec
from arcnav.sim.plant import Plant
from arcnav.sim.record import BodyFrames, BodyRecorder
from arcnav.sim.robot import MujocoRobot, build_plant, gait_shape
from arcnav.sim.servos import MujocoBus
from arcnav.sim.tracker import PlantTracker

__all__ = ["ExperimentProtocol", "TrialRecord", "ExperimentResult", "run_experiment", "run_setting", "DEFAULT_A3_DEG"]

log = logging.getLogger(__name__)

DEFAULT_A3_DEG = (-20.0, -15.0, -10.0, -5.0, 0.0, 5.0, 10.0, 15.0, 20.0)


@dataclass(frozen=True)
class ExperimentProtocol:
    """What to run (module doc). ``camera_fps`` ``None``: the physics file's tracker rate."""

    a3_deg: tuple[float, ...] = DEFAULT_A3_DEG
    k1: tuple[float, ...] = (0.0, 0.2, 0.4)
    directions: tuple[str, ...] = ("forward", "backward")
    trials: int = 5
    cycles: int = 3
    settle_cycles: int = 1
    camera_fps: float | None = None
    position_spread_m: float = 1.0
    friction_spread: float = 0.03
    seed: int = 0

    def __post_init__(self) -> None:
        for d in self.directions:
            if d not in ("forward", "backward"):
                raise ValueError(f"direction must be forward or backward, got {d!r}")
        if self.trials < 1 or self.cycles < 1 or self.settle_cycles < 0:
            raise ValueError("trials >= 1, cycles >= 1 and settle_cycles >= 0 required")
        if not (0.0 <= self.friction_spread < 0.5):
            raise ValueError(f"friction_spread must be in [0, 0.5), got {self.friction_spread}")

    def settings(self) -> list[tuple[float, float, str]]:
        return [(float(a), float(k), d) for d in self.directions for k in self.k1 for a in self.a3_deg]


@dataclass(frozen=True)
class TrialRecord:
    """One trial: its tracks and what the servo layer reported."""

    trial: Trial
    start_pose: tuple[float, float, float]
    friction_scale: float
    max_tracking_error_deg: float
    faults: tuple[str, ...]
    cycles_completed: int
    sim_time_s: float


@dataclass(frozen=True)
class ExperimentResult:
    """All trials in protocol order, plus the plant's description for the CSV header."""

    records: tuple[TrialRecord, ...]
    protocol: ExperimentProtocol
    description: tuple[str, ...] = ()
    body: tuple[BodyFrames, ...] = field(default=())

    @property
    def trials(self) -> tuple[Trial, ...]:
        return tuple(r.trial for r in self.records)

    @property
    def sim_time_s(self) -> float:
        return float(sum(r.sim_time_s for r in self.records))


def _trial_rng(seed: int, a3: float, k1: float, direction: str, k: int) -> np.random.Generator:
    key = zlib.crc32(f"{a3:.6g}|{k1:.6g}|{direction}".encode())
    return np.random.default_rng(np.random.SeedSequence([int(seed) & 0xFFFFFFFF, key, int(k)]))


def run_setting(library: PrimitiveLibrary, physics: PhysicsSpec, protocol: ExperimentProtocol,
                setting: tuple[float, float, str], terrain: str | None = None, friction: float | None = None,
                timestep_s: float | None = None, record_rate_hz: float | None = None,
                plant_bus: tuple[Plant, MujocoBus] | None = None) -> tuple[list[TrialRecord], list[BodyFrames]]:
    """The trials of one setting (module doc); ``record_rate_hz`` also records the body per trial."""
    a3, k1, direction = setting
    spread = float(protocol.position_spread_m)
    if plant_bus is None:
        hf_rng = np.random.default_rng(np.random.SeedSequence([int(protocol.seed) & 0xFFFFFFFF, 0x7E44A1]))
        ext = (-spread - 4.0, -spread - 4.0, spread + 4.0, spread + 4.0)
        plant, bus = build_plant(library, physics, terrain=terrain, friction=friction, rng=hf_rng,
                                 timestep_s=timestep_s, extent=ext)
    else:
        plant, bus = plant_bus
    fps = physics.tracker.camera_fps if protocol.camera_fps is None else float(protocol.camera_fps)
    cmds = [CycleCommand(c, a3, k1, Direction(direction)) for c in range(protocol.settle_cycles + protocol.cycles)]
    shape = gait_shape(library, cmds[0], bus.wiring.step_lift_rad)
    out: list[TrialRecord] = []
    bodies: list[BodyFrames] = []
    period = float(library.period_s)
    for k in range(protocol.trials):
        rng = _trial_rng(protocol.seed, a3, k1, direction, k)
        pose = (float(rng.uniform(-spread, spread)), float(rng.uniform(-spread, spread)), float(rng.uniform(-math.pi, math.pi)))
        fscale = float(np.clip(1.0 + protocol.friction_spread * rng.standard_normal(), 0.5, 1.5))
        plant.set_friction_scale(fscale)
        plant.reset(pose, shape, hold=bus.hold_present)
        camera = PlantTracker(plant, rng, frame="markers")
        bot = MujocoRobot(plant, bus, bus.wiring, library, None, contact_source=None, start_pose=pose)
        bot.prepare()
        rec = None
        if record_rate_hz:
            rec = BodyRecorder(plant, record_rate_hz)
            rec.attach()
        frames: list[tuple[float, np.ndarray]] = []
        faults: list[str] = []
        done = 0
        t_meas = None
        remove = None
        for c, cmd in enumerate(cmds):
            if c == protocol.settle_cycles:
                t_meas = plant.time_s
                def sample(p: Any, cam: Any = camera, out: list[Any] = frames) -> None:
                    out.append((p.time_s, cam.measure_markers()))

                remove = plant.add_sampler(fps, sample)
            obs = bot.execute(cmd)
            faults += [f"cycle {c}: {f.message}" for f in obs.faults]
            if not obs.completed:
                break
            done += 1
        if remove is not None:
            remove()
            t_end = (t_meas or 0.0) + protocol.cycles * period
            if frames[-1][0] < min(plant.time_s, t_end) - 1e-9:
                frames.append((plant.time_s, camera.measure_markers()))
        t = np.array([f[0] for f in frames]) - (t_meas or 0.0)
        xy = np.array([f[1] for f in frames]).reshape(-1, 2, 2)
        trial = Trial(trial_id=str(k + 1), a3_deg=a3, k1=k1, direction=direction, t_s=t, head_xy_m=xy[:, 0],
                      tail_xy_m=xy[:, 1], extra={"source": f"mujoco:{plant.robot.name}:{plant.terrain.name}"})
        track = max((r.tracking_error_rad for r in bot.reports), default=0.0)
        out.append(TrialRecord(trial, pose, fscale, math.degrees(track), tuple(faults), done, plant.time_s))
        if rec is not None:
            rec.detach()
            bodies.append(rec.frames())
    return out, bodies


def _worker(args: tuple) -> tuple[list[TrialRecord], list[BodyFrames]]:
    from arcnav.primitives.library import load_library  # noqa: PLC0415
    from arcnav.sim.physics import load_physics  # noqa: PLC0415

    lib_path, phys_path, rest = args
    return run_setting(load_library(lib_path), load_physics(phys_path), *rest)


def run_experiment(library: PrimitiveLibrary, physics: PhysicsSpec, protocol: ExperimentProtocol,
                   terrain: str | None = None, friction: float | None = None, timestep_s: float | None = None,
                   jobs: int = 1, progress: Callable[[int, int], None] | None = None,
                   record_rate_hz: float | None = None, library_path: str | None = None) -> ExperimentResult:
    """Run the whole protocol (module doc); ``progress(done, total)`` after each setting.

    ``jobs > 1`` runs settings in worker processes, which load the library from ``library_path``
    and the physics from ``physics.source`` (required then).
    """
    settings = protocol.settings()
    sel = [s for s in settings if library.select(s[1], s[2])]
    missing = sorted({(k, d) for _, k, d in settings} - {(k, d) for _, k, d in sel})
    if missing:
        raise ValueError("the library has no primitives for " + ", ".join(f"k1={k:g} {d}" for k, d in missing))
    results: list[tuple[list[TrialRecord], list[BodyFrames]]] = []
    if jobs > 1 and library_path is None:
        raise ValueError("jobs > 1 needs library_path (worker processes load the library from its file)")
    if jobs <= 1 or len(sel) == 1:
        hf_rng = np.random.default_rng(np.random.SeedSequence([int(protocol.seed) & 0xFFFFFFFF, 0x7E44A1]))
        spread = float(protocol.position_spread_m)
        plant_bus = build_plant(library, physics, terrain=terrain, friction=friction, rng=hf_rng, timestep_s=timestep_s,
                                extent=(-spread - 4.0, -spread - 4.0, spread + 4.0, spread + 4.0))
        for i, s in enumerate(sel):
            results.append(run_setting(library, physics, protocol, s, terrain, friction, timestep_s, record_rate_hz,
                                       plant_bus))
            if progress is not None:
                progress(i + 1, len(sel))
    else:
        args = [(str(library_path), physics.source, (protocol, s, terrain, friction, timestep_s, record_rate_hz)) for s in sel]
        results.extend(process_map(_worker, args, int(jobs), progress))
    records = tuple(r for rs, _ in results for r in rs)
    bodies = tuple(b for _, bs in results for b in bs)
    if bodies:   # one timeline: the trials one after another
        shifted, t0 = [], 0.0
        for b in bodies:
            if len(b):
                shifted.append(replace(b, t_s=b.t_s - b.t_s[0] + t0))
                t0 = shifted[-1].t_s[-1] + 1.0
        bodies = tuple(shifted)
    return ExperimentResult(records=records, protocol=protocol, body=bodies)


def describe(library_name: str, physics: PhysicsSpec, terrain: Any, protocol: ExperimentProtocol, timestep_s: float) -> list[str]:
    """The comment lines of the tracks CSV (what produced it)."""
    return [f"MuJoCo plant experiment (arcnav sim experiment): robot {physics.robot}, physics {physics.source}",
            f"library {library_name} (its gait), terrain {terrain.name} (friction {terrain.friction:g}), "
            f"timestep {timestep_s * 1e3:g} ms, seed {protocol.seed}",
            f"protocol: {protocol.trials} trials x (A3 {list(protocol.a3_deg)} deg, k1 {list(protocol.k1)}, "
            f"{'/'.join(protocol.directions)}); {protocol.settle_cycles} settling + {protocol.cycles} measured cycles; "
            f"start within {protocol.position_spread_m:g} m, any heading; friction x (1 + N(0, {protocol.friction_spread:g}))",
            "these are SIMULATED tracks of a physics model, not of a robot"]


def trials_with_faults(result: ExperimentResult) -> Sequence[TrialRecord]:
    """The trials whose servo layer reported a fault."""
    return [r for r in result.records if r.faults]
