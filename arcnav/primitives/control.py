"""A control: what one gait cycle runs (turning-wave amplitude A3, ``k1``, direction).

:class:`Direction` is a :class:`~enum.StrEnum`: its members are the strings
``"forward"`` and ``"backward"`` of the file formats (they compare equal to
them, hash like them and are written as them by ``json``), so formats do not
change; parse outside text with ``Direction(text)`` (``ValueError`` names
the bad value). :class:`Control` is a ``NamedTuple`` (cheap in the planner's
hot loops, equal to the plain ``(a3_deg, k1, direction)`` tuple).
"""
from __future__ import annotations

from enum import StrEnum
from typing import NamedTuple

__all__ = ["Direction", "Control", "FORWARD", "BACKWARD", "DIRECTIONS"]


class Direction(StrEnum):
    """Walking direction of a gait cycle; backward flips the sign of the body wave's w1."""

    FORWARD = "forward"
    BACKWARD = "backward"

    @property
    def is_backward(self) -> bool:
        return self is Direction.BACKWARD


FORWARD = Direction.FORWARD
BACKWARD = Direction.BACKWARD
DIRECTIONS: tuple[Direction, ...] = (FORWARD, BACKWARD)


class Control(NamedTuple):
    """One gait cycle's control, exactly a plan step's: ``a3_deg`` (deg, any value in the
    library's range, linear interpolation between entries), ``k1`` and the direction."""

    a3_deg: float
    k1: float
    direction: Direction
