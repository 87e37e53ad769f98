"""``driftproc gaps | surfing | filter | velocity``: one processing stage per command.

Each command reads a stage file, runs the library function
(:mod:`driftproc.stages`), and writes a new stage file with one more
provenance record.  Option names are the config keys of the command's table
(``--max-gap-s`` = ``max_gap_s`` in ``[gaps]``); flags on the command line win.
"""

from __future__ import annotations

import json
import logging

import click

from driftproc.cli.options import config_opt, handle_errors, nonneg, output_opt, overwrite_opt, positive

log = logging.getLogger(__name__)

__all__ = ["gaps", "surfing", "filter_cmd", "velocity", "CutoffType"]

in_arg = click.argument("input", type=click.Path(exists=True, dir_okay=False))
json_opt = click.option("--json", "as_json", is_flag=True, help="Print the report as JSON instead of text.")



class CutoffType(click.ParamType):
    """A cutoff frequency in Hz, or ``auto`` (taken from a noise report)."""

    name = "HZ|auto"

    def convert(self, value, param, ctx):
        if isinstance(value, (int, float)) and not isinstance(value, bool):
            v = float(value)
        elif isinstance(value, str) and value.strip().lower() == "auto":
            return "auto"
        else:
            try:
                v = float(value)
            except (TypeError, ValueError):
                self.fail(f"{value!r} is neither a frequency in Hz nor 'auto'", param, ctx)
        if not v > 0:
            self.fail(f"cutoff must be a positive frequency in Hz, got {value!r}", param, ctx)
        return v


def _run_stage(stage, input, output, overwrite, params):
    """Read ``input``, apply ``stage``, write ``output``; return the report."""
    from driftproc.io.stagefile import check_output_path, read_stage, write_stage
    from driftproc.stages.chain import apply_stage
    from driftproc.stages.registry import stage as stage_spec

    requires = stage_spec(stage).requires

    check_output_path(output, overwrite, [input])
    df, meta = read_stage(input, requires=requires, before=stage)
    if stage == "filter" and "surfing" not in meta.stages:
        log.warning("%s has not been through `driftproc surfing`; surfing events are not rejected", input)
    out, new_meta = apply_stage(stage, df, meta, params, inputs=[input], where=str(input))
    write_stage(out, output, meta=new_meta, overwrite=overwrite, inputs=[input])
    return new_meta.extra.get(stage, {})


def _echo_report(stage, rep, output, as_json):
    if as_json:
        click.echo(json.dumps({"output": str(output), "report": rep}, indent=2, default=str))
        return
    from driftproc.stages.registry import stage as stage_spec

    click.echo(stage_spec(stage).format_report(rep))
    click.echo(f"wrote {output}")


@click.command(name="gaps")
@in_arg
@output_opt("Output stage file (Parquet).")
@click.option("--max-gap-s", type=float, default=10.0, show_default=True, callback=nonneg,
              help="Fill gaps of at most this many seconds of missing samples; longer gaps split the track.")
@click.option("--method", type=click.Choice(["linear", "pchip"]), default="linear", show_default=True,
              help="Interpolation across short gaps (pchip: shape-preserving cubic).")
@click.option("--interval-s", type=float, default=None, callback=positive,
              help="Sampling interval in s (default: detected per drifter).")
@json_opt
@config_opt
@overwrite_opt
@handle_errors
def gaps(input, output, max_gap_s, method, interval_s, as_json, config, overwrite):
    """Put each drifter on a regular time grid, fill short gaps, split at long ones.

    Reads the output of `driftproc ingest`.  Rejected fixes count as missing.
    """
    rep = _run_stage("gaps", input, output, overwrite,
                     {"max_gap_s": max_gap_s, "method": method, "interval_s": interval_s})
    _echo_report("gaps", rep, output, as_json)


@click.command(name="surfing")
@in_arg
@output_opt("Output stage file (Parquet).")
@click.option("--speed-threshold-m-s", "--speed-threshold-ms", "speed_threshold_m_s", type=float, default=2.0,
              show_default=True, callback=positive,
              help="Window speed (m/s) above which a drifter is surfing (--speed-threshold-ms: its old name).")
@click.option("--depth-m", type=float, default=None, callback=positive,
              help="Water depth (m); with --wave-height-m the threshold is a fraction of the bore speed.")
@click.option("--wave-height-m", type=float, default=None, callback=nonneg, help="Wave height (m).")
@click.option("--bore-fraction", type=float, default=0.5, show_default=True, callback=positive,
              help="Threshold as a fraction of sqrt(g (h + H)).")
@click.option("--window-s", type=float, default=4.0, show_default=True, callback=positive,
              help="Window over which the speed is measured (s).")
@click.option("--min-duration-s", type=float, default=2.0, show_default=True, callback=nonneg,
              help="Shortest event (s).")
@click.option("--margin-s", type=float, default=3.0, show_default=True, callback=nonneg,
              help="Also reject this many seconds before and after each event.")
@click.option("--max-gap-s", type=float, default=0.0, show_default=True, callback=nonneg,
              help="Refill surfing holes up to this long (s); longer ones split the segment (0: always split).")
@click.option("--method", type=click.Choice(["linear", "pchip"]), default="linear", show_default=True,
              help="Interpolation used to refill.")
@click.option("--direction", type=click.Choice(["auto", "onshore", "any"]), default="auto", show_default=True,
              help="Test the onshore component (needs a local frame) or the speed; auto: onshore if a frame is known.")
