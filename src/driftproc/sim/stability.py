"""Which simulations are unstable or flagged, and why.

The paper (section 3.3): "the solutions become unstable in one of the cases"
at the largest waves.  Our runs are classified from their summary
(:func:`~driftproc.sim.sweep.run_chunk` columns) as

``blew_up``
    The state became non-finite, or a tether stretched by more than
    :data:`MAX_STRAIN` (an inextensible line cannot): the integration is
    unstable, a result is not reported.
``stiff``
    The time step is within :data:`STIFF_MARGIN` of the RK4 stability limit
    of the stiffest tether mode at the largest strain the run reached.  The
    result is finite but the step is close to blowing up.
``captured``
    The roller carried the receiver: it completed fewer than ``spinup +
    average`` wave encounters by the time cap, so it was averaged from the
    start of the averaging to the cap (surfing, paper error source 1).
``ok``
    None of these.

Why the tether sets the limit (docs/simulator.md "Stability"): a cubic tether
``T = E ((s - L)/L)**3`` has the local stiffness ``k = 3 E eps**2 / L``,
zero at rest length and growing with the strain ``eps``.  Two elements of end
masses ``m_a, m_b`` joined by it oscillate at ``omega**2 = k (1/m_a + 1/m_b)``,
where a rigid body's end mass includes its rotation, ``1/m_end = 1/m + r**2/I``
(``r`` the distance of the attachment point from the centre of gravity).
Classical RK4 is stable for ``omega dt <= 2.83`` (the imaginary-axis limit).
Large waves strain the tethers most, so they are the first to go unstable.

Examples
--------
>>> from driftproc.sim.sweep import SimConfig
>>> round(tether_dt_limit_s(SimConfig(), 2, strain=0.26), 4)    # H = 2 m, two parachutes
0.0032
"""

from __future__ import annotations

import math

import numpy as np
import pandas as pd

from driftproc.sim.bodies import E_INERTIA, E_MASS, E_SBOT, E_STOP, pack_assembly
from driftproc.sim.sweep import SimConfig

__all__ = ["RK4_IMAG_LIMIT", "MAX_STRAIN", "STIFF_MARGIN", "tether_dt_limit_s", "classify_runs",
           "stability_line"]

#: RK4 stability limit on the imaginary axis, |lambda dt|
RK4_IMAG_LIMIT = 2.83
#: tether strain beyond which a run counts as blown up (the real lines are inextensible)
MAX_STRAIN = 0.5
#: a run is "stiff" when dt exceeds 1 / STIFF_MARGIN of its RK4 limit
STIFF_MARGIN = 1.25


def tether_dt_limit_s(config: SimConfig, n_parachutes: int, *, strain: float) -> float:
    """RK4 time-step limit of the stiffest tether mode at a tether strain, s.

    Parameters
    ----------
    config : SimConfig
    n_parachutes : int
        0-3 (0 without a weight: no tether, infinite limit).
    strain : float
        Tether strain ``(s - L) / L`` (the largest a run reached).

    Returns
    -------
    float
        ``2.83 / max_i omega_i`` over the assembly's tethers, s (inf when slack).
    """
    a = config.assembly
    pa = pack_assembly(a, int(n_parachutes))
    if pa.n_elements < 2 or not strain > 0:
        return math.inf
    k = 3.0 * a.tether_e_n * strain * strain / a.tether_m
    ep = pa.ep

    def inv_end_mass(e, lever):
        return 1.0 / ep[e, E_MASS] + lever * lever / ep[e, E_INERTIA]

    omega2 = max(k * (inv_end_mass(i, ep[i, E_SBOT]) + inv_end_mass(i + 1, ep[i + 1, E_STOP]))
                 for i in range(pa.n_elements - 1))
    return RK4_IMAG_LIMIT / math.sqrt(omega2)


