"""Regular time grid, short-gap filling and segmentation (paper section 2).

Each drifter is put on a regular grid at its own sampling interval ``dt``
(detected: the median interval between its usable fixes, 1 s for 1 Hz).  A gap
is a run of grid slots with no usable fix; QC-rejected fixes (``rejected``
true) count as missing.  The paper's drifters lose the GPS signal when a
breaking wave submerges them; "data gaps are rarely more than 10 s" and "the
required length of the filtering interval is usually 20 s or more, so errors
due to the interpolation are minimal" (section 2).  Hence:

* a gap of at most ``max_gap_s`` seconds of missing samples (default 10 s) is
  filled by interpolation between the fixes either side (linear, or
  shape-preserving cubic, PCHIP) and its samples are flagged ``interpolated``;
* a longer gap is *not* filled at all (not even partly, unlike pandas
  ``interpolate(limit=...)``): it ends one ``segment`` and starts the next.

The gap length is counted in missing samples times ``dt``: at 1 Hz, fixes at
t = 0 s and t = 11 s enclose a 10 s gap (10 missing samples), which is filled;
fixes at 0 s and 12 s enclose an 11 s gap, which splits the track.

Real fixes are never changed: their time, position and every other column are
copied as they are.  A fix whose time is off the grid (receiver jitter) keeps its
own time; if two usable fixes fall into the same grid slot the one nearer the
slot's time is kept and the other is dropped and counted.

This module also holds the helpers every later stage uses to validate its input
and to walk a table segment by segment (:func:`segment_bounds`).
"""

from __future__ import annotations

import datetime
import logging
from dataclasses import dataclass
from typing import Any

import numpy as np
import pandas as pd

from driftproc.errors import SchemaError

__all__ = [
    "fill_gaps",
    "detect_interval_s",
    "split_runs",
    "interpolate_slots",
    "segment_bounds",
    "validate_track",
    "POSITION_COLUMNS",
    "position_columns",
]

log = logging.getLogger(__name__)

#: columns holding positions; all of them that are present are interpolated and filtered
POSITION_COLUMNS = ("easting", "northing", "x", "y", "lat", "lon")

_NS = 1_000_000_000
_UTC_NS = pd.DatetimeTZDtype("ns", "UTC")


# ----------------------------------------------------------------------------- kernels
def detect_interval_s(t_s) -> float:
    """Sampling interval of a series of epoch times, s.

    The most frequent positive difference, rounded to 1 ms (receivers log at
    whole or decimal fractions of a second; gaps make some differences longer,
    so the mode, not the mean or median, is the logging interval).

    Parameters
    ----------
    t_s : array_like
        Increasing times, s.

    Returns
    -------
    float
        Interval, s.

    Raises
    ------
    ValueError
        Fewer than two distinct times.

    >>> detect_interval_s([0.0, 1.0, 2.0, 5.0, 6.0, 20.0])
    1.0
    >>> detect_interval_s([0.0, 0.2, 0.4, 0.6])
    0.2
    """
    return _interval_of_diffs(np.diff(np.asarray(t_s, dtype=float)))


