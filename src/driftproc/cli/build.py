"""``driftproc build-kernels``: compile the large-input kernels ahead of time (driftproc._aot)."""

from __future__ import annotations

import click

__all__ = ["build_kernels"]


@click.command(name="build-kernels")
@click.option("-o", "--output-dir", type=click.Path(file_okay=False), default=None,
              help="Folder of the built module (default: $DRIFTPROC_KERNEL_DIR, else ~/.cache/driftproc).")
@click.option("--force", is_flag=True, help="Build again even when a matching module exists.")
def build_kernels(output_dir, force):
    """Compile the NMEA and filter kernels into one extension module (numba.pycc; 10-20 s here).

    Large inputs then run them without importing numba (~1 s less per process).  The module is
    named by a hash of the kernels' sources and the numba, numpy and Python versions: after an
    upgrade or an edit the JIT kernels run until this command is run again.  Needs a C compiler.
    """
    from driftproc import _aot

    target = _aot.module_path(output_dir)
    if target.is_file() and not force:
        click.echo(f"up to date: {target}")
        return
    try:
        path = _aot.build(output_dir)
    except Exception as e:  # noqa: BLE001 - numba/distutils raise many types; one line for the user
        raise click.ClickException(f"could not build the kernels ({type(e).__name__}: {e}); "
                                   "the numba JIT kernels will be used") from e
    click.echo(f"built {path}")
