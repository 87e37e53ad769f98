"""NMEA 0183 reader: GGA, RMC, GLL, GNS, ZDA (+ GSA fix mode, GST accuracy), any talker.

Why a compiled kernel and not pynmea2/pynmeagps: measured on this machine
(``../shared/PERFORMANCE.md``, and ``benchmarks/bench_ingest.py``) pynmea2 line
by line reads 1.2-1.6 MB/s and vectorised numpy ~41 MB/s; the target is
100 MB/s.  One numba pass over the bytes finds sentences, verifies checksums
and decodes the fields; a second merges the sentences of each epoch.  Dates are
then resolved with vectorised numpy.

Robustness rules (every one is tested):

* A sentence starts at ``$`` and ends at ``*hh`` (checksum), at a line end,
  at the next ``$`` or at any non-printable byte.  So binary noise, NUL bytes,
  BOMs, mixed CR/LF/CRLF, sentences joined without a newline and a last line
  without newline never hide an intact sentence.
* Checksum mode ``"verify"`` (default): checked when present, a mismatch
  rejects the sentence.  ``"require"``: a sentence without one is rejected.
  ``"ignore"``: never checked.
* A sentence without checksum that was cut (ended by ``$`` or a non-printable
  byte rather than a line end), or with fewer fields than its type defines, is
  counted as truncated and skipped.
* Lines starting with ``#`` (gpsd log headers) are comments, not errors.

The file is read in bounded chunks (``chunk_bytes``), split at a line end, so
memory grows with the number of epochs, not with the file size.

Two engines, one code: the kernels below are written once, in the subset of Python that
numba compiles.  A small file (up to :data:`PYTHON_MAX_BYTES`) is parsed by running them as
plain Python: numba is not even imported, which saves ~1 s per process (its import and the
load of its cached kernels), more than plain Python spends on a day's 1 Hz log.  A larger
file is parsed by the same functions compiled with ``numba.njit(cache=True)``, on worker
threads.  The results are bit-identical (``tests/io/test_nmea_engines.py`` compares them on
real logs, edge cases and fuzzed input): plain Python reads ``bytes`` (items are Python ints,
like numba's promotion of uint8), wraps integer fields to int64 like numba's arithmetic
(:func:`driftproc._jit.wrap_i64`), and hands a chunk to the compiled kernels when a value
does not fit the narrower integer column numpy would cast it to.  Within the plain-Python
engine the well-formed lines (``$...*hh`` and nothing else) of GGA, RMC, GLL, ZDA, GSA, GST
and the only-counted types are decoded with whole-array numpy operations that do the kernels'
arithmetic (:mod:`driftproc.io._nmea_vec`, ~5x faster than ``_scan`` byte by byte); every
other line goes through ``_scan`` itself; the sentences are merged into epochs by
``_merge``'s rules as whole-array reductions.
"""

from __future__ import annotations

import logging
import os
import re
import sys
from pathlib import Path

import numpy as np

from driftproc._jit import KernelSet, wrap_i64
from driftproc._memory import empty_columns, huge_empty
from driftproc.errors import InputError, ParseError
from driftproc.io.base import NAT, ReadResult, raw_columns
from driftproc.schema import KNOT_MS, Flag

__all__ = ["read_nmea", "parse_nmea_bytes", "CHECKSUM_MODES", "ENGINES", "PYTHON_MAX_BYTES"]

CHECKSUM_MODES = ("verify", "require", "ignore")

# sentence type codes
T_OTHER, T_GGA, T_RMC, T_GLL, T_GNS, T_ZDA, T_GSA, T_GST = 0, 1, 2, 3, 4, 5, 6, 7
# bad-line reason codes (index into the counts array); a line counts once, under the
# first problem found on it
B_CHECKSUM, B_NOCHECKSUM, B_TRUNCATED, B_FIELDS, B_GARBAGE = 0, 1, 2, 3, 4
BAD_NAMES = ("bad_checksum", "missing_checksum", "truncated", "bad_fields", "garbage")
# counters: [0:5] bad reasons, 5 ok known sentences, 6 other sentences, 7 comments
N_COUNTS = 8
NS_PER_S = 1_000_000_000
DAY_NS = 86400 * NS_PER_S


#: up to this many bytes per process are parsed by the kernels run as plain Python, the rest by
#: the same kernels compiled with numba (see "Two engines" in the module docstring).  Measured
#: (2-core machine, loaded): the plain-Python engine with its vectorised route costs ~0.1 s of
#: CPU per MB (0.55 s before it) and ~35 MB of memory per MB; importing numba and loading its
#: cached kernels 1.0-1.4 s per process.  4 MiB keeps plain Python well below that cost.
PYTHON_MAX_BYTES = 4 << 20  # 4 MiB
ENGINES = ("auto", "python", "numba")
#: files above this size get a progress bar (stderr on a terminal, not with -q)
PROGRESS_MIN_BYTES = 64 << 20

log = logging.getLogger(__name__)


# ----------------------------------------------------------------------------- kernels
# The kernels are written once, in the subset of Python that numba compiles, and run either as
# plain Python (the functions below; numba not imported) or compiled (driftproc._jit).
_K = KernelSet(globals())
_kernel = _K.kernel


@_kernel(inline="always")
def _hexval(c):
    if 48 <= c <= 57:
        return c - 48
    if 65 <= c <= 70:
        return c - 55
    if 97 <= c <= 102:
        return c - 87
    return -1


@_kernel(name="_parse_num")
def _parse_num_loop(buf, a, b):
    """Decimal number in buf[a:b] -> (value, ok). Empty -> (nan, True)."""
    if a >= b:
        return np.nan, True
    neg = False
    i = a
    if buf[i] == 45 or buf[i] == 43:  # - +
        neg = buf[i] == 45
        i += 1
    ip = 0.0
    nd = 0
    while i < b and 48 <= buf[i] <= 57:
        ip = ip * 10.0 + (buf[i] - 48)
        i += 1
        nd += 1
    fp = 0.0
    scale = 1.0
    if i < b and buf[i] == 46:  # .
        i += 1
        while i < b and 48 <= buf[i] <= 57:
            fp = fp * 10.0 + (buf[i] - 48)
            scale *= 10.0
            i += 1
            nd += 1
    if i != b or nd == 0:
        return np.nan, False
    v = ip + fp / scale
    return (-v if neg else v), True


