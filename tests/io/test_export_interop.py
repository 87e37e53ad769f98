"""Exports read by other tools: the IOOS compliance checker, clouddrift, TrajAn, movingpandas, geopandas.

The table is synthetic with an analytic truth: drifter ``D01`` circles (radius R = 40 m,
period P = 240 s) at 1 Hz with a 30 s hole that splits it into two segments; drifter
``drifter-with-a-long-name`` moves in a straight line at (0.3, -0.2) m/s.  Velocities come
from driftproc's own velocity stage (centred differences, paper eq. 34); on a circle these
are ``R w sin(w dt)/(w dt)`` in magnitude, w = 2 pi / P.
"""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest

from driftproc.io.export import (
    STANDARD_NAMES,
    USER_ATTRIBUTES,
    to_xarray,
    write_geojson,
    write_geoparquet,
    write_netcdf,
)
from driftproc.io.stagefile import StageMeta
from driftproc.schema import Flag, flag_names, units_for

EPSG = 32750
E0, N0 = 381971.44, 6465645.20  # City Beach, Perth
R, P = 40.0, 240.0
W = 2 * np.pi / P
USER = {
    "creator_name": "A. Person",
    "creator_email": "a.person@example.org",
    "creator_url": "https://example.org",
    "institution": "Example University",
    "project": "surf zone drifters",
    "license": "CC-BY-4.0",
    "acknowledgment": "test data",
    "publisher_name": "A. Person",
    "publisher_email": "a.person@example.org",
    "publisher_url": "https://example.org",
    "id": "driftproc-test-0001",
    "naming_authority": "org.example",
}


def _velocity(df):
    from driftproc.stages.velocity import velocity

    out = velocity(df, shore_normal_deg=90.0)
    return out[0] if isinstance(out, tuple) else out  # (frame, report) once the stage returns both


@pytest.fixture(scope="module")
def table():
    import pyproj

    t1 = np.arange(0.0, 600.0)
    t1 = t1[(t1 < 300) | (t1 >= 330)]  # a 30 s hole: segments 0 and 1
    e1, n1 = E0 + R * np.cos(W * t1), N0 + R * np.sin(W * t1)
    t2 = np.arange(0.0, 400.0)
    e2, n2 = E0 + 100 + 0.3 * t2, N0 - 50 - 0.2 * t2
    t = np.r_[t1, t2]
    e, n = np.r_[e1, e2], np.r_[n1, n2]
    m = len(t)
    lon, lat = pyproj.Transformer.from_crs(EPSG, 4326, always_xy=True).transform(e, n)
    flag = np.zeros(m, np.uint32)
    flag[5] = Flag.HIGH_HDOP | Flag.FEW_SATS
    df = pd.DataFrame(
        {
            "drifter": np.r_[np.full(t1.size, "D01"), np.full(t2.size, "drifter-with-a-long-name")],
            "time": pd.Timestamp("2024-03-01T00:00:00Z") + pd.to_timedelta(t, unit="s"),
            "lat": lat,
            "lon": lon,
            "alt": np.full(m, 0.5),
            "fix_quality": np.ones(m, np.int8),
            "hdop": np.full(m, 1.2, np.float32),
            "n_sats": np.full(m, 8, np.int16),
            "easting": e,
            "northing": n,
            "x": e - E0,
            "y": n - N0,
            "flag": flag,
            "rejected": np.zeros(m, bool),
            "source": "synthetic",
            "segment": np.r_[(t1 >= 330).astype(np.int32), np.zeros(t2.size, np.int32)],
            "interpolated": np.zeros(m, bool),
            "surfing": np.zeros(m, bool),
        }
    )
    df["edge"] = False
    df.loc[:9, "edge"] = True
    df = _velocity(df)
    meta = StageMeta(
        stage="velocity",
        crs_epsg=EPSG,
        columns=units_for(df.columns),
        frame={"origin_lat": float(lat[0]), "origin_lon": float(lon[0]), "shore_normal_deg": 90.0},
        history=[
            {"stage": s, "parameters": {}, "time": "2026-12-17T00:00:00Z"}
            for s in ("ingest", "gaps", "surfing", "filter", "velocity")
        ],
    )
    return df, meta


@pytest.fixture(scope="module")
def files(table, tmp_path_factory):
    df, meta = table
    d = tmp_path_factory.mktemp("interop")
    out = {"nc": d / "t.nc", "nci": d / "ti.nc", "gj": d / "t.geojson"}
    write_netcdf(df, out["nc"], meta=meta, attributes=USER)
    write_netcdf(df, out["nci"], meta=meta, layout="incomplete", attributes=USER)
    write_geojson(df, out["gj"], meta=meta)
    return out


