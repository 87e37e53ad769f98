"""Corruption matrix on the real NMEA logs: no intact fix is lost.

"Intact fix" is defined precisely in :mod:`tests.reliability.corrupt`: an
original GGA (quality > 0) or RMC (status A) sentence with a time, a position
and a valid checksum, whose bytes from ``$`` to the last checksum digit were
not touched.  For every corruption kind (bit flips, truncation, binary runs,
joined lines, repeated lines, BOM, mixed line endings, and all of them at once)
at rates 0.1 %, 1 % and 10 % (of lines; of bytes for bit flips), each of the
real logs (gpsd's NMEA logs, pynmeagps, microSWIFT) is corrupted with a seed
derived from (file, kind, rate), and every intact fix must come out of
``driftproc.io.nmea.read_nmea`` at the epoch time ``read_nmea`` gives it in the
clean file, with the sentence's own latitude/longitude or the clean output's
position for that epoch (1e-9 degree; see :func:`expected_epoch`).  Two
things no reader can undo are not counted as losses, and are reported:
checksum collisions (see :mod:`tests.reliability.corrupt`: fixes near one are
"shadowed"), and the loss of every date-bearing sentence of a file (then an
undated epoch with the fix's position is accepted).

Run time is about 2.5 min for the 128 logs x 24 cases on 2 cores;
``DRIFTPROC_CORRUPTION_EVERY=4`` takes every 4th log.  The reader must
not raise for a corrupted file that still holds an intact fix.
"""

from __future__ import annotations

import os
import re
import zlib
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from driftproc.errors import DriftprocError
from driftproc.io.nmea import read_nmea

from .conftest import nmea_logs
from .corrupt import KINDS, corrupt

RATES = (0.001, 0.01, 0.1)
DAY_NS = 86400 * 10**9
TOL_DEG = 1e-9

_clean_cache: dict[Path, pd.DataFrame] = {}


def _clean(p: Path) -> pd.DataFrame:
    if p not in _clean_cache:
        try:
            _clean_cache[p] = read_nmea(p).df
        except DriftprocError:  # a real log without any fix (e.g. receiver start-up only)
            _clean_cache[p] = pd.DataFrame({"time": pd.Series([], dtype="datetime64[ns, UTC]"),
                                            "lat": [], "lon": []})
    return _clean_cache[p]


def _seed(p: Path, kind: str, rate: float) -> int:
    return zlib.crc32(f"{p.parent.name}/{p.name}|{kind}|{rate}".encode())


def _rows(df: pd.DataFrame, lat: float, lon: float) -> pd.DataFrame:
    m = (np.abs(df["lat"].to_numpy() - lat) < TOL_DEG) & (np.abs(df["lon"].to_numpy() - lon) < TOL_DEG)
    return df[m]


def _tod(t: pd.Series) -> np.ndarray:
    v = t.to_numpy(dtype="datetime64[ns]").view(np.int64)
    return np.where(t.isna().to_numpy(), -1, v % DAY_NS)


def expected_epoch(clean: pd.DataFrame, fix):
    """(time, lat, lon) read_nmea gives this fix's epoch in the clean file, or None.

    The epoch is the clean output row with the sentence's time of day (or no
    time, when the file has no date) nearest to the sentence's position: when
    GGA and RMC of one epoch disagree (some receivers print RMC with fewer
    digits, or another solution), the merged epoch carries the GGA position.
    """
    tod = _tod(clean["time"])
    r = clean[(tod == fix.tod_ns) | (tod == -1)]
    if not len(r):
        return None
    d = np.hypot(r["lat"].to_numpy() - fix.lat, r["lon"].to_numpy() - fix.lon)
    if not np.isfinite(d).any():
        return None
    row = r.iloc[int(np.nanargmin(d))]
    return row["time"], float(row["lat"]), float(row["lon"])


_DATED = re.compile(rb"^\$[A-Z0-9]{2,3}?(RMC,[^,]*,[^,]*,[^,]*,[^,]*,[^,]*,[^,]*,[^,]*,[^,]*,\d{6},"
                    rb"|ZDA,[^,]*,\d\d,\d\d,\d{4},)")


def date_sentences(data: bytes) -> list[bytes]:
    """The lines of a log that carry a date (RMC with a date field, ZDA) and a valid checksum."""
    from .corrupt import checksum_ok, split_lines

    out = []
    for c, _ in split_lines(data):
        c = c.rstrip(b" \t")
        if _DATED.match(c) and b"*" in c and checksum_ok(c):
            out.append(c)
    return out


