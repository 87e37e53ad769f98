"""GPS position-error analysis of stationary tests (Johnson & Pattiaratchi 2004, section 4).

A receiver left still records only its position error ``r`` (eq. 29,
``x~ = x + r``).  From such a record this module computes

* position statistics (:func:`position_statistics`): standard deviations,
  95 % radii, CEP50, DRMS and 2DRMS (Fig. 8);
* the datalogger's quantisation in metres (:func:`driftproc.geo.quantisation_m`);
* Welch spectra of the error, the SNR bound of eq. 45, the resolvable cutoff,
  the velocity error left after the chain and the Allan deviation, with the
  primitives of :mod:`driftproc.analysis.error_budget`;
* for receivers that log their own velocity (Doppler: RMC/VTG speed and course,
  UBX velN/velE), the measured Doppler velocity error next to the one predicted
  from the position error (:func:`doppler_error_analysis`);
* warnings when a record is not fit for the analysis (:func:`fitness_warnings`).

:func:`analyse_stationary` ties them together on ingest-stage tables and returns
the report that ``driftproc noise`` writes as ``noise.json``.

Gaps and outliers
-----------------
Statistics (Fig. 8 numbers) use every accepted fix: not ``rejected`` by ingest QC,
the first fix of a duplicated epoch only, and not an outlier.  Spectra and Allan
deviations need a regular time base: each receiver's fixes are put on a grid of
the median sampling interval ``dt`` (a fix goes to the nearest grid epoch; a
stationary receiver's true position does not change, so epoch jitter below
``dt/2`` is immaterial), runs of missing epochs up to ``max_fill_s`` are filled by
linear interpolation (the paper, section 2: gaps are rarely longer than 10 s and
are filled by interpolation) and longer gaps split the record into continuous
runs.  Welch spectra are pooled over every run at least one segment long
(weighted by each run's number of segments, degrees of freedom added); the Allan
deviation uses the longest run.  An *outlier* is a fix further than
``outlier_mad`` scaled median absolute deviations (``1.4826 MAD``, the Gaussian
sigma) from the median on either axis; outliers are left out of the statistics
and treated as missing epochs for the spectra (so an isolated one is
interpolated over).  The default of 8 scaled MADs removes a Gaussian fix with
probability 1e-15: only blunders go.

References
----------
Johnson, D. and Pattiaratchi, C. (2004). Application, modelling and validation of
surfzone drifters. *Coastal Engineering* 51, 455-471.

Percival, D. B. and Walden, A. T. (1993). *Spectral Analysis for Physical
Applications*. Cambridge University Press, section 6.17 (Welch's estimator,
eq. 292b).
"""

from __future__ import annotations

import dataclasses
import logging
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import pandas as pd

from driftproc.analysis.error_budget import (
    Spectrum,
    acceleration_error_std,
    allan_deviation,
    fde_coefficient_acceleration,
    fde_coefficient_velocity,
    filtered_position_error_std,
    pooled_welch,
    resolvable_cutoff,
    snr_bound,
    snr_interval,
    velocity_error_std,
)
from driftproc.errors import AnalysisError, SchemaError
from driftproc.geo import quantisation_m
from driftproc.schema import Flag

__all__ = [
    "NoiseParams",
    "position_statistics",
    "detect_resolution_arcmin",
    "sampling_interval_s",
    "regular_runs",
    "outlier_mask",
    "repeat_fraction",
    "fitness_warnings",
    "analyse_stationary",
    "deployment_runs",
    "doppler_error_analysis",
]

log = logging.getLogger(__name__)



# --------------------------------------------------------------------------- parameters
@dataclass(frozen=True)
class NoiseParams:
    """Parameters of the stationary-test analysis (the ``[noise]`` config table).

    Attributes
    ----------
    threshold : float
        Velocity signal-to-noise ratio (power ratio, 1) below which a frequency is
        not resolved (default 1).
    segment_s : float
        Welch segment length (s); the frequency resolution is ``1 / segment_s``.
    confidence : float
        Confidence level of the spectral intervals (default 0.95).
    max_fill_s : float
        Longest run of missing epochs (s) filled by linear interpolation; longer
        gaps split the record.
    outlier_mad : float
        Outlier threshold in scaled MADs from the median, per axis (0 disables).
    static_hold_fraction : float
        Warn of static hold when more than this fraction of consecutive fixes repeat
        the previous position exactly.
    min_frequency_hz : float
        Lowest frequency (Hz) the spectra should resolve.
    min_cycles : float
        Warn when the longest continuous run is shorter than ``min_cycles`` periods
        of ``min_frequency_hz``.
    resolution_arcmin : float
        Datalogger resolution of latitude and longitude (minutes of arc).
    filter_order : int
        Order of the zero-phase Butterworth low-pass the processed data get.
    fallback_cutoff_hz : float
        Cutoff (Hz) reported when no deployment signal is given (paper: 0.05 Hz).
    acceleration_stencil : {"paper", "three_point"}
        FDE coefficient used for the acceleration SNR: the paper's eq. 44 or the
        exact coefficient of the three-point stencil of eq. 42.
    cutoff_axis : {"min", "easting", "northing"}
        Which axis' cutoff is reported as ``cutoff_hz``: the lower of the two
        (default: every axis resolved), or one axis (the paper uses northings,
        its alongshore direction).
    """

    threshold: float = 1.0
    segment_s: float = 256.0
    confidence: float = 0.95
    max_fill_s: float = 10.0
    outlier_mad: float = 8.0
    static_hold_fraction: float = 0.5
    min_frequency_hz: float = 0.005
    min_cycles: float = 10.0
    resolution_arcmin: float = 1e-4
    filter_order: int = 5
    fallback_cutoff_hz: float = 0.05
    acceleration_stencil: str = "paper"
    cutoff_axis: str = "min"

    def __post_init__(self):
        pos = ("threshold", "segment_s", "min_frequency_hz", "min_cycles", "resolution_arcmin",
               "fallback_cutoff_hz")
        for name in pos:
            v = getattr(self, name)
            if not (np.isfinite(v) and v > 0):
                raise ValueError(f"noise parameter {name} must be a positive number, got {v!r}")
        for name in ("max_fill_s", "outlier_mad"):
            v = getattr(self, name)
            if not (np.isfinite(v) and v >= 0):
                raise ValueError(f"noise parameter {name} must be >= 0, got {v!r}")
        if not 0 < self.confidence < 1:
            raise ValueError(f"noise parameter confidence must lie in (0, 1), got {self.confidence!r}")
        if not 0 < self.static_hold_fraction <= 1:
            raise ValueError(
                f"noise parameter static_hold_fraction must lie in (0, 1], got {self.static_hold_fraction!r}"
            )
        fo = self.filter_order
        if isinstance(fo, bool) or int(fo) != fo or fo < 1:
            raise ValueError(f"noise parameter filter_order must be a positive integer, got {fo!r}")
        if self.cutoff_axis not in ("min", "easting", "northing"):
            raise ValueError(
                "noise parameter cutoff_axis must be 'min', 'easting' or 'northing', "
                f"got {self.cutoff_axis!r}"
            )
        if self.acceleration_stencil not in ("paper", "three_point"):
            raise ValueError(
                "noise parameter acceleration_stencil must be 'paper' or 'three_point', "
                f"got {self.acceleration_stencil!r}"
            )

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)


