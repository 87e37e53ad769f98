"""The NMEA kernels run as plain Python and compiled by numba give bit-identical results.

Small files are parsed by the kernels run as plain Python (no numba import: it and its
cache load cost ~1 s per process), large ones compiled.  The property, for every input and
checksum mode: the epoch arrays (values, dtypes, NaN patterns) and the counts are equal
byte for byte.  Inputs: real logs, hand-written edge cases (fields far beyond int64, more
than 40 fields, cut sentences, comments, NUL and non-ASCII bytes) and seeded byte-wise
mutations of them.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from driftproc.io import nmea

REPO = Path(__file__).resolve().parents[2]

EDGE = [
    # fields far beyond int64 / int8 / int16 / int32 (numba wraps them; numpy refuses)
    b"$GPGGA,120000.00,4807.038,N,01131.000,E,99999999999999999999999,08,0.9,545.4,M,46.9,M,,\r\n",
    b"$GPGGA,120001.00,4807.038,N,01131.000,E,1,99999999999999999999999,0.9,545.4,M,46.9,M,,\r\n",
    b"$GPGGA,120002.00,123456789012345678901234.5,N,01131.000,E,1,08,0.9,545.4,M,46.9,M,,\r\n",
    b"$GPZDA,120003.00,01,02,99999999999999999999,00,00\r\n",
    b"$GPZDA,120004.00,01,02,9999999,00,00\r\n",
    b"$GPGGA,120005.00,4807.038,N,01131.000,E,200,400,0.9,545.4,M,46.9,M,,\r\n",
    b"$GPGGA,120006.00,4807.038,N,01131.000,E,1,40000,0.9,545.4,M,46.9,M,,\r\n",
    # 45 fields, lower-case hex, cut sentences, '*' without digits, '$' inside a line
    b"$GPGGA" + b",1" * 45 + b"\r\n",
    b"$GPRMC,120007.00,A,4807.038,N,01131.000,E,022.4,084.4,230394,003.1,W*6a\r\n",
    b"$GPRMC,120008.00,A,4807.038,N,01131.0$GPGGA,120008.00,4807.038,N,01131.000,E,1,08,0.9,545.4,M,46.9,M,,*\r\n",
    b"# gpsd header\n#$GPGGA,1\n\x00\x00\xef\xbb\xbf"
    b"$GNGNS,120009.00,4807.038,N,01131.000,E,ANR,12,0.9,545.4,46.9,,,V*00\n",
    b"$GPGLL,4807.038,N,01131.000,E,120010.00,A,A\r$GPGSA,A,3,04,05,,09,12,,,24,,,,,2.5,1.3,2.1\r\n",
    b"$GPGST,120010.00,1.1,2.2,3.3,45.0,0.7,0.9,1.5\n$GPRMC,120011.00,V,,,,,,,291299,,,N\n",
    b"garbage \xff\xfe line\n$PUBX,00,1,2\n$GPGGAH,120012.00,4807.038,N,01131.000,E,4,08,0.9,545.4,M,46.9,M,,\n",
]


def _seeds() -> list[bytes]:
    out = list(EDGE)
    for f in sorted((REPO / "sample_data").rglob("*.nmea"))[:3]:
        out.append(f.read_bytes()[:4000])
    out.append(b"".join(EDGE))
    return out


def _mutate(data: bytes, rng: np.random.Generator) -> bytes:
    b = bytearray(data)
    for _ in range(int(rng.integers(1, 8))):
        if not b:
            break
        op = int(rng.integers(0, 4))
        i = int(rng.integers(0, len(b)))
        if op == 0:
            b[i] ^= 1 << int(rng.integers(0, 8))
        elif op == 1:
            b[i:i] = bytes(rng.choice(list(b"0123456789,.$*\r\nNSEWA-"), int(rng.integers(1, 30))).tolist())
        elif op == 2:
            del b[i : i + int(rng.integers(1, 40))]
        else:
            j = int(rng.integers(0, len(b)))
            b[i:i] = b[min(i, j) : max(i, j)][:200]
    return bytes(b)


def _same(data: bytes, checksum: str) -> None:
    ep_p, c_p = nmea.parse_nmea_bytes(data, checksum=checksum, engine="python")
    ep_n, c_n = nmea.parse_nmea_bytes(data, checksum=checksum, engine="numba")
    np.testing.assert_array_equal(c_p, c_n)
    assert ep_p.keys() == ep_n.keys()
    for k in ep_p:
        assert ep_p[k].dtype == ep_n[k].dtype, k
        assert ep_p[k].tobytes() == ep_n[k].tobytes(), (k, ep_p[k], ep_n[k])


@pytest.mark.parametrize("checksum", nmea.CHECKSUM_MODES)
def test_engines_agree_on_edge_cases(checksum):
    for data in _seeds():
        _same(data, checksum)


def test_engines_agree_on_mutated_input():
    rng = np.random.default_rng(11)
    seeds = _seeds()
    for n in range(300):
        data = _mutate(seeds[n % len(seeds)], rng)
        _same(data, ("verify", "require", "ignore")[n % 3])


def test_engines_agree_on_real_logs():
    for f in sorted((REPO / "sample_data").rglob("*.nmea")):
        _same(f.read_bytes()[:150_000], "verify")


def test_read_nmea_engines_agree_across_chunks(tmp_path):
    """A file read in many small chunks (boundary merging) by both engines, and in one chunk."""
    src = min((REPO / "sample_data" / "deployments").rglob("*.nmea"))
    p = tmp_path / "d.nmea"
    p.write_bytes(src.read_bytes()[:200_000])
    ref = nmea.read_nmea(p, engine="numba")
    for engine, chunk in (("python", 4096), ("numba", 4096), ("python", 1 << 24)):
        got = nmea.read_nmea(p, engine=engine, chunk_bytes=chunk)
        assert got.df.equals(ref.df)
        assert (got.n_records, got.n_bad, got.bad_reasons, got.info) == (
            ref.n_records, ref.n_bad, ref.bad_reasons, ref.info)


def test_auto_engine_threshold(monkeypatch):
    """Plain Python up to PYTHON_MAX_BYTES per process (not per file), compiled once loaded."""
    monkeypatch.setattr(nmea._K, "_compiled", None)
    monkeypatch.setattr(nmea, "_python_bytes", 0)
    assert nmea._choose_engine("auto", nmea.PYTHON_MAX_BYTES + 1) == "numba"
    assert nmea._choose_engine("auto", nmea.PYTHON_MAX_BYTES - 10) == "python"
    assert nmea._choose_engine("auto", 10) == "python"
    assert nmea._choose_engine("auto", 1) == "numba"  # the process's plain-Python budget is spent
    monkeypatch.setattr(nmea, "_python_bytes", 0)
    monkeypatch.setattr(nmea._K, "_compiled", {})
    assert nmea._choose_engine("auto", 10) == "numba"  # compiled kernels already loaded
    with pytest.raises(ValueError, match="engine must be one of"):
        nmea.parse_nmea_bytes(b"", engine="cython")


def test_plain_python_field_parsers_equal_the_loops():
    """The CPython field parsers (int() of digit runs) equal the kernels' digit loops, bit for bit."""
    rng = np.random.default_rng(5)
    fields = [b"", b"0", b"-0", b"+1", b".", b"-", b"1.", b".5", b"545.4", b"12a", b"1.2.3", b"--1",
              b"123456789012345.123456789012345", b"1234567890123456789.5", b"0.1234567890123456789"]
    for _ in range(3000):
        n_int, n_frac = int(rng.integers(0, 19)), int(rng.integers(0, 19))
        digits = bytes(rng.integers(48, 58, n_int + n_frac, dtype=np.uint8).tolist())
        sign = [b"", b"-", b"+"][int(rng.integers(0, 3))]
        fields.append(sign + digits[:n_int] + (b"." + digits[n_int:] if rng.random() < 0.8 else b""))
    for f in fields:
        buf = b"x" + f + b"y"
        got, ref = nmea._parse_num_py(buf, 1, 1 + len(f)), nmea._parse_num_loop(buf, 1, 1 + len(f))
        assert np.array(got[0]).tobytes() == np.array(ref[0]).tobytes() and got[1] == ref[1], f
        for hemi, is_lat in ((b"N", True), (b"S", True), (b"E", False), (b"W", False), (b"X", True)):
            c = f.lstrip(b"+-")
            buf = b"," + c + b"," + hemi + b","
            a, b, ha = 1, 1 + len(c), 2 + len(c)
            got = nmea._parse_coord_py(buf, a, b, ha, ha + 1, is_lat)
            ref = nmea._parse_coord_loop(buf, a, b, ha, ha + 1, is_lat)
            assert np.array(got[0]).tobytes() == np.array(ref[0]).tobytes() and got[1] == ref[1], (c, hemi)


def test_xor_fold_is_the_byte_xor():
    """The plain-Python body scan's checksum fold equals the byte-wise XOR for all lengths."""
    rng = np.random.default_rng(0)
    for n in range(90):
        body = bytes(rng.integers(32, 127, n, dtype=np.uint8).tolist()).replace(b"$", b"a").replace(b"*", b"b")
        fpos_a, fpos_b = [0] * 40, [0] * 40
        got = nmea._body(body + b"*00", 0, n + 3, fpos_a)
        x = 0
        for c in body:
            x ^= c
        assert got == (n, x, body.count(b","))
        k = [i for i, c in enumerate(body) if c == 44][:39]
        fpos_b[1 : 1 + len(k)] = k
        assert fpos_a == fpos_b
