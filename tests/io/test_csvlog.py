"""CSV reader: the real gpsd-derived exports with no mapping, and every mapping key."""

from __future__ import annotations

import csv

import numpy as np
import pandas as pd
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from driftproc.errors import ConfigError, DriftprocError, InputError, ParseError
from driftproc.io.base import RAW_COLUMNS, ReadResult
from driftproc.io.csvlog import CSV_MAPPING_KEYS, read_csv_log
from driftproc.schema import KNOT_MS, Flag


def write(tmp_path, text, name="log.csv"):
    p = tmp_path / name
    p.write_bytes(text.encode("utf-8") if isinstance(text, str) else text)
    return p


# ----------------------------------------------------------------------------- external
@pytest.mark.parametrize("name", ["east_gnss.csv", "west_gnss.csv"])
def test_adsb_exports_read_without_mapping(adsb_dir, name):
    path = adsb_dir / name
    with open(path, newline="") as fh:  # the stdlib csv module as the independent reference
        rows = list(csv.DictReader(fh))
    r = read_csv_log(path)
    df = r.df
    assert r.format == "csv" and r.n_bad == 0 and r.n_records == len(rows) == len(df)
    assert r.info["columns"] == {
        "lat": "lat", "lon": "lon", "time": "timestamp_utc", "alt": "alt_m", "hdop": "hdop",
        "n_sats": "sats_used", "fix_mode": "mode", "sog": "speed_mps", "cog": "track_deg",
    }  # fmt: skip
    assert list(df.columns[: len(RAW_COLUMNS)]) == RAW_COLUMNS
    np.testing.assert_allclose(df.lat, [float(x["lat"]) for x in rows], rtol=0, atol=0)
    np.testing.assert_allclose(df.lon, [float(x["lon"]) for x in rows], rtol=0, atol=0)
    np.testing.assert_allclose(df.alt, [float(x["alt_m"]) for x in rows], rtol=0, atol=0)
    np.testing.assert_allclose(df.hdop, [float(x["hdop"]) for x in rows], rtol=1e-6)
    assert df.n_sats.tolist() == [int(x["sats_used"]) for x in rows]
    t_ref = pd.to_datetime([x["timestamp_utc"] for x in rows], utc=True)
    assert (df.time.to_numpy() == t_ref.to_numpy()).all()
    # gpsd mode 2 -> FIX_2D advisory flag, mode 3 -> plain fix
    mode = np.array([int(x["mode"]) for x in rows])
    is2d = (df.flag.to_numpy() & Flag.FIX_2D) != 0
    assert (is2d == (mode == 2)).all()
    assert (df.fix_quality.to_numpy()[mode >= 2] == 1).all()
    # extras kept as-is, numeric ones as numbers
    assert (df.hostname == rows[0]["hostname"]).all()
    np.testing.assert_allclose(df.climb_mps, [float(x["climb_mps"] or "nan") for x in rows])
    # the README's oddity: every epoch is written twice; the reader keeps both, ingest flags them
    assert df.time.duplicated().sum() >= 0.45 * len(df)


def test_adsb_east_has_many_2d_fixes(adsb_dir):
    df = read_csv_log(adsb_dir / "east_gnss.csv").df
    n2d = int(((df.flag.to_numpy() & Flag.FIX_2D) != 0).sum())
    assert n2d == 3390  # counted independently: awk -F, '$9 == 2' east_gnss.csv | wc -l


# ----------------------------------------------------------------------------- mapping
def test_headerless_by_index_ddmm_hemispheres_and_two_time_columns(tmp_path):
    text = (
        "01/03/24,10:00:00.5,3157.0000,S,11545.0000,E,2.0,7\n"
        "01/03/24,10:00:01.5,3157.0060,S,11545.0060,E,4.0,7\n"
    )
    m = dict(header=False, date=0, time=1, lat=2, lat_hemisphere=3, lon=4, lon_hemisphere=5,
             sog=6, n_sats=7, coord_format="ddmm", date_format="%d/%m/%y", time_format="%H:%M:%S.%f",
             sog_unit="knots")
    r = read_csv_log(write(tmp_path, text), mapping=m)
    df = r.df
    np.testing.assert_allclose(df.lat, [-(31 + 57.0 / 60), -(31 + 57.006 / 60)], rtol=0, atol=1e-12)
    np.testing.assert_allclose(df.lon, [115 + 45.0 / 60, 115 + 45.006 / 60], rtol=0, atol=1e-12)
    np.testing.assert_allclose(df.sog, [2.0 * KNOT_MS, 4.0 * KNOT_MS], rtol=1e-6)
    assert df.time.tolist() == [pd.Timestamp("2024-03-01 10:00:00.5", tz="UTC"),
                                pd.Timestamp("2024-03-01 10:00:01.5", tz="UTC")]
    assert df.n_sats.tolist() == [7, 7]


