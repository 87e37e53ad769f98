"""``driftproc grid``, ``driftproc dispersion``, ``driftproc exits``: what comes after velocities.

Each command reads a velocity stage file, calls one library function of
:mod:`driftproc.analysis` (grid, dispersion, exits) and writes a JSON report (with a
provenance record and the input's processing history) and figures into OUTDIR.
"""

from __future__ import annotations

import datetime as _dt
import json
import logging
from pathlib import Path

import click

from driftproc.cli.options import config_opt, finite, handle_errors, overwrite_opt, positive

__all__ = ["grid", "dispersion", "exits"]

log = logging.getLogger(__name__)

#: columns read from the velocity file
_COLUMNS = ("drifter", "time", "easting", "northing", "x", "y", "u", "v", "u_cross", "u_long", "segment",
            "surfing", "edge", "rejected")
GRID_FILES = ("grid.nc", "grid.json", "grid.png")
DISPERSION_FILES = ("dispersion.json", "dispersion.png", "relative.png")
EXITS_FILES = ("exits.json", "exits.png")


def _prepare(input_path, output, names, overwrite):
    from driftproc.io.stagefile import check_output_path, read_stage

    outdir = Path(output)
    targets = [outdir / n for n in names]
    for t in targets:
        check_output_path(t, overwrite, [input_path])
    from driftproc.io.stagefile import read_meta

    # only the columns the analyses use (a velocity file has ~25)
    have = set(read_meta(input_path).columns) or None
    cols = None
    if have:
        cols = [c for c in _COLUMNS if c in have]
    df, meta = read_stage(input_path, requires="velocity", columns=cols)
    return df, meta, targets


def _report(command, input_path, meta, params, summary, body):
    from driftproc.io.stagefile import jsonable, provenance_record

    rec = provenance_record(command, params, inputs=[input_path], summary=summary)
    out = {
        "report": f"driftproc {command}",
        "created": _dt.datetime.now(_dt.UTC).strftime("%Y-%m-%dT%H:%M:%SZ"),
        "input": str(input_path),
        "crs_epsg": meta.crs_epsg,
        "local_frame": meta.frame,
        **body,
        "provenance": rec,
        "input_history": meta.history,
    }
    return jsonable(out), rec


def _write_json(path, obj):
    from driftproc.io.stagefile import atomic_write

    text = json.dumps(obj, indent=1, allow_nan=False)
    atomic_write(path, lambda f: f.write(text + "\n"), mode="w")


def _filter_record(meta):
    for rec in reversed(meta.history):
        if rec.get("stage") == "filter":
            p = rec.get("parameters", {})
            c = p.get("cutoff_hz_resolved", p.get("cutoff_hz"))
            try:
                return float(c), int(p.get("order", 5))
            except (TypeError, ValueError):
                return None, 5
    return None, 5


def _fmt(v, spec=".3g"):
    return "n/a" if v is None or v != v else f"{v:{spec}}"


# ----------------------------------------------------------------------------- grid
@click.command(name="grid")
@click.argument("input", type=click.Path(exists=True, dir_okay=False))
@click.option("-o", "--output", required=True, type=click.Path(file_okay=False),
              help="Output folder for grid.nc, grid.json and grid.png.")
@click.option("--bin-m", type=float, default=10.0, show_default=True, callback=positive,
              help="Bin side (m); edges at multiples of it.")
@click.option("--frame", type=click.Choice(["utm", "local"]), default="utm", show_default=True,
              help="UTM easting/northing bins or the shore frame (x cross-shore, y longshore).")
@click.option("--window-s", type=float, default=30.0, show_default=True, callback=positive,
              help="Average each visit over time windows this long (s) before averaging (Lilly & "
                   "Perez-Brunius 2021).")
@click.option("--min-visits", type=click.IntRange(min=2), default=3, show_default=True,
              help="Bins with fewer distinct drifter passes are masked.")
@click.option("--drop-edge/--keep-edge", default=False, show_default=True,
              help="Leave out samples within the filter's settling time of a segment end.")
