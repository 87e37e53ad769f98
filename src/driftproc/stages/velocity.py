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
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from driftproc.errors import SchemaError
from driftproc.stages.frame import velocity_to_local
from driftproc.stages.gaps import segment_bounds, validate_track

__all__ = ["centred_difference", "five_point_difference", "velocity", "noise_velocity_std_ms", "SCHEMES"]

SCHEMES = ("centred", "five_point")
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


def velocity(
    df: pd.DataFrame,
    *,
    scheme: str = "centred",
    shore_normal_deg: float | None = None,
    velocity_error_std_ms: dict | None = None,
) -> pd.DataFrame:
    """Velocity and acceleration of every segment of a (filtered) track.

    Parameters
    ----------
    df : DataFrame
        Table with ``drifter``, ``time``, ``easting``, ``northing``,
        ``segment`` (output of the filter stage, or of gaps/surfing).
    scheme : {"centred", "five_point"}, default "centred"
        Paper eqs. 34/42, or fourth-order five-point stencils.
    shore_normal_deg : float, optional
        Onshore bearing of the local frame, degrees clockwise from north; when
        given, ``u_cross`` (positive onshore) and ``u_long`` are added
        (:func:`driftproc.stages.frame.velocity_to_local`).
    velocity_error_std_ms : dict, optional
        ``{"easting": s_e, "northing": s_n}``, 1-sigma velocity errors in m/s
        from a noise report; adds constant ``u_err`` and ``v_err`` columns
        (NaN where ``u`` is NaN).

    Returns
    -------
    DataFrame
        A new table with ``u``, ``v`` (m/s, east and north), ``ax``, ``ay``
        (m/s^2), ``speed`` (m/s) and the optional columns.  Samples without a
        velocity (segment ends, ``segment = -1``) hold NaN.

    Raises
    ------
    SchemaError
        Missing columns, NaN positions inside a segment, unsorted times.

    Examples
    --------
    >>> t = pd.to_datetime(np.arange(5), unit="s", utc=True)
    >>> df = pd.DataFrame({"drifter": "D1", "time": t, "easting": 0.5 * np.arange(5.0),
    ...                    "northing": 0.0, "segment": 0})
    >>> velocity(df)["u"].tolist()
    [nan, 0.5, 0.5, 0.5, nan]
    """
    if scheme not in SCHEMES:
        raise ValueError(f"scheme must be one of {', '.join(SCHEMES)}; got {scheme!r}")
    if "segment" not in df.columns:
        raise SchemaError("velocity input has no 'segment' column; run `driftproc gaps` first")
    seg = df["segment"].to_numpy(dtype=np.int64)
    _, t_ns = validate_track(df, use=seg >= 0, what="velocity input")
    starts, stops = segment_bounds(df, what="velocity input")
    p = df[["easting", "northing"]].to_numpy(dtype=float)
    uv = np.full(p.shape, np.nan)
    acc = np.full(p.shape, np.nan)
    t0 = t_ns[0] if t_ns.size else 0
    for a, b in zip(starts, stops):  # per segment; vectorised inside
        t = (t_ns[a:b] - t0) / _NS
        if scheme == "centred":
            uv[a:b], acc[a:b] = centred_difference(p[a:b], t)
        else:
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
    out = df.copy(deep=False)  # new columns replace, never write into, the input's arrays
    out["u"] = uv[:, 0]
    out["v"] = uv[:, 1]
    out["ax"] = acc[:, 0]
    out["ay"] = acc[:, 1]
    out["speed"] = np.hypot(uv[:, 0], uv[:, 1])
    if shore_normal_deg is not None:
        out["u_cross"], out["u_long"] = velocity_to_local(uv[:, 0], uv[:, 1], shore_normal_deg=shore_normal_deg)
    if velocity_error_std_ms is not None:
        try:
            se = float(velocity_error_std_ms["easting"])
            sn = float(velocity_error_std_ms["northing"])
        except (KeyError, TypeError, ValueError):
            raise ValueError(
                "velocity_error_std_ms must be a dict with numeric 'easting' and 'northing' "
                f"(m/s), got {velocity_error_std_ms!r}"
            ) from None
        ok = np.isfinite(uv[:, 0])
        out["u_err"] = np.where(ok, se, np.nan)
        out["v_err"] = np.where(ok, sn, np.nan)
    ok = np.isfinite(uv[:, 0])
    out.attrs["report"] = {
        "scheme": scheme,
        "samples_with_velocity": int(ok.sum()),
        "mean_speed_ms": float(np.nanmean(out["speed"])) if ok.any() else None,
        "max_speed_ms": float(np.nanmax(out["speed"])) if ok.any() else None,
    }
    return out
