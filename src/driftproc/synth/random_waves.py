"""Drifters in a known linear random wave field, with a receiver that logs Doppler velocity.

The truth for ``driftproc waves`` and for the Doppler/fused velocity sources.
A directional JONSWAP sea in water of constant depth ``h`` is the sum of
``K`` linear components (one direction each, random phase)::

    eta(t)  = sum_i a_i cos(psi_i),          psi_i = phi_i - omega_i t
    u(t)    = U + sum_i a_i omega_i coth(k_i h) cos(theta_i) cos(psi_i)
    v(t)    = V + sum_i a_i omega_i coth(k_i h) sin(theta_i) cos(psi_i)
    xi_x(t) = sum_i a_i coth(k_i h) cos(theta_i) sin(psi_i) ...     (displacement, -d/dt of it is u)
    w(t)    = d eta / dt = sum_i a_i omega_i sin(psi_i)

with ``omega_i^2 = g k_i tanh(k_i h)`` (solved per component by Brent's method,
independently of :func:`driftproc.analysis.waves.wavenumber`), ``theta_i`` the
direction the component travels to (radians anticlockwise from east) and
``(U, V)`` a steady current.  The surface velocity of linear theory is the
drifter's velocity to first order; the phases are those at the drifter's mean
starting position (the current does not Doppler-shift the waves: the truth
spectrum is the one the drifter meets).

Frequencies lie on the record's Fourier grid ``f_i = i / T`` between
``f_min_hz`` and ``f_max_hz``, so the realised elevation variance over the
record is exactly ``sum a_i^2 / 2`` (the truth's ``hs_m = 4 sqrt(sum a_i^2/2)``);
the amplitudes are ``a_i = sqrt(2 E(f_i) df)`` with ``E`` the JONSWAP
spectrum scaled to ``hs_m`` (peak enhancement ``gamma``), and the directions
are drawn from a wrapped normal of standard deviation ``spread_deg`` about the
mean, whose circular moments are ``m1 = exp(-s^2/2)``, ``m2 = exp(-2 s^2)``.

The receiver logs positions (UTM, with the coloured GPS error of
:mod:`driftproc.synth.gps_error` and the logger's 0.0001' rounding when written
as NMEA), its Doppler velocity with independent white noise of
``doppler_noise_m_s`` per axis (speed and course as RMC writes them), and the
altitude ``alt = eta + vertical error``.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np
import pandas as pd

from driftproc.synth.gps_error import GpsErrorModel, gps_error

__all__ = ["RandomWaveConfig", "jonswap", "simulate_wave_drifters", "write_wave_nmea"]

G = 9.81


@dataclass(frozen=True)
class RandomWaveConfig:
    """Parameters of the synthetic wave record; units in the names.

    ``dir_from_deg`` is the mean direction the waves come *from*, degrees
    clockwise from true north (nautical convention).
    """

    hs_m: float = 1.0
    tp_s: float = 10.0
    gamma: float = 3.3
    dir_from_deg: float = 250.0
    spread_deg: float = 20.0
    depth_m: float = 6.0
    duration_s: float = 2048.0
    fs_hz: float = 1.0
    f_min_hz: float = 0.04
    f_max_hz: float = 0.45
    current_east_m_s: float = 0.10
    current_north_m_s: float = -0.05
    doppler_noise_m_s: float = 0.03
    gps: GpsErrorModel = GpsErrorModel()
    vertical_noise_m: float = 0.05
    lat0_deg: float = -31.95
    lon0_deg: float = 115.75
    start: str = "2024-03-01T00:00:00Z"

    def __post_init__(self) -> None:
        for name in ("hs_m", "tp_s", "gamma", "depth_m", "duration_s", "fs_hz", "f_min_hz", "f_max_hz"):
            v = getattr(self, name)
            if not (np.isfinite(v) and v > 0):
                raise ValueError(f"{name} must be a positive number, got {v!r}")
        if not self.f_min_hz < self.f_max_hz <= self.fs_hz / 2:
            raise ValueError("need f_min_hz < f_max_hz <= fs_hz / 2")

    def to_dict(self) -> dict:
        d = asdict(self)
        d["gps"] = asdict(self.gps)
        return d


def jonswap(f_hz, *, hs_m: float, tp_s: float, gamma: float = 3.3):
    """JONSWAP frequency spectrum (m^2/Hz) scaled so that ``4 sqrt(int E df) = hs_m``.

    ``E(f) ~ f^-5 exp(-5/4 (f/fp)^-4) gamma^r``, ``r = exp(-(f - fp)^2 / (2 s^2 fp^2))``,
    ``s = 0.07`` below and ``0.09`` above the peak ``fp = 1 / tp_s`` (Hasselmann et al. 1973);
    the scale is found numerically on a fine grid.

    >>> f = np.linspace(0.01, 1.0, 20000)
    >>> e = jonswap(f, hs_m=2.0, tp_s=10.0)
    >>> round(float(4 * np.sqrt(np.trapezoid(e, f))), 3), round(float(f[np.argmax(e)]), 3)
    (2.0, 0.1)
    """
    f = np.asarray(f_hz, dtype=float)
    fp = 1.0 / tp_s

    def shape(x):
        x = np.asarray(x, dtype=float)
        with np.errstate(divide="ignore", over="ignore", invalid="ignore"):
            s = np.where(x <= fp, 0.07, 0.09)
            r = np.exp(-((x - fp) ** 2) / (2 * s**2 * fp**2))
            e = x**-5.0 * np.exp(-1.25 * (x / fp) ** -4.0) * gamma**r
        return np.where(x > 0, e, 0.0)

    fine = np.linspace(fp / 10, fp * 20, 200001)
    m0 = np.trapezoid(shape(fine), fine)
    return shape(f) * (hs_m / 4.0) ** 2 / m0


def _wavenumber_brent(omega: np.ndarray, depth_m: float) -> np.ndarray:
    from scipy.optimize import brentq

    out = np.empty(omega.size)
    for i, w in enumerate(omega):  # a few hundred components, once per record
        k_deep = w * w / G
        k_shallow = w / np.sqrt(G * depth_m)
        out[i] = brentq(lambda k, w=w: G * k * np.tanh(k * depth_m) - w * w, 0.5 * k_deep,
                        2.0 * max(k_shallow, k_deep), xtol=1e-14, rtol=1e-14)
    return out


def simulate_wave_drifters(config: RandomWaveConfig | None = None, *, n_drifters: int = 1, seed: int = 0):
    """Simulate drifters in a linear random wave field (module docstring).

    Parameters
    ----------
    config : RandomWaveConfig, optional
    n_drifters : int
        Drifters, each with its own phases, directions and errors.
    seed : int
        Seed of the random generator.

    Returns
    -------
    table : DataFrame
        One row per drifter and epoch, schema columns: ``drifter``, ``time``,
        ``lat``, ``lon``, ``alt`` (m), ``easting``, ``northing`` (m, EPSG:32750
        for the default site), ``sog`` (m/s), ``cog`` (deg), ``vel_e``,
        ``vel_n``, ``vel_d`` (m/s, down, with the Doppler noise), ``fix_quality``, ``flag``,
        ``rejected``, ``source``,
        plus the truth columns ``u_true``, ``v_true`` (m/s), ``eta_true`` (m).
    truth : dict
        ``config``, ``epsg``; per drifter the realised ``hs_m`` (in
        ``[f_min_hz, f_max_hz]``), ``tp_s`` (the model peak), ``dir_from_deg``
        and ``spread_deg`` (Kuik et al. 1988, from the energy-weighted circular
        moments of the drawn directions), ``a1``, ``b1``, ``a2``, ``b2``, and the
        model spectrum ``frequency_hz``, ``energy_m2_hz``.
    """
    from driftproc.geo import project, unproject, utm_epsg

    cfg = config or RandomWaveConfig()
    rng = np.random.default_rng(seed)
    n = int(round(cfg.duration_s * cfg.fs_hz))
    t = np.arange(n) / cfg.fs_hz
    T = n / cfg.fs_hz
    fi = np.arange(1, n // 2) / T
    fi = fi[(fi >= cfg.f_min_hz) & (fi <= cfg.f_max_hz)]
    df = 1.0 / T
    E = jonswap(fi, hs_m=cfg.hs_m, tp_s=cfg.tp_s, gamma=cfg.gamma)
    amp = np.sqrt(2.0 * E * df)
    omega = 2 * np.pi * fi
    k = _wavenumber_brent(omega, cfg.depth_m)
    coth = 1.0 / np.tanh(k * cfg.depth_m)
    theta0 = np.deg2rad(270.0 - cfg.dir_from_deg)  # travel-to direction, anticlockwise from east
    epsg = utm_epsg(cfg.lat0_deg, cfg.lon0_deg)
    e0, n0 = project(np.array([cfg.lat0_deg]), np.array([cfg.lon0_deg]), epsg)
    t0 = pd.Timestamp(cfg.start)
    tables, truth_d = [], {}
    for d in range(n_drifters):
        did = f"W{d + 1:02d}"
        phi = rng.uniform(0, 2 * np.pi, fi.size)
        th = theta0 + np.deg2rad(cfg.spread_deg) * rng.standard_normal(fi.size)
        psi = phi[None, :] - omega[None, :] * t[:, None]  # (T, K)
        c, s = np.cos(psi), np.sin(psi)
        eta = c @ amp
        uh = amp * omega * coth
        u = cfg.current_east_m_s + c @ (uh * np.cos(th))
        v = cfg.current_north_m_s + c @ (uh * np.sin(th))
        # displacement: d/dt (a coth sin psi) = -a omega coth cos psi ... sign chosen so that d xi/dt = u - U
        xi_x = -(s @ (amp * coth * np.cos(th)))
        xi_y = -(s @ (amp * coth * np.sin(th)))
        w = s @ (amp * omega)
        err = gps_error(rng, n, cfg.gps, 1, dt_s=1.0 / cfg.fs_hz)
        ex, ey = err["easting"][:, 0], err["northing"][:, 0]
        x0 = e0[0] + 30.0 * d
        easting = x0 + cfg.current_east_m_s * t + xi_x + ex
        northing = n0[0] + cfg.current_north_m_s * t + xi_y + ey
        ue = u + cfg.doppler_noise_m_s * rng.standard_normal(n)
        vn = v + cfg.doppler_noise_m_s * rng.standard_normal(n)
        lat, lon = unproject(easting, northing, epsg)
        tab = pd.DataFrame({
            "drifter": did,
            "time": t0 + pd.to_timedelta(np.round(t * 1e9).astype(np.int64), unit="ns"),
            "lat": lat, "lon": lon,
            "alt": eta + cfg.vertical_noise_m * rng.standard_normal(n),
            "fix_quality": np.ones(n, np.int8),
            "sog": np.hypot(ue, vn).astype(np.float32),
            "cog": (np.degrees(np.arctan2(ue, vn)) % 360.0).astype(np.float32),
            "vel_e": ue, "vel_n": vn, "vel_d": -(w + cfg.doppler_noise_m_s * rng.standard_normal(n)),
            "easting": easting, "northing": northing,
            "flag": np.zeros(n, np.uint32), "rejected": np.zeros(n, bool), "source": f"{did}.nmea",
            "u_true": u, "v_true": v, "eta_true": eta, "w_true": w,
        })
        tables.append(tab)
        en = amp**2 / 2
        m1 = np.array([np.sum(en * np.cos(th)), np.sum(en * np.sin(th))]) / en.sum()
        m2 = np.array([np.sum(en * np.cos(2 * th)), np.sum(en * np.sin(2 * th))]) / en.sum()
        mean_to = np.arctan2(m1[1], m1[0])
        truth_d[did] = {
            "hs_m": float(4 * np.sqrt(en.sum())),
            "tp_s": float(cfg.tp_s),
            "dir_from_deg": float((270.0 - np.degrees(mean_to)) % 360.0),
            "spread_deg": float(np.degrees(np.sqrt(2 * (1 - np.hypot(*m1))))),
            "a1": float(m1[0]), "b1": float(m1[1]), "a2": float(m2[0]), "b2": float(m2[1]),
        }
    table = pd.concat(tables, ignore_index=True)
    truth = {"config": cfg.to_dict(), "epsg": int(epsg), "drifters": truth_d,
             "frequency_hz": fi.tolist(), "energy_m2_hz": E.tolist()}
    return table, truth


def write_wave_nmea(table: pd.DataFrame, out_dir, *, overwrite: bool = False) -> list:
    """Write each drifter of a 1 Hz :func:`simulate_wave_drifters` table as an NMEA log (GGA + RMC).

    RMC carries the Doppler speed (knots, 3 decimals) and course (0.01 degree);
    positions are rounded to 0.0001'.  Returns the paths written.
    """
    from pathlib import Path

    from driftproc.io.stagefile import atomic_write
    from driftproc.synth.nmea import KNOT_M_S, render_epochs

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths = []
    for did, g in table.groupby("drifter", sort=False):
        ts = pd.DatetimeIndex(g["time"]).as_unit("ns").asi8
        if np.any(ts % 1_000_000_000):
            raise ValueError("write_wave_nmea writes whole-second epochs only (1 Hz tables)")
        nrow = len(g)
        ep = {
            "t_s": ts // 1_000_000_000, "fix": np.ones(nrow, bool),
            "lat": g["lat"].to_numpy(), "lon": g["lon"].to_numpy(),
            "n_sats": np.full(nrow, 9), "hdop": np.full(nrow, 0.9), "alt_m": g["alt"].to_numpy() + 10.0,
            "sog_knots": g["sog"].to_numpy(float) / KNOT_M_S, "cog_deg": g["cog"].to_numpy(float),
        }
        data, _ = render_epochs(ep)
        p = out / f"{did}.nmea"
        if p.exists() and not overwrite:
            raise FileExistsError(f"{p} exists (use overwrite=True)")
        atomic_write(p, lambda f, data=data: f.write(data))
        paths.append(p)
    return paths
