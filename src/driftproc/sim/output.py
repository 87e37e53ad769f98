"""Writing simulator outputs: Parquet with a JSON payload, CSV, figures -- all atomic.

Parquet files carry the run's parameters, configuration and results as JSON
under the schema-metadata key :data:`META_KEY` (with a schema version and the
driftproc version), like the pipeline's stage files.
"""

from __future__ import annotations

import json
from pathlib import Path

import pandas as pd

from driftproc.errors import StageError
from driftproc.io.stagefile import jsonable  # one JSON conversion for every payload

__all__ = ["META_KEY", "SCHEMA_VERSION", "write_parquet", "read_sim_meta", "write_csv", "save_figure", "jsonable"]

META_KEY = b"driftproc.sim"
SCHEMA_VERSION = 1


def _payload(kind: str, meta: dict) -> bytes:
    from driftproc import __version__

    return json.dumps(
        {"schema_version": SCHEMA_VERSION, "driftproc_version": __version__, "kind": kind, **jsonable(meta)}
    ).encode()


def write_parquet(df: pd.DataFrame, path, *, kind: str, meta: dict, overwrite: bool = False) -> Path:
    """Write ``df`` to Parquet atomically with the JSON payload under :data:`META_KEY`.

    Raises
    ------
    OutputError
        The file exists and ``overwrite`` is false, or it cannot be written.
    """
    import pyarrow as pa
    import pyarrow.parquet as pq

    from driftproc.io.stagefile import atomic_write, check_output_path

    path = check_output_path(path, overwrite)
    table = pa.Table.from_pandas(df, preserve_index=False)
    md = dict(table.schema.metadata or {})
    md[META_KEY] = _payload(kind, meta)
    table = table.replace_schema_metadata(md)
    return atomic_write(path, lambda f: pq.write_table(table, f, compression="zstd"))


def read_sim_meta(path) -> dict:
    """The JSON payload of a simulator Parquet file.

    Raises
    ------
    StageError
        The file has no simulator payload or an unknown schema version.
    """
    import pyarrow.parquet as pq

    md = pq.read_schema(path).metadata or {}
    if META_KEY not in md:
        raise StageError(f"{path}: not a driftproc simulator file (no '{META_KEY.decode()}' metadata)")
    d = json.loads(md[META_KEY])
    if d.get("schema_version") != SCHEMA_VERSION:
        raise StageError(f"{path}: simulator schema version {d.get('schema_version')!r}, expected {SCHEMA_VERSION}")
    return d


def write_csv(df: pd.DataFrame, path, *, overwrite: bool = False) -> Path:
    """Write ``df`` as CSV atomically."""
    from driftproc.io.stagefile import atomic_write, check_output_path

    path = check_output_path(path, overwrite)
    text = df.to_csv(index=False, float_format="%.9g")
    return atomic_write(path, lambda f: f.write(text), mode="w")


def save_figure(fig, path, *, overwrite: bool = False, dpi: int = 80, fmt: str | None = None) -> Path:
    """Save a matplotlib figure atomically (refused if it exists without ``overwrite``) and close it."""
    from driftproc.io.stagefile import check_output_path
    from driftproc.plots._mpl import write_figure

    path = check_output_path(path, overwrite)
    if fmt:
        return write_figure(fig, path, dpi=dpi, format=fmt)
    return write_figure(fig, path, dpi=dpi)
