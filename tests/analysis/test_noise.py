"""Stationary-test error analysis (paper section 4): closed forms, simulations, real logs.

Where an expected value comes from is said in each test's docstring.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from driftproc import geo
from driftproc.analysis import error_budget as eb
from driftproc.analysis import noise as nz
from driftproc.errors import AnalysisError, SchemaError
from driftproc.schema import Flag

REPO = Path(__file__).resolve().parents[2]


# ----------------------------------------------------------------------------- helpers
def gauss_markov(n, *, sigma, tau_s, dt_s, rng):
    """First-order Gauss-Markov (AR(1)) series of stationary std ``sigma``."""
    from scipy.signal import lfilter

    phi = np.exp(-dt_s / tau_s)
    q = sigma * np.sqrt(1 - phi**2)
    w = q * rng.standard_normal(n)
    x0 = sigma * rng.standard_normal()
    x = lfilter([1.0], [1.0, -phi], w, zi=[phi * x0])[0]
    return x, phi


def ar1_psd(f, *, sigma, phi, dt_s):
    """One-sided PSD of an AR(1) series: 2 q^2 dt / |1 - phi e^{-i 2 pi f dt}|^2."""
    q2 = sigma**2 * (1 - phi**2)
    return 2 * q2 * dt_s / np.abs(1 - phi * np.exp(-2j * np.pi * f * dt_s)) ** 2


def track(e, n, *, dt_s=1.0, lat=None, lon=None, flag=None, rejected=None, drifter="R1", t0="2026-01-01"):
    t = pd.Timestamp(t0, tz="UTC") + pd.to_timedelta(np.arange(len(e)) * dt_s, unit="s")
    df = pd.DataFrame({"drifter": drifter, "time": t, "easting": e, "northing": n})
    if lat is not None:
        df["lat"], df["lon"] = lat, lon
    df["flag"] = np.zeros(len(e), np.uint32) if flag is None else flag
    df["rejected"] = np.zeros(len(e), bool) if rejected is None else rejected
    return df


def codes(rep):
    return {w["code"] for w in rep["warnings"]}


# ----------------------------------------------------------------------------- FDE coefficients
def test_velocity_fde_matches_closed_form():
    """Eq. 40, written out with np.sin (the unnormalised sinc)."""
    f = np.linspace(1e-4, 2.0, 500)
    for dt in (1.0, 0.25):
        w = 2 * np.pi * f * dt
        np.testing.assert_allclose(eb.fde_coefficient_velocity(f, dt_s=dt), 1 - np.sin(w) / w, atol=1e-14)
    assert eb.fde_coefficient_velocity(0.0, dt_s=1.0) == 0.0
    np.testing.assert_allclose(eb.fde_coefficient_velocity(0.5, dt_s=1.0), 1.0, atol=1e-15)


def test_acceleration_fde_matches_closed_form():
    """Eq. 44 as printed, 1 - (sin w / w)^2 with w = 2 pi f dt; and the three-point variant."""
    f = np.linspace(1e-4, 0.5, 300)
    w = 2 * np.pi * f * 1.0
    np.testing.assert_allclose(eb.fde_coefficient_acceleration(f, dt_s=1.0), 1 - (np.sin(w) / w) ** 2, atol=1e-14)
    w2 = np.pi * f
    np.testing.assert_allclose(eb.fde_coefficient_acceleration(f, dt_s=1.0, stencil="three_point"),
                               1 - (np.sin(w2) / w2) ** 2, atol=1e-14)
    with pytest.raises(ValueError, match="stencil"):
        eb.fde_coefficient_acceleration(f, dt_s=1.0, stencil="five_point")


def test_fde_coefficients_are_the_stencils_transfer_error():
    """1 - C is the ratio of a stencil's transfer function (by FFT of its impulse
    response) to the exact derivative's i 2 pi f (velocity) and -(2 pi f)^2 (acceleration)."""
    dt, n = 0.5, 1024
    f = np.fft.rfftfreq(n, dt)[1:]
    w = 2 * np.pi * f
    h = np.zeros(n)
    h[1], h[-1] = -1 / (2 * dt), 1 / (2 * dt)           # y[k] = (x[k+1] - x[k-1]) / 2dt
    hu = np.fft.rfft(h)[1:]
    np.testing.assert_allclose(1 - (hu / (1j * w)).real, eb.fde_coefficient_velocity(f, dt_s=dt), atol=1e-12)
    h3 = np.zeros(n)
    h3[0], h3[1], h3[-1] = -2 / dt**2, 1 / dt**2, 1 / dt**2  # three-point second difference (eq. 42)
    ha = np.fft.rfft(h3)[1:]
    np.testing.assert_allclose(1 - (ha / -(w**2)).real,
                               eb.fde_coefficient_acceleration(f, dt_s=dt, stencil="three_point"), atol=1e-10)
    h5 = np.zeros(n)
    h5[0], h5[2], h5[-2] = -2 / (2 * dt) ** 2, 1 / (2 * dt) ** 2, 1 / (2 * dt) ** 2  # centred difference twice
    hp = np.fft.rfft(h5)[1:]
    np.testing.assert_allclose(1 - (hp / -(w**2)).real,
                               eb.fde_coefficient_acceleration(f, dt_s=dt, stencil="paper"), atol=1e-10)


def test_centred_difference_of_a_sine_is_reduced_by_one_minus_cu():
    """Differencing x = sin(2 pi f t) gives amplitude 2 pi f (1 - C_u) exactly."""
    dt, f0 = 1.0, 0.13
    t = np.arange(400) * dt
    x = np.sin(2 * np.pi * f0 * t)
    u = (x[2:] - x[:-2]) / (2 * dt)
    amp = np.max(np.abs(u))
    expect = 2 * np.pi * f0 * (1 - eb.fde_coefficient_velocity(f0, dt_s=dt))
    np.testing.assert_allclose(amp, expect, rtol=2e-3)


