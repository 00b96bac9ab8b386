"""Errors that carry what a user needs to fix their input.

Library code raises these; the CLI turns :class:`InputError` into one line on
stderr (``arcnav: <file>: <problem>``) and exit code 2, and
:class:`NoSolutionError` into exit code 1.
"""
from __future__ import annotations

from os import PathLike
from typing import Any

__all__ = ["ArcnavError", "InputError", "NoSolutionError", "CoreBuildError"]


class ArcnavError(Exception):
    """Base class of every error arcnav raises on purpose."""


class InputError(ArcnavError, ValueError):
    """Bad input: a malformed file, a wrong value, a start inside an obstacle.

    ``source`` names the file (or the flag) the problem is in; ``message`` says
    what is wrong in one line.
    """

    def __init__(self, source: str | PathLike[str] | None, message: str) -> None:
        self.source = None if source is None else str(source)
        self.message = " ".join(str(message).split())  # always one line
        super().__init__(self.one_line())

    def __reduce__(self) -> str | tuple[Any, ...]:
        # picklable (a worker process's error reaches the parent as itself); subclasses with other
        # constructors pickle as they did
        if type(self) is InputError:
            return (InputError, (self.source, self.message))
        return super().__reduce__()

    def one_line(self) -> str:
        if self.source:
            return f"{self.source}: {self.message}"
        return self.message


class CoreBuildError(ArcnavError):
    """The compiled planner core (``arcnav.planning._core``) is missing or older than its source: an installation problem."""


class NoSolutionError(ArcnavError):
    """A well-formed problem with no solution within the limits (exit code 1)."""

    def __init__(self, reason: str) -> None:
        self.reason = " ".join(str(reason).split())
        super().__init__(self.reason)

    def __reduce__(self) -> str | tuple[Any, ...]:
        if type(self) is NoSolutionError:
            return (NoSolutionError, (self.reason,))
        return super().__reduce__()
