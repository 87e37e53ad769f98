"""Export a stage table: CSV, CF/ACDD NetCDF, GeoJSON and GeoParquet.

NetCDF layouts
--------------
Two CF discrete-sampling-geometry layouts of ``featureType = "trajectory"``
(CF 1.11, section 9.3), written by :func:`write_netcdf` with
``scipy.io.netcdf_file`` (NetCDF-3 classic, 64-bit offsets; scipy is already a
dependency and every reader opens the classic format):

``layout="contiguous"`` (default): the *contiguous ragged array* (CF 9.3.3,
H.4.3) of the Global Drifter Program and clouddrift::

    dimensions:  traj = 4 ; obs = 14294 ; drifter_strlen = 3
    int    id(traj)                      cf_role = "trajectory_id"   (0, 1, 2, ...)
    char   drifter(traj, drifter_strlen) standard_name = "platform_id" (the names)
    int    rowsize(traj)                 sample_dimension = "obs"
    double time(obs), lat(obs), lon(obs), easting(obs), u(obs), ...
    int    crs                           grid_mapping_name = "transverse_mercator", crs_wkt

Rows of trajectory ``i`` are ``obs[sum(rowsize[:i]) : sum(rowsize[:i+1])]``.
Open it with ``clouddrift.RaggedArray.from_xarray(ds, "traj", "obs")``.

``layout="incomplete"``: the *incomplete multidimensional array* (CF 9.3.2,
H.4.2), dimensions ``(trajectory, obs)`` padded with ``_FillValue``: the
layout of OpenDrift output that TrajAn's ``ds.traj`` reads directly.

The numeric ``id`` is the trajectory's position in the file; the drifter
names are the fixed-length character variable ``drifter`` (UTF-8 bytes;
xarray gives them as ``|S`` bytes, which Awkward Array accepts, where a
variable-length string would be an object array it refuses).

Variable attributes: ``units`` (UDUNITS), ``long_name`` from the schema, a
``standard_name`` only where the CF Standard Name Table has the quantity
(:data:`STANDARD_NAMES`; ``u``, ``v``, ``ax``, ``ay``, ``hdop`` ... have none,
and none is invented), ACDD ``coverage_content_type``; the QC bit mask
``flag`` carries ``flag_masks``/``flag_meanings`` from
:class:`driftproc.schema.Flag`, ``fix_quality`` ``flag_values`` from
:class:`~driftproc.schema.FixQuality`, the boolean columns ``flag_values = 0, 1``
with two named states.  ``easting``/``northing`` (and ``u``, ``v``, components
along the UTM grid axes) point at the grid-mapping variable ``crs`` (CF
transverse Mercator with ``crs_wkt``, from pyproj).  Global attributes follow
ACDD 1.3: what driftproc knows (title, summary, keywords, extents, time
coverage, history, provenance as JSON in ``driftproc_provenance``) is filled
in; who made the data (``creator_*``, ``publisher_*``, ``institution``,
``project``, ``license``, ``acknowledgment``, ``id``, ``naming_authority``)
only you know: pass them as ``attributes`` (``driftproc export --attr`` or the
``[export.attributes]`` config table).  :data:`USER_ATTRIBUTES` lists them.

GeoJSON
-------
A FeatureCollection with one LineString per drifter segment (WGS84 lon/lat,
RFC 7946).  Properties: ``drifter``, ``segment``, ``start``, ``end``,
``samples``, ``times`` (the ISO 8601 UTC time of every vertex, the same
length as ``coordinates``), ``mean_speed_m_s``/``max_speed_m_s`` over samples
outside the filter's edge zones (the definition of the run summary's columns
of the same name), ``max_speed_all_m_s`` including them, and counts of
interpolated, surfing and edge samples.  Samples without a position (rejected
fixes, unfilled holes) are left out.

GeoParquet
----------
:func:`write_geoparquet` (geopandas, GeoParquet 1.x, CRS EPSG:4326):
``geometry="points"`` keeps every column of every row with a position, one
Point each; ``geometry="lines"`` writes one LineString per segment with the
GeoJSON properties, ``times`` a list of timestamps per vertex.
"""

from __future__ import annotations

import datetime as _dt
import io
import json
import os
import re
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from driftproc import __version__
from driftproc.errors import OutputError
from driftproc.io.stagefile import StageMeta, atomic_write, check_output_path
from driftproc.schema import COLUMNS, FixQuality, Flag

__all__ = [
    "FORMATS",
    "LAYOUTS",
    "STANDARD_NAMES",
    "USER_ATTRIBUTES",
    "export",
    "segment_summaries",
    "to_xarray",
    "write_csv",
    "write_geojson",
    "write_geoparquet",
    "write_netcdf",
]

