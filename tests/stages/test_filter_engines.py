"""The filter kernels run as plain Python (small inputs) and compiled (large) agree bit for bit."""

from __future__ import annotations

import numpy as np
import pytest

import driftproc.stages.filter as F


@pytest.mark.parametrize("ncols", [1, 3, 4, 6])  # four columns at a time (_pass4) and the rest
@pytest.mark.parametrize("detrend", [True, False])
def test_plain_python_and_compiled_filter_agree(detrend, ncols):
    rng = np.random.default_rng(3)
    x = rng.standard_normal((700, ncols)).cumsum(axis=0) * 0.7 + 380000.0
    starts = np.array([0, 40, 41, 300], np.int64)  # a 1-sample segment, a long one, a short one
    stops = np.array([39, 41, 290, 700], np.int64)
    key = (0.05, 1.0, 5)
    args = (x, starts, stops, F._sos(*key), F._zi(*key), 43, detrend)
    plain = F._filtfilt_segments(*args)
    compiled = F._K.compiled()["_filtfilt_segments"](*args)
    assert plain.tobytes() == compiled.tobytes()
    # the columns are filtered together, each exactly as on its own
    for j in range(ncols):
        alone = F._K.compiled()["_filtfilt_segments"](np.ascontiguousarray(x[:, j : j + 1]), *args[1:])
        assert alone[:, 0].tobytes() == compiled[:, j].tobytes()


def test_settling_is_the_same_by_both_engines(monkeypatch):
    """The settling length (an impulse response filtered forward and back) by either engine."""
    got = {}
    for name, limit in (("plain", 10**9), ("compiled", 0)):
        monkeypatch.setattr(F, "PYTHON_MAX_SAMPLES", limit)
        F._settling.cache_clear()
        got[name] = [F.settling_samples(cutoff_hz=c, fs_hz=1.0, order=o) for c, o in ((0.05, 5), (0.1, 3))]
    F._settling.cache_clear()
    assert got["plain"] == got["compiled"]
    assert got["plain"][0] == 43  # the value in settling_samples' docstring
