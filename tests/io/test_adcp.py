"""ADCP readers: the real Nortek Aquadopp export (USGS stglib test data) and synthetic files.

The real export is ``../shared/external/stglib-aquadopp/`` (USGS-CMG/stglib,
public domain): 9,580 profiles x 44 cells of 0.10 m in BEAM coordinates.  Its
expected values come from the export's own header and from USGS's processing
metadata (``glob_att1121a_msl_aqd.txt``: deployment/recovery times, magnetic
variation), not from driftproc.
"""

from __future__ import annotations

import math
import os
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from driftproc.errors import InputError, ParseError
from driftproc.io.adcp import (
    AdcpHeaderError,
    deployment_interval,
    depth_average,
    nortek_rotation,
    pressure_to_depth,
    read_adcp,
    read_adcp_csv,
    read_nortek,
    read_nortek_header,
    surface_valid,
)


def _external_root() -> Path:
    env = os.environ.get("DRIFTPROC_EXTERNAL")
    return Path(env) if env else Path(__file__).resolve().parents[2].parent / "shared" / "external"


@pytest.fixture(scope="module")
def aqd_dir() -> Path:
    p = _external_root() / "stglib-aquadopp"
    if not (p / "1121AQ04.hdr").is_file():
        pytest.skip(f"real Aquadopp export not found at {p} (set DRIFTPROC_EXTERNAL)")
    return p


@pytest.fixture(scope="module")
def usgs_atts(aqd_dir) -> dict:
    """USGS's global attributes (``key; value`` lines)."""
    out = {}
    for line in (aqd_dir / "glob_att1121a_msl_aqd.txt").read_text().splitlines():
        if ";" in line:
            k, v = line.split(";", 1)
            out[k.strip()] = v.strip()
    return out


@pytest.fixture(scope="module")
def real(aqd_dir, usgs_atts):
    """The real export read once: declination from USGS's metadata, in-air records kept."""
    return read_nortek(
        aqd_dir / "1121AQ04.hdr",
        declination_deg=float(usgs_atts["magnetic_variation"]),
        drop_in_air=False,
    )


@pytest.fixture(scope="module")
def real_dropped(aqd_dir, usgs_atts):
    return read_nortek(aqd_dir / "1121AQ04", declination_deg=float(usgs_atts["magnetic_variation"]))


# ------------------------------------------------------------------------------------------
# hand-written Nortek transform.m, one record at a time (independent of the vectorised code)
# ------------------------------------------------------------------------------------------
def _matmul(a, b):
    return [[sum(a[i][k] * b[k][j] for k in range(3)) for j in range(3)] for i in range(3)]


def _hand_R(heading, pitch, roll, T, down=False):
    """R = H P T exactly as written in Nortek's transform.m (rows 2, 3 of T negated if down)."""
    T = [list(map(float, r)) for r in T]
    if down:
        T[1] = [-x for x in T[1]]
        T[2] = [-x for x in T[2]]
    hh = math.pi * (heading - 90) / 180
    pp = math.pi * pitch / 180
    rr = math.pi * roll / 180
    H = [[math.cos(hh), math.sin(hh), 0.0], [-math.sin(hh), math.cos(hh), 0.0], [0.0, 0.0, 1.0]]
    P = [
        [math.cos(pp), -math.sin(pp) * math.sin(rr), -math.cos(rr) * math.sin(pp)],
        [0.0, math.cos(rr), -math.sin(rr)],
        [math.sin(pp), math.sin(rr) * math.cos(pp), math.cos(pp) * math.cos(rr)],
    ]
    return _matmul(_matmul(H, P), T)


