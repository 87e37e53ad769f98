"""The Nortek (Aquadopp) ASCII export reader: ``.hdr`` header, ``.sen`` sensors, ``.v1..v3`` velocities."""

from __future__ import annotations

import os
import re
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from driftproc.errors import InputError, ParseError
from driftproc.io.adcp.profiles import (
    AQUADOPP_BEAM_ANGLE_DEG,
    NORTEK_SUFFIXES,
    AdcpHeaderError,
    AdcpProfiles,
    _finish,
)
from driftproc.io.adcp.rotation import nortek_to_enu


# --------------------------------------------------------------------------------------
# Nortek header
# --------------------------------------------------------------------------------------
@dataclass(frozen=True)
class NortekHeader:
    """What the reader needs from a Nortek ``.hdr`` file.

    Attributes
    ----------
    path : str
    n_cells : int
        "Number of cells".
    cell_size_m : float
        "Cell size", m.
    blanking_m : float
        "Blanking distance", m.
    profile_interval_s : float
        "Profile interval", s.
    average_interval_s : float or None
        "Average interval", s (None if absent).
    coordinate_system : str
        "Coordinate system": BEAM, XYZ or ENU.
    transformation_matrix : ndarray (3, 3) or None
        "Transformation matrix" (needed for BEAM and XYZ).
    n_beams : int or None
    orientation : str or None
        "UP" / "DOWN" when the header states it ("Orientation"), else None.
    bin_distance_m : ndarray (n_cells,)
        Cell-centre distances from the cell table, else ``blanking + k * cell_size``.
    sen_columns : dict
        0-based column of each ``.sen`` quantity (from "Data file format").
    fields : dict
        Every "key  value" of the header (first occurrence).
    """

    path: str
    n_cells: int
    cell_size_m: float
    blanking_m: float
    profile_interval_s: float
    average_interval_s: float | None
    coordinate_system: str
    transformation_matrix: np.ndarray | None
    n_beams: int | None
    orientation: str | None
    bin_distance_m: np.ndarray
    sen_columns: dict
    fields: dict


_KEY_RE = re.compile(r"^(\S.*?)(?:\s{2,}(.*?))?\s*$")
_NUM_RE = re.compile(r"^[-+]?(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?$")
_LENGTH = {"m": 1.0, "cm": 0.01, "mm": 0.001}
_DURATION = {"s": 1.0, "sec": 1.0, "secs": 1.0, "second": 1.0, "seconds": 1.0, "ms": 1e-3, "min": 60.0}

#: default .sen layout of the AquaPro export (0-based), used when the header has no column list
DEFAULT_SEN_COLUMNS = {
    "month": 0, "day": 1, "year": 2, "hour": 3, "minute": 4, "second": 5, "error": 6,
    "status": 7, "battery": 8, "soundspeed": 9, "heading": 10, "pitch": 11, "roll": 12,
    "pressure": 13, "temperature": 14,
}
_SEN_NAMES = {
    "month": "month", "day": "day", "year": "year", "hour": "hour", "minute": "minute",
    "second": "second", "error code": "error", "status code": "status",
    "battery voltage": "battery", "soundspeed": "soundspeed", "sound speed": "soundspeed",
    "heading": "heading", "pitch": "pitch", "roll": "roll", "pressure": "pressure",
    "temperature": "temperature",
}


def _is_num(s: str) -> bool:
    return bool(_NUM_RE.match(s))


def _parse_fields(lines: Sequence[str]) -> dict[str, list[str]]:
    """``key -> [value, continuation rows...]`` (first occurrence of a key wins)."""
    fields: dict[str, list[str]] = {}
    current: list[str] | None = None
    for line in lines:
        if not line.strip() or set(line.strip()) <= {"-"}:
            continue
        if line[0].isspace():
            toks = line.split()
            if current is not None and all(_is_num(t) for t in toks):
                current.append(" ".join(toks))
            continue
        m = _KEY_RE.match(line.rstrip())
        if not m:
            current = None
            continue
        key, value = m.group(1).strip(), (m.group(2) or "").strip()
        if key in fields:
            current = None  # a duplicate key in a later section: keep the first
            continue
        current = [value]
        fields[key] = current
    return fields


