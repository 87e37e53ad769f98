"""Sweep table, chunk independence, golden points and the paper's qualitative findings."""

from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from driftproc.errors import ConfigError
from driftproc.sim.bodies import AssemblySpec, assembly_depth
from driftproc.sim.sweep import (
    PARAM_COLUMNS,
    SimConfig,
    SweepSpec,
    load_sim_config,
    load_sweep,
    run_chunk,
    run_sweep,
    sweep_table,
)

REPO = Path(__file__).resolve().parents[2]


def _params(rows):
    return pd.DataFrame([(H, T, H / 0.6, c, n, U, 0.5) for H, T, c, n, U in rows], columns=PARAM_COLUMNS)


def test_table1_grid_and_skipping():
    df = sweep_table(SweepSpec())
    # 4 H x 2 T x 3 c x 9 U, minus assemblies deeper than the water:
    # H = 0.25 m (h = 0.42 m): receiver alone; H = 0.5 m (h = 0.83 m): up to one parachute
    assert len(df) == (1 + 2 + 4 + 4) * 2 * 3 * 9
    for H, allowed in [(0.25, {0}), (0.5, {0, 1}), (1.0, {0, 1, 2, 3}), (2.0, {0, 1, 2, 3})]:
        assert set(df.loc[df.height_m == H, "n_parachutes"]) == allowed
    spec = AssemblySpec()
    for n in range(4):
        for H in (0.25, 0.5, 1.0, 2.0):
            present = ((df.height_m == H) & (df.n_parachutes == n)).any()
            assert present == (assembly_depth(spec, n) <= H / 0.6)
    np.testing.assert_allclose(sorted(df.current_ms.unique()), np.linspace(-1, 1, 9))
    np.testing.assert_allclose(df.depth_m, df.height_m / 0.6)


def test_config_files_hold_the_builtin_defaults():
    spec, cfg = load_sweep(REPO / "configs" / "table1.toml")
    assert cfg == SimConfig()
    assert spec == SweepSpec(assembly="assembly.toml")
    assert load_sim_config(REPO / "configs" / "assembly.toml") == SimConfig()


def test_bad_config_key_is_named(tmp_path):
    p = tmp_path / "a.toml"
    p.write_text("[receiver]\nlenght_m = 0.3\n")
    with pytest.raises(ConfigError, match="lenght_m"):
        load_sim_config(p)
    p.write_text("[numerics]\ndt_s = -1\n")
    with pytest.raises(ConfigError, match="dt_s"):
        load_sim_config(p)


MIXED = [(0.5, 5.0, 4.0, 1, -0.5), (1.0, 10.0, 2.0, 2, 0.25), (0.25, 5.0, 6.0, 0, 1.0), (1.0, 5.0, 4.0, 3, -1.0),
         (0.5, 10.0, 2.0, 0, 0.0), (2.0, 5.0, 2.0, 3, 0.5), (1.0, 10.0, 6.0, 1, -0.25)]


def test_results_do_not_depend_on_chunking_or_scheduler():
    params = _params(MIXED)
    params.insert(0, "sim_id", np.arange(len(params)))
    ref = run_chunk(params)
    for chunk_size, workers in [(1, 1), (3, 2), (7, 2)]:
        pd.testing.assert_frame_equal(run_sweep(params, chunk_size=chunk_size, workers=workers), ref,
                                      check_exact=True)
    with ThreadPoolExecutor(2) as ex:
        pd.testing.assert_frame_equal(run_sweep(params, chunk_size=2, scheduler=ex), ref, check_exact=True)
    seen = []
    out = run_sweep(params, chunk_size=4, scheduler=lambda f, chunks: [f(c) for c in chunks],
                    progress=seen.append)
    pd.testing.assert_frame_equal(out, ref, check_exact=True)
    assert seen == [4, 3]
    # a chunk in reverse order gives the same rows
    rev = run_chunk(params.iloc[::-1]).sort_values("sim_id").reset_index(drop=True)
    pd.testing.assert_frame_equal(rev, ref, check_exact=True)


# Golden regression: error_ms (m/s) from this implementation (numpy 2.4, numba 0.68, x86-64), default
# config.  Same-platform reruns agree to rounding; 1e-6 m/s allows for other compilers.
GOLDEN = [
    ((0.5, 5.0, 4.0, 1, -0.5), 0.00817828085),
    ((1.0, 10.0, 4.0, 2, -0.5), 0.0363081251),
    ((1.0, 10.0, 4.0, 0, 0.0), 0.584398851),
    ((0.25, 10.0, 2.0, 0, 0.5), 0.0264316362),
    ((1.0, 5.0, 6.0, 3, 1.0), -0.00189196129),
    ((2.0, 5.0, 2.0, 3, -1.0), 0.28925494),
]


