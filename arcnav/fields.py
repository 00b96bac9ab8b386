"""The reader toolkit: checked reading of the small documents every arcnav file format is made of.

Map files (:mod:`arcnav.maps`), primitive libraries (:mod:`arcnav.primitives.library`), servo maps
(:mod:`arcnav.robot.servomap`), physics files (:mod:`arcnav.sim.physics`), the robot section of a
library (:mod:`arcnav.gm.robot`) and sweep specs read their fields through these helpers, so a
field is checked, and a bad one described, the same way in every format.

Every helper raises :class:`~arcnav.errors.InputError` naming the file and the field (``where``), so
that a user can fix the file from the one-line message alone. Nothing here builds Python objects from
YAML tags: YAML goes through :func:`yaml.safe_load` only.

**One unit rule for angles:** degrees where a person types (flags, ``_deg`` fields of the documents a
person writes: a map's scenario, a sweep spec), radians in the documents programs exchange (plans,
run logs, serve requests, ``_rad`` fields). A value that looks like the other unit is warned about
(:func:`angle_rad`): a "degrees" heading of 1.5708 is probably radians, a "radians" heading of 90 is
surely degrees (refused where a program's input is checked strictly, ``arcnav serve``).
"""
from __future__ import annotations

import json
import logging
import math
import re
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

import yaml

from arcnav.errors import InputError
from arcnav.textio import read_text_file

log = logging.getLogger(__name__)

__all__ = [
    "mapping",
    "angle_rad",
    "looks_like_other_unit",
    "read_text",
    "load_yaml",
    "load_json",
    "describe",
    "get_mapping",
    "number",
    "positive",
    "point",
    "number_list",
    "check_keys",
    "check_resolution",
    "resolution",
    "MIN_RESOLUTION_M",
    "MAX_RESOLUTION_M",
]

#: Largest map document read (bytes): a map description is a few kB; a
#: multi-hundred-MB file is a mistake (or an attack on the YAML parser).
MAX_DOCUMENT_BYTES = 64 * 1024 * 1024

#: The cell sizes a map may have (metres per cell), in every map format and for ``--resolution``:
#: from 1 mm (finer is no robot's map, and the search's distance field pads the grid by the robot's
#: reach in cells) to 100 m (coarser has no room for a robot of a metre; ``1e9`` is a typo, and
#: the search's checker subdivides a cell into ``resolution / 2.5 cm`` sub-cells).
MIN_RESOLUTION_M = 1e-3
MAX_RESOLUTION_M = 100.0


def describe(value: Any) -> str:
    """Short ``type 'value'`` text for messages (``str 'abc'``, ``list of 2``)."""
    if value is None:
        return "null"
    if isinstance(value, bool):
        return f"bool {value!r}"
    if isinstance(value, (list, tuple)):
        return f"a list of {len(value)}"
    if isinstance(value, dict):
        return "a mapping"
    text = repr(value)
    if len(text) > 40:
        text = text[:37] + "..."
    return f"{type(value).__name__} {text}"


def read_text(path: Path, source: str) -> str:
    """The file's text (UTF-8); InputError if missing, a directory, empty or not text."""
    return read_text_file(path, "map file", source=source, max_bytes=MAX_DOCUMENT_BYTES)


def _mark(exc: yaml.MarkedYAMLError) -> str:
    mark = exc.problem_mark or exc.context_mark
    return f" (line {mark.line + 1}, column {mark.column + 1})" if mark is not None else ""