#: file suffix -> format
FORMATS = {".csv": "csv", ".nc": "netcdf", ".geojson": "geojson", ".json": "geojson",
           ".geoparquet": "geoparquet"}
#: NetCDF layouts: name -> (trajectory dimension, observation dimension)
LAYOUTS = {"contiguous": ("traj", "obs"), "incomplete": ("trajectory", "obs")}

_CF_UNITS = {"m s-1": "m s-1", "m s-2": "m s-2", "degree_north": "degrees_north",
             "degree_east": "degrees_east",
             "degree": "degree", "m": "m", "1": "1"}

#: CF standard names (CF Standard Name Table v93) of the columns that have one.  easting_raw and
#: northing_raw are projection coordinates too, but CF 5.6 allows one variable of each name per
#: grid mapping: the filtered easting/northing have them.  u and v are
#: along the UTM grid axes (not true east/north: the grid convergence is about 0.7 degrees at
#: City Beach) and describe the drifter, not the water: the table has no name for them, nor for
#: accelerations, hdop, satellite counts, the local frame or segment numbers.
STANDARD_NAMES = {
    "time": "time",
    "lat": "latitude",
    "lon": "longitude",
    "alt": "altitude",
    "easting": "projection_x_coordinate",
    "northing": "projection_y_coordinate",
    "sog": "platform_speed_wrt_ground",
    "cog": "platform_course",
    "speed": "platform_speed_wrt_ground",
    "flag": "status_flag",
    "fix_quality": "status_flag",
}
#: columns whose values are along the UTM grid (they carry grid_mapping = "crs")
_ON_GRID = ("easting", "northing", "easting_raw", "northing_raw", "u", "v", "ax", "ay", "u_err", "v_err")
#: ACDD coverage_content_type of columns that are not physical measurements
_COVERAGE = {"time": "coordinate", "lat": "coordinate", "lon": "coordinate", "flag": "qualityInformation",
             "fix_quality": "qualityInformation", "rejected": "qualityInformation",
             "interpolated": "qualityInformation", "surfing": "qualityInformation",
             "edge": "qualityInformation", "hdop": "qualityInformation", "n_sats": "qualityInformation",
             "h_acc": "qualityInformation", "u_err": "qualityInformation", "v_err": "qualityInformation",
             "segment": "auxiliaryInformation"}
#: the two states of the boolean columns (flag_meanings)
_BOOL_MEANINGS = {"rejected": "used rejected", "interpolated": "measured interpolated",
                  "surfing": "not_surfing surfing", "edge": "interior filter_edge_zone"}
#: ACDD 1.3 global attributes (recommended) only the data's owner can give
USER_ATTRIBUTES = ("creator_name", "creator_email", "creator_url", "institution", "project", "license",
                   "acknowledgment", "publisher_name", "publisher_email", "publisher_url", "id",
                   "naming_authority")


def _time_s(df: pd.DataFrame) -> np.ndarray:
    t = df["time"]
    if isinstance(t.dtype, pd.DatetimeTZDtype):
        t = t.dt.tz_convert("UTC").dt.tz_localize(None)
    ns = t.to_numpy(dtype="datetime64[ns]").view(np.int64)
    out = ns / 1e9
    out[ns == np.iinfo(np.int64).min] = np.nan
    return out


def write_csv(df: pd.DataFrame, path, *, overwrite: bool = False) -> Path:
    """Write the table as CSV (times ISO 8601 UTC, floats in their shortest exact form).

    Parameters
    ----------
    df : DataFrame
        Any stage table.
    path : path
        Output ``.csv``.
    overwrite : bool
        Replace an existing file.

    """
    path = check_output_path(path, overwrite)
    out = df.copy()
    if "time" in out.columns:
        out["time"] = out["time"].dt.strftime("%Y-%m-%dT%H:%M:%S.%fZ")

    def _w(f):
        f.write(out.to_csv(index=False, lineterminator="\n").encode())

    return atomic_write(path, _w)


def _lonlat(df: pd.DataFrame, meta: StageMeta | None):
    """lon, lat of every row: the table's columns, else inverse-projected easting/northing."""
    if {"lat", "lon"} <= set(df.columns):
        lat = df["lat"].to_numpy(dtype=float)
        lon = df["lon"].to_numpy(dtype=float)
        if np.isfinite(lat).any():
            return lon, lat
    if meta is None or meta.crs_epsg is None or not {"easting", "northing"} <= set(df.columns):
        raise OutputError("cannot export positions: no lat/lon columns and no CRS to convert "
                          "easting/northing")
    import pyproj

    tr = pyproj.Transformer.from_crs(int(meta.crs_epsg), 4326, always_xy=True)
    lon, lat = tr.transform(df["easting"].to_numpy(dtype=float), df["northing"].to_numpy(dtype=float))
    return np.asarray(lon), np.asarray(lat)