# ------------------------------------------------------------------------------------------
# the real export
# ------------------------------------------------------------------------------------------
def test_real_header_values(aqd_dir):
    h = read_nortek_header(aqd_dir / "1121AQ04.hdr")
    assert h.n_cells == 44
    assert h.cell_size_m == pytest.approx(0.10)  # "Cell size  10 cm"
    assert h.blanking_m == pytest.approx(0.10)
    assert h.profile_interval_s == 900.0
    assert h.average_interval_s == 120.0
    assert h.coordinate_system == "BEAM"
    assert h.n_beams == 3
    assert h.orientation is None  # this export does not state it: status bit 0 is used
    np.testing.assert_allclose(
        h.transformation_matrix,
        [[1.5774, -0.7891, -0.7891], [0.0, -1.3662, 1.3662], [0.3677, 0.3677, 0.3677]],
    )
    # the header's own cell table: 0.20 .. 4.50 m = blanking + k * cell size
    np.testing.assert_allclose(h.bin_distance_m, 0.10 + 0.10 * np.arange(1, 45), atol=1e-9)
    assert h.bin_distance_m[0] == pytest.approx(0.20) and h.bin_distance_m[-1] == pytest.approx(4.50)


def test_real_records_and_us_dates(real, aqd_dir):
    assert real.meta["n_records_file"] == 9580  # header: "Number of measurements 9580"
    assert len(real) == 9580
    assert real.u_bins.shape == (9580, 44)
    # first line "11 12 2018 00 00 00" is 12 November (US order), stamped at the start of
    # the 120 s average: the reader reports the centre, +60 s
    assert pd.Timestamp(real.time[0]) == pd.Timestamp("2018-11-12 00:01:00")
    assert pd.Timestamp(real.time[-1]) == pd.Timestamp("2019-02-19 18:46:00")  # header: 2/19/2019 6:45:00 PM
    assert np.all(np.diff(real.time).astype("timedelta64[s]").astype(int) == 900)


def test_real_in_air_records(real, real_dropped, usgs_atts):
    air = real.meta["in_air"]
    # on deck before the deployment: 00:00 .. 15:45 stamps (64 records, pressure 0.28-0.38 dbar)
    assert air["before"]["n"] == 64
    assert air["before"]["end"] == "2018-11-12T15:46:00Z"
    # after recovery: from the 14:30 stamp to the end of the file
    assert air["after"]["n"] == 402
    assert air["after"]["start"] == "2019-02-15T14:31:00Z"
    p = real.pressure_dbar
    assert np.all(p[:64] < 0.5) and np.all(p[-402:] < 0.5)
    # the kept interval lies inside USGS's deployment and recovery times
    dep = pd.Timestamp(usgs_atts["Deployment_date"])
    rec = pd.Timestamp(usgs_atts["Recovery_date"])
    assert pd.Timestamp(real_dropped.time[0]) >= dep
    assert pd.Timestamp(real_dropped.time[-1]) <= rec
    assert len(real_dropped) == 9580 - 64 - 402 - 2  # and one edge record at each end
    # the 14 records whose status bit 0 says "down" are all in the in-air tail (instrument on its side)
    assert real.meta["n_down_records"] == 14
    assert np.all(~real.valid[:64]) and np.all(~real.valid[-402:])


def test_real_beam_to_enu_matches_hand_computation(real, aqd_dir, usgs_atts):
    """One record rotated by hand with transform.m's formulas from the raw text lines."""
    i = 4000
    sen = (aqd_dir / "1121AQ04.sen").read_text().splitlines()[i].split()
    heading, pitch, roll = float(sen[10]), float(sen[11]), float(sen[12])
    assert sen[7][-1] == "0"  # up-looking
    T = read_nortek_header(aqd_dir / "1121AQ04.hdr").transformation_matrix.tolist()
    R = _hand_R(heading + float(usgs_atts["magnetic_variation"]), pitch, roll, T)
    beams = [
        [float(x) for x in (aqd_dir / f"1121AQ04.v{k}").read_text().splitlines()[i].split()]
        for k in (1, 2, 3)
    ]
    ok = real.valid[i]
    assert ok.sum() >= 5
    for c in np.flatnonzero(ok):
        b = [beams[0][c], beams[1][c], beams[2][c]]
        enu = [sum(R[r][k] * b[k] for k in range(3)) for r in range(3)]
        np.testing.assert_allclose(
            [real.u_bins[i, c], real.v_bins[i, c], real.w_bins[i, c]], enu, rtol=0, atol=1e-12
        )


