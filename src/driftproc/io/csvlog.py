"""Read delimited-text (CSV) logger exports into a raw table.

The columns are found through a *mapping*, the ``[ingest.csv]`` table of the
config: a plain dict whose keys are :data:`CSV_MAPPING_KEYS`.  Without a
mapping (or for keys it leaves out) common header names are recognised
(:data:`AUTO_NAMES`), e.g. the gpsd-derived ``timestamp_utc,lat,lon,alt_m,
speed_mps,track_deg,mode,sats_used,hdop`` exports.

Column references are a header name (``"Lat"``; matched exactly first, then
case- and punctuation-insensitively) or a 0-based column index (``3``).

Bad rows
--------
A row whose mapped number, time or hemisphere cannot be parsed is dropped and
counted in ``n_bad`` (by reason in ``bad_reasons``: ``bad_time``,
``bad_number``, ``bad_hemisphere``, ``too_many_fields``, ``control_bytes``);
the warning, and the error when no row is usable, quote one offending value
of each reason with the format expected.  NUL and other control bytes: a
field holding only control bytes is empty, a line holding only control bytes
is blank, a line with one inside a field is dropped (``control_bytes``).  An *empty* cell is
not bad: it gives NaN / NaT / -1 and ingest's QC deals with it (a missing
position is ``NO_POSITION``).  A row with too few fields is padded with empty
cells.  Lines starting with the comment character (``#``) are skipped.

Times
-----
``time`` alone may hold a full date-time (ISO 8601 by default, any offset or
``Z`` is honoured), Unix seconds (``time_format = "unix_s"``) or milliseconds
(``"unix_ms"``), or a time of day (``HH:MM:SS[.f]`` or NMEA-style
``hhmmss[.ss]``, recognised automatically, or any strptime format without
date directives).  With a separate ``date`` column the two are combined.  A
time of day with no date column is put on the day given by the ``date``
argument (ingest's ``--date``; a fall of more than 12 h is a 00:00 wrap to the
next day); without it, ``time`` is NaT with the ``NO_DATE`` flag, as the NMEA
reader does, and the time of day is kept in the extra column
``time_of_day_s`` (s after 00:00).  Times without an offset are in
``timezone`` (default UTC) and converted to UTC.

Extra columns
-------------
Unmapped columns are kept (as float64 when every non-empty cell is a
number, else as strings), named as in the file with
``extra_prefix`` (default ``""``) in front; a name that collides with a raw
column or ``drifter`` (e.g. an unmapped second ``lat`` column, or a logger's
own ``flag``) is prefixed with ``csv_``.  Headerless files name them ``col<i>``.
``extra_columns = "none"`` drops them, a list keeps only those named.

The whole file is read into memory (logger CSVs are small; a 100 MB file
needs about 3 times that).
"""

from __future__ import annotations

import codecs
import csv
import io
import re
import warnings
import zoneinfo
from collections import Counter
from pathlib import Path

import numpy as np
import pandas as pd

from driftproc.errors import ConfigError, InputError, ParseError
from driftproc.io.base import RAW_COLUMNS, ReadResult, make_raw
from driftproc.schema import KNOT_MS, FixQuality, Flag

__all__ = ["read_csv_log", "CSV_MAPPING_KEYS", "AUTO_NAMES", "COLUMN_KEYS"]

#: every key allowed in ``[ingest.csv]`` with what it does
CSV_MAPPING_KEYS: dict[str, str] = {
    "header": "true if the first data line holds column names, false if not (default: detected)",
    "delimiter": 'field separator, e.g. "," ";" "\\t" "|" or "whitespace" (default: sniffed)',
    "decimal": 'decimal mark of numbers, "." (default) or ","',
    "comment": 'lines starting with this character are skipped (default "#"; "" for none)',
    "skip_rows": "number of lines to skip at the top before the header or data (default 0)",
    "lat": "latitude column (name or 0-based index); decimal degrees or ddmm.mmmm",
    "lon": "longitude column (name or 0-based index); decimal degrees or dddmm.mmmm",
    "time": "time column: date-time, time of day, or Unix time (see time_format)",
    "date": "date column, combined with a time-of-day `time` column",
    "alt": "altitude column, m above mean sea level",
    "hdop": "horizontal dilution of precision column",
    "n_sats": "number of satellites used column",
    "fix_quality": "GGA fix-quality code column (0 none, 1 GPS, 2 DGPS, 4/5 RTK, 6 estimated ...)",
    "fix_mode": "gpsd/GSA fix-mode column (0/1 no fix, 2 2-D, 3 3-D)",
    "h_acc": "receiver horizontal accuracy column, m",
    "sog": "speed over ground column, in sog_unit",
    "cog": "course over ground column, degrees clockwise from true north",
    "drifter": "drifter identifier column (a file may hold several drifters)",
    "lat_hemisphere": "column holding N/S when lat is unsigned (ddmm or degrees)",
    "lon_hemisphere": "column holding E/W when lon is unsigned (ddmm or degrees)",
    "coord_format": '"degrees" (default, decimal degrees) or "ddmm" (NMEA-style [d]ddmm.mmmm)',
    "time_format": 'strptime format of `time` (e.g. "%d/%m/%Y %H:%M:%S"), or "unix_s", "unix_ms" '
    "(default: ISO 8601 date-time or an automatically recognised time of day)",
    "date_format": 'strptime format of `date` (e.g. "%d%m%y"; default: ISO 8601 / inferred)',
    "timezone": 'zone of times without an offset: "UTC" (default), "+08:00", "-0330", 8 (hours) '
    'or an IANA name such as "Australia/Perth"',
    "sog_unit": '"m/s" (default unless the column name says knots or km/h), "knots" or "km/h"',
    "extra_columns": '"all" (default), "none", or a list of column names to keep',
    "extra_prefix": 'prefix put before kept extra column names (default "")',
}

