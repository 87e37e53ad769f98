"""The drifter bias a day's waves imply: error against current and its regression.

For one set of conditions (wave height and period, depth, roller, assembly)
the simulator is run over a range of depth- and wave-averaged currents U
(one :func:`~driftproc.sim.sweep.run_sweep` table, so it costs what that many
runs cost and nothing more).  The drifter velocity ``D = U + E(U)`` is then
fitted by ordinary least squares::

    D = M U + I

the regression the paper reports for its field validation (section 5, Table
2), so that ``M`` and ``I`` can be put beside the measured ones.  ``M = 1 +
dE/dU`` and ``I`` is the error at U = 0 of the fitted line.

Examples
--------
>>> b = bias_from_conditions(height_m=0.0, period_s=10.0, roller_c=0.0, n_parachutes=0,
...                          currents_m_s=[-0.5, 0.0, 0.5], depth_m=1.0)
>>> round(b.M, 6), round(b.I, 6)      # still water: the drifter moves with U
(1.0, 0.0)
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import pandas as pd

from driftproc.sim.sweep import PARAM_COLUMNS, SimConfig, run_sweep

__all__ = ["BiasResult", "bias_from_conditions", "line_fit", "parse_currents"]


def line_fit(x, y, *, confidence: float = 0.95) -> dict:
    """Ordinary least squares ``y = M x + I`` with t intervals.

    Parameters
    ----------
    x, y : array_like
        Current and drifter velocity, m/s.
    confidence : float
        Two-sided confidence of the intervals.

    Returns
    -------
    dict
        ``M, I, M_ci, I_ci`` (``[low, high]``; NaN with fewer than 3 points),
        ``r2`` and ``rms_residual_ms``.

    Examples
    --------
    >>> f = line_fit([0, 1, 2, 3], [1.0, 3.0, 5.0, 7.0])
    >>> f["M"], f["I"], f["rms_residual_ms"]
    (2.0, 1.0, 0.0)
    """
    x = np.asarray(x, float)
    y = np.asarray(y, float)
    n = len(x)
    if n < 2 or np.ptp(x) == 0:
        raise ValueError("a line needs at least two different currents")
    xm, ym = x.mean(), y.mean()
    sxx = float(((x - xm) ** 2).sum())
    M = float(((x - xm) * (y - ym)).sum() / sxx)
    inter = float(ym - M * xm)
    res = y - (M * x + inter)
    sse = float((res**2).sum())
    syy = float(((y - ym) ** 2).sum())
    r2 = 1.0 - sse / syy if syy > 0 else 1.0
    if n > 2:
        from scipy.stats import t as student_t

        s = math.sqrt(sse / (n - 2))
        q = float(student_t.ppf(0.5 + confidence / 2, n - 2))
        se_m = s / math.sqrt(sxx)
        se_i = s * math.sqrt(1.0 / n + xm * xm / sxx)
        m_ci = [M - q * se_m, M + q * se_m]
        i_ci = [inter - q * se_i, inter + q * se_i]
    else:
        m_ci = i_ci = [math.nan, math.nan]
    rms = math.sqrt(sse / n)
    clean = (lambda v: 0.0 if abs(v) < 1e-14 else v)  # noqa: E731 - exact fits print as 0, not 1e-17
    return {"M": clean(M - 1.0) + 1.0, "I": clean(inter), "M_ci": m_ci, "I_ci": i_ci, "r2": r2,
            "rms_residual_ms": clean(rms)}


@dataclass
class BiasResult:
    """Predicted drifter error against current and the implied regression.

    Attributes
    ----------
    M, I : float
        Gradient (dimensionless) and intercept (m/s) of ``drifter = M U + I``.
    M_ci, I_ci : list of float
        95 % t intervals of the fit (they measure how far E(U) is from a
        straight line, not a sampling error: the simulations are deterministic).
    r2, rms_residual_ms : float
        Fit quality.
    table : DataFrame
        One row per current (release phases averaged): ``current_ms,
        drifter_velocity_ms, error_ms, captured, blew_up``.
    conditions : dict
        The inputs.
    runs : DataFrame
        Every simulation (one row per current and release phase).
    """

    M: float
    I: float  # noqa: E741 - the paper's symbol
    M_ci: list
    I_ci: list
    r2: float
    rms_residual_ms: float
    table: pd.DataFrame
    conditions: dict
    runs: pd.DataFrame = field(repr=False)

    @property
    def n_failed(self) -> int:
        """Currents whose simulation blew up (left out of the fit)."""
        return int(self.table.blew_up.sum())

    @property
    def n_captured(self) -> int:
        """Currents at which the roller captured the receiver (averaged to the time cap)."""
        return int(self.table.captured.sum())

    def to_dict(self) -> dict:
        """Plain dict for ``--json`` and validation.json."""
        per = [
            {"current_ms": float(r.current_ms), "error_ms": float(r.error_ms),
             "drifter_velocity_ms": float(r.drifter_velocity_ms), "captured": bool(r.captured),
             "blew_up": bool(r.blew_up)}
            for r in self.table.itertuples()
        ]
        return {"M": self.M, "I": self.I, "M_ci95": self.M_ci, "I_ci95": self.I_ci, "r2": self.r2,
                "rms_residual_ms": self.rms_residual_ms, **self.conditions,
                "n_currents": len(per), "n_blew_up": self.n_failed, "n_captured": self.n_captured,
                "per_current": per}


def parse_currents(text: str) -> list[float]:
    """Currents from ``"a,b,c"`` or a range ``"start:stop:step"`` (stop included), m/s.

    Raises
    ------
    ValueError
        Not numbers, a non-positive step, a non-finite value, or fewer than two currents.

    Examples
    --------
    >>> parse_currents("-1:1:0.5")
    [-1.0, -0.5, 0.0, 0.5, 1.0]
    >>> parse_currents("0.2, -0.3")
    [-0.3, 0.2]
    """
    bad = f"currents must be 'a,b,c' or 'start:stop:step' in m/s, got {text!r}"
    text = text.strip()
    parts: list[float] = []
    vals: list[float] = []
    try:
        if ":" in text:
            parts = [float(p) for p in text.split(":")]
        else:
            vals = [float(p) for p in text.split(",") if p.strip()]
    except ValueError:
        raise ValueError(bad) from None
    if parts:
        if len(parts) != 3 or not all(math.isfinite(p) for p in parts):
            raise ValueError(bad)
        a, b, step = parts
        if not step > 0 or b < a:
            raise ValueError(f"a range start:stop:step needs stop >= start and step > 0, got {text!r}")
        n = int(math.floor((b - a) / step + 1e-9)) + 1
        if n > 1000:
            raise ValueError(f"{n} currents is too many (at most 1000), got {text!r}")
        vals = [round(a + i * step, 12) for i in range(n)]
    if any(not math.isfinite(v) for v in vals):
        raise ValueError(f"currents must be finite, got {text!r}")
    vals = sorted(set(vals))
    if len(vals) < 2:
        raise ValueError(f"need at least two different currents for a regression, got {text!r}")
    return vals


def bias_from_conditions(
    *,
    height_m: float,
    period_s: float,
    roller_c: float,
    n_parachutes: int,
    currents_m_s,
    depth_m: float | None = None,
    breaking_ratio: float = 0.6,
    release_phases=(0.5,),
    config: SimConfig | None = None,
    workers: int | None = None,
    chunk_size: int = 4,
    confidence: float = 0.95,
) -> BiasResult:
    """Simulate one set of conditions over a range of currents and fit ``D = M U + I``.

    Parameters
    ----------
    height_m, period_s : float
        Wave height (m; 0 for still water) and period (s, absolute as in
        :class:`~driftproc.sim.sweep.FlowSpec`).
    roller_c : float
        Roller area parameter c (0: no roller).
    n_parachutes : int
        0-3.
    currents_m_s : sequence of float
        Depth- and wave-averaged currents U, m/s, positive onshore (>= 2 distinct).
    depth_m : float, optional
        Mean depth, m (default ``H / breaking_ratio``; 1 m without waves).
    breaking_ratio : float
        H/h used when ``depth_m`` is not given.
    release_phases : sequence of float
        Release positions (fractions of L ahead of the crest), averaged.
    config : SimConfig, optional
    workers, chunk_size
        As :func:`~driftproc.sim.sweep.run_sweep`.
    confidence : float

    Returns
    -------
    BiasResult

    Raises
    ------
    ValueError
        Fewer than two distinct currents, bad parameters, or fewer than two
        currents whose simulation stayed finite.
    """
    currents = sorted({float(u) for u in currents_m_s})
    if len(currents) < 2:
        raise ValueError("need at least two different currents for a regression")
    if not 0 <= int(n_parachutes) <= 3 or int(n_parachutes) != n_parachutes:
        raise ValueError(f"number of parachutes must be 0-3, not {n_parachutes!r}")
    if depth_m is None:
        if not breaking_ratio > 0:
            raise ValueError(f"breaking ratio must be > 0, not {breaking_ratio!r}")
        depth_m = height_m / breaking_ratio if height_m > 0 else 1.0
    phases = [float(p) for p in release_phases]
    rows = [(float(height_m), float(period_s), float(depth_m), float(roller_c), int(n_parachutes), u, p)
            for u in currents for p in phases]
    params = pd.DataFrame(rows, columns=PARAM_COLUMNS)
    params.insert(0, "sim_id", np.arange(len(params), dtype=np.int64))
    runs = run_sweep(params, config, chunk_size=chunk_size, workers=workers)
    g = runs.groupby("current_ms", as_index=False)
    table = g.agg(drifter_velocity_ms=("drift_ms", "mean"), error_ms=("error_ms", "mean"),
                  captured=("captured", "any"), blew_up=("blew_up", "any"))
    ok = np.isfinite(table.drifter_velocity_ms.to_numpy()) & ~table.blew_up.to_numpy()
    if ok.sum() < 2:
        raise ValueError(f"only {int(ok.sum())} of {len(table)} currents gave a finite drift velocity "
                         "(the integration blew up); try a smaller dt")
    fit = line_fit(table.current_ms[ok], table.drifter_velocity_ms[ok], confidence=confidence)
    from driftproc.sim.bodies import assembly_depth

    reach = assembly_depth((config or SimConfig()).assembly, int(n_parachutes))
    warnings = []
    if reach > depth_m:
        warnings.append(f"the assembly reaches {reach:.2f} m below the surface, deeper than the water "
                        f"({depth_m:.2f} m): the bed is not modelled (Table 1 skips such cases)")
    conditions = {"height_m": float(height_m), "period_s": float(period_s), "depth_m": float(depth_m),
                  "roller_c": float(roller_c), "n_parachutes": int(n_parachutes),
                  "release_phases": phases, "assembly_depth_m": reach, "warnings": warnings}
    return BiasResult(fit["M"], fit["I"], fit["M_ci"], fit["I_ci"], fit["r2"], fit["rms_residual_ms"],
                      table, conditions, runs)
