"""CLI polish: -v/-q after the subcommand, config errors (exit 2, file + table + key) in every
table whether used or not, no internal keys listed, tables that stay aligned.
"""

from __future__ import annotations

import logging
from pathlib import Path

import pytest
from click.testing import CliRunner

from driftproc.cli.main import cli
from driftproc.cli.options import format_table

REPO = Path(__file__).resolve().parents[2]
NMEA = "$GPGGA,000001.00,3156.3400,S,11545.0600,E,1,08,0.9,1.0,M,,M,,*4C\n"


@pytest.fixture(autouse=True)
def _restore_logging():
    yield
    logging.getLogger("driftproc").setLevel(logging.WARNING)


@pytest.fixture()
def log_file(tmp_path):
    p = tmp_path / "D01.nmea"
    p.write_text(NMEA)
    return p


def _cfg(tmp_path, text, name="c.toml"):
    p = tmp_path / name
    p.write_text(text)
    return p


@pytest.fixture
def command_level(monkeypatch):
    """The ``driftproc`` logger's level while each command ran (a command called in-process gives
    the caller's logging back when it ends: ``cli.main._restore_logging``)."""
    import driftproc.cli.main as m

    seen: list[int] = []
    restore = m._restore_logging

    def spy(state):
        seen.append(logging.getLogger("driftproc").level)
        restore(state)

    monkeypatch.setattr(m, "_restore_logging", spy)
    return seen


@pytest.mark.parametrize(
    "args, level",
    [
        (["-v"], logging.INFO),
        (["-vv"], logging.DEBUG),
        (["-q"], logging.ERROR),
        (["-v", "-q"], logging.WARNING),
    ],
)
def test_verbosity_after_the_subcommand(tmp_path, args, level, command_level):
    r = CliRunner().invoke(cli, ["gaps", "--help", *args])
    assert r.exit_code == 0 and "--verbose" in r.output and "--quiet" in r.output
    r = CliRunner().invoke(
        cli, ["gaps", str(tmp_path / "missing.parquet"), "-o", str(tmp_path / "g.parquet"), *args]
    )
    assert "No such option" not in r.output
    assert command_level[-1] == level


def test_verbosity_before_and_after_add_up_and_reach_subgroups(tmp_path, command_level):
    CliRunner().invoke(cli, ["-v", "gaps", str(tmp_path / "x.parquet"), "-o", str(tmp_path / "y"), "-v"])
    assert command_level[-1] == logging.DEBUG
    r = CliRunner().invoke(cli, ["simulate", "wave", "--help"])
    assert r.exit_code == 0 and "--quiet" in r.output


def test_typo_in_ingest_csv_with_nmea_inputs_is_a_usage_error(tmp_path, log_file):
    cfg = _cfg(tmp_path, '[ingest.csv]\nlatt = "Lat"\n')
    r = CliRunner().invoke(
        cli, ["ingest", str(log_file), "-o", str(tmp_path / "i.parquet"), "--config", str(cfg)]
    )
    assert r.exit_code == 2, r.output
    assert str(cfg) in r.output and "[ingest.csv]" in r.output and "'latt'" in r.output
    assert "no readable input" not in r.output and not (tmp_path / "i.parquet").exists()


@pytest.mark.parametrize(
    "text, table, key",
    [
        ("[gaps]\nmax_gap_s = -3\n", "[gaps]", "max_gap_s"),
        ("[ingest]\nmax_hdop = -1\n", "[ingest]", "max_hdop"),
        ('[ingest]\nreject = ["NOFIX"]\n', "[ingest]", "NOFIX"),
        ("[ingest.frame]\norigin_lat = 1.0\n", "[ingest.frame]", "origin_lon"),
        ("[validate]\nbootstrapp = 10\n", "[validate]", "bootstrapp"),  # a table export never reads
        ('[surfing]\nspeed_threshold_m_s = "fast"\n', "[surfing]", "speed_threshold_m_s"),
        ("[simulate.swep]\nx = 1\n", "[simulate]", "swep"),
        ("gaps = 3\n", "[gaps]", "must be a table"),
    ],
)
def test_every_config_error_exits_2_naming_file_table_and_key(tmp_path, text, table, key):
    cfg = _cfg(tmp_path, text)
    src = tmp_path / "v.csv"
    src.write_text("x\n")
    r = CliRunner().invoke(cli, ["export", str(src), "-o", str(tmp_path / "o.csv"), "--config", str(cfg)])
    assert r.exit_code == 2, r.output
    line = " ".join(r.output.split())  # click wraps long lines
    assert str(cfg) in line and table in line and key in line


def test_known_keys_never_list_internal_ones(tmp_path):
    cfg = _cfg(tmp_path, "[gaps]\nmax_gapp_s = 3\n")
    r = CliRunner().invoke(cli, ["gaps", "x.parquet", "-o", "y.parquet", "--config", str(cfg)])
    assert r.exit_code == 2 and "max_gap_s" in r.output
    for internal in ("as_json", "verbose", "quiet", "overwrite", "output", "config"):
        assert internal not in r.output.split("known keys:")[1]


@pytest.mark.parametrize("name", ["default.toml", "citybeach.toml"])
def test_shipped_configs_pass_every_check(tmp_path, name):
    from driftproc.cli.options import check_config_tables
    from driftproc.config import load_config

    check_config_tables(load_config(REPO / "configs" / name), name)


def test_format_table_stays_aligned_with_long_names():
    rows = [
        ["D01", "3476", "0.327"],
        ["a-drifter-with-a-very-long-name", "12", None],
        ["D3", "100000", "1.000"],
    ]
    text = format_table(["drifter", "fixes", "mean_speed_m_s"], rows)
    lines = text.splitlines()
    assert len({len(x) for x in lines}) == 1  # right-aligned last column: equal line lengths
    ends = [[i + len(tok) for i, tok in _tokens(x)] for x in lines]
    assert all(e[1:] == ends[0][1:] for e in ends)  # every numeric column ends at the same place
    assert lines[2].split()[-1] == "-"
    with pytest.raises(ValueError, match="3 cells"):
        format_table(["a", "b", "c"], [["1", "2"]])


def _tokens(line):
    import re

    return [(m.start(), m.group()) for m in re.finditer(r"\S+", line)]
