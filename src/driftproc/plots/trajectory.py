"""Trajectory figure like the paper's Fig. 1: tracks in metres, coloured by speed.

In the local shore frame (when the table has one) the axes are metres from the
frame's origin: longshore y horizontal, cross-shore x vertical (onshore up).
Without one they are UTM metres *from a labelled origin* (the south-west
corner of the data rounded down to 100 m), so the ticks stay short
("0, 200, 400" rather than "381800, 382000").  Each drifter's start (circle)
and end (square) are marked and named in the legend with surfing events
(red crosses) and rejected spikes (black plus signs); the legend sits below
the axes, the colour bar to the right, and drifter labels are kept inside the
axes, so nothing covers the data or another label.

matplotlib is imported inside the functions (with the Agg backend), so
importing this module costs nothing; pandas is never imported here: a table
is read through :func:`driftproc.plots.data.figure_data` (numpy arrays), which
the run's figure worker is sent instead of the DataFrame.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

from driftproc.plots.data import FigureData, figure_data

if TYPE_CHECKING:
    import pandas as pd

__all__ = ["frame_axes", "plot_trajectories", "save_trajectory_figure"]


def frame_axes(df: pd.DataFrame | FigureData, local: bool, meta_frame: dict | None = None,
               crs_epsg: int | None = None):
    """The plotting frame of a table: columns, origin and axis labels.

    Parameters
    ----------
    df : DataFrame or FigureData
        Table with ``x``/``y`` (local frame) and/or ``easting``/``northing``.
    local : bool
        Prefer the local frame when the table has finite ``x``.
    meta_frame : dict, optional
        The stage file's frame (``origin_lat``, ``origin_lon``,
        ``shore_normal_deg``), used to label the origin.
    crs_epsg : int, optional
        The table's UTM zone, used in the axis labels.

    Returns
    -------
    dict
        ``cols`` (horizontal, vertical column names), ``origin`` (m, subtracted
        from them), ``swap`` (local frame: longshore horizontal),
        ``xlabel``, ``ylabel`` and ``origin_text``.

    """
    if local and "x" in df and "y" in df and np.isfinite(np.asarray(df["x"], dtype=float)).any():
        org = ""
        if meta_frame and "origin_lat" in meta_frame:
            la, lo = float(meta_frame["origin_lat"]), float(meta_frame["origin_lon"])
            org = f"origin {abs(la):.5f}°{'S' if la < 0 else 'N'}, {abs(lo):.5f}°{'W' if lo < 0 else 'E'}"
            if "shore_normal_deg" in meta_frame:
                org += f"; onshore bearing {meta_frame['shore_normal_deg']:g}°"
        return {"cols": ("y", "x"), "origin": (0.0, 0.0), "swap": True,
                "xlabel": "longshore y (m from origin)", "ylabel": "cross-shore x (m from origin, onshore +)",
                "origin_text": org}
    e = np.asarray(df["easting"], dtype=float)
    n = np.asarray(df["northing"], dtype=float)
    fin = np.isfinite(e) & np.isfinite(n)
    e0 = float(np.floor(np.min(e[fin]) / 100.0) * 100.0) if fin.any() else 0.0
    n0 = float(np.floor(np.min(n[fin]) / 100.0) * 100.0) if fin.any() else 0.0
    zone = ""
    if crs_epsg and 32601 <= int(crs_epsg) <= 32760:
        zone = f"UTM {int(crs_epsg) % 100}{'N' if int(crs_epsg) < 32700 else 'S'}, "
    return {"cols": ("easting", "northing"), "origin": (e0, n0), "swap": False,
            "xlabel": "easting (m from origin)", "ylabel": "northing (m from origin)",
            "origin_text": f"origin {zone}E {_thousands(e0)} m, N {_thousands(n0)} m"}


def _thousands(v: float) -> str:
    """``6465600`` -> ``6 465 600`` (thin spaces, as SI writes large numbers)."""
    return f"{v:,.0f}".replace(",", "\u2009")


def _positions(tab: FigureData | dict[str, np.ndarray], fr: dict, raw: bool = False, rows=None):
    """Plot coordinates of a table's rows (all, or ``rows``); ``raw``: the positions before rejection."""
    cx, cy = fr["cols"]
    if raw and f"{cx}_raw" in tab and f"{cy}_raw" in tab:
        cx, cy = f"{cx}_raw", f"{cy}_raw"
    x, y = np.asarray(tab[cx], dtype=float), np.asarray(tab[cy], dtype=float)
    if rows is not None:
        x, y = x[rows], y[rows]
    return x - fr["origin"][0], y - fr["origin"][1]


