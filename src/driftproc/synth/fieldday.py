"""Synthetic field days: a logger's whole day, not just its drift, with the truth.

A real drifter log starts when the logger is switched on, usually far from the
water, and ends when it is switched off.  One simulated field day per drifter,
second by second (1 Hz), in the order a field team lives it:

========== ========================================================================
kind       what the logger does
========== ========================================================================
land       switched on in the lab / at home: stationary, GPS error only
car        driven to the beach along a road (8-16 m/s, accelerations 1.5 m/s^2,
           a stop at a junction)
parked     on the beach car park or the start site: stationary
walk       carried to the release point, straight, at 1.1-1.5 m/s
water      drifting: a leg of :func:`driftproc.synth.deployment.simulate_deployment`
           (rip-current field, wave orbital motion, surfing bursts at the bore
           celerity, submergence dropouts)
pickup     washed up / picked up at the end of a leg: stationary, 10-40 s (a leg ends
           early where the drifter strands in the swash: a current below
           0.05 m/s for 60 s)
walk       carried (waded) back up-current to a new release point, then a second
           water leg (a *relaunch*)
walk       carried back to the car park at the end of the day
land       back at the car: stationary until switched off
========== ========================================================================

The in-water legs reuse the deployment simulator (its truth positions, wave
motion, surfing and dropouts); this module adds the out-of-water parts, one
GPS error series for the whole day (:func:`driftproc.synth.gps_error.gps_error`:
red Gauss-Markov plus white, continuous across the parts), and **position
spikes** written as ordinary valid fixes (quality 1, normal HDOP and satellites,
good checksums):

* ``single``: one fix displaced by 20 m to 2 km (log-uniform), any direction;
* ``run``: 2-5 consecutive fixes displaced by one offset (plus 1 m jitter);
* ``reacq``: the first 2-6 fixes after a submergence dropout displaced (the
  receiver's re-acquisition solution), then the track jumps back and stays.

The field team's **deployment sheet** (``drifter,deployed,recovered``) has one
row per water leg, times in local time with the offset written (``+08:00``,
Perth), to the minute: a team notes the clock to the minute, so every entry
is the true release / recovery time rounded to the nearest minute (up to 30 s
off either way).

The truth table has one row per drifter and second with ``kind`` (above),
``in_water`` (``kind == "water"``), ``leg``, the true antenna position, the
wave-averaged current ``u_true, v_true`` (NaN out of the water), ``surfing``,
``logged`` and ``spike`` (with the offset in metres).
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path

import numpy as np
import pandas as pd
from numpy.typing import NDArray

from driftproc.errors import OutputError
from driftproc.synth._atomic import atomic_write_bytes, atomic_write_parquet, atomic_write_text
from driftproc.synth.deployment import DeploymentConfig, simulate_deployment
from driftproc.synth.gps_error import GpsErrorModel, gps_error
from driftproc.synth.logger import LoggerModel, corruptions, iso_utc, sats_hdop, sky
from driftproc.synth.nmea import KNOT_M_S, render_epochs

__all__ = ["FieldDayConfig", "FieldDay", "simulate_fieldday", "write_fieldday", "KINDS", "SPIKE_KINDS",
           "FIELDDAY_TRUTH_COLUMNS"]

#: the kinds of second in a field day, in order of first appearance
KINDS = ("land", "car", "parked", "walk", "water", "pickup")
#: the kinds of synthetic position spike
SPIKE_KINDS = ("single", "run", "reacq")

FIELDDAY_TRUTH_COLUMNS = {
    "drifter": "drifter id, also the NMEA file stem",
    "time": "epoch time, UTC, datetime64[ns]",
    "kind": "land, car, parked, walk, water or pickup (see module docstring)",
    "in_water": "kind == 'water': the logger is drifting",
    "leg": "water leg number (0, 1, ...) while in water, -1 otherwise",
    "easting_true": "true antenna easting (m, EPSG of the frame)",
    "northing_true": "true antenna northing (m)",
    "u_true": "wave-averaged current at the drifter, east (m/s); NaN out of the water",
    "v_true": "wave-averaged current at the drifter, north (m/s); NaN out of the water",
    "surfing": "the drifter is carried by a bore",
    "logged": "a fix (quality 1) was written for this epoch",
    "spike": "the logged fix is displaced by a synthetic spike",
    "spike_offset_m": "length of the spike's displacement (m), 0 when no spike",
}


@dataclass(frozen=True)
class FieldDayConfig:
    """Parameters of a field day (ranges are drawn uniformly per drifter; units in the names).

    Distances are in the shore frame of ``deployment.frame`` (x cross-shore,
    positive onshore; the shoreline near x = 0).
    """

    name: str = "fieldday"
    start_utc: str = "2024-03-01T00:00:00"
    n_drifters: int = 2
    deployment: DeploymentConfig = DeploymentConfig(name="fieldday")
    gps: GpsErrorModel = GpsErrorModel()
    logger: LoggerModel = LoggerModel()
    stagger_s: tuple[int, int] = (0, 90)
    land_s: tuple[int, int] = (300, 600)
    lab_xy_m: tuple[float, float] = (6000.0, 2500.0)
    car_speed_m_s: tuple[float, float] = (8.0, 16.0)
    car_accel_m_s2: float = 1.5
    junction_stop_s: tuple[int, int] = (20, 60)
    parked_s: tuple[int, int] = (900, 1800)
    carpark_xy_m: tuple[float, float] = (180.0, 60.0)
    walk_speed_m_s: tuple[float, float] = (1.1, 1.5)
    water_legs: int = 2
    leg_s: tuple[int, int] = (1200, 1800)
    pickup_s: tuple[int, int] = (10, 40)
    land_after_s: tuple[int, int] = (300, 600)
    strand_speed_m_s: float = 0.05
    strand_s: float = 60.0
    spikes: tuple[int, int] = (8, 14)
    spike_water_fraction: float = 0.8
    spike_offset_m: tuple[float, float] = (20.0, 2000.0)
    spike_kind_p: tuple[float, float, float] = (0.5, 0.3, 0.2)
    sheet_offset_h: float = 8.0

    def __post_init__(self) -> None:
        if self.n_drifters < 1 or self.water_legs < 1:
            raise ValueError("need n_drifters >= 1 and water_legs >= 1")
        for name in ("stagger_s", "land_s", "car_speed_m_s", "junction_stop_s", "parked_s", "walk_speed_m_s",
                     "leg_s", "pickup_s", "land_after_s", "spikes", "spike_offset_m"):
            lo, hi = getattr(self, name)
            if not 0 <= lo <= hi:
                raise ValueError(f"{name} must be a range (lo, hi) with 0 <= lo <= hi, got {(lo, hi)}")
        if self.leg_s[0] < 120:
            raise ValueError("leg_s must be >= 120 s")
        if abs(sum(self.spike_kind_p) - 1.0) > 1e-9:
            raise ValueError("spike_kind_p must sum to 1")

    def to_dict(self) -> dict:
        d = {k: v for k, v in self.__dict__.items() if k != "deployment"}
        d = json.loads(json.dumps({k: (asdict(v) if hasattr(v, "__dataclass_fields__") else v)
                                   for k, v in d.items()}))
        d["deployment"] = self.deployment.to_dict()
        d["deployment"]["frame"] = self.deployment.frame.to_dict()
        return json.loads(json.dumps(d, default=str))


@dataclass
class FieldDay:
    """A simulated field day: truth table, per-drifter epochs to render, sheet and metadata."""

    config: FieldDayConfig
    seed: int
    truth: pd.DataFrame
    epochs: dict = field(repr=False)
    corruptions: dict = field(repr=False)
    sky: dict = field(repr=False)
    sheet: pd.DataFrame = field(repr=False)
    meta: dict = field(repr=False)

    @property
    def drifters(self) -> list[str]:
        return list(self.epochs)


def _drive(length_m: float, v: float, a: float) -> NDArray:
    """Distance along a road (m) at 1 s steps: accelerate at ``a``, cruise at ``v``, brake to a stop."""
    t_acc = v / a
    d_acc = 0.5 * a * t_acc**2
    if 2 * d_acc > length_m:  # never reaches cruise speed
        t_acc = np.sqrt(length_m / a)
        d_acc = length_m / 2
        v = a * t_acc
    t_cru = (length_m - 2 * d_acc) / v
    total = 2 * t_acc + t_cru
    t = np.arange(int(np.ceil(total)) + 1, dtype=float)
    s = np.where(t < t_acc, 0.5 * a * t**2,
                 np.where(t < t_acc + t_cru, d_acc + v * (t - t_acc),
                          length_m - 0.5 * a * np.maximum(total - t, 0.0) ** 2))
    return np.minimum(s, length_m)


def _line(p0, p1, speed: float) -> tuple[NDArray, NDArray]:
    """Straight walk from p0 to p1 at ``speed`` (m/s), 1 s steps, p1 included."""
    d = float(np.hypot(p1[0] - p0[0], p1[1] - p0[1]))
    n = max(int(np.ceil(d / speed)), 1)
    f = np.minimum(np.arange(1, n + 1) * speed / max(d, 1e-9), 1.0)
    return p0[0] + f * (p1[0] - p0[0]), p0[1] + f * (p1[1] - p0[1])


def _stranded(speed_m_s: NDArray, cfg: FieldDayConfig) -> int:
    """Length of a water leg: where the drifter strands, the team picks it up.

    A drifter carried into the swash stops (the simulated current vanishes at
    the shoreline): once the current at the drifter has stayed below
    ``strand_speed_m_s`` for ``strand_s`` (after the first 300 s), the leg ends
    there, as the team walks over and picks the drifter up.
    """
    slow = speed_m_s < cfg.strand_speed_m_s
    k = int(cfg.strand_s)
    if slow.size <= 300 + k:
        return slow.size
    run = np.convolve(slow.astype(np.int64), np.ones(k, np.int64), "valid") == k  # run[i]: slow[i:i+k]
    hit = np.flatnonzero(run[300:])
    return slow.size if hit.size == 0 else 300 + int(hit[0])


def _minute(t_s: int) -> int:
    return int(np.floor(t_s / 60.0 + 0.5)) * 60


def _seconds(rng: np.random.Generator, lo_hi: tuple[int, int]) -> int:
    """A duration drawn from [lo, hi) s; a fixed duration (lo == hi) draws nothing."""
    lo, hi = lo_hi
    return int(lo) if lo >= hi else int(rng.integers(lo, hi))


def simulate_fieldday(config: FieldDayConfig | None = None, *, seed: int = 0) -> FieldDay:
    """Simulate one field day of ``config.n_drifters`` loggers.

    Parameters
    ----------
    config : FieldDayConfig, optional
    seed : int
        Seed of the generator; the water legs use independent seeds derived
        from it (:class:`numpy.random.SeedSequence`).

    Returns
    -------
    FieldDay

    Examples
    --------
    >>> fd = simulate_fieldday(FieldDayConfig(n_drifters=1, parked_s=(60, 60), leg_s=(300, 300),
    ...                                       water_legs=1, land_s=(60, 60), land_after_s=(60, 60)), seed=3)
    >>> sorted(set(fd.truth["kind"])) == sorted(KINDS)
    True
    """
    cfg = config if config is not None else FieldDayConfig()
    rng = np.random.default_rng(seed)
    nd = cfg.n_drifters
    fr = cfg.deployment.frame
    t0 = int(np.datetime64(cfg.start_utc, "s").astype(np.int64))
    ids = [f"{cfg.deployment.drifter_prefix}{i + cfg.deployment.first_drifter_number:02d}" for i in range(nd)]
    # --- water legs: one simulated deployment per leg, all drifters at once -----------------
    legs = []
    for k in range(cfg.water_legs):
        sub = int(np.random.SeedSequence([seed, 100 + k]).generate_state(1, dtype=np.uint64)[0] % (2**63))
        dur = int(rng.integers(cfg.leg_s[0], cfg.leg_s[1] + 1))
        dcfg = replace(cfg.deployment, n_drifters=nd, duration_s=dur, duration_jitter_s=min(60, dur // 10),
                       release_window_s=0)
        legs.append(simulate_deployment(dcfg, seed=sub, count_lines=False).truth)

    rows, epochs, corrs, skies, per, sheet_rows = [], {}, {}, {}, {}, []
    for d, did in enumerate(ids):
        parts: list[tuple[str, int, NDArray, NDArray, dict]] = []  # kind, leg, x, y, extra

        def stay(kind, xy, n, parts=parts):
            parts.append((kind, -1, np.full(n, xy[0]), np.full(n, xy[1]), {}))

        lab = np.array(cfg.lab_xy_m) + rng.normal(0, 20, 2)
        park = np.array(cfg.carpark_xy_m) + np.array([0.0, 4.0 * d])
        stay("land", lab, _seconds(rng, cfg.land_s) + _seconds(rng, cfg.stagger_s))
        # road: inland leg along y, then along x to the car park, a stop at the junction
        corner = np.array([lab[0], park[1]])
        for a, b, stop in ((lab, corner, True), (corner, park, False)):
            length = float(np.hypot(*(b - a)))
            s = _drive(length, float(rng.uniform(*cfg.car_speed_m_s)), cfg.car_accel_m_s2)[1:]
            f = s / max(length, 1e-9)
            parts.append(("car", -1, a[0] + f * (b[0] - a[0]), a[1] + f * (b[1] - a[1]), {}))
            if stop:
                stay("car", b, _seconds(rng, cfg.junction_stop_s))
        stay("parked", park, _seconds(rng, cfg.parked_s))
        here = park
        for k, leg in enumerate(legs):
            g = leg[(leg["drifter"] == did) & leg["released"].to_numpy()]
            g = g.iloc[:_stranded(np.hypot(g["u_true"].to_numpy(), g["v_true"].to_numpy()), cfg)]
            e_w, n_w = g["easting_true"].to_numpy(), g["northing_true"].to_numpy()
            xw, yw = fr.utm_to_local(e_w, n_w)
            wx, wy = _line(here, (xw[0], yw[0]), float(rng.uniform(*cfg.walk_speed_m_s)))
            parts.append(("walk", -1, wx[:-1], wy[:-1], {}))
            parts.append(("water", k, xw, yw, {"u": g["u_true"].to_numpy(), "v": g["v_true"].to_numpy(),
                                               "surf": g["surfing"].to_numpy(),
                                               "logged": g["logged"].to_numpy()}))
            here = np.array([xw[-1], yw[-1]])
            stay("pickup", here, _seconds(rng, cfg.pickup_s))
        wx, wy = _line(here, park, float(rng.uniform(*cfg.walk_speed_m_s)))
        parts.append(("walk", -1, wx, wy, {}))
        stay("land", park, _seconds(rng, cfg.land_after_s))

        kind = np.concatenate([np.full(p[2].size, p[0], dtype=object) for p in parts])
        leg_no = np.concatenate([np.full(p[2].size, p[1]) for p in parts]).astype(np.int16)
        x = np.concatenate([p[2] for p in parts])
        y = np.concatenate([p[3] for p in parts])
        n = x.size
        u = np.concatenate([p[4].get("u", np.full(p[2].size, np.nan)) for p in parts])
        v = np.concatenate([p[4].get("v", np.full(p[2].size, np.nan)) for p in parts])
        surf = np.concatenate([p[4].get("surf", np.zeros(p[2].size, bool)) for p in parts])
        logged = np.concatenate([p[4].get("logged", np.ones(p[2].size, bool)) for p in parts])
        n_nofix = int(rng.integers(cfg.logger.nofix_min, cfg.logger.nofix_max + 1))
        logged[:n_nofix] = False
        tt = t0 + np.arange(n)
        e_true, n_true = fr.local_to_utm(x, y)
        err = gps_error(rng, n, cfg.gps, 1)
        e_obs = e_true + err["easting"][:, 0]
        n_obs = n_true + err["northing"][:, 0]
        # --- spikes on logged fixes ------------------------------------------------------
        spike = np.zeros(n, bool)
        off_m = np.zeros(n)
        spikes_meta = []
        water_idx = np.flatnonzero(logged & (kind == "water"))
        land_idx = np.flatnonzero(logged & (kind != "water"))
        n_sp = int(rng.integers(cfg.spikes[0], cfg.spikes[1] + 1))
        # re-acquisitions start after a dropout: logged fixes whose previous epoch was not logged
        reacq_start = water_idx[(water_idx > 0) & ~logged[np.maximum(water_idx - 1, 0)]]
        for _ in range(n_sp):  # a dozen per drifter: per event, not per sample
            kk = SPIKE_KINDS[int(rng.choice(3, p=cfg.spike_kind_p))]
            mag = float(np.exp(rng.uniform(np.log(cfg.spike_offset_m[0]), np.log(cfg.spike_offset_m[1]))))
            ang = float(rng.uniform(0, 2 * np.pi))
            if kk == "reacq" and reacq_start.size:
                i0 = int(rng.choice(reacq_start))
                length = int(rng.integers(2, 7))
            else:
                kk = "single" if kk == "reacq" else kk
                pool = water_idx if (rng.random() < cfg.spike_water_fraction and water_idx.size) else land_idx
                i0 = int(rng.choice(pool))
                length = 1 if kk == "single" else int(rng.integers(2, 6))
            idx = np.arange(i0, min(i0 + length, n))
            idx = idx[logged[idx] & ~spike[np.maximum(idx - 1, 0)] & ~spike[np.minimum(idx + 1, n - 1)]]
            if idx.size == 0:
                continue
            jit = rng.normal(0, 1.0, (idx.size, 2)) if kk != "single" else np.zeros((idx.size, 2))
            e_obs[idx] += mag * np.sin(ang) + jit[:, 0]
            n_obs[idx] += mag * np.cos(ang) + jit[:, 1]
            spike[idx] = True
            off_m[idx] = mag
            spikes_meta.append({"kind": kk, "start": iso_utc(int(tt[idx[0]])), "fixes": int(idx.size),
                                "offset_m": round(mag, 2), "in_water": bool(kind[idx[0]] == "water")})
        lat, lon = fr.utm_to_latlon(e_obs, n_obs)
        sats, hdop = sats_hdop(cfg.logger, rng, n, 1)
        # RMC speed and course: the true antenna motion (finite difference), or the water truth
        ve, vn = np.gradient(e_true), np.gradient(n_true)
        inland = np.isin(kind, ("land", "car"))
        alt = cfg.logger.msl_offset_m + err["vertical"][:, 0] + np.where(inland, 25.0, 0.0)
        sel = np.flatnonzero(logged | (np.arange(n) < n_nofix))
        ep = {
            "t_s": tt[sel], "fix": logged[sel], "lat": lat[sel], "lon": lon[sel], "n_sats": sats[sel, 0],
            "hdop": hdop[sel, 0], "alt_m": alt[sel], "sog_knots": np.hypot(ve, vn)[sel] / KNOT_M_S,
            "cog_deg": np.rad2deg(np.arctan2(ve, vn))[sel] % 360.0,
            "gsa": (tt[sel] % cfg.logger.gsv_interval_s) == 0,
        }
        cor = corruptions(rng, np.flatnonzero(ep["fix"]), cfg.logger.corrupt_rate_per_line)
        epochs[did], corrs[did], skies[did] = ep, cor, sky(rng, int(tt[0]))
        rows.append(pd.DataFrame({
            "drifter": did, "time": pd.to_datetime(tt * 1_000_000_000, utc=True).as_unit("ns"),
            "kind": kind.astype(str), "in_water": kind == "water", "leg": leg_no,
            "easting_true": e_true, "northing_true": n_true, "u_true": u, "v_true": v,
            "surfing": surf, "logged": logged, "spike": spike, "spike_offset_m": off_m,
        }))
        # --- the sheet: each leg's release and recovery to the nearest minute, local time -------
        segs = []
        kinds_run = np.r_[True, kind[1:] != kind[:-1]]
        seg_a = np.flatnonzero(kinds_run)
        seg_b = np.r_[seg_a[1:], x.size]
        for sa, sb in zip(seg_a, seg_b):
            segs.append({"kind": str(kind[sa]), "start": iso_utc(int(tt[sa])), "end": iso_utc(int(tt[sb - 1])),
                         "seconds": int(sb - sa)})
        tz = pd.Timedelta(hours=cfg.sheet_offset_h)
        off = f"{'+' if cfg.sheet_offset_h >= 0 else '-'}{int(abs(cfg.sheet_offset_h)):02d}:" \
              f"{int(round(abs(cfg.sheet_offset_h) % 1 * 60)):02d}"
        for k in range(cfg.water_legs):
            w = np.flatnonzero(leg_no == k)
            dep_t, rec_t = _minute(int(tt[w[0]])), _minute(int(tt[w[-1]]))
            fmt = "%Y-%m-%d %H:%M"
            sheet_rows.append({
                "drifter": did,
                "deployed": (pd.Timestamp(dep_t, unit="s") + tz).strftime(fmt) + off,
                "recovered": (pd.Timestamp(rec_t, unit="s") + tz).strftime(fmt) + off,
                "notes": "relaunch" if k else "",
            })
        per[did] = {
            "file": f"{did}.nmea", "power_on": iso_utc(int(tt[0])), "off": iso_utc(int(tt[-1])),
            "seconds": int(n), "water_seconds": int((kind == "water").sum()), "segments": segs,
            "spikes": spikes_meta, "spiked_fixes": int(spike.sum()), "fixes_logged": int(logged.sum()),
            "surfing_seconds": int(surf.sum()),
        }
    truth = pd.concat(rows, ignore_index=True)
    sheet = pd.DataFrame(sheet_rows, columns=["drifter", "deployed", "recovered", "notes"])
    meta = {
        "kind": "driftproc synthetic field day truth", "schema_version": 1, "name": cfg.name, "seed": seed,
        "generator": "driftproc.synth.simulate_fieldday", "epsg": fr.epsg, "frame": fr.to_dict(),
        "shore_normal_bearing_deg": fr.shore_normal_bearing_deg, "start_utc": iso_utc(t0),
        "parameters": cfg.to_dict(), "columns": FIELDDAY_TRUTH_COLUMNS, "drifters": per,
    }
    return FieldDay(cfg, seed, truth, epochs, corrs, skies, sheet, meta)


def write_fieldday(day: FieldDay, out_dir: str | Path, *, truth_dir: str | Path | None = None,
                   overwrite: bool = False) -> list[Path]:
    """Write ``<drifter>.nmea``, ``deployments.csv`` and the truth (``<name>_truth.parquet/.json``).

    The truth goes into ``truth_dir`` (default: ``out_dir``).  Every file is
    written atomically; an existing file is an :class:`~driftproc.errors.OutputError`
    unless ``overwrite``.  Returns the paths written.
    """
    out = Path(out_dir)
    tdir = Path(truth_dir) if truth_dir is not None else out
    name = day.config.name
    targets = [out / f"{d}.nmea" for d in day.drifters]
    targets += [out / "deployments.csv", tdir / f"{name}_truth.parquet", tdir / f"{name}_truth.json"]
    for p in targets:
        if p.exists() and not overwrite:
            raise OutputError(f"{p} exists; pass overwrite=True (--overwrite) to replace it")
    out.mkdir(parents=True, exist_ok=True)
    tdir.mkdir(parents=True, exist_ok=True)
    meta = json.loads(json.dumps(day.meta))
    for did, p in zip(day.drifters, targets):
        data, _ = render_epochs(day.epochs[did], day.corruptions[did], day.sky[did],
                                geoid_sep_m=day.config.logger.geoid_sep_m)
        atomic_write_bytes(p, data)
        meta["drifters"][did]["bytes"] = len(data)
        meta["drifters"][did]["sha256"] = hashlib.sha256(data).hexdigest()
    lines = ["# deployment sheet written by the field team: local time (+08:00), to the minute",
             "drifter,deployed,recovered,notes"]
    lines += [f"{r.drifter},{r.deployed},{r.recovered},{r.notes}" for r in day.sheet.itertuples()]
    atomic_write_text(targets[-3], "\n".join(lines) + "\n")
    truth = day.truth.assign(drifter=day.truth["drifter"].astype("category"),
                             kind=day.truth["kind"].astype("category"))
    atomic_write_parquet(targets[-2], truth, {"driftproc.synth": json.dumps(
        {k: meta[k] for k in ("kind", "schema_version", "name", "seed", "epsg", "columns")})})
    atomic_write_text(targets[-1], json.dumps(meta, indent=1) + "\n")
    return targets
