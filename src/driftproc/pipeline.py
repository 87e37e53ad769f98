"""One deployment through the whole chain into one folder: the library behind ``run`` and ``batch``.

For Jupyter::

    import driftproc
    res = driftproc.run_deployment(["deploy/"], "out/deploy", config="my.toml")
    res.frames["velocity"][["drifter", "time", "u", "v"]]
    print(res.text)                       # the per-drifter summary table

:func:`run_deployment` reads the logs (ingest), applies every processing stage of
the stage table (:mod:`driftproc.stages.registry`) in order, and writes into
``outdir``: ``velocity.parquet`` (every stage's file with ``keep_stages``),
``summary.txt``, ``summary.json`` and the figures.  Each file is written
atomically; ``summary.json`` is written last, so its presence means the run
finished.  A hidden marker file (:data:`INCOMPLETE_MARKER`) is present while a
run works and after an interrupted one: the files of an interrupted run are
replaced by the next run without ``overwrite``, a finished run's are refused.

Any failure raises :class:`~driftproc.errors.RunFailed` naming the step
(``config``, ``outputs``, ``ingest``, a stage, ``figure``, ``summary``) and the
file, with one line of explanation; nothing is written before the inputs have
been read and found to hold a usable fix.
"""

from __future__ import annotations

import json
import logging
import os
from collections.abc import Callable, Iterable
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from driftproc._background import import_in_background
from driftproc.errors import ConfigError, DriftprocError, RunFailed
from driftproc.stages.registry import STAGES, processing_stages
from driftproc.stages.registry import stage as stage_spec

__all__ = ["run_deployment", "RunResult", "RUN_TABLES", "INCOMPLETE_MARKER", "output_names",
           "resolve_config", "drifter_summary", "ingest_summary", "format_summary", "format_windows"]

log = logging.getLogger(__name__)

#: the config tables a run reads
RUN_TABLES = (*(s.name for s in STAGES), "run")
#: hidden file present in the output folder while a run works (and after an interrupted one)
INCOMPLETE_MARKER = ".driftproc-run-incomplete"
#: text outputs of every run
SUMMARY_FILES = ("summary.txt", "summary.json")
#: figures a run draws (with ``figure``)
FIGURE_FILES = ("trajectory.png", "timeseries.png")


def output_names(figure: bool = True, keep_stages: bool = False) -> list[str]:
    """The files a run writes into its folder, in the order it finishes them.

    >>> output_names(figure=False)
    ['velocity.parquet', 'summary.txt', 'summary.json']
    >>> output_names(keep_stages=True)[:2]
    ['ingest.parquet', 'gaps.parquet']
    """
    stages = [s.file for s in STAGES] if keep_stages else [STAGES[-1].file]
    return [*stages, "summary.txt", *(FIGURE_FILES if figure else ()), "summary.json"]


@dataclass
class RunResult:
    """What :func:`run_deployment` returns.

    Attributes
    ----------
    outdir : Path
        The output folder.
    outputs : list of Path
        The files written, in the order they were finished.
    summary : dict
        The content of ``summary.json``.
    text : str
        The per-drifter summary table (``summary.txt``).
    stage_text : dict of str to str
        Each stage's report as text.
    unreadable : list of (str, str)
        Input files that could not be read, with the reason (the other files
        were processed; ``driftproc run`` exits 1 for these).
    frames : dict of str to DataFrame
        Each stage's table (``frames["velocity"]``; only that one with
        ``keep_frames=False``).
    reports : dict of str to dict
        Each stage's report.
    """

    outdir: Path
    outputs: list[Path]
    summary: dict
    text: str
    stage_text: dict = field(default_factory=dict)
    unreadable: list = field(default_factory=list)
    frames: dict = field(default_factory=dict)
    reports: dict = field(default_factory=dict)

    @property
    def drifters(self) -> int:
        """Number of drifters in the summary."""
        return len(self.summary.get("drifters", {}))

    @property
    def fixes(self) -> int:
        """Number of ingested epochs over all drifters."""
        return int(sum(int(d.get("fixes", 0)) for d in self.summary.get("drifters", {}).values()))


