"""Dispersion, diffusivity, T_L, FSLE and the GPS-noise floor (driftproc.analysis.dispersion)."""

from __future__ import annotations

import logging

import numpy as np
import pandas as pd
import pytest

from driftproc.analysis.dispersion import dispersion_from_velocity, noise_floor_from_report
from driftproc.stages.chain import process
from driftproc.synth.analysis_truth import ou_tracks, stationary_noise_report
from driftproc.synth.gps_error import GpsErrorModel

T0 = pd.Timestamp("2026-01-01", tz="UTC")
SIGMA, TL = 0.1, 60.0
CUTOFF, ORDER = 0.05, 5  # the chain's default low-pass


def filtered_t_l(sigma, t_l, fc=CUTOFF, order=ORDER):
    """T_L of an OU velocity after the zero-phase Butterworth: K is unchanged (the spectrum at f = 0),
    the variance drops to int S G^2 df, so T_L' = K / sigma'^2.  S(f) = 4 sigma^2 T / (1 + (2 pi f T)^2)."""
    f = np.linspace(0, 0.5, 200001)
    S = 4 * sigma**2 * t_l / (1 + (2 * np.pi * f * t_l) ** 2)
    G2 = (1 / (1 + (f / fc) ** (2 * order))) ** 2
    # the part of the OU variance above 0.5 Hz (aliased at 1 Hz) is kept: compare with the discrete
    # AR(1) process whose variance is sigma^2 exactly
    var_f = np.trapezoid(S * G2, f) / np.trapezoid(S, f) * sigma**2
    return sigma**2 * t_l / var_f


@pytest.fixture(scope="module")
def ou_clean():
    tt = ou_tracks(40, 3600, sigma_m_s=SIGMA, t_l_s=TL, seed=3)
    return tt, process(tt.track, meta=tt.meta)["velocity"]


@pytest.fixture(scope="module")
def ou_noisy():
    tt = ou_tracks(40, 3600, sigma_m_s=SIGMA, t_l_s=TL, seed=3, gps=GpsErrorModel())
    return tt, process(tt.track, meta=tt.meta)["velocity"]


@pytest.fixture(scope="module")
def noise_report():
    """`driftproc noise` of a 2-h stationary receiver with the same GPS error model (an independent record)."""
    return stationary_noise_report(7200, seed=11)


def _inside(v, ci):
    return ci[0] <= v <= ci[1]


def test_ou_without_noise_recovers_k_and_t_l(ou_clean):
    """K = sigma^2 T_L = 0.6 m^2/s and T_L (60 s; 62 s after the 0.05 Hz filter) within their 95 % CIs.

    One fixed seed: a 95 % interval misses about one time in twenty; over seeds 0-11 (no chain) the
    coverage measured was 11/12 for both K and T_L.
    """
    tt, vel = ou_clean
    res = dispersion_from_velocity(vel, local_frame=tt.meta.frame)
    assert res.components == ("cross_shore", "longshore")
    tl_true = filtered_t_l(SIGMA, TL)
    assert 61.0 < tl_true < 63.0
    for comp in res.components:
        a = res.absolute[comp]
        assert _inside(tt.truth["K_m2_s"], a["K_ci"]), (comp, a["K"], a["K_ci"])
        assert _inside(tl_true, a["T_L_ci"]), (comp, a["T_L"], a["T_L_ci"])
        # the intervals say something: narrower than the value itself
        assert a["K_ci"][1] - a["K_ci"][0] < a["K"] and a["T_L_ci"][1] - a["T_L_ci"][0] < 0.5 * a["T_L"]
        # D^2 follows the OU curve 2 sigma^2 T (tau - T (1 - e^{-tau/T})) at tau = 600 s within three
        # standard errors of a variance of 40 values, D^2 sqrt(2/39) (23 % each)
        lag = np.asarray(a["lag_s"])
        i = int(np.argmin(np.abs(lag - 600.0)))
        d2_true = 2 * SIGMA**2 * TL * (lag[i] - TL * (1 - np.exp(-lag[i] / TL)))
        np.testing.assert_allclose(a["D2_m2"][i], d2_true, rtol=3 * np.sqrt(2 / 39))
        assert a["autocorr"][0] == pytest.approx(1.0)


