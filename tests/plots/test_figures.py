"""The run figures a person reads: trajectory.png and timeseries.png.

Checked on the drawn matplotlib objects (no image comparison): short tick labels,
start/end/surfing/spike entries in a legend outside the data, drifter names inside
the axes and clear of each other and of the colour bar, surfing and edge shading and
deployment windows where the table says.
"""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
import pytest

from driftproc.plots.timeseries import event_spans, plot_timeseries, runs, save_timeseries_figure, thin_line
from driftproc.plots.trajectory import plot_trajectories, save_trajectory_figure

E0, N0 = 381971.44, 6465645.20
FRAME = {"origin_lat": -31.939, "origin_lon": 115.7513, "shore_normal_deg": 90.0}


def _table(names=("D01", "D02", "drifter-with-a-long-name")):
    parts = []
    for k, name in enumerate(names):
        t = np.arange(0.0, 600.0)
        x = -80 + 15 * k + 20 * np.sin(2 * np.pi * t / 300)  # cross-shore (east)
        y = 0.8 * t + 5 * k  # longshore (north)
        d = pd.DataFrame(
            {
                "drifter": name,
                "time": pd.Timestamp("2024-03-01T00:00Z") + pd.to_timedelta(t, "s"),
                "easting": E0 + x,
                "northing": N0 + y,
                "x": x,
                "y": y,
                "segment": (t >= 400).astype(np.int32),
                "rejected": False,
            }
        )
        d["u"] = d["u_cross"] = 20 * 2 * np.pi / 300 * np.cos(2 * np.pi * t / 300)
        d["v"] = d["u_long"] = 0.8
        d["speed"] = np.hypot(d["u"], d["v"])
        d["surfing"] = (t >= 100 + 50 * k) & (t < 120 + 50 * k)
        d["edge"] = (t < 30) | ((t >= 370) & (t < 430)) | (t >= 570)
        d["flag"] = np.uint32(0)
        parts.append(d)
    return pd.concat(parts, ignore_index=True)


def _boxes_overlap(a, b):
    return not (a.x1 <= b.x0 or b.x1 <= a.x0 or a.y1 <= b.y0 or b.y1 <= a.y0)


@pytest.mark.parametrize("local", [True, False])
def test_trajectory_axes_are_metres_from_a_labelled_origin(local):
    df = _table()
    fig = plot_trajectories(df, local=local, frame=FRAME, crs_epsg=32750)
    fig.canvas.draw()
    ax = fig.axes[0]
    ticks = [t.get_text() for t in ax.get_xticklabels() + ax.get_yticklabels() if t.get_text()]
    digits = [len(s.replace("\u2212", "").replace("-", "").split(".")[0]) for s in ticks]
    assert max(digits) <= 4, ticks  # no raw 6- or 7-digit UTM ticks
    texts = [t.get_text() for t in ax.texts]
    if local:
        assert "m from origin" in ax.get_xlabel() and any("31.93900°S, 115.75130°E" in s for s in texts)
    else:
        # the south-west corner of the data rounded down to 100 m: min easting 381871.44, northing 6465645.2
        assert any("UTM 50S, E 381\u2009800 m, N 6\u2009465\u2009600 m" in s for s in texts), texts
    plt.close(fig)


def test_trajectory_legend_and_labels_cover_nothing():
    df = _table()
    spikes = np.zeros(len(df), bool)
    spikes[[50, 700]] = True
    fig = plot_trajectories(df, frame=FRAME, crs_epsg=32750, spikes=spikes)
    fig.canvas.draw()
    ax, cbar = fig.axes[0], fig.axes[1]
    r = fig.canvas.get_renderer()
    leg = fig.legends[0]
    labels = [t.get_text() for t in leg.get_texts()]
    assert (
        labels[:2] == ["start", "end"] and "surfing (rejected)" in labels and "rejected spike (2)" in labels
    )
    ax_box = ax.get_window_extent(r)
    assert not _boxes_overlap(leg.get_window_extent(r), ax_box)  # the legend is outside the data
    names = [a for a in ax.texts if a.get_text() in set(df["drifter"])]
    assert sorted(a.get_text() for a in names) == sorted(set(df["drifter"]))
    boxes = [a.get_window_extent(r) for a in names]
    for i, b in enumerate(boxes):
        assert ax_box.x0 <= b.x0 and b.x1 <= ax_box.x1 and ax_box.y0 <= b.y0 and b.y1 <= ax_box.y1
        assert not _boxes_overlap(b, cbar.get_window_extent(r))
        assert not any(_boxes_overlap(b, o) for o in boxes[i + 1 :])
    plt.close(fig)


