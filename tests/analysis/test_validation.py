"""Drifter-ADCP pairing and Table 2 statistics on synthetic drifters with a known relation.

Truths: the drifters are built so that, at every sample, their cross-shore and
longshore velocity is ``M u_ADCP + I + noise`` of the *low-passed* ADCP current
(the raw ADCP record also carries a 0.173 Hz wave orbital velocity that the
Butterworth must remove).  The reference statistics come from
``scipy.stats.linregress`` and ``numpy.linalg.lstsq`` on the pairs.
"""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import stats as sps

from driftproc.analysis.validation import (
    filter_adcp_series,
    find_passes,
    interp_adcp,
    regression_stats,
    validate,
)
from driftproc.errors import AnalysisError
from driftproc.io.adcp import AdcpProfiles
from driftproc.stages.frame import frame_rotation, velocity_to_local

T0 = pd.Timestamp("2024-03-01T00:00:00Z")
E0, N0 = 381862.6, 6464424.4
SHORE = 250.0  # onshore bearing, degrees


def profiles(t_s, u, v) -> AdcpProfiles:
    """A depth-averaged ADCP record (one cell) at times t_s seconds after T0."""
    t_s = np.asarray(t_s, float)
    n = t_s.size
    nan = np.full(n, np.nan)
    time = np.datetime64(T0.tz_localize(None), "ns") + (t_s * 1e9).astype("timedelta64[ns]")
    u = np.asarray(u, float)
    v = np.asarray(v, float)
    return AdcpProfiles(
        time=time, u=u, v=v, n_valid=np.isfinite(u).astype(int), bin_distance_m=np.array([0.2]),
        u_bins=u[:, None], v_bins=v[:, None], w_bins=nan[:, None], valid=np.isfinite(u)[:, None],
        pressure_dbar=nan, heading_deg=nan, pitch_deg=nan, roll_deg=nan, temperature_c=nan, meta={},
    )


def adcp_current(t):
    """Low-frequency current (m/s), east and north."""
    return 0.35 * np.sin(2 * np.pi * t / 1700.0) + 0.05, 0.25 * np.cos(2 * np.pi * t / 1100.0) - 0.1


def track(drifter, t_close, offset, heading_deg, *, half=90, speed=0.5, segment=0):
    """A straight pass at 1 Hz whose closest approach (|offset| m) is at t_close (s)."""
    t = np.arange(t_close - half, t_close + half + 1, dtype=float)
    along = (t - t_close) * speed
    a = np.deg2rad(heading_deg)
    e = E0 + along * np.sin(a) + offset * np.cos(a)
    n = N0 + along * np.cos(a) - offset * np.sin(a)
    return pd.DataFrame({"drifter": drifter, "t": t, "easting": e, "northing": n, "segment": np.int32(segment)})


def with_velocity(df, *, M=(0.85, 0.94), I=(-0.02, 0.02), noise=0.0, seed=0):  # noqa: E741
    """Drifter velocity = M * (filtered ADCP component) + I (+ noise), rotated back to east/north."""
    rng = np.random.default_rng(seed)
    ua, va = adcp_current(df["t"].to_numpy())
    ca, la = velocity_to_local(ua, va, shore_normal_deg=SHORE)
    cd = M[0] * ca + I[0] + noise * rng.standard_normal(len(df))
    ld = M[1] * la + I[1] + noise * rng.standard_normal(len(df))
    R = frame_rotation(SHORE)
    u = R[0, 0] * cd + R[1, 0] * ld
    v = R[0, 1] * cd + R[1, 1] * ld
    out = df.assign(u=u, v=v, time=T0 + pd.to_timedelta(df["t"], unit="s"))
    return out.drop(columns="t")[["drifter", "time", "easting", "northing", "u", "v", "segment"]]


@pytest.fixture(scope="module")
def adcp():
    t = np.arange(0.0, 30000.0)
    u, v = adcp_current(t)
    wave = 0.3 * np.sin(2 * np.pi * 0.173 * t)  # surfzone orbital velocity, removed by the filter
    return profiles(t, u + wave * 0.6, v + wave * 0.8)


@pytest.fixture(scope="module")
def many_passes():
    rng = np.random.default_rng(42)
    parts = []
    for k in range(40):
        parts.append(track(f"D{k % 4:02d}", 400 + 700 * k, rng.uniform(-4.5, 4.5), rng.uniform(0, 360), segment=k))
    return with_velocity(pd.concat(parts, ignore_index=True), noise=0.05, seed=0)


