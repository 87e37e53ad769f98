"""`driftproc validate` on the command line: outputs, exit codes 0/1/2, messages, config.

The velocity stage file is built from synthetic drifters passing a synthetic ADCP
(CSV, wide format) whose relation is known: drifter = M * ADCP + I per component.
One end-to-end test runs the real Aquadopp export (USGS stglib test data) with
drifters placed at its published position during its deployment.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from click.testing import CliRunner

from driftproc.analysis.validation import project_position
from driftproc.cli.main import cli
from driftproc.io.stagefile import StageMeta, provenance_record, write_stage
from driftproc.stages.frame import frame_rotation

LAT, LON = -31.95, 115.75  # Perth metropolitan beach, UTM 50S
EPSG = 32750
SHORE = 250.0  # onshore bearing, degrees clockwise from north (an oblique beach)
T0 = pd.Timestamp("2024-03-01T00:00:00Z")
M_TRUE, I_TRUE = 0.9, 0.03


def _external_root() -> Path:
    env = os.environ.get("DRIFTPROC_EXTERNAL")
    return Path(env) if env else Path(__file__).resolve().parents[2].parent / "shared" / "external"


def current(t):
    return 0.3 * np.sin(2 * np.pi * t / 1500.0) + 0.1, 0.2 * np.cos(2 * np.pi * t / 900.0) - 0.05


def drifter_frame(e0, n0, t_close, offsets, rel=lambda t: current(t), shore=SHORE, t0=T0):
    """Straight 1 Hz passes (closest approach |offset| m at t_close s); velocity from ``rel``."""
    parts = []
    R = frame_rotation(shore)
    for k, (tc, off) in enumerate(zip(t_close, offsets)):
        t = np.arange(tc - 100, tc + 101, dtype=float)
        ang = np.deg2rad(40.0 * k)
        x = (t - tc) * 0.5
        e = e0 + x * np.cos(ang) - off * np.sin(ang)
        n = n0 + x * np.sin(ang) + off * np.cos(ang)
        ua, va = rel(t)
        # drifter = M * ADCP + I in both the cross-shore and the longshore component
        u = M_TRUE * ua + I_TRUE * (R[0, 0] + R[1, 0])
        v = M_TRUE * va + I_TRUE * (R[0, 1] + R[1, 1])
        parts.append(pd.DataFrame({
            "drifter": f"D{k % 3:02d}", "time": t0 + pd.to_timedelta(t, unit="s"),
            "easting": e, "northing": n, "u": u, "v": v, "segment": np.int32(k),
            "edge": False, "rejected": False,
        }))
    return pd.concat(parts, ignore_index=True).sort_values(["drifter", "time"], ignore_index=True)


def write_velocity(df, path, epsg=EPSG, stage="velocity", frame=None):
    hist = [provenance_record("filter", {"cutoff_hz": 0.05, "order": 5}), provenance_record(stage, {})]
    write_stage(df, path, meta=StageMeta(stage=stage, crs_epsg=epsg, frame=frame, history=hist))
    return path


def write_adcp_csv(path, t, u, v, n_cells=4):
    cols = {"time": (T0 + pd.to_timedelta(t, unit="s")).strftime("%Y-%m-%dT%H:%M:%SZ")}
    for k in range(1, n_cells + 1):  # a sheared profile whose depth average is (u, v)
        cols[f"u_{k}"] = u + 0.02 * (k - (n_cells + 1) / 2)
        cols[f"v_{k}"] = v - 0.01 * (k - (n_cells + 1) / 2)
    pd.DataFrame(cols).to_csv(path, index=False)
    return path


OFFSETS = [1.0, 3.0, -2.0, 4.5, 7.0, 0.5, -3.5, 2.0, 1.2, -0.8]
T_CLOSE = [300 + 550 * k for k in range(len(OFFSETS))]


@pytest.fixture
def runner():
    return CliRunner()


@pytest.fixture
def case(tmp_path):
    e0, n0 = project_position(LAT, LON, EPSG)
    vel = write_velocity(drifter_frame(e0, n0, T_CLOSE, OFFSETS), tmp_path / "velocity.parquet")
    t = np.arange(0.0, 6000.0)
    u, v = current(t)
    adcp = write_adcp_csv(tmp_path / "adcp.csv", t, u, v)
    return {"dir": tmp_path, "vel": vel, "adcp": adcp}


def _args(case, out="out", *extra):
    return ["validate", "--drifters", str(case["vel"]), "--adcp", str(case["adcp"]),
            "--adcp-position", f"{LAT},{LON}", "-o", str(case["dir"] / out), *extra]


def test_validate_writes_report_pairs_and_figure(runner, case):
    r = runner.invoke(cli, _args(case, "out", "--shore-normal-deg", str(SHORE), "--bootstrap", "200"))
    assert r.exit_code == 0, r.output
    out = case["dir"] / "out"
    rep = json.loads((out / "validation.json").read_text())
    n_close = sum(abs(o) < 5 for o in OFFSETS)
    for comp in ("cross_shore", "longshore"):
        s = rep[comp]
        for key in ("n_pairs", "M", "I", "R2", "Mfix", "sigma", "bias", "rms", "M_ci", "I_ci"):
            assert key in s, (comp, key)
        assert s["n_pairs"] == n_close
        # drifter = 0.9 ADCP + 0.03 exactly at the pairs (the ADCP filter leaves this slow current)
        np.testing.assert_allclose([s["M"], s["I"]], [M_TRUE, I_TRUE], atol=2e-3)
        assert s["bootstrap"]["n_resamples"] == 200
    pairs = pd.read_csv(out / "pairs.csv")
    assert len(pairs) == n_close
    assert {"drifter", "time", "distance_m", "u_drifter", "v_drifter", "u_adcp", "v_adcp",
            "cross_drifter", "long_drifter", "cross_adcp", "long_adcp"} <= set(pairs.columns)
    assert (pairs["distance_m"] < 5.0).all()
    assert (out / "fig10.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert rep["provenance"]["stage"] == "validate"
    assert rep["info"]["adcp_filter"]["filtered"] is True and rep["info"]["adcp_filter"]["cutoff_hz"] == 0.05
    assert "Cross-shore" in r.output and "Longshore" in r.output and "Mfix" in r.output
    assert f"{n_close} pairs from {len(OFFSETS)} passes" in r.output


def test_existing_outputs_need_overwrite(runner, case):
    a = _args(case, "o2", "--shore-normal-deg", "90")
    assert runner.invoke(cli, a).exit_code == 0
    r = runner.invoke(cli, a)
    assert r.exit_code == 1 and "--overwrite" in r.output
    assert runner.invoke(cli, a + ["--overwrite"]).exit_code == 0


def test_config_supplies_options_and_flags_win(runner, case):
    cfg = case["dir"] / "c.toml"
    cfg.write_text("[validate]\nshore_normal_deg = 90.0\nmax_distance_m = 0.6\nbootstrap = 0\n")
    r = runner.invoke(cli, _args(case, "c2", "--config", str(cfg), "--max-distance-m", "5"))
    assert r.exit_code == 0, r.output
    rep = json.loads((case["dir"] / "c2" / "validation.json").read_text())
    # shore normal from the config, max distance from the flag
    assert rep["info"]["shore_normal_deg"] == 90.0 and rep["info"]["max_distance_m"] == 5.0
    assert rep["cross_shore"]["n_pairs"] == sum(abs(o) < 5 for o in OFFSETS)
    bad = case["dir"] / "bad.toml"
    bad.write_text("[validate]\nmax_distance = 5\n")
    r = runner.invoke(cli, _args(case, "c3", "--config", str(bad)))
    assert r.exit_code == 2 and "unknown key 'max_distance'" in r.output


def test_too_few_pairs_from_config_is_exit_1(runner, case):
    cfg = case["dir"] / "c.toml"
    cfg.write_text("[validate]\nshore_normal_deg = 90.0\nmax_distance_m = 0.6\n")
    r = runner.invoke(cli, _args(case, "few", "--config", str(cfg)))
    assert r.exit_code == 1
    assert "only 1 pair(s)" in r.output
    assert not (case["dir"] / "few" / "validation.json").exists()


def test_no_time_overlap_is_exit_1(runner, case):
    t = np.arange(0.0, 6000.0) + 86400.0 * 3
    u, v = current(t)
    write_adcp_csv(case["adcp"], t, u, v)
    r = runner.invoke(cli, _args(case, "x", "--shore-normal-deg", "90"))
    assert r.exit_code == 1
    assert "does not overlap the drifters" in r.output and "in time" in r.output


def test_never_within_max_distance_is_exit_1(runner, case):
    r = runner.invoke(cli, ["validate", "--drifters", str(case["vel"]), "--adcp", str(case["adcp"]),
                            "--adcp-position", f"{LAT + 0.01},{LON}", "--shore-normal-deg", "90",
                            "-o", str(case["dir"] / "far")])
    assert r.exit_code == 1
    assert "no drifter came within 5 m of the ADCP" in r.output and "closest was 1" in r.output


def test_no_adcp_data_at_the_passes_is_exit_1(runner, case):
    t = np.arange(0.0, 6000.0)
    u, v = current(t)
    for tc in T_CLOSE:
        u[int(tc) - 200:int(tc) + 200] = np.nan
    write_adcp_csv(case["adcp"], t, u, v)
    r = runner.invoke(cli, _args(case, "gap", "--shore-normal-deg", "90"))
    assert r.exit_code == 1 and "no pairs:" in r.output


@pytest.mark.parametrize("pos", ["-31.95", "north,east", "-95,115", "1,2,3"])
def test_bad_position_is_a_usage_error(runner, case, pos):
    r = runner.invoke(cli, ["validate", "--drifters", str(case["vel"]), "--adcp", str(case["adcp"]),
                            "--adcp-position", pos, "--shore-normal-deg", "90", "-o", str(case["dir"] / "p")])
    assert r.exit_code == 2
    assert repr(pos) in r.output


def test_shore_normal_from_the_frame_or_usage_error(runner, case, tmp_path):
    r = runner.invoke(cli, _args(case, "nf"))
    assert r.exit_code == 2 and "--shore-normal-deg" in r.output
    df = pd.read_parquet(case["vel"])
    framed = write_velocity(df, tmp_path / "framed.parquet",
                            frame={"origin_lat": LAT, "origin_lon": LON, "shore_normal_deg": 90.0})
    r = runner.invoke(cli, ["validate", "--drifters", str(framed), "--adcp", str(case["adcp"]),
                            "--adcp-position", f"{LAT},{LON}", "-o", str(tmp_path / "fr")])
    assert r.exit_code == 0, r.output
    assert json.loads((tmp_path / "fr" / "validation.json").read_text())["info"]["shore_normal_deg"] == 90.0


def test_wrong_stage_file_is_exit_1(runner, case, tmp_path):
    df = pd.read_parquet(case["vel"])
    p = tmp_path / "filtered.parquet"
    write_stage(df, p, meta=StageMeta(stage="filter", crs_epsg=EPSG, history=[provenance_record("filter", {})]))
    r = runner.invoke(cli, ["validate", "--drifters", str(p), "--adcp", str(case["adcp"]),
                            "--adcp-position", f"{LAT},{LON}", "--shore-normal-deg", "90", "-o", str(tmp_path / "w")])
    assert r.exit_code == 1 and "run `driftproc velocity`" in r.output


def test_nortek_header_missing_field_is_exit_1(runner, case, tmp_path):
    src = _external_root() / "stglib-aquadopp"
    if not (src / "1121AQ04.hdr").is_file():
        pytest.skip(f"real Aquadopp export not found at {src}")
    text = (src / "1121AQ04.hdr").read_text(encoding="latin-1")
    (tmp_path / "a.hdr").write_text("\n".join(ln for ln in text.splitlines() if not ln.startswith("Blanking distance")))
    r = runner.invoke(cli, ["validate", "--drifters", str(case["vel"]), "--adcp", str(tmp_path / "a.hdr"),
                            "--adcp-position", f"{LAT},{LON}", "--shore-normal-deg", "90", "-o", str(tmp_path / "h")])
    assert r.exit_code == 1
    assert "header field 'Blanking distance' is missing" in r.output


def test_real_aquadopp_end_to_end(runner, tmp_path):
    """Drifters at the USGS site (41.92262 N, 70.05910 W; UTM 19N) during the deployment.

    Their velocity is built from the reader's own depth-averaged ENU record
    (declination -14.79 deg, USGS), so the command must return M = 0.9 and
    I = 0.03 exactly: this checks the projection of the ADCP position, the
    pass/pair logic, the interpolation to the 900 s ADCP record (no filter: the
    cutoff is above its Nyquist frequency) and the rotation, end to end.
    """
    from driftproc.io.adcp import read_adcp

    src = _external_root() / "stglib-aquadopp"
    if not (src / "1121AQ04.hdr").is_file():
        pytest.skip(f"real Aquadopp export not found at {src}")
    lat, lon, epsg = 41.92262, -70.05910, 32619
    prof = read_adcp([src / "1121AQ04.hdr"], declination_deg=-14.79)
    ts = prof.time_s
    ok = np.isfinite(prof.u)
    t0 = pd.Timestamp("2018-12-01T00:00:00Z")
    base = t0.value / 1e9

    def rel(t):
        tt = t + base
        return np.interp(tt, ts[ok], prof.u[ok]), np.interp(tt, ts[ok], prof.v[ok])

    # 8 passes, 3 h apart, each closest approach on a 900 s ADCP record time (+ 0 s)
    first = float(ts[np.searchsorted(ts, base)] - base)
    t_close = [first + 3 * 3600 * k for k in range(8)]
    e0, n0 = project_position(lat, lon, epsg)
    df = drifter_frame(e0, n0, t_close, [1.0, -2.0, 3.0, 0.5, -4.0, 2.5, 1.5, -0.5], rel=rel, shore=120.0, t0=t0)
    vel = write_velocity(df, tmp_path / "v.parquet", epsg=epsg)
    r = runner.invoke(cli, ["validate", "--drifters", str(vel), "--adcp", str(src / "1121AQ04.hdr"),
                            "--adcp-position", f"{lat},{lon}", "--shore-normal-deg", "120",
                            "--declination-deg", "-14.79", "-o", str(tmp_path / "real")])
    assert r.exit_code == 0, r.output
    rep = json.loads((tmp_path / "real" / "validation.json").read_text())
    assert rep["adcp"]["in_air"]["before"]["n"] == 64 and rep["adcp"]["n_cells"] == 44
    assert rep["info"]["adcp_filter"]["filtered"] is False and "Nyquist" in rep["info"]["adcp_filter"]["reason"]
    for comp in ("cross_shore", "longshore"):
        assert rep[comp]["n_pairs"] == 8
        np.testing.assert_allclose([rep[comp]["M"], rep[comp]["I"]], [M_TRUE, I_TRUE], atol=1e-9)
        np.testing.assert_allclose(rep[comp]["R2"], 1.0, atol=1e-12)


def test_model_beside_the_measured_statistics(runner, case):
    """validation.json and Fig. 10 carry the simulator's M and I for the day's waves (issue 16)."""
    from driftproc.sim.bias import bias_from_conditions

    extra = ["--shore-normal-deg", str(SHORE), "--wave-height-m", "0.5", "--wave-period-s", "5",
             "--model-roller", "2,4", "--model-parachutes", "1", "--model-currents", "-0.3:0.3:0.3"]
    r = runner.invoke(cli, _args(case, "m", *extra))
    assert r.exit_code == 0, r.output
    rep = json.loads((case["dir"] / "m" / "validation.json").read_text())
    m = rep["model"]
    assert m["component"] == "cross_shore" and m["roller_c"] == 4.0 and m["n_parachutes"] == 1
    assert [p["current_ms"] for p in m["per_current"]] == [-0.3, 0.0, 0.3]
    # the same numbers as the simulator called directly (independent path: no validate code)
    b = bias_from_conditions(height_m=0.5, period_s=5.0, roller_c=4.0, n_parachutes=1,
                             currents_m_s=[-0.3, 0.0, 0.3])
    np.testing.assert_allclose([m["M"], m["I"]], [b.M, b.I], atol=1e-12)
    assert m["M_roller_range"][0] <= m["M"] <= m["M_roller_range"][1]
    assert m["M_fit_ci"][0] <= m["M"] <= m["M_fit_ci"][1]
    c = m["comparison"]
    np.testing.assert_allclose(c["M_difference"], rep["cross_shore"]["M"] - m["M"], atol=1e-12)
    lo, hi = rep["cross_shore"]["M_ci"]
    assert c["model_M_in_measured_ci"] == (lo <= m["M"] <= hi)
    assert rep["provenance"]["parameters"]["wave_height_m"] == 0.5
    assert "Model (simulator, H = 0.5 m, T = 5 s" in r.output and "M measured" in r.output
    assert (case["dir"] / "m" / "fig10.png").stat().st_size > 1000


@pytest.mark.parametrize("extra, msg", [
    (["--wave-height-m", "1"], "give both --wave-height-m and --wave-period-s"),
    (["--wave-period-s", "8"], "give both --wave-height-m and --wave-period-s"),
    (["--wave-height-m", "-1", "--wave-period-s", "8"], "must be a positive number"),
    (["--wave-height-m", "1", "--wave-period-s", "0"], "must be a positive number"),
    (["--water-depth-m", "0"], "must be a positive number"),
    (["--model-roller", "x"], "roller sizes"),
    (["--model-roller", "-2"], "roller sizes"),
    (["--model-parachutes", "5"], "not in the range"),
    (["--model-currents", "0.5"], "at least two"),
    (["--model-currents", "1:0:0.1"], "stop >= start"),
])
def test_model_options_bad_values_exit_2(runner, case, extra, msg):
    r = runner.invoke(cli, _args(case, "bad", "--shore-normal-deg", "90", *extra))
    assert r.exit_code == 2, r.output
    assert msg in r.output and "Traceback" not in r.output
    assert not (case["dir"] / "bad" / "validation.json").exists()
