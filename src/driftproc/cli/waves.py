"""``driftproc waves``: wave statistics from drifter velocities (after SWIFT-codes GPSwaves.m)."""

from __future__ import annotations

import datetime as _dt
import json
import logging
from pathlib import Path

import click

from driftproc.cli.options import config_opt, handle_errors, nonneg, overwrite_opt, positive

log = logging.getLogger(__name__)

#: files written into OUTDIR
OUTPUT_FILES = ("waves.csv", "waves.json", "wave_spectra.png")


def _fmt(v, spec):
    try:
        return format(float(v), spec) if v == v else "-"
    except (TypeError, ValueError):
        return "-"


def format_table(bursts) -> str:
    """Readable table of the burst statistics (columns named as in waves.csv)."""
    from driftproc.textfmt import format_table as _table

    rows = []
    for r in bursts.itertuples(index=False):
        start = r.start.strftime("%Y-%m-%d %H:%M:%S") if r.start == r.start else "-"
        rows.append([r.drifter, start, _fmt(r.hs_m, ".3f"), _fmt(r.tp_s, ".2f"), _fmt(r.te_s, ".2f"),
                     _fmt(r.dir_deg, ".0f"), _fmt(r.spread_deg, ".0f"), _fmt(r.fs_hz, ".3g"), r.quality])
    return _table(["drifter", "start (UTC)", "hs_m", "tp_s", "te_s", "dir_deg", "spread_deg", "fs_hz",
                   "quality"], rows, align="<<>>>>>><")


def _track(path):
    """The gridded track of ``path``: a stage file past gaps as it is, or a raw log through ingest and gaps."""
    from driftproc.io.stagefile import read_stage

    with open(path, "rb") as f:
        is_parquet = f.read(4) == b"PAR1"
    if is_parquet:
        return read_stage(path, requires="gaps")
    from driftproc.stages.chain import process
    from driftproc.stages.ingest import ingest

    res = ingest([path])
    for p, msg in res.errors:
        log.error("%s: %s", p, msg)
    res.require_usable()
    out = process(res.track, meta=res.meta, stages=("gaps",))
    return out["gaps"], out.meta["gaps"]


@click.command(name="waves")
@click.argument("input", type=click.Path(exists=True, dir_okay=False))
@click.option("-o", "--output", "output", required=True, type=click.Path(file_okay=False),
              help="Output folder for waves.csv, waves.json and wave_spectra.png.")
@click.option("--depth-m", type=float, default=None, callback=positive,
              help="Water depth (m) for the finite-depth transfer from velocity to elevation (required).")
@click.option("--deep-water", is_flag=True, default=False,
              help="Use the deep-water transfer instead of --depth-m (GPSwaves' assumption; "
                   "wrong in a surfzone).")
@click.option("--source", type=click.Choice(["doppler", "positions"]), default="doppler", show_default=True,
              help="Receiver Doppler velocity, or differenced raw positions (for comparison).")
@click.option("--vertical", type=click.Choice(["none", "alt", "vel_d"]), default="none", show_default=True,
              help="Vertical for a1, b1 and an unambiguous direction: the GPS altitude, or the receiver's "
                   "down velocity (vel_d).")
@click.option("--burst-s", type=float, default=512.0, show_default=True, callback=positive,
              help="Burst length (s).")
@click.option("--window-s", type=float, default=256.0, show_default=True, callback=positive,
              help="Spectral window (s), 75 % overlap.")
@click.option("--merge", type=click.IntRange(1, 99), default=3, show_default=True,
              help="Fourier bins merged into one band (odd).")
@click.option("--f-min-hz", type=float, default=0.05, show_default=True, callback=nonneg,
              help="Lowest frequency of the bulk statistics (Hz).")
@click.option("--f-max-hz", type=float, default=0.5, show_default=True, callback=positive,
              help="Highest frequency of the bulk statistics (Hz).")
@click.option("--max-filled-fraction", type=click.FloatRange(0, 1), default=0.05, show_default=True,
              help="Bursts with more gap-filled or rejected samples are flagged gappy.")