# ----------------------------------------------------------------------------- compliance checker
def _failures(path, tests):
    import tempfile
    import warnings

    with warnings.catch_warnings():  # the checker's own deprecation warnings (ioos_sos, setup)
        warnings.simplefilter("ignore", DeprecationWarning)
        from compliance_checker.runner import CheckSuite, ComplianceChecker

        CheckSuite.load_all_available_checkers()
    with tempfile.TemporaryDirectory() as tmp, warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)
        report = f"{tmp}/cc.json"
        ComplianceChecker.run_checker(
            str(path), tests, 0, "normal", output_filename=report, output_format="json"
        )
        with open(report) as f:
            res = json.load(f)
    out = []
    for test in tests:
        for prio in ("high_priorities", "medium_priorities"):
            for r in res[test][prio]:
                if r["value"][0] < r["value"][1]:
                    out.extend((test, r["name"], m) for m in r["msgs"])
    return out


def _newest_cf():
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)
        from compliance_checker.runner import CheckSuite

        CheckSuite.load_all_available_checkers()
    cf = [k for k in CheckSuite.checkers if k.startswith("cf:") and k[3:4].isdigit()]
    return max(cf, key=lambda k: tuple(int(x) for x in k[3:].split(".")))


def _no_cf_name(df):
    """ACDD asks every variable for a standard_name; CF has none for u, v, hdop, the local frame ..."""
    return {
        f'variable "{c}" missing the following attributes:'
        for c in [*df.columns, "crs"]
        if c not in STANDARD_NAMES
    }


def test_compliance_checker_finds_no_high_or_medium_failures(files, table):
    """The padded layout with the owner's attributes: nothing but the standard names CF lacks."""
    pytest.importorskip("compliance_checker")
    fails = _failures(files["nci"], [_newest_cf(), "acdd:1.3"])
    no_cf_name = _no_cf_name(table[0])
    left = [f for f in fails if not (f[0] == "acdd:1.3" and f[1] in no_cf_name and f[2] == "standard_name")]
    assert left == []
    # ... and every variable CF does have a name for carries it
    assert not any(f[2] == "standard_name" and f[1].split('"')[1] in STANDARD_NAMES for f in fails)


def test_without_owner_attributes_only_those_are_missing(table, tmp_path):
    """The ragged layout without them: the owner's ACDD attributes are all the checker misses."""
    pytest.importorskip("compliance_checker")
    df, meta = table
    write_netcdf(df, tmp_path / "bare.nc", meta=meta)
    fails = _failures(tmp_path / "bare.nc", [_newest_cf(), "acdd:1.3"])
    globals_missing = {m.split()[0].split("/")[0] for t, n, m in fails if n == "Global Attributes"}
    assert globals_missing == set(USER_ATTRIBUTES)
    no_cf_name = _no_cf_name(df)
    left = [
        f
        for f in fails
        if f[1] != "Global Attributes" and not (f[1] in no_cf_name and f[2] == "standard_name")
    ]
    assert left == []


# ----------------------------------------------------------------------------- CF attributes
def test_flags_decode_with_flag_masks_and_grid_mapping_is_the_utm_zone(files, table):
    xr = pytest.importorskip("xarray")
    import pyproj

    df = table[0]
    with xr.open_dataset(files["nc"]) as ds:
        masks = ds["flag"].attrs["flag_masks"].astype(np.int64) & 0xFFFFFFFF
        meanings = ds["flag"].attrs["flag_meanings"].split()
        value = int(ds["flag"].values[5]) & 0xFFFFFFFF
        assert [m for k, m in zip(masks, meanings) if value & k] == flag_names(int(df["flag"].iloc[5]))
        assert ds["surfing"].attrs["flag_meanings"].split() == ["not_surfing", "surfing"]
        crs = pyproj.CRS.from_cf(ds["crs"].attrs)
        assert (
            crs == pyproj.CRS.from_epsg(EPSG)
            and ds["crs"].attrs["grid_mapping_name"] == "transverse_mercator"
        )
        assert pyproj.CRS.from_wkt(ds["crs"].attrs["crs_wkt"]).to_epsg() == EPSG
        assert ds["easting"].attrs["grid_mapping"] == "crs" and ds["u"].attrs["grid_mapping"] == "crs"
        assert "standard_name" not in ds["u"].attrs  # along the grid, not true east: CF has no name
        names = [b.decode() for b in ds["drifter"].values]
        assert names == ["D01", "drifter-with-a-long-name"] and ds["id"].attrs["cf_role"] == "trajectory_id"


