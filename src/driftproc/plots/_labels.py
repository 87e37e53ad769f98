"""Drifter names placed next to their starts when the axes are drawn.

The names can only be placed once the axes' final limits and size are known, which is after
the layout; placing them then from the figure code needed a whole extra draw.  Instead
:class:`StartLabels` is an invisible artist drawn by the axes just before the names (its
z-order is just below theirs): by then the axes have their final limits, aspect and pixel
box, and it moves each name to its place.  The names take no part in the layout (they stay
inside the axes), so the figure is laid out and rendered once.

Imports matplotlib: import this module only where a figure is drawn.
"""

from __future__ import annotations

import numpy as np
from matplotlib.artist import Artist

__all__ = ["CANDIDATES", "StartLabels", "place_labels"]

#: offsets (points) tried in turn around each start, right-up first
CANDIDATES = ((8, 6), (8, -6), (-8, 6), (-8, -6), (0, 10), (0, -10), (12, 0), (-12, 0), (16, 14), (-16, -14))

#: at most this many track points (pixels) are counted under a candidate box
MAX_COUNTED = 5000


def place_labels(starts_px, widths_px, height_px, box, pts_px, px_pt, cands=CANDIDATES):
    """Where each name goes: an offset from its start that leaves the axes box and other names alone.

    Candidate places around each start are tried in turn; among those inside ``box`` and
    overlapping no name placed before, the one covering the fewest track points is taken.

    Parameters
    ----------
    starts_px : (n, 2) array
        The starts, pixels.
    widths_px : sequence of float
        Each name's box width, pixels; ``height_px`` its height.
    box : (x0, y0, x1, y1)
        The axes, pixels.
    pts_px : (m, 2) array
        Track points, pixels.
    px_pt : float
        Pixels per point (``dpi / 72``).

    Returns
    -------
    list of (dx, dy) in points, or None where no place is free

    >>> place_labels([(50, 50)], [20], 10, (0, 0, 100, 100), np.empty((0, 2)), 1.0)
    [(8, 6)]
    >>> place_labels([(95, 95)], [20], 10, (0, 0, 100, 100), np.empty((0, 2)), 1.0)
    [(-8, -6)]
    """
    placed: list[tuple[float, float, float, float]] = []
    out: list[tuple[int, int] | None] = []
    h = height_px
    for (px, py), w in zip(starts_px, widths_px):
        best, best_cost = None, np.inf
        for dx, dy in cands:
            ox, oy = px + dx * px_pt, py + dy * px_pt
            x0 = ox if dx > 0 else (ox - w if dx < 0 else ox - w / 2)
            y0 = oy if dy > 0 else (oy - h if dy < 0 else oy - h / 2)
            r = (x0, y0, x0 + w, y0 + h)
            if r[0] < box[0] or r[2] > box[2] or r[1] < box[1] or r[3] > box[3]:
                continue
            if any(not (r[2] < q[0] or r[0] > q[2] or r[3] < q[1] or r[1] > q[3]) for q in placed):
                continue
            inside = (pts_px[:, 0] > r[0]) & (pts_px[:, 0] < r[2]) & (pts_px[:, 1] > r[1]) & (pts_px[:, 1] < r[3])
            cost = float(np.count_nonzero(inside))
            if cost < best_cost:
                best, best_cost = (dx, dy, r), cost
        if best is None:
            out.append(None)
            continue
        placed.append(best[2])
        out.append(best[:2])
    return out


class StartLabels(Artist):
    """Names drifters next to their starts, placed when the axes draw (see the module docstring).

    Parameters
    ----------
    ax : Axes
    starts : list of (name, x, y)
        Data coordinates of each start.
    track_xy : (m, 2) array
        Track points in data coordinates (names avoid covering them).
    fontsize : float
    """

    def __init__(self, ax, starts, track_xy, fontsize: float = 8.0):
        super().__init__()
        self.set_zorder(5.99)  # drawn just before the names (z-order 6)
        self.set_in_layout(False)
        self.fontsize = fontsize
        track_xy = np.asarray(track_xy, dtype=float).reshape(-1, 2)
        if len(track_xy) > MAX_COUNTED:
            track_xy = track_xy[:: len(track_xy) // MAX_COUNTED]
        self.track_xy = track_xy
        self.names = []
        for name, x, y in starts:
            a = ax.annotate(name, (x, y), xytext=(8, 6), textcoords="offset points", fontsize=fontsize, zorder=6,
                            ha="left", va="bottom", visible=False,
                            bbox={"boxstyle": "round,pad=0.15", "fc": "white", "ec": "none", "alpha": 0.8})
            a.set_in_layout(False)
            self.names.append(a)
        ax.add_artist(self)

    def draw(self, renderer):
        """Move each name to its place (the axes have their final limits and pixel box now)."""
        if not self.names:
            return
        ax = self.axes
        px_pt = ax.figure.dpi / 72.0
        b = ax.get_window_extent(renderer)
        starts = ax.transData.transform(np.array([a.xy for a in self.names], dtype=float))
        pts = ax.transData.transform(self.track_xy) if len(self.track_xy) else np.empty((0, 2))
        widths = [0.62 * self.fontsize * len(a.get_text()) * px_pt + 4 for a in self.names]
        places = place_labels(starts, widths, 1.3 * self.fontsize * px_pt, (b.x0, b.y0, b.x1, b.y1), pts, px_pt)
        for a, p in zip(self.names, places):
            if p is None:  # no free place: the legend and the start marker still show it
                a.set_visible(False)
                continue
            dx, dy = p
            a.xyann = (dx, dy)
            a.set_horizontalalignment("left" if dx > 0 else ("right" if dx < 0 else "center"))
            a.set_verticalalignment("bottom" if dy > 0 else ("top" if dy < 0 else "center"))
            a.set_visible(True)
        self.stale = False