@_kernel()
def _parse_int(buf, a, b):
    if a >= b:
        return -1, True
    v = 0
    for i in range(a, b):
        c = buf[i]
        if c < 48 or c > 57:
            return -1, False
        v = v * 10 + (c - 48)
    return wrap_i64(v), True


@_kernel()
def _parse_tod(buf, a, b):
    """hhmmss[.sss...] -> ns since midnight, or -1. ok=False when malformed."""
    if a >= b:
        return -1, True
    if b - a < 6:
        return -1, False
    for i in range(a, a + 6):
        if buf[i] < 48 or buf[i] > 57:
            return -1, False
    hh = (buf[a] - 48) * 10 + buf[a + 1] - 48
    mm = (buf[a + 2] - 48) * 10 + buf[a + 3] - 48
    ss = (buf[a + 4] - 48) * 10 + buf[a + 5] - 48
    if hh > 23 or mm > 59 or ss > 60:
        return -1, False
    frac = 0
    scale = NS_PER_S
    i = a + 6
    if i < b:
        if buf[i] != 46:
            return -1, False
        i += 1
        while i < b:
            c = buf[i]
            if c < 48 or c > 57:
                return -1, False
            if scale > 1:
                scale //= 10
                frac += (c - 48) * scale
            i += 1
    return ((hh * 60 + mm) * 60 + ss) * NS_PER_S + frac, True


@_kernel(inline="always")
def _signed_degrees(deg, mins, h, is_lat):
    """Degrees and minutes + hemisphere byte (N S E W) -> signed degrees, range-checked; (nan, False) if bad."""
    if mins >= 60.0:
        return np.nan, False
    v = deg + mins / 60.0
    if is_lat:
        if h == 78:  # N
            pass
        elif h == 83:  # S
            v = -v
        else:
            return np.nan, False
        if v > 90.0 or v < -90.0:
            return np.nan, False
    else:
        if h == 69:  # E
            pass
        elif h == 87:  # W
            v = -v
        else:
            return np.nan, False
        if v > 180.0 or v < -180.0:
            return np.nan, False
    return v, True


@_kernel(name="_parse_coord")
def _parse_coord_loop(buf, a, b, ha, hb, is_lat):
    """(d)ddmm.mmmm + hemisphere -> signed degrees; (nan, True) when empty."""
    if a >= b and ha >= hb:
        return np.nan, True
    if a >= b or hb - ha != 1:
        return np.nan, False
    h = buf[ha]
    ip = 0
    i = a
    while i < b and 48 <= buf[i] <= 57:
        ip = ip * 10 + (buf[i] - 48)
        i += 1
    ip = wrap_i64(ip)
    if i == a:
        return np.nan, False
    fr = 0.0
    scale = 1.0
    if i < b:
        if buf[i] != 46:
            return np.nan, False
        i += 1
        while i < b:
            c = buf[i]
            if c < 48 or c > 57:
                return np.nan, False
            fr = fr * 10.0 + (c - 48)
            scale *= 10.0
            i += 1
    deg = ip // 100
    mins = (ip % 100) + fr / scale
    return _signed_degrees(deg, mins, h, is_lat)


@_kernel()
def _days_from_civil(y, m, d):
    """Days since 1970-01-01 of a proleptic Gregorian date (H. Hinnant's algorithm)."""
    y -= m <= 2
    era = (y if y >= 0 else y - 399) // 400
    yoe = y - era * 400
    mp = (m + 9) % 12
    doy = (153 * mp + 2) // 5 + d - 1
    doe = yoe * 365 + yoe // 4 - yoe // 100 + doy
    return era * 146097 + doe - 719468


@_kernel()
def _valid_dmy(d, m, y):
    if m < 1 or m > 12 or d < 1:
        return False
    mdays = 31
    if m == 4 or m == 6 or m == 9 or m == 11:
        mdays = 30
    elif m == 2:
        leap = (y % 4 == 0 and y % 100 != 0) or (y % 400 == 0)
        mdays = 29 if leap else 28
    return d <= mdays


#: GNS mode chars -> GGA quality codes: N0 A1 D2 P3 R4 F5 E6 M7 S8
@_kernel(inline="always")
def _gns_code(mc):
    if mc == 78:
        return 0
    if mc == 65:
        return 1
    if mc == 68:
        return 2
    if mc == 80:
        return 3
    if mc == 82:
        return 4
    if mc == 70:
        return 5
    if mc == 69:
        return 6
    if mc == 77:
        return 7
    if mc == 83:
        return 8
    return -1


# preference among real fixes: GPS < DGPS < PPS < RTK float < RTK fixed
_GNS_RANK = np.array([0, 1, 2, 3, 5, 4, 0, 0, 0], np.int8)

# ---- plain-Python equivalents of the field parsers (bytes methods instead of digit loops)
_NUM_RE = re.compile(rb"([+-]?)([0-9]*)(?:\.([0-9]*))?")
_COORD_RE = re.compile(rb"([0-9]+)(?:\.([0-9]*))?")
_POW10 = [1.0]
for _k in range(40):
    _POW10.append(_POW10[-1] * 10.0)  # the same products as the loops' `scale *= 10.0`


def _parse_num_py(buf, a, b):
    """:func:`_parse_num_loop` for plain Python: digits converted by int() (exact below 16 digits)."""
    if a >= b:
        return np.nan, True
    m = _NUM_RE.fullmatch(buf, a, b)
    if m is None:
        return np.nan, False
    sgn, ips, fps = m.groups()
    fps = fps or b""
    if len(ips) > 15 or len(fps) > 15:
        return _parse_num_loop(buf, a, b)
    if not ips and not fps:
        return np.nan, False
    v = (float(int(ips)) if ips else 0.0) + (float(int(fps)) if fps else 0.0) / _POW10[len(fps)]
    return (-v if sgn == b"-" else v), True


def _parse_coord_py(buf, a, b, ha, hb, is_lat):
    """:func:`_parse_coord_loop` for plain Python (same arithmetic, digits converted by int())."""
    if a >= b and ha >= hb:
        return np.nan, True
    if a >= b or hb - ha != 1:
        return np.nan, False
    m = _COORD_RE.fullmatch(buf, a, b)
    if m is None:
        return np.nan, False
    ips, frs = m.groups()
    frs = frs or b""
    if len(ips) > 18 or len(frs) > 15:
        return _parse_coord_loop(buf, a, b, ha, hb, is_lat)
    ip = int(ips)
    fr = float(int(frs)) if frs else 0.0
    deg = ip // 100
    mins = (ip % 100) + fr / _POW10[len(frs)]
    return _signed_degrees(deg, mins, buf[ha], is_lat)


