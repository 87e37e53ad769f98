"""TOML configuration: one table per command; command-line flags win.

A config file looks like ``configs/default.toml``::

    [ingest]
    max_hdop = 5.0
    [ingest.drifters]        # file stem -> drifter id
    "logger_07" = "D07"
    [filter]
    cutoff_hz = 0.05

Every key of a table must be a parameter of that command (or one of the
command's documented sub-tables); an unknown key is a :class:`ConfigError`
that names it and lists the known ones.
"""

from __future__ import annotations

import tomllib
from collections.abc import Iterable
from pathlib import Path
from typing import Any

from driftproc.errors import ConfigError

__all__ = ["check_keys", "config_table", "load_config"]


def load_config(path: str | Path | None, what: str = "config") -> dict[str, Any]:
    """Parse a TOML file (``None`` gives an empty config); ``what`` names it in errors."""
    if path is None:
        return {}
    path = Path(path)
    try:
        with open(path, "rb") as f:
            return tomllib.load(f)
    except FileNotFoundError:
        raise ConfigError(f"{path}: {what} file not found") from None
    except tomllib.TOMLDecodeError as e:
        raise ConfigError(f"{path}: not valid TOML: {e}") from None
    except OSError as e:
        raise ConfigError(f"{path}: cannot read {what} file: {e.strerror}") from None


def check_keys(table: dict, allowed: Iterable[str], where: str, source: str = "config") -> None:
    """Raise :class:`ConfigError` naming the first key of ``table`` not in ``allowed``."""
    allowed = set(allowed)
    for k in table:
        if k not in allowed:
            known = ", ".join(sorted(allowed)) or "(none)"
            raise ConfigError(f"{source}: unknown key '{k}' in [{where}]; known keys: {known}")


def config_table(cfg: dict, name: str) -> dict:
    """The table ``[name]`` of a config (dotted names reach sub-tables)."""
    t: Any = cfg
    for part in name.split("."):
        if not isinstance(t, dict):
            return {}
        t = t.get(part, {})
    if not isinstance(t, dict):
        raise ConfigError(f"config: [{name}] must be a table")
    return t
