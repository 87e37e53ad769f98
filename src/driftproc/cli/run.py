"""``driftproc run``: the whole chain, ingest to velocity, into one folder.

Writes ``ingest.parquet``, ``gaps.parquet``, ``surfing.parquet``,
``filtered.parquet``, ``velocity.parquet``, ``summary.txt``, ``summary.json``
and ``trajectory.png`` into OUTDIR.  Each file is written atomically, so an
interrupted run leaves no partial file, and a rerun completes: the files of an
interrupted run are replaced by the next run even without ``--overwrite`` (a
hidden marker file, removed when a run finishes, tells them apart from a
finished run's, which are refused without ``--overwrite``).  ``summary.json`` is
written last.  Parameters come from the ``[ingest]``, ``[gaps]``, ``[surfing]``,
``[filter]``, ``[velocity]`` and ``[run]`` tables of ``--config``; an unknown
table or key is an error that names it.
"""

from __future__ import annotations

import json
import logging
import sys
from pathlib import Path

import click

from driftproc.cli.options import config_opt, handle_errors, overwrite_opt

log = logging.getLogger(__name__)

__all__ = ["run", "format_stage_report", "drifter_summary", "format_summary", "RUN_TABLES"]

#: the config tables `driftproc run` reads
RUN_TABLES = ("ingest", "gaps", "surfing", "filter", "velocity", "run")
#: hidden file present in OUTDIR while a run works (and after an interrupted one)
INCOMPLETE_MARKER = ".driftproc-run-incomplete"


# ----------------------------------------------------------------------------- reports
def format_stage_report(stage: str, rep: dict) -> str:
    """One stage's report as text (what the stage commands print)."""
    lines = []
    if stage == "gaps":
        lines.append(f"gaps: max gap {rep.get('max_gap_s')} s, {rep.get('method')} interpolation")
        for d, r in rep.get("drifters", {}).items():
            if r.get("dropped"):
                lines.append(f"  {d}: {r['usable']} usable fix(es), dropped")
                continue
            lines.append(
                f"  {d}: {r['usable']} usable of {r['fixes']} fixes, interval {r['interval_s']:g} s, "
                f"{r['gaps_filled']} gaps filled ({r['filled']} samples), {r['gaps_split']} long gaps, "
                f"{r['segments']} segment(s), longest gap {r['longest_gap_s']:g} s"
            )
    elif stage == "surfing":
        lines.append(
            f"surfing: threshold {rep['threshold_ms']:.2f} m/s ({rep['direction']}), window {rep['window_s']:g} s, "
            f"min {rep['min_duration_s']:g} s, margin {rep['margin_s']:g} s"
        )
        lines.append(
            f"  {rep['n_events']} event(s), {rep['surfing_samples']} samples flagged, "
            f"{rep['refilled_samples']} refilled, {rep['removed_samples']} removed (holes > {rep['max_gap_s']:g} s)"
        )
        if rep.get("events"):
            lines.append(f"  {'drifter':<8} {'start':<26} {'end':<26} {'dur_s':>6} {'max_ms':>7} {'mean_ms':>7}")
            for e in rep["events"]:
                mx = "" if e["max_speed_ms"] is None else f"{e['max_speed_ms']:.2f}"
                mn = "" if e["mean_speed_ms"] is None else f"{e['mean_speed_ms']:.2f}"
                lines.append(f"  {e['drifter']:<8} {e['start']:<26} {e['end']:<26} {e['duration_s']:>6.0f} {mx:>7} {mn:>7}")
    elif stage == "filter":
        st = ", ".join(f"{v:g} s" for v in rep.get("settling_time_s", {}).values()) or "-"
        lines.append(
            f"filter: Butterworth order {rep['order']}, cutoff {rep['cutoff_hz']:g} Hz, zero phase; "
            f"{rep['segments_filtered']} segment(s) filtered, {rep['segments_dropped']} dropped "
            f"(shorter than {rep['min_length_s']:g} s, {rep['samples_dropped']} samples); "
            f"settling time {st}, {rep['edge_samples']} edge samples"
        )
    elif stage == "velocity":
        ms = rep.get("mean_speed_ms")
        mx = rep.get("max_speed_ms")
        src = rep.get("source", "positions")
        how = f"{rep['scheme']} differences" if src == "positions" else f"source {src}"
        lines.append(
            f"velocity: {how}, {rep['samples_with_velocity']} samples with a velocity"
            + (f", mean speed {ms:.3f} m/s, max {mx:.3f} m/s" if ms is not None else "")
        )
        for d, r in (rep.get("doppler_fields") or {}).items():  # what each drifter's receiver measured
            rate = f" at {r['rate_hz']:.3g} Hz" if r.get("rate_hz") else ""
            lines.append(f"  {d}: receiver velocity {', '.join(r['fields']) or 'none'}{rate}")
        if rep.get("doppler_qc"):
            q = rep["doppler_qc"]
            lines.append(f"  Doppler QC: {q['missing']} missing, {q['stale']} stale, {q['spikes']} spikes, "
                         f"{q['too_fast']} too fast; {q['filled']} samples interpolated")
    else:
        lines.append(json.dumps(rep, default=str))
    return "\n".join(lines)


