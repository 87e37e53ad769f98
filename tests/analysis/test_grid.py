"""Binned Eulerian mean velocity (driftproc.analysis.grid) against known answers."""

from __future__ import annotations

import logging

import numpy as np
import pandas as pd
import pytest
from scipy import stats

from driftproc.analysis.grid import grid_from_velocity
from driftproc.errors import SchemaError
from driftproc.stages.chain import process
from driftproc.synth.analysis_truth import rip_cell_tracks
from driftproc.synth.currents import RipCurrentField

T0 = pd.Timestamp("2026-01-01", tz="UTC")


@pytest.fixture(scope="module")
def rip():
    """20 drifters, 1 h, in a steady rip cell (weak longshore current), paper GPS error, whole chain."""
    field = RipCurrentField(pulse_amplitude=0.0, longshore_speed_m_s=0.05)
    tt = rip_cell_tracks(n_drifters=20, duration_s=3600, seed=2, field=field)
    out = process(tt.track, meta=tt.meta)
    return tt, out["velocity"]


def _bin_average_truth(field, X, Y, bin_m, n=5):
    """The analytic field averaged over each bin (n x n points)."""
    off = ((np.arange(n) + 0.5) / n - 0.5) * bin_m
    ut = np.zeros_like(X)
    vt = np.zeros_like(X)
    for a in off:
        for b in off:
            u, v = field.velocity(X + a, Y + b)
            ut += u / n**2
            vt += v / n**2
    return ut, vt


def _fraction_within(g, ut, vt):
    """Fraction of unmasked bins whose error vector lies in the joint 95 % interval of the two means.

    Bonferroni: each component within t(1 - 0.05/4, N - 1) standard errors (N visits).
    """
    m = ~g.mask
    tq = stats.t.ppf(1 - 0.05 / 4, g.n_visits[m] - 1)
    ok = (np.abs(g.u_mean[m] - ut[m]) <= tq * g.u_sem[m]) & (np.abs(g.v_mean[m] - vt[m]) <= tq * g.v_sem[m])
    return ok.mean(), m.sum()


def test_rip_cell_recovered_within_sems_local_frame(rip):
    tt, vel = rip
    g = grid_from_velocity(vel, bin_m=10.0, frame="local", local_frame=tt.meta.frame)
    X, Y = np.meshgrid(g.x, g.y)
    ut, vt = _bin_average_truth(tt.truth["field"], X, Y, 10.0)
    frac, n = _fraction_within(g, ut, vt)
    assert n >= 100, n
    assert frac >= 0.90, f"{frac:.3f} of {n} bins within their intervals"
    # and the mean field is resolved, not just wide error bars: median SEM well below the field's range
    assert np.nanmedian(g.u_sem[~g.mask]) < 0.05


def test_rip_cell_recovered_within_sems_utm_frame(rip):
    """The same field binned on the UTM grid: truth rotated from the shore frame."""
    tt, vel = rip
    g = grid_from_velocity(vel, bin_m=10.0, frame="utm")
    fr = tt.truth["frame"]
    E, N = np.meshgrid(g.x, g.y)
    off = ((np.arange(5) + 0.5) / 5 - 0.5) * 10.0
    ut = np.zeros_like(E)
    vt = np.zeros_like(E)
    for a in off:
        for b in off:
            x, y = fr.utm_to_local(E + a, N + b)
            uc, ul = tt.truth["field"].velocity(x, y)
            ue, vn = fr.rotate_to_en(uc, ul)
            ut += ue / 25
            vt += vn / 25
    frac, n = _fraction_within(g, ut, vt)
    assert n >= 100 and frac >= 0.90, (frac, n)
    # bin edges at multiples of the bin size
    np.testing.assert_allclose((g.x - 5.0) % 10.0, 0.0, atol=1e-6)


def test_window_averaging_removes_sampling_rate_bias():
    """Lilly & Perez-Brunius (2021): a drifter sampled 5x as often must not weigh 5x.

    Both drifters spend 60 s in the bin; A (1 Hz) moves at u = 1, B (every 5 s) at u = 0.
    Per-sample averaging gives 60/72 = 0.833; 30-s windows give each drifter two windows: 0.5.
    """
    ta = T0 + pd.to_timedelta(np.arange(60), unit="s")
    tb = T0 + pd.to_timedelta(np.arange(0, 60, 5), unit="s")
    rows = [pd.DataFrame({"drifter": "A", "time": ta, "easting": 2.0 + np.arange(60) / 10, "northing": 5.0,
                          "u": 1.0, "v": 0.0}),
            pd.DataFrame({"drifter": "B", "time": tb, "easting": 5.0, "northing": 5.0, "u": 0.0, "v": 0.0})]
    df = pd.concat(rows, ignore_index=True)
    g_win = grid_from_velocity(df, bin_m=10.0, window_s=30.0, min_visits=2)
    g_smp = grid_from_velocity(df, bin_m=10.0, window_s=None, min_visits=2)
    np.testing.assert_allclose(g_win.u_mean[0, 0], 0.5)
    np.testing.assert_allclose(g_smp.u_mean[0, 0], 60 / 72)
    # two visits with window weights 2 and 2: SEM^2 = N/(N-1) sum w^2 (m - U)^2 / (sum w)^2 = 2 * 2 * 4 * 0.25 / 16
    np.testing.assert_allclose(g_win.u_sem[0, 0], np.sqrt(2 * (4 * 0.25 + 4 * 0.25) / 16))
    assert g_win.n_visits[0, 0] == 2 and g_win.n_samples[0, 0] == 72


