"""NMEA reader: against gpsd's own decoded fixes, and robustness to damaged input."""

from __future__ import annotations

import functools
import operator
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from driftproc.errors import DriftprocError, ParseError
from driftproc.io.nmea import parse_nmea_bytes, read_nmea
from driftproc.schema import Flag


def sentence(body: str) -> str:
    """A sentence with its correct checksum (XOR of the bytes between $ and *)."""
    ck = functools.reduce(operator.xor, body.encode(), 0)
    return f"${body}*{ck:02X}"


def gga(t="123519", lat="4807.038", ns="N", lon="01131.000", ew="E", q="1", sats="08", hdop="0.9",
        alt="545.4", talker="GP"):
    return sentence(f"{talker}GGA,{t},{lat},{ns},{lon},{ew},{q},{sats},{hdop},{alt},M,46.9,M,,")


def rmc(t="123519", status="A", lat="4807.038", ns="N", lon="01131.000", ew="E", date="230394",
        sog="022.4", cog="084.4", talker="GP"):
    return sentence(f"{talker}RMC,{t},{status},{lat},{ns},{lon},{ew},{sog},{cog},{date},003.1,W")


def write(tmp_path, text: str | bytes, name="log.nmea"):
    p = tmp_path / name
    p.write_bytes(text.encode("latin-1") if isinstance(text, str) else text)
    return p


# ----------------------------------------------------------------------------- basics
def test_gga_rmc_merge_and_values(tmp_path):
    p = write(tmp_path, gga() + "\r\n" + rmc() + "\r\n")
    df = read_nmea(p).df
    assert len(df) == 1
    r = df.iloc[0]
    assert r.time == pd.Timestamp("1994-03-23 12:35:19", tz="UTC")
    # 48 deg 07.038' = 48.1173 deg (the textbook example)
    np.testing.assert_allclose(r.lat, 48 + 7.038 / 60, rtol=0, atol=1e-12)
    np.testing.assert_allclose(r.lon, 11 + 31.0 / 60, rtol=0, atol=1e-12)
    assert r.fix_quality == 1 and r.n_sats == 8
    np.testing.assert_allclose(r.hdop, 0.9, rtol=1e-6)
    np.testing.assert_allclose(r.alt, 545.4)
    np.testing.assert_allclose(r.sog, 22.4 * 1852 / 3600, rtol=1e-6)  # knots -> m/s
    np.testing.assert_allclose(r.cog, 84.4, rtol=1e-6)


def test_any_talker_and_hemispheres(tmp_path):
    lines = [gga(t="000001", talker=t, ns="S", ew="W") for t in ("GN",)] + [
        rmc(t="000001", talker="GN", ns="S", ew="W", date="010120")
    ]
    lines += [gga(t=f"00000{k}", talker=tk) for k, tk in zip(range(2, 8), ["GL", "GA", "GB", "BD", "QZ", "GP"])]
    df = read_nmea(write(tmp_path, "\n".join(lines) + "\n")).df
    assert len(df) == 7
    assert df.lat.iloc[0] < 0 and df.lon.iloc[0] < 0
    assert (df.time.dt.date == pd.Timestamp("2020-01-01").date()).all()


def test_midnight_wrap_advances_date_gga_only(tmp_path):
    lines = [gga(t=t) for t in ("235958", "235959", "000000", "000001")]
    res = read_nmea(write(tmp_path, "\n".join(lines) + "\n"), date="2021-06-30")
    t = res.df.time
    assert list(t) == list(pd.date_range("2021-06-30 23:59:58", periods=4, freq="s", tz="UTC"))


def test_gga_only_without_date_is_flagged(tmp_path):
    res = read_nmea(write(tmp_path, gga() + "\n"))
    assert res.df.time.isna().all()
    assert res.df.flag.iloc[0] & int(Flag.NO_DATE)
    assert any("--date" in w for w in res.warnings)


