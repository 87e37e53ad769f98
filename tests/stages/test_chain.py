"""End-to-end accuracy of the chain on the sample data's truth (issue 3, "Accuracy").

The allowed velocity error is computed, not assumed: the truth's GPS error model
(a first-order Gauss-Markov process plus white noise, per axis) has the
discrete-time spectrum ``S(f)``; the chain maps it to a velocity error of
``sigma_u^2 = int S |H|^4 |D|^2 df`` (``driftproc.analysis.error_budget.velocity_error_std``).  With the
paper's stationary-test error (1.24 m E, 1.98 m N, tau 90 s, 10 % white) and the
default 0.05 Hz, order-5 filter that is 0.055 m/s east and 0.088 m/s north.
Two real motions are not in the truth's wave-averaged current and pass to the
drifter velocity: the infragravity orbital velocity (periods > 20 s, kept by the
filter, recorded by the truth as ``u_ig``) and the leakage of sea-swell orbital
velocity through the filter's stop band.  Their variances are added.
"""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest

from driftproc.analysis.error_budget import velocity_error_std
from driftproc.stages.chain import process
from driftproc.stages.filter import butter_sos

FS = 1.0


def gps_velocity_std(gps: dict, axis: str, *, cutoff_hz=0.05, order=5) -> float:
    """sigma_u (m/s) that the truth's GPS error model leaves after the chain."""
    f = np.linspace(1e-6, FS / 2, 100001)
    w = 2 * np.pi * f / FS
    sigma = gps[f"std_{axis}_m"]
    phi = np.exp(-1.0 / (FS * gps["tau_s"]))
    fw = gps["white_fraction"]
    # one-sided spectrum of sigma*(sqrt(1-fw) AR(1) + sqrt(fw) white), unit-variance AR(1) with coefficient phi
    S = 2.0 / FS * sigma**2 * ((1 - fw) * (1 - phi**2) / np.abs(1 - phi * np.exp(-1j * w)) ** 2 + fw)
    np.testing.assert_allclose(np.trapezoid(S, f) if hasattr(np, "trapezoid") else np.trapz(S, f), sigma**2, rtol=2e-3)
    return velocity_error_std(f, S, dt_s=1.0 / FS, cutoff_hz=cutoff_hz, order=order)


def orbital_leak_var(waves: dict, bearing_deg: float, cutoff_hz=0.05, order=5):
    """Variance (m^2/s^2) of sea-swell orbital velocity left after the filter, east and north."""
    from scipy import signal

    T = np.asarray(waves["period_s"])
    a = np.asarray(waves["velocity_amplitude_m_s"])
    ig = np.asarray(waves["infragravity"], bool)
    ang = np.deg2rad(np.asarray(waves["direction_from_shore_normal_deg"]))
    _, h = signal.sosfreqz(butter_sos(cutoff_hz=cutoff_hz, fs_hz=FS, order=order), worN=1.0 / T[~ig], fs=FS)
    g = np.abs(h) ** 2 * np.sinc(2.0 / T[~ig])  # filter, then centred-difference gain sin(w)/w
    b = np.deg2rad(bearing_deg)
    # local direction (cos ang, sin ang) in (x, y) -> east, north
    de = np.cos(ang[~ig]) * np.sin(b) - np.sin(ang[~ig]) * np.cos(b)
    dn = np.cos(ang[~ig]) * np.cos(b) + np.sin(ang[~ig]) * np.sin(b)
    v = 0.5 * (a[~ig] * g) ** 2
    return float(np.sum(v * de**2)), float(np.sum(v * dn**2))


@pytest.fixture(scope="module")
def citybeach(sample_data):
    from driftproc.stages.ingest import ingest

    info = json.loads((sample_data / "truth" / "citybeach_truth.json").read_text())
    fr = info["frame"]
    frame = {"origin_lat": fr["origin_lat"], "origin_lon": fr["origin_lon"],
             "shore_normal_deg": info["shore_normal_bearing_deg"]}
    res = ingest([sample_data / "deployments" / "citybeach"], config={"frame": frame})
    out = process(res.track, meta=res.meta)
    truth = pd.read_parquet(sample_data / "truth" / "citybeach_truth.parquet")
    return info, res, out, truth


