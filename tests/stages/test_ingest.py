"""Ingest stage: QC, time checks, drifter ids, UTM against an independent table, local frame."""

from __future__ import annotations

import functools
import operator

import numpy as np
import pandas as pd
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from driftproc import geo
from driftproc.errors import ConfigError, InputError
from driftproc.io.base import make_raw
from driftproc.schema import Flag
from driftproc.stages.ingest import IngestConfig, apply_qc, ingest


def _s(body):
    return f"${body}*{functools.reduce(operator.xor, body.encode(), 0):02X}"


def _log(times, date="010121", lat="3157.0000", lon="11545.0000", q="1", sats="08", hdop="1.0"):
    out = []
    for t in times:
        out.append(_s(f"GPGGA,{t},{lat},S,{lon},E,{q},{sats},{hdop},10.0,M,-30.0,M,,"))
        out.append(_s(f"GPRMC,{t},A,{lat},S,{lon},E,0.1,10.0,{date},,,A"))
    return "\r\n".join(out) + "\r\n"


def I(f):  # noqa: E743 - int value of a flag, pandas needs a scalar
    return int(f)


# ----------------------------------------------------------------------------- UTM
def test_utm_against_reference_table(external):
    ref = pd.read_csv(external / "utm_reference_pyproj" / "utm_reference_pyproj.csv")
    auto = ref[ref.source != "synthetic-forced-zone"]
    for _, r in auto.iterrows():
        assert geo.utm_epsg(r.lat_deg, r.lon_deg) == r.epsg, r.note
    for epsg, g in ref.groupby("epsg"):
        e, n = geo.project(g.lat_deg.to_numpy(), g.lon_deg.to_numpy(), int(epsg))
        np.testing.assert_allclose(e, g.easting_m, atol=1e-3, rtol=0)  # 1 mm
        np.testing.assert_allclose(n, g.northing_m, atol=1e-3, rtol=0)


def test_quantisation_matches_paper():
    # §4: 0.0001 arc-minute is about 0.16 m of easting and 0.19 m of northing at 32 S
    e, n = geo.quantisation_m(-32.0)
    np.testing.assert_allclose(e, 0.16, atol=0.01)
    np.testing.assert_allclose(n, 0.19, atol=0.01)


def test_zone_held_for_whole_deployment(tmp_path):
    # two drifters straddling the 114/120 E zone boundary (zones 50 and 51)
    a = tmp_path / "A.nmea"
    b = tmp_path / "B.nmea"
    a.write_text(_log([f"0000{s:02d}" for s in range(5)], lon="11959.9000"))
    b.write_text(_log([f"0000{s:02d}" for s in range(3)], lon="12000.1000"))
    res = ingest([a, b])
    assert res.crs_epsg == 32750
    assert res.track.easting.notna().all()


# ----------------------------------------------------------------------------- QC
def _raw(n=6, **kw):
    base = dict(time=pd.date_range("2021-01-01", periods=n, freq="s", tz="UTC"),
                lat=np.full(n, -31.95), lon=np.full(n, 115.75), fix_quality=np.ones(n),
                hdop=np.ones(n), n_sats=np.full(n, 8))
    base.update(kw)
    return make_raw(n, **base).assign(drifter="D")


def test_fix_qc_flags_and_default_rejection():
    raw = _raw(fix_quality=[1, 0, 6, 8, 2, 4], hdop=[1, 1, 1, 1, 9, 1], n_sats=[8, 8, 8, 8, 3, 8])
    df = apply_qc(raw, IngestConfig())
    f = df.flag.to_numpy()
    assert f[1] & I(Flag.NO_FIX) and f[2] & I(Flag.SIMULATED) and f[3] & I(Flag.SIMULATED)
    assert f[4] & I(Flag.HIGH_HDOP) and f[4] & I(Flag.FEW_SATS) and f[4] & I(Flag.DGPS)
    assert f[5] & I(Flag.RTK)
    # defaults: no-fix and simulated rejected; HDOP and DGPS only flagged
    assert df.rejected.tolist() == [False, True, True, True, False, False]
    df2 = apply_qc(raw, IngestConfig(reject=["NO_FIX", "HIGH_HDOP"]))
    assert df2.rejected.tolist() == [False, True, False, False, True, False]
    assert len(df) == len(raw)  # nothing deleted


