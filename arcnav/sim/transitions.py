"""Transition cycles on the plant: the first cycle after a change of command, measured.

For every pair ``(from, to)`` of a :class:`TransitionProtocol` (A3 values x A3
values within each walking direction, plus, with ``backoff``, forward at each
A3 -> straight backward and straight backward -> forward at each A3: the
executor's back-off) and every trial: the robot stands at a seeded random pose
on open ground in the phase-0 shape of ``from`` (the floor's friction scaled by
``1 + N(0, friction_spread)``), runs ``settle_cycles`` cycles of ``from``, then
one cycle of ``to`` (the transition) and one more of ``to`` (its steady cycle),
all through the servo layer (``DynamixelRobot`` on a
:class:`~arcnav.sim.servos.MujocoBus`, the robot's own blend). The poses are
the overhead-tracker stand-in's (markers with the physics file's noise, moved
into the GM body frame through the encoder angles: what a lab with the camera
measures), taken at the cycle boundaries. Per trial the excess is
``relative(S, T)`` (``T`` the transition cycle, ``S`` the steady one after it,
each in its own start frame: :mod:`arcnav.primitives.transitions`); per entry
the mean and sample sd over the trials that ran to their end (a trial a fault
stopped is left out; an entry without one is an error).

Seeds come from ``(seed, from, to, trial)``, so an entry does not change when
others are added, and nothing depends on ``jobs``.
"""
from __future__ import annotations

import logging
import math
import zlib
from collections.abc import Callable
from dataclasses import dataclass
from datetime import date
from typing import Any

import numpy as np

from arcnav import se2
from arcnav.eval.pool import process_map
from arcnav.execution.robot_interface import CycleCommand
from arcnav.primitives.control import BACKWARD, FORWARD, Control, Direction
from arcnav.primitives.library import PrimitiveLibrary
from arcnav.primitives.transitions import TransitionModel, TransitionTable
from arcnav.sim.physics import PhysicsSpec
from arcnav.sim.robot import MujocoRobot, build_plant, gait_shape
from arcnav.sim.tracker import PlantTracker

__all__ = ["TransitionProtocol", "TransitionTrial", "measure_transitions", "run_pair", "DEFAULT_TRANSITION_A3_DEG"]

log = logging.getLogger(__name__)

DEFAULT_TRANSITION_A3_DEG = (-20.0, -15.0, -10.0, -5.0, 0.0, 5.0, 10.0, 15.0, 20.0)


@dataclass(frozen=True)
class TransitionProtocol:
    """What to measure (module doc)."""

    a3_deg: tuple[float, ...] = DEFAULT_TRANSITION_A3_DEG
    k1: float = 0.0
    directions: tuple[str, ...] = ("forward",)
    backoff: bool = True
    trials: int = 3
    settle_cycles: int = 2
    position_spread_m: float = 1.0
    friction_spread: float = 0.03
    seed: int = 0
    blend_fraction: float = 0.5

    def __post_init__(self) -> None:
        a = tuple(sorted(float(v) for v in self.a3_deg))
        if len(a) < 2 or len(set(a)) != len(a):
            raise ValueError("a3_deg needs at least two distinct values")
        object.__setattr__(self, "a3_deg", a)
        for d in self.directions:
            if d not in (FORWARD, BACKWARD):
                raise ValueError(f"direction must be forward or backward, got {d!r}")
        if self.trials < 1 or self.settle_cycles < 1:
            raise ValueError("trials >= 1 and settle_cycles >= 1 required")
        if not 0.0 <= self.blend_fraction <= 1.0:
            raise ValueError(f"blend_fraction must be in [0, 1], got {self.blend_fraction}")

    def pairs(self) -> list[tuple[Control, Control]]:
        """Every (from, to) pair measured: off-diagonal A3 pairs per direction, then the back-off pairs."""
        out: list[tuple[Control, Control]] = []
        for d in self.directions:
            dd = Direction(d)
            out += [(Control(a, self.k1, dd), Control(b, self.k1, dd)) for a in self.a3_deg for b in self.a3_deg if a != b]
        if self.backoff:
            out += [(Control(a, self.k1, FORWARD), Control(0.0, self.k1, BACKWARD)) for a in self.a3_deg]
            out += [(Control(0.0, self.k1, BACKWARD), Control(b, self.k1, FORWARD)) for b in self.a3_deg]
        return out