_parse_num = _parse_num_py
_parse_coord = _parse_coord_py


@_kernel(inline="always", name="_body")
def _body_loop(buf, j, limit, fpos):
    """Sentence body from j: (end, XOR checksum, number of commas); comma k at fpos[k] (k < 40).

    The body ends at the first byte that is not printable ASCII, or at ``$`` or ``*``.
    """
    x = 0
    nf = 0
    while j < limit:
        cj = buf[j]
        if cj < 32 or cj > 126 or cj == 36 or cj == 42:
            break
        if cj == 44:
            nf += 1
            if nf < 40:
                fpos[nf] = j
        x ^= cj
        j += 1
    return j, x, nf


_BODY_END = re.compile(rb"[^\x20-\x7e]|[$*]")


def _body(buf, j, limit, fpos):
    """:func:`_body_loop` for plain Python, with bytes methods (C loops) instead of a byte loop."""
    m = _BODY_END.search(buf, j, limit)
    end = m.start() if m is not None else limit
    seg = buf[j:end]
    n = end - j
    x = 0
    if n:
        x = int.from_bytes(seg, "little")
        width = 1
        while width < n:
            width <<= 1
        while width > 1:  # fold halves: byte-wise XOR of the two halves, down to one byte
            width >>= 1
            x = (x >> (8 * width)) ^ (x & ((1 << (8 * width)) - 1))
    nf = seg.count(b",")
    k = seg.find(b",")
    f = 1
    while k >= 0 and f < 40:
        fpos[f] = j + k
        f += 1
        k = seg.find(b",", k + 1)
    return end, x, nf


@_kernel(inline="always", name="_new_fpos")
def _new_fpos_array():
    return np.empty(40, np.int64)


def _new_fpos():
    """Field-delimiter positions of one sentence (a list for plain Python: faster items)."""
    return [0] * 40


