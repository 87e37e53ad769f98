"""driftproc._memory: freed heap pages go back to the OS after a stage (glibc)."""

from __future__ import annotations

import platform
import sys

import numpy as np
import pytest

from driftproc._memory import release_free_memory


def _rss_mb() -> float:
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith("VmRSS"):
                return int(line.split()[1]) / 1024
    raise RuntimeError("no VmRSS")


@pytest.mark.skipif(not sys.platform.startswith("linux") or platform.libc_ver()[0] != "glibc",
                    reason="malloc_trim is glibc's")
def test_release_returns_heap_pages_on_glibc():
    # A 16 MB array freed raises glibc's mmap threshold to 16 MB (its dynamic threshold), so the
    # 4 MB arrays after it come from the heap, between small survivors: freeing them leaves the
    # pages resident (measured: 267 MB before and after the free), until they are released.
    x = np.ones(2 << 20)
    del x
    keep, big = [], []
    for _ in range(60):
        big.append(np.ones(1 << 19))
        keep.append(np.ones(1 << 10))
    before = _rss_mb()
    big.clear()
    after_free = _rss_mb()
    assert release_free_memory() is True
    after_trim = _rss_mb()
    assert before - after_free < 100  # free() alone kept them (else this test proves nothing)
    assert before - after_trim > 200  # the 240 MB of freed arrays are no longer resident


def test_release_is_safe_to_call_anywhere():
    assert isinstance(release_free_memory(), bool)
    assert isinstance(release_free_memory(), bool)
