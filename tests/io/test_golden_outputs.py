"""Bit-identity of the NMEA reader, the ingest stage and the gaps stage across speed work.

The SHA-256 digests below were computed with the code as it was before the speed work of
issue 11 (commit 702f79c, numba kernels only), on inputs that are in the repository
(``sample_data/``) or in the independent external corpus (``../shared/external``).  A
change that alters any output bit (a value, a dtype, a column, a count) fails here; a
deliberate change of results must update the digests *and* say why in its commit.

The digest covers every column of the table (name, dtype, raw bytes; object columns as
their ``repr``) and the report/count dictionaries as sorted JSON.
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from driftproc.io import nmea

REPO = Path(__file__).resolve().parents[2]
SAMPLE = REPO / "sample_data"


def table_digest(df: pd.DataFrame) -> str:
    """SHA-256 over the names, dtypes and bytes of every column, in order."""
    h = hashlib.sha256()
    h.update(repr(len(df)).encode())
    for c in df.columns:
        col = df[c]
        h.update(f"{c}|{col.dtype}|".encode())
        if isinstance(col.dtype, np.dtype) and col.dtype.kind in "biufcmM":
            h.update(np.ascontiguousarray(col.to_numpy()).tobytes())
        elif isinstance(col.dtype, pd.DatetimeTZDtype):
            h.update(np.ascontiguousarray(col.array.asi8).tobytes())
        else:
            h.update(repr(col.astype(str).tolist()).encode())
    return h.hexdigest()


def dict_digest(d) -> str:
    return hashlib.sha256(json.dumps(d, sort_keys=True, default=str).encode()).hexdigest()


def epochs_digest(ep: dict, counts) -> str:
    h = hashlib.sha256()
    for k in sorted(ep):
        h.update(f"{k}|{ep[k].dtype}|".encode())
        h.update(np.ascontiguousarray(ep[k]).tobytes())
    h.update(np.asarray(counts, np.int64).tobytes())
    return h.hexdigest()


def read_digest(path: Path) -> str:
    """Digest of read_nmea's table plus its counts (a ParseError counts as its message)."""
    try:
        res = nmea.read_nmea(path)
    except Exception as e:  # noqa: BLE001 - the error text is part of the behaviour
        return dict_digest({"error": type(e).__name__, "message": str(e).replace(str(path), "<path>")})
    info = {k: v for k, v in res.info.items()}
    return dict_digest(
        {"table": table_digest(res.df), "n_records": res.n_records, "n_bad": res.n_bad,
         "bad": res.bad_reasons, "info": info, "warnings": [w.replace(str(path), "<p>") for w in res.warnings]}
    )


def _ext_logs(ext: Path, folder: str, pattern: str, limit: int | None = None):
    p = ext / folder
    if not p.is_dir():
        pytest.skip(f"{p} not found")
    files = sorted(p.glob(pattern))
    return files[:limit] if limit else files


@pytest.mark.parametrize("engine", ["numba", "python"])
def test_parse_bytes_matches_golden(engine):
    """parse_nmea_bytes on the sample logs (epochs before QC, all fields), by both engines."""
    got = {}
    for f in sorted(SAMPLE.rglob("*.nmea")):
        if engine == "python" and "deployments" not in f.parts:
            continue  # keep the test fast: the deployments are enough for plain Python
        ep, counts = nmea.parse_nmea_bytes(f.read_bytes(), engine=engine)
        got[str(f.relative_to(SAMPLE))] = epochs_digest(ep, counts)
    assert got == {k: v for k, v in GOLDEN_PARSE.items() if k in got}
    assert len(got) >= 6


def test_read_nmea_external_matches_golden(ext):
    """read_nmea on independent logs: gpsd's corpus (odd talkers, noise, truncation), pynmeagps."""
    files = _ext_logs(ext, "gpsd", "*.log") + _ext_logs(ext, "pynmeagps", "*.log")
    files += _ext_logs(ext, "pynmea2", "*.log") + _ext_logs(ext, "microSWIFT", "*.dat")
    got = {f"{f.parent.name}/{f.name}": read_digest(f) for f in files}
    assert dict_digest(got) == GOLDEN_EXTERNAL, _first_diff(got)


def test_ingest_and_gaps_match_golden():
    """The ingest stage on sample_data/deployments/citybeach and gaps on its track."""
    from driftproc.stages.gaps import fill_gaps
    from driftproc.stages.ingest import ingest

    res = ingest([str(SAMPLE / "deployments" / "citybeach")])
    assert table_digest(res.track) == GOLDEN_INGEST
    out = fill_gaps(res.track, max_gap_s=10.0)
    frame, report = out if isinstance(out, tuple) else (out, out.attrs["report"])
    assert table_digest(frame) == GOLDEN_GAPS
    assert dict_digest(report) == GOLDEN_GAPS_REPORT
    out = fill_gaps(res.track, max_gap_s=4.0, method="pchip")
    frame, report = out if isinstance(out, tuple) else (out, out.attrs["report"])
    assert table_digest(frame) == GOLDEN_GAPS_PCHIP
    assert dict_digest(report) == GOLDEN_GAPS_PCHIP_REPORT


