"""Sorted distinct values by a sort, for the tick's hot paths.

numpy 2.3+'s plain ``np.unique(a)`` (no ``return_*`` argument) takes a hash-table
path that is 4-10x slower than sorting at the sizes a tick has (tens to thousands of
rows: 48 against 14 us at 1,000, 385 against 49 us at 5,000 on numpy 2.4); with
``return_inverse`` it still sorts, and is left as it is.
"""

from __future__ import annotations

import numpy as np


def distinct(values: np.ndarray) -> np.ndarray:
    """``np.unique(values)``: the sorted distinct values of ``values`` (flattened), in
    its dtype, by one sort (for integer arrays; NaNs are not merged as np.unique does)."""
    out = np.sort(values, axis=None)
    if out.size < 2:
        return out
    keep = np.empty(out.size, bool)
    keep[0] = True
    np.not_equal(out[1:], out[:-1], out=keep[1:])
    return out[keep]
