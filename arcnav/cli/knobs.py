"""The CLI's side of :mod:`arcnav.settings`: typer options and checked values from the knobs' one declaration.

``option(PlannerOptions, "weight")`` is the ``--weight`` option with the default, metavar and help declared
on the field; :func:`options_from_flags` builds the options dataclass from the flags' values, each checked
against its knob and named by its flag in the one-line error (exit 2)::

    weight: float = option(PlannerOptions, "weight")
    ...
    opts = options_from_flags(PlannerOptions, weight=weight, risk_k=risk)
"""
from __future__ import annotations

from typing import Any

import typer

from arcnav.errors import InputError
from arcnav.settings import default_of, knob_of, knob_problem

__all__ = ["option", "flag_of", "options_from_flags"]


def flag_of(cls: Any, name: str) -> str:
    """The flag a person types for field ``name`` (the positive one of a ``--a/--no-a`` pair)."""
    k = knob_of(cls, name)
    if k.cli is None:
        raise KeyError(f"{cls.__name__}.{name} has no CLI flag")
    return k.cli.split("/")[0]


def option(cls: Any, name: str, help: str | None = None) -> Any:  # noqa: A002  (typer's word)
    """The typer option of field ``name`` of ``cls``: its flag, default (in the unit a person types) and help."""
    k = knob_of(cls, name)
    if k.cli is None:
        raise KeyError(f"{cls.__name__}.{name} has no CLI flag")
    default = k.to_person(default_of(cls, name))
    text = help if help is not None else k.help_text(person=True)
    if k.kind is bool:
        return typer.Option(default, k.cli, help=text)
    return typer.Option(default, k.cli, metavar=k.metavar or k.kind.__name__.upper(), help=text)


def options_from_flags(cls: Any, base: Any = None, **values: Any) -> Any:
    """``cls`` (or ``base`` with these fields replaced) from flag values in the person's unit.

    Each value is checked against its knob first, so the error names the flag (``--weight: must be ...``).
    """
    from dataclasses import replace  # noqa: PLC0415

    fields: dict[str, Any] = {}
    for name, v in values.items():
        k = knob_of(cls, name)
        v = k.from_person(v)
        why = knob_problem(k, v)
        if why:
            raise InputError(flag_of(cls, name) if k.cli else name, why)
        fields[name] = v
    return replace(base, **fields) if base is not None else cls(**fields)
