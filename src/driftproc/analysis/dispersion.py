r"""Single-particle and pair dispersion of drifters, with a GPS-noise floor (``driftproc dispersion``).

Absolute (single-particle) dispersion
-------------------------------------
For drifter ``i`` released (first fix) at ``t_i``, the displacement per component
``X_i(tau) = x_i(t_i + tau) - x_i(t_i)``; about the ensemble mean
``M(tau) = <X_i(tau)>`` over the ``n(tau)`` drifters present at that lag::

    D^2(tau) = sum_i (X_i - M)^2 / (n - 1)                         (m^2)
    K(tau)   = 1/2 dD^2/dtau                                       (m^2/s, centred differences)

(Taylor 1921; LaCasce 2008, Prog. Oceanogr. 77:1; Spydell et al. 2007, JPO 37:2920).
The Lagrangian velocity autocovariance of the anomalies ``u'_i = u_i - <u>(tau)``
is averaged over drifters and start times (FFT of each zero-filled record, divided by
the count of pairs of finite samples at each lag), ``R(s) = C(s)/C(0)``, and::

    T_L = integral_0^{s_max} R(s) ds,    s_max = 5 s_e   (s_e: first lag with R <= 1/e)

``t_l_method="efold"`` (default).  The usual alternative, integrating to the first
zero crossing of ``R`` (``t_l_method="zero"``), stops on the noise of the tail: it
keeps the positive excursions before the crossing and never the negative ones: on
Ornstein-Uhlenbeck velocities (T_L = 60 s, 40 drifters x 1 h, 12 seeds) it gave
T_L 7 % high on average and its 95 % interval held the truth 9 times in 12, against
+1.7 % and 11 in 12 for the fixed window.  That window has no stopping rule and loses only
``e^{-5}`` (0.7 %) of an exponential ``R``, while it still includes a negative lobe
(e.g. of a rip circulation) that lies within it.
The asymptotic diffusivity ``K`` is the least-squares slope of ``D^2/2`` over
``[3 T_L, tau_b]``, where ``tau_b`` is the largest lag still holding
``min_fraction`` (0.8) of the drifters; for an Ornstein-Uhlenbeck velocity
(``D^2 = 2 sigma^2 T_L (tau - T_L (1 - e^{-tau/T_L}))``) the slope there is
``sigma^2 T_L`` to within ``e^{-3}``.  ``K_taylor = C(0) T_L`` is reported as a check.
Confidence intervals: percentile bootstrap over drifters (resampled with
replacement, ``n_boot`` times; the anomalies keep the full-ensemble mean and the
fit window is that of the full ensemble).

Relative (pair) dispersion
--------------------------
For every pair of drifters from the first time both have a fix, separation
``r(tau)``; pairs are grouped by initial separation ``|r(0)|`` in classes; per
class ``D^2_rel(tau) = <|r(tau)|^2>`` (m^2, both components) and
``K_rel(tau) = 1/4 dD^2_rel/dtau`` (the per-component relative diffusivity,
LaCasce 2008).  The finite-scale Lyapunov exponent (Aurell et al. 1997;
LaCasce 2008)::

    lambda(delta) = ln(alpha) / <T(alpha delta) - T(delta)>          (1/s)

with ``T(delta)`` the first time a pair's separation reaches ``delta``,
``delta_n = delta_0 alpha^n``, over pairs that start below ``delta``.

GPS noise floor
---------------
Position noise ``e`` (independent of the motion and between receivers, zero
mean) with one-sided spectrum ``S(f)`` (the ``noise`` report's
``spectra.error_psd_*``) passes the zero-phase Butterworth (amplitude gain
``G(f) = 1/(1 + (f/f_c)^{2N})``) and the centred difference
(``|D(f)| = sin(2 pi f dt)/dt``).  Rotated into the analysis frame
(``S_x = s^2 S_E + c^2 S_N`` for onshore bearing with ``(s, c) = (sin b, cos b)``,
``S_y = c^2 S_E + s^2 S_N``), its filtered autocovariance and the
autocovariance of the velocity noise are::

    C_e(tau) = int S G^2 cos(2 pi f tau) df + R_lf e^{-tau / tau_lf}
    C_v(s)   = int S G^2 D^2 cos(2 pi f s) df

where ``R_lf = max(0, std^2 - int S df)`` is the variance below the Welch
spectrum's first frequency (it is not resolved; modelled as decaying over
``tau_lf = T_seg / (2 pi)``).  Then, per component,

* displacement: ``X_meas = X + e(t_i + tau) - e(t_i)``, so
  ``E[D^2_meas] = D^2 + 2 (C_e(0) - C_e(tau))`` (-> ``2 sigma_e^2`` at large lags),
* velocity: ``C_meas(s) = C(s) + C_v(s)``, so the noise inflates ``C(0)`` by the
  velocity-error variance and shortens ``R`` and ``T_L``,
* separation (two receivers): ``E[|r_meas|^2] = |r|^2 + 2 (C_ex(0) + C_ey(0))``.

With a noise report these terms are subtracted (``D2_raw_m2`` keeps the measured
curve); lags where the noise term is at least half the measured value, and FSLE
scales ``delta`` below twice the rms noise separation ``sqrt(2 (C_ex(0) + C_ey(0)))``,
are flagged ``noise_dominated``.  Nearby receivers share part of their error,
so the separation term is an upper bound (Geiman et al. 2011, JGR 116 C04006;
Haza et al. 2014, JTECH 31).
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pandas as pd

from driftproc.analysis.grid import TrackArrays, track_arrays

__all__ = ["DispersionResult", "NoiseFloor", "dispersion_from_velocity", "noise_floor_from_report",
           "DEFAULT_SEPARATION_CLASSES_M"]

log = logging.getLogger(__name__)

#: default initial-separation class edges (m)
DEFAULT_SEPARATION_CLASSES_M = (0.0, 5.0, 10.0, 20.0, 50.0, 100.0, 200.0)
#: at most this many points per curve in the result (log-then-linear thinning)
MAX_CURVE_POINTS = 800


@dataclass
class NoiseFloor:
    """GPS-noise autocovariances in one analysis frame (from a ``noise`` report).

    ``cov_pos(tau)`` (m^2) and ``cov_vel(s)`` (m^2/s^2) per component, evaluated on
    lags ``k * dt_s``; ``var_pos`` filtered position-noise variance per component.
    """

    components: tuple[str, str]
    dt_s: float
    cov_pos: dict[str, np.ndarray]
    cov_vel: dict[str, np.ndarray]
    var_pos: dict[str, float]
    info: dict

    def d2_term(self, comp: str, n: int) -> np.ndarray:
        """``2 (C_e(0) - C_e(tau))`` for ``tau = 0 .. (n-1) dt`` (m^2)."""
        c = self.cov_pos[comp]
        return 2.0 * (c[0] - _extend(c, n))

    def vel_term(self, comp: str, n: int) -> np.ndarray:
        """``C_v(s)`` for ``s = 0 .. (n-1) dt`` (m^2/s^2)."""
        return _extend(self.cov_vel[comp], n)

    @property
    def pair_term_m2(self) -> float:
        """``2 (C_ex(0) + C_ey(0))``: noise in the mean square separation of two receivers (m^2)."""
        return 2.0 * sum(self.var_pos.values())


def _extend(c: np.ndarray, n: int) -> np.ndarray:
    if c.size >= n:
        return c[:n]
    return np.concatenate([c, np.full(n - c.size, c[-1] if c.size else 0.0)])


def noise_floor_from_report(report: dict, *, components=("easting", "northing"), shore_normal_deg=None,
                            cutoff_hz: float | None = None, order: int = 5, dt_s: float = 1.0,
                            n_lags: int = 4096) -> NoiseFloor:
    """Filtered GPS-noise autocovariances of positions and velocities from a ``noise`` report.

    Parameters
    ----------
    report : dict
        ``noise.json`` of ``driftproc noise`` (needs ``spectra.frequency_hz``,
        ``spectra.error_psd_easting_m2_hz``, ``..._northing_m2_hz``, ``std_easting_m``,
        ``std_northing_m``; ``welch.segment_s`` optional).
    components : tuple
        ``("easting", "northing")`` or ``("cross_shore", "longshore")``.
    shore_normal_deg : float, optional
        Onshore bearing (degrees from north) for the local frame.
    cutoff_hz, order : float, int
        Low-pass the positions went through (None: unfiltered).
    dt_s : float
        Sampling interval of the drifter data (s).
    n_lags : int
        Lags computed (beyond, the last value is held).

    Returns
    -------
    NoiseFloor

    Raises
    ------
    ValueError
        The report lacks the spectra or standard deviations.

    Examples
    --------
    White noise of std 1 m in a 1 Hz record, unfiltered: the velocity-noise variance of
    centred differences is ``2 sigma^2 / (4 dt^2)`` = 0.5 m^2/s^2:

    >>> f = np.linspace(0, 0.5, 2049)
    >>> rep = {"spectra": {"frequency_hz": f, "error_psd_easting_m2_hz": np.full(f.size, 2.0),
    ...        "error_psd_northing_m2_hz": np.full(f.size, 2.0)}, "std_easting_m": 1.0, "std_northing_m": 1.0}
    >>> nf = noise_floor_from_report(rep, cutoff_hz=None)
    >>> round(float(nf.cov_vel["easting"][0]), 3), round(float(nf.var_pos["easting"]), 3)
    (0.5, 1.0)
    """
    try:
        sp = report["spectra"]
        f = np.asarray(sp["frequency_hz"], dtype=float)
        S = {ax: np.asarray(sp[f"error_psd_{ax}_m2_hz"], dtype=float) for ax in ("easting", "northing")}
        std = {ax: float(report[f"std_{ax}_m"]) for ax in ("easting", "northing")}
    except (KeyError, TypeError, ValueError) as e:
        raise ValueError(f"noise report lacks the error spectra or standard deviations ({e}); "
                         "give the noise.json written by `driftproc noise`") from None
    if f.size < 3 or any(s.shape != f.shape for s in S.values()):
        raise ValueError("noise report: the error spectra do not match their frequency axis")
    S = {ax: np.where(np.isfinite(s) & (s > 0), s, 0.0) for ax, s in S.items()}
    if cutoff_hz is not None:
        G2 = (1.0 / (1.0 + (f / float(cutoff_hz)) ** (2 * int(order)))) ** 2
    else:
        G2 = np.ones_like(f)
    D2 = (np.sin(2 * np.pi * f * dt_s) / dt_s) ** 2
    seg_s = float((report.get("welch") or {}).get("segment_s") or 1.0 / max(f[1] - f[0], 1e-12))
    dof = float((report.get("welch") or {}).get("dof") or 0.0)
    tau_lf = seg_s / (2 * np.pi)
    lags = np.arange(int(n_lags)) * dt_s
    # rotation of the two axes' spectra into the analysis frame (independent axes)
    if components[0] == "cross_shore":
        if shore_normal_deg is None:
            raise ValueError("a local-frame noise floor needs the shore-normal bearing")
        b = np.deg2rad(float(shore_normal_deg))
        s2, c2 = np.sin(b) ** 2, np.cos(b) ** 2
        mix = {components[0]: (s2, c2), components[1]: (c2, s2)}
    else:
        mix = {components[0]: (1.0, 0.0), components[1]: (0.0, 1.0)}
    w = np.gradient(f)  # trapezoid-like weights on the (regular) frequency grid of the report
    # cosine transforms on a fine frequency grid (the report's S linearly interpolated): transforming on
    # the Welch grid itself (df = 1 / T_seg) would make the covariances periodic in T_seg
    M = max(4 * int(n_lags), 1 << 16)
    ff = np.arange(M // 2 + 1) / (M * dt_s)
    G2f = np.interp(ff, f, G2)
    D2f = (np.sin(2 * np.pi * ff * dt_s) / dt_s) ** 2

    def _cov(spec_fine):
        # C(k dt) = int_0^{f_N} S cos(2 pi f k dt) df (trapezoid) = irfft(S)[k] / (2 dt)
        return np.fft.irfft(spec_fine, M)[: int(n_lags)] / (2.0 * dt_s)

    cov_pos, cov_vel, var_pos = {}, {}, {}
    info: dict[str, Any] = {"cutoff_hz": cutoff_hz, "order": order if cutoff_hz is not None else None,
                            "dt_s": dt_s, "low_frequency_tau_s": tau_lf}
    for comp, (a, bb) in mix.items():
        Sc = a * S["easting"] + bb * S["northing"]
        var_tot = a * std["easting"] ** 2 + bb * std["northing"] ** 2
        resolved = float(np.sum(Sc * w))
        r_lf = max(0.0, var_tot - resolved)
        Sf = np.interp(ff, f, Sc, right=0.0)
        cov_pos[comp] = _cov(Sf * G2f) + r_lf * np.exp(-lags / tau_lf)
        cov_vel[comp] = _cov(Sf * G2f * D2f)
        var_pos[comp] = float(cov_pos[comp][0])
        # relative standard error of the band integrals from the Welch degrees of freedom per frequency:
        # a weighted sum of chi2(dof) estimates has dof_eff = dof (sum a)^2 / sum a^2
        rel = {}
        for key, a_k in (("velocity", Sc * G2 * D2 * w), ("position", Sc * G2 * w)):
            if dof and np.sum(a_k**2) > 0:
                rel[key] = float(np.sqrt(2.0 / (dof * np.sum(a_k) ** 2 / np.sum(a_k**2))))
            else:
                rel[key] = 0.0
        info[comp] = {"position_noise_std_m": float(np.sqrt(var_pos[comp])),
                      "velocity_noise_variance_rel_se": rel["velocity"],
                      "position_noise_variance_rel_se": rel["position"],
                      "velocity_noise_std_m_s": float(np.sqrt(max(cov_vel[comp][0], 0.0))),
                      "unresolved_low_frequency_variance_m2": r_lf}
    info["pair_separation_noise_rms_m"] = float(np.sqrt(2.0 * sum(var_pos.values())))
    return NoiseFloor(components=tuple(components), dt_s=dt_s, cov_pos=cov_pos, cov_vel=cov_vel,
                      var_pos=var_pos, info=info)


@dataclass
class DispersionResult:
    """Result of :func:`dispersion_from_velocity` (``to_dict()`` is ``dispersion.json``)."""

    frame: str
    components: tuple[str, str]
    absolute: dict
    relative: dict
    summary: dict
    parameters: dict
    noise: dict | None = None
    warnings: list = field(default_factory=list)

    def to_dict(self) -> dict:
        return {"frame": self.frame, "components": list(self.components), **self.summary,
                "noise": self.noise, "absolute": self.absolute, "relative": self.relative,
                "parameters": self.parameters, "warnings": self.warnings}


def _thin(n: int) -> np.ndarray:
    """Indices 0..n-1 thinned to at most MAX_CURVE_POINTS (every lag first, then evenly)."""
    if n <= MAX_CURVE_POINTS:
        return np.arange(n)
    head = np.arange(MAX_CURVE_POINTS // 4)
    tail = np.unique(np.linspace(head[-1] + 1, n - 1, MAX_CURVE_POINTS - head.size).round().astype(np.int64))
    return np.concatenate([head, tail])


def _lag_arrays(tr: TrackArrays, vals: list[np.ndarray], ok: np.ndarray):
    """Per-drifter arrays by lag since each drifter's first position: (n_drifters, n_lags) with NaN."""
    k = np.rint(tr.t / tr.dt_s).astype(np.int64)
    first = np.full(len(tr.names), np.iinfo(np.int64).max)
    np.minimum.at(first, tr.code[tr.pos_ok], k[tr.pos_ok])
    present = first < np.iinfo(np.int64).max
    lag = k - np.where(present, first, 0)[tr.code]
    use = ok & present[tr.code] & (lag >= 0)
    L = int(lag[use].max()) + 1 if use.any() else 0
    out = []
    for v in vals:
        a = np.full((len(tr.names), L), np.nan)
        a[tr.code[use], lag[use]] = v[use]
        out.append(a)
    return out, present


