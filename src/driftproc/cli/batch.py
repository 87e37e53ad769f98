"""``driftproc batch``: every deployment folder under ROOT through the run chain, on Dask.

Each deployment folder ``ROOT/<dep>`` (a folder that directly holds log files)
is processed as ``driftproc run ROOT/<dep> -o OUTROOT/<dep>`` would, one Dask
task per deployment, on an embedded LocalCluster (one single-threaded worker
process per core) or on the scheduler given by ``--scheduler``.  Up-to-date
deployments are skipped (see :mod:`driftproc.batch`); a failing deployment is
reported in the final table and the others go on; the exit status is 1 when any
failed.  The config's tables are those of ``driftproc run`` plus ``[batch]``
(``scheduler``, ``workers``).
"""

from __future__ import annotations

import logging

import click

from driftproc.cli.options import config_opt, handle_errors, overwrite_opt
from driftproc.cli.run import RUN_TABLES

log = logging.getLogger(__name__)

__all__ = ["batch"]


def _workers_cb(ctx, param, value):
    if value is not None and value < 0:
        raise click.BadParameter(f"{value} is not a number of workers (>= 0; 0 = serial, no Dask)")
    return value


@click.command(name="batch")
@click.argument("root", type=click.Path(exists=True, file_okay=False))
@click.option("-o", "--output", "output", required=True, type=click.Path(file_okay=False),
              help="Output root: OUTROOT/<deployment>/ gets what `driftproc run` writes.")
@click.option("--scheduler", default=None, metavar="ADDRESS",
              help="A running Dask scheduler (tcp://host:8786); default: an embedded local cluster.")
@click.option("--workers", type=int, default=None, callback=_workers_cb,
              help="Local-cluster worker processes (default: one per core; 0 = serial without Dask).")
@click.option("--timeout", "timeout_s", type=click.FloatRange(min=0, min_open=True), default=30.0,
              show_default=True, help="Seconds to wait for the --scheduler connection.")
@click.option("--figure/--no-figure", default=None, help="Write trajectory.png (default: [run] figure, else yes).")
@click.option("--deployments", type=click.Path(exists=True, dir_okay=False), default=None,
              help="Deployment sheet for every deployment (default: [ingest] deployments, else each folder's "
                   "deployments.csv).")
@click.option("--window", type=click.Choice(["auto", "none"]), default=None,
              help="In-water detection for drifters without a sheet row (default: [ingest] window, else auto).")
@click.option("--keep-stages/--no-keep-stages", default=None,
              help="Write every stage's table, not only velocity.parquet (default: [run] keep_stages, else no).")
@click.option("--progress/--no-progress", default=None,
              help="Progress bar on stderr (default: only when stderr is a terminal).")
@config_opt
@overwrite_opt
@click.pass_context
@handle_errors
def batch(ctx, root, output, scheduler, workers, timeout_s, figure, deployments, window, keep_stages, progress,
          config, overwrite):
    """Every deployment folder under ROOT through the `driftproc run` chain, on Dask.

    A deployment folder directly holds log files (ROOT itself only when no
    folder below it does); a driftproc.toml inside it is laid over --config
    for that deployment; folders without logs are listed.  A deployment
    whose outputs are newer than its logs and the config (same config hash,
    recorded in OUTROOT/<dep>/.batch.json) is skipped;
    --overwrite reprocesses everything.  Prints one row per deployment
    (status ok/skipped/failed, drifters, fixes, seconds, message); exits 1 if
    any deployment failed.
    """
    from driftproc.batch import run_batch

    if scheduler and workers is not None:
        raise click.UsageError("--workers sizes the local cluster; it cannot be used with --scheduler")
    verbosity = (ctx.obj or {}).get("verbosity", 0)
    if progress is None:
        import sys

        progress = sys.stderr.isatty() and verbosity >= 0
    report = run_batch(root, output, config_path=config, scheduler=scheduler, workers=workers,
                       overwrite=overwrite, figure=figure, keep_stages=keep_stages, deployments=deployments,
                       window=window, progress=progress,
                       timeout_s=timeout_s)
    click.echo(report.table())
    c = report.counts()
    n = len(report.results) - c.get("empty", 0)
    empty = f", {c['empty']} folder(s) without logs" if c.get("empty") else ""
    click.echo(f"{n} deployment(s): {c['ok']} ok, {c['skipped']} skipped, {c['failed']} failed{empty} "
               f"in {report.seconds:.1f} s ({report.scheduler}); outputs in {output}/")
    for r in report.failed:
        click.echo(f"error: {r.deployment}: {r.stage} failed at {r.file}: {r.message}", err=True)
    if report.failed:
        ctx.exit(1)


batch.config_tables = (*RUN_TABLES, "batch")  # type: ignore[attr-defined]
batch.config_subtables = ()  # type: ignore[attr-defined]
