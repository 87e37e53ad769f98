"""``driftproc ingest`` of an everyday NMEA log never imports pandas, scipy, numba or matplotlib.

Their imports cost 0.5-1.3 s each (pandas alone 0.5-0.65 s, measured in
``../shared/PERFORMANCE.md``) against a target of 0.6 s for the whole process on a
1,000-fix file (issue 11).  The command runs in a fresh interpreter that then lists which
of them ended up in ``sys.modules``; the stage file it wrote must read back.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
HEAVY = ("pandas", "scipy", "numba", "matplotlib")

_CHILD = """
import json, sys
from driftproc.cli.main import cli
try:
    cli(sys.argv[1:], standalone_mode=False)
except SystemExit as e:
    code = e.code
else:
    code = 0
print(json.dumps({"code": code, "heavy": [m for m in HEAVY if m in sys.modules]}))
""".replace("HEAVY", repr(HEAVY))


def _run(args: list[str]) -> dict:
    out = subprocess.run([sys.executable, "-c", _CHILD, *args], capture_output=True, text=True, timeout=120,
                         env={"PYTHONPATH": str(REPO / "src"), "PATH": "/usr/bin:/bin"})
    assert out.returncode == 0, out.stderr
    return json.loads(out.stdout.strip().splitlines()[-1])


def _small_log(tmp_path: Path) -> Path:
    """The first 1,000 epochs (2,000 lines) of the field-day log: an everyday file."""
    lines = (REPO / "sample_data" / "fieldday" / "D01.nmea").read_bytes().splitlines(keepends=True)
    p = tmp_path / "D01.nmea"
    p.write_bytes(b"".join(lines[:2000]))
    return p


def test_ingest_imports_no_heavy_module(tmp_path):
    log = _small_log(tmp_path)
    out = tmp_path / "i.parquet"
    got = _run(["-q", "ingest", str(log), "-o", str(out)])
    assert got == {"code": 0, "heavy": []}
    import pandas as pd

    from driftproc.io.stagefile import read_stage

    df, meta = read_stage(out)
    assert len(df) > 900 and meta.stage == "ingest"
    assert isinstance(df["time"].dtype, pd.DatetimeTZDtype)


@pytest.mark.parametrize("extra", [["--window", "none"], ["--json"]])
def test_ingest_options_import_no_heavy_module(tmp_path, extra):
    log = _small_log(tmp_path)
    got = _run(["-q", "ingest", str(log), "-o", str(tmp_path / "i.parquet"), *extra])
    assert got["heavy"] == [] and got["code"] == 0