def drifter_summary(ingest_df, gaps_rep, surf_rep, vel_df) -> dict:
    """Per-drifter summary of a run (fixes, gaps, segments, surfing, speeds).

    Mean and maximum speed are over samples with a velocity outside the
    filter's edge zones (``edge`` false); ``max_speed_all_ms`` includes them.
    """
    import numpy as np

    out = {}
    names = sorted(set(map(str, ingest_df["drifter"].unique())))
    for d in names:
        ing = ingest_df[ingest_df["drifter"].astype(str) == d]
        g = gaps_rep.get("drifters", {}).get(d, {})
        s = surf_rep.get("drifters", {}).get(d, {})
        v = vel_df[vel_df["drifter"].astype(str) == d]
        sp = v["speed"].to_numpy(dtype=float) if len(v) else np.empty(0)
        edge = v["edge"].to_numpy(dtype=bool) if "edge" in v.columns and len(v) else np.zeros(sp.size, bool)
        good = np.isfinite(sp) & ~edge
        t = ing["time"].dropna()
        rec = {
            "fixes": int(len(ing)),
            "rejected": int(ing["rejected"].sum()) if "rejected" in ing.columns else 0,
            "start": t.min().isoformat() if len(t) else None,
            "end": t.max().isoformat() if len(t) else None,
            "interval_s": g.get("interval_s"),
            "gaps_filled": g.get("gaps_filled", 0),
            "samples_filled": g.get("filled", 0),
            "long_gaps": g.get("gaps_split", 0),
            "segments": int(v.loc[v["segment"] >= 0, "segment"].nunique()) if len(v) else 0,
            "surfing_events": s.get("events", 0),
            "surfing_s": s.get("surfing_s", 0.0),
            "samples_with_velocity": int(np.isfinite(sp).sum()),
            "mean_speed_ms": float(np.mean(sp[good])) if good.any() else None,
            "max_speed_ms": float(np.max(sp[good])) if good.any() else None,
            "max_speed_all_ms": float(np.nanmax(sp)) if np.isfinite(sp).any() else None,
        }
        if {"u", "v"} <= set(v.columns) and good.any():
            rec["mean_u_ms"] = float(np.mean(v["u"].to_numpy(dtype=float)[good]))
            rec["mean_v_ms"] = float(np.mean(v["v"].to_numpy(dtype=float)[good]))
        out[d] = rec
    return out