def _merge(df, truth):
    cols = ["drifter", "time", "u_true", "v_true", "u_ig", "v_ig", "surfing", "logged"]
    t = truth[cols].rename(columns={"surfing": "surfing_true"})
    m = df.merge(t, on=["drifter", "time"], how="left", validate="one_to_one")
    assert m["u_true"].notna().all(), "every processed sample must be a truth epoch"
    return m


def test_velocity_rms_error_is_what_gps_noise_allows(citybeach):
    info, _, out, truth = citybeach
    m = _merge(out["velocity"], truth)
    ok = np.isfinite(m["u"].to_numpy()) & ~m["edge"].to_numpy()
    assert ok.sum() > 0.8 * len(truth)  # most of the deployment has a velocity outside edge zones
    gps = info["parameters"]["gps"]
    leak_e, leak_n = orbital_leak_var(info["wave_components"], info["shore_normal_bearing_deg"])
    for comp, axis, ig, leak in (("u", "easting", "u_ig", leak_e), ("v", "northing", "v_ig", leak_n)):
        sig_gps = gps_velocity_std(gps, axis)
        err = (m[comp] - m[f"{comp}_true"]).to_numpy()[ok]
        ig_var = float(np.mean(m[ig].to_numpy()[ok] ** 2))
        allowed = np.sqrt(sig_gps**2 + ig_var + leak)
        rms = float(np.sqrt(np.mean(err**2)))
        # the GPS part alone (infragravity motion removed) matches the analytic figure
        rms_gps = float(np.sqrt(np.mean((err - m[ig].to_numpy()[ok]) ** 2)))
        print(f"{comp}: rms {rms:.4f} m/s, allowed {allowed:.4f} (gps {sig_gps:.4f}, ig {np.sqrt(ig_var):.4f}, "
              f"leak {np.sqrt(leak):.4f}); gps part {rms_gps:.4f}")
        assert rms <= 1.15 * allowed
        np.testing.assert_allclose(rms_gps, np.sqrt(sig_gps**2 + leak), rtol=0.15)
    # the analytic figures themselves (docs/processing.md quotes them)
    np.testing.assert_allclose([gps_velocity_std(gps, "easting"), gps_velocity_std(gps, "northing")],
                               [0.0551, 0.0880], atol=5e-4)


def test_surfing_seconds_rejected(citybeach):
    _, _, out, truth = citybeach
    m = _merge(out["surfing"], truth)
    flagged = m["surfing"].to_numpy()
    true_s = m["surfing_true"].to_numpy(bool)
    logged = m["logged"].to_numpy(bool)
    n_logged_true = int((truth["surfing"].to_numpy(bool) & truth["logged"].to_numpy(bool)).sum())
    # the logged surfing seconds are rows of the surfing table (QC may reject a few), >= 90 % rejected
    assert (true_s & logged).sum() >= 0.95 * n_logged_true > 0
    assert flagged[true_s & logged].mean() >= 0.90
    assert flagged[~true_s].mean() <= 0.01
    # rejected samples carry no position downstream
    v = _merge(out["velocity"], truth)
    assert v.loc[v["surfing"], "u"].isna().all()


