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

import logging
import tomllib
import warnings
from collections.abc import Iterable
from pathlib import Path
from typing import Any

from driftproc.errors import ConfigError

__all__ = ["check_keys", "config_table", "load_config", "rename_deprecated_keys", "DEPRECATED_KEYS"]

log = logging.getLogger(__name__)

#: old config keys -> their current names, per table: they keep working, with a deprecation warning.
#: (``_ms`` read as milliseconds; metres per second are ``_m_s`` everywhere.)
DEPRECATED_KEYS: dict[str, dict[str, str]] = {
    "surfing": {"speed_threshold_ms": "speed_threshold_m_s"},
}


def rename_deprecated_keys(table: dict, where: str, source: str = "config") -> dict:
    """``table`` with its deprecated keys renamed to their current names (a warning for each).

    >>> import warnings
    >>> with warnings.catch_warnings():
    ...     warnings.simplefilter("ignore")
    ...     rename_deprecated_keys({"speed_threshold_ms": 2.5}, "surfing")
    {'speed_threshold_m_s': 2.5}

    Raises
    ------
    ConfigError
        Both the old and the new name are given.
    """
    aliases = DEPRECATED_KEYS.get(where, {})
    if not any(k in table for k in aliases):
        return table
    out = dict(table)
    for old, new in aliases.items():
        if old not in out:
            continue
        if new in out:
            raise ConfigError(f"{source}: [{where}] gives both '{old}' and its new name '{new}'; keep '{new}'")
        msg = f"{source}: [{where}] {old} is deprecated, call it {new} (m/s)"
        log.warning("%s", msg)
        warnings.warn(msg, DeprecationWarning, stacklevel=2)
        out[new] = out.pop(old)
    return out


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
