"""Read u-blox UBX binary logs into a raw table (with pyubx2).

One row per navigation solution.  The messages used:

* **UBX-NAV-PVT** (class 0x01 id 0x07): time, position, fix, accuracy,
  velocity.  ``time`` = ``year-month-day hour:min:second`` + ``nano`` ns
  (``nano`` is signed, ±1e9), used only when both ``validDate`` and
  ``validTime`` are set; otherwise NaT and the ``NO_DATE`` flag.
  ``lat``/``lon`` degrees; ``alt`` = ``hMSL`` (mm -> m); ``h_acc`` = ``hAcc``
  (mm -> m); ``sog`` = ``gSpeed`` (mm/s -> m/s); ``cog`` = ``headMot``
  (degrees, heading of motion); ``n_sats`` = ``numSV``; extras ``vel_n``,
  ``vel_e`` (``velN``, ``velE``, mm/s -> m/s), ``fix_type`` (raw u-blox
  fixType), ``pdop`` (position DOP) and ``itow_ms`` (GPS time of week, ms).  ``invalidLlh`` set ->
  lat/lon NaN and ``NO_POSITION``.
* **UBX-NAV-DOP** of the same ``iTOW`` -> ``hdop`` (NAV-PVT has only pDOP;
  without NAV-DOP ``hdop`` is NaN).
* **UBX-NAV-HPPOSLLH** of the same ``iTOW`` replaces lat, lon, alt and
  ``h_acc`` by its high-precision values (0.1 mm).  An HPPOSLLH epoch without
  a NAV-PVT has no date: it becomes a row with time NaT and ``NO_DATE``
  (``itow_ms`` kept).
* **UBX-HNR-PVT** (0x28 0x00, high-rate fused solution) is read the same way
  as NAV-PVT (``gpsFix``/``GPSfixOK``/``DiffSoln``; no ``numSV``, no
  velocity components).  A file is one time series: when it holds both
  NAV-PVT and HNR-PVT, the more numerous of the two is used (NAV-PVT on a
  tie) and the other is counted in ``info["ignored"]``.

Every other UBX message is counted in ``info["messages"]`` and skipped;
NMEA sentences interleaved with UBX are skipped by pyubx2's protocol filter.

Fix quality (u-blox interface description, NAV-PVT ``fixType`` and
``flags``), as :class:`~driftproc.schema.FixQuality`:

=======================  ===================================================
fixType 0 (no fix)       0 NO_FIX, flag ``NO_FIX``
fixType 1 (DR only)      6 ESTIMATED, flag ``SIMULATED``
fixType 2 (2-D)          1 GPS, flag ``FIX_2D``
fixType 3 (3-D)          1 GPS
fixType 4 (GNSS + DR)    1 GPS
fixType 5 (time only)    0 NO_FIX, flag ``NO_FIX``
+ diffSoln               2 DGPS, flag ``DGPS``
+ carrSoln 1 (float)     5 RTK_FLOAT, flag ``RTK``
+ carrSoln 2 (fixed)     4 RTK_FIXED, flag ``RTK``
gnssFixOK = 0            0 NO_FIX, flag ``NO_FIX`` (outside the receiver's
                         DOP/accuracy masks), whatever fixType says
=======================  ===================================================

Corrupt input is never fatal: pyubx2 is run with ``quitonerror=ERR_LOG`` and
an error handler that counts each bad message (``bad_checksum``,
``truncated``, ``unknown_header``, ``unknown_message``, ...) in
``bad_reasons``; decoding continues at the next byte.
"""

from __future__ import annotations

import struct
from collections import Counter
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from driftproc.errors import InputError, ParseError
from driftproc.io.base import ReadResult, make_raw
from driftproc.schema import FixQuality, Flag

__all__ = ["read_ubx", "ubx_fix_quality"]

_PVT_FIELDS = (
    "itow", "year", "month", "day", "hour", "minute", "second", "nano", "valid_date", "valid_time",
    "fix_type", "fix_ok", "diff", "carr", "n_sats", "lat", "lon", "alt", "h_acc", "sog", "cog",
    "vel_n", "vel_e", "invalid_llh", "pdop",
)  # fmt: skip

#: exceptions pyubx2 (1.4) can let escape from ``UBXReader.read`` on hostile bytes, e.g. a
#: ``$`` followed by non-ASCII bytes (UnicodeDecodeError) or a payload shorter than its
#: message definition (struct.error / IndexError); each is counted, never hidden
_DECODER_ERRORS = (UnicodeDecodeError, ValueError, struct.error, IndexError, KeyError, TypeError, OverflowError)


