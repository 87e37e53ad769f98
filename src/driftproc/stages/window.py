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
3. **Vehicle**: ``v60 >= vehicle_speed_m_s`` (3 m/s).  No current and no
   walker moves at that speed for a minute, and no bore lasts a minute.  Each
   such window is cut whole (the fixes within 30 s of a detected centre).
4. **Walking / carried**: ``walk_speed_m_s <= v60 < vehicle_speed_m_s``
   (0.9 m/s: above the 0.6-0.8 m/s of strong rip necks, below the 1.0-1.5 m/s
   at which people walk and wade) *and* a straight path,
   ``v60 / mean(v10) >= walk_straightness`` (0.8; ``v10`` is the net speed
   over 10 s: a walk is straight and steady at every scale, a drift meanders
   with infragravity and eddy motion), sustained for at least ``walk_min_s``
   (30 s).  Because a 60-s window sees only part of a walk near its ends,
   each walking run is widened by ``30 s x (2 walk_speed / v_walk - 1) + 2 s``
   (the part of the window a walk at the run's median speed ``v_walk`` needs
   to reach the threshold).
5. **Stationary (on land)**: the RMS distance of the robust positions from
   their mean over ``still_window_s`` (300 s) is at most ``still_radius_m``
   (5 m): the scatter of the GPS error alone (1.2-2 m per axis) and no net
   displacement.  A drifter in the water moves: at 0.05 m/s, the slowest
   surfzone drift worth measuring, it covers 15 m in 5 min (an RMS distance of
   4.3 m with the GPS error), and wave motion adds to it.  Every fix inside a
   stationary window is cut.
6. **Too short to be a deployment**: what remains between cuts is kept only
   if it lasts at least ``min_drift_s`` (300 s); shorter remnants are the
   seconds between a stop and a walk, a car park crawl, a pick-up.

The kept runs become the drifter's windows ``[first fix, last fix]`` and
every cut is reported with its start, end, kind (``vehicle``, ``walking``,
``stationary``, ``short``) and why (the measured value against the
threshold).  Everything is vectorised (running medians, cumulative sums,
``searchsorted`` windows); the only Python loops are over drifters and over
the handful of cut runs.  Thresholds and their measured effect:
docs/processing.md, "Deployment windows".
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np
import pandas as pd

__all__ = ["WindowParams", "in_water_mask", "mask_to_windows", "windows_to_mask", "KINDS"]

_NS = 1_000_000_000
#: cut kinds, by their code in the label array (0 = kept)
KINDS = {1: "stationary", 2: "walking", 3: "vehicle", 4: "short"}


@dataclass(frozen=True)
class WindowParams:
    """Thresholds of the automatic in-water detection (module docstring; units in the names)."""

    smooth_s: float = 11.0
    speed_window_s: float = 60.0
    step_s: float = 10.0
    vehicle_speed_m_s: float = 3.0
    walk_speed_m_s: float = 0.9
    walk_straightness: float = 0.8
    walk_min_s: float = 30.0
    still_window_s: float = 300.0
    still_radius_m: float = 3.5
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
        v = np.hypot(e[hi] - e[lo], n[hi] - n[lo]) / span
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


