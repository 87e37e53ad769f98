"""``write_stage_columns`` (numpy columns, no pandas) writes the file ``write_stage`` (a DataFrame) writes.

The CLI's ``ingest`` writes its stage file straight from the ingest core's numpy columns;
library users and the pipeline write ``IngestResult.track``.  The property, on real logs of
every kind the ingest core handles (sample_data, gpsd, pynmeagps, microSWIFT, a folder of
several drifters, a local frame): the Arrow schema (types, the ``pandas`` and ``driftproc``
metadata), the table read back, and the DataFrames that :func:`read_stage` and
``pd.read_parquet`` give are identical.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow.parquet as pq
import pytest

from driftproc.io.base import Codes, columns_to_frame
from driftproc.io.stagefile import StageMeta, arrow_table_from_columns, read_stage, write_stage, write_stage_columns
from driftproc.stages.ingest import ingest

REPO = Path(__file__).resolve().parents[2]
SAMPLE = REPO / "sample_data"
EXTERNAL = REPO.parent / "shared" / "external"

CASES = [
    ([SAMPLE / "stationary" / "stationary.nmea"], None),
    ([SAMPLE / "fieldday" / "D01.nmea"], {"deployments": str(SAMPLE / "fieldday" / "deployments.csv")}),
    ([SAMPLE / "deployments" / "citybeach"], None),
    ([SAMPLE / "deployments" / "citybeach_b"],
     {"frame": {"origin_lat": -31.94, "origin_lon": 115.75, "shore_normal_deg": 270.0}}),
    ([EXTERNAL / "gpsd" / "bu353s4.log"], {"window": "none"}),
    ([EXTERNAL / "gpsd" / "ublox-zed-f9p-rtk.log"], {"window": "none"}),
    ([EXTERNAL / "microSWIFT" / "006_GPS_12Nov2020_11:12:00UTC_burst_12.dat"], None),
    ([EXTERNAL / "pynmeagps" / "pygpsdata-nmea2.log"], {"window": "none", "min_sats": 6}),
    # the pandas readers, converted at the boundary: CSV, GPX (string extras: through pandas), UBX
    ([EXTERNAL / "adsb-research-grid" / "east_gnss.csv"], {"window": "none"}),
    ([EXTERNAL / "gpxpy" / "cerknicko-jezero.gpx"], {"window": "none"}),
    ([EXTERNAL / "pyubx2" / "2023-4-17_82912_serial-COM3.ubx"], {"window": "none"}),
]


def _both(tmp_path: Path, paths, cfg):
    paths = [p for p in paths if p.exists()]
    if not paths:
        pytest.skip("input not found")
    res = ingest(paths, config=cfg)
    a, b = tmp_path / "frame.parquet", tmp_path / "columns.parquet"
    write_stage(columns_to_frame(res.columns), a, meta=StageMeta.from_json(res.meta.to_json()))
    write_stage_columns(res.columns, b, meta=StageMeta.from_json(res.meta.to_json()))
    return a, b


@pytest.mark.parametrize("paths,cfg", CASES, ids=[c[0][0].name for c in CASES])
def test_same_file_both_ways(tmp_path, paths, cfg):
    a, b = _both(tmp_path, paths, cfg)
    sa, sb = pq.read_schema(a), pq.read_schema(b)
    assert sa.equals(sb, check_metadata=True)
    assert json.loads(sa.metadata[b"pandas"]) == json.loads(sb.metadata[b"pandas"])
    assert sa.metadata == sb.metadata
    ta, tb = pq.read_table(a), pq.read_table(b)
    assert ta.equals(tb)
    assert [c.null_count for c in ta.columns] == [c.null_count for c in tb.columns]
    (da, ma), (db, mb) = read_stage(a), read_stage(b)
    pd.testing.assert_frame_equal(da, db, check_exact=True)
    assert ma.to_json() == mb.to_json()
    pd.testing.assert_frame_equal(pd.read_parquet(a), pd.read_parquet(b), check_exact=True)
    # and read back it is the ingest table itself
    res_track = columns_to_frame(read_stage_columns_as_written(b))
    pd.testing.assert_frame_equal(da, res_track, check_exact=True)


def read_stage_columns_as_written(path: Path) -> dict:
    """The file's table as columns (times as datetime64[ns], strings as Codes) for the comparison above."""
    t = pq.read_table(path)
    out = {}
    for name in t.column_names:
        col = t.column(name).combine_chunks()
        if hasattr(col, "dictionary"):
            out[name] = Codes(col.indices.to_numpy().astype(np.int32), col.dictionary.to_pylist())
        elif str(col.type).startswith("timestamp"):
            out[name] = col.cast("int64").fill_null(np.iinfo(np.int64).min).to_numpy().view("datetime64[ns]")
        elif str(col.type) in ("float", "double"):
            out[name] = col.fill_null(np.nan).to_numpy()
        else:
            out[name] = col.to_numpy(zero_copy_only=False)
    return out


def test_not_plain_columns_go_through_pandas(tmp_path):
    cols = {"time": np.array([0, 1], "datetime64[ns]"), "note": pd.Series(["a", None])}
    assert arrow_table_from_columns(cols) is None
    meta = StageMeta(stage="ingest")
    write_stage_columns(cols, tmp_path / "x.parquet", meta=meta)
    df, _ = read_stage(tmp_path / "x.parquet")
    assert df["note"].tolist()[0] == "a" and pd.isna(df["note"].tolist()[1])


def test_pandas_version_without_pandas():
    from driftproc.io.stagefile import _pandas_version

    assert _pandas_version() == pd.__version__
