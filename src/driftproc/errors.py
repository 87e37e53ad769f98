"""The one exception tree of driftproc.

Every error the library raises on purpose is a :class:`DriftprocError` (or a
plain :class:`ValueError` for a bad argument).  The CLI turns any of them into
one line on stderr and exit status 1; it never prints a traceback for these.

::

    DriftprocError
    ├── InputError            a file cannot be read at all (missing, empty, unrecognised)
    │   └── ParseError        a file was read but yields nothing usable
    ├── SchemaError           a table lacks columns / has wrong dtypes / bad values
    ├── StageError            a stage file is not a driftproc file, or the wrong stage
    ├── ConfigError           bad TOML, unknown key, wrong type in a config file
    ├── OutputError           an output exists (no --overwrite), folder unwritable, disk full
    └── AnalysisError         an analysis cannot be done on these data (e.g. no ADCP pairs)
"""

from __future__ import annotations

__all__ = [
    "RunFailed",
    "DriftprocError",
    "InputError",
    "ParseError",
    "SchemaError",
    "StageError",
    "ConfigError",
    "OutputError",
    "AnalysisError",
]


class DriftprocError(Exception):
    """Base class of every error driftproc raises deliberately."""


class InputError(DriftprocError):
    """An input file cannot be read (missing, unreadable, empty, unrecognised format)."""


class ParseError(InputError):
    """An input file was read but contains no usable record."""


class SchemaError(DriftprocError, ValueError):
    """A table does not have the columns, dtypes or values a function needs."""


class StageError(DriftprocError):
    """A Parquet file is not a driftproc stage file, or is from the wrong stage."""


class ConfigError(DriftprocError):
    """A configuration file is malformed or holds an unknown key."""


class OutputError(DriftprocError):
    """An output cannot be written (exists without overwrite, unwritable, disk full)."""


class AnalysisError(DriftprocError):
    """An analysis cannot be carried out on the data given."""


class RunFailed(DriftprocError):
    """A run of the chain failed; ``stage`` and ``file`` say where.

    ``stage`` is the step (``config``, ``outputs``, ``ingest``, ``gaps``,
    ``surfing``, ``filter``, ``velocity``, ``figure``, ``summary``) and
    ``file`` the file being read or written (None when there is none).
    """

    def __init__(self, message: str, stage: str, file: str | None = None):
        super().__init__(message)
        self.stage, self.file = stage, file