def load_yaml(text: str, source: str) -> Any:
    """Parse YAML with :func:`yaml.safe_load`; syntax errors and object tags -> InputError."""
    try:
        return yaml.safe_load(text)
    except yaml.constructor.ConstructorError as exc:
        problem = exc.problem or "cannot be constructed"
        tag = re.search(r"tag '([^']*)'", problem)
        if tag:
            problem = f"YAML tag {tag.group(1).replace('tag:yaml.org,2002:', '!!')} is not allowed (plain data only)"
        raise InputError(source, f"{problem}{_mark(exc)}") from None
    except yaml.MarkedYAMLError as exc:
        problem = exc.problem or exc.context or "syntax error"
        raise InputError(source, f"YAML syntax error: {problem}{_mark(exc)}") from None
    except yaml.YAMLError as exc:
        raise InputError(source, f"YAML error: {exc}") from None
    except RecursionError:
        raise InputError(source, "YAML nesting too deep") from None


def load_json(text: str, source: str) -> Any:
    """Parse strict JSON (no NaN/Infinity); errors -> InputError with line and column."""

    def _no_constant(name: str) -> Any:
        raise ValueError(f"{name} is not valid JSON")

    try:
        return json.loads(text, parse_constant=_no_constant)
    except json.JSONDecodeError as exc:
        raise InputError(source, f"not valid JSON: {exc.msg} (line {exc.lineno}, column {exc.colno})") from None
    except (ValueError, RecursionError) as exc:
        raise InputError(source, f"not valid JSON: {exc}") from None


def get_mapping(doc: Any, source: str, where: str) -> Mapping[str, Any]:
    """``doc`` as a mapping with string keys, else InputError."""
    if not isinstance(doc, dict):
        raise InputError(source, f"{where} must be a mapping, got {describe(doc)}")
    for key in doc:
        if not isinstance(key, str):
            raise InputError(source, f"{where}: key {key!r} is not a string")
    return doc


def check_keys(doc: Mapping[str, Any], allowed: Sequence[str], source: str, where: str) -> None:
    """Reject keys not in ``allowed`` (typos would otherwise be silently ignored)."""
    unknown = [k for k in doc if k not in allowed]
    if unknown:
        raise InputError(
            source, f"{where}: unknown key '{unknown[0]}' (expected one of: {', '.join(allowed)})"
        )


def mapping(value: Any, source: str, where: str, allowed: Iterable[str] | None = None,
            required: Iterable[str] | None = None) -> Mapping[str, Any]:
    """``value`` as a mapping with string keys, only ``allowed`` keys (all of them when None) and every
    ``required`` one, else InputError naming the first problem."""
    d = get_mapping(value, source, where)
    if allowed is not None:
        ok = set(allowed)
        unknown = sorted(str(k) for k in d if k not in ok)
        if unknown:
            raise InputError(source, f"{where} has unknown key(s) {', '.join(unknown)} (allowed: {', '.join(sorted(ok))})")
    for k in sorted(required or ()):
        if k not in d:
            raise InputError(source, f"{where} is missing '{k}'")
    return d


def number(value: Any, source: str, where: str, *, kind: type = float, lo: float | None = None,
           hi: float | None = None, positive: bool = False, allow_none: bool = False) -> Any:
    """A finite real number (ints and floats; not bools, not strings), as ``kind`` (``float`` or ``int``:
    a whole number), optionally ``> 0`` (``positive``) and in ``[lo, hi]``; ``None`` when ``allow_none``."""
    if value is None and allow_none:
        return None
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise InputError(source, f"{where} must be a number, got {describe(value)}")
    try:
        out = float(value)
    except OverflowError:
        raise InputError(source, f"{where} is out of range, got a {len(str(value))}-digit number") from None
    if not math.isfinite(out):
        raise InputError(source, f"{where} must be finite, got {value!r}")
    if kind is int:
        if out != int(out):
            raise InputError(source, f"{where} must be an integer, got {value!r}")
        res: Any = int(value)
    else:
        res = out
    if positive and not out > 0:
        raise InputError(source, f"{where} must be positive, got {value!r}")
    if (lo is not None and out < lo) or (hi is not None and out > hi):
        if lo is not None and hi is not None:
            raise InputError(source, f"{where} must be in [{lo:g}, {hi:g}], got {value!r}")
        raise InputError(source, f"{where} must be at {'least' if lo is not None else 'most'} "
                                 f"{lo if lo is not None else hi:g}, got {value!r}")
    return res


