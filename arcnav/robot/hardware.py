"""The Dynamixel robot: runs gait cycles on real servos (:class:`arcnav.execution.robot_interface.Robot`).

Its clock is :mod:`arcnav.robot.clock`, its external pose source
:mod:`arcnav.robot.udp_tracker`.

:class:`DynamixelRobot` streams one gait cycle of joint targets
(:mod:`arcnav.robot.joints`, converted to ticks by the servo map) at the servo
map's control rate over any :class:`~arcnav.robot.bus.ServoBus`; a cycle lasts
the library's ``gait.period_s``. Every ``read_every``-th tick it reads the
present positions back (before writing the next goal, so the servos had one
control period to follow) and keeps the cycle's tracking error
``max |goal - present|``. When the command changes between cycles (A3, k1 or
direction) the shape is blended from the old gait to the new one over the
first ``blend_fraction`` of the cycle (a smoothstep at equal phase, so the
joints never jump). A cycle from rest (the first one, the one after a cycle
that stopped) and a change of walking direction (the body wave reverses: it
must stop and start again) start the new gait from standing still
(:func:`start_warp`: its phase speed ramps up over ``blend_fraction``) while
the offset from the shape the robot is in to the gait's start fades out over
the same fraction. On the plant an equal-phase blend of a forward and a
backward gait (the wave running both ways at once) turned the robot by 12 to
25 deg in that cycle, always clockwise; from rest, by 1 deg backing off and
0-5 deg walking forward again. A cycle with ``A3 < 0`` runs the mirror gait half a cycle later
(:class:`~arcnav.robot.joints.GaitModel`, ``continuous_mirror``), so a change
of A3 changes only the turning wave, through zero too: body wave and legs go on
as they were.

Why half a cycle (``blend_fraction = 0.5``): the blend adds the change's own
joint speed to the gait's, and the yaw servos have no torque to spare against
the ground. On the MuJoCo plant (2XL430 at 12 V: 1.5 N m stall, 61 rpm no
load; carpet) the worst change, a reversal A3 +-20 -> -+20 deg, left the yaw
joints 15.8 deg behind their goals with a quarter-cycle blend (past the servo
map's 15 deg stall limit), 15.3 with 3/8 of a cycle, 11.2 with half a cycle,
7 with 5/8 or more; steady cycles at A3 = 20 lag 5.5 deg. Longer blends realise
less of the change within the cycle (a reversal turns 5-11 deg less than a
steady cycle with 5/8..1 of a cycle): half a cycle is the shortest blend that
keeps the servos well inside their limit. What a changed command does in its
first cycle is not the library's steady cycle either way; a library may carry
a measured model of it (:mod:`arcnav.primitives.transitions`).

Faults stop the robot at once. During a cycle: a tracking error above
``limits.max_tracking_error_deg`` (at the read that sees it; the distance of the
present position to the nearest goal written over the last ``limits.tracking_lag_s``,
so a servo following late is not a stalled one: :class:`~arcnav.robot.servomap.ServoLimits`;
the cycle reports keep the plain ``|goal - present|``), a servo whose
status packets carry the alert bit (its hardware error status is read for the
cause), a servo or the whole bus no longer answering (any communication
failure mid-cycle), and every second and at the end of the cycle the hardware
error status, input voltage and temperature of every servo against the servo
map's limits. A fault whose kind the servo map's ``fault_actions`` marks
``stop`` (all by default; a lost servo or bus always) ends the cycle there:
the robot writes nothing more, and the :class:`Observation` carries the
:class:`~arcnav.execution.robot_interface.Fault` objects (``warn`` faults are only
carried and logged). The executor then ends the run and the runner releases
the robot: :meth:`DynamixelRobot.close` turns torque off best effort on every
servo (:meth:`~arcnav.robot.bus.ServoBus.torque_off_all`; on the Dynamixel bus
the unconfirmed ones are retried with a back-off for 3 s on the robot's clock,
:data:`~arcnav.robot.dynamixel_bus.TORQUE_OFF_BUDGET_S`) and reports which
servos may still be powered.

Timing: ticks are due at ``t0 + i dt``; a loop that falls more than one tick
behind skips the targets whose time has passed (so a cycle keeps its period and
its shape in phase) and, the first time, warns once and reports a ``rate``
fault (a warning, not a stop); every cycle records its ticks skipped.

Pose sources: ``None`` (dead reckoning: the Observation's pose is ``None``
and the executor dead-reckons; the robot keeps its own dead-reckoned estimate
only to stamp contacts) or a :class:`UdpTracker` (an external tracker sending
``t,x,y,theta`` lines to a localhost UDP port; the newest fix is used with a
stated sigma). Contact source: the servo map's antenna (a present load whose
force reaches ``contact_force_n`` is a :class:`~arcnav.execution.robot_interface.Contact`
at the antenna tip, side from the load sign; ``stop_force_n`` stops a forward cycle; a backward one,
the back-off, runs on and reports its contacts).
"""
from __future__ import annotations

