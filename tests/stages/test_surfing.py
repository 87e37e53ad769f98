"""Tests of surfing detection and rejection."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from driftproc.stages.gaps import fill_gaps
from driftproc.stages.surfing import reject_surfing, surf_mask, surf_threshold_m_s


def _with_burst(track, *, start=300, length=8, speed=3.5, bearing_deg=90.0, noise_m=1.0, seed=1, n=900):
    """A 0.3 m/s drift plus a bore carrying the drifter along ``bearing_deg`` for ``length`` s."""
    df = track(n, u=0.0, v=0.3, noise_m=noise_m, seed=seed)
    k = np.arange(n)
    along = speed * np.clip(k - start, 0, length)  # displacement grows during the burst, then stays
    b = np.deg2rad(bearing_deg)
    df["easting"] += along * np.sin(b)
    df["northing"] += along * np.cos(b)
    return fill_gaps(df, max_gap_s=10)[0]


def test_a_bore_burst_is_detected_and_splits_the_segment(track):
    g = _with_burst(track)
    out, rep = reject_surfing(g, shore_normal_deg=90.0)
    assert rep["n_events"] == 1 and rep["n_not_surfing"] == 0
    s = out["surfing"].to_numpy()
    assert s[300:308].all()  # the whole burst
    assert s.sum() <= 8 + 2 * (3 + 2)  # plus margins and window smear
    ev = rep["events"][0]
    assert 3.0 < ev["max_speed_m_s"] < 4.0
    # rejected samples are gaps: no position, no segment; the track is split around them
    assert out.loc[s, "easting"].isna().all() and (out.loc[s, "segment"] == -1).all()
    assert out.loc[~s, "segment"].nunique() == 2
    # everything else unchanged
    np.testing.assert_array_equal(out.loc[~s, "easting"].to_numpy(), g.loc[~s, "easting"].to_numpy())


def test_an_offshore_rip_is_not_surfing_when_onshore_is_known(track):
    g = _with_burst(track, speed=2.6, length=30, bearing_deg=270.0)  # fast offshore jet
    assert reject_surfing(g, shore_normal_deg=90.0)[1]["n_events"] == 0
    assert reject_surfing(g)[1]["n_events"] == 1  # no frame: speed magnitude


def test_noise_alone_gives_no_event(track):
    g = fill_gaps(track(3600, u=0.5, v=0.5, noise_m=0.6, seed=4), max_gap_s=10)[0]
    assert reject_surfing(g)[1]["surfing_samples"] == 0


def test_short_events_can_be_refilled(track):
    g = _with_burst(track, length=3)
    out, _ = reject_surfing(g, shore_normal_deg=90.0, max_gap_s=15)
    s = out["surfing"].to_numpy()
    assert s.any() and out["interpolated"].to_numpy()[s].all()
    assert np.isfinite(out["easting"]).all() and out["segment"].nunique() == 1


def test_bore_speed_threshold():
    np.testing.assert_allclose(surf_threshold_m_s(depth_m=0.8, wave_height_m=0.6, bore_fraction=0.6),
                               0.6 * np.sqrt(9.81 * 1.4), rtol=1e-12)
    with pytest.raises(ValueError, match="both"):
        surf_threshold_m_s(depth_m=1.0)


def test_min_duration_and_margins():
    sp = np.zeros(30)
    sp[10] = 5.0  # a single-sample spike: not an event
    sp[20:23] = 5.0
    m = surf_mask(sp, threshold_m_s=2.0, min_samples=2, margin_samples=2)
    assert np.flatnonzero(m).tolist() == list(range(18, 25))


def test_needs_the_gap_stage(track):
    with pytest.raises(ValueError, match="driftproc gaps"):
        reject_surfing(track(50))
    with pytest.raises(ValueError, match="shore_normal_deg"):
        reject_surfing(fill_gaps(track(50))[0], direction="onshore")


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(start=st.integers(20, 500), length=st.integers(0, 15), seed=st.integers(0, 1000))
def test_property_rejection_only_removes(track, start, length, seed):
    g = _with_burst(track, start=start, length=length, seed=seed, n=600)
    out, _ = reject_surfing(g, shore_normal_deg=90.0)
    assert len(out) == len(g)
    pd.testing.assert_series_equal(out["time"], g["time"])
    keep = ~out["surfing"].to_numpy() & (out["segment"].to_numpy() >= 0) & ~out["interpolated"].to_numpy()
    np.testing.assert_array_equal(out["easting"].to_numpy()[keep], g["easting"].to_numpy()[keep])
    # rows are only ever taken out of segments, never added
    assert np.all((out["segment"].to_numpy() >= 0) <= (g["segment"].to_numpy() >= 0))
    # a burst of >= 5 s moves the 4 s window at the full bore speed (3.5 m/s, against a
    # 2 m/s threshold and ~0.35 m/s of window-speed noise); shorter ones are marginal
    if length >= 5:
        assert out["surfing"].to_numpy()[start : start + length].all()


def test_refilling_never_joins_segments_the_gap_stage_split(track):
    df = track(600, u=0.0, v=0.3, noise_m=0.5, seed=2, drop=range(200, 220))  # a 20 s dropout
    k = np.arange(600)[np.r_[0:200, 220:600]]
    df["easting"] += 3.5 * np.clip(k - 225, 0, 6)  # a burst just after it
    g = fill_gaps(df, max_gap_s=10)[0]
    assert g["segment"].nunique() == 2
    out, rep = reject_surfing(g, shore_normal_deg=90.0, max_gap_s=60)
    assert rep["n_events"] == 1
    t = (out["time"] - out["time"].iloc[0]).dt.total_seconds().to_numpy()
    for _, grp in out[out["segment"] >= 0].groupby("segment"):
        tt = t[grp.index]
        np.testing.assert_array_equal(np.diff(tt), 1.0)  # every segment stays gap-free


def test_faster_than_any_bore_is_a_spike_not_surfing(track):
    """A 12 s "event" at 16 m/s (a car, or a km jump smeared by the window) is never surfing."""
    g = _with_burst(track, speed=16.0, length=12)
    out, rep = reject_surfing(g, shore_normal_deg=90.0)
    assert rep["n_events"] == 0 and not out["surfing"].any()
    assert [e["kind"] for e in rep["not_surfing"]] == ["spike"]
    assert "bore-speed ceiling" in rep["not_surfing"][0]["why"]
    # its samples are not drift either: removed from the positions like a surfing event
    assert out["easting"].iloc[300:312].isna().all()
    # the same burst at 3.5 m/s is surfing (the ceiling is the only difference)
    assert reject_surfing(_with_burst(track, speed=3.5, length=12), shore_normal_deg=90.0)[1]["n_events"] == 1


def test_longer_than_a_bore_ride_is_transport_not_surfing(track):
    """Ten minutes at 2.5 m/s shoreward (a walk, a vehicle) is transport, whatever its speed."""
    g = _with_burst(track, speed=2.5, length=600, start=100, n=1200)
    out, rep = reject_surfing(g, shore_normal_deg=90.0)
    assert rep["n_events"] == 0 and not out["surfing"].any()
    assert rep["not_surfing"][0]["kind"] == "transport" and rep["not_surfing"][0]["duration_s"] > 590
    # a longer ceiling lets it be reported as surfing
    assert reject_surfing(g, shore_normal_deg=90.0, max_duration_s=3600)[1]["n_events"] == 1


def test_ceilings_are_validated(track):
    g = _with_burst(track)
    with pytest.raises(ValueError, match="max_speed_m_s"):
        reject_surfing(g, max_speed_m_s=1.0)  # below the 2 m/s threshold
    with pytest.raises(ValueError, match="max_duration_s"):
        reject_surfing(g, max_duration_s=0)


@pytest.mark.parametrize("onshore", [False, True])
@pytest.mark.parametrize("mixed_dt", [True, False])
@pytest.mark.parametrize("exact", [True, False])
def test_all_segments_at_once_equal_segment_by_segment_bit_for_bit(onshore, mixed_dt, exact):
    """The vectorised pass over every segment gives what window_velocity + surf_mask give per segment.

    With one sampling interval every segment has the same window (the shifted-slice path);
    with 0.5 s and 1 s segments the windows differ (the per-row path).  Segments touch or are
    separated by rows in no segment, which get no speed and are never surfing.  Without
    ``exact_speed`` the speed is bit for bit hypot's above the threshold and in the mask, and
    within an ulp of it elsewhere.
    """
    from driftproc.stages.frame import frame_rotation
    from driftproc.stages.gaps import detect_interval_s
    from driftproc.stages.surfing import _segments_surf, window_velocity

    rng = np.random.default_rng(7)
    lens = rng.integers(2, 400, size=60)
    lens[::7] = 2  # the shortest segments, and some with a half-second grid
    dts = np.where(rng.random(60) < 0.3, 0.5, 1.0) if mixed_dt else np.ones(60)
    gaps = np.where(rng.random(60) < 0.5, 0, rng.integers(1, 4, size=60))  # rows between segments
    t_parts, e_parts, n_parts, t0 = [], [], [], 0.0
    for L, dt, g in zip(lens, dts, gaps):
        L = L + g  # the segment, then g rows in no segment
        t_parts.append(t0 + dt * np.arange(L))
        t0 = t_parts[-1][-1] + 50.0
        # drift plus bores: runs faster than the threshold of varied length, some across ends
        v = 0.2 + 3.0 * (rng.random(L) < 0.15).astype(float)
        v = np.convolve(v, np.ones(3) / 3, mode="same")[:L]
        e_parts.append(np.cumsum(v * dt) + rng.normal(0, 0.3, L))
        n_parts.append(np.cumsum(0.1 * dt * np.ones(L)))
    t_s, e, n_ = (np.concatenate(x) for x in (t_parts, e_parts, n_parts))
    e[rng.integers(0, e.size, 20)] = np.nan  # holes inside segments
    sb = np.cumsum(lens + gaps) - gaps
    sa = sb - lens
    R = frame_rotation(80.0) if onshore else None  # onshore ~east: the bores run onshore
    d = np.array([detect_interval_s(t_s[a:b]) for a, b in zip(sa, sb)])
    half = np.maximum(np.rint(4.0 / (2.0 * d)).astype(np.int64), 1)
    assert (np.unique(half).size > 1) == mixed_dt
    mins = np.ceil(2.0 / d - 1e-9).astype(np.int64)
    margins = np.rint(3.0 / d).astype(np.int64)
    sp, mask = _segments_surf(e, n_, t_s, sa, sb, half, mins, margins, 2.0, R, exact_speed=exact)
    assert sp.shape == mask.shape == e.shape
    assert mask.any() and not mask.all()
    inside = np.zeros(e.size, bool)
    for i, (a, b) in enumerate(zip(sa, sb)):
        inside[a:b] = True
        vel = window_velocity(np.column_stack([e[a:b], n_[a:b]]), t_s[a:b], half_width=int(half[i]))
        ref = vel @ R[0] if R is not None else np.hypot(vel[:, 0], vel[:, 1])
        if exact or R is not None:
            assert np.array_equal(sp[a:b], ref, equal_nan=True), i
        else:
            need = mask[a:b] | ~(ref <= 2.0 * (1 - 1e-12))
            assert np.array_equal(sp[a:b][need], ref[need], equal_nan=True), i
            np.testing.assert_allclose(sp[a:b], ref, rtol=3e-16, atol=0, equal_nan=True)
        want = surf_mask(ref, threshold_m_s=2.0, min_samples=int(mins[i]), margin_samples=int(margins[i]))
        assert np.array_equal(mask[a:b], want), i
    assert (~inside).sum() == gaps.sum() > 0
    assert np.isnan(sp[~inside]).all() and not mask[~inside].any()


def test_event_times_are_written_as_pandas_writes_them():
    """Whole seconds (formatted in one numpy call) and fractions (by pandas) read like Timestamp.isoformat."""
    from driftproc.stages.surfing import _iso_utc

    whole = np.array([0, 1_709_254_932_000_000_000, -86_400_000_000_000], np.int64)
    frac = np.r_[whole, 1_709_254_932_500_000_000, 1_709_254_932_123_456_789]
    for t in (whole, frac):
        assert _iso_utc(t) == [pd.Timestamp(int(x), tz="UTC").isoformat() for x in t]
    assert _iso_utc(whole)[1] == "2024-03-01T01:02:12+00:00"


def test_speeds_at_the_threshold_to_the_last_bit():
    """Window speeds equal to the threshold, or an ulp either side, are candidates exactly as hypot decides."""
    from driftproc.stages.surfing import _segments_surf

    rng = np.random.default_rng(3)
    t = np.arange(400, dtype=float)
    e = np.cumsum(rng.normal(0, 2.0, t.size))
    n_ = np.cumsum(rng.normal(0, 2.0, t.size))
    sa, sb = np.array([0]), np.array([t.size])
    one = np.array([1])
    sp_ref, _ = _segments_surf(e, n_, t, sa, sb, one, one, np.array([0]), 2.0, None, exact_speed=True)
    for s0 in np.sort(sp_ref)[[50, 200, 350]]:  # thresholds at row speeds: ties
        for thr in (np.nextafter(s0, 0), s0, np.nextafter(s0, np.inf)):
            args = (e, n_, t, sa, sb, one, one, np.array([0]), float(thr), None)
            sp_x, mask_x = _segments_surf(*args, exact_speed=True)
            sp_f, mask_f = _segments_surf(*args, exact_speed=False)
            assert np.array_equal(mask_x, sp_x > thr)  # one-sample events, no margin
            assert np.array_equal(mask_f, mask_x)
            assert np.array_equal(sp_f[mask_x], sp_x[mask_x])
            np.testing.assert_allclose(sp_f, sp_x, rtol=3e-16, atol=0)


def test_a_glitch_after_a_ride_leaves_the_ride_surfing(track):
    """A one-fix glitch (window speed above the 7 m/s ceiling) 170 s after a real 30 s ride at
    3 m/s is a spike of its own; the ride stays a surfing event (it was listed as a "spike":
    the ceiling was tested from each event's start to the next event's)."""
    import numpy as np

    from driftproc.stages.gaps import fill_gaps
    from driftproc.stages.surfing import reject_surfing

    df = track(600, u=0.0, v=0.1)
    ride = (df.index >= 200) & (df.index < 230)
    step = np.where(ride, 3.0, 0.0)
    df["easting"] = df["easting"] + np.cumsum(step)
    df.loc[400, "easting"] += 60.0  # one bad fix, far after the ride
    out, rep = reject_surfing(fill_gaps(df)[0])
    ride_start = df["time"].iloc[200]
    starts = [pd.Timestamp(e["start"]) for e in rep["events"]]
    assert any(abs((s - ride_start).total_seconds()) <= 5 for s in starts), rep["events"]
    for r in rep["not_surfing"]:
        assert abs((pd.Timestamp(r["start"]) - ride_start).total_seconds()) > 60, r
        assert r["max_speed_m_s"] > 7.0  # what is called a spike is faster than the ceiling
    assert out["surfing"].to_numpy()[205:225].all()


def test_an_irregular_log_keeps_the_gap_stages_grid(external):
    """A GPX track logged every 4-14 s (gpxpy's cerknicko-jezero): the gaps stage puts it on an 8 s
    grid, whose output's steps are most often 9 s.  Surfing counted its slots from the times at
    that 9 s, put two fixes in one slot and failed ("grid slots must be strictly increasing");
    the rows of a gridded segment are its slots."""
    from driftproc.stages.ingest import ingest

    res = ingest([external / "gpxpy" / "cerknicko-jezero-no-creator.gpx"])
    g, grep_ = fill_gaps(res.track)
    assert next(iter(grep_["drifters"].values()))["interval_s"] == 8.0
    for kw in ({}, {"speed_threshold_m_s": 0.5, "max_gap_s": 60.0}):  # the second refills holes
        out, rep = reject_surfing(g, **kw)
        assert len(out) == len(g)
        real = ~out["interpolated"].to_numpy() & (out["segment"].to_numpy() >= 0)
        # the fixes that stay are the gaps table's, bit for bit
        np.testing.assert_array_equal(out["easting"].to_numpy()[real], g["easting"].to_numpy()[real])
    assert rep["events"]  # the second set of thresholds finds events, so holes were reopened
