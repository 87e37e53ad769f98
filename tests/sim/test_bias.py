"""``simulate bias``: error against current and the implied regression drifter = M U + I."""

from __future__ import annotations

import json

import numpy as np
import pytest
from click.testing import CliRunner

from driftproc.cli.simulate import simulate
from driftproc.sim.bias import bias_from_conditions, line_fit, parse_currents


@pytest.fixture
def runner():
    return CliRunner()


def test_line_fit_against_numpy_and_scipy():
    # independent reference: numpy's polyfit and scipy's linregress (its stderr/intercept_stderr)
    from scipy.stats import linregress

    rng = np.random.default_rng(1)
    x = np.linspace(-1, 1, 9)
    y = 0.9 * x + 0.05 + 0.01 * rng.standard_normal(9)
    f = line_fit(x, y)
    M, inter = np.polyfit(x, y, 1)
    np.testing.assert_allclose([f["M"], f["I"]], [M, inter], rtol=1e-12)
    lr = linregress(x, y)
    from scipy.stats import t

    q = t.ppf(0.975, 7)
    np.testing.assert_allclose(f["M_ci"], [lr.slope - q * lr.stderr, lr.slope + q * lr.stderr], rtol=1e-10)
    np.testing.assert_allclose(f["I_ci"], [lr.intercept - q * lr.intercept_stderr,
                                           lr.intercept + q * lr.intercept_stderr], rtol=1e-10)
    np.testing.assert_allclose(f["r2"], lr.rvalue**2, rtol=1e-12)
    with pytest.raises(ValueError, match="two different currents"):
        line_fit([0.5, 0.5], [1, 2])


def test_parse_currents():
    assert parse_currents("-1:1:0.25") == [round(-1 + 0.25 * i, 12) for i in range(9)]
    assert parse_currents("0:0.3:0.1") == [0.0, 0.1, 0.2, 0.3]
    for bad, msg in [("abc", "currents must be"), ("1:0:0.5", "stop >= start"), ("0:1:0", "step > 0"),
                     ("0.5", "at least two"), ("0.5,0.5", "at least two"), ("1:2", "currents must be"),
                     ("nan,1", "finite"), ("0:1000:0.1", "too many")]:
        with pytest.raises(ValueError, match=msg):
            parse_currents(bad)


def test_uniform_current_no_waves_gives_identity():
    # analytic truth: without waves the drifter moves with U (M = 1, I = 0)
    b = bias_from_conditions(height_m=0.0, period_s=5.0, roller_c=0.0, n_parachutes=1,
                             currents_m_s=[-0.5, 0.0, 0.5], depth_m=2.0)
    np.testing.assert_allclose([b.M, b.I], [1.0, 0.0], atol=1e-8)
    np.testing.assert_allclose(b.table.error_ms, 0.0, atol=1e-8)


def test_bias_matches_a_regression_over_individual_runs(runner, tmp_path):
    """The issue's proof: M and I from `simulate bias` = a fit over `simulate run` at the same currents."""
    common = ["--height", "0.5", "--period", "5", "--roller", "4", "--parachutes", "1"]
    currents = [-0.5, 0.0, 0.5]
    r = runner.invoke(simulate, ["bias", *common, "--currents", "-0.5:0.5:0.5", "--json"])
    assert r.exit_code == 0, r.output
    b = json.loads(r.output)
    assert [p["current_ms"] for p in b["per_current"]] == currents
    drift = []
    for u in currents:
        rr = runner.invoke(simulate, ["run", *common, "--current", str(u), "-o", str(tmp_path / f"{u}.parquet"),
                                      "--json"])
        assert rr.exit_code == 0, rr.output
        d = json.loads(rr.output)
        drift.append(d["drifter_velocity_ms"])
        per = next(p for p in b["per_current"] if p["current_ms"] == u)
        np.testing.assert_allclose(per["error_ms"], d["error_ms"], atol=1e-12)
    M, inter = np.polyfit(currents, drift, 1)
    assert abs(b["M"] - M) < 0.01 and abs(b["I"] - inter) < 0.01
    np.testing.assert_allclose([b["M"], b["I"]], [M, inter], atol=1e-10)  # in fact the same numbers
    # a short-period wave with a roller: a biased drifter, not the identity
    assert b["I"] > 0.005
    assert b["M_ci95"][0] <= b["M"] <= b["M_ci95"][1]
    assert "stability: 0 blew up" in b["stability"]


def test_bias_text_output(runner):
    r = runner.invoke(simulate, ["bias", "--height", "0", "--period", "5", "--depth", "1", "--parachutes", "0",
                                 "--currents", "0,0.5"])
    assert r.exit_code == 0, r.output
    assert "drifter = M x Eulerian + I:  M = 1.0000" in r.output
    assert r.output.strip().splitlines()[-1].startswith("stability: 0 blew up")


@pytest.mark.parametrize("args, msg", [
    (["--currents", "x"], "currents must be"),
    (["--currents", "1:-1:0.5"], "stop >= start"),
    (["--currents", "0.3"], "at least two"),
    (["--release-phases", "a"], "comma-separated list"),
    (["--release-phases", "inf"], "finite"),
    (["--height", "-1"], "must be >= 0"),
    (["--period", "0"], "must be a positive number"),
    (["--depth", "-2"], "must be a positive number"),
    (["--breaking-ratio", "0"], "must be a positive number"),
    (["--roller", "-4"], "must be >= 0"),
    (["--parachutes", "4"], "not in the range"),
    (["--dt", "0"], "must be a positive number"),
    (["--workers", "0"], "not in the range"),
])
def test_bias_bad_options_exit_2(runner, args, msg):
    base = {"--height": "1", "--period": "10"}
    for k, v in zip(args[::2], args[1::2]):
        base[k] = v
    argv = ["bias"] + [x for kv in base.items() for x in kv]
    r = runner.invoke(simulate, argv)
    assert r.exit_code == 2, r.output
    assert msg in r.output
    assert "Traceback" not in r.output
    assert sum(line.startswith("Error:") for line in r.output.splitlines()) == 1


def test_assembly_deeper_than_the_water_is_warned(runner):
    r = runner.invoke(simulate, ["bias", "--height", "0", "--period", "5", "--depth", "0.8", "--parachutes", "2",
                                 "--currents", "0,0.5", "--json"])
    assert r.exit_code == 0, r.output
    import json as _json

    d = _json.loads(r.output.strip().splitlines()[-1])
    assert d["assembly_depth_m"] > 0.8 and "deeper than the water" in d["warnings"][0]
