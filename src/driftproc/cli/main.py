"""The ``driftproc`` command group: logging set-up and lazy command registration.

Each command lives in its own module under :mod:`driftproc.cli` and is imported
only when invoked (start-up time matters for many small files: scipy.signal
alone takes 1.3 s to import).
"""

from __future__ import annotations

import importlib
import logging
import os
import sys

# numpy's OpenBLAS starts a worker thread per core when numpy is imported (measured on 2 cores:
# `import numpy` 0.20 s wall and 0.27 s CPU, against 0.14 s and 0.12 s on one thread).  driftproc
# does no large linear algebra (3 x 3 rotations, small products), so the command line runs BLAS on
# one thread unless the user says otherwise; it must be set before numpy is first imported.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import click

from driftproc import __version__

#: command name -> "module:attribute"
COMMANDS = {
    "ingest": "driftproc.cli.ingest:ingest",
    "gaps": "driftproc.cli.stages:gaps",
    "surfing": "driftproc.cli.stages:surfing",
    "filter": "driftproc.cli.stages:filter_cmd",
    "velocity": "driftproc.cli.stages:velocity",
    "run": "driftproc.cli.run:run",
    "export": "driftproc.cli.export:export",
    "noise": "driftproc.cli.noise:noise",
    "waves": "driftproc.cli.waves:waves",
    "validate": "driftproc.cli.validate:validate",
    "simulate": "driftproc.cli.simulate:simulate",
    "batch": "driftproc.cli.batch:batch",
    "synth": "driftproc.cli.synth:synth",
    "grid": "driftproc.cli.analysis:grid",
    "dispersion": "driftproc.cli.analysis:dispersion",
    "exits": "driftproc.cli.analysis:exits",
    "build-kernels": "driftproc.cli.build:build_kernels",
}

HELP = {
    "ingest": "Read raw logs (NMEA, CSV, GPX, UBX) into a QC'd UTM track table.",
    "gaps": "Put tracks on a regular grid, fill short gaps, split at long ones.",
    "surfing": "Detect and reject surfing events.",
    "filter": "Zero-phase Butterworth low-pass of positions.",
    "velocity": "Centred-difference velocity and acceleration.",
    "run": "The whole chain, ingest to velocity, with summary and figure.",
    "export": "Export a stage file to CSV, CF NetCDF or GeoJSON.",
    "noise": "GPS error analysis of stationary tests (paper section 4).",
    "waves": "Wave height, period and direction from drifter Doppler velocities.",
    "validate": "Drifter-ADCP validation (paper section 5, Table 2).",
    "simulate": "Drifter-response simulator (paper section 3).",
    "batch": "Every deployment folder through the chain, on Dask.",
    "synth": "Generate synthetic drifter logs (sample data, benchmarks).",
    "grid": "Binned Eulerian mean velocity (CF NetCDF, JSON, figure).",
    "dispersion": "Absolute and pair dispersion, K, T_L, FSLE, GPS-noise floor.",
    "exits": "Surfzone exits: events, exit rate per hour, retention curve.",
    "build-kernels": "Compile the NMEA and filter kernels ahead of time (faster large inputs).",
}


class LazyGroup(click.Group):
    """A click group whose subcommands are imported on first use."""

    def list_commands(self, ctx):
        return sorted(COMMANDS)

    def get_command(self, ctx, name):
        target = COMMANDS.get(name)
        if target is None:
            return None
        modname, attr = target.split(":")
        try:
            mod = importlib.import_module(modname)
        except ModuleNotFoundError as e:
            if e.name == modname:
                return _unavailable(name)
            raise
        return add_verbosity_options(getattr(mod, attr))

    def format_commands(self, ctx, formatter):
        rows = [(n, HELP.get(n, "")) for n in self.list_commands(ctx)]
        with formatter.section("Commands"):
            formatter.write_dl(rows)


def _unavailable(name):
    @click.command(name=name, help=HELP.get(name, ""))
    def cmd():
        raise click.ClickException(f"`driftproc {name}` is not available in this build")

    return cmd


def _verbosity_callback(ctx: click.Context, param: click.Parameter, value: int) -> None:
    """-v/-q given after a subcommand: add to the count given before it and reconfigure logging."""
    if not value:
        return
    root = ctx.find_root()
    root.ensure_object(dict)
    v = root.obj.get("verbosity", 0) + (value if param.name == "verbose" else -value)
    root.obj["verbosity"] = v
    configure_logging(v)


