"""Row gathers and scatters on (N, E) columnar pools, at numpy's fast paths."""

from __future__ import annotations

import numpy as np


def put_rows(pool: np.ndarray, rows: np.ndarray, values: np.ndarray) -> None:
    """``pool[rows] = values``, as one (N,) scatter of E-value records where it can be.

    Parameters
    ----------
    pool : ndarray, shape (N, E)
    rows : ndarray of int, shape (k,)
        Distinct rows (with repeats, which of the values lands is unspecified).
    values : ndarray, shape (k, E)

    Row fancy-assignment on a 2-D array goes element by element; a view of each row
    as one void record makes it a 1-D scatter (several times faster), and ``np.put``
    of the records skips the indexing machinery (a third faster again). Gathers need
    no helper: ``pool.take(rows, axis=0)`` is already the fast one.
    """
    if (
        pool.ndim == 2
        and pool.shape[1]
        and pool.flags.c_contiguous
        and values.flags.c_contiguous
        and pool.dtype == values.dtype
    ):
        row = np.dtype((np.void, pool.dtype.itemsize * pool.shape[1]))
        np.put(pool.view(row).reshape(-1), rows, values.view(row).reshape(-1))
    else:
        pool[rows] = values