def test_known_relation_recovered_within_cis(many_passes, adcp):
    res = validate(many_passes, adcp, adcp_e=E0, adcp_n=N0, shore_normal_deg=SHORE, bootstrap=400, seed=3)
    assert len(res.pairs) == 40
    for key, M, I in (("cross_shore", 0.85, -0.02), ("longshore", 0.94, 0.02)):  # noqa: E741
        s = res.stats[key]
        assert s["M_ci"][0] < M < s["M_ci"][1], (key, s["M"], s["M_ci"])
        assert s["I_ci"][0] < I < s["I_ci"][1], (key, s["I"], s["I_ci"])
        b = s["bootstrap"]
        assert b["M_ci"][0] < M < b["M_ci"][1]
        # the noise is 0.05 m/s per component: sigma of y - x is close to it plus the (M-1) x spread
        assert 0.03 < s["sigma"] < 0.12
    assert res.info["adcp_filter"]["filtered"] is True


def test_without_the_filter_the_waves_spoil_the_fit(many_passes, adcp):
    good = validate(many_passes, adcp, adcp_e=E0, adcp_n=N0, shore_normal_deg=SHORE)
    raw = validate(many_passes, adcp, adcp_e=E0, adcp_n=N0, shore_normal_deg=SHORE, filter_adcp=False)
    for key in ("cross_shore", "longshore"):
        assert raw.stats[key]["R2"] < good.stats[key]["R2"] - 0.1


def test_statistics_equal_scipy_on_the_pairs(many_passes, adcp):
    res = validate(many_passes, adcp, adcp_e=E0, adcp_n=N0, shore_normal_deg=SHORE)
    for key, (cy, cx) in {"cross_shore": ("cross_drifter", "cross_adcp"),
                          "longshore": ("long_drifter", "long_adcp")}.items():
        x = res.pairs[cx].to_numpy()
        y = res.pairs[cy].to_numpy()
        s = res.stats[key]
        lr = sps.linregress(x, y)
        n = x.size
        tq = sps.t.ppf(0.975, n - 2)
        np.testing.assert_allclose(
            [s["M"], s["I"], s["R2"], s["M_se"], s["I_se"]],
            [lr.slope, lr.intercept, lr.rvalue**2, lr.stderr, lr.intercept_stderr], rtol=1e-10,
        )
        np.testing.assert_allclose(s["M_ci"], [lr.slope - tq * lr.stderr, lr.slope + tq * lr.stderr], rtol=1e-10)
        np.testing.assert_allclose(
            s["I_ci"], [lr.intercept - tq * lr.intercept_stderr, lr.intercept + tq * lr.intercept_stderr],
            rtol=1e-10,
        )
        mfix = np.linalg.lstsq(x[:, None], y, rcond=None)[0][0]
        np.testing.assert_allclose(s["Mfix"], mfix, rtol=1e-12)
        np.testing.assert_allclose(s["sigma"], np.std(y - x, ddof=1), rtol=1e-12)
        np.testing.assert_allclose(s["bias"], np.mean(y - x), rtol=1e-12)
        np.testing.assert_allclose(s["rms"], np.sqrt(np.mean((y - x) ** 2)), rtol=1e-12)
        assert s["n_pairs"] == n and s["sigma_ddof"] == 1


def test_components_are_the_frame_rotation(many_passes, adcp):
    res = validate(many_passes, adcp, adcp_e=E0, adcp_n=N0, shore_normal_deg=SHORE)
    p = res.pairs
    c, lng = velocity_to_local(p["u_drifter"], p["v_drifter"], shore_normal_deg=SHORE)
    np.testing.assert_allclose(p["cross_drifter"], c, atol=1e-15)
    np.testing.assert_allclose(p["long_drifter"], lng, atol=1e-15)
    # drifter velocity at the pair time was built from the ADCP current there (noise-free check)
    clean = with_velocity(many_passes[["drifter", "easting", "northing", "segment"]].assign(
        t=(many_passes["time"] - T0).dt.total_seconds()), noise=0.0)
    r2 = validate(clean, adcp, adcp_e=E0, adcp_n=N0, shore_normal_deg=SHORE)
    np.testing.assert_allclose(r2.stats["cross_shore"]["M"], 0.85, atol=2e-3)
    np.testing.assert_allclose(r2.stats["longshore"]["I"], 0.02, atol=2e-3)