@config_opt
@overwrite_opt
@handle_errors
def grid(input, output, bin_m, frame, window_s, min_visits, drop_edge, config, overwrite):
    """Binned Eulerian mean velocity of a velocity stage file.

    Per bin: mean u, v, their standard deviations and standard errors from the
    visits (distinct drifter passes), sample and visit counts, a mask, and the
    vorticity and divergence of the mean field.  Writes OUTDIR/grid.nc (CF),
    grid.json and grid.png.
    """
    from driftproc.analysis.grid import grid_from_velocity, grid_netcdf_bytes, track_arrays
    from driftproc.io.stagefile import atomic_write
    from driftproc.plots.analysis import plot_grid

    df, meta, targets = _prepare(input, output, GRID_FILES, overwrite)
    res = grid_from_velocity(df, bin_m=bin_m, frame=frame, window_s=window_s, min_visits=min_visits,
                             local_frame=meta.frame, drop_edge=drop_edge)
    body, rec = _report("grid", input, meta, res.parameters, res.summary,
                        {"summary": res.summary, "parameters": res.parameters, "warnings": res.warnings,
                         "files": {"netcdf": GRID_FILES[0], "figure": GRID_FILES[2]}})
    data = grid_netcdf_bytes(res, crs_epsg=meta.crs_epsg, local_frame=meta.frame,
                             provenance={"history": [*meta.history, rec]})
    Path(output).mkdir(parents=True, exist_ok=True)
    atomic_write(targets[0], lambda f: f.write(data))
    _write_json(targets[1], body)
    tr = track_arrays(df, frame=frame, local_frame=meta.frame)
    plot_grid(res, targets[2], tracks=(tr.X[tr.ok], tr.Y[tr.ok]))
    s = res.summary
    click.echo(f"grid: {s['nx']} x {s['ny']} bins of {bin_m:g} m ({frame}), {s['n_bins_unmasked']} of "
               f"{s['n_bins_with_data']} with data have >= {min_visits} visits; {s['n_visits']} visits by "
               f"{s['n_drifters']} drifters; mean speed {_fmt(s['mean_speed_m_s'])} m/s, median SEM u "
               f"{_fmt(s['median_u_sem_m_s'])} v {_fmt(s['median_v_sem_m_s'])} m/s")
    click.echo(f"wrote {targets[0]}, {targets[1].name}, {targets[2].name}")


# ----------------------------------------------------------------------------- dispersion
def _classes(ctx, param, value):
    if value is None:
        return None
    try:
        edges = [float(x) for x in str(value).split(",") if x.strip()]
    except ValueError:
        raise click.BadParameter(f"must be comma-separated numbers (m), got {value!r}", ctx=ctx, param=param) from None
    if len(edges) < 2 or any(b <= a for a, b in zip(edges, edges[1:])) or edges[0] < 0:
        raise click.BadParameter(f"must be >= 2 increasing edges >= 0 (m), got {value!r}", ctx=ctx, param=param)
    return edges


@click.command(name="dispersion")
@click.argument("input", type=click.Path(exists=True, dir_okay=False))
@click.option("-o", "--output", required=True, type=click.Path(file_okay=False),
              help="Output folder for dispersion.json, dispersion.png and relative.png.")
@click.option("--frame", type=click.Choice(["auto", "local", "utm"]), default="auto", show_default=True,
              help="Cross-shore/longshore components (local frame) or easting/northing.")
@click.option("--noise-report", type=click.Path(exists=True, dir_okay=False), default=None,
              help="noise.json of `driftproc noise`: subtract the GPS-noise floor, flag the scales it dominates.")
@click.option("--separation-classes-m", default="0,5,10,20,50,100,200", show_default=True, callback=_classes,
              help="Edges of the initial-separation classes of pairs (m).")
@click.option("--fsle-alpha", type=float, default=2**0.5, show_default=True, callback=positive,
              help="FSLE scale ratio (> 1).")
@click.option("--fsle-delta0-m", type=float, default=1.0, show_default=True, callback=positive,
              help="Smallest FSLE scale (m).")
@click.option("--n-boot", type=click.IntRange(min=10), default=300, show_default=True,
              help="Bootstrap resamples over drifters.")
@click.option("--confidence", type=click.FloatRange(0, 1, min_open=True, max_open=True), default=0.95,
              show_default=True, help="Confidence level of the intervals.")
@click.option("--min-drifters", type=click.IntRange(min=2), default=5, show_default=True,
              help="Fewer drifters at a lag give NaN.")
@click.option("--min-pairs", type=click.IntRange(min=2), default=5, show_default=True,
              help="Fewer pairs in a class give NaN.")
@click.option("--seed", type=int, default=0, show_default=True, help="Seed of the bootstrap.")
@config_opt
@overwrite_opt
@handle_errors
def dispersion(input, output, frame, noise_report, separation_classes_m, fsle_alpha, fsle_delta0_m, n_boot,
               confidence, min_drifters, min_pairs, seed, config, overwrite):
    """Absolute and pair dispersion, diffusivity, T_L and FSLE of a velocity stage file.

    Writes OUTDIR/dispersion.json (``absolute``: per component K, K_ci, T_L,
    T_L_ci and the curves; ``relative``: per initial-separation class the curves
    and the FSLE), dispersion.png and relative.png.
    """
    from driftproc.analysis.dispersion import dispersion_from_velocity
    from driftproc.plots.analysis import plot_dispersion, plot_relative

    if fsle_alpha <= 1:
        raise click.BadParameter(f"must be > 1, got {fsle_alpha!r}", param_hint="--fsle-alpha")
    df, meta, targets = _prepare(input, output, DISPERSION_FILES, overwrite)
    nrep = None
    if noise_report:
        from driftproc.stages.chain import read_noise_report

        nrep = read_noise_report(noise_report)
    fc, order = _filter_record(meta)
    res = dispersion_from_velocity(
        df, frame=frame, local_frame=meta.frame, noise_report=nrep, filter_cutoff_hz=fc, filter_order=order,
        separation_classes_m=separation_classes_m, fsle_alpha=fsle_alpha, fsle_delta0_m=fsle_delta0_m,
        n_boot=n_boot, confidence=confidence, min_drifters=min_drifters, min_pairs=min_pairs, seed=seed)
    params = {**res.parameters, "noise_report": noise_report}
    d = res.to_dict()
    d["parameters"] = params
    small = {c: {k: d["absolute"][c].get(k) for k in ("K", "K_ci", "T_L", "T_L_ci")} for c in d["absolute"]}
    body, _ = _report("dispersion", input, meta, params, small, d)
    Path(output).mkdir(parents=True, exist_ok=True)
    _write_json(targets[0], body)
    plot_dispersion(body, targets[1])
    plot_relative(body, targets[2])
    for c, e in res.absolute.items():
        click.echo(f"{c:12s} K = {_fmt(e['K'])} m^2/s [{_fmt(e['K_ci'][0])}, {_fmt(e['K_ci'][1])}], "
                   f"T_L = {_fmt(e['T_L'])} s [{_fmt(e['T_L_ci'][0])}, {_fmt(e['T_L_ci'][1])}]"
                   + (f"  ({e['reason']})" if e.get("reason") else ""))
    click.echo(f"pairs: {res.relative['n_pairs']}" + (
        f"; GPS noise floor: separation rms {res.relative['noise_separation_rms_m']:.2f} m"
        if res.noise else ""))
    click.echo(f"wrote {targets[0]}, {targets[1].name}, {targets[2].name}")