def test_real_surface_trim_and_depth_average(real_dropped):
    r = real_dropped
    depth = pressure_to_depth(r.pressure_dbar)
    top = np.where(r.valid, r.bin_distance_m[None, :] + 0.05, -np.inf).max(axis=1)
    has = r.valid.any(axis=1)
    # every valid cell's upper edge is below the side-lobe limit D cos 25 deg
    assert np.all(top[has] <= depth[has] * math.cos(math.radians(25.0)) + 1e-9)
    # and the cell just above the top valid one is not (no cell dropped without reason)
    k = r.valid.sum(axis=1)
    nxt = r.bin_distance_m[np.minimum(k, 43)] + 0.05
    full = has & (k < 44)
    assert np.all(nxt[full] > depth[full] * math.cos(math.radians(25.0)) - 1e-9)
    # depth average = mean of the valid cells
    np.testing.assert_allclose(r.u[has], np.nanmean(r.u_bins[has], axis=1), atol=1e-12)
    # measured on this tidal channel: 99 % of |depth-averaged velocity| below 0.7 m/s
    speed = np.hypot(r.u, r.v)
    assert np.nanpercentile(speed, 99) < 0.7
    assert r.meta["n_depth_averaged"] > 9000


def test_real_bad_intervals_from_usgs(aqd_dir, usgs_atts):
    # USGS's bad_ens (suspected surface ice), first two intervals; times are already centred
    bad = [("2019-01-22 09:01", "2019-01-22 13:16"), ("2019-01-22 21:45", "2019-01-23 02:16")]
    r = read_nortek(aqd_dir / "1121AQ04.v1", declination_deg=float(usgs_atts["magnetic_variation"]),
                    bad_intervals=bad)
    t = pd.to_datetime(r.time)
    inside = ((t >= "2019-01-22 09:01") & (t <= "2019-01-22 13:16")) | (
        (t >= "2019-01-22 21:45") & (t <= "2019-01-23 02:16")
    )
    assert inside.sum() == r.meta["n_bad_interval_records"] == 18 + 19
    assert np.all(np.isnan(r.u[inside]))


# ------------------------------------------------------------------------------------------
# synthetic Nortek exports
# ------------------------------------------------------------------------------------------
T_AQD = [[1.5774, -0.7891, -0.7891], [0.0, -1.3662, 1.3662], [0.3677, 0.3677, 0.3677]]



def write_nortek(stem: Path, *, times, heading, pitch, roll, pressure, vel, coord="BEAM", cell_cm=10,
                 blank_m=0.10, status=None, drop=(), T=T_AQD):
    """A Nortek-style ASCII export: .hdr, .sen (US dates), .v1-.v3 (records x cells)."""
    n, nc = vel[0].shape
    fields = {
        "Number of measurements": str(n),
        "Profile interval": "1 sec",
        "Number of cells": str(nc),
        "Cell size": f"{cell_cm} cm",
        "Average interval": "1 sec",
        "Blanking distance": f"{blank_m:.2f} m",
        "Coordinate system": coord,
    }
    lines = ["[synthetic.PRF]", "-" * 60, "", "User setup", "-" * 60]
    for k, v in fields.items():
        if k not in drop:
            lines.append(f"{k:<38}{v}")
    lines += ["", "Head configuration", "-" * 60, f"{'Number of beams':<38}3"]
    if "Transformation matrix" not in drop:
        lines.append(f"{'Transformation matrix':<38}" + " ".join(f"{x:.4f}" for x in T[0]))
        for r in T[1:]:
            lines.append(" " * 38 + " ".join(f"{x:.4f}" for x in r))
    lines += ["", "Data file format", "-" * 60, f"[{stem.name}.sen]"]
    names = ["Month", "Day", "Year", "Hour", "Minute", "Second", "Error code", "Status code",
             "Battery voltage", "Soundspeed", "Heading", "Pitch", "Roll", "Pressure", "Temperature"]
    lines += [f"{i + 1:2d}   {nm:<30} ()" for i, nm in enumerate(names)] + ["-" * 60]
    stem.with_suffix(".hdr").write_text("\n".join(lines) + "\n")
    t = pd.to_datetime(times)
    status = status if status is not None else ["00110000"] * n
    sen = [
        f"{ti.month:02d} {ti.day:02d} {ti.year} {ti.hour:02d} {ti.minute:02d} {ti.second:02d} 00000000 "
        f"{st} 12.0 1500.0 {h:.1f} {p:.1f} {r:.1f} {pr:.3f} 15.00 0 0"
        for ti, st, h, p, r, pr in zip(t, status, heading, pitch, roll, pressure)
    ]
    stem.with_suffix(".sen").write_text("\n".join(sen) + "\n")
    for k in range(3):
        stem.with_suffix(f".v{k + 1}").write_text(
            "\n".join(" ".join(f"{x:9.6f}" for x in row) for row in vel[k]) + "\n"
        )


