"""CLI tests of `driftproc export`: CSV, CF ragged-array NetCDF (opened with xarray), GeoJSON."""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest
from click.testing import CliRunner

from driftproc.cli.main import cli
from driftproc.io.stagefile import read_stage


@pytest.fixture(scope="module")
def velocity_file(sample_data, tmp_path_factory):
    out = tmp_path_factory.mktemp("export") / "run"
    r = CliRunner().invoke(
        cli, ["run", str(sample_data / "deployments" / "citybeach_b"), "-o", str(out), "--no-figure"]
    )
    assert r.exit_code == 0, r.output
    return out / "velocity.parquet"


def test_netcdf_is_a_cf_contiguous_ragged_array_that_xarray_opens(velocity_file, tmp_path):
    xr = pytest.importorskip("xarray")
    nc = tmp_path / "v.nc"
    r = CliRunner().invoke(cli, ["export", str(velocity_file), "-o", str(nc)])
    assert r.exit_code == 0, r.output
    df, meta = read_stage(velocity_file)
    with xr.open_dataset(nc) as ds:
        assert ds.attrs["featureType"] == "trajectory" and ds.attrs["Conventions"].startswith("CF-")
        assert ds["id"].attrs["cf_role"] == "trajectory_id"
        assert ds["rowsize"].attrs["sample_dimension"] == "obs"
        assert ds.sizes["obs"] == len(df) == int(ds["rowsize"].sum())
        assert ds["id"].values.tolist() == list(range(ds.sizes["traj"]))
        ids = [x.decode() for x in ds["drifter"].values]  # fixed-length bytes: awkward/clouddrift load them
        assert ids == list(pd.unique(df["drifter"]))
        np.testing.assert_array_equal(
            ds["rowsize"].values, df.groupby("drifter", sort=False).size().to_numpy()
        )
        np.testing.assert_array_equal(ds["u"].values, df["u"].to_numpy())
        assert ds["u"].attrs["units"] == "m s-1" and ds["lat"].attrs["units"] == "degrees_north"
        t = pd.to_datetime(ds["time"].values, utc=True)
        assert (t == df["time"]).all()
        np.testing.assert_array_equal(ds["surfing"].values.astype(bool), df["surfing"].to_numpy())
        prov = json.loads(ds.attrs["driftproc_provenance"])
        assert [h["stage"] for h in prov["history"]] == meta.stages
        # the ragged layout: trajectory i is obs[start_i : start_i + rowsize_i]
        start = np.r_[0, np.cumsum(ds["rowsize"].values)[:-1]]
        second = slice(int(start[1]), int(start[1] + ds["rowsize"].values[1]))
        np.testing.assert_array_equal(
            ds["easting"].values[second], df[df["drifter"] == ids[1]]["easting"].to_numpy()
        )


def test_geojson_one_linestring_per_segment(velocity_file, tmp_path):
    gj = tmp_path / "v.geojson"
    r = CliRunner().invoke(cli, ["export", str(velocity_file), "-o", str(gj)])
    assert r.exit_code == 0, r.output
    fc = json.loads(gj.read_text())
    df = read_stage(velocity_file)[0]
    segs = df[df["segment"] >= 0].groupby(["drifter", "segment"]).size()
    assert fc["type"] == "FeatureCollection" and len(fc["features"]) == len(segs)
    f0 = fc["features"][0]
    assert f0["geometry"]["type"] == "LineString"
    lon, lat = np.array(f0["geometry"]["coordinates"]).T
    assert np.all((115.7 < lon) & (lon < 115.8) & (-32.0 < lat) & (lat < -31.9))
    assert {"drifter", "segment", "start", "end", "samples", "mean_speed_m_s", "times"} <= set(
        f0["properties"]
    )
    assert len(f0["properties"]["times"]) == len(f0["geometry"]["coordinates"])


