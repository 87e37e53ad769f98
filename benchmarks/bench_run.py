"""Benchmark: `driftproc run` against a straightforward pynmea2 + pandas + scipy script.

Both do the same steps on the same 1,000,000-epoch NMEA file (GGA + RMC every
second, ~2 M lines, ~142 MB, 0.5 % corrupt lines, written by
:func:`driftproc.synth.write_benchmark_nmea`):

1. parse and QC (drop corrupt lines, no-fix epochs, duplicate epochs), project
   to UTM, write ``ingest.parquet``;
2. regular 1 s grid, fill gaps of at most 10 s, split at longer ones, write
   ``gaps.parquet``;
3. surfing: speed over a 4 s window above 2 m/s, reject, write ``surfing.parquet``;
4. Butterworth 5th order 0.05 Hz zero-phase per segment, write ``filtered.parquet``;
5. centred-difference velocity and acceleration per segment, write ``velocity.parquet``.

`driftproc run` is timed as a whole command (start-up and summary included; median and range
of ``--repeat`` runs, CPU time and peak RSS of the process) with its figure (the target of
issue 11), without it, and with ``--keep-stages`` (every stage file, as the baseline writes;
by default `run` writes velocity.parquet and the summary).  ``--memory-scan`` runs it on
several sizes and fits peak RSS against the number of epochs.
The baseline is the script a scientist would write first: ``pynmea2.parse``
line by line, pandas for the table, ``resample``/``interpolate`` for gaps,
``groupby(...).apply`` with ``scipy.signal.sosfiltfilt`` and ``np.gradient``.
Its parse loop costs ~100 s for the whole file on this machine, so by default
it runs on the first ``--baseline-lines`` lines and its time is extrapolated
linearly to the whole file (every step is linear in the number of lines); the
output says so.  ``--full-baseline`` runs it on everything.  The baseline runs once
per repeat, after that repeat's driftproc runs, and the ratio is given per repeat
(the machine's speed drifts: the baseline's time moved by 1.5x within minutes here).

Run::

    python benchmarks/bench_run.py                  # generates the file once (benchmarks/_data/)
    python benchmarks/bench_run.py --full-baseline
"""

from __future__ import annotations

import argparse
import os
import shutil
import statistics
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
DATA = HERE / "_data"


def ensure_file(n_epochs: int) -> Path:
    path = DATA / f"bench_{n_epochs}.nmea"
    if not path.exists():
        from driftproc.synth import write_benchmark_nmea

        DATA.mkdir(parents=True, exist_ok=True)
        t = time.perf_counter()
        info = write_benchmark_nmea(path, n_epochs=n_epochs)
        took = time.perf_counter() - t
        print(f"generated {path} ({info['lines']:,} lines, {info['bytes'] / 1e6:.0f} MB) in {took:.0f} s")
    return path


def count_lines(path: Path) -> int:
    with open(path, "rb") as f:
        return sum(b.count(b"\n") for b in iter(lambda: f.read(1 << 24), b""))


