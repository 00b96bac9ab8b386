"""The executor node's robots (:class:`arcnav.execution.model.Robot`) and what feeds them from topics.

* :class:`PoseMonitor` -- the newest fixes of the pose topic (thread-safe), their age, and
  a short history to look up the pose at a contact's stamp.
* :class:`ContactMonitor` -- antenna wrench samples per antenna; the contacts of a cycle are
  the samples of its time window whose force rises above ``contact_force_n``.
* :class:`AbortFlag` / :class:`AbortableClock` -- how a stop request reaches a cycle that is
  running: every wait of :class:`TopicRobot` and every control tick of ``DynamixelRobot``
  (through its clock) raises :class:`RunAborted` once the flag is set, outside any bus
  transaction (the flag is only read between them).
* :class:`TopicRobot` -- a robot whose servo driver is another node: one ``run`` command per
  gait cycle on the command topic, completion read back from the driver's reports
  (:mod:`arcnav.ros.convert`, "Gait commands"), the pose from the pose topic, contacts from the
  antenna topics. A driver that does not start a cycle within ``start_timeout_s`` or finish it
  within ``cycle_timeout_s`` is a ``bus`` fault that stops the run. A driver whose report names
  the cycle's pose and antenna messages (``pose_stamp``, ``wrench_stamps``: the simulated one)
  gets exactly those waited for -- so the observation depends on the robot, not on the
  machine's load -- and one that does not come within ``sync_timeout_s`` is a ``bus`` fault;
  without them the observation is the first pose stamped at or after the cycle's end (within
  ``pose_wait_s``, else dead reckoning) and the antenna samples that arrived within
  ``contact_grace_s`` of it, as a real robot's sensors give them.
* :class:`WrenchContacts` -- any robot (``DynamixelRobot``) with the antenna topics' contacts
  added to its observations.
"""
from __future__ import annotations

import collections
import logging
import math
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from typing import Any

from arcnav import se2
from arcnav.execution.robot_interface import Contact, CycleCommand, Fault, Observation, Robot, ShutdownReport
from arcnav.execution.runner import RunStopped
from arcnav.primitives.library import PrimitiveLibrary
from arcnav.robot.hardware import cycle_pose
from arcnav.ros.convert import AntennaSpec, PoseFix

__all__ = ["RunAborted", "AbortFlag", "AbortableClock", "PoseMonitor", "RobotPoseSource", "ContactMonitor",
           "TopicRobot", "WrenchContacts", "cycle_contacts",
           "STAMP_TOL_S"]

log = logging.getLogger(__name__)

#: Two stamps this close are the same stamp (s): a ROS time as float seconds near 1.7e9 resolves ~0.24 us.
STAMP_TOL_S = 1e-6


class RunAborted(RunStopped):
    """A stop was requested while the robot ran (lost pose source, shutdown signal, operator): the run
    loop (:func:`arcnav.execution.runner.run`) stops the robot and ends the run with its status."""


class AbortFlag:
    """A thread-safe stop request with its reason (and the run status it leads to)."""

    def __init__(self) -> None:
        self._event = threading.Event()
        self._lock = threading.Lock()
        self._reason = ""
        self._status = "failed"

    def set(self, reason: str, status: str = "failed") -> None:
        with self._lock:
            if not self._event.is_set():
                self._reason, self._status = reason, status
                self._event.set()

    def clear(self) -> None:
        with self._lock:
            self._event.clear()
            self._reason = ""

    @property
    def is_set(self) -> bool:
        return self._event.is_set()

    def raise_if_set(self) -> None:
        if self._event.is_set():
            raise RunAborted(self._reason, self._status)

    def wait(self, timeout_s: float) -> None:
        """Sleep up to ``timeout_s``; raise :class:`RunAborted` as soon as the flag is set."""
        if self._event.wait(max(0.0, timeout_s)):
            self.raise_if_set()


class AbortableClock:
    """Wall time whose sleeps raise :class:`RunAborted` when the flag is set (``DynamixelRobot``'s clock)."""

    def __init__(self, flag: AbortFlag) -> None:
        self.flag = flag

    def now(self) -> float:
        return time.monotonic()

    def sleep_until(self, t_s: float) -> None:
        self.flag.raise_if_set()
        self.flag.wait(t_s - time.monotonic())


