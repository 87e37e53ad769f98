"""Vectorised NMEA 0183 sentence rendering (GGA, RMC, GSA, GSV) with checksums.

Every sentence type is rendered for all its rows at once as a ``uint8`` matrix
(one row per sentence).  A field of variable width occupies a fixed number of
columns, and the columns it does not use hold the byte 0, which is removed
when the matrix is flattened.  Since ``x ^ 0 == x``, the NMEA checksum (XOR of
the bytes between ``$`` and ``*``) is one ``np.bitwise_xor.reduce`` over the
columns, padding included.  Nothing loops over sentences in Python.

Formats (u-blox-like, talker ``GP``, CRLF line endings)::

    $GPGGA,hhmmss.00,ddmm.mmmm,S,dddmm.mmmm,E,1,nn,h.hh,a.a,M,g.g,M,,*hh
    $GPRMC,hhmmss.00,A,ddmm.mmmm,S,dddmm.mmmm,E,s.sss,c.cc,ddmmyy,,,A*hh
    $GPGGA,hhmmss.00,,,,,0,00,99.99,,,,,,*hh                 (no fix)
    $GPRMC,hhmmss.00,V,,,,,,,ddmmyy,,,N*hh                     (no fix)

**Quantisation.**  Latitude and longitude are written with exactly four
decimals of arc-minutes, i.e. a step of 0.0001' (the paper's datalogger
precision: ~0.185 m of northing and ~0.157 m of easting at 32 S).  The value
is *rounded* to the nearest step (``np.rint`` of the position in units of
0.0001', ties to even), never truncated; the rounding error is uniform in
+-0.00005' (+-0.093 m north, +-0.079 m east).

Corruptions are applied to the rendered matrix: ``checksum`` (one hex digit of
the checksum changed), ``truncated`` (the sentence is cut between the first
field and the ``*``, the CRLF kept) and ``garbage`` (two or three bytes in
0x80-0xFF inserted at one of two fixed places after the checksum was
computed).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

__all__ = [
    "nmea_checksum",
    "quantise_minutes",
    "format_ddmm",
    "render_epochs",
    "CORRUPTION_KINDS",
    "KNOT_M_S",
]

#: 1 knot in m/s.
KNOT_M_S = 1852.0 / 3600.0
#: Codes of the corruption kinds, in the order used by the ``kind`` arrays.
CORRUPTION_KINDS = ("checksum", "truncated", "garbage")
_HEX = np.frombuffer(b"0123456789ABCDEF", dtype=np.uint8)
_SLOT = 3  # columns reserved for inserted garbage bytes


def nmea_checksum(sentence: bytes | str) -> int:
    """XOR of the bytes between ``$`` (or the start) and ``*`` (or the end).

    Examples
    --------
    >>> hex(nmea_checksum("$GPGGA,123519,4807.038,N,01131.000,E,1,08,0.9,545.4,M,46.9,M,,*47"))
    '0x47'
    """
    if isinstance(sentence, str):
        sentence = sentence.encode("ascii")
    body = sentence.split(b"*", 1)[0]
    if body.startswith(b"$"):
        body = body[1:]
    return int(np.bitwise_xor.reduce(np.frombuffer(body, dtype=np.uint8))) if body else 0


# ---------------------------------------------------------------------------
# column blocks
def _const(s: bytes, n: int) -> NDArray:
    return np.broadcast_to(np.frombuffer(s, dtype=np.uint8), (n, len(s)))


def _digits(v: NDArray, width: int) -> NDArray:
    v = np.asarray(v, dtype=np.int64)
    pw = 10 ** np.arange(width - 1, -1, -1, dtype=np.int64)
    return ((v[:, None] // pw) % 10 + 48).astype(np.uint8)


def _varint(v: NDArray, max_width: int) -> NDArray:
    d = _digits(v, max_width)
    lead = np.cumsum(d != 48, axis=1) == 0
    lead[:, -1] = False
    d[lead] = 0
    return d


def _number(x: NDArray, frac: int, max_int: int, signed: bool = False) -> NDArray:
    x = np.asarray(x, dtype=float)
    scale = 10**frac
    v = np.rint(np.abs(x) * scale).astype(np.int64)
    v = np.minimum(v, 10 ** (max_int + frac) - 1)
    blocks = [_varint(v // scale, max_int)]
    if frac:
        blocks += [_const(b".", x.size), _digits(v % scale, frac)]
    if signed:
        sign = np.where((x < 0) & (v > 0), 45, 0).astype(np.uint8)[:, None]
        blocks.insert(0, sign)
    return np.concatenate(blocks, axis=1)


def quantise_minutes(deg: NDArray) -> NDArray:
    """|deg| in units of 0.0001 arc-minute, rounded to nearest (int64)."""
    return np.rint(np.abs(np.asarray(deg, dtype=float)) * 600_000.0).astype(np.int64)


def format_ddmm(deg: NDArray, deg_width: int) -> NDArray:
    """``d..dmm.mmmm`` columns (rounded to 0.0001'), shape (n, deg_width + 7)."""
    q = quantise_minutes(deg)
    d, rem = q // 600_000, q % 600_000
    return np.concatenate(
        [_digits(d, deg_width), _digits(rem // 10_000, 2), _const(b".", q.size), _digits(rem % 10_000, 4)],
        axis=1,
    )


def _hms(t_s: NDArray) -> NDArray:
    sod = np.asarray(t_s, dtype=np.int64) % 86400
    n = sod.size
    return np.concatenate(
        [_digits(sod // 3600, 2), _digits(sod // 60 % 60, 2), _digits(sod % 60, 2), _const(b".00", n)], axis=1
    )


def _ddmmyy(t_s: NDArray) -> NDArray:
    days = (np.asarray(t_s, dtype=np.int64) // 86400).astype("datetime64[D]")
    months = days.astype("datetime64[M]")
    year = months.astype("datetime64[Y]").astype(np.int64) + 1970
    month = months.astype(np.int64) % 12 + 1
    day = (days - months.astype("datetime64[D]")).astype(np.int64) + 1
    return np.concatenate([_digits(day, 2), _digits(month, 2), _digits(year % 100, 2)], axis=1)


def _hemi(x: NDArray, neg: bytes, pos: bytes) -> NDArray:
    return np.where(np.asarray(x) < 0, neg[0], pos[0]).astype(np.uint8)[:, None]


class _Sentence:
    """A sentence matrix with the column indices of its garbage slots and ``*``."""

    def __init__(self, blocks: Sequence[NDArray | str]):
        # "SLOT" entries reserve garbage columns; "*" marks the end of the checksummed body
        n = next(b.shape[0] for b in blocks if not isinstance(b, str))
        cols, self.slots, pos = [], [], 0
        for b in blocks:
            if isinstance(b, str):
                b = np.zeros((n, _SLOT), np.uint8)
                self.slots.append(pos)
            cols.append(b)
            pos += b.shape[1]
        body = np.concatenate(cols, axis=1)
        cs = np.bitwise_xor.reduce(body[:, 1:], axis=1)
        self.star = body.shape[1]
        self.m = np.concatenate(
            [body, _const(b"*", n), _HEX[cs >> 4][:, None], _HEX[cs & 15][:, None], _const(b"\r\n", n)], axis=1
        )

    def corrupt(self, rows: NDArray, kind: NDArray, u: NDArray, garbage: NDArray) -> None:
        """Apply corruptions in place; ``u`` uniform [0,1) per row, ``garbage`` (rows, 3) bytes."""
        m = self.m
        r = rows[kind == 0]
        if r.size:  # change the first checksum digit to another hex digit
            c = m[r, self.star + 1]
            val = np.searchsorted(_HEX, c)
            m[r, self.star + 1] = _HEX[(val + 1 + (u[kind == 0] * 15).astype(int)) % 16]
        sel = kind == 1
        if sel.any():  # cut between column 8 and the '*'
            r = rows[sel]
            cut = 8 + (u[sel] * (self.star - 8)).astype(int)
            cols = np.arange(m.shape[1])
            mask = (cols[None, :] >= cut[:, None]) & (cols[None, :] < m.shape[1] - 2)
            sub = m[r]
            sub[mask] = 0
            m[r] = sub
        sel = kind == 2
        if sel.any():
            r = rows[sel]
            slot = np.asarray(self.slots)[(u[sel] * len(self.slots)).astype(int)]
            for j in range(_SLOT):
                m[r, slot + j] = garbage[sel, j]


def render_epochs(ep: dict[str, NDArray], corrupt: dict[str, NDArray] | None = None,
                  sky: dict[str, NDArray] | None = None, geoid_sep_m: float = -30.6) -> tuple[bytes, dict]:
    """Render logged epochs to NMEA bytes.

    Parameters
    ----------
    ep : dict of ndarray, each shape (n,)
        ``t_s`` (int, s since 1970-01-01 UTC), ``fix`` (bool; False = no fix
        at power-up), ``lat``, ``lon`` (deg), ``n_sats``, ``hdop``, ``alt_m``,
        ``sog_knots``, ``cog_deg``, ``gsa`` (bool: append GSA/GSV after RMC).
        Epochs must be in time order; one GGA then one RMC are written each.
    corrupt : dict of ndarray, optional
        ``epoch`` (index into ep), ``sentence`` (0 GGA, 1 RMC), ``kind``
        (index into :data:`CORRUPTION_KINDS`), ``u`` (uniform [0, 1)),
        ``garbage`` (k, 3) uint8 (0 = unused).
    sky : dict of ndarray, optional
        Satellite sky for GSA/GSV: ``prn`` (S,), ``el0``, ``az0`` (deg), ``el_rate``,
        ``az_rate`` (deg/s), ``t0_s``.
    geoid_sep_m : float
        Geoid separation written in GGA (m; about -30 m at Perth, approximate).

    Returns
    -------
    data : bytes
    info : dict
        ``n_lines`` and ``corrupt_line`` (1-based line number of each corruption,
        in the order of ``corrupt``).
    """
    fix = np.asarray(ep["fix"], bool)
    t = np.asarray(ep["t_s"], np.int64)
    hms, date = _hms(t), _ddmmyy(t)
    f_idx, z_idx = np.flatnonzero(fix), np.flatnonzero(~fix)
    sents: list[tuple[NDArray, NDArray, int]] = []  # (matrix, epoch index, order key)
    objs: dict[tuple[int, int], tuple[_Sentence, NDArray]] = {}
    if f_idx.size:
        nf = f_idx.size
        lat, lon = ep["lat"][f_idx], ep["lon"][f_idx]
        gga = _Sentence([
            _const(b"$GPGGA,", nf), hms[f_idx], _const(b",", nf), "SLOT", format_ddmm(lat, 2),
            _const(b",", nf), _hemi(lat, b"S", b"N"), _const(b",", nf), format_ddmm(lon, 3), _const(b",", nf),
            _hemi(lon, b"W", b"E"), _const(b",1,", nf), _digits(ep["n_sats"][f_idx], 2), _const(b",", nf),
            _number(ep["hdop"][f_idx], 2, 2), _const(b",", nf), _number(ep["alt_m"][f_idx], 1, 4, True),
            _const(b",M,", nf), _number(np.full(nf, geoid_sep_m), 1, 3, True), _const(b",M,,", nf), "SLOT",
        ])
        rmc = _Sentence([
            _const(b"$GPRMC,", nf), hms[f_idx], _const(b",A,", nf), "SLOT", format_ddmm(lat, 2), _const(b",", nf),
            _hemi(lat, b"S", b"N"), _const(b",", nf), format_ddmm(lon, 3), _const(b",", nf),
            _hemi(lon, b"W", b"E"), _const(b",", nf), _number(ep["sog_knots"][f_idx], 3, 3), _const(b",", nf),
            _number(np.rint(np.mod(ep["cog_deg"][f_idx], 360.0) * 100.0) % 36000 / 100.0, 2, 3), _const(b",", nf),
            date[f_idx], _const(b",,,A", nf), "SLOT",
        ])
        objs[(1, 0)], objs[(1, 1)] = (gga, f_idx), (rmc, f_idx)
    if z_idx.size:
        nz = z_idx.size
        gga0 = _Sentence([_const(b"$GPGGA,", nz), hms[z_idx], _const(b",,,,,0,00,99.99,,,,,,", nz)])
        rmc0 = _Sentence([_const(b"$GPRMC,", nz), hms[z_idx], _const(b",V,,,,,,,", nz), date[z_idx],
                          _const(b",,,N", nz)])
        objs[(0, 0)], objs[(0, 1)] = (gga0, z_idx), (rmc0, z_idx)
    # corruptions (only on fix sentences)
    corrupt = corrupt if corrupt is not None else {"epoch": np.zeros(0, np.int64)}
    c_epoch = np.asarray(corrupt["epoch"], np.int64)
    if c_epoch.size:
        if not fix[c_epoch].all():
            raise ValueError("corruptions must target epochs with a fix")
        pos_in_fix = np.searchsorted(f_idx, c_epoch)
        for s in (0, 1):
            sel = np.asarray(corrupt["sentence"]) == s
            if sel.any():
                objs[(1, s)][0].corrupt(pos_in_fix[sel], np.asarray(corrupt["kind"])[sel],
                                        np.asarray(corrupt["u"])[sel], np.asarray(corrupt["garbage"])[sel])
    for (_, s), (obj, idx) in objs.items():
        sents.append((obj.m, idx, s))
    # GSA / GSV groups
    if sky is not None and "gsa" in ep:
        g_idx = np.flatnonzero(np.asarray(ep["gsa"], bool) & fix)
        if g_idx.size:
            sents.extend(_gsa_gsv(t[g_idx], g_idx, ep["n_sats"][g_idx], ep["hdop"][g_idx], sky))
    width = max(m.shape[1] for m, _, _ in sents)
    mats, keys = [], []
    for m, idx, s in sents:
        pad = np.zeros((m.shape[0], width), np.uint8)
        pad[:, : m.shape[1]] = m
        mats.append(pad)
        keys.append(idx.astype(np.int64) * 8 + s)
    allm = np.concatenate(mats, axis=0)
    key = np.concatenate(keys)
    order = np.argsort(key, kind="stable")
    flat = allm[order].ravel()
    data = flat[flat != 0].tobytes()
    info: dict = {"n_lines": int(key.size)}
    if c_epoch.size:
        line_of_key = np.empty(key.size, np.int64)
        line_of_key[order] = np.arange(1, key.size + 1)
        ck = c_epoch * 8 + np.asarray(corrupt["sentence"], np.int64)
        sorted_keys = key[order]
        info["corrupt_line"] = (np.searchsorted(sorted_keys, ck) + 1).astype(np.int64)
    else:
        info["corrupt_line"] = np.zeros(0, np.int64)
    return data, info


def _gsa_gsv(t: NDArray, epoch_idx: NDArray, n_sats: NDArray, hdop: NDArray, sky: dict) -> list:
    """GSA and GSV rows for each group (all vectorised over groups)."""
    g = t.size
    dt = (t - sky["t0_s"]).astype(float)[:, None]
    el = np.clip(sky["el0"][None, :] + sky["el_rate"][None, :] * dt, -10, 89)
    az = (sky["az0"][None, :] + sky["az_rate"][None, :] * dt) % 360.0
    order = np.argsort(-el, axis=1, kind="stable")
    prn = sky["prn"][order]
    el = np.take_along_axis(el, order, 1)
    az = np.take_along_axis(az, order, 1)
    n_view = np.minimum(np.minimum(n_sats + 3, prn.shape[1]), (el > 0).sum(1)).astype(int)
    n_view = np.maximum(n_view, n_sats)
    snr = np.clip(np.rint(22 + 0.3 * el), 10, 50).astype(int)
    out = []
    # GSA: mode A, 3-D fix, 12 PRN fields, PDOP, HDOP, VDOP
    blocks = [_const(b"$GPGSA,A,3,", g)]
    for j in range(12):
        used = j < n_sats
        d = _digits(prn[:, j] if j < prn.shape[1] else np.zeros(g, int), 2)
        d[~used] = 0
        blocks += [d, _const(b",", g)]
    vdop = 1.6 * hdop
    pdop = np.sqrt(hdop**2 + vdop**2)
    blocks += [_number(pdop, 2, 2), _const(b",", g), _number(hdop, 2, 2), _const(b",", g), _number(vdop, 2, 2)]
    out.append((_Sentence(blocks).m, epoch_idx, 2))
    n_msg = (n_view + 3) // 4
    for k in range(3):
        sel = n_msg > k
        if not sel.any():
            continue
        ns = int(sel.sum())
        b = [_const(b"$GPGSV,", ns), _digits(n_msg[sel], 1), _const(b",", ns), _digits(np.full(ns, k + 1), 1),
             _const(b",", ns), _digits(n_view[sel], 2)]
        for j in range(4):
            s = 4 * k + j
            present = s < n_view[sel]
            sc = min(s, prn.shape[1] - 1)
            blk = np.concatenate([
                _const(b",", ns), _digits(prn[sel, sc], 2),
                _const(b",", ns), _digits(np.rint(np.maximum(el[sel, sc], 0)).astype(np.int64), 2),
                _const(b",", ns), _digits(np.rint(az[sel, sc]).astype(np.int64) % 360, 3),
                _const(b",", ns), _digits(snr[sel, sc], 2),
            ], axis=1)
            blk[~present] = 0
            b.append(blk)
        out.append((_Sentence(b).m, epoch_idx[sel], 3 + k))
    return out