import logging
import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from arcnav import se2
from arcnav.errors import InputError
from arcnav.execution.robot_interface import Contact, CycleCommand, Fault, Observation, ShutdownReport
from arcnav.gm.body import body_shape
from arcnav.primitives.control import FORWARD, Control
from arcnav.primitives.interpolation import pose_after
from arcnav.primitives.library import PrimitiveLibrary, load_library
from arcnav.robot.bus import ServoBus
from arcnav.robot.clock import Clock, MonotonicClock
from arcnav.robot.dynamixel_bus import TORQUE_OFF_BUDGET_S, DynamixelBus, HardwareError, describe_hardware_error
from arcnav.robot.joints import GaitModel
from arcnav.robot.servomap import TICKS_PER_TURN, Antenna, ServoMap, load_servo_map
from arcnav.robot.udp_tracker import UdpTracker
from arcnav.se2 import PoseLike

__all__ = ["CycleReport", "DynamixelRobot", "cycle_pose", "smoothstep", "start_warp"]

log = logging.getLogger(__name__)
_TICK_RAD = 2.0 * math.pi / TICKS_PER_TURN
MIN_TICKS_PER_CYCLE = 8          # fewer targets per cycle than this is not a gait
MAX_TICKS_PER_CYCLE = 200_000    # nor is a cycle of more than this many (a wrong period or rate)


def smoothstep(x: NDArray[np.float64]) -> NDArray[np.float64]:
    """``3 x^2 - 2 x^3`` on ``x`` clipped to [0, 1] (zero slope at both ends)."""
    x = np.clip(np.asarray(x, dtype=float), 0.0, 1.0)
    out: NDArray[np.float64] = x * x * (3.0 - 2.0 * x)
    return out


def start_warp(phases: NDArray[np.float64], ramp: float) -> NDArray[np.float64]:
    """The gait phase of a cycle that starts from rest: ``g(u)`` with ``g(0) = 0``, ``g'(0) = 0``,
    ``g = u`` from ``ramp`` on (value and speed: the steady gait, in phase).

    ``g(u) = u + ramp h(u / ramp)`` with ``h(x) = -x (1 - x)^2`` on ``[0, ramp]``: the phase speed
    rises from 0 to 4/3 of the gait's (at ``2/3 ramp``) and back to 1 at ``ramp``. A cycle is a path
    in shape space, and in the GM model (rate-independent friction) the path, not its timing,
    decides the motion, so such a cycle moves about as a steady one does. An equal-phase blend from
    a standing shape to the moving gait instead makes the joints catch up with a gait that is
    already under way (about 1.7 x the gait's speed at a half-cycle blend).
    """
    u = np.asarray(phases, dtype=float)
    if ramp <= 0:
        return u
    x = np.clip(u / ramp, 0.0, 1.0)
    return np.where(u < ramp, u - ramp * x * (1.0 - x) ** 2, u)


def cycle_pose(library: PrimitiveLibrary, command: CycleCommand, fraction: float) -> NDArray[np.float64]:
    """Body pose ``[x, y, theta]`` after ``fraction`` of the command's cycle, in the cycle's start frame.

    :func:`arcnav.primitives.interpolation.pose_after` (the plan format's rule:
    linear in ``a3_deg`` between the two neighbouring entries, linear in the
    phase between the track's samples; ``fraction = 1`` is the cycle's
    displacement). Raises :class:`InputError` when the command is outside the library.
    """
    try:
        return pose_after(library, float(command.a3_deg), float(command.k1), command.direction, fraction)
    except (ValueError, KeyError) as exc:
        raise InputError("command", f"cycle {command.cycle}: {exc}") from None


@dataclass(frozen=True)
class CycleReport:
    """What the servo layer measured during one cycle.

    ``tracking_error_rad`` is the largest ``|goal - present|`` over the
    cycle's reads (rad, goal = the target written one tick before the read),
    on joint ``worst_joint``; ``n_clamped`` counts targets clamped to servo
    limits; ``reads`` how many position reads were made; ``skipped_ticks``
    the targets skipped because the loop was late; ``duration_s`` the cycle's
    length on the robot's clock; ``lag_tracking_error_rad`` (on ``lag_worst_joint``)
    the largest distance of a present position to the nearest goal of the last
    ``limits.tracking_lag_s`` (what the tracking fault is judged by; equal to
    ``tracking_error_rad`` without a lag allowance).
    """

    cycle: int
    ticks: int
    reads: int
    fraction: float
    tracking_error_rad: float
    worst_joint: str
    n_clamped: int
    faults: tuple[Fault, ...]
    skipped_ticks: int = 0
    duration_s: float = 0.0
    lag_tracking_error_rad: float = 0.0
    lag_worst_joint: str = ""