def test_trajectory_marks_the_spike_mask_and_refuses_a_wrong_one():
    df = _table()
    spikes = np.zeros(len(df), bool)
    spikes[[10, 20, 30]] = True
    fig = plot_trajectories(df, local=True, spikes=spikes)
    plus = [ln for ln in fig.axes[0].lines if ln.get_marker() == "+"]
    assert len(plus) == 1
    np.testing.assert_allclose(plus[0].get_xdata(), df["y"].to_numpy()[[10, 20, 30]])
    plt.close(fig)
    with pytest.raises(ValueError, match="spikes mask has 3 values"):
        plot_trajectories(df, spikes=np.ones(3, bool))


def test_runs_are_the_true_stretches():
    a, b = runs(np.array([1, 1, 0, 0, 1, 0, 1, 1, 1], bool))
    assert a.tolist() == [0, 4, 6] and b.tolist() == [2, 5, 9]
    assert [x.tolist() for x in runs(np.zeros(4, bool))] == [[], []]


def _naive(x):
    """A matplotlib date number as a naive UTC Timestamp."""
    return pd.Timestamp(matplotlib.dates.num2date(x)).tz_localize(None)


def _spans(ax, colour):
    """(start, end) times of the shaded spans of one colour (or the hatched ones) in ``ax``."""
    out = []
    for p in ax.patches:
        if (p.get_hatch() is not None if colour == "hatch"
                else tuple(p.get_facecolor()[:3]) == matplotlib.colors.to_rgb(colour)):
            for poly in p.get_path().to_polygons(closed_only=False):
                out.append((_naive(poly[:, 0].min()), _naive(poly[:, 0].max())))
    return sorted(out)


def test_timeseries_shades_surfing_and_edges_and_marks_windows(tmp_path):
    df = _table()
    win = [("D02", "2024-03-01T00:01:00Z", "2024-03-01T00:08:00Z")]
    fig = plot_timeseries(df, windows=win)
    axes = fig.axes
    assert len(axes) == 3 and axes[0].get_ylabel().startswith("D01")
    t0 = pd.Timestamp("2024-03-01T00:00:00")
    s = pd.Timedelta(1, "s")
    # one surfing event on D01, t = 100 .. 119 s
    assert _spans(axes[0], "tab:red") == [(t0 + 100 * s, t0 + 119 * s)]
    # the edge zones: start, around the gap, end
    assert _spans(axes[0], "0.5") == [(t0, t0 + 29 * s), (t0 + 370 * s, t0 + 429 * s), (t0 + 570 * s, t0 + 599 * s)]
    # the window's ends dashed on D02 only, the time outside it hatched
    green = [c for c in axes[1].collections if isinstance(c, matplotlib.collections.LineCollection)]
    assert len(green) == 1 and not [c for c in axes[0].collections
                                    if isinstance(c, matplotlib.collections.LineCollection)]
    ends = sorted(_naive(seg[0, 0]) for seg in green[0].get_segments())
    assert ends == [t0 + 60 * s, t0 + 480 * s]
    assert _spans(axes[1], "hatch") == [(t0, t0 + 60 * s), (t0 + 480 * s, t0 + 599 * s)]
    assert not _spans(axes[0], "hatch")
    # the two components and speed, broken at the segment change (t = 400 s)
    speed = next(ln for ln in axes[0].lines if ln.get_label() == "speed")
    x = np.asarray(matplotlib.dates.date2num(speed.get_xdata()))
    y = np.asarray(speed.get_ydata(), float)
    i = int(np.flatnonzero(np.isnan(y))[0])
    assert np.isnan(y).sum() == 1 and x[i - 1] < matplotlib.dates.date2num(t0 + 400 * s) <= x[i + 1]
    labels = [x.get_text() for x in fig.legends[0].get_texts()]
    assert {
        "speed",
        "cross-shore (onshore +)",
        "longshore",
        "surfing event",
        "filter edge zone",
        "deployment window",
    } <= set(labels)
    plt.close(fig)
    out = save_timeseries_figure(df, tmp_path / "timeseries.png", windows=win, title="t")
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    with pytest.raises(ValueError, match="drifter, start, end"):
        plot_timeseries(df, windows=[("D01", "2024-03-01")])