@pytest.fixture
def synth_enu():
    rng = np.random.default_rng(7)
    n, nc = 12, 12
    times = pd.date_range("2024-03-01 10:00:00", periods=n, freq="1s")
    east = rng.normal(0.2, 0.1, (n, nc))
    north = rng.normal(-0.1, 0.1, (n, nc))
    up = rng.normal(0.0, 0.02, (n, nc))
    heading = rng.uniform(0, 360, n).round(1)
    pitch = rng.uniform(-10, 10, n).round(1)
    roll = rng.uniform(-10, 10, n).round(1)
    # two in-air records first and last; the water then falls so fewer cells are valid
    pressure = np.r_[0.05, 0.06, np.linspace(1.6, 1.0, n - 4), 0.07, 0.05]
    return dict(times=times, east=east, north=north, up=up, heading=heading, pitch=pitch,
                roll=roll, pressure=pressure)


def _to_beam(s, down=None):
    n, nc = s["east"].shape
    beams = np.empty((3, n, nc))
    for i in range(n):
        R = np.array(_hand_R(s["heading"][i], s["pitch"][i], s["roll"][i], T_AQD,
                             down=bool(down[i]) if down is not None else False))
        enu = np.vstack([s["east"][i], s["north"][i], s["up"][i]])
        beams[:, i, :] = np.linalg.solve(R, enu)
    return beams


def test_synthetic_beam_round_trip(tmp_path, synth_enu):
    s = synth_enu
    b = _to_beam(s)
    write_nortek(tmp_path / "syn", times=s["times"], heading=s["heading"], pitch=s["pitch"],
                 roll=s["roll"], pressure=s["pressure"], vel=b)
    r = read_nortek(tmp_path / "syn.hdr", edge_records=0, drop_in_air=False, center_time=False)
    ok = r.valid
    assert ok[2].all() and not ok[0].any() and not ok[-1].any()
    # 6-decimal text: the rotation recovers ENU to the rounding (|R| ~ 3)
    np.testing.assert_allclose(r.u_bins[ok], s["east"][ok], atol=5e-6)
    np.testing.assert_allclose(r.v_bins[ok], s["north"][ok], atol=5e-6)
    np.testing.assert_allclose(r.w_bins[ok], s["up"][ok], atol=5e-6)
    assert r.meta["in_air"]["before"]["n"] == 2 and r.meta["in_air"]["after"]["n"] == 2


def test_synthetic_down_looking_status_bit(tmp_path, synth_enu):
    s = synth_enu
    down = np.zeros(len(s["times"]), dtype=bool)
    down[5:9] = True
    b = _to_beam(s, down=down)
    status = ["00110001" if d else "00110000" for d in down]  # bit 0 is the last digit
    write_nortek(tmp_path / "dn", times=s["times"], heading=s["heading"], pitch=s["pitch"],
                 roll=s["roll"], pressure=np.full(len(down), 5.0), vel=b, status=status)
    r = read_nortek(tmp_path / "dn", edge_records=0, drop_in_air=False)
    assert r.meta["n_down_records"] == 4 and r.meta["orientation_source"] == "status bit 0"
    np.testing.assert_allclose(r.u_bins, s["east"], atol=5e-6)
    np.testing.assert_allclose(r.v_bins, s["north"], atol=5e-6)
    # forcing "up" ignores the bit and gets the down-looking records wrong
    wrong = read_nortek(tmp_path / "dn", edge_records=0, drop_in_air=False, orientation="up")
    assert np.max(np.abs(wrong.u_bins[5:9] - s["east"][5:9])) > 0.01
    np.testing.assert_allclose(wrong.u_bins[:5], s["east"][:5], atol=5e-6)


