"""`driftproc grid`, `dispersion` and `exits` on the command line: outputs, keys, exit codes, messages."""

from __future__ import annotations

import json

import numpy as np
import pytest
from click.testing import CliRunner

from driftproc.cli.main import cli
from driftproc.io.stagefile import jsonable, sha256_file, write_stage
from driftproc.stages.chain import process
from driftproc.synth.analysis_truth import exit_tracks, stationary_noise_report


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    """A small velocity file (10 drifters, 25 min, exits at 100 m), its gaps file and a noise report."""
    d = tmp_path_factory.mktemp("analysis_cli")
    tt = exit_tracks(10, rate_per_h=3.0, edge_m=100.0, record_h=(0.3, 0.4), seed=2)
    out = process(tt.track, meta=tt.meta)
    vel, gaps, noise = d / "velocity.parquet", d / "gaps.parquet", d / "noise.json"
    write_stage(out["velocity"], vel, meta=out.meta["velocity"])
    write_stage(out["gaps"], gaps, meta=out.meta["gaps"])
    noise.write_text(json.dumps(jsonable(stationary_noise_report(3600, seed=5))))
    return {"velocity": vel, "gaps": gaps, "noise": noise, "dir": d, "truth": tt.truth}


@pytest.fixture
def runner():
    return CliRunner()


def test_grid_writes_cf_netcdf_json_and_figure(files, runner, tmp_path):
    out = tmp_path / "g"
    r = runner.invoke(cli, ["grid", str(files["velocity"]), "-o", str(out), "--bin-m", "20", "--frame", "local"])
    assert r.exit_code == 0, r.output
    assert "wrote" in r.output
    for n in ("grid.nc", "grid.json", "grid.png"):
        assert (out / n).stat().st_size > 0
    import netCDF4

    with netCDF4.Dataset(out / "grid.nc") as nc:
        assert nc.Conventions == "CF-1.10"
        for v in ("u_mean", "v_mean", "u_std", "v_std", "u_sem", "v_sem", "n_samples", "n_visits", "mask",
                  "vorticity", "divergence"):
            assert nc[v].dimensions == ("y", "x"), v
            assert nc[v].grid_mapping == "crs: easting northing"
        assert nc["crs"].grid_mapping_name == "transverse_mercator"
        assert nc["lat"].standard_name == "latitude"
        assert nc["u_mean"].units == "m s-1" and nc["vorticity"].units == "s-1"
        prov = json.loads(nc.driftproc_provenance)
        assert [h["stage"] for h in prov["history"]][-2:] == ["velocity", "grid"]
    rep = json.loads((out / "grid.json").read_text())
    assert rep["summary"]["bin_m"] == 20.0 and rep["summary"]["frame"] == "local"
    assert rep["provenance"]["inputs"][0]["sha256"] == sha256_file(files["velocity"])
    assert rep["input_history"][-1]["stage"] == "velocity"


def test_grid_utm_coordinates(files, runner, tmp_path):
    out = tmp_path / "g"
    r = runner.invoke(cli, ["grid", str(files["velocity"]), "-o", str(out)])
    assert r.exit_code == 0, r.output
    import xarray as xr

    with xr.open_dataset(out / "grid.nc") as ds:
        assert set(ds.u_mean.dims) == {"northing", "easting"}
        assert ds.easting.attrs["standard_name"] == "projection_x_coordinate"
        np.testing.assert_allclose((ds.easting.values - 5.0) % 10.0, 0.0, atol=1e-6)
        assert ds.u_mean.attrs["grid_mapping"] == "crs"


def test_dispersion_json_keys(files, runner, tmp_path):
    out = tmp_path / "d"
    r = runner.invoke(cli, ["dispersion", str(files["velocity"]), "-o", str(out), "--noise-report",
                            str(files["noise"]), "--n-boot", "30", "--separation-classes-m", "0,20,50,400"])
    assert r.exit_code == 0, r.output
    rep = json.loads((out / "dispersion.json").read_text())
    assert set(rep["absolute"]) == {"cross_shore", "longshore"}
    for e in rep["absolute"].values():
        for k in ("K", "K_ci", "T_L", "T_L_ci", "lag_s", "D2_m2", "K_of_lag"):
            assert k in e, k
        assert len(e["K_ci"]) == 2 and len(e["lag_s"]) == len(e["D2_m2"]) == len(e["K_of_lag"])
    classes = rep["relative"]["classes"]
    assert set(classes) == {"0-20_m", "20-50_m", "50-400_m"}
    for c in classes.values():
        for k in ("lag_s", "D2_m2", "K_of_lag", "fsle"):
            assert k in c
        assert {"delta_m", "lambda_per_s"} <= set(c["fsle"])
    assert rep["parameters"]["noise_corrected"] is True
    assert rep["noise"]["cutoff_hz"] == pytest.approx(0.05)  # read from the file's filter record
    assert (out / "dispersion.png").exists() and (out / "relative.png").exists()


