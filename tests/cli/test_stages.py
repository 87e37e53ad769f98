"""CLI tests of `driftproc gaps | surfing | filter | velocity`."""

from __future__ import annotations

import json

import numpy as np
import pytest
from click.testing import CliRunner

from driftproc.cli.main import cli
from driftproc.io.stagefile import read_stage


@pytest.fixture(scope="module")
def runner():
    return CliRunner()


@pytest.fixture(scope="module")
def ingested(sample_data, tmp_path_factory):
    d = tmp_path_factory.mktemp("stages")
    p = d / "ingest.parquet"
    r = CliRunner().invoke(cli, ["ingest", str(sample_data / "deployments" / "citybeach_b"), "-o", str(p)])
    assert r.exit_code == 0, r.output
    return p


def _chain(runner, ingested, d):
    files = {}
    prev = ingested
    for cmd, name in (("gaps", "g"), ("surfing", "s"), ("filter", "f"), ("velocity", "v")):
        out = d / f"{name}.parquet"
        r = runner.invoke(cli, [cmd, str(prev), "-o", str(out)])
        assert r.exit_code == 0, r.output
        files[cmd] = (out, r.output)
        prev = out
    return files


def test_the_four_commands_in_a_row(runner, ingested, tmp_path):
    files = _chain(runner, ingested, tmp_path)
    assert "gaps filled" in files["gaps"][1]
    assert "event(s)" in files["surfing"][1] and "drifter" in files["surfing"][1]
    assert "settling time 43 s" in files["filter"][1]
    df, meta = read_stage(files["velocity"][0])
    assert meta.stages == ["ingest", "gaps", "surfing", "filter", "velocity"]
    for c in ("drifter", "time", "easting", "northing", "u", "v", "ax", "ay", "segment", "interpolated",
              "surfing", "edge", "easting_raw", "northing_raw"):
        assert c in df.columns
    rec = meta.history[-2]
    assert rec["parameters"]["cutoff_hz"] == 0.05 and rec["inputs"][0]["sha256"]


def test_wrong_stage_file_says_what_to_run_first(runner, ingested, tmp_path):
    r = runner.invoke(cli, ["velocity", str(ingested), "-o", str(tmp_path / "v.parquet")])
    assert r.exit_code == 1
    assert "run `driftproc filter`" in r.output
    r = runner.invoke(cli, ["surfing", str(ingested), "-o", str(tmp_path / "s.parquet")])
    assert r.exit_code == 1 and "run `driftproc gaps`" in r.output
    assert not (tmp_path / "v.parquet").exists()


def test_existing_output_needs_overwrite(runner, ingested, tmp_path):
    out = tmp_path / "g.parquet"
    assert runner.invoke(cli, ["gaps", str(ingested), "-o", str(out)]).exit_code == 0
    r = runner.invoke(cli, ["gaps", str(ingested), "-o", str(out)])
    assert r.exit_code == 1 and "--overwrite" in r.output
    assert runner.invoke(cli, ["gaps", str(ingested), "-o", str(out), "--overwrite"]).exit_code == 0


def test_config_supplies_options_and_flags_win(runner, ingested, tmp_path):
    cfg = tmp_path / "c.toml"
    cfg.write_text("[gaps]\nmax_gap_s = 2.0\nmethod = 'pchip'\n")
    out = tmp_path / "g.parquet"
    r = runner.invoke(cli, ["gaps", str(ingested), "-o", str(out), "--config", str(cfg), "--max-gap-s", "20"])
    assert r.exit_code == 0, r.output
    p = read_stage(out)[1].history[-1]["parameters"]
    assert (p["max_gap_s"], p["method"]) == (20.0, "pchip")
    cfg.write_text("[gaps]\nmax_gapp_s = 2.0\n")
    r = runner.invoke(cli, ["gaps", str(ingested), "-o", str(tmp_path / "x.parquet"), "--config", str(cfg)])
    assert r.exit_code == 2 and "max_gapp_s" in r.output


def test_filter_cutoff_checks_and_auto_from_noise_report(runner, ingested, tmp_path):
    g = tmp_path / "g.parquet"
    assert runner.invoke(cli, ["gaps", str(ingested), "-o", str(g)]).exit_code == 0
    r = runner.invoke(cli, ["filter", str(g), "-o", str(tmp_path / "f.parquet"), "--cutoff-hz", "0.5"])
    assert r.exit_code == 1 and "Nyquist" in r.output
    r = runner.invoke(cli, ["filter", str(g), "-o", str(tmp_path / "f.parquet"), "--cutoff-hz", "fast"])
    assert r.exit_code == 2 and "'auto'" in r.output
    r = runner.invoke(cli, ["filter", str(g), "-o", str(tmp_path / "f.parquet"), "--cutoff-hz", "auto"])
    assert r.exit_code == 2 and "--noise-report" in r.output
    noise = tmp_path / "noise.json"
    noise.write_text(json.dumps({"cutoff_hz": 0.04, "velocity_error_std_m_s": {"easting": 0.05, "northing": 0.09}}))
    f = tmp_path / "f.parquet"
    r = runner.invoke(cli, ["filter", str(g), "-o", str(f), "--cutoff-hz", "auto", "--noise-report", str(noise)])
    assert r.exit_code == 0, r.output
    assert "cutoff 0.04 Hz" in r.output
    assert "not been through `driftproc surfing`" in r.output  # warned on stderr (mixed in the runner)
    v = tmp_path / "v.parquet"
    r = runner.invoke(cli, ["velocity", str(f), "-o", str(v), "--noise-report", str(noise), "--json"])
    assert r.exit_code == 0, r.output
    assert json.loads(r.output)["report"]["scheme"] == "centred"
    df = read_stage(v)[0]
    ok = np.isfinite(df["u"])
    assert (df.loc[ok, "u_err"] == 0.05).all() and (df.loc[ok, "v_err"] == 0.09).all()


def test_bad_table_is_reported(runner, ingested, tmp_path):
    import pandas as pd

    from driftproc.io.stagefile import write_stage

    df, meta = read_stage(ingested)
    i = int(np.flatnonzero(~df["rejected"].to_numpy())[5])
    df.loc[i, "easting"] = np.nan
    bad = tmp_path / "bad.parquet"
    write_stage(df, bad, meta=meta)
    r = runner.invoke(cli, ["gaps", str(bad), "-o", str(tmp_path / "g.parquet")])
    assert r.exit_code == 1 and "NaN" in r.output and "easting" in r.output
    df, meta = read_stage(ingested)
    df = pd.concat([df.iloc[:20], df.iloc[[10]], df.iloc[20:]], ignore_index=True)
    write_stage(df, tmp_path / "dup.parquet", meta=meta)
    r = runner.invoke(cli, ["gaps", str(tmp_path / "dup.parquet"), "-o", str(tmp_path / "g.parquet")])
    assert r.exit_code == 1 and "not sorted" in r.output
