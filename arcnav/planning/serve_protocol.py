"""The line level of ``arcnav serve``: one request line (bytes) in, one response line out, never an exception.

:func:`~arcnav.planning.service.handle_request` answers a parsed request object. This module is what
stands between it and a hostile client: a line of any size and any bytes gets one JSON response line.

* **Bounded input.** A line longer than :attr:`ServeLimits.max_line_bytes` is answered with an error
  (the reader drops the rest of it, see :func:`read_line`); bytes that are not UTF-8, nesting deeper
  than :attr:`ServeLimits.max_depth`, integers of more than :attr:`ServeLimits.max_int_digits` digits,
  numbers that overflow to infinity and the non-JSON constants ``NaN``/``Infinity`` are errors too.
* **Strict JSON out.** Responses are written with ``allow_nan=False``; an ``id`` is echoed only when it
  is a JSON scalar a strict parser reads back (a string of at most :attr:`ServeLimits.max_id_chars`
  characters, a finite number, ``true``/``false`` or ``null``).
* **Never a dead service.** Anything the request handler raises (a bug, a ``MemoryError``, a
  ``RecursionError``) becomes an ``"status": "error"`` answer with the exception's type, and is logged
  with its traceback.

Everything here is pure (bytes in, str out); the IO (stdin, sockets, signals) is in
:mod:`arcnav.cli.serve_cmd`.
"""
from __future__ import annotations

import json
import logging
import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import IO, Any

from arcnav.errors import InputError

__all__ = ["ServeLimits", "OVERLONG", "read_line", "decode_request", "answer_line", "encode_response",
           "error_response"]

log = logging.getLogger(__name__)

#: What :func:`read_line` returns for a line longer than the limit (its bytes are dropped).
OVERLONG = b"\x00overlong\x00"


