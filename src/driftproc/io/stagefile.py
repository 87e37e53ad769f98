"""Stage files: Parquet tables carrying driftproc's provenance payload.

Every stage writes one Parquet file.  Its Arrow schema metadata holds, under
the key ``b"driftproc"``, a JSON payload (modelled on geopandas' ``geo`` key)::

    {
      "schema_version": "1.0",
      "driftproc_version": "0.1.0",
      "stage": "filter",                    # the stage that wrote this file
      "crs": {"epsg": 32750, "name": "WGS 84 / UTM zone 50S"},
      "frame": {...} | null,                # local shore-aligned frame, if configured
      "columns": {"easting": "m", ...},     # unit of every column
      "history": [                          # one record per stage, oldest first
        {"stage": "ingest", "parameters": {...},
         "inputs": [{"path": "D01.nmea", "sha256": "..."}],
         "time": "2026-12-13T11:50:02Z", "driftproc_version": "0.1.0",
         "summary": {...}},
        ...
      ]
    }

Files are written atomically: to a temporary file in the destination folder,
fsynced, then renamed over the destination, so an interrupted run never leaves
a partial output.
"""

from __future__ import annotations

import datetime as _dt
import glob
import hashlib
import json
import os
import tempfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from driftproc import __version__
from driftproc.errors import OutputError, StageError
from driftproc.schema import STAGES, units_for

if TYPE_CHECKING:  # pandas and pyarrow are imported where a table is read or written (0.6 s of start-up
    import pandas as pd  # that atomic_write, provenance_record and the metadata classes do not need)
    import pyarrow as pa

__all__ = [
    "METADATA_KEY",
    "SCHEMA_VERSION",
    "StageMeta",
    "sha256_file",
    "provenance_record",
    "write_stage",
    "write_stage_columns",
    "read_stage",
    "read_meta",
    "atomic_write",
    "check_output_path",
    "jsonable",
]

def __getattr__(name: str):
    """``stagefile.pa`` / ``stagefile.pq``: pyarrow, imported on first use (tests patch ``pq``)."""
    if name == "pa":
        import pyarrow

        return pyarrow
    if name == "pq":
        import pyarrow.parquet

        return pyarrow.parquet
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


METADATA_KEY = b"driftproc"
SCHEMA_VERSION = "1.0"


@dataclass
class StageMeta:
    """The provenance payload of a stage file."""

    stage: str
    crs_epsg: int | None = None
    frame: dict | None = None
    columns: dict[str, str] = field(default_factory=dict)
    history: list[dict] = field(default_factory=list)
    schema_version: str = SCHEMA_VERSION
    driftproc_version: str = __version__
    extra: dict = field(default_factory=dict)

    def to_json(self) -> dict:
        crs = None
        if self.crs_epsg is not None:
            crs = {"epsg": int(self.crs_epsg), "name": _crs_name(self.crs_epsg)}
        return {
            "schema_version": self.schema_version,
            "driftproc_version": self.driftproc_version,
            "stage": self.stage,
            "crs": crs,
            "frame": self.frame,
            "columns": self.columns,
            "history": self.history,
            "extra": self.extra,
        }

    @classmethod
    def from_json(cls, d: dict) -> StageMeta:
        crs = d.get("crs") or {}
        return cls(
            stage=d["stage"],
            crs_epsg=crs.get("epsg"),
            frame=d.get("frame"),
            columns=d.get("columns", {}),
            history=list(d.get("history", [])),
            schema_version=d.get("schema_version", "?"),
            driftproc_version=d.get("driftproc_version", "?"),
            extra=d.get("extra", {}) or {},
        )

    @property
    def stages(self) -> list[str]:
        """Names of the stages in the history, oldest first."""
        return [r.get("stage", "?") for r in self.history]


def _crs_name(epsg: int) -> str:
    epsg = int(epsg)
    if 32601 <= epsg <= 32660:
        return f"WGS 84 / UTM zone {epsg - 32600}N"
    if 32701 <= epsg <= 32760:
        return f"WGS 84 / UTM zone {epsg - 32700}S"
    try:  # pragma: no cover - only for non-UTM overrides
        import pyproj

        return pyproj.CRS.from_epsg(epsg).name
    except Exception:  # noqa: BLE001 - the name is cosmetic
        return f"EPSG:{epsg}"


