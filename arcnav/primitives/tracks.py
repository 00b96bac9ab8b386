"""Overhead-camera marker tracks: CSV reading, validation and writing.

The tracks file has one row per camera frame and the columns (any order,
extra columns allowed)::

    trial, a3_deg, k1, t_s, head_x_m, head_y_m, tail_x_m, tail_y_m

``trial`` names a run and ``a3_deg``/``k1`` its turning-wave setting; a run is
the rows sharing ``(trial, a3_deg, k1, direction)``, so a lab that numbers its
trials 1..5 per amplitude needs no unique ids (such reused ids become
``"1@a3=10,k1=0,forward"``). ``t_s`` is the frame time in seconds (strictly
increasing within a run; any origin) and the four marker columns are metres in the
camera's world frame, empty (or ``nan``) where a marker was not seen.
Optional columns the reader understands: ``direction`` (``forward`` |
``backward``, default ``forward``). Any other column is kept per trial as
text (the synthetic generator writes ``source``). Lines starting with ``#``
and blank lines are ignored.

Malformed input raises :class:`arcnav.errors.InputError` naming the file and
the line. The header may have at most :data:`MAX_COLUMNS` columns (a tracks file has a
dozen; millions are a broken export or an attack, refused before any row is read).
Gaps, lost markers and outliers are *not* errors: they are
represented as NaN and handled by :mod:`arcnav.primitives.measure`.
"""
from __future__ import annotations

import csv
import io
import logging
import math
from collections import Counter
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from types import MappingProxyType
from typing import Any

import numpy as np
from numpy.typing import NDArray

from arcnav.arrays import readonly
from arcnav.errors import InputError
from arcnav.frozen import PicklableFrozen
from arcnav.primitives.control import FORWARD
from arcnav.primitives.library import DIRECTIONS
from arcnav.textio import atomic_write_text, read_text_file

__all__ = ["REQUIRED_COLUMNS", "MAX_COLUMNS", "Trial", "read_tracks", "parse_tracks", "write_tracks"]

log = logging.getLogger(__name__)

REQUIRED_COLUMNS = ("trial", "a3_deg", "k1", "t_s", "head_x_m", "head_y_m", "tail_x_m", "tail_y_m")
_MARKER_COLUMNS = REQUIRED_COLUMNS[4:]
_MISSING = {"", "nan", "na", "n/a", "null", "none", "-"}
#: Most columns a tracks header may have.
MAX_COLUMNS = 4096




@dataclass(frozen=True)
class Trial(PicklableFrozen):
    """One tracked run of the robot at one turning-wave setting.

    Attributes
    ----------
    trial_id : str
        The ``trial`` cell of its rows.
    a3_deg, k1 : float
        Turning-wave amplitude (degrees, signed: positive CCW) and spatial frequency.
    direction : str
        ``"forward"`` or ``"backward"``.
    t_s : ndarray, shape (N,)
        Frame times (s), strictly increasing.
    head_xy_m, tail_xy_m : ndarray, shape (N, 2)
        Marker positions (m, world frame); NaN where the marker was not seen.
    first_line : int
        Line number (1-based) of the trial's first row in its file (0 if not from a file).
    extra : mapping
        Other columns' values of the trial's first row (e.g. ``source``).
    """

    trial_id: str
    a3_deg: float
    k1: float
    direction: str
    t_s: NDArray[np.float64]
    head_xy_m: NDArray[np.float64]
    tail_xy_m: NDArray[np.float64]
    first_line: int = 0
    extra: Mapping[str, str] = field(default_factory=lambda: MappingProxyType({}))

    def __post_init__(self) -> None:
        t = np.asarray(self.t_s, dtype=float).reshape(-1)
        h = np.asarray(self.head_xy_m, dtype=float).reshape(-1, 2)
        tl = np.asarray(self.tail_xy_m, dtype=float).reshape(-1, 2)
        if not (len(t) == len(h) == len(tl)):
            raise ValueError(f"t_s, head_xy_m, tail_xy_m lengths differ: {len(t)}, {len(h)}, {len(tl)}")
        if self.direction not in DIRECTIONS:
            raise ValueError(f"direction must be one of {DIRECTIONS}, got {self.direction!r}")
        object.__setattr__(self, "t_s", readonly(t))
        object.__setattr__(self, "head_xy_m", readonly(h))
        object.__setattr__(self, "tail_xy_m", readonly(tl))
        object.__setattr__(self, "extra", MappingProxyType(dict(self.extra)))

    @property
    def n_frames(self) -> int:
        return int(len(self.t_s))

    @property
    def duration_s(self) -> float:
        return float(self.t_s[-1] - self.t_s[0]) if len(self.t_s) else 0.0

    @property
    def both_seen(self) -> NDArray[np.bool_]:
        """``(N,)`` frames where both markers were seen."""
        return np.all(np.isfinite(self.head_xy_m), axis=1) & np.all(np.isfinite(self.tail_xy_m), axis=1)


