"""Array helpers shared by every package (no arcnav imports: any module may use them)."""
from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import DTypeLike, NDArray

__all__ = ["readonly"]


def readonly(a: Any, dtype: DTypeLike | None = float) -> NDArray[Any]:
    """A read-only copy of ``a`` as an array of ``dtype`` (``None``: keep ``a``'s dtype).

    For frozen values that hold arrays: the copy cannot alias the caller's
    array, and writing to it raises ``ValueError``.
    """
    out = np.array(a, dtype=dtype, copy=True)
    out.setflags(write=False)
    return out