def sha256_file(path: str | os.PathLike, chunk: int = 1 << 22) -> str:
    """SHA-256 hex digest of a file, read in chunks."""
    h = hashlib.sha256()
    with open(path, "rb") as f:
        while True:
            b = f.read(chunk)
            if not b:
                break
            h.update(b)
    return h.hexdigest()


def jsonable(v: Any) -> Any:
    """numpy/pandas scalars, arrays, paths and times -> JSON-ready Python values (NaN -> None)."""
    if isinstance(v, dict):
        return {str(k): jsonable(x) for k, x in v.items()}
    if isinstance(v, (list, tuple, set)):
        return [jsonable(x) for x in v]
    if isinstance(v, (np.integer,)):
        return int(v)
    if isinstance(v, (np.floating,)):
        f = float(v)
        return f if np.isfinite(f) else None
    if isinstance(v, float):
        return v if np.isfinite(v) else None
    if isinstance(v, (np.bool_,)):
        return bool(v)
    if isinstance(v, (Path,)):
        return str(v)
    if isinstance(v, (_dt.datetime, _dt.date)):  # pandas.Timestamp is a datetime
        return v.isoformat()
    if isinstance(v, np.ndarray):
        return jsonable(v.tolist())
    return v


def provenance_record(
    stage: str,
    parameters: dict,
    inputs=(),
    summary: dict | None = None,
    hash_inputs: bool = True,
    known_hashes: dict | None = None,
) -> dict:
    """One processing-history record.

    Parameters
    ----------
    stage : str
        The stage name (``"ingest"``, ``"filter"``, ...).
    parameters : dict
        Every parameter the stage used, defaults included.
    inputs : iterable of path
        Input files; each is recorded with its SHA-256.
    summary : dict, optional
        Small summary numbers (counts) worth keeping with the file.
    known_hashes : dict, optional
        ``{str(path): sha256}`` already computed while reading (saves a re-read).
    """
    ins = []
    known = dict(known_hashes or {})
    for p in inputs:
        p = Path(p)
        rec = {"path": str(p)}
        if str(p) in known:
            rec["sha256"] = known[str(p)]
        elif hash_inputs and p.is_file():
            rec["sha256"] = sha256_file(p)
        ins.append(rec)
    return {
        "stage": stage,
        "parameters": jsonable(parameters),
        "inputs": ins,
        "time": _dt.datetime.now(_dt.UTC).strftime("%Y-%m-%dT%H:%M:%S.%fZ"),
        "driftproc_version": __version__,
        "summary": jsonable(summary or {}),
    }


def check_output_path(path: str | os.PathLike, overwrite: bool, inputs=()) -> Path:
    """Refuse an existing output without ``overwrite``, or an output that is an input."""
    path = Path(path)
    for i in inputs:
        try:
            if Path(i).exists() and path.exists() and os.path.samefile(i, path):
                raise OutputError(f"{path}: output would overwrite its own input")
        except OSError:
            pass
    if path.exists() and not overwrite:
        raise OutputError(f"{path} already exists; use --overwrite to replace it")
    parent = path.parent if str(path.parent) else Path(".")
    if not parent.exists():
        try:
            parent.mkdir(parents=True, exist_ok=True)
        except OSError as e:
            raise OutputError(f"{path}: cannot create folder {parent}: {e.strerror}") from None
    if not os.access(parent, os.W_OK):
        raise OutputError(f"{path}: folder {parent} is not writable")
    return path


def atomic_write(path: str | os.PathLike, writer, *, mode: str = "wb") -> Path:
    """Write a file atomically: ``writer(fileobj)`` into a temp file, then rename.

    An OSError (disk full, permission) becomes one :class:`OutputError` naming the
    file, and the temporary file is removed.
    """
    path = Path(path)
    parent = path.parent if str(path.parent) else Path(".")
    # temporary files of this output left by a killed earlier write (SIGKILL skips cleanup)
    for stale in parent.glob(f".{glob.escape(path.name)}.*.tmp"):
        _silent_unlink(stale)
    try:
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=parent)
    except OSError as e:
        raise OutputError(f"{path}: cannot write in {parent}: {e.strerror or e}") from None
    try:
        # mkstemp makes the file 0600; give it the mode a plain open() would (0666 - umask)
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)
        with os.fdopen(fd, mode) as f:
            writer(f)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except OSError as e:
        _silent_unlink(tmp)
        raise OutputError(f"{path}: cannot write: {e.strerror or e}") from None
    except BaseException:
        _silent_unlink(tmp)
        raise
    return path


