"""The processing chain: gaps -> surfing -> filter -> velocity, on DataFrames.

For Jupyter::

    import driftproc
    res = driftproc.ingest(["deploy/"])                   # raw logs -> track
    out = driftproc.process(res.track, meta=res.meta,
                            filter={"cutoff_hz": 0.04})   # every stage, in order
    out["velocity"][["time", "u", "v"]]

Each stage's parameters are a dict whose keys are the stage's config keys
(= its command-line option names with underscores), e.g. ``gaps={"max_gap_s":
5}``.  :func:`apply_stage` runs one stage and builds the stage file's provenance
payload; the commands (``driftproc gaps`` ... ``driftproc run``) call it too.
"""

from __future__ import annotations

import inspect
import json
from dataclasses import dataclass, field
from pathlib import Path

import pandas as pd

from driftproc.errors import ConfigError, InputError
from driftproc.io.stagefile import StageMeta, provenance_record
from driftproc.stages.registry import STAGES, processing_stages
from driftproc.stages.registry import stage as stage_spec

__all__ = ["process", "ChainResult", "apply_stage", "stage_parameters", "read_noise_report",
           "velocity_errors_for_cutoff", "STAGE_ORDER", "STAGE_FILES", "format_gaps_report",
           "format_surfing_report", "format_filter_report", "format_velocity_report"]

#: stage names in order (after ingest), from the stage table
STAGE_ORDER = processing_stages()
#: stage -> file name written by ``driftproc run``, from the stage table
STAGE_FILES = {s.name: s.file for s in STAGES}


def _func(stage: str):
    return stage_spec(stage).load()


def stage_parameters(stage: str) -> dict:
    """Parameters of a stage and their defaults (the keys of its config table).

    >>> stage_parameters("gaps")
    {'max_gap_s': 10.0, 'method': 'linear', 'interval_s': None}
    """
    spec = stage_spec(stage)
    sig = inspect.signature(spec.load())
    out = {
        name: p.default
        for name, p in sig.parameters.items()
        if p.kind is inspect.Parameter.KEYWORD_ONLY and name not in spec.from_meta
    }
    for k in spec.extra_params:
        out[k] = None
    return out


def read_noise_report(path) -> dict:
    """Read the JSON written by ``driftproc noise``.

    Returns
    -------
    dict
        The report; ``cutoff_hz`` (Hz) and ``velocity_error_std_m_s``
        (``{"easting": m/s, "northing": m/s}``) are the keys the chain uses.
    """
    p = Path(path)
    try:
        with open(p, encoding="utf-8") as f:
            rep = json.load(f)
    except FileNotFoundError:
        raise InputError(f"{p}: noise report not found (run `driftproc noise` first)") from None
    except (OSError, ValueError) as e:
        raise InputError(f"{p}: cannot read noise report: {e}") from None
    if not isinstance(rep, dict):
        raise InputError(f"{p}: a noise report must be a JSON object")
    # reports of driftproc 0.1 spelled metres per second `_ms`
    for old, new in (("velocity_error_std_ms", "velocity_error_std_m_s"),
                     ("velocity_error_std_by_cutoff_ms", "velocity_error_std_by_cutoff_m_s"),
                     ("velocity_error_std_unfiltered_ms", "velocity_error_std_unfiltered_m_s")):
        if old in rep and new not in rep:
            rep[new] = rep.pop(old)
    return rep


def _resolve(stage: str, params: dict | None, meta: StageMeta | None, where: str):
    """Full parameter dict (defaults filled) and the library keywords."""
    from driftproc.config import rename_deprecated_keys

    defaults = stage_parameters(stage)
    params = rename_deprecated_keys(dict(params or {}), stage, source=where)
    unknown = [k for k in params if k not in defaults]
    if unknown:
        raise ConfigError(
            f"{where}: unknown key '{unknown[0]}' in [{stage}]; known keys: {', '.join(sorted(defaults))}"
        )
    full = {**defaults, **params}
    kw = {k: v for k, v in full.items() if k not in stage_spec(stage).extra_params}
    noise = None
    if full.get("noise_report"):
        noise = read_noise_report(full["noise_report"])
    if stage == "filter":
        if isinstance(kw["cutoff_hz"], str):
            if kw["cutoff_hz"].strip().lower() != "auto":
                raise ValueError(f"cutoff_hz must be a frequency in Hz or 'auto', got {kw['cutoff_hz']!r}")
            if noise is None:
                raise ValueError("cutoff_hz = 'auto' needs a noise report "
                                 "(--noise-report noise.json from `driftproc noise`)")
            if noise.get("cutoff_hz") is None:
                raise InputError(
                    f"{full['noise_report']}: noise report has no cutoff_hz"
                    + (f" ({noise['cutoff_source']})" if noise.get("cutoff_source") else "")
                    + "; give --cutoff-hz as a number"
                )
            kw["cutoff_hz"] = float(noise["cutoff_hz"])
            full["cutoff_hz_resolved"] = kw["cutoff_hz"]
    frame = (meta.frame if meta is not None else None) or None
    if stage in ("surfing", "velocity") and frame and frame.get("shore_normal_deg") is not None:
        kw["shore_normal_deg"] = float(frame["shore_normal_deg"])
    if stage == "velocity":  # the Doppler velocity gets the positions' filter
        kw["filter_cutoff_hz"] = _filter_cutoff(meta)
        kw["filter_order"] = _filter_order(meta)
    if stage == "velocity" and noise is not None:
        if "velocity_error_std_m_s" not in noise:
            raise InputError(f"{full['noise_report']}: noise report has no 'velocity_error_std_m_s'")
        kw["velocity_error_std_m_s"] = velocity_errors_for_cutoff(noise, _filter_cutoff(meta))
        full["velocity_error_std_ms_used"] = kw["velocity_error_std_m_s"]
    return full, kw


