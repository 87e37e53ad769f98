"""The run figures' measured layout: nothing clipped, nothing covering anything else, for any data.

trajectory.png and timeseries.png are laid out without a layout engine
(:mod:`driftproc.plots._layout`).  Each figure here is drawn and every text it shows is found
by its window extent: every one lies inside the canvas, none overlaps another (the legend is
one box), and none but the texts that belong inside an axes (drifter names, the empty-table
text) overlaps an axes or the colour bar.  The inputs are the ones that stress margins: long
titles and names, many drifters, 7-digit coordinates, negative and tiny and huge extents, one
drifter, one row, empty tables, offset texts, windows.
"""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt
import numpy as np
import pytest
from matplotlib.text import Text

from driftproc.plots.data import FigureData
from driftproc.plots.timeseries import EMPTY_TEXT, plot_timeseries
from driftproc.plots.trajectory import plot_trajectories

FRAME = {"origin_lat": -31.939, "origin_lon": 115.7513, "shore_normal_deg": 90.0}
LONG_TITLE = "a long title " * 14 + "with-one-very-long-word-" * 6


def _data(n_drifters=3, n=600, *, scale=1.0, x0=0.0, y0=0.0, e0=381971.44, n0=6465645.2, speed=1.0, names=None,
          dt_s=1.0, local=True):
    """A velocity table of ``n_drifters`` tracks (``scale``: metres of their extent over 400 m)."""
    t = np.arange(n) * dt_s
    cols: dict[str, list] = {k: [] for k in ("time", "x", "y", "easting", "northing", "speed", "u", "v", "u_cross",
                                             "u_long", "segment", "surfing", "edge", "rejected")}
    codes = []
    for k in range(n_drifters):
        x = x0 + scale * (-80 + 15 * k + 20 * np.sin(2 * np.pi * t / max(t[-1], 1.0)))
        y = y0 + scale * (0.8 * t / max(dt_s, 1e-9) * 400 / max(n, 1) + 5 * k)
        u = speed * np.cos(2 * np.pi * t / 300)
        cols["time"].append((1_709_251_200 + t) * 1_000_000_000)
        cols["x"].append(x)
        cols["y"].append(y)
        cols["easting"].append(e0 + x)
        cols["northing"].append(n0 + y)
        cols["u"].append(u)
        cols["v"].append(0.8 * speed + 0 * t)
        cols["u_cross"].append(u)
        cols["u_long"].append(0.8 * speed + 0 * t)
        cols["speed"].append(np.hypot(u, 0.8 * speed))
        cols["segment"].append((t >= t[-1] * 0.66).astype(np.int32))
        cols["surfing"].append((t >= t[-1] * 0.2) & (t < t[-1] * 0.25))
        cols["edge"].append(t < t[-1] * 0.05)
        cols["rejected"].append(np.zeros(n, bool))
        codes.append(np.full(n, k))
    arrays = {c: (np.concatenate(v) if v else np.zeros(0)) for c, v in cols.items()}
    arrays["time"] = arrays["time"].astype(np.int64)
    if not local:
        for c in ("x", "y", "u_cross", "u_long"):
            del arrays[c]
    names = tuple(names or (f"D{k + 1:02d}" for k in range(n_drifters)))[:n_drifters]
    return FigureData(columns=arrays, codes=np.concatenate(codes) if codes else np.zeros(0, np.intp), names=names)


def _empty():
    return FigureData(columns={"time": np.zeros(0, np.int64), "speed": np.zeros(0), "easting": np.zeros(0),
                               "northing": np.zeros(0)}, codes=np.zeros(0, np.intp), names=())


def _drawn_tick_labels(axis) -> list[Text]:
    """The tick labels ``axis`` drew: those of its major ticks inside the view interval."""
    lo, hi = sorted(axis.get_view_interval())
    tol = 1e-9 * (hi - lo)
    out = []
    for loc, tick in zip(axis.get_majorticklocs(), axis.get_major_ticks()):
        if lo - tol <= loc <= hi + tol:
            out += [t for t in (tick.label1, tick.label2) if t.get_visible() and t.get_text()]
    return out


def _texts(fig):
    """(box, kind, owner axes or None) of every text the drawn figure shows; the legends as one box each."""
    r = fig.canvas.get_renderer()
    items = []

    def add(t, kind, owner=None):
        if t is not None and t.get_visible() and t.get_text():
            items.append((t.get_window_extent(r), kind, owner))

    for ax in fig.axes:
        if not ax.axison:
            for t in ax.texts:
                add(t, "inside", ax)
            continue
        for axis in (ax.xaxis, ax.yaxis):
            for t in _drawn_tick_labels(axis):
                add(t, "tick")
            add(axis.label, "label")
            add(axis.offsetText, "offset")
        add(ax.title, "title")
        for t in ax.texts:  # names at the starts (annotations, inside the axes) and the origin label (above)
            kind = "inside" if t.get_text() == EMPTY_TEXT or type(t).__name__ == "Annotation" else "outside"
            add(t, kind, ax)
    if fig._suptitle is not None:
        add(fig._suptitle, "title")
    for leg in fig.legends:
        items.append((leg.get_window_extent(r), "legend", None))
    return items


