"""Benchmark: the two figures of `driftproc run` (trajectory.png, timeseries.png), in-process.

The figures get exactly what ``pipeline._figures`` gives them: the velocity table, the
surfing samples at their positions before rejection (the gaps table's rows the surfing
stage flags), the local frame and UTM zone, the deployment windows of ``summary.json``
and the title.  The tables come from a ``driftproc run --keep-stages`` of the benchmark
inputs (made once, under ``benchmarks/_data/figures_*``): a 1,000-fix file and the
1,000,000-epoch file of ``bench_run.py``.

Each size runs in a fresh child process, which times

* the import of ``matplotlib.pyplot`` (Agg), then the **first** call of each figure (the
  trajectory first, as ``run`` draws it): font loading, first-use caches, the draw and write
  (a fresh process pays import + first call; the run's figure worker pays the import while
  the chain runs);
* then ``--repeat`` **warm** calls of each, median and range,
* then both at once through a warm figure worker (:mod:`driftproc._figworker`, Linux), as ``run``
  draws them: the time ``submit`` takes here (the columns go through a shared file), the time
  until both are drawn, each figure's wall and CPU time in the worker (its first and only draw
  there, as in a run), and the worker processes' peak RSS (``--worker-repeat`` fresh workers),

as wall and CPU time (user + sys of the process), with the extra peak memory of a call over
the memory held before it (RSS sampled every 2 ms, after ``malloc_trim``) and the PNG's size.

Run::

    python benchmarks/bench_figures.py                 # both sizes, 5 warm repeats
    python benchmarks/bench_figures.py --sizes 1000 --repeat 9
    python benchmarks/bench_figures.py --sizes 1000000 --repeat 3 --worker-repeat 3
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
DATA = HERE / "_data"
INPUTS = {1000: "small_1000.nmea", 1_000_000: "bench_1000000.nmea"}


def run_folder(n_epochs: int) -> Path:
    """A ``driftproc run --keep-stages`` folder of the benchmark input of that size (made once)."""
    out = DATA / f"figures_{n_epochs}"
    if (out / "summary.json").exists() and (out / "gaps.parquet").exists():
        return out
    src = DATA / INPUTS[n_epochs]
    if not src.exists():
        from driftproc.synth import write_benchmark_nmea

        DATA.mkdir(parents=True, exist_ok=True)
        kw = {"corrupt_fraction": 0.005, "seed": 0} if n_epochs < 10_000 else {}  # as bench_small / bench_run
        write_benchmark_nmea(src, n_epochs=n_epochs, **kw)
    cmd = [sys.executable, "-m", "driftproc.cli.main", "-q", "run", str(src), "-o", str(out), "--overwrite",
           "--no-progress", "--keep-stages", "--no-figure"]
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL)
    return out


def figure_arguments(folder: Path):
    """The velocity table and the keyword arguments ``pipeline._figures`` passes to each figure."""
    from driftproc.io.stagefile import read_stage

    velocity, meta = read_stage(folder / "velocity.parquet")
    gaps, _ = read_stage(folder / "gaps.parquet")
    surf, _ = read_stage(folder / "surfing.parquet", columns=["surfing"])
    marks = gaps.loc[surf["surfing"].to_numpy(dtype=bool)].assign(surfing=True)
    del gaps, surf
    summary = json.loads((folder / "summary.json").read_text())
    title = f"{len(summary['drifters'])} drifter(s), {Path(str(summary['inputs'][0])).name}"
    windows = [(w["drifter"], w["start"], w["end"]) for w in summary.get("windows") or []] or None
    common = {"local": True, "title": title}
    return velocity, {
        "trajectory": {"surfing": marks, "frame": meta.frame, "crs_epsg": meta.crs_epsg, **common},
        "timeseries": {"windows": windows, **common},
    }


def _rss_mb() -> float:
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE") / 1e6


class PeakRSS:
    """Highest RSS while the block runs (sampled every 2 ms), minus the RSS before it, MB."""

    def __enter__(self):
        self.base = self.peak = _rss_mb()
        self._stop = threading.Event()
        self._t = threading.Thread(target=self._watch, daemon=True)
        self._t.start()
        return self

    def _watch(self):
        while not self._stop.wait(0.002):
            self.peak = max(self.peak, _rss_mb())

    def __exit__(self, *exc):
        self._stop.set()
        self._t.join()
        self.peak = max(self.peak, _rss_mb())
        self.extra_mb = self.peak - self.base


def _trim() -> None:
    """Give freed heap pages back (glibc), so a call's extra peak is not hidden by pages kept resident."""
    from driftproc._memory import release_free_memory

    release_free_memory()


