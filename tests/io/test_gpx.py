"""GPX reader: gpxpy's test files (counts computed independently from the text), synthetic cases."""

from __future__ import annotations

import re
from datetime import UTC, datetime

import numpy as np
import pandas as pd
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from driftproc.errors import DriftprocError, ParseError
from driftproc.io.base import ReadResult
from driftproc.io.gpx import read_gpx
from driftproc.schema import FixQuality, Flag

TRKPT = re.compile(r"<trkpt\b.*?(?:/>|</trkpt>)", re.S)


def trkpts(path) -> list[str]:
    """The <trkpt> elements of a file, found with a regex (independent of the XML parser)."""
    return TRKPT.findall(path.read_bytes().decode("utf-8-sig"))


def child(pt: str, name: str) -> str | None:
    m = re.search(rf"<{name}>(.*?)</{name}>", pt, re.S)
    return m.group(1).strip() if m else None


def iso_utc(s: str) -> pd.Timestamp:
    """ISO 8601 with Python's own parser (3.11 accepts Z and offsets); naive means UTC."""
    d = datetime.fromisoformat(s)
    if d.tzinfo is None:
        d = d.replace(tzinfo=UTC)
    return pd.Timestamp(d).tz_convert("UTC")


def gpx_doc(body: str) -> str:
    return f'<?xml version="1.0"?>\n<gpx version="1.1" xmlns="http://www.topografix.com/GPX/1/1">{body}</gpx>'


def write(tmp_path, text, name="t.gpx"):
    p = tmp_path / name
    p.write_bytes(text.encode("utf-8") if isinstance(text, str) else text)
    return p


# ----------------------------------------------------------------------------- gpxpy files
def test_every_gpxpy_file_point_count_times_and_elevations(gpxpy_dir):
    files = sorted(gpxpy_dir.glob("*.gpx"))
    assert len(files) == 28  # the README says 29; the folder holds 28 .gpx files
    n_with_points = 0
    for path in files:
        pts = trkpts(path)
        if not pts:
            with pytest.raises(ParseError, match=re.escape(path.name) + ".*no track points"):
                read_gpx(path)
            continue
        n_with_points += 1
        r = read_gpx(path)
        assert (r.n_records, len(r.df), r.n_bad) == (len(pts), len(pts), 0), path.name
        times = [child(p, "time") for p in pts]
        want = pd.Series([iso_utc(t) if t else pd.NaT for t in times], dtype="datetime64[ns, UTC]")
        got = r.df.time
        assert got.isna().tolist() == want.isna().tolist(), path.name
        # Python's parser keeps microseconds, pandas nanoseconds (Mojstrovka has 7 decimals)
        g_ns = got[got.notna()].to_numpy(dtype="datetime64[ns]").view(np.int64)
        w_ns = want[want.notna()].to_numpy(dtype="datetime64[ns]").view(np.int64)
        np.testing.assert_allclose(g_ns, w_ns, rtol=0, atol=1000, err_msg=path.name)
        ele = np.array([float(e) if e else np.nan for e in (child(p, "ele") for p in pts)])
        np.testing.assert_allclose(r.df.alt, ele, rtol=0, atol=0, err_msg=path.name)
        lat = [float(re.search(r'lat="([^"]+)"', p).group(1)) for p in pts]
        np.testing.assert_allclose(r.df.lat, lat, rtol=0, atol=0, err_msg=path.name)
    assert n_with_points == 18


def test_korita_zbevnica_has_four_tracks(gpxpy_dir):
    path = gpxpy_dir / "korita-zbevnica.gpx"
    r = read_gpx(path)
    assert r.info["n_tracks"] == 4  # gpxpy's test: len(gpx.tracks) == 4
    text = path.read_text()
    per_track = [len(TRKPT.findall(t)) for t in re.findall(r"<trk>.*?</trk>", text, re.S)]
    assert len(per_track) == 4
    counts = r.df.groupby("track").size()
    assert counts.reindex(range(4), fill_value=0).tolist() == per_track
    assert r.info["n_waypoints"] == text.count("<wpt")


def test_track_with_speed(gpxpy_dir):
    r = read_gpx(gpxpy_dir / "track_with_speed.gpx")
    np.testing.assert_allclose(r.df.sog, [1.2, 2.2, 3.2], rtol=1e-6)  # gpxpy's test values


