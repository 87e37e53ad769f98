"""``driftproc validate``: drifter-ADCP validation (paper section 5, Table 2, Fig. 10).

Writes ``OUTDIR/validation.json`` (``{"cross_shore": {...}, "longshore": {...},
"info": {...}, "adcp": {...}, "provenance": {...}}``), ``OUTDIR/pairs.csv`` (one
row per pair) and ``OUTDIR/fig10.png``, and prints a table like Table 2.
"""

from __future__ import annotations

import json
import logging
import math
from pathlib import Path

import click

from driftproc.cli.options import config_opt, handle_errors, overwrite_opt, positive

log = logging.getLogger(__name__)

OUTPUT_FILES = ("validation.json", "pairs.csv", "fig10.png")


def _position(ctx, param, value):
    """``LAT,LON`` in degrees -> (lat, lon); a bad value is a usage error quoting it."""
    if value is None:
        return None
    if isinstance(value, (list, tuple)) and len(value) == 2:
        parts = [str(v) for v in value]
    else:
        parts = str(value).replace(" ", "").strip("[]()").split(",")
    try:
        if len(parts) != 2:
            raise ValueError
        lat, lon = float(parts[0]), float(parts[1])
    except ValueError:
        raise click.BadParameter(f"{value!r} is not LAT,LON in decimal degrees (e.g. -31.95,115.75)") from None
    if not (-90 <= lat <= 90) or not (-180 <= lon <= 360) or not (math.isfinite(lat) and math.isfinite(lon)):
        raise click.BadParameter(f"{value!r}: latitude must be in [-90, 90] and longitude in [-180, 360]")
    return lat, lon


def _interval(ctx, param, value):
    """``START/END`` times -> list of (start, end) strings."""
    out = []
    for v in value or ():
        if isinstance(v, (list, tuple)) and len(v) == 2:
            a, b = v
        else:
            s = str(v)
            if "/" not in s:
                raise click.BadParameter(f"{v!r} is not START/END (two ISO times separated by '/')")
            a, b = s.split("/", 1)
        out.append((str(a).strip(), str(b).strip()))
    return tuple(out)


def _drifter_filter(meta) -> dict:
    """cutoff_hz and order of the drifters' filter record, if any."""
    for rec in reversed(meta.history):
        if rec.get("stage") == "filter":
            p = rec.get("parameters", {}) or {}
            return {k: p[k] for k in ("cutoff_hz", "order") if p.get(k) is not None}
    return {}


def format_table(stats: dict) -> str:
    """Table 2 of the paper: one column per component."""
    from driftproc.analysis.validation import COMPONENTS

    keys = list(COMPONENTS)
    labels = [COMPONENTS[k][2] for k in keys]
    conf = stats[keys[0]].get("confidence", 0.95)
    pct = f"{100 * conf:g} %"

    def ci(s, name):
        lo, hi = s[name]
        return f"[{lo:.2f}, {hi:.2f}]"

    rows = [
        ("n pairs", lambda s: f"{s['n_pairs']:d}"),
        ("M", lambda s: f"{s['M']:.2f}"),
        (f"  {pct} CI", lambda s: ci(s, "M_ci")),
        ("I (m s-1)", lambda s: f"{s['I']:.2f}"),
        (f"  {pct} CI", lambda s: ci(s, "I_ci")),
        ("R2", lambda s: f"{s['R2']:.2f}"),
        ("Mfix", lambda s: f"{s['Mfix']:.2f}"),
        (f"  {pct} CI", lambda s: ci(s, "Mfix_ci")),
        ("sigma (m s-1)", lambda s: f"{s['sigma']:.2f}"),
        ("bias (m s-1)", lambda s: f"{s['bias']:.2f}"),
        ("RMS (m s-1)", lambda s: f"{s['rms']:.2f}"),
    ]
    if stats[keys[0]].get("bootstrap"):
        n = stats[keys[0]]["bootstrap"]["n_resamples"]
        rows += [
            (f"M boot {pct} ({n})", lambda s: ci(s["bootstrap"], "M_ci")),
            (f"I boot {pct}", lambda s: ci(s["bootstrap"], "I_ci")),
            (f"Mfix boot {pct}", lambda s: ci(s["bootstrap"], "Mfix_ci")),
        ]
    w0 = max(len(r[0]) for r in rows) + 2
    w = 16
    lines = ["Drifter vs depth-averaged ADCP velocity (Table 2: u_drifter = M u_ADCP + I)"]
    lines.append(" " * w0 + "".join(f"{lab:>{w}}" for lab in labels))
    for name, f in rows:
        lines.append(f"{name:<{w0}}" + "".join(f"{f(stats[k]):>{w}}" for k in keys))
    lines.append("sigma = std(u_drifter - u_ADCP), ddof = 1; CI from the t distribution")
    return "\n".join(lines)


