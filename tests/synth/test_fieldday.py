"""Synthetic field days: the timeline, the sheet a team writes, spikes as valid fixes, determinism."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from driftproc.synth.fieldday import KINDS, FieldDayConfig, simulate_fieldday, write_fieldday

CFG = FieldDayConfig(n_drifters=1, land_s=(120, 150), parked_s=(300, 320), leg_s=(300, 360),
                     land_after_s=(120, 150), lab_xy_m=(1500.0, 800.0))


@pytest.fixture(scope="module")
def fd():
    return simulate_fieldday(CFG, seed=4)


def test_timeline_order_and_kinds(fd):
    segs = fd.meta["drifters"]["D01"]["segments"]
    kinds = [s["kind"] for s in segs]
    assert kinds[:4] == ["land", "car", "parked", "walk"] and kinds[-2:] == ["walk", "land"]
    assert kinds.count("water") == CFG.water_legs and set(kinds) == set(KINDS)
    t = fd.truth
    assert (np.diff(t.time.to_numpy("datetime64[ns]").view(np.int64)) == 10**9).all()  # one row per second
    car = t[t.kind == "car"]
    v = np.hypot(np.diff(car.easting_true), np.diff(car.northing_true))
    assert 8.0 <= v.max() <= 16.0 + 1e-9  # cruise speed drawn in car_speed_m_s
    walk = t[t.kind == "walk"]
    vw = np.hypot(np.diff(walk.easting_true), np.diff(walk.northing_true))
    assert np.median(vw) == pytest.approx(np.clip(np.median(vw), 1.0, 1.5))
    assert t.loc[~t.in_water, "u_true"].isna().all() and t.loc[t.in_water, "u_true"].notna().all()


def test_the_sheet_is_each_leg_to_the_nearest_minute_in_local_time(fd):
    t = fd.truth
    for k, row in enumerate(fd.sheet.itertuples()):
        leg = t[t.leg == k]
        dep = pd.Timestamp(row.deployed)
        rec = pd.Timestamp(row.recovered)
        assert str(dep.tz) == "UTC+08:00" and dep.second == 0
        assert abs((dep - leg.time.iloc[0]).total_seconds()) <= 30
        assert abs((rec - leg.time.iloc[-1]).total_seconds()) <= 30


def test_spikes_are_ordinary_valid_fixes_tens_of_metres_to_km(fd, tmp_path):
    from driftproc.stages.ingest import ingest

    write_fieldday(fd, tmp_path)
    res = ingest([tmp_path / "D01.nmea"], config={"window": "none", "spikes": False})
    g = res.track[res.track.time.isin(fd.truth.loc[fd.truth.spike, "time"])]
    assert len(g) == fd.truth.spike.sum() > 0 and not g.rejected.any()  # no QC flag betrays them
    off = fd.truth.loc[fd.truth.spike, "spike_offset_m"]
    assert off.min() >= 20.0 and off.max() <= 2000.0
    assert {s["kind"] for s in fd.meta["drifters"]["D01"]["spikes"]} <= {"single", "run", "reacq"}


def test_same_seed_same_bytes(tmp_path):
    a, b = simulate_fieldday(CFG, seed=9), simulate_fieldday(CFG, seed=9)
    pa = write_fieldday(a, tmp_path / "a")
    pb = write_fieldday(b, tmp_path / "b")
    assert pa[0].read_bytes() == pb[0].read_bytes() and pa[1].read_bytes() == pb[1].read_bytes()
    with pytest.raises(Exception, match="exists"):
        write_fieldday(a, tmp_path / "a")