def _sen_columns(text: str) -> dict:
    """Map of .sen quantities to 0-based columns from the header's "Data file format"."""
    m = re.search(r"^\[[^\]\n]*\.sen\]\s*$(.*?)(?:^-{5,}|\Z)", text, flags=re.M | re.S | re.I)
    if not m:
        return dict(DEFAULT_SEN_COLUMNS)
    cols = {}
    for line in m.group(1).splitlines():
        mm = re.match(r"^\s*(\d+)\s+(.+?)(?:\s{2,}.*)?$", line)
        if not mm:
            continue
        name = mm.group(2).strip().lower()
        key = _SEN_NAMES.get(name)
        if key is not None and key not in cols:
            cols[key] = int(mm.group(1)) - 1
    return cols or dict(DEFAULT_SEN_COLUMNS)


def _field(fields: dict, key: str, path: str, why: str) -> list[str]:
    if key not in fields or not fields[key][0]:
        raise AdcpHeaderError(f"{path}: header field '{key}' is missing ({why})")
    return fields[key]


def _quantity(value: str, key: str, path: str, units: dict, default_unit: str) -> float:
    toks = value.split()
    if not toks or not _is_num(toks[0]):
        raise AdcpHeaderError(f"{path}: header field '{key}' = {value!r} is not a number")
    unit = toks[1].lower() if len(toks) > 1 else default_unit
    if unit not in units:
        raise AdcpHeaderError(f"{path}: header field '{key}' = {value!r} has an unknown unit {unit!r}")
    return float(toks[0]) * units[unit]


def read_nortek_header(path: str | os.PathLike) -> NortekHeader:
    """Parse a Nortek Aquadopp/AquaPro ASCII export header (``.hdr``).

    Parameters
    ----------
    path : path
        The ``.hdr`` file.

    Returns
    -------
    NortekHeader

    Raises
    ------
    InputError
        The file cannot be read.
    AdcpHeaderError
        A needed field ("Number of cells", "Cell size", "Blanking distance",
        "Profile interval", "Coordinate system", and "Transformation matrix" for
        BEAM/XYZ data) is missing or malformed; the message names the field.
    """
    path = str(path)
    try:
        text = Path(path).read_text(encoding="latin-1")
    except FileNotFoundError:
        raise InputError(f"{path}: no such file") from None
    except OSError as e:
        raise InputError(f"{path}: cannot read: {e.strerror}") from None
    fields = _parse_fields(text.splitlines())
    if not fields:
        raise AdcpHeaderError(f"{path}: not a Nortek header (no 'key  value' lines)")

    nc = _field(fields, "Number of cells", path, "needed to read the velocity files")[0]
    if not re.fullmatch(r"\d+", nc.split()[0] if nc.split() else ""):
        raise AdcpHeaderError(f"{path}: header field 'Number of cells' = {nc!r} is not an integer")
    n_cells = int(nc.split()[0])
    if n_cells < 1:
        raise AdcpHeaderError(f"{path}: header field 'Number of cells' = {n_cells} must be at least 1")
    cell = _quantity(_field(fields, "Cell size", path, "needed for the cell positions")[0], "Cell size", path,
                     _LENGTH, "m")
    blank = _quantity(
        _field(fields, "Blanking distance", path, "needed for the cell positions")[0],
        "Blanking distance", path, _LENGTH, "m",
    )
    interval = _quantity(
        _field(fields, "Profile interval", path, "needed for the sampling interval")[0],
        "Profile interval", path, _DURATION, "s",
    )
    avg = None
    if fields.get("Average interval", [""])[0]:
        avg = _quantity(fields["Average interval"][0], "Average interval", path, _DURATION, "s")
    cs = _field(fields, "Coordinate system", path, "needed to rotate velocities to ENU")[0].split()[0].upper()
    if cs not in ("BEAM", "XYZ", "ENU"):
        raise AdcpHeaderError(f"{path}: header field 'Coordinate system' = {cs!r} is not BEAM, XYZ or ENU")

    T = None
    if "Transformation matrix" in fields and fields["Transformation matrix"][0]:
        rows = [r.split() for r in fields["Transformation matrix"]]
        try:
            T = np.array([[float(x) for x in r] for r in rows], dtype=float)
        except ValueError:
            raise AdcpHeaderError(f"{path}: header field 'Transformation matrix' is not numeric") from None
        if T.shape != (3, 3):
            raise AdcpHeaderError(
                f"{path}: header field 'Transformation matrix' has shape {T.shape}; a 3-beam "
                "Aquadopp needs 3 x 3"
            )
        if np.max(np.abs(T)) > 64:  # integer form of the firmware, scaled by 4096 (transform.m)
            T = T / 4096.0
    elif cs in ("BEAM", "XYZ"):
        raise AdcpHeaderError(
            f"{path}: header field 'Transformation matrix' is missing (needed to rotate {cs} "
            "velocities to ENU)"
        )

    n_beams = None
    nb = fields.get("Number of beams", [""])[0]
    if nb and nb.split()[0].isdigit():
        n_beams = int(nb.split()[0])

    orientation = None
    for key in ("Orientation", "Head orientation"):
        o = fields.get(key, [""])[0].upper()
        if "DOWN" in o:
            orientation = "DOWN"
        elif "UP" in o:
            orientation = "UP"
        if orientation:
            break

    dist = None
    table_key = next((k for k in fields if k.lower().startswith("current profile cell center distance")), None)
    if table_key is not None:
        rows = [r.split() for r in fields[table_key][1:]]
        rows = [r for r in rows if len(r) == 2]
        if len(rows) == n_cells:
            dist = np.array([float(r[1]) for r in rows])
    if dist is None:
        dist = blank + cell * np.arange(1, n_cells + 1)

    return NortekHeader(
        path=path,
        n_cells=n_cells,
        cell_size_m=cell,
        blanking_m=blank,
        profile_interval_s=interval,
        average_interval_s=avg,
        coordinate_system=cs,
        transformation_matrix=T,
        n_beams=n_beams,
        orientation=orientation,
        bin_distance_m=dist,
        sen_columns=_sen_columns(text),
        fields={k: (v[0] if len(v) == 1 else v) for k, v in fields.items()},
    )


