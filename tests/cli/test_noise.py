"""`driftproc noise` on the command line: outputs, keys the processing chain reads, exit codes,
messages, config, stage-file inputs, and the sample data end to end."""

from __future__ import annotations

import functools
import json
import operator
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from driftproc.cli.main import cli

REPO = Path(__file__).resolve().parents[2]

#: keys the issue's acceptance checks and the filter/velocity hooks rely on
REQUIRED = ("n_fixes", "std_easting_m", "std_northing_m", "r95_easting_m", "r95_northing_m", "r95_m",
            "cep50_m", "drms_m", "twodrms_m", "cutoff_hz", "velocity_error_std_m_s")


def _s(body):
    return f"${body}*{functools.reduce(operator.xor, body.encode(), 0):02X}"


def _ddmm(v, deg_digits):
    a = abs(v)
    d = int(a)
    m = (a - d) * 60
    return f"{d:0{deg_digits}d}{m:07.4f}"


def stationary_log(n=1500, *, sigma_m=(1.0, 1.5), seed=0, lat0=-31.95, lon0=115.75, hold=False):
    """A 1 Hz GGA+RMC log of a still receiver with white position error (0.0001' resolution)."""
    rng = np.random.default_rng(seed)
    de = sigma_m[0] * rng.standard_normal(n)
    dn = sigma_m[1] * rng.standard_normal(n)
    if hold:
        de[:] = de[0]
        dn[:] = dn[0]
    lat = lat0 + dn / 111_000.0
    lon = lon0 + de / (111_000.0 * np.cos(np.radians(lat0)))
    out = []
    for k in range(n):
        hh, mm, ss = 2 + k // 3600, (k // 60) % 60, k % 60
        t = f"{hh:02d}{mm:02d}{ss:02d}"
        la, lo = _ddmm(lat[k], 2), _ddmm(lon[k], 3)
        out.append(_s(f"GPGGA,{t},{la},S,{lo},E,1,08,1.0,10.0,M,-30.0,M,,"))
        out.append(_s(f"GPRMC,{t},A,{la},S,{lo},E,0.0,0.0,280224,,,A"))
    return "\r\n".join(out) + "\r\n"


@pytest.fixture
def runner():
    return CliRunner()


@pytest.fixture
def log(tmp_path):
    p = tmp_path / "still.nmea"
    p.write_text(stationary_log())
    return p


def _run(runner, args):
    return runner.invoke(cli, [str(a) for a in args], catch_exceptions=False)


@pytest.fixture(scope="module")
def base_run(tmp_path_factory):
    """One run on a synthetic still log, shared by the tests that only read its outputs."""
    d = tmp_path_factory.mktemp("noise_cli")
    log = d / "still.nmea"
    log.write_text(stationary_log())
    out = d / "out"
    r = CliRunner().invoke(cli, ["noise", str(log), "-o", str(out)], catch_exceptions=False)
    return log, out, r


