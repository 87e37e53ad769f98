"""Binned Eulerian mean velocity from drifter velocities (``driftproc grid``).

Each usable velocity sample (finite ``u``, ``v``; not surfing) is put in a square
bin of side ``bin_m`` whose edges lie at integer multiples of ``bin_m`` in UTM
easting/northing (``frame="utm"``) or in the shore frame (``frame="local"``: x
cross-shore positive onshore, y longshore; see :mod:`driftproc.stages.frame`).

Visits and time windows
-----------------------
A *visit* is one pass of one drifter through a bin: a maximal run of its
consecutive usable samples in that bin within one segment.  Inside a visit the
samples are averaged over time windows of ``window_s`` (Lilly & Perez-Brunius
2021, ESSD 13:645: averaging unevenly sampled drifters sample by sample weights
each by its sampling rate and biases the bin), giving window means ``u_w``.
With ``n_i`` windows in visit ``i`` and visit mean ``m_i`` (mean of its windows)::

    U = sum_i n_i m_i / sum_i n_i                      (bin mean = mean of all windows)
    SEM(U)^2 = N/(N-1) * sum_i n_i^2 (m_i - U)^2 / (sum_i n_i)^2

(``N`` visits): the cluster-robust standard error of a ratio mean with the visits
as independent units (Cochran 1977, Sampling Techniques, ch. 6), because
samples of one pass are strongly correlated but passes are not.  It reduces to
``std(m_i)/sqrt(N)`` when every visit has one window.  ``window_s=None`` weights
every sample equally (the biased estimate, for comparison).

``u_std``, ``v_std`` are the standard deviations of the samples in a bin (ddof 1);
``n_samples`` counts samples.  A bin is masked when it has fewer than
``min_visits`` visits.  Vorticity and divergence of the mean field are centred
differences over the two neighbours (``zeta = dV/dX - dU/dY``,
``delta = dU/dX + dV/dY``, 1/s), where both neighbours along each axis are
unmasked; elsewhere NaN.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pandas as pd

from driftproc.errors import SchemaError

__all__ = ["GridResult", "grid_from_velocity", "grid_netcdf_bytes", "track_arrays", "TrackArrays", "MAX_BINS"]

log = logging.getLogger(__name__)

#: refuse grids with more bins than this (a tiny --bin-m over a large area)
MAX_BINS = 4_000_000
_NS = 1_000_000_000


@dataclass
class TrackArrays:
    """Per-sample arrays of a velocity table in one frame (shared by grid, dispersion, exits).

    ``X``, ``Y`` positions (m) and ``U``, ``V`` velocity components (m/s) in the
    chosen frame; ``t`` time (s since the first sample); ``code`` drifter index
    into ``names``; ``segment``; ``ok`` usable velocity samples; ``pos_ok``
    samples with a finite position.
    """

    frame: str
    components: tuple[str, str]
    coords: tuple[str, str]
    names: list[str]
    code: np.ndarray
    t: np.ndarray
    t0: pd.Timestamp | None
    X: np.ndarray
    Y: np.ndarray
    U: np.ndarray
    V: np.ndarray
    segment: np.ndarray
    ok: np.ndarray
    pos_ok: np.ndarray
    dt_s: float
    edge: np.ndarray | None = None


def _local_frame_params(local_frame: dict | None) -> tuple[float, float, float] | None:
    if not local_frame:
        return None
    try:
        return (float(local_frame["origin_easting"]), float(local_frame["origin_northing"]),
                float(local_frame["shore_normal_deg"]))
    except (KeyError, TypeError, ValueError):
        return None


def track_arrays(df: pd.DataFrame, *, frame: str = "utm", local_frame: dict | None = None,
                 drop_surfing: bool = True, drop_edge: bool = False, what: str = "analysis") -> TrackArrays:
    """Positions and velocities of a velocity-stage table in the UTM or the shore frame.

    Parameters
    ----------
    df : DataFrame
        Velocity-stage table (``drifter``, ``time``, ``easting``, ``northing``, ``u``, ``v``;
        optional ``x``, ``y``, ``u_cross``, ``u_long``, ``segment``, ``surfing``, ``edge``).
    frame : {"utm", "local", "auto"}
        ``utm``: easting/northing and u/v; ``local``: x/y and u_cross/u_long (or
        computed from ``local_frame``); ``auto``: local when available.
    local_frame : dict, optional
        The stage file's ``meta.frame`` (``origin_easting``, ``origin_northing``,
        ``shore_normal_deg``), used when the table lacks the local columns.
    drop_surfing, drop_edge : bool
        Leave samples flagged ``surfing`` out of ``ok``, and ``edge`` out of ``ok`` and ``pos_ok``.

    Raises
    ------
    SchemaError
        Columns missing (e.g. no velocities: run ``driftproc velocity``) or no
        local frame for ``frame="local"``.
    """
    if frame not in ("utm", "local", "auto"):
        raise ValueError(f"frame must be 'utm', 'local' or 'auto', got {frame!r}")
    need = ["drifter", "time", "easting", "northing", "u", "v"]
    missing = [c for c in need if c not in df.columns]
    if missing:
        hint = "; run `driftproc velocity` first" if set(missing) & {"u", "v"} else ""
        raise SchemaError(f"{what} input has no column(s) {', '.join(missing)}{hint}")
    fp = _local_frame_params(local_frame)
    has_local = ({"x", "y"} <= set(df.columns) or fp is not None)
    if frame == "auto":
        frame = "local" if has_local else "utm"
    if frame == "local" and not has_local:
        raise SchemaError(
            f"{what}: no local shore frame in this file (give [ingest.frame] origin_lat, origin_lon, "
            "shore_normal_deg when ingesting), or use --frame utm")
    e = df["easting"].to_numpy(dtype=float)
    n = df["northing"].to_numpy(dtype=float)
    u = df["u"].to_numpy(dtype=float)
    v = df["v"].to_numpy(dtype=float)
    if frame == "utm":
        X, Y, U, V = e, n, u, v
        comps, coords = ("easting", "northing"), ("easting", "northing")
    else:
        from driftproc.stages.frame import to_local, velocity_to_local

        if {"x", "y"} <= set(df.columns):
            X = df["x"].to_numpy(dtype=float)
            Y = df["y"].to_numpy(dtype=float)
        else:
            assert fp is not None
            X, Y = to_local(e, n, origin_e=fp[0], origin_n=fp[1], shore_normal_deg=fp[2])
        if {"u_cross", "u_long"} <= set(df.columns):
            U = df["u_cross"].to_numpy(dtype=float)
            V = df["u_long"].to_numpy(dtype=float)
        elif fp is not None:
            U, V = velocity_to_local(u, v, shore_normal_deg=fp[2])
        else:
            raise SchemaError(f"{what}: the table has x, y but no u_cross/u_long and no frame bearing")
        comps, coords = ("cross_shore", "longshore"), ("x", "y")
    codes, names = pd.factorize(df["drifter"], sort=False)
    tt = pd.to_datetime(df["time"], utc=True)
    t_ns = tt.to_numpy(dtype="datetime64[ns]").view(np.int64)
    order_ok = True
    if len(df) > 1:
        same = codes[1:] == codes[:-1]
        order_ok = bool(np.all(np.diff(t_ns)[same] > 0)) and np.count_nonzero(
            np.r_[True, ~same]) == len(names)
    if not order_ok:
        raise SchemaError(f"{what} input is not sorted by (drifter, time) with one block per drifter")
    tmin = int(t_ns.min()) if len(df) else 0
    t0 = pd.Timestamp(tmin, tz="UTC") if len(df) else None
    t = (t_ns - tmin) / _NS
    seg = df["segment"].to_numpy(dtype=np.int64) if "segment" in df.columns else np.zeros(len(df), np.int64)
    pos_ok = np.isfinite(X) & np.isfinite(Y) & (seg >= 0)
    ok = pos_ok & np.isfinite(U) & np.isfinite(V)
    if drop_surfing and "surfing" in df.columns:
        ok &= ~df["surfing"].to_numpy(dtype=bool)
    edge = df["edge"].to_numpy(dtype=bool) if "edge" in df.columns else None
    if drop_edge and edge is not None:
        ok &= ~edge
        pos_ok &= ~edge
    if "rejected" in df.columns:
        rej = df["rejected"].to_numpy(dtype=bool)
        ok &= ~rej
        pos_ok &= ~rej
    same = codes[1:] == codes[:-1] if len(df) > 1 else np.zeros(0, bool)
    d = np.diff(t)[same]
    dt_s = float(np.median(d)) if d.size else 1.0
    return TrackArrays(frame=frame, components=comps, coords=coords, names=[str(x) for x in names],
                       code=codes.astype(np.int64), t=t, t0=t0, X=X, Y=Y, U=U, V=V, segment=seg, ok=ok,
                       pos_ok=pos_ok, dt_s=dt_s, edge=edge)


@dataclass
class GridResult:
    """A binned mean-velocity field (arrays of shape ``(ny, nx)``, row = second coordinate).

    Attributes
    ----------
    frame : {"utm", "local"}
    coords : tuple of str
        Names of the coordinates, ``("easting", "northing")`` or ``("x", "y")``.
    x, y : ndarray
        Bin centres along the first and second coordinate (m).
    u_mean, v_mean, u_std, v_std, u_sem, v_sem : ndarray
        Mean velocity components (m/s; east/north or cross-shore/longshore), sample
        standard deviations and visit-based standard errors (m/s).
    n_samples, n_visits : ndarray of int
    mask : ndarray of bool
        True where the bin has fewer than ``min_visits`` visits (or none).
    vorticity, divergence : ndarray
        Of the mean field (1/s), NaN without unmasked neighbours.
    summary : dict
        Overall figures (``grid.json``).
    parameters : dict
    """

    frame: str
    coords: tuple[str, str]
    x: np.ndarray
    y: np.ndarray
    u_mean: np.ndarray
    v_mean: np.ndarray
    u_std: np.ndarray
    v_std: np.ndarray
    u_sem: np.ndarray
    v_sem: np.ndarray
    n_samples: np.ndarray
    n_visits: np.ndarray
    mask: np.ndarray
    vorticity: np.ndarray
    divergence: np.ndarray
    summary: dict = field(default_factory=dict)
    parameters: dict = field(default_factory=dict)
    warnings: list = field(default_factory=list)

    VARIABLES = ("u_mean", "v_mean", "u_std", "v_std", "u_sem", "v_sem", "n_samples", "n_visits", "mask",
                 "vorticity", "divergence")

    def to_xarray(self):
        """The grid as an :class:`xarray.Dataset` (needs xarray)."""
        import xarray as xr

        cx, cy = self.coords
        data = {k: ((cy, cx), getattr(self, k)) for k in self.VARIABLES}
        return xr.Dataset(data, coords={cx: self.x, cy: self.y}, attrs={"frame": self.frame})


def _bin_codes(X, Y, bin_m):
    ix = np.floor(X / bin_m).astype(np.int64)
    iy = np.floor(Y / bin_m).astype(np.int64)
    return ix, iy


def _centred(field_, mask, axis, h):
    """Centred difference along ``axis`` where both neighbours are unmasked, else NaN."""
    out = np.full(field_.shape, np.nan)
    f = np.where(mask, np.nan, field_)
    if field_.shape[axis] < 3:
        return out
    sl_c = [slice(None)] * 2
    sl_p = [slice(None)] * 2
    sl_m = [slice(None)] * 2
    sl_c[axis], sl_p[axis], sl_m[axis] = slice(1, -1), slice(2, None), slice(None, -2)
    out[tuple(sl_c)] = (f[tuple(sl_p)] - f[tuple(sl_m)]) / (2.0 * h)
    return out


def grid_from_velocity(
    df: pd.DataFrame,
    *,
    bin_m: float = 10.0,
    frame: str = "utm",
    window_s: float | None = 30.0,
    min_visits: int = 3,
    local_frame: dict | None = None,
    drop_surfing: bool = True,
    drop_edge: bool = False,
) -> GridResult:
    """Binned Eulerian mean velocity, standard errors from visits, vorticity and divergence.

    Parameters
    ----------
    df : DataFrame
        Velocity-stage table (see :func:`track_arrays`).
    bin_m : float
        Bin side (m); bin edges at integer multiples of ``bin_m``.
    frame : {"utm", "local"}
        UTM easting/northing bins with u/v, or shore-frame x/y bins with
        u_cross/u_long.
    window_s : float or None
        Length (s) of the time windows each visit is averaged over before
        averaging across windows and visits; ``None`` weights every sample
        equally; ``inf`` gives each visit equal weight.
    min_visits : int
        Bins with fewer visits are masked (>= 2, a standard error needs two).
    local_frame : dict, optional
        The stage file's ``meta.frame`` (for ``frame="local"``).
    drop_surfing, drop_edge : bool
        Leave out samples flagged ``surfing`` (default) / ``edge``.

    Returns
    -------
    GridResult

    Notes
    -----
    See the module docstring for the estimator: bin mean of window means,
    ``SEM^2 = N/(N-1) sum n_i^2 (m_i - U)^2 / (sum n_i)^2``.  With no unmasked bin
    the result holds NaN and a warning (``code`` ``too_few_visits``) says why.

    Examples
    --------
    Two drifters crossing the same 10 m bins eastward at 0.5 m/s, three passes each:

    >>> t = pd.date_range("2026-01-01", periods=40, freq="1s", tz="UTC")
    >>> rows = [pd.DataFrame({"drifter": f"D{k}", "time": t + pd.Timedelta(hours=k),
    ...         "easting": 0.5 * np.arange(40.0) + 0.1, "northing": 5.0, "u": 0.5, "v": 0.0})
    ...         for k in range(3)]
    >>> g = grid_from_velocity(pd.concat(rows, ignore_index=True), bin_m=10.0)
    >>> g.u_mean.round(3).tolist(), g.n_visits.tolist(), g.mask.tolist()
    ([[0.5, 0.5]], [[3, 3]], [[False, False]])
    """
    if not (np.isfinite(bin_m) and bin_m > 0):
        raise ValueError(f"bin_m must be a positive number of metres, got {bin_m!r}")
    if window_s is not None and not window_s > 0:
        raise ValueError(f"window_s must be > 0 s (or None), got {window_s!r}")
    if int(min_visits) != min_visits or min_visits < 2:
        raise ValueError(f"min_visits must be an integer >= 2, got {min_visits!r}")
    if frame not in ("utm", "local"):
        raise ValueError(f"frame must be 'utm' or 'local', got {frame!r}")
    tr = track_arrays(df, frame=frame, local_frame=local_frame, drop_surfing=drop_surfing,
                      drop_edge=drop_edge, what="grid")
    params = {"bin_m": float(bin_m), "frame": frame, "window_s": window_s, "min_visits": int(min_visits),
              "drop_surfing": drop_surfing, "drop_edge": drop_edge}
    idx = np.flatnonzero(tr.ok)
    warnings: list[dict] = []
    if idx.size == 0:
        raise SchemaError("grid: no usable velocity samples (all NaN, surfing or rejected)")
    X, Y, U, V, t = tr.X[idx], tr.Y[idx], tr.U[idx], tr.V[idx], tr.t[idx]
    ix, iy = _bin_codes(X, Y, bin_m)
    ix0, iy0 = int(ix.min()), int(iy.min())
    nx, ny = int(ix.max()) - ix0 + 1, int(iy.max()) - iy0 + 1
    if nx * ny > MAX_BINS:
        raise ValueError(f"grid: {nx} x {ny} bins of {bin_m:g} m is more than {MAX_BINS}; use a larger --bin-m")
    b = (iy - iy0) * nx + (ix - ix0)
    code, seg = tr.code[idx], tr.segment[idx]
    # visits: a new one where the drifter, segment or bin changes between consecutive usable samples
    new_visit = np.ones(idx.size, bool)
    new_visit[1:] = (code[1:] != code[:-1]) | (seg[1:] != seg[:-1]) | (b[1:] != b[:-1])
    visit = np.cumsum(new_visit) - 1
    nvis = int(visit[-1]) + 1
    if window_s is None:
        new_unit = np.ones(idx.size, bool)
    else:
        t_start = t[new_visit][visit]
        w = np.floor((t - t_start) / float(window_s)) if np.isfinite(window_s) else np.zeros(idx.size)
        new_unit = new_visit.copy()
        new_unit[1:] |= w[1:] != w[:-1]
    unit = np.cumsum(new_unit) - 1
    nunit = int(unit[-1]) + 1
    cnt_u = np.bincount(unit, minlength=nunit).astype(float)
    unit_visit = visit[new_unit]
    visit_bin = b[new_visit]
    nb = nx * ny
    n_samples = np.bincount(b, minlength=nb)
    n_visits = np.bincount(visit_bin, minlength=nb)
    w_i = np.bincount(unit_visit, minlength=nvis).astype(float)  # windows per visit
    W = np.bincount(visit_bin, weights=w_i, minlength=nb)
    out: dict[str, np.ndarray] = {}
    for name, val in (("u", U), ("v", V)):
        um = np.bincount(unit, weights=val, minlength=nunit) / cnt_u
        m_i = np.bincount(unit_visit, weights=um, minlength=nvis) / w_i
        with np.errstate(invalid="ignore", divide="ignore"):
            M = np.bincount(visit_bin, weights=w_i * m_i, minlength=nb) / W
            r2 = np.bincount(visit_bin, weights=(w_i * (m_i - M[visit_bin])) ** 2, minlength=nb)
            nv = n_visits.astype(float)
            sem = np.sqrt(nv / (nv - 1.0) * r2 / W**2)
            sem[n_visits < 2] = np.nan
            s1 = np.bincount(b, weights=val, minlength=nb)
            s2 = np.bincount(b, weights=(val - (s1 / n_samples)[b]) ** 2, minlength=nb)
            std = np.sqrt(s2 / (n_samples - 1.0))
            std[n_samples < 2] = np.nan
        M[n_visits == 0] = np.nan
        out[f"{name}_mean"], out[f"{name}_sem"], out[f"{name}_std"] = M, sem, std
    shape = (ny, nx)
    arr = {k: v.reshape(shape) for k, v in out.items()}
    n_samples, n_visits = n_samples.reshape(shape), n_visits.reshape(shape)
    mask = n_visits < int(min_visits)
    vort = _centred(arr["v_mean"], mask, 1, bin_m) - _centred(arr["u_mean"], mask, 0, bin_m)
    div = _centred(arr["u_mean"], mask, 1, bin_m) + _centred(arr["v_mean"], mask, 0, bin_m)
    xc = (np.arange(nx) + ix0 + 0.5) * bin_m
    yc = (np.arange(ny) + iy0 + 0.5) * bin_m
    n_ok = int((~mask).sum())
    if n_ok == 0:
        msg = (f"grid: no bin has {min_visits} or more visits (most: {int(n_visits.max())}); every bin is "
               "masked and the field is NaN there; use a larger --bin-m or a smaller --min-visits")
        warnings.append({"code": "too_few_visits", "message": msg})
        log.warning("%s", msg)
    spd = np.hypot(arr["u_mean"], arr["v_mean"])
    good = ~mask

    def _stat(fn, a):
        a = a[good & np.isfinite(a)]
        return float(fn(a)) if a.size else float("nan")

    summary: dict[str, Any] = {
        "frame": frame,
        "coords": list(tr.coords),
        "components": list(tr.components),
        "bin_m": float(bin_m),
        "nx": nx, "ny": ny,
        "x_range_m": [float(xc[0] - bin_m / 2), float(xc[-1] + bin_m / 2)],
        "y_range_m": [float(yc[0] - bin_m / 2), float(yc[-1] + bin_m / 2)],
        "n_drifters": int(np.unique(code).size),
        "n_samples": int(idx.size),
        "n_visits": nvis,
        "n_bins_with_data": int((n_visits > 0).sum()),
        "n_bins_unmasked": n_ok,
        "median_visits_per_bin": _stat(np.median, n_visits.astype(float)),
        "mean_speed_m_s": _stat(np.mean, spd),
        "max_speed_m_s": _stat(np.max, spd),
        "median_u_sem_m_s": _stat(np.median, arr["u_sem"]),
        "median_v_sem_m_s": _stat(np.median, arr["v_sem"]),
        "rms_vorticity_per_s": float(np.sqrt(np.nanmean(vort**2))) if np.isfinite(vort).any() else float("nan"),
        "rms_divergence_per_s": float(np.sqrt(np.nanmean(div**2))) if np.isfinite(div).any() else float("nan"),
    }
    return GridResult(frame=frame, coords=tr.coords, x=xc, y=yc, u_mean=arr["u_mean"], v_mean=arr["v_mean"],
                      u_std=arr["u_std"], v_std=arr["v_std"], u_sem=arr["u_sem"], v_sem=arr["v_sem"],
                      n_samples=n_samples, n_visits=n_visits, mask=mask, vorticity=vort, divergence=div,
                      summary=summary, parameters=params, warnings=warnings)


_LONG = {
    "u_mean": "mean {c0} velocity", "v_mean": "mean {c1} velocity",
    "u_std": "standard deviation of {c0} velocity samples", "v_std": "standard deviation of {c1} velocity samples",
    "u_sem": "standard error of the mean {c0} velocity (from visits)",
    "v_sem": "standard error of the mean {c1} velocity (from visits)",
    "n_samples": "number of velocity samples", "n_visits": "number of distinct drifter passes",
    "mask": "true where the bin has fewer than min_visits visits",
    "vorticity": "relative vorticity of the mean field (centred differences)",
    "divergence": "horizontal divergence of the mean field (centred differences)",
}
_UNITS = {"u_mean": "m s-1", "v_mean": "m s-1", "u_std": "m s-1", "v_std": "m s-1", "u_sem": "m s-1",
          "v_sem": "m s-1", "n_samples": "1", "n_visits": "1", "vorticity": "s-1", "divergence": "s-1"}


def grid_netcdf_bytes(res: GridResult, *, crs_epsg: int | None, local_frame: dict | None = None,
                      provenance: dict | None = None) -> bytes:
    """The grid as a CF-1.10 NetCDF-3 file (bytes), with a grid mapping.

    UTM frame: dimensions ``(northing, easting)``, coordinate variables with
    ``projection_x/y_coordinate`` standard names, ``grid_mapping = "crs"``.
    Shore frame: dimensions ``(y, x)``; 2-D auxiliary coordinates ``easting``,
    ``northing``, ``lat``, ``lon``, and ``grid_mapping = "crs: easting northing"``
    (CF 1.10 sec. 5.6, extended form).  ``crs`` holds the UTM projection's CF
    attributes and WKT (pyproj ``CRS.to_cf``) and, for the shore frame, its origin
    and bearing.
    """
    import io
    import json

    from scipy.io import netcdf_file

    cx, cy = res.coords
    c0, c1 = ("eastward (UTM grid)", "northward (UTM grid)") if res.frame == "utm" else (
        "cross-shore (positive onshore)", "longshore")
    buf = io.BytesIO()
    nc = netcdf_file(buf, "w", version=2)
    try:
        nc.createDimension(cx, res.x.size)
        nc.createDimension(cy, res.y.size)
        for name, vals in ((cx, res.x), (cy, res.y)):
            v = nc.createVariable(name, "d", (name,))
            v[:] = vals
            v.units = "m"
            if res.frame == "utm":
                v.standard_name = "projection_x_coordinate" if name == "easting" else "projection_y_coordinate"
                v.long_name = f"UTM {name} of the bin centre"
            else:
                v.long_name = ("cross-shore distance of the bin centre, positive onshore" if name == "x"
                               else "longshore distance of the bin centre, 90 degrees anticlockwise of x")
                v.axis = "X" if name == "x" else "Y"
        gm = "crs"
        aux = ""
        fp = _local_frame_params(local_frame)
        if crs_epsg is not None:
            import pyproj

            cf = pyproj.CRS.from_epsg(int(crs_epsg)).to_cf()
            crs = nc.createVariable("crs", "i", ())
            for k, val in cf.items():
                if isinstance(val, str):  # NetCDF-3 text attributes are ASCII (the WKT's AREA has a degree sign)
                    val = val.replace("\u00b0", " deg").encode("ascii", "replace").decode()
                setattr(crs, k, val)
            crs.epsg_code = f"EPSG:{int(crs_epsg)}"
            XX, YY = np.meshgrid(res.x, res.y)
            if res.frame == "local" and fp is not None:
                from driftproc.stages.frame import from_local

                E, N = from_local(XX, YY, origin_e=fp[0], origin_n=fp[1], shore_normal_deg=fp[2])
                crs.local_frame_origin_easting = fp[0]
                crs.local_frame_origin_northing = fp[1]
                crs.local_frame_shore_normal_deg = fp[2]
                crs.comment = ("x, y are the driftproc shore frame: x = (E - E0) sin b + (N - N0) cos b, "
                               "y = -(E - E0) cos b + (N - N0) sin b, b = local_frame_shore_normal_deg")
                for name, vals in (("easting", E), ("northing", N)):
                    v = nc.createVariable(name, "d", (cy, cx))
                    v[:] = vals
                    v.units = "m"
                    v.standard_name = "projection_x_coordinate" if name == "easting" else "projection_y_coordinate"
                gm = "crs: easting northing"
                aux = "easting northing "
            else:
                E, N = XX, YY
            if res.frame == "utm" or fp is not None:
                tr = pyproj.Transformer.from_crs(int(crs_epsg), 4326, always_xy=True)
                lon, lat = tr.transform(E, N)
                for name, vals, sn, un in (("lat", lat, "latitude", "degrees_north"),
                                           ("lon", lon, "longitude", "degrees_east")):
                    v = nc.createVariable(name, "d", (cy, cx))
                    v[:] = np.asarray(vals)
                    v.units = un
                    v.standard_name = sn
                aux += "lat lon"
        for k in GridResult.VARIABLES:
            a = getattr(res, k)
            if k == "mask":
                v = nc.createVariable(k, "b", (cy, cx))
                v[:] = a.astype(np.int8)
                v.flag_values = np.array([0, 1], dtype=np.int8)
                v.flag_meanings = "enough_visits too_few_visits"
            elif k in ("n_samples", "n_visits"):
                v = nc.createVariable(k, "i", (cy, cx))
                v[:] = a.astype(np.int32)
                v.units = "1"
            else:
                v = nc.createVariable(k, "d", (cy, cx))
                v[:] = a
                v._FillValue = np.nan
                v.units = _UNITS[k]
            v.long_name = _LONG[k].format(c0=c0, c1=c1)
            if crs_epsg is not None:
                v.grid_mapping = gm
                if aux.strip():
                    v.coordinates = aux.strip()
        nc.Conventions = "CF-1.10"
        nc.title = "driftproc grid: binned Eulerian mean velocity from drifters"
        nc.source = "driftproc grid"
        nc.frame = res.frame
        nc.bin_m = float(res.summary["bin_m"])
        nc.references = "Lilly & Perez-Brunius (2021), ESSD 13:645 (time-window averaging of drifters in bins)"
        if provenance is not None:
            from driftproc.io.stagefile import jsonable

            nc.driftproc_provenance = json.dumps(jsonable(provenance))
        nc.flush()
        return buf.getvalue()
    finally:
        nc.close()
