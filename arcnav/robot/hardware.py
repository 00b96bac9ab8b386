"""The Dynamixel robot: runs gait cycles on real servos (:class:`arcnav.execution.model.Robot`).

:class:`DynamixelRobot` streams one gait cycle of joint targets
(:mod:`arcnav.robot.joints`, converted to ticks by the servo map) at the servo
map's control rate; a cycle lasts the library's ``gait.period_s``. Every
``read_every``-th tick it reads the present positions back (before writing the
next goal, so the servos had one control period to follow) and keeps the
cycle's tracking error ``max |goal - present|``; after each cycle it reads
every servo's hardware error status, voltage and temperature and reports what
is outside the servo map's limits (and a tracking error above
``limits.max_tracking_error_deg``) as ``faults``. When the command changes
between cycles (A3, k1 or direction) the shape is blended from the old gait
to the new one over the first ``blend_fraction`` of the cycle (a smoothstep
at equal phase, so the joints never jump); the first cycle blends from the
shape the robot is in.

Pose sources: ``None`` (dead reckoning: the Observation's pose is ``None``
and the executor dead-reckons; the robot keeps its own dead-reckoned estimate
only to stamp contacts) or a :class:`UdpTracker` (an external tracker sending
``t,x,y,theta`` lines to a localhost UDP port; the newest fix is used with a
stated sigma). Contact source: the servo map's antenna (a present load whose
force reaches ``contact_force_n`` is a :class:`~arcnav.execution.model.Contact`
at the antenna tip, side from the load sign; ``stop_force_n`` stops the cycle).
"""
from __future__ import annotations

import logging
import math
import socket
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol

import numpy as np
from numpy.typing import NDArray

from arcnav import se2
from arcnav.errors import InputError
from arcnav.execution.model import Contact, CycleCommand, Observation
from arcnav.gm.body import body_shape
from arcnav.planning.plan import cycle_track
from arcnav.primitives.library import PrimitiveLibrary, load_library
from arcnav.robot.dynamixel_bus import DynamixelBus, HardwareError, describe_hardware_error
from arcnav.robot.joints import GaitModel
from arcnav.robot.servomap import TICKS_PER_TURN, Antenna, ServoMap, load_servo_map

__all__ = ["Clock", "MonotonicClock", "ManualClock", "UdpTracker", "CycleReport", "DynamixelRobot",
           "cycle_pose", "smoothstep"]

log = logging.getLogger(__name__)
_TICK_RAD = 2.0 * math.pi / TICKS_PER_TURN


class Clock(Protocol):
    """Time base of the control loop (seconds)."""

    def now(self) -> float: ...

    def sleep_until(self, t_s: float) -> None: ...


class MonotonicClock:
    """Wall time (``time.monotonic``) with real sleeps."""

    def now(self) -> float:
        return time.monotonic()

    def sleep_until(self, t_s: float) -> None:
        dt = t_s - time.monotonic()
        if dt > 0:
            time.sleep(dt)


class ManualClock:
    """A clock that only moves when slept on (tests, offline runs): ``sleep_until`` jumps to ``t_s``."""

    def __init__(self, start_s: float = 0.0) -> None:
        self._t = float(start_s)

    def now(self) -> float:
        return self._t

    def sleep_until(self, t_s: float) -> None:
        self._t = max(self._t, float(t_s))

    def advance(self, dt_s: float) -> None:
        self._t += max(0.0, float(dt_s))


def smoothstep(x: NDArray[np.float64]) -> NDArray[np.float64]:
    """``3 x^2 - 2 x^3`` on ``x`` clipped to [0, 1] (zero slope at both ends)."""
    x = np.clip(np.asarray(x, dtype=float), 0.0, 1.0)
    return x * x * (3.0 - 2.0 * x)