@_kernel(nogil=True)
def _scan(buf, final, ck_mode, out_typ, out_tod, out_date, out_lat, out_lon, out_alt,
          out_q, out_ns, out_hdop, out_sog, out_cog, out_stat, out_mode, out_hacc, counts):
    """Find, check and decode sentences in buf. Returns (n_sentences, bytes_consumed).

    When not ``final``, stops at the last line end so that the caller can carry
    the incomplete tail over to the next chunk.
    """
    n = len(buf)
    limit = n
    if not final:
        limit = -1
        for k in range(n - 1, -1, -1):
            if buf[k] == 10 or buf[k] == 13:
                limit = k + 1
                break
        if limit < 0:
            return 0, 0
    ns = 0
    fpos = _new_fpos()
    i = 0
    line_start = True
    junk = 0  # non-whitespace junk bytes seen on the current line outside sentences
    lr = -1  # reason the current line is bad (first problem found), -1 if none: one count per line
    while i < limit:
        c = buf[i]
        if c == 10 or c == 13:
            if lr >= 0:
                counts[lr] += 1
            elif junk > 0:
                counts[B_GARBAGE] += 1
            junk = 0
            lr = -1
            line_start = True
            i += 1
            continue
        if c == 35 and line_start:  # '#' comment line (a '$' ends it: a lost newline)
            counts[7] += 1
            while i < limit and buf[i] != 10 and buf[i] != 13 and buf[i] != 36:
                i += 1
            line_start = False
            continue
        if c != 36:  # not '$'
            if c != 32 and c != 9 and c != 0 and c != 0xEF and c != 0xBB and c != 0xBF:
                junk += 1
            line_start = False
            i += 1
            continue
        line_start = False
        # ---- a sentence candidate starting at i
        start = i
        fpos[0] = i  # position of the delimiter before field k (field 0 = address)
        j, x, nf = _body(buf, i + 1, limit, fpos)
        body_end = j
        has_ck = False
        ck_ok = False
        end = j
        terminated = False  # ended cleanly (line end / EOF) rather than cut
        if j < limit and buf[j] == 42:  # '*'
            if j + 2 < n and _hexval(buf[j + 1]) >= 0 and _hexval(buf[j + 2]) >= 0:
                has_ck = True
                ck_ok = (_hexval(buf[j + 1]) * 16 + _hexval(buf[j + 2])) == x
                end = j + 3
                terminated = True
            else:
                end = j + 1
        else:
            if j >= limit or buf[j] == 10 or buf[j] == 13:
                terminated = True
        i = end
        if body_end - start < 6:
            if lr < 0:
                lr = B_GARBAGE
            continue
        if has_ck:
            if ck_mode != 2 and not ck_ok:
                if lr < 0:
                    lr = B_CHECKSUM
                continue
        else:
            if ck_mode == 1:
                if lr < 0:
                    lr = B_NOCHECKSUM
                continue
            if not terminated:
                if lr < 0:
                    lr = B_TRUNCATED
                continue
        nfield = nf + 1
        if nf + 1 < 40:
            fpos[nf + 1] = body_end
        # sentence type from the address field: $ttSSS (talker 2 chars) or $PXXXX
        a0 = start + 1
        alen = (fpos[1] if nf >= 1 else body_end) - a0
        # 5 chars, or 6 with a trailing 'H' (Unicore high-precision GGAH/RMCH/GNSH...)
        if not (alen == 5 or (alen == 6 and buf[a0 + 5] == 72)) or buf[a0] == 80:
            counts[6] += 1
            continue
        s0 = buf[a0 + 2]
        s1 = buf[a0 + 3]
        s2 = buf[a0 + 4]
        typ = T_OTHER
        need = 0
        if s0 == 71 and s1 == 71 and s2 == 65:  # GGA
            typ = T_GGA
            need = 14
        elif s0 == 82 and s1 == 77 and s2 == 67:  # RMC
            typ = T_RMC
            need = 11
        elif s0 == 71 and s1 == 76 and s2 == 76:  # GLL
            typ = T_GLL
            need = 5
        elif s0 == 71 and s1 == 78 and s2 == 83:  # GNS
            typ = T_GNS
            need = 12
        elif s0 == 90 and s1 == 68 and s2 == 65:  # ZDA
            typ = T_ZDA
            need = 6
        elif s0 == 71 and s1 == 83 and s2 == 65:  # GSA
            typ = T_GSA
            need = 2
        elif s0 == 71 and s1 == 83 and s2 == 84:  # GST
            typ = T_GST
            need = 8
        if typ == T_OTHER:
            counts[6] += 1
            continue
        # with a valid checksum accept a shorter (older-standard) sentence down
        # to the fields we use; without one insist on the full count
        minf = need
        if has_ck:
            if typ == T_GGA:
                minf = 9
            elif typ == T_RMC:
                minf = 10
            elif typ == T_GNS:
                minf = 9
            elif typ == T_ZDA:
                minf = 4
        if nf < minf or nf >= 39:
            if lr < 0:
                lr = B_FIELDS if has_ck else B_TRUNCATED
            continue
        # field k spans (fpos[k]+1, fpos[k+1])
        tod = np.int64(-1)
        date = np.int32(-1)
        lat = np.nan
        lon = np.nan
        alt = np.nan
        q = np.int8(-1)
        nsat = np.int16(-1)
        hdop = np.nan
        sog = np.nan
        cog = np.nan
        stat = np.int8(-1)
        mode = np.uint8(0)
        hacc = np.nan
        ok = True
        if typ == T_GGA or typ == T_GNS:
            tod, ok1 = _parse_tod(buf, fpos[1] + 1, fpos[2])
            lat, ok2 = _parse_coord(buf, fpos[2] + 1, fpos[3], fpos[3] + 1, fpos[4], True)
            lon, ok3 = _parse_coord(buf, fpos[4] + 1, fpos[5], fpos[5] + 1, fpos[6], False)
            ok = ok1 and ok2 and ok3
            if typ == T_GGA:
                qi, ok4 = _parse_int(buf, fpos[6] + 1, fpos[7])
                if qi > 9:
                    ok4 = False  # the sentence is rejected: its quality is never stored
                    qi = -1
                q = np.int8(qi)
                mode = np.uint8(0)
            else:
                # GNS mode indicator: one char per constellation; the best one counts
                best = -1
                for k in range(fpos[6] + 1, fpos[7]):
                    code = _gns_code(buf[k])
                    if 1 <= code <= 5:
                        if not (1 <= best <= 5) or _GNS_RANK[code] > _GNS_RANK[best]:
                            best = code
                    elif code >= 6:
                        if not (1 <= best <= 5):
                            best = code
                    elif code == 0 and best < 0:
                        best = 0
                q = np.int8(best)
                ok4 = True
            nsi, ok5 = _parse_int(buf, fpos[7] + 1, fpos[8])
            nsat = np.int16(nsi if nsi < 1000 else -1)
            hdop, ok6 = _parse_num(buf, fpos[8] + 1, fpos[9])
            if nfield > 9:
                alt, ok7 = _parse_num(buf, fpos[9] + 1, fpos[10])
            else:
                ok7 = True
            ok = ok and ok4 and ok5 and ok6 and ok7
        elif typ == T_RMC:
            tod, ok1 = _parse_tod(buf, fpos[1] + 1, fpos[2])
            sc = buf[fpos[2] + 1] if fpos[3] - fpos[2] == 2 else 0
            if sc == 65:
                stat = np.int8(1)
            elif sc == 86:
                stat = np.int8(0)
            lat, ok2 = _parse_coord(buf, fpos[3] + 1, fpos[4], fpos[4] + 1, fpos[5], True)
            lon, ok3 = _parse_coord(buf, fpos[5] + 1, fpos[6], fpos[6] + 1, fpos[7], False)
            kn, ok4 = _parse_num(buf, fpos[7] + 1, fpos[8])
            sog = kn * KNOT_MS
            cog, ok5 = _parse_num(buf, fpos[8] + 1, fpos[9])
            da = fpos[9] + 1
            db = fpos[10]
            ok6 = True
            if db - da == 6:
                dd, okd = _parse_int(buf, da, da + 2)
                mo, okm = _parse_int(buf, da + 2, da + 4)
                yy, oky = _parse_int(buf, da + 4, da + 6)
                if okd and okm and oky:
                    yyyy = yy + (2000 if yy < 80 else 1900)
                    if _valid_dmy(dd, mo, yyyy):
                        date = np.int32(_days_from_civil(yyyy, mo, dd))
                    else:
                        ok6 = False
                else:
                    ok6 = False
            elif db > da:
                ok6 = False
            if nfield > 12 and fpos[13] - fpos[12] == 2:
                mode = buf[fpos[12] + 1]
            ok = ok1 and ok2 and ok3 and ok4 and ok5 and (ok6 or tod >= 0)
            if not ok6:
                date = np.int32(-1)
        elif typ == T_GLL:
            lat, ok2 = _parse_coord(buf, fpos[1] + 1, fpos[2], fpos[2] + 1, fpos[3], True)
            lon, ok3 = _parse_coord(buf, fpos[3] + 1, fpos[4], fpos[4] + 1, fpos[5], False)
            tod, ok1 = _parse_tod(buf, fpos[5] + 1, fpos[6])
            if nfield > 6:
                sc = buf[fpos[6] + 1] if fpos[7] - fpos[6] == 2 else 0
                if sc == 65:
                    stat = np.int8(1)
                elif sc == 86:
                    stat = np.int8(0)
            if nfield > 7 and fpos[8] - fpos[7] == 2:
                mode = buf[fpos[7] + 1]
            ok = ok1 and ok2 and ok3
        elif typ == T_ZDA:
            tod, ok1 = _parse_tod(buf, fpos[1] + 1, fpos[2])
            dd, okd = _parse_int(buf, fpos[2] + 1, fpos[3])
            mo, okm = _parse_int(buf, fpos[3] + 1, fpos[4])
            yy, oky = _parse_int(buf, fpos[4] + 1, fpos[5])
            ok = ok1 and okd and okm and oky
            if ok and dd >= 0 and mo >= 0 and yy >= 0:
                if yy < 100:
                    yy += 2000 if yy < 80 else 1900
                if _valid_dmy(dd, mo, yy):
                    date = np.int32(_days_from_civil(yy, mo, dd))
                else:
                    ok = False
        elif typ == T_GSA:
            fm, ok = _parse_int(buf, fpos[2] + 1, fpos[3])
            q = np.int8(fm if 0 <= fm <= 3 else -1)
        elif typ == T_GST:
            tod, ok1 = _parse_tod(buf, fpos[1] + 1, fpos[2])
            slat, ok2 = _parse_num(buf, fpos[6] + 1, fpos[7])
            slon, ok3 = _parse_num(buf, fpos[7] + 1, fpos[8])
            hacc = np.sqrt(slat * slat + slon * slon)
            ok = ok1 and ok2 and ok3
        if not ok:
            if lr < 0:
                lr = B_FIELDS
            continue
        counts[5] += 1
        out_typ[ns] = typ
        out_tod[ns] = tod
        out_date[ns] = date
        out_lat[ns] = lat
        out_lon[ns] = lon
        out_alt[ns] = alt
        out_q[ns] = q
        out_ns[ns] = nsat
        out_hdop[ns] = hdop
        out_sog[ns] = sog
        out_cog[ns] = cog
        out_stat[ns] = stat
        out_mode[ns] = mode
        out_hacc[ns] = hacc
        ns += 1
    if final:
        if lr >= 0:
            counts[lr] += 1
        elif junk > 0:
            counts[B_GARBAGE] += 1
    return ns, limit