#: mapping keys that refer to a column
COLUMN_KEYS = (
    "lat", "lon", "time", "date", "alt", "hdop", "n_sats", "fix_quality", "fix_mode",
    "h_acc", "sog", "cog", "drifter", "lat_hemisphere", "lon_hemisphere",
)  # fmt: skip

#: normalised header names recognised without a mapping (lower case, non-alphanumerics removed)
AUTO_NAMES: dict[str, tuple[str, ...]] = {
    "lat": ("lat", "latitude", "latdeg", "latitudedeg", "latdd"),
    "lon": ("lon", "lng", "long", "longitude", "londeg", "longitudedeg", "londd"),
    "time": (
        "time", "timestamp", "datetime", "utc", "timeutc", "timestamputc", "utctime",
        "gpstime", "datetimeutc", "isotime", "t",
    ),
    "date": ("date", "utcdate", "gpsdate", "dateutc"),
    "alt": ("alt", "altitude", "altm", "altitudem", "ele", "elevation", "altmsl", "hmsl", "height"),
    "hdop": ("hdop",),
    "n_sats": ("nsats", "sats", "satellites", "satsused", "numsats", "numsv", "nsat", "satellitesused"),
    "fix_quality": ("fixquality", "quality", "ggaquality", "fix"),
    "fix_mode": ("mode", "fixmode"),
    "h_acc": ("hacc", "haccm", "eph", "horizontalaccuracy", "accuracy"),
    "sog": (
        "sog", "speed", "speedmps", "speedms", "groundspeed", "gspeed", "sogms", "sogmps",
        "speedkn", "speedknots", "sogkn", "sogknots", "speedkmh", "speedkph", "sogkmh",
    ),
    "cog": ("cog", "course", "track", "trackdeg", "coursedeg", "cogdeg"),
    "drifter": ("drifter", "drifterid", "buoy", "buoyid", "deviceid"),
    "lat_hemisphere": ("ns", "lathemisphere", "lathem", "latdir"),
    "lon_hemisphere": ("ew", "lonhemisphere", "lonhem", "londir"),
}  # fmt: skip

_SOG_FACTORS = {"m/s": 1.0, "knots": KNOT_MS, "km/h": 1000.0 / 3600.0}
_DATE_DIRECTIVES = re.compile(r"%[dmyYjbBaAUWcxGuVDF]")
_TOD_COLON = re.compile(r"^\s*\d{1,2}:\d{2}(:\d{2}(\.\d+)?)?\s*$")
_TOD_HHMMSS = re.compile(r"^\s*\d{6}(\.\d+)?\s*$")
_OFFSET = re.compile(r"^(?:UTC|GMT)?\s*([+-])(\d{1,2})(?::?(\d{2}))?$", re.IGNORECASE)


def _norm(name) -> str:
    return re.sub(r"[^0-9a-z]", "", str(name).lower())


