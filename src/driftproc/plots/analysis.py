"""Figures of ``driftproc grid``, ``dispersion`` and ``exits``.

matplotlib is imported inside the functions with the ``Agg`` backend; every
figure is written atomically as a PNG.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from driftproc.plots._mpl import pyplot, write_figure

__all__ = ["plot_grid", "plot_dispersion", "plot_relative", "plot_exits"]


def _save(fig, path, dpi=110):
    return write_figure(fig, path, dpi=dpi)


def plot_grid(res, path: str | os.PathLike, *, tracks=None, max_track_points: int = 20000) -> Path:
    """Mean-flow arrows coloured by speed over the tracks; masked bins with data hatched.

    Parameters
    ----------
    res : GridResult
    path : path
        PNG to write.
    tracks : tuple of ndarray, optional
        ``(X, Y)`` sample positions in the grid's frame, drawn thinly underneath.
    """
    plt = pyplot()
    b = res.summary["bin_m"]
    wx = float(np.ptp(res.x)) + b
    wy = float(np.ptp(res.y)) + b
    ratio = wy / wx
    equal = 0.25 <= ratio <= 4.0  # a long, thin deployment is drawn stretched (arrows keep their angles)
    fig, ax = plt.subplots(figsize=(8.0, 6.5) if equal else ((5.5, 9.0) if ratio > 1 else (11.0, 5.0)))
    if tracks is not None:
        X, Y = tracks
        step = max(1, int(np.ceil(X.size / max_track_points)))
        ax.plot(X[::step], Y[::step], ",", color="0.7", zorder=1)
    XX, YY = np.meshgrid(res.x, res.y)
    hatch = res.mask & (res.n_visits > 0)
    if hatch.any():
        # one contourf artist: each bin becomes a 2 x 2 block of points just inside its edges, so the
        # hatched regions are the bins' squares
        eps = 1e-3 * b
        xs = np.column_stack([res.x - b / 2 + eps, res.x + b / 2 - eps]).ravel()
        ys = np.column_stack([res.y - b / 2 + eps, res.y + b / 2 - eps]).ravel()
        hm = np.repeat(np.repeat(hatch, 2, axis=0), 2, axis=1).astype(float)
        with plt.rc_context({"hatch.color": "0.65", "hatch.linewidth": 0.5}):
            ax.contourf(xs, ys, hm, levels=[0.5, 1.5], colors="none", hatches=["////"], zorder=2)
    good = ~res.mask
    spd = np.hypot(res.u_mean, res.v_mean)
    if good.any():
        vmax = max(float(np.nanmax(spd[good])), 1e-6)
        # the fastest mean flow spans 1.5 bins: arrows readable at the scale of the whole deployment
        scale = 1.0 / (1.5 * b / vmax)
        q = ax.quiver(XX[good], YY[good], res.u_mean[good], res.v_mean[good], spd[good], cmap="viridis",
                      angles="xy" if equal else "uv", scale_units="xy" if equal else None,
                      scale=scale if equal else None, pivot="middle",
                      units="dots", width=2.5, headwidth=3.5, headlength=4.0, headaxislength=3.5, zorder=3)
        ref = float(f"{vmax / 2:.1g}")  # a round reference speed
        ax.quiverkey(q, 0.06, 0.97, ref, f"{ref:g} m/s", labelpos="E", coordinates="axes",
                     fontproperties={"size": 8})
        fig.colorbar(q, ax=ax, label="mean speed (m/s)")
    cx, cy = res.coords
    lab = {"easting": "easting (m)", "northing": "northing (m)", "x": "x, cross-shore, onshore + (m)",
           "y": "y, longshore (m)"}
    ax.set_xlabel(lab[cx])
    ax.set_ylabel(lab[cy])
    if equal:
        ax.set_aspect("equal")
    ax.set_title(f"Eulerian mean velocity, {b:g} m bins ({int(good.sum())} with >= "
                 f"{res.parameters.get('min_visits')} visits; hatched: fewer)", fontsize=9)
    return _save(fig, path)


def plot_dispersion(d: dict, path: str | os.PathLike) -> Path:
    """Absolute dispersion D^2, K(tau) and the velocity autocorrelation per component."""
    plt = pyplot()
    fig, axs = plt.subplots(1, 3, figsize=(13, 4))
    for comp, e in d["absolute"].items():
        lag = np.asarray(e.get("lag_s", []), dtype=float)
        if lag.size == 0:
            continue
        (ln,) = axs[0].loglog(lag[1:], np.asarray(e["D2_m2"], float)[1:], label=comp)
        if "D2_raw_m2" in e:
            axs[0].loglog(lag[1:], np.asarray(e["D2_raw_m2"], float)[1:], ":", color=ln.get_color(),
                          label=f"{comp}, uncorrected")
        axs[1].semilogx(lag[1:], np.asarray(e["K_of_lag"], float)[1:], color=ln.get_color(), label=comp)
        if np.isfinite(e.get("K") or np.nan):
            axs[1].axhspan(*e["K_ci"], color=ln.get_color(), alpha=0.15)
            axs[1].axhline(e["K"], color=ln.get_color(), ls="--")
        axs[2].plot(e["autocorr_lag_s"], e["autocorr"], color=ln.get_color(),
                    label=f"{comp}: T_L = {e['T_L']:.0f} s" if e.get("T_L") is not None and np.isfinite(e["T_L"])
                    else comp)
    axs[0].set_xlabel("lag (s)")
    axs[0].set_ylabel("D^2 (m^2)")
    axs[1].set_xlabel("lag (s)")
    axs[1].set_ylabel("K = 1/2 dD^2/dtau (m^2/s)")
    axs[2].set_xlabel("lag (s)")
    axs[2].set_ylabel("Lagrangian autocorrelation")
    axs[2].axhline(0, color="k", lw=0.5)
    for a in axs:
        a.legend(fontsize=7)
        a.minorticks_off()  # log-axis minor ticks cost most of the drawing time
    fig.suptitle("Absolute dispersion about the ensemble mean (band: bootstrap interval of K)", fontsize=10)
    fig.subplots_adjust(left=0.06, right=0.99, bottom=0.13, top=0.9, wspace=0.28)
    return _save(fig, path)


def plot_relative(d: dict, path: str | os.PathLike) -> Path:
    """Pair dispersion by initial-separation class, and the FSLE."""
    plt = pyplot()
    fig, axs = plt.subplots(1, 2, figsize=(11, 4.2))
    rel = d["relative"]
    for lab, e in rel["classes"].items():
        lag = np.asarray(e.get("lag_s", []), dtype=float)
        if lag.size < 2:
            continue
        axs[0].loglog(lag[1:], np.asarray(e["D2_m2"], float)[1:], label=f"r0 {lab.replace('_', ' ')} "
                      f"({e['n_pairs']} pairs)")
    f = rel["fsle"]
    dl, lam = np.asarray(f["delta_m"], float), np.asarray(f["lambda_per_s"], float)
    axs[1].loglog(dl, lam, "o-", label="all pairs")
    if "noise_dominated" in f:
        nd = np.asarray(f["noise_dominated"], bool)
        axs[1].loglog(dl[nd], lam[nd], "x", color="r", ms=9, label="GPS noise dominated")
    axs[0].set_xlabel("lag (s)")
    axs[0].set_ylabel("<|r|^2> (m^2)")
    axs[1].set_xlabel("separation delta (m)")
    axs[1].set_ylabel("FSLE lambda (1/s)")
    for a in axs:
        a.legend(fontsize=7)
        a.minorticks_off()
    fig.suptitle("Relative (pair) dispersion", fontsize=10)
    fig.subplots_adjust(left=0.08, right=0.98, bottom=0.13, top=0.9, wspace=0.25)
    return _save(fig, path)


def plot_exits(d: dict, path: str | os.PathLike, *, tracks=None, edge=None, max_track_points: int = 40000) -> Path:
    """Retention curve with its band, and the tracks with the surfzone edge."""
    plt = pyplot()
    fig, axs = plt.subplots(1, 2, figsize=(12, 4.5))
    r = d["retention"]
    t = np.asarray(r["time_s"], float) / 3600.0
    if t.size:
        axs[0].step(t, r["retained"], where="post", label="Kaplan-Meier")
        axs[0].fill_between(t, r["low"], r["high"], step="post", alpha=0.25, label=f"{d['confidence']:.0%} band")
        lam = d.get("exit_rate_per_h")
        if lam is not None and np.isfinite(lam):
            tt = np.linspace(0, t.max(), 100)
            axs[0].plot(tt, np.exp(-lam * tt), "--", label=f"exp(-{lam:.3f} t), rate {100 * lam:.1f} %/h")
    axs[0].set_xlabel("time since entering the surfzone (h)")
    axs[0].set_ylabel("fraction retained")
    axs[0].set_ylim(0, 1.02)
    axs[0].legend(fontsize=8)
    if tracks is not None:
        X, Y = tracks
        step = max(1, int(np.ceil(X.size / max_track_points)))
        axs[1].plot(Y[::step], X[::step], ",", color="0.5")
    if edge is not None:
        axs[1].plot(edge[:, 1], edge[:, 0], "r-", label="surfzone edge")
    ev = d.get("events") or {}
    if ev.get("y_m") and edge is not None:
        ye = np.asarray(ev["y_m"], float)
        axs[1].plot(ye, np.interp(ye, edge[:, 1], edge[:, 0]), "kv", ms=5, label="exits")
    axs[1].set_xlabel("y, longshore (m)")
    axs[1].set_ylabel("x, cross-shore (m)")
    axs[1].legend(fontsize=8)
    fig.suptitle(f"Surfzone exits: {d['n_exits']} in {d['drifter_hours']:.1f} drifter-hours", fontsize=10)
    fig.subplots_adjust(left=0.07, right=0.98, bottom=0.12, top=0.9, wspace=0.22)
    return _save(fig, path)