def test_offsets_and_subsecond_times(gpxpy_dir):
    t = read_gpx(gpxpy_dir / "track-with-less-sec-time.gpx").df.time
    # 2015-12-11T15:43:13.000+01:00 and 15:43:13.994+01:00
    assert t.tolist() == [pd.Timestamp("2015-12-11 14:43:13", tz="UTC"),
                          pd.Timestamp("2015-12-11 14:43:13.994", tz="UTC")]
    m = read_gpx(gpxpy_dir / "Mojstrovka.gpx").df.time  # times in 1901, with 7 decimals
    assert m[0] == pd.Timestamp("1901-12-13 20:45:52.2073437", tz="UTC")


def test_bom_files_parse(gpxpy_dir):
    # both BOM files hold one waypoint and no track: parsed (not an XML error), nothing to read
    for name in ("unicode_with_bom.gpx", "unicode_with_bom_noencoding.gpx"):
        with pytest.raises(ParseError, match="no track points.*1 waypoints"):
            read_gpx(gpxpy_dir / name)


def test_empty_segment_and_segment_index(gpxpy_dir):
    r = read_gpx(gpxpy_dir / "track-with-empty-segment.gpx")
    assert r.info["n_segments"] == 2 and len(r.df) == 9
    assert r.df.track_segment.nunique() == 1


def test_gpx10_all_fields(gpxpy_dir):
    r = read_gpx(gpxpy_dir / "gpx1.0_with_all_fields.gpx")
    row = r.df.iloc[0]
    assert (row.lat, row.lon, row.alt) == (10.1, -20.2, 11.1)
    assert row.fix_quality == FixQuality.GPS and row.n_sats == 100 and row.hdop == 101
    assert row.track_name == "example name t"  # the track's name, not the point's
    assert r.info["n_waypoints"] == 2 and r.info["n_route_points"] == 5 and r.info["n_tracks"] == 2


# ----------------------------------------------------------------------------- synthetic
def test_bom_track_and_multiple_tracks_segments(tmp_path):
    body = (
        '<trk><name>a</name><trkseg><trkpt lat="1" lon="2"/><trkpt lat="1.1" lon="2.1"/></trkseg>'
        '<trkseg><trkpt lat="1.2" lon="2.2"/></trkseg></trk>'
        '<trk><trkseg></trkseg><trkseg><trkpt lat="3" lon="4"><time>2020-01-01T00:00:00Z</time></trkpt>'
        "</trkseg></trk>"
    )
    r = read_gpx(write(tmp_path, b"\xef\xbb\xbf" + gpx_doc(body).encode()))
    assert r.df.track.tolist() == [0, 0, 0, 1]
    assert r.df.track_segment.tolist() == [0, 0, 1, 1]
    assert r.df.track_name.tolist() == ["a", "a", "a", ""]
    assert r.df.time.isna().tolist() == [True, True, True, False]


def test_fix_values_and_flags(tmp_path):
    pts = "".join(
        f'<trkpt lat="1" lon="2"><fix>{f}</fix><sat>{i}</sat><hdop>0.{i}</hdop></trkpt>'
        for i, f in enumerate(["none", "2d", "3d", "dgps", "pps", "weird"])
    )
    r = read_gpx(write(tmp_path, gpx_doc(f"<trk><trkseg>{pts}</trkseg></trk>")))
    assert r.df.fix_quality.tolist() == [0, 1, 1, 2, 3, -1]
    f = r.df.flag.to_numpy()
    assert [bool(x & Flag.NO_FIX) for x in f] == [True, False, False, False, False, False]
    assert [bool(x & Flag.FIX_2D) for x in f] == [False, True, False, False, False, False]
    assert bool(f[3] & Flag.DGPS)
    assert r.df.n_sats.tolist() == list(range(6))
    assert any("unknown <fix>" in w for w in r.warnings)


def test_garmin_extension_speed_course(tmp_path):
    pt = (
        '<trkpt lat="1" lon="2"><extensions><gpxtpx:TrackPointExtension '
        'xmlns:gpxtpx="http://www.garmin.com/xmlschemas/TrackPointExtension/v2">'
        "<gpxtpx:hr>150</gpxtpx:hr><gpxtpx:speed>2.5</gpxtpx:speed><gpxtpx:course>270.0</gpxtpx:course>"
        "</gpxtpx:TrackPointExtension></extensions></trkpt>"
    )
    df = read_gpx(write(tmp_path, gpx_doc(f"<trk><trkseg>{pt}</trkseg></trk>"))).df
    np.testing.assert_allclose([df.sog[0], df.cog[0]], [2.5, 270.0])