def test_cf_xarray_decodes_the_flag_bits(files):
    xr = pytest.importorskip("xarray")
    pytest.importorskip("cf_xarray")
    with xr.open_dataset(files["nc"]) as ds:
        hit = (ds["flag"].cf == "HIGH_HDOP").values
    np.testing.assert_array_equal(np.flatnonzero(hit), [5])


def test_to_xarray_is_what_the_file_holds(files, table):
    xr = pytest.importorskip("xarray")
    df, meta = table
    mem = to_xarray(df, meta, attributes=USER)
    with xr.open_dataset(files["nc"]) as ds:
        assert set(mem.variables) == set(ds.variables)
        for v in ("u", "time", "flag", "rowsize", "drifter"):
            np.testing.assert_array_equal(mem[v].values, ds[v].values)
        assert mem.attrs["featureType"] == ds.attrs["featureType"] == "trajectory"
    import driftproc

    assert driftproc.to_xarray is to_xarray


# ----------------------------------------------------------------------------- clouddrift
def test_clouddrift_ragged_array_awkward_and_velocity(files, table):
    xr = pytest.importorskip("xarray")
    pytest.importorskip("clouddrift")
    from clouddrift import ragged
    from clouddrift.kinematics import velocity_from_position
    from clouddrift.raggedarray import RaggedArray

    df = table[0]
    with xr.open_dataset(files["nc"]) as ds:
        ak = RaggedArray.from_xarray(ds, "traj", "obs").to_awkward()
        assert [b.decode() for b in ak["drifter"].to_list()] == ["D01", "drifter-with-a-long-name"]
        assert [len(x) for x in ak["obs"]["u"]] == ds["rowsize"].values.tolist()
        rowsize = ds["rowsize"].values
        # split each trajectory at its gaps, as driftproc's segments do, then differentiate
        t_s = (ds["time"].values - ds["time"].values[0]) / np.timedelta64(1, "s")
        seg_size = ragged.segment(t_s, 1.5, rowsize=rowsize)
        assert seg_size.tolist() == [300, 270, 400]
        u_cd = np.concatenate(
            [
                np.asarray(
                    velocity_from_position(x, y, t, coord_system="cartesian", difference_scheme="centered")[0]
                )
                for x, y, t in zip(
                    *(ragged.unpack(ds[v].values, seg_size) for v in ("easting", "northing")),
                    ragged.unpack(t_s, seg_size),
                )
            ]
        )
    u = df["u"].to_numpy()
    inner = np.isfinite(u)  # driftproc leaves segment ends NaN where clouddrift takes one-sided differences
    assert inner.sum() == len(df) - 2 * 3
    np.testing.assert_allclose(u_cd[inner], u[inner], rtol=0, atol=1e-9)
    # and both are the centred-difference value of the analytic circle: R w sinc-damped
    d1 = (df["drifter"] == "D01").to_numpy() & inner
    np.testing.assert_allclose(df["speed"].to_numpy()[d1], R * np.sin(W), rtol=1e-9)


# ----------------------------------------------------------------------------- TrajAn
def test_trajan_reads_the_incomplete_layout(files, table):
    xr = pytest.importorskip("xarray")
    pytest.importorskip("trajan")
    import pyproj

    with xr.open_dataset(files["nci"]) as ds:
        assert ds.traj.obs_dim == "obs" and ds.traj.trajectory_dim == "trajectory"
        speed = ds.traj.speed().values  # great-circle distance to the next fix / time step
        # on the circle the chord is 2 R sin(w/2) grid metres per second, true metres / point scale k
        lon, lat = ds["lon"].values[0, :10], ds["lat"].values[0, :10]
        k = pyproj.Proj(pyproj.CRS.from_epsg(EPSG)).get_factors(lon, lat).meridional_scale
        np.testing.assert_allclose(speed[0, :9], 2 * R * np.sin(W / 2) / k[:9], rtol=2e-4)
        g = ds.traj.gridtime("10s")
        tt = pd.DatetimeIndex(g["time"].values)
        assert (np.diff(tt.asi8) == 10 * 10**9).all() and tt[0] == pd.Timestamp("2024-03-01T00:00:00")
        # the straight-line drifter on the 10 s grid: (3, -2) m per 10 s in grid metres
        e = pyproj.Transformer.from_crs(4326, EPSG, always_xy=True).transform(
            g["lon"].values[1], g["lat"].values[1]
        )
        step = np.diff(np.column_stack(e), axis=0)
        step = step[np.isfinite(step).all(axis=1)]
        np.testing.assert_allclose(step, np.tile([3.0, -2.0], (len(step), 1)), atol=1e-6)


