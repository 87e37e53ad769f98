"""Detection and rejection of surfing events (paper section 2).

A drifter caught in a breaking wave can be carried shoreward at close to the
bore speed, ``c = sqrt(g (h + H))`` (2.5-5 m/s in a typical surfzone), while
wave-averaged surfzone currents are below about 1 m/s: "surfing events are very
easy to identify in the data ... Data contaminated by surfing can then easily be
excluded" (Johnson & Pattiaratchi 2004, section 2).

Detector
--------
At 1 Hz with 1-2 m GPS error a single-sample speed carries about 1 m/s of
noise, so the speed is measured over a short window of ``window_s`` seconds
(default 4 s), centred on each sample::

    v_w(t_k) = (p_{k+h} - p_{k-h}) / (t_{k+h} - t_{k-h}),   h = round(window_s / (2 dt))

(one-sided near a segment end).  With the paper's stationary-test error (1.24 m
easting, 1.98 m northing, mostly red with a 90 s correlation time and 10 % white
variance) the window speed has a noise standard deviation of about 0.25 m/s per
axis for 4 s, against 1 m/s for single 1 s differences.

A sample is a surfing candidate when the window speed exceeds the threshold:

* ``speed_threshold_m_s`` (default 2.0 m/s: above the 1 m/s of strong rips plus
  about 4 noise standard deviations, below the 2.5 m/s slowest bore); or, when
  ``depth_m`` and ``wave_height_m`` are given, ``bore_fraction * sqrt(g (h + H))``
  (default fraction 0.5);
* measured along the **onshore** direction when a local frame is known
  (``shore_normal_deg``): surfing carries the drifter shoreward, so an offshore
  rip at any speed is never rejected; otherwise the speed magnitude.

Runs of candidates shorter than ``min_duration_s`` (default 2 s) are ignored;
each remaining run is widened by ``margin_s`` (default 3 s) before and after,
because the window smears the event's start and end and the drifter is
accelerated and decelerated at either side.  Events separated by less than the
margin merge.

Not surfing
-----------
Surfing is bounded by its physics: a bore moves at ``sqrt(g (h + H))``, at most
about 5 m/s where surfzone drifters are used (h + H < 2.5 m), and carries a
drifter for seconds (5-20 s; the bore outruns it or it reaches the swash).
An "event" whose window speed exceeds ``max_speed_m_s`` (default 7 m/s, the
bore speed of h + H = 5 m) is a position spike; one whose speed stays above
the threshold for longer than ``max_duration_s`` (default 30 s; margins not
counted) is transport (a vehicle, a walk, a boat).
Neither is reported as surfing (``surfing`` stays false, ``events`` does not
list it): it is listed under ``not_surfing`` with its kind (``spike`` or
``transport``) and why, and its samples are removed like a surfing event's
(they are not drift either).

Rejection
---------
Flagged samples (``surfing`` true) are removed from the positions used
downstream and treated as gaps, together with the samples the gap stage filled
in any dropout that touches an event (they were interpolated from positions
that may be surfing).  The gap rule (:func:`driftproc.stages.gaps.split_runs`)
then applies with this stage's own ``max_gap_s``: a hole of at most that length
is refilled by interpolation (``interpolated`` true); a longer one splits the
segment, and its samples keep their rows with NaN positions and ``segment =
-1``.  Other filled dropouts are left as the gap stage made them.

The default ``max_gap_s`` here is **0 s: every event splits the segment.**  A
bore carries the drifter 15-50 m shoreward in 5-15 s, so the positions on
either side of an event are both good but the displacement between them is not
a current; interpolating across the hole spreads that jump over the filter's
span as a false onshore current.  On the City Beach sample deployment refilling
every event raised the RMS error of the cross-shore velocity from 0.069 to
0.188 m/s (docs/processing.md); set ``max_gap_s`` to refill short events anyway.
"""

from __future__ import annotations

import logging

import numpy as np
import pandas as pd

from driftproc.errors import SchemaError
from driftproc.stages.frame import frame_rotation
from driftproc.stages.gaps import (
    detect_interval_s,
    interpolate_slots,
    position_columns,
    segment_bounds,
    split_runs,
    validate_track,
)