def _overlap(a, b, tol=0.5):
    return min(a.x1, b.x1) - max(a.x0, b.x0) > tol and min(a.y1, b.y1) - max(a.y0, b.y0) > tol


def assert_nothing_clipped_or_covered(fig):
    """Draw ``fig``; every text inside the canvas, no two overlapping, none over an axes it does not belong in."""
    fig.canvas.draw()
    r = fig.canvas.get_renderer()
    W, H = fig.bbox.width, fig.bbox.height
    items = _texts(fig)
    assert items
    for box, kind, _ in items:
        assert box.x0 >= -0.5 and box.y0 >= -0.5 and box.x1 <= W + 0.5 and box.y1 <= H + 0.5, (kind, box, (W, H))
    outside = [(b, k) for b, k, _ in items if k != "inside"]
    for i, (a, ka) in enumerate(outside):
        for b, kb in outside[i + 1:]:
            assert not _overlap(a, b), (ka, a, kb, b)
    boxes = [ax.get_window_extent(r) for ax in fig.axes if ax.axison]
    for box, kind, owner in items:
        for ax, ab in zip([ax for ax in fig.axes if ax.axison], boxes):
            if kind == "inside" and ax is owner:
                assert ab.x0 - 0.5 <= box.x0 and box.x1 <= ab.x1 + 0.5, (box, ab)
                assert ab.y0 - 0.5 <= box.y0 and box.y1 <= ab.y1 + 0.5, (box, ab)
            elif kind != "inside":
                assert not _overlap(box, ab), (kind, box, ab)
    for i, a in enumerate(boxes):  # the axes (panels, colour bar) apart and inside the canvas
        assert a.x0 >= 0 and a.y0 >= 0 and a.x1 <= W and a.y1 <= H
        for b in boxes[i + 1:]:
            assert not _overlap(a, b), (a, b)


TRAJECTORY_CASES = {
    "local frame, 3 drifters": (lambda: _data(), {"frame": FRAME, "title": "3 drifter(s), log.nmea"}),
    "UTM, zone labelled": (lambda: _data(local=False), {"local": False, "crs_epsg": 32750, "title": "t"}),
    "UTM, 7-digit ticks (a 4,000 km extent)": (lambda: _data(local=False, scale=1e4), {"local": False}),
    "negative local coordinates, wide": (lambda: _data(x0=-52_000.0, y0=-31_000.0, scale=30.0), {"frame": FRAME}),
    "a centimetre": (lambda: _data(scale=2.5e-5), {"frame": FRAME}),
    "a long title": (lambda: _data(), {"frame": FRAME, "title": LONG_TITLE}),
    "12 drifters with long names": (lambda: _data(12, 200, names=[f"drifter-number-{k}-of-the-day" for k in range(12)]),
                                    {"title": "12 drifters"}),
    "one drifter, two rows": (lambda: _data(1, 2), {}),
    "one row": (lambda: _data(1, 1), {"title": "one fix"}),
    "huge speeds (offset text on the colour bar)": (lambda: _data(speed=3e7), {}),
    "arrows": (lambda: _data(1, 300), {"arrows_every_s": 30.0}),
    "an empty table": (_empty, {"title": "1 drifter(s), short.log"}),
}


@pytest.mark.parametrize("case", list(TRAJECTORY_CASES))
def test_trajectory_layout_clips_and_covers_nothing(case):
    make, kw = TRAJECTORY_CASES[case]
    data = make()
    n = len(data)
    spikes = np.zeros(n, bool)
    spikes[: min(n, 3)] = True
    fig = plot_trajectories(data, spikes=spikes, **kw)
    assert fig.get_layout_engine() is None
    assert_nothing_clipped_or_covered(fig)
    ax, cax = fig.axes
    r = fig.canvas.get_renderer()
    # the colour bar: right of the axes, 0.8 of its height and centred on it, 20 times as tall as wide
    a, c = ax.get_window_extent(r), cax.get_position(original=True).transformed(fig.transFigure)
    assert c.x0 > a.x1 and c.height == pytest.approx(0.8 * a.height, rel=1e-6)
    assert c.height == pytest.approx(20 * c.width, rel=1e-6) and c.y0 - a.y0 == pytest.approx(a.y1 - c.y1, abs=1e-6)
    plt.close(fig)


def _windows(data):
    t0 = int(data["time"][0]) if len(data) else 0
    return [(data.names[0], np.datetime64(t0 + 60 * 10**9, "ns"), np.datetime64(t0 + 240 * 10**9, "ns"))]


