"""Ingest stage: raw logs in, one QC'd UTM track table out.

The readers (:mod:`driftproc.io`) only decode.  This module does, once for
every format:

1. drifter ids (file stem, mapped by ``[ingest.drifters]``, or the data's own);
2. time QC, per drifter in record order: receiver placeholder dates
   (1980-01-05/06 defaults, dates before ``min_valid_date`` such as GPS
   week-rollover dates 1024 weeks off, dates in the future), duplicated epochs
   and epochs whose time goes backwards are flagged;
3. fix QC: no fix, estimated/simulated fixes, missing positions, HDOP above
   ``max_hdop``, fewer than ``min_sats`` satellites, receiver accuracy above
   ``max_h_acc_m``; which reasons *reject* is configurable (``reject``);
   rejected fixes stay in the table with ``rejected`` true;
4. projection to UTM, one zone for the whole deployment from the median
   accepted position (``epsg`` overrides), and an optional local
   shore-aligned frame (x cross-shore positive onshore, y longshore);
5. deployment windows: fixes outside every in-water window of their drifter
   get ``OUT_OF_WATER``.  The windows come from a deployment sheet
   (``deployments``, :mod:`driftproc.io.sheet`) or, with ``window = "auto"``
   (the default), from the automatic in-water detection of
   :mod:`driftproc.stages.window` (stationary on land, in a vehicle, walked or
   carried); ``window = "none"`` takes every fix as in the water;
6. position spikes inside the windows (``spikes``, :mod:`driftproc.stages.spikes`)
   get ``SPIKE``.

Nothing is ever deleted: the table has one row per decoded epoch.  The
windows used and every cut (drifter, start, end, kind, why) are in
``IngestResult.windows``, ``.cuts`` and ``.spikes`` and in the stage file's
metadata (``meta.extra["windows"]``).
"""

from __future__ import annotations

import datetime as _dt
import logging
import os
import re
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from driftproc import geo
from driftproc._background import import_in_background
from driftproc.errors import ConfigError, DriftprocError, InputError, ParseError
from driftproc.io.base import NAT, Codes, ReadResult, columns_to_frame, concat_columns, frame_to_columns, take_columns
from driftproc.io.stagefile import StageMeta, provenance_record
from driftproc.schema import COLUMNS, DEFAULT_REJECT, Flag, flag_names, flags_from_names
from driftproc.stages.window import median

__all__ = ["IngestConfig", "IngestResult", "ingest", "read_log", "read_file", "format_report",
           "apply_qc", "apply_windows", "expand_inputs", "WINDOW_MODES"]

if TYPE_CHECKING:  # pandas only where a DataFrame is asked for (0.5-0.65 s of start-up)
    from collections.abc import Callable

    import pandas as pd

log = logging.getLogger(__name__)

FORMATS = ("auto", "nmea", "csv", "gpx", "ubx")
#: values of ``[ingest] window``
WINDOW_MODES = ("auto", "none")
DAY_NS = 86400 * 10**9
#: days since 1970 of 1980-01-05, the GPS epoch that receivers report before their first fix
_D1980 = int(np.datetime64("1980-01-05", "D").astype(np.int64))
_ISO_DATE = re.compile(r"\d{4}-\d{2}-\d{2}")