class DynamixelRobot:
    """A robot of Dynamixel servos that runs whole gait cycles.

    Parameters
    ----------
    bus : ServoBus
        Open bus with every servo of ``servo_map`` (see :meth:`open`; a
        :class:`~arcnav.robot.dynamixel_bus.DynamixelBus`, or a physics plant).
    servo_map : ServoMap
    library : PrimitiveLibrary
        Gives the robot, the gait (joint targets, ``period_s``) and the
        primitives (dead reckoning for contact poses).
    pose_source : None or UdpTracker
        ``None``: no pose in the Observation (the executor dead-reckons).
    contact_source : "antenna" or None
        ``"antenna"`` uses the servo map's antenna (needs one); ``None`` senses nothing.
    clock : Clock, optional
        Default wall time; :class:`ManualClock` runs without sleeping.
    read_every : int, optional
        Read present positions every k-th tick (default: the servo map's).
    blend_fraction : float
        Fraction of a cycle over which a changed command is blended in (module doc: why 0.5).
    continuous_mirror : bool
        Run ``A3 < 0`` cycles as the mirror gait half a cycle later (module doc); False: the GM's
        phase (the joint targets jump at A3 = 0).
    start_pose : (3,)
        Initial world pose of the dead-reckoned estimate (:meth:`set_pose` resets it).
    """

    torque_off_budget_s: float = TORQUE_OFF_BUDGET_S
    """How long :meth:`close` retries the torque off of servos it has not confirmed (s, on :attr:`clock`)."""

    def __init__(self, bus: ServoBus, servo_map: ServoMap, library: PrimitiveLibrary,
                 pose_source: UdpTracker | None = None, contact_source: str | Antenna | None = "antenna",
                 clock: Clock | None = None, read_every: int | None = None, blend_fraction: float = 0.5,
                 start_pose: PoseLike = (0.0, 0.0, 0.0), continuous_mirror: bool = True) -> None:
        self.bus = bus
        self.servo_map = servo_map
        self.library = library
        servo_map.check_robot(int(library.robot["n_segments"]))
        self.model = GaitModel.from_library(library, lift_rad=servo_map.step_lift_rad,
                                            continuous_mirror=continuous_mirror)
        self.pose_source = pose_source
        if contact_source == "antenna":
            if servo_map.antenna is None:
                raise InputError(servo_map.source, "contact source 'antenna' needs an 'antenna' joint in the servo map")
            self.antenna: Antenna | None = servo_map.antenna
        elif contact_source is None:
            self.antenna = None
        elif isinstance(contact_source, Antenna):
            self.antenna = contact_source
        else:
            raise ValueError(f"unknown contact source {contact_source!r} ('antenna', an Antenna or None)")
        self.clock: Clock = clock or MonotonicClock()
        self.read_every = int(read_every or servo_map.read_every)
        if self.read_every < 1:
            raise ValueError("read_every must be at least 1")
        if not 0.0 <= blend_fraction <= 1.0:
            raise ValueError(f"blend_fraction must be in [0, 1], got {blend_fraction}")
        self.blend_fraction = float(blend_fraction)
        self.period_s = float(library.period_s)
        self.n_ticks = int(round(self.period_s * servo_map.control_rate_hz))
        if self.n_ticks < MIN_TICKS_PER_CYCLE:
            raise InputError(servo_map.source, f"control_rate_hz {servo_map.control_rate_hz:g} gives {self.n_ticks} "
                             f"ticks per {self.period_s:g} s gait cycle; at least {MIN_TICKS_PER_CYCLE} are needed")
        if self.n_ticks > MAX_TICKS_PER_CYCLE:
            raise InputError(servo_map.source, f"control_rate_hz {servo_map.control_rate_hz:g} gives {self.n_ticks} "
                             f"ticks per {self.period_s:g} s gait cycle; at most {MAX_TICKS_PER_CYCLE} are allowed")
        self.dt_s = self.period_s / self.n_ticks
        self.gait_servos = servo_map.gait_servos
        self._step_cols = np.array([k for k, sv in enumerate(self.gait_servos) if sv.name.startswith("step_")], dtype=np.int64)
        self._servos = servo_map.all_servos
        self._ids = tuple(s.id for s in self._servos)
        self._names = tuple(s.name for s in self._servos)
        self._estimate = np.asarray(start_pose, dtype=float).reshape(3)
        self._prev_control: Control | None = None
        self._held_rad: NDArray[np.float64] | None = None     # gait-servo angles to blend from
        self._last_goal: NDArray[np.int64] | None = None      # last written goal ticks (all servos)
        self._goal_history: list[NDArray[np.int64]] = []      # the goals of the tracking lag (latest last)
        self._owns_pose_source = False
        self._prepared = False
        self._torque_may_be_on = False
        self._closed = False
        self._rate_warned = False
        self._shutdown: ShutdownReport | None = None
        self.status_every = max(1, int(round(1.0 / self.dt_s)))  # full status read about once a second
        self.reports: list[CycleReport] = []

    # -- construction -------------------------------------------------------------------
    @classmethod
    def open(cls, port: str, servo_map_path: str | Path | ServoMap, library: PrimitiveLibrary | str | Path,
             pose_source: UdpTracker | None = None, contact_source: str | Antenna | None = "auto",
             clock: Clock | None = None, transaction_guard: Any = None, close_pose_source: bool = False,
             retries: int = 2, **kwargs: Any) -> DynamixelRobot:
        """Open the port, check every servo and make the robot ready (torque on, holding its shape).

        Parameters
        ----------
        port : str
            Serial device of the U2D2 / USB interface (or an emulator's pty).
        servo_map_path : path or ServoMap
            The servo-map YAML (``robots/robophysical.servos.yaml``).
        library : PrimitiveLibrary or path
            The primitive library the plan was made with (its robot must match the map).
        pose_source : None or UdpTracker
            ``None``: dead reckoning.
        contact_source : "auto", "antenna", an Antenna or None
            ``"antenna"`` needs an ``antenna`` joint in the servo map; ``None``: no
            contacts; ``"auto"`` (default): the antenna if the map has one, else none.
        clock : Clock, optional
        transaction_guard : callable returning a context manager, optional
            Entered around every bus transaction (the CLI's signal guard).
        close_pose_source : bool
            Close ``pose_source`` with the robot (also when opening fails).
        retries : int
            Read retries of the bus (:class:`~arcnav.robot.dynamixel_bus.DynamixelBus`).
        **kwargs
            ``read_every``, ``blend_fraction``, ``start_pose``, ``continuous_mirror`` (see the class).

        Raises :class:`InputError` (bad files, the port) or :class:`HardwareError`
        (missing servos, communication), each one line.
        """
        smap = servo_map_path if isinstance(servo_map_path, ServoMap) else load_servo_map(servo_map_path)
        lib = library if isinstance(library, PrimitiveLibrary) else load_library(library)
        smap.check_robot(int(lib.robot["n_segments"]))
        src = pose_source
        owns = bool(close_pose_source and src is not None)
        if contact_source == "auto":
            contact_source = "antenna" if smap.antenna is not None else None
        try:
            bus = DynamixelBus.open(port, smap.ids, baud_rate=smap.baud_rate, retries=retries,
                                    transaction_guard=transaction_guard)
        except BaseException:
            if owns and src is not None:
                src.close()
            raise
        robot = None
        try:
            robot = cls(bus, smap, lib, pose_source=src, contact_source=contact_source, clock=clock, **kwargs)
            robot._owns_pose_source = owns
            robot.prepare()
        except BaseException:
            if robot is not None:
                robot.close()   # torque off on whatever was switched on
            else:
                bus.close()
                if owns and src is not None:
                    src.close()
            raise
        return robot

    def prepare(self) -> None:
        """Ping every servo, position mode, goal := present position, torque on (idempotent)."""
        if self._prepared:
            return
        names = {s.id: s.name for s in self._servos}
        self.bus.ping_all(names)
        self.bus.set_position_mode()
        present = self.bus.read_present_ticks()
        goal = np.array([present[i] for i in self._ids], dtype=np.int64)
        self.bus.write_goal_ticks(dict(zip(self._ids, goal.tolist(), strict=True)))
        self._torque_may_be_on = True
        self.bus.set_torque(True)
        self._last_goal = goal
        self._goal_history = []
        self._held_rad = np.array([s.to_rad(present[s.id]) for s in self.gait_servos])
        self._prepared = True

    # -- the Robot protocol --------------------------------------------------------------
    @property
    def estimated_pose(self) -> tuple[float, float, float]:
        """The robot's own dead-reckoned world pose (reset by tracker fixes and :meth:`set_pose`)."""
        return (float(self._estimate[0]), float(self._estimate[1]), float(self._estimate[2]))

    def set_pose(self, pose: PoseLike) -> None:
        """Reset the dead-reckoned estimate (world pose) used to stamp contacts."""
        self._estimate = np.asarray(pose, dtype=float).reshape(3)

    def _angles(self, control: Control, phases: NDArray[np.float64]) -> NDArray[np.float64]:
        """``(K, S)`` gait-servo angles (rad) of a control at cycle fractions ``phases``."""
        by_name = self.model.targets(control[0], control[1], control[2], phases).by_name()
        return np.stack([by_name[s.name] for s in self.gait_servos], axis=-1)

    def cycle_targets(self, command: CycleCommand) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Phases ``(n,)`` and blended gait-servo angles ``(n, S)`` this cycle will write (no IO).

        Tick ``i`` writes the target for phase ``(i + 1) / n``.
        """
        phases = np.arange(1, self.n_ticks + 1) / self.n_ticks
        ctrl, prev = command.control, self._prev_control
        if self.blend_fraction <= 0 or (prev is not None and prev == ctrl):
            return phases, self._angles(ctrl, phases)
        s = smoothstep(phases / self.blend_fraction)[:, None]
        if prev is not None and prev.direction == ctrl.direction:
            # walking on: blend the old gait into the new one at equal phase (same wave, same legs)
            return phases, (1.0 - s) * self._angles(prev, phases) + s * self._angles(ctrl, phases)
        # from rest: the first cycle, a cycle after one that stopped, or a change of walking direction (the
        # body wave reverses: it stops and starts again). The new gait starts from standing still (its phase
        # ramps up, start_warp) while the offset from the shape the robot is in to the gait's start fades out.
        if prev is not None:
            held = self._angles(prev, np.ones(1))[0]
        else:
            assert self._held_rad is not None
            held = self._held_rad
        new = self._angles(ctrl, start_warp(phases, self.blend_fraction))
        start = self._angles(ctrl, np.zeros(1))[0]
        out = new + (1.0 - s) * (held - start)
        # a stepping joint's angle is a lift (0: foot down, the gait never goes below): the fading offset of a
        # lifted start must not push a foot into the ground
        c = self._step_cols
        out[:, c] = np.maximum(out[:, c], np.minimum(held[c], 0.0))
        return phases, out

    def execute(self, command: CycleCommand) -> Observation:
        """Run one gait cycle (streamed at the control rate); stop early on an antenna stop force or a fault.

        Three parts: :meth:`_stream` writes the goals tick by tick and reads the antenna; the fault
        check (:class:`_CycleWatch`) reads the servos back every ``read_every`` ticks and their status
        every ``status_every``; :meth:`_finish` turns what happened into the :class:`Observation` and
        keeps where the robot was left.
        """
        if self._closed:
            raise HardwareError(self.bus.port_name, None, "the robot is closed")
        cycle_pose(self.library, command, 1.0)  # validates the command before anything moves
        self.prepare()
        start_pose = self._estimate.copy()
        phases, angles = self.cycle_targets(command)
        ticks, n_clamped = self.servo_map.ticks_array(angles, self.gait_servos)
        if self.servo_map.antenna is not None:  # the antenna servo is held straight ahead
            a_tick = self.servo_map.antenna.servo.to_ticks(0.0)[0]
            ticks = np.concatenate([ticks, np.full((len(ticks), 1), a_tick)], axis=1)
        if n_clamped:
            log.warning("cycle %d: %d joint targets clamped to the servo limits", command.cycle, n_clamped)
        assert self._last_goal is not None
        n_hist = 1 + max(0, int(round(self.servo_map.limits.tracking_lag_s / self.dt_s)))
        # the goals written over the tracking lag, latest last (across cycles: a late servo may still be
        # following the previous cycle's last goals)
        watch = _CycleWatch(self, self._last_goal, self._goal_history[-n_hist:] or [self._last_goal], n_hist)
        t0 = self.clock.now()
        stopped_at, contacts, skipped = self._stream(command, ticks, start_pose, watch, t0)
        return self._finish(command, angles, watch, stopped_at, contacts, skipped, n_clamped, start_pose, t0)

    def _stream(self, command: CycleCommand, ticks: NDArray[np.int64], start_pose: NDArray[np.float64],
                watch: _CycleWatch, t0: float) -> tuple[int | None, list[Contact], int]:
        """Write the cycle's goals at the control rate, checking faults and the antenna between writes.

        Returns the tick the cycle stopped at (``None``: it ran to its end), its contacts and the ticks
        skipped by a late loop. A servo or bus that stops answering is a fault that stops the cycle.
        """
        contacts: list[Contact] = []
        in_contact = False
        stopped_at: int | None = None
        skipped = 0
        i = 0
        try:
            while i < self.n_ticks:
                self.clock.sleep_until(t0 + i * self.dt_s)
                if i > 0 and i % self.read_every == 0 and watch.read_back():
                    stopped_at = i
                    break
                if i > 0 and i % self.status_every == 0 and watch.status_stops():
                    stopped_at = i
                    break
                if self.antenna is not None:
                    load = self.bus.read_load_permille(self.antenna.servo.id)
                    force = self.antenna.force_n(load)
                    phase = i / self.n_ticks
                    if force >= self.antenna.contact_force_n:
                        if not in_contact:
                            contacts.append(self._contact(command, phase, load, force, start_pose))
                            in_contact = True
                        # only a forward cycle stops: a backward one is the back-off, taking the head away from
                        # what it touched (stopping it would hold the robot against the obstacle for ever, as
                        # the physics plant showed); its contacts are still reported
                        if force >= self.antenna.stop_force_n and command.direction == FORWARD:
                            stopped_at = i
                            break
                    else:
                        in_contact = False
                self.bus.write_goal_ticks(dict(zip(self._ids, ticks[i].tolist(), strict=True)))
                watch.wrote(ticks[i])
                # the next tick is due at t0 + (i + 1) dt; a loop more than a tick late skips to the current one
                late = int((self.clock.now() - t0) / self.dt_s) - (i + 1)
                if late >= 1:
                    nxt = min(i + 1 + late, self.n_ticks - 1) if i + 1 < self.n_ticks else self.n_ticks
                    skipped += max(0, nxt - (i + 1))
                    i = max(i + 1, nxt)
                else:
                    i += 1
            if stopped_at is None:
                self.clock.sleep_until(t0 + self.n_ticks * self.dt_s)
                if watch.read_back():
                    stopped_at = self.n_ticks
                else:
                    watch.status_stops()
        except HardwareError as exc:
            # a servo or the whole bus stopped answering mid-cycle: a fault that stops the robot
            watch.faults.append(self._lost_fault(exc))
            stopped_at = i
        return stopped_at, contacts, skipped

    def _finish(self, command: CycleCommand, angles: NDArray[np.float64], watch: _CycleWatch, stopped_at: int | None,
                contacts: list[Contact], skipped: int, n_clamped: int, start_pose: NDArray[np.float64],
                t0: float) -> Observation:
        """The cycle's observation: how much of it ran, the faults, the pose; and where the robot was left."""
        faults = watch.faults
        duration = self.clock.now() - t0
        if watch.lag_err > watch.max_track and not any(f.kind == "tracking_error" for f in faults):
            faults.append(watch.tracking_fault(False))
        if skipped and not self._rate_warned:
            self._rate_warned = True
            msg = (f"the control loop cannot keep {self.servo_map.control_rate_hz:g} Hz: {skipped} of {self.n_ticks} "
                   f"targets of cycle {command.cycle} were skipped (lower control_rate_hz in {self.servo_map.source})")
            log.warning("%s", msg)
            faults.append(Fault("rate", msg, stop=False))
        halted = any(f.stop for f in faults)
        if stopped_at is None or (stopped_at >= self.n_ticks and not halted):
            fraction = 1.0
            completed = True
            self._prev_control = command.control
        else:
            completed = False
            stopped_at = min(stopped_at, self.n_ticks)
            fraction = stopped_at / self.n_ticks
            if 0 < stopped_at <= self.n_ticks:
                self._held_rad = angles[stopped_at - 1]
            elif self._prev_control is not None:  # stopped before the first write: still at the old cycle's end
                self._held_rad = self._angles(self._prev_control, np.array([1.0]))[0]
            self._prev_control = None
        self._last_goal = np.asarray(watch.goal_prev, dtype=np.int64)
        self._goal_history = watch.history[-watch.n_hist:] if stopped_at is None else []
        for f in faults:
            log.warning("cycle %d: %s%s", command.cycle, f.message, "" if f.stop else " (warning)")
        self._estimate = se2.compose(start_pose, cycle_pose(self.library, command, fraction))
        pose = sigma = None
        if self.pose_source is not None:
            fix = self.pose_source.latest()
            if fix is not None:
                _, p, sigma = fix
                pose = se2.pose_tuple(p)
                self._estimate = np.array(pose)
        n_run = self.n_ticks if completed else int(stopped_at or 0)
        report = CycleReport(cycle=command.cycle, ticks=n_run, reads=watch.reads, fraction=fraction,
                             tracking_error_rad=watch.max_err, worst_joint=watch.worst, n_clamped=n_clamped,
                             faults=tuple(faults), skipped_ticks=skipped, duration_s=float(duration),
                             lag_tracking_error_rad=watch.lag_err, lag_worst_joint=watch.lag_worst)
        self.reports.append(report)
        log.info("cycle %d: %.0f %% done, tracking error %.2f deg (%s), %d faults, %d ticks skipped", command.cycle,
                 100 * fraction, math.degrees(watch.max_err), watch.worst or "-", len(faults), skipped)
        return Observation(cycle=command.cycle, completed=completed, fraction=float(fraction),
                           pose=pose, pose_sigma=sigma, contacts=tuple(contacts), t_s=float(self.clock.now()),
                           faults=tuple(faults))

    def _lost_fault(self, exc: HardwareError) -> Fault:
        sid = exc.servo_id
        if sid is not None:
            try:
                name = self.servo_map.by_id(sid).name
            except KeyError:
                name = "?"
            return Fault("servo_lost", f"servo {sid} ({name}) does not answer: {exc.message}", servo_id=sid, joint=name)
        return Fault("bus", f"the servo bus failed: {exc.one_line()}")

    def _contact(self, command: CycleCommand, phase: float, load: int, force: float,
                 start_pose: NDArray[np.float64]) -> Contact:
        """The antenna tip in the body frame at ``phase`` (the contact point), side from the load sign."""
        assert self.antenna is not None
        ant = self.antenna
        shape = body_shape(self.model.robot, self.model.gait, command.a3_deg, command.k1, command.direction,
                           2.0 * math.pi * self.model.gm_phase(command.a3_deg, np.array([phase])))
        c = shape.seg_centers[0, 0]
        h = float(shape.seg_headings[0, 0])
        front = c + 0.5 * shape.segment_length_m * np.array([math.cos(h), math.sin(h)])
        try:
            a = ant.servo.to_rad(self.bus.read_present_tick(ant.servo.id))
        except HardwareError:
            a = 0.0
        d = h + a
        tip = front + ant.length_m * np.array([math.cos(d), math.sin(d)])
        point = tip + ant.side_sign(load) * ant.side_offset_m * np.array([-math.sin(d), math.cos(d)])
        pose = se2.compose(start_pose, cycle_pose(self.library, command, phase))
        if self.pose_source is not None:
            fix = self.pose_source.latest()
            if fix is not None:
                pose = np.array(fix[1])
        return Contact(point_body_m=(float(point[0]), float(point[1])), force_n=float(force), phase=float(phase),
                       pose_at_contact=(float(pose[0]), float(pose[1]), float(pose[2])))

    def _status_faults(self, only: frozenset[int] | None = None, seen: Sequence[Fault] = ()) -> list[Fault]:
        """Hardware error status, voltage and temperature outside the servo map's limits (new ones only).

        ``only``: read just these servos' hardware error status (servos in
        alert); otherwise every servo's error bits, voltage and temperature. A
        servo that does not answer is a ``servo_lost`` fault.
        """
        lim = self.servo_map.limits
        stops = self.servo_map.fault_actions.stops
        known = {(f.kind, f.servo_id) for f in seen}
        out: list[Fault] = []

        def add(kind: str, sid: int, text: str) -> None:
            if (kind, sid) in known:
                return
            known.add((kind, sid))
            name = self.servo_map.by_id(sid).name
            out.append(Fault(kind, f"servo {sid} ({name}): {text}", servo_id=sid, joint=name, stop=stops(kind)))

        try:
            if only is not None:
                for sid in sorted(only):
                    bits = self.bus.read_hardware_error(sid)
                    if bits:
                        add("hardware_error", sid, f"hardware error 0x{bits:02x} ({describe_hardware_error(bits)})")
                return out
            for sid, (bits, volts, temp) in self.bus.read_status_all().items():
                if bits:
                    add("hardware_error", sid, f"hardware error 0x{bits:02x} ({describe_hardware_error(bits)})")
                if not lim.min_voltage_v <= volts <= lim.max_voltage_v:
                    add("voltage", sid, f"input voltage {volts:.1f} V outside [{lim.min_voltage_v:g}, {lim.max_voltage_v:g}] V")
                if temp > lim.max_temperature_c:
                    add("temperature", sid, f"temperature {temp} C above {lim.max_temperature_c:g} C")
        except HardwareError as exc:
            f = self._lost_fault(exc)
            if (f.kind, f.servo_id) not in known:
                out.append(f)
        return out

    def stop(self) -> None:
        """Hold the current shape: re-send the last goals (torque stays on); never raises for the hardware."""
        if self._closed or not self._prepared or self._last_goal is None:
            return
        try:
            self.bus.write_goal_ticks(dict(zip(self._ids, self._last_goal.tolist(), strict=True)))
        except HardwareError as exc:
            log.warning("stop: could not hold the shape: %s", exc.one_line())
        if self._prev_control is not None:
            phases = np.array([1.0])
            self._held_rad = self._angles(self._prev_control, phases)[0]
            self._prev_control = None

    @property
    def shutdown_report(self) -> ShutdownReport | None:
        """What :meth:`close` achieved (``None`` before it ran)."""
        return self._shutdown

    def close(self) -> ShutdownReport:
        """Torque off on every servo (best effort, retried; never raises) and close the port (idempotent).

        On a :class:`~arcnav.robot.dynamixel_bus.DynamixelBus` the servos not yet confirmed off are
        retried with a back-off for :attr:`torque_off_budget_s` (3 s) on the robot's clock, so a bus that
        stalls or a USB adapter that resets for a second or two still ends with every servo released.
        Run it inside the CLI's ``SignalGuard.holding`` (the runner does): signals are then only recorded
        while it retries. Returns which servos may still be powered (also in :attr:`shutdown_report`).
        """
        if self._closed:
            return self._shutdown or ShutdownReport()
        self._closed = True
        report = ShutdownReport()
        try:
            if self.bus.is_open and self._torque_may_be_on:
                r = self.bus.torque_off_all(budget_s=self.torque_off_budget_s, clock=self.clock)
                names = {s.id: s.name for s in self._servos}
                report = ShutdownReport(may_be_powered=tuple(f"{i} ({names.get(i, '?')})" for i in r.may_be_powered),
                                        confirmed_off=len(r.confirmed_off), notes=r.notes)
                if r.may_be_powered:
                    log.warning("torque off not confirmed: servo(s) %s may still be powered", ", ".join(report.may_be_powered))
            elif self._torque_may_be_on:
                report = ShutdownReport(may_be_powered=tuple(f"{s.id} ({s.name})" for s in self._servos),
                                        notes=("the bus was closed before torque off",))
        except Exception as exc:  # noqa: BLE001  (torque off is best effort; say what happened)
            log.warning("torque off failed: %s", exc)
            report = ShutdownReport(may_be_powered=tuple(f"{s.id} ({s.name})" for s in self._servos), notes=(str(exc),))
        finally:
            self.bus.close()
            if self._owns_pose_source and self.pose_source is not None:
                self.pose_source.close()
        self._shutdown = report
        return report

    def __enter__(self) -> DynamixelRobot:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class _CycleWatch:
    """The fault check of one cycle on the bus (:meth:`DynamixelRobot.execute`): what was written, what the
    servos did, the faults so far.

    ``read_back`` reads the present positions and stops the cycle on a tracking error beyond the servo map's
    limit, measured against every goal written over the tracking lag (a servo may lag its goal that long),
    or on a hardware alert that the fault actions say stops; ``status_stops`` reads the servos' status.
    """

    def __init__(self, robot: DynamixelRobot, goal_prev: NDArray[np.int64], history: list[NDArray[np.int64]],
                 n_hist: int) -> None:
        self.robot = robot
        self.goal_prev = goal_prev
        self.history = list(history)
        self.n_hist = n_hist
        self.faults: list[Fault] = []
        self.max_err, self.worst, self.reads = 0.0, "", 0
        self.lag_err, self.lag_worst = 0.0, ""
        self.max_track = math.radians(robot.servo_map.limits.max_tracking_error_deg)
        self.stops = robot.servo_map.fault_actions.stops

    def wrote(self, goal: NDArray[np.int64]) -> None:
        """A goal was written: it is the one the next read is measured against."""
        self.goal_prev = goal
        if self.n_hist > 1:
            self.history.append(goal)
            del self.history[:-self.n_hist]

    def tracking_fault(self, stop: bool) -> Fault:
        r = self.robot
        sid = r._ids[r._names.index(self.lag_worst)]
        lim = r.servo_map.limits
        within = f" of every goal of the last {lim.tracking_lag_s:g} s" if self.n_hist > 1 else ""
        return Fault("tracking_error", f"servo {sid} ({self.lag_worst}): tracking error {math.degrees(self.lag_err):.1f} deg"
                     f"{within} above {lim.max_tracking_error_deg:g} deg (stalled or blocked)",
                     servo_id=sid, joint=self.lag_worst, stop=stop)

    def read_back(self) -> bool:
        """Read positions; True when a fault stops the cycle."""
        r = self.robot
        present = r.bus.read_present_ticks()
        now = np.array([present[i] for i in r._ids])
        err = np.abs(self.goal_prev - now)
        self.reads += 1
        k = int(np.argmax(err))
        if err[k] * _TICK_RAD > self.max_err:
            self.max_err, self.worst = float(err[k] * _TICK_RAD), r._names[k]
        lagged = np.min(np.abs(np.stack(self.history) - now[None, :]), axis=0) if self.n_hist > 1 else err
        k = int(np.argmax(lagged))
        if lagged[k] * _TICK_RAD > self.lag_err:
            self.lag_err, self.lag_worst = float(lagged[k] * _TICK_RAD), r._names[k]
        halt = False
        if self.lag_err > self.max_track and self.stops("tracking_error"):   # (a warning is reported at the cycle's end)
            self.faults.append(self.tracking_fault(True))
            halt = True
        alerts = r.bus.alerts
        if alerts:
            new = r._status_faults(only=alerts, seen=self.faults)
            self.faults.extend(new)
            halt = halt or any(f.stop for f in new)
        return halt

    def status_stops(self) -> bool:
        """Read every servo's status; True when a new fault stops the cycle."""
        new = self.robot._status_faults(seen=self.faults)
        self.faults.extend(new)
        return any(f.stop for f in new)

