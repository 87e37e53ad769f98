"""Surfzone exits of drifters: events, exit rate with censoring, retention (``driftproc exits``).

The surfzone edge is the line ``x = -edge_m`` in the shore frame (x cross-shore,
positive onshore, origin on the shoreline: the edge lies ``edge_m`` offshore), or
a polyline ``x_edge(y)`` (linear in y, held constant beyond its ends).  A sample
is *inside* when ``x > x_edge(y)``.

Events and exposure
-------------------
A *stay* starts at a drifter's first inside sample (or its first inside sample
after an exit) and ends with an **exit**, the first sample seaward of the edge
that begins a run outside lasting at least ``min_outside_s`` (shorter runs are
noise or wave excursions and do not end the stay), or that reaches the end of the
record (the drifter was recovered offshore).  A stay that reaches the end of the
record inside (recovered or beached drifter) is **censored**.  Drifter-hours
``T`` are the summed durations of the stays (data gaps inside a stay included).
For a constant exit hazard ``lambda`` (an exponential stay time) with
right-censoring, the maximum-likelihood rate is::

    lambda_hat = n_exits / T                                         (1/h)

and its exact (Garwood 1936) interval is ``[chi2(a/2; 2n)/2, chi2(1-a/2; 2n+2)/2] / T``.

Retention curve
---------------
The Kaplan-Meier estimate of the probability of still being inside a time ``t``
after a stay began, ``S(t) = prod_{t_j <= t} (1 - d_j / n_j)``, with a
log(-log) confidence band from Greenwood's variance
(``V = sum d_j / (n_j (n_j - d_j))``; ``S^{exp(+-z sqrt(V)/log S)}``; Kalbfleisch &
Prentice 2002, sec. 1.3).  For each exit, how far (maximum distance seaward of the
edge during the excursion, m) and how fast (mean offshore speed ``-u_cross``
over the excursion, m/s) the drifter went.

MacMahan et al. (2010, Mar. Geol. 268:1) report about 19 %/h at Monterey, 14 %/h
at Truc Vert and 16 %/h at Perranporth.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pandas as pd

from driftproc.analysis.grid import track_arrays

__all__ = ["ExitsResult", "exits_from_velocity", "poisson_rate_ci", "kaplan_meier", "read_edge_line"]

log = logging.getLogger(__name__)


def poisson_rate_ci(n: int, exposure: float, confidence: float = 0.95) -> tuple[float, float]:
    """Exact (Garwood) confidence interval of a Poisson rate ``n / exposure``.

    >>> lo, hi = poisson_rate_ci(10, 100.0)
    >>> round(lo, 4), round(hi, 4)
    (0.048, 0.1839)
    """
    # chi2.ppf(q, 2k) / 2 = gammaincinv(k, q); scipy.special, since importing scipy.stats costs ~1 s
    from scipy.special import gammaincinv

    a = 1.0 - confidence
    if not exposure > 0:
        return float("nan"), float("nan")
    lo = 0.0 if n == 0 else float(gammaincinv(n, a / 2))
    hi = float(gammaincinv(n + 1, 1 - a / 2))
    return float(lo / exposure), float(hi / exposure)


def kaplan_meier(durations, events, *, confidence: float = 0.95):
    """Kaplan-Meier survival with a log(-log) Greenwood band.

    Parameters
    ----------
    durations : array_like
        Stay lengths (any unit).
    events : array_like of bool
        True where the stay ended with the event, False where censored.

    Returns
    -------
    t, S, lo, hi : ndarray
        Event times (with 0 first) and the survival and band just after each.

    Examples
    --------
    >>> t, S, lo, hi = kaplan_meier([1, 2, 3, 4], [True, False, True, True])
    >>> t.tolist(), S.round(3).tolist()
    ([0.0, 1.0, 3.0, 4.0], [1.0, 0.75, 0.375, 0.0])
    """
    from scipy.special import ndtri

    d = np.asarray(durations, dtype=float)
    e = np.asarray(events, dtype=bool)
    times = np.unique(d[e])
    at_risk = (d[None, :] >= times[:, None]).sum(axis=1)
    deaths = (e[None, :] & (d[None, :] == times[:, None])).sum(axis=1)
    S = np.cumprod(1.0 - deaths / at_risk)
    with np.errstate(divide="ignore", invalid="ignore"):
        V = np.cumsum(deaths / (at_risk * (at_risk - deaths)))
        z = ndtri(0.5 + confidence / 2)
        logS = np.log(S)
        w = z * np.sqrt(V) / logS
        lo = S ** np.exp(-w)
        hi = S ** np.exp(w)
    lo = np.where(S > 0, np.where(np.isfinite(lo), lo, 0.0), 0.0)
    hi = np.where(S > 0, np.where(np.isfinite(hi), hi, 1.0), 0.0)
    return (np.r_[0.0, times], np.r_[1.0, S], np.r_[1.0, np.minimum(lo, hi)], np.r_[1.0, np.maximum(lo, hi)])


def read_edge_line(path, *, local_frame: dict | None, crs_epsg: int | None) -> np.ndarray:
    """Read a surfzone-edge polyline (CSV with columns x,y or easting,northing or lon,lat) as local (x, y).

    Raises
    ------
    ValueError
        Unreadable file, unknown columns, fewer than two points, or no local frame.
    """
    from driftproc.stages.frame import to_local

    try:
        tab = pd.read_csv(path)
    except (OSError, ValueError) as err:
        raise ValueError(f"{path}: cannot read the edge line: {err}") from None
    cols = {c.strip().lower(): c for c in tab.columns}
    fp = local_frame or {}
    need = ("origin_easting", "origin_northing", "shore_normal_deg")
    if not ({"x", "y"} <= set(cols) or {"easting", "northing"} <= set(cols) or {"lon", "lat"} <= set(cols)):
        raise ValueError(f"{path}: the edge line needs columns x,y or easting,northing or lon,lat; "
                         f"got {', '.join(map(str, tab.columns))}")
    if {"x", "y"} <= set(cols):
        x, y = tab[cols["x"]].to_numpy(float), tab[cols["y"]].to_numpy(float)
    else:
        if not all(k in fp for k in need):
            raise ValueError(f"{path}: an edge line in map coordinates needs the file's local shore frame")
        if {"easting", "northing"} <= set(cols):
            e, n = tab[cols["easting"]].to_numpy(float), tab[cols["northing"]].to_numpy(float)
        else:
            if crs_epsg is None:
                raise ValueError(f"{path}: lon/lat edge points need the stage file's CRS")
            import pyproj

            tr = pyproj.Transformer.from_crs(4326, int(crs_epsg), always_xy=True)
            e, n = tr.transform(tab[cols["lon"]].to_numpy(float), tab[cols["lat"]].to_numpy(float))
        x, y = to_local(e, n, origin_e=fp["origin_easting"], origin_n=fp["origin_northing"],
                        shore_normal_deg=fp["shore_normal_deg"])
    x, y = np.asarray(x, float), np.asarray(y, float)
    ok = np.isfinite(x) & np.isfinite(y)
    if ok.sum() < 2:
        raise ValueError(f"{path}: the edge line needs at least two points")
    o = np.argsort(y[ok])
    return np.column_stack([x[ok][o], y[ok][o]])


@dataclass
class ExitsResult:
    """Result of :func:`exits_from_velocity` (``to_dict()`` is ``exits.json``)."""

    summary: dict
    events: pd.DataFrame
    stays: pd.DataFrame
    retention: dict
    parameters: dict
    warnings: list = field(default_factory=list)

    def to_dict(self) -> dict:
        return {**self.summary, "retention": self.retention, "events": self.events.to_dict(orient="list"),
                "parameters": self.parameters, "warnings": self.warnings}


def _runs(mask: np.ndarray, brk: np.ndarray):
    """Start and stop (exclusive) indices of runs of True in ``mask``, also broken where ``brk``."""
    m = mask.astype(np.int8)
    start = m.astype(bool).copy()
    start[1:] &= ~(mask[:-1]) | brk[1:]
    stop = m.astype(bool).copy()
    stop[:-1] &= ~(mask[1:]) | brk[1:]
    return np.flatnonzero(start), np.flatnonzero(stop) + 1


def exits_from_velocity(
    df: pd.DataFrame,
    *,
    edge_m: float | None = None,
    edge_line: np.ndarray | None = None,
    local_frame: dict | None = None,
    min_outside_s: float = 30.0,
    confidence: float = 0.95,
    min_stays: int = 3,
) -> ExitsResult:
    """Exit events, exit rate per hour (censored exponential) and retention curve.

    Parameters
    ----------
    df : DataFrame
        Velocity-stage table with the local frame (``x``, ``y`` or a ``local_frame``).
    edge_m : float, optional
        The edge is ``x = -edge_m`` (m offshore of the frame origin).
    edge_line : ndarray (n, 2), optional
        Local (x, y) points of the edge, sorted by y (see :func:`read_edge_line`).
    local_frame : dict, optional
        The stage file's ``meta.frame``.
    min_outside_s : float
        A run seaward of the edge shorter than this (s), not at the record's end,
        does not count as an exit.
    confidence : float
        Level of the rate interval and the retention band.
    min_stays : int
        Fewer stays inside give NaN with a warning.

    Returns
    -------
    ExitsResult

    Examples
    --------
    One drifter that leaves after 1800 s, one recovered inside after 3600 s:
    1 exit in 1.5 drifter-hours.

    >>> t = pd.date_range("2026-01-01", periods=3600, freq="1s", tz="UTC")
    >>> x1 = np.where(np.arange(3600) < 1800, -50.0, -150.0)
    >>> df = pd.concat([pd.DataFrame({"drifter": "A", "time": t, "easting": 0.0, "northing": 0.0,
    ...                 "x": x1, "y": 0.0, "u": 0.0, "v": 0.0, "u_cross": 0.0, "u_long": 0.0}),
    ...                 pd.DataFrame({"drifter": "B", "time": t, "easting": 0.0, "northing": 0.0,
    ...                 "x": -50.0, "y": 0.0, "u": 0.0, "v": 0.0, "u_cross": 0.0, "u_long": 0.0})])
    >>> r = exits_from_velocity(df, edge_m=100.0, min_stays=2)
    >>> r.summary["n_exits"], round(r.summary["drifter_hours"], 3), round(r.summary["exit_rate_per_h"], 3)
    (1, 1.5, 0.667)
    """
    if (edge_m is None) == (edge_line is None):
        raise ValueError("give the surfzone edge as edge_m or as edge_line (one of the two)")
    if edge_m is not None and not np.isfinite(edge_m):
        raise ValueError(f"edge_m must be a finite distance in m, got {edge_m!r}")
    if not min_outside_s >= 0:
        raise ValueError(f"min_outside_s must be >= 0, got {min_outside_s!r}")
    if not 0 < confidence < 1:
        raise ValueError(f"confidence must lie between 0 and 1, got {confidence!r}")
    tr = track_arrays(df, frame="local", local_frame=local_frame, drop_surfing=False, what="exits")
    warnings: list[dict] = []
    use = np.flatnonzero(tr.pos_ok)
    X, Y, t, code = tr.X[use], tr.Y[use], tr.t[use], tr.code[use]
    Uc = tr.U[use]
    if edge_line is not None:
        xe = np.interp(Y, edge_line[:, 1], edge_line[:, 0])
    else:
        xe = np.full(X.shape, -float(edge_m))  # type: ignore[arg-type]
    inside = X > xe
    n = X.size
    newd = np.ones(n, bool)
    newd[1:] = code[1:] != code[:-1]
    last_of_d = np.ones(n, bool)
    last_of_d[:-1] = newd[1:]
    # outside runs; short ones (not at the record's end) are not exits: treat them as inside
    o_start, o_stop = _runs(~inside, newd)
    dur = np.where(o_stop < n, t[np.minimum(o_stop, n - 1)], t[-1] if n else 0.0) - t[o_start] if n else np.zeros(0)
    at_end = last_of_d[o_stop - 1] if o_start.size else np.zeros(0, bool)
    real = (dur >= min_outside_s) | at_end
    flick = np.zeros(n + 1, np.int64)  # short runs outside (flicker across the edge) count as inside
    np.add.at(flick, o_start[~real], 1)
    np.add.at(flick, o_stop[~real], -1)
    eff_in = inside | (np.cumsum(flick)[:n] > 0)
    # stays: runs of effective-inside per drifter
    s_start, s_stop = _runs(eff_in, newd)
    ended_by_exit = ~last_of_d[s_stop - 1] if s_start.size else np.zeros(0, bool)
    t_end = np.where(ended_by_exit, t[np.minimum(s_stop, n - 1)], t[s_stop - 1]) if s_start.size else np.zeros(0)
    stay_s = t_end - t[s_start] if s_start.size else np.zeros(0)
    # dt of the last sample of a censored stay counts too (it represents one interval)
    stay_s = np.where(ended_by_exit, stay_s, stay_s + tr.dt_s)
    names = np.asarray(tr.names, dtype=object)
    stays = pd.DataFrame({"drifter": names[code[s_start]] if s_start.size else [],
                          "start_s": t[s_start], "duration_s": stay_s, "exit": ended_by_exit})
    # excursions after each exit: from the exit sample to the next inside sample of the drifter
    j = s_stop[ended_by_exit]  # exit samples; each excursion runs to the next inside sample or drifter end
    mark = np.where(eff_in | newd, np.arange(n), n)
    next_mark = np.minimum.accumulate(mark[::-1])[::-1] if n else mark
    end = np.where(j + 1 < n, next_mark[np.minimum(j + 1, n - 1)], n) if j.size else j
    ev_rows = []
    if j.size:
        bounds = np.column_stack([j, end]).ravel()
        ext = np.r_[xe - X, 0.0]
        depth = np.maximum.reduceat(ext, bounds)[::2]
        sp = np.r_[np.nan_to_num(-Uc), 0.0]
        cnt = np.r_[np.isfinite(Uc).astype(float), 0.0]
        spd = np.add.reduceat(sp, bounds)[::2] / np.add.reduceat(cnt, bounds)[::2]
        ev_rows = [{"drifter": str(names[code[a]]), "time_s": float(t[a]),
                    "time": (tr.t0 + pd.Timedelta(seconds=float(t[a]))).isoformat() if tr.t0 is not None else None,
                    "y_m": float(Y[a]), "max_offshore_m": float(dd), "excursion_s": float(t[b - 1] - t[a]),
                    "offshore_speed_m_s": float(v)}
                   for a, b, dd, v in zip(j, end, depth, spd)]  # one row per exit event
    events = pd.DataFrame(ev_rows, columns=["drifter", "time_s", "time", "y_m", "max_offshore_m", "excursion_s",
                                            "offshore_speed_m_s"])
    n_exits = int(ended_by_exit.sum())
    hours = float(stay_s.sum() / 3600.0)
    rate = n_exits / hours if hours > 0 else float("nan")
    ci = poisson_rate_ci(n_exits, hours, confidence) if hours > 0 else (float("nan"), float("nan"))
    ret: dict[str, Any] = {"time_s": [], "retained": [], "low": [], "high": []}
    reason = None
    if len(stays) < min_stays:
        reason = f"too few stays inside the surfzone: {len(stays)} < {min_stays}"
        rate, ci = float("nan"), (float("nan"), float("nan"))
        warnings.append({"code": "too_few_stays", "message": f"exits: {reason}; the exit rate is NaN"})
        log.warning("%s", warnings[-1]["message"])
    else:
        tk, S, lo, hi = kaplan_meier(stay_s, ended_by_exit, confidence=confidence)
        ret = {"time_s": tk, "retained": S, "low": lo, "high": hi}
    def med(c):
        return float(np.nanmedian(events[c])) if len(events) else float("nan")

    summary = {
        "n_drifters": int(np.unique(code).size),
        "n_drifters_inside": int(np.unique(code[s_start]).size) if s_start.size else 0,
        "n_stays": int(len(stays)),
        "n_exits": n_exits,
        "n_censored": int((~ended_by_exit).sum()),
        "drifter_hours": hours,
        "exit_rate_per_h": rate,
        "exit_rate_ci": list(ci),
        "confidence": confidence,
        "mean_stay_h": float(1.0 / rate) if rate and np.isfinite(rate) and rate > 0 else float("nan"),
        "median_max_offshore_m": med("max_offshore_m"),
        "median_offshore_speed_m_s": med("offshore_speed_m_s"),
        "edge": {"edge_m": edge_m, "line_xy_m": edge_line.tolist() if edge_line is not None else None},
        "reason": reason,
        "anchors_macmahan_2010_per_h": {"Monterey": 0.19, "Truc Vert": 0.14, "Perranporth": 0.16},
    }
    params = {"edge_m": edge_m, "edge_line": edge_line is not None, "min_outside_s": min_outside_s,
              "confidence": confidence, "min_stays": min_stays}
    return ExitsResult(summary=summary, events=events, stays=stays, retention=ret, parameters=params,
                       warnings=warnings)