def test_xyz_equals_beam(tmp_path, synth_enu):
    s = synth_enu
    b = _to_beam(s)
    xyz = np.einsum("ij,jnc->inc", np.array(T_AQD), b)
    kw = dict(times=s["times"], heading=s["heading"], pitch=s["pitch"], roll=s["roll"],
              pressure=np.full(len(s["times"]), 5.0))
    write_nortek(tmp_path / "b", vel=b, **kw)
    write_nortek(tmp_path / "x", vel=xyz, coord="XYZ", **kw)
    rb = read_nortek(tmp_path / "b", edge_records=0)
    rx = read_nortek(tmp_path / "x", edge_records=0)
    np.testing.assert_allclose(rx.u_bins, rb.u_bins, atol=2e-5)
    np.testing.assert_allclose(rx.v_bins, rb.v_bins, atol=2e-5)


def test_nortek_and_csv_give_same_depth_averages(tmp_path, synth_enu):
    """One synthetic profile written as a Nortek ENU export, a wide CSV and a long CSV."""
    s = synth_enu
    n, nc = s["east"].shape
    write_nortek(tmp_path / "e", times=s["times"], heading=s["heading"], pitch=s["pitch"],
                 roll=s["roll"], pressure=s["pressure"], vel=[s["east"], s["north"], s["up"]], coord="ENU")
    tiso = s["times"].strftime("%Y-%m-%dT%H:%M:%SZ")
    # the CSV holds exactly what the text export holds (6 decimals)
    E, N = np.round(s["east"], 6), np.round(s["north"], 6)
    wide = {"time": tiso, "pressure": np.round(s["pressure"], 3)}
    for k in range(nc):
        wide[f"u_{k + 1}"] = E[:, k]
        wide[f"v_{k + 1}"] = N[:, k]
    pd.DataFrame(wide).to_csv(tmp_path / "wide.csv", index=False)
    dist = 0.10 + 0.10 * np.arange(1, nc + 1)
    long = pd.DataFrame({
        "time": np.repeat(tiso, nc), "distance_m": np.tile(dist, n),
        "u": E.ravel(), "v": N.ravel(), "pressure": np.repeat(np.round(s["pressure"], 3), nc),
    }).sample(frac=1.0, random_state=3)  # row order must not matter
    long.to_csv(tmp_path / "long.csv", index=False)

    rn = read_nortek(tmp_path / "e", center_time=False)
    rw = read_adcp_csv(tmp_path / "wide.csv", blanking_m=0.10, cell_size_m=0.10)
    rl = read_adcp_csv(tmp_path / "long.csv", cell_size_m=0.10)
    assert rn.meta["n_records"] == n - 4 - 2  # 2 in air at each end, 1 edge record each
    for r in (rw, rl):
        np.testing.assert_array_equal(r.time, rn.time)
        np.testing.assert_array_equal(r.n_valid, rn.n_valid)
        np.testing.assert_allclose(r.u, rn.u, rtol=0, atol=1e-12)
        np.testing.assert_allclose(r.v, rn.v, rtol=0, atol=1e-12)
    # the falling water level trims cells: fewer valid cells at the end
    assert rn.n_valid[0] > rn.n_valid[-1] >= 1
    # and the depth average is the mean of the valid cells of the input
    i = 3
    k = rn.n_valid[i]
    np.testing.assert_allclose(rn.u[i], E[i + 3, :k].mean(), atol=1e-12)


def test_read_adcp_dispatch_and_concat(tmp_path, synth_enu):
    s = synth_enu
    write_nortek(tmp_path / "e", times=s["times"], heading=s["heading"], pitch=s["pitch"],
                 roll=s["roll"], pressure=s["pressure"], vel=[s["east"], s["north"], s["up"]], coord="ENU")
    a = read_adcp([tmp_path / "e.hdr", tmp_path / "e.v1", tmp_path / "e.sen"])  # one export
    assert a.meta["format"] == "nortek" and len(a) == 6
    with pytest.raises(InputError, match="no such file"):
        read_adcp([tmp_path / "missing.hdr"])
    with pytest.raises(TypeError, match="unknown options"):
        read_adcp([tmp_path / "e.hdr"], colour="red")