# ----------------------------------------------------------------------------- configuration
def resolve_config(config: dict | str | os.PathLike | None, source: str | None = None) -> tuple[dict, str]:
    """The stage tables of a config (a parsed dict, a TOML path or None) and its name for messages.

    Returns ``({"ingest": IngestConfig, "gaps": {...}, ..., "run": {...}}, source)``.
    Tables other than the run's are left alone (a config file may hold every
    command's table).

    Raises
    ------
    ConfigError
        An unknown key in one of the run's tables, a table that is not a table,
        or a bad ingest setting.
    """
    from driftproc.config import check_keys, load_config, rename_deprecated_keys
    from driftproc.stages.ingest import IngestConfig

    if config is None or isinstance(config, dict):
        cfg, src = dict(config or {}), source or "config"
    else:
        cfg, src = load_config(Path(config)), source or str(config)
    out: dict[str, Any] = {}
    for name in RUN_TABLES:
        t = cfg.get(name, {})
        if not isinstance(t, dict):
            raise ConfigError(f"{src}: [{name}] must be a table")
        out[name] = rename_deprecated_keys(dict(t), name, source=src)
    for name in processing_stages():
        if out[name]:  # an empty table has no key to check (the check imports the stage, and pandas)
            from driftproc.stages.chain import stage_parameters

            check_keys(out[name], stage_parameters(name), name, source=src)
    out["ingest"] = IngestConfig.from_dict(out["ingest"], source=src)
    return out, src


# ----------------------------------------------------------------------------- summary
def _by_drifter(df) -> dict:
    """Drifter name -> row positions of ``df`` (one factorize and one stable sort, no per-drifter scan)."""
    import pandas as pd

    if len(df) == 0:
        return {}
    codes, names = pd.factorize(df["drifter"].astype(str), sort=True)
    return _rows_by_code(codes, [str(n) for n in names])


def _rows_by_code(codes, names: list) -> dict:
    """Name -> row positions, ``codes`` indexing ``names`` (sorted names: sorted keys)."""
    import numpy as np

    codes = np.asarray(codes)
    # a table grouped by drifter in name order (every stage's output) needs no sort
    order = (np.arange(codes.size) if codes.size < 2 or bool((codes[1:] >= codes[:-1]).all())
             else np.argsort(codes, kind="stable"))
    bounds = np.searchsorted(codes[order], np.arange(len(names) + 1))
    return {n: order[bounds[i]:bounds[i + 1]] for i, n in enumerate(names)}


def ingest_summary(track) -> dict:
    """Per drifter of an ingest table: fixes, rejected, first and last time (what the run summary keeps).

    ``track`` is the table as a DataFrame or as the numpy columns of
    :attr:`~driftproc.stages.ingest.IngestResult.columns` (the same result, without pandas'
    factorize and per-drifter Series: 0.04 -> 0.005 s at 1e6 epochs).
    """
    if isinstance(track, dict):
        return _ingest_summary_columns(track)
    out = {}
    times = track["time"]
    rejected = track["rejected"].to_numpy(dtype=bool) if "rejected" in track.columns else None
    for d, rows in _by_drifter(track).items():
        t = times.iloc[rows].dropna()
        out[d] = {
            "fixes": int(rows.size),
            "rejected": int(rejected[rows].sum()) if rejected is not None else 0,
            "start": t.min().isoformat() if len(t) else None,
            "end": t.max().isoformat() if len(t) else None,
        }
    return out


def _ingest_summary_columns(cols: dict) -> dict:
    import numpy as np

    from driftproc.io.base import NAT, Codes
    from driftproc.stages.ingest import _iso

    dr = cols["drifter"]
    if not isinstance(dr, Codes):
        from driftproc.io.base import columns_to_frame

        return ingest_summary(columns_to_frame(cols))
    if not len(dr):
        return {}
    used = dr.used()
    names = sorted(str(dr.names[k]) for k in used.tolist())
    # codes renumbered in sorted-name order (names that str() merges share a code)
    rank = np.zeros(len(dr.names), np.int64)
    pos = {n: i for i, n in enumerate(names)}
    rank[used] = [pos[str(dr.names[k])] for k in used.tolist()]
    t_all = np.asarray(cols["time"]).view(np.int64)
    rejected = np.asarray(cols["rejected"], bool) if "rejected" in cols else None
    out = {}
    for d, rows in _rows_by_code(rank[dr.codes], names).items():
        t = t_all[rows]
        t = t[t != NAT]
        out[d] = {
            "fixes": int(rows.size),
            "rejected": int(rejected[rows].sum()) if rejected is not None else 0,
            "start": _iso(t.min()) if t.size else None,
            "end": _iso(t.max()) if t.size else None,
        }
    return out


