"""The committed sample data set (``sample_data/``) and its README.

:func:`make_sample_data` regenerates every file from one seed; the output is
byte-identical for the same seed and the same numpy / pyproj / pyarrow
versions.
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import numpy as np

from driftproc.errors import OutputError
from driftproc.synth._atomic import atomic_write_text
from driftproc.synth.currents import RipCurrentField
from driftproc.synth.deployment import DeploymentConfig, SurfingModel, simulate_deployment, write_nmea, write_truth
from driftproc.synth.fieldday import FieldDayConfig, simulate_fieldday, write_fieldday
from driftproc.synth.frame import ShoreFrame
from driftproc.synth.stationary import StationaryConfig, simulate_stationary, write_stationary
from driftproc.synth.waves import WaveField

__all__ = ["make_sample_data", "SAMPLE_SEED", "sample_configs", "sub_seed"]

#: Default seed of the committed sample data.
SAMPLE_SEED = 20040801


def sub_seed(seed: int, k: int) -> int:
    """Independent per-part seed derived from the master seed (numpy SeedSequence)."""
    return int(np.random.SeedSequence([seed, k]).generate_state(1, dtype=np.uint64)[0] % (2**63))


def sample_configs() -> dict:
    """The configurations of the sample data set."""
    main = DeploymentConfig(name="citybeach", start_utc="2024-02-29T23:35:00", n_drifters=4, duration_s=3600)
    # a second, smaller deployment five days later, at the northern end of City Beach,
    # with a coastline trend of 5 degrees (onshore bearing 85 deg) and calmer conditions
    frame_b = ShoreFrame(-31.9350, 115.7512, 85.0, 32750, "City Beach (north), Perth, Western Australia")
    b = DeploymentConfig(
        name="citybeach_b", start_utc="2024-03-05T01:50:00", n_drifters=2, duration_s=1200,
        duration_jitter_s=60, release_window_s=120, frame=frame_b,
        current=RipCurrentField(longshore_speed_m_s=0.2, rip_neck_speed_m_s=0.5, rip_y_m=120.0),
        waves=WaveField(orbital_velocity_m_s=0.35), surfing=SurfingModel(margin_s=60.0),
    )
    st = StationaryConfig(match_target_std=True)
    # one logger's whole field day (land, car, car park, walk, two water legs, walk back), kept small
    fd = FieldDayConfig(name="fieldday", start_utc="2024-03-01T00:00:00", n_drifters=1, land_s=(200, 300),
                        parked_s=(400, 600), leg_s=(600, 800), land_after_s=(200, 300), lab_xy_m=(2500.0, 1500.0))
    return {"citybeach": main, "citybeach_b": b, "stationary": st, "fieldday": fd}


def make_sample_data(out_dir: str | Path, seed: int = SAMPLE_SEED, *, overwrite: bool = False) -> dict:
    """Write the sample data set into ``out_dir``.

    Layout::

        deployments/citybeach/D01.nmea ... D04.nmea
        deployments/citybeach_b/D01.nmea, D02.nmea
        stationary/stationary.nmea
        fieldday/D01.nmea, fieldday/deployments.csv
        truth/citybeach_truth.{parquet,json}, citybeach_b_truth.{parquet,json},
              stationary_truth.{json,parquet}, fieldday_truth.{parquet,json}
        README.md

    Parameters
    ----------
    out_dir : path
    seed : int
        Master seed; each part gets :func:`sub_seed` (seed, k).
    overwrite : bool
        Replace existing files (else :class:`~driftproc.errors.OutputError`).

    Returns
    -------
    dict
        Summary: files written with their sizes.
    """
    out = Path(out_dir)
    readme = out / "README.md"
    if readme.exists() and not overwrite:
        raise OutputError(f"{readme} exists; pass overwrite=True (--overwrite) to replace it")
    cfgs = sample_configs()
    written: list[Path] = []
    metas = {}
    for k, name in enumerate(("citybeach", "citybeach_b")):
        dep = simulate_deployment(cfgs[name], seed=sub_seed(seed, k))
        written += write_nmea(dep, out / "deployments" / name, overwrite=overwrite)
        written += list(write_truth(dep, out / "truth", overwrite=overwrite))
        metas[name] = dep.meta
    st = simulate_stationary(cfgs["stationary"], seed=sub_seed(seed, 2))
    written += write_stationary(st, out / "stationary" / "stationary.nmea", out / "truth", overwrite=overwrite)
    metas["stationary"] = st.meta
    fd = simulate_fieldday(cfgs["fieldday"], seed=sub_seed(seed, 3))
    written += write_fieldday(fd, out / "fieldday", truth_dir=out / "truth", overwrite=overwrite)
    metas["fieldday"] = json.loads((out / "truth" / "fieldday_truth.json").read_text())
    atomic_write_text(readme, _readme(out, written, metas, seed))
    written.append(readme)
    return {"seed": seed, "files": {str(p.relative_to(out)): p.stat().st_size for p in written}}


def _sha(p: Path) -> str:
    return hashlib.sha256(p.read_bytes()).hexdigest()[:16]


def _fieldday_lines(m: dict) -> str:
    """README section of the field day."""
    out = ["## A whole field day (`fieldday/`)", "",
           "One logger's day as a field team lives it (`driftproc.synth.simulate_fieldday`): switched on in",
           "the lab, driven to the beach, left in the car park, walked into the water, two drifts (a",
           "relaunch), walked back. Position spikes of tens of metres to kilometres are written as ordinary",
           "valid fixes. `deployments.csv` is the team's sheet: local time (+08:00), to the minute.",
           "Process it with and without the sheet:", "",
           "```",
           "driftproc run sample_data/fieldday/D01.nmea -o out_sheet \\",
           "    --deployments sample_data/fieldday/deployments.csv",
           "driftproc run sample_data/fieldday/D01.nmea -o out_auto          # automatic in-water windows", "```", ""]
    for did, d in m["drifters"].items():
        out.append(f"* `{did}.nmea`: {d['power_on']} to {d['off']}, {d['seconds']} s, of which {d['water_seconds']} s "
                   f"in the water; {len(d['spikes'])} spikes ({d['spiked_fixes']} fixes); timeline (UTC):")
        for seg in d["segments"]:
            out.append(f"  * {seg['kind']}: {seg['start'][11:19]}-{seg['end'][11:19]} ({seg['seconds']} s)")
    out.append("* truth: `truth/fieldday_truth.parquet` (per second: `kind`, `in_water`, `leg`, true position, "
               "`u_true`, `v_true`, `surfing`, `logged`, `spike`, `spike_offset_m`) and `truth/fieldday_truth.json` "
               "(timeline, spikes, parameters).")
    return "\n".join(out)


def _readme(out: Path, written: list[Path], metas: dict, seed: int) -> str:
    import pyarrow.parquet as pq

    rows = []
    for p in sorted(written, key=lambda q: str(q.relative_to(out))):
        if p.suffix == ".parquet":
            # a Parquet file's bytes depend on the pyarrow build that wrote it (its size and hash
            # differ across versions although the table is equal): list its shape instead
            md = pq.read_metadata(p)
            rows.append(f"| `{p.relative_to(out)}` | Parquet table, {md.num_rows:,} rows x {md.num_columns} columns "
                        "| - |")
        else:
            rows.append(f"| `{p.relative_to(out)}` | {p.stat().st_size:,} | `{_sha(p)}` |")
    dep_lines = []
    for name in ("citybeach", "citybeach_b"):
        m = metas[name]
        c = m["counts"]
        dep_lines.append(
            f"* **{name}** ({m['frame']['site']}; onshore bearing {m['shore_normal_bearing_deg']} deg): "
            f"{len(m['drifters'])} drifters, start {m['start_utc']}, {c['epochs']} drifter-seconds, "
            f"{c['fixes_logged']} fixes, {c['nofix_epochs']} no-fix power-up epochs, {c['dropouts']} dropouts "
            f"({c['dropout_epochs']} epochs, {c['dropouts_longer_than_10s']} longer than 10 s), "
            f"{c['surfing_bursts']} surfing bursts ({c['surfing_seconds']} s), {c['corrupt_lines']} corrupt lines "
            f"({', '.join(f'{v} {k}' for k, v in c['corrupt_lines_by_kind'].items())}); realised GPS error std "
            f"{m['gps_error_std_m']['realised']['easting']} m E, {m['gps_error_std_m']['realised']['northing']} m N."
        )
        for did, d in m["drifters"].items():
            dep_lines.append(f"  * `{did}.nmea`: {d['power_on']} to {d['end']}, release at x = {d['release_x_m']} m, "
                             f"y = {d['release_y_m']} m; {d['fixes_logged']} fixes, {d['dropouts']} dropouts "
                             f"(max {max(d['dropout_lengths_s'], default=0)} s), "
                             f"{len(d['surfing_bursts'])} surfing burst(s), "
                             f"{len(d['corrupt_lines'])} corrupt lines.")
    s = metas["stationary"]
    g = s["gps_error_std_m"]
    return f"""# driftproc sample data

