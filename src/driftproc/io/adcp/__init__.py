"""ADCP readers for drifter validation: Nortek Aquadopp ASCII exports and generic CSV.

Both readers return an :class:`AdcpProfiles`: per-cell east/north/up velocities
(NaN where a cell is not valid), the depth average of the valid cells, the
sensor series and a ``meta`` dict that says what was done.  Johnson &
Pattiaratchi (2004, section 5) compare drifters with the *depth-averaged*
velocity of a Nortek Aquadopp sampling 0.1 m cells at 1 Hz.

Nortek Aquadopp / AquaPro ASCII export
--------------------------------------
The export (Nortek "AquaPro"/"Storm" ASCII conversion) is a set of files sharing
one stem: ``.hdr`` (setup, hardware and head configuration, the cell table and
the column layout of every data file), ``.sen`` (one line per profile: month,
day, year -- US order --, hour, minute, second, error and status codes, battery,
sound speed, heading, pitch, roll, pressure, temperature, ...), ``.v1``-``.v3``
(one line per profile, one column per cell, m/s, in the header's coordinate
system), and, if exported, amplitudes ``.a1``-``.a3`` (counts) and correlations
``.c1``-``.c3`` (%).

Coordinate transformation (Nortek's ``transform.m``)
---------------------------------------------------
Nortek documents the transformation in its ``Transform.m`` script ("Nortek
Coordinate Transformations", nortek-as.com forum attachment
*coordinate-transformation*; a copy is kept in lkilcher/dolfyn
``refs/Transform.m`` and USGS-CMG/stglib implements the same in
``stglib/aqd/aqdutils.py``).  With ``T`` the 3x3 beam-to-XYZ matrix of the
``.hdr`` ("Transformation matrix")::

    if down-looking (status bit 0 == 1):  T[1, :] = -T[1, :];  T[2, :] = -T[2, :]
    hh = (heading - 90) deg;  pp = pitch;  rr = roll
    H = [[ cos hh, sin hh, 0],
         [-sin hh, cos hh, 0],
         [      0,      0, 1]]
    P = [[cos pp, -sin pp sin rr, -cos rr sin pp],
         [     0,         cos rr,         -sin rr],
         [sin pp,  sin rr cos pp,  cos pp cos rr]]
    R = H @ P @ T
    enu = R @ beam                     # BEAM -> ENU
    enu = R @ inv(T_orig) @ xyz        # XYZ  -> ENU (T_orig: the header matrix, unflipped)

The heading is magnetic; the magnetic declination (degrees, east positive) is
added to it, which is the same as rotating ENU velocities clockwise by the
declination (stglib's ``magvar_correct``).  ENU exports get that rotation.

Orientation: the header states it only in some exports ("Orientation"); the
status code of every ``.sen`` record carries it in bit 0 (0 up, 1 down; the
export writes the status byte as 8 binary digits, most significant first, so
bit 0 is the *last* digit).  ``orientation="auto"`` uses the header when it
states one, otherwise each record's status bit.

Time stamps mark the *start* of the averaging interval; like stglib
(``utils.shift_time(ds, AQDAverageInterval / 2)``) the reader moves them to the
centre of the interval, then adds ``time_offset_s`` (clock error or time zone;
drifter times are UTC).

Cells above the surface and side-lobe margin
--------------------------------------------
For an up-looking head at depth ``D`` below the surface (``D = (p - p_offset)
* 1e4 / (rho g)`` m, ``p`` in dbar, ``rho = 1025 kg m-3``), the side lobes of a
beam inclined at ``theta`` (25 degrees for an Aquadopp) reach the surface
when the main lobe has reached ``D cos theta``; a cell is kept only if its whole
extent lies below that::

    r_cell + cell_size / 2 <= D cos(theta)

(stglib's ``trim_method = "water level sl"``: the bin is trimmed "if any part of
bin or side lobe is out of water").  No surface trim is done for down-looking
records (their cells point at the bed).

In-air records
--------------
A record is *submerged* when ``p - p_offset >= min_pressure_dbar``.  The
deployment is the interval from the first to the last submerged record;
records before and after it are in air (on deck before deployment, after
recovery) and are dropped, together with ``edge_records`` submerged records at
each end of the interval (the instrument may be mid-placement or mid-recovery
during them).  Records inside the interval are kept even when the pressure dips
below the threshold (a low tide); their cells are removed by the surface trim.

Generic CSV
-----------
*Wide*: a ``time`` column and per-cell east/north columns ``u_1 .. u_n`` and
``v_1 .. v_n`` (prefixes configurable), optionally ``w_1 .. w_n`` and a
``pressure`` column (dbar); the cell distances from the head come from
``bin_distance_m`` or ``blanking_m`` and ``cell_size_m``.  *Long*: columns
``time``, ``u``, ``v`` and one of ``distance`` / ``distance_m`` / ``z`` (m above
the head, surface-trimmed like the Nortek cells if a pressure is given) or
``depth`` / ``depth_m`` (m below the surface, no trim), optionally ``w`` and
``pressure``.  Velocities are east/north; a non-zero ``declination_deg`` rotates
them (set it to 0 for files already referenced to true north).

Depth average
-------------
The arithmetic mean of the valid cells (equal cell sizes), per record; NaN when
fewer than ``min_valid_cells`` cells are valid.  It averages over the measured
part of the water column: the blanking distance next to the head and the
side-lobe layer at the surface are not measured.
"""

