"""The idealised surf-zone flow field the drifter sees (paper section 3.1, eqs. 1-6).

Putrevu & Svendsen's decomposition (eq. 1)::

    u(x, z, t) = U + V(z) + u~(xi, z),   w = w~(xi, z),   xi = x - C_E t

* ``U``: depth- and wave-averaged current (eq. 3), a constant per simulation.
* ``u~, w~``: first-order cnoidal orbital velocity (:mod:`.waves`), replaced
  inside the roller by eq. 5 (:mod:`.roller`).
* ``V(z)``: modified Svendsen undertow below trough (eq. 4, :mod:`.undertow`),
  whose flux balances the wave + roller flux ``Q`` above trough.  ``Q`` is
  computed numerically from the very fields the drifter sees (Gauss-Legendre
  in z, periodic trapezoid in xi), so the wave-averaged flux equals
  ``U <h + top>`` to quadrature accuracy, ``top`` being the water surface
  including the roller (``eta + eta_b``).  Decision: the roller is the water
  of the breaking crest, so its part above ``eta`` carries flux (and drag)
  but no buoyancy or pressure force.
* Pressure gradient (Froude-Krylov acceleration): ``-(1/rho) grad p_d`` of the
  cnoidal wave from the Euler equations (:func:`.waves.acceleration`); the
  undertow and roller do not change it (the paper takes pressure gradients
  from cnoidal theory).

For speed the xi-dependence (eta, eta_xi, eta_xixi, roller half-thickness) is
tabulated on ``M`` points per wavelength and interpolated linearly; the
z-dependence is analytic.  Each simulation is packed into a parameter row
``wp`` and a table ``tab`` that the compiled kernel (:func:`field_point`)
reads.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numba import njit

from driftproc.sim.roller import RollerGeometry, roller_geometry, roller_half_thickness
from driftproc.sim.undertow import undertow_coefficients
from driftproc.sim.waves import AiryWave, CnoidalWave, solve_airy, solve_cnoidal, surface

__all__ = ["Flow", "build_flow", "field_point", "evaluate", "volume_flux", "RHO_DEFAULT"]

RHO_DEFAULT = 1025.0

# indices into the per-simulation parameter row wp
W_HAS, W_H, W_DEPTH, W_L, W_C, W_CE, W_C0, W_ETAT, W_U, W_VS, W_HT, W_S0, W_S1, W_S2, W_T = range(15)
# linear (Airy) kinematics: flag, wavenumber, intrinsic frequency, sinh(k h)
W_AIRY, W_K, W_OM, W_SHKH = range(15, 19)
NW = 19


@dataclass
class Flow:
    """One simulation's flow field.

    Attributes
    ----------
    wave : CnoidalWave, AiryWave or None
        None for still water (``H = 0``).
    roller : RollerGeometry or None
    current_ms : float
        U, m/s.
    depth_m : float
        Mean depth h, m.
    period_s : float
        T, s (used for averaging windows also without waves).
    wave_flux_m2s, roller_flux_m2s : float
        Flux above trough of the orbital motion and the roller's extra flux, m**2/s.
    wp : ndarray, shape (19,)
        Packed scalars for the kernel.
    tab : ndarray, shape (4, M)
        eta (m), eta_xi, eta_xixi (1/m), roller half-thickness (m) on
        ``xi = i L / M``.
    """

    wave: CnoidalWave | AiryWave | None
    roller: RollerGeometry | None
    current_ms: float
    depth_m: float
    period_s: float
    wave_flux_m2s: float
    roller_flux_m2s: float
    wp: np.ndarray
    tab: np.ndarray

    @property
    def undertow_flux_m2s(self) -> float:
        """Flux carried by V below trough (= -(wave + roller flux)), m**2/s."""
        return -(self.wave_flux_m2s + self.roller_flux_m2s)

    @property
    def undertow_bed_ms(self) -> float:
        """V at the bed, m/s."""
        return float(-self.wp[W_VS] * self.wp[W_S0])


def build_flow(
    *,
    height_m: float,
    period_s: float,
    depth_m: float,
    current_ms: float = 0.0,
    roller_c: float = 0.0,
    roller_area_divisor: float = 4.0,
    roller_a: float | None = None,
    roller_b: float | None = None,
    undertow: bool = True,
    undertow_curvature: float = -1.5,
    period_frame: str = "absolute",
    celerity: str = "linear",
    table_points: int = 8192,
    wave_theory: str = "cnoidal",
    g: float = 9.81,
) -> Flow:
    """Assemble the flow of one simulation (waves, roller, undertow, current).

    Parameters
    ----------
    height_m, period_s, depth_m : float
        Wave height H (m; 0 for still water), period T (s), mean depth h (m).
    current_ms : float
        Depth- and wave-averaged current U, m/s, positive onshore.
    roller_c : float
        Roller area parameter c (eq. 6); 0 for no roller.
    roller_area_divisor : float
        ``F_t`` of eq. 6 (roller area ``c H**2 / F_t``).
    roller_a, roller_b : float, optional
        Roller length / position fractions (default: crest to MWL crossing).
    undertow : bool
        Include V(z) (eq. 4).
    undertow_curvature : float
        Shape parameter of V (see :func:`.undertow.undertow_coefficients`).
    period_frame, celerity : str
        Passed to :func:`.waves.solve_cnoidal`.
    table_points : int
        Points per wavelength of the phase table.
    wave_theory : {"cnoidal", "airy"}
        First-order cnoidal (the paper; default) or linear waves (for tests).
    g : float
        Gravity, m/s**2.

    Returns
    -------
    Flow
    """
    if not depth_m > 0:
        raise ValueError(f"depth must be > 0 m, not {depth_m!r}")
    if height_m < 0:
        raise ValueError(f"wave height must be >= 0 m, not {height_m!r}")
    if not period_s > 0:
        raise ValueError(f"period must be > 0 s, not {period_s!r}")
    M = int(table_points)
    wp = np.zeros(NW)
    tab = np.zeros((4, M))
    wp[W_DEPTH] = depth_m
    wp[W_U] = current_ms
    wp[W_T] = period_s
    wp[W_C0] = math.sqrt(g * depth_m)
    if height_m == 0:
        wp[W_L] = 1.0
        wp[W_HT] = depth_m
        return Flow(None, None, float(current_ms), float(depth_m), float(period_s), 0.0, 0.0, wp, tab)

    wave: Any
    if wave_theory == "airy":
        wave = solve_airy(height_m, period_s, depth_m, current_ms=current_ms, period_frame=period_frame, g=g)
        wp[W_AIRY] = 1.0
        wp[W_K] = wave.wavenumber_radm
        wp[W_OM] = wave.omega_rads
        wp[W_SHKH] = math.sinh(wave.wavenumber_radm * depth_m)
    elif wave_theory == "cnoidal":
        wave = solve_cnoidal(
            height_m, period_s, depth_m, current_ms=current_ms, period_frame=period_frame, celerity=celerity, g=g
        )
    else:
        raise ValueError(f"wave_theory must be 'cnoidal' or 'airy', not {wave_theory!r}")
    L = wave.wavelength_m
    xi = np.arange(M) * (L / M)
    eta, eta_xi, eta_xixi = surface(wave, xi)
    tab[0], tab[1], tab[2] = eta, eta_xi, eta_xixi
    roller = None
    if roller_c > 0:
        roller = roller_geometry(wave, roller_c, area_divisor=roller_area_divisor, a=roller_a, b=roller_b)
        tab[3] = roller_half_thickness(roller, xi, L)
    wp[W_HAS] = 1.0
    wp[W_H] = height_m
    wp[W_L] = L
    wp[W_C] = wave.celerity_ms
    wp[W_CE] = wave.celerity_earth_ms
    wp[W_ETAT] = wave.trough_m
    wp[W_HT] = depth_m + wave.trough_m
    s0, s1, s2 = undertow_coefficients(undertow_curvature)
    wp[W_S0], wp[W_S1], wp[W_S2] = s0, s1, s2
    # flux of the wave part (V switched off: W_VS = 0 here), then the roller extra
    q_total = volume_flux(wp, tab, include_current=False)
    wp_nr = wp.copy()
    q_wave = volume_flux(wp_nr, np.vstack([tab[:3], np.zeros((1, M))]), include_current=False)
    if undertow:
        wp[W_VS] = q_total / wp[W_HT]
    return Flow(wave, roller, float(current_ms), float(depth_m), float(period_s), q_wave, q_total - q_wave, wp, tab)


@njit(cache=True, nogil=True)
def field_point(wp, tab, x, z, t):
    """Flow at one point (compiled kernel).

    Parameters
    ----------
    wp : ndarray (19,)
        Packed parameters (see :class:`Flow`).
    tab : ndarray (4, M)
        Phase table.
    x, z, t : float
        Position (m, z above MWL) and time (s).

    Returns
    -------
    u, w : float
        Velocity, m/s (U + V + u~, with the roller inside it).
    ax, az : float
        Fluid acceleration -(1/rho) grad p_d, m/s**2.
    eta : float
        Free surface (non-breaking), m.
    top : float
        Top of the water-or-roller column, m (eta + eta_b inside the roller).
    """
    U = wp[W_U]
    if wp[W_HAS] == 0.0:
        return U, 0.0, 0.0, 0.0, 0.0, 0.0
    h = wp[W_DEPTH]
    L = wp[W_L]
    M = tab.shape[1]
    f = (x - wp[W_CE] * t) / L
    if not math.isfinite(f) or not math.isfinite(z):
        # a blown-up state: propagate NaN instead of indexing the table with garbage
        return math.nan, math.nan, math.nan, math.nan, math.nan, math.nan
    f -= math.floor(f)
    pos = f * M
    i = int(pos)
    if i >= M:
        i = M - 1
    wgt = pos - i
    i1 = i + 1
    if i1 == M:
        i1 = 0
    w0 = 1.0 - wgt
    eta = tab[0, i] * w0 + tab[0, i1] * wgt
    eta_x = tab[1, i] * w0 + tab[1, i1] * wgt
    eta_xx = tab[2, i] * w0 + tab[2, i1] * wgt
    eb = tab[3, i] * w0 + tab[3, i1] * wgt
    c0 = wp[W_C0]
    C = wp[W_C]
    zc = z if z > -h else -h
    zh = zc + h
    if wp[W_AIRY] == 0.0:
        u_cn = c0 * eta / h
        w = -c0 * zh * eta_x / h
        ax = (u_cn - C) * c0 * eta_x / h
        az = -(u_cn - C) * c0 * zh * eta_xx / h + c0 * c0 * zh * eta_x * eta_x / (h * h)
    else:
        k = wp[W_K]
        om = wp[W_OM]
        shkh = wp[W_SHKH]
        chz = math.cosh(k * zh) / shkh
        shz = math.sinh(k * zh) / shkh
        u_cn = om * eta * chz
        w = -om * eta_x * shz / k
        u_x = om * eta_x * chz
        u_z = om * eta * k * shz
        w_x = -om * eta_xx * shz / k
        w_z = -om * eta_x * chz
        ax = (u_cn - C) * u_x + w * u_z
        az = (u_cn - C) * w_x + w * w_z
    ut = u_cn
    top = eta
    if eb > 0.0:
        top = eta + eb
        if zc > eta - eb:
            r = (zc - eta + eb) / (2.0 * eb)
            if r > 1.0:
                r = 1.0
            ut = u_cn + (C - u_cn) * r
    v = 0.0
    if zc < wp[W_ETAT]:
        zeta = zh / wp[W_HT]
        v = -wp[W_VS] * (wp[W_S0] + wp[W_S1] * zeta + wp[W_S2] * zeta * zeta)
    return U + v + ut, w, ax, az, eta, top


@njit(cache=True, nogil=True)
def _evaluate(wp, tab, x, z, t, out):
    for k in range(x.size):
        r = field_point(wp, tab, x[k], z[k], t[k])
        for j in range(6):
            out[j, k] = r[j]


def evaluate(flow: Flow, x, z, t=0.0):
    """Vectorised flow field at points (numpy wrapper of :func:`field_point`).

    Parameters
    ----------
    flow : Flow
    x, z, t : array_like (broadcast together)
        Positions (m) and time (s).

    Returns
    -------
    dict of ndarray
        ``u, w`` (m/s), ``ax, az`` (m/s**2), ``eta, top`` (m).
    """
    x, z, t = np.broadcast_arrays(np.asarray(x, float), np.asarray(z, float), np.asarray(t, float))
    shape = x.shape
    out = np.empty((6, x.size))
    _evaluate(flow.wp, flow.tab, np.ascontiguousarray(x).ravel(), np.ascontiguousarray(z).ravel(),
              np.ascontiguousarray(t).ravel(), out)
    names = ("u", "w", "ax", "az", "eta", "top")
    return {n: out[i].reshape(shape) for i, n in enumerate(names)}


_GL_X, _GL_W = np.polynomial.legendre.leggauss(4)


@njit(cache=True, nogil=True)
def _column_flux(wp, tab):
    """<int_{-h}^{top} u dz> and <h + top> over one wavelength (top = eta + eta_b in the roller)."""
    gx, gw = _GL_X, _GL_W
    M = tab.shape[1]
    h = wp[W_DEPTH]
    L = wp[W_L]
    total = 0.0
    height = 0.0
    for i in range(M):
        xi = i * L / M
        eta = tab[0, i]
        eb = tab[3, i]
        # break points: bed, trough, roller bottom, surface, roller top
        top = eta + eb if eb > 0.0 else eta
        zr = eta - eb if eb > 0.0 else eta
        bps = np.empty(5)
        bps[0] = -h
        bps[1] = min(max(wp[W_ETAT], -h), eta)
        bps[2] = min(max(zr, -h), eta)
        bps[3] = eta
        bps[4] = top
        bps.sort()
        col = 0.0
        for p in range(4):
            a, b = bps[p], bps[p + 1]
            if b <= a:
                continue
            half = 0.5 * (b - a)
            mid = 0.5 * (b + a)
            for q in range(gx.size):
                zq = mid + half * gx[q]
                r = field_point(wp, tab, xi, zq, 0.0)
                col += gw[q] * half * r[0]
        total += col
        height += top + h
    return total / M, height / M


def volume_flux(wp, tab, *, include_current: bool = True) -> float:
    """Wave-averaged volume flux through a fixed section, m**2/s.

    ``<int_{-h}^{top} u dz>`` over one wavelength, ``top = eta + eta_b`` inside
    the roller and ``eta`` elsewhere (periodic trapezoid in xi, 4-point
    Gauss-Legendre on each piece in z, exact for the piecewise polynomial
    z-profiles).  With ``include_current=False`` the ``U`` part,
    ``U <h + top>``, is left out.  With the undertow on, the flux is
    ``U <h + top>``: U is the mean velocity of the water column (eq. 3).
    """
    q, height = _column_flux(wp, tab)
    if not include_current:
        q -= wp[W_U] * height
    return float(q)
