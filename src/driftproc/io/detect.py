"""Guess the format of a raw log from its content (``--format auto``).

Only the first :data:`SNIFF_BYTES` of the file are read.  The decision, in
order:

1. empty file                                   -> :class:`~driftproc.errors.InputError`
2. ``PAR1`` magic                               -> ``"parquet"``
3. ``<?xml`` / ``<gpx`` after an optional BOM and whitespace (UTF-8 or
   UTF-16) and a ``<gpx`` element in the sniffed text -> ``"gpx"``
   (other XML is an :class:`~driftproc.errors.InputError`)
4. UBX frames (sync ``0xB5 0x62``, a known message class, a plausible length
   and a valid Fletcher checksum when the frame is complete) and NMEA
   sentences (``$`` + 2-letter talker + 3-letter type, or ``$P`` proprietary)
   are counted, anywhere in the bytes (comment headers and binary noise are
   ignored; a text table in which fewer than 30 % of the lines hold a
   sentence is a table).  When both kinds are present the one that carries the positions
   wins: UBX if it has navigation solutions (NAV-PVT, HNR-PVT, NAV-HPPOSLLH)
   at least as many as the NMEA epochs (the largest count of one of GGA,
   RMC, GLL, GNS), NMEA if only NMEA has positions; with no positions in
   either, the more numerous kind wins (ties go to UBX).
5. text with at least two delimited columns    -> ``"csv"``
6. anything else (unrecognised binary, one-column text) -> :class:`~driftproc.errors.InputError`
   (the message suggests ``--format``)

NUL and other control bytes inside a text file (real loggers write them) do
not make it binary; see :func:`_decode_text`.

The extension is only a tie-breaker of last resort: a ``.csv`` that holds
NMEA sentences is NMEA.
"""

from __future__ import annotations

import codecs
import csv
import re
from collections import Counter
from pathlib import Path

from driftproc.errors import InputError

__all__ = ["detect_format", "sniff_bytes", "FORMATS", "SNIFF_BYTES"]

#: bytes read from the start of the file to decide
SNIFF_BYTES = 64 * 1024

#: every value :func:`detect_format` can return
FORMATS = ("nmea", "csv", "gpx", "ubx", "parquet")

#: UBX message classes that exist (u-blox 6 .. F9/X20 interface descriptions)
_UBX_CLASSES = frozenset(
    {0x01, 0x02, 0x04, 0x05, 0x06, 0x09, 0x0A, 0x0B, 0x0D, 0x10, 0x13, 0x21, 0x27, 0x28, 0x29}
)
#: (class, id, payload length) of the UBX messages :func:`driftproc.io.ubx.read_ubx` takes
#: positions from: NAV-PVT (92 bytes; 84 before protocol 14), HNR-PVT, NAV-HPPOSLLH
_UBX_POSITION_IDS = frozenset({(0x01, 0x07, 92), (0x01, 0x07, 84), (0x28, 0x00, 72), (0x01, 0x14, 36)})
#: longest UBX payload considered plausible (bytes); RXM-RAWX with 64 signals is ~2 KB
_UBX_MAX_LEN = 8192

_NMEA_RE = re.compile(rb"\$(?:[A-Z]{2}[A-Z]{3}|P[A-Z]{3,4})[,*]")
_NMEA_POS_RE = re.compile(rb"\$[A-Z]{2}(GGA|RMC|GLL|GNS)[A-Z]?,")
_BOMS = (codecs.BOM_UTF8, codecs.BOM_UTF16_LE, codecs.BOM_UTF16_BE)
_TEXT_BYTES = frozenset(range(0x20, 0x7F)) | {0x09, 0x0A, 0x0D} | frozenset(range(0x80, 0x100))
_TEXT_BYTES_B = bytes(sorted(_TEXT_BYTES))
_DELIMITERS = (",", ";", "\t", "|")
#: C0 control bytes and DEL, except tab, LF and CR
_CONTROL = bytes(b for b in range(0x20) if b not in (0x09, 0x0A, 0x0D)) + b"\x7f"
#: what the unrecognised-file errors suggest
_HINT = "; if it is a log, name its format with --format nmea|csv|gpx|ubx (and a [ingest.csv] mapping)"


def _ubx_counts(buf: bytes) -> tuple[int, int]:
    """Count plausible UBX frames and those that carry a navigation solution.

    A frame counts when its class is known, its length is plausible and,
    when the whole frame lies in ``buf``, its 8-bit Fletcher checksum
    (u-blox interface description, "UBX checksum") is right.  A navigation
    solution is recognised by class, id and its exact payload length even
    when its checksum is bad (a corrupt NAV-PVT is still evidence of UBX).
    """
    n = n_pos = 0
    i = buf.find(b"\xb5\x62")
    while i >= 0:
        nxt = i + 2
        if i + 6 <= len(buf):
            cls, mid = buf[i + 2], buf[i + 3]
            length = buf[i + 4] | (buf[i + 5] << 8)
            end = i + 6 + length + 2
            is_pos = (cls, mid, length) in _UBX_POSITION_IDS
            n_pos += is_pos
            if cls in _UBX_CLASSES and length <= _UBX_MAX_LEN:
                ok = True
                if end <= len(buf):
                    ck_a = ck_b = 0
                    for b in buf[i + 2 : end - 2]:
                        ck_a = (ck_a + b) & 0xFF
                        ck_b = (ck_b + ck_a) & 0xFF
                    ok = buf[end - 2] == ck_a and buf[end - 1] == ck_b
                if ok:
                    n += 1
                    nxt = min(end, len(buf))
        i = buf.find(b"\xb5\x62", nxt)
    return n, n_pos