# --------------------------------------------------------------------------- statistics
def _as_1d(name: str, x) -> np.ndarray:
    a = np.asarray(x, dtype=float)
    if a.ndim != 1:
        raise ValueError(f"{name} must be one-dimensional, got shape {a.shape}")
    return a


def position_statistics(easting_m, northing_m, *, ddof: int = 1) -> dict[str, float]:
    """Scatter statistics of stationary fixes (paper section 4, Fig. 8).

    Deviations are taken from the mean position: ``e = E - mean(E)``,
    ``n = N - mean(N)``, radial distance ``d = sqrt(e^2 + n^2)``.

    Parameters
    ----------
    easting_m, northing_m : array_like, shape (n,)
        UTM easting and northing of the fixes (m); NaNs are not allowed.
    ddof : int
        Delta degrees of freedom of the standard deviations (default 1).

    Returns
    -------
    dict
        ``n_fixes``; ``mean_easting_m``, ``mean_northing_m``;
        ``std_easting_m``, ``std_northing_m`` (sample standard deviations, m);
        ``r95_easting_m``, ``r95_northing_m``: the 95th percentile of ``|e|`` and
        of ``|n|`` (m), the half-widths containing 95 % of the fixes on that axis
        -- the paper's "95 % of fixes fall within circles of radii 2.2 and 3.6 m"
        for eastings and northings;
        ``r95_m``: the 95th percentile of ``d`` (m), the 2-D circle holding 95 %;
        ``cep50_m``: the median of ``d`` (m), the circular error probable;
        ``drms_m = sqrt(std_e^2 + std_n^2)`` (m), the distance RMS;
        ``twodrms_m = 2 drms_m`` (m).
        Percentiles use numpy's default linear interpolation between order
        statistics.

    Examples
    --------
    >>> s = position_statistics([0.0, 2.0, 0.0, 2.0], [0.0, 0.0, 2.0, 2.0])
    >>> round(s["drms_m"], 4), round(s["cep50_m"], 4)
    (1.633, 1.4142)
    """
    e = _as_1d("easting_m", easting_m)
    n = _as_1d("northing_m", northing_m)
    if e.shape != n.shape:
        raise ValueError(f"easting_m and northing_m differ in length ({e.size} and {n.size})")
    if e.size < 2:
        raise AnalysisError(f"position statistics need at least 2 fixes, got {e.size}")
    if not (np.isfinite(e).all() and np.isfinite(n).all()):
        raise ValueError("easting_m and northing_m must be finite (drop missing fixes first)")
    me, mn = e.mean(), n.mean()
    de, dn = e - me, n - mn
    d = np.hypot(de, dn)
    se, sn = de.std(ddof=ddof), dn.std(ddof=ddof)
    drms = float(np.hypot(se, sn))
    return {
        "n_fixes": int(e.size),
        "mean_easting_m": float(me),
        "mean_northing_m": float(mn),
        "std_easting_m": float(se),
        "std_northing_m": float(sn),
        "r95_easting_m": float(np.quantile(np.abs(de), 0.95)),
        "r95_northing_m": float(np.quantile(np.abs(dn), 0.95)),
        "r95_m": float(np.quantile(d, 0.95)),
        "cep50_m": float(np.median(d)),
        "drms_m": drms,
        "twodrms_m": 2.0 * drms,
    }


def detect_resolution_arcmin(lat_deg, lon_deg, *, max_decimals: int = 6) -> float | None:
    """Resolution (minutes of arc) at which latitude and longitude were logged.

    The smallest ``10**-k`` (``k <= max_decimals``) such that every coordinate,
    written as degrees and decimal minutes, is a whole number of ``10**-k``
    minutes (to 1e-3 of that step).  ``None`` when no such ``k`` exists (e.g.
    positions converted from ECEF or logged in decimal degrees).

    >>> detect_resolution_arcmin([-32.0 - 1.2345 / 60], [115.0 + 44.0001 / 60])
    0.0001
    """
    vals = np.abs(np.concatenate([_as_1d("lat_deg", lat_deg), _as_1d("lon_deg", lon_deg)]))
    vals = vals[np.isfinite(vals)]
    if vals.size == 0:
        return None
    minutes = (vals - np.floor(vals)) * 60.0
    for k in range(0, max_decimals + 1):
        scaled = minutes * 10.0**k
        if np.all(np.abs(scaled - np.round(scaled)) < 1e-3):
            return float(10.0**-k)
    return None


# --------------------------------------------------------------------------- time base
def sampling_interval_s(time_s) -> float:
    """Nominal sampling interval (s): the median positive difference of the epoch times.

    >>> sampling_interval_s([0.0, 1.0, 2.0, 2.0, 3.01, 4.0, 6.0])
    1.0
    """
    t = np.unique(_as_1d("time_s", time_s))
    d = np.diff(t)
    d = d[d > 0]
    if d.size == 0:
        raise AnalysisError("cannot find a sampling interval: fewer than two distinct epochs")
    return float(np.round(np.median(d), 6))


