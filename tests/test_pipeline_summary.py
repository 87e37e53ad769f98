"""The run summary's per-drifter figures from numpy columns equal those from the DataFrame.

``ingest_summary`` takes the ingest table either way (the run passes the columns); the helpers
``_rows_by_code`` and ``_distinct`` replace a sort by a check and a count.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from driftproc.io.base import NAT, Codes, columns_to_frame, raw_columns
from driftproc.pipeline import _distinct, _rows_by_code, ingest_summary
from driftproc.stages.ingest import ingest

SAMPLE = Path(__file__).resolve().parents[1] / "sample_data"


def _cols(codes, names, t, rejected):
    c = raw_columns(len(codes), time_ns=np.asarray(t, np.int64))
    c["drifter"] = Codes(np.asarray(codes, np.int32), list(names))
    c["rejected"] = np.asarray(rejected, bool)
    return c


@pytest.mark.parametrize("codes,names,t,rej", [
    ([0, 0, 1, 1, 1], ["A", "B"], [1, 2, 3, NAT, 5 * 10**9 + 7], [0, 1, 0, 0, 1]),
    ([1, 0, 1, 0], ["Z", "A"], [10**9, 2 * 10**9, 3 * 10**9, 4 * 10**9], [1, 1, 0, 0]),  # unsorted
    ([0, 1], ["D1", "D1b"], [NAT, NAT], [0, 0]),  # a drifter without any time
    ([0, 1, 0], [7, "7"], [1, 2, 3], [0, 0, 1]),  # names str() merges
    ([], [], [], []),
])
def test_columns_and_frame_give_the_same_summary(codes, names, t, rej):
    cols = _cols(codes, names, t, rej)
    want = ingest_summary(columns_to_frame(cols))
    got = ingest_summary(cols)
    assert got == want and list(got) == list(want)


def test_same_summary_on_sample_logs():
    res = ingest([SAMPLE / "deployments" / "citybeach", SAMPLE / "fieldday" / "D01.nmea"])
    want = ingest_summary(columns_to_frame(res.columns))
    assert ingest_summary(res.columns) == want and len(want) >= 2


def test_rows_by_code_sorted_and_not():
    got = _rows_by_code(np.array([0, 0, 1, 2, 2]), ["a", "b", "c"])
    assert {k: v.tolist() for k, v in got.items()} == {"a": [0, 1], "b": [2], "c": [3, 4]}
    got = _rows_by_code(np.array([2, 0, 2, 1, 0]), ["a", "b", "c"])
    assert {k: v.tolist() for k, v in got.items()} == {"a": [1, 4], "b": [3], "c": [0, 2]}


@pytest.mark.parametrize("a", [[], [3], [5, 5, 5], [0, 9, 9, 4], [10**12, 1, 10**12], [-4, 3, -4]])
def test_distinct_is_unique_size(a):
    a = np.asarray(a, np.int64)
    assert _distinct(a) == np.unique(a).size