def classify_runs(results: pd.DataFrame, config: SimConfig | None = None) -> pd.DataFrame:
    """Status and reason of every run (see the module docstring).

    Parameters
    ----------
    results : DataFrame
        :func:`~driftproc.sim.sweep.run_chunk` output.
    config : SimConfig, optional

    Returns
    -------
    DataFrame
        ``status`` ("ok", "captured", "stiff", "blew_up"), ``reason`` (one
        phrase) and ``dt_limit_s`` (the tether-mode RK4 limit at the run's
        largest strain), indexed like ``results``.
    """
    config = config or SimConfig()
    cache: dict = {}
    lim = np.empty(len(results))
    for i, (n, eps) in enumerate(zip(results.n_parachutes.to_numpy(), results.max_tether_strain.to_numpy())):
        key = (int(n), float(eps))
        if key not in cache:
            cache[key] = tether_dt_limit_s(config, int(n), strain=float(eps)) if np.isfinite(eps) else np.nan
        lim[i] = cache[key]
    status, reason = [], []
    for r, dl in zip(results.itertuples(index=False), lim):
        if r.blew_up or not np.isfinite(r.drift_ms):
            status.append("blew_up")
            reason.append(f"non-finite state (tether strain {r.max_tether_strain:.3g}, dt {r.dt_s * 1e3:.3g} ms)")
        elif r.max_tether_strain > MAX_STRAIN:
            status.append("blew_up")
            reason.append(f"tether strain {r.max_tether_strain:.3g} > {MAX_STRAIN}")
        elif np.isfinite(dl) and r.dt_s * STIFF_MARGIN > dl:
            status.append("stiff")
            reason.append(f"dt {r.dt_s * 1e3:.2g} ms near the RK4 tether limit {dl * 1e3:.2g} ms "
                          f"(strain {r.max_tether_strain:.2f})")
        elif r.captured:
            status.append("captured")
            reason.append(f"captured by the roller: {int(r.n_encounters)} wave encounters by the cap")
        else:
            status.append("ok")
            reason.append("")
    return pd.DataFrame({"status": status, "reason": reason, "dt_limit_s": lim}, index=results.index)


def _cases(df: pd.DataFrame) -> str:
    parts = []
    for (H, n), g in df.groupby(["height_m", "n_parachutes"]):
        parts.append(f"H={H:g} m/{int(n)}p x{len(g)}")
    return ", ".join(parts[:4]) + (" ..." if len(parts) > 4 else "")


def stability_line(results: pd.DataFrame, config: SimConfig | None = None) -> str:
    """One line: how many runs blew up, are stiff or captured, which and why.

    Examples
    --------
    >>> import pandas as pd
    >>> df = pd.DataFrame({"height_m": [1.0], "n_parachutes": [2], "max_tether_strain": [0.1],
    ...                    "blew_up": [False], "drift_ms": [0.1], "captured": [False], "dt_s": [0.002],
    ...                    "n_encounters": [5]})
    >>> stability_line(df).split(";")[0]
    'stability: 0 blew up'
    """
    c = classify_runs(results, config)
    df = results.assign(status=c.status, dt_limit_s=c.dt_limit_s)
    bits = []
    bad = df[df.status == "blew_up"]
    bits.append(f"{len(bad)} blew up" + (f" ({_cases(bad)}: unstable RK4 tether mode, try a smaller dt)"
                                         if len(bad) else ""))
    st = df[df.status == "stiff"]
    bits.append(f"{len(st)} near the RK4 limit" + (f" ({_cases(st)})" if len(st) else ""))
    cap = df[results.captured.astype(bool).to_numpy() & (df.status != "blew_up").to_numpy()]
    bits.append(f"{len(cap)} captured by the roller" + (f" ({_cases(cap)}; averaged to the time cap)"
                                                        if len(cap) else ""))
    lim = df.dt_limit_s[np.isfinite(df.dt_limit_s) & (df.status != "blew_up")]
    if len(lim):
        i = lim.idxmin()
        bits.append(f"smallest margin dt limit/dt {lim[i] / df.dt_s[i]:.2f} "
                    f"(H={df.height_m[i]:g} m, {int(df.n_parachutes[i])} parachute"
                    f"{'' if int(df.n_parachutes[i]) == 1 else 's'}, "
                    f"strain {df.max_tether_strain[i]:.2f})")
    return "stability: " + "; ".join(bits)
