"""What ``run_deployment`` imports, and when: pandas loads on a thread while the logs are read.

The ingest of NMEA logs is pandas-free (tests/stages/test_ingest_imports.py); the run imports
pandas and the stage modules on a background thread so that their 0.4-0.5 s of imports overlap
the reading.  Reading a config with no stage table must not import them.
"""

from __future__ import annotations

import subprocess
import sys
import threading

import pytest

from driftproc._background import import_in_background
from driftproc.errors import ConfigError
from driftproc.pipeline import _STAGE_MODULES, resolve_config


def _python(code: str) -> str:
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout


def test_an_empty_config_is_resolved_without_pandas():
    out = _python("import sys\nfrom driftproc.pipeline import resolve_config\nresolve_config(None)\n"
                  "resolve_config({'ingest': {'max_hdop': 5.0}})\nprint('pandas' in sys.modules)")
    assert out.strip() == "False"


def test_a_stage_key_is_still_checked():
    with pytest.raises(ConfigError, match="bogus"):
        resolve_config({"gaps": {"bogus": 1}})
    tables, _ = resolve_config({"gaps": {"max_gap_s": 5.0}})
    assert tables["gaps"] == {"max_gap_s": 5.0}


def test_the_stage_modules_are_what_the_stages_import():
    from driftproc.stages.registry import STAGES

    for s in STAGES[1:]:
        assert s.function.split(":")[0] in _STAGE_MODULES
    assert "pandas" in _STAGE_MODULES


def test_background_import_loads_the_modules_in_a_fresh_process():
    code = ("import sys\nfrom driftproc._background import import_in_background\n"
            "from driftproc.pipeline import _STAGE_MODULES\nt = import_in_background(_STAGE_MODULES)\nt.join()\n"
            "print(all(m in sys.modules for m in _STAGE_MODULES))")
    assert _python(code).strip() == "True"


def test_background_import_of_loaded_modules_starts_no_thread():
    assert import_in_background(["json", "threading"]) is None


def test_a_failing_background_import_is_left_to_the_main_thread():
    before = threading.active_count()
    t = import_in_background(["driftproc_no_such_module_xyz"])
    assert isinstance(t, threading.Thread)
    t.join(5)
    assert not t.is_alive() and threading.active_count() == before
    with pytest.raises(ModuleNotFoundError):
        __import__("driftproc_no_such_module_xyz")