Synthetic surfzone drifter logs at City Beach, Perth, Western Australia (the site of Johnson &
Pattiaratchi 2004), with the truth they were generated from.  Everything here is written by
`driftproc.synth.make_sample_data` and is byte-identical when regenerated with the same seed
(master seed **{seed}**) and the same numpy / pyproj / pyarrow:

```
driftproc synth sample -o sample_data --seed {seed} --overwrite
# or: python -c "from driftproc.synth import make_sample_data; make_sample_data('sample_data', overwrite=True)"
```

The physics, the error model and every column are documented in `docs/sample_data.md`.

## Files

| file | bytes | sha256 (first 16) |
|---|---:|---|
{chr(10).join(rows)}

## Logs (`deployments/<deployment>/<drifter>.nmea`, `stationary/stationary.nmea`)

NMEA 0183 at 1 Hz, CRLF line endings: each epoch a `$GPGGA` then a `$GPRMC`; `$GPGSA` + `$GPGSV`
once a minute (skip them); a few quality-0 epochs (empty lat/lon, RMC status `V`) at power-up;
epochs with no sentence at all where the drifter was under water; a few corrupt lines (bad
checksum, a line cut mid-sentence, two or three bytes of binary garbage). Latitude/longitude are
`ddmm.mmmm` / `dddmm.mmmm`, rounded to 0.0001 minute. Drifter files are named by drifter id.

