"""Field-day accuracy: deployment windows, spikes and velocities against the synthetic truth.

For each seed a field day of :class:`driftproc.synth.fieldday.FieldDayConfig`
(defaults: 2 loggers, land, car, car park, walk, two water legs, walk back) is
simulated and written as NMEA with its to-the-minute sheet, then processed with
the library chain (``stages.ingest.ingest`` then ``stages.chain.process``)
three ways:

* ``before``: no windows, no spike QC, no surfing ceilings (what driftproc did
  before issue 10);
* ``auto``: the defaults (automatic in-water detection, spikes, ceilings);
* ``sheet``: the field team's sheet.

Per drifter it measures, against the truth (1 Hz: fixes = seconds):

* non-drift s kept: accepted ingest fixes whose truth is not in the water;
* drift s lost: in-water fixes (logged, no spike) that ingest rejected;
* spikes caught: in-water spiked fixes rejected (flagged SPIKE, or outside the
  windows), of all in-water spiked fixes; ``spikes_flagged`` counts SPIKE only;
* surfing reported at non-bore speed: surfing events faster than 7 m/s or
  longer than 30 s, and events that lie outside the water;
* velocity RMS (u, v) against the wave-averaged truth current, over the
  velocity samples with a value, outside filter edges, in the water.

Run::

    python benchmarks/fieldday_accuracy.py            # seeds 1-6
    python benchmarks/fieldday_accuracy.py --seeds 1 2 3 --json out.json
"""

from __future__ import annotations

import argparse
import json
import tempfile
from pathlib import Path

import numpy as np
import pandas as pd

from driftproc.schema import Flag
from driftproc.stages.chain import process
from driftproc.stages.ingest import ingest
from driftproc.synth.fieldday import FieldDayConfig, simulate_fieldday, write_fieldday

BEFORE_SURFING = {"max_speed_m_s": 1e9, "max_duration_s": 1e9}


def _truth_rows(truth, df):
    t = truth[["drifter", "time", "kind", "in_water", "spike", "u_true", "v_true"]]
    return df.merge(t, on=["drifter", "time"], how="left")


def measure(seed: int, cfg: FieldDayConfig, workdir: Path) -> list[dict]:
    fd = simulate_fieldday(cfg, seed=seed)
    d = workdir / f"s{seed}"
    write_fieldday(fd, d, overwrite=True)
    logs = sorted(d.glob("D*.nmea"))
    rows = []
    for mode in ("before", "auto", "sheet"):
        icfg = {"before": {"window": "none", "spikes": False}, "auto": {},
                "sheet": {"deployments": str(d / "deployments.csv")}}[mode]
        res = ingest(logs, config=icfg)
        out = process(res.track, meta=res.meta, surfing=BEFORE_SURFING if mode == "before" else None)
        ing = _truth_rows(fd.truth, res.track)
        vel = _truth_rows(fd.truth, out["velocity"])
        surf = out.reports["surfing"]
        for did in fd.drifters:
            g = ing[ing.drifter == did]
            ok = ~g.rejected.to_numpy()
            water = g.in_water.fillna(False).to_numpy(bool)
            spk = g.spike.fillna(False).to_numpy(bool)
            flagged = (g.flag.to_numpy(np.int64) & int(Flag.SPIKE)) != 0
            ev = [e for e in surf["events"] if e["drifter"] == did]
            tw = fd.truth[(fd.truth.drifter == did)]
            dry = tw.loc[~tw.in_water, "time"]
            bad_ev = 0
            for e in ev:  # a few per drifter
                a, b = pd.Timestamp(e["start"]), pd.Timestamp(e["end"])
                outside = ((dry >= a) & (dry <= b)).any()
                bad_ev += bool(e["max_speed_m_s"] and e["max_speed_m_s"] > 7.0 or e["duration_s"] > 36 or outside)
            v = vel[(vel.drifter == did)]
            vok = np.isfinite(v.u.to_numpy()) & ~v.edge.to_numpy(bool) & v.in_water.fillna(False).to_numpy(bool)
            rows.append({
                "seed": seed, "drifter": did, "mode": mode,
                "non_drift_kept_s": int(np.count_nonzero(ok & ~water)),
                "drift_s": int(np.count_nonzero(water & ~spk)),
                "drift_lost_s": int(np.count_nonzero(~ok & water & ~spk)),
                "spikes_in_water": int(np.count_nonzero(water & spk)),
                "spikes_caught": int(np.count_nonzero(water & spk & ~ok)),  # rejected (SPIKE, or outside)
                "spikes_flagged": int(np.count_nonzero(water & spk & flagged)),
                "surfing_events": len(ev), "surfing_events_not_bores": bad_ev,
                "velocity_outside_water_s": int(np.count_nonzero(np.isfinite(v.u.to_numpy())
                                                                 & ~v.in_water.fillna(False).to_numpy(bool))),
                "rms_u_m_s": float(np.sqrt(np.mean((v.u - v.u_true).to_numpy()[vok] ** 2))),
                "rms_v_m_s": float(np.sqrt(np.mean((v.v - v.v_true).to_numpy()[vok] ** 2))),
                "max_speed_m_s": float(np.nanmax(v.speed.to_numpy())) if np.isfinite(v.speed).any() else None,
            })
    return rows


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, nargs="+", default=[1, 2, 3, 4, 5, 6])
    ap.add_argument("--json", type=Path, default=None)
    a = ap.parse_args(argv)
    cfg = FieldDayConfig()
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for s in a.seeds:
            rows += measure(s, cfg, Path(tmp))
    df = pd.DataFrame(rows)
    pd.set_option("display.width", 200)
    print(df.to_string(index=False))
    agg = df.groupby("mode").agg(
        drifters=("drifter", "size"),
        non_drift_kept_max_s=("non_drift_kept_s", "max"), non_drift_kept_mean_s=("non_drift_kept_s", "mean"),
        drift_kept_min_pct=("drift_lost_s", lambda x: 100 * (1 - (x / df.loc[x.index, "drift_s"]).max())),
        spikes_caught=("spikes_caught", "sum"), spikes_in_water=("spikes_in_water", "sum"),
        surfing_not_bores=("surfing_events_not_bores", "sum"), surfing_events=("surfing_events", "sum"),
        velocity_outside_water_s=("velocity_outside_water_s", "sum"),
        rms_u=("rms_u_m_s", "mean"), rms_v=("rms_v_m_s", "mean"), max_speed=("max_speed_m_s", "max"))
    print(agg.round(3).to_string())
    if a.json:
        a.json.write_text(json.dumps({"rows": rows, "summary": json.loads(agg.to_json(orient="index"))}, indent=1))


if __name__ == "__main__":
    main()
