"""The run figures drawn from :func:`figure_data` (numpy columns) are the DataFrame's, without pandas.

``driftproc run`` sends its figure worker the figure data instead of the velocity table, so the
worker never imports pandas: these tests hold the two inputs to the same PNG bytes on real
sample runs (several drifters, local frame, surfing marks; spikes and deployment windows) and
draw from a pickled figure data in a fresh interpreter that must end without pandas loaded.
"""

from __future__ import annotations

import json
import os
import pickle
import subprocess
import sys
import textwrap
from pathlib import Path

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
import pytest

import driftproc
from driftproc.plots.data import FigureData, figure_data, utc_ns
from driftproc.plots.timeseries import plot_timeseries, save_timeseries_figure
from driftproc.plots.trajectory import plot_trajectories, save_trajectory_figure
from driftproc.schema import Flag

REPO = Path(__file__).resolve().parents[2]


def _run(inputs: list[Path], config, tmp: Path) -> dict:
    """What ``pipeline._figure_jobs`` gives the figures, from an in-process run (no figure drawn)."""
    from driftproc.pipeline import run_deployment

    res = run_deployment(inputs, tmp, config=config, figure=False)
    fr = res.frames
    marks = fr["gaps"].loc[fr["surfing"]["surfing"].to_numpy(dtype=bool)].assign(surfing=True)
    # the velocity table holds no spike (its rows are gone by then): the ingest table's, with positions
    spikes = fr["ingest"].loc[(fr["ingest"]["flag"].to_numpy() & int(Flag.SPIKE)) != 0]
    summary = json.loads(json.dumps(res.summary, default=str))  # as summary.json holds it
    windows = [(w["drifter"], w["start"], w["end"]) for w in summary["windows"]] or None
    return {"velocity": fr["velocity"], "marks": marks, "spikes": spikes, "windows": windows,
            "frame": res.summary["frame"], "crs_epsg": summary["crs_epsg"],
            "title": f"{len(summary['drifters'])} drifter(s)"}


@pytest.fixture(scope="module")
def runs(sample_data, tmp_path_factory) -> dict:
    fd = sample_data / "fieldday"
    cb = sample_data / "deployments" / "citybeach"
    return {
        # one drifter, UTM frame, spikes rejected, two in-water windows from the sheet
        "fieldday": _run([fd / "D01.nmea"], {"ingest": {"deployments": str(fd / "deployments.csv")}},
                         tmp_path_factory.mktemp("fieldday")),
        # four drifters, the local shore frame, surfing events, windows found alone
        "citybeach": _run([cb], REPO / "configs" / "citybeach.toml", tmp_path_factory.mktemp("cb")),
    }


def _kwargs(r: dict, local: bool) -> tuple[dict, dict]:
    common = {"local": local, "title": r["title"]}
    return ({**common, "frame": r["frame"], "crs_epsg": r["crs_epsg"]}, {**common, "windows": r["windows"]})


@pytest.mark.parametrize(("name", "local"), [("fieldday", True), ("citybeach", True), ("citybeach", False)])
def test_same_png_bytes_from_the_table_and_from_its_figure_data(runs, name, local, tmp_path):
    r = runs[name]
    traj, ts = _kwargs(r, local)
    data = figure_data(r["velocity"], surfing=r["marks"], spikes=r["spikes"])
    assert isinstance(data, FigureData) and len(data) == len(r["velocity"])
    save_trajectory_figure(r["velocity"], tmp_path / "t_df.png", surfing=r["marks"], spikes=r["spikes"], **traj)
    save_trajectory_figure(data, tmp_path / "t_fd.png", **traj)
    save_timeseries_figure(r["velocity"], tmp_path / "s_df.png", **ts)
    save_timeseries_figure(data, tmp_path / "s_fd.png", **ts)
    assert (tmp_path / "t_df.png").read_bytes() == (tmp_path / "t_fd.png").read_bytes()
    assert (tmp_path / "s_df.png").read_bytes() == (tmp_path / "s_fd.png").read_bytes()


def test_the_sample_runs_draw_what_the_comparison_needs(runs):
    """The byte comparison covers several drifters, surfing marks, spikes and windows."""
    fd, cb = runs["fieldday"], runs["citybeach"]
    assert fd["windows"] and cb["windows"] and "+00:00" in fd["windows"][0][1]
    for r, markers in ((fd, {"+"}), (cb, {"x"})):
        fig = plot_trajectories(figure_data(r["velocity"], surfing=r["marks"], spikes=r["spikes"]),
                                frame=r["frame"], crs_epsg=r["crs_epsg"])
        assert markers <= {ln.get_marker() for ln in fig.axes[0].lines}
        plt.close(fig)
    assert len(figure_data(cb["velocity"]).names) == 4
    fig = plot_timeseries(figure_data(fd["velocity"]), windows=fd["windows"])
    assert [c for c in fig.axes[0].collections if isinstance(c, matplotlib.collections.LineCollection)]
    plt.close(fig)