__all__ = ["window_velocity", "surf_mask", "surf_threshold_m_s", "reject_surfing", "event_bounds", "G"]

log = logging.getLogger(__name__)

#: gravitational acceleration, m s-2
G = 9.81
_NS = 1_000_000_000


def surf_threshold_m_s(
    *,
    speed_threshold_m_s: float = 2.0,
    depth_m: float | None = None,
    wave_height_m: float | None = None,
    bore_fraction: float = 0.5,
) -> float:
    """The surfing speed threshold, m/s.

    ``bore_fraction * sqrt(G * (depth_m + wave_height_m))`` when both depth and
    wave height are given, else ``speed_threshold_m_s``.

    >>> surf_threshold_m_s()
    2.0
    >>> round(surf_threshold_m_s(depth_m=1.5, wave_height_m=1.0), 3)
    2.476
    """
    if (depth_m is None) != (wave_height_m is None):
        raise ValueError("give both depth_m and wave_height_m for a bore-speed threshold, or neither")
    if depth_m is not None and wave_height_m is not None:
        if not (depth_m >= 0 and wave_height_m >= 0 and depth_m + wave_height_m > 0):
            raise ValueError(f"depth_m and wave_height_m must be non-negative metres, got {depth_m!r}, "
                             f"{wave_height_m!r}")
        if not bore_fraction > 0:
            raise ValueError(f"bore_fraction must be positive, got {bore_fraction!r}")
        return float(bore_fraction * np.sqrt(G * (depth_m + wave_height_m)))
    if not (np.isfinite(speed_threshold_m_s) and speed_threshold_m_s > 0):
        raise ValueError(f"speed_threshold_m_s must be a positive speed in m/s, got {speed_threshold_m_s!r}")
    return float(speed_threshold_m_s)


def window_velocity(p, t_s, *, half_width: int):
    """Velocity from the displacement over a centred window, m/s.

    Parameters
    ----------
    p : ndarray, shape (n,) or (n, m)
        Positions, m, of one continuous segment.
    t_s : ndarray, shape (n,)
        Times, s.
    half_width : int
        ``h``: the window spans samples ``k - h`` to ``k + h`` (clipped at the
        segment ends, where it becomes one-sided).

    Returns
    -------
    ndarray
        ``(p[k+h] - p[k-h]) / (t[k+h] - t[k-h])``, same shape as ``p``; NaN for a
        one-sample segment.

    >>> window_velocity(np.arange(6.0) * 3.0, np.arange(6.0), half_width=2).tolist()
    [3.0, 3.0, 3.0, 3.0, 3.0, 3.0]
    """
    p = np.asarray(p, dtype=float)
    t = np.asarray(t_s, dtype=float)
    n = t.size
    k = np.arange(n)
    lo = np.maximum(k - half_width, 0)
    hi = np.minimum(k + half_width, n - 1)
    span = t[hi] - t[lo]
    with np.errstate(invalid="ignore", divide="ignore"):
        dp = p[hi] - p[lo]
        if p.ndim == 2:
            return dp / np.where(span > 0, span, np.nan)[:, None]
        return dp / np.where(span > 0, span, np.nan)


def surf_mask(speed_ms, *, threshold_m_s: float, min_samples: int, margin_samples: int):
    """Surfing samples of one segment from a speed series.

    Parameters
    ----------
    speed_ms : ndarray
        Window speed (onshore component or magnitude), m/s.
    threshold_m_s : float
        Speed above which a sample is a candidate, m/s.
    min_samples : int
        Shortest run of candidates that makes an event.
    margin_samples : int
        Samples added before and after each event.

    Returns
    -------
    mask : ndarray of bool
        True inside an event (margins included).

    >>> surf_mask(np.array([0, 0, 0, 3, 3, 3, 0, 0, 3, 0, 0.]), threshold_m_s=2,
    ...           min_samples=2, margin_samples=1).astype(int).tolist()
    [0, 0, 1, 1, 1, 1, 1, 0, 0, 0, 0]
    """
    s = np.asarray(speed_ms, dtype=float)
    n = s.size
    cand = np.nan_to_num(s, nan=-np.inf) > threshold_m_s
    if not cand.any():
        return np.zeros(n, bool)
    d = np.diff(np.r_[0, cand.astype(np.int8), 0])
    a = np.flatnonzero(d == 1)
    b = np.flatnonzero(d == -1)  # exclusive
    long_enough = (b - a) >= max(int(min_samples), 1)
    a, b = a[long_enough], b[long_enough]
    if a.size == 0:
        return np.zeros(n, bool)
    a = np.maximum(a - margin_samples, 0)
    b = np.minimum(b + margin_samples, n)
    # union of [a, b) intervals via a +1/-1 sweep
    sweep = np.zeros(n + 1, np.int64)
    np.add.at(sweep, a, 1)
    np.add.at(sweep, b, -1)
    return np.cumsum(sweep[:n]) > 0


