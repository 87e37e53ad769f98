"""Velocity and acceleration from positions by finite differences (paper section 4.2).

Centred differences, paper eqs. 34 and 42, per continuous segment, never across
a gap::

    u_k = (x_{k+1} - x_{k-1}) / (t_{k+1} - t_{k-1})                     (eq. 34)
    a_k = (x_{k+1} - 2 x_k + x_{k-1}) / dt^2                              (eq. 42)

(for slightly irregular times the acceleration uses the general three-point
formula ``2 [(x_{k+1} - x_k)/h_+ - (x_k - x_{k-1})/h_-] / (h_+ + h_-)``, which is
eq. 42 when ``h_+ = h_- = dt``).  The first and last sample of a segment have no
centred difference and get NaN.

The finite-differencing error (FDE) of centred differences grows toward Nyquist:
the estimate of a sinusoid of frequency f is multiplied by
``sin(2 pi f dt) / (2 pi f dt)`` (velocity, eq. 40: ``C(u) = 1 - sinc``) and by
``[sin(pi f dt) / (pi f dt)]^2`` (acceleration, eq. 44).  The ``"five_point"``
scheme (fourth-order stencils)::

    u_k = (-x_{k+2} + 8 x_{k+1} - 8 x_{k-1} + x_{k-2}) / (12 dt)
    a_k = (-x_{k+2} + 16 x_{k+1} - 30 x_k + 16 x_{k-1} - x_{k-2}) / (12 dt^2)

has gains ``(8 sin w - sin 2w) / (6 w)`` (velocity) and
``(16 sin^2(w/2) - sin^2 w) / (3 w^2)`` (acceleration) with ``w = 2 pi f dt``,
both ``1 + O(w^4)``; it falls back to centred differences one
sample from a segment end and gives NaN at the end samples.  After the 0.05 Hz
low-pass at 1 Hz (f dt <= 0.05) both schemes agree to better than 0.1 %; the
higher-order scheme matters only for lightly filtered data.

Velocity sources
----------------
``source="positions"`` (default, the paper's method) differences the
(filtered) positions as above.  ``source="doppler"`` uses the receiver's own
velocity, measured from the carrier's Doppler shift: UBX NAV-PVT ``velE``,
``velN`` (columns ``vel_e``, ``vel_n``) when present, else speed and course
over ground (NMEA RMC, ``sog``, ``cog``)::

    u_D = sog sin(cog),   v_D = sog cos(cog)        (cog clockwise from true north)

QC'd (:func:`doppler_qc`: no value, speed above ``max_speed_m_s``, a non-zero
value repeated exactly from the previous epoch (stale output), a spike further
than ``spike_mad`` scaled MADs of the segment from a 5-sample running median), the rejected
samples interpolated linearly in time within their segment (column
``doppler_filled``), then low-passed with the track's filter (the same
zero-phase Butterworth, cutoff and order as the filter stage,
:func:`driftproc.stages.filter.butter_lowpass`).  Its acceleration is the
centred difference of the velocity.

``source="fused"`` is a complementary filter (:func:`complementary_fusion`):
positions at the lowest frequencies (and the segment mean), Doppler above::

    u_F = u_D + L_c[u_P - u_D]

with ``u_P`` the differenced positions and ``L_c`` a zero-phase Butterworth
low-pass of order ``crossover_order`` at ``crossover_hz`` applied to the
difference after removing its segment mean (the mean is kept: the mean velocity
is the positions').  ``L_c`` has the real, zero-phase power gain
``G(f) = 1 / (1 + (f/f_c)^(2n))`` and ``1 - G`` reaches the Doppler, so both
sources keep unit total gain and no phase.  With independent errors of spectra
``S_P(f)`` (positions: the position-error spectrum times the differencing
gain, rising as f^2) and ``S_D(f)`` (Doppler, nearly white)::

    S_F(f) = G(f)^2 S_P(f) + (1 - G(f))^2 S_D(f)

which is at most ``S_P`` wherever ``(1 - G) S_D <= (1 + G) S_P``, i.e.
everywhere above the frequency ``f_x`` where ``S_P = S_D`` and, below it,
wherever ``G`` is close to 1.  So the crossover is chosen at or above ``f_x``:
``driftproc noise`` reports ``f_x`` for a stationary log with Doppler fields
(``doppler.crossover_hz``).  For stand-alone GPS with the paper's error model
(1.24 m / 1.98 m, tau = 90 s) and white Doppler noise of 3 cm/s, ``f_x`` is about
3e-4 Hz; on the three microSWIFT bench bursts (a receiver with 3-5 satellites,
Doppler error 0.2-0.7 m/s and red) the measured crossings are at or below
0.008 Hz (docs/waves.md).  The default ``crossover_hz = 0.01`` lies above all of
them: positions carry periods longer than 100 s, the Doppler everything above
0.02 Hz (``1 - G > 0.94`` there).
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from driftproc.errors import SchemaError
from driftproc.stages._assemble import assemble, empty_columns
from driftproc.stages.frame import velocity_to_local
from driftproc.stages.gaps import _segment_bounds, _validated

__all__ = [
    "centred_difference",
    "five_point_difference",
    "velocity",
    "doppler_east_north",
    "doppler_qc",
    "complementary_fusion",
    "doppler_fields",
    "SCHEMES",
    "SOURCES",
    "DEFAULT_CROSSOVER_HZ",
]

SCHEMES = ("centred", "five_point")
SOURCES = ("positions", "doppler", "fused")
#: default crossover of the positions/Doppler complementary filter, Hz (module docstring)
DEFAULT_CROSSOVER_HZ = 0.01
_NS = 1_000_000_000


def centred_difference(x, t_s):
    """Velocity and acceleration of one segment by centred differences (eqs. 34, 42).

    Parameters
    ----------
    x : array_like, shape (n,) or (n, m)
        Positions, m (one continuous segment, no gaps).
    t_s : array_like, shape (n,)
        Strictly increasing times, s.

    Returns
    -------
    u : ndarray
        Velocity, m/s; NaN at the first and last sample.
    a : ndarray
        Acceleration, m/s^2; NaN at the first and last sample.

    Examples
    --------
    >>> u, a = centred_difference([0.0, 1.0, 4.0, 9.0], [0.0, 1.0, 2.0, 3.0])
    >>> u.tolist(), a.tolist()
    ([nan, 2.0, 4.0, nan], [nan, 2.0, 2.0, nan])
    """
    x = np.asarray(x, dtype=float)
    t = np.asarray(t_s, dtype=float)
    if x.shape[0] != t.size:
        raise ValueError(f"x has {x.shape[0]} samples but t_s has {t.size}")
    if t.size > 1 and np.any(np.diff(t) <= 0):
        raise ValueError("t_s must be strictly increasing")
    u = np.full(x.shape, np.nan)
    a = np.full(x.shape, np.nan)
    if t.size < 3:
        return u, a
    hm = t[1:-1] - t[:-2]
    hp = t[2:] - t[1:-1]
    if x.ndim == 2:
        hm, hp = hm[:, None], hp[:, None]
    u[1:-1] = (x[2:] - x[:-2]) / (hp + hm)
    a[1:-1] = 2.0 * ((x[2:] - x[1:-1]) / hp - (x[1:-1] - x[:-2]) / hm) / (hp + hm)
    return u, a


def five_point_difference(x, dt_s: float):
    """Velocity and acceleration by fourth-order five-point stencils, regular sampling.

    Parameters
    ----------
    x : array_like, shape (n,) or (n, m)
        Positions, m, regularly sampled (one continuous segment).
    dt_s : float
        Sampling interval, s.

    Returns
    -------
    u, a : ndarray
        Velocity (m/s) and acceleration (m/s^2); centred three-point values one
        sample from each end, NaN at the end samples.

    Examples
    --------
    Exact for a quartic away from the ends (x = t^4, u = 4 t^3, a = 12 t^2):

    >>> u, a = five_point_difference(np.arange(6.0) ** 4, 1.0)
    >>> u[2:4].tolist(), a[2:4].tolist()
    ([32.0, 108.0], [48.0, 108.0])
    """
    x = np.asarray(x, dtype=float)
    if not (np.isfinite(dt_s) and dt_s > 0):
        raise ValueError(f"dt_s must be a positive interval in s, got {dt_s!r}")
    n = x.shape[0]
    u, a = centred_difference(x, np.arange(n) * float(dt_s))
    if n < 5:
        return u, a
    u[2:-2] = (-x[4:] + 8.0 * x[3:-1] - 8.0 * x[1:-3] + x[:-4]) / (12.0 * dt_s)
    a[2:-2] = (-x[4:] + 16.0 * x[3:-1] - 30.0 * x[2:-2] + 16.0 * x[1:-3] - x[:-4]) / (12.0 * dt_s**2)
    return u, a


def _centred_segments(columns, t_s, starts, stops, out=None):
    """:func:`centred_difference` of every segment ``[starts[q], stops[q])`` at once.

    Each output sample gets the same arithmetic as in a per-segment call (the formulas are
    elementwise over the whole table), then every sample that is not strictly inside a
    segment is set to NaN: one pass over the table instead of one call per segment.

    Parameters
    ----------
    columns : sequence of ndarray, shape (n,)
        Positions, m (float).
    t_s : ndarray, shape (n,)
        Times, s.
    starts, stops : ndarray of int
        Row ranges of the segments (sorted, disjoint).
    out : (list, list) of ndarray, optional
        Arrays of shape (n,) to write u and a of each column into.

    Returns
    -------
    u, a : list of ndarray
        Velocity (m/s) and acceleration (m/s^2) per column.

    Raises
    ------
    ValueError
        Times not strictly increasing inside a segment.
    """
    n = t_s.size
    marks = np.zeros(n + 1, np.int8)  # +1 at a segment's first row, -1 after its last
    np.add.at(marks, starts, 1)
    np.add.at(marks, stops, -1)
    in_seg = np.cumsum(marks[:n], dtype=np.int8) > 0
    head = np.zeros(n, bool)
    head[starts] = True
    inside = in_seg[:-1] & in_seg[1:] & ~head[1:]  # step i (rows i, i + 1) inside one segment
    dt = np.diff(t_s)
    if np.any(inside & (dt <= 0)):
        raise ValueError("t_s must be strictly increasing")
    outside = np.ones(n, bool)  # rows without a centred difference
    outside[1:-1] = ~(inside[:-1] & inside[1:])
    if out is None:
        cols = empty_columns(n, [np.float64] * (2 * len(columns)))
        out = cols[: len(columns)], cols[len(columns) :]
    # the steps are the differences centred_difference takes: h_- = dt[:-1], h_+ = dt[1:] (and
    # h_+ + h_- is a sum of the same two numbers); (x[k+1] - x[k]) / (t[k+1] - t[k]) is its
    # forward slope at k + 1 and backward slope at k, computed once; in place (out=), with
    # one scratch array for both columns
    hm, hp = dt[:-1], dt[1:]
    with np.errstate(all="ignore"):  # rows outside segments (NaN, gaps) are overwritten below
        h = hp + hm
        slope = np.empty(max(n - 1, 0))
        for x, u, a in zip(columns, *out):
            np.divide(np.subtract(x[2:], x[:-2], out=u[1:-1]), h, out=u[1:-1])
            np.divide(np.subtract(x[1:], x[:-1], out=slope), dt, out=slope)
            ai = a[1:-1]
            np.divide(np.multiply(2.0, np.subtract(slope[1:], slope[:-1], out=ai), out=ai), h, out=ai)
            u[outside] = np.nan
            a[outside] = np.nan
    return out


def doppler_east_north(sog_m_s=None, cog_deg=None, vel_e_m_s=None, vel_n_m_s=None):
    """East and north velocity from the receiver's Doppler fields.

    ``vel_e``/``vel_n`` (UBX NAV-PVT velE/velN) are used where both are finite;
    elsewhere speed and course over ground (RMC): ``u = sog sin(cog)``,
    ``v = sog cos(cog)``, course in degrees clockwise from true north.

    Parameters
    ----------
    sog_m_s, cog_deg : array_like, optional
        Speed over ground (m/s) and course over ground (degrees true).
    vel_e_m_s, vel_n_m_s : array_like, optional
        East and north velocity components (m/s).

    Returns
    -------
    u, v : ndarray
        East and north velocity (m/s); NaN where no field gives one.

    Examples
    --------
    >>> u, v = doppler_east_north([1.0, 2.0], [90.0, 180.0])
    >>> np.round(u, 12).tolist(), np.round(v, 12).tolist()
    ([1.0, 0.0], [0.0, -2.0])
    """
    arrs = [a for a in (sog_m_s, cog_deg, vel_e_m_s, vel_n_m_s) if a is not None]
    if not arrs:
        raise ValueError("doppler_east_north needs sog/cog or vel_e/vel_n")
    n = np.asarray(arrs[0]).shape[0]
    u = np.full(n, np.nan)
    v = np.full(n, np.nan)
    if sog_m_s is not None and cog_deg is not None:
        sog = np.asarray(sog_m_s, dtype=float)
        cog = np.radians(np.asarray(cog_deg, dtype=float))
        u = sog * np.sin(cog)
        v = sog * np.cos(cog)
    if vel_e_m_s is not None and vel_n_m_s is not None:
        ve = np.asarray(vel_e_m_s, dtype=float)
        vn = np.asarray(vel_n_m_s, dtype=float)
        ok = np.isfinite(ve) & np.isfinite(vn)
        u = np.where(ok, ve, u)
        v = np.where(ok, vn, v)
    return u, v


def _running_median5(x):
    """5-sample running median; NaN samples are bridged linearly first (edges: held values).

    The end samples use a window padded by repeating the end value.  The median of five
    is a min/max network: the lower of two sorted pairs' minima and the higher of their
    maxima cannot be the median, which is then the median of the three left (ten times
    faster than ``np.median`` over a sliding window).

    >>> _running_median5(np.array([1.0, 9.0, 2.0, np.nan, 3.0, 0.0])).tolist()
    [1.0, 2.0, 2.5, 2.5, 2.0, 0.0]
    """
    x = np.asarray(x, dtype=float)
    n = x.size
    ok = np.isfinite(x)
    if not ok.any():
        return np.full(n, np.nan)
    if not ok.all():
        idx = np.flatnonzero(ok)
        x = np.interp(np.arange(n), idx, x[idx])
    if n < 5:
        return np.full(n, np.median(x))
    pad = np.r_[x[0], x[0], x, x[-1], x[-1]]
    a, b, c, d, e = (pad[k : k + n] for k in range(5))
    lo = np.maximum(np.minimum(a, b), np.minimum(c, d))
    hi = np.minimum(np.maximum(a, b), np.maximum(c, d))
    return np.maximum(np.minimum(lo, hi), np.minimum(np.maximum(lo, hi), e))


def doppler_qc(u_m_s, v_m_s, *, max_speed_m_s: float = 5.0, spike_mad: float = 8.0,
               spike_floor_m_s: float = 0.05) -> dict:
    """QC of one continuous segment of Doppler velocities.

    A sample is rejected when it is missing (NaN), faster than ``max_speed_m_s``,
    *stale* (a non-zero ``(u, v)`` repeated exactly from the previous epoch: the
    receiver re-sent its last solution; exact zeros are kept, they are a receiver
    at rest or in static hold), or a *spike*: on either axis further from the
    5-sample running median than ``spike_mad * max(1.4826 MAD, spike_floor_m_s)``,
    with the MAD of the segment's velocities about their median.  The local test
    keeps sustained fast motion (a surfing drifter: the running median follows
    it); the global scale keeps wave crests, which are never many standard
    deviations of the segment's velocity from their neighbours.

    Parameters
    ----------
    u_m_s, v_m_s : array_like, shape (n,)
        East and north Doppler velocity of one segment (m/s).
    max_speed_m_s : float
        Largest plausible drifter speed (m/s).
    spike_mad : float
        Spike threshold in scaled MADs (0 disables the spike test).
    spike_floor_m_s : float
        Floor of the spike scale (m/s), so a quiet segment (MAD near the output
        resolution) does not reject ordinary samples.

    Returns
    -------
    dict
        ``bad`` (bool array) and the counts ``missing``, ``too_fast``, ``stale``,
        ``spikes``.

    Examples
    --------
    >>> u = np.r_[np.zeros(10), 3.0, np.zeros(5), 0.2, 0.2, 0.2]
    >>> r = doppler_qc(u, np.zeros(u.size))
    >>> r["spikes"], r["stale"], np.flatnonzero(r["bad"]).tolist()
    (1, 2, [10, 17, 18])
    """
    u = np.asarray(u_m_s, dtype=float)
    v = np.asarray(v_m_s, dtype=float)
    missing = ~(np.isfinite(u) & np.isfinite(v))
    with np.errstate(invalid="ignore"):
        fast = ~missing & (np.hypot(u, v) > max_speed_m_s)
    stale = np.zeros(u.size, bool)
    if u.size > 1:
        stale[1:] = (u[1:] == u[:-1]) & (v[1:] == v[:-1]) & ((u[1:] != 0) | (v[1:] != 0))
    bad = missing | fast | stale
    spikes = np.zeros(u.size, bool)
    if spike_mad > 0 and u.size >= 5:
        for x in (u, v):
            xx = np.where(bad, np.nan, x)
            ok = np.isfinite(xx)
            if ok.sum() < 5:
                continue
            dev = xx[ok] - np.median(xx[ok])
            scale = max(1.4826 * float(np.median(np.abs(dev))), spike_floor_m_s)
            r = xx - _running_median5(xx)
            spikes |= ok & (np.abs(np.where(ok, r, 0.0)) > spike_mad * scale)
    spikes &= ~bad
    bad |= spikes
    return {"bad": bad, "missing": int(missing.sum()), "too_fast": int(fast.sum()),
            "stale": int(stale.sum()), "spikes": int(spikes.sum())}


def complementary_fusion(u_positions, u_doppler, *, fs_hz: float, crossover_hz: float = DEFAULT_CROSSOVER_HZ,
                         order: int = 2):
    """Positions at low frequency, Doppler above: ``u_F = u_D + L_c[u_P - u_D]``.

    ``L_c`` is the zero-phase Butterworth (forward-backward, power gain
    ``G = 1 / (1 + (f/f_c)^(2n))``) applied to the difference after removing its
    mean; the mean is added back, so the segment-mean velocity is that of the
    positions and ``G + (1 - G) = 1`` at every frequency (module docstring).

    Parameters
    ----------
    u_positions : array_like, shape (n,) or (n, m)
        Velocity from differenced positions (m/s), one segment; NaN at the ends
        is allowed (the difference is held at its nearest finite value there).
    u_doppler : array_like, same shape
        Doppler velocity (m/s), finite.
    fs_hz : float
        Sampling frequency (Hz).
    crossover_hz : float
        Crossover frequency ``f_c`` (Hz), below Nyquist.
    order : int
        Butterworth order of one pass.

    Returns
    -------
    ndarray
        Fused velocity (m/s).

    Examples
    --------
    A constant offset of the Doppler (its mean) is replaced by the positions' mean:

    >>> up = np.full(600, 0.3)
    >>> ud = 0.25 + 0.1 * np.sin(2 * np.pi * 0.2 * np.arange(600))
    >>> uf = complementary_fusion(up, ud, fs_hz=1.0)
    >>> round(float(uf.mean()), 3), round(float(np.std(uf - ud - 0.05)), 2)
    (0.3, 0.0)
    """
    from scipy.signal import sosfiltfilt

    from driftproc.stages.filter import butter_sos, settling_samples

    up = np.asarray(u_positions, dtype=float)
    ud = np.asarray(u_doppler, dtype=float)
    if up.shape != ud.shape:
        raise ValueError(f"u_positions and u_doppler differ in shape ({up.shape} and {ud.shape})")
    if not np.all(np.isfinite(ud)):
        raise ValueError("u_doppler must be finite (QC and fill it first)")
    d = up - ud
    d2 = d.reshape(d.shape[0], -1)
    out = np.empty_like(d2)
    n = d2.shape[0]
    for j in range(d2.shape[1]):  # two axes
        x = d2[:, j]
        ok = np.isfinite(x)
        if not ok.any():
            raise ValueError("complementary_fusion: no finite position velocity in the segment")
        idx = np.flatnonzero(ok)
        x = np.interp(np.arange(n), idx, x[idx])  # ends held at the nearest finite value
        m = x.mean()
        if n < 2:
            out[:, j] = m
            continue
        sos = butter_sos(cutoff_hz=crossover_hz, fs_hz=fs_hz, order=order)
        pad = int(min(settling_samples(cutoff_hz=crossover_hz, fs_hz=fs_hz, order=order), n - 1))
        out[:, j] = sosfiltfilt(sos, x - m, padtype="even", padlen=pad) + m if pad > 0 else m
    return ud + out.reshape(d.shape)


def _median_int(d: np.ndarray) -> float:
    """Median of a non-empty integer array, as ``np.median`` (and pandas) give it in float64.

    A log's intervals are nearly all its logging interval: when both middle ranks of the
    sorted array hold the value found at the middle position, that value is the median (two
    counts instead of a partial sort); otherwise ``np.median``.

    >>> _median_int(np.array([1, 1, 5, 1])), _median_int(np.array([1, 2, 3, 4]))
    (1.0, 2.5)
    """
    c = d[d.size // 2]
    below = np.count_nonzero(d < c)
    upto = np.count_nonzero(d <= c)
    if below <= (d.size - 1) // 2 and d.size // 2 < upto:
        return float(c)
    return float(np.median(d.astype(np.float64)))


def doppler_fields(df: pd.DataFrame) -> dict:
    """Which receiver velocity fields a table carries, per drifter, and at what rate.

    Returns
    -------
    dict
        ``{drifter: {"fields": [...], "samples": n, "rate_hz": r}}``: ``fields``
        among ``"vel_e/vel_n"`` and ``"sog/cog"`` with at least one finite pair
        (a pair that is exactly zero at every sample is a placeholder, listed
        under ``placeholder_fields`` and not counted);
        ``samples`` the rows with a Doppler velocity; ``rate_hz`` one over the
        median interval between them (None with fewer than 2).
    """
    if len(df) == 0:
        return {}
    t_ns = pd.DatetimeIndex(pd.to_datetime(df["time"], utc=True)).as_unit("ns").asi8
    codes, names = pd.factorize(df["drifter"])
    return _doppler_fields(df, list(names), t_ns, codes=codes)


def _floats(s: pd.Series) -> np.ndarray:
    """A column's values as a float array: as stored when they are floats, else converted."""
    v = s.to_numpy()
    return v if v.dtype.kind == "f" else s.to_numpy(dtype=float)


