"""Benchmark: NMEA ingest (parse, QC, UTM, Parquet write) against pynmea2 line by line.

Target (issue 11): the whole ``driftproc -q ingest`` process on the 1,000,000-epoch file
>= 30x faster than pynmea2 reading the same file line by line into a DataFrame, measured in
the same run.  Printed: the whole command (``--repeat`` runs, median and range of wall and
CPU time, peak RSS of that process), an in-process breakdown (imports and kernel load,
parse+QC+UTM, Parquet write) with the NMEA reader on 1 and on 2 worker threads, the
baseline, and the ratio.  The baseline runs once per repeat, right after that repeat's
command, and the ratio is given per repeat (the machine's speed drifts: its Python-bound work
moved by 1.5x within minutes here, so only runs that saw the same machine are compared).

Usage::

    python benchmarks/bench_ingest.py            # 1e6 epochs (~140 MB), full pynmea2 run
    python benchmarks/bench_ingest.py --quick    # pynmea2 on the first 10 % only, extrapolated
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
DATA = HERE / "_data"


def make_file(n_epochs: int) -> Path:
    DATA.mkdir(exist_ok=True)
    p = DATA / f"bench_{n_epochs}.nmea"
    if not p.exists():
        from driftproc.synth import write_benchmark_nmea

        t = time.perf_counter()
        write_benchmark_nmea(p, n_epochs=n_epochs, corrupt_fraction=0.005, seed=0)
        print(f"generated {p} ({p.stat().st_size / 1e6:.0f} MB) in {time.perf_counter() - t:.1f} s")
    return p


def driftproc_ingest(path: Path, out: Path, repeat: int = 3, threads: int = 2) -> dict:
    """Ingest in a child process; returns wall time in-process and peak RSS."""
    code = f"""
import time, json, resource
t0 = time.perf_counter()
from driftproc.stages.ingest import ingest
from driftproc.io.stagefile import write_stage
import driftproc.io.nmea as _nm
_nm.NUMBA_THREADS = {threads}
_nm.parse_nmea_bytes(b"$GPGGA,000000,0000.0,N,00000.0,E,1,08,1.0,0.0,M,0.0,M,,*4B\\r\\n", engine="numba")
t1b = time.perf_counter()  # loading the compiled kernels from numba's cache: a fixed cost per process
best = None
first = None
for _ in range({repeat}):
    t1 = time.perf_counter()
    res = ingest([{str(path)!r}], config={{"format": "nmea"}})
    t2 = time.perf_counter()
    write_stage(res.track, {str(out)!r}, meta=res.meta, overwrite=True)
    t3 = time.perf_counter()
    if first is None:
        first = (t2 - t1, t3 - t2)
    if best is None or (t3 - t1) < sum(best):
        best = (t2 - t1, t3 - t2)
