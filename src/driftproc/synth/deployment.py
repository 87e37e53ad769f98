"""Simulate a surfzone drifter deployment: trajectories, logger behaviour and the truth.

One deployment is several drifters released in the surfzone within the first
few minutes, each logging at 1 Hz for about an hour.  Per drifter and second:

1. **Mean (wave-averaged) position** ``(x_m, y_m)``: integrated with classical
   RK4 at ``dt_s`` (1 s) through the :class:`~driftproc.synth.currents.RipCurrentField`,
   ``d(x_m)/dt = U(x_m, t)``.
2. **Surfing bursts** (:class:`SurfingModel`): at a few planned times, once
   the drifter is in the outer surfzone, it is carried onshore by a bore for
   5-15 s at the bore celerity ``c = sqrt(g (h + H))`` (3-4 m/s, see
   :mod:`~driftproc.synth.beach`), along the wave direction; the burst ends
   early if the water gets shallower than ``stop_depth_m``.  Afterwards the
   drifter is advected again from where the bore left it.
3. **True antenna position** = mean position + ``w(t)`` x orbital excursion
   (:mod:`~driftproc.synth.waves`), where ``w`` is 1 away from bursts and ramps
   (raised cosine over ``taper_s``) to 0 inside them: a drifter locked in a
   bore does not oscillate.
4. **Logged position** = true position + GPS error
   (:mod:`~driftproc.synth.gps_error`), converted to lat/lon and rounded to
   0.0001' (:mod:`~driftproc.synth.nmea`).
5. **Submergence dropouts** (:class:`DropoutModel`): epochs with no sentence
   at all.
6. Logger details (:class:`LoggerModel`): a few no-fix epochs at power-up,
   satellites and HDOP, altitude, GSA/GSV once a minute, corrupt lines.

The truth velocity ``u_true, v_true`` is ``U`` at the mean position (east,
north, m/s), without orbital motion, also during bursts.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
from numpy.typing import NDArray

from driftproc.errors import OutputError
from driftproc.synth._atomic import atomic_write_bytes, atomic_write_parquet, atomic_write_text
from driftproc.synth.beach import PlanarBeach
from driftproc.synth.currents import RipCurrentField
from driftproc.synth.frame import CITY_BEACH, ShoreFrame
from driftproc.synth.gps_error import GpsErrorModel, gps_error
from driftproc.synth.logger import LoggerModel, corruptions, iso_utc, sats_hdop, sky
from driftproc.synth.nmea import CORRUPTION_KINDS, KNOT_M_S, render_epochs
from driftproc.synth.waves import WaveField, draw_components, orbital_motion

__all__ = [
    "DropoutModel",
    "SurfingModel",
    "LoggerModel",
    "DeploymentConfig",
    "Deployment",
    "simulate_deployment",
    "write_nmea",
    "write_truth",
    "TRUTH_COLUMNS",
]

#: Truth table columns and their meaning (units).
TRUTH_COLUMNS = {
    "drifter": "drifter id, also the NMEA file stem",
    "time": "epoch time, UTC, datetime64[ns]",
    "easting_true": "true antenna easting incl. wave motion (m, EPSG:32750)",
    "northing_true": "true antenna northing incl. wave motion (m)",
    "easting_mean": "wave-averaged (mean) easting (m)",
    "northing_mean": "wave-averaged (mean) northing (m)",
    "u_true": "wave-averaged current at the mean position, east (m/s)",
    "v_true": "wave-averaged current at the mean position, north (m/s)",
    "logged": "a fix (quality 1) was written for this epoch",
    "surfing": "the drifter is carried by a bore during [t, t+1)",
    "released": "the drifter has been released (before: held at the release point, no-fix epochs)",
    "x_mean": "mean position, local cross-shore, positive onshore (m)",
    "y_mean": "mean position, local longshore (m)",
    "gps_error_easting": "GPS error added to the true position, east (m)",
    "gps_error_northing": "GPS error added to the true position, north (m)",
    "u_inst": "true instantaneous antenna velocity, east (m/s), source of RMC speed/course",
    "v_inst": "true instantaneous antenna velocity, north (m/s)",
    "u_ig": "infragravity orbital velocity, east (m/s), not in u_true",
    "v_ig": "infragravity orbital velocity, north (m/s)",
    "gga_valid": "a GGA sentence with a fix and a valid checksum was written",
    "rmc_valid": "an RMC sentence with a fix and a valid checksum was written",
}


@dataclass(frozen=True)
class DropoutModel:
    """Submergence dropouts: whole epochs with no sentence.

    Starts are a Poisson process whose rate depends on where the drifter is:
    ``rate_surfzone_per_h`` inside the surfzone, ``rate_offshore_per_h``
    offshore of it (thinning on the mean position).  Lengths (s, rounded to
    whole epochs, >= 1) are a mixture of two lognormals: short ducks under
    rollers (median ``short_median_s``, log-sd ``short_sigma``) and, with
    probability ``long_fraction``, long submergences when the drifter is rolled
    by a plunging breaker (median ``long_median_s``, log-sd ``long_sigma``).
    Defaults: ~12 dropouts per hour in the surfzone, median length ~2-3 s,
    ~10 % longer than 10 s, data recovery ~98.5-99 % (paper: "over 99 %",
    "rarely more than 10 s").  Overlapping dropouts merge.
    """

    rate_surfzone_per_h: float = 12.0
    rate_offshore_per_h: float = 2.0
    short_median_s: float = 2.5
    short_sigma: float = 0.5
    long_fraction: float = 0.1
    long_median_s: float = 14.0
    long_sigma: float = 0.3

    def __post_init__(self) -> None:
        if min(self.rate_surfzone_per_h, self.rate_offshore_per_h) < 0:
            raise ValueError("dropout rates must be >= 0")
        if not 0.0 <= self.long_fraction <= 1.0:
            raise ValueError(f"long_fraction must be in [0, 1], got {self.long_fraction}")

    def draw_lengths(self, rng: np.random.Generator, n: int) -> NDArray:
        """Dropout lengths (whole seconds, >= 1)."""
        long = rng.random(n) < self.long_fraction
        z = rng.standard_normal(n)
        ln = np.where(long, np.log(self.long_median_s) + self.long_sigma * z,
                      np.log(self.short_median_s) + self.short_sigma * z)
        return np.maximum(1, np.rint(np.exp(ln))).astype(np.int64)


@dataclass(frozen=True)
class SurfingModel:
    """Surfing bursts: a few per drifter, 5-15 s at the bore celerity.

    ``bursts_min``-``bursts_max`` bursts per drifter are planned at uniform
    times in the first ``plan_fraction`` of the window after ``margin_s``
    (so that a drifter has time to reach the outer surfzone), at least
    ``min_interval_s`` after the previous burst ended; a planned burst starts as
    soon as the drifter is where bores are fast, depth between ``start_depth_min_m``
    and the breakpoint depth; it lasts ``duration_min_s``-``duration_max_s``
    (uniform, whole seconds) unless the depth falls below ``stop_depth_m``.
    """

    bursts_min: int = 1
    bursts_max: int = 3
    duration_min_s: int = 5
    duration_max_s: int = 15
    start_depth_min_m: float = 0.68
    stop_depth_m: float = 0.4
    margin_s: float = 120.0
    plan_fraction: float = 0.6
    min_interval_s: float = 60.0
    taper_s: float = 3.0

    def __post_init__(self) -> None:
        if not 0 <= self.bursts_min <= self.bursts_max:
            raise ValueError("need 0 <= bursts_min <= bursts_max")
        if not 1 <= self.duration_min_s <= self.duration_max_s:
            raise ValueError("need 1 <= duration_min_s <= duration_max_s")


@dataclass(frozen=True)
class DeploymentConfig:
    """Everything that defines a simulated deployment (with the seed)."""

    name: str = "citybeach"
    start_utc: str = "2024-02-29T23:35:00"
    n_drifters: int = 4
    duration_s: int = 3600
    duration_jitter_s: int = 120
    release_window_s: int = 240
    release_x_m: tuple[float, float] = (-100.0, -40.0)
    release_y_m: tuple[float, float] = (-200.0, 200.0)
    dt_s: float = 1.0
    frame: ShoreFrame = CITY_BEACH
    beach: PlanarBeach = PlanarBeach()
    current: RipCurrentField = RipCurrentField()
    waves: WaveField = WaveField()
    gps: GpsErrorModel = GpsErrorModel()
    dropouts: DropoutModel = DropoutModel()
    surfing: SurfingModel = SurfingModel()
    logger: LoggerModel = LoggerModel()
    drifter_prefix: str = "D"
    first_drifter_number: int = 1

    def __post_init__(self) -> None:
        if self.n_drifters < 1:
            raise ValueError(f"n_drifters must be >= 1, got {self.n_drifters}")
        if self.duration_s < 60:
            raise ValueError(f"duration_s must be >= 60, got {self.duration_s}")
        if not (self.dt_s > 0 and 1.0 / self.dt_s == round(1.0 / self.dt_s)):
            raise ValueError(f"dt_s must divide 1 s, got {self.dt_s}")
        try:
            np.datetime64(self.start_utc, "s")
        except ValueError as exc:
            raise ValueError(f"start_utc {self.start_utc!r} is not an ISO date-time") from exc

    def to_dict(self) -> dict:
        d = {}
        for k, v in self.__dict__.items():
            d[k] = v.to_dict() if hasattr(v, "to_dict") else (asdict(v) if hasattr(v, "__dataclass_fields__") else v)
        d["release_x_m"], d["release_y_m"] = list(self.release_x_m), list(self.release_y_m)
        return d


@dataclass
class Deployment:
    """A simulated deployment: the truth table, what each file holds, and metadata.

    Attributes
    ----------
    config : DeploymentConfig
    seed : int
    truth : pandas.DataFrame
        One row per drifter per second of its logging window (see :data:`TRUTH_COLUMNS`).
    epochs : dict
        Per drifter id, the arrays :func:`~driftproc.synth.nmea.render_epochs` needs.
    corruptions : dict
        Per drifter id, the corruption arrays.
    sky : dict
        Per drifter id, the satellite sky for GSA/GSV.
    meta : dict
        JSON-ready metadata (parameters, counts, realised statistics).
    """

    config: DeploymentConfig
    seed: int
    truth: pd.DataFrame
    epochs: dict = field(repr=False)
    corruptions: dict = field(repr=False)
    sky: dict = field(repr=False)
    meta: dict = field(repr=False)

    @property
    def drifters(self) -> list[str]:
        return list(self.epochs)


# ---------------------------------------------------------------------------
def _advect(cfg: DeploymentConfig, rng: np.random.Generator, x0: NDArray, y0: NDArray, t_rel: NDArray,
            t_end: NDArray, n_t: int) -> tuple[NDArray, NDArray, NDArray, list]:
    """RK4 advection of the mean positions with surfing bursts; loop over time, vectorised over drifters."""
    beach, cur, sm = cfg.beach, cfg.current, cfg.surfing
    nd = x0.size
    alpha = np.deg2rad(cfg.waves.mean_incidence_deg)
    ca, sa = np.cos(alpha), np.sin(alpha)
    # planned bursts
    nb = rng.integers(sm.bursts_min, sm.bursts_max + 1, nd)
    nbmax = max(int(nb.max()), 1)
    lo = t_rel + sm.margin_s
    hi = np.maximum(lo + 1.0, lo + sm.plan_fraction * (t_end - sm.margin_s - lo))
    planned = rng.uniform(lo[:, None], hi[:, None], (nd, nbmax))
    planned[np.arange(nbmax)[None, :] >= nb[:, None]] = np.inf
    planned.sort(axis=1)
    dur = rng.integers(sm.duration_min_s, sm.duration_max_s + 1, (nd, nbmax))
    planned = np.concatenate([planned, np.full((nd, 1), np.inf)], axis=1)
    dur = np.concatenate([dur, np.zeros((nd, 1), np.int64)], axis=1)
    nxt = np.zeros(nd, np.int64)
    remaining = np.zeros(nd, np.int64)
    last_end = np.full(nd, -np.inf)
    x_start_max = -sm.start_depth_min_m / beach.slope  # deepest-allowed start is the breakpoint
    rows = np.arange(nd)
    sub = int(round(1.0 / cfg.dt_s))
    dt = cfg.dt_s

    xs = np.empty((n_t, nd))
    ys = np.empty((n_t, nd))
    surf = np.zeros((n_t, nd), bool)
    bursts: list = []
    open_burst: dict[int, dict] = {}
    x, y = x0.astype(float).copy(), y0.astype(float).copy()

    def vel(xx, yy, tt, surfing, active, any_surf, all_active):
        u, v = cur.velocity(xx, yy, tt)
        if any_surf:  # the masks are skipped when they would change nothing (same values, fewer ufuncs)
            c = beach.bore_speed_m_s(xx)
            u = np.where(surfing, c * ca, u)
            v = np.where(surfing, c * sa, v)
        if not all_active:
            u, v = np.where(active, u, 0.0), np.where(active, v, 0.0)
        return u, v

    for it in range(n_t):
        t = float(it)
        xs[it], ys[it] = x, y
        active = (t >= t_rel) & (t < t_end - 1)
        if not active.any():
            continue
        due = planned[rows, nxt] <= t
        zone = (x >= -beach.surfzone_width_m) & (x <= x_start_max)
        start = active & (remaining == 0) & due & zone & (t - last_end >= sm.min_interval_s)
        if start.any():
            remaining[start] = dur[rows[start], nxt[start]]
            nxt[start] += 1
            for d in np.flatnonzero(start):
                open_burst[int(d)] = {"drifter": int(d), "start_s": it, "x_start_m": float(x[d])}
        surfing = active & (remaining > 0)
        surf[it] = surfing
        flags = (surfing, active, bool(surfing.any()), bool(active.all()))
        for k in range(sub):
            tt = t + k * dt
            k1 = vel(x, y, tt, *flags)
            k2 = vel(x + 0.5 * dt * k1[0], y + 0.5 * dt * k1[1], tt + 0.5 * dt, *flags)
            k3 = vel(x + 0.5 * dt * k2[0], y + 0.5 * dt * k2[1], tt + 0.5 * dt, *flags)
            k4 = vel(x + dt * k3[0], y + dt * k3[1], tt + dt, *flags)
            x = x + dt / 6.0 * (k1[0] + 2 * k2[0] + 2 * k3[0] + k4[0])
            y = y + dt / 6.0 * (k1[1] + 2 * k2[1] + 2 * k3[1] + k4[1])
        if surfing.any():
            remaining[surfing] -= 1
            shallow = surfing & (beach.depth_m(x) < sm.stop_depth_m)
            remaining[shallow] = 0
            ended = surfing & ((remaining == 0) | ~((t + 1) < t_end - 1))
            remaining[ended] = 0
            last_end[ended] = t + 1
            for d in np.flatnonzero(ended):
                b = open_burst.pop(int(d))
                b.update(end_s=it + 1, x_end_m=float(x[d]), stopped_shallow=bool(shallow[d]))
                bursts.append(b)
    return xs, ys, surf, bursts


def _raised_cosine_taper(surf: NDArray, taper_s: float) -> tuple[NDArray, NDArray]:
    """w(t): 0 while surfing, raised-cosine ramp to 1 within taper_s of a burst; and dw/dt."""
    from scipy.ndimage import distance_transform_edt

    w = np.ones(surf.shape)
    for d in range(surf.shape[1]):  # loop over drifters, vectorised over time
        col = surf[:, d]
        if col.any():
            dist = distance_transform_edt(~col)
            r = np.clip(dist / taper_s, 0.0, 1.0)
            w[:, d] = 0.5 * (1.0 - np.cos(np.pi * r))
    return w, np.gradient(w, axis=0)


def _dropout_mask(cfg: DeploymentConfig, rng: np.random.Generator, xm: NDArray, t_rel: NDArray,
                  t_end: NDArray) -> NDArray:
    """Boolean (T, D): epoch lost to submergence.  Vectorised thinning of a Poisson process."""
    dm = cfg.dropouts
    n_t, nd = xm.shape
    lam_max = max(dm.rate_surfzone_per_h, dm.rate_offshore_per_h) / 3600.0
    span = np.maximum(t_end - t_rel - 10, 0)
    counts = rng.poisson(lam_max * span)
    who = np.repeat(np.arange(nd), counts)
    start = (t_rel[who] + 5 + rng.random(who.size) * span[who]).astype(np.int64)
    in_sz = cfg.beach.in_surfzone(xm[np.minimum(start, n_t - 1), who])
    rate = np.where(in_sz, dm.rate_surfzone_per_h, dm.rate_offshore_per_h) / 3600.0
    keep = rng.random(who.size) * lam_max < rate
    lengths = dm.draw_lengths(rng, who.size)
    who, start, lengths = who[keep], start[keep], lengths[keep]
    diff = np.zeros((n_t + 1, nd), np.int64)
    np.add.at(diff, (np.minimum(start, n_t), who), 1)
    np.add.at(diff, (np.minimum(start + lengths, n_t), who), -1)
    return np.cumsum(diff[:-1], axis=0) > 0


def _runs(mask: NDArray) -> tuple[NDArray, NDArray]:
    """Start indices and lengths of the True runs of a 1-D boolean array."""
    m = np.concatenate([[False], mask, [False]]).astype(np.int8)
    d = np.diff(m)
    s, e = np.flatnonzero(d == 1), np.flatnonzero(d == -1)
    return s, e - s


def simulate_deployment(config: DeploymentConfig | None = None, *, seed: int = 0,
                        count_lines: bool = True) -> Deployment:
    """Simulate one deployment of several drifters.

    Parameters
    ----------
    config : DeploymentConfig, optional
        Parameters (defaults: City Beach, 4 drifters, ~1 h, starting 2024-02-29
        23:35 UTC, i.e. 07:35 Perth time, so the UTC date changes mid-file).
    seed : int
        Seed of the one :class:`numpy.random.Generator` (PCG64) that draws
        everything, in a fixed order: the same seed gives the same deployment.
    count_lines : bool
        Render the logs once to record line numbers of the corrupt lines,
        sizes and sha256 in ``meta`` (skip for speed when only the logs are wanted).

    Returns
    -------
    Deployment

    Examples
    --------
    >>> dep = simulate_deployment(DeploymentConfig(n_drifters=1, duration_s=300, duration_jitter_s=0,
    ...                                            release_window_s=0), seed=1)
    >>> dep.drifters, bool(dep.truth["logged"].mean() > 0.9)
    (['D01'], True)
    """
    cfg = config if config is not None else DeploymentConfig()
    rng = np.random.default_rng(seed)
    nd = cfg.n_drifters
    t0 = int(np.datetime64(cfg.start_utc, "s").astype(np.int64))
    # --- timeline (s after t0) -------------------------------------------------
    t_on = np.sort(rng.integers(0, cfg.release_window_s + 1, nd))
    t_on[0] = 0
    n_nofix = rng.integers(cfg.logger.nofix_min, cfg.logger.nofix_max + 1, nd)
    t_rel = (t_on + n_nofix).astype(float)
    dur = cfg.duration_s + rng.integers(-cfg.duration_jitter_s, cfg.duration_jitter_s + 1, nd)
    t_off = t_on + dur
    n_t = int(t_off.max())
    x0 = rng.uniform(*cfg.release_x_m, nd)
    y0 = np.sort(rng.uniform(*cfg.release_y_m, nd))
    # --- trajectories ------------------------------------------------------------
    xm, ym, surf, bursts = _advect(cfg, rng, x0, y0, t_rel, t_off.astype(float), n_t)
    ts = np.arange(n_t, dtype=float)
    comps = draw_components(rng, cfg.waves, nd)
    orb = orbital_motion(ts, comps)
    w, dw = _raised_cosine_taper(surf, cfg.surfing.taper_s)
    released = ts[:, None] >= t_rel[None, :]
    w = np.where(released, w, 0.0)
    dw = np.where(released, dw, 0.0)
    xt = xm + w * orb["xi_x"]
    yt = ym + w * orb["xi_y"]
    uc, vc = cfg.current.velocity(xm, ym, ts[:, None])
    c = cfg.beach.bore_speed_m_s(xm)
    alpha = np.deg2rad(cfg.waves.mean_incidence_deg)
    umx = np.where(surf, c * np.cos(alpha), uc)
    vmy = np.where(surf, c * np.sin(alpha), vc)
    moving = released & (ts[:, None] < (t_off - 1)[None, :])
    ux_inst = np.where(moving, umx, 0.0) + w * orb["u_x"] + dw * orb["xi_x"]
    uy_inst = np.where(moving, vmy, 0.0) + w * orb["u_y"] + dw * orb["xi_y"]
    # --- errors and logger ----------------------------------------------------------
    err = gps_error(rng, n_t, cfg.gps, nd)
    lost = _dropout_mask(cfg, rng, xm, t_rel, t_off.astype(float))
    sats, hdop = sats_hdop(cfg.logger, rng, n_t, nd)
    fr = cfg.frame
    e_true, n_true = fr.local_to_utm(xt, yt)
    e_mean, n_mean = fr.local_to_utm(xm, ym)
    u_true, v_true = fr.rotate_to_en(uc, vc)
    u_inst, v_inst = fr.rotate_to_en(ux_inst, uy_inst)
    u_ig, v_ig = fr.rotate_to_en(w * orb["ig_x"], w * orb["ig_y"])
    e_obs, n_obs = e_true + err["easting"], n_true + err["northing"]
    lat_obs, lon_obs = fr.utm_to_latlon(e_obs, n_obs)
    alt = cfg.logger.msl_offset_m + err["vertical"]

    ids = [f"{cfg.drifter_prefix}{i + cfg.first_drifter_number:02d}" for i in range(nd)]
    frames, epochs, corrs, skies, per = [], {}, {}, {}, {}
    for d, did in enumerate(ids):
        win = slice(int(t_on[d]), int(t_off[d]))
        tw = np.arange(int(t_on[d]), int(t_off[d]))
        rel_d = tw >= t_rel[d]
        fix_d = rel_d & ~lost[win, d]
        written = fix_d | ~rel_d  # nofix epochs are written too
        sel = np.flatnonzero(written)
        ep = {
            "t_s": t0 + tw[sel],
            "fix": fix_d[sel],
            "lat": lat_obs[win, d][sel],
            "lon": lon_obs[win, d][sel],
            "n_sats": sats[win, d][sel],
            "hdop": hdop[win, d][sel],
            "alt_m": alt[win, d][sel],
            "sog_knots": np.hypot(u_inst[win, d], v_inst[win, d])[sel] / KNOT_M_S,
            "cog_deg": np.rad2deg(np.arctan2(u_inst[win, d], v_inst[win, d]))[sel] % 360.0,
            "gsa": ((t0 + tw[sel]) % cfg.logger.gsv_interval_s) == 0,
        }
        fix_epoch_idx = np.flatnonzero(ep["fix"])
        cor = corruptions(rng, fix_epoch_idx, cfg.logger.corrupt_rate_per_line)
        sky_d = sky(rng, t0 + int(t_on[d]))
        epochs[did], corrs[did], skies[did] = ep, cor, sky_d
        gga_ok = np.zeros(tw.size, bool)
        rmc_ok = np.zeros(tw.size, bool)
        gga_ok[sel[ep["fix"]]] = True
        rmc_ok[sel[ep["fix"]]] = True
        bad_rows = sel[cor["epoch"]]
        gga_ok[bad_rows[cor["sentence"] == 0]] = False
        rmc_ok[bad_rows[cor["sentence"] == 1]] = False
        n = tw.size
        frames.append(pd.DataFrame({
            "drifter": np.full(n, did),
            "time": pd.to_datetime((t0 + tw).astype("int64") * 1_000_000_000, utc=True).as_unit("ns"),
            "easting_true": e_true[win, d], "northing_true": n_true[win, d],
            "easting_mean": e_mean[win, d], "northing_mean": n_mean[win, d],
            "u_true": u_true[win, d], "v_true": v_true[win, d],
            "logged": fix_d, "surfing": surf[win, d], "released": rel_d,
            "x_mean": xm[win, d], "y_mean": ym[win, d],
            "gps_error_easting": err["easting"][win, d], "gps_error_northing": err["northing"][win, d],
            "u_inst": u_inst[win, d].astype(np.float32), "v_inst": v_inst[win, d].astype(np.float32),
            "u_ig": u_ig[win, d].astype(np.float32), "v_ig": v_ig[win, d].astype(np.float32),
            "gga_valid": gga_ok, "rmc_valid": rmc_ok,
        }))
        # per-drifter metadata
        ds, dl = _runs(lost[win, d] & rel_d)
        ee, en = err["easting"][win, d][fix_d], err["northing"][win, d][fix_d]
        b_d = [b for b in bursts if b["drifter"] == d]
        burst_meta = []
        for b in b_d:
            s_, e_ = b["start_s"], b["end_s"]
            dist = float(np.hypot(xm[e_, d] - xm[s_, d], ym[e_, d] - ym[s_, d]))
            burst_meta.append({
                "start": iso_utc(t0 + s_), "end": iso_utc(t0 + e_), "seconds": e_ - s_,
                "x_start_m": round(b["x_start_m"], 3), "x_end_m": round(b["x_end_m"], 3),
                "mean_speed_m_s": round(dist / (e_ - s_), 4), "stopped_shallow": b["stopped_shallow"],
            })
        per[did] = {
            "file": f"{did}.nmea",
            "power_on": iso_utc(t0 + int(t_on[d])), "release": iso_utc(t0 + int(t_rel[d])),
            "end": iso_utc(t0 + int(t_off[d]) - 1),
            "release_x_m": round(float(x0[d]), 3), "release_y_m": round(float(y0[d]), 3),
            "epochs": int(n), "nofix_epochs": int(n_nofix[d]), "fixes_logged": int(fix_d.sum()),
            "dropouts": int(ds.size), "dropout_epochs": int(dl.sum()),
            "dropouts_longer_than_10s": int((dl > 10).sum()),
            "dropout_lengths_s": dl.tolist(), "dropout_starts": [iso_utc(t0 + int(t_on[d]) + int(s)) for s in ds],
            "surfing_bursts": burst_meta, "surfing_seconds": int(surf[win, d].sum()),
            "gps_error_std_realised_m": {"easting": round(float(ee.std()), 4),
                                         "northing": round(float(en.std()), 4)},
        }
    truth = pd.concat(frames, ignore_index=True)
    truth["drifter"] = truth["drifter"].astype("category")
    fix_all = truth["logged"].to_numpy()
    meta = {
        "kind": "driftproc synthetic deployment truth",
        "schema_version": 1,
        "deployment": cfg.name,
        "seed": seed,
        "generator": "driftproc.synth.simulate_deployment",
        "epsg": fr.epsg,
        "crs": f"EPSG:{fr.epsg}",
        "shore_normal_bearing_deg": fr.shore_normal_bearing_deg,
        "frame": fr.to_dict(),
        "start_utc": iso_utc(t0),
        "sample_interval_s": 1.0,
        "parameters": cfg.to_dict(),
        "wave_components": comps.to_dict(),
        "gps_error_std_m": {
            "parameter": {"easting": cfg.gps.std_easting_m, "northing": cfg.gps.std_northing_m},
            "realised": {"easting": round(float(truth["gps_error_easting"][fix_all].std()), 4),
                         "northing": round(float(truth["gps_error_northing"][fix_all].std()), 4)},
        },
        "columns": TRUTH_COLUMNS,
        "drifters": per,
    }
    dep = Deployment(cfg, seed, truth, epochs, corrs, skies, meta)
    if count_lines:
        _fill_counts(dep)
    return dep


def _fill_counts(dep: Deployment) -> None:
    """Line counts and corrupt-line records (rendering is deterministic, so do it once here)."""
    tot: dict[str, Any] = {"epochs": 0, "fixes_logged": 0, "nofix_epochs": 0, "dropouts": 0, "dropout_epochs": 0,
           "dropouts_longer_than_10s": 0, "surfing_bursts": 0, "surfing_seconds": 0, "corrupt_lines": 0,
           "lines": 0}
    kinds = dict.fromkeys(CORRUPTION_KINDS, 0)
    for did in dep.drifters:
        data, info = _render(dep, did)
        m = dep.meta["drifters"][did]
        cor = dep.corruptions[did]
        ep = dep.epochs[did]
        m["lines"] = info["n_lines"]
        m["bytes"] = len(data)
        m["sha256"] = hashlib.sha256(data).hexdigest()
        m["corrupt_lines"] = [
            {"line": int(ln), "kind": CORRUPTION_KINDS[int(k)], "sentence": ("GGA", "RMC")[int(s)],
             "time": iso_utc(int(ep["t_s"][e]))}
            for ln, k, s, e in zip(info["corrupt_line"], cor["kind"], cor["sentence"], cor["epoch"])
        ]
        for r in m["corrupt_lines"]:
            kinds[r["kind"]] += 1
        for k in ("epochs", "fixes_logged", "nofix_epochs", "dropouts", "dropout_epochs",
                  "dropouts_longer_than_10s", "surfing_seconds"):
            tot[k] += m[k]
        tot["surfing_bursts"] += len(m["surfing_bursts"])
        tot["corrupt_lines"] += len(m["corrupt_lines"])
        tot["lines"] += m["lines"]
    tot["corrupt_lines_by_kind"] = kinds
    dep.meta["counts"] = tot


def _render(dep: Deployment, did: str) -> tuple[bytes, dict]:
    return render_epochs(dep.epochs[did], dep.corruptions[did], dep.sky[did],
                         geoid_sep_m=dep.config.logger.geoid_sep_m)


def write_nmea(deployment: Deployment, out_dir: str | Path, *, overwrite: bool = False) -> list[Path]:
    """Write one ``<drifter>.nmea`` file per drifter into ``out_dir`` (atomically).

    Returns the paths written.  Raises :class:`~driftproc.errors.OutputError`
    if a file exists and ``overwrite`` is False.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths = []
    for did in deployment.drifters:
        p = out / f"{did}.nmea"
        if p.exists() and not overwrite:
            raise OutputError(f"{p} exists; pass overwrite=True (--overwrite) to replace it")
        data, _ = _render(deployment, did)
        atomic_write_bytes(p, data)
        paths.append(p)
    return paths


def write_truth(deployment: Deployment, truth_dir: str | Path, *, overwrite: bool = False) -> tuple[Path, Path]:
    """Write ``<name>_truth.parquet`` and ``<name>_truth.json`` into ``truth_dir`` (atomically)."""
    out = Path(truth_dir)
    out.mkdir(parents=True, exist_ok=True)
    name = deployment.config.name
    pq, js = out / f"{name}_truth.parquet", out / f"{name}_truth.json"
    for p in (pq, js):
        if p.exists() and not overwrite:
            raise OutputError(f"{p} exists; pass overwrite=True (--overwrite) to replace it")
    text = json.dumps(deployment.meta, indent=1, sort_keys=False) + "\n"
    atomic_write_parquet(pq, deployment.truth, {"driftproc.synth": json.dumps(
        {k: deployment.meta[k] for k in ("kind", "schema_version", "deployment", "seed", "epsg",
                                         "shore_normal_bearing_deg", "columns")})})
    atomic_write_text(js, text)
    return pq, js
