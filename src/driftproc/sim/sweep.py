"""Simulations as tables: one run, a chunk of runs, the paper's Table 1 sweep.

The unit of work is :func:`run_chunk`: a DataFrame of simulation parameters in,
a DataFrame of results out, with no shared state.  :func:`run_sweep` splits a
parameter table into chunks and hands them to a *scheduler*; the default runs
them on a thread pool (the compiled kernel releases the GIL).  Any object with
a ``map(func, iterable)`` method (``concurrent.futures`` executors, a Dask
``Client`` wrapped to return results) or a callable ``scheduler(func, chunks)``
can be passed instead.  Results are identical however the table is chunked.

Table 1 of the paper: H in {0.25, 0.5, 1, 2} m, T in {5, 10} s, roller c in
{2, 4, 6}, 0-3 parachutes, mean currents from -1 to 1 m/s, depth from the
breaking criterion H = 0.6 h, assemblies deeper than the water skipped.
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable, Iterable
from concurrent.futures import ThreadPoolExecutor
from dataclasses import asdict, dataclass, field, fields, replace
from pathlib import Path

import numpy as np
import pandas as pd

from driftproc.config import load_config
from driftproc.errors import ConfigError
from driftproc.sim.bodies import AssemblySpec, assembly_depth, initial_state, load_assembly, pack_assembly

__all__ = [
    "FlowSpec",
    "NumericsSpec",
    "SimConfig",
    "SweepSpec",
    "load_sim_config",
    "load_sweep",
    "sweep_table",
    "run_chunk",
    "run_sweep",
    "simulate_one",
    "PARAM_COLUMNS",
]

#: columns of a parameter table (one row per simulation)
PARAM_COLUMNS = ["height_m", "period_s", "depth_m", "roller_c", "n_parachutes", "current_ms", "release_phase"]


@dataclass(frozen=True)
class FlowSpec:
    """Flow-model choices (``[flow]`` of the assembly TOML).

    Attributes
    ----------
    roller_area_divisor : float
        ``F_t`` of eq. 6: roller area ``c H**2 / F_t`` (default 4; see :mod:`.roller`).
    roller_a, roller_b : float or None
        Roller length / position as fractions of L (None: crest to MWL).
    undertow : bool
        Include the undertow V(z) (eq. 4).
    undertow_curvature : float
        Shape s2 of V(z) (-1.5: zero bed shear, parabolic).
    period_frame : {"absolute", "intrinsic"}
        T fixed in the earth frame (the paper's Doppler effect) or relative to U.
    celerity : {"linear", "sqrt"}
        First-order celerity form.
    table_points : int
        Phase-table points per wavelength.
    wave_theory : {"cnoidal", "airy"}
        First-order cnoidal (the paper) or linear waves (tests, comparisons).
    """

    roller_area_divisor: float = 4.0
    roller_a: float | None = None
    roller_b: float | None = None
    undertow: bool = True
    undertow_curvature: float = -1.5
    period_frame: str = "absolute"
    celerity: str = "linear"
    table_points: int = 8192
    wave_theory: str = "cnoidal"


@dataclass(frozen=True)
class NumericsSpec:
    """Integration and averaging settings (``[numerics]`` of the assembly TOML).

    Attributes
    ----------
    dt_s : float
        Target RK4 step, s (rounded so that T is a whole number of steps).
    spinup : int
        Wave encounters discarded before averaging.
    average : int
        Wave encounters averaged over (paper: 3).
    max_periods : float
        Hard cap on the simulated time, in wave periods.
    initial_velocity : {"fluid", "rest"}
        Start elements at the local fluid velocity or at rest.
    record_every_s : float
        Trajectory sampling interval of :func:`simulate_one`, s.
    """

    dt_s: float = 0.002
    spinup: int = 2
    average: int = 3
    max_periods: float = 15.0
    initial_velocity: str = "fluid"
    record_every_s: float = 0.05


@dataclass(frozen=True)
class SimConfig:
    """Everything a simulation needs besides its Table-1 parameters."""

    assembly: AssemblySpec = field(default_factory=AssemblySpec)
    flow: FlowSpec = field(default_factory=FlowSpec)
    numerics: NumericsSpec = field(default_factory=NumericsSpec)

    def to_dict(self) -> dict:
        """Nested plain dict (for provenance metadata)."""
        return asdict(self)


def _table(cfg: dict, name: str, cls, path) -> dict:
    t = dict(cfg.get(name, {}))
    known = {f.name for f in fields(cls)}
    bad = set(t) - known
    if bad:
        raise ConfigError(f"{path}: unknown key(s) {sorted(bad)} in [{name}]; known: {sorted(known)}")
    for k in ("roller_a", "roller_b"):
        if t.get(k) == "auto":
            t[k] = None
    return t


def load_sim_config(path: str | Path | None = None) -> SimConfig:
    """Read ``configs/assembly.toml``-style files (``None``: the built-in paper defaults).

    Raises
    ------
    ConfigError
        Unreadable file, unknown key or bad value.
    """
    if path is None:
        return SimConfig()
    cfg = load_config(path, "assembly")
    allowed = {"receiver", "parachute", "weight", "assembly", "flow", "numerics"}
    bad = set(cfg) - allowed
    if bad:
        raise ConfigError(f"{path}: unknown table(s) {sorted(bad)}; known: {sorted(allowed)}")
    assembly = load_assembly(path)
    flow = replace(FlowSpec(), **_table(cfg, "flow", FlowSpec, path))
    num = replace(NumericsSpec(), **_table(cfg, "numerics", NumericsSpec, path))
    if flow.period_frame not in ("absolute", "intrinsic"):
        raise ConfigError(f"{path}: [flow] period_frame must be 'absolute' or 'intrinsic'")
    if flow.celerity not in ("linear", "sqrt"):
        raise ConfigError(f"{path}: [flow] celerity must be 'linear' or 'sqrt'")
    if flow.wave_theory not in ("cnoidal", "airy"):
        raise ConfigError(f"{path}: [flow] wave_theory must be 'cnoidal' or 'airy'")
    if not num.dt_s > 0 or num.average < 1 or num.spinup < 0 or not num.max_periods > 0:
        raise ConfigError(f"{path}: [numerics] needs dt_s > 0, average >= 1, spinup >= 0, max_periods > 0")
    if num.initial_velocity not in ("fluid", "rest"):
        raise ConfigError(f"{path}: [numerics] initial_velocity must be 'fluid' or 'rest'")
    return SimConfig(assembly, flow, num)


@dataclass(frozen=True)
class SweepSpec:
    """A Table-1 style sweep (``configs/table1.toml``)."""

    heights_m: tuple = (0.25, 0.5, 1.0, 2.0)
    periods_s: tuple = (5.0, 10.0)
    roller_c: tuple = (2.0, 4.0, 6.0)
    parachutes: tuple = (0, 1, 2, 3)
    currents_ms: tuple = tuple(np.round(np.linspace(-1.0, 1.0, 9), 10))
    breaking_ratio: float = 0.6
    release_phases: tuple = (0.5,)
    skip_deeper_than_water: bool = True
    assembly: str | None = None


def load_sweep(path: str | Path | None = None) -> tuple[SweepSpec, SimConfig]:
    """Read a sweep TOML (``[sweep]`` table); its ``assembly`` path is relative to the file."""
    if path is None:
        return SweepSpec(), SimConfig()
    path = Path(path)
    cfg = load_config(path, "sweep")
    if set(cfg) - {"sweep"}:
        raise ConfigError(f"{path}: unknown table(s) {sorted(set(cfg) - {'sweep'})}; expected [sweep]")
    t = _table(cfg, "sweep", SweepSpec, path)
    for k, v in list(t.items()):
        if isinstance(v, list):
            t[k] = tuple(v)
    spec = replace(SweepSpec(), **t)
    if not 0 < spec.breaking_ratio <= 1.5:
        raise ConfigError(f"{path}: [sweep] breaking_ratio must be in (0, 1.5]")
    sim = SimConfig()
    if spec.assembly:
        sim = load_sim_config(path.parent / spec.assembly)
    return spec, sim


def sweep_table(spec: SweepSpec, config: SimConfig | None = None) -> pd.DataFrame:
    """Parameter table of a sweep, one row per simulation, skipped assemblies removed.

    Examples
    --------
    >>> df = sweep_table(SweepSpec())
    >>> len(df), sorted(df.loc[df.height_m == 0.25, "n_parachutes"].unique().tolist())
    (594, [0])
    """
    config = config or SimConfig()
    rows = []
    for H in spec.heights_m:
        h = H / spec.breaking_ratio
        for T in spec.periods_s:
            for c in spec.roller_c:
                for n in spec.parachutes:
                    if spec.skip_deeper_than_water and assembly_depth(config.assembly, int(n)) > h:
                        continue
                    for U in spec.currents_ms:
                        for ph in spec.release_phases:
                            rows.append((float(H), float(T), h, float(c), int(n), float(U), float(ph)))
    df = pd.DataFrame(rows, columns=PARAM_COLUMNS)
    df.insert(0, "sim_id", np.arange(len(df), dtype=np.int64))
    return df


def _prepare(row, config: SimConfig, flows: dict):
    from driftproc.sim.flow import build_flow, evaluate

    fs, num = config.flow, config.numerics
    key = (row.height_m, row.period_s, row.depth_m, row.current_ms, row.roller_c)
    flow = flows.get(key)
    if flow is None:
        flow = build_flow(
            height_m=row.height_m, period_s=row.period_s, depth_m=row.depth_m, current_ms=row.current_ms,
            roller_c=row.roller_c, roller_area_divisor=fs.roller_area_divisor, roller_a=fs.roller_a,
            roller_b=fs.roller_b, undertow=fs.undertow, undertow_curvature=fs.undertow_curvature,
            period_frame=fs.period_frame, celerity=fs.celerity, table_points=fs.table_points,
            wave_theory=fs.wave_theory, g=config.assembly.g,
        )
        flows[key] = flow
    pa = pack_assembly(config.assembly, int(row.n_parachutes))
    x0 = float(row.release_phase) * (flow.wave.wavelength_m if flow.wave is not None else 1.0)
    eta0 = float(evaluate(flow, x0, 0.0, 0.0)["eta"])
    def fluid_velocity(x, z):
        d = evaluate(flow, x, z, 0.0)
        return float(d["u"]), float(d["w"])

    vel = fluid_velocity if num.initial_velocity == "fluid" else None
    y0 = initial_state(config.assembly, pa, x0_m=x0, surface_m=eta0, velocity=vel)
    n_per = max(1, round(row.period_s / num.dt_s))
    dt = row.period_s / n_per
    return flow, pa, y0, dt


def _pad_cp(cps: list[np.ndarray]) -> np.ndarray:
    n = max(c.shape[1] for c in cps)
    out = np.zeros((len(cps), cps[0].shape[0], n, cps[0].shape[2]))
    for i, c in enumerate(cps):
        out[i, :, : c.shape[1]] = c
    return out


def _batch_arrays(params: pd.DataFrame, config: SimConfig):
    flows: dict = {}
    prepared = [_prepare(r, config, flows) for r in params.itertuples(index=False)]
    a, num = config.assembly, config.numerics
    wp = np.stack([p[0].wp for p in prepared])
    tab = np.stack([p[0].tab for p in prepared])
    ep = np.stack([p[1].ep for p in prepared])
    cp = _pad_cp([p[1].cp for p in prepared])
    tl = np.stack([p[1].tl for p in prepared])
    y0 = np.stack([p[2] for p in prepared])
    ctl = np.tile([a.rho, a.g, a.tether_e_n, 0.0 if a.drag_form == "paper" else 1.0], (len(prepared), 1))
    ip = np.array(
        [[p[3], num.max_periods * r.period_s, num.spinup, num.average, 0.0]
         for p, r in zip(prepared, params.itertuples(index=False))]
    )
    return prepared, (wp, tab, ep, cp, tl, ctl, y0, ip)


def run_chunk(params: pd.DataFrame, config: SimConfig | None = None) -> pd.DataFrame:
    """Run every simulation of a parameter table (independent of any other chunk).

    Parameters
    ----------
    params : DataFrame
        Columns :data:`PARAM_COLUMNS` (plus any others, e.g. ``sim_id``,
        which are carried through).
    config : SimConfig, optional
        Assembly, flow and numerics (default: the paper's values).

    Returns
    -------
    DataFrame
        The input columns plus ``drift_ms`` (encounter-averaged receiver
        velocity), ``error_ms = drift_ms - current_ms`` (the Fig. 7 quantity,
        positive onshore), ``drift_window_ms``/``error_window_ms`` (fixed
        ``average * T`` window), diagnostics and wave properties.
    """
    from driftproc.sim.integrate import run_batch

    config = config or SimConfig()
    missing = [c for c in PARAM_COLUMNS if c not in params.columns]
    if missing:
        raise ValueError(f"parameter table lacks column(s) {missing}")
    params = params.reset_index(drop=True)
    if len(params) == 0:
        return params.assign(drift_ms=pd.Series(dtype=float), error_ms=pd.Series(dtype=float))
    prepared, arrays = _batch_arrays(params, config)
    summary, _, _ = run_batch(*arrays)
    return _results_frame(params, prepared, summary)


def _results_frame(params: pd.DataFrame, prepared, summary) -> pd.DataFrame:
    from driftproc.sim.integrate import SUMMARY_FIELDS

    out = params.copy()
    s = pd.DataFrame(summary, columns=SUMMARY_FIELDS)
    out["drift_ms"] = s["drift_ms"]
    out["error_ms"] = s["drift_ms"] - params["current_ms"]
    out["drift_window_ms"] = s["drift_window_ms"]
    out["error_window_ms"] = s["drift_window_ms"] - params["current_ms"]
    out["n_encounters"] = s["n_encounters"].astype(np.int64)
    out["captured"] = s["captured"] > 0
    out["blew_up"] = s["blew_up"] > 0
    out["max_tether_strain"] = s["max_strain"]
    out["t_start_s"] = s["t_start_s"]
    out["t_end_s"] = s["t_end_s"]
    out["n_steps"] = s["n_steps"].astype(np.int64)
    out["dt_s"] = [p[3] for p in prepared]
    out["wavelength_m"] = [p[0].wave.wavelength_m if p[0].wave else np.nan for p in prepared]
    out["celerity_ms"] = [p[0].wave.celerity_ms if p[0].wave else np.nan for p in prepared]
    out["m1"] = [getattr(p[0].wave, "m1", np.nan) if p[0].wave else np.nan for p in prepared]
    out["roller_area_m2"] = [p[0].roller.area_m2 if p[0].roller else 0.0 for p in prepared]
    out["undertow_bed_ms"] = [p[0].undertow_bed_ms for p in prepared]
    return out


def _split(params: pd.DataFrame, chunk_size: int) -> list[pd.DataFrame]:
    return [params.iloc[i : i + chunk_size] for i in range(0, len(params), chunk_size)]


def run_sweep(
    params: pd.DataFrame,
    config: SimConfig | None = None,
    *,
    chunk_size: int = 8,
    scheduler=None,
    workers: int | None = None,
    progress: Callable[[int], None] | None = None,
) -> pd.DataFrame:
    """Run a parameter table in independent chunks of :func:`run_chunk`.

    Parameters
    ----------
    params : DataFrame
        From :func:`sweep_table` (or any table with :data:`PARAM_COLUMNS`).
    config : SimConfig, optional
    chunk_size : int
        Simulations per chunk.
    scheduler : object, optional
        Something with ``map(func, iterable)`` returning results (or futures
        with ``.result()``, e.g. a ``dask.distributed.Client``) in order, or a
        callable ``scheduler(func, chunks) -> iterable``.  Default: a thread
        pool of ``workers`` threads (default: CPU count).
    workers : int, optional
        Threads of the default scheduler (1: run serially in this thread).
    progress : callable, optional
        Called with the number of simulations of each finished chunk.

    Returns
    -------
    DataFrame
        :func:`run_chunk` results of all chunks, in the order of ``params``.
    """
    if chunk_size < 1:
        raise ValueError(f"chunk_size must be >= 1, not {chunk_size!r}")
    config = config or SimConfig()
    chunks = _split(params, chunk_size)

    def job(chunk):
        return run_chunk(chunk, config)

    results: Iterable
    pool = None
    if scheduler is None:
        workers = workers or os.cpu_count() or 1
        if workers == 1:
            results = map(job, chunks)
        else:
            pool = ThreadPoolExecutor(max_workers=workers)
            results = pool.map(job, chunks)
    elif hasattr(scheduler, "map"):
        results = scheduler.map(job, chunks)
    elif callable(scheduler):
        results = scheduler(job, chunks)
    else:
        raise ValueError("scheduler must have a map() method or be callable")
    try:
        out = []
        for r in results:
            if not isinstance(r, pd.DataFrame) and hasattr(r, "result"):
                r = r.result()  # futures (e.g. dask.distributed Client.map)
            out.append(r)
            if progress is not None:
                progress(len(r))
    finally:
        if pool is not None:
            pool.shutdown()
    if not out:
        return run_chunk(params.iloc[:0], config)
    return pd.concat(out, ignore_index=True)


def simulate_one(
    *,
    height_m: float,
    period_s: float,
    roller_c: float,
    n_parachutes: int,
    current_ms: float,
    depth_m: float | None = None,
    breaking_ratio: float = 0.6,
    release_phase: float = 0.5,
    config: SimConfig | None = None,
    record: bool = True,
    return_model: bool = False,
):
    """One simulation with element trajectories.

    Parameters
    ----------
    height_m, period_s : float
        Wave height (m; 0 for still water) and period (s).
    roller_c : float
        Roller area parameter c (0: no roller).
    n_parachutes : int
        0-3.
    current_ms : float
        Depth- and wave-averaged current U, m/s, positive onshore.
    depth_m : float, optional
        Mean depth; default ``H / breaking_ratio`` (1 m when H = 0).
    release_phase : float
        Release position as a fraction of a wavelength ahead of the crest.
    config : SimConfig, optional
    record : bool
        Return trajectories.
    return_model : bool
        Also return the :class:`~driftproc.sim.flow.Flow` and the
        :class:`~driftproc.sim.bodies.PackedAssembly` (for plotting).

    Returns
    -------
    result : dict
        One :func:`run_chunk` row as a dict.
    trajectories : DataFrame or None
        Long table: ``time_s, element, slot, x_m, z_m, theta_rad, u_ms, w_ms``.
    """
    from driftproc.sim.integrate import run_batch

    config = config or SimConfig()
    if depth_m is None:
        depth_m = height_m / breaking_ratio if height_m > 0 else 1.0
    params = pd.DataFrame(
        [(float(height_m), float(period_s), float(depth_m), float(roller_c), int(n_parachutes),
          float(current_ms), float(release_phase))],
        columns=PARAM_COLUMNS,
    )
    if not record:
        return run_chunk(params, config).iloc[0].to_dict(), None
    prepared, arrays = _batch_arrays(params, config)
    dt = prepared[0][3]
    every = max(1, round(config.numerics.record_every_s / dt))
    wp, tab, ep, cp, tl, ctl, y0, ip = arrays
    ip[:, 4] = every
    n_rec = int(math.ceil(ip[0, 1] / dt / every)) + 2
    summary, rec, rec_t = run_batch(wp, tab, ep, cp, tl, ctl, y0, ip, n_record=n_rec)
    res = _results_frame(params, prepared, summary).iloc[0].to_dict()
    pa = prepared[0][1]
    ok = np.isfinite(rec_t[0])
    t = rec_t[0][ok]
    frames = []
    for slot in range(pa.n_elements):
        st = rec[0][ok, slot]
        frames.append(pd.DataFrame({
            "time_s": t, "element": pa.names[slot], "slot": np.int8(slot),
            "x_m": st[:, 0], "z_m": st[:, 1], "theta_rad": st[:, 2], "u_ms": st[:, 3], "w_ms": st[:, 4],
        }))
    traj = pd.concat(frames, ignore_index=True).sort_values(["time_s", "slot"], kind="stable")
    traj["element"] = traj["element"].astype("category")
    traj = traj.reset_index(drop=True)
    if return_model:
        return res, traj, prepared[0][0], pa
    return res, traj