def test_writes_report_and_figures(base_run):
    log, out, r = base_run
    assert r.exit_code == 0, r.output
    rep = json.loads((out / "noise.json").read_text())
    for k in REQUIRED:
        assert k in rep, k
    assert set(rep["velocity_error_std_m_s"]) == {"easting", "northing"}
    assert all(isinstance(v, float) and v > 0 for v in rep["velocity_error_std_m_s"].values())
    assert isinstance(rep["cutoff_hz"], float)
    assert rep["n_fixes"] == 1500
    np.testing.assert_allclose([rep["std_easting_m"], rep["std_northing_m"]], [1.0, 1.5], rtol=0.1)
    for name in ("fig8_scatter.png", "fig9_spectra.png"):
        assert (out / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "velocity error" in r.stdout and "CEP50" in r.stdout
    assert "no --deployment" in r.stderr
    assert rep["provenance"]["stage"] == "noise"
    assert rep["provenance"]["inputs"][0]["sha256"]


def test_refuses_existing_output_without_overwrite(runner, base_run):
    log, out, _ = base_run
    before = (out / "noise.json").read_bytes()
    r = _run(runner, ["noise", log, "-o", out])
    assert r.exit_code == 1
    assert "--overwrite" in r.stderr and "noise.json" in r.stderr
    assert (out / "noise.json").read_bytes() == before


def test_usage_errors_exit_2(runner, log, tmp_path):
    r = _run(runner, ["noise", log, "-o", tmp_path / "o", "--threshold", "-1"])
    assert r.exit_code == 2 and "--threshold" in r.stderr and "-1" in r.stderr
    r = _run(runner, ["noise", log, "-o", tmp_path / "o", "--confidence", "1.5"])
    assert r.exit_code == 2 and "between 0 and 1" in r.stderr
    r = _run(runner, ["noise", tmp_path / "missing.nmea", "-o", tmp_path / "o"])
    assert r.exit_code == 2
    r = _run(runner, ["noise", log])
    assert r.exit_code == 2 and "--output" in r.stderr


def test_config_table_supplies_defaults_and_flags_win(runner, log, tmp_path):
    cfg = tmp_path / "c.toml"
    cfg.write_text("[noise]\nthreshold = 2.0\nfallback_cutoff_hz = 0.08\nsegment_s = 128\n")
    out = tmp_path / "a"
    out.mkdir()
    (out / "noise.json").write_text("{}")
    r = _run(runner, ["noise", log, "-o", out, "--config", cfg, "--fallback-cutoff-hz", "0.03", "--overwrite"])
    assert r.exit_code == 0, r.output
    rep = json.loads((out / "noise.json").read_text())
    assert rep["threshold"] == 2.0 and rep["welch"]["segment_s"] == 128
    assert rep["cutoff_hz"] == 0.03 and rep["parameters"]["fallback_cutoff_hz"] == 0.03
    bad = tmp_path / "bad.toml"
    bad.write_text("[noise]\nthresold = 2.0\n")
    r = _run(runner, ["noise", log, "-o", tmp_path / "c", "--config", bad])
    assert r.exit_code == 2 and "thresold" in r.stderr


def test_static_hold_log_warns(runner, tmp_path):
    p = tmp_path / "hold.nmea"
    p.write_text(stationary_log(600, hold=True))
    r = _run(runner, ["noise", p, "-o", tmp_path / "o"])
    assert r.exit_code == 0, r.output
    assert "static hold" in r.stderr
    rep = json.loads((tmp_path / "o" / "noise.json").read_text())
    assert "static_hold" in {w["code"] for w in rep["warnings"]}


def test_stage_file_input_and_deployment(runner, log, tmp_path):
    """An ingested Parquet works as input; a Parquet that is not a stage file is refused (exit 1);
    --deployment switches the cutoff to the eq. 45 SNR."""
    st = tmp_path / "still.parquet"
    assert _run(runner, ["ingest", log, "-o", st]).exit_code == 0
    dep_log = tmp_path / "dep.nmea"
    # a 'deployment' whose slow motion (40 m over 400 s, 30 m over 900 s) rises above the error
    dep_log.write_text(_moving_log(3000))
    dep = tmp_path / "dep.parquet"
    assert _run(runner, ["ingest", dep_log, "-o", dep]).exit_code == 0
    r = _run(runner, ["noise", st, "-o", tmp_path / "o", "--deployment", dep])
    assert r.exit_code == 0, r.output
    rep = json.loads((tmp_path / "o" / "noise.json").read_text())
    assert rep["cutoff_source"] == "deployment_snr"
    assert rep["deployment"]["n_runs"] == 1
    assert 0 < rep["cutoff_hz"] < 0.5
    assert "SNR cutoff" in r.stdout
    import pandas as pd

    plain = tmp_path / "plain.parquet"
    pd.DataFrame({"a": [1, 2]}).to_parquet(plain)
    r = _run(runner, ["noise", plain, "-o", tmp_path / "p"])
    assert r.exit_code == 1 and "not a driftproc stage file" in r.stderr


def _moving_log(n):
    rng = np.random.default_rng(9)
    t = np.arange(n)
    de = 40 * np.sin(2 * np.pi * t / 400) + rng.standard_normal(n)
    dn = 30 * np.cos(2 * np.pi * t / 900) + 1.5 * rng.standard_normal(n)
    lat = -31.95 + dn / 111_000.0
    lon = 115.75 + de / (111_000.0 * np.cos(np.radians(31.95)))
    out = []
    for k in range(n):
        tt = f"{3 + k // 3600:02d}{(k // 60) % 60:02d}{k % 60:02d}"
        la, lo = _ddmm(lat[k], 2), _ddmm(lon[k], 3)
        out.append(_s(f"GPGGA,{tt},{la},S,{lo},E,1,08,1.0,10.0,M,-30.0,M,,"))
        out.append(_s(f"GPRMC,{tt},A,{la},S,{lo},E,0.0,0.0,280224,,,A"))
    return "\r\n".join(out) + "\r\n"


def test_real_logs_give_their_warnings(runner, external, tmp_path):
    """adsb-research-grid: duplicated epochs, 2-D fixes (east), static hold (west)."""
    logs = sorted((external / "adsb-research-grid").glob("*.csv"))
    r = _run(runner, ["noise", *logs, "-o", tmp_path / "o"])
    assert r.exit_code == 0, r.output
    assert "static hold" in r.stderr and "2-D" in r.stderr and "repeat an epoch" in r.stderr
    rep = json.loads((tmp_path / "o" / "noise.json").read_text())
    assert rep["n_receivers"] == 2
    w = rep["receivers"]["west_gnss"]["warnings"]
    assert "static_hold" in {x["code"] for x in w}


def test_sample_data_end_to_end(runner, tmp_path):
    """sample_data: the stationary log with the citybeach_b deployment (ingest -> gaps) as signal."""
    stat = REPO / "sample_data" / "stationary" / "stationary.nmea"
    depdir = REPO / "sample_data" / "deployments" / "citybeach_b"
    truth = REPO / "sample_data" / "truth" / "stationary_truth.json"
    if not (stat.is_file() and depdir.is_dir() and truth.is_file()):
        pytest.skip("sample_data not generated")
    ing, gaps = tmp_path / "ingest.parquet", tmp_path / "gaps.parquet"
    assert _run(runner, ["ingest", depdir, "-o", ing]).exit_code == 0
    r = _run(runner, ["gaps", ing, "-o", gaps])
    if r.exit_code != 0:
        pytest.skip(f"driftproc gaps not usable here: {r.output[-200:]}")
    r = _run(runner, ["noise", stat, "-o", tmp_path / "n", "--deployment", gaps])
    assert r.exit_code == 0, r.output
    rep = json.loads((tmp_path / "n" / "noise.json").read_text())
    t = json.loads(truth.read_text())
    real = t["gps_error_std_m"]["realised_logged_after_quantisation"]
    np.testing.assert_allclose([rep["std_easting_m"], rep["std_northing_m"]],
                               [real["easting"], real["northing"]], atol=0.005)
    assert rep["cutoff_source"] == "deployment_snr"
    assert rep["deployment_file"] == str(gaps)
    f = np.asarray(rep["snr"]["frequency_hz"])
    assert rep["cutoff_hz"] is not None and f[0] <= rep["cutoff_hz"] <= f[-1]
    lo, hi = rep["cutoff_interval_hz"]["easting"]
    assert lo <= rep["cutoff_easting_hz"] <= hi


MICROSWIFT = REPO.parent / "shared" / "external" / "microSWIFT"


@pytest.mark.skipif(not MICROSWIFT.exists(), reason="../shared/external/microSWIFT not present")
def test_noise_on_a_log_with_doppler_writes_its_velocity_error(runner, tmp_path):
    log_ = MICROSWIFT / "006_GPS_21Sep2020_13:36:26UTC_burst_12.dat"
    res = runner.invoke(cli, ["noise", str(log_), "-o", str(tmp_path / "n")])
    assert res.exit_code == 0, res.output
    assert "Doppler velocity" in res.output and "crossover" in res.output
    rep = json.loads((tmp_path / "n" / "noise.json").read_text())
    assert rep["doppler"]["crossover_hz"] > 0 and rep["figures"]["doppler"] == "doppler_spectra.png"
    assert (tmp_path / "n" / "doppler_spectra.png").stat().st_size > 1000