def _spike_positions(data: FigureData, fr: dict):
    """Plot coordinates of the rejected spikes (at their raw positions), or None.

    ``data.spikes``: a mask over the rows, a table with positions, or None for the ``SPIKE`` flag bit.
    """
    spikes = data.spikes
    if spikes is None:
        from driftproc.schema import Flag

        bit = getattr(Flag, "SPIKE", None)
        if bit is None or "flag" not in data:
            return None
        spikes = (data["flag"] & int(bit)) != 0
    if isinstance(spikes, dict):
        return _positions(spikes, fr, raw=True)
    return _positions(data, fr, raw=True, rows=np.flatnonzero(spikes))


#: line pieces drawn at most (and one a run more): the figure is about 900 pixels wide, and the
#: track is drawn in half-pixel steps along its path, or longer ones where that would be more
#: (1e6 samples would cost seconds and 100 MB in matplotlib)
MAX_LINE_PIECES = 50_000


def _line_pieces(same: np.ndarray, *, max_pieces: int) -> tuple[np.ndarray, np.ndarray]:
    """Start and end rows of the line pieces to draw.

    ``same[j]`` says row ``j`` joins row ``j - 1`` (same drifter and segment, both finite).  Up to
    ``max_pieces`` joins every pair is a piece; above, each run of joined rows is drawn through
    every k-th row, its first and its last, never across a break.

    >>> a, b = _line_pieces(np.array([False, True, True, False, True]), max_pieces=10)
    >>> a.tolist(), b.tolist()
    ([0, 1, 3], [1, 2, 4])
    >>> a, b = _line_pieces(np.array([False] + [True] * 9), max_pieces=3)
    >>> a.tolist(), b.tolist()
    ([0, 3, 6], [3, 6, 9])
    """
    j = np.flatnonzero(same)
    if j.size <= max_pieces:
        return j - 1, j
    k = int(np.ceil(j.size / max_pieces))
    n = same.size
    run = np.cumsum(~same)  # run id of each row
    first = np.flatnonzero(~same)
    pos = np.arange(n) - first[run - 1]  # position of a row inside its run
    last = np.r_[~same[1:], True]
    keep = np.flatnonzero((pos % k == 0) | last)
    joined = run[keep[1:]] == run[keep[:-1]]
    return keep[:-1][joined], keep[1:][joined]


