"""Give the heap pages freed by a finished stage back to the operating system.

A run passes several 100-250 MB tables from stage to stage (1e6 epochs).  glibc keeps the
memory of freed numpy arrays in its heap (its mmap threshold grows to 32 MB after the first
large free, so 8 MB columns come from the heap), and the next stage's tables do not always fit
the holes: measured on a 1e6-epoch ``run`` without figures, the resident size climbed to
0.89 GB while the live Python and numpy allocations (tracemalloc) never exceeded 0.48 GB.
``malloc_trim(0)`` after each stage returns the free pages (``madvise``), which lowered that
run's peak to 0.84 GB and its resident size after the chain from 0.89 to 0.63 GB, with no
measurable change of time.  Fixing the mmap threshold instead (``M_MMAP_THRESHOLD``) lowered
the peak as much but cost 2 s of system time in page faults.

Elsewhere than glibc (macOS, Windows, musl) this is a no-op.
"""

from __future__ import annotations

import ctypes
import functools
import sys

__all__ = ["HUGE_PAGE", "huge_empty", "keep_freed_memory", "release_free_memory"]


@functools.cache
def _libc(name: str, argtypes: tuple, restype=ctypes.c_int):
    """The C library function ``name`` through ctypes, or None (not Linux, or not glibc)."""
    if not sys.platform.startswith("linux"):
        return None
    try:
        # the process's own symbols (libc is linked in); ctypes.util.find_library would run
        # `ldconfig -p` in a subprocess, 33 ms per run
        fn = getattr(ctypes.CDLL(None), name)
    except (OSError, AttributeError):  # not glibc
        return None
    fn.argtypes = list(argtypes)
    fn.restype = restype
    return fn


def _malloc_trim():
    return _libc("malloc_trim", (ctypes.c_size_t,))


#: glibc's ``mallopt`` parameters (malloc.h)
_M_TRIM_THRESHOLD, _M_MMAP_THRESHOLD = -1, -3


def keep_freed_memory() -> bool:
    """Make glibc keep the memory freed in this process for its next allocations (False elsewhere).

    Arrays up to 32 MB (glibc's largest mmap threshold) then come from the heap, and up to 64 MB
    free at its top are kept, so a process that makes and frees many 1-8 MB temporaries does not
    page-fault them in afresh each time.  For a short-lived process (the figure worker,
    :mod:`driftproc._figworker`, which exits once it has drawn: what it keeps is returned then).
    """
    mallopt = _libc("mallopt", (ctypes.c_int, ctypes.c_int))
    if mallopt is None:
        return False
    return bool(mallopt(_M_MMAP_THRESHOLD, 32 << 20)) and bool(mallopt(_M_TRIM_THRESHOLD, 64 << 20))


def release_free_memory() -> bool:
    """Return freed heap memory to the OS (glibc ``malloc_trim(0)``); False where unavailable.

    >>> isinstance(release_free_memory(), bool)
    True
    """
    trim = _malloc_trim()
    if trim is None:
        return False
    trim(0)
    return True


#: the transparent huge page size of x86-64 and arm64 Linux (2 MB)
HUGE_PAGE = 2 << 20

#: from this size (numpy's own threshold for asking the kernel for huge pages) :func:`huge_empty`
#: aligns its buffer
_HUGE_MIN = 4 << 20


def huge_empty(nbytes: int):
    """An uninitialised ``uint8`` numpy array of ``nbytes`` that starts on a 2 MB boundary (from 4 MB).

    numpy asks the kernel for transparent huge pages for every array from 4 MB
    (``madvise(MADV_HUGEPAGE)``), but glibc places such an array at an address 16 bytes past a
    page: only the 2 MB pages wholly inside it can be huge, and the partial ones at both ends,
    about 2 MB on average, are faulted in 4 kB at a time (measured: 500-550 faults for a fresh
    16 or 64 MB array, against 9-33 for this one).  On this 2-core VM a page fault costs
    microseconds.  The array is a view of one 2 MB larger; the unused head is never touched.
    Below 4 MB (or where huge pages are not used) it is a plain ``np.empty``.
    """
    import numpy as np

    if nbytes < _HUGE_MIN:
        return np.empty(nbytes, np.uint8)
    raw = np.empty(nbytes + HUGE_PAGE, np.uint8)
    off = -raw.ctypes.data % HUGE_PAGE
    return raw[off:off + nbytes]