def _usable(df: pd.DataFrame, lon: np.ndarray, lat: np.ndarray) -> np.ndarray:
    """Rows with a position that are used (not rejected, inside a segment)."""
    ok = np.isfinite(lon) & np.isfinite(lat)
    if "rejected" in df.columns:
        ok &= ~df["rejected"].to_numpy(dtype=bool)
    if "segment" in df.columns:
        ok &= df["segment"].to_numpy(dtype=np.int64) >= 0
    return ok


def _segment_runs(df: pd.DataFrame):
    """(start, stop) row ranges of each (drifter, segment) run of a sorted table."""
    seg = df["segment"].to_numpy(dtype=np.int64) if "segment" in df.columns else np.zeros(len(df), np.int64)
    codes = pd.factorize(df["drifter"])[0]
    n = len(df)
    change = np.ones(n, bool)
    if n > 1:
        change[1:] = (codes[1:] != codes[:-1]) | (seg[1:] != seg[:-1])
    starts = np.flatnonzero(change)
    return seg, starts, np.append(starts[1:], n)


def segment_summaries(df: pd.DataFrame, meta: StageMeta | None = None) -> list[dict]:
    """One record per drifter segment: rows, lon/lat and times of its vertices, speeds.

    Speeds follow the run summary's definitions: ``mean_speed_m_s`` and
    ``max_speed_m_s`` over samples with a velocity outside the filter's edge
    zones (``edge`` false), ``max_speed_all_m_s`` over every sample (m/s).

    Parameters
    ----------
    df : DataFrame
        Stage table sorted by (drifter, time).
    meta : StageMeta, optional
        For tables without lat/lon (its CRS converts easting/northing).

    Returns
    -------
    list of dict
        ``rows`` (int array), ``lon``, ``lat`` (deg), ``times`` (DatetimeIndex, UTC)
        and the properties ``drifter``, ``segment``, ``start``, ``end``,
        ``samples``, the speeds and ``<flag>_samples`` counts.  Segments with
        fewer than two usable vertices are left out.

    """
    lon, lat = _lonlat(df, meta)
    ok = _usable(df, lon, lat)
    seg, starts, stops = _segment_runs(df)
    t = pd.DatetimeIndex(df["time"])
    speed = df["speed"].to_numpy(dtype=float) if "speed" in df.columns else None
    edge = df["edge"].to_numpy(dtype=bool) if "edge" in df.columns else np.zeros(len(df), bool)
    flags = {c: df[c].to_numpy(dtype=bool) for c in ("interpolated", "surfing", "edge") if c in df.columns}
    out = []
    for a, b in zip(starts, stops):  # one record per segment (hundreds at most)
        r = np.arange(a, b)[ok[a:b]]
        if r.size < 2:
            continue
        props: dict[str, Any] = {
            "drifter": str(df["drifter"].iloc[a]),
            "segment": int(seg[a]),
            "start": _iso_z(t[r[:1]])[0],
            "end": _iso_z(t[r[-1:]])[0],
            "samples": int(r.size),
        }
        if speed is not None:
            sp = speed[r]
            good = np.isfinite(sp) & ~edge[r]
            props["mean_speed_m_s"] = round(float(np.mean(sp[good])), 4) if good.any() else None
            props["max_speed_m_s"] = round(float(np.max(sp[good])), 4) if good.any() else None
            props["max_speed_all_m_s"] = round(float(np.nanmax(sp)), 4) if np.isfinite(sp).any() else None
        for c, m in flags.items():
            props[f"{c}_samples"] = int(m[r].sum())
        if meta is not None:
            props["stage"] = meta.stage
        out.append({"rows": r, "lon": lon[r], "lat": lat[r], "times": t[r], "properties": props})
    return out


def _iso_z(times: pd.DatetimeIndex) -> list[str]:
    return list(times.tz_convert("UTC").strftime("%Y-%m-%dT%H:%M:%S.%fZ"))


