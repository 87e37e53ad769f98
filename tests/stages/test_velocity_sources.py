"""Doppler and fused velocity sources against the truth of a drifter in a random wave field.

Truth: driftproc.synth.random_waves, a directional JONSWAP sea (Hs 1 m, Tp 10 s, 6 m depth) plus
a steady current; the receiver logs positions with the paper's coloured GPS error (1.24 m / 1.98 m,
tau 90 s) and a Doppler velocity with 3 cm/s white noise.  The error of each source is
``u - u_true`` (u_true: the drifter's true surface velocity, current plus orbital motion); its
Welch spectrum is compared frequency by frequency.

The sea's spectrum runs to the Nyquist frequency (a real f^-5 tail does, and beyond): a truth
without energy in the last tenth below Nyquist would favour differenced positions there, because
the centred difference's gain sin(2 pi f dt) / (2 pi f dt) falls to zero at Nyquist, so positions
"estimate" zero, which is right only where nothing moves.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.signal import welch

from driftproc.stages.filter import lowpass as _lowpass
from driftproc.stages.gaps import fill_gaps as _fill_gaps
from driftproc.stages.velocity import velocity
from driftproc.synth.random_waves import RandomWaveConfig, simulate_wave_drifters


def _frame(result):
    """The table of a stage result: stages return (frame, report); older ones returned the frame."""
    return result[0] if isinstance(result, tuple) else result


def fill_gaps(*args, **kwargs):
    return _frame(_fill_gaps(*args, **kwargs))


def lowpass(*args, **kwargs):
    return _frame(_lowpass(*args, **kwargs))


@pytest.fixture(scope="module")
def drifter():
    tab, _ = simulate_wave_drifters(RandomWaveConfig(duration_s=4096.0, f_max_hz=0.5), n_drifters=1, seed=3)
    return fill_gaps(tab)


def _error_psd(df, source, cutoff_hz):
    out, rep = velocity(df, source=source, filter_cutoff_hz=cutoff_hz)
    assert rep["source"] == source
    spectra = []
    for c, truth in (("u", "u_true"), ("v", "v_true")):
        e = (out[c] - out[truth]).to_numpy()[1:-1]  # positions have no velocity at the two ends
        f, p = welch(e, fs=1.0, nperseg=512)
        spectra.append(p)
    return f[1:], np.sum(spectra, axis=0)[1:]


@pytest.mark.parametrize("cutoff_hz", [None, 0.05, 0.2])
def test_fused_at_least_as_accurate_as_positions_at_every_frequency(drifter, cutoff_hz):
    df = drifter if cutoff_hz is None else lowpass(drifter, cutoff_hz=cutoff_hz)
    f, pos = _error_psd(df, "positions", cutoff_hz)
    _, fus = _error_psd(df, "fused", cutoff_hz)
    # equal up to the scatter of two Welch estimates of the same (filtered-away) wave signal
    ratio = fus / pos
    assert np.all(ratio < 1.05), (f[ratio >= 1.05], ratio[ratio >= 1.05])
    if cutoff_hz is None:
        band = (f > 0.05) & (f < 0.4)
        assert np.max(ratio[band]) < 0.05  # clearly better: 20 x less error power above 0.05 Hz
        # and the Doppler's own noise level there: 2 axes x 2 sigma^2 / fs = 0.0036 m^2 s^-2 / Hz
        np.testing.assert_allclose(np.median(fus[band]), 4 * 0.03**2, rtol=0.3)


def test_fused_mean_is_the_positions_mean(drifter):
    # a Doppler biased by 5 cm/s east: fused takes the mean from the positions
    df = drifter.assign(vel_e=drifter["vel_e"] + 0.05)
    pos, _ = velocity(df)
    dop, _ = velocity(df, source="doppler")
    fus, rep = velocity(df, source="fused")
    np.testing.assert_allclose(np.nanmean(dop["u"] - dop["u_true"]), 0.05, atol=0.005)
    np.testing.assert_allclose(np.nanmean(fus["u"] - fus["u_true"]), np.nanmean(pos["u"] - pos["u_true"]),
                               atol=1e-3)
    assert rep["crossover_hz"] == 0.01