# ----------------------------------------------------------------------------- eq. 45
def test_snr_bound_hand_computation():
    """|Z|^2 = 100, |E|^2 = 4, C = 0.2: 100 / (0.2*10 + 2)^2 = 6.25; |Z|^2 = 9, |E|^2 = 1, C = 1: 9 / 16."""
    np.testing.assert_allclose(eb.snr_bound([100.0, 9.0], [4.0, 1.0], [0.2, 1.0]), [6.25, 9 / 16], rtol=1e-15)
    # the sign of C does not matter (|C Z|)
    np.testing.assert_allclose(eb.snr_bound(100.0, 4.0, -0.2), 6.25)
    with pytest.raises(ValueError, match="non-negative"):
        eb.snr_bound(-1.0, 1.0, 0.1)


@settings(max_examples=200, deadline=None)
@given(
    zr=st.floats(-1e3, 1e3), zi=st.floats(-1e3, 1e3), er=st.floats(-1e3, 1e3), ei=st.floats(-1e3, 1e3),
    c=st.floats(0, 1),
)
def test_snr_bound_is_a_lower_bound(zr, zi, er, ei, c):
    """Triangle inequality: |Z|^2/(|CZ|+|E|)^2 <= |Z|^2/|CZ - E|^2 for any complex Z, E."""
    z, e = complex(zr, zi), complex(er, ei)
    if abs(z) < 1e-6 or abs(c * z - e) < 1e-6:
        return
    exact = abs(z) ** 2 / abs(c * z - e) ** 2
    bound = float(eb.snr_bound(abs(z) ** 2, abs(e) ** 2, c))
    assert bound <= exact * (1 + 1e-9)


# ----------------------------------------------------------------------------- cutoff
def test_cutoff_power_law_is_exact():
    """R = (0.05 / f)^2 crosses 1 at 0.05 Hz; log-log interpolation is exact for a power law."""
    f = np.geomspace(0.004, 0.5, 40)
    c = eb.resolvable_cutoff(f, (0.05 / f) ** 2, threshold=1.0)
    np.testing.assert_allclose(c.cutoff_hz, 0.05, rtol=1e-12)
    assert c.rule == "first_downcrossing" and not c.rises_again
    c4 = eb.resolvable_cutoff(f, (0.05 / f) ** 2, threshold=4.0)
    np.testing.assert_allclose(c4.cutoff_hz, 0.025, rtol=1e-12)


def test_cutoff_several_crossings_takes_first_downcrossing():
    """Above 1 up to 0.03 Hz, below to 0.08 Hz, above again (a wave band): the first down-crossing."""
    f = np.array([0.01, 0.02, 0.03, 0.04, 0.06, 0.08, 0.10, 0.12])
    r = np.array([9.0, 5.0, 2.0, 0.5, 0.3, 0.9, 3.0, 0.2])
    c = eb.resolvable_cutoff(f, r)
    lo = np.exp(np.log(0.03) + (0 - np.log(2.0)) * (np.log(0.04) - np.log(0.03)) / (np.log(0.5) - np.log(2.0)))
    np.testing.assert_allclose(c.cutoff_hz, lo, rtol=1e-12)
    assert c.rises_again
    assert len(c.crossings_hz) == 3
    assert 0.08 < c.crossings_hz[1] < 0.10 and 0.10 < c.crossings_hz[2] < 0.12


def test_cutoff_edge_cases():
    f = np.array([0.01, 0.02, 0.04])
    never = eb.resolvable_cutoff(f, [5.0, 4.0, 3.0])
    assert never.rule == "never_below" and never.cutoff_hz == 0.04
    low = eb.resolvable_cutoff(f, [0.5, 2.0, 0.1])
    assert low.rule == "below_at_lowest" and np.isnan(low.cutoff_hz) and low.rises_again
    # non-finite ratios (zero error power, 0/0) are ignored
    c = eb.resolvable_cutoff([0.01, 0.02, 0.03, 0.04], [np.nan, 4.0, np.inf, 0.25])
    np.testing.assert_allclose(c.cutoff_hz, np.exp(np.log(0.02) + 0.5 * np.log(2)), rtol=1e-12)
    with pytest.raises(AnalysisError):
        eb.resolvable_cutoff([0.1], [np.nan])


# ----------------------------------------------------------------------------- quantisation
def test_quantisation_reproduces_paper_at_32S():
    """Paper section 4: 0.0001' is about 0.16 m of easting and 0.19 m of northing at 32 S.

    The WGS84 radii give 0.157 m and 0.185 m; the paper's 0.19 is 0.185 rounded up.
    """
    e, n = geo.quantisation_m(-32.0)
    assert round(e, 2) == 0.16
    np.testing.assert_allclose(n, 0.19, rtol=0.03)
    np.testing.assert_allclose(n, 1852.0 * 1e-4, rtol=3e-3)  # a minute of latitude ~ a nautical mile


def test_quantisation_against_geodesic_distances():
    """Independent reference: pyproj.Geod distances over one 0.0001' step (WGS84)."""
    from pyproj import Geod

    g = Geod(ellps="WGS84")
    d = 1e-4 / 60
    for lat in (-32.0, 0.0, 45.87, 60.37):
        e, n = geo.quantisation_m(lat, resolution_arcmin=1e-4)
        _, _, de = g.inv(115.0, lat, 115.0 + d, lat)
        _, _, dn = g.inv(115.0, lat - d / 2, 115.0, lat + d / 2)
        np.testing.assert_allclose([e, n], [de, dn], rtol=1e-6)


def test_detect_resolution():
    lat = -32 - np.array([1.2345, 1.2346, 1.2351]) / 60
    lon = 115 + np.array([44.0001, 44.0003, 44.0010]) / 60
    assert nz.detect_resolution_arcmin(lat, lon) == 1e-4
    assert nz.detect_resolution_arcmin(np.round(lat * 60, 5) / 60, lon) == 1e-4
    rng = np.random.default_rng(0)
    assert nz.detect_resolution_arcmin(-32 + rng.random(50), 115 + rng.random(50)) is None


