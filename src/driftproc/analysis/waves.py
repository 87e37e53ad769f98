"""Wave statistics from drifter velocities (after SWIFT-codes ``Waves/GPSwaves.m``).

A surface drifter moves with the water's orbital velocity, so its horizontal
velocity spectrum gives the elevation spectrum through linear theory, as the
SWIFT and microSWIFT buoys do with their GPS Doppler velocities (Herbers et al.
2012, Thomson et al. 2018).  Per burst (default 512 s, the microSWIFT burst):

1. **Velocities.**  East/north Doppler velocity from the receiver
   (:func:`driftproc.stages.velocity.doppler_east_north`), QC'd and despiked
   (:func:`driftproc.stages.velocity.doppler_qc`), rejected samples interpolated;
   or, with ``source="positions"``, centred differences of the unfiltered
   positions (for comparison: position noise grows as f^2 in the velocity).
2. **Spectra** (:func:`burst_spectra`).  Windows of ``window_s`` (256 s) with
   75 % overlap, each linearly detrended and tapered with ``sin(pi n / N)``;
   one-sided auto- and cross-spectra ``S_ab = 2 X_a X_b^* / (fs sum w^2)``
   averaged over windows, then ``merge`` (3) neighbouring Fourier bins averaged
   into one band of width ``merge / window_s`` centred on the mean of its bins.
   Degrees of freedom ``2 n_windows merge`` as GPSwaves counts them (the
   overlap makes the windows dependent; the Welch-equivalent count is lower).
3. **Elevation spectrum** (:func:`elevation_transfer`).  For a linear wave of
   amplitude ``a`` in depth ``h`` the surface horizontal velocity amplitude is
   ``a omega coth(k h)`` (``omega^2 = g k tanh(k h)``, :func:`wavenumber`), so::

       E(f) = (S_uu(f) + S_vv(f)) tanh^2(k h) / omega^2          (m^2/Hz)

   GPSwaves uses the deep-water limit ``tanh = 1``; in a surfzone (``k h`` of
   0.3-1) that overestimates E by ``coth^2(k h)``, a factor 1.7 at kh = 1 and 11
   at kh = 0.3, so the depth is required unless ``deep_water`` is asked for.
4. **Bulk statistics** over ``f_min_hz <= f <= f_max_hz`` (default 0.05-0.5 Hz,
   GPSwaves' band): ``Hs = 4 sqrt(sum E df)``; ``Tp = 1 / f`` at the maximum of
   ``E`` (GPSwaves picks the peak of the velocity spectrum, which in deep water
   sits a band or more above the elevation peak: ``f^2`` weighting);
   ``Te = m_-1 / m_0`` (energy period) and ``Tm01 = m_0 / m_1``.
5. **Directional moments** (Kuik et al. 1988): with ``C`` the co-spectrum::

       a2 = (S_uu - S_vv) / (S_uu + S_vv),       b2 = 2 C_uv / (S_uu + S_vv)
       a1 = C_uz / sqrt((S_uu + S_vv) S_zz),     b1 = C_vz / sqrt((S_uu + S_vv) S_zz)

   ``a1, b1`` need a vertical: the GPS altitude ``alt`` as elevation
   (``vertical="alt"``, GPSwaves' ``z``), or the receiver's vertical velocity
   (``vertical="vel_d"``, UBX NAV-PVT velD, down), turned into elevation per
   Fourier bin, ``Z = W / (i 2 pi f)`` with ``W = -velD``.  Directions of travel
   ``theta_1 = atan2(b1, a1)``, ``theta_2 = atan2(b2, a2) / 2`` (anticlockwise
   from east); spreads ``sigma_1 = sqrt(2 (1 - sqrt(a1^2 + b1^2)))``,
   ``sigma_2 = sqrt((1 - sqrt(a2^2 + b2^2)) / 2)`` (GPSwaves' spread formulas
   have slips: ``a1^2 + b2^2`` and ``cos`` twice; these are Kuik's).  Bulk
   values use the energy-weighted moments over the band.  The reported
   direction is the one waves come *from*, degrees clockwise from true north:
   ``dir = (270 - theta) mod 360``.  Without a vertical ``theta_2`` leaves a
   180 degree ambiguity; it is resolved with the shore normal (waves travel
   onshore, within 90 degrees of ``shore_normal_deg``) when the frame is known,
   otherwise the direction is NaN and the burst flagged ``dir_ambiguous``.

Quality flags (``quality`` column, ``;``-separated, ``ok`` when none):
``short`` (burst shorter than ``burst_s``; under one window it is not
analysed), ``gappy`` (more than ``max_filled_fraction`` of the samples
gap-filled or Doppler-rejected), ``surfing`` (inside a surfing event: the
drifter is carried by a bore, not moved by orbital motion), ``rate`` (the rate
cannot resolve the band: ``fs < 2 f_max_hz``; not analysed), ``dir_ambiguous``,
``no_peak`` (the maximum of E is in the lowest band of the statistics: a red
spectrum, receiver noise or motion slower than waves, not a sea; GPSwaves
falls back to the energy period when Tp > 18 s and voids the burst above 20 s).

References
----------
Herbers, T. H. C., Jessen, P. F., Janssen, T. T., Colbert, D. B. and MacMahan,
J. H. (2012). Observing ocean surface waves with GPS-tracked buoys. *J. Atmos.
Oceanic Technol.* 29, 944-959.

Kuik, A. J., van Vledder, G. Ph. and Holthuijsen, L. H. (1988). A method for
the routine analysis of pitch-and-roll buoy wave data. *J. Phys. Oceanogr.* 18,
1020-1034.

Thomson, J., Girton, J. B., Jha, R. and Trapani, A. (2018). Measurements of
directional wave spectra and wind stress from a Wave Glider autonomous surface
vehicle. *J. Atmos. Oceanic Technol.* 35, 347-363.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pandas as pd

from driftproc.errors import AnalysisError, SchemaError

__all__ = [
    "G_M_S2",
    "wavenumber",
    "elevation_transfer",
    "burst_spectra",
    "wave_statistics",
    "waves_from_track",
    "WavesResult",
    "CSV_COLUMNS",
]

#: gravitational acceleration, m/s^2
G_M_S2 = 9.81

#: columns of waves.csv, in order
CSV_COLUMNS = ("drifter", "start", "end", "hs_m", "tp_s", "te_s", "tm01_s", "dir_deg", "dp_deg", "spread_deg",
               "a1", "b1", "a2", "b2", "fs_hz", "n_samples", "n_windows", "dof", "filled_fraction",
               "dir_method", "quality")


def wavenumber(f_hz, depth_m: float | None):
    """Wavenumber (rad/m) of linear waves: the root of ``omega^2 = g k tanh(k h)``.

    Eckart's (1952) approximation ``k0 = (omega^2/g) / sqrt(tanh(omega^2 h / g))``
    refined by Newton's method to machine precision; ``depth_m=None`` or
    ``inf``: deep water, ``k = omega^2 / g``.

    Parameters
    ----------
    f_hz : array_like
        Frequencies (Hz), > 0.
    depth_m : float or None
        Water depth (m).

    Returns
    -------
    ndarray
        k (rad/m).

    Examples
    --------
    A 10 s wave in 5 m of water (shallow-water limit ``omega / sqrt(g h)`` = 0.0897;
    ``g k tanh(k h)`` = 0.3948 = omega^2 at k = 0.0928) and in deep water:

    >>> round(float(wavenumber(0.1, 5.0)), 4), round(float(wavenumber(0.1, None)), 5)
    (0.0928, 0.04024)
    """
    f = np.asarray(f_hz, dtype=float)
    w2 = (2 * np.pi * f) ** 2
    if depth_m is None or not np.isfinite(depth_m):
        return w2 / G_M_S2
    h = float(depth_m)
    if not h > 0:
        raise ValueError(f"depth_m must be positive, got {depth_m!r}")
    with np.errstate(divide="ignore", invalid="ignore"):
        k = (w2 / G_M_S2) / np.sqrt(np.tanh(w2 * h / G_M_S2))
        for _ in range(50):
            th = np.tanh(k * h)
            F = G_M_S2 * k * th - w2
            dF = G_M_S2 * (th + k * h * (1 - th * th))
            step = F / dF
            k = k - step
            if np.all(np.abs(step) <= 1e-13 * np.abs(k)):
                break
    return np.where(f > 0, k, 0.0)


def elevation_transfer(f_hz, depth_m: float | None):
    """Factor turning horizontal velocity spectra into elevation spectra: ``tanh^2(k h) / omega^2`` (s^2).

    ``E(f) = (S_uu + S_vv) tanh^2(k h) / (2 pi f)^2``; deep water (``depth_m=None``):
    ``1 / omega^2``.

    >>> round(float(elevation_transfer(0.1, None)), 4)  # 1 / (2 pi 0.1)^2
    2.533
    >>> round(float(elevation_transfer(0.1, 5.0) / elevation_transfer(0.1, None)), 3)  # tanh^2(kh)
    0.188
    """
    f = np.asarray(f_hz, dtype=float)
    w2 = (2 * np.pi * f) ** 2
    if depth_m is None or not np.isfinite(depth_m):
        return 1.0 / w2
    k = wavenumber(f, depth_m)
    return np.tanh(k * float(depth_m)) ** 2 / w2


def _detrend_rows(x):
    n = x.shape[-1]
    t = np.arange(n) - (n - 1) / 2.0
    xm = x.mean(axis=-1, keepdims=True)
    slope = ((x - xm) * t).sum(axis=-1, keepdims=True) / (t * t).sum()
    return x - xm - slope * t


def burst_spectra(u, v, z=None, *, fs_hz: float, window_s: float = 256.0, overlap: float = 0.75,
                  merge: int = 3, z_is_velocity: bool = False) -> dict:
    """Auto- and cross-spectra of one burst of horizontal (and vertical) records.

    Parameters
    ----------
    u, v : array_like, shape (n,)
        East and north velocity (m/s), regularly sampled, finite.
    z : array_like, shape (n,), optional
        Elevation (m), e.g. GPS altitude; or, with ``z_is_velocity``, the upward
        velocity (m/s), turned into elevation per Fourier bin, ``Z = W / (i 2 pi f)``.
    fs_hz : float
        Sampling frequency (Hz).
    window_s : float
        Window length (s); the number of samples is made even.
    overlap : float
        Window overlap fraction, in [0, 1).
    merge : int
        Fourier bins averaged into one band (odd, as GPSwaves requires).
    z_is_velocity : bool
        ``z`` is the vertical velocity (up, m/s), not the elevation.

    Returns
    -------
    dict
        ``frequency_hz`` (band centres), ``bandwidth_hz``, ``suu``, ``svv``
        (m^2 s^-2 / Hz), ``cuv`` (co-spectrum), ``szz``, ``cuz``, ``cvz`` (or
        None), ``n_windows``, ``dof``.  ``sum((suu + svv) * bandwidth)`` is the
        variance of the detrended, tapered windows.

    Raises
    ------
    AnalysisError
        A record shorter than one window.

    Examples
    --------
    A 0.1 Hz east-west oscillation of amplitude 1 m/s: variance 0.5, in the band of
    Fourier bins 25-27 of a 256 s window (centre 26 / 256 s = 0.1016 Hz):

    >>> t = np.arange(1024) / 4.0
    >>> s = burst_spectra(np.cos(2 * np.pi * 0.1 * t), 0 * t, fs_hz=4.0)
    >>> i = int(np.argmax(s["suu"]))
    >>> round(float(s["frequency_hz"][i]), 3), round(float(np.sum(s["suu"]) * s["bandwidth_hz"]), 3)
    (0.102, 0.5)
    """
    if not (np.isfinite(fs_hz) and fs_hz > 0):
        raise ValueError(f"fs_hz must be positive, got {fs_hz!r}")
    if not 0 <= overlap < 1:
        raise ValueError(f"overlap must lie in [0, 1), got {overlap!r}")
    if int(merge) != merge or merge < 1 or merge % 2 == 0:
        raise ValueError(f"merge must be a positive odd integer, got {merge!r}")
    series = [np.asarray(a, dtype=float) for a in (u, v) + ((z,) if z is not None else ())]
    n = series[0].size
    if any(s.shape != (n,) for s in series):
        raise ValueError("u, v (and z) must be one-dimensional and of equal length")
    if not all(np.isfinite(s).all() for s in series):
        raise ValueError("burst_spectra: records must be finite (QC and fill them first)")
    N = int(round(fs_hz * window_s))
    N -= N % 2
    if N < 2 * merge + 2 or n < N:
        raise AnalysisError(
            f"a burst of {n / fs_hz:.0f} s is shorter than one {window_s:g} s window at {fs_hz:g} Hz"
        )
    step = max(int(round(N * (1 - overlap))), 1)
    nw = (n - N) // step + 1
    taper = np.sin(np.pi * np.arange(1, N + 1) / N)
    norm = fs_hz * np.sum(taper**2)
    X = []
    for s in series:
        w = np.lib.stride_tricks.sliding_window_view(s, N)[::step][:nw]
        X.append(np.fft.rfft(_detrend_rows(w) * taper, axis=-1)[:, 1 : N // 2])  # no mean, no Nyquist
    nb = (N // 2 - 1) // merge
    fk = np.arange(1, N // 2) * fs_hz / N
    if z is not None and z_is_velocity:  # numpy's FFT: d/dt <-> i 2 pi f, so Z = W / (i 2 pi f)
        X[2] = X[2] / (2j * np.pi * fk)

    def band(a):
        m = a.mean(axis=0)[: nb * merge]
        return m.reshape(nb, merge).mean(axis=1)

    def cross(a, b):
        return band(2.0 * (a * np.conj(b)).real / norm)

    out = {
        "frequency_hz": fk[: nb * merge].reshape(nb, merge).mean(axis=1),
        "bandwidth_hz": merge * fs_hz / N,
        "suu": cross(X[0], X[0]),
        "svv": cross(X[1], X[1]),
        "cuv": cross(X[0], X[1]),
        "szz": None,
        "cuz": None,
        "cvz": None,
        "n_windows": int(nw),
        "dof": float(2 * nw * merge),
        "window_s": N / fs_hz,
    }
    if z is not None:
        out["szz"] = cross(X[2], X[2])
        out["cuz"] = cross(X[0], X[2])
        out["cvz"] = cross(X[1], X[2])
    return out


def _from_deg(theta_rad):
    """Travel direction (rad, anticlockwise from east) -> coming-from, degrees clockwise from north."""
    return np.mod(270.0 - np.degrees(theta_rad), 360.0)


def wave_statistics(spec: dict, *, depth_m: float | None, f_min_hz: float = 0.05, f_max_hz: float = 0.5,
                    shore_normal_deg: float | None = None) -> dict:
    """Elevation spectrum, bulk wave statistics and directional moments of one burst.

    Parameters
    ----------
    spec : dict
        Output of :func:`burst_spectra`.
    depth_m : float or None
        Water depth (m) for the finite-depth transfer; None: deep water.
    f_min_hz, f_max_hz : float
        Band of the bulk statistics (Hz).
    shore_normal_deg : float, optional
        Onshore bearing (degrees clockwise from north), resolves the 180 degree
        ambiguity of a direction from ``a2, b2``.

    Returns
    -------
    dict
        Bulk ``hs_m``, ``tp_s``, ``te_s``, ``tm01_s``, ``dir_deg`` (from,
        clockwise from north), ``dp_deg`` (at the peak band), ``spread_deg``,
        ``a1``, ``b1``, ``a2``, ``b2`` (energy-weighted), ``dir_method``,
        ``peak_at_band_edge`` (the maximum of E is the band's lowest frequency); and per
        band ``energy_m2_hz``, ``a1_f`` ... ``b2_f``, ``dir_f_deg``,
        ``spread_f_deg``, ``in_band``.

    Examples
    --------
    >>> t = np.arange(2048) / 4.0
    >>> uo = 0.5 * np.cos(2 * np.pi * 0.1 * t)   # 0.5 m/s eastward orbital velocity
    >>> s = wave_statistics(burst_spectra(uo, 0 * t, fs_hz=4.0), depth_m=None, shore_normal_deg=90.0)
    >>> round(s["hs_m"], 2), round(s["tp_s"], 1), round(s["dir_deg"], 1)
    (2.22, 9.8, 270.0)

    (``a = 0.5 / omega = 0.796 m``, ``Hs = 2 sqrt(2) a = 2.25 m``; dividing by the
    band centre's ``omega^2`` (0.1016 Hz) instead of the wave's gives 1.6 % less.)
    """
    f = spec["frequency_hz"]
    df = spec["bandwidth_hz"]
    shh = spec["suu"] + spec["svv"]
    E = shh * elevation_transfer(f, depth_m)
    band = (f >= f_min_hz) & (f <= f_max_hz)
    if not band.any():
        raise AnalysisError(f"no spectral band between {f_min_hz:g} and {f_max_hz:g} Hz")
    with np.errstate(divide="ignore", invalid="ignore"):
        a2f = (spec["suu"] - spec["svv"]) / shh
        b2f = 2.0 * spec["cuv"] / shh
        if spec.get("szz") is not None:
            den = np.sqrt(shh * spec["szz"])
            a1f, b1f = spec["cuz"] / den, spec["cvz"] / den
        else:
            a1f = b1f = np.full(f.size, np.nan)
    Eb = np.where(band, E, 0.0)
    m0 = float(np.sum(Eb) * df)
    hs = 4.0 * np.sqrt(m0)
    ip = int(np.argmax(Eb))
    with np.errstate(divide="ignore", invalid="ignore"):
        te = float(np.sum(Eb / f) / np.sum(Eb)) if m0 > 0 else np.nan
        tm01 = float(np.sum(Eb) / np.sum(Eb * f)) if m0 > 0 else np.nan
    # energy-weighted moments over the band
    w = Eb / Eb.sum() if m0 > 0 else Eb
    A2, B2 = float(np.nansum(w * a2f)), float(np.nansum(w * b2f))
    have_z = spec.get("szz") is not None
    A1 = B1 = np.nan
    if have_z:
        A1, B1 = float(np.nansum(w * a1f)), float(np.nansum(w * b1f))
    theta2 = 0.5 * np.arctan2(B2, A2)
    theta2_f = 0.5 * np.arctan2(b2f, a2f)
    spread2 = np.sqrt(np.clip((1 - np.hypot(A2, B2)) / 2, 0, None))
    spread2_f = np.sqrt(np.clip((1 - np.hypot(a2f, b2f)) / 2, 0, None))
    if have_z:
        theta, theta_f = np.arctan2(B1, A1), np.arctan2(b1f, a1f)
        spread = np.sqrt(np.clip(2 * (1 - np.hypot(A1, B1)), 0, None))
        spread_f = np.sqrt(np.clip(2 * (1 - np.hypot(a1f, b1f)), 0, None))
        method = "a1b1"
    elif shore_normal_deg is not None:
        onshore = np.radians(90.0 - float(shore_normal_deg))  # travel direction of waves, math angle

        def resolve(th):
            return np.where(np.cos(th - onshore) >= 0, th, th + np.pi)

        theta, theta_f = float(resolve(theta2)), resolve(theta2_f)
        spread, spread_f = spread2, spread2_f
        method = "a2b2+shore_normal"
    else:
        theta, theta_f = np.nan, np.full(f.size, np.nan)
        spread, spread_f = spread2, spread2_f
        method = "a2b2_ambiguous"
    dir_f = _from_deg(theta_f)
    return {
        "hs_m": float(hs),
        "tp_s": float(1.0 / f[ip]) if m0 > 0 else np.nan,
        "te_s": te,
        "tm01_s": tm01,
        "dir_deg": float(_from_deg(theta)) if np.isfinite(theta) else np.nan,
        "dp_deg": float(dir_f[ip]) if np.isfinite(dir_f[ip]) else np.nan,
        "spread_deg": float(np.degrees(spread)),
        "a1": A1, "b1": B1, "a2": A2, "b2": B2,
        "dir_axis_deg": float(np.mod(_from_deg(theta2), 180.0)),
        "peak_at_band_edge": bool(m0 > 0 and ip == int(np.flatnonzero(band)[0])),
        "dir_method": method,
        "frequency_hz": f,
        "bandwidth_hz": df,
        "energy_m2_hz": E,
        "velocity_psd_m2_s2_hz": shh,
        "a1_f": a1f, "b1_f": b1f, "a2_f": a2f, "b2_f": b2f,
        "dir_f_deg": dir_f,
        "spread_f_deg": np.degrees(spread_f),
        "in_band": band,
    }


@dataclass
class WavesResult:
    """Per-burst wave statistics of a track: ``bursts`` (one row per burst, :data:`CSV_COLUMNS`),
    ``spectra`` (one dict per analysed burst) and ``report`` (parameters, counts).
    """

    bursts: pd.DataFrame
    spectra: list = field(default_factory=list)
    report: dict = field(default_factory=dict)


def _burst_velocity(g: pd.DataFrame, source: str, t_s: np.ndarray):
    """East/north velocity of one segment and a mask of the samples that are not measurements."""
    from driftproc.stages.velocity import centred_difference, doppler_east_north, doppler_qc

    interp = g["interpolated"].to_numpy(dtype=bool) if "interpolated" in g.columns else np.zeros(len(g), bool)
    if source == "positions":
        cols = ["easting_raw", "northing_raw"] if "easting_raw" in g.columns else ["easting", "northing"]
        uv = centred_difference(g[cols].to_numpy(dtype=float), t_s)[0]
        for j in range(2):
            ok = np.isfinite(uv[:, j])
            uv[:, j] = np.interp(t_s, t_s[ok], uv[ok, j])  # the two end samples
        return uv[:, 0], uv[:, 1], interp
    u, v = doppler_east_north(*(g[c].to_numpy(dtype=float) if c in g.columns else None
                                for c in ("sog", "cog", "vel_e", "vel_n")))
    u = np.where(interp, np.nan, u)
    v = np.where(interp, np.nan, v)
    q = doppler_qc(u, v)
    good = ~q["bad"]
    if good.sum() < 2:
        return None
    return np.interp(t_s, t_s[good], u[good]), np.interp(t_s, t_s[good], v[good]), q["bad"] | interp


def waves_from_track(
    df: pd.DataFrame,
    *,
    depth_m: float | None,
    deep_water: bool = False,
    source: str = "doppler",
    vertical: str = "none",
    burst_s: float = 512.0,
    window_s: float = 256.0,
    overlap: float = 0.75,
    merge: int = 3,
    f_min_hz: float = 0.05,
    f_max_hz: float = 0.5,
    max_filled_fraction: float = 0.05,
    shore_normal_deg: float | None = None,
) -> WavesResult:
    """Wave statistics of every burst of every drifter of a gridded track.

    Parameters
    ----------
    df : DataFrame
        Output of ``driftproc gaps`` (or surfing, filter, velocity): ``drifter``,
        ``time``, ``segment`` and the receiver's ``sog``/``cog`` or
        ``vel_e``/``vel_n`` (``source="doppler"``) or positions
        (``source="positions"``); ``alt`` for ``vertical="alt"``.
    depth_m : float or None
        Water depth (m); required unless ``deep_water``.
    deep_water : bool
        Use the deep-water transfer (``tanh(kh) = 1``), as GPSwaves does.
    source : {"doppler", "positions"}
        Velocity used.
    vertical : {"none", "alt", "vel_d"}
        Vertical for ``a1, b1``: the GPS altitude (elevation), or the receiver's
        down velocity ``vel_d`` (m/s, UBX NAV-PVT velD; upward velocity ``-vel_d``).
    burst_s, window_s, overlap, merge
        Burst length (s), spectral window (s), window overlap, bands merged.
    f_min_hz, f_max_hz : float
        Band of the bulk statistics (Hz).
    max_filled_fraction : float
        Above this fraction of filled or rejected samples a burst is ``gappy``.
    shore_normal_deg : float, optional
        Onshore bearing (degrees clockwise from north).

    Returns
    -------
    WavesResult

    Raises
    ------
    ValueError
        Depth missing or not positive, bad parameters.
    SchemaError
        No ``segment`` column; no velocity fields for ``source="doppler"``; no
        ``alt`` for ``vertical="alt"``.
    AnalysisError
        No drifter sampled fast enough for the band, or no burst as long as one window.
    """
    from driftproc.stages.gaps import segment_bounds, validate_track
    from driftproc.stages.velocity import doppler_fields

    if deep_water:
        depth = None
    else:
        if depth_m is None:
            raise ValueError("waves: the water depth is needed for the finite-depth transfer from velocity "
                             "to elevation; give --depth-m (or --deep-water where the water is deep)")
        if not (np.isfinite(depth_m) and depth_m > 0):
            raise ValueError(f"waves: depth_m must be a positive depth in m, got {depth_m!r}")
        depth = float(depth_m)
    if source not in ("doppler", "positions"):
        raise ValueError(f"source must be 'doppler' or 'positions', got {source!r}")
    if vertical not in ("none", "alt", "vel_d"):
        raise ValueError(f"vertical must be 'none', 'alt' or 'vel_d', got {vertical!r}")
    for name, val in (("burst_s", burst_s), ("window_s", window_s), ("f_max_hz", f_max_hz)):
        if not (np.isfinite(val) and val > 0):
            raise ValueError(f"{name} must be positive, got {val!r}")
    if not 0 <= f_min_hz < f_max_hz:
        raise ValueError(f"need 0 <= f_min_hz < f_max_hz, got {f_min_hz!r}, {f_max_hz!r}")
    if burst_s < window_s:
        raise ValueError(f"burst_s ({burst_s:g} s) must be at least one window ({window_s:g} s)")
    if "segment" not in df.columns:
        raise SchemaError("waves input has no 'segment' column; run `driftproc gaps` first (a regular grid)")
    if vertical != "none" and (vertical not in df.columns or not np.isfinite(df[vertical].to_numpy(float)).any()):
        what = "altitude (alt)" if vertical == "alt" else "vertical velocity (vel_d)"
        raise SchemaError(f"waves --vertical {vertical}: the file has no {what}; use --vertical none")
    seg = df["segment"].to_numpy(dtype=np.int64)
    _, t_ns = validate_track(df, use=seg >= 0, what="waves input")
    fields = doppler_fields(df.loc[seg >= 0])
    if not fields:
        raise AnalysisError("waves: the input holds no fixes in any segment")
    if source == "doppler":
        none = [d for d, r in fields.items() if not r["fields"]]
        if none:
            raise SchemaError(
                f"waves: drifter {none[0]} has no receiver velocity (no finite sog/cog or "
                "vel_e/vel_n); wave statistics need Doppler velocities (or --source positions)"
            )
    starts, stops = segment_bounds(df, what="waves input")
    names = df["drifter"].to_numpy()
    surf = df["surfing"].to_numpy(dtype=bool) if "surfing" in df.columns else np.zeros(len(df), bool)
    rows, spectra = [], []
    unused = 0
    rate_low = {}
    for a, b in zip(starts, stops):  # per segment, then per burst; spectra vectorised inside
        g = df.iloc[a:b]
        t = (t_ns[a:b] - t_ns[a]) / 1e9
        if b - a < 3:
            unused += b - a
            continue
        fs = 1.0 / float(np.median(np.diff(t)))
        drifter = str(names[a])
        if fs < 2 * f_max_hz * (1 - 1e-6):
            rate_low[drifter] = fs
            unused += b - a
            continue
        vel = _burst_velocity(g, source, t)
        if vel is None:
            unused += b - a
            continue
        u, v, filled = vel
        z = None
        if vertical != "none":
            zz = g[vertical].to_numpy(dtype=float) * (-1.0 if vertical == "vel_d" else 1.0)
            ok = np.isfinite(zz)
            if "interpolated" in g.columns:
                ok &= ~g["interpolated"].to_numpy(bool)
            if ok.sum() < 2:
                unused += b - a
                continue
            z = np.interp(t, t[ok], zz[ok])
        nb = int(round(burst_s * fs))
        nwin = int(round(window_s * fs))
        for s0 in range(0, b - a, nb):  # bursts of one segment
            s1 = min(s0 + nb, b - a)
            if s1 - s0 < nwin:
                unused += s1 - s0
                continue
            flags = []
            if s1 - s0 < nb:
                flags.append("short")
            ff = float(filled[s0:s1].mean())
            if ff > max_filled_fraction:
                flags.append("gappy")
            if surf[a + s0 : a + s1].any():
                flags.append("surfing")
            sp = burst_spectra(u[s0:s1], v[s0:s1], None if z is None else z[s0:s1], fs_hz=fs,
                               window_s=window_s, overlap=overlap, merge=merge,
                               z_is_velocity=vertical == "vel_d")
            st = wave_statistics(sp, depth_m=depth, f_min_hz=f_min_hz, f_max_hz=min(f_max_hz, fs / 2),
                                 shore_normal_deg=shore_normal_deg)
            if st["dir_method"] == "a2b2_ambiguous":
                flags.append("dir_ambiguous")
            if st["peak_at_band_edge"]:
                flags.append("no_peak")
            start = pd.Timestamp(t_ns[a + s0], tz="UTC")
            end = pd.Timestamp(t_ns[a + s1 - 1], tz="UTC")
            row = {
                "drifter": drifter, "start": start, "end": end,
                **{k: st[k] for k in ("hs_m", "tp_s", "te_s", "tm01_s", "dir_deg", "dp_deg", "spread_deg",
                                      "a1", "b1", "a2", "b2")},
                "fs_hz": fs, "n_samples": int(s1 - s0), "n_windows": sp["n_windows"], "dof": sp["dof"],
                "filled_fraction": ff, "dir_method": st["dir_method"],
                "quality": ";".join(flags) if flags else "ok",
            }
            rows.append(row)
            spectra.append({
                "drifter": drifter, "start": start.isoformat(), "end": end.isoformat(),
                **{k: st[k] for k in ("frequency_hz", "bandwidth_hz", "energy_m2_hz", "velocity_psd_m2_s2_hz",
                                      "a1_f", "b1_f", "a2_f", "b2_f", "dir_f_deg", "spread_f_deg",
                                      "in_band")},
            })
    if not rows:
        if rate_low:
            d, fs = next(iter(rate_low.items()))
            raise AnalysisError(
                f"waves: drifter {d} is sampled at {fs:.3g} Hz; resolving waves up to {f_max_hz:g} Hz needs "
                f"at least {2 * f_max_hz:g} Hz (lower --f-max-hz, or log faster)"
            )
        raise AnalysisError(
            f"waves: no continuous stretch of at least one {window_s:g} s window in the input")
    for d, fs in rate_low.items():  # drifters that cannot resolve the band: one flagged row each
        rows.append({"drifter": d, "start": pd.NaT, "end": pd.NaT, "fs_hz": fs, "quality": "rate"})
    bursts = pd.DataFrame(rows).reindex(columns=list(CSV_COLUMNS))
    report = {
        "source": source, "vertical": vertical, "depth_m": depth, "deep_water": bool(deep_water),
        "burst_s": float(burst_s), "window_s": float(window_s), "overlap": float(overlap),
        "merge": int(merge), "f_min_hz": float(f_min_hz), "f_max_hz": float(f_max_hz),
        "max_filled_fraction": float(max_filled_fraction),
        "shore_normal_deg": shore_normal_deg, "n_bursts": len(spectra), "samples_unused": int(unused),
        "velocity_fields": fields, "rate_too_low": rate_low,
    }
    return WavesResult(bursts=bursts, spectra=spectra, report=report)