# --------------------------------------------------------------------------------------
# Nortek data files
# --------------------------------------------------------------------------------------
def _read_table(path: Path, *, dtype=float, n_cols: int | None = None, what: str = "") -> np.ndarray:
    try:
        df = pd.read_csv(path, sep=r"\s+", header=None, dtype=dtype, engine="c")
    except FileNotFoundError:
        raise InputError(f"{path}: no such file{what}") from None
    except pd.errors.EmptyDataError:
        raise ParseError(f"{path}: empty file") from None
    except (ValueError, pd.errors.ParserError) as e:
        raise ParseError(f"{path}: cannot parse ({e})") from None
    a = df.to_numpy()
    if n_cols is not None and a.shape[1] != n_cols:
        raise ParseError(f"{path}: {a.shape[1]} columns, but the header says {n_cols} cells")
    return a


def _nortek_stem(path: str | os.PathLike) -> Path:
    p = Path(path)
    return p.with_suffix("") if p.suffix.lower() in NORTEK_SUFFIXES else p


def _sen_time(sen: pd.DataFrame, cols: dict, path: Path) -> np.ndarray:
    need = ["month", "day", "year", "hour", "minute", "second"]
    missing = [k for k in need if k not in cols]
    if missing:
        raise AdcpHeaderError(f"{path}: the header's .sen column list has no {', '.join(missing)} column")
    parts = {k: pd.to_numeric(sen.iloc[:, cols[k]], errors="coerce") for k in need}
    if any(parts[k].isna().any() for k in need):
        raise ParseError(f"{path}: unparsable date/time fields in the .sen file")
    sec = parts["second"].to_numpy(float)
    whole = np.floor(sec)
    t = pd.to_datetime(
        {
            "year": parts["year"].astype(int),
            "month": parts["month"].astype(int),
            "day": parts["day"].astype(int),
            "hour": parts["hour"].astype(int),
            "minute": parts["minute"].astype(int),
            "second": whole.astype(int),
        },
        errors="coerce",
    )
    if t.isna().any():
        i = int(np.flatnonzero(t.isna().to_numpy())[0])
        raise ParseError(f"{path}: record {i + 1} has an invalid date (expected month day year, US order)")
    return (t.to_numpy().astype("datetime64[ns]") + ((sec - whole) * 1e9).astype("timedelta64[ns]"))