@dataclass
class IngestConfig:
    """Parameters of the ingest stage (the ``[ingest]`` config table).

    Attributes
    ----------
    format : str
        ``auto`` (detect from content), ``nmea``, ``csv``, ``gpx`` or ``ubx``.
    checksum : str
        NMEA checksum policy: ``verify`` (when present), ``require``, ``ignore``.
    date : str or None
        UTC date (YYYY-MM-DD) of the first epoch, for NMEA logs without RMC/ZDA.
    max_hdop : float
        HDOP above this flags HIGH_HDOP (default 5.0: above it a 1-2 m receiver
        error grows past ~5-10 m).
    min_sats : int
        Fewer satellites flag FEW_SATS (default 4, the minimum for a 3-D fix).
    max_h_acc_m : float or None
        Receiver horizontal accuracy (m) above this flags HIGH_H_ACC.
    reject : list of str
        Flag names that reject a fix (default :data:`DEFAULT_REJECT`).
    min_valid_date : str
        Dates before this are receiver placeholders or week-rollover dates.
    epsg : int or None
        Force a projected CRS instead of the automatic UTM zone.
    drifters : dict
        Map file stem -> drifter id.
    frame : dict or None
        Local frame: ``origin_lat``, ``origin_lon`` (degrees), ``shore_normal_deg``
        (bearing of the onshore direction, degrees clockwise from north).
    csv : dict
        Column mapping for CSV logs (see :mod:`driftproc.io.csvlog`).
    deployments : str or None
        Deployment sheet (CSV ``drifter,deployed,recovered``, see
        :mod:`driftproc.io.sheet`): fixes outside their drifter's rows get
        OUT_OF_WATER.  Drifters the sheet does not list fall back to ``window``.
    deployments_timezone : str, float or None
        Zone of sheet times written without one (default UTC), e.g. ``"+08:00"``.
    window : {"auto", "none"}
        Without a sheet row: ``auto`` detects the in-water windows
        (:mod:`driftproc.stages.window`); ``none`` keeps every fix.
    window_params : dict
        Thresholds of the automatic detection (keys of
        :class:`driftproc.stages.window.WindowParams`).
    spikes : bool
        Flag position spikes inside the windows (default true).
    spike_params : dict
        Thresholds of the spike detector (keys of
        :class:`driftproc.stages.spikes.SpikeParams`).
    """

    format: str = "auto"
    checksum: str = "verify"
    date: str | None = None
    max_hdop: float = 5.0
    min_sats: int = 4
    max_h_acc_m: float | None = None
    reject: list = field(default_factory=lambda: list(DEFAULT_REJECT))
    min_valid_date: str = "2000-01-01"
    epsg: int | None = None
    drifters: dict = field(default_factory=dict)
    frame: dict | None = None
    csv: dict = field(default_factory=dict)
    deployments: str | None = None
    deployments_timezone: str | float | None = None
    window: str = "auto"
    window_params: dict = field(default_factory=dict)
    spikes: bool = True
    spike_params: dict = field(default_factory=dict)

    @classmethod
    def from_dict(cls, d: dict | None, source: str = "config") -> IngestConfig:
        d = dict(d or {})
        known = {f for f in cls.__dataclass_fields__}
        for k in d:
            if k not in known:
                raise ConfigError(
                    f"{source}: unknown key '{k}' in [ingest]; known keys: {', '.join(sorted(known))}"
                )
        cfg = cls(**d)
        cfg.validate()
        return cfg

    def validate(self) -> None:
        if self.format not in FORMATS:
            raise ConfigError(f"format must be one of {', '.join(FORMATS)}, not {self.format!r}")
        if self.checksum not in ("verify", "require", "ignore"):
            raise ConfigError(f"checksum must be verify, require or ignore, not {self.checksum!r}")
        flags_from_names(self.reject)
        if not (self.max_hdop >= 0):
            raise ConfigError(f"max_hdop must be >= 0, not {self.max_hdop!r}")
        if not (self.min_sats >= 0):
            raise ConfigError(f"min_sats must be >= 0, not {self.min_sats!r}")
        if self.max_h_acc_m is not None and not (self.max_h_acc_m > 0):
            raise ConfigError(f"max_h_acc_m must be > 0 m, not {self.max_h_acc_m!r}")
        if self.frame is not None:
            fr = dict(self.frame)
            need = {"origin_lat", "origin_lon", "shore_normal_deg"}
            unknown = set(fr) - need
            if unknown:
                raise ConfigError(f"unknown key '{sorted(unknown)[0]}' in [ingest.frame]; known keys: "
                                  + ", ".join(sorted(need)))
            missing = need - set(fr)
            if missing:
                raise ConfigError(f"[ingest.frame] needs {', '.join(sorted(missing))}")
        try:
            _day_ns(self.min_valid_date)
        except ValueError:
            raise ConfigError(f"min_valid_date {self.min_valid_date!r} is not a date") from None
        if self.window not in WINDOW_MODES:
            raise ConfigError(f"window must be one of {', '.join(WINDOW_MODES)}, not {self.window!r}")
        if not isinstance(self.spikes, bool):
            raise ConfigError(f"spikes must be true or false, not {self.spikes!r}")
        if self.deployments is not None and not isinstance(self.deployments, (str, os.PathLike)):
            raise ConfigError(f"deployments must be the path of a deployment sheet, not {self.deployments!r}")
        self.window_parameters()
        self.spike_parameters()

    def window_parameters(self):
        """The automatic detection's thresholds (:class:`~driftproc.stages.window.WindowParams`)."""
        from driftproc.stages.window import WindowParams

        return _params(WindowParams, self.window_params, "window_params")

    def spike_parameters(self):
        """The spike detector's thresholds (:class:`~driftproc.stages.spikes.SpikeParams`)."""
        from driftproc.stages.spikes import SpikeParams

        return _params(SpikeParams, self.spike_params, "spike_params")


def _params(cls, d, table: str):
    if not isinstance(d, dict):
        raise ConfigError(f"[ingest.{table}] must be a table of keys, got {d!r}")
    known = tuple(cls.__dataclass_fields__)
    for k in d:
        if k not in known:
            raise ConfigError(f"unknown key '{k}' in [ingest.{table}]; known keys: {', '.join(known)}")
    try:
        return cls(**d)
    except (TypeError, ValueError) as e:
        raise ConfigError(f"[ingest.{table}]: {e}") from None


class IngestResult:
    """What :func:`ingest` returns.

    Attributes
    ----------
    columns : dict
        The track table as numpy columns (:mod:`driftproc.io.base`: ``time`` datetime64[ns]
        UTC, ``drifter``/``source`` :class:`~driftproc.io.base.Codes`), sorted by drifter and
        time; what ``driftproc ingest`` writes (:func:`driftproc.io.stagefile.write_stage_columns`).
    track : DataFrame
        The same table as a DataFrame (schema columns), built on first access without copying
        the columns: its numeric and boolean columns share memory with ``columns`` (an edit in
        place of one shows in the other; ``track.copy()`` first to edit one alone).
    meta : StageMeta
        Provenance payload for the stage file (history record included).
    files : list of dict
        Per-file report (format, records, bad records by reason, fixes).
    drifters : list of dict
        Per-drifter summary (fixes, kept, rejected by reason, span, gaps, rate).
    errors : list of (str, str)
        Files that could not be read, with the reason.
    windows : list of dict
        The in-water windows used: ``drifter``, ``start``, ``end`` (ISO 8601
        UTC), ``source`` (``"sheet"``, ``"auto"`` or ``"none"``).
    cuts : list of dict
        Every stretch cut as out of the water: ``drifter``, ``start``, ``end``,
        ``kind`` (``stationary``, ``walking``, ``vehicle``, ``short`` from the
        automatic detection; ``outside_sheet`` from a sheet), ``why``, ``fixes``.
    spikes : list of dict
        Every spike run flagged (and jump reported): ``drifter``, ``start``,
        ``end``, ``kind`` (``spike`` or ``jump``), ``why``, ``fixes``,
        ``offset_m``, ``flagged``.
    """

    def __init__(self, track: pd.DataFrame | None = None, meta: StageMeta | None = None, files: list | None = None,
                 drifters: list | None = None, errors: list | None = None, windows: list | None = None,
                 cuts: list | None = None, spikes: list | None = None, *, columns: dict | None = None):
        if track is None and columns is None:
            raise ValueError("IngestResult needs track or columns")
        if meta is None:
            raise ValueError("IngestResult needs meta")
        self._track = track
        self._columns = columns
        self.meta = meta
        self.files = [] if files is None else files
        self.drifters = [] if drifters is None else drifters
        self.errors = [] if errors is None else errors
        self.windows = [] if windows is None else windows
        self.cuts = [] if cuts is None else cuts
        self.spikes = [] if spikes is None else spikes

    @property
    def track(self) -> pd.DataFrame:
        if self._track is None:
            self._track = columns_to_frame(self._columns or {})
        return self._track

    @track.setter
    def track(self, value: pd.DataFrame) -> None:
        self._track = value
        self._columns = None  # the columns described the old table

    @property
    def columns(self) -> dict:
        if self._columns is None:
            cols = frame_to_columns(self.track)
            for c in ("drifter", "source"):
                if c in cols:
                    cols[c] = _drifter_codes(self.track, c)
            self._columns = cols
        return self._columns

    @property
    def crs_epsg(self) -> int | None:
        return self.meta.crs_epsg

    def _rejected_flag(self) -> tuple[np.ndarray, np.ndarray]:
        if self._columns is not None:
            return np.asarray(self._columns["rejected"], bool), np.asarray(self._columns["flag"], np.uint32)
        tr = self.track
        if not len(tr):
            return np.zeros(0, bool), np.zeros(0, np.uint32)
        return tr["rejected"].to_numpy(bool), tr["flag"].to_numpy(np.uint32)

    @property
    def usable(self) -> int:
        """Number of fixes not rejected."""
        rej, _ = self._rejected_flag()
        return int((~rej).sum())

    def require_usable(self) -> None:
        """Raise :class:`~driftproc.errors.ParseError` (one line) when no fix at all is usable."""
        if self.usable:
            return
        rej, flag = self._rejected_flag()
        why = _top_reasons(rej, flag)
        names = ", ".join(Path(f["file"]).name for f in self.files) or "the inputs"
        raise ParseError(f"no usable fix in {names}: {rej.size} fixes, all rejected"
                         + (f" ({why})" if why else ""))


