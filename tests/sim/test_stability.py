"""Which runs blow up or are flagged, and why (driftproc.sim.stability)."""

from __future__ import annotations

import json
import math
from dataclasses import replace

import numpy as np
import pandas as pd
import pytest
from click.testing import CliRunner

from driftproc.cli.simulate import simulate
from driftproc.sim.stability import RK4_IMAG_LIMIT, classify_runs, stability_line, tether_dt_limit_s
from driftproc.sim.sweep import NumericsSpec, SimConfig, simulate_one


def test_rk4_imaginary_axis_limit():
    # independent truth: RK4's amplification 1 + z + z^2/2 + z^3/6 + z^4/24 has modulus 1 at z = i 2 sqrt(2)
    def amp(y):
        z = 1j * y
        return abs(1 + z + z**2 / 2 + z**3 / 6 + z**4 / 24)

    np.testing.assert_allclose(amp(2 * math.sqrt(2)), 1.0, atol=1e-12)
    assert amp(RK4_IMAG_LIMIT * 0.999) <= 1.0 < amp(2 * math.sqrt(2) * 1.01)
    np.testing.assert_allclose(RK4_IMAG_LIMIT, 2 * math.sqrt(2), atol=2e-3)


def test_tether_limit_scales_like_a_cubic_spring():
    # k = 3 E eps^2 / L: the limit goes like 1 / eps, 1 / sqrt(E) and sqrt(L) at fixed masses
    cfg = SimConfig()
    base = tether_dt_limit_s(cfg, 2, strain=0.1)
    np.testing.assert_allclose(tether_dt_limit_s(cfg, 2, strain=0.2), base / 2, rtol=1e-12)
    stiff = replace(cfg, assembly=replace(cfg.assembly, tether_e_n=4e4))
    np.testing.assert_allclose(tether_dt_limit_s(stiff, 2, strain=0.1), base / 2, rtol=1e-12)
    longer = replace(cfg, assembly=replace(cfg.assembly, tether_m=0.4))
    np.testing.assert_allclose(tether_dt_limit_s(longer, 2, strain=0.1), base * 2, rtol=1e-12)
    assert tether_dt_limit_s(cfg, 0, strain=0.3) == math.inf  # no weight, no tether
    assert tether_dt_limit_s(cfg, 1, strain=0.0) == math.inf  # slack: no stiffness


def test_blow_up_and_stiff_runs_are_classified_with_a_reason():
    # dt = 0.1 s is far beyond the limit: non-finite state
    bad, _ = simulate_one(height_m=1.0, period_s=5.0, roller_c=4.0, n_parachutes=3, current_ms=0.0,
                          config=SimConfig(numerics=NumericsSpec(dt_s=0.1)), record=False)
    ok, _ = simulate_one(height_m=1.0, period_s=5.0, roller_c=4.0, n_parachutes=3, current_ms=0.0, record=False)
    df = pd.DataFrame([bad, ok])
    c = classify_runs(df)
    assert list(c.status) == ["blew_up", "ok"]
    assert "non-finite state" in c.reason[0]
    # the default step keeps a margin on the (conservative) tether limit at the strain reached
    assert c.dt_limit_s[1] > 1.25 * ok["dt_s"]
    line = stability_line(df)
    assert line.startswith("stability: 1 blew up (H=1 m/3p x1") and "0 captured" in line
    # a finite run whose step exceeds its conservative limit is flagged "stiff", not "ok"
    stiff = dict(ok, dt_s=c.dt_limit_s[1] * 1.1)
    assert classify_runs(pd.DataFrame([stiff])).status[0] == "stiff"
    # an unphysical strain of an inextensible line counts as blown up
    assert classify_runs(pd.DataFrame([dict(ok, max_tether_strain=0.8)])).status[0] == "blew_up"


@pytest.fixture
def runner():
    return CliRunner()


def test_run_and_sweep_say_so_in_one_line(runner, tmp_path):
    r = runner.invoke(simulate, ["run", "--height", "0.5", "--period", "5", "--roller", "4", "--parachutes", "1",
                                 "-o", str(tmp_path / "r.parquet")])
    assert r.exit_code == 0, r.output
    lines = [ln for ln in r.output.splitlines() if ln.startswith("stability:")]
    assert len(lines) == 1 and lines[0].startswith("stability: ok (dt 2 ms, largest tether strain")
    r = runner.invoke(simulate, ["run", "--height", "0.5", "--period", "5", "--parachutes", "1", "--json",
                                 "-o", str(tmp_path / "j.parquet")])
    assert json.loads(r.output)["stability"] == "ok"
    sw = tmp_path / "tiny.toml"
    sw.write_text("[sweep]\nheights_m = [0.5]\nperiods_s = [5.0]\nroller_c = [4.0]\nparachutes = [1]\n"
                  "currents_ms = [0.0, 0.5]\n")
    r = runner.invoke(simulate, ["sweep", str(sw), "-o", str(tmp_path / "sw")])
    assert r.exit_code == 0, r.output
    lines = [ln for ln in r.output.splitlines() if ln.startswith("stability:")]
    assert len(lines) == 1 and "0 blew up" in lines[0] and "smallest margin" in lines[0]


def test_run_that_blows_up_says_why_and_exits_1(runner, tmp_path):
    r = runner.invoke(simulate, ["run", "--height", "1", "--period", "5", "--roller", "4", "--parachutes", "3",
                                 "--dt", "0.1", "-o", str(tmp_path / "b.parquet")])
    assert r.exit_code == 1
    assert "blew up" in r.output
