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
importing this module costs nothing.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

__all__ = ["frame_axes", "plot_trajectories", "save_trajectory_figure"]


def frame_axes(df: pd.DataFrame, local: bool, meta_frame: dict | None = None, crs_epsg: int | None = None):
    """The plotting frame of a table: columns, origin and axis labels.

    Parameters
    ----------
    df : DataFrame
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
    if local and {"x", "y"} <= set(df.columns) and np.isfinite(df["x"].to_numpy(dtype=float)).any():
        org = ""
        if meta_frame and "origin_lat" in meta_frame:
            la, lo = float(meta_frame["origin_lat"]), float(meta_frame["origin_lon"])
            org = f"origin {abs(la):.5f}°{'S' if la < 0 else 'N'}, {abs(lo):.5f}°{'W' if lo < 0 else 'E'}"
            if "shore_normal_deg" in meta_frame:
                org += f"; onshore bearing {meta_frame['shore_normal_deg']:g}°"
        return {"cols": ("y", "x"), "origin": (0.0, 0.0), "swap": True,
                "xlabel": "longshore y (m from origin)", "ylabel": "cross-shore x (m from origin, onshore +)",
                "origin_text": org}
    e = df["easting"].to_numpy(dtype=float)
    n = df["northing"].to_numpy(dtype=float)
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


def _positions(tab: pd.DataFrame, fr: dict, raw: bool = False):
    cx, cy = fr["cols"]
    if raw and f"{cx}_raw" in tab.columns and f"{cy}_raw" in tab.columns:
        cx, cy = f"{cx}_raw", f"{cy}_raw"
    return (tab[cx].to_numpy(dtype=float) - fr["origin"][0], tab[cy].to_numpy(dtype=float) - fr["origin"][1])


def _spike_table(df: pd.DataFrame, spikes) -> pd.DataFrame | None:
    """Rows to mark as rejected spikes: a mask over ``df``, a table, or df's SPIKE flag bit."""
    if spikes is None:
        from driftproc.schema import Flag

        bit = getattr(Flag, "SPIKE", None)
        if bit is None or "flag" not in df.columns:
            return None
        spikes = (df["flag"].to_numpy().astype(np.int64) & int(bit)) != 0
    if isinstance(spikes, pd.DataFrame):
        return spikes
    mask = np.asarray(spikes, dtype=bool)
    if mask.shape != (len(df),):
        raise ValueError(f"spikes mask has {mask.size} values for a table of {len(df)} rows")
    return df[mask]


