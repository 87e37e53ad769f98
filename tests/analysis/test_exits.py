"""Surfzone exits (driftproc.analysis.exits) against a known exit process."""

from __future__ import annotations

import logging

import numpy as np
import pandas as pd
import pytest
from scipy import stats

from driftproc.analysis.exits import exits_from_velocity, kaplan_meier, poisson_rate_ci, read_edge_line
from driftproc.errors import SchemaError
from driftproc.stages.chain import process
from driftproc.synth.analysis_truth import exit_tracks

T0 = pd.Timestamp("2026-01-01", tz="UTC")
RATE = 0.5  # per hour


@pytest.fixture(scope="module")
def known():
    """40 drifters, exponential stays (0.5/h), records ending after 0.5-2 h (censoring), GPS error, chain."""
    tt = exit_tracks(40, rate_per_h=RATE, edge_m=100.0, record_h=(0.5, 2.0), seed=4)
    return tt, process(tt.track, meta=tt.meta)["velocity"]


def test_known_exit_process_recovered(known):
    tt, vel = known
    r = exits_from_velocity(vel, edge_m=100.0, local_frame=tt.meta.frame)
    s = r.summary
    # every exit found, none invented (GPS noise of ~2 m and wave-free tracks: no flicker)
    assert s["n_exits"] == tt.truth["n_exits"] > 5
    # exposure: the true stay times (exit time or censoring), to a few seconds per drifter
    np.testing.assert_allclose(s["drifter_hours"], tt.truth["drifter_hours"], atol=40 * 30 / 3600)
    lo, hi = s["exit_rate_ci"]
    assert lo < RATE < hi, (s["exit_rate_per_h"], s["exit_rate_ci"])
    assert s["n_censored"] == 40 - tt.truth["n_exits"]
    # exits happen at the edge's true times
    ev = r.events.sort_values("drifter")
    t_true = tt.truth["exit_time_s"][tt.truth["exits"]]
    np.testing.assert_allclose(np.sort(ev["time_s"].to_numpy()), np.sort(t_true), atol=15.0)
    # how fast: the synthetic drifters leave at 0.4 m/s and are recovered 300 s later (~120 m out)
    np.testing.assert_allclose(ev["offshore_speed_m_s"].median(), 0.4, rtol=0.1)
    np.testing.assert_allclose(s["median_max_offshore_m"], 120.0, rtol=0.1)


def test_retention_curve_band_holds_the_true_survival(known):
    tt, vel = known
    r = exits_from_velocity(vel, edge_m=100.0, local_frame=tt.meta.frame)
    ret = r.retention
    t = np.asarray(ret["time_s"])
    for th in (0.25, 0.5, 1.0):
        i = np.searchsorted(t, th * 3600, side="right") - 1
        assert ret["low"][i] <= np.exp(-RATE * th) <= ret["high"][i], th


def test_kaplan_meier_of_a_large_censored_exponential_sample():
    rng = np.random.default_rng(1)
    T = rng.exponential(2.0, 3000)
    C = rng.uniform(0.5, 4.0, 3000)
    t, S, lo, hi = kaplan_meier(np.minimum(T, C), T < C)
    for q in (0.5, 1.0, 2.0, 3.0):
        i = np.searchsorted(t, q, side="right") - 1
        assert lo[i] <= np.exp(-q / 2.0) <= hi[i]
        assert hi[i] - lo[i] < 0.06
    # the censored exponential's MLE is events / exposure
    n, expo = int((T < C).sum()), float(np.minimum(T, C).sum())
    lo_r, hi_r = poisson_rate_ci(n, expo)
    assert lo_r < 0.5 < hi_r


def test_poisson_interval_known_values():
    """Garwood intervals: n = 0 -> [0, 3.689/T]; n = 10 -> [4.795, 18.39]/T (standard tables)."""
    assert poisson_rate_ci(0, 1.0) == (0.0, pytest.approx(stats.chi2.ppf(0.975, 2) / 2))
    np.testing.assert_allclose(poisson_rate_ci(0, 2.0)[1], 3.6889 / 2, rtol=1e-4)
    np.testing.assert_allclose(poisson_rate_ci(10, 1.0), (4.7954, 18.3904), rtol=1e-4)


