"""``driftproc simulate``: the drifter-response simulator (paper section 3).

Subcommands::

    driftproc simulate wave  --height H --period T --depth h [--json]
    driftproc simulate run   --height 1.0 --period 10 --roller 4 --parachutes 2 --current -0.5 -o OUT.parquet
    driftproc simulate sweep [configs/table1.toml] -o OUTDIR
    driftproc simulate animate --height 1 --period 10 --roller 4 -o fig6.png|fig6.gif

Heavy modules (numpy, numba kernels, matplotlib) are imported inside the
commands.
"""

from __future__ import annotations

import json
import logging
import math
import os
import sys
import time
from pathlib import Path

import click

from driftproc.cli.options import config_opt, finite, handle_errors, nonneg, overwrite_opt, positive

log = logging.getLogger(__name__)

__all__ = ["simulate"]

#: files written by ``simulate sweep`` into OUTDIR
SWEEP_FILES = ("sweep.parquet", "sweep.csv", "fig7.png")


def _echo_json(d: dict) -> None:
    from driftproc.sim.output import jsonable

    click.echo(json.dumps(jsonable(d), sort_keys=False))


@click.group(name="simulate")
def simulate():
    """Drifter-response simulator (Johnson & Pattiaratchi 2004, section 3).

    A receiver with 0-3 parachutes and a weight, as connected rigid bodies in
    first-order cnoidal waves with a roller, an undertow and a mean current.
    """


# --------------------------------------------------------------------------- wave
@simulate.command()
@click.option("--height", "height_m", type=float, required=True, callback=positive, help="Wave height H, m.")
@click.option("--period", "period_s", type=float, required=True, callback=positive, help="Wave period T, s.")
@click.option("--depth", "depth_m", type=float, required=True, callback=positive, help="Mean water depth h, m.")
@click.option("--current", "current_ms", type=float, default=0.0, show_default=True, callback=finite,
              help="Depth- and wave-averaged current U, m/s (positive onshore).")
@click.option("--period-frame", type=click.Choice(["absolute", "intrinsic"]), default="absolute", show_default=True,
              help="T seen by a fixed observer (L = (C+U) T) or moving with the current (L = C T).")
@click.option("--celerity", type=click.Choice(["linear", "sqrt"]), default="linear", show_default=True,
              help="First-order celerity C = c0 (1 + eps C1) or its square-root form.")
@click.option("--json", "as_json", is_flag=True, help="Print one JSON object.")
@config_opt
@handle_errors
def wave(height_m, period_s, depth_m, current_ms, period_frame, celerity, as_json, config):
    """First-order cnoidal wave: m, wavelength, celerity, crest, trough, flux.

    Elevations are relative to mean water level; the flux is the wave volume
    flux above trough (m^2/s) and its mass flux (kg/m/s).
    """
    from driftproc.sim.waves import solve_cnoidal

    w = solve_cnoidal(height_m, period_s, depth_m, current_ms=current_ms, period_frame=period_frame,
                      celerity=celerity)
    d = w.to_dict()
    d["mass_flux_kgms"] = 1025.0 * w.volume_flux_m2s
    d["wavenumber_radm"] = 2 * math.pi / w.wavelength_m
    _warn_breaking(height_m, depth_m)
    if as_json:
        _echo_json(d)
        return
    click.echo(f"first-order cnoidal wave H = {height_m:g} m, T = {period_s:g} s, h = {depth_m:g} m, "
               f"U = {current_ms:g} m/s ({period_frame} period)")
    click.echo(f"  m1 = 1 - m        {w.m1:.4g}   (K = {w.K:.4f}, Ursell {w.ursell:.4g})")
    click.echo(f"  wavelength        {w.wavelength_m:.4f} m")
    click.echo(f"  celerity          {w.celerity_ms:.4f} m/s intrinsic, {w.celerity_earth_ms:.4f} m/s over the bed")
    click.echo(f"  crest / trough    {w.crest_m:+.4f} / {w.trough_m:+.4f} m (MWL)")
    click.echo(f"  volume flux       {w.volume_flux_m2s:.4g} m^2/s above trough ({d['mass_flux_kgms']:.4g} kg/m/s)")


