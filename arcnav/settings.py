"""One declaration per knob: help, unit, range and every front end's name for it, on the options field.

An options dataclass (:class:`~arcnav.planning.problem.PlannerOptions`,
:class:`~arcnav.execution.step.ExecutorOptions`) declares each field with :func:`knob`::

    weight: float = knob(1.5, "Weighted A* weight (1 = optimal within the lattice).", lo=1.0, hi=100.0,
                         cli="--weight", ros="weight", serve="weight", spec="weight")

and every front end derives its own from that one declaration, so a default, a range or a help text is
written once (Nav2 declares each parameter once in the same way):

* the CLI's typer options (:func:`arcnav.cli.knobs.option`), with the default and the help from here;
* the ROS parameters (:func:`arcnav.ros.params.knob_params`), with their descriptor ranges from here;
* the keys of an ``arcnav serve`` request and of an ``arcnav eval`` spec (:func:`changes_from_mapping`);
* the dataclass's own validation (:func:`check_knobs`, called from ``__post_init__``).

Units: the field holds SI units and radians (its name says which: ``_m``, ``_s``, ``_rad``). A knob with
``person="deg"`` is typed in degrees where a person types it (the CLI and the ROS parameters) and
converted here (:meth:`Knob.from_person`), so there is one unit rule: degrees where a person types,
radians in files and requests. A few fields are degrees by name (``a3_step_deg``): those are degrees
everywhere.

Pure and cheap: nothing but the standard library and :mod:`arcnav.errors` (the CLI's ``--help`` reads it).
"""
from __future__ import annotations

import functools
import math
from collections.abc import Mapping
from dataclasses import MISSING, Field, dataclass, field, fields
from typing import Any

from arcnav.errors import InputError

__all__ = ["Knob", "knob", "knobs", "knob_of", "default_of", "check_knobs", "knob_problem", "coerce",
           "changes_from_mapping", "front_end_names", "KNOB_KEY"]

#: The dataclass field metadata key a :class:`Knob` is kept under.
KNOB_KEY = "arcnav.knob"


@dataclass(frozen=True)
class Knob:
    """What the front ends need to know of one options field (module doc).

    ``kind`` is ``float``, ``int``, ``bool`` or ``str``; ``optional`` allows ``None``. ``lo`` / ``hi``
    bound the value (``lo_open``: strictly above ``lo``); ``choices`` lists a string knob's values.
    ``cli`` is the flag (``"--weight"``; a boolean flag as ``"--backward/--no-backward"``); ``ros``,
    ``serve`` and ``spec`` are its names as a ROS parameter, an ``arcnav serve`` request key and an
    ``arcnav eval`` spec key (``None``: that front end does not offer it). ``person`` is ``"deg"`` for a
    radian field typed in degrees by people.
    """

    help: str
    kind: type = float
    unit: str = ""
    lo: float | None = None
    hi: float | None = None
    lo_open: bool = False
    choices: tuple[str, ...] = ()
    optional: bool = False
    cli: str | None = None
    metavar: str | None = None
    ros: str | None = None
    serve: str | None = None
    spec: str | None = None
    person: str = ""

    # -- units -------------------------------------------------------------------------------------
    def to_person(self, value: Any) -> Any:
        """The field's value as a person types it (degrees for a ``person="deg"`` knob)."""
        if self.person == "deg" and value is not None:
            return math.degrees(float(value))
        return value

    def from_person(self, value: Any) -> Any:
        """A value typed by a person -> the field's unit."""
        if self.person == "deg" and value is not None:
            return math.radians(float(value))
        return value

    @property
    def person_unit(self) -> str:
        """The unit a person types (``deg`` for a ``person="deg"`` knob, else the field's)."""
        return self.person or self.unit

    def range_text(self, person: bool = False) -> str:
        """``"at least 1"``, ``"between 0 and 5 m"``, ``"positive"``, ``"one of: a, b"`` (empty: unbounded)."""
        if self.choices:
            return "one of: " + ", ".join(self.choices)
        if self.kind is bool or self.kind is str:
            return ""
        conv = self.to_person if person else (lambda v: v)
        unit = f" {self.person_unit if person else self.unit}".rstrip()
        lo = None if self.lo is None else conv(self.lo)
        hi = None if self.hi is None else conv(self.hi)
        if lo is not None and hi is not None:
            if self.lo_open:
                return f"{'positive' if lo == 0 else f'above {lo:g}'}, at most {hi:g}{unit}"
            return f"between {lo:g} and {hi:g}{unit}"
        if lo is not None:
            if lo == 0:
                return "positive" if self.lo_open else "zero or positive"
            return f"above {lo:g}{unit}" if self.lo_open else f"at least {lo:g}{unit}"
        if hi is not None:
            return f"at most {hi:g}{unit}"
        return ""

    def help_text(self, person: bool = True) -> str:
        """The help with the range appended (as ``--help`` and the ROS descriptor show it)."""
        r = self.range_text(person)
        unit = self.person_unit if person else self.unit
        text = self.help if not unit or r else f"{self.help.rstrip('.')} ({unit})."
        return f"{text} [{r}]" if r else text


