"""The drifter assembly as connected rigid bodies (paper section 3.2, eqs. 13-28).

Elements (receiver; 0-3 parachutes; a small weight) are rigid bodies in the
vertical x-z plane, each discretised into ``n`` control points along its axis.
Each element has its own axis angle ``theta`` (counter-clockwise from +x; a
hanging element has ``theta = pi/2``) and the axis unit vector
``a = (cos theta, sin theta)`` points from its lower end to its upper end.

Forces at a control point j (applied only where the point is wet; a smooth wet
fraction ``f_j`` in [0, 1] compares the point's vertical extent with the surface):

* pressure (eqs. 16-17): Froude-Krylov ``rho V_j f_j a_f`` with the local fluid
  acceleration ``a_f = -(1/rho) grad p_d`` and ``V_j = pi d_j**2 / 4 ds``;
* buoyancy (eqs. 20-21), receiver only: ``rho g V_j f_j`` upwards below eta;
* drag (eqs. 18-19, 23-24):
  ``D_x = rho Cdx (u - U_j)|u - U_j|``, ``D_z = rho Cdz (w - W_j)|w - W_j|``
  with ``Cdx = Cd_perp |sin theta| + Cd_par |cos theta|`` and
  ``Cdz = Cd_perp |cos theta| + Cd_par |sin theta|``; ``Cd_par`` switches between
  the open and closed value by the sign of the axial relative velocity
  (eq. 22): a parachute is open when it moves relative to the water towards
  its mouth.  A rotation-invariant alternative
  (``F = rho [Cd_par D_a |D_a| a + Cd_perp D_n |D_n| n]``) is available.
* gravity (eq. 25) at the centre of gravity; for elements without explicit
  buoyancy it is the submerged weight ``(m - rho V) g`` (the parachutes are
  "assumed to be neutrally buoyant", so it is 0 for them);
* tether tension (eqs. 26-28) between the lower end of element e and the upper
  end of element e+1: ``T = E ((s - L)/L)**3`` for ``s > L``, else 0.

What the drag coefficients are per (decision)
---------------------------------------------
The paper gives ``Cd_perp = 0.001`` and ``Cd_par = 0.002`` for both elements,
and ``Cd_par`` closed ``0.002 / 0.001`` for the receiver / parachutes.  As
dimensionless coefficients these would make drag negligible; they make sense
as dimensional coefficients per control point (``C_j = C_D A_ref / (2 n)``,
m**2): the receiver broadside gives ``0.5 * 1.2 * 0.032 / 10 = 0.002``.  We
take them as per control point for the paper's (unknown) n, assumed 10, and
store the element totals ``10 x`` the printed values (m**2), spread over the
element's ``n`` points (perpendicular in proportion to the local diameter,
axial uniformly), so that results do not depend on ``n``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields, replace
from pathlib import Path

import numpy as np
from numba import njit

from driftproc.config import load_config
from driftproc.errors import ConfigError

__all__ = [
    "ElementSpec",
    "AssemblySpec",
    "PackedAssembly",
    "load_assembly",
    "pack_assembly",
    "assembly_depth",
    "tether_tension",
    "drag_coefficients",
    "initial_state",
    "MAX_SLOTS",
]

MAX_SLOTS = 5  # receiver, 3 parachutes, weight

# ep columns
E_ACTIVE, E_MASS, E_INERTIA, E_NPTS, E_STOP, E_SBOT, E_GNET, E_BUOY, E_MOUTH = range(9)
NE = 9
# cp columns
P_S, P_VOL, P_CPERP, P_COPEN, P_CCLOSED, P_DS, P_D = range(7)
NC = 7


@dataclass(frozen=True)
class ElementSpec:
    """One rigid element of the assembly.

    Attributes
    ----------
    name : str
    shape : {"cylinder", "cone"}
        A solid cylinder, or a cone with its mouth (diameter ``diameter_m``) at
        the upper end and apex at the lower end (parachute).
    length_m, diameter_m : float
        Axial length and (mouth) diameter, m.
    mass_kg : float or None
        Mass, kg.  None: neutrally buoyant (mass = rho x displaced volume).
    freeboard_m : float or None
        Receiver only: if given, the mass is set so that the receiver alone
        floats upright with this length above still water (paper: 2 cm).
    cg_offset_m : float
        Cylinders: centre of gravity below the geometric centre, m (a receiver
        needs a low CG to float upright).
    n_points : int
        Control points along the axis.
    drag_perp_m2, drag_par_open_m2, drag_par_closed_m2 : float
        Element-total dimensional drag coefficients, m**2 (force =
        rho C v|v|), perpendicular to the axis and along it (open / closed).
    buoyant : bool
        Explicit buoyancy below the surface (eqs. 20-21) -- receiver only in
        the paper; other elements get their submerged weight as gravity.
    mouth : {"top", "bottom", "none"}
        Which end is the open mouth (decides open / closed axial drag).
    """

    name: str
    shape: str = "cylinder"
    length_m: float = 0.32
    diameter_m: float = 0.10
    mass_kg: float | None = None
    freeboard_m: float | None = None
    cg_offset_m: float = 0.0
    n_points: int = 10
    drag_perp_m2: float = 0.01
    drag_par_open_m2: float = 0.02
    drag_par_closed_m2: float = 0.02
    buoyant: bool = False
    mouth: str = "none"

    def volume_m3(self) -> float:
        """Displaced volume, m**3."""
        r = self.diameter_m / 2
        if self.shape == "cone":
            return math.pi * r * r * self.length_m / 3.0
        return math.pi * r * r * self.length_m


def _default_receiver() -> ElementSpec:
    return ElementSpec(
        name="receiver", shape="cylinder", length_m=0.32, diameter_m=0.10, freeboard_m=0.02,
        cg_offset_m=0.04, n_points=10, drag_perp_m2=0.01, drag_par_open_m2=0.02,
        drag_par_closed_m2=0.02, buoyant=True, mouth="none",
    )


def _default_parachute() -> ElementSpec:
    return ElementSpec(
        name="parachute", shape="cone", length_m=0.20, diameter_m=0.20, mass_kg=None,
        n_points=10, drag_perp_m2=0.01, drag_par_open_m2=0.02, drag_par_closed_m2=0.01,
        buoyant=False, mouth="top",
    )


def _default_weight() -> ElementSpec:
    return ElementSpec(
        name="weight", shape="cylinder", length_m=0.04, diameter_m=0.02, mass_kg=0.10,
        n_points=2, drag_perp_m2=0.0004, drag_par_open_m2=0.0002, drag_par_closed_m2=0.0002,
        buoyant=False, mouth="none",
    )


@dataclass(frozen=True)
class AssemblySpec:
    """The drifter assembly and the constants of the body model.

    Attributes
    ----------
    receiver, parachute, weight : ElementSpec
    tether_m : float
        Rest length of every tether (receiver-parachute, parachute-parachute,
        last element-weight), m.
    tether_e_n : float
        Tether elasticity constant E of eqs. 26-27, N (paper: 10,000).
    weight_with_no_parachutes : bool
        Whether a receiver without parachutes still carries the weight
        (paper Fig. 6: "a receiver unit alone" -- default False).
    drag_form : {"paper", "invariant"}
        Eqs. 18-24 as printed, or the rotation-invariant axial/normal split.
    rho : float
        Water density, kg/m**3.
    g : float
        Gravity, m/s**2.
    """

    receiver: ElementSpec = field(default_factory=_default_receiver)
    parachute: ElementSpec = field(default_factory=_default_parachute)
    weight: ElementSpec = field(default_factory=_default_weight)
    tether_m: float = 0.10
    tether_e_n: float = 1.0e4
    weight_with_no_parachutes: bool = False
    drag_form: str = "paper"
    rho: float = 1025.0
    g: float = 9.81

    def elements(self, n_parachutes: int) -> list[ElementSpec]:
        """Elements from the top, for ``n_parachutes`` parachutes."""
        if not 0 <= n_parachutes <= MAX_SLOTS - 2:
            raise ValueError(f"number of parachutes must be 0-3, not {n_parachutes!r}")
        els = [self.receiver] + [self.parachute] * n_parachutes
        if n_parachutes > 0 or self.weight_with_no_parachutes:
            els.append(self.weight)
        return els

    def receiver_mass_kg(self) -> float:
        """Receiver mass (from its freeboard if given), kg."""
        r = self.receiver
        if r.freeboard_m is not None:
            area = math.pi * r.diameter_m**2 / 4
            return self.rho * area * (r.length_m - r.freeboard_m)
        if r.mass_kg is None:
            return self.rho * r.volume_m3()
        return r.mass_kg

    def mass_kg(self, el: ElementSpec) -> float:
        """Mass of an element, kg."""
        if el is self.receiver:
            return self.receiver_mass_kg()
        return self.rho * el.volume_m3() if el.mass_kg is None else el.mass_kg


_ELEMENT_KEYS = {f.name for f in fields(ElementSpec)} - {"name"}
_TOP_KEYS = {"tether_m", "tether_e_n", "weight_with_no_parachutes", "drag_form", "rho", "g"}


def load_assembly(path: str | Path | None = None, overrides: dict | None = None) -> AssemblySpec:
    """Read an assembly TOML file (see ``configs/assembly.toml``).

    Tables ``[receiver]``, ``[parachute]``, ``[weight]`` override the element
    defaults; ``[assembly]`` holds the tether, drag-form and water constants.
    Other top-level tables (``[flow]``, ``[numerics]``) are for
    :mod:`driftproc.sim.sweep` and are ignored here.  ``mass_kg = "neutral"``
    means neutrally buoyant.

    Raises
    ------
    ConfigError
        Unreadable file, unknown key or bad value.
    """
    cfg: dict = load_config(path, "assembly")
    if overrides:
        cfg = {**cfg, **overrides}
    spec = AssemblySpec()
    kw: dict = {}
    for name in ("receiver", "parachute", "weight"):
        table = dict(cfg.get(name, {}))
        bad = set(table) - _ELEMENT_KEYS
        if bad:
            raise ConfigError(f"{path}: unknown key(s) {sorted(bad)} in [{name}]; known: {sorted(_ELEMENT_KEYS)}")
        if table.get("mass_kg") == "neutral":
            table["mass_kg"] = None
        try:
            kw[name] = replace(getattr(spec, name), **table)
        except TypeError as e:  # pragma: no cover - replace() rejects nothing else
            raise ConfigError(f"{path}: [{name}]: {e}") from None
        _check_element(kw[name], path)
    top = dict(cfg.get("assembly", {}))
    bad = set(top) - _TOP_KEYS
    if bad:
        raise ConfigError(f"{path}: unknown key(s) {sorted(bad)} in [assembly]; known: {sorted(_TOP_KEYS)}")
    if top.get("drag_form", "paper") not in ("paper", "invariant"):
        raise ConfigError(f"{path}: [assembly] drag_form must be 'paper' or 'invariant'")
    return replace(spec, **kw, **top)


def _check_element(el: ElementSpec, path) -> None:
    where = f"{path}: [{el.name}]"
    if el.shape not in ("cylinder", "cone"):
        raise ConfigError(f"{where} shape must be 'cylinder' or 'cone', not {el.shape!r}")
    if el.mouth not in ("top", "bottom", "none"):
        raise ConfigError(f"{where} mouth must be 'top', 'bottom' or 'none', not {el.mouth!r}")
    for k in ("length_m", "diameter_m"):
        if not getattr(el, k) > 0:
            raise ConfigError(f"{where} {k} must be > 0, not {getattr(el, k)!r}")
    if not (isinstance(el.n_points, int) and el.n_points >= 1):
        raise ConfigError(f"{where} n_points must be an integer >= 1, not {el.n_points!r}")
    for k in ("drag_perp_m2", "drag_par_open_m2", "drag_par_closed_m2"):
        if getattr(el, k) < 0:
            raise ConfigError(f"{where} {k} must be >= 0")
    if el.mass_kg is not None and not el.mass_kg > 0:
        raise ConfigError(f"{where} mass_kg must be > 0 or 'neutral'")


@dataclass
class PackedAssembly:
    """Arrays of one assembly for the compiled integrator.

    Attributes
    ----------
    ep : ndarray (5, 9)
        Per-slot element scalars (active, mass, inertia, n points, s_top,
        s_bottom, net gravity force, buoyant flag, mouth sign).
    cp : ndarray (5, n_max, 7)
        Per control point: offset s from the CG along the axis (m), volume
        (m**3), perpendicular / open / closed drag coefficient (m**2),
        segment length (m), diameter (m).
    tl : ndarray (4,)
        Tether rest lengths (0 = no tether) between slot i and i+1, m.
    names : list of str
    n_elements : int
    """

    ep: np.ndarray
    cp: np.ndarray
    tl: np.ndarray
    names: list
    n_elements: int


def _element_arrays(spec: AssemblySpec, el: ElementSpec, n_max: int):
    n = el.n_points
    l, D = el.length_m, el.diameter_m  # noqa: E741 - element length l as in the paper
    mass = spec.mass_kg(el)
    if el.shape == "cone":
        s_bot, s_top = -0.75 * l, 0.25 * l  # CG of a solid cone is l/4 from its base (mouth, top)
        inertia = mass * (3.0 * (D / 2) ** 2 / 20.0 + 3.0 * l * l / 80.0)
    else:
        s_bot, s_top = -l / 2 + el.cg_offset_m, l / 2 + el.cg_offset_m
        inertia = mass * (l * l / 12.0 + D * D / 16.0 + el.cg_offset_m**2)
    ds = l / n
    s = s_bot + (np.arange(n) + 0.5) * ds
    if el.shape == "cone":
        d = D * (s - s_bot) / l
    else:
        d = np.full(n, D)
    vol = math.pi * d * d / 4.0 * ds
    cp = np.zeros((n_max, NC))
    cp[:n, P_S] = s
    cp[:n, P_VOL] = vol
    cp[:n, P_CPERP] = el.drag_perp_m2 * d / d.sum()
    cp[:n, P_COPEN] = el.drag_par_open_m2 / n
    cp[:n, P_CCLOSED] = el.drag_par_closed_m2 / n
    cp[:n, P_DS] = ds
    cp[:n, P_D] = d
    ep = np.zeros(NE)
    ep[E_ACTIVE] = 1.0
    ep[E_MASS] = mass
    ep[E_INERTIA] = inertia
    ep[E_NPTS] = n
    ep[E_STOP] = s_top
    ep[E_SBOT] = s_bot
    if el.buoyant:
        ep[E_GNET] = mass * spec.g
    else:
        ep[E_GNET] = (mass - spec.rho * el.volume_m3()) * spec.g
    ep[E_BUOY] = 1.0 if el.buoyant else 0.0
    ep[E_MOUTH] = {"top": 1.0, "bottom": -1.0, "none": 0.0}[el.mouth]
    return ep, cp


def pack_assembly(spec: AssemblySpec, n_parachutes: int, n_max: int | None = None) -> PackedAssembly:
    """Pack an assembly with ``n_parachutes`` parachutes into kernel arrays.

    Examples
    --------
    >>> pa = pack_assembly(AssemblySpec(), 2)
    >>> pa.names, pa.n_elements
    (['receiver', 'parachute1', 'parachute2', 'weight'], 4)
    """
    els = spec.elements(n_parachutes)
    if n_max is None:
        n_max = max(max(e.n_points for e in (spec.receiver, spec.parachute, spec.weight)), 1)
    ep = np.zeros((MAX_SLOTS, NE))
    cp = np.zeros((MAX_SLOTS, n_max, NC))
    tl = np.zeros(MAX_SLOTS - 1)
    names = []
    k = 0
    for i, el in enumerate(els):
        ep[i], cp[i] = _element_arrays(spec, el, n_max)
        if el is spec.parachute:
            k += 1
            names.append(f"parachute{k}")
        else:
            names.append(el.name)
        if i > 0:
            tl[i - 1] = spec.tether_m
    return PackedAssembly(ep, cp, tl, names, len(els))


def assembly_depth(spec: AssemblySpec, n_parachutes: int) -> float:
    """Depth below still water of the lowest point of the hanging assembly, m.

    The receiver's draft in still water (from its freeboard, loaded by the
    submerged weight of the elements below), plus tethers and elements.
    Table 1 skips assemblies deeper than the water depth.
    """
    els = spec.elements(n_parachutes)
    return _receiver_draft(spec, els) + sum(e.length_m for e in els[1:]) + spec.tether_m * (len(els) - 1)


def _receiver_draft(spec: AssemblySpec, els) -> float:
    r = spec.receiver
    area = math.pi * r.diameter_m**2 / 4
    load = spec.receiver_mass_kg() * spec.g
    for e in els[1:]:
        load += (spec.mass_kg(e) - spec.rho * e.volume_m3()) * spec.g
    draft = load / (spec.rho * spec.g * area)
    if draft >= r.length_m:
        raise ValueError(f"the assembly sinks: receiver draft {draft:.3f} m >= its length {r.length_m} m")
    return draft


def initial_state(spec: AssemblySpec, pa: PackedAssembly, *, x0_m: float, surface_m: float,
                  velocity=None) -> np.ndarray:
    """Hanging initial state (5, 6) = [X, Z, theta, U_e, W_e, H_e] per slot.

    The receiver floats upright at its equilibrium draft below ``surface_m``;
    the other elements hang vertically below, each tether stretched to its
    static strain ``((load / E) ** (1/3))`` so that still water is an exact
    equilibrium.  ``velocity(x, z) -> (u, w)`` sets the initial element
    velocities (default: at rest).
    """
    n = pa.n_elements
    y = np.zeros((MAX_SLOTS, 6))
    r = spec.receiver
    area = math.pi * r.diameter_m**2 / 4
    gnet_below = pa.ep[1:n, E_GNET].sum()
    draft = (pa.ep[0, E_MASS] * spec.g + gnet_below) / (spec.rho * spec.g * area)
    if draft >= r.length_m:
        raise ValueError(f"the assembly sinks: receiver draft {draft:.3f} m >= its length {r.length_m} m")
    z_bottom_r = surface_m - draft
    y[0, 0] = x0_m
    y[0, 1] = z_bottom_r - pa.ep[0, E_SBOT]
    y[:, 2] = math.pi / 2
    z_att = z_bottom_r
    for i in range(1, n):
        load = pa.ep[i:n, E_GNET].sum()
        strain = (load / spec.tether_e_n) ** (1.0 / 3.0) if load > 0 else 0.0
        z_top = z_att - pa.tl[i - 1] * (1.0 + strain)
        y[i, 0] = x0_m
        y[i, 1] = z_top - pa.ep[i, E_STOP]
        z_att = y[i, 1] + pa.ep[i, E_SBOT]
    if velocity is not None:
        for i in range(n):
            u, w = velocity(y[i, 0], y[i, 1])
            y[i, 3], y[i, 4] = u, w
    return y


@njit(cache=True, nogil=True)
def tether_tension(s, rest_m, e_n):
    """Tether tension (eqs. 26-27), N: ``E ((s - L)/L)**3`` if ``s > L``, else 0.

    Examples
    --------
    >>> tether_tension(0.09, 0.1, 1e4), round(tether_tension(0.11, 0.1, 1e4), 6)
    (0.0, 10.0)
    """
    if s <= rest_m or rest_m <= 0.0:
        return 0.0
    eps = (s - rest_m) / rest_m
    return e_n * eps * eps * eps


@njit(cache=True, nogil=True)
def drag_coefficients(theta, c_perp, c_par):
    """Orientation-dependent drag coefficients (eqs. 23-24), same units as inputs.

    ``Cdx = Cd_perp |sin theta| + Cd_par |cos theta|``,
    ``Cdz = Cd_perp |cos theta| + Cd_par |sin theta|``.

    Examples
    --------
    >>> import math
    >>> [round(c, 12) for c in drag_coefficients(math.pi / 2, 0.001, 0.002)]
    [0.001, 0.002]
    """
    sa = abs(math.sin(theta))
    ca = abs(math.cos(theta))
    return c_perp * sa + c_par * ca, c_perp * ca + c_par * sa
