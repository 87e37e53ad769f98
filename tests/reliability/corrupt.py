"""Seeded corruption of NMEA logs that keeps track of which sentences stay intact.

Definition (used by ``test_corruption.py``)
-------------------------------------------
A log is split into lines at ``\\n`` (a ``\\r`` before it belongs to the
terminator).  A line is a *sentence line* when, stripped of trailing blanks, it
is exactly ``$<talker><type>,<fields>*hh``.  An **intact fix** of a corrupted
file is an original sentence line

* of type GGA (fix quality > 0) or RMC (status ``A``) with a time of day, a
  latitude and a longitude,
* whose checksum ``hh`` is valid (XOR of the bytes between ``$`` and ``*``),
* and whose bytes from ``$`` to the last checksum digit were not touched by
  any corruption (its line terminator and its neighbours may have been).

Corruption can also *forge* sentences: NMEA's XOR checksum misses any even
number of flips of the same bit in one sentence (and a flip of a data bit
together with the matching flip in a checksum digit), so some touched
sentences keep a valid checksum; and a flip of the ``*`` leaves a sentence
without checksum, which the default ``verify`` mode accepts.  Such a
*checksum collision* is
indistinguishable from a real sentence for any reader; it can override the
position of its epoch (GGA wins over RMC) or the date of the epochs after it.
An intact fix within ``SHADOW_BYTES`` (1000 bytes, about 12 lines) of a
collision is therefore counted as *shadowed* and not assessed; the numbers of
collisions and shadowed fixes are reported.

For each assessed intact fix, ``read_nmea`` on the corrupted file must return
an epoch with the epoch time ``read_nmea`` gives it in the clean file, and with
the sentence's own latitude/longitude or the clean output's position for that
epoch (to 1e-9 degree).

Corruption kinds (``rate`` = fraction of lines, or of bytes for bit flips)
-------------------------------------------------------------------------
``bitflip``    flip one random bit in ``rate`` x (file bytes) random bytes;
``truncate``   cut ``rate`` of the lines at a random byte (dropping their end and
               terminator), and cut the file's last ``rate`` fraction of bytes;
``binary``     insert a run of 1-64 random bytes (0-255) into ``rate`` of the
               lines (inside the sentence or before it, at random);
``join``       drop the terminator of ``rate`` of the lines;
``repeat``     repeat ``rate`` of the lines: right after themselves (a stutter) or,
               one time in four, replayed at a random later place;
``bom``        a UTF-8 BOM at the start of the file and before ``rate`` of the lines;
``endings``    replace the terminator of ``rate`` of the lines by ``\\n``, ``\\r``,
               ``\\r\\n`` or ``\\n\\r``;
``all``        every kind above at once.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

import numpy as np

KINDS = ("bitflip", "truncate", "binary", "join", "repeat", "bom", "endings")
BOM = b"\xef\xbb\xbf"
_ANY = re.compile(rb"\$[\x20-\x7e]{1,200}?\*[0-9A-Fa-f]{2}")
# a printable run from a '$' that ends at a line end (or the end of the data): what the reader
# takes for a complete sentence even without checksum (a run cut by '$' or a binary byte is truncated)
_SEG_EOL = re.compile(rb"\$[\x20-\x23\x25-\x7e]*(?=[\r\n]|\Z)")
_CK = re.compile(rb"\*[0-9A-Fa-f]{2}")
#: an intact fix this close (bytes) to a checksum collision is not assessed (see ``corrupt``)
SHADOW_BYTES = 1000
_SENT = re.compile(rb"^\$([A-Z0-9]{2,3}?)(GGA|RMC),([\x20-\x7e]*)\*([0-9A-Fa-f]{2})$")


def checksum_ok(line: bytes) -> bool:
    """True when ``$...*hh`` carries a valid XOR checksum."""
    star = line.rfind(b"*")
    x = 0
    for c in line[1:star]:
        x ^= c
    return format(x, "02X") == line[star + 1 : star + 3].decode("ascii", "replace").upper()


def _deg(v: bytes, h: bytes, width: int) -> float | None:
    try:
        d = int(v[:width])
        m = float(v[width:])
    except ValueError:
        return None
    x = d + m / 60.0
    if h in (b"S", b"W"):
        x = -x
    elif h not in (b"N", b"E"):
        return None
    return x


def _tod_ns(v: bytes) -> int | None:
    if len(v) < 6 or not v[:6].isdigit():
        return None
    try:
        frac = float(b"0" + v[6:]) if len(v) > 6 else 0.0
    except ValueError:
        return None
    hh, mm, ss = int(v[:2]), int(v[2:4]), int(v[4:6])
    if hh > 23 or mm > 59 or ss > 60:
        return None
    return ((hh * 60 + mm) * 60 + ss) * 10**9 + int(round(frac * 1e9))


@dataclass
class Fix:
    """A GGA/RMC fix sentence of the original file."""

    line: int
    text: bytes
    kind: str
    tod_ns: int
    lat: float
    lon: float


def fix_of(text: bytes, line: int) -> Fix | None:
    """The fix a sentence line carries (None: not a fix sentence, or no valid checksum)."""
    m = _SENT.match(text)
    if m is None or not checksum_ok(text):
        return None
    f = m.group(3).split(b",")
    typ = m.group(2).decode()
    if typ == "GGA":  # time,lat,N,lon,E,quality,...
        if len(f) < 6 or not f[5].isdigit() or int(f[5]) == 0:
            return None
        t, la, lah, lo, loh = f[0], f[1], f[2], f[3], f[4]
    else:  # RMC: time,status,lat,N,lon,E,...
        if len(f) < 6 or f[1] != b"A":
            return None
        t, la, lah, lo, loh = f[0], f[2], f[3], f[4], f[5]
    tod = _tod_ns(t)
    lat = _deg(la, lah, 2) if la else None
    lon = _deg(lo, loh, 3) if lo else None
    if tod is None or lat is None or lon is None or abs(lat) > 90 or abs(lon) > 180 or (lat == 0 and lon == 0):
        return None
    return Fix(line, text, typ, tod, lat, lon)


def split_lines(data: bytes) -> list[tuple[bytes, bytes]]:
    """(content, terminator) pairs; the terminator is ``\\n``/``\\r\\n``/``''`` (last line)."""
    out = []
    for ln in data.split(b"\n"):
        out.append((ln, b"\n"))
    last, _ = out[-1]
    out[-1] = (last, b"")
    if out[-1][0] == b"":
        out.pop()
    res = []
    for c, t in out:
        if c.endswith(b"\r"):
            c, t = c[:-1], b"\r" + t
        res.append((c, t))
    return res


@dataclass
class Corrupted:
    data: bytes
    intact: list[Fix]  # intact fixes (by the definition above), not shadowed
    candidates: list[Fix]  # every fix of the original file
    shadowed: list[Fix]  # intact, but within SHADOW_BYTES of a checksum collision
    collisions: int  # corrupted sentences whose checksum is still valid


def corrupt(data: bytes, kinds, rate: float, seed: int) -> Corrupted:
    """Apply ``kinds`` at ``rate`` (see the module docstring); seeded."""
    rng = np.random.default_rng(seed)
    data_in = data
    kinds = KINDS if kinds == "all" or kinds == ("all",) else tuple([kinds] if isinstance(kinds, str) else kinds)
    lines = split_lines(data)
    fixes = {}
    for i, (c, _) in enumerate(lines):
        s = c.rstrip(b" \t")
        f = fix_of(s, i)
        if f is not None:
            fixes[i] = f
    n = len(lines)

    def pick() -> np.ndarray:
        k = int(rng.binomial(n, rate)) if n else 0
        return rng.choice(n, size=min(k, n), replace=False) if k else np.empty(0, int)

    # pieces: [bytes, origin line or -1, is_content, touched]
    head: list[list] = []
    body: list[list[list]] = [[[c, i, True, False], [t, i, False, False]] for i, (c, t) in enumerate(lines)]
    if "endings" in kinds:
        for i in pick():
            body[i][-1][0] = [b"\n", b"\r", b"\r\n", b"\n\r"][rng.integers(4)]
    if "join" in kinds:
        for i in pick():
            body[i][-1][0] = b""
    if "truncate" in kinds:
        for i in pick():
            c = body[i][0][0]
            if len(c) > 1:
                body[i][0][0] = c[: int(rng.integers(1, len(c)))]
                body[i][0][3] = True
                body[i][-1][0] = b""
    if "binary" in kinds:
        for i in pick():
            run = rng.integers(0, 256, int(rng.integers(1, 65)), dtype=np.uint8).tobytes()
            c = body[i][0][0]
            if rng.random() < 0.5 and len(c) > 1:  # inside the sentence
                k = int(rng.integers(1, len(c)))
                body[i][0:1] = [[c[:k], i, True, True], [run, -1, False, False], [c[k:], i, True, True]]
            else:
                body[i].insert(0, [run, -1, False, False])
    if "bom" in kinds:
        head.append([BOM, -1, False, False])
        for i in pick():
            body[i].insert(0, [BOM, -1, False, False])
    if "repeat" in kinds:
        extra: dict[int, list] = {}
        for i in pick():
            copy = [list(p) for p in body[i] if p[1] == i]
            if not copy[-1][0] and not copy[-1][2]:
                copy[-1][0] = b"\n"
            where = i if rng.random() < 0.75 else int(rng.integers(i, n))
            extra.setdefault(where, []).extend(copy)
        for where in sorted(extra, reverse=True):
            body[where].extend(extra[where])
    pieces = head + [p for b in body for p in b]
    # assemble with content spans
    out = bytearray()
    spans = []  # (origin, start, end, piece)
    for p in pieces:
        if p[2]:
            spans.append((p[1], len(out), len(out) + len(p[0]), p))
        out += p[0]
    if "bitflip" in kinds and len(out):
        k = int(rng.binomial(len(out), rate))
        pos = np.sort(rng.choice(len(out), size=min(k, len(out)), replace=False)) if k else np.empty(0, int)
        for q in pos:
            out[q] ^= 1 << int(rng.integers(8))
        for _origin, a, b, p in spans:
            j = np.searchsorted(pos, a)
            if j < len(pos) and pos[j] < b:
                p[3] = True
    if "truncate" in kinds and len(out):
        cut = int(len(out) * (1 - rate))
        del out[cut:]
        for _origin, _a, b, p in spans:
            if b > cut:
                p[3] = True
    # a line is intact when every one of its content pieces is untouched and complete
    state: dict[int, bool] = {}
    start: dict[int, int] = {}
    for origin, a, _b, p in spans:
        if origin < 0:
            continue
        state[origin] = state.get(origin, True) and not p[3]
        start.setdefault(origin, a)
    data = bytes(out)
    # checksum collisions: corrupted sentences that still carry a valid checksum (the XOR
    # checksum misses e.g. two flips of the same bit); no reader can tell them from real ones
    originals = {c.rstrip(b" \t") for c, _ in lines} | set(_ANY.findall(data_in))
    pos = [m.start() for m in _ANY.finditer(data) if m.group() not in originals and checksum_ok(m.group())]
    # ... and corrupted sentences that lost their checksum marker ('*' flipped): "verify" mode
    # accepts a sentence without checksum, so these are just as undetectable
    segs = set(_SEG_EOL.findall(data_in))
    pos += [m.start() for m in _SEG_EOL.finditer(data) if m.group() not in segs and not _CK.search(m.group())]
    coll = np.array(sorted(pos), dtype=np.int64)
    intact, shadowed = [], []
    for i, f in fixes.items():
        if not state.get(i, False):
            continue
        j = np.searchsorted(coll, start[i] - SHADOW_BYTES)
        (shadowed if j < len(coll) and coll[j] <= start[i] + SHADOW_BYTES else intact).append(f)
    return Corrupted(data, intact, list(fixes.values()), shadowed, len(coll))