def _rollers(ctx, param, value):
    try:
        out = [float(v) for v in str(value).split(",") if v.strip()]
    except ValueError:
        raise click.BadParameter(f"must be comma-separated roller sizes c >= 0, got {value!r}") from None
    if not out or any(not (math.isfinite(v) and v >= 0) for v in out):
        raise click.BadParameter(f"must be comma-separated roller sizes c >= 0, got {value!r}")
    return out


def _model_currents(ctx, param, value):
    if value is None:
        return None
    from driftproc.sim.bias import parse_currents

    try:
        return parse_currents(str(value))
    except ValueError as e:
        raise click.BadParameter(str(e)) from None


@click.command(name="validate")
@click.option("--drifters", required=True, type=click.Path(exists=True, dir_okay=False),
              help="Velocity stage file from `driftproc velocity`.")
@click.option("--adcp", "adcp", required=True, multiple=True, type=click.Path(),
              help="ADCP file: a Nortek export (.hdr/.sen/.v1.. or the stem) or a CSV; repeatable.")
@click.option("--adcp-position", required=True, callback=_position,
              help="ADCP position LAT,LON (WGS84 decimal degrees).")
@click.option("--shore-normal-deg", type=float, default=None,
              help="Bearing of onshore, degrees clockwise from north [default: the drifter file's frame].")
@click.option("--max-distance-m", type=float, default=5.0, show_default=True,
              help="Pair a pass only if its closest approach is nearer than this (m).")
@click.option("--pass-radius-m", type=float, default=20.0, show_default=True,
              help="Capture radius defining one pass of the ADCP (m).")
@click.option("--max-gap-s", type=float, default=30.0, show_default=True,
              help="Split a pass at a drifter time step longer than this (s).")
@click.option("--declination-deg", type=float, default=0.0, show_default=True,
              help="Magnetic declination at the ADCP, degrees east (negative west).")
@click.option("--orientation", type=click.Choice(["auto", "up", "down"]), default="auto", show_default=True,
              help="ADCP head orientation; auto: header, else Nortek status bit 0.")
@click.option("--min-pressure-dbar", type=float, default=1.0, show_default=True,
              help="ADCP records with less pressure at the start/end are in air (dbar).")
@click.option("--edge-records", type=int, default=1, show_default=True,
              help="Also drop this many records next to the in-air periods.")
@click.option("--pressure-offset-dbar", type=float, default=0.0, show_default=True,
              help="Subtract from the ADCP pressure (atmospheric offset, dbar).")
@click.option("--beam-angle-deg", type=float, default=25.0, show_default=True,
              help="Beam angle for the side-lobe surface margin (degrees; Aquadopp 25).")
@click.option("--min-valid-cells", type=int, default=1, show_default=True,
              help="Fewest valid cells for a depth average.")
@click.option("--min-correlation-pct", type=float, default=0.0, show_default=True,
              help="Nortek: cells with a beam correlation below this are invalid (%; needs .c1-.c3).")
@click.option("--time-offset-s", type=float, default=0.0, show_default=True,
              help="Added to the ADCP clock to make it UTC (s).")
@click.option("--bad-interval", "bad_intervals", multiple=True, callback=_interval,
              help="ADCP period START/END (UTC) to discard; repeatable.")
@click.option("--csv-east-prefix", default="u_", show_default=True, help="CSV: east velocity column prefix.")
@click.option("--csv-north-prefix", default="v_", show_default=True, help="CSV: north velocity column prefix.")
@click.option("--cell-size-m", type=float, default=None, help="CSV: cell size (m).")
@click.option("--blanking-m", type=float, default=None, help="CSV: blanking distance (m).")
@click.option("--cutoff-hz", type=float, default=None,
              help="ADCP low-pass cutoff (Hz) [default: the drifters' filter, else 0.05].")
@click.option("--order", type=int, default=None, help="Butterworth order [default: the drifters', else 5].")
@click.option("--filter-adcp/--no-filter-adcp", default=True, show_default=True,
              help="Low-pass the depth-averaged ADCP velocity.")
