"""driftproc._jit: the command line's numba loads no third-party extension; a library user's does."""

from __future__ import annotations

import importlib.metadata
import os
import subprocess
import sys

import pytest

CHILD = """
import sys
if {skip}:
    from driftproc._jit import skip_numba_extensions
    skip_numba_extensions()
from driftproc.io.nmea import parse_nmea_bytes
line = b"$GPGGA,123519,4807.038,N,01131.000,E,1,08,0.9,545.4,M,46.9,M,,*47\\r\\n"
parse_nmea_bytes(line * 5, engine="numba")
print(sorted(m for m in {mods} if m in sys.modules))
"""


def _extension_modules() -> list[str]:
    eps = importlib.metadata.entry_points().select(group="numba_extensions", name="init")
    return sorted({ep.value.split(":")[0].split(".")[0] for ep in eps})


@pytest.mark.parametrize("skip", [True, False])
def test_numba_extensions_load_only_when_not_skipped(skip, tmp_path):
    pytest.importorskip("numba")
    mods = _extension_modules()
    if not mods:
        pytest.skip("no third-party numba extension installed (e.g. awkward, with clouddrift)")
    # the JIT path (no ahead-of-time kernels: an empty kernel folder), where numba is imported
    env = {**os.environ, "DRIFTPROC_KERNEL_DIR": str(tmp_path)}
    r = subprocess.run([sys.executable, "-c", CHILD.format(skip=skip, mods=mods)], capture_output=True,
                       text=True, timeout=300, env=env)
    assert r.returncode == 0, r.stderr
    loaded = eval(r.stdout.strip().splitlines()[-1])
    assert loaded == ([] if skip else mods)


def test_the_console_script_is_main_which_skips_them():
    from driftproc.cli import main

    ep = [e for e in importlib.metadata.entry_points().select(group="console_scripts") if e.name == "driftproc"]
    assert ep and ep[0].value == "driftproc.cli.main:main"
    assert callable(main.main)