# --------------------------------------------------------------------------- shared options
def _flow_options(f):
    opts = [
        click.option("--height", "height_m", type=float, default=1.0, show_default=True, callback=nonneg,
                     help="Wave height H, m (0: still water)."),
        click.option("--period", "period_s", type=float, default=10.0, show_default=True, callback=positive,
                     help="Wave period T, s."),
        click.option("--depth", "depth_m", type=float, default=None, callback=positive,
                     help="Mean depth h, m [default: H / breaking ratio; 1 m without waves]."),
        click.option("--breaking-ratio", type=float, default=0.6, show_default=True, callback=positive,
                     help="H/h used when --depth is not given."),
        click.option("--roller", "roller_c", type=float, default=0.0, show_default=True, callback=nonneg,
                     help="Roller area parameter c (area c H^2 / 4 by default; 0: no roller)."),
        click.option("--current", "current_ms", type=float, default=0.0, show_default=True, callback=finite,
                     help="Depth- and wave-averaged current U, m/s (positive onshore)."),
        click.option("--release-phase", type=float, default=0.5, show_default=True, callback=finite,
                     help="Release position, fraction of a wavelength ahead of the crest."),
        click.option("--assembly", "assembly_file", type=click.Path(exists=True, dir_okay=False), default=None,
                     help="Assembly/flow/numerics TOML (default: the paper's values, configs/assembly.toml)."),
        click.option("--dt", "dt_s", type=float, default=None, callback=positive,
                     help="RK4 time step, s [default from the assembly file: 0.002]."),
    ]
    for opt in reversed(opts):  # decorators apply bottom-up; keep --height first in --help
        f = opt(f)
    return f


def _sim_config(assembly_file, dt_s):
    from dataclasses import replace

    from driftproc.sim.sweep import load_sim_config

    cfg = load_sim_config(assembly_file)
    if dt_s is not None:
        cfg = replace(cfg, numerics=replace(cfg.numerics, dt_s=dt_s))
    return cfg


# --------------------------------------------------------------------------- run
@simulate.command()
@_flow_options
@click.option("--parachutes", "n_parachutes", type=click.IntRange(0, 3), default=2, show_default=True,
              help="Number of parachutes (0: receiver alone).")
@click.option("-o", "--output", "output", required=True, type=click.Path(dir_okay=False),
              help="Parquet file for the element trajectories.")
@overwrite_opt
@click.option("--json", "as_json", is_flag=True, help="Print the result as one JSON object.")
@config_opt
@handle_errors
def run(height_m, period_s, depth_m, breaking_ratio, roller_c, current_ms, release_phase, assembly_file, dt_s,
        n_parachutes, output, overwrite, as_json, config):
    """One simulation: wave-averaged drifter velocity and its error against U.

    The error (drifter velocity minus the depth- and wave-averaged current,
    positive onshore; the Fig. 7 quantity) is averaged over whole wave
    encounters after a spin-up.  Element trajectories (positions, angles,
    velocities) are written to OUTPUT as Parquet.
    """
    from driftproc.io.stagefile import check_output_path
    from driftproc.sim.output import write_parquet
    from driftproc.sim.sweep import simulate_one

    check_output_path(output, overwrite)
    cfg = _sim_config(assembly_file, dt_s)
    t0 = time.perf_counter()
    res, traj = simulate_one(height_m=height_m, period_s=period_s, roller_c=roller_c, n_parachutes=n_parachutes,
                             current_ms=current_ms, depth_m=depth_m, breaking_ratio=breaking_ratio,
                             release_phase=release_phase, config=cfg)
    elapsed = time.perf_counter() - t0
    out = {
        "drifter_velocity_ms": res["drift_ms"],
        "current_ms": res["current_ms"],
        "error_ms": res["error_ms"],
        "drifter_velocity_window_ms": res["drift_window_ms"],
        "error_window_ms": res["error_window_ms"],
        "n_encounters": res["n_encounters"],
        "averaging_start_s": res["t_start_s"],
        "averaging_end_s": res["t_end_s"],
        "captured": res["captured"],
        "blew_up": res["blew_up"],
        "height_m": res["height_m"],
        "period_s": res["period_s"],
        "depth_m": res["depth_m"],
        "roller_c": res["roller_c"],
        "n_parachutes": res["n_parachutes"],
        "wavelength_m": res["wavelength_m"],
        "celerity_ms": res["celerity_ms"],
        "max_tether_strain": res["max_tether_strain"],
        "dt_s": res["dt_s"],
        "output": str(output),
    }
    write_parquet(traj, output, kind="simulate.run", meta={"result": out, "config": cfg.to_dict()},
                  overwrite=overwrite)
    log.info("simulated %.0f s in %.2f s", res["t_end_s"] if res["t_end_s"] == res["t_end_s"] else 0, elapsed)
    _warn_breaking(res["height_m"], res["depth_m"])
    status = _run_status(res, cfg)
    out["stability"], out["stability_reason"] = status
    if status[0] == "blew_up":
        log.warning("stability: blew up: %s; try a smaller --dt", status[1])
    elif status[0] != "ok":
        log.warning("stability: %s: %s", status[0], status[1])
    if as_json:
        _echo_json(out)
        _fail_on_nan(out)
        return
    click.echo(f"drifter velocity {out['drifter_velocity_ms']:+.4f} m/s, current {current_ms:+.4f} m/s, "
               f"error {out['error_ms']:+.4f} m/s (over {int(res['n_encounters'])} encounters)")
    click.echo(f"trajectories: {output}")
    click.echo(f"stability: {status[0]}" + (f" ({status[1]})" if status[1] else
               f" (dt {res['dt_s'] * 1e3:.3g} ms, largest tether strain {res['max_tether_strain']:.2f})"))
    _fail_on_nan(out)