def _filter_cutoff(meta: StageMeta | None) -> float | None:
    """The cutoff (Hz) the filter stage used, from the history."""
    for rec in reversed(meta.history if meta is not None else []):
        if rec.get("stage") == "filter":
            p = rec.get("parameters", {})
            c = p.get("cutoff_hz_resolved", p.get("cutoff_hz"))
            try:
                return float(c)
            except (TypeError, ValueError):
                return None
    return None


def _filter_order(meta: StageMeta | None) -> int:
    """The Butterworth order the filter stage used (5 when unknown)."""
    for rec in reversed(meta.history if meta is not None else []):
        if rec.get("stage") == "filter":
            try:
                return int(rec.get("parameters", {}).get("order", 5))
            except (TypeError, ValueError):
                return 5
    return 5


def velocity_errors_for_cutoff(noise: dict, cutoff_hz: float | None) -> dict:
    """Velocity error std (m/s) per axis from a noise report, for the cutoff actually used.

    The report's ``velocity_error_std_m_s`` holds for the cutoff of its ``filter``
    record; when the track was filtered at another cutoff, the value is
    interpolated (linearly in log cutoff) in the report's
    ``velocity_error_std_by_cutoff_m_s`` table when that covers it.

    >>> rep = {"velocity_error_std_m_s": {"easting": 0.05, "northing": 0.08},
    ...        "filter": {"cutoff_hz": 0.05},
    ...        "velocity_error_std_by_cutoff_m_s": {"cutoff_hz": [0.02, 0.05, 0.1],
    ...            "easting": [0.02, 0.05, 0.1], "northing": [0.03, 0.08, 0.2]}}
    >>> velocity_errors_for_cutoff(rep, 0.05)
    {'easting': 0.05, 'northing': 0.08}
    >>> velocity_errors_for_cutoff(rep, 0.1)
    {'easting': 0.1, 'northing': 0.2}
    """
    import logging

    import numpy as np

    base = noise["velocity_error_std_m_s"]
    rep_fc = (noise.get("filter") or {}).get("cutoff_hz")
    if cutoff_hz is None or rep_fc is None or abs(float(rep_fc) - cutoff_hz) <= 1e-9 * cutoff_hz:
        return base
    table = noise.get("velocity_error_std_by_cutoff_m_s") or {}
    fcs = np.asarray(table.get("cutoff_hz", []), dtype=float)
    if fcs.size >= 2 and fcs.min() <= cutoff_hz <= fcs.max():
        lf = np.log(fcs)
        return {ax: float(np.interp(np.log(cutoff_hz), lf, np.asarray(table[ax], dtype=float)))
                for ax in ("easting", "northing")}
    logging.getLogger(__name__).warning(
        "noise report's velocity errors are for a %g Hz cutoff, the track was filtered at %g Hz; "
        "using them as they are", float(rep_fc), cutoff_hz)
    return base


def _small(report: dict) -> dict:
    """The report without long lists (for the history record's summary)."""
    return {k: v for k, v in report.items() if not isinstance(v, (list, dict)) or k == "drifters"}


