"""Read GPX 1.0 / 1.1 track logs into a raw table.

Parsed with the standard library's :func:`xml.etree.ElementTree.iterparse`
(streaming, so memory stays bounded by the output table; no extra
dependency; elements are matched by local name, so GPX 1.0, 1.1 and
namespace-less files all work).  gpxpy would build a full object tree of every
point first and is not a dependency of driftproc.

What is read
------------
Every ``<trkpt>`` of every ``<trk>``/``<trkseg>``, in file order, with

==============  =====================================================
``lat, lon``    attributes, decimal degrees
``time``        ``<time>`` ISO 8601; ``Z`` or an offset is converted to UTC,
                no offset means UTC (GPX spec); sub-second kept; absent -> NaT
``alt``         ``<ele>``, m
``hdop``        ``<hdop>``
``n_sats``      ``<sat>``
``fix_quality`` ``<fix>``: none -> 0 (+ ``NO_FIX``), 2d -> 1 (+ ``FIX_2D``),
                3d -> 1, dgps -> 2 (+ ``DGPS``), pps -> 3; absent -> -1
``sog``         ``<speed>`` (GPX 1.0) or a Garmin TrackPointExtension
                ``<speed>``, m/s
``cog``         ``<course>`` (GPX 1.0) or extension ``<course>``, degrees
``track``       extra column: 0-based index of the ``<trk>`` in the file
``track_segment``  extra column: 0-based index of the ``<trkseg>`` in its track
``track_name``  extra column: the track's ``<name>`` (``""`` if none)
==============  =====================================================

Waypoints (``<wpt>``) and route points (``<rtept>``) are not positions of a
drifter's track: they are ignored and counted in ``info["n_waypoints"]`` and
``info["n_route_points"]``.

Bad input: a track point with a missing or unparsable ``lat``/``lon`` or an
unparsable ``<time>`` is skipped and counted (``bad_position``,
``bad_time``); an unparsable ``<ele>``, ``<hdop>``... gives NaN.  Malformed
XML stops the parse: the points read before the error are kept, the error is
counted as one bad record (``xml_error``) and described in ``warnings``.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pandas as pd

from driftproc.errors import InputError, ParseError
from driftproc.io.base import ReadResult, make_raw
from driftproc.schema import FixQuality, Flag

__all__ = ["read_gpx", "GPX_FIX_CODES"]

#: GPX ``<fix>`` values -> (FixQuality code, flag bits set by the reader)
GPX_FIX_CODES: dict[str, tuple[int, int]] = {
    "none": (int(FixQuality.NO_FIX), int(Flag.NO_FIX)),
    "2d": (int(FixQuality.GPS), int(Flag.FIX_2D)),
    "3d": (int(FixQuality.GPS), 0),
    "dgps": (int(FixQuality.DGPS), int(Flag.DGPS)),
    "pps": (int(FixQuality.PPS), 0),
}

_CHILD_FIELDS = ("ele", "time", "hdop", "sat", "fix", "speed", "course")


def _local(tag: str) -> str:
    return tag.rsplit("}", 1)[-1] if "}" in tag else tag


def _float(s: str | None) -> float:
    if s is None:
        return np.nan
    try:
        return float(s)
    except ValueError:
        return np.nan


def read_gpx(path) -> ReadResult:
    """Read the track points of a GPX file.

    Parameters
    ----------
    path : str or path-like
        The GPX file (UTF-8 with or without BOM, or any encoding its XML
        declaration names).

    Returns
    -------
    ReadResult
        ``format="gpx"``; ``df`` has the raw columns (``lat``/``lon``
        degrees, ``alt`` m, ``sog`` m/s, ``cog`` degrees, ``time`` UTC) and
        the extras ``track``, ``track_segment`` (int32) and ``track_name``.
        ``n_records`` counts ``<trkpt>`` elements seen, ``n_bad`` the ones
        skipped plus an XML error if any.  ``info`` holds ``n_tracks``,
        ``n_segments``, ``n_waypoints``, ``n_route_points``.

    Raises
    ------
    InputError
        The file cannot be opened.
    ParseError
        Not GPX, or no usable track point (the message names the file).

    Examples
    --------
    >>> import tempfile, os
    >>> doc = ('<gpx><trk><trkseg><trkpt lat="-31.9" lon="115.7"><time>2024-03-01T18:00:00+08:00'
    ...        '</time><fix>2d</fix></trkpt></trkseg></trk></gpx>')
    >>> with tempfile.NamedTemporaryFile("w", suffix=".gpx", delete=False) as f:
    ...     _ = f.write(doc)
    >>> r = read_gpx(f.name)
    >>> str(r.df.time.iloc[0]), int(r.df.fix_quality.iloc[0])
    ('2024-03-01 10:00:00+00:00', 1)
    >>> os.unlink(f.name)
    """
    p = Path(path)
    cols: dict[str, list] = {k: [] for k in ("lat", "lon", "time", "alt", "hdop", "n_sats", "fix", "sog", "cog")}
    track_idx: list[int] = []
    seg_idx: list[int] = []
    track_names: list[str] = []
    bad_reasons: dict[str, int] = {}
    warnings: list[str] = []
    n_trkpt = n_wpt = n_rtept = n_seg = 0
    trk = -1
    seg = -1
    names: list[str] = []
    stack: list[tuple[str, ET.Element]] = []  # (local tag, element) of the open elements
    root_checked = False
    try:
        fh = open(p, "rb")
    except OSError as err:
        raise InputError(f"{p}: cannot read ({err.strerror or err})") from err
    with fh:
        ctx = ET.iterparse(fh, events=("start", "end"))
        try:
            for event, elem in ctx:
                tag = _local(elem.tag)
                if event == "start":
                    stack.append((tag, elem))
                    if not root_checked:
                        root_checked = True
                        if tag != "gpx":
                            raise ParseError(f"{p}: not a GPX file (root element <{tag}>)")
                    if tag == "trk":
                        trk += 1
                        seg = -1
                        names.append("")
                    elif tag == "trkseg":
                        seg += 1
                        n_seg += 1
                    continue
                # --- end events -------------------------------------------------
                stack.pop()
                parent = stack[-1][0] if stack else ""
                if tag == "trkpt":
                    n_trkpt += 1
                    lat = _float(elem.get("lat"))
                    lon = _float(elem.get("lon"))
                    if not (np.isfinite(lat) and np.isfinite(lon)):
                        bad_reasons["bad_position"] = bad_reasons.get("bad_position", 0) + 1
                        elem.clear()
                        continue
                    if trk < 0 or seg < 0:  # a <trkpt> outside <trk><trkseg>: not GPX
                        bad_reasons["trkpt_outside_trkseg"] = bad_reasons.get("trkpt_outside_trkseg", 0) + 1
                        elem.clear()
                        continue
                    vals = dict.fromkeys(_CHILD_FIELDS)
                    for child in elem.iter():
                        name = _local(child.tag)
                        if name in vals and vals[name] is None and child is not elem:
                            vals[name] = (child.text or "").strip()
                    cols["lat"].append(lat)
                    cols["lon"].append(lon)
                    cols["time"].append(vals["time"] or "")
                    cols["alt"].append(_float(vals["ele"]))
                    cols["hdop"].append(_float(vals["hdop"]))
                    cols["n_sats"].append(_float(vals["sat"]))
                    cols["fix"].append((vals["fix"] or "").lower())
                    cols["sog"].append(_float(vals["speed"]))
                    cols["cog"].append(_float(vals["course"]))
                    track_idx.append(trk)
                    seg_idx.append(seg)
                    track_names.append(names[trk])
                    if parent == "trkseg":  # drop the processed points: memory stays bounded
                        stack[-1][1].clear()
                    else:
                        elem.clear()
                elif tag == "wpt":
                    n_wpt += 1
                    elem.clear()
                elif tag == "rtept":
                    n_rtept += 1
                    elem.clear()
                elif tag == "name" and parent == "trk":
                    names[trk] = (elem.text or "").strip()
                elif tag == "trkseg":
                    elem.clear()
                elif tag == "trk":
                    elem.clear()
        except (ET.ParseError, LookupError, UnicodeError) as err:
            # LookupError: an XML declaration naming an unknown encoding
            bad_reasons["xml_error"] = bad_reasons.get("xml_error", 0) + 1
            warnings.append(f"malformed XML ({err}); kept the {len(cols['lat'])} points before it")
            if not root_checked or not cols["lat"]:
                raise ParseError(f"{p}: not readable as GPX ({err})") from err
    n = len(cols["lat"])
    if n == 0:
        raise ParseError(
            f"{p}: no track points (<trkpt>) in GPX file"
            f" ({n_wpt} waypoints and {n_rtept} route points are not read)"
        )

    tstr = pd.Series(cols["time"], dtype=object).astype(str)
    time = pd.to_datetime(tstr, format="ISO8601", utc=True, errors="coerce")
    bad_time = (time.isna() & (tstr != "")).to_numpy()

    fix = np.array(cols["fix"], dtype=object)
    fq = np.full(n, int(FixQuality.UNKNOWN), np.int8)
    flag = np.zeros(n, np.uint32)
    for value, (q, f) in GPX_FIX_CODES.items():
        hit = fix == value
        fq[hit] = q
        flag[hit] |= np.uint32(f)
    fix_unknown = int(((fix != "") & (fq == FixQuality.UNKNOWN)).sum())
    if fix_unknown:
        warnings.append(f"{fix_unknown} points with an unknown <fix> value (fix_quality -1)")

    keep = ~bad_time
    if bad_time.any():
        bad_reasons["bad_time"] = int(bad_time.sum())
    nk = int(keep.sum())
    if nk == 0:
        raise ParseError(f"{p}: no usable track point ({n_trkpt} seen, all with bad times)")
    n_sats = np.array(cols["n_sats"])
    df = make_raw(
        nk,
        time=time[keep].reset_index(drop=True),
        lat=np.array(cols["lat"])[keep],
        lon=np.array(cols["lon"])[keep],
        alt=np.array(cols["alt"])[keep],
        hdop=np.array(cols["hdop"])[keep],
        n_sats=np.where(np.isfinite(n_sats) & (n_sats >= 0) & (n_sats < 32767), n_sats, -1)[keep],
        fix_quality=fq[keep],
        sog=np.array(cols["sog"])[keep],
        cog=np.array(cols["cog"])[keep],
        flag=flag[keep],
        track=np.array(track_idx, np.int32)[keep],
        track_segment=np.array(seg_idx, np.int32)[keep],
        track_name=np.array(track_names, dtype=object)[keep],
    )
    n_bad = sum(bad_reasons.values())
    if df["time"].isna().all():
        warnings.append("no times in file: every point has time NaT")
    return ReadResult(
        df=df,
        path=str(p),
        format="gpx",
        n_records=n_trkpt,
        n_bad=n_bad,
        bad_reasons=bad_reasons,
        warnings=warnings,
        info={
            "n_tracks": trk + 1,
            "n_segments": n_seg,
            "n_waypoints": n_wpt,
            "n_route_points": n_rtept,
        },
    )