# ----------------------------------------------------------------------------- the baseline
def baseline(path: Path, out: Path, max_lines: int | None) -> dict:
    """The straightforward script: pynmea2, pandas, scipy; returns step times (s)."""
    import numpy as np
    import pandas as pd
    import pyproj
    from scipy import signal

    times = {}
    c_start = time.process_time()
    t0 = time.perf_counter()
    from _timing import pynmea2_track

    df, n = pynmea2_track(path, max_lines)
    tr = pyproj.Transformer.from_crs(4326, 32750, always_xy=True)
    df["easting"], df["northing"] = tr.transform(df["lon"].to_numpy(), df["lat"].to_numpy())
    df.to_parquet(out / "ingest.parquet")
    times["parse+ingest"] = time.perf_counter() - t0

    t = time.perf_counter()
    g = df.set_index("time")[["easting", "northing", "lat", "lon"]].resample("1s").asfreq()
    missing = g["easting"].isna()
    run_id = (missing != missing.shift()).cumsum()
    run_len = missing.groupby(run_id).transform("size")
    long_gap = missing & (run_len > 10)
    g = g.interpolate(limit_area="inside")
    g[long_gap] = np.nan  # measure gap lengths first: interpolate(limit=10) would fill part of long gaps
    g["interpolated"] = missing & ~long_gap
    g = g[~long_gap].copy()
    step = g.index.to_series().diff() > pd.Timedelta("1s")
    g["segment"] = step.cumsum().astype(int)
    g.to_parquet(out / "gaps.parquet")
    times["gaps"] = time.perf_counter() - t

    t = time.perf_counter()

    def surf(s):
        de = s["easting"].shift(-2) - s["easting"].shift(2)
        sp = np.hypot(de, s["northing"].shift(-2) - s["northing"].shift(2)) / 4.0
        fast = sp > 2.0
        runs = (fast != fast.shift()).cumsum()
        length = fast.groupby(runs).transform("size")
        ev = fast & (length >= 2)
        return ev.rolling(7, center=True, min_periods=1).max().astype(bool)  # 3 s margins

    g["surfing"] = g.groupby(g["segment"].to_numpy(), group_keys=False).apply(surf)
    s = g[~g["surfing"]].copy()
    step = s.index.to_series().diff() > pd.Timedelta("1s")
    s["segment"] = step.cumsum().astype(int)
    s.to_parquet(out / "surfing.parquet")
    times["surfing"] = time.perf_counter() - t

    t = time.perf_counter()
    sos = signal.butter(5, 0.05, fs=1.0, output="sos")

    def lp(seg):
        seg = seg.copy()
        if len(seg) > 21:
            for c in ("easting", "northing"):
                seg[c + "_raw"] = seg[c]
                seg[c] = signal.sosfiltfilt(sos, seg[c].to_numpy())
        return seg

    f = s.groupby(s["segment"].to_numpy(), group_keys=False).apply(lp)
    f.to_parquet(out / "filtered.parquet")
    times["filter"] = time.perf_counter() - t

    t = time.perf_counter()

    def vel(seg):
        seg = seg.copy()
        if len(seg) > 2:
            seg["u"] = np.gradient(seg["easting"].to_numpy(), 1.0)
            seg["v"] = np.gradient(seg["northing"].to_numpy(), 1.0)
            seg["ax"] = np.gradient(seg["u"].to_numpy(), 1.0)
            seg["ay"] = np.gradient(seg["v"].to_numpy(), 1.0)
        return seg

    v = f.groupby(f["segment"].to_numpy(), group_keys=False).apply(vel)
    v.to_parquet(out / "velocity.parquet")
    times["velocity"] = time.perf_counter() - t
    times["lines"] = min(n, max_lines) if max_lines else n
    times["rows"] = len(v)
    times["cpu"] = time.process_time() - c_start
    return times


# ----------------------------------------------------------------------------- driftproc
def driftproc_run(path: Path, out: Path, figure: bool = True, keep_stages: bool = False):
    """One whole ``driftproc -q run`` process: wall, CPU and peak RSS (os.wait4)."""
    sys.path.insert(0, str(HERE))
    from _timing import driftproc_cmd, run_child

    return run_child([*driftproc_cmd(), "-q", "run", str(path), "-o", str(out), "--overwrite", "--no-progress",
                      "--figure" if figure else "--no-figure", *(["--keep-stages"] if keep_stages else [])])