def test_rmc_date_propagates_to_dateless_epochs_and_rolls_over(tmp_path):
    lines = [gga(t="235959"), rmc(t="235959", date="311299"), gga(t="000000"), gga(t="000001")]
    df = read_nmea(write(tmp_path, "\r\n".join(lines))).df
    assert list(df.time.astype(str)) == [
        "1999-12-31 23:59:59+00:00", "2000-01-01 00:00:00+00:00", "2000-01-01 00:00:01+00:00"]


def test_sub_second_5hz(tmp_path):
    ts = ["120000.00", "120000.20", "120000.40", "120000.60", "120000.80", "120001.00"]
    lines = []
    for t in ts:
        lines += [gga(t=t), rmc(t=t, date="010121")]
    df = read_nmea(write(tmp_path, "\n".join(lines))).df
    d = np.diff(df.time.astype("int64").to_numpy())
    np.testing.assert_array_equal(d, 200_000_000)


def test_no_fix_and_rmc_void(tmp_path):
    lines = [gga(t="000001", lat="", ns="", lon="", ew="", q="0"), rmc(t="000002", status="V", date="010121")]
    df = read_nmea(write(tmp_path, "\n".join(lines))).df
    assert (df.flag & int(Flag.NO_FIX)).all()


# ----------------------------------------------------------------------------- damage
GOOD = [gga(t=f"1200{s:02d}") for s in range(10)]


def test_checksum_modes(tmp_path):
    bad = GOOD[1][:-2] + "00"
    nock = GOOD[2].split("*")[0]
    text = "\n".join([GOOD[0], bad, nock, GOOD[3]]) + "\n"
    p = write(tmp_path, text)
    r = read_nmea(p, date="2020-01-01")
    assert len(r.df) == 3 and r.bad_reasons == {"bad_checksum": 1}
    r = read_nmea(p, checksum="require", date="2020-01-01")
    assert len(r.df) == 2 and r.bad_reasons == {"bad_checksum": 1, "missing_checksum": 1}
    r = read_nmea(p, checksum="ignore", date="2020-01-01")
    assert len(r.df) == 4 and r.n_bad == 0
    with pytest.raises(ValueError, match="checksum"):
        read_nmea(p, checksum="maybe")


def test_joined_cut_binary_bom_crlf_nul_no_final_newline(tmp_path):
    g = GOOD
    text = (
        "\ufeff".encode("utf-8")
        + (g[0] + "\r\n").encode()
        + g[1][:25].encode()  # cut mid-sentence ...
        + (g[2] + "\n").encode()  # ... and joined with the next one
        + b"\x00\x00\xff\xfe garbage \x07"
        + (g[3] + "\r").encode()
        + (g[4] + g[5] + "\r\n").encode()  # two sentences joined on one line
        + b"\xb5\x62\x01\x07\x5c\x00" + bytes(range(256))
        + ("\n" + g[6] + "\n\n" + g[7]).encode()  # no final newline
    )
    r = read_nmea(write(tmp_path, text), date="2020-01-01")
    got = r.df.time.dt.strftime("%H%M%S").tolist()
    assert got == ["120000", "120002", "120003", "120004", "120005", "120006", "120007"]
    assert r.bad_reasons.get("truncated", 0) >= 1


def test_truncated_last_line_is_skipped(tmp_path):
    r = read_nmea(write(tmp_path, GOOD[0] + "\n" + GOOD[1][:30]), date="2020-01-01")
    assert len(r.df) == 1 and r.n_bad == 1


def test_chunking_does_not_change_result(tmp_path):
    lines = []
    for s in range(200):
        t = f"12{s // 60:02d}{s % 60:02d}"
        lines += [gga(t=t), "$GPGSV,3,1,12,28,14,150,41*7A", rmc(t=t, date="010121")]
    p = write(tmp_path, "\r\n".join(lines) + "\r\n")
    a = read_nmea(p).df
    for chunk in (37, 100, 4096):
        b = read_nmea(p, chunk_bytes=chunk).df
        pd.testing.assert_frame_equal(a, b)


