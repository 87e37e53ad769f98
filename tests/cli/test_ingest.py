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
