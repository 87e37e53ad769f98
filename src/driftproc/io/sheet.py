"""Deployment sheets: when each drifter was in the water.

A field team writes one row per deployment::

    drifter,deployed,recovered,notes
    D01,2024-03-01 08:47+08:00,2024-03-01 09:11+08:00,
    D01,2024-03-01 09:20+08:00,2024-03-01 09:44+08:00,relaunch

* columns ``drifter``, ``deployed``, ``recovered`` (names matched without
  regard to case or surrounding spaces; any other column is ignored);
  lines starting with ``#`` and blank lines are skipped; ``,`` ``;`` or tab
  delimited;
* times are ISO 8601 (``2024-03-01T08:47``, ``2024-03-01 08:47:30Z``,
  ``2024-03-01 08:47+08:00``); a time without a zone is in the sheet's
  ``timezone`` (default UTC; an offset such as ``"+08:00"`` or an IANA name
  such as ``"Australia/Perth"``);
* several rows for one drifter are re-deployments (relaunches); overlapping
  rows of one drifter are merged.

Every problem is a :class:`SheetError` naming the file, the line and the
value: a missing column, an unparseable time (with the format expected), a
recovery before its deployment, an empty drifter name.  :class:`SheetError`
is a :class:`~driftproc.errors.ConfigError` (a usage error: the CLI exits 2
and writes nothing).
"""

from __future__ import annotations

import csv
import io
import re
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from driftproc.errors import ConfigError

if TYPE_CHECKING:  # pandas is imported when a sheet is read, not by importing SheetError (0.5 s)
    import pandas as pd

__all__ = ["SheetError", "read_sheet", "windows_by_drifter", "SHEET_COLUMNS", "TIME_EXAMPLE"]

#: the columns a deployment sheet must have
SHEET_COLUMNS = ("drifter", "deployed", "recovered")
#: how a sheet time is written (shown in errors)
TIME_EXAMPLE = "ISO 8601, e.g. 2024-03-01 08:47, 2024-03-01T08:47:30Z or 2024-03-01 08:47+08:00"

_ISO = re.compile(r"^\d{4}-\d{2}-\d{2}([T ]\d{1,2}:\d{2}(:\d{2}(\.\d+)?)?)?\s*(Z|[+-]\d{2}(:?\d{2})?)?$",
                  re.IGNORECASE)


class SheetError(ConfigError, ValueError):
    """A deployment sheet cannot be used (missing column, bad time, recovered before deployed, ...)."""


def _zone(tz, path: str):
    """The sheet's time zone as a pandas-usable tz (UTC, fixed offset or IANA zone)."""
    import pandas as pd

    from driftproc.io.csvlog import _tz_offset_or_zone

    try:
        z = _tz_offset_or_zone(tz if tz is not None else "UTC")
    except ConfigError as e:
        raise SheetError(f"{path}: deployments_timezone {tz!r}: not an offset like '+08:00' nor an IANA zone"
                         ) from e
    if isinstance(z, pd.Timedelta):
        import datetime as _dt

        return _dt.timezone(z.to_pytimedelta())
    return z


