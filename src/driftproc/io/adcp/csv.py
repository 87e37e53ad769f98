"""The generic CSV ADCP reader (one row per record, one column per cell and component)."""

from __future__ import annotations

import os
import re
from collections.abc import Iterable, Sequence
from pathlib import Path

import numpy as np
import pandas as pd

from driftproc.errors import InputError, ParseError
from driftproc.io.adcp.profiles import AQUADOPP_BEAM_ANGLE_DEG, AdcpProfiles, _finish, _parse_times

# --------------------------------------------------------------------------------------
# generic CSV
# --------------------------------------------------------------------------------------
_DIST_COLS = ("distance", "distance_m", "z", "z_m", "range", "range_m", "bin_distance_m")
_DEPTH_COLS = ("depth", "depth_m")
_PRESSURE_COLS = ("pressure", "pressure_dbar", "p", "p_dbar")


def read_adcp_csv(
    path: str | os.PathLike,
    *,
    time_col: str = "time",
    east_prefix: str = "u_",
    north_prefix: str = "v_",
    up_prefix: str = "w_",
    bin_distance_m: Sequence[float] | None = None,
    blanking_m: float | None = None,
    cell_size_m: float | None = None,
    declination_deg: float = 0.0,
    beam_angle_deg: float = AQUADOPP_BEAM_ANGLE_DEG,
    min_pressure_dbar: float = 1.0,
    edge_records: int = 1,
    pressure_offset_dbar: float = 0.0,
    min_valid_cells: int = 1,
    time_offset_s: float = 0.0,
    bad_intervals: Iterable = (),
    drop_in_air: bool = True,
) -> AdcpProfiles:
    """Read ADCP profiles from a CSV (wide or long table) and depth-average them.

    Parameters
    ----------
    path : path
        The CSV file.
    time_col : str
        Time column (ISO 8601; naive times are UTC).
    east_prefix, north_prefix, up_prefix : str
        Wide format: per-cell columns ``<prefix><k>``, ``k = 1..n``.
    bin_distance_m : sequence of float, optional
        Wide format: cell-centre distance from the head of cells ``1..n``, m.
    blanking_m, cell_size_m : float, optional
        Wide format without ``bin_distance_m``: cell ``k`` is at
        ``blanking + k * cell_size`` (Nortek's convention), m.  ``cell_size_m``
        is also the cell size of the surface trim (long format: the spacing of
        the distances).
    declination_deg : float
        Rotation applied to (u, v), degrees clockwise (0 for true-north data).
    beam_angle_deg, min_pressure_dbar, edge_records, pressure_offset_dbar, \
min_valid_cells, time_offset_s, bad_intervals, drop_in_air
        As in :func:`read_nortek` (in-air detection and surface trim need a
        pressure column).

    Returns
    -------
    AdcpProfiles

    Raises
    ------
    InputError
        Missing file, no time column, or neither wide nor long columns found.
    """
    path = Path(path)
    try:
        df = pd.read_csv(path, comment="#")
    except FileNotFoundError:
        raise InputError(f"{path}: no such file") from None
    except pd.errors.EmptyDataError:
        raise ParseError(f"{path}: empty file") from None
    except (ValueError, pd.errors.ParserError) as e:
        raise ParseError(f"{path}: cannot parse CSV ({e})") from None
    df.columns = [str(c).strip() for c in df.columns]
    lower = {c.lower(): c for c in df.columns}
    if time_col not in df.columns and time_col.lower() not in lower:
        raise InputError(f"{path}: no '{time_col}' column (columns: {', '.join(df.columns)})")
    tcol = time_col if time_col in df.columns else lower[time_col.lower()]
    try:
        t_all = _parse_times(df[tcol])
    except (ValueError, TypeError) as e:
        raise ParseError(f"{path}: cannot parse the '{tcol}' column as times ({e})") from None
    pcol = next((lower[c] for c in _PRESSURE_COLS if c in lower), None)

    def _cells(prefix: str) -> dict[int, str]:
        rx = re.compile(rf"^{re.escape(prefix)}(\d+)$", re.I)
        return {int(m.group(1)): c for c in df.columns if (m := rx.match(c))}

    ue, vn, wu = _cells(east_prefix), _cells(north_prefix), _cells(up_prefix)
    long_u = next((lower[c] for c in ("u", "east", "u_east") if c in lower), None)
    long_v = next((lower[c] for c in ("v", "north", "v_north") if c in lower), None)
    dcol = next((lower[c] for c in _DIST_COLS if c in lower), None)
    depcol = next((lower[c] for c in _DEPTH_COLS if c in lower), None)

    if ue and vn:
        fmt = "csv-wide"
        if sorted(ue) != sorted(vn):
            raise InputError(
                f"{path}: east columns {east_prefix}k and north columns {north_prefix}k cover "
                f"different cells ({sorted(ue)} vs {sorted(vn)})"
            )
        ks = sorted(ue)
        time = t_all
        E = df[[ue[k] for k in ks]].to_numpy(float)
        N = df[[vn[k] for k in ks]].to_numpy(float)
        W = df[[wu[k] for k in ks]].to_numpy(float) if sorted(wu) == ks else np.full(E.shape, np.nan)
        P = df[pcol].to_numpy(float) if pcol else np.full(len(df), np.nan)
        if bin_distance_m is not None:
            dist = np.asarray(bin_distance_m, dtype=float)
            if dist.shape != (len(ks),):
                raise ValueError(f"bin_distance_m has {dist.size} values for {len(ks)} cells")
        elif blanking_m is not None and cell_size_m is not None:
            dist = float(blanking_m) + float(cell_size_m) * np.asarray(ks, dtype=float)
        else:
            dist = np.full(len(ks), np.nan)
        csize = float(cell_size_m) if cell_size_m is not None else (
            float(np.median(np.diff(dist))) if len(ks) > 1 and np.all(np.isfinite(dist)) else np.nan
        )
    elif long_u and long_v and (dcol or depcol):
        fmt = "csv-long"
        zc = dcol or depcol
        tk, tcodes = np.unique(t_all, return_inverse=True)
        zvals = df[zc].to_numpy(float)
        zk, zcodes = np.unique(zvals, return_inverse=True)
        if dcol is None:  # depth below surface: deepest first = nearest the (bottom) head
            zk_order = np.argsort(-zk)
            rank = np.empty_like(zk_order)
            rank[zk_order] = np.arange(zk.size)
            zcodes = rank[zcodes]
            zk = zk[zk_order]
        shape = (tk.size, zk.size)
        E = np.full(shape, np.nan)
        N = np.full(shape, np.nan)
        W = np.full(shape, np.nan)
        dup = pd.DataFrame({"t": tcodes, "z": zcodes}).duplicated().to_numpy()
        if dup.any():
            raise InputError(f"{path}: {int(dup.sum())} repeated (time, {zc}) rows in the long table")
        E[tcodes, zcodes] = df[long_u].to_numpy(float)
        N[tcodes, zcodes] = df[long_v].to_numpy(float)
        wcol = lower.get("w")
        if wcol:
            W[tcodes, zcodes] = df[wcol].to_numpy(float)
        time = tk
        if pcol:
            P = pd.Series(df[pcol].to_numpy(float)).groupby(tcodes).mean().to_numpy()
        else:
            P = np.full(tk.size, np.nan)
        if dcol is not None:
            dist = zk.astype(float)
            csize = float(cell_size_m) if cell_size_m is not None else (
                float(np.median(np.diff(dist))) if zk.size > 1 else np.nan
            )
        else:
            dist = np.full(zk.size, np.nan)  # depth below surface: no surface trim needed
            csize = np.nan
    else:
        raise InputError(
            f"{path}: not an ADCP table: need per-cell columns {east_prefix}1.. and "
            f"{north_prefix}1.. (wide), or u, v and one of "
            f"{', '.join(_DIST_COLS + _DEPTH_COLS)} (long)"
        )

    d = np.deg2rad(float(declination_deg))
    E, N = E * np.cos(d) + N * np.sin(d), -E * np.sin(d) + N * np.cos(d)
    time = time + np.timedelta64(int(round(float(time_offset_s) * 1e9)), "ns")
    nt = time.shape[0]
    P = P - float(pressure_offset_dbar)
    if not np.isfinite(csize):
        dist = np.full(dist.shape, np.nan)
    meta = {
        "format": fmt,
        "source": [str(path)],
        "n_records_file": int(nt),
        "n_cells": int(E.shape[1]),
        "cell_size_m": None if not np.isfinite(csize) else csize,
        "declination_deg": float(declination_deg),
        "beam_angle_deg": float(beam_angle_deg),
        "time_shift_s": float(time_offset_s),
        "coordinate_system": "ENU",
    }
    nanv = np.full(nt, np.nan)
    return _finish(
        time=time, east=E, north=N, up=W, bin_distance_m=dist,
        cell_size_m=csize if np.isfinite(csize) else 0.0,
        pressure=P, heading=nanv, pitch=nanv.copy(), roll=nanv.copy(), temperature=nanv.copy(),
        down=np.zeros(nt, dtype=bool), extra_valid=np.ones(E.shape, dtype=bool),
        beam_angle_deg=beam_angle_deg, min_pressure_dbar=min_pressure_dbar,
        edge_records=edge_records, min_valid_cells=min_valid_cells,
        bad_intervals=bad_intervals, drop_in_air=drop_in_air, meta=meta,
    )