def _cell_float(src: str, line: int, col: str, text: str, allow_missing: bool) -> float:
    s = text.strip()
    if s.lower() in _MISSING:
        if allow_missing:
            return math.nan
        raise InputError(src, f"line {line}: column '{col}' is empty")
    try:
        v = float(s)
    except ValueError:
        raise InputError(src, f"line {line}: column '{col}' is not a number: {s!r}") from None
    if math.isnan(v) and allow_missing:
        return math.nan
    if not math.isfinite(v):
        raise InputError(src, f"line {line}: column '{col}' must be finite, got {s!r}")
    return v


def parse_tracks(text: str, source: str = "<tracks>") -> tuple[Trial, ...]:
    """Parse tracks CSV text into trials (in order of first appearance).

    Raises
    ------
    InputError
        Missing or duplicate required columns, a row with the wrong number of
        fields, a non-numeric or infinite cell, an empty ``trial``/``a3_deg``/
        ``k1``/``t_s``, an unknown ``direction``, times not strictly increasing
        within a run, or no data rows.
    """
    src = source
    lines = text.splitlines()
    # Locate the header: first line that is neither blank nor a comment.
    body_start = None
    for i, ln in enumerate(lines):
        s = ln.strip()
        if s and not s.startswith("#"):
            body_start = i
            break
    if body_start is None:
        raise InputError(src, "no header line (expected columns " + ", ".join(REQUIRED_COLUMNS) + ")")
    header_line = body_start + 1
    # Comma-separated; semicolon- or tab-separated files (spreadsheet exports) are accepted too.
    delim = max((",", ";", "\t"), key=lambda d: lines[body_start].count(d))
    try:
        header = next(csv.reader([lines[body_start]], delimiter=delim))
    except csv.Error as exc:
        raise InputError(src, f"line {header_line}: cannot parse the header: {exc}") from None
    if len(header) > MAX_COLUMNS:
        raise InputError(src, f"line {header_line}: the header has {len(header)} columns, more than {MAX_COLUMNS} "
                              "(a tracks file needs " + ", ".join(REQUIRED_COLUMNS) + " and a few more)")
    header = [h.strip().lstrip("\ufeff") for h in header]
    counts = Counter(h for h in header if h)
    dup = sorted(h for h, n in counts.items() if n > 1)
    if dup:
        raise InputError(src, f"line {header_line}: duplicate column(s) {', '.join(dup)}")
    missing = [c for c in REQUIRED_COLUMNS if c not in header]
    if missing:
        raise InputError(src, f"line {header_line}: missing column(s) {', '.join(missing)} "
                              f"(header has {', '.join(h for h in header if h) or 'nothing'})")
    idx = {h: i for i, h in enumerate(header)}
    has_dir = "direction" in idx
    extra_cols = [h for h in header if h and h not in REQUIRED_COLUMNS and h != "direction"]

    order: list[tuple[str, float, float, str]] = []
    rows: dict[tuple[str, float, float, str], dict[str, Any]] = {}
    n_partial = 0
    reader = csv.reader(io.StringIO("\n".join(lines[body_start + 1:])), delimiter=delim)
    try:
        for offset, row in enumerate(reader):
            line = header_line + 1 + offset
            if not row or (len(row) == 1 and not row[0].strip()):
                continue
            if row[0].lstrip().startswith("#"):
                continue
            if len(row) != len(header):
                raise InputError(src, f"line {line}: expected {len(header)} fields, got {len(row)}")
            tid = row[idx["trial"]].strip()
            if not tid:
                raise InputError(src, f"line {line}: column 'trial' is empty")
            a3 = _cell_float(src, line, "a3_deg", row[idx["a3_deg"]], False)
            k1 = _cell_float(src, line, "k1", row[idx["k1"]], False)
            t = _cell_float(src, line, "t_s", row[idx["t_s"]], False)
            m = [_cell_float(src, line, c, row[idx[c]], True) for c in _MARKER_COLUMNS]
            for a, b in ((0, 1), (2, 3)):
                if math.isnan(m[a]) != math.isnan(m[b]):
                    n_partial += 1
                    m[a] = m[b] = math.nan
            direction: str = FORWARD
            if has_dir:
                direction = row[idx["direction"]].strip().lower() or FORWARD
                if direction not in DIRECTIONS:
                    raise InputError(src, f"line {line}: column 'direction' must be forward or backward, got {direction!r}")
            setting = (tid, a3, k1, direction)
            rec = rows.get(setting)
            if rec is None:
                rec = rows[setting] = {"a3": a3, "k1": k1, "dir": direction, "t": [], "m": [], "line": line,
                                       "extra": {c: row[idx[c]].strip() for c in extra_cols}}
                order.append(setting)
            elif t <= rec["t"][-1]:
                raise InputError(src, f"line {line}: t_s must increase within trial {tid!r} "
                                      f"({rec['t'][-1]:g} -> {t:g})")
            rec["t"].append(t)
            rec["m"].append(m)
    except csv.Error as exc:
        raise InputError(src, f"malformed CSV: {exc}") from None
    if not order:
        raise InputError(src, "no data rows after the header")
    if n_partial:
        log.warning("%s: %d marker(s) had only one coordinate; treated as not seen", src, n_partial)
    n_settings: dict[str, int] = {}
    for key in order:
        n_settings[key[0]] = n_settings.get(key[0], 0) + 1
    out = []
    for key in order:
        rec = rows[key]
        tid = key[0]
        if n_settings[tid] > 1:  # the same id reused for several settings ("trial 1..5 per A3")
            tid = f"{tid}@a3={rec['a3']:g},k1={rec['k1']:g},{rec['dir']}"
        marks = np.array(rec["m"], dtype=float)
        out.append(Trial(trial_id=tid, a3_deg=rec["a3"], k1=rec["k1"], direction=rec["dir"],
                         t_s=np.array(rec["t"]), head_xy_m=marks[:, 0:2], tail_xy_m=marks[:, 2:4],
                         first_line=rec["line"], extra=rec["extra"]))
    return tuple(out)


