"""``driftproc noise``: GPS position-error analysis of stationary tests (paper section 4)."""

from __future__ import annotations

import datetime as _dt
import json
import logging
from pathlib import Path

import click

from driftproc.cli.options import config_opt, handle_errors, nonneg, overwrite_opt, positive
from driftproc.io.stagefile import jsonable

log = logging.getLogger(__name__)

#: files written into OUTDIR
OUTPUT_FILES = ("noise.json", "fig8_scatter.png", "fig9_spectra.png")
#: written too when the stationary log carries Doppler velocity fields
DOPPLER_FIGURE = "doppler_spectra.png"


def _fraction(ctx, param, value):
    if value is not None and not (0 < value < 1 or (param.name == "static_hold_fraction" and value == 1)):
        raise click.BadParameter(f"must lie between 0 and 1, got {value!r}", ctx=ctx, param=param)
    return value


def _umask_permissions(paths) -> None:
    """Give outputs the usual permissions (atomic writes create 0600 temporary files)."""
    import os

    mask = os.umask(0)
    os.umask(mask)
    for p in paths:
        try:
            os.chmod(p, 0o666 & ~mask)
        except OSError:
            pass


def _fmt(v, spec=".3g", unit=""):
    if v is None:
        return "n/a"
    return f"{v:{spec}}{unit}"


def format_report(rep: dict) -> str:
    """Readable text of a noise report."""
    ve, vv = rep["velocity_error_std_m_s"], rep["velocity_error_std_unfiltered_m_s"]
    lines = [
        "GPS position-error analysis (Johnson & Pattiaratchi 2004, section 4)",
        f"  receivers          {rep['n_receivers']} ({', '.join(rep['receiver_ids'])})",
        f"  fixes used         {rep['n_fixes']} of {rep['checks']['n_rows']} records, "
        f"{rep['duration_s']:.0f} s, every {rep['sampling_interval_s']:g} s",
    ]
    if rep.get("mean_easting_m") is not None:
        lines.append(f"  mean position      E {rep['mean_easting_m']:.2f} m, N {rep['mean_northing_m']:.2f} m"
                     + (f" (lat {rep['mean_lat_deg']:.6f}, lon {rep['mean_lon_deg']:.6f})"
                        if rep.get("mean_lat_deg") is not None else ""))
    lines += [
        f"  std                E {rep['std_easting_m']:.3f} m, N {rep['std_northing_m']:.3f} m",
        f"  95 % radius        E {rep['r95_easting_m']:.3f} m, N {rep['r95_northing_m']:.3f} m, "
        f"2-D {rep['r95_m']:.3f} m",
        f"  CEP50 / DRMS / 2DRMS  {rep['cep50_m']:.3f} / {rep['drms_m']:.3f} / {rep['twodrms_m']:.3f} m",
        f"  quantisation       {rep['quantisation_resolution_arcmin']:g}' = "
        f"E {_fmt(rep['quantisation_easting_m'])} m, N {_fmt(rep['quantisation_northing_m'])} m"
        + (f"; data logged to {rep['detected_resolution_arcmin']:g}' "
           f"(E {_fmt(rep['detected_quantisation_easting_m'])} m, "
           f"N {_fmt(rep['detected_quantisation_northing_m'])} m)"
           if rep.get("detected_resolution_arcmin") else ""),
        f"  Welch              Hann, {rep['welch']['segment_s']:g} s segments, 50 % overlap, "
        f"{rep['welch']['n_segments']} segments in {rep['welch']['n_runs']} run(s), "
        f"{rep['welch']['dof']:.0f} dof, {100 * rep['welch']['confidence']:.0f} % intervals",
    ]
    if rep.get("cutoff_easting_hz") is not None or rep.get("cutoff_northing_hz") is not None:
        lines.append(f"  SNR cutoff         E {_fmt(rep['cutoff_easting_hz'], '.4g')} Hz, "
                     f"N {_fmt(rep['cutoff_northing_hz'], '.4g')} Hz (threshold {rep['threshold']:g})")
    lines += [
        f"  cutoff             {_fmt(rep['cutoff_hz'], '.4g')} Hz ({rep['cutoff_source']})",
        f"  velocity error     E {ve['easting']:.4f} m/s, N {ve['northing']:.4f} m/s after a "
        f"zero-phase order-{rep['filter']['order']} Butterworth at "
        f"{_fmt(rep['filter']['cutoff_hz'], '.4g')} Hz "
        f"(unfiltered E {vv['easting']:.4f}, N {vv['northing']:.4f} m/s)",
    ]
    al = rep["allan"]
    if len(al.get("tau_s", [])):
        import numpy as np

        i = int(np.nanargmin(np.asarray(al["adev_easting_m"]) + np.asarray(al["adev_northing_m"])))
        lines.append(f"  Allan deviation    at tau = {al['tau_s'][0]:g} s: E {al['adev_easting_m'][0]:.3f}, "
                     f"N {al['adev_northing_m'][0]:.3f} m; minimum at tau = {al['tau_s'][i]:g} s: "
                     f"E {al['adev_easting_m'][i]:.3f}, N {al['adev_northing_m'][i]:.3f} m")
    dp = rep.get("doppler")
    if dp:
        unf = dp["velocity_error_std_unfiltered_m_s"]
        du, pu = unf["doppler"], unf["positions"]
        fx = dp.get("crossover_hz")
        lines += [
            f"  Doppler velocity   {dp['n_samples']} samples; bias E {dp['mean_east_m_s']:+.3f}, "
            f"N {dp['mean_north_m_s']:+.3f} m/s; std E {dp['std_east_m_s']:.3f}, "
            f"N {dp['std_north_m_s']:.3f} m/s; "
            f"rms speed {dp['rms_speed_m_s']:.3f} m/s",
            f"  velocity error     unfiltered: Doppler E {du['east']:.3f}, N {du['north']:.3f} m/s "
            "(measured); "
            f"positions E {pu['east']:.3f}, N {pu['north']:.3f} m/s (predicted from the position error)",
            "  crossover          " + (f"{fx:.3g} Hz (Doppler error below the positions' above it; "
                                      "`velocity --source fused --crossover-hz`)" if fx else
                                      f"below {dp['crossover_below_hz']:.3g} Hz (Doppler error the smaller "
                                      "at every resolved frequency)"
                                      if dp.get("crossover_below_hz") else "n/a"),
        ]
        if dp.get("cutoff_doppler_hz") is not None:
            lines.append(f"  Doppler cutoff     {dp['cutoff_doppler_hz']:.4g} Hz (deployment velocity SNR "
                         f"{rep['threshold']:g}); positions {_fmt(rep['cutoff_hz'], '.4g')} Hz")
    if rep["warnings"]:
        lines.append(f"  warnings           {len(rep['warnings'])}: "
                     + ", ".join(dict.fromkeys(w["code"] for w in rep["warnings"])))
    return "\n".join(lines)