def write_geojson(df: pd.DataFrame, path, *, meta: StageMeta | None = None, overwrite: bool = False) -> Path:
    """Write one GeoJSON LineString per drifter segment (RFC 7946, lon/lat WGS84).

    Each feature's ``properties["times"]`` is the list of its vertices' times
    (ISO 8601 UTC), one per coordinate, for movingpandas and kepler.gl.

    Parameters
    ----------
    df : DataFrame
        Stage table; without ``segment`` each drifter is one line.
    path : path
        Output ``.geojson``.
    meta : StageMeta, optional
        Its payload (CRS, for tables without lat/lon; stage name).
    overwrite : bool
        Replace an existing file.

    """
    path = check_output_path(path, overwrite)
    feats = []
    for s in segment_summaries(df, meta):
        props = dict(s["properties"], times=_iso_z(s["times"]))
        coords = np.column_stack([np.round(s["lon"], 8), np.round(s["lat"], 8)]).tolist()
        feats.append({"type": "Feature", "geometry": {"type": "LineString", "coordinates": coords},
                      "properties": props})
    fc = {"type": "FeatureCollection", "features": feats}
    return atomic_write(path, lambda f: f.write(json.dumps(fc, separators=(",", ":")).encode()))


def write_geoparquet(df: pd.DataFrame, path, *, meta: StageMeta | None = None, geometry: str = "points",
                     overwrite: bool = False) -> Path:
    """Write a GeoParquet file (geopandas; CRS EPSG:4326).

    Parameters
    ----------
    df : DataFrame
        Stage table sorted by (drifter, time).
    path : path
        Output file (``.geoparquet`` or ``.parquet``).
    meta : StageMeta, optional
        Its payload; stored as JSON in the Parquet schema metadata key
        ``driftproc`` next to geopandas' ``geo``.
    geometry : {"points", "lines"}
        ``points``: every row with a position, all columns, one Point each;
        ``lines``: one LineString per segment, the properties of
        :func:`write_geojson`, ``times`` a list of UTC timestamps per vertex.
    overwrite : bool
        Replace an existing file.

    """
    try:
        import geopandas as gpd
        import shapely
    except ImportError:
        raise OutputError("GeoParquet export needs geopandas: pip install 'driftproc[eco]'") from None
    if geometry not in ("points", "lines"):
        raise OutputError(f"geometry must be 'points' or 'lines', not {geometry!r}")
    path = check_output_path(path, overwrite)
    if geometry == "points":
        lon, lat = _lonlat(df, meta)
        keep = np.isfinite(lon) & np.isfinite(lat)
        gdf = gpd.GeoDataFrame(df.loc[keep].reset_index(drop=True),
                               geometry=shapely.points(lon[keep], lat[keep]), crs="EPSG:4326")
    else:
        segs = segment_summaries(df, meta)
        rows = [dict(s["properties"], times=None) for s in segs]
        lines = [shapely.linestrings(np.column_stack([s["lon"], s["lat"]])) for s in segs]
        gdf = gpd.GeoDataFrame(pd.DataFrame(rows), geometry=lines, crs="EPSG:4326")
    import pyarrow.parquet as pq

    buf = io.BytesIO()
    gdf.to_parquet(buf, index=False)  # geopandas writes the GeoParquet "geo" metadata
    table = pq.read_table(io.BytesIO(buf.getvalue()))
    if geometry == "lines":  # per-vertex times as list<timestamp[ns, UTC]> (pandas would drop the zone)
        import pyarrow as pa

        times = pa.array([s["times"].as_unit("ns").asi8.tolist() for s in segs],
                         type=pa.list_(pa.timestamp("ns", tz="UTC")))
        table = table.set_column(table.schema.get_field_index("times"), "times", times)
    md = dict(table.schema.metadata or {})
    if meta is not None:  # provenance next to "geo", as in stage files
        md[b"driftproc"] = json.dumps(meta.to_json(), default=str).encode()
    table = table.replace_schema_metadata(md)
    return atomic_write(path, lambda f: pq.write_table(table, f))


# ----------------------------------------------------------------------------- NetCDF
def _att(v):
    """An attribute value typed for scipy's writer (it would store Python floats as float32)."""
    if isinstance(v, str):
        return v.encode()
    if isinstance(v, bool | np.bool_):
        return np.int8(v)
    if isinstance(v, np.generic | np.ndarray):
        return v
    if isinstance(v, float):
        return np.float64(v)
    if isinstance(v, int):
        return np.int32(v)
    if isinstance(v, list | tuple):
        return np.asarray(v)
    return v


def _nc_data(arr: np.ndarray):
    """(values as a NetCDF-3 type, kind): kind ``b`` for booleans, ``u`` for uint32 bit masks."""
    k = arr.dtype.kind
    if k == "b":
        return arr.astype(np.int8), "b"
    if k == "f":
        return arr.astype(np.float64 if arr.dtype.itemsize > 4 else np.float32), "f"
    if k == "u":
        if arr.dtype.itemsize == 4:
            return arr.astype(np.uint32).view(np.int32), "u"
        return arr.astype(np.int32), "u"
    if k == "i":
        size = arr.dtype.itemsize
        return arr.astype(np.int32 if size > 2 else (np.int16 if size == 2 else np.int8)), "i"
    return None, None


