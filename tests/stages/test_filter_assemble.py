"""The stage tables built without copies (stages/_assemble.py) equal the pandas idiom they replace."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from driftproc.stages._assemble import assemble, empty_columns


def _table(n: int) -> pd.DataFrame:
    rng = np.random.default_rng(n)
    return pd.DataFrame({
        "drifter": pd.array(rng.choice(["D1", "D2"], n), dtype="str"),
        "time": pd.date_range("2026-01-01", periods=n, freq="s", tz="UTC"),
        "easting": rng.standard_normal(n),
        "hdop": rng.random(n).astype(np.float32),
        "fix": rng.integers(0, 5, n).astype(np.int8),
        "rejected": rng.random(n) < 0.1,
        "kind": pd.Categorical(rng.choice(["a", "b"], n)),
    })


@pytest.mark.parametrize("drop", [False, True])
def test_assemble_equals_copy_setitem_loc_and_reorder(drop):
    df = _table(50)
    new = {"easting": np.arange(50.0), "edge": np.arange(50) % 7 == 0, "easting_raw": df["easting"],
           "u": np.column_stack([np.ones(50), np.arange(50.0)])[:, 1]}  # a strided view
    keep = np.arange(50) % 9 > 1 if drop else None
    got = assemble(df, new, last=["easting_raw", "edge"], keep=keep)
    want = df.copy(deep=False)
    for c, v in new.items():
        want[c] = v
    if drop:
        want = want.loc[keep].reset_index(drop=True)
    want = want[[c for c in want.columns if c not in ("easting_raw", "edge")] + ["easting_raw", "edge"]]
    pd.testing.assert_frame_equal(got, want, check_exact=True)
    assert list(got.dtypes) == list(want.dtypes)


def test_assembled_table_and_its_input_stay_independent():
    """Copy-on-write as for a shallow copy: writes to either side never reach the other."""
    df = _table(20)
    before = df.copy()
    out = assemble(df, {"u": np.zeros(20)})
    out.loc[0, "easting"] = 99.0  # a column shared with the input, and a new one
    out.loc[1, "u"] = 5.0
    pd.testing.assert_frame_equal(df, before)
    df.loc[2, "easting"] = -1.0
    assert out.loc[2, "easting"] == before.loc[2, "easting"]
    dropped = assemble(df, {}, keep=np.arange(20) > 3)
    dropped.loc[0, "hdop"] = 7.0
    assert df.loc[4, "hdop"] != 7.0


def test_empty_columns_are_aligned_views_of_one_block():
    cols = empty_columns(1001, [np.float64, np.int8, np.float32, bool])
    base = cols[0].base
    assert all(c.base is base for c in cols)
    assert all(c.ctypes.data % 64 == 0 and c.flags.c_contiguous and c.flags.writeable for c in cols)
    for k, c in enumerate(cols):  # no two overlap
        c[...] = k % 2 if c.dtype == bool else k
    assert [c[[0, -1]].tolist() for c in cols] == [[0.0, 0.0], [1, 1], [2.0, 2.0], [True, True]]


# --- what the stages built on assemble owe their callers (found in review) ------------------------
def _gapped(make_track):
    from driftproc.stages.gaps import fill_gaps

    # two segments: 300 s, then 12 s after a long gap (too short for the filter: dropped)
    a = make_track(300)
    b = make_track(12, t0="2024-03-01T01:00:00Z")
    df = pd.concat([a, b], ignore_index=True)
    df["note"] = pd.Series(["x"] * len(df), dtype=object)  # an object column a user keeps
    out, _ = fill_gaps(df)
    return out


def test_stage_outputs_share_no_writable_memory_and_keep_dtypes(track):
    from driftproc.stages.filter import lowpass
    from driftproc.stages.surfing import reject_surfing
    from driftproc.stages.velocity import velocity

    g = _gapped(track)
    g.columns.name = "field"
    s, _ = reject_surfing(g)
    f, _ = lowpass(s)  # drops the short segment: rows copied, the object column included
    v, _ = velocity(f)
    for src, out in ((g, s), (s, f), (f, v)):
        assert out.columns.name == "field"
        assert out["note"].dtype == object and src["note"].dtype == object
        before = src["flag"].to_numpy().copy()
        out.loc[out.index[0], "flag"] = 99  # a write into the output leaves the input alone
        np.testing.assert_array_equal(src["flag"].to_numpy(), before)
    assert len(f) == 300 and set(f["note"]) == {"x"}


def test_duplicate_column_names_are_refused_with_their_name(track):
    from driftproc.errors import SchemaError
    from driftproc.stages.filter import lowpass
    from driftproc.stages.surfing import reject_surfing

    g = _gapped(track)
    dup = pd.concat([g, g[["note"]]], axis=1)
    for stage in (reject_surfing, lowpass):
        with pytest.raises(SchemaError, match="duplicate column names \\(note\\)"):
            stage(dup)


def test_empty_columns_of_object_dtype_are_arrays_of_their_own():
    a, o, b = empty_columns(4, [np.float64, object, np.int8])
    assert o.dtype == object and o.tolist() == [None] * 4 and o.base is None
    o[:] = ["p", "q", "r", "s"]
    assert a.base is b.base  # the others still share one block


def test_true_runs_and_kept_ranges_are_the_padded_diff_runs():
    from driftproc._runs import true_runs
    from driftproc.stages._assemble import kept_ranges

    rng = np.random.default_rng(1)
    for n in (0, 1, 2, 3, 10, 1000):
        for _ in range(50):
            m = rng.random(n) < rng.random()
            d = np.diff(np.r_[0, m.astype(np.int8), 0])
            a, b = true_runs(m)
            np.testing.assert_array_equal(a, np.flatnonzero(d == 1))
            np.testing.assert_array_equal(b, np.flatnonzero(d == -1))
            assert kept_ranges(m).shape == (a.size, 2)
