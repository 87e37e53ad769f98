"""What every raw-log reader returns: a :class:`ReadResult`.

Readers (``io.nmea``, ``io.csvlog``, ``io.gpx``, ``io.ubx``) only decode: they
return one row per epoch with the *raw* columns below, plus counts of what they
skipped.  Everything common (time QC, fix QC, drifter ids, UTM, local frame) is
done once, in :mod:`driftproc.stages.ingest`.

Raw columns (:data:`RAW_COLUMNS`)
---------------------------------
time         datetime64[ns, UTC]; NaT when the record has no usable time
lat, lon     float64 degrees (NaN when absent)
alt          float64 m above MSL
fix_quality  int8, :class:`driftproc.schema.FixQuality` code (-1 unknown)
hdop         float32
n_sats       int16 (-1 unknown)
h_acc        float32 m (receiver horizontal accuracy)
sog          float32 m/s
cog          float32 degrees true
flag         uint32 QC bits the reader itself can tell (NO_FIX from RMC 'V',
             FIX_2D, NO_DATE, ...); ingest adds the rest
drifter      optional str column, only when the data name drifters themselves

Readers hand their result over as a DataFrame (``ReadResult.df``) or, without pandas, as
*columns* (``ReadResult.columns``): a dict of equal-length numpy arrays in which a time is
``datetime64[ns]`` (UTC, NaT where unknown) and a string column is a :class:`Codes`
(dictionary codes plus names).  Either is built from the other on first use, so the
NMEA reader and the ingest core never import pandas (0.5-0.65 s of start-up) while library
users and the other readers keep DataFrames.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:  # pandas is imported only where a DataFrame is asked for
    import pandas as pd

__all__ = ["RAW_COLUMNS", "ReadResult", "make_raw", "raw_columns", "Codes", "columns_to_frame",
           "frame_to_columns", "take_columns", "concat_columns", "NAT"]

RAW_COLUMNS = ["time", "lat", "lon", "alt", "fix_quality", "hdop", "n_sats", "h_acc", "sog", "cog", "flag"]

#: int64 value of NaT (numpy's and pandas')
NAT = np.iinfo(np.int64).min

_FILL = {
    "lat": (np.float64, np.nan),
    "lon": (np.float64, np.nan),
    "alt": (np.float64, np.nan),
    "fix_quality": (np.int8, -1),
    "hdop": (np.float32, np.nan),
    "n_sats": (np.int16, -1),
    "h_acc": (np.float32, np.nan),
    "sog": (np.float32, np.nan),
    "cog": (np.float32, np.nan),
    "flag": (np.uint32, 0),
}


@dataclass
class Codes:
    """A string column as dictionary codes: row i holds ``names[codes[i]]``.

    ``names`` are distinct; their order is the order of first use unless said otherwise.

    >>> c = Codes.constant(3, "D01")
    >>> c.values().tolist(), len(c)
    (['D01', 'D01', 'D01'], 3)
    """

    codes: np.ndarray
    names: list

    @classmethod
    def constant(cls, n: int, name: str) -> Codes:
        return cls(np.zeros(n, np.int32), [str(name)])

    def __len__(self) -> int:
        return int(self.codes.size)

    def values(self) -> np.ndarray:
        """The strings, one per row (object array)."""
        return np.asarray(self.names, dtype=object)[self.codes] if self.names else np.empty(0, object)

    def take(self, idx) -> Codes:
        return Codes(self.codes[idx], self.names)

    def arrow(self):
        """The strings as a pyarrow ``large_string`` array (a dictionary decoded in C).

        What pandas' ``"str"`` dtype holds: ``pd.array(c.arrow(), dtype="str")`` equals
        ``pd.array(c.values(), dtype="str")``, 10x faster on 1e6 rows (0.12 s -> 0.012 s).
        """
        import pyarrow as pa

        names = pa.array([str(x) for x in self.names], pa.large_string())
        if not self.codes.size:
            return names[:0]
        return pa.DictionaryArray.from_arrays(pa.array(self.codes.astype(np.int32, copy=False)),
                                              names).dictionary_decode()

    def sort_rank(self) -> np.ndarray:
        """Per row, the rank of its name in sorted order (codes of the sorted names)."""
        order = sorted(range(len(self.names)), key=lambda k: self.names[k])
        rank = np.empty(len(self.names), np.int64)
        rank[order] = np.arange(len(self.names))
        return rank[self.codes] if self.names else np.zeros(0, np.int64)

    def used(self) -> np.ndarray:
        """Indices of the names some row uses, ascending (``np.unique`` would import numpy.ma: 10-15 ms)."""
        return np.flatnonzero(np.bincount(self.codes, minlength=len(self.names)))

    def first_use(self) -> Codes:
        """The same strings, names renumbered in order of first appearance (``pd.factorize`` order)."""
        if not self.codes.size:
            return Codes(self.codes.astype(np.int32), [])
        n = self.codes.size
        first = np.full(len(self.names), n, np.int64)
        first[self.codes[::-1]] = np.arange(n - 1, -1, -1)  # repeated indices: the last write (smallest) stays
        u = self.used()
        u = u[np.argsort(first[u], kind="stable")]
        remap = np.full(len(self.names), -1, np.int32)
        remap[u] = np.arange(u.size, dtype=np.int32)
        return Codes(remap[self.codes], [self.names[k] for k in u])

    def mapped(self, f) -> Codes:
        """Names mapped by ``f`` (names that map to the same string are merged)."""
        new = [str(f(x)) for x in self.names]
        uniq = list(dict.fromkeys(new))
        pos = {x: i for i, x in enumerate(uniq)}
        remap = np.array([pos[x] for x in new], np.int32)
        return Codes(remap[self.codes] if remap.size else self.codes, uniq)


def raw_columns(n: int, *, time_ns: np.ndarray | None = None, **cols) -> dict[str, Any]:
    """Raw columns of ``n`` rows without pandas: given columns coerced, missing ones filled.

    The numpy twin of :func:`make_raw` (same column order and dtypes; ``time_ns`` int64 ns
    since 1970 with :data:`NAT` where unknown).

    >>> raw_columns(2, lat=[1.0, 2.0])["n_sats"].dtype
    dtype('int16')
    """
    out: dict[str, Any] = {}
    if time_ns is None:
        out["time"] = np.full(n, NAT, np.int64).view("datetime64[ns]")
    else:
        out["time"] = np.asarray(time_ns, np.int64).view("datetime64[ns]")
    for c, (dt, fill) in _FILL.items():
        v = cols.pop(c, None)
        if v is not None:
            a = np.asarray(v)
            if np.issubdtype(np.dtype(dt), np.integer) and a.dtype.kind == "f":
                a = np.where(np.isfinite(a), a, fill)
            out[c] = a.astype(dt, copy=False)
        else:
            out[c] = np.full(n, fill, dtype=dt)
    for c, v in cols.items():
        out[c] = v if isinstance(v, Codes) else np.asarray(v)
    return out


def columns_to_frame(cols: dict) -> pd.DataFrame:
    """A DataFrame of columns: ``datetime64[ns]`` -> ``datetime64[ns, UTC]``, :class:`Codes` -> ``str``.

    The numpy columns become the DataFrame's own, not copied (one block each: pandas' default
    stacks same-dtype columns into 2-D blocks, a copy of the whole table, 0.05-0.16 s and 100 MB
    at 1e6 epochs); the caller must not write to them afterwards.
    """
    import pandas as pd

    out = {}
    for c, v in cols.items():
        if isinstance(v, Codes):
            out[c] = pd.array(v.arrow(), dtype="str")
        elif isinstance(v, np.ndarray) and v.dtype == np.dtype("datetime64[ns]"):
            out[c] = pd.DatetimeIndex(v).tz_localize("UTC")
        elif isinstance(v, np.ndarray):
            out[c] = v
        else:  # a column a pandas reader made (kept as it was)
            out[c] = v.reset_index(drop=True) if isinstance(v, pd.Series) else v
    n = len(next(iter(cols.values()))) if cols else 0
    return pd.DataFrame(out, index=pd.RangeIndex(n), copy=False)


def frame_to_columns(df: pd.DataFrame) -> dict[str, Any]:
    """Columns of a DataFrame (readers that use pandas): times -> ``datetime64[ns]`` UTC (naive ones
    taken as UTC), numpy columns as they are, the others (strings, objects) kept as Series.
    """
    import pandas as pd

    out: dict[str, Any] = {}
    for c in df.columns:
        col = df[c]
        if isinstance(col.dtype, pd.DatetimeTZDtype):  # any zone and unit: UTC nanoseconds
            out[c] = col.dt.tz_convert("UTC").dt.as_unit("ns").array.asi8.view("datetime64[ns]")
        elif isinstance(col.dtype, np.dtype) and col.dtype.kind == "M":  # naive: taken as UTC
            out[c] = col.to_numpy().astype("datetime64[ns]")
        elif isinstance(col.dtype, np.dtype) and col.dtype.kind in "biuf":
            out[c] = col.to_numpy()
        else:
            out[c] = col.reset_index(drop=True)
    return out


def take_columns(cols: dict, idx) -> dict[str, Any]:
    """Rows ``idx`` (integer positions or a boolean mask) of every column."""
    idx = np.asarray(idx)
    pos = np.flatnonzero(idx) if idx.dtype == bool else idx
    out: dict[str, Any] = {}
    for c, v in cols.items():
        if isinstance(v, Codes):
            out[c] = v.take(pos)
        elif isinstance(v, np.ndarray):
            out[c] = v[pos]
        else:
            out[c] = v.iloc[pos].reset_index(drop=True)
    return out


def _kind(v) -> str:
    if isinstance(v, Codes):
        return "codes"
    if isinstance(v, np.ndarray):
        return v.dtype.str
    return "other"


def concat_columns(parts: list[dict]) -> dict[str, Any] | None:
    """Rows of several column sets one after the other, or None when they differ in columns or
    dtypes (the caller then concatenates DataFrames, as pandas fills and promotes).
    """
    first = parts[0]
    sig = [(c, _kind(v)) for c, v in first.items()]
    if any([(c, _kind(v)) for c, v in p.items()] != sig for p in parts[1:]) or any(k == "other" for _, k in sig):
        return None
    out: dict[str, Any] = {}
    for c, k in sig:
        if k != "codes":
            out[c] = np.concatenate([p[c] for p in parts])
            continue
        names: list = []
        pos: dict = {}
        codes = []
        for p in parts:
            v = p[c]
            remap = np.array([pos.setdefault(x, len(pos)) for x in v.names], np.int32)
            codes.append(remap[v.codes] if remap.size else v.codes.astype(np.int32))
        names = list(pos)
        out[c] = Codes(np.concatenate(codes).astype(np.int32), names)
    return out


class ReadResult:
    """Decoded records of one input file and what was skipped.

    Attributes
    ----------
    df : DataFrame
        One row per epoch, :data:`RAW_COLUMNS` (plus reader-specific extras); built from
        ``columns`` on first access when the reader gave columns, without copying them: its
        numeric columns share memory with ``columns`` (``df.copy()`` before editing in place).
    columns : dict
        The same rows as numpy columns (see the module docstring); built from ``df`` on
        first access when the reader gave a DataFrame.
    path : str
        The file read.
    format : str
        ``"nmea"``, ``"csv"``, ``"gpx"`` or ``"ubx"``.
    n_records : int
        Lines / sentences / messages / points seen.
    n_bad : int
        Records skipped as corrupt (bad checksum, unparsable, truncated).
    bad_reasons : dict
        ``n_bad`` broken down by reason.
    warnings : list of str
        Things a user should know (e.g. "no date in file").
    info : dict
        Reader-specific details (bytes, SHA-256, counts).
    """

    def __init__(self, df: pd.DataFrame | None = None, path: str = "", format: str = "", n_records: int = 0,
                 n_bad: int = 0, bad_reasons: dict | None = None, warnings: list | None = None,
                 info: dict | None = None, *, columns: dict | None = None):
        if df is None and columns is None:
            raise ValueError("ReadResult needs df or columns")
        self._df = df
        self._columns = columns
        self.path = path
        self.format = format
        self.n_records = n_records
        self.n_bad = n_bad
        self.bad_reasons = {} if bad_reasons is None else bad_reasons
        self.warnings = [] if warnings is None else warnings
        self.info = {} if info is None else info

    @property
    def df(self) -> pd.DataFrame:
        if self._df is None:
            self._df = columns_to_frame(self._columns or {})
        return self._df

    @df.setter
    def df(self, value: pd.DataFrame) -> None:
        self._df = value
        self._columns = None

    @property
    def columns(self) -> dict[str, Any]:
        if self._columns is None:
            self._columns = frame_to_columns(self._df)
        return self._columns

    @property
    def n_rows(self) -> int:
        """Number of decoded epochs."""
        if self._columns is not None:
            return len(self._columns["time"])
        return len(self.df)

    def __repr__(self) -> str:
        return (f"ReadResult(path={self.path!r}, format={self.format!r}, rows={self.n_rows}, "
                f"n_records={self.n_records}, n_bad={self.n_bad})")


def make_raw(n: int, **cols) -> pd.DataFrame:
    """A raw table of ``n`` rows: given columns coerced, missing ones filled.

    ``time`` may be datetime64 (naive = UTC, or tz-aware), int64 ns since the
    epoch, or absent (all NaT).

    >>> make_raw(2, lat=[1.0, 2.0]).dtypes["n_sats"]
    dtype('int16')
    """
    import pandas as pd

    out: dict[str, Any] = {}
    t = cols.pop("time", None)
    if t is None:
        out["time"] = pd.Series(pd.NaT, index=range(n), dtype="datetime64[ns, UTC]")
    else:
        tt = pd.Series(t)
        if pd.api.types.is_integer_dtype(tt.dtype):
            tt = pd.to_datetime(tt, unit="ns", utc=True)
        else:
            tt = pd.to_datetime(tt, utc=True, errors="coerce")
        try:
            tt = tt.astype("datetime64[ns, UTC]")
        except (OverflowError, pd.errors.OutOfBoundsDatetime):
            # times outside 1677-2262 (a corrupt year) cannot be nanosecond stamps: NaT
            lo, hi = pd.Timestamp.min.tz_localize("UTC"), pd.Timestamp.max.tz_localize("UTC")
            ok = tt.notna() & (tt > lo) & (tt < hi)
            tt = pd.Series(
                pd.to_datetime(tt.where(ok).astype(str).where(ok), utc=True, errors="coerce",
                               format="ISO8601")
            ).astype("datetime64[ns, UTC]")
        out["time"] = tt.reset_index(drop=True)
    for c, (dt, fill) in _FILL.items():
        if c in cols and cols[c] is not None:
            a = np.asarray(cols.pop(c))
            if np.issubdtype(np.dtype(dt), np.integer) and a.dtype.kind == "f":
                a = np.where(np.isfinite(a), a, fill)
            out[c] = a.astype(dt, copy=False)
        else:
            cols.pop(c, None)
            out[c] = np.full(n, fill, dtype=dt)
    for c, v in cols.items():  # extras (drifter, reader-specific)
        out[c] = np.asarray(v) if not isinstance(v, pd.Series) else v.reset_index(drop=True)
    return pd.DataFrame(out)
