"""First-order (KdV-level) cnoidal waves, solved through m1 = 1 - m.

The paper (Johnson & Pattiaratchi 2004, section 3.1) takes the wave
kinematics and pressure gradients from "first-order cnoidal wave theory
(Isobe, 1985)".  We use the standard first-order (Wiegel/CEM/ACES) form with
the mean depth ``h`` and zero Eulerian mean velocity below trough:

* Ursell relation (KdV travelling wave):  ``H L**2 / h**3 = 16/3 m K(m)**2``
* celerity ``C = c0 (1 + eps C1)``, ``C1 = (2 - m - 3 E/K) / (2 m)``,
  ``c0 = sqrt(g h)``, ``eps = H/h`` (or ``C**2 = g h (1 + 2 eps C1)``)
* surface ``eta = eta_t + H cn**2(2 K xi / L | m)``, crest at ``xi = 0``,
  trough ``eta_t = H (m1 - E/K) / m`` so that ``<eta> = 0`` (MWL datum)
* depth-uniform velocity ``u = c0 eta / h``, ``w = -c0 (z + h) eta_xi / h``

``m`` is carried as its complement ``m1 = 1 - m`` and the root is found in
``log(m1)``: in the paper's Table 1 sweep ``m1`` reaches ``3e-17``, which
cannot be represented as ``m`` in double precision.  Every call of
:func:`scipy.special.ellipj` goes through :func:`jacobi_reduced`, which
reduces the argument to ``[-K, K)`` first (scipy returns ``cn(2K) = -2`` for
``m1 = 1e-10`` otherwise).

Current and period
------------------
The whole wave field moves with the depth- and wave-averaged current ``U``
(Galilean construction): fields are functions of ``xi = x - C_E t`` with the
earth-frame speed ``C_E = C + U``.  With ``period_frame="absolute"`` (the
default) ``T`` is the period seen by a fixed observer, so ``L = (C + U) T``:
an onshore current makes a longer wave with longer troughs and shorter crests,
which is the paper's third source of drifter error (section 3.3).  With
``period_frame="intrinsic"`` ``L = C T`` and the problem is exactly invariant
under ``x' = x - U t``.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np
from scipy import optimize, special

__all__ = [
    "CnoidalWave",
    "AiryWave",
    "solve_cnoidal",
    "solve_airy",
    "jacobi_reduced",
    "surface",
    "velocity",
    "acceleration",
    "mean_eta_squared",
    "front_mwl_crossing",
]

G_DEFAULT = 9.81

_LOG_M1_MIN = math.log(1e-300)


@dataclass(frozen=True)
class CnoidalWave:
    """A solved first-order cnoidal wave (all lengths m, speeds m/s).

    Attributes
    ----------
    height_m, period_s, depth_m : float
        Input H, T and the mean depth h.
    current_ms : float
        Depth- and wave-averaged current U the wave rides on (positive onshore).
    period_frame : str
        ``"absolute"`` (T measured by a fixed observer, L = (C + U) T) or
        ``"intrinsic"`` (L = C T).
    m1 : float
        Complementary elliptic parameter 1 - m (may be far below 1e-16).
    m : float
        Elliptic parameter (rounds to 1.0 when m1 < 1.1e-16).
    K, E : float
        Complete elliptic integrals K(m), E(m).
    wavelength_m : float
        L.
    celerity_ms : float
        Intrinsic phase speed C (relative to the current).
    celerity_earth_ms : float
        C_E = C + U, the speed at which the wave form moves over the bed.
    crest_m, trough_m : float
        eta_c and eta_t relative to mean water level.
    b0 : float
        <eta**2>/H**2 (closed form, ACES "E0").
    volume_flux_m2s : float
        Wave volume flux above trough, Q_w = c0 b0 H**2 / h (exact for this field).
    ursell : float
        H L**2 / h**3.
    g : float
        Gravity, m/s**2.
    """

    height_m: float
    period_s: float
    depth_m: float
    current_ms: float
    period_frame: str
    celerity_form: str
    m1: float
    m: float
    K: float
    E: float
    wavelength_m: float
    celerity_ms: float
    celerity_earth_ms: float
    crest_m: float
    trough_m: float
    b0: float
    volume_flux_m2s: float
    ursell: float
    g: float

    @property
    def c0(self) -> float:
        """Shallow-water speed sqrt(g h), m/s."""
        return math.sqrt(self.g * self.depth_m)

    @property
    def kappa(self) -> float:
        """D theta / d xi = 2 K / L, 1/m."""
        return 2.0 * self.K / self.wavelength_m

    def to_dict(self) -> dict:
        """Plain dict of every attribute (for JSON output)."""
        d = asdict(self)
        d["c0_ms"] = self.c0
        return d


def _c1(m: float, m1: float, K: float, E: float) -> float:
    """First-order celerity coefficient C1 = (2 - m - 3E/K)/(2m) = (1 + 2 lam - 3 mu)/2."""
    return (1.0 + m1 - 3.0 * E / K) / (2.0 * m)


def _celerity_factor(eps: float, c1: float, form: str) -> float:
    if form == "linear":
        return 1.0 + eps * c1
    # "sqrt": C**2 = g h (1 + 2 eps C1)
    # signed square root: continuous through zero, so it can bracket the solver
    arg = 1.0 + 2.0 * eps * c1
    return math.copysign(math.sqrt(abs(arg)), arg)


def _elliptic(m1: float) -> tuple[float, float, float]:
    m = 1.0 - m1
    K = float(special.ellipkm1(m1))
    E = float(special.ellipe(m))
    return m, K, E


def solve_cnoidal(
    height_m: float,
    period_s: float,
    depth_m: float,
    *,
    current_ms: float = 0.0,
    period_frame: str = "absolute",
    celerity: str = "linear",
    g: float = G_DEFAULT,
) -> CnoidalWave:
    """Solve the first-order cnoidal wave for (H, T, h) in terms of m1 = 1 - m.

    The unknown is ``p = ln(m1)`` and the residual is the Ursell relation
    ``16/3 m K**2 - eps (L/h)**2`` with ``L = (C(m) + U) T`` (absolute period)
    or ``L = C(m) T`` (intrinsic); it is solved with :func:`scipy.optimize.brentq`
    on ``[ln 1e-300, ln m1_max]`` where ``m1_max`` keeps ``1 + eps C1 > 0``.

    Parameters
    ----------
    height_m : float
        Wave height H, m (> 0).
    period_s : float
        Wave period T, s (> 0).
    depth_m : float
        Mean water depth h, m (> 0).
    current_ms : float, optional
        Depth- and wave-averaged current U, m/s, positive in the direction of
        wave travel (onshore).
    period_frame : {"absolute", "intrinsic"}
        Whether T is measured by a fixed observer (default) or moving with U.
    celerity : {"linear", "sqrt"}
        ``C = c0 (1 + eps C1)`` (default) or ``C = c0 sqrt(1 + 2 eps C1)``.
    g : float
        Gravity, m/s**2.

    Returns
    -------
    CnoidalWave

    Raises
    ------
    ValueError
        Non-positive inputs, or a wave too short for cnoidal theory (no root).

    Examples
    --------
    >>> w = solve_cnoidal(1.0, 5.0, 1.0 / 0.6)
    >>> round(w.wavelength_m / w.depth_m, 2), round(w.celerity_ms / w.c0, 4)
    (13.33, 1.0989)
    """
    H, T, h = float(height_m), float(period_s), float(depth_m)
    U = float(current_ms)
    if not (H > 0 and T > 0 and h > 0) or not all(map(math.isfinite, (H, T, h, U))):
        raise ValueError(
            f"cnoidal wave needs height, period and depth > 0 (got H={H!r} m, T={T!r} s, h={h!r} m)"
        )
    if period_frame not in ("absolute", "intrinsic"):
        raise ValueError(f"period_frame must be 'absolute' or 'intrinsic', not {period_frame!r}")
    if celerity not in ("linear", "sqrt"):
        raise ValueError(f"celerity must be 'linear' or 'sqrt', not {celerity!r}")
    eps = H / h
    c0 = math.sqrt(g * h)
    u_frame = U if period_frame == "absolute" else 0.0

    def factor(m1: float) -> float:
        m, K, E = _elliptic(m1)
        return _celerity_factor(eps, _c1(m, m1, K, E), celerity)

    # upper bracket: largest m1 (<= 0.999) where the celerity factor stays >= 0.05
    m1_hi = 0.999
    if not factor(m1_hi) >= 0.05:
        lo, hi = math.log(1e-12), math.log(m1_hi)
        if not factor(math.exp(lo)) >= 0.05:
            raise ValueError(f"no cnoidal solution: celerity factor negative (H/h = {eps:.3g})")
        p_hi = optimize.brentq(lambda p: factor(math.exp(p)) - 0.05, lo, hi, xtol=1e-12)
        m1_hi = math.exp(p_hi)

    def resid(p: float) -> float:
        m1 = math.exp(p)
        m, K, E = _elliptic(m1)
        C = c0 * _celerity_factor(eps, _c1(m, m1, K, E), celerity)
        L = (C + u_frame) * T
        return 16.0 / 3.0 * m * K * K - eps * (L / h) ** 2

    # Scan ln(m1) upwards from 1e-300: the physical root is the first sign change
    # (+ to -); a spurious one can follow where the celerity factor collapses.
    p_top = math.log(m1_hi)
    grid = np.concatenate(
        [np.linspace(_LOG_M1_MIN, -40.0, 40, endpoint=False), np.linspace(-40.0, p_top, 400)]
    )
    r = np.array([resid(p) for p in grid])
    change = np.nonzero((r[:-1] > 0) & (r[1:] <= 0))[0]
    if not np.isfinite(r[0]) or r[0] <= 0 or change.size == 0:
        raise ValueError(
            f"no first-order cnoidal solution for H={H:g} m, T={T:g} s, h={h:g} m, U={U:g} m/s "
            "(wave too short, or the current reverses the wave)"
        )
    a_, b_ = grid[change[0]], grid[change[0] + 1]
    p = optimize.brentq(resid, a_, b_, xtol=1e-14, rtol=4 * np.finfo(float).eps, maxiter=400)
    m1 = math.exp(p)
    m, K, E = _elliptic(m1)
    C = c0 * _celerity_factor(eps, _c1(m, m1, K, E), celerity)
    L = (C + u_frame) * T
    lam, mu = m1 / m, E / (m * K)
    trough = H * (lam - mu)
    b0 = (-lam + 2 * mu + 4 * lam * mu - lam * lam - 3 * mu * mu) / 3.0
    return CnoidalWave(
        height_m=H,
        period_s=T,
        depth_m=h,
        current_ms=U,
        period_frame=period_frame,
        celerity_form=celerity,
        m1=m1,
        m=m,
        K=K,
        E=E,
        wavelength_m=L,
        celerity_ms=C,
        celerity_earth_ms=C + U,
        crest_m=trough + H,
        trough_m=trough,
        b0=b0,
        volume_flux_m2s=c0 * b0 * H * H / h,
        ursell=H * L * L / h**3,
        g=g,
    )


def jacobi_reduced(theta, m: float, K: float):
    """Jacobi sn, cn, dn of ``theta`` with the argument reduced to ``[-K, K)``.

    ``cn**2``, ``sn*cn*dn`` and every field of the wave have period ``2K`` in
    ``theta``; the reduction ``u = mod(theta + K, 2K) - K`` keeps
    :func:`scipy.special.ellipj` in its accurate range (without it, scipy 1.17
    gives ``cn(2K) = -2`` at ``m1 = 1e-10``).  The sign of ``sn`` and ``cn``
    after reduction corresponds to a shift by a multiple of 2K, which leaves all
    products used here unchanged.

    Parameters
    ----------
    theta : array_like
        Elliptic argument (dimensionless).
    m : float
        Parameter m.
    K : float
        K(m), computed from m1 with :func:`scipy.special.ellipkm1`.

    Returns
    -------
    sn, cn, dn : ndarray

    Examples
    --------
    >>> from scipy.special import ellipkm1
    >>> K = float(ellipkm1(1e-10))
    >>> sn, cn, dn = jacobi_reduced(2 * K, 1 - 1e-10, K)
    >>> round(float(cn) ** 2, 9)
    1.0
    """
    u = np.mod(np.asarray(theta, dtype=float) + K, 2.0 * K) - K
    sn, cn, dn, _ = special.ellipj(u, m)
    return sn, cn, dn


def surface(wave: CnoidalWave, xi):
    """Surface elevation and its xi-derivatives at phase position ``xi``.

    ``eta = eta_t + H y``, ``y = cn**2(kap xi)``, ``kap = 2K/L``;
    ``eta_xi = -2 H kap sn cn dn``;
    ``eta_xixi = H kap**2 [2 m1 - 4 (1 - 2m) y - 6 m y**2]``.

    Parameters
    ----------
    wave : CnoidalWave
    xi : array_like
        ``x - C_E t``, m (crest at 0, periodic with L).

    Returns
    -------
    eta : ndarray, m (relative to MWL)
    eta_xi : ndarray, dimensionless
    eta_xixi : ndarray, 1/m
    """
    if isinstance(wave, AiryWave):
        return wave.surface(xi)
    kap = wave.kappa
    sn, cn, dn = jacobi_reduced(kap * np.asarray(xi, dtype=float), wave.m, wave.K)
    y = cn * cn
    H = wave.height_m
    eta = wave.trough_m + H * y
    eta_xi = -2.0 * H * kap * sn * cn * dn
    # 1 - 2m written as (2 m1 - 1) to keep precision when m rounds to 1
    eta_xixi = H * kap * kap * (2.0 * wave.m1 - 4.0 * (2.0 * wave.m1 - 1.0) * y - 6.0 * wave.m * y * y)
    return eta, eta_xi, eta_xixi


def velocity(wave: CnoidalWave, xi, z):
    """Wave-orbital velocity (depth-uniform first-order kinematics), m/s.

    ``u~ = c0 eta / h`` and ``w~ = -c0 (z + h) eta_xi / h`` (continuity holds
    exactly; ``w~(-h) = 0``; the Eulerian mean of ``u~`` below trough is 0).
    The current U is not included.

    Parameters
    ----------
    wave : CnoidalWave
    xi, z : array_like
        Phase position (m) and elevation above MWL (m).

    Returns
    -------
    u, w : ndarray, m/s
    """
    eta, eta_xi, _ = surface(wave, xi)
    h, c0 = wave.depth_m, wave.c0
    z = np.asarray(z, dtype=float)
    return c0 * eta / h + 0.0 * z, -c0 * (z + h) * eta_xi / h


def acceleration(wave: CnoidalWave, xi, z):
    """Fluid acceleration ``-(1/rho) grad p_d`` from the Euler equations, m/s**2.

    In the frame moving with the current, every field is a function of
    ``xi``; with ``d/dt = -C d/dxi`` and the depth-uniform field:
    ``a_x = (u~ - C) c0 eta_xi / h`` and
    ``a_z = -(u~ - C) c0 (z + h) eta_xixi / h + c0**2 (z + h) eta_xi**2 / h**2``.
    This is the Froude-Krylov acceleration used for eqs. 16-17 of the paper.

    Parameters
    ----------
    wave : CnoidalWave
    xi, z : array_like

    Returns
    -------
    ax, az : ndarray, m/s**2
    """
    eta, eta_xi, eta_xixi = surface(wave, xi)
    h, c0, C = wave.depth_m, wave.c0, wave.celerity_ms
    z = np.asarray(z, dtype=float)
    u = c0 * eta / h
    ax = (u - C) * c0 * eta_xi / h + 0.0 * z
    az = -(u - C) * c0 * (z + h) * eta_xixi / h + c0 * c0 * (z + h) * eta_xi**2 / (h * h)
    return ax, az


def mean_eta_squared(wave: CnoidalWave, n: int = 8192) -> float:
    """<eta**2> over one wavelength by the periodic trapezoid rule, m**2."""
    xi = (np.arange(n) / n - 0.5) * wave.wavelength_m
    eta, _, _ = surface(wave, xi)
    return float(np.mean(eta * eta))


def front_mwl_crossing(wave: CnoidalWave) -> float:
    """Distance xi0 > 0 from the crest to the mean-water-level crossing on the front face, m.

    Solves ``cn**2(kap xi0) = -eta_t / H`` for ``0 < kap xi0 < K`` (``L/4`` for an Airy wave).
    """
    if isinstance(wave, AiryWave):
        return wave.wavelength_m / 4.0
    target = -wave.trough_m / wave.height_m
    f = lambda th: float(jacobi_reduced(th, wave.m, wave.K)[1] ** 2) - target  # noqa: E731
    th = optimize.brentq(f, 0.0, wave.K, xtol=1e-13)
    return th / wave.kappa


@dataclass(frozen=True)
class AiryWave:
    """A linear (Airy) wave, for tests and comparisons (lengths m, speeds m/s).

    ``eta = (H/2) cos(k xi)``, ``u = omega eta cosh(k (z+h)) / sinh(k h)``,
    ``w = -(omega/k) eta_xi sinh(k (z+h)) / sinh(k h)`` with the intrinsic
    ``omega**2 = g k tanh(k h)``.  Attributes mirror :class:`CnoidalWave`
    where they apply.
    """

    height_m: float
    period_s: float
    depth_m: float
    current_ms: float
    period_frame: str
    wavenumber_radm: float
    omega_rads: float
    wavelength_m: float
    celerity_ms: float
    celerity_earth_ms: float
    crest_m: float
    trough_m: float
    g: float

    @property
    def c0(self) -> float:
        """Shallow-water speed sqrt(g h), m/s."""
        return math.sqrt(self.g * self.depth_m)

    def surface(self, xi):
        """Eta (m), eta_xi, eta_xixi (1/m) at ``xi`` (m)."""
        k, a = self.wavenumber_radm, self.height_m / 2.0
        xi = np.asarray(xi, dtype=float)
        c, s_ = np.cos(k * xi), np.sin(k * xi)
        return a * c, -a * k * s_, -a * k * k * c

    def stokes_drift(self, z):
        """Linear Stokes drift ``(pi H / L)**2 C cosh(2k(z+h)) / (2 sinh**2 kh)`` at elevation z, m/s."""
        k, h = self.wavenumber_radm, self.depth_m
        z = np.asarray(z, dtype=float)
        return (math.pi * self.height_m / self.wavelength_m) ** 2 * self.celerity_ms * np.cosh(
            2 * k * (z + h)) / (2 * math.sinh(k * h) ** 2)

    def to_dict(self) -> dict:
        """Plain dict of every attribute."""
        return asdict(self)


def solve_airy(height_m: float, period_s: float, depth_m: float, *, current_ms: float = 0.0,
               period_frame: str = "absolute", g: float = G_DEFAULT) -> AiryWave:
    """Linear wave for (H, T, h, U): ``omega_r(k) + k U = 2 pi / T`` (absolute period) or ``omega_r = 2 pi / T``.

    Examples
    --------
    >>> w = solve_airy(0.02, 2.0, 1.0)
    >>> round(w.wavenumber_radm * w.depth_m, 3)
    1.205
    """
    H, T, h, U = float(height_m), float(period_s), float(depth_m), float(current_ms)
    if not (H > 0 and T > 0 and h > 0) or not all(map(math.isfinite, (H, T, h, U))):
        raise ValueError(f"Airy wave needs height, period and depth > 0 (got H={H!r}, T={T!r}, h={h!r})")
    if period_frame not in ("absolute", "intrinsic"):
        raise ValueError(f"period_frame must be 'absolute' or 'intrinsic', not {period_frame!r}")
    u_frame = U if period_frame == "absolute" else 0.0
    om_a = 2 * math.pi / T
    f = lambda k: math.sqrt(g * k * math.tanh(k * h)) + k * u_frame - om_a  # noqa: E731
    k_hi = 1.0
    while f(k_hi) < 0:
        k_hi *= 2.0
        if k_hi > 1e8:
            raise ValueError("no Airy solution (the current blocks the wave)")
    k = optimize.brentq(f, 1e-12, k_hi, xtol=1e-15, rtol=4 * np.finfo(float).eps)
    om = math.sqrt(g * k * math.tanh(k * h))
    C = om / k
    return AiryWave(H, T, h, U, period_frame, k, om, 2 * math.pi / k, C, C + U, H / 2, -H / 2, g)
