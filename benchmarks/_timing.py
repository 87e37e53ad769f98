"""Whole-process measurements shared by the benchmarks: wall, CPU and peak memory of one child.

The machine is shared, so every benchmark repeats and prints the median and the range, and
the load average; CPU time (user + sys of the child) moves less with the load than wall time.
"""

from __future__ import annotations

import os
import statistics
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path


@dataclass
class Sample:
    wall_s: float
    cpu_s: float
    maxrss_mb: float
    #: peak of the summed RSS of the process and its children (a run's figure worker), sampled
    #: every 50 ms with psutil; NaN without psutil
    tree_rss_mb: float = float("nan")


@dataclass
class Series:
    samples: list[Sample] = field(default_factory=list)

    def add(self, s: Sample) -> None:
        self.samples.append(s)

    def _stat(self, attr: str) -> tuple[float, float, float]:
        xs = [getattr(s, attr) for s in self.samples]
        return statistics.median(xs), min(xs), max(xs)

    @property
    def wall(self):
        return self._stat("wall_s")

    @property
    def cpu(self):
        return self._stat("cpu_s")

    @property
    def rss(self):
        return self._stat("maxrss_mb")

    @property
    def tree_rss(self):
        return self._stat("tree_rss_mb")

    def text(self) -> str:
        w, c, r, t = self.wall, self.cpu, self.rss, self.tree_rss
        tree = f", with children {t[0]:5.0f} MB" if t[0] == t[0] and t[0] > r[0] + 1 else ""
        return (f"wall {w[0]:6.2f} s ({w[1]:.2f}-{w[2]:.2f}), CPU {c[0]:6.2f} s ({c[1]:.2f}-{c[2]:.2f}), "
                f"peak RSS {r[0]:5.0f} MB{tree}")


def _tree_sampler(pid: int):
    """Start a thread sampling the summed RSS of ``pid`` and its descendants; returns (stop, peak)."""
    import threading

    try:
        import psutil
    except ImportError:
        return (lambda: None), [float("nan")]
    peak = [0.0]
    done = threading.Event()

    def loop():
        try:
            root = psutil.Process(pid)
        except psutil.Error:
            return
        while not done.is_set():
            total = 0
            try:
                for p in [root, *root.children(recursive=True)]:
                    try:
                        total += p.memory_info().rss
                    except psutil.Error:
                        pass
            except psutil.Error:
                break
            peak[0] = max(peak[0], total / 2**20)
            done.wait(0.05)  # every 10 ms slowed the 1,000-fix run it measured (1.17 s against 1.11 s)

    t = threading.Thread(target=loop, daemon=True)
    t.start()

    def stop():
        done.set()
        t.join()

    return stop, peak


def run_child(cmd: list[str], env: dict | None = None) -> Sample:
    """Run one command to completion; its own rusage (os.wait4), not all children's."""
    t = time.perf_counter()
    p = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, env=env)
    stop, tree_peak = _tree_sampler(p.pid)
    _, status, ru = os.wait4(p.pid, 0)
    wall = time.perf_counter() - t
    stop()
    err = p.stderr.read().decode(errors="replace") if p.stderr else ""
    p.returncode = os.waitstatus_to_exitcode(status)
    if p.returncode != 0:
        raise RuntimeError(f"{' '.join(cmd)} exited {p.returncode}: {err[-2000:]}")
    return Sample(wall, ru.ru_utime + ru.ru_stime, ru.ru_maxrss / 1024, max(tree_peak[0], ru.ru_maxrss / 1024))


def driftproc_cmd() -> list[str]:
    exe = Path(sys.executable).with_name("driftproc")
    return [str(exe)] if exe.exists() else [sys.executable, "-m", "driftproc.cli.main"]


def load() -> str:
    a = os.getloadavg()
    return f"load average {a[0]:.1f} (1 min) {a[1]:.1f} (5 min) on {os.cpu_count()} cores"


def pynmea2_track(path: Path, max_lines: int | None = None):
    """The naive scripts' parse: pynmea2 line by line, GGA + RMC of one second merged, into pandas.

    What a scientist writes first (the baseline of ``bench_small.py`` and ``bench_run.py``):
    fixes with quality > 0 and a date, sorted, one per time.  Returns ``(table, lines read)``.
    """
    import datetime as dt

    import pandas as pd
    import pynmea2

    rows, pending, n = [], {}, 0
    with open(path, encoding="ascii", errors="replace") as f:
        for line in f:
            n += 1
            if max_lines is not None and n > max_lines:
                break
            try:
                msg = pynmea2.parse(line.strip(), check=True)
            except (pynmea2.ParseError, ValueError, AttributeError, TypeError):
                continue
            try:
                if isinstance(msg, pynmea2.types.talker.GGA):
                    if int(msg.gps_qual or 0) > 0 and msg.lat:
                        pending = {"tod": msg.timestamp, "lat": msg.latitude, "lon": msg.longitude,
                                   "q": int(msg.gps_qual), "sats": int(msg.num_sats or 0),
                                   "hdop": float(msg.horizontal_dil or "nan")}
                elif isinstance(msg, pynmea2.types.talker.RMC):
                    if pending and msg.timestamp == pending["tod"] and msg.datestamp is not None:
                        pending["time"] = dt.datetime.combine(msg.datestamp, msg.timestamp)
                        rows.append(pending)
                    pending = {}
            except (ValueError, TypeError, AttributeError):
                continue
    df = pd.DataFrame(rows)
    df["time"] = pd.to_datetime(df["time"], utc=True)
    return df.drop(columns="tod").drop_duplicates("time").sort_values("time").reset_index(drop=True), n