def _run_status(res: dict, cfg) -> tuple[str, str]:
    """(status, reason) of one run, see :mod:`driftproc.sim.stability`."""
    import pandas as pd

    from driftproc.sim.stability import classify_runs

    c = classify_runs(pd.DataFrame([res]), cfg).iloc[0]
    return str(c.status), str(c.reason)


#: depth-limited breaking: no steady wave is higher than about 0.78 h (McCowan); the paper's
#: surfzone waves use H = 0.6 h
BREAKING_RATIO = 0.78


def _warn_breaking(height_m: float, depth_m: float) -> None:
    if depth_m and height_m / depth_m > BREAKING_RATIO:
        log.warning("H/h = %.2f is past depth-limited breaking (about %.2f): a first-order cnoidal wave "
                    "this steep is outside the theory's validity", height_m / depth_m, BREAKING_RATIO)


def _fail_on_nan(out: dict) -> None:
    """A run without a finite drift velocity is a failure, not a result (exit 1)."""
    v = out.get("drifter_velocity_ms")
    if v is None or not math.isfinite(v):
        why = "the integration blew up (try a smaller --dt)" if out.get("blew_up") else "no finite drift velocity"
        raise click.ClickException(f"simulation failed: {why}; the trajectories written are for diagnosis only")


# --------------------------------------------------------------------------- sweep
@simulate.command(short_help="The Table 1 sweep: results table and the Fig. 7 grid.")
@click.argument("sweep_file", required=False, type=click.Path(exists=True, dir_okay=False))
@click.option("-o", "--output", "outdir", required=True, type=click.Path(file_okay=False),
              help="Folder for sweep.parquet, sweep.csv and fig7.png.")
@overwrite_opt
@click.option("--workers", type=click.IntRange(1, None), default=None,
              help="Threads running chunks [default: CPU count].")
@click.option("--chunk-size", type=click.IntRange(1, None), default=8, show_default=True,
              help="Simulations per chunk.")
@click.option("--progress/--no-progress", default=None,
              help="Progress bar on stderr [default: only when stderr is a terminal].")
@click.option("--scheduler", "scheduler", default=None, metavar="ADDRESS",
              help="A running Dask scheduler (tcp://host:8786): chunks are distributed to its "
                   "workers [default: threads on this machine].")