def read_tracks(path: str | Path) -> tuple[Trial, ...]:
    """Read and validate a tracks CSV file; raise :class:`InputError` naming it."""
    p = Path(path)
    text = read_text_file(p, "tracks CSV file")
    return parse_tracks(text, source=str(p))


def _fmt(v: float) -> str:
    return "" if not math.isfinite(v) else f"{v:.6f}"


def write_tracks(trials: Iterable[Trial], path: str | Path, comments: Sequence[str] = (),
                 extra_columns: Sequence[str] = ()) -> None:
    """Write trials as a tracks CSV (required columns first, then ``direction`` and ``extra_columns``).

    Missing markers are written as empty cells. ``comments`` become leading ``#`` lines.
    """
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    buf = io.StringIO()
    for c in comments:
        for ln in str(c).splitlines():
            buf.write(f"# {ln}\n")
    w = csv.writer(buf, lineterminator="\n")
    cols = list(REQUIRED_COLUMNS) + ["direction"] + list(extra_columns)
    w.writerow(cols)
    for tr in trials:
        ext = [str(tr.extra.get(c, "")) for c in extra_columns]
        for j in range(tr.n_frames):
            h, tl = tr.head_xy_m[j], tr.tail_xy_m[j]
            w.writerow([tr.trial_id, f"{tr.a3_deg:g}", f"{tr.k1:g}", f"{tr.t_s[j]:.4f}",
                        _fmt(h[0]), _fmt(h[1]), _fmt(tl[0]), _fmt(tl[1]), tr.direction, *ext])
    atomic_write_text(p, buf.getvalue())
