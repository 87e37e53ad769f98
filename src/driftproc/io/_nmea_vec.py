"""Vectorised numpy scan of NMEA bytes: the plain-Python engine's fast route for well-formed lines.

The plain-Python engine runs :func:`driftproc.io.nmea._scan` byte by byte (about 0.1 s per
2,000 lines).  Most lines of a real log are *simple*: ``$`` at the line start, printable
ASCII, ``*hh`` and the line end, nothing else.  The kernel's state (comment, junk, the reason
a line is bad) is reset at every line end, so lines are independent: simple lines of the
handled sentence types (GGA, RMC, GLL, ZDA, GSA, GST and every other type, which is only
counted) are decoded here with whole-array numpy operations, every other line (junk,
comments, no checksum, two sentences on a line, GNS, a field too long for exact int64
arithmetic) by the kernel itself, one line at a time, and the sentences are put back in
line order.

Bit-identical to the kernel by construction: the field parsers below do the kernel's
arithmetic (``_parse_num_loop``: digits accumulated in float64, which is exact below 2**53,
i.e. up to 15 digits, plus ``fraction / 10.0**k`` with the same power of ten its repeated
``scale *= 10.0`` gives; ``_parse_coord_loop``: int64 digits, ``deg + mins / 60.0``), and a
line whose fields fall outside that range (more than 15 digits, a year that could overflow
int32) is handed to the kernel.  ``tests/io/test_nmea_vec.py`` compares the two on real logs,
edge cases and fuzzed input; ``tests/io/test_nmea_engines.py`` and the golden digests compare
the engine with numba's.
"""

from __future__ import annotations

import numpy as np

from driftproc.io import nmea as _n
from driftproc.schema import KNOT_MS

__all__ = ["scan_sentences", "merge_sentences"]

_HEX = np.full(256, -1, np.int16)
for _i, _c in enumerate(b"0123456789"):
    _HEX[_c] = _i
for _i, _c in enumerate(b"ABCDEF"):
    _HEX[_c] = 10 + _i
for _i, _c in enumerate(b"abcdef"):
    _HEX[_c] = 10 + _i
#: 10**k as the kernels' repeated ``scale *= 10.0`` computes it (exact up to 1e22)
_POW10F = np.array(_n._POW10[:23], np.float64)
_POW10I = 10 ** np.arange(19, dtype=np.int64)
#: most digits for which float64 accumulation (ip * 10.0 + d) is exact
_MAX_FLOAT_DIGITS = 15
#: most digits for which an int64 accumulation cannot overflow
_MAX_INT_DIGITS = 18

#: longest field decoded here
_MAX_FIELD = 24

# lines outcome codes
_SENT, _OTHER, _SLOW = -1, -2, -3