def _reason(err: Exception) -> str:
    msg = str(err)
    if "checksum" in msg.lower():
        return "bad_checksum"
    if "terminated unexpectedly" in msg:
        return "truncated"
    if "Unknown protocol header" in msg:
        return "unknown_header"
    if "Unknown message type" in msg:
        return "unknown_message"
    return type(err).__name__


def ubx_fix_quality(fix_type, fix_ok, diff, carr) -> tuple[np.ndarray, np.ndarray]:
    """Map u-blox fix fields to FixQuality codes and reader flag bits.

    Parameters
    ----------
    fix_type : array_like of int
        NAV-PVT ``fixType`` / HNR-PVT ``gpsFix`` (0 no fix, 1 DR only,
        2 2-D, 3 3-D, 4 GNSS + DR, 5 time only).
    fix_ok : array_like of int
        ``gnssFixOK`` (1 = fix within the receiver's masks).
    diff : array_like of int
        ``diffSoln`` (1 = differential corrections applied).
    carr : array_like of int
        ``carrSoln`` (0 none, 1 RTK float, 2 RTK fixed).

    Returns
    -------
    quality : ndarray of int8
        :class:`~driftproc.schema.FixQuality` codes.
    flag : ndarray of uint32
        ``NO_FIX``, ``SIMULATED``, ``FIX_2D``, ``DGPS``, ``RTK`` bits.

    Examples
    --------
    >>> q, f = ubx_fix_quality([0, 2, 3, 3, 3, 1], [0, 1, 1, 1, 1, 1], [0, 0, 1, 1, 0, 0], [0, 0, 0, 2, 1, 0])
    >>> q.tolist()
    [0, 1, 2, 4, 5, 6]
    """
    ft = np.asarray(fix_type, dtype=np.int64)
    ok = np.asarray(fix_ok, dtype=np.int64) != 0
    diff = np.asarray(diff, dtype=np.int64) != 0
    carr = np.asarray(carr, dtype=np.int64)
    q = np.full(ft.shape, int(FixQuality.NO_FIX), np.int8)
    flag = np.zeros(ft.shape, np.uint32)
    gnss = np.isin(ft, (2, 3, 4)) & ok
    q[gnss] = FixQuality.GPS
    flag[gnss & (ft == 2)] |= np.uint32(Flag.FIX_2D)
    d = gnss & diff & (carr == 0)
    q[d] = FixQuality.DGPS
    flag[d] |= np.uint32(Flag.DGPS)
    q[gnss & (carr == 1)] = FixQuality.RTK_FLOAT
    q[gnss & (carr == 2)] = FixQuality.RTK_FIXED
    flag[gnss & (carr >= 1)] |= np.uint32(Flag.RTK)
    dr = (ft == 1) & ok
    q[dr] = FixQuality.ESTIMATED
    flag[dr] |= np.uint32(Flag.SIMULATED)
    flag[q == FixQuality.NO_FIX] |= np.uint32(Flag.NO_FIX)
    return q, flag


def _pvt_row(p, hnr: bool) -> tuple:
    if hnr:
        fix = (p.gpsFix, p.GPSfixOK, p.DiffSoln, 0, -1)
        vel = (np.nan, np.nan)
        invalid = 0
        pdop = np.nan
    else:
        fix = (p.fixType, p.gnssFixOk, p.diffSoln, p.carrSoln, p.numSV)
        vel = (p.velN / 1000.0, p.velE / 1000.0)
        invalid = getattr(p, "invalidLlh", 0)
        pdop = p.pDOP
    return (
        p.iTOW, p.year, p.month, p.day, p.hour, p.min, p.second, p.nano, p.validDate, p.validTime,
        *fix, p.lat, p.lon, p.hMSL / 1000.0, p.hAcc / 1000.0, p.gSpeed / 1000.0, p.headMot,
        *vel, invalid, pdop,
    )  # fmt: skip


def _times(t: pd.DataFrame) -> tuple[pd.Series, np.ndarray]:
    """UTC times from the date/time fields; (times, no_date mask)."""
    valid = (t["valid_date"].to_numpy() != 0) & (t["valid_time"].to_numpy() != 0)
    base = pd.to_datetime(
        pd.DataFrame({"year": t["year"], "month": t["month"], "day": t["day"]}), errors="coerce"
    )
    secs = (t["hour"] * 3600 + t["minute"] * 60 + t["second"]).astype("int64")
    tt = base + pd.to_timedelta(secs, unit="s") + pd.to_timedelta(t["nano"].astype("int64"), unit="ns")
    tt = tt.where(valid & (t["hour"] < 24).to_numpy() & (t["minute"] < 60).to_numpy())
    return tt.dt.tz_localize("UTC"), tt.isna().to_numpy()


