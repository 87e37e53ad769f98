"""Benchmark: one drifter's everyday file (1,000 fixes), whole processes, against naive scripts.

On a small file the fixed cost of a process (interpreter, imports, first calls) is nearly
everything, so every figure here is a whole process as a user starts it, repeated and
alternated with the baseline (the machine is shared: the load average is printed):

* ``driftproc -q ingest FILE -o OUT.parquet`` against the naive ingest script: pynmea2
  line by line, GGA+RMC merged per epoch in pandas, UTM with pyproj, Parquet written
  (what a scientist writes first; the script is :func:`naive_ingest` below, run as
  ``python bench_small.py --naive ingest FILE OUT``);
* ``driftproc -q run FILE -o OUTDIR`` (every stage, summary, trajectory figure) against the
  naive chain of ``bench_run.py`` (pynmea2, pandas resample/interpolate, scipy
  ``sosfiltfilt``, ``np.gradient``, five Parquet files) plus a matplotlib figure of the
  track (:func:`naive_run`).

Targets (issue 11): ingest <= 0.6 s, run <= 1.2 s with the figure, and neither slower than
its naive script.  Printed: median and range (min-max) of the wall time and of the CPU time
(user + sys) over the repeats, and the ratio naive / driftproc of the medians.

Usage::

    python benchmarks/bench_small.py               # 7 alternated repeats
    python benchmarks/bench_small.py --repeat 15 --epochs 1000
"""

from __future__ import annotations

import argparse
import shutil
import sys
import tempfile
from pathlib import Path

HERE = Path(__file__).resolve().parent
DATA = HERE / "_data"


def make_file(n_epochs: int) -> Path:
    """The benchmark file: GGA + RMC each second, 0.5 % corrupt lines (seeded)."""
    DATA.mkdir(exist_ok=True)
    p = DATA / f"small_{n_epochs}.nmea"
    if not p.exists():
        from driftproc.synth import write_benchmark_nmea

        write_benchmark_nmea(p, n_epochs=n_epochs, corrupt_fraction=0.005, seed=0)
    return p


# ----------------------------------------------------------------------------- the naive scripts
def naive_ingest(path: Path, out: Path):
    """pynmea2 line by line -> pandas -> pyproj UTM -> Parquet; returns the table."""

    import pyproj

    from _timing import pynmea2_track

    df, _ = pynmea2_track(path)
    zone = int((df["lon"].median() + 180) // 6) + 1
    epsg = (32700 if df["lat"].median() < 0 else 32600) + zone
    tr = pyproj.Transformer.from_crs(4326, epsg, always_xy=True)
    df["easting"], df["northing"] = tr.transform(df["lon"].to_numpy(), df["lat"].to_numpy())
    df.to_parquet(out)
    return df


def naive_run(path: Path, outdir: Path):
    """bench_run.py's naive chain (five Parquet files) plus a matplotlib track figure."""
    sys.path.insert(0, str(HERE))
    import bench_run

    outdir.mkdir(parents=True, exist_ok=True)
    bench_run.baseline(path, outdir, None)
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import pandas as pd

    v = pd.read_parquet(outdir / "velocity.parquet")
    fig, ax = plt.subplots(figsize=(8, 6))
    sc = ax.scatter(v["easting"], v["northing"], c=(v["u"] ** 2 + v["v"] ** 2) ** 0.5, s=2)
    fig.colorbar(sc, ax=ax, label="speed (m/s)")
    ax.set_aspect("equal")
    fig.savefig(outdir / "trajectory.png", dpi=100)


# ----------------------------------------------------------------------------- timing
def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--epochs", type=int, default=1000)
    ap.add_argument("--repeat", type=int, default=7)
    ap.add_argument("--naive", nargs=3, metavar=("WHAT", "FILE", "OUT"), help=argparse.SUPPRESS)
    ap.add_argument("--only", choices=["ingest", "run"], default=None)
    args = ap.parse_args(argv)
    if args.naive:
        what, f, o = args.naive
        (naive_ingest if what == "ingest" else naive_run)(Path(f), Path(o))
        return 0
    sys.path.insert(0, str(HERE))
    from _timing import Series, driftproc_cmd, load, run_child

    path = make_file(args.epochs)
    tmp = Path(tempfile.mkdtemp(prefix="bench_small_"))
    dp = driftproc_cmd()
    jobs = {
        "ingest": (dp + ["-q", "ingest", str(path), "-o", str(tmp / "i.parquet"), "--overwrite"],
                   [sys.executable, __file__, "--naive", "ingest", str(path), str(tmp / "n.parquet")]),
        "run": (dp + ["-q", "run", str(path), "-o", str(tmp / "run"), "--overwrite", "--no-progress"],
                [sys.executable, __file__, "--naive", "run", str(path), str(tmp / "nrun")]),
    }
    if args.only:
        jobs = {args.only: jobs[args.only]}
    load0 = load()
    res = {k: (Series(), Series()) for k in jobs}
    try:
        for ours, naive in jobs.values():  # one untimed round each: page cache, numba cache, .pyc
            run_child(ours)
            run_child(naive)
        for _ in range(args.repeat):
            for k, (ours, naive) in jobs.items():  # alternated, so both see the same load
                res[k][0].add(run_child(ours))
                res[k][1].add(run_child(naive))
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    size = path.stat().st_size
    print(f"file: {path.name}, {args.epochs:,} epochs, {size / 1e3:.0f} kB; {args.repeat} alternated repeats "
          f"of whole processes, median (min-max)")
    print(f"before: {load0}; after: {load()}")
    target = {"ingest": 0.6, "run": 1.2}
    for k, (ours, naive) in res.items():
        print(f"driftproc -q {k:<7} {ours.text()}   (target <= {target[k]} s)")
        print(f"naive script {k:<7} {naive.text()}")
        print(f"ratio naive / driftproc ({k}, medians): wall {naive.wall[0] / ours.wall[0]:.2f}x, "
              f"CPU {naive.cpu[0] / ours.cpu[0]:.2f}x -> "
              f"{'not slower' if ours.wall[0] <= naive.wall[0] else 'SLOWER'} than the naive script")
    return 0


if __name__ == "__main__":
    sys.exit(main())
