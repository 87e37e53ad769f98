"""UBX reader: against gpsd's decoded fixes, pyubx2's expected strings and the GGA of the same epochs."""

from __future__ import annotations

import functools
import json
import re
import struct

import numpy as np
import pandas as pd
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from pyubx2 import UBXMessage

from driftproc.errors import DriftprocError, ParseError
from driftproc.io.base import RAW_COLUMNS, ReadResult
from driftproc.io.ubx import read_ubx, ubx_fix_quality
from driftproc.schema import FixQuality, Flag


@functools.cache
def pvt_at(i: int) -> bytes:
    """The i-th of a series of 1 Hz NAV-PVT frames (iTOW = 1000 (i + 1) ms), cached."""
    return pvt(iTOW=1000 * (i + 1), second=i)


def pvt(**kw) -> bytes:
    """A NAV-PVT frame serialised by pyubx2 (lat/lon in degrees, mm, mm/s)."""
    args = dict(iTOW=1000, year=2024, month=3, day=1, hour=10, min=0, second=0, validDate=1, validTime=1,
                fixType=3, gnssFixOk=1, numSV=9, lat=-31.95, lon=115.75, hMSL=1500, hAcc=900, gSpeed=250,
                velN=200, velE=-150, headMot=323.1)
    args.update(kw)
    return UBXMessage("NAV", "NAV-PVT", 0, **args).serialize()


def ubx_frame(cls: int, mid: int, payload: bytes) -> bytes:
    """A UBX frame with its 8-bit Fletcher checksum over class, id, length and payload."""
    body = bytes([cls, mid]) + struct.pack("<H", len(payload)) + payload
    a = b = 0
    for x in body:
        a = (a + x) & 0xFF
        b = (b + a) & 0xFF
    return b"\xb5\x62" + body + bytes([a, b])


def fields(s: str) -> dict:
    """key=value pairs of one of pyubx2's expected message strings."""
    out = {}
    for k, v in re.findall(r"(\w+)=([^,)]*)", s):
        try:
            out[k] = int(v)
        except ValueError:
            try:
                out[k] = float(v)
            except ValueError:
                out[k] = v
    return out


@pytest.fixture(scope="module")
def expected(pyubx2_dir):
    return json.loads((pyubx2_dir / "expected_from_test_stream.json").read_text())


def msgs(expected, test, ident):
    return [fields(s) for s in expected[test]["expected"] if s.startswith(f"<UBX({ident},") or
            s.startswith(f"<NMEA({ident},")]


def utc(f: dict) -> pd.Timestamp:
    return pd.Timestamp(f["year"], f["month"], f["day"], f["hour"], f["min"], f["second"], tz="UTC") + \
        pd.Timedelta(f["nano"], "ns")


# ----------------------------------------------------------------------------- gpsd
#: UBX-only gpsd logs with a NAV-PVT (or HNR-PVT) solution
GPSD_UBX = ["ublox-lea-m8f.log", "ublox-neo-m8n.log", "ublox-neo-m8p.log", "ublox-neo-m8u-hnr.log",
            "ublox-zed-f9p-hp.log", "ublox-zed-f9p-rtk.log", "ublox-zed-f9p-sfrbx.log"]


@pytest.fixture(scope="module")
def gpsd_fixes(gpsd_dir):
    g = pd.read_csv(gpsd_dir / "gpsd_expected_tpv_fixes.csv")
    g["t"] = pd.to_datetime(g["time"], utc=True, format="ISO8601").astype("datetime64[ns, UTC]")
    return g