def _d2_from_sums(s0, s1, s2):
    with np.errstate(invalid="ignore", divide="ignore"):
        d2 = (s2 - s1 * s1 / s0) / (s0 - 1.0)
    return np.where(s0 >= 2, d2, np.nan)


def _autocov(a: np.ndarray, L: int):
    """Per-row lagged-product sums and pair counts (FFT, zero-filled NaN), lags 0..L-1."""
    m = np.isfinite(a)
    z = np.where(m, a, 0.0)
    nfft = 1 << int(np.ceil(np.log2(max(2 * a.shape[1], 2))))
    F = np.fft.rfft(z, nfft, axis=1)
    Fm = np.fft.rfft(m.astype(float), nfft, axis=1)
    c = np.fft.irfft(F * np.conj(F), nfft, axis=1)[:, :L]
    n = np.rint(np.fft.irfft(Fm * np.conj(Fm), nfft, axis=1)[:, :L])
    return c, n


def _t_l(R: np.ndarray, dt: float, method: str = "efold"):
    """Integral time scale along the last axis (see the module docstring); NaN where undefined.

    ``method="efold"``: integral of R over ``[0, 5 s_e]`` (``s_e`` first lag with R <= 1/e);
    ``"zero"``: integral up to the first zero crossing.
    """
    R = np.atleast_2d(R)
    if method == "efold":
        below = ~(R > np.exp(-1.0))
        below[:, 0] = False
        has = below.any(axis=1)
        se = np.where(has, below.argmax(axis=1), 0)
        smax = 5 * se
        ok = has & (smax < R.shape[1]) & np.isfinite(R[:, 0])
        idx = np.arange(R.shape[1])[None, :]
        Rz = np.where((idx <= smax[:, None]) & np.isfinite(R), R, 0.0)
        rows = np.arange(R.shape[0])
        integ = dt * (Rz.sum(axis=1) - 0.5 * Rz[:, 0] - 0.5 * Rz[rows, np.minimum(smax, R.shape[1] - 1)])
        return np.where(ok, integ, np.nan), np.where(ok, smax * dt, np.nan)
    neg = ~(R > 0)  # NaN counts as a crossing (no data)
    neg[:, 0] = False
    has = neg.any(axis=1)
    z = np.where(has, neg.argmax(axis=1), R.shape[1])
    Rz = np.where(np.arange(R.shape[1])[None, :] < z[:, None], R, 0.0)
    Rz = np.nan_to_num(Rz)
    integ = dt * (Rz.sum(axis=1) - 0.5 * Rz[:, 0])
    # the crossing itself: linear interpolation between the last positive and the first non-positive value
    idx = np.clip(z, 1, R.shape[1] - 1)
    r_last = R[np.arange(R.shape[0]), idx - 1]
    r_next = np.nan_to_num(R[np.arange(R.shape[0]), idx])
    with np.errstate(invalid="ignore", divide="ignore"):
        frac = np.where(r_last - r_next > 0, r_last / (r_last - r_next), 0.0)
    integ = integ - 0.5 * dt * r_last + 0.5 * dt * r_last * frac
    return np.where(has, integ, np.nan), np.where(has, z * dt, np.nan)