def regular_runs(time_s, values: Sequence, *, dt_s: float, max_fill_s: float) -> list[dict]:
    """Put samples on a regular grid and cut it into continuous runs.

    Each sample goes to grid epoch ``k = round((t - t0) / dt_s)`` (the first
    sample of a grid epoch wins).  Missing epochs, and samples whose value is NaN,
    are filled by linear interpolation when a run of them lasts at most
    ``max_fill_s``; a longer run of missing epochs ends one continuous run and
    starts the next.

    Parameters
    ----------
    time_s : array_like, shape (n,)
        Epoch times (s), increasing.
    values : sequence of array_like, shape (n,)
        Series to regularise (e.g. easting and northing in m); NaN marks a sample
        to treat as missing (an outlier).
    dt_s : float
        Grid interval (s).
    max_fill_s : float
        Longest gap filled by interpolation (s).

    Returns
    -------
    list of dict
        One dict per run: ``time_s`` (grid times), ``values`` (list of filled
        arrays), ``n_filled`` (number of interpolated epochs).

    Examples
    --------
    >>> runs = regular_runs([0, 1, 2, 4, 5, 30, 31], [[0, 1, 2, 4, 5, 9, 9]], dt_s=1, max_fill_s=3)
    >>> [r["values"][0].tolist() for r in runs], [r["n_filled"] for r in runs]
    ([[0.0, 1.0, 2.0, 3.0, 4.0, 5.0], [9.0, 9.0]], [1, 0])
    """
    t = _as_1d("time_s", time_s)
    vals = [_as_1d("values", v) for v in values]
    if any(v.shape != t.shape for v in vals):
        raise ValueError("every series in values must have the length of time_s")
    if not (dt_s > 0):
        raise ValueError(f"dt_s must be positive, got {dt_s!r}")
    if t.size == 0:
        return []
    if np.any(np.diff(t) < 0):
        raise ValueError("time_s must be non-decreasing")
    k = np.round((t - t[0]) / dt_s).astype(np.int64)
    keep = np.r_[True, np.diff(k) > 0]
    k = k[keep]
    vals = [v[keep] for v in vals]
    valid = np.ones(k.size, dtype=bool)
    for v in vals:
        valid &= np.isfinite(v)
    k, vals = k[valid], [v[valid] for v in vals]
    if k.size == 0:
        return []
    max_missing = int(np.floor(max_fill_s / dt_s + 1e-9))
    step = np.diff(k)
    cut = np.flatnonzero(step - 1 > max_missing) + 1
    runs = []
    for idx in np.split(np.arange(k.size), cut):
        kk = k[idx]
        grid = np.arange(kk[0], kk[-1] + 1)
        filled = [np.interp(grid, kk, v[idx]) for v in vals]
        runs.append(
            {
                "time_s": t[0] + grid * dt_s,
                "values": filled,
                "n_filled": int(grid.size - kk.size),
            }
        )
    return runs


def outlier_mask(*axes, k_mad: float = 8.0) -> np.ndarray:
    """True for samples further than ``k_mad`` scaled MADs from the median on any axis.

    The scale of an axis is ``1.4826 * median(|x - median(x)|)`` (the Gaussian
    sigma).  An axis whose MAD is zero (most samples identical, as in static hold)
    is not screened.  ``k_mad = 0`` disables the screen.

    >>> outlier_mask(np.r_[np.linspace(-1.0, 1.0, 7), 50.0], k_mad=8).tolist()
    [False, False, False, False, False, False, False, True]
    """
    if not axes:
        raise ValueError("outlier_mask needs at least one axis")
    arrs = [_as_1d("axis", a) for a in axes]
    out = np.zeros(arrs[0].shape, dtype=bool)
    if k_mad == 0:
        return out
    for a in arrs:
        med = np.median(a)
        scale = 1.4826 * np.median(np.abs(a - med))
        if scale > 0:
            out |= np.abs(a - med) > k_mad * scale
    return out


# --------------------------------------------------------------------------- fitness
def repeat_fraction(a, b) -> float:
    """Fraction of consecutive samples whose ``(a, b)`` equals the previous sample's exactly.

    >>> repeat_fraction([1, 1, 1, 2], [5, 5, 5, 5])
    0.6666666666666666
    """
    a = _as_1d("a", a)
    b = _as_1d("b", b)
    if a.size < 2:
        return 0.0
    return float(np.mean((np.diff(a) == 0) & (np.diff(b) == 0)))


#: a stationary test whose scatter exceeds this (m, std of either axis) is not stationary:
#: stand-alone GPS errors are 1-5 m (the paper's 1.24 / 1.98 m)
MOVING_STD_M = 15.0


def fitness_warnings(checks: dict, params: NoiseParams) -> list[dict]:
    """Warnings when a record is not fit for a stationary-test analysis.

    Parameters
    ----------
    checks : dict
        Measured quantities: ``repeat_fraction``, ``n_distinct_positions``,
        ``n_used``, ``n_fix_2d``, ``n_duplicate_epochs``, ``n_rows``,
        ``longest_run_s``, ``n_gaps``, ``n_filled``, ``n_outliers``,
        ``nperseg_reduced`` (see :func:`analyse_stationary`).
    params : NoiseParams

    Returns
    -------
    list of dict
        ``{"code": ..., "message": ...}``; codes ``not_stationary``, ``static_hold``, ``fix_2d``,
        ``duplicate_epochs``, ``short_record``, ``gaps``, ``outliers``,
        ``short_segment``.
    """
    w = []
    sm = checks.get("std_max_m", 0.0)
    if sm > MOVING_STD_M:
        w.append({"code": "not_stationary", "message": (
            f"the position scatter is {sm:.1f} m (standard deviation), far beyond the few metres of "
            f"a GPS receiver's error (> {MOVING_STD_M:g} m): either the receiver moved (this is not a "
            "stationary test, and the figures describe its motion) or its fixes are unusually "
            "poor; check before using this report for `filter`/`velocity`")})
    rf = checks.get("repeat_fraction", 0.0)
    if rf > params.static_hold_fraction:
        w.append({"code": "static_hold", "message": (
            f"{100 * rf:.0f} % of consecutive fixes repeat the previous position exactly "
            f"({checks.get('n_distinct_positions')} distinct positions in {checks.get('n_used')} fixes): "
            "the receiver is in static hold (or the error is below the logger's resolution); "
            "its scatter and spectra do not describe the position error - disable static hold")})
    n2 = checks.get("n_fix_2d", 0)
    if n2:
        w.append({"code": "fix_2d", "message": (
            f"{n2} of {checks.get('n_rows')} fixes "
            f"({100 * n2 / max(checks.get('n_rows', 1), 1):.0f} %) are 2-D "
            "fixes (altitude held): their errors are not representative of 3-D fixes")})
    nd = checks.get("n_duplicate_epochs", 0)
    if nd:
        w.append({"code": "duplicate_epochs", "message": (
            f"{nd} of {checks.get('n_rows')} records repeat an epoch already logged; "
            "only the first record of each epoch is used")})
    need = params.min_cycles / params.min_frequency_hz
    run = checks.get("longest_run_s", 0.0)
    if run < need:
        w.append({"code": "short_record", "message": (
            f"the longest continuous run lasts {run:.0f} s, shorter than {params.min_cycles:g} periods "
            f"of {params.min_frequency_hz:g} Hz ({need:.0f} s): the lowest frequencies are poorly "
            "resolved and the statistics have few independent samples")})
    if checks.get("nperseg_reduced"):
        w.append({"code": "short_segment", "message": (
            f"no continuous run is {params.segment_s:g} s long; the Welch segment was shortened to "
            f"{checks['segment_used_s']:g} s (frequency resolution {1 / checks['segment_used_s']:.4g} Hz)")})
    ng = checks.get("n_gaps", 0)
    if ng:
        w.append({"code": "gaps", "message": (
            f"{ng} gap(s) longer than {params.max_fill_s:g} s split the record into "
            f"{ng + 1} continuous runs; spectra are pooled over the runs")})
    no = checks.get("n_outliers", 0)
    if no:
        w.append({"code": "outliers", "message": (
            f"{no} fix(es) further than {params.outlier_mad:g} scaled MADs from the median "
            "were left out of the statistics and interpolated over in the spectra")})
    return w


