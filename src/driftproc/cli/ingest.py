"""``driftproc ingest``: raw logs to a QC'd UTM track table (stage file)."""

from __future__ import annotations

import json
import logging

import click

from driftproc.cli.options import UsageLineError, config_opt, handle_errors, overwrite_opt

log = logging.getLogger(__name__)

INGEST_SUBTABLES = ("drifters", "frame", "csv", "reject", "epsg", "min_valid_date", "max_h_acc_m",
                    "deployments_timezone", "window_params", "spikes", "spike_params")


@click.command(name="ingest")
@click.argument("inputs", nargs=-1, required=True, type=click.Path())
@click.option("-o", "--output", required=True, type=click.Path(dir_okay=False),
              help="Output stage file (Parquet).")
@click.option("--format", "format", type=click.Choice(["auto", "nmea", "csv", "gpx", "ubx"]),
              default="auto", show_default=True, help="Input format; auto detects from content.")
@click.option("--date", default=None, help="UTC date (YYYY-MM-DD) of the first epoch, for NMEA logs without RMC/ZDA.")
@click.option("--checksum", type=click.Choice(["verify", "require", "ignore"]), default="verify",
              show_default=True, help="NMEA checksum policy.")
@click.option("--max-hdop", type=float, default=5.0, show_default=True, help="Flag fixes with HDOP above this.")
@click.option("--min-sats", type=int, default=4, show_default=True, help="Flag fixes with fewer satellites.")
@click.option("--deployments", type=click.Path(dir_okay=False), default=None,
              help="Deployment sheet (CSV drifter,deployed,recovered): fixes outside its windows are "
                   "rejected as OUT_OF_WATER.")
@click.option("--window", type=click.Choice(["auto", "none"]), default="auto", show_default=True,
              help="Without a sheet row: detect the in-water windows automatically, or keep every fix.")
@click.option("--json", "as_json", is_flag=True, help="Print the report as JSON instead of text.")
@config_opt
@overwrite_opt
@click.pass_context
@handle_errors
def ingest(ctx, inputs, output, format, date, checksum, max_hdop, min_sats, deployments, window, as_json,
           config, overwrite):
    """Read raw logs (files or folders) into one track table.

    Each file is one drifter (its stem) unless the config maps it
    ([ingest.drifters]) or the data name drifters.  Fixes outside the
    drifter's in-water windows (a --deployments sheet, or detected
    automatically) and position spikes are flagged and rejected; the windows
    and every cut are reported.  Unreadable files are reported and give exit
    status 1; the other files are still written.  No usable fix at all: exit
    1, nothing written.  A bad sheet: exit 2, nothing written.
    """
    from driftproc.io.sheet import SheetError
    from driftproc.io.stagefile import check_output_path, write_stage_columns
    from driftproc.stages.ingest import IngestConfig, format_report
    from driftproc.stages.ingest import ingest as run_ingest

    table = dict(ctx.meta.get("driftproc_config_table", {}))
    params = {k: v for k, v in table.items() if k in INGEST_SUBTABLES}
    params.update(format=format, date=date, checksum=checksum, max_hdop=max_hdop, min_sats=min_sats,
                  deployments=deployments, window=window)
    cfg = IngestConfig.from_dict(params, source=str(config or "config"))
    check_output_path(output, overwrite, inputs)
    try:
        res = run_ingest(list(inputs), config=cfg)
    except SheetError as e:
        raise UsageLineError(str(e)) from None
    res.require_usable()
    # straight from the numpy columns: pandas is never imported for an NMEA log (0.5-0.65 s)
    write_stage_columns(res.columns, output, meta=res.meta, overwrite=overwrite, inputs=inputs)
    if as_json:
        click.echo(json.dumps({"output": output, "crs_epsg": res.crs_epsg, "files": res.files,
                               "drifters": res.drifters, "windows": res.windows, "cuts": res.cuts,
                               "spikes": res.spikes,
                               "errors": [{"file": f, "error": m} for f, m in res.errors]}, indent=2))
    else:
        click.echo(format_report(res))
        click.echo(f"wrote {output}")
    if res.errors:
        click.echo(f"error: {len(res.errors)} input file(s) could not be read: "
                   + "; ".join(m for _, m in res.errors), err=True)
        ctx.exit(1)


ingest.config_subtables = INGEST_SUBTABLES  # type: ignore[attr-defined]