def test_event_spans_are_the_runs_widened_to_a_pixel():
    rng = np.random.default_rng(1)
    mask = rng.random(5000) < 0.3
    t = np.cumsum(rng.integers(1, 4, 5000)) * 1_000_000_000
    a, b = runs(mask)
    lo, hi = event_spans(mask, t)
    np.testing.assert_array_equal(lo, t[a])
    np.testing.assert_array_equal(hi, t[b - 1])
    w = 5e9
    lo, hi = event_spans(mask, t, min_width_ns=w)
    assert np.all(hi - lo >= w) and np.all(lo[1:] > hi[:-1])  # a pixel wide at least, disjoint
    # every event lies inside one span, and every span holds an event
    k = np.searchsorted(lo, t[a], side="right") - 1
    assert np.all(k >= 0) and np.all(t[b - 1] <= hi[k]) and set(k) == set(range(lo.size))


def test_thin_line_keeps_every_extreme_and_never_joins_a_break():
    rng = np.random.default_rng(2)
    n = 50_000
    y = np.cumsum(rng.normal(size=n))
    y[rng.random(n) < 0.001] = np.nan
    brk = rng.random(n) < 0.0005
    rows, starts = thin_line(y, brk, max_points=2000)
    assert rows.size < 2000 + 4 * (brk.sum() + np.isnan(y).sum() + 1)
    assert np.all(np.diff(rows) > 0) and np.isfinite(y[rows]).all()
    # each unbroken piece of the full line: drawn through its first, last, lowest and highest sample
    full, fstarts = thin_line(y, brk, max_points=n)
    pieces = np.split(full, np.flatnonzero(fstarts)[1:])
    drawn = np.split(rows, np.flatnonzero(starts)[1:])
    assert len(pieces) == len(drawn)
    for p, d in zip(pieces, drawn):
        assert d[0] == p[0] and d[-1] == p[-1]
        assert y[d].min() == y[p].min() and y[d].max() == y[p].max()


def test_thin_lines_are_each_line_thinned_alone():
    from driftproc.plots.timeseries import thin_lines

    rng = np.random.default_rng(7)
    n = 30_000
    t = np.cumsum(rng.integers(1, 3, n)) * 1_000_000_000
    brk = rng.random(n) < 0.001
    speed = np.abs(np.cumsum(rng.normal(size=n)))
    speed[rng.random(n) < 0.002] = np.nan
    u = np.where(np.isnan(speed), np.nan, rng.normal(size=n))  # missing where the speed is: shares its chunks
    v = rng.normal(size=n)  # missing elsewhere: its own
    v[::977] = np.nan
    for kw in ({"t_ns": t, "bin_ns": 40e9}, {}):
        got = thin_lines([speed, u, v], brk, max_points=3000, **kw)
        for y, (rows, starts) in zip((speed, u, v), got):
            want = thin_line(y, brk, max_points=3000, **kw)
            np.testing.assert_array_equal(rows, want[0])
            np.testing.assert_array_equal(starts, want[1])
            assert rows.size < n / 2  # thinned


def test_a_long_record_is_drawn_with_its_extremes():
    df = _table(names=("D01",))
    big = pd.concat([df] * 200, ignore_index=True)
    big["time"] = pd.Timestamp("2024-03-01T00:00Z") + pd.to_timedelta(np.arange(len(big)), "s")
    big["segment"] = np.arange(len(big)) // 600
    big.loc[12_345, "speed"] = 3.0
    fig = plot_timeseries(big, max_points=4000)
    speed = next(ln for ln in fig.axes[0].lines if ln.get_label() == "speed")
    y = np.asarray(speed.get_ydata(), float)
    # thinned (4 points a half pixel, and the ends of 200 segments) and its highest sample kept
    assert y.size < 4 * 2 * fig.bbox.width + 4 * 200 * 2 < len(big) and np.nanmax(y) == 3.0
    plt.close(fig)


def test_trajectory_figure_file(tmp_path):
    out = save_trajectory_figure(_table(), tmp_path / "trajectory.png", frame=FRAME, title="t")
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


