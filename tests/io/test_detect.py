"""Format detection from content: every external log against its INDEX kind / extension."""

from __future__ import annotations

import csv
import functools
import operator

import numpy as np
import pandas as pd
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from driftproc.errors import InputError
from driftproc.io.detect import FORMATS, detect_format, sniff_bytes


def nmea(body: str) -> bytes:
    ck = functools.reduce(operator.xor, body.encode(), 0)
    return f"${body}*{ck:02X}\r\n".encode()


GGA = nmea("GPGGA,123519,4807.038,N,01131.000,E,1,08,0.9,545.4,M,46.9,M,,")
RMC = nmea("GPRMC,123519,A,4807.038,N,01131.000,E,022.4,084.4,230394,003.1,W")


def nav_pvt(**kw) -> bytes:
    from pyubx2 import UBXMessage

    args = dict(iTOW=1000, year=2024, month=3, day=1, hour=10, validDate=1, validTime=1, fixType=3,
                gnssFixOk=1, numSV=9, lat=-31.95, lon=115.75)
    args.update(kw)
    return UBXMessage("NAV", "NAV-PVT", 0, **args).serialize()


# ----------------------------------------------------------------------------- external data
#: gpsd INDEX kinds -> the format detect_format must give
KIND = {"NMEA": "nmea", "NMEA+binary-noise": "nmea", "UBX": "ubx"}
#: the two "UBX+NMEA" logs: the protocol holding the positions wins (module docstring, rule 4)
UBX_NMEA = {
    # UBX part is only NAV-CLOCK / RXM-RAWX / RXM-MEASX: positions are in GGA/RMC only
    "ublox-zed-f9p_hpg1.11.log": "nmea",
    # NAV-PVT every epoch (7 in the file) against at most 6 RMC in the first 64 KiB
    "ublox8-uniqid-monhw.log": "ubx",
}


