"""Velocity time series of a run: one panel per drifter with its two components and speed.

Each panel shows the cross-shore and longshore velocity (``u_cross``,
``u_long``, in the local frame when the table has one; else ``u`` and ``v``
along the UTM grid) and the speed, against UTC time.  Surfing events are
shaded red, the filter's edge zones (settling time at each segment end,
``edge`` true) grey, and deployment windows, when given, are drawn as green
dashed lines with the time outside them hatched.  Segments are never joined
across a gap.

matplotlib is imported inside the functions (with the Agg backend), so
importing this module costs nothing; pandas is never imported here: a table
is read through :func:`driftproc.plots.data.figure_data` (numpy arrays), which
the run's figure worker is sent instead of the DataFrame.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from driftproc._runs import true_runs
from driftproc.plots.data import FigureData, figure_data, utc_ns

if TYPE_CHECKING:
    import pandas as pd

__all__ = ["event_spans", "plot_timeseries", "runs", "save_timeseries_figure", "thin_line", "thin_lines"]


#: what a figure of an empty velocity table says instead
EMPTY_TEXT = ("no velocity samples to draw: every segment was too short for the filter, or no fix was kept\n"
              "(summary.txt gives the counts per drifter)")
#: width (pixels of the figure, so at most this many of the time axis) of the bins through whose envelope a
#: long line is drawn (:func:`thin_line`).  Half a pixel: at 1e6 epochs 12,000 points a line and 0.03 s less
#: drawing than a quarter pixel (18,000), for 0.6 grey levels of mean difference from every sample drawn
#: (0.5 at a quarter) and the same inked pixels (tests/plots/test_figures.py)
ENVELOPE_BIN_PX = 0.5


def runs(mask: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Start and stop indices (stop exclusive) of the runs of true values in ``mask``.

    >>> runs(np.array([0, 1, 1, 0, 1], bool))
    (array([1, 4]), array([3, 5]))
    """
    return true_runs(mask)