def drifter_summary(ingest_df, gaps_rep: dict, surf_rep: dict, vel_df) -> dict:
    """Per-drifter summary of a run (fixes, gaps, segments, surfing, speeds).

    ``ingest_df`` is the ingest table or its :func:`ingest_summary`.  Mean and
    maximum speed (m/s) are over samples with a velocity outside the filter's
    edge zones (``edge`` false); ``max_speed_all_m_s`` includes them.
    """
    import numpy as np

    ing_sum = ingest_df if isinstance(ingest_df, dict) else ingest_summary(ingest_df)
    vel_rows = _by_drifter(vel_df)
    sp_all = vel_df["speed"].to_numpy(dtype=float) if len(vel_df) else np.empty(0)
    edge_all = (vel_df["edge"].to_numpy(dtype=bool) if "edge" in vel_df.columns and len(vel_df)
                else np.zeros(sp_all.size, bool))
    seg_all = vel_df["segment"].to_numpy() if len(vel_df) else np.empty(0, np.int64)
    uv = {"u", "v"} <= set(vel_df.columns)
    u_all = vel_df["u"].to_numpy(dtype=float) if uv else None
    v_all = vel_df["v"].to_numpy(dtype=float) if uv else None
    out = {}
    for d in sorted(ing_sum):
        g = gaps_rep.get("drifters", {}).get(d, {})
        s = surf_rep.get("drifters", {}).get(d, {})
        rows = vel_rows.get(d, np.empty(0, np.int64))
        sp, seg = sp_all[rows], seg_all[rows]
        good = np.isfinite(sp) & ~edge_all[rows]
        rec = {
            **ing_sum[d],
            "interval_s": g.get("interval_s"),
            "gaps_filled": g.get("gaps_filled", 0),
            "samples_filled": g.get("filled", 0),
            "long_gaps": g.get("gaps_split", 0),
            "segments": _distinct(seg[seg >= 0]),
            "surfing_events": s.get("events", 0),
            "surfing_s": s.get("surfing_s", 0.0),
            "samples_with_velocity": int(np.isfinite(sp).sum()),
            "mean_speed_m_s": float(np.mean(sp[good])) if good.any() else None,
            "max_speed_m_s": float(np.max(sp[good])) if good.any() else None,
            "max_speed_all_m_s": float(np.nanmax(sp)) if np.isfinite(sp).any() else None,
        }
        if u_all is not None and v_all is not None and good.any():
            rec["mean_u_m_s"] = float(np.mean(u_all[rows][good]))
            rec["mean_v_m_s"] = float(np.mean(v_all[rows][good]))
        out[d] = rec
    return out


def _distinct(a) -> int:
    """Number of distinct values of an integer array (``np.unique(a).size`` without its sort)."""
    import numpy as np

    if not a.size:
        return 0
    lo, hi = int(a.min()), int(a.max())
    if hi - lo > 4 * a.size + 1024:  # sparse values: sort
        return int(np.unique(a).size)
    return int(np.count_nonzero(np.bincount(a - lo)))


def format_summary(summary: dict) -> str:
    """The per-drifter summary as a text table (columns widen for long drifter names).

    The speed columns carry the names of their ``summary.json`` keys.
    """
    from driftproc.textfmt import format_table

    def f(x, fmt):
        return None if x is None else format(x, fmt)

    header = ["drifter", "fixes", "rejected", "filled", "gaps", "long", "segs", "surf_ev", "surf_s",
              "mean_speed_m_s", "max_speed_m_s"]
    rows = [[d, r["fixes"], r["rejected"], r["samples_filled"], r["gaps_filled"], r["long_gaps"], r["segments"],
             r["surfing_events"], f(r["surfing_s"], ".0f"), f(r["mean_speed_m_s"], ".3f"),
             f(r["max_speed_m_s"], ".3f")] for d, r in summary["drifters"].items()]
    return "\n".join([
        format_table(header, [[c if c is None else str(c) for c in row] for row in rows]),
        "",
        "filled: samples filled across short gaps; gaps: short gaps filled; long: long gaps (track split); "
        "speeds in m/s, filter edge zones excluded",
    ])