def _silent_unlink(p):
    try:
        os.unlink(p)
    except OSError:
        pass


def _arrow_table(df: pd.DataFrame) -> pa.Table:
    import pyarrow as pa

    table = pa.Table.from_pandas(df, preserve_index=False)
    # dictionary-encode string id columns (small files, fast group-bys)
    cols = []
    for name, col in zip(table.column_names, table.columns):
        if name in ("drifter", "source") and (
            pa.types.is_string(col.type) or pa.types.is_large_string(col.type)
        ):
            col = col.dictionary_encode()
        cols.append(col)
    return pa.Table.from_arrays(cols, schema=None, names=table.column_names).replace_schema_metadata(
        table.schema.metadata
    )


def write_stage(
    df: pd.DataFrame,
    path: str | os.PathLike,
    *,
    meta: StageMeta,
    overwrite: bool = False,
    inputs=(),
) -> Path:
    """Write a stage table with its provenance payload, atomically.

    ``meta.columns`` is filled with the unit of every column from
    :mod:`driftproc.schema` when not given.  Float columns use
    ``byte_stream_split`` + zstd (measured: 0.27 s and 37 MB per 1e6 x 10
    against 0.57 s and 46 MB for plain zstd).
    """
    path = check_output_path(path, overwrite, inputs)
    return _write_table(_arrow_table(df), path, meta)


def _buffer(a: np.ndarray):
    import pyarrow as pa

    return pa.py_buffer(np.ascontiguousarray(a))


def _bitmap(valid: np.ndarray):
    """Arrow validity bitmap of a boolean array (None when nothing is missing)."""
    if valid.all():
        return None
    return _buffer(np.packbits(valid, bitorder="little"))


#: numpy dtype -> Arrow type (what ``pa.Table.from_pandas`` gives a numpy column)
_ARROW_TYPES = {"float64": "float64", "float32": "float32", "int8": "int8", "int16": "int16", "int32": "int32",
                "int64": "int64", "uint8": "uint8", "uint16": "uint16", "uint32": "uint32", "uint64": "uint64"}


def _arrow_column(v) -> tuple[Any, dict] | None:
    """One column as an Arrow array plus its pandas-metadata entry, or None (not a plain column).

    Built from buffers (``pa.array`` of a numpy array imports pandas, 0.5 s): NaN floats and NaT
    times become nulls as ``from_pandas`` makes them, strings are dictionary-encoded in order of
    first use as ``dictionary_encode`` does.
    """
    import pyarrow as pa

    from driftproc.io.base import Codes

    if isinstance(v, Codes):
        c = v.first_use()
        enc = [str(x).encode() for x in c.names]
        offsets = np.r_[0, np.cumsum([len(e) for e in enc], dtype=np.int64)].astype(np.int32)
        names = pa.Array.from_buffers(pa.string(), len(enc), [None, _buffer(offsets), pa.py_buffer(b"".join(enc))])
        idx = pa.Array.from_buffers(pa.int32(), len(c), [None, _buffer(c.codes.astype(np.int32))])
        return pa.DictionaryArray.from_arrays(idx, names), {"pandas_type": "object", "numpy_type": "str",
                                                              "metadata": None}
    if not isinstance(v, np.ndarray) or v.ndim != 1:
        return None
    n = v.size
    if v.dtype == np.dtype("datetime64[ns]"):
        valid = ~np.isnat(v)
        arr = pa.Array.from_buffers(pa.timestamp("ns", tz="UTC"), n, [_bitmap(valid), _buffer(v.view(np.int64))],
                                    null_count=int(n - np.count_nonzero(valid)))
        return arr, {"pandas_type": "datetimetz", "numpy_type": "datetime64[ns]", "metadata": {"timezone": "UTC"}}
    if v.dtype == np.bool_:
        arr = pa.Array.from_buffers(pa.bool_(), n, [None, _buffer(np.packbits(v, bitorder="little"))])
        return arr, {"pandas_type": "bool", "numpy_type": "bool", "metadata": None}
    name = _ARROW_TYPES.get(v.dtype.name) if v.dtype.byteorder in "=|" else None
    if name is None:
        return None
    typ = getattr(pa, name)()
    valid = ~np.isnan(v) if v.dtype.kind == "f" else np.ones(n, bool)
    arr = pa.Array.from_buffers(typ, n, [_bitmap(valid), _buffer(v)], null_count=int(n - np.count_nonzero(valid)))
    return arr, {"pandas_type": v.dtype.name, "numpy_type": v.dtype.name, "metadata": None}


