"""The committed sample data regenerate byte for byte; the ``synth`` click group."""

from __future__ import annotations

import json

import numpy as np
import pyarrow.parquet as pq
import pytest
from click.testing import CliRunner

from driftproc.cli.synth import synth

from .nmea_parse import lines, valid


@pytest.fixture(scope="module")
def regenerated(tmp_path_factory):
    out = tmp_path_factory.mktemp("sample")
    res = CliRunner().invoke(synth, ["sample", "-o", str(out)])
    assert res.exit_code == 0, res.output
    assert "wrote 18 files" in res.output
    return out


def _assert_tables_match(new, old, rel):
    """Equal schema, metadata and non-float columns; float columns to a few ulp.

    Parquet bytes carry the pyarrow version, and the truth's floats (trigonometry, cumulative
    sums) can differ in the last bit between numpy/libm builds: measured 1.7e-16 m/s and
    1.4e-14 m on a fresh install against the committed files.  The logs themselves (text,
    quantised to 0.0001') must match byte for byte.
    """
    assert new.schema.equals(old.schema, check_metadata=True), rel
    for name in new.column_names:
        a, b = new[name].to_numpy(), old[name].to_numpy()
        if a.dtype.kind == "f":
            np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-9, equal_nan=True, err_msg=f"{rel}:{name}")
        else:
            assert new[name].equals(old[name]), f"{rel}:{name}"


def test_sample_regenerates_byte_identical(regenerated, sample_data):
    files = sorted(p.relative_to(regenerated) for p in regenerated.rglob("*") if p.is_file())
    assert len(files) == 18
    for rel in files:
        new, old = regenerated / rel, sample_data / rel
        assert old.exists(), f"{rel} is not committed"
        if rel.suffix == ".parquet":
            _assert_tables_match(pq.read_table(new), pq.read_table(old), rel)
        else:
            assert new.read_bytes() == old.read_bytes(), rel


def test_sample_layout_and_counts(sample_data):
    dep = sorted(p.name for p in (sample_data / "deployments").iterdir())
    assert dep == ["citybeach", "citybeach_b"]
    assert sorted(p.name for p in (sample_data / "deployments" / "citybeach").glob("*.nmea")) == \
        ["D01.nmea", "D02.nmea", "D03.nmea", "D04.nmea"]
    meta = json.loads((sample_data / "truth" / "citybeach_truth.json").read_text())
    assert meta["epsg"] == 32750 and meta["shore_normal_bearing_deg"] == 90.0
    c = meta["counts"]
    assert c["dropouts_longer_than_10s"] >= 1 and c["surfing_bursts"] >= 1 and c["corrupt_lines"] >= 3
    assert meta["start_utc"] == "2024-02-29T23:35:00Z"
    for d in meta["drifters"].values():
        data = (sample_data / "deployments" / "citybeach" / d["file"]).read_bytes()
        bad = [i for i, ln in enumerate(lines(data), 1) if not valid(ln)]
        assert bad == sorted(x["line"] for x in d["corrupt_lines"])
    total = sum(p.stat().st_size for p in sample_data.rglob("*") if p.is_file())
    assert total < 5.5e6
    st = json.loads((sample_data / "truth" / "stationary_truth.json").read_text())
    assert st["epochs"] == 7200


def test_existing_output_refused_without_overwrite(regenerated):
    r = CliRunner().invoke(synth, ["sample", "-o", str(regenerated)])
    assert r.exit_code == 1
    assert "--overwrite" in r.output


def test_benchmark_nmea_command(tmp_path):
    out = tmp_path / "b.nmea"
    r = CliRunner().invoke(synth, ["benchmark-nmea", "-o", str(out), "--epochs", "7300", "--seed", "3"])
    assert r.exit_code == 0, r.output
    res = json.loads(r.output)
    assert res["epochs"] == 7300 and res["runs"] == 3 and res["bytes"] == out.stat().st_size
    ls = lines(out.read_bytes())
    assert len(ls) == res["lines"]
    n_bad = sum(not valid(ln) for ln in ls)
    assert n_bad == sum(res["corrupt_lines"].values())
    assert 0.002 < n_bad / len(ls) < 0.01  # corrupt_fraction 0.005
    assert {ln[:6] for ln in ls if valid(ln)} == {b"$GPGGA", b"$GPRMC"}
    # about 72 bytes per line, as for the 143 MB / 2 M-line reference file
    assert 68 < res["bytes"] / res["lines"] < 76
    # the runs follow each other: RMC date + time strictly increasing across runs and midnights
    import datetime as dt

    stamps = [dt.datetime.strptime(f[9].decode() + f[1].decode()[:6], "%d%m%y%H%M%S")
              for f in (ln.split(b",") for ln in ls if valid(ln) and ln.startswith(b"$GPRMC"))]
    steps = np.diff(np.array(stamps, dtype="datetime64[s]")).astype(int)
    assert steps.min() >= 1
    assert (steps > 600).sum() == 2  # two logger-off gaps between three runs


def test_deployments_command(tmp_path):
    r = CliRunner().invoke(synth, ["deployments", "-o", str(tmp_path / "tree"), "--drifters", "3", "--hours",
                                   "0.1", "--per-deployment", "2"])
    assert r.exit_code == 0, r.output
    assert sorted(p.relative_to(tmp_path / "tree").as_posix() for p in (tmp_path / "tree").rglob("*.nmea")) == \
        ["dep01/D01.nmea", "dep01/D02.nmea", "dep02/D03.nmea"]
    tree = json.loads((tmp_path / "tree" / "tree.json").read_text())
    assert tree["files"] == 3


@pytest.mark.parametrize("args", [["benchmark-nmea", "-o", "x.nmea", "--epochs", "0"],
                                  ["deployments", "-o", "t", "--hours", "-1"],
                                  ["benchmark-nmea", "-o", "x.nmea", "--corrupt-fraction", "0.9"]])
def test_bad_values_are_usage_errors(args, tmp_path):
    r = CliRunner().invoke(synth, args)
    assert r.exit_code == 2
    assert "Invalid value" in r.output
