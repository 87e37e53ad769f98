"""The sensitivity study: overrides, the seven findings as tests, the CLI (tiny sweeps only)."""

from __future__ import annotations

import itertools

import numpy as np
import pandas as pd
import pytest
from click.testing import CliRunner

from driftproc.cli.simulate import simulate
from driftproc.sim.bodies import assembly_depth
from driftproc.sim.sensitivity import (
    COMBINATIONS,
    FINDINGS,
    VARIANTS,
    apply_overrides,
    changed_findings,
    rule_of_thumb_parachutes,
    run_study,
    score_findings,
)
from driftproc.sim.sweep import SimConfig, SweepSpec, sweep_table


def test_overrides_reach_the_config():
    c = apply_overrides(SimConfig(), {"flow.roller_area_divisor": 2.0, "assembly.tether_m": 0.05,
                                      "elements.n_points": 20, "elements.drag_scale": 2.0})
    assert c.flow.roller_area_divisor == 2.0 and c.assembly.tether_m == 0.05
    assert c.assembly.receiver.n_points == 20 and c.assembly.parachute.n_points == 20
    assert c.assembly.weight.n_points == SimConfig().assembly.weight.n_points
    assert c.assembly.parachute.drag_par_open_m2 == 2 * SimConfig().assembly.parachute.drag_par_open_m2
    assert SimConfig().flow.roller_area_divisor == 4.0  # the default is untouched
    for bad in ({"flow.nope": 1}, {"x": 1}, {"elements.n_points": 0}, {"elements.drag_scale": -1.0}):
        with pytest.raises(ValueError):
            apply_overrides(SimConfig(), bad)
    # every listed variant applies cleanly
    for v in itertools.chain(VARIANTS.values(), COMBINATIONS.values()):
        apply_overrides(SimConfig(), v.overrides)


def test_rule_of_thumb_is_the_papers():
    # "one parachute for 0.75 m or less and two for 1.0 m" (section 3.3)
    cfg = SimConfig()
    assert rule_of_thumb_parachutes(cfg, 0.5) == 1
    assert rule_of_thumb_parachutes(cfg, 0.75) == 1
    assert rule_of_thumb_parachutes(cfg, 1.0) == 2
    assert rule_of_thumb_parachutes(cfg, 2.0) == 3
    assert rule_of_thumb_parachutes(cfg, 1.0, available=[0]) is None
    long = apply_overrides(cfg, {"assembly.tether_m": 0.25})
    assert assembly_depth(long.assembly, 1) > assembly_depth(cfg.assembly, 1)


def _synthetic(error):
    """A Table-1 shaped result frame with error_ms = error(H, T, c, n, U)."""
    spec = SweepSpec(roller_c=(2.0, 6.0), currents_ms=(-1.0, -0.5, 0.0, 0.5, 1.0))
    p = sweep_table(spec)
    e = [error(r.height_m, r.period_s, r.roller_c, r.n_parachutes, r.current_ms) for r in p.itertuples()]
    return p.assign(error_ms=e, blew_up=False, captured=False)


def _paper_like(H, T, c, n, U):
    """An error surface built to satisfy every finding as written."""
    if n == 0:
        return 0.2 * H * H + 0.02
    e = 0.02 * H - 0.02 * (n - 1) - 0.03 * U       # F1 grows with H, F2 falls with n, F3 negative slope
    if T < 10 and U < 0:
        e -= 0.04 * c * (-U)                        # F4/F5 undertow in short waves, more with c
    if H >= 2:
        e = (0.1 if c <= 2 else 0.6) + 0.02 * (3 - n)
    return e


def test_findings_pass_on_a_surface_built_to_satisfy_them():
    s = score_findings(_synthetic(_paper_like))
    assert list(s.finding) == [f.key for f in FINDINGS]
    assert s.passed.all(), s.to_string()


@pytest.mark.parametrize("key, broken", [
    ("F1", lambda H, T, c, n, U: -0.1 if n == 0 else _paper_like(H, T, c, n, U)),
    ("F2", lambda H, T, c, n, U: _paper_like(H, T, c, n, U) + (0.06 * n if n and H < 2 else 0)),
    ("F3", lambda H, T, c, n, U: _paper_like(H, T, c, n, U) + (0.06 * U if n else 0)),
    ("F4", lambda H, T, c, n, U: _paper_like(H, T, c, n, U) + (0.3 if T < 10 and U < 0 and n else 0)),
    ("F5", lambda H, T, c, n, U: _paper_like(H, T, c, n, U) + (0.2 if T >= 10 and n and H < 2 else 0)),
    ("F6", lambda H, T, c, n, U: _paper_like(H, T, c, n, U) - (0.1 * (n - 1) if n and H < 2 else 0)),
    ("F7", lambda H, T, c, n, U: 1.0 if H >= 2 and n else _paper_like(H, T, c, n, U)),
])
def test_each_finding_fails_when_its_property_is_broken(key, broken):
    s = score_findings(_synthetic(broken)).set_index("finding")
    assert not s.loc[key, "passed"], s.loc[key, "detail"]