def read_ubx(path) -> ReadResult:
    """Read the navigation solutions of a u-blox UBX log.

    Parameters
    ----------
    path : str or path-like
        The binary log (raw UBX, possibly mixed with NMEA or preceded by text
        comment lines).

    Returns
    -------
    ReadResult
        ``format="ubx"``; ``df`` holds the raw columns (``lat``/``lon``
        degrees, ``alt`` m MSL, ``h_acc`` m, ``sog`` m/s, ``cog`` degrees,
        ``time`` UTC) and the extras ``vel_n``, ``vel_e`` (m/s),
        ``pdop``, ``fix_type``, ``itow_ms`` (ms).  ``n_records`` counts the UBX messages
        seen (good and bad), ``n_bad`` the bad ones.  ``info`` holds
        ``messages`` (count per message name), ``position_message``,
        ``ignored`` and ``n_hp_refined``.

    Raises
    ------
    InputError
        The file cannot be opened.
    ParseError
        No NAV-PVT, HNR-PVT or NAV-HPPOSLLH message in the file.

    Examples
    --------
    A synthetic NAV-PVT built with pyubx2 itself:

    >>> import tempfile, os
    >>> from pyubx2 import UBXMessage
    >>> m = UBXMessage("NAV", "NAV-PVT", 0, iTOW=1000, year=2024, month=3, day=1, hour=10,
    ...                validDate=1, validTime=1, fixType=3, gnssFixOk=1, numSV=9,
    ...                lat=-31.95, lon=115.75, hMSL=1500, hAcc=900, gSpeed=250)
    >>> with tempfile.NamedTemporaryFile(suffix=".ubx", delete=False) as f:
    ...     _ = f.write(m.serialize())
    >>> r = read_ubx(f.name)
    >>> str(r.df.time[0]), float(r.df.alt[0]), round(float(r.df.h_acc[0]), 3), int(r.df.fix_quality[0])
    ('2024-03-01 10:00:00+00:00', 1.5, 0.9, 1)
    >>> os.unlink(f.name)
    """
    from pyubx2 import ERR_LOG, UBX_PROTOCOL, UBXReader

    p = Path(path)
    try:
        fh = open(p, "rb")
    except OSError as err:
        raise InputError(f"{p}: cannot read ({err.strerror or err})") from err

    bad: Counter = Counter()
    first_error: dict[str, str] = {}

    def on_error(err: Exception) -> None:
        r = _reason(err)
        bad[r] += 1
        first_error.setdefault(r, str(err))

    nav_rows: list[tuple] = []
    hnr_rows: list[tuple] = []
    dop: dict[int, float] = {}
    hp: dict[int, tuple] = {}
    hp_order: list[int] = []
    messages: Counter = Counter()
    with fh:
        reader = UBXReader(fh, protfilter=UBX_PROTOCOL, quitonerror=ERR_LOG, errorhandler=on_error)
        while True:
            try:
                raw, msg = reader.read()
            except _DECODER_ERRORS as err:
                on_error(err)
                continue
            if raw is None:
                break
            if msg is None:
                continue
            ident = getattr(msg, "identity", "?")
            messages[ident] += 1
            try:
                if ident == "NAV-PVT":
                    nav_rows.append(_pvt_row(msg, hnr=False))
                elif ident == "HNR-PVT":
                    hnr_rows.append(_pvt_row(msg, hnr=True))
                elif ident == "NAV-DOP":
                    dop[msg.iTOW] = msg.hDOP
                elif ident == "NAV-HPPOSLLH":
                    if msg.iTOW not in hp:
                        hp_order.append(msg.iTOW)
                    hp[msg.iTOW] = (
                        msg.lat, msg.lon, msg.hMSL / 1000.0, msg.hAcc / 1000.0, getattr(msg, "invalidLlh", 0)
                    )  # fmt: skip
            except (AttributeError, TypeError) as err:  # a message of an unexpected version
                on_error(err)
    n_records = sum(messages.values()) + sum(bad.values())
    info: dict[str, Any] = {"messages": dict(messages), "ignored": {}}
    warnings: list[str] = []
    if bad:
        warnings.append(
            f"{sum(bad.values())} bad UBX messages skipped ("
            + "; ".join(f"{k}: {v}, e.g. {first_error[k][:80]!r}" for k, v in bad.items())
            + ")"
        )

    if len(hnr_rows) > len(nav_rows):
        rows, used = hnr_rows, "HNR-PVT"
        if nav_rows:
            info["ignored"]["NAV-PVT"] = len(nav_rows)
    else:
        rows, used = nav_rows, "NAV-PVT"
        if hnr_rows:
            info["ignored"]["HNR-PVT"] = len(hnr_rows)
    if not rows and not hp:
        raise ParseError(
            f"{p}: no UBX navigation solution (NAV-PVT, HNR-PVT or NAV-HPPOSLLH) among "
            f"{n_records} messages ({sum(bad.values())} bad)"
        )
    info["position_message"] = used if rows else "NAV-HPPOSLLH"

    t = pd.DataFrame(rows, columns=list(_PVT_FIELDS))
    # NAV-HPPOSLLH: refine the PVT of the same iTOW, or add a row without date
    n_refined = 0
    if hp:
        itow_set = set(t["itow"].tolist())
        extra = [k for k in hp_order if k not in itow_set]
        if extra:
            add = pd.DataFrame(
                {
                    "itow": extra, "year": 0, "month": 0, "day": 0, "hour": 0, "minute": 0, "second": 0,
                    "nano": 0, "valid_date": 0, "valid_time": 0, "fix_type": -1, "fix_ok": 1, "diff": 0,
                    "carr": 0, "n_sats": -1, "sog": np.nan, "cog": np.nan, "vel_n": np.nan,
                    "vel_e": np.nan, "lat": np.nan, "lon": np.nan, "alt": np.nan, "h_acc": np.nan,
                    "invalid_llh": 0, "pdop": np.nan,
                }  # fmt: skip
            )
            t = pd.concat([t, add[list(_PVT_FIELDS)]], ignore_index=True) if len(t) else add[list(_PVT_FIELDS)]
            warnings.append(f"{len(extra)} NAV-HPPOSLLH epochs without NAV-PVT: no date (flag NO_DATE)")
        hpt = pd.DataFrame.from_dict(hp, orient="index", columns=["lat", "lon", "alt", "h_acc", "invalid_llh"])
        idx = t["itow"].isin(list(hp)).to_numpy(bool)
        if idx.any():
            sel = hpt.loc[t.loc[idx, "itow"].to_numpy()]
            for c in ("lat", "lon", "alt", "h_acc"):
                t.loc[idx, c] = sel[c].to_numpy()
            t.loc[idx, "invalid_llh"] = t.loc[idx, "invalid_llh"].to_numpy() | sel["invalid_llh"].to_numpy()
            n_refined = int(idx.sum()) - len(extra)
    info["n_hp_refined"] = n_refined

    n = len(t)
    time, no_date = _times(t)
    q, flag = ubx_fix_quality(t["fix_type"].clip(lower=0), t["fix_ok"], t["diff"], t["carr"])
    hp_only = (t["fix_type"] < 0).to_numpy()
    q[hp_only] = FixQuality.UNKNOWN
    flag[hp_only] &= ~np.uint32(Flag.NO_FIX)
    flag[no_date] |= np.uint32(Flag.NO_DATE)
    invalid = t["invalid_llh"].to_numpy() != 0
    lat = np.where(invalid, np.nan, t["lat"].to_numpy(float))
    lon = np.where(invalid, np.nan, t["lon"].to_numpy(float))
    flag[invalid] |= np.uint32(Flag.NO_POSITION)
    hdop = t["itow"].map(dop).to_numpy(dtype=float, na_value=np.nan) if dop else None
    if no_date.any():
        warnings.append(f"{int(no_date.sum())} epochs without a valid UTC date and time (flag NO_DATE)")
    df = make_raw(
        n,
        time=time,
        lat=lat,
        lon=lon,
        alt=t["alt"].to_numpy(float),
        fix_quality=q,
        hdop=hdop,
        n_sats=t["n_sats"].to_numpy(),
        h_acc=t["h_acc"].to_numpy(float),
        sog=t["sog"].to_numpy(float),
        cog=t["cog"].to_numpy(float),
        flag=flag,
        vel_n=t["vel_n"].to_numpy(float),
        vel_e=t["vel_e"].to_numpy(float),
        pdop=t["pdop"].to_numpy(np.float32),
        fix_type=t["fix_type"].to_numpy(np.int16),
        itow_ms=t["itow"].to_numpy(np.int64),
    )
    return ReadResult(
        df=df,
        path=str(p),
        format="ubx",
        n_records=n_records,
        n_bad=sum(bad.values()),
        bad_reasons=dict(bad),
        warnings=warnings,
        info=info,
    )