# position priority per type (lower wins): GGA, GNS, RMC, GLL
_POS_PRI = np.array([9, 0, 2, 3, 1, 9, 9, 9], np.int8)


@_kernel(nogil=True)
def _merge(typ, tod, date, lat, lon, alt, q, nsat, hdop, sog, cog, stat, mode, hacc,
           e_tod, e_date, e_lat, e_lon, e_alt, e_q, e_ns, e_hdop, e_sog, e_cog,
           e_stat, e_gsa, e_hacc, e_ppri, e_types):
    """Merge consecutive sentences with the same time of day into epochs.

    Returns the number of epochs.  GSA (no time) attaches to the current epoch.
    Position priority GGA > GNS > RMC > GLL; quality from GGA/GNS, else RMC/GLL
    status/mode; date from RMC or ZDA; speed/course from RMC; accuracy from GST.
    """
    ne = -1
    cur = np.int64(-2)
    for k in range(len(typ)):
        t = typ[k]
        if t != T_GSA:
            if tod[k] < 0:
                continue  # a timed sentence type without a time: nothing to attach
            if tod[k] != cur:
                ne += 1
                cur = tod[k]
                e_tod[ne] = cur
                e_date[ne] = -1
                e_lat[ne] = np.nan
                e_lon[ne] = np.nan
                e_alt[ne] = np.nan
                e_q[ne] = -1
                e_ns[ne] = -1
                e_hdop[ne] = np.nan
                e_sog[ne] = np.nan
                e_cog[ne] = np.nan
                e_stat[ne] = -1
                e_gsa[ne] = -1
                e_hacc[ne] = np.nan
                e_ppri[ne] = 99
                e_types[ne] = 0
        if ne < 0:
            continue
        e_types[ne] |= 1 << t
        if t == T_GSA:
            if q[k] >= 0:
                e_gsa[ne] = q[k]
            continue
        p = _POS_PRI[t]
        if p < e_ppri[ne] and not np.isnan(lat[k]) and not np.isnan(lon[k]):
            e_ppri[ne] = p
            e_lat[ne] = lat[k]
            e_lon[ne] = lon[k]
        if t == T_GGA or t == T_GNS:
            if e_q[ne] < 0 or t == T_GGA:
                e_q[ne] = q[k]
            if nsat[k] >= 0 and (e_ns[ne] < 0 or t == T_GGA):
                e_ns[ne] = nsat[k]
            if not np.isnan(hdop[k]) and (np.isnan(e_hdop[ne]) or t == T_GGA):
                e_hdop[ne] = hdop[k]
            if not np.isnan(alt[k]) and (np.isnan(e_alt[ne]) or t == T_GGA):
                e_alt[ne] = alt[k]
        elif t == T_RMC:
            if date[k] >= 0:
                e_date[ne] = date[k]
            e_sog[ne] = sog[k]
            e_cog[ne] = cog[k]
            if stat[k] >= 0:
                e_stat[ne] = stat[k]
            m = mode[k]
            if m == 78:  # 'N' data not valid
                e_stat[ne] = 0
            elif m == 69 or m == 77 or m == 83:  # E, M, S
                if e_q[ne] < 0:
                    e_q[ne] = 6 if m == 69 else (7 if m == 77 else 8)
        elif t == T_GLL:
            if stat[k] >= 0 and e_stat[ne] < 0:
                e_stat[ne] = stat[k]
        elif t == T_ZDA:
            if date[k] >= 0 and e_date[ne] < 0:
                e_date[ne] = date[k]
        elif t == T_GST:
            if not np.isnan(hacc[k]):
                e_hacc[ne] = hacc[k]
    return ne + 1


# ----------------------------------------------------------------------------- python
_SENT_FIELDS = [
    ("typ", np.int8), ("tod", np.int64), ("date", np.int32), ("lat", np.float64),
    ("lon", np.float64), ("alt", np.float64), ("q", np.int8), ("ns", np.int16),
    ("hdop", np.float32), ("sog", np.float32), ("cog", np.float32), ("stat", np.int8),
    ("mode", np.uint8), ("hacc", np.float32),
]
_EPOCH_FIELDS = [
    ("tod", np.int64), ("date", np.int32), ("lat", np.float64), ("lon", np.float64),
    ("alt", np.float64), ("q", np.int8), ("ns", np.int16), ("hdop", np.float32),
    ("sog", np.float32), ("cog", np.float32), ("stat", np.int8), ("gsa", np.int8),
    ("hacc", np.float32), ("ppri", np.int8), ("types", np.int32),
]
_CK = {"verify": 0, "require": 1, "ignore": 2}


