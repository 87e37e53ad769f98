"""Margins measured from the texts a figure will draw: the run's figures without a layout engine.

matplotlib's constrained layout finds a figure's margins by asking each axes for its tight box,
which makes and lays out every tick label (with shared axes, every sibling's too, for each axes),
at each of its two passes, before the draw does it all again: on a run's trajectory figure that
was 0.15-0.18 s of its 0.27 s.  The run's figures have a fixed arrangement (one axes with its
colour bar over a legend; a column of panels over a legend), so their margins are the room their
texts need, and this module measures exactly those:

* the tick labels, as the strings the axis' own locator and formatter give at the axes' final
  size and limits (:func:`tick_labels`), in the font the ticks use, through the renderer's text
  metrics (no ``Tick`` objects, no text layout);
* titles, axis labels, the legend: their own window extents (their size does not depend on
  where they are).

The ticks depend on the axes' size (how many fit) and, with an equal aspect, on its shape (which
sets the limits): the margins are measured at the positions they give and grown until they hold
what is measured there (:func:`converge`; two or three rounds, each a few milliseconds).

Imports matplotlib: import this module only where a figure is drawn.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import matplotlib as mpl
import numpy as np
from matplotlib.font_manager import FontProperties
from matplotlib.text import Text

__all__ = ["LEGEND_GAP_PT", "PAD_PT", "AxisBand", "Measure", "axis_band", "converge", "legend_below", "tick_labels",
           "tick_out_pt", "wrap_to_width"]

#: room (points) between the figure's edge and what is drawn, and between neighbours: constrained
#: layout's default ``w_pad``/``h_pad``
PAD_PT = 3.0


class Measure:
    """Text sizes in pixels as ``fig``'s renderer draws them (cached by text and font).

    A text is measured as a ``Text`` of that font: its box is the one the draw gives (the line
    height from the font's metrics, as this matplotlib version computes it), and the glyph
    metrics it needs go into matplotlib's own cache, where the draw finds them.
    """

    def __init__(self, fig):
        self.fig = fig
        self.renderer = fig.canvas.get_renderer()
        self.px_pt = fig.dpi / 72.0
        self._proto: dict[FontProperties, Text] = {}
        self._cache: dict[tuple[str, FontProperties], tuple[float, float]] = {}

    def line(self, s: str, prop: FontProperties) -> tuple[float, float]:
        """Width and height (px) of the box of an unrotated text in the font ``prop``."""
        key = (s, prop)
        got = self._cache.get(key)
        if got is None:
            t = self._proto.get(prop)
            if t is None:
                t = self._proto[prop] = Text(0, 0, "", fontproperties=prop)
                t.set_figure(self.fig)
            t.set_text(s)
            b = t.get_window_extent(self.renderer) if s else None
            got = self._cache[key] = (float(b.width), float(b.height)) if b is not None else (0.0, 0.0)
        return got

    def extent(self, artist):
        """``artist``'s window extent (px), or None when it is hidden or an empty text."""
        if artist is None or not artist.get_visible() or (isinstance(artist, Text) and not artist.get_text()):
            return None
        return artist.get_window_extent(self.renderer)


def tick_labels(axis) -> list[tuple[float, str]]:
    """The major tick labels ``axis`` will draw, as (place along the axes, 0-1; text).

    What ``Axis._update_ticks`` gives the draw: the locator's ticks formatted together (the
    formatter chooses its digits and offset from all of them), kept where they lie in the view
    interval (within matplotlib's tolerance), empty labels left out.
    """
    locs = np.asarray(axis.get_majorticklocs(), dtype=float)
    if not locs.size:
        return []
    labels = axis.get_major_formatter().format_ticks(locs)
    trf = axis.get_transform()
    v = trf.transform(np.asarray(axis.get_view_interval(), dtype=float))
    span = v[1] - v[0]
    if not np.isfinite(span) or span == 0:
        return []
    frac = (trf.transform(locs) - v[0]) / span
    tol = 1e-10
    return [(float(f), s) for f, s in zip(frac, labels) if -tol <= f <= 1 + tol and s]


@dataclass
class AxisBand:
    """What an axis needs beside its axes: its tick labels' sizes and the band out to its label (px).

    Attributes
    ----------
    ticks : list of (frac, width, height)
        Each tick label: its place along the axes (0-1) and its box.
    depth : float
        From the axes' edge out to the far side of the axis label: tick, pad, the widest (x: the
        tallest) tick label, label pad, label (an x axis: or its offset text, if that reaches further).
    offset : (width, height)
        The axis' offset text (``1e6``, a date), (0, 0) when it has none.
    along_x : bool
        An x axis (the labels' widths lie along it), else a y axis.
    """

    ticks: list[tuple[float, float, float]]
    depth: float
    offset: tuple[float, float]
    along_x: bool = True

    def overhang(self, length_px: float) -> tuple[float, float]:
        """How far the tick labels reach past the axes' two ends (px; 0 when they do not)."""
        lo = hi = 0.0
        for f, w, h in self.ticks:
            half = 0.5 * (w if self.along_x else h)
            lo = max(lo, half - f * length_px)
            hi = max(hi, half - (1.0 - f) * length_px)
        return lo, hi


def tick_out_pt(name: str) -> float:
    """How far the major ticks of an ``"x"`` or ``"y"`` axis reach out of the axes (points; rcParams' style)."""
    rc: Any = mpl.rcParams  # typed keys: these are built from the axis' name
    return float(rc[f"{name}tick.major.size"]) * {"out": 1.0, "inout": 0.5}.get(rc[f"{name}tick.direction"], 0.0)


def axis_band(axis, m: Measure) -> AxisBand:
    """The :class:`AxisBand` of ``axis`` (an ``XAxis`` or ``YAxis``) at its axes' current position.

    Ticks and tick labels are in the rcParams' style (the run's figures do not restyle them).
    """
    name = axis.axis_name  # "x" or "y"
    rc: Any = mpl.rcParams  # typed keys: these are built from the axis' name
    size = tick_out_pt(name)
    ticks: list[tuple[float, float, float]] = []
    thick = 0.0
    offset = (0.0, 0.0)
    prop = FontProperties(size=rc[f"{name}tick.labelsize"])
    for f, s in tick_labels(axis):
        w, h = m.line(s, prop)
        ticks.append((f, w, h))
    if ticks:
        thick = (size + rc[f"{name}tick.major.pad"]) * m.px_pt + max(
            (h if name == "x" else w) for _, w, h in ticks)
    off = axis.get_major_formatter().get_offset()
    if off:
        offset = m.line(off, prop)
    label = m.extent(axis.label)
    beyond = axis.labelpad * m.px_pt + (label.height if name == "x" else label.width) if label is not None else 0.0
    if name == "x" and offset[1]:  # an x axis' offset text (a date) lies below its tick labels, beside its label
        beyond = max(beyond, axis.OFFSETTEXTPAD * m.px_pt + offset[1])
    thick += beyond
    return AxisBand(ticks, thick, offset, along_x=name == "x")


def wrap_to_width(text: Text, max_px: float, m: Measure, source: str | None = None) -> None:
    """Set ``text`` (a ``Text`` artist) to ``source`` broken into lines no wider than ``max_px``.

    Lines break at spaces, and inside a word wider than a line.  ``source``: the text to break
    (default: the artist's own), so that a text can be broken again for a narrower space from
    its original lines.  A title or a drifter's name can be longer than the figure is wide
    (constrained layout would squeeze the axes to nothing and still clip it).  Horizontal texts
    are measured along their width, rotated ones (a y label) along their height.
    """
    if source is not None and source != text.get_text():
        text.set_text(source)
    b = m.extent(text)
    if b is None or max_px <= 0:
        return
    along = b.height if text.get_rotation() % 180 == 90 else b.width
    if along <= max_px:
        return
    prop = text.get_fontproperties()
    out: list[str] = []
    for para in text.get_text().split("\n"):
        line = ""
        for word in para.split(" "):
            trial = f"{line} {word}" if line else word
            if m.line(trial, prop)[0] <= max_px:
                line = trial
                continue
            if line:
                out.append(line)
            while m.line(word, prop)[0] > max_px and len(word) > 1:  # a word wider than a line: cut it
                k = max(1, int(len(word) * max_px / m.line(word, prop)[0]))
                while k > 1 and m.line(word[:k], prop)[0] > max_px:
                    k -= 1
                out.append(word[:k])
                word = word[k:]
            line = word
        out.append(line)
    text.set_text("\n".join(out))


#: room (points) between a legend below the axes and the axis label above it
LEGEND_GAP_PT = 5.0


def legend_below(fig, handles, m: Measure, **kw):
    """``fig``'s legend centred at its foot, without a frame: in one row, or as many as fit the figure's width.

    Returns the legend and its window extent.
    """
    ncol = max(len(handles), 1)
    room = fig.bbox.width - 2 * PAD_PT * m.px_pt
    while True:
        leg = fig.legend(handles=handles, loc="lower center", bbox_to_anchor=(0.5, 0.0), ncol=ncol, frameon=False, **kw)
        box = leg.get_window_extent(m.renderer)
        if ncol == 1 or box.width <= room:
            return leg, box
        leg.remove()
        ncol = (ncol + 1) // 2


def converge(place: Callable[[dict[str, float]], dict[str, float]], start: dict[str, float], *,
             rounds: int = 8, free_rounds: int = 3, tol_px: float = 0.25) -> dict[str, float]:
    """Margins that hold what is measured at the positions they give.

    ``place(margins)`` lays the figure out with ``margins`` (px) and returns what it then
    measures each margin needs.  For ``free_rounds`` rounds the margins are set to what was
    measured (a first guess far off, e.g. no margins at all, makes a colour bar too wide: it
    scales with the axes); after that they only grow (to the largest need seen), so the rounds
    end even where a tick more or less flips back and forth.  Done when every margin holds its
    need (and, in the free rounds, wastes less than a pixel).
    """
    cur = dict(start)
    for i in range(rounds):
        need = place(cur)
        free = i < free_rounds
        if all(cur[k] - (1.0 if free else math.inf) <= need[k] <= cur[k] + tol_px for k in need):
            return cur
        up = {k: math.ceil(need[k] * 4) / 4 for k in cur}  # in quarter pixels: no creeping by rounding
        cur = up if free else {k: max(cur[k], up[k]) for k in cur}
    place(cur)
    return cur
