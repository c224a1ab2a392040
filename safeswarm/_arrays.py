"""Small array helpers shared across the package (no numerics of their own)."""

from __future__ import annotations

import numpy as np

__all__ = ["read_only_view"]


def read_only_view(array: np.ndarray | None) -> np.ndarray | None:
    """A view of ``array`` that refuses writes (None stays None); ``array`` stays writable.

    Used by properties that expose an object's internal state without copying it: the
    caller sees the current values and cannot change them by accident.
    """
    if array is None:
        return None
    view = array.view()
    view.setflags(write=False)
    return view