def test_time_qc_duplicates_backwards_placeholder():
    t = pd.to_datetime(["2021-01-01 00:00:00", "2021-01-01 00:00:01", "2021-01-01 00:00:01",
                        "2021-01-01 00:00:00.5", "1980-01-06 00:00:02", "2021-01-01 00:00:02"], utc=True,
                       format="ISO8601")
    df = apply_qc(_raw(time=t), IngestConfig())
    f = df.flag.to_numpy()
    assert f[2] & I(Flag.DUPLICATE_EPOCH)
    assert f[3] & I(Flag.TIME_BACKWARDS)
    assert f[4] & I(Flag.PLACEHOLDER_DATE)
    assert df.rejected.tolist() == [False, False, True, True, True, False]


@settings(max_examples=60, deadline=None)
@given(st.lists(st.integers(0, 40), min_size=1, max_size=60))
def test_kept_times_strictly_increasing(secs):
    ns = np.array(secs, dtype=np.int64) * 10**9 + pd.Timestamp("2021-01-01").value
    raw = _raw(n=len(secs), time=pd.Series(pd.to_datetime(ns, utc=True)))
    df = apply_qc(raw, IngestConfig())
    kept = df.time[~df.rejected].astype("int64").to_numpy()
    assert np.all(np.diff(kept) > 0)
    assert len(df) == len(secs)


def test_unknown_config_key_and_bad_flag_name():
    with pytest.raises(ConfigError, match="unknown key 'max_hdopp'"):
        IngestConfig.from_dict({"max_hdopp": 3})
    with pytest.raises(ValueError, match="unknown QC flag 'NOFIX'"):
        IngestConfig.from_dict({"reject": ["NOFIX"]})


# ----------------------------------------------------------------------------- files
def test_drifter_ids_mapping_frame_and_sorting(tmp_path):
    (tmp_path / "logger_07.nmea").write_text(_log(["000002", "000001", "000003"]))
    (tmp_path / "logger_08.nmea").write_text(_log(["000001", "000002"]))
    cfg = {"drifters": {"logger_07": "D07"},
           "frame": {"origin_lat": -31.95, "origin_lon": 115.75, "shore_normal_deg": 90.0}}
    res = ingest([tmp_path], config=cfg)
    t = res.track
    assert sorted(t.drifter.unique()) == ["D07", "logger_08"]
    d7 = t[t.drifter == "D07"]
    # record order 2,1,3: the second goes backwards and is flagged, not dropped
    assert len(d7) == 3 and d7.rejected.sum() == 1
    assert (d7.flag[d7.rejected] & I(Flag.TIME_BACKWARDS)).all()
    # onshore bearing 90 deg (east): x grows with easting, y with -northing... check with frame helper
    from driftproc.stages.frame import to_local

    fr = res.meta.frame
    x, y = to_local(t.easting.to_numpy(), t.northing.to_numpy(), origin_e=fr["origin_easting"],
                    origin_n=fr["origin_northing"], shore_normal_deg=90.0)
    np.testing.assert_allclose(t.x, x)
    np.testing.assert_allclose(t.x, t.easting - fr["origin_easting"], atol=1e-9)
    assert res.meta.history[0]["inputs"][0]["sha256"]


