"""Facial regions of the iBUG 68-point layout (0-based), one motion graph each."""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from sim.errors import InputError

#: The paper's five regions (sec. 4): name -> landmark indices.
DEFAULT_REGIONS: dict[str, tuple[int, ...]] = {
    "eyebrows": tuple(range(17, 27)),
    "eyes": tuple(range(36, 48)),
    "nose": tuple(range(27, 36)),
    "mouth": tuple(range(48, 68)),
    "jaw": tuple(range(0, 17)),  # cheeks + jaw line
}


def check_regions(
    regions: Mapping[str, tuple[int, ...] | list[int]], n_landmarks: int = 68
) -> dict[str, np.ndarray]:
    """Validate a region table and return name -> sorted int index array.

    Regions must be non-empty, within ``range(n_landmarks)``, free of duplicates and
    pairwise disjoint; together they need not cover every landmark.
    """
    out: dict[str, np.ndarray] = {}
    seen: dict[int, str] = {}
    if not regions:
        raise InputError("at least one region is needed", param="regions")
    for name, idx in regions.items():
        arr = np.asarray(list(idx), dtype=np.int64)
        if arr.size == 0:
            raise InputError(f"region {name!r} has no landmarks", param="regions")
        if arr.min() < 0 or arr.max() >= n_landmarks:
            raise InputError(
                f"region {name!r}: landmark indices must lie in 0..{n_landmarks - 1}, "
                f"got {int(arr.min())}..{int(arr.max())}",
                param="regions",
            )
        for i in arr.tolist():
            if i in seen:
                raise InputError(
                    f"landmark {i} is in both region {seen[i]!r} and {name!r}", param="regions"
                )
            seen[i] = name
        out[name] = np.sort(arr)
    return out