def test_timezone_offset_and_iana_name(tmp_path):
    p = write(tmp_path, "time,lat,lon\n2024-01-15 10:00:00,1,2\n2024-07-15 10:00:00,1,2\n")
    t = read_csv_log(p, mapping={"timezone": "+08:00"}).df.time
    assert t.tolist() == [pd.Timestamp("2024-01-15 02:00", tz="UTC"), pd.Timestamp("2024-07-15 02:00", tz="UTC")]
    assert read_csv_log(p, mapping={"timezone": -3.5}).df.time[0] == pd.Timestamp("2024-01-15 13:30", tz="UTC")
    # Sydney: +11 in January (daylight saving), +10 in July
    t = read_csv_log(p, mapping={"timezone": "Australia/Sydney"}).df.time
    assert t.tolist() == [pd.Timestamp("2024-01-14 23:00", tz="UTC"), pd.Timestamp("2024-07-15 00:00", tz="UTC")]
    # an explicit offset in the data wins over the configured zone
    p2 = write(tmp_path, "time,lat,lon\n2024-01-15T10:00:00+02:00,1,2\n", "z.csv")
    assert read_csv_log(p2, mapping={"timezone": "+08:00"}).df.time[0] == pd.Timestamp("2024-01-15 08:00", tz="UTC")
    with pytest.raises(ConfigError, match="Mars/Olympus"):
        read_csv_log(p, mapping={"timezone": "Mars/Olympus"})


def test_speed_units(tmp_path):
    p = write(tmp_path, "time,lat,lon,v\n2024-01-01T00:00:00Z,1,2,36\n")
    kmh = read_csv_log(p, mapping={"sog": "v", "sog_unit": "km/h"}).df.sog[0]
    np.testing.assert_allclose(kmh, 10.0, rtol=1e-6)
    ms = read_csv_log(p, mapping={"sog": "v"}).df.sog[0]
    np.testing.assert_allclose(ms, 36.0, rtol=1e-6)
    p2 = write(tmp_path, "time,lat,lon,speed_kmh\n2024-01-01T00:00:00Z,1,2,36\n", "b.csv")
    np.testing.assert_allclose(read_csv_log(p2).df.sog[0], 10.0, rtol=1e-6)  # unit from the name


def test_extra_columns_prefix_none_and_list(tmp_path):
    p = write(tmp_path, "time,lat,lon,temp,note\n2024-01-01T00:00:00Z,1,2,20.5,ok\n")
    df = read_csv_log(p).df
    assert df.temp.dtype == np.float64 and df.temp[0] == 20.5 and df.note[0] == "ok"
    df = read_csv_log(p, mapping={"extra_prefix": "x_"}).df
    assert {"x_temp", "x_note"} <= set(df.columns)
    df = read_csv_log(p, mapping={"extra_columns": "none"}).df
    assert list(df.columns) == RAW_COLUMNS
    df = read_csv_log(p, mapping={"extra_columns": ["note"]}).df
    assert list(df.columns) == RAW_COLUMNS + ["note"]
    with pytest.raises(ConfigError, match="nope"):
        read_csv_log(p, mapping={"extra_columns": ["nope"]})


def test_drifter_column(tmp_path):
    p = write(tmp_path, "drifter_id,time,lat,lon\nA,2024-01-01T00:00:00Z,1,2\nB,2024-01-01T00:00:00Z,3,4\n")
    df = read_csv_log(p).df
    assert df.drifter.tolist() == ["A", "B"]
    p2 = write(tmp_path, "buoy;t;la;lo\n7;2024-01-01T00:00:00Z;1;2\n", "b.csv")
    df = read_csv_log(p2, mapping={"drifter": "buoy", "time": "t", "lat": "la", "lon": "lo"}).df
    assert df.drifter.tolist() == ["7"]


def test_bad_rows_are_skipped_and_counted(tmp_path):
    text = (
        "time,lat,lon,hdop\n"
        "2024-01-01T00:00:00Z,1.0,2.0,0.9\n"
        "2024-01-01T00:00:01Z,abc,2.0,0.9\n"  # bad number
        "not a time,1.0,2.0,0.9\n"  # bad time
        "2024-01-01T00:00:03Z,1.0,2.0,0.9,extra,fields\n"  # too many fields
        "2024-01-01T00:00:04Z,,,\n"  # empty cells: kept, NaN
        "2024-01-01T00:00:05Z,1.0,2.0,0.9\n"
    )
    r = read_csv_log(write(tmp_path, text))
    assert r.n_records == 6 and r.n_bad == 3
    assert r.bad_reasons == {"bad_time": 1, "bad_number": 1, "too_many_fields": 1}
    assert len(r.df) == 3
    assert np.isnan(r.df.lat[1]) and r.df.time[1] == pd.Timestamp("2024-01-01 00:00:04", tz="UTC")
    assert any("3 bad rows" in w for w in r.warnings)