# --------------------------------------------------------------------------- tables
_REQ = ("time", "easting", "northing")
AXES = ("easting", "northing")


def _time_s(series: pd.Series) -> np.ndarray:
    t = pd.to_datetime(series, utc=True)
    return (t - t.iloc[0]).dt.total_seconds().to_numpy(dtype=float)


def _receiver_checks(g: pd.DataFrame, params: NoiseParams):
    """Accepted fixes, outlier mask and data-fitness quantities of one receiver."""
    n_rows = len(g)
    g = g.sort_values("time", kind="stable")
    tsec = _time_s(g["time"])
    flag = g["flag"].to_numpy(dtype=np.int64) if "flag" in g else np.zeros(n_rows, np.int64)
    dup = pd.Series(tsec).duplicated().to_numpy() | (flag & int(Flag.DUPLICATE_EPOCH) != 0)
    rej = g["rejected"].to_numpy(dtype=bool) if "rejected" in g else np.zeros(n_rows, bool)
    finite = np.isfinite(g["easting"].to_numpy(float)) & np.isfinite(g["northing"].to_numpy(float))
    use = ~rej & ~dup & finite
    fix2d = int(np.count_nonzero((flag & int(Flag.FIX_2D)) != 0))
    u = g.loc[use]
    e = u["easting"].to_numpy(float)
    n = u["northing"].to_numpy(float)
    t = tsec[use]
    if "lat" in u and "lon" in u:
        la, lo = u["lat"].to_numpy(float), u["lon"].to_numpy(float)
    else:
        la = lo = None
    rpt = repeat_fraction(la, lo) if la is not None else repeat_fraction(e, n)
    ndist = int(pd.DataFrame({"a": e, "b": n}).drop_duplicates().shape[0])
    out = outlier_mask(e, n, k_mad=params.outlier_mad) if e.size else np.zeros(0, bool)
    return {
        "t": t, "e": e, "n": n, "lat": la, "lon": lo, "out": out,
        "t0": pd.to_datetime(g["time"], utc=True).iloc[0],
        "checks": {
            "n_rows": int(n_rows),
            "n_rejected": int(np.count_nonzero(rej)),
            "n_duplicate_epochs": int(np.count_nonzero(dup)),
            "n_fix_2d": fix2d,
            "n_used": int(e.size),
            "n_outliers": int(np.count_nonzero(out)),
            "repeat_fraction": rpt,
            "n_distinct_positions": ndist,
        },
    }


def deployment_runs(deployment: pd.DataFrame, *,
                    max_fill_s: float) -> tuple[list[list[np.ndarray]], float, str]:
    """Detrended continuous runs of a deployment's displacement signal.

    Uses ``easting``/``northing`` (``x``/``y`` if those are absent) of the fixes
    not ``rejected``, per drifter and per ``segment`` when the table has one (a
    ``gaps`` stage file; segment -1 is dropped), else per run found by
    :func:`regular_runs`.  Each run is linearly detrended (the mean drift of the
    drifter is not a fluctuation the filter has to resolve).

    Returns
    -------
    runs : list of [ndarray, ndarray]
        Detrended (first axis, second axis) per run (m).
    dt_s : float
        Sampling interval (s).
    axes : str
        ``"easting/northing"`` or ``"x/y"``.
    """
    from scipy.signal import detrend

    if {"easting", "northing"} <= set(deployment.columns):
        a, b, axes = "easting", "northing", "easting/northing"
    elif {"x", "y"} <= set(deployment.columns):
        a, b, axes = "x", "y", "x/y"
    else:
        raise SchemaError("the deployment table has neither easting/northing nor x/y columns")
    if "time" not in deployment:
        raise SchemaError("the deployment table has no time column")
    d = deployment
    if "rejected" in d:
        d = d.loc[~d["rejected"].to_numpy(bool)]
    if "drifter" not in d:
        d = d.assign(drifter="D")
    groups = ["drifter"] + (["segment"] if "segment" in d else [])
    dts = []
    pieces = []
    for key, g in d.groupby(groups, sort=True):
        if "segment" in d and int(key[-1]) < 0:
            continue
        g = g.sort_values("time", kind="stable")
        t = _time_s(g["time"])
        if t.size < 2:
            continue
        dts.append(sampling_interval_s(t))
        pieces.append((t, g[a].to_numpy(float), g[b].to_numpy(float)))
    if not pieces:
        raise AnalysisError("the deployment table holds no usable fixes")
    dt = float(np.median(dts))
    runs = []
    for t, xa, xb in pieces:
        for r in regular_runs(t, [xa, xb], dt_s=dt, max_fill_s=max_fill_s):
            if r["time_s"].size >= 3:
                runs.append([detrend(r["values"][0]), detrend(r["values"][1])])
    return runs, dt, axes


def _ci(spec: Spectrum, name: str) -> Spectrum:
    """A copy of ``spec`` whose psd is one of its interval bounds (for interpolation)."""
    return dataclasses.replace(spec, psd=getattr(spec, name))


def _spectra_on(f_target, spec: Spectrum):
    """Error PSD interpolated onto another frequency grid (NaN outside its range)."""
    same = spec.frequency_hz.size == f_target.size and np.allclose(spec.frequency_hz, f_target)
    if same:
        return spec.psd
    return np.interp(f_target, spec.frequency_hz, spec.psd, left=np.nan, right=np.nan)


def _warn(code: str, message: str) -> dict:
    return {"code": code, "message": message}