def apply_stage(
    stage: str,
    df: pd.DataFrame,
    meta: StageMeta | None = None,
    params: dict | None = None,
    *,
    inputs=(),
    where: str = "parameters",
):
    """Run one stage on a table and make the provenance payload of its output.

    Parameters
    ----------
    stage : {"gaps", "surfing", "filter", "velocity"}
    df : DataFrame
        The previous stage's table.
    meta : StageMeta, optional
        The previous stage's payload (CRS, local frame, history).
    params : dict, optional
        The stage's parameters (config keys); unknown keys are a ConfigError.
    inputs : sequence of path
        Input file(s), hashed into the history record.

    Returns
    -------
    out : DataFrame
        The new table.
    new_meta : StageMeta
        ``meta`` with ``stage`` set and one more history record (the full
        parameters, defaults included, and a summary), appended only after the
        stage succeeded.  ``new_meta.extra[stage]`` is the stage's report.
    """
    full, kw = _resolve(stage, params, meta, where)
    # a shallow view without attrs: pandas deep-copies attrs on every operation, which costs
    # seconds on a 1e6-row table
    src = df.copy(deep=False)
    src.attrs = {}
    result = _func(stage)(src, **kw)
    if isinstance(result, tuple):
        out, report = result
    else:  # a stage function not yet returning its report explicitly
        out, report = result, result.attrs.pop("report", {})
    base = meta if meta is not None else StageMeta(stage="table")
    new = StageMeta(
        stage=stage,
        crs_epsg=base.crs_epsg,
        frame=dict(base.frame) if base.frame else base.frame,
        columns={},
        # shallow copies: records are never modified once written
        history=[*base.history, provenance_record(stage, full, inputs, summary=_small(report))],
        extra={**base.extra, stage: report},
    )
    return out, new


@dataclass
class ChainResult:
    """What :func:`process` returns: each stage's table, payload and report.

    Attributes
    ----------
    frames : dict of str to DataFrame
        Stage name -> its output table.
    meta : dict of str to StageMeta
        Stage name -> its payload (provenance history up to that stage).
    reports : dict of str to dict
        Stage name -> its report.

    ``result["velocity"]`` is ``result.frames["velocity"]``, and
    ``result.velocity`` too.
    """

    frames: dict = field(default_factory=dict)
    meta: dict = field(default_factory=dict)
    reports: dict = field(default_factory=dict)

    def __getitem__(self, stage: str) -> pd.DataFrame:
        if stage == "meta":  # the mapping form of driftproc 0.1
            return self.meta  # type: ignore[return-value]
        if stage == "reports":
            return self.reports  # type: ignore[return-value]
        try:
            return self.frames[stage]
        except KeyError:
            raise KeyError(f"no stage {stage!r} in this result; stages run: {', '.join(self.frames)}") from None

    def __getattr__(self, stage: str) -> pd.DataFrame:
        frames = self.__dict__.get("frames", {})
        if stage in frames:
            return frames[stage]
        raise AttributeError(stage)

    @property
    def last(self) -> pd.DataFrame:
        """The table of the last stage run."""
        return next(reversed(self.frames.values()))


def process(
    track_df: pd.DataFrame,
    *,
    meta: StageMeta | None = None,
    gaps: dict | None = None,
    surfing: dict | None = None,
    filter: dict | None = None,  # noqa: A002 - the stage's name
    velocity: dict | None = None,
    stages=STAGE_ORDER,
) -> ChainResult:
    """Run the chain gaps -> surfing -> filter -> velocity on a track table.

    Parameters
    ----------
    track_df : DataFrame
        Ingest output (``driftproc.ingest(...).track`` or ``read_stage(...)[0]``).
    meta : StageMeta, optional
        Its payload; supplies the local frame (``u_cross``, ``u_long``, onshore
        surfing test) and the history.
    gaps, surfing, filter, velocity : dict, optional
        Each stage's parameters (its config keys, e.g. ``{"cutoff_hz": 0.04}``).
    stages : sequence of str
        The stages to run, in order (default all four).

    Returns
    -------
    ChainResult
        ``result["velocity"]`` (or ``result.frames["velocity"]``) is the
        velocity table, ``result.reports[stage]`` and ``result.meta[stage]``
        each stage's report and payload.  The input is not modified.

    Examples
    --------
    >>> import numpy as np
    >>> t = pd.date_range("2026-01-01", periods=300, freq="1s", tz="UTC")
    >>> df = pd.DataFrame({"drifter": "D1", "time": t, "easting": 0.3 * np.arange(300.0),
    ...                    "northing": 0.0})
    >>> out = process(df)
    >>> round(float(out["velocity"]["u"].median()), 6)
    0.3
    """
    params = {"gaps": gaps, "surfing": surfing, "filter": filter, "velocity": velocity}
    for s in stages:
        if s not in STAGE_ORDER:
            raise ValueError(f"unknown stage {s!r}; stages: {', '.join(STAGE_ORDER)}")
    result = ChainResult()
    df, m = track_df, meta
    for s in stages:
        df, m = apply_stage(s, df, m, dict(params[s] or {}))
        result.frames[s] = df
        result.meta[s] = m
        result.reports[s] = m.extra.get(s, {})
    return result


