"""Instrument rotation: Nortek BEAM/XYZ velocities to east/north/up."""

from __future__ import annotations

import numpy as np


def nortek_rotation(heading_deg, pitch_deg, roll_deg, transformation_matrix, *, down=False):
    """Per-record BEAM-to-ENU matrices ``R = H P T`` in Nortek's convention.

    Parameters
    ----------
    heading_deg, pitch_deg, roll_deg : array_like, shape (n,)
        Attitude, degrees (heading clockwise from north; add the declination
        first for true north).
    transformation_matrix : array_like, shape (3, 3)
        Beam-to-XYZ matrix ``T`` from the ``.hdr``.
    down : bool or array_like of bool, shape (n,)
        Down-looking records: rows 2 and 3 of ``T`` change sign.

    Returns
    -------
    ndarray, shape (n, 3, 3)
        ``enu = R[i] @ beam`` for record ``i``.

    Notes
    -----
    Nortek ``transform.m``: ``hh = pi (heading - 90) / 180``,
    ``H = [[cos hh, sin hh, 0], [-sin hh, cos hh, 0], [0, 0, 1]]``,
    ``P = [[cos p, -sin p sin r, -cos r sin p], [0, cos r, -sin r],
    [sin p, sin r cos p, cos p cos r]]``, ``R = H P T``.

    Examples
    --------
    Level, heading east (90 degrees): XYZ is ENU, so ``R = T``:

    >>> T = np.eye(3)
    >>> R = nortek_rotation([90.0], [0.0], [0.0], T)
    >>> np.allclose(R[0], T)
    True
    """
    h = np.deg2rad(np.asarray(heading_deg, dtype=float) - 90.0)
    p = np.deg2rad(np.asarray(pitch_deg, dtype=float))
    r = np.deg2rad(np.asarray(roll_deg, dtype=float))
    h, p, r = np.broadcast_arrays(h, p, r)
    n = h.shape[0]
    ch, sh = np.cos(h), np.sin(h)
    cp, sp = np.cos(p), np.sin(p)
    cr, sr = np.cos(r), np.sin(r)
    zero, one = np.zeros(n), np.ones(n)
    H = np.stack([np.stack([ch, sh, zero], -1), np.stack([-sh, ch, zero], -1), np.stack([zero, zero, one], -1)], -2)
    P = np.stack(
        [
            np.stack([cp, -sp * sr, -cr * sp], -1),
            np.stack([zero, cr, -sr], -1),
            np.stack([sp, sr * cp, cp * cr], -1),
        ],
        -2,
    )
    T = np.asarray(transformation_matrix, dtype=float)
    if T.shape != (3, 3):
        raise ValueError(f"transformation matrix must be 3x3, got shape {T.shape}")
    down = np.broadcast_to(np.asarray(down, dtype=bool), (n,))
    flip = np.where(down[:, None], np.array([1.0, -1.0, -1.0]), 1.0)  # (n, 3): row signs
    Tn = flip[:, :, None] * T[None, :, :]
    return H @ P @ Tn


def nortek_to_enu(
    vel1,
    vel2,
    vel3,
    *,
    coordinate_system: str,
    heading_deg=None,
    pitch_deg=None,
    roll_deg=None,
    transformation_matrix=None,
    down=False,
    declination_deg: float = 0.0,
):
    """Nortek velocities (BEAM, XYZ or ENU) to true-north east, north, up.

    Parameters
    ----------
    vel1, vel2, vel3 : array_like, shape (n, m)
        Velocity of ``n`` records by ``m`` cells, m/s, in ``coordinate_system``
        (beams 1-3, X/Y/Z or E/N/U).
    coordinate_system : {"BEAM", "XYZ", "ENU"}
        Coordinate system of the export (``.hdr`` "Coordinate system").
    heading_deg, pitch_deg, roll_deg : array_like, shape (n,)
        Attitude, degrees (magnetic heading); needed for BEAM and XYZ.
    transformation_matrix : array_like, shape (3, 3)
        The header's beam-to-XYZ matrix; needed for BEAM and XYZ.
    down : bool or array_like of bool, shape (n,)
        Down-looking records (Nortek status bit 0).
    declination_deg : float
        Magnetic declination, degrees east of true north (negative west).

    Returns
    -------
    east, north, up : ndarray, shape (n, m)
        m/s, true north.

    Examples
    --------
    An ENU export pointing at magnetic north, with a 10 degree east declination:

    >>> e, n, u = nortek_to_enu([[0.0]], [[1.0]], [[0.0]], coordinate_system="ENU", declination_deg=10.0)
    >>> round(float(e[0, 0]), 4), round(float(n[0, 0]), 4)
    (0.1736, 0.9848)
    """
    v = np.stack([np.asarray(vel1, float), np.asarray(vel2, float), np.asarray(vel3, float)], axis=1)  # (n,3,m)
    cs = str(coordinate_system).upper()
    if cs == "ENU":
        d = np.deg2rad(float(declination_deg))
        e = v[:, 0] * np.cos(d) + v[:, 1] * np.sin(d)
        nn = -v[:, 0] * np.sin(d) + v[:, 1] * np.cos(d)
        return e, nn, v[:, 2].copy()
    if cs not in ("BEAM", "XYZ"):
        raise ValueError(f"unknown coordinate system {coordinate_system!r} (expected BEAM, XYZ or ENU)")
    if heading_deg is None or pitch_deg is None or roll_deg is None or transformation_matrix is None:
        raise ValueError(f"{cs} velocities need heading, pitch, roll and the transformation matrix")
    heading = np.asarray(heading_deg, dtype=float) + float(declination_deg)
    R = nortek_rotation(heading, pitch_deg, roll_deg, transformation_matrix, down=down)
    if cs == "XYZ":
        R = R @ np.linalg.inv(np.asarray(transformation_matrix, dtype=float))
    enu = np.einsum("nij,njm->nim", R, v)
    return enu[:, 0], enu[:, 1], enu[:, 2]