def timed(fn):
    """Wall s, CPU s (this process, user + sys) and extra peak MB of one call."""
    _trim()
    with PeakRSS() as m:
        c, t = time.process_time(), time.perf_counter()
        fn()
        t, c = time.perf_counter() - t, time.process_time() - c
    return t, c, m.extra_mb


def child(folder: Path, repeat: int, worker_repeat: int = 1, default_malloc: bool = False) -> dict:
    """Run in a fresh process: the first call of each figure, then the warm repeats, then the worker."""
    worker = None
    if default_malloc:  # what the worker's glibc tuning buys: its figures drawn without it
        import driftproc._figworker

        driftproc._figworker._keep_freed_memory = lambda: False
    if _can_fork():  # forked first, as run forks it: before the tables (and pandas) are loaded
        from driftproc._figworker import FigureWorker

        worker = FigureWorker()
        time.sleep(3.0)  # its import of matplotlib, before anything here is timed
    velocity, kwargs = figure_arguments(folder)
    tmp = Path(tempfile.mkdtemp(prefix="bench_figures_"))
    res: dict = {"rows": len(velocity), "columns": velocity.shape[1]}

    def draw(name):
        if name == "trajectory":
            from driftproc.plots.trajectory import save_trajectory_figure as save
        else:
            from driftproc.plots.timeseries import save_timeseries_figure as save
        return lambda: save(velocity, tmp / f"{name}.png", **kwargs[name])

    assert "matplotlib" not in sys.modules, "the first call is to include matplotlib's import"

    def import_pyplot():
        from driftproc.plots._mpl import pyplot

        pyplot()

    res["import"] = timed(import_pyplot)
    for name in ("trajectory", "timeseries"):
        res[name] = {"first": timed(draw(name)), "warm": []}
    for _ in range(repeat):
        for name in ("trajectory", "timeseries"):
            res[name]["warm"].append(timed(draw(name)))
    for name in ("trajectory", "timeseries"):
        res[name]["png_kb"] = (tmp / f"{name}.png").stat().st_size / 1e3
        (tmp / f"{name}.png").unlink()
    res["worker"] = []
    for i in range(worker_repeat if worker is not None else 0):
        if i:  # a fresh worker each time (one serves one run); its import before anything is timed
            from driftproc._figworker import FigureWorker

            worker = FigureWorker()
            time.sleep(3.0)
        res["worker"].append(worker_timing(worker, velocity, kwargs, tmp))
    for p in tmp.iterdir():
        p.unlink()
    tmp.rmdir()
    return res


def _can_fork() -> bool:
    return hasattr(os, "fork") and sys.platform.startswith("linux") and len(os.sched_getaffinity(0)) >= 2


def worker_timing(worker, velocity, kwargs: dict, tmp: Path) -> dict:
    """Both figures through a warm :class:`~driftproc._figworker.FigureWorker`, as ``run`` sends them.

    The jobs are sent (the figure columns, through the worker's shared file) and the answer
    awaited: wall and CPU of this process for ``submit``, wall until ``collect`` returns, and the
    peak summed RSS of the worker's processes while they draw (sampled every 10 ms from ``/proc``).
    """
    from driftproc.plots.data import figure_data
    from driftproc.plots.timeseries import save_timeseries_figure
    from driftproc.plots.trajectory import save_trajectory_figure

    kw = {k: dict(v) for k, v in kwargs.items()}
    data = figure_data(velocity, surfing=kw["trajectory"].pop("surfing"))
    jobs = [(f"{name}.png", _timed_draw, (save, tmp / f"w_{name}.json", data, tmp / f"w_{name}.png"), kw[name])
            for name, save in (("trajectory", save_trajectory_figure), ("timeseries", save_timeseries_figure))]
    with worker as w:
        pids = [w._proc.pid]
        peak = [0.0]
        stop = threading.Event()

        def watch():
            while not stop.wait(0.01):
                total = 0
                for pid in set(pids) | _children(pids[0]):
                    try:
                        with open(f"/proc/{pid}/statm") as f:
                            total += int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE")
                    except OSError:
                        pass
                peak[0] = max(peak[0], total / 1e6)

        t = threading.Thread(target=watch, daemon=True)
        t.start()
        c, t0 = time.process_time(), time.perf_counter()
        sent = w.submit(jobs)
        t_submit, c_submit = time.perf_counter() - t0, time.process_time() - c
        done = w.collect()
        t_all = time.perf_counter() - t0
        stop.set()
        t.join()
    assert sent and done == {"trajectory.png": None, "timeseries.png": None}, done
    each = {name: json.loads((tmp / f"w_{name}.json").read_text()) for name in ("trajectory", "timeseries")}
    return {"submit": (t_submit, c_submit), "both": t_all, "peak_mb": peak[0], **each}