def _nc_name(column: str, taken: set) -> str:
    """A NetCDF/CF variable name for a column: letters, digits, underscores, starting with a letter.

    Extra columns of CSV logs keep the file's header (``Speed (km/h)``); the
    original name stays in ``long_name``.

    >>> _nc_name("Speed (km/h)", set())
    'Speed_km_h'
    >>> _nc_name("2nd", set())
    'v_2nd'
    """
    name = re.sub(r"[^A-Za-z0-9_]+", "_", column).strip("_") or "v"
    if not name[0].isalpha():
        name = "v_" + name
    base, k = name, 1
    while name in taken:
        k += 1
        name = f"{base}_{k}"
    return name


#: NetCDF default fill values (netcdf.h) for padding integer variables
_INT_FILL = {np.dtype(np.int8): np.int8(-127), np.dtype(np.int16): np.int16(-32767),
             np.dtype(np.int32): np.int32(-2147483647)}


def _grid_mapping_attrs(epsg: int) -> dict:
    import pyproj

    return pyproj.CRS.from_epsg(int(epsg)).to_cf()


def _iso_duration(seconds: float) -> str:
    s = round(seconds)
    d, s = divmod(s, 86400)
    h, s = divmod(s, 3600)
    m, s = divmod(s, 60)
    out = "P" + (f"{d}D" if d else "") + "T" + (f"{h}H" if h else "") + (f"{m}M" if m else "") + f"{s}S"
    return out


def _global_attrs(df: pd.DataFrame, meta: StageMeta | None, names: list[str], lon, lat, t_s) -> dict:
    ok = np.isfinite(lon) & np.isfinite(lat)
    tt = t_s[np.isfinite(t_s)]
    stages = [r.get("stage", "?") for r in meta.history] if meta is not None else []
    params = {r.get("stage"): r.get("parameters", {}) for r in meta.history} if meta is not None else {}
    filt = params.get("filter", {})
    n = len(names)
    summary = (f"Positions{' and velocities' if 'u' in df.columns else ''} of {n} GPS drifter(s) in the surf "
               f"zone, processed by driftproc ({' -> '.join(stages) or 'unknown stages'}) after Johnson & "
               "Pattiaratchi (2004): QC of the raw fixes, short gaps filled, surfing events rejected")
    if filt:
        summary += (f", positions low-pass filtered (Butterworth, cutoff {filt.get('cutoff_hz', '?')} Hz, "
                    "zero phase)")
    if "u" in df.columns:
        summary += ", velocities by differences of the filtered positions"
    summary += ". u and v are components along the UTM grid axes."
    g: dict[str, Any] = {
        "Conventions": "CF-1.11, ACDD-1.3",
        "featureType": "trajectory",
        "cdm_data_type": "Trajectory",
        "title": f"Surf-zone GPS drifter trajectories ({n} drifter(s))",
        "summary": summary,
        "keywords": "surf zone, GPS drifter, Lagrangian drifter, nearshore currents, rip currents, "
                    "drifter velocity",
        "standard_name_vocabulary": "CF Standard Name Table v93",
        "source": "GPS drifter logs processed by driftproc " + __version__,
        "references": "Johnson, D. and Pattiaratchi, C. (2004), Application, modelling and validation of "
                      "surfzone drifters, Coastal Engineering 51, 455-471",
        "processing_level": f"driftproc stage '{meta.stage if meta is not None else 'unknown'}': "
                            + ", ".join(stages),
        "product_version": __version__,
        "date_created": _dt.datetime.now(_dt.UTC).strftime("%Y-%m-%dT%H:%M:%SZ"),
        "comment": "QC reasons are the bits of `flag` (flag_masks/flag_meanings); rows with rejected = 1 "
                   "are not used downstream; velocities within the filter's settling time of a segment end "
                   "have edge = 1.",
        "geospatial_vertical_units": "m",
        "geospatial_vertical_positive": "up",
    }
    alt = df["alt"].to_numpy(dtype=float) if "alt" in df.columns else np.empty(0)
    if np.isfinite(alt).any():  # the receiver's antenna altitude above the geoid (GGA)
        g.update(geospatial_vertical_min=float(np.nanmin(alt)), geospatial_vertical_max=float(np.nanmax(alt)),
                 geospatial_bounds_vertical_crs="EPSG:5773")
    else:  # drifters float at the sea surface
        g.update(geospatial_vertical_min=0.0, geospatial_vertical_max=0.0,
                 geospatial_bounds_vertical_crs="EPSG:5829")
    if ok.any():
        la0, la1 = float(np.min(lat[ok])), float(np.max(lat[ok]))
        lo0, lo1 = float(np.min(lon[ok])), float(np.max(lon[ok]))
        g.update(geospatial_lat_min=la0, geospatial_lat_max=la1, geospatial_lon_min=lo0,
                 geospatial_lon_max=lo1, geospatial_lat_units="degrees_north",
                 geospatial_lon_units="degrees_east", geospatial_bounds_crs="EPSG:4326",
                 geospatial_bounds=(f"POLYGON (({la0:.7f} {lo0:.7f}, {la1:.7f} {lo0:.7f}, "
                                    f"{la1:.7f} {lo1:.7f}, {la0:.7f} {lo1:.7f}, {la0:.7f} {lo0:.7f}))"))
    if tt.size:
        t0, t1 = float(tt.min()), float(tt.max())

        def iso(s):
            return _dt.datetime.fromtimestamp(s, _dt.UTC).strftime("%Y-%m-%dT%H:%M:%SZ")

        g.update(time_coverage_start=iso(t0), time_coverage_end=iso(t1),
                 time_coverage_duration=_iso_duration(t1 - t0))
        dt = np.diff(t_s)
        dt = dt[np.isfinite(dt) & (dt > 0)]
        if dt.size:
            g["time_coverage_resolution"] = _iso_duration(float(np.median(dt)))
    if meta is not None:
        g["history"] = "; ".join(f"{r.get('time', '?')} driftproc {r.get('stage', '?')}"
                                 for r in meta.history)
        g["driftproc_stage"] = meta.stage
        g["driftproc_provenance"] = json.dumps(meta.to_json(), separators=(",", ":"), default=str)
        if meta.crs_epsg is not None:
            g["crs_epsg"] = int(meta.crs_epsg)
        if meta.frame:
            for k, v in meta.frame.items():
                if isinstance(v, int | float):
                    g[f"local_frame_{k}"] = float(v)
    return g