def test_visits_are_distinct_passes():
    """A drifter leaving a bin and coming back makes two visits; staying makes one."""
    t = T0 + pd.to_timedelta(np.arange(30), unit="s")
    e = np.r_[np.full(10, 5.0), np.full(10, 15.0), np.full(10, 5.0)]  # bin 0, bin 1, bin 0 again
    df = pd.DataFrame({"drifter": "A", "time": t, "easting": e, "northing": 5.0, "u": 0.1, "v": 0.0})
    g = grid_from_velocity(df, bin_m=10.0, min_visits=2)
    assert g.n_visits.tolist() == [[2, 1]]
    assert g.n_samples.tolist() == [[20, 10]]
    assert g.mask.tolist() == [[False, True]]


def test_vorticity_and_divergence_of_linear_fields():
    """Solid-body rotation (zeta = 2 Omega, delta = 0) plus a uniform strain-free divergence (delta = 2 D).

    u = -Omega y + D x, v = Omega x + D y: centred differences are exact on linear fields.
    """
    om, dd = 0.01, 0.002
    xs = (np.arange(6) + 0.5) * 10.0
    X, Y = np.meshgrid(xs, xs)
    rows = []
    for k in range(3):  # three drifters, each visiting every bin centre once
        t = T0 + pd.Timedelta(hours=k) + pd.to_timedelta(np.arange(X.size) * 10, unit="s")
        rows.append(pd.DataFrame({"drifter": f"D{k}", "time": t, "easting": X.ravel(), "northing": Y.ravel(),
                                  "u": -om * Y.ravel() + dd * X.ravel(), "v": om * X.ravel() + dd * Y.ravel()}))
    g = grid_from_velocity(pd.concat(rows, ignore_index=True), bin_m=10.0, min_visits=3)
    inner = np.s_[1:-1, 1:-1]
    np.testing.assert_allclose(g.vorticity[inner], 2 * om, rtol=1e-9)
    np.testing.assert_allclose(g.divergence[inner], 2 * dd, rtol=1e-9)
    assert np.isnan(g.vorticity[0]).all() and np.isnan(g.vorticity[:, -1]).all()


def test_too_few_visits_warns_and_gives_nan(caplog):
    t = T0 + pd.to_timedelta(np.arange(100), unit="s")
    df = pd.DataFrame({"drifter": "A", "time": t, "easting": 0.3 * np.arange(100), "northing": 1.0,
                       "u": 0.3, "v": 0.0})
    with caplog.at_level(logging.WARNING):
        g = grid_from_velocity(df, bin_m=10.0, min_visits=3)
    assert g.mask.all()
    assert g.warnings and g.warnings[0]["code"] == "too_few_visits"
    assert "no bin has 3 or more visits" in caplog.text
    assert np.isnan(g.vorticity).all() and np.isnan(g.u_sem).all()
    assert np.isnan(g.summary["mean_speed_m_s"])


def test_needs_velocities_and_local_frame():
    t = T0 + pd.to_timedelta(np.arange(10), unit="s")
    df = pd.DataFrame({"drifter": "A", "time": t, "easting": 0.0, "northing": 0.0})
    with pytest.raises(SchemaError, match="run `driftproc velocity` first"):
        grid_from_velocity(df)
    df["u"] = 0.0
    df["v"] = 0.0
    with pytest.raises(SchemaError, match="no local shore frame"):
        grid_from_velocity(df, frame="local")
    with pytest.raises(ValueError, match="bin_m"):
        grid_from_velocity(df, bin_m=0.0)
    with pytest.raises(ValueError, match="min_visits"):
        grid_from_velocity(df, min_visits=1)


def test_local_frame_from_metadata_and_xarray(rip):
    """Without x, y, u_cross, u_long columns the shore frame comes from meta.frame; same grid."""
    tt, vel = rip
    a = grid_from_velocity(vel, bin_m=20.0, frame="local", local_frame=tt.meta.frame)
    b = grid_from_velocity(vel.drop(columns=["x", "y", "u_cross", "u_long"]), bin_m=20.0, frame="local",
                           local_frame=tt.meta.frame)
    np.testing.assert_array_equal(a.n_visits, b.n_visits)
    np.testing.assert_allclose(a.u_mean, b.u_mean, atol=1e-9)
    ds = a.to_xarray()
    assert ds.u_mean.dims == ("y", "x") and ds.sizes["x"] == a.x.size
    np.testing.assert_array_equal(ds.mask.values, a.mask)
