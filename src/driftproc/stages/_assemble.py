"""Build a stage's output table from its input's columns and a few new ones, without copies.

``out = df.copy(deep=False); out[c] = values`` copies every assigned array (pandas'
copy-on-write: 3-4 ms per column of 1e6 float rows), and dropping a few rows with
``out.loc[keep]`` gathers every column through an index (48 ms for a 19-column table of 1e6
rows).  :func:`assemble` gives the same table (columns, order, dtypes, values, index,
``attrs``) from the input's columns as they are (shared copy-on-write, as a shallow copy
shares them) plus the new arrays, and drops rows by concatenating the kept row ranges
(a memory copy per column, no index).

New columns are carved from one allocation (:func:`driftproc._memory.empty_columns`): the pages of a fresh
allocation are mapped at their first write, and numpy asks the kernel for 2 MB pages only for
allocations of 4 MB or more (``madvise``), which one block for all the columns of a table gets
for nearly all its bytes.  Measured after ``malloc_trim`` (as ``driftproc run`` does between
stages), copying the rows of 17 columns of 1e6 rows: one array per column 9,178 page faults
and 77 ms, one block 492 and 25 ms.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from driftproc._memory import empty_columns
from driftproc._runs import true_runs
from driftproc.errors import SchemaError

__all__ = ["assemble", "empty_columns", "kept_ranges"]


def kept_ranges(keep: np.ndarray) -> np.ndarray:
    """Row ranges ``[a, b)`` where ``keep`` is true, shape (k, 2).

    >>> kept_ranges(np.array([True, False, True, True])).tolist()
    [[0, 1], [2, 4]]
    """
    a, b = true_runs(keep)
    return np.column_stack([a, b])


def _values(v):
    """A column's values: a numpy array, or the extension array behind a Series."""
    if isinstance(v, pd.Series):
        return v.to_numpy() if isinstance(v.dtype, np.dtype) else v.array
    return v


def assemble(df: pd.DataFrame, new: dict, *, last=(), keep=None) -> pd.DataFrame:
    """``df`` with the columns ``new`` set, as ``out = df.copy(deep=False); out[c] = v`` does.

    Parameters
    ----------
    df : DataFrame
        The input table; not modified.  Its column labels must be unique
        (:class:`~driftproc.errors.SchemaError` otherwise).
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
    if not df.columns.is_unique:
        dup = sorted({str(c) for c in df.columns[df.columns.duplicated()]})
        raise SchemaError(f"input table has duplicate column names ({', '.join(dup)}); give each column "
                          "its own name")
    items = dict(df.items())
    items.update(new)
    for c in last:
        items[c] = items.pop(c)
    values = list(items.values())
    if keep is None:
        index = df.index
        copy = [i for i, v in enumerate(values) if isinstance(v, np.ndarray) and not v.flags.c_contiguous]
        for i, target in zip(copy, empty_columns(len(df), [values[i].dtype for i in copy])):
            target[...] = values[i]
            values[i] = target
    else:
        ranges = kept_ranges(np.asarray(keep, dtype=bool)).tolist()
        m = sum(b - a for a, b in ranges)
        index = pd.RangeIndex(m)
        values = [_values(v) for v in values]
        arrays = [i for i, v in enumerate(values) if isinstance(v, np.ndarray)]
        extension = set(range(len(values))) - set(arrays)
        for i, target in zip(arrays, empty_columns(m, [values[i].dtype for i in arrays])):
            if m:
                np.concatenate([values[i][a:b] for a, b in ranges], out=target)
            values[i] = target
        for i in sorted(extension):  # extension arrays (arrow strings: the slices' chunks, no copy)
            v = values[i]
            values[i] = type(v)._concat_same_type([v[a:b] for a, b in ranges]) if m else v[:0].copy()
    # an object array stays object (pandas 3 would infer a string dtype from one given bare)
    values = [pd.Series(v, index=index, dtype=object, copy=False) if isinstance(v, np.ndarray) and v.dtype == object
              else v for v in values]
    out = pd.DataFrame(dict(enumerate(values)), index=index, copy=False)
    out.columns = pd.Index(list(items), name=df.columns.name)
    return out.__finalize__(df)