def _doppler_fields(df: pd.DataFrame, names: list, t_ns, *, codes=None, block_starts=None) -> dict:
    """:func:`doppler_fields` given the drifters (``names``) and the times (ns) of the rows.

    Either ``codes``, each row's drifter (0 .. k-1, ``names[code]``), or ``block_starts``,
    the first row of each drifter when the table holds the drifters in contiguous blocks, in
    order (as :func:`driftproc.stages.gaps.validate_track` guarantees); the per-drifter counts
    and medians then come from the blocks (sums over row ranges, a median per block) instead
    of ``bincount`` and a pandas group-by.
    """
    out: dict = {}
    k = len(names)
    if block_starts is None:
        def count(w):
            return np.bincount(codes, weights=w, minlength=k)

        def per_row(x):
            return x[codes]
    else:
        sizes = np.diff(np.append(block_starts, len(df)))

        def count(w):
            return np.add.reduceat(w.view(np.uint8), block_starts, dtype=np.int64)

        def per_row(x):
            return np.repeat(x, sizes)
    # only whether each value is finite, and zero, is looked at: float32 columns as they are
    cols = {c: _floats(df[c]) if c in df.columns else None for c in ("sog", "cog", "vel_e", "vel_n")}
    have_uv = np.zeros(len(df), bool)
    have_sc = np.zeros(len(df), bool)
    if cols["vel_e"] is not None and cols["vel_n"] is not None:
        have_uv = np.isfinite(cols["vel_e"]) & np.isfinite(cols["vel_n"])
    if cols["sog"] is not None and cols["cog"] is not None:
        have_sc = np.isfinite(cols["sog"]) & np.isfinite(cols["cog"])
    # A pair that is exactly zero at every sample of a drifter is a logger's placeholder, not a
    # measurement (a receiver's Doppler speed of a drifter in water is never 0.000 for a whole
    # deployment; static-hold receivers report 0 only when stationary): treat it as absent.
    placeholder = {}
    ve, vn, sog = cols["vel_e"], cols["vel_n"], cols["sog"]
    pairs = []
    # (only rows with both values finite count: there a speed is 0 exactly when sog is, and
    # hypot(vel_e, vel_n) exactly when both components are)
    if ve is not None and vn is not None:
        pairs.append(("vel_e/vel_n", have_uv, (ve != 0) | (vn != 0)))
    if sog is not None:
        pairs.append(("sog/cog", have_sc, sog != 0))
    for name, have, moving in pairs:
        nonzero = count(have & moving)
        finite = count(have)
        only_zero = (finite > 0) & (nonzero == 0)
        if only_zero.any():
            have &= ~per_row(only_zero)
        placeholder[name] = only_zero
    n_uv = count(have_uv)
    n_sc = count(have_sc)
    any_ = have_uv | have_sc
    n_any = count(any_)
    # median positive interval between consecutive Doppler samples of the same drifter
    med: dict = {}
    if block_starts is None:
        c_any, t_any = codes[any_], t_ns[any_]
        same = c_any[1:] == c_any[:-1]
        d = np.diff(t_any)[same]
        pos = d > 0
        if pos.any():
            med = pd.Series(d[pos]).groupby(c_any[1:][same][pos]).median().to_dict()
    else:  # drifter i's Doppler rows are rows[edges[i]:edges[i + 1]], its intervals d[edges[i]:edges[i + 1] - 1]
        rows = np.flatnonzero(any_)
        d = np.diff(t_ns[rows])
        edges = np.searchsorted(rows, np.append(block_starts, len(df)))
        for i in range(k):
            di = d[edges[i]:max(edges[i + 1] - 1, edges[i])]
            if not np.all(di > 0):
                di = di[di > 0]
            if di.size:
                med[i] = _median_int(di)
    for i, name in enumerate(names):
        fields = [f for f, cnt in (("vel_e/vel_n", n_uv[i]), ("sog/cog", n_sc[i])) if cnt > 0]
        out[str(name)] = {
            "fields": fields,
            "samples": int(n_any[i]),
            "rate_hz": float(1e9 / med[i]) if i in med else None,
        }
        zeros = [f for f, z in placeholder.items() if z[i]]
        if zeros:
            out[str(name)]["placeholder_fields"] = zeros
    return out


