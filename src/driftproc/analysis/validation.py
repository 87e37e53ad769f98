"""Drifter-ADCP validation (Johnson & Pattiaratchi 2004, section 5, Table 2, Fig. 10).

The paper pairs filtered drifter velocities with the filtered, depth-averaged
velocity of a bottom-mounted ADCP "at the moment the drifter is closest to the
ADCP if this was less than 5 m", rotates both into cross-shore and longshore
components and regresses drifter on ADCP velocity.

Method
------
1. **ADCP filter.**  The depth-averaged ADCP velocity gets the drifters'
   zero-phase Butterworth (:func:`driftproc.stages.filter.butter_lowpass`, 5th
   order, 0.05 Hz by default), per gap-free run of records: a run ends at a NaN
   record or where consecutive records are more than ``1.5`` nominal intervals
   apart.  A run of one record cannot be filtered and is dropped.  When the
   cutoff is at or above the ADCP's Nyquist frequency (e.g. 900 s profiles) the
   record is already smoother than the filter and is used unfiltered (reported
   in ``info["adcp_filter"]``).
2. **Passes.**  Per drifter, the usable samples (finite position and velocity;
   not ``rejected``; not ``edge`` unless ``use_edge_samples``) closer to the
   ADCP than ``pass_radius_m`` form runs; a run ends when the drifter leaves
   that circle, at a change of ``segment``, or at a time step longer than
   ``max_gap_s``.  Each run is one *pass*.
3. **Pairs.**  In each pass the sample with the smallest horizontal distance to
   the ADCP is the moment of closest approach; it gives one pair if that
   distance is below ``max_distance_m`` (5 m) and the filtered ADCP velocity can
   be interpolated linearly to its time (both neighbouring ADCP records finite
   and at most ``max_adcp_gap_s`` apart; default 1.5 nominal intervals).  So
   there is at most one pair per pass, and none farther than ``max_distance_m``.
4. **Components.**  Both velocities are rotated with
   :func:`driftproc.stages.frame.velocity_to_local` (``shore_normal_deg`` =
   bearing of onshore, clockwise from north): cross-shore positive onshore,
   longshore 90 degrees anticlockwise of it.
5. **Statistics** (:func:`regression_stats`), per component, ``x`` = ADCP,
   ``y`` = drifter:

   - OLS ``y = M x + I``: ``M = Sxy / Sxx``, ``I = ybar - M xbar``,
     ``R2 = Sxy^2 / (Sxx Syy)``;
   - standard errors ``se(M) = s / sqrt(Sxx)``, ``se(I) = s sqrt(1/n + xbar^2/Sxx)``
     with ``s^2 = sum(res^2) / (n - 2)``; confidence intervals
     ``M +- t_{(1+c)/2, n-2} se(M)`` (Student t);
   - zero-intercept slope ``Mfix = sum(x y) / sum(x^2)``, its interval with
     ``se = sqrt(sum((y - Mfix x)^2) / (n - 1) / sum(x^2))`` and ``n - 1`` degrees
     of freedom;
   - ``sigma = std(y - x)`` with ``ddof = 1`` (sample standard deviation),
     ``bias = mean(y - x)``, ``rms = sqrt(mean((y - x)^2))``;
   - optionally a pairs bootstrap (``bootstrap`` resamples, seeded): percentile
     intervals of M, I, Mfix and R2.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field

import numpy as np
import pandas as pd

from driftproc.errors import AnalysisError, SchemaError

__all__ = [
    "COMPONENTS",
    "ValidationResult",
    "project_position",
    "filter_adcp_series",
    "find_passes",
    "interp_adcp",
    "regression_stats",
    "validate",
    "model_currents_for",
    "model_prediction",
    "compare_with_model",
]

log = logging.getLogger(__name__)

#: the two components of Table 2, in order: key -> (drifter column, ADCP column, label)
COMPONENTS = {
    "cross_shore": ("cross_drifter", "cross_adcp", "Cross-shore"),
    "longshore": ("long_drifter", "long_adcp", "Longshore"),
}

_REQUIRED = ("drifter", "time", "easting", "northing", "u", "v")


def project_position(lat: float, lon: float, epsg: int) -> tuple[float, float]:
    """Project a WGS84 position into the drifters' CRS.

    Parameters
    ----------
    lat, lon : float
        WGS84 latitude and longitude, degrees.
    epsg : int
        EPSG code of the drifters' projection (``meta.crs_epsg``).

    Returns
    -------
    easting, northing : float
        m.

    >>> e, n = project_position(-31.95, 115.75, 32750)
    >>> round(e), round(n)
    (381863, 6464424)
    """
    import pyproj

    if not (-90 <= lat <= 90 and -180 <= lon <= 360):
        raise ValueError(f"ADCP position {lat}, {lon} is not a latitude, longitude in degrees")
    tr = pyproj.Transformer.from_crs("EPSG:4326", f"EPSG:{int(epsg)}", always_xy=True)
    e, n = tr.transform(float(lon), float(lat))
    return float(e), float(n)


def _runs(time_s: np.ndarray, ok: np.ndarray, max_gap_s: float) -> np.ndarray:
    """Run id (>= 0) of each sample, -1 where not ``ok``; a run ends at not-ok or a gap."""
    n = time_s.size
    start = ok.copy()
    if n > 1:
        cont = ok[1:] & ok[:-1] & (np.diff(time_s) <= max_gap_s)
        start[1:] &= ~cont
    rid = np.cumsum(start) - 1
    return np.where(ok, rid, -1)


def filter_adcp_series(time_s, u, v, *, cutoff_hz: float, order: int = 5, gap_factor: float = 1.5):
    """Zero-phase Butterworth of the depth-averaged ADCP velocity, per gap-free run.

    Parameters
    ----------
    time_s : array_like, shape (n,)
        Record times, s (increasing).
    u, v : array_like, shape (n,)
        Depth-averaged velocity, m/s (NaN: no valid cells).
    cutoff_hz : float
        Filter cutoff, Hz.
    order : int
        Butterworth order.
    gap_factor : float
        A run ends where consecutive records are more than ``gap_factor``
        nominal (median) intervals apart.

    Returns
    -------
    uf, vf : ndarray, shape (n,)
        Filtered velocity, m/s (NaN where not filterable).
    info : dict
        ``filtered`` (bool), ``interval_s``, ``fs_hz``, ``n_runs``,
        ``n_dropped`` (isolated records) and ``reason`` when not filtered.

    Examples
    --------
    A constant current passes unchanged:

    >>> t = np.arange(300.0)
    >>> uf, vf, info = filter_adcp_series(t, np.full(300, 0.2), np.zeros(300), cutoff_hz=0.05)
    >>> bool(np.allclose(uf, 0.2)), info["filtered"]
    (True, True)
    """
    from driftproc.stages.filter import butter_lowpass

    t = np.asarray(time_s, dtype=float)
    u = np.asarray(u, dtype=float)
    v = np.asarray(v, dtype=float)
    ok = np.isfinite(u) & np.isfinite(v) & np.isfinite(t)
    if np.count_nonzero(ok) < 2:
        return np.full_like(u, np.nan), np.full_like(v, np.nan), {"filtered": False, "reason": "fewer than 2 records"}
    dt = float(np.median(np.diff(t[ok])))
    if not dt > 0:
        raise ValueError("ADCP times must increase")
    fs = 1.0 / dt
    info: dict = {"interval_s": dt, "fs_hz": fs, "cutoff_hz": float(cutoff_hz), "order": int(order)}
    if cutoff_hz >= fs / 2:
        info.update(
            filtered=False,
            reason=(
                f"cutoff {cutoff_hz:g} Hz is at or above the ADCP's Nyquist frequency "
                f"{fs / 2:.3g} Hz ({dt:g} s records): used unfiltered"
            ),
        )
        return np.where(ok, u, np.nan), np.where(ok, v, np.nan), info
    rid = _runs(t, ok, gap_factor * dt)
    uf = np.full_like(u, np.nan)
    vf = np.full_like(v, np.nan)
    ids, counts = np.unique(rid[rid >= 0], return_counts=True)
    dropped = 0
    for r, c in zip(ids, counts):
        sel = rid == r
        if c < 2:
            dropped += int(c)
            continue
        uv = butter_lowpass(np.vstack([u[sel], v[sel]]), cutoff_hz=cutoff_hz, fs_hz=fs, order=order, axis=-1)
        uf[sel], vf[sel] = uv[0], uv[1]
    info.update(filtered=True, n_runs=int(ids.size), n_dropped=dropped)
    return uf, vf, info


def interp_adcp(t_query, time_s, u, v, *, max_gap_s: float):
    """Linear interpolation of the ADCP series to drifter times.

    A value is returned only where ``t_query`` lies between two finite ADCP
    records at most ``max_gap_s`` apart (or on a finite record).

    Parameters
    ----------
    t_query : array_like
        Times, s.
    time_s, u, v : array_like, shape (n,)
        ADCP times (s, increasing) and velocity (m/s).
    max_gap_s : float
        Largest spacing of the two records used, s.

    Returns
    -------
    ui, vi : ndarray
        m/s, NaN where not available.

    >>> ui, vi = interp_adcp([0.5, 5.0], [0.0, 1.0, 2.0], [0.0, 1.0, 2.0], [0.0, 0.0, 0.0], max_gap_s=1.5)
    >>> ui.tolist()
    [0.5, nan]
    """
    tq = np.atleast_1d(np.asarray(t_query, dtype=float))
    t = np.asarray(time_s, dtype=float)
    u = np.asarray(u, dtype=float)
    v = np.asarray(v, dtype=float)
    out_u = np.full(tq.shape, np.nan)
    out_v = np.full(tq.shape, np.nan)
    n = t.size
    if n == 0:
        return out_u, out_v
    exact = np.searchsorted(t, tq, side="left")
    ex_ok = (exact < n) & (t[np.minimum(exact, n - 1)] == tq)
    ie = np.minimum(exact, n - 1)
    if n >= 2:
        j = np.clip(np.searchsorted(t, tq, side="right"), 1, n - 1)
        lo, hi = j - 1, j
        w = (tq - t[lo]) / (t[hi] - t[lo])
        ok = (
            (t[lo] <= tq) & (tq <= t[hi]) & (t[hi] - t[lo] <= max_gap_s)
            & np.isfinite(u[lo]) & np.isfinite(u[hi]) & np.isfinite(v[lo]) & np.isfinite(v[hi])
        )
        out_u = np.where(ok, (1 - w) * u[lo] + w * u[hi], np.nan)
        out_v = np.where(ok, (1 - w) * v[lo] + w * v[hi], np.nan)
    exu = ex_ok & np.isfinite(u[ie]) & np.isfinite(v[ie])
    out_u = np.where(exu, u[ie], out_u)
    out_v = np.where(exu, v[ie], out_v)
    return out_u, out_v


def _usable(df: pd.DataFrame, use_edge_samples: bool) -> np.ndarray:
    ok = (
        np.isfinite(df["easting"].to_numpy(float))
        & np.isfinite(df["northing"].to_numpy(float))
        & np.isfinite(df["u"].to_numpy(float))
        & np.isfinite(df["v"].to_numpy(float))
    )
    if "rejected" in df.columns:
        ok &= ~df["rejected"].to_numpy(bool)
    if "edge" in df.columns and not use_edge_samples:
        ok &= ~df["edge"].to_numpy(bool)
    if "segment" in df.columns:
        ok &= df["segment"].to_numpy() >= 0
    return ok


def _time_s(t) -> np.ndarray:
    s = pd.Series(t)
    if isinstance(s.dtype, pd.DatetimeTZDtype):
        s = s.dt.tz_convert("UTC").dt.tz_localize(None)
    return s.to_numpy().astype("datetime64[ns]").astype(np.int64) / 1e9


def find_passes(
    df: pd.DataFrame,
    *,
    adcp_e: float,
    adcp_n: float,
    pass_radius_m: float = 20.0,
    max_gap_s: float = 30.0,
    use_edge_samples: bool = False,
) -> pd.DataFrame:
    """Passes of drifters by the ADCP and their moment of closest approach.

    Parameters
    ----------
    df : DataFrame
        Velocity-stage table (``drifter``, ``time``, ``easting``, ``northing``,
        ``u``, ``v``; optional ``segment``, ``rejected``, ``edge``), sorted by
        (drifter, time) or not.
    adcp_e, adcp_n : float
        ADCP position in the same projection, m.
    pass_radius_m : float
        Capture radius: a pass is a contiguous run of usable samples inside it, m.
    max_gap_s : float
        A pass is split at a time step longer than this, s.
    use_edge_samples : bool
        Use samples flagged ``edge`` (within the filter's settling time of a
        segment end).

    Returns
    -------
    DataFrame
        One row per pass: ``pass_id``, ``drifter``, ``row`` (label of the
        closest sample in ``df``), ``time``, ``distance_m``, ``easting``,
        ``northing``, ``n_samples``, ``start``, ``end``.
    """
    missing = [c for c in _REQUIRED if c not in df.columns]
    if missing:
        raise SchemaError(f"drifter table lacks column(s) {', '.join(missing)}; it must come from `driftproc velocity`")
    if not pass_radius_m > 0 or not max_gap_s > 0:
        raise ValueError("pass_radius_m and max_gap_s must be positive")
    d = df.sort_values(["drifter", "time"], kind="stable")
    d = d[_usable(d, use_edge_samples)]  # unusable samples are skipped, they do not end a pass
    t = _time_s(d["time"])
    dist = np.hypot(d["easting"].to_numpy(float) - adcp_e, d["northing"].to_numpy(float) - adcp_n)
    ok = dist < pass_radius_m
    # a run also ends at a change of drifter or segment: make those look like gaps
    brk = np.zeros(len(d), dtype=bool)
    drv = d["drifter"].astype(str).to_numpy()
    brk[1:] = drv[1:] != drv[:-1]
    if "segment" in d.columns:
        seg = d["segment"].to_numpy()
        brk[1:] |= seg[1:] != seg[:-1]
    tt = t + np.cumsum(brk) * (10.0 * max_gap_s + 1e6)  # shift so a break is always a gap
    rid = _runs(tt, ok, max_gap_s)
    cols = ["pass_id", "drifter", "row", "time", "distance_m", "easting", "northing", "n_samples", "start", "end"]
    if not np.any(rid >= 0):
        return pd.DataFrame({c: [] for c in cols})
    sel = rid >= 0
    g = pd.DataFrame({"rid": rid[sel], "dist": dist[sel], "pos": np.flatnonzero(sel), "t": t[sel]})
    imin = g.groupby("rid")["dist"].idxmin()
    agg = g.groupby("rid").agg(n=("dist", "size"), start=("t", "min"), end=("t", "max"))
    pos = g.loc[imin.to_numpy(), "pos"].to_numpy()
    sub = d.iloc[pos]
    out = pd.DataFrame(
        {
            "pass_id": np.arange(pos.size),
            "drifter": sub["drifter"].astype(str).to_numpy(),
            "row": sub.index.to_numpy(),
            "time": sub["time"].reset_index(drop=True),
            "distance_m": dist[pos],
            "easting": sub["easting"].to_numpy(float),
            "northing": sub["northing"].to_numpy(float),
            "n_samples": agg["n"].to_numpy(),
            "start": pd.to_datetime(agg["start"].to_numpy() * 1e9, utc=True),
            "end": pd.to_datetime(agg["end"].to_numpy() * 1e9, utc=True),
        }
    )
    if "segment" in d.columns:
        out["segment"] = sub["segment"].to_numpy()
    return out


def _t_ppf(q: float, dof: int) -> float:
    from scipy import stats

    return float(stats.t.ppf(q, dof))


def _bootstrap(x: np.ndarray, y: np.ndarray, n_boot: int, seed: int, confidence: float) -> dict:
    rng = np.random.default_rng(seed)
    n = x.size
    idx = rng.integers(0, n, size=(int(n_boot), n))
    xb, yb = x[idx], y[idx]
    xm = xb.mean(axis=1, keepdims=True)
    ym = yb.mean(axis=1, keepdims=True)
    sxx = ((xb - xm) ** 2).sum(axis=1)
    syy = ((yb - ym) ** 2).sum(axis=1)
    sxy = ((xb - xm) * (yb - ym)).sum(axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        M = np.where(sxx > 0, sxy / sxx, np.nan)
        I = ym[:, 0] - M * xm[:, 0]  # noqa: E741 - the paper's symbol
        R2 = np.where((sxx > 0) & (syy > 0), sxy**2 / (sxx * syy), np.nan)
        x2 = (xb**2).sum(axis=1)
        Mfix = np.where(x2 > 0, (xb * yb).sum(axis=1) / x2, np.nan)
    a = 100 * (1 - confidence) / 2
    q = lambda z: [float(np.nanpercentile(z, a)), float(np.nanpercentile(z, 100 - a))]  # noqa: E731
    return {
        "n_resamples": int(n_boot),
        "seed": int(seed),
        "n_degenerate": int(np.count_nonzero(~np.isfinite(M))),
        "M_ci": q(M),
        "I_ci": q(I),
        "Mfix_ci": q(Mfix),
        "R2_ci": q(R2),
    }


def regression_stats(x, y, *, confidence: float = 0.95, bootstrap: int = 0, seed: int = 0) -> dict:
    """Table 2 statistics of drifter (``y``) against ADCP (``x``) velocity.

    Parameters
    ----------
    x : array_like, shape (n,)
        ADCP velocity component, m/s.
    y : array_like, shape (n,)
        Drifter velocity component, m/s.
    confidence : float
        Level of the confidence intervals (0.95).
    bootstrap : int
        Pairs-bootstrap resamples (0: none).
    seed : int
        Seed of the bootstrap generator (``numpy.random.default_rng``).

    Returns
    -------
    dict
        ``n_pairs``; ``M``, ``I`` (m/s), ``R2``, ``r``; ``M_se``, ``I_se``,
        ``M_ci``, ``I_ci`` (t-distribution, n - 2 dof); ``Mfix``, ``Mfix_se``,
        ``Mfix_ci`` (n - 1 dof); ``sigma`` (std of y - x, ddof 1, m/s),
        ``sigma_ddof``; ``bias`` (mean of y - x, m/s); ``rms`` (RMS of y - x,
        m/s); ``confidence``; ``bootstrap`` (dict or None).

    Raises
    ------
    AnalysisError
        Fewer than 3 pairs, or all ADCP values equal.

    Notes
    -----
    Formulas in the module docstring; M, I and R2 equal
    ``scipy.stats.linregress(x, y)`` (slope, intercept, rvalue**2).

    Examples
    --------
    >>> s = regression_stats([0.0, 1.0, 2.0, 3.0], [0.1, 1.0, 2.1, 2.9])
    >>> round(s["M"], 3), round(s["I"], 3), round(s["Mfix"], 4)
    (0.95, 0.1, 0.9929)
    """
    x = np.asarray(x, dtype=float)
    y = np.asarray(y, dtype=float)
    if x.shape != y.shape or x.ndim != 1:
        raise ValueError("x and y must be 1-D arrays of the same length")
    if not (np.all(np.isfinite(x)) and np.all(np.isfinite(y))):
        raise ValueError("x and y must be finite")
    if not 0 < confidence < 1:
        raise ValueError(f"confidence must be between 0 and 1, got {confidence!r}")
    n = x.size
    if n < 3:
        raise AnalysisError(f"only {n} pair(s): the regression and its confidence intervals need at least 3")
    xm, ym = x.mean(), y.mean()
    sxx = float(((x - xm) ** 2).sum())
    syy = float(((y - ym) ** 2).sum())
    sxy = float(((x - xm) * (y - ym)).sum())
    if sxx <= 0:
        raise AnalysisError("all ADCP velocities of the pairs are equal: no regression possible")
    M = sxy / sxx
    I = float(ym - M * xm)  # noqa: E741 - the paper's symbol
    res = y - (M * x + I)
    s2 = float((res**2).sum()) / (n - 2)
    M_se = float(np.sqrt(s2 / sxx))
    I_se = float(np.sqrt(s2 * (1.0 / n + xm**2 / sxx)))
    tq = _t_ppf(0.5 + confidence / 2, n - 2)
    R2 = sxy**2 / (sxx * syy) if syy > 0 else float("nan")
    r = sxy / np.sqrt(sxx * syy) if syy > 0 else float("nan")
    x2 = float((x**2).sum())
    Mfix = float((x * y).sum()) / x2
    Mfix_se = float(np.sqrt(float(((y - Mfix * x) ** 2).sum()) / (n - 1) / x2))
    tq1 = _t_ppf(0.5 + confidence / 2, n - 1)
    dlt = y - x
    out = {
        "n_pairs": int(n),
        "M": float(M),
        "I": I,
        "R2": float(R2),
        "r": float(r),
        "Mfix": Mfix,
        "sigma": float(np.std(dlt, ddof=1)),
        "sigma_ddof": 1,
        "bias": float(dlt.mean()),
        "rms": float(np.sqrt(np.mean(dlt**2))),
        "M_se": M_se,
        "I_se": I_se,
        "Mfix_se": Mfix_se,
        "M_ci": [float(M - tq * M_se), float(M + tq * M_se)],
        "I_ci": [I - tq * I_se, I + tq * I_se],
        "Mfix_ci": [Mfix - tq1 * Mfix_se, Mfix + tq1 * Mfix_se],
        "confidence": float(confidence),
        "x_range": [float(x.min()), float(x.max())],
        "bootstrap": None,
    }
    if bootstrap and int(bootstrap) > 0:
        out["bootstrap"] = _bootstrap(x, y, int(bootstrap), int(seed), confidence)
    return out


@dataclass
class ValidationResult:
    """Pairs, passes and Table 2 statistics of one validation.

    Attributes
    ----------
    pairs : DataFrame
        One row per pair (see :func:`validate`).
    passes : DataFrame
        Every pass (paired or not), with ``paired`` and ``reason``.
    stats : dict
        ``{"cross_shore": {...}, "longshore": {...}}`` from :func:`regression_stats`.
    info : dict
        Parameters used, ADCP position and filter, counts.
    """

    pairs: pd.DataFrame
    passes: pd.DataFrame
    stats: dict
    info: dict = field(default_factory=dict)

    def report(self) -> dict:
        """JSON-ready report: the two components plus ``info``."""
        return {**self.stats, "info": self.info}


def _fmt_t(ts: float) -> str:
    return pd.Timestamp(ts, unit="s", tz="UTC").strftime("%Y-%m-%d %H:%M:%S")


def validate(
    drifters: pd.DataFrame,
    adcp,
    *,
    adcp_e: float,
    adcp_n: float,
    shore_normal_deg: float,
    max_distance_m: float = 5.0,
    pass_radius_m: float = 20.0,
    max_gap_s: float = 30.0,
    cutoff_hz: float = 0.05,
    order: int = 5,
    filter_adcp: bool = True,
    max_adcp_gap_s: float | None = None,
    use_edge_samples: bool = False,
    min_pairs: int = 3,
    confidence: float = 0.95,
    bootstrap: int = 0,
    seed: int = 0,
) -> ValidationResult:
    """Pair drifter and ADCP velocities at closest approach and compute Table 2.

    Parameters
    ----------
    drifters : DataFrame
        Velocity-stage table (``drifter``, ``time``, ``easting``, ``northing``,
        ``u``, ``v``, optional ``segment``, ``rejected``, ``edge``); u, v in m/s.
    adcp : AdcpProfiles
        Depth-averaged ADCP record (:mod:`driftproc.io.adcp`).
    adcp_e, adcp_n : float
        ADCP position in the drifters' projection, m.
    shore_normal_deg : float
        Bearing of onshore, degrees clockwise from true north.
    max_distance_m : float
        A pass gives a pair only if its closest approach is nearer than this, m.
    pass_radius_m : float
        Capture radius defining a pass, m (larger than ``max_distance_m``).
    max_gap_s : float
        A pass is split at a drifter time step longer than this, s.
    cutoff_hz, order : float, int
        Butterworth applied to the depth-averaged ADCP velocity.
    filter_adcp : bool
        Filter the ADCP velocity (False: it is already filtered).
    max_adcp_gap_s : float, optional
        Largest ADCP record spacing interpolated across, s (default 1.5 nominal
        intervals).
    use_edge_samples : bool
        Also use drifter samples flagged ``edge``.
    min_pairs : int
        Fewest pairs for statistics (at least 3).
    confidence : float
        Confidence level of the intervals.
    bootstrap, seed : int
        Bootstrap resamples (0: none) and seed.

    Returns
    -------
    ValidationResult
        ``pairs`` has ``drifter``, ``pass_id``, ``time``, ``distance_m``,
        ``easting``, ``northing``, ``u_drifter``, ``v_drifter``, ``u_adcp``,
        ``v_adcp`` (east/north, m/s), ``cross_drifter``, ``long_drifter``,
        ``cross_adcp``, ``long_adcp`` (m/s).

    Raises
    ------
    AnalysisError
        The ADCP record does not overlap the drifters in time, no drifter comes
        within ``max_distance_m``, no pass has ADCP data, or fewer than
        ``min_pairs`` pairs.
    """
    from driftproc.stages.frame import velocity_to_local

    if not max_distance_m > 0:
        raise ValueError(f"max_distance_m must be positive, got {max_distance_m!r}")
    if pass_radius_m < max_distance_m:
        raise ValueError(
            f"pass_radius_m ({pass_radius_m:g} m) must be at least max_distance_m ({max_distance_m:g} m)"
        )
    missing = [c for c in _REQUIRED if c not in drifters.columns]
    if missing:
        raise SchemaError(
            f"drifter table lacks column(s) {', '.join(missing)}; it must come from `driftproc velocity`"
        )
    drifters = drifters.reset_index(drop=True)
    usable = _usable(drifters, use_edge_samples)
    if not usable.any():
        raise AnalysisError("the drifter file has no usable velocity samples (all NaN, rejected or edge)")

    ta = adcp.time_s
    ua, va = np.asarray(adcp.u, float), np.asarray(adcp.v, float)
    if filter_adcp:
        uf, vf, finfo = filter_adcp_series(ta, ua, va, cutoff_hz=cutoff_hz, order=order)
        if not finfo.get("filtered", False) and "reason" in finfo:
            log.warning("ADCP: %s", finfo["reason"])
    else:
        uf, vf = ua.copy(), va.copy()
        finfo = {"filtered": False, "reason": "filter_adcp = false"}
    aok = np.isfinite(uf) & np.isfinite(vf)
    if not aok.any():
        raise AnalysisError("the ADCP record has no valid depth-averaged velocity (all cells invalid or in air)")
    dt_a = float(np.median(np.diff(ta))) if ta.size > 1 else float("nan")
    gap = float(max_adcp_gap_s) if max_adcp_gap_s is not None else 1.5 * dt_a

    td = _time_s(drifters["time"])[usable]
    a0, a1 = float(ta[aok].min()), float(ta[aok].max())
    d0, d1 = float(td.min()), float(td.max())
    if a1 < d0 or a0 > d1:
        raise AnalysisError(
            f"the ADCP record ({_fmt_t(a0)} to {_fmt_t(a1)} UTC) does not overlap the drifters "
            f"({_fmt_t(d0)} to {_fmt_t(d1)} UTC) in time; check the ADCP clock (time_offset_s)"
        )
    e = drifters["easting"].to_numpy(float)[usable]
    nn = drifters["northing"].to_numpy(float)[usable]
    dist_all = np.hypot(e - adcp_e, nn - adcp_n)
    during = (td >= a0) & (td <= a1)
    if not np.any(during & (dist_all < max_distance_m)):
        k = int(np.argmin(np.where(during, dist_all, np.inf)))
        drv = drifters["drifter"].astype(str).to_numpy()[usable]
        raise AnalysisError(
            f"no drifter came within {max_distance_m:g} m of the ADCP while it was recording: the "
            f"closest was {dist_all[k]:.1f} m ({drv[k]} at {_fmt_t(td[k])} UTC); check --adcp-position"
        )

    passes = find_passes(
        drifters, adcp_e=adcp_e, adcp_n=adcp_n, pass_radius_m=pass_radius_m,
        max_gap_s=max_gap_s, use_edge_samples=use_edge_samples,
    )
    tp = _time_s(passes["time"])
    ui, vi = interp_adcp(tp, ta, uf, vf, max_gap_s=gap)
    close = passes["distance_m"].to_numpy(float) < max_distance_m
    have = np.isfinite(ui) & np.isfinite(vi)
    reason = np.where(~close, "farther than max_distance_m", np.where(~have, "no ADCP velocity", ""))
    passes = passes.assign(paired=close & have, reason=reason, u_adcp=ui, v_adcp=vi)
    n_close = int(close.sum())
    if n_close == 0:  # cannot happen after the check above, kept for clarity of the contract
        raise AnalysisError(f"no pass came within {max_distance_m:g} m of the ADCP")
    take = passes["paired"].to_numpy()
    if not take.any():
        raise AnalysisError(
            f"no pairs: {n_close} pass(es) came within {max_distance_m:g} m of the ADCP, but the "
            "filtered ADCP velocity is missing at those times (in air, surface-trimmed, or a gap "
            f"longer than {gap:g} s)"
        )
    pp = passes[take].reset_index(drop=True)
    rows = drifters.loc[pp["row"].to_numpy()]
    ud, vd = rows["u"].to_numpy(float), rows["v"].to_numpy(float)
    ua_p, va_p = pp["u_adcp"].to_numpy(float), pp["v_adcp"].to_numpy(float)
    cd, ld = velocity_to_local(ud, vd, shore_normal_deg=shore_normal_deg)
    ca, la = velocity_to_local(ua_p, va_p, shore_normal_deg=shore_normal_deg)
    pairs = pd.DataFrame(
        {
            "drifter": pp["drifter"].to_numpy(),
            "pass_id": pp["pass_id"].to_numpy(),
            "time": pp["time"],
            "distance_m": pp["distance_m"].to_numpy(float),
            "easting": pp["easting"].to_numpy(float),
            "northing": pp["northing"].to_numpy(float),
            "u_drifter": ud,
            "v_drifter": vd,
            "u_adcp": ua_p,
            "v_adcp": va_p,
            "cross_drifter": cd,
            "long_drifter": ld,
            "cross_adcp": ca,
            "long_adcp": la,
        }
    )
    if "segment" in pp.columns:
        pairs.insert(2, "segment", pp["segment"].to_numpy())
    if len(pairs) < max(int(min_pairs), 3):
        raise AnalysisError(
            f"only {len(pairs)} pair(s) from {len(passes)} pass(es) (min_pairs = {max(int(min_pairs), 3)}); "
            "too few for the regression"
        )
    stats = {
        key: regression_stats(
            pairs[cx].to_numpy(float),
            pairs[cy].to_numpy(float),
            confidence=confidence, bootstrap=bootstrap, seed=seed,
        )
        for key, (cy, cx, _label) in COMPONENTS.items()
    }
    info = {
        "adcp_easting": float(adcp_e),
        "adcp_northing": float(adcp_n),
        "shore_normal_deg": float(shore_normal_deg),
        "max_distance_m": float(max_distance_m),
        "pass_radius_m": float(pass_radius_m),
        "max_gap_s": float(max_gap_s),
        "max_adcp_gap_s": gap,
        "use_edge_samples": bool(use_edge_samples),
        "adcp_filter": finfo,
        "n_passes": int(len(passes)),
        "n_passes_within_max_distance": n_close,
        "n_passes_without_adcp": int((close & ~have).sum()),
        "n_pairs": int(len(pairs)),
        "drifters": sorted(pairs["drifter"].unique().tolist()),
        "time_overlap": [_fmt_t(max(a0, d0)), _fmt_t(min(a1, d1))],
    }
    return ValidationResult(pairs=pairs, passes=passes, stats=stats, info=info)


def model_currents_for(adcp_cross_m_s, n: int = 7) -> list[float]:
    """Currents to simulate for a validation: the measured cross-shore range, m/s.

    ``n`` evenly spaced currents from the smallest to the largest measured
    cross-shore ADCP velocity (rounded outwards to 0.05 m/s), at least 0.5 m/s
    wide around their mean so the fitted gradient is not dominated by the
    simulator's rounding-level noise.

    Examples
    --------
    >>> model_currents_for([-0.12, 0.31], n=3)
    [-0.15, 0.1, 0.35]
    >>> model_currents_for([0.1, 0.12], n=3)
    [-0.15, 0.1, 0.35]
    """
    x = np.asarray(adcp_cross_m_s, float)
    x = x[np.isfinite(x)]
    if x.size == 0:
        raise ValueError("no finite cross-shore ADCP velocity to take the model's currents from")
    lo, hi = float(np.floor(x.min() / 0.05) * 0.05), float(np.ceil(x.max() / 0.05) * 0.05)
    if hi - lo < 0.5:
        mid = round(float(x.mean()) / 0.05) * 0.05
        lo, hi = mid - 0.25, mid + 0.25
    return [round(float(v), 10) for v in np.linspace(lo, hi, max(int(n), 2))]


def model_prediction(
    *,
    wave_height_m: float,
    wave_period_s: float,
    currents_m_s,
    depth_m: float | None = None,
    breaking_ratio: float = 0.6,
    roller_c=(2.0, 4.0, 6.0),
    n_parachutes: int = 2,
    config=None,
    workers: int | None = None,
) -> dict:
    """The simulator's predicted cross-shore regression ``drifter = M U + I`` for a day.

    The paper (section 5) sets its measured Table 2 gradients beside the model
    ("this agrees well with the modelling results for the longer period
    waves").  This runs :func:`driftproc.sim.bias.bias_from_conditions` for
    each roller size (the roller area is a free parameter of the model, so
    its range is the model's uncertainty for a day of unknown breaking) and
    reports the central value with two intervals.

    Parameters
    ----------
    wave_height_m, wave_period_s : float
        The day's wave height (m) and period (s).
    currents_m_s : sequence of float
        Cross-shore currents to simulate, m/s (see :func:`model_currents_for`).
    depth_m : float, optional
        Mean depth at the ADCP, m (default ``H / breaking_ratio``).
    breaking_ratio : float
    roller_c : sequence of float
        Roller sizes; the middle one (median) gives the central M, I.
    n_parachutes : int
        The assembly deployed (0-3).
    config : driftproc.sim.sweep.SimConfig, optional
    workers : int, optional

    Returns
    -------
    dict
        ``M, I`` (central roller), ``M_fit_ci, I_fit_ci`` (95 % intervals of
        the straight-line fit to the simulated E(U)), ``M_roller_range,
        I_roller_range`` (min/max over ``roller_c``), ``by_roller`` (M, I per
        c), ``per_current`` (``current_ms, error_ms`` of the central roller),
        the conditions and ``component = "cross_shore"``.  The model is 2-D
        (waves normal to the shore), so it predicts the cross-shore component
        only.
    """
    from driftproc.sim.bias import bias_from_conditions
    from driftproc.sim.stability import stability_line

    cs = sorted(float(c) for c in roller_c)
    if not cs:
        raise ValueError("give at least one roller size")
    central = cs[len(cs) // 2]
    fits = {}
    for c in cs:
        fits[c] = bias_from_conditions(
            height_m=wave_height_m, period_s=wave_period_s, roller_c=c, n_parachutes=n_parachutes,
            currents_m_s=currents_m_s, depth_m=depth_m, breaking_ratio=breaking_ratio, config=config,
            workers=workers,
        )
    b = fits[central]
    for w in b.conditions["warnings"]:
        log.warning("model: %s", w)
    Ms = [f.M for f in fits.values()]
    Is = [f.I for f in fits.values()]
    return {
        "component": "cross_shore",
        "M": b.M, "I": b.I, "M_fit_ci": b.M_ci, "I_fit_ci": b.I_ci,
        "M_roller_range": [min(Ms), max(Ms)], "I_roller_range": [min(Is), max(Is)],
        "roller_c": central, "roller_c_range": cs,
        "by_roller": [{"roller_c": c, "M": f.M, "I": f.I} for c, f in fits.items()],
        "wave_height_m": float(wave_height_m), "wave_period_s": float(wave_period_s),
        "depth_m": b.conditions["depth_m"], "n_parachutes": int(n_parachutes),
        "assembly_depth_m": b.conditions["assembly_depth_m"], "warnings": b.conditions["warnings"],
        "per_current": [{"current_ms": p["current_ms"], "error_ms": p["error_ms"]} for p in b.to_dict()["per_current"]],
        "stability": stability_line(pd.concat([f.runs for f in fits.values()], ignore_index=True), config),
    }


def compare_with_model(measured: dict, model: dict) -> dict:
    """Is the predicted M (I) inside the measured interval, and the measured inside the model's?

    Parameters
    ----------
    measured : dict
        :func:`regression_stats` of the cross-shore component (``M, I, M_ci, I_ci``).
    model : dict
        :func:`model_prediction`.

    Returns
    -------
    dict
        ``M_difference`` (measured minus model), ``I_difference``, and booleans
        ``model_M_in_measured_ci``, ``model_I_in_measured_ci``,
        ``measured_M_in_model_roller_range``, ``measured_I_in_model_roller_range``.

    Examples
    --------
    >>> c = compare_with_model({"M": 0.9, "I": 0.02, "M_ci": [0.8, 1.0], "I_ci": [0.0, 0.04]},
    ...                        {"M": 0.95, "I": 0.05, "M_roller_range": [0.93, 0.97],
    ...                         "I_roller_range": [0.04, 0.06]})
    >>> c["model_M_in_measured_ci"], c["model_I_in_measured_ci"], round(c["M_difference"], 2)
    (True, False, -0.05)
    """
    def inside(v, lohi):
        lo, hi = lohi
        return bool(np.isfinite(lo) and np.isfinite(hi) and lo <= v <= hi)

    return {
        "M_difference": float(measured["M"] - model["M"]),
        "I_difference": float(measured["I"] - model["I"]),
        "model_M_in_measured_ci": inside(model["M"], measured["M_ci"]),
        "model_I_in_measured_ci": inside(model["I"], measured["I_ci"]),
        "measured_M_in_model_roller_range": inside(measured["M"], model["M_roller_range"]),
        "measured_I_in_model_roller_range": inside(measured["I"], model["I_roller_range"]),
    }
