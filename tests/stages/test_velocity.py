"""Tests of finite-difference velocity and acceleration (paper eqs. 34, 40, 42)."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from driftproc.errors import SchemaError
from driftproc.stages.gaps import fill_gaps
from driftproc.stages.velocity import centred_difference, five_point_difference, velocity


@pytest.mark.parametrize("scheme", ["centred", "five_point"])
def test_constant_velocity_gives_exact_velocity_and_zero_acceleration(track, scheme):
    g = fill_gaps(track(300, u=0.42, v=-0.17), max_gap_s=10)[0]
    out = velocity(g, scheme=scheme)
    inner = out.iloc[2:-2]
    np.testing.assert_allclose(inner["u"], 0.42, rtol=0, atol=1e-9)
    np.testing.assert_allclose(inner["v"], -0.17, rtol=0, atol=1e-9)
    np.testing.assert_allclose(inner[["ax", "ay"]].to_numpy(), 0.0, rtol=0, atol=1e-6)
    np.testing.assert_allclose(inner["speed"], np.hypot(0.42, 0.17), rtol=0, atol=1e-9)


def test_uniform_acceleration():
    t = np.arange(20.0)
    u, a = centred_difference(0.5 * 0.03 * t**2 + 0.2 * t, t)
    np.testing.assert_allclose(u[1:-1], 0.03 * t[1:-1] + 0.2, rtol=1e-12)
    np.testing.assert_allclose(a[1:-1], 0.03, rtol=1e-9)
    assert np.isnan(u[[0, -1]]).all() and np.isnan(a[[0, -1]]).all()


def test_irregular_times_use_the_actual_interval():
    t = np.array([0.0, 1.0, 2.5, 3.0, 4.2])
    u, a = centred_difference(3.0 * t + 1.0, t)  # eq. 34 divides by t_{k+1} - t_{k-1}
    np.testing.assert_allclose(u[1:-1], 3.0, rtol=1e-12)
    np.testing.assert_allclose(a[1:-1], 0.0, atol=1e-12)


@pytest.mark.parametrize("f_hz", [0.05, 0.15, 0.3])
def test_finite_difference_gain_matches_eq_40(f_hz):
    # a sinusoid's centred-difference velocity is scaled by sin(w)/w, w = 2 pi f dt (eq. 40: C = 1 - sinc);
    # the five-point stencil by (8 sin w - sin 2w) / (6 w)
    t = np.arange(400.0)
    w = 2 * np.pi * f_hz
    x = np.sin(w * t)
    u_true = w * np.cos(w * t)
    u3, _ = centred_difference(x, t)
    u5, _ = five_point_difference(x, 1.0)
    g3 = np.sin(w) / w
    g5 = (8 * np.sin(w) - np.sin(2 * w)) / (6 * w)
    np.testing.assert_allclose(u3[2:-2], g3 * u_true[2:-2], atol=1e-12)
    np.testing.assert_allclose(u5[2:-2], g5 * u_true[2:-2], atol=1e-12)
    assert abs(1 - g5) < abs(1 - g3)


def test_never_differences_across_a_gap(track):
    g = fill_gaps(track(200, u=0.3, drop=range(100, 130)), max_gap_s=10)[0]
    out = velocity(g)
    for s, grp in out.groupby("segment"):
        assert np.isnan(grp["u"].iloc[0]) and np.isnan(grp["u"].iloc[-1])
        np.testing.assert_allclose(grp["u"].iloc[1:-1], 0.3, atol=1e-9)
    assert out["u"].isna().sum() == 4


def test_local_frame_and_noise_report_columns(track):
    g = fill_gaps(track(50, u=1.0, v=0.0), max_gap_s=10)[0]
    out = velocity(g, shore_normal_deg=90.0, velocity_error_std_ms={"easting": 0.05, "northing": 0.08})
    # onshore = east: the eastward current is wholly cross-shore, onshore
    np.testing.assert_allclose(out["u_cross"].iloc[1:-1], 1.0, atol=1e-9)
    np.testing.assert_allclose(out["u_long"].iloc[1:-1], 0.0, atol=1e-9)
    assert out["u_err"].iloc[1] == 0.05 and out["v_err"].iloc[1] == 0.08
    assert np.isnan(out["u_err"].iloc[0])
    with pytest.raises(ValueError, match="easting"):
        velocity(g, velocity_error_std_ms={"east": 1})


def test_bad_input(track):
    g = fill_gaps(track(50), max_gap_s=10)[0]
    with pytest.raises(SchemaError, match="segment"):
        velocity(g.drop(columns=["segment"]))
    with pytest.raises(SchemaError, match="not sorted"):
        velocity(g.iloc[::-1].reset_index(drop=True))
    with pytest.raises(ValueError, match="scheme"):
        velocity(g, scheme="spline")
    before = g.copy(deep=True)
    velocity(g)
    pd.testing.assert_frame_equal(g, before)