def _pandas_version() -> str:
    """The installed pandas' version (what ``pa.Table.from_pandas`` records), without importing it.

    Read from the first ``pandas-*.dist-info/METADATA`` on ``sys.path``, as ``importlib.metadata``
    finds it (whose import costs 15-60 ms); ``importlib.metadata`` when there is none.
    """
    import sys

    for d in sys.path:
        try:
            names = os.listdir(d or ".")
        except OSError:
            continue
        for n in names:
            if n.startswith("pandas-") and n.endswith(".dist-info"):
                try:
                    with open(os.path.join(d or ".", n, "METADATA"), encoding="utf-8") as f:
                        for line in f:
                            if line.startswith("Version:"):
                                return line.split(":", 1)[1].strip()
                            if not line.strip():
                                break
                except OSError:
                    pass
    from importlib.metadata import version

    return version("pandas")


def arrow_table_from_columns(cols: dict):
    """The Arrow table :func:`write_stage` would make of ``columns_to_frame(cols)``, without pandas.

    Same schema, values, nulls, dictionary encoding and ``pandas`` schema metadata (so
    ``pd.read_parquet`` and :func:`read_stage` give the same DataFrame).  None when a column is
    not a plain numpy column or :class:`~driftproc.io.base.Codes` (the caller then goes
    through pandas).
    """
    import pyarrow as pa

    arrays, entries = [], []
    for c, v in cols.items():
        got = _arrow_column(v)
        if got is None:
            return None
        arr, entry = got
        arrays.append(arr)
        entries.append({"name": c, "field_name": c, **entry})
    pandas_md = {"index_columns": [], "column_indexes": [], "columns": entries, "attributes": {},
                 "creator": {"library": "pyarrow", "version": pa.__version__},
                 "pandas_version": _pandas_version()}
    table = pa.Table.from_arrays(arrays, names=list(cols))
    return table.replace_schema_metadata({b"pandas": json.dumps(pandas_md).encode()})


def write_stage_columns(
    cols: dict,
    path: str | os.PathLike,
    *,
    meta: StageMeta,
    overwrite: bool = False,
    inputs=(),
) -> Path:
    """:func:`write_stage` of numpy columns (:mod:`driftproc.io.base`), without importing pandas.

    The file is the one ``write_stage(columns_to_frame(cols), ...)`` writes: same schema and
    metadata, same values (``tests/io/test_stagefile_columns.py``).  Columns that are not plain
    numpy arrays or :class:`~driftproc.io.base.Codes` (a pandas reader's extras) are written
    through pandas.
    """
    table = arrow_table_from_columns(cols)
    if table is None:
        from driftproc.io.base import columns_to_frame

        return write_stage(columns_to_frame(cols), path, meta=meta, overwrite=overwrite, inputs=inputs)
    path = check_output_path(path, overwrite, inputs)
    return _write_table(table, path, meta)


#: zstd level of the stage files.  One of zstd's fast (negative) levels: on a 1e6-epoch run's tables
#: (byte-stream-split floats) -3 wrote the velocity file in 0.337 s (CPU 0.306 s) and 61.2 MB, the
#: ingest file in 0.209 s and 33.5 MB, against 0.364 s, 61.6 MB and 0.221 s, 34.6 MB at Arrow's
#: default (1); -5 is faster still but makes larger files.  Readers do not depend on the level.
ZSTD_LEVEL = -3