TIMESERIES_CASES = {
    "3 drifters, windows, title": (lambda: _data(), {"title": "3 drifter(s), log.nmea", "windows": True}),
    "1 drifter": (lambda: _data(1), {}),
    "8 drifters with long names": (lambda: _data(8, 300, names=[f"a-drifter-with-a-name-{k}-longer-than-its-panel"
                                                                for k in range(8)]), {"title": "8"}),
    "a long title": (lambda: _data(2), {"title": LONG_TITLE}),
    "huge speeds (offset texts)": (lambda: _data(2, speed=3e7), {}),
    "tiny speeds (offset texts)": (lambda: _data(2, speed=3e-7), {}),
    "three days (a date offset)": (lambda: _data(2, 400, dt_s=650.0), {"windows": True}),
    "two seconds": (lambda: _data(1, 3), {}),
    "one row": (lambda: _data(1, 1), {"title": "one fix"}),
    "UTM components": (lambda: _data(2, local=False), {"local": False}),
    "an empty table": (_empty, {"title": LONG_TITLE}),
}


@pytest.mark.parametrize("case", list(TIMESERIES_CASES))
def test_timeseries_layout_clips_and_covers_nothing(case):
    make, kw = TIMESERIES_CASES[case]
    data = make()
    kw = dict(kw)
    if kw.pop("windows", False):
        kw["windows"] = _windows(data)
    fig = plot_timeseries(data, **kw)
    assert fig.get_layout_engine() is None
    assert_nothing_clipped_or_covered(fig)
    if len(data):  # the panels share one left and right edge
        r = fig.canvas.get_renderer()
        boxes = [ax.get_window_extent(r) for ax in fig.axes]
        assert len({round(b.x0, 6) for b in boxes}) == 1 and len({round(b.x1, 6) for b in boxes}) == 1
    plt.close(fig)


def test_the_check_finds_a_clipped_or_covering_text():
    """The check above fails on the faults it is there for: a figure with no margins, a label over the axes."""
    fig = plot_trajectories(_data(), frame=FRAME, title="t")
    fig.axes[0].set_position((0.0, 0.0, 0.8, 1.0))  # the tick labels off the canvas
    with pytest.raises(AssertionError):
        assert_nothing_clipped_or_covered(fig)
    plt.close(fig)
    fig = plot_timeseries(_data(2))
    fig.axes[0].set_ylabel("a name\nlonger than the panel is tall, and then some more, and more, and yet more")
    with pytest.raises(AssertionError):
        assert_nothing_clipped_or_covered(fig)
    plt.close(fig)


def test_long_titles_and_names_are_broken_into_lines_that_fit():
    from driftproc.plots._layout import Measure, wrap_to_width

    fig = plt.figure(figsize=(4, 3), dpi=100)
    m = Measure(fig)
    t = fig.text(0.5, 0.5, "words " * 30 + "x" * 200, ha="center")
    wrap_to_width(t, 300.0, m)
    lines = t.get_text().split("\n")
    assert len(lines) > 3 and "".join(lines).replace(" ", "") == ("words" * 30 + "x" * 200)
    assert all(m.line(s, t.get_fontproperties())[0] <= 300.0 for s in lines)
    short = fig.text(0.5, 0.2, "short")
    wrap_to_width(short, 300.0, m)
    assert short.get_text() == "short"
    plt.close(fig)


def test_tick_labels_are_the_ones_the_draw_shows():
    from driftproc.plots._layout import tick_labels

    fig = plot_trajectories(_data(local=False, scale=1e4), local=False)
    ax, cax = fig.axes
    want = {axis: [(t[1]) for t in tick_labels(axis)] for axis in (ax.xaxis, ax.yaxis, cax.yaxis)}
    fig.canvas.draw()
    for axis, labels in want.items():
        assert labels == [t.get_text() for t in _drawn_tick_labels(axis)]
    assert max(len(s) for s in want[ax.yaxis]) >= 7  # 7-digit metres: the case the margins must hold
    plt.close(fig)
    fig = plot_timeseries(_data(2, 400, dt_s=650.0), windows=_windows(_data(2, 400, dt_s=650.0)))
    axes = fig.axes
    want = {axis: [(t[1]) for t in tick_labels(axis)] for axis in (axes[-1].xaxis, axes[0].yaxis, axes[1].yaxis)}
    offset = axes[-1].xaxis.get_major_formatter().get_offset()
    fig.canvas.draw()
    for axis, labels in want.items():
        assert labels and labels == [t.get_text() for t in _drawn_tick_labels(axis)]
    assert offset and offset == axes[-1].xaxis.offsetText.get_text()  # the date below the time axis
    plt.close(fig)


def test_a_trajectory_drawn_into_given_axes_keeps_their_figure_layout():
    """Given an axes, the figure is the caller's: its layout engine is left alone, the colour bar and legend
    are made beside the axes as before (no measured margins)."""
    fig, axes = plt.subplots(1, 2, figsize=(12, 5), layout="constrained")
    out = plot_trajectories(_data(), ax=axes[1], frame=FRAME, title="given axes")
    assert out is fig and fig.get_layout_engine() is not None and len(fig.axes) == 3
    assert not fig.legends and axes[1].get_legend() is not None
    fig.canvas.draw()
    plt.close(fig)