@pytest.mark.parametrize("log", GPSD_UBX)
def test_every_gpsd_fix_is_found(gpsd_dir, gpsd_fixes, log):
    r = read_ubx(gpsd_dir / log)
    df = r.df.sort_values("time")
    g = gpsd_fixes[gpsd_fixes.log == log].sort_values("t")
    assert len(g) > 5
    m = pd.merge_asof(g, df, left_on="t", right_on="time", direction="nearest",
                      tolerance=pd.Timedelta("1ms"), suffixes=("_g", ""))
    # gpsd prints ms; our times keep NAV-PVT's nano (clock bias, < 0.5 ms here)
    assert m.lat.notna().all(), f"{(~m.lat.notna()).sum()} gpsd fixes of {log} not found"
    np.testing.assert_allclose(m.lat, m.lat_g, rtol=0, atol=1e-7)
    np.testing.assert_allclose(m.lon, m.lon_g, rtol=0, atol=1e-7)
    np.testing.assert_allclose(m.sog, m.speed_mps, rtol=0, atol=1e-3)
    # altMSL and eph: gpsd takes NAV-PVT's mm values; with NAV-HPPOSLLH we keep its 0.1 mm ones
    atol = 1e-3 if r.info["n_hp_refined"] else 1e-6
    np.testing.assert_allclose(m.alt, m.altMSL, rtol=0, atol=atol)
    np.testing.assert_allclose(m.h_acc, m.eph, rtol=0, atol=atol)
    # gpsd reports a first epoch later than the receiver: we have at least as many rows
    assert len(df) >= len(g)
    # fix: gpsd's mode 3 is our GPS/DGPS/RTK; a deliberate difference: fixType 5 "time only"
    # (the LEA-M8F timing receiver, gpsd status 7 = TIME) is gpsd mode 3 but NO_FIX here,
    # since a surveyed-in timing position is not a drifter fix
    tonly = m.fix_type == 5
    assert (m.fix_quality[tonly] == FixQuality.NO_FIX).all()
    assert (m.status[tonly] == 7).all()
    assert m.fix_quality[~tonly & (m["mode"] == 3)].isin([1, 2, 4, 5]).all()


def test_gpsd_specific_logs(gpsd_dir):
    rtk = read_ubx(gpsd_dir / "ublox-zed-f9p-rtk.log").df  # INDEX: "3D RTK Float"
    assert (rtk.fix_quality == FixQuality.RTK_FLOAT).all()
    assert ((rtk.flag.to_numpy() & Flag.RTK) != 0).all()
    hnr = read_ubx(gpsd_dir / "ublox-neo-m8u-hnr.log")
    assert hnr.info["position_message"] == "HNR-PVT" and hnr.info["ignored"] == {"NAV-PVT": 1}
    assert len(hnr.df) == hnr.info["messages"]["HNR-PVT"] == 12
    hp = read_ubx(gpsd_dir / "ublox-zed-f9p-hp.log")
    assert hp.info["n_hp_refined"] == len(hp.df) == 29
    # NAV-DOP of the same iTOW gives hdop
    assert hp.df.hdop.notna().all()
    # a log whose only solution is NAV-SOL is not read (documented), with a clear error
    with pytest.raises(ParseError, match="ublox-neo-m8t.log: no UBX navigation solution"):
        read_ubx(gpsd_dir / "ublox-neo-m8t.log")


def test_mixed_gpsd_log_lat_lon(gpsd_dir, gpsd_fixes):
    # UBX+NMEA: gpsd merges both protocols, so only positions are compared
    df = read_ubx(gpsd_dir / "ublox8-uniqid-monhw.log").df
    g = gpsd_fixes[gpsd_fixes.log == "ublox8-uniqid-monhw.log"]
    m = pd.merge_asof(df.sort_values("time"), g.sort_values("t"), left_on="time", right_on="t",
                      direction="nearest", tolerance=pd.Timedelta("1ms"), suffixes=("", "_g"))
    assert len(df) == 7 and m.lat_g.notna().all()
    np.testing.assert_allclose(m.lat, m.lat_g, rtol=0, atol=1e-7)


