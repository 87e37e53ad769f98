"""A stationary-receiver test log (the paper's sect. 4.1 experiment, simulated).

A receiver left on the beach at a fixed true position logs 1-Hz fixes whose
error follows the same :class:`~driftproc.synth.gps_error.GpsErrorModel` as
the drifters (default ~2 h, 7200 epochs; the paper's test was 7600 s, with
standard deviations 1.24 m easting and 1.98 m northing).  No dropouts (it is
not in the water); the same power-up no-fix epochs, GSA/GSV and corrupt lines
as a drifter log.  The true speed is zero, so RMC speed and course are 0.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from driftproc.errors import OutputError
from driftproc.synth._atomic import atomic_write_bytes, atomic_write_parquet, atomic_write_text
from driftproc.synth.frame import CITY_BEACH, ShoreFrame
from driftproc.synth.gps_error import GpsErrorModel, gps_error, sample_variance_rel_se
from driftproc.synth.logger import LoggerModel, corruptions, iso_utc, sats_hdop, sky
from driftproc.synth.nmea import CORRUPTION_KINDS, render_epochs

__all__ = ["StationaryConfig", "StationaryTest", "simulate_stationary", "write_stationary"]


@dataclass(frozen=True)
class StationaryConfig:
    """Parameters of a stationary test.

    ``x_m, y_m`` is the true antenna position in the shore frame (default 40 m
    onshore of the shoreline, on the beach).  With ``match_target_std`` the
    drawn horizontal error is multiplied, per axis, by target / realised
    standard deviation over the logged epochs, so that the record reproduces
    the paper's stationary test exactly (1.24 m, 1.98 m) instead of scattering
    about it (a finite 2-h record of a red process has a std ~10 % off its
    process value); the spectrum shape is unchanged.
    """

    name: str = "stationary"
    start_utc: str = "2024-02-28T02:00:00"
    duration_s: int = 7200
    x_m: float = 40.0
    y_m: float = 0.0
    antenna_height_m: float = 3.2
    match_target_std: bool = False
    frame: ShoreFrame = CITY_BEACH
    gps: GpsErrorModel = GpsErrorModel()
    logger: LoggerModel = LoggerModel()

    def to_dict(self) -> dict:
        d = {k: (v.to_dict() if hasattr(v, "to_dict") else v) for k, v in self.__dict__.items()}
        d["logger"] = asdict(self.logger)
        return d


@dataclass
class StationaryTest:
    config: StationaryConfig
    seed: int
    truth: pd.DataFrame
    epochs: dict = field(repr=False)
    corruptions: dict = field(repr=False)
    sky: dict = field(repr=False)
    meta: dict = field(repr=False)

    def render(self) -> tuple[bytes, dict]:
        return render_epochs(self.epochs, self.corruptions, self.sky, geoid_sep_m=self.config.logger.geoid_sep_m)


def simulate_stationary(config: StationaryConfig | None = None, *, seed: int = 0) -> StationaryTest:
    """Simulate a stationary receiver test.

    Examples
    --------
    >>> st = simulate_stationary(StationaryConfig(duration_s=600), seed=2)
    >>> st.meta["epochs"]
    600
    """
    cfg = config if config is not None else StationaryConfig()
    if cfg.duration_s < 10:
        raise ValueError(f"duration_s must be >= 10, got {cfg.duration_s}")
    rng = np.random.default_rng(seed)
    t0 = int(np.datetime64(cfg.start_utc, "s").astype(np.int64))
    n = cfg.duration_s
    fr = cfg.frame
    e_arr, n_arr = fr.local_to_utm(cfg.x_m, cfg.y_m)
    e0, n0 = float(e_arr), float(n_arr)
    lat0, lon0 = (float(v) for v in fr.utm_to_latlon(e0, n0))
    n_nofix = int(rng.integers(cfg.logger.nofix_min, cfg.logger.nofix_max + 1))
    err = gps_error(rng, n, cfg.gps, 1)
    ee, en, ez = err["easting"][:, 0], err["northing"][:, 0], err["vertical"][:, 0]
    fix = np.arange(n) >= n_nofix
    scale = {"easting": 1.0, "northing": 1.0}
    if cfg.match_target_std:
        scale = {"easting": cfg.gps.std_easting_m / ee[fix].std(), "northing": cfg.gps.std_northing_m / en[fix].std()}
        ee, en = ee * scale["easting"], en * scale["northing"]
    sats, hdop = sats_hdop(cfg.logger, rng, n, 1)
    lat, lon = fr.utm_to_latlon(e0 + ee, n0 + en)
    tt = t0 + np.arange(n)
    ep = {
        "t_s": tt, "fix": fix, "lat": lat, "lon": lon, "n_sats": sats[:, 0], "hdop": hdop[:, 0],
        "alt_m": cfg.antenna_height_m + ez, "sog_knots": np.zeros(n), "cog_deg": np.zeros(n),
        "gsa": tt % cfg.logger.gsv_interval_s == 0,
    }
    cor = corruptions(rng, np.flatnonzero(fix), cfg.logger.corrupt_rate_per_line)
    sky_st = sky(rng, t0)
    gga_ok = fix.copy()
    rmc_ok = fix.copy()
    gga_ok[cor["epoch"][cor["sentence"] == 0]] = False
    rmc_ok[cor["epoch"][cor["sentence"] == 1]] = False
    truth = pd.DataFrame({
        "time": pd.to_datetime(tt.astype("int64") * 1_000_000_000, utc=True).as_unit("ns"),
        "gps_error_easting": ee, "gps_error_northing": en, "logged": fix,
        "gga_valid": gga_ok, "rmc_valid": rmc_ok,
    })
    st = StationaryTest(cfg, seed, truth, ep, cor, sky_st, {})
    data, info = st.render()
    # realised statistics, of the error added and of what the file holds (after 0.0001' rounding)
    from driftproc.synth.nmea import quantise_minutes

    qlat = np.sign(lat[fix]) * quantise_minutes(lat[fix]) / 600_000.0
    qlon = np.sign(lon[fix]) * quantise_minutes(lon[fix]) / 600_000.0
    e_q, n_q = fr.latlon_to_utm(qlat, qlon)
    rel_se = sample_variance_rel_se(int(fix.sum()), cfg.gps)
    st.meta = {
        "kind": "driftproc synthetic stationary-test truth",
        "schema_version": 1,
        "seed": seed,
        "generator": "driftproc.synth.simulate_stationary",
        "file": "stationary.nmea",
        "epsg": fr.epsg,
        "crs": f"EPSG:{fr.epsg}",
        "frame": fr.to_dict(),
        "true_position": {"lat": lat0, "lon": lon0, "easting": e0, "northing": n0,
                          "x_m": cfg.x_m, "y_m": cfg.y_m, "altitude_msl_m": cfg.antenna_height_m},
        "start_utc": iso_utc(t0), "end_utc": iso_utc(t0 + n - 1),
        "epochs": n, "nofix_epochs": n_nofix, "fixes_logged": int(fix.sum()),
        "lines": info["n_lines"], "bytes": len(data), "sha256": hashlib.sha256(data).hexdigest(),
        "parameters": cfg.to_dict(),
        "gps_error_std_m": {
            "parameter": {"easting": cfg.gps.std_easting_m, "northing": cfg.gps.std_northing_m,
                          "vertical": cfg.gps.std_vertical_m},
            "realised": {"easting": round(float(ee[fix].std()), 4), "northing": round(float(en[fix].std()), 4),
                         "vertical": round(float(ez[fix].std()), 4)},
            "realised_logged_after_quantisation": {"easting": round(float(e_q.std()), 4),
                                                   "northing": round(float(n_q.std()), 4)},
            "expected_relative_se_of_variance": round(rel_se, 4),
            "rescaled_to_target": cfg.match_target_std,
            "rescale_factor": {k: round(float(v), 6) for k, v in scale.items()},
        },
        "gps_error_mean_m": {"easting": round(float(ee[fix].mean()), 4), "northing": round(float(en[fix].mean()), 4)},
        "gps_error_abs_p95_m": {"easting": round(float(np.percentile(np.abs(ee[fix]), 95)), 4),
                                "northing": round(float(np.percentile(np.abs(en[fix]), 95)), 4)},
        "corrupt_lines": [
            {"line": int(ln), "kind": CORRUPTION_KINDS[int(k)], "sentence": ("GGA", "RMC")[int(s)],
             "time": iso_utc(int(tt[e]))}
            for ln, k, s, e in zip(info["corrupt_line"], cor["kind"], cor["sentence"], cor["epoch"])
        ],
        "columns": {
            "time": "epoch time, UTC, datetime64[ns]",
            "gps_error_easting": "error added to the true easting (m)",
            "gps_error_northing": "error added to the true northing (m)",
            "logged": "a fix (quality 1) was written",
            "gga_valid": "GGA with a fix and valid checksum written",
            "rmc_valid": "RMC with a fix and valid checksum written",
        },
    }
    return st


def write_stationary(st: StationaryTest, nmea_path: str | Path, truth_dir: str | Path | None = None, *,
                     overwrite: bool = False) -> list[Path]:
    """Write the log and (optionally) ``stationary_truth.json`` + ``.parquet`` atomically."""
    nmea_path = Path(nmea_path)
    out = [nmea_path]
    if truth_dir is not None:
        td = Path(truth_dir)
        out += [td / f"{st.config.name}_truth.json", td / f"{st.config.name}_truth.parquet"]
    for p in out:
        if p.exists() and not overwrite:
            raise OutputError(f"{p} exists; pass overwrite=True (--overwrite) to replace it")
    data, _ = st.render()
    atomic_write_bytes(nmea_path, data)
    if truth_dir is not None:
        atomic_write_text(out[1], json.dumps(st.meta, indent=1) + "\n")
        atomic_write_parquet(out[2], st.truth, {"driftproc.synth": json.dumps(
            {"kind": st.meta["kind"], "schema_version": 1, "seed": st.seed, "epsg": st.config.frame.epsg})})
    return out