def add_verbosity_options(cmd: click.Command) -> click.Command:
    """Accept ``-v``/``-q`` after the subcommand too (``driftproc ingest X -v``), and in sub-groups.

    The counts add to those given before the subcommand; nothing reaches the
    command's function (``expose_value=False``).
    """
    if getattr(cmd, "_driftproc_verbosity", False):
        return cmd
    flags = {o for p in cmd.params for o in getattr(p, "opts", [])}
    for name, opts, text in (("verbose", ["-v", "--verbose"], "More log output on stderr (repeatable)."),
                             ("quiet", ["-q", "--quiet"], "Less log output on stderr (repeatable).")):
        if not flags & set(opts):
            opt = click.Option(opts, name, count=True, expose_value=False, callback=_verbosity_callback,
                               help=text)
            opt.show_default = False  # a counter has no default worth showing ("[default: (verbose)]")
            cmd.params.append(opt)
    if isinstance(cmd, click.Group):
        for sub in cmd.commands.values():
            add_verbosity_options(sub)
    cmd._driftproc_verbosity = True  # type: ignore[attr-defined]
    return cmd


class _StderrFormatter(logging.Formatter):
    def format(self, record):
        return f"{record.levelname.lower()}: {record.getMessage()}"


def configure_logging(verbosity: int) -> None:
    """One place that configures logging: to stderr, level from -v/-q counts."""
    level = {-2: logging.ERROR, -1: logging.ERROR, 0: logging.WARNING, 1: logging.INFO}.get(
        max(-2, min(verbosity, 2)), logging.DEBUG
    )
    root = logging.getLogger("driftproc")
    root.handlers[:] = []
    h = logging.StreamHandler(sys.stderr)
    h.setFormatter(_StderrFormatter())
    root.addHandler(h)
    root.setLevel(level)
    root.propagate = False
    logging.captureWarnings(True)


@click.group(cls=LazyGroup, context_settings={"help_option_names": ["-h", "--help"]})
@click.option("-v", "--verbose", count=True, help="More log output on stderr (repeatable).")
@click.option("-q", "--quiet", count=True, help="Less log output on stderr (repeatable).")
@click.version_option(__version__, prog_name="driftproc")
@click.pass_context
def cli(ctx, verbose, quiet):
    """driftproc: surfzone GPS drifter processing (Johnson & Pattiaratchi 2004).

    Reports go to stdout, log messages to stderr.
    """
    ctx.ensure_object(dict)
    ctx.obj["verbosity"] = verbose - quiet
    # called in-process (a notebook, a test's CliRunner), the command gives the caller's logging
    # back as it found it: the logger's handlers, level and propagation, and warnings' capture
    state = _logging_state()
    ctx.call_on_close(lambda: _restore_logging(state))
    configure_logging(verbose - quiet)


def _logging_state() -> tuple:
    log = logging.getLogger("driftproc")
    # logging keeps warnings' own showwarning while it captures them (logging.captureWarnings)
    return log.handlers[:], log.level, log.propagate, getattr(logging, "_warnings_showwarning", None) is not None


def _restore_logging(state: tuple) -> None:
    handlers, level, propagate, captured = state
    log = logging.getLogger("driftproc")
    log.handlers[:] = handlers
    log.setLevel(level)
    log.propagate = propagate
    if not captured:
        logging.captureWarnings(False)


def main() -> None:
    """The ``driftproc`` console script: :func:`cli` in a process of its own.

    A process that is only a driftproc command loads no third-party numba extension
    (:func:`driftproc._jit.skip_numba_extensions`), collects garbage less often and freezes the
    collector before it exits (:func:`_fewer_collections`, :func:`_quick_exit`); :func:`cli`
    called in-process (a test's CliRunner, a notebook) leaves the caller's numba and collector as
    they are.  (Called in-process, ``main`` leaves the threshold raised and the objects frozen.)
    """
    from driftproc._jit import skip_numba_extensions

    skip_numba_extensions()
    _fewer_collections()
    try:
        cli()
    finally:
        _quick_exit()


#: allocations between two collections of the youngest generation while a command runs (Python's
#: default is 700): its imports make ~70,000 objects that live to the end, so at 700 a 1,000-fix
#: ``run`` spent 0.08-0.09 s in 190 collections (0.13 s at 1e6 epochs), at 10,000 0.03-0.04 s in
#: 13.  Reference cycles still go within 10,000 allocations; arrays are freed by reference counting.
GC_THRESHOLD0 = 10_000


def _fewer_collections() -> None:
    import gc

    gc.set_threshold(GC_THRESHOLD0, *gc.get_threshold()[1:])


def _quick_exit() -> None:
    """Let the interpreter's shutdown skip its garbage collections over what the command loaded.

    At exit Python clears every module and collects garbage several times over all live objects
    (after a ``run``: 70,000 of them, from numpy, pyarrow, pandas, pyproj, matplotlib), which took
    0.17-0.27 s of a 1,000-fix ``driftproc run`` (1.3-1.5 s in all).  :func:`gc.freeze` moves them
    to a generation no collection visits: shutdown then takes 0.03-0.05 s.  Nothing is lost:
    the command's files are written and closed before this (atomically), objects are still freed
    by reference counting, and the exit handlers (logging's flush, multiprocessing's) still run.
    """
    import gc

    gc.freeze()


if __name__ == "__main__":  # pragma: no cover
    main()
