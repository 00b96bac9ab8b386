"""Pickling frozen values that hold read-only mappings (no arcnav imports: any module may use it).

Frozen dataclasses here wrap their mappings in :class:`types.MappingProxyType`, which pickle refuses
("cannot pickle 'mappingproxy' object"), so they could not cross a process pool or a Dask worker.
:class:`PicklableFrozen` pickles such a value as its constructor call with the mappings thawed to dicts;
unpickling runs the constructor (and its ``__post_init__``), which freezes them again.
"""
from __future__ import annotations

import dataclasses
from types import MappingProxyType
from typing import Any

__all__ = ["PicklableFrozen", "thaw"]


def thaw(obj: Any) -> Any:
    """``obj`` with every read-only mapping in it (nested in mappings, lists and tuples) a plain dict."""
    if isinstance(obj, MappingProxyType):
        return {k: thaw(v) for k, v in obj.items()}
    if isinstance(obj, dict):
        return {k: thaw(v) for k, v in obj.items()}
    if isinstance(obj, tuple) and not hasattr(obj, "_fields"):   # a NamedTuple keeps its type
        return tuple(thaw(v) for v in obj)
    if isinstance(obj, list):
        return [thaw(v) for v in obj]
    return obj


class PicklableFrozen:
    """Mixin for frozen dataclasses: pickle as ``cls(*init_fields)`` with their mappings thawed (module doc)."""

    def __reduce__(self) -> tuple[Any, tuple[Any, ...]]:
        fields = [f for f in dataclasses.fields(self) if f.init]  # type: ignore[arg-type]
        if any(f.kw_only for f in fields):
            raise TypeError(f"{type(self).__name__}: PicklableFrozen needs positional init fields")
        return type(self), tuple(thaw(getattr(self, f.name)) for f in fields)