#: Headings a person typing radians writes (multiples of pi/4), which are odd as degrees
_RADIAN_LOOKING = tuple(k * math.pi / 4 for k in range(-8, 9) if k)


def looks_like_other_unit(value: float, unit: str) -> bool:
    """Whether an angle given in ``unit`` (``"deg"`` or ``"rad"``) looks like the other unit: radians beyond a
    full turn (surely degrees), or degrees within 0.001 of a non-zero multiple of pi/4 (1.5708, 3.1416: radians)."""
    if unit == "rad":
        return abs(value) > 2.0 * math.pi + 1e-9
    return any(abs(value - r) < 1e-3 for r in _RADIAN_LOOKING)


def angle_rad(value: Any, source: str, where: str, unit: str) -> float:
    """An angle in ``unit`` (``"deg"``: a person's, ``"rad"``: a program's) as radians, with a warning (logged,
    naming the file and field) when it looks like the other unit (:func:`looks_like_other_unit`)."""
    v = number(value, source, where)
    if looks_like_other_unit(v, unit):
        other = "degrees" if unit == "rad" else "radians"
        log.warning("%s: %s %g looks like %s (the field is in %s)", source, where, v, other,
                    "radians" if unit == "rad" else "degrees")
    return v if unit == "rad" else math.radians(v)


def positive(value: Any, source: str, where: str) -> float:
    """A finite number > 0."""
    out = number(value, source, where)
    if not out > 0:
        raise InputError(source, f"{where} must be positive, got {value!r}")
    return out


def number_list(value: Any, n: int | None, source: str, where: str) -> list[float]:
    """A list of ``n`` numbers (any length if ``n`` is None)."""
    if not isinstance(value, (list, tuple)):
        raise InputError(source, f"{where} must be a list of {n or 'some'} numbers, got {describe(value)}")
    if n is not None and len(value) != n:
        raise InputError(source, f"{where} must have {n} numbers, got {len(value)}")
    return [number(v, source, f"{where}[{i}]") for i, v in enumerate(value)]


def point(value: Any, source: str, where: str) -> tuple[float, float]:
    """An ``[x, y]`` pair of numbers."""
    x, y = number_list(value, 2, source, where)
    return (x, y)


def resolution(value: Any, source: str, where: str) -> float:
    """A map's cell size (metres per cell) read from a file's field ``where``: a finite number > 0 in
    [:data:`MIN_RESOLUTION_M`, :data:`MAX_RESOLUTION_M`]."""
    res = number(value, source, where, positive=True)
    if not MIN_RESOLUTION_M <= res <= MAX_RESOLUTION_M:
        raise InputError(source, f"{where} must be in [{MIN_RESOLUTION_M:g}, {MAX_RESOLUTION_M:g}] metres per cell, "
                                 f"got {value!r}")
    return res


def check_resolution(value: Any, source: str) -> float | None:
    """``--resolution`` (metres per cell): None, or a finite number > 0 in
    [:data:`MIN_RESOLUTION_M`, :data:`MAX_RESOLUTION_M`].

    The message names the map file (``source``) and the flag.
    """
    if value is None:
        return None
    try:
        res = float(value)
    except (TypeError, ValueError, OverflowError):
        raise InputError(source, f"--resolution must be a number of metres per cell, got {value!r}") from None
    if not (math.isfinite(res) and res > 0):
        raise InputError(source, f"--resolution must be a positive number of metres per cell, got {value!r}")
    if not MIN_RESOLUTION_M <= res <= MAX_RESOLUTION_M:
        raise InputError(source, f"--resolution must be in [{MIN_RESOLUTION_M:g}, {MAX_RESOLUTION_M:g}] metres per "
                                 f"cell, got {value!r}")
    return res