def test_declination_rotates_clockwise(tmp_path):
    times = pd.date_range("2024-01-01", periods=3, freq="1s").strftime("%Y-%m-%dT%H:%M:%S")
    pd.DataFrame({"time": times, "u_1": [0.0] * 3, "v_1": [1.0] * 3}).to_csv(tmp_path / "a.csv", index=False)
    r = read_adcp_csv(tmp_path / "a.csv", declination_deg=-14.79)
    # magnetic north with a 14.79 deg west declination points 14.79 deg west of true north
    np.testing.assert_allclose(r.u, -math.sin(math.radians(14.79)), atol=1e-12)
    np.testing.assert_allclose(r.v, math.cos(math.radians(14.79)), atol=1e-12)


# ------------------------------------------------------------------------------------------
# header errors name the field
# ------------------------------------------------------------------------------------------
@pytest.mark.parametrize(
    "field", ["Number of cells", "Cell size", "Blanking distance", "Profile interval", "Coordinate system",
              "Transformation matrix"],
)
def test_missing_header_field_is_named(tmp_path, synth_enu, field):
    s = synth_enu
    write_nortek(tmp_path / "m", times=s["times"], heading=s["heading"], pitch=s["pitch"], roll=s["roll"],
                 pressure=s["pressure"], vel=_to_beam(s), drop=(field,))
    with pytest.raises(AdcpHeaderError, match=f"header field '{field}' is missing"):
        read_nortek(tmp_path / "m.hdr")


def test_real_header_with_a_field_removed(tmp_path, aqd_dir):
    text = (aqd_dir / "1121AQ04.hdr").read_text(encoding="latin-1")
    bad = "\n".join(line for line in text.splitlines() if not line.startswith("Cell size"))
    (tmp_path / "x.hdr").write_text(bad)
    with pytest.raises(AdcpHeaderError, match=r"x\.hdr: header field 'Cell size' is missing"):
        read_nortek_header(tmp_path / "x.hdr")


def test_bad_header_values(tmp_path, synth_enu):
    s = synth_enu
    write_nortek(tmp_path / "u", times=s["times"], heading=s["heading"], pitch=s["pitch"], roll=s["roll"],
                 pressure=s["pressure"], vel=_to_beam(s), cell_cm=10)
    text = (tmp_path / "u.hdr").read_text().replace("10 cm", "10 furlongs")
    (tmp_path / "u.hdr").write_text(text)
    with pytest.raises(AdcpHeaderError, match="'Cell size'.*unknown unit"):
        read_nortek_header(tmp_path / "u.hdr")


def test_velocity_file_shape_mismatch(tmp_path, synth_enu):
    s = synth_enu
    write_nortek(tmp_path / "s", times=s["times"], heading=s["heading"], pitch=s["pitch"], roll=s["roll"],
                 pressure=s["pressure"], vel=_to_beam(s))
    lines = (tmp_path / "s.v2").read_text().splitlines()
    (tmp_path / "s.v2").write_text("\n".join(lines[:-1]) + "\n")
    with pytest.raises(ParseError, match=r"s\.v2: 11 records, but the \.sen file has 12"):
        read_nortek(tmp_path / "s")
    (tmp_path / "s.v3").unlink()
    with pytest.raises((InputError, ParseError), match=r"s\.v"):
        read_nortek(tmp_path / "s")


def test_never_submerged(tmp_path, synth_enu):
    s = synth_enu
    write_nortek(tmp_path / "d", times=s["times"], heading=s["heading"], pitch=s["pitch"], roll=s["roll"],
                 pressure=np.full(12, 0.3), vel=_to_beam(s))
    with pytest.raises(ParseError, match="never submerged: highest pressure 0.300 dbar"):
        read_nortek(tmp_path / "d")


def test_csv_errors(tmp_path):
    (tmp_path / "x.csv").write_text("when,a,b\n2024-01-01,1,2\n")
    with pytest.raises(InputError, match="no 'time' column"):
        read_adcp_csv(tmp_path / "x.csv")
    (tmp_path / "y.csv").write_text("time,a,b\n2024-01-01,1,2\n")
    with pytest.raises(InputError, match="not an ADCP table"):
        read_adcp_csv(tmp_path / "y.csv")
    (tmp_path / "z.csv").write_text("time,u_1,u_2,v_1\n2024-01-01,1,2,3\n")
    with pytest.raises(InputError, match="different cells"):
        read_adcp_csv(tmp_path / "z.csv")