@click.option("--shore-normal-deg", type=float, default=None,
              help="Onshore bearing (deg clockwise from north) to resolve the direction without --vertical; "
                   "default: the stage file's local frame.")
@config_opt
@overwrite_opt
@handle_errors
def waves(input, output, depth_m, deep_water, source, vertical, burst_s, window_s, merge, f_min_hz, f_max_hz,
          max_filled_fraction, shore_normal_deg, config, overwrite):
    """Wave height, periods and direction per drifter and burst (SWIFT GPSwaves method).

    INPUT is a raw log (ingested and put on its time grid here, as `driftproc
    ingest` and `driftproc gaps` would with their defaults) or the output of
    `driftproc gaps` (or surfing, filter, velocity), with the receiver's Doppler
    velocity (RMC speed/course or UBX velN/velE).  Writes
    OUTDIR/waves.csv, waves.json (with the spectra) and wave_spectra.png.
    """
    from driftproc.analysis.waves import waves_from_track
    from driftproc.errors import OutputError
    from driftproc.io.stagefile import (
        atomic_write,
        check_output_path,
        jsonable,
        provenance_record,
    )
    from driftproc.plots.waves import plot_wave_spectra

    if depth_m is None and not deep_water:
        raise click.UsageError("waves needs the water depth: give --depth-m (or --deep-water where the water "
                               "is deep; the deep-water transfer is wrong in a surfzone)")
    if depth_m is not None and deep_water:
        raise click.UsageError("give --depth-m or --deep-water, not both")
    outdir = Path(output)
    targets = [outdir / name for name in OUTPUT_FILES]
    if outdir.exists():  # check_output_path creates a missing folder; nothing is made before the analysis
        for t in targets:
            check_output_path(t, overwrite, [input])
    df, meta = _track(input)
    if shore_normal_deg is None and meta.frame and meta.frame.get("shore_normal_deg") is not None:
        shore_normal_deg = float(meta.frame["shore_normal_deg"])
    params = dict(depth_m=depth_m, deep_water=deep_water, source=source, vertical=vertical, burst_s=burst_s,
                  window_s=window_s, merge=merge, f_min_hz=f_min_hz, f_max_hz=f_max_hz,
                  max_filled_fraction=max_filled_fraction, shore_normal_deg=shore_normal_deg)
    res = waves_from_track(df, **params)  # every check before anything is written
    for d, r in res.report["velocity_fields"].items():
        rate = f" at {r['rate_hz']:.3g} Hz" if r.get("rate_hz") else ""
        log.info("%s: receiver velocity %s%s", d, ", ".join(r["fields"]) or "none", rate)
    rec = provenance_record("waves", params, inputs=[input], summary={"n_bursts": res.report["n_bursts"]})
    bursts = res.bursts.copy()
    csv = bursts.copy()
    for c in ("start", "end"):
        csv[c] = [t.isoformat() if t == t else "" for t in csv[c]]
    text_csv = csv.to_csv(index=False, float_format="%.6g", na_rep="")
    out = {
        "report": "driftproc waves",
        "created": _dt.datetime.now(_dt.UTC).strftime("%Y-%m-%dT%H:%M:%SZ"),
        "input": str(input),
        "parameters": res.report,
        "bursts": csv.to_dict(orient="records"),
        "spectra": res.spectra,
        "provenance": rec,
        "figure": OUTPUT_FILES[2],
    }
    text_json = json.dumps(jsonable(out), indent=1, allow_nan=False)
    try:
        outdir.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise OutputError(f"{outdir}: cannot create the output folder: {e.strerror or e}") from None
    plot_wave_spectra(res.spectra, targets[2])
    atomic_write(targets[1], lambda f: f.write(text_json + "\n"), mode="w")
    atomic_write(targets[0], lambda f: f.write(text_csv), mode="w")
    click.echo(format_table(bursts))
    click.echo(f"wrote {targets[0]}, {targets[1].name}, {targets[2].name}")