def format_windows(summary: dict) -> str:
    """The in-water windows of a run and what was cut, as text (stdout of ``driftproc run``)."""
    from driftproc.textfmt import format_table

    mode = summary.get("windows_mode")
    src = f"sheet {summary['deployment_sheet']}" if summary.get("deployment_sheet") else f"window {mode}"
    lines = [f"in-water windows ({src}):"]
    if summary.get("windows"):
        lines.append(format_table(["drifter", "start", "end", "source"],
                                  [[w["drifter"], w["start"], w["end"], w.get("source", "")]
                                   for w in summary["windows"]], align="<<<<"))
    cuts = summary.get("cuts") or []
    if cuts:
        lines.append(f"cut ({len(cuts)}):")
        lines.append(format_table(["drifter", "start", "end", "kind", "why"],
                                  [[c["drifter"], c["start"], c["end"], c["kind"], c["why"]] for c in cuts],
                                  align="<<<<<"))
    if summary.get("spikes"):
        lines.append(f"position spikes rejected: {sum(int(s.get('fixes', 1)) for s in summary['spikes'])} fix(es) "
                     f"in {len(summary['spikes'])} spike(s)")
    return "\n".join(lines) + "\n"



# ----------------------------------------------------------------------------- the run
def _usable(track) -> int:
    """Number of fixes in an ingest table that QC did not reject."""
    if "rejected" not in track.columns:
        return len(track)
    return int((~track["rejected"].to_numpy(dtype=bool)).sum())


def _prepare_outdir(out: Path, names: list[str], overwrite: bool) -> tuple[Path, bool]:
    """Create ``out``, refuse existing outputs (unless an interrupted run's), mark it; -> (marker, overwrite)."""
    from driftproc.errors import OutputError
    from driftproc.io.stagefile import check_output_path

    if out.exists() and not out.is_dir():
        raise OutputError(f"{out} exists and is not a folder")
    marker = out / INCOMPLETE_MARKER
    resume = marker.exists()
    if resume:
        log.warning("%s: replacing the files of an interrupted run", out)
    for n in names:  # refuse before any work is done
        check_output_path(out / n, overwrite or resume)
    try:
        out.mkdir(parents=True, exist_ok=True)
        marker.write_text("driftproc run in progress (or interrupted); the next run replaces these files\n")
    except OSError as e:
        raise OutputError(f"{out}: cannot write: {e.strerror or e}") from None
    return marker, overwrite or resume


def run_deployment(
    inputs: Iterable[str | os.PathLike],
    outdir: str | os.PathLike,
    *,
    config: dict | str | os.PathLike | None = None,
    overwrite: bool = False,
    figure: bool = True,
    local_frame: bool = True,
    keep_stages: bool = False,
    keep_frames: bool = True,
    on_step: Callable[[str], None] | None = None,
    config_source: str | None = None,
    figure_worker: bool = False,
) -> RunResult:
    """Raw logs -> ingest -> gaps -> surfing -> filter -> velocity, with summary and figure, into ``outdir``.

    Parameters
    ----------
    inputs : sequence of path
        Log files, or folders of logs (their regular, non-hidden files).
    outdir : path
        Output folder (created if needed).
    config : dict, path or None
        A TOML config (path) or its parsed content: the ``[ingest]``, ``[gaps]``,
        ``[surfing]``, ``[filter]``, ``[velocity]`` tables give the stages'
        parameters (defaults everywhere without).  Other tables are ignored.
    overwrite : bool
        Replace the outputs of a finished run.
    figure : bool
        Draw ``trajectory.png``.
    local_frame : bool
        Draw it in the local shore frame when one is configured, else UTM.
    keep_stages : bool
        Write every stage's table (``ingest.parquet``, ``gaps.parquet``,
        ``surfing.parquet``, ``filtered.parquet``) besides ``velocity.parquet``.
    keep_frames : bool
        Return every stage's table in ``RunResult.frames`` (default); False
        keeps only the velocity table, so a run holds one or two tables at a
        time (the commands use this: 1e6 epochs then peak under 1 GB).
    on_step : callable, optional
        Called with each step's name when it is done (a progress bar).
    config_source : str, optional
        The config's name in messages (default: its path, or ``config``).
    figure_worker : bool
        Draw the figures in a forked process that imports matplotlib while the chain runs
        (:mod:`driftproc._figworker`; Linux, inputs up to 1 GB of logs, else in this process; the
        columns drawn reach it in the message, or from 64 kB through a shared file).  The
        command line turns it on; a library caller with threads of its own should not fork.

    Returns
    -------
    RunResult

    Raises
    ------
    RunFailed
        With ``stage`` (``config``, ``outputs``, ``ingest``, ``gaps``,
        ``surfing``, ``filter``, ``velocity``, ``figure``, ``summary``) and
        ``file``: a bad config, an existing output, no readable input or no
        usable fix, a stage's error, a failed write.
    """
    paths = [str(i) for i in inputs]
    out = Path(outdir)
    step = on_step or (lambda name: None)
    # the worker starts before the config is read: reading it imports the stages (and pandas),
    # which the worker does not need
    worker = _start_figure_worker(paths) if figure and figure_worker else None
    # pandas and the stages (0.4-0.5 s of imports) load on a second core while the logs are read
    # (the ingest does not use them); the first stage waits for them if they are not loaded yet
    importer = import_in_background(_STAGE_MODULES)
    try:
        try:
            tables, source = resolve_config(config, config_source)
        except ConfigError as e:
            where = None if isinstance(config, dict) or config is None else str(config)
            raise RunFailed(str(e), "config", where) from None
        names = output_names(figure, keep_stages)
        created = not out.exists()
        try:
            marker, overwrite = _prepare_outdir(out, names, overwrite)
        except DriftprocError as e:
            raise RunFailed(str(e), "outputs", str(out)) from None
        return _run(paths, out, tables, source, names, created, marker, overwrite, figure, local_frame,
                    keep_stages, keep_frames, step, worker)
    finally:
        if worker is not None:
            worker.close()
        if importer is not None:
            importer.join()