def _runs(mask: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Start and (exclusive) end indices of the true runs of a boolean array."""
    d = np.diff(np.r_[0, mask.astype(np.int8), 0])
    return np.flatnonzero(d == 1), np.flatnonzero(d == -1)


def robust_positions(t_s, e, n, *, smooth_s: float = 11.0) -> tuple[np.ndarray, np.ndarray]:
    """Running median of easting and northing over about ``smooth_s`` seconds (odd sample count).

    >>> e = np.array([0., 1., 2., 500., 4., 5., 6.])
    >>> robust_positions(np.arange(7.0), e, e, smooth_s=3)[0].tolist()
    [0.5, 1.0, 2.0, 4.0, 5.0, 5.0, 5.5]
    """
    t = np.asarray(t_s, float)
    dt = float(np.median(np.diff(t))) if t.size > 1 else 1.0
    k = max(int(round(smooth_s / max(dt, 1e-3))), 1) | 1
    r = lambda x: pd.Series(x).rolling(k, center=True, min_periods=1).median().to_numpy()  # noqa: E731
    return r(np.asarray(e, float)), r(np.asarray(n, float))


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
    >>> int(t[keep][0]) in range(560, 640), [c["kind"] for c in cuts]
    (True, ['stationary'])
    """
    p = params or WindowParams()
    t = np.asarray(t_s, float)
    m = t.size
    label = np.zeros(m, np.int8)
    if m < 3:
        return np.ones(m, bool), label, []
    pe, pn = robust_positions(t, e, n, smooth_s=p.smooth_s)
    half = p.speed_window_s / 2
    v60, lo60, hi60 = _net_speed(t, pe, pn, half)
    v10, _, _ = _net_speed(t, pe, pn, p.step_s / 2)
    path = _window_mean(v10, lo60, hi60)
    with np.errstate(invalid="ignore", divide="ignore"):
        straight = v60 / path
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
              & (np.nan_to_num(straight, nan=0.0) >= p.walk_straightness))

    still = _dilate(still_c, lo_s, hi_s)
    veh = _dilate(veh_c, lo60, hi60)
    walk = np.zeros(m, bool)
    wa, wb = _runs(walk_c)
    for a, b in zip(wa, wb):  # walking runs: a few per day
        if t[b - 1] - t[a] < p.walk_min_s:
            continue
        v_walk = float(np.nanmedian(v60[a:b]))
        pad = float(np.clip(half * (2 * p.walk_speed_m_s / v_walk - 1), 0.0, half)) + 2.0
        i0 = np.searchsorted(t, t[a] - pad, "left")
        i1 = np.searchsorted(t, t[b - 1] + pad, "right")
        walk[i0:i1] = True
    label[still] = 1
    label[walk] = 2
    label[veh] = 3
    # remnants between cuts too short to be a deployment
    ka, kb = _runs(label == 0)
    if (label != 0).any():  # a record with no cut at all is left whole, however short
        for a, b in zip(ka, kb):
            if t[b - 1] - t[a] < p.min_drift_s:
                label[a:b] = 4
    keep = label == 0
    cuts = []
    chg = np.flatnonzero(np.diff(label) != 0) + 1
    starts = np.r_[0, chg]
    ends = np.r_[chg, m]
    for a, b in zip(starts, ends):  # one record per cut run
        k = int(label[a])
        if k == 0:
            continue
        dur = float(t[b - 1] - t[a])
        if k == 3:
            why = (f"net speed {np.nanmax(v60[a:b]):.1f} m/s over {p.speed_window_s:g} s "
                   f">= {p.vehicle_speed_m_s:g} m/s (no current or bore lasts that long)")
        elif k == 2:
            sel = walk_c[a:b]
            vv = float(np.nanmedian(v60[a:b][sel])) if sel.any() else float(np.nanmedian(v60[a:b]))
            ss = float(np.nanmedian(straight[a:b][sel])) if sel.any() else float("nan")
            why = (f"straight ({ss:.2f} >= {p.walk_straightness:g}) steady run at {vv:.2f} m/s "
                   f">= {p.walk_speed_m_s:g} m/s: walked or carried")
        elif k == 1:
            why = (f"position scatter {np.nanmin(rad[a:b]):.1f} m RMS over "
                   f"{p.still_window_s:g} s <= {p.still_radius_m:g} m (GPS error only)")
        else:
            why = f"{dur:.0f} s between cuts, shorter than the {p.min_drift_s:g} s a deployment lasts at least"
        cuts.append({"start": int(a), "end": int(b - 1), "kind": KINDS[k], "why": why})
    return keep, label, cuts


def mask_to_windows(t_ns: np.ndarray, keep: np.ndarray) -> np.ndarray:
    """Windows ``[first, last]`` (int64 ns, shape (k, 2)) of the runs of kept fixes."""
    a, b = _runs(np.asarray(keep, bool))
    return np.column_stack([t_ns[a], t_ns[b - 1]]).astype(np.int64) if a.size else np.zeros((0, 2), np.int64)


def windows_to_mask(t_ns: np.ndarray, windows: np.ndarray) -> np.ndarray:
    """True where a time lies in one of the (sorted, disjoint) windows ``[start, end]`` (ns)."""
    t_ns = np.asarray(t_ns, np.int64)
    if len(windows) == 0:
        return np.zeros(t_ns.size, bool)
    w = np.asarray(windows, np.int64)
    i = np.searchsorted(w[:, 0], t_ns, "right") - 1
    return (i >= 0) & (t_ns <= w[np.maximum(i, 0), 1])
