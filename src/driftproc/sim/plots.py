"""Figures of the simulator: the Fig. 7 grid and the Fig. 6 snapshots / animation.

matplotlib is imported inside the functions (with the non-interactive Agg
backend when none is set), so importing this module is cheap.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from driftproc.plots._mpl import write_figure

__all__ = ["plot_fig7", "plot_sensitivity", "plot_snapshots", "animate_runs", "RunView"]

_PARACHUTE_STYLE = {0: ("0.6", "--"), 1: ("tab:blue", "-"), 2: ("tab:orange", "-"), 3: ("tab:green", "-")}


def _plt():
    import matplotlib

    if matplotlib.get_backend().lower() not in ("agg", "pdf", "svg", "ps", "cairo"):
        try:
            matplotlib.use("Agg")
        except Exception:  # pragma: no cover - backend already fixed by the caller
            pass
    import matplotlib.pyplot as plt

    return plt


def plot_fig7(results: pd.DataFrame, *, path=None, dpi: int = 80, show_receiver_alone: bool = True):
    """Fig. 7: drifter error against mean current, one panel per (H; T, c).

    Rows are wave heights, columns wave period x roller size, one line per
    number of parachutes (0 = receiver alone, dashed grey).  Positive errors
    mean the drifter moves onshore faster than the current.

    Parameters
    ----------
    results : DataFrame
        :func:`driftproc.sim.sweep.run_sweep` output (``height_m, period_s,
        roller_c, n_parachutes, current_ms, error_ms``); several release phases
        are averaged.
    path : path-like, optional
        Where to save the PNG.
    dpi : int
    show_receiver_alone : bool

    Returns
    -------
    matplotlib.figure.Figure
    """
    plt = _plt()
    need = {"height_m", "period_s", "roller_c", "n_parachutes", "current_ms", "error_ms"}
    missing = need - set(results.columns)
    if missing:
        raise ValueError(f"results lack column(s) {sorted(missing)}")
    g = (
        results.groupby(["height_m", "period_s", "roller_c", "n_parachutes", "current_ms"], as_index=False)["error_ms"]
        .mean()
    )
    Hs = sorted(g.height_m.unique())
    cols = sorted({(T, c) for T, c in zip(g.period_s, g.roller_c)})
    fig, axes = plt.subplots(len(Hs), len(cols), figsize=(2.1 * len(cols) + 1, 1.8 * len(Hs) + 0.8),
                             sharex=True, squeeze=False)
    for i, H in enumerate(Hs):
        for j, (T, c) in enumerate(cols):
            ax = axes[i, j]
            sub = g[(g.height_m == H) & (g.period_s == T) & (g.roller_c == c)]
            for n, d in sub.groupby("n_parachutes"):
                if n == 0 and not show_receiver_alone:
                    continue
                color, ls = _PARACHUTE_STYLE.get(int(n), ("k", "-"))
                d = d.sort_values("current_ms")
                ax.plot(d.current_ms, d.error_ms, ls, color=color, marker=".", ms=3, lw=1.2,
                        label=f"{int(n)} parachute{'s' if n != 1 else ''}" if n else "receiver alone")
            ax.axhline(0, color="k", lw=0.5)
            ax.grid(True, lw=0.3)
            ax.tick_params(labelsize=7)
            if i == 0:
                ax.set_title(f"T = {T:g} s, c = {c:g}", fontsize=8)
            if j == 0:
                ax.set_ylabel(f"H = {H:g} m\nerror (m/s)", fontsize=8)
            if i == len(Hs) - 1:
                ax.set_xlabel("mean current U (m/s)", fontsize=8)
    handles, labels = [], []
    for ax in axes.ravel():
        for hnd, lab in zip(*ax.get_legend_handles_labels()):
            if lab not in labels:
                handles.append(hnd)
                labels.append(lab)
    fig.suptitle("drifter velocity minus depth- and wave-averaged current (positive onshore)", fontsize=9, y=0.995)
    fig.legend(handles, labels, loc="upper center", bbox_to_anchor=(0.5, 0.975), ncol=max(1, len(labels)),
               fontsize=8, frameon=False)
    fig.tight_layout(rect=(0, 0, 1, 0.94))
    if path is not None:  # atomically: an interrupted sweep leaves no partial figure
        write_figure(fig, path, close=False, dpi=dpi)
    return fig


def plot_sensitivity(results: pd.DataFrame, scores: pd.DataFrame, *, max_variants: int = 9, dpi: int = 80):
    """The sensitivity study: the default beside the variants that change a finding.

    Six panels, each the quantity one or two findings are about: (a) F1 the
    lone receiver's mean error against H; (b) F2/F6 the mean error against
    the number of parachutes at H = 1 m; (c) F3 error against U at H = 1 m,
    T = 10 s; (d, e) F4/F5 error against U in short waves with the largest
    roller; (f) F7 the mean |error| at H = 2 m against the roller size.  The
    default is the thick black line; the legend (outside the axes) gives each
    variant's score.

    Parameters
    ----------
    results : DataFrame
        :func:`driftproc.sim.sensitivity.run_study` results (``variant`` column).
    scores : DataFrame
        Its scores.
    max_variants : int
        Most variants drawn besides the default (those changing most findings first).

    Returns
    -------
    matplotlib.figure.Figure
    """
    from driftproc.sim.sensitivity import changed_findings

    plt = _plt()
    ch = changed_findings(scores)
    order = ch.groupby("variant").size().sort_values(ascending=False, kind="stable")
    shown = ["default"] + [v for v in order.index if v != "default"][:max_variants]
    score = scores.groupby("variant").passed.sum()
    ok = results[np.isfinite(results.error_ms)]
    cs = sorted(ok.roller_c.unique())
    c_small, c_large = cs[0], cs[-1]
    fig, axes = plt.subplots(2, 3, figsize=(14.0, 6.4))
    ax = axes.ravel()
    cmap = plt.get_cmap("tab10")
    for k, v in enumerate(shown):
        d = ok[ok.variant == v]
        kw = dict(color="k", lw=2.4, zorder=5) if v == "default" else dict(color=cmap(k % 10), lw=1.2)
        lab = f"{v} ({int(score.get(v, 0))}/7)"
        a = d[d.n_parachutes == 0].groupby("height_m").error_ms.mean()
        ax[0].plot(a.index, a.values, marker="o", ms=3, label=lab, **kw)
        b = d[(d.height_m == 1.0) & (d.n_parachutes >= 1)].groupby("n_parachutes").error_ms.mean()
        ax[1].plot(b.index, b.values, marker="o", ms=3, **kw)
        for i, (H, T, c, n) in zip((2, 3, 4), ((1.0, 10.0, c_small, 2), (1.0, 5.0, c_large, 2),
                                                (0.5, 5.0, c_large, 1))):
            e = d[(d.height_m == H) & (d.period_s == T) & (d.roller_c == c) & (d.n_parachutes == n)]
            e = e.groupby("current_ms").error_ms.mean()
            ax[i].plot(e.index, e.values, marker=".", ms=4, **kw)
        f = d[(d.height_m == 2.0) & (d.n_parachutes >= 1)].assign(abs_e=lambda x: x.error_ms.abs())
        f = f.groupby("roller_c").abs_e.mean()
        ax[5].plot(f.index, f.values, marker="o", ms=3, **kw)
    titles = ["(a) F1: receiver alone, mean error", "(b) F2, F6: H = 1 m, mean error",
              f"(c) F3: H = 1 m, T = 10 s, c = {c_small:g}, 2 parachutes",
              f"(d) F4, F5: H = 1 m, T = 5 s, c = {c_large:g}, 2 parachutes",
              f"(e) F4, F5: H = 0.5 m, T = 5 s, c = {c_large:g}, 1 parachute",
              "(f) F7: H = 2 m, parachutes, mean |error|"]
    xlabels = ["wave height H (m)", "parachutes", "mean current U (m/s)", "mean current U (m/s)",
               "mean current U (m/s)", "roller size c"]
    for a, t, xl in zip(ax, titles, xlabels):
        a.set_title(t, fontsize=8.5)
        a.set_xlabel(xl, fontsize=8)
        a.axhline(0, color="0.4", lw=0.5)
        a.grid(True, lw=0.3)
        a.tick_params(labelsize=7)
    ax[1].set_xticks([1, 2, 3])
    for a in (ax[0], ax[3]):
        a.set_ylabel("drifter minus U (m/s)", fontsize=8)
    fig.legend(*ax[0].get_legend_handles_labels(), loc="center left", bbox_to_anchor=(0.765, 0.5), fontsize=8,
               frameon=False, title="variant (findings passed)", title_fontsize=8)
    fig.suptitle("Sensitivity of the Fig. 7 findings to the open modelling choices (thick black: default)",
                 fontsize=10)
    fig.tight_layout(rect=(0, 0, 0.765, 0.96))
    return fig


class RunView:
    """What is needed to draw one simulation: flow, element geometry, trajectories.

    Parameters
    ----------
    label : str
    flow : driftproc.sim.flow.Flow
    packed : driftproc.sim.bodies.PackedAssembly
    traj : DataFrame
        From :func:`driftproc.sim.sweep.simulate_one`.
    """

    def __init__(self, label, flow, packed, traj):
        self.label = label
        self.flow = flow
        self.packed = packed
        self.traj = traj
        self.times = np.unique(traj.time_s.to_numpy())

    def state_at(self, t):
        """(slot, x, z, theta) rows nearest to time t."""
        k = int(np.argmin(np.abs(self.times - t)))
        tt = self.times[k]
        return self.traj[self.traj.time_s == tt], tt


def _draw(ax, view: RunView, t, *, half_window_m: float):
    from driftproc.sim.bodies import E_SBOT, E_STOP, P_D
    from driftproc.sim.flow import W_CE, W_L, evaluate

    rows, tt = view.state_at(t)
    xr = float(rows[rows.slot == 0].x_m.iloc[0])
    x = np.linspace(xr - half_window_m, xr + half_window_m, 400)
    f = view.flow
    d = evaluate(f, x, 0.0 * x, tt)
    h = f.depth_m
    ax.fill_between(x, -h, d["eta"], color="#cfe3f3", lw=0)
    ax.plot(x, d["eta"], color="tab:blue", lw=0.8)
    if f.roller is not None and f.wave is not None:
        L, CE = f.wp[W_L], f.wp[W_CE]
        frac = np.mod((x - CE * tt) / L, 1.0)
        eb = np.interp(frac * f.tab.shape[1], np.arange(f.tab.shape[1]), f.tab[3])
        m = eb > 0
        ax.fill_between(x, np.maximum(d["eta"] - eb, -h), d["eta"] + eb, where=m, color="0.55", alpha=0.5, lw=0)
    pa = view.packed
    for _, r in rows.iterrows():
        s = int(r.slot)
        a = np.array([np.cos(r.theta_rad), np.sin(r.theta_rad)])
        p0 = np.array([r.x_m, r.z_m]) + pa.ep[s, E_SBOT] * a
        p1 = np.array([r.x_m, r.z_m]) + pa.ep[s, E_STOP] * a
        width = max(1.0, 40 * float(pa.cp[s, :, P_D].max()))
        ax.plot([p0[0], p1[0]], [p0[1], p1[1]], color="k" if s == 0 else "tab:red", lw=width,
                solid_capstyle="butt")
    # tethers
    for s in range(pa.n_elements - 1):
        r0 = rows[rows.slot == s].iloc[0]
        r1 = rows[rows.slot == s + 1].iloc[0]
        a0 = np.array([np.cos(r0.theta_rad), np.sin(r0.theta_rad)])
        a1 = np.array([np.cos(r1.theta_rad), np.sin(r1.theta_rad)])
        p = np.array([r0.x_m, r0.z_m]) + pa.ep[s, E_SBOT] * a0
        q = np.array([r1.x_m, r1.z_m]) + pa.ep[s + 1, E_STOP] * a1
        ax.plot([p[0], q[0]], [p[1], q[1]], color="0.3", lw=0.6)
    ax.set_xlim(x[0], x[-1])
    top = (f.wave.crest_m if f.wave is not None else 0.1)
    if f.roller is not None:
        top += f.roller.thickness_m
    ax.set_ylim(-h, top + 0.1 * h)
    ax.set_aspect("auto")
    ax.tick_params(labelsize=7)
    ax.text(0.02, 0.92, f"{tt:.1f} s", transform=ax.transAxes, fontsize=7, va="top")
    return tt


def plot_snapshots(views: list[RunView], times, *, path=None, dpi: int = 80, half_window_m: float | None = None):
    """Fig. 6: the surface, the roller and each assembly at a series of times.

    One column per run (e.g. a receiver alone beside an assembly with two
    parachutes), one row per time.

    Returns
    -------
    matplotlib.figure.Figure
    """
    plt = _plt()
    times = list(times)
    fig, axes = plt.subplots(len(times), len(views), figsize=(4.2 * len(views), 1.3 * len(times) + 0.6),
                             squeeze=False)
    for j, v in enumerate(views):
        hw = half_window_m or (v.flow.wave.wavelength_m / 2 if v.flow.wave is not None else 5.0)
        for i, t in enumerate(times):
            _draw(axes[i, j], v, t, half_window_m=hw)
        axes[0, j].set_title(v.label, fontsize=8)
    fig.tight_layout()
    if path is not None:  # atomically: an interrupted sweep leaves no partial figure
        write_figure(fig, path, close=False, dpi=dpi)
    return fig


def animate_runs(views: list[RunView], path, *, fps: int = 10, duration_s: float | None = None,
                 dpi: int = 60, half_window_m: float | None = None):
    """Animated GIF of the runs side by side (Fig. 6 in motion); writes ``path``."""
    plt = _plt()
    from matplotlib.animation import FuncAnimation, PillowWriter

    t_end = min(v.times[-1] for v in views)
    if duration_s is not None:
        t_end = min(t_end, duration_s)
    frames = np.arange(0.0, t_end, 1.0 / fps)
    fig, axes = plt.subplots(1, len(views), figsize=(4.2 * len(views), 2.4), squeeze=False)

    def update(t):
        for j, v in enumerate(views):
            ax = axes[0, j]
            ax.clear()
            hw = half_window_m or (v.flow.wave.wavelength_m / 2 if v.flow.wave is not None else 5.0)
            _draw(ax, v, t, half_window_m=hw)
            ax.set_title(v.label, fontsize=8)
        return []

    anim = FuncAnimation(fig, update, frames=frames, blit=False)
    anim.save(path, writer=PillowWriter(fps=fps), dpi=dpi)
    plt.close(fig)