def cycle_pose(library: PrimitiveLibrary, command: CycleCommand, fraction: float) -> NDArray[np.float64]:
    """Body pose ``[x, y, theta]`` after ``fraction`` of the command's cycle, in the cycle's start frame.

    The cycle's pose track by the plan format's rule
    (:func:`arcnav.planning.plan.cycle_track`: linear in ``a3_deg`` between
    the two neighbouring entries), linear in the phase between its samples;
    ``fraction = 1`` gives the cycle's displacement. Raises
    :class:`InputError` when the command is outside the library.
    """
    try:
        track, _ = cycle_track(library, float(command.a3_deg), float(command.k1), command.direction)
    except (ValueError, KeyError) as exc:
        raise InputError("command", f"cycle {command.cycle}: {exc}") from None
    track = np.array(track, dtype=float)
    track[:, 2] = np.unwrap(track[:, 2])
    s = np.linspace(0.0, 1.0, len(track))
    f = float(np.clip(fraction, 0.0, 1.0))
    out = np.array([np.interp(f, s, track[:, k]) for k in range(3)])
    out[2] = float(se2.wrap_angle(out[2]))
    return out


class UdpTracker:
    """External pose fixes from a UDP socket on localhost.

    Each datagram holds one or more lines ``t,x,y,theta`` (s, m, m, rad; world
    frame); malformed lines are counted (``rejected``) and logged, never
    raised. :meth:`latest` returns the newest fix (largest ``t``) if it arrived
    within ``max_age_s`` (by ``clock``), with ``sigma`` ``(x_m, y_m, theta_rad)``.

    Parameters
    ----------
    port : int
        UDP port to bind (0: any free port; read it back from ``port``).
    sigma : (3,) floats
        Standard deviation of a fix (m, m, rad), as the tracker states it.
    max_age_s : float
        Fixes older than this are ignored.
    """

    def __init__(self, port: int = 0, host: str = "127.0.0.1", sigma: Sequence[float] = (0.005, 0.005, 0.01),
                 max_age_s: float = 1.0, clock: Clock | None = None) -> None:
        self.sigma = tuple(float(s) for s in sigma)
        if len(self.sigma) != 3 or any(not (s > 0 and math.isfinite(s)) for s in self.sigma):
            raise InputError("tracker", f"sigma must be three positive numbers, got {sigma!r}")
        self.max_age_s = float(max_age_s)
        self.clock: Clock = clock or MonotonicClock()
        self._sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            self._sock.bind((host, int(port)))
        except OSError as exc:
            self._sock.close()
            raise InputError(f"udp://{host}:{port}", f"cannot bind the tracker socket ({exc.strerror or exc})") from None
        self._sock.setblocking(False)
        self.host, self.port = self._sock.getsockname()[:2]
        self._fix: tuple[float, tuple[float, float, float]] | None = None
        self._received_s = -math.inf
        self.rejected = 0
        self.accepted = 0

    def poll(self) -> None:
        """Drain the socket, keeping the newest fix."""
        while True:
            try:
                data = self._sock.recv(65536)
            except (BlockingIOError, InterruptedError):
                return
            except OSError:
                return
            for line in data.decode("utf-8", "replace").splitlines():
                if not line.strip():
                    continue
                try:
                    t, x, y, th = (float(v) for v in line.split(","))
                    if not all(math.isfinite(v) for v in (t, x, y, th)):
                        raise ValueError("not finite")
                except ValueError:
                    self.rejected += 1
                    log.warning("tracker: ignored line %r (want t,x,y,theta)", line[:80])
                    continue
                self.accepted += 1
                if self._fix is None or t >= self._fix[0]:
                    self._fix = (t, (x, y, float(se2.wrap_angle(th))))
                    self._received_s = self.clock.now()

    def latest(self) -> tuple[float, tuple[float, float, float], tuple[float, float, float]] | None:
        """``(t, pose, sigma)`` of the newest fresh fix, or ``None``."""
        self.poll()
        if self._fix is None or self.clock.now() - self._received_s > self.max_age_s:
            return None
        return self._fix[0], self._fix[1], self.sigma  # type: ignore[return-value]

    def close(self) -> None:
        self._sock.close()


@dataclass(frozen=True)
class CycleReport:
    """What the servo layer measured during one cycle.

    ``tracking_error_rad`` is the largest ``|goal - present|`` over the
    cycle's reads (rad, goal = the target written one tick before the read),
    on joint ``worst_joint``; ``n_clamped`` counts targets clamped to servo
    limits; ``reads`` how many position reads were made.
    """

    cycle: int
    ticks: int
    reads: int
    fraction: float
    tracking_error_rad: float
    worst_joint: str
    n_clamped: int
    faults: tuple[str, ...]