def lost_fixes(path: Path, kind: str, rate: float, tmp: Path) -> tuple[int, int, list, int, int]:
    """(fixes in the file, intact fixes, lost ones with the reason, shadowed fixes, collisions)."""
    data = path.read_bytes()
    c = corrupt(data, kind, rate, _seed(path, kind, rate))
    clean = _clean(path)
    out = tmp / "corrupted.nmea"
    out.write_bytes(c.data)
    try:
        got = read_nmea(out).df
    except DriftprocError as e:
        if c.intact:
            return len(c.candidates), len(c.intact), [("read_nmea raised", str(e))], len(c.shadowed), c.collisions
        return len(c.candidates), 0, [], len(c.shadowed), c.collisions
    # when corruption destroyed every sentence that carries a date (RMC date, ZDA), no reader
    # can date the epochs: then an undated epoch (NaT) with the fix's position is accepted
    dated = any(d in c.data for d in date_sentences(data))
    lost = []
    tns = got["time"].to_numpy(dtype="datetime64[ns]").view(np.int64)
    nat = got["time"].isna().to_numpy()
    by_time: dict[int, list] = {}
    for k, (tv, la, lo) in enumerate(zip(tns, got["lat"].to_numpy(), got["lon"].to_numpy())):
        key = -1 if nat[k] else int(tv)
        by_time.setdefault(key, []).append((la, lo))
        if nat[k]:
            continue
        by_time.setdefault(-2 - int(tv) % DAY_NS, []).append((la, lo))  # by time of day, for NaT epochs
    for f in c.intact:
        want = expected_epoch(clean, f)
        if want is None:
            lost.append((f.text.decode(), "not in the clean file's output"))
            continue
        t, lat, lon = want
        cands = (by_time.get(-1, []) + by_time.get(-2 - f.tod_ns, [])) if pd.isna(t) else by_time.get(t.value, [])
        if not dated:
            cands = cands + by_time.get(-1, [])
        if not any((abs(a - f.lat) < TOL_DEG and abs(b - f.lon) < TOL_DEG)
                   or (abs(a - lat) < TOL_DEG and abs(b - lon) < TOL_DEG) for a, b in cands):
            lost.append((f.text.decode(), f"want {t} at {lat:.7f},{lon:.7f}; got "
                         + "; ".join(f"{a:.7f},{b:.7f}" for a, b in cands[:3])))
    return len(c.candidates), len(c.intact), lost, len(c.shadowed), c.collisions


@pytest.fixture(scope="module")
def logs(external):
    files = nmea_logs(external)
    step = int(os.environ.get("DRIFTPROC_CORRUPTION_EVERY", "1"))  # e.g. 4: every 4th log, for a quick run
    files = files[::max(1, step)]
    if not files:
        pytest.skip(f"no NMEA logs under {external}")
    return files


@pytest.mark.parametrize("rate", RATES, ids=lambda r: f"{r:.1%}")
@pytest.mark.parametrize("kind", [*KINDS, "all"])
def test_no_intact_fix_is_lost(logs, kind, rate, tmp_path, capsys):
    total = intact = shadowed = collisions = 0
    problems = []
    for p in logs:
        n, k, lost, sh, co = lost_fixes(p, kind, rate, tmp_path)
        total += n
        intact += k
        shadowed += sh
        collisions += co
        problems += [(f"{p.parent.name}/{p.name}", *x) for x in lost]
    with capsys.disabled():
        print(f"\ncorruption {kind:<8} {rate:6.1%}: {len(logs)} logs, {total} fixes, {intact} intact, "
              f"{len(problems)} lost; {collisions} checksum collisions, {shadowed} fixes shadowed")
    # enough intact fixes for the check to mean something (a 70-byte sentence survives byte flips
    # at rate r with probability (1 - r)**70: 93 % at 0.1 %, 49 % at 1 %, 0.06 % at 10 %)
    flips = kind in ("bitflip", "all")
    if rate < 0.01 or not flips:
        assert intact >= 0.5 * total, "corruption model kept too few intact fixes to test anything"
    elif rate < 0.1:
        assert intact > 0, "no intact fix left to test"
    assert not problems, "\n".join(" | ".join(x) for x in problems[:20])


def test_corruption_model_marks_touched_sentences():
    """The bookkeeping itself: a flipped or truncated sentence is not intact; joined/ending changes keep it."""
    from .corrupt import checksum_ok, fix_of

    def sentence(body: bytes) -> bytes:
        x = 0
        for ch in body:
            x ^= ch
        return b"$" + body + b"*" + format(x, "02X").encode()

    gga = b"$GPGGA,123519,4807.038,N,01131.000,E,1,08,0.9,545.4,M,46.9,M,,*47"  # the textbook example
    rmc = sentence(b"GPRMC,123520,A,4807.038,N,01131.000,E,022.4,084.4,230394,003.1,W")
    assert checksum_ok(gga) and checksum_ok(rmc)
    f = fix_of(gga, 0)
    assert f is not None and abs(f.lat - (48 + 7.038 / 60)) < 1e-12 and f.tod_ns == 45319 * 10**9
    data = (gga + b"\r\n" + rmc + b"\r\n") * 200
    c = corrupt(data, "join", 1.0, 0)
    assert c.data.count(b"\n") == 0 and len(c.intact) == 400
    c = corrupt(data, "truncate", 0.1, 1)
    assert 0 < len(c.intact) < 400
    for f in c.intact:  # every sentence called intact is present byte for byte
        assert f.text in c.data
    c = corrupt(data, "bitflip", 0.01, 2)
    assert 0 < len(c.intact) < 400
    flipped = (c.data.count(gga) + c.data.count(rmc))
    assert len(c.intact) <= flipped
