"""The process's memory: freed heap pages back to the system, kept for reuse, or huge pages.

:func:`release_free_memory` gives the heap pages freed by a finished stage back to the operating
system.  A run passes several 100-250 MB tables from stage to stage (1e6 epochs).  glibc keeps the
memory of freed numpy arrays in its heap (its mmap threshold grows to 32 MB after the first
large free, so 8 MB columns come from the heap), and the next stage's tables do not always fit
the holes: measured on a 1e6-epoch ``run`` without figures, the resident size climbed to
0.89 GB while the live Python and numpy allocations (tracemalloc) never exceeded 0.48 GB.
``malloc_trim(0)`` after each stage returns the free pages (``madvise``), which lowered that
run's peak to 0.84 GB and its resident size after the chain from 0.89 to 0.63 GB, with no
measurable change of time.  Fixing the mmap threshold instead (``M_MMAP_THRESHOLD``) lowered
the peak as much but cost 2 s of system time in page faults.

:func:`keep_freed_memory` does the opposite for a short-lived process (the figure worker), and
:func:`huge_empty` allocates a large buffer that the kernel can back with transparent huge pages
whole (the NMEA reader's chunk buffers).

Elsewhere than glibc (macOS, Windows, musl) the first two are no-ops; off Linux, or without
transparent huge pages, the third is ``np.empty``.  :func:`empty_columns` carves a table's new
columns from one such allocation.
"""

from __future__ import annotations

import ctypes
import functools
import sys

__all__ = ["empty_columns", "huge_empty", "huge_page_bytes", "keep_freed_memory", "release_free_memory"]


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


@functools.cache
def huge_page_bytes() -> int:
    """The size of a transparent huge page on this Linux system, bytes; 0 where there are none.

    Read from ``/sys/kernel/mm/transparent_hugepage/hpage_pmd_size`` (2 MB on x86-64 and on
    arm64 with 4 kB pages; 32 MB or 512 MB with 16 or 64 kB pages); 0 off Linux, or when
    transparent huge pages are switched off (``[never]``).
    """
    if not sys.platform.startswith("linux"):
        return 0
    base = "/sys/kernel/mm/transparent_hugepage/"
    try:
        with open(base + "enabled") as f:
            if "[never]" in f.read():
                return 0
        with open(base + "hpage_pmd_size") as f:
            return int(f.read().strip())
    except (OSError, ValueError):
        return 0


#: from this size (numpy's own threshold for asking the kernel for huge pages) :func:`huge_empty`
#: aligns its buffer
_HUGE_MIN = 4 << 20


def huge_empty(nbytes: int):
    """An uninitialised ``uint8`` array that starts on a huge-page boundary, where that helps.

    On Linux numpy asks the kernel for transparent huge pages for every array from 4 MB
    (``madvise(MADV_HUGEPAGE)``, unless ``NUMPY_MADVISE_HUGEPAGE=0``), but glibc places such an
    array at an address 16 bytes past a page: only the huge pages wholly inside it can be huge,
    and the partial ones at both ends, one huge page on average, are faulted in 4 kB at a time
    (measured on this 2-core VM: 500-550 faults for a fresh 16 or 64 MB array, against 9-33 for
    this one, each fault costing microseconds).  The array returned is a view, starting on a
    huge-page boundary, of one a huge page larger; the unused head is never touched, so it is
    never resident.

    Parameters
    ----------
    nbytes : int
        Size of the buffer, bytes.

    Returns
    -------
    ndarray of uint8, shape (nbytes,)
        Contiguous and writeable.  Below 4 MB, off Linux, without transparent huge pages
        (:func:`huge_page_bytes` 0), or where a huge page is over 2 MB and over an eighth of
        ``nbytes``: a plain ``np.empty``.
    """
    import numpy as np

    page = huge_page_bytes()
    if nbytes < _HUGE_MIN or page <= 0 or page > max(nbytes // 8, 2 << 20):
        return np.empty(nbytes, np.uint8)
    raw = np.empty(nbytes + page, np.uint8)
    off = -raw.ctypes.data % page
    return raw[off:off + nbytes]


def empty_columns(n: int, dtypes, *, huge: bool = False) -> list:
    """Uninitialised 1-D arrays of ``n`` values, one per dtype, carved from one allocation.

    Each array is a 64-byte aligned, contiguous, writable view of the block, which lives as
    long as any of them does; an object dtype gets an array of its own (``None`` filled).  The
    pages of a fresh allocation are mapped at their first write, and numpy asks the kernel for
    huge pages only from 4 MB: one block for all the columns of a table gets them for nearly all
    its bytes (:mod:`driftproc.stages._assemble`: copying 17 columns of 1e6 rows, one array per
    column 9,178 page faults and 77 ms, one block 492 and 25 ms).  ``huge``: the block from
    :func:`huge_empty`, so that its first and last bytes are in huge pages too; for columns
    written whole (the NMEA reader's sentence columns).

    >>> import numpy as np
    >>> u, flag = empty_columns(3, [np.float64, bool])
    >>> u.shape, flag.dtype, u.flags.c_contiguous and u.flags.writeable
    ((3,), dtype('bool'), True)
    """
    import numpy as np

    dtypes = [np.dtype(d) for d in dtypes]
    # object columns (references) cannot live in a byte block: each gets its own array
    sizes = [0 if d.hasobject else -(-n * d.itemsize // 64) * 64 for d in dtypes]
    block = huge_empty(sum(sizes) + 64) if huge else np.empty(sum(sizes) + 64, np.uint8)
    off = -block.ctypes.data % 64
    out = []
    for d, size in zip(dtypes, sizes):
        if d.hasobject:
            out.append(np.empty(n, d))
            continue
        out.append(block[off : off + n * d.itemsize].view(d))
        off += size
    return out