def test_ou_with_gps_noise_needs_the_noise_correction(ou_noisy, noise_report):
    """With the paper's GPS error (1.24/1.98 m, Gauss-Markov 90 s) the velocity noise (~0.06-0.09 m/s
    after the filter) inflates the variance and shortens T_L; subtracting the noise floor of an
    independent stationary test brings K and T_L back inside their intervals."""
    tt, vel = ou_noisy
    tl_true = filtered_t_l(SIGMA, TL)
    raw = dispersion_from_velocity(vel, local_frame=tt.meta.frame)
    cor = dispersion_from_velocity(vel, local_frame=tt.meta.frame, noise_report=noise_report,
                                   filter_cutoff_hz=CUTOFF, filter_order=ORDER)
    for comp in raw.components:
        r, c = raw.absolute[comp], cor.absolute[comp]
        assert not _inside(tl_true, r["T_L_ci"]) and r["T_L_ci"][1] < tl_true, (comp, r["T_L_ci"])
        assert r["sigma2_m2_s2"] > 1.15 * SIGMA**2
        assert _inside(tl_true, c["T_L_ci"]), (comp, c["T_L"], c["T_L_ci"])
        assert _inside(tt.truth["K_m2_s"], c["K_ci"]), (comp, c["K"], c["K_ci"])
        # velocity variance back near the filtered OU variance; the noise report is another 2-h record,
        # whose noise variance differs from the drifters' realisation by ~15 % (gps_error docstring)
        np.testing.assert_allclose(c["sigma2_m2_s2"], SIGMA**2 * TL / tl_true, rtol=0.2)
        var_f = SIGMA**2 * TL / tl_true
        assert abs(c["sigma2_m2_s2"] - var_f) < abs(r["sigma2_m2_s2"] - var_f) / 2
        # the constant 2 sigma_e^2 is removed from D^2 at long lags
        assert np.nanmean(np.asarray(c["D2_raw_m2"][-50:]) - np.asarray(c["D2_m2"][-50:])) > 2.0
        assert c["noise_dominated"][1] and not c["noise_dominated"][-1]
    assert cor.noise["pair_separation_noise_rms_m"] == pytest.approx(
        np.sqrt(2 * sum(v["position_noise_std_m"] ** 2 for k, v in cor.noise.items()
                        if k in ("cross_shore", "longshore"))))


def test_noise_floor_matches_the_noise_reports_velocity_error(noise_report):
    """The velocity-noise variance integrated here equals the one analysis.noise reports (same spectrum,
    same filter, computed by other code), per UTM axis, within 5 %."""
    nf = noise_floor_from_report(noise_report, cutoff_hz=CUTOFF, order=ORDER, dt_s=1.0)
    for ax in ("easting", "northing"):
        np.testing.assert_allclose(np.sqrt(nf.cov_vel[ax][0]), noise_report["velocity_error_std_m_s"][ax],
                                   rtol=0.05)
        # filtered position noise: below the raw std, above half of it (most GPS error is slow)
        assert 0.5 * noise_report[f"std_{ax}_m"] < np.sqrt(nf.var_pos[ax]) <= noise_report[f"std_{ax}_m"] * 1.001


def test_noise_floor_rotation_into_the_shore_frame(noise_report):
    """Onshore bearing 90 degrees: cross-shore is easting; 0 degrees: cross-shore is northing."""
    e = noise_floor_from_report(noise_report, cutoff_hz=CUTOFF)
    l90 = noise_floor_from_report(noise_report, components=("cross_shore", "longshore"), shore_normal_deg=90.0,
                                  cutoff_hz=CUTOFF)
    l0 = noise_floor_from_report(noise_report, components=("cross_shore", "longshore"), shore_normal_deg=0.0,
                                 cutoff_hz=CUTOFF)
    np.testing.assert_allclose(l90.cov_pos["cross_shore"], e.cov_pos["easting"])
    np.testing.assert_allclose(l0.cov_pos["cross_shore"], e.cov_pos["northing"])
    np.testing.assert_allclose(l0.cov_vel["longshore"], e.cov_vel["easting"])


def _strain_table(lam=0.01, n=600, n_drifters=12):
    """Drifters on a line in a pure strain u = lam x: every separation grows as r0 e^{lam t}."""
    t = np.arange(n, dtype=float)
    x0 = 1.0 + 0.35 * np.arange(n_drifters)
    rows = []
    for k, xx in enumerate(x0):
        x = xx * np.exp(lam * t)
        rows.append(pd.DataFrame({"drifter": f"D{k:02d}", "time": T0 + pd.to_timedelta(t, unit="s"),
                                  "easting": x, "northing": 0.0, "u": lam * x, "v": 0.0}))
    return pd.concat(rows, ignore_index=True), x0