def _orientation_bits(status: pd.Series) -> np.ndarray:
    """Bit 0 (orientation: 1 = down) of the 8-digit binary status strings (MSB first)."""
    s = status.astype(str).str.strip()
    if s.str.fullmatch(r"[01]{8}").all():
        return s.str[-1].to_numpy() == "1"
    v = pd.to_numeric(s, errors="coerce").fillna(0).astype(int).to_numpy()  # numeric form
    return (v & 1) == 1


def read_nortek(
    path: str | os.PathLike,
    *,
    declination_deg: float = 0.0,
    orientation: str = "auto",
    beam_angle_deg: float = AQUADOPP_BEAM_ANGLE_DEG,
    min_pressure_dbar: float = 1.0,
    edge_records: int = 1,
    pressure_offset_dbar: float = 0.0,
    min_valid_cells: int = 1,
    min_correlation_pct: float = 0.0,
    time_offset_s: float = 0.0,
    center_time: bool = True,
    bad_intervals: Iterable = (),
    drop_in_air: bool = True,
) -> AdcpProfiles:
    """Read a Nortek Aquadopp/AquaPro ASCII export and depth-average it.

    Parameters
    ----------
    path : path
        Any file of the export (``.hdr``, ``.sen``, ``.v1``, ...) or the stem.
    declination_deg : float
        Magnetic declination, degrees east of true north (negative west).
    orientation : {"auto", "up", "down"}
        Head orientation; ``"auto"``: the header's if stated, else each record's
        status bit 0.
    beam_angle_deg : float
        Beam inclination for the side-lobe margin, degrees (Aquadopp: 25).
    min_pressure_dbar : float
        Pressure at or above which a record counts as submerged, dbar.
    edge_records : int
        Submerged records also dropped next to the in-air periods.
    pressure_offset_dbar : float
        Subtracted from the recorded pressure (atmospheric offset), dbar.
    min_valid_cells : int
        Fewest valid cells for a depth average.
    min_correlation_pct : float
        Cells with a beam correlation below this are invalid (only if ``.c1``-
        ``.c3`` exist), %.
    time_offset_s : float
        Added to the instrument clock (clock error, time zone), s.
    center_time : bool
        Move time stamps to the centre of the averaging interval.
    bad_intervals : iterable of (start, end)
        Periods whose records are set invalid (e.g. USGS's ``bad_ens``), UTC.
    drop_in_air : bool
        Drop the in-air records (they are always reported in ``meta``).

    Returns
    -------
    AdcpProfiles
        ``meta["in_air"]`` holds the in-air records found before and after the
        deployment (count and time range).

    Raises
    ------
    AdcpHeaderError
        A needed header field is missing (named in the message).
    InputError, ParseError
        A file is missing, unreadable, or its shape disagrees with the header.
    """
    stem = _nortek_stem(path)
    hdr_path = stem.with_suffix(".hdr")
    hdr = read_nortek_header(hdr_path)
    sen_path = stem.with_suffix(".sen")
    try:
        sen = pd.read_csv(sen_path, sep=r"\s+", header=None, dtype=str, engine="c")
    except FileNotFoundError:
        raise InputError(f"{sen_path}: no such file (the sensor file of {hdr_path.name})") from None
    except pd.errors.EmptyDataError:
        raise ParseError(f"{sen_path}: empty file") from None
    n = len(sen)
    cols = hdr.sen_columns
    time = _sen_time(sen, cols, sen_path)

    def sen_float(key: str, required: bool) -> np.ndarray:
        if key not in cols or cols[key] >= sen.shape[1]:
            if required:
                raise AdcpHeaderError(f"{hdr_path}: the .sen file has no '{key}' column in the header's layout")
            return np.full(n, np.nan)
        return pd.to_numeric(sen.iloc[:, cols[key]], errors="coerce").to_numpy(float)

    need_att = hdr.coordinate_system in ("BEAM", "XYZ")
    heading = sen_float("heading", need_att)
    pitch = sen_float("pitch", need_att)
    roll = sen_float("roll", need_att)
    pressure = sen_float("pressure", False) - float(pressure_offset_dbar)
    temperature = sen_float("temperature", False)

    orient = str(orientation).lower()
    if orient not in ("auto", "up", "down"):
        raise ValueError(f"orientation must be 'auto', 'up' or 'down', got {orientation!r}")
    if orient == "auto" and hdr.orientation is not None:
        orient = hdr.orientation.lower()
        orient_source = "header"
    elif orient == "auto":
        if "status" in cols and cols["status"] < sen.shape[1]:
            down = _orientation_bits(sen.iloc[:, cols["status"]])
            orient_source = "status bit 0"
        else:
            down = np.zeros(n, dtype=bool)
            orient_source = "default (up)"
    else:
        orient_source = "user"
    if orient in ("up", "down"):
        down = np.full(n, orient == "down")

    vel = []
    for k in (1, 2, 3):
        a = _read_table(stem.with_suffix(f".v{k}"), n_cols=hdr.n_cells, what=f" (velocity file of {hdr_path.name})")
        if a.shape[0] != n:
            raise ParseError(f"{stem.with_suffix(f'.v{k}')}: {a.shape[0]} records, but the .sen file has {n}")
        vel.append(a)
    extra_valid = np.ones((n, hdr.n_cells), dtype=bool)

    def beam_files(letter: str, what: str):
        if not all(stem.with_suffix(f".{letter}{k}").exists() for k in (1, 2, 3)):
            return None
        out = []
        for k in (1, 2, 3):
            f = stem.with_suffix(f".{letter}{k}")
            a = _read_table(f, n_cols=hdr.n_cells, what=f" ({what} file of {hdr_path.name})")
            if a.shape[0] != n:
                raise ParseError(f"{f}: {a.shape[0]} records, but the .sen file has {n}")
            out.append(a)
        return np.stack(out, axis=-1)

    amp = beam_files("a", "amplitude")
    corr = beam_files("c", "correlation")
    have_amp, have_corr = amp is not None, corr is not None
    if have_corr and min_correlation_pct > 0:
        extra_valid &= np.all(corr >= float(min_correlation_pct), axis=-1)

    east, north, up = nortek_to_enu(
        vel[0], vel[1], vel[2],
        coordinate_system=hdr.coordinate_system,
        heading_deg=heading, pitch_deg=pitch, roll_deg=roll,
        transformation_matrix=hdr.transformation_matrix,
        down=down, declination_deg=declination_deg,
    )

    shift_s = float(time_offset_s)
    if center_time and hdr.average_interval_s:
        shift_s += hdr.average_interval_s / 2.0
    time = time + np.timedelta64(int(round(shift_s * 1e9)), "ns")

    meta = {
        "format": "nortek",
        "source": [str(stem.with_suffix(s)) for s in NORTEK_SUFFIXES if stem.with_suffix(s).exists()],
        "n_records_file": int(n),
        "n_cells": hdr.n_cells,
        "cell_size_m": hdr.cell_size_m,
        "blanking_m": hdr.blanking_m,
        "profile_interval_s": hdr.profile_interval_s,
        "average_interval_s": hdr.average_interval_s,
        "coordinate_system": hdr.coordinate_system,
        "transformation_matrix": None if hdr.transformation_matrix is None else hdr.transformation_matrix.tolist(),
        "orientation_source": orient_source,
        "n_down_records": int(np.count_nonzero(down)),
        "declination_deg": float(declination_deg),
        "beam_angle_deg": float(beam_angle_deg),
        "time_shift_s": shift_s,
        "has_amplitude": bool(have_amp),
        "has_correlation": bool(have_corr),
        "serial_number": hdr.fields.get("Serial number"),
    }
    return _finish(
        time=time,
        east=east, north=north, up=up,
        bin_distance_m=hdr.bin_distance_m,
        cell_size_m=hdr.cell_size_m,
        pressure=pressure, heading=heading, pitch=pitch, roll=roll, temperature=temperature,
        down=down, extra_valid=extra_valid,
        beam_angle_deg=beam_angle_deg, min_pressure_dbar=min_pressure_dbar,
        edge_records=edge_records, min_valid_cells=min_valid_cells,
        bad_intervals=bad_intervals, drop_in_air=drop_in_air, meta=meta,
        amplitude=amp, correlation=corr,
    )