def _parse_chunk(data: bytes | memoryview, final: bool, ck_mode: int, counts: np.ndarray, engine: str):
    """Scan and merge one line-aligned chunk with the kernels run by ``engine``.

    ``engine="python"`` runs the kernels as plain Python over ``bytes`` (whose items are
    Python ints, as numba's integer promotion of uint8 gives).  Where numba would silently
    truncate a value into a narrower integer column (an absurd 20-digit field), numpy refuses
    (OverflowError); the chunk is then parsed again compiled, so both engines give the same
    result for every input.
    """
    if engine == "python":
        c = np.zeros(N_COUNTS, np.int64)
        try:
            if final:  # whole lines: scanned (well-formed lines) and merged vectorised, io/_nmea_vec.py
                from driftproc.io._nmea_vec import merge_sentences

                ep, used = merge_sentences(_scan_lines(bytes(data), ck_mode, c)), len(data)
            else:
                ep, used = _run_kernels(_scan, _merge, bytes(data), final, ck_mode, c, as_lists=True)
        except (OverflowError, ValueError):
            log.debug("a field out of range for the plain-Python kernels; parsing the chunk compiled")
        else:
            counts += c
            return ep, used
    jit = _K.compiled()
    buf = np.frombuffer(data, dtype=np.uint8)
    return _run_kernels(jit["_scan"], jit["_merge"], buf, final, ck_mode, counts, as_lists=False)


def _run_kernels(scan, merge, buf, final, ck_mode, counts, *, as_lists: bool):
    cap = buf.count(b"$") + 1 if isinstance(buf, bytes) else _count_byte(buf, 36) + 1
    # one block in huge pages for the 14 columns (0.2-2 MB each at 16 MB a chunk: alone, below the
    # 4 MB from which numpy asks for huge pages, they were faulted in 4 kB at a time); written whole
    s = dict(zip([name for name, _ in _SENT_FIELDS], empty_columns(cap, [dt for _, dt in _SENT_FIELDS], huge=True)))
    nsent, used = scan(buf, final, ck_mode, *(s[name] for name, _ in _SENT_FIELDS), counts)
    return _merge_sentences(merge, {k: v[:nsent] for k, v in s.items()}, as_lists=as_lists), used


def _count_byte(buf: np.ndarray, value: int, step: int = 1 << 20) -> int:
    """How many bytes of ``buf`` equal ``value``, compared 1 MB at a time.

    ``np.count_nonzero(buf == value)`` on a 16 MB chunk makes a fresh 16 MB mask, page-faulted
    in every time; the 1 MB masks reuse the same heap memory.
    """
    return sum(int(np.count_nonzero(buf[i:i + step] == value)) for i in range(0, buf.size, step))


def _scan_lines(data: bytes, ck_mode: int, counts: np.ndarray) -> dict:
    """The sentences of whole lines, as plain-Python ``_scan`` finds them (vectorised where it can)."""
    from driftproc.io._nmea_vec import scan_sentences

    return scan_sentences(data, ck_mode, counts)


def _merge_sentences(merge, s: dict, *, as_lists: bool) -> dict:
    """Epochs of the sentence columns ``s`` (``_merge`` run plain or compiled)."""
    nsent = len(s["typ"])
    # one array per column, not one block: sized by the sentences but filled only up to the
    # epochs (about half), so in a huge-page block the unused tails would be resident
    e = {name: np.empty(max(nsent, 1), dt) for name, dt in _EPOCH_FIELDS}
    # plain Python reads list items (Python ints/floats: numba's typing of `1 << t` on an int8 t
    # is int64, numpy's would be int8)
    ins = [s[name].tolist() if as_lists else s[name] for name, _ in _SENT_FIELDS]
    ne = merge(*ins, *(e[name] for name, _ in _EPOCH_FIELDS))
    return {k: v[:ne] for k, v in e.items()}


#: bytes this process has parsed with the plain-Python kernels by the ``auto`` engine choice
_python_bytes = 0


def _choose_engine(engine: str, nbytes: int) -> str:
    """``auto``: plain Python while this process's plain-Python bytes stay within the limit.

    The limit is per process, not per file (a folder of many small logs costs as much as one
    big one), and once the compiled kernels are loaded they are always used.
    """
    global _python_bytes
    if engine not in ENGINES:
        raise ValueError(f"engine must be one of {ENGINES}, not {engine!r}")
    if engine == "auto":
        if not _K.loaded and _python_bytes + nbytes <= PYTHON_MAX_BYTES:
            _python_bytes += nbytes
            return "python"
        return "numba"
    return engine


def _join_boundary(a: dict, b: dict) -> tuple[dict, dict]:
    """Merge the last epoch of chunk a with the first of chunk b when they share a time."""
    if not len(a["tod"]) or not len(b["tod"]) or a["tod"][-1] != b["tod"][0]:
        return a, b
    last = {k: v[-1] for k, v in a.items()}
    first = {k: v[0] for k, v in b.items()}
    m = dict(last)
    if first["ppri"] < last["ppri"]:
        m["lat"], m["lon"], m["ppri"] = first["lat"], first["lon"], first["ppri"]
    for k, miss in (("date", -1), ("q", -1), ("ns", -1), ("stat", -1), ("gsa", -1)):
        if m[k] == miss:
            m[k] = first[k]
    for k in ("alt", "hdop", "sog", "cog", "hacc"):
        if np.isnan(m[k]):
            m[k] = first[k]
    m["types"] = last["types"] | first["types"]
    a = {k: v.copy() for k, v in a.items()}
    for k in a:
        a[k][-1] = m[k]
    b = {k: v[1:] for k, v in b.items()}
    return a, b


def parse_nmea_bytes(data: bytes, *, checksum: str = "verify", engine: str = "auto"):
    """Decode NMEA bytes held in memory.

    Parameters
    ----------
    data : bytes
        The log's bytes.
    checksum : {"verify", "require", "ignore"}
        Checksum policy (see module docstring).
    engine : {"auto", "python", "numba"}
        Run the kernels as plain Python or compiled; ``auto`` picks plain Python while the
        process has parsed at most :data:`PYTHON_MAX_BYTES` that way (and has not loaded the
        compiled kernels).  Both give bit-identical results.

    Returns
    -------
    epochs : dict of ndarray
        One entry per epoch (``tod`` ns since midnight, ``date`` days since 1970 or -1, ...).
    counts : ndarray of int64
        Bad lines by reason (:data:`BAD_NAMES`), decoded sentences, other sentences, comments.
    """
    if checksum not in _CK:
        raise ValueError(f"checksum must be one of {CHECKSUM_MODES}, not {checksum!r}")
    counts = np.zeros(N_COUNTS, np.int64)
    ep, _ = _parse_chunk(data, True, _CK[checksum], counts, _choose_engine(engine, len(data)))
    return ep, counts