# ----------------------------------------------------------------------------- reports as text
def format_gaps_report(rep: dict) -> str:
    """The gaps stage's report as text (what ``driftproc gaps`` prints)."""
    lines = [f"gaps: max gap {rep.get('max_gap_s')} s, {rep.get('method')} interpolation"]
    for d, r in rep.get("drifters", {}).items():
        if r.get("dropped"):
            lines.append(f"  {d}: {r['usable']} usable fix(es), dropped")
            continue
        lines.append(
            f"  {d}: {r['usable']} usable of {r['fixes']} fixes, interval {r['interval_s']:g} s, "
            f"{r['gaps_filled']} gaps filled ({r['filled']} samples), {r['gaps_split']} long gaps, "
            f"{r['segments']} segment(s), longest gap {r['longest_gap_s']:g} s"
        )
    return "\n".join(lines)


def format_surfing_report(rep: dict) -> str:
    """The surfing stage's report as text (what ``driftproc surfing`` prints)."""
    lines = [
        f"surfing: threshold {rep['threshold_m_s']:.2f} m/s ({rep['direction']}), window {rep['window_s']:g} s, "
        f"min {rep['min_duration_s']:g} s, margin {rep['margin_s']:g} s",
        f"  {rep['n_events']} event(s), {rep['surfing_samples']} samples flagged, "
        f"{rep['refilled_samples']} refilled, {rep['removed_samples']} removed (holes > {rep['max_gap_s']:g} s)",
    ]
    events = rep.get("events") or []
    if events:
        w = max(8, *(len(str(e["drifter"])) for e in events))
        lines.append(f"  {'drifter':<{w}} {'start':<26} {'end':<26} {'dur_s':>6} {'max_m_s':>7} {'mean_m_s':>8}")
        for e in events:
            mx = "" if e["max_speed_m_s"] is None else f"{e['max_speed_m_s']:.2f}"
            mn = "" if e["mean_speed_m_s"] is None else f"{e['mean_speed_m_s']:.2f}"
            lines.append(f"  {e['drifter']:<{w}} {e['start']:<26} {e['end']:<26} {e['duration_s']:>6.0f} "
                         f"{mx:>7} {mn:>8}")
    others = rep.get("not_surfing") or []
    if others:  # faster than a bore or longer than one lasts: transport or a spike, never surfing
        lines.append(f"  not surfing ({len(others)}, removed): "
                     + "; ".join(f"{o['drifter']} {o['start']} {o.get('kind', '')}: {o.get('why', '')}"
                                 for o in others[:5]) + (" ..." if len(others) > 5 else ""))
    return "\n".join(lines)


def format_filter_report(rep: dict) -> str:
    """The filter stage's report as text (what ``driftproc filter`` prints)."""
    st = ", ".join(f"{v:g} s" for v in rep.get("settling_time_s", {}).values()) or "-"
    return (
        f"filter: Butterworth order {rep['order']}, cutoff {rep['cutoff_hz']:g} Hz, zero phase; "
        f"{rep['segments_filtered']} segment(s) filtered, {rep['segments_dropped']} dropped "
        f"(shorter than {rep['min_length_s']:g} s, {rep['samples_dropped']} samples); "
        f"settling time {st}, {rep['edge_samples']} edge samples"
    )


def format_velocity_report(rep: dict) -> str:
    """The velocity stage's report as text (what ``driftproc velocity`` prints)."""
    ms = rep.get("mean_speed_m_s")
    mx = rep.get("max_speed_m_s")
    src = rep.get("source", "positions")
    how = f"{rep['scheme']} differences" if src == "positions" else f"source {src}"
    lines = [
        f"velocity: {how}, {rep['samples_with_velocity']} samples with a velocity"
        + (f", mean speed {ms:.3f} m/s, max {mx:.3f} m/s" if ms is not None else "")
    ]
    for d, r in (rep.get("doppler_fields") or {}).items():  # what each drifter's receiver measured
        rate = f" at {r['rate_hz']:.3g} Hz" if r.get("rate_hz") else ""
        lines.append(f"  {d}: receiver velocity {', '.join(r['fields']) or 'none'}{rate}")
    if rep.get("doppler_qc"):
        q = rep["doppler_qc"]
        lines.append(f"  Doppler QC: {q['missing']} missing, {q['stale']} stale, {q['spikes']} spikes, "
                     f"{q['too_fast']} too fast; {q['filled']} samples interpolated")
    return "\n".join(lines)
