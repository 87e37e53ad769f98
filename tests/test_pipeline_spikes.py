"""A run's trajectory figure marks the ingest's spike fixes, and far spikes do not shrink the tracks."""

from __future__ import annotations

import numpy as np

from driftproc.pipeline import _spike_fixes, run_deployment
from driftproc.plots.trajectory import plot_trajectories
from driftproc.schema import Flag


def test_spikes_of_the_ingest_reach_the_figure_and_stay_out_of_its_limits(sample_data, tmp_path):
    d = sample_data / "fieldday"
    cfg = {"ingest": {"deployments": str(d / "deployments.csv")}}
    res = run_deployment([d / "D01.nmea"], tmp_path / "o", config=cfg, figure=False, keep_frames=True)
    track = res.frames["ingest"]
    spikes = _spike_fixes(track)
    flagged = int(np.count_nonzero(track["flag"].to_numpy(np.uint32) & np.uint32(Flag.SPIKE)))
    assert flagged > 0 and len(spikes) == flagged == sum(s["fixes"] for s in res.summary["spikes"] if s["flagged"])
    assert _spike_fixes(track.iloc[:0]) is None
    v = res.frames["velocity"]
    fig = plot_trajectories(v, spikes=spikes, local=False)
    ax = fig.axes[0]
    labels = [t.get_text() for lg in fig.legends for t in lg.get_texts()]
    assert any(t.startswith(f"rejected spike ({flagged}") for t in labels), labels
    # the view is the tracks', not stretched to spikes hundreds of metres off
    e = v["easting"].to_numpy(float)
    span = np.nanmax(e) - np.nanmin(e)
    x0, x1 = sorted(ax.get_xlim())
    far = np.abs(spikes["easting"].to_numpy(float) - np.nanmedian(e)) > 5 * span
    assert far.any()  # the sample has such spikes (else this proves nothing)
    assert x1 - x0 < 4 * span + 200
    assert any("off the view" in t for t in labels)