# ----------------------------------------------------------------------------- exits
@click.command(name="exits")
@click.argument("input", type=click.Path(exists=True, dir_okay=False))
@click.option("-o", "--output", required=True, type=click.Path(file_okay=False),
              help="Output folder for exits.json and exits.png.")
@click.option("--edge-m", type=float, default=None, callback=finite,
              help="Surfzone edge: the line x = -EDGE_M of the shore frame (m offshore of its origin).")
@click.option("--edge-line", type=click.Path(exists=True, dir_okay=False), default=None,
              help="Surfzone edge as a CSV polyline (columns x,y or easting,northing or lon,lat).")
@click.option("--min-outside-s", type=float, default=30.0, show_default=True, callback=positive,
              help="A shorter run seaward of the edge (not at the record's end) is not an exit.")
@click.option("--confidence", type=click.FloatRange(0, 1, min_open=True, max_open=True), default=0.95,
              show_default=True, help="Confidence level of the rate interval and the retention band.")
@click.option("--min-stays", type=click.IntRange(min=1), default=3, show_default=True,
              help="Fewer stays inside give NaN.")
@config_opt
@overwrite_opt
@handle_errors
def exits(input, output, edge_m, edge_line, min_outside_s, confidence, min_stays, config, overwrite):
    """Surfzone exits of a velocity stage file: events, rate per hour, retention.

    Writes OUTDIR/exits.json (n_exits, drifter_hours, exit_rate_per_h,
    exit_rate_ci, the retention curve and every exit) and exits.png.
    """
    import numpy as np

    from driftproc.analysis.exits import exits_from_velocity, read_edge_line
    from driftproc.analysis.grid import track_arrays
    from driftproc.plots.analysis import plot_exits

    if (edge_m is None) == (edge_line is None):
        raise click.UsageError("give the surfzone edge with --edge-m or --edge-line (one of them)")
    df, meta, targets = _prepare(input, output, EXITS_FILES, overwrite)
    line = read_edge_line(edge_line, local_frame=meta.frame, crs_epsg=meta.crs_epsg) if edge_line else None
    res = exits_from_velocity(df, edge_m=edge_m, edge_line=line, local_frame=meta.frame,
                              min_outside_s=min_outside_s, confidence=confidence, min_stays=min_stays)
    params = {**res.parameters, "edge_line": edge_line}
    keys = ("n_exits", "drifter_hours", "exit_rate_per_h", "exit_rate_ci")
    body, _ = _report("exits", input, meta, params, {k: res.summary[k] for k in keys},
                      {**res.to_dict(), "parameters": params})
    Path(output).mkdir(parents=True, exist_ok=True)
    _write_json(targets[0], body)
    tr = track_arrays(df, frame="local", local_frame=meta.frame, drop_surfing=False)
    if line is None:
        yy = tr.Y[tr.pos_ok]
        y0, y1 = (float(yy.min()), float(yy.max())) if yy.size else (0.0, 1.0)
        line = np.array([[-edge_m, y0], [-edge_m, y1]])
    plot_exits(body, targets[1], tracks=(tr.X[tr.pos_ok], tr.Y[tr.pos_ok]), edge=line)
    s = res.summary
    lo, hi = s["exit_rate_ci"]
    click.echo(f"exits: {s['n_exits']} exit(s) in {s['drifter_hours']:.2f} drifter-hours inside "
               f"({s['n_stays']} stays, {s['n_censored']} censored): {_fmt(s['exit_rate_per_h'])} per h "
               f"[{_fmt(lo)}, {_fmt(hi)}] ({100 * confidence:.0f} %)")
    click.echo(f"wrote {targets[0]}, {targets[1].name}")