class PoseMonitor:
    """The pose topic's fixes (module doc); ``timeout_s`` is how old the newest may be before the source is lost."""

    def __init__(self, topic: str, timeout_s: float, history: int = 400) -> None:
        self.topic = topic
        self.timeout_s = float(timeout_s)
        self._fixes: collections.deque[PoseFix] = collections.deque(maxlen=history)
        self._cond = threading.Condition()
        self.rejected = 0
        self.last_error = ""

    def add(self, fix: PoseFix) -> None:
        with self._cond:
            self._fixes.append(fix)
            self._cond.notify_all()

    def reject(self, why: str) -> None:
        with self._cond:
            self.rejected += 1
            self.last_error = why

    def latest(self) -> PoseFix | None:
        with self._cond:
            return self._fixes[-1] if self._fixes else None

    def age_s(self, now_s: float | None = None) -> float:
        """Seconds since the newest fix was received (inf: none yet)."""
        f = self.latest()
        return math.inf if f is None else (time.monotonic() if now_s is None else now_s) - f.received_s

    def fresh(self) -> PoseFix | None:
        """The newest fix if it is younger than ``timeout_s``."""
        f = self.latest()
        return f if f is not None and time.monotonic() - f.received_s <= self.timeout_s else None

    def at(self, stamp_s: float) -> PoseFix | None:
        """The fix stamped last at or before ``stamp_s`` (by stamp, not by arrival: messages may overtake)."""
        with self._cond:
            best = None
            for f in self._fixes:
                if f.stamp_s <= stamp_s + STAMP_TOL_S and (best is None or f.stamp_s > best.stamp_s):
                    best = f
            return best

    def _first_from(self, stamp_s: float) -> PoseFix | None:
        best = None
        for f in self._fixes:
            if f.stamp_s >= stamp_s - STAMP_TOL_S and (best is None or f.stamp_s < best.stamp_s):
                best = f
        return best

    def _stamped(self, stamp_s: float) -> PoseFix | None:
        for f in self._fixes:
            if abs(f.stamp_s - stamp_s) <= STAMP_TOL_S:
                return f
        return None

    def _wait_for(self, find: Callable[[], PoseFix | None], timeout_s: float, abort: AbortFlag | None) -> PoseFix | None:
        t_end = time.monotonic() + timeout_s
        while True:
            with self._cond:
                f = find()
                if f is not None:
                    return f
                left = t_end - time.monotonic()
                if left <= 0:
                    return None
                self._cond.wait(min(left, 0.02))
            if abort is not None:
                abort.raise_if_set()

    def wait_stamped_after(self, stamp_s: float, timeout_s: float, abort: AbortFlag | None = None) -> PoseFix | None:
        """The first fix stamped at or after ``stamp_s`` (the earliest stamp of those received), waiting up to
        ``timeout_s`` for one (None: none came). A real pose source's answer to "where did the cycle end"."""
        return self._wait_for(lambda: self._first_from(stamp_s), timeout_s, abort)

    def wait_stamped(self, stamp_s: float, timeout_s: float, abort: AbortFlag | None = None) -> PoseFix | None:
        """The fix stamped ``stamp_s`` (within :data:`STAMP_TOL_S`), waiting up to ``timeout_s`` (None: it did not come).

        For a driver that names the stamp of the pose it published at a cycle's end: the executor then
        sees exactly that fix, however late it arrives and whatever arrived before it.
        """
        return self._wait_for(lambda: self._stamped(stamp_s), timeout_s, abort)


class RobotPoseSource:
    """The pose monitor as ``DynamixelRobot``'s pose source (``latest() -> (t, pose, sigma)``, ``close()``)."""

    def __init__(self, monitor: PoseMonitor, default_sigma: Sequence[float]) -> None:
        self.monitor = monitor
        self.default_sigma = tuple(float(s) for s in default_sigma)

    def latest(self) -> tuple[float, tuple[float, float, float], tuple[float, float, float]] | None:
        f = self.monitor.fresh()
        if f is None:
            return None
        return f.stamp_s, f.pose, f.sigma or self.default_sigma  # type: ignore[return-value]

    def close(self) -> None:
        pass


@dataclass(frozen=True)
class _Sample:
    stamp_s: float
    force_n: float
    point_body_m: tuple[float, float]