# ----------------------------------------------------------------------------- statistics
def test_position_statistics_hand_example():
    """Four fixes at the corners of a 2 m square: deviations +-1 m; std (ddof 1) sqrt(4/3);
    every radius sqrt(2); DRMS = sqrt(2 * 4/3)."""
    s = nz.position_statistics([0.0, 2.0, 0.0, 2.0], [0.0, 0.0, 2.0, 2.0])
    np.testing.assert_allclose([s["std_easting_m"], s["std_northing_m"]], np.sqrt(4 / 3))
    np.testing.assert_allclose([s["r95_easting_m"], s["r95_northing_m"]], 1.0)
    np.testing.assert_allclose([s["r95_m"], s["cep50_m"]], np.sqrt(2))
    np.testing.assert_allclose(s["drms_m"], np.sqrt(8 / 3))
    np.testing.assert_allclose(s["twodrms_m"], 2 * np.sqrt(8 / 3))
    with pytest.raises(AnalysisError):
        nz.position_statistics([1.0], [1.0])
    with pytest.raises(ValueError, match="finite"):
        nz.position_statistics([1.0, np.nan], [1.0, 2.0])


def test_position_statistics_gaussian_closed_forms():
    """Circular Gaussian of std s: axis 95 % half-width 1.960 s, Rayleigh 95 % radius
    s sqrt(-2 ln 0.05) = 2.448 s, CEP50 s sqrt(2 ln 2) = 1.177 s, DRMS sqrt(2) s."""
    rng = np.random.default_rng(42)
    s = 1.5
    st_ = nz.position_statistics(s * rng.standard_normal(200_000), s * rng.standard_normal(200_000))
    np.testing.assert_allclose(st_["std_easting_m"], s, rtol=0.01)
    np.testing.assert_allclose(st_["r95_easting_m"], 1.95996 * s, rtol=0.01)
    np.testing.assert_allclose(st_["r95_m"], s * np.sqrt(-2 * np.log(0.05)), rtol=0.01)
    np.testing.assert_allclose(st_["cep50_m"], s * np.sqrt(2 * np.log(2)), rtol=0.01)
    np.testing.assert_allclose(st_["drms_m"], np.sqrt(2) * s, rtol=0.01)


def test_gauss_markov_error_statistics_within_sampling_tolerance():
    """An AR(1) error with known std (1.24 and 1.98 m, the paper's) and 20 s correlation time:
    the sample std is within 4 sampling standard errors, s / sqrt(2 N_eff),
    N_eff = N (1 - phi) / (1 + phi)."""
    rng = np.random.default_rng(7)
    n, dt, tau = 7600, 1.0, 20.0
    e, phi = gauss_markov(n, sigma=1.24, tau_s=tau, dt_s=dt, rng=rng)
    nn, _ = gauss_markov(n, sigma=1.98, tau_s=tau, dt_s=dt, rng=rng)
    rep = nz.analyse_stationary(track(e + 400000.0, nn + 6460000.0))
    neff = n * (1 - phi) / (1 + phi)
    for got, truth in ((rep["std_easting_m"], 1.24), (rep["std_northing_m"], 1.98)):
        assert abs(got - truth) < 4 * truth / np.sqrt(2 * neff), (got, truth)
    np.testing.assert_allclose(rep["r95_easting_m"], 1.96 * 1.24, rtol=0.12)
    np.testing.assert_allclose(rep["drms_m"], np.hypot(1.24, 1.98), rtol=0.08)
    assert rep["n_fixes"] == n
    assert not codes(rep) - {"no_deployment"}


# ----------------------------------------------------------------------------- spectra
@pytest.mark.parametrize("fs", [1.0, 4.0])
def test_welch_white_noise_level_and_interval_coverage(fs):
    """White noise of variance s^2: one-sided PSD s^2 / (fs / 2) (Parseval); about 95 % of
    bins hold the true level inside their 95 % interval (binomial bounds)."""
    rng = np.random.default_rng(3)
    s = 1.7
    x = s * rng.standard_normal(int(7600 * fs))
    spec = eb.welch_psd(x, fs_hz=fs, nperseg=int(64 * fs))
    level = s**2 / (fs / 2)
    np.testing.assert_allclose(spec.psd.mean(), level, rtol=0.03)
    inside = (spec.ci_low <= level) & (level <= spec.ci_high)
    k, m = inside.sum(), inside.size
    assert abs(k / m - 0.95) < 3 * np.sqrt(0.95 * 0.05 / m) + 1 / m, (k, m)
    np.testing.assert_allclose(spec.frequency_hz[-1], fs / 2)
    assert spec.frequency_hz[0] == pytest.approx(1 / 64)


def test_welch_equivalent_dof_closed_form_and_simulation():
    """No overlap: 2K.  Hann, 50 %: rho = 1/6 at one shift, so nu = 2K / (1 + (1 - 1/K) / 18).
    Simulation: across bins, 2 mean^2 / var of a white-noise estimate matches nu within 15 %."""
    assert eb.welch_equivalent_dof(7, 128, 128) == 14.0
    K = 40
    np.testing.assert_allclose(eb.welch_equivalent_dof(K, 128, 64), 2 * K / (1 + (1 - 1 / K) / 18), rtol=1e-3)
    rng = np.random.default_rng(11)
    x = rng.standard_normal(64 * (K + 1))
    spec = eb.welch_psd(x, fs_hz=1.0, nperseg=128)
    assert spec.n_segments == K
    p = spec.psd[:-1]
    nu_emp = 2 * p.mean() ** 2 / p.var()
    np.testing.assert_allclose(nu_emp, spec.dof[0], rtol=0.15)


def test_gauss_markov_spectrum_matches_ar1_psd():
    """Welch of an AR(1) series vs its analytic spectrum: within the 95 % interval at ~95 % of bins."""
    rng = np.random.default_rng(5)
    x, phi = gauss_markov(30000, sigma=1.5, tau_s=15.0, dt_s=1.0, rng=rng)
    spec = eb.welch_psd(x, fs_hz=1.0, nperseg=256)
    true = ar1_psd(spec.frequency_hz, sigma=1.5, phi=phi, dt_s=1.0)
    f = spec.frequency_hz > 4 / 256  # the linear detrend biases the lowest bins
    inside = (spec.ci_low[f] <= true[f]) & (true[f] <= spec.ci_high[f])
    assert inside.mean() > 0.88