def _validate_mapping(mapping: dict | None) -> dict:
    """Check the mapping's keys and values; return a copy."""
    if mapping is None:
        return {}
    if not isinstance(mapping, dict):
        raise ConfigError(f"[ingest.csv] must be a table of keys, got {type(mapping).__name__}")
    m = dict(mapping)
    for k in m:
        if k not in CSV_MAPPING_KEYS:
            raise ConfigError(
                f"unknown key {k!r} in [ingest.csv]; allowed keys: {', '.join(CSV_MAPPING_KEYS)}"
            )
    for k in COLUMN_KEYS:
        v = m.get(k)
        if v is not None and (isinstance(v, bool) or not isinstance(v, (str, int))):
            raise ConfigError(f"[ingest.csv] {k} = {v!r}: must be a column name or a 0-based index")
        if isinstance(v, int) and v < 0:
            raise ConfigError(f"[ingest.csv] {k} = {v}: a column index must be >= 0")
    if "header" in m and not isinstance(m["header"], bool):
        raise ConfigError(f"[ingest.csv] header = {m['header']!r}: must be true or false")
    if m.get("coord_format", "degrees") not in ("degrees", "ddmm"):
        raise ConfigError(f"[ingest.csv] coord_format = {m['coord_format']!r}: must be 'degrees' or 'ddmm'")
    if "sog_unit" in m and m["sog_unit"] not in _SOG_FACTORS:
        raise ConfigError(
            f"[ingest.csv] sog_unit = {m['sog_unit']!r}: must be one of {', '.join(_SOG_FACTORS)}"
        )
    if m.get("decimal", ".") not in (".", ","):
        raise ConfigError(f"[ingest.csv] decimal = {m['decimal']!r}: must be '.' or ','")
    sr = m.get("skip_rows", 0)
    if isinstance(sr, bool) or not isinstance(sr, int) or sr < 0:
        raise ConfigError(f"[ingest.csv] skip_rows = {sr!r}: must be an integer >= 0")
    ex = m.get("extra_columns", "all")
    if not (ex in ("all", "none") or (isinstance(ex, list) and all(isinstance(c, str) for c in ex))):
        raise ConfigError(f"[ingest.csv] extra_columns = {ex!r}: must be 'all', 'none' or a list of names")
    for k in ("time_format", "date_format", "delimiter", "comment", "extra_prefix"):
        if k in m and not isinstance(m[k], str):
            raise ConfigError(f"[ingest.csv] {k} = {m[k]!r}: must be a string")
    if "delimiter" in m and m["delimiter"] not in ("whitespace",) and len(m["delimiter"]) != 1:
        raise ConfigError(f"[ingest.csv] delimiter = {m['delimiter']!r}: must be one character or 'whitespace'")
    if "timezone" in m:
        _tz_offset_or_zone(m["timezone"])  # raises ConfigError when bad
    return m


def _tz_offset_or_zone(tz):
    """A fixed offset (pd.Timedelta) or a ZoneInfo for the ``timezone`` key."""
    if isinstance(tz, bool):
        raise ConfigError(f"[ingest.csv] timezone = {tz!r}: not a time zone")
    if isinstance(tz, (int, float)):
        if not -14 <= tz <= 14:
            raise ConfigError(f"[ingest.csv] timezone = {tz!r}: offset must be within +-14 h")
        return pd.Timedelta(hours=float(tz))
    if not isinstance(tz, str):
        raise ConfigError(f"[ingest.csv] timezone = {tz!r}: not a time zone")
    s = tz.strip()
    if s.upper() in ("UTC", "Z", "GMT", ""):
        return pd.Timedelta(0)
    mo = _OFFSET.match(s)
    if mo:
        sign = -1 if mo.group(1) == "-" else 1
        off = pd.Timedelta(hours=int(mo.group(2)), minutes=int(mo.group(3) or 0))
        if off > pd.Timedelta(hours=14):
            raise ConfigError(f"[ingest.csv] timezone = {tz!r}: offset must be within +-14 h")
        return sign * off
    try:
        return zoneinfo.ZoneInfo(s)
    except (zoneinfo.ZoneInfoNotFoundError, ValueError) as err:
        raise ConfigError(
            f"[ingest.csv] timezone = {tz!r}: not an offset like '+08:00' nor a known IANA zone"
        ) from err


_CTRL = "\x00-\x08\x0b\x0c\x0e-\x1f\x7f"
#: a field (between delimiters or line ends) made of control bytes only: an empty field
_CTRL_FIELD = re.compile(rf"(?m)(^|[,;\t|])[{_CTRL}]+(?=[,;\t|]|\r?$)")
#: a line made of control bytes only (a logger's NUL padding): a blank line
_CTRL_LINE = re.compile(rf"(?m)^[{_CTRL}]+\r?$")
#: any line still holding a control byte
_CTRL_ANY_LINE = re.compile(rf"(?m)^[^\n]*[{_CTRL}][^\n]*(?:\n|$)")


def _decode(raw: bytes) -> tuple[str, int]:
    r"""Bytes to text: BOM removed (UTF-8/16), bad bytes replaced, control bytes dealt with.

    Real loggers write NUL and other control bytes into text logs.  A field
    holding nothing but control bytes (e.g. a NUL in an empty hemisphere
    field) is an empty field, and a line of nothing but control bytes (NUL
    padding after a power loss) a blank line; a line with a control byte
    anywhere else (inside a number) is dropped and counted.  Returns the text
    and the number of lines dropped.

    >>> _decode(b"t,lat,ns\n1,31.5,\x00\n2,3\x001.5,S\n\x00\x00\n")
    ('t,lat,ns\n1,31.5,\n\n', 1)
    """
    if raw.startswith((codecs.BOM_UTF16_LE, codecs.BOM_UTF16_BE)):
        text = raw.decode("utf-16", errors="replace")
    else:
        if raw.startswith(codecs.BOM_UTF8):
            raw = raw[len(codecs.BOM_UTF8) :]
        text = raw.decode("utf-8", errors="replace")
    if not re.search(f"[{_CTRL}]", text):
        return text, 0
    text = _CTRL_LINE.sub("", _CTRL_FIELD.sub(r"\1", text))
    n_bad = len(_CTRL_ANY_LINE.findall(text))
    if n_bad:
        text = _CTRL_ANY_LINE.sub("", text)
    return text, n_bad


