"""Velocity time series of a run: one panel per drifter with its two components and speed.

Each panel shows the cross-shore and longshore velocity (``u_cross``,
``u_long``, in the local frame when the table has one; else ``u`` and ``v``
along the UTM grid) and the speed, against UTC time.  Surfing events are
shaded red, the filter's edge zones (settling time at each segment end,
``edge`` true) grey, and deployment windows, when given, are drawn as green
dashed lines with the time outside them hatched.  Segments are never joined
across a gap.

matplotlib is imported inside the functions (with the Agg backend), so
importing this module costs nothing.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

__all__ = ["plot_timeseries", "runs", "save_timeseries_figure"]


def runs(mask: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Start and stop indices (stop exclusive) of the runs of true values in ``mask``.

    >>> runs(np.array([0, 1, 1, 0, 1], bool))
    (array([1, 4]), array([3, 5]))
    """
    m = np.asarray(mask, dtype=np.int8)
    d = np.diff(np.r_[0, m, 0])
    return np.flatnonzero(d == 1), np.flatnonzero(d == -1)


def _components(df: pd.DataFrame, local: bool):
    cols = set(df.columns)
    if local and {"u_cross", "u_long"} <= cols and np.isfinite(df["u_cross"].to_numpy(float)).any():
        return ("u_cross", "cross-shore (onshore +)"), ("u_long", "longshore")
    return ("u", "u (grid east)"), ("v", "v (grid north)")


def plot_timeseries(
    df: pd.DataFrame,
    *,
    local: bool = True,
    windows=None,
    title: str | None = None,
    max_points: int = 20_000,
):
    """Draw u, v and speed against time, one panel per drifter.

    Parameters
    ----------
    df : DataFrame
        Velocity-stage table: ``drifter``, ``time``, ``segment``, ``u``,
        ``v``, ``speed`` (m/s), optionally ``u_cross``/``u_long``,
        ``surfing``, ``edge``.
    local : bool, default True
        Plot the cross-shore and longshore components when the table has
        them, else ``u`` and ``v``.
    windows : iterable of (drifter, start, end), optional
        Deployment windows (times as anything :class:`pandas.Timestamp`
        reads, UTC when naive): dashed lines at both ends, the time outside
        them hatched.  A drifter may have several windows.
    title : str, optional
        Figure title.
    max_points : int, default 20000
        Longer drifter records are drawn with every k-th sample (a panel is
        about 1000 pixels wide).

    Returns
    -------
    matplotlib.figure.Figure

    """
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.dates as mdates
    import matplotlib.pyplot as plt
    from matplotlib.patches import Patch

    names = list(pd.unique(df["drifter"].astype(str)))
    if not names:
        raise ValueError("no drifters to plot")
    (c1, l1), (c2, l2) = _components(df, local)
    win: dict[str, list] = {}
    for w in windows or ():
        try:
            d, a, b = w
        except (TypeError, ValueError):
            raise ValueError(f"a deployment window is (drifter, start, end), got {w!r}") from None
        ta, tb = pd.Timestamp(a), pd.Timestamp(b)
        ta = ta.tz_localize("UTC") if ta.tzinfo is None else ta.tz_convert("UTC")
        tb = tb.tz_localize("UTC") if tb.tzinfo is None else tb.tz_convert("UTC")
        win.setdefault(str(d), []).append((ta, tb))
    n = len(names)
    fig, axes = plt.subplots(n, 1, figsize=(10, 0.6 + 2.1 * n), dpi=110, sharex=True, squeeze=False,
                             layout="constrained")
    axes = axes[:, 0]
    drifter = df["drifter"].astype(str).to_numpy()
    lo = np.inf
    hi = -np.inf
    for ax, name in zip(axes, names):
        d = df[drifter == name]
        if len(d) > max_points:
            d = d.iloc[:: int(np.ceil(len(d) / max_points))]
        t = pd.DatetimeIndex(d["time"]).tz_convert("UTC").tz_localize(None)
        seg = d["segment"].to_numpy() if "segment" in d.columns else np.zeros(len(d), int)
        brk = np.r_[False, seg[1:] != seg[:-1]]  # NaN at segment changes: never join across a gap

        gap = brk | (seg < 0)

        def line(col, d=d, gap=gap):
            y = d[col].to_numpy(dtype=float).copy() if col in d.columns else np.full(len(d), np.nan)
            y[gap] = np.nan
            return y

        ax.axhline(0.0, color="0.6", lw=0.6, zorder=1)
        ax.plot(t, line("speed"), color="0.15", lw=1.1, label="speed", zorder=3)
        ax.plot(t, line(c1), color="tab:blue", lw=0.9, label=l1, zorder=2)
        ax.plot(t, line(c2), color="tab:orange", lw=0.9, label=l2, zorder=2)
        for col, colour, alpha in (("edge", "0.5", 0.18), ("surfing", "tab:red", 0.28)):
            if col in d.columns:
                a, b = runs(d[col].to_numpy(dtype=bool))
                for i, j in zip(a, b):  # a few events per drifter
                    ax.axvspan(t[i], t[j - 1], color=colour, alpha=alpha, lw=0, zorder=0)
        if len(t):
            lo, hi = min(lo, t[0].value), max(hi, t[-1].value)
        for ta, tb in win.get(name, ()):
            for x in (ta, tb):
                ax.axvline(x.tz_localize(None), color="tab:green", ls="--", lw=1.0, zorder=4)
        ax.set_ylabel(f"{name}\n(m s$^{{-1}}$)", fontsize=9)
        ax.grid(True, lw=0.3, alpha=0.5)
    t0, t1 = pd.Timestamp(lo), pd.Timestamp(hi)
    for ax, name in zip(axes, names):
        ax.set_xlim(t0, t1)
        if name in win:  # hatch the time outside this drifter's windows
            spans = sorted((ta.tz_localize(None), tb.tz_localize(None)) for ta, tb in win[name])
            edges = [t0] + [x for ab in spans for x in ab] + [t1]
            for a, b in zip(edges[::2], edges[1::2]):
                if b > a:
                    ax.axvspan(a, b, facecolor="none", edgecolor="tab:green", hatch="///", alpha=0.25, lw=0,
                               zorder=0)
    axes[-1].xaxis.set_major_formatter(mdates.ConciseDateFormatter(axes[-1].xaxis.get_major_locator()))
    axes[-1].set_xlabel("time (UTC)")
    handles = axes[0].get_legend_handles_labels()[0]
    handles += [Patch(color="tab:red", alpha=0.28, lw=0, label="surfing event"),
                Patch(color="0.5", alpha=0.18, lw=0, label="filter edge zone")]
    if win:
        from matplotlib.lines import Line2D

        handles += [Line2D([], [], color="tab:green", ls="--", label="deployment window"),
                    Patch(facecolor="none", edgecolor="tab:green", hatch="///", alpha=0.5,
                          label="outside window")]
    fig.legend(handles=handles, loc="outside lower center", ncol=len(handles), fontsize=8, frameon=False)
    if title:
        fig.suptitle(title)
    return fig


def save_timeseries_figure(df: pd.DataFrame, path, **kwargs):
    """Draw :func:`plot_timeseries` and write it as PNG atomically.

    Parameters
    ----------
    df : DataFrame
        Velocity-stage table.
    path : path
        Output PNG (``timeseries.png`` in a run folder).
    **kwargs
        Passed to :func:`plot_timeseries` (``local``, ``windows``, ``title``).

    Returns
    -------
    path

    """
    from driftproc.plots._mpl import write_figure

    return write_figure(plot_timeseries(df, **kwargs), path, bbox_inches="tight")
