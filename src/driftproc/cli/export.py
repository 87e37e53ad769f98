"""``driftproc export``: a stage file to CSV, CF/ACDD NetCDF, GeoJSON or GeoParquet."""

from __future__ import annotations

import logging
import os

import click

from driftproc.cli.options import config_opt, handle_errors, overwrite_opt

__all__ = ["export"]

log = logging.getLogger(__name__)


def _attr_pairs(ctx, param, value):
    """Click callback: ``KEY=VALUE`` strings to a dict (the last one of a key wins)."""
    out = {}
    for item in value or ():
        key, sep, val = item.partition("=")
        if not sep or not key.strip():
            raise click.BadParameter(f"expected KEY=VALUE, got {item!r}", ctx=ctx, param=param)
        out[key.strip()] = val
    return out


@click.command(name="export")
@click.argument("input", type=click.Path(exists=True, dir_okay=False))
@click.option("-o", "--output", required=True, type=click.Path(dir_okay=False),
              help="Output file: .csv, .nc (CF-1.11/ACDD-1.3 trajectories), .geojson or .geoparquet.")
@click.option("--format", "fmt", type=click.Choice(["csv", "netcdf", "geojson", "geoparquet"]), default=None,
              help="Output format (default: from the output's suffix).")
@click.option("--layout", type=click.Choice(["contiguous", "incomplete"]), default="contiguous",
              show_default=True,
              help="NetCDF layout: contiguous ragged array (clouddrift, GDP) or incomplete "
                   "multidimensional array (TrajAn, OpenDrift).")
@click.option("--geometry", type=click.Choice(["points", "lines"]), default="points", show_default=True,
              help="GeoParquet geometry: one Point per sample (all columns) or one LineString per segment.")
@click.option("--attr", "attributes", multiple=True, callback=_attr_pairs, metavar="KEY=VALUE",
              help="NetCDF global attribute (repeatable), e.g. --attr creator_name='A. Person'; "
                   "also read from the config's [export.attributes] table.")
@config_opt
@overwrite_opt
@click.pass_context
@handle_errors
def export(ctx, input, output, fmt, layout, geometry, attributes, config, overwrite):
    """Export a stage file to CSV, CF-conventions NetCDF, GeoJSON or GeoParquet.

    NetCDF follows CF-1.11 and ACDD-1.3 (the IOOS compliance checker accepts
    it): the contiguous ragged array of the Global Drifter Program and
    clouddrift (dimensions traj and obs, variable rowsize) or, with
    --layout incomplete, the padded (trajectory, obs) arrays TrajAn reads.
    Who made the data (creator_name, license, ...) only you know: give it
    with --attr or [export.attributes].  GeoJSON has one LineString per drifter
    segment with a time per vertex.  See docs/export.md.
    """
    from driftproc.io.export import FORMATS, USER_ATTRIBUTES
    from driftproc.io.export import export as do_export
    from driftproc.io.stagefile import check_output_path, read_stage

    if fmt is None:
        suffix = os.path.splitext(output)[1].lower()
        if suffix not in FORMATS:
            raise click.BadParameter(
                f"cannot tell the format from {output!r}; use a .csv, .nc, .geojson or .geoparquet name "
                "or --format",
                param_hint="-o/--output",
            )
        fmt = FORMATS[suffix]
    table = ctx.meta.get("driftproc_config_table", {}) or {}
    attrs = {str(k): (v if isinstance(v, int | float) else str(v))
             for k, v in (table.get("attributes") or {}).items()}
    attrs.update(attributes)  # the command line wins
    check_output_path(output, overwrite, [input])
    df, meta = read_stage(input)
    if fmt == "netcdf":
        missing = [k for k in USER_ATTRIBUTES if k not in attrs]
        if missing:
            log.warning("%s: ACDD attributes only you can give are not set: %s (use --attr KEY=VALUE)",
                        output, ", ".join(missing))
    do_export(df, output, meta=meta, fmt=fmt, overwrite=overwrite, layout=layout, geometry=geometry,
              attributes=attrs)
    click.echo(f"wrote {output} ({len(df)} rows, {df['drifter'].nunique()} drifter(s))")


export.config_subtables = ("attributes",)  # type: ignore[attr-defined]