from __future__ import annotations

import os
from pathlib import Path

from driftproc.errors import InputError
from driftproc.io.adcp.csv import read_adcp_csv
from driftproc.io.adcp.nortek import NortekHeader, _nortek_stem, read_nortek, read_nortek_header
from driftproc.io.adcp.profiles import (
    AQUADOPP_BEAM_ANGLE_DEG,
    NORTEK_SUFFIXES,
    AdcpHeaderError,
    AdcpProfiles,
    concat_profiles,
    deployment_interval,
    depth_average,
    pressure_to_depth,
    surface_valid,
)
from driftproc.io.adcp.rotation import nortek_rotation, nortek_to_enu

__all__ = [
    "AdcpHeaderError",
    "NortekHeader",
    "AdcpProfiles",
    "AQUADOPP_BEAM_ANGLE_DEG",
    "read_nortek_header",
    "read_nortek",
    "read_adcp_csv",
    "read_adcp",
    "nortek_rotation",
    "nortek_to_enu",
    "deployment_interval",
    "surface_valid",
    "depth_average",
    "pressure_to_depth",
    "concat_profiles",
]



def read_adcp(paths, **kwargs) -> AdcpProfiles:
    """Read one ADCP record from files in either format.

    Parameters
    ----------
    paths : path or sequence of paths
        Nortek export files (any of ``.hdr``/``.sen``/``.v1``.., or the stem;
        files sharing a stem are one export) and/or ``.csv`` files.  Several
        exports/files of the same instrument are joined in time.
    **kwargs
        Passed to :func:`read_nortek` / :func:`read_adcp_csv` (each takes the
        options that apply to it).

    Returns
    -------
    AdcpProfiles
    """
    if isinstance(paths, (str, os.PathLike)):
        paths = [paths]
    nortek_kw = {
        "declination_deg", "orientation", "beam_angle_deg", "min_pressure_dbar", "edge_records",
        "pressure_offset_dbar", "min_valid_cells", "min_correlation_pct", "time_offset_s",
        "center_time", "bad_intervals", "drop_in_air",
    }
    csv_kw = {
        "time_col", "east_prefix", "north_prefix", "up_prefix", "bin_distance_m", "blanking_m",
        "cell_size_m", "declination_deg", "beam_angle_deg", "min_pressure_dbar", "edge_records",
        "pressure_offset_dbar", "min_valid_cells", "time_offset_s", "bad_intervals", "drop_in_air",
    }
    unknown = set(kwargs) - nortek_kw - csv_kw
    if unknown:
        raise TypeError(f"read_adcp got unknown options: {', '.join(sorted(unknown))}")
    parts: list[AdcpProfiles] = []
    seen: set[Path] = set()
    for p in paths:
        p = Path(p)
        if p.suffix.lower() in (".csv", ".txt", ".tsv") and p.suffix.lower() not in NORTEK_SUFFIXES:
            parts.append(read_adcp_csv(p, **{k: v for k, v in kwargs.items() if k in csv_kw}))
            continue
        stem = _nortek_stem(p)
        if stem in seen:
            continue
        seen.add(stem)
        if not stem.with_suffix(".hdr").exists() and not p.exists():
            raise InputError(f"{p}: no such file")
        if not stem.with_suffix(".hdr").exists():
            raise InputError(
                f"{p}: not a CSV and no Nortek header {stem.with_suffix('.hdr').name} next to it"
            )
        parts.append(read_nortek(stem, **{k: v for k, v in kwargs.items() if k in nortek_kw}))
    if not parts:
        raise InputError("no ADCP file given")
    return concat_profiles(parts)
