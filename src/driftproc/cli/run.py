"""``driftproc run``: the whole chain, ingest to velocity, into one folder.

A thin command over :func:`driftproc.pipeline.run_deployment` (which documents
what is written, the atomic writes and the resume marker).  Parameters come
from the ``[ingest]``, ``[gaps]``, ``[surfing]``, ``[filter]``, ``[velocity]``
and ``[run]`` tables of ``--config``; an unknown table or key is an error that
names it (exit 2).
"""

from __future__ import annotations

import logging
import sys

import click

from driftproc.cli.options import UsageLineError, config_opt, handle_errors, overwrite_opt

log = logging.getLogger(__name__)

__all__ = ["run", "RUN_TABLES", "ingest_overrides", "table_overrides"]

#: the config tables `driftproc run` reads (as the pipeline does; restated to keep start-up lean)
RUN_TABLES = ("ingest", "gaps", "surfing", "filter", "velocity", "run")

deployments_opt = click.option(
    "--deployments", type=click.Path(exists=True, dir_okay=False), default=None,
    help="Deployment sheet (CSV drifter,deployed,recovered): fixes outside its windows are rejected as "
         "OUT_OF_WATER (default: [ingest] deployments).")
window_opt = click.option(
    "--window", type=click.Choice(["auto", "none"]), default=None,
    help="Drifters without a sheet row: detect the in-water windows (auto) or keep every fix (none) "
         "(default: [ingest] window, else auto).")
format_opt = click.option("--format", "format", type=click.Choice(["auto", "nmea", "csv", "gpx", "ubx"]),
                          default=None, help="Input format (default: [ingest] format, else detected from content).")


def table_overrides(cfg: dict, table: str, **flags) -> dict:
    """``cfg`` with the command-line flags given (not None) put into its ``[table]`` (flags win)."""
    given = {k: v for k, v in flags.items() if v is not None}
    if not given:
        return cfg
    t = cfg.get(table, {})
    return {**cfg, table: {**(t if isinstance(t, dict) else {}), **given}}


def ingest_overrides(cfg: dict, **flags) -> dict:
    """``cfg`` with the command-line ingest flags given (not None) put into its ``[ingest]`` table."""
    return table_overrides(cfg, "ingest", **flags)


class _Progress:
    """A tqdm bar over the run's steps, on a terminal only."""

    def __init__(self, total, enabled):
        self.bar = None
        if enabled:
            from tqdm import tqdm

            # no monitor thread (it only unsticks bars that stall): the run forks its figure
            # worker only from a single-threaded process
            tqdm.monitor_interval = 0
            self.bar = tqdm(total=total, desc="driftproc run", unit="step", file=sys.stderr, leave=False)

    def __call__(self, name):
        if self.bar is not None:
            self.bar.set_postfix_str(name)
            self.bar.update(1)

    def close(self):
        if self.bar is not None:
            self.bar.close()


@click.command(name="run")
@click.argument("inputs", nargs=-1, required=True, type=click.Path(exists=True))
@click.option("-o", "--output", "output", required=True, type=click.Path(file_okay=False),
              help="Output folder (created if needed).")
@format_opt
@deployments_opt
@window_opt
@click.option("--figure/--no-figure", default=True, show_default=True,
              help="Write trajectory.png and timeseries.png.")
@click.option("--local/--utm", "local_frame", default=True, show_default=True,
              help="Draw the figure in the local frame when one is configured, else UTM.")
@click.option("--source", "velocity_source", type=click.Choice(["positions", "doppler", "fused"]), default=None,
              help="Velocity from differenced positions (paper), the receiver's Doppler velocity, or both fused "
                   "(default: [velocity] source, else positions).")
@click.option("--keep-stages/--no-keep-stages", default=False, show_default=True,
              help="Also write every stage's table (ingest, gaps, surfing, filtered), not only velocity.parquet.")
@click.option("--progress/--no-progress", default=None,
              help="Progress bar on stderr (default: only when stderr is a terminal).")
@config_opt
@overwrite_opt
@click.pass_context
@handle_errors
def run(ctx, inputs, output, format, deployments, window, figure, local_frame, velocity_source, keep_stages,
        progress, config, overwrite):
    """The whole chain, ingest -> gaps -> surfing -> filter -> velocity.

    INPUT... are raw logs or folders of logs.  Writes velocity.parquet,
    summary.txt, summary.json, trajectory.png and timeseries.png into OUTPUT (every stage's
    table too with --keep-stages).  Parameters are read from the config's
    [ingest], [gaps], [surfing], [filter], [velocity] and [run] tables
    (defaults everywhere without --config).
    """
    from driftproc.errors import RunFailed
    from driftproc.pipeline import output_names, run_deployment

    cfg = ctx.meta.get("driftproc_config", {}) or {}
    source = str(config or "config")  # the config callback has checked its top-level tables
    cfg = ingest_overrides(cfg, format=format, deployments=deployments, window=window)
    cfg = table_overrides(cfg, "velocity", source=velocity_source)
    verbosity = (ctx.obj or {}).get("verbosity", 0) if ctx.obj is not None else 0
    if progress is None:
        progress = sys.stderr.isatty() and verbosity >= 0
    bar = _Progress(len(RUN_TABLES) + int(figure), progress)
    try:
        res = run_deployment(inputs, output, config=cfg, config_source=source, overwrite=overwrite,
                             figure=figure, local_frame=local_frame, keep_stages=keep_stages, keep_frames=False,
                             figure_worker=True, on_step=bar)
    except RunFailed as e:
        if e.stage == "config":  # a bad config is a usage error (exit 2), like a bad key in [run]
            raise click.BadParameter(str(e), param_hint="'--config'") from None
        if e.stage == "sheet":  # so is a bad deployment sheet: one line, exit 2, nothing written
            raise UsageLineError(str(e)) from None
        raise
    finally:
        bar.close()
    click.echo(res.text)
    click.echo(f"wrote {len(output_names(figure, keep_stages))} files to {res.outdir}/")
    if res.unreadable:
        click.echo(f"error: {len(res.unreadable)} input file(s) could not be read: "
                   + "; ".join(m for _, m in res.unreadable), err=True)
        ctx.exit(1)


run.config_tables = RUN_TABLES  # type: ignore[attr-defined]
run.config_subtables = ()  # type: ignore[attr-defined]