# ----------------------------------------------------------------------------- pyubx2
def test_nav_pvt_against_pyubx2_expected(pyubx2_dir, expected):
    for test, log in (("testNAVLOG", "pygpsdata-NAV.log"), ("testMIXEDUBXFILT", "pygpsdata-MIXED3.log")):
        exp = msgs(expected, test, "NAV-PVT")
        df = read_ubx(pyubx2_dir / log).df
        assert len(df) == len(exp) > 0
        for row, f in zip(df.itertuples(), exp):
            assert row.time == utc(f)
            np.testing.assert_allclose([row.lat, row.lon], [f["lat"], f["lon"]], rtol=0, atol=1e-12)
            np.testing.assert_allclose(row.alt, f["hMSL"] / 1000, rtol=0, atol=1e-9)
            np.testing.assert_allclose(row.h_acc, f["hAcc"] / 1000, rtol=1e-6)
            np.testing.assert_allclose(row.sog, f["gSpeed"] / 1000, rtol=1e-6)
            np.testing.assert_allclose([row.vel_n, row.vel_e], [f["velN"] / 1000, f["velE"] / 1000], rtol=1e-9)
            assert row.n_sats == f["numSV"]
            np.testing.assert_allclose(row.pdop, f["pDOP"], rtol=1e-6)
    # pygpsdata-NAV.log: fixType 3 with diffSoln -> DGPS, and NAV-DOP's hDOP
    df = read_ubx(pyubx2_dir / "pygpsdata-NAV.log").df
    assert df.fix_quality[0] == FixQuality.DGPS
    np.testing.assert_allclose(df.hdop[0], msgs(expected, "testNAVLOG", "NAV-DOP")[0]["hDOP"], rtol=1e-6)


def test_hnr_pvt_against_pyubx2_expected(pyubx2_dir, expected):
    exp = msgs(expected, "testHNRLOG", "HNR-PVT")
    df = read_ubx(pyubx2_dir / "pygpsdata-HNR.log").df
    assert len(df) == len(exp) == 13
    assert df.time.tolist() == [utc(f) for f in exp]
    np.testing.assert_allclose(df.lat, [f["lat"] for f in exp], rtol=0, atol=1e-12)
    np.testing.assert_allclose(df.cog, [f["headMot"] for f in exp], rtol=1e-6)
    assert df.vel_n.isna().all() and (df.n_sats == -1).all()


