"""Options shared by driftproc commands (after rasterio's ``rio/options.py``)."""

from __future__ import annotations

import functools
import logging
import math

import click

from driftproc.config import check_keys, config_table, load_config, rename_deprecated_keys
from driftproc.errors import DriftprocError
from driftproc.textfmt import format_table  # noqa: F401  (re-exported for the commands)

__all__ = [
    "INTERNAL_KEYS",
    "check_config_tables",
    "config_opt",
    "config_subtables",
    "finite",
    "format_table",
    "handle_errors",
    "nonneg",
    "output_opt",
    "overwrite_opt",
    "positive",
]

#: parameters that are not configuration: never accepted in, nor listed for, a config table
INTERNAL_KEYS = frozenset({"config", "output", "overwrite", "as_json", "verbose", "quiet", "help"})

log = logging.getLogger(__name__)

overwrite_opt = click.option(
    "--overwrite", is_flag=True, default=False, help="Replace an existing output file."
)


def output_opt(help_text="Output file."):
    return click.option(
        "-o", "--output", "output", required=True, type=click.Path(dir_okay=True), help=help_text
    )


def _param_names(cmd: click.Command) -> set[str]:
    return {
        p.name
        for p in cmd.params
        if isinstance(p, click.Option) and p.expose_value and p.name not in INTERNAL_KEYS
    }


def config_subtables(cmd: click.Command) -> set[str]:
    return set(getattr(cmd, "config_subtables", ()) or ())


def _config_callback(ctx: click.Context, param, value):
    """Eager callback: load [command] from the TOML and make it the default map.

    Click resolves every other option after eager ones, looking up
    ``ctx.default_map`` for options not given on the command line, so flags win.
    """
    if value is None:
        ctx.meta["driftproc_config"] = {}
        return None
    try:
        cfg = load_config(value)
    except DriftprocError as e:
        raise click.BadParameter(str(e), ctx=ctx, param=param) from None
    name = str(ctx.info_name or ctx.command.name)
    table_name = name
    if ctx.parent is not None and ctx.parent.info_name not in (None, "driftproc", "cli"):
        table_name = f"{ctx.parent.info_name}.{name}"
    try:
        table = config_table(cfg, table_name) if cfg else {}
        table = rename_deprecated_keys(table, table_name, source=str(value))
    except DriftprocError as e:
        raise click.BadParameter(f"{value}: {e}".replace(f"{value}: config: ", f"{value}: "),
                                 ctx=ctx, param=param) from None
    allowed = _param_names(ctx.command) | config_subtables(ctx.command)
    try:
        check_keys(table, allowed, table_name, source=str(value))
        check_config_tables(cfg, str(value))
        extra_tables = getattr(ctx.command, "config_tables", None)
        if extra_tables is not None:
            # tables of the other driftproc commands may share the file (configs/default.toml
            # documents them all); anything else at the top level is a typo
            from driftproc.cli.main import COMMANDS

            check_keys(
                {k: v for k, v in cfg.items()},
                set(extra_tables) | set(COMMANDS),
                "top level",
                source=str(value),
            )
    except DriftprocError as e:
        raise click.BadParameter(str(e), ctx=ctx, param=param) from None
    dm = dict(ctx.default_map or {})
    dm.update({k: v for k, v in table.items() if k not in config_subtables(ctx.command)})
    ctx.default_map = dm
    ctx.meta["driftproc_config"] = cfg
    ctx.meta["driftproc_config_table"] = table
    return value


config_opt = click.option(
    "--config",
    "config",
    type=click.Path(exists=True, dir_okay=False),
    is_eager=True,
    expose_value=True,
    callback=_config_callback,
    help="TOML config file; its [command] table supplies defaults, flags win.",
)


class UsageLineError(click.ClickException):
    """A usage error said in one line (no "Usage:" block): exit status 2, nothing written.

    For inputs that are the user's to fix but are not a command-line option's value, e.g. a bad
    deployment sheet.
    """

    exit_code = 2


def handle_errors(f):
    """Turn library errors into one clear line and exit status 1."""

    @functools.wraps(f)
    def wrapper(*args, **kwargs):
        try:
            return f(*args, **kwargs)
        except DriftprocError as e:
            raise click.ClickException(str(e)) from None
        except ValueError as e:
            raise click.ClickException(str(e)) from None

    return wrapper


# ----------------------------------------------------------------------------- every table of a file
def _located(e: Exception, source: str, where: str) -> DriftprocError:
    """A config error whose message names the file and the table (library messages may lack them)."""
    from driftproc.errors import ConfigError

    msg = str(e)
    msg = msg.removeprefix("config: ")
    if f"[{where}" not in msg:
        msg = f"[{where}] {msg}"
    if not msg.startswith(source):
        msg = f"{source}: {msg}"
    return ConfigError(msg)