def test_netcdf_attributes_from_flags_and_config(velocity_file, tmp_path):
    xr = pytest.importorskip("xarray")
    cfg = tmp_path / "c.toml"
    cfg.write_text('[export.attributes]\ncreator_name = "From Config"\nlicense = "CC0-1.0"\n')
    nc = tmp_path / "a.nc"
    r = CliRunner().invoke(
        cli,
        [
            "export",
            str(velocity_file),
            "-o",
            str(nc),
            "--config",
            str(cfg),
            "--attr",
            "creator_name=From Flag",
            "--layout",
            "incomplete",
        ],
    )
    assert r.exit_code == 0, r.output
    assert "creator_email" in r.output  # the warning names what is still missing
    with xr.open_dataset(nc) as ds:
        assert ds.attrs["creator_name"] == "From Flag" and ds.attrs["license"] == "CC0-1.0"
        assert ds["time"].dims == ("trajectory", "obs")
    r = CliRunner().invoke(
        cli, ["export", str(velocity_file), "-o", str(tmp_path / "b.nc"), "--attr", "oops"]
    )
    assert r.exit_code == 2 and "KEY=VALUE" in r.output


def test_csv_round_trip(velocity_file, tmp_path):
    csv = tmp_path / "v.csv"
    assert CliRunner().invoke(cli, ["export", str(velocity_file), "-o", str(csv)]).exit_code == 0
    back = pd.read_csv(csv)
    df = read_stage(velocity_file)[0]
    assert list(back.columns) == list(df.columns) and len(back) == len(df)
    np.testing.assert_array_equal(back["easting"].to_numpy(), df["easting"].to_numpy())  # exact floats
    assert (pd.to_datetime(back["time"], utc=True) == df["time"]).all()


def test_bad_destinations(velocity_file, tmp_path):
    r = CliRunner().invoke(cli, ["export", str(velocity_file), "-o", str(tmp_path / "v.xlsx")])
    assert r.exit_code == 2 and ".nc" in r.output
    out = tmp_path / "v.csv"
    assert CliRunner().invoke(cli, ["export", str(velocity_file), "-o", str(out)]).exit_code == 0
    r = CliRunner().invoke(cli, ["export", str(velocity_file), "-o", str(out)])
    assert r.exit_code == 1 and "--overwrite" in r.output
    r = CliRunner().invoke(cli, ["export", str(tmp_path / "v.csv"), "-o", str(tmp_path / "w.nc")])
    assert r.exit_code == 1 and "not a driftproc stage file" in r.output


def test_netcdf_refuses_interleaved_drifters(velocity_file, tmp_path):
    from driftproc.errors import OutputError
    from driftproc.io.export import write_netcdf

    df, meta = read_stage(velocity_file)
    mixed = pd.concat([df.iloc[:10], df[df["drifter"] != df["drifter"].iloc[0]].iloc[:10], df.iloc[10:20]])
    with pytest.raises(OutputError, match="contiguous"):
        write_netcdf(mixed, tmp_path / "x.nc", meta=meta)


def test_the_sample_runs_export_passes_the_compliance_checker(velocity_file, tmp_path):
    """The real chain's file (every column the stages write), not only the synthetic one."""
    pytest.importorskip("compliance_checker")
    import warnings

    from driftproc.io.export import STANDARD_NAMES, USER_ATTRIBUTES

    nc = tmp_path / "cc.nc"
    attrs = [a for k in USER_ATTRIBUTES for a in ("--attr", f"{k}=x")]
    assert CliRunner().invoke(cli, ["export", str(velocity_file), "-o", str(nc), *attrs]).exit_code == 0
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)
        from compliance_checker.runner import CheckSuite, ComplianceChecker

        CheckSuite.load_all_available_checkers()
        report = tmp_path / "cc.json"
        ComplianceChecker.run_checker(
            str(nc), ["cf:1.11", "acdd:1.3"], 0, "normal", output_filename=str(report), output_format="json"
        )
    res = json.loads(report.read_text())
    fails = [
        (t, r["name"], m)
        for t in res
        for p in ("high_priorities", "medium_priorities")
        for r in res[t][p]
        if r["value"][0] < r["value"][1]
        for m in r["msgs"]
    ]
    ok = {
        f'variable "{c}" missing the following attributes:'
        for c in read_stage(velocity_file)[0].columns
        if c not in STANDARD_NAMES
    } | {'variable "crs" missing the following attributes:'}
    assert [f for f in fails if not (f[1] in ok and f[2] == "standard_name")] == []
