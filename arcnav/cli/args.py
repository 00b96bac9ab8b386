"""Checking flags at the edge: comma-separated numbers (``--start X,Y,DEG``), numeric ranges, output paths."""
from __future__ import annotations

import math
from collections.abc import Iterable
from os import PathLike
from pathlib import Path

from arcnav.errors import InputError
from arcnav.textio import check_writable

__all__ = ["parse_floats", "check_number", "check_plan_flags", "check_outputs", "MAX_SEED"]

MAX_SEED = 2**63 - 1


def check_number(flag: str, value: float, *, positive: bool = False, nonnegative: bool = False,
                 at_least: float | None = None) -> None:
    """Raise :class:`InputError` naming ``flag`` unless ``value`` is finite and in range."""
    if not math.isfinite(value):
        raise InputError(flag, f"must be a finite number, got {value}")
    if positive and not value > 0:
        raise InputError(flag, f"must be positive, got {value:g}")
    if nonnegative and value < 0:
        raise InputError(flag, f"must be zero or positive, got {value:g}")
    if at_least is not None and value < at_least:
        raise InputError(flag, f"must be at least {at_least:g}, got {value:g}")


def check_plan_flags(*, resolution: float | None = None, seed: int | None = None) -> None:
    """The planning flags that are not planner knobs (those are checked by :func:`arcnav.cli.knobs.options_from_flags`)."""
    if resolution is not None:
        check_number("--resolution", resolution, positive=True)
    if seed is not None and not 0 <= seed <= MAX_SEED:
        raise InputError("--seed", f"must be an integer in 0 .. 2^63-1, got {seed}")


def check_outputs(outputs: Iterable[tuple[str, str | PathLike[str] | None]]) -> None:
    """Every output path given can be written now, and no two name the same file."""
    given = [(f, p) for f, p in outputs if p is not None]
    for f, p in given:
        check_writable(p, f"{f} {p}")
    seen: dict[str, str] = {}
    for f, p in given:
        key = str(Path(p).resolve())
        if key in seen:
            raise InputError(f"{seen[key]}/{f}", f"both name the same file {p}")
        seen[key] = f


def parse_floats(text: str, flag: str, n: int | None = None, form: str = "numbers") -> list[float]:
    """Finite comma-separated numbers from ``text``; exactly ``n`` of them when given.

    Raises :class:`InputError` naming ``flag``; ``form`` (e.g. ``"X,Y,DEG"``) is shown
    in the message.
    """
    parts = [t.strip() for t in text.split(",") if t.strip()]
    if n is not None and len(parts) != n:
        raise InputError(flag, f"expected {form} ({n} numbers separated by commas), got {text!r}")
    try:
        vals = [float(t) for t in parts]
    except ValueError:
        raise InputError(flag, f"expected {form} as comma-separated numbers, got {text!r}") from None
    if not vals or not all(math.isfinite(v) for v in vals):
        raise InputError(flag, f"expected finite comma-separated numbers, got {text!r}")
    return vals
