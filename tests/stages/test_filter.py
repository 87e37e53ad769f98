"""Tests of the Butterworth low-pass: analytic gain, scipy reference, segments, edges."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
from scipy import signal

from driftproc.errors import SchemaError
from driftproc.stages.filter import butter_lowpass, lowpass, settling_samples
from driftproc.stages.gaps import fill_gaps


@pytest.mark.parametrize("cutoff_hz, order", [(0.05, 5), (0.02, 5), (0.1, 3)])
def test_sine_at_cutoff_comes_out_at_half_amplitude(cutoff_hz, order):
    # |H|^2 = 1/2 at the -3 dB point of one pass; forward + backward squares it
    t = np.arange(6000.0)
    y = butter_lowpass(2.0 * np.sin(2 * np.pi * cutoff_hz * t + 0.3), cutoff_hz=cutoff_hz, fs_hz=1.0, order=order)
    mid = slice(1500, 4500)
    amp = np.sqrt(2.0 * np.mean(y[mid] ** 2))
    np.testing.assert_allclose(amp, 1.0, rtol=2e-3)
    # zero phase: the output is in phase with the input
    ref = np.sin(2 * np.pi * cutoff_hz * t + 0.3)[mid]
    np.testing.assert_allclose(np.corrcoef(y[mid], ref)[0, 1], 1.0, atol=1e-6)


@pytest.mark.parametrize("offset_m", [0.0, 6465000.0])
def test_interior_equals_scipy_sosfiltfilt_to_1e9_m(offset_m):
    rng = np.random.default_rng(3)
    x = np.cumsum(rng.normal(0, 0.3, 4000)) + rng.normal(0, 1.5, 4000)
    sos = signal.butter(5, 0.05, fs=1.0, output="sos")
    # the reference filters the track relative to its first sample: applied directly to
    # UTM-sized numbers (6.5e6 m) sosfiltfilt itself rounds at the 1e-9 m level
    ref = offset_m + signal.sosfiltfilt(sos, x)
    y = butter_lowpass(offset_m + x, cutoff_hz=0.05, fs_hz=1.0, order=5)
    interior = slice(400, -400)  # ~10 settling lengths from either end
    assert np.max(np.abs(y[interior] - ref[interior])) < 1e-9


def test_constant_velocity_passes_exactly_including_the_ends():
    t = np.arange(300.0)
    x = 12.0 + 0.7 * t
    np.testing.assert_allclose(butter_lowpass(x, cutoff_hz=0.05, fs_hz=1.0), x, rtol=0, atol=1e-9)


def test_cutoff_at_or_above_nyquist_is_refused():
    with pytest.raises(ValueError, match="Nyquist"):
        butter_lowpass(np.zeros(100), cutoff_hz=0.5, fs_hz=1.0)
    with pytest.raises(ValueError, match="NaN"):
        butter_lowpass(np.r_[np.zeros(50), np.nan], cutoff_hz=0.05, fs_hz=1.0)


def test_settling_length_is_where_the_impulse_response_tail_is_one_percent():
    L = settling_samples(cutoff_hz=0.05, fs_hz=1.0, order=5)
    x = np.zeros(2001)
    x[1000] = 1.0
    h = np.abs(signal.sosfiltfilt(signal.butter(5, 0.05, fs=1.0, output="sos"), x, padlen=0))
    lag = np.abs(np.arange(2001) - 1000)
    assert h[lag > L].sum() <= 0.01 * h.sum() < h[lag > L - 1].sum()
    assert L == 43


def _gridded(track, **kw):
    return fill_gaps(track(**kw), max_gap_s=10.0)[0]


def test_filters_each_segment_on_its_own_and_flags_edges(track):
    g = _gridded(track, n=900, noise_m=1.5, drop=range(400, 430))  # a 30 s gap: two segments
    before = g.copy(deep=True)
    out, rep = lowpass(g, cutoff_hz=0.05, order=5)
    pd.testing.assert_frame_equal(g, before)  # input untouched
    for s in (0, 1):
        seg = g[g["segment"] == s]
        exp = butter_lowpass(seg["easting"].to_numpy(), cutoff_hz=0.05, fs_hz=1.0)
        got = out.loc[out["segment"] == s, "easting"].to_numpy()
        np.testing.assert_allclose(got, exp, rtol=0, atol=1e-9)
        np.testing.assert_array_equal(out.loc[out["segment"] == s, "easting_raw"].to_numpy(), seg["easting"].to_numpy())
        edge = out.loc[out["segment"] == s, "edge"].to_numpy()
        assert edge[:43].all() and edge[-43:].all() and not edge[43:-43].any()
    assert rep["segments_filtered"] == 2


def test_short_segments_are_dropped_and_counted(track):
    g = _gridded(track, n=400, drop=list(range(200, 220)) + list(range(230, 260)))  # 10-sample segment
    out, rep = lowpass(g, cutoff_hz=0.05)
    rep = rep
    assert (rep["segments_dropped"], rep["samples_dropped"]) == (1, 10)
    assert sorted(out["segment"].unique()) == [0, 2]


@pytest.mark.parametrize("tol", [0.0, 1.0, -0.5])
def test_settle_tol_outside_0_1_is_refused_before_the_segments(track, tol):
    g = _gridded(track, n=400)
    with pytest.raises(ValueError, match="tol"):
        lowpass(g, settle_tol=tol)
    with pytest.raises(ValueError, match="tol"):  # also when every segment would be dropped
        lowpass(g, settle_tol=tol, min_length_s=1e6)


def test_nan_inside_a_segment_and_missing_segment_column(track):
    g = _gridded(track, n=200)
    with pytest.raises(SchemaError, match="segment"):
        lowpass(g.drop(columns=["segment"]))
    g.loc[50, "northing"] = np.nan
    with pytest.raises(SchemaError, match="NaN"):
        lowpass(g)


def test_cutoff_above_nyquist_of_a_segment(track):
    g = _gridded(track, n=200)
    with pytest.raises(ValueError, match="Nyquist"):
        lowpass(g, cutoff_hz=0.6)


@pytest.mark.parametrize("order", [1, 2, 3, 5, 8])
@pytest.mark.parametrize("cutoff_hz", [0.001, 0.05, 0.3, 0.49])
def test_design_is_scipys_butterworth(order, cutoff_hz):
    from driftproc.stages.filter import _zi, butter_sos

    ours = butter_sos(cutoff_hz=cutoff_hz, fs_hz=1.0, order=order)
    ref = signal.butter(order, cutoff_hz, fs=1.0, output="sos")
    w = np.linspace(0, 0.5, 257)
    _, h1 = signal.sosfreqz(ours, worN=w, fs=1.0)
    _, h2 = signal.sosfreqz(ref, worN=w, fs=1.0)
    np.testing.assert_allclose(h1, h2, rtol=0, atol=1e-10)  # both round at ~1e-12 at 0.001 Hz, order 8
    np.testing.assert_allclose(_zi(cutoff_hz, 1.0, order), signal.sosfilt_zi(ours), rtol=1e-9, atol=1e-10)


@pytest.mark.parametrize("padlen", [0, 5, 43, None])
def test_kernel_is_sosfiltfilt_of_the_detrended_segment_bit_for_bit(padlen):
    rng = np.random.default_rng(7)
    x = np.cumsum(rng.normal(size=(3, 700)), axis=1)
    sos = signal.butter(5, 0.05, fs=1.0, output="sos")
    line = x[:, :1] + (x[:, -1:] - x[:, :1]) * np.linspace(0, 1, 700)
    pl = 43 if padlen is None else padlen
    ref = signal.sosfiltfilt(sos, x - line, axis=1, padtype="even", padlen=pl) + line
    got = butter_lowpass(x, cutoff_hz=0.05, fs_hz=1.0, padlen=padlen, axis=1)
    np.testing.assert_allclose(got, ref, rtol=0, atol=1e-10)
    np.testing.assert_allclose(butter_lowpass(x.T, cutoff_hz=0.05, fs_hz=1.0, padlen=padlen, axis=0), got.T,
                               rtol=0, atol=0)


def test_drifters_at_different_rates_are_filtered_at_their_own_rate(track):
    import pandas as pd

    a = track(n=600, drifter="A", dt_s=1.0, noise_m=1.0)
    b = track(n=3000, drifter="B", dt_s=0.2, noise_m=1.0, seed=5)
    g = fill_gaps(pd.concat([a, b], ignore_index=True))[0]
    out, rep = lowpass(g, cutoff_hz=0.05)
    for d, fs in (("A", 1.0), ("B", 5.0)):
        m = (g["drifter"] == d).to_numpy()
        exp = butter_lowpass(g.loc[m, "easting"].to_numpy(), cutoff_hz=0.05, fs_hz=fs)
        np.testing.assert_allclose(out.loc[m, "easting"].to_numpy(), exp, rtol=0, atol=1e-9)
    assert set(rep["settling_time_s"]) == {"1.0", "0.2"}


def test_jittered_time_stamps_on_the_grid_are_accepted_and_off_grid_refused():
    """Receivers whose time stamps jitter (real 4 Hz u-blox logs: .148/.352 s) are on the gaps
    grid as long as each fix is within half an interval of its slot; a missing slot is refused."""
    from driftproc.errors import SchemaError
    from driftproc.stages.filter import _segment_fs

    rng = np.random.default_rng(3)
    t = np.arange(400) * 0.25 + rng.uniform(-0.1, 0.1, 400)
    t_ns = np.round((t - t[0]) * 1e9).astype(np.int64)
    np.testing.assert_allclose(_segment_fs(t_ns, "filter input", "D1"), 4.0, rtol=1e-3)
    with pytest.raises(SchemaError, match="regular"):
        _segment_fs(np.delete(t_ns, 200), "filter input", "D1")


def test_sampling_rates_of_all_segments_equal_the_check_of_each():
    """_sampling_rates (one computation per constant step) gives what _segment_fs gives each segment."""
    from driftproc.stages.filter import _sampling_rates, _segment_fs

    rng = np.random.default_rng(21)
    parts, t = [], 1.7e18
    for step_ns in (1_000_000_000, 250_000_000, 200_000_000, 100_000_000, 2_000_000_000, 333_333_333):
        for n in (1, 2, 3, 17, 250):
            parts.append(t + np.arange(n, dtype=np.int64) * step_ns)
            t = parts[-1][-1] + 10**11
    jitter = t + np.rint((np.arange(300) * 0.25 + rng.uniform(-0.06, 0.06, 300)) * 1e9).astype(np.int64)
    parts.append(jitter)  # 4 Hz time stamps jittered about their slots: accepted by the fit
    t_ns = np.concatenate(parts).astype(np.int64)
    stops = np.cumsum([p.size for p in parts])
    starts = stops - [p.size for p in parts]
    fs = _sampling_rates(t_ns, starts, stops, 0.05, 5, lambda a: f"row {a}")
    for q, (a, b) in enumerate(zip(starts, stops)):
        want = _segment_fs(t_ns[a:b], "filter input", "x") if b - a >= 2 else np.nan
        assert np.float64(fs[q]).tobytes() == np.float64(want).tobytes()
    # the first segment in order that fails raises, as checking each segment in turn does
    bad = t_ns.copy()
    bad[stops[-2] + 3 : stops[-1]] += 10**9  # off the grid
    with pytest.raises(SchemaError, match="row"):
        _sampling_rates(bad, starts, stops, 0.05, 5, lambda a: f"row {a}")
    with pytest.raises(ValueError, match="Nyquist"):  # 0.5 Hz sampling: at most 0.25 Hz
        _sampling_rates(bad, starts, stops, 0.3, 5, lambda a: f"row {a}")
