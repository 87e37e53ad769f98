"""`driftproc ingest` on the command line: exit codes, messages, config, provenance."""

from __future__ import annotations

import functools
import json
import operator

import pytest
from click.testing import CliRunner

from driftproc.cli.main import cli
from driftproc.io.stagefile import read_stage


def _s(body):
    return f"${body}*{functools.reduce(operator.xor, body.encode(), 0):02X}"


def _log(n=5):
    out = []
    for k in range(n):
        t = f"0000{k:02d}"
        out.append(_s(f"GPGGA,{t},3157.0000,S,11545.0000,E,1,08,1.0,10.0,M,-30.0,M,,"))
        out.append(_s(f"GPRMC,{t},A,3157.0000,S,11545.0000,E,0.1,10.0,010121,,,A"))
    return "\r\n".join(out) + "\r\n"


@pytest.fixture
def runner():
    return CliRunner()


@pytest.fixture
def logs(tmp_path):
    d = tmp_path / "dep"
    d.mkdir()
    (d / "D01.nmea").write_text(_log(5))
    (d / "D02.nmea").write_text(_log(3) + "garbage line\r\n")
    return d


def test_ingest_folder_report_and_provenance(runner, logs, tmp_path):
    out = tmp_path / "ingest.parquet"
    r = runner.invoke(cli, ["ingest", str(logs), "-o", str(out)])
    assert r.exit_code == 0, r.output
    assert "D01" in r.output and "D02" in r.output and "bad lines: 1" in r.output
    df, meta = read_stage(out)
    assert meta.stage == "ingest" and meta.crs_epsg == 32750
    assert len(meta.history) == 1 and meta.history[0]["stage"] == "ingest"
    assert {i["path"].split("/")[-1] for i in meta.history[0]["inputs"]} == {"D01.nmea", "D02.nmea"}
    assert all(len(i["sha256"]) == 64 for i in meta.history[0]["inputs"])
    assert meta.columns["easting"] == "m"
    assert meta.history[0]["parameters"]["max_hdop"] == 5.0
    assert len(df) == 8


def test_existing_output_refused_without_overwrite(runner, logs, tmp_path):
    out = tmp_path / "ingest.parquet"
    assert runner.invoke(cli, ["ingest", str(logs), "-o", str(out)]).exit_code == 0
    r = runner.invoke(cli, ["ingest", str(logs), "-o", str(out)])
    assert r.exit_code == 1 and "--overwrite" in r.output
    assert runner.invoke(cli, ["ingest", str(logs), "-o", str(out), "--overwrite"]).exit_code == 0


def test_unreadable_file_exit_1_others_written(runner, logs, tmp_path):
    (logs / "empty.nmea").write_bytes(b"")
    out = tmp_path / "ingest.parquet"
    r = runner.invoke(cli, ["ingest", str(logs), "-o", str(out)])
    assert r.exit_code == 1
    assert "empty.nmea" in r.output and "empty" in r.output
    df, _ = read_stage(out)
    assert set(df.drifter) == {"D01", "D02"}


def test_nothing_readable_is_one_clear_error(runner, tmp_path):
    p = tmp_path / "x.nmea"
    p.write_bytes(b"\x00\x01\x02" * 100)
    r = runner.invoke(cli, ["ingest", str(p), "-o", str(tmp_path / "o.parquet")])
    assert r.exit_code == 1
    assert "x.nmea" in r.output
    assert "Traceback" not in r.output
    assert not (tmp_path / "o.parquet").exists()


def test_config_table_flags_win_and_unknown_key(runner, logs, tmp_path):
    cfg = tmp_path / "c.toml"
    cfg.write_text('[ingest]\nmax_hdop = 0.5\n[ingest.drifters]\nD01 = "alpha"\n')
    out = tmp_path / "o.parquet"
    r = runner.invoke(cli, ["ingest", str(logs), "-o", str(out), "--config", str(cfg)])
    assert r.exit_code == 0, r.output
    df, meta = read_stage(out)
    assert "alpha" in set(df.drifter)
    assert meta.history[0]["parameters"]["max_hdop"] == 0.5
    r = runner.invoke(cli, ["ingest", str(logs), "-o", str(out), "--overwrite", "--config", str(cfg),
                            "--max-hdop", "7"])
    _, meta = read_stage(out)
    assert meta.history[0]["parameters"]["max_hdop"] == 7.0  # the flag wins
    cfg.write_text("[ingest]\nmax_hdopp = 3\n")
    r = runner.invoke(cli, ["ingest", str(logs), "-o", str(out), "--overwrite", "--config", str(cfg)])
    assert r.exit_code == 2 and "max_hdopp" in r.output


def test_json_report(runner, logs, tmp_path):
    r = runner.invoke(cli, ["ingest", str(logs), "-o", str(tmp_path / "o.parquet"), "--json"])
    d = json.loads(r.output)
    assert {x["drifter"] for x in d["drifters"]} == {"D01", "D02"}
    assert d["crs_epsg"] == 32750


def test_wrong_stage_file_says_what_to_run(tmp_path, logs, runner):
    from driftproc.errors import StageError

    out = tmp_path / "ingest.parquet"
    runner.invoke(cli, ["ingest", str(logs), "-o", str(out)])
    with pytest.raises(StageError, match="run `driftproc gaps`"):
        read_stage(out, requires="gaps")
    plain = tmp_path / "plain.parquet"
    import pandas as pd

    pd.DataFrame({"a": [1]}).to_parquet(plain)
    with pytest.raises(StageError, match="not a driftproc stage file"):
        read_stage(plain)