class _Fields:
    """Character matrix of one field per line: ``m[i, j]`` is byte j of line i's field (0 past its end)."""

    def __init__(self, b: np.ndarray, a: np.ndarray, e: np.ndarray):
        self.a = a
        n = np.maximum(e - a, 0)
        #: fields longer than this go to the kernel (keeps the matrix small whatever the line)
        self.long = n > _MAX_FIELD
        self.len = np.minimum(n, _MAX_FIELD)
        w = int(self.len.max()) if self.len.size else 0
        self.w = max(w, 1)
        j = np.arange(self.w)
        self.valid = j[None, :] < self.len[:, None]
        idx = np.minimum(a[:, None] + j[None, :], b.size - 1)
        self.m = np.where(self.valid, b[idx], 0)
        self.j = j[None, :]
        self.digit = self.valid & (self.m >= 48) & (self.m <= 57)
        self.d = np.where(self.digit, self.m.astype(np.int64) - 48, 0)

    def value(self, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
        """Integer value of the digits in columns [lo, hi) (caller guarantees digits, <= 18 of them)."""
        sel = (self.j >= lo[:, None]) & (self.j < hi[:, None])
        expo = np.clip(hi[:, None] - 1 - self.j, 0, 18)
        return np.where(sel, self.d * _POW10I[expo], 0).sum(axis=1)


def _parse_num(b, a, e):
    """:func:`~driftproc.io.nmea._parse_num_loop` on many fields: (value, ok, slow)."""
    f = _Fields(b, a, e)
    n = f.len
    empty = n == 0
    c0 = f.m[:, 0]
    sign = ((c0 == 45) | (c0 == 43)) & ~empty
    neg = (c0 == 45) & ~empty
    s = sign.astype(np.int64)
    body = f.valid & (f.j >= s[:, None])
    dot = body & (f.m == 46)
    ndot = dot.sum(axis=1)
    other = (body & ~f.digit & ~dot).any(axis=1)
    nd = (body & f.digit).sum(axis=1)
    dp = np.where(ndot > 0, np.argmax(dot, axis=1), n)
    n_int = dp - s
    n_frac = np.where(ndot > 0, n - dp - 1, 0)
    ok = empty | (~other & (ndot <= 1) & (nd > 0))
    slow = f.long | (ok & ~empty & ((n_int > _MAX_FLOAT_DIGITS) | (n_frac > _MAX_FLOAT_DIGITS)))
    good = ok & ~empty & ~slow
    ip = f.value(s, np.where(good, dp, s))
    fp = f.value(dp + 1, np.where(good, n, dp + 1))
    v = ip.astype(np.float64) + fp.astype(np.float64) / _POW10F[np.clip(n_frac, 0, 22)]
    v = np.where(neg, -v, v)
    return np.where(good, v, np.nan), ok, slow


def _parse_int(b, a, e):
    """:func:`~driftproc.io.nmea._parse_int` on many fields: (value, ok, slow)."""
    f = _Fields(b, a, e)
    n = f.len
    empty = n == 0
    ok = empty | (f.digit.sum(axis=1) == n)
    slow = f.long | (ok & (n > _MAX_INT_DIGITS))
    good = ok & ~empty & ~slow
    v = f.value(np.zeros_like(n), np.where(good, n, 0))
    return np.where(good, v, -1), ok, slow


def _parse_tod(b, a, e):
    """:func:`~driftproc.io.nmea._parse_tod` on many fields: (ns since midnight or -1, ok, slow)."""
    f = _Fields(b, a, e)
    n = f.len
    empty = n == 0
    six = (n >= 6) & f.digit[:, :6].all(axis=1) if f.w >= 6 else np.zeros(n.size, bool)
    z = np.zeros_like(n)
    hh = f.value(z, np.where(six, 2, 0))
    mm = f.value(np.full_like(n, 2), np.where(six, 4, 2))
    ss = f.value(np.full_like(n, 4), np.where(six, 6, 4))
    ok = six & (hh <= 23) & (mm <= 59) & (ss <= 60)
    if f.w > 6:
        has_frac = n > 6
        ok &= ~has_frac | (f.m[:, 6] == 46)
        tail = f.valid & (f.j >= 7)
        ok &= ~(tail & ~f.digit).any(axis=1)
        k = f.j - 7  # digit k of the fraction weighs 10**(8-k) ns; digits beyond the 9th are dropped
        w = np.where(tail & (k < 9), _POW10I[np.clip(8 - k, 0, 18)], 0)
        frac = (f.d * w).sum(axis=1)
    else:
        frac = z
    tod = ((hh * 60 + mm) * 60 + ss) * _n.NS_PER_S + frac
    return np.where(ok & ~empty, tod, -1), empty | ok, f.long


def _parse_coord(b, a, e, ha, hb, is_lat: bool):
    """:func:`~driftproc.io.nmea._parse_coord_loop` on many fields: (degrees, ok, slow)."""
    f = _Fields(b, a, e)
    n = f.len
    empty = (n == 0) & (hb <= ha)
    shape_ok = (n > 0) & (hb - ha == 1)
    dot = f.valid & (f.m == 46)
    ndot = dot.sum(axis=1)
    dp = np.where(ndot > 0, np.argmax(dot, axis=1), n)
    other = (f.valid & ~f.digit & ~dot).any(axis=1)
    n_fr = np.where(ndot > 0, n - dp - 1, 0)
    ok = shape_ok & ~other & (ndot <= 1) & (dp > 0)
    slow = f.long | (ok & ((dp > _MAX_INT_DIGITS) | (n_fr > _MAX_FLOAT_DIGITS)))
    good = ok & ~slow
    ip = f.value(np.zeros_like(n), np.where(good, dp, 0))
    fr = f.value(dp + 1, np.where(good, n, dp + 1))
    deg = ip // 100
    mins = (ip % 100).astype(np.float64) + fr.astype(np.float64) / _POW10F[np.clip(n_fr, 0, 22)]
    h = b[np.clip(ha, 0, b.size - 1)]
    v = deg.astype(np.float64) + mins / 60.0
    if is_lat:
        pos, negh, lim = h == 78, h == 83, 90.0
    else:
        pos, negh, lim = h == 69, h == 87, 180.0
    v = np.where(negh, -v, v)
    good &= (mins < 60.0) & (pos | negh) & (v <= lim) & (v >= -lim)
    return np.where(good, v, np.nan), empty | good, slow


def _days_from_civil(y, m, d):
    y = y - (m <= 2)
    era = np.where(y >= 0, y, y - 399) // 400
    yoe = y - era * 400
    mp = (m + 9) % 12
    doy = (153 * mp + 2) // 5 + d - 1
    doe = yoe * 365 + yoe // 4 - yoe // 100 + doy
    return era * 146097 + doe - 719468


def _valid_dmy(d, m, y):
    leap = ((y % 4 == 0) & (y % 100 != 0)) | (y % 400 == 0)
    mdays = np.where(np.isin(m, (4, 6, 9, 11)), 30, np.where(m == 2, np.where(leap, 29, 28), 31))
    return (m >= 1) & (m <= 12) & (d >= 1) & (d <= mdays)


def _status(b, F, k):
    """Status char of field k (A -> 1, V -> 0, else -1) when it is one byte long."""
    one = F[:, k + 1] - F[:, k] == 2
    c = np.where(one, b[np.minimum(F[:, k] + 1, b.size - 1)], 0)
    return np.where(c == 65, 1, np.where(c == 86, 0, -1)).astype(np.int8)


def _decode(b, typ, F, nf, out):
    """Fields of the simple lines of one sentence type.  Fills ``out`` columns; returns (ok, slow)."""
    m = typ.size
    oks, slows = [], []

    def fld(k):
        return F[:, k] + 1, F[:, k + 1]

    def num(k):
        v, ok, sl = _parse_num(b, *fld(k))
        oks.append(ok)
        slows.append(sl)
        return v

    def integer(k):
        v, ok, sl = _parse_int(b, *fld(k))
        slows.append(sl)
        return v, ok

    def tod(k):
        v, ok, sl = _parse_tod(b, *fld(k))
        slows.append(sl)
        return v, ok

    def coord(k, is_lat):
        a, e = fld(k)
        v, ok, sl = _parse_coord(b, a, e, F[:, k + 1] + 1, F[:, k + 2], is_lat)
        oks.append(ok)
        slows.append(sl)
        return v

    t0 = int(typ[0])
    if t0 == _n.T_GGA:
        out["tod"], ok1 = tod(1)
        oks.append(ok1)
        out["lat"] = coord(2, True)
        out["lon"] = coord(4, False)
        qi, ok4 = integer(6)
        ok4 &= qi <= 9
        oks.append(ok4)
        out["q"] = np.where(ok4, qi, -1)
        nsi, ok5 = integer(7)
        oks.append(ok5)
        out["ns"] = np.where(nsi < 1000, nsi, -1)
        out["hdop"] = num(8)
        out["alt"] = num(9)  # nfield > 9: at least 9 commas were required
    elif t0 == _n.T_RMC:
        out["tod"], ok1 = tod(1)
        out["stat"] = _status(b, F, 2)
        out["lat"] = coord(3, True)
        out["lon"] = coord(5, False)
        out["sog"] = num(7) * KNOT_MS
        out["cog"] = num(8)
        da, db = fld(9)
        six = db - da == 6
        dd, okd = integer_at(b, da, da + 2, six, slows)
        mo, okm = integer_at(b, da + 2, da + 4, six, slows)
        yy, oky = integer_at(b, da + 4, da + 6, six, slows)
        yyyy = yy + np.where(yy < 80, 2000, 1900)
        fine = six & okd & okm & oky
        valid = fine & _valid_dmy(dd, mo, yyyy)
        ok6 = np.where(six, valid, db <= da)
        out["date"] = np.where(valid, _days_from_civil(yyyy, mo, dd), -1)
        mode_ok = (nf >= 12) & (F[:, 13] - F[:, 12] == 2)
        out["mode"] = np.where(mode_ok, b[np.minimum(F[:, 12] + 1, b.size - 1)], 0)
        oks.append(ok1 & (ok6 | (out["tod"] >= 0)))
    elif t0 == _n.T_GLL:
        out["lat"] = coord(1, True)
        out["lon"] = coord(3, False)
        out["tod"], ok1 = tod(5)
        oks.append(ok1)
        out["stat"] = np.where(nf >= 6, _status(b, F, 6), -1)
        mode_ok = (nf >= 7) & (F[:, 8] - F[:, 7] == 2)
        out["mode"] = np.where(mode_ok, b[np.minimum(F[:, 7] + 1, b.size - 1)], 0)
    elif t0 == _n.T_ZDA:
        out["tod"], ok1 = tod(1)
        dd, okd = integer(2)
        mo, okm = integer(3)
        a, e = fld(4)
        slows.append(e - a > 4)  # a year that could overflow int32 days: the kernel decides
        yy, oky = integer(4)
        ok = ok1 & okd & okm & oky
        have = ok & (dd >= 0) & (mo >= 0) & (yy >= 0)
        yy = np.where(have & (yy < 100), yy + np.where(yy < 80, 2000, 1900), yy)
        valid = have & _valid_dmy(dd, mo, yy)
        out["date"] = np.where(valid, _days_from_civil(yy, mo, dd), -1)
        oks.append(ok & (~have | valid))
    elif t0 == _n.T_GSA:
        fm, ok = integer(2)
        oks.append(ok)
        out["q"] = np.where((fm >= 0) & (fm <= 3), fm, -1)
    elif t0 == _n.T_GST:
        out["tod"], ok1 = tod(1)
        oks.append(ok1)
        slat = num(6)
        slon = num(7)
        out["hacc"] = np.sqrt(slat * slat + slon * slon)
    ok = np.ones(m, bool)
    for o in oks:
        ok &= o
    slow = np.zeros(m, bool)
    for s in slows:
        slow |= s
    return ok, slow


def integer_at(b, a, e, sel, slows):
    """:func:`_parse_int` of fixed-width pieces where ``sel`` (elsewhere -1, ok)."""
    v, ok, sl = _parse_int(b, np.where(sel, a, 0), np.where(sel, e, 0))
    slows.append(sl & sel)
    return v, ok


#: sentence types decoded here; GNS (its per-character mode indicator) goes to the kernel
_NEED = {_n.T_GGA: 9, _n.T_RMC: 10, _n.T_GLL: 5, _n.T_ZDA: 4, _n.T_GSA: 2, _n.T_GST: 8}


def scan_sentences(data: bytes, ck_mode: int, counts: np.ndarray) -> dict[str, np.ndarray]:
    """The sentences of line-aligned ``data`` (final chunk), as the kernel ``_scan`` finds them.

    Parameters
    ----------
    data : bytes
        Whole lines (the last may lack its line end).
    ck_mode : int
        0 verify, 1 require, 2 ignore.
    counts : ndarray of int64
        Incremented like the kernel's ``counts``.

    Returns
    -------
    dict of ndarray
        The kernel's sentence columns (``nmea._SENT_FIELDS``), in file order.
    """
    b = np.frombuffer(data, np.uint8)
    n = b.size
    fields = _n._SENT_FIELDS
    if n == 0:
        return {k: np.empty(0, dt) for k, dt in fields}
    ends = np.flatnonzero((b == 10) | (b == 13))
    starts = np.r_[0, ends + 1]
    stops = np.r_[ends, n]
    keep = stops > starts
    starts, stops = starts[keep], stops[keep]
    nl = starts.size
    # a simple line: '$' body '*hh' and its end; body printable ASCII without '$' and '*'
    bad = ((b < 32) | (b > 126) | (b == 36) | (b == 42)).astype(np.int32)
    cbad = np.r_[0, np.cumsum(bad)]
    length = stops - starts
    simple = length >= 9  # '$', 5 address characters, '*hh'
    st = np.minimum(starts, n - 1)
    sp3 = np.clip(stops - 3, 0, n - 1)
    simple &= (b[st] == 36) & (b[sp3] == 42)
    simple &= (_HEX[b[np.clip(stops - 2, 0, n - 1)]] >= 0) & (_HEX[b[np.clip(stops - 1, 0, n - 1)]] >= 0)
    simple &= cbad[np.clip(stops - 3, 0, n)] - cbad[np.minimum(starts + 1, n)] == 0
    outcome = np.full(nl, _SLOW, np.int64)
    si = np.flatnonzero(simple)
    s0, s1 = starts[si], stops[si]
    body_end = s1 - 3
    # checksum: XOR of the body
    cx = np.bitwise_xor.accumulate(b)
    x = cx[body_end - 1] ^ cx[s0]
    ck = _HEX[b[s1 - 2]] * 16 + _HEX[b[s1 - 1]]
    ck_bad = (ck != x) if ck_mode != 2 else np.zeros(si.size, bool)
    # commas: fpos[0] = '$', fpos[k] = k-th comma (k < 40), fpos[nf + 1] = body end
    cpos = np.flatnonzero(b == 44) if si.size else np.empty(0, np.int64)
    line_of = np.searchsorted(s0, cpos, "right") - 1
    inside = (line_of >= 0) & (cpos < body_end[np.maximum(line_of, 0)])
    cpos, line_of = cpos[inside], line_of[inside]
    nf = np.bincount(line_of, minlength=si.size)
    first = np.r_[0, np.cumsum(nf)[:-1]]
    rank = np.arange(cpos.size) - first[line_of] + 1
    F = np.zeros((si.size, 41), np.int64)
    F[:, 0] = s0
    r = rank < 40
    F[line_of[r], rank[r]] = cpos[r]
    ends_k = nf + 1
    e_ok = ends_k < 40
    F[np.flatnonzero(e_ok), ends_k[e_ok]] = body_end[e_ok]
    # past the body end the kernel never looks (every field it reads was required): keep positions sane
    col = np.arange(41)[None, :]
    F = np.where(col > np.minimum(ends_k, 40)[:, None], body_end[:, None], F)
    a0 = s0 + 1
    alen = np.where(nf >= 1, F[:, 1], body_end) - a0
    addr = ((alen == 5) | ((alen == 6) & (b[a0 + 5] == 72))) & (b[a0] != 80)
    c2, c3, c4 = b[a0 + 2].astype(np.int64), b[a0 + 3], b[a0 + 4]
    code = (c2 << 16) | (c3.astype(np.int64) << 8) | c4
    typ = np.zeros(si.size, np.int8)
    for t, tname in ((_n.T_GGA, b"GGA"), (_n.T_RMC, b"RMC"), (_n.T_GLL, b"GLL"), (_n.T_GNS, b"GNS"),
                    (_n.T_ZDA, b"ZDA"), (_n.T_GSA, b"GSA"), (_n.T_GST, b"GST")):
        typ[code == (tname[0] << 16 | tname[1] << 8 | tname[2])] = t
    typ[~addr] = _n.T_OTHER
    res = np.where(ck_bad, _n.B_CHECKSUM, np.where(typ == _n.T_OTHER, _OTHER, _SENT))
    res[(res == _SENT) & (typ == _n.T_GNS)] = _SLOW
    minf = np.zeros(si.size, np.int64)
    for t, need in _NEED.items():
        minf[typ == t] = need
    res[(res == _SENT) & ((nf < minf) | (nf >= 39))] = _n.B_FIELDS
    # decode each type's candidate sentences
    cols = {k: np.empty(si.size, dt) for k, dt in fields}
    defaults = {"typ": 0, "tod": -1, "date": -1, "lat": np.nan, "lon": np.nan, "alt": np.nan, "q": -1,
                "ns": -1, "hdop": np.nan, "sog": np.nan, "cog": np.nan, "stat": -1, "mode": 0, "hacc": np.nan}
    for name, fill in defaults.items():
        cols[name][:] = fill
    cols["typ"][:] = typ
    with np.errstate(over="ignore", invalid="ignore"):
        for t in _NEED:
            sel = np.flatnonzero((res == _SENT) & (typ == t))
            if not sel.size:
                continue
            out: dict = {}
            ok, slow = _decode(b, typ[sel], F[sel], nf[sel], out)
            for k, v in out.items():
                cols[k][sel] = v
            res[sel[~ok]] = _n.B_FIELDS
            res[sel[slow]] = _SLOW
    outcome[si] = res
    for reason in range(_n.B_GARBAGE + 1):
        counts[reason] += int(np.count_nonzero(outcome == reason))
    counts[6] += int(np.count_nonzero(outcome == _OTHER))
    sent_line = si[res == _SENT]
    counts[5] += sent_line.size
    fast = {k: v[res == _SENT] for k, v in cols.items()}
    slow_lines = np.flatnonzero(outcome == _SLOW)
    if not slow_lines.size:
        return fast
    # the other lines, one at a time, by the kernel itself
    cap = sum(data.count(b"$", int(starts[i]), int(stops[i])) for i in slow_lines)
    sl = {k: np.empty(cap + 1, dt) for k, dt in fields}
    line_idx = np.empty(cap + 1, np.int64)
    m = 0
    for i in slow_lines.tolist():
        got, _ = _n._scan(data[starts[i]:stops[i]], True, ck_mode, *(sl[k][m:] for k, _ in fields), counts)
        line_idx[m:m + got] = i
        m += got
    key = np.r_[sent_line, line_idx[:m]]
    order = np.argsort(key, kind="stable")
    return {k: np.concatenate([fast[k], sl[k][:m]])[order] for k, _ in fields}


# ----------------------------------------------------------------------------- merge
def _last(E, mask, values, ne, fill, dtype):
    """Per epoch, ``values`` at the last sentence where ``mask`` (``fill`` where none)."""
    out = np.full(ne, fill, dtype)
    idx = np.flatnonzero(mask)
    out[E[idx]] = values[idx]  # repeated epochs: the last write stays
    return out


def _first(E, mask, values, ne, fill, dtype):
    """Per epoch, ``values`` at the first sentence where ``mask`` (``fill`` where none)."""
    out = np.full(ne, fill, dtype)
    idx = np.flatnonzero(mask)[::-1]
    out[E[idx]] = values[idx]
    return out


def _has(E, mask, ne):
    return np.bincount(E[mask], minlength=ne) > 0


def _set_or_first(E, always, cond, values, ne, fill, dtype):
    """The kernel's ``set`` (always) / ``set if unset`` (cond) pair, where a set value is never unset.

    The last ``always`` sentence wins; without one, the first ``cond`` sentence.
    """
    a = _last(E, always, values, ne, fill, dtype)
    c = _first(E, cond, values, ne, fill, dtype)
    return np.where(_has(E, always, ne), a, c)


def merge_sentences(s: dict) -> dict[str, np.ndarray]:
    """:func:`~driftproc.io.nmea._merge` of sentence columns, vectorised: the epochs, same values and dtypes.

    A sentence with a time of day opens an epoch when its time differs from the previous timed
    sentence's (timed sentences without a time are skipped); GSA joins the current epoch.  Each
    epoch field is then the kernel's rule as a reduction over the epoch's sentences in order
    (``_set_or_first`` for "GGA sets, GNS only fills", "RMC sets, ZDA only fills", ...).
    """
    fields = _n._EPOCH_FIELDS
    typ = s["typ"].astype(np.int64)
    tod = s["tod"]
    nsent = typ.size
    gsa = typ == _n.T_GSA
    timed = ~gsa & (tod >= 0)
    vt = np.flatnonzero(timed)
    if not vt.size:
        return {k: np.empty(0, dt) for k, dt in fields}
    tv = tod[vt]
    new = np.r_[True, tv[1:] != tv[:-1]]
    ep_vt = np.cumsum(new) - 1
    ne = int(ep_vt[-1]) + 1
    ep = np.full(nsent, -1, np.int64)
    ep[vt] = ep_vt
    np.maximum.accumulate(ep, out=ep)
    inc = np.flatnonzero(timed | (gsa & (ep >= 0)))
    E = ep[inc]
    t = typ[inc]
    col = {k: v[inc] for k, v in s.items()}
    is_ = {name: t == code for name, code in (("gga", _n.T_GGA), ("gns", _n.T_GNS), ("rmc", _n.T_RMC),
                                               ("gll", _n.T_GLL), ("zda", _n.T_ZDA), ("gsa", _n.T_GSA),
                                               ("gst", _n.T_GST))}
    out: dict[str, np.ndarray] = {}
    out["tod"] = _first(E, t != _n.T_GSA, col["tod"], ne, -1, np.int64)
    types = np.zeros(ne, np.int32)
    for code in range(8):
        types |= np.where(_has(E, t == code, ne), np.int32(1 << code), np.int32(0))
    out["types"] = types
    out["gsa"] = _last(E, is_["gsa"] & (col["q"] >= 0), col["q"], ne, -1, np.int8)
    # position: the lowest priority number wins, the first of equals
    p = _n._POS_PRI[t].astype(np.int64)
    cand = np.flatnonzero(~is_["gsa"] & ~np.isnan(col["lat"]) & ~np.isnan(col["lon"]))
    order = cand[np.lexsort((cand, p[cand], E[cand]))]
    win = order[np.r_[True, E[order][1:] != E[order][:-1]]] if order.size else order
    out["ppri"] = np.full(ne, 99, np.int8)
    out["ppri"][E[win]] = p[win]
    out["lat"] = np.full(ne, np.nan)
    out["lat"][E[win]] = col["lat"][win]
    out["lon"] = np.full(ne, np.nan)
    out["lon"][E[win]] = col["lon"][win]
    # fix quality: GGA sets (even -1), GNS and RMC's E/M/S mode fill only while unset
    mode = col["mode"]
    ems = is_["rmc"] & ((mode == 69) | (mode == 77) | (mode == 83))
    qv = np.where(ems, np.where(mode == 69, 6, np.where(mode == 77, 7, 8)), col["q"]).astype(np.int64)
    pos = np.arange(inc.size)
    last_gga = _last(E, is_["gga"], pos, ne, -1, np.int64)
    q0 = _last(E, is_["gga"], qv, ne, -1, np.int64)
    fill_q = (is_["gns"] | ems) & (qv >= 0) & (pos > last_gga[E])
    q1 = _first(E, fill_q, qv, ne, -1, np.int64)
    out["q"] = np.where(q0 >= 0, q0, np.where(_has(E, fill_q, ne), q1, q0)).astype(np.int8)
    for k, miss, dt in (("ns", None, np.int16), ("hdop", "nan", np.float32), ("alt", "nan", np.float64)):
        v = col[k]
        ok = (v >= 0) if miss is None else ~np.isnan(v)
        out[k] = _set_or_first(E, is_["gga"] & ok, is_["gns"] & ok, v, ne, -1 if miss is None else np.nan, dt)
    rmc_date = is_["rmc"] & (col["date"] >= 0)
    out["date"] = _set_or_first(E, rmc_date, is_["zda"] & (col["date"] >= 0), col["date"], ne, -1, np.int32)
    out["sog"] = _last(E, is_["rmc"], col["sog"], ne, np.nan, np.float32)
    out["cog"] = _last(E, is_["rmc"], col["cog"], ne, np.nan, np.float32)
    st = np.where(is_["rmc"] & (mode == 78), 0, col["stat"]).astype(np.int8)
    out["stat"] = _set_or_first(E, is_["rmc"] & (st >= 0), is_["gll"] & (st >= 0), st, ne, -1, np.int8)
    out["hacc"] = _last(E, is_["gst"] & ~np.isnan(col["hacc"]), col["hacc"], ne, np.nan, np.float32)
    return {k: out[k].astype(dt, copy=False) for k, dt in fields}