def test_every_gpsd_log_matches_its_index_kind(gpsd_dir):
    with open(gpsd_dir / "INDEX_gpsd_logs.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == 119  # README: 119 logs
    wrong = {}
    for r in rows:
        want = UBX_NMEA[r["file"]] if r["kind"] == "UBX+NMEA" else KIND[r["kind"]]
        got = detect_format(gpsd_dir / r["file"])
        if got != want:
            wrong[r["file"]] = (r["kind"], got)
    assert wrong == {}


def test_gpsd_check_files_and_tables(gpsd_dir):
    # gpsd's .chk files interleave the NMEA sentences with its JSON: still NMEA logs
    chk = sorted(p for p in gpsd_dir.glob("*.log.chk") if p.stat().st_size)
    with open(gpsd_dir / "INDEX_gpsd_logs.csv", newline="") as fh:
        nmea_logs = {r["file"] for r in csv.DictReader(fh) if r["kind"] == "NMEA"}
    got = {p.name: detect_format(p) for p in chk if p.name[:-4] in nmea_logs}
    assert len(got) > 90 and set(got.values()) == {"nmea"}
    # tables that mention "$GPGSV" in a note column are still tables
    assert detect_format(gpsd_dir / "INDEX_gpsd_logs.csv") == "csv"
    assert detect_format(gpsd_dir / "gpsd_expected_tpv_fixes.csv") == "csv"
    # an empty file is an error naming it
    with pytest.raises(InputError, match="hp58534a.log.chk.*empty"):
        detect_format(gpsd_dir / "hp58534a.log.chk")


#: pyubx2 / pynmeagps captures: by content (the extension .log says nothing)
EXPECTED_OTHER = {
    "pyubx2/2023-4-17_82912_serial-COM3.ubx": "nmea",  # 818 NMEA sentences, no UBX NAV solution
    "pyubx2/pygpsdata-BADCK2.log": "ubx",
    "pyubx2/pygpsdata-BADNMEAEOF.log": "ubx",  # 2 NAV-PVT vs 2 GGA: tie goes to UBX (has dates)
    "pyubx2/pygpsdata-HNR.log": "ubx",
    "pyubx2/pygpsdata-ITER.log": "ubx",  # MON messages only
    "pyubx2/pygpsdata-MIXED.log": "ubx",
    "pyubx2/pygpsdata-MIXED3.log": "ubx",  # 3 NAV-PVT vs 2 GGA
    "pyubx2/pygpsdata-MIXED3BADCK.log": "ubx",  # a NAV-PVT with a bad checksum still counts
    "pyubx2/pygpsdata-NAV-ZED-X20P.log": "ubx",
    "pyubx2/pygpsdata-NAV.log": "ubx",
    "pyubx2/pygpsdata-NAVHPPOS.log": "ubx",
    "pyubx2/pygpsdata-NMEA.log": "nmea",
    "pyubx2/pygpsdata-NMEABADEND.log": "nmea",
    "pynmeagps/pygpsdata-mixed.log": "ubx",  # 2 NAV-PVT + 2 GGA
}


def test_pyubx2_pynmeagps_microswift_gpxpy_adsb(ext):
    want = dict(EXPECTED_OTHER)
    for p in (ext / "pynmeagps").glob("*.log"):
        want.setdefault(f"pynmeagps/{p.name}", "nmea")
    for p in (ext / "microSWIFT").glob("*.dat"):
        want[f"microSWIFT/{p.name}"] = "nmea"
    for p in (ext / "gpxpy").glob("*.gpx"):
        want[f"gpxpy/{p.name}"] = "gpx"
    for p in (ext / "adsb-research-grid").glob("*.csv"):
        want[f"adsb-research-grid/{p.name}"] = "csv"
    present = {k: v for k, v in want.items() if (ext / k).exists()}
    assert len(present) >= 60
    got = {k: detect_format(ext / k) for k in present}
    assert got == present


def test_licences_and_prose_are_not_logs(ext):
    for name in ("gpsd/COPYING", "gpsd/README.test", "gpxpy/LICENSE.txt", "pyubx2/LICENSE",
                 "pyubx2/expected_from_test_stream.json"):
        with pytest.raises(InputError, match=name.split("/")[-1]):
            detect_format(ext / name)


# ----------------------------------------------------------------------------- synthetic
def test_content_beats_extension(tmp_path):
    a = tmp_path / "really_nmea.csv"
    a.write_bytes(b"# Name: a logger\n" + GGA + RMC)
    b = tmp_path / "really_csv.nmea"
    b.write_text("time,lat,lon\n2024-01-01T00:00:00Z,1.0,2.0\n")
    c = tmp_path / "really_gpx.txt"
    c.write_bytes(b"\xef\xbb\xbf  \n<?xml version='1.0'?>\n<gpx version='1.1'></gpx>")
    assert (detect_format(a), detect_format(b), detect_format(c)) == ("nmea", "csv", "gpx")


def test_gpx_variants():
    assert sniff_bytes(b"<gpx><trk/></gpx>") == "gpx"
    assert sniff_bytes("<?xml version='1.0' encoding='utf-16'?><gpx/>".encode("utf-16")) == "gpx"
    assert sniff_bytes(b'\n\t <?xml version="1.0"?><g:gpx xmlns:g="x"/>') == "gpx"
    with pytest.raises(InputError, match="not GPX"):
        sniff_bytes(b"<?xml version='1.0'?><kml></kml>", "a.kml")


def test_ubx_against_nmea_counts():
    pvt = nav_pvt()
    assert sniff_bytes(pvt * 5 + GGA * 2) == "ubx"
    assert sniff_bytes(GGA * 5 + pvt * 2) == "nmea"
    # UBX frames without any position message, NMEA with GGA: NMEA has the positions
    from pyubx2 import UBXMessage

    mon = UBXMessage("MON", "MON-HW", 0).serialize()
    assert sniff_bytes(mon * 10 + GGA) == "nmea"
    assert sniff_bytes(mon * 10) == "ubx"
    # a "b5 62" with an impossible class is not UBX
    with pytest.raises(InputError, match="binary"):
        sniff_bytes(b"\xb5\x62\x77\x01" + bytes(range(256)) * 4)


def test_nmea_with_binary_noise_and_comment_header():
    rng = np.random.default_rng(1)
    noise = rng.integers(0, 256, 300, dtype=np.uint8).tobytes().replace(b"$", b"")
    buf = b"# Date: 2020-01-01\n# Location: somewhere\n" + noise + GGA + noise + RMC
    assert sniff_bytes(buf) == "nmea"


def test_parquet_and_empty_and_binary(tmp_path):
    p = tmp_path / "x.bin"
    pd.DataFrame({"a": [1, 2]}).to_parquet(p)
    assert detect_format(p) == "parquet"
    e = tmp_path / "empty.nmea"
    e.write_bytes(b"")
    with pytest.raises(InputError, match="empty.nmea.*empty"):
        detect_format(e)
    z = tmp_path / "zeros.dat"
    z.write_bytes(bytes(1000))
    with pytest.raises(InputError, match="zeros.dat: unrecognised binary"):
        detect_format(z)
    with pytest.raises(InputError, match="missing.log"):
        detect_format(tmp_path / "missing.log")


def test_single_column_text_is_not_csv():
    with pytest.raises(InputError, match="unrecognised text"):
        sniff_bytes(b"hello\nworld\nthis is prose without separators\n")
    assert sniff_bytes(b"1.5 2.5 3.5\n1.6 2.6 3.6\n") == "csv"  # whitespace-separated numbers
    assert sniff_bytes(b"a;b;c\n1;2;3\n") == "csv"


@settings(max_examples=300, deadline=None)
@given(st.binary(max_size=2000))
def test_property_any_bytes_give_a_format_or_input_error(buf):
    try:
        assert sniff_bytes(buf) in FORMATS
    except InputError:
        pass


def test_control_bytes_in_text_logs_are_not_binary():
    """Real loggers write NULs into empty fields and pad files with NUL blocks (issue 10)."""
    rows = b"".join(b"2021-01-01T00:00:%02dZ,-31.95,115.75,\x00\n" % k for k in range(30))
    assert sniff_bytes(b"time,lat,lon,ns\n" + rows + b"\x00" * 512) == "csv"
    nmea = b"$GPGGA,000010,,\x00,,,0,00,,,M,,M,,*4F\r\n" + b"".join(
        b"$GPGGA,0000%02d,3157.0000,S,11545.0000,E,1,08,1.0,10.0,M,-30.0,M,,*00\r\n" % k for k in range(20))
    assert sniff_bytes(nmea) == "nmea"
    with pytest.raises(InputError, match="--format"):
        sniff_bytes(bytes(range(256)) * 8)