def test_bad_hemisphere(tmp_path):
    text = "t,lat,ns,lon,ew\n2024-01-01T00:00:00Z,3157.0,S,11545.0,E\n2024-01-01T00:00:01Z,3157.0,Q,11545.0,E\n"
    r = read_csv_log(write(tmp_path, text), mapping={"coord_format": "ddmm", "time": "t"})
    assert r.bad_reasons == {"bad_hemisphere": 1} and len(r.df) == 1 and r.df.lat[0] < 0


def test_semicolon_decimal_comma_comments_and_bom(tmp_path):
    text = "\ufeff# exported by a logger\n# unit: degrees\ntime;lat;lon\n2024-01-01T00:00:00Z;-31,5;115,25\n"
    r = read_csv_log(write(tmp_path, text), mapping={"decimal": ","})
    np.testing.assert_allclose([r.df.lat[0], r.df.lon[0]], [-31.5, 115.25])
    assert r.info["delimiter"] == ";"


def test_unix_time_and_whitespace(tmp_path):
    p = write(tmp_path, "t lat lon\n1709287200.25 1 2\n")
    df = read_csv_log(p, mapping={"time": "t", "time_format": "unix_s"}).df
    assert df.time[0] == pd.Timestamp("2024-03-01 10:00:00.25", tz="UTC")


def test_time_of_day_only(tmp_path):
    p = write(tmp_path, "time,lat,lon\n235959.5,1,2\n000000.5,1,2\n")  # NMEA-style hhmmss.ss
    r = read_csv_log(p)
    assert r.df.time.isna().all() and ((r.df.flag.to_numpy() & Flag.NO_DATE) != 0).all()
    np.testing.assert_allclose(r.df.time_of_day_s, [86399.5, 0.5])
    # with the date of the first row, the fall past 00:00 advances the day
    t = read_csv_log(p, date="2024-02-28").df.time
    assert t.tolist() == [pd.Timestamp("2024-02-28 23:59:59.5", tz="UTC"),
                          pd.Timestamp("2024-02-29 00:00:00.5", tz="UTC")]
    p2 = write(tmp_path, "time,lat,lon\n10:00:00,1,2\n", "b.csv")
    assert read_csv_log(p2, date="2024-01-01").df.time[0] == pd.Timestamp("2024-01-01 10:00", tz="UTC")


def test_unknown_key_and_bad_values_are_config_errors(tmp_path):
    p = write(tmp_path, "time,lat,lon\n2024-01-01T00:00:00Z,1,2\n")
    with pytest.raises(ConfigError, match="'latitude_col'"):
        read_csv_log(p, mapping={"latitude_col": "lat"})
    with pytest.raises(ConfigError, match="'Breite'.*columns are time, lat, lon"):
        read_csv_log(p, mapping={"lat": "Breite"})
    with pytest.raises(ConfigError, match="coord_format"):
        read_csv_log(p, mapping={"coord_format": "dms"})
    with pytest.raises(ConfigError, match="sog_unit"):
        read_csv_log(p, mapping={"sog_unit": "mph"})
    with pytest.raises(ConfigError, match="header"):
        read_csv_log(p, mapping={"header": "yes"})
    with pytest.raises(ConfigError, match="only 3 columns"):
        read_csv_log(p, mapping={"lat": 5})


def test_every_documented_key_is_accepted(tmp_path):
    assert all(isinstance(v, str) and v for v in CSV_MAPPING_KEYS.values())
    p = write(tmp_path, "a,b,c,d\n2024-01-01T00:00:00Z,1,2,x\n")
    full = dict(header=True, delimiter=",", decimal=".", comment="#", skip_rows=0, time="a", lat="b",
                lon="c", coord_format="degrees", timezone="UTC", extra_columns="all", extra_prefix="")
    assert len(read_csv_log(p, mapping=full).df) == 1


def test_no_position_columns_empty_and_all_bad(tmp_path):
    with pytest.raises(ParseError, match="no latitude/longitude"):
        read_csv_log(write(tmp_path, "time,x,y\n2024-01-01T00:00:00Z,1,2\n"))
    with pytest.raises(InputError, match="empty"):
        read_csv_log(write(tmp_path, "", "e.csv"))
    with pytest.raises(ParseError, match="no usable row"):
        read_csv_log(write(tmp_path, "time,lat,lon\nxx,1,2\n", "b.csv"))
    with pytest.raises(InputError, match="missing.csv"):
        read_csv_log(tmp_path / "missing.csv")