@dataclass(frozen=True)
class ServeLimits:
    """What one request line may be (``arcnav serve``'s defaults; docs/planner.md, "The planning service")."""

    max_line_bytes: int = 1 << 20       # 1 MiB: a request is a few hundred bytes
    max_depth: int = 16                 # a request object is 3 deep ({"goal_tolerance": {...}})
    max_int_digits: int = 30
    max_id_chars: int = 256

    def __post_init__(self) -> None:
        for name in ("max_line_bytes", "max_depth", "max_int_digits", "max_id_chars"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or v < 1:
                raise InputError(name, f"must be a positive integer, got {v!r}")


def _base(rid: Any = None) -> dict[str, Any]:
    from arcnav.planning.service import SERVE_FORMAT, SERVE_VERSION  # noqa: PLC0415

    return {"format": SERVE_FORMAT, "version": SERVE_VERSION, "id": rid}


def error_response(message: str, rid: Any = None) -> dict[str, Any]:
    """An ``"status": "error"`` response (one line of text, whitespace folded)."""
    out = _base(rid)
    out.update(status="error", error=" ".join(str(message).split()))
    return out


def read_line(stream: IO[bytes], max_bytes: int) -> bytes | None:
    """The next line of a binary stream (with its newline), :data:`OVERLONG`, or ``None`` at end of stream.

    Never holds more than ``max_bytes + 1`` bytes of one line: the rest of an overlong line is read and
    dropped in pieces up to its newline.
    """
    line = stream.readline(max_bytes + 1)
    if not line:
        return None
    if len(line) <= max_bytes or line.endswith(b"\n"):
        return line
    while True:   # drop the rest of the overlong line
        rest = stream.readline(max_bytes + 1)
        if not rest or rest.endswith(b"\n"):
            return OVERLONG


class _Reject(ValueError):
    """A number or constant the protocol does not take (raised from the JSON parser's hooks)."""


def _parse_int(limits: ServeLimits) -> Callable[[str], int]:
    def parse(text: str) -> int:
        if len(text.lstrip("-")) > limits.max_int_digits:
            raise _Reject(f"an integer of {len(text.lstrip('-'))} digits (at most {limits.max_int_digits})")
        return int(text)
    return parse


def _parse_float(text: str) -> float:
    v = float(text)
    if not math.isfinite(v):
        raise _Reject(f"number {text[:40]} is out of range (it overflows to infinity)")
    return v


def _parse_constant(text: str) -> Any:
    raise _Reject(f"{text} is not JSON (NaN and Infinity are not numbers in JSON)")


def _too_deep(obj: Any, depth: int) -> bool:
    if depth < 0:
        return True
    if isinstance(obj, dict):
        return any(_too_deep(v, depth - 1) for v in obj.values())
    if isinstance(obj, list):
        return any(_too_deep(v, depth - 1) for v in obj)
    return False


def decode_request(line: bytes, limits: ServeLimits = ServeLimits()) -> tuple[Any, str | None]:
    """``(request, None)`` for a line that is JSON within the limits, else ``(None, error text)``."""
    if line is OVERLONG or len(line) > limits.max_line_bytes + 1:
        return None, f"request: line longer than {limits.max_line_bytes} bytes (dropped)"
    try:
        text = line.decode("utf-8")
    except UnicodeDecodeError as exc:
        return None, f"request: not UTF-8 (byte {exc.start}: {exc.reason})"
    try:
        req = json.loads(text, parse_int=_parse_int(limits), parse_float=_parse_float,
                         parse_constant=_parse_constant)
    except json.JSONDecodeError as exc:
        return None, f"request: not JSON ({exc.msg} at column {exc.colno})"
    except _Reject as exc:
        return None, f"request: {exc}"
    except RecursionError:
        return None, f"request: nested deeper than {limits.max_depth} levels"
    except ValueError as exc:   # e.g. the interpreter's own integer-digits limit
        return None, f"request: {exc}"
    if _too_deep(req, limits.max_depth):
        return None, f"request: nested deeper than {limits.max_depth} levels"
    return req, None


def _echo_id(req: Any, limits: ServeLimits) -> tuple[Any, str | None]:
    """The ``id`` to echo, and an error when the request's ``id`` is not one a strict parser reads back."""
    if not isinstance(req, dict) or "id" not in req:
        return None, None
    rid = req["id"]
    if rid is None or isinstance(rid, bool | int):
        return rid, None
    if isinstance(rid, float) and math.isfinite(rid):
        return rid, None
    if isinstance(rid, str) and len(rid) <= limits.max_id_chars:
        return rid, None
    return None, f"id: must be a string of at most {limits.max_id_chars} characters, a number or null"


def encode_response(resp: dict[str, Any]) -> str:
    """One response line (strict JSON: a value JSON cannot carry makes it an error response instead)."""
    try:
        return json.dumps(resp, separators=(",", ":"), allow_nan=False) + "\n"
    except (ValueError, TypeError, RecursionError) as exc:
        log.error("response to request %r is not strict JSON: %s", resp.get("id"), exc)
        rid = resp.get("id")
        safe = rid if rid is None or isinstance(rid, str | int) else None
        return json.dumps(error_response(f"internal error: the response is not JSON ({exc})", safe),
                          separators=(",", ":")) + "\n"


def answer_line(line: bytes, answer: Callable[[Any], dict[str, Any]],
                limits: ServeLimits = ServeLimits()) -> str | None:
    """The response line to one request line, ``None`` for a blank line; never raises (module doc).

    ``answer`` is the request handler (:func:`~arcnav.planning.service.handle_request` bound to a planner).
    """
    if line is not OVERLONG and not line.strip():
        return None
    req, err = decode_request(line, limits)
    if err is not None:
        return encode_response(error_response(err))
    rid, id_err = _echo_id(req, limits)
    if id_err is not None:
        return encode_response(error_response(id_err))
    try:
        resp = answer(req)
    except MemoryError:
        log.error("request %r: out of memory", rid)
        return encode_response(error_response("out of memory answering this request", rid))
    except Exception as exc:   # a bug must not end the service: answer it, log it, go on
        log.exception("request %r: internal error", rid)
        return encode_response(error_response(f"internal error: {type(exc).__name__}: {exc}", rid))
    return encode_response(resp)
