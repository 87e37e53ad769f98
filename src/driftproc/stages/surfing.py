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

from driftproc._runs import true_runs
from driftproc.errors import SchemaError
from driftproc.stages._assemble import assemble
from driftproc.stages.frame import frame_rotation
from driftproc.stages.gaps import (
    _interval_of_diffs,
    _segment_bounds,
    _validated,
    detect_interval_s,
    interpolate_slots,
    split_runs,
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


def _ranges(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The rows of the intervals ``[a[i], b[i])``, concatenated (a few thousand, not the table)."""
    lens = b - a
    return np.arange(int(lens.sum())) + np.repeat(a - (np.cumsum(lens) - lens), lens)


def _segments_surf(e, n_, t_s, sa, sb, half, min_samples, margins, thr, R, *, exact_speed=True):
    """:func:`window_velocity` and :func:`surf_mask` of every segment ``[sa[i], sb[i])`` at once.

    Gives the same values, bit for bit, as calling them segment by segment (the windows,
    runs and margins are clipped at each segment's ends; a test compares the two).
    Returns the window speed (NaN outside the segments) and the surfing mask, over all rows.

    With ``exact_speed`` false the speed magnitude is ``np.hypot`` (a libm call per row, 20 ms
    at 1e6 rows) only in the rows where it may exceed the threshold and in the mask; in the
    others it is ``sqrt(ve**2 + vn**2)``, within an ulp of it and, like it, below the threshold.
    The mask is the same either way.
    """
    n = t_s.size
    lens = sb - sa
    span = np.empty(n)
    ve = np.empty(n)
    vn = np.empty(n)
    if np.all(half == half[0]):
        # one window for every segment (the usual case): differences of shifted slices, then
        # the rows whose window a segment end clips (at most 2h a segment) recomputed
        h = int(half[0])
        if n > 2 * h:
            np.subtract(t_s[2 * h :], t_s[: n - 2 * h], out=span[h : n - h])
            np.subtract(e[2 * h :], e[: n - 2 * h], out=ve[h : n - h])
            np.subtract(n_[2 * h :], n_[: n - 2 * h], out=vn[h : n - h])
        head = np.minimum(lens, h)
        rows = np.concatenate([_ranges(sa, sa + head), _ranges(sb - head, sb)])
        seg = np.searchsorted(sa, rows, side="right") - 1
        hw = h
    else:  # windows of several sizes: every row's window from its own segment
        seg = np.repeat(np.arange(sa.size), lens)
        rows = _ranges(sa, sb)
        hw = half[seg]
    lo = np.maximum(rows - hw, sa[seg])
    hi = np.minimum(rows + hw, sb[seg] - 1)
    span[rows] = t_s[hi] - t_s[lo]
    ve[rows] = e[hi] - e[lo]
    vn[rows] = n_[hi] - n_[lo]
    # rows in no segment (gaps between them, one-row segments): no speed
    gap_a = np.r_[0, sb]
    gap_b = np.r_[sa, n]
    outside = _ranges(gap_a, np.maximum(gap_a, gap_b))
    span[outside] = np.nan
    ok = span > 0
    if not ok.all():
        span[~ok] = np.nan
    with np.errstate(invalid="ignore", divide="ignore"):
        np.divide(ve, span, out=ve)
        np.divide(vn, span, out=vn)
    if R is not None:  # the onshore component, as `vel @ R[0]` per segment (the same BLAS call)
        sp = np.full(n, np.nan)
        for a, b in zip(sa.tolist(), sb.tolist()):  # hundreds of segments, a 2-vector product each
            sp[a:b] = np.column_stack([ve[a:b], vn[a:b]]) @ R[0]
    elif exact_speed or not 1e-100 < thr < 1e100:
        sp = np.hypot(ve, vn)
    else:
        sp = np.multiply(ve, ve)
        np.add(sp, np.multiply(vn, vn, out=span), out=sp)  # span is no longer needed
        # below lim, hypot (within an ulp of the true norm) is below thr: the squares' rounding
        # is 4e-16 relative, the margin 1e-12; NaN rows (not <= lim) get hypot too
        near = np.flatnonzero(~(sp <= thr * thr * (1.0 - 1e-12)))
        np.sqrt(sp, out=sp)
        sp[near] = np.hypot(ve[near], vn[near])
    cand = sp > thr  # NaN is never a candidate
    mask = np.zeros(n, bool)
    a, b = event_bounds(cand)
    if a.size == 0:
        return sp, mask
    # runs of candidates, never across a segment boundary (two segments may touch)
    cut = sa[(sa > 0) & cand[sa] & cand[np.maximum(sa - 1, 0)]]
    if cut.size:
        a = np.sort(np.r_[a, cut])
        b = np.sort(np.r_[b, cut])
    sq = np.searchsorted(sa, a, side="right") - 1
    keep = (b - a) >= np.maximum(min_samples[sq], 1)
    a, b, sq = a[keep], b[keep], sq[keep]
    if a.size == 0:
        return sp, mask
    a = np.maximum(a - margins[sq], sa[sq])
    b = np.minimum(b + margins[sq], sb[sq])
    rows = _ranges(a, b)
    mask[rows] = True
    if R is None and not exact_speed:  # the exact speed in the events (their margins too)
        sp[rows] = np.hypot(ve[rows], vn[rows])
    return sp, mask


def _segment_intervals(t_s: np.ndarray, d: np.ndarray, sa: np.ndarray, sb: np.ndarray) -> np.ndarray:
    """``detect_interval_s(t_s[a:b])`` of every segment, without a call per regular segment (``d``: diff of t_s)."""
    change = np.flatnonzero(d[1:] != d[:-1]) + 1  # d[i] differs from d[i - 1] (or is NaN)
    d0 = d[sa]
    # regular: every difference inside the segment equals its first one (what detect_interval_s
    # tests first), whose rounding to 1 ms is then the interval
    regular = (np.searchsorted(change, sb - 1) == np.searchsorted(change, sa + 1)) & (d0 > 0)
    out = np.empty(sa.size)
    for i, (a, b, reg, x) in enumerate(zip(sa.tolist(), sb.tolist(), regular.tolist(), d0.tolist())):
        dt = round(x, 3) if reg else 0.0
        out[i] = dt if dt > 0 else detect_interval_s(t_s[a:b])
    return out


def event_bounds(mask) -> tuple[np.ndarray, np.ndarray]:
    """Start and (exclusive) end indices of the true runs of a boolean array.

    >>> [a.tolist() for a in event_bounds(np.array([0, 1, 1, 0, 1], bool))]
    [[1, 4], [3, 5]]
    """
    return true_runs(mask)


def _iso_utc(t_ns: np.ndarray) -> list[str]:
    """``pd.Timestamp(t, tz="UTC").isoformat()`` of each time (ns since 1970)."""
    whole = t_ns % _NS == 0
    if not whole.all():
        return [pd.Timestamp(int(t), tz="UTC").isoformat() for t in t_ns.tolist()]
    return [s + "+00:00" for s in np.datetime_as_string(t_ns.astype("M8[ns]").astype("M8[s]")).tolist()]


def _event_records(a, b, t_ns, speed, names, blocks):
    """One record per event ``[a[i], b[i])``; ``blocks`` holds the first row of each drifter."""
    if len(a) == 0:
        return []
    a = np.asarray(a, np.int64)
    b = np.asarray(b, np.int64)
    who = (np.searchsorted(blocks, a, side="right") - 1).tolist()
    start = _iso_utc(t_ns[a])
    end = _iso_utc(t_ns[b - 1])
    dur = ((t_ns[b - 1] - t_ns[a]) / _NS).tolist()
    rows = _ranges(a, b)
    sp_ev = speed[rows]
    first = np.cumsum(b - a) - (b - a)
    n_fin = np.add.reduceat(np.isfinite(sp_ev), first, dtype=np.int64).tolist()
    n_nan = np.add.reduceat(np.isnan(sp_ev), first, dtype=np.int64).tolist()
    out = []
    for k, (i, j) in enumerate(zip(a.tolist(), b.tolist())):  # one record per event, not per sample
        sp = speed[i:j]
        if n_fin[k] == 0:
            mx = mn = None
        elif n_nan[k] == 0:  # no NaN: max and mean are nanmax and nanmean, bit for bit
            mx, mn = float(sp.max()), float(sp.mean())
        else:
            mx, mn = float(np.nanmax(sp)), float(np.nanmean(sp))
        out.append(
            {
                "drifter": str(names[who[k]]),
                "start": start[k],
                "end": end[k],
                "duration_s": dur[k],
                "samples": j - i,
                "max_speed_m_s": mx,
                "mean_speed_m_s": mn,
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
    used = seg_in >= 0
    tr = _validated(df, use=used, what="surfing input")
    t_ns, names, blocks = tr.t_ns, tr.names, tr.starts
    n = len(df)
    if n > 1 and not used.all():  # (with every row used, the validation checked this already)
        back = np.diff(t_ns) <= 0
        back[blocks[1:] - 1] = False  # the first row of the next drifter
        if back.any():
            raise SchemaError("surfing input: times not strictly increasing within a drifter; "
                              "run `driftproc gaps` first")
    starts, stops = _segment_bounds(seg_in, blocks, what="surfing input")
    e = df["easting"].to_numpy(dtype=float)
    n_ = df["northing"].to_numpy(dtype=float)
    t_s = (t_ns - (t_ns[0] if t_ns.size else 0)) / _NS
    d_s = np.diff(t_s)  # shared by the interval of every segment and of every drifter
    R = frame_rotation(float(shore_normal_deg)) if onshore and shore_normal_deg is not None else None
    long_seg = (stops - starts) >= 2
    sa, sb = starts[long_seg], stops[long_seg]
    if sa.size:
        # per segment only its interval and the window sizes; the arithmetic runs over all
        # segments at once (a long record has hundreds: one call each cost 0.4 s at 1e6 rows)
        dts = _segment_intervals(t_s, d_s, sa, sb)
        half = np.maximum(np.rint(window_s / (2.0 * dts)).astype(np.int64), 1)
        min_samples = np.ceil(min_duration_s / dts - 1e-9).astype(np.int64)
        margins = np.rint(margin_s / dts).astype(np.int64)
        # the speed matters only above the threshold and in the events: exact there
        speed_all, surf = _segments_surf(e, n_, t_s, sa, sb, half, min_samples, margins, thr, R, exact_speed=False)
    else:
        speed_all, surf = np.full(n, np.nan), np.zeros(n, bool)

    # physics ceilings: faster than any bore is a spike, longer than any bore ride is transport
    ea, eb = event_bounds(surf)
    not_surfing = []
    drop_idx = _ranges(ea, eb)  # samples removed from the positions (surfing or not drift)
    bad = np.zeros(ea.size, bool)
    if ea.size:
        dur = (t_ns[eb - 1] - t_ns[ea]) / _NS - 2.0 * margin_s  # the run above threshold, without margins
        # fast: a finite window speed above the ceiling inside the event (its rows [ea, eb)).
        # (Before 2026-12-17 the span ran on to the next event's start, so a glitch between
        # events, even in another segment or drifter, made the event before it a "spike".)
        over = np.flatnonzero(speed_all > max_speed_m_s)
        over = over[np.isfinite(speed_all[over])]
        fast = np.searchsorted(over, eb) > np.searchsorted(over, ea)
        long_ = dur > max_duration_s
        bad = fast | long_
        if bad.any():
            recs = _event_records(ea[bad], eb[bad], t_ns, speed_all, names, blocks)
            for r, lg in zip(recs, long_[bad], strict=True):
                r["kind"] = "transport" if lg else "spike"
                r["why"] = (f"{r['duration_s'] - 2 * margin_s:.0f} s above {thr:g} m/s, longer than a bore "
                            "ride "
                            f"(max_duration_s {max_duration_s:g} s)" if lg else
                            f"window speed {r['max_speed_m_s']:.1f} m/s above the bore-speed ceiling "
                            f"(max_speed_m_s {max_speed_m_s:g} m/s)")
                not_surfing.append(r)
            surf[_ranges(ea[bad], eb[bad])] = False  # what stays is surfing
    sa_ev, sb_ev = ea[~bad], eb[~bad]  # the surfing events (whole runs of `surf`)

    pos_cols = tr.pos_cols
    interp_in = df["interpolated"].to_numpy(dtype=bool)
    # holes to reopen: surfing samples, and the filled samples of any dropout run that
    # touches a surfing run (they were interpolated from positions that may be surfing)
    hole = np.union1d(drop_idx, np.flatnonzero(interp_in))
    hole = hole[used[hole]]
    rehole = drop_idx
    if hole.size and drop_idx.size:
        run0 = np.flatnonzero(np.r_[True, np.diff(hole) != 1])  # first of each run of consecutive rows
        run_len = np.diff(np.r_[run0, hole.size])
        dropped = np.zeros(n, bool)
        dropped[drop_idx] = True
        touched = np.add.reduceat(dropped[hole], run0, dtype=np.int64) > 0
        rehole = np.union1d(drop_idx, hole[np.repeat(touched, run_len)])
    good_all = used.copy()
    good_all[rehole] = False
    not_good = np.flatnonzero(~good_all)
    new_seg = np.full(n, -1, np.int32)
    new_interp = interp_in & good_all
    pos_in = [df[c].to_numpy(dtype=float) for c in pos_cols]
    refills = []  # (rows, positions) of the holes refilled
    events = []
    per = {}
    for name, A, B in zip(names, blocks.tolist(), tr.stops.tolist()):
        # this drifter's part of each surfing event
        lo = np.maximum(sa_ev, A)
        hi = np.minimum(sb_ev, B)
        inb = lo < hi
        ev = _event_records(lo[inb], hi[inb], t_ns, speed_all, names, blocks)
        events.extend(ev)
        per[str(name)] = {
            "events": len(ev),
            "surfing_samples": int(np.sum(hi[inb] - lo[inb])),
            "surfing_s": float(sum(x["duration_s"] for x in ev)),
        }
        good = A + np.flatnonzero(good_all[A:B])
        if good.size == 0:
            continue
        dt = _interval_of_diffs(d_s[A : B - 1], scratch=False) if B - A > 1 else 1.0
        max_missing = int(np.floor(max_gap_s / dt + 1e-9))
        # grid slots: the table is gridded (fill_gaps), so the rows of an input segment are
        # consecutive slots; counted by row, not from the times, whose interval found again
        # here can differ from the one the gaps stage used on an irregular log (8 s there, 9 s
        # here: two fixes then fell into one slot).  Never join across the gap stage's splits:
        # each input segment moves further along the slot axis than any hole could bridge.
        sr = seg_in[A:B]
        k_all = np.arange(B - A, dtype=np.int64)
        k_all += np.maximum(sr, 0) * (B - A + max_missing + 2)
        k_good = k_all[good - A]
        s_, e_ = split_runs(k_good, max_missing=max_missing)
        # segment of each good row: the run split_runs put its slot in
        run = np.zeros(good.size, np.int32)
        np.cumsum(np.diff(k_good) - 1 > max_missing, out=run[1:])
        new_seg[good] = run
        # the other rows: in a run when their slot lies inside one (a hole short enough to refill)
        other = not_good[np.searchsorted(not_good, A) : np.searchsorted(not_good, B)]
        k_other = k_all[other - A]
        i = np.searchsorted(s_, k_other, side="right") - 1
        inside = (i >= 0) & (k_other <= e_[np.maximum(i, 0)]) & (sr[other - A] >= 0)
        refill = other[inside]
        if refill.size:  # interpolate only the reopened holes that are short enough
            new_seg[refill] = i[inside].astype(np.int32)
            vals = np.column_stack([p[good] for p in pos_in])
            refills.append((refill, interpolate_slots(k_good, vals, k_other[inside], method=method, starts=s_,
                                                      ends=e_)))
            new_interp[refill] = True
        per[str(name)]["segments"] = int(s_.size)
        del good, k_all, k_good, run, sr
    # the per-row temporaries (~40 MB at 1e6 rows) go before the new position columns are made:
    # those reuse their memory instead of faulting in fresh pages
    n_outside = int(np.sum(seg_in < 0))
    del t_s, d_s, speed_all, good_all, seg_in
    new_pos = [np.array(p, dtype=float) for p in pos_in]  # non-surfing samples unchanged, bit for bit
    for j, p in enumerate(new_pos):
        p[not_good] = np.nan
        for rows_, filled in refills:
            p[rows_] = filled[:, j]
    new_cols = {"surfing": surf, **dict(zip(pos_cols, new_pos)), "segment": new_seg, "interpolated": new_interp}
    # one new frame: the input's other columns shared copy-on-write, as a shallow copy shares them
    # (assigning the columns one by one into a shallow copy cost 10-20 ms at 1e6 rows)
    out = assemble(df, new_cols)
    dropped_seg = new_seg[drop_idx]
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
        "refilled_samples": int(np.sum(dropped_seg >= 0)),
        "removed_samples": int(np.sum(new_seg < 0) - n_outside),
        "drifters": per,
    }
    return out, report