def _interval_of_diffs(d: np.ndarray, *, scratch: bool = True) -> float:
    """:func:`detect_interval_s` from the time differences ``d``, s (``scratch``: ``d`` may be overwritten)."""
    if d.size:
        # the common cases, no sort: a regular series, or one whose differences mostly equal
        # one value (a 1 Hz log with gaps), which is then the most frequent whole millisecond
        for d0 in (d[0], d[d.size // 2]):
            if not d0 > 0:
                continue
            same = np.count_nonzero(d == d0)
            if same == d.size:
                dt = round(float(d0), 3)
                if dt > 0:
                    return dt
            ms0 = float(np.rint(d0 * 1000.0))
            if 2 * same > d.size and 0 < ms0 < 60_000:
                return ms0 / 1000.0
    positive = d > 0
    if not positive.all():
        d = d[positive]
        scratch = True
    if d.size == 0:
        raise ValueError("cannot detect a sampling interval from fewer than two distinct times")
    ms = np.multiply(d, 1000.0, out=d if scratch else None)
    np.rint(ms, out=ms)  # whole ms, still float
    if ms.min() < 60_000:  # logging intervals are below a minute: a histogram, no sort
        # the longer ones all in the bin 60000, which argmax does not look at
        np.minimum(ms, 60_000, out=ms)
        dt = float(np.argmax(np.bincount(ms.astype(np.int64))[:60_000])) / 1000.0
    else:
        vals, counts = np.unique(ms.astype(np.int64), return_counts=True)
        dt = float(vals[np.argmax(counts)]) / 1000.0
    if dt <= 0:
        raise ValueError("sampling interval below 1 ms is not supported")
    return dt


def split_runs(k, *, max_missing: int):
    """Segments of increasing integer grid slots, split where more than ``max_missing`` are missing.

    Parameters
    ----------
    k : array_like of int
        Strictly increasing grid-slot numbers of the usable samples.
    max_missing : int
        Longest run of missing slots that is bridged (filled later).

    Returns
    -------
    starts, ends : ndarray of int
        First and last slot of each segment (inclusive).

    Examples
    --------
    Slots 0-2, a 2-slot hole (bridged with max_missing=2), then a 3-slot hole (split):

    >>> s, e = split_runs([0, 1, 2, 5, 6, 10], max_missing=2)
    >>> s.tolist(), e.tolist()
    ([0, 10], [6, 10])
    """
    k = np.asarray(k, dtype=np.int64)
    if k.size == 0:
        return np.empty(0, np.int64), np.empty(0, np.int64)
    if np.any(np.diff(k) <= 0):
        raise ValueError("grid slots must be strictly increasing")
    missing = np.diff(k) - 1
    brk = np.flatnonzero(missing > max_missing)
    starts = np.concatenate([k[:1], k[brk + 1]])
    ends = np.concatenate([k[brk], k[-1:]])
    return starts, ends


def interpolate_slots(k_known, values, k_out, *, method: str = "linear", starts=None, ends=None):
    """Interpolate values known at grid slots onto other slots, within segments only.

    Parameters
    ----------
    k_known : array_like of int
        Strictly increasing slots with known values.
    values : array_like, shape (n,) or (n, m)
        Values at ``k_known`` (finite).
    k_out : array_like of int
        Slots to evaluate; each must lie inside one segment ``[starts[i], ends[i]]``.
    method : {"linear", "pchip"}
        Linear, or shape-preserving piecewise cubic (Fritsch-Carlson PCHIP,
        ``scipy.interpolate.PchipInterpolator``), fitted per segment so that no
        fix beyond a long gap influences the slopes.
    starts, ends : array_like of int, optional
        Segment bounds (from :func:`split_runs`); needed for ``"pchip"``.

    Returns
    -------
    ndarray
        Values at ``k_out``; at known slots they equal the known values exactly.

    >>> interpolate_slots([0, 2], [0.0, 4.0], [0, 1, 2]).tolist()
    [0.0, 2.0, 4.0]
    """
    k_known = np.asarray(k_known, dtype=np.int64)
    k_out = np.asarray(k_out, dtype=np.int64)
    vals = np.asarray(values, dtype=float)
    one_d = vals.ndim == 1
    if one_d:
        vals = vals[:, None]
    out = np.empty((k_out.size, vals.shape[1]))
    if method == "linear":
        # within a segment every output slot lies between two known slots of the
        # same segment, so one np.interp over the whole drifter never bridges a gap
        for j in range(vals.shape[1]):
            out[:, j] = np.interp(k_out, k_known, vals[:, j])
    elif method == "pchip":
        from scipy.interpolate import PchipInterpolator

        if starts is None or ends is None:
            starts, ends = split_runs(k_known, max_missing=np.iinfo(np.int64).max // 4)
        starts = np.asarray(starts)
        ends = np.asarray(ends)
        a = np.searchsorted(k_known, starts, side="left")
        b = np.searchsorted(k_known, ends, side="right")
        oa = np.searchsorted(k_out, starts, side="left")
        ob = np.searchsorted(k_out, ends, side="right")
        for i in range(starts.size):  # one fit per segment, not per sample
            kk = k_known[a[i] : b[i]]
            ko = k_out[oa[i] : ob[i]]
            if kk.size == 1:
                out[oa[i] : ob[i]] = vals[a[i]]
            else:
                out[oa[i] : ob[i]] = PchipInterpolator(kk, vals[a[i] : b[i]], axis=0)(ko)
        # known slots exactly equal their values (no round-off from the cubic)
        pos = np.searchsorted(k_known, k_out)
        pos = np.minimum(pos, k_known.size - 1)
        hit = k_known[pos] == k_out
        out[hit] = vals[pos[hit]]
    else:
        raise ValueError(f"method must be 'linear' or 'pchip', got {method!r}")
    return out[:, 0] if one_d else out


# ----------------------------------------------------------------------------- validation
def _time_ns(df: pd.DataFrame) -> np.ndarray:
    t = df["time"]
    if not pd.api.types.is_datetime64_any_dtype(t.dtype):
        raise SchemaError(f"column 'time' must be a datetime (UTC), got dtype {t.dtype}")
    if t.dt.unit != "ns":
        t = t.dt.as_unit("ns")
    return np.asarray(t.array.asi8)  # ns since 1970 UTC, also for tz-aware times


def _block_starts(ids: pd.Series) -> np.ndarray:
    """First row of each block of equal consecutive ids (0 for the first row)."""
    n = len(ids)
    if n == 0:
        return np.empty(0, np.int64)
    arr = _arrow(ids)
    if arr is not None:  # strings: compared in arrow, without the shifted copy pandas makes
        import pyarrow.compute as pc

        change = np.empty(n, bool)
        change[1:] = pc.fill_null(pc.not_equal(arr.slice(1), arr.slice(0, n - 1)), True).to_numpy()
    else:
        change = np.array(ids.ne(ids.shift()), dtype=bool)  # a writable copy
    change[0] = True
    return np.flatnonzero(change)


def _arrow(col: pd.Series):
    """The pyarrow data of a column pandas holds in arrow (strings), else None."""
    arr = col.array
    return arr.__arrow_array__() if isinstance(arr, pd.arrays.ArrowExtensionArray) else None


def _has_na(col: pd.Series) -> bool:
    arr = _arrow(col)
    return arr.null_count > 0 if arr is not None else bool(col.isna().any())


def _codes_of_blocks(starts: np.ndarray, n: int) -> np.ndarray:
    return np.repeat(np.arange(starts.size, dtype=np.int64), np.diff(np.append(starts, n)))


def _where(df: pd.DataFrame, i: int) -> str:
    return f"drifter {df['drifter'].iloc[i]!s} at {df['time'].iloc[i]}"


def _has_data(v: np.ndarray, use) -> bool:
    """Whether ``v`` holds a non-NaN value in a row ``use``d (all rows when ``use`` is None)."""
    if use is None:
        return bool(v.size) and not np.all(np.isnan(v))
    head = use[:64]  # the usual case: a value in one of the first used rows, no pass over 1e6 rows
    if head.any() and not np.all(np.isnan(v[:64][head])):
        return True
    return bool(np.any(~np.isnan(v) & use))


def position_columns(df: pd.DataFrame, use=None) -> list[str]:
    """The position columns of ``df`` that carry data.

    ``easting`` and ``northing`` always; ``x``, ``y`` (local frame), ``lat`` and
    ``lon`` when present and not entirely NaN over the rows ``use``d (an all-NaN
    ``x``/``y`` means no local frame was configured).
    """
    out = []
    for c in POSITION_COLUMNS:
        if c not in df.columns:
            continue
        if c in ("easting", "northing") or _has_data(df[c].to_numpy(dtype=float), use):
            out.append(c)
    return out


@dataclass(frozen=True)
class _Track:
    """What :func:`_validated` learnt about a table: its drifter blocks, times and positions."""

    starts: np.ndarray  # first row of each drifter
    stops: np.ndarray  # one past its last row
    names: list  # each drifter's id, in order of appearance
    t_ns: np.ndarray  # times, ns since 1970 UTC
    pos_cols: list  # position_columns(df, use)

    @property
    def codes(self) -> np.ndarray:
        return _codes_of_blocks(self.starts, int(self.t_ns.size))


def validate_track(df: pd.DataFrame, *, needs=("drifter", "time", "easting", "northing"), use=None, what="input"):
    """Check a track table before a stage touches it.

    Parameters
    ----------
    df : DataFrame
        The table.
    needs : sequence of str
        Columns that must be present.
    use : ndarray of bool, optional
        Rows the stage will use (others may hold NaN positions or repeated
        times: rejected fixes, samples outside any segment).  Default: all rows
        with ``rejected`` false, or all rows.
    what : str
        Name of the table in messages.

    Returns
    -------
    drifter_codes : ndarray of int
        Integer code of each row's drifter.
    t_ns : ndarray of int64
        Times, ns since 1970 UTC.

    Raises
    ------
    SchemaError
        Missing columns; missing drifter ids or times; NaN or infinite
        positions in used rows; times of used rows not strictly increasing
        within a drifter (unsorted or duplicated); drifters not in contiguous
        blocks.  The message names the first offending drifter and time.
    """
    tr = _validated(df, needs=needs, use=use, what=what)
    return tr.codes, tr.t_ns


def _validated(df: pd.DataFrame, *, needs=("drifter", "time", "easting", "northing"), use=None,
               what="input") -> _Track:
    """:func:`validate_track`, returning the drifter blocks instead of a code per row."""
    if not isinstance(df, pd.DataFrame):
        raise SchemaError(f"{what}: expected a pandas DataFrame, got {type(df).__name__}")
    missing = [c for c in needs if c not in df.columns]
    if missing:
        raise SchemaError(f"{what}: missing column(s) {', '.join(missing)}; has {', '.join(map(str, df.columns))}")
    n = len(df)
    if use is None:
        use = ~df["rejected"].to_numpy(dtype=bool) if "rejected" in df.columns else np.ones(n, bool)
    ids = df["drifter"]
    if _has_na(ids):
        raise SchemaError(f"{what}: {int(ids.isna().sum())} row(s) without a drifter id")
    t = _time_ns(df)
    if t.size and t.min() == np.iinfo(np.int64).min:
        nat = t == np.iinfo(np.int64).min
        if np.any(nat & use):
            raise SchemaError(f"{what}: {int(np.sum(nat & use))} usable row(s) without a time (NaT)")
    starts = _block_starts(ids)
    stops = np.append(starts[1:], n) if n else np.empty(0, np.int64)
    names = ids.iloc[starts].tolist() if n else []
    if n > 1 and len(set(names)) != starts.size:
        raise SchemaError(f"{what}: rows of a drifter are not contiguous; sort the table by (drifter, time)")
    pos_cols = position_columns(df, use)
    for c in pos_cols:
        v = df[c].to_numpy(dtype=float)
        if np.isfinite(np.add.reduce(v)):  # no NaN or infinity anywhere (one pass, no mask)
            continue
        bad = ~np.isfinite(v) & use
        if bad.any():
            i = int(np.argmax(bad))
            raise SchemaError(
                f"{what}: {int(bad.sum())} usable row(s) with NaN or infinite '{c}', first: "
                f"{_where(df, i)}; mark them rejected or drop them"
            )
    all_used = bool(use.all())
    tu = t if all_used else t[use]
    if tu.size > 1:
        bad = np.diff(tu) <= 0
        # the pairs across a change of drifter are not compared: the first used row of each
        # drifter after the first is at position (used rows before its block) in tu
        if starts.size > 1:
            before = np.cumsum(np.add.reduceat(use, starts, dtype=np.int64)[:-1]) if not all_used else starts[1:]
            cross = before[(before > 0) & (before < tu.size)] - 1
            bad[cross] = False
        if bad.any():
            _raise_unsorted(df, t, use, _codes_of_blocks(starts, n), what)
    return _Track(starts=starts, stops=stops, names=names, t_ns=t, pos_cols=pos_cols)


def _raise_unsorted(df: pd.DataFrame, t: np.ndarray, use: np.ndarray, codes: np.ndarray, what: str) -> None:
    """Raise the error for times of used rows that go back or repeat within a drifter."""
    iu = np.flatnonzero(use)
    same = codes[iu[1:]] == codes[iu[:-1]]
    dtt = np.diff(t[iu])
    back = same & (dtt < 0)
    dup = same & (dtt == 0)
    if back.any():
        i = iu[1:][int(np.argmax(back))]
        raise SchemaError(
            f"{what}: times are not sorted: {_where(df, i)} comes after a later time; "
            "sort the table by (drifter, time)"
        )
    if dup.any():
        i = iu[1:][int(np.argmax(dup))]
        raise SchemaError(
            f"{what}: {int(dup.sum())} duplicated time(s), first: {_where(df, i)}; "
            "drop or reject the repeated epochs"
        )


def segment_bounds(df: pd.DataFrame, *, what="input"):
    """Row ranges of the continuous segments of a gridded table.

    Parameters
    ----------
    df : DataFrame
        Table with ``drifter`` and ``segment`` (``-1``: not in a segment), rows
        sorted by (drifter, time).

    Returns
    -------
    starts, stops : ndarray of int
        ``df.iloc[starts[i]:stops[i]]`` is segment ``i``: one drifter, one
        segment number, consecutive rows.

    Raises
    ------
    SchemaError
        No ``segment`` column (run ``driftproc gaps`` first), or one segment
        split over non-consecutive rows.
    """
    if "segment" not in df.columns:
        raise SchemaError(f"{what}: no 'segment' column; run `driftproc gaps` on the track first")
    return _segment_bounds(df["segment"].to_numpy(dtype=np.int64), _block_starts(df["drifter"]), what=what)


def _segment_bounds(seg: np.ndarray, blocks: np.ndarray, *, what: str):
    """:func:`segment_bounds` from the segment numbers and the first row of each drifter."""
    n = seg.size
    if n == 0:
        return np.empty(0, np.int64), np.empty(0, np.int64)
    change = np.empty(n, bool)
    change[0] = True
    np.not_equal(seg[1:], seg[:-1], out=change[1:])
    change[blocks] = True  # a new drifter starts a new run
    starts = np.flatnonzero(change)
    stops = np.append(starts[1:], n)
    keep = seg[starts] >= 0
    starts, stops = starts[keep], stops[keep]
    code = np.searchsorted(blocks, starts, side="right") - 1  # the drifter of each run
    key = code * (1 << 32) + seg[starts]
    if np.unique(key).size != key.size:
        raise SchemaError(f"{what}: a segment is split over non-consecutive rows; sort by (drifter, time)")
    return starts, stops


# ----------------------------------------------------------------------------- the stage
def _fill_value(dtype):
    if pd.api.types.is_bool_dtype(dtype):
        return False
    if pd.api.types.is_float_dtype(dtype):
        return np.nan
    # integers (the caller passes numpy bool, integer and float columns only)
    return -1 if pd.api.types.is_signed_integer_dtype(dtype) else 0


def fill_gaps(
    df: pd.DataFrame,
    *,
    max_gap_s: float = 10.0,
    method: str = "linear",
    interval_s: float | None = None,
) -> tuple[pd.DataFrame, dict]:
    """Put each drifter on a regular time grid, fill short gaps, split at long ones.

    Parameters
    ----------
    df : DataFrame
        Track table (ingest output): ``drifter``, ``time``, ``easting``,
        ``northing``, optionally ``x``, ``y``, ``lat``, ``lon``, ``rejected`` and
        any other columns.  Rows with ``rejected`` true are treated as missing,
        and so are rows with ``interpolated`` true or ``segment = -1`` (a table
        that has been through this stage before: rerunning it changes nothing).
    max_gap_s : float, default 10
        Longest gap filled, s of missing samples.  Longer gaps are left wholly
        empty and split the track into segments.
    method : {"linear", "pchip"}, default "linear"
        Interpolation of positions across short gaps.
    interval_s : float, optional
        Sampling interval, s; detected per drifter when not given.

    Returns
    -------
    frame : DataFrame
        A new table, one row per grid slot inside a segment, sorted by
        (drifter, time), with the input columns plus ``segment`` (int32, from 0
        per drifter) and ``interpolated`` (bool).  Rejected fixes and the slots
        of long gaps are absent.
    report : dict
        ``max_gap_s``, ``method``, ``rows_out``, ``interpolated`` and, per drifter
        (``drifters``), fixes, usable, interval_s, segments, samples, filled,
        gaps_filled, gaps_split, longest_gap_s (s), off_grid_dropped, max_time_offset_s (s).

    Raises
    ------
    SchemaError
        NaN positions in usable rows, unsorted or duplicated times.
    ValueError
        Bad parameter values.

    Examples
    --------
    >>> t = pd.to_datetime([0, 1, 3, 20, 21], unit="s", utc=True)
    >>> df = pd.DataFrame({"drifter": "D1", "time": t, "easting": [0.0, 1, 3, 20, 21],
    ...                    "northing": 0.0})
    >>> out, report = fill_gaps(df, max_gap_s=10)
    >>> out[["easting", "segment", "interpolated"]].to_numpy().tolist()
    [[0.0, 0, False], [1.0, 0, False], [2.0, 0, True], [3.0, 0, False], [20.0, 1, False], [21.0, 1, False]]
    """
    if not (np.isfinite(max_gap_s) and max_gap_s >= 0):
        raise ValueError(f"max_gap_s must be a non-negative number of seconds, got {max_gap_s!r}")
    if method not in ("linear", "pchip"):
        raise ValueError(f"method must be 'linear' or 'pchip', got {method!r}")
    if interval_s is not None and not (np.isfinite(interval_s) and interval_s > 0):
        raise ValueError(f"interval_s must be a positive number of seconds, got {interval_s!r}")
    use = ~df["rejected"].to_numpy(dtype=bool) if "rejected" in df.columns else np.ones(len(df), bool)
    # a table that has been through this stage before: its filled samples and the rows
    # outside any segment are not fixes (so running the stage again changes nothing)
    if "interpolated" in df.columns:
        use &= ~df["interpolated"].to_numpy(dtype=bool)
    if "segment" in df.columns:
        use &= df["segment"].to_numpy(dtype=np.int64) >= 0
    tr = _validated(df, use=use, what="gaps input")
    t_ns, pos_cols = tr.t_ns, tr.pos_cols
    pos_in = [df[c].to_numpy(dtype=float) for c in pos_cols]

    # Per drifter only index arrays are built: `owner` (the input row each output row copies:
    # a fix its own row, a filled slot the fix before it) and the few filled slots (`miss`,
    # their times and positions).  Every column is then gathered once over the whole table.
    owner_parts, seg_parts, miss_parts, miss_t_parts, miss_pos_parts = [], [], [], [], []
    n_out = 0
    report: dict[str, Any] = {"max_gap_s": float(max_gap_s), "method": method, "drifters": {}}
    for name, a_, b_ in zip(tr.names, tr.starts.tolist(), tr.stops.tolist()):
        rows = a_ + np.flatnonzero(use[a_:b_])
        rec: dict[str, Any] = {
            "fixes": int(b_ - a_),
            "usable": int(rows.size),
            "rejected": int((b_ - a_) - rows.size),
        }
        report["drifters"][str(name)] = rec
        if rows.size < 2:
            log.warning("drifter %s: %d usable fix(es), dropped (need at least 2)", name, rows.size)
            rec.update(dropped=True, segments=0, filled=0, gaps_filled=0, gaps_split=0, samples=0)
            continue
        tt = t_ns[rows]
        rel = tt - tt[0]
        dt_s = float(interval_s) if interval_s is not None else detect_interval_s(rel / _NS)
        dt_ns = int(round(dt_s * _NS))
        k = np.divide(rel, dt_ns)
        k = np.rint(k, out=k).astype(np.int64)
        # two fixes in one slot: keep the one nearer the slot time
        off = k * dt_ns
        np.subtract(rel, off, out=off)
        np.abs(off, out=off)
        dk = np.diff(k)  # >= 0: the times are strictly increasing (validated)
        if np.any(dk == 0):
            order = np.lexsort((off, k))
            first = np.ones(order.size, bool)
            first[1:] = k[order][1:] != k[order][:-1]
            keep = np.sort(order[first])
            rows, k, tt = rows[keep], k[keep], tt[keep]
            dk = np.diff(k)
        n_off = int(rec["usable"] - rows.size)
        max_missing = int(np.floor(max_gap_s / dt_s + 1e-9))
        # a hole of dk - 1 missing slots follows each fix; split_runs(k, max_missing=max_missing),
        # whose checks the construction of k makes true
        brk = np.flatnonzero(dk > max_missing + 1)
        starts = np.concatenate([k[:1], k[brk + 1]])
        ends = np.concatenate([k[brk], k[-1:]])
        lengths = ends - starts + 1
        n_d = int(lengths.sum())
        first_out = np.r_[0, np.cumsum(lengths)[:-1]]
        shift = starts - first_out  # output row of slot s in segment i: s - shift[i]
        fill = np.flatnonzero((dk > 1) & (dk <= max_missing + 1))  # the fixes before a filled hole
        if fill.size:
            h = dk[fill] - 1
            at_fill = k[fill] - shift[np.searchsorted(brk, fill)]  # their output rows
            before = np.repeat(fill, h)  # the fix before each filled slot
            owner_parts.append(np.insert(rows, before + 1, rows[before]))
            first_miss = np.cumsum(h) - h
            step_in_hole = np.arange(int(h.sum())) - np.repeat(first_miss, h)  # 0, 1, ... in each hole
            k_miss = k[before] + 1 + step_in_hole
            miss_parts.append(n_out + np.repeat(at_fill, h) + 1 + step_in_hole)
            miss_t_parts.append(tt[0] + k_miss * dt_ns)
            if pos_cols:
                if method == "linear":
                    # np.interp over the fixes either side of each hole only: each filled slot
                    # has the same two neighbours, hence the same value, as over all fixes
                    near = np.unique(np.concatenate([fill, fill + 1]))
                    kk, rr = k[near], rows[near]
                    miss_pos_parts.append([np.interp(k_miss, kk, v[rr]) for v in pos_in])
                else:
                    vals = np.column_stack([v[rows] for v in pos_in])
                    filled = interpolate_slots(k, vals, k_miss, method=method, starts=starts, ends=ends)
                    miss_pos_parts.append([filled[:, j] for j in range(len(pos_cols))])
        else:
            owner_parts.append(rows)
        seg_parts.append(np.repeat(np.arange(starts.size, dtype=np.int32), lengths))
        n_out += n_d
        rec.update(
            dropped=False,
            interval_s=dt_s,
            segments=int(starts.size),
            samples=n_d,
            filled=int(n_d - k.size),
            gaps_filled=int(fill.size),
            gaps_split=int(brk.size),
            longest_gap_s=float((dk.max() - 1) * dt_s) if dk.size else 0.0,
            off_grid_dropped=n_off,
            max_time_offset_s=float(off.max() / _NS),
        )
        # the per-fix temporaries (~50 MB at 1e6 fixes) go now: the output columns reuse their
        # memory instead of faulting in fresh pages
        del rows, tt, rel, k, off, dk

    def _cat(parts, dtype):
        if len(parts) == 1:
            return parts[0]
        return np.concatenate(parts) if parts else np.empty(0, dtype)

    owner = _cat(owner_parts, np.int64)
    seg = _cat(seg_parts, np.int32)
    miss = _cat(miss_parts, np.int64)
    interp = np.zeros(n_out, bool)
    interp[miss] = True
    data = {}
    for c in df.columns:
        if c in pos_cols or c in ("segment", "interpolated"):
            continue
        col = df[c]
        if c == "time":
            t_miss = _cat(miss_t_parts, np.int64)
            if col.dtype == _UTC_NS and col.dtype.tz is datetime.UTC:
                t_arr = col.array.take(owner)  # already what the output holds: no conversion, no copy
                t_arr.asi8[miss] = t_miss  # (a view of the new array's values)
            else:
                t_out = t_ns[owner]
                t_out[miss] = t_miss
                t_arr = pd.array(t_out.view("M8[ns]"), dtype=_UTC_NS)
            data[c] = t_arr
            continue
        if c == "rejected":
            data[c] = np.zeros(n_out, bool)  # the rejected fixes are gone
            continue
        kind = col.dtype.kind if isinstance(col.dtype, np.dtype) else "O"
        if kind not in "biuf":
            # ids, file names (strings, categories): the neighbouring real fix's value
            pa_col = _arrow(col) if len(df) else None
            if pa_col is not None:  # what Series.take does, without its 10 ms of index checks
                import pyarrow as pa

                data[c] = pd.array(pa_col.take(pa.array(owner)), dtype=col.dtype)
            else:
                data[c] = col.take(owner).reset_index(drop=True) if len(df) else col.iloc[:0]
            continue
        arr = col.to_numpy()
        out = np.take(arr, owner) if len(arr) else arr[:0]
        if len(out):
            out[miss] = _fill_value(arr.dtype)
        data[c] = out
    for j, c in enumerate(pos_cols):
        out = np.take(pos_in[j], owner)  # real fixes are copied bit for bit
        if miss_pos_parts:
            out[miss] = _cat([p[j] for p in miss_pos_parts], float)
        data[c] = out
    data["segment"] = seg
    data["interpolated"] = interp
    cols = [c for c in df.columns if c not in ("segment", "interpolated")] + ["segment", "interpolated"]
    # the arrays are new: no copy into consolidated blocks (0.13 s per 1e6 x 13 columns)
    out_df = pd.DataFrame({c: data[c] for c in cols}, copy=False)
    report["rows_out"] = int(len(out_df))
    report["interpolated"] = int(miss.size)
    return out_df, report
