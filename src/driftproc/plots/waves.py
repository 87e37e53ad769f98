"""Figure of the wave spectra of ``driftproc waves``.

matplotlib is imported inside the function with the ``Agg`` backend, so importing
this module costs nothing and needs no display.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

__all__ = ["plot_wave_spectra"]


def plot_wave_spectra(spectra: list, path: str | os.PathLike, *, dpi: int = 100, max_lines: int = 40) -> Path:
    """Elevation spectra of every burst (log scale) and the directional moments a2, b2.

    Parameters
    ----------
    spectra : list of dict
        ``WavesResult.spectra`` (:func:`driftproc.analysis.waves.waves_from_track`).
    path : path
        PNG to write (atomically).
    max_lines : int
        At most this many bursts are drawn (evenly subsampled); the median
        spectrum is drawn in black.

    Returns
    -------
    Path
    """
    from driftproc.plots._mpl import pyplot, write_figure

    plt = pyplot()
    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(7, 7), sharex=True, height_ratios=[2, 1])
    step = max(1, int(np.ceil(len(spectra) / max_lines)))
    for s in spectra[::step]:
        f = np.asarray(s["frequency_hz"])
        e = np.asarray(s["energy_m2_hz"], dtype=float)
        ax1.plot(f, np.where(e > 0, e, np.nan), lw=0.7, alpha=0.6)
        ax2.plot(f, s["a2_f"], lw=0.5, alpha=0.4, color="C0")
        ax2.plot(f, s["b2_f"], lw=0.5, alpha=0.4, color="C1")
    if spectra:
        same = len({len(s["frequency_hz"]) for s in spectra}) == 1
        if same:
            f = np.asarray(spectra[0]["frequency_hz"])
            med = np.median(np.array([s["energy_m2_hz"] for s in spectra], dtype=float), axis=0)
            ax1.plot(f, np.where(med > 0, med, np.nan), color="k", lw=1.5,
                     label=f"median of {len(spectra)} bursts")
            band = np.asarray(spectra[0]["in_band"], bool)
            if band.any():
                for a in (ax1, ax2):
                    a.axvspan(f[band][0], f[band][-1], color="0.9", zorder=0)
            ax1.legend(loc="upper right", fontsize=8)
    ax1.set_yscale("log")
    ax1.set_ylabel("elevation spectrum E (m$^2$/Hz)")
    ax1.set_title("Wave spectra from drifter velocities (grey: band of the statistics)")
    ax2.set_ylabel("a2 (blue), b2 (orange)")
    ax2.set_ylim(-1.05, 1.05)
    ax2.set_xlabel("frequency (Hz)")
    fig.tight_layout()
    return write_figure(fig, path, dpi=dpi)