def _segments_surf(e, n_, t_s, sa, sb, half, min_samples, margins, thr, R):
    """:func:`window_velocity` and :func:`surf_mask` of every segment ``[sa[i], sb[i])`` at once.

    Gives the same values, bit for bit, as calling them segment by segment (the windows,
    runs and margins are clipped at each segment's ends; a test compares the two).
    Returns the window speed and the surfing mask over ``rows``, the rows of the segments.
    """
    lens = sb - sa
    seg = np.repeat(np.arange(sa.size), lens)
    rows = np.arange(lens.sum()) + np.repeat(sa - np.r_[0, np.cumsum(lens)[:-1]], lens)
    first, last = sa[seg], sb[seg] - 1
    h = half[seg]
    lo = np.maximum(rows - h, first)
    hi = np.minimum(rows + h, last)
    span = t_s[hi] - t_s[lo]
    with np.errstate(invalid="ignore", divide="ignore"):
        inv = np.where(span > 0, span, np.nan)
        ve = (e[hi] - e[lo]) / inv
        vn = (n_[hi] - n_[lo]) / inv
    if R is not None:  # the onshore component, as `vel @ R[0]` per segment (the same BLAS call)
        sp = np.empty(rows.size)
        off = np.r_[0, np.cumsum(lens)]
        for i in range(sa.size):  # hundreds of segments, a 2-vector product each
            a, b = off[i], off[i + 1]
            sp[a:b] = np.column_stack([ve[a:b], vn[a:b]]) @ R[0]
    else:
        sp = np.hypot(ve, vn)
    cand = np.nan_to_num(sp, nan=-np.inf) > thr
    mask = np.zeros(rows.size, bool)
    if not cand.any():
        return sp, mask, rows
    # runs of candidates, never across a segment boundary
    start_seg = np.r_[True, seg[1:] != seg[:-1]]
    end_seg = np.r_[seg[1:] != seg[:-1], True]
    prev = np.r_[False, cand[:-1]] & ~start_seg
    nxt = np.r_[cand[1:], False] & ~end_seg
    a = np.flatnonzero(cand & ~prev)
    b = np.flatnonzero(cand & ~nxt) + 1  # exclusive
    sq = seg[a]
    keep = (b - a) >= np.maximum(min_samples[sq], 1)
    a, b, sq = a[keep], b[keep], sq[keep]
    if a.size == 0:
        return sp, mask, rows
    off = np.r_[0, np.cumsum(lens)]
    a = np.maximum(a - margins[sq], off[sq])
    b = np.minimum(b + margins[sq], off[sq + 1])
    sweep = np.zeros(rows.size + 1, np.int64)
    np.add.at(sweep, a, 1)
    np.add.at(sweep, b, -1)
    return sp, np.cumsum(sweep[:-1]) > 0, rows


def event_bounds(mask) -> tuple[np.ndarray, np.ndarray]:
    """Start and (exclusive) end indices of the true runs of a boolean array.

    >>> [a.tolist() for a in event_bounds(np.array([0, 1, 1, 0, 1], bool))]
    [[1, 4], [3, 5]]
    """
    d = np.diff(np.r_[0, np.asarray(mask).astype(np.int8), 0])
    return np.flatnonzero(d == 1), np.flatnonzero(d == -1)