def knob(default: Any, help: str, **meta: Any) -> Any:  # noqa: A002  (the field's help, as typer calls it)
    """A dataclass field with a :class:`Knob` (``meta``: the Knob's fields; ``kind`` from the default)."""
    if "kind" not in meta:
        if default is None:
            raise TypeError("knob(None, ...) needs kind=")
        meta["kind"] = type(default)
    if default is None:
        meta["optional"] = True
    if isinstance(default, (list, dict, set)):
        raise TypeError("knob defaults must be immutable")
    return field(default=default, metadata={KNOB_KEY: Knob(help, **meta)})


def _knob_fields(cls: Any) -> list[Field[Any]]:
    return [f for f in fields(cls) if KNOB_KEY in f.metadata]


@functools.lru_cache(maxsize=64)
def _knob_items(cls: type) -> tuple[tuple[str, Knob], ...]:
    # a class's declarations do not change: read them once (options are built in every replan's hot path)
    return tuple((f.name, f.metadata[KNOB_KEY]) for f in _knob_fields(cls))


def knobs(cls: Any) -> dict[str, Knob]:
    """The knobs of an options dataclass (or instance), by field name, in declaration order."""
    return dict(_knob_items(cls if isinstance(cls, type) else type(cls)))


def knob_of(cls: Any, name: str) -> Knob:
    """The knob of field ``name`` (KeyError when the field has none)."""
    return knobs(cls)[name]


def default_of(cls: Any, name: str) -> Any:
    """The declared default of field ``name``: the one place it is written."""
    for f in fields(cls):
        if f.name == name:
            if f.default is not MISSING:
                return f.default
            if f.default_factory is not MISSING:
                return f.default_factory()
            raise KeyError(f"{cls.__name__}.{name} has no default")
    raise KeyError(f"{cls.__name__} has no field {name!r}")


def front_end_names(cls: Any, front_end: str) -> dict[str, str]:
    """``{front-end name: field name}`` of the knobs one front end offers (``cli``, ``ros``, ``serve``, ``spec``)."""
    out = {}
    for name, k in knobs(cls).items():
        fe = getattr(k, front_end)
        if fe is not None:
            out[fe] = name
    return out


def knob_problem(k: Knob, value: Any) -> str | None:
    """Why ``value`` is not a value of ``k`` (in the field's unit), or ``None``: type, finiteness, range, choices."""
    tv = type(value)
    if (tv is float and k.kind is float) or (tv is int and k.kind in (int, float) and abs(value) < 2**53):
        # the common case, fast (options are built in the executor's hot path): a finite number in range
        v = float(value)
        if math.isfinite(v) and not ((k.lo is not None and (v <= k.lo if k.lo_open else v < k.lo))
                                     or (k.hi is not None and v > k.hi)):
            return None
    if value is None:
        return None if k.optional else "must be given (not null)"
    if k.kind is bool:
        return None if isinstance(value, bool) else f"must be true or false, got {value!r}"
    if k.kind is str:
        if not isinstance(value, str):
            return f"must be text, got {value!r}"
        if k.choices and value not in k.choices:
            return f"must be one of {', '.join(k.choices)}, got {value!r}"
        return None
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return f"must be a number, got {value!r}"
    if k.kind is int and not isinstance(value, int) and not float(value).is_integer():
        return f"must be a whole number, got {value!r}"
    try:
        v = float(value)
    except OverflowError:
        return f"is out of range ({k.range_text() or 'finite'}), got a {len(str(value))}-digit number"
    if not math.isfinite(v):
        return f"must be a finite number, got {value!r}"
    bad = ((k.lo is not None and (v <= k.lo if k.lo_open else v < k.lo))
           or (k.hi is not None and v > k.hi))
    if bad:
        return f"must be {k.range_text()}, got {v:g}"
    return None


def coerce(k: Knob, value: Any) -> Any:
    """``value`` (checked: :func:`knob_problem`) as the knob's kind; ``ValueError`` with the reason otherwise."""
    why = knob_problem(k, value)
    if why:
        raise ValueError(why)
    if value is None or k.kind in (bool, str):
        return value
    return int(value) if k.kind is int else float(value)


def check_knobs(obj: Any, source: str | None = None) -> None:
    """Raise :class:`InputError` (naming ``source``, default the class) for the first field out of its knob's range."""
    cls: Any = type(obj)
    for name, k in _knob_items(cls):
        why = knob_problem(k, getattr(obj, name))
        if why:
            raise InputError(source or type(obj).__name__, f"{name} {why}")


def changes_from_mapping(cls: Any, mapping: Mapping[str, Any], front_end: str, source: str,
                         person: bool = False) -> dict[str, Any]:
    """The field changes a mapping asks for, by the ``front_end``'s names (``serve``, ``spec``, ``ros``).

    Keys this front end does not know are left to the caller (it knows what else it takes). Each value is
    checked against its knob (an :class:`InputError` naming ``source`` and the key) and converted from
    the person's unit when ``person``.
    """
    names = front_end_names(cls, front_end)
    out: dict[str, Any] = {}
    for key, value in mapping.items():
        name = names.get(str(key))
        if name is None:
            continue
        k = knob_of(cls, name)
        v = k.from_person(value) if person and isinstance(value, (int, float)) and not isinstance(value, bool) else value
        try:
            out[name] = coerce(k, v)
        except ValueError as exc:
            raise InputError(source, f"{key} {exc}") from None
    return out