def test_blown_up_runs_are_left_out():
    df = _synthetic(_paper_like)
    df.loc[df.index[:3], "error_ms"] = np.nan
    df.loc[df.index[:3], "blew_up"] = True
    assert score_findings(df).passed.all()


def test_changed_findings():
    sc = pd.DataFrame({"variant": ["default", "default", "a", "a"], "choice": ["default", "default", "x", "x"],
                       "finding": ["F1", "F2", "F1", "F2"], "passed": [True, False, True, True]})
    ch = changed_findings(sc)
    assert ch[["finding", "variant", "passed"]].values.tolist() == [["F2", "a", True]]


def test_run_study_tiny():
    spec = SweepSpec(heights_m=(0.5,), periods_s=(5.0,), roller_c=(2.0,), parachutes=(0, 1), currents_ms=(0.0, 0.5))
    res, sc = run_study([VARIANTS["divisor=8"], VARIANTS["undertow=off"]], spec, workers=1)
    assert set(res.variant) == {"divisor=8", "undertow=off"} and len(res) == 8
    assert len(sc) == 2 * len(FINDINGS)
    # the undertow carries offshore what the waves carry onshore: without it every drifter is further onshore
    a = res[res.variant == "divisor=8"].set_index(["n_parachutes", "current_ms"]).error_ms
    b = res[res.variant == "undertow=off"].set_index(["n_parachutes", "current_ms"]).error_ms
    assert (b > a).all()


@pytest.fixture
def runner():
    return CliRunner()


def test_cli_bad_variant_exit_2(runner, tmp_path):
    r = runner.invoke(simulate, ["sensitivity", "-o", str(tmp_path), "--variant", "nope"])
    assert r.exit_code == 2 and "unknown variant" in r.output and "Traceback" not in r.output
    r = runner.invoke(simulate, ["sensitivity", "-o", str(tmp_path), "--workers", "0"])
    assert r.exit_code == 2 and "not in the range" in r.output


def test_a_variant_without_a_wave_for_some_cases_is_scored_without_them():
    # the square-root celerity has no cnoidal solution for H = 2 m, T = 5 s against a 1 m/s current
    spec = SweepSpec(heights_m=(2.0,), periods_s=(5.0,), roller_c=(2.0,), parachutes=(3,), currents_ms=(-1.0,))
    res, sc = run_study([VARIANTS["celerity=sqrt"]], spec, workers=1)
    assert len(res) == 1 and res.no_wave.iloc[0] and np.isnan(res.error_ms.iloc[0])
    assert len(sc) == len(FINDINGS)


def test_cli_tiny_study_writes_table_and_figure(runner, tmp_path):
    sw = tmp_path / "tiny.toml"
    sw.write_text("[sweep]\nheights_m = [0.5]\nperiods_s = [5.0]\nroller_c = [2.0, 6.0]\nparachutes = [0, 1]\n"
                  "currents_ms = [-1.0, 0.0]\n")
    out = tmp_path / "study"
    r = runner.invoke(simulate, ["sensitivity", "-o", str(out), "--sweep", str(sw), "--variant", "undertow=off",
                                 "--workers", "1"])
    assert r.exit_code == 0, r.output
    assert "2 variants, 16 simulations" in r.output
    assert "undertow=off" in r.output and "/7)" in r.output
    sc = pd.read_csv(out / "findings.csv")
    assert set(sc.variant) == {"default", "undertow=off"} and len(sc) == 2 * len(FINDINGS)
    md = (out / "findings.md").read_text()
    assert md.startswith("| variant | choice | F1 |") and "Which choice decides which finding" in md
    assert (out / "sensitivity.png").stat().st_size > 1000
    assert len(pd.read_parquet(out / "sensitivity.parquet")) == 16
    r = runner.invoke(simulate, ["sensitivity", "-o", str(out), "--sweep", str(sw), "--variant", "undertow=off"])
    assert r.exit_code == 1 and "--overwrite" in r.output
    r = runner.invoke(simulate, ["sensitivity", "-o", str(out), "--sweep", str(sw), "--full"])
    assert r.exit_code == 2 and "not both" in r.output


def test_progress_bar_only_on_a_terminal_and_not_with_q(monkeypatch, tmp_path):
    from driftproc.cli.main import cli

    sw = tmp_path / "one.toml"
    sw.write_text("[sweep]\nheights_m = [0.25]\nperiods_s = [5.0]\nroller_c = [2.0]\nparachutes = [0]\n"
                  "currents_ms = [0.0]\n")
    import driftproc.cli.simulate as cs

    monkeypatch.setattr(cs, "_stderr_is_terminal", lambda: True)
    seen = []

    real = cs._progress_bar

    def spy(progress, total, desc):
        bar = real(progress, total, desc)
        seen.append(bar is not None)
        if bar is not None:
            bar.close()
        return None

    monkeypatch.setattr(cs, "_progress_bar", spy)
    r = CliRunner().invoke(cli, ["simulate", "sweep", str(sw), "-o", str(tmp_path / "a")])
    assert r.exit_code == 0, r.output
    r = CliRunner().invoke(cli, ["-q", "simulate", "sweep", str(sw), "-o", str(tmp_path / "b")])
    assert r.exit_code == 0, r.output
    assert seen == [True, False]