print(json.dumps({{"import_s": t1b - t0, "ingest_s": best[0], "write_s": best[1],
                  "first_ingest_s": first[0], "first_write_s": first[1],
                  "rows": len(res.track), "kept": int((~res.track.rejected).sum()),
                  "bad": res.files[0]["bad_records"],
                  "maxrss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024}}))
"""
    # warm the numba cache once so compile time is not counted as throughput
    subprocess.run([sys.executable, "-c", "import driftproc.io.nmea as m; m.parse_nmea_bytes(b'', engine='numba')"],
                   check=True)
    r = subprocess.run([sys.executable, "-c", code], check=True, capture_output=True, text=True)
    return json.loads(r.stdout.strip().splitlines()[-1])


def whole_command(path: Path, out: Path, repeat: int, between=None):
    """The command as a user types it: start-up, imports, kernel load, ingest, write, report.

    ``between()`` runs after each timed run (the baseline, alternated); its results are returned too.
    """
    sys.path.insert(0, str(HERE))
    from _timing import Series, driftproc_cmd, run_child

    cmd = driftproc_cmd() + ["-q", "ingest", str(path), "-o", str(out), "--format", "nmea", "--overwrite"]
    run_child(cmd)  # page cache, .pyc, numba cache
    s = Series()
    others = []
    for _ in range(repeat):
        s.add(run_child(cmd))
        if between is not None:
            others.append(between())
    return s, others


def pynmea2_baseline(path: Path, fraction: float) -> dict:
    """The usual route: pynmea2 line by line, merge GGA+RMC per epoch in pandas."""
    import pandas as pd
    import pynmea2

    size = path.stat().st_size
    limit = int(size * fraction)
    rows = []
    t = time.perf_counter()
    c = time.process_time()
    nbytes = 0
    with open(path, encoding="ascii", errors="replace") as f:
        for line in f:
            nbytes += len(line)
            if nbytes > limit:
                break
            try:
                msg = pynmea2.parse(line.strip(), check=True)
            except (pynmea2.ParseError, ValueError, AttributeError, TypeError):
                continue
            st = getattr(msg, "sentence_type", "")
            try:
                if st == "GGA":
                    rows.append({"t": msg.timestamp, "lat": msg.latitude, "lon": msg.longitude,
                                 "q": msg.gps_qual, "hdop": msg.horizontal_dil, "ns": msg.num_sats})
                elif st == "RMC":
                    rows.append({"t": msg.timestamp, "date": msg.datestamp,
                                 "sog": msg.spd_over_grnd, "status": msg.status})
            except (ValueError, TypeError, AttributeError):
                continue
    df = pd.DataFrame(rows)
    df = df.groupby("t", sort=False).first().reset_index()
    elapsed = time.perf_counter() - t
    cpu = time.process_time() - c
    return {"seconds": elapsed, "bytes": nbytes, "epochs": len(df),
            "extrapolated_s": elapsed * size / max(nbytes, 1), "extrapolated_cpu_s": cpu * size / max(nbytes, 1)}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--epochs", type=int, default=1_000_000)
    ap.add_argument("--quick", action="store_true", help="pynmea2 on 10 %% of the file, extrapolated")
    ap.add_argument("--repeat", type=int, default=3,
                    help="whole-command runs (median and range), and ingest runs in one process")
    ap.add_argument("--no-threads", action="store_true", help="skip the 1-thread in-process run")
    args = ap.parse_args(argv)
    sys.path.insert(0, str(HERE))
    from _timing import load

    path = make_file(args.epochs)
    size_mb = path.stat().st_size / 1e6
    print(f"before: {load()}")
    frac = 0.1 if args.quick else 1.0
    with tempfile.TemporaryDirectory() as td:
        out = Path(td) / "ingest.parquet"
        # the baseline runs once per repeat, right after the command's run of that repeat: the
        # machine's speed drifts (Python-bound work by up to 1.5x within minutes here)
        whole, bases = whole_command(path, out, args.repeat, between=lambda: pynmea2_baseline(path, frac))
        runs = {n: driftproc_ingest(path, out, args.repeat, threads=n) for n in ((2,) if args.no_threads else (2, 1))}
    d = runs[2]
    print(f"file: {path.name}, {size_mb:.1f} MB, {d['rows']} epochs ({d['kept']} kept, {d['bad']} bad lines)")
    print(f"whole `driftproc -q ingest` ({args.repeat} runs, median (min-max)): {whole.text()}")
    for n, r in runs.items():
        work = r["ingest_s"] + r["write_s"]
        print(f"  in-process, NMEA reader on {n} thread(s): imports + kernel load {r['import_s']:.2f} s, "
              f"parse+QC+UTM {r['ingest_s']:.2f} s, Parquet write {r['write_s']:.2f} s -> {size_mb / work:.0f} MB/s "
              f"(fastest of {args.repeat}; peak RSS {r['maxrss_mb']:.0f} MB)")
    base_runs = [b["extrapolated_s"] for b in bases]
    base = statistics.median(base_runs)
    base_cpu = statistics.median(b["extrapolated_cpu_s"] for b in bases)
    note = "" if frac == 1.0 else f" (each measured on {bases[0]['bytes'] / 1e6:.0f} MB, extrapolated)"
    print(f"pynmea2 line by line -> DataFrame, once per repeat: median {base:.1f} s ({min(base_runs):.1f}-"
          f"{max(base_runs):.1f}){note} -> {size_mb / base:.1f} MB/s")
    pairs = [bw / s.wall_s for bw, s in zip(base_runs, whole.samples)]
    print(f"ratio pynmea2 / whole `driftproc ingest`, per repeat (each baseline against the run just before it): "
          f"median {statistics.median(pairs):.1f}x (range {min(pairs):.1f}-{max(pairs):.1f}x; target >= 30x); "
          f"ratio of the medians {base / whole.wall[0]:.1f}x; of CPU times {base_cpu / whole.cpu[0]:.1f}x "
          f"(pynmea2 CPU {base_cpu:.1f} s)")
    print(f"after: {load()}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