# ------------------------------------------------------------------------------------------
# kernels
# ------------------------------------------------------------------------------------------
def test_rotation_identity_and_heading():
    # heading 90 (x east), level: R = T
    np.testing.assert_allclose(nortek_rotation([90.0], [0.0], [0.0], np.eye(3))[0], np.eye(3), atol=1e-15)
    # heading 0 (x north): x -> north, y -> west
    R = nortek_rotation([0.0], [0.0], [0.0], np.eye(3))[0]
    np.testing.assert_allclose(R @ [1, 0, 0], [0, 1, 0], atol=1e-15)
    np.testing.assert_allclose(R @ [0, 1, 0], [-1, 0, 0], atol=1e-15)
    # every R of a random attitude equals the hand-written transform.m
    rng = np.random.default_rng(0)
    h, p, r = rng.uniform(0, 360, 5), rng.uniform(-20, 20, 5), rng.uniform(-20, 20, 5)
    d = np.array([0, 1, 0, 1, 1], dtype=bool)
    Rv = nortek_rotation(h, p, r, T_AQD, down=d)
    for i in range(5):
        np.testing.assert_allclose(Rv[i], _hand_R(h[i], p[i], r[i], T_AQD, down=d[i]), atol=1e-14)


def test_surface_valid_hand_numbers():
    # head 1.0 m deep: limit 1.0 cos 25 = 0.9063 m; cell upper edges 0.25 .. 0.95 m
    dist = 0.10 + 0.10 * np.arange(1, 9)
    ok = surface_valid(dist, [1.0, np.nan], cell_size_m=0.10, beam_angle_deg=25.0)
    assert ok[0].tolist() == [True] * 7 + [False]
    assert ok[1].all()  # unknown depth: no trim


def test_deployment_interval_and_depth_average():
    assert deployment_interval([0.1, 0.2, 3.0, 0.3, 3.1, 0.1], min_pressure_dbar=1.0) == (2, 4)
    assert deployment_interval([0.1, 2, 2, 2, 2, 0.1], min_pressure_dbar=1.0, edge_records=1) == (2, 3)
    u, v, k = depth_average([[1.0, np.nan, 3.0], [1.0, 1.0, 1.0]], [[0.0, 0.0, 2.0], [1.0, 1.0, 1.0]],
                            [[True, True, True], [False, False, True]], min_valid_cells=2)
    np.testing.assert_allclose(u, [2.0, np.nan])
    np.testing.assert_allclose(v, [1.0, np.nan])
    assert k.tolist() == [2, 1]


def test_amplitude_and_correlation_files(tmp_path, synth_enu):
    s = synth_enu
    n, nc = s["east"].shape
    write_nortek(tmp_path / "q", times=s["times"], heading=s["heading"], pitch=s["pitch"], roll=s["roll"],
                 pressure=np.full(n, 5.0), vel=[s["east"], s["north"], s["up"]], coord="ENU")
    corr = np.full((n, nc), 90)
    corr[4, 2] = 40  # one weak cell on beam 2
    for k in (1, 2, 3):
        np.savetxt(tmp_path / f"q.a{k}", np.full((n, nc), 100 + k), fmt="%d")
        np.savetxt(tmp_path / f"q.c{k}", corr if k == 2 else np.full((n, nc), 90), fmt="%d")
    r = read_nortek(tmp_path / "q", edge_records=0, min_correlation_pct=50)
    assert r.meta["has_amplitude"] and r.meta["has_correlation"]
    assert r.amplitude_counts.shape == (n, nc, 3) and r.amplitude_counts[0, 0].tolist() == [101, 102, 103]
    assert not r.valid[4, 2] and r.valid.sum() == n * nc - 1
    np.testing.assert_allclose(r.u[4], np.delete(s["east"][4], 2).mean(), atol=1e-6)
    r0 = read_nortek(tmp_path / "q", edge_records=0)  # threshold off by default
    assert r0.valid.all() and r0.correlation_pct[4, 2, 1] == 40