def _write_table(table: pa.Table, path: Path, meta: StageMeta) -> Path:
    import pyarrow as pa
    import pyarrow.parquet as pq

    names = table.column_names
    cols = dict(units_for(names))
    cols.update(meta.columns or {})
    meta.columns = {c: cols.get(c, "") for c in names}
    md = dict(table.schema.metadata or {})
    md[METADATA_KEY] = json.dumps(meta.to_json(), allow_nan=False).encode()
    table = table.replace_schema_metadata(md)
    float_cols = [f.name for f in table.schema if pa.types.is_floating(f.type)]

    def _w(f):
        pq.write_table(
            table,
            f,
            compression="zstd",
            compression_level=ZSTD_LEVEL,
            use_byte_stream_split=float_cols or False,
            use_dictionary=[c for c in ("drifter", "source") if c in names] or False,
        )

    return atomic_write(path, _w)


def read_meta(path: str | os.PathLike) -> StageMeta:
    """Read only the provenance payload of a stage file."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    path = Path(path)
    try:
        schema = pq.read_schema(path)
    except FileNotFoundError:
        raise StageError(f"{path}: no such file") from None
    except (pa.ArrowInvalid, OSError) as e:
        raise StageError(
            f"{path} is not a driftproc stage file (not Parquet: {e}); "
            "run `driftproc ingest` on a raw log first"
        ) from None
    md = schema.metadata or {}
    if METADATA_KEY not in md:
        raise StageError(
            f"{path} is a Parquet file but not a driftproc stage file; "
            "run `driftproc ingest` on the raw logs to make one"
        )
    try:
        payload = json.loads(md[METADATA_KEY])
        meta = StageMeta.from_json(payload)
    except (ValueError, KeyError, TypeError) as e:
        raise StageError(f"{path}: damaged driftproc metadata ({e})") from None
    major = str(meta.schema_version).split(".")[0]
    if major != SCHEMA_VERSION.split(".")[0]:
        raise StageError(
            f"{path}: stage-file schema version {meta.schema_version} is not supported "
            f"(this driftproc reads {SCHEMA_VERSION}); rerun the stage with this version"
        )
    return meta


def read_stage(
    path: str | os.PathLike,
    *,
    requires: str | None = None,
    before: str | None = None,
    columns=None,
) -> tuple[pd.DataFrame, StageMeta]:
    """Read a stage file and check that it has passed through stage ``requires``.

    ``before`` names the stage about to be applied: a file that has already been
    through it, or through any later stage, is refused (filtering a velocity file
    would filter twice and overwrite the raw positions it keeps).

    Raises
    ------
    StageError
        Not a driftproc file, ``requires`` is not in its history, or it is past
        ``before``; the message says which file to use instead.
    """
    import pandas as pd
    import pyarrow as pa
    import pyarrow.parquet as pq

    meta = read_meta(path)
    if before is not None and before in STAGES:
        order = list(STAGES)
        later = [s for s in meta.stages if s in order and order.index(s) >= order.index(before)]
        if later:
            prev = order[order.index(before) - 1] if order.index(before) > 0 else None
            hint = f"; give it the output of `{STAGES[prev]}` instead" if prev else ""
            raise StageError(
                f"{path} has already been through `{STAGES[later[-1]]}`, so `{STAGES[before]}` "
                f"cannot be applied to it{hint}"
            )
    if requires is not None and requires not in meta.stages:
        order = list(STAGES)
        need = STAGES.get(requires, f"driftproc {requires}")
        raise StageError(
            f"{path} is the output of `{STAGES.get(meta.stage, meta.stage)}`, but this needs "
            f"the output of `{need}`; run `{need}` on it first"
            + (
                ""
                if requires not in order or meta.stage not in order
                else f" (pipeline order: {' -> '.join(order)})"
            )
        )
    table = pq.read_table(path, columns=columns)
    # id columns are dictionary-encoded on disk; hand them back as plain strings
    # (cast in Arrow: an order of magnitude faster than Categorical.astype(str))
    for i, f in enumerate(table.schema):
        if pa.types.is_dictionary(f.type):
            table = table.set_column(i, f.name, table.column(i).cast(pa.large_string()))
    df = table.to_pandas()
    for c in ("drifter", "source"):
        if c in df.columns and isinstance(df[c].dtype, pd.CategoricalDtype):
            df[c] = df[c].astype(str)
    return df, meta
