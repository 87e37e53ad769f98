"""Imports on a background thread: a command's heavy imports overlap its reading.

``driftproc run`` needs pandas and the stage modules (0.4-0.5 s of imports) only once the logs
are read, and the ingest needs pyproj (0.1 s) only to project the parsed fixes; reading a
1e6-epoch log takes 0.5-0.7 s, on worker threads that release the GIL.  Started first, on a
second core, these imports are done, or nearly, when they are needed.

An import holds only its own module's lock and the import machinery is thread safe: a
main-thread import of a module this thread is loading waits for it and gets the module.
"""

from __future__ import annotations

import importlib
import sys
import threading
from collections.abc import Iterable

__all__ = ["import_in_background"]


def import_in_background(modules: Iterable[str]) -> threading.Thread | None:
    """Import ``modules``, in order, on a daemon thread; None when all are loaded already.

    An error stops the thread quietly: the main thread's own import of the module raises it
    with its usual message.

    >>> import_in_background(["json"]) is None
    True
    """
    todo = [m for m in modules if m not in sys.modules]
    if not todo:
        return None

    def _load():
        for m in todo:
            try:
                importlib.import_module(m)
            except Exception:  # noqa: BLE001 - the main thread's import names it
                return

    t = threading.Thread(target=_load, name="driftproc-import", daemon=True)
    t.start()
    return t