@dataclass(frozen=True)
class TransitionTrial:
    """One trial of one pair: the transition and steady cycles (start frames) and the excess."""

    previous: Control
    control: Control
    trial: int
    transition: tuple[float, float, float] | None
    steady: tuple[float, float, float] | None
    excess: tuple[float, float, float] | None
    max_tracking_error_deg: float
    faults: tuple[str, ...]


def _rng(seed: int, a: Control, b: Control, k: int) -> np.random.Generator:
    key = zlib.crc32(f"{a[0]:.6g}|{a[2]}|{b[0]:.6g}|{b[2]}|{a[1]:.6g}".encode())
    return np.random.default_rng(np.random.SeedSequence([int(seed) & 0xFFFFFFFF, key, int(k)]))


def run_pair(library: PrimitiveLibrary, physics: PhysicsSpec, protocol: TransitionProtocol, previous: Control,
             control: Control, terrain: str | None = None, friction: float | None = None,
             timestep_s: float | None = None, plant_bus: Any = None) -> list[TransitionTrial]:
    """The trials of one pair (module doc)."""
    spread = float(protocol.position_spread_m)
    if plant_bus is None:
        hf_rng = np.random.default_rng(np.random.SeedSequence([int(protocol.seed) & 0xFFFFFFFF, 0x7E44A1]))
        plant_bus = build_plant(library, physics, terrain=terrain, friction=friction, rng=hf_rng, timestep_s=timestep_s,
                                extent=(-spread - 4.0, -spread - 4.0, spread + 4.0, spread + 4.0))
    plant, bus = plant_bus
    first = CycleCommand(0, float(previous[0]), float(previous[1]), Direction(previous[2]))
    shape = gait_shape(library, first, bus.wiring.step_lift_rad)
    out: list[TransitionTrial] = []
    for k in range(protocol.trials):
        rng = _rng(protocol.seed, previous, control, k)
        pose = (float(rng.uniform(-spread, spread)), float(rng.uniform(-spread, spread)), float(rng.uniform(-math.pi, math.pi)))
        plant.set_friction_scale(float(np.clip(1.0 + protocol.friction_spread * rng.standard_normal(), 0.5, 1.5)))
        plant.reset(pose, shape, hold=bus.hold_present)
        camera = PlantTracker(plant, rng, frame="body")
        bot = MujocoRobot(plant, bus, bus.wiring, library, None, contact_source=None, start_pose=pose,
                          blend_fraction=protocol.blend_fraction)
        bot.prepare()
        cmds = [first] * protocol.settle_cycles + [CycleCommand(0, float(control[0]), float(control[1]),
                                                                Direction(control[2]))] * 2
        poses: list[np.ndarray] = []
        faults: list[str] = []
        ok = True
        for c, cmd in enumerate(cmds):
            if c == protocol.settle_cycles:
                poses.append(np.asarray(camera.latest()[1]))
            obs = bot.execute(CycleCommand(c, cmd.a3_deg, cmd.k1, cmd.direction))
            faults += [f"cycle {c}: {f.message}" for f in obs.faults]
            if not obs.completed:
                ok = False
                break
            if c >= protocol.settle_cycles:
                poses.append(np.asarray(camera.latest()[1]))
        trk = max((r.tracking_error_rad for r in bot.reports), default=0.0)
        if ok and len(poses) == 3:
            t = se2.relative(poses[0], poses[1])
            s = se2.relative(poses[1], poses[2])
            e = se2.relative(s, t)
            out.append(TransitionTrial(previous, control, k, se2.pose_tuple(t), se2.pose_tuple(s), se2.pose_tuple(e),
                                       math.degrees(trk), tuple(faults)))
        else:
            out.append(TransitionTrial(previous, control, k, None, None, None, math.degrees(trk), tuple(faults)))
    return out


def _worker(args: tuple) -> list[TransitionTrial]:
    from arcnav.primitives.library import load_library  # noqa: PLC0415
    from arcnav.sim.physics import load_physics  # noqa: PLC0415

    lib_path, phys_path, rest = args
    return run_pair(load_library(lib_path), load_physics(phys_path), *rest)


