"""driftproc._memory: freed heap pages go back to the OS after a stage (glibc)."""

from __future__ import annotations

import platform
import subprocess
import sys

import pytest

from driftproc._memory import release_free_memory

# In a fresh interpreter, with glibc told (mallopt) to serve blocks below 16 MB from the heap and
# never to trim it by itself: what a long run's heap ends up like (glibc raises its mmap threshold
# after the first large free, and its automatic trim only ever cuts the heap's top). The freed 4 MB
# arrays then stay resident until they are released (measured: 326 MB before and after the free,
# 87 MB after the release). Without the mallopt calls glibc's own choices made this test
# layout-dependent (2 failures in 8 suite runs).
SCENARIO = """
import numpy as np
from driftproc._memory import release_free_memory

def rss():
    for line in open("/proc/self/status"):
        if line.startswith("VmRSS"):
            return int(line.split()[1]) / 1024

import ctypes
libc = ctypes.CDLL("libc.so.6")
M_TRIM_THRESHOLD, M_MMAP_THRESHOLD = -1, -3
assert libc.mallopt(M_MMAP_THRESHOLD, 16 << 20) == 1
assert libc.mallopt(M_TRIM_THRESHOLD, 1 << 30) == 1
keep, big = [], []
for _ in range(60):
    big.append(np.ones(1 << 19))
    keep.append(np.ones(1 << 17))  # 1 MB: no older hole of the heap fits it, it lands after the block
before = rss()
big.clear()
after_free = rss()
ok = release_free_memory()
print(before, after_free, rss(), ok)
"""


@pytest.mark.skipif(not sys.platform.startswith("linux") or platform.libc_ver()[0] != "glibc",
                    reason="malloc_trim is glibc's")
def test_release_returns_heap_pages_on_glibc():
    r = subprocess.run([sys.executable, "-c", SCENARIO], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    before, after_free, after_trim, ok = r.stdout.split()
    before, after_free, after_trim = float(before), float(after_free), float(after_trim)
    assert ok == "True"
    assert before - after_free < 100  # free() alone kept them (else this test proves nothing)
    assert before - after_trim > 200  # the 240 MB of freed arrays are no longer resident


def test_release_is_safe_to_call_anywhere():
    assert isinstance(release_free_memory(), bool)
    assert isinstance(release_free_memory(), bool)


# --------------------------------------------------------------------------- huge_empty
@pytest.mark.parametrize("nbytes", [0, 1, (4 << 20) - 1, 4 << 20, (16 << 20) + 12345])
def test_huge_empty_size_dtype_and_alignment(nbytes):
    import numpy as np

    from driftproc._memory import huge_empty, huge_page_bytes

    a = huge_empty(nbytes)
    assert a.dtype == np.uint8 and a.shape == (nbytes,) and a.flags.c_contiguous and a.flags.writeable
    page = huge_page_bytes()
    if nbytes >= 4 << 20 and 0 < page <= max(nbytes // 8, 2 << 20):  # large: on a huge-page boundary
        assert a.ctypes.data % page == 0
    a[:] = 7  # the whole view is usable memory
    assert int(a.sum()) == 7 * nbytes


def test_huge_page_bytes_is_the_kernels_size_or_zero():
    from driftproc._memory import huge_page_bytes

    page = huge_page_bytes()
    if platform.system() != "Linux":
        assert page == 0
    else:
        assert page == 0 or (page >= 1 << 20 and page & (page - 1) == 0)  # a power of two from 1 MB


@pytest.mark.skipif(platform.system() != "Linux", reason="transparent huge pages are a Linux feature")
def test_huge_empty_faults_fewer_pages_than_np_empty():
    """Touching a fresh 16 MB huge_empty costs far fewer page faults than a fresh np.empty
    (when the kernel gives transparent huge pages; else both fault alike and this is skipped)."""
    code = """
import resource, numpy as np
from driftproc._memory import huge_empty
flt = lambda: resource.getrusage(resource.RUSAGE_SELF).ru_minflt
def faults(make):  # eight fresh arrays, kept (no reuse of freed memory), of sizes off any 2 MB multiple
    kept, a0 = [], flt()
    for k in range(8):
        x = make((16 << 20) + 4096 * (2 * k + 1)); x[:] = 1; kept.append(x)
    return flt() - a0
print(faults(lambda n: np.empty(n, np.uint8)), faults(huge_empty))
"""
    import numpy as np

    from driftproc._memory import huge_page_bytes

    if huge_page_bytes() != 2 << 20:
        pytest.skip("no 2 MB transparent huge pages")
    madvise = getattr(getattr(np, "_core", None), "multiarray", None) or np.core.multiarray
    if not getattr(madvise, "_get_madvise_hugepage", lambda: True)():
        pytest.skip("numpy does not ask for huge pages (NUMPY_MADVISE_HUGEPAGE=0)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    plain, huge = map(int, out.split())
    if plain < 8 * 200:  # this kernel already backs plain arrays with huge pages (16 MB: 4096 small pages)
        pytest.skip(f"np.empty took only {plain} faults")
    assert huge < plain / 4


@pytest.mark.parametrize("n", [0, 1001, 300_000])
@pytest.mark.parametrize("huge", [False, True])
def test_empty_columns_gives_separate_aligned_columns(n, huge):
    import numpy as np

    from driftproc._memory import empty_columns

    dtypes = [np.int8, np.int64, np.int32, np.float64, np.float32, np.uint8, np.int16, bool]
    cols = empty_columns(n, dtypes, huge=huge)
    for dt, v in zip(dtypes, cols):  # 64-byte aligned views of one block: aligned for any dtype
        assert v.dtype == np.dtype(dt) and v.shape == (n,)
        assert v.flags.aligned and v.flags.c_contiguous and v.flags.writeable
        assert n == 0 or v.ctypes.data % 64 == 0
    want = [np.array(k + 2).astype(v.dtype) for k, v in enumerate(cols)]
    for v, w in zip(cols, want):  # writing one column leaves the others alone
        v[:] = w
    assert all((v == w).all() for v, w in zip(cols, want))
    if n:  # one allocation: the columns lie one after the other, each rounded up to 64 bytes
        starts = [v.ctypes.data for v in cols]
        assert starts == sorted(starts)
        assert starts[-1] - starts[0] == sum(-(-n * np.dtype(d).itemsize // 64) * 64 for d in dtypes[:-1])
