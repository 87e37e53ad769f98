"""ADCP profiles: the record structure, hydrostatics, surface and deployment masks, depth averaging.

Shared by the Nortek and CSV readers (:mod:`.nortek`, :mod:`.csv`): both end in
:func:`_finish`, which applies the masks and the depth average to east/north/up
velocities already in ENU.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pandas as pd

from driftproc.errors import InputError, ParseError

AQUADOPP_BEAM_ANGLE_DEG = 25.0
#: sea water density used to turn pressure into depth, kg m-3
RHO_SEAWATER = 1025.0
#: standard gravity, m s-2
G = 9.80665

NORTEK_SUFFIXES = (".hdr", ".sen", ".v1", ".v2", ".v3", ".a1", ".a2", ".a3", ".c1", ".c2", ".c3")


class AdcpHeaderError(ParseError):
    """An ADCP header lacks a field the reader needs, or a field cannot be parsed."""


# --------------------------------------------------------------------------------------
# data structure
# --------------------------------------------------------------------------------------
@dataclass
class AdcpProfiles:
    """Velocity profiles of one bottom-mounted ADCP and their depth average.

    Attributes
    ----------
    time : ndarray of datetime64[ns], shape (n,)
        UTC time of each record (centre of the averaging interval).
    u, v : ndarray, shape (n,)
        Depth-averaged eastward / northward velocity over the valid cells, m/s
        (true north once the declination is applied); NaN if too few cells.
    n_valid : ndarray of int, shape (n,)
        Valid cells per record.
    bin_distance_m : ndarray, shape (m,)
        Distance of each cell centre from the head along the instrument axis, m
        (NaN if unknown).
    u_bins, v_bins, w_bins : ndarray, shape (n, m)
        East, north, up velocity per cell, m/s; NaN where not valid (``w_bins``
        all NaN when the file has no vertical velocity).
    valid : ndarray of bool, shape (n, m)
        Cells used in the depth average.
    pressure_dbar : ndarray, shape (n,)
        Pressure minus ``pressure_offset_dbar``, dbar (NaN if not recorded).
    heading_deg, pitch_deg, roll_deg : ndarray, shape (n,)
        Attitude, degrees (heading magnetic, as recorded; NaN if not recorded).
    temperature_c : ndarray, shape (n,)
        Water temperature, degrees C (NaN if not recorded).
    amplitude_counts, correlation_pct : ndarray, shape (n, m, 3), or None
        Echo amplitude (counts) and correlation (%) of beams 1-3, when the
        export has ``.a1``-``.a3`` / ``.c1``-``.c3`` files.
    meta : dict
        Format, source files, header values, declination, trimming and in-air
        records found, time shift.
    """

    time: np.ndarray
    u: np.ndarray
    v: np.ndarray
    n_valid: np.ndarray
    bin_distance_m: np.ndarray
    u_bins: np.ndarray
    v_bins: np.ndarray
    w_bins: np.ndarray
    valid: np.ndarray
    pressure_dbar: np.ndarray
    heading_deg: np.ndarray
    pitch_deg: np.ndarray
    roll_deg: np.ndarray
    temperature_c: np.ndarray
    meta: dict = field(default_factory=dict)
    amplitude_counts: np.ndarray | None = None
    correlation_pct: np.ndarray | None = None

    def __len__(self) -> int:
        return int(self.time.shape[0])

    @property
    def time_s(self) -> np.ndarray:
        """Time as float seconds since 1970-01-01 UTC."""
        return self.time.astype("datetime64[ns]").astype(np.int64) / 1e9

    def to_frame(self) -> pd.DataFrame:
        """One row per record: time (UTC), u, v (m/s), n_valid, pressure_dbar."""
        return pd.DataFrame(
            {
                "time": pd.to_datetime(self.time).tz_localize("UTC"),
                "u": self.u,
                "v": self.v,
                "n_valid": self.n_valid,
                "pressure_dbar": self.pressure_dbar,
            }
        )


# --------------------------------------------------------------------------------------
# physics / geometry kernels
# --------------------------------------------------------------------------------------
def pressure_to_depth(p_dbar, *, rho_kg_m3: float = RHO_SEAWATER, g_m_s2: float = G):
    """Hydrostatic depth below the surface from gauge pressure.

    Parameters
    ----------
    p_dbar : array_like
        Pressure above atmospheric, dbar (1 dbar = 1e4 Pa).
    rho_kg_m3 : float
        Water density, kg m-3.
    g_m_s2 : float
        Gravity, m s-2.

    Returns
    -------
    ndarray
        Depth, m: ``p * 1e4 / (rho g)``.

    >>> round(float(pressure_to_depth(1.0)), 4)
    0.9948
    """
    return np.asarray(p_dbar, dtype=float) * 1e4 / (rho_kg_m3 * g_m_s2)



def surface_valid(
    bin_distance_m,
    depth_m,
    *,
    cell_size_m: float,
    beam_angle_deg: float = AQUADOPP_BEAM_ANGLE_DEG,
):
    """Cells entirely below the side-lobe-contaminated surface layer.

    Parameters
    ----------
    bin_distance_m : array_like, shape (m,)
        Cell-centre distance from the head, m.
    depth_m : array_like, shape (n,)
        Depth of the head below the surface, m (NaN: no trim, all cells valid).
    cell_size_m : float
        Cell size, m.
    beam_angle_deg : float
        Beam inclination from the instrument axis, degrees.

    Returns
    -------
    ndarray of bool, shape (n, m)
        ``r + cell_size / 2 <= D cos(theta)``.

    >>> surface_valid([0.2, 0.3, 0.4], [0.45], cell_size_m=0.1).tolist()
    [[True, True, False]]
    """
    r = np.asarray(bin_distance_m, dtype=float)[None, :]
    d = np.asarray(depth_m, dtype=float)[:, None]
    limit = d * np.cos(np.deg2rad(beam_angle_deg))
    ok = (r + 0.5 * float(cell_size_m)) <= limit + 1e-9
    return np.where(np.isfinite(d), ok, True)


def deployment_interval(pressure_dbar, *, min_pressure_dbar: float, edge_records: int = 0):
    """First and last record of the submerged interval (in-air records outside).

    Parameters
    ----------
    pressure_dbar : array_like, shape (n,)
        Gauge pressure, dbar.
    min_pressure_dbar : float
        A record with at least this pressure is submerged.
    edge_records : int
        Submerged records also dropped at each end of the interval.

    Returns
    -------
    (i0, i1) : tuple of int
        Records ``i0 .. i1`` (inclusive) are kept.

    Raises
    ------
    ParseError
        No record is submerged, or nothing is left after dropping edge records.

    >>> deployment_interval([0.1, 0.2, 3.0, 0.3, 3.1, 0.1], min_pressure_dbar=1.0)
    (2, 4)
    """
    p = np.asarray(pressure_dbar, dtype=float)
    sub = np.flatnonzero(p >= float(min_pressure_dbar))
    if sub.size == 0:
        mx = np.nanmax(p) if np.any(np.isfinite(p)) else float("nan")
        raise ParseError(
            f"the ADCP was never submerged: highest pressure {mx:.3f} dbar is below "
            f"min_pressure_dbar = {min_pressure_dbar:g} dbar"
        )
    i0, i1 = int(sub[0]) + int(edge_records), int(sub[-1]) - int(edge_records)
    if i1 < i0:
        raise ParseError(
            f"only {sub[-1] - sub[0] + 1} submerged ADCP records, fewer than 2 x edge_records = "
            f"{2 * int(edge_records)}"
        )
    return i0, i1


def depth_average(u_bins, v_bins, valid, *, min_valid_cells: int = 1):
    """Mean of the valid cells of each record.

    Parameters
    ----------
    u_bins, v_bins : array_like, shape (n, m)
        Cell velocities, m/s.
    valid : array_like of bool, shape (n, m)
        Cells to use (non-finite cells are never used).
    min_valid_cells : int
        Records with fewer valid cells get NaN.

    Returns
    -------
    u, v : ndarray, shape (n,)
        Depth-averaged velocity, m/s.
    n_valid : ndarray of int, shape (n,)

    >>> u, v, k = depth_average([[1.0, 3.0, 9.0]], [[0.0, 2.0, 0.0]], [[True, True, False]])
    >>> float(u[0]), float(v[0]), int(k[0])
    (2.0, 1.0, 2)
    """
    u = np.asarray(u_bins, dtype=float)
    v = np.asarray(v_bins, dtype=float)
    ok = np.asarray(valid, dtype=bool) & np.isfinite(u) & np.isfinite(v)
    k = ok.sum(axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        um = np.where(ok, u, 0.0).sum(axis=1) / k
        vm = np.where(ok, v, 0.0).sum(axis=1) / k
    bad = k < max(int(min_valid_cells), 1)
    um[bad] = np.nan
    vm[bad] = np.nan
    return um, vm, k.astype(np.int64)



def _parse_times(values) -> np.ndarray:
    t = pd.to_datetime(pd.Series(values), utc=True)
    return t.dt.tz_convert("UTC").dt.tz_localize(None).to_numpy().astype("datetime64[ns]")


def _apply_bad_intervals(time: np.ndarray, bad_intervals) -> np.ndarray:
    """Boolean mask of records inside any [start, end] interval (UTC)."""
    bad = np.zeros(time.shape[0], dtype=bool)
    for iv in bad_intervals or ():
        if len(iv) != 2:
            raise ValueError(f"a bad interval needs a start and an end, got {iv!r}")
        a, b = _parse_times(list(iv))
        bad |= (time >= a) & (time <= b)
    return bad



def _iso(t) -> str:
    return str(np.datetime_as_string(np.datetime64(t, "s"))) + "Z"


def _finish(
    *, time, east, north, up, bin_distance_m, cell_size_m, pressure, heading, pitch, roll,
    temperature, down, extra_valid, beam_angle_deg, min_pressure_dbar, edge_records,
    min_valid_cells, bad_intervals, drop_in_air, meta, amplitude=None, correlation=None,
) -> AdcpProfiles:
    """Common tail of both readers: in-air records, surface trim, bad periods, depth average."""
    n = time.shape[0]
    order = np.argsort(time, kind="stable")
    if np.any(order != np.arange(n)):
        arrays = [east, north, up, extra_valid]
        east, north, up, extra_valid = (a[order] for a in arrays)
        amplitude = None if amplitude is None else amplitude[order]
        correlation = None if correlation is None else correlation[order]
        time, pressure, heading, pitch, roll, temperature, down = (
            a[order] for a in (time, pressure, heading, pitch, roll, temperature, down)
        )
    keep = np.ones(n, dtype=bool)
    in_air = {"before": {"n": 0}, "after": {"n": 0}, "min_pressure_dbar": float(min_pressure_dbar)}
    if np.any(np.isfinite(pressure)):
        i0, i1 = deployment_interval(pressure, min_pressure_dbar=min_pressure_dbar, edge_records=edge_records)
        # report the in-air records proper (outside the submerged interval) and the edges separately
        sub = np.flatnonzero(pressure >= float(min_pressure_dbar))
        a0, a1 = int(sub[0]), int(sub[-1])
        if a0 > 0:
            in_air["before"] = {"n": a0, "start": _iso(time[0]), "end": _iso(time[a0 - 1])}
        if a1 < n - 1:
            in_air["after"] = {"n": n - 1 - a1, "start": _iso(time[a1 + 1]), "end": _iso(time[-1])}
        in_air["edge_records_dropped"] = int((i0 - a0) + (a1 - i1))
        in_air["deployed"] = {"start": _iso(time[i0]), "end": _iso(time[i1])}
        keep[:i0] = False
        keep[i1 + 1:] = False
        depth = np.where(down, np.nan, pressure_to_depth(pressure))
        surf = surface_valid(bin_distance_m, depth, cell_size_m=cell_size_m, beam_angle_deg=beam_angle_deg)
        meta["surface_trim"] = bool(np.all(np.isfinite(bin_distance_m)))
        if not meta["surface_trim"]:
            surf = np.ones_like(surf)
    else:
        surf = np.ones(east.shape, dtype=bool)
        meta["surface_trim"] = False
        in_air["note"] = "no pressure: in-air records not detected"
    bad = _apply_bad_intervals(time, bad_intervals)
    valid = surf & extra_valid & ~bad[:, None] & np.isfinite(east) & np.isfinite(north)
    if drop_in_air:
        sel = keep
    else:
        sel = np.ones(n, dtype=bool)
        valid &= keep[:, None]
    meta["in_air"] = in_air
    meta["n_bad_interval_records"] = int(np.count_nonzero(bad & keep))
    meta["min_valid_cells"] = int(min_valid_cells)

    valid = valid[sel]
    e, nn, w = east[sel], north[sel], up[sel]
    u, v, k = depth_average(e, nn, valid, min_valid_cells=min_valid_cells)
    nanify = lambda a: np.where(valid, a, np.nan)  # noqa: E731
    meta["n_records"] = int(np.count_nonzero(sel))
    meta["n_depth_averaged"] = int(np.count_nonzero(np.isfinite(u)))
    if meta["n_records"]:
        meta["time_range"] = [_iso(time[sel][0]), _iso(time[sel][-1])]
    return AdcpProfiles(
        time=time[sel],
        u=u,
        v=v,
        n_valid=k,
        bin_distance_m=np.asarray(bin_distance_m, dtype=float),
        u_bins=nanify(e),
        v_bins=nanify(nn),
        w_bins=nanify(w),
        valid=valid,
        pressure_dbar=pressure[sel],
        heading_deg=heading[sel],
        pitch_deg=pitch[sel],
        roll_deg=roll[sel],
        temperature_c=temperature[sel],
        meta=meta,
        amplitude_counts=None if amplitude is None else amplitude[sel],
        correlation_pct=None if correlation is None else correlation[sel],
    )



# --------------------------------------------------------------------------------------
# dispatch
# --------------------------------------------------------------------------------------
def concat_profiles(parts: Sequence[AdcpProfiles]) -> AdcpProfiles:
    """Join records of the same instrument (same cells) into one, sorted by time.

    Raises
    ------
    InputError
        The parts have different cell geometry.
    """
    if len(parts) == 1:
        return parts[0]
    if not parts:
        raise ValueError("no ADCP records to join")
    d0 = parts[0].bin_distance_m
    for p in parts[1:]:
        if p.bin_distance_m.shape != d0.shape or not np.allclose(p.bin_distance_m, d0, equal_nan=True):
            raise InputError(
                "ADCP files have different cells ("
                + ", ".join(str(q.meta.get("source", ["?"])[0]) for q in parts)
                + "); validate them one at a time"
            )
    cat = lambda name: np.concatenate([getattr(p, name) for p in parts])  # noqa: E731
    t = cat("time")
    order = np.argsort(t, kind="stable")
    names = [
        "time", "u", "v", "n_valid", "u_bins", "v_bins", "w_bins", "valid", "pressure_dbar",
        "heading_deg", "pitch_deg", "roll_deg", "temperature_c",
    ]
    out: dict[str, Any] = {k: cat(k)[order] for k in names}
    for k in ("amplitude_counts", "correlation_pct"):
        out[k] = None if any(getattr(p, k) is None for p in parts) else cat(k)[order]
    meta = dict(parts[0].meta)
    meta["source"] = [s for p in parts for s in p.meta.get("source", [])]
    meta["parts"] = [p.meta for p in parts]
    meta["n_records"] = int(t.size)
    meta["n_depth_averaged"] = int(np.count_nonzero(np.isfinite(out["u"])))
    return AdcpProfiles(bin_distance_m=d0, meta=meta, **out)