def test_one_pair_per_pass_and_none_beyond_max_distance(adcp):
    offsets = [0.5, -1.0, 2.0, 3.0, -4.9, 5.0, 6.0, -12.0, 1.5, 4.0]
    parts = [track("A" if k % 2 else "B", 500 + 600 * k, off, 37.0 * k, segment=k) for k, off in enumerate(offsets)]
    df = with_velocity(pd.concat(parts, ignore_index=True))
    res = validate(df, adcp, adcp_e=E0, adcp_n=N0, shore_normal_deg=SHORE, max_distance_m=5.0)
    assert len(res.passes) == len(offsets)  # every track enters the 20 m circle once
    expect = sorted(abs(o) for o in offsets if abs(o) < 5.0)
    np.testing.assert_allclose(sorted(res.pairs["distance_m"]), expect, atol=1e-6)
    assert res.pairs["pass_id"].is_unique
    assert (res.pairs["distance_m"] < 5.0).all()
    assert res.info["n_passes_within_max_distance"] == len(expect)
    # the pair is at the moment of closest approach
    t_close = {round(abs(o), 6): T0 + pd.Timedelta(seconds=500 + 600 * k) for k, o in enumerate(offsets)}
    for _, row in res.pairs.iterrows():
        assert row["time"] == t_close[round(row["distance_m"], 6)]


def _wander(t, r_of_t, drifter="W", segment=0):
    """Positions at distance r_of_t(t) from the ADCP, going round it slowly."""
    ang = 2 * np.pi * t / 400.0
    r = r_of_t(t)
    return pd.DataFrame({"drifter": drifter, "t": t, "easting": E0 + r * np.cos(ang),
                         "northing": N0 + r * np.sin(ang), "segment": np.int32(segment)})


def test_a_pass_is_contiguous_inside_the_capture_radius(adcp):
    t = np.arange(1000.0, 1400.0)
    # stays within 20 m but comes within 5 m twice (2.0 m then 3.0 m): one pass, one pair
    r1 = lambda tt: np.interp(tt, [1000, 1100, 1180, 1250, 1320, 1399], [30, 2.0, 12, 3.0, 15, 30])  # noqa: E731
    # the same, but leaves the 20 m circle in between (25 m): two passes, two pairs
    r2 = lambda tt: np.interp(tt, [1000, 1100, 1180, 1250, 1320, 1399], [30, 2.0, 25, 3.0, 15, 30])  # noqa: E731
    one = with_velocity(_wander(t, r1))
    two = with_velocity(_wander(t, r2, drifter="X"))
    p1 = find_passes(one, adcp_e=E0, adcp_n=N0, pass_radius_m=20.0)
    p2 = find_passes(two, adcp_e=E0, adcp_n=N0, pass_radius_m=20.0)
    assert len(p1) == 1 and p1["distance_m"].iloc[0] == pytest.approx(2.0, abs=1e-9)
    assert len(p2) == 2
    np.testing.assert_allclose(sorted(p2["distance_m"]), [2.0, 3.0], atol=1e-9)
    # a segment change or a time gap longer than max_gap_s also ends a pass
    seg = one.copy()
    seg.loc[seg["time"] >= T0 + pd.Timedelta(seconds=1180), "segment"] = 1
    assert len(find_passes(seg, adcp_e=E0, adcp_n=N0)) == 2
    gap = one[(one["time"] < T0 + pd.Timedelta(seconds=1170)) | (one["time"] > T0 + pd.Timedelta(seconds=1210))]
    assert len(find_passes(gap, adcp_e=E0, adcp_n=N0, max_gap_s=30.0)) == 2
    assert len(find_passes(gap, adcp_e=E0, adcp_n=N0, max_gap_s=60.0)) == 1


def test_edge_and_rejected_samples_are_not_paired(adcp):
    df = with_velocity(track("E", 2000, 1.0, 0.0))
    df["edge"] = False
    df["rejected"] = False
    i = int(np.argmin(np.hypot(df["easting"] - E0, df["northing"] - N0)))
    df.loc[i, "edge"] = True
    df.loc[i + 1, "rejected"] = True
    p = find_passes(df, adcp_e=E0, adcp_n=N0)
    assert len(p) == 1 and p["row"].iloc[0] == i - 1
    p = find_passes(df, adcp_e=E0, adcp_n=N0, use_edge_samples=True)
    assert p["row"].iloc[0] == i


