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

from driftproc.plots.timeseries import plot_timeseries, runs, save_timeseries_figure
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


def test_timeseries_shades_surfing_and_edges_and_marks_windows(tmp_path):
    df = _table()
    win = [("D02", "2024-03-01T00:01:00Z", "2024-03-01T00:08:00Z")]
    fig = plot_timeseries(df, windows=win)
    axes = fig.axes
    assert len(axes) == 3 and axes[0].get_ylabel().startswith("D01")
    red = [p for p in axes[0].patches if p.get_facecolor()[:3] == matplotlib.colors.to_rgb("tab:red")]
    assert len(red) == 1  # one surfing event on D01, t = 100 .. 119 s
    x0, x1 = red[0].get_x(), red[0].get_x() + red[0].get_width()
    t = matplotlib.dates.num2date
    assert (t(x0).replace(tzinfo=None), t(x1).replace(tzinfo=None)) == (
        pd.Timestamp("2024-03-01T00:01:40"),
        pd.Timestamp("2024-03-01T00:01:59"),
    )
    grey = [p for p in axes[0].patches if p.get_facecolor()[:3] == matplotlib.colors.to_rgb("0.5")]
    assert len(grey) == 3  # the edge zones: start, around the gap, end
    green = [ln for ln in axes[1].lines if ln.get_color() == "tab:green"]
    assert len(green) == 2 and not [ln for ln in axes[0].lines if ln.get_color() == "tab:green"]
    # the two components and speed, broken at the segment change (t = 400 s)
    speed = next(ln for ln in axes[0].lines if ln.get_label() == "speed")
    assert np.isnan(np.asarray(speed.get_ydata(), float)[400])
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


def test_trajectory_figure_file(tmp_path):
    out = save_trajectory_figure(_table(), tmp_path / "trajectory.png", frame=FRAME, title="t")
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