class _Bar:
    """A tqdm byte counter on stderr for a large file, only on a terminal and not with -q."""

    def __init__(self, total: int, name: str, enabled: bool | None):
        self.bar = None
        if enabled is None:
            enabled = (
                total >= PROGRESS_MIN_BYTES
                and sys.stderr.isatty()
                and logging.getLogger("driftproc").getEffectiveLevel() <= logging.WARNING
            )
        if enabled:
            try:
                from tqdm import tqdm
            except ImportError:  # the bar is a convenience
                return
            self.bar = tqdm(total=total, desc=f"reading {name}", unit="B", unit_scale=True,
                            file=sys.stderr, leave=False)

    def update(self, n: int) -> None:
        if self.bar is not None:
            self.bar.update(n)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


#: worker threads parsing chunks with the compiled kernels (they release the GIL); measured
#: in docs/processing.md section 7
NUMBA_THREADS = 2


def _last_line_end(buf: np.ndarray, end: int) -> int:
    """The index after the last line feed or carriage return in ``buf[:end]`` (0 when there is none).

    Searched in the last 64 kB first (a chunk's last line end is close to its end).
    """
    step = 1 << 16
    hi = end
    while hi > 0:
        lo = max(hi - step, 0)
        ends = np.flatnonzero((buf[lo:hi] == 10) | (buf[lo:hi] == 13))
        if ends.size:
            return lo + int(ends[-1]) + 1
        hi, step = lo, step * 4
    return 0


def _read_epochs(path: Path, ck_mode: int, chunk_bytes: int, engine: str = "auto",
                 progress: bool | None = None):
    """Parse a file in line-aligned chunks (compiled: on worker threads, kernels release the GIL).

    At most three chunks are in flight, so memory stays bounded by the chunk
    size, not the file size.  The file's SHA-256 is computed on the way (the
    provenance record needs it; hashing separately would read the file twice).
    """
    import hashlib

    counts = np.zeros(N_COUNTS, np.int64)
    sha = hashlib.sha256()
    total = 0
    parts: list[dict] = []

    with open(path, "rb") as f:
        size = os.fstat(f.fileno()).st_size
        engine = _choose_engine(engine, size)
        bar = _Bar(size, path.name, progress)

        def work(data: bytes | memoryview):
            c = np.zeros(N_COUNTS, np.int64)
            ep, _ = _parse_chunk(data, True, ck_mode, c, engine)
            return ep, c

        def collect(res):
            nonlocal counts
            ep, c = res.result() if hasattr(res, "result") else res
            counts += c
            if parts:
                parts[-1], ep = _join_boundary(parts[-1], ep)
            if len(ep["tod"]):
                parts.append(ep)

        ex = None
        if engine == "numba" and NUMBA_THREADS > 1 and size > chunk_bytes:
            from concurrent.futures import ThreadPoolExecutor

            ex = ThreadPoolExecutor(NUMBA_THREADS)
        results: list = []
        try:
            carry = b""
            while True:
                # read straight after the carried tail into a new buffer (one copy of the bytes, not
                # three: chunks in flight on the worker threads keep their own buffers)
                k = len(carry)
                # sized to what is left (+64 kB for a file still growing); a numpy buffer, not a
                # bytearray: it is not zero-filled (16 MB of zeros cost 35 ms on a 138 kB file),
                # and it is in huge pages (a 140 MB log read into 4 kB pages took 35,000 page
                # faults): driftproc._memory.huge_empty
                buf = huge_empty(k + min(chunk_bytes, max(size - total, 0) + (64 << 10)))
                buf[:k] = np.frombuffer(carry, np.uint8)
                mv = memoryview(buf)
                got = f.readinto(mv[k:])
                end = k + got
                sha.update(mv[k:end])
                total += got
                bar.update(got)
                data: bytes | memoryview
                if not got:
                    data, carry = carry, b""
                else:
                    cut = _last_line_end(buf, end)
                    if cut <= 0 and end < 4 * chunk_bytes:
                        carry = bytes(mv[:end])  # no line end yet: read more
                        continue
                    if cut <= 0:
                        cut = end  # a pathological file without line ends
                    data, carry = mv[:cut], bytes(mv[cut:end])
                if len(data):
                    results.append(ex.submit(work, data) if ex is not None else work(data))
                while len(results) > 2 or (results and (not got or ex is None)):
                    collect(results.pop(0))
                if not got:
                    break
            while results:
                collect(results.pop(0))
        finally:
            if ex is not None:
                ex.shutdown(wait=True)
            bar.close()
    if not parts:
        ep = {name: np.empty(0, dt) for name, dt in _EPOCH_FIELDS}
    else:
        # each column in its own huge-page buffer (freed on its own when the reader drops it)
        n_ep = sum(len(p["tod"]) for p in parts)
        ep = {}
        for name, v in parts[0].items():
            col = huge_empty(n_ep * v.itemsize).view(v.dtype)
            ep[name] = np.concatenate([p[name] for p in parts], out=col, casting="no")
    return ep, counts, total, sha.hexdigest()