@click.option("--max-adcp-gap-s", type=float, default=None,
              help="Largest ADCP record spacing to interpolate across (s) [default: 1.5 intervals].")
@click.option("--use-edge-samples", is_flag=True, default=False,
              help="Also pair drifter samples within the filter's settling time of a segment end.")
@click.option("--min-pairs", type=int, default=3, show_default=True, help="Fewest pairs for the statistics.")
@click.option("--bootstrap", type=int, default=0, show_default=True, help="Bootstrap resamples (0: none).")
@click.option("--seed", type=int, default=0, show_default=True, help="Bootstrap seed.")
@click.option("--wave-height-m", type=float, default=None, callback=positive,
              help="The day's wave height, m: put the simulator's predicted cross-shore M and I beside the "
                   "measured ones (needs --wave-period-s).")
@click.option("--wave-period-s", type=float, default=None, callback=positive,
              help="The day's wave period, s (with --wave-height-m).")
@click.option("--water-depth-m", type=float, default=None, callback=positive,
              help="Mean depth for the model, m [default: wave height / 0.6, the paper's breaking criterion].")
@click.option("--model-roller", default="2,4,6", show_default=True, callback=_rollers,
              help="Roller sizes c for the model, comma-separated: the middle one gives M and I, the "
                   "range their spread.")
@click.option("--model-parachutes", type=click.IntRange(0, 3), default=2, show_default=True,
              help="Parachutes of the deployed assembly, for the model.")
@click.option("--model-assembly", type=click.Path(exists=True, dir_okay=False), default=None,
              help="Assembly TOML for the model [default: configs/assembly.toml values].")
@click.option("--model-currents", default=None, callback=_model_currents,
              help="Currents for the model, m/s: 'start:stop:step' or 'a,b,c' [default: 7 spanning the "
                   "measured cross-shore ADCP velocities].")
@click.option("--json", "as_json", is_flag=True, help="Print the report as JSON instead of the table.")
@click.option("-o", "--output", required=True, type=click.Path(file_okay=False),
              help="Output folder (validation.json, pairs.csv, fig10.png).")