def _analyse_receiver(rid: str, g: pd.DataFrame, p: NoiseParams) -> dict:
    """Statistics, regular runs and fitness checks of one stationary receiver."""
    r = _receiver_checks(g, p)
    ck = r["checks"]
    if ck["n_used"] - ck["n_outliers"] < 2:
        return {"checks": ck,
                "warnings": [_warn("no_fixes", f"{rid}: fewer than 2 usable fixes; receiver skipped")]}
    keep = ~r["out"]
    st = position_statistics(r["e"][keep], r["n"][keep])
    dt = sampling_interval_s(r["t"])
    # deviations from the receiver's mean; outliers become NaN (missing epochs)
    e_dev = np.where(keep, r["e"] - st["mean_easting_m"], np.nan)
    n_dev = np.where(keep, r["n"] - st["mean_northing_m"], np.nan)
    runs = regular_runs(r["t"], [e_dev, n_dev], dt_s=dt, max_fill_s=p.max_fill_s)
    lens = [x["time_s"].size for x in runs]
    ck.update({
        "sampling_interval_s": dt,
        "duration_s": float(r["t"][-1] - r["t"][0]),
        "n_runs": len(runs),
        "n_gaps": max(len(runs) - 1, 0),
        "n_filled": int(sum(x["n_filled"] for x in runs)),
        "longest_run_s": float(max(lens) * dt) if lens else 0.0,
        "std_max_m": float(max(st["std_easting_m"], st["std_northing_m"])),
    })
    if r["lat"] is not None:
        lat_mean = float(np.nanmean(r["lat"]))
        lon_mean = float(np.nanmean(r["lon"]))
        q: tuple[float | None, float | None] = quantisation_m(lat_mean, resolution_arcmin=p.resolution_arcmin)
        det = detect_resolution_arcmin(r["lat"], r["lon"])
        qd: tuple[float | None, float | None] = (
            quantisation_m(lat_mean, resolution_arcmin=det) if det else (None, None))
    else:
        lat_mean, lon_mean, det = None, None, None
        q, qd = (None, None), (None, None)
    return {
        "start_time": r["t0"].isoformat(),
        **st,
        "duration_s": ck["duration_s"],
        "sampling_interval_s": dt,
        "mean_lat_deg": lat_mean,
        "mean_lon_deg": lon_mean,
        "quantisation_easting_m": q[0],
        "quantisation_northing_m": q[1],
        "detected_resolution_arcmin": det,
        "detected_quantisation_easting_m": qd[0],
        "detected_quantisation_northing_m": qd[1],
        "checks": ck,
        "_runs": runs,
        "_dev": (e_dev[keep], n_dev[keep]),
    }


def _error_spectra(good: dict, p: NoiseParams):
    """Pooled Welch spectra of the error over every receiver's runs at the common interval."""
    dts = sorted({rec["sampling_interval_s"] for rec in good.values()})
    dt = dts[0]
    warns = []
    if len(dts) > 1:
        warns.append(_warn("sampling_mismatch", (
            f"receivers are sampled at different intervals ({', '.join(f'{d:g}' for d in dts)} s); "
            f"only those at {dt:g} s enter the pooled spectra")))
    runs = [x for rec in good.values() if rec["sampling_interval_s"] == dt for x in rec["_runs"]]
    fs = 1.0 / dt
    longest = max(x["time_s"].size for x in runs)
    nper = int(round(p.segment_s * fs))
    reduced = longest < nper
    if reduced:
        nper = int(longest)
    if nper < 8:
        raise AnalysisError(
            f"the longest continuous run has only {longest} samples; too short for a spectrum")
    spec = {ax: pooled_welch([x["values"][i] for x in runs], fs_hz=fs, nperseg=nper, confidence=p.confidence)
            for i, ax in enumerate(AXES)}
    return spec, runs, dt, reduced, warns


def _allan_longest(runs: list, dt: float) -> dict:
    """Allan deviation of both axes on the longest continuous run."""
    lr = max(runs, key=lambda x: x["time_s"].size)
    allan: dict[str, Any] = {}
    for i, ax in enumerate(AXES):
        a = allan_deviation(lr["values"][i], fs_hz=1.0 / dt)
        allan["tau_s"] = a["tau_s"]
        allan[f"adev_{ax}_m"] = a["adev_m"]
        allan[f"adev_err_{ax}_m"] = a["adev_err_m"]
    allan["run_duration_s"] = float(lr["time_s"].size * dt)
    return allan


def _deployment_snr(deployment: pd.DataFrame, spec: dict, dt: float, p: NoiseParams) -> dict:
    """Signal spectra of a deployment, eq. 45 SNRs per axis and the cutoff."""
    druns, ddt, axes = deployment_runs(deployment, max_fill_s=p.max_fill_s)
    warns = []
    if axes != "easting/northing":
        warns.append(_warn("deployment_axes", "the deployment has no easting/northing; its x/y signal is "
                                              "compared with the easting/northing error"))
    if not np.isclose(ddt, dt):
        warns.append(_warn("sampling_mismatch", (
            f"the deployment is sampled every {ddt:g} s, the stationary test every {dt:g} s; "
            "the error spectrum is interpolated onto the deployment's frequencies")))
    dfs = 1.0 / ddt
    dn = int(round(p.segment_s * dfs))
    dlong = max((r[0].size for r in druns), default=0)
    if dlong < dn:
        dn = max(int(dlong), 8)
    sig = {ax: pooled_welch([r[i] for r in druns], fs_hz=dfs, nperseg=dn, confidence=p.confidence)
           for i, ax in enumerate(AXES)}
    f = sig["easting"].frequency_hz
    cu = fde_coefficient_velocity(f, dt_s=ddt)
    ca = fde_coefficient_acceleration(f, dt_s=ddt, stencil=p.acceleration_stencil)
    snr: dict[str, Any] = {"frequency_hz": f}
    cut = {}
    for ax in AXES:
        pe = _spectra_on(f, spec[ax])
        pe_ci = (_spectra_on(f, _ci(spec[ax], "ci_low")), _spectra_on(f, _ci(spec[ax], "ci_high")))
        snr[f"velocity_{ax}"] = snr_bound(sig[ax].psd, pe, cu)
        snr[f"acceleration_{ax}"] = snr_bound(sig[ax].psd, pe, ca)
        lo, hi = snr_interval(sig[ax], pe_ci, cu)
        snr[f"velocity_{ax}_low"], snr[f"velocity_{ax}_high"] = lo, hi
        cut[ax] = resolvable_cutoff(f, snr[f"velocity_{ax}"], threshold=p.threshold, snr_low=lo, snr_high=hi)
    vals = [c.cutoff_hz for ax, c in cut.items() if p.cutoff_axis in ("min", ax)]
    if any(np.isnan(v) for v in vals):
        cutoff = float("nan")
        warns.append(_warn("no_cutoff", (
            f"the velocity signal-to-noise ratio is below {p.threshold:g} already at the lowest "
            f"frequency ({f[0]:.4g} Hz): no band of the deployment is resolved")))
    else:
        cutoff = float(min(vals))
    for ax, c in cut.items():
        if c.rule == "never_below":
            warns.append(_warn("no_crossing", (
                f"{ax}: the velocity signal-to-noise ratio never falls below {p.threshold:g}; "
                f"the cutoff is the highest frequency analysed ({c.cutoff_hz:.4g} Hz)")))
        if c.rises_again:
            warns.append(_warn("snr_rises_again", (
                f"{ax}: the velocity signal-to-noise ratio rises above {p.threshold:g} again above "
                f"the cutoff (crossings at {', '.join(f'{x:.4g}' for x in c.crossings_hz)} Hz); "
                "the cutoff is the first down-crossing")))
    info = {
        "n_runs": len(druns),
        "sampling_interval_s": ddt,
        "axes": axes,
        "segment_s": dn / dfs,
        "frequency_hz": f,
    }
    for ax in AXES:
        info[f"signal_psd_{ax}_m2_hz"] = sig[ax].psd
        info[f"signal_ci_low_{ax}_m2_hz"] = sig[ax].ci_low
        info[f"signal_ci_high_{ax}_m2_hz"] = sig[ax].ci_high
    return {"cutoff": cutoff, "cut": cut, "snr": snr, "dt": ddt, "info": info, "warnings": warns}