def _track_pieces(x: np.ndarray, y: np.ndarray, same: np.ndarray, *, step: float,
                  max_pieces: int) -> tuple[np.ndarray, np.ndarray]:
    """Start and end rows of the line pieces that draw a track as the eye sees it.

    Each run of joined rows (``same[j]``: row ``j`` joins row ``j - 1``) is drawn through its
    first and last rows and every row where its path length since the run's start crosses a
    multiple of ``step`` (m; half a pixel: finer detail does not show).  If the tracks' whole
    path is longer than ``max_pieces`` steps, the step is lengthened to that path divided by
    ``max_pieces`` (each run then has at most one piece more than its share).  A piece never
    crosses a break.

    >>> x = np.array([0.0, 0.1, 0.2, 0.6, 0.7, 1.2, 9.0, 9.1])
    >>> same = np.array([0, 1, 1, 1, 1, 1, 0, 1], bool)
    >>> a, b = _track_pieces(x, np.zeros(8), same, step=0.5, max_pieces=10)
    >>> a.tolist(), b.tolist()
    ([0, 3, 6], [3, 5, 7])
    >>> a, b = _track_pieces(x, np.zeros(8), same, step=0.1, max_pieces=2)  # steps of (1.2 + 0.1) / 2
    >>> a.tolist(), b.tolist()
    ([0, 4, 6], [4, 5, 7])
    """
    n = same.size
    if not (step > 0 and n > 1):
        return _line_pieces(same, max_pieces=max_pieces)
    # path length since the run's first row (lean: 1e6 rows are 8 MB an array; sqrt of squares,
    # not hypot, which is 5x slower and exact to the last bit where a pixel does not need it)
    s = np.empty(n)
    s[0] = 0.0
    d = np.diff(x)
    d *= d
    dy = np.diff(y)
    dy *= dy
    d += dy
    del dy
    np.sqrt(d, out=d)
    np.copyto(d, 0.0, where=~same[1:])  # no length across a break (nor NaN from a missing fix)
    np.cumsum(d, out=s[1:])
    del d
    step = max(float(step), float(s[-1]) / max(int(max_pieces), 1))
    first = np.flatnonzero(~same)
    s -= np.repeat(s[first], np.diff(np.r_[first, n]))
    s /= step
    np.floor(s, out=s)  # the step each row is in
    keep = ~same
    keep[:-1] |= keep[1:]  # a run's last row
    keep[-1] = True
    keep[1:] |= s[1:] != s[:-1]
    rows = np.flatnonzero(keep)
    # a kept row joins the kept row before it exactly when it joins its own predecessor: every
    # run's first row is kept
    j = np.flatnonzero(same[rows])
    return rows[j - 1], rows[j]


def _colour_index(cmap, norm, values: np.ndarray) -> np.ndarray:
    """The entry of ``cmap``'s table (under, over and bad after its ``N`` colours) each value is drawn in.

    As ``Colormap.__call__`` computes it, so pieces grouped by it are drawn in exactly the
    colours a collection of single pieces would have.
    """
    n = cmap.N
    x = np.ma.getdata(norm(values)).astype(float) * n
    x[x == n] = n - 1
    with np.errstate(invalid="ignore"):
        idx = x.astype(int)
    idx[x < 0] = n
    idx[x >= n] = n + 1
    idx[np.isnan(x)] = n + 2
    return idx


def _speed_lines(x, y, a, b, values, *, cmap, norm, **kw):
    """The pieces ``a -> b`` coloured by ``values``, as one LineCollection with one path per colour.

    A collection of 50,000 two-point paths costs about a second to build and draw; grouped by
    the colour the colour map gives each piece (exactly the colours a piece-per-path
    collection draws: the map has a finite table) it is a few hundred paths.  Pieces are drawn
    slowest colour first, so where a track crosses itself the faster passage is on top.
    """
    from matplotlib.collections import LineCollection

    inv = _colour_index(cmap, norm, values)
    order = np.argsort(inv, kind="stable")  # by colour (slowest first), in time order within one
    bounds = np.r_[0, np.cumsum(np.bincount(inv))]
    groups = [order[i:j] for i, j in zip(bounds[:-1], bounds[1:]) if j > i]
    paths = []
    for g in groups:
        v = np.full((g.size, 3, 2), np.nan)  # start, end, a NaN that breaks the path
        v[:, 0, 0], v[:, 0, 1], v[:, 1, 0], v[:, 1, 1] = x[a[g]], y[a[g]], x[b[g]], y[b[g]]
        paths.append(v.reshape(-1, 2))
    lc = LineCollection(paths, cmap=cmap, norm=norm, **kw)
    lc.set_array(np.array([values[g[0]] for g in groups], dtype=float))
    return lc


