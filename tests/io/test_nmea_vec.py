"""The vectorised route of the plain-Python NMEA engine finds exactly what the byte-by-byte kernel finds.

:func:`driftproc.io._nmea_vec.scan_sentences` decodes well-formed lines with numpy and hands
every other line to :func:`driftproc.io.nmea._scan`.  The property, for every input and
checksum mode: the sentence columns (values, dtypes, NaN patterns, order) and the counts are
equal byte for byte to the kernel's own scan of the whole buffer.  Inputs: the sample logs,
the gpsd / pynmeagps / pynmea2 logs of ../shared/external, hand-written lines at every
boundary of the field parsers, and seeded byte-wise mutations.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from driftproc.io import nmea
from driftproc.io._nmea_vec import merge_sentences, scan_sentences

from .test_nmea_engines import EDGE, _mutate

REPO = Path(__file__).resolve().parents[2]
EXTERNAL = REPO.parent / "shared" / "external"


def _kernel(data: bytes, ck: int):
    c = np.zeros(nmea.N_COUNTS, np.int64)
    cap = data.count(b"$") + 1
    s = {k: np.empty(cap, dt) for k, dt in nmea._SENT_FIELDS}
    ns, _ = nmea._scan(data, True, ck, *(s[k] for k, _ in nmea._SENT_FIELDS), c)
    return {k: v[:ns] for k, v in s.items()}, c


def _same(data: bytes, ck: int) -> None:
    try:
        ref, c_ref = _kernel(data, ck)
    except (OverflowError, ValueError):  # the engine hands such a chunk to numba; so does the route
        with pytest.raises((OverflowError, ValueError)):
            scan_sentences(data, ck, np.zeros(nmea.N_COUNTS, np.int64))
        return
    c = np.zeros(nmea.N_COUNTS, np.int64)
    got = scan_sentences(data, ck, c)
    np.testing.assert_array_equal(c, c_ref)
    for k, v in ref.items():
        assert got[k].dtype == v.dtype, k
        assert got[k].tobytes() == v.tobytes(), (k, got[k], v)


def _ck(body: bytes) -> bytes:
    x = 0
    for c in body:
        x ^= c
    return b"$" + body + b"*%02X" % x


# lines at the boundaries of the vectorised parsers, each with a valid checksum
BOUNDARY = [
    b"GPGGA,120000.00,4807.038,N,01131.000,E,1,08,0.9,545.4,M,46.9,M,,",
    b"GPGGA,120000,4807,N,01131,E,1,08,.9,-5.,M,46.9,M,,",
    b"GPGGA,120000.123456789123,4807.0380000000001,N,01131.000,W,1,8,+0.9,-545.4,M,,M,,",
    b"GPGGA,235960.5,9000.000,N,18000.000,E,9,999,0.9,1234567890123456,M,,M,,",
    b"GPGGA,235960.5,9000.001,N,18000.000,E,9,999,0.9,1234567890123456.5,M,,M,,",
    b"GPGGA,240000,4807.038,N,01131.000,E,1,08,0.9,1.2.3,M,,M,,",
    b"GPGGA,120000,4807.038,X,01131.000,E,10,08,0.9,,M,,M,,",
    b"GPGGA,120000,4860.038,N,01131.000,E,1,08,0.9,,M,,M,,",
    b"GPGGA,120000,,N,01131.000,E,1,08,0.9,,M,,M,,",
    b"GPGGA,120000,,,,,0,00,99.99,,,,,,",
    b"GPGGA,12000,4807.038,N,01131.000,E,1,08,0.9",
    b"GPGGA,120000,4807.038,N,01131.000,E,1,08,0.9,1",
    b"GPGGA,1200a0,4807.038,N,01131.000,E,1,08,0.9,1,M",
    b"GPGGA,120000.,4807.,N,01131.000,E,1,08,-,1,M",
    b"GPGGA,120000.x,4807.038,NN,01131.000,E,1,08,1,1,M",
    b"GPGGA,120000,123456789012345678901234.5,N,01131.000,E,1,08,1,1,M",
    b"GPGGA,120000,4807.038,N,01131.000,E,1,1234567890123456789012,1,1,M",
    b"GNGGAH,120000,4807.038,N,01131.000,E,4,08,1,1,M",
    b"GNGGAX,120000,4807.038,N,01131.000,E,4,08,1,1,M",
    b"GPRMC,120007.00,A,4807.038,N,01131.000,E,022.4,084.4,230394,003.1,W",
    b"GPRMC,120007.00,A,4807.038,N,01131.000,E,022.4,084.4,230394,003.1,W,D",
    b"GPRMC,120007.00,V,4807.038,S,01131.000,W,,,290200,,,N",
    b"GPRMC,120007.00,V,4807.038,S,01131.000,W,,,290201,,,E",
    b"GPRMC,,A,4807.038,S,01131.000,W,,,310479,,,M",
    b"GPRMC,,A,4807.038,S,01131.000,W,,,3104790,,,M",
    b"GPRMC,120000,AV,4807.038,S,01131.000,W,1,2,31047,,,SS",
    b"GPRMC,120000,A,4807.038,S,01131.000,W,1,2,",
    b"GPGLL,4807.038,N,01131.000,E,120010.00,A,A",
    b"GPGLL,4807.038,N,01131.000,E,120010.00,V",
    b"GPGLL,4807.038,N,01131.000,E,120010.00",
    b"GPGLL,4807.038,N,01131.000,E",
    b"GPZDA,120003.00,01,02,2024,00,00",
    b"GPZDA,120003.00,29,02,23,00,00",
    b"GPZDA,120003.00,31,04,2024,00,00",
    b"GPZDA,120003.00,,,,00,00",
    b"GPZDA,120003.00,01,02,9999999,00,00",
    b"GPZDA,120003.00,01,02,99999",
    b"GPGSA,A,3,04,05,,09,12,,,24,,,,,2.5,1.3,2.1",
    b"GPGSA,A,7,04",
    b"GPGSA,A,x,04",
    b"GPGSA,A",
    b"GPGST,120010.00,1.1,2.2,3.3,45.0,0.7,0.9,1.5",
    b"GPGST,120010.00,1.1,2.2,3.3,45.0,1e3,0.9,1.5",
    b"GPGST,120010.00,1.1,2.2,3.3,45.0,,,",
    b"GNGNS,120009.00,4807.038,N,01131.000,E,ANR,12,0.9,545.4,46.9,,,V",
    b"GPGSV,3,1,11,03,03,111,00,04,15,270,00,06,01,010,00,13,06,292,00",
    b"PUBX,00,1,2",
    b"GPGG,1,2",
    b"GPGGA" + b",1" * 38,
    b"GPGGA" + b",1" * 39,
    b"GPRMC" + b",1" * 45,
]


def _boundary_buffer() -> bytes:
    lines = [_ck(x) for x in BOUNDARY]
    lines += [_ck(x)[:-2] + b"00" for x in BOUNDARY[:6]]  # bad checksums
    lines += [_ck(x).lower() for x in BOUNDARY[:3]]
    return b"\r\n".join(lines) + b"\n"


@pytest.mark.parametrize("ck", [0, 1, 2])
def test_boundary_lines(ck):
    data = _boundary_buffer()
    _same(data, ck)
    for line in data.splitlines(keepends=True):  # one line at a time too (and its overflow fallback)
        _same(line, ck)


@pytest.mark.parametrize("ck", [0, 1, 2])
def test_edge_cases(ck):
    _same(b"".join(EDGE), ck)
    _same(b"", ck)
    _same(b"\n\r\n", ck)
    _same(_ck(BOUNDARY[0]), ck)  # no final line end


def _logs() -> list[Path]:
    out = sorted((REPO / "sample_data").rglob("*.nmea"))
    for sub in ("gpsd", "pynmeagps", "pynmea2", "microSWIFT"):
        d = EXTERNAL / sub
        if d.is_dir():
            out += sorted(p for p in d.rglob("*") if p.is_file() and p.suffix.lower() in (".log", ".nmea", ".txt"))
    return out


def test_real_logs():
    logs = _logs()
    assert len(logs) >= 10
    for i, f in enumerate(logs):  # the first 40 kB of each (the kernel reference is slow), a mode each
        _same(f.read_bytes()[:40_000], i % 3)


def test_fuzzed():
    rng = np.random.default_rng(11)
    seeds = [_boundary_buffer(), b"".join(EDGE)] + [f.read_bytes()[:3000] for f in _logs()[:4]]
    for k in range(150):
        data = _mutate(seeds[k % len(seeds)], rng)
        _same(data, int(rng.integers(0, 3)))


# ----------------------------------------------------------------------------- merge
def _same_merge(data: bytes, ck: int) -> None:
    try:
        s, _ = _kernel(data, ck)
    except (OverflowError, ValueError):
        return
    ref = nmea._merge_sentences(nmea._merge, s, as_lists=True)
    got = merge_sentences(s)
    assert got.keys() == ref.keys()
    for k, v in ref.items():
        assert got[k].dtype == v.dtype, k
        assert got[k].tobytes() == v.tobytes(), (k, got[k], v)


def _interleaved() -> bytes:
    """Sentences of one epoch in every order the merge rules depend on (GGA/GNS/RMC/GLL/ZDA/GSA/GST)."""
    rng = np.random.default_rng(5)
    pool = [
        b"GPGGA,{t},4807.038,N,01131.000,E,1,08,0.9,545.4,M,46.9,M,,",
        b"GPGGA,{t},4807.138,N,01131.100,E,,,,,M,46.9,M,,",
        b"GPGGA,{t},,,,,0,00,99.99,,,,,,",
        b"GNGNS,{t},4807.039,N,01131.001,E,AN,12,0.8,545.0,46.9,,,V",
        b"GNGNS,{t},4807.039,N,01131.001,E,NN,,,,46.9,,,V",
        b"GPRMC,{t},A,4807.040,N,01131.002,E,022.4,084.4,230394,003.1,W,E",
        b"GPRMC,{t},V,,,,,,,230394,,,N",
        b"GPRMC,{t},A,4807.040,N,01131.002,E,,,,,,S",
        b"GPGLL,4807.041,N,01131.003,E,{t},A,A",
        b"GPGLL,4807.141,N,01131.103,E,{t},V",
        b"GPZDA,{t},24,03,1994,00,00",
        b"GPGSA,A,3,04,05,,09,12,,,24,,,,,2.5,1.3,2.1",
        b"GPGSA,A,2,04",
        b"GPGST,{t},1.1,2.2,3.3,45.0,0.7,0.9,1.5",
        b"GPGGA,,4807.038,N,01131.000,E,1,08,0.9,545.4,M,46.9,M,,",
    ]
    lines = [_ck(pool[11])]  # a GSA before any epoch
    for e in range(400):
        t = b"1200%02d.00" % (e % 60) if e % 7 else b"1200%02d.00" % ((e - 1) % 60)
        for k in rng.choice(len(pool), int(rng.integers(1, 7))):
            lines.append(_ck(pool[k].replace(b"{t}", t)))
    return b"\r\n".join(lines) + b"\r\n"


def test_merge_matches_kernel():
    _same_merge(_interleaved(), 0)
    _same_merge(b"", 0)
    _same_merge(_ck(b"GPGSA,A,3,04"), 0)
    _same_merge(_boundary_buffer(), 2)
    _same_merge(b"".join(EDGE), 2)
    for i, f in enumerate(_logs()):
        _same_merge(f.read_bytes()[:40_000], i % 3)
    rng = np.random.default_rng(12)
    for _ in range(100):
        _same_merge(_mutate(_interleaved()[:6000], rng), int(rng.integers(0, 3)))
