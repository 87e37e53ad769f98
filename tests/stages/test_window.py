"""Deployment windows: automatic in-water detection and sheets, against field-day truth and analytic tracks."""

from __future__ import annotations

import logging

import numpy as np
import pandas as pd
import pytest

from driftproc.schema import DEFAULT_REJECT, Flag
from driftproc.stages.ingest import IngestConfig, ingest
from driftproc.stages.window import WindowParams, in_water_mask, mask_to_windows, windows_to_mask
from driftproc.synth.fieldday import FieldDayConfig, simulate_fieldday, write_fieldday

SMALL = FieldDayConfig(n_drifters=2, land_s=(200, 300), parked_s=(400, 600), leg_s=(600, 800),
                       land_after_s=(200, 300), lab_xy_m=(2500.0, 1500.0))


@pytest.fixture(scope="module")
def day(tmp_path_factory):
    """A small synthetic field day (2 loggers, 2 water legs each) written as NMEA with its sheet."""
    d = tmp_path_factory.mktemp("fieldday")
    fd = simulate_fieldday(SMALL, seed=11)
    write_fieldday(fd, d)
    raw = ingest(sorted(d.glob("D*.nmea")), config={"window": "none", "spikes": False})
    return fd, d, raw


def _truth_at(fd, did, t_ns):
    tr = fd.truth[fd.truth.drifter == did]
    tr = tr.set_index(tr.time.to_numpy("datetime64[ns]").view(np.int64))
    return tr.reindex(t_ns)


def test_auto_detection_meets_the_targets_on_a_field_day(day):
    """At most 2 min of non-drift kept and at least 95 % of the drift kept, per drifter (issue 10)."""
    fd, _, raw = day
    for did in fd.drifters:
        g = raw.track[(raw.track.drifter == did) & ~raw.track.rejected]
        t_ns = g.time.to_numpy("datetime64[ns]").view(np.int64)
        keep, label, cuts = in_water_mask(t_ns / 1e9, g.easting.to_numpy(), g.northing.to_numpy())
        water = _truth_at(fd, did, t_ns)["in_water"].to_numpy(bool)
        assert np.count_nonzero(keep & ~water) <= 120, did  # 1 Hz: fixes = seconds
        assert np.count_nonzero(keep & water) >= 0.95 * np.count_nonzero(water), did
        kinds = {c["kind"] for c in cuts}
        assert {"stationary", "vehicle", "walking"} <= kinds, (did, kinds)
        # the car ride is cut as a vehicle, every second of it
        car = _truth_at(fd, did, t_ns)["kind"].to_numpy() == "car"
        moving_car = car & (np.hypot(np.gradient(g.easting.to_numpy()), np.gradient(g.northing.to_numpy())) > 5)
        assert not keep[car].any() and (label[moving_car] == 3).mean() > 0.95
        # both water legs (the relaunch too) give a window
        assert len(mask_to_windows(t_ns, keep)) == 2, did


def test_ingest_with_the_sheet_keeps_nothing_outside_its_rows(day):
    fd, d, _ = day
    res = ingest(sorted(d.glob("D*.nmea")), config={"deployments": str(d / "deployments.csv")})
    sheet = pd.read_csv(d / "deployments.csv", comment="#")
    kept = res.track[~res.track.rejected]
    for did, g in kept.groupby("drifter"):
        rows = sheet[sheet.drifter == did]
        dep = pd.to_datetime(rows.deployed, utc=True, format="ISO8601")
        rec = pd.to_datetime(rows.recovered, utc=True, format="ISO8601")
        inside = np.zeros(len(g), bool)
        for a, b in zip(dep, rec):
            inside |= ((g.time >= a) & (g.time <= b)).to_numpy()
        assert inside.all(), did
    out = res.track[(res.track.flag & int(Flag.OUT_OF_WATER)) != 0]
    assert out.rejected.all() and len(out) > 0.4 * len(res.track)
    assert {w["source"] for w in res.windows} == {"sheet"} and len(res.windows) == 4
    assert all(c["kind"] == "outside_sheet" and c["why"] for c in res.cuts)
    # the same in the stage metadata the pipeline copies into summary.json
    assert res.meta.extra["windows"]["windows"] == res.windows and res.meta.extra["windows"]["mode"] == "sheet"
    # a sheet written to the minute leaks at most ~30 s of walking at each end of a leg
    for did in fd.drifters:
        g = res.track[(res.track.drifter == did) & ~res.track.rejected]
        tr = _truth_at(fd, did, g.time.to_numpy("datetime64[ns]").view(np.int64))
        assert (~tr.in_water.to_numpy(bool)).sum() <= 4 * 31