@config_opt
@handle_errors
def sweep(sweep_file, outdir, overwrite, workers, chunk_size, progress, scheduler, config):
    """The Table 1 sweep and the Fig. 7 grid.

    SWEEP_FILE is a TOML file with a [sweep] table (default: the paper's
    Table 1, as in configs/table1.toml).  Writes a results table (Parquet and
    CSV) and the Fig. 7 figure into OUTPUT.
    """
    from driftproc.io.stagefile import check_output_path
    from driftproc.sim.output import save_figure, write_csv, write_parquet
    from driftproc.sim.plots import plot_fig7
    from driftproc.sim.sweep import load_sweep, run_sweep, sweep_table

    outdir = Path(outdir)
    for name in SWEEP_FILES:
        check_output_path(outdir / name, overwrite)
    spec, cfg = load_sweep(sweep_file)
    params = sweep_table(spec, cfg)
    bar = _progress_bar(progress, len(params), "sweep")
    client = None
    if scheduler:
        try:
            from distributed import Client
        except ImportError:  # pragma: no cover - dask[distributed] is a core dependency
            raise click.ClickException(
                "--scheduler needs dask.distributed (pip install 'dask[distributed]')") from None
        try:
            client = Client(scheduler, timeout="10s")
        except (OSError, TimeoutError) as e:
            raise click.ClickException(f"cannot reach the Dask scheduler at {scheduler}: {e}") from None
    t0 = time.perf_counter()
    try:
        res = run_sweep(params, cfg, chunk_size=chunk_size, workers=workers, scheduler=client,
                        progress=bar.update if bar is not None else None)
    finally:
        if bar is not None:
            bar.close()
        if client is not None:
            client.close()
    elapsed = time.perf_counter() - t0
    meta = {"sweep": spec.__dict__, "config": cfg.to_dict(), "elapsed_s": elapsed,
            "sweep_file": str(sweep_file) if sweep_file else None, "scheduler": scheduler}
    write_parquet(res, outdir / "sweep.parquet", kind="simulate.sweep", meta=meta, overwrite=overwrite)
    write_csv(res, outdir / "sweep.csv", overwrite=overwrite)
    save_figure(plot_fig7(res), outdir / "fig7.png", overwrite=overwrite)
    from driftproc.sim.stability import stability_line

    click.echo(f"{len(res)} simulations in {elapsed:.1f} s")
    click.echo(stability_line(res, cfg))
    click.echo(f"results: {outdir / 'sweep.parquet'}, {outdir / 'sweep.csv'}; figure: {outdir / 'fig7.png'}")


def _stderr_is_terminal() -> bool:
    return sys.stderr.isatty()


def _progress_bar(progress: bool | None, total: int, desc: str):
    """A tqdm bar on stderr, or None.

    Default (``progress`` None): only when stderr is a terminal and ``-q`` was not given.
    """
    if progress is None:
        ctx = click.get_current_context(silent=True)
        root = ctx.find_root().obj if ctx is not None else None
        quiet = isinstance(root, dict) and root.get("verbosity", 0) < 0
        progress = _stderr_is_terminal() and not quiet
    if not progress:
        return None
    from tqdm import tqdm

    return tqdm(total=total, unit="sim", file=sys.stderr, desc=desc)


# --------------------------------------------------------------------------- bias
def _currents(ctx, param, value):
    from driftproc.sim.bias import parse_currents

    try:
        return parse_currents(str(value))
    except ValueError as e:
        raise click.BadParameter(str(e), ctx=ctx, param=param) from None


def _phases(ctx, param, value):
    try:
        out = [float(v) for v in str(value).split(",") if v.strip()]
    except ValueError:
        raise click.BadParameter(f"must be a comma-separated list of fractions of a wavelength, got {value!r}",
                                 ctx=ctx, param=param) from None
    if not out or any(not math.isfinite(v) for v in out):
        raise click.BadParameter(f"must be finite fractions of a wavelength, got {value!r}", ctx=ctx, param=param)
    return out


@simulate.command(short_help="The bias a day's waves imply: error against current, drifter = M U + I.")
@click.option("--height", "height_m", type=float, required=True, callback=nonneg,
              help="Wave height H, m (0: still water).")
@click.option("--period", "period_s", type=float, required=True, callback=positive, help="Wave period T, s.")
@click.option("--depth", "depth_m", type=float, default=None, callback=positive,
              help="Mean depth h, m [default: H / breaking ratio; 1 m without waves].")
@click.option("--breaking-ratio", type=float, default=0.6, show_default=True, callback=positive,
              help="H/h used when --depth is not given.")
@click.option("--roller", "roller_c", type=float, default=4.0, show_default=True, callback=nonneg,
              help="Roller area parameter c (0: no roller).")
