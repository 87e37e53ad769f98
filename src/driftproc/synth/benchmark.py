"""Large synthetic logs for benchmarks: one big NMEA file, or a folder tree of many drifters.

Both use the full simulator (:func:`~driftproc.synth.deployment.simulate_deployment`),
vectorised over drifters, and write in batches so that memory stays bounded by
the batch, not by the output size.
"""

from __future__ import annotations

import json
import math
import time
from pathlib import Path

import numpy as np

from driftproc.errors import OutputError
from driftproc.synth._atomic import atomic_write_chunks, atomic_write_text
from driftproc.synth.deployment import DeploymentConfig, simulate_deployment, write_nmea, write_truth
from driftproc.synth.logger import LoggerModel
from driftproc.synth.nmea import CORRUPTION_KINDS, render_epochs

__all__ = ["write_benchmark_nmea", "write_deployment_tree"]


def _sub_seed(seed: int, k: int) -> int:
    return int(np.random.SeedSequence([seed, k]).generate_state(1, dtype=np.uint64)[0] % (2**63))


def write_benchmark_nmea(path: str | Path, n_epochs: int = 1_000_000, corrupt_fraction: float = 0.005,
                         seed: int = 0, n_drifters: int | None = None, *, run_s: int = 3600, gap_s: int = 600,
                         start_utc: str = "2024-02-29T23:35:00", gsv: bool = False,
                         runs_per_batch: int = 60, overwrite: bool = False) -> dict:
    """Write one large NMEA file (GGA + RMC every second) for parser benchmarks.

    The file is the log of one receiver used on consecutive runs: ``n_drifters``
    simulated drifter tracks of ``run_s`` seconds each (default: as many
    1-hour runs as ``n_epochs`` needs), each run starting ``gap_s`` after the
    previous one ended, with the power-up no-fix epochs, submergence dropouts
    and surfing of a real deployment.  1e6 epochs give ~2.0 M lines, ~145 MB.

    Parameters
    ----------
    path : path
        Output file (written atomically).
    n_epochs : int
        Number of 1-Hz epochs simulated in total (dropouts write no line).
    corrupt_fraction : float
        Expected fraction of GGA/RMC lines corrupted (split over bad checksum,
        truncated line, binary garbage).
    seed : int
        Master seed; batch k uses an independent seed derived from (seed, k).
    n_drifters : int, optional
        Number of runs (simulated drifter tracks); default ``ceil(n_epochs / run_s)``.
    run_s, gap_s : int
        Length of a run and the logger-off gap between runs (s).
    gsv : bool
        Also write GSA/GSV once a minute.
    runs_per_batch : int
        Runs simulated together (memory ~ runs_per_batch * run_s * 0.5 kB).
    overwrite : bool
        Replace an existing file (else :class:`~driftproc.errors.OutputError`).

    Returns
    -------
    dict
        ``path``, ``epochs``, ``lines``, ``bytes``, ``corrupt_lines`` (by kind),
        ``runs``, ``seconds`` (wall time).
    """
    t_start = time.perf_counter()
    path = Path(path)
    if n_epochs < 1:
        raise ValueError(f"n_epochs must be >= 1, got {n_epochs}")
    if not 0.0 <= corrupt_fraction < 0.5:
        raise ValueError(f"corrupt_fraction must be in [0, 0.5), got {corrupt_fraction}")
    if path.exists() and not overwrite:
        raise OutputError(f"{path} exists; pass overwrite=True (--overwrite) to replace it")
    n_runs = n_drifters if n_drifters is not None else math.ceil(n_epochs / run_s)
    if n_runs < 1:
        raise ValueError(f"n_drifters must be >= 1, got {n_drifters}")
    run_s = math.ceil(n_epochs / n_runs)
    if run_s < 60:
        raise ValueError(f"runs of {run_s} s are too short (< 60 s); use fewer n_drifters")
    logger = LoggerModel(corrupt_rate_per_line=corrupt_fraction, gsv_interval_s=60 if gsv else 10**9)
    stats = {"epochs": 0, "lines": 0, "bytes": 0, "corrupt_lines": dict.fromkeys(CORRUPTION_KINDS, 0)}

    def chunks():
        done = 0
        for b, r0 in enumerate(range(0, n_runs, runs_per_batch)):
            nb = min(runs_per_batch, n_runs - r0)
            cfg = DeploymentConfig(name="benchmark", start_utc=start_utc, n_drifters=nb, duration_s=run_s,
                                   duration_jitter_s=0, release_window_s=0, logger=logger)
            dep = simulate_deployment(cfg, seed=_sub_seed(seed, b), count_lines=False)
            for j, did in enumerate(dep.drifters):
                k = r0 + j
                keep_s = min(run_s, n_epochs - done)
                if keep_s <= 0:
                    return
                ep, cor = _shift_truncate(dep.epochs[did], dep.corruptions[did], k * (run_s + gap_s), keep_s,
                                          logger.gsv_interval_s)
                data, info = render_epochs(ep, cor, dep.sky[did] if gsv else None,
                                           geoid_sep_m=logger.geoid_sep_m)
                done += keep_s
                stats["epochs"] += keep_s
                stats["lines"] += info["n_lines"]
                for kk in cor["kind"]:
                    stats["corrupt_lines"][CORRUPTION_KINDS[int(kk)]] += 1
                yield data
            del dep

    stats["bytes"] = atomic_write_chunks(path, chunks())
    stats.update(path=str(path), runs=n_runs, seconds=round(time.perf_counter() - t_start, 3))
    return stats


