"""Build a stage's output table from its input's columns and a few new ones, without copies.

``out = df.copy(deep=False); out[c] = values`` copies every assigned array (pandas'
copy-on-write: 3-4 ms per column of 1e6 float rows), and dropping a few rows with
``out.loc[keep]`` gathers every column through an index (48 ms for a 19-column table of 1e6
rows).  :func:`assemble` gives the same table (columns, order, dtypes, values, index,
``attrs``) from the input's columns as they are (shared copy-on-write, as a shallow copy
shares them) plus the new arrays, and drops rows by concatenating the kept row ranges
(a memory copy per column, no index).
"""

from __future__ import annotations

import numpy as np
import pandas as pd

__all__ = ["assemble", "kept_ranges"]


def kept_ranges(keep: np.ndarray) -> np.ndarray:
    """Row ranges ``[a, b)`` where ``keep`` is true, shape (k, 2).

    >>> kept_ranges(np.array([True, False, True, True])).tolist()
    [[0, 1], [2, 4]]
    """
    edges = np.flatnonzero(np.diff(np.concatenate(([False], keep, [False])).astype(np.int8)))
    return edges.reshape(-1, 2)


def _rows(values, ranges: np.ndarray):
    """The rows ``ranges`` of one column's values (ndarray or pandas extension array)."""
    if isinstance(values, pd.Series):
        dtype = values.dtype
        values = values.to_numpy() if isinstance(dtype, np.dtype) else values.array
    parts = [values[a:b] for a, b in ranges.tolist()]
    if isinstance(values, np.ndarray):
        return np.concatenate(parts) if parts else values[:0].copy()
    if not parts:
        return values[:0].copy()
    return type(values)._concat_same_type(parts)  # arrow strings: the slices' chunks, no copy


def assemble(df: pd.DataFrame, new: dict, *, last=(), keep=None) -> pd.DataFrame:
    """``df`` with the columns ``new`` set, as ``out = df.copy(deep=False); out[c] = v`` does.

    Parameters
    ----------
    df : DataFrame
        The input table (column labels unique); not modified.
    new : dict
        Label -> 1-D array of ``len(df)`` values (or a Series on ``df``'s index).  A label
        ``df`` has keeps its place, others are appended in the dict's order.  Contiguous
        arrays become the table's own (not copied): pass fresh arrays the caller does not
        write to afterwards; strided views (a column of a 2-D array) are copied once.
    last : sequence of labels
        Columns moved to the end, in this order.
    keep : ndarray of bool, optional
        Rows to keep; the result then has a fresh ``RangeIndex`` (as ``.loc[keep]
        .reset_index(drop=True)``).  Default: all rows, ``df``'s index.

    Returns
    -------
    DataFrame
        A new table; its unchanged columns share ``df``'s data copy-on-write.

    Examples
    --------
    >>> df = pd.DataFrame({"a": [1.0, 2.0, 3.0], "b": [4, 5, 6]})
    >>> assemble(df, {"a": np.zeros(3), "c": np.ones(3)}, last=["b"], keep=np.array([True, False, True]))
         a    c  b
    0  0.0  1.0  4
    1  0.0  1.0  6
    """
    items = dict(df.items())
    items.update(new)
    for c in last:
        items[c] = items.pop(c)
    if keep is None:
        index = df.index
        values = [np.ascontiguousarray(v) if isinstance(v, np.ndarray) else v for v in items.values()]
    else:
        ranges = kept_ranges(np.asarray(keep, dtype=bool))
        index = pd.RangeIndex(int((ranges[:, 1] - ranges[:, 0]).sum()))
        values = [_rows(v, ranges) for v in items.values()]
    out = pd.DataFrame(dict(enumerate(values)), index=index, copy=False)
    out.columns = list(items)
    return out.__finalize__(df)