def test_bad_points_are_skipped(tmp_path):
    pts = ('<trkpt lat="x" lon="2"/><trkpt lon="2"/><trkpt lat="1" lon="2"><time>yesterday</time></trkpt>'
           '<trkpt lat="1" lon="2"/>')
    r = read_gpx(write(tmp_path, gpx_doc(f"<trk><trkseg>{pts}</trkseg></trk>")))
    assert (r.n_records, r.n_bad, len(r.df)) == (4, 3, 1)
    assert r.bad_reasons == {"bad_position": 2, "bad_time": 1}


def test_malformed_xml_keeps_points_before_the_error(tmp_path, gpxpy_dir):
    src = (gpxpy_dir / "korita-zbevnica.gpx").read_bytes()
    cut = src.index(b"<trkpt", len(src) // 2)
    pts_before = len(TRKPT.findall(src[:cut].decode()))
    r = read_gpx(write(tmp_path, src[:cut] + b"<trkpt lat=\"1\" <<garbage"))
    assert len(r.df) == pts_before and r.n_bad == 1 and r.bad_reasons == {"xml_error": 1}
    assert any("malformed XML" in w for w in r.warnings)


def test_nothing_parsable_names_the_file(tmp_path):
    with pytest.raises(ParseError, match="junk.gpx"):
        read_gpx(write(tmp_path, b"\x00\x01 not xml at all", "junk.gpx"))
    with pytest.raises(ParseError, match="kml.gpx: not a GPX file"):
        read_gpx(write(tmp_path, "<kml><Placemark/></kml>", "kml.gpx"))
    with pytest.raises(ParseError, match="only_route.gpx: no track points"):
        read_gpx(write(tmp_path, gpx_doc('<rte><rtept lat="1" lon="2"/></rte>'), "only_route.gpx"))


# ----------------------------------------------------------------------------- properties
def _check(path):
    try:
        r = read_gpx(path)
    except DriftprocError:
        return None
    assert isinstance(r, ReadResult) and len(r.df) + r.n_bad <= r.n_records + 1
    return r


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(st.binary(max_size=500))
def test_property_arbitrary_bytes_never_crash(tmp_path, data):
    _check(write(tmp_path, data, "fuzz.gpx"))


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(st.text(alphabet='<>/="trkpsegaltonimex 0123456789.-:TZ', max_size=300))
def test_property_xmlish_text_never_crashes(tmp_path, text):
    _check(write(tmp_path, "<gpx><trk><trkseg>" + text, "fuzz2.gpx"))


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(st.integers(min_value=0, max_value=10_000))
def test_property_any_truncation_keeps_a_prefix(tmp_path, gpxpy_dir, cut):
    src = (gpxpy_dir / "cerknicko-jezero.gpx").read_bytes()
    cut = cut * len(src) // 10_000
    r = _check(write(tmp_path, src[:cut], "cut.gpx"))
    if r is not None:  # the points read are exactly the complete ones before the cut, in order
        full = read_gpx(gpxpy_dir / "cerknicko-jezero.gpx").df
        np.testing.assert_array_equal(r.df.lat.to_numpy(), full.lat.to_numpy()[: len(r.df)])
        assert len(r.df) <= len(TRKPT.findall(src[:cut].decode("utf-8", "ignore")))


def test_unknown_encoding_and_entity_bomb_are_parse_errors(tmp_path):
    # found by fuzzing: an XML declaration with an unknown encoding raised LookupError
    with pytest.raises(ParseError, match="enc.gpx"):
        read_gpx(write(tmp_path, '<?xml version="1.0" encoding="UIF-8"?><gpx/>', "enc.gpx"))
    lol = "".join(f'<!ENTITY l{i} "{f"&l{i - 1};" * 10}">' for i in range(1, 9))
    bomb = f'<?xml version="1.0"?><!DOCTYPE gpx [<!ENTITY l0 "lol">{lol}]><gpx><trk><name>&l8;</name></trk></gpx>'
    with pytest.raises(ParseError, match="bomb.gpx"):  # expat >= 2.4 refuses the amplification
        read_gpx(write(tmp_path, bomb, "bomb.gpx"))
