"""Helpers shared by the batch tests."""

from __future__ import annotations

import json
from pathlib import Path

import pandas as pd
from click.testing import CliRunner

STAGE_FILES = ("ingest.parquet", "gaps.parquet", "surfing.parquet", "filtered.parquet", "velocity.parquet")


def _strip(obj, outdir: str):
    """Provenance without time stamps, with the output folder replaced by a token.

    The SHA-256 of an input that is itself an output (the previous stage file)
    is dropped too: that file's bytes hold its own time stamp.
    """
    if isinstance(obj, dict):
        own = isinstance(obj.get("path"), str) and outdir in obj["path"]
        return {k: _strip(v, outdir) for k, v in obj.items() if k != "time" and not (own and k == "sha256")}
    if isinstance(obj, list):
        return [_strip(v, outdir) for v in obj]
    if isinstance(obj, str) and outdir in obj:
        return obj.replace(outdir, "<OUT>")
    return obj


def assert_same_outputs(batch_dir: Path, serial_dir: Path, names=None) -> None:
    """Same stage tables (data and provenance apart from times/output paths) and summaries.

    ``names``: the stage files to compare (default: those the serial run wrote, which batch must
    have written too, and no others).
    """
    from driftproc.io.stagefile import read_stage

    if names is None:
        names = [n for n in STAGE_FILES if (serial_dir / n).exists()]
        assert names == [n for n in STAGE_FILES if (batch_dir / n).exists()]
    for n in names:
        a, ma = read_stage(batch_dir / n)
        b, mb = read_stage(serial_dir / n)
        pd.testing.assert_frame_equal(a, b, check_exact=True, obj=n)
        assert _strip(ma.to_json(), str(batch_dir)) == _strip(mb.to_json(), str(serial_dir)), n
    sa = json.loads((batch_dir / "summary.json").read_text())
    sb = json.loads((serial_dir / "summary.json").read_text())
    assert sa.pop("output") == str(batch_dir)
    assert sb.pop("output") == str(serial_dir)
    assert sa == sb
    assert (batch_dir / "summary.txt").read_bytes() == (serial_dir / "summary.txt").read_bytes()


def serial_run(inputs: Path, out: Path, *extra: str) -> Path:
    """``driftproc run INPUTS -o OUT --no-figure`` through the CLI, as a user would."""
    from driftproc.cli.main import cli

    res = CliRunner().invoke(cli, ["run", str(inputs), "-o", str(out), "--no-figure", *extra],
                             catch_exceptions=False)
    assert res.exit_code == 0, res.output
    return out