@click.command(name="noise")
@click.argument("stationary_logs", nargs=-1, required=True, type=click.Path(exists=True))
@click.option("-o", "--output", "output", required=True, type=click.Path(file_okay=False),
              help="Output folder for noise.json, fig8_scatter.png and fig9_spectra.png.")
@click.option("--deployment", type=click.Path(exists=True, dir_okay=False), default=None,
              help="Ingest or gaps stage file of a deployment: its displacement spectrum gives the SNR "
                   "and cutoff.")
@click.option("--threshold", type=float, default=1.0, show_default=True, callback=positive,
              help="Velocity SNR below which a frequency is not resolved.")
@click.option("--segment-s", type=float, default=256.0, show_default=True, callback=positive,
              help="Welch segment length (s).")
@click.option("--confidence", type=float, default=0.95, show_default=True, callback=_fraction,
              help="Confidence level of the spectral intervals.")
@click.option("--max-fill-s", type=float, default=10.0, show_default=True, callback=nonneg,
              help="Gaps up to this long (s) are interpolated; longer ones split the record.")
@click.option("--outlier-mad", type=float, default=8.0, show_default=True, callback=nonneg,
              help="Outlier threshold in scaled MADs from the median (0: off).")
@click.option("--static-hold-fraction", type=float, default=0.5, show_default=True, callback=_fraction,
              help="Warn of static hold above this fraction of repeated positions.")
@click.option("--min-frequency-hz", type=float, default=0.005, show_default=True, callback=positive,
              help="Lowest frequency the spectra should resolve (Hz).")
@click.option("--min-cycles", type=float, default=10.0, show_default=True, callback=positive,
              help="Warn when the longest run is shorter than this many periods of --min-frequency-hz.")
@click.option("--resolution-arcmin", type=float, default=1e-4, show_default=True, callback=positive,
              help="Datalogger resolution of lat/lon (minutes of arc).")
@click.option("--filter-order", type=click.IntRange(min=1), default=5, show_default=True,
              help="Order of the zero-phase Butterworth the processed data get.")
@click.option("--fallback-cutoff-hz", type=float, default=0.05, show_default=True, callback=positive,
              help="Cutoff reported without --deployment (Hz).")
@click.option("--acceleration-stencil", type=click.Choice(["paper", "three_point"]), default="paper",
              show_default=True,
              help="FDE coefficient for the acceleration SNR: eq. 44 or the eq. 42 stencil.")
@click.option("--cutoff-axis", type=click.Choice(["min", "easting", "northing"]), default="min",
              show_default=True, help="Axis whose SNR cutoff is cutoff_hz (min: the lower of the two).")
@click.option("--format", "fmt", type=click.Choice(["auto", "nmea", "csv", "gpx", "ubx"]), default="auto",
              show_default=True, help="Format of raw stationary logs.")
