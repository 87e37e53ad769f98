"""Tests of the gap stage: regular grid, short-gap filling, segmentation."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from driftproc.errors import SchemaError
from driftproc.stages.gaps import detect_interval_s, fill_gaps, split_runs


def test_gap_of_exactly_max_gap_is_filled_and_one_longer_splits(track):
    # slots 100..109 missing: a 10 s gap (fixes at t=99 and t=110) -> filled
    # slots 300..310 missing: an 11 s gap -> split, nothing filled
    df = track(500, drop=list(range(100, 110)) + list(range(300, 311)))
    out, report = fill_gaps(df, max_gap_s=10.0)
    t = (out["time"] - out["time"].iloc[0]).dt.total_seconds().to_numpy()
    assert out["interpolated"].sum() == 10
    assert set(t[out["interpolated"].to_numpy()]) == set(range(100, 110))
    assert not np.isin(np.arange(300, 311), t).any()
    assert out["segment"].tolist() == [0] * 300 + [1] * (500 - 311)
    rep = report["drifters"]["D1"]
    assert (rep["gaps_filled"], rep["gaps_split"], rep["segments"]) == (1, 1, 2)


def test_filled_positions_are_linear_between_neighbours(track):
    df = track(50, u=0.5, v=0.0, drop=[10, 11, 12])
    out = fill_gaps(df, max_gap_s=10)[0]
    e = out["easting"].to_numpy()
    # constant velocity: linear interpolation is exact
    np.testing.assert_allclose(e[10:13], 380000.0 + 0.5 * np.array([10, 11, 12]), rtol=0, atol=1e-9)


def test_rejected_fixes_count_as_missing(track):
    df = track(100)
    df.loc[40:44, "rejected"] = True
    df.loc[40:44, "easting"] = np.nan  # a rejected fix may have no position at all
    out = fill_gaps(df, max_gap_s=10)[0]
    assert len(out) == 100
    assert out["interpolated"].to_numpy()[40:45].all()
    assert np.isfinite(out["easting"]).all()
    assert not out["rejected"].any()


def test_pchip_keeps_real_fixes_and_monotone_data_monotone(track):
    df = track(200, u=0.4, noise_m=0.0, drop=range(50, 58))
    df["easting"] = 380000.0 + np.cumsum(np.abs(np.sin(np.arange(len(df)) / 7.0))) * 3.0
    out = fill_gaps(df, max_gap_s=10, method="pchip")[0]
    real = ~out["interpolated"].to_numpy()
    np.testing.assert_array_equal(out["easting"].to_numpy()[real], df["easting"].to_numpy())
    assert np.all(np.diff(out["easting"].to_numpy()) >= 0)


def test_input_is_not_modified(track):
    df = track(100, drop=[5, 6])
    before = df.copy(deep=True)
    fill_gaps(df)
    pd.testing.assert_frame_equal(df, before)


def test_several_drifters_each_on_their_own_interval(track):
    a = track(60, drifter="A", dt_s=1.0, drop=[3])
    b = track(60, drifter="B", dt_s=0.2, drop=[10, 11], t0="2024-03-01T00:00:07Z")
    out, report = fill_gaps(pd.concat([b, a], ignore_index=True), max_gap_s=1.0)
    rep = report["drifters"]
    assert rep["A"]["interval_s"] == 1.0 and rep["B"]["interval_s"] == 0.2
    assert out.groupby("drifter")["interpolated"].sum().to_dict() == {"A": 1, "B": 2}


@pytest.mark.parametrize(
    "mutate, message",
    [
        (lambda d: d.assign(easting=d["easting"].where(d.index != 3)), "NaN"),
        (lambda d: d.iloc[[0, 2, 1, 3, 4]].reset_index(drop=True), "not sorted"),
        (lambda d: pd.concat([d.iloc[:3], d.iloc[[2]], d.iloc[3:]], ignore_index=True), "duplicated time"),
        (lambda d: d.drop(columns=["northing"]), "missing column"),
    ],
)
def test_bad_input_is_reported_not_propagated(track, mutate, message):
    df = mutate(track(10))
    with pytest.raises(SchemaError, match=message):
        fill_gaps(df)


def test_bad_parameters():
    with pytest.raises(ValueError, match="max_gap_s"):
        fill_gaps(pd.DataFrame(), max_gap_s=-1)
    with pytest.raises(ValueError, match="method"):
        fill_gaps(pd.DataFrame(), method="cubic")


def test_detect_interval_is_the_mode_not_the_median():
    assert detect_interval_s([0, 1, 3, 20, 21]) == 1.0


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(
    holes=st.lists(st.tuples(st.integers(1, 380), st.integers(1, 25)), max_size=8),
    max_gap_s=st.integers(0, 15),
    method=st.sampled_from(["linear", "pchip"]),
)
def test_properties_real_fixes_unchanged_and_no_fill_across_long_gaps(track, holes, max_gap_s, method):
    drop = sorted({i for a, L in holes for i in range(a, min(a + L, 399))})
    df = track(400, noise_m=1.5, drop=drop, seed=len(drop))
    out = fill_gaps(df, max_gap_s=float(max_gap_s), method=method)[0]
    t_in = (df["time"] - df["time"].iloc[0]).dt.total_seconds().round().astype(int).to_numpy()
    t_out = (out["time"] - df["time"].iloc[0]).dt.total_seconds().round().astype(int).to_numpy()
    real = ~out["interpolated"].to_numpy()
    # real samples are exactly the input fixes, unchanged bit for bit
    np.testing.assert_array_equal(t_out[real], t_in)
    np.testing.assert_array_equal(out["easting"].to_numpy()[real], df["easting"].to_numpy())
    np.testing.assert_array_equal(out["northing"].to_numpy()[real], df["northing"].to_numpy())
    # time strictly increasing
    assert np.all(np.diff(t_out) > 0)
    # every hole between consecutive fixes: filled completely if short, untouched if long
    gaps = np.diff(t_in) - 1
    for a, g in zip(t_in[:-1], gaps):
        inside = (t_out > a) & (t_out <= a + g)
        if g == 0:
            continue
        if g <= max_gap_s:
            assert inside.sum() == g
        else:
            assert inside.sum() == 0
    # segments change exactly at long gaps
    n_long = int(np.sum(gaps > max_gap_s))
    assert out["segment"].max() == n_long
    assert np.all(np.diff(out["segment"].to_numpy()) >= 0)


def test_split_runs_docstring_case():
    s, e = split_runs([0, 1, 2, 5, 6, 10], max_missing=2)
    assert s.tolist() == [0, 10] and e.tolist() == [6, 10]


def test_rerunning_the_stage_changes_nothing(track):
    once, rep1 = fill_gaps(track(300, noise_m=1.0, drop=list(range(50, 55)) + list(range(100, 130))), max_gap_s=10)
    twice, rep2 = fill_gaps(once, max_gap_s=10)
    pd.testing.assert_frame_equal(twice, once)
    assert rep2["interpolated"] == rep1["interpolated"] == 5 and rep2["rows_out"] == rep1["rows_out"] == 300 - 30


def test_returns_frame_and_report_without_attrs(track):
    """The report is returned, not carried in attrs (pandas deep-copies attrs on every operation)."""
    out, report = fill_gaps(track(100, drop=[5, 6]), max_gap_s=10)
    assert out.attrs == {}
    assert report["rows_out"] == 100 and report["interpolated"] == 2
    assert report["drifters"]["D1"]["gaps_filled"] == 1


@pytest.mark.parametrize("unit", ["ns", "us", "ms"])
@pytest.mark.parametrize("tz", ["UTC", "Australia/Perth", None])
def test_times_of_any_unit_and_zone_come_out_utc_ns_on_the_grid(track, unit, tz):
    """Real fixes keep their instant, filled slots get the grid time, whatever the input's unit and zone."""
    df = track(60, drop=[10, 11, 30])
    t_utc = df["time"]
    t = t_utc.dt.as_unit(unit)
    t = t.dt.tz_convert(tz) if tz else t.dt.tz_localize(None)
    out = fill_gaps(df.assign(time=t), max_gap_s=10)[0]
    assert str(out["time"].dtype) == "datetime64[ns, UTC]"
    got = out["time"].array.asi8
    want = t_utc.iloc[0].value + 1_000_000_000 * np.arange(60)
    np.testing.assert_array_equal(got, want)
    assert out["interpolated"].to_numpy().nonzero()[0].tolist() == [10, 11, 30]