def format_summary(summary: dict) -> str:
    """The per-drifter summary as a text table."""

    def f(x, fmt):
        return "-" if x is None else format(x, fmt)

    hdr = (f"{'drifter':<10}{'fixes':>8}{'rejected':>9}{'filled':>8}{'gaps':>6}{'long':>6}{'segs':>6}"
           f"{'surf_ev':>8}{'surf_s':>8}{'mean_ms':>9}{'max_ms':>8}")
    lines = [hdr]
    for d, r in summary["drifters"].items():
        lines.append(
            f"{d:<10}{r['fixes']:>8}{r['rejected']:>9}{r['samples_filled']:>8}{r['gaps_filled']:>6}{r['long_gaps']:>6}"
            f"{r['segments']:>6}{r['surfing_events']:>8}{r['surfing_s']:>8.0f}{f(r['mean_speed_ms'], '.3f'):>9}"
            f"{f(r['max_speed_ms'], '.3f'):>8}"
        )
    lines.append("")
    lines.append("gaps: samples filled across short gaps, short gaps filled, long gaps (track split); "
                 "speeds exclude filter edge zones")
    return "\n".join(lines)


# ----------------------------------------------------------------------------- the command
def _stage_tables(cfg: dict, source: str) -> dict:
    from driftproc.config import check_keys
    from driftproc.errors import ConfigError
    from driftproc.stages.chain import stage_parameters

    from driftproc.cli.main import COMMANDS

    # other commands' tables may share the file (configs/default.toml holds them all)
    check_keys(cfg, set(RUN_TABLES) | set(COMMANDS), "top level", source=source)
    out = {}
    for s in ("gaps", "surfing", "filter", "velocity"):
        t = cfg.get(s, {})
        if not isinstance(t, dict):
            raise ConfigError(f"{source}: [{s}] must be a table")
        check_keys(t, stage_parameters(s), s, source=source)
        out[s] = dict(t)
    ing = cfg.get("ingest", {})
    if not isinstance(ing, dict):
        raise ConfigError(f"{source}: [ingest] must be a table")
    out["ingest"] = dict(ing)
    return out


class _Progress:
    """A tqdm bar over the run's steps, on a terminal only."""

    def __init__(self, steps, enabled):
        self.bar = None
        if enabled:
            from tqdm import tqdm

            self.bar = tqdm(total=len(steps), desc="driftproc run", unit="step", file=sys.stderr, leave=False)

    def step(self, name):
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
@click.option("--figure/--no-figure", default=True, show_default=True, help="Write trajectory.png.")
@click.option("--local/--utm", "local_frame", default=True, show_default=True,
              help="Draw the figure in the local frame when one is configured, else UTM.")
@click.option("--progress/--no-progress", default=None,
              help="Progress bar on stderr (default: only when stderr is a terminal).")