def test_golden_sweep_points():
    res = run_sweep(_params([g[0] for g in GOLDEN]), chunk_size=3, workers=2)
    np.testing.assert_allclose(res.error_ms, [g[1] for g in GOLDEN], atol=1e-6)
    assert not res.captured.any() and not res.blew_up.any()
    assert (res.n_encounters == 6).all()  # 2 spin-up + 3 averaged encounters, ended at the 6th
    np.testing.assert_allclose(res.error_ms, res.drift_ms - res.current_ms, rtol=0, atol=1e-15)


def test_receiver_alone_surfs_far_more_than_with_parachutes():
    # paper section 3.3 / Fig. 6: the roller drags a lone receiver shoreward; parachutes anchor it
    rows = [(1.0, 10.0, 4.0, n, 0.0) for n in (0, 2)] + [(0.5, 5.0, 4.0, n, 0.0) for n in (0, 1)]
    r = run_sweep(_params(rows), chunk_size=2, workers=2)
    e = r.error_ms.to_numpy()
    assert e[0] > 0.3 and e[0] > 4 * abs(e[1]), e
    assert e[2] > 0.1 and e[2] > 4 * abs(e[3]), e


def test_surfing_error_of_receiver_alone_grows_with_wave_height():
    r = run_sweep(_params([(H, 10.0, 4.0, 0, 0.0) for H in (0.25, 0.5, 1.0)]), chunk_size=1, workers=2)
    e = r.error_ms.to_numpy()
    assert 0 < e[0] < e[1] < e[2], e


def test_small_error_for_waves_up_to_1m_with_parachutes():
    # paper: "for waves of 1 m or less, quite a good correspondence ... if the right number of
    # parachutes are used"; rule of thumb: one parachute up to 0.75 m, two for 1 m
    rows, rule = [], []
    for H in (0.5, 1.0):
        for T in (5.0, 10.0):
            for n in (1, 2, 3):
                if assembly_depth(AssemblySpec(), n) > H / 0.6:
                    continue
                for U in (-1.0, 1.0):
                    rows.append((H, T, 4.0, n, U))
                    rule.append(n >= (1 if H <= 0.75 else 2))
    r = run_sweep(_params(rows), chunk_size=4, workers=2)
    rel = (r.error_ms.abs() / r.current_ms.abs()).to_numpy()
    rule = np.array(rule)
    assert rel.max() < 0.25, r[["height_m", "period_s", "n_parachutes", "current_ms", "error_ms"]]
    assert rel[rule].max() < 0.1, r[rule][["height_m", "period_s", "n_parachutes", "current_ms", "error_ms"]]


def test_current_effect_on_wave_shape_gives_negative_error_gradient():
    # paper error source 3: an onshore current lengthens the wave (absolute period), the drifter
    # spends longer in the troughs, so the error falls as U rises; strongest for the lone receiver
    # in long-period waves (measured: 0.68 m/s at U = -1, 0.51 m/s at U = +1 for 1 m, 10 s, c = 4)
    r = run_sweep(_params([(1.0, 10.0, 4.0, 0, U) for U in (-1.0, 0.0, 1.0)]), chunk_size=1, workers=2)
    e = r.error_ms.to_numpy()
    assert e[0] > e[1] > e[2], e
    assert e[0] - e[2] > 0.1, e
    # with the period intrinsic (no Doppler change of the wave) the gradient vanishes
    from driftproc.sim.sweep import FlowSpec

    cfg = SimConfig(flow=FlowSpec(period_frame="intrinsic"))
    ri = run_sweep(_params([(1.0, 10.0, 4.0, 0, U) for U in (-1.0, 1.0)]), cfg, chunk_size=1, workers=2)
    np.testing.assert_allclose(ri.error_ms.iloc[0], ri.error_ms.iloc[1], atol=1e-9)


def test_dask_client_as_scheduler():
    distributed = pytest.importorskip("dask.distributed")
    params = _params(MIXED[:4])
    ref = run_chunk(params)
    with distributed.Client(processes=False, n_workers=1, threads_per_worker=2, dashboard_address=None) as c:
        out = run_sweep(params, chunk_size=2, scheduler=c)
    pd.testing.assert_frame_equal(out, ref, check_exact=True)