@pytest.mark.parametrize("kind", ["trajectory", "timeseries"])
def test_a_run_figure_is_written_with_the_pixels_savefig_writes(tmp_path, kind):
    from PIL import Image

    from driftproc.plots._mpl import write_figure

    draw = plot_trajectories if kind == "trajectory" else plot_timeseries
    kw = {"frame": FRAME} if kind == "trajectory" else {}
    write_figure(draw(_table(), **kw), tmp_path / "direct.png")
    fig = draw(_table(), **kw)
    fig.savefig(tmp_path / "savefig.png")
    plt.close(fig)
    direct, ref = Image.open(tmp_path / "direct.png"), Image.open(tmp_path / "savefig.png")
    assert direct.mode == "RGB" and ref.mode == "RGBA" and direct.size == ref.size
    np.testing.assert_array_equal(np.asarray(direct), np.asarray(ref.convert("RGB")))
    assert direct.info.get("Software", "").startswith("Matplotlib")
    assert direct.info["dpi"] == pytest.approx((110, 110), abs=0.01)
    # another dpi, or any other savefig option, goes through savefig
    write_figure(draw(_table(), **kw), tmp_path / "other.png", dpi=50)
    assert Image.open(tmp_path / "other.png").size == (round(ref.size[0] * 50 / 110), round(ref.size[1] * 50 / 110))


def test_track_pieces_follow_the_path_and_never_cross_a_break():
    from driftproc.plots.trajectory import _track_pieces

    rng = np.random.default_rng(3)
    n = 20_000
    x, y = np.cumsum(rng.normal(size=n)), np.cumsum(rng.normal(size=n))
    same = np.r_[False, rng.random(n - 1) > 0.002]
    a, b = _track_pieces(x, y, same, step=5.0, max_pieces=n)
    run = np.cumsum(~same)
    assert np.all(b > a) and np.all(run[a] == run[b])  # never across a break
    # consecutive within a run, covering it from its first row to its last
    firsts, lasts = np.flatnonzero(~same), np.r_[np.flatnonzero(~same)[1:] - 1, n - 1]
    long_runs = firsts[lasts > firsts]
    assert set(long_runs) <= set(a) and set(lasts[lasts > firsts]) <= set(b)
    cont = run[a[1:]] == run[b[:-1]]
    np.testing.assert_array_equal(a[1:][cont], b[:-1][cont])
    # each piece but a run's last spans at least one step of path, and few pieces are left
    steps = np.hypot(np.diff(x), np.diff(y))
    length = np.array([steps[i:j].sum() for i, j in zip(a, b)])
    assert np.all(length[np.isin(b, lasts, invert=True)] >= 5.0 - 1.5 * steps.max())
    assert a.size < n / 2
    a2, b2 = _track_pieces(x, y, same, step=5.0, max_pieces=1000)
    assert a2.size <= 1000 + long_runs.size and np.all(run[a2] == run[b2])


def test_speed_lines_draw_each_piece_in_its_own_colour():
    from driftproc.plots.trajectory import _speed_lines

    rng = np.random.default_rng(4)
    n = 3000
    x, y = rng.random(n), rng.random(n)
    a, b = np.arange(n - 1), np.arange(1, n)
    v = rng.random(n - 1) * 1.4 - 0.1  # some below and above the scale
    cmap, norm = plt.get_cmap("viridis"), matplotlib.colors.Normalize(0.0, 1.0)
    lc = _speed_lines(x, y, a, b, v, cmap=cmap, norm=norm)
    colours = lc.to_rgba(lc.get_array())
    seen = {}
    for path, colour in zip(lc.get_paths(), colours):
        verts = path.vertices.reshape(-1, 3, 2)
        assert np.isnan(verts[:, 2]).all()  # every piece ends in a break
        for start in verts[:, 0]:
            seen[tuple(start)] = tuple(colour)
    assert len(seen) == n - 1
    expected = cmap(norm(v))
    for i in range(n - 1):
        np.testing.assert_array_equal(seen[(x[a[i]], y[a[i]])], expected[i])


def test_interleaved_drifters_draw_as_sorted_ones():
    df = _table()
    mixed = df.sort_values(["time", "drifter"], kind="stable", ignore_index=True)  # rows of drifters interleaved
    figs = [plot_timeseries(d) for d in (df, mixed)]
    for a, b in zip(figs[0].axes, figs[1].axes):
        for la, lb in zip(a.lines, b.lines):
            np.testing.assert_array_equal(np.asarray(la.get_ydata(), float), np.asarray(lb.get_ydata(), float))
        assert _spans(a, "tab:red") == _spans(b, "tab:red")
    for f in figs:
        plt.close(f)


