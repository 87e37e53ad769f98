"""Tests of finite-difference velocity and acceleration (paper eqs. 34, 40, 42)."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from driftproc.errors import SchemaError
from driftproc.stages.gaps import fill_gaps as _fill_gaps
from driftproc.stages.velocity import (
    centred_difference,
    complementary_fusion,
    doppler_east_north,
    doppler_qc,
    five_point_difference,
    velocity,
)


def _frame(result):
    """The table of a stage result: stages return (frame, report); older ones returned the frame."""
    return result[0] if isinstance(result, tuple) else result


def fill_gaps(*args, **kwargs):
    return _frame(_fill_gaps(*args, **kwargs))


@pytest.mark.parametrize("scheme", ["centred", "five_point"])
def test_constant_velocity_gives_exact_velocity_and_zero_acceleration(track, scheme):
    g = fill_gaps(track(300, u=0.42, v=-0.17), max_gap_s=10)
    out, rep = velocity(g, scheme=scheme)
    assert rep["source"] == "positions" and rep["scheme"] == scheme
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
    g = fill_gaps(track(200, u=0.3, drop=range(100, 130)), max_gap_s=10)
    out, _ = velocity(g)
    for _s, grp in out.groupby("segment"):
        assert np.isnan(grp["u"].iloc[0]) and np.isnan(grp["u"].iloc[-1])
        np.testing.assert_allclose(grp["u"].iloc[1:-1], 0.3, atol=1e-9)
    assert out["u"].isna().sum() == 4


def test_local_frame_and_noise_report_columns(track):
    g = fill_gaps(track(50, u=1.0, v=0.0), max_gap_s=10)
    out, _ = velocity(g, shore_normal_deg=90.0, velocity_error_std_m_s={"easting": 0.05, "northing": 0.08})
    # onshore = east: the eastward current is wholly cross-shore, onshore
    np.testing.assert_allclose(out["u_cross"].iloc[1:-1], 1.0, atol=1e-9)
    np.testing.assert_allclose(out["u_long"].iloc[1:-1], 0.0, atol=1e-9)
    assert out["u_err"].iloc[1] == 0.05 and out["v_err"].iloc[1] == 0.08
    assert np.isnan(out["u_err"].iloc[0])
    with pytest.raises(ValueError, match="easting"):
        velocity(g, velocity_error_std_m_s={"east": 1})


def test_bad_input(track):
    g = fill_gaps(track(50), max_gap_s=10)
    with pytest.raises(SchemaError, match="segment"):
        velocity(g.drop(columns=["segment"]))
    with pytest.raises(SchemaError, match="not sorted"):
        velocity(g.iloc[::-1].reset_index(drop=True))
    with pytest.raises(ValueError, match="scheme"):
        velocity(g, scheme="spline")
    before = g.copy(deep=True)
    velocity(g)
    pd.testing.assert_frame_equal(g, before)


# ----------------------------------------------------------------------------- Doppler sources
def _with_doppler(g, u, v, *, sog_cog=True):
    g = g.copy()
    if sog_cog:
        g["sog"] = np.hypot(u, v).astype(np.float32)
        g["cog"] = (np.degrees(np.arctan2(u, v)) % 360).astype(np.float32)
    else:
        g["vel_e"], g["vel_n"] = u, v
    return g


def test_doppler_east_north_prefers_velocity_components():
    u, v = doppler_east_north([1.0, 1.0], [0.0, 0.0], [0.5, np.nan], [0.2, np.nan])
    np.testing.assert_allclose(u, [0.5, 0.0], atol=1e-12)
    np.testing.assert_allclose(v, [0.2, 1.0], atol=1e-12)


def test_doppler_qc_finds_missing_fast_stale_and_spikes():
    rng = np.random.default_rng(1)
    u = 0.3 + 0.02 * rng.standard_normal(200)
    v = 0.02 * rng.standard_normal(200)
    u[10] = np.nan
    u[50] = 9.0  # too fast
    u[80] += 1.0  # spike
    u[121], v[121] = u[120], v[120]  # stale repeat
    u[150:153] = 0.0
    v[150:153] = 0.0  # exact zeros: a receiver at rest, kept
    q = doppler_qc(u, v)
    assert (q["missing"], q["too_fast"], q["stale"], q["spikes"]) == (1, 1, 1, 1)
    assert np.flatnonzero(q["bad"]).tolist() == [10, 50, 80, 121]


@pytest.mark.parametrize("sog_cog", [True, False])
def test_doppler_source_recovers_velocity_from_receiver_fields(track, sog_cog):
    rng = np.random.default_rng(2)
    g = fill_gaps(track(400, u=0.42, v=-0.17, noise_m=1.5, drop=range(200, 205)), max_gap_s=10)
    n = len(g)
    g = _with_doppler(g, 0.42 + 0.03 * rng.standard_normal(n), -0.17 + 0.03 * rng.standard_normal(n),
                      sog_cog=sog_cog)
    pos, _ = velocity(g)
    dop, rep = velocity(g, source="doppler")
    err_p = np.nanstd(pos["u"] - 0.42)
    err_d = np.nanstd(dop["u"] - 0.42)
    assert err_d < 0.04 < err_p  # 3 cm/s Doppler vs 1.5 m position noise differenced
    assert dop["doppler_filled"].sum() == 5  # the gap-filled slots carry no receiver velocity
    assert rep["doppler_fields"]["D1"]["fields"] == (["sog/cog"] if sog_cog else ["vel_e/vel_n"])
    np.testing.assert_allclose(rep["doppler_fields"]["D1"]["rate_hz"], 1.0)
    assert np.isfinite(dop["u"]).all()  # Doppler has a velocity at the segment ends too
    # filtered with the track's filter: a 0.2 Hz oscillation is removed by a 0.05 Hz low-pass
    g2 = fill_gaps(track(400, u=0.42, v=0.0), max_gap_s=10)
    t = np.arange(len(g2))
    g2 = _with_doppler(g2, 0.42 + 0.2 * np.sin(2 * np.pi * 0.2 * t), np.zeros(len(g2)))
    lp, _ = velocity(g2, source="doppler", filter_cutoff_hz=0.05, filter_order=5)
    assert np.std(lp["u"].to_numpy()[50:-50] - 0.42) < 0.002


def test_doppler_source_refused_without_fields(track):
    g = fill_gaps(track(50), max_gap_s=10)
    for src in ("doppler", "fused"):
        with pytest.raises(SchemaError, match=f"--source {src}: drifter D1 has no receiver velocity"):
            velocity(g, source=src)
    g["sog"] = np.nan
    g["cog"] = np.nan
    with pytest.raises(SchemaError, match="no receiver velocity"):
        velocity(g, source="doppler")
    with pytest.raises(ValueError, match="source"):
        velocity(g, source="radar")
    # a logger that writes speed 0.0 at every epoch (the sample stationary log does) has no Doppler
    g["sog"] = 0.0
    g["cog"] = 0.0
    with pytest.raises(SchemaError, match="no receiver velocity"):
        velocity(g, source="doppler")
    from driftproc.stages.velocity import doppler_fields

    assert doppler_fields(g)["D1"] == {"fields": [], "samples": 0, "rate_hz": None,
                                       "placeholder_fields": ["sog/cog"]}
    g.loc[g.index[3], "sog"] = 0.01  # one real value: the fields are there
    assert doppler_fields(g)["D1"]["fields"] == ["sog/cog"]


def test_fused_keeps_the_positions_mean_and_the_doppler_waves():
    # a Doppler with a 5 cm/s bias: fused takes the mean from the positions,
    # the 0.1 Hz wave orbital velocity from the Doppler
    n = 3000
    t = np.arange(n, dtype=float)
    wave = 0.3 * np.sin(2 * np.pi * 0.1 * t)
    up = 0.2 + wave
    ud = 0.25 + wave
    uf = complementary_fusion(up, ud, fs_hz=1.0, crossover_hz=0.01)
    np.testing.assert_allclose(uf.mean(), 0.2, atol=1e-6)
    np.testing.assert_allclose(uf[300:-300], up[300:-300], atol=2e-3)
    with pytest.raises(ValueError, match="finite"):
        complementary_fusion(up, np.r_[np.nan, ud[1:]], fs_hz=1.0)


def test_all_segments_at_once_equal_one_call_per_segment():
    """_centred_segments gives each segment's centred_difference, bit for bit, NaN elsewhere."""
    from driftproc.stages.velocity import _centred_segments

    rng = np.random.default_rng(11)
    n = 400
    t = np.cumsum(rng.choice([0.2, 0.25, 1.0, 3.0], size=n))
    x = [rng.standard_normal(n).cumsum(), rng.standard_normal(n).cumsum() * 3.0]
    x[0][[5, 6, 200]] = np.nan  # rows outside every segment may hold anything
    starts = np.array([0, 7, 9, 10, 150, 201, 399])  # 1-, 2- and 3-sample segments among them
    stops = np.array([5, 9, 10, 13, 200, 399, 400])
    us, accs = _centred_segments(x, t, starts, stops)
    want_u = [np.full(n, np.nan), np.full(n, np.nan)]
    want_a = [np.full(n, np.nan), np.full(n, np.nan)]
    for a, b in zip(starts, stops):
        for j in range(2):
            want_u[j][a:b], want_a[j][a:b] = centred_difference(x[j][a:b], t[a:b])
    for j in range(2):
        assert us[j].tobytes() == want_u[j].tobytes()
        assert accs[j].tobytes() == want_a[j].tobytes()
    with pytest.raises(ValueError, match="strictly increasing"):
        _centred_segments(x, np.r_[t[:170], t[169], t[171:]], starts, stops)
    # a repeated time outside every segment is not an error
    _centred_segments(x, np.r_[t[:20], t[19], t[21:]], starts, stops)