def _label_starts(ax, starts, data_xy, fontsize: float = 8.0) -> None:
    """Name each drifter next to its start, where the name overlaps no other name nor leaves the axes.

    Candidate places around the point are tried in turn (pixel boxes
    estimated from the text length); the one covering the fewest track
    points among those that overlap no placed name is taken.
    """
    if not starts:
        return
    ax.figure.canvas.draw()  # final limits and aspect
    to_px = ax.transData.transform
    box = ax.get_window_extent()
    px_pt = ax.figure.dpi / 72.0
    pts = to_px(data_xy) if len(data_xy) else np.empty((0, 2))
    if len(pts) > 5000:
        pts = pts[:: len(pts) // 5000]
    placed: list[tuple[float, float, float, float]] = []
    cands = [(8, 6), (8, -6), (-8, 6), (-8, -6), (0, 10), (0, -10), (12, 0), (-12, 0), (16, 14), (-16, -14)]
    for name, x, y in starts:
        px, py = to_px((x, y))
        w, h = 0.62 * fontsize * len(name) * px_pt + 4, 1.3 * fontsize * px_pt
        best, best_cost = None, np.inf
        for dx, dy in cands:
            ox, oy = px + dx * px_pt, py + dy * px_pt
            x0 = ox if dx > 0 else (ox - w if dx < 0 else ox - w / 2)
            y0 = oy if dy > 0 else (oy - h if dy < 0 else oy - h / 2)
            r = (x0, y0, x0 + w, y0 + h)
            if r[0] < box.x0 or r[2] > box.x1 or r[1] < box.y0 or r[3] > box.y1:
                continue
            if any(not (r[2] < q[0] or r[0] > q[2] or r[3] < q[1] or r[1] > q[3]) for q in placed):
                continue
            inside = (pts[:, 0] > r[0]) & (pts[:, 0] < r[2]) & (pts[:, 1] > r[1]) & (pts[:, 1] < r[3])
            cost = float(np.count_nonzero(inside))
            if cost < best_cost:
                best, best_cost = (dx, dy, r), cost
        if best is None:
            continue  # no free place: the legend and the start marker still show it
        dx, dy, r = best
        placed.append(r)
        ax.annotate(name, (x, y), xytext=(dx, dy), textcoords="offset points", fontsize=fontsize, zorder=6,
                    ha="left" if dx > 0 else ("right" if dx < 0 else "center"),
                    va="bottom" if dy > 0 else ("top" if dy < 0 else "center"),
                    bbox={"boxstyle": "round,pad=0.15", "fc": "white", "ec": "none", "alpha": 0.8})


#: line pieces drawn at most: a figure a few hundred pixels wide shows no more (1e6 pieces cost
#: seconds and 100 MB in matplotlib); longer tracks are drawn through every k-th sample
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


def plot_trajectories(
    df: pd.DataFrame,
    *,
    ax=None,
    local: bool = True,
    surfing: pd.DataFrame | None = None,
    spikes=None,
    frame: dict | None = None,
    crs_epsg: int | None = None,
    arrows_every_s: float | None = None,
    vmax_ms: float | None = None,
    title: str | None = None,
    max_points: int = 50_000,
):
    """Draw drifter tracks coloured by speed, with starts, ends, surfing events and spikes marked.

    Parameters
    ----------
    df : DataFrame
        Velocity-stage table: ``drifter``, ``segment``, ``easting``/``northing``
        (and ``x``/``y`` in a local frame), ``speed`` (m/s), optionally ``u``, ``v``.
    ax : matplotlib Axes, optional
        Axes to draw into (a new figure otherwise).
    local : bool, default True
        Plot in the local frame (x cross-shore, y longshore, metres from the
        origin) when the table has one, else in UTM metres from a labelled
        origin.  In the local frame x is drawn vertically (onshore up) and y
        horizontally, reversed so the view is from the sea.
    surfing : DataFrame, optional
        A table with ``surfing`` and positions (e.g. the gaps table with the
        surfing stage's flags); its surfing samples are marked with red
        crosses at their positions before rejection.  Default: the
        ``surfing`` rows of ``df``.
    spikes : array of bool or DataFrame, optional
        Rejected spike fixes, marked with black plus signs: a boolean mask over
        the rows of ``df`` or a table of those fixes with positions.  Default:
        the rows of ``df`` whose ``flag`` has the ``SPIKE`` bit (when the
        schema defines it).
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
        Longer tables are drawn with every k-th sample (the figure cannot show
        more; a 1e6-sample table would take seconds to draw).

    Returns
    -------
    matplotlib.figure.Figure

    """
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt
    from matplotlib.collections import LineCollection
    from matplotlib.lines import Line2D

    spike_tab = _spike_table(df, spikes)
    if len(df) > max_points:
        df = df.iloc[:: int(np.ceil(len(df) / max_points))]
    fr = frame_axes(df, local, frame, crs_epsg)
    X, Y = _positions(df, fr)
    own_figure = ax is None
    if ax is None:  # the figure's shape follows the data's, so equal axes leave little blank space
        fin = np.isfinite(X) & np.isfinite(Y)
        w = np.ptp(X[fin]) if fin.any() else 1.0
        h = np.ptp(Y[fin]) if fin.any() else 1.0
        ratio = float(np.clip(h / w, 0.35, 1.3)) if w > 0 else 1.0
        fig, ax = plt.subplots(figsize=(8.5, 1.6 + 7.0 * ratio), dpi=110, layout="constrained")
    else:
        fig = ax.figure
    sp = df["speed"].to_numpy(dtype=float) if "speed" in df.columns else np.zeros(len(df))
    seg = df["segment"].to_numpy() if "segment" in df.columns else np.zeros(len(df), int)
    codes = pd.factorize(df["drifter"])[0] if len(df) else np.zeros(0, int)
    ok = np.isfinite(X) & np.isfinite(Y)
    if "rejected" in df.columns:
        ok &= ~df["rejected"].to_numpy(dtype=bool)
    # segments between consecutive samples of the same drifter and segment
    same = np.zeros(len(df), bool)
    if len(df) > 1:
        same[1:] = (codes[1:] == codes[:-1]) & (seg[1:] == seg[:-1]) & ok[1:] & ok[:-1] & (seg[1:] >= 0)
    a, b = _line_pieces(same, max_pieces=MAX_LINE_PIECES)
    pts = np.stack([np.column_stack([X[a], Y[a]]), np.column_stack([X[b], Y[b]])], axis=1)
    col = np.nan_to_num(0.5 * (sp[a] + sp[b]), nan=0.0)
    if vmax_ms is None:
        fin = sp[np.isfinite(sp)]
        vmax_ms = float(np.percentile(fin, 99)) if fin.size else 1.0
        vmax_ms = max(vmax_ms, 0.1)
    lc = LineCollection(list(pts), cmap="viridis", norm=plt.Normalize(0.0, vmax_ms), linewidths=1.6, zorder=2)
    lc.set_array(col)
    ax.add_collection(lc)
    cb = fig.colorbar(lc, ax=ax, shrink=0.8, pad=0.02, extend="max", extendfrac=0.03)
    cb.set_label("speed (m s$^{-1}$)")
    handles = [Line2D([], [], ls="", marker="o", ms=6, mfc="white", mec="k", label="start"),
               Line2D([], [], ls="", marker="s", ms=5, mfc="k", mec="k", label="end")]
    # start and end of each drifter's track; the names are placed once the axes' limits are known
    starts = []
    for c in np.unique(codes):
        rows = np.flatnonzero((codes == c) & ok)
        if not rows.size:
            continue
        a, b = rows[0], rows[-1]
        ax.plot(X[a], Y[a], "o", ms=6, mfc="white", mec="k", zorder=5)
        ax.plot(X[b], Y[b], "s", ms=5, mfc="k", mec="k", zorder=5)
        starts.append((str(df["drifter"].iloc[a]), X[a], Y[a]))
    # surfing events at their positions before rejection
    sdf = surfing if surfing is not None else df
    if "surfing" in sdf.columns and sdf["surfing"].to_numpy(dtype=bool).any():
        m = sdf["surfing"].to_numpy(dtype=bool)
        sx, sy = _positions(sdf, fr, raw=True)
        if np.isfinite(sx[m]).any():
            ax.plot(sx[m], sy[m], "x", color="tab:red", ms=4, mew=1.0, zorder=4)
            handles.append(Line2D([], [], ls="", marker="x", color="tab:red", ms=5, mew=1.2,
                                  label="surfing (rejected)"))
    if spike_tab is not None and len(spike_tab):
        kx, ky = _positions(spike_tab, fr, raw=True)
        ax.plot(kx, ky, "+", color="k", ms=7, mew=1.2, zorder=4)
        handles.append(Line2D([], [], ls="", marker="+", color="k", ms=7, mew=1.2,
                              label=f"rejected spike ({len(spike_tab)})"))
    if arrows_every_s and {"u", "v"} <= set(df.columns) and len(df):
        t = (df["time"] - df["time"].iloc[0]).dt.total_seconds().to_numpy()
        pick = ok & np.isfinite(df["u"].to_numpy(dtype=float)) & (np.mod(np.round(t), arrows_every_s) == 0)
        if fr["swap"] and "u_cross" in df.columns:
            U, V = df["u_long"].to_numpy(dtype=float), df["u_cross"].to_numpy(dtype=float)
        else:
            U, V = df["u"].to_numpy(dtype=float), df["v"].to_numpy(dtype=float)
        ax.quiver(X[pick], Y[pick], U[pick], V[pick], angles="xy", scale_units="xy", scale=0.02, width=0.002)
    ax.set_xlabel(fr["xlabel"])
    ax.set_ylabel(fr["ylabel"])
    if fr["swap"]:
        ax.invert_xaxis()  # onshore up: +y (anticlockwise of onshore) points left in an unmirrored map
    ax.set_aspect("equal", adjustable="datalim")
    ax.autoscale_view()
    ax.ticklabel_format(useOffset=False, style="plain")
    ax.grid(True, lw=0.3, alpha=0.5)
    _label_starts(ax, starts, np.column_stack([X[ok], Y[ok]]))
    if fr["origin_text"]:
        ax.text(0.0, 1.01, fr["origin_text"], transform=ax.transAxes, fontsize=7.5, color="0.3",
                ha="left", va="bottom")
    if title:
        ax.set_title(title, pad=14 if fr["origin_text"] else 6)
    if own_figure:  # below everything, outside the data (constrained layout makes room)
        fig.legend(handles=handles, loc="outside lower center", ncol=len(handles), fontsize=8, frameon=False)
    else:
        ax.legend(handles=handles, loc="upper center", bbox_to_anchor=(0.5, -0.12), ncol=len(handles),
                  fontsize=8, frameon=False)
    return fig


def save_trajectory_figure(df: pd.DataFrame, path, **kwargs):
    """Draw :func:`plot_trajectories` and write it as PNG atomically.

    Parameters
    ----------
    df : DataFrame
        Velocity-stage table.
    path : path
        Output PNG.
    **kwargs
        Passed to :func:`plot_trajectories` (``local``, ``surfing``,
        ``spikes``, ``frame``, ``crs_epsg``, ``title``, ...).

    """
    from driftproc.plots._mpl import write_figure

    return write_figure(plot_trajectories(df, **kwargs), path, bbox_inches="tight")