def test_pooled_welch_needs_one_segment():
    with pytest.raises(AnalysisError, match="Welch segment"):
        eb.pooled_welch([np.zeros(50)], fs_hz=1.0, nperseg=64)


# ----------------------------------------------------------------------------- velocity error
def test_velocity_error_white_noise_closed_form():
    """White noise s^2, centred differences, no filter: var u = s^2 / (2 dt^2)."""
    dt, s = 0.25, 1.3
    f = np.linspace(0, 0.5 / dt, 2001)[1:]
    psd = np.full(f.size, s**2 / (0.5 / dt))
    np.testing.assert_allclose(eb.velocity_error_std(f, psd, dt_s=dt, cutoff_hz=None), s / (np.sqrt(2) * dt),
                               rtol=1e-5)


def test_velocity_and_acceleration_error_match_filtered_simulation():
    """Predicted from the Welch spectrum and |H|^4 sin^2(2 pi f dt)/dt^2, against the std of
    centred differences of the sosfiltfilt-filtered error series itself."""
    from scipy.signal import butter, sosfiltfilt

    rng = np.random.default_rng(9)
    x, _ = gauss_markov(40000, sigma=1.2, tau_s=8.0, dt_s=1.0, rng=rng)
    x = x + 0.3 * rng.standard_normal(x.size)
    spec = eb.welch_psd(x, fs_hz=1.0, nperseg=256)
    for fc in (0.05, 0.12):
        y = sosfiltfilt(butter(5, fc, fs=1.0, output="sos"), x)
        u = (y[2:] - y[:-2]) / 2.0
        a = y[2:] - 2 * y[1:-1] + y[:-2]
        mid = slice(500, -500)
        pred_u = eb.velocity_error_std(spec.frequency_hz, spec.psd, dt_s=1.0, cutoff_hz=fc, order=5)
        pred_a = eb.acceleration_error_std(spec.frequency_hz, spec.psd, dt_s=1.0, cutoff_hz=fc, order=5)
        np.testing.assert_allclose(pred_u, u[mid].std(), rtol=0.06)
        np.testing.assert_allclose(pred_a, a[mid].std(), rtol=0.06)
    raw = eb.velocity_error_std(spec.frequency_hz, spec.psd, dt_s=1.0, cutoff_hz=None)
    np.testing.assert_allclose(raw, ((x[2:] - x[:-2]) / 2).std(), rtol=0.05)


def test_butterworth_power_quarter_at_cutoff():
    """sosfiltfilt's power response is |H|^4: (1/sqrt 2)^4 = 1/4 at the cutoff, 1 at 0 Hz."""
    p = eb.butterworth_zero_phase_power(np.array([1e-6, 0.05, 0.2]), cutoff_hz=0.05, fs_hz=1.0, order=5)
    np.testing.assert_allclose(p[:2], [1.0, 0.25], atol=1e-9)
    assert p[2] < 1e-5
    with pytest.raises(ValueError, match="Nyquist"):
        eb.butterworth_zero_phase_power(0.1, cutoff_hz=0.6, fs_hz=1.0)


# ----------------------------------------------------------------------------- Allan deviation
def test_allan_deviation_white_noise():
    """White position noise of std s: sigma_A(tau) = s / sqrt(tau fs)."""
    rng = np.random.default_rng(2)
    s, fs = 2.0, 1.0
    a = eb.allan_deviation(s * rng.standard_normal(20000), fs_hz=fs)
    m = a["tau_s"] <= 256
    np.testing.assert_allclose(a["adev_m"][m], s / np.sqrt(a["tau_s"][m] * fs), rtol=0.15)
    assert a["tau_s"][0] == 1.0


# ----------------------------------------------------------------------------- gaps and outliers
def test_regular_runs_fill_and_split():
    t = np.array([0, 1, 2, 5, 6, 30, 31, 32.0])
    x = np.array([0, 1, 2, 5, 6, 30, 31, 32.0])
    runs = nz.regular_runs(t, [x], dt_s=1.0, max_fill_s=2.0)
    assert [r["n_filled"] for r in runs] == [2, 0]
    np.testing.assert_allclose(runs[0]["values"][0], np.arange(7.0))
    runs = nz.regular_runs(t, [x], dt_s=1.0, max_fill_s=1.0)
    assert len(runs) == 3
    # jittered epochs land on the nearest grid epoch; NaN counts as missing
    runs = nz.regular_runs([0, 1.01, 1.99, 3.0], [[0.0, 1.0, np.nan, 3.0]], dt_s=1.0, max_fill_s=1.0)
    np.testing.assert_allclose(runs[0]["values"][0], [0.0, 1.0, 2.0, 3.0])
    np.testing.assert_allclose(runs[0]["time_s"], [0, 1, 2, 3.0])


def test_gaps_split_the_record_and_spectra_are_pooled():
    """Documented handling: gaps up to max_fill_s filled, longer ones split; the spectral
    level of white noise is unchanged and the fixes in the gaps are not invented."""
    rng = np.random.default_rng(4)
    n = 6000
    e, nn = rng.standard_normal(n), 2 * rng.standard_normal(n)
    keep = np.ones(n, bool)
    keep[2000:2100] = False   # 100 s gap: splits
    keep[4000:4005] = False   # 5 s gap: filled
    df = track(e, nn)[keep].reset_index(drop=True)
    rep = nz.analyse_stationary(df, params=nz.NoiseParams(segment_s=128))
    assert "gaps" in codes(rep)
    assert rep["welch"]["n_runs"] == 2
    assert rep["checks"]["n_filled"] == 5
    assert rep["n_fixes"] == keep.sum()
    np.testing.assert_allclose(np.mean(rep["spectra"]["error_psd_northing_m2_hz"]), 4 / 0.5, rtol=0.06)
    np.testing.assert_allclose(np.mean(rep["spectra"]["error_psd_easting_m2_hz"]), 1 / 0.5, rtol=0.06)


