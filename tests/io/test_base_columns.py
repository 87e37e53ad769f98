"""Numpy columns and DataFrames of the readers' contract (io/base.py) say the same thing.

``raw_columns`` is the pandas-free twin of ``make_raw``; ``columns_to_frame`` and
``frame_to_columns`` convert between the two; ``ReadResult`` builds whichever is asked for
from the one the reader gave; ``Codes`` keeps string columns as dictionary codes.
"""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from driftproc.io.base import (
    NAT,
    Codes,
    ReadResult,
    columns_to_frame,
    concat_columns,
    frame_to_columns,
    make_raw,
    raw_columns,
    take_columns,
)


def _cols():
    t = np.array([0, 10**9, NAT], np.int64)
    return raw_columns(3, time_ns=t, lat=[1.0, np.nan, 3.0], fix_quality=np.array([1.0, np.nan, 4.0]),
                       n_sats=[5, 6, 7], flag=[0, 1, 2])


def test_raw_columns_is_make_raw():
    t = np.array([0, 10**9, NAT], np.int64)
    want = make_raw(3, time=pd.to_datetime(t, unit="ns", utc=True), lat=[1.0, np.nan, 3.0],
                    fix_quality=np.array([1.0, np.nan, 4.0]), n_sats=[5, 6, 7], flag=[0, 1, 2])
    got = columns_to_frame(_cols())
    pd.testing.assert_frame_equal(got, want, check_exact=True)
    assert list(got.columns) == list(want.columns) and isinstance(got.index, pd.RangeIndex)


def test_frame_round_trip_and_codes():
    cols = _cols()
    cols["drifter"] = Codes(np.array([1, 0, 1], np.int32), ["B", "A"])
    df = columns_to_frame(cols)
    assert str(df["drifter"].dtype) == "str" and df["drifter"].tolist() == ["A", "B", "A"]
    assert df["time"].isna().tolist() == [False, False, True]
    back = frame_to_columns(df)
    np.testing.assert_array_equal(back["time"].view(np.int64), cols["time"].view(np.int64))
    assert back["lat"].dtype == np.float64 and back["n_sats"].dtype == np.int16
    assert isinstance(back["drifter"], pd.Series)  # strings stay pandas on the way back


def test_codes_helpers():
    c = Codes(np.array([2, 2, 0, 2], np.int32), ["x", "unused", "a"])
    f = c.first_use()
    assert f.names == ["a", "x"] and f.codes.tolist() == [0, 0, 1, 0]
    assert c.used().tolist() == [0, 2]
    assert c.sort_rank().tolist() == [0, 0, 2, 0]  # a < unused < x
    m = c.mapped(lambda s: "same")
    assert m.names == ["same"] and m.values().tolist() == ["same"] * 4
    parts = [{"d": Codes.constant(2, "B"), "v": np.arange(2.0)}, {"d": Codes.constant(1, "A"), "v": np.ones(1)}]
    cat = concat_columns(parts)
    assert cat["d"].values().tolist() == ["B", "B", "A"] and cat["v"].tolist() == [0.0, 1.0, 1.0]
    assert concat_columns([parts[0], {"d": Codes.constant(1, "A"), "v": np.ones(1, np.float32)}]) is None
    assert take_columns(cat, np.array([True, False, True]))["d"].values().tolist() == ["B", "A"]


def test_read_result_builds_the_other_form():
    r = ReadResult(columns=_cols(), path="x", format="nmea")
    assert r.n_rows == 3 and len(r.df) == 3
    r2 = ReadResult(df=r.df, path="x", format="csv")
    np.testing.assert_array_equal(r2.columns["lat"], r.columns["lat"])
    with pytest.raises(ValueError):
        ReadResult(path="x")


def test_times_of_any_unit_and_zone_become_utc_ns():
    t = pd.to_datetime(["2021-01-01 08:00:01"], utc=True)  # pandas 3: microseconds
    df = pd.DataFrame({"a": t, "b": t.tz_convert("Australia/Perth"), "c": t.tz_convert(None)})
    cols = frame_to_columns(df)
    want = np.datetime64("2021-01-01T08:00:01", "ns")
    assert cols["a"][0] == want and cols["b"][0] == want and cols["c"][0] == want


@pytest.mark.parametrize("codes", [
    Codes.constant(3, "D01"),
    Codes(np.array([1, 0, 1, 2], np.int32), ["b", "a", "c"]),
    Codes(np.zeros(0, np.int32), []),
    Codes(np.array([0, 0], np.int64), [5]),  # a name that is not a str yet
])
def test_codes_arrow_is_the_str_array_of_its_values(codes):
    want = pd.array(codes.values(), dtype="str")
    got = pd.array(codes.arrow(), dtype="str")
    assert got.dtype == want.dtype and type(got) is type(want)
    assert got._pa_array.equals(want._pa_array)  # same arrow type and values
    assert list(got) == [str(x) for x in codes.values()]