# ----------------------------------------------------------------------------- inputs
#: suffixes in a deployment folder that are never logs (notes, configs, driftproc's own outputs)
_NOT_LOGS = (".md", ".txt", ".json", ".toml", ".yaml", ".yml", ".parquet", ".png", ".gif", ".nc",
             ".geojson", ".pdf")
#: file names in a deployment folder that are never logs (the deployment sheet)
NOT_LOG_NAMES = ("deployments.csv",)


def is_log_candidate(p: Path) -> bool:
    """Whether a file in a folder is read as a log: regular, not hidden, not a note/config/output/sheet."""
    return (p.is_file() and not p.name.startswith(".") and p.suffix.lower() not in _NOT_LOGS
            and p.name.lower() not in NOT_LOG_NAMES)


def expand_inputs(paths) -> list[Path]:
    """Files named, and the log files inside folders named (:func:`is_log_candidate`), sorted."""
    out: list[Path] = []
    for p in paths:
        p = Path(p)
        if p.is_dir():
            kids = sorted(q for q in p.iterdir() if is_log_candidate(q))
            if not kids:
                raise InputError(f"{p}: folder holds no log files")
            out.extend(kids)
        else:
            out.append(p)
    return out


def _detect(path: Path) -> str:
    from driftproc.io.detect import detect_format

    return detect_format(path)


def read_file(path: str | os.PathLike, cfg: IngestConfig) -> ReadResult:
    """Decode one file with the reader for its format (detected when ``auto``)."""
    path = Path(path)
    if not path.exists():
        raise InputError(f"{path}: no such file")
    if path.is_dir():
        raise InputError(f"{path}: is a folder")
    if path.stat().st_size == 0:
        raise InputError(f"{path}: file is empty")
    fmt = cfg.format if cfg.format != "auto" else _detect(path)
    if fmt == "nmea":
        from driftproc.io.nmea import read_nmea

        return read_nmea(path, checksum=cfg.checksum, date=cfg.date)
    if fmt == "csv":
        from driftproc.io.csvlog import read_csv_log

        return read_csv_log(path, mapping=cfg.csv or None, date=cfg.date)
    if fmt == "gpx":
        from driftproc.io.gpx import read_gpx

        return read_gpx(path)
    if fmt == "ubx":
        from driftproc.io.ubx import read_ubx

        return read_ubx(path)
    if fmt == "parquet":
        raise InputError(f"{path}: is a Parquet file, not a raw log (stage files are read by later stages)")
    raise InputError(f"{path}: unrecognised format {fmt!r}")


# ----------------------------------------------------------------------------- QC
def _day_ns(value) -> int:
    """``pd.Timestamp(value, tz="UTC").value`` without pandas for a plain ISO date (pandas reads the rest)."""
    if isinstance(value, str) and _ISO_DATE.fullmatch(value) and 1678 <= int(value[:4]) <= 2261:
        try:
            return int(np.datetime64(value, "ns").astype(np.int64))
        except ValueError:
            pass
    import pandas as pd

    return int(pd.Timestamp(value, tz="UTC").value)