def _sniff_delimiter(lines: list[str]) -> str | None:
    """Most consistent delimiter of the sample lines; None means whitespace."""
    best, best_score = None, 0.0
    for d in (",", ";", "\t", "|"):
        try:
            counts = Counter(len(r) for r in csv.reader(lines, delimiter=d))
        except csv.Error:
            continue
        ncol, n = counts.most_common(1)[0]
        if ncol >= 2:
            score = n / len(lines) + 1e-3 * ncol
            if score > best_score:
                best, best_score = d, score
    if best is not None and best_score >= 0.5:
        return best
    return None


def _is_number(s: str) -> bool:
    try:
        float(s.replace(",", "."))
    except ValueError:
        return False
    return True


def _looks_like_header(fields: list[str]) -> bool:
    """First row is a header if it names a known column, or has no number at all."""
    fields = [f.strip() for f in fields]
    if any(_norm(f) in {n for names in AUTO_NAMES.values() for n in names} for f in fields):
        return True
    return not any(_is_number(f) for f in fields if f) and any(f for f in fields)


def _resolve(ref, key: str, columns: list, header: bool, path: str):
    """Position of a column reference in ``columns``."""
    if isinstance(ref, int):
        if ref >= len(columns):
            raise ConfigError(
                f"[ingest.csv] {key} = {ref}: {path} has only {len(columns)} columns (0-based index)"
            )
        return ref
    if not header:
        raise ConfigError(
            f"[ingest.csv] {key} = {ref!r}: {path} has no header line, refer to columns by 0-based index"
        )
    names = [str(c) for c in columns]
    if ref in names:
        return names.index(ref)
    normed = [_norm(c) for c in names]
    if _norm(ref) in normed:
        return normed.index(_norm(ref))
    raise ConfigError(
        f"[ingest.csv] {key} = {ref!r}: no such column in {path}; columns are {', '.join(names)}"
    )


def _auto_columns(columns: list, taken: set[int]) -> dict[str, int]:
    """Recognise columns by their header names."""
    normed = [_norm(c) for c in columns]
    found: dict[str, int] = {}
    for key, aliases in AUTO_NAMES.items():
        for alias in aliases:  # aliases are in order of preference
            hits = [i for i, n in enumerate(normed) if n == alias and i not in taken]
            if hits:
                found[key] = hits[0]
                taken.add(hits[0])
                break
    return found


def _to_number(s: pd.Series, decimal: str) -> tuple[np.ndarray, np.ndarray]:
    """Strings to float64; returns (values, bad) where bad = non-empty but unparsable."""
    st = s.str.strip()
    if decimal == ",":
        st = st.str.replace(",", ".", regex=False)
    v = pd.to_numeric(st, errors="coerce").to_numpy(dtype=np.float64, na_value=np.nan)
    empty = (st == "").to_numpy()
    bad = np.isnan(v) & ~empty & ~st.str.lower().isin(["nan", "na", "null", "none", "-"]).to_numpy()
    return v, bad


def _extra_values(s: pd.Series, decimal: str) -> np.ndarray:
    """An extra column as float64 when every non-empty cell is a number, else as strings."""
    v, bad = _to_number(s.astype(str), decimal)
    if not bad.any() and np.isfinite(v).any():
        return v
    return s.to_numpy(dtype=object)


def _ddmm_to_degrees(v: np.ndarray) -> np.ndarray:
    """NMEA ``[d]ddmm.mmmm`` to decimal degrees, sign kept."""
    a = np.abs(v)
    deg = np.floor(a / 100.0)
    minutes = a - 100.0 * deg
    out = np.sign(v) * (deg + minutes / 60.0)
    out[minutes >= 60.0] = np.nan
    return out


