"""Fig. 10 of Johnson & Pattiaratchi (2004): drifter against depth-averaged ADCP velocity.

Cross-shore pairs are filled symbols, longshore pairs open symbols; the 1:1
line, and for each component the least-squares fit ``u_d = M u_a + I`` (solid)
and the zero-intercept fit ``u_d = Mfix u_a`` (dashed); optionally the
simulator's predicted cross-shore line for the day's waves.  The legend sits
outside the axes.  matplotlib is
imported inside the function with the non-interactive Agg backend.
"""

from __future__ import annotations

import os

import numpy as np
import pandas as pd

__all__ = ["plot_validation"]


def plot_validation(pairs: pd.DataFrame, stats: dict, path: str | os.PathLike, *, title: str | None = None,
                    dpi: int = 150, model: dict | None = None):
    """Write the Fig. 10 scatter plot to a PNG file.

    Parameters
    ----------
    pairs : DataFrame
        Pairs from :func:`driftproc.analysis.validation.validate` (columns
        ``cross_adcp``, ``cross_drifter``, ``long_adcp``, ``long_drifter``, m/s).
    stats : dict
        ``{"cross_shore": {...}, "longshore": {...}}`` with ``M``, ``I``,
        ``Mfix``, ``R2``, ``n_pairs``.
    path : path
        Output PNG.
    title : str, optional
        Figure title.
    dpi : int
        Resolution, dots per inch.
    model : dict, optional
        :func:`driftproc.analysis.validation.model_prediction`: the
        simulator's cross-shore line ``M u_a + I`` (red dash-dot) and the band
        its roller range spans (shaded), beside the measured fits.

    Returns
    -------
    pathlib.Path
        The file written.
    """
    import matplotlib

    matplotlib.use("Agg", force=False)

    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(8.6, 5.2), constrained_layout=True)
    styles = {
        "cross_shore": ("cross_adcp", "cross_drifter", "Cross-shore", "k", "k"),
        "longshore": ("long_adcp", "long_drifter", "Longshore", "none", "tab:blue"),
    }
    allv = []
    for cx, cy, label, face, edge in styles.values():
        x = pairs[cx].to_numpy(float)
        y = pairs[cy].to_numpy(float)
        allv.append(x)
        allv.append(y)
        ax.scatter(x, y, s=28, facecolors=face, edgecolors=edge, linewidths=1.0, label=f"{label} (n = {len(x)})",
                   zorder=3)
    v = np.concatenate(allv)
    lim = float(np.nanmax(np.abs(v))) * 1.1 if v.size and np.isfinite(v).any() else 1.0
    lim = max(lim, 0.05)
    xx = np.array([-lim, lim])
    ax.plot(xx, xx, color="0.5", lw=1.0, ls=":", label="1:1", zorder=1)
    for key, (_cx, _cy, label, _face, _edge) in styles.items():
        s = stats.get(key)
        if not s:
            continue
        color = "k" if key == "cross_shore" else "tab:blue"
        ax.plot(
            xx, s["M"] * xx + s["I"], color=color, lw=1.4,
            label=f"{label}: M = {s['M']:.2f}, I = {s['I']:.2f} m/s, R² = {s['R2']:.2f}", zorder=2,
        )
        ax.plot(xx, s["Mfix"] * xx, color=color, lw=1.0, ls="--", label=f"{label}: Mfix = {s['Mfix']:.2f}",
                zorder=2)
    if model is not None:
        by = model.get("by_roller") or [{"M": model["M"], "I": model["I"]}]
        lines = np.array([r["M"] * xx + r["I"] for r in by])
        ax.fill_between(xx, lines.min(axis=0), lines.max(axis=0), color="tab:red", alpha=0.15, lw=0, zorder=1,
                        label=f"model, roller c = {min(model['roller_c_range']):g}-{max(model['roller_c_range']):g}")
        ax.plot(xx, model["M"] * xx + model["I"], color="tab:red", lw=1.4, ls="-.", zorder=2,
                label=(f"model cross-shore (H = {model['wave_height_m']:g} m, T = {model['wave_period_s']:g} s, "
                       f"c = {model['roller_c']:g}):\nM = {model['M']:.2f}, I = {model['I']:.2f} m/s"))
    ax.set_xlim(-lim, lim)
    ax.set_ylim(-lim, lim)
    ax.set_aspect("equal")
    ax.axhline(0, color="0.85", lw=0.6, zorder=0)
    ax.axvline(0, color="0.85", lw=0.6, zorder=0)
    ax.set_xlabel("depth-averaged ADCP velocity (m s$^{-1}$)")
    ax.set_ylabel("drifter velocity (m s$^{-1}$)")
    if title:
        ax.set_title(title)
    # outside the axes, so no pair is hidden behind it
    ax.legend(loc="upper left", bbox_to_anchor=(1.02, 1.0), borderaxespad=0.0, fontsize=7, frameon=False)
    from driftproc.plots._mpl import write_figure

    return write_figure(fig, path, dpi=dpi)