def _resolve_dates(tod: np.ndarray, date: np.ndarray, first_day: int | None):
    """Calendar day of every epoch: observed dates win; the others are propagated.

    A time of day that falls by more than 12 h from one epoch to the next is a
    00:00 UTC wrap (+1 day); one that rises by more than 12 h is a step back
    over midnight (-1 day).  Epochs without a date of their own take
    ``base + wraps`` from the nearest earlier dated epoch (the first dated one
    for leading epochs), or from ``first_day`` when the log has no date at all.
    Returns int64 days (-1 where unknown).
    """
    n = tod.size
    if n == 0:
        return np.empty(0, np.int64)
    d = np.diff(tod)
    step = np.zeros(n, np.int64)
    step[1:] = (d < -DAY_NS // 2).astype(np.int64) - (d > DAY_NS // 2).astype(np.int64)
    cum = np.cumsum(step)
    has = date >= 0
    if not has.any():
        if first_day is None:
            return np.full(n, -1, np.int64)
        return first_day + cum
    base = np.where(has, date.astype(np.int64) - cum, -1)
    idx = np.where(has, np.arange(n), -1)
    np.maximum.accumulate(idx, out=idx)
    first = int(np.argmax(has))
    idx[idx < 0] = first
    days = base[idx] + cum
    if first_day is not None:
        # a user-given first day applies to leading epochs before any dated one
        lead = np.arange(n) < first
        days[lead] = first_day + cum[lead]
    days[has] = date[has]
    return days


_ISO_DATE = re.compile(r"\d{4}-\d{2}-\d{2}")


def _first_day(date) -> int:
    """Days since 1970 of ``--date`` (a plain ISO date without pandas; other spellings as pandas reads them)."""
    text = str(date)
    if _ISO_DATE.fullmatch(text) and 1678 <= int(text[:4]) <= 2261:  # within pandas' ns range
        try:
            return int(np.datetime64(text, "D").astype(np.int64))
        except ValueError:
            pass  # e.g. 2024-02-30: pandas decides (and refuses)
    import pandas as pd

    try:
        return int(pd.Timestamp(text).normalize().value // DAY_NS)
    except (ValueError, TypeError):
        raise ValueError(f"--date {date!r} is not a date (use YYYY-MM-DD)") from None


def read_nmea(
    path: str | os.PathLike,
    *,
    checksum: str = "verify",
    date: str | None = None,
    chunk_bytes: int = 16 << 20,
    engine: str = "auto",
    progress: bool | None = None,
) -> ReadResult:
    """Read an NMEA 0183 log into one row per epoch.

    Parameters
    ----------
    path : path-like
        The log file (any talker; GGA, RMC, GLL, GNS, ZDA, GSA, GST decoded).
    checksum : {"verify", "require", "ignore"}
        Checksum policy (see module docstring).
    date : str, optional
        ISO date (``YYYY-MM-DD``, UTC) of the first epoch for logs without RMC/ZDA.
    chunk_bytes : int
        Bytes read per chunk (memory bound).
    engine : {"auto", "python", "numba"}
        How the kernels run: plain Python (no numba import; the fast choice for a small
        file, where importing numba and loading its cache costs ~1 s) or compiled.
        ``auto``: plain Python while the process has parsed at most :data:`PYTHON_MAX_BYTES`
        that way and has not loaded the compiled kernels.  Results are bit-identical.
    progress : bool, optional
        A progress bar on stderr; default: for files above :data:`PROGRESS_MIN_BYTES` when
        stderr is a terminal and driftproc's log level is WARNING or lower (not with ``-q``).

    Returns
    -------
    ReadResult
        ``columns`` (and ``df``, built on first use) hold the raw columns of
        :mod:`driftproc.io.base`; ``time`` is NaT
        where no date could be found (flag ``NO_DATE``).  Epochs with neither
        position nor date information are dropped (e.g. a lone ZDA).
    """
    path = Path(path)
    if checksum not in _CK:
        raise ValueError(f"checksum must be one of {CHECKSUM_MODES}, not {checksum!r}")
    if engine not in ENGINES:
        raise ValueError(f"engine must be one of {ENGINES}, not {engine!r}")
    first_day = None if date is None else _first_day(date)
    try:
        ep, counts, nbytes, sha256 = _read_epochs(path, _CK[checksum], int(chunk_bytes), engine, progress)
    except FileNotFoundError:
        raise InputError(f"{path}: no such file") from None
    except IsADirectoryError:
        raise InputError(f"{path}: is a folder, not a log file") from None
    except OSError as e:
        raise InputError(f"{path}: cannot read: {e.strerror or e}") from None

    days = _resolve_dates(ep["tod"], ep["date"], first_day)
    # keep epochs that carry a position or at least a fix statement
    has_pos = ~np.isnan(ep["lat"])
    keep = has_pos | (ep["q"] == 0) | (ep["stat"] == 0)
    if not keep.all():  # (usually every epoch is kept: no copy of the columns then)
        days, ep = days[keep], {k: v[keep] for k, v in ep.items()}
    n = len(days)
    time_ns = np.where(days >= 0, days * DAY_NS + ep["tod"], NAT)  # int64 min is NaT

    flag = np.zeros(n, np.uint32)
    q = ep["q"].astype(np.int8)
    stat = ep["stat"]
    # quality for RMC/GLL-only epochs: status A -> GPS fix, V -> no fix
    noq = q < 0
    q = np.where(noq & (stat == 1), 1, q)
    q = np.where(noq & (stat == 0), 0, q).astype(np.int8)
    flag |= np.where((q == 0) | (stat == 0), np.uint32(Flag.NO_FIX), 0).astype(np.uint32)
    flag |= np.where(np.isnan(ep["lat"]), np.uint32(Flag.NO_POSITION), 0).astype(np.uint32)
    flag |= np.where(days < 0, np.uint32(Flag.NO_DATE), 0).astype(np.uint32)
    flag |= np.where(ep["gsa"] == 2, np.uint32(Flag.FIX_2D), 0).astype(np.uint32)
    flag |= np.where(ep["gsa"] == 1, np.uint32(Flag.NO_FIX), 0).astype(np.uint32)

    cols = raw_columns(
        n,
        time_ns=time_ns,
        lat=ep["lat"],
        lon=ep["lon"],
        alt=ep["alt"],
        fix_quality=q,
        hdop=ep["hdop"],
        n_sats=ep["ns"],
        h_acc=ep["hacc"],
        sog=ep["sog"],
        cog=ep["cog"],
        flag=flag,
    )
    bad = {name: int(counts[i]) for i, name in enumerate(BAD_NAMES) if counts[i]}
    n_ok, n_other, n_comment = int(counts[5]), int(counts[6]), int(counts[7])
    res = ReadResult(
        columns=cols,
        path=str(path),
        format="nmea",
        n_records=n_ok + n_other + int(sum(bad.values())),
        n_bad=int(sum(bad.values())),
        bad_reasons=bad,
        info={
            "bytes": int(nbytes),
            "sha256": sha256,
            "sentences_decoded": n_ok,
            "sentences_other": n_other,
            "comment_lines": n_comment,
            "checksum": checksum,
        },
    )
    if n and (days < 0).all():
        res.warnings.append(
            f"{path.name}: no date in the log (no RMC/ZDA); give --date YYYY-MM-DD "
            "for the first day, or these fixes stay rejected (NO_DATE)"
        )
    if n == 0:
        raise ParseError(
            f"{path}: no NMEA fixes found ({res.n_bad} bad records, {n_other} other sentences)"
        )
    return res