@config_opt
@overwrite_opt
@click.pass_context
@handle_errors
def run(ctx, inputs, output, figure, local_frame, progress, config, overwrite):
    """The whole chain, ingest -> gaps -> surfing -> filter -> velocity.

    INPUT... are raw logs or folders of logs.  Writes every stage's file,
    summary.txt, summary.json and trajectory.png into OUTPUT.  Parameters are
    read from the config's [ingest], [gaps], [surfing], [filter], [velocity]
    and [run] tables (defaults everywhere without --config).
    """
    from driftproc.errors import OutputError
    from driftproc.io.stagefile import atomic_write, check_output_path, write_stage
    from driftproc.stages.chain import STAGE_FILES, apply_stage
    from driftproc.stages.ingest import IngestConfig, format_report
    from driftproc.stages.ingest import ingest as run_ingest

    from driftproc.errors import ConfigError

    cfg = ctx.meta.get("driftproc_config", {}) or {}
    source = str(config or "config")
    try:  # a bad config is a usage error (exit 2), like a bad key in [run]
        tables = _stage_tables(cfg, source)
        icfg = IngestConfig.from_dict(tables["ingest"], source=source)
    except ConfigError as e:
        raise click.BadParameter(str(e), param_hint="'--config'") from None
    out = Path(output)
    if out.exists() and not out.is_dir():
        raise OutputError(f"{out} exists and is not a folder")
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise OutputError(f"{out}: cannot create folder: {e.strerror}") from None
    names = [*STAGE_FILES.values(), "summary.txt", "summary.json"] + (["trajectory.png"] if figure else [])
    # A run marks its folder while it works; the files of an interrupted run (marker still
    # there) are replaced by the next run without --overwrite, a finished run's are not.
    marker = out / INCOMPLETE_MARKER
    resume = marker.exists()
    if resume:
        log.warning("%s: replacing the files of an interrupted run", out)
    for n in names:  # refuse before any work is done
        check_output_path(out / n, overwrite or resume)
    overwrite = overwrite or resume
    try:
        marker.write_text("driftproc run in progress (or interrupted); the next run replaces these files\n")
    except OSError as e:
        raise OutputError(f"{out}: cannot write: {e.strerror}") from None
    verbosity = (ctx.obj or {}).get("verbosity", 0) if ctx.obj is not None else 0
    if progress is None:
        progress = sys.stderr.isatty() and verbosity >= 0
    steps = ["ingest", "gaps", "surfing", "filter", "velocity"] + (["figure"] if figure else []) + ["summary"]
    bar = _Progress(steps, progress)
    # Stage files are written by one background thread while the next stage computes (pyarrow
    # releases the GIL); each write is atomic, and leaving the `with` waits for pending ones.
    from concurrent.futures import ThreadPoolExecutor

    from driftproc.io.stagefile import sha256_file

    def _write(df_, path_, meta_, ins):
        write_stage(df_, path_, meta=meta_, overwrite=overwrite, inputs=ins)
        return {"path": str(path_), "sha256": sha256_file(path_)}

    pool = ThreadPoolExecutor(max_workers=1, thread_name_prefix="driftproc-write")
    try:
        res = run_ingest(list(inputs), config=icfg)
        p_ing = out / STAGE_FILES["ingest"]
        pending = pool.submit(_write, res.track, p_ing, res.meta, inputs)
        log.info("%s", format_report(res))
        for path, msg in res.errors:
            log.error("%s: %s", path, msg)
        bar.step("ingest")
        df, meta = res.track, res.meta
        frames, reports = {"ingest": res.track}, {}
        for s in ("gaps", "surfing", "filter", "velocity"):
            params = dict(tables[s])
            df, meta = apply_stage(s, df, meta, params, inputs=(), where=source)
            # the history records the previous stage's file and its hash once it is on disk
            meta.history[-1]["inputs"] = [pending.result()]
            p = out / STAGE_FILES[s]
            pending = pool.submit(_write, df, p, meta, [])
            frames[s], reports[s] = df, meta.extra.get(s, {})
            log.info("%s", format_stage_report(s, reports[s]))
            bar.step(s)
        summary = {
            "inputs": [str(i) for i in inputs],
            "output": str(out),
            "crs_epsg": res.meta.crs_epsg,
            "frame": res.meta.frame,
            "unreadable": [{"file": f, "error": m} for f, m in res.errors],
            "drifters": drifter_summary(res.track, reports["gaps"], reports["surfing"], frames["velocity"]),
            "surfing_events": reports["surfing"].get("events", []),
            "parameters": {r["stage"]: r["parameters"] for r in meta.history},
        }
        text = format_summary(summary)
        atomic_write(out / "summary.txt", lambda f: f.write((text + "\n").encode()))
        if figure:
            from driftproc.plots.trajectory import save_trajectory_figure

            title = f"{len(summary['drifters'])} drifter(s), {Path(str(inputs[0])).name}"
            # surfing samples at their positions before rejection (same rows as the surfing table)
            marks = frames["gaps"].assign(surfing=frames["surfing"]["surfing"].to_numpy())
            save_trajectory_figure(frames["velocity"], out / "trajectory.png", local=local_frame,
                                   surfing=marks, title=title)
            bar.step("figure")
        pending.result()  # the velocity file: raise its error here, if any
        # summary.json last: its presence means the run finished
        atomic_write(out / "summary.json", lambda f: f.write(json.dumps(summary, indent=2, default=str).encode()))
        bar.step("summary")
        marker.unlink()
    finally:
        pool.shutdown(wait=True)
        bar.close()
    click.echo(text)
    click.echo(f"wrote {len(names)} files to {out}/")
    if res.errors:
        click.echo(f"error: {len(res.errors)} input file(s) could not be read: "
                   + "; ".join(m for _, m in res.errors), err=True)
        ctx.exit(1)


run.config_tables = RUN_TABLES
run.config_subtables = ()
