"""Error-budget primitives: spectra, finite-differencing gains and the velocity error of the chain.

Pure array functions used by the stationary-test analysis (:mod:`driftproc.analysis.noise`),
the Doppler analysis and the velocity-source fusion (:mod:`driftproc.stages.velocity`):

* Welch power spectra with chi-square confidence intervals (:func:`welch_psd`,
  :func:`pooled_welch`, :func:`welch_equivalent_dof`, :func:`chi2_interval`);
* the finite-differencing-error (FDE) coefficients of centred differences
  (:func:`fde_coefficient_velocity`, paper eq. 40; :func:`fde_coefficient_acceleration`,
  eq. 44) and the signal-to-noise lower bound of eq. 45 (:func:`snr_bound`, :func:`snr_interval`);
* the highest resolvable frequency (:func:`resolvable_cutoff`);
* power gains of the processing chain: the zero-phase Butterworth
  (:func:`butterworth_zero_phase_power`), centred first and second differences
  (:func:`centred_difference_power`, :func:`second_difference_power`);
* the standard deviation of the position, velocity and acceleration error left after
  the chain (:func:`filtered_position_error_std`, :func:`velocity_error_std`,
  :func:`acceleration_error_std`);
* the overlapping Allan deviation (:func:`allan_deviation`).

The chain is linear, so an error with one-sided spectrum ``S(f)`` (m^2/Hz) leaves a
velocity error of variance ``int S(f) |H(f)|^4 |D(f)|^2 df`` (``|H|^2`` the
forward-backward Butterworth amplitude gain, ``|D| = sin(2 pi f dt) / dt`` the centred
difference, paper eqs. 35-36).

References
----------
Johnson, D. and Pattiaratchi, C. (2004). Application, modelling and validation of
surfzone drifters. *Coastal Engineering* 51, 455-471.

Percival, D. B. and Walden, A. T. (1993). *Spectral Analysis for Physical
Applications*. Cambridge University Press, section 6.17 (Welch's estimator,
eq. 292b).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from driftproc.errors import AnalysisError

__all__ = [
    "Spectrum",
    "Cutoff",
    "welch_equivalent_dof",
    "chi2_interval",
    "welch_psd",
    "pooled_welch",
    "fde_coefficient_velocity",
    "fde_coefficient_acceleration",
    "snr_bound",
    "snr_interval",
    "resolvable_cutoff",
    "butterworth_zero_phase_power",
    "centred_difference_power",
    "second_difference_power",
    "velocity_error_std",
    "acceleration_error_std",
    "filtered_position_error_std",
    "allan_deviation",
]


def _as_1d(name: str, x) -> np.ndarray:
    a = np.asarray(x, dtype=float)
    if a.ndim != 1:
        raise ValueError(f"{name} must be one-dimensional, got shape {a.shape}")
    return a


# --------------------------------------------------------------------------- spectra
@dataclass
class Spectrum:
    """A one-sided Welch power spectral density with its confidence interval.

    Attributes
    ----------
    frequency_hz : ndarray
        Frequencies (Hz), from ``1 / segment`` to the Nyquist frequency (the zero
        frequency is dropped: segments are detrended).
    psd : ndarray
        One-sided PSD (units^2 / Hz): its integral over frequency is the variance.
    ci_low, ci_high : ndarray
        Chi-square confidence interval of ``psd`` at level ``confidence``.
    dof : ndarray
        Equivalent degrees of freedom per frequency (the Nyquist bin has half).
    fs_hz, nperseg, n_segments, n_runs, confidence : scalars
        Sampling frequency, segment length (samples), number of Welch segments
        pooled, number of continuous runs used, confidence level.
    """

    frequency_hz: np.ndarray
    psd: np.ndarray
    ci_low: np.ndarray
    ci_high: np.ndarray
    dof: np.ndarray
    fs_hz: float
    nperseg: int
    n_segments: int
    n_runs: int
    confidence: float

    def to_dict(self, unit: str = "m2_hz") -> dict:
        return {
            "frequency_hz": self.frequency_hz,
            f"psd_{unit}": self.psd,
            f"ci_low_{unit}": self.ci_low,
            f"ci_high_{unit}": self.ci_high,
            "dof": self.dof,
        }


def welch_equivalent_dof(n_segments: int, nperseg: int, step: int, window: str = "hann") -> float:
    """Equivalent degrees of freedom of Welch's estimator (Percival & Walden 1993, eq. 292b).

    ``nu = 2 K / (1 + 2 sum_{m=1}^{K-1} (1 - m/K) |sum_t h_t h_{t+mS}|^2)``
    with ``h`` the window normalised to ``sum h^2 = 1``, ``K`` segments and a
    shift of ``S = step`` samples.  Without overlap ``nu = 2 K``.

    >>> welch_equivalent_dof(10, 256, 256)
    20.0
    >>> round(welch_equivalent_dof(1000, 256, 128), 3)   # Hann, 50 % overlap: 1.89 K
    1894.837
    """
    from scipy.signal import get_window

    if n_segments < 1:
        raise ValueError(f"n_segments must be >= 1, got {n_segments}")
    h = get_window(window, nperseg)
    h = h / np.sqrt(np.sum(h * h))
    m = np.arange(1, n_segments)
    lags = m * step
    lags = lags[lags < nperseg]
    rho = np.array([np.dot(h[: nperseg - L], h[L:]) for L in lags])
    mm = np.arange(1, lags.size + 1)
    denom = 1.0 + 2.0 * np.sum((1.0 - mm / n_segments) * rho**2)
    return float(2.0 * n_segments / denom)


def chi2_interval(psd, dof, confidence: float = 0.95):
    """Chi-square confidence interval of a spectral estimate.

    ``[nu P / chi2_{nu}(1 - alpha/2), nu P / chi2_{nu}(alpha/2)]`` with
    ``alpha = 1 - confidence`` and ``nu`` the equivalent degrees of freedom.

    >>> lo, hi = chi2_interval(1.0, 20.0)
    >>> round(float(lo), 3), round(float(hi), 3)
    (0.585, 2.085)
    """
    from scipy.stats import chi2

    psd = np.asarray(psd, dtype=float)
    dof = np.asarray(dof, dtype=float)
    a = 1.0 - confidence
    return dof * psd / chi2.ppf(1 - a / 2, dof), dof * psd / chi2.ppf(a / 2, dof)


def _n_segments(n: int, nperseg: int, step: int) -> int:
    return 0 if n < nperseg else 1 + (n - nperseg) // step


def pooled_welch(
    runs: Sequence, *, fs_hz: float, nperseg: int, confidence: float = 0.95, window: str = "hann"
) -> Spectrum:
    """Welch PSD pooled over several continuous runs.

    Each run at least ``nperseg`` samples long is analysed with
    ``scipy.signal.welch`` (window ``window``, 50 % overlap, linear detrend per
    segment, one-sided density scaling); the run spectra are averaged with
    weights equal to their numbers of segments and the equivalent degrees of
    freedom (:func:`welch_equivalent_dof`) are added.  Shorter runs are ignored.

    Parameters
    ----------
    runs : sequence of array_like
        Regularly sampled series (m), each sampled at ``fs_hz``.
    fs_hz : float
        Sampling frequency (Hz).
    nperseg : int
        Segment length (samples).
    confidence : float
        Level of the chi-square interval.

    Returns
    -------
    Spectrum

    Raises
    ------
    AnalysisError
        No run is ``nperseg`` samples long.
    """
    from scipy.signal import welch

    nperseg = int(nperseg)
    if nperseg < 4:
        raise ValueError(f"nperseg must be >= 4, got {nperseg}")
    step = nperseg - nperseg // 2
    acc = None
    k_tot = 0
    dof = 0.0
    n_runs = 0
    f = None
    for r in runs:
        x = np.asarray(r, dtype=float)
        k = _n_segments(x.size, nperseg, step)
        if k == 0:
            continue
        f, p = welch(x, fs=fs_hz, window=window, nperseg=nperseg, noverlap=nperseg - step,
                     detrend="linear", scaling="density", return_onesided=True)
        acc = k * p if acc is None else acc + k * p
        k_tot += k
        dof += welch_equivalent_dof(k, nperseg, step, window)
        n_runs += 1
    if acc is None or f is None:
        raise AnalysisError(
            f"no continuous run is as long as one Welch segment ({nperseg} samples, "
            f"{nperseg / fs_hz:g} s); lower segment_s or record longer"
        )
    psd = acc / k_tot
    f, psd = f[1:], psd[1:]
    dofs = np.full(f.size, dof)
    if nperseg % 2 == 0:
        dofs[-1] = dof / 2.0
    lo, hi = chi2_interval(psd, dofs, confidence)
    return Spectrum(f, psd, lo, hi, dofs, float(fs_hz), nperseg, k_tot, n_runs, float(confidence))


def welch_psd(x, *, fs_hz: float, nperseg: int, confidence: float = 0.95) -> Spectrum:
    """Welch PSD of one regularly sampled series (see :func:`pooled_welch`).

    For white noise of variance ``sigma^2`` the one-sided density is
    ``sigma^2 / (fs/2)``:

    >>> rng = np.random.default_rng(1)
    >>> s = welch_psd(2.0 * rng.standard_normal(20000), fs_hz=1.0, nperseg=256)
    >>> bool(abs(s.psd.mean() - 8.0) < 0.2)   # sigma^2 = 4, fs = 1 Hz: 8 m^2/Hz
    True
    """
    return pooled_welch([x], fs_hz=fs_hz, nperseg=nperseg, confidence=confidence)


# --------------------------------------------------------------------------- FDE, SNR
def _check_dt(dt_s):
    if not (np.isfinite(dt_s) and dt_s > 0):
        raise ValueError(f"dt_s must be a positive sampling interval in s, got {dt_s!r}")


def fde_coefficient_velocity(f_hz, *, dt_s: float):
    """FDE coefficient of centred-difference velocity, paper eq. 40.

    ``C_u(f) = 1 - sin(2 pi f dt) / (2 pi f dt) = 1 - sinc(2 pi f dt)`` (the
    unnormalised sinc; in numpy terms ``1 - np.sinc(2 f dt)``).  It follows from
    the transfer function ``i sin(2 pi f dt) / dt`` of
    ``(x[k+1] - x[k-1]) / (2 dt)`` (eq. 34) against the true ``i 2 pi f``.

    >>> float(fde_coefficient_velocity(0.5, dt_s=1.0))   # Nyquist: error = signal
    1.0
    """
    _check_dt(dt_s)
    return 1.0 - np.sinc(2.0 * np.asarray(f_hz, dtype=float) * dt_s)


def fde_coefficient_acceleration(f_hz, *, dt_s: float, stencil: str = "paper"):
    """FDE coefficient of finite-difference acceleration, paper eq. 44.

    ``stencil="paper"``: ``C_a(f) = 1 - sinc^2(2 pi f dt)`` as printed (eq. 44),
    which is exact for the centred difference applied twice,
    ``(x[k+2] - 2 x[k] + x[k-2]) / (2 dt)^2``.
    ``stencil="three_point"``: ``C_a(f) = 1 - sinc^2(pi f dt)``, exact for the
    three-point stencil of eq. 42, ``(x[k+1] - 2 x[k] + x[k-1]) / dt^2``, whose
    transfer function is ``-4 sin^2(pi f dt) / dt^2``.

    >>> float(fde_coefficient_acceleration(0.5, dt_s=1.0))
    1.0
    >>> round(float(fde_coefficient_acceleration(0.5, dt_s=1.0, stencil="three_point")), 4)
    0.5947
    """
    _check_dt(dt_s)
    f = np.asarray(f_hz, dtype=float)
    if stencil == "paper":
        return 1.0 - np.sinc(2.0 * f * dt_s) ** 2
    if stencil == "three_point":
        return 1.0 - np.sinc(f * dt_s) ** 2
    raise ValueError(f"stencil must be 'paper' or 'three_point', got {stencil!r}")


def snr_bound(signal_psd, error_psd, coefficient):
    """Lower bound of the signal-to-noise ratio of a differenced quantity, paper eq. 45.

    ``R(f) >= |Z|^2 / (|C Z| + |E|)^2`` with ``|Z|^2`` the power of the measured
    (deployment) displacement, ``|E|^2`` that of the position error and ``C`` the
    FDE coefficient (eq. 40 or 44); with power spectral densities ``P_Z`` and
    ``P_E`` this is ``P_Z / (|C| sqrt(P_Z) + sqrt(P_E))^2``.

    >>> float(snr_bound(100.0, 1.0, 0.1))   # 100 / (0.1 * 10 + 1)^2
    25.0
    """
    pz = np.asarray(signal_psd, dtype=float)
    pe = np.asarray(error_psd, dtype=float)
    c = np.abs(np.asarray(coefficient, dtype=float))
    if np.any(pz < 0) or np.any(pe < 0):
        raise ValueError("power spectral densities must be non-negative")
    with np.errstate(divide="ignore", invalid="ignore"):
        return pz / (c * np.sqrt(pz) + np.sqrt(pe)) ** 2


def snr_interval(signal: Spectrum | tuple, error: Spectrum | tuple, coefficient):
    """Confidence bounds of the eq. 45 ratio from those of the two spectra.

    The bound ``R = P_Z / (|C| sqrt(P_Z) + sqrt(P_E))^2`` increases with ``P_Z``
    and decreases with ``P_E``, so ``R_low = R(Z_low, E_high)`` and
    ``R_high = R(Z_high, E_low)``.  With each spectrum at confidence ``p`` the
    pair covers the ratio with probability at least ``2p - 1`` (conservative).

    Parameters
    ----------
    signal, error : Spectrum or (ci_low, ci_high)
        Interval of the deployment and of the error PSD on the same frequencies.
    coefficient : array_like
        FDE coefficient.
    """
    zl, zh = (signal.ci_low, signal.ci_high) if isinstance(signal, Spectrum) else signal
    el, eh = (error.ci_low, error.ci_high) if isinstance(error, Spectrum) else error
    return snr_bound(zl, eh, coefficient), snr_bound(zh, el, coefficient)


@dataclass
class Cutoff:
    """The resolvable cutoff and how it was chosen.

    Attributes
    ----------
    cutoff_hz : float
        Highest frequency of the resolved band (Hz); NaN when the lowest frequency
        is already below the threshold.
    crossings_hz : list of float
        Every frequency where the curve crosses the threshold (down or up).
    rule : str
        Which case applied: ``"first_downcrossing"``, ``"never_below"`` (the cutoff
        is the highest frequency given) or ``"below_at_lowest"``.
    rises_again : bool
        True when the curve climbs back above the threshold above the cutoff.
    interval_hz : tuple of float or None
        The same rule applied to the lower and upper confidence bounds of the ratio
        (when given): the range in which the cutoff is uncertain.
    """

    cutoff_hz: float
    crossings_hz: list[float] = field(default_factory=list)
    rule: str = "first_downcrossing"
    rises_again: bool = False
    interval_hz: tuple | None = None


def _cross(f0, f1, r0, r1, thr):
    """Frequency where the line through (log f, log r) reaches log thr."""
    lf0, lf1 = np.log(f0), np.log(f1)
    lr0, lr1, lt = np.log(r0), np.log(r1), np.log(thr)
    if lr1 == lr0:
        return float(f0)
    return float(np.exp(lf0 + (lt - lr0) * (lf1 - lf0) / (lr1 - lr0)))


def resolvable_cutoff(f_hz, snr, *, threshold: float = 1.0, snr_low=None, snr_high=None) -> Cutoff:
    """Highest frequency of the band, from the lowest frequency up, where ``snr >= threshold``.

    Rule: scan upward from the lowest frequency; the cutoff is the *first*
    frequency at which the ratio falls below ``threshold``, interpolated
    linearly in ``(log f, log R)`` between the last bin at or above the threshold
    and the first bin below it.  If the ratio rises above the threshold again
    at higher frequencies (e.g. the incident-wave band of a deployment), those
    bands are not used -- a low-pass filter cannot keep them without keeping the
    unresolved band between -- but ``rises_again`` is set and every crossing is
    listed.  Non-finite ratios are ignored.

    Parameters
    ----------
    f_hz : array_like
        Increasing positive frequencies (Hz).
    snr : array_like
        Signal-to-noise power ratio at ``f_hz`` (1).
    threshold : float
        Ratio below which a frequency is not resolved.
    snr_low, snr_high : array_like, optional
        Confidence bounds of ``snr`` (see :func:`snr_interval`); the rule applied
        to each gives ``interval_hz``.  Near the crossing the ratio of two
        estimated spectra is noisy, so the first down-crossing can come early by
        a few bins: ``interval_hz`` says by how much it may.

    Examples
    --------
    >>> c = resolvable_cutoff([0.01, 0.02, 0.04, 0.08], [10.0, 4.0, 0.25, 2.0])
    >>> round(c.cutoff_hz, 4), c.rises_again
    (0.0283, True)
    """
    f = _as_1d("f_hz", f_hz)
    r = _as_1d("snr", snr)
    if f.shape != r.shape:
        raise ValueError("f_hz and snr must have the same length")
    if not (threshold > 0):
        raise ValueError(f"threshold must be positive, got {threshold!r}")
    interval = None
    if snr_low is not None and snr_high is not None:
        lo = resolvable_cutoff(f, snr_low, threshold=threshold).cutoff_hz
        hi = resolvable_cutoff(f, snr_high, threshold=threshold).cutoff_hz
        interval = (lo, hi)
    ok = np.isfinite(r) & (r > 0) & np.isfinite(f) & (f > 0)
    f, r = f[ok], r[ok]
    if f.size == 0:
        raise AnalysisError("no finite signal-to-noise ratio to pick a cutoff from")
    above = r >= threshold
    change = np.flatnonzero(above[1:] != above[:-1])
    crossings = [_cross(f[i], f[i + 1], r[i], r[i + 1], threshold) for i in change]
    if not above[0]:
        return Cutoff(float("nan"), crossings, "below_at_lowest", bool(above.any()), interval)
    below = np.flatnonzero(~above)
    if below.size == 0:
        return Cutoff(float(f[-1]), crossings, "never_below", False, interval)
    j = below[0]
    fc = _cross(f[j - 1], f[j], r[j - 1], r[j], threshold)
    return Cutoff(fc, crossings, "first_downcrossing", bool(above[j:].any()), interval)


# --------------------------------------------------------------------------- filter error
def butterworth_zero_phase_power(f_hz, *, cutoff_hz: float, fs_hz: float, order: int = 5):
    """Power response of a zero-phase Butterworth low-pass applied with ``sosfiltfilt``.

    The forward-backward pass has amplitude ``|H(f)|^2`` and so power
    ``|H(f)|^4``, with ``H`` the digital Butterworth of ``scipy.signal.butter``
    (evaluated with ``sosfreqz``).  At the cutoff the power is 1/4.

    >>> round(float(butterworth_zero_phase_power(0.05, cutoff_hz=0.05, fs_hz=1.0)), 6)
    0.25
    """
    from scipy.signal import butter, sosfreqz

    if not (0 < cutoff_hz < fs_hz / 2):
        raise ValueError(
            f"cutoff_hz must lie between 0 and the Nyquist frequency {fs_hz / 2:g} Hz, got {cutoff_hz!r}"
        )
    f = np.atleast_1d(np.asarray(f_hz, dtype=float))
    sos = butter(int(order), cutoff_hz, btype="low", fs=fs_hz, output="sos")
    _, h = sosfreqz(sos, worN=f, fs=fs_hz)
    p = np.abs(h) ** 4
    return p if np.ndim(f_hz) else p[0]


def centred_difference_power(f_hz, *, dt_s: float):
    """``|sin(2 pi f dt) / dt|^2`` (s^-2): power transfer of ``(x[k+1] - x[k-1]) / (2 dt)`` (eq. 36)."""
    _check_dt(dt_s)
    return (np.sin(2 * np.pi * np.asarray(f_hz, dtype=float) * dt_s) / dt_s) ** 2


def second_difference_power(f_hz, *, dt_s: float):
    """``(4 sin^2(pi f dt) / dt^2)^2`` (s^-4): power transfer of the second difference (eq. 42).

    The stencil is ``(x[k+1] - 2x[k] + x[k-1]) / dt^2``.
    """
    _check_dt(dt_s)
    return (4.0 * np.sin(np.pi * np.asarray(f_hz, dtype=float) * dt_s) ** 2 / dt_s**2) ** 2


def _integrate(f, y):
    f = np.r_[0.0, f]
    y = np.r_[0.0, y]
    return float(np.trapezoid(y, f)) if hasattr(np, "trapezoid") else float(np.trapz(y, f))


def _filter_power(f, cutoff_hz, dt_s, order):
    if cutoff_hz is None or not np.isfinite(cutoff_hz):
        return np.ones_like(f)
    return butterworth_zero_phase_power(f, cutoff_hz=cutoff_hz, fs_hz=1.0 / dt_s, order=order)


def velocity_error_std(f_hz, error_psd, *, dt_s: float, cutoff_hz: float | None, order: int = 5) -> float:
    """Standard deviation of the velocity error after filtering and centred differences (m/s).

    ``sigma_u^2 = int_0^{f_N} P_E(f) |H(f)|^4 sin^2(2 pi f dt) / dt^2 df``: the
    position-error PSD ``P_E`` (m^2/Hz, one-sided) through the zero-phase
    Butterworth (:func:`butterworth_zero_phase_power`) and the centred difference
    (:func:`centred_difference_power`), integrated by the trapezoidal rule from
    0 Hz (where the integrand vanishes) to the highest frequency given.
    ``cutoff_hz=None`` gives the unfiltered error.

    For white noise of variance ``s^2``, unfiltered, ``sigma_u^2 = s^2 / (2 dt^2)``:

    >>> f = np.linspace(0.001, 0.5, 500)
    >>> round(velocity_error_std(f, np.full(f.size, 2.0), dt_s=1.0, cutoff_hz=None), 3)
    0.707
    """
    f = _as_1d("f_hz", f_hz)
    p = _as_1d("error_psd", error_psd)
    g = _filter_power(f, cutoff_hz, dt_s, order) * centred_difference_power(f, dt_s=dt_s)
    return float(np.sqrt(_integrate(f, p * g)))


def acceleration_error_std(f_hz, error_psd, *, dt_s: float, cutoff_hz: float | None, order: int = 5) -> float:
    """Standard deviation of the acceleration error (m/s^2) of the eq. 42 stencil after filtering.

    ``sigma_a^2 = int P_E(f) |H(f)|^4 (4 sin^2(pi f dt) / dt^2)^2 df``.
    """
    f = _as_1d("f_hz", f_hz)
    p = _as_1d("error_psd", error_psd)
    g = _filter_power(f, cutoff_hz, dt_s, order) * second_difference_power(f, dt_s=dt_s)
    return float(np.sqrt(_integrate(f, p * g)))


def filtered_position_error_std(f_hz, error_psd, *, dt_s: float, cutoff_hz: float | None,
                                order: int = 5) -> float:
    """Standard deviation (m) of the position error left after the zero-phase filter.

    ``int P_E(f) |H(f)|^4 df``, over the frequencies the spectrum resolves
    (above ``1 / segment``; a slow wander below it is not counted).
    """
    f = _as_1d("f_hz", f_hz)
    p = _as_1d("error_psd", error_psd)
    return float(np.sqrt(_integrate(f, p * _filter_power(f, cutoff_hz, dt_s, order))))


# --------------------------------------------------------------------------- Allan
def allan_deviation(x_m, *, fs_hz: float, taus: str | Sequence = "octave") -> dict[str, np.ndarray]:
    """Overlapping Allan deviation of a position-error series (m), with allantools.

    The position error is the averaged quantity (``allantools.oadev`` with
    ``data_type="freq"``): ``sigma_A^2(tau) = 1/2 <(xbar_{k+1} - xbar_k)^2>`` with
    ``xbar_k`` consecutive ``tau``-averages of the error, so ``sigma_A`` is in
    metres; white noise of std ``s`` gives ``s / sqrt(tau fs)``.  The curve's
    minimum is the averaging time beyond which the error wanders (coloured
    noise) rather than averages down.

    Returns
    -------
    dict
        ``tau_s``, ``adev_m``, ``adev_err_m`` (allantools' 1-sigma error
        ``adev / sqrt(n)``) and ``n`` (number of pairs) per averaging time.
    """
    import allantools

    x = _as_1d("x_m", x_m)
    if x.size < 3:
        raise AnalysisError(f"the Allan deviation needs at least 3 samples, got {x.size}")
    t, ad, err, n = allantools.oadev(x - x.mean(), rate=float(fs_hz), data_type="freq", taus=taus)
    return {"tau_s": np.asarray(t), "adev_m": np.asarray(ad), "adev_err_m": np.asarray(err),
            "n": np.asarray(n)}
