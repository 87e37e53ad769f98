"""The columns a run's figures draw, as plain numpy arrays: drawn without pandas.

``driftproc run`` draws its figures in a forked worker (:mod:`driftproc._figworker`) that
imports matplotlib while the run computes.  Sent the velocity table as a DataFrame, a worker
forked before the run imported pandas must import it (0.35-0.5 s of one core) just to unpickle
the table, and on a small input that import is on the run's critical path.
:func:`figure_data` takes from the tables the few columns the two figures read, as numpy arrays
(views of the table's columns where their dtype allows: no copies), and the figure functions
accept the result as they accept a DataFrame.  A DataFrame given to them is converted at the
door by the same function, so both inputs draw the same pixels.

This module imports numpy only; pandas only in :func:`figure_data` when it is given a DataFrame
(whose caller has imported pandas already).
"""

from __future__ import annotations

import datetime as _dt
import re
import sys
from collections.abc import Mapping
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

__all__ = ["FigureData", "figure_data", "utc_ns"]

#: positions, in the two frames and before rejection (``*_raw``): what a marks table needs
POSITION_COLUMNS = ("x", "y", "easting", "northing", "x_raw", "y_raw", "easting_raw", "northing_raw")

#: columns the figures read as floats (m, m/s)
FLOAT_COLUMNS = (*POSITION_COLUMNS, "speed", "u", "v", "u_cross", "u_long")

#: columns the figures read as booleans
BOOL_COLUMNS = ("rejected", "surfing", "edge")

#: columns the figures read in their own dtype (``segment`` int, ``flag`` the QC bit mask)
RAW_COLUMNS = ("segment", "flag")


@dataclass(frozen=True, eq=False)
class FigureData:
    """The columns of a velocity table the run figures draw (numpy arrays, picklable).

    Read like a table: ``"x" in data``, ``data["x"]``, ``len(data)``.

    Attributes
    ----------
    columns : dict of str to ndarray
        One-dimensional arrays, one value per row: positions (m), ``speed``, ``u``, ``v``,
        ``u_cross``, ``u_long`` (m/s) as float64; ``rejected``, ``surfing``, ``edge`` as bool;
        ``segment`` and ``flag`` in the table's dtype; ``time`` as int64 ns since 1970 UTC
        (naive times are taken as UTC).  Only the columns the table has.
    codes : ndarray of int
        Each row's drifter, an index into ``names``.
    names : tuple of str
        The drifters in order of first appearance.
    surfing : dict of str to ndarray, optional
        Surfing samples at their positions before rejection (positions and ``surfing``), to
        mark on the trajectory instead of the table's own ``surfing`` rows.
    spikes : ndarray of bool or dict of str to ndarray, optional
        Rejected spike fixes: a mask over the rows, or their positions; None for the rows
        whose ``flag`` has the ``SPIKE`` bit.
    """

    columns: dict[str, np.ndarray]
    codes: np.ndarray
    names: tuple[str, ...]
    surfing: dict[str, np.ndarray] | None = None
    spikes: np.ndarray | dict[str, np.ndarray] | None = None

    def __len__(self) -> int:
        return int(self.codes.size)

    def __contains__(self, name: object) -> bool:
        return name in self.columns

    def __getitem__(self, name: str) -> np.ndarray:
        return self.columns[name]


def figure_data(velocity: Any, surfing: Any = None, spikes: Any = None) -> FigureData:
    """The columns of ``velocity`` (and its marks) the trajectory and time-series figures draw.

    Parameters
    ----------
    velocity : DataFrame or FigureData
        Velocity-stage table (``drifter``, ``time``, ``segment``, positions, ``speed``, ``u``,
        ``v``, ...); a :class:`FigureData` is returned as it is (with ``surfing``/``spikes``
        replaced when given).
    surfing : DataFrame or mapping of arrays, optional
        Surfing samples with positions before rejection (e.g. the gaps table's rows the surfing
        stage flags, with ``surfing`` true), marked on the trajectory.  Only its position
        columns and ``surfing`` are kept.
    spikes : array of bool, DataFrame or mapping of arrays, optional
        Rejected spike fixes: a mask over the rows of ``velocity``, or a table of them with
        positions (only those are kept).

    Returns
    -------
    FigureData

    Raises
    ------
    ValueError
        A ``spikes`` mask whose length is not the table's.

    Examples
    --------
    >>> import pandas as pd
    >>> df = pd.DataFrame({"drifter": ["D02", "D02", "D01"], "speed": [0.1, 0.2, 0.3],
    ...                    "time": pd.to_datetime([0, 1, 2], unit="s", utc=True)})
    >>> d = figure_data(df)
    >>> d.names, d.codes.tolist(), d["time"].tolist(), sorted(d.columns)
    (('D02', 'D01'), [0, 0, 1], [0, 1000000000, 2000000000], ['speed', 'time'])
    """
    if isinstance(velocity, FigureData):
        data = velocity
    else:
        data = _from_frame(velocity)
    changes: dict[str, Any] = {}
    if surfing is not None:
        changes["surfing"] = _marks(surfing, (*POSITION_COLUMNS, "surfing"))
    if spikes is not None:
        if _is_frame(spikes) or isinstance(spikes, Mapping):
            changes["spikes"] = _marks(spikes, POSITION_COLUMNS)
        else:
            mask = np.asarray(spikes, dtype=bool)
            if mask.shape != (len(data),):
                raise ValueError(f"spikes mask has {mask.size} values for a table of {len(data)} rows")
            changes["spikes"] = mask
    return replace(data, **changes) if changes else data


