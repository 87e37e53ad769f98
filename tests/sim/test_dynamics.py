"""Rigid-body dynamics, tethers and the integrator (SIMULATOR.md section 9, items 13-21)."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from driftproc.sim.bodies import (
    E_ACTIVE,
    E_BUOY,
    E_GNET,
    E_INERTIA,
    E_MASS,
    E_MOUTH,
    E_NPTS,
    E_SBOT,
    E_STOP,
    MAX_SLOTS,
    NC,
    NE,
    P_CCLOSED,
    P_COPEN,
    P_CPERP,
    P_D,
    P_DS,
    P_S,
    P_VOL,
    AssemblySpec,
    initial_state,
    pack_assembly,
    tether_tension,
)
from driftproc.sim.flow import build_flow, evaluate
from driftproc.sim.integrate import SUMMARY_FIELDS, rhs, run_batch
from driftproc.sim.sweep import FlowSpec, NumericsSpec, SimConfig, simulate_one
from driftproc.sim.waves import solve_cnoidal, velocity

CTL = np.array([1025.0, 9.81, 1.0e4, 0.0])


def _run(flow, ep, cp, tl, y0, *, dt, t_max, spinup=2, average=3, n_record=0, every=0, ctl=CTL):
    ip = np.array([[dt, t_max, spinup, average, every]])
    s, rec, rec_t = run_batch(flow.wp[None], flow.tab[None], ep[None], cp[None], tl[None], ctl[None],
                              y0[None], ip, n_record=n_record)
    return dict(zip(SUMMARY_FIELDS, s[0])), rec[0], rec_t[0]


def _point_element(*, mass=1.0, vol=None, cperp=0.01, cpar=0.01, gnet=0.0, size=0.01):
    """One slot holding a small element with a single control point at its CG."""
    ep = np.zeros((MAX_SLOTS, NE))
    cp = np.zeros((MAX_SLOTS, 1, NC))
    ep[0, E_ACTIVE] = 1
    ep[0, E_MASS] = mass
    ep[0, E_INERTIA] = 1.0
    ep[0, E_NPTS] = 1
    ep[0, E_STOP], ep[0, E_SBOT] = size / 2, -size / 2
    ep[0, E_GNET] = gnet
    ep[0, E_BUOY] = 0
    ep[0, E_MOUTH] = 0
    cp[0, 0, P_S] = 0.0
    cp[0, 0, P_VOL] = mass / 1025.0 if vol is None else vol
    cp[0, 0, P_CPERP] = cperp
    cp[0, 0, P_COPEN] = cpar
    cp[0, 0, P_CCLOSED] = cpar
    cp[0, 0, P_DS] = size
    cp[0, 0, P_D] = size
    return ep, cp, np.zeros(MAX_SLOTS - 1)


def test_tether_tension_law_and_slack():
    assert tether_tension(0.0999999, 0.1, 1e4) == 0.0
    assert tether_tension(0.1, 0.1, 1e4) == 0.0
    np.testing.assert_allclose(tether_tension(0.12, 0.1, 1e4), 1e4 * 0.2**3, rtol=1e-12)


def test_slack_tether_carries_no_force():
    # two neutrally buoyant elements in still water, closer than the tether length: zero force
    spec = replace(AssemblySpec(), weight=replace(AssemblySpec().weight, mass_kg=None))
    pa = pack_assembly(spec, 1)
    flow = build_flow(height_m=0.0, period_s=10.0, depth_m=3.0)
    y = initial_state(spec, pa, x0_m=0.0, surface_m=0.0)
    y[1, 1] += 0.05  # parachute moved up: tether receiver-parachute slack
    y[2, 1] += 0.05
    dy = np.zeros((MAX_SLOTS, 6))
    force = np.zeros((MAX_SLOTS, 3))
    strain = rhs(flow.wp, flow.tab, pa.ep, pa.cp, pa.tl, CTL, y, 0.0, dy, force)
    assert strain == 0.0  # the largest strain is that of the (rest-length) lower tether
    np.testing.assert_array_equal(force[1], 0.0)  # parachute: neutral, no flow, slack tethers
    np.testing.assert_allclose(dy[1:3, 3:], 0.0, atol=0)


def test_taut_tether_forces_are_equal_and_opposite():
    spec = replace(AssemblySpec(), weight=replace(AssemblySpec().weight, mass_kg=None))
    pa = pack_assembly(spec, 1)
    flow = build_flow(height_m=0.0, period_s=10.0, depth_m=3.0)
    y = initial_state(spec, pa, x0_m=0.0, surface_m=0.0)
    y[2, 1] -= 0.02  # weight pulled down: strain 0.2 on the last tether
    dy = np.zeros((MAX_SLOTS, 6))
    force = np.zeros((MAX_SLOTS, 3))
    rhs(flow.wp, flow.tab, pa.ep, pa.cp, pa.tl, CTL, y, 0.0, dy, force)
    T = tether_tension(0.12, 0.1, 1e4)
    np.testing.assert_allclose(force[2, 1], T, rtol=1e-9)
    np.testing.assert_allclose(force[1, 1], -T, rtol=1e-9)


def test_tether_snap_from_slack_reaches_energy_bound():
    # SIMULATOR.md 9.19: a load F released at rest length stretches the tether to
    # eps_max = (4 F / E)^(1/3) (work F L eps = stored energy E L eps^4 / 4); no fluid forces
    F, rest = 10.0, 0.1
    flow = build_flow(height_m=0.0, period_s=1.0, depth_m=50.0)
    ep = np.zeros((MAX_SLOTS, NE))
    cp = np.zeros((MAX_SLOTS, 1, NC))
    for e, (m, g) in enumerate([(1e9, 0.0), (0.5, F)]):
        ep[e, [E_ACTIVE, E_MASS, E_INERTIA, E_NPTS]] = 1, m, 1.0, 1
        ep[e, E_STOP], ep[e, E_SBOT], ep[e, E_GNET] = 0.01, -0.01, g
        cp[e, 0, P_DS] = cp[e, 0, P_D] = 0.02  # zero volume and drag: no fluid forces
    tl = np.zeros(MAX_SLOTS - 1)
    tl[0] = rest
    y0 = np.zeros((MAX_SLOTS, 6))
    y0[:2, 2] = math.pi / 2
    y0[0, 1] = -10.0
    y0[1, 1] = -10.0 - 0.01 - rest - 0.01
    res, _, _ = _run(flow, ep, cp, tl, y0, dt=2e-5, t_max=0.2, spinup=0, average=1)
    np.testing.assert_allclose(res["max_strain"], (4 * F / 1e4) ** (1 / 3), rtol=2e-4)


def _two_masses(m1=1.0, m2=0.5, rest=0.1, strain=0.1):
    ep = np.zeros((MAX_SLOTS, NE))
    cp = np.zeros((MAX_SLOTS, 1, NC))
    for e, m in enumerate((m1, m2)):
        ep[e, [E_ACTIVE, E_MASS, E_INERTIA, E_NPTS]] = 1, m, 1.0, 1
        ep[e, E_STOP], ep[e, E_SBOT] = 0.01, -0.01
        cp[e, 0, P_DS] = cp[e, 0, P_D] = 0.02
    tl = np.zeros(MAX_SLOTS - 1)
    tl[0] = rest
    y0 = np.zeros((MAX_SLOTS, 6))
    y0[:2, 2] = math.pi / 2
    y0[0, 1] = -10.0
    y0[1, 1] = -10.0 - 0.02 - rest * (1 + strain)
    return ep, cp, tl, y0


def _tether_energy(ep, tl, y):
    ke = 0.5 * (ep[:2, E_MASS] * (y[:2, 3] ** 2 + y[:2, 4] ** 2)).sum()
    sep = abs((y[0, 1] - 0.01) - (y[1, 1] + 0.01))
    eps = max(sep - tl[0], 0.0) / tl[0]
    return ke + 1.0e4 * tl[0] * eps**4 / 4


def test_tether_oscillation_conserves_energy_with_rk4_order():
    # SIMULATOR.md 9.19: no drag, no gravity: kinetic + E L eps^4 / 4 is conserved; the force law
    # (eps^3, C2 at the slack/taut switch) keeps RK4 at 4th order
    flow = build_flow(height_m=0.0, period_s=1.0, depth_m=50.0)
    ep, cp, tl, y0 = _two_masses()
    e0 = _tether_energy(ep, tl, y0)
    errs = []
    for dt in (4e-4, 2e-4):
        _, rec, rec_t = _run(flow, ep, cp, tl, y0, dt=dt, t_max=1.0, spinup=0, average=1,
                             n_record=3, every=int(round(0.5 / dt)))
        ok = np.isfinite(rec_t)
        errs.append(abs(_tether_energy(ep, tl, rec[ok][-1]) - e0) / e0)
    # measured relative energy errors 1.1e-7, 6.5e-9, 3.3e-10, 1.1e-11 for dt = 0.8, 0.4, 0.2, 0.1 ms
    assert errs[0] < 2e-8, errs
    assert errs[0] / max(errs[1], 1e-300) > 12, errs  # ~4th order (ratio 16-20)


def test_still_water_neutral_assembly_stays_still():
    # receiver at its equilibrium draft + two neutrally buoyant parachutes + a neutral weight
    spec = replace(AssemblySpec(), weight=replace(AssemblySpec().weight, mass_kg=None))
    pa = pack_assembly(spec, 2)
    flow = build_flow(height_m=0.0, period_s=5.0, depth_m=2.0)
    y0 = initial_state(spec, pa, x0_m=1.0, surface_m=0.0)
    dy = np.zeros((MAX_SLOTS, 6))
    force = np.zeros((MAX_SLOTS, 3))
    rhs(flow.wp, flow.tab, pa.ep, pa.cp, pa.tl, CTL, y0, 0.0, dy, force)
    np.testing.assert_allclose(force, 0.0, atol=1e-12)
    _, rec, _ = _run(flow, pa.ep, pa.cp, pa.tl, y0, dt=0.002, t_max=5.0, n_record=3, every=1250)
    np.testing.assert_allclose(rec[-1], y0, atol=1e-12)


def test_still_water_with_lead_weight_is_an_exact_equilibrium():
    # the default weight sinks: the initial state pre-stretches the tethers to the static strain
    spec = AssemblySpec()
    pa = pack_assembly(spec, 3)
    flow = build_flow(height_m=0.0, period_s=5.0, depth_m=2.0)
    y0 = initial_state(spec, pa, x0_m=0.0, surface_m=0.0)
    _, rec, _ = _run(flow, pa.ep, pa.cp, pa.tl, y0, dt=0.002, t_max=5.0, n_record=3, every=1250)
    np.testing.assert_allclose(rec[-1], y0, atol=1e-9)
    # receiver top stands (freeboard - extra draft from the weight) above water
    top = y0[0, 1] + pa.ep[0, E_STOP]
    extra = pa.ep[4, E_GNET] / (1025 * 9.81 * math.pi * 0.05**2)
    np.testing.assert_allclose(top, 0.02 - extra, atol=1e-12)


@pytest.mark.parametrize("U", [-0.8, 0.5])
def test_uniform_current_no_waves_drifter_moves_at_U(U):
    res, _ = simulate_one(height_m=0.0, period_s=10.0, roller_c=0.0, n_parachutes=2, current_ms=U, record=False)
    np.testing.assert_allclose(res["drift_ms"], U, atol=1e-9)
    np.testing.assert_allclose(res["error_ms"], 0.0, atol=1e-9)


def test_element_from_rest_converges_to_current_hyperbolically():
    # quadratic drag: U - v = 1 / (1/U + k t) with k = rho C / m (vertical element, perpendicular drag)
    U, m, C = 0.6, 2.0, 0.01
    flow = build_flow(height_m=0.0, period_s=10.0, depth_m=5.0, current_ms=U)
    ep, cp, tl = _point_element(mass=m, cperp=C, cpar=0.0)
    y0 = np.zeros((MAX_SLOTS, 6))
    y0[0, 1] = -2.0
    y0[0, 2] = math.pi / 2
    _, rec, rec_t = _run(flow, ep, cp, tl, y0, dt=0.001, t_max=10.0, spinup=0, average=1, n_record=11, every=1000)
    k = 1025 * C / m
    ok = np.isfinite(rec_t)
    np.testing.assert_allclose(U - rec[ok, 0, 3], 1 / (1 / U + k * rec_t[ok]), atol=1e-9)


def _tracer_drift(H, T):
    """u_L = C - L / int_0^L dxi / (C - u~): the drift of a tracer in the depth-uniform field."""
    w = solve_cnoidal(H, T, H / 0.6)
    n = 200000
    xi = np.arange(n) / n * w.wavelength_m
    u, _ = velocity(w, xi, -0.3 * w.depth_m)
    return w.celerity_ms - w.wavelength_m / (np.mean(1.0 / (w.celerity_ms - u)) * w.wavelength_m)


@pytest.mark.parametrize("H,T,ref", [(0.5, 5.0, 0.0967), (2.0, 5.0, 0.2977), (1.0, 10.0, 0.1024)])
def test_inertial_tracer_drifts_at_lagrangian_mean_velocity(H, T, ref):
    # SIMULATOR.md 9.16/9.17: neutrally buoyant, Froude-Krylov + strong drag, no roller / undertow
    u_l = _tracer_drift(H, T)
    np.testing.assert_allclose(u_l, ref, atol=5e-5)
    flow = build_flow(height_m=H, period_s=T, depth_m=H / 0.6, roller_c=0.0, undertow=False)
    ep, cp, tl = _point_element(mass=0.5, cperp=0.05, cpar=0.05)
    x0, z0 = 0.3 * flow.wave.wavelength_m, -0.4 * flow.depth_m
    d = evaluate(flow, x0, z0, 0.0)
    y0 = np.zeros((MAX_SLOTS, 6))
    y0[0, :5] = x0, z0, math.pi / 2, float(d["u"]), float(d["w"])
    res, _, _ = _run(flow, ep, cp, tl, y0, dt=T / 2500, t_max=12 * T, spinup=1, average=3)
    assert res["captured"] == 0
    # averaging over whole wave encounters recovers u_L (measured: to 6e-8 - 3e-6 relative) ...
    np.testing.assert_allclose(res["drift_ms"], u_l, rtol=1e-5)
    # ... while a fixed 3T window is biased (measured +7 % to +26 %; SIMULATOR.md 7.4)
    assert (res["drift_window_ms"] - u_l) / u_l > 0.05


def test_self_righting_receiver():
    spec = AssemblySpec()
    pa = pack_assembly(spec, 0)
    flow = build_flow(height_m=0.0, period_s=10.0, depth_m=1.0)  # runs (1 + 3) x 10 s
    y0 = initial_state(spec, pa, x0_m=0.0, surface_m=0.0)
    y0[0, 2] = math.pi / 2 + math.radians(30)
    _, rec, rec_t = _run(flow, pa.ep, pa.cp, pa.tl, y0, dt=0.002, t_max=40.0, spinup=1, average=3,
                         n_record=401, every=50)
    ok = np.isfinite(rec_t)
    tilt = np.degrees(rec[ok, 0, 2] - math.pi / 2)
    t = rec_t[ok]
    # restoring: it swings through vertical, and drag damps the roll
    assert tilt.min() < 0 < tilt.max()
    assert t[-1] > 39.9
    late = np.abs(tilt[t > 30]).max()
    assert late < 0.5 * 30.0, late


def test_dt_halving_changes_error_below_1e_3():
    base = dict(height_m=1.0, period_s=10.0, roller_c=4.0, n_parachutes=2, current_ms=-0.5, record=False)
    errs = []
    for dt in (0.002, 0.001):
        cfg = SimConfig(numerics=NumericsSpec(dt_s=dt))
        errs.append(simulate_one(config=cfg, **base)[0]["error_ms"])
    assert abs(errs[0] - errs[1]) < 1e-3, errs


@pytest.mark.parametrize("n_par,tol", [(0, 2e-3), (2, 1e-2)])
def test_control_point_count_convergence(n_par, tol):
    # n = 10 -> 20 points per element (element totals fixed).  Measured with n = 5, 10, 20, 40:
    # receiver alone 0.5850, 0.5844, 0.5838, 0.5839 m/s (converged to 0.1 %); two parachutes
    # 0.0545, 0.0579, 0.0634, 0.0574 m/s -- the open/closed drag switch makes the assembly
    # sensitive, a noise floor of about 5 mm/s in the error, which the tolerance reflects.
    base = dict(height_m=1.0, period_s=10.0, roller_c=4.0, n_parachutes=n_par, current_ms=0.0, record=False)
    errs = []
    for n in (10, 20):
        a = AssemblySpec()
        a = replace(a, receiver=replace(a.receiver, n_points=n), parachute=replace(a.parachute, n_points=n))
        errs.append(simulate_one(config=SimConfig(assembly=a), **base)[0]["error_ms"])
    assert abs(errs[0] - errs[1]) < tol, errs


def test_galilean_invariance_with_intrinsic_period():
    # SIMULATOR.md 9.13: with T intrinsic, the problem is invariant under x' = x - U t,
    # so drifter - U does not depend on U.  Exact (to rounding) for the receiver alone; with
    # parachutes the open/closed drag switch amplifies rounding differences (measured: 5e-8 m/s
    # without roller, 1e-4 m/s with one), so the exact check uses the receiver alone.
    errs = []
    for U in (-1.0, 0.0, 1.0):
        cfg = SimConfig(flow=FlowSpec(period_frame="intrinsic"))
        errs.append(simulate_one(height_m=0.5, period_s=5.0, roller_c=2.0, n_parachutes=0, current_ms=U,
                                 config=cfg, record=False)[0]["error_ms"])
    np.testing.assert_allclose(errs, errs[1], atol=1e-10)
    assert errs[1] > 0.1  # a real, non-trivial drift


def test_blow_up_is_reported_not_hidden():
    # a step far beyond the RK4 limit of a stiff cubic tether under load
    res, _ = simulate_one(height_m=1.0, period_s=5.0, roller_c=4.0, n_parachutes=3, current_ms=0.0,
                          config=SimConfig(numerics=NumericsSpec(dt_s=0.1)), record=False)
    assert res["blew_up"]
    assert np.isnan(res["drift_ms"])


@pytest.mark.parametrize("z0", [-0.2, -0.5, -0.8])
def test_airy_tracer_drifts_at_stokes_drift_of_its_mean_depth(z0):
    # SIMULATOR.md 9.18: linear wave h = 1 m, T = 2 s, H = 0.02 m (kh = 1.205); a neutrally
    # buoyant high-drag element drifts at u_S = (pi H/L)^2 C cosh(2k(z+h)) / (2 sinh^2 kh) evaluated
    # at its time-mean depth (measured ratio 1.00002-1.00010)
    H, T, h = 0.02, 2.0, 1.0
    flow = build_flow(height_m=H, period_s=T, depth_m=h, roller_c=0.0, undertow=False, wave_theory="airy")
    w = flow.wave
    np.testing.assert_allclose(w.wavenumber_radm * h, 1.2047, atol=1e-4)
    ep, cp, tl = _point_element(mass=0.5, cperp=0.05, cpar=0.05)
    x0 = 0.3 * w.wavelength_m
    d = evaluate(flow, x0, z0, 0.0)
    y0 = np.zeros((MAX_SLOTS, 6))
    y0[0, :5] = x0, z0, math.pi / 2, float(d["u"]), float(d["w"])
    res, rec, rec_t = _run(flow, ep, cp, tl, y0, dt=T / 2000, t_max=12 * T, spinup=1, average=3,
                           n_record=24002, every=1)
    ok = np.isfinite(rec_t)
    inside = ok & (rec_t >= res["t_start_s"]) & (rec_t <= res["t_end_s"])
    z_mean = rec[inside, 0, 1].mean()
    np.testing.assert_allclose(res["drift_ms"], w.stokes_drift(z_mean), rtol=3e-4)
    # depth average of the Stokes drift: g H^2 / (8 C h)
    zz = np.linspace(-h, 0, 20001)
    np.testing.assert_allclose(np.trapezoid(w.stokes_drift(zz), zz) / h, 9.81 * H**2 / (8 * w.celerity_ms * h),
                               rtol=1e-6)