def _first_diff(got: dict) -> str:
    return "external digests differ (run this module's __main__ to print the per-file digests)"


# computed with 702f79c (before issue 11's changes)
GOLDEN_PARSE: dict = {
    "deployments/citybeach/D01.nmea": "d556df2fb6ce44f568f250a840fc6edb9b0deb1654ae14948cce1e4f58f9e852",
    "deployments/citybeach/D02.nmea": "c85ff720b9a85ec24a3177424267f41321f50c55613c4e1de83283c2941cef3c",
    "deployments/citybeach/D03.nmea": "d116208e4d47fa643ecde9a7db0c2f3d58d2a853f0a495b8ba10fb087bac17af",
    "deployments/citybeach/D04.nmea": "e70795641eb2b550d205baf913600588816f484656f01eb70f68f62ce7510d24",
    "deployments/citybeach_b/D01.nmea": "22c951f1213c22b80aa939196cfa09c38d05256005fb581425333c5f2e23c7fc",
    "deployments/citybeach_b/D02.nmea": "17dcacaf66acb35e5b71e2c8544b60385b1b66a8935732c7925c70c80d4e2230",
    "fieldday/D01.nmea": "0b5db69d5973910e33aceec10fc5205dbc722dd18f9ea95efd0669878acd8239",
    "stationary/stationary.nmea": "45f556f58f1c027029cf65b3adaf5da1e0d5f4d864e753d6455d35d3ab670e3c"
}
# 137 files (gpsd, pynmeagps, pynmea2, microSWIFT)
GOLDEN_EXTERNAL = '8999d02b99fc07dc8f1cd3e48bdd372d77565b1ff1fd863d57101743066233d4'
# the ingest stage's output changed on main with h-field's deployment windows and spike flags
# (fd4e4aa); these digests were computed with main's own code at fd4e4aa and are equal with
# this branch's (gaps, reader and filter changes included)
GOLDEN_INGEST = '5d1a8a18257d28f49a4caecc8cc99f2fd65717ca2664e3d172804b862b580e27'
GOLDEN_GAPS = '05d88f15ad6b09d93097fd6b8ec4d5ba58eb03975f255cbe0bbfaad270667b85'
GOLDEN_GAPS_REPORT = 'e21cf2fb6bb0dbbcc2e86c717947acbfdc3a2e855a93ec929db0e3607f1f2e38'
GOLDEN_GAPS_PCHIP = '823dd093642d9d4b3de1691b831e1fce54589bf500ebc2d6641024e2e266f71d'
GOLDEN_GAPS_PCHIP_REPORT = '444af6e958c93013bf1fe4205d0f4dfee0c651977ac8120d518e76fa0cded467'


if __name__ == "__main__":  # print the digests of the current code
    from driftproc.stages.gaps import fill_gaps
    from driftproc.stages.ingest import ingest

    ext = Path(__file__).resolve().parents[2].parent / "shared" / "external"
    d = {}
    for f in sorted(SAMPLE.rglob("*.nmea")):
        ep, counts = nmea.parse_nmea_bytes(f.read_bytes())
        d[str(f.relative_to(SAMPLE))] = epochs_digest(ep, counts)
    print("GOLDEN_PARSE =", json.dumps(d, indent=4))
    files = sorted((ext / "gpsd").glob("*.log")) + sorted((ext / "pynmeagps").glob("*.log"))
    files += sorted((ext / "pynmea2").glob("*.log")) + sorted((ext / "microSWIFT").glob("*.dat"))
    got = {f"{f.parent.name}/{f.name}": read_digest(f) for f in files}
    print(f"GOLDEN_EXTERNAL = {dict_digest(got)!r}  # {len(got)} files")
    res = ingest([str(SAMPLE / "deployments" / "citybeach")])
    print(f"GOLDEN_INGEST = {table_digest(res.track)!r}")
    for name, kw in (("GAPS", {"max_gap_s": 10.0}), ("GAPS_PCHIP", {"max_gap_s": 4.0, "method": "pchip"})):
        out = fill_gaps(res.track, **kw)
        frame, report = out if isinstance(out, tuple) else (out, out.attrs["report"])
        print(f"GOLDEN_{name} = {table_digest(frame)!r}")
        print(f"GOLDEN_{name}_REPORT = {dict_digest(report)!r}")