def test_large_file_is_vectorised(tmp_path):
    # 50k rows through the vectorised path (no per-row Python loop): exact round trip
    n = 50_000
    t = pd.date_range("2024-01-01", periods=n, freq="250ms", tz="UTC")
    df0 = pd.DataFrame({"time": t.strftime("%Y-%m-%dT%H:%M:%S.%fZ"), "lat": np.linspace(-31, -30, n),
                        "lon": np.linspace(115, 116, n)})
    p = tmp_path / "big.csv"
    df0.to_csv(p, index=False)
    df = read_csv_log(p).df
    assert len(df) == n
    assert (df.time.to_numpy() == t.to_numpy()).all()
    np.testing.assert_allclose(df.lat, df0.lat, rtol=0, atol=1e-12)


# ----------------------------------------------------------------------------- properties
def _check(path, mapping=None):
    try:
        r = read_csv_log(path, mapping=mapping)
    except DriftprocError:
        return
    assert isinstance(r, ReadResult)
    assert r.n_bad >= 0 and len(r.df) + r.n_bad <= r.n_records + 1
    assert list(r.df.columns[: len(RAW_COLUMNS)]) == RAW_COLUMNS


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(st.binary(max_size=600))
def test_property_arbitrary_bytes_never_crash(tmp_path, data):
    _check(write(tmp_path, data, "fuzz.csv"))


_cell = st.one_of(
    st.sampled_from(["", "1.5", "-31.95", "abc", "2024-01-01T00:00:00Z", "10:00:00", "N", "S", '"', "nan"]),
    st.text(alphabet=",;\t|\"'#\n 0123456789.-:TZabc", max_size=8),
)


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(st.lists(st.lists(_cell, min_size=1, max_size=5), min_size=1, max_size=8),
       st.sampled_from([None, {"header": False, "lat": 0, "lon": 1}, {"coord_format": "ddmm"}]))
def test_property_csvish_text_never_crashes(tmp_path, rows, mapping):
    text = "time,lat,lon,ns\n" + "\n".join(",".join(r) for r in rows)
    _check(write(tmp_path, text, "fuzz2.csv"), mapping)


def test_times_pandas_cannot_hold_and_mixed_offsets(tmp_path):
    # found by fuzzing: year 1 / 9999 are bad times (outside datetime64[ns]), not a crash;
    # mixed offsets in one column are each converted to UTC
    text = ("time,lat,lon\n0001-01-01T00:00:00,1,2\n9999-12-31T23:59:59,1,2\n"
            "2024-01-01T10:00:00+05,1,2\n2024-01-01T10:00:00Z,1,2\n")
    r = read_csv_log(write(tmp_path, text))
    assert r.bad_reasons == {"bad_time": 2}
    assert r.df.time.tolist() == [pd.Timestamp("2024-01-01 05:00", tz="UTC"),
                                  pd.Timestamp("2024-01-01 10:00", tz="UTC")]
    d = "date,time,lat,lon\n0001-01-12,10:00:00,1,2\n2024-01-12,10:00:00,1,2\n"
    r = read_csv_log(write(tmp_path, d, "d.csv"))
    assert r.bad_reasons == {"bad_time": 1} and r.df.time[0] == pd.Timestamp("2024-01-12 10:00", tz="UTC")


def test_unparseable_times_quote_one_value_and_the_format_expected(tmp_path):
    """Issue 14: the error shows one offending value and the format, not a Python dict."""
    p = write(tmp_path, "time,lat,lon\nday 3 10h00,-31.9,115.7\nday 3 10h01,-31.9,115.7\n", "t.csv")
    with pytest.raises(ParseError) as ei:
        read_csv_log(p)
    msg = str(ei.value)
    assert "time 'day 3 10h00' is not an ISO 8601 date-time" in msg and "time_format" in msg
    assert "{" not in msg and "\n" not in msg
    with pytest.raises(ParseError, match=r"time '2024-01-01T00:00:00Z' is not in the time_format '%d/%m/%Y %H:%M:%S'"):
        read_csv_log(write(tmp_path, "time,lat,lon\n2024-01-01T00:00:00Z,-31.9,115.7\n", "u.csv"),
                     mapping={"time_format": "%d/%m/%Y %H:%M:%S"})
    with pytest.raises(ParseError, match=r"lat 'abc' is not a number"):
        read_csv_log(write(tmp_path, "time,lat,lon\n2024-01-01T00:00:00Z,abc,115.7\n", "n.csv"))
