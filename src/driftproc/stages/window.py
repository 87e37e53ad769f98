"""Deployment windows: which fixes of a logger's day were taken with the drifter in the water.

A logger records from switch-on to switch-off: on land, in a car, carried to
the water, drifting (possibly several times: relaunches), carried back.  Only
the drift is a measurement of the current.  The windows come either from the
field team's deployment sheet (:mod:`driftproc.io.sheet`) or from the
automatic detection here; fixes outside every window of their drifter get
the ``OUT_OF_WATER`` flag (rejected by default) in ingest.

Automatic in-water detection
----------------------------
It classifies each accepted fix from the kinematics of the track alone, with
thresholds that follow from the physics of surfzone drift (a physical
oceanographer's reading of the track):

1. **Robust positions.**  Easting and northing are replaced by their running
   median over ``smooth_s`` (11 s): a spike of up to 5 fixes does not move
   it, steady motion passes unchanged (the median of a monotonic run is its
   centre value).
2. **Net speed** over a centred window of ``speed_window_s`` (60 s),
   ``v60 = |P(t + 30 s) - P(t - 30 s)| / 60 s``.  Wave orbital motion
   (excursions of about 1 m at 8-14 s) and GPS error (1-2 m, 90 s correlation)
   contribute below 0.1 m/s; a surfzone current, 0.1-1 m/s.  A bore carries a
   drifter at ``sqrt(g (h + H))`` (2.5-5 m/s) for 5-20 s only, i.e. 15-100 m,
   which raises ``v60`` by at most about 1.7 m/s.
3. **Vehicle**: ``v60 >= vehicle_speed_m_s`` (3 m/s) for at least
   ``vehicle_min_s`` (20 s) of window centres.  No current and no walker
   moves at that speed for a minute, and no bore lasts a minute; a shorter
   run is a spike that reached a window end, not a drive.  Each
   such window is cut whole (the fixes within 30 s of a detected centre): a
   drift that starts straight off a moving boat loses its first ~45 s.
4. **Walking / carried**: ``walk_speed_m_s <= v60 < vehicle_speed_m_s``
   (1.0 m/s: above the 0.5-0.8 m/s of surfzone rip necks, at the slow end of
   the 1.0-1.5 m/s at which people walk and wade), a straight path,
   ``v60 / mean(v10) >= walk_straightness`` (0.8; ``v10`` is the net speed
   over 10 s), and a steady one, ``std(v10) / mean(v10) <=
   walk_unsteadiness`` (0.3), over the 60 s, sustained for at least
   ``walk_min_s`` (30 s).  A walk is straight and steady at every scale; a
   drift meanders with eddies and infragravity motion and is kicked by
   bores (a 5-s burst at 4 m/s in a 0.5 m/s drift makes the 10-s speed vary
   by more than half its mean).  Because a 60-s window sees only part of a
   walk near its ends, each walking run is widened by
   ``30 s x (2 walk_speed / v_walk - 1) + 5 s`` (the part of the window a
   walk at the run's median speed ``v_walk`` needs to reach the threshold).
5. **Stationary (on land)**: the RMS distance of the robust positions from
   their mean over ``still_window_s`` (300 s) is at most ``still_radius_m``
   (5 m): the scatter of the GPS error alone (1.2-2 m per axis) and no net
   displacement.  A drifter in the water moves: at 0.05 m/s, the slowest
   surfzone drift worth measuring, it covers 15 m in 5 min (an RMS distance of
   4.3 m with the GPS error), and wave motion adds to it.  Every fix inside a
   stationary window is cut, except, at either end of a stationary run, the
   fixes farther than ``2 still_radius_m`` from the run's median position
   (the first metres of a departure that a 5-min window still passes).
6. **Still at either end of a drift**: a kept run whose first (or last)
   robust positions stay within ``end_radius_m`` (3 m) of its first (last)
   one for at least ``end_still_s`` (20 s) starts (ends) with the logger
   held at the water's edge or lying on the sand before the pick-up: those
   fixes are cut as stationary.  A drift moving at 0.15 m/s or more leaves
   3 m within 20 s.
7. **Too short to be a deployment**: what remains between cuts is kept only
   if it lasts at least ``min_drift_s`` (300 s); shorter remnants are the
   seconds between a stop and a walk, a car park crawl, a pick-up.

The kept runs become the drifter's windows ``[first fix, last fix]`` and
every cut is reported with its start, end, kind (``vehicle``, ``walking``,
``stationary``, ``short``) and why (the measured value against the
threshold).  Everything is vectorised (a running median, cumulative sums,
``searchsorted`` windows, evaluated every 5 s and carried to every fix);
the only Python loops are over drifters and over the handful of cut runs.
Thresholds and their measured effect: docs/processing.md, "Deployment windows".
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from driftproc._runs import true_runs

__all__ = ["WindowParams", "in_water_mask", "mask_to_windows", "windows_to_mask", "KINDS"]

_NS = 1_000_000_000
#: cut kinds, by their code in the label array (0 = kept)
KINDS = {1: "stationary", 2: "walking", 3: "vehicle", 4: "short", 5: "stationary"}


@dataclass(frozen=True)
class WindowParams:
    """Thresholds of the automatic in-water detection (module docstring; units in the names)."""

    smooth_s: float = 11.0
    speed_window_s: float = 60.0
    step_s: float = 10.0
    vehicle_speed_m_s: float = 3.0
    vehicle_min_s: float = 20.0
    walk_speed_m_s: float = 1.0
    walk_straightness: float = 0.8
    walk_unsteadiness: float = 0.3
    walk_min_s: float = 30.0
    still_window_s: float = 300.0
    still_radius_m: float = 3.5
    end_radius_m: float = 3.0
    end_still_s: float = 20.0
    min_drift_s: float = 300.0

    def __post_init__(self) -> None:
        for k, v in asdict(self).items():
            if not (isinstance(v, (int, float)) and np.isfinite(v) and v > 0):
                raise ValueError(f"window parameter {k} must be a positive number, got {v!r}")
        if self.walk_speed_m_s >= self.vehicle_speed_m_s:
            raise ValueError("walk_speed_m_s must be below vehicle_speed_m_s")
        if self.walk_straightness > 1:
            raise ValueError(f"walk_straightness is a ratio <= 1, got {self.walk_straightness}")

    @classmethod
    def keys(cls) -> tuple[str, ...]:
        return tuple(cls.__dataclass_fields__)


def _bounds(t: np.ndarray, half: float) -> tuple[np.ndarray, np.ndarray]:
    """Index of the first fix at or after ``t - half`` and of the last at or before ``t + half``."""
    return np.searchsorted(t, t - half, "left"), np.searchsorted(t, t + half, "right") - 1


def _net_speed(t, e, n, half):
    lo, hi = _bounds(t, half)
    span = t[hi] - t[lo]
    with np.errstate(invalid="ignore", divide="ignore"):
        de, dn = e[hi] - e[lo], n[hi] - n[lo]
        v = np.sqrt(de * de + dn * dn) / span
    return np.where(span >= half, v, np.nan), lo, hi


def _window_mean(x: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """Mean of ``x`` over index windows [lo, hi] (NaN ignored), by cumulative sums."""
    ok = np.isfinite(x)
    cs = np.r_[0.0, np.cumsum(np.where(ok, x, 0.0))]
    cn = np.r_[0, np.cumsum(ok)]
    cnt = cn[hi + 1] - cn[lo]
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(cnt > 0, (cs[hi + 1] - cs[lo]) / cnt, np.nan)


def _dilate(centre: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """True at every index inside the window [lo, hi] of any true ``centre``."""
    d = np.zeros(centre.size + 1, np.int64)
    np.add.at(d, lo[centre], 1)
    np.add.at(d, hi[centre] + 1, -1)
    return np.cumsum(d[:-1]) > 0


def median(a) -> Any:
    """``np.median`` of a 1-D array, the same value, without importing ``numpy.ma``.

    ``np.median`` imports ``numpy.ma`` for its NaN check (20-25 ms of a 0.5-s command);
    here the order statistics come from the same ``np.partition`` and the middle two are
    averaged as ``np.mean`` does (``(0.0 + a + b) / 2``); NaN when the array holds one.  Empty
    or non-float input goes to ``np.median``.

    >>> median(np.array([3.0, 1.0, 2.0, 10.0])), median(np.array([1.0, np.nan]))
    (np.float64(2.5), np.float64(nan))
    """
    a = np.asarray(a)
    n = a.size
    if n == 0 or a.dtype.kind != "f" or a.ndim != 1:
        return np.median(a)
    h = n // 2
    part = np.partition(a, [h - 1, h, n - 1] if n % 2 == 0 else [h, n - 1])
    if np.isnan(part[-1]):
        return part[-1]
    # np.mean sums from +0.0 (so a median of -0.0 values is +0.0), then divides by the count
    return (0.0 + part[h - 1] + part[h]) / 2 if n % 2 == 0 else (0.0 + part[h]) / 1


def median_at(x: np.ndarray, k: int, idx: np.ndarray) -> np.ndarray:
    """Centred running median of ``x`` over ``k`` samples (odd), evaluated at indices ``idx`` only.

    Near the ends the window shrinks symmetrically to the samples there are.

    >>> median_at(np.array([0., 1., 2., 500., 4., 5., 6.]), 3, np.arange(7)).tolist()
    [0.0, 1.0, 2.0, 4.0, 5.0, 5.0, 6.0]
    """
    from numpy.lib.stride_tricks import sliding_window_view

    x = np.asarray(x, float)
    idx = np.asarray(idx, np.int64)
    n = x.size
    k = max(int(k), 1) | 1
    h = k // 2
    out = np.empty(idx.size)
    inner = (idx >= h) & (idx < n - h)
    if inner.any() and n >= k:
        win = sliding_window_view(x, k)[idx[inner] - h]
        out[inner] = np.partition(win, h, axis=1)[:, h]
    for j in np.flatnonzero(~inner):  # at most k indices at the two ends
        i = int(idx[j])
        r = min(i, n - 1 - i, h)
        out[j] = median(x[i - r: i + r + 1])
    return out


def robust_positions(t_s, e, n, *, smooth_s: float = 11.0, at=None) -> tuple[np.ndarray, np.ndarray]:
    """Running median of easting and northing over about ``smooth_s`` seconds (odd sample count).

    The window counts samples (``smooth_s`` divided by the median interval);
    at either end it shrinks.  ``at``: evaluate only at these indices.

    >>> e = np.array([0., 1., 2., 500., 4., 5., 6.])
    >>> robust_positions(np.arange(7.0), e, e, smooth_s=3)[0].tolist()
    [0.0, 1.0, 2.0, 4.0, 5.0, 5.0, 6.0]
    """
    t = np.asarray(t_s, float)
    dt = float(median(np.diff(t))) if t.size > 1 else 1.0
    k = max(int(round(smooth_s / max(dt, 1e-3))), 1) | 1
    idx = np.arange(t.size) if at is None else np.asarray(at)
    return median_at(e, k, idx), median_at(n, k, idx)


def in_water_mask(t_s, e, n, params: WindowParams | None = None):
    """Classify the fixes of one drifter as drift (kept) or not (cut).

    Parameters
    ----------
    t_s : ndarray
        Strictly increasing times, s.
    e, n : ndarray
        Easting, northing, m (accepted fixes only).
    params : WindowParams, optional

    Returns
    -------
    keep : ndarray of bool
        True for fixes judged in the water.
    label : ndarray of int8
        0 kept, else the cut kind's code in :data:`KINDS`.
    cuts : list of dict
        One per run of one kind: ``start``/``end`` indices (inclusive), ``kind``
        and ``why`` (the measured value against its threshold).

    Examples
    --------
    Ten minutes on a table, then twenty minutes drifting at 0.3 m/s:

    >>> rng = np.random.default_rng(0)
    >>> t = np.arange(1800.0)
    >>> e = np.where(t < 600, 0.0, 0.3 * (t - 600)) + rng.normal(0, 1.5, t.size)
    >>> keep, label, cuts = in_water_mask(t, e, np.zeros_like(e))
    >>> int(t[keep][0]) in range(600, 640), [c["kind"] for c in cuts]
    (True, ['stationary'])
    """
    p = params or WindowParams()
    t_full = np.asarray(t_s, float)
    m_full = t_full.size
    if m_full < 3:
        return np.ones(m_full, bool), np.zeros(m_full, np.int8), []
    # the features live on scales of 10 s and more: evaluate them on every `dec`-th robust
    # position (about one per 5 s), then carry each fix's label from its sample
    dt = float(median(np.diff(t_full)))
    dec = max(int(round(5.0 / max(dt, 1e-3))), 1)
    sub = np.arange(0, m_full, dec)
    if sub[-1] != m_full - 1:
        sub = np.r_[sub, m_full - 1]
    pe, pn = robust_positions(t_full, e, n, smooth_s=p.smooth_s, at=sub)
    t = t_full[sub]
    m = t.size
    label = np.zeros(m, np.int8)
    half = p.speed_window_s / 2
    v60, lo60, hi60 = _net_speed(t, pe, pn, half)
    v10, _, _ = _net_speed(t, pe, pn, p.step_s / 2)
    path = _window_mean(v10, lo60, hi60)
    path2 = _window_mean(v10 * v10, lo60, hi60)
    with np.errstate(invalid="ignore", divide="ignore"):
        straight = v60 / path
        unsteady = np.sqrt(np.maximum(path2 - path * path, 0.0)) / path
    # stationary: RMS distance from the window mean (cumulative sums about a reference point)
    lo_s, hi_s = _bounds(t, p.still_window_s / 2)
    de, dn = pe - pe[0], pn - pn[0]
    me, mn = _window_mean(de, lo_s, hi_s), _window_mean(dn, lo_s, hi_s)
    ve = _window_mean(de * de, lo_s, hi_s) - me * me
    vn = _window_mean(dn * dn, lo_s, hi_s) - mn * mn
    rad = np.sqrt(np.maximum(ve + vn, 0.0))
    full_s = (t[hi_s] - t[lo_s]) >= p.still_window_s / 2
    still_c = full_s & (rad <= p.still_radius_m)
    veh_c = np.nan_to_num(v60, nan=0.0) >= p.vehicle_speed_m_s
    walk_c = ((np.nan_to_num(v60, nan=0.0) >= p.walk_speed_m_s) & ~veh_c
              & (np.nan_to_num(straight, nan=0.0) >= p.walk_straightness)
              & (np.nan_to_num(unsteady, nan=np.inf) <= p.walk_unsteadiness))

    # a vehicle is a *sustained* speed: a centre run shorter than vehicle_min_s is a spike that
    # got through the running median into a window end, or a burst, not a drive
    va, vb = true_runs(veh_c)
    for a, b in zip(va, vb):  # a few runs per day
        if t[b - 1] - t[a] < p.vehicle_min_s:
            veh_c[a:b] = False
    still = _dilate(still_c, lo_s, hi_s)
    # a window that passes the test may end in the first metres of a departure: trim each
    # stationary run at either end to the fixes within 2 still_radius_m of its median position
    sa_, sb_ = true_runs(still)
    for a, b in zip(sa_, sb_):  # a few runs per day
        core = still_c[a:b]
        ce, cn = median(pe[a:b][core]), median(pn[a:b][core])
        near = np.flatnonzero(np.hypot(pe[a:b] - ce, pn[a:b] - cn) <= 2 * p.still_radius_m)
        if near.size:
            still[a: a + near[0]] = False
            still[a + near[-1] + 1: b] = False
    veh = _dilate(veh_c, lo60, hi60)
    walk = np.zeros(m, bool)
    wa, wb = true_runs(walk_c)
    for a, b in zip(wa, wb):  # walking runs: a few per day
        if t[b - 1] - t[a] < p.walk_min_s:
            continue
        v_walk = float(np.nanmedian(v60[a:b]))
        pad = float(np.clip(half * (2 * p.walk_speed_m_s / v_walk - 1), 0.0, half)) + 5.0
        i0 = np.searchsorted(t, t[a] - pad, "left")
        i1 = np.searchsorted(t, t[b - 1] + pad, "right")
        walk[i0:i1] = True
    label[still] = 1
    label[walk] = 2
    label[veh] = 3
    # ends of a kept run where the logger sits still (lying on the sand before the pick-up,
    # held at the water's edge): the fixes within end_radius_m of the run's first (last)
    # robust position, when they last at least end_still_s
    ka, kb = true_runs(label == 0)
    if (label != 0).any():
        for a, b in zip(ka, kb):  # a few kept runs per day
            for first in (True, False):
                seg = slice(a, b) if first else slice(b - 1, a - 1 if a > 0 else None, -1)
                xe, xn = pe[seg], pn[seg]
                far = np.flatnonzero(np.hypot(xe - xe[0], xn - xn[0]) > p.end_radius_m)
                k = far[0] if far.size else xe.size
                tt = t[seg]
                if k >= 2 and abs(tt[k - 1] - tt[0]) >= p.end_still_s:
                    if first:
                        label[a: a + k] = 5
                    else:
                        label[b - k: b] = 5
    # remnants between cuts too short to be a deployment
    ka, kb = true_runs(label == 0)
    if (label != 0).any():  # a record with no cut at all is left whole, however short
        # (codes 1-5; 5: a still end of a drift)
        for a, b in zip(ka, kb):
            if t[b - 1] - t[a] < p.min_drift_s:
                label[a:b] = 4
    # back to every fix: each takes the label of the nearest evaluated sample at or before it
    j = np.minimum(np.arange(m_full) // dec, sub.size - 1)
    label_full = label[j]
    keep = label_full == 0
    cuts = []
    chg = np.flatnonzero(np.diff(label_full) != 0) + 1
    starts = np.r_[0, chg]
    ends = np.r_[chg, m_full]
    for a, b in zip(starts, ends):  # one record per cut run
        k = int(label_full[a])
        if k == 0:
            continue
        sa, sb = j[a], j[b - 1] + 1
        dur = float(t_full[b - 1] - t_full[a])
        if k == 3:
            why = (f"net speed {np.nanmax(v60[sa:sb]):.1f} m/s over {p.speed_window_s:g} s "
                   f">= {p.vehicle_speed_m_s:g} m/s (no current or bore lasts that long)")
        elif k == 2:
            sel = walk_c[sa:sb]
            vv = float(np.nanmedian(v60[sa:sb][sel])) if sel.any() else float(np.nanmedian(v60[sa:sb]))
            ss = float(np.nanmedian(straight[sa:sb][sel])) if sel.any() else float("nan")
            why = (f"straight ({ss:.2f} >= {p.walk_straightness:g}), steady run at {vv:.2f} m/s "
                   f">= {p.walk_speed_m_s:g} m/s: walked or carried")
        elif k == 5:
            end = "first" if b < m_full and label_full[b] == 0 else "last"
            why = (f"within {p.end_radius_m:g} m of the drift's {end} "
                   f"position for {dur:.0f} s (>= {p.end_still_s:g} s): held or lying still")
        elif k == 1:
            why = (f"position scatter {np.nanmin(rad[sa:sb]):.1f} m RMS over "
                   f"{p.still_window_s:g} s <= {p.still_radius_m:g} m (GPS error only)")
        else:
            why = f"{dur:.0f} s between cuts, shorter than the {p.min_drift_s:g} s a deployment lasts"
        cuts.append({"start": int(a), "end": int(b - 1), "kind": KINDS[k], "why": why})
    return keep, label_full, cuts


def mask_to_windows(t_ns: np.ndarray, keep: np.ndarray, *, max_gap_s: float | None = None) -> np.ndarray:
    """Windows ``[first, last]`` (int64 ns, shape (k, 2)) of the runs of kept fixes.

    With ``max_gap_s``, a run is also split where consecutive fixes are more
    than that apart (the logger was off in between).
    """
    keep = np.asarray(keep, bool)
    if max_gap_s is not None and keep.size > 1:
        t_ns = np.asarray(t_ns, np.int64)
        brk = np.flatnonzero(np.diff(t_ns) > max_gap_s * _NS)  # split between brk and brk + 1
        if brk.size:
            # insert a False between the two fixes of each long gap
            keep = np.insert(keep, brk + 1, False)
            t_ns = np.insert(t_ns, brk + 1, t_ns[brk])
    a, b = true_runs(keep)
    return np.column_stack([t_ns[a], t_ns[b - 1]]).astype(np.int64) if a.size else np.zeros((0, 2), np.int64)


def windows_to_mask(t_ns: np.ndarray, windows: np.ndarray) -> np.ndarray:
    """True where a time lies in one of the (sorted, disjoint) windows ``[start, end]`` (ns)."""
    t_ns = np.asarray(t_ns, np.int64)
    if len(windows) == 0:
        return np.zeros(t_ns.size, bool)
    w = np.asarray(windows, np.int64)
    i = np.searchsorted(w[:, 0], t_ns, "right") - 1
    return (i >= 0) & (t_ns <= w[np.maximum(i, 0), 1])
