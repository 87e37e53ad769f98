"""Which open modelling choice decides which Fig. 7 finding: the sensitivity study.

Johnson & Pattiaratchi (2004, section 3.3) state seven findings about their
Fig. 7.  The model leaves several choices open (the extracted paper text is
unreadable or silent on them).  This module

* names every plausible *variant* of those choices (:data:`VARIANTS`), each a
  set of overrides of :class:`~driftproc.sim.sweep.SimConfig`;
* writes the seven findings as testable statements on a sweep's results
  (:func:`score_findings`: sign, ordering, gradient with U, each with a
  threshold and the measured value);
* runs a (reduced) Table 1 sweep under each variant and scores it
  (:func:`run_study`).

Override keys are dotted: ``flow.<FlowSpec field>``, ``numerics.<field>``,
``assembly.<AssemblySpec scalar field>`` and two that act on the elements:
``elements.n_points`` (receiver and parachutes; the weight keeps its 2) and
``elements.drag_scale`` (every element's drag coefficients multiplied).

Examples
--------
>>> v = VARIANTS["undertow=no-slip"]
>>> apply_overrides(SimConfig(), v.overrides).flow.undertow_curvature
-6.0
>>> [f.key for f in FINDINGS][:3]
['F1', 'F2', 'F3']
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, fields, replace

import numpy as np
import pandas as pd

from driftproc.sim.bodies import assembly_depth
from driftproc.sim.sweep import SimConfig, SweepSpec, run_sweep, sweep_table

__all__ = [
    "Variant",
    "VARIANTS",
    "COMBINATIONS",
    "DEFAULT",
    "Finding",
    "FINDINGS",
    "STUDY_SWEEP",
    "apply_overrides",
    "rule_of_thumb_parachutes",
    "score_findings",
    "run_study",
]


@dataclass(frozen=True)
class Variant:
    """One variant of the open modelling choices.

    Attributes
    ----------
    name : str
        Short label, ``choice=value``.
    choice : str
        The open choice it varies (``"default"`` for the default).
    overrides : dict
        Dotted keys (see the module docstring) to values.
    note : str
        What the variant means physically.
    """

    name: str
    choice: str
    overrides: dict
    note: str


def _v(name, choice, overrides, note):
    return name, Variant(name, choice, dict(overrides), note)


#: the default: configs/assembly.toml as shipped
DEFAULT = Variant("default", "default", {}, "configs/assembly.toml: F_t = 4, drag totals 10x the printed "
                  "per-point values, parabolic zero-bed-shear undertow, absolute T, linear C, 0.10 m tethers, n = 10")

#: one-at-a-time variants of each open choice
VARIANTS: dict[str, Variant] = dict([
    _v("divisor=1", "roller-area divisor", {"flow.roller_area_divisor": 1.0},
       "c is the roller area in H^2 (2-6 H^2)"),
    _v("divisor=2", "roller-area divisor", {"flow.roller_area_divisor": 2.0},
       "roller area c H^2 / 2 (1-3 H^2)"),
    _v("divisor=8", "roller-area divisor", {"flow.roller_area_divisor": 8.0},
       "roller area c H^2 / 8 (0.25-0.75 H^2), Okayasu-size rollers"),
    _v("drag=per-element", "drag per point or element", {"elements.drag_scale": 0.1},
       "the printed Cd (0.001, 0.002 m^2) are element totals: 1/10 of the default drag"),
    _v("drag=per-point-n20", "drag per point or element", {"elements.drag_scale": 2.0},
       "the printed Cd are per control point of an n = 20 element: twice the default drag"),
    _v("undertow=linear", "undertow profile", {"flow.undertow_curvature": 0.0},
       "V linear in depth, strongest at the bed (s2 = 0)"),
    _v("undertow=no-slip", "undertow profile", {"flow.undertow_curvature": -6.0},
       "V = 0 at the bed and at trough, strongest at mid-depth (s2 = -6)"),
    _v("undertow=off", "undertow profile", {"flow.undertow": False},
       "no undertow: the mass balance of eq. 4 is broken (a bound, not a candidate)"),
    _v("period=intrinsic", "period frame", {"flow.period_frame": "intrinsic"},
       "T relative to the current: Galilean invariant, no Doppler-lengthened wave"),
    _v("celerity=sqrt", "celerity form", {"flow.celerity": "sqrt"},
       "C^2 = g h (1 + 2 eps C1) (waves2Foam, Wiegel)"),
    _v("tether=0.05", "tether length", {"assembly.tether_m": 0.05}, "0.05 m tethers (shorter assemblies)"),
    _v("tether=0.25", "tether length", {"assembly.tether_m": 0.25}, "0.25 m tethers (longer assemblies)"),
    _v("points=5", "control points", {"elements.n_points": 5}, "5 control points per element (totals kept)"),
    _v("points=20", "control points", {"elements.n_points": 20}, "20 control points per element (totals kept)"),
])

#: combinations, chosen after the one-at-a-time study: the choices that moved a finding there
#: (drag, roller size: F3, F6) together, and the strongest undertow at drogue depth (mid-depth
#: profile with a large roller or strong drag), the physical candidate for F4 and F5
COMBINATIONS: dict[str, Variant] = dict([
    _v("divisor=1+undertow=no-slip", "combination",
       {"flow.roller_area_divisor": 1.0, "flow.undertow_curvature": -6.0},
       "the largest roller (most flux to return) with the undertow strongest at mid-depth, where the drogues are"),
    _v("undertow=no-slip+drag=per-point-n20", "combination",
       {"flow.undertow_curvature": -6.0, "elements.drag_scale": 2.0},
       "the mid-depth undertow with drogues coupled twice as strongly to the water"),
    _v("divisor=8+drag=per-element", "combination",
       {"flow.roller_area_divisor": 8.0, "elements.drag_scale": 0.1},
       "small rollers and the printed coefficients as element totals (F3 and F6 moved one at a time)"),
    _v("drag=per-element+undertow=no-slip", "combination",
       {"elements.drag_scale": 0.1, "flow.undertow_curvature": -6.0},
       "weak drag with the mid-depth undertow"),
])

#: the reduced Table 1 sweep of the study: every H, T and assembly, the extreme rollers and three
#: currents (132 of the 594 simulations, about a quarter of the CPU time)
STUDY_SWEEP = SweepSpec(roller_c=(2.0, 6.0), currents_ms=(-1.0, 0.0, 1.0))


def apply_overrides(config: SimConfig, overrides: dict) -> SimConfig:
    """A copy of ``config`` with dotted overrides applied.

    Parameters
    ----------
    config : SimConfig
    overrides : dict
        ``{"flow.undertow_curvature": -6.0, "elements.drag_scale": 2.0, ...}``.

    Returns
    -------
    SimConfig

    Raises
    ------
    ValueError
        Unknown key or a value of the wrong kind.
    """
    flow, num, asm = config.flow, config.numerics, config.assembly
    for key, value in overrides.items():
        part, _, name = key.partition(".")
        if part == "flow" and name in {f.name for f in fields(flow)}:
            flow = replace(flow, **{name: value})
        elif part == "numerics" and name in {f.name for f in fields(num)}:
            num = replace(num, **{name: value})
        elif part == "assembly" and name in {"tether_m", "tether_e_n", "drag_form", "weight_with_no_parachutes"}:
            asm = replace(asm, **{name: value})
        elif key == "elements.n_points":
            n = int(value)
            if n < 1 or n != value:
                raise ValueError(f"elements.n_points must be an integer >= 1, not {value!r}")
            asm = replace(asm, receiver=replace(asm.receiver, n_points=n), parachute=replace(asm.parachute, n_points=n))
        elif key == "elements.drag_scale":
            s = float(value)
            if not s > 0:
                raise ValueError(f"elements.drag_scale must be > 0, not {value!r}")

            def scaled(el, s=s):
                return replace(el, drag_perp_m2=el.drag_perp_m2 * s, drag_par_open_m2=el.drag_par_open_m2 * s,
                               drag_par_closed_m2=el.drag_par_closed_m2 * s)

            asm = replace(asm, receiver=scaled(asm.receiver), parachute=scaled(asm.parachute),
                          weight=scaled(asm.weight))
        else:
            raise ValueError(f"unknown override {key!r}")
    return SimConfig(asm, flow, num)


def rule_of_thumb_parachutes(config: SimConfig, height_m: float, available=(1, 2, 3)) -> int | None:
    """The paper's rule of thumb: the assembly whose length is closest to H.

    "use an assembly length similar to the wave height, so one parachute for
    0.75 m or less and two for 1.0 m" (section 3.3).  Only parachute counts
    in ``available`` (those simulated for this H) are considered.

    Returns
    -------
    int or None
        Number of parachutes (>= 1), None if none is available.
    """
    avail = [int(n) for n in available if n >= 1]
    if not avail:
        return None
    return min(avail, key=lambda n: (abs(assembly_depth(config.assembly, n) - height_m), n))


# --------------------------------------------------------------------------- findings
@dataclass(frozen=True)
class Finding:
    """A Fig. 7 finding of the paper as a testable statement.

    Attributes
    ----------
    key : str
        ``F1`` ... ``F7``.
    title : str
    quote : str
        The paper's words (section 3.3).
    statement : str
        The test, with its threshold.
    test : callable
        ``test(results, config) -> (passed, value, detail)``.
    """

    key: str
    title: str
    quote: str
    statement: str
    test: Callable


def _ok(df):
    return df[np.isfinite(df.error_ms) & ~df.blew_up.astype(bool)]


def _mean_over(df, by):
    return df.groupby(by, as_index=False)["error_ms"].mean()


def _slope(g):
    u, e = g.current_ms.to_numpy(float), g.error_ms.to_numpy(float)
    if len(u) < 2 or np.ptp(u) == 0:
        return np.nan
    return float(np.polyfit(u, e, 1)[0])


def _f1(df, cfg):
    alone = _mean_over(df[df.n_parachutes == 0], "height_m").sort_values("height_m")
    one = _mean_over(df[df.n_parachutes == 1], "height_m").sort_values("height_m")
    a, o = alone.error_ms.to_numpy(), one.error_ms.to_numpy()
    ok = len(a) >= 2 and bool(np.all(a > 0) and np.all(np.diff(a) > 0)) and (len(o) < 2 or bool(np.all(np.diff(o) > 0)))
    detail = ("receiver alone " + ", ".join(f"{e:+.2f}" for e in a) + "; one parachute "
              + ", ".join(f"{e:+.2f}" for e in o) + " m/s (by H)")
    return ok, float(a[-1] - a[0]) if len(a) else np.nan, detail


def _f2(df, cfg):
    m = _mean_over(df[df.n_parachutes >= 1], ["height_m", "period_s", "roller_c", "n_parachutes"])
    cells = 0
    good = 0
    for _, g in m.groupby(["height_m", "period_s", "roller_c"]):
        if len(g) < 2:
            continue
        cells += 1
        e = g.sort_values("n_parachutes").error_ms.to_numpy()
        good += bool(np.all(np.diff(e) <= 0.01))
    frac = good / cells if cells else np.nan
    return bool(cells and frac >= 0.75), frac, f"{good} of {cells} (H, T, c) cells ordered 1 >= 2 >= 3 parachutes"


def _f3(df, cfg):
    d = df[(df.n_parachutes >= 1) & (df.height_m <= 1.0)]
    d = d[(d.period_s >= 10) | (d.current_ms >= 0)]
    m = _mean_over(d, ["height_m", "period_s", "roller_c", "n_parachutes", "current_ms"])
    slopes = np.array([_slope(g) for _, g in m.groupby(["height_m", "period_s", "roller_c", "n_parachutes"])])
    slopes = slopes[np.isfinite(slopes)]
    frac = float(np.mean(slopes < 0)) if len(slopes) else np.nan
    return (bool(len(slopes) and frac >= 0.75), frac,
            f"{int(np.sum(slopes < 0))} of {len(slopes)} slopes dE/dU < 0 (median {np.median(slopes):+.3f})"
            if len(slopes) else "no cells")


def _f4(df, cfg):
    d = df[(df.n_parachutes >= 1) & (df.height_m <= 1.0)]
    off = d[(d.period_s < 10) & (d.current_ms <= -0.5)]  # U = -1 in the study sweep, -1 to -0.5 in Table 1
    if off.empty:
        return False, np.nan, "no cells"
    mean_off = float(off.error_ms.mean())
    cs = sorted(off.roller_c.unique())
    by_c = off.groupby("roller_c").error_ms.mean()
    if len(cs) < 2:
        return False, mean_off, "needs two roller sizes"
    short_effect = float(by_c[cs[0]] - by_c[cs[-1]])   # > 0: larger rollers push offshore
    long = _mean_over(d[d.period_s >= 10], ["height_m", "roller_c", "n_parachutes"])
    long_c = long.pivot_table(index=["height_m", "n_parachutes"], columns="roller_c", values="error_ms")
    long_effect = float((long_c[cs[-1]] - long_c[cs[0]]).abs().mean()) if len(long_c) else 0.0
    ok = mean_off < 0 and short_effect > 0.02 and long_effect < short_effect
    detail = (f"T=5 s, U<=-0.5: mean {mean_off:+.3f} m/s; by c " + ", ".join(f"{by_c[c]:+.3f}" for c in cs)
              + f"; |effect of c| at T=10 s {long_effect:.3f} m/s")
    return bool(ok), mean_off, detail


def _f5(df, cfg):
    d = df[(df.height_m <= 1.0) & (df.n_parachutes >= 1)]
    rows = []
    for H, g in d.groupby("height_m"):
        n = rule_of_thumb_parachutes(cfg, H, sorted(g.n_parachutes.unique()))
        if n is not None:
            rows.append(g[g.n_parachutes == n])
    if not rows:
        return False, np.nan, "no cells"
    r = pd.concat(rows)
    exc = (r.period_s < 10) & (r.current_ms < 0)
    worst = float(r.loc[~exc, "error_ms"].abs().max())
    strong = r[(r.period_s < 10) & (r.current_ms <= -1.0 + 1e-9)]
    most_off = float(strong.error_ms.min()) if len(strong) else np.nan
    ok = worst <= 0.10 and most_off <= -0.10
    return ok, worst, (f"rule-of-thumb assemblies: max |E| {worst:.3f} m/s outside T=5 s offshore; "
                       f"most offshore E at T=5 s, U=-1: {most_off:+.3f} m/s")


def _f6(df, cfg):
    m = _mean_over(df[(df.n_parachutes >= 1) & (df.height_m <= 1.0)],
                   ["height_m", "period_s", "roller_c", "n_parachutes"])
    spreads = [float(np.ptp(g.error_ms)) for _, g in m.groupby(["height_m", "period_s", "roller_c"]) if len(g) > 1]
    if not spreads:
        return False, np.nan, "no cell with two or more parachute counts"
    worst = max(spreads)
    return worst <= 0.10, worst, f"largest spread over 1-3 parachutes {worst:.3f} m/s ({len(spreads)} cells)"


def _f7(df, cfg):
    d = df[(df.height_m >= 2.0) & (df.n_parachutes >= 1)]
    if d.empty:
        return False, np.nan, "no cells"
    n = rule_of_thumb_parachutes(cfg, 2.0, sorted(d.n_parachutes.unique()))
    cs = sorted(d.roller_c.unique())
    small = d[(d.roller_c == cs[0]) & (d.n_parachutes == n)].error_ms.abs().mean()
    large = d[d.roller_c == cs[-1]].error_ms.abs().mean()
    small_all = d[d.roller_c == cs[0]].error_ms.abs().mean()
    ok = small <= 0.20 and large >= 2 * small_all and len(cs) > 1
    return bool(ok), float(small), (f"H=2 m: mean |E| {small:.3f} m/s (c={cs[0]:g}, {n} parachutes); "
                                    f"all assemblies c={cs[0]:g} {small_all:.3f}, c={cs[-1]:g} {large:.3f} m/s")


#: the seven findings of section 3.3 as tests
FINDINGS: list[Finding] = [
    Finding("F1", "surfing grows with wave height",
            "The wave roller drags the drifter shoreward faster than the orbital velocities ... This tends to be "
            "larger with larger waves.",
            "mean error of the receiver alone > 0 at every H and increasing with H; mean error of one parachute "
            "increasing with H", _f1),
    Finding("F2", "more parachutes, more offshore",
            "the parachutes tend to 'over sample' the undertow ... The effect tends to increase with a larger "
            "number of parachutes.",
            "in >= 75 % of (H, T, c) cells the mean error falls (0.01 m/s tolerance) from 1 to 2 to 3 parachutes",
            _f2),
    Finding("F3", "negative gradient with U",
            "In the long period waves (Tp = 10 s) and in the short period waves with onshore current, the "
            "negative gradient of the error indicate that horizontal sampling bias is dominant.",
            "slope dE/dU < 0 in >= 75 % of parachute-assembly curves, H <= 1 m, T = 10 s (all U) and T = 5 s "
            "(U >= 0)", _f3),
    Finding("F4", "short waves, offshore current: undertow dominates, more with larger rollers",
            "In the short period waves (Tp = 5 s), the undertow effect appears to dominate for an offshore-directed "
            "mean current ... Roller size does not seem to effect the balance between surfing and undertow for the "
            "long period waves, but larger rollers dramatically increase the undertow effect for short period "
            "waves with offshore current.",
            "T = 5 s, U <= -0.5 m/s, 1-3 parachutes, H <= 1 m: mean error < 0, and lower by > 0.02 m/s at the "
            "largest c than the smallest; at T = 10 s the mean |change| of an assembly's mean error from the "
            "smallest to the largest c is smaller than that drop",
            _f4),
    Finding("F5", "good with the right parachutes, except strong offshore current in short waves",
            "For waves of 1 m or less, the model indicates quite a good correspondence ... if the right number of "
            "parachutes are used. The exception is strong offshore currents in short period waves, where the "
            "offshore velocity may be seriously overestimated.",
            "rule-of-thumb assembly (length closest to H), H <= 1 m: |error| <= 0.10 m/s except T = 5 s with "
            "U < 0; there, at U = -1 m/s, the most offshore error <= -0.10 m/s", _f5),
    Finding("F6", "number of parachutes not crucial if at least one",
            "the difference is relatively small - suggesting that the number of parachutes is not crucial as long "
            "as it is at least one.",
            "H <= 1 m: the spread of the mean error over 1-3 parachutes <= 0.10 m/s in every (H, T, c) cell", _f6),
    Finding("F7", "2 m waves: acceptable with small rollers, large errors with large",
            "For the smaller roller sizes, performance is quite acceptable for the 2 m wave height, but errors "
            "become large and unpredictable for the larger roller sizes.",
            "H = 2 m: mean |error| <= 0.20 m/s for the rule-of-thumb assembly at the smallest c; mean |error| of "
            "all parachute assemblies at the largest c >= 2x that at the smallest", _f7),
]


def score_findings(results: pd.DataFrame, config: SimConfig | None = None) -> pd.DataFrame:
    """Score a sweep's results against the seven findings (:data:`FINDINGS`).

    Parameters
    ----------
    results : DataFrame
        :func:`~driftproc.sim.sweep.run_sweep` output; runs that blew up are
        left out, several release phases averaged.
    config : SimConfig, optional
        The configuration the sweep ran with (for the rule-of-thumb assembly).

    Returns
    -------
    DataFrame
        One row per finding: ``finding, title, passed, value, detail``.
    """
    config = config or SimConfig()
    df = _ok(results)
    keys = ["height_m", "period_s", "roller_c", "n_parachutes", "current_ms"]
    df = df.groupby(keys, as_index=False).agg(error_ms=("error_ms", "mean"), blew_up=("blew_up", "any"))
    rows = []
    for f in FINDINGS:
        passed, value, detail = f.test(df, config)
        rows.append({"finding": f.key, "title": f.title, "passed": bool(passed), "value": value, "detail": detail})
    return pd.DataFrame(rows)


def run_study(
    variants: list[Variant],
    spec: SweepSpec = STUDY_SWEEP,
    base: SimConfig | None = None,
    *,
    chunk_size: int = 8,
    workers: int | None = None,
    progress: Callable[[int], None] | None = None,
    on_variant: Callable[[Variant, pd.DataFrame], None] | None = None,
) -> tuple[pd.DataFrame, pd.DataFrame]:
    """Run ``spec`` under every variant and score each against the findings.

    Parameters
    ----------
    variants : list of Variant
    spec : SweepSpec
        The sweep (default :data:`STUDY_SWEEP`, the reduced Table 1).
    base : SimConfig, optional
        Configuration the overrides apply to (default: the paper defaults).
    chunk_size, workers, progress
        As :func:`~driftproc.sim.sweep.run_sweep`.
    on_variant : callable, optional
        Called with each variant and its scores when it is done.

    Returns
    -------
    results : DataFrame
        All runs with a ``variant`` column; rows whose wave has no cnoidal
        solution under a variant (e.g. the square-root celerity for H = 2 m,
        T = 5 s against 1 m/s) have ``no_wave`` true and a NaN error, and the
        findings are scored without them.
    scores : DataFrame
        One row per (variant, finding): ``variant, choice, finding, passed,
        value, detail``.
    """
    base = base or SimConfig()
    res_all, scores = [], []
    for v in variants:
        cfg = apply_overrides(base, v.overrides)
        params = sweep_table(spec, cfg)
        solvable = _solvable(params, cfg)
        res = run_sweep(params[solvable], cfg, chunk_size=chunk_size, workers=workers, progress=progress)
        res["no_wave"] = False
        if not solvable.all():
            skipped = params[~solvable].assign(drift_ms=np.nan, error_ms=np.nan, captured=False, blew_up=False,
                                               no_wave=True)
            res = pd.concat([res, skipped], ignore_index=True).sort_values("sim_id", ignore_index=True)
            if progress is not None:
                progress(int((~solvable).sum()))
        res.insert(0, "variant", v.name)
        res_all.append(res)
        s = score_findings(res, cfg)
        s.insert(0, "choice", v.choice)
        s.insert(0, "variant", v.name)
        scores.append(s)
        if on_variant is not None:
            on_variant(v, s)
    return pd.concat(res_all, ignore_index=True), pd.concat(scores, ignore_index=True)


def _solvable(params: pd.DataFrame, cfg: SimConfig) -> np.ndarray:
    """Rows whose wave exists under ``cfg`` (a variant may have no cnoidal solution for some)."""
    from driftproc.sim.waves import solve_cnoidal

    if cfg.flow.wave_theory != "cnoidal":
        return np.ones(len(params), bool)
    ok = {}
    for key in set(zip(params.height_m, params.period_s, params.depth_m, params.current_ms)):
        H, T, h, U = key
        try:
            if H > 0:
                solve_cnoidal(H, T, h, current_ms=U, period_frame=cfg.flow.period_frame, celerity=cfg.flow.celerity,
                              g=cfg.assembly.g)
            ok[key] = True
        except ValueError:
            ok[key] = False
    return np.array([ok[k] for k in zip(params.height_m, params.period_s, params.depth_m, params.current_ms)])


def study_size(variants: list[Variant], spec: SweepSpec = STUDY_SWEEP, base: SimConfig | None = None) -> int:
    """Number of simulations :func:`run_study` will run (for a progress bar)."""
    base = base or SimConfig()
    return sum(len(sweep_table(spec, apply_overrides(base, v.overrides))) for v in variants)


def changed_findings(scores: pd.DataFrame, reference: str = "default") -> pd.DataFrame:
    """The variants that change a finding's verdict relative to ``reference``.

    Returns
    -------
    DataFrame
        ``finding, variant, choice, reference_passed, passed`` for every
        (variant, finding) whose verdict differs.
    """
    ref = scores[scores.variant == reference].set_index("finding").passed
    out = scores[scores.variant != reference].copy()
    out["reference_passed"] = out.finding.map(ref)
    out = out[out.passed != out.reference_passed]
    return out[["finding", "variant", "choice", "reference_passed", "passed"]].reset_index(drop=True)


def findings_markdown(scores: pd.DataFrame, variants: list[Variant]) -> str:
    """The study as Markdown: the findings, a variant x finding table, and what decides what."""
    lines = ["| variant | choice | " + " | ".join(f.key for f in FINDINGS) + " | passed |",
             "|---|---|" + "---|" * len(FINDINGS) + "---|"]
    for v in variants:
        s = scores[scores.variant == v.name].set_index("finding")
        if s.empty:
            continue
        cells = []
        for f in FINDINGS:
            r = s.loc[f.key]
            val = "" if not np.isfinite(r.value) else f" {r.value:+.2f}"
            cells.append(("**yes**" if r.passed else "no") + val)
        lines.append(f"| {v.name} | {v.choice} | " + " | ".join(cells) + f" | {int(s.passed.sum())}/7 |")
    lines.append("")
    lines.append("Values: F1 rise of the lone-receiver error from the lowest to the highest H (m/s); F2 and F3 "
                 "the fraction of cells that pass; F4 the mean error at T = 5 s, U <= -0.5 m/s (m/s); F5 the "
                 "largest |error| outside the exception (m/s); F6 the largest spread over 1-3 parachutes (m/s); "
                 "F7 the mean |error| at H = 2 m, smallest c, rule-of-thumb assembly (m/s).")
    lines.append("")
    ch = changed_findings(scores)
    lines.append("Which choice decides which finding (verdicts that differ from the default):")
    lines.append("")
    for f in FINDINGS:
        c = ch[ch.finding == f.key]
        if c.empty:
            lines.append(f"* {f.key} ({f.title}): no variant changes it.")
        else:
            lines.append(f"* {f.key} ({f.title}): " + "; ".join(
                f"{r.variant} ({'passes' if r.passed else 'fails'})" for r in c.itertuples()) + ".")
    lines.append("")
    for f in FINDINGS:
        lines.append(f"* {f.key}: " + "; ".join(
            f"{r.variant}: {r.detail}" for r in scores[scores.finding == f.key].itertuples()
            if r.variant == "default"))
    return "\n".join(lines) + "\n"
