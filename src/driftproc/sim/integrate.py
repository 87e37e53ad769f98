"""Equations of motion of the assembly (paper eqs. 7-12) and their RK4 integration.

Per element (state ``[X, Z, theta, U_e, W_e, H_e]``)::

    dX/dt = U_e      dZ/dt = W_e      dtheta/dt = H_e / I             (7-9)
    m dU_e/dt = P_x + D_x + T_x                                         (10)
    m dW_e/dt = G + B + P_z + D_z + T_z                                 (11)
    dH_e/dt   = tau(B) + tau(P) + tau(D) + tau(T)                       (12)

integrated with the classical fourth-order Runge-Kutta scheme at a fixed
step ``dt`` (``T / round(T / dt_s)``, so a wave period is a whole number of
steps).  Forces are in :mod:`.bodies`, the flow in :mod:`.flow`.

Implementation: one compiled (numba, ``nogil``) kernel integrates one
simulation from start to end and writes a fixed-size summary row; a batch
function loops over simulations.  Simulations never share state, so a batch
gives bit-identical rows however it is split into chunks and whichever thread
runs a chunk.  (Measured, see ``docs/simulator.md``: a whole-sweep numpy
state array would evaluate the flow for all simulations each RK stage, but
the simulations end at different times -- averaging windows are counted in
wave encounters -- and the compiled per-simulation loop was the faster and
simpler design.)

Wave averaging (the Fig. 7 quantity)
------------------------------------
The receiver's wave phase is ``phi = (X_r - C_E t) / L``.  Times at which
``phi`` passes a new integer (a new wave encounter) are found by linear
interpolation within the step.  After ``spinup`` encounters the drift velocity
is ``(X(t_{k+n}) - X(t_k)) / (t_{k+n} - t_k)`` over ``n = average`` whole
encounters (paper: three waves).  If a drifter is captured by the roller
(``phi`` stops advancing) the run ends at ``max_periods * T`` and the drift is
taken from the start of the averaging to the end, flagged ``captured``.
Without waves the drift is the displacement over ``average * T`` after
``spinup * T``.  The plain fixed window ``(X(t0 + 3T) - X(t0)) / 3T`` with
``t0 = spinup * T`` is reported as well.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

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
    P_CCLOSED,
    P_COPEN,
    P_CPERP,
    P_D,
    P_DS,
    P_S,
    P_VOL,
    tether_tension,
)
from driftproc.sim.flow import W_CE, W_HAS, W_L, W_T, field_point

__all__ = ["run_batch", "SUMMARY_FIELDS", "rhs", "CTL_FIELDS", "IP_FIELDS"]

#: control constants per simulation
CTL_FIELDS = ("rho", "g", "tether_e_n", "drag_form")
#: integration parameters per simulation
IP_FIELDS = ("dt_s", "t_max_s", "spinup", "average", "record_every")
#: summary row of a simulation
SUMMARY_FIELDS = (
    "drift_ms",          # encounter-averaged receiver velocity, m/s
    "drift_window_ms",   # fixed-window (average*T) receiver velocity, m/s
    "n_encounters",      # wave encounters counted
    "t_start_s",         # start of the averaging
    "t_end_s",           # end of the averaging
    "x_start_m",
    "x_end_m",
    "captured",          # 1: not enough encounters by t_max (surfing / capture)
    "blew_up",           # 1: non-finite state
    "max_strain",        # largest tether strain seen
    "n_steps",
    "t_final_s",
)
NS = len(SUMMARY_FIELDS)


@njit(cache=True, nogil=True)
def rhs(wp, tab, ep, cp, tl, ctl, y, t, dy, force):
    """Time derivative of the assembly state (eqs. 7-28); returns the largest tether strain.

    Parameters
    ----------
    wp, tab : ndarray
        Flow parameters and phase table (:class:`driftproc.sim.flow.Flow`).
    ep, cp, tl : ndarray
        Packed assembly (:class:`driftproc.sim.bodies.PackedAssembly`).
    ctl : ndarray (4,)
        rho (kg/m**3), g (m/s**2), tether E (N), drag form (0 paper, 1 invariant).
    y : ndarray (5, 6)
        State [X, Z, theta, U_e, W_e, H_e] per slot (m, m, rad, m/s, m/s, kg m**2/s).
    t : float
        Time, s.
    dy : ndarray (5, 6)
        Output derivative.
    force : ndarray (5, 3)
        Output total force (N) and torque (N m) per slot.
    """
    rho = ctl[0]
    g = ctl[1]
    e_n = ctl[2]
    invariant = ctl[3] != 0.0
    ca_ = np.empty(MAX_SLOTS)
    sa_ = np.empty(MAX_SLOTS)
    for e in range(MAX_SLOTS):
        force[e, 0] = 0.0
        force[e, 1] = 0.0
        force[e, 2] = 0.0
        for k in range(6):
            dy[e, k] = 0.0
        ca_[e] = math.cos(y[e, 2])
        sa_[e] = math.sin(y[e, 2])
        if ep[e, E_ACTIVE] == 0.0:
            continue
        X = y[e, 0]
        Z = y[e, 1]
        Ue = y[e, 3]
        We = y[e, 4]
        om = y[e, 5] / ep[e, E_INERTIA]
        ca = ca_[e]
        sa = sa_[e]
        aca = abs(ca)
        asa = abs(sa)
        buoy = ep[e, E_BUOY] != 0.0
        mouth = ep[e, E_MOUTH]
        fxe = 0.0
        fze = -ep[e, E_GNET]
        tau = 0.0
        for j in range(int(ep[e, E_NPTS])):
            s = cp[e, j, P_S]
            xj = X + s * ca
            zj = Z + s * sa
            vx = Ue - om * s * sa
            vz = We + om * s * ca
            u, w, ax, az, eta, top = field_point(wp, tab, xj, zj, t)
            ext = cp[e, j, P_DS] * asa
            ext2 = cp[e, j, P_D] * aca
            if ext2 > ext:
                ext = ext2
            if ext < 1e-9:
                ext = 1e-9
            zlo = zj - 0.5 * ext
            fw = (eta - zlo) / ext
            fw = 0.0 if fw < 0.0 else (1.0 if fw > 1.0 else fw)
            fd = (top - zlo) / ext
            fd = 0.0 if fd < 0.0 else (1.0 if fd > 1.0 else fd)
            fx = 0.0
            fz = 0.0
            if fw > 0.0:
                vol = cp[e, j, P_VOL] * fw
                fx += rho * vol * ax
                fz += rho * vol * az
                if buoy:
                    fz += rho * g * vol
            if fd > 0.0:
                dxr = u - vx
                dzr = w - vz
                # axial velocity of the body relative to the water, along +a
                rel_a = -(dxr * ca + dzr * sa)
                if mouth == 0.0 or mouth * rel_a > 0.0:
                    cpar = cp[e, j, P_COPEN]
                else:
                    cpar = cp[e, j, P_CCLOSED]
                cperp = cp[e, j, P_CPERP]
                if invariant:
                    da = dxr * ca + dzr * sa
                    dn = -dxr * sa + dzr * ca
                    fa = fd * rho * cpar * da * abs(da)
                    fn = fd * rho * cperp * dn * abs(dn)
                    fx += fa * ca - fn * sa
                    fz += fa * sa + fn * ca
                else:
                    cdx = cperp * asa + cpar * aca
                    cdz = cperp * aca + cpar * asa
                    fx += fd * rho * cdx * dxr * abs(dxr)
                    fz += fd * rho * cdz * dzr * abs(dzr)
            fxe += fx
            fze += fz
            tau += s * ca * fz - s * sa * fx
        force[e, 0] = fxe
        force[e, 1] = fze
        force[e, 2] = tau
    max_strain = 0.0
    for i in range(MAX_SLOTS - 1):
        rest = tl[i]
        if rest <= 0.0 or ep[i, E_ACTIVE] == 0.0 or ep[i + 1, E_ACTIVE] == 0.0:
            continue
        sb = ep[i, E_SBOT]
        st = ep[i + 1, E_STOP]
        px = y[i, 0] + sb * ca_[i]
        pz = y[i, 1] + sb * sa_[i]
        qx = y[i + 1, 0] + st * ca_[i + 1]
        qz = y[i + 1, 1] + st * sa_[i + 1]
        dx = qx - px
        dz = qz - pz
        sep = math.sqrt(dx * dx + dz * dz)
        strain = (sep - rest) / rest
        if strain > max_strain:
            max_strain = strain
        tens = tether_tension(sep, rest, e_n)
        if tens > 0.0:
            fx = tens * dx / sep
            fz = tens * dz / sep
            force[i, 0] += fx
            force[i, 1] += fz
            force[i, 2] += sb * ca_[i] * fz - sb * sa_[i] * fx
            force[i + 1, 0] -= fx
            force[i + 1, 1] -= fz
            force[i + 1, 2] -= st * ca_[i + 1] * fz - st * sa_[i + 1] * fx
    for e in range(MAX_SLOTS):
        if ep[e, E_ACTIVE] == 0.0:
            continue
        m = ep[e, E_MASS]
        dy[e, 0] = y[e, 3]
        dy[e, 1] = y[e, 4]
        dy[e, 2] = y[e, 5] / ep[e, E_INERTIA]
        dy[e, 3] = force[e, 0] / m
        dy[e, 4] = force[e, 1] / m
        dy[e, 5] = force[e, 2]
    return max_strain


@njit(cache=True, nogil=True)
def _simulate(wp, tab, ep, cp, tl, ctl, y0, ip, summary, rec, rec_t):
    dt = ip[0]
    t_max = ip[1]
    n_spin = int(ip[2])
    n_avg = int(ip[3])
    rec_every = int(ip[4])
    T = wp[W_T]
    has = wp[W_HAS] != 0.0
    L = wp[W_L]
    CE = wp[W_CE]
    y = y0.copy()
    yn = np.empty_like(y)
    ys = np.empty_like(y)
    k1 = np.empty_like(y)
    k2 = np.empty_like(y)
    k3 = np.empty_like(y)
    k4 = np.empty_like(y)
    force = np.zeros((MAX_SLOTS, 3))
    t = 0.0
    tw0 = n_spin * T
    tw1 = tw0 + n_avg * T
    xw0 = np.nan
    xw1 = np.nan
    phi = (y[0, 0] - CE * t) / L
    minfl = math.floor(phi)
    ncross = 0
    ta = np.nan
    xa = np.nan
    tb = np.nan
    xb = np.nan
    done = False
    blew = False
    max_strain = 0.0
    nrec = 0
    n_steps = int(math.ceil(t_max / dt - 1e-9))
    step = 0
    for step in range(n_steps):
        if rec_every > 0 and step % rec_every == 0 and nrec < rec.shape[0]:
            rec[nrec] = y
            rec_t[nrec] = t
            nrec += 1
        ms = rhs(wp, tab, ep, cp, tl, ctl, y, t, k1, force)
        if ms > max_strain:
            max_strain = ms
        for e in range(MAX_SLOTS):
            for k in range(6):
                ys[e, k] = y[e, k] + 0.5 * dt * k1[e, k]
        rhs(wp, tab, ep, cp, tl, ctl, ys, t + 0.5 * dt, k2, force)
        for e in range(MAX_SLOTS):
            for k in range(6):
                ys[e, k] = y[e, k] + 0.5 * dt * k2[e, k]
        rhs(wp, tab, ep, cp, tl, ctl, ys, t + 0.5 * dt, k3, force)
        for e in range(MAX_SLOTS):
            for k in range(6):
                ys[e, k] = y[e, k] + dt * k3[e, k]
        rhs(wp, tab, ep, cp, tl, ctl, ys, t + dt, k4, force)
        finite = True
        for e in range(MAX_SLOTS):
            for k in range(6):
                v = y[e, k] + dt / 6.0 * (k1[e, k] + 2.0 * k2[e, k] + 2.0 * k3[e, k] + k4[e, k])
                yn[e, k] = v
                if not math.isfinite(v):
                    finite = False
        if not finite:
            blew = True
            break
        tn = (step + 1) * dt
        if t < tw0 <= tn:
            xw0 = y[0, 0] + (tw0 - t) / dt * (yn[0, 0] - y[0, 0])
        if t < tw1 <= tn:
            xw1 = y[0, 0] + (tw1 - t) / dt * (yn[0, 0] - y[0, 0])
        if has:
            phin = (yn[0, 0] - CE * tn) / L
            fl = math.floor(phin)
            if fl < minfl:
                frac = (phi - minfl) / (phi - phin)
                tc = t + frac * dt
                xc = y[0, 0] + frac * (yn[0, 0] - y[0, 0])
                ncross += 1
                minfl = fl
                if ncross == n_spin + 1:
                    ta = tc
                    xa = xc
                if ncross == n_spin + n_avg + 1:
                    tb = tc
                    xb = xc
                    done = True
            phi = phin
        for e in range(MAX_SLOTS):
            for k in range(6):
                y[e, k] = yn[e, k]
        t = tn
        if done:
            break
        if not has and t >= tw1:
            break
    if rec_every > 0 and nrec < rec.shape[0] and not blew:
        rec[nrec] = y
        rec_t[nrec] = t
        nrec += 1
    for k in range(nrec, rec.shape[0]):
        rec_t[k] = np.nan
    captured = 0.0
    if has:
        if done:
            drift = (xb - xa) / (tb - ta)
        else:
            captured = 1.0
            if not math.isnan(ta) and t > ta:
                tb = t
                xb = y[0, 0]
                drift = (xb - xa) / (tb - ta)
            elif not math.isnan(xw0) and t > tw0:
                ta = tw0
                xa = xw0
                tb = t
                xb = y[0, 0]
                drift = (xb - xa) / (tb - ta)
            else:
                drift = np.nan
    else:
        ta = tw0
        xa = xw0
        tb = tw1
        xb = xw1
        drift = (xw1 - xw0) / (tw1 - tw0)
    summary[0] = np.nan if blew else drift
    summary[1] = (xw1 - xw0) / (tw1 - tw0)
    summary[2] = ncross
    summary[3] = ta
    summary[4] = tb
    summary[5] = xa
    summary[6] = xb
    summary[7] = captured
    summary[8] = 1.0 if blew else 0.0
    summary[9] = max_strain
    summary[10] = step + 1
    summary[11] = t


@njit(cache=True, nogil=True)
def _run_batch(wp, tab, ep, cp, tl, ctl, y0, ip, summary, rec, rec_t):
    for s in range(wp.shape[0]):
        _simulate(wp[s], tab[s], ep[s], cp[s], tl[s], ctl[s], y0[s], ip[s], summary[s], rec[s], rec_t[s])


def run_batch(wp, tab, ep, cp, tl, ctl, y0, ip, n_record: int = 0):
    """Integrate a batch of independent simulations (compiled, releases the GIL).

    Parameters
    ----------
    wp : ndarray (S, 19)
    tab : ndarray (S, 4, M)
    ep : ndarray (S, 5, 9)
    cp : ndarray (S, 5, n, 7)
    tl : ndarray (S, 4)
    ctl : ndarray (S, 4)
        See :data:`CTL_FIELDS`.
    y0 : ndarray (S, 5, 6)
        Initial states.
    ip : ndarray (S, 5)
        See :data:`IP_FIELDS`: dt (s), t_max (s), spin-up and averaging
        encounters, record every k steps (0: no record).
    n_record : int
        Number of recorded states per simulation.

    Returns
    -------
    summary : ndarray (S, len(SUMMARY_FIELDS))
    rec : ndarray (S, n_record, 5, 6)
        Recorded states (only with ``n_record > 0``).
    rec_t : ndarray (S, n_record)
        Record times, s (NaN after the end of a run).
    """
    S = wp.shape[0]
    summary = np.full((S, NS), np.nan)
    rec = np.full((S, n_record, MAX_SLOTS, 6), np.nan)
    rec_t = np.full((S, n_record), np.nan)
    args = [np.ascontiguousarray(a, dtype=np.float64) for a in (wp, tab, ep, cp, tl, ctl, y0, ip)]
    _run_batch(*args, summary, rec, rec_t)  # type: ignore[call-arg]  # numba dispatcher
    return summary, rec, rec_t
