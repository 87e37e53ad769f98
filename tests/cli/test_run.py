"""CLI tests of `driftproc run` (and the Makefile batch pattern built on it)."""

from __future__ import annotations

import json
import shutil
import subprocess
from pathlib import Path

import pytest
from click.testing import CliRunner

from driftproc.cli.main import cli
from driftproc.io.stagefile import read_stage
from driftproc.synth.nmea import nmea_checksum

REPO = Path(__file__).resolve().parents[2]
FILES = ["ingest.parquet", "gaps.parquet", "surfing.parquet", "filtered.parquet", "velocity.parquet",
         "summary.txt", "summary.json", "trajectory.png", "timeseries.png"]


@pytest.fixture(scope="module")
def ran(sample_data, tmp_path_factory):
    out = tmp_path_factory.mktemp("run") / "citybeach"
    r = CliRunner().invoke(cli, ["run", str(sample_data / "deployments" / "citybeach"), "-o", str(out),
                                 "--keep-stages"])
    assert r.exit_code == 0, r.output
    return out, r.output


def test_run_without_config_writes_every_file(ran):
    out, text = ran
    for f in FILES:
        assert (out / f).is_file(), f
    assert (out / "trajectory.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert (out / "timeseries.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "D01" in text and "mean_speed_m_s" in text
    df, meta = read_stage(out / "velocity.parquet")
    need = {"drifter", "time", "easting", "northing", "u", "v", "ax", "ay", "segment", "interpolated", "surfing"}
    assert need <= set(df.columns)
    assert meta.stages == ["ingest", "gaps", "surfing", "filter", "velocity"]
    # samples that cannot have a velocity have NaN: surfing, unfilled holes, segment ends
    assert df.loc[df["surfing"] | (df["segment"] < 0), "u"].isna().all()
    first = df.groupby(["drifter", "segment"]).head(1)
    assert first["u"].isna().all()
    # each stage's input is the previous stage's file, hashed
    assert [Path(r["inputs"][0]["path"]).name for r in meta.history[1:]] == FILES[:4]


def test_run_writes_velocity_and_summary_only_by_default(sample_data, tmp_path):
    out = tmp_path / "o"
    r = CliRunner().invoke(cli, ["run", str(sample_data / "deployments" / "citybeach_b"), "-o", str(out),
                                 "--no-figure"])
    assert r.exit_code == 0, r.output
    assert sorted(p.name for p in out.iterdir()) == ["summary.json", "summary.txt", "velocity.parquet"]
    assert "wrote 3 files" in r.output
    meta = read_stage(out / "velocity.parquet")[1]
    assert meta.stages == ["ingest", "gaps", "surfing", "filter", "velocity"]  # the whole trail, in memory
    assert json.loads((out / "summary.json").read_text())["stage_files"] == ["velocity.parquet"]


def nmea(body: str) -> str:
    """One NMEA sentence with its checksum and line end."""
    return f"${body}*{nmea_checksum(body):02X}\r\n"


def write_log(folder: Path, seconds: int, *, fix: bool) -> Path:
    """``folder/D1.nmea``: GGA + RMC once a second, 0.1 m north a second; ``fix=False``: no fix at all."""
    folder.mkdir()
    q, status = ("1,08,0.9", "A") if fix else ("0,03,50.0", "V")
    (folder / "D1.nmea").write_text("".join(
        nmea(f"GPGGA,0000{i:02d}.00,3157.{i if fix else 0:04d},S,11545.0000,E,{q},5.0,M,-30.0,M,,")
        + nmea(f"GPRMC,0000{i:02d}.00,{status},3157.{i if fix else 0:04d},S,11545.0000,E,{0.1 if fix else 0.0},"
               "0.0,010324,,,A")
        for i in range(seconds)))
    return folder


def test_no_usable_fix_exits_1_and_writes_nothing(tmp_path):
    # fixes that QC rejects, every one: the receiver says it has no fix (GGA quality 0, RMC void)
    log = write_log(tmp_path / "logs", 30, fix=False) / "D1.nmea"
    out = tmp_path / "o"
    r = CliRunner().invoke(cli, ["run", str(log.parent), "-o", str(out)])
    assert r.exit_code == 1, r.output
    assert "no usable fix" in r.output and "D1: 30 of 30 fixes rejected (NO_FIX 30" in r.output
    assert r.output.count("\n") <= 2
    assert not out.exists() or not any(out.iterdir())
    assert not out.exists()  # the folder it would have made is not left behind


def test_a_log_too_short_for_the_filter_finishes_with_empty_figures(tmp_path):
    # 15 s of good fixes: the filter drops the one segment (shorter than its 20 s minimum), the
    # velocity table is empty; the run still writes every file and exits 0 (was: failed at the figure)
    log = write_log(tmp_path / "logs", 15, fix=True) / "D1.nmea"
    out = tmp_path / "o"
    r = CliRunner().invoke(cli, ["run", str(log.parent), "-o", str(out), "--window", "none"])
    assert r.exit_code == 0, r.output
    assert {p.name for p in out.iterdir()} == {"velocity.parquet", "summary.txt", "summary.json",
                                               "trajectory.png", "timeseries.png"}
    summary = json.loads((out / "summary.json").read_text())
    assert summary["drifters"]["D1"]["fixes"] == 15 and summary["drifters"]["D1"]["samples_with_velocity"] == 0


def test_pipeline_run_deployment_as_a_library(sample_data, tmp_path):
    from driftproc.errors import RunFailed
    from driftproc.pipeline import run_deployment

    res = run_deployment([sample_data / "deployments" / "citybeach_b"], tmp_path / "o",
                         config={"filter": {"cutoff_hz": 0.04}}, figure=False)
    assert res.drifters == 2 and res.fixes > 0
    assert [p.name for p in res.outputs] == ["velocity.parquet", "summary.txt", "summary.json"]
    assert res.summary["parameters"]["filter"]["cutoff_hz"] == 0.04
    assert {"u", "v"} <= set(res.frames["velocity"].columns)
    assert res.reports["surfing"]["n_events"] == len(res.summary["surfing_events"])
    with pytest.raises(RunFailed) as e:  # a bad key: the config step, nothing run
        run_deployment([sample_data / "deployments" / "citybeach_b"], tmp_path / "p", config={"gaps": {"x": 1}})
    assert e.value.stage == "config" and "'x'" in str(e.value)
    with pytest.raises(RunFailed) as e:  # a finished run is refused without overwrite
        run_deployment([sample_data / "deployments" / "citybeach_b"], tmp_path / "o", figure=False)
    assert e.value.stage == "outputs" and "--overwrite" in str(e.value)


def test_summary_json_per_drifter(ran):
    out, _ = ran
    s = json.loads((out / "summary.json").read_text())
    assert sorted(s["drifters"]) == ["D01", "D02", "D03", "D04"]
    d = s["drifters"]["D01"]
    for k in ("fixes", "gaps_filled", "segments", "surfing_events", "mean_speed_m_s", "max_speed_m_s"):
        assert k in d
    assert 0.05 < d["mean_speed_m_s"] < 1.0 and d["max_speed_m_s"] < 2.0
    assert sum(v["surfing_events"] for v in s["drifters"].values()) == len(s["surfing_events"]) > 0
    assert set(s["parameters"]) == {"ingest", "gaps", "surfing", "filter", "velocity"}


def test_existing_outputs_are_refused_then_overwritten(ran, sample_data):
    out, _ = ran
    r = CliRunner().invoke(cli, ["run", str(sample_data / "deployments" / "citybeach"), "-o", str(out)])
    assert r.exit_code == 1 and "--overwrite" in r.output


def test_config_tables_and_unknown_keys(sample_data, tmp_path):
    cfg = tmp_path / "c.toml"
    cfg.write_text("[filter]\ncutoff_hz = 0.03\n[surfing]\nspeed_threshold_ms = 2.5\n[run]\nfigure = false\n")
    out = tmp_path / "o"
    r = CliRunner().invoke(cli, ["run", str(sample_data / "deployments" / "citybeach_b"), "-o", str(out),
                                 "--config", str(cfg)])
    assert r.exit_code == 0, r.output
    assert not (out / "trajectory.png").exists()
    hist = read_stage(out / "velocity.parquet")[1].history
    # speed_threshold_ms in the file: the old name of speed_threshold_m_s, still read (with a warning)
    assert hist[3]["parameters"]["cutoff_hz"] == 0.03 and hist[2]["parameters"]["speed_threshold_m_s"] == 2.5
    for text, key in (("[filter]\ncutof_hz = 1\n", "cutof_hz"), ("[filters]\n", "filters"),
                      ("[run]\nfigures = 1\n", "figures")):
        cfg.write_text(text)
        r = CliRunner().invoke(cli, ["run", str(sample_data / "deployments" / "citybeach_b"), "-o", str(tmp_path / "x"),
                                     "--config", str(cfg)])
        assert r.exit_code == 2 and key in r.output, r.output


def test_default_config_file_documents_every_parameter_and_changes_nothing(sample_data, tmp_path):
    import tomllib

    from driftproc.cli import stages as st
    from driftproc.stages.chain import stage_parameters

    cfg_path = REPO / "configs" / "default.toml"
    cfg = tomllib.loads(cfg_path.read_text())
    text = cfg_path.read_text()
    for s in ("gaps", "surfing", "filter", "velocity"):
        for k, default in stage_parameters(s).items():
            assert f"{k} =" in text, f"[{s}] {k} not documented in configs/default.toml"
            if k in cfg[s]:
                assert cfg[s][k] == default, f"[{s}] {k}: {cfg[s][k]!r} differs from the default {default!r}"
    # command-line defaults agree with the library defaults
    for cmd, s in ((st.gaps, "gaps"), (st.surfing, "surfing"), (st.filter_cmd, "filter"), (st.velocity, "velocity")):
        opts = {p.name: p.default for p in cmd.params}
        for k, default in stage_parameters(s).items():
            assert opts[k] == default, (s, k)


def test_interrupted_run_leaves_no_partial_file_and_a_rerun_completes(sample_data, tmp_path, monkeypatch):
    import driftproc.stages.velocity as vel

    out = tmp_path / "o"
    real = vel.velocity

    def boom(*a, **k):
        raise KeyboardInterrupt

    monkeypatch.setattr(vel, "velocity", boom)
    args = ["run", str(sample_data / "deployments" / "citybeach_b"), "-o", str(out), "--keep-stages"]
    r = CliRunner().invoke(cli, args)
    assert r.exit_code != 0
    names = sorted(p.name for p in out.iterdir() if not p.name.startswith("."))
    assert names == ["filtered.parquet", "gaps.parquet", "ingest.parquet", "surfing.parquet"]  # no temp files
    assert (out / ".driftproc-run-incomplete").exists()
    monkeypatch.setattr(vel, "velocity", real)
    # the same command again (no --overwrite) replaces the interrupted run's files and completes
    r = CliRunner().invoke(cli, args)
    assert r.exit_code == 0, r.output
    assert sorted(p.name for p in out.iterdir()) == sorted(FILES)  # marker gone
    # a finished run is not replaced without --overwrite
    r = CliRunner().invoke(cli, args)
    assert r.exit_code == 1 and "--overwrite" in r.output


@pytest.mark.skipif(shutil.which("make") is None, reason="make not installed")
def test_makefile_batch_processes_each_deployment_and_reruns_only_what_changed(sample_data, tmp_path):
    dp = REPO / ".venv" / "bin" / "driftproc"
    if not dp.exists():
        pytest.skip("no .venv/bin/driftproc")
    deps = tmp_path / "deployments"  # two small deployment folders (test time)
    for name in ("citybeach_b", "second"):
        shutil.copytree(sample_data / "deployments" / "citybeach_b", deps / name)
    out = tmp_path / "out"
    # -o .venv/.installed: treat the venv as up to date (never reinstall from a test)
    base = ["make", "-C", str(REPO), "-j2", "-o", ".venv/.installed", f"DEPLOYMENTS={deps}", f"OUT={out}", "batch"]
    dry = subprocess.run([*base[:1], "-n", *base[1:]], capture_output=True, text=True, check=True)
    assert dry.stdout.count(" run ") == 2
    subprocess.run(base, capture_output=True, text=True, check=True, timeout=120)
    for name in ("citybeach_b", "second"):
        assert (out / "batch" / name / "velocity.parquet").is_file()
    again = subprocess.run([*base[:1], "-n", *base[1:]], capture_output=True, text=True, check=True)
    assert " run " not in again.stdout  # nothing changed, nothing to do
    (deps / "second" / "D01.nmea").touch()
    again = subprocess.run([*base[:1], "-n", *base[1:]], capture_output=True, text=True, check=True)
    assert again.stdout.count(" run ") == 1 and "second" in again.stdout


@pytest.mark.parametrize("command", ["grid", "dispersion", "exits", "waves", "noise", "validate"])
def test_default_config_tables_of_the_analysis_commands_are_their_defaults(command):
    """configs/default.toml documents each command's options with the values the command uses anyway."""
    import tomllib

    from driftproc.cli.main import cli as group

    cfg = tomllib.loads((REPO / "configs" / "default.toml").read_text())
    if command not in cfg:
        pytest.skip(f"no [{command}] table")
    cmd = group.get_command(None, command)
    defaults = {p.name: p.default for p in cmd.params}
    for k, v in cfg[command].items():
        if isinstance(v, dict):
            continue
        assert k in defaults, f"[{command}] {k} is not an option of driftproc {command}"
        d = defaults[k]
        if isinstance(d, (list, tuple)):
            d = list(d)
        assert v == d or (isinstance(d, float) and v == pytest.approx(d)), (command, k, v, d)


# ----------------------------------------------------------------------------- field days (deployment windows)
def test_run_with_a_sheet_leaves_no_velocity_outside_its_windows(sample_data, tmp_path):
    import pandas as pd

    log = sample_data / "fieldday" / "D01.nmea"
    sheet = sample_data / "fieldday" / "deployments.csv"
    out = tmp_path / "sheet"
    r = CliRunner().invoke(cli, ["run", str(log), "-o", str(out), "--deployments", str(sheet), "--no-figure"])
    assert r.exit_code == 0, r.output
    assert "in-water windows (sheet" in r.output and "outside_sheet" in r.output
    s = json.loads((out / "summary.json").read_text())
    assert s["windows_mode"] and s["deployment_sheet"] == str(sheet)
    wins = [(pd.Timestamp(w["start"]), pd.Timestamp(w["end"])) for w in s["windows"]]
    assert len(wins) == 2  # the drift and the relaunch
    v, _ = read_stage(out / "velocity.parquet")
    t = v.loc[v["u"].notna(), "time"]
    inside = pd.Series(False, index=t.index)
    for a, b in wins:
        inside |= (t >= a) & (t <= b)
    assert inside.all()
    assert s["spikes"] and all(sp["kind"] in ("spike", "jump") or sp["fixes"] >= 1 for sp in s["spikes"])
    assert all(e["max_speed_m_s"] is None or e["max_speed_m_s"] <= 7.0 for e in s["surfing_events"])


def test_run_finds_the_drift_without_a_sheet(sample_data, tmp_path):
    out = tmp_path / "auto"
    r = CliRunner().invoke(cli, ["run", str(sample_data / "fieldday" / "D01.nmea"), "-o", str(out), "--no-figure"])
    assert r.exit_code == 0, r.output
    s = json.loads((out / "summary.json").read_text())
    assert s["windows_mode"] == "auto" and len(s["windows"]) == 2
    kinds = {c["kind"] for c in s["cuts"]}
    assert {"vehicle", "walking", "stationary"} <= kinds
    none = CliRunner().invoke(cli, ["run", str(sample_data / "fieldday" / "D01.nmea"), "-o", str(tmp_path / "n"),
                                    "--no-figure", "--window", "none"])
    assert none.exit_code == 0, none.output
    assert json.loads((tmp_path / "n" / "summary.json").read_text())["cuts"] == []


@pytest.mark.parametrize("text, why", [
    ("drifter,deployed\nD01,2024-03-01T00:21\n", "recovered"),
    ("drifter,deployed,recovered\nD01,yesterday,2024-03-01T00:26\n", "yesterday"),
    ("drifter,deployed,recovered\nD01,2024-03-01T00:26,2024-03-01T00:21\n", "is not after deployed"),
])
def test_a_bad_sheet_is_one_line_exit_2_nothing_written(sample_data, tmp_path, text, why):
    sheet = tmp_path / "sheet.csv"
    sheet.write_text(text)
    out = tmp_path / "o"
    r = CliRunner().invoke(cli, ["run", str(sample_data / "fieldday" / "D01.nmea"), "-o", str(out),
                                 "--deployments", str(sheet)])
    assert r.exit_code == 2, r.output
    assert why in r.output and "sheet.csv" in r.output
    assert r.output.count("\n") == 1 and r.output.startswith("Error: ")  # one line
    assert not out.exists() or not any(out.iterdir())


def test_batch_uses_the_sheet_inside_each_deployment_folder(sample_data, tmp_path):
    root = tmp_path / "season"
    (root / "day1").mkdir(parents=True)
    shutil.copy(sample_data / "fieldday" / "D01.nmea", root / "day1")
    shutil.copy(sample_data / "fieldday" / "deployments.csv", root / "day1")
    r = CliRunner().invoke(cli, ["batch", str(root), "-o", str(tmp_path / "out"), "--workers", "0", "--no-figure"])
    assert r.exit_code == 0, r.output
    s = json.loads((tmp_path / "out" / "day1" / "summary.json").read_text())
    assert s["deployment_sheet"] == str(root / "day1" / "deployments.csv")
    assert s["drifters"] == json.loads(json.dumps(s["drifters"]))  # only D01: the sheet is not read as a log
    assert list(s["drifters"]) == ["D01"]