@config_opt
@overwrite_opt
@click.pass_context
@handle_errors
def validate(ctx, drifters, adcp, adcp_position, shore_normal_deg, max_distance_m, pass_radius_m,
             max_gap_s, declination_deg, orientation, min_pressure_dbar, edge_records,
             pressure_offset_dbar, beam_angle_deg, min_valid_cells, min_correlation_pct, time_offset_s,
             bad_intervals,
             csv_east_prefix, csv_north_prefix, cell_size_m, blanking_m, cutoff_hz, order,
             filter_adcp, max_adcp_gap_s, use_edge_samples, min_pairs, bootstrap, seed,
             wave_height_m, wave_period_s, water_depth_m, model_roller, model_parachutes, model_assembly,
             model_currents, as_json, output, config, overwrite):
    """Compare drifter velocities with a bottom-mounted ADCP (Table 2, Fig. 10).

    Each pass of a drifter by the ADCP gives one pair at the moment of closest
    approach, if nearer than --max-distance-m; both velocities are rotated to
    cross-shore/longshore and drifter is regressed on ADCP velocity.
    """
    from driftproc.analysis.validation import project_position
    from driftproc.analysis.validation import validate as run_validate
    from driftproc.errors import OutputError, StageError
    from driftproc.io.adcp import read_adcp
    from driftproc.io.stagefile import atomic_write, check_output_path, provenance_record, read_stage
    from driftproc.plots.validation import plot_validation

    if bootstrap < 0:
        raise click.BadParameter(f"{bootstrap!r}: must be 0 or more", param_hint="--bootstrap")
    if (wave_height_m is None) != (wave_period_s is None):
        raise click.UsageError("give both --wave-height-m and --wave-period-s for the model, or neither")
    outdir = Path(output)
    if outdir.exists() and not outdir.is_dir():
        raise OutputError(f"{outdir} exists and is not a folder")
    for name in OUTPUT_FILES:
        check_output_path(outdir / name, overwrite, [drifters, *adcp])

    df, meta = read_stage(drifters, requires="velocity")
    if meta.crs_epsg is None:
        raise StageError(f"{drifters}: the stage file has no CRS (meta.crs_epsg); rerun `driftproc ingest`")
    if shore_normal_deg is None:
        frame = meta.frame or {}
        if frame.get("shore_normal_deg") is None:
            raise click.UsageError(
                "give --shore-normal-deg (bearing of onshore, degrees clockwise from north), "
                f"or [validate] shore_normal_deg in the config: {drifters} has no local frame"
            )
        shore_normal_deg = float(frame["shore_normal_deg"])
        log.info("shore normal %.1f deg from the drifter file's frame", shore_normal_deg)
    dflt = _drifter_filter(meta)
    cutoff = float(cutoff_hz if cutoff_hz is not None else dflt.get("cutoff_hz", 0.05))
    order_ = int(order if order is not None else dflt.get("order", 5))

    lat, lon = adcp_position
    ae, an = project_position(lat, lon, meta.crs_epsg)
    prof = read_adcp(
        list(adcp),
        declination_deg=declination_deg, orientation=orientation, beam_angle_deg=beam_angle_deg,
        min_pressure_dbar=min_pressure_dbar, edge_records=edge_records,
        pressure_offset_dbar=pressure_offset_dbar, min_valid_cells=min_valid_cells,
        min_correlation_pct=min_correlation_pct,
        time_offset_s=time_offset_s, bad_intervals=bad_intervals,
        east_prefix=csv_east_prefix, north_prefix=csv_north_prefix,
        cell_size_m=cell_size_m, blanking_m=blanking_m,
    )
    if declination_deg == 0.0 and prof.meta.get("format") == "nortek":
        log.warning("declination_deg = 0: the ADCP's directions stay magnetic; give --declination-deg")
    res = run_validate(
        df, prof, adcp_e=ae, adcp_n=an, shore_normal_deg=shore_normal_deg,
        max_distance_m=max_distance_m, pass_radius_m=pass_radius_m, max_gap_s=max_gap_s,
        cutoff_hz=cutoff, order=order_, filter_adcp=filter_adcp, max_adcp_gap_s=max_adcp_gap_s,
        use_edge_samples=use_edge_samples, min_pairs=min_pairs, bootstrap=bootstrap, seed=seed,
    )
    params = {
        "adcp_position": [lat, lon], "shore_normal_deg": shore_normal_deg,
        "max_distance_m": max_distance_m, "pass_radius_m": pass_radius_m, "max_gap_s": max_gap_s,
        "declination_deg": declination_deg, "orientation": orientation,
        "min_pressure_dbar": min_pressure_dbar, "edge_records": edge_records,
        "pressure_offset_dbar": pressure_offset_dbar, "beam_angle_deg": beam_angle_deg,
        "min_valid_cells": min_valid_cells, "min_correlation_pct": min_correlation_pct,
        "time_offset_s": time_offset_s,
        "bad_intervals": [list(b) for b in bad_intervals], "cutoff_hz": cutoff, "order": order_,
        "filter_adcp": filter_adcp, "max_adcp_gap_s": max_adcp_gap_s,
        "use_edge_samples": use_edge_samples, "min_pairs": min_pairs, "bootstrap": bootstrap,
        "seed": seed,
    }
    model = None
    if wave_height_m is not None:
        model = _model_beside(res, wave_height_m, wave_period_s, water_depth_m, model_roller, model_parachutes,
                              model_assembly, model_currents)
        params.update({"wave_height_m": wave_height_m, "wave_period_s": wave_period_s,
                       "water_depth_m": water_depth_m, "model_roller": model_roller,
                       "model_parachutes": model_parachutes, "model_assembly": model_assembly,
                       "model_currents": model_currents})
    adcp_meta = {k: v for k, v in prof.meta.items() if k != "parts"}
    report = {
        **res.stats,
        "info": res.info,
        "adcp": adcp_meta,
        "drifter_stages": meta.stages,
        "crs_epsg": int(meta.crs_epsg),
        **({"model": model} if model is not None else {}),
        "provenance": provenance_record(
            "validate", params, inputs=[drifters, *prof.meta.get("source", adcp)],
            summary={"n_pairs": res.info["n_pairs"], "n_passes": res.info["n_passes"]},
        ),
    }
    outdir.mkdir(parents=True, exist_ok=True)
    text = json.dumps(_clean(report), indent=2, allow_nan=False)
    atomic_write(outdir / "validation.json", lambda f: f.write(text + "\n"), mode="w")
    pairs = res.pairs.copy()
    if hasattr(pairs["time"], "dt"):
        pairs["time"] = pairs["time"].dt.strftime("%Y-%m-%dT%H:%M:%S.%fZ")
    atomic_write(outdir / "pairs.csv", lambda f: pairs.to_csv(f, index=False, float_format="%.6f"), mode="w")
    plot_validation(res.pairs, res.stats, outdir / "fig10.png",
                    title=f"{res.info['n_pairs']} pairs, closest approach < {max_distance_m:g} m", model=model)
    if as_json:
        click.echo(text)
    else:
        click.echo(format_table(res.stats))
        i = res.info
        click.echo(
            f"{i['n_pairs']} pairs from {i['n_passes']} passes of {len(i['drifters'])} drifter(s); "
            f"{i['n_passes_within_max_distance'] - i['n_pairs']} close pass(es) without ADCP data"
        )
        air = prof.meta.get("in_air", {})
        click.echo(
            f"ADCP: {prof.meta.get('n_records', len(prof))} records used "
            f"({air.get('before', {}).get('n', 0)} in air before, {air.get('after', {}).get('n', 0)} after); "
            f"filter: {f'{cutoff:g} Hz, order {order_:d}' if i['adcp_filter'].get('filtered') else 'none'}"
        )
        if model is not None:
            click.echo(format_model(res.stats["cross_shore"], model))
        click.echo(f"wrote {outdir / 'validation.json'}, {outdir / 'pairs.csv'}, {outdir / 'fig10.png'}")