def _timed_draw(save, out_json: Path, *args, **kwargs) -> None:
    """``save(*args, **kwargs)`` in the worker; its wall, CPU (user + sys), sys and page faults written to ``out_json``.

    The figure worker pickles this function by name (``__main__`` here): its fork finds it.
    """
    import resource

    r0, t = resource.getrusage(resource.RUSAGE_SELF), time.perf_counter()
    save(*args, **kwargs)
    t, r1 = time.perf_counter() - t, resource.getrusage(resource.RUSAGE_SELF)
    user, sys_ = r1.ru_utime - r0.ru_utime, r1.ru_stime - r0.ru_stime
    Path(out_json).write_text(json.dumps({"wall": t, "cpu": user + sys_, "sys": sys_,
                                          "faults": r1.ru_minflt - r0.ru_minflt}))


def _children(pid: int) -> set[int]:
    """The descendants of ``pid`` (Linux ``/proc``)."""
    out: set[int] = set()
    todo = [pid]
    while todo:
        p = todo.pop()
        try:
            with open(f"/proc/{p}/task/{p}/children") as f:
                kids = [int(x) for x in f.read().split()]
        except OSError:
            kids = []
        out.update(kids)
        todo.extend(kids)
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", type=int, nargs="+", default=[1000, 1_000_000], choices=sorted(INPUTS))
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--worker-repeat", type=int, default=1, help="fresh figure workers timed (each drawing both)")
    ap.add_argument("--worker-default-malloc", action="store_true",
                    help="the workers draw without their glibc tuning (_figworker._keep_freed_memory)")
    ap.add_argument("--child", type=Path, help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.child:
        print(json.dumps(child(args.child, args.repeat, args.worker_repeat, args.worker_default_malloc)))
        return 0
    print(f"load average before: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")
    for n in args.sizes:
        folder = run_folder(n)
        out = subprocess.run([sys.executable, __file__, "--child", str(folder), "--repeat", str(args.repeat),
                              "--worker-repeat", str(args.worker_repeat),
                              *(["--worker-default-malloc"] if args.worker_default_malloc else [])],
                             check=True, capture_output=True, text=True).stdout
        r = json.loads(out.strip().splitlines()[-1])
        print(f"{n:,} epochs: velocity table {r['rows']:,} rows x {r['columns']} columns; "
              f"import matplotlib.pyplot in the fresh process: wall {r['import'][0]:.2f} s, CPU {r['import'][1]:.2f} s")
        for name in ("trajectory", "timeseries"):
            f, w = r[name]["first"], r[name]["warm"]
            wall = [x[0] for x in w]
            cpu = [x[1] for x in w]
            mem = max(x[2] for x in w)
            print(f"  {name:<10}  first call (fresh process): wall {f[0]:5.2f} s, CPU {f[1]:5.2f} s, "
                  f"+{f[2]:4.0f} MB peak | warm x{len(w)}: wall {statistics.median(wall):5.2f} s "
                  f"({min(wall):.2f}-{max(wall):.2f}), CPU {statistics.median(cpu):5.2f} s, +{mem:4.0f} MB peak"
                  f" | PNG {r[name]['png_kb']:.0f} kB")
        for i, wk in enumerate(r.get("worker") or ()):
            tr, ts = wk["trajectory"], wk["timeseries"]
            print(f"  both through the warm figure worker: submit wall {wk['submit'][0]:.3f} s, CPU "
                  f"{wk['submit'][1]:.3f} s here; both drawn (submit to collect) {wk['both']:.2f} s "
                  f"(in the worker: trajectory wall {tr['wall']:.2f} s, CPU {tr['cpu']:.2f} s, of which sys "
                  f"{tr['sys']:.2f} s, {tr['faults']} page faults; timeseries wall {ts['wall']:.2f} s, CPU "
                  f"{ts['cpu']:.2f} s, sys {ts['sys']:.2f} s, {ts['faults']} faults); "
                  f"worker processes' peak RSS {wk['peak_mb']:.0f} MB"
                  + (" (forked after the tables were read: they count in it)" if i else ""))
    print(f"load average after: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
