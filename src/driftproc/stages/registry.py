"""The one table of processing stages: name, command, file, function, requirements, report.

Every place that needs the list of stages reads it from here: the stage-file
checks (:mod:`driftproc.schema`, :mod:`driftproc.io.stagefile`), the chain
(:mod:`driftproc.stages.chain`), the ``run`` pipeline and ``batch``
(:mod:`driftproc.pipeline`), and the stage commands.  Functions and report
formatters are named as ``"module:attribute"`` and imported on first use, so
that reading the table costs nothing (start-up time matters for small files).

>>> [s.name for s in STAGES]
['ingest', 'gaps', 'surfing', 'filter', 'velocity']
>>> stage("filter").file, stage("filter").requires
('filtered.parquet', 'gaps')
"""

from __future__ import annotations

import importlib
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

__all__ = ["Stage", "STAGES", "stage", "stage_names", "processing_stages"]


@dataclass(frozen=True)
class Stage:
    """One pipeline stage.

    Attributes
    ----------
    name : str
        Stage name, as recorded in a stage file's payload (``meta.stage``).
    command : str
        The command that makes this stage's file (``driftproc gaps``).
    file : str
        The file name ``driftproc run`` gives its output.
    function : str
        ``"module:attribute"`` of the library function.  Processing stages take
        a table and keyword parameters and return ``(table, report)``.
    requires : str or None
        The earliest stage the input must have been through (None for ingest,
        which reads raw logs).
    formatter : str
        ``"module:attribute"`` of ``report -> text``: what the command prints.
    extra_params : tuple of str
        Parameters (config keys) the stage accepts besides its function's
        keywords (resolved by the chain, e.g. a noise report path).
    from_meta : tuple of str
        Function keywords filled from the input's payload, not from parameters
        (the shore frame's normal bearing).
    """

    name: str
    command: str
    file: str
    function: str
    requires: str | None
    formatter: str
    extra_params: tuple[str, ...] = ()
    from_meta: tuple[str, ...] = ()

    def load(self) -> Callable[..., Any]:
        """The stage's library function (imported now)."""
        return _resolve(self.function)

    def format_report(self, report: Any) -> str:
        """The stage's report as the text its command prints."""
        return str(_resolve(self.formatter)(report))


def _resolve(target: str) -> Any:
    mod, attr = target.split(":")
    return getattr(importlib.import_module(mod), attr)


_F = "driftproc.stages.chain"

#: the stages in pipeline order
STAGES: tuple[Stage, ...] = (
    Stage("ingest", "driftproc ingest", "ingest.parquet", "driftproc.stages.ingest:ingest", None,
          "driftproc.stages.ingest:format_report"),
    Stage("gaps", "driftproc gaps", "gaps.parquet", "driftproc.stages.gaps:fill_gaps", "ingest",
          f"{_F}:format_gaps_report"),
    Stage("surfing", "driftproc surfing", "surfing.parquet", "driftproc.stages.surfing:reject_surfing", "gaps",
          f"{_F}:format_surfing_report", from_meta=("shore_normal_deg",)),
    Stage("filter", "driftproc filter", "filtered.parquet", "driftproc.stages.filter:lowpass", "gaps",
          f"{_F}:format_filter_report", extra_params=("noise_report",)),
    Stage("velocity", "driftproc velocity", "velocity.parquet", "driftproc.stages.velocity:velocity", "filter",
          f"{_F}:format_velocity_report", extra_params=("noise_report",),
          from_meta=("shore_normal_deg", "velocity_error_std_m_s", "filter_cutoff_hz", "filter_order")),
)

_BY_NAME = {s.name: s for s in STAGES}


def stage(name: str) -> Stage:
    """The stage called ``name``; a ValueError naming the stages otherwise."""
    try:
        return _BY_NAME[name]
    except KeyError:
        raise ValueError(f"unknown stage {name!r}; stages: {', '.join(_BY_NAME)}") from None


def stage_names() -> tuple[str, ...]:
    """All stage names in order, ingest first."""
    return tuple(_BY_NAME)


def processing_stages() -> tuple[str, ...]:
    """The stages after ingest, in order (what ``process`` and ``run`` apply to a track)."""
    return tuple(s.name for s in STAGES if s.requires is not None)