@click.option("--date", default=None, help="UTC date (YYYY-MM-DD) for NMEA logs without RMC/ZDA.")
@config_opt
@overwrite_opt
@click.pass_context
@handle_errors
def noise(ctx, stationary_logs, output, deployment, threshold, segment_s, confidence, max_fill_s,
          outlier_mad, static_hold_fraction, min_frequency_hz, min_cycles, resolution_arcmin,
          filter_order, fallback_cutoff_hz, acceleration_stencil, cutoff_axis, fmt, date, config,
          overwrite):
    """GPS error analysis of stationary tests (paper section 4, Figs. 8-9).

    STATIONARY_LOG... are raw logs of a receiver left still (any format ingest
    reads) or ingested Parquet stage files.  Writes OUTDIR/noise.json (the
    cutoff_hz and velocity_error_std_m_s that `driftproc filter --cutoff-hz auto`
    and `driftproc velocity --noise-report` read), fig8_scatter.png and
    fig9_spectra.png, and prints a report.  Raw logs use the config's [ingest]
    table.
    """
    import pandas as pd

    from driftproc.analysis.noise import NoiseParams, analyse_stationary
    from driftproc.io.stagefile import atomic_write, check_output_path, provenance_record, read_stage
    from driftproc.plots.noise import plot_doppler, plot_scatter, plot_spectra

    params = NoiseParams(
        threshold=threshold, segment_s=segment_s, confidence=confidence, max_fill_s=max_fill_s,
        outlier_mad=outlier_mad, static_hold_fraction=static_hold_fraction,
        min_frequency_hz=min_frequency_hz, min_cycles=min_cycles, resolution_arcmin=resolution_arcmin,
        filter_order=filter_order, fallback_cutoff_hz=fallback_cutoff_hz,
        acceleration_stencil=acceleration_stencil, cutoff_axis=cutoff_axis,
    )
    outdir = Path(output)
    targets = [outdir / name for name in OUTPUT_FILES]
    for t in targets:
        check_output_path(t, overwrite, list(stationary_logs) + ([deployment] if deployment else []))

    parquet = [p for p in stationary_logs if Path(p).suffix.lower() in (".parquet", ".pq")]
    raw = [p for p in stationary_logs if p not in parquet]
    tables = []
    epsgs = set()
    for p in parquet:
        df, meta = read_stage(p, requires="ingest")
        tables.append(df)
        epsgs.add(meta.crs_epsg)
    if raw:
        from driftproc.stages.ingest import IngestConfig
        from driftproc.stages.ingest import ingest as run_ingest

        cfg = dict((ctx.meta.get("driftproc_config") or {}).get("ingest", {}) or {})
        # a stationary test is not a deployment: no windows, no spike QC (the analysis judges outliers)
        cfg.update(window="none", deployments=None, spikes=False)
        icfg = IngestConfig.from_dict(cfg, source=str(config or "config"))
        res = run_ingest(raw, fmt=fmt, config=icfg, date=date)
        for f, msg in res.errors:
            log.warning("%s: not read: %s", f, msg)
        tables.append(res.track)
        epsgs.add(res.meta.crs_epsg)
    track = pd.concat(tables, ignore_index=True) if len(tables) > 1 else tables[0]
    dep = None
    if deployment:
        # the signal spectrum must be of unfiltered positions (an ingest or gaps file)
        dep, _ = read_stage(deployment, requires="ingest", before="surfing")

    rep = analyse_stationary(track, deployment=dep, params=params)
    doppler_png = outdir / DOPPLER_FIGURE
    if rep.get("doppler") and outdir.exists():
        check_output_path(doppler_png, overwrite, list(stationary_logs))
    for w in rep["warnings"]:
        log.warning("%s", w["message"])

    outdir.mkdir(parents=True, exist_ok=True)
    plot_scatter(rep, targets[1])
    plot_spectra(rep, targets[2])
    if rep.get("doppler"):
        plot_doppler(rep, doppler_png)
    rec = provenance_record(
        "noise", params.to_dict(), inputs=list(stationary_logs) + ([deployment] if deployment else []),
        summary={"n_fixes": rep["n_fixes"], "cutoff_hz": rep["cutoff_hz"]},
    )
    out = {k: v for k, v in rep.items() if not k.startswith("_")}
    out = {
        "report": "driftproc noise",
        "created": _dt.datetime.now(_dt.UTC).strftime("%Y-%m-%dT%H:%M:%SZ"),
        "stationary_logs": [str(p) for p in stationary_logs],
        "deployment_file": str(deployment) if deployment else None,
        "crs_epsg": sorted(e for e in epsgs if e is not None),
        **out,
        "provenance": rec,
        "figures": {"fig8": OUTPUT_FILES[1], "fig9": OUTPUT_FILES[2],
                    **({"doppler": DOPPLER_FIGURE} if rep.get("doppler") else {})},
    }
    text = json.dumps(jsonable(out), indent=1, allow_nan=False)
    atomic_write(targets[0], lambda f: f.write(text + "\n"), mode="w")
    _umask_permissions(targets)
    click.echo(format_report(rep))
    click.echo(f"wrote {targets[0]}, {targets[1].name}, {targets[2].name}"
               + (f", {DOPPLER_FIGURE}" if rep.get("doppler") else ""))
