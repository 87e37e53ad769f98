"""The fuzz harness shared by ``test_fuzz_readers.py`` (short, CI) and ``benchmarks/fuzz_long.py``.

Every reader takes a path, so an input is written to a file and read back.
The property, for every input: the reader returns a :class:`ReadResult` whose
table has the raw columns and whose bad-record counts are consistent, or it
raises exactly one :class:`~driftproc.errors.DriftprocError`.  Anything else
(IndexError, ValueError, a numba crash, a hang) is a bug.

Inputs are seeded from small real files (``sample_data/``, and
``../shared/external/`` when present) and mutated byte-wise: bit flips, random
runs inserted, ranges deleted or duplicated, truncation; plus pure random
bytes.
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

import numpy as np

from driftproc.errors import DriftprocError
from driftproc.io.base import RAW_COLUMNS, ReadResult

REPO = Path(__file__).resolve().parents[2]
SEED_BYTES = 3000  # bytes of each seed file kept


def external() -> Path:
    env = os.environ.get("DRIFTPROC_EXTERNAL")
    return Path(env) if env else REPO.parent / "shared" / "external"


def _head(p: Path, n: int = SEED_BYTES) -> bytes:
    with open(p, "rb") as f:
        return f.read(n)


_BUILTIN = {
    "nmea": [b"$GPGGA,123519,4807.038,N,01131.000,E,1,08,0.9,545.4,M,46.9,M,,*47\r\n"
             b"$GPRMC,123519,A,4807.038,N,01131.000,E,022.4,084.4,230394,003.1,W*6A\r\n"],
    "csv": [b"time,lat,lon,hdop,sats\n2024-03-01T00:00:00Z,-31.95,115.75,0.9,8\n"
            b"2024-03-01T00:00:01Z,-31.95001,115.75002,0.9,8\n"],
    "gpx": [b'<?xml version="1.0"?><gpx version="1.1" creator="t" xmlns="http://www.topografix.com/GPX/1/1">'
            b'<trk><trkseg><trkpt lat="-31.95" lon="115.75"><time>2024-03-01T00:00:00Z</time></trkpt>'
            b'<trkpt lat="-31.95001" lon="115.75002"><time>2024-03-01T00:00:01Z</time></trkpt>'
            b"</trkseg></trk></gpx>"],
    "ubx": [],
}


def seeds(kind: str) -> list[bytes]:
    """Seed inputs for one reader: built-in snippets, sample data, external logs."""
    out = list(_BUILTIN.get(kind, []))
    sd = REPO / "sample_data"
    ext = external()
    if kind in ("nmea", "detect"):
        out += [_head(p) for p in sorted((sd / "deployments").glob("*/*.nmea"))[:2]]
        for name in ("gpsd/ac12_binary.log", "gpsd/bu353s4.log", "pynmeagps/pygpsdata-nmeabadck.log",
                     "pynmea2/data.log"):
            if (ext / name).is_file():
                out.append(_head(ext / name))
    if kind in ("csv", "detect"):
        for name in ("adsb-research-grid/east_gnss.csv",):
            if (ext / name).is_file():
                out.append(_head(ext / name))
    if kind in ("gpx", "detect"):
        for name in ("gpxpy/track_with_speed.gpx", "gpxpy/unicode_with_bom.gpx", "gpxpy/track-with-empty-segment.gpx",
                     "gpxpy/gpx1.0_with_all_fields.gpx"):
            if (ext / name).is_file():
                out.append(_head(ext / name, 6000))
    if kind in ("ubx", "detect"):
        for name in ("pyubx2/pygpsdata-NAV.log", "pyubx2/pygpsdata-HNR.log", "pyubx2/pygpsdata-MIXED3.log",
                     "pyubx2/pygpsdata-NAVHPPOS.log"):
            if (ext / name).is_file():
                out.append(_head(ext / name))
    if kind == "detect":
        out += _BUILTIN["nmea"] + _BUILTIN["csv"] + _BUILTIN["gpx"]
    if not out:  # ubx without external data: three NAV-PVT messages
        out.append(_nav_pvt() * 3)
    return out


def _nav_pvt() -> bytes:
    """One UBX NAV-PVT message (0x01 0x07, 92-byte payload) packed by hand.

    Built with struct rather than pyubx2.UBXMessage: pyubx2 1.4 scales lat/lon itself
    (degrees in, 1e-7 deg on the wire) where earlier versions took raw integers, so a seed
    built through it depends on the installed version.
    """
    import struct

    payload = struct.pack(
        "<IHBBBBBBIiBBBBiiiiIIiiiiiIIH6xihH",
        1000, 2024, 3, 1, 0, 0, 1, 0x07, 50, 0,  # iTOW ms, date, time, valid, tAcc ns, nano
        3, 0x01, 0, 9,  # fixType 3D, gnssFixOK, flags2, numSV
        1157500000, -319500000, 10000, 10000, 1500, 2500,  # lon, lat (1e-7 deg), height, hMSL, hAcc, vAcc (mm)
        100, -50, 0, 112, 0, 300, 100000,  # velN, velE, velD, gSpeed (mm/s), headMot, sAcc, headAcc
        150, 0, 0, 0,  # pDOP, (reserved), headVeh, magDec, magAcc
    )
    body = bytes([0x01, 0x07]) + struct.pack("<H", len(payload)) + payload
    ck_a = ck_b = 0
    for byte in body:  # the 8-bit Fletcher checksum of the UBX protocol
        ck_a = (ck_a + byte) & 0xFF
        ck_b = (ck_b + ck_a) & 0xFF
    return b"\xb5\x62" + body + bytes([ck_a, ck_b])


def mutate(seed: bytes, ops: list[tuple[int, int, int, bytes]]) -> bytes:
    """Apply byte-level mutations. Each op is (kind 0-5, position, length, random bytes)."""
    b = bytearray(seed)
    for kind, pos, length, rnd in ops:
        n = len(b)
        p = pos % (n + 1) if n else 0
        if kind == 0 and n:  # bit flips
            for k, r in enumerate(rnd[: max(1, length % 8)]):
                b[(p + k * 7) % n] ^= 1 << (r % 8)
        elif kind == 1:  # insert a random run
            b[p:p] = rnd[: length % 65]
        elif kind == 2 and n:  # delete a range
            del b[p : p + length % 200]
        elif kind == 3 and n:  # duplicate a range
            b[p:p] = b[p : p + length % 200]
        elif kind == 4 and n:  # truncate
            del b[p:]
        elif kind == 5 and n:  # overwrite with one repeated byte (0x00, '$', ',', '<', '*', 0xb5...)
            v = rnd[0] if rnd else 0
            b[p : p + length % 50] = bytes([v]) * len(b[p : p + length % 50])
    return bytes(b)


def readers() -> dict:
    from driftproc.io.csvlog import read_csv_log
    from driftproc.io.detect import detect_format
    from driftproc.io.gpx import read_gpx
    from driftproc.io.nmea import read_nmea
    from driftproc.io.ubx import read_ubx

    return {"nmea": read_nmea, "csv": read_csv_log, "gpx": read_gpx, "ubx": read_ubx, "detect": detect_format}


FORMATS = {"nmea", "csv", "gpx", "ubx", "parquet"}


def check_reader(kind: str, data: bytes, workdir: str | None = None) -> str:
    """Read ``data`` with reader ``kind``; assert the property; return ``"ok"`` or ``"error"``.

    Raises AssertionError (a property violated) or the unexpected exception itself.
    """
    fn = readers()[kind]
    suffix = {"nmea": ".nmea", "csv": ".csv", "gpx": ".gpx", "ubx": ".ubx", "detect": ".log"}[kind]
    fd, name = tempfile.mkstemp(suffix=suffix, dir=workdir)
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data)
        try:
            res = fn(name)
        except DriftprocError as e:
            assert str(e), "an error without a message"
            return "error"
        if kind == "detect":
            assert res in FORMATS, f"detect_format returned {res!r}"
            return "ok"
        assert isinstance(res, ReadResult)
        missing = [c for c in RAW_COLUMNS if c not in res.df.columns]
        assert not missing, f"raw columns missing: {missing}"
        assert res.n_bad >= 0 and res.n_records >= 0
        assert sum(res.bad_reasons.values()) == res.n_bad, (res.bad_reasons, res.n_bad)
        t = res.df["time"]
        assert str(t.dtype) == "datetime64[ns, UTC]", t.dtype
        lat = res.df["lat"].to_numpy(dtype=float)
        fin = np.isfinite(lat)
        assert np.all(np.abs(lat[fin]) <= 90.0 + 1e-9) or kind != "nmea", "latitude out of range"
        return "ok"
    finally:
        os.unlink(name)