def _event_records(a, b, t_ns, speed, names, codes):
    out = []
    for i, j in zip(a, b):  # one record per event (a handful per hour), not per sample
        sp = speed[i:j]
        out.append(
            {
                "drifter": str(names[codes[i]]),
                "start": pd.Timestamp(int(t_ns[i]), tz="UTC").isoformat(),
                "end": pd.Timestamp(int(t_ns[j - 1]), tz="UTC").isoformat(),
                "duration_s": float((t_ns[j - 1] - t_ns[i]) / _NS),
                "samples": int(j - i),
                "max_speed_m_s": float(np.nanmax(sp)) if np.isfinite(sp).any() else None,
                "mean_speed_m_s": float(np.nanmean(sp)) if np.isfinite(sp).any() else None,
            }
        )
    return out


def reject_surfing(
    df: pd.DataFrame,
    *,
    speed_threshold_m_s: float = 2.0,
    depth_m: float | None = None,
    wave_height_m: float | None = None,
    bore_fraction: float = 0.5,
    window_s: float = 4.0,
    min_duration_s: float = 2.0,
    margin_s: float = 3.0,
    max_gap_s: float = 0.0,
    method: str = "linear",
    shore_normal_deg: float | None = None,
    direction: str = "auto",
    max_speed_m_s: float = 7.0,
    max_duration_s: float = 30.0,
) -> tuple[pd.DataFrame, dict]:
    """Flag surfing events and treat them as gaps.

    Parameters
    ----------
    df : DataFrame
        Gridded table (output of :func:`driftproc.stages.gaps.fill_gaps`).
    speed_threshold_m_s : float, default 2.0
        Absolute threshold on the window speed, m/s.
    depth_m, wave_height_m : float, optional
        Water depth and wave height, m; when both are given the threshold is
        ``bore_fraction * sqrt(g (depth_m + wave_height_m))`` instead.
    bore_fraction : float, default 0.5
        Fraction of the bore speed used as threshold.
    window_s : float, default 4
        Length of the centred window over which the speed is measured, s.
    min_duration_s : float, default 2
        Shortest run of above-threshold samples that counts as an event, s.
    margin_s : float, default 3
        Samples within this time before and after an event are flagged too, s.
    max_gap_s : float, default 0
        Surfing holes (an event with its margins, plus any dropout touching it)
        up to this long are refilled by interpolation; longer ones split the
        segment, s.  The default 0 splits at every event: the bore displaces
        the drifter, so interpolating across an event turns that displacement
        into a false current (module docstring).
    method : {"linear", "pchip"}
        Interpolation used to refill.
    shore_normal_deg : float, optional
        Onshore bearing, degrees clockwise from north (the local frame); with it
        only the onshore component of the window velocity is tested.
    direction : {"auto", "onshore", "any"}
        ``"auto"``: onshore when ``shore_normal_deg`` is given, else any.
    max_speed_m_s : float, default 7
        Bore-speed ceiling, m/s: an event whose window speed exceeds it is a
        position spike, not surfing.
    max_duration_s : float, default 30
        Duration ceiling, s: a longer event is transport, not surfing.

    Returns
    -------
    frame : DataFrame
        A new table with the same rows plus ``surfing`` (bool).  Positions of
        surfing samples, of events that are not surfing, and of re-holed
        interpolated samples are refilled or NaN; ``segment`` and
        ``interpolated`` are recomputed.
    report : dict
        Each surfing event (start, end, duration, speeds), the events that
        are not surfing (``not_surfing``: kind ``spike`` or ``transport``,
        why), and counts.
    """
    thr = surf_threshold_m_s(speed_threshold_m_s=speed_threshold_m_s, depth_m=depth_m, wave_height_m=wave_height_m,
                             bore_fraction=bore_fraction)
    for name, v in (("window_s", window_s), ("min_duration_s", min_duration_s), ("margin_s", margin_s),
                    ("max_gap_s", max_gap_s)):
        if not (v is not None and np.isfinite(v) and v >= 0):
            raise ValueError(f"{name} must be a non-negative number of seconds, got {v!r}")
    if not (max_speed_m_s is not None and np.isfinite(max_speed_m_s) and max_speed_m_s > thr):
        raise ValueError(f"max_speed_m_s must be a speed above the surfing threshold {thr:g} m/s, "
                         f"got {max_speed_m_s!r}")
    if not (max_duration_s is not None and np.isfinite(max_duration_s) and max_duration_s > 0):
        raise ValueError(f"max_duration_s must be a positive number of seconds, got {max_duration_s!r}")
    if direction not in ("auto", "onshore", "any"):
        raise ValueError(f"direction must be 'auto', 'onshore' or 'any', got {direction!r}")
    if direction == "onshore" and shore_normal_deg is None:
        raise ValueError("direction='onshore' needs shore_normal_deg (a local frame)")
    onshore = shore_normal_deg is not None and direction != "any"
    if "segment" not in df.columns or "interpolated" not in df.columns:
        raise SchemaError("surfing input has no 'segment'/'interpolated' columns; run `driftproc gaps` first")
    seg_in = df["segment"].to_numpy(dtype=np.int64)
    codes, t_ns = validate_track(df, use=seg_in >= 0, what="surfing input")
    if np.any(np.diff(t_ns)[np.diff(codes) == 0] <= 0):
        raise SchemaError("surfing input: times not strictly increasing within a drifter; run `driftproc gaps` first")
    starts, stops = segment_bounds(df, what="surfing input")
    e = df["easting"].to_numpy(dtype=float)
    n_ = df["northing"].to_numpy(dtype=float)
    t_s = (t_ns - (t_ns[0] if t_ns.size else 0)) / _NS
    n = len(df)
    surf = np.zeros(n, bool)
    speed_all = np.full(n, np.nan)
    R = frame_rotation(float(shore_normal_deg)) if onshore and shore_normal_deg is not None else None
    long_seg = (stops - starts) >= 2
    sa, sb = starts[long_seg], stops[long_seg]
    if sa.size:
        # per segment only its interval and the window sizes; the arithmetic runs over all
        # segments at once (a long record has hundreds: one call each cost 0.4 s at 1e6 rows)
        dts = np.array([detect_interval_s(t_s[a:b]) for a, b in zip(sa, sb)])
        half = np.maximum(np.rint(window_s / (2.0 * dts)).astype(np.int64), 1)
        min_samples = np.ceil(min_duration_s / dts - 1e-9).astype(np.int64)
        margins = np.rint(margin_s / dts).astype(np.int64)
        sp, surf_rows, rows = _segments_surf(e, n_, t_s, sa, sb, half, min_samples, margins, thr, R)
        speed_all[rows] = sp
        surf[rows] = surf_rows

    # physics ceilings: faster than any bore is a spike, longer than any bore ride is transport
    ea, eb = event_bounds(surf)
    not_surfing = []
    hole_ev = np.zeros(n, bool)
    if ea.size:
        dur = (t_ns[eb - 1] - t_ns[ea]) / _NS - 2.0 * margin_s  # the run above threshold, without margins
        sp_ok = np.where(np.isfinite(speed_all), speed_all, -np.inf)
        vmax = np.maximum.reduceat(sp_ok, ea)
        fast = vmax > max_speed_m_s
        long_ = dur > max_duration_s
        bad = fast | long_
        if bad.any():
            recs = _event_records(ea[bad], eb[bad], t_ns, speed_all, pd.unique(df["drifter"]), codes)
            for r, lg in zip(recs, long_[bad], strict=True):
                r["kind"] = "transport" if lg else "spike"
                r["why"] = (f"{r['duration_s'] - 2 * margin_s:.0f} s above {thr:g} m/s, longer than a bore "
                            "ride "
                            f"(max_duration_s {max_duration_s:g} s)" if lg else
                            f"window speed {r['max_speed_m_s']:.1f} m/s above the bore-speed ceiling "
                            f"(max_speed_m_s {max_speed_m_s:g} m/s)")
                not_surfing.append(r)
            mark = np.zeros(n + 1, np.int64)
            np.add.at(mark, ea[bad], 1)
            np.add.at(mark, eb[bad], -1)
            hole_ev = np.cumsum(mark[:n]) > 0
    removed_ev = hole_ev
    surf = surf & ~hole_ev  # what stays is surfing
    drop = surf | removed_ev  # samples removed from the positions (surfing or not drift)

    out = df.copy(deep=False)  # new columns replace, never write into, the input's arrays
    out["surfing"] = surf
    pos_cols = position_columns(df, seg_in >= 0)
    names = pd.unique(df["drifter"])
    new_seg = np.full(n, -1, np.int32)
    new_interp = np.zeros(n, bool)
    pos = out[pos_cols].to_numpy(dtype=float)
    new_pos = np.full_like(pos, np.nan)
    events = []
    per = {}
    interp_in = df["interpolated"].to_numpy(dtype=bool)
    # holes to reopen: surfing samples, and the filled samples of any dropout run that
    # touches a surfing run (they were interpolated from positions that may be surfing)
    hole = (drop | interp_in) & (seg_in >= 0)
    d = np.diff(np.r_[0, hole.astype(np.int8), 0])
    ha, hb = np.flatnonzero(d == 1), np.flatnonzero(d == -1)
    rehole = drop.copy()
    if ha.size:
        csum = np.r_[0, np.cumsum(drop)]
        touched = (csum[hb] - csum[ha]) > 0
        mark = np.zeros(n + 1, np.int64)
        np.add.at(mark, ha[touched], 1)
        np.add.at(mark, hb[touched], -1)
        rehole |= np.cumsum(mark[:n]) > 0
    for code, name in enumerate(names):
        rows = np.flatnonzero(codes == code)
        good = rows[(seg_in[rows] >= 0) & ~rehole[rows]]
        a_, b_ = event_bounds(surf[rows])
        ev = _event_records(rows[a_], rows[b_ - 1] + 1, t_ns, speed_all, names, codes)
        events.extend(ev)
        per[str(name)] = {
            "events": len(ev),
            "surfing_samples": int(surf[rows].sum()),
            "surfing_s": float(sum(x["duration_s"] for x in ev)),
        }
        if good.size == 0:
            continue
        dt = detect_interval_s(t_s[rows]) if rows.size > 1 else 1.0
        dt_ns = int(round(dt * _NS))
        k_all = np.rint((t_ns[rows] - t_ns[rows[0]]) / dt_ns).astype(np.int64)
        max_missing = int(np.floor(max_gap_s / dt + 1e-9))
        # never join across the gap stage's splits: move each input segment further along
        # the slot axis than any hole that could be bridged
        sr = seg_in[rows]
        k_all = k_all + np.maximum(sr, 0) * (int(k_all[-1]) + max_missing + 2)
        k_good = k_all[np.searchsorted(rows, good)]
        s_, e_ = split_runs(k_good, max_missing=max_missing)
        # segment of each row: the run whose [start, end] holds its slot
        i = np.searchsorted(s_, k_all, side="right") - 1
        inside = (i >= 0) & (k_all <= e_[np.maximum(i, 0)]) & (sr >= 0)
        rr = rows[inside]
        new_seg[rr] = i[inside].astype(np.int32)
        vals = pos[good]
        is_good = np.zeros(n, bool)
        is_good[good] = True
        new_pos[good] = vals  # non-surfing samples unchanged, bit for bit
        refill = inside & ~is_good[rows]
        if refill.any():  # interpolate only the reopened holes that are short enough
            new_pos[rows[refill]] = interpolate_slots(k_good, vals, k_all[refill], method=method, starts=s_, ends=e_)
        new_interp[rr] = ~is_good[rr] | interp_in[rr]
        per[str(name)]["segments"] = int(s_.size)
    for j, c in enumerate(pos_cols):
        out[c] = new_pos[:, j]
    out["segment"] = new_seg
    out["interpolated"] = new_interp
    report = {
        "threshold_m_s": thr,
        "max_speed_m_s": float(max_speed_m_s),
        "max_duration_s": float(max_duration_s),
        "not_surfing": not_surfing,
        "n_not_surfing": len(not_surfing),
        "direction": "onshore" if onshore else "any",
        "window_s": float(window_s),
        "min_duration_s": float(min_duration_s),
        "margin_s": float(margin_s),
        "max_gap_s": float(max_gap_s),
        "events": events,
        "n_events": len(events),
        "surfing_samples": int(surf.sum()),
        "refilled_samples": int(np.sum(drop & (new_seg >= 0))),
        "removed_samples": int(np.sum(new_seg < 0) - np.sum(seg_in < 0)),
        "drifters": per,
    }
    return out, report
