"""The one place where driftproc's table columns, dtypes, units and QC flags are defined.

Every stage file is a long table, one row per drifter and epoch, sorted by
``(drifter, time)``.  Stages add columns; they never rename or redefine one.

QC flags
--------
``flag`` is a bit mask (``uint32``): a fix may have several reasons.  Each
reason is either *rejecting* (the fix is kept in the table but not used
downstream: its ``rejected`` column is true) or *advisory* (noted only).
Which reasons reject is configurable (``[ingest] reject = [...]``); the
defaults are :data:`DEFAULT_REJECT`.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass

import numpy as np

from driftproc.stages.registry import STAGES as _STAGE_TABLE

__all__ = [
    "Column",
    "COLUMNS",
    "Flag",
    "FLAG_DESCRIPTIONS",
    "DEFAULT_REJECT",
    "FixQuality",
    "FIX_QUALITY_NAMES",
    "STAGES",
    "units_for",
    "flag_names",
    "flags_from_names",
    "KNOT_MS",
]

#: one knot in m/s (exact, 1852 m / 3600 s)
KNOT_MS = 1852.0 / 3600.0


@dataclass(frozen=True)
class Column:
    """Definition of one column: its dtype, unit and meaning."""

    name: str
    dtype: str
    unit: str
    description: str


_C = Column
#: every column driftproc writes, in the order stages add them
COLUMNS: dict[str, Column] = {
    c.name: c
    for c in [
        # --- ingest -----------------------------------------------------------
        _C("drifter", "string", "", "drifter identifier (file stem unless mapped in the config)"),
        _C("time", "timestamp[ns, UTC]", "UTC", "epoch time of the fix"),
        _C("lat", "float64", "degree_north", "WGS84 latitude"),
        _C("lon", "float64", "degree_east", "WGS84 longitude"),
        _C("alt", "float64", "m", "antenna altitude above mean sea level (GGA), NaN if not given"),
        _C("fix_quality", "int8", "", "fix quality code, see FixQuality (-1 unknown)"),
        _C("hdop", "float32", "1", "horizontal dilution of precision, NaN if not given"),
        _C("n_sats", "int16", "1", "satellites used in the fix, -1 if not given"),
        _C("h_acc", "float32", "m", "receiver's horizontal accuracy estimate (UBX hAcc, GST), NaN if not given"),
        _C("sog", "float32", "m s-1", "receiver speed over ground (RMC/UBX), NaN if not given"),
        _C("cog", "float32", "degree", "receiver course over ground, clockwise from true north, NaN if not given"),
        _C("easting", "float64", "m", "UTM easting in the deployment's zone (see CRS in metadata)"),
        _C("northing", "float64", "m", "UTM northing in the deployment's zone"),
        _C("x", "float64", "m", "local frame: cross-shore distance, positive onshore"),
        _C("y", "float64", "m", "local frame: longshore distance, 90 degrees anticlockwise of x"),
        _C("flag", "uint32", "", "QC bit mask, see Flag"),
        _C("rejected", "bool", "", "true when a rejecting QC flag is set: the fix is not used downstream"),
        _C("source", "string", "", "input file name the fix came from"),
        # --- gaps -------------------------------------------------------------
        _C("segment", "int32", "", "continuous segment number within the drifter (-1: not in any segment)"),
        _C("interpolated", "bool", "", "true where the position was filled across a short gap"),
        # --- surfing ----------------------------------------------------------
        _C("surfing", "bool", "", "true where the sample lies inside a detected surfing event"),
        # --- filter -----------------------------------------------------------
        _C("easting_raw", "float64", "m", "easting before low-pass filtering"),
        _C("northing_raw", "float64", "m", "northing before low-pass filtering"),
        _C("x_raw", "float64", "m", "x before low-pass filtering"),
        _C("y_raw", "float64", "m", "y before low-pass filtering"),
        _C("edge", "bool", "", "true within the filter's settling time of a segment end"),
        # --- velocity ---------------------------------------------------------
        _C("u", "float64", "m s-1", "eastward velocity (paper eq. 34)"),
        _C("v", "float64", "m s-1", "northward velocity (paper eq. 34)"),
        _C("ax", "float64", "m s-2", "eastward acceleration (paper eq. 42)"),
        _C("ay", "float64", "m s-2", "northward acceleration (paper eq. 42)"),
        _C("speed", "float64", "m s-1", "horizontal speed sqrt(u^2 + v^2)"),
        _C("u_cross", "float64", "m s-1", "cross-shore velocity, positive onshore (local frame)"),
        _C("u_long", "float64", "m s-1", "longshore velocity (local frame)"),
        _C("u_err", "float64", "m s-1", "1-sigma eastward velocity uncertainty from a noise report"),
        _C("v_err", "float64", "m s-1", "1-sigma northward velocity uncertainty from a noise report"),
    ]
}
del _C


def units_for(columns) -> dict[str, str]:
    """Units of the given column names (unknown columns get an empty unit)."""
    return {c: (COLUMNS[c].unit if c in COLUMNS else "") for c in columns}


class Flag(enum.IntFlag):
    """QC reason bits stored in the ``flag`` column."""

    NO_FIX = 1 << 0  #: receiver reports no fix (GGA quality 0, RMC status V, UBX fixType 0)
    SIMULATED = 1 << 1  #: estimated (dead reckoning), manual or simulator fix (GGA 6/7/8)
    NO_POSITION = 1 << 2  #: latitude/longitude missing or out of range
    HIGH_HDOP = 1 << 3  #: HDOP above the configured threshold
    FEW_SATS = 1 << 4  #: fewer satellites than the configured minimum
    HIGH_H_ACC = 1 << 5  #: receiver horizontal accuracy worse than the configured threshold
    NO_DATE = 1 << 6  #: time of day without any date (no RMC/ZDA and no --date)
    PLACEHOLDER_DATE = 1 << 7  #: receiver default date (1980-01-05/06) or GPS week-rollover date
    TIME_BACKWARDS = 1 << 8  #: epoch earlier than the previous one (not a midnight wrap)
    DUPLICATE_EPOCH = 1 << 9  #: an epoch with the same time as the one before it
    FIX_2D = 1 << 10  #: 2-D fix (GSA/GNS/UBX mode 2): advisory
    DGPS = 1 << 11  #: differential fix (quality 2), advisory
    RTK = 1 << 12  #: RTK float or fixed (quality 4/5), advisory
    OUT_OF_WATER = 1 << 13  #: outside every deployment window of its drifter (sheet or automatic)
    SPIKE = 1 << 14  #: position jump a drifter in water cannot make (leaves its neighbours and returns)


FLAG_DESCRIPTIONS: dict[str, str] = {
    "NO_FIX": "receiver reports no fix (GGA quality 0, RMC status V, UBX fixType 0)",
    "SIMULATED": "estimated/dead-reckoning, manual or simulator fix (GGA quality 6, 7, 8)",
    "NO_POSITION": "latitude/longitude missing or out of range",
    "HIGH_HDOP": "HDOP above the configured threshold (max_hdop)",
    "FEW_SATS": "fewer satellites than min_sats",
    "HIGH_H_ACC": "receiver horizontal accuracy above max_h_acc_m",
    "NO_DATE": "time of day without a date: give --date or log RMC/ZDA",
    "PLACEHOLDER_DATE": "receiver default date (1980-01-05/06) or a GPS week-rollover date",
    "TIME_BACKWARDS": "epoch earlier than the previous one (not a 00:00 wrap)",
    "DUPLICATE_EPOCH": "epoch repeats the time of the previous one",
    "FIX_2D": "2-D fix (advisory)",
    "DGPS": "differential GPS fix (advisory)",
    "RTK": "RTK float or fixed fix (advisory)",
    "OUT_OF_WATER": "outside every deployment window of its drifter: on land, in a vehicle or carried "
    "(deployment sheet, or the automatic in-water detection)",
    "SPIKE": "position spike: the fix leaves its neighbours faster than a drifter in water can move "
    "(and comes back), or is a receiver's re-acquisition jump",
}

#: reasons that reject a fix by default
DEFAULT_REJECT: tuple[str, ...] = (
    "NO_FIX",
    "SIMULATED",
    "NO_POSITION",
    "NO_DATE",
    "PLACEHOLDER_DATE",
    "TIME_BACKWARDS",
    "DUPLICATE_EPOCH",
    "OUT_OF_WATER",
    "SPIKE",
)


def flag_names(value: int) -> list[str]:
    """Names of the bits set in one ``flag`` value.

    >>> flag_names(int(Flag.NO_FIX | Flag.HIGH_HDOP))
    ['NO_FIX', 'HIGH_HDOP']
    """
    return [str(f.name) for f in Flag if value & f]


def flags_from_names(names) -> int:
    """Bit mask of the given flag names; an unknown name is a ``ValueError`` naming it."""
    mask = 0
    for n in names:
        try:
            mask |= Flag[str(n).upper()]
        except KeyError:
            raise ValueError(
                f"unknown QC flag {n!r}; known flags: {', '.join(str(f.name) for f in Flag)}"
            ) from None
    return int(mask)


class FixQuality(enum.IntEnum):
    """GGA fix-quality codes (NMEA 0183 v4.11); other formats are mapped onto these."""

    UNKNOWN = -1
    NO_FIX = 0
    GPS = 1
    DGPS = 2
    PPS = 3
    RTK_FIXED = 4
    RTK_FLOAT = 5
    ESTIMATED = 6
    MANUAL = 7
    SIMULATED = 8


FIX_QUALITY_NAMES = {q.value: q.name for q in FixQuality}

#: stage names in pipeline order, with the command that makes each (from the stage table)
STAGES: dict[str, str] = {_s.name: _s.command for _s in _STAGE_TABLE}

#: numpy dtypes of the numeric columns, used to coerce tables before writing
NUMPY_DTYPES = {
    name: np.dtype(c.dtype)
    for name, c in COLUMNS.items()
    if c.dtype in ("float64", "float32", "int8", "int16", "int32", "uint32", "bool")
}