def test_exits_json_keys_and_counts(files, runner, tmp_path):
    out = tmp_path / "e"
    r = runner.invoke(cli, ["exits", str(files["velocity"]), "-o", str(out), "--edge-m", "100"])
    assert r.exit_code == 0, r.output
    rep = json.loads((out / "exits.json").read_text())
    for k in ("n_exits", "drifter_hours", "exit_rate_per_h", "exit_rate_ci"):
        assert k in rep
    assert rep["n_exits"] == files["truth"]["n_exits"]
    assert rep["exit_rate_ci"][0] < rep["exit_rate_per_h"] < rep["exit_rate_ci"][1]
    assert (out / "exits.png").exists()
    assert "exit(s) in" in r.output


def test_exits_with_an_edge_line(files, runner, tmp_path):
    line = tmp_path / "edge.csv"
    line.write_text("x,y\n-100,-1000\n-100,1000\n")
    a = runner.invoke(cli, ["exits", str(files["velocity"]), "-o", str(tmp_path / "a"), "--edge-line", str(line)])
    b = runner.invoke(cli, ["exits", str(files["velocity"]), "-o", str(tmp_path / "b"), "--edge-m", "100"])
    assert a.exit_code == 0 and b.exit_code == 0, a.output + b.output
    ja = json.loads((tmp_path / "a" / "exits.json").read_text())
    jb = json.loads((tmp_path / "b" / "exits.json").read_text())
    assert ja["n_exits"] == jb["n_exits"] and ja["drifter_hours"] == pytest.approx(jb["drifter_hours"])


@pytest.mark.parametrize("cmd", [["grid"], ["dispersion"], ["exits", "--edge-m", "100"]])
def test_not_a_velocity_file_is_one_line_error(files, runner, tmp_path, cmd):
    out = tmp_path / "x"
    r = runner.invoke(cli, [cmd[0], str(files["gaps"]), "-o", str(out), *cmd[1:]])
    assert r.exit_code == 1
    msg = r.output.strip().splitlines()
    assert len(msg) == 1 and "run `driftproc velocity` on it first" in msg[0]
    assert not out.exists() or not any(out.iterdir())


def test_existing_output_needs_overwrite(files, runner, tmp_path):
    out = tmp_path / "e"
    args = ["exits", str(files["velocity"]), "-o", str(out), "--edge-m", "100"]
    assert runner.invoke(cli, args).exit_code == 0
    r = runner.invoke(cli, args)
    assert r.exit_code == 1 and "--overwrite" in r.output
    assert runner.invoke(cli, [*args, "--overwrite"]).exit_code == 0


def test_usage_errors_exit_2(files, runner, tmp_path):
    v = str(files["velocity"])
    r = runner.invoke(cli, ["exits", v, "-o", str(tmp_path / "e")])
    assert r.exit_code == 2 and "--edge-m or --edge-line" in r.output
    r = runner.invoke(cli, ["dispersion", v, "-o", str(tmp_path / "d"), "--separation-classes-m", "5,1"])
    assert r.exit_code == 2 and "increasing" in r.output
    r = runner.invoke(cli, ["grid", v, "-o", str(tmp_path / "g"), "--bin-m", "-3"])
    assert r.exit_code == 2 and "positive" in r.output
    r = runner.invoke(cli, ["grid", v, "-o", str(tmp_path / "g"), "--min-visits", "1"])
    assert r.exit_code == 2


def test_commands_are_listed(runner):
    r = runner.invoke(cli, ["--help"])
    for c in ("grid", "dispersion", "exits"):
        assert c in r.output


def test_config_table_supplies_defaults_and_flags_win(files, runner, tmp_path):
    cfg = tmp_path / "c.toml"
    cfg.write_text("[grid]\nbin_m = 25.0\nmin_visits = 2\n")
    out = tmp_path / "g"
    r = runner.invoke(cli, ["grid", str(files["velocity"]), "-o", str(out), "--config", str(cfg)])
    assert r.exit_code == 0, r.output
    rep = json.loads((out / "grid.json").read_text())
    assert rep["parameters"]["bin_m"] == 25.0 and rep["parameters"]["min_visits"] == 2
    r = runner.invoke(cli, ["grid", str(files["velocity"]), "-o", str(out), "--config", str(cfg), "--bin-m", "15",
                            "--overwrite"])
    assert r.exit_code == 0, r.output
    assert json.loads((out / "grid.json").read_text())["parameters"]["bin_m"] == 15.0
    cfg.write_text("[grid]\nbin_size = 25.0\n")
    r = runner.invoke(cli, ["grid", str(files["velocity"]), "-o", str(out), "--config", str(cfg), "--overwrite"])
    assert r.exit_code == 2 and "bin_size" in r.output