def _time_qc(t_ns: np.ndarray, valid: np.ndarray, min_ns: int, max_ns: int) -> np.ndarray:
    """Time flags of one drifter's records in record order (vectorised)."""
    n = t_ns.size
    flag = np.zeros(n, np.uint32)
    placeholder = valid & ((t_ns < min_ns) | (t_ns > max_ns))
    day = np.where(valid, t_ns // DAY_NS, 0)
    placeholder |= valid & ((day == _D1980) | (day == _D1980 + 1))
    flag[placeholder] |= np.uint32(Flag.PLACEHOLDER_DATE)
    ok = valid & ~placeholder
    if ok.any():
        tt = np.where(ok, t_ns, np.iinfo(np.int64).min)
        prev_max = np.empty(n, np.int64)
        prev_max[0] = np.iinfo(np.int64).min
        if n > 1:
            prev_max[1:] = np.maximum.accumulate(tt)[:-1]
        dup = ok & (t_ns == prev_max)
        back = ok & (t_ns < prev_max)
        flag[dup] |= np.uint32(Flag.DUPLICATE_EPOCH)
        flag[back] |= np.uint32(Flag.TIME_BACKWARDS)
    return flag


def qc_columns(cols: dict, cfg: IngestConfig, now_ns: int | None = None) -> tuple[np.ndarray, np.ndarray]:
    """QC flags and ``rejected`` of raw columns (one drifter or many), in record order.

    The numpy core of :func:`apply_qc`: ``cols`` are raw columns (:func:`driftproc.io.base.raw_columns`)
    plus ``drifter`` (a :class:`~driftproc.io.base.Codes`); ``now_ns`` is the time that
    dates in the future are measured against (default: the clock).  Returns ``(flag, rejected)``.
    """
    flag = np.asarray(cols["flag"], np.uint32).copy()
    lat = np.asarray(cols["lat"], np.float64)
    lon = np.asarray(cols["lon"], np.float64)
    nopos = ~np.isfinite(lat) | ~np.isfinite(lon) | (np.abs(lat) > 90) | (np.abs(lon) > 180)
    nopos |= (lat == 0) & (lon == 0)  # "null island": a receiver default, not a position
    flag[nopos] |= np.uint32(Flag.NO_POSITION)
    q = np.asarray(cols["fix_quality"]).astype(np.int8)
    flag[q == 0] |= np.uint32(Flag.NO_FIX)
    flag[np.isin(q, (6, 7, 8))] |= np.uint32(Flag.SIMULATED)
    flag[q == 2] |= np.uint32(Flag.DGPS)
    flag[np.isin(q, (4, 5))] |= np.uint32(Flag.RTK)
    hdop = np.asarray(cols["hdop"], np.float64)
    flag[np.isfinite(hdop) & (hdop > cfg.max_hdop)] |= np.uint32(Flag.HIGH_HDOP)
    ns = np.asarray(cols["n_sats"]).astype(np.int64)
    flag[(ns >= 0) & (ns < cfg.min_sats)] |= np.uint32(Flag.FEW_SATS)
    if cfg.max_h_acc_m is not None:
        ha = np.asarray(cols["h_acc"], np.float64)
        flag[np.isfinite(ha) & (ha > cfg.max_h_acc_m)] |= np.uint32(Flag.HIGH_H_ACC)

    t = cols["time"]
    valid = ~np.isnat(t)
    t_ns = np.where(valid, t.view(np.int64), 0)
    flag[~valid] |= np.uint32(Flag.NO_DATE)
    min_ns = _day_ns(cfg.min_valid_date)
    max_ns = (time.time_ns() if now_ns is None else int(now_ns)) + DAY_NS
    codes = cols["drifter"].first_use().codes
    if codes.size and codes.max() == 0:  # one drifter (the usual file): no selection needed
        flag |= _time_qc(t_ns, valid, min_ns, max_ns)
    else:
        for k in range(int(codes.max()) + 1 if codes.size else 0):
            sel = np.flatnonzero(codes == k)
            flag[sel] |= _time_qc(t_ns[sel], valid[sel], min_ns, max_ns)
    return flag, (flag & np.uint32(flags_from_names(cfg.reject))) != 0


def _drifter_codes(df: pd.DataFrame, column: str = "drifter") -> Codes:
    """A string column (``drifter``) of a DataFrame as :class:`Codes` (first-use order)."""
    import pandas as pd

    codes, uniq = pd.factorize(df[column], sort=False)
    return Codes(codes.astype(np.int32), [str(x) for x in uniq])


def apply_qc(raw: pd.DataFrame, cfg: IngestConfig, now: pd.Timestamp | None = None) -> pd.DataFrame:
    """Add QC flags and ``rejected`` to a raw table (one drifter or many), in record order.

    Parameters
    ----------
    raw : DataFrame
        Raw columns of :mod:`driftproc.io.base` plus ``drifter``, in record order.
    cfg : IngestConfig
        Thresholds and the rejecting flags.
    now : Timestamp, optional
        Dates more than a day after it are placeholders (default: the clock).

    Returns
    -------
    DataFrame
        A copy with ``flag`` completed and ``rejected`` added.
    """
    cols = frame_to_columns(raw[["time", "lat", "lon", "fix_quality", "hdop", "n_sats", "h_acc", "flag"]])
    cols["drifter"] = _drifter_codes(raw)
    flag, rejected = qc_columns(cols, cfg, None if now is None else now.value)
    df = raw.copy(deep=False)  # new columns only; the input is not modified
    df["flag"] = flag
    df["rejected"] = rejected
    return df


def _frame_xy(e, n, frame: dict, epsg: int):
    from driftproc.stages.frame import to_local

    oe, on = geo.project([frame["origin_lat"]], [frame["origin_lon"]], epsg)
    return to_local(e, n, origin_e=float(oe[0]), origin_n=float(on[0]),
                    shore_normal_deg=float(frame["shore_normal_deg"]))


def _sort_order(cols: dict) -> np.ndarray | None:
    """Row order by drifter, then time with NaT last, stable (record order breaks ties); None if sorted."""
    rank = cols["drifter"].sort_rank()
    t = cols["time"].view(np.int64)
    tv = np.where(t == NAT, np.iinfo(np.int64).max, t)
    d = np.diff(rank)
    if not np.any(d < 0) and not np.any((d == 0) & (np.diff(tv) < 0)):
        return None
    return np.lexsort((tv, rank))


def _order_columns(cols: dict) -> dict:
    first = [c for c in COLUMNS if c in cols]
    rest = [c for c in cols if c not in COLUMNS]
    return {c: cols[c] for c in first + rest}


def _groups(codes: np.ndarray) -> list[tuple[int, int]]:
    """(start, end) of each run of equal codes (the rows of a drifter, grouped)."""
    bounds = np.flatnonzero(np.diff(codes)) + 1
    return list(zip(np.r_[0, bounds].tolist(), np.r_[bounds, codes.size].tolist()))


def _summaries(cols: dict, reject_mask: int = -1) -> list[dict]:
    """Per-drifter summaries of a table grouped by drifter, in drifter name order."""
    dr = cols["drifter"]
    rank = dr.sort_rank()
    out = []
    for a, b in sorted(_groups(rank), key=lambda ab: rank[ab[0]]):
        out.append(_drifter_summary(dr.names[dr.codes[a]], cols["time"][a:b].view(np.int64),
                                    cols["rejected"][a:b], cols["flag"][a:b], reject_mask))
    return out


def _drifter_summary(name: str, t_all: np.ndarray, rejected: np.ndarray, flag: np.ndarray,
                     reject_mask: int = -1) -> dict:
    rejected = np.asarray(rejected, bool)
    kept_t = t_all[~rejected]
    out: dict[str, Any] = {
        "drifter": str(name),
        "fixes": int(t_all.size),
        "kept": int(kept_t.size),
        "rejected": int(rejected.sum()),
    }
    reasons: dict[str, int] = {}
    fl = np.asarray(flag, np.uint32)[rejected]
    for f in Flag:
        if not (int(f) & reject_mask):
            continue  # advisory flags on rejected fixes are not why they were rejected
        c = int(np.count_nonzero(fl & np.uint32(f)))
        if c:
            reasons[str(f.name)] = c
    out["rejected_by_reason"] = reasons
    adv = {}
    fl_all = np.asarray(flag, np.uint32)
    for f in (Flag.HIGH_HDOP, Flag.FEW_SATS, Flag.HIGH_H_ACC, Flag.FIX_2D, Flag.DGPS, Flag.RTK):
        c = int(np.count_nonzero(fl_all & np.uint32(f)))
        if c:
            adv[f.name] = c
    out["flagged"] = adv
    if kept_t.size >= 2:
        t = kept_t
        dt = np.diff(t) / 1e9
        med = float(median(dt))
        out["start"] = _iso(t[0])
        out["end"] = _iso(t[-1])
        out["duration_s"] = float((t[-1] - t[0]) / 1e9)
        out["interval_s"] = med
        out["rate_hz"] = (1.0 / med) if med > 0 else None
        gaps = dt > 1.5 * med
        out["gaps"] = int(gaps.sum())
        out["longest_gap_s"] = float(dt.max()) if len(dt) else 0.0
    else:
        out.update(start=None, end=None, duration_s=0.0, interval_s=None, rate_hz=None, gaps=0,
                   longest_gap_s=0.0)
    return out


def _top_reasons(rejected: np.ndarray, flag: np.ndarray, k: int = 3) -> str:
    """The ``k`` commonest rejection reasons of a table: ``"OUT_OF_WATER 3000, NO_FIX 5"``."""
    fl = np.asarray(flag, np.uint32)[np.asarray(rejected, bool)]
    counts = {f.name: int(np.count_nonzero(fl & np.uint32(f))) for f in Flag}
    top = sorted(((c, n) for n, c in counts.items() if c), reverse=True)[:k]
    return ", ".join(f"{n} {c}" for c, n in top)


_EPOCH = _dt.datetime(1970, 1, 1, tzinfo=_dt.UTC)


def _iso(ns: int) -> str:
    """``pd.Timestamp(ns, tz="UTC").isoformat()`` without pandas (nanoseconds when there are any)."""
    ns = int(ns)
    if ns == NAT:
        return "NaT"
    s, rem = divmod(ns, 10**9)
    us, sub = divmod(rem, 1000)
    text = (_EPOCH + _dt.timedelta(seconds=s, microseconds=us)).isoformat()
    if sub:
        head, zone = text[:-6], text[-6:]
        if us == 0:
            head += ".000000"
        text = f"{head}{sub:03d}{zone}"
    return text


def apply_windows(df: pd.DataFrame, cfg: IngestConfig) -> tuple[pd.DataFrame, dict]:
    """Deployment windows (OUT_OF_WATER) and spikes (SPIKE) on a sorted, projected track table.

    Parameters
    ----------
    df : DataFrame
        Sorted by drifter then time, with ``easting``, ``northing``, ``flag``
        and ``rejected`` (:func:`apply_qc` and the projection done).
    cfg : IngestConfig
        ``deployments``, ``deployments_timezone``, ``window``,
        ``window_params``, ``spikes``, ``spike_params`` and ``reject``.

    Returns
    -------
    df : DataFrame
        A new table with ``flag`` and ``rejected`` updated (nothing removed).
    report : dict
        ``mode``, ``sheet``, ``windows``, ``cuts``, ``spikes`` (see
        :class:`IngestResult`) and ``warnings``.

    Raises
    ------
    SheetError
        A bad sheet, or a sheet none of whose drifters has a log.
    """
    cols = frame_to_columns(df[["time", "easting", "northing", "flag", "rejected"]])
    cols["drifter"] = _drifter_codes(df)
    flag, rejected, report = windows_columns(cols, cfg)
    out = df.copy(deep=False)
    out["flag"] = flag
    out["rejected"] = rejected
    return out, report


def windows_columns(cols: dict, cfg: IngestConfig) -> tuple[np.ndarray, np.ndarray, dict]:
    """The numpy core of :func:`apply_windows`: ``(flag, rejected, report)`` of sorted, projected columns."""
    from driftproc.stages.spikes import spike_mask
    from driftproc.stages.window import in_water_mask, mask_to_windows, windows_to_mask

    wparams, sparams = cfg.window_parameters(), cfg.spike_parameters()
    sheet_w: dict = {}
    warnings: list[str] = []
    dr = cols["drifter"].first_use()
    if cfg.deployments is not None:
        from driftproc.io.sheet import SheetError, read_sheet, windows_by_drifter

        sheet = read_sheet(cfg.deployments, timezone=cfg.deployments_timezone)
        sheet_w = windows_by_drifter(sheet)
        logged = {str(x) for x in dr.names}
        unknown = sorted(set(sheet_w) - logged)
        if unknown and len(unknown) == len(sheet_w):
            raise SheetError(f"{cfg.deployments}: unknown drifter(s) {', '.join(unknown)}: no log has these "
                             f"ids (logged: {', '.join(sorted(logged))}); map file stems in "
                             "[ingest.drifters]")
        for d in unknown:
            warnings.append(f"{cfg.deployments}: drifter {d} has sheet rows but no log")
        for d in sorted(logged - set(sheet_w)):
            warnings.append(f"drifter {d} has logs but no row in {cfg.deployments}: "
                            + ("its windows are detected automatically" if cfg.window == "auto"
                               else "every fix is taken as in the water (window = none)"))
    flag = np.asarray(cols["flag"], np.uint32).copy()
    t_all = cols["time"].view(np.int64)
    has_t = t_all != NAT
    e_all = np.asarray(cols["easting"], np.float64)
    n_all = np.asarray(cols["northing"], np.float64)
    ok_all = ~np.asarray(cols["rejected"], bool) & has_t & np.isfinite(e_all) & np.isfinite(n_all)
    codes, names = dr.codes, dr.names
    windows, cuts, spikes = [], [], []
    oow_bit, spk_bit = np.uint32(Flag.OUT_OF_WATER), np.uint32(Flag.SPIKE)
    for a, b in _groups(codes):  # per drifter; vectorised inside
        if b <= a:
            continue
        did = str(names[codes[a]])
        sl = slice(a, b)
        ok = np.flatnonzero(ok_all[sl])
        t = t_all[sl]
        src = "sheet" if did in sheet_w else cfg.window
        if src == "sheet":
            w = sheet_w[did]
            inside = windows_to_mask(t, w) & has_t[sl]
            runs = np.diff(np.r_[0, (~inside & has_t[sl]).astype(np.int8), 0])
            for i, j in zip(np.flatnonzero(runs == 1), np.flatnonzero(runs == -1)):
                cuts.append({"drifter": did, "start": _iso(t[i]), "end": _iso(t[j - 1]),
                             "kind": "outside_sheet",
                             "why": f"outside every row of {Path(str(cfg.deployments)).name} for {did}",
                             "fixes": int(j - i)})
        elif src == "auto" and ok.size >= 3:
            keep, _, cl = in_water_mask(t[ok] / 1e9, e_all[sl][ok], n_all[sl][ok], wparams)
            if not keep.any():
                warnings.append(f"drifter {did}: no in-water period found (the whole record is "
                                f"{', '.join(sorted({c['kind'] for c in cl}))}); window not applied: "
                                "give a deployment sheet, or --window none for a stationary test")
                src, w, inside = "none", np.zeros((0, 2), np.int64), np.ones(b - a, bool)
            else:
                w = mask_to_windows(t[ok], keep, max_gap_s=wparams.still_window_s)
                inside = windows_to_mask(t, w) & has_t[sl]
                for c in cl:
                    i, j = ok[c["start"]], ok[c["end"]]
                    cuts.append({"drifter": did, "start": _iso(t[i]), "end": _iso(t[j]), "kind": c["kind"],
                                 "why": c["why"], "fixes": int(j - i + 1)})
        else:
            src, w, inside = "none", np.zeros((0, 2), np.int64), np.ones(b - a, bool)
        if src == "none":
            if ok.size:
                windows.append({"drifter": did, "start": _iso(t[ok[0]]), "end": _iso(t[ok[-1]]),
                                "source": "none"})
        else:
            windows.extend({"drifter": did, "start": _iso(x), "end": _iso(y), "source": src} for x, y in w)
            fl = flag[sl]
            fl[has_t[sl] & ~inside] |= oow_bit
        # spikes are judged inside the windows; a record in which the automatic detection found no
        # in-water period is not a drift (e.g. a stationary test) and is left alone
        if cfg.spikes and not (src == "none" and cfg.window == "auto"):
            use = ok[inside[ok]]
            if use.size >= 3:
                sp, ev = spike_mask(t[use] / 1e9, e_all[sl][use], n_all[sl][use], sparams)
                flag[a + use[sp]] |= spk_bit
                for x in ev:
                    i, j = use[x["start"]], use[x["end"]]
                    flagged = x.get("flagged", True)
                    why = (f"{x['offset_m']:.0f} m from the local track (> {sparams.spike_distance_m:g} m)"
                           if x["kind"] == "spike" else
                           f"jump of {x['offset_m']:.0f} m faster than {sparams.spike_speed_m_s:g} m/s; "
                           + ("the shorter side flagged" if flagged
                              else "long tracks on both sides: not flagged"))
                    spikes.append({"drifter": did, "start": _iso(t[i]), "end": _iso(t[j]), "kind": x["kind"],
                                   "why": why, "fixes": int(j - i + 1), "offset_m": round(x["offset_m"], 2),
                                   "flagged": bool(flagged)})
    rejected = (flag & np.uint32(flags_from_names(cfg.reject))) != 0
    mode = "sheet" if cfg.deployments is not None else cfg.window
    report = {"mode": mode, "sheet": str(cfg.deployments) if cfg.deployments is not None else None,
              "windows": windows, "cuts": cuts, "spikes": spikes, "warnings": warnings,
              "window_params": asdict(wparams), "spike_params": asdict(sparams) if cfg.spikes else None}
    return flag, rejected, report


# ----------------------------------------------------------------------------- main entry
def _file_columns(res: ReadResult, f: Path, cfg: IngestConfig) -> dict:
    """A reader's columns with ``drifter`` (mapped by ``[ingest.drifters]``) and ``source``."""
    cols = dict(res.columns)
    n = res.n_rows
    d = cols.get("drifter")
    if isinstance(d, Codes):
        cols["drifter"] = d.mapped(lambda s: cfg.drifters.get(s, s))
    elif d is None or (bool(d.isna().all()) if hasattr(d, "isna") else False):
        cols["drifter"] = Codes.constant(n, cfg.drifters.get(f.stem, f.stem))
    else:  # a reader's own drifter column (pandas readers): its strings, mapped
        import pandas as pd

        codes, uniq = pd.factorize(pd.Series(d).astype(str), sort=False)
        cols["drifter"] = Codes(codes.astype(np.int32), [str(x) for x in uniq]).mapped(
            lambda s: cfg.drifters.get(s, s))
    cols["source"] = Codes.constant(n, f.name)
    return cols


def _concat_files(parts: list[dict]) -> dict:
    """Record tables of several files, one after the other (pandas' concat where columns differ)."""
    if len(parts) == 1:
        return parts[0]
    out = concat_columns(parts)
    if out is None:
        import pandas as pd

        df = pd.concat([columns_to_frame(p) for p in parts], ignore_index=True)
        out = frame_to_columns(df)
        for c in ("drifter", "source"):
            codes, uniq = pd.factorize(df[c], sort=False)
            out[c] = Codes(codes.astype(np.int32), [str(x) for x in uniq])
    return out


def ingest(
    paths,
    *,
    fmt: str | None = None,
    config: IngestConfig | dict | None = None,
    date: str | None = None,
    strict: bool = False,
    on_read: Callable[[], None] | None = None,
) -> IngestResult:
    """Read raw logs (files or folders) into one track table.

    Parameters
    ----------
    paths : path or list of paths
        Log files, or folders of log files (one drifter per file unless the
        data name drifters themselves).
    fmt : str, optional
        Overrides ``config.format``.
    config : IngestConfig or dict, optional
        The ``[ingest]`` parameters (see :class:`IngestConfig`).
    date : str, optional
        Overrides ``config.date``.
    strict : bool
        Raise on the first unreadable file instead of collecting it in ``errors``.
    on_read : callable, optional
        Called once, without arguments, when every log is read and parsed (before the QC,
        projection and in-water windows), if any could be read.  ``driftproc run`` starts its
        figure process's imports then: the parse keeps both cores busy, what follows one.

    Returns
    -------
    IngestResult
        ``columns`` holds the table as numpy columns; ``track`` is the DataFrame, built on
        first access (the pipeline runs on numpy: pandas is not imported for NMEA logs).

    Raises
    ------
    InputError
        When no file at all could be read.
    """
    if isinstance(paths, (str, os.PathLike)):
        paths = [paths]
    cfg = config if isinstance(config, IngestConfig) else IngestConfig.from_dict(config)
    # the projection's pyproj (0.1 s of imports) loads on a second core while the logs are read
    importer = import_in_background(["pyproj"])
    try:
        return _ingest(paths, cfg, fmt, date, strict, on_read)
    finally:
        if importer is not None:
            importer.join()


def _ingest(paths, cfg: IngestConfig, fmt, date, strict: bool, on_read=None) -> IngestResult:
    if fmt is not None or date is not None:
        cfg = IngestConfig(**{**asdict(cfg), **({"format": fmt} if fmt else {}),
                              **({"date": date} if date else {})})
        cfg.validate()
    files = []
    seen = set()
    for f in expand_inputs(paths):
        key = os.path.realpath(f)
        if key in seen:
            log.warning("%s: given more than once; read once", f)
            continue
        seen.add(key)
        files.append(f)
    parts: list[dict] = []
    file_reports: list[dict] = []
    errors: list = []
    read_ok: list = []
    for f in files:
        try:
            res = read_file(f, cfg)
        except DriftprocError as e:
            if strict:
                raise
            errors.append((str(f), str(e)))
            continue
        cols = _file_columns(res, f, cfg)
        for w in res.warnings:
            log.warning("%s", w if f.name in w else f"{f.name}: {w}")
        dr = cols["drifter"]
        used = dr.used()
        file_reports.append({
            "file": str(f), "format": res.format, "records": res.n_records,
            "bad_records": res.n_bad, "bad_by_reason": dict(res.bad_reasons),
            "fixes": int(res.n_rows), "drifters": sorted(dr.names[k] for k in used.tolist()),
            "warnings": list(res.warnings), **{k: v for k, v in res.info.items() if k != "checksum"},
        })
        parts.append(cols)
        read_ok.append(f)
    if not parts:
        msg = "; ".join(m for _, m in errors) or "no input files"
        raise InputError(f"no readable input: {msg}")
    if on_read is not None:
        on_read()
    owners: dict[str, list[str]] = {}
    for fr in file_reports:
        for d in fr["drifters"]:
            owners.setdefault(d, []).append(fr["file"])
    for d, fs in owners.items():
        if len(fs) > 1:
            log.warning("drifter %s: fixes from %d files are merged into one track (%s); map the "
                        "file stems in [ingest.drifters] if they are different drifters",
                        d, len(fs), ", ".join(str(x) for x in fs))
    # order records of one drifter by their files' first times, keeping record order
    big = np.iinfo(np.int64).max
    firsts = []
    for p in parts:
        t = p["time"].view(np.int64)
        t = t[t != NAT]
        firsts.append(int(t.min()) if t.size else big)
    order = sorted(range(len(parts)), key=lambda i: (firsts[i], i))
    raw = _concat_files([parts[i] for i in order])
    if len(parts) > 1:
        raw = take_columns(raw, np.argsort(raw["drifter"].sort_rank(), kind="stable"))
    flag, rejected = qc_columns(raw, cfg)
    cols = dict(raw)
    cols["flag"] = flag
    cols["rejected"] = rejected

    ok = ~rejected
    lat = np.asarray(cols["lat"], np.float64)
    lon = np.asarray(cols["lon"], np.float64)
    if cfg.epsg is not None:
        epsg = int(cfg.epsg)
    elif ok.any():
        epsg = geo.utm_epsg(float(median(lat[ok])), float(median(lon[ok])))
    elif np.isfinite(lat).any():
        fin = np.isfinite(lat) & np.isfinite(lon)
        epsg = geo.utm_epsg(float(median(lat[fin])), float(median(lon[fin])))
    else:
        epsg = None
    if epsg is not None and cfg.epsg is None and ok.any():
        zone = epsg % 100
        cm = zone * 6 - 183  # central meridian of the zone
        far = ok & (np.abs(((lon - cm + 180) % 360) - 180) > 9)  # beyond the neighbouring zones
        if far.any():
            dr = cols["drifter"]
            names = sorted({dr.names[k] for k in dr.take(np.flatnonzero(far)).used().tolist()})
            log.warning("fixes of %s lie more than 9 deg of longitude from the central meridian of "
                        "EPSG:%d (the deployment's median zone): their UTM coordinates are distorted; "
                        "ingest far-apart logs separately or set [ingest] epsg",
                        ", ".join(map(str, names[:5])) + (" ..." if len(names) > 5 else ""), epsg)
    n_rows = lat.size
    if epsg is not None:
        east, north = geo.project(lat, lon, epsg)
    else:
        east = north = np.full(n_rows, np.nan)
    cols["easting"] = np.asarray(east, np.float64)
    cols["northing"] = np.asarray(north, np.float64)
    frame = dict(cfg.frame) if cfg.frame else None
    if frame and epsg is not None:
        x, y = _frame_xy(cols["easting"], cols["northing"], frame, epsg)
        cols["x"] = np.asarray(x, np.float64)
        cols["y"] = np.asarray(y, np.float64)
        oe, on = geo.project([frame["origin_lat"]], [frame["origin_lon"]], epsg)
        frame.update(origin_easting=float(oe[0]), origin_northing=float(on[0]))
    # sort by drifter then time (NaT last), stable: record order breaks ties
    perm = _sort_order(cols)
    if perm is not None:
        cols = take_columns(cols, perm)
    flag, rejected, wrep = windows_columns(cols, cfg)
    cols["flag"] = flag
    cols["rejected"] = rejected
    for w in wrep["warnings"]:
        log.warning("%s", w)
    cols = _order_columns(cols)
    summaries = _summaries(cols, flags_from_names(cfg.reject))
    _usable_per_file(cols, file_reports)
    params = asdict(cfg)
    hashes = {fr["file"]: fr.pop("sha256") for fr in file_reports if "sha256" in fr}
    rec = provenance_record(
        "ingest", params, inputs=read_ok, known_hashes=hashes,
        summary={"fixes": int(n_rows), "kept": int((~rejected).sum()),
                 "files": len(read_ok), "unreadable": len(errors),
                 "bad_records": int(sum(r["bad_records"] for r in file_reports)),
                 "window": wrep["mode"], "windows": len(wrep["windows"]), "cuts": len(wrep["cuts"]),
                 "spikes": len([x for x in wrep["spikes"] if x["flagged"]])},
    )
    meta = StageMeta(stage="ingest", crs_epsg=epsg, frame=frame, history=[rec],
                     extra={"files": file_reports, "drifters": summaries, "windows": wrep})
    return IngestResult(columns=cols, meta=meta, files=file_reports, drifters=summaries, errors=errors,
                        windows=wrep["windows"], cuts=wrep["cuts"], spikes=wrep["spikes"])


def _usable_per_file(cols: dict, file_reports: list) -> None:
    """``usable`` fixes per file report; a file with none is a warning naming its main reasons."""
    src = cols["source"]
    rej = np.asarray(cols["rejected"], bool)
    pos = {name: k for k, name in enumerate(src.names)}
    for fr in file_reports:
        k = pos.get(Path(fr["file"]).name)
        sel = src.codes == k if k is not None else np.zeros(rej.size, bool)
        fr["usable"] = int(np.count_nonzero(sel & ~rej))
        if sel.any() and fr["usable"] == 0:
            log.warning("%s: no usable fix (%d fixes, all rejected: %s)", fr["file"], int(sel.sum()),
                        _top_reasons(rej[sel], cols["flag"][sel]))


def read_log(path: str | os.PathLike, **kwargs) -> pd.DataFrame:
    """Read one raw log (any format) into a QC'd UTM track DataFrame.

    A convenience for Python/Jupyter: ``driftproc.read_log("D01.nmea")``.
    Keyword arguments are :class:`IngestConfig` fields.
    """
    res = ingest([path], config=IngestConfig.from_dict(kwargs), strict=True)
    return res.track


def format_report(res: IngestResult) -> str:
    """Human-readable per-file and per-drifter summary (stdout of ``driftproc ingest``)."""
    lines = []
    for fr in res.files:
        bad = ", ".join(f"{k} {v}" for k, v in fr["bad_by_reason"].items()) or "none"
        lines.append(f"{fr['file']}: {fr['format']}, {fr['records']} records, "
                     f"{fr['fixes']} fixes, bad lines: {fr['bad_records']} ({bad})")
    for path, msg in res.errors:
        lines.append(f"ERROR: {msg}" if msg.startswith(str(path)) else f"{path}: ERROR: {msg}")
    if res.crs_epsg:
        lines.append(f"CRS: EPSG:{res.crs_epsg}")
    hdr = (f"{'drifter':<14}{'fixes':>8}{'kept':>8}{'rej':>7}{'rate_Hz':>9}  {'span (UTC)':<40}{'gaps':>5}"
           f"{'max_gap_s':>10}  rejected by reason")
    lines.append(hdr)
    for s in res.drifters:
        span = ""
        if s.get("start"):
            same_day = s["start"][:10] == s["end"][:10]
            span = (f"{s['start'][:10]} {s['start'][11:19]}-{s['end'][11:19]}" if same_day
                    else f"{s['start'][:10]} {s['start'][11:19]}-{s['end'][:10]} {s['end'][11:19]}")
        rate = f"{s['rate_hz']:.3g}" if s.get("rate_hz") else "-"
        why = ", ".join(f"{k} {v}" for k, v in s["rejected_by_reason"].items()) or "-"
        lines.append(f"{s['drifter']:<14}{s['fixes']:>8}{s['kept']:>8}{s['rejected']:>7}{rate:>9}"
                     f"  {span:<40}{s['gaps']:>5}{s['longest_gap_s']:>10.0f}  {why}")
    lines.extend(format_windows(res))
    return "\n".join(lines)


def _hms(iso: str) -> str:
    return iso[11:19]


def format_windows(res: IngestResult) -> list[str]:
    """Lines listing the in-water windows, the cuts and the spikes of an ingest result."""
    rep = res.meta.extra.get("windows") or {}
    if not res.windows and not res.cuts:
        return []
    mode = rep.get("mode", "?")
    out = [f"in-water windows ({'sheet ' + str(rep.get('sheet')) if mode == 'sheet' else mode}):"]
    for w in res.windows:
        out.append(f"  {w['drifter']:<12} {w['start'][:10]} {_hms(w['start'])}-{_hms(w['end'])}  "
                   f"({w['source']})")
    if res.cuts:
        out.append("cut as out of the water:")
        for c in res.cuts:
            out.append(f"  {c['drifter']:<12} {_hms(c['start'])}-{_hms(c['end'])} {c['kind']:<13} "
                       f"{c['fixes']:>6} fixes  {c['why']}")
    flagged = [x for x in res.spikes if x["flagged"]]
    if res.spikes:
        out.append(f"position spikes: {len(flagged)} flagged ({sum(x['fixes'] for x in flagged)} fixes)"
                   + (f", {len(res.spikes) - len(flagged)} jumps not flagged"
                      if len(flagged) < len(res.spikes) else ""))
    return out


def flags_to_text(value: int) -> str:
    """``'NO_FIX|HIGH_HDOP'`` for one flag value."""
    return "|".join(flag_names(int(value)))
