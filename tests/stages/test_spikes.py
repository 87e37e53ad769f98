"""Position spikes: analytic tracks with known spikes, and tracks that must not be touched."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from driftproc.stages.spikes import SpikeParams, running_median_time, spike_mask


def _drift(n=600, seed=0, u=0.25, noise=1.0):
    rng = np.random.default_rng(seed)
    t = np.arange(float(n))
    return t, u * t + rng.normal(0, noise, n), 0.1 * t + rng.normal(0, noise, n)


def test_single_fixes_and_runs_tens_of_metres_to_kilometres():
    t, e, n = _drift()
    truth = np.zeros(t.size, bool)
    for i0, length, off in ((50, 1, 20.0), (150, 3, 1500.0), (300, 5, 60.0), (450, 2, 25.0)):
        e[i0:i0 + length] += off
        truth[i0:i0 + length] = True
    sp, ev = spike_mask(t, e, n)
    np.testing.assert_array_equal(sp, truth)
    assert [x["kind"] for x in ev] == ["spike"] * 4
    assert abs(ev[1]["offset_m"] - 1500) < 5


def test_reacquisition_after_a_dropout_is_caught():
    """A 12 s dropout, then 4 fixes 80 m off (the receiver's first solution), then the truth."""
    t, e, n = _drift()
    keep = np.ones(t.size, bool)
    keep[200:212] = False
    e[212:216] += 80.0
    sp, _ = spike_mask(t[keep], e[keep], n[keep])
    assert np.flatnonzero(sp).tolist() == list(range(200, 204))


def test_jump_and_stay_flags_the_shorter_side():
    """After a dropout the track resumes 200 m off for 40 s, then jumps back and stays."""
    t, e, n = _drift(900)
    keep = np.ones(t.size, bool)
    keep[300:310] = False
    e[310:350] += 200.0  # 40 fixes: too long for the running median, caught as a jump
    sp, ev = spike_mask(t[keep], e[keep], n[keep])
    flagged = t[keep][sp]
    assert flagged.min() == 310 and flagged.max() == 349 and sp.sum() == 40
    assert any(x["kind"] == "jump" and x["flagged"] for x in ev)


def test_surfing_dropouts_and_wave_motion_are_not_spikes():
    t, e, n = _drift(900, seed=3)
    e = e + 0.9 * np.sin(2 * np.pi * t / 9.0)  # orbital motion
    e[400:412] += 4.5 * np.arange(12)  # a 12 s bore at 4.5 m/s ...
    e[412:] += 4.5 * 12  # ... and the drifter stays where it left it
    keep = np.ones(t.size, bool)
    keep[600:640] = False  # a 40 s dropout
    sp, ev = spike_mask(t[keep], e[keep], n[keep])
    assert not sp.any() and ev == []


def test_running_median_does_not_reach_across_a_dropout():
    """Across a dropout the window holds the straight line over it, not fixes far beyond."""
    t = np.r_[np.arange(100.0), np.arange(160.0, 260.0)]
    x = 0.5 * t
    np.testing.assert_allclose(running_median_time(t, x, 31.0), x, atol=1e-9)


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 10_000), u=st.floats(-1.0, 1.0), n=st.integers(40, 400))
def test_property_a_noisy_drift_has_no_spike(seed, u, n):
    t, e, nn = _drift(n, seed=seed, u=u, noise=1.5)
    sp, _ = spike_mask(t, e, nn, SpikeParams())
    assert not sp.any()


def test_the_local_median_near_candidates_equals_the_full_one():
    """The fast path (grid only around the tested fixes) gives the same medians as the full grid."""
    from driftproc.stages.spikes import _median_near

    rng = np.random.default_rng(7)
    t = np.cumsum(rng.choice([1.0, 1.0, 1.0, 3.0, 12.0], 3000))
    x = np.cumsum(rng.normal(0, 1, t.size))
    y = np.cumsum(rng.normal(0, 1, t.size))
    idx = np.unique(np.r_[0, 1, 5, rng.choice(t.size, 200), t.size - 2, t.size - 1])
    mx, my = _median_near(t, (x, y), 31.0, idx)
    np.testing.assert_array_equal(mx, running_median_time(t, x, 31.0, at=idx))
    np.testing.assert_array_equal(my, running_median_time(t, y, 31.0, at=idx))