def test_fsle_and_pair_dispersion_of_exponential_separation():
    """FSLE = lam at every scale; <|r|^2>(tau) = <r0^2> e^{2 lam tau} per separation class."""
    lam = 0.01
    df, x0 = _strain_table(lam)
    res = dispersion_from_velocity(df, frame="utm", separation_classes_m=(0.0, 1.0, 2.0, 4.0), min_pairs=3,
                                   n_boot=20)
    f = res.relative["fsle"]
    good = np.asarray(f["n_pairs"]) >= 5
    assert good.sum() >= 5
    # first passages are resolved to one sample (1 s) of ln(sqrt 2)/lam = 35 s between scales
    np.testing.assert_allclose(np.asarray(f["lambda_per_s"])[good], lam, rtol=0.04)
    r0 = np.abs(x0[:, None] - x0[None, :])[np.triu_indices(x0.size, 1)]
    for c in res.relative["classes"].values():
        lo, hi = c["r0_range_m"]
        sel = (r0 >= lo) & (r0 < hi)
        assert c["n_pairs"] == sel.sum()
        if c["reason"] is None:
            lag = np.asarray(c["lag_s"])
            np.testing.assert_allclose(c["D2_m2"], np.mean(r0[sel] ** 2) * np.exp(2 * lam * lag), rtol=1e-9)
            # K_rel = 1/4 d<|r|^2>/dtau
            i = lag.size // 2
            np.testing.assert_allclose(c["K_of_lag"][i], 0.5 * lam * np.mean(r0[sel] ** 2) * np.exp(2 * lam * lag[i]),
                                       rtol=1e-3)


def test_pair_noise_term_is_subtracted(noise_report):
    df, _ = _strain_table()
    a = dispersion_from_velocity(df, frame="utm", separation_classes_m=(0.0, 2.0, 4.0), min_pairs=3, n_boot=20)
    b = dispersion_from_velocity(df, frame="utm", separation_classes_m=(0.0, 2.0, 4.0), min_pairs=3, n_boot=20,
                                 noise_report=noise_report, filter_cutoff_hz=CUTOFF)
    term = b.relative["noise_term_m2"]
    nf = noise_floor_from_report(noise_report, cutoff_hz=CUTOFF)
    np.testing.assert_allclose(term, 2 * (nf.var_pos["easting"] + nf.var_pos["northing"]))
    for lab in a.relative["classes"]:
        np.testing.assert_allclose(np.asarray(b.relative["classes"][lab]["D2_m2"]),
                                   np.asarray(a.relative["classes"][lab]["D2_m2"]) - term)
        assert b.relative["classes"][lab]["noise_dominated"][0]
    assert np.asarray(b.relative["fsle"]["noise_dominated"])[0]


def test_too_few_drifters_and_pairs_warn_and_give_nan(caplog):
    rng = np.random.default_rng(0)
    t = T0 + pd.to_timedelta(np.arange(300), unit="s")
    rows = [pd.DataFrame({"drifter": f"D{k}", "time": t, "easting": np.cumsum(rng.standard_normal(300)),
                          "northing": 100.0 * k, "u": rng.standard_normal(300), "v": 0.0}) for k in range(3)]
    with caplog.at_level(logging.WARNING):
        res = dispersion_from_velocity(pd.concat(rows, ignore_index=True), frame="utm", n_boot=20)
    for comp in ("easting", "northing"):
        a = res.absolute[comp]
        assert np.isnan(a["K"]) and np.isnan(a["T_L"]) and "too few drifters: 3 < 5" in a["reason"]
    assert all(c["reason"] and "too few pairs" in c["reason"] for c in res.relative["classes"].values())
    assert np.isnan(np.asarray(res.relative["fsle"]["lambda_per_s"], float)).all()
    codes = {w["code"] for w in res.warnings}
    assert {"too_few_pairs", "too_few_pairs_in_class", "absolute_easting", "absolute_northing"} <= codes
    assert "too few drifters: 3 < 5; K and T_L are NaN" in caplog.text
    assert "fewer than 5 pairs in initial-separation class(es) 0-5 m (0)" in caplog.text
    assert caplog.text.count("initial-separation class") == 1  # one warning, not one per class


def test_bad_arguments():
    df, _ = _strain_table(n=50, n_drifters=3)
    with pytest.raises(ValueError, match="separation classes"):
        dispersion_from_velocity(df, frame="utm", separation_classes_m=(5.0, 1.0))
    with pytest.raises(ValueError, match="fsle_alpha"):
        dispersion_from_velocity(df, frame="utm", fsle_alpha=1.0)
    with pytest.raises(ValueError, match="error spectra"):
        dispersion_from_velocity(df, frame="utm", noise_report={"std_easting_m": 1.0})
