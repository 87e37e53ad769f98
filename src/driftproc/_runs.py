"""Runs of true values in boolean arrays: numpy only (the pandas-free ingest and figure worker use it)."""

from __future__ import annotations

import numpy as np

__all__ = ["true_runs"]


def true_runs(mask) -> tuple[np.ndarray, np.ndarray]:
    """Start and (exclusive) end indices of the true runs of a boolean array.

    Found from the rows where the mask changes (no pass over a padded copy of it).

    >>> [a.tolist() for a in true_runs(np.array([0, 1, 1, 0, 1], bool))]
    [[1, 4], [3, 5]]
    """
    mask = np.asarray(mask, dtype=bool)
    if mask.size == 0:
        return np.empty(0, np.int64), np.empty(0, np.int64)
    edge = np.flatnonzero(mask[1:] != mask[:-1]) + 1
    up = mask[edge]
    a = edge[up]
    b = edge[~up]
    if mask[0]:
        a = np.r_[0, a]
    if mask[-1]:
        b = np.r_[b, mask.size]
    return a, b