{chr(10).join(dep_lines)}
* **stationary**: {s['epochs']} epochs from {s['start_utc']} to {s['end_utc']}, true position
  {s['true_position']['lat']:.7f}, {s['true_position']['lon']:.7f} (E {s['true_position']['easting']:.3f},
  N {s['true_position']['northing']:.3f}, EPSG:32750); error std parameter {g['parameter']['easting']} m E /
  {g['parameter']['northing']} m N, realised {g['realised']['easting']} / {g['realised']['northing']} m
  (after rounding to 0.0001': {g['realised_logged_after_quantisation']['easting']} /
  {g['realised_logged_after_quantisation']['northing']} m; the realisation is rescaled to the paper's values,
  see `docs/sample_data.md`); {len(s['corrupt_lines'])} corrupt lines.

{_fieldday_lines(metas["fieldday"])}

## Truth (`truth/`)

* `<deployment>_truth.parquet`: one row per drifter per second of its logging window: `drifter`,
  `time` (UTC, ns), `easting_true`, `northing_true` (true antenna position, including wave motion),
  `easting_mean`, `northing_mean` (wave-averaged position), `u_true`, `v_true` (wave-averaged
  current at the drifter, east/north, m/s, no orbital motion), `logged` (a fix was written),
  `surfing`, `released`, `x_mean`, `y_mean` (shore frame), `gps_error_easting`,
  `gps_error_northing` (logged = true + error, before the 0.0001' rounding), `u_inst`, `v_inst`
  (instantaneous antenna velocity: RMC speed and course), `u_ig`, `v_ig` (infragravity velocity,
  not in `u_true`), `gga_valid`, `rmc_valid`.
* `<deployment>_truth.json`: seed, EPSG, shore-normal bearing, frame origin, all parameters,
  wave components, counts, per drifter: dropouts (starts and lengths), surfing bursts (start, end,
  speed), corrupt lines (line number, kind, sentence), realised GPS error std, file sha256.
* `stationary_truth.json` / `.parquet`: true position, error parameters and realised statistics;
  per epoch the error added.
"""