def test_doppler_fields_from_drifter_blocks_equal_the_general_count():
    """The stage's block path (validated contiguous drifters) and doppler_fields agree."""
    from driftproc.stages.velocity import _doppler_fields, doppler_fields

    rng = np.random.default_rng(12)
    for _ in range(60):
        parts = []
        for i in range(int(rng.integers(1, 4))):
            n = int(rng.integers(0, 40))
            steps = rng.choice([1, 1, 2, 0, -1] if rng.random() < 0.3 else [1, 1, 2], size=n)
            d = {"drifter": f"D{i}", "time": pd.to_datetime((1.7e9 + np.cumsum(steps)) * 1e9, utc=True)}
            if rng.random() < 0.7:  # sog/cog, sometimes an all-zero placeholder
                sog = rng.choice([0.0, 0.5, np.nan], size=n) if rng.random() < 0.7 else np.zeros(n)
                d["sog"], d["cog"] = sog.astype(np.float32), rng.choice([10.0, np.nan], size=n).astype(np.float32)
            if rng.random() < 0.5:
                d["vel_e"], d["vel_n"] = rng.choice([0.0, 0.3, np.nan], size=n), rng.choice([0.0, np.inf], size=n)
            parts.append(pd.DataFrame(d))
        df = pd.concat(parts, ignore_index=True)
        if len(df) == 0:
            continue
        codes, names = pd.factorize(df["drifter"])
        first = np.flatnonzero(np.r_[True, codes[1:] != codes[:-1]])
        t_ns = pd.DatetimeIndex(df["time"]).as_unit("ns").asi8
        assert _doppler_fields(df, codes, list(names), t_ns, block_starts=first) == doppler_fields(df)