# ----------------------------------------------------------------------------- movingpandas, geopandas
@pytest.mark.filterwarnings("ignore:The inplace keyword")  # movingpandas' own use of pandas
def test_movingpandas_from_geoparquet_points_and_geojson_lines(files, table, tmp_path):
    pytest.importorskip("geopandas")
    mpd = pytest.importorskip("movingpandas")
    import geopandas as gpd

    df, meta = table
    pq = write_geoparquet(df, tmp_path / "p.geoparquet", meta=meta)
    pts = gpd.read_parquet(pq)
    assert set(df.columns) <= set(pts.columns) and len(pts) == len(df) and pts.crs.to_epsg() == 4326
    pts["track"] = pts["drifter"] + "/" + pts["segment"].astype(str)
    pts["time"] = pts["time"].dt.tz_convert("UTC").dt.tz_localize(None)  # movingpandas wants naive times
    tc = mpd.TrajectoryCollection(pts, traj_id_col="track", t="time")
    assert len(tc) == 3
    tr = tc.get_trajectory("D01/1")
    assert tr.get_start_time() == pd.Timestamp("2024-03-01T00:05:30") and tr.get_duration() == pd.Timedelta(
        "269s"
    )
    # GeoJSON: one LineString per segment with a time per vertex
    fc = json.loads(files["gj"].read_text())
    rows = []
    for f in fc["features"]:
        p = f["properties"]
        assert len(p["times"]) == len(f["geometry"]["coordinates"]) == p["samples"]
        rows += [
            {"track": f"{p['drifter']}/{p['segment']}", "time": t, "lon": c[0], "lat": c[1]}
            for t, c in zip(p["times"], f["geometry"]["coordinates"])
        ]
    back = pd.DataFrame(rows)
    back["time"] = pd.to_datetime(back["time"]).dt.tz_convert("UTC").dt.tz_localize(None)
    tc2 = mpd.TrajectoryCollection(back, traj_id_col="track", t="time", x="lon", y="lat")
    assert sorted(t.id for t in tc2) == ["D01/0", "D01/1", "drifter-with-a-long-name/0"]
    d01 = df[df["drifter"] == "D01"]
    got = tc2.get_trajectory("D01/0").df.index
    np.testing.assert_array_equal(got.tz_localize("UTC"), pd.DatetimeIndex(d01["time"][d01["segment"] == 0]))
    # speeds: the run summary's definitions (edge samples left out of mean/max)
    p0 = fc["features"][0]["properties"]
    sp = d01["speed"][(d01["segment"] == 0) & ~d01["edge"]]
    assert p0["mean_speed_m_s"] == round(float(sp.mean()), 4) and "mean_speed_ms" not in p0


def test_geoparquet_lines_carry_vertex_times(table, tmp_path):
    gpd = pytest.importorskip("geopandas")
    df, meta = table
    lines = gpd.read_parquet(write_geoparquet(df, tmp_path / "l.geoparquet", meta=meta, geometry="lines"))
    assert len(lines) == 3 and (lines.geometry.geom_type == "LineString").all()
    n = lines.geometry.apply(lambda g: len(g.coords))
    assert (n == lines["times"].apply(len)).all() and (n == lines["samples"]).all()
    import pyarrow as pa
    import pyarrow.parquet as pq

    path = tmp_path / "l.geoparquet"
    assert pq.read_schema(path).field("times").type == pa.list_(pa.timestamp("ns", tz="UTC"))
    first = pd.DatetimeIndex(pq.read_table(path).column("times")[1].as_py())
    np.testing.assert_array_equal(
        first, pd.DatetimeIndex(df["time"][(df["drifter"] == "D01") & (df["segment"] == 1)])
    )
    assert json.loads(pq.read_schema(path).metadata[b"driftproc"])["stage"] == "velocity"


def test_columns_with_any_header_become_valid_variable_names(table, tmp_path):
    xr = pytest.importorskip("xarray")
    df, meta = table
    odd = df.assign(**{"Speed (km/h)": 3.6 * df["speed"], "2nd": 1.0})
    write_netcdf(odd, tmp_path / "odd.nc", meta=meta)
    with xr.open_dataset(tmp_path / "odd.nc") as ds:
        assert ds["Speed_km_h"].attrs["long_name"] == "Speed (km/h)"
        np.testing.assert_array_equal(ds["Speed_km_h"].values, odd["Speed (km/h)"].to_numpy())
        assert "v_2nd" in ds