#: cutoffs (Hz) at which the velocity error is tabulated for other filter choices
_TABLE_CUTOFFS_HZ = (0.01, 0.02, 0.03, 0.05, 0.075, 0.1, 0.15, 0.2, 0.3)


def _processing_errors(spec: dict, dt_s: float, cutoff_hz: float | None, order: int) -> dict:
    """Velocity, acceleration and filtered-position error std per axis at one cutoff."""
    out: dict[str, dict] = {k: {} for k in ("vel", "vel_raw", "acc", "acc_raw", "pos", "table")}
    nyq = 0.5 / dt_s
    table_fc = [fc for fc in _TABLE_CUTOFFS_HZ if fc < nyq]
    for ax in AXES:
        keep = spec[ax].frequency_hz <= nyq + 1e-12
        f, pe = spec[ax].frequency_hz[keep], spec[ax].psd[keep]
        out["vel"][ax] = velocity_error_std(f, pe, cutoff_hz=cutoff_hz, dt_s=dt_s, order=order)
        out["vel_raw"][ax] = velocity_error_std(f, pe, cutoff_hz=None, dt_s=dt_s, order=order)
        out["acc"][ax] = acceleration_error_std(f, pe, cutoff_hz=cutoff_hz, dt_s=dt_s, order=order)
        out["acc_raw"][ax] = acceleration_error_std(f, pe, cutoff_hz=None, dt_s=dt_s, order=order)
        out["pos"][ax] = filtered_position_error_std(f, pe, cutoff_hz=cutoff_hz, dt_s=dt_s, order=order)
        out["table"][ax] = [velocity_error_std(f, pe, cutoff_hz=fc, dt_s=dt_s, order=order) for fc in table_fc]
    out["table"]["cutoff_hz"] = table_fc
    return out


def _doppler_runs(g: pd.DataFrame, p: NoiseParams, dt: float):
    """Doppler velocity (m/s) of one stationary receiver on the regular grid: runs, samples, QC counts."""
    from driftproc.stages.velocity import doppler_east_north, doppler_qc

    g = g.sort_values("time", kind="stable")
    t = _time_s(g["time"])
    rej = g["rejected"].to_numpy(dtype=bool) if "rejected" in g else np.zeros(len(g), bool)
    use = ~rej & ~pd.Series(t).duplicated().to_numpy()
    u, v = doppler_east_north(*(g[c].to_numpy(dtype=float) if c in g.columns else None
                                for c in ("sog", "cog", "vel_e", "vel_n")))
    t, u, v = t[use], u[use], v[use]
    q = doppler_qc(u, v)
    u = np.where(q["bad"], np.nan, u)
    v = np.where(q["bad"], np.nan, v)
    runs = regular_runs(t, [u, v], dt_s=dt, max_fill_s=p.max_fill_s)
    ok = np.isfinite(u) & np.isfinite(v)
    return runs, u[ok], v[ok], {k: q[k] for k in ("missing", "stale", "spikes", "too_fast")}


