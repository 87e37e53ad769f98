"""The console script's entry point (:func:`driftproc.cli.main.main`)."""

import gc

import pytest

from driftproc import __version__
from driftproc.cli import main as main_mod


@pytest.fixture
def unfrozen():
    gc.unfreeze()
    threshold = gc.get_threshold()
    yield
    gc.unfreeze()  # the rest of the test session collects as usual
    gc.set_threshold(*threshold)


@pytest.mark.parametrize("argv, code", [(["--version"], 0), (["no-such-command"], 2)])
def test_main_exits_with_the_commands_code_and_freezes_gc(monkeypatch, capsys, unfrozen, argv, code):
    monkeypatch.setattr("sys.argv", ["driftproc", *argv])
    monkeypatch.setattr("driftproc._jit.skip_numba_extensions", lambda: None)  # leave this process's numba be
    with pytest.raises(SystemExit) as e:
        main_mod.main()
    assert e.value.code == code
    # the shutdown's collections skip what the command loaded, whether it succeeded or not
    assert gc.get_freeze_count() > 0
    assert gc.get_threshold()[0] == main_mod.GC_THRESHOLD0
    if code == 0:
        assert __version__ in capsys.readouterr().out


def test_quick_exit_keeps_collecting_new_garbage(unfrozen):
    main_mod._quick_exit()

    class Cycle:
        pass

    a = Cycle()
    a.self = a
    del a
    assert gc.collect() >= 1  # objects made after the freeze are still collected


def test_cli_called_in_process_gives_the_callers_logging_back(tmp_path):
    """A command run in-process (a notebook, CliRunner) configures the ``driftproc`` logger for its
    own messages and, when it ends, leaves the logger and the capture of warnings as it found them
    (a caller's ``caplog`` or handlers saw nothing after a command before)."""
    import logging
    import warnings

    from click.testing import CliRunner

    from driftproc.cli.main import cli

    log = logging.getLogger("driftproc")
    mine = logging.NullHandler()
    before = (log.handlers[:], log.level, log.propagate)
    log.handlers[:] = [mine]
    log.setLevel(logging.DEBUG)
    log.propagate = True
    show = warnings.showwarning
    try:
        # a command that runs (the group's callback configures logging) and fails on its input
        res = CliRunner().invoke(cli, ["-v", "ingest", str(tmp_path / "no-such.nmea"),
                                       "-o", str(tmp_path / "o.parquet")])
        assert res.exit_code != 0 and "no-such.nmea" in res.output
        assert log.handlers == [mine] and log.level == logging.DEBUG and log.propagate is True
        assert warnings.showwarning is show  # warnings are not left captured by logging
    finally:
        log.handlers[:], log.propagate = before[0], before[2]
        log.setLevel(before[1])
