"""Synthetic drifter tracks with known answers for ``grid``, ``dispersion`` and ``exits``.

Each function returns an ingest-like track table (``drifter``, ``time``,
``easting``, ``northing``, ``x``, ``y``, ``rejected``, ``flag``, ``source``)
that :func:`driftproc.stages.chain.process` takes through gaps -> surfing ->
filter -> velocity, a :class:`~driftproc.io.stagefile.StageMeta` carrying the
shore frame, and the truth:

* :func:`rip_cell_tracks`: drifters advected (RK4, 1 s) through a steady
  :class:`~driftproc.synth.currents.RipCurrentField` plus a weak
  Ornstein-Uhlenbeck (OU) velocity that spreads them over the cell; the truth is
  the analytic mean field.
* :func:`ou_tracks`: positions integrated from OU velocities with standard
  deviation ``sigma`` and integral time scale ``T_L`` per component:
  ``R(s) = exp(-|s| / T_L)``, ``K = sigma^2 T_L`` (Taylor 1921).
* :func:`exit_tracks`: drifters that stay inside the surfzone for an
  exponentially distributed time (rate ``lambda`` per hour) and then cross the
  edge, or whose record ends first (censored).

GPS error is added with :func:`driftproc.synth.gps_error.gps_error` (the
paper's coloured stationary-test error by default); :func:`stationary_track`
gives a receiver at rest with the same error, for ``analyse_stationary``.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np
import pandas as pd

from driftproc.io.stagefile import StageMeta
from driftproc.synth.currents import RipCurrentField
from driftproc.synth.frame import CITY_BEACH, ShoreFrame
from driftproc.synth.gps_error import GpsErrorModel, gauss_markov, gps_error

__all__ = ["TruthTracks", "ou_velocity", "rip_cell_tracks", "ou_tracks", "exit_tracks", "stationary_track",
           "frame_meta", "stationary_noise_report"]

_T0 = pd.Timestamp("2026-03-01T08:00:00Z")
#: the paper's stationary-test GPS error (1.24 m E, 1.98 m N, Gauss-Markov 90 s, 10 % white)
PAPER_GPS = GpsErrorModel()


@dataclass
class TruthTracks:
    """A synthetic ingest-stage track table, its metadata and the truth."""

    track: pd.DataFrame
    meta: StageMeta
    truth: dict


def frame_meta(frame: ShoreFrame = CITY_BEACH) -> StageMeta:
    """Ingest-like metadata with the local frame of ``frame``."""
    return StageMeta(stage="ingest", crs_epsg=frame.epsg, frame={
        "origin_lat": frame.origin_lat, "origin_lon": frame.origin_lon,
        "shore_normal_deg": frame.shore_normal_bearing_deg,
        "origin_easting": frame.origin_easting, "origin_northing": frame.origin_northing})


def ou_velocity(rng: np.random.Generator, n: int, n_drifters: int, *, sigma_m_s: float, t_l_s: float,
                dt_s: float = 1.0) -> np.ndarray:
    """Stationary OU velocities, shape ``(n, n_drifters)``: std ``sigma_m_s``, ``R(s) = exp(-s/T_L)``."""
    return sigma_m_s * gauss_markov(rng, (n, n_drifters), t_l_s, dt_s)


def _table(frame: ShoreFrame, x: np.ndarray, y: np.ndarray, t_s: np.ndarray, gps: GpsErrorModel | None,
           rng: np.random.Generator, t0=_T0, valid=None) -> pd.DataFrame:
    """(n, m) local positions -> long ingest-like table with GPS error in easting/northing."""
    n, m = x.shape
    e, no = frame.local_to_utm(x, y)
    if gps is not None:
        err = gps_error(rng, n, gps, n_receivers=m)
        e = e + err["easting"]
        no = no + err["northing"]
    xl, yl = frame.utm_to_local(e, no)
    valid = np.ones((n, m), bool) if valid is None else valid
    parts = []
    for j in range(m):  # one block per drifter
        k = valid[:, j]
        parts.append(pd.DataFrame({
            "drifter": f"D{j + 1:02d}", "time": t0 + pd.to_timedelta(t_s[k], unit="s"),
            "easting": e[k, j], "northing": no[k, j], "x": xl[k, j], "y": yl[k, j],
            "rejected": False, "flag": np.zeros(int(k.sum()), np.uint32), "source": f"D{j + 1:02d}.nmea"}))
    return pd.concat(parts, ignore_index=True)


def rip_cell_tracks(n_drifters: int = 24, duration_s: int = 3600, *, seed: int = 0,
                    field: RipCurrentField | None = None, frame: ShoreFrame = CITY_BEACH,
                    gps: GpsErrorModel | None = PAPER_GPS, sigma_m_s: float = 0.05,
                    t_l_s: float = 20.0, release_x_m=(-120.0, -30.0), release_y_m=(-150.0, 150.0),
                    wall_x_m: float = -20.0) -> TruthTracks:
    """Drifters in a steady rip cell (RK4 at 1 s) with a weak OU velocity and GPS error.

    The mean position obeys ``dx/dt = U(x) + u'(t)`` with ``u'`` OU (std
    ``sigma_m_s``, time scale ``t_l_s``); a drifter reaching ``wall_x_m`` is
    reflected (the field's wall streamline keeps the mean flow off the swash).
    The truth is ``field.velocity`` (cross-shore, longshore) and its
    streamfunction; the OU part has zero mean, and its diffusive bias of the
    Eulerian mean, ``K grad(ln c)`` with ``K = sigma^2 t_l`` = 0.05 m^2/s, is
    about 1 mm/s over the ~50 m concentration scales here.
    """
    field = field or RipCurrentField(pulse_amplitude=0.0)
    rng = np.random.default_rng(seed)
    n = int(duration_s)
    x = np.empty((n, n_drifters))
    y = np.empty((n, n_drifters))
    x[0] = rng.uniform(release_x_m[0], release_x_m[1], n_drifters)
    y[0] = rng.uniform(release_y_m[0], release_y_m[1], n_drifters)
    up = ou_velocity(rng, n, n_drifters, sigma_m_s=sigma_m_s, t_l_s=t_l_s)
    vp = ou_velocity(rng, n, n_drifters, sigma_m_s=sigma_m_s, t_l_s=t_l_s)
    h = 1.0
    for k in range(1, n):  # RK4 in time, vectorised over drifters
        px, py = x[k - 1], y[k - 1]
        k1 = field.velocity(px, py)
        k2 = field.velocity(px + 0.5 * h * k1[0], py + 0.5 * h * k1[1])
        k3 = field.velocity(px + 0.5 * h * k2[0], py + 0.5 * h * k2[1])
        k4 = field.velocity(px + h * k3[0], py + h * k3[1])
        nx_ = px + h / 6 * (k1[0] + 2 * k2[0] + 2 * k3[0] + k4[0]) + h * up[k]
        ny_ = py + h / 6 * (k1[1] + 2 * k2[1] + 2 * k3[1] + k4[1]) + h * vp[k]
        x[k] = np.where(nx_ > wall_x_m, 2 * wall_x_m - nx_, nx_)
        y[k] = ny_
    t = np.arange(n, dtype=float)
    track = _table(frame, x, y, t, gps, rng)
    return TruthTracks(track=track, meta=frame_meta(frame), truth={
        "field": field, "frame": frame, "x_mean": x, "y_mean": y, "sigma_m_s": sigma_m_s, "t_l_s": t_l_s})


def ou_tracks(n_drifters: int = 40, duration_s: int = 3600, *, sigma_m_s: float = 0.1, t_l_s: float = 60.0,
              seed: int = 0, frame: ShoreFrame = CITY_BEACH, gps: GpsErrorModel | None = None,
              mean_m_s=(0.0, 0.0), release_spread_m: float = 30.0, start_spread_s: int = 0) -> TruthTracks:
    """Drifters whose local-frame velocity is ``mean + OU`` in each component.

    Positions are the trapezoidal integral of the velocity at 1 s.  Truth per
    component: ``K = sigma^2 T_L`` (m^2/s), ``T_L`` (s), and
    ``D^2(tau) = 2 sigma^2 T_L (tau - T_L (1 - exp(-tau / T_L)))``.  Drifters
    start up to ``start_spread_s`` apart (their records are then shifted in time).
    """
    rng = np.random.default_rng(seed)
    n = int(duration_s)
    u = mean_m_s[0] + ou_velocity(rng, n, n_drifters, sigma_m_s=sigma_m_s, t_l_s=t_l_s)
    v = mean_m_s[1] + ou_velocity(rng, n, n_drifters, sigma_m_s=sigma_m_s, t_l_s=t_l_s)
    x0 = -80.0 + release_spread_m * rng.uniform(-0.5, 0.5, n_drifters)
    y0 = release_spread_m * rng.uniform(-0.5, 0.5, n_drifters)
    x = x0 + np.vstack([np.zeros(n_drifters), np.cumsum(0.5 * (u[1:] + u[:-1]), axis=0)])
    y = y0 + np.vstack([np.zeros(n_drifters), np.cumsum(0.5 * (v[1:] + v[:-1]), axis=0)])
    t = np.arange(n, dtype=float)
    track = _table(frame, x, y, t, gps, rng)
    if start_spread_s:
        off = rng.integers(0, start_spread_s + 1, n_drifters)
        codes = pd.factorize(track["drifter"])[0]
        track["time"] = track["time"] + pd.to_timedelta(off[codes], unit="s")
    K = sigma_m_s**2 * t_l_s
    return TruthTracks(track=track, meta=frame_meta(frame), truth={
        "K_m2_s": K, "T_L_s": t_l_s, "sigma_m_s": sigma_m_s, "x": x, "y": y})


def exit_tracks(n_drifters: int = 60, *, rate_per_h: float = 0.18, edge_m: float = 100.0,
                record_h=(1.0, 4.0), seed: int = 0, frame: ShoreFrame = CITY_BEACH,
                gps: GpsErrorModel | None = PAPER_GPS, exit_speed_m_s: float = 0.4,
                after_exit_s: int = 300) -> TruthTracks:
    """Drifters that leave the surfzone (x < -edge_m) after an exponential time, or are censored.

    Each drifter is released inside at ``x0`` in ``(-edge_m + 30, -25)`` m and
    meanders there (OU, 0.05 m/s, 30 s, kept 15 m inside the edge); its exit
    time is ``T ~ Exp(rate_per_h)`` and its record ends at ``C ~ U(record_h)``
    hours.  If ``T < C`` it moves straight offshore at ``exit_speed_m_s``,
    crossing the edge exactly at ``T``, and is recovered ``after_exit_s`` later;
    else its record ends inside at ``C`` (recovered or beached: censored).  The
    maximum-likelihood rate of this censored exponential process is
    ``exits / drifter-hours inside``.
    """
    rng = np.random.default_rng(seed)
    lam_s = rate_per_h / 3600.0
    T = rng.exponential(1.0 / lam_s, n_drifters)
    C = rng.uniform(record_h[0] * 3600.0, record_h[1] * 3600.0, n_drifters)
    exits = T < C
    end = np.where(exits, T + after_exit_s, C)
    n = int(np.ceil(end.max())) + 1
    t = np.arange(n, dtype=float)
    xe = -float(edge_m)
    x0 = rng.uniform(xe + 30.0, -25.0, n_drifters)
    y0 = rng.uniform(-100.0, 100.0, n_drifters)
    wig = np.cumsum(ou_velocity(rng, n, n_drifters, sigma_m_s=0.05, t_l_s=30.0), axis=0)
    wig -= wig[0]
    # inside: meander, folded back between xe + 15 and -20
    lo, hi = xe + 15.0, -20.0
    span = hi - lo
    z = np.mod(x0 - lo + wig, 2 * span)
    xin = lo + np.where(z > span, 2 * span - z, z)
    y = y0 + np.cumsum(ou_velocity(rng, n, n_drifters, sigma_m_s=0.05, t_l_s=30.0), axis=0)
    # offshore run crossing xe at T: x = x(T_start) - c (t - T_start), T_start = T - (x_s - xe) / c
    c = float(exit_speed_m_s)
    x = xin.copy()
    for j in np.flatnonzero(exits):  # per exiting drifter (a few dozen), vectorised in time
        k0 = int(np.floor(T[j]))
        # start the run from the position 'dist' before the crossing, so x(T) = xe exactly
        xs = xin[max(k0, 0), j]
        ts = T[j] - (xs - xe) / c
        run = t >= ts
        x[run, j] = xe - c * (t[run] - T[j])
    valid = t[:, None] <= end[None, :]
    track = _table(frame, x, y, t, gps, rng, valid=valid)
    inside_h = float(np.sum(np.minimum(T, C)) / 3600.0)
    return TruthTracks(track=track, meta=frame_meta(frame), truth={
        "rate_per_h": rate_per_h, "edge_m": edge_m, "exit_time_s": T, "censor_time_s": C, "exits": exits,
        "n_exits": int(exits.sum()), "drifter_hours": inside_h})


def stationary_track(duration_s: int = 7200, *, gps: GpsErrorModel = PAPER_GPS, seed: int = 1,
                     frame: ShoreFrame = CITY_BEACH, receiver: str = "S1") -> pd.DataFrame:
    """An ingest-like table of a receiver at rest 40 m onshore, with GPS error (for ``analyse_stationary``)."""
    rng = np.random.default_rng(seed)
    n = int(duration_s)
    e0, n0 = frame.local_to_utm(40.0, 0.0)
    err = gps_error(rng, n, gps)
    return pd.DataFrame({
        "drifter": receiver, "time": _T0 + pd.to_timedelta(np.arange(n), unit="s"),
        "easting": float(e0) + err["easting"][:, 0], "northing": float(n0) + err["northing"][:, 0],
        "rejected": False, "flag": np.zeros(n, np.uint32)})


@functools.lru_cache(maxsize=4)
def _noise_report_cached(duration_s: int, seed: int, gps: GpsErrorModel) -> dict:
    from driftproc.analysis.noise import analyse_stationary

    rep = analyse_stationary(stationary_track(duration_s, gps=gps, seed=seed))
    return {k: v for k, v in rep.items() if not k.startswith("_")}


def stationary_noise_report(duration_s: int = 7200, *, seed: int = 1, gps: GpsErrorModel = PAPER_GPS) -> dict:
    """The ``driftproc noise`` report (as a dict) of :func:`stationary_track` (cached; do not modify it)."""
    return _noise_report_cached(int(duration_s), int(seed), gps)