@click.option("--max-speed-m-s", type=float, default=7.0, show_default=True, callback=positive,
              help="Bore-speed ceiling (m/s): a faster event is a position spike, not surfing.")
@click.option("--max-duration-s", type=float, default=30.0, show_default=True, callback=positive,
              help="Duration ceiling (s): a longer event is transport, not surfing.")
@json_opt
@config_opt
@overwrite_opt
@handle_errors
def surfing(input, output, speed_threshold_m_s, depth_m, wave_height_m, bore_fraction, window_s,
            min_duration_s, margin_s, max_gap_s, method, direction, max_speed_m_s, max_duration_s, as_json,
            config, overwrite):
    """Detect and reject surfing events (drifter carried shoreward by a bore).

    Reads the output of `driftproc gaps`.  Prints each event.
    """
    params = dict(speed_threshold_m_s=speed_threshold_m_s, depth_m=depth_m, wave_height_m=wave_height_m,
                  bore_fraction=bore_fraction, window_s=window_s, min_duration_s=min_duration_s,
                  margin_s=margin_s, max_gap_s=max_gap_s, method=method, direction=direction,
                  max_speed_m_s=max_speed_m_s, max_duration_s=max_duration_s)
    rep = _run_stage("surfing", input, output, overwrite, params)
    _echo_report("surfing", rep, output, as_json)


@click.command(name="filter")
@in_arg
@output_opt("Output stage file (Parquet).")
@click.option("--cutoff-hz", type=CutoffType(), default=0.05, show_default=True,
              help="Low-pass cutoff (Hz), or 'auto' to take it from --noise-report.")
@click.option("--order", type=click.IntRange(1, 20), default=5, show_default=True, help="Butterworth order.")
@click.option("--min-length-s", type=float, default=None, callback=nonneg,
              help="Drop segments shorter than this (s); default one cutoff period, 1/cutoff.")
@click.option("--settle-tol", type=click.FloatRange(0, 1, min_open=True, max_open=True), default=0.01,
              show_default=True, help="Impulse-response tail fraction that defines the settling time (edge flag).")
@click.option("--noise-report", type=click.Path(exists=True, dir_okay=False), default=None,
              help="JSON from `driftproc noise`; its cutoff_hz is used with --cutoff-hz auto.")
@json_opt
@config_opt
@overwrite_opt
@handle_errors
def filter_cmd(input, output, cutoff_hz, order, min_length_s, settle_tol, noise_report, as_json, config, overwrite):
    """Zero-phase Butterworth low-pass of positions, per segment.

    Reads the output of `driftproc surfing` (or `driftproc gaps`).  Keeps the
    unfiltered positions as easting_raw, northing_raw (x_raw, y_raw) and flags
    samples within the filter's settling time of a segment end (edge).
    """
    if cutoff_hz == "auto" and noise_report is None:
        raise click.UsageError("--cutoff-hz auto needs --noise-report noise.json (from `driftproc noise`)")
    params = dict(cutoff_hz=cutoff_hz, order=order, min_length_s=min_length_s, settle_tol=settle_tol,
                  noise_report=noise_report)
    rep = _run_stage("filter", input, output, overwrite, params)
    _echo_report("filter", rep, output, as_json)


@click.command(name="velocity")
@in_arg
@output_opt("Output stage file (Parquet).")
@click.option("--scheme", type=click.Choice(["centred", "five_point"]), default="centred", show_default=True,
              help="Centred differences (paper eqs. 34, 42) or fourth-order five-point stencils.")
@click.option("--source", type=click.Choice(["positions", "doppler", "fused"]), default="positions",
              show_default=True,
              help="Differenced positions (paper), the receiver's Doppler velocity (sog/cog, velN/velE), "
                   "or positions below --crossover-hz and Doppler above.")
@click.option("--crossover-hz", type=float, default=0.01, show_default=True, callback=positive,
              help="Crossover of --source fused (Hz); `driftproc noise` reports one for a receiver.")
@click.option("--crossover-order", type=click.IntRange(1, 10), default=2, show_default=True,
              help="Butterworth order of the crossover low-pass.")
@click.option("--max-speed-m-s", type=float, default=5.0, show_default=True, callback=positive,
              help="Doppler QC: faster samples are rejected (m/s).")
@click.option("--spike-mad", type=float, default=8.0, show_default=True, callback=nonneg,
              help="Doppler QC: spike threshold in scaled MADs from a 5-sample running median (0: off).")
@click.option("--noise-report", type=click.Path(exists=True, dir_okay=False), default=None,
              help="JSON from `driftproc noise`; adds u_err, v_err from its velocity_error_std_m_s.")
@json_opt
@config_opt
@overwrite_opt
@handle_errors
def velocity(input, output, scheme, source, crossover_hz, crossover_order, max_speed_m_s, spike_mad,
             noise_report, as_json, config, overwrite):
    """Velocity (u, v, speed) and acceleration (ax, ay) by finite differences, per segment.

    Reads the output of `driftproc filter`.  Adds u_cross, u_long when the file
    has a local frame.  With --source doppler or fused the receiver's own velocity
    is QC'd and low-passed with the track's filter; a file without velocity
    fields is refused.
    """
    params = {"scheme": scheme, "source": source, "crossover_hz": crossover_hz,
              "crossover_order": crossover_order, "max_speed_m_s": max_speed_m_s, "spike_mad": spike_mad,
              "noise_report": noise_report}
    rep = _run_stage("velocity", input, output, overwrite, params)
    _echo_report("velocity", rep, output, as_json)
