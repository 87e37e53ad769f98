"""Map projection: WGS84 latitude/longitude to UTM (pyproj), zone choice.

The zone of a deployment is chosen once, from the median position of its
accepted fixes, and held for every fix of the deployment even where a track
crosses a zone edge (a velocity must not jump by a zone change).  The Norway
(32V) and Svalbard (31X-37X) exceptions of the UTM standard are honoured.
"""

from __future__ import annotations

import functools

import numpy as np

__all__ = ["utm_zone", "utm_epsg", "project", "unproject", "quantisation_m", "meridional_radius_m",
           "prime_vertical_radius_m", "WGS84_A_M", "WGS84_F"]


def utm_zone(lat: float, lon: float) -> int:
    """UTM zone number (1-60) of one position, with the Norway/Svalbard exceptions.

    >>> utm_zone(-31.95, 115.76)
    50
    >>> utm_zone(60.0, 5.0)   # Norway exception: 32V
    32
    """
    if not (np.isfinite(lat) and np.isfinite(lon)):
        raise ValueError("cannot choose a UTM zone without a finite position")
    lon = ((float(lon) + 180.0) % 360.0) - 180.0
    zone = int((lon + 180.0) // 6.0) + 1
    zone = min(max(zone, 1), 60)
    if 56.0 <= lat < 64.0 and 3.0 <= lon < 12.0:
        zone = 32
    if 72.0 <= lat < 84.0 and 0.0 <= lon < 42.0:
        if lon < 9.0:
            zone = 31
        elif lon < 21.0:
            zone = 33
        elif lon < 33.0:
            zone = 35
        else:
            zone = 37
    return zone


def utm_epsg(lat: float, lon: float) -> int:
    """EPSG code of the WGS84 UTM zone of a position: 326zz north, 327zz south.

    >>> utm_epsg(-31.95, 115.76)
    32750
    """
    return (32600 if lat >= 0 else 32700) + utm_zone(lat, lon)


@functools.lru_cache(maxsize=32)
def _transformer(epsg: int, inverse: bool = False):
    import pyproj

    if inverse:
        return pyproj.Transformer.from_crs(int(epsg), 4326, always_xy=True)
    return pyproj.Transformer.from_crs(4326, int(epsg), always_xy=True)


def project(lat, lon, epsg: int):
    """Latitude/longitude (degrees) -> (easting, northing) in metres, vectorised.

    NaN in, NaN out.
    """
    lat = np.asarray(lat, dtype=np.float64)
    lon = np.asarray(lon, dtype=np.float64)
    if lat.size >= 200_000:
        # PROJ releases the GIL: two halves on two threads, each with its own
        # transformer (measured 0.23 s -> 0.12 s per 1e6 points on 2 cores)
        from concurrent.futures import ThreadPoolExecutor

        import pyproj

        h = lat.size // 2
        parts = [(lon[:h], lat[:h]), (lon[h:], lat[h:])]

        def _run(xy):
            tr = pyproj.Transformer.from_crs(4326, int(epsg), always_xy=True)
            return tr.transform(*xy)

        with ThreadPoolExecutor(2) as ex:
            (e1, n1), (e2, n2) = ex.map(_run, parts)
        e = np.concatenate([np.asarray(e1), np.asarray(e2)])
        n = np.concatenate([np.asarray(n1), np.asarray(n2)])
    else:
        e, n = _transformer(int(epsg)).transform(lon, lat)
        e = np.asarray(e, dtype=np.float64)
        n = np.asarray(n, dtype=np.float64)
    bad = ~(np.isfinite(lat) & np.isfinite(lon))
    if bad.any():
        e = np.where(bad, np.nan, e)
        n = np.where(bad, np.nan, n)
    return e, n


def unproject(easting, northing, epsg: int):
    """(easting, northing) in metres -> (lat, lon) in degrees."""
    lon, lat = _transformer(int(epsg), True).transform(
        np.asarray(easting, dtype=np.float64), np.asarray(northing, dtype=np.float64)
    )
    return np.asarray(lat), np.asarray(lon)


#: WGS84 semi-major axis (m)
WGS84_A_M = 6378137.0
#: WGS84 flattening
WGS84_F = 1.0 / 298.257223563
_E2 = WGS84_F * (2.0 - WGS84_F)


def meridional_radius_m(lat_deg):
    """WGS84 meridional radius of curvature ``M = a (1 - e^2) / (1 - e^2 sin^2 phi)^(3/2)`` (m).

    >>> round(float(meridional_radius_m(0.0)), 1)
    6335439.3
    """
    s = np.sin(np.radians(np.asarray(lat_deg, dtype=float)))
    return WGS84_A_M * (1.0 - _E2) / (1.0 - _E2 * s * s) ** 1.5


def prime_vertical_radius_m(lat_deg):
    """WGS84 prime-vertical radius of curvature ``N = a / sqrt(1 - e^2 sin^2 phi)`` (m).

    >>> float(prime_vertical_radius_m(0.0))
    6378137.0
    """
    s = np.sin(np.radians(np.asarray(lat_deg, dtype=float)))
    return WGS84_A_M / np.sqrt(1.0 - _E2 * s * s)


def quantisation_m(lat_deg: float, *, resolution_arcmin: float = 1e-4) -> tuple[float, float]:
    """Ground size of one datalogger step in latitude and longitude (paper section 4).

    ``dq_east = N(phi) cos(phi) dlambda``, ``dq_north = M(phi) dphi``, with
    ``dphi = dlambda = resolution_arcmin / 60`` degrees in radians and ``M``,
    ``N`` the WGS84 meridional and prime-vertical radii (checked against
    pyproj's geodesic distances in the tests).

    Parameters
    ----------
    lat_deg : float
        Latitude (degrees north).
    resolution_arcmin : float
        Logged resolution (minutes of arc); the paper's logger keeps 0.0001'.

    Returns
    -------
    (float, float)
        Easting and northing quantum (m).

    Examples
    --------
    At 32 S one 0.0001' step is 0.1575 m of easting and 0.1848 m of northing.
    The paper's "approximately 0.16 m ... and 0.19 m" (section 4) is the
    nautical-mile rule (0.0001' of latitude = 0.1852 m) rounded up; 0.18 and
    0.185 are the same 0.1848 m at two and three decimals.

    >>> [round(q, 4) for q in quantisation_m(-32.0)]
    [0.1575, 0.1848]
    """
    if not np.isfinite(lat_deg) or abs(lat_deg) > 90:
        raise ValueError(f"lat_deg must be a latitude in [-90, 90], got {lat_deg!r}")
    if not (np.isfinite(resolution_arcmin) and resolution_arcmin > 0):
        raise ValueError(f"resolution_arcmin must be positive, got {resolution_arcmin!r}")
    dang = np.radians(resolution_arcmin / 60.0)
    east = float(prime_vertical_radius_m(lat_deg) * np.cos(np.radians(lat_deg)) * dang)
    north = float(meridional_radius_m(lat_deg) * dang)
    return east, north