class DynamixelRobot:
    """A robot of Dynamixel servos that runs whole gait cycles.

    Parameters
    ----------
    bus : DynamixelBus
        Open bus with every servo of ``servo_map`` (see :meth:`open`).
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
        Fraction of a cycle over which a changed command is blended in.
    start_pose : (3,)
        Initial world pose of the dead-reckoned estimate (:meth:`set_pose` resets it).
    """

    def __init__(self, bus: DynamixelBus, servo_map: ServoMap, library: PrimitiveLibrary,
                 pose_source: UdpTracker | None = None, contact_source: str | Antenna | None = "antenna",
                 clock: Clock | None = None, read_every: int | None = None, blend_fraction: float = 0.25,
                 start_pose: Sequence[float] = (0.0, 0.0, 0.0)) -> None:
        self.bus = bus
        self.servo_map = servo_map
        self.library = library
        servo_map.check_robot(int(library.robot["n_segments"]))
        self.model = GaitModel.from_library(library, lift_rad=servo_map.step_lift_rad)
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
            raise InputError("--contact-source", f"unknown contact source {contact_source!r} (antenna or none)")
        self.clock: Clock = clock or MonotonicClock()
        self.read_every = int(read_every or servo_map.read_every)
        if self.read_every < 1:
            raise ValueError("read_every must be at least 1")
        if not 0.0 <= blend_fraction <= 1.0:
            raise ValueError(f"blend_fraction must be in [0, 1], got {blend_fraction}")
        self.blend_fraction = float(blend_fraction)
        self.period_s = float(library.period_s)
        self.n_ticks = max(1, int(round(self.period_s * servo_map.control_rate_hz)))
        self.dt_s = self.period_s / self.n_ticks
        self.gait_servos = servo_map.gait_servos
        self._servos = servo_map.all_servos
        self._ids = tuple(s.id for s in self._servos)
        self._names = tuple(s.name for s in self._servos)
        self._estimate = np.asarray(start_pose, dtype=float).reshape(3)
        self._prev_control: tuple[float, float, str] | None = None
        self._held_rad: NDArray[np.float64] | None = None     # gait-servo angles to blend from
        self._last_goal: NDArray[np.int64] | None = None      # last written goal ticks (all servos)
        self._owns_pose_source = False
        self._prepared = False
        self._closed = False
        self.reports: list[CycleReport] = []

    # -- construction -------------------------------------------------------------------
    @classmethod
    def open(cls, port: str, servo_map_path: str | Path | ServoMap, library: PrimitiveLibrary | str | Path,
             pose_source: UdpTracker | str | None = None, contact_source: str | None = "auto",
             clock: Clock | None = None, **kwargs: Any) -> DynamixelRobot:
        """Open the port, check every servo and make the robot ready (torque on, holding its shape).

        Parameters
        ----------
        port : str
            Serial device of the U2D2 / USB interface (or an emulator's pty).
        servo_map_path : path or ServoMap
            The servo-map YAML (``robots/robophysical.servos.yaml``).
        library : PrimitiveLibrary or path
            The primitive library the plan was made with (its robot must match the map).
        pose_source : None, "dead-reckoning", "udp:PORT" or a UdpTracker
            ``udp:PORT`` binds a :class:`UdpTracker` on ``127.0.0.1:PORT`` (closed with the robot).
        contact_source : "auto", "antenna" or None
            ``"antenna"`` needs an ``antenna`` joint in the servo map; ``None`` or ``"none"``: no
            contacts; ``"auto"`` (default): the antenna if the map has one, else none.
        clock : Clock, optional
        **kwargs
            ``read_every``, ``blend_fraction``, ``start_pose`` (see the class).

        Raises :class:`InputError` (bad files, the port) or :class:`HardwareError`
        (missing servos, communication), each one line.
        """
        smap = servo_map_path if isinstance(servo_map_path, ServoMap) else load_servo_map(servo_map_path)
        lib = library if isinstance(library, PrimitiveLibrary) else load_library(library)
        smap.check_robot(int(lib.robot["n_segments"]))
        owns = False
        if pose_source in (None, "dead-reckoning", "none"):
            src = None
        elif isinstance(pose_source, str) and pose_source.startswith("udp:"):
            try:
                udp_port = int(pose_source[4:])
            except ValueError:
                raise InputError("--pose-source", f"want udp:PORT, got {pose_source!r}") from None
            src = UdpTracker(udp_port, clock=clock)
            owns = True
        elif isinstance(pose_source, UdpTracker):
            src = pose_source
        else:
            raise InputError("--pose-source", f"unknown pose source {pose_source!r} (dead-reckoning or udp:PORT)")
        if contact_source == "auto":
            contact_source = "antenna" if smap.antenna is not None else None
        if contact_source == "none":
            contact_source = None
        bus = DynamixelBus.open(port, smap.ids, baud_rate=smap.baud_rate)
        try:
            robot = cls(bus, smap, lib, pose_source=src, contact_source=contact_source, clock=clock, **kwargs)
            robot._owns_pose_source = owns
            robot.prepare()
        except BaseException:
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
        self.bus.set_torque(True)
        self._last_goal = goal
        self._held_rad = np.array([s.to_rad(present[s.id]) for s in self.gait_servos])
        self._prepared = True

    # -- the Robot protocol --------------------------------------------------------------
    @property
    def estimated_pose(self) -> tuple[float, float, float]:
        """The robot's own dead-reckoned world pose (reset by tracker fixes and :meth:`set_pose`)."""
        return (float(self._estimate[0]), float(self._estimate[1]), float(self._estimate[2]))

    def set_pose(self, pose: Sequence[float]) -> None:
        """Reset the dead-reckoned estimate (world pose) used to stamp contacts."""
        self._estimate = np.asarray(pose, dtype=float).reshape(3)

    def _angles(self, control: tuple[float, float, str], phases: NDArray[np.float64]) -> NDArray[np.float64]:
        """``(K, S)`` gait-servo angles (rad) of a control at cycle fractions ``phases``."""
        by_name = self.model.targets(control[0], control[1], control[2], phases).by_name()
        return np.stack([by_name[s.name] for s in self.gait_servos], axis=-1)

    def cycle_targets(self, command: CycleCommand) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Phases ``(n,)`` and blended gait-servo angles ``(n, S)`` this cycle will write (no IO).

        Tick ``i`` writes the target for phase ``(i + 1) / n``.
        """
        phases = np.arange(1, self.n_ticks + 1) / self.n_ticks
        new = self._angles(command.control, phases)
        if self._prev_control is not None and self._prev_control == command.control:
            return phases, new
        if self._prev_control is not None:
            old = self._angles(self._prev_control, phases)
        else:
            assert self._held_rad is not None
            old = np.broadcast_to(self._held_rad, new.shape)
        if self.blend_fraction <= 0:
            return phases, new
        s = smoothstep(phases / self.blend_fraction)[:, None]
        return phases, (1.0 - s) * old + s * new

    def execute(self, command: CycleCommand) -> Observation:
        """Run one gait cycle (streamed at the control rate); stop early on an antenna stop force."""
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
        ids = self._ids
        assert self._last_goal is not None
        goal_prev = self._last_goal
        t0 = self.clock.now()
        max_err, worst, reads = 0.0, "", 0
        contacts: list[Contact] = []
        in_contact = False
        stopped_at: int | None = None

        def read_back() -> None:
            nonlocal max_err, worst, reads
            present = self.bus.read_present_ticks()
            err = np.abs(goal_prev - np.array([present[i] for i in ids]))
            reads += 1
            k = int(np.argmax(err))
            if err[k] * _TICK_RAD > max_err:
                max_err, worst = float(err[k] * _TICK_RAD), self._names[k]

        for i in range(self.n_ticks):
            self.clock.sleep_until(t0 + i * self.dt_s)
            if i > 0 and i % self.read_every == 0:
                read_back()
            if self.antenna is not None:
                load = self.bus.read_load_permille(self.antenna.servo.id)
                force = self.antenna.force_n(load)
                phase = i / self.n_ticks
                if force >= self.antenna.contact_force_n:
                    if not in_contact:
                        contacts.append(self._contact(command, phase, load, force, start_pose))
                        in_contact = True
                    if force >= self.antenna.stop_force_n:
                        stopped_at = i
                        break
                else:
                    in_contact = False
            self.bus.write_goal_ticks(dict(zip(ids, ticks[i].tolist(), strict=True)))
            goal_prev = ticks[i]
        if stopped_at is None:
            self.clock.sleep_until(t0 + self.n_ticks * self.dt_s)
            read_back()
            fraction = 1.0
            self._prev_control = command.control
        else:
            fraction = stopped_at / self.n_ticks
            if stopped_at > 0:
                self._held_rad = angles[stopped_at - 1]
            elif self._prev_control is not None:  # stopped before the first write: still at the old cycle's end
                self._held_rad = self._angles(self._prev_control, np.array([1.0]))[0]
            self._prev_control = None
        self._last_goal = np.asarray(goal_prev, dtype=np.int64)
        faults = self._faults()
        max_track = math.radians(self.servo_map.limits.max_tracking_error_deg)
        if max_err > max_track:
            faults += (f"tracking error {math.degrees(max_err):.1f} deg on {worst} above "
                       f"{self.servo_map.limits.max_tracking_error_deg:g} deg",)
            log.warning("%s", faults[-1])
        self._estimate = se2.compose(start_pose, cycle_pose(self.library, command, fraction))
        pose = sigma = None
        if self.pose_source is not None:
            fix = self.pose_source.latest()
            if fix is not None:
                _, p, sigma = fix
                pose = tuple(float(v) for v in p)
                self._estimate = np.array(pose)
        report = CycleReport(cycle=command.cycle, ticks=(stopped_at if stopped_at is not None else self.n_ticks),
                             reads=reads, fraction=fraction, tracking_error_rad=max_err, worst_joint=worst,
                             n_clamped=n_clamped, faults=faults)
        self.reports.append(report)
        log.info("cycle %d: %.0f %% done, tracking error %.2f deg (%s), %d faults", command.cycle,
                 100 * fraction, math.degrees(max_err), worst or "-", len(faults))
        return Observation(cycle=command.cycle, completed=stopped_at is None, fraction=float(fraction),
                           pose=pose, pose_sigma=sigma, contacts=tuple(contacts), t_s=float(self.clock.now()),
                           faults=faults)

    def _contact(self, command: CycleCommand, phase: float, load: int, force: float,
                 start_pose: NDArray[np.float64]) -> Contact:
        """The antenna tip in the body frame at ``phase`` (the contact point), side from the load sign."""
        assert self.antenna is not None
        ant = self.antenna
        shape = body_shape(self.model.robot, self.model.gait, command.a3_deg, command.k1, command.direction,
                           np.array([2.0 * math.pi * phase]))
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

    def _faults(self) -> tuple[str, ...]:
        """Hardware error status, voltage and temperature outside the servo map's limits."""
        lim = self.servo_map.limits
        out: list[str] = []
        for i, (bits, volts, temp) in self.bus.read_status_all().items():
            name = self.servo_map.by_id(i).name
            if bits:
                out.append(f"servo {i} ({name}): hardware error 0x{bits:02x} ({describe_hardware_error(bits)})")
            if not lim.min_voltage_v <= volts <= lim.max_voltage_v:
                out.append(f"servo {i} ({name}): input voltage {volts:.1f} V outside "
                           f"[{lim.min_voltage_v:g}, {lim.max_voltage_v:g}] V")
            if temp > lim.max_temperature_c:
                out.append(f"servo {i} ({name}): temperature {temp} C above {lim.max_temperature_c:g} C")
        for f in out:
            log.warning("%s", f)
        return tuple(out)

    def stop(self) -> None:
        """Hold the current shape: re-send the last goals (torque stays on)."""
        if self._closed or not self._prepared or self._last_goal is None:
            return
        self.bus.write_goal_ticks(dict(zip(self._ids, self._last_goal.tolist(), strict=True)))
        if self._prev_control is not None:
            phases = np.array([1.0])
            self._held_rad = self._angles(self._prev_control, phases)[0]
            self._prev_control = None

    def close(self) -> None:
        """Torque off and close the port (idempotent; a failing torque-off is logged, the port still closed)."""
        if self._closed:
            return
        self._closed = True
        try:
            if self.bus.is_open and self._prepared:
                self.bus.set_torque(False)
        except HardwareError as exc:
            log.warning("torque off failed: %s", exc)
        finally:
            self.bus.close()
            if self._owns_pose_source and self.pose_source is not None:
                self.pose_source.close()

    def __enter__(self) -> DynamixelRobot:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