def _dataset_spec(df: pd.DataFrame, meta: StageMeta | None, layout: str, attributes: dict | None):
    """The file's contents, independent of the writer: (dims, [(name, dims, values, attrs)], globals)."""
    if layout not in LAYOUTS:
        raise OutputError(f"unknown NetCDF layout {layout!r}; use {' or '.join(LAYOUTS)}")
    if len(df) == 0:
        raise OutputError("nothing to export (empty table)")
    codes, names_idx = pd.factorize(df["drifter"], sort=False)
    if np.count_nonzero(np.r_[True, np.diff(codes) != 0]) != len(names_idx):  # one block per drifter
        raise OutputError("cannot write a trajectory file: rows of a drifter are not contiguous")
    names = [str(x) for x in names_idx]
    ntraj = len(names)
    rowsize = np.bincount(codes, minlength=ntraj).astype(np.int32)
    tdim, odim = LAYOUTS[layout]
    nobs = len(df) if layout == "contiguous" else int(rowsize.max())
    obs_dims = (odim,) if layout == "contiguous" else (tdim, odim)
    start = np.r_[0, np.cumsum(rowsize)[:-1]]
    pos = np.arange(len(df)) - start[codes]  # position of each row within its trajectory

    def shape(values, fill):
        if layout == "contiguous":
            return values
        out = np.full((ntraj, nobs), fill, dtype=values.dtype)
        out[codes, pos] = values
        return out

    enc = [s.encode() for s in names]
    strlen = max(1, max(len(b) for b in enc))
    units = dict(meta.columns) if meta is not None and meta.columns else {}
    epsg = meta.crs_epsg if meta is not None else None
    gm = epsg is not None
    dims = {tdim: ntraj, odim: nobs, "drifter_strlen": strlen}
    var: list[tuple[str, tuple, np.ndarray, dict]] = []
    var.append(("id", (tdim,), np.arange(ntraj, dtype=np.int32),
                {"cf_role": "trajectory_id", "long_name": "trajectory number (position in this file)",
                 "comment": "the drifter's name is in `drifter`"}))
    chars = np.frombuffer(b"".join(b.ljust(strlen, b"\0") for b in enc), dtype="S1").reshape(ntraj, strlen)
    var.append(("drifter", (tdim, "drifter_strlen"), chars,
                {"standard_name": "platform_id", "long_name": "drifter identifier",
                 "comment": "UTF-8; the file stem of the log unless mapped in the config"}))
    if layout == "contiguous":
        var.append(("rowsize", (tdim,), rowsize,
                    {"long_name": "number of observations of each trajectory", "sample_dimension": odim}))
    t_s = _time_s(df)
    var.append(("time", obs_dims, shape(t_s, np.nan),
                {"standard_name": "time", "long_name": "time of the fix (UTC)",
                 "units": "seconds since 1970-01-01T00:00:00Z", "calendar": "standard",
                 "units_metadata": "leap_seconds: none", "axis": "T", "_FillValue": np.float64(np.nan),
                 "coverage_content_type": "coordinate"}))
    if {"lat", "lon"} <= set(df.columns) or gm:
        lon, lat = _lonlat(df, meta)
    else:
        lon = lat = np.full(len(df), np.nan)
    coords = "time lat lon" if "lat" in df.columns else "time"
    for c in df.columns:
        if c in ("drifter", "time"):
            continue
        arr, kind = _nc_data(df[c].to_numpy())
        if arr is None:
            continue  # strings (source file name): in the provenance instead
        col = COLUMNS.get(c)
        a: dict[str, Any] = {"long_name": col.description if col else c}
        u = units.get(c, col.unit if col else "")
        if kind == "b":
            a.update(flag_values=np.array([0, 1], np.int8), flag_meanings=_BOOL_MEANINGS.get(c, "false true"))
        elif c == "flag":
            bits = list(Flag)
            a.update(flag_masks=np.array([int(f) for f in bits], np.uint32).view(np.int32),
                     flag_meanings=" ".join(str(f.name) for f in bits),
                     comment="QC bit mask (uint32 bits stored as int32); several reasons may be set")
        elif c == "fix_quality":
            a.update(flag_values=np.array([q.value for q in FixQuality], np.int8),
                     flag_meanings=" ".join(q.name.lower() for q in FixQuality))
        elif u and u != "UTC":
            a["units"] = _CF_UNITS.get(u, u)
        elif c == "segment":
            a["units"] = "1"
            a["comment"] = "-1: the sample is in no segment"
        if c in STANDARD_NAMES:
            a["standard_name"] = STANDARD_NAMES[c]
        if c == "alt":
            a["positive"] = "up"
        a["coverage_content_type"] = _COVERAGE.get(c, "physicalMeasurement")
        if gm and c in _ON_GRID:
            a["grid_mapping"] = "crs"
        if c in ("u", "v", "ax", "ay"):
            axis = "x (grid east)" if c in ("u", "ax") else "y (grid north)"
            a["comment"] = f"component along the UTM grid {axis} axis"
        if c in ("x", "y", "x_raw", "y_raw", "u_cross", "u_long") and meta is not None and meta.frame:
            f = meta.frame
            a["comment"] = (f"local shore-aligned frame: origin {f.get('origin_lat')}, "
                            f"{f.get('origin_lon')}; x along bearing {f.get('shore_normal_deg')} deg "
                            "(onshore), y 90 deg anticlockwise")
        if c not in ("lat", "lon"):
            a["coordinates"] = coords
        if c in ("lat", "lon", "easting", "northing") and "flag" in df.columns:
            a["ancillary_variables"] = "flag rejected" if "rejected" in df.columns else "flag"
        fill = np.nan if kind == "f" else _INT_FILL.get(arr.dtype, np.int32(-2147483647))
        if kind == "f":
            a["_FillValue"] = arr.dtype.type(np.nan)
        elif layout == "incomplete":
            a["_FillValue"] = fill
        name = _nc_name(str(c), {v[0] for v in var} | set(df.columns) - {c})
        var.append((name, obs_dims, shape(arr, fill), a))
    if epsg is not None:
        # one (ignored) value per trajectory rather than a scalar: clouddrift's RaggedArray.from_xarray
        # takes len() of every variable, which a scalar does not have (CF 5.6 ignores the values)
        var.append(("crs", (tdim,), np.zeros(ntraj, np.int32),
                    {"long_name": "coordinate reference system of easting, northing (UTM)",
                     "coverage_content_type": "referenceInformation", "units": "1",
                     "comment": "grid mapping (CF 5.6): its values are ignored; one per trajectory because "
                                "clouddrift's RaggedArray.from_xarray takes len() of every variable",
                     **_grid_mapping_attrs(int(epsg))}))
    g = _global_attrs(df, meta, names, lon, lat, t_s)
    for k, v in (attributes or {}).items():
        g[str(k)] = v
    return dims, var, g