def test_a_stage_refuses_a_file_that_is_past_it(tmp_path, logs, runner):
    """Filtering a velocity file would filter twice and overwrite the kept raw positions."""
    out = tmp_path / "run"
    assert runner.invoke(cli, ["run", str(logs), "-o", str(out), "--no-figure", "--keep-stages"]).exit_code == 0
    for stage, f in [("filter", "velocity.parquet"), ("gaps", "gaps.parquet"), ("surfing", "filtered.parquet"),
                     ("velocity", "velocity.parquet")]:
        r = runner.invoke(cli, [stage, str(out / f), "-o", str(tmp_path / f"x_{stage}.parquet")])
        assert r.exit_code == 1, (stage, r.output)
        assert "has already been through" in r.output and "cannot be applied" in r.output
        assert not (tmp_path / f"x_{stage}.parquet").exists()


# --------------------------------------------------------------------------- field days (issue 10)
def _sheet_logs(tmp_path):
    d = tmp_path / "fd"
    d.mkdir()
    (d / "D01.nmea").write_text(_log(5))
    return d


@pytest.mark.parametrize("sheet, match", [
    ("drifter,deployed\nD01,2021-01-01 00:00\n", "no 'recovered' column"),
    ("drifter,deployed,recovered\nD01,yesterday,2021-01-01 00:10\n", "deployed time 'yesterday' of D01 is not a time"),
    ("drifter,deployed,recovered\nD01,2021-01-01 00:10,2021-01-01 00:00\n", "recovered 2021-01-01 00:00 is not after"),
    ("drifter,deployed,recovered\nD7,2021-01-01 00:00,2021-01-01 00:10\n", r"unknown drifter\(s\) D7"),
])
def test_a_bad_sheet_is_one_line_exit_2_and_nothing_written(runner, tmp_path, sheet, match):
    import re

    d = _sheet_logs(tmp_path)
    s = tmp_path / "sheet.csv"
    s.write_text(sheet)
    out = tmp_path / "i.parquet"
    r = runner.invoke(cli, ["ingest", str(d), "-o", str(out), "--deployments", str(s)])
    assert r.exit_code == 2, r.output
    assert re.search(match, r.output) and r.output.count("\n") == 1 and "Traceback" not in r.output
    assert not out.exists()


def test_deployments_option_rejects_fixes_outside_the_sheet(runner, tmp_path):
    d = _sheet_logs(tmp_path)
    s = tmp_path / "sheet.csv"
    s.write_text("drifter,deployed,recovered\nD01,2021-01-01T00:00:01Z,2021-01-01T00:00:03Z\n")
    out = tmp_path / "i.parquet"
    r = runner.invoke(cli, ["ingest", str(d), "-o", str(out), "--deployments", str(s), "--json"])
    assert r.exit_code == 0, r.output
    rep = json.loads(r.output)
    assert rep["windows"][0]["source"] == "sheet" and [c["kind"] for c in rep["cuts"]] == ["outside_sheet"] * 2
    df, meta = read_stage(out)
    assert (~df.rejected).sum() == 3 and meta.history[0]["parameters"]["deployments"] == str(s)


def test_window_none_keeps_a_stationary_log_and_nothing_usable_exits_1(runner, tmp_path):
    d = _sheet_logs(tmp_path)
    out = tmp_path / "i.parquet"
    assert runner.invoke(cli, ["ingest", str(d), "-o", str(out), "--window", "none"]).exit_code == 0
    # a sheet whose only window misses every fix: no usable fix, exit 1, one line, no file
    s = tmp_path / "sheet.csv"
    s.write_text("drifter,deployed,recovered\nD01,2021-01-02T00:00Z,2021-01-02T01:00Z\n")
    out2 = tmp_path / "j.parquet"
    r = runner.invoke(cli, ["ingest", str(d), "-o", str(out2), "--deployments", str(s)])
    assert r.exit_code == 1 and not out2.exists()
    assert "no usable fix in D01.nmea: 5 fixes, all rejected (OUT_OF_WATER 5)" in r.output


def test_nul_bytes_in_a_csv_logger_file_are_read(runner, tmp_path):
    p = tmp_path / "logger.csv"
    p.write_bytes(b"time,lat,ns,lon,ew\n2021-01-01T00:00:00Z,,\x00,,\n"
                  + b"".join(b"2021-01-01T00:00:%02dZ,31.95,S,115.75,E\n" % k for k in range(1, 6))
                  + b"2021-01-01T00:00:06Z,31.9\x005,S,115.75,E\n" + b"\x00" * 64)
    out = tmp_path / "i.parquet"
    r = runner.invoke(cli, ["ingest", str(p), "-o", str(out), "--window", "none"])
    assert r.exit_code == 0, r.output
    assert "bad lines: 1 (control_bytes 1)" in r.output
    df, _ = read_stage(out)
    assert (~df.rejected).sum() == 5 and len(df) == 6


def test_unrecognised_file_suggests_format(runner, tmp_path):
    p = tmp_path / "x.dat"
    p.write_bytes(bytes(range(256)) * 4)
    r = runner.invoke(cli, ["ingest", str(p), "-o", str(tmp_path / "i.parquet")])
    assert r.exit_code == 1 and "--format" in r.output