def read_sheet(path, *, timezone=None) -> pd.DataFrame:
    r"""Read a deployment sheet.

    Parameters
    ----------
    path : str or path-like
        The CSV file.
    timezone : str, float or None
        Zone of times written without one (default UTC): ``"+08:00"``,
        ``8`` (hours), ``"Australia/Perth"``.

    Returns
    -------
    DataFrame
        ``drifter`` (str), ``deployed``, ``recovered`` (UTC timestamps),
        ``line`` (1-based line in the file), sorted by drifter and deployment.

    Raises
    ------
    SheetError
        One line naming the file, the row and the problem.

    Examples
    --------
    >>> import tempfile, os
    >>> with tempfile.NamedTemporaryFile("w", suffix=".csv", delete=False) as f:
    ...     _ = f.write("drifter,deployed,recovered\nD01,2024-03-01 08:47,2024-03-01 09:11\n")
    >>> s = read_sheet(f.name, timezone="+08:00")
    >>> s["deployed"].iloc[0].isoformat()
    '2024-03-01T00:47:00+00:00'
    >>> os.unlink(f.name)
    """
    import pandas as pd

    p = Path(path)
    try:
        text = p.read_bytes().decode("utf-8-sig", errors="replace")
    except FileNotFoundError:
        raise SheetError(f"{p}: deployment sheet not found") from None
    except OSError as e:
        raise SheetError(f"{p}: cannot read deployment sheet ({e.strerror or e})") from None
    numbered = [(i + 1, ln) for i, ln in enumerate(text.replace("\x00", "").splitlines())
                if ln.strip() and not ln.lstrip().startswith("#")]
    if not numbered:
        raise SheetError(f"{p}: deployment sheet is empty (needs columns {', '.join(SHEET_COLUMNS)})")
    head = numbered[0][1]
    delim = max((",", ";", "\t"), key=head.count)
    rows = list(csv.reader(io.StringIO("\n".join(ln for _, ln in numbered)), delimiter=delim))
    names = [c.strip().lower() for c in rows[0]]
    missing = [c for c in SHEET_COLUMNS if c not in names]
    if missing:
        raise SheetError(f"{p}: deployment sheet has no {', '.join(repr(m) for m in missing)} column "
                         f"(columns: {', '.join(rows[0]) or 'none'}); it needs {','.join(SHEET_COLUMNS)}")
    col = {c: names.index(c) for c in SHEET_COLUMNS}
    tz = _zone(timezone, str(p))
    recs = []
    for (lineno, _), r in zip(numbered[1:], rows[1:]):
        r = r + [""] * (len(names) - len(r))
        did = r[col["drifter"]].strip()
        if not did:
            raise SheetError(f"{p} line {lineno}: empty drifter name")
        times = {}
        for key in ("deployed", "recovered"):
            s = r[col[key]].strip()
            ts = None
            if _ISO.match(s):
                try:
                    ts = pd.Timestamp(s)
                except ValueError:
                    ts = None
            if ts is None or pd.isna(ts):
                raise SheetError(f"{p} line {lineno}: {key} time {s!r} of {did} is not a time "
                                 f"(expected {TIME_EXAMPLE})")
            if ts.tzinfo is None:
                try:
                    ts = ts.tz_localize(tz, ambiguous="raise", nonexistent="raise")
                except Exception as e:  # pytz/zoneinfo raise several kinds for DST gaps
                    raise SheetError(f"{p} line {lineno}: {key} time {s!r} does not exist or is ambiguous "
                                     f"in {timezone}; write its offset") from e
            times[key] = ts.tz_convert("UTC").as_unit("ns")
        if times["recovered"] <= times["deployed"]:
            raise SheetError(f"{p} line {lineno}: {did} recovered {r[col['recovered']].strip()} is not after "
                             f"deployed {r[col['deployed']].strip()}")
        recs.append({"drifter": did, "deployed": times["deployed"], "recovered": times["recovered"],
                     "line": lineno})
    if not recs:
        raise SheetError(f"{p}: deployment sheet has a header but no rows")
    out = pd.DataFrame(recs)
    return out.sort_values(["drifter", "deployed"], ignore_index=True)


def windows_by_drifter(sheet: pd.DataFrame) -> dict[str, np.ndarray]:
    """Per drifter, its windows as an ``(k, 2)`` int64 array of UTC nanoseconds, overlaps merged.

    >>> import pandas as pd
    >>> s = pd.DataFrame({"drifter": ["A", "A"], "deployed": pd.to_datetime([0, 50], unit="s", utc=True),
    ...                   "recovered": pd.to_datetime([100, 200], unit="s", utc=True)})
    >>> (windows_by_drifter(s)["A"] // 10**9).tolist()
    [[0, 200]]
    """
    import pandas as pd

    out: dict[str, np.ndarray] = {}
    for did, g in sheet.groupby("drifter", sort=True):
        a = pd.DatetimeIndex(g["deployed"]).as_unit("ns").asi8
        b = pd.DatetimeIndex(g["recovered"]).as_unit("ns").asi8
        order = np.argsort(a, kind="stable")
        a, b = a[order], b[order]
        merged = [[int(a[0]), int(b[0])]]
        for x, y in zip(a[1:], b[1:]):  # a handful of rows per drifter
            if x <= merged[-1][1]:
                merged[-1][1] = max(merged[-1][1], int(y))
            else:
                merged.append([int(x), int(y)])
        out[str(did)] = np.array(merged, dtype=np.int64)
    return out