def write_netcdf(df: pd.DataFrame, path, *, meta: StageMeta | None = None, layout: str = "contiguous",
                 attributes: dict | None = None, overwrite: bool = False) -> Path:
    """Write a CF-1.11 / ACDD-1.3 trajectory file (NetCDF-3 classic).

    Parameters
    ----------
    df : DataFrame
        Stage table sorted by (drifter, time).
    path : path
        Output ``.nc``.
    meta : StageMeta, optional
        Its provenance payload, stored as the global attribute
        ``driftproc_provenance`` (JSON) and summarised in ``history``; its CRS
        gives the grid-mapping variable ``crs``.
    layout : {"contiguous", "incomplete"}
        The CF layout: contiguous ragged array (clouddrift, GDP) or
        incomplete multidimensional array (TrajAn, OpenDrift).  See the
        module docstring.
    attributes : dict, optional
        Global attributes to add or override (ACDD ``creator_name``,
        ``license``, ...; see :data:`USER_ATTRIBUTES`).
    overwrite : bool
        Replace an existing file.

    """
    from scipy.io import netcdf_file

    path = check_output_path(path, overwrite)
    try:
        dims, var, g = _dataset_spec(df, meta, layout, attributes)
    except OutputError as e:
        raise OutputError(f"{path}: {e}") from None
    buf = io.BytesIO()
    nc = netcdf_file(buf, "w", version=2)
    try:  # build the file in memory, then write it atomically
        for d, n in dims.items():
            nc.createDimension(d, n)
        for name, vdims, values, attrs in var:
            typ = "c" if values.dtype.kind == "S" else values.dtype
            v = nc.createVariable(name, typ, vdims)
            v[...] = values
            for k, val in attrs.items():
                setattr(v, k, _att(val))
        for k, val in g.items():
            setattr(nc, k, _att(val))
        nc.flush()
        data = buf.getvalue()
    finally:
        nc.close()
    return atomic_write(path, lambda f: f.write(data))