def _track(x, drifter="A", y=0.0):
    t = T0 + pd.to_timedelta(np.arange(x.size), unit="s")
    return pd.DataFrame({"drifter": drifter, "time": t, "easting": 0.0, "northing": 0.0, "x": x, "y": y,
                         "u": 0.0, "v": 0.0, "u_cross": -np.gradient(-x), "u_long": 0.0})


def test_short_excursions_are_not_exits():
    """10 s seaward of the edge and back is flicker (min_outside_s 30); 60 s is an exit and a re-entry."""
    x = np.full(1000, -90.0)
    x[200:210] = -105.0  # flicker
    x[500:560] = -130.0  # a real exit, then back inside
    df = pd.concat([_track(x), _track(np.full(1000, -50.0), "B"), _track(np.full(1000, -60.0), "C")])
    r = exits_from_velocity(df, edge_m=100.0)
    assert r.summary["n_exits"] == 1
    assert r.summary["n_stays"] == 4  # A before and after its exit, B, C
    np.testing.assert_allclose(r.events["time_s"], 500.0)
    np.testing.assert_allclose(r.events["max_offshore_m"], 30.0)
    np.testing.assert_allclose(r.events["excursion_s"], 59.0)
    # exposure: A inside 500 s + 440 s, B and C 1000 s each
    np.testing.assert_allclose(r.summary["drifter_hours"], (500 + 440 + 2000) / 3600)
    r0 = exits_from_velocity(df, edge_m=100.0, min_outside_s=0.0)
    assert r0.summary["n_exits"] == 2


def test_edge_line_file(tmp_path):
    """A straight line file at x = -100 gives the edge_m = 100 answer; a slanted one moves the exit."""
    x = np.r_[np.full(300, -60.0), np.linspace(-60.0, -160.0, 300)]
    df = pd.concat([_track(x, "A", y=50.0), _track(np.full(600, -50.0), "B"), _track(np.full(600, -50.0), "C")])
    p = tmp_path / "edge.csv"
    p.write_text("x,y\n-100,-200\n-100,200\n")
    a = exits_from_velocity(df, edge_m=100.0)
    b = exits_from_velocity(df, edge_line=read_edge_line(p, local_frame=None, crs_epsg=None))
    assert a.summary["n_exits"] == b.summary["n_exits"] == 1
    np.testing.assert_allclose(a.events["time_s"], b.events["time_s"])
    p.write_text("x,y\n-80,-200\n-120,200\n")  # at y = 50 the edge is at x = -105
    c = exits_from_velocity(df, edge_line=read_edge_line(p, local_frame=None, crs_epsg=None))
    i = np.argmax(x < -105.0)
    np.testing.assert_allclose(c.events["time_s"], float(i))
    p.write_text("a,b\n1,2\n3,4\n")
    with pytest.raises(ValueError, match="columns x,y or easting,northing or lon,lat"):
        read_edge_line(p, local_frame=None, crs_epsg=None)


def test_too_few_stays_warn_and_give_nan(caplog):
    df = _track(np.full(100, -50.0))
    with caplog.at_level(logging.WARNING):
        r = exits_from_velocity(df, edge_m=100.0)
    assert np.isnan(r.summary["exit_rate_per_h"]) and np.isnan(r.summary["exit_rate_ci"]).all()
    assert "too few stays" in r.summary["reason"] and "too few stays" in caplog.text
    assert r.retention["time_s"] == []


def test_needs_the_local_frame_and_one_edge():
    t = T0 + pd.to_timedelta(np.arange(10), unit="s")
    df = pd.DataFrame({"drifter": "A", "time": t, "easting": 0.0, "northing": 0.0, "u": 0.0, "v": 0.0})
    with pytest.raises(SchemaError, match="no local shore frame"):
        exits_from_velocity(df, edge_m=100.0)
    with pytest.raises(ValueError, match="one of the two"):
        exits_from_velocity(df)