def velocity(
    df: pd.DataFrame,
    *,
    scheme: str = "centred",
    source: str = "positions",
    crossover_hz: float = DEFAULT_CROSSOVER_HZ,
    crossover_order: int = 2,
    max_speed_m_s: float = 5.0,
    spike_mad: float = 8.0,
    shore_normal_deg: float | None = None,
    velocity_error_std_m_s: dict | None = None,
    filter_cutoff_hz: float | None = None,
    filter_order: int = 5,
) -> tuple[pd.DataFrame, dict]:
    """Velocity and acceleration of every segment of a (filtered) track.

    Parameters
    ----------
    df : DataFrame
        Table with ``drifter``, ``time``, ``easting``, ``northing``,
        ``segment`` (output of the filter stage, or of gaps/surfing); for the
        ``doppler`` and ``fused`` sources also ``vel_e``/``vel_n`` or
        ``sog``/``cog``.
    scheme : {"centred", "five_point"}, default "centred"
        Paper eqs. 34/42, or fourth-order five-point stencils.
    source : {"positions", "doppler", "fused"}, default "positions"
        Differenced positions (the paper), the receiver's Doppler velocity, or
        their complementary combination (module docstring).
    crossover_hz : float, default 0.01
        Crossover of the ``fused`` source (Hz).
    crossover_order : int, default 2
        Butterworth order of the crossover low-pass (one pass).
    max_speed_m_s : float, default 5
        Doppler QC: largest plausible speed (m/s).
    spike_mad : float, default 8
        Doppler QC: spike threshold in scaled MADs (0 disables).
    shore_normal_deg : float, optional
        Onshore bearing of the local frame, degrees clockwise from north; when
        given, ``u_cross`` (positive onshore) and ``u_long`` are added
        (:func:`driftproc.stages.frame.velocity_to_local`).
    velocity_error_std_m_s : dict, optional
        ``{"easting": s_e, "northing": s_n}``, 1-sigma velocity errors in m/s
        from a noise report; adds constant ``u_err`` and ``v_err`` columns
        (NaN where ``u`` is NaN).
    filter_cutoff_hz, filter_order : float or None, int
        The low-pass the positions went through (the filter stage's cutoff and
        order; the chain fills them from the file's history).  The Doppler
        velocity gets the same filter; ``None``: not filtered.

    Returns
    -------
    frame : DataFrame
        A new table with ``u``, ``v`` (m/s, east and north), ``ax``, ``ay``
        (m/s^2), ``speed`` (m/s) and the optional columns; with a Doppler
        source also ``doppler_filled`` (true where a rejected Doppler sample was
        interpolated).  Samples without a velocity hold NaN.
    report : dict
        ``source``, ``scheme``, counts, mean and maximum speed, the Doppler
        fields and rate per drifter (``doppler_fields``) and the Doppler QC counts.

    Raises
    ------
    SchemaError
        Missing columns, NaN positions inside a segment, unsorted times; a
        Doppler source for a drifter without velocity fields.

    Examples
    --------
    >>> t = pd.to_datetime(np.arange(5), unit="s", utc=True)
    >>> df = pd.DataFrame({"drifter": "D1", "time": t, "easting": 0.5 * np.arange(5.0),
    ...                    "northing": 0.0, "segment": 0})
    >>> out, rep = velocity(df)
    >>> out["u"].tolist(), rep["source"]
    ([nan, 0.5, 0.5, 0.5, nan], 'positions')
    """
    if scheme not in SCHEMES:
        raise ValueError(f"scheme must be one of {', '.join(SCHEMES)}; got {scheme!r}")
    if source not in SOURCES:
        raise ValueError(f"source must be one of {', '.join(SOURCES)}; got {source!r}")
    for name, val in (("crossover_hz", crossover_hz), ("max_speed_m_s", max_speed_m_s)):
        if not (np.isfinite(val) and val > 0):
            raise ValueError(f"{name} must be a positive number, got {val!r}")
    if not (np.isfinite(spike_mad) and spike_mad >= 0):
        raise ValueError(f"spike_mad must be >= 0, got {spike_mad!r}")
    if "segment" not in df.columns:
        raise SchemaError("velocity input has no 'segment' column; run `driftproc gaps` first")
    seg = df["segment"].to_numpy(dtype=np.int64)
    tr = _validated(df, use=seg >= 0, what="velocity input")  # validate_track, keeping what it found
    t_ns = tr.t_ns
    starts, stops = _segment_bounds(seg, tr.starts, what="velocity input")
    if source != "positions":
        fields = doppler_fields(df.loc[seg >= 0])
    elif len(df):  # validated: the drifters are contiguous blocks
        fields = _doppler_fields(df, tr.names, t_ns, block_starts=tr.starts)
    else:
        fields = {}
    if source != "positions":
        missing = [d for d, r in fields.items() if not r["fields"]]
        if missing:
            raise SchemaError(
                f"velocity --source {source}: drifter {missing[0]} has no receiver "
                "velocity (no finite sog/cog or vel_e/vel_n); use --source positions"
            )
    t0 = t_ns[0] if t_ns.size else 0
    # the new columns in one block (u, v, ax, ay, speed)
    u, v, ax, ay, speed = empty_columns(len(df), [np.float64] * 5)
    if scheme == "centred":  # all segments at once
        _centred_segments([df[c].to_numpy(dtype=float) for c in ("easting", "northing")],
                          (t_ns - t0) / _NS, starts, stops, out=([u, v], [ax, ay]))
    if scheme != "centred":
        p = df[["easting", "northing"]].to_numpy(dtype=float)
        uv = np.full(p.shape, np.nan)
        acc = np.full(p.shape, np.nan)
    elif source != "positions":
        uv, acc = np.column_stack([u, v]), np.column_stack([ax, ay])
    if source != "positions":
        fields_in = [df[c].to_numpy(dtype=float) if c in df.columns else None
                     for c in ("sog", "cog", "vel_e", "vel_n")]
        ud = np.column_stack(doppler_east_north(*fields_in))
        if "interpolated" in df.columns:  # gap-filled rows carry no receiver velocity
            ud[df["interpolated"].to_numpy(dtype=bool)] = np.nan
        filled = np.zeros(len(df), bool)
        qc_tot = {"missing": 0, "too_fast": 0, "stale": 0, "spikes": 0, "segments_without_doppler": 0}
    segments = zip(starts, stops) if scheme != "centred" or source != "positions" else ()
    for a, b in segments:  # per segment; vectorised inside
        t = (t_ns[a:b] - t0) / _NS
        if scheme != "centred":
            if b - a > 1:
                d = np.diff(t)
                dt = float(np.median(d))
                if np.max(np.abs(d - dt)) > 1e-6 * dt + 1e-9:
                    raise SchemaError(
                        "velocity input: the five-point scheme needs regular sampling; "
                        f"drifter {df['drifter'].iloc[a]} segment {seg[a]} is irregular "
                        "(use scheme='centred' or run `driftproc gaps`)"
                    )
            else:
                dt = 1.0
            uv[a:b], acc[a:b] = five_point_difference(p[a:b], dt)
        if source == "positions":
            continue
        q = doppler_qc(ud[a:b, 0], ud[a:b, 1], max_speed_m_s=max_speed_m_s, spike_mad=spike_mad)
        for k in ("missing", "too_fast", "stale", "spikes"):
            qc_tot[k] += q[k]
        good = ~q["bad"]
        if good.sum() < 2:
            qc_tot["segments_without_doppler"] += 1
            uv[a:b] = np.nan
            acc[a:b] = np.nan
            continue
        seg_ud = np.column_stack([np.interp(t, t[good], ud[a:b, j][good]) for j in range(2)])
        filled[a:b] = q["bad"]
        fs = 1.0 / float(np.median(np.diff(t))) if b - a > 1 else 1.0
        if filter_cutoff_hz is not None and b - a > 1:
            from driftproc.stages.filter import butter_lowpass

            seg_ud = butter_lowpass(seg_ud, cutoff_hz=float(filter_cutoff_hz), fs_hz=fs,
                                    order=int(filter_order), axis=0)
        if source == "fused":
            seg_ud = complementary_fusion(uv[a:b], seg_ud, fs_hz=fs, crossover_hz=crossover_hz,
                                          order=crossover_order)
        uv[a:b] = seg_ud
        acc[a:b] = centred_difference(seg_ud, t)[0]
    if scheme != "centred" or source != "positions":  # per-segment results, one array per axis
        for dst, src in ((u, uv[:, 0]), (v, uv[:, 1]), (ax, acc[:, 0]), (ay, acc[:, 1])):
            dst[...] = src
    new = {"u": u, "v": v, "ax": ax, "ay": ay, "speed": np.hypot(u, v, out=speed)}
    if source != "positions":
        new["doppler_filled"] = filled
    if shore_normal_deg is not None:
        new["u_cross"], new["u_long"] = velocity_to_local(u, v, shore_normal_deg=shore_normal_deg)
    ok = np.isfinite(u)
    if velocity_error_std_m_s is not None:
        try:
            se = float(velocity_error_std_m_s["easting"])
            sn = float(velocity_error_std_m_s["northing"])
        except (KeyError, TypeError, ValueError):
            raise ValueError(
                "velocity_error_std_m_s must be a dict with numeric 'easting' and 'northing' "
                f"(m/s), got {velocity_error_std_m_s!r}"
            ) from None
        new["u_err"] = np.where(ok, se, np.nan)
        new["v_err"] = np.where(ok, sn, np.nan)
    out = assemble(df, new)  # new columns replace, never write into, the input's arrays
    report = {
        "source": source,
        "scheme": scheme,
        "samples_with_velocity": int(ok.sum()),
        "mean_speed_m_s": float(np.nanmean(new["speed"])) if ok.any() else None,
        "max_speed_m_s": float(np.nanmax(new["speed"])) if ok.any() else None,
        "doppler_fields": fields,
    }
    if source != "positions":
        report["doppler_qc"] = {**qc_tot, "filled": int(filled.sum())}
        report["doppler_filter_cutoff_hz"] = None if filter_cutoff_hz is None else float(filter_cutoff_hz)
    if source == "fused":
        report["crossover_hz"] = float(crossover_hz)
        report["crossover_order"] = int(crossover_order)
    return out, report