def test_hpposllh_without_pvt_has_no_date(pyubx2_dir, expected):
    exp = msgs(expected, "testNAVHPPOS", "NAV-HPPOSLLH")
    r = read_ubx(pyubx2_dir / "pygpsdata-NAVHPPOS.log")
    assert len(r.df) == len(exp) == 2 and r.df.time.isna().all()
    assert ((r.df.flag.to_numpy() & Flag.NO_DATE) != 0).all()
    np.testing.assert_allclose(r.df.lat, [f["lat"] for f in exp], rtol=0, atol=1e-12)
    np.testing.assert_allclose(r.df.alt, [f["hMSL"] / 1000 for f in exp], rtol=0, atol=1e-9)
    # pyubx2 prints iTOW as a UTC time of day: GPS time of week - 18 leap seconds, mod 1 day
    tod = [pd.Timedelta(seconds=(int(ms) // 1000 - 18) % 86400) for ms in r.df.itow_ms]
    assert [str(t).split()[-1] for t in tod] == [f["iTOW"] for f in exp]


def test_nav_pvt_agrees_with_gga_of_same_epoch(pyubx2_dir, expected):
    # pygpsdata-MIXED3.log: each epoch has NAV-PVT and GPGGA (from pynmeagps, an independent decoder)
    gga = msgs(expected, "testMIXEDNMEAFILT", "GPGGA")
    df = read_ubx(pyubx2_dir / "pygpsdata-MIXED3.log").df
    tod = df.time.dt.round("1s").dt.strftime("%H:%M:%S").tolist()
    assert len(gga) == 2
    for g in gga:
        i = tod.index(g["time"])  # GGA's hhmmss of the same epoch (ValueError if absent)
        # GGA carries 1e-7 minutes (~2e-9 deg) but the receiver rounds to ~1e-7 deg
        np.testing.assert_allclose([df.lat[i], df.lon[i]], [g["lat"], g["lon"]], rtol=0, atol=1e-6)
        np.testing.assert_allclose(df.alt[i], g["alt"], rtol=0, atol=0.06)  # GGA alt has 0.1 m
        assert df.n_sats[i] == g["numSV"]


def test_bad_checksums_counted_good_messages_kept(pyubx2_dir):
    good = read_ubx(pyubx2_dir / "pygpsdata-MIXED3.log").df
    r = read_ubx(pyubx2_dir / "pygpsdata-MIXED3BADCK.log")
    assert r.n_bad == 1 and r.bad_reasons == {"bad_checksum": 1}
    assert len(r.df) == 1  # the second NAV-PVT is the corrupt one
    assert r.df.time[0] == good.time[0]
    np.testing.assert_allclose([r.df.lat[0], r.df.lon[0]], [good.lat[0], good.lon[0]], rtol=0, atol=0)
    assert any("bad_checksum" in w for w in r.warnings)
    r2 = read_ubx(pyubx2_dir / "pygpsdata-BADCK2.log")
    assert r2.bad_reasons == {"bad_checksum": 1} and len(r2.df) == 1 and r2.n_records == 26


def test_truncated_end_is_counted(pyubx2_dir):
    r = read_ubx(pyubx2_dir / "pygpsdata-BADNMEAEOF.log")
    assert len(r.df) == 2 and r.bad_reasons == {"truncated": 1}


def test_no_solution_is_parse_error(pyubx2_dir):
    with pytest.raises(ParseError, match="pygpsdata-ITER.log: no UBX navigation solution"):
        read_ubx(pyubx2_dir / "pygpsdata-ITER.log")


# ----------------------------------------------------------------------------- synthetic
def write(tmp_path, data: bytes, name="log.ubx"):
    p = tmp_path / name
    p.write_bytes(data)
    return p


def test_units_and_extras(tmp_path):
    df = read_ubx(write(tmp_path, pvt(nano=-250_000_000, second=1))).df
    assert list(df.columns[: len(RAW_COLUMNS)]) == RAW_COLUMNS
    row = df.iloc[0]
    assert row.time == pd.Timestamp("2024-03-01 10:00:00.75", tz="UTC")  # 10:00:01 - 0.25 s
    np.testing.assert_allclose([row.alt, row.h_acc, row.sog], [1.5, 0.9, 0.25], rtol=1e-6)
    np.testing.assert_allclose([row.vel_n, row.vel_e], [0.2, -0.15], rtol=1e-9)
    np.testing.assert_allclose(row.cog, 323.1, rtol=1e-6)
    assert row.fix_type == 3 and row.itow_ms == 1000 and np.isnan(row.hdop)


def test_fix_mapping():
    # (fixType, gnssFixOk, diffSoln, carrSoln) -> (quality, flags): the table in the module docstring
    cases = [
        ((0, 0, 0, 0), FixQuality.NO_FIX, Flag.NO_FIX),
        ((1, 1, 0, 0), FixQuality.ESTIMATED, Flag.SIMULATED),
        ((2, 1, 0, 0), FixQuality.GPS, Flag.FIX_2D),
        ((3, 1, 0, 0), FixQuality.GPS, 0),
        ((4, 1, 0, 0), FixQuality.GPS, 0),
        ((5, 1, 0, 0), FixQuality.NO_FIX, Flag.NO_FIX),
        ((3, 1, 1, 0), FixQuality.DGPS, Flag.DGPS),
        ((3, 1, 1, 1), FixQuality.RTK_FLOAT, Flag.RTK),
        ((3, 1, 1, 2), FixQuality.RTK_FIXED, Flag.RTK),
        ((2, 1, 1, 0), FixQuality.DGPS, Flag.DGPS | Flag.FIX_2D),
        ((3, 0, 1, 2), FixQuality.NO_FIX, Flag.NO_FIX),
    ]
    q, f = ubx_fix_quality(*np.array([c[0] for c in cases]).T)
    assert q.tolist() == [int(c[1]) for c in cases]
    assert f.tolist() == [int(c[2]) for c in cases]


def test_invalid_date_time_and_position(tmp_path):
    data = pvt(validDate=0) + pvt(iTOW=2000, validTime=0) + pvt(iTOW=3000, invalidLlh=1) + pvt(iTOW=4000)
    df = read_ubx(write(tmp_path, data)).df
    assert df.time.isna().tolist() == [True, True, False, False]
    nd = (df.flag.to_numpy() & Flag.NO_DATE) != 0
    assert nd.tolist() == [True, True, False, False]
    assert np.isnan(df.lat[2]) and df.flag[2] & Flag.NO_POSITION
    assert df.lat[3] == -31.95


def test_dop_and_hpposllh_join_by_itow(tmp_path):
    dop = UBXMessage("NAV", "NAV-DOP", 0, iTOW=2000, hDOP=0.8).serialize()
    # NAV-HPPOSLLH packed by hand (u-blox interface description: 1e-7 deg + 1e-9 deg parts, mm + 0.1 mm)
    payload = struct.pack("<B2sBIiiiibbbbII", 0, b"\0\0", 0, 1000, 1157500000, -319500001, 0, 1500,
                          0, -23, 0, 5, 1234, 0)
    hp = ubx_frame(0x01, 0x14, payload)
    df = read_ubx(write(tmp_path, hp + pvt() + pvt(iTOW=2000, second=1) + dop)).df
    assert np.isnan(df.hdop[0])
    np.testing.assert_allclose(df.hdop[1], 0.8, rtol=1e-6)
    np.testing.assert_allclose(df.lat[0], -31.950000123, rtol=0, atol=1e-12)
    np.testing.assert_allclose([df.alt[0], df.h_acc[0]], [1.5005, 0.1234], rtol=1e-6)
    assert df.lat[1] == -31.95


def test_nmea_and_garbage_between_frames_are_skipped(tmp_path):
    gga = b"$GPGGA,100000,3157.0000,S,11545.0000,E,1,09,0.9,1.5,M,0,M,,*4C\r\n"
    noise = bytes([0x00, 0x11, 0x42, 0xFF]) * 20
    data = b"# comment header\n" + pvt() + noise + gga + pvt(iTOW=2000, second=1) + noise + pvt(iTOW=3000, second=2)
    r = read_ubx(write(tmp_path, data))
    assert len(r.df) == 3 and r.n_bad == 0
    assert r.df.itow_ms.tolist() == [1000, 2000, 3000]


# ----------------------------------------------------------------------------- properties
def _check(path):
    try:
        r = read_ubx(path)
    except DriftprocError:
        return None
    assert isinstance(r, ReadResult) and r.n_bad >= 0 and len(r.df) <= r.n_records
    return r


@settings(max_examples=200, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(st.binary(max_size=600))
def test_property_arbitrary_bytes_never_crash(tmp_path, data):
    _check(write(tmp_path, data, "fuzz.ubx"))


@settings(max_examples=100, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(st.lists(st.one_of(st.just(b"PVT"), st.binary(max_size=40),
                          st.sampled_from([b"$", b"$GP", b"\xb5b", b"\xb5b\x01\x07", b"\xd3\x00", b"\n"])),
                max_size=12))
def test_property_frames_in_hostile_bytes(tmp_path, parts):
    data = b"".join(pvt_at(0) if p == b"PVT" else p for p in parts)
    _check(write(tmp_path, data, "fuzz2.ubx"))


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(st.lists(st.binary(max_size=30).map(lambda b: bytes(x for x in b if x not in (0x24, 0xB5, 0xD3))),
                min_size=1, max_size=6))
def test_property_garbage_without_sync_bytes_loses_no_frame(tmp_path, gaps):
    # bytes that cannot start a UBX, NMEA or RTCM frame never hide an intact NAV-PVT
    frames = [pvt_at(i) for i in range(len(gaps))]
    data = b"".join(g + f for g, f in zip(gaps, frames))
    r = read_ubx(write(tmp_path, data, "fuzz3.ubx"))
    assert r.df.itow_ms.tolist() == [1000 * (i + 1) for i in range(len(gaps))]