def doppler_error_analysis(track: pd.DataFrame, position_spectra: dict, *, dt_s: float, params: NoiseParams,
                           deployment_info: dict | None = None) -> dict | None:
    """Velocity error of the receiver's Doppler velocity, measured on a stationary log.

    A still receiver's Doppler velocity (RMC speed and course, UBX velN/velE,
    :func:`driftproc.stages.velocity.doppler_east_north`) is its velocity error.
    Next to it, the velocity error the paper's method leaves, predicted from the
    position-error spectrum ``P_E``: centred differences give
    ``S_P(f) = P_E(f) sin^2(2 pi f dt) / dt^2`` (eq. 36), while the Doppler error
    ``S_D(f)`` is measured directly (no differencing).  After the zero-phase
    filter of cutoff ``f_c`` the error standard deviations are
    ``sqrt(int S |H|^4 df)``, tabulated per cutoff for both.

    ``crossover_hz`` is the first frequency, from the lowest up, where ``S_D``
    falls below ``S_P`` (``driftproc velocity --source fused --crossover-hz``
    should be at or above it; ``None`` when the Doppler error is already the
    smaller at the lowest resolved frequency, listed as ``crossover_below_hz``).
    With a deployment, the Doppler cutoff is where the deployment's velocity
    signal ``(2 pi f)^2 P_signal(f)`` falls below ``threshold * S_D`` (eq. 45
    without the differencing coefficient); the positions' cutoff is the paper's.

    Returns
    -------
    dict or None
        None when the log has no Doppler fields; ``{"skipped": reason}`` when
        they hold no measurement (nearly all exact zeros: static hold); else ``n_samples``,
        ``mean_east_m_s``, ``mean_north_m_s`` (bias), ``std_east_m_s``,
        ``std_north_m_s``, ``rms_speed_m_s``, ``speed_p95_m_s``, ``qc`` counts,
        ``spectra`` (``frequency_hz``, ``doppler_psd_{axis}_m2_s2_hz``,
        ``positions_psd_{axis}_m2_s2_hz``), ``velocity_error_std_by_cutoff_m_s``
        (``cutoff_hz`` and per source and axis), ``velocity_error_std_unfiltered_m_s``,
        ``crossover_hz``, ``cutoff_doppler_hz`` and ``fields`` (per receiver, with rates).
    """
    from driftproc.analysis.error_budget import (
        butterworth_zero_phase_power,
        centred_difference_power,
    )
    from driftproc.stages.velocity import doppler_fields

    fields = doppler_fields(track.assign(drifter=track["drifter"]) if "drifter" in track else
                            track.assign(drifter="receiver"))
    if not any(r["fields"] for r in fields.values()):
        if any(r.get("placeholder_fields") for r in fields.values()):  # speed 0.000 at every epoch
            return {"skipped": (
                "every Doppler velocity is exactly zero: the receiver holds its velocity at zero when "
                "still (static hold) or the logger writes no speed; its Doppler error cannot be measured "
                "from this log")}
        return None
    tr = track if "drifter" in track else track.assign(drifter="receiver")
    runs, us, vs, qc = [], [], [], {"missing": 0, "stale": 0, "spikes": 0, "too_fast": 0}
    for rid, g in tr.groupby("drifter", sort=True):
        if not fields.get(str(rid), {}).get("fields"):
            continue
        r, u, v, q = _doppler_runs(g, params, dt_s)
        runs += r
        us.append(u)
        vs.append(v)
        for k in qc:
            qc[k] += q[k]
    u, v = np.concatenate(us), np.concatenate(vs)
    if u.size < 2:
        return {"skipped": "the Doppler velocity has fewer than 2 usable samples"}
    zero = float(np.mean((u == 0) & (v == 0)))
    if zero > params.static_hold_fraction:
        return {"skipped": (
            f"{100 * zero:.0f} % of the Doppler velocities are exactly zero: the receiver holds its "
            "velocity at zero when still (static hold) or the logger writes no speed; its Doppler "
            "error cannot be measured from this log")}
    nper = position_spectra["easting"].nperseg
    fs = 1.0 / dt_s
    long_runs = [r for r in runs if r["time_s"].size >= nper]
    if not long_runs:
        raise AnalysisError(
            f"no continuous run of Doppler velocity is {nper * dt_s:g} s long (the Welch segment)")
    f = position_spectra["easting"].frequency_hz
    keep = f <= 0.5 * fs + 1e-12
    f = f[keep]
    D2 = centred_difference_power(f, dt_s=dt_s)
    out: dict[str, Any] = {
        "fields": fields,
        "n_samples": int(u.size),
        "mean_east_m_s": float(np.mean(u)),
        "mean_north_m_s": float(np.mean(v)),
        "std_east_m_s": float(np.std(u, ddof=1)),
        "std_north_m_s": float(np.std(v, ddof=1)),
        "rms_speed_m_s": float(np.sqrt(np.mean(u * u + v * v))),
        "speed_p95_m_s": float(np.quantile(np.hypot(u, v), 0.95)),
        "qc": qc,
        "spectra": {"frequency_hz": f},
    }
    table_fc = [fc for fc in _TABLE_CUTOFFS_HZ if fc < 0.5 * fs]
    by = {"cutoff_hz": table_fc}
    unf: dict[str, dict] = {"doppler": {}, "positions": {}}
    ratio_parts = []
    for i, (ax, vax) in enumerate((("easting", "east"), ("northing", "north"))):
        sd = pooled_welch([r["values"][i] for r in long_runs], fs_hz=fs, nperseg=nper,
                          confidence=params.confidence).psd[keep]
        sp = position_spectra[ax].psd[keep] * D2
        out["spectra"][f"doppler_psd_{vax}_m2_s2_hz"] = sd
        out["spectra"][f"positions_psd_{vax}_m2_s2_hz"] = sp
        ratio_parts.append((sd, sp))

        def std(S, fc):
            g = np.ones_like(f) if fc is None else butterworth_zero_phase_power(
                f, cutoff_hz=fc, fs_hz=fs, order=params.filter_order)
            return float(np.sqrt(np.trapezoid(np.r_[0.0, S * g], np.r_[0.0, f])))

        by[f"doppler_{vax}"] = [std(sd, fc) for fc in table_fc]
        by[f"positions_{vax}"] = [std(sp, fc) for fc in table_fc]
        unf["doppler"][vax] = std(sd, None)
        unf["positions"][vax] = std(sp, None)
    out["velocity_error_std_by_cutoff_m_s"] = by
    out["velocity_error_std_unfiltered_m_s"] = unf
    sd_tot = ratio_parts[0][0] + ratio_parts[1][0]
    sp_tot = ratio_parts[0][1] + ratio_parts[1][1]
    out["crossover_hz"] = out["crossover_below_hz"] = None
    try:
        with np.errstate(divide="ignore", invalid="ignore"):
            c = resolvable_cutoff(f, sd_tot / sp_tot, threshold=1.0)
        out["crossover_hz"] = float(c.cutoff_hz) if c.rule == "first_downcrossing" else None
        out["crossover_below_hz"] = float(f[0]) if c.rule == "below_at_lowest" else None
    except AnalysisError:  # no finite ratio (e.g. zero spectra)
        pass
    out["cutoff_doppler_hz"] = None
    if deployment_info is not None:
        fd = deployment_info["frequency_hz"]
        sig = (2 * np.pi * fd) ** 2 * (deployment_info["signal_psd_easting_m2_hz"]
                                        + deployment_info["signal_psd_northing_m2_hz"])
        noise_d = np.interp(fd, f, sd_tot, left=np.nan, right=np.nan)
        try:
            with np.errstate(divide="ignore", invalid="ignore"):
                cd = resolvable_cutoff(fd, sig / noise_d, threshold=params.threshold)
            out["cutoff_doppler_hz"] = float(cd.cutoff_hz) if np.isfinite(cd.cutoff_hz) else None
            out["cutoff_doppler_rule"] = cd.rule
        except AnalysisError:
            out["cutoff_doppler_rule"] = "no finite ratio"
    return out


