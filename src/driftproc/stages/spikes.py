"""Position spikes: fixes a drifter in the water cannot have taken.

A receiver sometimes writes a valid-looking fix (quality 1, normal HDOP)
tens of metres to kilometres from the truth: one fix, a short run, or the
first fixes after a re-acquisition.  Nothing in the sentence betrays it; the
kinematics do.  A drifter in the surfzone moves with the current (< 1 m/s),
oscillates with the waves (orbital excursions of about 1 m at 8-14 s) and is
carried shoreward by bores at ``sqrt(g (h + H))`` (2.5-5 m/s) for seconds, in
one direction.  None of these moves it away from its neighbours and back.

Detector (two passes, vectorised)
---------------------------------
1. **Leave and come back** (a Hampel filter with a physical threshold): the
   running median of easting and northing over a centred window of
   ``spike_window_s`` (31 s, in time, so a dropout does not stretch it) is
   the local track; a fix farther than ``spike_distance_m`` (15 m) from it is
   a spike.  A spike must leave its neighbours, so only the fixes within half
   a window of a step longer than ``spike_distance_m`` are tested (a few per
   cent of them; the others cannot be 15 m from the median of their
   window without such a step).  The median of a monotonic run is its centre value, so drift,
   surfing and any straight motion stay at distance ~0 however fast they are;
   wave motion and GPS error put a genuine fix within 2-5 m.  A run of up to
   about half the window (15 fixes at 1 Hz) is caught whole; at a gap's edge,
   where the window is one-sided, up to about a quarter.
2. **Jump and stay** (a re-acquisition): between consecutive remaining fixes,
   a step longer than ``spike_distance_m`` *and* faster than
   ``spike_speed_m_s`` (10 m/s: twice the fastest bore) is a jump.  The track
   on the shorter side of the jump, up to the next time gap
   (longer than ``gap_s``) or jump, is flagged when it lasts at most
   ``spike_max_s`` (60 s); a jump with long tracks on both sides is reported
   but nothing is flagged (no way to tell which side is right).

Flagged fixes get ``SPIKE`` (rejected by default), stay in the ingest table
and are treated as dropouts by the gap stage.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from driftproc.stages.window import median

__all__ = ["SpikeParams", "spike_mask", "running_median_time"]


@dataclass(frozen=True)
class SpikeParams:
    """Thresholds of the spike detector (module docstring; units in the names)."""

    spike_window_s: float = 31.0
    spike_distance_m: float = 15.0
    spike_speed_m_s: float = 10.0
    spike_max_s: float = 60.0
    gap_s: float = 5.0

    def __post_init__(self) -> None:
        for k, v in asdict(self).items():
            if not (isinstance(v, (int, float)) and np.isfinite(v) and v > 0):
                raise ValueError(f"spike parameter {k} must be a positive number, got {v!r}")


def _grid(t: np.ndarray, x: np.ndarray):
    """Slots of the fixes on a regular grid of their median interval, and ``x`` on the grid.

    Slots without a fix (dropouts) hold the straight line between the fixes
    either side.  None when the record is too sparse for a grid (more than
    four slots per fix).
    """
    dt = float(median(np.diff(t)))
    if not dt > 0:
        return None
    slot = np.rint((t - t[0]) / dt).astype(np.int64)
    n_slots = int(slot[-1]) + 1
    if n_slots > 4 * t.size:
        return None
    return dt, slot, np.interp(np.arange(n_slots, dtype=float), slot.astype(float), x)


def running_median_time(t_s: np.ndarray, x: np.ndarray, window_s: float, at=None) -> np.ndarray:
    """Running median of ``x`` over a centred window of ``window_s`` seconds of time.

    The fixes are put on a regular grid of their median interval (dropouts
    filled by the straight line across them), so a window is always
    ``window_s`` long in time and a dropout contributes the line across it,
    never fixes beyond it; near the ends the window shrinks.  ``at``: evaluate
    only at these fix indices.  A record too sparse for a grid uses pandas'
    time-based rolling median.

    >>> running_median_time(np.arange(5.0), np.array([0., 1., 90., 3., 4.]), 3.0).tolist()
    [0.0, 1.0, 3.0, 4.0, 4.0]
    """
    from driftproc.stages.window import median_at

    t = np.asarray(t_s, float)
    x = np.asarray(x, float)
    idx = np.arange(t.size) if at is None else np.asarray(at, np.int64)
    if t.size < 2:
        return x[idx].copy()
    g = _grid(t, x)
    if g is None:
        import pandas as pd  # a record too sparse for a grid only

        ix = pd.DatetimeIndex((t * 1e9).astype(np.int64).view("datetime64[ns]"))
        return (pd.Series(x, index=ix).rolling(pd.Timedelta(seconds=float(window_s)), center=True,
                                               min_periods=1, closed="both").median().to_numpy()[idx])
    dt, slot, grid = g
    return median_at(grid, max(int(round(window_s / dt)), 1) | 1, slot[idx])


def _median_near(t: np.ndarray, xs: tuple[np.ndarray, ...], window_s: float, idx: np.ndarray):
    """:func:`running_median_time` of each of ``xs`` at the fixes ``idx`` only (a few of many).

    The grid is built only over the slots the windows of ``idx`` cover (their
    union, each window widened by half a window so no window crosses the edge
    of a piece), which makes the cost proportional to ``len(idx)``, not to the
    record.  Same values as :func:`running_median_time`.
    """
    from driftproc.stages.window import median_at

    dt = float(median(np.diff(t)))
    slot = np.rint((t - t[0]) / dt).astype(np.int64)
    n_slots = int(slot[-1]) + 1
    k = max(int(round(window_s / dt)), 1) | 1
    h = k // 2
    if n_slots > 4 * t.size or k >= n_slots:
        return tuple(running_median_time(t, x, window_s, at=idx) for x in xs)
    c = slot[idx]
    lo = np.maximum(c - 2 * h, 0)
    hi = np.minimum(c + 2 * h, n_slots - 1)
    # union of the sorted intervals [lo, hi]: a new piece starts where lo passes every earlier hi
    prev_hi = np.maximum.accumulate(np.r_[-2, hi[:-1]])
    start = lo > prev_hi + 1
    piece = np.cumsum(start) - 1
    p_lo = lo[start]
    p_hi = np.maximum.reduceat(hi, np.flatnonzero(start))
    lengths = p_hi - p_lo + 1
    offs = np.r_[0, np.cumsum(lengths)[:-1]]
    slots = np.repeat(p_lo - offs, lengths) + np.arange(int(lengths.sum()))
    pos = offs[piece] + (c - p_lo[piece])
    out = []
    for x in xs:  # easting, northing
        vals = np.interp(slots.astype(float), slot.astype(float), np.asarray(x, float))
        # a window never reaches across a piece's edge (2 h of margin inside it) except at the
        # record's own ends, where median_at shrinks it as running_median_time does
        out.append(median_at(vals, k, pos))
    return tuple(out)


def spike_mask(t_s, e, n, params: SpikeParams | None = None):
    """Spikes among the fixes of one drifter (in-water fixes, in time order).

    Parameters
    ----------
    t_s : ndarray
        Strictly increasing times, s.
    e, n : ndarray
        Easting, northing, m.
    params : SpikeParams, optional

    Returns
    -------
    spike : ndarray of bool
    events : list of dict
        One per spike run: ``start``/``end`` indices (inclusive), ``kind``
        (``"spike"`` or ``"jump"``), ``offset_m`` (largest distance from the
        local track, or the jump length) and, for a jump not flagged,
        ``flagged`` False.

    Examples
    --------
    >>> t = np.arange(120.0)
    >>> e = 0.3 * t
    >>> e[50] += 400.0                      # one fix 400 m off
    >>> e[80:83] += 60.0                    # a run of three
    >>> s, ev = spike_mask(t, e, np.zeros_like(e))
    >>> np.flatnonzero(s).tolist(), [x["kind"] for x in ev]
    ([50, 80, 81, 82], ['spike', 'spike'])
    """
    p = params or SpikeParams()
    t = np.asarray(t_s, float)
    e = np.asarray(e, float)
    n = np.asarray(n, float)
    m = t.size
    spike = np.zeros(m, bool)
    if m < 3:
        return spike, []
    # candidates: fixes within half a window of a step longer than spike_distance_m (a spike
    # must leave its neighbours); only they are tested against the running median
    dx, dy = np.diff(e), np.diff(n)
    big = dx * dx + dy * dy > p.spike_distance_m**2  # squared: np.hypot is 10x slower on 1e6 steps
    jump_at = np.flatnonzero(big)
    dist = np.zeros(m)
    if jump_at.size:
        half = p.spike_window_s / 2
        lo = np.searchsorted(t, t[jump_at] - half, "left")
        hi = np.searchsorted(t, t[jump_at + 1] + half, "right")
        d = np.zeros(m + 1, np.int64)
        np.add.at(d, lo, 1)
        np.add.at(d, hi, -1)
        cand = np.flatnonzero(np.cumsum(d[:-1]) > 0)
        me, mn = _median_near(t, (e, n), p.spike_window_s, cand)
        dist[cand] = np.hypot(e[cand] - me, n[cand] - mn)
    spike = dist > p.spike_distance_m
    events = []
    d = np.diff(np.r_[0, spike.astype(np.int8), 0])
    for a, b in zip(np.flatnonzero(d == 1), np.flatnonzero(d == -1)):  # a handful per day
        events.append({"start": int(a), "end": int(b - 1), "kind": "spike",
                       "offset_m": float(np.max(dist[a:b]))})
    # pass 2: jumps between consecutive remaining fixes
    ok = np.flatnonzero(~spike)
    if ok.size >= 2:
        sx, sy = np.diff(e[ok]), np.diff(n[ok])
        step2 = sx * sx + sy * sy
        dt = np.diff(t[ok])
        fast = (step2 > p.spike_distance_m**2) & (step2 > (p.spike_speed_m_s * dt) ** 2)
        step = np.sqrt(step2)
        jumps = np.flatnonzero(fast)  # jump between ok[j] and ok[j+1]
        if jumps.size:
            breaks = np.flatnonzero(dt > p.gap_s)  # gap between ok[j] and ok[j+1]
            cuts = np.unique(np.r_[breaks, jumps])
            for j in jumps:  # a few per day at most
                k = np.searchsorted(cuts, j)
                left0 = ok[cuts[k - 1] + 1] if k > 0 else ok[0]
                right1 = ok[cuts[k + 1]] if k + 1 < cuts.size else ok[-1]
                left = (left0, ok[j])
                right = (ok[j + 1], right1)
                dl, dr = t[left[1]] - t[left[0]], t[right[1]] - t[right[0]]
                side = left if dl <= dr else right
                flagged = min(dl, dr) <= p.spike_max_s
                if flagged:
                    sel = np.arange(side[0], side[1] + 1)
                    spike[sel[~spike[sel]]] = True
                events.append({"start": int(side[0]), "end": int(side[1]), "kind": "jump",
                               "offset_m": float(step[j]), "flagged": bool(flagged)})
    return spike, events