def plot_trajectories(
    df: pd.DataFrame | FigureData,
    *,
    ax=None,
    local: bool = True,
    surfing: pd.DataFrame | dict[str, Any] | None = None,
    spikes=None,
    frame: dict | None = None,
    crs_epsg: int | None = None,
    arrows_every_s: float | None = None,
    vmax_ms: float | None = None,
    title: str | None = None,
    max_points: int = MAX_LINE_PIECES,
):
    """Draw drifter tracks coloured by speed, with starts, ends, surfing events and spikes marked.

    A figure made here (no ``ax``) is laid out for its size, from the texts it holds
    (:mod:`driftproc.plots._layout`); resized or given more texts afterwards, it is not laid
    out again.

    Parameters
    ----------
    df : DataFrame or FigureData
        Velocity-stage table: ``drifter``, ``segment``, ``easting``/``northing``
        (and ``x``/``y`` in a local frame), ``speed`` (m/s), optionally ``u``, ``v``.
        Only these columns are read (and ``rejected``, ``flag``, ``time``), through
        :func:`~driftproc.plots.data.figure_data` (its result draws the same figure
        without pandas).
    ax : matplotlib Axes, optional
        Axes to draw into (a new figure otherwise).
    local : bool, default True
        Plot in the local frame (x cross-shore, y longshore, metres from the
        origin) when the table has one, else in UTM metres from a labelled
        origin.  In the local frame x is drawn vertically (onshore up) and y
        horizontally, reversed so the view is from the sea.
    surfing : DataFrame or dict of arrays, optional
        A table with ``surfing`` and positions (e.g. the gaps table with the
        surfing stage's flags); its surfing samples are marked with red
        crosses at their positions before rejection.  Default: the marks of
        a :class:`FigureData` ``df``, else the ``surfing`` rows of ``df``.
    spikes : array of bool, DataFrame or dict of arrays, optional
        Rejected spike fixes, marked with black plus signs: a boolean mask over
        the rows of ``df`` or a table of those fixes with positions.  Default:
        the spikes of a :class:`FigureData` ``df``, else the rows of ``df``
        whose ``flag`` has the ``SPIKE`` bit (when the schema defines it).
    frame : dict, optional
        The stage file's local frame (``meta.frame``), to label the origin.
    crs_epsg : int, optional
        The UTM zone (``meta.crs_epsg``), named in the origin label.
    arrows_every_s : float, optional
        Draw velocity arrows every this many seconds.
    vmax_ms : float, optional
        Top of the colour scale, m/s (default: 99th percentile of speed).
    title : str, optional
        Axes title.
    max_points : int, default 50000
        At most this many line pieces are drawn.  Tracks are drawn through
        half-pixel steps along their path (finer detail does not show), or
        in steps of their whole path divided by this where that is longer.

    Returns
    -------
    matplotlib.figure.Figure

    """
    from matplotlib.lines import Line2D

    from driftproc.plots._labels import MAX_COUNTED, StartLabels
    from driftproc.plots._mpl import pyplot

    plt = pyplot()
    data = figure_data(df, surfing=surfing, spikes=spikes)  # the columns drawn (a DataFrame's, as views)
    fr = frame_axes(data, local, frame, crs_epsg)
    spike_xy = _spike_positions(data, fr)
    X, Y = _positions(data, fr)
    n = len(data)
    fin = np.isfinite(X) & np.isfinite(Y)
    ok = fin & ~data["rejected"] if "rejected" in data else fin
    ext_fin = _extent(X, Y, fin)  # (x0, x1, y0, y1) of the finite positions, or None
    ext_ok = _extent(X, Y, ok) if ok is not fin else ext_fin  # of the tracks drawn
    own_figure = ax is None
    if ax is None:  # the figure's shape follows the data's, so equal axes leave little blank space
        w = ext_fin[1] - ext_fin[0] if ext_fin else 1.0
        h = ext_fin[3] - ext_fin[2] if ext_fin else 1.0
        ratio = float(np.clip(h / w, 0.35, 1.3)) if w > 0 else 1.0
        # no layout engine: _lay_out measures the margins (constrained layout cost most of the figure)
        fig, ax = plt.subplots(figsize=(8.5, 1.6 + 7.0 * ratio), dpi=110)
    else:
        fig = ax.figure
    sp = data["speed"] if "speed" in data else np.zeros(n)
    seg = data["segment"] if "segment" in data else np.zeros(n, int)
    codes, names = data.codes, data.names
    if not n:  # an empty velocity table: the axes say why there is no track
        from driftproc.plots.timeseries import EMPTY_TEXT

        ax.text(0.5, 0.5, EMPTY_TEXT, ha="center", va="center", transform=ax.transAxes, fontsize="small")
    # pieces between consecutive samples of the same drifter and segment
    same = np.zeros(n, bool)
    if n > 1:
        same[1:] = (codes[1:] == codes[:-1]) & (seg[1:] == seg[:-1]) & ok[1:] & ok[:-1] & (seg[1:] >= 0)
    # half a pixel along the track, in metres (equal axes: the longer side fills its box)
    bb = ax.bbox
    span = max((ext_ok[1] - ext_ok[0]) / max(bb.width, 1.0), (ext_ok[3] - ext_ok[2]) / max(bb.height, 1.0)) \
        if ext_ok else 0.0
    a, b = _track_pieces(X, Y, same, step=0.5 * float(span), max_pieces=max_points)
    sa, sb = sp[a], sp[b]  # a piece's colour: its ends' mean speed, or the one end's that has one
    col = np.nan_to_num(np.where(np.isnan(sa), sb, np.where(np.isnan(sb), sa, 0.5 * (sa + sb))), nan=0.0)
    if vmax_ms is None:
        fin = sp[np.isfinite(sp)]
        vmax_ms = float(np.percentile(fin, 99)) if fin.size else 1.0
        vmax_ms = max(vmax_ms, 0.1)
    lc = _speed_lines(X, Y, a, b, col, cmap=plt.get_cmap("viridis"), norm=plt.Normalize(0.0, vmax_ms),
                      linewidths=1.6, zorder=2)
    ax.add_collection(lc)
    if own_figure:  # placed by _lay_out: to the right, 0.8 of the axes' height, 20 times as tall as wide
        cb = fig.colorbar(lc, cax=fig.add_axes((0.9, 0.1, 0.02, 0.8)), extend="max", extendfrac=0.03)
    else:
        cb = fig.colorbar(lc, ax=ax, shrink=CBAR_SHRINK, pad=CBAR_PAD, extend="max", extendfrac=0.03)
    cb.set_label("speed (m s\u207b\u00b9)")  # Unicode, not mathtext: its parser costs 0.1 s to load
    handles = [Line2D([], [], ls="", marker="o", ms=6, mfc="white", mec="k", label="start"),
               Line2D([], [], ls="", marker="s", ms=5, mfc="k", mec="k", label="end")]
    # start and end of each drifter's track
    rows = np.flatnonzero(ok)
    present, first, last = _first_last(codes[rows])
    first, last = rows[first], rows[last]
    if first.size:
        ax.plot(X[first], Y[first], "o", ls="", ms=6, mfc="white", mec="k", zorder=5)
        ax.plot(X[last], Y[last], "s", ls="", ms=5, mfc="k", mec="k", zorder=5)
    starts = [(names[c], X[r], Y[r]) for c, r in zip(present, first)]
    # surfing events at their positions before rejection
    marks: FigureData | dict[str, np.ndarray] = data.surfing if data.surfing is not None else data
    if "surfing" in marks:
        m = np.flatnonzero(marks["surfing"])
        sx, sy = _positions(marks, fr, raw=True, rows=m)
        if np.isfinite(sx).any():
            ax.plot(sx, sy, "x", ls="", color="tab:red", ms=4, mew=1.0, zorder=4)
            handles.append(Line2D([], [], ls="", marker="x", color="tab:red", ms=5, mew=1.2,
                                  label="surfing (rejected)"))
    if spike_xy is not None and len(spike_xy[0]):
        # a spike can lie kilometres off: the view fits the tracks, and the legend says when some lie beyond
        # (add_artist: drawn and clipped to the axes, not counted in the data limits)
        ax.add_artist(Line2D(*spike_xy, ls="", marker="+", color="k", ms=7, mew=1.2, zorder=4))
        beyond = _beyond_view(spike_xy, ext_ok)
        handles.append(Line2D([], [], ls="", marker="+", color="k", ms=7, mew=1.2,
                              label=f"rejected spike ({len(spike_xy[0])}"
                                    + ("; the far ones off the view)" if beyond else ")")))
    if arrows_every_s and "u" in data and "v" in data and n:
        t_ns = data["time"]
        t = (t_ns - t_ns[0]) / 1e9
        pick = ok & np.isfinite(data["u"]) & (np.mod(np.round(t), arrows_every_s) == 0)
        if fr["swap"] and "u_cross" in data:
            U, V = data["u_long"], data["u_cross"]
        else:
            U, V = data["u"], data["v"]
        ax.quiver(X[pick], Y[pick], U[pick], V[pick], angles="xy", scale_units="xy", scale=0.02, width=0.002)
    ax.set_xlabel(fr["xlabel"])
    ax.set_ylabel(fr["ylabel"])
    if fr["swap"]:
        ax.invert_xaxis()  # onshore up: +y (anticlockwise of onshore) points left in an unmirrored map
    ax.set_aspect("equal", adjustable="datalim")
    ax.autoscale_view()
    ax.ticklabel_format(useOffset=False, style="plain")
    ax.grid(True, lw=0.3, alpha=0.5)
    # names next to the starts, placed when the axes are drawn (final limits): one draw, not two
    counted = rows[:: max(1, rows.size // MAX_COUNTED)]  # the track points a name should not cover
    StartLabels(ax, starts, np.column_stack([X[counted], Y[counted]]))
    origin = None
    if fr["origin_text"]:
        origin = ax.text(0.0, 1.01, fr["origin_text"], transform=ax.transAxes, fontsize=7.5, color="0.3",
                         ha="left", va="bottom")
    if title:
        # clear of the origin label; in its own figure fixed at the top (y given: the draw does not look
        # for top tick labels, which there are none of, by measuring every tick label of the y axis)
        ax.set_title(title, pad=18 if fr["origin_text"] else 6, **({"y": 1.0} if own_figure else {}))
    if own_figure:  # the legend below everything, outside the data; the margins measured
        _lay_out(fig, ax, cb, handles, origin)
    else:
        ax.legend(handles=handles, loc="upper center", bbox_to_anchor=(0.5, -0.12), ncol=len(handles),
                  fontsize=8, frameon=False)
    return fig


#: the colour bar beside the axes: its height (a fraction of the axes'), its height over its width,
#: and the gap to the axes (a fraction of the axes' width), as ``Figure.colorbar(shrink=0.8, pad=0.02)``
#: draws it
CBAR_SHRINK, CBAR_ASPECT, CBAR_PAD = 0.8, 20.0, 0.02


def _lay_out(fig, ax, cb, handles, origin) -> None:
    """Place the axes, its colour bar and the legend so that every text fits (no layout engine).

    Margins (px) from what is drawn in them: left the y tick labels and label; below the x tick
    labels, label and the legend; above the title and the origin label; right the colour bar, its
    tick labels and label (:mod:`driftproc.plots._layout`).  The axes keep an equal aspect by
    their data limits (``adjustable="datalim"``), so the box is the figure less the margins.
    """
    from driftproc.plots._layout import LEGEND_GAP_PT, PAD_PT, Measure, axis_band, converge, legend_below, wrap_to_width

    m = Measure(fig)
    W, H = fig.bbox.width, fig.bbox.height
    pad = PAD_PT * m.px_pt
    foot = legend_below(fig, handles, m, fontsize=8)[1].y1 + LEGEND_GAP_PT * m.px_pt  # the x axis' band starts here
    cax = cb.ax
    texts = [t.get_text() for t in (ax.title, ax.yaxis.label, ax.xaxis.label)]  # as given, before any line break

    def place(mg):
        w, h = max(W - mg["left"] - mg["right"], 1.0), max(H - mg["bottom"] - mg["top"], 1.0)
        ax.set_position((mg["left"] / W, mg["bottom"] / H, w / W, h / H))
        ch = CBAR_SHRINK * h
        cw = ch / CBAR_ASPECT
        cax.set_position(((mg["left"] + w + CBAR_PAD * w) / W, (mg["bottom"] + 0.5 * (h - ch)) / H, cw / W, ch / H))
        ax.apply_aspect()
        loc = cax.get_axes_locator()  # the colour bar's extension shortens its axis, as the draw will
        cax.apply_aspect(loc(cax, m.renderer) if loc is not None else None)
        # a long title in lines that fit the figure (it is centred on the axes), an axis label no longer
        # than its axis (so that it stays beside the axes, clear of the title and the legend)
        wrap_to_width(ax.title, W - 2 * pad - abs(2 * mg["left"] + w - W), m, texts[0])
        wrap_to_width(ax.yaxis.label, h, m, texts[1])
        wrap_to_width(ax.xaxis.label, w, m, texts[2])
        xb, yb, cbb = axis_band(ax.xaxis, m), axis_band(ax.yaxis, m), axis_band(cax.yaxis, m)
        x_lo, x_hi = xb.overhang(w)
        y_lo, y_hi = yb.overhang(h)
        above = [y_hi]
        for t in (ax.title, origin):
            b = m.extent(t)
            if b is not None:
                above.append(b.y1 - (mg["bottom"] + h))
        return {"left": pad + max(yb.depth, x_lo),
                "right": pad + max(CBAR_PAD * w + cw + cbb.depth + cbb.offset[0], x_hi),
                "bottom": max(foot + xb.depth, pad + y_lo),
                "top": pad + max(above)}

    converge(place, {"left": pad, "right": pad, "bottom": foot, "top": pad})


def _first_last(codes: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The codes present (sorted), and the position of each one's first and last occurrence.

    As ``np.unique(codes, return_index=True)`` (and on the reversed codes), but sorting only
    the runs of equal codes (one a drifter in a velocity table), not every row.

    >>> [v.tolist() for v in _first_last(np.array([2, 2, 0, 0, 2, 1]))]
    [[0, 1, 2], [2, 5, 0], [3, 5, 4]]
    """
    if not codes.size:
        return codes[:0], np.zeros(0, np.intp), np.zeros(0, np.intp)
    starts = np.flatnonzero(np.r_[True, codes[1:] != codes[:-1]])
    ends = np.r_[starts[1:] - 1, codes.size - 1]
    run_codes = codes[starts]
    present, i_first = np.unique(run_codes, return_index=True)
    i_last = run_codes.size - 1 - np.unique(run_codes[::-1], return_index=True)[1]
    return present, starts[i_first], ends[i_last]


def _extent(X: np.ndarray, Y: np.ndarray, mask: np.ndarray) -> tuple[float, float, float, float] | None:
    """``(x0, x1, y0, y1)``: the smallest and largest ``X`` and ``Y`` where ``mask`` is true (None: nowhere).

    >>> _extent(np.array([3.0, 1.0, 9.0]), np.array([0.0, 2.0, 5.0]), np.array([True, True, False]))
    (1.0, 3.0, 0.0, 2.0)
    """
    if not mask.any():
        return None
    out = []
    for v in (X, Y):  # one masked copy at a time (8 MB each at 1e6 rows)
        c = v[mask]
        out += [float(c.min()), float(c.max())]
        del c
    return out[0], out[1], out[2], out[3]


def _beyond_view(xy, extent, pad: float = 0.05) -> int:
    """How many points of ``xy`` lie outside the tracks' ``extent`` (:func:`_extent`) padded by ``pad`` of its span.

    >>> _beyond_view((np.array([0.5, 5.0]), np.array([0.5, 0.5])), (0.0, 1.0, 0.0, 1.0))
    1
    """
    if extent is None:
        return 0
    x0, x1, y0, y1 = extent
    px, py = pad * max(x1 - x0, 1.0), pad * max(y1 - y0, 1.0)
    x, y = np.asarray(xy[0], float), np.asarray(xy[1], float)
    inside = (x >= x0 - px) & (x <= x1 + px) & (y >= y0 - py) & (y <= y1 + py)
    return int(np.count_nonzero(np.isfinite(x) & np.isfinite(y) & ~inside))


def save_trajectory_figure(df: pd.DataFrame | FigureData, path, **kwargs):
    """Draw :func:`plot_trajectories` and write it as PNG atomically.

    Parameters
    ----------
    df : DataFrame or FigureData
        Velocity-stage table, or :func:`~driftproc.plots.data.figure_data` of it
        (drawn without importing pandas).
    path : path
        Output PNG.
    **kwargs
        Passed to :func:`plot_trajectories` (``local``, ``surfing``,
        ``spikes``, ``frame``, ``crs_epsg``, ``title``, ...).

    """
    from driftproc.plots._mpl import write_figure

    return write_figure(plot_trajectories(df, **kwargs), path)