def _decode_text(buf: bytes) -> str | None:
    """The sniffed bytes as text, or None when they look binary.

    Real loggers write the odd NUL or other control byte into a text file (an
    empty field filled with 0x00 before the first fix, NUL padding after a
    power loss).  Those do not make a file binary: control bytes (other than
    tab, LF, CR) are dropped, and the rest is text when at most 5 % of the
    bytes were control bytes and at most 1 % of what remains is not text.
    Random binary data has 12.5 % control bytes.
    """
    if not buf:
        return None
    if buf.startswith((codecs.BOM_UTF16_LE, codecs.BOM_UTF16_BE)):
        return buf.decode("utf-16", errors="replace")
    unpadded = re.sub(rb"\x00{4,}", b"", buf)  # NUL padding (blocks a logger writes after a power loss)
    stripped = unpadded.translate(None, _CONTROL)
    n_control = len(unpadded) - len(stripped)
    if not stripped.strip() or n_control > 0.05 * len(unpadded):
        return None
    non_text = len(stripped.translate(None, _TEXT_BYTES_B))  # C loop (a Python one: 6 ms per sniff)
    if non_text > 0.01 * len(stripped):
        return None
    if stripped.startswith(codecs.BOM_UTF8):
        stripped = stripped[len(codecs.BOM_UTF8) :]
    return stripped.decode("utf-8", errors="replace")


def _looks_delimited(text: str) -> bool:
    """True when the first data lines split into >= 2 columns on one delimiter."""
    lines = [ln for ln in text.splitlines() if ln.strip() and not ln.lstrip().startswith("#")]
    lines = lines[:50]
    if len(lines) > 1 and not text.endswith(("\n", "\r")):
        lines = lines[:-1]  # the sniffed block may cut the last line
    if not lines:
        return False
    for d in _DELIMITERS:
        try:
            counts = Counter(len(row) for row in csv.reader(lines, delimiter=d))
        except csv.Error:  # e.g. a NUL byte or an unterminated quote
            continue
        common, n = counts.most_common(1)[0]
        if common >= 2 and n >= 0.8 * len(lines):
            return True
    # whitespace-separated numbers
    counts = Counter(len(ln.split()) for ln in lines)
    common, n = counts.most_common(1)[0]
    return common >= 2 and n >= 0.8 * len(lines) and any(ch.isdigit() for ch in lines[0])


def sniff_bytes(buf: bytes, name: str = "<bytes>") -> str:
    r"""Format of a log from its first bytes; see the module docstring for the rules.

    Parameters
    ----------
    buf : bytes
        The start of the file (:data:`SNIFF_BYTES` is enough).
    name : str
        File name used in error messages.

    Returns
    -------
    str
        One of :data:`FORMATS`.

    Raises
    ------
    InputError
        Empty input, XML that is not GPX, or content of no known format.

    Examples
    --------
    >>> sniff_bytes(b"$GPGGA,123519,4807.038,N,01131.000,E,1,08,0.9,545.4,M,46.9,M,,*47\r\n")
    'nmea'
    >>> sniff_bytes(b"time,lat,lon\n2020-01-01T00:00:00Z,1.0,2.0\n")
    'csv'
    """
    if not buf:
        raise InputError(f"{name}: file is empty")
    if buf.startswith(b"PAR1"):
        return "parquet"

    head = buf
    for bom in _BOMS:
        if head.startswith(bom):
            if bom != codecs.BOM_UTF8:
                head = head.decode("utf-16", errors="replace").encode("utf-8", errors="replace")
            else:
                head = head[len(bom) :]
            break
    stripped = head.lstrip()
    if stripped.startswith((b"<?xml", b"<gpx")):
        if re.search(rb"<(?:\w+:)?gpx[\s>/]", head[:SNIFF_BYTES]):
            return "gpx"
        raise InputError(f"{name}: XML file that is not GPX (no <gpx> element)")

    n_ubx, n_ubx_pos = _ubx_counts(buf)
    n_nmea = len(_NMEA_RE.findall(buf))
    pos_types = Counter(_NMEA_POS_RE.findall(buf))
    n_nmea_epochs = max(pos_types.values(), default=0)
    text = _decode_text(buf)
    if n_ubx == 0 and n_ubx_pos == 0 and n_nmea and text is not None:
        # a table that mentions "$GPGSV" in a comment column is still a table
        n_lines = sum(1 for ln in text.splitlines() if ln.strip() and not ln.lstrip().startswith("#"))
        if n_nmea < 0.3 * n_lines and _looks_delimited(text):
            return "csv"
    if n_ubx or n_ubx_pos or n_nmea:
        if n_ubx_pos and n_ubx_pos >= n_nmea_epochs:
            return "ubx"
        if n_nmea_epochs:
            return "nmea"
        return "ubx" if n_ubx >= n_nmea else "nmea"

    if text is not None and _looks_delimited(text):
        return "csv"
    if text is None:
        raise InputError(f"{name}: unrecognised binary file (not UBX, NMEA, GPX, CSV or Parquet){_HINT}")
    raise InputError(f"{name}: unrecognised text file (no NMEA sentences, not GPX, not delimited "
                     f"columns){_HINT}")


def detect_format(path) -> str:
    """Detect the format of a raw drifter log from its content.

    Parameters
    ----------
    path : str or path-like
        The file.

    Returns
    -------
    str
        ``"nmea"``, ``"csv"``, ``"gpx"``, ``"ubx"`` or ``"parquet"``.

    Raises
    ------
    InputError
        Missing, unreadable, empty or unrecognised file; the message names it.
    """
    p = Path(path)
    try:
        with open(p, "rb") as fh:
            buf = fh.read(SNIFF_BYTES)
    except OSError as err:
        raise InputError(f"{p}: cannot read ({err.strerror or err})") from err
    return sniff_bytes(buf, str(p))