@click.option("--parachutes", "n_parachutes", type=click.IntRange(0, 3), default=2, show_default=True,
              help="Number of parachutes (0: receiver alone).")
@click.option("--assembly", "assembly_file", type=click.Path(exists=True, dir_okay=False), default=None,
              help="Assembly/flow/numerics TOML (default: the paper's values, configs/assembly.toml).")
@click.option("--currents", "currents", default="-1:1:0.25", show_default=True, callback=_currents,
              help="Currents U, m/s (positive onshore): 'start:stop:step' or 'a,b,c'.")
@click.option("--release-phases", "release_phases", default="0.5", show_default=True, callback=_phases,
              help="Release positions (fractions of L ahead of the crest), averaged; comma-separated.")
@click.option("--dt", "dt_s", type=float, default=None, callback=positive,
              help="RK4 time step, s [default from the assembly file: 0.002].")
@click.option("--workers", type=click.IntRange(1, None), default=None,
              help="Threads [default: CPU count].")
@click.option("--json", "as_json", is_flag=True, help="Print the result as one JSON object.")
@config_opt
@handle_errors
def bias(height_m, period_s, depth_m, breaking_ratio, roller_c, n_parachutes, assembly_file, currents,
         release_phases, dt_s, workers, as_json, config):
    """Predicted drifter error against the current for one day's conditions.

    Runs the simulator at every current and fits drifter = M x Eulerian + I
    (the regression of the paper's Table 2), to set beside a validation.
    --json prints M, I (with 95 % fit intervals) and, per current,
    current_ms and error_ms.
    """
    from driftproc.sim.bias import bias_from_conditions
    from driftproc.sim.stability import stability_line

    cfg = _sim_config(assembly_file, dt_s)
    if depth_m is not None:
        _warn_breaking(height_m, depth_m)
    t0 = time.perf_counter()
    b = bias_from_conditions(height_m=height_m, period_s=period_s, roller_c=roller_c, n_parachutes=n_parachutes,
                             currents_m_s=currents, depth_m=depth_m, breaking_ratio=breaking_ratio,
                             release_phases=release_phases, config=cfg, workers=workers)
    elapsed = time.perf_counter() - t0
    for w in b.conditions["warnings"]:
        log.warning("%s", w)
    line = stability_line(b.runs, cfg)
    d = b.to_dict()
    d["stability"] = line
    d["elapsed_s"] = elapsed
    if as_json:
        _echo_json(d)
        return
    click.echo(f"H = {height_m:g} m, T = {period_s:g} s, h = {b.conditions['depth_m']:.3g} m, roller c = "
               f"{roller_c:g}, {n_parachutes} parachute(s): {len(b.table)} currents in {elapsed:.1f} s")
    click.echo("  current (m/s)   drifter (m/s)   error (m/s)")
    for r in b.table.itertuples():
        flag = "  captured" if r.captured else ("  blew up" if r.blew_up else "")
        click.echo(f"  {r.current_ms:+12.3f}   {r.drifter_velocity_ms:+12.4f}   {r.error_ms:+10.4f}{flag}")
    click.echo(f"drifter = M x Eulerian + I:  M = {b.M:.4f} [{b.M_ci[0]:.4f}, {b.M_ci[1]:.4f}], "
               f"I = {b.I:+.4f} [{b.I_ci[0]:+.4f}, {b.I_ci[1]:+.4f}] m/s (95 % fit intervals), "
               f"R^2 = {b.r2:.4f}")
    click.echo(line)


# --------------------------------------------------------------------------- sensitivity
@simulate.command(short_help="Which open modelling choice decides which Fig. 7 finding.")
@click.option("-o", "--output", "outdir", required=True, type=click.Path(file_okay=False),
              help="Folder for sensitivity.parquet, findings.csv, findings.md and sensitivity.png.")
@overwrite_opt
@click.option("--variant", "variant_names", multiple=True, metavar="NAME",
              help="Run only these variants (repeatable; 'default' and the names of "
                   "driftproc.sim.sensitivity.VARIANTS / COMBINATIONS) [default: all].")
@click.option("--combinations/--no-combinations", default=True, show_default=True,
              help="Also run the combinations of choices (with no --variant).")
