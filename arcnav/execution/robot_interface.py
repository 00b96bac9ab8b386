"""The robot interface the executor drives, and the values passed around the closed loop.

The executor runs whole gait cycles. Each cycle it sends one
:class:`CycleCommand` (an A3, ``k1`` and direction, exactly a plan step's
control) to a :class:`Robot`, which runs that cycle and answers with an
:class:`Observation`: where the robot is now (odometry or an external tracker,
with its uncertainty), whether the cycle ran to its end, and any contacts the
head's force-sensing antenna felt. Robots: the simulated robot
(:mod:`arcnav.robot.simulated`) and the Dynamixel robot
(:mod:`arcnav.robot.hardware`); both implement :class:`Robot`.

Frames: world poses ``[x, y, theta]`` (m, rad, REP-103, theta in [-pi, pi));
body frame x forward (head), y left.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Protocol, runtime_checkable

from arcnav.primitives.control import DIRECTIONS, Control, Direction

__all__ = ["CycleCommand", "Contact", "Fault", "FAULT_KINDS", "Observation", "Robot", "ShutdownReport"]


@dataclass(frozen=True)
class CycleCommand:
    """One gait cycle to run: the turning-wave amplitude and the direction.

    ``a3_deg`` may be any value in the library's range (linear interpolation
    between entries, as in a plan); ``cycle`` counts the run's cycles from 0.
    """

    cycle: int
    a3_deg: float
    k1: float
    direction: Direction

    def __post_init__(self) -> None:
        if self.direction not in DIRECTIONS:
            raise ValueError(f"direction must be 'forward' or 'backward', got {self.direction!r}")
        object.__setattr__(self, "direction", Direction(self.direction))

    @property
    def control(self) -> Control:
        return Control(float(self.a3_deg), float(self.k1), self.direction)


@dataclass(frozen=True)
class Contact:
    """One antenna contact during a cycle.

    ``point_body_m`` is the contact point in the body frame at the moment of
    contact (m); ``pose_at_contact`` the world pose then (the robot's estimate
    of it where the robot has no tracker); ``force_n`` the sensed force (N);
    ``phase`` the cycle fraction in [0, 1) at which it happened.
    """

    point_body_m: tuple[float, float]
    force_n: float
    phase: float
    pose_at_contact: tuple[float, float, float]

    @property
    def side(self) -> str:
        """``left`` / ``right`` (of the body axis) or ``centre`` within 1 cm."""
        y = self.point_body_m[1]
        return "centre" if abs(y) < 0.01 else ("left" if y > 0 else "right")


FAULT_KINDS = ("hardware_error", "voltage", "temperature", "tracking_error", "servo_lost", "bus", "rate")


@dataclass(frozen=True)
class Fault:
    """Something wrong with the robot's hardware, as the robot reports it.

    ``kind`` is one of :data:`FAULT_KINDS`: a servo's hardware error status
    bits, its input voltage or temperature outside the limits, a joint
    further from its goal than the tracking limit (stalled, blocked), a servo
    that no longer answers, the bus as a whole, or a control loop that cannot
    keep its rate. ``stop`` says whether the executor must stop the robot for
    it (the servo map configures this per kind; a lost servo or bus always
    stops, a late control loop never does). ``message`` is one line naming
    the servo and the fault.
    """

    kind: str
    message: str
    servo_id: int | None = None
    joint: str | None = None
    stop: bool = True

    def __post_init__(self) -> None:
        if self.kind not in FAULT_KINDS:
            raise ValueError(f"fault kind must be one of {FAULT_KINDS}, got {self.kind!r}")

    def __str__(self) -> str:
        return self.message

    def as_dict(self) -> dict[str, object]:
        return {"kind": self.kind, "message": self.message, "servo_id": self.servo_id, "joint": self.joint,
                "action": "stop" if self.stop else "warn"}


@dataclass(frozen=True)
class ShutdownReport:
    """What releasing the robot achieved (``Robot.close``).

    ``may_be_powered`` names the servos whose torque could not be confirmed
    off (``"12 (pitch_2)"``); empty when every servo was confirmed off, or for
    a robot without servos.
    """

    may_be_powered: tuple[str, ...] = ()
    confirmed_off: int = 0
    notes: tuple[str, ...] = ()

    @property
    def ok(self) -> bool:
        return not self.may_be_powered


@dataclass(frozen=True)
class Observation:
    """What the robot reports after a cycle.

    ``pose`` is the measured world pose at the end of the cycle (``None`` when
    the robot has no pose source this cycle: the executor then dead-reckons);
    ``pose_sigma`` its standard deviation ``(x_m, y_m, theta_rad)``.
    ``completed`` is False when the cycle was cut short (an antenna contact
    above the stop force); ``fraction`` is how much of it ran (0..1).
    ``true_pose`` is set only by simulators (for evaluation, never used by the
    executor). ``faults`` are the hardware faults the robot found during the
    cycle (:class:`Fault`); a fault with ``stop`` ends the run.
    """

    cycle: int
    completed: bool
    fraction: float
    pose: tuple[float, float, float] | None
    pose_sigma: tuple[float, float, float] | None
    contacts: tuple[Contact, ...] = ()
    t_s: float = 0.0
    true_pose: tuple[float, float, float] | None = None
    faults: tuple[Fault, ...] = field(default=())


@runtime_checkable
class Robot(Protocol):
    """A robot (real or simulated) that runs whole gait cycles."""

    def execute(self, command: CycleCommand) -> Observation:
        """Run one gait cycle; return after it ends (or stops on a contact)."""
        ...

    def stop(self) -> None:
        """Hold the current shape (torque stays on); safe to call at any time."""
        ...

    def close(self) -> ShutdownReport | None:
        """Release the hardware (torque off, port closed); idempotent; never raises for the hardware.

        Returns what the release achieved (``None``: nothing to report, e.g. a simulator).
        """
        ...