#: what the processing stages import (their modules first import pandas)
_STAGE_MODULES = ("pandas", "driftproc.stages.chain",
                  *(s.function.split(":")[0] for s in STAGES if s.requires is not None), "pyarrow.parquet")


def _start_figure_worker(paths: list[str]):
    from driftproc._figworker import WARM_NOW_MAX_BYTES, FigureWorker, worker_wanted
    from driftproc.stages.ingest import expand_inputs

    try:  # the logs the ingest will read (a folder's notes and outputs do not count)
        size = sum(p.stat().st_size for p in expand_inputs(paths))
    except (DriftprocError, OSError):
        return None  # the ingest names what cannot be read
    if not worker_wanted(size):
        return None
    try:
        return FigureWorker(warm_now=size <= WARM_NOW_MAX_BYTES)  # a large input's: after the parse
    except OSError as e:  # cannot fork (limits): draw in-process
        log.debug("no figure worker: %s", e)
        return None


def _run(paths, out, tables, source, names, created, marker, overwrite, figure, local_frame, keep_stages,
         keep_frames, step, worker) -> RunResult:
    from driftproc._figworker import AT_ONCE_MAX_ROWS
    from driftproc._memory import release_free_memory
    from driftproc.io.stagefile import atomic_write, sha256_file, write_stage

    # ingest first: nothing but the marker is written before the logs proved usable
    ingest = stage_spec("ingest")
    try:
        # a large input's figure process imports matplotlib once the logs are parsed: the parse
        # keeps both cores busy, the QC, projection, windows and stages that follow only one
        res = ingest.load()(paths, config=tables["ingest"], on_read=worker.warm if worker is not None else None)
    except ConfigError as e:  # a bad deployment sheet or ingest setting: a usage error
        _abandon(marker, created)
        sheet = tables["ingest"].deployments
        raise RunFailed(str(e), "sheet" if sheet and str(sheet) in str(e) else "config",
                        str(sheet) if sheet else None) from None
    except (DriftprocError, ValueError) as e:
        _abandon(marker, created)
        raise RunFailed(str(e), "ingest", ", ".join(paths)) from None
    for path, msg in res.errors:
        log.error("%s: %s", path, msg)
    if _usable(res.track) == 0:
        _abandon(marker, created)
        raise RunFailed(f"no usable fix in {', '.join(paths)} ({_rejection_reasons(res)}); nothing written",
                        "ingest", ", ".join(paths))
    release_free_memory()  # the readers' buffers are gone
    stage_text = {"ingest": ingest.format_report(res)}
    log.info("%s", stage_text["ingest"])
    step("ingest")

    from driftproc.stages.chain import apply_stage  # imports pandas (loaded meanwhile by `importer`)

    written: list[Path] = []
    # Stage files are written by one background thread while the next stage computes (pyarrow
    # releases the GIL); each write is atomic, and leaving the pool waits for pending ones.
    pool = ThreadPoolExecutor(max_workers=1, thread_name_prefix="driftproc-write")
    pending: list[tuple[str, Path, Future]] = []

    def _write(df_, path_, meta_, ins, last=False):
        write_stage(df_, path_, meta=meta_, overwrite=overwrite, inputs=ins)
        # the next stage's history names this file by its hash; the last file has no reader
        # (hashing 60 MB at 1e6 epochs: 0.13 s)
        return None if last else {"path": str(path_), "sha256": sha256_file(path_)}

    def _wait(name: str, path: Path, fut: Future):
        try:
            rec = fut.result()
        except (DriftprocError, ValueError, OSError) as e:
            raise RunFailed(str(e), name, str(path)) from None
        written.append(path)
        return rec

    try:
        # What the summary and figures need is taken from each table as it passes; the tables
        # themselves are kept only with keep_frames (each is 100-180 MB at 1e6 epochs).
        ing_sum = ingest_summary(res.columns)
        spikes = _spike_fixes(res.track) if figure else None  # marked on the trajectory figure
        frames = {"ingest": res.track} if keep_frames else {}
        reports: dict[str, dict] = {}
        df, meta = res.track, res.meta
        gaps_df = marks = None
        jobs: list = []
        sent = False
        if keep_stages:
            p = out / ingest.file
            pending.append(("ingest", p, pool.submit(_write, res.track, p, res.meta, paths)))
        order = processing_stages()
        for name in order:
            spec = stage_spec(name)
            last = name == order[-1]
            try:
                df, meta = apply_stage(name, df, meta, tables[name], inputs=(), where=source)
            except (DriftprocError, ValueError) as e:
                raise RunFailed(str(e), name, str(out / spec.file)) from None
            # the history names the previous stage's file and its hash when it is on disk
            # (a stage whose table is not kept has no file: its record stands in the history)
            meta.history[-1]["inputs"] = [_wait(*pending.pop())] if pending else []
            if not keep_frames and name == order[0]:
                res.track = res.track.iloc[:0]  # the ingest table is summarised and written: let it go
            reports[name] = meta.extra.get(name, {})
            if keep_frames or last:
                frames[name] = df
            if name == "gaps":
                gaps_df = df
            elif name == "surfing" and gaps_df is not None:
                # surfing samples at their positions before rejection (the rows of the gaps table)
                marks = gaps_df.loc[df["surfing"].to_numpy(dtype=bool)].assign(surfing=True)
                gaps_df = None
            stage_text[name] = spec.format_report(reports[name])
            log.info("%s", stage_text[name])
            if last and figure:
                # the worker draws from here on, while this process writes the velocity file and
                # the summary (sent before the write is queued: the write's table conversion
                # holds the GIL, and the figures are the run's longest task)
                jobs = _figure_jobs(out, df, marks, spikes, len(ing_sum), res.windows, paths, local_frame, meta)
                sent = worker is not None and worker.submit(jobs, at_once=len(df) < AT_ONCE_MAX_ROWS)
            if keep_stages or last:
                p = out / spec.file
                pending.append((name, p, pool.submit(_write, df, p, meta, [], last)))
            release_free_memory()  # the previous stage's table is gone: give its pages back
            step(name)
        summary = _summary(paths, out, res, ing_sum, reports, frames["velocity"], meta, keep_stages)
        text = format_summary(summary)
        if summary.get("windows_mode"):  # the windows used and every cut, above the table
            text = format_windows(summary) + "\n" + text
        try:
            atomic_write(out / "summary.txt", lambda f: f.write((text + "\n").encode()))
        except DriftprocError as e:
            raise RunFailed(str(e), "summary", str(out / "summary.txt")) from None
        if figure and not sent:  # no worker: drawn here, while the velocity file is written
            _draw(jobs, {})
        while pending:  # the velocity file: raise its error here, if any
            _wait(*pending.pop(0))
        if figure:
            if sent:  # what the worker did not draw is drawn here
                _draw(jobs, worker.collect())
            written.extend(out / n for n in FIGURE_FILES)
            step("figure")
        # summary.json last: its presence means the run finished
        try:
            atomic_write(out / "summary.json",
                         lambda f: f.write(json.dumps(summary, indent=2, default=str).encode()))
        except DriftprocError as e:
            raise RunFailed(str(e), "summary", str(out / "summary.json")) from None
        step("summary")
        marker.unlink()
    finally:
        pool.shutdown(wait=True)
    outputs = [out / n for n in names]
    return RunResult(outdir=out, outputs=outputs, summary=summary, text=text, stage_text=stage_text,
                     unreadable=list(res.errors), frames=frames, reports=reports)


