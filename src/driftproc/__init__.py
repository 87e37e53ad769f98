"""driftproc: processing pipeline for surfzone GPS drifter logs.

Follows Johnson & Pattiaratchi (2004), "Application, modelling and validation of
surfzone drifters", Coastal Engineering 51, 455-471.

The library API (usable from Python and Jupyter) is imported lazily so that
``import driftproc`` stays fast::

    import driftproc
    df = driftproc.read_log("D01.nmea")            # one raw log -> track DataFrame
    res = driftproc.ingest(["deploy/"])             # many files, QC + UTM -> IngestResult
    stages = driftproc.process(res.track, meta=res.meta)  # gaps -> surfing -> filter -> velocity
    run = driftproc.run_deployment(["deploy/"], "out/")   # what `driftproc run` does -> RunResult
"""

from __future__ import annotations

__version__ = "0.1.0"

_LAZY = {
    "read_log": "driftproc.stages.ingest",
    "ingest": "driftproc.stages.ingest",
    "IngestConfig": "driftproc.stages.ingest",
    "fill_gaps": "driftproc.stages.gaps",
    "reject_surfing": "driftproc.stages.surfing",
    "lowpass": "driftproc.stages.filter",
    "velocity": "driftproc.stages.velocity",
    "waves_from_track": "driftproc.analysis.waves",
    "analyse_stationary": "driftproc.analysis.noise",
    "process": "driftproc.stages.chain",
    "run_deployment": "driftproc.pipeline",
    "RunResult": "driftproc.pipeline",
    "RunFailed": "driftproc.errors",
    "read_stage": "driftproc.io.stagefile",
    "write_stage": "driftproc.io.stagefile",
    "to_xarray": "driftproc.io.export",
    "grid_from_velocity": "driftproc.analysis.grid",
    "dispersion_from_velocity": "driftproc.analysis.dispersion",
    "exits_from_velocity": "driftproc.analysis.exits",
}

__all__ = ["__version__", *_LAZY]


def __getattr__(name: str):
    if name in _LAZY:
        import importlib

        mod = importlib.import_module(_LAZY[name])
        return getattr(mod, name)
    raise AttributeError(f"module 'driftproc' has no attribute {name!r}")