class ContactMonitor:
    """Antenna wrench samples (module doc); one deque per antenna."""

    def __init__(self, specs: Sequence[AntennaSpec], contact_force_n: float, history: int = 4000) -> None:
        self.specs = tuple(specs)
        self.contact_force_n = float(contact_force_n)
        self._samples: list[collections.deque[_Sample]] = [collections.deque(maxlen=history) for _ in self.specs]
        self._cond = threading.Condition()

    def add(self, index: int, stamp_s: float, force_n: float, point_body_m: tuple[float, float]) -> None:
        with self._cond:
            self._samples[index].append(_Sample(float(stamp_s), float(force_n), point_body_m))
            self._cond.notify_all()

    def _wait(self, ready: Callable[[], bool], timeout_s: float, abort: AbortFlag | None) -> bool:
        t_end = time.monotonic() + timeout_s
        while True:
            with self._cond:
                if ready():
                    return True
                left = t_end - time.monotonic()
                if left <= 0:
                    return False
                self._cond.wait(min(left, 0.02))
            if abort is not None:
                abort.raise_if_set()

    def wait_until(self, stamp_s: float, timeout_s: float, abort: AbortFlag | None = None) -> bool:
        """Wait until every antenna has a sample stamped at or after ``stamp_s`` (True), or ``timeout_s`` passed."""
        return self._wait(lambda: all(any(s.stamp_s >= stamp_s - STAMP_TOL_S for s in d) for d in self._samples),
                          timeout_s, abort)

    def wait_stamped(self, stamps_s: Sequence[float], timeout_s: float, abort: AbortFlag | None = None) -> bool:
        """Wait until every antenna has a sample at each of ``stamps_s`` (True), or ``timeout_s`` passed (False).

        For a driver that names the stamps of the antenna samples it published for a cycle.
        """
        def ready() -> bool:
            return all(any(abs(s.stamp_s - t) <= STAMP_TOL_S for s in d) for d in self._samples for t in stamps_s)

        return self._wait(ready, timeout_s, abort)

    def events(self, t0_s: float, t1_s: float) -> list[tuple[int, _Sample]]:
        """Contacts in ``[t0_s, t1_s]``: each sample whose force reaches the threshold after one below it.

        The samples are taken in stamp order (a late message may arrive after a later one).
        """
        out = []
        with self._cond:
            for i, d in enumerate(self._samples):
                above = False
                for s in sorted(d, key=lambda s: s.stamp_s):
                    if s.stamp_s < t0_s - STAMP_TOL_S:
                        above = s.force_n >= self.contact_force_n
                        continue
                    if s.stamp_s > t1_s + STAMP_TOL_S:
                        break
                    hit = s.force_n >= self.contact_force_n
                    if hit and not above:
                        out.append((i, s))
                    above = hit
        return out


def cycle_contacts(contacts: ContactMonitor, pose: PoseMonitor | None, library: PrimitiveLibrary, command: CycleCommand,
                   start_pose: Sequence[float], t0_s: float, t1_s: float, fraction: float) -> tuple[Contact, ...]:
    """The antenna topics' contacts of one cycle that ran from ``t0_s`` to ``t1_s`` (its ``fraction``).

    The phase of a contact is its stamp's place in the window times ``fraction``; its pose
    is the pose topic's fix at that stamp, else ``start_pose`` dead-reckoned along the
    commanded cycle to that phase.
    """
    out = []
    span = max(t1_s - t0_s, 1e-9)
    for _, s in contacts.events(t0_s, t1_s):
        if abs(s.stamp_s - t1_s) <= STAMP_TOL_S:   # the sample of the cycle's end (where an antenna stopped it)
            u = 1.0
        elif abs(s.stamp_s - t0_s) <= STAMP_TOL_S:
            u = 0.0
        else:
            u = float(min(max((s.stamp_s - t0_s) / span, 0.0), 1.0))
        phase = u * float(fraction)
        fix = pose.at(s.stamp_s) if pose is not None else None
        if fix is not None and fix.stamp_s >= t0_s - STAMP_TOL_S:
            p = fix.pose
        else:
            q = se2.compose_one(tuple(float(v) for v in start_pose), tuple(cycle_pose(library, command, phase)))
            p = (float(q[0]), float(q[1]), float(se2.wrap_angle(q[2])))
        out.append(Contact(point_body_m=s.point_body_m, force_n=s.force_n, phase=phase, pose_at_contact=p))
    return tuple(out)