def test_empty_and_nonsense_raise_parse_error(tmp_path):
    with pytest.raises(ParseError, match="no NMEA fixes"):
        read_nmea(write(tmp_path, b"hello world\n" * 10))


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(st.binary(max_size=3000))
def test_no_byte_string_crashes(data):
    try:
        ep, counts = parse_nmea_bytes(data)
    except DriftprocError:
        return
    assert counts.min() >= 0


@settings(max_examples=120, deadline=None)
@given(st.lists(st.binary(max_size=40).filter(lambda b: b"$" not in b and b"#" not in b[:1]),
                min_size=len(GOOD), max_size=len(GOOD)))
def test_garbage_between_intact_sentences_never_loses_one(junk):
    # each intact sentence sits on its own line; anything may come between them
    data = b"".join(j + b"\r\n" + s.encode() + b"\r\n" for j, s in zip(junk, GOOD))
    ep, counts = parse_nmea_bytes(data)
    assert len(ep["tod"]) == len(GOOD)
    np.testing.assert_array_equal(np.diff(ep["tod"]), 1_000_000_000)


# ----------------------------------------------------------------------------- real logs
# Deliberate differences from gpsd, each explained:
#  * bundg_zeus_9: RMC, GGA and GLL of one epoch report positions up to 4e-5 deg apart;
#    gpsd reports a fix after each sentence, driftproc keeps one per epoch, preferring GGA.
#  * ericsson-gru04-02-70sec: two flattened gpsd fixes come from the proprietary $PERC
#    sentences, which driftproc does not decode (gpsd's .chk shows the GNS position we keep).
#  * neo-m8n, rst39: gpsd moves these dates 1024 weeks forward (to 2034/2033) because the
#    logs carry no `# Date:` header; driftproc keeps the receiver's date (2015/2014), so the
#    comparison is made on gpsd's time minus 1024 weeks.
POSITION_TOL = {"bundg_zeus_9.log": 5e-5}
SKIP_FIXES = {"ericsson-gru04-02-70sec.log": {"2026-02-12T21:37:13.000Z", "2026-02-12T21:38:13.000Z"}}
WEEK_SHIFT = {"neo-m8n.log", "rst39.log"}


def test_against_gpsd_expected_fixes(external):
    gdir = external / "gpsd"
    exp = pd.read_csv(gdir / "gpsd_expected_tpv_fixes.csv")
    index = pd.read_csv(gdir / "INDEX_gpsd_logs.csv").set_index("file")
    exp = exp[exp.log.map(lambda f: "UBX" not in index.loc[f, "kind"])].dropna(subset=["time"])
    n_checked = 0
    missing = []
    for log, g in exp.groupby("log"):
        df = read_nmea(gdir / log).df
        tol = POSITION_TOL.get(log, 2e-6)  # 2e-6 deg: RMC carries 4 decimals of minutes
        by_time = {t: grp for t, grp in df.groupby("time")}
        for _, row in g.iterrows():
            if row.time in SKIP_FIXES.get(log, ()):
                continue
            t = pd.Timestamp(row.time)
            if log in WEEK_SHIFT:
                t = t - pd.Timedelta(weeks=1024)
            m = by_time.get(t)
            n_checked += 1
            if m is None or not ((np.abs(m.lat - row.lat) < tol) & (np.abs(m.lon - row.lon) < tol)).any():
                missing.append((log, row.time))
    assert n_checked > 2000
    assert missing == []


def test_week_rollover_and_1980_dates_are_flagged(external):
    from driftproc.stages.ingest import ingest

    res = ingest([external / "gpsd" / "april6_2019.log"])
    t = res.track
    assert (t.flag[t.time.dt.year == 1999] & int(Flag.PLACEHOLDER_DATE)).all()
    assert t.rejected[t.time.dt.year == 1999].all()
    ms = [p for p in sorted((external / "microSWIFT").glob("*.dat")) if "16Nov" in p.name]
    res = ingest(ms)
    t = res.track
    y1980 = t.time.dt.year == 1980
    assert y1980.any() and (t.flag[y1980] & int(Flag.PLACEHOLDER_DATE)).all()


