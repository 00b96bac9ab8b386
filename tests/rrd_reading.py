"""Reading Rerun recordings back in tests: the recording's chunks and its blueprint (``rerun.chunk.RrdReader``)."""
from __future__ import annotations

from collections import defaultdict
from pathlib import Path
from typing import Any

from rerun.chunk import RrdReader


class Recording:
    """The recording store of an .rrd file, as chunks grouped by entity."""

    def __init__(self, path: str | Path) -> None:
        reader = RrdReader(path)
        self.recordings = reader.recordings()
        self.blueprints = reader.blueprints()
        self.chunks = reader.stream().to_chunks()
        self.summary = reader.stream().collect().summary()
        self.blueprint = Blueprint(reader)

    @property
    def application_id(self) -> str:
        return self.recordings[0].application_id

    @property
    def entities(self) -> set[str]:
        return {str(c.entity_path) for c in self.chunks if not str(c.entity_path).startswith("/__")}

    def of(self, entity: str, static: bool | None = None):
        return [c for c in self.chunks if str(c.entity_path) == entity
                and (static is None or c.is_static == static)]

    def column(self, entity: str, name: str, static: bool | None = None, timeline: str | None = None) -> list:
        """All rows of one column (component or timeline) of ``entity``, in time order of its chunks.

        With ``timeline``, only the temporal chunks on that timeline.
        """
        rows = []
        for c in self.of(entity, static):
            if timeline is not None and timeline not in c.timeline_names:
                continue
            rb = c.to_record_batch()
            if name in rb.schema.names:
                rows.extend(rb.column(name).to_pylist())
        return rows

    def rows_on(self, entity: str, timeline: str) -> int:
        return sum(c.num_rows for c in self.of(entity) if timeline in c.timeline_names)

    def timed(self, entity: str, name: str, timeline: str) -> list[tuple[Any, Any]]:
        """``(time, value)`` of every row of ``entity`` on ``timeline`` with component ``name``, sorted by time."""
        out = []
        for c in self.of(entity, static=False):
            if timeline not in c.timeline_names:
                continue
            rb = c.to_record_batch()
            if name not in rb.schema.names:
                continue
            out.extend(zip(rb.column(timeline).to_pylist(), rb.column(name).to_pylist(), strict=True))
        out.sort(key=lambda tv: tv[0])
        return [(t, v) for t, v in out if v is not None]

    def latest(self, entity: str, name: str, timeline: str) -> Any:
        """The last value of ``name`` on ``timeline`` (what the viewer shows at the end)."""
        rows = self.timed(entity, name, timeline)
        return rows[-1][1] if rows else None


def _union_kinds(u: Any) -> list[str]:
    names = {code: u.type.field(i).name for i, code in enumerate(u.type.type_codes)}
    return [names[t] for t in u.type_codes.to_pylist()]


def _time_ranges(col: Any) -> dict[str, tuple[str, str]]:
    """``{timeline: (start kind, end kind)}`` of the last row of a ``VisibleTimeRanges:ranges`` column."""
    col = col.combine_chunks() if hasattr(col, "combine_chunks") else col
    items = col[len(col) - 1].values
    rng = items.field("range")
    return dict(zip(items.field("timeline").to_pylist(),
                    zip(_union_kinds(rng.field("start")), _union_kinds(rng.field("end")), strict=True), strict=True))


class Blueprint:
    """The blueprint store of an .rrd file: ``entity -> {component column: last value}``."""

    def __init__(self, reader: RrdReader) -> None:
        self.application_ids = [b.application_id for b in reader.blueprints()]
        self.parts: dict[str, dict[str, Any]] = defaultdict(dict)
        #: view path -> {timeline: (start kind, end kind)} of its VisibleTimeRanges ("Infinite", ...)
        self.time_ranges: dict[str, dict[str, tuple[str, str]]] = {}
        for b in reader.blueprints():
            for c in reader.stream(store=b).to_chunks():
                rb = c.to_record_batch()
                if "VisibleTimeRanges:ranges" in rb.schema.names:
                    self.time_ranges[str(c.entity_path).rsplit("/", 1)[0]] = _time_ranges(rb.column("VisibleTimeRanges:ranges"))
                for name in rb.schema.names:
                    if ":" in name:
                        vals = [v for v in rb.column(name).to_pylist() if v is not None]
                        if vals:
                            self.parts[str(c.entity_path)][name] = vals[-1]

    def views(self, class_identifier: str | None = None) -> list[dict[str, Any]]:
        """Every view: ``{"path", "class", "name", "origin", "contents"}`` (contents: the query strings)."""
        out = []
        for path, comps in self.parts.items():
            if "ViewBlueprint:class_identifier" not in comps:
                continue
            cls = comps["ViewBlueprint:class_identifier"][0]
            if class_identifier is not None and cls != class_identifier:
                continue
            contents = self.parts.get(f"{path}/ViewContents", {}).get("ViewContents:query", [])
            out.append({"path": path, "class": cls, "name": (comps.get("ViewBlueprint:display_name") or [None])[0],
                        "origin": comps["ViewBlueprint:space_origin"][0], "contents": list(contents)})
        return out

    def component(self, entity: str, name: str) -> Any:
        v = self.parts.get(entity, {}).get(name)
        return v[0] if isinstance(v, list) and len(v) == 1 else v