def to_xarray(data, meta: StageMeta | None = None, *, layout: str = "contiguous",
              attributes: dict | None = None):
    """The NetCDF export as an :class:`xarray.Dataset`, decoded as ``xarray.open_dataset`` would.

    Parameters
    ----------
    data : DataFrame or path
        A stage table, or a stage file (then ``meta`` is read from it).
    meta : StageMeta, optional
        The table's payload (CRS, frame, provenance).
    layout : {"contiguous", "incomplete"}
        See :func:`write_netcdf`.
    attributes : dict, optional
        Extra global attributes.

    Returns
    -------
    xarray.Dataset
        The same variables and attributes as the file :func:`write_netcdf`
        writes; ``time`` decoded to ``datetime64``.

    """
    import xarray as xr

    if not isinstance(data, pd.DataFrame):
        from driftproc.io.stagefile import read_stage

        data, meta = read_stage(data)
    _, var, g = _dataset_spec(data, meta, layout, attributes)
    raw = xr.Dataset(attrs=dict(g))
    for name, vdims, values, attrs in var:
        raw[name] = xr.Variable(vdims, values, attrs=dict(attrs))
    return xr.decode_cf(raw)


def export(df: pd.DataFrame, path, *, meta: StageMeta | None = None, fmt: str | None = None,
           overwrite: bool = False, layout: str = "contiguous", geometry: str | None = None,
           attributes: dict | None = None) -> Path:
    """Export a stage table, the format chosen by ``fmt`` or the file suffix.

    Parameters
    ----------
    df : DataFrame
        Stage table.
    path : path
        ``.csv``, ``.nc``, ``.geojson`` (``.json``) or ``.geoparquet``.
    meta : StageMeta, optional
        The table's payload (CRS, frame, provenance).
    fmt : {"csv", "netcdf", "geojson", "geoparquet"}, optional
        Format (default: from the suffix).
    overwrite : bool
        Replace an existing file.
    layout : {"contiguous", "incomplete"}
        NetCDF layout.
    geometry : {"points", "lines"}, optional
        GeoParquet geometry (default points).
    attributes : dict, optional
        NetCDF global attributes.

    """
    path = Path(os.fspath(path))
    fmt = fmt or FORMATS.get(path.suffix.lower())
    if fmt == "csv":
        return write_csv(df, path, overwrite=overwrite)
    if fmt in ("netcdf", "nc"):
        return write_netcdf(df, path, meta=meta, overwrite=overwrite, layout=layout, attributes=attributes)
    if fmt == "geojson":
        return write_geojson(df, path, meta=meta, overwrite=overwrite)
    if fmt == "geoparquet":
        return write_geoparquet(df, path, meta=meta, geometry=geometry or "points", overwrite=overwrite)
    raise OutputError(f"{path}: unknown export format; use a .csv, .nc, .geojson or .geoparquet file name")