def _is_frame(x: Any) -> bool:
    """Whether ``x`` is a pandas DataFrame (never imports pandas: a DataFrame means it is loaded)."""
    pd = sys.modules.get("pandas")
    return pd is not None and isinstance(x, pd.DataFrame)


def _column(values: Any, name: str) -> np.ndarray:
    """One column as the figures read it (a view where the dtype is already that)."""
    if name in FLOAT_COLUMNS:
        return np.asarray(values, dtype=float)
    if name in BOOL_COLUMNS:
        return np.asarray(values, dtype=bool)
    return np.asarray(values)


def _marks(table: Any, names: tuple[str, ...]) -> dict[str, np.ndarray]:
    """The columns ``names`` a marks table has, as arrays."""
    if _is_frame(table):
        return {c: _frame_column(table, c) for c in names if c in table.columns}
    return {c: _column(table[c], c) for c in names if c in table}


def _frame_column(df: Any, name: str) -> np.ndarray:
    """A DataFrame's column as the figures read it (``to_numpy``: a view of a float64 or bool column)."""
    if name in FLOAT_COLUMNS:
        return df[name].to_numpy(dtype=float)
    if name in BOOL_COLUMNS:
        return df[name].to_numpy(dtype=bool)
    return df[name].to_numpy()


def _from_frame(df: Any) -> FigureData:
    import pandas as pd

    cols = {c: _frame_column(df, c) for c in (*FLOAT_COLUMNS, *BOOL_COLUMNS, *RAW_COLUMNS) if c in df.columns}
    if "time" in df.columns:  # ns UTC (naive times are taken as UTC); as_unit copies even when it is ns already
        t = pd.DatetimeIndex(df["time"])
        cols["time"] = (t if t.unit == "ns" else t.as_unit("ns")).asi8
    if len(df):
        codes, uniq = pd.factorize(df["drifter"])
        names = tuple(str(x) for x in uniq)
    else:
        codes, names = np.zeros(0, np.intp), ()
    return FigureData(columns=cols, codes=np.asarray(codes), names=names)


#: a UTC offset at the end of an ISO 8601 time: ``Z``, ``+08:00``, ``-0330``, ``+08``
_OFFSET = re.compile(r"\s*(?:Z|([+-])(\d{2}):?(\d{2})?)$", re.IGNORECASE)


def utc_ns(value: Any) -> int:
    """A time as nanoseconds since 1970 UTC; naive times are taken as UTC.

    What the deployment windows of ``summary.json`` hold (``2024-03-01T00:21:00+00:00``)
    is read without pandas: the offset is taken off and the rest parsed by ``numpy.datetime64``.

    Parameters
    ----------
    value : str, datetime, date, numpy.datetime64 or int
        An ISO 8601 date or date and time (``T`` or a space between them), with an optional
        UTC offset (``Z``, ``+hh:mm``, ``+hhmm``, ``+hh``); an int is nanoseconds already.

    Returns
    -------
    int

    Raises
    ------
    ValueError
        A value that is not a time.

    >>> utc_ns("1970-01-01T08:00:01+08:00"), utc_ns("1970-01-01 00:00:01"), utc_ns("1970-01-01T00:00:01Z")
    (1000000000, 1000000000, 1000000000)
    >>> utc_ns("1970-01-02") == 86_400 * 10**9 == utc_ns(np.datetime64("1970-01-02"))
    True
    """
    if isinstance(value, str):
        s = value.strip()
        i = max(s.rfind("T"), s.rfind("t"), s.find(" "))  # the clock starts after it
        m = _OFFSET.search(s, i + 1 if i >= 0 else max(len(s) - 1, 0))  # a date alone: only ``Z``
        off_s = 0
        if m:
            if m.group(1):
                off_s = (1 if m.group(1) == "+" else -1) * (int(m.group(2)) * 3600 + int(m.group(3) or 0) * 60)
            s = s[: m.start()].rstrip()
        try:
            t = np.datetime64(s, "ns")
        except ValueError:
            raise ValueError(f"not a time: {value!r}") from None
        return _ns(t, value) - off_s * 1_000_000_000
    if isinstance(value, _dt.datetime):
        if isinstance(getattr(value, "value", None), int):  # a pandas Timestamp: its ns, UTC
            return int(value.value)  # type: ignore[attr-defined]
        if value.tzinfo is not None:
            value = value.astimezone(_dt.UTC).replace(tzinfo=None)
        return _ns(np.datetime64(value, "ns"), value)
    if isinstance(value, np.datetime64):
        return _ns(value.astype("M8[ns]"), value)
    if isinstance(value, _dt.date):
        return _ns(np.datetime64(value.isoformat(), "ns"), value)
    if isinstance(value, (int, np.integer)) and not isinstance(value, bool):
        return int(value)
    raise ValueError(f"not a time: {value!r}")


def _ns(t: np.datetime64, value: Any) -> int:
    if np.isnat(t):
        raise ValueError(f"not a time: {value!r}")
    return int(t.astype(np.int64))