def _shift_truncate(ep: dict, cor: dict, shift_s: int, keep_s: int, gsv_interval_s: int) -> tuple[dict, dict]:
    t_first = int(ep["t_s"][0])
    keep = ep["t_s"] < t_first + keep_s
    ep2 = {k: v[keep] for k, v in ep.items()}
    ep2["t_s"] = ep2["t_s"] + shift_s
    ep2["gsa"] = ep2["t_s"] % gsv_interval_s == 0
    ck = cor["epoch"] < keep.sum()
    return ep2, {k: v[ck] for k, v in cor.items()}


def write_deployment_tree(root: str | Path, n_drifters: int = 50, hours: float = 24.0, *, seed: int = 0,
                          drifters_per_deployment: int = 5, start_utc: str = "2024-03-01T20:00:00",
                          truth: bool = False, overwrite: bool = False) -> dict:
    """Write many drifters x long durations as a tree of deployment folders.

    Layout: ``root/dep01/D01.nmea ... root/dep05/D50.nmea`` (drifter ids are
    unique across the tree), deployment k starting ``k`` days after
    ``start_utc``; with ``truth``, ``root/truth/depNN_truth.{parquet,json}``.
    One deployment folder is simulated and written at a time, so memory is
    bounded by ``drifters_per_deployment * hours`` (about 60 MB per
    drifter-day), not by the tree.  Continuous 1-Hz logs, ``hours`` long.
    A tree summary is written to ``root/tree.json``.

    Returns
    -------
    dict
        The summary (deployments, files, bytes, seconds).
    """
    t_start = time.perf_counter()
    root = Path(root)
    if n_drifters < 1 or drifters_per_deployment < 1:
        raise ValueError("n_drifters and drifters_per_deployment must be >= 1")
    if not hours > 0:
        raise ValueError(f"hours must be > 0, got {hours}")
    duration = int(round(hours * 3600))
    if duration < 60:
        raise ValueError(f"hours={hours} is shorter than a minute")
    summary_path = root / "tree.json"
    if summary_path.exists() and not overwrite:
        raise OutputError(f"{summary_path} exists; pass overwrite=True (--overwrite) to replace it")
    n_dep = math.ceil(n_drifters / drifters_per_deployment)
    t0 = np.datetime64(start_utc, "s")
    deps, total_bytes, n_files = [], 0, 0
    for k in range(n_dep):
        nd = min(drifters_per_deployment, n_drifters - k * drifters_per_deployment)
        name = f"dep{k + 1:02d}"
        cfg = DeploymentConfig(name=name, start_utc=str(t0 + np.timedelta64(k, "D")), n_drifters=nd,
                               duration_s=duration, duration_jitter_s=min(120, duration // 10),
                               release_window_s=min(240, duration // 10),
                               first_drifter_number=k * drifters_per_deployment + 1)
        dep = simulate_deployment(cfg, seed=_sub_seed(seed, k), count_lines=truth)
        paths = write_nmea(dep, root / name, overwrite=overwrite)
        if truth:
            write_truth(dep, root / "truth", overwrite=overwrite)
        size = sum(p.stat().st_size for p in paths)
        total_bytes += size
        n_files += len(paths)
        deps.append({"deployment": name, "start_utc": cfg.start_utc + "Z", "drifters": dep.drifters,
                     "epochs": int(len(dep.truth)), "bytes": size})
        del dep
    summary = {"kind": "driftproc synthetic deployment tree", "seed": seed, "hours": hours,
               "n_drifters": n_drifters, "deployments": deps, "files": n_files, "bytes": total_bytes,
               "seconds": round(time.perf_counter() - t_start, 3)}
    atomic_write_text(summary_path, json.dumps(summary, indent=1) + "\n")
    return summary