def event_spans(mask: np.ndarray, t_ns: np.ndarray, *, min_width_ns: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """Time spans (ns) of the runs of true values in ``mask``: first to last sample of each run.

    Spans narrower than ``min_width_ns`` are widened to it about their middle (an event shorter
    than a pixel still shows), and spans that then touch or overlap are merged (shading drawn
    twice would be darker).

    >>> t = np.arange(10) * 10
    >>> event_spans(np.array([0, 1, 1, 0, 0, 0, 1, 0, 0, 1], bool), t)
    (array([10, 60, 90]), array([20, 60, 90]))
    >>> event_spans(np.array([0, 1, 1, 0, 0, 0, 1, 0, 0, 1], bool), t, min_width_ns=30)
    (array([ 0, 45]), array([ 30, 105]))
    """
    a, b = runs(mask)
    lo = np.asarray(t_ns, dtype=np.int64)[a]
    hi = np.asarray(t_ns, dtype=np.int64)[b - 1]
    if min_width_ns > 0 and lo.size:
        grow = np.maximum(0.5 * (min_width_ns - (hi - lo)), 0.0)
        lo, hi = lo - np.ceil(grow).astype(np.int64), hi + np.ceil(grow).astype(np.int64)
        new = np.r_[True, lo[1:] > np.maximum.accumulate(hi)[:-1]]  # a span that starts a merged group
        first = np.flatnonzero(new)
        lo, hi = lo[first], np.maximum.reduceat(hi, first)
    return lo, hi


def thin_line(y: np.ndarray, brk: np.ndarray, *, max_points: int, t_ns: np.ndarray | None = None,
              bin_ns: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """The rows of one line to draw, and where it breaks.

    A line is drawn through its finite values; it breaks at every missing value and every row
    with ``brk`` true (a new segment: never joined across a gap).  Up to ``max_points`` finite
    values all are drawn.  Above, each unbroken piece is cut into chunks and each chunk is
    drawn through its first, lowest, highest and last row: the envelope the eye sees of a line
    denser than the pixels, with every extreme kept.  The chunks are the piece's rows in each
    interval ``[i * bin_ns, (i + 1) * bin_ns)`` of ``t_ns`` (ns, increasing along a piece) when
    both are given: with ``bin_ns`` half a pixel of the time axis, what is drawn fills the same
    pixels as the whole line (a chunk's first and last rows join it to its neighbours, and its
    lowest and highest rows span the pixel column it lies in); else chunks of ``k`` rows, about
    ``max_points / 4`` of them.

    Returns
    -------
    rows : array of int
        The rows drawn, in order.
    starts : array of bool
        ``starts[i]``: ``rows[i]`` does not join ``rows[i - 1]``.

    >>> y = np.array([1.0, 5.0, 2.0, 3.0, np.nan, 4.0, 0.0, 1.0, 2.0])
    >>> rows, starts = thin_line(y, np.zeros(9, bool), max_points=100)
    >>> rows.tolist(), starts.astype(int).tolist()
    ([0, 1, 2, 3, 5, 6, 7, 8], [1, 0, 0, 0, 1, 0, 0, 0])
    >>> rows, starts = thin_line(np.r_[0.0, 9, 1, 2, 3, -9, 4, 5, 6], np.zeros(9, bool), max_points=4)
    >>> rows.tolist(), starts.astype(int).tolist()
    ([0, 1, 5, 8], [1, 0, 0, 0])
    >>> t = np.arange(9) * 10
    >>> thin_line(np.r_[0.0, 9, 1, 2, 3, -9, 4, 5, 6], np.zeros(9, bool), max_points=4, t_ns=t, bin_ns=45)[0].tolist()
    [0, 1, 4, 5, 8]
    """
    return thin_lines([y], brk, max_points=max_points, t_ns=t_ns, bin_ns=bin_ns)[0]


def thin_lines(ys, brk: np.ndarray, *, max_points: int, t_ns: np.ndarray | None = None,
               bin_ns: float = 0.0) -> list[tuple[np.ndarray, np.ndarray]]:
    """:func:`thin_line` of each line of ``ys`` (one drifter's speed and components: the same rows).

    Lines missing the same values (as the speed and the components usually are) share their
    pieces and chunks, found once; only each chunk's lowest and highest rows are each line's own.

    >>> ys = [np.r_[0.0, 9, 1, 2, 3, -9, 4, 5, 6], np.r_[5.0, 1, 2, 8, 3, 0, 4, 5, 7]]
    >>> [rows.tolist() for rows, _ in thin_lines(ys, np.zeros(9, bool), max_points=4)]
    [[0, 1, 5, 8], [0, 3, 5, 8]]
    """
    out: list[tuple[np.ndarray, np.ndarray]] = []
    shared = None
    for y in ys:
        drawn, shared = _thin(y, brk, max_points=max_points, t_ns=t_ns, bin_ns=bin_ns, shared=shared)
        out.append(drawn)
    return out


def _thin(y, brk, *, max_points, t_ns, bin_ns, shared=None):
    """:func:`thin_line` of ``y``, reusing ``shared`` (the previous line's finite mask, rows, starts, chunks).

    Returns the rows and starts drawn, and what the next line of the same rows may reuse.
    """
    y = np.asarray(y, dtype=float)
    fin = np.isfinite(y)
    if shared is None or not np.array_equal(fin, shared[0]):
        shared = (fin, *_chunks(fin, brk, max_points=max_points, t_ns=t_ns, bin_ns=bin_ns))
    _, rows, starts, cs = shared
    if cs is None:
        return (rows, starts), shared
    yv = y[rows]
    ce = np.r_[cs[1:], rows.size]  # chunk ends (exclusive)
    keep = np.zeros(rows.size, bool)
    keep[cs] = keep[ce - 1] = True
    size = ce - cs
    for ext in (np.minimum, np.maximum):  # a chunk's first row at its lowest (highest) value
        at = np.flatnonzero(yv == np.repeat(ext.reduceat(yv, cs), size))
        keep[at[np.searchsorted(at, cs)]] = True
    kept = np.flatnonzero(keep)
    return (rows[kept], starts[kept]), shared


def _chunks(fin: np.ndarray, brk: np.ndarray, *, max_points: int, t_ns: np.ndarray | None,
            bin_ns: float) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """A line's finite rows, where it breaks, and the first row of each chunk (None: draw every row)."""
    rows = np.flatnonzero(fin)
    if not rows.size:
        return rows, np.zeros(0, bool), None
    starts = np.asarray(brk, dtype=bool)[rows]
    starts[1:] |= rows[1:] != rows[:-1] + 1
    starts[0] = True
    if rows.size <= max_points:
        return rows, starts, None
    if t_ns is not None and bin_ns > 0:  # chunks: the rows of a piece in one time bin
        b = np.asarray(t_ns, dtype=np.int64)[rows] // max(int(bin_ns), 1)
        new = starts.copy()
        new[1:] |= b[1:] != b[:-1]
        del b
    else:  # chunks of k rows of a piece
        k = int(np.ceil(4 * rows.size / max_points))
        piece = np.cumsum(starts) - 1
        pos = np.arange(rows.size) - np.flatnonzero(starts)[piece]  # position inside its piece
        new = starts | (pos % k == 0)
        del piece, pos
    return rows, starts, np.flatnonzero(new)


def _broken(t: np.ndarray, y: np.ndarray, rows: np.ndarray, starts: np.ndarray):
    """``t[rows]``, ``y[rows]`` with a NaN before each piece but the first (matplotlib breaks there)."""
    at = np.flatnonzero(starts)[1:]
    tt, yy = t[rows], y[rows]
    return np.insert(tt, at, tt[at]), np.insert(yy, at, np.nan)


def _components(data: FigureData, local: bool):
    if local and "u_cross" in data and "u_long" in data and np.isfinite(data["u_cross"]).any():
        return ("u_cross", "cross-shore (onshore +)"), ("u_long", "longshore")
    return ("u", "u (grid east)"), ("v", "v (grid north)")


def _drifter_rows(codes: np.ndarray, n_names: int) -> list:
    """Each drifter's rows: a slice when its rows are contiguous (the usual case; no copy), else indices."""
    if codes.size and np.all(codes[1:] >= codes[:-1]):
        bounds = np.searchsorted(codes, np.arange(n_names + 1))
        return [slice(int(i), int(j)) for i, j in zip(bounds[:-1], bounds[1:])]
    order = np.argsort(codes, kind="stable")
    bounds = np.r_[0, np.cumsum(np.bincount(codes, minlength=n_names))]
    return [order[i:j] for i, j in zip(bounds[:-1], bounds[1:])]


def plot_timeseries(
    df: pd.DataFrame | FigureData,
    *,
    local: bool = True,
    windows=None,
    title: str | None = None,
    max_points: int = 20_000,
):
    """Draw u, v and speed against time, one panel per drifter.

    The figure is laid out for its size, from the texts it holds (:mod:`driftproc.plots._layout`);
    resized or given more texts afterwards, it is not laid out again.

    Parameters
    ----------
    df : DataFrame or FigureData
        Velocity-stage table: ``drifter``, ``time``, ``segment``, ``u``,
        ``v``, ``speed`` (m/s), optionally ``u_cross``/``u_long``,
        ``surfing``, ``edge``.  Only these columns are read, through
        :func:`~driftproc.plots.data.figure_data` (its result draws the same
        figure without pandas).
    local : bool, default True
        Plot the cross-shore and longshore components when the table has
        them, else ``u`` and ``v``.
    windows : iterable of (drifter, start, end), optional
        Deployment windows (times as ISO 8601 strings, ``datetime`` or
        ``numpy.datetime64``, UTC when naive: :func:`~driftproc.plots.data.utc_ns`):
        dashed lines at both ends, the time outside them hatched.  A drifter
        may have several windows.
    title : str, optional
        Figure title.
    max_points : int, default 20000
        A line of more finite samples is drawn through the first, lowest,
        highest and last sample of each half pixel of the time axis in each
        segment (:func:`thin_line`; at most about 8 points a pixel column: the
        panel is about 1,000 pixels wide), which fills the pixels the whole
        line fills (tests/plots/test_figures.py compares the two images).
        Surfing events and filter edge zones come from every sample, and one
        narrower than a pixel is drawn a pixel wide.

    Returns
    -------
    matplotlib.figure.Figure

    """
    import matplotlib.dates as mdates
    from matplotlib.collections import LineCollection
    from matplotlib.patches import Patch

    from driftproc.plots._mpl import pyplot

    plt = pyplot()
    data = figure_data(df)  # the columns drawn (a DataFrame's, as views)
    codes, names = data.codes, list(data.names)
    if not names:  # an empty velocity table (a log too short for the filter): say so, do not fail the run
        fig, ax = plt.subplots(figsize=(10, 2.7), dpi=110)
        ax.set_axis_off()
        ax.text(0.5, 0.5, EMPTY_TEXT, ha="center", va="center", transform=ax.transAxes)
        head = _lay_out(fig, [], title=title)
        ax.set_position((0.0, 0.0, 1.0, 1.0 - head / fig.bbox.height))  # the text centred below the title
        return fig
    (c1, l1), (c2, l2) = _components(data, local)
    win: dict[str, list] = {}
    for w in windows or ():
        try:
            d, a, b = w
        except (TypeError, ValueError):
            raise ValueError(f"a deployment window is (drifter, start, end), got {w!r}") from None
        win.setdefault(str(d), []).append((utc_ns(a), utc_ns(b)))
    n = len(names)
    # no layout engine: _lay_out measures the margins (constrained layout cost most of the figure)
    fig, axes = plt.subplots(n, 1, figsize=(10, 0.6 + 2.1 * n), dpi=110, sharex=True, squeeze=False)
    axes = axes[:, 0]
    # the columns drawn, once each (no copy of the table: a 1e6-row table is 170 MB)
    t_all = data["time"]  # ns UTC
    seg_all = data["segment"] if "segment" in data else np.zeros(len(data), np.int32)
    cols = {c: data[c] for c in ("speed", c1, c2) if c in data}
    flags = {c: data[c] for c in ("edge", "surfing") if c in data}
    drifter_rows = _drifter_rows(codes, n)
    lo, hi = np.iinfo(np.int64).max, np.iinfo(np.int64).min  # the time axis: first to last sample
    for rows in drifter_rows:
        t_ns = t_all[rows]
        if t_ns.size:
            lo, hi = min(lo, int(t_ns[0])), max(hi, int(t_ns[-1]))
    # a long line is drawn through its envelope in bins of half a pixel of the time axis (the axes
    # are never wider than the figure: its width gives an upper bound of the bin)
    bin_ns = ENVELOPE_BIN_PX * (hi - lo) / max(fig.bbox.width, 1.0) if hi > lo else 0.0
    events: list[tuple[np.ndarray, list[tuple[np.ndarray, str, float]]]] = []
    for ax, name, rows in zip(axes, names, drifter_rows):
        t_ns, seg = t_all[rows], seg_all[rows]
        t = t_ns.view("M8[ns]")
        brk = np.r_[True, seg[1:] != seg[:-1]] | (seg < 0)  # never join across a gap
        ok = seg >= 0
        ax.axhline(0.0, color="0.6", lw=0.6, zorder=1)
        shared = None  # the speed's pieces and chunks, which the components (missing the same values) reuse
        for col, colour, lw, label, z in (("speed", "0.15", 1.1, "speed", 3), (c1, "tab:blue", 0.9, l1, 2),
                                          (c2, "tab:orange", 0.9, l2, 2)):
            y = np.where(ok, cols[col][rows], np.nan) if col in cols else np.full(t.size, np.nan)
            drawn, shared = _thin(y, brk, max_points=max_points, t_ns=t_ns, bin_ns=bin_ns, shared=shared)
            ax.plot(*_broken(t, y, *drawn), color=colour, lw=lw, label=label, zorder=z)
            del y
        events.append((t_ns, [(flags[c][rows], colour, alpha) for c, colour, alpha in
                              (("edge", "0.5", 0.18), ("surfing", "tab:red", 0.28)) if c in flags]))
        ax.set_ylabel(f"{name}\n(m s\u207b\u00b9)", fontsize=9)  # Unicode: mathtext's parser costs 0.1 s
        ax.grid(True, lw=0.3, alpha=0.5)
    if lo > hi:
        lo = hi = 0
    if lo == hi:  # one sample: a second either side (equal limits make a singular axis)
        lo, hi = lo - 1_000_000_000, hi + 1_000_000_000
    t0, t1 = np.datetime64(lo, "ns"), np.datetime64(hi, "ns")
    px_ns = (hi - lo) / max(axes[0].bbox.width, 1.0)  # one pixel of the time axis
    for ax, name, (t_ns, evs) in zip(axes, names, events):
        ax.set_xlim(t0, t1)
        # surfing and edge zones: one patch each, from every sample
        for mask, colour, alpha in evs:
            a, b = event_spans(mask, t_ns, min_width_ns=px_ns)
            if a.size:
                ax.add_artist(_spans_patch(ax, a, b, facecolor=colour, edgecolor="none", alpha=alpha, lw=0, zorder=0))
        if name in win:  # the windows' ends dashed, the time outside them hatched
            spans = sorted(win[name])
            ends = _date_num(np.array([x for ab in spans for x in ab], dtype=np.int64))
            ax.add_collection(LineCollection([[(x, 0.0), (x, 1.0)] for x in ends], colors="tab:green",
                                             linestyles="--", linewidths=1.0, zorder=4,
                                             transform=ax.get_xaxis_transform()), autolim=False)
            edges = np.array([lo] + [x for ab in spans for x in ab] + [hi], dtype=np.int64)
            a, b = edges[::2], edges[1::2]
            out = b > a
            if out.any():
                ax.add_artist(_spans_patch(ax, a[out], b[out], facecolor="none", edgecolor="tab:green",
                                           hatch="///", alpha=0.25, lw=0, zorder=0))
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
    _lay_out(fig, list(axes), handles=handles, title=title)
    return fig


#: room (points) between two panels (besides their ticks); the legend's is _layout.LEGEND_GAP_PT
PANEL_GAP_PT = 6.0


def _lay_out(fig, axes: list, *, handles=(), title: str | None = None) -> float:
    """Place the panels (top to bottom, sharing the time axis), the title and the legend so that every text fits.

    Margins (px) from what is drawn in them: left the widest y tick labels and label of any panel
    (the panels align); below the time axis' tick labels, label or date and the legend; above
    the title; between panels their tick labels' overhangs and offset texts.  No layout engine
    (:mod:`driftproc.plots._layout`).  Returns the height (px) the title takes at the top.
    """
    from driftproc.plots._layout import (
        LEGEND_GAP_PT,
        PAD_PT,
        Measure,
        axis_band,
        converge,
        legend_below,
        tick_out_pt,
        wrap_to_width,
    )

    m = Measure(fig)
    W, H = fig.bbox.width, fig.bbox.height
    pad = PAD_PT * m.px_pt
    head = pad
    if title:
        sup = fig.suptitle(title, y=1.0 - pad / H, va="top")
        wrap_to_width(sup, W - 2 * pad, m)
        head += sup.get_window_extent(m.renderer).height + 2 * pad  # as constrained layout put it
    if not axes:
        return head
    foot = pad
    if handles:
        foot = legend_below(fig, handles, m, fontsize=8)[1].y1 + LEGEND_GAP_PT * m.px_pt
    n = len(axes)
    gap0 = (PANEL_GAP_PT + tick_out_pt("x")) * m.px_pt  # an upper panel's time ticks (without labels) and room
    # a drifter's name longer than its panel is tall is broken into lines (the label is centred on the panel)
    panel_h = (H - head - foot - 60.0 - (n - 1) * 2 * gap0) / n
    for ax in axes:
        wrap_to_width(ax.yaxis.label, max(panel_h, 40.0), m)

    def place(mg):
        w = max(W - mg["left"] - mg["right"], 1.0)
        gaps = [mg[f"gap{i}"] for i in range(n - 1)]
        h = max((H - mg["bottom"] - mg["top"] - sum(gaps)) / n, 1.0)
        y = H - mg["top"]
        for i, ax in enumerate(axes):
            y -= h
            ax.set_position((mg["left"] / W, y / H, w / W, h / H))
            if i < n - 1:
                y -= gaps[i]
        bands = [axis_band(ax.yaxis, m) for ax in axes]
        xb = axis_band(axes[-1].xaxis, m)
        over = [b.overhang(h) for b in bands]  # (below, above) each panel
        x_lo, x_hi = xb.overhang(w)
        need = {"left": pad + max([b.depth for b in bands] + [x_lo]),
                "right": pad + x_hi,
                "bottom": max(foot + xb.depth, pad + over[-1][0]),
                "top": head + max(over[0][1], bands[0].offset[1])}
        for i in range(n - 1):  # between panel i and the one below it
            need[f"gap{i}"] = gap0 + over[i][0] + max(over[i + 1][1], bands[i + 1].offset[1])
        return need

    start = {"left": pad, "right": pad, "bottom": foot, "top": head, **{f"gap{i}": gap0 for i in range(n - 1)}}
    converge(place, start)
    return head


def _date_num(t_ns: np.ndarray) -> np.ndarray:
    """Nanoseconds since 1970 (UTC) as matplotlib date numbers (days)."""
    import matplotlib.dates as mdates

    return mdates.date2num(np.asarray(t_ns, dtype=np.int64).view("M8[ns]"))


def _spans_patch(ax, a_ns: np.ndarray, b_ns: np.ndarray, **kw):
    """One patch of rectangles from ``a_ns`` to ``b_ns`` (times) the axes' full height.

    One compound path, not a patch per span: hundreds of hatched spans cost 0.15 s to draw
    one by one and 0.03 s as one path.
    """
    from matplotlib.patches import PathPatch
    from matplotlib.path import Path

    x0, x1 = _date_num(a_ns), _date_num(b_ns)
    v = np.empty((x0.size, 5, 2))
    v[:, 0, 0] = v[:, 1, 0] = v[:, 4, 0] = x0
    v[:, 2, 0] = v[:, 3, 0] = x1
    v[:, 0, 1] = v[:, 3, 1] = v[:, 4, 1] = 0.0
    v[:, 1, 1] = v[:, 2, 1] = 1.0
    codes = np.tile(np.array([Path.MOVETO, Path.LINETO, Path.LINETO, Path.LINETO, Path.CLOSEPOLY], Path.code_type),
                    x0.size)
    return PathPatch(Path(v.reshape(-1, 2), codes), transform=ax.get_xaxis_transform(), **kw)


def save_timeseries_figure(df: pd.DataFrame | FigureData, path, **kwargs):
    """Draw :func:`plot_timeseries` and write it as PNG atomically.

    Parameters
    ----------
    df : DataFrame or FigureData
        Velocity-stage table, or :func:`~driftproc.plots.data.figure_data` of it
        (drawn without importing pandas).
    path : path
        Output PNG (``timeseries.png`` in a run folder).
    **kwargs
        Passed to :func:`plot_timeseries` (``local``, ``windows``, ``title``).

    Returns
    -------
    path

    """
    from driftproc.plots._mpl import write_figure

    return write_figure(plot_timeseries(df, **kwargs), path)