def test_nothing_interpolated_across_a_long_gap(citybeach):
    _, res, out, _ = citybeach
    g = out["gaps"]
    max_gap = out["meta"]["gaps"].history[-1]["parameters"]["max_gap_s"]
    tr = res.track[~res.track["rejected"]]
    n_long = 0
    for d, fixes in tr.groupby("drifter"):
        t0 = fixes["time"].iloc[0]
        tf = (fixes["time"] - t0).dt.total_seconds().round().astype(int).to_numpy()
        rows = g[g["drifter"] == d]
        tg = (rows["time"] - t0).dt.total_seconds().round().astype(int).to_numpy()
        interp = rows["interpolated"].to_numpy()
        hole = np.diff(tf) - 1
        for a, h in zip(tf[:-1], hole):
            inside = (tg > a) & (tg <= a + h)
            if h > max_gap:
                n_long += 1
                assert not inside.any(), f"{d}: {h} s gap after t0+{a} s was (partly) filled"
            elif h > 0:
                assert inside.sum() == h and interp[inside].all()
    assert n_long >= 3  # the sample data has dropouts longer than 10 s


def test_provenance_chain_and_frame(citybeach):
    _, _, out, _ = citybeach
    meta = out["meta"]["velocity"]
    assert meta.stages == ["ingest", "gaps", "surfing", "filter", "velocity"]
    assert meta.frame["shore_normal_deg"] == 90.0
    v = out["velocity"]
    assert {"u_cross", "u_long"} <= set(v.columns)
    np.testing.assert_allclose(v["u_cross"].dropna(), v["u"].dropna(), atol=1e-12)  # onshore = east


def test_second_deployment_with_an_oblique_shore_and_no_config(sample_data):
    """citybeach_b: onshore bearing 85 degrees.  With the frame, u_cross/u_long match the truth
    rotated into the simulator's frame; without any config the chain still meets the accuracy."""
    from driftproc.stages.frame import velocity_to_local
    from driftproc.stages.ingest import ingest

    info = json.loads((sample_data / "truth" / "citybeach_b_truth.json").read_text())
    b = info["shore_normal_bearing_deg"]
    assert b != 90.0
    fr = info["frame"]
    truth = pd.read_parquet(sample_data / "truth" / "citybeach_b_truth.parquet")
    gps = info["parameters"]["gps"]
    allowed = np.hypot(gps_velocity_std(gps, "easting"), gps_velocity_std(gps, "northing"))
    for frame in ({"origin_lat": fr["origin_lat"], "origin_lon": fr["origin_lon"], "shore_normal_deg": b}, None):
        res = ingest([sample_data / "deployments" / "citybeach_b"], config={"frame": frame} if frame else None)
        out = process(res.track, meta=res.meta)
        m = _merge(out["velocity"], truth)
        ok = np.isfinite(m["u"].to_numpy()) & ~m["edge"].to_numpy()
        eu = (m["u"] - m["u_true"] - m["u_ig"]).to_numpy()[ok]
        ev = (m["v"] - m["v_true"] - m["v_ig"]).to_numpy()[ok]
        assert np.sqrt(np.mean(eu**2 + ev**2)) <= 1.25 * allowed
        s = _merge(out["surfing"], truth)
        true_s = s["surfing_true"].to_numpy(bool) & s["logged"].to_numpy(bool)
        assert s["surfing"].to_numpy()[true_s].mean() >= 0.9
        assert s["surfing"].to_numpy()[~s["surfing_true"].to_numpy(bool)].mean() <= 0.01
        if frame:
            uc, ul = velocity_to_local(m["u_true"] + m["u_ig"], m["v_true"] + m["v_ig"], shore_normal_deg=b)
            ec = (m["u_cross"] - uc).to_numpy()[ok]
            el = (m["u_long"] - ul).to_numpy()[ok]
            # the rotation preserves the error: same total RMS in the local frame
            np.testing.assert_allclose(np.mean(ec**2 + el**2), np.mean(eu**2 + ev**2), rtol=1e-9)
            # and x/y from ingest agree with the truth's mean position in the local frame to GPS accuracy
            mx = s.merge(truth[["drifter", "time", "x_mean", "y_mean"]], on=["drifter", "time"])
            okx = mx["segment"].to_numpy() >= 0
            assert np.sqrt(np.mean((mx["x"] - mx["x_mean"]).to_numpy()[okx] ** 2)) < 4.0
        else:
            assert "u_cross" not in out["velocity"].columns