class _Reports:
    """The driver's reports by cycle (thread-safe)."""

    def __init__(self) -> None:
        self._by: dict[tuple[int, str], dict[str, Any]] = {}
        self._cond = threading.Condition()

    def add(self, rep: dict[str, Any]) -> None:
        with self._cond:
            self._by[(int(rep["cycle"]), str(rep["state"]))] = rep
            if len(self._by) > 64:
                for k in sorted(self._by)[:-32]:
                    del self._by[k]
            self._cond.notify_all()

    def wait(self, cycle: int, state: str, timeout_s: float, abort: AbortFlag) -> dict[str, Any] | None:
        t_end = time.monotonic() + timeout_s
        while True:
            with self._cond:
                rep = self._by.get((cycle, state))
                if rep is not None:
                    return rep
                left = t_end - time.monotonic()
                if left <= 0:
                    return None
                self._cond.wait(min(left, 0.02))
            abort.raise_if_set()


class TopicRobot:
    """A robot driven over topics (module doc). ``publish(text)`` sends one command JSON."""

    def __init__(self, library: PrimitiveLibrary, publish: Callable[[str], None], now_s: Callable[[], float],
                 abort: AbortFlag, pose: PoseMonitor | None, contacts: ContactMonitor | None,
                 start_pose: Sequence[float], *, start_timeout_s: float = 2.0, cycle_timeout_s: float | None = None,
                 pose_wait_s: float = 0.5, contact_grace_s: float = 0.1, sync_timeout_s: float = 10.0,
                 command_topic: str = "gait_command", run_id: int | None = None) -> None:
        from arcnav.ros.convert import gait_command, stop_command  # noqa: PLC0415

        self._gait_command, self._stop_command = gait_command, stop_command
        self.library = library
        self.publish = publish
        self.now_s = now_s
        self.abort = abort
        self.pose = pose
        self.contacts = contacts
        self.period_s = float(library.period_s)
        self.start_timeout_s = float(start_timeout_s)
        self.cycle_timeout_s = float(cycle_timeout_s) if cycle_timeout_s else 2.0 * self.period_s + 2.0
        self.pose_wait_s = float(pose_wait_s)
        self.contact_grace_s = float(contact_grace_s)
        self.sync_timeout_s = float(sync_timeout_s)
        self.command_topic = command_topic
        self.run_id = run_id
        self.reports = _Reports()
        self._estimate = tuple(float(v) for v in start_pose)
        self._last_cycle: int | None = None
        self.closed = False
        self.dead_reckoned_cycles = 0

    def on_report(self, rep: dict[str, Any]) -> None:
        """A parsed driver report (:func:`arcnav.ros.convert.parse_driver_report`), from the subscription.

        A report that names another run (a late one of an earlier run) is dropped.
        """
        if rep.get("run") is not None and self.run_id is not None and rep["run"] != self.run_id:
            return
        self.reports.add(rep)

    def set_pose(self, pose: Sequence[float]) -> None:
        self._estimate = tuple(float(v) for v in pose)

    def execute(self, command: CycleCommand) -> Observation:
        self.abort.raise_if_set()
        cycle_pose(self.library, command, 1.0)   # validates the command before anything moves
        start_pose = self._estimate
        self._last_cycle = command.cycle
        self.publish(self._gait_command(command, self.period_s, self.run_id))
        started = self.reports.wait(command.cycle, "started", self.start_timeout_s, self.abort)
        if started is None:
            msg = (f"the gait driver did not start cycle {command.cycle} within {self.start_timeout_s:g} s "
                   f"(is a driver subscribed to {self.command_topic}?)")
            self.publish(self._stop_command("stop", command.cycle, msg))
            return Observation(cycle=command.cycle, completed=False, fraction=0.0, pose=None, pose_sigma=None,
                               t_s=self.now_s(), faults=(Fault("bus", msg),))
        done = self.reports.wait(command.cycle, "done", self.cycle_timeout_s, self.abort)
        if done is None:
            msg = f"the gait driver did not finish cycle {command.cycle} within {self.cycle_timeout_s:g} s"
            self.publish(self._stop_command("stop", command.cycle, msg))
            return Observation(cycle=command.cycle, completed=False, fraction=0.0, pose=None, pose_sigma=None,
                               t_s=self.now_s(), faults=(Fault("bus", msg),))
        t0 = float(done["t_start"]) if math.isfinite(done["t_start"]) else float(started["t_start"])
        t1 = float(done["t_end"]) if math.isfinite(done["t_end"]) else self.now_s()
        fraction = float(done["fraction"])
        completed = bool(done["completed"]) and fraction >= 1.0 - 1e-9
        fix = None
        missing: list[str] = []
        if self.pose is not None:
            if done.get("pose_stamp") is not None:   # the driver names its end-of-cycle fix: that one, however late
                fix = self.pose.wait_stamped(float(done["pose_stamp"]), self.sync_timeout_s, self.abort)
                if fix is None:
                    missing.append(f"the pose stamped {done['pose_stamp']:.6f} on {self.pose.topic}")
            else:
                fix = self.pose.wait_stamped_after(t1, self.pose_wait_s, self.abort)
        contacts: tuple[Contact, ...] = ()
        if self.contacts is not None and self.contacts.specs:
            if done.get("wrench_stamps") is not None:   # the driver names the cycle's antenna samples: all of them
                if not self.contacts.wait_stamped(done["wrench_stamps"], self.sync_timeout_s, self.abort):
                    missing.append("the antenna samples stamped "
                                   + ", ".join(f"{t:.6f}" for t in done["wrench_stamps"]) + " on "
                                   + ", ".join(sp.topic for sp in self.contacts.specs))
            else:
                self.contacts.wait_until(t1, self.contact_grace_s, self.abort)
            contacts = cycle_contacts(self.contacts, self.pose, self.library, command, start_pose, t0, t1, fraction)
        if missing:
            # never a silently different observation: the run stops and says which message never came
            msg = (f"cycle {command.cycle}: the driver reported {' and '.join(missing)}, but "
                   f"{'they' if len(missing) > 1 else 'it'} did not arrive within {self.sync_timeout_s:g} s")
            return Observation(cycle=command.cycle, completed=completed, fraction=fraction, pose=None, pose_sigma=None,
                               contacts=contacts, t_s=t1, faults=(*tuple(done.get("faults", ())), Fault("bus", msg)))
        q = se2.compose_one(start_pose, tuple(cycle_pose(self.library, command, fraction)))
        self._estimate = (float(q[0]), float(q[1]), float(se2.wrap_angle(q[2])))
        pose = sigma = None
        if fix is not None:
            pose, sigma = fix.pose, fix.sigma
            self._estimate = fix.pose
        elif self.pose is not None:
            self.dead_reckoned_cycles += 1
            log.warning("cycle %d: no pose stamped after the cycle's end within %.2f s: dead reckoning this cycle",
                        command.cycle, self.pose_wait_s)
        return Observation(cycle=command.cycle, completed=completed, fraction=fraction, pose=pose, pose_sigma=sigma,
                           contacts=contacts, t_s=t1, faults=tuple(done.get("faults", ())))

    def stop(self) -> None:
        """Hold the shape (the driver stops a running cycle at once)."""
        self.publish(self._stop_command("stop", self._last_cycle, "executor stop"))

    def close(self) -> ShutdownReport | None:
        """Stop and ask the driver to turn torque off (it cannot be confirmed from here)."""
        if not self.closed:
            self.closed = True
            self.publish(self._stop_command("release", self._last_cycle, "executor released the robot"))
        return None


