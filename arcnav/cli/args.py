"""Parsing of comma-separated numeric flags (``--k1 0,0.2``, ``--start X,Y,DEG``)."""
from __future__ import annotations

import math

from arcnav.errors import InputError

__all__ = ["parse_floats"]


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