def test_ingest_auto_rejects_every_spike_in_the_water_and_reports_cuts(day):
    fd, d, _ = day
    res = ingest(sorted(d.glob("D*.nmea")))
    assert {w["source"] for w in res.windows} == {"auto"}
    for did in fd.drifters:
        g = res.track[res.track.drifter == did]
        tr = _truth_at(fd, did, g.time.to_numpy("datetime64[ns]").view(np.int64))
        spike_truth = tr.spike.to_numpy(bool) & ~g.rejected.to_numpy() | (
            tr.spike.to_numpy(bool) & ((g.flag.to_numpy() & int(Flag.SPIKE)) != 0))
        inwin = (g.flag.to_numpy() & int(Flag.OUT_OF_WATER)) == 0
        caught = (g.flag.to_numpy() & int(Flag.SPIKE)) != 0
        assert (spike_truth & inwin).sum() > 0
        assert caught[spike_truth & inwin].all(), did  # every spike inside a window is flagged
        assert not caught[~tr.spike.to_numpy(bool)].any(), did  # and nothing else
    for c in res.cuts:
        assert set(c) == {"drifter", "start", "end", "kind", "why", "fixes"}
    assert all(x["kind"] in ("spike", "jump") for x in res.spikes)


def test_a_drift_alone_is_not_cut(track):
    """A 20-min drift at 0.2 m/s with wave motion and GPS noise: no cut at all."""
    df = track(1200, u=0.15, v=0.13, noise_m=1.0, seed=5)
    t = np.arange(1200.0)
    e = df.easting.to_numpy() + 0.8 * np.sin(2 * np.pi * t / 10)
    keep, label, cuts = in_water_mask(t, e, df.northing.to_numpy())
    assert keep.all() and cuts == []


def test_a_short_record_without_cuts_is_left_whole(track):
    df = track(120, u=0.3, v=0.0, noise_m=0.5)
    keep, _, cuts = in_water_mask(np.arange(120.0), df.easting.to_numpy(), df.northing.to_numpy())
    assert keep.all() and cuts == []


def test_walking_and_vehicle_analytic():
    """10 min still, 3 min walk at 1.3 m/s, 15 min drift at 0.3 m/s; a car at 12 m/s then a drift."""
    rng = np.random.default_rng(1)
    t = np.arange(1680.0)
    v = np.where(t < 600, 0.0, np.where(t < 780, 1.3, 0.3))
    x = np.cumsum(v) + rng.normal(0, 1.0, t.size)
    keep, label, cuts = in_water_mask(t, x, np.zeros_like(x))
    assert [c["kind"] for c in cuts] == ["stationary", "walking"]
    assert 770 <= t[keep][0] <= 800  # the drift starts at 780 s
    v2 = np.where(t < 600, 12.0, 0.3)
    x2 = np.cumsum(v2) + rng.normal(0, 1.0, t.size)
    keep2, label2, cuts2 = in_water_mask(t, x2, np.zeros_like(x2))
    assert cuts2[0]["kind"] == "vehicle" and "m/s over 60 s" in cuts2[0]["why"]
    # the vehicle's windows are cut whole: up to ~50 s of a drift that starts right out of a car
    # (or off a moving boat) go with it
    assert 595 <= t[keep2][0] <= 660


def test_a_strong_rip_with_bores_is_not_walking():
    """A 0.9 m/s rip jet kicked by 4 m/s bores for 6 s every 90 s: drift, not a walk."""
    rng = np.random.default_rng(2)
    t = np.arange(1200.0)
    v = np.full(t.size, 0.9)
    v[(t % 90) < 6] = 4.0
    x = np.cumsum(v) + rng.normal(0, 1.0, t.size)
    keep, _, cuts = in_water_mask(t, x, 0.6 * np.sin(2 * np.pi * t / 12))
    assert keep.all(), cuts


