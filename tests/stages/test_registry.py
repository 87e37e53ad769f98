"""The one stage table: every place that lists stages reads it."""

from __future__ import annotations

import inspect

import numpy as np
import pandas as pd
import pytest

from driftproc import pipeline, schema
from driftproc.stages import chain, registry


def test_every_list_of_stages_is_the_table():
    names = [s.name for s in registry.STAGES]
    assert names == ["ingest", "gaps", "surfing", "filter", "velocity"]
    assert list(schema.STAGES) == names
    assert schema.STAGES["gaps"] == "driftproc gaps"
    assert chain.STAGE_ORDER == tuple(names[1:]) == registry.processing_stages()
    assert chain.STAGE_FILES == {s.name: s.file for s in registry.STAGES}
    assert pipeline.output_names(figure=False, keep_stages=True)[:5] == [s.file for s in registry.STAGES]


def test_each_stage_loads_and_requires_an_earlier_stage():
    names = registry.stage_names()
    for s in registry.STAGES:
        f = s.load()
        assert callable(f)
        if s.requires is not None:
            assert names.index(s.requires) < names.index(s.name)
            # what the chain fills from the payload are keywords of the function
            params = inspect.signature(f).parameters
            assert all(k in params for k in s.from_meta), s.name
    with pytest.raises(ValueError, match="unknown stage 'filtr'; stages: ingest, gaps"):
        registry.stage("filtr")


def test_stage_functions_return_their_report_and_the_chain_result_holds_them():
    t = pd.date_range("2026-01-01", periods=400, freq="1s", tz="UTC")
    df = pd.DataFrame({"drifter": "D1", "time": t, "easting": 0.25 * np.arange(400.0), "northing": 5.0})
    res = chain.process(df)
    assert isinstance(res, chain.ChainResult)
    assert list(res.frames) == list(chain.STAGE_ORDER)
    for name in chain.STAGE_ORDER:
        assert res[name] is res.frames[name]
        assert isinstance(res.reports[name], dict) and res.reports[name], name
        assert res.meta[name].extra[name] == res.reports[name]
        assert "report" not in res[name].attrs  # reports are returned, not carried in attrs
        assert registry.stage(name).format_report(res.reports[name]).startswith(name)
    np.testing.assert_allclose(res.velocity["u"].median(), 0.25, rtol=1e-9)
    assert res.last is res["velocity"]


def test_a_noise_report_of_driftproc_0_1_still_reads(tmp_path):
    import json

    p = tmp_path / "noise.json"
    p.write_text(json.dumps({"cutoff_hz": 0.05, "velocity_error_std_ms": {"easting": 0.05, "northing": 0.09}}))
    rep = chain.read_noise_report(p)
    assert rep["velocity_error_std_m_s"] == {"easting": 0.05, "northing": 0.09}
    assert "velocity_error_std_ms" not in rep