def measure_transitions(library: PrimitiveLibrary, physics: PhysicsSpec, protocol: TransitionProtocol,
                        terrain: str | None = None, friction: float | None = None, timestep_s: float | None = None,
                        jobs: int = 1, progress: Callable[[int, int], None] | None = None,
                        library_path: str | None = None) -> tuple[TransitionModel, list[TransitionTrial]]:
    """Measure every pair (module doc): the model (for :func:`~arcnav.primitives.transitions.with_transitions`)
    and every trial. Raises ``ValueError`` when a pair has no usable trial."""
    pairs = protocol.pairs()
    for p, c in pairs:
        for ctl in (p, c):
            if not library.select(ctl[1], ctl[2]):
                raise ValueError(f"the library has no primitives for k1={ctl[1]:g} {ctl[2]}")
    results: list[list[TransitionTrial]] = []
    if jobs > 1 and library_path is None:
        raise ValueError("jobs > 1 needs library_path (worker processes load the library from its file)")
    if jobs <= 1:
        spread = float(protocol.position_spread_m)
        hf_rng = np.random.default_rng(np.random.SeedSequence([int(protocol.seed) & 0xFFFFFFFF, 0x7E44A1]))
        plant_bus = build_plant(library, physics, terrain=terrain, friction=friction, rng=hf_rng, timestep_s=timestep_s,
                                extent=(-spread - 4.0, -spread - 4.0, spread + 4.0, spread + 4.0))
        for i, (p, c) in enumerate(pairs):
            results.append(run_pair(library, physics, protocol, p, c, terrain, friction, timestep_s, plant_bus))
            if progress is not None:
                progress(i + 1, len(pairs))
    else:
        args = [(str(library_path), physics.source, (protocol, p, c, terrain, friction, timestep_s)) for p, c in pairs]
        results.extend(process_map(_worker, args, int(jobs), progress))
    trials = [t for rs in results for t in rs]
    ter = physics.terrain(terrain, friction)
    prov = {"tool": "arcnav sim transitions", "created": date.today().isoformat(),
            "source": f"mujoco:{physics.robot}:{ter.name}", "physics": physics.source, "terrain": ter.name,
            "friction": float(ter.friction), "trials_per_entry": int(protocol.trials),
            "settle_cycles": int(protocol.settle_cycles), "seed": int(protocol.seed),
            "pose_source": "overhead-tracker stand-in (markers, body frame through the encoders)",
            "simulated": True}
    return _model(protocol, trials, prov), trials


def _entry(trials: list[TransitionTrial], a: Control, b: Control) -> tuple[np.ndarray, np.ndarray, int]:
    got = [np.asarray(t.excess) for t in trials if t.previous == a and t.control == b and t.excess is not None]
    if not got:
        raise ValueError(f"no trial of the transition {a[0]:g} {a[2]} -> {b[0]:g} {b[2]} ran to its end "
                         "(a servo fault stopped every one)")
    e = np.stack(got)
    sd = e.std(axis=0, ddof=1) if len(got) > 1 else np.zeros(3)
    return e.mean(axis=0), sd, len(got)


def _model(protocol: TransitionProtocol, trials: list[TransitionTrial], prov: dict[str, Any]) -> TransitionModel:
    a = np.asarray(protocol.a3_deg, dtype=float)
    k1 = float(protocol.k1)
    tables = []
    for d in protocol.directions:
        dd = Direction(d)
        delta = np.zeros((a.size, a.size, 3))
        sigma = np.zeros_like(delta)
        n = np.zeros((a.size, a.size), dtype=np.int64)
        for i, x in enumerate(a):
            for j, y in enumerate(a):
                if i != j:
                    delta[i, j], sigma[i, j], n[i, j] = _entry(trials, Control(float(x), k1, dd), Control(float(y), k1, dd))
        tables.append(TransitionTable(k1, dd, dd, a, a, delta, sigma, n))
    if protocol.backoff:
        z = np.array([0.0])
        fb = [_entry(trials, Control(float(x), k1, FORWARD), Control(0.0, k1, BACKWARD)) for x in a]
        tables.append(TransitionTable(k1, FORWARD, BACKWARD, a, z, np.stack([e[0] for e in fb])[:, None, :],
                                      np.stack([e[1] for e in fb])[:, None, :], np.array([[e[2]] for e in fb])))
        bf = [_entry(trials, Control(0.0, k1, BACKWARD), Control(float(y), k1, FORWARD)) for y in a]
        tables.append(TransitionTable(k1, BACKWARD, FORWARD, z, a, np.stack([e[0] for e in bf])[None, :, :],
                                      np.stack([e[1] for e in bf])[None, :, :], np.array([[e[2] for e in bf]])))
    return TransitionModel(tables=tuple(tables), blend_fraction=float(protocol.blend_fraction), continuous_mirror=True,
                           provenance=prov)