def test_outliers_are_excluded_from_statistics_and_interpolated_in_spectra():
    rng = np.random.default_rng(6)
    n = 4000
    e, nn = rng.standard_normal(n), rng.standard_normal(n)
    clean = nz.analyse_stationary(track(e, nn))
    e2 = e.copy()
    e2[[100, 900, 2500]] += [300.0, -250.0, 1000.0]
    rep = nz.analyse_stationary(track(e2, nn))
    assert rep["checks"]["n_outliers"] == 3 and "outliers" in codes(rep)
    assert rep["n_fixes"] == n - 3
    np.testing.assert_allclose(rep["std_easting_m"], clean["std_easting_m"], rtol=0.01)
    np.testing.assert_allclose(rep["spectra"]["error_psd_easting_m2_hz"],
                               clean["spectra"]["error_psd_easting_m2_hz"], rtol=0.25)
    off = nz.analyse_stationary(track(e2, nn), params=nz.NoiseParams(outlier_mad=0))
    assert off["checks"]["n_outliers"] == 0 and off["std_easting_m"] > 10


def test_rejected_and_duplicated_rows_are_not_used():
    rng = np.random.default_rng(8)
    e, nn = rng.standard_normal(3000), rng.standard_normal(3000)
    df = track(e, nn)
    df.loc[10:19, "rejected"] = True
    dup = df.iloc[[50, 51, 52]].copy()
    df = pd.concat([df, dup]).sort_values("time", kind="stable").reset_index(drop=True)
    rep = nz.analyse_stationary(df)
    assert rep["n_fixes"] == 3000 - 10
    assert rep["checks"]["n_duplicate_epochs"] == 3
    assert "duplicate_epochs" in codes(rep)


def test_schema_and_parameter_errors():
    with pytest.raises(SchemaError, match="northing"):
        nz.analyse_stationary(pd.DataFrame({"time": [], "easting": []}))
    with pytest.raises(ValueError, match="segment_s"):
        nz.NoiseParams(segment_s=0)
    with pytest.raises(ValueError, match="acceleration_stencil"):
        nz.NoiseParams(acceleration_stencil="x")


# ----------------------------------------------------------------------------- deployment / SNR
def test_deployment_snr_cutoff_where_signal_meets_noise():
    """Deployment = red motion (white noise through a 3rd-order zero-phase Butterworth at
    0.02 Hz, 20 m) plus the receiver's white error (1 m, 2 m^2/Hz).  The true spectra are
    known: Z = S + E with S = 2 * 20^2 |H|^4, so the expected cutoff is where the eq. 45
    bound of the true spectra crosses 1 (0.044 Hz).  Near the crossing the estimated ratio
    is noisy, so the estimate's confidence interval (from the spectra's) must hold the
    truth, and the first down-crossing may come early but not late."""
    from scipy.signal import butter, sosfiltfilt, sosfreqz

    rng = np.random.default_rng(12)
    n = 7200
    sos = butter(3, 0.02, fs=1.0, output="sos")
    stat = track(rng.standard_normal(n), rng.standard_normal(n))
    sig = sosfiltfilt(sos, 20 * rng.standard_normal((2, 2 * n)), axis=1)
    dep = track(sig[0] + rng.standard_normal(2 * n), sig[1] + rng.standard_normal(2 * n), drifter="D01")
    dep["segment"] = np.where(np.arange(2 * n) < n, 0, 1).astype(np.int32)
    ff = np.linspace(1e-3, 0.5, 5000)
    s_true = 2 * 20**2 * np.abs(sosfreqz(sos, worN=ff, fs=1.0)[1]) ** 4
    expect = eb.resolvable_cutoff(ff, eb.snr_bound(s_true + 2.0, 2.0, eb.fde_coefficient_velocity(ff, dt_s=1.0)))
    rep = nz.analyse_stationary(stat, deployment=dep)
    assert rep["cutoff_source"] == "deployment_snr"
    for ax in ("easting", "northing"):
        lo, hi = rep["cutoff_interval_hz"][ax]
        assert lo - 1 / 256 <= expect.cutoff_hz <= hi + 1 / 256, (lo, expect.cutoff_hz, hi)
        assert expect.cutoff_hz - 0.012 < rep[f"cutoff_{ax}_hz"] < expect.cutoff_hz + 1 / 256
    assert rep["cutoff_hz"] == min(rep["cutoff_easting_hz"], rep["cutoff_northing_hz"])
    assert rep["deployment"]["n_runs"] == 2
    # the velocity SNR is the eq. 45 bound of the two spectra
    f = rep["snr"]["frequency_hz"]
    expect = eb.snr_bound(rep["deployment"]["signal_psd_easting_m2_hz"], rep["spectra"]["error_psd_easting_m2_hz"],
                          eb.fde_coefficient_velocity(f, dt_s=1.0))
    np.testing.assert_allclose(rep["snr"]["velocity_easting"], expect)
    # the reported velocity error uses that cutoff
    ve = eb.velocity_error_std(rep["spectra"]["frequency_hz"], rep["spectra"]["error_psd_easting_m2_hz"],
                               dt_s=1.0, cutoff_hz=rep["cutoff_hz"])
    np.testing.assert_allclose(rep["velocity_error_std_m_s"]["easting"], ve)


def test_no_deployment_uses_the_fallback_cutoff():
    rng = np.random.default_rng(13)
    rep = nz.analyse_stationary(track(rng.standard_normal(3000), rng.standard_normal(3000)),
                                params=nz.NoiseParams(fallback_cutoff_hz=0.08))
    assert rep["cutoff_hz"] == 0.08 and rep["cutoff_source"] == "fallback_no_deployment"
    assert "no_deployment" in codes(rep)
    assert set(rep["velocity_error_std_m_s"]) == {"easting", "northing"}


