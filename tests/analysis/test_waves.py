"""Wave statistics from drifter velocities (driftproc.analysis.waves) against analytic and synthetic truth.

Truths: the linear dispersion relation and its limits; a monochromatic wave of known
amplitude in finite depth; a directional JONSWAP sea (driftproc.synth.random_waves,
which solves the dispersion relation independently, by Brent's method) whose realised
Hs, peak period and mean direction are known; the real microSWIFT bench logs.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from driftproc.analysis.waves import (
    CSV_COLUMNS,
    burst_spectra,
    elevation_transfer,
    wave_statistics,
    wavenumber,
    waves_from_track,
)
from driftproc.errors import AnalysisError, SchemaError
from driftproc.stages.gaps import fill_gaps as _fill_gaps
from driftproc.synth.random_waves import RandomWaveConfig, simulate_wave_drifters


def _frame(result):
    """The table of a stage result: stages return (frame, report); older ones returned the frame."""
    return result[0] if isinstance(result, tuple) else result


def fill_gaps(*args, **kwargs):
    return _frame(_fill_gaps(*args, **kwargs))

G = 9.81
TRUTH_COLS = ["u_true", "v_true", "eta_true", "w_true"]


@pytest.fixture(scope="module")
def sea():
    cfg = RandomWaveConfig(duration_s=2048.0)
    tab, truth = simulate_wave_drifters(cfg, n_drifters=3, seed=11)
    return cfg, fill_gaps(tab.drop(columns=TRUTH_COLS)), truth


# ----------------------------------------------------------------------------- dispersion and transfer
def test_wavenumber_solves_dispersion_and_has_both_limits():
    f = np.array([0.02, 0.05, 0.1, 0.2, 0.5, 1.0])
    for h in (0.5, 3.0, 10.0, 200.0):
        k = wavenumber(f, h)
        np.testing.assert_allclose(G * k * np.tanh(k * h), (2 * np.pi * f) ** 2, rtol=1e-12)
    w = 2 * np.pi * 0.02
    np.testing.assert_allclose(wavenumber(0.02, 0.5), w / np.sqrt(G * 0.5), rtol=1e-3)  # shallow: kh = 0.03
    np.testing.assert_allclose(wavenumber(0.5, 200.0), (2 * np.pi * 0.5) ** 2 / G, rtol=1e-12)  # deep
    np.testing.assert_allclose(wavenumber(f, None), (2 * np.pi * f) ** 2 / G)
    with pytest.raises(ValueError, match="depth_m"):
        wavenumber(0.1, -1.0)


def test_monochromatic_wave_in_finite_depth_gives_its_height():
    # a linear wave of amplitude a = 0.5 m, 9.846 s (on a Fourier bin and a band centre), in 4 m of water:
    # surface velocity a omega coth(kh); Hs of a sine is 4 sqrt(a^2 / 2)
    fs, n, a, h = 2.0, 4096, 0.5, 4.0
    f0 = 26 / 256.0
    t = np.arange(n) / fs
    k = wavenumber(f0, h)
    uh = a * 2 * np.pi * f0 / np.tanh(k * h)
    th = np.radians(30.0)  # travelling 30 deg north of east: coming from 240 deg
    u, v = uh * np.cos(th) * np.cos(2 * np.pi * f0 * t), uh * np.sin(th) * np.cos(2 * np.pi * f0 * t)
    s = wave_statistics(burst_spectra(u, v, a * np.cos(2 * np.pi * f0 * t), fs_hz=fs), depth_m=h)
    np.testing.assert_allclose(s["hs_m"], 4 * np.sqrt(a**2 / 2), rtol=0.01)
    np.testing.assert_allclose(s["tp_s"], 1 / f0, rtol=1e-9)
    np.testing.assert_allclose(s["dir_deg"], 240.0, atol=0.5)
    np.testing.assert_allclose([s["a2"], s["b2"]], [np.cos(2 * th), np.sin(2 * th)], atol=1e-3)
    # the vertical velocity w = d eta / dt gives the same moments as the elevation
    w = -a * 2 * np.pi * f0 * np.sin(2 * np.pi * f0 * t)
    sw = wave_statistics(burst_spectra(u, v, w, fs_hz=fs, z_is_velocity=True), depth_m=h)
    np.testing.assert_allclose([sw["a1"], sw["b1"]], [s["a1"], s["b1"]], atol=1e-3)
    np.testing.assert_allclose([s["a1"], s["b1"]], [np.cos(th), np.sin(th)], atol=1e-3)
    # the deep-water transfer overestimates E by coth^2(kh) (here kh = 0.83: Hs x 1.46)
    deep = wave_statistics(burst_spectra(u, v, fs_hz=fs), depth_m=None)
    np.testing.assert_allclose(deep["hs_m"] / s["hs_m"], 1 / np.tanh(k * h), rtol=1e-3)
    np.testing.assert_allclose(elevation_transfer(f0, h) * (2 * np.pi * f0) ** 2, np.tanh(k * h) ** 2)


def test_spectra_keep_the_variance_and_the_cross_spectrum_sign():
    rng = np.random.default_rng(0)
    x = rng.standard_normal(8192)
    s = burst_spectra(x, x, fs_hz=4.0)
    np.testing.assert_allclose(np.sum(s["suu"]) * s["bandwidth_hz"], 1.0, rtol=0.05)  # white: the variance
    np.testing.assert_allclose(s["cuv"], s["suu"])  # u = v: waves on the NE-SW axis, b2 = 1
    s2 = burst_spectra(x, -x, fs_hz=4.0)
    st = wave_statistics(s2, depth_m=None, f_min_hz=0.0, f_max_hz=2.0)
    np.testing.assert_allclose([st["a2"], st["b2"]], [0.0, -1.0], atol=1e-9)
    assert st["dir_method"] == "a2b2_ambiguous" and np.isnan(st["dir_deg"])
    np.testing.assert_allclose(st["dir_axis_deg"] % 180, 135.0)  # the NW-SE axis
    with pytest.raises(AnalysisError, match="shorter than one 256 s window"):
        burst_spectra(x[:100], x[:100], fs_hz=1.0)
    with pytest.raises(ValueError, match="merge"):
        burst_spectra(x, x, fs_hz=1.0, merge=2)


# ----------------------------------------------------------------------------- synthetic sea
@pytest.mark.parametrize("vertical", ["none", "alt", "vel_d"])
def test_synthetic_sea_height_period_direction(sea, vertical):
    cfg, g, truth = sea
    res = waves_from_track(g, depth_m=cfg.depth_m, vertical=vertical, burst_s=2048.0,
                           shore_normal_deg=70.0 if vertical == "none" else None)
    b = res.bursts
    assert list(b.columns) == list(CSV_COLUMNS) and len(b) == 3
    bw = res.spectra[0]["bandwidth_hz"]
    for r in b.itertuples():
        t = truth["drifters"][r.drifter]
        assert abs(r.hs_m / t["hs_m"] - 1) < 0.05, (r.drifter, r.hs_m, t["hs_m"])
        assert abs(1 / r.tp_s - 1 / t["tp_s"]) <= bw, (r.tp_s, t["tp_s"])
        assert abs((r.dir_deg - t["dir_from_deg"] + 180) % 360 - 180) < 10, (r.dir_deg, t["dir_from_deg"])
        assert abs(r.spread_deg - t["spread_deg"]) < 8
        assert r.quality == "ok"
        np.testing.assert_allclose([r.a2, r.b2], [t["a2"], t["b2"]], atol=0.1)
        assert 8.0 < r.te_s < 10.0  # energy period m_-1/m_0 of a JONSWAP at Tp = 10 s: ~0.9 Tp
    if vertical != "none":
        assert (b.dir_method == "a1b1").all() and b.a1.notna().all()


def test_deep_water_shortcut_is_wrong_in_shallow_water(sea):
    cfg, g, truth = sea
    deep = waves_from_track(g, depth_m=None, deep_water=True, burst_s=2048.0, shore_normal_deg=70.0)
    hs_true = truth["drifters"]["W01"]["hs_m"]
    assert deep.bursts.hs_m.iloc[0] > 1.5 * hs_true  # 6 m of water, 10 s waves: kh ~ 0.5


def test_quality_flags(sea):
    cfg, g, truth = sea
    one = g[g.drifter == "W01"].reset_index(drop=True)
    # 1100 s: one full 512 s burst, one full, and a 76 s remainder too short to analyse
    part = one.iloc[:1100].reset_index(drop=True)
    r = waves_from_track(part, depth_m=cfg.depth_m, shore_normal_deg=70.0, burst_s=512.0)
    assert r.bursts.quality.tolist() == ["ok", "ok"] and r.report["samples_unused"] == 76
    r = waves_from_track(part.iloc[:800], depth_m=cfg.depth_m, shore_normal_deg=70.0, burst_s=512.0)
    assert r.bursts.quality.tolist() == ["ok", "short"]
    gap = fill_gaps(part.drop(index=range(100, 140)).drop(columns=["segment", "interpolated"]), max_gap_s=60)
    s = part.copy()
    s["surfing"] = False
    s.loc[600:620, "surfing"] = True
    kw = {"depth_m": cfg.depth_m, "shore_normal_deg": 70.0}
    assert waves_from_track(gap, **kw).bursts.quality.tolist()[0] == "gappy"
    assert waves_from_track(s, **kw).bursts.quality.tolist()[1] == "surfing"
    assert waves_from_track(part, depth_m=cfg.depth_m).bursts.quality.tolist()[0] == "dir_ambiguous"


def test_bad_input_one_clear_error(sea):
    cfg, g, _ = sea
    with pytest.raises(ValueError, match="water depth is needed"):
        waves_from_track(g, depth_m=None)
    with pytest.raises(ValueError, match="positive depth"):
        waves_from_track(g, depth_m=0.0)
    with pytest.raises(SchemaError, match="run `driftproc gaps` first"):
        waves_from_track(g.drop(columns=["segment"]), depth_m=5.0)
    nov = g.assign(sog=np.nan, cog=np.nan, vel_e=np.nan, vel_n=np.nan)
    with pytest.raises(SchemaError, match="drifter W01 has no receiver velocity"):
        waves_from_track(nov, depth_m=5.0)
    with pytest.raises(SchemaError, match="no altitude"):
        waves_from_track(g.drop(columns=["alt"]), depth_m=5.0, vertical="alt")
    with pytest.raises(SchemaError, match="no vertical velocity"):
        waves_from_track(g.drop(columns=["vel_d"]), depth_m=5.0, vertical="vel_d")
    slow = fill_gaps(g.iloc[::3].drop(columns=["segment", "interpolated"]))  # 1/3 Hz
    with pytest.raises(AnalysisError, match="sampled at 0.333 Hz; resolving waves up to 0.5 Hz needs"):
        waves_from_track(slow, depth_m=5.0)
    with pytest.raises(AnalysisError, match="no continuous stretch"):
        waves_from_track(g.iloc[:100], depth_m=5.0)


# ----------------------------------------------------------------------------- real logs
MICROSWIFT = Path(__file__).resolve().parents[3] / "shared" / "external" / "microSWIFT"


@pytest.mark.skipif(not MICROSWIFT.exists(), reason="../shared/external/microSWIFT not present")
def test_microswift_bench_burst_is_flagged_as_no_sea():
    """A real 4 Hz microSWIFT burst on the bench (RMC speed/course): analysed, and flagged no_peak.

    The receiver did not float on waves; its Doppler error (0.2-0.7 m/s, red) gives a spectrum that
    rises toward low frequency, and the flag says so rather than reporting a swell.
    """
    from driftproc.stages.ingest import ingest

    res = ingest([MICROSWIFT / "006_GPS_21Sep2020_13:36:26UTC_burst_12.dat"])
    g = fill_gaps(res.track)
    r = waves_from_track(g, depth_m=20.0, burst_s=512.0)
    b = r.bursts
    assert len(b) == 1 and b.fs_hz.iloc[0] == pytest.approx(4.0)
    assert "no_peak" in b.quality.iloc[0]
    assert r.report["velocity_fields"][b.drifter.iloc[0]]["fields"] == ["sog/cog"]
    assert 0.05 < b.hs_m.iloc[0] < 1.0