@pytest.mark.parametrize("rows", [1, 5])
def test_tiny_tables_still_draw(tmp_path, rows):
    df = _table(names=("D01",)).iloc[:rows].copy()
    df.loc[:, "speed"] = np.nan
    save_trajectory_figure(df, tmp_path / "t.png")
    save_timeseries_figure(df, tmp_path / "s.png")
    assert (tmp_path / "t.png").stat().st_size > 1000 and (tmp_path / "s.png").stat().st_size > 1000


def _ink(img: np.ndarray) -> np.ndarray:
    """Pixels drawn on (any channel more than 64 levels below white)."""
    return (255 - img).max(axis=2) > 64


def _grow(mask: np.ndarray) -> np.ndarray:
    """``mask`` and its 8 neighbours (one pixel around)."""
    out = mask.copy()
    out[1:] |= mask[:-1]
    out[:-1] |= mask[1:]
    both = out.copy()
    both[:, 1:] |= out[:, :-1]
    both[:, :-1] |= out[:, 1:]
    return both


def test_a_long_line_thinned_to_its_envelope_draws_the_pixels_of_the_whole_line():
    """200,000 samples of noise, a random walk and gaps: thinned (about 4 points per bin of half a
    pixel) against every sample drawn.  The same ink within one pixel either way (nothing lost,
    nothing added), and the two images differ by less than one grey level on average; what does
    differ is the antialiased fringe of the lines (the thinning the figure had before, 20,000
    points, differed from the whole line by as much)."""
    from driftproc.plots.data import FigureData

    n = 200_000
    rng = np.random.default_rng(5)
    i = np.arange(n)
    u = 0.3 * np.sin(i / 3000) + 0.1 * rng.normal(size=n)
    u[rng.random(n) < 1e-4] = np.nan  # lone missing values break the line
    v = np.cumsum(rng.normal(size=n)) * 0.002
    seg = (i // 20000).astype(np.int32)
    seg[i % 20000 > 19500] = -1  # gaps
    cols = {"time": (i + 1_700_000_000) * 1_000_000_000, "u": u, "v": v, "speed": np.hypot(u, v), "segment": seg,
            "edge": i % 20000 < 200, "surfing": i % 50000 < 100}
    data = FigureData(columns=cols, codes=np.zeros(n, np.intp), names=("D1",))
    imgs = []
    for max_points in (20_000, n):
        fig = plot_timeseries(data, max_points=max_points)
        if max_points < n:
            drawn = sum(len(ln.get_ydata()) for ln in fig.axes[0].lines)
            assert drawn < 3 * 4 * 2 * fig.bbox.width + 1000  # thinned: 4 points a bin, 2 bins a pixel
        fig.canvas.draw()
        imgs.append(np.asarray(fig.canvas.buffer_rgba())[..., :3].astype(int))
        plt.close(fig)
    thin, full = imgs
    assert not (_ink(full) & ~_grow(_ink(thin))).any()  # every pixel the whole line inks, within a pixel
    assert not (_ink(thin) & ~_grow(_ink(full))).any()
    diff = np.abs(thin - full).max(axis=2)
    assert diff.mean() < 1.0 and (diff > 64).mean() < 0.005


def test_first_and_last_rows_of_each_drifter_as_unique_finds_them():
    from driftproc.plots.trajectory import _first_last

    rng = np.random.default_rng(6)
    for codes in (np.repeat([3, 0, 2], [5, 1, 7]), rng.integers(0, 5, 300), np.array([1])):
        present, first, last = _first_last(codes)
        want, want_first = np.unique(codes, return_index=True)
        np.testing.assert_array_equal(present, want)
        np.testing.assert_array_equal(first, want_first)
        np.testing.assert_array_equal(last, codes.size - 1 - np.unique(codes[::-1], return_index=True)[1])


def test_an_empty_velocity_table_draws_figures_that_say_so(tmp_path):
    # a log shorter than the filter's minimum segment leaves an empty velocity table: the run's
    # figures are still written (a run must not fail at its last step), and they say why they are empty
    from driftproc.plots.timeseries import EMPTY_TEXT

    empty = _table().iloc[:0]
    for draw in (plot_timeseries, plot_trajectories):
        fig = draw(empty, title="1 drifter(s), short.log")
        texts = [t.get_text() for ax in fig.axes for t in ax.texts]
        assert EMPTY_TEXT in texts
        plt.close(fig)
    save_timeseries_figure(empty, tmp_path / "timeseries.png")
    save_trajectory_figure(empty, tmp_path / "trajectory.png")
    assert (tmp_path / "timeseries.png").stat().st_size > 1000 and (tmp_path / "trajectory.png").stat().st_size > 1000