# ----------------------------------------------------------------------------- real logs
def _adsb_frame(path):
    """The gpsd-derived CSV read with pandas directly: UTM by pyproj, 2-D from gpsd's mode."""
    from pyproj import Transformer

    d = pd.read_csv(path)
    lat, lon = d["lat"].to_numpy(), d["lon"].to_numpy()
    zone = int((lon.mean() + 180) // 6) + 1
    tr = Transformer.from_crs(4326, 32600 + zone, always_xy=True)
    e, n = tr.transform(lon, lat)
    flag = np.where(d["mode"].to_numpy() == 2, int(Flag.FIX_2D), 0).astype(np.uint32)
    return pd.DataFrame({"drifter": Path(path).stem, "time": pd.to_datetime(d["timestamp_utc"], utc=True),
                         "lat": lat, "lon": lon, "easting": e, "northing": n, "flag": flag,
                         "rejected": False})


def test_adsb_east_gives_2d_and_duplicate_warnings(external):
    rep = nz.analyse_stationary(_adsb_frame(external / "adsb-research-grid" / "east_gnss.csv"))
    c = codes(rep)
    assert {"fix_2d", "duplicate_epochs"} <= c and "static_hold" not in c
    assert rep["checks"]["n_duplicate_epochs"] == 2500
    assert rep["n_fixes"] <= 2500


def test_adsb_west_gives_static_hold_warning(external):
    rep = nz.analyse_stationary(_adsb_frame(external / "adsb-research-grid" / "west_gnss.csv"))
    c = codes(rep)
    assert {"static_hold", "duplicate_epochs"} <= c and "fix_2d" not in c
    assert rep["receivers"]["west_gnss"]["checks"]["repeat_fraction"] > 0.9


def test_adsb_through_ingest(external):
    """The same warnings when ingest (CSV reader, duplicate-epoch QC) reads both receivers."""
    from driftproc.stages.ingest import ingest

    res = ingest(sorted((external / "adsb-research-grid").glob("*.csv")))
    rep = nz.analyse_stationary(res.track)
    assert rep["n_receivers"] == 2
    msgs = " ".join(w["message"] for w in rep["warnings"])
    assert "west_gnss: " in msgs and "static hold" in msgs
    assert any(w["code"] == "fix_2d" and w["message"].startswith("east_gnss") for w in rep["warnings"])
    assert sum(w["code"] == "duplicate_epochs" for w in rep["warnings"]) == 2


@pytest.mark.parametrize("name", ["006_GPS_12Nov2020_11:36:00UTC_burst_12.dat",
                                  "006_GPS_21Sep2020_13:36:26UTC_burst_12.dat"])
def test_microswift_bench_burst(external, name):
    """4 Hz, ~8.5 min: sampled at 0.25 s, too short for the lowest frequencies, no hold/2-D/dups."""
    from driftproc.stages.ingest import ingest

    rep = nz.analyse_stationary(ingest([external / "microSWIFT" / name]).track)
    assert rep["sampling_interval_s"] == 0.25
    assert rep["spectra"]["frequency_hz"][-1] == pytest.approx(2.0)
    c = codes(rep)
    assert "short_record" in c
    assert not c & {"static_hold", "fix_2d", "duplicate_epochs"}
    assert 500 < rep["duration_s"] < 520
    assert rep["detected_resolution_arcmin"] == 1e-4


def test_f9p_log_is_clean_but_short(external):
    """gpsd's ZED-F9P capture: 655 clean 1 Hz fixes (11 min): only the short-record warning."""
    from driftproc.stages.ingest import ingest

    rep = nz.analyse_stationary(ingest([external / "gpsd" / "ublox-zed-f9p_hpg1.11.log"]).track)
    assert codes(rep) == {"short_record", "no_deployment"}
    assert rep["n_fixes"] == 655
    assert rep["detected_resolution_arcmin"] == 1e-5
    assert 0.3 < rep["std_easting_m"] < 3 and 0.3 < rep["std_northing_m"] < 3
    # the log header's surveyed location, "# Location: 45.877591500S 170.500124833E", is within
    # about one DRMS of the mean fix
    from pyproj import Geod

    _, _, d = Geod(ellps="WGS84").inv(170.500124833, -45.8775915, rep["mean_lon_deg"], rep["mean_lat_deg"])
    assert d < rep["drms_m"], (d, rep["drms_m"])


# ----------------------------------------------------------------------------- sample data
def _sample_stationary():
    log = REPO / "sample_data" / "stationary" / "stationary.nmea"
    truths = sorted((REPO / "sample_data" / "truth").glob("*stationary*.json"))
    if not log.is_file() or not truths:
        pytest.skip("sample_data/stationary not generated yet")
    return log, json.loads(truths[0].read_text())


@pytest.fixture(scope="module")
def sample_report():
    """The stationary sample log through ingest and the analysis, with its truth."""
    from driftproc.stages.ingest import ingest

    log, truth = _sample_stationary()
    tr = ingest([log]).track
    err = pd.read_parquet(REPO / "sample_data" / "truth" / "stationary_truth.parquet")
    return nz.analyse_stationary(tr), truth, err, tr


def _truth_on_used_epochs(rep, err, tr):
    used = tr.loc[~tr["rejected"], "time"]
    e = err.set_index("time").loc[pd.DatetimeIndex(used)]
    return e["gps_error_easting"].to_numpy(), e["gps_error_northing"].to_numpy()


def test_sample_stationary_statistics_match_truth(sample_report):
    """Same realisation: the statistics of the logged fixes are those of the truth error on
    the same epochs, to within the 0.0001' rounding (0.16-0.19 m steps, rms 0.05 m); and
    the truth's parameters (1.24, 1.98 m) within the sampling error of the truth file."""
    rep, truth, err, tr = sample_report
    te, tn = _truth_on_used_epochs(rep, err, tr)
    ref = nz.position_statistics(te, tn)
    assert rep["n_fixes"] == truth["fixes_logged"] == ref["n_fixes"]
    for k in ("std_easting_m", "std_northing_m", "drms_m"):
        np.testing.assert_allclose(rep[k], ref[k], atol=0.005)
    for k in ("r95_easting_m", "r95_northing_m", "r95_m", "cep50_m"):
        np.testing.assert_allclose(rep[k], ref[k], atol=0.03)
    real = truth["gps_error_std_m"]["realised_logged_after_quantisation"]
    np.testing.assert_allclose([rep["std_easting_m"], rep["std_northing_m"]], [real["easting"], real["northing"]],
                               atol=0.005)
    par = truth["gps_error_std_m"]["parameter"]
    rel_se_std = truth["gps_error_std_m"]["expected_relative_se_of_variance"] / 2
    for got, p in ((rep["std_easting_m"], par["easting"]), (rep["std_northing_m"], par["northing"])):
        assert abs(got / p - 1) < 3 * rel_se_std
    np.testing.assert_allclose(rep["mean_easting_m"] - truth["true_position"]["easting"],
                               truth["gps_error_mean_m"]["easting"], atol=0.01)
    q = geo.quantisation_m(truth["true_position"]["lat"])
    np.testing.assert_allclose([rep["quantisation_easting_m"], rep["quantisation_northing_m"]], q, rtol=1e-6)
    assert rep["detected_resolution_arcmin"] == 1e-4
    # the synthetic logger writes RMC speed 0.0: no Doppler measurement, said so rather than analysed
    assert codes(rep) == {"no_deployment", "doppler_skipped"} and rep["doppler"] is None


def test_sample_stationary_spectrum_and_velocity_error_match_truth(sample_report):
    """Error PSD vs the Welch PSD of the truth error (same epochs, no rounding): within 5 %
    on average and inside the 95 % interval of the truth's own estimate; above 0.05 Hz vs the
    model (rescale^2 x sigma^2 [(1 - f_w) AR(1, tau) + f_w white]); the velocity error std
    after the fallback 0.05 Hz filter vs sosfiltfilt + centred differences of the truth error."""
    from scipy.signal import butter, sosfiltfilt

    rep, truth, err, tr = sample_report
    sp = rep["spectra"]
    f = sp["frequency_hz"]
    ge, gn = err["gps_error_easting"].to_numpy(), err["gps_error_northing"].to_numpy()
    gps = truth["parameters"]["gps"]
    phi = np.exp(-1.0 / gps["tau_s"])
    for ax, g in (("easting", ge), ("northing", gn)):
        ref = eb.welch_psd(g - g.mean(), fs_hz=1.0, nperseg=rep["welch"]["nperseg"])
        np.testing.assert_allclose(ref.frequency_hz, f)
        ratio = sp[f"error_psd_{ax}_m2_hz"] / ref.psd
        assert abs(np.mean(ratio) - 1) < 0.05, np.mean(ratio)
        inside = (ref.ci_low <= sp[f"error_psd_{ax}_m2_hz"]) & (sp[f"error_psd_{ax}_m2_hz"] <= ref.ci_high)
        assert inside.mean() > 0.97
        s = gps[f"std_{ax}_m"] * truth["gps_error_std_m"]["rescale_factor"][ax]
        fw = gps["white_fraction"]
        model = s**2 * ((1 - fw) * ar1_psd(f, sigma=1.0, phi=phi, dt_s=1.0) + fw * 2.0)
        hi = f > 0.05
        lo_ci, hi_ci = sp[f"error_ci_low_{ax}_m2_hz"][hi], sp[f"error_ci_high_{ax}_m2_hz"][hi]
        assert ((lo_ci <= model[hi]) & (model[hi] <= hi_ci)).mean() > 0.85
        # velocity error after the 5th-order zero-phase filter at the reported cutoff
        y = sosfiltfilt(butter(5, rep["cutoff_hz"], fs=1.0, output="sos"), g)
        u = (y[2:] - y[:-2]) / 2.0
        np.testing.assert_allclose(rep["velocity_error_std_m_s"][ax], u[300:-300].std(), rtol=0.03)
        raw = (g[2:] - g[:-2]) / 2.0
        np.testing.assert_allclose(rep["velocity_error_std_unfiltered_m_s"][ax], raw.std(), rtol=0.02)


def test_sample_stationary_allan_deviation_matches_truth(sample_report):
    rep, truth, err, tr = sample_report
    for ax in ("easting", "northing"):
        ref = eb.allan_deviation(err[f"gps_error_{ax}"].to_numpy(), fs_hz=1.0)
        m = ref["tau_s"] <= 512
        np.testing.assert_allclose(rep["allan"]["tau_s"][m], ref["tau_s"][m])
        np.testing.assert_allclose(rep["allan"][f"adev_{ax}_m"][m], ref["adev_m"][m], rtol=0.03)


def test_deployment_below_error_has_no_cutoff():
    """A 'deployment' quieter than the stationary error: R < 1 from the lowest frequency, so
    cutoff_hz is None (JSON null) with a no_cutoff warning, and the velocity error is unfiltered."""
    rng = np.random.default_rng(14)
    stat = track(2 * rng.standard_normal(4000), 2 * rng.standard_normal(4000))
    dep = track(0.5 * rng.standard_normal(4000), 0.5 * rng.standard_normal(4000), drifter="D01")
    rep = nz.analyse_stationary(stat, deployment=dep)
    assert rep["cutoff_hz"] is None and "no_cutoff" in codes(rep)
    assert rep["filter"]["cutoff_hz"] is None
    assert rep["velocity_error_std_m_s"] == rep["velocity_error_std_unfiltered_m_s"]


@settings(max_examples=60, deadline=None)
@given(
    steps=st.lists(st.sampled_from([1, 1, 1, 2, 3, 5, 12, 40]), min_size=2, max_size=80),
    max_fill=st.sampled_from([0.0, 2.0, 10.0]),
)
def test_regular_runs_keep_every_real_sample(steps, max_fill):
    """Property: every real sample appears unchanged at its own grid time, runs are strictly
    regular, and filled epochs are only ever inside gaps no longer than max_fill_s."""
    t = np.cumsum([0] + steps).astype(float)
    x = np.sin(t) * 10
    runs = nz.regular_runs(t, [x], dt_s=1.0, max_fill_s=max_fill)
    grid_t = np.concatenate([r["time_s"] for r in runs])
    grid_x = np.concatenate([r["values"][0] for r in runs])
    assert np.all(np.diff(grid_t) > 0)
    for r in runs:
        np.testing.assert_allclose(np.diff(r["time_s"]), 1.0)
    pos = np.searchsorted(grid_t, t)
    np.testing.assert_array_equal(grid_t[pos], t)
    np.testing.assert_array_equal(grid_x[pos], x)
    assert sum(r["n_filled"] for r in runs) == grid_t.size - t.size
    gaps = np.diff(t) - 1
    assert grid_t.size - t.size == int(gaps[gaps <= max_fill].sum())


# ----------------------------------------------------------------------------- Doppler velocity error
def test_doppler_error_of_a_still_receiver_white_noise():
    """A still receiver whose Doppler velocity has white noise of 3 cm/s per axis (truth: zero velocity).

    Measured: std 0.03 m/s and a flat spectrum 2 sigma^2 dt; the positions' velocity error (1 m white
    position noise, centred differences) is sigma_x / (sqrt(2) dt) = 0.71 m/s unfiltered.  The
    spectra 2 sigma_x^2 sin^2(2 pi f dt) / dt and 2 sigma_d^2 dt cross at
    f_x = asin(sigma_d dt / sigma_x) / (2 pi dt) = 0.00478 Hz.
    """
    rng = np.random.default_rng(4)
    n, sd = 4096, 0.03
    e, nn = rng.standard_normal(n), rng.standard_normal(n)
    df = track(380000.0 + e, 6460000.0 + nn)
    ue, vn = sd * rng.standard_normal(n), sd * rng.standard_normal(n)
    df["sog"], df["cog"] = np.hypot(ue, vn), np.degrees(np.arctan2(ue, vn)) % 360
    rep = nz.analyse_stationary(df)
    dp = rep["doppler"]
    np.testing.assert_allclose([dp["std_east_m_s"], dp["std_north_m_s"]], sd, rtol=0.05)
    np.testing.assert_allclose([dp["mean_east_m_s"], dp["mean_north_m_s"]], 0.0, atol=3 * sd / np.sqrt(n))
    psd = dp["spectra"]["doppler_psd_east_m2_s2_hz"]
    np.testing.assert_allclose(np.median(psd), 2 * sd**2, rtol=0.1)
    unf = dp["velocity_error_std_unfiltered_m_s"]
    np.testing.assert_allclose(unf["positions"]["east"], 1 / np.sqrt(2), rtol=0.1)
    np.testing.assert_allclose(unf["doppler"]["east"], sd, rtol=0.1)
    np.testing.assert_allclose(dp["crossover_hz"], np.arcsin(sd) / (2 * np.pi), rtol=0.2)
    by = dp["velocity_error_std_by_cutoff_m_s"]
    assert all(d < p for d, p in zip(by["doppler_east"], by["positions_east"]))
    assert dp["fields"]["R1"] == {"fields": ["sog/cog"], "samples": n, "rate_hz": 1.0}


def test_doppler_fields_absent_or_all_zero():
    rng = np.random.default_rng(5)
    df = track(380000.0 + rng.standard_normal(2000), 6460000.0 + rng.standard_normal(2000))
    assert nz.analyse_stationary(df)["doppler"] is None  # no Doppler fields at all
    df["sog"], df["cog"] = 0.0, 0.0
    rep = nz.analyse_stationary(df)
    assert rep["doppler"] is None and "doppler_skipped" in codes(rep)


MICROSWIFT = REPO.parent / "shared" / "external" / "microSWIFT"


@pytest.mark.skipif(not MICROSWIFT.exists(), reason="../shared/external/microSWIFT not present")
def test_doppler_error_of_the_microswift_bench_burst():
    """Real 4 Hz u-blox bench burst (3-5 satellites): the RMC speed/course is the velocity error.

    Independent check: its variance equals the integral of its measured spectrum, and it is far
    smaller than the velocity error that differencing these (17 m scatter) positions would leave.
    """
    from driftproc.stages.ingest import ingest

    res = ingest([MICROSWIFT / "006_GPS_21Sep2020_13:36:26UTC_burst_12.dat"])
    rep = nz.analyse_stationary(res.track)
    dp = rep["doppler"]
    assert dp["fields"][next(iter(dp["fields"]))]["rate_hz"] == pytest.approx(4.0)
    unf = dp["velocity_error_std_unfiltered_m_s"]
    for ax in ("east", "north"):
        assert unf["doppler"][ax] < 0.5 * unf["positions"][ax]
        assert 0.1 < dp[f"std_{ax}_m_s"] < 0.4
    assert 0.002 < dp["crossover_hz"] < 0.02


def test_doppler_cutoff_with_a_wave_deployment():
    """With a deployment in a random sea (driftproc.synth.random_waves, 1 Hz), a receiver with 1 m
    position noise resolves only the lowest frequencies by differencing, while 3 cm/s Doppler noise
    stays below the orbital-velocity signal over the whole band: its cutoff is the highest frequency.
    """
    from driftproc.stages.gaps import fill_gaps
    from driftproc.synth.random_waves import RandomWaveConfig, simulate_wave_drifters

    rng = np.random.default_rng(4)
    n, sd = 4096, 0.03
    df = track(380000.0 + rng.standard_normal(n), 6460000.0 + rng.standard_normal(n))
    ue, vn = sd * rng.standard_normal(n), sd * rng.standard_normal(n)
    df["sog"], df["cog"] = np.hypot(ue, vn), np.degrees(np.arctan2(ue, vn)) % 360
    tab, _ = simulate_wave_drifters(RandomWaveConfig(duration_s=2048.0), n_drifters=1, seed=2)
    dep = fill_gaps(tab)
    dep = dep[0] if isinstance(dep, tuple) else dep
    rep = nz.analyse_stationary(df, deployment=dep)
    assert rep["cutoff_hz"] < 0.05
    assert rep["doppler"]["cutoff_doppler_hz"] == pytest.approx(0.5)
    assert rep["doppler"]["cutoff_doppler_rule"] == "never_below"
