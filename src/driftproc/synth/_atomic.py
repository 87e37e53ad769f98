"""Atomic file writes for the generator: thin wrappers over :func:`driftproc.io.stagefile.atomic_write`
(a temporary file in the destination folder, fsync, then ``os.replace``).
"""

from __future__ import annotations

from collections.abc import Iterable
from pathlib import Path

from driftproc.errors import OutputError
from driftproc.io.stagefile import atomic_write

__all__ = ["atomic_write_bytes", "atomic_write_text", "atomic_write_chunks", "atomic_write_parquet"]


def _parent(path: Path) -> None:
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise OutputError(f"cannot write in {path.parent}: {exc.strerror}") from exc


def atomic_write_chunks(path: str | Path, chunks: Iterable[bytes]) -> int:
    """Write byte chunks to ``path`` atomically; returns the number of bytes written."""
    path = Path(path)
    _parent(path)
    n = 0

    def _w(f):
        nonlocal n
        for c in chunks:
            f.write(c)
            n += len(c)

    atomic_write(path, _w)
    return n


def atomic_write_bytes(path: str | Path, data: bytes) -> int:
    return atomic_write_chunks(path, [data])


def atomic_write_text(path: str | Path, text: str) -> int:
    return atomic_write_chunks(path, [text.encode("utf-8")])


def atomic_write_parquet(path: str | Path, df, metadata: dict[str, str] | None = None) -> None:
    """Write a DataFrame as Parquet (zstd, byte-stream-split floats) atomically, with extra schema metadata."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    path = Path(path)
    table = pa.Table.from_pandas(df, preserve_index=False)
    if metadata:
        md = dict(table.schema.metadata or {})
        md.update({k.encode(): v.encode() for k, v in metadata.items()})
        table = table.replace_schema_metadata(md)
    floats = [f.name for f in table.schema if pa.types.is_floating(f.type)]
    _parent(path)
    others = [fld.name for fld in table.schema if not pa.types.is_floating(fld.type)]
    atomic_write(path, lambda fh: pq.write_table(
        table, fh, compression="zstd", use_byte_stream_split=floats or False, use_dictionary=others))
