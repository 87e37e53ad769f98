"""Deployment sheets: reading, time zones, relaunches, and one clear error per bad sheet."""

from __future__ import annotations

import pandas as pd
import pytest

from driftproc.errors import ConfigError
from driftproc.io.sheet import SheetError, read_sheet, windows_by_drifter


def _sheet(tmp_path, text, name="deployments.csv"):
    p = tmp_path / name
    p.write_text(text)
    return p


def test_zones_relaunches_comments_and_extra_columns(tmp_path):
    p = _sheet(tmp_path, "# field sheet, City Beach\n"
                         "Drifter, Deployed ,Recovered,notes\n"
                         "D01,2024-03-01 08:47,2024-03-01 09:11,first\n"
                         "\n"
                         "D01,2024-03-01T09:20:30,2024-03-01T09:44Z,relaunch (Z: UTC as written)\n"
                         "D02,2024-03-01 08:50+08:00,2024-03-01 09:14+08:00,\n")
    s = read_sheet(p, timezone="+08:00")
    assert list(s["drifter"]) == ["D01", "D01", "D02"]
    assert s["deployed"].iloc[0] == pd.Timestamp("2024-03-01T00:47:00Z")  # local -> UTC
    assert s["deployed"].iloc[1] == pd.Timestamp("2024-03-01T01:20:30Z")
    assert s["recovered"].iloc[1] == pd.Timestamp("2024-03-01T09:44:00Z")  # its own zone wins
    assert list(s["line"]) == [3, 5, 6]
    w = windows_by_drifter(s)
    assert w["D01"].shape == (2, 2) and w["D02"].shape == (1, 2)


def test_default_zone_is_utc_and_an_iana_zone_works(tmp_path):
    p = _sheet(tmp_path, "drifter,deployed,recovered\nA,2024-07-01 10:00,2024-07-01 11:00\n")
    assert read_sheet(p)["deployed"].iloc[0] == pd.Timestamp("2024-07-01T10:00Z")
    assert read_sheet(p, timezone="Australia/Perth")["deployed"].iloc[0] == pd.Timestamp("2024-07-01T02:00Z")


def test_overlapping_rows_of_one_drifter_merge(tmp_path):
    p = _sheet(tmp_path, "drifter;deployed;recovered\nA;2024-01-01 10:00;2024-01-01 11:00\n"
                         "A;2024-01-01 10:30;2024-01-01 12:00\n")
    w = windows_by_drifter(read_sheet(p))["A"]
    assert w.shape == (1, 2)
    assert pd.Timestamp(int(w[0, 1]), tz="UTC") == pd.Timestamp("2024-01-01T12:00Z")


@pytest.mark.parametrize("text, match", [
    ("drifter,deployed\nD01,2024-01-01 10:00\n", r"no 'recovered' column \(columns: drifter, deployed\)"),
    ("drifter,deployed,recovered\nD01,01/03/2024 08:47,2024-03-01 09:00\n",
     r"line 2: deployed time '01/03/2024 08:47' of D01 is not a time \(expected ISO 8601, e\.g\. 2024-03-01 08:47"),
    ("drifter,deployed,recovered\nD01,2024-03-01 09:00,2024-03-01 08:00\n",
     r"line 2: D01 recovered 2024-03-01 08:00 is not after deployed 2024-03-01 09:00"),
    ("drifter,deployed,recovered\n,2024-03-01 09:00,2024-03-01 10:00\n", r"line 2: empty drifter name"),
    ("drifter,deployed,recovered\n", r"header but no rows"),
    ("\n# nothing\n", r"deployment sheet is empty"),
    ("drifter,deployed,recovered\nD01,2024-02-30 09:00,2024-03-01 10:00\n", r"'2024-02-30 09:00' of D01 is not a time"),
])
def test_each_bad_sheet_is_one_line_naming_file_and_row(tmp_path, text, match):
    p = _sheet(tmp_path, text)
    with pytest.raises(SheetError, match=match) as ei:
        read_sheet(p)
    msg = str(ei.value)
    assert "\n" not in msg and str(p) in msg
    assert isinstance(ei.value, ConfigError)  # a usage error: the commands exit 2


def test_missing_file_and_bad_zone(tmp_path):
    with pytest.raises(SheetError, match="deployment sheet not found"):
        read_sheet(tmp_path / "nope.csv")
    p = _sheet(tmp_path, "drifter,deployed,recovered\nA,2024-07-01 10:00,2024-07-01 11:00\n")
    with pytest.raises(SheetError, match="deployments_timezone 'Mars/Olympus'"):
        read_sheet(p, timezone="Mars/Olympus")