def test_microswift_4hz(external):
    f = [p for p in sorted((external / "microSWIFT").glob("*.dat")) if "11:36" in p.name][0]
    df = read_nmea(f).df
    ok = df[(df.flag & int(Flag.NO_FIX)) == 0]
    d = np.diff(ok.time.astype("int64").to_numpy()) / 1e9
    np.testing.assert_allclose(np.median(d), 0.25)


def test_pynmea2_example_log(external):
    """pynmea2's data.log has garbage lines and no final newline; its GGA are all read."""
    p = external / "pynmea2" / "data.log"
    raw = p.read_bytes()
    n_gga = raw.count(b"GGA,")
    r = read_nmea(p, checksum="ignore", date="2000-01-01")
    assert len(r.df) >= 1
    assert r.info["sentences_decoded"] >= n_gga - r.n_bad


def test_unicore_high_precision_sentences(external):
    """GGAH/GNSH/GLLH/RMCH (8 decimals of minutes) against pynmeagps's decoded values."""
    df = read_nmea(external / "pynmeagps" / "unicore_nmea.log").df
    t = df.set_index(df.time.dt.strftime("%H:%M:%S"))
    np.testing.assert_allclose(t.loc["07:33:46", ["lat", "lon"]].to_numpy(float),
                               [40.0789790502, 116.2365129308], atol=1e-9)
    np.testing.assert_allclose(t.loc["07:44:44", ["lat", "lon"]].to_numpy(float),
                               [40.0789773688, 116.2365136922], atol=1e-9)
    assert t.loc["07:33:46", "n_sats"] == 28


# --------------------------------------------------------------------------- chunk helpers
def test_last_line_end_finds_the_last_cr_or_lf():
    from driftproc.io.nmea import _last_line_end

    def buf(b):
        return np.frombuffer(b, np.uint8)

    assert _last_line_end(buf(b"$A\n$B\r\n$C"), 10) == 7
    assert _last_line_end(buf(b"$A\n$B\r\n$C"), 6) == 6  # only the first `end` bytes count
    assert _last_line_end(buf(b"$A\n$B\r"), 6) == 6
    assert _last_line_end(buf(b"no line end"), 11) == 0
    assert _last_line_end(buf(b""), 0) == 0
    # far from the end: found past the first 64 kB searched
    big = bytearray(b"x" * 300_000)
    big[5] = 10
    assert _last_line_end(buf(bytes(big)), len(big)) == 6


def test_count_byte_matches_numpy_across_steps():
    from driftproc.io.nmea import _count_byte

    rng = np.random.default_rng(1)
    small = rng.integers(30, 40, 10_001).astype(np.uint8)
    for step in (1, 7, 4096, 1 << 20):
        assert _count_byte(small, 36, step) == int(np.count_nonzero(small == 36))
    big = rng.integers(30, 40, 3_000_001).astype(np.uint8)  # three 1 MB steps and a partial one
    assert _count_byte(big, 36) == int(np.count_nonzero(big == 36))
    assert _count_byte(big[:0], 36) == 0


def test_a_log_read_in_several_large_chunks_equals_one_read(tmp_path):
    """Chunks of 4 MB and more are read into huge-page buffers (views of a larger array) and
    parsed on the reader's threads: a 9 MB log read in 4 MB chunks gives what one chunk gives,
    with lines cut at every chunk end."""
    import hashlib

    src = (Path(__file__).resolve().parents[2] / "sample_data" / "fieldday").glob("*.nmea")
    one = max(src, key=lambda p: p.stat().st_size).read_bytes()
    p = tmp_path / "big.nmea"
    p.write_bytes(one * (9_000_000 // len(one) + 1))
    assert p.stat().st_size > 2 * (4 << 20)

    def digest(res):
        h = hashlib.sha256()
        for k, v in res.columns.items():
            h.update(k.encode() + np.ascontiguousarray(getattr(v, "codes", v)).tobytes())
        return h.hexdigest(), res.n_records, res.n_bad, res.bad_reasons, res.info["sha256"]

    assert digest(read_nmea(p, chunk_bytes=4 << 20)) == digest(read_nmea(p, chunk_bytes=64 << 20))