@settings(max_examples=40, deadline=None)
@given(
    steps=st.lists(st.tuples(st.floats(-6, 6), st.floats(-6, 6)), min_size=5, max_size=120),
    gaps=st.sets(st.integers(0, 119), max_size=3),
    radius=st.floats(3.0, 25.0),
)
def test_passes_match_a_brute_force_scan(steps, gaps, radius):
    """find_passes agrees with a plain loop over the samples (the definition of a pass)."""
    xy = np.cumsum(np.array(steps), axis=0) + np.array([radius * 0.7, 0.0])
    n = len(xy)
    t = np.arange(n, dtype=float)
    for g in sorted(gaps):
        if g < n:
            t[g:] += 100.0  # a time gap before sample g
    df = pd.DataFrame({"drifter": "P", "time": T0 + pd.to_timedelta(t, unit="s"), "easting": E0 + xy[:, 0],
                       "northing": N0 + xy[:, 1], "u": 0.1, "v": 0.0, "segment": np.int32(0)})
    got = find_passes(df, adcp_e=E0, adcp_n=N0, pass_radius_m=radius, max_gap_s=30.0)
    # distances exactly as the positions are stored (ties are broken by the first sample)
    d = np.hypot(df["easting"].to_numpy() - E0, df["northing"].to_numpy() - N0)
    expect, run = [], []
    for k in range(n):
        if d[k] < radius and (not run or t[k] - t[run[-1]] <= 30.0):
            run.append(k)
            continue
        if run:
            expect.append(min(run, key=lambda j: d[j]))
        run = [k] if d[k] < radius else []
    if run:
        expect.append(min(run, key=lambda j: d[j]))
    assert got["row"].tolist() == expect
    np.testing.assert_allclose(got["distance_m"], d[expect])


def test_no_time_overlap_is_an_error(many_passes, adcp):
    late = many_passes.assign(time=many_passes["time"] + pd.Timedelta(days=2))
    with pytest.raises(AnalysisError, match="does not overlap the drifters .* in time"):
        validate(late, adcp, adcp_e=E0, adcp_n=N0, shore_normal_deg=SHORE)


def test_never_within_max_distance_is_an_error(many_passes, adcp):
    msg = r"no drifter came within 5 m of the ADCP .* closest was 2\d\d\.\d m \(D\d\d at 2024-03-01"
    with pytest.raises(AnalysisError, match=msg):
        validate(many_passes, adcp, adcp_e=E0, adcp_n=N0 + 300.0, shore_normal_deg=SHORE)


def test_no_adcp_data_at_the_passes_is_an_error(many_passes):
    t = np.arange(0.0, 30000.0)
    u, v = adcp_current(t)
    # ADCP valid only between the passes (e.g. surface-trimmed at low tide during them)
    mid = np.zeros(t.size, bool)
    for k in range(40):
        c = 400 + 700 * k
        mid[c - 150: c + 150] = True
    u[mid] = np.nan
    with pytest.raises(AnalysisError, match="no pairs: 40 pass\\(es\\) came within 5 m .* missing at those times"):
        validate(many_passes, profiles(t, u, v), adcp_e=E0, adcp_n=N0, shore_normal_deg=SHORE)


def test_too_few_pairs_is_an_error(adcp):
    df = with_velocity(pd.concat([track("A", 1000, 1.0, 0.0), track("A", 3000, 2.0, 90.0, segment=1)],
                                 ignore_index=True))
    with pytest.raises(AnalysisError, match=r"only 2 pair\(s\) from 2 pass\(es\)"):
        validate(df, adcp, adcp_e=E0, adcp_n=N0, shore_normal_deg=SHORE)


def test_bad_arguments(many_passes, adcp):
    with pytest.raises(ValueError, match="pass_radius_m"):
        validate(many_passes, adcp, adcp_e=E0, adcp_n=N0, shore_normal_deg=SHORE, pass_radius_m=2.0)
    with pytest.raises(ValueError, match="missing|lacks"):
        validate(many_passes.drop(columns="u"), adcp, adcp_e=E0, adcp_n=N0, shore_normal_deg=SHORE)