def memory_scan(sizes: list[int], tmp: Path) -> None:
    """Peak RSS of `driftproc run` (figure, default outputs) against the number of epochs.

    The fit uses the peak of the process and its children together (a small run's figure worker),
    sampled every 50 ms: shared copy-on-write pages count twice, so it errs high.
    """
    import numpy as np

    pts = []
    for n in sizes:
        p = ensure_file(n)
        s = driftproc_run(p, tmp / f"mem{n}")
        pts.append((n, s.tree_rss_mb if s.tree_rss_mb == s.tree_rss_mb else s.maxrss_mb))
        print(f"  {n:>9,} epochs: peak RSS {s.maxrss_mb:6.0f} MB (with children, sampled: {s.tree_rss_mb:6.0f} MB), "
              f"wall {s.wall_s:.1f} s")
    if len(pts) >= 2:
        x, y = np.array(pts, float).T
        slope, icpt = np.polyfit(x, y, 1)
        print(f"  linear fit: {icpt:.0f} MB + {slope * 1e6:.0f} MB per million epochs "
              f"({slope * 1048576:.0f} bytes per epoch)")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--epochs", type=int, default=1_000_000)
    ap.add_argument("--baseline-lines", type=int, default=300_000,
                    help="lines the baseline parses; its time is extrapolated to the file (default 300000)")
    ap.add_argument("--full-baseline", action="store_true", help="run the baseline on the whole file")
    ap.add_argument("--repeat", type=int, default=3, help="driftproc runs of each kind (median and range)")
    ap.add_argument("--memory-scan", type=str, default=None,
                    help="comma-separated epoch counts: peak RSS of `run` at each (e.g. 100000,300000,1000000)")
    args = ap.parse_args(argv)
    sys.path.insert(0, str(HERE))
    from _timing import Series, load

    path = ensure_file(args.epochs)
    total_lines = count_lines(path)
    tmp = Path(tempfile.mkdtemp(prefix="bench_run_"))
    print(f"before: {load()}")
    kinds = {"figure": {"figure": True}, "no figure": {"figure": False},
             "figure, --keep-stages": {"figure": True, "keep_stages": True}}
    res = {k: Series() for k in kinds}
    lines = None if args.full_baseline else min(args.baseline_lines, total_lines)
    bases: list[dict] = []
    try:
        driftproc_run(path, tmp / "warm")  # page cache, numba cache
        # the baseline runs once per repeat, right after driftproc's runs of that repeat: the
        # machine's speed drifts (its Python-bound work by up to 1.5x within minutes here), and a
        # ratio is only fair between runs that saw the same machine
        for i in range(args.repeat):
            for k, kw in kinds.items():
                res[k].add(driftproc_run(path, tmp / f"dp{i}", **kw))
            (tmp / f"base{i}").mkdir()
            bases.append(baseline(path, tmp / f"base{i}", lines))
        if args.memory_scan:
            print("peak memory of `driftproc run` against the input:")
            memory_scan([int(x) for x in args.memory_scan.split(",")], tmp)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)

    def measured(b: dict) -> float:
        return sum(v for k, v in b.items() if k not in ("lines", "rows", "cpu"))

    scale = total_lines / bases[0]["lines"]
    base_runs = [measured(b) * scale for b in bases]
    base_cpus = [b["cpu"] * scale for b in bases]
    base, base_cpu = statistics.median(base_runs), statistics.median(base_cpus)
    print(f"file: {path.name}: {args.epochs:,} epochs, {total_lines:,} lines, {os.path.getsize(path) / 1e6:.0f} MB")
    for k, s in res.items():
        print(f"driftproc -q run ({k}; {args.repeat} runs, median (min-max)): {s.text()}")
    b = bases[len(bases) // 2]
    steps = ", ".join(f"{k} {v:.1f} s" for k, v in b.items() if k not in ("lines", "rows", "cpu"))
    spread = f"median {base:.2f} s ({min(base_runs):.2f}-{max(base_runs):.2f}) of {len(bases)} runs"
    if scale > 1.0:
        print(f"baseline pynmea2 + pandas + scipy on {b['lines']:,} of {total_lines:,} lines, once per repeat: "
              f"{measured(b):.1f} s in the middle run ({steps})")
        print(f"baseline extrapolated to the whole file (x{scale:.2f}, linear in lines): {spread} "
              f"(CPU {base_cpu:.1f} s)")
    else:
        print(f"baseline pynmea2 + pandas + scipy, whole file: {spread}, CPU {base_cpu:.1f} s ({steps})")
    fig, keep = res["figure"], res["figure, --keep-stages"]
    pairs = [bw / s.wall_s for bw, s in zip(base_runs, fig.samples)]
    print(f"ratio baseline / driftproc run with the figure, per repeat (each baseline against the run just "
          f"before it): median {statistics.median(pairs):.1f}x (range {min(pairs):.1f}-{max(pairs):.1f}x; "
          f"target >= 25x); ratio of the medians {base / fig.wall[0]:.1f}x; writing every stage file as the "
          f"baseline does (--keep-stages): {base / keep.wall[0]:.1f}x")
    print(f"ratio of CPU times (less sensitive to the load; baseline CPU {base_cpu:.1f} s): with the figures "
          f"{base_cpu / fig.cpu[0]:.1f}x, without {base_cpu / res['no figure'].cpu[0]:.1f}x, "
          f"--keep-stages {base_cpu / keep.cpu[0]:.1f}x")
    print(f"after: {load()}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
