"""The servo-bus interface the robot layer drives: servo ticks and IDs in, servo state out.

:class:`ServoBus` is what :class:`arcnav.robot.hardware.DynamixelRobot` needs
from a bus of position-controlled servos. :class:`arcnav.robot.dynamixel_bus.DynamixelBus`
implements it over dynamixel-sdk (real servos, or the protocol 2.0 emulator on
a pseudo-terminal); a physics plant can implement it too, standing where the
Dynamixel bus stands, so the same robot code drives hardware and simulation.

Units are the servos' own: positions in ticks (4096 per turn, signed), load in
0.1 % of the stall torque (signed), voltage in volts, temperature in degrees
Celsius. Failures raise :class:`arcnav.robot.dynamixel_bus.HardwareError`
naming the port and, where known, the servo.
"""
from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING, Protocol, runtime_checkable

if TYPE_CHECKING:
    from arcnav.robot.clock import Clock

__all__ = ["ServoBus", "TorqueOffReport"]


@dataclass(frozen=True)
class TorqueOffReport:
    """What a best-effort torque-off achieved.

    ``confirmed_off`` are the servos whose torque-enable register read back 0;
    ``may_be_powered`` the servos that could not be confirmed (no answer, or
    still on after the retries), in bus order; ``attempts`` how many rounds were
    tried; ``notes`` what went wrong on the way (one short line each).
    """

    confirmed_off: tuple[int, ...]
    may_be_powered: tuple[int, ...]
    attempts: int
    notes: tuple[str, ...] = ()

    @property
    def ok(self) -> bool:
        return not self.may_be_powered


@runtime_checkable
class ServoBus(Protocol):
    """A bus of position-controlled servos with known IDs (see the module doc for units)."""

    port_name: str
    ids: tuple[int, ...]
    alerts: frozenset[int]
    """Servos whose last status packet carried the alert bit (a latched hardware error)."""

    @property
    def is_open(self) -> bool: ...

    def close(self) -> None:
        """Release the bus (idempotent)."""
        ...

    def ping_all(self, names: Mapping[int, str] | None = None) -> dict[int, int]:
        """``{id: model number}``; raise naming the servos that do not answer."""
        ...

    def set_position_mode(self) -> None:
        """Torque off, then position-control mode on every servo."""
        ...

    def set_torque(self, on: bool, ids: Iterable[int] | None = None) -> None:
        """Torque enable on or off (raises at the first servo that fails)."""
        ...

    def torque_off_all(self, budget_s: float | None = None, clock: Clock | None = None) -> TorqueOffReport:
        """Best-effort torque off of every servo: never raises; says which may still be powered.

        ``budget_s`` is how long servos not yet confirmed off may be retried, on ``clock`` (``None``: the
        bus's own default); a bus whose torque off is immediate (the physics plant's) ignores both.
        """
        ...

    def recover(self) -> None:
        """Make the bus usable again after an interrupted transaction (flush, reset the port state)."""
        ...

    def write_goal_ticks(self, goals: Mapping[int, int]) -> None:
        """Goal positions ``{id: ticks}`` in one (sync) write."""
        ...

    def read_present_ticks(self) -> dict[int, int]:
        """Present positions ``{id: ticks}`` of every servo."""
        ...

    def read_status_all(self) -> dict[int, tuple[int, float, int]]:
        """``{id: (hardware error bits, input voltage V, temperature C)}``."""
        ...

    def read_hardware_error(self, servo_id: int) -> int:
        """Hardware error status bits of one servo (0: none)."""
        ...

    def read_load_permille(self, servo_id: int) -> int:
        """Present load of one servo (signed, 0.1 % of its stall torque)."""
        ...

    def read_present_tick(self, servo_id: int) -> int:
        """Present position of one servo (ticks)."""
        ...

    def read_torque_enabled(self, servo_id: int) -> bool:
        """Whether the servo's torque is on."""
        ...