def test_filter_sine_at_cutoff_is_halved_and_gaps_split_runs():
    t = np.arange(0.0, 2000.0)
    x = np.sin(2 * np.pi * 0.05 * t)
    uf, vf, info = filter_adcp_series(t, x, np.zeros_like(x), cutoff_hz=0.05, order=5)
    mid = slice(500, 1500)
    np.testing.assert_allclose(np.max(np.abs(uf[mid])), 0.5, atol=0.01)  # zero-phase: |H|^2 = 1/2
    assert info["filtered"] and info["n_runs"] == 1
    u = np.ones_like(t)
    u[1000] = np.nan
    u[1002] = np.nan  # 1001 is isolated: dropped
    uf, vf, info = filter_adcp_series(t, u, u, cutoff_hz=0.05)
    assert info["n_runs"] == 3 and info["n_dropped"] == 1 and np.isnan(uf[1001])
    np.testing.assert_allclose(uf[np.isfinite(uf)], 1.0, atol=1e-12)


def test_filter_skipped_above_nyquist():
    t = np.arange(0.0, 900.0 * 50, 900.0)  # the real export's 900 s profiles
    u = np.sin(t / 5000.0)
    uf, vf, info = filter_adcp_series(t, u, u, cutoff_hz=0.05)
    assert info["filtered"] is False and "Nyquist" in info["reason"]
    np.testing.assert_array_equal(uf, u)


def test_interp_adcp_respects_gaps():
    t = np.array([0.0, 1.0, 2.0, 10.0, 11.0])
    u = np.array([0.0, 1.0, 2.0, 10.0, np.nan])
    ui, _ = interp_adcp([0.25, 2.0, 5.0, 10.0, 10.5, 11.0, -1.0], t, u, u, max_gap_s=1.5)
    np.testing.assert_allclose(ui, [0.25, 2.0, np.nan, 10.0, np.nan, np.nan, np.nan])


def test_regression_stats_validates_and_bootstrap_is_seeded():
    with pytest.raises(AnalysisError, match="at least 3"):
        regression_stats([1.0, 2.0], [1.0, 2.0])
    with pytest.raises(AnalysisError, match="all ADCP velocities"):
        regression_stats([1.0, 1.0, 1.0], [1.0, 2.0, 3.0])
    rng = np.random.default_rng(5)
    x = rng.normal(size=30)
    y = 0.9 * x + 0.1 + 0.2 * rng.normal(size=30)
    a = regression_stats(x, y, bootstrap=300, seed=11)["bootstrap"]
    b = regression_stats(x, y, bootstrap=300, seed=11)["bootstrap"]
    c = regression_stats(x, y, bootstrap=300, seed=12)["bootstrap"]
    assert a == b and a["M_ci"] != c["M_ci"]
    s = regression_stats(x, y)
    assert a["M_ci"][0] < s["M"] < a["M_ci"][1]
    # the analytic and bootstrap intervals agree roughly for well-behaved data
    np.testing.assert_allclose(a["M_ci"], s["M_ci"], atol=0.1)


def test_confidence_intervals_cover_the_truth_95_percent_of_the_time():
    """Coverage of the analytic intervals over 400 synthetic samples of 20 pairs (seeded).

    For normal errors the t intervals are exact, so about 95 % must contain the
    true M, I (and Mfix when the true intercept is 0); 400 trials give a binomial
    standard deviation of 1.1 %.
    """
    rng = np.random.default_rng(2024)
    hit = {"M": 0, "I": 0, "Mfix": 0}
    trials = 400
    for _ in range(trials):
        x = rng.uniform(-0.5, 0.5, 20)
        y = 0.85 * x - 0.02 + 0.1 * rng.standard_normal(20)
        s = regression_stats(x, y)
        hit["M"] += s["M_ci"][0] < 0.85 < s["M_ci"][1]
        hit["I"] += s["I_ci"][0] < -0.02 < s["I_ci"][1]
        y0 = 0.9 * x + 0.1 * rng.standard_normal(20)
        s0 = regression_stats(x, y0)
        hit["Mfix"] += s0["Mfix_ci"][0] < 0.9 < s0["Mfix_ci"][1]
    for k, v in hit.items():
        assert 0.92 <= v / trials <= 0.98, (k, v / trials)