@click.option("--full", is_flag=True, default=False,
              help="The full Table 1 sweep for every variant (slow) instead of the reduced study sweep "
                   "(c = 2, 6; U = -1, 0, 1 m/s: 132 of 594 simulations).")
@click.option("--sweep", "sweep_file", type=click.Path(exists=True, dir_okay=False), default=None,
              help="A sweep TOML ([sweep] table, as for `simulate sweep`) instead of the study sweep; its "
                   "assembly file is the base the variants modify.")
@click.option("--workers", type=click.IntRange(1, None), default=None, help="Threads [default: CPU count].")
@click.option("--progress/--no-progress", default=None,
              help="Progress bar on stderr [default: only when stderr is a terminal and not -q].")
@config_opt
@handle_errors
def sensitivity(outdir, overwrite, variant_names, combinations, full, sweep_file, workers, progress, config):
    """The Table 1 sweep under each variant of the open choices, scored against the paper.

    Every variant is scored against the seven Fig. 7 findings of section 3.3
    written as tests (docs/simulator.md); the table says which choice decides
    which finding, the figure compares the default with the variants that
    change one.
    """
    from driftproc.io.stagefile import atomic_write, check_output_path
    from driftproc.sim.output import save_figure, write_csv, write_parquet
    from driftproc.sim.plots import plot_sensitivity
    from driftproc.sim.sensitivity import (
        COMBINATIONS,
        DEFAULT,
        STUDY_SWEEP,
        VARIANTS,
        findings_markdown,
        run_study,
        study_size,
    )
    from driftproc.sim.sweep import SimConfig, SweepSpec, load_sweep

    if sweep_file and full:
        raise click.UsageError("give --sweep or --full, not both")
    known = {"default": DEFAULT, **VARIANTS, **COMBINATIONS}
    if variant_names:
        bad = [v for v in variant_names if v not in known]
        if bad:
            raise click.BadParameter(f"unknown variant(s) {bad}; known: {sorted(known)}", param_hint="'--variant'")
        chosen = [known[v] for v in dict.fromkeys(("default",) + tuple(variant_names))]
    else:
        chosen = [DEFAULT, *VARIANTS.values(), *(COMBINATIONS.values() if combinations else ())]
    outdir = Path(outdir)
    names = ("sensitivity.parquet", "findings.csv", "findings.md", "sensitivity.png")
    for name in names:
        check_output_path(outdir / name, overwrite)
    base = SimConfig()
    if sweep_file:
        spec, base = load_sweep(sweep_file)
    else:
        spec = SweepSpec() if full else STUDY_SWEEP
    bar = _progress_bar(progress, study_size(chosen, spec, base), "sensitivity")
    t0 = time.perf_counter()
    try:
        res, scores = run_study(chosen, spec, base, workers=workers,
                                progress=bar.update if bar is not None else None,
                                on_variant=lambda v, s: log.info("%s: %s (%d/7)", v.name, _marks(s),
                                                                 int(s.passed.sum())))
    finally:
        if bar is not None:
            bar.close()
    elapsed = time.perf_counter() - t0
    meta = {"variants": [v.__dict__ for v in chosen], "sweep": spec.__dict__, "elapsed_s": elapsed,
            "sweep_file": str(sweep_file) if sweep_file else None, "base_config": base.to_dict()}
    write_parquet(res, outdir / "sensitivity.parquet", kind="simulate.sensitivity", meta=meta, overwrite=overwrite)
    write_csv(scores, outdir / "findings.csv", overwrite=overwrite)
    md = findings_markdown(scores, chosen)
    atomic_write(check_output_path(outdir / "findings.md", overwrite), lambda fh: fh.write(md), mode="w")
    save_figure(plot_sensitivity(res, scores), outdir / "sensitivity.png", overwrite=overwrite)
    ndef = scores[scores.variant == "default"].passed.sum()
    click.echo(f"{len(chosen)} variants, {len(res)} simulations in {elapsed:.0f} s; "
               f"default passes {ndef} of 7 findings")
    for v in chosen:
        s = scores[scores.variant == v.name]
        click.echo(f"  {v.name:38s} {_marks(s)}  ({int(s.passed.sum())}/7)")
    click.echo(f"results: {outdir / 'sensitivity.parquet'}; table: {outdir / 'findings.md'}; "
               f"figure: {outdir / 'sensitivity.png'}")