def test_figure_data_is_the_columns_drawn_as_views(runs):
    df = runs["citybeach"]["velocity"]
    data = figure_data(df)
    for c in ("x", "easting", "easting_raw", "speed", "u_cross", "rejected", "edge", "segment", "flag"):
        assert np.shares_memory(data[c], df[c].to_numpy()), c
    assert np.shares_memory(data["time"], df["time"].array.asi8)
    np.testing.assert_array_equal(data["time"], pd.DatetimeIndex(df["time"]).as_unit("ns").asi8)
    assert data["time"].dtype == np.int64 and data.names == ("D01", "D02", "D03", "D04")
    np.testing.assert_array_equal(np.asarray(data.names)[data.codes], df["drifter"].to_numpy(dtype=str))
    assert "lat" not in data and "drifter" not in data  # only what is drawn
    assert figure_data(data) is data


def test_spikes_and_marks_given_either_way_draw_the_same(runs, tmp_path):
    df = runs["citybeach"]["velocity"]
    spikes = np.zeros(len(df), bool)
    spikes[[50, 700, 5000]] = True
    marks = runs["citybeach"]["marks"]
    as_arrays = {c: marks[c].to_numpy() for c in ("x", "y", "surfing")}
    paths = [save_trajectory_figure(table, tmp_path / f"t{i}.png", **kw) for i, (table, kw) in enumerate([
        (df, {"spikes": spikes, "surfing": marks}),
        (figure_data(df, surfing=marks, spikes=spikes), {}),
        (figure_data(df), {"spikes": spikes, "surfing": as_arrays}),
    ])]
    assert paths[0].read_bytes() == paths[1].read_bytes() == paths[2].read_bytes()
    fig = plot_trajectories(figure_data(df, spikes=df.loc[spikes]))
    assert "rejected spike (3)" in [t.get_text() for t in fig.legends[0].get_texts()]
    plt.close(fig)
    with pytest.raises(ValueError, match="spikes mask has 3 values"):
        figure_data(df, spikes=np.ones(3, bool))


def test_windows_with_offsets_are_read_as_pandas_reads_them(runs, tmp_path):
    for s in ["2024-03-01T00:21:00+00:00", "2024-03-01T08:21:00+08:00", "2024-02-29T20:51:00-0330",
              "2024-03-01T00:21:00Z", "2024-03-01 00:21:00", "2024-03-01T00:21:00.123456789+00:00", "2024-03-01"]:
        ts = pd.Timestamp(s)
        assert utc_ns(s) == (ts.tz_localize("UTC") if ts.tzinfo is None else ts.tz_convert("UTC")).value, s
    assert utc_ns(pd.Timestamp("2024-03-01T08:21:00+08:00")) == utc_ns(np.datetime64("2024-03-01T00:21"))
    with pytest.raises(ValueError, match="not a time"):
        utc_ns("2024-13-01")
    df = runs["fieldday"]["velocity"]
    utc = [("D01", "2024-03-01T00:23:00+00:00", "2024-03-01T00:35:00Z")]
    perth = [("D01", "2024-03-01T08:23:00+08:00", "2024-03-01T08:35:00+0800")]
    a = save_timeseries_figure(df, tmp_path / "a.png", windows=utc)
    b = save_timeseries_figure(figure_data(df), tmp_path / "b.png", windows=perth)
    assert a.read_bytes() == b.read_bytes()


def test_a_pickled_figure_data_draws_in_a_fresh_process_without_pandas(runs, tmp_path):
    r = runs["fieldday"]
    traj, ts = _kwargs(r, True)
    data = figure_data(r["velocity"], surfing=r["marks"], spikes=r["spikes"])
    (tmp_path / "job.pkl").write_bytes(pickle.dumps((data, traj, ts)))
    save_trajectory_figure(r["velocity"], tmp_path / "t_df.png", surfing=r["marks"], spikes=r["spikes"], **traj)
    save_timeseries_figure(r["velocity"], tmp_path / "s_df.png", **ts)
    code = textwrap.dedent(f"""
        import pickle, sys
        from driftproc.plots.timeseries import save_timeseries_figure
        from driftproc.plots.trajectory import save_trajectory_figure
        assert "pandas" not in sys.modules, "importing the figures"
        data, traj, ts = pickle.loads(open({str(tmp_path / "job.pkl")!r}, "rb").read())
        assert "pandas" not in sys.modules, "unpickling the figure data"
        save_trajectory_figure(data, {str(tmp_path / "t_fd.png")!r}, **traj)
        save_timeseries_figure(data, {str(tmp_path / "s_fd.png")!r}, **ts)
        print("pandas" in sys.modules)
    """)
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(Path(driftproc.__file__).parents[1]),
                                                       os.environ.get("PYTHONPATH", "")])}
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "False"
    assert (tmp_path / "t_df.png").read_bytes() == (tmp_path / "t_fd.png").read_bytes()
    assert (tmp_path / "s_df.png").read_bytes() == (tmp_path / "s_fd.png").read_bytes()