def _hemisphere(s: pd.Series, positive: str, negative: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(sign, empty, bad) of a hemisphere column."""
    st = s.str.strip().str.upper()
    sign = np.where(st == negative, -1.0, 1.0)
    empty = (st == "").to_numpy()
    bad = ~st.isin([positive, negative]).to_numpy() & ~empty
    return sign, empty, bad


def _parse_tod(s: pd.Series, fmt: str | None) -> pd.Series:
    """Time of day as timedelta64 (NaT when unparsable)."""
    st = s.str.strip()
    if fmt:
        t = pd.to_datetime(st, format=fmt, errors="coerce")
        return t - t.dt.normalize()
    sample = st[st != ""].head(20)
    if len(sample) and sample.str.match(_TOD_HHMMSS).mean() >= 0.5:
        v = pd.to_numeric(st, errors="coerce")
        h, rem = np.floor(v / 10000.0), v % 10000.0
        m, sec = np.floor(rem / 100.0), rem % 100.0
        ok = (h < 24) & (m < 60) & (sec < 61)
        td = pd.to_timedelta((h * 3600.0 + m * 60.0 + sec).where(ok), unit="s")
        return td.dt.round("us")
    return pd.to_timedelta(st.where(st.str.match(_TOD_COLON), ""), errors="coerce")


#: the range of datetime64[ns]; outside it a parsed time is counted as bad
_NS_MIN = pd.Timestamp("1678-01-01")
_NS_MAX = pd.Timestamp("2261-12-31")


def _to_datetime(st: pd.Series, **kw) -> pd.Series:
    """``pd.to_datetime(errors="coerce")`` that never raises on data.

    Mixed offsets ("Mixed timezones detected") are retried as UTC; values
    pandas cannot hold give NaT, i.e. bad times that are counted.
    """
    for utc in (kw.pop("utc", False), True):
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", UserWarning)  # "could not infer format"
                return pd.to_datetime(st, errors="coerce", utc=utc, **kw)
        except (ValueError, OverflowError):  # OutOfBoundsDatetime is a ValueError
            continue
    return pd.Series(pd.NaT, index=st.index, dtype="datetime64[ns]")


def _parse_date(s: pd.Series, fmt: str | None) -> pd.Series:
    """Dates (naive, at 00:00) from strings; NaT when unparsable."""
    st = s.str.strip()
    if fmt:
        d = _to_datetime(st, format=fmt)
    else:
        d = _to_datetime(st, format="ISO8601", utc=True)
        if d.isna().sum() > (st == "").sum():
            d2 = _to_datetime(st, utc=True)
            if d2.notna().sum() > d.notna().sum():
                d = d2
    if d.dt.tz is not None:
        d = d.dt.tz_convert("UTC").dt.tz_localize(None)
    d = d.where((d > _NS_MIN) & (d < _NS_MAX))  # a date pandas cannot hold in ns is bad
    return d.dt.normalize()


def _parse_datetime(s: pd.Series, fmt: str | None) -> pd.Series:
    """Full date-times; tz-aware results are converted to UTC, naive ones stay naive."""
    st = s.str.strip()
    if fmt in ("unix_s", "unix_ms"):
        v = pd.to_numeric(st, errors="coerce")
        lim = 9.2e9 if fmt == "unix_s" else 9.2e12  # within datetime64[ns] (year 2261)
        v = v.where(v.abs() < lim)
        return pd.to_datetime(v, unit="s" if fmt == "unix_s" else "ms", errors="coerce", utc=True)
    if fmt:
        return _to_datetime(st, format=fmt, utc="%z" in fmt or "%Z" in fmt)
    has_offset = bool(st.str.contains(r"(?:Z|[+-]\d{2}:?\d{2})$", regex=True).any())
    t = _to_datetime(st, format="ISO8601", utc=has_offset)
    if t.isna().sum() > (st == "").sum():
        t2 = _to_datetime(st, utc=has_offset)
        if t2.notna().sum() > t.notna().sum():
            t = t2
    return t


def _localize(t: pd.Series, tz) -> pd.Series:
    """Naive local times -> UTC datetime64[ns] (aware times are only converted).

    Times outside the nanosecond range (years 1678-2261, e.g. "1" read as
    year 1) become NaT, so they count as bad times.
    """
    aware = t.dt.tz is not None
    if aware:
        t = t.dt.tz_convert("UTC").dt.tz_localize(None)
    t = t.where((t > _NS_MIN) & (t < _NS_MAX))
    if aware:
        pass
    elif isinstance(tz, pd.Timedelta):
        t = t - tz
    else:
        t = t.dt.tz_localize(tz, ambiguous="NaT", nonexistent="NaT").dt.tz_convert("UTC").dt.tz_localize(None)
    return t.astype("datetime64[ns]").dt.tz_localize("UTC")


def _read_table(text: str, path: str, m: dict) -> tuple[pd.DataFrame, bool, int, list[str], str]:
    """Strings table, whether it had a header, lines skipped as too long, warnings, delimiter."""
    comment = m.get("comment", "#")
    lines_iter = text.splitlines()
    skip = m.get("skip_rows", 0)
    # sample for sniffing: the first 50 non-comment, non-blank lines after skip_rows
    body = lines_iter[skip:]
    if comment:
        # whole-line comments only (a '#' inside a field is data): a C-level regex, no Python loop
        text_body = re.sub(rf"(?m)^[ \t]*{re.escape(comment)}[^\n]*(?:\n|$)", "", "\n".join(body))
    else:
        text_body = "\n".join(body)
    sample = [ln for ln in text_body.splitlines()[:200] if ln.strip()][:50]
    if not sample:
        raise ParseError(f"{path}: no data lines")
    delim = m.get("delimiter")
    if delim is None:
        delim = _sniff_delimiter(sample)
        if delim is None and all(len(ln.split()) < 2 for ln in sample):
            raise ParseError(f"{path}: not delimited text (found no column separator)")
    elif delim == "whitespace":
        delim = None
    if "header" in m:
        header = m["header"]
    else:
        first = next(csv.reader([sample[0]], delimiter=delim)) if delim else sample[0].split()
        header = _looks_like_header(first)
    kw = dict(
        dtype=str, na_filter=False, keep_default_na=False, skip_blank_lines=True,
        header=0 if header else None, on_bad_lines="warn", index_col=False,
    )  # fmt: skip
    if delim is None:
        kw["sep"] = r"\s+"
    else:
        kw["sep"] = delim
    warn_out: list[str] = []
    n_long = 0
    for quoting in (csv.QUOTE_MINIMAL, csv.QUOTE_NONE):
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            try:
                df = pd.read_csv(io.StringIO(text_body), quoting=quoting, **kw)
            except pd.errors.EmptyDataError as err:
                raise ParseError(f"{path}: no data rows") from err
            except pd.errors.ParserError as err:
                if quoting == csv.QUOTE_NONE:
                    raise ParseError(f"{path}: not readable as delimited text ({err})") from err
                warn_out.append(f"unbalanced quotes ({str(err).strip()}); read again ignoring quotes")
                continue
        n_long = sum(str(w.message).count("Skipping line") for w in caught)
        break
    if not header:
        df.columns = list(range(df.shape[1]))
    return df, header, n_long, warn_out, "whitespace" if delim is None else delim


def read_csv_log(path, *, mapping: dict | None = None, date: str | None = None) -> ReadResult:
    r"""Read a CSV / delimited-text GPS log into a raw table.

    Parameters
    ----------
    path : str or path-like
        The file.
    mapping : dict, optional
        The ``[ingest.csv]`` config table; keys and meaning in
        :data:`CSV_MAPPING_KEYS`.  Columns it does not name are recognised by
        header name (:data:`AUTO_NAMES`) when the file has a header.
    date : str, optional
        UTC date (``YYYY-MM-DD``) of the first row, for files whose times are
        times of day only (ingest's ``--date``); ignored when the file has dates.

    Returns
    -------
    ReadResult
        ``format="csv"``; ``df`` has :data:`~driftproc.io.base.RAW_COLUMNS`
        (``lat``/``lon`` degrees, ``alt`` m, ``sog`` m/s, ``cog`` degrees,
        ``h_acc`` m, ``time`` UTC), ``drifter`` when a drifter column is
        mapped or recognised, and the extra columns.  ``n_records`` counts
        data rows, ``n_bad`` the rows dropped.  ``info["columns"]`` says
        which file column fed which raw column.

    Raises
    ------
    ConfigError
        Unknown mapping key, bad value, or a column the file does not have.
    InputError
        The file cannot be read.
    ParseError
        No latitude/longitude columns, or no usable row.

    Examples
    --------
    >>> import tempfile, os
    >>> with tempfile.NamedTemporaryFile("w", suffix=".csv", delete=False) as f:
    ...     _ = f.write("utc,latitude,longitude,speed_kn\n2024-03-01T10:00:00Z,-31.95,115.75,2.0\n")
    >>> r = read_csv_log(f.name)
    >>> round(float(r.df.sog.iloc[0]), 4)  # knots, from the column name, to m/s
    1.0289
    >>> os.unlink(f.name)
    """
    m = _validate_mapping(mapping)
    if date is not None:
        try:
            date = pd.Timestamp(str(date)).normalize().tz_localize(None)
        except (ValueError, TypeError):
            raise ValueError(f"date {date!r} is not a date (use YYYY-MM-DD)") from None
    p = Path(path)
    try:
        raw = p.read_bytes()
    except OSError as err:
        raise InputError(f"{p}: cannot read ({err.strerror or err})") from err
    if not raw.strip():
        raise InputError(f"{p}: file is empty")
    text, n_ctrl = _decode(raw)
    df, header, n_long, warns, delim = _read_table(text, str(p), m)
    columns = list(df.columns)
    n = len(df)

    # -- which file column feeds which raw column ------------------------------
    cols: dict[str, int] = {}
    for key in COLUMN_KEYS:
        if m.get(key) is not None:
            cols[key] = _resolve(m[key], key, columns, header, str(p))
    if header:
        for key, i in _auto_columns(columns, set(cols.values())).items():
            cols.setdefault(key, i)
    if "lat" not in cols or "lon" not in cols:
        raise ParseError(
            f"{p}: no latitude/longitude columns found (columns: {', '.join(map(str, columns))}); "
            "give lat and lon in the [ingest.csv] mapping"
        )
    colname = {k: columns[i] for k, i in cols.items()}

    def strings(key: str) -> pd.Series:
        return df.iloc[:, cols[key]].astype(str)

    decimal = m.get("decimal", ".")
    bad: dict[str, np.ndarray] = {
        "bad_time": np.zeros(n, bool),
        "bad_number": np.zeros(n, bool),
        "bad_hemisphere": np.zeros(n, bool),
    }
    out: dict[str, np.ndarray] = {}
    flag = np.zeros(n, np.uint32)

    # -- numbers -----------------------------------------------------------------
    examples: dict[str, str] = {}  # reason -> one offending value and what was expected

    def example(reason: str, key: str, mask, expected: str) -> None:
        if reason not in examples and np.any(mask):
            i = int(np.flatnonzero(mask)[0])
            examples[reason] = f"{colname[key]} {str(df.iloc[i, cols[key]])!r} is not {expected}"

    for key in ("lat", "lon", "alt", "hdop", "n_sats", "fix_quality", "fix_mode", "h_acc", "sog", "cog"):
        if key in cols:
            v, b = _to_number(strings(key), decimal)
            out[key] = v
            bad["bad_number"] |= b
            example("bad_number", key, b, f"a number (decimal mark {decimal!r})")
    ddmm = m.get("coord_format", "degrees") == "ddmm"
    for key, hkey, pos, neg in (("lat", "lat_hemisphere", "N", "S"), ("lon", "lon_hemisphere", "E", "W")):
        v = out[key]
        if ddmm:
            with np.errstate(invalid="ignore"):
                conv = _ddmm_to_degrees(v)
            bad["bad_number"] |= np.isnan(conv) & ~np.isnan(v)
            v = conv
        if hkey in cols:
            sign, empty, b = _hemisphere(strings(hkey), pos, neg)
            bad["bad_hemisphere"] |= b | (empty & ~np.isnan(v) & (v != 0))
            example("bad_hemisphere", hkey, b | (empty & ~np.isnan(v) & (v != 0)), f"{pos} or {neg}")
            v = np.abs(v) * sign
        out[key] = v
    if "sog" in cols:
        unit = m.get("sog_unit")
        if unit is None:
            nm = _norm(colname["sog"])
            unit = "knots" if nm.endswith(("kn", "knots", "kt", "kts")) else (
                "km/h" if nm.endswith(("kmh", "kph")) else "m/s")  # fmt: skip
        out["sog"] = out["sog"] * _SOG_FACTORS[unit]

    # -- fix quality / mode --------------------------------------------------------
    q = out.pop("fix_quality", None)
    mode = out.pop("fix_mode", None)
    fq = np.full(n, int(FixQuality.UNKNOWN), np.float64) if q is None else np.where(np.isnan(q), -1, q)
    if mode is not None:
        known = ~np.isnan(mode)
        if q is None:
            fq = np.where(known & (mode >= 2), float(FixQuality.GPS), fq)
            fq = np.where(known & (mode < 2), float(FixQuality.NO_FIX), fq)
        flag |= np.where(known & (mode == 2), np.uint32(Flag.FIX_2D), np.uint32(0))
        flag |= np.where(known & (mode < 2), np.uint32(Flag.NO_FIX), np.uint32(0))
    bad["bad_number"] |= (fq < -1) | (fq > 8) | (fq != np.floor(fq))
    fq = np.clip(np.where(np.isfinite(fq), fq, -1), -1, 8)
    flag |= np.where(fq == FixQuality.NO_FIX, np.uint32(Flag.NO_FIX), np.uint32(0))
    out["fix_quality"] = fq
    if "n_sats" in out:
        ns = out["n_sats"]
        bad["bad_number"] |= (ns < 0) | (ns > 32767) | (ns != np.floor(ns))
        out["n_sats"] = np.where(np.isfinite(ns) & (ns >= 0) & (ns <= 32767), ns, -1)

    # -- time ----------------------------------------------------------------------
    info: dict[str, object] = {}
    extras_tod = None
    tz = _tz_offset_or_zone(m.get("timezone", "UTC"))
    tfmt, dfmt = m.get("time_format"), m.get("date_format")
    time = None
    if "time" in cols or "date" in cols:
        if "date" in cols and "time" in cols:
            ds, ts = strings("date"), strings("time")
            d = _parse_date(ds, dfmt)
            tod = _parse_tod(ts, tfmt)
            t = d + tod
            filled = ts.str.strip() != ""
            if tfmt is None and filled.any() and tod[filled].isna().mean() > 0.5:
                full = _parse_datetime(ts, None)  # the "time" column holds whole date-times
                if full[filled].notna().mean() > 0.5:
                    t = full
            bad["bad_time"] |= (t.isna() & ((ds.str.strip() != "") | (ts.str.strip() != ""))).to_numpy()
            time = _localize(t, tz)
        elif "time" in cols:
            ts = strings("time")
            sample = ts.str.strip()
            sample = sample[sample != ""].head(20)
            tod_only = (tfmt is not None and tfmt not in ("unix_s", "unix_ms")
                        and not _DATE_DIRECTIVES.search(tfmt)) or (
                tfmt is None and len(sample) > 0
                and (sample.str.match(_TOD_COLON) | sample.str.match(_TOD_HHMMSS)).mean() >= 0.5)  # fmt: skip
            if tod_only:
                tod = _parse_tod(ts, tfmt)
                extras_tod = (tod.dt.total_seconds()).to_numpy(dtype=float, na_value=np.nan)
                info["time_of_day_only"] = True
                if date is not None:
                    # the first row is on `date`; a time of day that falls back by more than
                    # 12 h is taken as a 00:00 wrap onto the next day
                    tod_s = pd.Series(extras_tod).ffill()
                    wraps = (tod_s.diff() < -43200.0).cumsum().to_numpy()
                    t = date + pd.to_timedelta(wraps, unit="D") + tod
                    time = _localize(t, tz)
                else:
                    time = pd.Series(pd.NaT, index=ts.index, dtype="datetime64[ns, UTC]")
                    flag |= np.uint32(Flag.NO_DATE)
                    warns.append(
                        "no date in file: times of day only (kept in column time_of_day_s, time NaT, "
                        "flag NO_DATE); give --date YYYY-MM-DD for the first day"
                    )
                bad["bad_time"] |= (tod.isna() & (ts.str.strip() != "")).to_numpy()
            else:
                t = _parse_datetime(ts, tfmt)
                time = _localize(t, tz)
                bad["bad_time"] |= (time.isna() & (ts.str.strip() != "")).to_numpy()
        else:  # a date without a time: midnight of that day
            ds = strings("date")
            time = _localize(_parse_date(ds, dfmt), tz)
            bad["bad_time"] |= (time.isna() & (ds.str.strip() != "")).to_numpy()
            warns.append("date column without a time column: every row is at 00:00 of its date")

    if bad["bad_time"].any():
        if tfmt in ("unix_s", "unix_ms"):
            unit = "seconds" if tfmt == "unix_s" else "milliseconds"
            expected = f"Unix time in {unit} (time_format {tfmt!r})"
        elif tfmt:
            expected = f"in the time_format {tfmt!r}"
        elif info.get("time_of_day_only"):
            expected = "a time of day HH:MM:SS[.f] or hhmmss[.ss]"
        else:
            expected = ("an ISO 8601 date-time such as 2024-03-01T08:47:30Z (set [ingest.csv] time_format, "
                        "e.g. \"%d/%m/%Y %H:%M:%S\", for another layout)")
        if "date" in cols and "time" in cols:
            i = int(np.flatnonzero(bad["bad_time"])[0])
            examples["bad_time"] = (f"{colname['date']} {str(df.iloc[i, cols['date']])!r} with "
                                    f"{colname['time']} {str(df.iloc[i, cols['time']])!r} is not a date "
                                    "(ISO 8601"
                                    + (f" or date_format {dfmt!r}" if dfmt else "") + ") and " + expected)
        else:
            example("bad_time", "time" if "time" in cols else "date", bad["bad_time"], expected)

    # -- keep rows -----------------------------------------------------------------
    order = ("bad_time", "bad_number", "bad_hemisphere")
    any_bad = np.zeros(n, bool)
    bad_reasons: dict[str, int] = {}
    for r in order:
        k = int((bad[r] & ~any_bad).sum())
        if k:
            bad_reasons[r] = k
        any_bad |= bad[r]
    if n_long:
        bad_reasons["too_many_fields"] = n_long
    if n_ctrl:
        bad_reasons["control_bytes"] = n_ctrl
        examples["control_bytes"] = "a control byte (e.g. NUL) inside a field"
    keep = ~any_bad
    nk = int(keep.sum())
    raw_cols = {k: np.asarray(v)[keep] for k, v in out.items() if k in RAW_COLUMNS}
    raw_cols["flag"] = flag[keep]
    if time is not None:
        raw_cols["time"] = time[keep].reset_index(drop=True)
    extras: dict[str, object] = {}
    if "drifter" in cols:
        extras["drifter"] = strings("drifter")[keep].str.strip().reset_index(drop=True).astype(object).to_numpy()
    if extras_tod is not None:
        extras["time_of_day_s"] = extras_tod[keep]
    used = set(cols.values())
    keep_extra = m.get("extra_columns", "all")
    prefix = m.get("extra_prefix", "")
    for i, c in enumerate(columns):
        if i in used or keep_extra == "none":
            continue
        if isinstance(keep_extra, list) and str(c) not in keep_extra:
            continue
        name = f"{prefix}{c}" if header else f"{prefix}col{i}"
        if name in RAW_COLUMNS or name == "drifter" or name in extras:
            name = f"csv_{name}"
        extras[name] = _extra_values(df.iloc[:, i][keep].reset_index(drop=True), decimal)
    if isinstance(keep_extra, list):
        missing = [c for c in keep_extra if c not in map(str, columns)]
        if missing:
            raise ConfigError(f"[ingest.csv] extra_columns: no column {', '.join(missing)} in {p}")

    n_bad = int(any_bad.sum()) + n_long + n_ctrl

    def why() -> str:
        return "; ".join(f"{k} {v}" + (f": e.g. {examples[k]}" if k in examples else "")
                         for k, v in bad_reasons.items())

    if nk == 0:
        raise ParseError(f"{p}: no usable row ({n + n_long + n_ctrl} data rows, all bad: {why()})")
    info["columns"] = {k: str(v) for k, v in colname.items()}
    info["delimiter"] = delim
    out_df = make_raw(nk, **raw_cols, **extras)
    if n_bad:
        warns.append(f"{n_bad} bad rows skipped ({why()})")
    return ReadResult(
        df=out_df,
        path=str(p),
        format="csv",
        n_records=n + n_long + n_ctrl,
        n_bad=n_bad,
        bad_reasons=bad_reasons,
        warnings=warns,
        info=info,
    )