def analyse_stationary(
    track: pd.DataFrame,
    *,
    deployment: pd.DataFrame | None = None,
    params: NoiseParams | None = None,
) -> dict[str, Any]:
    """The full stationary-test analysis of section 4 on an ingest-stage table.

    Parameters
    ----------
    track : DataFrame
        Ingest-stage rows (``time`` UTC, ``easting``, ``northing`` in m; optional
        ``drifter``, ``lat``, ``lon``, ``flag``, ``rejected``).  Each ``drifter``
        is one stationary receiver; statistics and spectra are pooled over
        receivers (deviations from each receiver's own mean) and also reported per
        receiver.
    deployment : DataFrame, optional
        A deployment's ingest/gaps-stage table: its displacement spectrum ``|Z|^2``
        gives the signal-to-noise ratios and the cutoff.
    params : NoiseParams, optional

    Returns
    -------
    dict
        The report written as ``noise.json`` (arrays as ndarrays): the statistics
        of :func:`position_statistics`, ``quantisation_*_m``, ``spectra``,
        ``fde``, ``snr``, ``cutoff_hz`` and how it was chosen,
        ``velocity_error_std_m_s`` per axis (at ``cutoff_hz``, and tabulated at
        other cutoffs in ``velocity_error_std_by_cutoff_m_s``), ``allan``,
        ``warnings``, ``receivers`` and the ``parameters``.  The deviations (for
        the scatter plot) are under ``"_scatter"``.
    """
    p = params or NoiseParams()
    missing = [c for c in _REQ if c not in track.columns]
    if missing:
        raise SchemaError(f"the stationary table lacks column(s) {', '.join(missing)}")
    if len(track) == 0:
        raise AnalysisError("the stationary log holds no fixes")
    tr = track if "drifter" in track else track.assign(drifter="receiver")
    receivers = {str(rid): _analyse_receiver(str(rid), g, p) for rid, g in tr.groupby("drifter", sort=True)}
    good = {k: v for k, v in receivers.items() if "_runs" in v}
    if not good:
        raise AnalysisError("no receiver has at least 2 usable fixes")
    warnings = [w for v in receivers.values() if "_runs" not in v for w in v["warnings"]]

    spec, runs, dt, reduced, w_spec = _error_spectra(good, p)
    warnings += w_spec
    nper = spec["easting"].nperseg
    for rid, rec in good.items():
        rec["checks"].update(nperseg_reduced=reduced, segment_used_s=nper * dt)
        rec["warnings"] = fitness_warnings(rec["checks"], p)
        if len(receivers) > 1:
            for w in rec["warnings"]:
                w["message"] = f"{rid}: {w['message']}"
        warnings += rec["warnings"]

    pe = np.concatenate([rec["_dev"][0] for rec in good.values()])
    pn = np.concatenate([rec["_dev"][1] for rec in good.values()])
    pooled = position_statistics(pe, pn)
    single = len(good) == 1
    rec0 = next(iter(good.values()))

    dep = _deployment_snr(deployment, spec, dt, p) if deployment is not None else None
    if dep is not None:
        cutoff, dt_proc, cut = dep["cutoff"], dep["dt"], dep["cut"]
        source = "deployment_snr"
        rule = ("first down-crossing of the velocity SNR bound (eq. 45), "
                + ("lower of the two axes" if p.cutoff_axis == "min" else f"{p.cutoff_axis} axis"))
        warnings += dep["warnings"]
    else:
        cutoff, dt_proc, cut = float(p.fallback_cutoff_hz), dt, {}
        source, rule = "fallback_no_deployment", "fallback_cutoff_hz"
        if cutoff >= 0.5 / dt:  # the same rule as `driftproc filter`
            raise ValueError(f"fallback_cutoff_hz = {cutoff:g} Hz is at or above the Nyquist frequency "
                             f"{0.5 / dt:g} Hz of {1 / dt:g} Hz data; a low-pass cutoff must lie below it")
        warnings.append(_warn("no_deployment", (
            "no --deployment given: the signal-to-noise ratios cannot be computed and the "
            f"cutoff is the configured fallback_cutoff_hz = {cutoff:g} Hz")))
    cut_for_err = cutoff if np.isfinite(cutoff) else None
    if cut_for_err is not None and cut_for_err >= 0.5 / dt_proc:
        warnings.append(_warn("cutoff_at_nyquist", (
            f"the cutoff {cutoff:.4g} Hz is at the Nyquist frequency; no low-pass filter is needed "
            "(the velocity error reported is unfiltered)")))
        cut_for_err = None
    errs = _processing_errors(spec, dt_proc, cut_for_err, p.filter_order)

    f_fde = dep["snr"]["frequency_hz"] if dep is not None else spec["easting"].frequency_hz
    report: dict[str, Any] = {
        "n_receivers": len(good),
        "receiver_ids": list(good),
        "n_fixes": pooled["n_fixes"],
        "duration_s": float(sum(r["duration_s"] for r in good.values())),
        "sampling_interval_s": dt,
        "mean_easting_m": rec0["mean_easting_m"] if single else None,
        "mean_northing_m": rec0["mean_northing_m"] if single else None,
        "mean_lat_deg": rec0["mean_lat_deg"] if single else None,
        "mean_lon_deg": rec0["mean_lon_deg"] if single else None,
        **{k: pooled[k] for k in ("std_easting_m", "std_northing_m", "r95_easting_m", "r95_northing_m",
                                  "r95_m", "cep50_m", "drms_m", "twodrms_m")},
        "quantisation_resolution_arcmin": p.resolution_arcmin,
        **{k: rec0[k] for k in ("quantisation_easting_m", "quantisation_northing_m",
                                "detected_resolution_arcmin", "detected_quantisation_easting_m",
                                "detected_quantisation_northing_m")},
        "cutoff_hz": cutoff if np.isfinite(cutoff) else None,
        "cutoff_source": source,
        "cutoff_rule": rule,
        "cutoff_easting_hz": cut["easting"].cutoff_hz if cut else None,
        "cutoff_northing_hz": cut["northing"].cutoff_hz if cut else None,
        "cutoff_interval_hz": {ax: c.interval_hz for ax, c in cut.items()} if cut else None,
        "snr_crossings_hz": {ax: c.crossings_hz for ax, c in cut.items()} if cut else None,
        "threshold": p.threshold,
        "filter": {"type": "butterworth zero-phase (sosfiltfilt)", "order": p.filter_order,
                   "cutoff_hz": cut_for_err, "sampling_interval_s": dt_proc},
        "velocity_error_std_m_s": errs["vel"],
        "velocity_error_std_unfiltered_m_s": errs["vel_raw"],
        "velocity_error_std_by_cutoff_m_s": errs["table"],
        "acceleration_error_std_ms2": errs["acc"],
        "acceleration_error_std_unfiltered_ms2": errs["acc_raw"],
        "position_error_std_filtered_m": errs["pos"],
        "welch": {
            "window": "hann", "overlap": 0.5, "detrend": "linear per segment",
            "segment_s": nper * dt, "nperseg": nper, "n_segments": spec["easting"].n_segments,
            "n_runs": spec["easting"].n_runs, "dof": float(spec["easting"].dof[0]),
            "confidence": p.confidence,
            "frequency_resolution_hz": 1.0 / (nper * dt),
        },
        "spectra": {"frequency_hz": spec["easting"].frequency_hz},
        "fde": {
            "frequency_hz": f_fde,
            "c_velocity": fde_coefficient_velocity(f_fde, dt_s=dt_proc),
            "c_acceleration": fde_coefficient_acceleration(f_fde, dt_s=dt_proc,
                                                           stencil=p.acceleration_stencil),
            "acceleration_stencil": p.acceleration_stencil,
        },
        "snr": dep["snr"] if dep is not None else None,
        "allan": _allan_longest(runs, dt),
        "checks": {k: int(sum(r["checks"].get(k, 0) for r in receivers.values()))
                   for k in ("n_rows", "n_rejected", "n_duplicate_epochs", "n_fix_2d", "n_outliers",
                             "n_filled")},
        "warnings": warnings,
        "parameters": p.to_dict(),
        "receivers": {k: {kk: vv for kk, vv in v.items() if not kk.startswith("_")}
                      for k, v in receivers.items()},
    }
    for ax in AXES:
        report["spectra"][f"error_psd_{ax}_m2_hz"] = spec[ax].psd
        report["spectra"][f"error_ci_low_{ax}_m2_hz"] = spec[ax].ci_low
        report["spectra"][f"error_ci_high_{ax}_m2_hz"] = spec[ax].ci_high
    if dep is not None:
        report["deployment"] = dep["info"]
    dop = doppler_error_analysis(tr, spec, dt_s=dt, params=p,
                                 deployment_info=dep["info"] if dep is not None else None)
    if dop is not None and "skipped" in dop:
        warnings.append(_warn("doppler_skipped", dop["skipped"]))
        dop = None
    report["doppler"] = dop
    rids = np.concatenate([np.full(rec["_dev"][0].size, k, dtype=object) for k, rec in good.items()])
    report["_scatter"] = {"easting_m": pe, "northing_m": pn, "receiver": rids}
    return report