def _model_beside(res, height_m, period_s, depth_m, rollers, n_parachutes, assembly, currents) -> dict:
    """The simulator's cross-shore M, I for the day and how they compare with the measured ones."""
    from driftproc.analysis.validation import compare_with_model, model_currents_for, model_prediction
    from driftproc.sim.sweep import load_sim_config

    if currents is None:
        currents = model_currents_for(res.pairs["cross_adcp"].to_numpy(float))
    if depth_m is None:
        log.info("model depth %.3g m from the breaking criterion H = 0.6 h", height_m / 0.6)
    cfg = load_sim_config(assembly)
    model = model_prediction(wave_height_m=height_m, wave_period_s=period_s, currents_m_s=currents,
                             depth_m=depth_m, roller_c=rollers, n_parachutes=n_parachutes, config=cfg)
    model["comparison"] = compare_with_model(res.stats["cross_shore"], model)
    model["assembly_file"] = str(assembly) if assembly else None
    log.info("%s", model["stability"])
    return model


def format_model(measured: dict, model: dict) -> str:
    """Measured cross-shore M, I beside the simulator's, with their intervals."""
    conf = measured.get("confidence", 0.95)
    lo_m, hi_m = model["M_roller_range"]
    lo_i, hi_i = model["I_roller_range"]
    c = model["comparison"]
    return "\n".join([
        f"Model (simulator, H = {model['wave_height_m']:g} m, T = {model['wave_period_s']:g} s, "
        f"h = {model['depth_m']:.3g} m, {model['n_parachutes']} parachute(s), roller c = {model['roller_c']:g}, "
        f"range {', '.join(f'{r:g}' for r in model['roller_c_range'])}), cross-shore:",
        f"  M measured {measured['M']:.2f} [{measured['M_ci'][0]:.2f}, {measured['M_ci'][1]:.2f}] ({100 * conf:g} %)"
        f"   model {model['M']:.2f} (rollers {lo_m:.2f} to {hi_m:.2f})"
        f"{'   model inside the measured interval' if c['model_M_in_measured_ci'] else ''}",
        f"  I measured {measured['I']:+.2f} [{measured['I_ci'][0]:+.2f}, {measured['I_ci'][1]:+.2f}] m/s"
        f"   model {model['I']:+.2f} (rollers {lo_i:+.2f} to {hi_i:+.2f}) m/s"
        f"{'   model inside the measured interval' if c['model_I_in_measured_ci'] else ''}",
    ])


def _clean(v):
    """NaN/inf -> None so the JSON is strict."""
    if isinstance(v, dict):
        return {str(k): _clean(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_clean(x) for x in v]
    if isinstance(v, float) and not math.isfinite(v):
        return None
    if hasattr(v, "item") and not isinstance(v, (str, bytes)):
        try:
            return _clean(v.item())
        except (ValueError, TypeError):
            return v
    return v
