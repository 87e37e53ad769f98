"""`driftproc waves` and `driftproc velocity --source` on the command line.

End to end from NMEA logs written by driftproc.synth.random_waves (1 Hz RMC speed and course,
0.0001' positions): ingest -> gaps -> waves, and gaps -> filter -> velocity --source fused.
"""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest
from click.testing import CliRunner

from driftproc.analysis.waves import CSV_COLUMNS
from driftproc.cli.main import cli
from driftproc.synth.random_waves import RandomWaveConfig, simulate_wave_drifters, write_wave_nmea


@pytest.fixture(scope="module")
def gaps_file(tmp_path_factory):
    d = tmp_path_factory.mktemp("waves")
    tab, truth = simulate_wave_drifters(RandomWaveConfig(duration_s=1024.0), n_drifters=2, seed=5)
    logs = write_wave_nmea(tab, d / "logs")
    r = CliRunner()
    res = r.invoke(cli, ["ingest", *map(str, logs), "-o", str(d / "ingest.parquet")])
    assert res.exit_code == 0, res.output
    res = r.invoke(cli, ["gaps", str(d / "ingest.parquet"), "-o", str(d / "gaps.parquet")])
    assert res.exit_code == 0, res.output
    return d / "gaps.parquet", truth


def test_waves_writes_csv_json_and_figure(gaps_file, tmp_path):
    gp, truth = gaps_file
    out = tmp_path / "w"
    res = CliRunner().invoke(cli, ["waves", str(gp), "-o", str(out), "--depth-m", "6", "--burst-s", "1024",
                                   "--shore-normal-deg", "70"])
    assert res.exit_code == 0, res.output
    csv = pd.read_csv(out / "waves.csv")
    assert list(csv.columns) == list(CSV_COLUMNS)
    assert len(csv) == 2 and (csv.quality == "ok").all()
    for r in csv.itertuples():
        t = truth["drifters"][r.drifter]
        assert abs(r.hs_m / t["hs_m"] - 1) < 0.1  # 1024 s bursts: 13 windows
        assert abs((r.dir_deg - t["dir_from_deg"] + 180) % 360 - 180) < 10
    js = json.loads((out / "waves.json").read_text())
    sp = js["spectra"]
    assert len(sp) == 2 and len(sp[0]["energy_m2_hz"]) == len(sp[0]["frequency_hz"])
    assert js["parameters"]["depth_m"] == 6.0 and js["provenance"]["stage"] == "waves"
    assert (out / "wave_spectra.png").stat().st_size > 1000
    assert "hs_m" in res.output and "dir_deg" in res.output
    # an existing output is refused
    res = CliRunner().invoke(cli, ["waves", str(gp), "-o", str(out), "--depth-m", "6"])
    assert res.exit_code == 1 and "--overwrite" in res.output


def test_waves_reads_a_raw_log_as_ingest_and_gaps_would(gaps_file, tmp_path):
    gp, _ = gaps_file
    log = sorted((gp.parent / "logs").iterdir())[0]
    args = ["--depth-m", "6", "--burst-s", "1024", "--shore-normal-deg", "70"]
    r = CliRunner()
    assert r.invoke(cli, ["waves", str(log), "-o", str(tmp_path / "raw"), *args]).exit_code == 0
    assert r.invoke(cli, ["waves", str(gp), "-o", str(tmp_path / "staged"), *args]).exit_code == 0
    raw = pd.read_csv(tmp_path / "raw" / "waves.csv")
    staged = pd.read_csv(tmp_path / "staged" / "waves.csv")
    pd.testing.assert_frame_equal(raw, staged[staged.drifter == raw.drifter.iloc[0]].reset_index(drop=True))


def test_waves_errors_are_one_line_and_write_nothing(gaps_file, tmp_path):
    from driftproc.io.stagefile import read_stage, write_stage

    gp, _ = gaps_file
    r = CliRunner()
    out = tmp_path / "w"
    res = r.invoke(cli, ["waves", str(gp), "-o", str(out)])
    assert res.exit_code == 2 and "needs the water depth: give --depth-m" in res.output
    df, meta = read_stage(gp)
    nov = tmp_path / "nov.parquet"
    write_stage(df.drop(columns=["sog", "cog"]), nov, meta=meta)
    res = r.invoke(cli, ["waves", str(nov), "-o", str(out), "--depth-m", "6"])
    assert res.exit_code == 1
    last = res.output.strip().splitlines()[-1]
    assert last.startswith("Error: waves: drifter W01 has no receiver velocity")
    slow = tmp_path / "slow.parquet"
    s = df[df.time.dt.second % 4 == 0].drop(columns=["segment", "interpolated"])
    from driftproc.stages.gaps import fill_gaps

    g = fill_gaps(s)
    write_stage(g[0] if isinstance(g, tuple) else g, slow, meta=meta)
    res = r.invoke(cli, ["waves", str(slow), "-o", str(out), "--depth-m", "6"])
    assert res.exit_code == 1 and "sampled at 0.25 Hz" in res.output
    assert r.invoke(cli, ["filter", str(nov), "-o", str(tmp_path / "novf.parquet")]).exit_code == 0
    res = r.invoke(cli, ["velocity", str(tmp_path / "novf.parquet"), "-o", str(tmp_path / "v.parquet"),
                         "--source", "doppler"])
    assert res.exit_code == 1 and "has no receiver velocity" in res.output
    assert not out.exists() and not (tmp_path / "v.parquet").exists()


def test_velocity_source_fused_reports_fields_and_rate(gaps_file, tmp_path):
    gp, _ = gaps_file
    r = CliRunner()
    fp = tmp_path / "f.parquet"
    assert r.invoke(cli, ["filter", str(gp), "-o", str(fp), "--cutoff-hz", "0.2"]).exit_code == 0
    vp = tmp_path / "v.parquet"
    res = r.invoke(cli, ["velocity", str(fp), "-o", str(vp), "--source", "fused"])
    assert res.exit_code == 0, res.output
    assert "source fused" in res.output and "W01: receiver velocity sog/cog at 1 Hz" in res.output
    from driftproc.io.stagefile import read_stage

    v, meta = read_stage(vp)
    rec = meta.history[-1]
    assert rec["parameters"]["source"] == "fused" and rec["parameters"]["crossover_hz"] == 0.01
    assert meta.extra["velocity"]["doppler_filter_cutoff_hz"] == 0.2  # the track's filter, from its history
    assert np.isfinite(v["u"]).all()