class WrenchContacts:
    """``robot`` with the antenna topics' contacts added to each observation (module doc)."""

    def __init__(self, robot: Robot, contacts: ContactMonitor, pose: PoseMonitor | None, library: PrimitiveLibrary,
                 now_s: Callable[[], float], start_pose: Sequence[float]) -> None:
        self.robot = robot
        self.contacts = contacts
        self.pose = pose
        self.library = library
        self.now_s = now_s
        self._estimate = tuple(float(v) for v in start_pose)

    def execute(self, command: CycleCommand) -> Observation:
        t0 = self.now_s()
        obs = self.robot.execute(command)
        t1 = self.now_s()
        found = cycle_contacts(self.contacts, self.pose, self.library, command, self._estimate, t0, t1, obs.fraction)
        if obs.pose is not None:
            self._estimate = obs.pose
        else:
            q = se2.compose_one(self._estimate, tuple(cycle_pose(self.library, command, obs.fraction)))
            self._estimate = (float(q[0]), float(q[1]), float(se2.wrap_angle(q[2])))
        return replace(obs, contacts=tuple(obs.contacts) + found) if found else obs

    def stop(self) -> None:
        self.robot.stop()

    def close(self) -> ShutdownReport | None:
        return self.robot.close()

    def __getattr__(self, name: str) -> Any:
        return getattr(self.robot, name)