def test_windows_and_masks_round_trip():
    t = np.arange(20, dtype=np.int64) * 10**9
    keep = np.zeros(20, bool)
    keep[3:8] = keep[12:15] = True
    w = mask_to_windows(t, keep)
    assert (w // 10**9).tolist() == [[3, 7], [12, 14]]
    np.testing.assert_array_equal(windows_to_mask(t, w), keep)
    assert not windows_to_mask(t, np.zeros((0, 2), np.int64)).any()


def test_a_stationary_test_is_left_alone_with_a_warning(caplog, tmp_path):
    from driftproc.synth.stationary import StationaryConfig, simulate_stationary, write_stationary

    st = simulate_stationary(StationaryConfig(duration_s=900), seed=1)
    p = tmp_path / "still.nmea"
    write_stationary(st, p)
    with caplog.at_level(logging.WARNING):
        res = ingest([p])
    assert res.usable > 800  # nothing rejected as out of the water
    assert not ((res.track.flag & int(Flag.OUT_OF_WATER)) != 0).any()
    assert "no in-water period found" in caplog.text and "--window none" in caplog.text
    assert res.windows[0]["source"] == "none"


def test_sheet_drifters_without_logs_warn_and_all_unknown_is_an_error(day, tmp_path, caplog):
    from driftproc.io.sheet import SheetError

    _, d, _ = day
    logs = sorted(d.glob("D*.nmea"))
    sheet = (d / "deployments.csv").read_text() + "D09,2024-03-01 09:00+08:00,2024-03-01 09:30+08:00,\n"
    p = tmp_path / "s.csv"
    p.write_text(sheet)
    with caplog.at_level(logging.WARNING):
        ingest(logs[:1], config={"deployments": str(p)})
    assert "drifter D09 has sheet rows but no log" in caplog.text and "D02 has sheet rows" in caplog.text
    bad = tmp_path / "bad.csv"
    bad.write_text("drifter,deployed,recovered\nbuoy7,2024-03-01 09:00,2024-03-01 09:30\n")
    with pytest.raises(SheetError, match=r"unknown drifter\(s\) buoy7: no log has these ids \(logged: D01"):
        ingest(logs[:1], config={"deployments": str(bad)})


def test_config_keys_are_checked_and_the_new_flags_reject_by_default():
    assert "OUT_OF_WATER" in DEFAULT_REJECT and "SPIKE" in DEFAULT_REJECT
    from driftproc.errors import ConfigError

    with pytest.raises(ConfigError, match=r"unknown key 'walk_speed' in \[ingest.window_params\]"):
        IngestConfig.from_dict({"window_params": {"walk_speed": 1.0}})
    with pytest.raises(ConfigError, match="window must be one of auto, none"):
        IngestConfig.from_dict({"window": "sheet"})
    with pytest.raises(ConfigError, match="walk_speed_m_s must be below vehicle_speed_m_s"):
        IngestConfig.from_dict({"window_params": {"walk_speed_m_s": 5.0}})
    assert IngestConfig.from_dict({"spike_params": {"spike_distance_m": 30}}).spike_parameters().spike_distance_m == 30


def test_default_toml_documents_every_window_and_spike_key():
    import tomllib
    from dataclasses import fields
    from pathlib import Path

    from driftproc.stages.spikes import SpikeParams

    text = (Path(__file__).resolve().parents[2] / "configs" / "default.toml").read_text()
    cfg = tomllib.loads(text)["ingest"]
    assert cfg["window"] == IngestConfig().window and cfg["spikes"] == IngestConfig().spikes
    assert cfg["reject"] == list(DEFAULT_REJECT)
    for cls in (WindowParams, SpikeParams):
        for f in fields(cls):
            assert f"# {f.name} = {f.default!r}" in text or f"# {f.name} = {f.default}" in text, f.name
    for k in ("deployments", "deployments_timezone"):
        assert f"# {k} =" in text


def test_the_chain_treats_rejected_spikes_as_dropouts_and_reports_no_fast_surfing(day):
    """After ingest, gaps treats SPIKE / OUT_OF_WATER rows as missing; no velocity outside the windows."""
    from driftproc.stages.chain import process

    fd, d, _ = day
    res = ingest(sorted(d.glob("D*.nmea")), config={"deployments": str(d / "deployments.csv")})
    out = process(res.track, meta=res.meta)
    gaps = out["gaps"]
    t_sp = res.track.loc[(res.track.flag & int(Flag.SPIKE)) != 0, ["drifter", "time"]]
    assert len(t_sp) > 0
    m = gaps.merge(t_sp, on=["drifter", "time"], how="inner")
    # a spiked epoch is either filled by interpolation or lies outside every segment
    assert len(m) == len(t_sp) and (m.interpolated | (m.segment < 0)).all()
    vel = out["velocity"]
    ok = vel[np.isfinite(vel.u)]
    assert len(ok) > 1000 and float(ok.speed.max()) < 3.0
    win = res.windows
    inside = np.zeros(len(ok), bool)
    for w in win:
        inside |= ((ok.drifter == w["drifter"]) & (ok.time >= pd.Timestamp(w["start"]))
                   & (ok.time <= pd.Timestamp(w["end"]))).to_numpy()
    assert inside.all()  # no velocity outside the sheet's windows
    surf = out.reports["surfing"]
    assert all(e["max_speed_m_s"] <= surf["max_speed_m_s"] for e in surf["events"])


def test_median_is_numpys_median():
    """window.median (no numpy.ma import) returns np.median's value bit for bit: ties, NaN, -0.0, float32."""
    from driftproc.stages.window import median

    rng = np.random.default_rng(0)
    for n in [*range(1, 30), 599, 600, 601, 1001]:
        for dt in (np.float64, np.float32):
            for rep in range(12):
                a = (rng.standard_normal(n) * 10.0 ** rng.integers(-3, 6)).astype(dt)
                if rep % 4 == 0:
                    a = np.round(a)
                if rep % 5 == 1 and n > 1:
                    a[rng.integers(0, n)] = np.nan
                if rep % 6 == 2:
                    a = -np.abs(np.round(a * 1e-9))  # -0.0 values
                got, want = median(a), np.median(a)
                assert type(got) is type(want)
                assert np.asarray(got).tobytes() == np.asarray(want).tobytes(), (n, dt, got, want)
    assert median(np.array([3, 1, 2])) == np.median(np.array([3, 1, 2]))  # integers: np.median itself