def _rejection_reasons(res) -> str:
    """Why an ingest result holds no usable fix: per drifter, the fixes rejected and the main reasons."""
    parts = [f"{f}: {m}" for f, m in res.errors]
    for d in res.drifters:
        top = sorted(d.get("rejected_by_reason", {}).items(), key=lambda kv: -kv[1])[:3]
        reasons = ", ".join(f"{k} {v}" for k, v in top)
        parts.append(f"{d['drifter']}: {d['rejected']} of {d['fixes']} fixes rejected"
                     + (f" ({reasons})" if reasons else ""))
    return "; ".join(parts) or "no fixes"


def _abandon(marker: Path, created: bool) -> None:
    """Undo what a run that wrote nothing did: its marker, and the folder if this run created it."""
    try:
        marker.unlink()
        if created:
            marker.parent.rmdir()  # empty: nothing else was written
    except OSError:
        pass


def _summary(inputs, out: Path, res, ing_sum: dict, reports: dict, velocity, meta, keep_stages: bool) -> dict:
    return {
        "inputs": list(inputs),
        "output": str(out),
        "crs_epsg": res.meta.crs_epsg,
        "frame": res.meta.frame,
        "unreadable": [{"file": f, "error": m} for f, m in res.errors],
        # the in-water windows used (a deployment sheet's, or detected), every cut and every spike
        "windows_mode": (res.meta.extra.get("windows") or {}).get("mode"),
        "deployment_sheet": (res.meta.extra.get("windows") or {}).get("sheet"),
        "windows": list(res.windows),
        "cuts": list(res.cuts),
        "spikes": list(res.spikes),
        "drifters": drifter_summary(ing_sum, reports["gaps"], reports["surfing"], velocity),
        "surfing_events": reports["surfing"].get("events", []),
        "not_surfing": reports["surfing"].get("not_surfing", []),
        "stage_files": [s.file for s in STAGES] if keep_stages else [STAGES[-1].file],
        "parameters": {r["stage"]: r["parameters"] for r in meta.history},
    }


