"""Speed of ``driftproc grid``, ``dispersion`` (pairs included) and ``exits`` on 50 drifters x 3 h at 1 Hz.

Makes a velocity stage file once (synthetic rip-cell drifters with GPS error through
the chain, cached in the work folder), then times each command end to end as a
user runs it (a fresh ``driftproc`` process: imports, reading, analysis, figures,
writing), best of ``--repeat``::

    PYTHONPATH=src python benchmarks/bench_analysis.py [--workdir DIR] [--repeat 3]

Prints one line per command (best wall-clock and CPU time, user + system, of the child
process; the CPU time is what the machine's load does not inflate) and a JSON summary.
The issue's target: each under 10 s.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path


def make_input(work: Path, n_drifters: int, duration_s: int) -> tuple[Path, Path]:
    from driftproc.analysis.noise import analyse_stationary
    from driftproc.io.stagefile import jsonable, write_stage
    from driftproc.stages.chain import process
    from driftproc.synth.analysis_truth import rip_cell_tracks, stationary_track

    vel = work / f"velocity_{n_drifters}x{duration_s}.parquet"
    noise = work / "noise.json"
    if not vel.exists():
        tt = rip_cell_tracks(n_drifters=n_drifters, duration_s=duration_s, seed=7)
        out = process(tt.track, meta=tt.meta)
        write_stage(out["velocity"], vel, meta=out.meta["velocity"], overwrite=True)
    if not noise.exists():
        rep = analyse_stationary(stationary_track(7200))
        noise.write_text(json.dumps(jsonable({k: v for k, v in rep.items() if not k.startswith("_")})))
    return vel, noise


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--workdir", default=None)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--drifters", type=int, default=50)
    ap.add_argument("--hours", type=float, default=3.0)
    a = ap.parse_args(argv)
    work = Path(a.workdir or tempfile.mkdtemp(prefix="bench_analysis_"))
    work.mkdir(parents=True, exist_ok=True)
    vel, noise = make_input(work, a.drifters, int(a.hours * 3600))
    exe = [sys.executable, "-m", "driftproc.cli.main"]
    cmds = {
        "grid": ["grid", str(vel), "--frame", "local"],
        "dispersion": ["dispersion", str(vel), "--noise-report", str(noise)],
        "exits": ["exits", str(vel), "--edge-m", "100"],
    }
    env = dict(os.environ)
    res = {}
    for name, args in cmds.items():
        best, best_cpu = float("inf"), float("inf")
        for _ in range(a.repeat):
            out = work / f"out_{name}"
            shutil.rmtree(out, ignore_errors=True)
            r0 = resource.getrusage(resource.RUSAGE_CHILDREN)
            t0 = time.perf_counter()
            p = subprocess.run([*exe, *args, "-o", str(out)], env=env, capture_output=True, text=True)
            dt = time.perf_counter() - t0
            r1 = resource.getrusage(resource.RUSAGE_CHILDREN)
            if p.returncode != 0:
                print(p.stderr, file=sys.stderr)
                return 1
            best = min(best, dt)
            best_cpu = min(best_cpu, (r1.ru_utime - r0.ru_utime) + (r1.ru_stime - r0.ru_stime))
        res[name] = {"wall_s": round(best, 2), "cpu_s": round(best_cpu, 2)}
        print(f"{name:11s} {best:6.2f} s wall, {best_cpu:6.2f} s CPU  ({a.drifters} drifters x {a.hours:g} h "
              f"at 1 Hz, {vel.stat().st_size / 1e6:.1f} MB; load average {os.getloadavg()[0]:.1f})")
    print(json.dumps({"rows": a.drifters * int(a.hours * 3600), "seconds": res}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