def _marks(scores) -> str:
    """'F1 F2 .. ..' style verdicts of one variant."""
    return " ".join(f if p else ".." for f, p in zip(scores.finding, scores.passed))


# --------------------------------------------------------------------------- animate
def _times(ctx, param, value):
    if value is None:
        return None
    try:
        out = [float(v) for v in value.split(",") if v.strip()]
    except ValueError:
        raise click.BadParameter(f"must be a comma-separated list of times in s, got {value!r}",
                                 ctx=ctx, param=param) from None
    if not out or any(not (t >= 0 and math.isfinite(t)) for t in out):
        raise click.BadParameter(f"times must be >= 0 s, got {value!r}", ctx=ctx, param=param)
    return out


@simulate.command(short_help="Fig. 6: snapshots (PNG) or an animation (GIF) of assemblies in the waves.")
@_flow_options
@click.option("--parachutes", "parachutes", type=click.IntRange(0, 3), multiple=True, default=(0, 2),
              show_default=True, help="Assemblies to show side by side (repeatable).")
@click.option("--times", type=str, default=None, callback=_times,
              help="Snapshot times for a PNG, s, comma-separated [default: 8 frames over 0.8 periods "
                   "around the first run's wave encounter after the spin-up].")
@click.option("--duration", "duration_s", type=float, default=None, callback=positive,
              help="GIF: animate the first DURATION seconds [default: 3 periods].")
@click.option("--fps", type=click.IntRange(1, 60), default=10, show_default=True, help="GIF frames per second.")
@click.option("-o", "--output", "output", required=True, type=click.Path(dir_okay=False),
              help="OUT.png (Fig. 6 snapshots) or OUT.gif (animation).")
@overwrite_opt
@config_opt
@handle_errors
def animate(height_m, period_s, depth_m, breaking_ratio, roller_c, current_ms, release_phase, assembly_file, dt_s,
            parachutes, times, duration_s, fps, output, overwrite, config):
    """Fig. 6: the surface, the roller and the assemblies at a series of times.

    Writes snapshots as a PNG, or an animated GIF, by the suffix of OUTPUT.
    """
    from driftproc.io.stagefile import check_output_path
    from driftproc.sim.output import save_figure
    from driftproc.sim.plots import RunView, animate_runs, plot_snapshots
    from driftproc.sim.sweep import simulate_one

    suffix = Path(output).suffix.lower()
    if suffix not in (".png", ".gif"):
        raise click.BadParameter(f"output must end in .png or .gif, got {output!r}", param_hint="'-o'")
    out = check_output_path(output, overwrite)
    cfg = _sim_config(assembly_file, dt_s)
    views = []
    results = []
    for n in parachutes:
        res, traj, flow, pa = simulate_one(height_m=height_m, period_s=period_s, roller_c=roller_c, n_parachutes=n,
                                           current_ms=current_ms, depth_m=depth_m, breaking_ratio=breaking_ratio,
                                           release_phase=release_phase, config=cfg, return_model=True)
        label = "receiver alone" if n == 0 else f"{n} parachute{'s' if n > 1 else ''}"
        views.append(RunView(f"{label}: error {res['error_ms']:+.3f} m/s", flow, pa, traj))
        results.append(res)
    if suffix == ".png":
        if times is None:
            # one wave period around the moment the first run's receiver meets a crest after the
            # spin-up (the roller, ahead of the crest, arrives just before it), as in Fig. 6
            t_hit = results[0]["t_start_s"]
            if not (t_hit == t_hit):  # NaN: no encounter (still water)
                t_hit = cfg.numerics.spinup * period_s
            times = [max(0.0, t_hit + period_s * (k - 1) / 10) for k in range(8)]
        save_figure(plot_snapshots(views, times), out, overwrite=overwrite)
    else:
        from driftproc.errors import OutputError

        tmp = out.with_name(f".{out.stem}.{os.getpid()}.tmp.gif")
        try:
            animate_runs(views, tmp, fps=fps, duration_s=duration_s or 3 * period_s)
            os.replace(tmp, out)
        except OSError as e:
            raise OutputError(f"{out}: cannot write: {e.strerror or e}") from None
        finally:
            if tmp.exists():
                tmp.unlink()
    click.echo(f"figure: {out}")