def _check_ingest_table(table: dict, source: str) -> None:
    """[ingest] and its sub-tables, as ingest will read them (IngestConfig and the CSV mapping)."""
    from driftproc.stages.ingest import IngestConfig

    fields = set(IngestConfig.__dataclass_fields__)
    try:
        IngestConfig.from_dict({k: v for k, v in table.items() if k in fields}, source=source)
    except (DriftprocError, ValueError, TypeError) as e:
        raise _located(e, source, "ingest") from None
    if "csv" in table:
        from driftproc.io import csvlog

        try:
            csvlog._validate_mapping(table["csv"])
        except (DriftprocError, ValueError, TypeError) as e:
            raise _located(e, source, "ingest.csv") from None
    drifters = table.get("drifters", {})
    if not isinstance(drifters, dict) or not all(isinstance(v, str) for v in drifters.values()):
        raise _located(ValueError("must map file stems to drifter names (strings)"), source,
                       "ingest.drifters")


def _check_values(cmd: click.Command, table: dict, where: str, source: str) -> None:
    """Each value of a command's table through the option's own type and shared range checks."""
    params = {p.name: p for p in cmd.params if isinstance(p, click.Option)}
    ctx = click.Context(cmd, info_name=cmd.name)
    for k, v in table.items():
        p = params.get(k)
        if p is None or k in config_subtables(cmd):
            continue
        try:
            val = p.type_cast_value(ctx, v)
            if p.callback in (positive, nonneg, finite):
                p.callback(ctx, p, val)
        except click.BadParameter as e:
            raise _located(ValueError(f"{k} = {v!r}: {e.message}"), source, where) from None


def check_config_tables(cfg: dict, source: str) -> None:
    """Check every driftproc table of a config file, used by the command or not.

    Tables named after a driftproc command (``[ingest]``, ``[gaps]``,
    ``[simulate.sweep]``, ...) must hold only that command's options and
    documented sub-tables, with values its options accept; ``[ingest]``,
    ``[ingest.csv]`` and ``[ingest.frame]`` are checked as ingest reads them.
    Other top-level tables (a simulator input file's ``[sweep]``) are left to
    the code that reads them.

    Raises
    ------
    ConfigError
        Naming the file, the table and the key.

    """
    from driftproc.cli.main import COMMANDS, cli
    from driftproc.errors import ConfigError

    root = click.Context(cli, info_name="driftproc")
    for name, table in cfg.items():
        if name not in COMMANDS:
            continue
        if not isinstance(table, dict):
            raise ConfigError(f"{source}: [{name}] must be a table, not a {type(table).__name__}")
        _check_command_table(cli.get_command(root, name), rename_deprecated_keys(table, name, source), name,
                             source)
        if name == "ingest":
            _check_ingest_table(table, source)


def _check_command_table(cmd, table: dict, where: str, source: str) -> None:
    from driftproc.errors import ConfigError

    if cmd is None:
        return
    if isinstance(cmd, click.Group):
        for k, sub in table.items():
            sc = cmd.commands.get(k)
            if sc is None:
                raise ConfigError(f"{source}: unknown key '{k}' in [{where}]; known tables: "
                                  + ", ".join(f"[{where}.{c}]" for c in sorted(cmd.commands)))
            if not isinstance(sub, dict):
                raise ConfigError(f"{source}: [{where}.{k}] must be a table")
            _check_command_table(sc, sub, f"{where}.{k}", source)
        return
    check_keys(table, _param_names(cmd) | config_subtables(cmd), where, source=source)
    _check_values(cmd, table, where, source)


# ----------------------------------------------------------------------------- value checks
def positive(ctx, param, value):
    """Click callback: a finite number > 0 (or None)."""
    if value is not None and not (value > 0 and math.isfinite(value)):
        raise click.BadParameter(f"must be a positive number, got {value!r}", ctx=ctx, param=param)
    return value


def nonneg(ctx, param, value):
    """Click callback: a finite number >= 0 (or None)."""
    if value is not None and not (value >= 0 and math.isfinite(value)):
        raise click.BadParameter(f"must be >= 0, got {value!r}", ctx=ctx, param=param)
    return value


def finite(ctx, param, value):
    """Click callback: a finite number (or None)."""
    if value is not None and not math.isfinite(value):
        raise click.BadParameter(f"must be a finite number, got {value!r}", ctx=ctx, param=param)
    return value
