"""Benchmark of the drifter-response simulator: the full Table 1 sweep (9 currents).

Prints
  1. the wall time of the full sweep as ``driftproc simulate sweep`` runs it
     (independent chunks of the compiled kernel on a thread pool);
  2. the time of running the same simulations one at a time in a loop
     (``simulate_one`` per row, one thread), measured on every k-th row of the
     sweep (a stratified subset) and extrapolated to the whole sweep -- and the
     ratio of the two;
  3. the design comparison behind the compiled kernel: one RHS-worth of flow
     evaluations for every control point of the sweep, numpy-vectorised over
     all simulations (the "one state array" design) against the compiled
     kernel's cost per RK stage.

Usage::

    .venv/bin/python benchmarks/bench_sim.py [--every 10] [--workers N] [--chunk-size 8]
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np


def _numpy_field(wp, tab, x, z, t):
    """The flow of :func:`driftproc.sim.flow.field_point`, numpy-vectorised over (S, P) points."""
    from driftproc.sim.flow import W_C, W_C0, W_CE, W_DEPTH, W_ETAT, W_HT, W_L, W_S0, W_S1, W_S2, W_U, W_VS

    S, M = tab.shape[0], tab.shape[2]
    col = lambda k: wp[:, k][:, None]  # noqa: E731
    f = (x - col(W_CE) * t) / col(W_L)
    f -= np.floor(f)
    pos = f * M
    i = np.minimum(pos.astype(np.int64), M - 1)
    w1 = pos - i
    i1 = np.where(i + 1 == M, 0, i + 1)
    base = (np.arange(S) * 4 * M)[:, None]
    flat = tab.reshape(-1)

    def lerp(k):
        return flat[base + k * M + i] * (1 - w1) + flat[base + k * M + i1] * w1

    eta, ex, exx, eb = lerp(0), lerp(1), lerp(2), lerp(3)
    h, c0, C = col(W_DEPTH), col(W_C0), col(W_C)
    zc = np.maximum(z, -h)
    zh = zc + h
    u_cn = c0 * eta / h
    w = -c0 * zh * ex / h
    ax = (u_cn - C) * c0 * ex / h
    az = -(u_cn - C) * c0 * zh * exx / h + c0 * c0 * zh * ex * ex / (h * h)
    r = np.clip((zc - eta + eb) / np.where(eb > 0, 2 * eb, 1.0), 0, 1)
    ut = np.where((eb > 0) & (zc > eta - eb), u_cn + (C - u_cn) * r, u_cn)
    zeta = zh / col(W_HT)
    v = np.where(zc < col(W_ETAT), -col(W_VS) * (col(W_S0) + col(W_S1) * zeta + col(W_S2) * zeta**2), 0.0)
    return col(W_U) + v + ut, w, ax, az, eta, eta + eb


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--every", type=int, default=10, help="loop baseline on every k-th simulation (default 10)")
    ap.add_argument("--workers", type=int, default=None, help="threads for the sweep (default: CPU count)")
    ap.add_argument("--chunk-size", type=int, default=8)
    args = ap.parse_args(argv)

    from driftproc.sim.sweep import SimConfig, SweepSpec, _batch_arrays, run_chunk, run_sweep, simulate_one, sweep_table

    spec = SweepSpec()
    params = sweep_table(spec)
    n = len(params)
    workers = args.workers or os.cpu_count() or 1
    print(f"Table 1 sweep: {n} simulations ({len(spec.currents_ms)} currents), {os.cpu_count()} CPUs")

    t = time.perf_counter()
    run_chunk(params.iloc[:2])  # compile / load the numba cache
    print(f"  warm-up (numba compile or cache load)        {time.perf_counter() - t:8.2f} s")

    t, c = time.perf_counter(), time.process_time()
    res = run_sweep(params, chunk_size=args.chunk_size, workers=workers)
    t_sweep, c_sweep = time.perf_counter() - t, time.process_time() - c
    steps = int(res.n_steps.sum())
    print(f"  full sweep, {workers} threads, chunks of {args.chunk_size:<3d}        {t_sweep:8.2f} s wall"
          f"   ({c_sweep:.1f} s CPU, {steps / 1e6:.1f} M RK4 steps, {c_sweep / steps * 1e6:.2f} us CPU/step)")

    sub = params.iloc[:: args.every]
    t, c = time.perf_counter(), time.process_time()
    for row in sub.itertuples(index=False):
        simulate_one(height_m=row.height_m, period_s=row.period_s, roller_c=row.roller_c,
                     n_parachutes=row.n_parachutes, current_ms=row.current_ms, depth_m=row.depth_m,
                     release_phase=row.release_phase, record=False)
    t_sub, c_sub = time.perf_counter() - t, time.process_time() - c
    # extrapolate by simulated work (RK4 steps), not by count: runs differ in length
    steps_sub = int(res.n_steps.iloc[:: args.every].sum())
    t_loop = t_sub * steps / steps_sub
    print(f"  one at a time in a loop: {len(sub)} of {n} runs (every {args.every}th) "
          f"{t_sub:6.2f} s -> extrapolated {t_loop:8.2f} s wall"
          f"   ({c_sub / steps_sub * 1e6:.2f} us CPU/step)")
    print(f"  ratio loop / sweep (wall)                    {t_loop / t_sweep:8.2f} x")
    print(f"  parallel efficiency of the sweep: CPU/wall = {c_sweep / t_sweep:.2f} of {workers} threads"
          " (below 2 means other jobs shared the machine)")

    # design check: numpy-vectorised flow evaluation for the whole sweep state vs the compiled kernel
    _, arrays = _batch_arrays(params, SimConfig())
    wp, tab, ep = arrays[0], arrays[1], arrays[2]
    npts = int(ep[:, :, 3].sum())
    x = np.tile(np.linspace(0, 30, 50), (n, 1))
    z = np.tile(np.linspace(-0.5, 0.0, 50), (n, 1))
    _numpy_field(wp, tab, x, z, 1.0)
    reps = 20
    c = time.process_time()
    for _ in range(reps):
        _numpy_field(wp, tab, x, z, 1.0)
    t_np = (time.process_time() - c) / reps  # CPU time (numpy runs single-threaded here)
    t_np_pts = t_np * npts / x.size
    per_stage_compiled = c_sweep / (4 * steps) * n  # CPU time of one RK stage of all sims
    print(f"  numpy flow evaluation, all {npts} control points of the sweep: {t_np_pts * 1e3:.2f} ms per RK stage"
          f" CPU (flow only; a full numpy RHS is several times this)")
    print(f"  compiled kernel, complete RK stage of all {n} sims:        {per_stage_compiled * 1e3:.2f} ms CPU")
    est = t_np_pts * 4 * steps / n
    print(f"  -> a numpy whole-sweep state array would need >= {est:.0f} s CPU (flow evaluation alone)"
          f" against {c_sweep:.0f} s CPU for the whole compiled sweep")


if __name__ == "__main__":
    main()