def _spike_fixes(track):
    """The ingest table's rows flagged SPIKE (rejected before the grid, so absent from velocity)."""
    import numpy as np

    from driftproc.schema import Flag

    if not len(track) or "flag" not in track.columns:
        return None
    rows = (track["flag"].to_numpy(np.uint32) & np.uint32(Flag.SPIKE)) != 0
    return track.loc[rows] if rows.any() else None


def _figure_jobs(out: Path, velocity, marks, spikes, n_drifters: int, windows_used, inputs, local_frame: bool,
                 meta) -> list:
    """The run's figures as ``(file name, draw function, args, kwargs)``.

    ``n_drifters`` is the number of drifters in the summary (the title's), ``windows_used`` the
    in-water windows of the summary (shaded on the time series).
    """
    from driftproc.plots.data import figure_data
    from driftproc.plots.timeseries import save_timeseries_figure
    from driftproc.plots.trajectory import save_trajectory_figure

    title = f"{n_drifters} drifter(s), {Path(str(inputs[0])).name}"
    windows = [(w["drifter"], w["start"], w["end"]) for w in windows_used or []] or None
    common = {"local": local_frame, "title": title}
    # the columns drawn, as numpy arrays: the figure worker draws them without importing pandas
    data = figure_data(velocity, surfing=marks, spikes=spikes)
    return [
        ("trajectory.png", save_trajectory_figure, (data, out / "trajectory.png"),
         {**common, "frame": meta.frame, "crs_epsg": meta.crs_epsg}),
        ("timeseries.png", save_timeseries_figure, (data, out / "timeseries.png"), {**common, "windows": windows}),
    ]


def _draw(jobs: list, done: dict) -> None:
    """Draw every job ``done`` does not answer; raise a figure's error as :class:`RunFailed`."""
    for name, draw, args, kwargs in jobs:
        if name in done:
            err = done[name]
        else:
            try:
                draw(*args, **kwargs)
                err = None
            except (DriftprocError, ValueError, OSError) as e:
                err = e
        if err is None:
            continue
        if isinstance(err, (DriftprocError, ValueError, OSError)):
            raise RunFailed(str(err), "figure", str(args[1])) from None
        raise err