def test_unreadable_files_reported_others_processed(tmp_path):
    good = tmp_path / "good.nmea"
    good.write_text(_log(["000001", "000002"]))
    empty = tmp_path / "empty.nmea"
    empty.write_bytes(b"")
    res = ingest([good, empty, tmp_path / "missing.nmea"])
    assert len(res.track) == 2
    assert [p for p, _ in res.errors] == [str(empty), str(tmp_path / "missing.nmea")]
    assert "empty" in res.errors[0][1]
    with pytest.raises(InputError, match="no readable input"):
        ingest([empty])


def test_on_read_called_once_after_the_logs_are_parsed(tmp_path, monkeypatch):
    import driftproc.stages.ingest as ingest_mod

    good = tmp_path / "good.nmea"
    good.write_text(_log(["000001", "000002"]))
    empty = tmp_path / "empty.nmea"
    empty.write_bytes(b"")
    events = []
    real_qc = ingest_mod.qc_columns
    monkeypatch.setattr(ingest_mod, "qc_columns", lambda *a, **k: (events.append("qc"), real_qc(*a, **k))[1])
    res = ingest([good, empty], on_read=lambda: events.append("read"))
    assert events == ["read", "qc"]  # once, after both files, before the QC
    assert len(res.track) == 2
    events.clear()
    with pytest.raises(InputError, match="no readable input"):
        ingest([empty], on_read=lambda: events.append("read"))
    assert events == []  # nothing was read: not called


def test_track_shares_the_columns_memory(tmp_path):
    """``track`` is built from ``columns`` without a copy (a 1e6-epoch table is ~100 MB): pinned,
    since an edit in place of one shows in the other (the docstring says so)."""
    p = tmp_path / "D01.nmea"
    p.write_text(_log(["000001", "000002", "000003"]))
    res = ingest([p])
    for c in ("lat", "easting", "flag", "rejected"):
        assert np.shares_memory(res.track[c].to_numpy(), res.columns[c]), c
    own = res.track.copy()
    own.loc[0, "lat"] = 0.0
    assert res.columns["lat"][0] != 0.0  # a copy is the caller's own


def test_read_log_library_api(tmp_path):
    p = tmp_path / "D01.nmea"
    p.write_text(_log(["235959"], date="311220") + _log(["000000"], date="010121"))
    import driftproc

    df = driftproc.read_log(p)
    assert list(df.time.astype(str)) == ["2020-12-31 23:59:59+00:00", "2021-01-01 00:00:00+00:00"]
    assert {"easting", "northing", "flag", "rejected", "drifter"} <= set(df.columns)


def test_sample_deployment_against_generator_truth(sample_data):
    """Every fix the generator logged is kept, every corrupt line counted, positions exact."""
    import json

    truth = json.loads((sample_data / "truth" / "citybeach_truth.json").read_text())
    # decoding only: no deployment windows, no spike QC (tested against the field-day truth)
    res = ingest([sample_data / "deployments" / "citybeach"], config={"window": "none", "spikes": False})
    assert res.crs_epsg == truth["epsg"]
    by_file = {fr["file"].split("/")[-1]: fr for fr in res.files}
    tt = pd.read_parquet(sample_data / "truth" / "citybeach_truth.parquet")
    for d, info in truth["drifters"].items():
        fr = by_file[info["file"]]
        assert fr["bad_records"] == len(info["corrupt_lines"]), d
        kept = res.track[(res.track.drifter == d) & ~res.track.rejected]
        assert len(kept) == info["fixes_logged"], d
        # positions: truth + GPS error, quantised to 0.0001 arc-minute (<= 0.1 m here)
        tr = tt[(tt.drifter == d) & tt.logged]
        common = kept.merge(tr, on="time", how="inner", suffixes=("", "_t"))
        assert len(common) == len(kept)
        meas_e = common.easting_true + common.gps_error_easting
        meas_n = common.northing_true + common.gps_error_northing
        np.testing.assert_allclose(common.easting, meas_e, atol=0.12, rtol=0)
        np.testing.assert_allclose(common.northing, meas_n, atol=0.12, rtol=0)