def _slope(d2: np.ndarray, x: np.ndarray):
    """Least-squares slope of rows of d2 against x (NaN-aware)."""
    d2 = np.atleast_2d(d2)
    m = np.isfinite(d2)
    n = m.sum(axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        xm = np.where(m, x, 0.0).sum(axis=1) / n
        ym = np.where(m, d2, 0.0).sum(axis=1) / n
        dx = np.where(m, x[None, :] - xm[:, None], 0.0)
        dy = np.where(m, d2 - ym[:, None], 0.0)
        s = (dx * dy).sum(axis=1) / (dx * dx).sum(axis=1)
    return np.where(n >= 3, s, np.nan)


def _warn(warnings, code, message):
    warnings.append({"code": code, "message": message})
    log.warning("%s", message)


def _absolute(tr, noise, *, n_boot, confidence, min_drifters, min_fraction, rng, warnings, t_l_method):
    (P1, P2), present = _lag_arrays(tr, [tr.X, tr.Y], tr.pos_ok)
    # velocities only where usable (not surfing, finite)
    (Uo1, Uo2), _ = _lag_arrays(tr, [tr.U, tr.V], tr.ok)
    nd_total = int(present.sum())
    res: dict[str, Any] = {}
    L = P1.shape[1]
    dt = tr.dt_s
    lags = np.arange(L) * dt
    alpha = (1.0 - confidence) / 2.0
    if nd_total > 0:
        keep = np.flatnonzero(present)
        Wb = np.stack([np.bincount(rng.integers(0, keep.size, keep.size), minlength=keep.size)
                       for _ in range(n_boot)]).astype(float)
    for comp, P, Uv in ((tr.components[0], P1, Uo1), (tr.components[1], P2, Uo2)):
        entry: dict[str, Any] = {"K": float("nan"), "K_ci": [float("nan"), float("nan")],
                                 "T_L": float("nan"), "T_L_ci": [float("nan"), float("nan")], "reason": None}
        if nd_total < min_drifters:
            entry["reason"] = f"too few drifters: {nd_total} < {min_drifters}"
            _warn(warnings, "absolute_" + comp, f"dispersion ({comp}): {entry['reason']}; K and T_L are NaN")
            res[comp] = entry
            continue
        P = P[present]
        Uv = Uv[present]
        X = P - P[:, :1]
        fin = np.isfinite(X)
        n_lag = fin.sum(axis=0)
        Xf = np.where(fin, X, 0.0)
        d2 = _d2_from_sums(n_lag.astype(float), Xf.sum(axis=0), (Xf * Xf).sum(axis=0))
        d2[n_lag < min_drifters] = np.nan
        # velocity anomalies about the ensemble mean at each lag
        fu = np.isfinite(Uv)
        with np.errstate(invalid="ignore"):
            umean = np.where(fu, Uv, 0.0).sum(axis=0) / fu.sum(axis=0)
        Ua = Uv - umean[None, :]
        c_i, n_i = _autocov(Ua, L)
        with np.errstate(invalid="ignore", divide="ignore"):
            C = c_i.sum(axis=0) / n_i.sum(axis=0)
        d2_raw = d2.copy()
        nd_flag = np.zeros(L, bool)
        if noise is not None:
            term = noise.d2_term(comp, L)
            d2 = d2_raw - term
            with np.errstate(invalid="ignore"):
                nd_flag = term >= 0.5 * d2_raw
            cv = noise.vel_term(comp, L)
        else:
            cv = np.zeros(L)
        Cc = C - cv
        with np.errstate(invalid="ignore", divide="ignore"):
            R = Cc / Cc[0] if Cc[0] > 0 else np.full(L, np.nan)
        TL, s0 = _t_l(R, dt, t_l_method)
        TL, s0 = float(TL[0]), float(s0[0])
        Kl = 0.5 * np.gradient(d2, dt) if L >= 2 else np.full(L, np.nan)
        # fit window
        ok_n = n_lag >= max(min_drifters, int(np.ceil(min_fraction * nd_total)))
        b = int(np.flatnonzero(ok_n).max()) if ok_n.any() else 0
        K = float("nan")
        fit = [float("nan"), float("nan")]
        if np.isfinite(TL) and TL <= 0:
            entry["reason"] = (f"the integral of the velocity autocorrelation over {s0:.0f} s is not positive "
                               "(trapped or oscillating motion, e.g. a closed rip circulation); no T_L")
            TL = float("nan")
        if not Cc[0] > 0:
            entry["reason"] = ("the GPS-noise floor is at or above the measured velocity variance "
                               f"({C[0]:.3g} m^2/s^2); no T_L")
        elif not np.isfinite(TL):
            entry["reason"] = ("the velocity autocorrelation does not decay below 1/e (or its 5 e-folding window "
                               "is longer than the records); no T_L")
        else:
            a = int(np.ceil(3.0 * TL / dt))
            if b - a < 10:
                entry["reason"] = (f"records too short for the asymptotic K: the fit needs lags from 3 T_L = "
                                   f"{3 * TL:.0f} s, but only {b * dt:.0f} s hold {min_fraction:.0%} of the drifters")
            else:
                # at most 500 evenly spaced lags of the window: neighbouring lags of D^2 are almost
                # perfectly correlated, so the slope is the same and the bootstrap 20 x cheaper
                fit_idx = np.unique(np.linspace(a, b, min(b - a + 1, 500)).round().astype(np.int64))
                K = float(0.5 * _slope(d2[fit_idx], lags[fit_idx])[0])
                fit = [a * dt, b * dt]
        # bootstrap over drifters (D^2 only at the fit lags)
        W = Wb
        if not np.isfinite(K):
            fit_idx = np.zeros(0, np.int64)
        Xk = Xf[:, fit_idx]
        s0b = W @ fin[:, fit_idx].astype(float)
        s1b = W @ Xk
        s2b = W @ (Xk * Xk)
        # the noise floor is itself an estimate: each resample draws its own (relative SE from the
        # report's Welch degrees of freedom), so the intervals carry the floor's uncertainty too
        if noise is not None:
            ci_info = noise.info[comp]
            fd = 1.0 + ci_info["position_noise_variance_rel_se"] * rng.standard_normal(W.shape[0])
            fv = 1.0 + ci_info["velocity_noise_variance_rel_se"] * rng.standard_normal(W.shape[0])
            d2b = _d2_from_sums(s0b, s1b, s2b) - fd[:, None] * noise.d2_term(comp, L)[fit_idx][None, :]
        else:
            fv = np.zeros(W.shape[0])
            d2b = _d2_from_sums(s0b, s1b, s2b)
        # the resamples' autocorrelations are needed only out to about twice the full ensemble's window
        Lac = L if not np.isfinite(s0) else min(L, 2 * int(s0 / dt) + 2)
        with np.errstate(invalid="ignore", divide="ignore"):
            Cb = (W @ c_i[:, :Lac]) / (W @ n_i[:, :Lac]) - fv[:, None] * cv[None, :Lac]
            Rb = np.where(Cb[:, :1] > 0, Cb / Cb[:, :1], np.nan)
        TLb, _ = _t_l(Rb, dt, t_l_method)
        ci = lambda x: [float(np.nanquantile(x, alpha)), float(np.nanquantile(x, 1 - alpha))] \
            if np.isfinite(x).sum() >= 10 else [float("nan"), float("nan")]  # noqa: E731
        if np.isfinite(TL):
            entry["T_L"] = TL
            entry["T_L_ci"] = ci(TLb)
        if np.isfinite(K):
            Kb = 0.5 * _slope(d2b, lags[fit_idx])
            entry["K"] = K
            entry["K_ci"] = ci(Kb)
        th = _thin(L)
        lim = int(np.flatnonzero(n_lag >= min_drifters).max()) + 1 if (n_lag >= min_drifters).any() else 0
        th = th[th < lim]
        ac_lim = min(L, lim, int(np.ceil(5 * (s0 if np.isfinite(s0) else 300.0) / dt)) + 1)
        tha = _thin(ac_lim)
        entry.update({
            "sigma2_m2_s2": float(Cc[0]),
            "K_taylor": float(Cc[0] * TL) if np.isfinite(TL) else float("nan"),
            "fit_window_s": fit,
            "t_l_window_s": s0,
            "n_drifters": nd_total,
            "lag_s": lags[th],
            "D2_m2": d2[th],
            "K_of_lag": Kl[th],
            "n_drifters_of_lag": n_lag[th],
            "autocorr_lag_s": lags[tha],
            "autocorr": R[tha],
        })
        if noise is not None:
            entry["D2_raw_m2"] = d2_raw[th]
            with np.errstate(invalid="ignore", divide="ignore"):
                entry["autocorr_raw"] = (C / C[0])[tha]
            entry["noise_dominated"] = nd_flag[th]
            fl = np.flatnonzero(nd_flag[:lim])
            entry["noise_dominated_below_s"] = float((fl.max() + 1) * dt) if fl.size else 0.0
        if entry["reason"]:
            _warn(warnings, "absolute_" + comp, f"dispersion ({comp}): {entry['reason']}; K is NaN")
        res[comp] = entry
    return res


def _relative(tr, noise, *, classes_m, alpha_fsle, delta0_m, min_pairs, chunk, warnings):
    k = np.rint(tr.t / tr.dt_s).astype(np.int64)
    nd = len(tr.names)
    use = tr.pos_ok
    T = int(k[use].max()) + 1 if use.any() else 0
    Ax = np.full((nd, T), np.nan)  # one contiguous array per component (fast pair differences)
    Ay = np.full((nd, T), np.nan)
    Ax[tr.code[use], k[use]] = tr.X[use]
    Ay[tr.code[use], k[use]] = tr.Y[use]
    ii_all, jj_all = np.triu_indices(nd, 1)
    chunk = max(1, min(int(chunk), 4_000_000 // max(T, 1)))
    edges = np.asarray(classes_m, dtype=float)
    ncls = edges.size - 1
    labels = [f"{edges[c]:g}-{edges[c + 1]:g}_m" for c in range(ncls)]
    # FSLE scales: delta0 alpha^n up to the diameter of the cloud (an upper bound of any separation)
    if use.any():
        diam = float(np.hypot(np.ptp(tr.X[use]), np.ptp(tr.Y[use])))
    else:
        diam = 0.0
    if diam <= delta0_m * alpha_fsle:
        deltas = np.array([delta0_m, delta0_m * alpha_fsle])
    else:
        deltas = delta0_m * alpha_fsle ** np.arange(int(np.floor(np.log(diam / delta0_m) / np.log(alpha_fsle))) + 2)
    nD = deltas.size
    S0 = np.zeros((ncls, T))
    S1 = np.zeros((ncls, T))
    npairs = np.zeros(ncls, np.int64)
    sumdt = np.zeros((ncls + 1, nD - 1))
    cntdt = np.zeros((ncls + 1, nD - 1))
    for c0 in range(0, ii_all.size, chunk):  # chunks of pairs; vectorised over pairs and lags inside
        ii, jj = ii_all[c0:c0 + chunk], jj_all[c0:c0 + chunk]
        dx = Ax[ii] - Ax[jj]  # (p, T)
        dy = Ay[ii] - Ay[jj]
        sq = dx * dx + dy * dy
        fin = np.isfinite(sq)
        has = fin.any(axis=1)
        if not has.any():
            continue
        sq, fin = sq[has], fin[has]
        o = fin.argmax(axis=1)  # first common time of the pair
        if (o == o[0]).all():  # pairs that start together: one slice, no gather
            sep2 = np.full_like(sq, np.nan)
            sep2[:, : T - o[0]] = sq[:, o[0]:]
        else:  # shift each pair to its own origin
            lagidx = o[:, None] + np.arange(T)[None, :]
            valid = lagidx < T
            sep2 = np.take_along_axis(sq, np.minimum(lagidx, T - 1), axis=1)
            sep2[~valid] = np.nan
        r0 = np.sqrt(sep2[:, 0])
        cls = np.searchsorted(edges, r0, side="right") - 1
        inc = (cls >= 0) & (cls < ncls)
        onehot = np.zeros((sep2.shape[0], ncls))
        onehot[np.flatnonzero(inc), cls[inc]] = 1.0
        f2 = np.isfinite(sep2)
        z = np.where(f2, sep2, 0.0)  # zero-filled: sums, and a running maximum no scale reaches
        S0 += onehot.T @ f2.astype(float)
        S1 += onehot.T @ z
        npairs += onehot.sum(axis=0).astype(np.int64)
        # FSLE: first-passage times of the running maximum of |r|^2 through each delta^2: one searchsorted
        # over all rows, each row offset by its index times a bound larger than any value
        run = np.maximum.accumulate(z, axis=1)
        L = run.shape[1]
        d2s = deltas**2
        big = float(max(run.max(), d2s[-1])) + 1.0
        rows_off = np.arange(run.shape[0])[:, None] * big
        pos = np.searchsorted((run + rows_off).ravel(), (d2s[None, :] + rows_off).ravel(), side="left")
        cnt = pos.reshape(run.shape[0], nD) - np.arange(run.shape[0])[:, None] * L
        tfirst = np.where(cnt < L, cnt, -1).astype(float)
        start_ok = r0[:, None] < deltas[None, :-1]
        okp = start_ok & (tfirst[:, :-1] >= 0) & (tfirst[:, 1:] >= 0)
        d = np.where(okp, (tfirst[:, 1:] - tfirst[:, :-1]) * tr.dt_s, 0.0)
        rows = np.where(inc, cls, ncls)
        np.add.at(sumdt, rows, d)
        np.add.at(cntdt, rows, okp.astype(float))
    dt = tr.dt_s
    res: dict[str, Any] = {}
    n_pairs_total = int(npairs.sum())
    tot_sum = sumdt.sum(axis=0)
    tot_cnt = cntdt.sum(axis=0)
    pair_term = noise.pair_term_m2 if noise is not None else 0.0
    noise_rms = float(np.sqrt(pair_term)) if noise is not None else None

    def _fsle(s, c):
        with np.errstate(invalid="ignore", divide="ignore"):
            lam = np.where(c >= min_pairs, np.log(alpha_fsle) / (s / c), np.nan)
        out = {"delta_m": deltas[:-1], "lambda_per_s": lam, "n_pairs": c.astype(np.int64)}
        if noise is not None:
            out["noise_dominated"] = deltas[:-1] < 2.0 * noise_rms
        return out

    lags = np.arange(T) * dt
    sparse: list[str] = []
    for c in range(ncls):
        entry: dict[str, Any] = {"r0_range_m": [float(edges[c]), float(edges[c + 1])], "n_pairs": int(npairs[c]),
                                 "reason": None}
        if npairs[c] < min_pairs:
            entry["reason"] = f"too few pairs: {int(npairs[c])} < {min_pairs}"
            entry.update({"lag_s": [], "D2_m2": [], "K_of_lag": [], "fsle": _fsle(sumdt[c], cntdt[c])})
            sparse.append(f"{labels[c].replace('_', ' ')} ({int(npairs[c])})")
            res[labels[c]] = entry
            continue
        with np.errstate(invalid="ignore", divide="ignore"):
            d2raw = S1[c] / S0[c]
        d2raw[S0[c] < min_pairs] = np.nan
        d2 = d2raw - pair_term
        lim = int(np.flatnonzero(S0[c] >= min_pairs).max()) + 1
        th = _thin(lim)
        Kr = 0.25 * np.gradient(d2, dt) if T >= 2 else np.full(T, np.nan)
        entry.update({"lag_s": lags[th], "D2_m2": d2[th], "K_of_lag": Kr[th], "n_pairs_of_lag": S0[c][th].astype(int),
                      "fsle": _fsle(sumdt[c], cntdt[c])})
        if noise is not None:
            entry["D2_raw_m2"] = d2raw[th]
            with np.errstate(invalid="ignore"):
                entry["noise_dominated"] = (pair_term >= 0.5 * d2raw)[th]
            entry["noise_dominated_class"] = bool(edges[c + 1] <= 2.0 * noise_rms)
        res[labels[c]] = entry
    if sparse:  # one warning for all the classes with too few pairs
        _warn(warnings, "too_few_pairs_in_class",
              f"dispersion: fewer than {min_pairs} pairs in initial-separation class(es) {', '.join(sparse)}; "
              "their curves are NaN")
    out = {"classes": res, "n_pairs": n_pairs_total, "fsle": _fsle(tot_sum, tot_cnt),
           "fsle_alpha": alpha_fsle, "noise_term_m2": pair_term if noise is not None else None,
           "noise_separation_rms_m": noise_rms}
    if n_pairs_total < min_pairs:
        _warn(warnings, "too_few_pairs", f"dispersion: {n_pairs_total} drifter pair(s) < {min_pairs}; "
              "relative dispersion and FSLE are NaN")
    return out


def dispersion_from_velocity(
    df: pd.DataFrame,
    *,
    frame: str = "auto",
    local_frame: dict | None = None,
    noise_report: dict | None = None,
    filter_cutoff_hz: float | None = None,
    filter_order: int = 5,
    separation_classes_m=DEFAULT_SEPARATION_CLASSES_M,
    fsle_alpha: float = 2**0.5,
    fsle_delta0_m: float = 1.0,
    n_boot: int = 300,
    confidence: float = 0.95,
    min_drifters: int = 5,
    min_pairs: int = 5,
    min_fraction: float = 0.8,
    seed: int = 0,
    pair_chunk: int = 64,
    drop_edge: bool = True,
    t_l_method: str = "efold",
) -> DispersionResult:
    """Absolute and relative dispersion, diffusivity, T_L and FSLE of a velocity table.

    Parameters
    ----------
    df : DataFrame
        Velocity-stage table (positions from the filter stage, velocities).
    frame : {"auto", "local", "utm"}
        Components cross-shore/longshore (local frame) or easting/northing; ``auto``
        takes the local frame when the file has one.
    local_frame : dict, optional
        The stage file's ``meta.frame``.
    noise_report : dict, optional
        A ``driftproc noise`` report: its GPS-noise floor is subtracted (module docstring).
    filter_cutoff_hz, filter_order : float, int
        The low-pass the positions went through (for the noise floor).
    separation_classes_m : sequence of float
        Edges of the initial-separation classes (m), increasing.
    fsle_alpha, fsle_delta0_m : float
        FSLE scale ratio (> 1) and smallest scale (m).
    n_boot : int
        Bootstrap resamples over drifters.
    confidence : float
        Confidence level of the intervals.
    min_drifters, min_pairs : int
        Fewer drifters (pairs) at a lag or in a class gives NaN with a warning.
    min_fraction : float
        The K fit ends at the last lag that still holds this fraction of the drifters.
    seed : int
        Seed of the bootstrap.
    pair_chunk : int
        Pairs processed at once (memory: ``pair_chunk * n_times * 16`` bytes).
    drop_edge : bool
        Leave out samples flagged ``edge`` (default): drifters are released at their first
        sample past the filter's settling time.
    t_l_method : {"efold", "zero"}
        Integral of R over five e-folding lags (default) or to its first zero crossing.

    Returns
    -------
    DispersionResult

    Examples
    --------
    Drifters with independent white velocities (std 0.1 m/s at 1 s): ``T_L = dt/2`` and
    ``K = sigma^2 dt / 2 = 0.005`` m^2/s:

    >>> rng = np.random.default_rng(0)
    >>> t = pd.date_range("2026-01-01", periods=1000, freq="1s", tz="UTC")
    >>> rows = []
    >>> for k in range(40):
    ...     u, v = 0.1 * rng.standard_normal((2, 1000))
    ...     rows.append(pd.DataFrame({"drifter": f"D{k:02d}", "time": t, "easting": np.cumsum(u),
    ...                               "northing": 10.0 * k + np.cumsum(v), "u": u, "v": v}))
    >>> res = dispersion_from_velocity(pd.concat(rows, ignore_index=True), frame="utm", n_boot=100)
    >>> e = res.absolute["easting"]
    >>> round(e["T_L"], 1), bool(e["K_ci"][0] < 0.005 < e["K_ci"][1])
    (0.5, True)
    """
    if not 0 < confidence < 1:
        raise ValueError(f"confidence must lie between 0 and 1, got {confidence!r}")
    edges = np.asarray(separation_classes_m, dtype=float)
    if edges.size < 2 or not np.all(np.diff(edges) > 0) or edges[0] < 0 or not np.all(np.isfinite(edges)):
        raise ValueError(f"separation classes must be >= 2 increasing finite edges >= 0 (m), got {list(edges)}")
    if not fsle_alpha > 1 or not fsle_delta0_m > 0:
        raise ValueError(f"fsle_alpha must be > 1 and fsle_delta0_m > 0, got {fsle_alpha!r}, {fsle_delta0_m!r}")
    if t_l_method not in ("efold", "zero"):
        raise ValueError(f"t_l_method must be 'efold' or 'zero', got {t_l_method!r}")
    if int(n_boot) < 10:
        raise ValueError(f"n_boot must be >= 10, got {n_boot!r}")
    if min(int(min_drifters), int(min_pairs)) < 2:
        raise ValueError("min_drifters and min_pairs must be >= 2")
    # edge samples (within the filter's settling time of a segment end) are left out: there the
    # filtered positions depend on the padding and the noise is not the stationary noise of the report
    tr = track_arrays(df, frame=frame, local_frame=local_frame, drop_edge=drop_edge, what="dispersion")
    warnings: list[dict] = []
    noise = None
    if noise_report is not None:
        bearing = None
        if tr.frame == "local":
            bearing = (local_frame or {}).get("shore_normal_deg")
            if bearing is None:
                raise ValueError("dispersion: the noise floor in the local frame needs meta.frame.shore_normal_deg")
        noise = noise_floor_from_report(noise_report, components=tr.components, shore_normal_deg=bearing,
                                        cutoff_hz=filter_cutoff_hz, order=filter_order, dt_s=tr.dt_s,
                                        n_lags=int(min(max(tr.t.max() / tr.dt_s + 1, 2), 8192)))
    rng = np.random.default_rng(seed)
    absolute = _absolute(tr, noise, n_boot=int(n_boot), confidence=confidence,
                         min_drifters=int(min_drifters), min_fraction=min_fraction, rng=rng, warnings=warnings,
                         t_l_method=t_l_method)
    relative = _relative(tr, noise, classes_m=edges, alpha_fsle=float(fsle_alpha), delta0_m=float(fsle_delta0_m),
                         min_pairs=int(min_pairs), chunk=int(pair_chunk), warnings=warnings)
    params = {"frame": tr.frame, "separation_classes_m": edges.tolist(), "fsle_alpha": fsle_alpha,
              "fsle_delta0_m": fsle_delta0_m, "n_boot": int(n_boot), "confidence": confidence,
              "min_drifters": int(min_drifters), "min_pairs": int(min_pairs), "min_fraction": min_fraction,
              "seed": seed, "drop_edge": drop_edge, "t_l_method": t_l_method,
              "filter_cutoff_hz": filter_cutoff_hz, "filter_order": filter_order,
              "noise_corrected": noise is not None}
    summary = {"n_drifters": len(tr.names), "sampling_interval_s": tr.dt_s, "n_pairs": relative["n_pairs"]}
    return DispersionResult(frame=tr.frame, components=tr.components, absolute=absolute, relative=relative,
                            summary=summary, parameters=params, noise=noise.info if noise else None,
                            warnings=warnings)
